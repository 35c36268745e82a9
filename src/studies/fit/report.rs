//! The outputs of `mefsim fit`: `summary.json` ([`FitSummary`]), `report.md`,
//! `evaluations.csv`, `comparison.csv` and `png/comparison.png`, and the fitted run in
//! `OUT/best/` (the landscape: [`super::landscape`]).

use super::calls::WallTime;
use super::objective::{Evaluation, Feasibility, Problem};
use super::uncertainty::Uncertainty;
use super::FitFile;
use crate::io::atomic_write;
use crate::io::config::Scenario;
use crate::io::png::{render_field, tile, Colormap, FieldImage};
use crate::sim::observers::progress::Progress;
use crate::sim::scenario::{run_or_resume, RunOptions};
use crate::studies::StudyError;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One fitted parameter in summary.json.
#[derive(Debug, Clone, Serialize)]
pub struct ParameterEstimate {
    /// The key.
    pub key: String,
    /// The estimate.
    pub value: f64,
    /// Its standard error (null where not estimated).
    pub standard_error: Option<f64>,
    /// value ± 1.96 standard errors.
    pub ci95: Option<[f64; 2]>,
    /// The bounds searched.
    pub bounds: [f64; 2],
}

/// Evaluation counts.
#[derive(Debug, Clone, Serialize)]
pub struct EvaluationCounts {
    /// Of the coarse grid.
    pub grid: usize,
    /// Of the local search (out-of-bounds points, not run, included).
    pub local: usize,
    /// For the uncertainty.
    pub uncertainty: usize,
    /// Infeasible among the grid and the local search.
    pub infeasible: usize,
}

/// summary.json of a fit.
#[derive(Debug, Clone, Serialize)]
pub struct FitSummary {
    /// `completed`.
    pub status: &'static str,
    /// The estimates.
    pub parameters: Vec<ParameterEstimate>,
    /// RMS misfit at the estimate (time units).
    pub rms: f64,
    /// The eliminated offset: observed = model + offset.
    pub offset: f64,
    /// Observed points used.
    pub observed_points: usize,
    /// Missing pixels.
    pub missing_points: usize,
    /// The uncertainty.
    pub uncertainty: Uncertainty,
    /// Evaluations.
    pub evaluations: EvaluationCounts,
    /// Remarks (a start replaced, …).
    pub notes: Vec<String>,
    /// Wall time of this call (seconds).
    pub wall_seconds: f64,
    /// Wall time of every call on the output folder, this one included: shards, calls killed
    /// and run again, repeated calls (seconds; concurrent shards add up).
    pub wall_seconds_total: f64,
    /// The calls counted in `wall_seconds_total`.
    pub calls: usize,
}

impl FitSummary {
    /// The summary of a finished fit.
    pub fn new(
        fit: &FitFile,
        problem: &Problem,
        best: &Evaluation,
        unc: &Uncertainty,
        evaluations: EvaluationCounts,
        notes: Vec<String>,
        wall: WallTime,
    ) -> Self {
        let parameters = fit
            .parameter
            .iter()
            .enumerate()
            .map(|(j, p)| {
                let value = best.values[j];
                let se = unc.standard_error[j];
                ParameterEstimate {
                    key: p.key.clone(),
                    value,
                    standard_error: se,
                    ci95: se.map(|s| [value - 1.96 * s, value + 1.96 * s]),
                    bounds: [p.from, p.to],
                }
            })
            .collect();
        Self {
            status: "completed",
            parameters,
            rms: best.rms.unwrap_or(f64::NAN),
            offset: best.offset.unwrap_or(f64::NAN),
            observed_points: problem.data.points.len(),
            missing_points: problem.data.missing,
            uncertainty: unc.clone(),
            evaluations,
            notes,
            wall_seconds: wall.this_call,
            wall_seconds_total: wall.total,
            calls: wall.calls,
        }
    }

    /// The wall time in words: this call's, and the total where earlier calls add to it.
    fn wall_words(&self) -> String {
        if self.calls > 1 {
            format!(
                "{:.1} s (this call; {:.1} s over the {} calls on this folder)",
                self.wall_seconds, self.wall_seconds_total, self.calls
            )
        } else {
            format!("{:.1} s", self.wall_seconds)
        }
    }

    /// What the command prints.
    pub fn lines(&self) -> Vec<String> {
        let mut lines: Vec<String> = self
            .parameters
            .iter()
            .map(|p| match (p.standard_error, p.ci95) {
                (Some(se), Some([lo, hi])) => {
                    format!(
                        "fit: {} = {:.6} ± {:.6} (95 %: {:.6} to {:.6})",
                        p.key, p.value, se, lo, hi
                    )
                }
                _ => format!("fit: {} = {:.6} (no uncertainty estimate)", p.key, p.value),
            })
            .collect();
        let e = &self.evaluations;
        lines.push(format!(
            "fit: RMS misfit {:.4} over {} observed points ({} missing), offset {:.4}; {} evaluations ({} grid, {} local, {} for the uncertainty; {} infeasible), {}",
            self.rms,
            self.observed_points,
            self.missing_points,
            self.offset,
            e.grid + e.local + e.uncertainty,
            e.grid,
            e.local,
            e.uncertainty,
            e.infeasible,
            self.wall_words()
        ));
        lines.extend(self.notes.iter().map(|n| format!("fit: note: {n}")));
        lines
    }
}

fn status_name(s: Feasibility) -> &'static str {
    match s {
        Feasibility::Feasible => "feasible",
        Feasibility::OutOfBounds => "out-of-bounds",
        Feasibility::NotElliptic => "not-elliptic",
        Feasibility::NotPropagating => "not-propagating",
        Feasibility::Failed => "failed",
    }
}

/// The evaluations `rows` as CSV: stage, one column per parameter, status, rms, offset and
/// wall time.
pub(super) fn table(fit: &FitFile, rows: &[(String, &Evaluation)]) -> String {
    let mut csv = String::from("stage");
    for p in &fit.parameter {
        let _ = write!(csv, ",{}", p.key);
    }
    csv.push_str(",status,rms,offset,wall_seconds\n");
    for (stage, e) in rows {
        csv.push_str(stage);
        for v in &e.values {
            let _ = write!(csv, ",{v}");
        }
        let num = |x: Option<f64>| x.map(|x| x.to_string()).unwrap_or_default();
        let _ = writeln!(
            csv,
            ",{},{},{},{}",
            status_name(e.status),
            num(e.rms),
            num(e.offset),
            e.wall_seconds
        );
    }
    csv
}

/// `text` written atomically to `path`.
pub(super) fn write_text(path: &Path, text: &str) -> Result<(), StudyError> {
    atomic_write(path, text.as_bytes()).map_err(|e| StudyError::output(path, e))
}

/// The fitted run with its maps, into `OUT/best/`; returns its folder.
///
/// # Errors
/// The run's failure (it was feasible as an evaluation), outputs.
pub fn fitted_run(
    problem: &Problem,
    best: &Evaluation,
    out: &Path,
    progress: Progress,
) -> Result<PathBuf, StudyError> {
    let mut o = problem.overrides(&best.values);
    o.push("maps.enabled=true".into());
    let s = Scenario::load(&problem.scenario, &o)?;
    let dir = out.join("best");
    run_or_resume(
        &s,
        &RunOptions {
            out_dir: dir.clone(),
            progress,
            ..RunOptions::default()
        },
    )?;
    Ok(dir)
}

/// A Delaunay triangulation of the observed points (for pictures).
fn triangulate(points: &[[f64; 2]]) -> Vec<[usize; 3]> {
    use spade::{DelaunayTriangulation, Point2, Triangulation};
    let mut dt = DelaunayTriangulation::<Point2<f64>>::new();
    let mut index = Vec::with_capacity(points.len());
    for p in points {
        match dt.insert(Point2::new(p[0], p[1])) {
            Ok(h) => index.push(h.index()),
            Err(_) => index.push(usize::MAX),
        }
    }
    // Vertex handle → the first data point inserted at it.
    let mut point_of = vec![usize::MAX; dt.num_vertices()];
    for (k, &h) in index.iter().enumerate() {
        if h != usize::MAX && point_of[h] == usize::MAX {
            point_of[h] = k;
        }
    }
    dt.inner_faces()
        .map(|f| f.vertices().map(|v| point_of[v.fix().index()]))
        .collect()
}

/// One panel of the comparison: title, values, colour range, colour map.
type Panel<'a> = (&'a str, &'a [f64], (f64, f64), Colormap);

/// `png/comparison.png`: the observed map, the fitted one (shifted by the offset) on the same
/// colour range, and the residuals, on a triangulation of the observed points.
fn comparison_picture(
    path: &Path,
    problem: &Problem,
    fitted: &[f64],
    residuals: &[f64],
) -> Result<(), StudyError> {
    let points = &problem.data.points;
    let triangles = triangulate(points);
    let observed = &problem.data.times;
    let lo = observed
        .iter()
        .chain(fitted)
        .copied()
        .fold(f64::INFINITY, f64::min);
    let hi = observed
        .iter()
        .chain(fitted)
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let r = residuals
        .iter()
        .fold(0.0f64, |m, x| m.max(x.abs()))
        .max(1e-12);
    let panels: [Panel; 3] = [
        (
            "observed activation time",
            observed,
            (lo, hi),
            Colormap::Viridis,
        ),
        ("fitted (+ offset)", fitted, (lo, hi), Colormap::Viridis),
        (
            "residual observed - fitted",
            residuals,
            (-r, r),
            Colormap::Coolwarm,
        ),
    ];
    let mut canvases = Vec::new();
    for (title, values, range, colormap) in panels {
        let image = FieldImage {
            points,
            triangles: &triangles,
            values,
            range: Some(range),
            colormap,
            title,
            width: 360,
            draw_edges: false,
        };
        canvases.push(render_field(&image).map_err(|e| StudyError::output(path, e))?);
    }
    tile(&canvases, 3)
        .save(path)
        .map_err(|e| StudyError::output(path, e))
}

/// summary.json, report.md, evaluations.csv, comparison.csv and png/comparison.png.
///
/// # Errors
/// Outputs that cannot be written.
pub fn write_outputs(
    out: &Path,
    problem: &Problem,
    summary: &FitSummary,
    grid: &[Evaluation],
    local: &[Evaluation],
    best: &Evaluation,
    fit: &FitFile,
) -> Result<(), StudyError> {
    let mut rows: Vec<(String, &Evaluation)> = grid
        .iter()
        .enumerate()
        .map(|(k, e)| (format!("grid {k}"), e))
        .collect();
    rows.extend(
        local
            .iter()
            .enumerate()
            .map(|(k, e)| (format!("local {k}"), e)),
    );
    write_text(&out.join("evaluations.csv"), &table(fit, &rows))?;
    let fitted: Vec<f64> = problem
        .data
        .times
        .iter()
        .zip(&best.residuals)
        .map(|(t, r)| t - r)
        .collect();
    let mut csv = String::from("x,y,t_observed,t_fitted,residual\n");
    for (k, p) in problem.data.points.iter().enumerate() {
        let _ = writeln!(
            csv,
            "{},{},{},{},{}",
            p[0], p[1], problem.data.times[k], fitted[k], best.residuals[k]
        );
    }
    write_text(&out.join("comparison.csv"), &csv)?;
    let png = out.join("png");
    std::fs::create_dir_all(&png).map_err(|e| StudyError::output(&png, e))?;
    comparison_picture(
        &png.join("comparison.png"),
        problem,
        &fitted,
        &best.residuals,
    )?;
    write_text(&out.join("report.md"), &markdown_report(out, summary))?;
    let text = serde_json::to_string_pretty(summary)
        .map_err(|e| StudyError::output(out.join("summary.json"), e.to_string()))?;
    write_text(&out.join("summary.json"), &(text + "\n"))
}

/// `report.md`: the estimates with their uncertainty, the misfit, and the landscape (where
/// drawn) and comparison pictures embedded.
fn markdown_report(out: &Path, summary: &FitSummary) -> String {
    let mut md = String::from(
        "# Fit to the observed activation map\n\n| parameter | estimate | standard error | 95 % interval | bounds |\n|---|---:|---:|---|---|\n",
    );
    let g = |v: Option<f64>| v.map_or("–".to_string(), |x| format!("{x:.6}"));
    for p in &summary.parameters {
        let ci = p
            .ci95
            .map_or("–".to_string(), |[a, b]| format!("[{a:.6}, {b:.6}]"));
        let _ = writeln!(
            md,
            "| `{}` | {:.6} | {} | {ci} | [{}, {}] |",
            p.key,
            p.value,
            g(p.standard_error),
            p.bounds[0],
            p.bounds[1]
        );
    }
    let e = &summary.evaluations;
    let _ = write!(
        md,
        "\nRMS misfit {:.4} time units over {} observed points ({} missing), offset {:.4} (observed = model + offset). Uncertainty: {}{}. Evaluations: {} grid, {} local, {} for the uncertainty; {} infeasible. Wall time {}.\n\n",
        summary.rms,
        summary.observed_points,
        summary.missing_points,
        summary.offset,
        summary.uncertainty.method,
        summary
            .uncertainty
            .note
            .as_ref()
            .map_or(String::new(), |n| format!(" ({n})")),
        e.grid,
        e.local,
        e.uncertainty,
        e.infeasible,
        summary.wall_words()
    );
    for n in &summary.notes {
        let _ = writeln!(md, "- {n}");
    }
    if out.join("landscape.png").exists() {
        md.push_str("\n![misfit landscape of the coarse grid](landscape.png)\n");
    }
    md.push_str("\n![observed, fitted and residual activation times](png/comparison.png)\n");
    md
}
