//! The output folder of a run: a folder that holds a previous run is refused unless the
//! caller allows overwriting it, and a folder with `vtu/` or `png/` folders that mefsim did
//! not write is always refused.

use super::error::{OutputFolderError, SimError};
use std::path::Path;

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
    for name in ["summary.json", "probes.csv", "coupling.csv", "tips.csv"] {
        let stale = dir.join(name);
        if stale.exists() {
            std::fs::remove_file(&stale).map_err(|e| SimError::output(&stale, e))?;
        }
    }
    let checkpoints = dir.join("checkpoints");
    if checkpoints.exists() {
        std::fs::remove_dir_all(&checkpoints).map_err(|e| SimError::output(&checkpoints, e))?;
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
