//! The simulated plant of insideOut: a pendulum driven by two motors through exponential tendons (SPEC §1–§5).
//!
//! One file per concern: [`plant`] (parameters, tension law, equations of motion), [`effects`] (friction,
//! tendon damping, backlash and creep of a real plant; off by default), [`integrate`] (Euler, RK4,
//! hard stops), [`babbling`] (motor babbling), [`controller`] (feedback linearisation), [`trajectory`]
//! (reference trajectories), [`movement`] (the four test movements), [`signals`] (sensory signals,
//! [`Recording`]), [`table`] (CSV), [`error`], [`math`] (portable `libm` functions).
//!
//! Conventions: x1 = π is upright, the hard stops are at π/2 and 3π/2; every random draw comes from a
//! `ChaCha8Rng` seeded with the configuration's `seed`, so the same seed gives bit-identical data.
//!
//! ```
//! use host_sim::{babble, simulate_movement, BabblingConfig, Movement, MovementConfig, Signal};
//!
//! let babbling = babble(&BabblingConfig { duration_s: 5.0, seed: 1, ..BabblingConfig::default() })?;
//! assert_eq!(babbling.recording.len(), 5001);
//! assert_eq!(babbling.recording.signal(Signal::Tendon1Tension).len(), 5001);
//! # Ok::<(), host_sim::SimError>(())
//! ```
#![deny(missing_docs)]
#![deny(unsafe_code)]

pub mod babbling;
pub mod closed_loop;
pub mod controller;
pub mod effects;
pub mod error;
pub mod integrate;
pub mod math;
pub mod movement;
pub mod plant;
pub mod sensors;
pub mod signals;
pub mod table;
pub mod trajectory;

pub use babbling::{babble, Babbling, BabblingConfig};
pub use closed_loop::{
    reads_tensions, simulate_closed_loop, simulate_with_controller, simulate_with_remote_controller,
    ClosedLoopConfig, ClosedLoopRun, ControllerTensions, EarlyEnd, Feedback, JointAngleEstimator,
    JointStateFilter, LoopEnd, LoopFeedback, MissingLoadCells, PortableController, Precision,
    RemoteController, TensionRates,
};
pub use controller::{FblController, FblGains};
pub use effects::{
    DriftShape, EffectState, JointFriction, MotorBacklash, PlantEffects, PlantEffectsPreset,
    PlantEffectsSpecError, TendonDrift, TendonViscoelasticity,
};
pub use error::{SimError, TableError};
pub use estimator::{SensorySet, Signal, JOINT_ANGLE_COLUMN};
pub use insideout_control as control;
pub use integrate::Integrator;
pub use movement::{simulate_movement, Movement, MovementConfig, MovementRun, UnknownMovement};
pub use plant::{MotorDampingPreset, Plant, PlantParams, PlantPreset, State, TendonPreset, UnknownPreset};
pub use sensors::{derived_from, derived_rate, SensorModel, SensorNoise, SensorPreset, SensorStream};
pub use signals::{gradient, Recording};
pub use table::SignalTable;
