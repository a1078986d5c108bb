//! The main job as library calls (`insideout_cli::job`), at reduced size (3 s babbling, 30 epochs): its outputs,
//! written atomically, and its refusals before any output.

use std::fs;

use host_sim::PlantParams;
use insideout_cli::job::{files, run_job, JobRequest};
use insideout_cli::output::is_temporary_file_name;
use trainer::pipeline::TrainRequest;

fn small_request(seed: u64) -> TrainRequest {
    TrainRequest::small(seed)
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
    let job = JobRequest {
        train: request,
        movement_seed: 0,
        out_dir: out.clone(),
        plots: false,
        data: Some(csv.clone()),
    };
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
    assert_eq!(p.babbling_seconds, 3.0);
    let report: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join(files::REPORT)).unwrap()).unwrap();
    let log = &report["training_data"];
    assert_eq!(log["rows"], 3001);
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
        .map(|(k, &t)| if k >= 100 { t + 0.5 } else { t })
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
    let job = JobRequest {
        train: small_request(5),
        movement_seed: 0,
        out_dir: out.clone(),
        plots: false,
        data: Some(csv),
    };
    let err = run_job(&job, &mut |_| {}).unwrap_err().to_string();
    assert!(
        err.contains("gap.csv: line 102") && err.contains("time_s"),
        "{err}"
    );
    assert_eq!(fs::read_dir(&out).unwrap().count(), 0, "nothing written");
    let missing = JobRequest {
        data: Some(dir.path().join("nope.csv")),
        ..job
    };
    let err = run_job(&missing, &mut |_| {}).unwrap_err().to_string();
    assert!(err.contains("nope.csv") && err.contains("--data"), "{err}");
}
