//! `insideout sweep` and `insideout report`: the paper's five experiments (SPEC §7), resumable and shardable.

pub mod cli;
pub mod paper;
pub mod plan;
pub mod plots;
pub mod report;
pub mod run;
pub mod summary;

pub use plan::{
    movement_seed, trial_seed, Experiment, Shard, SweepError, SweepPlan, SweepValue, Task, TrialResult,
};
