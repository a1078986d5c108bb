//! Run records: one JSON file per `insideout sweep` invocation under `<dir>/runs/`, so the report can cite the exact
//! command, its counts and its wall time.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::output::{prepare_output_dir, write_atomic};
use crate::sweep::plan::{Shard, SweepError, SweepPlan};
use crate::sweep::run::SweepOutcome;

/// The record of one `insideout sweep` invocation, written to `<dir>/runs/…json` so the report can cite the exact
/// command and its wall time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// The command line, as typed.
    pub command: String,
    /// The plan.
    pub plan: SweepPlan,
    /// The shard.
    pub shard: Shard,
    /// Trials run in parallel.
    pub jobs: usize,
    /// Trials skipped as finished.
    pub skipped: usize,
    /// Trials run.
    pub ran: usize,
    /// Trials failed.
    pub failed: usize,
    /// Trials left for a rerun because the run stopped early (`--time-limit`); 0 in records from before it.
    #[serde(default)]
    pub not_started: usize,
    /// Trials another worker on the same directory claimed or finished first; 0 in records from before claims.
    #[serde(default)]
    pub taken_elsewhere: usize,
    /// Whether an interrupt (Ctrl-C, SIGTERM) stopped the run early; false in records from before it.
    #[serde(default)]
    pub interrupted: bool,
    /// Whether the run had not returned when this record was written: a run killed outright leaves it true, with
    /// the counts and wall time as of its last finished trial.
    #[serde(default)]
    pub in_progress: bool,
    /// Wall time (s).
    pub seconds: f64,
    /// CPU time the process spent (user + system, all threads, s) over the same span: what the trials cost whatever
    /// else the machine ran; `None` where the platform does not say (and in records from before it).
    #[serde(default)]
    pub cpu_seconds: Option<f64>,
}

impl RunRecord {
    /// The record of a run so far (or, once it has returned, of the whole run).
    pub fn new(command: String, plan: &SweepPlan, shard: Shard, jobs: usize, outcome: &SweepOutcome) -> Self {
        RunRecord {
            command,
            plan: plan.clone(),
            shard,
            jobs,
            skipped: outcome.skipped,
            ran: outcome.ran,
            failed: outcome.failed.len(),
            not_started: outcome.not_started,
            taken_elsewhere: outcome.taken_elsewhere,
            interrupted: outcome.cancelled,
            in_progress: false,
            seconds: outcome.seconds,
            cpu_seconds: None,
        }
    }
}

/// CPU time this process has spent so far (user + system, all its threads), s: from `/proc/self/stat` (fields 14
/// and 15, in the kernel's fixed 100 ticks a second); `None` off Linux.
pub fn process_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The command name (field 2) is parenthesised and may hold spaces: count fields after its closing parenthesis.
    let after = stat.get(stat.rfind(')')? + 1..)?;
    let mut fields = after.split_whitespace().skip(11);
    let user: f64 = fields.next()?.parse().ok()?;
    let system: f64 = fields.next()?.parse().ok()?;
    Some((user + system) / 100.0)
}

/// The file under `<dir>/runs/` that holds one invocation's [`RunRecord`]. It is rewritten (atomically) as the run
/// goes, so a run killed outright still leaves its command and wall time up to its last finished trial.
#[derive(Debug, Clone)]
pub struct RunRecordFile {
    path: PathBuf,
}

impl RunRecordFile {
    /// Creates `dir/runs/` and names this invocation's file after the current time, the host, the process and the
    /// shard (so that workers started together on one directory keep a record each).
    pub fn create(dir: &Path, shard: Shard) -> Result<Self, SweepError> {
        let runs = dir.join("runs");
        prepare_output_dir(&runs).map_err(SweepError::Output)?;
        let stamp = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_millis())
            .unwrap_or(0);
        Ok(RunRecordFile {
            path: runs.join(format!(
                "run-{stamp}-{}-{}-shard-{}-of-{}.json",
                super::super::claims::host_name().replace(['/', '\\', '.'], "_"),
                std::process::id(),
                shard.index,
                shard.count
            )),
        })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes `record`, replacing the previous version whole.
    pub fn write(&self, record: &RunRecord) -> Result<(), SweepError> {
        let json = serde_json::to_vec_pretty(record).map_err(|e| SweepError::BadResultFile {
            path: self.path.clone(),
            detail: e.to_string(),
        })?;
        write_atomic(&self.path, &json).map_err(SweepError::Output)
    }
}

/// Writes the record of a finished sweep invocation under `dir/runs/`.
pub fn write_run_record(
    dir: &Path,
    command: String,
    plan: &SweepPlan,
    shard: Shard,
    jobs: usize,
    outcome: &SweepOutcome,
) -> Result<PathBuf, SweepError> {
    let file = RunRecordFile::create(dir, shard)?;
    file.write(&RunRecord::new(command, plan, shard, jobs, outcome))?;
    Ok(file.path)
}

/// Every run record under `dir/runs/`, in file-name order (unreadable ones and temporary files skipped).
pub fn read_run_records(dir: &Path) -> Vec<RunRecord> {
    let Ok(entries) = std::fs::read_dir(dir.join("runs")) else {
        return Vec::new();
    };
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| !crate::output::is_temporary_file_name(&n.to_string_lossy()))
        })
        .collect();
    paths.sort();
    paths
        .into_iter()
        .filter_map(|p| {
            std::fs::read_to_string(p)
                .ok()
                .and_then(|t| serde_json::from_str(&t).ok())
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(target_os = "linux")]
    #[test]
    fn process_cpu_time_grows_with_work() {
        let before = process_cpu_seconds().expect("Linux has /proc/self/stat");
        let started = std::time::Instant::now();
        let mut x = 1.0f64;
        while started.elapsed().as_secs_f64() < 0.3 {
            x = std::hint::black_box(x * 1.000_000_1 + 1e-9);
        }
        let after = process_cpu_seconds().unwrap();
        // Ticks are 10 ms; 0.3 s of spinning is at least 0.1 s of CPU even on a loaded machine.
        assert!(after - before >= 0.1, "{before} → {after} ({x})");
        assert!(before >= 0.0);
    }
}
