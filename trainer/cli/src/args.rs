//! The command line: every subcommand's arguments, parsed by clap in one style. Every closed set (sensory set, LM
//! mode, initialisation, tendon and motor-damping preset, movement, experiment) is a `ValueEnum` spelled by its
//! type's own name function, so the command line and the files spell each value the same way.

use std::path::PathBuf;
use std::sync::LazyLock;

use clap::builder::PossibleValue;
use clap::{Args, Parser, Subcommand, ValueEnum};
use estimator::SensorySet;
use host_sim::{MotorDampingPreset, Movement, SensorPreset, TendonPreset};
use insideout_cli::sweep::run::parse_duration;
use insideout_cli::sweep::{Experiment, Shard};
use trainer::init::Initialisation;
use trainer::lm::{JtjEngine, LmMode};
use trainer::pipeline::InputFilterChoice;

/// A `ValueEnum` over a closed set of the workspace (the type's `ALL` list), spelled by `$possible`.
macro_rules! closed_set {
    ($(#[$doc:meta])* $wrapper:ident($ty:ty), $all:expr, |$v:ident| $possible:expr) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub struct $wrapper(pub $ty);

        impl ValueEnum for $wrapper {
            fn value_variants<'a>() -> &'a [Self] {
                static VARIANTS: LazyLock<Vec<$wrapper>> =
                    LazyLock::new(|| $all.into_iter().map($wrapper).collect());
                VARIANTS.as_slice()
            }

            fn to_possible_value(&self) -> Option<PossibleValue> {
                let $v = self.0;
                Some($possible)
            }
        }
    };
}

closed_set!(
    /// `--set`: the sensory set a network reads.
    SetArg(SensorySet),
    SensorySet::ALL,
    |set| {
        let value = PossibleValue::new(set.cli_name()).help(set.paper_name());
        match set {
            SensorySet::MotorPosVel => value.alias("kinapprox"),
            SensorySet::AllMotor => value.alias("allmotor"),
            _ => value,
        }
    }
);
closed_set!(
    /// `--mode`: the LM variant.
    ModeArg(LmMode),
    LmMode::ALL,
    |mode| PossibleValue::new(mode.name()).help(match mode {
        LmMode::TrainLm => "MATLAB trainlm rules (SPEC §6.7–6.8), for parity with the paper",
        LmMode::Fast => "the faster damping update",
    })
);
closed_set!(
    /// `--engine`: how the LM epoch sums JᵀJ.
    EngineArg(JtjEngine),
    JtjEngine::ALL,
    |engine| PossibleValue::new(engine.name()).help(match engine {
        JtjEngine::Blocked => "blocks of Jacobian rows by GEMM (the engine before structured-jtj-2; reproduces its trial files)",
        JtjEngine::Structured => "the distinct products of the Jacobian's structure, register-tiled kernels (default)",
    })
);
closed_set!(
    /// `--init`: the weight initialisation.
    InitArg(Initialisation),
    Initialisation::ALL,
    |init| PossibleValue::new(init.name()).help(match init {
        Initialisation::Uniform => "U[−1, 1] for every weight and bias (SPEC §9.1)",
        Initialisation::NguyenWidrow => "Nguyen–Widrow (SPEC §6.6)",
    })
);
closed_set!(
    /// `--tendon`: the tendon preset (SPEC §1.7).
    TendonArg(TendonPreset),
    TendonPreset::ALL,
    |tendon| PossibleValue::new(tendon.name())
);
closed_set!(
    /// `--motor-damping`: the motor-damping preset (SPEC §1.7).
    DampingArg(MotorDampingPreset),
    MotorDampingPreset::ALL,
    |damping| PossibleValue::new(damping.name())
);
closed_set!(
    /// `--sensors`: the sensor model (host_sim::sensors).
    SensorArg(SensorPreset),
    SensorPreset::ALL,
    |preset| PossibleValue::new(preset.name()).help(match preset {
        SensorPreset::Ideal => "the paper's exact signals",
        SensorPreset::Precise => "14-bit encoders, 0.2 N load-cell noise, 16-bit ADC",
        SensorPreset::Typical => "12-bit encoders, 1 N load-cell noise, 12-bit ADC",
        SensorPreset::Harsh => "10-bit encoders, 5 N noise, 2 % gain error, 1 ms delay",
    })
);
closed_set!(
    /// A test movement (SPEC §3.5), spelled as on the command line or in files.
    MovementArg(Movement),
    Movement::ALL,
    |movement| PossibleValue::new(movement.cli_name()).alias(movement.name())
);

/// `--plant-effects`: `preset[,key=value…]`, the effects of a real plant (host_sim::effects, docs/plant-effects.md).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantEffectsArg(pub host_sim::PlantEffects);

impl std::str::FromStr for PlantEffectsArg {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        s.parse()
            .map(PlantEffectsArg)
            .map_err(|e: host_sim::PlantEffectsSpecError| e.to_string())
    }
}

/// The `--plant-effects` help, the same on every command.
pub const PLANT_EFFECTS_HELP: &str = "The effects of a real plant the paper's model leaves out (docs/plant-effects.md): a preset \
     (ideal, the paper's plant; friction: joint Coulomb 1e-3 N·m + viscous 1e-4 N·m·s/rad; viscoelastic: tendon damping \
     2 N·s/m; backlash: 1° motor-side play; drift: tendon creep 1 mm and k_T +5 % with τ = 600 s, tests at 600 s; all) \
     and any parameters changed from it as key=value, e.g. `all,backlash.play_rad=0.01,drift.shape=linear`";

/// `--input-lowpass`: `auto`, `off` or a time constant in milliseconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputLowPassArg(pub InputFilterChoice);

impl std::str::FromStr for InputLowPassArg {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim() {
            "auto" => Ok(InputLowPassArg(InputFilterChoice::Auto)),
            "off" | "none" | "0" => Ok(InputLowPassArg(InputFilterChoice::Off)),
            ms => match ms.parse::<f64>() {
                Ok(ms) if ms.is_finite() && ms > 0.0 => {
                    Ok(InputLowPassArg(InputFilterChoice::TimeConstant(ms * 1e-3)))
                }
                _ => Err(format!(
                    "`{s}` is not auto, off or a positive time constant in milliseconds (e.g. 1.5)"
                )),
            },
        }
    }
}

/// `--resample [PERIOD]`: onto a uniform grid at the log's median step, or at a period with its unit (`1ms`,
/// `500us`, `0.002s`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResampleArg(pub trainer::recorded::Resample);

impl std::str::FromStr for ResampleArg {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        use trainer::recorded::Resample;
        let t = s.trim();
        if t == "median" {
            return Ok(ResampleArg(Resample::MedianPeriod));
        }
        let (number, factor) = if let Some(n) = t.strip_suffix("ms") {
            (n, 1e-3)
        } else if let Some(n) = t.strip_suffix("us").or_else(|| t.strip_suffix("µs")) {
            (n, 1e-6)
        } else if let Some(n) = t.strip_suffix('s') {
            (n, 1.0)
        } else {
            return Err(format!(
                "`{s}` has no unit: give the period with one (e.g. 1ms, 500us, 0.002s), or `median`"
            ));
        };
        match number.trim().parse::<f64>() {
            Ok(v) if v.is_finite() && v > 0.0 => Ok(ResampleArg(Resample::Period(v * factor))),
            _ => Err(format!(
                "`{s}` is not a positive period with a unit (e.g. 1ms, 500us, 0.002s), or `median`"
            )),
        }
    }
}

#[derive(Parser, Debug)]
#[command(
    name = "insideout",
    version,
    about = "Estimate a tendon-driven joint's angle without a joint sensor (insideOut, Hagen et al. 2021)",
    long_about = "Without a subcommand: babble 15 s, train the bio-inspired 15-unit network, evaluate it on the four \
                  test movements and write out/model.postcard, out/report.json, out/training_curve.csv and PNG plots."
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    /// Output directory of the main job.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Seed of the main job (babbling, split and initialisation derive from it).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// No progress bar and no summary table (errors are still printed).
    #[arg(long, short, global = true)]
    pub quiet: bool,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Babble, train one network, evaluate it on the four test movements, write the outputs.
    Train(TrainArgs),
    /// Evaluate a weight blob on the four test movements or on a CSV with the simulator's column names.
    Evaluate(EvaluateArgs),
    /// Print a weight blob's header, provenance, dimensions and CRC status.
    Inspect {
        /// The weight blob (e.g. out/model.postcard).
        file: PathBuf,
    },
    /// Export a weight blob as JSON or as a C header.
    Export(ExportArgs),
    /// Send a weight blob to a running firmware over its serial link (A/B slots: the firmware keeps serving its
    /// old model until the new one is whole and verified, and a power cut never leaves it without one).
    FlashUpdate(FlashUpdateArgs),
    /// Make an Ed25519 key pair for signed weight updates: KEY.pem (secret, owner-only) and KEY.pub.pem (for the
    /// firmware build's INSIDEOUT_UPDATE_KEYS).
    Keygen(KeygenArgs),
    /// Sign a weight blob (or re-sign a signed one) for a firmware built with `signed-updates`.
    Sign(SignArgs),
    /// Check a signed weight blob against public keys, as a firmware built with them would.
    Verify(VerifyArgs),
    /// Write simulator data as CSV (one row per 1 ms sample; the columns `evaluate --data` reads).
    #[command(subcommand)]
    Simulate(SimulateCommand),
    /// Control a test movement on a network's joint-angle estimate (plant, sensors, the f32 estimator and the
    /// feedback-linearising controller together), beside the same movement under true-state feedback.
    ClosedLoop(ClosedLoopArgs),
    /// Run one of the paper's five experiments (resumable; shardable with --shard i/n).
    Sweep(SweepArgs),
    /// Merge sweep directories into tables, plots and (optionally) docs/results.md.
    Report(ReportArgs),
}

#[derive(Args, Debug)]
pub struct TrainArgs {
    /// Sensory set the network reads.
    #[arg(long, value_enum, default_value = "bio")]
    pub set: SetArg,
    /// Hidden units.
    #[arg(long, default_value_t = 15)]
    pub hidden: usize,
    /// Motor babbling duration (s).
    #[arg(long, visible_alias = "babbling-seconds", default_value_t = 15.0)]
    pub babble_seconds: f64,
    /// Seed (babbling, split and initialisation derive from it).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// LM variant.
    #[arg(long, value_enum, default_value = "trainlm")]
    pub mode: ModeArg,
    /// Epoch limit.
    #[arg(long, default_value_t = 10_000)]
    pub epochs: usize,
    /// Numerical engine of the LM epoch (both follow the same trainlm rules; their last bits differ).
    #[arg(long, value_enum, default_value = "structured-jtj-2")]
    pub engine: EngineArg,
    /// Weight initialisation.
    #[arg(long, value_enum, default_value = "uniform")]
    pub init: InitArg,
    /// Seed of the test movements' reference trajectories.
    #[arg(long, default_value_t = 0)]
    pub movement_seed: u64,
    /// Tendon preset of the plant (SPEC §1.7; low is the paper's default).
    #[arg(long, value_enum, default_value = "low")]
    pub tendon: TendonArg,
    /// Motor damping preset.
    #[arg(long, value_enum, default_value = "1x")]
    pub motor_damping: DampingArg,
    /// Integration sub-steps per 1 kHz babbling sample: 1, or 50 for the 20 µs babbling of the plant sweeps.
    #[arg(long, default_value_t = 1)]
    pub babbling_sub_steps: u32,
    /// The sensors that measure the babbling and the test movements (velocities then derived from the quantised
    /// angles by the estimator's filter).
    #[arg(long, value_enum, default_value = "ideal", conflicts_with = "data")]
    pub sensors: SensorArg,
    /// The effects of a real plant on the babbling and the test movements (default ideal: the paper's plant).
    #[arg(long, value_name = "PRESET[,KEY=VALUE…]", default_value = "ideal", long_help = PLANT_EFFECTS_HELP, conflicts_with = "data")]
    pub plant_effects: PlantEffectsArg,
    /// The causal low-pass every network input is read through, in training, in evaluation and (from the blob) on
    /// the MCU: `auto` (the recipe of --sensors: none for ideal, 0.5 ms precise, 1.5 ms typical, 5 ms harsh;
    /// none with --data), `off`, or a time constant in milliseconds (e.g. `1.5`).
    #[arg(
        long,
        value_name = "auto|off|MS",
        default_value = "auto",
        allow_hyphen_values = true
    )]
    pub input_lowpass: InputLowPassArg,
    /// Train on this recorded log instead of simulated babbling: a CSV with the simulator's column names and
    /// units (`time_s`, `joint_angle_rad` and the set's inputs; optional `exclude` column, non-zero = leave the
    /// row out). The babbling and plant options are then unused, and no test movement is simulated.
    #[arg(long, value_name = "FILE.csv")]
    pub data: Option<PathBuf>,
    /// With --data: a JSON (or, for a `.toml` file, TOML) map from the simulator's column names to the log's own
    /// columns and units, e.g.
    /// {"time_s": {"column": "t", "unit": "ms"}, "motor1_angle_rad": {"column": "enc1", "counts_per_rev": 4096},
    /// "tendon1_tension_n": {"column": "adc1", "gain": 0.25, "offset": -3.0}}. Units: rad, deg, rad_per_s,
    /// deg_per_s, rpm, s, ms, N, kN.
    #[arg(long, value_name = "FILE.json|FILE.toml", requires = "data")]
    pub map: Option<PathBuf>,
    /// With --data: resample the log onto a uniform time grid by linear interpolation of every column, at its
    /// median step (`--resample` alone) or at a period given with its unit (`--resample 1ms`, `500us`, `0.002s`).
    /// Without it the rows are used as logged: steps may jitter by 5 % of the median step, gaps of up to 3 missing
    /// samples are filled by interpolation, longer ones split the log.
    #[arg(
        long,
        value_name = "PERIOD",
        num_args = 0..=1,
        default_missing_value = "median",
        requires = "data"
    )]
    pub resample: Option<ResampleArg>,
    /// Output directory.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Skip the PNG plots.
    #[arg(long)]
    pub no_plots: bool,
    /// Sign the model with this Ed25519 secret key (PEM; `insideout keygen` writes one) for a firmware built with
    /// `signed-updates`: model.postcard is then a signed image.
    #[arg(long, value_name = "KEY.pem")]
    pub sign_key: Option<PathBuf>,
    /// The signed model's rollback version (a firmware refuses a lower one than it runs); default: the Unix time
    /// in seconds, so that every later model has a higher one.
    #[arg(long, value_name = "N", requires = "sign_key")]
    pub rollback_version: Option<u32>,
}

#[derive(Args, Debug)]
pub struct EvaluateArgs {
    /// The weight blob.
    #[arg(long)]
    pub model: PathBuf,
    /// A CSV with the simulator's column names; without it the four built-in test movements are used.
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// With --data: a JSON or TOML column map, as for `train --map`.
    #[arg(long, value_name = "FILE.json|FILE.toml", requires = "data")]
    pub map: Option<PathBuf>,
    /// With --data: resample the log onto a uniform grid, as for `train --resample` (the median step, or a period
    /// with its unit: `1ms`).
    #[arg(
        long,
        value_name = "PERIOD",
        num_args = 0..=1,
        default_missing_value = "median",
        requires = "data"
    )]
    pub resample: Option<ResampleArg>,
    /// Seed of the built-in movements' reference trajectories.
    #[arg(long, default_value_t = 0)]
    pub movement_seed: u64,
    /// The sensors that measure the built-in movements.
    #[arg(long, value_enum, default_value = "ideal")]
    pub sensors: SensorArg,
    /// The effects of a real plant on the built-in movements (the blob's plant with them).
    #[arg(long, value_name = "PRESET[,KEY=VALUE…]", default_value = "ideal", long_help = PLANT_EFFECTS_HELP, conflicts_with = "data")]
    pub plant_effects: PlantEffectsArg,
    /// Also write the evaluation as JSON to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Also write every scored sample's f32 estimate to this CSV: `movement,time_s,estimated_joint_angle_rad`, the
    /// estimates in shortest round-trip decimals (they read back as the estimator's f32 bits).
    #[arg(long, value_name = "FILE.csv")]
    pub estimates: Option<PathBuf>,
}

/// `insideout keygen`.
#[derive(Debug, Args)]
pub struct KeygenArgs {
    /// The key pair's name: writes NAME.pem and NAME.pub.pem (never over existing files).
    #[arg(long, value_name = "NAME")]
    pub out: PathBuf,
}

/// `insideout sign`.
#[derive(Debug, Args)]
pub struct SignArgs {
    /// The Ed25519 secret key (PKCS#8 PEM: `insideout keygen` or `openssl genpkey -algorithm ed25519`).
    #[arg(long, value_name = "KEY.pem")]
    pub key: PathBuf,
    /// The weight blob to sign.
    pub file: PathBuf,
    /// The rollback version (a firmware refuses a lower one than it runs); default: the Unix time in seconds.
    #[arg(long, value_name = "N")]
    pub rollback_version: Option<u32>,
    /// Where to write the signed image; default: FILE itself (replaced whole, never half-written).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `insideout verify`.
#[derive(Debug, Args)]
pub struct VerifyArgs {
    /// A trusted public key: a PEM file (KEY.pub.pem) or 64 hex digits; repeat for several.
    #[arg(long = "key", value_name = "KEY", required = true)]
    pub keys: Vec<String>,
    /// The signed weight blob.
    pub file: PathBuf,
}

/// `insideout flash-update`.
#[derive(Debug, Args)]
pub struct FlashUpdateArgs {
    /// The link: `HOST:PORT` over TCP (QEMU: `-serial tcp::PORT,server=on,wait=off,nodelay=on`), or a serial device
    /// such as /dev/ttyACM0 (set it up first: `stty -F /dev/ttyACM0 115200 raw -echo`).
    #[arg(long)]
    pub port: String,
    /// The weight blob (e.g. out/model.postcard).
    pub file: PathBuf,
    /// Seconds to wait for each reply before sending the request again (3 retries; the commit is not retried).
    #[arg(long, default_value_t = 2.0)]
    pub timeout: f64,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum ExportFormat {
    /// Every weight, the normalisation and the provenance.
    Json,
    /// A C header: `static const float` arrays, `#define`s for the dimensions, the blob as `uint8_t`.
    CHeader,
    /// A self-contained C99 estimator, header-only (weights, scaling, forward pass with the rational tanh,
    /// extrapolation flag): the f32 bits of the Rust estimator (build with -ffp-contract=off).
    C,
}

#[derive(Args, Debug)]
pub struct ExportArgs {
    /// The weight blob.
    pub file: PathBuf,
    /// Output format.
    #[arg(long, value_enum)]
    pub format: ExportFormat,
    /// Write to this file instead of standard output.
    #[arg(long, short)]
    pub out: Option<PathBuf>,
    /// Identifier prefix of the C header or C estimator.
    #[arg(long, default_value = "insideout")]
    pub prefix: String,
}

#[derive(Subcommand, Debug)]
pub enum SimulateCommand {
    /// Motor babbling (SPEC §4), with hard stops.
    Babble {
        /// Duration (s).
        #[arg(long, default_value_t = 15.0)]
        seconds: f64,
        /// Seed of the babbling signal (and of the sensor noise, as `train --seed` derives it).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// The sensors that measure the babbling.
        #[arg(long, value_enum, default_value = "ideal")]
        sensors: SensorArg,
        /// The effects of a real plant (default ideal); with effects a JSON beside the CSV records them.
        #[arg(long, value_name = "PRESET[,KEY=VALUE…]", default_value = "ideal", long_help = PLANT_EFFECTS_HELP)]
        plant_effects: PlantEffectsArg,
        /// Output CSV.
        #[arg(long)]
        out: PathBuf,
    },
    /// A babbling plan for a real robot: the motor-command schedule of an accepted babbling run (SPEC §4), with
    /// every parameter in a JSON file beside it.
    Plan(PlanArgs),
    /// One feedback-linearised test movement (SPEC §3.5), its scored window.
    Movement {
        /// The movement.
        #[arg(value_enum)]
        movement: MovementArg,
        /// Seed of the reference trajectory.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// The effects of a real plant (default ideal); with effects a JSON beside the CSV records them.
        #[arg(long, value_name = "PRESET[,KEY=VALUE…]", default_value = "ideal", long_help = PLANT_EFFECTS_HELP)]
        plant_effects: PlantEffectsArg,
        /// Output CSV.
        #[arg(long)]
        out: PathBuf,
    },
}

/// `insideout simulate plan`.
#[derive(Args, Debug)]
pub struct PlanArgs {
    /// Duration (s).
    #[arg(long, default_value_t = 15.0)]
    pub seconds: f64,
    /// Seed of the babbling signal.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Tendon preset of the simulated plant the acceptance rule runs on.
    #[arg(long, value_enum, default_value = "low")]
    pub tendon: TendonArg,
    /// Motor-damping preset of that plant.
    #[arg(long, value_enum, default_value = "1x")]
    pub motor_damping: DampingArg,
    /// Command = torque (N·m) × scale + offset, in the robot's command units (e.g. 0.25 A per N·m).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub scale: f64,
    /// Offset of the command, in its units.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub offset: f64,
    /// Name of the command unit, recorded in the JSON file (e.g. `A` or `counts`).
    #[arg(long, default_value = "N·m")]
    pub unit: String,
    /// Output CSV (`time_s, motor1_torque_nm, motor2_torque_nm, motor1_command, motor2_command`); the
    /// parameters go to the same path with the extension `.json`.
    #[arg(long)]
    pub out: PathBuf,
}

/// `insideout closed-loop`.
#[derive(Args, Debug)]
pub struct ClosedLoopArgs {
    /// The weight blob.
    #[arg(long)]
    pub model: PathBuf,
    /// The movement.
    #[arg(long, value_enum)]
    pub movement: MovementArg,
    /// Simulate only the first S seconds (default: the whole movement).
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Samples between a sensor sample and the control step that uses its estimate (1 on real hardware).
    #[arg(long, default_value_t = 1)]
    pub delay: u16,
    /// How the controller's angle and velocity are made from the estimates: `predictor` (a parabola through the
    /// last three estimates) or `observer` (the joint's equation of motion driven by the measured tensions,
    /// corrected by the estimates); `auto`: the predictor for the paper's controller, the observer for a portable
    /// one (host_sim::LoopFeedback::portable: driven by the tension law where the set has no load cells).
    #[arg(long, value_enum, default_value = "auto")]
    pub filter: FilterArg,
    /// Where the controller's tendon tensions come from: `measured-rates` (the load cells' readings and their
    /// rates), `measured` (the readings, their rates from the fed-back velocity) or `model` (the tension law at the
    /// estimated angle); `auto`: measured-rates where the network's set reads the tensions, else model.
    #[arg(long, value_enum, default_value = "auto")]
    pub tensions: TensionsArg,
    /// The robot's sensors under estimate feedback (what the network, the filter and the controller read).
    #[arg(long, value_enum, default_value = "ideal")]
    pub sensors: SensorArg,
    /// The effects of a real plant on the controlled plant (the controller keeps the nominal model); with effects a JSON beside the CSV records them.
    #[arg(long, value_name = "PRESET[,KEY=VALUE…]", default_value = "ideal", long_help = PLANT_EFFECTS_HELP)]
    pub plant_effects: PlantEffectsArg,
    /// Seed of the sensors' noise.
    #[arg(long, default_value_t = 0)]
    pub sensor_seed: u64,
    /// The controller: `paper` (the paper's feedback linearisation in f64, its tensions from --tensions), or one of
    /// the portable controllers the firmware runs (insideout-control): `fbl` (the paper's on the load cells with
    /// tracking-filtered tension rates), `pd` (computed-torque PD over a co-contraction split and tension loops),
    /// `sliding-mode` (the same with a sliding-mode joint law). A portable controller reads the load cells unless
    /// --tensions model or the network's set has none.
    #[arg(long, value_enum, default_value = "paper")]
    pub controller: ControllerArg,
    /// The float type of a portable controller: f32 as on the MCU, or f64 (the same code's reference run).
    #[arg(long, value_enum, default_value = "f32")]
    pub precision: PrecisionArg,
    /// Take the estimates from a running firmware over its serial link (`HOST:PORT`, e.g. QEMU's
    /// `-serial tcp::PORT,server=on,wait=off,nodelay=on`, or a device path), one request per control step, each
    /// checked against the host's f32 estimator; the firmware must hold the --model blob.
    #[arg(long, value_name = "HOST:PORT|DEVICE")]
    pub port: Option<String>,
    /// Seconds to wait for each firmware reply (with --port); a reply not in time ends the run.
    #[arg(long, default_value_t = 2.0, requires = "port")]
    pub reply_timeout: f64,
    /// With --port and a portable controller: the firmware's link watchdog, ms. When no control frame has come
    /// for this long the firmware commands its safe state (hold co-contraction, zero net torque) until the next
    /// ControlStart; raise it for a slow or busy link.
    #[arg(long, value_name = "MS", default_value_t = firmware_example::control::LINK_TIMEOUT_MS,
          value_parser = clap::value_parser!(u16).range(1..), requires = "port")]
    pub link_timeout: u16,
    /// The observer's correction bandwidth, Hz (default: 10 for the paper's controller; for a portable one 40, 5
    /// under harsh sensors, 2 for a set without load cells).
    #[arg(long)]
    pub observer_bandwidth: Option<f64>,
    /// |motor torque| beyond this ends the run (N·m).
    #[arg(long, default_value_t = host_sim::closed_loop::DEFAULT_TORQUE_LIMIT_NM)]
    pub torque_limit: f64,
    /// Seed of the movement's reference trajectory.
    #[arg(long, default_value_t = 0)]
    pub movement_seed: u64,
    /// Output directory (closed_loop_<movement>.csv and .png).
    #[arg(long, default_value = "out/closed-loop")]
    pub out: PathBuf,
}

/// `--controller` of `closed-loop`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ControllerArg {
    /// The paper's feedback-linearising controller (f64, host_sim::FblController).
    Paper,
    /// The paper's controller on the load cells, tension rates through a 70 Hz tracking filter (portable, f32).
    Fbl,
    /// Computed-torque PD with gravity compensation over a co-contraction split (portable, f32).
    Pd,
    /// Sliding mode with a boundary layer over the same split (portable, f32).
    SlidingMode,
}

impl ControllerArg {
    /// The portable controller chosen, `None` for the paper's.
    pub fn kind(self) -> Option<host_sim::control::ControllerKind> {
        use host_sim::control::ControllerKind;
        match self {
            ControllerArg::Paper => None,
            ControllerArg::Fbl => Some(ControllerKind::Fbl),
            ControllerArg::Pd => Some(ControllerKind::Pd),
            ControllerArg::SlidingMode => Some(ControllerKind::SlidingMode),
        }
    }
}

/// `--precision` of `closed-loop`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PrecisionArg {
    /// f32, as on the MCU.
    F32,
    /// f64.
    F64,
}

/// `--filter` of `closed-loop`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FilterArg {
    /// The predictor for the paper's controller, the observer for a portable one.
    Auto,
    /// The joint observer (estimator::JointObserver).
    Observer,
    /// The quadratic predictor (estimator::JointStatePredictor).
    Predictor,
}

/// `--tensions` of `closed-loop`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TensionsArg {
    /// Measured where the network's set reads the tensions, else model.
    Auto,
    /// The load cells' readings and their rates.
    MeasuredRates,
    /// The load cells' readings, their rates from the fed-back velocity.
    Measured,
    /// The tension law at the estimated angle.
    Model,
}

impl ClosedLoopArgs {
    /// The portable controller the flags choose, `None` for the paper's.
    pub fn portable_controller(&self) -> Option<host_sim::PortableController> {
        self.controller.kind().map(|kind| host_sim::PortableController {
            settings: host_sim::control::ControlSettings::recommended(kind),
            precision: match self.precision {
                PrecisionArg::F32 => host_sim::Precision::F32,
                PrecisionArg::F64 => host_sim::Precision::F64,
            },
        })
    }

    /// The feedback the flags choose for a network of `set`.
    pub fn feedback(&self, set: estimator::SensorySet) -> host_sim::LoopFeedback {
        let portable = self.controller.kind().is_some();
        let recommended = match portable {
            true => host_sim::LoopFeedback::portable(set, self.sensors.0, self.delay),
            false => host_sim::LoopFeedback::recommended(set, self.delay),
        };
        let observer = host_sim::JointStateFilter::Observer {
            bandwidth_hz: self.observer_bandwidth.unwrap_or(match portable {
                true => host_sim::LoopFeedback::portable_observer_bandwidth_hz(set, self.sensors.0),
                false => host_sim::JointStateFilter::DEFAULT_OBSERVER_BANDWIDTH_HZ,
            }),
        };
        host_sim::LoopFeedback {
            delay_samples: self.delay,
            filter: match self.filter {
                FilterArg::Auto if portable => observer,
                FilterArg::Auto => recommended.filter,
                FilterArg::Observer => observer,
                FilterArg::Predictor => host_sim::JointStateFilter::Predictor,
            },
            tensions: match self.tensions {
                TensionsArg::Auto => recommended.tensions,
                TensionsArg::MeasuredRates => host_sim::ControllerTensions::MeasuredWithRates,
                TensionsArg::Measured => host_sim::ControllerTensions::Measured,
                TensionsArg::Model => host_sim::ControllerTensions::Model,
            },
        }
    }
}

/// `insideout sweep <experiment>`.
#[derive(Debug, Clone, Args)]
pub struct SweepArgs {
    /// The experiment (SPEC §7.1).
    #[arg(value_enum)]
    pub experiment: Experiment,
    /// Trials per parameter value (default: the paper's N: 25, 10, 50, 50, 50).
    #[arg(long)]
    pub trials: Option<usize>,
    /// Parameter values, comma-separated: seconds (babbling), units (hidden), Hz (frequency), or tendon-damping
    /// plant names such as low-1x,high-0.5x (plant). Default: the paper's list.
    #[arg(long)]
    pub values: Option<String>,
    /// Experiment seed: trial seeds and the movement realisation derive from it.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// LM epoch limit.
    #[arg(long, default_value_t = 10_000)]
    pub epochs: usize,
    /// LM mode.
    #[arg(long, value_enum, default_value = "trainlm")]
    pub mode: ModeArg,
    /// Hidden units where the experiment does not vary them.
    #[arg(long, default_value_t = 15)]
    pub hidden: usize,
    /// Babbling seconds where the experiment does not vary them.
    #[arg(long, default_value_t = 15.0)]
    pub babbling_seconds: f64,
    /// Sensory sets to train, comma-separated.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "all,bio,motor-pos-vel,all-motor"
    )]
    pub sets: Vec<SetArg>,
    /// Run only shard i of n (e.g. 2/4): tasks k with k mod n = i − 1.
    #[arg(long, default_value = "1/1")]
    pub shard: Shard,
    /// Trials run at once (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Output directory (default: out/sweep-<experiment>). Rerunning into it skips the finished trials.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Start no new trial after this much wall time (e.g. 90m, 2h30m, 3600s); the trials in flight finish, the
    /// run record is written, and rerunning the same command continues. For batch jobs with a time limit.
    #[arg(long, value_parser = parse_duration)]
    pub time_limit: Option<std::time::Duration>,
}

/// `insideout report DIR…`.
#[derive(Debug, Clone, Args)]
pub struct ReportArgs {
    /// Sweep directories (e.g. the shards' --out directories) to merge.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Where the tables and plots go (default: <first DIR>/report).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Also write this Markdown file with the tables beside the paper's values (e.g. docs/results.md).
    #[arg(long)]
    pub results_md: Option<PathBuf>,
    /// Markdown to put under the results file's "Where the reproduction differs" (the why, written by a person;
    /// e.g. docs/results-notes.md).
    #[arg(long, requires = "results_md")]
    pub notes: Option<PathBuf>,
}
