//! The paper's five experiments (SPEC §7.1, decisions §9.2–§9.4): plans, trial seeds, sharding, resumable
//! per-trial result files.
//!
//! A sweep is a list of *tasks*, one per (parameter value, trial). Each finished task is written at once, atomically,
//! to its own JSON file under `<out>/trials/`; running the same command again skips the tasks whose file exists, so
//! an interrupted sweep loses at most the trials in flight. `--shard i/n` keeps the tasks whose global index k
//! satisfies `k mod n = i − 1`, so n machines can share one sweep and `insideout report` merges their directories.

use std::fmt;
use std::path::{Path, PathBuf};

use estimator::SensorySet;
use host_sim::{MotorDampingPreset, PlantEffectsPreset, PlantPreset, SensorPreset, TendonPreset};
use serde::{Deserialize, Serialize};
use trainer::lm::LmMode;
use trainer::seeds;

pub use super::error::SweepError;

/// One of the paper's five experiments (SPEC §7.1). Spelled [`Experiment::name`] everywhere (command line, files,
/// serde).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
#[value(rename_all = "kebab-case")]
pub enum Experiment {
    /// Exp 1: babbling duration T_b ∈ {1, 2.5, 5, 7.5, 10, 15, 20, 25} s, H = 15, N = 25.
    Babbling,
    /// Exp 2: hidden units H ∈ {1, 3, …, 19}, T_b = 15 s, N = 10 (§9.3, §9.4).
    Hidden,
    /// Exp 3: movement frequency f ∈ {0.5, 1, 2, 4} Hz on the two sinusoidal-angle movements, N = 50.
    Frequency,
    /// Exp 4: 3 tendon × 3 motor-damping presets, babbling at 20 µs, N = 50.
    Plant,
    /// Exp 5: very-high tendon stiffness (k_T = 2 N, b_T = 1000 /m), stiffness range [150, 650] N·m/rad, N = 50.
    HighStiffness,
    /// Beyond the paper: the four sets under real sensors (`ideal`, `precise`, `typical`, `harsh`) and along the
    /// typical noise scaled 0–10×, training and test data through the same sensor model, N = 10.
    Sensors,
    /// Beyond the paper: each trial's four networks control the four test movements in closed loop on their own
    /// estimates (one sample of delay), beside true-state feedback; tracking errors, N = 10.
    ClosedLoop,
    /// Beyond the paper: the four sets on plants as they are (host_sim::effects presets `ideal`, `friction`,
    /// `viscoelastic`, `backlash`, `drift`, `all`), babbling and test movements on the same plant, N = 10.
    PlantEffects,
}

impl Experiment {
    /// All five, in the paper's order.
    pub const ALL: [Experiment; 5] = [
        Experiment::Babbling,
        Experiment::Hidden,
        Experiment::Frequency,
        Experiment::Plant,
        Experiment::HighStiffness,
    ];

    /// The experiments beyond the paper.
    pub const BEYOND: [Experiment; 3] = [
        Experiment::Sensors,
        Experiment::ClosedLoop,
        Experiment::PlantEffects,
    ];

    /// The command-line and file name (`babbling`, `hidden`, `frequency`, `plant`, `high-stiffness`, `sensors`).
    pub const fn name(self) -> &'static str {
        match self {
            Experiment::Sensors => "sensors",
            Experiment::ClosedLoop => "closed-loop",
            Experiment::PlantEffects => "plant-effects",
            Experiment::Babbling => "babbling",
            Experiment::Hidden => "hidden",
            Experiment::Frequency => "frequency",
            Experiment::Plant => "plant",
            Experiment::HighStiffness => "high-stiffness",
        }
    }

    /// The experiment named `name`.
    pub fn from_name(name: &str) -> Option<Experiment> {
        Experiment::ALL
            .into_iter()
            .chain(Experiment::BEYOND)
            .find(|e| e.name() == name)
    }

    /// Trials per parameter value (SPEC §9.4).
    pub const fn default_trials(self) -> usize {
        match self {
            Experiment::Babbling => 25,
            Experiment::Hidden | Experiment::Sensors | Experiment::ClosedLoop | Experiment::PlantEffects => {
                10
            }
            Experiment::Frequency | Experiment::Plant | Experiment::HighStiffness => 50,
        }
    }

    /// The parameter values of the published experiment (SPEC §7.1, §9.2–§9.3).
    pub fn default_values(self) -> Vec<SweepValue> {
        match self {
            Experiment::Babbling => [1.0, 2.5, 5.0, 7.5, 10.0, 15.0, 20.0, 25.0]
                .into_iter()
                .map(SweepValue::BabblingSeconds)
                .collect(),
            Experiment::Hidden => (1..=19).step_by(2).map(SweepValue::Hidden).collect(),
            Experiment::Frequency => [0.5, 1.0, 2.0, 4.0]
                .into_iter()
                .map(SweepValue::FrequencyHz)
                .collect(),
            Experiment::Plant => {
                let mut values = Vec::with_capacity(9);
                for tendon in PLANT_SWEEP_TENDONS {
                    for damping in MotorDampingPreset::ALL {
                        values.push(SweepValue::Plant(PlantPreset { tendon, damping }));
                    }
                }
                values
            }
            Experiment::HighStiffness => vec![SweepValue::VeryHighStiffness],
            Experiment::Sensors => {
                let mut values: Vec<SweepValue> = SensorPreset::ALL
                    .into_iter()
                    .map(|preset| SweepValue::Sensors {
                        preset,
                        noise_scale: 1.0,
                        input_lowpass_ms: None,
                    })
                    .collect();
                values.extend([0.0, 0.1, 0.3, 3.0, 10.0].map(|noise_scale| SweepValue::Sensors {
                    preset: SensorPreset::Typical,
                    noise_scale,
                    input_lowpass_ms: None,
                }));
                // The recipe: each non-ideal preset behind its input low-pass (`insideout train`'s default).
                values.extend(
                    [SensorPreset::Precise, SensorPreset::Typical, SensorPreset::Harsh].map(|preset| {
                        SweepValue::Sensors {
                            preset,
                            noise_scale: 1.0,
                            input_lowpass_ms: trainer::pipeline::recommended_input_lowpass_s(preset)
                                .map(|s| s * 1e3),
                        }
                    }),
                );
                values
            }
            // One sample of delay (real hardware) under each sensor preset, the networks of a non-ideal preset trained
            // on its babbling behind its recipe low-pass (`insideout train --sensors P`).
            Experiment::ClosedLoop => SensorPreset::ALL
                .map(|sensors| SweepValue::ClosedLoop {
                    delay_samples: 1,
                    sensors,
                })
                .to_vec(),
            Experiment::PlantEffects => PlantEffectsPreset::ALL.map(SweepValue::PlantEffects).to_vec(),
        }
    }

    /// A stable small code used when deriving trial seeds.
    const fn code(self) -> u64 {
        match self {
            Experiment::Babbling => 1,
            Experiment::Hidden => 2,
            Experiment::Frequency => 3,
            Experiment::Plant => 4,
            Experiment::HighStiffness => 5,
            Experiment::Sensors => 6,
            Experiment::ClosedLoop => 7,
            Experiment::PlantEffects => 8,
        }
    }
}

impl fmt::Display for Experiment {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The tendons of the plant sweep, Exp 4 (SPEC §1.7; the very-high plant is Exp 5).
pub const PLANT_SWEEP_TENDONS: [TendonPreset; 3] =
    [TendonPreset::Low, TendonPreset::Medium, TendonPreset::High];

/// The value an experiment varies, for one group of trials.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind", content = "value")]
pub enum SweepValue {
    /// Babbling duration in seconds (Exp 1).
    BabblingSeconds(f64),
    /// Hidden units (Exp 2).
    Hidden(usize),
    /// Movement frequency in Hz (Exp 3).
    FrequencyHz(f64),
    /// Plant preset (Exp 4: tendon low, medium or high).
    Plant(PlantPreset),
    /// The very-high-stiffness plant (Exp 5).
    VeryHighStiffness,
    /// A sensor model (beyond the paper): a preset with its imperfections scaled by `noise_scale` (1: as named),
    /// the networks trained behind an input low-pass of `input_lowpass_ms` (none if absent).
    Sensors {
        /// The preset.
        preset: SensorPreset,
        /// Factor on its quantisation, noise, bias and gain error ([`host_sim::SensorModel::scaled`]).
        noise_scale: f64,
        /// The input low-pass time constant (ms), if the networks read their inputs through one (`-lp`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        input_lowpass_ms: Option<f64>,
    },
    /// Closed-loop control on the estimate (beyond the paper), with this many samples of measurement delay, the
    /// robot's sensors a preset (its networks trained on the preset's babbling behind its recipe input low-pass).
    ClosedLoop {
        /// Samples between a measurement and the control step that uses it.
        delay_samples: u16,
        /// The sensors (ideal in trials from before they were recorded).
        #[serde(default, skip_serializing_if = "is_ideal")]
        sensors: SensorPreset,
    },
    /// The plant's effects (beyond the paper): a host_sim::effects preset on the babbling and the test movements.
    PlantEffects(PlantEffectsPreset),
}

fn is_ideal(preset: &SensorPreset) -> bool {
    *preset == SensorPreset::Ideal
}

impl SweepValue {
    /// A label usable as a directory name and a table key: `babble-2.5s`, `hidden-15`, `freq-0.5hz`,
    /// `plant-low-1x`, `very-high`.
    pub fn label(&self) -> String {
        match self {
            SweepValue::BabblingSeconds(s) => format!("babble-{s}s"),
            SweepValue::Hidden(h) => format!("hidden-{h}"),
            SweepValue::FrequencyHz(f) => format!("freq-{f}hz"),
            SweepValue::Plant(p) => format!("plant-{}-{}", p.tendon, p.damping),
            SweepValue::VeryHighStiffness => "very-high".to_string(),
            SweepValue::Sensors {
                input_lowpass_ms: Some(ms),
                ..
            } => format!("{}-lp{ms}ms", self.seed_label()),
            SweepValue::Sensors {
                preset, noise_scale, ..
            } if *noise_scale == 1.0 => format!("sensors-{preset}"),
            SweepValue::Sensors {
                preset, noise_scale, ..
            } => format!("sensors-{preset}-x{noise_scale}"),
            SweepValue::ClosedLoop {
                delay_samples,
                sensors: SensorPreset::Ideal,
            } => format!("closed-loop-delay-{delay_samples}"),
            SweepValue::ClosedLoop {
                delay_samples,
                sensors,
            } => format!("closed-loop-{sensors}-delay-{delay_samples}"),
            SweepValue::PlantEffects(preset) => format!("effects-{preset}"),
        }
    }

    /// The label the trial seeds and the sensor noise derive from: [`label`](Self::label) without the input
    /// low-pass, so that a value with a low-pass trains and scores on the very data of its unfiltered twin; one label
    /// for every plant-effects preset, so that trial k babbles the same torque draws and splits and initialises the
    /// same way on every plant (the presets compared on common random numbers).
    pub fn seed_label(&self) -> String {
        match *self {
            SweepValue::PlantEffects(_) => "plant-effects".to_string(),
            SweepValue::Sensors {
                preset,
                noise_scale,
                input_lowpass_ms: Some(_),
            } => SweepValue::Sensors {
                preset,
                noise_scale,
                input_lowpass_ms: None,
            }
            .label(),
            _ => self.label(),
        }
    }

    /// The input low-pass time constant (s) the value's networks are trained behind, if any.
    pub fn input_lowpass_s(&self) -> Option<f64> {
        match *self {
            SweepValue::Sensors { input_lowpass_ms, .. } => input_lowpass_ms.map(|ms| ms * 1e-3),
            SweepValue::ClosedLoop { sensors, .. } => trainer::pipeline::recommended_input_lowpass_s(sensors),
            _ => None,
        }
    }

    /// The sensor model of a [`SweepValue::Sensors`] value (`None` for the paper's experiments: ideal signals).
    pub fn sensor_model(&self) -> Option<host_sim::SensorModel> {
        match *self {
            SweepValue::Sensors {
                preset, noise_scale, ..
            } => Some(preset.model().scaled(noise_scale)),
            SweepValue::ClosedLoop { sensors, .. } if sensors != SensorPreset::Ideal => Some(sensors.model()),
            _ => None,
        }
    }

    /// The value on a plot's x axis (plants are numbered 0..9 in sweep order; very-high is 0).
    pub fn axis_value(&self) -> f64 {
        match *self {
            SweepValue::BabblingSeconds(s) => s,
            SweepValue::Hidden(h) => h as f64,
            SweepValue::FrequencyHz(f) => f,
            SweepValue::Plant(p) => {
                let t = TendonPreset::ALL.iter().position(|&x| x == p.tendon).unwrap_or(0);
                let d = MotorDampingPreset::ALL
                    .iter()
                    .position(|&x| x == p.damping)
                    .unwrap_or(0);
                (3 * t + d) as f64
            }
            SweepValue::VeryHighStiffness => 0.0,
            // Presets 0..3 in `SensorPreset::ALL` order (behind their input low-pass: 4..7); the scaled typical models
            // at 10 + their factor.
            SweepValue::Sensors {
                preset,
                noise_scale: 1.0,
                input_lowpass_ms,
            } => {
                let index = SensorPreset::ALL.iter().position(|&p| p == preset).unwrap_or(0) as f64;
                index + if input_lowpass_ms.is_some() { 4.0 } else { 0.0 }
            }
            SweepValue::Sensors { noise_scale, .. } => 10.0 + noise_scale,
            // Sensor presets 0..3 in `SensorPreset::ALL` order, plus 10 per sample of delay.
            SweepValue::ClosedLoop {
                delay_samples,
                sensors,
            } => {
                10.0 * f64::from(delay_samples)
                    + SensorPreset::ALL.iter().position(|&p| p == sensors).unwrap_or(0) as f64
            }
            // Presets 0..5 in `PlantEffectsPreset::ALL` order.
            SweepValue::PlantEffects(preset) => PlantEffectsPreset::ALL
                .iter()
                .position(|&p| p == preset)
                .unwrap_or(0) as f64,
        }
    }

    /// Whether this value may be used in `experiment`.
    pub fn belongs_to(&self, experiment: Experiment) -> bool {
        matches!(
            (experiment, self),
            (Experiment::Babbling, SweepValue::BabblingSeconds(_))
                | (Experiment::Hidden, SweepValue::Hidden(_))
                | (Experiment::Frequency, SweepValue::FrequencyHz(_))
                | (Experiment::Plant, SweepValue::Plant(_))
                | (Experiment::HighStiffness, SweepValue::VeryHighStiffness)
                | (Experiment::Sensors, SweepValue::Sensors { .. })
                | (Experiment::ClosedLoop, SweepValue::ClosedLoop { .. })
                | (Experiment::PlantEffects, SweepValue::PlantEffects(_))
        )
    }
}

/// Parses a comma-separated `--values` list for `experiment`: seconds (`2.5` or `2.5s`), hidden units, Hz (`4` or
/// `4hz`), or plants as `tendon-damping` or [`PlantPreset`] (`low-1x`, `high/0.5x`, …).
pub fn parse_values(experiment: Experiment, text: &str) -> Result<Vec<SweepValue>, SweepError> {
    let bad = |item: &str, what: &'static str| SweepError::BadValue {
        item: item.to_string(),
        expected: what,
    };
    text.split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|item| match experiment {
            Experiment::Babbling => item
                .trim_end_matches('s')
                .parse()
                .map(SweepValue::BabblingSeconds)
                .map_err(|_| bad(item, "a duration in seconds")),
            Experiment::Hidden => item
                .parse()
                .map(SweepValue::Hidden)
                .map_err(|_| bad(item, "a hidden-unit count")),
            Experiment::Frequency => item
                .trim_end_matches("hz")
                .trim_end_matches("Hz")
                .parse()
                .map(SweepValue::FrequencyHz)
                .map_err(|_| bad(item, "a frequency in Hz")),
            Experiment::Plant => {
                let (t, d) = item
                    .rsplit_once(['-', '/'])
                    .ok_or_else(|| bad(item, "tendon-damping, e.g. low-1x"))?;
                let tendon: TendonPreset = t.parse().map_err(|_| bad(t, "low, medium or high"))?;
                let damping: MotorDampingPreset = d.parse().map_err(|_| bad(d, "0.5x, 1x or 2x"))?;
                Ok(SweepValue::Plant(PlantPreset { tendon, damping }))
            }
            Experiment::HighStiffness => {
                Err(bad(item, "accepted: the high-stiffness experiment has one value"))
            }
            Experiment::Sensors => {
                // `-lp` (the preset's recipe) or `-lpMS` last.
                let (item, lowpass) = match item.rsplit_once("-lp") {
                    Some((rest, ms)) => (rest, Some(ms.trim_end_matches("ms"))),
                    None => (item, None),
                };
                let (name, scale) = match item.split_once("-x") {
                    Some((name, scale)) => (name, scale),
                    None => (item, "1"),
                };
                let preset: SensorPreset = name.parse().map_err(|_| {
                    bad(
                        item,
                        "a sensor preset (ideal, precise, typical, harsh), optionally -xFACTOR",
                    )
                })?;
                let noise_scale: f64 = scale
                    .parse()
                    .ok()
                    .filter(|f: &f64| f.is_finite() && *f >= 0.0)
                    .ok_or_else(|| bad(item, "a noise factor ≥ 0 after -x, e.g. typical-x0.3"))?;
                let input_lowpass_ms = match lowpass {
                    None => None,
                    Some("") => Some(
                        trainer::pipeline::recommended_input_lowpass_s(preset).ok_or_else(|| {
                            bad(
                                item,
                                "a preset with a recipe low-pass (precise, typical, harsh) before -lp",
                            )
                        })? * 1e3,
                    ),
                    Some(ms) => Some(
                        ms.parse::<f64>()
                            .ok()
                            .filter(|ms| ms.is_finite() && *ms > 0.0)
                            .ok_or_else(|| {
                                bad(
                                    item,
                                    "a low-pass time constant in ms after -lp, e.g. typical-lp1.5",
                                )
                            })?,
                    ),
                };
                Ok(SweepValue::Sensors {
                    preset,
                    noise_scale,
                    input_lowpass_ms,
                })
            }
            Experiment::ClosedLoop => {
                // `[preset][-delay-N]`, `delay-N` or `N`: the preset defaults to ideal, the delay to 1.
                let expected =
                    "a sensor preset and/or a delay in samples, e.g. typical, typical-delay-1, delay-2";
                let (name, delay) = match item.split_once("delay-") {
                    Some((name, delay)) => (name.trim_end_matches('-'), Some(delay)),
                    None if item.parse::<u16>().is_ok() => ("", Some(item)),
                    None => (item, None),
                };
                let sensors = match name {
                    "" => SensorPreset::Ideal,
                    name => name.parse().map_err(|_| bad(item, expected))?,
                };
                let delay_samples = match delay {
                    None => 1,
                    Some(d) => d.parse().map_err(|_| bad(item, expected))?,
                };
                Ok(SweepValue::ClosedLoop {
                    delay_samples,
                    sensors,
                })
            }
            Experiment::PlantEffects => item
                .trim_start_matches("effects-")
                .parse()
                .map(SweepValue::PlantEffects)
                .map_err(|_| {
                    bad(
                        item,
                        "a plant-effects preset: ideal, friction, viscoelastic, backlash, drift, all",
                    )
                }),
        })
        .collect()
}

/// Which part of a sweep this process runs: `index` of `count` (1-based, as on the command line `--shard 2/4`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// 1-based shard number.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl Shard {
    /// The whole sweep.
    pub const WHOLE: Shard = Shard { index: 1, count: 1 };

    /// Whether the task with global index `task` belongs to this shard.
    pub fn owns(&self, task: usize) -> bool {
        task % self.count == self.index - 1
    }
}

impl std::str::FromStr for Shard {
    type Err = SweepError;

    fn from_str(text: &str) -> Result<Shard, SweepError> {
        let bad = || SweepError::BadShard(text.to_string());
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// What a sweep runs: the settings every trial file records, the values and the trials per value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepPlan {
    /// Everything that changes a trial's numbers; recorded in every result file.
    #[serde(flatten)]
    pub settings: PlanFingerprint,
    /// Parameter values, in order.
    pub values: Vec<SweepValue>,
    /// Trials per value.
    pub trials: usize,
}

impl SweepPlan {
    /// The published plan of `experiment` with experiment seed `seed`.
    pub fn published(experiment: Experiment, seed: u64) -> SweepPlan {
        SweepPlan {
            settings: PlanFingerprint {
                experiment,
                seed,
                epochs: 10_000,
                mode: LmMode::TrainLm,
                hidden: 15,
                babbling_seconds: 15.0,
                sets: SensorySet::ALL.to_vec(),
                layout: TrialLayout::published(experiment),
            },
            values: experiment.default_values(),
            trials: experiment.default_trials(),
        }
    }

    /// Checks the plan, naming what is wrong.
    pub fn validate(&self) -> Result<(), SweepError> {
        if self.trials == 0 {
            return Err(SweepError::InvalidPlan("--trials must be at least 1".into()));
        }
        if self.values.is_empty() {
            return Err(SweepError::InvalidPlan("the parameter list is empty".into()));
        }
        if self.settings.sets.is_empty() {
            return Err(SweepError::InvalidPlan("no sensory set to train".into()));
        }
        if self.settings.epochs == 0 {
            return Err(SweepError::InvalidPlan("--epochs must be at least 1".into()));
        }
        for value in &self.values {
            if !value.belongs_to(self.settings.experiment) {
                return Err(SweepError::InvalidPlan(format!(
                    "value {} does not belong to experiment {}",
                    value.label(),
                    self.settings.experiment
                )));
            }
            let ok = match *value {
                SweepValue::BabblingSeconds(s) => s.is_finite() && s > 0.0,
                SweepValue::Hidden(h) => h >= 1,
                SweepValue::FrequencyHz(f) => f.is_finite() && f > 0.0,
                _ => true,
            };
            if !ok {
                return Err(SweepError::InvalidPlan(format!(
                    "invalid parameter value {}",
                    value.label()
                )));
            }
        }
        Ok(())
    }

    /// Every task of the sweep in global order: values outer, trials inner.
    pub fn tasks(&self) -> Vec<Task> {
        let mut tasks = Vec::with_capacity(self.values.len() * self.trials);
        let paired = self.settings.layout == TrialLayout::Paired;
        for (value_index, value) in self.values.iter().enumerate() {
            for trial in 0..self.trials {
                // Paired: the values of one trial share its seed (one babbling, one network per set) and its shard.
                let (index, seed) = if paired {
                    (
                        trial,
                        paired_trial_seed(self.settings.seed, self.settings.experiment, trial),
                    )
                } else {
                    (
                        tasks.len(),
                        trial_seed(self.settings.seed, self.settings.experiment, value, trial),
                    )
                };
                tasks.push(Task {
                    index,
                    value_index,
                    value: *value,
                    trial,
                    trial_seed: seed,
                });
            }
        }
        tasks
    }

    /// The part of a result file that must agree for a finished trial to be reused.
    pub fn fingerprint(&self) -> PlanFingerprint {
        self.settings.clone()
    }
}

/// The plan settings recorded in every trial file; a rerun reuses a file only when they match.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanFingerprint {
    /// The experiment.
    pub experiment: Experiment,
    /// The experiment seed: trial seeds and the movement realisation derive from it (SPEC §9.4, §9.23).
    pub seed: u64,
    /// LM epoch limit (10 000 in the paper, SPEC §6.7).
    pub epochs: usize,
    /// LM mode.
    pub mode: LmMode,
    /// Hidden units where the experiment does not vary them (15, SPEC §7.1).
    pub hidden: usize,
    /// Babbling seconds where the experiment does not vary them (15, SPEC §7.1).
    pub babbling_seconds: f64,
    /// The sensory sets trained in each trial, in order (all four, SPEC §6.1).
    pub sets: Vec<SensorySet>,
    /// How trials relate to values: one babbling and one network per set for each value, or one per trial shared
    /// by every value (Exp 3, SPEC §9.24). Files from before the field were per value.
    #[serde(default, skip_serializing_if = "TrialLayout::is_per_value")]
    pub layout: TrialLayout,
}

/// How a sweep's trials relate to its values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrialLayout {
    /// Every (value, trial) babbles and trains its own networks (Exps 1, 2, 4, 5).
    #[default]
    PerValue,
    /// Trial k babbles once and trains one network per set, scored under every value (Exp 3's frequencies,
    /// SPEC §9.24): the values are compared on the same networks. Still one result file per (value, trial).
    Paired,
}

impl TrialLayout {
    /// The layout `experiment` is published with.
    pub const fn published(experiment: Experiment) -> TrialLayout {
        match experiment {
            Experiment::Frequency => TrialLayout::Paired,
            _ => TrialLayout::PerValue,
        }
    }

    fn is_per_value(&self) -> bool {
        *self == TrialLayout::PerValue
    }
}

/// One trial of one parameter value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Task {
    /// Global index in the sweep (what `--shard` divides); in a paired plan, the trial number, so that the values of
    /// one trial stay in one shard.
    pub index: usize,
    /// Index of the value in the plan.
    pub value_index: usize,
    /// The parameter value.
    pub value: SweepValue,
    /// Trial number within the value, from 0.
    pub trial: usize,
    /// The trial's own seed (babbling, split and initialisation derive from it).
    pub trial_seed: u64,
}

impl Task {
    /// Where this task's result lives under a sweep directory.
    pub fn result_path(&self, sweep_dir: &Path) -> PathBuf {
        sweep_dir
            .join("trials")
            .join(self.value.label())
            .join(format!("trial-{:04}.json", self.trial))
    }
}

/// FNV-1a of a string: the value label enters the seed, so a custom list reproduces the same trials per value.
fn fnv1a(text: &str) -> u64 {
    text.bytes().fold(0xCBF2_9CE4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01B3)
    })
}

/// The seed of trial `trial` of `value` in `experiment` under experiment seed `seed` (SPEC §9.4).
pub fn trial_seed(seed: u64, experiment: Experiment, value: &SweepValue, trial: usize) -> u64 {
    let mut h = seeds::mix64(seed);
    h = seeds::mix64(h ^ experiment.code());
    h = seeds::mix64(h ^ fnv1a(&value.seed_label()));
    seeds::mix64(h ^ trial as u64)
}

/// The seed of trial `trial` of a [`TrialLayout::Paired`] plan, shared by all its values.
pub fn paired_trial_seed(seed: u64, experiment: Experiment, trial: usize) -> u64 {
    let mut h = seeds::mix64(seed);
    h = seeds::mix64(h ^ experiment.code());
    h = seeds::mix64(h ^ fnv1a("paired"));
    seeds::mix64(h ^ trial as u64)
}

/// The seed of the movement realisation shared by all trials of an experiment (SPEC §3.1: one realisation).
pub fn movement_seed(seed: u64, experiment: Experiment) -> u64 {
    seeds::mix64(seeds::mix64(seed ^ 0x4D4F_5645) ^ experiment.code())
}

#[cfg(test)]
mod tests;
