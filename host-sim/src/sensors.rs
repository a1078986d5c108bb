//! Sensor models: what real encoders and load cells make of the paper's ideal signals. Applied to a recording's
//! signal columns (babbling for training, test movements for scoring); the joint angle, the training target, is left
//! as it is. Every draw comes from a ChaCha8 stream of the given seed.
//!
//! Per motor angle: quantisation to encoder counts. Per tension: gain error, bias, white Gaussian noise,
//! quantisation to ADC steps over a range, and a delay in samples. Unless the model is [`SensorPreset::Ideal`], the
//! motor velocities are not taken from the state but computed from the quantised angles, and the accelerations,
//! tension rates and their rates from the signals they derive from ([`derived_from`]), all by
//! [`estimator::JointStatePredictor`] (the causal f32 filter a firmware runs), so the network reads what an MCU
//! could compute.

use std::fmt;
use std::str::FromStr;

use estimator::{JointStatePredictor, Signal};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::babbling::standard_normal;
use crate::error::TableError;
use crate::signals::Recording;

/// The signal a rate signal is the derivative of (motor velocity ← angle, acceleration ← velocity, tension rate ←
/// tension, its rate ← the tension rate); `None` for the measured signals (angles and tensions). Every source comes
/// before its rate in [`Signal::ALL`].
pub fn derived_from(signal: Signal) -> Option<Signal> {
    Some(match signal {
        Signal::Motor1Velocity => Signal::Motor1Angle,
        Signal::Motor1Acceleration => Signal::Motor1Velocity,
        Signal::Motor2Velocity => Signal::Motor2Angle,
        Signal::Motor2Acceleration => Signal::Motor2Velocity,
        Signal::Tendon1TensionRate => Signal::Tendon1Tension,
        Signal::Tendon1TensionAcceleration => Signal::Tendon1TensionRate,
        Signal::Tendon2TensionRate => Signal::Tendon2Tension,
        Signal::Tendon2TensionAcceleration => Signal::Tendon2TensionRate,
        _ => return None,
    })
}

/// The rate of change of a column sampled every `dt_s`, by [`JointStatePredictor`] (ahead 0), in f32 as a firmware
/// computes it: the estimate at each sample uses that sample and the two before.
pub fn derived_rate(x: &[f64], dt_s: f64) -> Vec<f64> {
    let Some(mut p) = JointStatePredictor::new(dt_s as f32) else {
        return vec![0.0; x.len()];
    };
    x.iter().map(|&v| f64::from(p.update(v as f32, 0).1)).collect()
}

/// One sensor's imperfections. Applied as: `gain·(x + bias) + noise`, then quantised, then delayed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorNoise {
    /// Quantisation step in the signal's unit (0: none).
    pub step: f64,
    /// SD of white Gaussian noise, in the signal's unit.
    pub noise_sd: f64,
    /// Constant bias, in the signal's unit.
    pub bias: f64,
    /// Relative gain error (0.02: reads 2 % high).
    pub gain_error: f64,
    /// Samples of delay (the first samples repeat the first reading).
    pub delay_samples: usize,
}

impl SensorNoise {
    /// A perfect sensor.
    pub const PERFECT: SensorNoise = SensorNoise {
        step: 0.0,
        noise_sd: 0.0,
        bias: 0.0,
        gain_error: 0.0,
        delay_samples: 0,
    };

    /// One reading of the value `v`, before the delay: `gain·(v + bias) + noise`, quantised.
    fn read(&self, v: f64, rng: &mut ChaCha8Rng) -> f64 {
        let mut m = (1.0 + self.gain_error) * (v + self.bias);
        if self.noise_sd > 0.0 {
            m += self.noise_sd * standard_normal(rng);
        }
        if self.step > 0.0 {
            m = (m / self.step).round() * self.step;
        }
        m
    }

    fn apply(&self, x: &[f64], rng: &mut ChaCha8Rng) -> Vec<f64> {
        let measured: Vec<f64> = x.iter().map(|&v| self.read(v, rng)).collect();
        (0..measured.len())
            .map(|k| measured[k.saturating_sub(self.delay_samples)])
            .collect()
    }
}

/// The named sensor models (`--sensors`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SensorPreset {
    /// The paper's exact signals (the default: every result of the reproduction).
    #[default]
    Ideal,
    /// 14-bit magnetic motor encoders (16 384 counts/rev, AS5047-class); load cells with 0.2 N noise SD and a
    /// 16-bit ADC over 0–1 000 N (HX711-class bridge amplifier).
    Precise,
    /// 12-bit encoders (4 096 counts/rev, AS5600-class); load cells with 1 N noise SD and a 12-bit MCU ADC over
    /// 0–1 000 N.
    Typical,
    /// 10-bit encoders (1 024 counts/rev); load cells with 5 N noise SD, 2 % gain error, a 12-bit ADC over
    /// 0–1 000 N and 1 ms (one sample) of delay.
    Harsh,
}

impl SensorPreset {
    /// All four, most exact first.
    pub const ALL: [SensorPreset; 4] = [
        SensorPreset::Ideal,
        SensorPreset::Precise,
        SensorPreset::Typical,
        SensorPreset::Harsh,
    ];

    /// `ideal`, `precise`, `typical`, `harsh`.
    pub const fn name(self) -> &'static str {
        match self {
            SensorPreset::Ideal => "ideal",
            SensorPreset::Precise => "precise",
            SensorPreset::Typical => "typical",
            SensorPreset::Harsh => "harsh",
        }
    }

    /// The preset's model.
    pub fn model(self) -> SensorModel {
        let encoder = |counts_per_rev: f64| SensorNoise {
            step: 2.0 * std::f64::consts::PI / counts_per_rev,
            ..SensorNoise::PERFECT
        };
        let load_cell = |noise_sd: f64, bits: i32, gain_error: f64, delay_samples: usize| SensorNoise {
            step: 1000.0 / 2f64.powi(bits),
            noise_sd,
            bias: 0.0,
            gain_error,
            delay_samples,
        };
        match self {
            SensorPreset::Ideal => SensorModel::IDEAL,
            SensorPreset::Precise => SensorModel {
                motor_angle: encoder(16_384.0),
                tension: load_cell(0.2, 16, 0.0, 0),
                derive_rates: true,
            },
            SensorPreset::Typical => SensorModel {
                motor_angle: encoder(4_096.0),
                tension: load_cell(1.0, 12, 0.0, 0),
                derive_rates: true,
            },
            SensorPreset::Harsh => SensorModel {
                motor_angle: encoder(1_024.0),
                tension: load_cell(5.0, 12, 0.02, 1),
                derive_rates: true,
            },
        }
    }
}

impl fmt::Display for SensorPreset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for SensorPreset {
    type Err = crate::plant::UnknownPreset;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        SensorPreset::ALL
            .into_iter()
            .find(|p| p.name() == text)
            .ok_or_else(|| crate::plant::UnknownPreset {
                given: text.to_string(),
                expected: "ideal|precise|typical|harsh",
            })
    }
}

/// What every sensor of the robot does to its signal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorModel {
    /// Both motor encoders.
    pub motor_angle: SensorNoise,
    /// Both tendon load cells.
    pub tension: SensorNoise,
    /// Whether velocities, accelerations and tension rates are computed from the measured signals (true for every
    /// preset but ideal) rather than taken from the simulation.
    pub derive_rates: bool,
}

impl SensorModel {
    /// The paper's exact signals.
    pub const IDEAL: SensorModel = SensorModel {
        motor_angle: SensorNoise::PERFECT,
        tension: SensorNoise::PERFECT,
        derive_rates: false,
    };

    /// The model with every imperfection but the delay scaled by `factor` (quantisation steps, noise SDs, biases,
    /// gain errors; 0 leaves perfect readings whose rates are still derived when the model derives them): the axis
    /// of `insideout sweep sensors`.
    pub fn scaled(&self, factor: f64) -> SensorModel {
        let scale = |n: SensorNoise| SensorNoise {
            step: n.step * factor,
            noise_sd: n.noise_sd * factor,
            bias: n.bias * factor,
            gain_error: n.gain_error * factor,
            delay_samples: n.delay_samples,
        };
        SensorModel {
            motor_angle: scale(self.motor_angle),
            tension: scale(self.tension),
            derive_rates: self.derive_rates,
        }
    }

    /// The floor these sensors set for any *static* map from one sample's signals to the joint angle, rad: the
    /// median over `recording`'s samples of the MAE σ·√(2/π), where σ² combines by inverse variance the two
    /// tendons' inversions x1 = (r_m·x3 − s1(fT1))/r_j and x1 = (s2(fT2) − r_m·x5)/r_j (SPEC §1.3), each with
    /// variance (r_m²·σ²_encoder + (ds/df)²·σ²_tension)/r_j², ds/df = 1/(b_T·(f + k_T)), and a sensor's variance its
    /// noise SD² plus step²/12 of quantisation. Gain errors and biases, which a map can learn, and delays are left
    /// out. 0 for the ideal model; `NaN` for an empty recording.
    pub fn static_floor_mae_rad(&self, recording: &Recording, plant: &crate::plant::PlantParams) -> f64 {
        let variance = |n: &SensorNoise| n.noise_sd * n.noise_sd + n.step * n.step / 12.0;
        let (encoder, tension) = (variance(&self.motor_angle), variance(&self.tension));
        let (r_m, r_j) = (plant.motor_moment_arm_m, plant.joint_moment_arm_m);
        let (k_t, b_t) = (plant.tendon_stiffness_coeff_n, plant.tendon_shape_coeff_per_m);
        let through = |f: f64| {
            let ds_df = 1.0 / (b_t * (f.max(0.0) + k_t));
            (r_m * r_m * encoder + ds_df * ds_df * tension) / (r_j * r_j)
        };
        let (f1, f2) = (
            recording.signal(Signal::Tendon1Tension),
            recording.signal(Signal::Tendon2Tension),
        );
        let mut mae: Vec<f64> = f1
            .iter()
            .zip(f2)
            .map(|(&a, &b)| {
                let (v1, v2) = (through(a), through(b));
                let combined = if v1 == 0.0 || v2 == 0.0 {
                    0.0
                } else {
                    1.0 / (1.0 / v1 + 1.0 / v2)
                };
                combined.sqrt() * (2.0 / std::f64::consts::PI).sqrt()
            })
            .collect();
        if mae.is_empty() {
            return f64::NAN;
        }
        mae.sort_by(f64::total_cmp);
        let mid = mae.len() / 2;
        if mae.len() % 2 == 1 {
            mae[mid]
        } else {
            0.5 * (mae[mid - 1] + mae[mid])
        }
    }

    /// The recording as these sensors would have measured it, with noise drawn from `seed`. The ideal model returns
    /// the recording unchanged (bit for bit).
    pub fn apply(&self, recording: &Recording, seed: u64) -> Result<Recording, TableError> {
        if *self == SensorModel::IDEAL {
            return Ok(recording.clone());
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let dt = {
            let t = recording.time_s();
            if t.len() >= 2 {
                t[1] - t[0]
            } else {
                1e-3
            }
        };
        let mut signals: Vec<Vec<f64>> = Signal::ALL
            .iter()
            .map(|&s| recording.signal(s).to_vec())
            .collect();
        for signal in Signal::ALL {
            let sensor = match signal {
                Signal::Motor1Angle | Signal::Motor2Angle => &self.motor_angle,
                Signal::Tendon1Tension | Signal::Tendon2Tension => &self.tension,
                _ => continue,
            };
            signals[signal.index()] = sensor.apply(recording.signal(signal), &mut rng);
        }
        if self.derive_rates {
            // In `Signal::ALL` order, so that an acceleration is derived from the velocity derived just before it.
            for signal in Signal::ALL {
                if let Some(source) = derived_from(signal) {
                    signals[signal.index()] = derived_rate(&signals[source.index()], dt);
                }
            }
        }
        let table = recording.to_table();
        let columns = table
            .names()
            .iter()
            .map(|name| {
                let values = match Signal::ALL.iter().find(|s| s.column_name() == name) {
                    Some(s) => std::mem::take(&mut signals[s.index()]),
                    None => table.column(name).unwrap_or_default().to_vec(),
                };
                (name.clone(), values)
            })
            .collect();
        Recording::from_table(&crate::table::SignalTable::from_columns(columns)?)
    }
}

/// The sensors of [`SensorModel`] read sample by sample, as on a running robot (`host_sim::simulate_closed_loop`):
/// each step's twelve signals ([`Signal::ALL`] order) from the plant's state and tendons.
///
/// The same imperfections as [`SensorModel::apply`] with draws from one ChaCha8 stream of the seed, taken sample by
/// sample (motor 1 angle, motor 2 angle, tendon 1, tendon 2), so the noise realisation differs from the batch one.
/// Rates: under a model that derives them, every rate signal is [`derived_rate`]'s predictor over the measured
/// signal it derives from (what training read); otherwise the velocities are the state's and every other rate is
/// the backward difference of its source (0 at the first sample).
#[derive(Debug, Clone)]
pub struct SensorStream {
    model: SensorModel,
    rng: ChaCha8Rng,
    /// Readings not yet out of each sensor's delay line, oldest first (motor 1, motor 2, tendon 1, tendon 2).
    pending: [std::collections::VecDeque<f64>; 4],
    /// One predictor a rate signal, by [`Signal::index`] (unused slots for the measured signals).
    rates: [JointStatePredictor; 12],
    previous: Option<[f64; 12]>,
    dt_s: f64,
}

impl SensorStream {
    /// The sensors of `model` sampled every `dt_s` (positive, finite), their noise drawn from `seed`.
    pub fn new(model: SensorModel, seed: u64, dt_s: f64) -> Option<SensorStream> {
        let predictor = JointStatePredictor::new(dt_s as f32)?;
        Some(SensorStream {
            model,
            rng: ChaCha8Rng::seed_from_u64(seed),
            pending: Default::default(),
            rates: [predictor; 12],
            previous: None,
            dt_s,
        })
    }

    /// The sensors' model.
    pub fn model(&self) -> &SensorModel {
        &self.model
    }

    /// This step's readings of the state `x` (SPEC §1.2 order) with tendons `tendons`.
    pub fn measure(&mut self, x: &[f64; 6], tendons: &crate::plant::Tendons) -> [f64; 12] {
        let truth = [x[2], x[4], tendons.tension_n[0], tendons.tension_n[1]];
        let ideal = self.model == SensorModel::IDEAL;
        let mut read = [0.0; 4];
        for (i, value) in truth.into_iter().enumerate() {
            read[i] = if ideal {
                value
            } else {
                let sensor = if i < 2 {
                    &self.model.motor_angle
                } else {
                    &self.model.tension
                };
                let line = &mut self.pending[i];
                line.push_back(sensor.read(value, &mut self.rng));
                if line.len() > sensor.delay_samples + 1 {
                    line.pop_front();
                }
                line.front().copied().unwrap_or(value)
            };
        }
        let mut s = [0.0; 12];
        for signal in Signal::ALL {
            let i = signal.index();
            s[i] = match signal {
                Signal::Motor1Angle => read[0],
                Signal::Motor2Angle => read[1],
                Signal::Tendon1Tension => read[2],
                Signal::Tendon2Tension => read[3],
                // Sources come first in `Signal::ALL`, so `s[source]` is already this sample's.
                _ => {
                    let source = derived_from(signal).map_or(0, Signal::index);
                    if self.model.derive_rates {
                        f64::from(self.rates[i].update(s[source] as f32, 0).1)
                    } else if signal == Signal::Motor1Velocity {
                        x[3]
                    } else if signal == Signal::Motor2Velocity {
                        x[5]
                    } else {
                        match &self.previous {
                            Some(p) => (s[source] - p[source]) / self.dt_s,
                            None => 0.0,
                        }
                    }
                }
            };
        }
        self.previous = Some(s);
        s
    }
}
