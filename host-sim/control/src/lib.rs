//! Controllers for the tendon-driven pendulum of insideOut, `no_std`, no heap, generic over the float type
//! ([`Real`]: `f32` on the MCU, `f64` for a reference run of the same code): the host simulator and the firmware's
//! control task run this crate, so the firmware's torques can be predicted bit for bit on the host.
//!
//! - [`FblController`]: the paper's feedback linearisation (SPEC §2), on the tension law or on the load cells;
//! - [`JointTorqueLaw`] over [`split_tensions`] and [`TendonLoopGains`]: PD or sliding-mode joint control, the
//!   joint torque split over the two tendons at the reference's co-contraction, each motor tracking its tension;
//! - [`ControlLoop`]: one control step from the readings and the network's estimate to the torques, with the joint
//!   filter ([`JointFilter`]) and the supervisor ([`SafetyLimits`], [`SafeReason`]).
#![no_std]
#![warn(missing_docs)]

pub mod cocontraction;
pub mod fbl;
pub mod pipeline;
pub mod plant;
pub mod rates;
pub mod real;

pub use cocontraction::{split_tensions, JointTorqueLaw, TendonLoopGains};
pub use fbl::{FblController, FblGains, TensionReadings, PAPER_FBL_GAINS};
pub use pipeline::{
    ControlInput, ControlLaw, ControlLoop, ControlOutput, ControlSettings, ControllerKind, JointFilter,
    JointInput, SafeReason, SafetyLimits, SettingsError, DEFAULT_SAFETY,
};
pub use plant::{PlantConstants, PAPER_PLANT};
pub use rates::{RateFilter, TensionRateState};
pub use real::Real;

/// The joint angle and velocity a controller is fed.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointState<F> {
    /// x1, rad (π = upright; SPEC §1.2).
    pub angle_rad: F,
    /// x2, rad/s.
    pub velocity_rad_per_s: F,
}

/// The motor encoders' readings.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MotorReadings<F> {
    /// x3, x5, rad.
    pub angle_rad: [F; 2],
    /// x4, x6, rad/s.
    pub velocity_rad_per_s: [F; 2],
}

/// The reference at one step: the joint angle and its first four derivatives, the joint stiffness and its first
/// two (SPEC §2.5).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reference<F> {
    /// `[x1d, x1d', x1d'', x1d''', x1d'''']`, rad, rad/s, …
    pub angle_rad: [F; 5],
    /// `[Sd, Sd', Sd'']`, N·m/rad, N·m/rad/s, N·m/rad/s².
    pub stiffness_nm_per_rad: [F; 3],
}

/// A controller cannot compute a torque.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControlFault {
    /// A tendon is slack (E = 0), so the feedback-linearising controller's decoupling matrix is singular
    /// (SPEC §2.4).
    SlackTendon {
        /// 1 or 2.
        tendon: u8,
    },
}

impl core::fmt::Display for ControlFault {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ControlFault::SlackTendon { tendon } => write!(f, "tendon {tendon} is slack"),
        }
    }
}

impl core::error::Error for ControlFault {}
