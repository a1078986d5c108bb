//! Levenberg–Marquardt training and evaluation of the insideOut estimator (SPEC §6).

pub mod data;
pub mod init;
pub mod lm;
pub mod network;

pub mod evaluate;
pub mod export;
pub mod output;
pub mod pipeline;
pub mod plots;
pub mod report;
pub mod sweep;
