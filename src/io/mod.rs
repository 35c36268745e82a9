//! Input and output: scenario configuration, ParaView files, pictures, tables.
//!
//! * [`config`]: the typed, sectioned scenario (TOML), `--set` overrides, validation with the key,
//!   unit, valid range and file line in every message, and the commented default scenario.
//! * [`vtu`]: VTU/PVD time series for ParaView.
//! * [`png`]: pictures of nodal fields with a colour bar.
//! * [`animation`]: animated GIFs from picture sequences.
//! * [`plot`]: figures on top of [`png`]: tensor glyphs over a colour map, tip trajectories with
//!   a zoomed inset, x–y line plots.
//! * [`atomic_write`]: write-to-temporary-then-rename, so a killed run never leaves a truncated file.

pub mod animation;
pub mod config;
pub mod mechanics_config;
pub mod plot;
pub mod png;
pub mod vtu;

use std::io::Write;
use std::path::Path;

/// Writes `bytes` to `path` atomically: a temporary file in the same directory, fsync, rename.
///
/// # Errors
/// The underlying I/O error.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("file");
    let tmp = dir.join(format!(".{name}.tmp"));
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}
