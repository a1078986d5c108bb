//! Motor babbling (SPEC §4): co-contracted, piecewise-constant random torque levels smoothed by a zero-phase
//! 50 ms moving average, driving the plant open-loop with hard stops, with the paper's acceptance rule and
//! bounded retries (SPEC §9.10).

use core::f64::consts::PI;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::integrate::{apply_hard_stop, check_finite, step, Integrator};
use crate::math;
use crate::plant::{Plant, PlantParams};
use crate::signals::{Recording, RecordingBuilder};

/// Largest babbling torque, N·m: levels are drawn in [0, 10] (SPEC §4.2).
pub const MAX_TORQUE_NM: f64 = 10.0;
/// Duration of one piecewise-constant level, s: 1/(2·10 Hz) (SPEC §4.2). Also the moving-average length (§4.3).
pub const LEVEL_PERIOD_S: f64 = 0.05;
/// A run is rejected if a tendon is ever more than this slack, m (`min(s1, s2) < −0.02 m`, SPEC §4.4).
pub const MAX_SLACK_M: f64 = 0.02;
/// A run is accepted only if the link comes within this of *both* hard stops, rad (5°, SPEC §4.4).
pub const STOP_APPROACH_TOLERANCE_RAD: f64 = 5.0 * PI / 180.0;

/// Settings of one babbling run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BabblingConfig {
    /// Duration T_b, s (exact, SPEC §9.2); the run has `T_b/dt + 1` samples (15 s ⇒ 15001).
    pub duration_s: f64,
    /// Seed of the ChaCha8 generator every draw (and every retry) comes from.
    pub seed: u64,
    /// The plant.
    pub plant: PlantParams,
    /// Integration sub-steps per 1 kHz sample: 1 (the paper's Exps 1–3), or 50 for the 20 µs "upsampled"
    /// babbling of the plant sweep and very-high stiffness (SPEC §1.5). With sub-steps, the babbling signal, the
    /// hard stops and the acceptance checks all run on the fine grid; every `sub_steps_per_sample`-th sample of
    /// the state and the input is kept.
    pub sub_steps_per_sample: u32,
    /// Integration scheme (Euler by default, SPEC §9.15).
    pub integrator: Integrator,
    /// Retries allowed after the first attempt before giving up (SPEC §9.10; default 1000).
    pub max_retries: u32,
    /// SD of motor 2's level about motor 1's, N·m (co-contraction, SPEC §4.2; 0.5).
    pub cocontraction_sd_nm: f64,
}

impl Default for BabblingConfig {
    /// 15 s, seed 0, the paper's plant at 1 kHz (no sub-steps), Euler, 1000 retries, co-contraction SD 0.5 N·m.
    fn default() -> Self {
        BabblingConfig {
            duration_s: 15.0,
            seed: 0,
            plant: PlantParams::default(),
            sub_steps_per_sample: 1,
            integrator: Integrator::Euler,
            max_retries: 1000,
            cocontraction_sd_nm: 0.5,
        }
    }
}

impl BabblingConfig {
    /// The babbling of the plant sweep and very-high-stiffness experiments: 20 µs sub-steps (50 per sample).
    pub fn upsampled(plant: PlantParams, duration_s: f64, seed: u64) -> Self {
        BabblingConfig {
            duration_s,
            seed,
            plant,
            sub_steps_per_sample: 50,
            ..BabblingConfig::default()
        }
    }

    /// Number of 1 kHz samples, `T_b/dt + 1` (SPEC §5.1).
    pub fn sample_count(&self) -> usize {
        input_sample_count(self.duration_s, self.plant.dt_s) + 1
    }

    /// Checks the plant and every setting.
    pub fn validate(&self) -> Result<(), SimError> {
        self.plant.validate()?;
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            return Err(SimError::InvalidParameter {
                name: "duration_s",
                value: self.duration_s,
                reason: "must be positive and finite",
            });
        }
        if self.sub_steps_per_sample == 0 {
            return Err(SimError::InvalidParameter {
                name: "sub_steps_per_sample",
                value: 0.0,
                reason: "must be at least 1",
            });
        }
        if !(self.cocontraction_sd_nm.is_finite() && self.cocontraction_sd_nm >= 0.0) {
            return Err(SimError::InvalidParameter {
                name: "cocontraction_sd_nm",
                value: self.cocontraction_sd_nm,
                reason: "must be non-negative and finite",
            });
        }
        let fine_dt = self.plant.dt_s / f64::from(self.sub_steps_per_sample);
        let taps = level_samples(fine_dt);
        if taps == 0 {
            return Err(SimError::InvalidParameter {
                name: "dt_s",
                value: self.plant.dt_s,
                reason: "longer than the 50 ms babbling level period",
            });
        }
        let n = input_sample_count(self.duration_s, self.plant.dt_s) * self.sub_steps_per_sample as usize;
        if n <= 3 * taps {
            return Err(SimError::InvalidParameter {
                name: "duration_s",
                value: self.duration_s,
                reason:
                    "too short: the zero-phase smoothing needs more than 3 level periods (150 ms) of input",
            });
        }
        Ok(())
    }
}

fn input_sample_count(duration_s: f64, dt_s: f64) -> usize {
    (duration_s / dt_s).round() as usize
}

fn level_samples(dt_s: f64) -> usize {
    (LEVEL_PERIOD_S / dt_s).round() as usize
}

/// The two babbling torque signals of one attempt on its integration grid, N·m.
#[derive(Debug, Clone, PartialEq)]
pub struct BabblingInputs {
    /// The piecewise-constant levels before smoothing (SPEC §4.2), one entry per input sample.
    pub levels_nm: [Vec<f64>; 2],
    /// The smoothed, clipped torques actually applied (SPEC §4.3); `u(0) = 0` exactly.
    pub torque_nm: [Vec<f64>; 2],
}

/// Draws the babbling signals for `n_inputs` input samples of period `dt_s` (SPEC §4.2–§4.3):
/// - 50 ms levels: boundaries at every 50 ms, the last one at `n_inputs`; samples before the first boundary stay 0;
///   per level `u1 ~ U(0, 10)`, then `u2 ~ N(u1, sd)` clipped to [0, 10] (drawn in that order);
/// - each channel smoothed by [`filtfilt_moving_average`] with 50 ms of taps, then clipped to [0, 10].
pub fn babbling_inputs(
    rng: &mut impl Rng,
    n_inputs: usize,
    dt_s: f64,
    cocontraction_sd_nm: f64,
) -> Result<BabblingInputs, SimError> {
    let level = level_samples(dt_s);
    if level == 0 {
        return Err(SimError::InvalidParameter {
            name: "dt_s",
            value: dt_s,
            reason: "longer than a babbling level",
        });
    }
    let mut u1 = vec![0.0; n_inputs];
    let mut u2 = vec![0.0; n_inputs];
    let boundaries = n_inputs.div_ceil(level);
    for m in 1..boundaries {
        let start = m * level;
        let end = ((m + 1) * level).min(n_inputs);
        let a: f64 = rng.random_range(0.0..MAX_TORQUE_NM);
        let z = standard_normal(rng);
        let b = (a + cocontraction_sd_nm * z).clamp(0.0, MAX_TORQUE_NM);
        u1[start..end].fill(a);
        u2[start..end].fill(b);
    }
    let clip = |mut v: Vec<f64>| {
        v.iter_mut().for_each(|x| *x = x.clamp(0.0, MAX_TORQUE_NM));
        v
    };
    let s1 = clip(filtfilt_moving_average(&u1, level)?);
    let s2 = clip(filtfilt_moving_average(&u2, level)?);
    Ok(BabblingInputs {
        levels_nm: [u1, u2],
        torque_nm: [s1, s2],
    })
}

/// One standard-normal draw by the Box–Muller transform from two uniforms of `rng` (portable: `libm` only).
pub fn standard_normal(rng: &mut impl Rng) -> f64 {
    // u1 in (0, 1] so that ln(u1) is finite.
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    math::sqrt(-2.0 * math::ln(u1)) * math::sin_cos(2.0 * PI * u2).1
}

/// Zero-phase moving average with `scipy.signal.filtfilt` semantics (SPEC §4.3): an FIR of `taps` coefficients
/// `1/taps`, odd-reflection padding of `3·taps` samples on each side, a forward pass started at the steady state
/// of the first padded value, a backward pass started at the steady state of its last value, padding stripped.
/// The net kernel is a triangle `taps·2 − 1` samples wide. Needs more than `3·taps` samples.
///
/// Running sums keep it O(n); they are re-summed exactly every `taps` samples (aligned on the signal's first
/// sample), so an all-zero start (the babbling's first 50 ms) gives exact zeros.
pub fn filtfilt_moving_average(x: &[f64], taps: usize) -> Result<Vec<f64>, SimError> {
    let n = x.len();
    let pad = 3 * taps;
    if taps == 0 || n <= pad {
        return Err(SimError::InvalidParameter {
            name: "signal_length",
            value: n as f64,
            reason: "the zero-phase moving average needs more than 3·taps samples",
        });
    }
    let len = n + 2 * pad;
    let mut ext = Vec::with_capacity(len);
    ext.extend((0..pad).map(|i| 2.0 * x[0] - x[pad - i]));
    ext.extend_from_slice(x);
    ext.extend((0..pad).map(|j| 2.0 * x[n - 1] - x[n - 2 - j]));
    let inv = 1.0 / taps as f64;
    // The running sums restart at every multiple of `taps` (`pad` is one, so this is the signal's alignment). Blocks
    // away from the ends need no index clamping and run over plain slices (same additions, same order).

    // Forward: y[i] = mean(ext[i−taps+1 ..= i]), ext[<0] = ext[0]; re-summed at i ≡ 0 (mod taps).
    let mut y = Vec::with_capacity(len);
    for start in (0..len).step_by(taps) {
        let end = (start + taps).min(len);
        if start + 1 >= taps {
            let mut sum: f64 = ext[start + 1 - taps..=start].iter().rev().copied().sum();
            y.push(sum * inv);
            y.extend(
                ext[start + 1..end]
                    .iter()
                    .zip(&ext[start + 1 - taps..end - taps])
                    .map(|(a, b)| {
                        sum += a - b;
                        sum * inv
                    }),
            );
        } else {
            let mut sum: f64 = (0..taps).map(|j| ext[start.saturating_sub(j)]).sum();
            y.push(sum * inv);
            for i in start + 1..end {
                sum += ext[i] - ext[i.saturating_sub(taps)];
                y.push(sum * inv);
            }
        }
    }
    // Backward: z[i] = mean(y[i ..= i+taps−1]), y[>len−1] = y[len−1]; re-summed at i = len−1 and at i ≡ 0
    // (mod taps). Only z[pad ..] is stored (as z[i − pad]) and the pass stops at i = pad (a re-sum point).
    let last = len - 1;
    let at_end = |v: &[f64], i: usize| v[i.min(last)];
    let mut z = vec![0.0; len - pad];
    let mut r = last;
    loop {
        let unclamped = r + taps <= len;
        let mut sum: f64 = if unclamped {
            y[r..r + taps].iter().copied().sum()
        } else {
            (0..taps).map(|j| at_end(&y, r + j)).sum()
        };
        z[r - pad] = sum * inv;
        if r <= pad {
            break;
        }
        // The next re-sum point: the largest multiple of taps below r (≥ pad, itself a multiple of taps).
        let next = (r - 1) / taps * taps;
        if unclamped {
            let out = &mut z[next + 1 - pad..r - pad];
            let new = &y[next + 1..r];
            let old = &y[next + 1 + taps..r + taps];
            for ((o, a), b) in out.iter_mut().zip(new).zip(old).rev() {
                sum += a - b;
                *o = sum * inv;
            }
        } else {
            for i in (next + 1..r).rev() {
                sum += y[i] - at_end(&y, i + taps);
                z[i - pad] = sum * inv;
            }
        }
        r = next;
    }
    z.truncate(n);
    Ok(z)
}

/// Why an attempt was accepted or rejected (SPEC §4.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Acceptance {
    /// Both stops approached within 5° and no tendon more than 2 cm slack.
    Accepted,
    /// `min(s1, s2) < −0.02 m` at some sample.
    RejectedSlack,
    /// The link did not come within 5° of both stops.
    RejectedRange,
}

/// The acceptance rule over a whole run (SPEC §4.4): reject if `min(s1, s2) < −0.02 m`; otherwise accept iff
/// `|min x1 − LB| ≤ 5°` and `|max x1 − UB| ≤ 5°`.
pub fn acceptance(
    min_stretch_m: f64,
    min_angle_rad: f64,
    max_angle_rad: f64,
    plant: &PlantParams,
) -> Acceptance {
    if min_stretch_m < -MAX_SLACK_M {
        Acceptance::RejectedSlack
    } else if (min_angle_rad - plant.joint_angle_lower_bound_rad).abs() <= STOP_APPROACH_TOLERANCE_RAD
        && (max_angle_rad - plant.joint_angle_upper_bound_rad).abs() <= STOP_APPROACH_TOLERANCE_RAD
    {
        Acceptance::Accepted
    } else {
        Acceptance::RejectedRange
    }
}

/// An accepted babbling run.
#[derive(Debug, Clone, PartialEq)]
pub struct Babbling {
    /// The `T_b/dt + 1` samples at 1 kHz (SPEC §5.1), derivatives computed on them. Its torque columns hold the
    /// input applied from each sample on; the last sample repeats the last input.
    pub recording: Recording,
    /// Attempts rejected before this one (`slack_rejections + range_rejections`).
    pub retries: u32,
    /// Rejections because a tendon went more than 2 cm slack.
    pub slack_rejections: u32,
    /// Rejections because the link did not approach both stops.
    pub range_rejections: u32,
    /// The applied torques τ1, τ2 at 1 kHz, N·m: `n − 1` input samples (SPEC §1.5).
    pub inputs_nm: [Vec<f64>; 2],
    /// The configuration that produced it.
    pub config: BabblingConfig,
}

impl Babbling {
    /// Fraction of samples at which the link sits exactly on a hard stop.
    pub fn fraction_at_hard_stops(&self) -> f64 {
        let p = &self.config.plant;
        let x1 = self.recording.joint_angle_rad();
        let pinned = x1
            .iter()
            .filter(|&&a| a == p.joint_angle_lower_bound_rad || a == p.joint_angle_upper_bound_rad)
            .count();
        pinned as f64 / x1.len().max(1) as f64
    }
}

enum Attempt {
    Accepted(Box<Recording>),
    Rejected(Acceptance),
}

/// Runs motor babbling (SPEC §4.4): draw signals, simulate open-loop with hard stops from x1 = π at rest (the motors
/// at static equilibrium for u(0), i.e. zero stretch), apply the acceptance rule, and retry with fresh draws from
/// the same seeded generator up to `max_retries` times.
pub fn babble(config: &BabblingConfig) -> Result<Babbling, SimError> {
    config.validate()?;
    let plant = Plant::new(config.plant)?;
    let sub = config.sub_steps_per_sample as usize;
    let n_inputs = input_sample_count(config.duration_s, config.plant.dt_s);
    let fine_dt = config.plant.dt_s / sub as f64;
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let (mut slack, mut range) = (0u32, 0u32);
    for attempt in 0..=config.max_retries {
        // The unsmoothed levels are not needed past the smoothing: freed here, before the recording is allocated.
        let BabblingInputs { torque_nm, .. } =
            babbling_inputs(&mut rng, n_inputs * sub, fine_dt, config.cocontraction_sd_nm)?;
        match run_attempt(&plant, config, &torque_nm, attempt)? {
            Attempt::Accepted(recording) => {
                let inputs_nm = if sub == 1 {
                    torque_nm
                } else {
                    [
                        torque_nm[0].iter().step_by(sub).copied().collect(),
                        torque_nm[1].iter().step_by(sub).copied().collect(),
                    ]
                };
                return Ok(Babbling {
                    recording: *recording,
                    retries: attempt,
                    slack_rejections: slack,
                    range_rejections: range,
                    inputs_nm,
                    config: *config,
                });
            }
            Attempt::Rejected(Acceptance::RejectedSlack) => slack += 1,
            Attempt::Rejected(_) => range += 1,
        }
    }
    Err(SimError::BabblingRetriesExhausted {
        attempts: config.max_retries.saturating_add(1),
        slack_rejections: slack,
        range_rejections: range,
    })
}

fn run_attempt(
    plant: &Plant,
    config: &BabblingConfig,
    u: &[Vec<f64>; 2],
    attempt: u32,
) -> Result<Attempt, SimError> {
    // Each attempt starts the effects afresh (spools centred, drift clock at 0).
    let mut plant = *plant;
    let plant = &mut plant;
    let p = *plant.params();
    let p = &p;
    let sub = config.sub_steps_per_sample as usize;
    let fine_dt = p.dt_s / sub as f64;
    let n_fine = u[0].len();
    let n_out = n_fine / sub + 1;
    let (lb, ub) = (p.joint_angle_lower_bound_rad, p.joint_angle_upper_bound_rad);
    let mut raw = RecordingBuilder::with_capacity(n_out, false, p.dt_s);
    let mut x = plant.static_motor_state(PI, [u[0][0], u[1][0]]);
    plant.start_effects(&x, 0.0);
    let (mut min_stretch, mut min_x1, mut max_x1) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    let context = || format!("babbling attempt {}", attempt + 1);
    check_finite(&x, &context, 0, fine_dt)?;
    // k % sub, kept as a counter.
    let mut phase = 0;
    for k in 0..=n_fine {
        let tendons = plant.tendons(&x);
        min_stretch = min_stretch.min(tendons.stretch_m[0]).min(tendons.stretch_m[1]);
        min_x1 = min_x1.min(x[0]);
        max_x1 = max_x1.max(x[0]);
        if min_stretch < -MAX_SLACK_M {
            // Rejected whatever follows; the draws of the next attempt do not depend on the rest of this run.
            return Ok(Attempt::Rejected(Acceptance::RejectedSlack));
        }
        let input = [u[0][k.min(n_fine - 1)], u[1][k.min(n_fine - 1)]];
        if phase == 0 {
            raw.push(
                (k / sub) as f64 * p.dt_s,
                &x,
                tendons.tension_n,
                input,
                plant.joint_stiffness_nm_per_rad(&tendons),
                None,
            );
        }
        if k == n_fine {
            break;
        }
        phase += 1;
        if phase == sub {
            phase = 0;
        }
        let mut next = step(plant, config.integrator, &x, &tendons, input, fine_dt);
        apply_hard_stop(&mut next, x[0], lb, ub, fine_dt);
        check_finite(&next, &context, k + 1, fine_dt)?;
        plant.advance_effects(&x, &next, fine_dt);
        x = next;
    }
    match acceptance(min_stretch, min_x1, max_x1, p) {
        Acceptance::Accepted => Ok(Attempt::Accepted(Box::new(raw.finish()))),
        rejected => Ok(Attempt::Rejected(rejected)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The straightforward running-sum filter (re-summed where `aligned`, every index clamped), kept as the
    /// definition the blocked implementation must reproduce bit for bit.
    fn reference_filtfilt(x: &[f64], taps: usize) -> Option<Vec<f64>> {
        let n = x.len();
        let pad = 3 * taps;
        if taps == 0 || n <= pad {
            return None;
        }
        let len = n + 2 * pad;
        let mut ext = Vec::with_capacity(len);
        ext.extend((0..pad).map(|i| 2.0 * x[0] - x[pad - i]));
        ext.extend_from_slice(x);
        ext.extend((0..pad).map(|j| 2.0 * x[n - 1] - x[n - 2 - j]));
        let inv = 1.0 / taps as f64;
        let aligned = |i: usize| i >= pad && (i - pad) % taps == 0 || i < pad && (pad - i) % taps == 0;

        // Forward: y[i] = mean(ext[i−taps+1 ..= i]), ext[<0] = ext[0].
        let at = |v: &[f64], i: isize| v[i.max(0) as usize];
        let mut y = vec![0.0; len];
        let mut sum = 0.0;
        for i in 0..len {
            if i == 0 || aligned(i) {
                sum = (0..taps).map(|j| at(&ext, i as isize - j as isize)).sum();
            } else {
                sum += ext[i] - at(&ext, i as isize - taps as isize);
            }
            y[i] = sum * inv;
        }
        // Backward: z[i] = mean(y[i ..= i+taps−1]), y[>len−1] = y[len−1].
        let last = len - 1;
        let at_end = |v: &[f64], i: usize| v[i.min(last)];
        let mut z = vec![0.0; len];
        for i in (0..len).rev() {
            if i == last || aligned(i) {
                sum = (0..taps).map(|j| at_end(&y, i + j)).sum();
            } else {
                sum += y[i] - at_end(&y, i + taps);
            }
            z[i] = sum * inv;
        }
        z.truncate(pad + n);
        z.drain(..pad);
        Some(z)
    }

    #[test]
    fn filtfilt_matches_reference_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for taps in [1usize, 2, 3, 5, 7, 50, 64] {
            for extra in [
                1usize,
                2,
                3,
                taps.saturating_sub(1),
                taps,
                taps + 1,
                2 * taps + 3,
                1000,
            ] {
                if extra == 0 {
                    continue;
                }
                let n = 3 * taps + extra;
                for kind in 0..3 {
                    let x: Vec<f64> = (0..n)
                        .map(|i| match kind {
                            0 => rng.random_range(-10.0..10.0),
                            1 if i < n / 3 => 0.0,
                            1 => rng.random_range(0.0..10.0),
                            _ if rng.random::<f64>() < 0.5 => -0.0,
                            _ => 0.0,
                        })
                        .collect();
                    let expected = reference_filtfilt(&x, taps).unwrap();
                    let got = filtfilt_moving_average(&x, taps).unwrap();
                    let bits = |v: &[f64]| v.iter().map(|a| a.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&got), bits(&expected), "taps {taps}, n {n}, kind {kind}");
                }
            }
        }
    }
}
