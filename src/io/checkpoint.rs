//! Checkpoint files: a versioned, checksummed binary container written atomically.
//!
//! Owns the file format and its safety, not what goes in it (the run loop encodes its own state
//! with [`Encoder`] and reads it back with [`Decoder`]). A checkpoint file is
//!
//! ```text
//! magic "MEFSIMCK" | format u32 | fingerprint u64 | step u64 | payload length u64 | payload | CRC-32 u32
//! ```
//!
//! all little-endian; the CRC-32 covers every byte before it. `fingerprint` identifies the
//! scenario the state belongs to (a resume with another scenario is refused), `step` the time
//! step after which the state was taken. Floats are stored as their IEEE-754 bits, so a restored
//! state is bitwise the saved one.
//!
//! Writing ([`write_checkpoint`]) goes through [`super::write_atomically`] (a uniquely named
//! `.ckpt_<step>.bin.….tmp`, fsynced, renamed to `ckpt_<step>.bin`, the folder fsynced): a
//! process killed at any instant leaves either the old set of checkpoints or the old set plus
//! the new one, never a half-written `.bin`. Reading
//! ([`newest_valid_checkpoint`]) tries the files from the newest step down and skips (and
//! reports) any that is truncated, corrupt, of another format or of another scenario.

use std::io::Write;
use std::path::{Path, PathBuf};

/// File magic.
pub const MAGIC: &[u8; 8] = b"MEFSIMCK";
/// Format version; bump when the payload layout changes.
pub const FORMAT_VERSION: u32 = 3;
const HEADER_LEN: usize = 8 + 4 + 8 + 8 + 8;

/// Why a checkpoint cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CheckpointError {
    /// I/O.
    #[error("{0}")]
    Io(String),
    /// Shorter than its header says, or than a field being read.
    #[error("truncated ({0})")]
    Truncated(String),
    /// Not a checkpoint file.
    #[error("not a mefsim checkpoint (bad magic)")]
    BadMagic,
    /// Written by a format this build does not read.
    #[error("format version {found}, this mefsim reads version {expected} (written by another mefsim version: its state cannot be read)")]
    Version {
        /// version in the file
        found: u32,
        /// version of this build
        expected: u32,
    },
    /// CRC mismatch.
    #[error(
        "checksum mismatch (stored {stored:08x}, computed {computed:08x}): the file is corrupt"
    )]
    Checksum {
        /// stored CRC
        stored: u32,
        /// computed CRC
        computed: u32,
    },
    /// Another scenario's state.
    #[error(
        "it belongs to another scenario (fingerprint {found:016x}, this scenario {expected:016x}): \
         the scenario, a --set override or the mesh changed since the checkpoint was written"
    )]
    Fingerprint {
        /// fingerprint in the file
        found: u64,
        /// fingerprint of the scenario being resumed
        expected: u64,
    },
    /// The payload does not match what the reader expects.
    #[error("payload: {0}")]
    Payload(String),
}

/// Appends little-endian fields to a byte buffer.
#[derive(Debug, Default)]
pub struct Encoder {
    buf: Vec<u8>,
}

impl Encoder {
    /// An empty payload.
    pub fn new() -> Self {
        Self::default()
    }
    /// A section marker (checked by [`Decoder::tag`]).
    pub fn tag(&mut self, name: &str) {
        self.str(name);
    }
    /// A u64.
    pub fn u64(&mut self, x: u64) {
        self.buf.extend_from_slice(&x.to_le_bytes());
    }
    /// An f64 (its bits).
    pub fn f64(&mut self, x: f64) {
        self.u64(x.to_bits());
    }
    /// A bool.
    pub fn bool(&mut self, x: bool) {
        self.buf.push(u8::from(x));
    }
    /// A length-prefixed UTF-8 string.
    pub fn str(&mut self, s: &str) {
        self.u64(s.len() as u64);
        self.buf.extend_from_slice(s.as_bytes());
    }
    /// A length-prefixed f64 slice.
    pub fn f64s(&mut self, x: &[f64]) {
        self.u64(x.len() as u64);
        self.buf.reserve(8 * x.len());
        for v in x {
            self.f64(*v);
        }
    }
    /// A length-prefixed slice of points.
    pub fn points(&mut self, x: &[[f64; 2]]) {
        self.u64(x.len() as u64);
        for p in x {
            self.f64(p[0]);
            self.f64(p[1]);
        }
    }
    /// A named, length-prefixed section written by `body`: a reader checks the name and that
    /// the section is read to its end ([`Decoder::section`]).
    pub fn section(&mut self, name: &str, body: impl FnOnce(&mut Encoder)) {
        let mut inner = Encoder::new();
        body(&mut inner);
        self.tag(name);
        self.u64(inner.buf.len() as u64);
        self.buf.extend_from_slice(&inner.buf);
    }
    /// As [`Self::section`] for a body that can fail.
    ///
    /// # Errors
    /// The body's error (nothing is written then).
    pub fn try_section<E>(
        &mut self,
        name: &str,
        body: impl FnOnce(&mut Encoder) -> Result<(), E>,
    ) -> Result<(), E> {
        let mut inner = Encoder::new();
        body(&mut inner)?;
        self.tag(name);
        self.u64(inner.buf.len() as u64);
        self.buf.extend_from_slice(&inner.buf);
        Ok(())
    }
    /// The encoded bytes.
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }
}

/// Reads what an [`Encoder`] wrote, in the same order.
#[derive(Debug)]
pub struct Decoder<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Decoder<'a> {
    /// Reads `buf` from the start.
    pub fn new(buf: &'a [u8]) -> Self {
        Self { buf, pos: 0 }
    }
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], CheckpointError> {
        if self.buf.len() - self.pos < n {
            return Err(CheckpointError::Truncated(format!(
                "{what}: {n} bytes needed at offset {}",
                self.pos
            )));
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    /// Checks a section marker.
    ///
    /// # Errors
    /// [`CheckpointError::Payload`] when the next field is not the marker `name`.
    pub fn tag(&mut self, name: &str) -> Result<(), CheckpointError> {
        let found = self.str()?;
        if found == name {
            Ok(())
        } else {
            Err(CheckpointError::Payload(format!(
                "expected section `{name}`, found `{found}`"
            )))
        }
    }
    /// A u64.
    ///
    /// # Errors
    /// [`CheckpointError::Truncated`].
    pub fn u64(&mut self) -> Result<u64, CheckpointError> {
        let b = self.take(8, "u64")?;
        Ok(u64::from_le_bytes(b.try_into().expect("8 bytes")))
    }
    /// An f64.
    ///
    /// # Errors
    /// [`CheckpointError::Truncated`].
    pub fn f64(&mut self) -> Result<f64, CheckpointError> {
        self.u64().map(f64::from_bits)
    }
    /// A bool.
    ///
    /// # Errors
    /// [`CheckpointError::Truncated`], or a byte other than 0/1.
    pub fn bool(&mut self) -> Result<bool, CheckpointError> {
        match self.take(1, "bool")?[0] {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(CheckpointError::Payload(format!("bool byte {b}"))),
        }
    }
    fn len(&mut self, elem: usize, what: &str) -> Result<usize, CheckpointError> {
        let n = self.u64()?;
        let left = (self.buf.len() - self.pos) as u64;
        if n.saturating_mul(elem as u64) > left {
            return Err(CheckpointError::Truncated(format!(
                "{what} of length {n} with {left} bytes left"
            )));
        }
        Ok(n as usize)
    }
    /// A string.
    ///
    /// # Errors
    /// [`CheckpointError::Truncated`], invalid UTF-8.
    pub fn str(&mut self) -> Result<String, CheckpointError> {
        let n = self.len(1, "string")?;
        let b = self.take(n, "string")?;
        String::from_utf8(b.to_vec()).map_err(|e| CheckpointError::Payload(e.to_string()))
    }
    /// An f64 slice of any length.
    ///
    /// # Errors
    /// [`CheckpointError::Truncated`].
    pub fn f64s(&mut self) -> Result<Vec<f64>, CheckpointError> {
        let n = self.len(8, "f64 array")?;
        (0..n).map(|_| self.f64()).collect()
    }
    /// An f64 slice of length `n` (`what` names it in the error).
    ///
    /// # Errors
    /// [`CheckpointError::Payload`] for another length.
    pub fn f64s_len(&mut self, n: usize, what: &str) -> Result<Vec<f64>, CheckpointError> {
        let v = self.f64s()?;
        if v.len() == n {
            Ok(v)
        } else {
            Err(CheckpointError::Payload(format!(
                "{what} has {} entries, the run has {n}",
                v.len()
            )))
        }
    }
    /// Points.
    ///
    /// # Errors
    /// [`CheckpointError::Truncated`].
    pub fn points(&mut self) -> Result<Vec<[f64; 2]>, CheckpointError> {
        let n = self.len(16, "point array")?;
        (0..n).map(|_| Ok([self.f64()?, self.f64()?])).collect()
    }
    /// The section `name` that [`Encoder::section`] wrote next, as a decoder of its own; the
    /// caller reads it to its end and calls [`Decoder::finish`] on it.
    ///
    /// # Errors
    /// [`CheckpointError::Payload`] for another section, [`CheckpointError::Truncated`].
    pub fn section(&mut self, name: &str) -> Result<Decoder<'a>, CheckpointError> {
        self.tag(name)?;
        let n = self.len(1, "section")?;
        let body = self.take(n, name)?;
        Ok(Decoder::new(body))
    }
    /// Checks that everything was read.
    ///
    /// # Errors
    /// [`CheckpointError::Payload`] for trailing bytes.
    pub fn finish(&self) -> Result<(), CheckpointError> {
        if self.pos == self.buf.len() {
            Ok(())
        } else {
            Err(CheckpointError::Payload(format!(
                "{} unread bytes at the end",
                self.buf.len() - self.pos
            )))
        }
    }
}

/// 64-bit FNV-1a hash (scenario fingerprints).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// File name of the checkpoint after `step`.
pub fn checkpoint_name(step: u64) -> String {
    format!("ckpt_{step:012}.bin")
}

fn parse_step(name: &str) -> Option<u64> {
    name.strip_prefix("ckpt_")?
        .strip_suffix(".bin")?
        .parse()
        .ok()
}

/// The whole file for `payload`.
pub fn encode_file(fingerprint: u64, step: u64, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER_LEN + payload.len() + 4);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&fingerprint.to_le_bytes());
    out.extend_from_slice(&step.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(payload);
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

/// A checkpoint that passed every check.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckpointFile {
    /// Where it is.
    pub path: PathBuf,
    /// The step after which it was taken.
    pub step: u64,
    /// The payload.
    pub payload: Vec<u8>,
}

/// Checks a whole file's bytes and returns (step, payload).
///
/// # Errors
/// Every [`CheckpointError`] but `Io`.
pub fn decode_file(bytes: &[u8], fingerprint: u64) -> Result<(u64, Vec<u8>), CheckpointError> {
    if bytes.len() < HEADER_LEN + 4 {
        if bytes.len() >= 8 && &bytes[..8] != MAGIC {
            return Err(CheckpointError::BadMagic);
        }
        return Err(CheckpointError::Truncated(format!(
            "{} bytes, shorter than the header",
            bytes.len()
        )));
    }
    if &bytes[..8] != MAGIC {
        return Err(CheckpointError::BadMagic);
    }
    let u32_at = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().expect("4 bytes"));
    let u64_at = |i: usize| u64::from_le_bytes(bytes[i..i + 8].try_into().expect("8 bytes"));
    let version = u32_at(8);
    if version != FORMAT_VERSION {
        return Err(CheckpointError::Version {
            found: version,
            expected: FORMAT_VERSION,
        });
    }
    let (found, step, len) = (u64_at(12), u64_at(20), u64_at(28));
    let total = (HEADER_LEN as u64).saturating_add(len).saturating_add(4);
    if (bytes.len() as u64) != total {
        return Err(CheckpointError::Truncated(format!(
            "{} bytes, the header announces {total}",
            bytes.len()
        )));
    }
    let body = bytes.len() - 4;
    let (stored, computed) = (u32_at(body), crc32fast::hash(&bytes[..body]));
    if stored != computed {
        return Err(CheckpointError::Checksum { stored, computed });
    }
    if found != fingerprint {
        return Err(CheckpointError::Fingerprint {
            found,
            expected: fingerprint,
        });
    }
    Ok((step, bytes[HEADER_LEN..body].to_vec()))
}

/// Test hook for fault injection: with `MEFSIM_FAULT_STALL_IN_CHECKPOINT=N` the process stops
/// half-way through writing its N-th checkpoint (counted from 1 in this process): half the
/// bytes are in the temporary file, `.<file>.stalled` is created next to it, and the process
/// sleeps (for a test to SIGKILL it there) and then aborts, before the rename.
fn fault_stall_in_checkpoint() -> Option<u64> {
    std::env::var("MEFSIM_FAULT_STALL_IN_CHECKPOINT")
        .ok()?
        .parse()
        .ok()
}

static WRITTEN: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// Writes the checkpoint after `step` into `dir` atomically and deletes all but the newest
/// `keep` (≥ 1) checkpoints.
///
/// # Errors
/// I/O errors.
pub fn write_checkpoint(
    dir: &Path,
    fingerprint: u64,
    step: u64,
    payload: &[u8],
    keep: usize,
) -> std::io::Result<PathBuf> {
    std::fs::create_dir_all(dir)?;
    let bytes = encode_file(fingerprint, step, payload);
    let name = checkpoint_name(step);
    let path = dir.join(&name);
    let count = WRITTEN.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
    super::write_atomically(&path, |w| {
        if fault_stall_in_checkpoint() == Some(count) {
            w.write_all(&bytes[..bytes.len() / 2])?;
            w.flush()?;
            std::fs::write(dir.join(format!(".{name}.stalled")), b"")?;
            std::thread::sleep(std::time::Duration::from_secs(60));
            std::process::abort();
        }
        w.write_all(&bytes)
    })?;
    let mut steps = list_steps(dir)?;
    steps.sort_unstable();
    let n = steps.len();
    for s in steps.into_iter().take(n.saturating_sub(keep.max(1))) {
        std::fs::remove_file(dir.join(checkpoint_name(s)))?;
    }
    Ok(path)
}

/// Steps of the `ckpt_*.bin` files in `dir` (any order; empty if `dir` does not exist).
///
/// # Errors
/// I/O errors other than a missing folder.
pub fn list_steps(dir: &Path) -> std::io::Result<Vec<u64>> {
    let rd = match std::fs::read_dir(dir) {
        Ok(rd) => rd,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(vec![]),
        Err(e) => return Err(e),
    };
    let mut steps = Vec::new();
    for entry in rd {
        let entry = entry?;
        if let Some(s) = entry.file_name().to_str().and_then(parse_step) {
            steps.push(s);
        }
    }
    Ok(steps)
}

/// Checkpoints that failed a check, with the reason.
pub type Skipped = Vec<(PathBuf, CheckpointError)>;

/// The newest checkpoint in `dir` that passes every check, and the reasons the newer ones
/// were skipped. Temporary files of interrupted writes are removed.
///
/// # Errors
/// [`CheckpointError::Io`] when `dir` cannot be listed.
pub fn newest_valid_checkpoint(
    dir: &Path,
    fingerprint: u64,
) -> Result<(Option<CheckpointFile>, Skipped), CheckpointError> {
    let io = |e: std::io::Error| CheckpointError::Io(format!("{}: {e}", dir.display()));
    if let Ok(rd) = std::fs::read_dir(dir) {
        for entry in rd.flatten() {
            let name = entry.file_name();
            let name = name.to_string_lossy();
            if name.starts_with(".ckpt_") && name.ends_with(".tmp") {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
    let mut steps = list_steps(dir).map_err(io)?;
    steps.sort_unstable_by(|a, b| b.cmp(a));
    let mut skipped = Vec::new();
    for s in steps {
        let path = dir.join(checkpoint_name(s));
        let checked = std::fs::read(&path)
            .map_err(|e| CheckpointError::Io(e.to_string()))
            .and_then(|b| decode_file(&b, fingerprint));
        match checked {
            Ok((step, payload)) if step == s => {
                return Ok((
                    Some(CheckpointFile {
                        path,
                        step,
                        payload,
                    }),
                    skipped,
                ));
            }
            Ok((step, _)) => skipped.push((
                path,
                CheckpointError::Payload(format!("the header says step {step}")),
            )),
            Err(e) => skipped.push((path, e)),
        }
    }
    Ok((None, skipped))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn payload() -> Vec<u8> {
        let mut e = Encoder::new();
        e.tag("state");
        e.u64(42);
        e.f64s(&[1.0, -0.0, f64::NAN, f64::INFINITY, 1e-310]);
        e.points(&[[1.0, 2.0]]);
        e.bool(true);
        e.str("vtu/state_00000001.vtu");
        e.into_bytes()
    }

    /// Goal: what is encoded is decoded bitwise (NaN payload, −0, subnormals included), in order,
    /// and every field is accounted for.
    #[test]
    fn encoder_and_decoder_round_trip_bitwise() {
        let p = payload();
        let mut d = Decoder::new(&p);
        d.tag("state").unwrap();
        assert_eq!(d.u64().unwrap(), 42);
        let v = d.f64s().unwrap();
        let bits: Vec<u64> = v.iter().map(|x| x.to_bits()).collect();
        let want: Vec<u64> = [1.0, -0.0, f64::NAN, f64::INFINITY, 1e-310]
            .iter()
            .map(|x: &f64| x.to_bits())
            .collect();
        assert_eq!(bits, want);
        assert_eq!(d.points().unwrap(), vec![[1.0, 2.0]]);
        assert!(d.bool().unwrap());
        assert_eq!(d.str().unwrap(), "vtu/state_00000001.vtu");
        d.finish().unwrap();
        // Wrong section, short read.
        let mut d = Decoder::new(&p);
        assert!(matches!(
            d.tag("mechanics"),
            Err(CheckpointError::Payload(_))
        ));
        let mut d = Decoder::new(&p[..20]);
        d.tag("state").unwrap();
        assert!(matches!(d.f64s(), Err(CheckpointError::Truncated(_))));
    }

    /// Goal: every corruption of a file is detected: truncation at any length, any flipped byte
    /// (magic, version, header, payload, CRC), another scenario's fingerprint.
    #[test]
    fn damaged_files_are_rejected() {
        let p = payload();
        let file = encode_file(7, 100, &p);
        assert_eq!(decode_file(&file, 7).unwrap(), (100, p.clone()));
        for n in 0..file.len() {
            assert!(decode_file(&file[..n], 7).is_err(), "truncated to {n}");
        }
        for i in 0..file.len() {
            let mut bad = file.clone();
            bad[i] ^= 0x10;
            assert!(decode_file(&bad, 7).is_err(), "byte {i} flipped");
        }
        assert!(matches!(
            decode_file(&file, 8),
            Err(CheckpointError::Fingerprint {
                found: 7,
                expected: 8
            })
        ));
        let mut other = file.clone();
        other[8] = 9;
        assert!(matches!(
            decode_file(&other, 7),
            Err(CheckpointError::Version { found: 9, .. })
        ));
    }

    /// Goal: writing keeps the newest `keep` files; reading picks the newest valid one, skips a
    /// corrupt newer one with the reason, and removes leftovers of an interrupted write.
    #[test]
    fn newest_valid_checkpoint_skips_damaged_ones() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("checkpoints");
        for step in [10, 20, 30] {
            write_checkpoint(&dir, 5, step, &payload(), 2).unwrap();
        }
        let mut steps = list_steps(&dir).unwrap();
        steps.sort_unstable();
        assert_eq!(steps, vec![20, 30]);
        std::fs::write(dir.join(".ckpt_000000000040.bin.tmp"), b"half").unwrap();
        // Corrupt the newest.
        let newest = dir.join(checkpoint_name(30));
        let mut b = std::fs::read(&newest).unwrap();
        let k = b.len() / 2;
        b[k] ^= 1;
        std::fs::write(&newest, b).unwrap();
        let (found, skipped) = newest_valid_checkpoint(&dir, 5).unwrap();
        let found = found.unwrap();
        assert_eq!(found.step, 20);
        assert_eq!(skipped.len(), 1);
        assert!(matches!(skipped[0].1, CheckpointError::Checksum { .. }));
        assert!(!dir.join(".ckpt_000000000040.bin.tmp").exists());
        // Another scenario: nothing usable, every file explained.
        let (none, skipped) = newest_valid_checkpoint(&dir, 6).unwrap();
        assert!(none.is_none());
        assert_eq!(skipped.len(), 2);
        // No folder: nothing, no error.
        let (none, skipped) = newest_valid_checkpoint(&tmp.path().join("nope"), 5).unwrap();
        assert!(none.is_none() && skipped.is_empty());
    }
}
