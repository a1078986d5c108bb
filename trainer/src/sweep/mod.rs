//! `insideout sweep` and `insideout report`: the paper's five experiments (SPEC §7), resumable and shardable.

pub mod paper;
pub mod plan;
pub mod summary;

pub use plan::{
    movement_seed, trial_seed, Experiment, PlantDamping, PlantTendon, Shard, SweepError, SweepPlan, SweepValue, Task,
    TrialResult,
};
