//! The `insideout` binary end to end, at reduced size (3 s babbling, 30 epochs): train → inspect → export →
//! simulate → evaluate, and each bad input's error message and exit code.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use estimator::{SensorySet, Signal, JOINT_ANGLE_COLUMN};
use host_sim::SignalTable;
use trainer::HostModel;

fn insideout(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_insideout"))
        .args(args)
        .output()
        .expect("the insideout binary runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn assert_success(o: &Output) {
    assert!(
        o.status.success(),
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        stdout(o),
        stderr(o)
    );
}

fn assert_failure_mentions(o: &Output, needle: &str) {
    assert!(
        !o.status.success(),
        "expected failure, got success\nstdout:\n{}",
        stdout(o)
    );
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(o);
    assert!(err.contains("insideout: error:"), "{err}");
    assert!(err.contains(needle), "stderr does not mention {needle:?}:\n{err}");
}

fn assert_usage_error_mentions(o: &Output, needle: &str) {
    assert_eq!(o.status.code(), Some(2), "stderr:\n{}", stderr(o));
    let err = stderr(o);
    assert!(err.contains(needle), "stderr does not mention {needle:?}:\n{err}");
}

/// A small trained run shared by the tests: (temp dir kept alive, output dir).
fn trained_run() -> &'static (tempfile::TempDir, PathBuf) {
    static RUN: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    RUN.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        assert_success(&insideout(&small_train(&out, &[])));
        (dir, out)
    })
}

/// `insideout train` of the shared small run (bio, 5 units, 3 s of babbling, 30 epochs, seed 4) into `out`, with
/// `extra` flags.
fn small_train<'a>(out: &'a Path, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec![
        "train",
        "--set",
        "bio",
        "--hidden",
        "5",
        "--babble-seconds",
        "3",
        "--epochs",
        "30",
        "--seed",
        "4",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    args
}

/// The `report.json` a run wrote into `out`.
fn report_of(out: &Path) -> serde_json::Value {
    serde_json::from_str(&fs::read_to_string(out.join("report.json")).unwrap()).unwrap()
}

fn names_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn train_writes_every_output_and_nothing_else() {
    let (_, out) = trained_run();
    assert_eq!(
        names_in(out),
        vec![
            "model.postcard",
            "movement_angle_sin_stiff_sin.png",
            "movement_angle_sin_stiff_step.png",
            "movement_angle_step_stiff_sin.png",
            "movement_angle_step_stiff_step.png",
            "report.json",
            "training_curve.csv",
            "training_curve.png",
        ]
    );
    let report = report_of(out);
    assert_eq!(report["sensory_set"], "bio");
    assert_eq!(report["hidden"], 5);
    assert_eq!(report["babbling_seconds"], 3.0);
    assert_eq!(report["seed"], 4);
    assert_eq!(report["mode"], "trainlm");
    assert_eq!(report["version"], env!("CARGO_PKG_VERSION"));
    let training = &report["training"];
    let epochs = training["epochs"].as_u64().unwrap();
    assert!((1..=30).contains(&epochs));
    assert!(training["best_epoch"].as_u64().unwrap() <= epochs);
    assert!(training["best_val_mse"].as_f64().unwrap() > 0.0);
    assert!(training["stop_reason"].is_string());
    for name in [
        "angle_sin_stiff_sin",
        "angle_sin_stiff_step",
        "angle_step_stiff_sin",
        "angle_step_stiff_step",
    ] {
        let m = &report["movements"][name];
        for key in ["mae_deg", "rmse_deg", "max_abs_deg", "extrapolating_fraction"] {
            assert!(m[key].as_f64().unwrap().is_finite(), "{name}.{key}");
        }
        assert!(m["mae_deg"].as_f64().unwrap() <= m["rmse_deg"].as_f64().unwrap());
        assert!(m["rmse_deg"].as_f64().unwrap() <= m["max_abs_deg"].as_f64().unwrap());
    }
    // One curve row per epoch record (epoch 0 = the initial weights).
    let curve = fs::read_to_string(out.join("training_curve.csv")).unwrap();
    assert_eq!(curve.lines().count() as u64, 1 + epochs + 1);
}

#[test]
fn inspect_prints_header_provenance_and_crc() {
    let (_, out) = trained_run();
    let o = insideout(&["inspect", out.join("model.postcard").to_str().unwrap()]);
    assert_success(&o);
    let text = stdout(&o);
    assert!(text.contains("sensory set:      bio"), "{text}");
    assert!(text.contains("hidden units:     5"), "{text}");
    assert!(text.contains("inputs:           6"), "{text}");
    assert!(text.contains(": OK"), "{text}");
    assert!(text.contains("seed:             4"), "{text}");
    assert!(text.contains("babbling seconds: 3"), "{text}");
}

#[test]
fn export_json_holds_the_blob_weights_exactly() {
    let (_, out) = trained_run();
    let blob = fs::read(out.join("model.postcard")).unwrap();
    let model: HostModel = estimator::decode(&blob).unwrap();
    let o = insideout(&[
        "export",
        out.join("model.postcard").to_str().unwrap(),
        "--format",
        "json",
    ]);
    assert_success(&o);
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["inputs"], 6);
    assert_eq!(v["hidden"], 5);
    let w1: Vec<f32> = v["w1"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap() as f32)
        .collect();
    let expected: Vec<f32> = (0..5)
        .flat_map(|j| model.network.w1_row(j).unwrap().to_vec())
        .collect();
    assert_eq!(w1, expected);
    assert_eq!(v["b2"].as_f64().unwrap() as f32, model.network.b2());
    assert_eq!(v["provenance"]["seed"], 4);
    assert_eq!(v["blob_len"], blob.len());
}

#[test]
fn c_header_compiles_and_reproduces_the_estimate() {
    let (dir, out) = trained_run();
    let header = dir.path().join("model.h");
    let o = insideout(&[
        "export",
        out.join("model.postcard").to_str().unwrap(),
        "--format",
        "c-header",
        "--out",
        header.to_str().unwrap(),
    ]);
    assert_success(&o);
    let text = fs::read_to_string(&header).unwrap();
    assert!(text.contains("#define INSIDEOUT_INPUTS 6"));
    assert!(text.contains("#define INSIDEOUT_HIDDEN 5"));
    let blob = fs::read(out.join("model.postcard")).unwrap();
    assert!(text.contains(&format!("#define INSIDEOUT_BLOB_LEN {}", blob.len())));

    // Evaluate the header's network in C (double arithmetic on the f32 constants) at the centre of the input
    // ranges, and compare with the Rust estimator.
    let Ok(cc) = which_cc() else {
        eprintln!("no C compiler (cc/gcc) found: the header's compile check is skipped");
        return;
    };
    let program = dir.path().join("check.c");
    fs::write(
        &program,
        r#"#include <math.h>
#include <stdio.h>
#include "model.h"
int main(void) {
    double h_out = insideout_b2;
    for (int j = 0; j < INSIDEOUT_HIDDEN; j++) {
        double a = insideout_b1[j];
        for (int i = 0; i < INSIDEOUT_INPUTS; i++) {
            double mid = 0.5 * ((double)insideout_input_min[i] + (double)insideout_input_max[i]);
            double xn = 2.0 * (mid - insideout_input_min[i]) / (insideout_input_max[i] - insideout_input_min[i]) - 1.0;
            a += insideout_w1[j * INSIDEOUT_INPUTS + i] * xn;
        }
        h_out += insideout_w2[j] * tanh(a);
    }
    double rad = (h_out + 1.0) * 0.5 * ((double)insideout_target_max_rad - insideout_target_min_rad) + insideout_target_min_rad;
    printf("%.9g %d\n", rad, (int)sizeof(insideout_blob));
    return 0;
}
"#,
    )
    .unwrap();
    let exe = dir.path().join("check");
    let compiled = Command::new(&cc)
        .args(["-std=c99", "-Wall", "-Werror", "-o"])
        .arg(&exe)
        .arg(&program)
        .arg("-lm")
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(
        compiled.status.success(),
        "{}",
        String::from_utf8_lossy(&compiled.stderr)
    );
    let run = Command::new(&exe).output().unwrap();
    let printed = String::from_utf8_lossy(&run.stdout).into_owned();
    let mut fields = printed.split_whitespace();
    let c_rad: f64 = fields.next().unwrap().parse().unwrap();
    let c_blob_len: usize = fields.next().unwrap().parse().unwrap();
    assert_eq!(c_blob_len, blob.len());
    let model: HostModel = estimator::decode(&blob).unwrap();
    let mid: Vec<f32> = model
        .network
        .input_min()
        .iter()
        .zip(model.network.input_max())
        .map(|(lo, hi)| (0.5 * (f64::from(*lo) + f64::from(*hi))) as f32)
        .collect();
    let rust_rad = f64::from(model.estimate(&mid).unwrap().joint_angle_rad);
    assert!((c_rad - rust_rad).abs() < 1e-5, "C {c_rad} vs Rust {rust_rad}");
}

fn which_cc() -> Result<PathBuf, ()> {
    for name in ["cc", "gcc", "clang"] {
        if Command::new(name)
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success())
        {
            return Ok(PathBuf::from(name));
        }
    }
    Err(())
}

#[test]
fn evaluate_on_a_simulated_csv_matches_the_training_report() {
    let (dir, out) = trained_run();
    let csv = dir.path().join("move.csv");
    let o = insideout(&[
        "simulate",
        "movement",
        "angle-sin-stiff-sin",
        "--seed",
        "0",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert_success(&o);
    let json = dir.path().join("eval.json");
    let estimates = dir.path().join("estimates.csv");
    let o = insideout(&[
        "evaluate",
        "--model",
        out.join("model.postcard").to_str().unwrap(),
        "--data",
        csv.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
        "--estimates",
        estimates.to_str().unwrap(),
    ]);
    assert_success(&o);
    let eval: serde_json::Value = serde_json::from_str(&fs::read_to_string(&json).unwrap()).unwrap();
    // --estimates: every scored sample's f32 estimate, read back to the bit of the estimator's.
    let model: HostModel = estimator::decode(&fs::read(out.join("model.postcard")).unwrap()).unwrap();
    let table = SignalTable::from_csv_text(&fs::read_to_string(&csv).unwrap(), &csv).unwrap();
    let columns: Vec<&[f64]> = model
        .sensory_set
        .signals()
        .iter()
        .map(|s| table.column(s.column_name()).unwrap())
        .collect();
    let text = fs::read_to_string(&estimates).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("movement,time_s,estimated_joint_angle_rad"));
    let mut filter = model.input_filter_state();
    let mut rows = 0;
    for (k, line) in lines.enumerate() {
        let fields: Vec<&str> = line.split(',').collect();
        assert_eq!(fields[0], csv.display().to_string());
        let mut frame: Vec<f32> = columns.iter().map(|c| c[k] as f32).collect();
        filter.apply(&mut frame);
        let want = model.estimate(&frame).unwrap().joint_angle_rad;
        let got: f64 = fields[2].parse().unwrap();
        assert_eq!((got as f32).to_bits(), want.to_bits(), "row {k}: {line}");
        assert_eq!(f64::from(got as f32), got, "row {k}: an f32 value");
        rows += 1;
    }
    assert_eq!(
        serde_json::json!(rows),
        eval["movements"][csv.display().to_string()]["samples"]
    );
    let report = report_of(out);
    let from_csv = &eval["movements"][csv.display().to_string()];
    let from_training = &report["movements"]["angle_sin_stiff_sin"];
    // The CSV round-trips f64 exactly and the f32 estimator is the same code: identical metrics.
    for key in [
        "samples",
        "mae_deg",
        "rmse_deg",
        "max_abs_deg",
        "extrapolating_fraction",
    ] {
        assert_eq!(from_csv[key], from_training[key], "{key}");
    }
    assert!(stdout(&o).contains("MAE"));
}

#[test]
fn evaluate_names_the_missing_column() {
    let (dir, out) = trained_run();
    let full = dir.path().join("babble.csv");
    assert_success(&insideout(&[
        "simulate",
        "babble",
        "--seconds",
        "1",
        "--seed",
        "3",
        "--out",
        full.to_str().unwrap(),
    ]));
    let table = SignalTable::read_csv(&full).unwrap();
    assert_eq!(table.len(), 1001);
    assert!(table.column(JOINT_ANGLE_COLUMN).is_some());
    let dropped = Signal::Tendon1Tension.column_name();
    let kept: Vec<(String, Vec<f64>)> = table
        .names()
        .iter()
        .filter(|n| n.as_str() != dropped)
        .map(|n| (n.clone(), table.column(n).unwrap().to_vec()))
        .collect();
    let partial = dir.path().join("no-tension.csv");
    SignalTable::from_columns(kept)
        .unwrap()
        .write_csv(&partial)
        .unwrap();
    let o = insideout(&[
        "evaluate",
        "--model",
        out.join("model.postcard").to_str().unwrap(),
        "--data",
        partial.to_str().unwrap(),
    ]);
    assert_failure_mentions(&o, dropped);
    assert!(stderr(&o).contains("no-tension.csv"));
    // The hint says how to supply the column from a robot's log, not to simulate one.
    assert!(
        stderr(&o).contains("--map") && !stderr(&o).contains("insideout simulate"),
        "{}",
        stderr(&o)
    );
    // The motor-only columns are all there, so the same file is fine for a set without tension.
    assert!(SensorySet::MotorPosVel
        .signals()
        .iter()
        .all(|s| table.column(s.column_name()).is_some()));
}

#[test]
fn corrupt_blob_is_refused_naming_the_file() {
    let (dir, out) = trained_run();
    let mut bytes = fs::read(out.join("model.postcard")).unwrap();
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0x5a;
    let bad = dir.path().join("corrupt.postcard");
    fs::write(&bad, &bytes).unwrap();
    let o = insideout(&["evaluate", "--model", bad.to_str().unwrap()]);
    assert_failure_mentions(&o, "corrupt.postcard");
    let o = insideout(&["inspect", bad.to_str().unwrap()]);
    assert_failure_mentions(&o, "corrupt.postcard");
    let o = insideout(&["export", bad.to_str().unwrap(), "--format", "json"]);
    assert_failure_mentions(&o, "corrupt.postcard");
    let o = insideout(&["inspect", dir.path().join("missing.postcard").to_str().unwrap()]);
    assert_failure_mentions(&o, "missing.postcard");
}

#[test]
fn unwritable_output_directory_fails_at_once_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let blocker = dir.path().join("a-file");
    fs::write(&blocker, b"not a directory").unwrap();
    let target = blocker.join("out");
    let o = insideout(&[
        "train",
        "--babble-seconds",
        "3",
        "--epochs",
        "30",
        "--out",
        target.to_str().unwrap(),
    ]);
    assert_failure_mentions(&o, "a-file");
    assert!(
        stderr(&o).contains("--out"),
        "the message says what to do: {}",
        stderr(&o)
    );
    assert_eq!(names_in(dir.path()), vec!["a-file"]);
    // The main job checks the directory the same way.
    let o = insideout(&["--out", target.to_str().unwrap(), "--quiet"]);
    assert_failure_mentions(&o, "a-file");
}

#[test]
fn invalid_arguments_are_refused_with_advice() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = insideout(&["train", "--hidden", "0", "--out", out.to_str().unwrap()]);
    assert_failure_mentions(&o, "--hidden");
    let o = insideout(&["train", "--babble-seconds=-1", "--out", out.to_str().unwrap()]);
    assert_failure_mentions(&o, "--babble-seconds");
    // A value outside a closed set is clap's usage error (exit 2), listing the values it accepts.
    let o = insideout(&[
        "simulate",
        "movement",
        "wiggle",
        "--out",
        dir.path().join("m.csv").to_str().unwrap(),
    ]);
    assert_usage_error_mentions(&o, "angle-sin-stiff-sin");
    let o = insideout(&["train", "--tendon", "soft", "--out", out.to_str().unwrap()]);
    assert_usage_error_mentions(&o, "[possible values: low, medium, high, very-high]");
    let o = insideout(&["train", "--set", "everything"]);
    assert_usage_error_mentions(&o, "[possible values: all, bio, motor-pos-vel, all-motor]");
    let o = insideout(&["train", "--motor-damping", "3x"]);
    assert_usage_error_mentions(&o, "[possible values: 0.5x, 1x, 2x]");
    assert!(!out.exists() || names_in(&out).is_empty());
}

#[test]
fn babbling_plan_is_the_accepted_runs_torques_in_command_units_with_its_parameters() {
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("plan.csv");
    assert_success(&insideout(&[
        "simulate",
        "plan",
        "--seconds",
        "3",
        "--seed",
        "2",
        "--scale",
        "0.25",
        "--offset",
        "-1",
        "--unit",
        "A",
        "--out",
        plan.to_str().unwrap(),
        "--quiet",
    ]));
    let babble = dir.path().join("babble.csv");
    assert_success(&insideout(&[
        "simulate",
        "babble",
        "--seconds",
        "3",
        "--seed",
        "2",
        "--out",
        babble.to_str().unwrap(),
        "--quiet",
    ]));
    let (p, b) = (
        SignalTable::read_csv(&plan).unwrap(),
        SignalTable::read_csv(&babble).unwrap(),
    );
    assert_eq!(p.column("time_s"), b.column("time_s"));
    for motor in ["motor1", "motor2"] {
        let torque = p.column(&format!("{motor}_torque_nm")).unwrap();
        assert_eq!(
            Some(torque),
            b.column(&format!("{motor}_torque_nm")),
            "the babbling run's own torques"
        );
        assert!(torque.iter().any(|&t| t > 1.0), "{motor} babbles");
        let command = p.column(&format!("{motor}_command")).unwrap();
        for (c, t) in command.iter().zip(torque) {
            assert_eq!(*c, t * 0.25 - 1.0);
        }
    }
    let json: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.path().join("plan.json")).unwrap()).unwrap();
    assert_eq!(json["babbling"]["seed"], 2);
    assert_eq!(json["babbling"]["duration_s"], 3.0);
    assert_eq!(json["accepted_on_simulated_plant"], true);
    assert_eq!(json["plant_preset"], "low/1x");
    assert_eq!(json["command"]["unit"], "A");
    assert_eq!(json["samples"], 3001);

    let refused = dir.path().join("refused.csv");
    let o = insideout(&[
        "simulate",
        "plan",
        "--scale",
        "0",
        "--out",
        refused.to_str().unwrap(),
    ]);
    assert_failure_mentions(&o, "--scale 0");
    assert!(!refused.exists());
}

#[test]
fn closed_loop_compares_estimate_and_true_state_feedback_and_writes_its_samples() {
    let (dir, out) = trained_run();
    let cl = dir.path().join("closed-loop");
    let o = insideout(&[
        "closed-loop",
        "--model",
        out.join("model.postcard").to_str().unwrap(),
        "--movement",
        "angle-sin-stiff-sin",
        "--seconds",
        "1",
        "--out",
        cl.to_str().unwrap(),
    ]);
    let text = stdout(&o);
    assert!(
        text.contains("estimate feedback") && text.contains("true-state feedback"),
        "{text}"
    );
    // A bio network's robot has load cells: by default their readings and rates feed the controller, whose own
    // true-joint-state run is printed beside.
    assert!(
        text.contains("predictor, measured-rates tensions, 1 sample delay, ideal sensors")
            && text.contains("true joint state, same controller"),
        "{text}"
    );
    let csv = cl.join("closed_loop_angle_sin_stiff_sin.csv");
    let table = SignalTable::read_csv(&csv).unwrap();
    // A 30-epoch network may lose the movement: then the command fails, says when and why, and keeps the samples.
    if o.status.success() {
        assert_eq!(table.len(), 1001, "1 s at 1 kHz");
        assert!(text.contains("RMS ratio estimate / true state"), "{text}");
    } else {
        assert_failure_mentions(&o, "ended early");
        assert!(text.contains("ENDED at step"), "{text}");
        assert!(table.len() < 1001);
    }
    for column in [
        "time_s",
        "desired_joint_angle_rad",
        "joint_angle_rad",
        "estimated_joint_angle_rad",
        "fed_back_joint_angle_rad",
        "motor1_torque_nm",
        "tendon2_tension_n",
    ] {
        let values = table.column(column).unwrap_or_else(|| panic!("{column}"));
        assert!(values.iter().all(|v| v.is_finite()), "{column}");
    }
    let o = insideout(&[
        "closed-loop",
        "--model",
        out.join("model.postcard").to_str().unwrap(),
        "--movement",
        "angle-sin-stiff-sin",
        "--torque-limit",
        "0",
    ]);
    assert_failure_mentions(&o, "--torque-limit 0");
    // A firmware link that is not there is named; no file is written.
    let nowhere = dir.path().join("no-firmware");
    let o = insideout(&[
        "closed-loop",
        "--model",
        out.join("model.postcard").to_str().unwrap(),
        "--movement",
        "angle-sin-stiff-sin",
        "--port",
        "127.0.0.1:1",
        "--out",
        nowhere.to_str().unwrap(),
    ]);
    assert_failure_mentions(&o, "cannot open the firmware link 127.0.0.1:1");
    assert!(!nowhere.exists());
    let observer = dir.path().join("observer");
    let o = insideout(&[
        "closed-loop",
        "--model",
        out.join("model.postcard").to_str().unwrap(),
        "--movement",
        "angle-sin-stiff-sin",
        "--seconds",
        "0.5",
        "--filter",
        "observer",
        "--out",
        observer.to_str().unwrap(),
    ]);
    assert!(stdout(&o).contains("observer-10hz"), "{}", stdout(&o));
    let o = insideout(&[
        "closed-loop",
        "--model",
        out.join("model.postcard").to_str().unwrap(),
        "--movement",
        "angle-sin-stiff-sin",
        "--seconds",
        "0.5",
        "--filter",
        "predictor",
        "--tensions",
        "model",
        "--sensors",
        "typical",
        "--out",
        observer.to_str().unwrap(),
    ]);
    assert!(
        stdout(&o).contains("predictor, model tensions, 1 sample delay, typical sensors"),
        "{}",
        stdout(&o)
    );
    // A portable controller (the firmware's code) on its observer, in f32 and in f64: the same run to within the
    // float type's rounding, and its own true-joint-state run beside.
    let portable = |precision: &str| {
        let dir = observer.join(precision);
        let o = insideout(&[
            "closed-loop",
            "--model",
            out.join("model.postcard").to_str().unwrap(),
            "--movement",
            "angle-sin-stiff-sin",
            "--seconds",
            "0.5",
            "--controller",
            "pd",
            "--precision",
            precision,
            "--sensors",
            "typical",
            "--out",
            dir.to_str().unwrap(),
        ]);
        let text = stdout(&o);
        assert!(
            text.contains(&format!(
                "the pd controller ({precision}), observer-40hz, measured-rates tensions"
            )) && text.contains("true joint state, same controller"),
            "{text}"
        );
        SignalTable::read_csv(dir.join("closed_loop_angle_sin_stiff_sin.csv")).unwrap()
    };
    let (f32_run, f64_run) = (portable("f32"), portable("f64"));
    let torque = |t: &SignalTable| t.column("motor1_torque_nm").unwrap().to_vec();
    assert_eq!(f32_run.len(), f64_run.len());
    assert_ne!(torque(&f32_run), torque(&f64_run), "f32 and f64 are two runs");
    let o = insideout(&[
        "closed-loop",
        "--model",
        out.join("model.postcard").to_str().unwrap(),
        "--movement",
        "angle-sin-stiff-sin",
        "--filter",
        "observer",
        "--observer-bandwidth",
        "500",
        "--out",
        observer.to_str().unwrap(),
    ]);
    assert_failure_mentions(&o, "observer bandwidth_hz = 500");
}

#[test]
fn engine_flag_selects_and_records_the_jtj_engine() {
    let (_, default_out) = trained_run();
    let default_report = report_of(default_out);
    assert_eq!(default_report["lm_config"]["jtj"], "structured-jtj-2");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("blocked");
    assert_success(&insideout(&small_train(
        &out,
        &["--engine", "blocked-jtj-1", "--no-plots"],
    )));
    let report = report_of(&out);
    assert_eq!(report["lm_config"]["jtj"], "blocked-jtj-1");
    // Same rules, other summation order: the weights differ in their last bits, not in what they learnt.
    let curve = |report: &serde_json::Value| report["training"]["best_val_mse"].as_f64().unwrap();
    let (a, b) = (curve(&default_report), curve(&report));
    assert!((a - b).abs() <= 1e-6 * a.abs(), "best validation MSE {a} vs {b}");
    let bad = insideout(&[
        "train",
        "--engine",
        "gemm",
        "--out",
        dir.path().join("x").to_str().unwrap(),
    ]);
    assert_usage_error_mentions(&bad, "structured-jtj-2");
}

#[test]
fn input_lowpass_goes_into_the_blob_the_report_and_inspect_and_bad_values_are_usage_errors() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("lp");
    assert_success(&insideout(&small_train(
        &out,
        &["--input-lowpass", "2", "--no-plots"],
    )));
    let report = report_of(&out);
    let lowpass = &report["input_lowpass"];
    assert_eq!(lowpass["time_constant_s"].as_f64().unwrap() as f32, 2e-3);
    assert_eq!(lowpass["sample_period_s"].as_f64().unwrap() as f32, 1e-3);
    assert_eq!(lowpass["chosen"], "set");
    let blob = fs::read(out.join("model.postcard")).unwrap();
    assert_eq!(blob[4], 2);
    let model: HostModel = estimator::decode(&blob).unwrap();
    assert_eq!(model.input_filter.unwrap().time_constant_s, 2e-3);
    let inspect = insideout(&["inspect", out.join("model.postcard").to_str().unwrap()]);
    assert_success(&inspect);
    assert!(
        stdout(&inspect).contains("input low-pass:   τ = 2 ms at T = 1 ms"),
        "{}",
        stdout(&inspect)
    );
    // The shared ideal run has none: a version-1 blob, no report entry.
    let (_, plain) = trained_run();
    let report = report_of(plain);
    assert!(report.get("input_lowpass").is_none());
    assert_eq!(fs::read(plain.join("model.postcard")).unwrap()[4], 1);
    let inspect = insideout(&["inspect", plain.join("model.postcard").to_str().unwrap()]);
    assert!(
        stdout(&inspect).contains("input low-pass:   none"),
        "{}",
        stdout(&inspect)
    );
    for bad in ["-1", "fast", "nan"] {
        let o = insideout(&small_train(&out, &["--input-lowpass", bad]));
        assert_usage_error_mentions(&o, "positive time constant in milliseconds");
    }
}

#[test]
fn evaluate_map_derives_the_rates_a_log_lacks_as_train_map_does() {
    let dir = tempfile::tempdir().unwrap();
    let sim_csv = dir.path().join("babble.csv");
    assert_success(&insideout(&[
        "simulate",
        "babble",
        "--seconds",
        "2",
        "--seed",
        "5",
        "--out",
        sim_csv.to_str().unwrap(),
    ]));
    let sim = SignalTable::read_csv(&sim_csv).unwrap();
    // A robot's log: encoder angles only, under the logger's own names.
    let logged = [
        ("time_s", "t"),
        (JOINT_ANGLE_COLUMN, "theta"),
        ("motor1_angle_rad", "enc1"),
        ("motor2_angle_rad", "enc2"),
    ];
    let log = dir.path().join("robot.csv");
    SignalTable::from_columns(
        logged
            .iter()
            .map(|(sim_name, name)| (name.to_string(), sim.column(sim_name).unwrap().to_vec()))
            .collect(),
    )
    .unwrap()
    .write_csv(&log)
    .unwrap();
    let map = dir.path().join("map.json");
    let entries: serde_json::Map<String, serde_json::Value> = logged
        .iter()
        .map(|(sim_name, name)| (sim_name.to_string(), serde_json::json!({ "column": name })))
        .collect();
    fs::write(&map, serde_json::Value::Object(entries).to_string()).unwrap();
    let out = dir.path().join("out");
    let (log_s, map_s, out_s) = (
        log.to_str().unwrap(),
        map.to_str().unwrap(),
        out.to_str().unwrap(),
    );
    assert_success(&insideout(&[
        "train",
        "--set",
        "motor-pos-vel",
        "--hidden",
        "3",
        "--epochs",
        "10",
        "--data",
        log_s,
        "--map",
        map_s,
        "--out",
        out_s,
        "--no-plots",
        "--quiet",
    ]));
    let model = out.join("model.postcard");
    let json_map = dir.path().join("eval-map.json");
    let o = insideout(&[
        "evaluate",
        "--model",
        model.to_str().unwrap(),
        "--data",
        log_s,
        "--map",
        map_s,
        "--json",
        json_map.to_str().unwrap(),
    ]);
    assert_success(&o);
    assert!(
        stderr(&o).contains("motor1_velocity_rad_per_s") && stderr(&o).contains("derived"),
        "{}",
        stderr(&o)
    );
    // The same log with the velocities derived here, by the filter training uses, at the log's sample period.
    let time = sim.column("time_s").unwrap();
    let dt = trainer::recorded::sample_period(&log, time).unwrap();
    let mut columns: Vec<(String, Vec<f64>)> = logged
        .iter()
        .map(|(sim_name, _)| (sim_name.to_string(), sim.column(sim_name).unwrap().to_vec()))
        .collect();
    for m in 1..=2 {
        let angle = sim.column(&format!("motor{m}_angle_rad")).unwrap();
        columns.push((
            format!("motor{m}_velocity_rad_per_s"),
            host_sim::derived_rate(angle, dt),
        ));
    }
    let full = dir.path().join("with-velocities.csv");
    SignalTable::from_columns(columns)
        .unwrap()
        .write_csv(&full)
        .unwrap();
    let json_full = dir.path().join("eval-full.json");
    assert_success(&insideout(&[
        "evaluate",
        "--model",
        model.to_str().unwrap(),
        "--data",
        full.to_str().unwrap(),
        "--json",
        json_full.to_str().unwrap(),
    ]));
    let read =
        |p: &Path| -> serde_json::Value { serde_json::from_str(&fs::read_to_string(p).unwrap()).unwrap() };
    let (a, b) = (read(&json_map), read(&json_full));
    let (a, b) = (&a["movements"][log_s], &b["movements"][full.to_str().unwrap()]);
    assert_eq!(
        a["samples"],
        sim.len() as u64 - a["excluded_out_of_bounds"].as_u64().unwrap()
    );
    for key in [
        "samples",
        "mae_deg",
        "rmse_deg",
        "max_abs_deg",
        "extrapolating_fraction",
    ] {
        assert_eq!(a[key], b[key], "{key}");
    }
}

#[test]
fn quiet_goes_before_any_command_and_main_job_flags_before_a_command_are_refused() {
    let (_, out) = trained_run();
    let model = out.join("model.postcard");
    let args = ["evaluate", "--model", model.to_str().unwrap()];
    let loud = insideout(&args);
    assert_success(&loud);
    let before = insideout(&[&["--quiet"][..], &args].concat());
    assert_success(&before);
    let after = insideout(&[&args[..], &["--quiet"]].concat());
    assert_success(&after);
    // --quiet drops the header line but keeps the table, wherever it is given.
    assert_eq!(stdout(&before), stdout(&after));
    assert!(
        stdout(&loud).starts_with(model.to_str().unwrap()),
        "{}",
        stdout(&loud)
    );
    assert!(stdout(&loud).ends_with(&stdout(&before)) && stdout(&before).contains("MAE"));
    assert!(!stdout(&before).contains(model.to_str().unwrap()));
    // --out and --seed before a subcommand belong to the main job: a usage error that says where they go.
    let o = insideout(&["--out", "elsewhere", "train", "--epochs", "1"]);
    assert_usage_error_mentions(&o, "give it after `train`");
    let o = insideout(&["--seed", "3", "evaluate", "--model", model.to_str().unwrap()]);
    assert_usage_error_mentions(&o, "--seed");
}

#[test]
fn evaluate_refuses_the_irregular_step_train_refuses() {
    let (dir, out) = trained_run();
    let full = dir.path().join("gap-source.csv");
    assert_success(&insideout(&[
        "simulate",
        "babble",
        "--seconds",
        "1",
        "--seed",
        "6",
        "--out",
        full.to_str().unwrap(),
    ]));
    let table = SignalTable::read_csv(&full).unwrap();
    let columns: Vec<(String, Vec<f64>)> = table
        .names()
        .iter()
        .map(|n| {
            let mut values = table.column(n).unwrap().to_vec();
            if n == "time_s" {
                for t in &mut values[500..] {
                    *t += 0.5e-3;
                }
            }
            (n.clone(), values)
        })
        .collect();
    let gap = dir.path().join("gap.csv");
    SignalTable::from_columns(columns)
        .unwrap()
        .write_csv(&gap)
        .unwrap();
    let model = out.join("model.postcard");
    let evaluated = insideout(&[
        "evaluate",
        "--model",
        model.to_str().unwrap(),
        "--data",
        gap.to_str().unwrap(),
    ]);
    let train_out = dir.path().join("gap-out");
    let trained = insideout(&[
        "train",
        "--data",
        gap.to_str().unwrap(),
        "--epochs",
        "1",
        "--out",
        train_out.to_str().unwrap(),
        "--quiet",
    ]);
    for o in [&evaluated, &trained] {
        assert_failure_mentions(o, "gap.csv: line 502");
    }
    assert!(!train_out.exists());
}

/// A babbling CSV of `insideout simulate` as a logger might write it: each timestamp off by up to ±2 % of the
/// period and stored as float32, the rows `drop` says missing, and only the columns `keep`.
fn as_logged(sim: &SignalTable, keep: &[&str], drop: impl Fn(usize) -> bool) -> SignalTable {
    let period = 1e-3;
    let jitter = |k: usize| {
        let hash = ((k as u64).wrapping_mul(2_654_435_761) >> 7) % 1001;
        0.02 * period * (hash as f64 / 500.0 - 1.0)
    };
    let rows: Vec<usize> = (0..sim.len()).filter(|&k| !drop(k)).collect();
    SignalTable::from_columns(
        keep.iter()
            .map(|&name| {
                let v = sim.column(name).unwrap();
                let values = rows
                    .iter()
                    .map(|&k| {
                        if name == "time_s" {
                            f64::from((v[k] + jitter(k)) as f32)
                        } else {
                            v[k]
                        }
                    })
                    .collect();
                (name.to_string(), values)
            })
            .collect(),
    )
    .unwrap()
}

#[test]
fn a_log_with_jitter_float32_time_and_missing_samples_trains_and_reports_its_gaps() {
    let dir = tempfile::tempdir().unwrap();
    let sim_csv = dir.path().join("babble.csv");
    assert_success(&insideout(&[
        "simulate",
        "babble",
        "--seconds",
        "2",
        "--seed",
        "8",
        "--out",
        sim_csv.to_str().unwrap(),
    ]));
    let sim = SignalTable::read_csv(&sim_csv).unwrap();
    // Single samples missing every 97 rows (filled), and 10 in a row at 1000–1009 (a split).
    let long = 1000..1010;
    let single = |k: usize| k % 97 == 50 && !(990..1020).contains(&k);
    let singles = (0..sim.len()).filter(|&k| single(k)).count();
    assert!(singles > 15);
    let keep = [
        "time_s",
        JOINT_ANGLE_COLUMN,
        "motor1_angle_rad",
        "motor2_angle_rad",
    ];
    let log = dir.path().join("logger.csv");
    as_logged(&sim, &keep, |k| single(k) || long.contains(&k))
        .write_csv(&log)
        .unwrap();
    let log_s = log.to_str().unwrap();
    let out = dir.path().join("out");
    let train = |out: &Path, extra: &[&str]| {
        let mut args = vec![
            "train",
            "--set",
            "motor-pos-vel",
            "--hidden",
            "3",
            "--epochs",
            "5",
            "--data",
            log_s,
            "--no-plots",
        ];
        args.extend_from_slice(extra);
        args.extend_from_slice(&["--out", out.to_str().unwrap()]);
        insideout(&args)
    };
    let o = train(&out, &[]);
    assert_success(&o);
    let text = stdout(&o);
    assert!(
        text.contains(&format!("{singles} missing samples")) && text.contains("into 2 segments"),
        "{text}"
    );
    let report = report_of(&out);
    let data = &report["training_data"];
    assert_eq!(data["interpolated_samples"], singles as u64);
    assert_eq!(data["excluded_filled"], singles as u64);
    assert_eq!(data["resampled"], false);
    assert_eq!(data["gaps"].as_array().unwrap().len(), 1);
    assert_eq!(data["gaps"][0]["missed"], 10);
    assert_eq!(data["gaps"][0]["line"], 1000 - singles_before(1000, &single) + 2);
    let segments: Vec<u64> = data["segments"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(segments.len(), 2);
    assert_eq!(data["grid_rows"], sim.len() as u64 - 10);
    assert_eq!(segments.iter().sum::<u64>(), data["rows_used"].as_u64().unwrap());
    // Evaluation reads the log the same way, and says so.
    let model = out.join("model.postcard");
    let json = dir.path().join("eval.json");
    let o = insideout(&[
        "evaluate",
        "--model",
        model.to_str().unwrap(),
        "--data",
        log_s,
        "--json",
        json.to_str().unwrap(),
    ]);
    assert_success(&o);
    assert!(stderr(&o).contains("into 2 segments"), "{}", stderr(&o));
    let evaluated: serde_json::Value = serde_json::from_str(&fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(evaluated["data_grid"]["interpolated_samples"], singles as u64);
    assert_eq!(
        evaluated["movements"][log_s]["samples"].as_u64().unwrap()
            + evaluated["movements"][log_s]["excluded_out_of_bounds"]
                .as_u64()
                .unwrap(),
        sim.len() as u64 - 10
    );
    // Resampled at the median step: recorded in the report; a period needs its unit.
    let resampled = dir.path().join("resampled");
    assert_success(&train(&resampled, &["--resample", "--quiet"]));
    let data = &report_of(&resampled)["training_data"];
    assert_eq!(data["resampled"], true);
    assert!((data["sample_period_s"].as_f64().unwrap() - 1e-3).abs() < 2e-5);
    let two = dir.path().join("two");
    assert_success(&train(&two, &["--resample", "2ms", "--quiet"]));
    assert_eq!(report_of(&two)["training_data"]["sample_period_s"], 2e-3);
    let o = train(&dir.path().join("bad"), &["--resample", "1"]);
    assert_usage_error_mentions(&o, "has no unit");
    assert!(!dir.path().join("bad").exists());
}

/// The rows `drop` leaves out before row `k`.
fn singles_before(k: usize, drop: &impl Fn(usize) -> bool) -> usize {
    (0..k).filter(|&r| drop(r)).count()
}

#[test]
fn evaluate_scores_each_segment_of_a_split_log_on_its_own() {
    let dir = tempfile::tempdir().unwrap();
    let sim_csv = dir.path().join("babble.csv");
    assert_success(&insideout(&[
        "simulate",
        "babble",
        "--seconds",
        "2",
        "--seed",
        "9",
        "--out",
        sim_csv.to_str().unwrap(),
    ]));
    let sim = SignalTable::read_csv(&sim_csv).unwrap();
    let out = dir.path().join("out");
    // A network that reads its inputs through a 5 ms low-pass: the filter's state is what a gap must reset.
    assert_success(&insideout(&[
        "train",
        "--set",
        "motor-pos-vel",
        "--hidden",
        "3",
        "--epochs",
        "3",
        "--input-lowpass",
        "5",
        "--data",
        sim_csv.to_str().unwrap(),
        "--no-plots",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]));
    let model = out.join("model.postcard");
    let rows = |range: std::ops::Range<usize>| {
        SignalTable::from_columns(
            sim.names()
                .iter()
                .map(|n| (n.clone(), sim.column(n).unwrap()[range.clone()].to_vec()))
                .collect(),
        )
        .unwrap()
    };
    let evaluate = |name: &str, table: SignalTable| {
        let csv = dir.path().join(name);
        table.write_csv(&csv).unwrap();
        let json = dir.path().join(format!("{name}.json"));
        assert_success(&insideout(&[
            "evaluate",
            "--model",
            model.to_str().unwrap(),
            "--data",
            csv.to_str().unwrap(),
            "--json",
            json.to_str().unwrap(),
        ]));
        let v: serde_json::Value = serde_json::from_str(&fs::read_to_string(&json).unwrap()).unwrap();
        let m = &v["movements"][csv.to_str().unwrap()];
        (
            m["samples"].as_u64().unwrap() as f64,
            m["mae_deg"].as_f64().unwrap(),
        )
    };
    // 20 samples missing after row 900.
    let (n, cut) = (sim.len(), 900);
    let mut columns = Vec::new();
    for name in sim.names() {
        let v = sim.column(name).unwrap();
        columns.push((
            name.clone(),
            v[..cut].iter().chain(&v[cut + 20..]).copied().collect(),
        ));
    }
    let (whole_n, whole_mae) = evaluate("split.csv", SignalTable::from_columns(columns).unwrap());
    let (a_n, a_mae) = evaluate("first.csv", rows(0..cut));
    let (b_n, b_mae) = evaluate("second.csv", rows(cut + 20..n));
    assert_eq!(whole_n, a_n + b_n);
    let combined = (a_n * a_mae + b_n * b_mae) / (a_n + b_n);
    assert!(
        (whole_mae - combined).abs() <= 1e-9 * combined,
        "{whole_mae} against the segments' {combined}"
    );
}
