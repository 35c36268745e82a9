//! The scenario runner: `mefsim run` and `mefsim check`.
//!
//! [`prepare`] turns a validated scenario into a mesh, a [`MonodomainStepper`], the initial
//! state, stimulus node sets and located probes — every check that needs no time stepping, so
//! `mefsim check` runs exactly this. [`run`] then advances the state with an integer step
//! counter (t = n·Δt), tracks activation times (nodes and probes), and writes into the output
//! folder:
//!
//! * `state.pvd` + `vtu/state_NNNNNN.vtu`: V, r, Ta, activation_time (−1 = not activated);
//! * `png/V_tTTTT.TT.png`, `png/r_tTTTT.TT.png`, `png/activation_time.png`;
//! * `probes.csv`: t and V, r, Ta at every probe;
//! * `summary.json`: mesh, time, probes with activation times, conduction velocities, timings.
//!
//! On a numerical failure the outputs written so far stay valid (the PVD is rewritten atomically
//! after each snapshot) and `summary.json` records the failure.

use super::coupled::{self, CoupledSetup, CouplingSummary};
use super::tip_tracking::{TipRecorder, TipTracks, TipsSummary};
use super::AppError;
use crate::analysis::{conduction_velocity, ActivationTimes, ConductionVelocity, Probe};
use crate::fem::{QuadratureRule, TensorField};
use crate::io::checkpoint::{
    fnv1a64, newest_valid_checkpoint, write_checkpoint, CheckpointError, Decoder, Encoder,
};
use crate::io::config::{CouplingMode, EllipticityPolicy, MeshKind, ModelKind, Scenario};
use crate::io::plot::{render_trajectories, Corner, Inset, Series, TrajectoryFigure};
use crate::io::png::{render_field_with_markers, write_field_png, Colormap, FieldImage};
use crate::io::vtu::{write_vtu, Field, PvdWriter};
use crate::io::{atomic_write, LineLog};
use crate::mesh::{
    diffusion_aligned_stretch, gmsh, structured_rectangle, unstructured_rectangle_with_vertices,
    Mesh, MeshQuality, PointLocator,
};
use crate::physics::stimulus::{StimulusKind, Variable};
use crate::solvers::{CgParams, EpState, MonodomainParams, MonodomainStepper, StepError};
use nalgebra::Matrix2;
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// A scenario made ready to run.
pub struct Prepared {
    /// The reference mesh.
    pub mesh: Mesh,
    /// The time stepper with assembled operators.
    pub stepper: MonodomainStepper,
    /// Initial state (initial stimuli applied).
    pub state: EpState,
    /// Located probes, in scenario order.
    pub probes: Vec<Probe>,
    /// For each current stimulus: (index in the scenario, its nodes).
    pub current_nodes: Vec<(usize, Vec<usize>)>,
    /// Number of time steps to t_end.
    pub steps: u64,
    /// How the mesh was obtained.
    pub mesh_source: String,
    /// The mechanics and transfers of an electromechanics run (solved at t = 0).
    pub coupled: Option<CoupledSetup>,
}

/// Builds the mesh of a scenario (generator or Gmsh file), renumbered for locality.
///
/// # Errors
/// [`AppError::Input`] for unreadable or invalid mesh files or generator failures.
pub fn build_mesh(s: &Scenario) -> Result<(Mesh, String), AppError> {
    let m = &s.mesh;
    match &m.file {
        Some(path) => {
            let g =
                gmsh::read_gmsh(path).map_err(|e| AppError::Input(format!("mesh.file: {e}")))?;
            let mut mesh = Mesh::new(g.nodes, g.triangles, g.lines)
                .map_err(|e| AppError::Input(format!("mesh.file {}: {e}", path.display())))?;
            mesh.renumber_spatially();
            Ok((mesh, format!("file {}", path.display())))
        }
        None => {
            let [lx, ly] = m.size;
            let stretch = if m.align_to_diffusion {
                let [axx, ayy, _] = s.diffusion.anisotropy;
                diffusion_aligned_stretch(axx, ayy)
            } else {
                [1.0, 1.0]
            };
            let (lx, ly) = (lx / stretch[0], ly / stretch[1]);
            let mut mesh = match m.kind {
                MeshKind::Unstructured => {
                    // The mechanics on this mesh needs its pinned points as vertices.
                    let pins: Vec<[f64; 2]> = match s.scenario.model {
                        ModelKind::Electrophysiology => vec![],
                        _ if s.mechanics.mesh_h.is_some() => vec![],
                        _ => s.mechanics.pin.iter().map(|p| p.position).collect(),
                    };
                    unstructured_rectangle_with_vertices(lx, ly, m.h, &pins)
                }
                MeshKind::Structured => structured_rectangle(
                    lx,
                    ly,
                    (lx / m.h).round().max(1.0) as usize,
                    (ly / m.h).round().max(1.0) as usize,
                ),
            }
            .map_err(|e| AppError::Input(format!("mesh: {e}")))?;
            let kind = match m.kind {
                MeshKind::Unstructured => "unstructured",
                MeshKind::Structured => "structured",
            };
            let [lx, ly] = m.size;
            if m.align_to_diffusion {
                mesh.stretch(stretch);
                Ok((
                    mesh,
                    format!(
                        "{kind} rectangle {lx} x {ly}, h = {} aligned to the diffusion tensor \
                         (stretched {:.4} along x, {:.4} along y)",
                        m.h, stretch[0], stretch[1]
                    ),
                ))
            } else {
                Ok((mesh, format!("{kind} rectangle {lx} x {ly}, h = {}", m.h)))
            }
        }
    }
}

pub(crate) fn step_error(e: StepError, t: f64, mesh: &Mesh) -> AppError {
    match e {
        StepError::NonFinite {
            variable,
            node,
            value,
        } => AppError::Numerical(format!(
            "numerical failure at t = {t}: {variable} = {value} at node {node} (X = {:?}); \
             reduce time.dt or check the kinetics parameters",
            mesh.points.get(node).copied().unwrap_or([f64::NAN; 2])
        )),
        StepError::Unstable { .. } => AppError::Input(format!("time.dt: {e}")),
        other => AppError::LinearSolver(format!("linear solver failed at t = {t}: {other}")),
    }
}

/// Everything `mefsim check` verifies, and the set-up of `mefsim run`.
///
/// # Errors
/// [`AppError::Input`] for mesh problems, probes outside the mesh, stimuli that touch no node,
/// unstable Δt; [`AppError::LinearSolver`] if the operator cannot be factorised.
pub fn prepare(s: &Scenario) -> Result<Prepared, AppError> {
    let (mesh, mesh_source) = build_mesh(s)?;
    let coupled = if s.scenario.model == ModelKind::Electromechanics {
        Some(coupled::build(s, &mesh)?)
    } else {
        None
    };
    let [axx, ayy, axy] = s.diffusion.anisotropy;
    let d = match &coupled {
        Some(c) => c.field.clone(),
        None => TensorField::constant(
            &mesh,
            QuadratureRule::triangle(1),
            Matrix2::new(axx, axy, axy, ayy) * s.diffusion.d0,
        ),
    };
    let params = MonodomainParams {
        dt: s.time.dt,
        scheme: s.time.scheme,
        mass: s.solver.mass,
        solver: s.solver.linear,
        cg: CgParams {
            rel_tol: s.solver.cg_rel_tol,
            max_iter: s.solver.cg_max_iter,
            ..CgParams::default()
        },
        precision: s.solver.cg_precision,
        kinetics: s.electro.kinetics(),
        tension: s.electro.tension(),
    };
    let stepper =
        MonodomainStepper::new(&mesh, &d, params).map_err(|e| step_error(e, 0.0, &mesh))?;
    let e = &s.electro;
    let mut state = EpState::uniform(mesh.n_nodes(), e.v_init, e.r_init, e.ta_init);
    let mut current_nodes = Vec::new();
    for (i, st) in s.stimulus.iter().enumerate() {
        let nodes: Vec<usize> = (0..mesh.n_nodes())
            .filter(|&n| st.region.contains(mesh.points[n]))
            .collect();
        if nodes.is_empty() {
            return Err(AppError::Input(format!(
                "stimulus.{i}: region {:?} contains no mesh node (mesh bounding box {:?})",
                st.region,
                mesh.bounding_box()
            )));
        }
        match st.kind {
            StimulusKind::Initial => {
                let field = match st.variable {
                    Variable::V => &mut state.v,
                    Variable::R => &mut state.r,
                    Variable::Ta => &mut state.ta,
                };
                for &n in &nodes {
                    field[n] = st.value;
                }
            }
            StimulusKind::Current => current_nodes.push((i, nodes)),
        }
    }
    let probes = locate_probes(s, &mesh)?;
    let steps = (s.time.t_end / s.time.dt - 1e-9).ceil().max(1.0) as u64;
    Ok(Prepared {
        mesh,
        stepper,
        state,
        probes,
        current_nodes,
        steps,
        mesh_source,
        coupled,
    })
}

/// The scenario's probes located in `mesh`.
///
/// # Errors
/// [`AppError::Input`] for a probe outside the mesh.
pub fn locate_probes(s: &Scenario, mesh: &Mesh) -> Result<Vec<Probe>, AppError> {
    let locator = PointLocator::new(mesh);
    s.probe
        .iter()
        .map(|p| {
            Probe::new(&p.name, p.position, mesh, &locator).ok_or_else(|| {
                AppError::Input(format!(
                    "probe `{}` at {:?} lies outside the mesh (bounding box {:?})",
                    p.name,
                    p.position,
                    mesh.bounding_box()
                ))
            })
        })
        .collect()
}

/// Options of [`run`].
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Output folder.
    pub out_dir: PathBuf,
    /// Show a progress bar (on a terminal).
    pub progress: bool,
    /// Continue from the newest valid checkpoint in `out_dir/checkpoints/`.
    pub resume: bool,
    /// Refuse an output folder that holds a previous run's outputs (the CLI without
    /// `--force`); library callers that manage their own folders leave it off.
    pub refuse_previous_run: bool,
}

/// `summary.json`, probe entry.
#[derive(Debug, Clone, Serialize)]
pub struct ProbeSummary {
    /// Reference position.
    pub reference: [f64; 2],
    /// Deformed position (= reference without mechanics).
    pub deformed: [f64; 2],
    /// First upward crossing of the activation threshold; null if never activated.
    pub activation_time: Option<f64>,
}

/// `summary.json`, conduction velocities.
#[derive(Debug, Clone, Serialize, Default)]
pub struct CvSummary {
    /// CV from the `analysis.cv_x` pair (null if not measurable).
    pub x: Option<f64>,
    /// CV from the `analysis.cv_y` pair.
    pub y: Option<f64>,
    /// x / y.
    pub ratio: Option<f64>,
    /// The measurements behind x and y.
    pub pairs: Vec<ConductionVelocity>,
}

/// `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// `completed` or `failed`.
    pub status: String,
    /// The error message of a failed run.
    pub error: Option<String>,
    /// mefsim version.
    pub version: String,
    /// Mesh size and quality.
    pub mesh: MeshSummary,
    /// Time discretisation.
    pub time: TimeSummary,
    /// Probes by name.
    pub probes: serde_json::Map<String, serde_json::Value>,
    /// Conduction velocities.
    pub conduction_velocity: CvSummary,
    /// Fraction of nodes activated by the end.
    pub activated_fraction: f64,
    /// Latest nodal activation time (the time the whole activated region was reached).
    pub last_activation_time: Option<f64>,
    /// Wall-clock time of the whole run (seconds; varies between runs).
    pub wall_seconds: f64,
    /// Wall-clock split (seconds; varies between runs).
    pub timings: TimingSummary,
    /// Electromechanics: mechanics mesh, updates, Newton iterations, ellipticity, cost.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coupling: Option<CouplingSummary>,
    /// Spiral tips (`[tips]`): trajectories, period, core, drift.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tips: Option<TipsSummary>,
}

/// `summary.json`, mesh entry.
#[derive(Debug, Clone, Serialize)]
pub struct MeshSummary {
    /// Generator or file.
    pub source: String,
    /// Quality figures.
    #[serde(flatten)]
    pub quality: MeshQuality,
}

/// `summary.json`, time entry.
#[derive(Debug, Clone, Serialize)]
pub struct TimeSummary {
    /// Δt.
    pub dt: f64,
    /// Final time reached.
    pub t_end: f64,
    /// Steps taken.
    pub steps: u64,
    /// Diffusion scheme.
    pub scheme: crate::solvers::TimeScheme,
    /// Linear solver.
    pub linear_solver: crate::solvers::LinearSolverKind,
    /// Mass matrix.
    pub mass: crate::solvers::MassKind,
    /// Mean CG iterations per step (0 for Cholesky).
    pub cg_iterations_per_step: f64,
}

/// `summary.json`, wall-clock split.
#[derive(Debug, Clone, Serialize, Default)]
pub struct TimingSummary {
    /// Mesh, assembly, factorisation.
    pub setup: f64,
    /// Reaction updates.
    pub reaction: f64,
    /// Linear solves.
    pub solve: f64,
    /// Writing outputs.
    pub output: f64,
}

fn io_err(what: &Path, e: impl std::fmt::Display) -> AppError {
    AppError::Output(format!("cannot write {}: {e}", what.display()))
}

/// Output cadence in steps for an interval in time units (0 → never, except first/last).
fn cadence(every: f64, dt: f64) -> Option<u64> {
    (every > 0.0).then(|| ((every / dt).round() as u64).max(1))
}

struct Outputs<'a> {
    dir: &'a Path,
    mesh: &'a Mesh,
    /// Electromechanics: displacement at the nodes, deformed positions, and the reference
    /// diffusion tensor per triangle (for the VTU and the pictures on the deformed body).
    deformation: Option<Deformation>,
    /// Probe positions (deformed when coupled) and names, marked on the V and r pictures.
    markers: Vec<([f64; 2], String)>,
    pvd: PvdWriter,
    probes_csv: LineLog,
    png_width: u32,
    /// Decimals of t in picture file names: enough to tell two snapshots apart.
    time_decimals: usize,
    seconds: f64,
}

/// Probe names at their (deformed) positions.
fn probe_markers(
    mesh: &Mesh,
    probes: &[Probe],
    coupled: Option<&CoupledSetup>,
) -> Vec<([f64; 2], String)> {
    let disp = coupled.map(|c| (c.displacement.0.as_slice(), c.displacement.1.as_slice()));
    probes
        .iter()
        .map(|p| (p.deformed(mesh, disp), p.name.clone()))
        .collect()
}

struct Deformation {
    displacement: Vec<[f64; 2]>,
    deformed: Vec<[f64; 2]>,
    diffusion: Vec<[f64; 4]>,
}

impl Deformation {
    fn new(mesh: &Mesh, c: &CoupledSetup) -> Self {
        let (ux, uy) = &c.displacement;
        let displacement: Vec<[f64; 2]> = ux.iter().zip(uy).map(|(a, b)| [*a, *b]).collect();
        let deformed = mesh
            .points
            .iter()
            .zip(&displacement)
            .map(|(p, u)| [p[0] + u[0], p[1] + u[1]])
            .collect();
        let diffusion = (0..mesh.n_triangles())
            .map(|t| {
                let d = c.field.element_mean(t);
                [d[(0, 0)], d[(0, 1)], d[(1, 0)], d[(1, 1)]]
            })
            .collect();
        Self {
            displacement,
            deformed,
            diffusion,
        }
    }
}

impl Outputs<'_> {
    fn vtu(
        &mut self,
        n: u64,
        t: f64,
        state: &EpState,
        act: &ActivationTimes,
        coupled: Option<&CoupledSetup>,
    ) -> Result<(), AppError> {
        let start = Instant::now();
        let name = format!("vtu/state_{n:08}.vtu");
        let path = self.dir.join(&name);
        let at: Vec<f64> = act
            .times
            .iter()
            .map(|&x| if x.is_nan() { -1.0 } else { x })
            .collect();
        let fields = [
            Field::scalar("V", &state.v),
            Field::scalar("r", &state.r),
            Field::scalar("Ta", &state.ta),
            Field::scalar("activation_time", &at),
        ];
        let mut point_fields = fields.to_vec();
        let mut cell_fields = Vec::new();
        let tensors = coupled.map(|c| super::glyphs::element_tensors(self.mesh, c));
        let full = |f: fn(&crate::coupling::ElementTensors) -> &Matrix2<f64>| -> Vec<[f64; 4]> {
            tensors
                .iter()
                .flatten()
                .map(|e| {
                    let m = f(e);
                    [m[(0, 0)], m[(0, 1)], m[(1, 0)], m[(1, 1)]]
                })
                .collect()
        };
        let (pullback, pk2, cauchy) =
            (full(|e| &e.pullback), full(|e| &e.pk2), full(|e| &e.cauchy));
        let pressure: Vec<f64> = tensors.iter().flatten().map(|e| e.pressure).collect();
        if let Some(d) = &self.deformation {
            point_fields.push(Field::vector2("displacement", &d.displacement));
            cell_fields.push(Field::tensor2("diffusion_tensor_reference", &d.diffusion));
        }
        if tensors.is_some() {
            cell_fields.push(Field::tensor2("diffusion_pullback_D0_Cinv", &pullback));
            cell_fields.push(Field::tensor2("second_piola_kirchhoff", &pk2));
            cell_fields.push(Field::tensor2("cauchy_stress", &cauchy));
            cell_fields.push(Field::scalar("pressure", &pressure));
        }
        write_vtu(
            &path,
            &self.mesh.points,
            &self.mesh.triangles,
            &point_fields,
            &cell_fields,
        )
        .map_err(|e| io_err(&path, e))?;
        self.pvd
            .push(t, &name)
            .map_err(|e| io_err(&self.dir.join("state.pvd"), e))?;
        self.seconds += start.elapsed().as_secs_f64();
        Ok(())
    }

    fn png(&mut self, t: f64, state: &EpState) -> Result<(), AppError> {
        let start = Instant::now();
        for (name, values, range, map) in [
            ("V", &state.v, (0.0f64, 1.0f64), Colormap::Turbo),
            ("r", &state.r, (0.0, 2.5), Colormap::Viridis),
        ] {
            let d = self.time_decimals;
            let path = self
                .dir
                .join(format!("png/{name}_t{t:0w$.d$}.png", w = d + 6));
            let title = format!("{name}   t = {t:.2}");
            let (lo, hi) = values.iter().fold(range, |(a, b), &v| (a.min(v), b.max(v)));
            let image = FieldImage {
                points: self
                    .deformation
                    .as_ref()
                    .map_or(&self.mesh.points, |d| &d.deformed),
                triangles: &self.mesh.triangles,
                values,
                range: Some((lo, hi)),
                colormap: map,
                title: &title,
                width: self.png_width,
                draw_edges: false,
            };
            render_field_with_markers(&image, &self.markers)
                .and_then(|c| c.save(&path))
                .map_err(|e| io_err(&path, e))?;
        }
        self.seconds += start.elapsed().as_secs_f64();
        Ok(())
    }

    /// `png/tips.png`: the longest tip trajectory of each method (reference configuration).
    fn tip_plot(&mut self, tracks: &TipTracks, from: f64) -> Result<(), AppError> {
        let start = Instant::now();
        let paths: Vec<Vec<[f64; 2]>> = tracks
            .longest
            .iter()
            .map(|(_, t)| t.iter().map(|s| s.1).collect())
            .collect();
        if paths.iter().all(|p| p.len() < 2) {
            return Ok(());
        }
        let series: Vec<Series> = tracks
            .longest
            .iter()
            .zip(&paths)
            .map(|((label, _), pts)| Series {
                label,
                points: pts,
                colour: None,
                markers: false,
            })
            .collect();
        // Zoom on where the tips spent the last third of the time: the core at late times.
        // The zoom follows the isoline tip when there is one (the max-|grad r| tip may sit on
        // a boundary once the spiral has left), and stays inside the domain.
        let (bmin, bmax) = self.mesh.bounding_box();
        let zoom = paths
            .iter()
            .rev()
            .find(|p| p.len() >= 2)
            .unwrap_or(&paths[0]);
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for q in &zoom[zoom.len() * 2 / 3..] {
            for k in 0..2 {
                lo[k] = lo[k].min(q[k]);
                hi[k] = hi[k].max(q[k]);
            }
        }
        let span = (bmax[0] - bmin[0]).min(bmax[1] - bmin[1]);
        let half = (0.5 * (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1.0) * 1.3).min(0.25 * span);
        let mut c = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
        for k in 0..2 {
            c[k] = c[k].clamp(bmin[k] + half, bmax[k] - half);
        }
        let title = format!("spiral tips, reference configuration, t >= {from}");
        let fig = TrajectoryFigure {
            title: &title,
            x_label: "X",
            y_label: "Y",
            trajectories: &series,
            domain: [bmin, bmax],
            inset: Some(Inset {
                region: [[c[0] - half, c[1] - half], [c[0] + half, c[1] + half]],
                corner: if c[0] < 0.5 * (bmin[0] + bmax[0]) {
                    Corner::TopRight
                } else {
                    Corner::TopLeft
                },
                fraction: 0.4,
            }),
            legend: Some(if c[0] < 0.5 * (bmin[0] + bmax[0]) {
                Corner::BottomRight
            } else {
                Corner::BottomLeft
            }),
            size: [self.png_width.max(800), self.png_width.max(800)],
        };
        let path = self.dir.join("png/tips.png");
        render_trajectories(&fig)
            .and_then(|c| c.save(&path))
            .map_err(|e| io_err(&path, e))?;
        self.seconds += start.elapsed().as_secs_f64();
        Ok(())
    }

    fn probe_row(&mut self, t: f64, state: &EpState, probes: &[Probe]) -> Result<(), AppError> {
        let mut line = format!("{t}");
        for p in probes {
            for f in [&state.v, &state.r, &state.ta] {
                line.push_str(&format!(",{}", p.value(self.mesh, f)));
            }
        }
        writeln!(self.probes_csv, "{line}").map_err(|e| io_err(&self.dir.join("probes.csv"), e))
    }
}

/// Makes `dir` ready for a run's outputs: refuses a folder holding `vtu/` or `png/` folders that
/// mefsim did not write, and with `refuse_previous_run` one that holds a previous run's outputs;
/// otherwise removes a previous run's `summary.json`, tables and checkpoints (they must not
/// outlive the outputs they describe) and recreates empty `vtu/` and `png/` folders.
///
/// # Errors
/// [`AppError::Input`] for a foreign or (with `refuse_previous_run`) previous run's folder,
/// [`AppError::Output`] for I/O failures.
pub fn prepare_output_dir(dir: &Path, refuse_previous_run: bool) -> Result<(), AppError> {
    // Only folders that a previous mefsim run wrote are cleaned: never delete a user's own
    // `vtu/` or `png/` folder.
    let ours = dir.join("state.pvd").exists()
        || dir.join("summary.json").exists()
        || dir.join("checkpoints").exists();
    if ours && refuse_previous_run {
        let what = if dir.join("checkpoints").exists() {
            "; `--resume` continues it from its newest checkpoint"
        } else {
            ""
        };
        return Err(AppError::Input(format!(
            "--out {}: it holds the outputs of a previous run{what}; `--force` overwrites them, \
             or choose another output folder",
            dir.display()
        )));
    }
    for sub in ["vtu", "png"] {
        if dir.join(sub).exists() && !ours {
            return Err(AppError::Input(format!(
                "--out {}: it already holds a {sub}/ folder that mefsim did not write; choose another output folder",
                dir.display()
            )));
        }
    }
    // A previous run's summary (and probe table) must not outlive the outputs it describes.
    for name in ["summary.json", "probes.csv", "coupling.csv", "tips.csv"] {
        let stale = dir.join(name);
        if stale.exists() {
            std::fs::remove_file(&stale).map_err(|e| io_err(&stale, e))?;
        }
    }
    let checkpoints = dir.join("checkpoints");
    if checkpoints.exists() {
        std::fs::remove_dir_all(&checkpoints).map_err(|e| io_err(&checkpoints, e))?;
    }
    for sub in ["vtu", "png"] {
        let p = dir.join(sub);
        if p.exists() {
            std::fs::remove_dir_all(&p).map_err(|e| io_err(&p, e))?;
        }
        std::fs::create_dir_all(&p).map_err(|e| io_err(&p, e))?;
    }
    Ok(())
}

/// Identifies the run a checkpoint belongs to: the scenario as resolved (file and `--set`
/// overrides, but not `[checkpoint]`, which may change between the run and its resume) and
/// the mesh's coordinates and connectivity (a mesh file may change on disk).
pub fn run_fingerprint(s: &Scenario, mesh: &Mesh) -> u64 {
    let mut resolved = s.clone();
    resolved.checkpoint = Default::default();
    let mut bytes = serde_json::to_vec(&resolved).unwrap_or_default();
    for p in &mesh.points {
        bytes.extend_from_slice(&p[0].to_le_bytes());
        bytes.extend_from_slice(&p[1].to_le_bytes());
    }
    for t in &mesh.triangles {
        for &v in t {
            bytes.extend_from_slice(&(v as u64).to_le_bytes());
        }
    }
    fnv1a64(&bytes)
}

/// The state of a run between two steps that is not rebuilt from the scenario.
struct RunState<'a> {
    step: u64,
    state: &'a EpState,
    history: [&'a [f64]; 3],
    timings: crate::solvers::StepTimings,
    act: &'a ActivationTimes,
    probe_act: &'a ActivationTimes,
    pvd: &'a [(f64, String)],
    output_seconds: f64,
    wall_seconds: f64,
}

/// The tables a checkpoint records the length of (flushed first).
struct Tables<'a> {
    probes: &'a mut LineLog,
    probes_path: &'a Path,
    coupling: Option<&'a mut LineLog>,
    coupling_path: &'a Path,
}

fn encode_run_state(e: &mut Encoder, r: &RunState, table_lengths: [u64; 2]) {
    e.tag("run");
    e.u64(r.step);
    e.f64s(&r.state.v);
    e.f64s(&r.state.r);
    e.f64s(&r.state.ta);
    for h in r.history {
        e.f64s(h);
    }
    let t = r.timings;
    e.u64(t.steps);
    e.u64(t.cg_iterations);
    for d in [t.reaction, t.assembly, t.solve] {
        e.f64(d.as_secs_f64());
    }
    for a in [r.act, r.probe_act] {
        e.f64s(&a.times);
        e.f64s(a.previous());
    }
    e.u64(r.pvd.len() as u64);
    for (t, name) in r.pvd {
        e.f64(*t);
        e.str(name);
    }
    e.u64(table_lengths[0]);
    e.u64(table_lengths[1]);
    e.f64(r.output_seconds);
    e.f64(r.wall_seconds);
}

/// Flushes the tables and writes a checkpoint of `r` (plus the coupled and tip-tracker state)
/// into `dir`.
fn save_checkpoint(
    dir: &Path,
    fingerprint: u64,
    keep: usize,
    r: &RunState,
    tables: Tables,
    coupled: Option<&CoupledSetup>,
    tips: Option<&mut TipRecorder>,
) -> Result<(), AppError> {
    tables
        .probes
        .flush()
        .map_err(|e| io_err(tables.probes_path, e))?;
    let mut coupling_len = 0;
    if let Some(w) = tables.coupling {
        w.flush().map_err(|e| io_err(tables.coupling_path, e))?;
        coupling_len = w.len();
    }
    let mut e = Encoder::new();
    encode_run_state(&mut e, r, [tables.probes.len(), coupling_len]);
    if let Some(c) = coupled {
        c.save(&mut e);
    }
    if let Some(tr) = tips {
        tr.save(&mut e)?;
    }
    write_checkpoint(dir, fingerprint, r.step, &e.into_bytes(), keep)
        .map_err(|e| io_err(dir, e))?;
    Ok(())
}

/// The state before the EP step that precedes a staggered mechanics update, kept so that a
/// failing update (Newton, inversion) leaves a checkpoint of the last converged state: a
/// resume from it repeats that step and meets the same failure, in seconds instead of the
/// whole run.
struct BeforeUpdate {
    state: EpState,
    history: [Vec<f64>; 3],
    timings: crate::solvers::StepTimings,
    mechanics: Vec<f64>,
    tension: Vec<f64>,
    /// The EP diffusion field (a failing stress → diffusion transfer stops part-way).
    field: Vec<nalgebra::Matrix2<f64>>,
    /// The coupling counters (a failing update may have counted its Newton iterations).
    summary: Option<CouplingSummary>,
    valid: bool,
}

/// What [`encode_run_state`] wrote, read back into the freshly prepared run.
struct Restored {
    step: u64,
    act: ActivationTimes,
    probe_act: ActivationTimes,
    pvd: Vec<(f64, String)>,
    probes_len: u64,
    coupling_len: u64,
    output_seconds: f64,
    wall_seconds: f64,
}

fn decode_run_state(
    d: &mut Decoder,
    state: &mut EpState,
    stepper: &mut MonodomainStepper,
    threshold: f64,
    n_probes: usize,
) -> Result<Restored, CheckpointError> {
    d.tag("run")?;
    let step = d.u64()?;
    let n = state.v.len();
    state.v = d.f64s_len(n, "V")?;
    state.r = d.f64s_len(n, "r")?;
    state.ta = d.f64s_len(n, "Ta")?;
    let h = [
        d.f64s_len(n, "CG history")?,
        d.f64s_len(n, "CG history")?,
        d.f64s_len(n, "CG history")?,
    ];
    let mut t = stepper.timings();
    t.steps = d.u64()?;
    t.cg_iterations = d.u64()?;
    for slot in [&mut t.reaction, &mut t.assembly, &mut t.solve] {
        *slot = std::time::Duration::from_secs_f64(d.f64()?.max(0.0));
    }
    stepper.restore_history([&h[0], &h[1], &h[2]], t);
    let mut acts = Vec::with_capacity(2);
    for len in [n, n_probes] {
        let times = d.f64s_len(len, "activation times")?;
        let previous = d.f64s_len(len, "activation history")?;
        acts.push(ActivationTimes::from_parts(threshold, times, previous));
    }
    let probe_act = acts.pop().expect("two entries");
    let act = acts.pop().expect("two entries");
    let k = d.u64()?;
    let mut pvd = Vec::new();
    for _ in 0..k {
        let t = d.f64()?;
        pvd.push((t, d.str()?));
    }
    Ok(Restored {
        step,
        act,
        probe_act,
        pvd,
        probes_len: d.u64()?,
        coupling_len: d.u64()?,
        output_seconds: d.f64()?,
        wall_seconds: d.f64()?,
    })
}

/// [`run`] that continues from `opts.out_dir`'s newest checkpoint when it has one of this
/// scenario, and otherwise starts afresh (overwriting the folder): what `sweep` and
/// `reproduce` do with each of their runs, so that a killed command, run again, loses at most
/// one checkpoint interval per run (a finished run is redone from its last checkpoint, which
/// rewrites the same outputs).
///
/// # Errors
/// As [`run`].
pub fn run_or_resume(s: &Scenario, opts: &RunOptions) -> Result<Summary, AppError> {
    let has_checkpoint = crate::io::checkpoint::list_steps(&opts.out_dir.join("checkpoints"))
        .is_ok_and(|v| !v.is_empty());
    if has_checkpoint {
        let resume = RunOptions {
            resume: true,
            ..opts.clone()
        };
        match run(s, &resume) {
            Err(AppError::Input(m)) if m.starts_with("--resume") => {}
            other => return other,
        }
    }
    run(
        s,
        &RunOptions {
            resume: false,
            refuse_previous_run: false,
            ..opts.clone()
        },
    )
}

/// Runs a prepared scenario to t_end, writing all outputs into `opts.out_dir`.
///
/// # Errors
/// [`AppError::Output`] for I/O failures; [`AppError::Numerical`] / [`AppError::LinearSolver`]
/// for failures of a step (outputs so far are kept and `summary.json` says `failed`).
pub fn run(s: &Scenario, opts: &RunOptions) -> Result<Summary, AppError> {
    let wall = Instant::now();
    let Prepared {
        mesh,
        mut stepper,
        mut state,
        probes,
        current_nodes,
        steps,
        mesh_source,
        mut coupled,
    } = prepare(s)?;
    let setup_seconds = wall.elapsed().as_secs_f64();
    let dir = opts.out_dir.as_path();
    let fingerprint = run_fingerprint(s, &mesh);
    let ck_dir = dir.join("checkpoints");
    let threshold = s.analysis.activation_threshold;
    let checkpoint = if opts.resume {
        let (found, skipped) = newest_valid_checkpoint(&ck_dir, fingerprint)
            .map_err(|e| AppError::Input(format!("--resume: {e}")))?;
        for (p, why) in &skipped {
            eprintln!("mefsim: skipping checkpoint {}: {why}", p.display());
        }
        let Some(file) = found else {
            let why: Vec<String> = skipped
                .iter()
                .map(|(p, e)| format!("{}: {e}", p.display()))
                .collect();
            return Err(AppError::Input(format!(
                "--resume: no usable checkpoint in {}{}; run without --resume to start afresh",
                ck_dir.display(),
                if why.is_empty() {
                    String::new()
                } else {
                    format!(" ({})", why.join("; "))
                }
            )));
        };
        eprintln!(
            "mefsim: resuming from {} (t = {})",
            file.path.display(),
            file.step as f64 * s.time.dt
        );
        Some(file)
    } else {
        prepare_output_dir(dir, opts.refuse_previous_run)?;
        None
    };
    let mut decoder = checkpoint.as_ref().map(|f| Decoder::new(&f.payload));
    let restored = match decoder.as_mut() {
        Some(d) => {
            let bad = |e: CheckpointError| AppError::Input(format!("--resume: checkpoint: {e}"));
            let r = decode_run_state(d, &mut state, &mut stepper, threshold, probes.len())
                .map_err(bad)?;
            if r.step >= steps {
                return Err(AppError::Input(format!(
                    "--resume: the checkpoint is at step {} but the run has {steps} steps",
                    r.step
                )));
            }
            if let Some(c) = coupled.as_mut() {
                c.restore(d)?;
                stepper
                    .set_diffusion(&mesh, &c.field)
                    .map_err(|e| step_error(e, r.step as f64 * s.time.dt, &mesh))?;
            }
            // A resumed run's summary describes the resumed outputs; the old one goes.
            let stale = dir.join("summary.json");
            if stale.exists() {
                std::fs::remove_file(&stale).map_err(|e| io_err(&stale, e))?;
            }
            Some(r)
        }
        None => None,
    };
    let csv_path = dir.join("probes.csv");
    let csv = match &restored {
        Some(r) => LineLog::resume(&csv_path, r.probes_len)
            .map_err(|e| AppError::Input(format!("--resume: {}: {e}", csv_path.display())))?,
        None => {
            let mut csv = LineLog::create(&csv_path).map_err(|e| io_err(&csv_path, e))?;
            let mut header = String::from("t");
            for p in &probes {
                for f in ["V", "r", "Ta"] {
                    header.push_str(&format!(",{}_{f}", p.name));
                }
            }
            writeln!(csv, "{header}").map_err(|e| io_err(&csv_path, e))?;
            csv
        }
    };
    let mut out = Outputs {
        dir,
        mesh: &mesh,
        deformation: coupled.as_ref().map(|c| Deformation::new(&mesh, c)),
        markers: probe_markers(&mesh, &probes, coupled.as_ref()),
        pvd: PvdWriter::with_entries(
            &dir.join("state.pvd"),
            restored.as_ref().map(|r| r.pvd.clone()).unwrap_or_default(),
        ),
        probes_csv: csv,
        png_width: s.output.png_width,
        time_decimals: ((-(s.output.png_every.max(s.time.dt)).log10())
            .ceil()
            .max(0.0) as usize)
            .max(2),
        seconds: restored.as_ref().map_or(0.0, |r| r.output_seconds),
    };
    let dt = s.time.dt;
    let mut probe_values: Vec<f64> = probes.iter().map(|p| p.value(&mesh, &state.v)).collect();
    let coupling_len = restored.as_ref().map_or(0, |r| r.coupling_len);
    let (n_start, wall_before, mut act, mut probe_act) = match restored {
        Some(r) => (r.step, r.wall_seconds, r.act, r.probe_act),
        None => (
            0,
            0.0,
            ActivationTimes::new(threshold, 0.0, &state.v),
            ActivationTimes::new(threshold, 0.0, &probe_values),
        ),
    };
    let (vtu_k, png_k, probe_k) = (
        cadence(s.output.vtu_every, dt),
        cadence(s.output.png_every, dt),
        cadence(s.output.probe_every, dt).or(Some(1)),
    );
    let ck_k = cadence(s.checkpoint.every, dt);
    if n_start == 0 {
        out.vtu(0, 0.0, &state, &act, coupled.as_ref())?;
        out.probe_row(0.0, &state, &probes)?;
        if png_k.is_some() {
            out.png(0.0, &state)?;
        }
    } else {
        out.pvd
            .rewrite()
            .map_err(|e| io_err(&dir.join("state.pvd"), e))?;
    }
    let bar = if opts.progress {
        let b = indicatif::ProgressBar::new(steps);
        b.set_position(n_start);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{spinner} t = {msg} [{bar:40}] {percent}% eta {eta}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let mut i_stim = vec![0.0; mesh.n_nodes()];
    let mut active: Vec<bool> = vec![false; current_nodes.len()];
    let mut failure: Option<AppError> = None;
    let mut propagation_fault: Option<String> = None;
    let mech_k = cadence(s.coupling.mechanics_every, dt);
    let fixed_point = coupled.is_some() && s.coupling.mode == CouplingMode::FixedPoint;
    // coupling.csv: one row per mechanics update (staggered: t, Newton iterations, 0, min
    // eigenvalue of d) or per step (fixed point: t, iterations, final increment, min eigenvalue).
    let coupling_path = dir.join("coupling.csv");
    let mut coupling_csv = match (&coupled, &checkpoint) {
        (None, _) => None,
        (Some(_), Some(_)) => {
            Some(LineLog::resume(&coupling_path, coupling_len).map_err(|e| {
                AppError::Input(format!("--resume: {}: {e}", coupling_path.display()))
            })?)
        }
        (Some(_), None) => {
            let p = &coupling_path;
            let mut w = LineLog::create(p).map_err(|e| io_err(p, e))?;
            let header = if fixed_point {
                "t,fixed_point_iterations,final_increment,min_eigenvalue_d"
            } else {
                "t,newton_iterations,fixed_point_iterations,min_eigenvalue_d"
            };
            writeln!(w, "{header}").map_err(|e| io_err(p, e))?;
            Some(w)
        }
    };
    let mut tips = match decoder.as_mut() {
        Some(d) => TipRecorder::resume(&s.tips, dt, dir, mesh.n_nodes(), d)?,
        None => TipRecorder::new(&s.tips, dt, dir, mesh.n_nodes())?,
    };
    if let Some(d) = &decoder {
        d.finish()
            .map_err(|e| AppError::Input(format!("--resume: checkpoint: {e}")))?;
    }
    let mut before_update = BeforeUpdate {
        state: state.clone(),
        history: [vec![], vec![], vec![]],
        timings: stepper.timings(),
        mechanics: vec![],
        tension: vec![],
        field: vec![],
        summary: None,
        valid: false,
    };
    let mut n_done = n_start;
    for n in n_start..steps {
        let t = n as f64 * dt;
        before_update.valid = false;
        if let (Some(c), Some(k), Some(_), false) = (coupled.as_ref(), mech_k, ck_k, fixed_point) {
            if (n + 1).is_multiple_of(k) {
                let b = &mut before_update;
                b.state.clone_from(&state);
                for (dst, src) in b.history.iter_mut().zip(stepper.history()) {
                    dst.clear();
                    dst.extend_from_slice(src);
                }
                b.timings = stepper.timings();
                b.mechanics.clone_from(&c.coupling.state);
                b.tension.clone_from(&c.coupling.tension);
                b.field.clone_from(&c.field.values);
                match &mut b.summary {
                    Some(sm) => sm.clone_from(&c.summary),
                    None => b.summary = Some(c.summary.clone()),
                }
                b.valid = true;
            }
        }
        if let Some(tr) = tips.as_mut() {
            tr.before_step(n + 1, &state.v);
        }
        // Rebuild the stimulus current only when the set of active stimuli changes.
        let mut changed = false;
        for ((i, _), on) in current_nodes.iter().zip(active.iter_mut()) {
            let now = s.stimulus[*i].is_on(t);
            changed |= now != *on;
            *on = now;
        }
        if changed {
            i_stim.fill(0.0);
            for ((i, nodes), on) in current_nodes.iter().zip(&active) {
                if *on {
                    for &k in nodes {
                        i_stim[k] += s.stimulus[*i].amplitude;
                    }
                }
            }
        }
        let t_next = (n + 1) as f64 * dt;
        let mut fixed_point_record = None;
        if let (true, Some(c)) = (fixed_point, coupled.as_mut()) {
            match c.fixed_point_step(
                &mut stepper,
                &mesh,
                &mut state,
                &i_stim,
                t_next,
                s.coupling.fixed_point_tol,
                s.coupling.fixed_point_max_iter,
            ) {
                Ok(fp) => {
                    if let Some(w) = coupling_csv.as_mut() {
                        writeln!(
                            w,
                            "{t_next},{},{:e},{:e}",
                            fp.iterations, fp.increment, fp.record.min_eigenvalue
                        )
                        .map_err(|e| io_err(&coupling_path, e))?;
                    }
                    fixed_point_record = Some(fp.record);
                }
                Err(e) => {
                    failure = Some(e);
                    break;
                }
            }
        } else if let Err(e) = stepper.step(&mut state, &i_stim) {
            failure = Some(step_error(e, t, &mesh));
            break;
        }
        n_done = n + 1;
        if let (Some(c), Some(record)) = (coupled.as_ref(), fixed_point_record) {
            if !(record.min_eigenvalue > 0.0) {
                let msg =
                    coupled::ellipticity_message(t_next, &record, s.diffusion.d1, s.diffusion.d2);
                match s.coupling.ellipticity {
                    EllipticityPolicy::Stop => failure = Some(AppError::Ellipticity(msg)),
                    EllipticityPolicy::PropagationFault => propagation_fault = Some(msg),
                }
                break;
            }
            if vtu_k.is_some_and(|k| n_done.is_multiple_of(k))
                || png_k.is_some_and(|k| n_done.is_multiple_of(k))
                || n_done == steps
            {
                out.deformation = Some(Deformation::new(&mesh, c));
                out.markers = probe_markers(&mesh, &probes, Some(c));
            }
        }
        if let (Some(c), Some(k), false) = (coupled.as_mut(), mech_k, fixed_point) {
            if n_done.is_multiple_of(k) {
                let newton_before = c.summary.newton_iterations;
                let res = c.update(&mesh, &state.ta, t_next);
                if let (Ok(r), Some(w)) = (&res, coupling_csv.as_mut()) {
                    writeln!(
                        w,
                        "{t_next},{},0,{:e}",
                        c.summary.newton_iterations - newton_before,
                        r.min_eigenvalue
                    )
                    .map_err(|e| io_err(&coupling_path, e))?;
                }
                match res {
                    Err(e) => {
                        if before_update.valid {
                            // Checkpoint the last converged state (before this step).
                            let b = &before_update;
                            c.coupling.state.clone_from(&b.mechanics);
                            c.coupling.tension.clone_from(&b.tension);
                            c.field.values.clone_from(&b.field);
                            // The checkpoint carries the counters from before the attempt (a
                            // resume repeats it); the run's own summary keeps the attempt.
                            let attempted = b
                                .summary
                                .clone()
                                .map(|sm| std::mem::replace(&mut c.summary, sm));
                            save_checkpoint(
                                &ck_dir,
                                fingerprint,
                                s.checkpoint.keep,
                                &RunState {
                                    step: n,
                                    state: &b.state,
                                    history: [&b.history[0], &b.history[1], &b.history[2]],
                                    timings: b.timings,
                                    act: &act,
                                    probe_act: &probe_act,
                                    pvd: out.pvd.entries(),
                                    output_seconds: out.seconds,
                                    wall_seconds: wall_before + wall.elapsed().as_secs_f64(),
                                },
                                Tables {
                                    probes: &mut out.probes_csv,
                                    probes_path: &csv_path,
                                    coupling: coupling_csv.as_mut(),
                                    coupling_path: &coupling_path,
                                },
                                Some(c),
                                tips.as_mut(),
                            )?;
                            if let Some(sm) = attempted {
                                c.summary = sm;
                            }
                        }
                        failure = Some(e);
                        break;
                    }
                    Ok(record) if !(record.min_eigenvalue > 0.0) => {
                        let msg = coupled::ellipticity_message(
                            t_next,
                            &record,
                            s.diffusion.d1,
                            s.diffusion.d2,
                        );
                        match s.coupling.ellipticity {
                            EllipticityPolicy::Stop => failure = Some(AppError::Ellipticity(msg)),
                            EllipticityPolicy::PropagationFault => propagation_fault = Some(msg),
                        }
                        break;
                    }
                    Ok(_) => {
                        if let Err(e) = stepper.set_diffusion(&mesh, &c.field) {
                            failure = Some(step_error(e, t_next, &mesh));
                            break;
                        }
                        out.deformation = Some(Deformation::new(&mesh, c));
                        out.markers = probe_markers(&mesh, &probes, Some(c));
                    }
                }
            }
        }
        if let Some(tr) = tips.as_mut() {
            let disp = coupled
                .as_ref()
                .map(|c| (c.displacement.0.as_slice(), c.displacement.1.as_slice()));
            tr.after_step(n_done, t_next, &mesh, &state.v, &state.r, disp)?;
        }
        act.update(t, t_next, &state.v);
        for (v, p) in probe_values.iter_mut().zip(&probes) {
            *v = p.value(&mesh, &state.v);
        }
        probe_act.update(t, t_next, &probe_values);
        let last = n_done == steps;
        if probe_k.is_some_and(|k| n_done.is_multiple_of(k)) || last {
            out.probe_row(t_next, &state, &probes)?;
        }
        if vtu_k.is_some_and(|k| n_done.is_multiple_of(k)) || last {
            out.vtu(n_done, t_next, &state, &act, coupled.as_ref())?;
        }
        if png_k.is_some_and(|k| n_done.is_multiple_of(k)) || last {
            out.png(t_next, &state)?;
        }
        if n_done.is_multiple_of(64) || last {
            bar.set_position(n_done);
            bar.set_message(format!("{t_next:.2}"));
        }
        if ck_k.is_some_and(|k| n_done.is_multiple_of(k)) && !last {
            let start = Instant::now();
            save_checkpoint(
                &ck_dir,
                fingerprint,
                s.checkpoint.keep,
                &RunState {
                    step: n_done,
                    state: &state,
                    history: stepper.history(),
                    timings: stepper.timings(),
                    act: &act,
                    probe_act: &probe_act,
                    pvd: out.pvd.entries(),
                    output_seconds: out.seconds,
                    wall_seconds: wall_before + wall.elapsed().as_secs_f64(),
                },
                Tables {
                    probes: &mut out.probes_csv,
                    probes_path: &csv_path,
                    coupling: coupling_csv.as_mut(),
                    coupling_path: &coupling_path,
                },
                coupled.as_ref(),
                tips.as_mut(),
            )?;
            // A resumed run starts without the mechanics' reusable factorisation; dropping it
            // here too keeps the uninterrupted run bitwise identical to a resumed one.
            if let Some(c) = coupled.as_mut() {
                c.coupling.solver.forget_factorization();
            }
            out.seconds += start.elapsed().as_secs_f64();
        }
    }
    bar.finish_and_clear();
    out.probes_csv.flush().map_err(|e| io_err(&csv_path, e))?;
    if let Some(mut w) = coupling_csv.take() {
        w.flush().map_err(|e| io_err(&coupling_path, e))?;
    }
    if failure.is_none() || propagation_fault.is_some() {
        let path = dir.join("png/activation_time.png");
        let image = FieldImage {
            points: out
                .deformation
                .as_ref()
                .map_or(&mesh.points, |d| &d.deformed),
            triangles: &mesh.triangles,
            values: &act.times,
            range: None,
            colormap: Colormap::Viridis,
            title: "activation time (grey: not activated)",
            width: s.output.png_width,
            draw_edges: false,
        };
        write_field_png(&path, &image).map_err(|e| io_err(&path, e))?;
    }
    if let (Some(c), true) = (coupled.as_ref(), s.output.glyphs > 0) {
        let start = Instant::now();
        super::glyphs::write_glyph_pictures(
            dir,
            &mesh,
            c,
            s.output.glyphs,
            s.output.png_width,
            n_done as f64 * dt,
        )?;
        out.seconds += start.elapsed().as_secs_f64();
    }
    let disp = coupled
        .as_ref()
        .map(|c| (c.displacement.0.as_slice(), c.displacement.1.as_slice()));
    let mut probe_map = serde_json::Map::new();
    for (k, p) in probes.iter().enumerate() {
        let entry = ProbeSummary {
            reference: p.reference,
            deformed: p.deformed(&mesh, disp),
            activation_time: probe_act.get(k),
        };
        probe_map.insert(
            p.name.clone(),
            serde_json::to_value(entry).unwrap_or_default(),
        );
    }
    let mut cv = CvSummary::default();
    for (pair, slot) in [(&s.analysis.cv_x, 0usize), (&s.analysis.cv_y, 1)] {
        if let Some([a, b]) = pair {
            let ia = probes.iter().position(|p| &p.name == a);
            let ib = probes.iter().position(|p| &p.name == b);
            if let (Some(ia), Some(ib)) = (ia, ib) {
                let m = conduction_velocity(
                    [a, b],
                    [
                        probes[ia].deformed(&mesh, disp),
                        probes[ib].deformed(&mesh, disp),
                    ],
                    [probe_act.get(ia), probe_act.get(ib)],
                );
                if slot == 0 {
                    cv.x = m.velocity;
                } else {
                    cv.y = m.velocity;
                }
                cv.pairs.push(m);
            }
        }
    }
    cv.ratio = match (cv.x, cv.y) {
        (Some(x), Some(y)) if y > 0.0 => Some(x / y),
        _ => None,
    };
    let tips_summary = match tips {
        None => None,
        Some(tr) => {
            let (summary, tracks) = tr.finish(cv.y.or(cv.x))?;
            out.tip_plot(&tracks, s.tips.from)?;
            Some(summary)
        }
    };
    let timings = stepper.timings();
    let summary = Summary {
        tips: tips_summary,
        scenario: s.name().to_string(),
        status: if failure.is_some() {
            "failed"
        } else if propagation_fault.is_some() {
            "propagation-fault"
        } else {
            "completed"
        }
        .into(),
        error: failure
            .as_ref()
            .map(|e| e.to_string())
            .or_else(|| propagation_fault.clone()),
        coupling: coupled.as_ref().map(|c| c.summary.clone()),
        version: env!("CARGO_PKG_VERSION").into(),
        mesh: MeshSummary {
            source: mesh_source,
            quality: mesh.quality(),
        },
        time: TimeSummary {
            dt,
            t_end: n_done as f64 * dt,
            steps: n_done,
            scheme: s.time.scheme,
            linear_solver: s.solver.linear,
            mass: s.solver.mass,
            cg_iterations_per_step: timings.cg_iterations as f64 / (timings.steps.max(1)) as f64,
        },
        probes: probe_map,
        conduction_velocity: cv,
        activated_fraction: act.activated() as f64 / mesh.n_nodes() as f64,
        last_activation_time: act
            .times
            .iter()
            .filter(|t| !t.is_nan())
            .cloned()
            .reduce(f64::max),
        wall_seconds: wall_before + wall.elapsed().as_secs_f64(),
        timings: TimingSummary {
            setup: setup_seconds,
            reaction: timings.reaction.as_secs_f64(),
            solve: timings.solve.as_secs_f64(),
            output: out.seconds,
        },
    };
    let json =
        serde_json::to_string_pretty(&summary).map_err(|e| AppError::Output(e.to_string()))?;
    let path = dir.join("summary.json");
    atomic_write(&path, json.as_bytes()).map_err(|e| io_err(&path, e))?;
    if failure.is_some() {
        // The last converged state a run can continue from (a resume meets the same fault
        // unless the cause is removed, which changes the scenario: see docs/reliability.md).
        if let Ok(steps) = crate::io::checkpoint::list_steps(&ck_dir) {
            if let Some(last) = steps.iter().copied().max() {
                eprintln!(
                    "mefsim: the outputs up to the failure are in {}; the newest checkpoint is {} (t = {})",
                    dir.display(),
                    ck_dir.join(crate::io::checkpoint::checkpoint_name(last)).display(),
                    last as f64 * dt
                );
            }
        }
    }
    match failure {
        Some(e) => Err(e),
        None => Ok(summary),
    }
}
