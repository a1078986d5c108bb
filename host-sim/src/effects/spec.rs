//! The text form of [`PlantEffects`]: `preset[,key=value…]` (`--plant-effects`).

use core::fmt;

use super::{DriftShape, PlantEffects, PlantEffectsPreset};
use crate::error::SimError;
use crate::plant::UnknownPreset;

/// Every key of the text form (`--plant-effects preset,key=value…`), as the fields' serde paths.
pub const KEYS: [&str; 10] = [
    "friction.coulomb_nm",
    "friction.smoothing_rad_per_s",
    "friction.viscous_nms_per_rad",
    "viscoelasticity.damping_ns_per_m",
    "backlash.play_rad",
    "drift.slack_creep_m",
    "drift.stiffness_change",
    "drift.time_constant_s",
    "drift.shape",
    "drift.elapsed_at_test_s",
];

/// Why a `--plant-effects` text was refused.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum PlantEffectsSpecError {
    /// The first item is no preset.
    UnknownPreset(UnknownPreset),
    /// An item is not `key=value`, or its key is none of [`KEYS`].
    UnknownKey {
        /// The item given.
        given: String,
    },
    /// A value does not parse (a number, or `exponential|linear` for `drift.shape`).
    BadValue {
        /// The key.
        key: &'static str,
        /// The text given.
        value: String,
    },
    /// The parameters parse but are out of range ([`PlantEffects::validate`]).
    Invalid(SimError),
}

impl fmt::Display for PlantEffectsSpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlantEffectsSpecError::UnknownPreset(e) => write!(f, "plant effects: {e}"),
            PlantEffectsSpecError::UnknownKey { given } => write!(
                f,
                "plant effects: {given:?} is not key=value with a key among {}",
                KEYS.join(", ")
            ),
            PlantEffectsSpecError::BadValue { key, value } => {
                let expected = if *key == "drift.shape" {
                    "exponential|linear"
                } else {
                    "a number"
                };
                write!(f, "plant effects: {key} = {value:?} is not {expected}")
            }
            PlantEffectsSpecError::Invalid(e) => write!(f, "plant effects: {e}"),
        }
    }
}

impl std::error::Error for PlantEffectsSpecError {}

/// Parses `preset[,key=value…]` (the preset may be left out: `ideal`), then validates.
pub(super) fn parse(text: &str) -> Result<PlantEffects, PlantEffectsSpecError> {
    let mut items = text.split(',').map(str::trim).peekable();
    let mut effects = match items.peek() {
        Some(first) if !first.contains('=') => {
            let preset: PlantEffectsPreset = first.parse().map_err(PlantEffectsSpecError::UnknownPreset)?;
            items.next();
            preset.effects()
        }
        _ => PlantEffects::IDEAL,
    };
    for item in items {
        let unknown = || PlantEffectsSpecError::UnknownKey {
            given: item.to_string(),
        };
        let (key, value) = item.split_once('=').ok_or_else(unknown)?;
        let key = KEYS.into_iter().find(|k| *k == key.trim()).ok_or_else(unknown)?;
        set(&mut effects, key, value.trim())?;
    }
    effects.validate().map_err(PlantEffectsSpecError::Invalid)?;
    Ok(effects)
}

/// The text of `key`'s value in `effects` (`None` for no key of [`KEYS`]).
fn get(effects: &PlantEffects, key: &str) -> Option<String> {
    let number = match key {
        "drift.shape" => return Some(effects.drift.shape.name().to_string()),
        "friction.coulomb_nm" => effects.friction.coulomb_nm,
        "friction.smoothing_rad_per_s" => effects.friction.smoothing_rad_per_s,
        "friction.viscous_nms_per_rad" => effects.friction.viscous_nms_per_rad,
        "viscoelasticity.damping_ns_per_m" => effects.viscoelasticity.damping_ns_per_m,
        "backlash.play_rad" => effects.backlash.play_rad,
        "drift.slack_creep_m" => effects.drift.slack_creep_m,
        "drift.stiffness_change" => effects.drift.stiffness_change,
        "drift.time_constant_s" => effects.drift.time_constant_s,
        "drift.elapsed_at_test_s" => effects.drift.elapsed_at_test_s,
        _ => return None,
    };
    // Rust's f64 Display is the shortest text that parses back to the same bits.
    Some(number.to_string())
}

/// The text form that parses back to `effects`: the preset's name, or `ideal` and every value that differs from it.
pub(super) fn to_text(effects: &PlantEffects) -> String {
    if let Some(preset) = effects.preset() {
        return preset.name().to_string();
    }
    let ideal = PlantEffects::IDEAL;
    let mut text = String::from("ideal");
    for key in KEYS {
        if let Some(value) = get(effects, key).filter(|v| Some(v) != get(&ideal, key).as_ref()) {
            text.push(',');
            text.push_str(key);
            text.push('=');
            text.push_str(&value);
        }
    }
    text
}

fn set(effects: &mut PlantEffects, key: &'static str, value: &str) -> Result<(), PlantEffectsSpecError> {
    let bad = || PlantEffectsSpecError::BadValue {
        key,
        value: value.to_string(),
    };
    if key == "drift.shape" {
        effects.drift.shape = match value {
            "exponential" => DriftShape::Exponential,
            "linear" => DriftShape::Linear,
            _ => return Err(bad()),
        };
        return Ok(());
    }
    let number: f64 = value.parse().map_err(|_| bad())?;
    let field = match key {
        "friction.coulomb_nm" => &mut effects.friction.coulomb_nm,
        "friction.smoothing_rad_per_s" => &mut effects.friction.smoothing_rad_per_s,
        "friction.viscous_nms_per_rad" => &mut effects.friction.viscous_nms_per_rad,
        "viscoelasticity.damping_ns_per_m" => &mut effects.viscoelasticity.damping_ns_per_m,
        "backlash.play_rad" => &mut effects.backlash.play_rad,
        "drift.slack_creep_m" => &mut effects.drift.slack_creep_m,
        "drift.stiffness_change" => &mut effects.drift.stiffness_change,
        "drift.time_constant_s" => &mut effects.drift.time_constant_s,
        "drift.elapsed_at_test_s" => &mut effects.drift.elapsed_at_test_s,
        _ => return Err(bad()),
    };
    *field = number;
    Ok(())
}
