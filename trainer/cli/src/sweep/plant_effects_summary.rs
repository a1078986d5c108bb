//! The table of `insideout sweep plant-effects` (docs/plant-effects.md): per plant-effects preset, the four sets'
//! MAE and how much of the bio-inspired set's lead over the motor-only sets is left.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use estimator::SensorySet;
use host_sim::PlantEffectsPreset;

use super::plan::SweepValue;
use super::records::TrialResult;
use super::summary::MeanSd;

/// Per preset (in [`PlantEffectsPreset::ALL`] order), per set: each trial's MAE averaged over its movements, degrees.
fn per_trial_means(trials: &[TrialResult]) -> BTreeMap<usize, (PlantEffectsPreset, [Vec<f64>; 4])> {
    let mut groups: BTreeMap<usize, (PlantEffectsPreset, [Vec<f64>; 4])> = BTreeMap::new();
    for t in trials {
        let SweepValue::PlantEffects(preset) = t.value else {
            continue;
        };
        let order = PlantEffectsPreset::ALL
            .iter()
            .position(|&p| p == preset)
            .unwrap_or(usize::MAX);
        let entry = groups
            .entry(order)
            .or_insert_with(|| (preset, Default::default()));
        for n in &t.networks {
            let Some(set) = SensorySet::ALL.iter().position(|&x| x == n.set) else {
                continue;
            };
            if n.movements.is_empty() {
                continue;
            }
            let mean = n.movements.iter().map(|m| m.mae_deg).sum::<f64>() / n.movements.len() as f64;
            entry.1[set].push(mean);
        }
    }
    groups
}

/// The bio-inspired set's lead: the better motor-only set's mean MAE over the bio-inspired set's (`None` without
/// bio trials or without any motor-only set's).
fn lead(sets: &[Vec<f64>; 4]) -> Option<f64> {
    let mean = |set: SensorySet| {
        let i = SensorySet::ALL.iter().position(|&s| s == set)?;
        (!sets[i].is_empty()).then(|| MeanSd::of(&sets[i]).mean)
    };
    let bio = mean(SensorySet::BioInspired)?;
    let motor = [SensorySet::MotorPosVel, SensorySet::AllMotor]
        .into_iter()
        .filter_map(mean)
        .reduce(f64::min)?;
    Some(motor / bio)
}

/// The markdown section of the plant-effects sweep, or `None` when `trials` hold none of its trials.
pub fn plant_effects_markdown(trials: &[TrialResult]) -> Option<String> {
    let groups = per_trial_means(trials);
    if groups.is_empty() {
        return None;
    }
    let ideal_lead = groups
        .values()
        .find(|(p, _)| *p == PlantEffectsPreset::Ideal)
        .and_then(|(_, sets)| lead(sets));
    let mut out = String::from(
        "## Beyond the paper: plants as they are\n\n`insideout sweep plant-effects` (docs/plant-effects.md): babbling and test \
         movements on a plant with the preset's effects (the controller keeps the nominal model), the networks trained on that \
         babbling; trial k of every preset babbles the same torque draws. MAE in degrees, mean over the four test movements and the \
         trials ± the population SD of the per-trial means. `lead`: the better motor-only mean over the bio-inspired mean; \
         `lead kept`: the share of the ideal plant's lead left, in orders of magnitude (log lead ÷ log ideal lead).\n\n",
    );
    out.push_str("| plant effects | N |");
    for set in SensorySet::ALL {
        let _ = write!(out, " {set} |");
    }
    out.push_str(" lead | lead kept |\n|---|---|---|---|---|---|---|---|\n");
    for (preset, sets) in groups.values() {
        let n = sets.iter().map(Vec::len).max().unwrap_or(0);
        let _ = write!(out, "| {preset} | {n} |");
        for v in sets {
            if v.is_empty() {
                out.push_str(" — |");
            } else {
                let m = MeanSd::of(v);
                let _ = write!(out, " {:.3e} ± {:.1e} |", m.mean, m.sd);
            }
        }
        let this = lead(sets);
        let kept = match (this, ideal_lead) {
            (Some(l), Some(i)) if l > 0.0 && i > 1.0 => format!("{:.0} %", 100.0 * l.ln() / i.ln()),
            _ => "—".to_string(),
        };
        let _ = writeln!(
            out,
            " {} | {kept} |",
            this.map_or("—".to_string(), |l| format!("{l:.1}×"))
        );
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lead_is_the_better_motor_only_mean_over_the_bio_mean() {
        let sets = [vec![1.0], vec![0.01, 0.03], vec![2.0], vec![1.0, 3.0]];
        // bio 0.02, motor-pos-vel 2, all-motor 2: 100×.
        assert!((lead(&sets).unwrap() - 100.0).abs() < 1e-9);
        let without_bio = [vec![1.0], vec![], vec![2.0], vec![2.0]];
        assert_eq!(lead(&without_bio), None);
        let one_motor_set = [vec![], vec![0.5], vec![], vec![4.0]];
        assert!((lead(&one_motor_set).unwrap() - 8.0).abs() < 1e-12);
        assert_eq!(lead(&[vec![], vec![0.5], vec![], vec![]]), None);
    }

    #[test]
    fn no_plant_effects_trials_give_no_section() {
        assert_eq!(plant_effects_markdown(&[]), None);
    }
}
