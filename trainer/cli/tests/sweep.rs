//! Small sweeps: resume after an interruption, sharding, and the merged report.

use std::path::Path;

use estimator::SensorySet;
use insideout_cli::sweep::plan::parse_values;
use insideout_cli::sweep::records::find_trial_files;
use insideout_cli::sweep::report::{write_report, write_run_record, RunRecord};
use insideout_cli::sweep::run::parse_duration;
use insideout_cli::sweep::run::{collect_trials, run_sweep, SweepRun};
use insideout_cli::sweep::summary::{summarise, summary_csv};
use insideout_cli::sweep::{Experiment, Shard, SweepPlan, SweepValue};

/// Runs an `insideout` command to completion; its output, after asserting that it succeeded.
fn insideout_ok(command: &mut std::process::Command) -> std::process::Output {
    let output = command.output().unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    output
}

fn tiny_plan() -> SweepPlan {
    let mut plan = SweepPlan::published(Experiment::Babbling, 11);
    plan.values = vec![SweepValue::BabblingSeconds(3.0), SweepValue::BabblingSeconds(4.0)];
    plan.trials = 2;
    plan.settings.epochs = 4;
    plan.settings.sets = vec![SensorySet::BioInspired, SensorySet::MotorPosVel];
    plan
}

fn run(
    plan: &SweepPlan,
    dir: &Path,
    shard: Shard,
    stop_after: Option<usize>,
) -> insideout_cli::sweep::run::SweepOutcome {
    let run = SweepRun {
        plan: plan.clone(),
        out_dir: dir.to_path_buf(),
        shard,
        jobs: 1,
        stop_after,
        time_limit: None,
        cancel: None,
    };
    run_sweep(&run, &|_| {}).expect("sweep runs")
}

#[test]
fn interrupted_sweep_resumes_without_recomputing_or_losing_trials() {
    let dir = tempfile::tempdir().unwrap();
    let plan = tiny_plan();
    let first = run(&plan, dir.path(), Shard::WHOLE, Some(1));
    assert_eq!(first.ran, 1, "stopped after the first trial");
    let files = find_trial_files(dir.path()).unwrap();
    assert_eq!(files.len(), 1);
    let kept = std::fs::read(&files[0]).unwrap();

    let second = run(&plan, dir.path(), Shard::WHOLE, None);
    assert_eq!((second.skipped, second.ran, second.failed.len()), (1, 3, 0));
    assert_eq!(
        std::fs::read(&files[0]).unwrap(),
        kept,
        "the finished trial was not rewritten"
    );
    assert_eq!(find_trial_files(dir.path()).unwrap().len(), 4);

    let third = run(&plan, dir.path(), Shard::WHOLE, None);
    assert_eq!(
        (third.skipped, third.ran),
        (4, 0),
        "a finished sweep recomputes nothing"
    );

    let mut other = plan.clone();
    other.settings.epochs = 5;
    let err = run_sweep(
        &SweepRun {
            plan: other,
            out_dir: dir.path().to_path_buf(),
            shard: Shard::WHOLE,
            jobs: 1,
            stop_after: None,
            time_limit: None,
            cancel: None,
        },
        &|_| {},
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("different sweep"), "{err}");
}

#[test]
fn sweep_runs_round_by_round_so_a_stop_leaves_every_value_with_equal_trials() {
    let dir = tempfile::tempdir().unwrap();
    let plan = tiny_plan();
    let first = run(&plan, dir.path(), Shard::WHOLE, Some(2));
    assert_eq!(first.ran, 2);
    let names: Vec<String> = find_trial_files(dir.path())
        .unwrap()
        .iter()
        .map(|p| p.strip_prefix(dir.path()).unwrap().display().to_string())
        .collect();
    assert_eq!(
        names,
        [
            "trials/babble-3s/trial-0000.json",
            "trials/babble-4s/trial-0000.json"
        ],
        "trial 0 of every value before trial 1 of any"
    );
}

#[test]
fn time_limit_stops_starting_trials_and_the_record_and_report_say_how_many_are_left() {
    let dir = tempfile::tempdir().unwrap();
    let plan = tiny_plan();
    let timed = SweepRun {
        plan: plan.clone(),
        out_dir: dir.path().to_path_buf(),
        shard: Shard::WHOLE,
        jobs: 1,
        stop_after: None,
        time_limit: Some(std::time::Duration::ZERO),
        cancel: None,
    };
    let stopped = run_sweep(&timed, &|_| {}).unwrap();
    assert_eq!((stopped.ran, stopped.not_started), (0, 4));
    assert!(find_trial_files(dir.path()).unwrap().is_empty());
    write_run_record(
        dir.path(),
        "insideout sweep …".into(),
        &plan,
        Shard::WHOLE,
        1,
        &stopped,
    )
    .unwrap();

    let generous = SweepRun {
        time_limit: Some(std::time::Duration::from_secs(3600)),
        ..timed
    };
    let rest = run_sweep(&generous, &|_| {}).unwrap();
    assert_eq!((rest.ran, rest.not_started), (4, 0));

    let report = tempfile::tempdir().unwrap();
    let md = report.path().join("results.md");
    write_report(&[dir.path()], report.path(), Some(&md), None).unwrap();
    let text = std::fs::read_to_string(&md).unwrap();
    assert!(
        text.contains("0 trials run, 0 skipped, 0 failed, 4 left by the time limit"),
        "{text}"
    );
}

#[test]
fn durations_parse_with_units_and_bad_ones_are_named() {
    for (text, seconds) in [
        ("90m", 5_400),
        ("2h30m", 9_000),
        ("45s", 45),
        ("1h", 3_600),
        ("1m30s", 90),
    ] {
        assert_eq!(parse_duration(text).unwrap().as_secs(), seconds, "{text}");
    }
    for text in ["", "10", "5x", "m", "0s", "1.5h", "-3m"] {
        let err = parse_duration(text).unwrap_err().to_string();
        assert!(err.contains(&format!("{text:?}")), "{err}");
    }
}

#[test]
fn two_shards_merge_into_the_same_table_as_one_run() {
    let whole = tempfile::tempdir().unwrap();
    let shard1 = tempfile::tempdir().unwrap();
    let shard2 = tempfile::tempdir().unwrap();
    let plan = tiny_plan();
    run(&plan, whole.path(), Shard::WHOLE, None);
    let a = run(&plan, shard1.path(), Shard { index: 1, count: 2 }, None);
    let b = run(&plan, shard2.path(), Shard { index: 2, count: 2 }, None);
    assert_eq!((a.ran, b.ran), (2, 2));

    let one = summary_csv(&summarise(&collect_trials(&[whole.path()]).unwrap()));
    let merged = summary_csv(&summarise(
        &collect_trials(&[shard1.path(), shard2.path()]).unwrap(),
    ));
    assert_eq!(one, merged);
    // 2 values × 2 sets × 4 movements.
    assert_eq!(one.lines().count(), 1 + 2 * 2 * 4);

    let report_dir = tempfile::tempdir().unwrap();
    let md = report_dir.path().join("docs").join("results.md");
    let outcome = write_report(
        &[shard1.path(), shard2.path()],
        report_dir.path(),
        Some(&md),
        Some("NOTES-MARKER"),
    )
    .unwrap();
    assert_eq!(outcome.trials, 4);
    let text = std::fs::read_to_string(&md).unwrap();
    assert!(text.contains("| babble-3s | bio | 2 |"), "{text}");
    assert!(text.contains("## Where the reproduction differs"), "{text}");
    assert!(text.contains("NOTES-MARKER"), "{text}");
    // 4 trials of the full 25 × 8.
    assert!(text.contains("| babbling | 4 | 200 |"), "{text}");
    for name in ["trials.csv", "summary.csv", "summary.md"] {
        assert!(report_dir.path().join(name).is_file(), "{name}");
    }
    let trials_csv = std::fs::read_to_string(report_dir.path().join("trials.csv")).unwrap();
    assert_eq!(trials_csv.lines().count(), 1 + 4 * 2 * 4);
    assert!(outcome.plot_errors.is_empty(), "{:?}", outcome.plot_errors);
    assert!(report_dir.path().join("babbling_mae.png").is_file());
    assert!(report_dir.path().join("babbling_mae.svg").is_file());
}

#[test]
fn killed_sweep_command_resumes_and_report_merges_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sweep");
    let args = [
        "sweep",
        "babbling",
        "--values",
        "3,4",
        "--trials",
        "2",
        "--epochs",
        "60",
        "--sets",
        "bio,motor-pos-vel",
        "--jobs",
        "1",
        "--seed",
        "5",
        "--out",
    ];
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_insideout"))
        .args(args)
        .arg(&out)
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    wait_for_a_recorded_trial(&out);
    child.kill().unwrap();
    child.wait().unwrap();
    let before: Vec<(std::path::PathBuf, Vec<u8>)> = find_trial_files(&out)
        .unwrap()
        .into_iter()
        .map(|p| (p.clone(), std::fs::read(p).unwrap()))
        .collect();
    assert!(!before.is_empty());
    let killed = run_records(&out);
    assert_eq!(killed.len(), 1, "one record for the killed run");
    assert!(killed[0].in_progress, "the killed run's record says so");
    assert!(
        (1..=before.len()).contains(&killed[0].ran) && killed[0].seconds > 0.0,
        "the record counts the finished trials: {:?}",
        killed[0]
    );

    let rerun = insideout_ok(
        std::process::Command::new(env!("CARGO_BIN_EXE_insideout"))
            .args(args)
            .arg(&out),
    );
    let stderr = String::from_utf8_lossy(&rerun.stderr);
    let expected = format!(
        "{} trials run, {} skipped, 0 failed",
        4 - before.len(),
        before.len()
    );
    assert!(stderr.contains(&expected), "expected {expected:?} in {stderr}");
    for (path, bytes) in &before {
        assert_eq!(
            &std::fs::read(path).unwrap(),
            bytes,
            "{} was recomputed",
            path.display()
        );
    }
    assert_eq!(find_trial_files(&out).unwrap().len(), 4);
    let leftovers: Vec<_> = walk(&out)
        .into_iter()
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| insideout_cli::output::is_temporary_file_name(&n.to_string_lossy()))
        })
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");

    let md = dir.path().join("results.md");
    insideout_ok(
        std::process::Command::new(env!("CARGO_BIN_EXE_insideout"))
            .args(["report", "--results-md"])
            .arg(&md)
            .arg(&out),
    );
    let text = std::fs::read_to_string(&md).unwrap();
    assert!(
        text.contains("insideout sweep babbling --values 3,4"),
        "the command is recorded: {text}"
    );
    assert!(text.contains("| babble-4s | motor-pos-vel | 2 |"), "{text}");
    assert!(
        text.contains("s wall by its last finished trial: killed, or still running"),
        "the killed run is listed as such: {text}"
    );
    if cfg!(target_os = "linux") {
        // Each run's CPU time is recorded, and the time table turns it into a cost per trial.
        assert!(text.contains(" CPU-s"), "{text}");
        let row = text
            .lines()
            .find(|l| l.starts_with("| babbling |"))
            .expect("a time-table row");
        assert!(row.contains(" trials) | "), "{row}");
    }

    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_insideout"))
        .args(["sweep", "hidden", "--shard", "3/2"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(
        String::from_utf8_lossy(&bad.stderr).contains("--shard"),
        "{}",
        String::from_utf8_lossy(&bad.stderr)
    );
}

#[cfg(unix)]
#[test]
fn interrupted_sweep_command_finishes_the_trial_in_flight_and_records_what_is_left() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sweep");
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_insideout"))
        .args([
            "sweep", "babbling", "--values", "3,4", "--trials", "2", "--epochs", "60", "--sets", "bio",
            "--jobs", "1", "--seed", "6", "--out",
        ])
        .arg(&out)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    wait_for_a_recorded_trial(&out);
    let signalled = std::process::Command::new("sh")
        .args(["-c", &format!("kill -INT {}", child.id())])
        .status()
        .unwrap();
    assert!(signalled.success());
    let output = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        !output.status.success(),
        "an interrupted sweep is not a success: {stderr}"
    );
    assert!(
        stderr.contains("trials not started; rerun the same command"),
        "{stderr}"
    );

    let records = run_records(&out);
    assert_eq!(records.len(), 1);
    let record = &records[0];
    assert!(record.interrupted && !record.in_progress, "{record:?}");
    let files = find_trial_files(&out).unwrap().len();
    assert_eq!(record.ran, files, "the trial in flight finished and was written");
    assert!(
        record.ran >= 2 && record.not_started >= 1,
        "the trial in flight at the interrupt finished; the rest were left: {record:?}"
    );
    assert_eq!(record.ran + record.not_started, 4);

    let report = tempfile::tempdir().unwrap();
    let md = report.path().join("results.md");
    write_report(&[out.as_path()], report.path(), Some(&md), None).unwrap();
    let text = std::fs::read_to_string(&md).unwrap();
    assert!(
        text.contains(&format!("{} left by an interrupt", record.not_started)),
        "{text}"
    );
}

/// Waits (up to 120 s) until a running sweep's run record in `dir` counts a finished trial.
fn wait_for_a_recorded_trial(dir: &Path) {
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    while run_records(dir).iter().all(|r| r.ran == 0) {
        assert!(std::time::Instant::now() < deadline, "no trial recorded in 120 s");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

fn run_records(dir: &Path) -> Vec<RunRecord> {
    let Ok(entries) = std::fs::read_dir(dir.join("runs")) else {
        return Vec::new();
    };
    entries
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| !insideout_cli::output::is_temporary_file_name(&n.to_string_lossy()))
        })
        .filter_map(|p| serde_json::from_str(&std::fs::read_to_string(p).ok()?).ok())
        .collect()
}

fn walk(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            out.extend(walk(&path));
        } else {
            out.push(path);
        }
    }
    out
}

/// Three `insideout sweep` processes started together on one directory split its trials through claim files: each
/// trial is computed once, each process keeps its own run record, and a claim left by a dead worker is taken over.
#[test]
fn concurrent_sweep_processes_on_one_directory_split_the_trials() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sweep");
    let args = [
        "sweep", "babbling", "--values", "3,4", "--trials", "3", "--epochs", "30", "--sets", "bio", "--jobs",
        "1", "--seed", "8", "--quiet", "--out",
    ];
    // A claim by a worker that died: its trial must still be run.
    let mut dead = std::process::Command::new("true").spawn().unwrap();
    let dead_pid = dead.id();
    dead.wait().unwrap();
    let first_trial = out
        .join("trials")
        .join(SweepValue::BabblingSeconds(3.0).label())
        .join("trial-0000.json");
    std::fs::create_dir_all(first_trial.parent().unwrap()).unwrap();
    let dead_claim = insideout_cli::sweep::claims::ClaimInfo {
        pid: dead_pid,
        ..insideout_cli::sweep::claims::ClaimInfo::this_worker()
    };
    let claim_file = insideout_cli::sweep::claims::claim_path(&first_trial);
    std::fs::write(&claim_file, serde_json::to_vec(&dead_claim).unwrap()).unwrap();

    let children: Vec<_> = (0..3)
        .map(|_| {
            std::process::Command::new(env!("CARGO_BIN_EXE_insideout"))
                .args(args)
                .arg(&out)
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    for child in children {
        let output = child.wait_with_output().unwrap();
        assert!(
            output.status.success(),
            "{}",
            String::from_utf8_lossy(&output.stderr)
        );
    }
    let files = find_trial_files(&out).unwrap();
    assert_eq!(files.len(), 6, "{files:?}");
    assert!(first_trial.is_file(), "the dead worker's claimed trial was run");
    let records = run_records(&out);
    assert_eq!(records.len(), 3, "one run record per process: {records:?}");
    let ran: usize = records.iter().map(|r| r.ran).sum();
    assert_eq!(ran, 6, "every trial computed exactly once: {records:?}");
    for r in &records {
        assert_eq!(r.ran + r.skipped + r.taken_elsewhere, 6, "{r:?}");
        assert_eq!(r.failed, 0, "{r:?}");
    }
    let claims_left: Vec<_> = walk(&out)
        .into_iter()
        .filter(|p| p.to_string_lossy().contains(".claim"))
        .collect();
    assert!(claims_left.is_empty(), "{claims_left:?}");
}

/// Exp 3's paired layout (SPEC §9.24): one babbling and one network per set per trial, scored at every frequency.
/// Both values of a trial carry the same networks (same seed, epochs, validation MSE) and different scores; a
/// missing value file is recomputed alone and comes back identical; a shard keeps a trial's values together.
#[test]
fn frequency_trials_share_their_networks_across_frequencies() {
    use insideout_cli::sweep::plan::TrialLayout;
    let mut plan = SweepPlan::published(Experiment::Frequency, 21);
    assert_eq!(plan.settings.layout, TrialLayout::Paired);
    plan.values = vec![SweepValue::FrequencyHz(0.5), SweepValue::FrequencyHz(4.0)];
    plan.trials = 2;
    plan.settings.epochs = 4;
    plan.settings.sets = vec![SensorySet::BioInspired, SensorySet::MotorPosVel];
    let tasks = plan.tasks();
    assert_eq!(tasks.len(), 4);
    for t in &tasks {
        assert_eq!(t.index, t.trial, "a paired trial is sharded as one");
    }
    let dir = tempfile::tempdir().unwrap();
    let first_half = run(&plan, dir.path(), "1/2".parse().unwrap(), None);
    assert_eq!((first_half.ran, first_half.tasks_in_shard), (2, 2));
    let whole = run(&plan, dir.path(), Shard::WHOLE, None);
    assert_eq!((whole.skipped, whole.ran), (2, 2));
    let trials = collect_trials(&[dir.path()]).unwrap();
    assert_eq!(trials.len(), 4);
    for trial in 0..2 {
        let pair: Vec<_> = trials.iter().filter(|t| t.trial == trial).collect();
        assert_eq!(pair.len(), 2);
        assert_eq!(pair[0].trial_seed, pair[1].trial_seed);
        assert_ne!(pair[0].value, pair[1].value);
        for (a, b) in pair[0].networks.iter().zip(&pair[1].networks) {
            assert_eq!((a.set, a.epochs, a.best_epoch), (b.set, b.epochs, b.best_epoch));
            assert_eq!(
                a.best_val_mse.to_bits(),
                b.best_val_mse.to_bits(),
                "the same network"
            );
            assert_ne!(
                a.movements[0].mae_deg, b.movements[0].mae_deg,
                "scored on other movements"
            );
        }
    }
    assert_ne!(
        trials.iter().find(|t| t.trial == 0).unwrap().trial_seed,
        trials.iter().find(|t| t.trial == 1).unwrap().trial_seed
    );
    // A lost value file is recomputed alone, and the same.
    let lost = tasks[3].result_path(dir.path());
    let kept = std::fs::read(&lost).unwrap();
    std::fs::remove_file(&lost).unwrap();
    let again = run(&plan, dir.path(), Shard::WHOLE, None);
    assert_eq!((again.skipped, again.ran), (3, 1));
    let rewritten: insideout_cli::sweep::TrialResult =
        serde_json::from_slice(&std::fs::read(&lost).unwrap()).unwrap();
    let before: insideout_cli::sweep::TrialResult = serde_json::from_slice(&kept).unwrap();
    for (a, b) in rewritten.networks.iter().zip(&before.networks) {
        assert_eq!(a.movements, b.movements);
        assert_eq!(a.best_val_mse.to_bits(), b.best_val_mse.to_bits());
    }
}

/// A small tmpfs mounted for one test (needs root, as in CI); unmounted on drop.
struct SmallDisk {
    dir: tempfile::TempDir,
}

impl SmallDisk {
    fn mount(size: &str) -> Option<SmallDisk> {
        let dir = tempfile::tempdir().unwrap();
        let ok = std::process::Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(dir.path())
            .stderr(std::process::Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        ok.then_some(SmallDisk { dir })
    }

    fn path(&self) -> &Path {
        self.dir.path()
    }

    fn remount(&self, mode: &str) {
        let status = std::process::Command::new("mount")
            .args(["-o", &format!("remount,{mode}")])
            .arg(self.path())
            .status()
            .unwrap();
        assert!(status.success(), "remount {mode}");
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = std::process::Command::new("umount").arg(self.dir.path()).status();
    }
}

fn sweep_on(out: &Path, trials: &str) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_insideout"))
        .args([
            "sweep", "babbling", "--values", "3", "--trials", trials, "--epochs", "20", "--sets", "bio",
            "--jobs", "1", "--seed", "12", "--quiet", "--out",
        ])
        .arg(out)
        .output()
        .unwrap()
}

fn leftovers(dir: &Path) -> Vec<std::path::PathBuf> {
    walk(dir)
        .into_iter()
        .filter(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            insideout_cli::output::is_temporary_file_name(&name) || name.ends_with(".claim")
        })
        .collect()
}

/// A full disk and a read-only output directory during a sweep: a clear error naming the path, no partial or
/// temporary file, and the rerun resumes where it stopped. Needs `mount` (root): elsewhere it says so and passes.
#[test]
fn a_full_or_read_only_disk_fails_cleanly_and_the_rerun_resumes() {
    let Some(disk) = SmallDisk::mount("2m") else {
        println!("note: cannot mount a tmpfs here (not root?): the full-disk test did not run");
        return;
    };
    let out = disk.path().join("sweep");
    let first = sweep_on(&out, "1");
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    assert_eq!(find_trial_files(&out).unwrap().len(), 1);

    // Fill the disk, then ask for two more trials.
    let filler = disk.path().join("filler");
    {
        use std::io::Write;
        let mut f = std::fs::File::create(&filler).unwrap();
        let block = vec![0_u8; 4096];
        while f.write_all(&block).is_ok() {}
        let _ = f.sync_all();
    }
    let full = sweep_on(&out, "3");
    let stderr = String::from_utf8_lossy(&full.stderr);
    assert!(
        !full.status.success(),
        "a sweep that cannot write is no success: {stderr}"
    );
    assert!(
        stderr.contains("No space left on device") && stderr.contains(&out.display().to_string()),
        "the error names the path and the cause: {stderr}"
    );
    assert_eq!(
        find_trial_files(&out).unwrap().len(),
        1,
        "no new (partial) trial file"
    );
    assert!(leftovers(&out).is_empty(), "{:?}", leftovers(&out));

    // Read-only: refused naming the directory; nothing changes.
    std::fs::remove_file(&filler).unwrap();
    disk.remount("ro");
    let read_only = sweep_on(&out, "3");
    let stderr = String::from_utf8_lossy(&read_only.stderr);
    assert!(!read_only.status.success());
    assert!(
        stderr.contains("Read-only file system") && stderr.contains(&out.display().to_string()),
        "{stderr}"
    );
    disk.remount("rw");
    assert_eq!(find_trial_files(&out).unwrap().len(), 1);

    // With room again the same command resumes: the finished trial is kept, the other two are run.
    let resumed = sweep_on(&out, "3");
    let stderr = String::from_utf8_lossy(&resumed.stderr);
    assert!(resumed.status.success(), "{stderr}");
    assert_eq!(find_trial_files(&out).unwrap().len(), 3);
    assert!(leftovers(&out).is_empty(), "{:?}", leftovers(&out));
}

/// `sweep sensors` (beyond the paper): each value's sensor model measures both the babbling and the test movements;
/// the ideal value reproduces an ideal trial; the values parse from their labels.
#[test]
fn sensors_sweep_measures_training_and_test_data_through_each_model() {
    let mut plan = SweepPlan::published(Experiment::Sensors, 31);
    assert_eq!(plan.values.len(), 12);
    assert_eq!(plan.trials, 10);
    plan.values = parse_values(
        Experiment::Sensors,
        "ideal,typical,typical-x0,harsh-x0.5,typical-lp",
    )
    .unwrap();
    assert_eq!(
        plan.values.iter().map(|v| v.label()).collect::<Vec<_>>(),
        [
            "sensors-ideal",
            "sensors-typical",
            "sensors-typical-x0",
            "sensors-harsh-x0.5",
            "sensors-typical-lp1.5ms"
        ]
    );
    assert!(parse_values(Experiment::Sensors, "typical-x-1").is_err());
    assert!(parse_values(Experiment::Sensors, "great").is_err());
    plan.trials = 1;
    plan.settings.epochs = 5;
    plan.settings.sets = vec![SensorySet::BioInspired];
    let dir = tempfile::tempdir().unwrap();
    let outcome = run(&plan, dir.path(), Shard::WHOLE, None);
    assert_eq!(
        (outcome.ran, outcome.failed.len()),
        (5, 0),
        "{:?}",
        outcome.failed
    );
    let trials = collect_trials(&[dir.path()]).unwrap();
    let by = |label: &str| trials.iter().find(|t| t.value_label == label).unwrap();
    // The recipe value trains on the same measured babbling (same trial seed) behind its low-pass.
    assert_eq!(
        by("sensors-typical-lp1.5ms").trial_seed,
        by("sensors-typical").trial_seed
    );
    let mae = |label: &str| by(label).networks[0].movements[0].mae_deg;
    assert_ne!(mae("sensors-typical-lp1.5ms"), mae("sensors-typical"));
    // Each value trains on its own measured babbling and is scored on its own measured movements.
    let (ideal, typical, perfect_but_derived) = (
        mae("sensors-ideal"),
        mae("sensors-typical"),
        mae("sensors-typical-x0"),
    );
    assert_ne!(ideal, typical);
    assert_ne!(typical, perfect_but_derived);
    assert_ne!(
        ideal, perfect_but_derived,
        "x0 still derives the rates by the filter"
    );
    assert_ne!(
        by("sensors-ideal").networks[0].best_val_mse,
        by("sensors-typical").networks[0].best_val_mse
    );
}

/// `sweep closed-loop` (beyond the paper): every network of a trial also controls the four movements on its own
/// estimate, beside true-state feedback, and the report tables the tracking errors.
#[test]
fn closed_loop_sweep_scores_tracking_on_the_estimate_and_reports_it() {
    let mut plan = SweepPlan::published(Experiment::ClosedLoop, 41);
    assert_eq!(
        plan.values,
        host_sim::SensorPreset::ALL
            .map(|sensors| SweepValue::ClosedLoop {
                delay_samples: 1,
                sensors
            })
            .to_vec()
    );
    assert_eq!(plan.trials, 10);
    plan.trials = 1;
    plan.settings.epochs = 20;
    plan.settings.sets = vec![SensorySet::BioInspired, SensorySet::MotorPosVel];
    plan.values = parse_values(Experiment::ClosedLoop, "ideal,typical-delay-1").unwrap();
    let typical = SweepValue::ClosedLoop {
        delay_samples: 1,
        sensors: host_sim::SensorPreset::Typical,
    };
    assert_eq!(plan.values[1], typical);
    assert_eq!(typical.label(), "closed-loop-typical-delay-1");
    let dir = tempfile::tempdir().unwrap();
    let outcome = run(&plan, dir.path(), Shard::WHOLE, None);
    assert_eq!(
        (outcome.ran, outcome.failed.len()),
        (2, 0),
        "{:?}",
        outcome.failed
    );
    let trials = collect_trials(&[dir.path()]).unwrap();
    assert_eq!(trials.len(), 2);
    for trial in &trials {
        let sensors = match trial.value {
            SweepValue::ClosedLoop { sensors, .. } => sensors,
            other => panic!("{other:?}"),
        };
        for network in &trial.networks {
            // The paper's controller on its estimate alone, and with the load cells in two forms where the set has
            // them; then every portable controller on the joint observer (its bandwidth by set and sensors).
            let feedbacks: Vec<&str> = network.closed_loop.iter().map(|c| c.feedback.as_str()).collect();
            let estimate_only = "predictor, model tensions";
            let load_cells = "observer-10hz, measured tensions";
            let with_rates = "predictor, measured-rates tensions";
            let portable = |controller: &str| {
                let feedback = host_sim::LoopFeedback::portable(network.set, sensors, 1);
                format!("{controller} (f32): {}", feedback.recipe_label())
            };
            let portables: Vec<String> = ["fbl", "pd", "sliding-mode"]
                .iter()
                .flat_map(|c| vec![portable(c); 4])
                .collect();
            let paper: Vec<&str> = if network.set == SensorySet::BioInspired {
                [[estimate_only; 4], [load_cells; 4], [with_rates; 4]].concat()
            } else {
                [estimate_only; 4].to_vec()
            };
            let expected: Vec<&str> = paper
                .into_iter()
                .chain(portables.iter().map(String::as_str))
                .collect();
            assert_eq!(feedbacks, expected, "{}", network.set);
            for c in &network.closed_loop {
                // Every controller has its own true-joint-state baseline but the paper's on model tensions (under
                // typical sensors the paper's load-cell forms lose even that run before its scored window).
                if sensors == host_sim::SensorPreset::Ideal || c.feedback == estimate_only {
                    assert_eq!(
                        c.same_controller_rms_deg.is_some(),
                        c.feedback != estimate_only,
                        "{c:?}"
                    );
                }
                if c.feedback.starts_with("pd ") {
                    assert!(c.same_controller_rms_deg.is_some(), "{c:?}");
                }
                let truth = c
                    .true_state_rms_deg
                    .expect("true-state feedback tracks every movement");
                assert!(truth.is_finite() && truth >= 0.0);
                if c.ended_early.is_none() {
                    assert!(c.rms_deg.is_some_and(|r| r.is_finite()), "{c:?}");
                }
            }
            assert_eq!(network.movements.len(), 4, "and the open-loop scores");
        }
        // The same true-state runs for both networks.
        assert_eq!(
            trial.networks[0].closed_loop[0].true_state_rms_deg,
            trial.networks[1].closed_loop[0].true_state_rms_deg
        );
    }
    // The typical trial's networks were trained on noisy babbling behind the recipe low-pass: other networks.
    assert_ne!(
        trials[0].networks[0].best_val_mse,
        trials[1].networks[0].best_val_mse
    );
    let report = tempfile::tempdir().unwrap();
    write_report(&[dir.path()], report.path(), None, None).unwrap();
    let md = std::fs::read_to_string(report.path().join("summary.md")).unwrap();
    assert!(
        md.contains("## Beyond the paper: closed loop on the estimate"),
        "{md}"
    );
    assert!(
        md.contains("| closed-loop-delay-1 | predictor, measured-rates tensions | bio | ")
            && md.contains(
                "| closed-loop-typical-delay-1 | pd (f32): observer-40hz, measured-rates tensions | bio | "
            )
            && md.contains("| closed-loop-delay-1 | predictor, model tensions | motor-pos-vel | "),
        "{md}"
    );
}
