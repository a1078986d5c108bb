//! The closed-loop study's figures: what it measures, the tracking. `closed-loop_tracking`: the tracking RMS on
//! the estimate (°, log) by sensor preset, for the controllers a robot would run (PD and sliding mode on the
//! bio-inspired estimate, PD on the motor-only one, the paper's controller on its recommended feedback), the
//! paper's controller on the true state with ideal sensors as the dashed reference; `closed-loop_ratio`: the same
//! runs' ratio to their controller fed the true joint state under the same sensors (1 is the dashed line). Means
//! ± SD over the runs that finished; a case whose runs all ended early has no dot.

use std::path::{Path, PathBuf};

use estimator::SensorySet;
use host_sim::{LoopFeedback, Movement};

use super::categorical::{CategoryChart, CategoryPanel, CategorySeries, Marker};
use super::{case_label, set_colour, write_figure};
use crate::plots::PlotError;
use crate::sweep::records::TrialResult;
use crate::sweep::summary::MeanSd;

/// The series of the figures: a set, the controller (`None`: the paper's, on the set's recommended feedback), its
/// marker.
const SERIES: [(SensorySet, Option<&str>, Marker); 4] = [
    (SensorySet::BioInspired, Some("pd"), Marker::Circle),
    (SensorySet::BioInspired, Some("sliding-mode"), Marker::Triangle),
    (SensorySet::BioInspired, None, Marker::Square),
    (SensorySet::MotorPosVel, Some("pd"), Marker::Ring),
];

/// Whether a score's feedback label is `controller`'s (`pd (f32): observer-40hz, …`), or for `None` the paper's
/// controller on the set's recommended feedback.
fn is_series(feedback: &str, set: SensorySet, controller: Option<&str>) -> bool {
    match controller {
        Some(name) => feedback
            .strip_prefix(name)
            .is_some_and(|rest| rest.starts_with(" (")),
        None => feedback == LoopFeedback::recommended(set, 1).recipe_label(),
    }
}

/// What a figure reads of a finished run: its RMS on the estimate, the ratio to its controller on the true joint
/// state, or the paper's controller on the true state (the reference).
#[derive(Clone, Copy)]
enum Measure {
    Rms,
    SameControllerRatio,
}

/// Per case (value, in sweep order) and movement, the values of `measure` for one series.
fn series_points(
    trials: &[TrialResult],
    cases: &[String],
    movement: Movement,
    (set, controller): (SensorySet, Option<&str>),
    measure: Measure,
) -> Vec<Option<(f64, f64)>> {
    cases
        .iter()
        .map(|case| {
            let values: Vec<f64> = trials
                .iter()
                .filter(|t| &case_label(&t.value) == case)
                .flat_map(|t| t.networks.iter().filter(|n| n.set == set))
                .flat_map(|n| &n.closed_loop)
                .filter(|c| c.movement == movement && c.ended_early.is_none())
                .filter(|c| is_series(&c.feedback, set, controller))
                .filter_map(|c| {
                    let rms = c.rms_deg?;
                    match measure {
                        Measure::Rms => Some(rms),
                        Measure::SameControllerRatio => c
                            .same_controller_rms_deg
                            .filter(|&v| v > 0.0)
                            .map(|same| rms / same),
                    }
                })
                .collect();
            (!values.is_empty()).then(|| {
                let m = MeanSd::of(&values);
                (m.mean, m.sd)
            })
        })
        .collect()
}

/// The paper's controller on the true state (noise-free: the same in every case), mean over the trials' runs of
/// `movement`, degrees.
fn paper_true_state_deg(trials: &[TrialResult], movement: Movement) -> Option<f64> {
    let values: Vec<f64> = trials
        .iter()
        .flat_map(|t| &t.networks)
        .flat_map(|n| &n.closed_loop)
        .filter(|c| c.movement == movement)
        .filter_map(|c| c.true_state_rms_deg)
        .collect();
    (!values.is_empty()).then(|| MeanSd::of(&values).mean)
}

fn chart(trials: &[TrialResult], measure: Measure) -> Option<CategoryChart> {
    let mut ordered: Vec<&TrialResult> = trials.iter().collect();
    ordered.sort_by(|a, b| a.value.axis_value().total_cmp(&b.value.axis_value()));
    let mut cases: Vec<String> = Vec::new();
    for t in ordered {
        let case = case_label(&t.value);
        if !cases.contains(&case) {
            cases.push(case);
        }
    }
    let movements: Vec<Movement> = Movement::ALL
        .into_iter()
        .filter(|&m| {
            trials.iter().any(|t| {
                t.networks
                    .iter()
                    .any(|n| n.closed_loop.iter().any(|c| c.movement == m))
            })
        })
        .collect();
    if cases.is_empty() || movements.is_empty() {
        return None;
    }
    let panels: Vec<CategoryPanel> = movements
        .iter()
        .map(|&movement| {
            let reference = match measure {
                Measure::Rms => paper_true_state_deg(trials, movement)
                    .map(|v| (v, "paper's controller, true state, ideal".to_string())),
                Measure::SameControllerRatio => Some((1.0, "true joint state".to_string())),
            };
            CategoryPanel {
                caption: movement.name().to_string(),
                reference,
                series: SERIES
                    .iter()
                    .map(|&(set, controller, marker)| CategorySeries {
                        label: format!("{} · {}", set.cli_name(), controller.unwrap_or("paper's")),
                        colour: match (set, controller) {
                            (SensorySet::BioInspired, Some("sliding-mode")) => {
                                plotters::style::RGBColor(140, 20, 20)
                            }
                            (SensorySet::BioInspired, None) => plotters::style::RGBColor(240, 140, 60),
                            _ => set_colour(set),
                        },
                        marker,
                        points: series_points(trials, &cases, movement, (set, controller), measure),
                    })
                    .filter(|s| s.points.iter().any(Option::is_some))
                    .collect(),
            }
        })
        .collect();
    if panels.iter().all(|p| p.series.is_empty()) {
        return None;
    }
    Some(match measure {
        Measure::Rms => CategoryChart {
            cases,
            x_title: "sensors, the networks trained on their babbling (no dot: every run ended early)"
                .to_string(),
            y_title: "tracking RMS on the estimate (°)".to_string(),
            log_y: true,
            panels,
        },
        Measure::SameControllerRatio => CategoryChart {
            cases,
            x_title: "sensors, the networks trained on their babbling (no dot: every run ended early)"
                .to_string(),
            y_title: "× the same controller on the true joint state".to_string(),
            log_y: true,
            panels,
        },
    })
}

/// Writes `closed-loop_tracking` and `closed-loop_ratio` (PNG and SVG) into `dir` from the closed-loop trials;
/// returns the paths. [`PlotError::NoData`] when no trial has a score of the figures' controllers.
pub fn plot_tracking(dir: &Path, trials: &[TrialResult]) -> Result<Vec<PathBuf>, PlotError> {
    let trials: Vec<TrialResult> = trials
        .iter()
        .filter(|t| matches!(t.value, crate::sweep::plan::SweepValue::ClosedLoop { .. }))
        .cloned()
        .collect();
    let mut written = Vec::new();
    for (name, measure) in [
        ("closed-loop_tracking", Measure::Rms),
        ("closed-loop_ratio", Measure::SameControllerRatio),
    ] {
        let Some(chart) = chart(&trials, measure) else {
            return Err(PlotError::NoData {
                path: dir.join(format!("{name}.png")),
            });
        };
        written.extend(write_figure(dir, name, &|root| chart.draw(root), &|root| {
            chart.draw(root)
        })?);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn series_are_told_apart_by_their_feedback_labels() {
        let bio = SensorySet::BioInspired;
        assert!(is_series(
            "pd (f32): observer-40hz, measured-rates tensions",
            bio,
            Some("pd")
        ));
        assert!(!is_series(
            "sliding-mode (f32): observer-40hz, measured-rates tensions",
            bio,
            Some("pd")
        ));
        assert!(is_series(
            "sliding-mode (f64): observer-40hz, measured-rates tensions",
            bio,
            Some("sliding-mode")
        ));
        assert!(is_series("predictor, measured-rates tensions", bio, None));
        assert!(!is_series("predictor, model tensions", bio, None));
        assert!(is_series(
            "predictor, model tensions",
            SensorySet::MotorPosVel,
            None
        ));
    }
}
