//! `--plant-effects` end to end: it reaches the simulation, every output records it, bad values are usage errors
//! naming the field, and the ideal plant's outputs stay as they were.

use std::fs;
use std::path::Path;
use std::process::{Command, Output};

fn insideout(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_insideout"))
        .args(args)
        .output()
        .expect("the insideout binary runs")
}

fn assert_success(o: &Output) {
    assert!(
        o.status.success(),
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn simulate_with_plant_effects_differs_from_the_ideal_plant_and_records_them_beside_the_csv() {
    let dir = tempfile::tempdir().unwrap();
    let csv = |name: &str| dir.path().join(name);
    let babble = |out: &Path, extra: &[&str]| {
        let mut args = vec![
            "simulate",
            "babble",
            "--seconds",
            "2",
            "--seed",
            "3",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        assert_success(&insideout(&args));
    };
    babble(&csv("ideal.csv"), &[]);
    babble(&csv("explicit-ideal.csv"), &["--plant-effects", "ideal"]);
    babble(&csv("friction.csv"), &["--plant-effects", "friction"]);
    let read = |name: &str| fs::read(csv(name)).unwrap();
    assert_eq!(read("ideal.csv"), read("explicit-ideal.csv"));
    assert_ne!(read("ideal.csv"), read("friction.csv"));
    assert!(
        !csv("ideal.json").exists(),
        "the ideal plant writes no provenance file"
    );
    let provenance = json(&csv("friction.json"));
    assert_eq!(provenance["plant_effects"]["preset"], "friction");
    assert_eq!(
        provenance["plant_effects"]["effects"]["friction"]["coulomb_nm"],
        1e-3
    );
    assert_eq!(provenance["simulated"]["seed"], 3);
    assert_eq!(
        provenance["simulated"]["plant"]["effects"]["friction"]["coulomb_nm"],
        1e-3
    );

    let movement = |name: &str, effects: &str| {
        let out = csv(name);
        let o = insideout(&[
            "simulate",
            "movement",
            "angle-sin-stiff-sin",
            "--plant-effects",
            effects,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_success(&o);
        fs::read(out).unwrap()
    };
    assert_ne!(
        movement("m-ideal.csv", "ideal"),
        movement("m-drift.csv", "drift,drift.slack_creep_m=0.002")
    );
    let drift = json(&csv("m-drift.json"));
    assert_eq!(drift["plant_effects"]["preset"], "custom");
    assert_eq!(
        drift["plant_effects"]["spec"],
        "ideal,drift.slack_creep_m=0.002,drift.stiffness_change=0.05"
    );
    assert_eq!(drift["plant_effects"]["effects"]["drift"]["slack_creep_m"], 0.002);
}

#[test]
fn train_records_the_plant_effects_in_its_report_and_evaluate_in_its_json() {
    let dir = tempfile::tempdir().unwrap();
    let train = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let mut args = vec![
            "--quiet",
            "train",
            "--set",
            "bio",
            "--hidden",
            "3",
            "--babble-seconds",
            "3",
            "--epochs",
            "5",
            "--seed",
            "2",
            "--no-plots",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        assert_success(&insideout(&args));
        out
    };
    let ideal = train("ideal", &[]);
    let backlash = train("backlash", &["--plant-effects", "backlash"]);
    let ideal_report = json(&ideal.join("report.json"));
    assert!(ideal_report.get("plant_effects").is_none(), "{ideal_report}");
    let report = json(&backlash.join("report.json"));
    assert_eq!(report["plant_effects"]["preset"], "backlash");
    assert_eq!(
        report["plant_effects"]["effects"]["backlash"]["play_rad"],
        std::f64::consts::PI / 180.0
    );
    assert_eq!(report["plant_preset"], "low/1x");
    // The same seed on another plant: other babbling, another network.
    assert_ne!(
        fs::read(ideal.join("model.postcard")).unwrap(),
        fs::read(backlash.join("model.postcard")).unwrap()
    );

    let evaluation = dir.path().join("evaluation.json");
    let model = backlash.join("model.postcard");
    assert_success(&insideout(&[
        "evaluate",
        "--model",
        model.to_str().unwrap(),
        "--plant-effects",
        "viscoelastic",
        "--json",
        evaluation.to_str().unwrap(),
    ]));
    assert_eq!(json(&evaluation)["plant_effects"]["preset"], "viscoelastic");

    // A 5-epoch network may lose the movement (the command then fails after writing its outputs): only the files
    // are checked.
    let closed = |name: &str, effects: &str| {
        let out = dir.path().join(name);
        insideout(&[
            "closed-loop",
            "--model",
            model.to_str().unwrap(),
            "--movement",
            "angle-sin-stiff-sin",
            "--seconds",
            "0.5",
            "--plant-effects",
            effects,
            "--out",
            out.to_str().unwrap(),
        ]);
        out
    };
    let ideal_loop = closed("loop-ideal", "ideal");
    let drift_loop = closed("loop-drift", "drift");
    assert!(!ideal_loop.join("closed_loop_angle_sin_stiff_sin.json").exists());
    let provenance = json(&drift_loop.join("closed_loop_angle_sin_stiff_sin.json"));
    assert_eq!(provenance["plant_effects"]["preset"], "drift");
    assert_eq!(provenance["simulated"]["movement"], "angle-sin-stiff-sin");
    let csv = |dir: &Path| fs::read(dir.join("closed_loop_angle_sin_stiff_sin.csv")).unwrap();
    assert_ne!(csv(&ideal_loop), csv(&drift_loop));
}

#[test]
fn bad_plant_effects_are_usage_errors_naming_the_field_and_value() {
    for (spec, needle) in [
        ("friction,friction.coulomb_nm=-0.5", "friction.coulomb_nm = -0.5"),
        ("backlash.play=1", "backlash.play_rad"),
        ("sticky", "ideal|friction|viscoelastic|backlash|drift|all"),
        ("drift.time_constant_s=later", "drift.time_constant_s"),
    ] {
        let o = insideout(&[
            "simulate",
            "babble",
            "--plant-effects",
            spec,
            "--out",
            "/nonexistent/x.csv",
        ]);
        assert_eq!(o.status.code(), Some(2), "{spec}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{spec}: {err}");
    }
}
