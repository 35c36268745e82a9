//! A scenario file is one way to make the parts of a simulation: this module turns a validated
//! [`Scenario`] into the mesh, the [`Simulation`] (or the [`QuasiStatic`] mechanics run) and the
//! observers of `mefsim run`, and runs it into an output folder with checkpoints, resume and
//! summary.json.

use super::alignment::{mesh_alignment, LoadedBody, MeshAlignment};
use super::checkpoint::Checkpointer;
use super::error::{InputError, ResumeError, SimError};
use super::mechanics_setup::{build_mechanics, mechanics_rectangle};
use super::observer::{Cadence, Observers, RunEnd};
use super::observers::mechanics::{MechanicsPictures, MechanicsVtu};
use super::observers::progress::Progress;
use super::observers::{
    ActivationObserver, ConductionObserver, CouplingTable, GlyphsObserver, MapsObserver,
    PicturesObserver, ProbeTable, ProgressObserver, TipsObserver, VtuObserver,
};
use super::output_dir::{prepare_output_dir, OutputLock};
use super::quasi_static::{MechanicsTimings, QuasiStatic, Schedule};
use super::regions;
use super::simulation::{CouplingParts, MechanicsParts, Simulation};
use super::summary::Summary;
use super::tissue;
use super::tissue_mechanics;
use crate::coupling::{CouplingStrategy, FixedPoint, RegionalLaws, Staggered};
use crate::fem::FibreField;
use crate::io::checkpoint::fnv1a64;
use crate::io::config::FibreSource;
use crate::io::config::{
    ConfigError, CouplingMode, DiffusionBetweenUpdates, MeshKind, ModelKind, Scenario,
};
use crate::mesh::regions::triangle_origins;
use crate::mesh::{gmsh, structured_rectangle, unstructured_rectangle_with_vertices, Mesh};
use crate::physics::IonicKinetics;
use crate::solvers::mechanics::Mechanics;
use crate::solvers::{CgParams, MonodomainParams};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

/// Options of [`run`].
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Output folder.
    pub out_dir: PathBuf,
    /// How the run shows its progress (a bar on a terminal, log lines in a batch job).
    pub progress: Progress,
    /// Continue from the newest valid checkpoint in `out_dir/checkpoints/`.
    pub resume: bool,
    /// Refuse an output folder that holds a previous run's outputs (the CLI without
    /// `--force`); library callers that manage their own folders leave it off.
    pub refuse_previous_run: bool,
    /// Set to true from another thread, it stops the run after the current step with a
    /// checkpoint of that step and [`SimError::Interrupted`] (summary.json `status`
    /// `interrupted`); `resume` continues it. Quasi-static mechanics runs stop between load
    /// increments, without a checkpoint.
    pub stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

/// Builds the mesh of a scenario (generator or Gmsh file), renumbered for locality.
///
/// # Errors
/// [`InputError`] for unreadable or invalid mesh files or generator failures; with
/// `mesh.align_to_diffusion` in electromechanics, the load ramp's failure and a loaded tensor
/// the mesh cannot be aligned with ([`mesh_alignment`]).
pub fn build_mesh(s: &Scenario) -> Result<(Mesh, String), SimError> {
    build_tissue(s).map(|t| (t.mesh, t.source))
}

/// The excitable tissue of a scenario: its mesh (as [`build_mesh`], without the
/// non-conducting regions), how it was made, its fibre field (`[fibres]`) and the region
/// label of every triangle (`[[region]]`).
pub struct Tissue {
    /// The excitable mesh.
    pub mesh: Mesh,
    /// How the mesh was made, for summary.json.
    pub source: String,
    /// The fibre field, if any.
    pub fibres: Option<FibreField>,
    /// The region label of every triangle (0: background), if there are regions.
    pub labels: Option<Vec<u16>>,
    /// The `$PhysicalNames` of the mesh file (none for a generated mesh).
    pub physical_names: Vec<(i32, i32, String)>,
    /// The whole body, if non-conducting regions were removed from `mesh`.
    pub body: Option<regions::Body>,
    /// The mechanics' loaded body, if the mesh alignment solved it.
    pub loaded: Option<LoadedBody>,
}

impl Tissue {
    /// The body the mechanics covers: the whole body with its scars, or the excitable mesh.
    pub fn body(&self) -> regions::BodyView<'_> {
        match &self.body {
            Some(b) => regions::BodyView {
                mesh: &b.mesh,
                labels: Some(&b.labels),
                fibres: b.fibres.as_ref(),
            },
            None => regions::BodyView {
                mesh: &self.mesh,
                labels: self.labels.as_deref(),
                fibres: self.fibres.as_ref(),
            },
        }
    }
}

/// The [`Tissue`] of a scenario.
///
/// # Errors
/// As [`build_mesh`]; fibre files and views that give no fibre field; regions that cannot be
/// placed; with `mesh.align_to_diffusion` in electromechanics, the load ramp's failure and a
/// loaded tensor the mesh cannot be aligned with ([`mesh_alignment`]).
pub fn build_tissue(s: &Scenario) -> Result<Tissue, SimError> {
    let (alignment, loaded) = mesh_alignment(s)?.unzip();
    let (mesh, source, file_data) = build_mesh_and_file_data(s, alignment.as_ref())?;
    let (fibres, labels, physical_names) = match file_data {
        Some(d) => (d.fibres, d.labels, d.physical_names),
        None => (None, regions::label_triangles(s, &mesh, None)?, Vec::new()),
    };
    let fibres = match fibres {
        Some(f) => Some(f),
        None => tissue::fibres_from_scenario(s, &mesh)?,
    };
    let ((mesh, labels, fibres), body) = regions::excitable_part(s, mesh, labels, fibres)?;
    Ok(Tissue {
        mesh,
        source,
        fibres,
        labels,
        physical_names,
        body,
        loaded: loaded.flatten(),
    })
}

/// What a mesh file gives besides the mesh: fibres from a view, region labels from its
/// physical surfaces (and the scenario's shapes).
struct FileData {
    fibres: Option<FibreField>,
    labels: Option<Vec<u16>>,
    physical_names: Vec<(i32, i32, String)>,
}

/// The mesh of `mesh.file` (checked, renumbered), its fibres from a view of the file and the
/// region labels of its triangles.
fn mesh_from_file(
    s: &Scenario,
    path: &std::path::Path,
) -> Result<(Mesh, String, FileData), InputError> {
    let m = &s.mesh;
    let g = gmsh::read_gmsh(path)?;
    let (nodes, triangles, lines) = (g.nodes.clone(), g.triangles.clone(), g.lines.clone());
    let mut mesh =
        Mesh::new(nodes, triangles, lines).map_err(|source| InputError::MeshInvalid {
            path: path.to_path_buf(),
            described: g.describe(&source),
            source,
        })?;
    let mut described = format!("file {}", path.display());
    if m.allow_unglued {
        let (pieces, seams) = (mesh.pieces().len(), mesh.seams().len());
        if pieces > 1 || seams > 0 {
            described.push_str(&format!(
                ", {pieces} piece(s) and {seams} unglued seam node pair(s), allowed by mesh.allow_unglued"
            ));
        }
    } else {
        // Before renumbering: node indices are still the file's order.
        mesh.check_glued().map_err(|e| InputError::MeshUnglued {
            path: path.to_path_buf(),
            described: g.describe(&e),
        })?;
    }
    let fibres = match (&s.fibres.source, &s.fibres.field) {
        (FibreSource::MeshData, Some(name)) => {
            Some(tissue::fibres_from_view(&g.views, name, &mesh, path)?)
        }
        _ => None,
    };
    let surfaces = regions::FileSurfaces {
        of_triangle: &g.triangle_physical,
        names: &g.physical_names,
    };
    let labels = regions::label_triangles(s, &mesh, Some(surfaces))?;
    let file_triangles = mesh.triangles.clone();
    let new_index = mesh.renumber_spatially();
    let origins = triangle_origins(&mesh, &file_triangles, &new_index);
    let data = FileData {
        fibres: fibres.map(|f| f.permuted(&origins)),
        labels: labels.map(|l| origins.iter().map(|&t| l[t]).collect()),
        physical_names: g.physical_names.clone(),
    };
    Ok((mesh, described, data))
}

/// The mesh, and for a mesh file what it gives besides ([`FileData`], read with the file's
/// node and triangle order, then renumbered with the mesh).
fn build_mesh_and_file_data(
    s: &Scenario,
    alignment: Option<&MeshAlignment>,
) -> Result<(Mesh, String, Option<FileData>), InputError> {
    let m = &s.mesh;
    match &m.file {
        Some(path) => mesh_from_file(s, path).map(|(m, d, f)| (m, d, Some(f))),
        None => {
            check_memory(s)?;
            let [lx, ly] = m.size;
            let stretch = alignment.map_or([1.0, 1.0], |a| a.stretch);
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
            .map_err(|source| InputError::MeshGenerator {
                key: "mesh",
                source,
            })?;
            let kind = match m.kind {
                MeshKind::Unstructured => "unstructured",
                MeshKind::Structured => "structured",
            };
            let [lx, ly] = m.size;
            if let Some(a) = alignment {
                mesh.stretch(stretch);
                Ok((
                    mesh,
                    format!("{kind} rectangle {lx} x {ly}, h = {} {}", m.h, a.describe()),
                    None,
                ))
            } else {
                Ok((
                    mesh,
                    format!("{kind} rectangle {lx} x {ly}, h = {}", m.h),
                    None,
                ))
            }
        }
    }
}

/// Resident memory per EP node of `mefsim check` (mesh, quality, operators, stepper):
/// measured 1,048 and 1,020 bytes per node on the 250 × 250 slab at h = 1 and 0.5 (114k and
/// 453k nodes; `/usr/bin/time -v`), rounded up.
const BYTES_PER_NODE: u64 = 1100;

/// Nodes per unit area of the generators at h = 1: 1.823 for the unstructured one (measured,
/// 113,958 nodes on 250²), 1 for the structured one.
fn nodes_per_area(kind: MeshKind) -> f64 {
    match kind {
        MeshKind::Unstructured => 1.823,
        MeshKind::Structured => 1.0,
    }
}

/// The memory the machine has available (Linux `MemAvailable`), if it says.
fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Refuses, before meshing, a generated mesh whose estimated memory exceeds what the machine
/// has available (a mesh.h a hundredth of the default would otherwise grow for minutes).
fn check_memory(s: &Scenario) -> Result<(), InputError> {
    memory_verdict(s, available_memory())
}

/// [`check_memory`] against `available` bytes (`None`: unknown, no check).
fn memory_verdict(s: &Scenario, available: Option<u64>) -> Result<(), InputError> {
    let m = &s.mesh;
    let nodes = nodes_per_area(m.kind) * m.size[0] * m.size[1] / (m.h * m.h);
    let bytes = nodes * BYTES_PER_NODE as f64;
    match available {
        Some(avail) if bytes > avail as f64 => Err(InputError::TooLarge {
            h: m.h,
            size: m.size,
            nodes,
            gib: bytes / (1u64 << 30) as f64,
            per_node: BYTES_PER_NODE,
            available_gib: avail as f64 / (1u64 << 30) as f64,
        }),
        _ => Ok(()),
    }
}

/// The monodomain stepper settings of a scenario.
///
/// # Errors
/// An invalid `[electro]` model or parameter.
pub fn monodomain_params(s: &Scenario) -> Result<MonodomainParams, ConfigError> {
    Ok(MonodomainParams {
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
        kinetics: s.electro.kinetics()?,
        gates: s.electro.gate_scheme,
        tension: s.electro.tension(),
        adaptive: s.time.adaptive_params(),
    })
}

/// The initial values of the kinetics' state variables besides V: Aliev–Panfilov's
/// `electro.r_init`, another model's resting state.
pub fn initial_ionic_state(s: &Scenario, kinetics: &IonicKinetics) -> Vec<f64> {
    match kinetics {
        IonicKinetics::AlievPanfilov(_) => vec![s.electro.r_init],
        k => k.resting_state().1,
    }
}

/// The coupled mechanics of an electromechanics scenario: the mechanics mesh (the tissue's
/// whole body, non-conducting regions included, or a rectangle of `mechanics.mesh_h`), the
/// solver with the law of every element, the law d(σ) = D0 (A + D1 σ + D2 σσ), the strategy
/// of `[coupling]` and its ellipticity policy.
///
/// # Errors
/// Mesh generation, boundary conditions, symbolic analysis, a mechanics element outside the
/// tissue.
pub fn coupling_parts(
    s: &Scenario,
    tissue: &mut Tissue,
    fibres: Option<Arc<FibreField>>,
    regional: Option<RegionalLaws>,
) -> Result<CouplingParts, SimError> {
    let m = &s.mechanics;
    let (mesh, solver, solved_ramp) = match tissue.loaded.take() {
        // The alignment solved this very problem: the mechanics rectangle, and (regions and
        // fibres being refused with it) one law over the body.
        Some(LoadedBody { mesh, solver, ramp }) => (mesh, solver, Some(ramp)),
        None => {
            let body = tissue.body();
            let mesh = match m.mesh_h {
                None => body.mesh.clone(),
                Some(h) => mechanics_rectangle(s, h)?,
            };
            let mut solver = build_mechanics(&mesh, m, &tissue.physical_names)?;
            let laws = tissue_mechanics::mechanics_laws(s, solver.model(), body, &mesh)?;
            solver.set_tissue(laws.map(Arc::new));
            (mesh, solver, None)
        }
    };
    let c = &s.coupling;
    let strategy: Box<dyn CouplingStrategy> = match c.mode {
        CouplingMode::Staggered => Box::new(Staggered::new(
            Cadence::from_interval(c.mechanics_every, s.time.dt)
                .every_steps
                .unwrap_or(1),
        )),
        CouplingMode::FixedPoint => {
            Box::new(FixedPoint::new(c.fixed_point_tol, c.fixed_point_max_iter))
        }
    };
    Ok(CouplingParts {
        mechanics: MechanicsParts {
            solver,
            mesh,
            law: tissue::diffusion_law(s),
            fibres,
            regional,
            load_steps: m.load_steps,
            initial_tension: s.electro.ta_init,
            mechanics_every: c.mechanics_every,
            beyond_excitable_tissue: tissue.body.is_some(),
            stretch_activated: s.sac.current().map(|c| (c, m.constant_fibre())),
            solved_ramp,
            extrapolate_between_updates: c.diffusion_between_updates
                == DiffusionBetweenUpdates::Extrapolated,
        },
        strategy,
        policy: c.ellipticity,
    })
}

/// The simulation of an electrophysiology or electromechanics scenario: everything `mefsim
/// check` verifies (the mechanics' load ramp at t = 0 included) and the set-up of `mefsim run`.
///
/// # Errors
/// Mesh, mechanics, stimulus and probe problems, an unstable Δt, a failing factorisation.
pub fn build_simulation(s: &Scenario) -> Result<Simulation, SimError> {
    let mut tissue = build_tissue(s)?;
    let fibres = tissue.fibres.clone().map(Arc::new);
    let laws = regions::laws(s);
    let coupling = match s.scenario.model {
        ModelKind::Electromechanics => {
            let regional = tissue.labels.as_ref().map(|l| RegionalLaws {
                laws: laws.clone(),
                of_element: l.clone(),
            });
            Some(coupling_parts(s, &mut tissue, fibres.clone(), regional)?)
        }
        _ => None,
    };
    let Tissue {
        mesh,
        source,
        labels,
        body,
        ..
    } = tissue;
    let field = tissue::reference_field(
        &laws,
        mesh.n_triangles(),
        fibres.as_deref(),
        labels.as_deref(),
    );
    let kinetics = match labels.as_ref() {
        Some(l) => Some(regions::kinetics(s, &mesh, l)?),
        None => None,
    };
    let e = &s.electro;
    let params = monodomain_params(s)?;
    let ionic = initial_ionic_state(s, &params.kinetics);
    let mut b = Simulation::builder(mesh)
        .mesh_source(&source)
        .params(params)
        .diffusion(tissue::reference_tensor(s))
        .initial_state(e.v_init, ionic, e.ta_init);
    if let Some(field) = field {
        b = b.diffusion_field(field);
    }
    if let Some(f) = fibres {
        b = b.fibres(f);
    }
    if let (Some(k), Some(l)) = (kinetics, labels) {
        b = b.regions(k, l, s.region.iter().map(|r| r.name.clone()).collect());
    }
    if let Some(body) = &body {
        b = b.removed_regions(regions::removed_extent(s, body));
    }
    for st in &s.stimulus {
        b = b.stimulus(*st);
    }
    for p in &s.probe {
        b = b.probe(&p.name, p.position);
    }
    if let Some(c) = coupling {
        b = b.coupling(c);
    }
    b.build()
}

/// The quasi-static run of a mechanics scenario: mesh, solver with its boundary conditions
/// (every error reported before any solve), probes, and the increments: the load ramp, then
/// one solve per time step when a law depends on time.
///
/// # Errors
/// Mesh, boundary-condition or probe problems; a failing symbolic analysis.
pub fn build_quasi_static(s: &Scenario) -> Result<QuasiStatic, SimError> {
    let tissue = build_tissue(s)?;
    let m = &s.mechanics;
    let mut solver = build_mechanics(&tissue.mesh, m, &tissue.physical_names)?;
    let laws = tissue_mechanics::mechanics_laws(s, solver.model(), tissue.body(), &tissue.mesh)?;
    solver.set_tissue(laws.map(Arc::new));
    let Tissue { mesh, source, .. } = tissue;
    let schedule = Schedule {
        load_steps: m.load_steps,
        time_steps: if solver.is_time_dependent() {
            (s.time.t_end / s.time.dt - 1e-9).ceil().max(1.0) as u64
        } else {
            0
        },
        dt: s.time.dt,
    };
    let probes: Vec<(String, [f64; 2])> = s
        .probe
        .iter()
        .map(|p| (p.name.clone(), p.position))
        .collect();
    QuasiStatic::new(mesh, &source, solver, m.active_tension, &probes, schedule)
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

/// The observers of `mefsim run` for a scenario, writing into `dir`, in the order the loop
/// calls them.
pub fn scenario_observers(
    s: &Scenario,
    dir: &std::path::Path,
    final_step: u64,
    progress: Progress,
) -> Observers {
    let dt = s.time.dt;
    let out = &s.output;
    let mut obs = Observers::new();
    let activation = ActivationObserver::new(
        s.analysis.activation_threshold,
        Some((dir.to_path_buf(), out.png_width)),
    )
    .coloured(out.colormap)
    .stopping_when_probes_activated(s.analysis.stop_when_probes_activated);
    let nodal = activation.nodal_times();
    obs.push(activation);
    obs.push(ConductionObserver::new(
        s.analysis.cv_x.clone(),
        s.analysis.cv_y.clone(),
    ));
    if s.tips.every > 0.0 {
        obs.push(TipsObserver::new(&s.tips, dt, dir, out.png_width));
    }
    if s.maps.enabled {
        obs.push(
            MapsObserver::new(&s.maps, s.analysis.activation_threshold, dir, out.png_width)
                .compressed(out.vtu_compression)
                .coloured(out.colormap),
        );
    }
    let probe_cadence = match Cadence::from_interval(out.probe_every, dt) {
        c if c.is_set() => c,
        _ => Cadence::every_step(),
    };
    obs.push(ProbeTable::new(dir, probe_cadence, Some(out.png_width)));
    if s.scenario.model == ModelKind::Electromechanics {
        obs.push(CouplingTable::new(dir));
    }
    obs.push(
        VtuObserver::new(
            dir.to_path_buf(),
            Cadence::from_interval(out.vtu_every, dt),
            Some(nodal),
        )
        .compressed(out.vtu_compression),
    );
    obs.push(
        PicturesObserver::new(dir.to_path_buf(), out.png_every, dt, out.png_width)
            .coloured(out.colormap),
    );
    if s.scenario.model == ModelKind::Electromechanics && out.glyphs > 0 {
        obs.push(
            GlyphsObserver::new(dir.to_path_buf(), out.glyphs, out.png_width)
                .coloured(out.colormap),
        );
    }
    obs.push(ProgressObserver::new(final_step, progress));
    obs
}

/// Runs a scenario (any model), writing all outputs into `opts.out_dir`; returns the summary
/// (also written to summary.json, with `status` `completed` or `propagation-fault`).
///
/// # Errors
/// Input errors before anything is written; the failure that stopped the run otherwise (the
/// outputs written so far are kept, and summary.json says `failed` with the message).
pub fn run(s: &Scenario, opts: &RunOptions) -> Result<Summary, SimError> {
    if s.scenario.model == ModelKind::Mechanics {
        return run_quasi_static(s, opts);
    }
    let wall = Instant::now();
    let mut sim = build_simulation(s)?;
    let setup = wall.elapsed().as_secs_f64();
    let dir = opts.out_dir.as_path();
    // A resume into a missing folder has nothing to protect: it fails for want of checkpoints.
    let _lock = match opts.resume && !dir.exists() {
        true => None,
        false => Some(OutputLock::acquire(dir)?),
    };
    let final_step = sim.steps_to(s.time.t_end);
    let mut checkpoints = Checkpointer::new(
        &dir.join("checkpoints"),
        run_fingerprint(s, sim.mesh()),
        Cadence::from_interval(s.checkpoint.every, s.time.dt),
        s.checkpoint.keep,
    )
    .started_at(wall)
    .stopped_by(opts.stop.clone());
    let mut observers = scenario_observers(s, dir, final_step, opts.progress);
    let end = if opts.resume {
        checkpoints.resume(&mut sim, &mut observers, final_step)?;
        remove_interrupted_writes(dir)?;
        // A resumed run's summary describes the resumed outputs; the old one goes.
        let stale = dir.join("summary.json");
        if stale.exists() {
            std::fs::remove_file(&stale).map_err(|e| SimError::output(&stale, e))?;
        }
        sim.run_to_step(final_step, &mut observers, Some(&mut checkpoints))
    } else {
        prepare_output_dir(dir, opts.refuse_previous_run)?;
        match observers.start(&sim) {
            Ok(()) => sim.run_to_step(final_step, &mut observers, Some(&mut checkpoints)),
            Err(e) => RunEnd::Failed(e),
        }
    };
    let mut summary = Summary::new();
    sim.summarize(&mut summary);
    if let Some(t) = tissue::summary(s, sim.fibres()) {
        summary.insert("tissue", t);
    }
    if let Some(r) = regions::summary(s, &sim) {
        summary.insert("regions", r);
    }
    if let Some(t) = sim.coupling().and_then(|c| c.mechanics.solver.tissue()) {
        summary.insert("mechanics_tissue", tissue_mechanics::summary(t));
    }
    let params = sim.stepper().params();
    if !matches!(params.kinetics, IonicKinetics::AlievPanfilov(_)) {
        let k = &params.kinetics;
        summary.insert(
            "ionic_model",
            serde_json::json!({
                "model": k.name(),
                "parameter_set": s.electro.parameter_set.clone().unwrap_or_else(|| k.kind().parameter_sets()[0].to_string()),
                "parameters": k.parameters(),
                "state_variables": k.variables().iter().map(|v| v.name).collect::<Vec<_>>(),
                "gate_scheme": params.gates,
            }),
        );
    }
    if let Some(sc) = sim.stepper().stretch_coupling() {
        let range = sc
            .stretch
            .iter()
            .fold([f64::INFINITY, f64::NEG_INFINITY], |[lo, hi], &l| {
                [lo.min(l), hi.max(l)]
            });
        summary.insert(
            "stretch_activated_current",
            serde_json::json!({
                "g_s": sc.current.g_s,
                "e_s": sc.current.e_s,
                "law": "I_sac = g_s (lambda - 1)^+ (V - e_s), lambda = |F f0| (fibre stretch), dV/dt = ... - I_sac",
                "final_fibre_stretch_range": range,
            }),
        );
    }
    let end = finish_observers(&sim, &mut observers, end, &mut summary);
    let reaction_solve = sim.stepper().timings();
    summary.insert("wall_seconds", checkpoints.wall_seconds());
    summary.insert(
        "timings",
        super::driver::TimingSummary {
            setup,
            reaction: reaction_solve.reaction.as_secs_f64(),
            solve: reaction_solve.solve.as_secs_f64(),
            output: observers.seconds(),
        },
    );
    let end = write_summary(s, dir, end, &mut summary);
    if let RunEnd::Failed(e) = &end {
        if !matches!(e, SimError::Interrupted { .. }) {
            report_newest_checkpoint(dir, s.time.dt);
        }
    }
    match end {
        RunEnd::Failed(e) => Err(e),
        _ => Ok(summary),
    }
}

/// Removes what interrupted writes of an earlier attempt left in the output folder and its
/// `vtu/`, `png/`, `maps/`, `png/maps/` and `checkpoints/` folders.
fn remove_interrupted_writes(dir: &std::path::Path) -> Result<(), SimError> {
    for d in [
        dir.to_path_buf(),
        dir.join("vtu"),
        dir.join("png"),
        dir.join("maps"),
        dir.join("png").join("maps"),
        dir.join("checkpoints"),
    ] {
        crate::io::remove_interrupted_writes(&d).map_err(|e| SimError::output(&d, e))?;
    }
    Ok(())
}

/// [`Observers::finish`], whose failure fails a run that had not failed.
fn finish_observers<S>(
    sim: &S,
    observers: &mut Observers<S>,
    end: RunEnd,
    summary: &mut Summary,
) -> RunEnd {
    match (observers.finish(sim, &end, summary), end) {
        (Err(e), RunEnd::Completed | RunEnd::PropagationFault(_)) => RunEnd::Failed(e),
        (_, end) => end,
    }
}

/// Adds the run's identity and outcome to `summary` and writes summary.json into `dir`; a
/// failure to write fails a run that had not failed.
fn write_summary(
    s: &Scenario,
    dir: &std::path::Path,
    end: RunEnd,
    summary: &mut Summary,
) -> RunEnd {
    summary.insert("scenario", s.name().to_string());
    summary.insert("status", end.status().to_string());
    summary.insert("error", end.message());
    summary.insert("version", env!("CARGO_PKG_VERSION").to_string());
    match (summary.write(&dir.join("summary.json")), end) {
        (Err(e), RunEnd::Completed | RunEnd::PropagationFault(_)) => RunEnd::Failed(e),
        (_, end) => end,
    }
}

/// After a failure: where the outputs are and the last converged state a run can continue
/// from (a resume meets the same fault unless the cause is removed, which changes the
/// scenario: see docs/reliability.md).
fn report_newest_checkpoint(dir: &std::path::Path, dt: f64) {
    let ck_dir = dir.join("checkpoints");
    if let Ok(steps) = crate::io::checkpoint::list_steps(&ck_dir) {
        if let Some(last) = steps.iter().copied().max() {
            eprintln!(
                "mefsim: the outputs up to the failure are in {}; the newest checkpoint is {} (t = {})",
                dir.display(),
                ck_dir.join(crate::io::checkpoint::checkpoint_name(last)).display(),
                super::checkpoint::display_time(last, dt)
            );
        }
    }
}

/// The quasi-static mechanics run of [`run`].
fn run_quasi_static(s: &Scenario, opts: &RunOptions) -> Result<Summary, SimError> {
    let wall = Instant::now();
    let mut sim = build_quasi_static(s)?;
    let setup = wall.elapsed().as_secs_f64();
    if opts.resume {
        return Err(ResumeError::Mechanics.into());
    }
    let dir = opts.out_dir.as_path();
    let _lock = OutputLock::acquire(dir)?;
    prepare_output_dir(dir, opts.refuse_previous_run)?;
    let out = &s.output;
    let mut observers: Observers<QuasiStatic> = Observers::new();
    observers.push(
        MechanicsVtu::new(
            dir.to_path_buf(),
            Cadence::from_interval(out.vtu_every, s.time.dt),
        )
        .compressed(out.vtu_compression)
        .with_quadratic(out.vtu_quadratic),
    );
    observers.push(
        MechanicsPictures::new(
            dir.to_path_buf(),
            Cadence::from_interval(out.png_every, s.time.dt),
            out.png_width,
        )
        .coloured(out.colormap),
    );
    let end = sim.run_stopped_by(&mut observers, opts.stop.as_deref());
    let mut summary = Summary::new();
    let end = finish_observers(&sim, &mut observers, end, &mut summary);
    let linear = match sim.solver() {
        Mechanics::TaylorHood(_) => format!("{:?}", s.mechanics.linear).to_lowercase(),
        Mechanics::MixedPrimal(_) => "lu".into(),
    };
    sim.summarize(&mut summary, &linear);
    if let Some(t) = sim.solver().tissue() {
        summary.insert("mechanics_tissue", tissue_mechanics::summary(t));
    }
    summary.insert("model", "mechanics".to_string());
    summary.insert("wall_seconds", wall.elapsed().as_secs_f64());
    let t = sim.timings();
    summary.insert(
        "timings",
        MechanicsTimings {
            setup,
            output: observers.seconds(),
            ..t.clone()
        },
    );
    match write_summary(s, dir, end, &mut summary) {
        RunEnd::Failed(e) => Err(e),
        _ => Ok(summary),
    }
}

/// [`run`] that continues from `opts.out_dir`'s newest checkpoint when it has one of this
/// scenario, and otherwise starts afresh (overwriting the folder): what `sweep` and
/// `reproduce` do with each of their runs, so that a killed command, run again, loses at most
/// one checkpoint interval per run (a finished run is redone from its last checkpoint, which
/// rewrites the same outputs).
///
/// # Errors
/// As [`run`].
pub fn run_or_resume(s: &Scenario, opts: &RunOptions) -> Result<Summary, SimError> {
    let has_checkpoint = crate::io::checkpoint::list_steps(&opts.out_dir.join("checkpoints"))
        .is_ok_and(|v| !v.is_empty());
    if has_checkpoint {
        let resume = RunOptions {
            resume: true,
            ..opts.clone()
        };
        match run(s, &resume) {
            Err(SimError::Input(InputError::Resume(_))) => {}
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Goal: a generated mesh estimated (1,100 bytes per node) above the available memory is
    /// refused before meshing, naming mesh.h, the estimate and the budget; below it, or with
    /// the budget unknown, it is not.
    #[test]
    fn a_mesh_beyond_the_available_memory_is_refused_before_meshing() {
        let s = Scenario::parse("[mesh]\nh = 0.5\n", "s.toml", &[]).unwrap();
        // 1.823 × 250² / 0.25 = 455,750 nodes, about 0.47 GiB.
        let e = memory_verdict(&s, Some(256 << 20)).unwrap_err();
        let m = e.to_string();
        assert!(
            m.contains("mesh.h = 0.5") && m.contains("0.5 GiB") && m.contains("0.2 GiB"),
            "{m}"
        );
        assert!(memory_verdict(&s, Some(1 << 30)).is_ok());
        assert!(memory_verdict(&s, None).is_ok());
    }
}
