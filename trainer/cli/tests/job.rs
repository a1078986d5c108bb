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
