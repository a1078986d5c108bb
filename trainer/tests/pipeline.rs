//! The training pipeline as a library, at reduced size (3 s babbling, 30 epochs): train, encode, decode with the
//! estimator as firmware would, evaluate f32 and f64 on the test movements.

use estimator::{Model, SensorySet};
use host_sim::{Movement, PlantParams, PlantPreset};
use trainer::evaluate::{evaluate, EvalData};
use trainer::pipeline::{self, TrainRequest};

fn small_request(seed: u64) -> TrainRequest {
    TrainRequest::small(seed)
}

#[test]
fn trained_blob_decodes_in_mcu_storage_and_estimates_identically() {
    let (babbling, trained) = pipeline::train_model(&small_request(1), &mut |_| {}).unwrap();
    assert_eq!(babbling.recording.len(), 3001);
    assert_eq!(trained.split.iter().sum::<usize>(), 3001);
    assert!(trained.outcome.epochs <= 30);

    // The firmware's default capacity (6 inputs, 32 hidden) holds the bio-inspired 6-6-1 network.
    let mcu: Model = estimator::decode_expecting(&trained.blob, SensorySet::BioInspired).unwrap();
    assert_eq!(mcu.provenance.seed, 1);
    assert_eq!(mcu.provenance.babbling_seconds, 3.0);
    assert_eq!(mcu.provenance.epochs_run as usize, trained.outcome.epochs);
    assert_eq!(mcu.provenance.best_epoch as usize, trained.outcome.best_epoch);
    assert_eq!(
        mcu.provenance.plant_preset.as_str(),
        PlantParams::default().preset_name()
    );
    assert_eq!(mcu.network.hidden(), 6);

    // Same estimate, bit for bit, from the MCU-sized model and the trainer's host model, on babbling samples.
    let rec = &babbling.recording;
    let mut max_f32_f64_rad = 0.0_f64;
    let mut scratch = vec![0.0; 6];
    for k in (0..rec.len()).step_by(97) {
        let x64: Vec<f64> = SensorySet::BioInspired
            .signals()
            .iter()
            .map(|&s| rec.signal(s)[k])
            .collect();
        let x32: Vec<f32> = x64.iter().map(|&v| v as f32).collect();
        let a = mcu.estimate(&x32).unwrap();
        let b = trained.model.estimate(&x32).unwrap();
        assert_eq!(a.joint_angle_rad.to_bits(), b.joint_angle_rad.to_bits());
        let f64_rad = trained.f64_network.estimate_rad(&x64, &mut scratch);
        max_f32_f64_rad = max_f32_f64_rad.max((f64::from(a.joint_angle_rad) - f64_rad).abs());
    }
    // f32 rounding of weights and arithmetic: far below a millidegree on a 3-s, 30-epoch network.
    assert!(max_f32_f64_rad.to_degrees() < 1e-2, "{max_f32_f64_rad}");
}

#[test]
fn same_seed_gives_the_same_blob_and_another_seed_does_not() {
    let (_, a) = pipeline::train_model(&small_request(2), &mut |_| {}).unwrap();
    let (_, b) = pipeline::train_model(&small_request(2), &mut |_| {}).unwrap();
    let (_, c) = pipeline::train_model(&small_request(3), &mut |_| {}).unwrap();
    assert_eq!(a.blob, b.blob);
    assert_ne!(a.blob, c.blob);
}

#[test]
fn evaluation_scores_all_four_movements_in_degrees() {
    let (_, trained) = pipeline::train_model(&small_request(5), &mut |_| {}).unwrap();
    let movements =
        pipeline::simulate_test_movements(&PlantParams::default(), 0, host_sim::SensorPreset::Ideal).unwrap();
    assert_eq!(movements.len(), 4);
    let scored = pipeline::evaluate_model(&trained.model, Some(&trained.f64_network), &movements).unwrap();
    let names: Vec<&str> = scored.iter().map(|(m, _)| m.name()).collect();
    assert_eq!(
        names,
        vec![
            "angle_sin_stiff_sin",
            "angle_sin_stiff_step",
            "angle_step_stiff_sin",
            "angle_step_stiff_step"
        ]
    );
    let scored_of = |movement: Movement| &scored.iter().find(|(m, _)| *m == movement).unwrap().1;
    for m in &movements {
        let e = scored_of(m.movement);
        assert_eq!(
            e.report.samples + e.report.excluded_out_of_bounds - m.excluded_out_of_bounds,
            m.recording.len()
        );
        // The metrics are those of the kept per-sample estimates.
        let mae_deg = e
            .truth_rad
            .iter()
            .zip(&e.estimate_rad)
            .map(|(t, y)| (t - y).abs())
            .sum::<f64>()
            / e.truth_rad.len() as f64;
        assert!((mae_deg.to_degrees() - e.report.mae_deg).abs() <= 1e-12 * e.report.mae_deg.max(1.0));
        let f64 = e.report.f64.unwrap();
        assert_eq!(f64.samples, e.report.samples);
        assert!((e.report.f32_minus_f64_mae_deg.unwrap() - (e.report.mae_deg - f64.mae_deg)).abs() < 1e-15);
        assert!((0.0..=1.0).contains(&e.report.extrapolating_fraction));
    }
    assert_eq!(
        scored_of(Movement::AngleSinStiffSin).report.samples,
        3000,
        "SPEC §3.5: the last 3 periods"
    );

    // Evaluating one recording directly gives the same numbers.
    let m = movements
        .iter()
        .find(|m| m.movement == Movement::AngleSinStiffSin)
        .unwrap();
    let data = EvalData::from_recording("direct", SensorySet::BioInspired, &m.recording);
    let direct = evaluate(&trained.model.network, None, None, &data).unwrap();
    assert_eq!(
        direct.report.mae_deg,
        scored_of(Movement::AngleSinStiffSin).report.mae_deg
    );
    assert!(direct.report.f64.is_none());
}

#[test]
fn plant_preset_labels_round_trip_and_pick_the_movement_settings() {
    use host_sim::{MotorDampingPreset, TendonPreset};
    for tendon in TendonPreset::ALL {
        for damping in MotorDampingPreset::ALL {
            let plant = PlantParams::with_presets(tendon, damping);
            let preset: PlantPreset = plant.preset_name().parse().unwrap();
            assert_eq!(preset.params(), plant);
            assert_eq!(plant.preset(), Some(preset));
            let config = pipeline::movement_config(Movement::AngleSinStiffSin, &plant, 3);
            assert_eq!(config.plant, plant);
            assert_eq!(config.seed, 3);
            let expected = if tendon == TendonPreset::VeryHigh {
                (150.0, 650.0)
            } else {
                (20.0, 50.0)
            };
            assert_eq!(config.stiffness_range_nm_per_rad, expected, "SPEC §3.5, §3.7");
        }
    }
    assert!("custom".parse::<PlantPreset>().is_err());
    assert!("low/3x".parse::<PlantPreset>().is_err());
}

#[test]
fn a_sensor_preset_trains_behind_its_recipe_low_pass_and_ideal_signals_do_not() {
    use host_sim::SensorPreset;
    use pipeline::InputFilterChoice;
    let ideal = pipeline::train_model(&small_request(6), &mut |_| {}).unwrap().1;
    assert_eq!(ideal.model.input_filter, None);
    assert_eq!(ideal.blob[4], 1, "an unfiltered network stays a version-1 blob");
    let typical = TrainRequest {
        sensors: SensorPreset::Typical,
        ..small_request(6)
    };
    let trained = pipeline::train_model(&typical, &mut |_| {}).unwrap().1;
    let filter = trained.model.input_filter.expect("the typical recipe filters");
    assert_eq!(
        filter.time_constant_s,
        pipeline::recommended_input_lowpass_s(SensorPreset::Typical).unwrap() as f32
    );
    assert_eq!(filter.sample_period_s, 1e-3);
    assert_eq!(trained.blob[4], 2);
    assert_eq!(
        estimator::inspect(&trained.blob).unwrap().input_filter,
        Some(filter)
    );
    let off = TrainRequest {
        input_filter: InputFilterChoice::Off,
        ..typical.clone()
    };
    assert_eq!(
        pipeline::train_model(&off, &mut |_| {})
            .unwrap()
            .1
            .model
            .input_filter,
        None
    );
    for preset in SensorPreset::ALL {
        let tau = pipeline::recommended_input_lowpass_s(preset);
        assert_eq!(tau.is_none(), preset == SensorPreset::Ideal, "{preset:?}");
    }
    let bad = TrainRequest {
        input_filter: InputFilterChoice::TimeConstant(-1e-3),
        ..small_request(6)
    };
    let err = pipeline::train_model(&bad, &mut |_| {}).unwrap_err();
    assert!(
        err.to_string().contains("low-pass time constant of -0.001 s"),
        "{err}"
    );
}

#[test]
fn a_filtered_network_trains_and_is_scored_on_the_filtered_columns() {
    use pipeline::InputFilterChoice;
    use trainer::evaluate::filter_columns;
    let babbling = pipeline::babble_for(&small_request(7)).unwrap();
    let filtered_request = TrainRequest {
        input_filter: InputFilterChoice::TimeConstant(2e-3),
        ..small_request(7)
    };
    let filtered = pipeline::train_on_recording(&filtered_request, &babbling.recording, &mut |_| {}).unwrap();
    let filter = filtered.model.input_filter.unwrap();
    // The same network as training an unfiltered request on the columns filtered by hand.
    let columns: Vec<Vec<f64>> = SensorySet::BioInspired
        .signals()
        .iter()
        .map(|&s| babbling.recording.signal(s).to_vec())
        .collect();
    let by_hand = filter_columns(Some(&filter), &columns);
    assert_ne!(by_hand, columns);
    assert_eq!(
        by_hand[0][0], columns[0][0] as f32 as f64,
        "the first sample starts the filter"
    );
    let plain = pipeline::train_on_signals(
        &TrainRequest {
            input_filter: InputFilterChoice::Off,
            ..small_request(7)
        },
        &by_hand,
        babbling.recording.joint_angle_rad(),
        1e-3,
        pipeline::DataSource::Babbling,
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(plain.f64_network.mlp.params, filtered.f64_network.mlp.params);
    assert_eq!(plain.model.network, filtered.model.network);
    // Scoring applies the blob's filter: the same as the unfiltered evaluation of the filtered columns.
    let m = &pipeline::simulate_test_movements(&PlantParams::default(), 0, host_sim::SensorPreset::Ideal)
        .unwrap()[0];
    let data = EvalData::from_recording("m", SensorySet::BioInspired, &m.recording);
    let through_filter = evaluate(&filtered.model.network, None, Some(&filter), &data).unwrap();
    let raw: Vec<Vec<f64>> = data.inputs.iter().map(|c| c.to_vec()).collect();
    let pre_filtered = filter_columns(Some(&filter), &raw);
    let pre = EvalData {
        inputs: pre_filtered.iter().map(Vec::as_slice).collect(),
        ..data.clone()
    };
    let by_hand = evaluate(&filtered.model.network, None, None, &pre).unwrap();
    assert_eq!(through_filter.estimate_rad, by_hand.estimate_rad);
    let unfiltered = evaluate(&filtered.model.network, None, None, &data).unwrap();
    assert_ne!(unfiltered.estimate_rad, through_filter.estimate_rad);
}
