//! Reading a user's log through a column map: names, units, offsets.

use super::*;

/// How one signal is read from a user's log column: physical value = raw × factor + `offset`, the factor given by at
/// most one of `unit`, `counts_per_rev` or `gain` (1 without any).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColumnSource {
    /// The column's name in the user's CSV header.
    pub column: String,
    /// A named unit converted to the signal's SI unit: `deg` → rad, `rpm` → rad/s, `deg_per_s` → rad/s, `ms` → s,
    /// `kN` → N, or the SI unit itself (`rad`, `rad_per_s`, `s`, `N`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    /// Encoder counts per revolution: raw counts → rad (or counts/s → rad/s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub counts_per_rev: Option<f64>,
    /// A plain factor, e.g. a load cell's N per ADC count.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gain: Option<f64>,
    /// Added after the factor, in the signal's unit (e.g. a load cell's zero offset in N, or π for a joint angle
    /// measured from upright).
    #[serde(default)]
    pub offset: f64,
}

/// What a `unit` names, as a factor to the SI unit.
pub(super) fn unit_factor(unit: &str) -> Option<f64> {
    Some(match unit {
        "rad" | "rad_per_s" | "s" | "N" | "n" => 1.0,
        "deg" | "deg_per_s" => std::f64::consts::PI / 180.0,
        "rpm" => 2.0 * std::f64::consts::PI / 60.0,
        "ms" => 1e-3,
        "kN" => 1e3,
        _ => return None,
    })
}

/// A map from the simulator's column names (`time_s`, `joint_angle_rad`, the twelve signal columns such as
/// `motor1_angle_rad`, and `exclude`) to the user's columns and their unit conversions. Read from JSON by the
/// command line (`--map FILE.json`): `{"time_s": {"column": "t", "unit": "ms"}, "motor1_angle_rad": {"column":
/// "enc1", "counts_per_rev": 4096}, …}`. Columns the map does not name are taken as they are.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(transparent)]
pub struct ColumnMap {
    /// Simulator column name → its source.
    pub columns: std::collections::BTreeMap<String, ColumnSource>,
}

/// Why a column map cannot be read or applied. Every variant names the map file.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum MapError {
    /// The map file cannot be read or is no column map (JSON, or TOML for a `.toml` file).
    Unreadable {
        /// The map file.
        map: PathBuf,
        /// What is wrong (the I/O or parse error).
        reason: String,
    },
    /// A key is no simulator column.
    UnknownSignal {
        /// The map file.
        map: PathBuf,
        /// The key.
        key: String,
    },
    /// An entry gives more than one of `unit`, `counts_per_rev`, `gain`, or a value that is not usable.
    BadConversion {
        /// The map file.
        map: PathBuf,
        /// The entry's key.
        key: String,
        /// What is wrong.
        reason: String,
    },
    /// The log has no column the map names.
    MissingColumn {
        /// The map file.
        map: PathBuf,
        /// The log file.
        log: PathBuf,
        /// The entry's key.
        key: String,
        /// The column the map names.
        column: String,
    },
}

impl fmt::Display for MapError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MapError::Unreadable { map, reason } => write!(f, "{}: {reason}", map.display()),
            MapError::UnknownSignal { map, key } => write!(
                f,
                "{}: `{key}` is no signal; map the simulator's columns: {}, {}, {}, {EXCLUDE_COLUMN}",
                map.display(),
                TIME_COLUMN,
                JOINT_ANGLE_COLUMN,
                Signal::ALL.map(|s| s.column_name()).join(", ")
            ),
            MapError::BadConversion { map, key, reason } => write!(f, "{}: `{key}`: {reason}", map.display()),
            MapError::MissingColumn {
                map,
                log,
                key,
                column,
            } => write!(
                f,
                "{}: `{key}` is read from column `{column}`, which {} does not have",
                map.display(),
                log.display()
            ),
        }
    }
}

impl std::error::Error for MapError {}

impl ColumnMap {
    /// Reads a map file: TOML when its name ends in `.toml` (a table per signal: `[motor1_angle_rad]` with
    /// `column = "enc1"`, `counts_per_rev = 4096`), JSON otherwise (`{"motor1_angle_rad": {"column": "enc1", …}}`).
    pub fn read(path: &Path) -> Result<ColumnMap, MapError> {
        let unreadable = |reason: String| MapError::Unreadable {
            map: path.to_path_buf(),
            reason,
        };
        let text = std::fs::read_to_string(path).map_err(|e| unreadable(format!("cannot read it ({e})")))?;
        let is_toml = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("toml"));
        let parsed = if is_toml {
            toml::from_str(&text).map_err(|e| e.to_string())
        } else {
            serde_json::from_str(&text).map_err(|e| e.to_string())
        };
        parsed.map_err(|e| {
            unreadable(format!(
                "not a column map ({}: {}); see `insideout train --help`",
                if is_toml { "TOML" } else { "JSON" },
                e.trim_end()
            ))
        })
    }

    /// The factor of one entry, checked.
    fn factor(&self, map: &Path, key: &str, source: &ColumnSource) -> Result<f64, MapError> {
        let bad = |reason: String| MapError::BadConversion {
            map: map.to_path_buf(),
            key: key.to_string(),
            reason,
        };
        let given = [
            source.unit.is_some(),
            source.counts_per_rev.is_some(),
            source.gain.is_some(),
        ];
        if given.iter().filter(|&&g| g).count() > 1 {
            return Err(bad(
                "give at most one of unit, counts_per_rev and gain".to_string()
            ));
        }
        if !source.offset.is_finite() {
            return Err(bad(format!("offset {} is not a finite number", source.offset)));
        }
        let factor = match (&source.unit, source.counts_per_rev, source.gain) {
            (Some(unit), _, _) => unit_factor(unit).ok_or_else(|| {
                bad(format!(
                    "unknown unit {unit:?} (rad, deg, rad_per_s, deg_per_s, rpm, s, ms, N, kN)"
                ))
            })?,
            (_, Some(cpr), _) if cpr.is_finite() && cpr > 0.0 => 2.0 * std::f64::consts::PI / cpr,
            (_, Some(cpr), _) => return Err(bad(format!("counts_per_rev {cpr} must be positive"))),
            (_, _, Some(gain)) if gain.is_finite() && gain != 0.0 => gain,
            (_, _, Some(gain)) => return Err(bad(format!("gain {gain} must be finite and non-zero"))),
            _ => 1.0,
        };
        Ok(factor)
    }

    /// The log `table` (read from `log`) with the mapped columns converted and renamed to the simulator's names;
    /// `map` only names the map file in errors. Unmapped columns are kept as they are, unless a mapped signal
    /// takes their name.
    pub fn apply(&self, map: &Path, log: &Path, table: &SignalTable) -> Result<SignalTable, MapError> {
        let known = |key: &str| {
            key == TIME_COLUMN
                || key == JOINT_ANGLE_COLUMN
                || key == EXCLUDE_COLUMN
                || Signal::ALL.iter().any(|s| s.column_name() == key)
        };
        let mut columns: Vec<(String, Vec<f64>)> = Vec::new();
        for (key, source) in &self.columns {
            if !known(key) {
                return Err(MapError::UnknownSignal {
                    map: map.to_path_buf(),
                    key: key.clone(),
                });
            }
            let factor = self.factor(map, key, source)?;
            let raw = table
                .column(&source.column)
                .ok_or_else(|| MapError::MissingColumn {
                    map: map.to_path_buf(),
                    log: log.to_path_buf(),
                    key: key.clone(),
                    column: source.column.clone(),
                })?;
            columns.push((
                key.clone(),
                raw.iter().map(|&v| v * factor + source.offset).collect(),
            ));
        }
        for name in table.names() {
            let taken = self.columns.contains_key(name);
            let used_as_source = self.columns.values().any(|s| &s.column == name);
            if !taken && !used_as_source {
                columns.push((name.clone(), table.column(name).unwrap_or_default().to_vec()));
            }
        }
        SignalTable::from_columns(columns).map_err(|e| MapError::BadConversion {
            map: map.to_path_buf(),
            key: String::new(),
            reason: e.to_string(),
        })
    }
}
