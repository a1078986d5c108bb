//! A small plant-effects sweep: the presets share their trial seeds but babble on their own plants, the sweep
//! resumes, and the report gains its section.

use estimator::SensorySet;
use host_sim::PlantEffectsPreset;
use insideout_cli::sweep::report::write_report;
use insideout_cli::sweep::run::{collect_trials, run_sweep, SweepRun};
use insideout_cli::sweep::{Experiment, Shard, SweepPlan, SweepValue};

#[test]
fn plant_effects_sweep_trains_each_preset_on_its_own_plant_resumes_and_reports_the_lead() {
    let mut plan = SweepPlan::published(Experiment::PlantEffects, 5);
    plan.values = vec![
        SweepValue::PlantEffects(PlantEffectsPreset::Ideal),
        SweepValue::PlantEffects(PlantEffectsPreset::Backlash),
    ];
    plan.trials = 1;
    plan.settings.epochs = 4;
    plan.settings.babbling_seconds = 3.0;
    plan.settings.sets = vec![SensorySet::BioInspired, SensorySet::MotorPosVel];
    let dir = tempfile::tempdir().unwrap();
    let sweep = |plan: &SweepPlan| {
        let run = SweepRun {
            plan: plan.clone(),
            out_dir: dir.path().to_path_buf(),
            shard: Shard::WHOLE,
            jobs: 1,
            stop_after: None,
            time_limit: None,
            cancel: None,
        };
        run_sweep(&run, &|_| {}).expect("sweep runs")
    };
    let first = sweep(&plan);
    assert_eq!((first.ran, first.skipped), (2, 0));
    let again = sweep(&plan);
    assert_eq!((again.ran, again.skipped), (0, 2));

    let trials = collect_trials(&[dir.path()]).unwrap();
    assert_eq!(trials.len(), 2);
    let of = |label: &str| trials.iter().find(|t| t.value_label == label).expect(label);
    let (ideal, backlash) = (of("effects-ideal"), of("effects-backlash"));
    assert_eq!(ideal.trial_seed, backlash.trial_seed, "common random numbers");
    assert_eq!(
        backlash.plant_effects,
        Some(PlantEffectsPreset::Backlash.effects())
    );
    assert!(ideal.plant_effects.unwrap().is_ideal());
    for (a, b) in ideal.networks.iter().zip(&backlash.networks) {
        assert_eq!(a.set, b.set);
        assert_ne!(
            a.best_val_mse.to_bits(),
            b.best_val_mse.to_bits(),
            "{}: another plant's babbling",
            a.set
        );
    }

    let out = dir.path().join("report");
    let md = dir.path().join("results.md");
    write_report(&[dir.path()], &out, Some(&md), None).unwrap();
    let text = std::fs::read_to_string(&md).unwrap();
    let section = &text[text
        .find("## Beyond the paper: plants as they are")
        .expect("the section")..];
    let row = |preset: &str| {
        section
            .lines()
            .find(|l| l.starts_with(&format!("| {preset} |")))
            .unwrap_or_else(|| panic!("no {preset} row in\n{section}"))
            .to_string()
    };
    assert!(row("ideal").ends_with("| 100 % (1) |"), "{}", row("ideal"));
    assert!(row("backlash").contains('×'), "{}", row("backlash"));
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("## Beyond the paper: plants as they are"));
}
