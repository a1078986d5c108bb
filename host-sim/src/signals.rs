//! The sensory signals (SPEC §5): the sampled [`Recording`] of a run, its twelve [`Signal`] columns and the
//! np.gradient finite differences the paper uses for accelerations and tension rates.

use estimator::{Signal, JOINT_ANGLE_COLUMN};

use crate::error::TableError;
use crate::table::SignalTable;

/// CSV column of the time since the start of the run, s.
pub const TIME_COLUMN: &str = "time_s";
/// CSV column of the joint velocity x2, rad/s.
pub const JOINT_VELOCITY_COLUMN: &str = "joint_velocity_rad_per_s";
/// CSV columns of the motor torques τ1, τ2, N·m.
pub const MOTOR_TORQUE_COLUMNS: [&str; 2] = ["motor1_torque_nm", "motor2_torque_nm"];
/// CSV column of the joint stiffness S(X), N·m/rad.
pub const JOINT_STIFFNESS_COLUMN: &str = "joint_stiffness_nm_per_rad";
/// CSV column of the reference joint angle x1d (movements only), rad.
pub const DESIRED_JOINT_ANGLE_COLUMN: &str = "desired_joint_angle_rad";
/// CSV column of the reference joint stiffness Sd (movements only), N·m/rad.
pub const DESIRED_JOINT_STIFFNESS_COLUMN: &str = "desired_joint_stiffness_nm_per_rad";

/// `np.gradient(y, dt)`: central differences `(y[k+1] − y[k−1])/(2dt)` inside, one-sided `(y[1] − y[0])/dt` and
/// `(y[n−1] − y[n−2])/dt` at the ends (SPEC notation). Fewer than two samples give zeros.
pub fn gradient(y: &[f64], dt_s: f64) -> Vec<f64> {
    let n = y.len();
    if n < 2 {
        return vec![0.0; n];
    }
    // Filled in order without zeroing first; the same expressions as the definition above.
    let two_dt = 2.0 * dt_s;
    let mut d = Vec::with_capacity(n);
    d.push((y[1] - y[0]) / dt_s);
    d.extend(y.windows(3).map(|w| (w[2] - w[0]) / two_dt));
    d.push((y[n - 1] - y[n - 2]) / dt_s);
    d
}

/// The raw per-sample quantities a simulation loop stores, before derivatives (see [`Recording::from_raw`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RawSamples {
    /// t, s.
    pub time_s: Vec<f64>,
    /// The six states x1 … x6 (rad, rad/s), one column each.
    pub states: [Vec<f64>; 6],
    /// fT1, fT2, N.
    pub tension_n: [Vec<f64>; 2],
    /// τ1, τ2 applied from this sample on, N·m.
    pub torque_nm: [Vec<f64>; 2],
    /// S(X), N·m/rad.
    pub joint_stiffness_nm_per_rad: Vec<f64>,
    /// x1d and Sd (movements only).
    pub desired: Option<[Vec<f64>; 2]>,
}

impl RawSamples {
    /// Empty columns with room for `n` samples (`with_desired`: also the two reference columns).
    pub fn with_capacity(n: usize, with_desired: bool) -> RawSamples {
        let v = || Vec::with_capacity(n);
        RawSamples {
            time_s: v(),
            states: [v(), v(), v(), v(), v(), v()],
            tension_n: [v(), v()],
            torque_nm: [v(), v()],
            joint_stiffness_nm_per_rad: v(),
            desired: if with_desired { Some([v(), v()]) } else { None },
        }
    }
}

/// Builds a [`Recording`] sample by sample into columns allocated once at their final length, computing the
/// [`gradient`]s of x4, x6, fT1, fT2 and the second gradients of fT1, fT2 as soon as their neighbours exist (one
/// pass, while the values are in cache). The result is bit-identical to [`Recording::from_raw`] on the same
/// samples: the same expressions on the same operands.
#[derive(Debug)]
pub(crate) struct RecordingBuilder {
    /// Indexed by the `C_*` constants.
    columns: [Vec<f64>; COLUMNS],
    /// Samples written so far.
    len: usize,
    with_desired: bool,
    dt_s: f64,
    two_dt: f64,
}

const COLUMNS: usize = 20;
const C_TIME: usize = 0;
const C_X: usize = 1; // x1 … x6 at C_X .. C_X + 6
const C_F1: usize = 7;
const C_F2: usize = 8;
const C_U1: usize = 9;
const C_U2: usize = 10;
const C_STIFFNESS: usize = 11;
const C_DESIRED_ANGLE: usize = 12;
const C_DESIRED_STIFFNESS: usize = 13;
const C_D_X4: usize = 14;
const C_D_X6: usize = 15;
const C_D_F1: usize = 16;
const C_D_F2: usize = 17;
const C_D2_F1: usize = 18;
const C_D2_F2: usize = 19;

impl RecordingBuilder {
    /// Room for exactly `n` samples (`with_desired`: the two reference columns too).
    pub(crate) fn with_capacity(n: usize, with_desired: bool, dt_s: f64) -> RecordingBuilder {
        let columns = core::array::from_fn(|c| {
            if with_desired || !(c == C_DESIRED_ANGLE || c == C_DESIRED_STIFFNESS) {
                vec![0.0; n]
            } else {
                Vec::new()
            }
        });
        RecordingBuilder {
            columns,
            len: 0,
            with_desired,
            dt_s,
            two_dt: 2.0 * dt_s,
        }
    }

    /// Appends one sample: time, state, tensions, torques, joint stiffness and (movements) `[x1d, Sd]`. At most `n`
    /// samples (the capacity) may be pushed.
    #[inline(always)]
    pub(crate) fn push(
        &mut self,
        time_s: f64,
        x: &[f64; 6],
        tension_n: [f64; 2],
        torque_nm: [f64; 2],
        stiffness: f64,
        desired: Option<[f64; 2]>,
    ) {
        let k = self.len;
        let c = &mut self.columns;
        c[C_TIME][k] = time_s;
        for (i, &value) in x.iter().enumerate() {
            c[C_X + i][k] = value;
        }
        c[C_F1][k] = tension_n[0];
        c[C_F2][k] = tension_n[1];
        c[C_U1][k] = torque_nm[0];
        c[C_U2][k] = torque_nm[1];
        c[C_STIFFNESS][k] = stiffness;
        if let Some([a, s]) = desired {
            if self.with_desired {
                c[C_DESIRED_ANGLE][k] = a;
                c[C_DESIRED_STIFFNESS][k] = s;
            }
        }
        self.len = k + 1;
        let (dt, two_dt) = (self.dt_s, self.two_dt);
        // (source, first gradient, second gradient or none)
        const DIFFS: [(usize, usize, usize); 4] = [
            (C_X + 3, C_D_X4, usize::MAX),
            (C_X + 5, C_D_X6, usize::MAX),
            (C_F1, C_D_F1, C_D2_F1),
            (C_F2, C_D_F2, C_D2_F2),
        ];
        if k >= 2 {
            for (src, d1, d2) in DIFFS {
                // First gradient at k − 1 (interior).
                let g = (c[src][k] - c[src][k - 2]) / two_dt;
                c[d1][k - 1] = g;
                if d2 != usize::MAX {
                    // Second gradient: at 0 once d[1] exists (k = 2), interior at k − 2 once d[k−1] exists.
                    let d = &c[d1];
                    c[d2][k - 2] = if k == 2 {
                        (d[1] - d[0]) / dt
                    } else {
                        (d[k - 1] - d[k - 3]) / two_dt
                    };
                }
            }
        } else if k == 1 {
            // One-sided first gradients at 0.
            for (src, d1, _) in DIFFS {
                c[d1][0] = (c[src][1] - c[src][0]) / dt;
            }
        }
    }

    /// The recording of the samples pushed (the one-sided differences at the end are added here).
    pub(crate) fn finish(self) -> Recording {
        let RecordingBuilder {
            mut columns,
            len: n,
            with_desired,
            dt_s,
            two_dt,
        } = self;
        for column in columns.iter_mut() {
            column.truncate(n);
        }
        if n >= 4 {
            let c = &mut columns;
            for (src, d1) in [
                (C_X + 3, C_D_X4),
                (C_X + 5, C_D_X6),
                (C_F1, C_D_F1),
                (C_F2, C_D_F2),
            ] {
                c[d1][n - 1] = (c[src][n - 1] - c[src][n - 2]) / dt_s;
            }
            for (d1, d2) in [(C_D_F1, C_D2_F1), (C_D_F2, C_D2_F2)] {
                let d = &c[d1];
                let (interior, end) = ((d[n - 1] - d[n - 3]) / two_dt, (d[n - 1] - d[n - 2]) / dt_s);
                c[d2][n - 2] = interior;
                c[d2][n - 1] = end;
            }
        } else {
            // Too short for the incremental scheme's end handling: the plain definition.
            let c = &mut columns;
            c[C_D_X4] = gradient(&c[C_X + 3], dt_s);
            c[C_D_X6] = gradient(&c[C_X + 5], dt_s);
            c[C_D_F1] = gradient(&c[C_F1], dt_s);
            c[C_D_F2] = gradient(&c[C_F2], dt_s);
            c[C_D2_F1] = gradient(&c[C_D_F1], dt_s);
            c[C_D2_F2] = gradient(&c[C_D_F2], dt_s);
        }
        let [time_s, x1, x2, x3, x4, x5, x6, f1, f2, u1, u2, stiffness, desired_angle, desired_stiffness, d_x4, d_x6, df1, df2, d2f1, d2f2] =
            columns;
        // Order of `Signal::ALL`.
        let signals = [x3, x4, d_x4, x5, x6, d_x6, f1, df1, d2f1, f2, df2, d2f2];
        Recording {
            time_s,
            joint_angle_rad: x1,
            joint_velocity_rad_per_s: x2,
            signals,
            torque_nm: [u1, u2],
            joint_stiffness_nm_per_rad: stiffness,
            desired: with_desired.then_some([desired_angle, desired_stiffness]),
        }
    }
}

/// The sampled signals of one run (babbling or a scored movement window), one entry per 1 ms sample: the time,
/// the true joint angle x1 (the network's target), its velocity, the twelve sensory [`Signal`]s, the motor
/// torques, the joint stiffness and, for movements, the reference angle and stiffness.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    time_s: Vec<f64>,
    joint_angle_rad: Vec<f64>,
    joint_velocity_rad_per_s: Vec<f64>,
    signals: [Vec<f64>; 12],
    torque_nm: [Vec<f64>; 2],
    joint_stiffness_nm_per_rad: Vec<f64>,
    desired: Option<[Vec<f64>; 2]>,
}

fn signal_index(signal: Signal) -> usize {
    signal.index()
}

impl Recording {
    /// Builds the recording from raw samples: the motor accelerations d2x3, d2x5 are `gradient(x4)`,
    /// `gradient(x6)`, the tension rates `gradient(fT)` and `gradient(gradient(fT))` (SPEC §5.2, §9.8), all on
    /// exactly the samples given (so trim before calling).
    pub fn from_raw(raw: RawSamples, dt_s: f64) -> Recording {
        let RawSamples {
            time_s,
            states,
            tension_n,
            torque_nm,
            joint_stiffness_nm_per_rad,
            desired,
        } = raw;
        let [x1, x2, x3, x4, x5, x6] = states;
        let [f1, f2] = tension_n;
        let d2x3 = gradient(&x4, dt_s);
        let d2x5 = gradient(&x6, dt_s);
        let df1 = gradient(&f1, dt_s);
        let df2 = gradient(&f2, dt_s);
        let d2f1 = gradient(&df1, dt_s);
        let d2f2 = gradient(&df2, dt_s);
        // Order of `Signal::ALL`.
        let signals = [x3, x4, d2x3, x5, x6, d2x5, f1, df1, d2f1, f2, df2, d2f2];
        Recording {
            time_s,
            joint_angle_rad: x1,
            joint_velocity_rad_per_s: x2,
            signals,
            torque_nm,
            joint_stiffness_nm_per_rad,
            desired,
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.time_s.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.time_s.is_empty()
    }

    /// Sample times, s (time since the run started; not contiguous after the in-bounds filter).
    pub fn time_s(&self) -> &[f64] {
        &self.time_s
    }

    /// The true joint angle x1, rad (π = upright): the network's target.
    pub fn joint_angle_rad(&self) -> &[f64] {
        &self.joint_angle_rad
    }

    /// The joint velocity x2, rad/s.
    pub fn joint_velocity_rad_per_s(&self) -> &[f64] {
        &self.joint_velocity_rad_per_s
    }

    /// One sensory signal.
    pub fn signal(&self, signal: Signal) -> &[f64] {
        &self.signals[signal_index(signal)]
    }

    /// Motor torque τ1 (`motor` = 0) or τ2 (`motor` = 1), N·m, held from each sample to the next.
    pub fn motor_torque_nm(&self, motor: usize) -> &[f64] {
        &self.torque_nm[motor.min(1)]
    }

    /// The joint stiffness S(X), N·m/rad.
    pub fn joint_stiffness_nm_per_rad(&self) -> &[f64] {
        &self.joint_stiffness_nm_per_rad
    }

    /// The reference joint angle x1d, rad (movements only).
    pub fn desired_joint_angle_rad(&self) -> Option<&[f64]> {
        self.desired.as_ref().map(|d| d[0].as_slice())
    }

    /// The reference joint stiffness Sd, N·m/rad (movements only).
    pub fn desired_joint_stiffness_nm_per_rad(&self) -> Option<&[f64]> {
        self.desired.as_ref().map(|d| d[1].as_slice())
    }

    /// Keeps only the samples `i` with `keep[i]` (used for the in-bounds filter of SPEC §9.6, after the
    /// derivatives were computed). Samples beyond `keep.len()` are kept. Returns how many samples were removed.
    pub fn retain(&mut self, keep: &[bool]) -> usize {
        let before = self.len();
        let filter = |v: &mut Vec<f64>| {
            let mut i = 0;
            v.retain(|_| {
                let k = keep.get(i).copied().unwrap_or(true);
                i += 1;
                k
            });
        };
        filter(&mut self.time_s);
        filter(&mut self.joint_angle_rad);
        filter(&mut self.joint_velocity_rad_per_s);
        self.signals.iter_mut().for_each(filter);
        self.torque_nm.iter_mut().for_each(filter);
        filter(&mut self.joint_stiffness_nm_per_rad);
        if let Some(d) = self.desired.as_mut() {
            d.iter_mut().for_each(filter);
        }
        before - self.len()
    }

    /// Writes [`Recording::to_table`] as CSV to `path` (atomically; see [`SignalTable::write_csv`]).
    pub fn write_csv(&self, path: impl AsRef<std::path::Path>) -> Result<(), TableError> {
        self.to_table().write_csv(path)
    }

    /// A recording from a table written by [`Recording::to_table`] (or `insideout simulate`). Needs `time_s`,
    /// `joint_angle_rad` and the twelve signal columns; the velocity, torque and stiffness columns default to
    /// zeros when absent, the reference columns to none.
    pub fn from_table(table: &SignalTable) -> Result<Recording, TableError> {
        let need = |name: &str| {
            table
                .column(name)
                .map(<[f64]>::to_vec)
                .ok_or_else(|| TableError::MissingColumn {
                    column: name.to_string(),
                })
        };
        let optional = |name: &str| {
            table
                .column(name)
                .map_or_else(|| vec![0.0; table.len()], <[f64]>::to_vec)
        };
        let mut signals: [Vec<f64>; 12] = Default::default();
        for (slot, signal) in signals.iter_mut().zip(Signal::ALL) {
            *slot = need(signal.column_name())?;
        }
        let desired = match (
            table.column(DESIRED_JOINT_ANGLE_COLUMN),
            table.column(DESIRED_JOINT_STIFFNESS_COLUMN),
        ) {
            (Some(a), Some(s)) => Some([a.to_vec(), s.to_vec()]),
            _ => None,
        };
        Ok(Recording {
            time_s: need(TIME_COLUMN)?,
            joint_angle_rad: need(JOINT_ANGLE_COLUMN)?,
            joint_velocity_rad_per_s: optional(JOINT_VELOCITY_COLUMN),
            signals,
            torque_nm: [
                optional(MOTOR_TORQUE_COLUMNS[0]),
                optional(MOTOR_TORQUE_COLUMNS[1]),
            ],
            joint_stiffness_nm_per_rad: optional(JOINT_STIFFNESS_COLUMN),
            desired,
        })
    }

    /// The recording as a named-column table: `time_s`, `joint_angle_rad`, `joint_velocity_rad_per_s`, the twelve
    /// signals under [`Signal::column_name`] (in [`Signal::ALL`] order), `motor1_torque_nm`, `motor2_torque_nm`,
    /// `joint_stiffness_nm_per_rad` and, for movements, `desired_joint_angle_rad` and
    /// `desired_joint_stiffness_nm_per_rad`.
    pub fn to_table(&self) -> SignalTable {
        let mut columns: Vec<(String, Vec<f64>)> = Vec::with_capacity(20);
        columns.push((TIME_COLUMN.to_string(), self.time_s.clone()));
        columns.push((JOINT_ANGLE_COLUMN.to_string(), self.joint_angle_rad.clone()));
        columns.push((
            JOINT_VELOCITY_COLUMN.to_string(),
            self.joint_velocity_rad_per_s.clone(),
        ));
        for (signal, values) in Signal::ALL.iter().zip(&self.signals) {
            columns.push((signal.column_name().to_string(), values.clone()));
        }
        for (name, values) in MOTOR_TORQUE_COLUMNS.iter().zip(&self.torque_nm) {
            columns.push((name.to_string(), values.clone()));
        }
        columns.push((
            JOINT_STIFFNESS_COLUMN.to_string(),
            self.joint_stiffness_nm_per_rad.clone(),
        ));
        if let Some([angle, stiffness]) = &self.desired {
            columns.push((DESIRED_JOINT_ANGLE_COLUMN.to_string(), angle.clone()));
            columns.push((DESIRED_JOINT_STIFFNESS_COLUMN.to_string(), stiffness.clone()));
        }
        SignalTable::from_columns_unchecked(columns)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The incremental builder gives the same bits as `Recording::from_raw` on the same samples, for every length
    /// (including the short ones handled by the plain definition) and with or without the reference columns.
    #[test]
    fn builder_matches_from_raw_bit_for_bit() {
        let dt = 0.001;
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 20.0 - 10.0
        };
        for with_desired in [false, true] {
            for n in 0..40 {
                let mut builder = RecordingBuilder::with_capacity(n, with_desired, dt);
                let mut raw = RawSamples::with_capacity(n, with_desired);
                for k in 0..n {
                    let x: [f64; 6] = core::array::from_fn(|_| next());
                    let (f, u, s, d) = ([next(), next()], [next(), next()], next(), [next(), next()]);
                    builder.push(k as f64 * dt, &x, f, u, s, Some(d));
                    raw.time_s.push(k as f64 * dt);
                    for (column, v) in raw.states.iter_mut().zip(x) {
                        column.push(v);
                    }
                    for i in 0..2 {
                        raw.tension_n[i].push(f[i]);
                        raw.torque_nm[i].push(u[i]);
                    }
                    raw.joint_stiffness_nm_per_rad.push(s);
                    if let Some([a, b]) = raw.desired.as_mut() {
                        a.push(d[0]);
                        b.push(d[1]);
                    }
                }
                let bits = |r: &Recording| -> Vec<Vec<u64>> {
                    let t = r.to_table();
                    t.names()
                        .iter()
                        .map(|name| t.column(name).unwrap().iter().map(|v| v.to_bits()).collect())
                        .collect()
                };
                let (built, reference) = (builder.finish(), Recording::from_raw(raw, dt));
                assert_eq!(built.len(), n);
                assert_eq!(
                    bits(&built),
                    bits(&reference),
                    "n = {n}, with_desired = {with_desired}"
                );
            }
        }
    }
}
