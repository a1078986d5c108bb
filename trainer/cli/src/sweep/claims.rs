//! Per-trial claim files, so that several workers (processes on one machine, or jobs on a shared file system) can
//! run one sweep directory together without shard indices: a worker runs a trial only after creating its claim
//! `trial-NNNN.json.claim` beside the result file with `O_CREAT | O_EXCL` (atomic, also on NFS v3+), and removes
//! the claim when the trial is written or has failed.
//!
//! A claim left by a worker that died is stale and taken over: on the same host when its process no longer exists,
//! from another host once it is older than [`STALE_AFTER_OTHER_HOST`] (no trial of the paper's experiments takes
//! an hour). Taking over renames the stale claim to a name only this worker uses before creating a fresh one, so two
//! workers that both find it stale cannot both win.

use std::fs::OpenOptions;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

use serde::{Deserialize, Serialize};

use super::error::SweepError;

/// Age after which a claim by a worker on another host is taken to be abandoned.
pub const STALE_AFTER_OTHER_HOST: Duration = Duration::from_secs(6 * 3600);

/// What a claim file holds: who claimed the trial, and when.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClaimInfo {
    /// Host name of the worker (`/proc/sys/kernel/hostname`, or `HOSTNAME`).
    pub host: String,
    /// Process id of the worker.
    pub pid: u32,
    /// When the claim was made (s since the Unix epoch).
    pub claimed_unix_s: u64,
}

impl ClaimInfo {
    /// This process, now.
    pub fn this_worker() -> ClaimInfo {
        ClaimInfo {
            host: host_name(),
            pid: std::process::id(),
            claimed_unix_s: SystemTime::now()
                .duration_since(SystemTime::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs()),
        }
    }
}

/// The machine's host name, for claims and run-record file names.
pub fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "localhost".to_string())
}

/// A held claim; dropping it removes the claim file.
#[derive(Debug)]
pub struct Claim {
    path: PathBuf,
}

impl Claim {
    /// The claim file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for Claim {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// The claim file of the trial whose result goes to `result_path`.
pub fn claim_path(result_path: &Path) -> PathBuf {
    let mut name = result_path
        .file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_default();
    name.push(".claim");
    result_path.with_file_name(name)
}

/// Whether a process with this id runs on this machine.
fn process_alive(pid: u32) -> bool {
    Path::new("/proc").is_dir() && Path::new(&format!("/proc/{pid}")).exists()
}

/// Whether the claim at `path` (holding `info`, if readable) belongs to a dead worker.
fn is_stale(path: &Path, info: Option<&ClaimInfo>) -> bool {
    let age = std::fs::metadata(path)
        .and_then(|m| m.modified())
        .ok()
        .and_then(|t| SystemTime::now().duration_since(t).ok())
        .unwrap_or_default();
    match info {
        Some(info) if info.host == host_name() => info.pid != std::process::id() && !process_alive(info.pid),
        Some(_) => age > STALE_AFTER_OTHER_HOST,
        // Unreadable or half-written (its writer died between create and write): stale once it is not brand new.
        None => age > Duration::from_secs(60),
    }
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> SweepError + '_ {
    move |source| SweepError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Tries to claim the trial whose result goes to `result_path` (its directory must exist). `Ok(None)`: another
/// live worker holds it. A stale claim is taken over.
pub fn try_claim(result_path: &Path) -> Result<Option<Claim>, SweepError> {
    let path = claim_path(result_path);
    let me = ClaimInfo::this_worker();
    let body = serde_json::to_vec(&me).map_err(|e| SweepError::BadResultFile {
        path: path.clone(),
        detail: e.to_string(),
    })?;
    for _ in 0..2 {
        match OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(mut file) => {
                let claim = Claim { path: path.clone() };
                file.write_all(&body).map_err(io_error(&path))?;
                return Ok(Some(claim));
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                let info: Option<ClaimInfo> = std::fs::read(&path)
                    .ok()
                    .and_then(|bytes| serde_json::from_slice(&bytes).ok());
                if !is_stale(&path, info.as_ref()) {
                    return Ok(None);
                }
                // Move the stale claim out of the way under a name only this worker uses; whoever loses the race
                // finds the file gone (or a fresh claim) and tries again or gives up.
                let aside = path.with_extension(format!("claim.stale-{}-{}", me.host, me.pid));
                match std::fs::rename(&path, &aside) {
                    Ok(()) => {
                        let _ = std::fs::remove_file(&aside);
                    }
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                    Err(e) => return Err(io_error(&path)(e)),
                }
            }
            Err(e) => return Err(io_error(&path)(e)),
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("insideout-claims-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn a_claim_is_exclusive_and_released_on_drop() {
        let dir = scratch("exclusive");
        let result = dir.join("trial-0001.json");
        let claim = try_claim(&result).unwrap().expect("the first claim wins");
        assert_eq!(claim.path(), dir.join("trial-0001.json.claim"));
        let info: ClaimInfo = serde_json::from_slice(&std::fs::read(claim.path()).unwrap()).unwrap();
        assert_eq!(info.pid, std::process::id());
        // This process is alive, so its own claim is not stale: a second claim (another worker thread) loses.
        assert!(try_claim(&result).unwrap().is_none());
        drop(claim);
        assert!(!claim_path(&result).exists());
        assert!(try_claim(&result).unwrap().is_some());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_claim_of_a_dead_process_is_taken_over_and_a_live_other_hosts_is_not() {
        let dir = scratch("stale");
        let result = dir.join("trial-0002.json");
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead_pid = child.id();
        child.wait().unwrap();
        let dead = ClaimInfo {
            pid: dead_pid,
            ..ClaimInfo::this_worker()
        };
        std::fs::write(claim_path(&result), serde_json::to_vec(&dead).unwrap()).unwrap();
        let claim = try_claim(&result)
            .unwrap()
            .expect("a dead worker's claim is taken over");
        let info: ClaimInfo = serde_json::from_slice(&std::fs::read(claim.path()).unwrap()).unwrap();
        assert_eq!(info.pid, std::process::id());
        drop(claim);
        let elsewhere = ClaimInfo {
            host: "another-host.invalid".into(),
            pid: dead_pid,
            ..ClaimInfo::this_worker()
        };
        std::fs::write(claim_path(&result), serde_json::to_vec(&elsewhere).unwrap()).unwrap();
        assert!(
            try_claim(&result).unwrap().is_none(),
            "a fresh claim from another host stands"
        );
        let leftovers: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(leftovers.len(), 1, "{leftovers:?}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
