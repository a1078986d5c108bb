//! Where a network came from: the facts a user needs to trust (or reproduce) it, stored in every weight blob.

use serde::{Deserialize, Serialize};

use crate::error::BlobError;

pub use crate::format::PLANT_PRESET_CAPACITY;

/// The plant-preset label: at most [`PLANT_PRESET_CAPACITY`] printable ASCII characters (0x20–0x7E).
pub type PlantPresetLabel = heapless::String<PLANT_PRESET_CAPACITY>;

/// How Levenberg–Marquardt training stopped (SPEC §6.8). Stored as one byte (its code) in the blob; its one spelling
/// elsewhere is [`StopReason::name`] (`Display`, `FromStr` and serde).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum StopReason {
    /// Not recorded (code 0).
    #[default]
    Unknown,
    /// The epoch limit was reached (code 1).
    EpochLimit,
    /// The training MSE reached the goal (code 2).
    Goal,
    /// The gradient fell below `min_grad` (code 3).
    MinGradient,
    /// μ exceeded `mu_max` (code 4).
    MuMax,
    /// The validation error failed to improve `max_fail` times in a row (code 5).
    #[serde(rename = "validation_failures", alias = "validation_fail")]
    ValidationFail,
}

impl core::fmt::Display for StopReason {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is no stop reason (from [`StopReason`]'s `FromStr`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownStopReason;

impl core::fmt::Display for UnknownStopReason {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(
            "unknown stop reason (epoch_limit, goal, min_gradient, mu_max, validation_failures, unknown)",
        )
    }
}

impl core::error::Error for UnknownStopReason {}

impl core::str::FromStr for StopReason {
    type Err = UnknownStopReason;

    fn from_str(name: &str) -> Result<StopReason, UnknownStopReason> {
        StopReason::ALL
            .into_iter()
            .find(|r| r.name() == name)
            .ok_or(UnknownStopReason)
    }
}

/// Provenance of a trained network (blob format version 1). Every field is fixed-size, so it costs the same in any
/// build; in the blob it takes 22–55 bytes. The label is ASCII so that a decoder needs no UTF-8 tables.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Provenance {
    /// The trial's seed: babbling, data division and initialisation all derive from it (SPEC §9.4, §9.23).
    pub seed: u64,
    /// Duration of the motor babbling the network was trained on (s; SPEC §4).
    pub babbling_seconds: f32,
    /// The plant preset the babbling ran on, e.g. `low` or `kT1_bm2` (SPEC §9.19); at most 16 printable ASCII
    /// characters (the encoder refuses others with [`BlobError::InvalidLabel`]).
    pub plant_preset: PlantPresetLabel,
    /// Final MSE on the training samples (rad²; SPEC §6.5).
    pub training_mse_rad2: f32,
    /// MSE on the validation samples at the returned (best-validation) epoch (rad²).
    pub validation_mse_rad2: f32,
    /// MSE on the 15 % babbling test split at the returned epoch (rad²; SPEC §9.16).
    pub test_mse_rad2: f32,
    /// Epochs run before training stopped.
    pub epochs_run: u32,
    /// The epoch whose weights were returned (best validation; SPEC §6.8).
    pub best_epoch: u32,
    /// Why training stopped.
    pub stop_reason: StopReason,
    /// Trainer-defined code of the training options (0 = the faithful defaults of SPEC §9; the trainer documents
    /// the other values, e.g. Nguyen–Widrow initialisation or the un-normalised gradient test).
    pub training_mode: u8,
}

impl StopReason {
    /// Every reason, in code order.
    pub const ALL: [StopReason; 6] = [
        StopReason::Unknown,
        StopReason::EpochLimit,
        StopReason::Goal,
        StopReason::MinGradient,
        StopReason::MuMax,
        StopReason::ValidationFail,
    ];

    /// Stable snake_case name, as in `report.json` and sweep trial files: `unknown`, `epoch_limit`, `goal`,
    /// `min_gradient`, `mu_max`, `validation_failures`.
    pub const fn name(self) -> &'static str {
        match self {
            StopReason::Unknown => "unknown",
            StopReason::EpochLimit => "epoch_limit",
            StopReason::Goal => "goal",
            StopReason::MinGradient => "min_gradient",
            StopReason::MuMax => "mu_max",
            StopReason::ValidationFail => "validation_failures",
        }
    }

    /// The one-byte code of this reason in a weight blob (stable; see `BLOB.md`).
    pub const fn code(self) -> u8 {
        match self {
            StopReason::Unknown => 0,
            StopReason::EpochLimit => 1,
            StopReason::Goal => 2,
            StopReason::MinGradient => 3,
            StopReason::MuMax => 4,
            StopReason::ValidationFail => 5,
        }
    }

    /// The reason with blob code `code`, if any.
    pub const fn from_code(code: u32) -> Option<StopReason> {
        match code {
            0 => Some(StopReason::Unknown),
            1 => Some(StopReason::EpochLimit),
            2 => Some(StopReason::Goal),
            3 => Some(StopReason::MinGradient),
            4 => Some(StopReason::MuMax),
            5 => Some(StopReason::ValidationFail),
            _ => None,
        }
    }
}

/// Whether `byte` may appear in a plant-preset label (printable ASCII).
const fn is_label_byte(byte: u8) -> bool {
    matches!(byte, 0x20..=0x7E)
}

/// Sets `out` to `bytes` if they are at most 16 printable ASCII bytes (no UTF-8 tables needed to check that);
/// otherwise returns false, `out` holding some prefix of them. Fills the label in place (no label-sized copy).
pub(crate) fn set_ascii_label(out: &mut PlantPresetLabel, bytes: &[u8]) -> bool {
    out.clear();
    for &byte in bytes {
        if !is_label_byte(byte) || out.push(char::from(byte)).is_err() {
            return false;
        }
    }
    true
}

impl Provenance {
    /// All zeros, an empty label, [`StopReason::Unknown`]: the same as `Default`, usable in `const` and `static`.
    pub const fn empty() -> Self {
        Provenance {
            seed: 0,
            babbling_seconds: 0.0,
            plant_preset: PlantPresetLabel::new(),
            training_mse_rad2: 0.0,
            validation_mse_rad2: 0.0,
            test_mse_rad2: 0.0,
            epochs_run: 0,
            best_epoch: 0,
            stop_reason: StopReason::Unknown,
            training_mode: 0,
        }
    }

    /// A plant-preset label from `label`: [`BlobError::LabelTooLong`] beyond [`PLANT_PRESET_CAPACITY`] bytes,
    /// [`BlobError::InvalidLabel`] for anything but printable ASCII.
    pub fn preset_label(label: &str) -> Result<PlantPresetLabel, BlobError> {
        if label.len() > PLANT_PRESET_CAPACITY {
            return Err(BlobError::LabelTooLong);
        }
        let mut out = PlantPresetLabel::new();
        if set_ascii_label(&mut out, label.as_bytes()) {
            Ok(out)
        } else {
            Err(BlobError::InvalidLabel)
        }
    }

    /// [`BlobError::InvalidLabel`] unless the plant-preset label is printable ASCII (what the encoder checks).
    pub fn validate(&self) -> Result<(), BlobError> {
        if self.plant_preset.bytes().all(is_label_byte) {
            Ok(())
        } else {
            Err(BlobError::InvalidLabel)
        }
    }
}
