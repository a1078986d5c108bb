//! Atomic file output: every file the trainer writes appears whole or not at all.
//!
//! A file is written to a temporary file in the same directory (so the rename stays on one file system), flushed
//! to disk (`fsync`), then renamed over the destination. On any error the temporary file is removed, so a failed run
//! leaves no partial file. Errors name the path they concern.

use std::fmt;
use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// An output file or directory could not be written.
#[derive(Debug)]
#[non_exhaustive]
pub enum OutputError {
    /// The output directory could not be created, or is not writable.
    Directory {
        /// The directory.
        path: PathBuf,
        /// The underlying error.
        source: io::Error,
    },
    /// A file could not be written (temporary file, write, fsync or rename).
    Write {
        /// The destination file.
        path: PathBuf,
        /// The underlying error.
        source: io::Error,
    },
    /// The destination has no file name (e.g. `..` or `/`).
    NotAFilePath {
        /// The path given.
        path: PathBuf,
    },
}

impl fmt::Display for OutputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            OutputError::Directory { path, source } => write!(
                f,
                "output directory {} is not writable ({source}); choose another with --out DIR or fix its permissions",
                path.display()
            ),
            OutputError::Write { path, source } => {
                write!(f, "could not write {} ({source}); nothing was left at that path", path.display())
            }
            OutputError::NotAFilePath { path } => write!(f, "{} is not a file path", path.display()),
        }
    }
}

impl std::error::Error for OutputError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            OutputError::Directory { source, .. } | OutputError::Write { source, .. } => Some(source),
            OutputError::NotAFilePath { .. } => None,
        }
    }
}

/// Prefix of every temporary file this module creates (`.<name>.insideout-tmp-<pid>-<n>`).
const TEMP_MARKER: &str = ".insideout-tmp-";

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Whether `name` is one of this module's temporary file names (tests use it to check nothing is left behind).
pub fn is_temporary_file_name(name: &str) -> bool {
    name.contains(TEMP_MARKER)
}

fn temp_path_for(path: &Path) -> Result<PathBuf, OutputError> {
    let name = path.file_name().ok_or_else(|| OutputError::NotAFilePath {
        path: path.to_path_buf(),
    })?;
    let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
    let mut temp_name = format!(
        ".{}{TEMP_MARKER}{}-{n}",
        name.to_string_lossy(),
        std::process::id()
    );
    // Keep the extension last: some writers (the PNG encoder) pick the format from it.
    if let Some(ext) = path.extension() {
        temp_name.push('.');
        temp_name.push_str(&ext.to_string_lossy());
    }
    Ok(path.with_file_name(temp_name))
}

/// The directory that holds `path` (`.` for a bare file name).
fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Writes `bytes` to `path` atomically: a temporary file in the same directory, fsync, rename.
///
/// The parent directory must exist (see [`prepare_output_dir`]). On error no temporary file is left and `path` is
/// untouched (an existing file there keeps its old content).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    write_atomic_with(path, |file| file.write_all(bytes))
}

/// Like [`write_atomic`], but the content is produced by `write` into the open temporary file.
///
/// If `write` fails, the temporary file is removed and the error is returned naming `path`.
pub fn write_atomic_with(
    path: &Path,
    write: impl FnOnce(&mut File) -> io::Result<()>,
) -> Result<(), OutputError> {
    let temp = temp_path_for(path)?;
    let wrap = |source: io::Error| OutputError::Write {
        path: path.to_path_buf(),
        source,
    };
    let result = (|| -> io::Result<()> {
        let mut file = OpenOptions::new().write(true).create_new(true).open(&temp)?;
        write(&mut file)?;
        file.flush()?;
        file.sync_all()?;
        drop(file);
        fs::rename(&temp, path)?;
        // Make the rename itself durable. Not every platform can open a directory; ignore that case.
        if let Ok(dir) = File::open(parent_dir(path)) {
            let _ = dir.sync_all();
        }
        Ok(())
    })();
    if let Err(e) = result {
        let _ = fs::remove_file(&temp);
        return Err(wrap(e));
    }
    Ok(())
}

/// Moves an already written file `from` (e.g. one a library wrote to a temporary path) onto `path` atomically.
///
/// `from` must be in the same directory. On error `from` is removed.
pub fn commit_temporary(from: &Path, path: &Path) -> Result<(), OutputError> {
    let result = File::open(from)
        .and_then(|f| f.sync_all())
        .and_then(|()| fs::rename(from, path));
    if let Err(source) = result {
        let _ = fs::remove_file(from);
        return Err(OutputError::Write {
            path: path.to_path_buf(),
            source,
        });
    }
    Ok(())
}

/// A fresh temporary path next to `path` for a writer that can only write to a path (e.g. a PNG encoder).
/// Hand it to [`commit_temporary`] when the file is complete, or remove it.
pub fn temporary_path_next_to(path: &Path) -> Result<PathBuf, OutputError> {
    temp_path_for(path)
}

/// Creates `dir` (and its parents) if missing and checks that a file can be created in it.
///
/// Call it before any long work, so that an unwritable output directory fails at once, naming the directory.
pub fn prepare_output_dir(dir: &Path) -> Result<(), OutputError> {
    let wrap = |source: io::Error| OutputError::Directory {
        path: dir.to_path_buf(),
        source,
    };
    fs::create_dir_all(dir).map_err(wrap)?;
    if !dir.is_dir() {
        return Err(wrap(io::Error::new(
            io::ErrorKind::AlreadyExists,
            "exists and is not a directory",
        )));
    }
    let probe = temp_path_for(&dir.join("write-check"))?;
    let result = OpenOptions::new().write(true).create_new(true).open(&probe);
    match result {
        Ok(file) => {
            drop(file);
            fs::remove_file(&probe).map_err(wrap)
        }
        Err(e) => Err(wrap(e)),
    }
}

/// The directories [`prepare_new_output_dir`] created, innermost first, so that a failed run can take them away
/// again ([`CreatedDirs::remove_if_empty`]).
#[derive(Debug, Default)]
#[must_use = "a failed run should remove the directories it created"]
pub struct CreatedDirs {
    dirs: Vec<PathBuf>,
}

impl CreatedDirs {
    /// Removes the created directories that are still empty, innermost first (a directory that holds anything,
    /// and every one above it, is kept).
    pub fn remove_if_empty(&self) {
        for dir in &self.dirs {
            if fs::remove_dir(dir).is_err() {
                break;
            }
        }
    }
}

/// As [`prepare_output_dir`], and says which directories it had to create (the missing ancestors of `dir`
/// and `dir` itself), so that a run that fails can leave nothing behind.
pub fn prepare_new_output_dir(dir: &Path) -> Result<CreatedDirs, OutputError> {
    let mut dirs = Vec::new();
    let mut next = Some(dir);
    while let Some(d) = next {
        if d.as_os_str().is_empty() || d.exists() {
            break;
        }
        dirs.push(d.to_path_buf());
        next = d.parent();
    }
    let created = CreatedDirs { dirs };
    if let Err(e) = prepare_output_dir(dir) {
        created.remove_if_empty();
        return Err(e);
    }
    Ok(created)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn leftovers(dir: &Path) -> Vec<String> {
        fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| is_temporary_file_name(n))
            .collect()
    }

    #[test]
    fn write_atomic_writes_the_bytes_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.bin");
        write_atomic(&path, b"hello").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"hello");
        write_atomic(&path, b"second").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"second");
        assert!(leftovers(dir.path()).is_empty());
    }

    #[test]
    fn failed_write_keeps_old_content_and_removes_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("report.json");
        write_atomic(&path, b"old").unwrap();
        let err = write_atomic_with(&path, |f| {
            f.write_all(b"partial")?;
            Err(io::Error::other("simulated failure"))
        })
        .unwrap_err();
        assert!(err.to_string().contains("report.json"), "{err}");
        assert_eq!(fs::read(&path).unwrap(), b"old");
        assert!(leftovers(dir.path()).is_empty());
    }

    #[test]
    fn failed_first_write_leaves_no_file_at_all() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("model.postcard");
        write_atomic_with(&path, |_| Err(io::Error::other("boom"))).unwrap_err();
        assert!(!path.exists());
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn missing_parent_directory_is_an_error_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("no-such-dir").join("x.csv");
        let err = write_atomic(&path, b"x").unwrap_err();
        assert!(matches!(err, OutputError::Write { .. }));
        assert!(err.to_string().contains("x.csv"));
    }

    #[test]
    fn prepare_output_dir_creates_nested_directories() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("a").join("b");
        prepare_output_dir(&out).unwrap();
        assert!(out.is_dir());
        assert_eq!(
            fs::read_dir(&out).unwrap().count(),
            0,
            "the write check must not leave a file"
        );
    }

    #[test]
    fn prepare_output_dir_rejects_a_file_in_the_way() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("occupied");
        fs::write(&file, b"x").unwrap();
        let err = prepare_output_dir(&file).unwrap_err();
        assert!(matches!(err, OutputError::Directory { .. }));
        assert!(err.to_string().contains("occupied"));
        let err = prepare_output_dir(&file.join("sub")).unwrap_err();
        assert!(err.to_string().contains("occupied"));
    }

    #[test]
    fn commit_temporary_moves_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("plot.png");
        let temp = temporary_path_next_to(&path).unwrap();
        fs::write(&temp, b"png").unwrap();
        commit_temporary(&temp, &path).unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"png");
        assert!(!temp.exists());
    }
}
