//! Every sweep file committed under `docs/sweeps/` reads into the typed records, with the same spellings: the
//! records' types (sets, movements, stop reasons, LM modes, plant presets) must keep reading what earlier versions
//! wrote.

use std::path::{Path, PathBuf};

use insideout_cli::sweep::records::{find_trial_files, read_trial, TrialResult};
use insideout_cli::sweep::report::RunRecord;
use insideout_cli::sweep::SweepValue;
use serde_json::Value;

fn sweeps_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/sweeps")
}

#[test]
fn every_committed_trial_file_reads_with_its_spellings() {
    let files = find_trial_files(&sweeps_dir()).unwrap();
    assert!(files.len() >= 300, "only {} trial files found", files.len());
    for path in &files {
        let raw: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let trial = read_trial(path).unwrap_or_else(|e| panic!("{e}"));
        let sets: Vec<String> = trial.plan.sets.iter().map(|s| s.to_string()).collect();
        assert_eq!(Value::from(sets), raw["plan"]["sets"], "{}", path.display());
        assert_eq!(
            trial.plan.mode.to_string(),
            raw["plan"]["mode"],
            "{}",
            path.display()
        );
        assert_eq!(trial.value.label(), raw["value_label"], "{}", path.display());
        for (network, raw_network) in trial.networks.iter().zip(raw["networks"].as_array().unwrap()) {
            assert_eq!(network.set.to_string(), raw_network["set"]);
            assert_eq!(network.stop_reason.to_string(), raw_network["stop_reason"]);
            for (score, raw_score) in network
                .movements
                .iter()
                .zip(raw_network["movements"].as_array().unwrap())
            {
                assert_eq!(score.movement.to_string(), raw_score["movement"]);
            }
        }
        // Written again, the record reads back equal; outside the plant values (whose preset names were written
        // as Rust variant names, `High`, before) it is the very same JSON.
        // (Through a `Value`: serde_json's default float parser may miss the last bit of a printed f64.)
        let again: TrialResult = serde_json::from_value(serde_json::to_value(&trial).unwrap()).unwrap();
        assert_eq!(again, trial);
        if !matches!(trial.value, SweepValue::Plant(_)) {
            assert_eq!(serde_json::to_value(&trial).unwrap(), raw, "{}", path.display());
        }
    }
}

#[test]
fn every_committed_run_record_reads() {
    let mut count = 0;
    for experiment in std::fs::read_dir(sweeps_dir()).unwrap() {
        let runs = experiment.unwrap().path().join("runs");
        let Ok(entries) = std::fs::read_dir(&runs) else {
            continue;
        };
        for entry in entries {
            let path = entry.unwrap().path();
            let text = std::fs::read_to_string(&path).unwrap();
            let record: RunRecord =
                serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert!(
                record.command.starts_with("insideout sweep"),
                "{}",
                path.display()
            );
            count += 1;
        }
    }
    assert!(count >= 10, "only {count} run records found");
}
