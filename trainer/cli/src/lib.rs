//! The library half of the `insideout` command: everything that writes files, draws or reports, over the
//! `trainer` library. The binary (`main.rs`) parses the command line and calls these.
//!
//! - [`job`]: the main job (train one network, score it, write its outputs); [`job_report`]: its `report.json`.
//! - [`export`]: a blob as JSON, a C header or a C estimator.
//! - [`closed_loop`]: a test movement controlled on a network's estimate.
//! - [`sweep`]: the paper's five experiments, resumable and shardable, and `insideout report`.
//! - [`output`]: atomic file output; [`plots`]: PNG plots.

pub mod closed_loop;
pub mod export;
pub mod firmware_link;
pub mod flash_update;
pub mod job;
pub mod job_report;
pub mod output;
pub mod plots;
pub mod sweep;
