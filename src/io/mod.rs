//! Input and output: scenario configuration, ParaView files, pictures, tables.
//!
//! * [`config`]: the typed, sectioned scenario (TOML), `--set` overrides, validation with the key,
//!   unit, valid range and file line in every message, and the commented default scenario.
//! * [`vtu`]: VTU/PVD time series for ParaView; [`vtu_read`]: points and point data of a VTU
//!   file (mefsim's, VTK's, ParaView's, meshio's) read back.
//! * [`png`]: pictures of nodal fields with a colour bar.
//! * [`animation`]: animated GIFs from picture sequences.
//! * [`plot`]: figures on top of [`png`]: tensor glyphs over a colour map, tip trajectories with
//!   a zoomed inset, x–y line plots.
//! * [`checkpoint`]: the versioned, checksummed checkpoint container, written atomically.
//! * [`write_atomically`] / [`atomic_write`]: every output file is written to a uniquely named
//!   temporary file and renamed into place, so a killed run never leaves a truncated file;
//!   [`remove_interrupted_writes`] clears what a killed run left.
//! * [`LineLog`]: an append-only text table (CSV) that reaches the disk in whole lines only, so a
//!   killed run leaves no truncated last row, and that a resumed run cuts back to a checkpoint.
//! * [`available_space`]: the bytes a file system has free for the user.

pub mod animation;
pub mod checkpoint;
pub mod config;

pub mod plot;
pub mod png;
pub mod samples;
pub mod text;
pub mod vtu;
pub mod vtu_read;

use std::io::Write;
use std::path::Path;

/// The bytes free for an unprivileged user on the file system of `path` (statvfs: available
/// blocks × fragment size); `None` where it cannot be asked (not a Unix system, or `path`
/// missing).
pub fn available_space(path: &Path) -> Option<u64> {
    #[cfg(unix)]
    {
        let s = rustix::fs::statvfs(path).ok()?;
        Some(s.f_bavail.saturating_mul(s.f_frsize))
    }
    #[cfg(not(unix))]
    {
        let _ = path;
        None
    }
}

/// Writes `path` atomically: `body` writes into a buffered temporary file of a unique name
/// (`.<name>.<random>.tmp`) in the same folder, which is fsynced and renamed over `path`, and
/// the folder is fsynced; the file's permissions are those of a newly created file (the
/// umask's). A process killed at any instant leaves either the old file or the
/// new one, never a mixture; a failure removes the temporary file and leaves `path` as it was.
/// Concurrent writers of the same path each write their own temporary file (the last rename
/// wins).
///
/// # Errors
/// The underlying I/O error.
pub fn write_atomically(
    path: &Path,
    body: impl FnOnce(&mut std::io::BufWriter<&mut std::fs::File>) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "file".into());
    let prefix = format!(".{name}.");
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(".tmp");
    // An output file gets the permissions of any file the user creates (0o666 less the
    // umask), not a temporary file's private 0o600: results are shared with colleagues and
    // read by other accounts on a cluster.
    #[cfg(unix)]
    builder.permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666));
    let mut tmp = builder.tempfile_in(dir)?;
    {
        let mut w = std::io::BufWriter::with_capacity(1 << 20, tmp.as_file_mut());
        body(&mut w)?;
        w.flush()?;
    }
    tmp.as_file().sync_all()?;
    tmp.persist(path).map_err(|e| e.error)?;
    if let Ok(d) = std::fs::File::open(dir) {
        // fsync of the folder makes the rename durable; not all platforms allow it.
        let _ = d.sync_all();
    }
    Ok(())
}

/// Writes `bytes` to `path` atomically ([`write_atomically`]).
///
/// # Errors
/// The underlying I/O error.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_atomically(path, |w| w.write_all(bytes))
}

/// Removes the temporary files of interrupted atomic writes (`.<name>.….tmp`) from `dir`;
/// returns how many. Only the writer of a folder calls it (a concurrent writer's files would
/// go too).
///
/// # Errors
/// The folder cannot be listed (a missing folder is empty).
pub fn remove_interrupted_writes(dir: &Path) -> std::io::Result<usize> {
    let rd = match std::fs::read_dir(dir) {
        Ok(rd) => rd,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(e),
    };
    let mut n = 0;
    for entry in rd.flatten() {
        let name = entry.file_name();
        let name = name.to_string_lossy();
        if name.starts_with('.') && name.ends_with(".tmp") && entry.path().is_file() {
            std::fs::remove_file(entry.path())?;
            n += 1;
        }
    }
    Ok(n)
}

/// Buffer size above which [`LineLog`] writes its complete lines out.
const LINE_LOG_BUFFER: usize = 64 * 1024;

/// An append-only text table written in whole lines: [`Write`] output is buffered and only the
/// part up to the last newline is written out (in one `write_all`), when the buffer exceeds
/// 64 KiB and on [`flush`](Write::flush). A process killed at any instant therefore leaves a file
/// that ends with a complete line, and a write that fails part-way (a full disk) is cut back
/// to the last whole line. [`LineLog::len`] (after a flush) is the byte length a
/// checkpoint records, and [`LineLog::resume`] cuts the file back to it.
#[derive(Debug)]
pub struct LineLog {
    file: std::fs::File,
    buf: Vec<u8>,
    written: u64,
}

impl LineLog {
    /// Creates (truncates) `path`.
    ///
    /// # Errors
    /// The underlying I/O error.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        Ok(Self {
            file: std::fs::File::create(path)?,
            buf: Vec::with_capacity(LINE_LOG_BUFFER),
            written: 0,
        })
    }

    /// Opens `path`, cuts it to its first `len` bytes (a checkpoint's record) and appends from
    /// there.
    ///
    /// # Errors
    /// The underlying I/O error, or [`std::io::ErrorKind::UnexpectedEof`] when the file is
    /// shorter than `len` (it is not the table the checkpoint describes).
    pub fn resume(path: &Path, len: u64) -> std::io::Result<Self> {
        use std::io::Seek;
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)?;
        let have = file.metadata()?.len();
        if have < len {
            return Err(std::io::Error::new(
                std::io::ErrorKind::UnexpectedEof,
                format!(
                    "{} has {have} bytes, the checkpoint recorded {len}",
                    path.display()
                ),
            ));
        }
        file.set_len(len)?;
        file.seek(std::io::SeekFrom::Start(len))?;
        Ok(Self {
            file,
            buf: Vec::with_capacity(LINE_LOG_BUFFER),
            written: len,
        })
    }

    /// Bytes written and buffered.
    pub fn len(&self) -> u64 {
        self.written + self.buf.len() as u64
    }

    /// True when nothing was written.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Writes the first `upto` buffered bytes (whole lines). A failed write (a full disk) may
    /// have put part of them on disk: the file is cut back to the whole lines written before,
    /// so that it never ends mid-line, and the error is returned.
    fn write_out(&mut self, upto: usize) -> std::io::Result<()> {
        use std::io::Seek;
        if upto > 0 {
            if let Err(e) = self.file.write_all(&self.buf[..upto]) {
                // Best effort: the write's error is what the caller must see.
                let _ = self.file.set_len(self.written);
                let _ = self.file.seek(std::io::SeekFrom::Start(self.written));
                return Err(e);
            }
            self.written += upto as u64;
            self.buf.drain(..upto);
        }
        Ok(())
    }
}

impl Write for LineLog {
    fn write(&mut self, data: &[u8]) -> std::io::Result<usize> {
        self.buf.extend_from_slice(data);
        if self.buf.len() > LINE_LOG_BUFFER {
            if let Some(i) = self.buf.iter().rposition(|&b| b == b'\n') {
                self.write_out(i + 1)?;
            }
        }
        Ok(data.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.write_out(self.buf.len())?;
        self.file.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Output files are created like any file of the user (0o666 less the umask), not with
    /// a temporary file's 0o600: the same mode as `File::create` gives in the same folder.
    #[cfg(unix)]
    #[test]
    fn atomic_writes_get_the_umask_permissions() {
        use std::os::unix::fs::PermissionsExt;
        let tmp = tempfile::tempdir().unwrap();
        let plain = tmp.path().join("plain");
        std::fs::File::create(&plain).unwrap();
        let atomic = tmp.path().join("atomic");
        atomic_write(&atomic, b"x").unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&atomic), mode(&plain));
        assert_eq!(mode(&atomic) & 0o600, 0o600);
    }

    /// Goal: atomic writes of one path from several threads at once never fail and never
    /// leave a mixture or a temporary file (each writer has its own temporary name); the
    /// clean-up removes the temporary files a killed writer leaves.
    #[test]
    fn concurrent_atomic_writes_of_one_path_all_succeed() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("sweep.csv");
        std::thread::scope(|s| {
            for k in 0..4u8 {
                let p = &p;
                s.spawn(move || {
                    for _ in 0..50 {
                        atomic_write(p, &vec![b'a' + k; 10_000]).unwrap();
                    }
                });
            }
        });
        let text = std::fs::read(&p).unwrap();
        assert_eq!(text.len(), 10_000);
        assert!(text.iter().all(|&b| b == text[0]), "one writer's content");
        let names: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().flatten().collect();
        assert_eq!(names.len(), 1, "no temporary file left");
        std::fs::write(tmp.path().join(".sweep.csv.x1y2.tmp"), b"half").unwrap();
        assert_eq!(remove_interrupted_writes(tmp.path()).unwrap(), 1);
        assert_eq!(
            remove_interrupted_writes(&tmp.path().join("none")).unwrap(),
            0
        );
    }

    /// Goal: a LineLog never puts a partial line on disk before a flush, and a resume cuts the
    /// table back to a recorded length and appends after it.
    #[test]
    fn line_log_writes_whole_lines_and_resumes() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("t.csv");
        let mut log = LineLog::create(&p).unwrap();
        let row = "0.125,1.5,2.25\n";
        let mut checkpoint = 0;
        for i in 0..20_000 {
            // A row in two pieces, as writeln! with format arguments produces.
            log.write_all(&row.as_bytes()[..5]).unwrap();
            let on_disk = std::fs::read(&p).unwrap();
            assert!(
                on_disk.is_empty() || on_disk.ends_with(b"\n"),
                "partial line at row {i}"
            );
            log.write_all(&row.as_bytes()[5..]).unwrap();
            if i == 9_999 {
                log.flush().unwrap();
                checkpoint = log.len();
            }
        }
        log.flush().unwrap();
        assert_eq!(std::fs::read(&p).unwrap().len(), 20_000 * row.len());
        drop(log);
        let mut again = LineLog::resume(&p, checkpoint).unwrap();
        writeln!(again, "end").unwrap();
        again.flush().unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert_eq!(text.len(), 10_000 * row.len() + 4);
        assert!(text.ends_with(",2.25\nend\n"));
        assert!(LineLog::resume(&p, 10_000_000).is_err());
    }
}
