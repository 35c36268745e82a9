//! The output folder of a run: one writer at a time ([`OutputLock`], an advisory lock on
//! `.mefsim.lock` that names its holder's PID and dies with it), a folder that holds a previous
//! run is refused unless the caller allows overwriting it, and a folder with `vtu/` or `png/`
//! folders that mefsim did not write is always refused.

use super::error::{OutputFolderError, SimError};
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

/// Name of the lock file in an output folder.
pub const LOCK_FILE: &str = ".mefsim.lock";

/// The exclusive right to write into an output folder, held until dropped. The lock is the
/// operating system's advisory file lock, so a killed holder releases it; the lock file is
/// removed when the guard is dropped.
#[derive(Debug)]
pub struct OutputLock {
    file: File,
    path: PathBuf,
}

/// Whether `file` is still the file at `path` (not a removed and re-created one).
#[cfg(unix)]
fn is_same_file(file: &File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (file.metadata(), std::fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn is_same_file(_file: &File, path: &Path) -> bool {
    path.exists()
}

impl OutputLock {
    /// Takes the lock of `dir` (created if missing) and records this process's PID in it.
    ///
    /// # Errors
    /// [`OutputFolderError::Locked`] when another process holds it (naming its PID);
    /// [`SimError::Output`] for I/O failures.
    pub fn acquire(dir: &Path) -> Result<Self, SimError> {
        std::fs::create_dir_all(dir).map_err(|e| SimError::output(dir, e))?;
        let path = dir.join(LOCK_FILE);
        loop {
            let mut file = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .map_err(|e| SimError::output(&path, e))?;
            match file.try_lock() {
                Ok(()) => {}
                Err(std::fs::TryLockError::WouldBlock) => {
                    let mut holder = String::new();
                    let _ = file.read_to_string(&mut holder);
                    return Err(OutputFolderError::Locked {
                        dir: dir.to_path_buf(),
                        holder: holder.trim().to_string(),
                    }
                    .into());
                }
                Err(std::fs::TryLockError::Error(e)) => return Err(SimError::output(&path, e)),
            }
            // The holder before us may have removed the file between our open and our lock:
            // then we hold the lock of a removed file, and must take the new one.
            if !is_same_file(&file, &path) {
                continue;
            }
            let record = |f: &mut File| -> std::io::Result<()> {
                f.set_len(0)?;
                f.rewind()?;
                writeln!(f, "{}", std::process::id())?;
                f.sync_all()
            };
            record(&mut file).map_err(|e| SimError::output(&path, e))?;
            return Ok(Self { file, path });
        }
    }
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        // Removed while still locked, so that no one can lock the old file and believe it
        // current (see `acquire`); the lock goes with the file handle.
        let _ = std::fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}

/// Makes `dir` ready for a run's outputs: refuses a folder holding `vtu/` or `png/` folders that
/// mefsim did not write, and with `refuse_previous_run` one that holds a previous run's outputs;
/// otherwise removes a previous run's `summary.json`, tables and checkpoints (they must not
/// outlive the outputs they describe) and recreates empty `vtu/` and `png/` folders.
///
/// # Errors
/// [`OutputFolderError`] for a foreign or (with `refuse_previous_run`) previous run's
/// folder, [`SimError::Output`] for I/O failures.
pub fn prepare_output_dir(dir: &Path, refuse_previous_run: bool) -> Result<(), SimError> {
    // Only folders that a previous mefsim run wrote are cleaned: never delete a user's own
    // `vtu/` or `png/` folder.
    let ours = dir.join("state.pvd").exists()
        || dir.join("summary.json").exists()
        || dir.join("checkpoints").exists();
    if ours && refuse_previous_run {
        return Err(OutputFolderError::PreviousRun {
            dir: dir.to_path_buf(),
            resumable: dir.join("checkpoints").exists(),
        }
        .into());
    }
    for sub in ["vtu", "png"] {
        if dir.join(sub).exists() && !ours {
            return Err(OutputFolderError::Foreign {
                dir: dir.to_path_buf(),
                sub,
            }
            .into());
        }
    }
    if ours {
        crate::io::remove_interrupted_writes(dir).map_err(|e| SimError::output(dir, e))?;
    }
    // A previous run's summary (and probe table) must not outlive the outputs it describes.
    for name in [
        "summary.json",
        "probes.csv",
        "coupling.csv",
        "tips.csv",
        "maps.csv",
        "cv_histogram.csv",
        "maps.pvd",
        "state_quadratic.pvd",
    ] {
        let stale = dir.join(name);
        if stale.exists() {
            std::fs::remove_file(&stale).map_err(|e| SimError::output(&stale, e))?;
        }
    }
    for sub in ["checkpoints", "maps"] {
        let stale = dir.join(sub);
        if stale.exists() {
            std::fs::remove_dir_all(&stale).map_err(|e| SimError::output(&stale, e))?;
        }
    }
    for sub in ["vtu", "png"] {
        let p = dir.join(sub);
        if p.exists() {
            std::fs::remove_dir_all(&p).map_err(|e| SimError::output(&p, e))?;
        }
        std::fs::create_dir_all(&p).map_err(|e| SimError::output(&p, e))?;
    }
    Ok(())
}
