//! The firmware variants the HIL harness runs ([`FirmwareSpec`]: board, application, tanh kernel, sensory set), the
//! boards it runs them on ([`HilBoard`]), and how it builds and keeps each one ([`Firmware::build`]).

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::Mutex;

use firmware_example::WEIGHT_BLOB_ADDRESS;

use crate::{workspace_root, HarnessError, FIRMWARE_ELF_ENV};

/// A board the harness runs under QEMU: its crate, Rust target, QEMU machine and memory map.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum HilBoard {
    /// `mps2-an386` (Cortex-M4F): `firmware-example/boards/mps2-an386`.
    Mps2An386,
    /// `mps2-an505` (Cortex-M33): `firmware-example/boards/mps2-an505`.
    Mps2An505,
    /// `microbit` (nRF51822, Cortex-M0 without an FPU): `firmware-example/boards/microbit`.
    Microbit,
    /// `netduinoplus2` (STM32F405, Cortex-M4F): `firmware-example/boards/netduinoplus2`.
    NetduinoPlus2,
}

/// The environment variable that picks the board of the HIL tests (`mps2-an386` unless set).
pub const HIL_BOARD_ENV: &str = "INSIDEOUT_HIL_BOARD";

impl HilBoard {
    /// Every board the harness runs.
    pub const ALL: [HilBoard; 4] = [
        HilBoard::Mps2An386,
        HilBoard::Mps2An505,
        HilBoard::Microbit,
        HilBoard::NetduinoPlus2,
    ];

    /// The board the HIL tests run on: `$INSIDEOUT_HIL_BOARD` (a board's name), else `mps2-an386`.
    pub fn from_env() -> Result<HilBoard, HarnessError> {
        match std::env::var(HIL_BOARD_ENV) {
            Err(_) => Ok(HilBoard::Mps2An386),
            Ok(name) => HilBoard::ALL
                .into_iter()
                .find(|b| b.name() == name)
                .ok_or_else(|| HarnessError::FirmwareUnavailable {
                    message: format!(
                        "{HIL_BOARD_ENV}={name} is not a board the harness knows (one of: {})",
                        HilBoard::ALL.map(HilBoard::name).join(", ")
                    ),
                }),
        }
    }

    /// The board as the firmware names itself.
    pub fn id(self) -> firmware_example::Board {
        match self {
            HilBoard::Mps2An386 => firmware_example::Board::Mps2An386,
            HilBoard::Mps2An505 => firmware_example::Board::Mps2An505,
            HilBoard::Microbit => firmware_example::Board::Microbit,
            HilBoard::NetduinoPlus2 => firmware_example::Board::NetduinoPlus2,
        }
    }

    /// Its name (the QEMU machine's).
    pub fn name(self) -> &'static str {
        self.id().name()
    }

    /// The board crate.
    pub fn crate_name(self) -> String {
        format!("board-{}", self.name())
    }

    /// The Rust target the board builds for.
    pub fn target(self) -> &'static str {
        match self {
            HilBoard::Mps2An386 | HilBoard::NetduinoPlus2 => "thumbv7em-none-eabihf",
            HilBoard::Mps2An505 => "thumbv8m.main-none-eabihf",
            HilBoard::Microbit => "thumbv6m-none-eabi",
        }
    }

    /// QEMU's `-machine` and, where the machine takes one, `-cpu`.
    pub fn machine(self) -> (&'static str, Option<&'static str>) {
        match self {
            HilBoard::Mps2An386 => ("mps2-an386", Some("cortex-m4")),
            HilBoard::Mps2An505 => ("mps2-an505", None),
            HilBoard::Microbit => ("microbit", None),
            HilBoard::NetduinoPlus2 => ("netduinoplus2", None),
        }
    }

    /// Where slot A (the weight blob a flasher writes) starts (the board's memory.x `BLOB`).
    pub fn blob_address(self) -> u32 {
        match self {
            HilBoard::Mps2An386 => WEIGHT_BLOB_ADDRESS,
            HilBoard::Mps2An505 => 0x1001_0000,
            HilBoard::Microbit => 0x0001_0000,
            HilBoard::NetduinoPlus2 => 0x0800_C000,
        }
    }

    /// Whether the board's RTIC firmware with a control task (`board-…-control`) runs under QEMU: mps2-an386's.
    /// netduinoplus2 has one too, built for the real chip's TIM2; QEMU 7.2's STM32F2xx timer model re-arms its
    /// alarm at the current time plus the absolute time of the next hit (`stm32f2xx_timer_set_alarm`), so it never
    /// raises a periodic update interrupt, and that firmware is built and sized, not run.
    pub fn has_control_task(self) -> bool {
        matches!(self, HilBoard::Mps2An386)
    }

    /// Whether QEMU models the board's flash writes, so that weight updates can be tested (netduinoplus2: its
    /// flash is ROM to the CPU and its flash controller is not modelled).
    pub fn updates_in_qemu(self) -> bool {
        !matches!(self, HilBoard::NetduinoPlus2)
    }
}

/// One firmware variant: a board, its application and the sensory set it reads (every build runs the estimator's
/// one tanh).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FirmwareSpec {
    /// The board.
    pub board: HilBoard,
    /// The RTIC firmware with the 1 kHz control task (`board-…-control`) rather than the one-loop firmware.
    pub control_task: bool,
    /// The sensory set it is built to read.
    pub sensory_set: estimator::SensorySet,
    /// Built with `signed-updates`, trusting the test key [`crate::fixtures::TEST_SIGNING_SECRET`]'s public key
    /// only (and refusing rollbacks).
    pub signed: bool,
}

/// The environment variable that picks the control-task firmware for the HIL tests (`1`) where the board has one.
pub const HIL_CONTROL_ENV: &str = "INSIDEOUT_HIL_CONTROL";

impl FirmwareSpec {
    /// The variant the HIL tests compare against: the bio-inspired set, on the board of [`HilBoard::from_env`].
    pub fn for_host() -> Result<FirmwareSpec, HarnessError> {
        let board = HilBoard::from_env()?;
        let control_task = std::env::var(HIL_CONTROL_ENV).is_ok_and(|v| v == "1");
        if control_task && !board.has_control_task() {
            return Err(HarnessError::FirmwareUnavailable {
                message: format!(
                    "{HIL_CONTROL_ENV}=1: the {} board has no control-task firmware",
                    board.name()
                ),
            });
        }
        Ok(FirmwareSpec {
            board,
            control_task,
            sensory_set: estimator::SensorySet::BioInspired,
            signed: false,
        })
    }

    /// The binary of the board crate.
    pub fn binary(&self) -> String {
        if self.control_task {
            format!("{}-control", self.board.crate_name())
        } else {
            self.board.crate_name()
        }
    }

    /// The same variant reading `set`.
    pub fn with_set(self, set: estimator::SensorySet) -> FirmwareSpec {
        FirmwareSpec {
            sensory_set: set,
            ..self
        }
    }

    /// The same variant built with `signed-updates` and the test key.
    pub fn signed(self) -> FirmwareSpec {
        FirmwareSpec { signed: true, ..self }
    }

    /// The cargo features of the board crate that build this variant.
    pub fn features(&self) -> Vec<&'static str> {
        let mut features = vec!["semihosting"];
        if self.signed {
            features.push("signed-updates");
        }
        match self.sensory_set {
            estimator::SensorySet::BioInspired => {}
            estimator::SensorySet::AllAvailable => features.push("set-all-available"),
            estimator::SensorySet::AllMotor => features.push("set-all-motor"),
            estimator::SensorySet::MotorPosVel => features.push("set-motor-pos-vel"),
            // A set newer than this harness: built as the default, which the boot status then refuses.
            _ => {}
        }
        features
    }

    /// A name for this variant's ELF (`mps2-an386-bio`, `mps2-an386-control-bio`).
    pub fn label(&self) -> String {
        format!(
            "{}{}-{}{}",
            self.board.name(),
            if self.control_task { "-control" } else { "" },
            self.sensory_set.cli_name(),
            if self.signed { "-signed" } else { "" }
        )
    }

    /// What the firmware must report in its `Status` to be this variant.
    pub fn expected_build(&self) -> firmware_example::FirmwareBuild {
        firmware_example::FirmwareBuild {
            sensory_set: self.sensory_set.code(),
            control_rate_hz: if self.control_task { 1000 } else { 0 },
            trusted_keys: u8::from(self.signed),
            allows_rollback: !self.signed,
            ..firmware_example::FirmwareBuild::for_board(self.board.id())
        }
    }
}

/// A firmware build to run, and the variant it must be (checked against its boot `Status`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Firmware {
    /// The firmware ELF (for `qemu-system-arm -kernel`).
    pub elf: PathBuf,
    /// The variant it was built as.
    pub spec: FirmwareSpec,
}

/// Serialises the harness's nested builds within one test process.
static BUILD_LOCK: Mutex<()> = Mutex::new(());

impl Firmware {
    /// The firmware at `elf`, which must be the variant `spec` (a session refuses it otherwise).
    pub fn from_elf(elf: impl Into<PathBuf>, spec: FirmwareSpec) -> Self {
        Firmware {
            elf: elf.into(),
            spec,
        }
    }

    /// The firmware the HIL tests run: [`FirmwareSpec::for_host`], built as [`Firmware::build`] says, or
    /// `$INSIDEOUT_FIRMWARE_ELF` (checked against the variant when a session boots it).
    pub fn locate() -> Result<Firmware, HarnessError> {
        Self::for_spec(FirmwareSpec::for_host()?)
    }

    /// The firmware of variant `spec`: `$INSIDEOUT_FIRMWARE_ELF` if set (a session refuses it unless it reports
    /// `spec`), else [`Firmware::build`].
    pub fn for_spec(spec: FirmwareSpec) -> Result<Firmware, HarnessError> {
        if let Some(elf) = std::env::var_os(FIRMWARE_ELF_ENV) {
            let elf = PathBuf::from(elf);
            if elf.is_file() {
                return Ok(Firmware { elf, spec });
            }
            return Err(HarnessError::FirmwareUnavailable {
                message: format!("{FIRMWARE_ELF_ENV}={} is not a file", elf.display()),
            });
        }
        Self::build(spec)
    }

    /// Builds variant `spec` with a nested cargo (`cargo build -p board-… --profile firmware --target …
    /// --features …`) into the target directory `target/hil-firmware` (its own, so that it never waits on the
    /// outer build's lock; cargo rebuilds only what changed) and keeps the ELF under a name of its own,
    /// `target/hil-firmware/elf/<board>-<set>`, so that no variant is ever run as another.
    pub fn build(spec: FirmwareSpec) -> Result<Firmware, HarnessError> {
        let _guard = BUILD_LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        let target_dir = hil_target_dir();
        let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
        let board = spec.board;
        let features = spec.features().join(",");
        let output = Command::new(cargo)
            .current_dir(workspace_root())
            .args([
                "build",
                "--locked",
                "-q",
                "-p",
                &board.crate_name(),
                "--profile",
                "firmware",
            ])
            .args([
                "--target",
                board.target(),
                "--no-default-features",
                "--features",
                &features,
            ])
            .env("CARGO_TARGET_DIR", &target_dir)
            .env(
                "INSIDEOUT_UPDATE_KEYS",
                if spec.signed {
                    crate::fixtures::test_signing_public_key_hex()
                } else {
                    String::new()
                },
            )
            .stdin(Stdio::null())
            .output();
        let built = target_dir
            .join(board.target())
            .join("firmware")
            .join(spec.binary());
        let failure = |what: String| HarnessError::FirmwareUnavailable {
            message: format!(
                "building the {} firmware failed ({what}): `rustup target add {}` (./ci.sh does), then \
                 `cargo build -p {} --bin {} --profile firmware --target {} --features {features}`",
                spec.label(),
                board.target(),
                board.crate_name(),
                spec.binary(),
                board.target()
            ),
        };
        match output {
            Ok(out) if out.status.success() && built.is_file() => {}
            Ok(out) => return Err(failure(String::from_utf8_lossy(&out.stderr).trim().to_string())),
            Err(e) => return Err(failure(e.to_string())),
        }
        let elf = target_dir.join("elf").join(spec.label());
        std::fs::create_dir_all(target_dir.join("elf"))?;
        // Copy to a temporary name, then rename: a reader never sees half an ELF.
        let partial = elf.with_extension("partial");
        std::fs::copy(&built, &partial)?;
        std::fs::rename(&partial, &elf)?;
        Ok(Firmware { elf, spec })
    }
}

/// The harness's own target directory: `$INSIDEOUT_HIL_TARGET_DIR`, else `target/hil-firmware` in the workspace.
pub fn hil_target_dir() -> PathBuf {
    std::env::var_os("INSIDEOUT_HIL_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace_root().join("target").join("hil-firmware"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_variant_has_its_own_elf_name_features_and_expected_build() {
        let base = FirmwareSpec {
            board: HilBoard::Microbit,
            control_task: false,
            sensory_set: estimator::SensorySet::BioInspired,
            signed: false,
        };
        let control = FirmwareSpec {
            board: HilBoard::Mps2An386,
            control_task: true,
            ..base
        };
        let motor = base.with_set(estimator::SensorySet::MotorPosVel);
        let signed = base.signed();
        let labels = [base.label(), control.label(), motor.label(), signed.label()];
        assert_eq!(
            labels,
            [
                "microbit-bio",
                "mps2-an386-control-bio",
                "microbit-motor-pos-vel",
                "microbit-bio-signed"
            ]
        );
        assert_eq!(base.features(), ["semihosting"]);
        assert_eq!(motor.features(), ["semihosting", "set-motor-pos-vel"]);
        assert_eq!(signed.features(), ["semihosting", "signed-updates"]);
        assert_eq!(signed.expected_build().trusted_keys, 1);
        assert_eq!(base.expected_build().trusted_keys, 0);
        assert_eq!(base.expected_build().tanh, firmware_example::TanhKernel::Rational);
        assert_eq!(control.expected_build().control_rate_hz, 1000);
        assert_eq!(
            motor.expected_build().sensory_set,
            estimator::SensorySet::MotorPosVel.code()
        );
        assert_eq!(base.expected_build().board, firmware_example::Board::Microbit);
        for board in HilBoard::ALL {
            assert_eq!(board.crate_name(), format!("board-{}", board.name()));
            assert!(
                workspace_root()
                    .join("firmware-example/boards")
                    .join(board.name())
                    .join("Cargo.toml")
                    .is_file(),
                "{board:?} has no crate"
            );
        }
    }
}
