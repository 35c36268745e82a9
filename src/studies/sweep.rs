//! `mefsim sweep SWEEP.toml`: a (D1, D2) parameter sweep of a scenario (the paper's Figure 2c).
//!
//! A sweep file names a scenario and a grid:
//!
//! ```toml
//! scenario = "../scenarios/target-pattern-stretched.toml"   # relative to the sweep file
//! set = ["mesh.h=2.5", "time.dt=0.02"]                      # overrides for every point
//! d1 = { from = -0.3, to = 0.3, steps = 7 }
//! d2 = { from = -0.3, to = 0.3, steps = 7 }
//! ```
//!
//! Every grid point runs the scenario with `diffusion.d1`, `diffusion.d2` set and
//! `coupling.ellipticity = "propagation-fault"`, its complete outputs in
//! `OUT/points/<index>/`, and writes its result atomically to `OUT/results/<index>.json` as it
//! finishes: `status` (`completed`, `propagation-fault`, or `failed` with the reason),
//! conduction velocities and the ratio. A killed sweep resumes where it stopped (points with a
//! result are skipped); `--shard i/n` runs only the points with index ≡ i (mod n), so a cluster
//! job array can split one sweep over machines; `--merge` (also done at the end of every sweep)
//! joins all results found into `OUT/sweep.csv` and `OUT/fig2c.png`, the CV_x/CV_y map with
//! non-admissible, non-propagating and failed points left grey. Points run in parallel over
//! `--jobs` threads (default: the number of cores).

use super::StudyError;
use crate::io::atomic_write;
use crate::io::config::Scenario;
use crate::io::png::{render_field, Colormap, FieldImage};
use crate::sim::observers::progress::{clock, Progress};
use crate::sim::observers::CvSummary;
use crate::sim::scenario::{run_or_resume, RunOptions};
use crate::sim::{InputError, SimError};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// A range of values: `steps` equally spaced from `from` to `to` (inclusive).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Range {
    /// First value.
    pub from: f64,
    /// Last value.
    pub to: f64,
    /// Number of values (≥ 1).
    pub steps: usize,
}

impl Range {
    fn values(&self) -> Vec<f64> {
        if self.steps == 1 {
            return vec![self.from];
        }
        (0..self.steps)
            .map(|k| {
                let v = self.from + (self.to - self.from) * k as f64 / (self.steps - 1) as f64;
                // 0.1 rather than 0.09999999999999998 in file names and tables.
                (v * 1e12).round() / 1e12
            })
            .collect()
    }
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
    /// D1 values.
    pub d1: Range,
    /// D2 values.
    pub d2: Range,
}

/// One point's result (`OUT/results/<index>.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointResult {
    /// Grid index (d2-major: index = j·n1 + i).
    pub index: usize,
    /// D1.
    pub d1: f64,
    /// D2.
    pub d2: f64,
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
    /// Wall time of the point (seconds).
    pub wall_seconds: f64,
}

/// Sweep options.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// Output folder.
    pub out: PathBuf,
    /// `(i, n)`: run only indices ≡ i (mod n).
    pub shard: (usize, usize),
    /// Worker threads.
    pub jobs: usize,
    /// A line on stderr per finished point (`Bar` or `Log`), or nothing (`Hidden`).
    pub progress: Progress,
}

/// The sweep's progress: a line per finished point with the points done and failed, the
/// elapsed time and an estimate of the time left (from the mean wall time per point so far).
struct PointProgress {
    total: usize,
    done: AtomicUsize,
    failed: AtomicUsize,
    started: Instant,
    show: bool,
}

impl PointProgress {
    fn new(total: usize, progress: Progress) -> Self {
        Self {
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
            "mefsim: sweep: {done} of {} points done, {failed} failed; point {} (d1 = {}, d2 = {}) {} in {:.1} s; elapsed {}, eta {eta}",
            self.total,
            r.index,
            r.d1,
            r.d2,
            r.status,
            r.wall_seconds,
            clock(wall)
        );
    }
}

fn io_err(p: &Path, e: impl std::fmt::Display) -> StudyError {
    StudyError::output(p, e.to_string())
}

/// A loaded sweep: the file, its grid points (D1, D2) in index order, the scenario path.
pub type LoadedSweep = (SweepFile, Vec<(f64, f64)>, PathBuf);

/// Reads and checks a sweep file; returns it with the grid and the scenario path.
///
/// # Errors
/// [`StudyError`] for unreadable or malformed files, empty grids, a bad scenario.
pub fn load(path: &Path) -> Result<LoadedSweep, StudyError> {
    let text = std::fs::read_to_string(path).map_err(|source| StudyError::Unreadable {
        path: path.to_path_buf(),
        source,
    })?;
    let sweep: SweepFile = toml::from_str(&text).map_err(|e| StudyError::InputFile {
        path: path.to_path_buf(),
        message: e.message().to_string(),
    })?;
    for (k, r) in [("d1", &sweep.d1), ("d2", &sweep.d2)] {
        if r.steps == 0 || r.steps > 1000 || !r.from.is_finite() || !r.to.is_finite() {
            return Err(StudyError::InputFile {
                path: path.to_path_buf(),
                message: format!("{k} needs finite from/to and 1..=1000 steps"),
            });
        }
    }
    let scenario = path
        .parent()
        .unwrap_or(Path::new("."))
        .join(&sweep.scenario);
    // Validate the scenario (and the overrides) once, before any run.
    Scenario::load(&scenario, &sweep.set)?;
    let (d1s, d2s) = (sweep.d1.values(), sweep.d2.values());
    let grid = d2s
        .iter()
        .flat_map(|&b| d1s.iter().map(move |&a| (a, b)))
        .collect();
    Ok((sweep, grid, scenario))
}

fn run_point(
    scenario: &Path,
    sweep: &SweepFile,
    index: usize,
    (d1, d2): (f64, f64),
    out: &Path,
) -> PointResult {
    let start = std::time::Instant::now();
    let mut o = sweep.set.clone();
    o.extend([
        format!("diffusion.d1={d1}"),
        format!("diffusion.d2={d2}"),
        "coupling.ellipticity=\"propagation-fault\"".to_string(),
    ]);
    let mut result = PointResult {
        index,
        d1,
        d2,
        status: "failed".into(),
        reason: None,
        cv_x: None,
        cv_y: None,
        ratio: None,
        wall_seconds: 0.0,
    };
    match Scenario::load(scenario, &o) {
        Err(e) => result.reason = Some(e.to_string()),
        Ok(s) => {
            let dir = out.join("points").join(index.to_string());
            // A point without a result was interrupted: its folder belongs to this sweep; it
            // continues from the point's newest checkpoint, or starts afresh without one.
            let opts = RunOptions {
                out_dir: dir,
                progress: Default::default(),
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

/// Runs the points of this shard that have no result yet, then merges.
///
/// # Errors
/// Input errors of the sweep file; output failures. A failing point is recorded, not raised.
pub fn sweep(path: &Path, opts: &SweepOptions) -> Result<Vec<String>, StudyError> {
    let (sweep, grid, scenario) = load(path)?;
    let results = opts.out.join("results");
    std::fs::create_dir_all(&results).map_err(|e| io_err(&results, e))?;
    let (i, n) = opts.shard;
    let todo: Vec<usize> = (0..grid.len())
        .filter(|k| k % n == i && !results.join(format!("{k}.json")).exists())
        .collect();
    let skipped = grid.iter().enumerate().filter(|(k, _)| k % n == i).count() - todo.len();
    let pool = crate::studies::job_pool(opts.jobs)?;
    let progress = PointProgress::new(todo.len(), opts.progress);
    let written: Result<Vec<()>, StudyError> = pool.install(|| {
        todo.par_iter()
            .map(|&k| {
                let r = run_point(&scenario, &sweep, k, grid[k], &opts.out);
                progress.finished(&r);
                let p = results.join(format!("{k}.json"));
                let text = serde_json::to_string_pretty(&r).map_err(|e| io_err(&p, e))?;
                atomic_write(&p, text.as_bytes()).map_err(|e| io_err(&p, e))
            })
            .collect()
    });
    written?;
    let mut lines = vec![format!(
        "sweep: shard {i}/{n}: ran {} points, {skipped} already done (of {} in the grid)",
        todo.len(),
        grid.len()
    )];
    lines.extend(merge(path, &opts.out)?);
    Ok(lines)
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

/// Joins `OUT/results/*.json` into `OUT/sweep.csv` and `OUT/fig2c.png` (one merge at a time:
/// concurrent merges, e.g. of shards that finish together, wait for each other).
///
/// # Errors
/// Input errors of the sweep file; unreadable results; output failures.
pub fn merge(path: &Path, out: &Path) -> Result<Vec<String>, StudyError> {
    let (sweep, grid, _) = load(path)?;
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
    let mut found: Vec<Option<PointResult>> = vec![None; grid.len()];
    if let Ok(entries) = std::fs::read_dir(&results) {
        for e in entries.flatten() {
            let p = e.path();
            if p.extension().and_then(|x| x.to_str()) != Some("json") {
                continue;
            }
            let text = std::fs::read_to_string(&p).map_err(|source| StudyError::Unreadable {
                path: p.clone(),
                source,
            })?;
            let r: PointResult =
                serde_json::from_str(&text).map_err(|e| StudyError::InputFile {
                    path: p.clone(),
                    message: e.to_string(),
                })?;
            if r.index < grid.len() {
                let k = r.index;
                found[k] = Some(r);
            }
        }
    }
    let mut csv = String::from("index,d1,d2,status,cv_x,cv_y,ratio,wall_seconds,reason\n");
    let f = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x}"));
    let (mut done, mut ok) = (0, 0);
    for (k, r) in found.iter().enumerate() {
        match r {
            Some(r) => {
                done += 1;
                ok += usize::from(r.ratio.is_some());
                csv.push_str(&format!(
                    "{k},{},{},{},{},{},{},{:.2},\"{}\"\n",
                    r.d1,
                    r.d2,
                    r.status,
                    f(r.cv_x),
                    f(r.cv_y),
                    f(r.ratio),
                    r.wall_seconds,
                    r.reason.clone().unwrap_or_default().replace('"', "'")
                ));
            }
            None => csv.push_str(&format!("{k},{},{},missing,,,,,\n", grid[k].0, grid[k].1)),
        }
    }
    let p = out.join("sweep.csv");
    atomic_write(&p, csv.as_bytes()).map_err(|e| io_err(&p, e))?;
    let mut lines = vec![format!(
        "sweep: {done} of {} points have results ({ok} with a CV ratio) -> {}",
        grid.len(),
        p.display()
    )];
    let (n1, n2) = (sweep.d1.steps, sweep.d2.steps);
    if n1 >= 2 && n2 >= 2 {
        // Plot D2 scaled by a power of ten so that the map is roughly square.
        let span = |r: &Range| (r.to - r.from).abs().max(f64::MIN_POSITIVE);
        let exp = (span(&sweep.d1) / span(&sweep.d2)).log10().round() as i32;
        let factor = 10f64.powi(exp);
        let points: Vec<[f64; 2]> = grid.iter().map(|&(a, b)| [a, b * factor]).collect();
        let mut tris = Vec::new();
        for j in 0..n2 - 1 {
            for i in 0..n1 - 1 {
                let a = j * n1 + i;
                tris.push([a, a + 1, a + n1 + 1]);
                tris.push([a, a + n1 + 1, a + n1]);
            }
        }
        let values: Vec<f64> = found
            .iter()
            .map(|r| r.as_ref().and_then(|r| r.ratio).unwrap_or(f64::NAN))
            .collect();
        if values.iter().any(|v| v.is_finite()) {
            let title = if exp == 0 {
                "CV_x / CV_y (x: D1, y: D2; grey: no propagation / not elliptic)".to_string()
            } else {
                format!("CV_x / CV_y (x: D1, y: D2 x 1e{exp}; grey: no propagation / not elliptic)")
            };
            let img = render_field(&FieldImage {
                points: &points,
                triangles: &tris,
                values: &values,
                range: None,
                colormap: Colormap::Viridis,
                title: &title,
                width: 480,
                draw_edges: false,
            })
            .map_err(|e| StudyError::output(out.join("fig2c.png"), e))?;
            let png = out.join("fig2c.png");
            img.save(&png).map_err(|e| io_err(&png, e))?;
            lines.push(format!("sweep: map -> {}", png.display()));
        }
    }
    Ok(lines)
}
