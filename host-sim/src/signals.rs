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
    let mut d = vec![0.0; n];
    if n < 2 {
        return d;
    }
    d[0] = (y[1] - y[0]) / dt_s;
    d[n - 1] = (y[n - 1] - y[n - 2]) / dt_s;
    let two_dt = 2.0 * dt_s;
    for k in 1..n - 1 {
        d[k] = (y[k + 1] - y[k - 1]) / two_dt;
    }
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
    Signal::ALL.iter().position(|s| *s == signal).unwrap_or(0)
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
