//! Helpers shared by the integration tests: running the `mefsim` binary, the bundled scenario
//! paths, temporary input files, and output snapshots with the wall-clock fields removed.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `mefsim` binary of this build, run from the repository root.
pub fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mefsim"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

/// Runs `mefsim args…` to completion.
pub fn mefsim(args: &[&str]) -> Output {
    bin().args(args).output().expect("the mefsim binary runs")
}

/// The standard error of a finished command, as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Path of a bundled scenario file (`name` with its extension).
pub fn scenario(name: &str) -> String {
    format!("{}/scenarios/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// `dir/summary.json` of a finished run.
pub fn read_summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    serde_json::from_str(&text).expect("summary.json is JSON")
}

/// The number of steps longer than Δt of the adaptive run in `dir`.
pub fn long_steps(dir: &Path) -> u64 {
    let s = read_summary(dir);
    s["time"]["adaptive"]["long_steps"]
        .as_u64()
        .unwrap_or_else(|| panic!("no adaptive steps in {}", s["time"]))
}

/// Writes `text` to `dir/name` and returns the path.
pub fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("temp file");
    p
}

/// Keys of summary.json that measure wall-clock time: they vary between runs by nature.
pub const WALL_CLOCK_KEYS: [&str; 7] = [
    "wall_seconds",
    "timings",
    "mechanics_seconds",
    "transfer_seconds",
    "assembly_seconds",
    "factorization_seconds",
    "linear_solve_seconds",
];

/// Removes [`WALL_CLOCK_KEYS`] at every depth of a parsed summary.
pub fn strip_wall_clock(v: &mut serde_json::Value) {
    if let Some(m) = v.as_object_mut() {
        for k in WALL_CLOCK_KEYS {
            m.remove(k);
        }
        for (_, x) in m.iter_mut() {
            strip_wall_clock(x);
        }
    }
}

/// The lines of a pretty-printed summary.json without the wall-clock entries (a `"timings": {`
/// block is dropped up to its closing brace). Text, not parsed values, so that a comparison is
/// bitwise whatever the JSON parser does with the last digit of a float.
pub fn summary_lines_without_wall_clock(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut skip_block_at: Option<usize> = None;
    for line in text.lines() {
        let indent = line.len() - line.trim_start().len();
        if let Some(level) = skip_block_at {
            if indent == level && line.trim_start().starts_with('}') {
                skip_block_at = None;
            }
            continue;
        }
        let t = line.trim_start();
        let key = t
            .strip_prefix('"')
            .and_then(|r| r.split_once("\":"))
            .map(|(k, _)| k);
        match key {
            Some(k) if WALL_CLOCK_KEYS.contains(&k) => {
                if t.ends_with('{') {
                    skip_block_at = Some(indent);
                }
            }
            _ => out.push(line.to_string()),
        }
    }
    out
}

/// Every file under `dir` except `checkpoints/` (relative path → bytes, sorted by path; none
/// when `dir` does not exist), with
/// summary.json reduced to [`summary_lines_without_wall_clock`].
pub fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    fn walk(root: &Path, d: &Path, out: &mut Vec<(PathBuf, Vec<u8>)>) {
        let Ok(rd) = std::fs::read_dir(d) else {
            return;
        };
        let mut entries: Vec<_> = rd.flatten().collect();
        entries.sort_by_key(|e| e.path());
        for e in entries {
            let p = e.path();
            let rel = p.strip_prefix(root).unwrap().to_path_buf();
            if rel.starts_with("checkpoints") {
                continue;
            }
            if p.is_dir() {
                walk(root, &p, out);
            } else if rel == Path::new("summary.json") {
                let text = std::fs::read_to_string(&p).unwrap();
                let lines = summary_lines_without_wall_clock(&text);
                out.push((rel, lines.join("\n").into_bytes()));
            } else {
                out.push((rel, std::fs::read(&p).unwrap()));
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out
}

/// 64-bit FNV-1a of `bytes`, as 16 hex digits (a content fingerprint, not a security hash).
pub fn fnv1a64_hex(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// Writes `text` as `dir/name.toml` and runs `mefsim run` on it into `dir/name`, quietly, with
/// `args` after; returns the command's output and the folder.
pub fn run_text(dir: &Path, name: &str, text: &str, args: &[&str]) -> (Output, PathBuf) {
    let p = write(dir, &format!("{name}.toml"), text);
    let out = dir.join(name);
    let mut all = vec![
        "run",
        p.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "-q",
    ];
    all.extend_from_slice(args);
    (mefsim(&all), out)
}

/// Asserts that the scenario `text` (run with `args`) is refused as invalid input: exit 2, a
/// message containing `want` and no panic, and nothing written (not even the output folder).
pub fn assert_refused(dir: &Path, name: &str, text: &str, want: &str) {
    assert_refused_with(dir, name, text, &[], want);
}

/// [`assert_refused`] with `args` after the command.
pub fn assert_refused_with(dir: &Path, name: &str, text: &str, args: &[&str], want: &str) {
    let (o, out) = run_text(dir, name, text, args);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{name} ({want}): {e}");
    assert!(e.contains(want), "{name}: expected `{want}` in: {e}");
    assert!(!e.contains("panicked"), "{name}: {e}");
    assert!(
        !out.exists(),
        "{name}: nothing is written for invalid input"
    );
}

/// The folders of a run's output folder that hold files written atomically ("" is the folder
/// itself).
pub const RUN_OUTPUT_FOLDERS: [&str; 6] = ["", "vtu", "png", "maps", "png/maps", "checkpoints"];

/// No temporary file of an interrupted write (`*.tmp`) is left in any of
/// [`RUN_OUTPUT_FOLDERS`] of `dir`, or in a sweep's `results/`, that exists.
pub fn assert_no_temporaries(dir: &Path) {
    for sub in RUN_OUTPUT_FOLDERS.iter().chain(&["results"]) {
        let Ok(rd) = std::fs::read_dir(dir.join(sub)) else {
            continue;
        };
        let left: Vec<String> = rd
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".tmp"))
            .collect();
        assert!(left.is_empty(), "{sub}/ keeps {left:?}");
    }
}

/// Every output file of `a` and `b` ([`snapshot`]: checkpoints aside, summary.json without
/// wall-clock entries) is the same, byte for byte: an uninterrupted run against a resumed one.
pub fn assert_same_outputs(a: &Path, b: &Path) {
    let (sa, sb) = (snapshot(a), snapshot(b));
    let names = |s: &[(PathBuf, Vec<u8>)]| s.iter().map(|x| x.0.clone()).collect::<Vec<_>>();
    assert_eq!(names(&sa), names(&sb), "the same files");
    for ((name, x), (_, y)) in sa.iter().zip(&sb) {
        assert!(
            x == y,
            "{} differs between the uninterrupted and the resumed run",
            name.display()
        );
    }
    println!("{} files bitwise identical", sa.len());
}
