//! The qualitative claims of SPEC §7.2, checked one by one on whatever the summary rows hold.

use estimator::SensorySet;
use host_sim::{MotorDampingPreset, Movement, PlantPreset, TendonPreset};

use crate::sweep::plan::{Experiment, SweepValue};
use crate::sweep::summary::{format_deg, SummaryRow};

/// One checked claim: what was compared, and whether the claim holds on it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Claim {
    /// The comparison with its numbers, ending in the verdict.
    pub text: String,
    /// Whether the claim holds.
    pub holds: bool,
}

fn verdict(holds: bool) -> &'static str {
    if holds {
        "holds"
    } else {
        "does NOT hold"
    }
}

/// The verdict on the means, and, where the medians give the other one, both with the medians' figures.
fn verdict_beside_medians(holds: bool, on_medians: Option<(bool, String)>) -> String {
    match on_medians {
        Some((medians_hold, figures)) if medians_hold != holds => format!(
            "{} on the means; {} on the medians ({figures}): outlier trials",
            verdict(holds),
            verdict(medians_hold)
        ),
        _ => verdict(holds).to_string(),
    }
}

/// The sets with tension information (the paper's "tension sets") and the motor-only ones.
fn sets_with_tension(tension: bool) -> impl Iterator<Item = SensorySet> {
    SensorySet::ALL
        .into_iter()
        .filter(move |s| s.has_tension() == tension)
}

fn find<'a>(
    rows: &'a [SummaryRow],
    value: &str,
    set: SensorySet,
    movement: Movement,
) -> Option<&'a SummaryRow> {
    rows.iter()
        .find(|r| r.value_label == value && r.set == set && r.movement == movement)
}

/// Worst (largest) tension-set MAE and best (smallest) motor-only MAE at one value and movement, and their ratio.
fn gap(rows: &[SummaryRow], value: &str, movement: Movement) -> Option<(f64, f64, f64)> {
    let mae = |tension| {
        sets_with_tension(tension).filter_map(|s| find(rows, value, s, movement).map(|r| r.mae_deg.mean))
    };
    let worst_tension = mae(true).fold(f64::NAN, f64::max);
    let best_motor = mae(false).fold(f64::NAN, f64::min);
    (worst_tension.is_finite() && best_motor.is_finite())
        .then(|| (worst_tension, best_motor, best_motor / worst_tension))
}

fn of_experiment(rows: &[SummaryRow], experiment: Experiment) -> Vec<SummaryRow> {
    rows.iter()
        .filter(|r| r.experiment == experiment)
        .cloned()
        .collect()
}

/// The movements of `experiment`'s rows, in first-seen order.
fn movements(rows: &[SummaryRow], experiment: Experiment) -> Vec<Movement> {
    let mut m: Vec<Movement> = Vec::new();
    for r in rows.iter().filter(|r| r.experiment == experiment) {
        if !m.contains(&r.movement) {
            m.push(r.movement);
        }
    }
    m
}

/// Every claim of SPEC §7.2 that the rows hold enough data for.
pub fn claims(rows: &[SummaryRow]) -> Vec<Claim> {
    let mut out = Vec::new();
    gap_claims(rows, &mut out);
    plateau_claims(rows, &mut out);
    stiffness_claims(rows, &mut out);
    frequency_claims(rows, &mut out);
    plant_claims(rows, &mut out);
    out
}

/// Exps 1–2: at the main configuration the tension sets are at least 100× better than the motor-only ones.
fn gap_claims(rows: &[SummaryRow], out: &mut Vec<Claim>) {
    for (experiment, value) in [
        (Experiment::Babbling, "babble-15s"),
        (Experiment::Hidden, "hidden-15"),
    ] {
        let of_exp = of_experiment(rows, experiment);
        for movement in movements(rows, experiment) {
            if let Some((t, m, ratio)) = gap(&of_exp, value, movement) {
                let holds = ratio >= 100.0;
                out.push(Claim {
                    text: format!(
                        "{experiment} {value}, {movement}: tension sets ≤ {} °, motor-only ≥ {} °: {:.0}× (claim ≥ \
                         100×: {})",
                        format_deg(t),
                        format_deg(m),
                        ratio,
                        verdict(holds)
                    ),
                    holds,
                });
            }
        }
    }
}

/// Plateaus: the tension sets' error at the plateau's start is within 2× of its end, and nothing later is more
/// than 2× better (SPEC §7.2: babbling 10–15 s, hidden units 9–15). Checked on the means; where the medians give
/// another verdict, the claim says so.
fn plateau_claims(rows: &[SummaryRow], out: &mut Vec<Claim>) {
    for (experiment, what, start, end, later) in [
        (
            Experiment::Babbling,
            "babbling plateau",
            ("babble-10s", "10 s"),
            ("babble-15s", "15 s"),
            &["babble-20s", "babble-25s"][..],
        ),
        (
            Experiment::Hidden,
            "hidden-unit plateau",
            ("hidden-9", "9 units"),
            ("hidden-15", "15 units"),
            &["hidden-17", "hidden-19"][..],
        ),
    ] {
        let of_exp = of_experiment(rows, experiment);
        for movement in movements(rows, experiment) {
            for set in sets_with_tension(true) {
                // (start, end, best later) of one statistic, and whether they make a plateau.
                let plateau_of = |stat: &dyn Fn(&SummaryRow) -> f64| {
                    let at = |v: &str| find(&of_exp, v, set, movement).map(stat);
                    let (first, last) = (at(start.0)?, at(end.0)?);
                    let best_later = later.iter().filter_map(|v| at(v)).fold(last, f64::min);
                    let holds = last <= 2.0 * first && best_later >= last / 2.0;
                    Some((first, last, best_later, holds))
                };
                let Some((first, last, best_later, holds)) = plateau_of(&|r| r.mae_deg.mean) else {
                    continue;
                };
                let on_medians =
                    plateau_of(&|r| r.mae_median_deg).map(|(m_first, m_last, m_later, m_holds)| {
                        let figures = format!(
                            "{} {} °, {} {} °, best later {} °",
                            start.1,
                            format_deg(m_first),
                            end.1,
                            format_deg(m_last),
                            format_deg(m_later)
                        );
                        (m_holds, figures)
                    });
                let verdict = verdict_beside_medians(holds, on_medians);
                out.push(Claim {
                    text: format!(
                        "{what}, {set} on {movement}: {} {} °, {} {} °, best later {} ° (claim: flat from {} to {} \
                         within 2×: {verdict})",
                        start.1,
                        format_deg(first),
                        end.1,
                        format_deg(last),
                        format_deg(best_later),
                        start.1,
                        end.1,
                    ),
                    holds,
                });
            }
        }
    }
}

/// Exp 5: very stiff tendons bring the gap down to roughly 10× (accepted 3–30×).
fn stiffness_claims(rows: &[SummaryRow], out: &mut Vec<Claim>) {
    let stiff = of_experiment(rows, Experiment::HighStiffness);
    for movement in movements(rows, Experiment::HighStiffness) {
        if let Some((t, m, ratio)) = gap(&stiff, "very-high", movement) {
            let holds = (3.0..=30.0).contains(&ratio);
            out.push(Claim {
                text: format!(
                    "very-high stiffness, {movement}: tension ≤ {} °, motor-only ≥ {} °: {:.1}× (claim ≈ 10×, \
                     accepted 3–30×: {})",
                    format_deg(t),
                    format_deg(m),
                    ratio,
                    verdict(holds)
                ),
                holds,
            });
        }
    }
}

/// Exp 3: the gap narrows from the lowest to the highest frequency.
fn frequency_claims(rows: &[SummaryRow], out: &mut Vec<Claim>) {
    let freq = of_experiment(rows, Experiment::Frequency);
    let mut values: Vec<(f64, String)> = Vec::new();
    for r in &freq {
        if !values.iter().any(|(_, l)| *l == r.value_label) {
            values.push((r.value.axis_value(), r.value_label.clone()));
        }
    }
    values.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (Some(first), Some(last)) = (values.first(), values.last()) else {
        return;
    };
    if values.len() < 2 {
        return;
    }
    for movement in movements(rows, Experiment::Frequency) {
        if let (Some((_, _, g0)), Some((_, _, g1))) =
            (gap(&freq, &first.1, movement), gap(&freq, &last.1, movement))
        {
            let holds = g1 < g0;
            out.push(Claim {
                text: format!(
                    "frequency, {movement}: gap {:.0}× at {} Hz, {:.0}× at {} Hz (claim: narrows: {})",
                    g0,
                    first.0,
                    g1,
                    last.0,
                    verdict(holds)
                ),
                holds,
            });
        }
    }
}

/// Exp 4 (SPEC §7.2): on every plant the tension sets stay far ahead of the motor-only ones, and their error rises
/// with tendon stiffness (low → medium → high) at each motor damping. Errors are means over the movements of the
/// per-row means; where the per-row medians give another verdict on the rise, the claim says so.
fn plant_claims(rows: &[SummaryRow], out: &mut Vec<Claim>) {
    let plant: Vec<&SummaryRow> = rows
        .iter()
        .filter(|r| r.experiment == Experiment::Plant)
        .collect();
    let over_movements = |label: &str, tension: bool, stat: &dyn Fn(&SummaryRow) -> f64| -> Option<f64> {
        let values: Vec<f64> = plant
            .iter()
            .filter(|r| r.value_label == label && r.set.has_tension() == tension)
            .map(|r| stat(r))
            .collect();
        (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
    };
    let mean = |r: &SummaryRow| r.mae_deg.mean;
    let median = |r: &SummaryRow| r.mae_median_deg;
    let mut labels: Vec<&str> = Vec::new();
    for r in &plant {
        if !labels.contains(&r.value_label.as_str()) {
            labels.push(&r.value_label);
        }
    }
    for label in &labels {
        if let (Some(tension), Some(motor)) = (
            over_movements(label, true, &mean),
            over_movements(label, false, &mean),
        ) {
            let ratio = motor / tension;
            let holds = ratio >= 10.0;
            out.push(Claim {
                text: format!(
                    "plant {label}: tension sets {} °, motor-only {} ° (means over sets and movements): {ratio:.0}× \
                     (claim: tension sets far ahead on every plant, ≥ 10×: {})",
                    format_deg(tension),
                    format_deg(motor),
                    verdict(holds)
                ),
                holds,
            });
        }
    }
    for damping in MotorDampingPreset::ALL {
        // (low, medium, high) tension-set error of one statistic, and whether it rises.
        let rise_of = |stat: &dyn Fn(&SummaryRow) -> f64| {
            let errors: Vec<Option<f64>> = [TendonPreset::Low, TendonPreset::Medium, TendonPreset::High]
                .into_iter()
                .map(|tendon| {
                    over_movements(
                        &SweepValue::Plant(PlantPreset { tendon, damping }).label(),
                        true,
                        stat,
                    )
                })
                .collect();
            let [Some(low), Some(medium), Some(high)] = errors[..] else {
                return None;
            };
            Some((low, medium, high, low <= medium && medium <= high))
        };
        let Some((low, medium, high, holds)) = rise_of(&mean) else {
            continue;
        };
        let on_medians = rise_of(&median).map(|(m_low, m_medium, m_high, m_holds)| {
            let figures = format!(
                "low {} °, medium {} °, high {} °",
                format_deg(m_low),
                format_deg(m_medium),
                format_deg(m_high)
            );
            (m_holds, figures)
        });
        let verdict = verdict_beside_medians(holds, on_medians);
        out.push(Claim {
            text: format!(
                "plant, damping {damping}: tension-set error low {} °, medium {} °, high {} ° tendon stiffness \
                 (claim: rises with stiffness: {verdict})",
                format_deg(low),
                format_deg(medium),
                format_deg(high),
            ),
            holds,
        });
    }
}
