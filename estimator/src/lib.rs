//! `estimator`: estimate a tendon-driven joint's angle from motor and tendon signals, without a joint sensor.
//!
//! This crate is the contract every other crate of the workspace speaks: `#![no_std]`, no heap, no panics.
//! It holds the sensory-set definitions ([`SensorySet`], [`Signal`]).
#![cfg_attr(not(test), no_std)]
#![deny(missing_docs)]
#![deny(unsafe_code)]

pub mod sensory;

pub use sensory::{Signal, SensorySet, JOINT_ANGLE_COLUMN};
