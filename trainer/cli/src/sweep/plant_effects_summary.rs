//! The table of `insideout sweep plant-effects` (docs/plant-effects.md): per plant-effects preset, the four sets'
//! MAE and how much of the bio-inspired set's lead over the motor-only sets is left.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use estimator::SensorySet;
use host_sim::PlantEffectsPreset;

use super::plan::SweepValue;
use super::records::TrialResult;
use super::summary::MeanSd;

/// One trial's MAE per set (in [`SensorySet::ALL`] order), averaged over its movements, degrees.
type TrialRow = [Option<f64>; 4];

/// Per preset (in [`PlantEffectsPreset::ALL`] order), per trial number: the trial's row.
fn per_trial_means(
    trials: &[TrialResult],
) -> BTreeMap<usize, (PlantEffectsPreset, BTreeMap<usize, TrialRow>)> {
    let mut groups: BTreeMap<usize, (PlantEffectsPreset, BTreeMap<usize, TrialRow>)> = BTreeMap::new();
    for t in trials {
        let SweepValue::PlantEffects(preset) = t.value else {
            continue;
        };
        let order = PlantEffectsPreset::ALL
            .iter()
            .position(|&p| p == preset)
            .unwrap_or(usize::MAX);
        let row = groups
            .entry(order)
            .or_insert_with(|| (preset, BTreeMap::new()))
            .1
            .entry(t.trial)
            .or_default();
        for n in &t.networks {
            let Some(set) = SensorySet::ALL.iter().position(|&x| x == n.set) else {
                continue;
            };
            if !n.movements.is_empty() {
                row[set] =
                    Some(n.movements.iter().map(|m| m.mae_deg).sum::<f64>() / n.movements.len() as f64);
            }
        }
    }
    groups
}

/// The bio-inspired set's lead in one row of MAEs per set: the better motor-only set's over the bio-inspired set's
/// (`None` without a bio value or without any motor-only one).
fn lead(row: &TrialRow) -> Option<f64> {
    let at = |set: SensorySet| {
        SensorySet::ALL
            .iter()
            .position(|&s| s == set)
            .and_then(|i| row[i])
    };
    let bio = at(SensorySet::BioInspired)?;
    let motor = [SensorySet::MotorPosVel, SensorySet::AllMotor]
        .into_iter()
        .filter_map(at)
        .reduce(f64::min)?;
    Some(motor / bio)
}

/// The share of the ideal plant's lead a preset keeps, in orders of magnitude, over the trials both have (trial k of
/// every preset babbles the same draws): the mean of `ln lead_k / ln ideal lead_k`, and how many trials it pairs.
fn lead_kept(rows: &BTreeMap<usize, TrialRow>, ideal: &BTreeMap<usize, TrialRow>) -> Option<(f64, usize)> {
    let shares: Vec<f64> = rows
        .iter()
        .filter_map(|(k, row)| {
            let (l, i) = (lead(row)?, lead(ideal.get(k)?)?);
            (l > 0.0 && i > 1.0).then(|| l.ln() / i.ln())
        })
        .collect();
    (!shares.is_empty()).then(|| (MeanSd::of(&shares).mean, shares.len()))
}

/// The markdown section of the plant-effects sweep, or `None` when `trials` hold none of its trials.
pub fn plant_effects_markdown(trials: &[TrialResult]) -> Option<String> {
    let groups = per_trial_means(trials);
    if groups.is_empty() {
        return None;
    }
    let ideal = groups
        .values()
        .find(|(p, _)| *p == PlantEffectsPreset::Ideal)
        .map(|(_, rows)| rows);
    let mut out = String::from(
        "## Beyond the paper: plants as they are\n\n`insideout sweep plant-effects` (docs/plant-effects.md): babbling and test \
         movements on a plant with the preset's effects (the controller keeps the nominal model), the networks trained on that \
         babbling; trial k of every preset babbles the same torque draws. MAE in degrees, mean over the four test movements and the \
         trials ± the population SD of the per-trial means. `lead`: the better motor-only mean over the bio-inspired mean; \
         `lead kept`: the share of the ideal plant's lead left, in orders of magnitude (ln lead ÷ ln ideal lead, trial by trial \
         over the trials both have, averaged; their number in brackets).\n\n",
    );
    out.push_str("| plant effects | N |");
    for set in SensorySet::ALL {
        let _ = write!(out, " {set} |");
    }
    out.push_str(" lead | lead kept |\n|---|---|---|---|---|---|---|---|\n");
    for (preset, rows) in groups.values() {
        let mut means: TrialRow = [None; 4];
        let _ = write!(out, "| {preset} | {} |", rows.len());
        for (i, mean) in means.iter_mut().enumerate() {
            let values: Vec<f64> = rows.values().filter_map(|row| row[i]).collect();
            if values.is_empty() {
                out.push_str(" — |");
            } else {
                let m = MeanSd::of(&values);
                *mean = Some(m.mean);
                let _ = write!(out, " {:.3e} ± {:.1e} |", m.mean, m.sd);
            }
        }
        let kept = match ideal.and_then(|ideal| lead_kept(rows, ideal)) {
            Some((share, n)) => format!("{:.0} % ({n})", 100.0 * share),
            None => "—".to_string(),
        };
        let _ = writeln!(
            out,
            " {} | {kept} |",
            lead(&means).map_or("—".to_string(), |l| format!("{l:.1}×"))
        );
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lead_is_the_better_motor_only_mean_over_the_bio_mean() {
        // bio 0.02, motor-pos-vel 2, all-motor 3: 100×.
        assert!((lead(&[Some(1.0), Some(0.02), Some(2.0), Some(3.0)]).unwrap() - 100.0).abs() < 1e-9);
        assert_eq!(lead(&[Some(1.0), None, Some(2.0), Some(2.0)]), None);
        assert!((lead(&[None, Some(0.5), None, Some(4.0)]).unwrap() - 8.0).abs() < 1e-12);
        assert_eq!(lead(&[None, Some(0.5), None, None]), None);
    }

    #[test]
    fn lead_kept_pairs_trial_k_with_the_ideal_trial_k_only() {
        let row = |bio: f64| [None, Some(bio), Some(1.0), None];
        // Ideal: leads of 1000× (trial 0) and 100× (trial 1); the preset: 10× in trial 1 and 2 (no ideal trial 2).
        let ideal: BTreeMap<usize, TrialRow> = [(0, row(1e-3)), (1, row(1e-2))].into();
        let preset: BTreeMap<usize, TrialRow> = [(1, row(0.1)), (2, row(1.0))].into();
        let (share, n) = lead_kept(&preset, &ideal).unwrap();
        assert_eq!(n, 1);
        assert!((share - 0.5).abs() < 1e-12, "{share}");
        assert_eq!(lead_kept(&[(5, row(0.1))].into(), &ideal), None);
    }

    #[test]
    fn no_plant_effects_trials_give_no_section() {
        assert_eq!(plant_effects_markdown(&[]), None);
    }
}
