//! What a firmware was built as: its board, the estimator's tanh kernel, the sensory set it is wired to read and
//! the protocol it speaks ([`FirmwareBuild`], sent in every [`crate::Reply::Status`]), so that a host never
//! compares one build against another.
//!
//! The sensory set is chosen at build time with one of the features `set-all-available`, `set-all-motor`,
//! `set-motor-pos-vel` (the bio-inspired set without any of them): a firmware reads the sensors it is wired to, and
//! a blob for another set is refused at boot and at `UpdateCommit` ([`crate::BlobFault::WrongSensorySet`]).

use estimator::SensorySet;

use crate::signing::UpdatePolicy;
use serde::{Deserialize, Serialize};

#[cfg(any(
    all(feature = "set-all-available", feature = "set-all-motor"),
    all(feature = "set-all-available", feature = "set-motor-pos-vel"),
    all(feature = "set-all-motor", feature = "set-motor-pos-vel"),
))]
compile_error!("choose at most one of the features set-all-available, set-all-motor, set-motor-pos-vel");

/// The sensory set this firmware reads (a build-time choice; the bio-inspired set by default, SPEC §5.3).
pub const SENSORY_SET: SensorySet = if cfg!(feature = "set-all-available") {
    SensorySet::AllAvailable
} else if cfg!(feature = "set-all-motor") {
    SensorySet::AllMotor
} else if cfg!(feature = "set-motor-pos-vel") {
    SensorySet::MotorPosVel
} else {
    SensorySet::BioInspired
};

/// The version of the link protocol (`crate::protocol`); raised whenever a message's layout changes.
pub const PROTOCOL_VERSION: u16 = 4;

/// The board a firmware was built for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[non_exhaustive]
pub enum Board {
    /// QEMU's `mps2-an386` (Cortex-M4F).
    Mps2An386,
    /// QEMU's `mps2-an505` (Cortex-M33).
    Mps2An505,
    /// QEMU's `microbit` (nRF51822, Cortex-M0, no FPU).
    Microbit,
    /// QEMU's `netduinoplus2` (STM32F405, Cortex-M4F).
    NetduinoPlus2,
    /// ST's B-G431B-ESC1 (STM32G431, Cortex-M4F).
    Stm32G431,
    /// No board: the portable core on a host (unit tests, simulations).
    Host,
}

impl Board {
    /// The board's name as the documentation and the harness spell it.
    pub const fn name(self) -> &'static str {
        match self {
            Board::Mps2An386 => "mps2-an386",
            Board::Mps2An505 => "mps2-an505",
            Board::Microbit => "microbit",
            Board::NetduinoPlus2 => "netduinoplus2",
            Board::Stm32G431 => "stm32g431",
            Board::Host => "host",
        }
    }
}

/// Which tanh the estimator evaluates the hidden layer with: since issue #29 always its rational approximation
/// (`estimator::math::tanh`), so a host compares a firmware that reports another with nothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TanhKernel {
    /// libm's `tanhf` (musl's algorithm): what a firmware built before issue #29 without the estimator's former
    /// `fast-tanh` feature ran. No build of this core reports it.
    Libm,
    /// The estimator's rational approximation, the network's one activation.
    Rational,
}

impl TanhKernel {
    /// The kernel every build of the estimator uses.
    pub const BUILT: TanhKernel = TanhKernel::Rational;

    /// The kernel's name.
    pub const fn name(self) -> &'static str {
        match self {
            TanhKernel::Libm => "libm",
            TanhKernel::Rational => "rational",
        }
    }
}

/// What a firmware was built as ([`crate::Reply::Status`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct FirmwareBuild {
    /// [`PROTOCOL_VERSION`] of the firmware.
    pub protocol_version: u16,
    /// The board.
    pub board: Board,
    /// The estimator's tanh kernel.
    pub tanh: TanhKernel,
    /// The sensory set it reads (`SensorySet::code`).
    pub sensory_set: u8,
    /// The most hidden units its model storage holds.
    pub max_hidden: u8,
    /// The rate of its fixed-rate control task (Hz), 0 for a firmware that estimates in its link loop.
    pub control_rate_hz: u16,
    /// How many public keys it accepts signed images from (`crate::signing`); 0: it accepts unsigned blobs.
    pub trusted_keys: u8,
    /// Whether it accepts an older rollback version than its running model's (always, with no trusted key).
    pub allows_rollback: bool,
}

impl FirmwareBuild {
    /// This build of the core on `board`.
    pub const fn for_board(board: Board) -> FirmwareBuild {
        FirmwareBuild {
            protocol_version: PROTOCOL_VERSION,
            board,
            tanh: TanhKernel::BUILT,
            sensory_set: SENSORY_SET.code(),
            max_hidden: crate::MAX_HIDDEN as u8,
            control_rate_hz: 0,
            trusted_keys: UpdatePolicy::BUILT.trusted_key_count() as u8,
            allows_rollback: UpdatePolicy::BUILT.allows_rollback(),
        }
    }

    /// The same build checking updates by `policy`.
    pub const fn with_policy(self, policy: &UpdatePolicy) -> FirmwareBuild {
        FirmwareBuild {
            trusted_keys: policy.trusted_key_count() as u8,
            allows_rollback: policy.allows_rollback(),
            ..self
        }
    }

    /// The same build with a control task at `rate_hz`.
    pub const fn with_control_task(self, rate_hz: u16) -> FirmwareBuild {
        FirmwareBuild {
            control_rate_hz: rate_hz,
            ..self
        }
    }
}
