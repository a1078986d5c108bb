//! The closed-loop table of `insideout sweep closed-loop` (docs/closed-loop.md): per sensors, controller and
//! feedback, and set, the tracking on the estimate by movement beside the same controller on the true joint state
//! and the paper's controller on the true state.

use std::fmt::Write as _;

use estimator::SensorySet;
use host_sim::{Movement, SensorPreset};

use super::plan::SweepValue;
use super::records::TrialResult;
use super::summary::MeanSd;

/// One row's runs, by movement (in [`Movement::ALL`] order).
#[derive(Default)]
struct Row {
    /// RMS under estimate feedback, degrees.
    rms: [Vec<f64>; 4],
    /// Ratio to the same controller on the true joint state.
    same: [Vec<f64>; 4],
    /// Ratio to the paper's controller on the true state.
    paper: [Vec<f64>; 4],
    runs: usize,
    ended_early: usize,
    /// The earliest early end, s, and its reason.
    first_end: Option<String>,
}

/// `(delay, sensors index, value label)`, in the sweep's order.
type ValueKey = (u16, usize, String);

/// A table row's key: the value, the feedback's index, the set's.
type RowKey = (ValueKey, usize, usize);

fn value_key(t: &TrialResult) -> ValueKey {
    match t.value {
        SweepValue::ClosedLoop {
            delay_samples,
            sensors,
        } => (
            delay_samples,
            SensorPreset::ALL.iter().position(|&p| p == sensors).unwrap_or(0),
            t.value_label.clone(),
        ),
        _ => (0, 0, t.value_label.clone()),
    }
}

/// The closed-loop table: one row per value (sensors, delay), feedback (controller, filter, tensions) and set, each
/// cell the four movements' means over the trials (angle-sin-stiff-sin, angle-sin-stiff-step, angle-step-stiff-sin,
/// angle-step-stiff-step). `None` when no trial has closed-loop scores.
pub fn closed_loop_markdown(trials: &[TrialResult]) -> Option<String> {
    // Feedbacks in the order the trials list them.
    let mut feedbacks: Vec<String> = Vec::new();
    let mut rows: std::collections::BTreeMap<RowKey, Row> = Default::default();
    for t in trials {
        for n in &t.networks {
            for c in &n.closed_loop {
                let feedback = match feedbacks.iter().position(|f| *f == c.feedback) {
                    Some(i) => i,
                    None => {
                        feedbacks.push(c.feedback.clone());
                        feedbacks.len() - 1
                    }
                };
                let set = SensorySet::ALL.iter().position(|&x| x == n.set).unwrap_or(0);
                let movement = Movement::ALL.iter().position(|&x| x == c.movement).unwrap_or(0);
                let row = rows.entry((value_key(t), feedback, set)).or_default();
                row.runs += 1;
                if let Some(e) = &c.ended_early {
                    row.ended_early += 1;
                    row.first_end.get_or_insert_with(|| e.clone());
                }
                let Some(rms) = c.rms_deg.filter(|_| c.ended_early.is_none()) else {
                    continue;
                };
                row.rms[movement].push(rms);
                if let Some(same) = c.same_controller_rms_deg.filter(|&v| v > 0.0) {
                    row.same[movement].push(rms / same);
                }
                if let Some(truth) = c.true_state_rms_deg.filter(|&v| v > 0.0) {
                    row.paper[movement].push(rms / truth);
                }
            }
        }
    }
    if rows.is_empty() {
        return None;
    }
    let mut out = String::from(
        "## Beyond the paper: closed loop on the estimate\n\n`insideout sweep closed-loop` (docs/closed-loop.md). \
         Each trial trains its networks on babbling as the value's sensors read it (behind the preset's recipe input \
         low-pass) and runs every movement whole on each feedback. `feedback`: the controller (the paper's f64 \
         controller where no name is given; `fbl`, `pd`, `sliding-mode`: the portable f32 controllers the firmware \
         runs), the angle and velocity filter and the controller's tensions. Each cell lists the four movements \
         (angle-sin-stiff-sin, angle-sin-stiff-step, angle-step-stiff-sin, angle-step-stiff-step), means over the \
         runs that finished: the tracking RMS of |x1 − x1d| over the scored window (°); the ratio to the same \
         controller fed the true joint angle and velocity under the same sensors (— for the paper's controller on \
         model tensions); the ratio to the paper's controller on the true state (noise-free). `ended early`: runs \
         that did not finish the movement (slack tendon, torque limit, the supervisor's safe state), of all runs, \
         with the first one's reason.\n\n\
         | value | feedback | set | RMS, estimate (°) | × same controller, true joint state | worst × | × paper, true state | ended early |\n\
         |---|---|---|---|---|---|---|---|\n",
    );
    let list = |cells: &[Vec<f64>; 4], digits: usize| -> String {
        cells
            .iter()
            .map(|v| match v.is_empty() {
                true => "—".to_string(),
                false => format!("{:.*}", digits, MeanSd::of(v).mean),
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    for (((_, _, label), feedback, set), row) in &rows {
        let worst = row.same.iter().flatten().copied().fold(f64::NAN, f64::max);
        let ended = match &row.first_end {
            Some(first) => format!("{} of {} (first: {first})", row.ended_early, row.runs),
            None => format!("0 of {}", row.runs),
        };
        let _ = writeln!(
            out,
            "| {label} | {} | {} | {} | {} | {} | {} | {ended} |",
            feedbacks[*feedback],
            SensorySet::ALL[*set],
            list(&row.rms, 4),
            list(&row.same, 2),
            if worst.is_nan() {
                "—".to_string()
            } else {
                format!("{worst:.2}")
            },
            list(&row.paper, 2),
        );
    }
    Some(out)
}
