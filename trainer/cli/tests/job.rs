//! The main job as library calls (`insideout_cli::job`), at reduced size (3 s babbling, 30 epochs): its outputs,
//! written atomically, and its refusals before any output.

use std::fs;

use host_sim::PlantParams;
use insideout_cli::job::{files, run_job, JobRequest};
use insideout_cli::output::is_temporary_file_name;
use trainer::pipeline::TrainRequest;

fn names(dir: &std::path::Path) -> Vec<String> {
    let mut names: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

fn small_request(seed: u64) -> TrainRequest {
    TrainRequest::small(seed)
}

/// A job without plots writing to `out`, trained on the log `data` (or on babbling).
fn log_job(train: TrainRequest, out: &std::path::Path, data: Option<std::path::PathBuf>) -> JobRequest {
    JobRequest {
        train,
        movement_seed: 0,
        out_dir: out.to_path_buf(),
        plots: false,
        data,
        map: None,
        resample: None,
    }
}

#[test]
fn run_job_writes_outputs_atomically_and_reports_every_parameter() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("nested").join("out");
    let job = JobRequest {
        train: small_request(7),
        movement_seed: 11,
        out_dir: out.clone(),
        plots: false,
        data: None,
        map: None,
        resample: None,
    };
    let mut epochs_seen = 0;
    let result = run_job(&job, &mut |_| epochs_seen += 1).unwrap();
    assert_eq!(epochs_seen, result.trained.outcome.curve.len());
    let mut names: Vec<String> = fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, vec![files::MODEL, files::REPORT, files::CURVE_CSV]);
    assert!(!names.iter().any(|n| is_temporary_file_name(n)));
    assert_eq!(fs::read(out.join(files::MODEL)).unwrap(), result.trained.blob);

    let report: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join(files::REPORT)).unwrap()).unwrap();
    assert_eq!(report["seed"], 7);
    assert_eq!(report["movement_seed"], 11);
    assert_eq!(report["hidden"], 6);
    assert_eq!(report["plant_preset"], PlantParams::default().preset_name());
    assert_eq!(report["lm_config"]["epochs"], 30);
    assert_eq!(report["lm_config"]["min_gradient"], 1e-7);
    assert_eq!(report["babbling"]["samples"], 3001);
    assert_eq!(report["training"]["split"].as_array().unwrap().len(), 3);
    assert_eq!(report["outputs"]["model"], files::MODEL);
    assert_eq!(report["movements"].as_object().unwrap().len(), 4);
}

#[test]
fn bad_requests_fail_before_any_output() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let job = |train: TrainRequest| JobRequest {
        train,
        movement_seed: 0,
        out_dir: out.clone(),
        plots: false,
        data: None,
        map: None,
        resample: None,
    };
    let too_big = TrainRequest {
        hidden: 1000,
        ..small_request(0)
    };
    let err = run_job(&job(too_big), &mut |_| {}).unwrap_err();
    assert!(err.to_string().contains("--hidden"), "{err}");
    let no_babbling = TrainRequest {
        babbling_seconds: f64::NAN,
        ..small_request(0)
    };
    assert!(run_job(&job(no_babbling), &mut |_| {}).is_err());
    assert!(!out.exists());
}

#[test]
fn training_on_a_logged_babbling_csv_gives_the_weights_of_training_on_the_simulation() {
    let dir = tempfile::tempdir().unwrap();
    let request = small_request(4);
    let (babbling, direct) = trainer::pipeline::train_model(&request, &mut |_| {}).unwrap();
    let csv = dir.path().join("babble.csv");
    babbling.recording.write_csv(&csv).unwrap();
    let out = dir.path().join("out");
    let job = log_job(request, &out, Some(csv.clone()));
    let result = run_job(&job, &mut |_| {}).unwrap();
    let (a, b) = (&direct.model.network, &result.trained.model.network);
    assert_eq!(a.inputs(), b.inputs());
    for j in 0..a.hidden() {
        assert_eq!(a.w1_row(j), b.w1_row(j), "hidden unit {j}");
    }
    assert_eq!((a.b1(), a.w2(), a.b2()), (b.b1(), b.w2(), b.b2()));
    assert_eq!((a.input_min(), a.input_max()), (b.input_min(), b.input_max()));
    assert_eq!(a.target_range_rad(), b.target_range_rad());
    assert_eq!(direct.outcome.curve, result.trained.outcome.curve);

    // The provenance says it came from this log, not from a babbling seed's plant.
    let crc = estimator::crc32(&fs::read(&csv).unwrap());
    let p = &result.trained.model.provenance;
    assert_eq!(p.plant_preset.as_str(), format!("log:{crc:08x}"));
    let report: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join(files::REPORT)).unwrap()).unwrap();
    let log = &report["training_data"];
    assert_eq!(log["rows"], 3001);
    // Each row stands for one sample period: the 3 s babbling's 3001 samples (both ends) cover 3.001 s.
    let period = log["sample_period_s"].as_f64().unwrap();
    assert!((period - 1e-3).abs() < 1e-12, "{period}");
    let duration = log["duration_s"].as_f64().unwrap();
    assert_eq!(duration, 3001.0 * period);
    assert_eq!(p.babbling_seconds, duration as f32);
    assert_eq!(log["rows_used"], 3001);
    assert_eq!(log["crc32"], format!("{crc:08x}"));
    assert!(report.get("babbling").is_none());
    assert!(report["movements"].as_object().unwrap().is_empty());
}

#[test]
fn a_bad_log_fails_naming_the_line_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let (babbling, _) = trainer::pipeline::train_model(&small_request(5), &mut |_| {}).unwrap();
    let mut table = babbling.recording.to_table();
    let time: Vec<f64> = table
        .column("time_s")
        .unwrap()
        .iter()
        .enumerate()
        .map(|(k, &t)| if k >= 100 { t + 0.5e-3 } else { t })
        .collect();
    let mut columns: Vec<(String, Vec<f64>)> = table
        .names()
        .iter()
        .map(|n| (n.clone(), table.column(n).unwrap().to_vec()))
        .collect();
    columns[0].1 = time;
    table = host_sim::SignalTable::from_columns(columns).unwrap();
    let csv = dir.path().join("gap.csv");
    table.write_csv(&csv).unwrap();
    let out = dir.path().join("out");
    let job = log_job(small_request(5), &out, Some(csv));
    let err = run_job(&job, &mut |_| {}).unwrap_err().to_string();
    assert!(
        err.contains("gap.csv: line 102") && err.contains("time_s"),
        "{err}"
    );
    assert!(
        !out.exists(),
        "the output directory the run created is removed again"
    );
    let missing = JobRequest {
        data: Some(dir.path().join("nope.csv")),
        map: None,
        ..job
    };
    let err = run_job(&missing, &mut |_| {}).unwrap_err().to_string();
    assert!(err.contains("nope.csv") && err.contains("--data"), "{err}");
}

#[test]
fn a_column_map_reads_a_log_with_the_users_names_and_units() {
    let dir = tempfile::tempdir().unwrap();
    let request = small_request(6);
    let (babbling, direct) = trainer::pipeline::train_model(&request, &mut |_| {}).unwrap();
    let sim = babbling.recording.to_table();
    // The user's log: every column renamed; the joint angle in degrees from upright (x1 − π).
    let user_name = |name: &str| format!("user_{name}");
    let mut columns: Vec<(String, Vec<f64>)> = sim
        .names()
        .iter()
        .filter(|n| *n != "joint_angle_rad")
        .map(|n| (user_name(n), sim.column(n).unwrap().to_vec()))
        .collect();
    let theta_deg: Vec<f64> = sim
        .column("joint_angle_rad")
        .unwrap()
        .iter()
        .map(|x| (x - std::f64::consts::PI).to_degrees())
        .collect();
    columns.push(("theta_deg".to_string(), theta_deg));
    let log = dir.path().join("robot.csv");
    host_sim::SignalTable::from_columns(columns)
        .unwrap()
        .write_csv(&log)
        .unwrap();
    let mut map = serde_json::Map::new();
    let signals = estimator::Signal::ALL.map(|s| s.column_name());
    for name in sim
        .names()
        .iter()
        .filter(|n| *n == "time_s" || signals.contains(&n.as_str()))
    {
        map.insert(name.clone(), serde_json::json!({ "column": user_name(name) }));
    }
    map.insert(
        "joint_angle_rad".into(),
        serde_json::json!({"column": "theta_deg", "unit": "deg", "offset": std::f64::consts::PI}),
    );
    let map_path = dir.path().join("map.json");
    fs::write(&map_path, serde_json::Value::Object(map).to_string()).unwrap();
    let out = dir.path().join("out");
    let job = JobRequest {
        train: request,
        movement_seed: 0,
        out_dir: out.clone(),
        plots: false,
        data: Some(log),
        map: Some(map_path.clone()),
        resample: None,
    };
    let result = run_job(&job, &mut |_| {}).unwrap();
    // The degrees come back to within rounding, so the network is the same but for the last bits.
    let (a, b) = (&direct.model.network, &result.trained.model.network);
    for (x, y) in a.w2().iter().zip(b.w2()) {
        assert!((x - y).abs() <= 1e-4 * x.abs().max(1e-3), "{x} vs {y}");
    }
    assert_eq!(direct.outcome.epochs, result.trained.outcome.epochs);
    let report: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join(files::REPORT)).unwrap()).unwrap();
    assert_eq!(report["training_data"]["map"], map_path.display().to_string());
    // The map's content, not only its name: it reads back as the map the log was read through.
    let recorded: trainer::recorded::ColumnMap =
        serde_json::from_value(report["training_data"]["map_columns"].clone()).unwrap();
    assert_eq!(recorded, trainer::recorded::ColumnMap::read(&map_path).unwrap());
    assert_eq!(
        report["training_data"]["map_columns"]["joint_angle_rad"]["unit"],
        "deg"
    );

    // A map naming a column the log lacks is refused, naming both files, and nothing is written.
    fs::write(&map_path, r#"{"motor1_angle_rad": {"column": "enc9"}}"#).unwrap();
    let out2 = dir.path().join("out2");
    let err = run_job(
        &JobRequest {
            out_dir: out2.clone(),
            ..job.clone()
        },
        &mut |_| {},
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("map.json") && err.contains("enc9") && err.contains("robot.csv"),
        "{err}"
    );
    fs::write(&map_path, "{not json").unwrap();
    let err = run_job(
        &JobRequest {
            out_dir: out2.clone(),
            ..job.clone()
        },
        &mut |_| {},
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("map.json") && err.contains("not a column map"),
        "{err}"
    );
    assert!(!out2.exists(), "a failed run leaves no empty output directory");
    // The parents the run created go too; a directory that was there before the run is kept, with its files.
    fs::create_dir_all(&out2).unwrap();
    fs::write(out2.join("keep.txt"), "mine").unwrap();
    for out_dir in [out2.join("a").join("b"), out2.clone()] {
        let failed = run_job(
            &JobRequest {
                out_dir,
                ..job.clone()
            },
            &mut |_| {},
        );
        assert!(failed.is_err());
        assert!(!out2.join("a").exists());
        assert_eq!(names(&out2), ["keep.txt"], "only the user's file");
    }
}

#[test]
fn a_log_measured_by_a_sensor_model_trains_the_network_train_sensors_trains() {
    let dir = tempfile::tempdir().unwrap();
    let request = TrainRequest {
        sensors: host_sim::SensorPreset::Typical,
        ..small_request(8)
    };
    let (babbling, direct) = trainer::pipeline::train_model(&request, &mut |_| {}).unwrap();
    // What `insideout simulate babble --sensors typical --seed 8` writes: the same noise seed as training derives.
    let measured = host_sim::SensorPreset::Typical
        .model()
        .apply(&babbling.recording, trainer::seeds::Seeds::derive(8).sensors)
        .unwrap();
    assert_ne!(measured, babbling.recording);
    let csv = dir.path().join("typical.csv");
    measured.write_csv(&csv).unwrap();
    let out = dir.path().join("out");
    // `train --sensors typical` reads its inputs through the typical recipe's low-pass (`auto`); a log has no
    // preset, so the same network needs the same filter asked for (`--input-lowpass 1.5`).
    let tau = trainer::pipeline::recommended_input_lowpass_s(host_sim::SensorPreset::Typical).unwrap();
    let log_request = TrainRequest {
        input_filter: trainer::pipeline::InputFilterChoice::TimeConstant(tau),
        ..small_request(8)
    };
    let job = log_job(log_request, &out, Some(csv));
    let from_log = run_job(&job, &mut |_| {}).unwrap();
    assert_eq!(direct.outcome.curve, from_log.trained.outcome.curve);
    assert_eq!(direct.model.network.w2(), from_log.trained.model.network.w2());
    assert_eq!(direct.model.input_filter, from_log.trained.model.input_filter);
    assert!(direct.model.input_filter.is_some());
    let unfiltered = run_job(
        &log_job(small_request(8), &dir.path().join("raw"), job.data.clone()),
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(
        unfiltered.trained.model.input_filter, None,
        "a log gets no filter unless asked"
    );
    assert_ne!(unfiltered.trained.model.network.w2(), direct.model.network.w2());

    // The main job with sensors records them; with the ideal ones report.json has no such key.
    let job = log_job(request, &dir.path().join("with-sensors"), None);
    let result = run_job(&job, &mut |_| {}).unwrap();
    let sensors = result.report.sensors.as_ref().unwrap();
    assert_eq!(sensors.preset, host_sim::SensorPreset::Typical);
    assert_eq!(sensors.seed, trainer::seeds::Seeds::derive(8).sensors);
    let text = fs::read_to_string(dir.path().join("with-sensors").join(files::REPORT)).unwrap();
    assert!(text.contains("\"typical\""), "{text}");
    assert!(!fs::read_to_string(out.join(files::REPORT))
        .unwrap()
        .contains("\"sensors\""));
}

#[test]
fn a_log_without_motor_velocities_trains_on_derived_ones_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let (babbling, _) = trainer::pipeline::train_model(&small_request(9), &mut |_| {}).unwrap();
    let table = babbling.recording.to_table();
    let velocities = ["motor1_velocity_rad_per_s", "motor2_velocity_rad_per_s"];
    let columns: Vec<(String, Vec<f64>)> = table
        .names()
        .iter()
        .filter(|n| !velocities.contains(&n.as_str()))
        .map(|n| (n.clone(), table.column(n).unwrap().to_vec()))
        .collect();
    let csv = dir.path().join("encoders-only.csv");
    host_sim::SignalTable::from_columns(columns)
        .unwrap()
        .write_csv(&csv)
        .unwrap();
    let out = dir.path().join("out");
    let result = run_job(&log_job(small_request(9), &out, Some(csv)), &mut |_| {}).unwrap();
    let log = result.report.training_data.unwrap();
    assert_eq!(log.derived_columns, velocities.map(String::from).to_vec());
    let report = fs::read_to_string(out.join(files::REPORT)).unwrap();
    assert!(report.contains("derived_columns"), "{report}");
}

#[test]
fn a_run_that_fails_while_writing_removes_the_files_it_wrote() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    // A directory where the training-curve plot goes: the curve CSV is written, then the plot fails.
    fs::create_dir_all(out.join(files::CURVE_PNG)).unwrap();
    let job = JobRequest {
        plots: true,
        ..log_job(small_request(3), &out, None)
    };
    let err = run_job(&job, &mut |_| {}).unwrap_err().to_string();
    assert!(err.contains(files::CURVE_PNG), "{err}");
    assert_eq!(
        names(&out),
        [files::CURVE_PNG],
        "the curve CSV written before the failure is removed"
    );
    assert!(names(&out.join(files::CURVE_PNG)).is_empty());
}

#[test]
fn a_nan_in_a_column_the_set_does_not_read_does_not_block_training_but_one_it_reads_does() {
    let dir = tempfile::tempdir().unwrap();
    let request = small_request(8);
    let (babbling, direct) = trainer::pipeline::train_model(&request, &mut |_| {}).unwrap();
    let clean = dir.path().join("clean.csv");
    babbling.recording.write_csv(&clean).unwrap();
    // The logger's extra column: NaN while it had no reading, empty once.
    let text = fs::read_to_string(&clean).unwrap();
    let mut noted = String::new();
    for (k, line) in text.lines().enumerate() {
        let note = match k {
            0 => "note",
            5 => "",
            k if k % 3 == 0 => "NaN",
            _ => "0.5",
        };
        noted.push_str(&format!("{line},{note}\n"));
    }
    let csv = dir.path().join("noted.csv");
    fs::write(&csv, &noted).unwrap();
    let out = dir.path().join("out");
    let result = run_job(&log_job(request.clone(), &out, Some(csv)), &mut |_| {}).unwrap();
    assert_eq!(
        direct.outcome.curve, result.trained.outcome.curve,
        "the note changes nothing"
    );
    // A NaN in a column the set reads is still refused, naming the file, line and column.
    let column = estimator::Signal::Tendon2Tension.column_name();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let index = header.iter().position(|n| *n == column).unwrap();
    let broken: String = text
        .lines()
        .enumerate()
        .map(|(k, line)| {
            let mut cells: Vec<&str> = line.split(',').collect();
            if k == 7 {
                cells[index] = "NaN";
            }
            cells.join(",") + "\n"
        })
        .collect();
    let csv = dir.path().join("broken.csv");
    fs::write(&csv, broken).unwrap();
    let out = dir.path().join("out2");
    let err = run_job(&log_job(request, &out, Some(csv)), &mut |_| {})
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("broken.csv") && err.contains("line 8") && err.contains(column),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn a_log_split_at_a_gap_is_trained_segment_by_segment_through_the_input_low_pass() {
    let dir = tempfile::tempdir().unwrap();
    let request = TrainRequest {
        input_filter: trainer::pipeline::InputFilterChoice::TimeConstant(5e-3),
        sensory_set: estimator::SensorySet::MotorPosVel,
        lm: trainer::lm::LmConfig {
            epochs: 3,
            ..trainer::lm::LmConfig::default()
        },
        ..small_request(6)
    };
    let babbling = trainer::pipeline::babble_for(&request).unwrap();
    let table = babbling.recording.to_table();
    // 20 samples missing after row 1500: two segments.
    let columns: Vec<(String, Vec<f64>)> = table
        .names()
        .iter()
        .map(|n| {
            let v = table.column(n).unwrap();
            (n.clone(), v[..1500].iter().chain(&v[1520..]).copied().collect())
        })
        .collect();
    let csv = dir.path().join("split.csv");
    host_sim::SignalTable::from_columns(columns.clone())
        .unwrap()
        .write_csv(&csv)
        .unwrap();
    let result = run_job(
        &log_job(request.clone(), &dir.path().join("out"), Some(csv.clone())),
        &mut |_| {},
    )
    .unwrap();
    let log = result.report.training_data.as_ref().unwrap();
    assert_eq!(log.segments, vec![1500, table.len() - 1520]);
    assert_eq!(log.gaps.len(), 1);
    // The job's network is the one trained on the two segments, not on the rows run together through the filter.
    let read = host_sim::SignalTable::read_csv(&csv).unwrap();
    let data = trainer::recorded::LogData::from_table(&csv, request.sensory_set, &read).unwrap();
    let source = trainer::pipeline::DataSource::Log {
        crc32: estimator::crc32(&fs::read(&csv).unwrap()),
        duration_s: data.duration_s,
    };
    let train = |segments: &[usize]| {
        trainer::pipeline::train_on_segments(
            &request,
            &data.inputs,
            &data.joint_angle_rad,
            segments,
            data.sample_period_s,
            source,
            &mut |_| {},
        )
        .unwrap()
        .blob
    };
    assert_eq!(result.trained.blob, train(&data.segments));
    assert_ne!(result.trained.blob, train(&[data.joint_angle_rad.len()]));
}
