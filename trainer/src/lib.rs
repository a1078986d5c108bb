//! Levenberg–Marquardt training and evaluation of the insideOut estimator (SPEC §6), as a library.
//!
//! From babbling to blob: [`pipeline::babble_for`] (host-sim) → [`data::TrainingData`] (mapminmax, 70/15/15 split)
//! → [`init`] → [`lm::train`] (on a [`network::Mlp`]) → [`model::F64Network::encode`] (the blob, decoded back as
//! the MCU's f32 [`model::HostModel`]) → [`evaluate`] on the test movements. [`pipeline::train_model`] runs the
//! whole chain for one network; [`recorded::LogData`] and [`pipeline::train_on_signals`] train on a recorded log. [`closed_loop::compare`] controls a test movement
//! on a blob's estimate. Nothing here writes files, parses arguments or draws: that is the `insideout`
//! command's (`trainer/cli`). See `trainer/README.md`.

pub mod closed_loop;
pub mod data;
pub mod evaluate;
pub mod init;
pub mod lm;
pub mod metrics;
pub mod model;
pub mod network;
pub mod pipeline;
pub mod recorded;
pub mod seeds;
pub mod signing;

pub use model::{F64Network, HostModel, HostNetwork, HOST_MAX_HIDDEN};
pub use pipeline::{PipelineError, TrainRequest, TrainedModel};
