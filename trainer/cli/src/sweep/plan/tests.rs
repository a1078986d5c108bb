use super::*;

#[test]
fn published_plans_match_spec_7_1() {
    let babbling = SweepPlan::published(Experiment::Babbling, 0);
    assert_eq!(babbling.values.len(), 8);
    assert_eq!(babbling.values[1], SweepValue::BabblingSeconds(2.5));
    assert_eq!(babbling.trials, 25);
    let hidden = SweepPlan::published(Experiment::Hidden, 0);
    let hs: Vec<f64> = hidden.values.iter().map(|v| v.axis_value()).collect();
    assert_eq!(hs, vec![1.0, 3.0, 5.0, 7.0, 9.0, 11.0, 13.0, 15.0, 17.0, 19.0]);
    assert_eq!(hidden.trials, 10);
    assert_eq!(SweepPlan::published(Experiment::Plant, 0).values.len(), 9);
    assert_eq!(
        SweepPlan::published(Experiment::HighStiffness, 0).tasks().len(),
        50
    );
    for e in Experiment::ALL {
        SweepPlan::published(e, 0).validate().unwrap();
        assert_eq!(Experiment::from_name(e.name()), Some(e));
    }
}

#[test]
fn trial_seeds_are_distinct_and_depend_on_value_label_not_position() {
    let plan = SweepPlan::published(Experiment::Babbling, 7);
    let tasks = plan.tasks();
    let mut seeds: Vec<u64> = tasks.iter().map(|t| t.trial_seed).collect();
    seeds.sort_unstable();
    seeds.dedup();
    assert_eq!(seeds.len(), tasks.len());
    let mut reordered = plan.clone();
    reordered.values.reverse();
    let moved = reordered
        .tasks()
        .into_iter()
        .find(|t| t.value == tasks[0].value && t.trial == 0)
        .unwrap();
    assert_eq!(moved.trial_seed, tasks[0].trial_seed);
    assert_ne!(
        trial_seed(8, Experiment::Babbling, &tasks[0].value, 0),
        tasks[0].trial_seed
    );
}

#[test]
fn sensor_values_with_a_low_pass_parse_label_and_share_their_twins_seeds() {
    let values = parse_values(
        Experiment::Sensors,
        "typical,typical-lp,harsh-lp3,typical-x0.3-lp1.5ms",
    )
    .unwrap();
    let labels: Vec<String> = values.iter().map(SweepValue::label).collect();
    assert_eq!(
        labels,
        [
            "sensors-typical",
            "sensors-typical-lp1.5ms",
            "sensors-harsh-lp3ms",
            "sensors-typical-x0.3-lp1.5ms"
        ]
    );
    assert_eq!(values[0].input_lowpass_s(), None);
    assert_eq!(values[1].input_lowpass_s(), Some(1.5e-3));
    assert_eq!(values[2].input_lowpass_s(), Some(3e-3));
    // The filtered value trains and scores on its unfiltered twin's data.
    assert_eq!(values[1].seed_label(), values[0].label());
    assert_eq!(
        trial_seed(0, Experiment::Sensors, &values[1], 4),
        trial_seed(0, Experiment::Sensors, &values[0], 4)
    );
    assert_eq!(values[1].sensor_model(), values[0].sensor_model());
    assert_ne!(values[1].axis_value(), values[0].axis_value());
    // An unfiltered value serialises as before (no new field), so old trial files still match.
    let json = serde_json::to_string(&values[0]).unwrap();
    assert!(!json.contains("lowpass"), "{json}");
    let back: SweepValue = serde_json::from_str(&json).unwrap();
    assert_eq!(back, values[0]);
    let json = serde_json::to_string(&values[1]).unwrap();
    assert_eq!(serde_json::from_str::<SweepValue>(&json).unwrap(), values[1]);
    for bad in ["ideal-lp", "typical-lp0", "typical-lpfast"] {
        assert!(parse_values(Experiment::Sensors, bad).is_err(), "{bad}");
    }
    // The published plan runs the three recipes after the unfiltered values.
    let published = SweepPlan::published(Experiment::Sensors, 0);
    assert_eq!(
        published
            .values
            .iter()
            .filter(|v| v.input_lowpass_s().is_some())
            .count(),
        3
    );
}

#[test]
fn shards_partition_the_tasks() {
    let tasks = SweepPlan::published(Experiment::Hidden, 0).tasks();
    let shards: Vec<Shard> = (1..=3).map(|i| Shard { index: i, count: 3 }).collect();
    for task in &tasks {
        assert_eq!(shards.iter().filter(|s| s.owns(task.index)).count(), 1);
    }
    assert_eq!("2/3".parse::<Shard>().unwrap(), shards[1]);
    for bad in ["0/3", "4/3", "1/0", "x", "1-2"] {
        assert!(
            matches!(bad.parse::<Shard>(), Err(SweepError::BadShard(_))),
            "{bad}"
        );
    }
}

#[test]
fn invalid_plans_are_refused_with_the_reason() {
    let mut plan = SweepPlan::published(Experiment::Babbling, 0);
    plan.values.push(SweepValue::Hidden(3));
    let err = plan.validate().unwrap_err().to_string();
    assert!(err.contains("hidden-3"), "{err}");
    plan.values = vec![SweepValue::BabblingSeconds(-1.0)];
    assert!(plan.validate().is_err());
    plan.values = vec![SweepValue::BabblingSeconds(1.0)];
    plan.trials = 0;
    assert!(plan.validate().unwrap_err().to_string().contains("--trials"));
}

#[test]
fn values_parse_per_experiment_and_bad_ones_are_named() {
    assert_eq!(
        parse_values(Experiment::Babbling, "1, 2.5s").unwrap(),
        vec![SweepValue::BabblingSeconds(1.0), SweepValue::BabblingSeconds(2.5)]
    );
    assert_eq!(parse_values(Experiment::Hidden, "3,5").unwrap().len(), 2);
    assert_eq!(
        parse_values(Experiment::Frequency, "4hz").unwrap(),
        vec![SweepValue::FrequencyHz(4.0)]
    );
    assert_eq!(
        parse_values(Experiment::Plant, "high-2x").unwrap(),
        vec![SweepValue::Plant(PlantPreset {
            tendon: TendonPreset::High,
            damping: MotorDampingPreset::Double
        })]
    );
    let err = parse_values(Experiment::Plant, "stiff-1x")
        .unwrap_err()
        .to_string();
    assert!(err.contains("stiff"), "{err}");
    assert!(parse_values(Experiment::Hidden, "three")
        .unwrap_err()
        .to_string()
        .contains("three"));
}

#[test]
fn plant_values_take_either_spelling_and_label_as_before() {
    let v = parse_values(Experiment::Plant, "very-high-1x, high/0.5x").unwrap();
    assert_eq!(v[0].label(), "plant-very-high-1x");
    assert_eq!(v[1].label(), "plant-high-0.5x");
}

#[test]
fn plant_effects_plan_has_every_preset_on_common_seeds_and_its_values_parse() {
    let plan = SweepPlan::published(Experiment::PlantEffects, 0);
    plan.validate().unwrap();
    assert_eq!(plan.trials, 10);
    let labels: Vec<String> = plan.values.iter().map(SweepValue::label).collect();
    assert_eq!(
        labels,
        [
            "effects-ideal",
            "effects-friction",
            "effects-viscoelastic",
            "effects-backlash",
            "effects-drift",
            "effects-all"
        ]
    );
    assert_eq!(
        Experiment::from_name("plant-effects"),
        Some(Experiment::PlantEffects)
    );
    // Trial k of every preset has one seed; trials differ.
    let tasks = plan.tasks();
    let seed_of = |label: &str, trial: usize| {
        tasks
            .iter()
            .find(|t| t.value.label() == label && t.trial == trial)
            .unwrap()
            .trial_seed
    };
    for label in &labels {
        assert_eq!(seed_of(label, 3), seed_of("effects-ideal", 3), "{label}");
    }
    assert_ne!(seed_of("effects-all", 0), seed_of("effects-all", 1));
    // The plant-effects seeds are their own: not the ideal-sensor or the main experiments'.
    let sensors = SweepPlan::published(Experiment::Sensors, 0).tasks();
    assert!(sensors
        .iter()
        .all(|t| t.trial_seed != seed_of("effects-ideal", t.trial)));

    let parsed = parse_values(Experiment::PlantEffects, "backlash, effects-drift,all").unwrap();
    assert_eq!(
        parsed,
        [
            SweepValue::PlantEffects(PlantEffectsPreset::Backlash),
            SweepValue::PlantEffects(PlantEffectsPreset::Drift),
            SweepValue::PlantEffects(PlantEffectsPreset::All),
        ]
    );
    let err = parse_values(Experiment::PlantEffects, "sticky")
        .unwrap_err()
        .to_string();
    assert!(err.contains("sticky") && err.contains("viscoelastic"), "{err}");
    assert!(!SweepValue::PlantEffects(PlantEffectsPreset::Ideal).belongs_to(Experiment::Sensors));
}
