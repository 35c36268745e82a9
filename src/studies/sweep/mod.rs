//! `mefsim sweep SWEEP.toml`: a parameter sweep of a scenario over any of its numeric keys
//! (the paper's Figure 2c is the sweep over (D1, D2)).
//!
//! A sweep file names a scenario, the swept keys and how their values combine:
//!
//! ```toml
//! scenario = "../scenarios/target-pattern-stretched.toml"   # relative to the sweep file
//! set = ["mesh.h=2.5", "time.dt=0.02"]                      # overrides for every point
//! design = "grid"              # grid (default) | list | latin-hypercube | halton
//! record = ["probes.X1.activation_time"]   # summary.json values to tabulate per point
//! plot = "ratio"               # the picture's value: cv_x, cv_y, ratio (default) or a record
//!
//! [[parameter]]
//! key = "diffusion.d1"         # any scenario key that takes a number
//! from = -0.3
//! to = 0.3
//! steps = 7                    # or values = [...]; scale = "log" for equal ratios
//! ```
//!
//! The designs and their points are in [`design`]. Every point runs the scenario with its keys
//! set and `coupling.ellipticity = "propagation-fault"`, its complete outputs in
//! `OUT/points/<index>/`, and writes its result atomically to `OUT/results/<index>.json` as it
//! finishes: `status` (`completed`, `propagation-fault`, or `failed` with the reason), the
//! conduction velocities, their ratio and the recorded values. A killed sweep resumes where it
//! stopped (points with a result are skipped, an interrupted point continues from its
//! checkpoint); `--shard i/n` runs only the points with index ≡ i (mod n) and `--point k` the
//! point k alone, so a job array or GNU parallel can split one sweep over machines; `--merge`
//! (also done at the end of every sweep and shard) joins all results found into
//! `OUT/sweep.csv` (one column per swept key) and the picture `OUT/sweep.png` ([`picture`]).
//! Points run in parallel over `--jobs` threads (default: the number of cores).

pub mod design;
pub mod picture;

use super::StudyError;
use crate::io::atomic_write;
use crate::io::config::Scenario;
use crate::sim::observers::progress::{clock, Progress};
use crate::sim::observers::CvSummary;
use crate::sim::scenario::{run_or_resume, RunOptions};
use crate::sim::{InputError, SimError};
use design::{Design, SweepParameter};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant, SystemTime};

fn default_seed() -> u64 {
    1
}

fn default_plot() -> String {
    "ratio".into()
}

/// A sweep file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    /// Scenario, relative to the sweep file.
    pub scenario: PathBuf,
    /// Overrides applied to every point.
    #[serde(default)]
    pub set: Vec<String>,
    /// How the parameters' values combine into points.
    #[serde(default)]
    pub design: Design,
    /// Number of points of a space-filling design.
    pub points: Option<usize>,
    /// Seed of the Latin hypercube.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Values of each point's summary.json (dotted paths) tabulated beside the CVs.
    #[serde(default)]
    pub record: Vec<String>,
    /// The value drawn in `sweep.png`: `cv_x`, `cv_y`, `ratio` or one of `record`.
    #[serde(default = "default_plot")]
    pub plot: String,
    /// The swept keys.
    #[serde(default)]
    pub parameter: Vec<SweepParameter>,
}

impl SweepFile {
    /// The swept keys, in column order.
    pub fn keys(&self) -> Vec<&str> {
        self.parameter.iter().map(|p| p.key.as_str()).collect()
    }
}

/// One point's result (`OUT/results/<index>.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointResult {
    /// Index of the point in the design.
    pub index: usize,
    /// The swept keys' values, in the sweep file's order.
    pub values: Vec<f64>,
    /// `completed`, `propagation-fault` or `failed`.
    pub status: String,
    /// Reason of a fault or failure.
    pub reason: Option<String>,
    /// CV along x (deformed configuration), if measured.
    pub cv_x: Option<f64>,
    /// CV along y, if measured.
    pub cv_y: Option<f64>,
    /// CV_x / CV_y, if both measured.
    pub ratio: Option<f64>,
    /// The `record` values (`None`: absent or not a number).
    #[serde(default)]
    pub recorded: Vec<Option<f64>>,
    /// Wall time of the point (seconds).
    pub wall_seconds: f64,
}

impl PointResult {
    /// The value named `name`: `cv_x`, `cv_y`, `ratio` or the record of that name.
    pub fn value(&self, name: &str, record: &[String]) -> Option<f64> {
        match name {
            "cv_x" => self.cv_x,
            "cv_y" => self.cv_y,
            "ratio" => self.ratio,
            _ => record
                .iter()
                .position(|r| r == name)
                .and_then(|k| self.recorded.get(k).copied().flatten()),
        }
    }
}

/// Which points of the design a call runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Selection {
    /// `(i, n)`: the indices ≡ i (mod n), then a merge.
    Shard(usize, usize),
    /// One point, without a merge.
    Point(usize),
}

/// Sweep options.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// Output folder.
    pub out: PathBuf,
    /// The points to run.
    pub selection: Selection,
    /// Worker threads.
    pub jobs: usize,
    /// A line on stderr per finished point (`Bar` or `Log`), or nothing (`Hidden`); a single
    /// `--point` also reports the run's own progress so.
    pub progress: Progress,
}

/// The sweep's progress: a line per finished point with the points done and failed, the
/// elapsed time and an estimate of the time left (from the mean wall time per point so far).
struct PointProgress<'a> {
    keys: Vec<&'a str>,
    total: usize,
    done: AtomicUsize,
    failed: AtomicUsize,
    started: Instant,
    show: bool,
}

impl<'a> PointProgress<'a> {
    fn new(keys: Vec<&'a str>, total: usize, progress: Progress) -> Self {
        Self {
            keys,
            total,
            done: AtomicUsize::new(0),
            failed: AtomicUsize::new(0),
            started: Instant::now(),
            show: progress != Progress::Hidden,
        }
    }

    /// Counts the finished point `r` and prints its line.
    fn finished(&self, r: &PointResult) {
        let done = self.done.fetch_add(1, Ordering::SeqCst) + 1;
        let new = usize::from(r.status == "failed");
        let failed = self.failed.fetch_add(new, Ordering::SeqCst) + new;
        if !self.show {
            return;
        }
        let wall = self.started.elapsed().as_secs_f64();
        let eta = clock(wall / done as f64 * (self.total - done) as f64);
        eprintln!(
            "mefsim: sweep: {done} of {} points done, {failed} failed; point {} ({}) {} in {:.1} s; elapsed {}, eta {eta}",
            self.total,
            r.index,
            assignments(&self.keys, &r.values, " = ").join(", "),
            r.status,
            r.wall_seconds,
            clock(wall)
        );
    }
}

/// `key{sep}value` for every swept key, each value as a TOML number ([`toml_number`]).
fn assignments(keys: &[&str], values: &[f64], sep: &str) -> Vec<String> {
    keys.iter()
        .zip(values)
        .map(|(k, v)| format!("{k}{sep}{}", toml_number(*v)))
        .collect()
}

/// A swept value as a TOML number: an integral value below 2^53 as an integer (integer keys
/// such as `checkpoint.keep` need one, and float keys take it), any other in Rust's shortest
/// round-trip form, which has an exponent where the plain digits would be an integer out of
/// TOML's range (1e150) or a long decimal (1e-7).
fn toml_number(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 9_007_199_254_740_992.0 {
        format!("{}", v as i64)
    } else {
        format!("{v:?}")
    }
}

fn io_err(p: &Path, e: impl std::fmt::Display) -> StudyError {
    StudyError::output(p, e.to_string())
}

fn invalid(path: &Path, message: String) -> StudyError {
    StudyError::InputFile {
        path: path.to_path_buf(),
        message,
    }
}

/// A loaded sweep: the file, its points in index order, the scenario path.
#[derive(Debug, Clone)]
pub struct LoadedSweep {
    /// The sweep file.
    pub file: SweepFile,
    /// Every point's values, in index order.
    pub points: Vec<Vec<f64>>,
    /// The scenario, resolved against the sweep file's folder.
    pub scenario: PathBuf,
}

impl LoadedSweep {
    /// The overrides of point `values`.
    fn overrides(&self, values: &[f64]) -> Vec<String> {
        let mut o = self.file.set.clone();
        o.extend(assignments(&self.file.keys(), values, "="));
        o.push("coupling.ellipticity=\"propagation-fault\"".to_string());
        o
    }
}

/// Reads and checks a sweep file; returns it with its points and the scenario path.
///
/// # Errors
/// [`StudyError`] for unreadable or malformed files, designs that do not fit, a bad scenario,
/// or a point whose values the scenario refuses (named with its index).
pub fn load(path: &Path) -> Result<LoadedSweep, StudyError> {
    let text = std::fs::read_to_string(path).map_err(|source| StudyError::Unreadable {
        path: path.to_path_buf(),
        source,
    })?;
    let file: SweepFile = toml::from_str(&text).map_err(|e| {
        let mut m = e.message().to_string();
        if m.contains("`d1`") || m.contains("`d2`") {
            m.push_str(" (the swept keys are [[parameter]] tables: key = \"diffusion.d1\", from, to, steps)");
        }
        invalid(path, m)
    })?;
    let points = design::points(file.design, &file.parameter, file.points, file.seed)
        .map_err(|m| invalid(path, m))?;
    check_records(&file).map_err(|m| invalid(path, m))?;
    let scenario = path.parent().unwrap_or(Path::new(".")).join(&file.scenario);
    let sweep = LoadedSweep {
        file,
        points,
        scenario,
    };
    // Validate the scenario with every point's overrides before any run.
    for (k, values) in sweep.points.iter().enumerate() {
        Scenario::load(&sweep.scenario, &sweep.overrides(values)).map_err(|e| {
            if k == 0 {
                StudyError::from(e)
            } else {
                invalid(
                    path,
                    format!(
                        "point {k} ({}): {e}",
                        assignments(&sweep.file.keys(), values, " = ").join(", ")
                    ),
                )
            }
        })?;
    }
    Ok(sweep)
}

/// The values every point measures, beside its records.
const MEASURED: [&str; 3] = ["cv_x", "cv_y", "ratio"];

fn check_records(file: &SweepFile) -> Result<(), String> {
    for (k, r) in file.record.iter().enumerate() {
        if r.is_empty() || r.split('.').any(str::is_empty) {
            return Err(format!(
                "record `{r}` is not a dotted summary.json path such as probes.X1.activation_time"
            ));
        }
        if MEASURED.contains(&r.as_str()) || file.record[..k].contains(r) {
            return Err(format!("record `{r}` is tabulated twice"));
        }
    }
    if !MEASURED.contains(&file.plot.as_str()) && !file.record.contains(&file.plot) {
        return Err(format!(
            "plot = \"{}\" is neither cv_x, cv_y, ratio nor one of record",
            file.plot
        ));
    }
    Ok(())
}

/// The number at dotted `path` of a run's summary as JSON (array entries by index).
fn summary_number(summary: &serde_json::Value, path: &str) -> Option<f64> {
    summary
        .pointer(&format!("/{}", path.replace('.', "/")))?
        .as_f64()
}

fn run_point(sweep: &LoadedSweep, index: usize, out: &Path, progress: Progress) -> PointResult {
    let start = std::time::Instant::now();
    let values = sweep.points[index].clone();
    let mut result = PointResult {
        index,
        values,
        status: "failed".into(),
        reason: None,
        cv_x: None,
        cv_y: None,
        ratio: None,
        recorded: vec![None; sweep.file.record.len()],
        wall_seconds: 0.0,
    };
    match Scenario::load(&sweep.scenario, &sweep.overrides(&result.values)) {
        Err(e) => result.reason = Some(e.to_string()),
        Ok(s) => {
            let dir = out.join("points").join(index.to_string());
            // A point without a result was interrupted: its folder belongs to this sweep; it
            // continues from the point's newest checkpoint, or starts afresh without one.
            let opts = RunOptions {
                out_dir: dir,
                progress,
                ..RunOptions::default()
            };
            match run_or_resume(&s, &opts) {
                Ok(summary) => {
                    result.status = summary.get::<String>("status").cloned().unwrap_or_default();
                    result.reason = summary.get::<Option<String>>("error").cloned().flatten();
                    let cv = summary.get::<CvSummary>("conduction_velocity");
                    result.cv_x = cv.and_then(|c| c.x);
                    result.cv_y = cv.and_then(|c| c.y);
                    result.ratio = cv.and_then(|c| c.ratio);
                    if !sweep.file.record.is_empty() {
                        let json = summary.to_value();
                        for (slot, r) in result.recorded.iter_mut().zip(&sweep.file.record) {
                            *slot = summary_number(&json, r);
                        }
                    }
                }
                Err(e @ SimError::Input(InputError::NotAdmissible(_))) => {
                    result.status = "propagation-fault".into();
                    result.reason = Some(e.to_string());
                }
                Err(e) => result.reason = Some(e.to_string()),
            }
        }
    }
    result.wall_seconds = start.elapsed().as_secs_f64();
    result
}

/// Reads `OUT/results/<k>.json`, if there is one, and checks that it belongs to this design.
fn read_result(sweep: &LoadedSweep, p: &Path) -> Result<PointResult, StudyError> {
    let text = std::fs::read_to_string(p).map_err(|source| StudyError::Unreadable {
        path: p.to_path_buf(),
        source,
    })?;
    let r: PointResult = serde_json::from_str(&text).map_err(|e| invalid(p, e.to_string()))?;
    let expected = sweep.points.get(r.index);
    if expected != Some(&r.values) || r.recorded.len() != sweep.file.record.len() {
        return Err(invalid(
            p,
            format!(
                "this result of point {} ({}) is not of the sweep file's point {}: the output folder holds another sweep; choose another --out",
                r.index,
                assignments(&sweep.file.keys(), &r.values, " = ").join(", "),
                r.index
            ),
        ));
    }
    Ok(r)
}

/// Age from which a temporary file in `OUT` or `OUT/results` is taken for the remains of an
/// interrupted write: a result or the table is written in milliseconds, and a younger one may
/// be the write in progress of another shard of the sweep running into the same folder.
const STALE_WRITE_AGE: Duration = Duration::from_secs(600);

/// Removes the temporary files of interrupted atomic writes (`.<name>.….tmp`, see
/// [`crate::io::write_atomically`]) from `OUT` and `OUT/results` that are at least
/// [`STALE_WRITE_AGE`] old; returns how many.
fn remove_stale_writes(out: &Path) -> Result<usize, StudyError> {
    let now = SystemTime::now();
    let mut n = 0;
    for dir in [out.to_path_buf(), out.join("results")] {
        let rd = match std::fs::read_dir(&dir) {
            Ok(rd) => rd,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
            Err(e) => return Err(io_err(&dir, e)),
        };
        for entry in rd.flatten() {
            let name = entry.file_name();
            let name = name.to_string_lossy();
            if !(name.starts_with('.') && name.ends_with(".tmp")) {
                continue;
            }
            let stale = entry.metadata().is_ok_and(|m| {
                m.is_file()
                    && m.modified()
                        .ok()
                        .and_then(|t| now.duration_since(t).ok())
                        .is_some_and(|age| age >= STALE_WRITE_AGE)
            });
            if stale {
                match std::fs::remove_file(entry.path()) {
                    Ok(()) => n += 1,
                    // Removed meanwhile by another shard's start.
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                    Err(e) => return Err(io_err(&entry.path(), e)),
                }
            }
        }
    }
    Ok(n)
}

/// `mefsim sweep FILE --list`: every point's index and values, as CSV.
///
/// # Errors
/// As [`load`].
pub fn list(path: &Path) -> Result<Vec<String>, StudyError> {
    let sweep = load(path)?;
    let mut lines = vec![format!("index,{}", sweep.file.keys().join(","))];
    for (k, v) in sweep.points.iter().enumerate() {
        let values: Vec<String> = v.iter().map(f64::to_string).collect();
        lines.push(format!("{k},{}", values.join(",")));
    }
    Ok(lines)
}

/// Runs the selected points that have no result yet; merges after a shard. Once the input is
/// checked, what interrupted writes of an earlier attempt left in `OUT` and `OUT/results` is
/// removed (temporary files at least [`STALE_WRITE_AGE`] old; a point's own folder is cleaned
/// by the point's run).
///
/// # Errors
/// Input errors of the sweep file, a `--point` outside the design, results of another sweep
/// in the folder; output failures. A failing point is recorded, not raised.
pub fn sweep(path: &Path, opts: &SweepOptions) -> Result<Vec<String>, StudyError> {
    let sweep = load(path)?;
    let results = opts.out.join("results");
    std::fs::create_dir_all(&results).map_err(|e| io_err(&results, e))?;
    let n_points = sweep.points.len();
    let selected: Vec<usize> = match opts.selection {
        Selection::Shard(i, n) => (0..n_points).filter(|k| k % n == i).collect(),
        Selection::Point(k) if k < n_points => vec![k],
        Selection::Point(k) => {
            return Err(StudyError::Parameter {
                what: "--point",
                message: format!(
                    "point {k} does not exist: the sweep has points 0..={}",
                    n_points - 1
                ),
            })
        }
    };
    let mut todo = Vec::new();
    for &k in &selected {
        let p = results.join(format!("{k}.json"));
        if p.exists() {
            read_result(&sweep, &p)?;
        } else {
            todo.push(k);
        }
    }
    remove_stale_writes(&opts.out)?;
    let skipped = selected.len() - todo.len();
    let run_progress = match opts.selection {
        Selection::Point(_) => opts.progress,
        Selection::Shard(..) => Progress::Hidden,
    };
    let pool = crate::studies::job_pool(opts.jobs)?;
    let progress = PointProgress::new(sweep.file.keys(), todo.len(), opts.progress);
    let written: Result<Vec<()>, StudyError> = pool.install(|| {
        todo.par_iter()
            .map(|&k| {
                let r = run_point(&sweep, k, &opts.out, run_progress);
                progress.finished(&r);
                let p = results.join(format!("{k}.json"));
                let text = serde_json::to_string_pretty(&r).map_err(|e| io_err(&p, e))?;
                atomic_write(&p, text.as_bytes()).map_err(|e| io_err(&p, e))
            })
            .collect()
    });
    written?;
    match opts.selection {
        Selection::Point(k) => Ok(vec![format!(
            "sweep: point {k} of {n_points}: {} (merge with --merge when all points are done)",
            if skipped == 1 { "already done" } else { "ran" }
        )]),
        Selection::Shard(i, n) => {
            let mut lines = vec![format!(
                "sweep: shard {i}/{n}: ran {} points, {skipped} already done (of {n_points} in the design)",
                todo.len(),
            )];
            lines.extend(merge_loaded(&sweep, &opts.out)?);
            Ok(lines)
        }
    }
}

/// A blocking advisory lock on `OUT/.merge.lock`: one merge at a time.
struct MergeLock(std::fs::File);

impl MergeLock {
    fn acquire(out: &Path) -> Result<Self, StudyError> {
        let p = out.join(".merge.lock");
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(false)
            .open(&p)
            .map_err(|e| io_err(&p, e))?;
        file.lock().map_err(|e| io_err(&p, e))?;
        Ok(Self(file))
    }
}

impl Drop for MergeLock {
    fn drop(&mut self) {
        let _ = self.0.unlock();
    }
}

/// Joins `OUT/results/*.json` into `OUT/sweep.csv` and `OUT/sweep.png` (one merge at a time:
/// concurrent merges, e.g. of shards that finish together, wait for each other).
///
/// # Errors
/// Input errors of the sweep file; unreadable results or results of another sweep; output
/// failures.
pub fn merge(path: &Path, out: &Path) -> Result<Vec<String>, StudyError> {
    merge_loaded(&load(path)?, out)
}

fn merge_loaded(sweep: &LoadedSweep, out: &Path) -> Result<Vec<String>, StudyError> {
    let results = out.join("results");
    if !results.is_dir() {
        return Err(StudyError::InputFile {
            path: results,
            message: "no results to merge: run the sweep (or its shards) into this folder first"
                .into(),
        });
    }
    // Shards that finish together merge one after the other.
    let _merging = MergeLock::acquire(out)?;
    let mut found: Vec<Option<PointResult>> = vec![None; sweep.points.len()];
    for k in 0..sweep.points.len() {
        let p = results.join(format!("{k}.json"));
        if p.exists() {
            found[k] = Some(read_result(sweep, &p)?);
        }
    }
    let p = out.join("sweep.csv");
    atomic_write(&p, table(sweep, &found).as_bytes()).map_err(|e| io_err(&p, e))?;
    let done = found.iter().flatten().count();
    let ok = found.iter().flatten().filter(|r| r.ratio.is_some()).count();
    let mut lines = vec![format!(
        "sweep: {done} of {} points have results ({ok} with a CV ratio) -> {}",
        sweep.points.len(),
        p.display()
    )];
    for (k, r) in sweep.file.record.iter().enumerate() {
        let completed = found.iter().flatten().filter(|x| x.status == "completed");
        if done > 0
            && completed.clone().count() > 0
            && completed.clone().all(|x| x.recorded[k].is_none())
        {
            lines.push(format!("sweep: record `{r}` is not a number in any completed point's summary.json: check the path"));
        }
    }
    lines.push(picture::write(sweep, &found, &out.join("sweep.png"))?);
    Ok(lines)
}

/// `sweep.csv`: one row per point, one column per swept key and per record.
fn table(sweep: &LoadedSweep, found: &[Option<PointResult>]) -> String {
    let keys = sweep.file.keys();
    let mut header = vec!["index".to_string()];
    header.extend(keys.iter().map(|k| k.to_string()));
    header.extend(["status", "cv_x", "cv_y", "ratio"].map(String::from));
    header.extend(sweep.file.record.iter().cloned());
    header.extend(["wall_seconds", "reason"].map(String::from));
    let mut csv = header.join(",") + "\n";
    let f = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x}"));
    for (k, (r, values)) in found.iter().zip(&sweep.points).enumerate() {
        let mut row = vec![k.to_string()];
        row.extend(values.iter().map(f64::to_string));
        match r {
            Some(r) => {
                row.push(r.status.clone());
                row.extend([r.cv_x, r.cv_y, r.ratio].map(f));
                row.extend(r.recorded.iter().map(|&v| f(v)));
                row.push(format!("{:.2}", r.wall_seconds));
                let reason = r.reason.clone().unwrap_or_default().replace('"', "'");
                row.push(format!("\"{reason}\""));
            }
            None => {
                row.push("missing".into());
                row.extend(std::iter::repeat_n(
                    String::new(),
                    5 + sweep.file.record.len(),
                ));
            }
        }
        csv.push_str(&row.join(","));
        csv.push('\n');
    }
    csv
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Goal: swept values become TOML numbers that parse back to the same double or integer:
    /// integers stay integers, 1e150 keeps its exponent (its plain digits are no TOML integer),
    /// decimals keep their shortest form.
    #[test]
    fn swept_values_are_toml_numbers() {
        let keys = ["a.b", "a.c", "a.d", "a.e", "a.f"];
        let values = [3.0, 1e150, 0.05, -2.5e-7, -0.0];
        let got = assignments(&keys, &values, "=");
        assert_eq!(
            got,
            ["a.b=3", "a.c=1e150", "a.d=0.05", "a.e=-2.5e-7", "a.f=0"]
        );
        for (line, v) in got.iter().zip(values) {
            let t: toml::Table = toml::from_str(&format!("v = {}", &line[4..])).unwrap();
            let back = t["v"].as_float().or(t["v"].as_integer().map(|i| i as f64));
            assert_eq!(back, Some(v), "{line}");
        }
    }
}
