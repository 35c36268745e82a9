//! One evaluation of the fit's objective: the scenario run at a parameter vector, its nodal
//! activation times (the first upward crossing of V*, as `activation_time`) interpolated (P1) at
//! the observed points, and the RMS misfit with the time offset eliminated ([`super::data::misfit`]).
//!
//! A parameter vector the model cannot take is an infeasible point, not a failure: a stress-
//! assisted diffusion that is not elliptic (at the initial load or later in the run), an
//! observed point the wave has not reached by `time.t_end`, a run that fails (Newton, a NaN).
//! Each evaluation is cached in `OUT/evaluations/<key>.json`, so that a killed fit resumes
//! without running a point twice. The key hashes everything that defines the evaluation: the
//! overrides, the scenario file, its mesh file, the data file, the observed map read from it
//! (which a VTU file's `data_array` and `data_missing` select) and the mefsim version
//! ([`Problem::context`]); a cached entry whose residuals do not match the data is run again.

use super::data::{misfit, ObservedMap};
use crate::io::atomic_write;
use crate::io::checkpoint::fnv1a64;
use crate::io::config::Scenario;
use crate::mesh::PointLocator;
use crate::sim::observer::{Observers, RunEnd};
use crate::sim::observers::activation::{lock, ActivationObserver};
use crate::sim::scenario::build_simulation;
use crate::sim::{InputError, SimError};
use crate::studies::StudyError;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Whether the model could be compared with the data at a point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Feasibility {
    /// The run reached every observed point: the misfit is defined.
    Feasible,
    /// Outside the parameter bounds (not run).
    OutOfBounds,
    /// The stress-assisted diffusion lost ellipticity.
    NotElliptic,
    /// The wave did not reach every observed point by `time.t_end`.
    NotPropagating,
    /// The run failed.
    Failed,
}

/// One evaluation (`OUT/evaluations/<key>.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// Parameter values, in the order of the fit file.
    pub values: Vec<f64>,
    /// Feasibility.
    pub status: Feasibility,
    /// Why the point is infeasible.
    pub reason: Option<String>,
    /// RMS misfit (time units), feasible points only.
    pub rms: Option<f64>,
    /// The eliminated time offset τ (observed = model + τ).
    pub offset: Option<f64>,
    /// Residuals t_obs − t_model − τ at the observed points (feasible points only).
    pub residuals: Vec<f64>,
    /// Wall time of the run (seconds).
    pub wall_seconds: f64,
}

impl Evaluation {
    /// An infeasible point (not run, or run without a misfit), and why.
    pub fn infeasible(values: Vec<f64>, status: Feasibility, reason: String) -> Self {
        Self {
            values,
            status,
            reason: Some(reason),
            rms: None,
            offset: None,
            residuals: Vec::new(),
            wall_seconds: 0.0,
        }
    }
}

/// What every evaluation shares.
#[derive(Debug, Clone)]
pub struct Problem {
    /// The scenario file.
    pub scenario: PathBuf,
    /// Overrides of every evaluation (the fit file's `set`, and `quick` under `--quick`).
    pub set: Vec<String>,
    /// The fitted keys.
    pub keys: Vec<String>,
    /// The observed map.
    pub data: ObservedMap,
    /// The cache folder, `OUT/evaluations`.
    pub cache: PathBuf,
    /// Print a line on stderr for every run.
    pub log: bool,
    /// A hash of the scenario file, its mesh file, the data file, the observed map and the
    /// mefsim version: part of every cache key.
    pub context: u64,
}

/// The hash of the bytes of `files` (a missing file hashes as its name), of the observed map
/// `data` (points, times, weights, missing count) and of the mefsim version.
pub fn context_hash(files: &[&Path], data: &ObservedMap) -> u64 {
    let mut bytes = env!("CARGO_PKG_VERSION").as_bytes().to_vec();
    for f in files {
        bytes.extend_from_slice(f.to_string_lossy().as_bytes());
        bytes.extend(std::fs::read(f).unwrap_or_default());
    }
    for (p, (t, w)) in data.points.iter().zip(data.times.iter().zip(&data.weights)) {
        for v in [p[0], p[1], *t, *w] {
            bytes.extend(v.to_le_bytes());
        }
    }
    bytes.extend(data.missing.to_le_bytes());
    fnv1a64(&bytes)
}

impl Problem {
    /// The overrides of the point `values`.
    pub fn overrides(&self, values: &[f64]) -> Vec<String> {
        let mut o = self.set.clone();
        o.extend(
            self.keys
                .iter()
                .zip(values)
                .map(|(k, v)| format!("{k}={v:?}")),
        );
        o.push("coupling.ellipticity=\"propagation-fault\"".into());
        o
    }

    fn cache_path(&self, values: &[f64]) -> PathBuf {
        let text = format!(
            "{:016x}\n{}",
            self.context,
            self.overrides(values).join("\n")
        );
        let key = fnv1a64(text.as_bytes());
        self.cache.join(format!("{key:016x}.json"))
    }

    /// The evaluation of `values`: from the cache, or run (and cached).
    ///
    /// # Errors
    /// Only a cache that cannot be written; the model's failures are infeasible points.
    pub fn evaluate(&self, values: &[f64]) -> Result<Evaluation, StudyError> {
        let path = self.cache_path(values);
        let n = self.data.points.len();
        if let Some(e) = std::fs::read_to_string(&path)
            .ok()
            .and_then(|t| serde_json::from_str::<Evaluation>(&t).ok())
            .filter(|e| e.values == values)
            .filter(|e| e.status != Feasibility::Feasible || e.residuals.len() == n)
        {
            return Ok(e);
        }
        let start = std::time::Instant::now();
        let mut e = self.run(values);
        e.wall_seconds = start.elapsed().as_secs_f64();
        if self.log {
            let at: Vec<String> = self
                .keys
                .iter()
                .zip(values)
                .map(|(k, v)| format!("{k} = {v:.6}"))
                .collect();
            let what = match (e.status, e.rms) {
                (Feasibility::Feasible, Some(rms)) => format!("RMS misfit {rms:.4}"),
                _ => format!("{:?}: {}", e.status, e.reason.as_deref().unwrap_or("")),
            };
            eprintln!(
                "mefsim: fit: {} -> {what} ({:.1} s)",
                at.join(", "),
                e.wall_seconds
            );
        }
        let text =
            serde_json::to_string(&e).map_err(|err| StudyError::output(&path, err.to_string()))?;
        atomic_write(&path, text.as_bytes()).map_err(|err| StudyError::output(&path, err))?;
        Ok(e)
    }

    fn run(&self, values: &[f64]) -> Evaluation {
        let infeasible = |status, reason| Evaluation::infeasible(values.to_vec(), status, reason);
        let s = match Scenario::load(&self.scenario, &self.overrides(values)) {
            Ok(s) => s,
            Err(e) => return infeasible(Feasibility::Failed, e.to_string()),
        };
        let model = match model_times(&s, &self.data.points) {
            Ok(m) => m,
            Err((status, reason)) => return infeasible(status, reason),
        };
        let (rms, offset, residuals) = misfit(&self.data.times, &model, &self.data.weights);
        Evaluation {
            values: values.to_vec(),
            status: Feasibility::Feasible,
            reason: None,
            rms: Some(rms),
            offset: Some(offset),
            residuals,
            wall_seconds: 0.0,
        }
    }
}

/// The scenario's activation times (first upward crossing of V*, nodal, P1 in between) at
/// `points` of the reference configuration, or why it has none: the feasibility and a reason.
///
/// # Errors
/// The infeasibility of the run (not elliptic, a point not reached by `time.t_end` or outside
/// the mesh, a failed run).
pub fn model_times(s: &Scenario, points: &[[f64; 2]]) -> Result<Vec<f64>, (Feasibility, String)> {
    let mut sim = match build_simulation(s) {
        Ok(sim) => sim,
        Err(e @ SimError::Input(InputError::NotAdmissible(_))) => {
            return Err((Feasibility::NotElliptic, e.to_string()))
        }
        Err(e) => return Err((Feasibility::Failed, e.to_string())),
    };
    let activation = ActivationObserver::new(s.analysis.activation_threshold, None);
    let nodal = activation.nodal_times();
    let mut observers = Observers::new();
    observers.push(activation);
    match sim.run_until(s.time.t_end, &mut observers) {
        RunEnd::Completed => {}
        RunEnd::PropagationFault(loss) => return Err((Feasibility::NotElliptic, loss.to_string())),
        RunEnd::Failed(e) => return Err((Feasibility::Failed, e.to_string())),
    }
    let times = lock(&nodal).times.clone();
    let mesh = sim.mesh();
    let locator = PointLocator::new(mesh);
    let model: Vec<f64> = points
        .iter()
        .map(|&p| {
            locator
                .locate(mesh, p)
                .map_or(f64::NAN, |l| l.interpolate(mesh, &times))
        })
        .collect();
    let late = model.iter().filter(|t| t.is_nan()).count();
    if late > 0 {
        return Err((
            Feasibility::NotPropagating,
            format!(
                "{late} of {} observed points not activated by t = {}",
                model.len(),
                s.time.t_end
            ),
        ));
    }
    Ok(model)
}

/// Checks once that every observed point lies in the scenario's mesh.
///
/// # Errors
/// [`StudyError::InputFile`] naming the first point outside.
pub fn check_points_in_mesh(
    s: &Scenario,
    data: &ObservedMap,
    data_path: &Path,
) -> Result<(), StudyError> {
    let (mesh, _) = crate::sim::scenario::build_mesh(s)?;
    let locator = PointLocator::new(&mesh);
    match data
        .points
        .iter()
        .find(|&&p| locator.locate(&mesh, p).is_none())
    {
        Some(p) => Err(StudyError::InputFile {
            path: data_path.to_path_buf(),
            message: format!(
                "the observed point ({}, {}) lies outside the scenario's mesh",
                p[0], p[1]
            ),
        }),
        None => Ok(()),
    }
}
