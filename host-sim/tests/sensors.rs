//! Sensor models applied to a babbling recording.

use host_sim::{
    babble, BabblingConfig, PlantParams, SensorModel, SensorNoise, SensorPreset, SensorStream, Signal,
};

fn babbling() -> host_sim::Recording {
    babble(&BabblingConfig {
        duration_s: 2.0,
        seed: 5,
        ..BabblingConfig::default()
    })
    .unwrap()
    .recording
}

#[test]
fn ideal_sensors_change_nothing() {
    let rec = babbling();
    assert_eq!(SensorPreset::Ideal.model().apply(&rec, 1).unwrap(), rec);
}

#[test]
fn typical_sensors_quantise_add_noise_and_derive_rates_repeatably() {
    let rec = babbling();
    let model = SensorPreset::Typical.model();
    let a = model.apply(&rec, 7).unwrap();
    assert_eq!(a, model.apply(&rec, 7).unwrap(), "seeded");
    assert_ne!(a, model.apply(&rec, 8).unwrap());
    let step = 2.0 * std::f64::consts::PI / 4096.0;
    for &x in a.signal(Signal::Motor1Angle) {
        let counts = x / step;
        assert!(
            (counts - counts.round()).abs() < 1e-6,
            "{x} is a whole number of counts"
        );
    }
    assert_eq!(
        a.joint_angle_rad(),
        rec.joint_angle_rad(),
        "the target is untouched"
    );
    // Tension noise of 1 N SD plus 12-bit steps of 0.24 N: the error's SD is close to 1 N.
    let errors: Vec<f64> = a
        .signal(Signal::Tendon1Tension)
        .iter()
        .zip(rec.signal(Signal::Tendon1Tension))
        .map(|(m, t)| m - t)
        .collect();
    let sd = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    assert!((0.9..1.1).contains(&sd), "{sd}");
    // The velocity comes from the quantised angle: close to the state's, not equal.
    let (v, v_true) = (
        a.signal(Signal::Motor1Velocity),
        rec.signal(Signal::Motor1Velocity),
    );
    assert_ne!(v, v_true);
    let mean_abs = |x: &[f64]| x.iter().map(|e| e.abs()).sum::<f64>() / x.len() as f64;
    let diff: Vec<f64> = v.iter().zip(v_true).map(|(a, b)| a - b).collect();
    assert!(
        mean_abs(&diff) < 0.5 * mean_abs(v_true),
        "{} vs {}",
        mean_abs(&diff),
        mean_abs(v_true)
    );
}

#[test]
fn harsh_load_cells_read_late_and_high() {
    let rec = babbling();
    let model = SensorModel {
        tension: host_sim::SensorNoise {
            noise_sd: 0.0,
            step: 0.0,
            ..SensorPreset::Harsh.model().tension
        },
        ..SensorPreset::Harsh.model()
    };
    let a = model.apply(&rec, 1).unwrap();
    let (m, t) = (
        a.signal(Signal::Tendon2Tension),
        rec.signal(Signal::Tendon2Tension),
    );
    for k in 1..m.len() {
        assert!(
            (m[k] - 1.02 * t[k - 1]).abs() < 1e-9,
            "sample {k}: one late, 2 % high"
        );
    }
    assert_eq!(m[0], 1.02 * t[0]);
    assert_eq!("typical".parse::<SensorPreset>().unwrap(), SensorPreset::Typical);
    assert!("perfect".parse::<SensorPreset>().is_err());
}

#[test]
fn the_static_floor_grows_with_the_noise_and_vanishes_for_ideal_sensors() {
    let recording = babbling();
    let plant = PlantParams::default();
    let floor = |model: SensorModel| model.static_floor_mae_rad(&recording, &plant);
    assert_eq!(floor(SensorModel::IDEAL), 0.0);
    let (precise, typical, harsh) = (
        floor(SensorPreset::Precise.model()),
        floor(SensorPreset::Typical.model()),
        floor(SensorPreset::Harsh.model()),
    );
    assert!(
        0.0 < precise && precise < typical && typical < harsh,
        "{precise} {typical} {harsh}"
    );
    // Every variance scales with the square of the factor, so the floor with it.
    let tripled = floor(SensorPreset::Typical.model().scaled(3.0));
    assert!((tripled / typical - 3.0).abs() < 1e-9, "{tripled} vs {typical}");
    // The typical load cell's 1 N dominates: with perfect encoders the floor barely moves, with a perfect load cell
    // it falls by far.
    let mut encoders_perfect = SensorPreset::Typical.model();
    encoders_perfect.motor_angle = host_sim::SensorNoise::PERFECT;
    let mut cells_perfect = SensorPreset::Typical.model();
    cells_perfect.tension = host_sim::SensorNoise::PERFECT;
    assert!(floor(encoders_perfect) > 0.9 * typical);
    assert!(floor(cells_perfect) < 0.5 * typical);
    let empty = {
        let mut r = recording.clone();
        r.retain(&vec![false; r.len()]);
        r
    };
    assert!(SensorPreset::Typical
        .model()
        .static_floor_mae_rad(&empty, &plant)
        .is_nan());
}

/// The babbling's states, sample by sample, with their tendons.
fn states(rec: &host_sim::Recording) -> Vec<([f64; 6], host_sim::plant::Tendons)> {
    let plant = host_sim::Plant::new(PlantParams::default()).unwrap();
    (0..rec.len())
        .map(|k| {
            let at = |s: Signal| rec.signal(s)[k];
            let x = [
                rec.joint_angle_rad()[k],
                0.0,
                at(Signal::Motor1Angle),
                at(Signal::Motor1Velocity),
                at(Signal::Motor2Angle),
                at(Signal::Motor2Velocity),
            ];
            (x, plant.tendons(&x))
        })
        .collect()
}

#[test]
fn a_sensor_stream_reads_like_the_batch_model_sample_by_sample() {
    let rec = babbling();
    let states = states(&rec);
    let mut ideal = SensorStream::new(SensorModel::IDEAL, 0, 1e-3).unwrap();
    for (x, tendons) in &states {
        let s = ideal.measure(x, tendons);
        assert_eq!(s[Signal::Motor1Angle.index()], x[2]);
        assert_eq!(s[Signal::Motor2Velocity.index()], x[5]);
        assert_eq!(s[Signal::Tendon1Tension.index()], tendons.tension_n[0]);
    }

    let model = SensorPreset::Typical.model();
    let read = |seed| {
        let mut stream = SensorStream::new(model, seed, 1e-3).unwrap();
        states
            .iter()
            .map(|(x, t)| stream.measure(x, t))
            .collect::<Vec<_>>()
    };
    let samples = read(4);
    assert_eq!(samples, read(4), "seeded");
    assert_ne!(samples, read(5));
    let step = model.motor_angle.step;
    let angles: Vec<f64> = samples.iter().map(|s| s[Signal::Motor1Angle.index()]).collect();
    for (a, (x, _)) in angles.iter().zip(&states) {
        assert!(((a / step).round() - a / step).abs() < 1e-6, "{a} is not a count");
        assert!((a - x[2]).abs() <= 0.5 * step + 1e-12);
    }
    // The velocity is derived from the measured angles by the training recordings' filter.
    let velocities: Vec<f64> = samples
        .iter()
        .map(|s| s[Signal::Motor1Velocity.index()])
        .collect();
    assert_eq!(velocities, host_sim::derived_rate(&angles, 1e-3));
    let worst_tension = samples
        .iter()
        .zip(&states)
        .map(|(s, (_, t))| (s[Signal::Tendon2Tension.index()] - t.tension_n[1]).abs())
        .fold(0.0, f64::max);
    assert!(worst_tension > 0.5 && worst_tension < 7.0, "{worst_tension} N");
}

#[test]
fn a_sensor_stream_delays_its_readings() {
    let rec = babbling();
    let states = states(&rec);
    let late = SensorModel {
        tension: SensorNoise {
            delay_samples: 2,
            ..SensorNoise::PERFECT
        },
        ..SensorModel::IDEAL
    };
    let mut stream = SensorStream::new(late, 0, 1e-3).unwrap();
    for (k, (x, t)) in states.iter().enumerate() {
        let s = stream.measure(x, t);
        assert_eq!(
            s[Signal::Tendon1Tension.index()],
            states[k.saturating_sub(2)].1.tension_n[0]
        );
        assert_eq!(s[Signal::Motor1Angle.index()], x[2]);
    }
    assert!(SensorStream::new(late, 0, 0.0).is_none());
}
