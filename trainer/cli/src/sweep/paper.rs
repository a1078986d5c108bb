//! The paper's published values, as read off its figures (SPEC §7.2: approximate, ±10–30 %), for the comparison
//! tables of `docs/results.md`.

use estimator::SensorySet;
use host_sim::{MotorDampingPreset, Movement, PlantPreset, TendonPreset};

use super::plan::{Experiment, SweepValue};

/// One published MAE value (degrees) for an experiment value × set × movement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperValue {
    /// Experiment.
    pub experiment: Experiment,
    /// Parameter value.
    pub value: SweepValue,
    /// Sensory set.
    pub set: SensorySet,
    /// Movement.
    pub movement: Movement,
    /// MAE in degrees.
    pub mae_deg: f64,
}

/// SPEC §7.2 lists movements in the order SinSin, StepSin, SinStep, StepStep.
const SPEC_ORDER: [Movement; 4] = [
    Movement::AngleSinStiffSin,
    Movement::AngleStepStiffSin,
    Movement::AngleSinStiffStep,
    Movement::AngleStepStiffStep,
];

fn four(
    out: &mut Vec<PaperValue>,
    experiment: Experiment,
    value: SweepValue,
    set: SensorySet,
    maes: [f64; 4],
) {
    for (movement, mae_deg) in SPEC_ORDER.into_iter().zip(maes) {
        out.push(PaperValue {
            experiment,
            value,
            set,
            movement,
            mae_deg,
        });
    }
}

/// Every per-movement value SPEC §7.2 gives.
pub fn published_values() -> Vec<PaperValue> {
    let mut v = Vec::new();
    let t15 = SweepValue::BabblingSeconds(15.0);
    // Exp 1, exact linear-scale bars at 15 s.
    four(
        &mut v,
        Experiment::Babbling,
        t15,
        SensorySet::MotorPosVel,
        [1.01, 0.87, 1.00, 0.89],
    );
    four(
        &mut v,
        Experiment::Babbling,
        t15,
        SensorySet::AllMotor,
        [0.90, 0.83, 0.93, 0.86],
    );
    // Exp 2, bars at H = 15.
    let h15 = SweepValue::Hidden(15);
    four(
        &mut v,
        Experiment::Hidden,
        h15,
        SensorySet::MotorPosVel,
        [0.87, 0.81, 0.83, 0.80],
    );
    four(
        &mut v,
        Experiment::Hidden,
        h15,
        SensorySet::AllMotor,
        [0.86, 0.75, 0.79, 0.76],
    );
    // Exp 3, SinSin / SinStep per frequency.
    let freq: [(f64, [f64; 8]); 4] = [
        (0.5, [4.8e-4, 4.5e-4, 4.3e-4, 4.2e-4, 0.78, 0.85, 0.82, 0.86]),
        (1.0, [5.0e-4, 4.7e-4, 4.5e-4, 4.4e-4, 0.95, 0.97, 0.97, 0.95]),
        (2.0, [6.7e-4, 6.4e-4, 7.5e-4, 7.1e-4, 1.85, 2.05, 1.82, 1.98]),
        (4.0, [1.5e-2, 1.55e-2, 2.9e-2, 2.6e-2, 5.9, 6.8, 5.8, 6.6]),
    ];
    for (f, values) in freq {
        let value = SweepValue::FrequencyHz(f);
        for (k, set) in SensorySet::ALL.into_iter().enumerate() {
            for (j, movement) in [Movement::AngleSinStiffSin, Movement::AngleSinStiffStep]
                .into_iter()
                .enumerate()
            {
                v.push(PaperValue {
                    experiment: Experiment::Frequency,
                    value,
                    set,
                    movement,
                    mae_deg: values[2 * k + j],
                });
            }
        }
    }
    // Exp 4, the two plants SPEC §7.2 gives per movement.
    let default_plant = SweepValue::Plant(PlantPreset::DEFAULT);
    four(
        &mut v,
        Experiment::Plant,
        default_plant,
        SensorySet::MotorPosVel,
        [1.01, 0.89, 1.00, 0.91],
    );
    four(
        &mut v,
        Experiment::Plant,
        default_plant,
        SensorySet::AllMotor,
        [0.74, 0.70, 0.71, 0.65],
    );
    let high = SweepValue::Plant(PlantPreset {
        tendon: TendonPreset::High,
        damping: MotorDampingPreset::Nominal,
    });
    four(
        &mut v,
        Experiment::Plant,
        high,
        SensorySet::MotorPosVel,
        [1.16, 0.93, 1.20, 1.02],
    );
    four(
        &mut v,
        Experiment::Plant,
        high,
        SensorySet::AllMotor,
        [0.85, 0.74, 0.87, 0.79],
    );
    // Exp 5.
    let vh = SweepValue::VeryHighStiffness;
    four(
        &mut v,
        Experiment::HighStiffness,
        vh,
        SensorySet::AllAvailable,
        [7.2e-3, 8.4e-3, 7.1e-3, 5.8e-3],
    );
    four(
        &mut v,
        Experiment::HighStiffness,
        vh,
        SensorySet::BioInspired,
        [5.5e-3, 5.7e-3, 5.2e-3, 4.0e-3],
    );
    four(
        &mut v,
        Experiment::HighStiffness,
        vh,
        SensorySet::MotorPosVel,
        [0.083, 0.077, 0.090, 0.073],
    );
    four(
        &mut v,
        Experiment::HighStiffness,
        vh,
        SensorySet::AllMotor,
        [0.072, 0.074, 0.082, 0.070],
    );
    v
}

/// The paper's curve values that SPEC §7.2 gives only as a range or for all movements together (Exp 1 and 2),
/// as text per experiment value and set.
pub fn published_curve_notes(
    experiment: Experiment,
) -> &'static [(&'static str, &'static str, &'static str)] {
    match experiment {
        Experiment::Babbling => &[
            ("babble-1s", "all", "0.12–0.15"),
            ("babble-2.5s", "all", "≈ 0.03"),
            ("babble-5s", "all", "≈ 1.5e-3"),
            ("babble-10s", "all", "≈ 5e-4"),
            ("babble-15s", "all", "≈ 3.5e-4"),
            ("babble-20s", "all", "≈ 1e-3 (outlier trials)"),
            ("babble-25s", "all", "≈ 8e-4"),
            ("babble-1s", "bio", "0.02–0.05"),
            ("babble-2.5s", "bio", "≈ 4e-3"),
            ("babble-5s", "bio", "≈ 1.2e-3"),
            ("babble-10s", "bio", "4–5e-4"),
            ("babble-15s", "bio", "4–5e-4"),
            ("babble-20s", "bio", "4–5e-4"),
            ("babble-25s", "bio", "4–5e-4"),
            ("babble-1s", "motor-pos-vel", "4–5"),
            ("babble-5s", "motor-pos-vel", "≈ 2"),
            ("babble-15s", "motor-pos-vel", "≈ 0.9"),
            ("babble-25s", "motor-pos-vel", "≈ 0.75"),
            ("babble-1s", "all-motor", "≈ 3"),
            ("babble-15s", "all-motor", "≈ 0.85"),
            ("babble-25s", "all-motor", "≈ 0.7"),
        ],
        Experiment::Hidden => &[
            ("hidden-1", "all", "≈ 0.2"),
            ("hidden-1", "bio", "≈ 0.2"),
            ("hidden-3", "all", "≈ 0.05"),
            ("hidden-3", "bio", "≈ 0.01"),
            ("hidden-5", "all", "≈ 2e-3"),
            ("hidden-5", "bio", "≈ 2e-3"),
            ("hidden-9", "all", "3–6e-4"),
            ("hidden-9", "bio", "3–6e-4"),
            ("hidden-15", "all", "3–6e-4"),
            ("hidden-15", "bio", "3–6e-4"),
            ("hidden-1", "motor-pos-vel", "≈ 0.3 (SinSin)"),
            ("hidden-19", "motor-pos-vel", "1.0–1.2"),
        ],
        Experiment::Plant => &[
            ("*", "motor-pos-vel", "0.86–1.27 across the 9 plants"),
            ("*", "all-motor", "0.57–1.05 across the 9 plants"),
            ("*", "all / bio", "≲ 0.03, rising with tendon stiffness"),
            ("plant-high-1x", "all / bio", "≈ 0.01"),
        ],
        Experiment::Frequency
        | Experiment::HighStiffness
        | Experiment::Sensors
        | Experiment::ClosedLoop
        | Experiment::PlantEffects => &[],
    }
}

/// Mean ± SD of the best-validation epoch per sensory set at 15 s of babbling and 15 hidden units, N = 25
/// (SPEC §6.9, read off the paper's figure): (set, mean, SD).
pub const PUBLISHED_BEST_EPOCHS: [(SensorySet, f64, f64); 4] = [
    (SensorySet::AllAvailable, 5250.0, 2550.0),
    (SensorySet::BioInspired, 2900.0, 1600.0),
    (SensorySet::MotorPosVel, 650.0, 300.0),
    (SensorySet::AllMotor, 520.0, 400.0),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn published_values_cover_every_experiment_with_per_movement_numbers() {
        let values = published_values();
        for e in [
            Experiment::Babbling,
            Experiment::Hidden,
            Experiment::Frequency,
            Experiment::Plant,
        ] {
            assert!(values.iter().any(|v| v.experiment == e), "{e}");
        }
        let vh: Vec<&PaperValue> = values
            .iter()
            .filter(|v| v.experiment == Experiment::HighStiffness)
            .collect();
        assert_eq!(vh.len(), 16);
        // Exp 3 at 4 Hz, bio on SinStep: 2.6e-2 (SPEC §7.2).
        let bio_4hz = values
            .iter()
            .find(|v| {
                v.value == SweepValue::FrequencyHz(4.0)
                    && v.set == SensorySet::BioInspired
                    && v.movement == Movement::AngleSinStiffStep
            })
            .unwrap();
        assert_eq!(bio_4hz.mae_deg, 2.6e-2);
    }
}
