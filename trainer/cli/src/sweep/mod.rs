//! `insideout sweep` and `insideout report`: the paper's five experiments (SPEC §7), resumable and shardable.
//!
//! - [`plan`]: experiments, values, plans, trial seeds, shards; [`error`]: what stops them.
//! - [`records`]: the per-trial result files; [`run`]: running a plan's trials in parallel; [`claims`]: the claim
//!   files that let several workers share one directory.
//! - [`summary`]: merging trials into mean ± SD rows; [`paper`]: the published values; [`closed_loop_summary`],
//!   [`plant_effects_summary`]: the tables of the closed-loop and plant-effects sweeps.
//! - [`report`]: tables, claims, comparison and `docs/results.md`; [`plots`]: the per-experiment plots.

pub mod claims;
pub mod closed_loop_summary;
pub mod error;
pub mod paper;
pub mod plan;
pub mod plant_effects_summary;
pub mod plots;
pub mod records;
pub mod report;
pub mod run;
pub mod summary;

pub use error::SweepError;
pub use plan::{movement_seed, trial_seed, Experiment, Shard, SweepPlan, SweepValue, Task};
pub use records::TrialResult;
