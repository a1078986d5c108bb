//! Where a network came from: the facts a user needs to trust (or reproduce) it, stored in every weight blob.

use serde::{Deserialize, Serialize};

use crate::error::BlobError;

/// Most bytes of UTF-8 in [`Provenance::plant_preset`].
pub const PLANT_PRESET_CAPACITY: usize = 16;

/// The plant-preset label: a short UTF-8 string of at most [`PLANT_PRESET_CAPACITY`] bytes.
pub type PlantPresetLabel = heapless::String<PLANT_PRESET_CAPACITY>;

/// How Levenberg–Marquardt training stopped (SPEC §6.8). Stored as one byte (its code) in the blob.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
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
    ValidationFail,
}

/// Provenance of a trained network (blob format version 1). Every field is fixed-size, so it costs the same in any
/// build; in the blob it takes 28–53 bytes.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Provenance {
    /// The trial's seed: babbling, data division and initialisation all derive from it (SPEC §9.4, §9.23).
    pub seed: u64,
    /// Duration of the motor babbling the network was trained on (s; SPEC §4).
    pub babbling_seconds: f32,
    /// The plant preset the babbling ran on, e.g. `low` or `kT1_bm2` (SPEC §9.19); at most 16 bytes.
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

impl Provenance {
    /// A plant-preset label from `label`; [`BlobError::LabelTooLong`] if it exceeds [`PLANT_PRESET_CAPACITY`] bytes.
    pub fn preset_label(label: &str) -> Result<PlantPresetLabel, BlobError> {
        let mut out = PlantPresetLabel::new();
        out.push_str(label).map_err(|()| BlobError::LabelTooLong)?;
        Ok(out)
    }
}
