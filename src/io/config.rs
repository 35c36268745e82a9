//! Scenario configuration: a typed, sectioned TOML document.
//!
//! Sections: `[scenario] [mesh] [electro] [diffusion] [time] [solver] [[stimulus]] [[probe]]
//! [analysis] [output]`. Every struct denies unknown keys (with a "did you mean" suggestion for
//! near misses); [`Scenario::validate`] checks every range and names the key, its unit and valid
//! range. Paper defaults (Table 1) live in the `Default` impls here and in
//! [`crate::physics::ionic`]; [`DEFAULT_SCENARIO`] is the commented scenario printed by
//! `mefsim config --default`, and a test keeps it equal to `Scenario::default()`.
//!
//! `--set section.key=value` overrides are applied to the parsed document before it is typed;
//! array-of-table entries are addressed by index (`--set stimulus.0.value=0.8`).

pub use super::mechanics_config::MechanicsConfig;
pub use crate::coupling::EllipticityPolicy;
use crate::physics::stimulus::{Stimulus, StimulusKind};
use crate::physics::{ActiveTension, AlievPanfilov};
use crate::solvers::{LinearSolverKind, MassKind, OperatorPrecision, TimeScheme};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// An invalid scenario: what, where, and (when known) the line of the offending key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}{message}", location_prefix(file, *line))]
pub struct ConfigError {
    /// Scenario file (or `--set`).
    pub file: String,
    /// 1-based line, when known.
    pub line: Option<usize>,
    /// Dotted key, when known (e.g. `time.dt`).
    pub key: Option<String>,
    /// The message.
    pub message: String,
}

fn location_prefix(file: &str, line: Option<usize>) -> String {
    match line {
        Some(l) => format!("{file}:{l}: "),
        None if file.is_empty() => String::new(),
        None => format!("{file}: "),
    }
}

/// `[scenario]`: name and description.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ScenarioInfo {
    /// Name of the output folder `out/<name>/`; default: the file stem.
    pub name: Option<String>,
    /// What is simulated.
    pub model: ModelKind,
    /// What the scenario shows.
    pub description: String,
}

/// What a scenario simulates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ModelKind {
    /// The excitable medium on the fixed reference body (`[electro]`, `[diffusion]`).
    #[default]
    Electrophysiology,
    /// Quasi-static finite-strain mechanics alone (`[mechanics]`), uniform Tₐ.
    Mechanics,
    /// The coupled problem: the excitable medium on the deforming body with stress-assisted
    /// diffusion (eq. 2.5), `[mechanics]` on its own (possibly coarser) mesh, `[coupling]`.
    Electromechanics,
}

/// Mesh generator for a rectangle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MeshKind {
    /// Constrained-Delaunay quality mesh (≥ 30° angles).
    Unstructured,
    /// Structured, two triangles per square cell.
    Structured,
}

/// `[mesh]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MeshConfig {
    /// Target element size h (edge length), length units, > 0.
    pub h: f64,
    /// Rectangle [Lx, Ly], length units, > 0.
    pub size: [f64; 2],
    /// Generator used when no file is given.
    pub kind: MeshKind,
    /// A Gmsh .msh file (v2.2 or v4.1 ASCII) instead of the generator; relative to the scenario.
    pub file: Option<PathBuf>,
    /// Generate the mesh aligned with the constant diagonal `diffusion.anisotropy` (isotropic
    /// in the coordinates where the diffusion is; see `mesh::diffusion_aligned_stretch`).
    pub align_to_diffusion: bool,
}

impl Default for MeshConfig {
    fn default() -> Self {
        Self {
            h: 1.0,
            size: [250.0, 250.0],
            kind: MeshKind::Unstructured,
            file: None,
            align_to_diffusion: false,
        }
    }
}

/// `[electro]`: kinetics, active tension, initial state (Table 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ElectroConfig {
    /// k.
    pub k: f64,
    /// a.
    pub a: f64,
    /// b.
    pub b: f64,
    /// ε.
    pub epsilon: f64,
    /// μ1.
    pub mu1: f64,
    /// μ2.
    pub mu2: f64,
    /// ε0 of the tension switch.
    pub epsilon0: f64,
    /// k_Ta.
    pub k_ta: f64,
    /// Switch potential of ε(V).
    pub v_switch: f64,
    /// Initial V.
    pub v_init: f64,
    /// Initial r.
    pub r_init: f64,
    /// Initial Ta.
    pub ta_init: f64,
}

impl Default for ElectroConfig {
    fn default() -> Self {
        let k = AlievPanfilov::default();
        let t = ActiveTension::default();
        Self {
            k: k.k,
            a: k.a,
            b: k.b,
            epsilon: k.epsilon,
            mu1: k.mu1,
            mu2: k.mu2,
            epsilon0: t.epsilon0,
            k_ta: t.k_ta,
            v_switch: t.v_switch,
            v_init: 0.0,
            r_init: 0.4,
            ta_init: 0.2,
        }
    }
}

impl ElectroConfig {
    /// The kinetics parameters.
    pub fn kinetics(&self) -> AlievPanfilov {
        AlievPanfilov {
            k: self.k,
            a: self.a,
            b: self.b,
            epsilon: self.epsilon,
            mu1: self.mu1,
            mu2: self.mu2,
        }
    }

    /// The active-tension parameters.
    pub fn tension(&self) -> ActiveTension {
        ActiveTension {
            epsilon0: self.epsilon0,
            k_ta: self.k_ta,
            v_switch: self.v_switch,
        }
    }
}

/// `[diffusion]`: d(σ) = D0 (A + D1 σ + D2 σσ) (eq. 2.5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DiffusionConfig {
    /// D0 (length²/time), > 0.
    pub d0: f64,
    /// D1 (1/stress); used once mechanics is coupled.
    pub d1: f64,
    /// D2 (1/stress²); used once mechanics is coupled.
    pub d2: f64,
    /// Constant base anisotropy A = [[Axx, Axy], [Axy, Ayy]] given as [Axx, Ayy, Axy]; must be
    /// positive definite. Identity in the paper.
    pub anisotropy: [f64; 3],
}

impl Default for DiffusionConfig {
    fn default() -> Self {
        Self {
            d0: 1.0,
            d1: 0.0,
            d2: 0.0,
            anisotropy: [1.0, 1.0, 0.0],
        }
    }
}

/// `[time]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimeConfig {
    /// Time step Δt, > 0.
    pub dt: f64,
    /// Final time, > 0.
    pub t_end: f64,
    /// `semi-implicit` (paper) or `explicit`.
    pub scheme: TimeScheme,
}

impl Default for TimeConfig {
    fn default() -> Self {
        Self {
            dt: 0.02,
            t_end: 150.0,
            scheme: TimeScheme::SemiImplicit,
        }
    }
}

/// `[solver]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverConfig {
    /// `cholesky` or `cg`.
    pub linear: LinearSolverKind,
    /// `lumped`, `consistent` or `mixed`.
    pub mass: MassKind,
    /// CG relative tolerance, in (0, 1).
    pub cg_rel_tol: f64,
    /// `single` or `double`: storage precision of the CG operator values.
    pub cg_precision: OperatorPrecision,
    /// CG iteration limit, ≥ 1.
    pub cg_max_iter: usize,
}

impl Default for SolverConfig {
    fn default() -> Self {
        Self {
            linear: LinearSolverKind::Cholesky,
            mass: MassKind::Lumped,
            cg_rel_tol: 1e-7,
            cg_precision: OperatorPrecision::Double,
            cg_max_iter: 500,
        }
    }
}

/// `[[probe]]`: a named point of the reference configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeConfig {
    /// Name (e.g. `X0`).
    pub name: String,
    /// Reference position [x, y].
    pub position: [f64; 2],
}

/// `[analysis]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AnalysisConfig {
    /// Threshold V* of activation times.
    pub activation_threshold: f64,
    /// Probe pair [from, to] for the x conduction velocity.
    pub cv_x: Option<[String; 2]>,
    /// Probe pair [from, to] for the y conduction velocity.
    pub cv_y: Option<[String; 2]>,
}

impl Default for AnalysisConfig {
    fn default() -> Self {
        Self {
            activation_threshold: 0.5,
            cv_x: None,
            cv_y: None,
        }
    }
}

/// How spiral tips are located (`tips.method`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TipMethod {
    /// The paper's: centroid of the element of largest |∇r|.
    GradientMax,
    /// Crossings of the V = V* and ∂V/∂t = 0 isolines inside elements (sub-element, several tips).
    Isolines,
    /// Both, side by side in tips.csv.
    Both,
}

/// `[tips]`: spiral-tip tracking.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TipsConfig {
    /// Time between tip samples (time units); 0 disables tracking.
    pub every: f64,
    /// First sample time (time units), e.g. 400 for the paper's Figure 6 window.
    pub from: f64,
    /// Method(s).
    pub method: TipMethod,
    /// V* of the isoline method.
    pub v_star: f64,
    /// Largest tip displacement between two samples of one trajectory (length units).
    pub link_distance: f64,
}

impl Default for TipsConfig {
    fn default() -> Self {
        Self {
            every: 0.0,
            from: 0.0,
            method: TipMethod::Both,
            v_star: 0.5,
            link_distance: 10.0,
        }
    }
}

/// `[output]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputConfig {
    /// Interval of VTU snapshots (time units); 0 = only the first and last.
    pub vtu_every: f64,
    /// Interval of PNG snapshots of V and r; 0 = only the last.
    pub png_every: f64,
    /// Interval of probe samples in probes.csv; 0 = every step.
    pub probe_every: f64,
    /// Width of PNG pictures in pixels, 64..=4096.
    pub png_width: u32,
    /// Electromechanics: glyphs per side of the tensor-glyph pictures of the final state
    /// (png/glyphs_*.png: D0 C⁻¹, D and S); 0 = none.
    pub glyphs: usize,
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            vtu_every: 10.0,
            png_every: 25.0,
            probe_every: 0.5,
            png_width: 600,
            glyphs: 0,
        }
    }
}

/// `[checkpoint]`: periodic restart files (`mefsim run --resume`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CheckpointConfig {
    /// Time between checkpoints (time units, a whole number of steps); 0 = none.
    pub every: f64,
    /// Checkpoints kept (the newest), 1..=100.
    pub keep: usize,
}

impl Default for CheckpointConfig {
    fn default() -> Self {
        Self {
            every: 50.0,
            keep: 2,
        }
    }
}

/// A whole scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// `[scenario]`.
    pub scenario: ScenarioInfo,
    /// `[mesh]`.
    pub mesh: MeshConfig,
    /// `[electro]`.
    pub electro: ElectroConfig,
    /// `[diffusion]`.
    pub diffusion: DiffusionConfig,
    /// `[time]`.
    pub time: TimeConfig,
    /// `[solver]`.
    pub solver: SolverConfig,
    /// `[[stimulus]]`.
    pub stimulus: Vec<Stimulus>,
    /// `[[probe]]`.
    pub probe: Vec<ProbeConfig>,
    /// `[analysis]`.
    pub analysis: AnalysisConfig,
    /// `[tips]`.
    pub tips: TipsConfig,
    /// `[output]`.
    pub output: OutputConfig,
    /// `[checkpoint]`.
    pub checkpoint: CheckpointConfig,
    /// `[mechanics]` (used when `scenario.model` is `"mechanics"` or `"electromechanics"`).
    pub mechanics: MechanicsConfig,
    /// `[coupling]` (used when `scenario.model = "electromechanics"`).
    pub coupling: CouplingConfig,
}

/// Coupling strategy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CouplingMode {
    /// Mechanics every `mechanics_every` time units, explicit in between (multirate).
    Staggered,
    /// The paper's loop: per time step, iterate EP step ↔ mechanics solve until the diffusion
    /// tensor changes by less than `fixed_point_tol`.
    FixedPoint,
}

/// `[coupling]`: how the excitable medium and the mechanics exchange Tₐ and σ.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CouplingConfig {
    /// Strategy.
    pub mode: CouplingMode,
    /// Fixed point: stop when max over EP quadrature points of ‖ΔD‖_F / ‖D‖_F ≤ this, (0, 1).
    pub fixed_point_tol: f64,
    /// Fixed point: iterations per step before the run stops, 1..=100.
    pub fixed_point_max_iter: usize,
    /// Staggered: time between mechanics updates (time units, a whole number of steps, > 0): potential →
    /// tension, mechanics solve, stress → diffusion. The mechanics is also solved at t = 0.
    pub mechanics_every: f64,
    /// Policy when d(σ) is not positive definite at some EP quadrature point.
    pub ellipticity: EllipticityPolicy,
}

impl Default for CouplingConfig {
    fn default() -> Self {
        Self {
            mode: CouplingMode::Staggered,
            fixed_point_tol: 1e-6,
            fixed_point_max_iter: 10,
            mechanics_every: 1.0,
            ellipticity: EllipticityPolicy::Stop,
        }
    }
}

/// The commented default scenario (`mefsim config --default`): every key, unit, valid range and
/// paper default.
pub const DEFAULT_SCENARIO: &str = r#"# mefsim scenario: every key with its unit, valid range and default (paper Table 1).
# Units are the model's dimensionless ones: length in space units (domain 250 x 250),
# time in time units, V dimensionless (rest 0, excited ~1).

[scenario]
# name = "my-run"          # output folder out/<name>/ (default: the scenario file's stem)
model = "electrophysiology" # "electrophysiology" (excitable medium, fixed body),
                           # "mechanics" (quasi-static finite-strain mechanics, [mechanics]) or
                           # "electromechanics" (both, coupled through Ta and d(sigma), [coupling])
description = ""           # what the scenario shows

[mesh]
h = 1.0                    # target element size (edge length), > 0
size = [250.0, 250.0]      # rectangle [Lx, Ly] (paper: 250 x 250), each > 0
kind = "unstructured"      # "unstructured" (Delaunay, >= 30 deg angles) or "structured"
# file = "mesh.msh"        # Gmsh v2.2/v4.1 ASCII triangle mesh instead of the generator
align_to_diffusion = false # generator only, electrophysiology with a diagonal diffusion.anisotropy
                           # [Axx, Ayy, 0]: elements stretched (Axx/Ayy)^(1/4) along x and its
                           # inverse along y, isotropic where the diffusion is (same node count);
                           # strong anisotropy converges much faster (docs/verification.md)

[electro]                  # Nash-Panfilov kinetics (eq. 2.3) and active tension (eq. 2.2)
k = 8.0                    # excitation rate, > 0
a = 0.1                    # excitation threshold, 0 < a < 1
b = 0.15                   # recovery parameter, >= 0
epsilon = 0.001            # recovery rate, > 0
mu1 = 0.12                 # >= 0
mu2 = 0.3                  # > 0
epsilon0 = 0.1             # tension rate below the switch, > 0 (10*epsilon0 above it)
k_ta = 9.58                # tension per unit potential, >= 0
v_switch = 0.05            # switch potential of epsilon(V)
v_init = 0.0               # initial V, > -mu2
r_init = 0.4               # initial r (Table 1), >= 0
ta_init = 0.2              # initial Ta (Table 1)

[diffusion]                # d(sigma) = D0 (A + D1 sigma + D2 sigma sigma) (eq. 2.5)
d0 = 1.0                   # D0, length^2/time, > 0
d1 = 0.0                   # D1, 1/stress (acts once mechanics is coupled)
d2 = 0.0                   # D2, 1/stress^2 (acts once mechanics is coupled)
anisotropy = [1.0, 1.0, 0.0]  # constant base tensor A as [Axx, Ayy, Axy], positive definite

[time]
dt = 0.02                  # time step, > 0 (and below the reaction's stability bound 2/(k max(a,1-a)+1))
t_end = 150.0              # final time, > 0
scheme = "semi-implicit"   # "semi-implicit" (paper: diffusion implicit, reaction explicit) or "explicit"

[solver]
linear = "cholesky"        # "cholesky" (sparse direct, factorised once) or "cg" (Jacobi-preconditioned CG)
mass = "lumped"            # "lumped", "consistent" or "mixed" (their average; the scenarios' choice)
cg_rel_tol = 1e-7          # CG: ||r|| <= tol * ||M_L V*||, 0 < tol < 1 (1e-7: activation times within 1e-5 of 1e-8's)
cg_precision = "double"    # CG operator values stored as "double" or "single" (f32, arithmetic in f64)
cg_max_iter = 500          # CG iteration limit, >= 1

# Stimuli (any number). kind = "initial": set `variable` ("V", "r" or "Ta") to `value` at t = 0.
# kind = "current": add `amplitude` to dV/dt during [start, start + duration).
# region: { shape = "disc", center = [x, y], radius = R }
#       | { shape = "rectangle", min = [x0, y0], max = [x1, y1] }
#       | { shape = "half-plane", point = [x, y], normal = [nx, ny] }   # the side (X - point).normal <= 0
# [[stimulus]]
# kind = "initial"
# variable = "V"
# value = 1.0
# region = { shape = "disc", center = [125.0, 125.0], radius = 5.0 }

# Probes (any number): named points of the reference configuration, inside the mesh.
# [[probe]]
# name = "X0"
# position = [150.0, 125.0]

[analysis]
activation_threshold = 0.5 # V* of activation times (first upward crossing), 0 < V* < 1
# cv_x = ["X0", "X1"]      # probe pair of the x conduction velocity
# cv_y = ["Y0", "Y1"]      # probe pair of the y conduction velocity

[tips]                     # spiral-tip tracking (tips.csv, png/tips.png, summary.json "tips")
every = 0.0                # time between tip samples (0: no tracking), >= 0
from = 0.0                 # first sample time, >= 0 (paper Figure 6: 400)
method = "both"            # "gradient-max" (paper: element of max |grad r|), "isolines" (V = V* and dV/dt = 0 crossing, sub-element, several tips) or "both"
v_star = 0.5               # V* of the isoline method, 0 < V* < 1
link_distance = 10.0       # largest tip jump between samples within one trajectory, length units, > 0

[output]
vtu_every = 10.0           # time between VTU snapshots (0: first and last only), >= 0
png_every = 25.0           # time between PNG pictures of V and r (0: last only), >= 0
probe_every = 0.5          # time between probe samples in probes.csv (0: every step), >= 0
png_width = 600            # picture width in pixels, 64..4096
glyphs = 0                 # electromechanics: glyphs per side in png/glyphs_*.png of the final state (D0 C^-1, D, S), 0..=60 (0: none)

[checkpoint]               # restart files in <out>/checkpoints/ (`mefsim run ... --resume`)
every = 50.0               # time between checkpoints, a whole number of steps (0: none), >= 0
keep = 2                   # newest checkpoints kept, 1..=100

[mechanics]                # used by model = "mechanics" (quasi-static, total Lagrangian, 2D)
formulation = "taylor-hood" # "taylor-hood" (P2 displacement / P1 pressure) or "mixed-primal"
                           # (row-wise RT0 stress, BDM1 displacement, P0 pressure: the paper's;
                           # the stress feeding d(sigma) is then an unknown; docs/mixed-primal.md)
c1 = 6.0                   # Mooney-Rivlin c1, stress units, > 0 (Table 1: 6)
c2 = 2.0                   # Mooney-Rivlin c2, stress units, >= 0 (Table 1: 2)
incompressibility = "exact" # "exact" (J = 1, the paper's) or "penalty" (nearly incompressible)
bulk_modulus = 1000.0      # penalty only: bulk modulus kappa, stress units, > 0
active_stress = "isotropic" # "isotropic": +Ta I in sigma (paper eq. 2.4; with exact
                           # incompressibility it is absorbed by the pressure: no deformation)
                           # or "fibre": S_act = Ta f0 (x) f0 along `fibre` (deforms the body)
fibre = [1.0, 0.0]         # reference fibre direction (normalised), fibre active stress only
active_tension = 0.0       # uniform Ta of a model = "mechanics" run, stress units
# mesh_h = 5.0             # electromechanics: element size of the mechanics mesh (default: the EP mesh)
load_steps = 1             # increments of the ramped boundary data, 1..100000
newton_rel_tol = 1e-9      # Newton: scaled residual <= rel_tol * largest residual, (0, 1)
newton_abs_tol = 1e-12     # ... or <= abs_tol, (0, 1)
newton_max_iter = 25       # Newton iterations per increment, 1..1000
max_step_cuts = 6          # halvings of a failing increment before the run stops, <= 20
linear = "ldlt"            # saddle-point solver: "ldlt" (sign-regularised LDL^T + refinement)
                           # or "lu" (sparse LU with partial pivoting); Taylor-Hood only,
                           # mixed-primal always uses LU (its Jacobian is not symmetric)
interior_penalty = 10.0    # mixed-primal: penalty eta of the BDM1 tangential jumps (x mu/h), > 0
# boundary = ...           # none by default: conditions are [[mechanics.boundary]] tables
# pin = ...                # none by default: pinned vertices are [[mechanics.pin]] tables
# Sides without a condition are traction free. Examples:
# [[mechanics.boundary]]
# side = "left"            # "left" | "right" | "top" | "bottom" (or tag = N for Gmsh meshes)
# type = "displacement"    # "clamped" | "roller" | "traction-free" | "displacement"
# component = "x"          # displacement only: "x" | "y" | "both"
# law = "ramp"             # displacement only: "ramp" (value over load_steps) or "sin2-pulse"
# value = 0.0              # ramp: final displacement, length units
# [[mechanics.boundary]]
# side = "right"
# type = "displacement"
# component = "x"
# law = "sin2-pulse"       # u = amplitude sin^2(pi (t - start) / period) for t >= start
# amplitude = 50.0         # paper pacing: A = 50, T = 50, t* = 100
# period = 50.0
# start = 100.0
# [[mechanics.pin]]
# position = [0.0, 125.0]  # a mesh vertex
# component = "both"       # "x" | "y" | "both"

[coupling]                 # used by model = "electromechanics"
mode = "staggered"         # "staggered" (mechanics every `mechanics_every`) or "fixed-point"
                           # (the paper's: per step, EP step <-> mechanics until D settles)
fixed_point_tol = 1e-6     # fixed point: max relative change of D per iteration, (0, 1)
fixed_point_max_iter = 10  # fixed point: iterations per step before the run stops, 1..100
mechanics_every = 1.0      # staggered: time between mechanics updates (Ta -> mechanics -> D),
                           # a whole number of steps, > 0; the mechanics is also solved at t = 0
ellipticity = "stop"       # d(sigma) not positive definite somewhere: "stop" (error, exit 7) or
                           # "propagation-fault" (end the run as a propagation-fault result, exit 0)
"#;

fn err(file: &str, key: &str, message: String) -> ConfigError {
    ConfigError {
        file: file.to_string(),
        line: None,
        key: Some(key.to_string()),
        message,
    }
}

/// Levenshtein distance (for "did you mean" suggestions).
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

/// Turns serde's "unknown field `x`, expected one of `a`, `b`" into a message with a suggestion.
fn improve_message(message: &str) -> String {
    let first = message.lines().next().unwrap_or(message).trim();
    if let Some(rest) = first.strip_prefix("unknown field `") {
        if let Some((field, tail)) = rest.split_once('`') {
            let expected: Vec<&str> = tail.split('`').skip(1).step_by(2).collect();
            let best = expected
                .iter()
                .map(|e| (edit_distance(field, e), *e))
                .min()
                .filter(|(d, _)| *d <= 2.max(field.len() / 3));
            return match best {
                Some((_, e)) => format!(
                    "unknown key `{field}`; did you mean `{e}`? (valid keys: {})",
                    expected.join(", ")
                ),
                None => format!(
                    "unknown key `{field}` (valid keys: {})",
                    expected.join(", ")
                ),
            };
        }
    }
    if let Some(rest) = first.strip_prefix("unknown variant `") {
        return format!("unknown value `{rest}");
    }
    first.to_string()
}

fn line_of_offset(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// Line of the header of entry `i` of an array of tables, for keys `path.i` (`probe.2`,
/// `mechanics.boundary.0`): the (i+1)-th `[[path]]` header.
fn find_array_entry_line(text: &str, key: &str) -> Option<usize> {
    let (path, index) = key.rsplit_once('.')?;
    let index: usize = index.parse().ok()?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| {
            l.trim()
                .strip_prefix("[[")
                .and_then(|h| h.split("]]").next())
                .is_some_and(|h| h.trim() == path)
        })
        .nth(index)
        .map(|(i, _)| i + 1)
}

/// Line of `key = ` inside `[section]` (or of a whole `[section]` when `key` is empty).
fn find_key_line(text: &str, section: &str, key: &str) -> Option<usize> {
    let mut current = String::new();
    for (i, line) in text.lines().enumerate() {
        let t = line.trim();
        if let Some(h) = t.strip_prefix('[') {
            current = h
                .trim_start_matches('[')
                .split(']')
                .next()
                .unwrap_or("")
                .trim()
                .to_string();
            if key.is_empty() && current == section {
                return Some(i + 1);
            }
            continue;
        }
        if current == section && !key.is_empty() {
            if let Some((k, _)) = t.split_once('=') {
                if k.trim() == key {
                    return Some(i + 1);
                }
            }
        }
    }
    None
}

/// Parses a `--set` value as TOML (number, bool, array, inline table), else as a string.
fn parse_override_value(raw: &str) -> toml::Value {
    toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()))
}

/// Applies `section.key=value` to a parsed document.
///
/// # Errors
/// A [`ConfigError`] naming the override when it is malformed or addresses a missing entry.
pub fn apply_override(doc: &mut toml::Table, assignment: &str) -> Result<(), ConfigError> {
    let set_err = |m: String| ConfigError {
        file: "--set".into(),
        line: None,
        key: None,
        message: m,
    };
    let (path, raw) = assignment.split_once('=').ok_or_else(|| {
        set_err(format!(
            "`{assignment}` is not of the form section.key=value"
        ))
    })?;
    let parts: Vec<&str> = path.trim().split('.').collect();
    if parts.len() < 2 || parts.iter().any(|p| p.is_empty()) {
        return Err(set_err(format!("`{path}` is not a section.key path")));
    }
    let value = parse_override_value(raw.trim());
    let mut table = doc;
    let mut i = 0;
    while i < parts.len() - 1 {
        let part = parts[i];
        let entry = table
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        table = match entry {
            toml::Value::Table(t) => t,
            toml::Value::Array(a) => {
                i += 1;
                let idx: usize = parts[i].parse().map_err(|_| {
                    set_err(format!(
                        "`{part}` is a list: address an entry as {part}.N.key"
                    ))
                })?;
                let len = a.len();
                match a.get_mut(idx) {
                    Some(toml::Value::Table(t)) => t,
                    _ => {
                        return Err(set_err(format!(
                            "`{part}` has {len} entries, no entry {idx}"
                        )))
                    }
                }
            }
            _ => {
                return Err(set_err(format!(
                    "`{part}` in `{path}` is a value, not a section"
                )))
            }
        };
        i += 1;
    }
    if i != parts.len() - 1 {
        return Err(set_err(format!("`{path}` names a list entry, not a key")));
    }
    table.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

impl Scenario {
    /// Reads, overrides, types and validates a scenario file.
    ///
    /// # Errors
    /// [`ConfigError`] for unreadable files, TOML syntax, unknown keys (with a suggestion), wrong
    /// types and out-of-range values, each with the file line where it can be found.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self, ConfigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
            file: file.clone(),
            line: None,
            key: None,
            message: format!("cannot read scenario: {e}"),
        })?;
        let mut s = Self::parse(&text, &file, overrides)?;
        if s.scenario.name.is_none() {
            s.scenario.name = path.file_stem().map(|n| n.to_string_lossy().into_owned());
            s.validate(&file)?;
        }
        if let Some(f) = &s.mesh.file {
            if f.is_relative() {
                s.mesh.file = Some(path.parent().unwrap_or(Path::new(".")).join(f));
            }
        }
        Ok(s)
    }

    /// Parses scenario text (`file` is used in messages only).
    ///
    /// # Errors
    /// As [`Self::load`].
    pub fn parse(text: &str, file: &str, overrides: &[String]) -> Result<Self, ConfigError> {
        // Typed parse of the file alone first: its errors carry exact spans.
        let typed: Result<Self, toml::de::Error> = toml::from_str(text);
        let mut s = match typed {
            Err(e) => {
                return Err(ConfigError {
                    file: file.to_string(),
                    line: e.span().map(|s| line_of_offset(text, s.start)),
                    key: None,
                    message: improve_message(e.message()),
                })
            }
            Ok(s) => s,
        };
        if !overrides.is_empty() {
            let mut doc: toml::Table = toml::from_str(text).map_err(|e| ConfigError {
                file: file.to_string(),
                line: None,
                key: None,
                message: e.message().to_string(),
            })?;
            for o in overrides {
                apply_override(&mut doc, o)?;
            }
            s = Self::deserialize(toml::Value::Table(doc)).map_err(|e| ConfigError {
                file: "--set".into(),
                line: None,
                key: None,
                message: format!(
                    "{} (after applying {})",
                    improve_message(e.message()),
                    overrides.join(" ")
                ),
            })?;
        }
        s.validate(file).map_err(|mut e| {
            let from_set = e.key.as_ref().is_some_and(|k| {
                overrides.iter().any(|o| {
                    o.split('=').next().is_some_and(|p| {
                        let p = p.trim();
                        p == k || k.starts_with(&format!("{p}.")) || p.starts_with(&format!("{k}."))
                    })
                })
            });
            if from_set {
                e.file = "--set".into();
            } else if let Some(line) = e
                .key
                .as_deref()
                .and_then(|k| find_array_entry_line(text, k))
            {
                e.line = Some(line);
            } else if let Some(key) = &e.key {
                let (section, k) = key.split_once('.').unwrap_or((key.as_str(), ""));
                let k = k.split('.').next().unwrap_or("");
                e.line =
                    find_key_line(text, section, k).or_else(|| find_key_line(text, section, ""));
            }
            e
        })?;
        Ok(s)
    }

    /// Checks every value's range.
    ///
    /// # Errors
    /// The first invalid value, naming its key, unit and valid range.
    pub fn validate(&self, file: &str) -> Result<(), ConfigError> {
        let e = |key: &str, m: String| Err(err(file, key, m));
        let positive = |key: &str, v: f64, unit: &str| -> Result<(), ConfigError> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                e(key, format!("{key} = {v} is invalid: must be > 0 ({unit})"))
            }
        };
        let finite = |key: &str, v: f64| -> Result<(), ConfigError> {
            if v.is_finite() {
                Ok(())
            } else {
                e(key, format!("{key} = {v} is not a finite number"))
            }
        };
        let m = &self.mesh;
        if m.file.is_none() {
            positive("mesh.h", m.h, "element size, length units")?;
            positive(
                "mesh.size",
                m.size[0].min(m.size[1]),
                "rectangle [Lx, Ly], length units",
            )?;
            finite("mesh.size", m.size[0] + m.size[1])?;
            let per_axis = m.size[0].max(m.size[1]) / m.h;
            if per_axis > 1.0e5 {
                return e("mesh.h", format!("mesh.h = {} gives {per_axis:.2e} elements along one side of {:?}; the limit is 1e5 per side", m.h, m.size));
            }
            let n = m.size[0] * m.size[1] / (0.433 * m.h * m.h);
            if n > 2.0e7 {
                return e(
                    "mesh.h",
                    format!(
                        "mesh.h = {} gives about {n:.2e} triangles on {:?}; the limit is 2e7",
                        m.h, m.size
                    ),
                );
            }
        }
        let el = &self.electro;
        positive("electro.k", el.k, "excitation rate")?;
        if !(el.a > 0.0 && el.a < 1.0) {
            return e(
                "electro.a",
                format!(
                    "electro.a = {} is invalid: the threshold must lie in (0, 1)",
                    el.a
                ),
            );
        }
        if !(el.b >= 0.0 && el.b.is_finite()) {
            return e(
                "electro.b",
                format!("electro.b = {} is invalid: must be >= 0", el.b),
            );
        }
        positive("electro.epsilon", el.epsilon, "recovery rate")?;
        if !(el.mu1 >= 0.0 && el.mu1.is_finite()) {
            return e(
                "electro.mu1",
                format!("electro.mu1 = {} is invalid: must be >= 0", el.mu1),
            );
        }
        positive("electro.mu2", el.mu2, "recovery denominator")?;
        positive("electro.epsilon0", el.epsilon0, "tension rate")?;
        if !(el.k_ta >= 0.0 && el.k_ta.is_finite()) {
            return e(
                "electro.k_ta",
                format!("electro.k_ta = {} is invalid: must be >= 0", el.k_ta),
            );
        }
        finite("electro.v_switch", el.v_switch)?;
        if !(el.v_init > -el.mu2 && el.v_init.is_finite()) {
            return e(
                "electro.v_init",
                format!(
                    "electro.v_init = {} is invalid: must be finite and > -mu2 = {}",
                    el.v_init, -el.mu2
                ),
            );
        }
        if !(el.r_init >= 0.0 && el.r_init.is_finite()) {
            return e(
                "electro.r_init",
                format!("electro.r_init = {} is invalid: must be >= 0", el.r_init),
            );
        }
        finite("electro.ta_init", el.ta_init)?;
        let d = &self.diffusion;
        positive("diffusion.d0", d.d0, "diffusivity, length^2/time")?;
        finite("diffusion.d1", d.d1)?;
        finite("diffusion.d2", d.d2)?;
        let [axx, ayy, axy] = d.anisotropy;
        if !(axx > 0.0 && ayy > 0.0 && axx * ayy - axy * axy > 0.0 && (axx + ayy + axy).is_finite())
        {
            return e("diffusion.anisotropy", format!(
                "diffusion.anisotropy = {:?} is not positive definite (need Axx > 0, Ayy > 0, Axx*Ayy > Axy^2)", d.anisotropy));
        }
        if self.mesh.align_to_diffusion {
            let why = if self.mesh.file.is_some() {
                Some("needs the generator: remove mesh.file (a file mesh is used as it is)")
            } else if axy != 0.0 {
                Some("needs a diagonal diffusion.anisotropy [Axx, Ayy, 0]")
            } else if self.scenario.model != ModelKind::Electrophysiology {
                Some("is for electrophysiology scenarios (with mechanics the tensor follows the stress)")
            } else {
                None
            };
            if let Some(why) = why {
                return e(
                    "mesh.align_to_diffusion",
                    format!("mesh.align_to_diffusion = true {why}"),
                );
            }
        }
        let t = &self.time;
        positive("time.dt", t.dt, "time step")?;
        positive("time.t_end", t.t_end, "final time")?;
        if t.t_end / t.dt > 1.0e9 {
            return e(
                "time.dt",
                format!(
                    "time.t_end / time.dt = {:.2e} steps is more than 1e9",
                    t.t_end / t.dt
                ),
            );
        }
        let multiple =
            |x: f64| ((x / t.dt) - (x / t.dt).round()).abs() <= 1e-6 * (x / t.dt).max(1.0);
        if !multiple(t.t_end) {
            return e(
                "time.t_end",
                format!(
                    "time.t_end = {} is not a whole number of steps of time.dt = {}",
                    t.t_end, t.dt
                ),
            );
        }
        if t.scheme == TimeScheme::Explicit && self.solver.mass != MassKind::Lumped {
            return e(
                "solver.mass",
                "the explicit scheme uses the lumped mass: set solver.mass = \"lumped\"".into(),
            );
        }
        // Forward Euler of the tension ODE (rate up to 10 ε0) needs Δt · 10 ε0 < 2.
        let ta_bound = 2.0 / (10.0 * el.epsilon0);
        let electro = self.scenario.model == ModelKind::Electrophysiology;
        if electro && t.dt >= ta_bound {
            return e("time.dt", format!(
                "time.dt = {} exceeds the stability bound {ta_bound:.4e} of the explicit active-tension update (2 / (10 electro.epsilon0))", t.dt));
        }
        let s = &self.solver;
        if !(s.cg_rel_tol > 0.0 && s.cg_rel_tol < 1.0) {
            return e(
                "solver.cg_rel_tol",
                format!("solver.cg_rel_tol = {} must lie in (0, 1)", s.cg_rel_tol),
            );
        }
        if s.cg_max_iter == 0 {
            return e(
                "solver.cg_max_iter",
                "solver.cg_max_iter must be >= 1".into(),
            );
        }
        for (i, st) in self.stimulus.iter().enumerate() {
            let key = format!("stimulus.{i}");
            st.region
                .check()
                .or_else(|m| e(&format!("{key}.region"), format!("stimulus {i}: {m}")))?;
            match st.kind {
                StimulusKind::Initial => {
                    finite(&format!("{key}.value"), st.value)?;
                    use crate::physics::stimulus::Variable;
                    let bad = match st.variable {
                        Variable::V => st.value <= -el.mu2,
                        Variable::R => st.value < 0.0,
                        Variable::Ta => false,
                    };
                    if bad {
                        return e(&format!("{key}.value"), format!(
                            "stimulus {i}: value {} is invalid for {:?} (V must be > -mu2 = {}, r >= 0)", st.value, st.variable, -el.mu2));
                    }
                }
                StimulusKind::Current => {
                    finite(&format!("{key}.amplitude"), st.amplitude)?;
                    finite(&format!("{key}.start"), st.start)?;
                    positive(&format!("{key}.duration"), st.duration, "time units")?;
                    if st.duration < t.dt * (1.0 - 1e-9) {
                        return e(&format!("{key}.duration"), format!(
                            "stimulus {i}: duration {} is shorter than time.dt = {}: the current is applied at the steps t_n in [start, start + duration) and could miss every step", st.duration, t.dt));
                    }
                    if st.start >= t.t_end || st.start + st.duration <= 0.0 {
                        return e(
                            &format!("{key}.start"),
                            format!(
                                "stimulus {i}: the window [{}, {}) lies outside the run [0, {})",
                                st.start,
                                st.start + st.duration,
                                t.t_end
                            ),
                        );
                    }
                }
            }
        }
        let mut names: Vec<&str> = Vec::new();
        for (i, p) in self.probe.iter().enumerate() {
            if !p
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c))
            {
                return e(&format!("probe.{i}"), format!("probe {i}: name `{}` may use only letters, digits, `_`, `-` and `.` (it becomes a CSV column)", p.name.escape_debug()));
            }
            if p.name.is_empty() || names.contains(&p.name.as_str()) {
                return e(
                    &format!("probe.{i}"),
                    format!("probe {i}: name `{}` is empty or used twice", p.name),
                );
            }
            if !(p.position[0].is_finite() && p.position[1].is_finite()) {
                return e(
                    &format!("probe.{i}"),
                    format!(
                        "probe `{}`: position {:?} is not finite",
                        p.name, p.position
                    ),
                );
            }
            names.push(&p.name);
        }
        let a = &self.analysis;
        if !(a.activation_threshold > 0.0 && a.activation_threshold < 1.0) {
            return e(
                "analysis.activation_threshold",
                format!(
                    "analysis.activation_threshold = {} must lie in (0, 1)",
                    a.activation_threshold
                ),
            );
        }
        for (key, pair) in [("analysis.cv_x", &a.cv_x), ("analysis.cv_y", &a.cv_y)] {
            if let Some(pair) = pair {
                for n in pair {
                    if !names.contains(&n.as_str()) {
                        return e(
                            key,
                            format!(
                                "{key} names probe `{n}`, which is not defined (probes: {})",
                                names.join(", ")
                            ),
                        );
                    }
                }
            }
        }
        let tp = &self.tips;
        if !(tp.every >= 0.0 && tp.every.is_finite()) {
            return e(
                "tips.every",
                format!(
                    "tips.every = {} must be >= 0 (time units; 0 disables)",
                    tp.every
                ),
            );
        }
        if !(tp.from >= 0.0 && tp.from.is_finite()) {
            return e(
                "tips.from",
                format!("tips.from = {} must be >= 0 (time units)", tp.from),
            );
        }
        if !(tp.v_star > 0.0 && tp.v_star < 1.0) {
            return e(
                "tips.v_star",
                format!("tips.v_star = {} must lie in (0, 1)", tp.v_star),
            );
        }
        if !(tp.link_distance > 0.0 && tp.link_distance.is_finite()) {
            return e(
                "tips.link_distance",
                format!(
                    "tips.link_distance = {} must be > 0 (length units)",
                    tp.link_distance
                ),
            );
        }
        let o = &self.output;
        for (key, v) in [
            ("output.vtu_every", o.vtu_every),
            ("output.png_every", o.png_every),
            ("output.probe_every", o.probe_every),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return e(
                    key,
                    format!("{key} = {v} must be >= 0 (time units; 0 = see the default scenario)"),
                );
            }
        }
        for (key, v) in [
            ("output.vtu_every", o.vtu_every),
            ("output.png_every", o.png_every),
            ("output.probe_every", o.probe_every),
        ] {
            if v > 0.0 && !multiple(v) {
                return e(
                    key,
                    format!(
                        "{key} = {v} is not a whole number of steps of time.dt = {}",
                        t.dt
                    ),
                );
            }
        }
        let c = &self.checkpoint;
        if !(c.every >= 0.0 && c.every.is_finite()) {
            return e(
                "checkpoint.every",
                format!(
                    "checkpoint.every = {} must be >= 0 (time units; 0 = no checkpoints)",
                    c.every
                ),
            );
        }
        if c.every > 0.0 && !multiple(c.every) {
            return e(
                "checkpoint.every",
                format!(
                    "checkpoint.every = {} is not a whole number of steps of time.dt = {}",
                    c.every, t.dt
                ),
            );
        }
        if !(1..=100).contains(&c.keep) {
            return e(
                "checkpoint.keep",
                format!("checkpoint.keep = {} must lie in 1..=100", c.keep),
            );
        }
        if o.glyphs > 60 {
            return e(
                "output.glyphs",
                format!(
                    "output.glyphs = {} must lie in 0..=60 (glyphs per side)",
                    o.glyphs
                ),
            );
        }
        if !(64..=4096).contains(&o.png_width) {
            return e(
                "output.png_width",
                format!(
                    "output.png_width = {} must lie in 64..=4096 pixels",
                    o.png_width
                ),
            );
        }
        self.mechanics
            .validate(self.mesh.file.is_some())
            .map_err(|mut e| {
                e.file = file.to_string();
                e
            })?;
        if self.scenario.model == ModelKind::Electromechanics {
            let c = &self.coupling;
            if !(c.mechanics_every > 0.0
                && c.mechanics_every.is_finite()
                && multiple(c.mechanics_every))
            {
                return e(
                    "coupling.mechanics_every",
                    format!(
                        "coupling.mechanics_every = {} must be > 0 and a whole number of steps of time.dt = {}",
                        c.mechanics_every, t.dt
                    ),
                );
            }
            if !(c.fixed_point_tol > 0.0 && c.fixed_point_tol < 1.0) {
                return e(
                    "coupling.fixed_point_tol",
                    format!(
                        "coupling.fixed_point_tol = {} must lie in (0, 1)",
                        c.fixed_point_tol
                    ),
                );
            }
            if !(1..=100).contains(&c.fixed_point_max_iter) {
                return e(
                    "coupling.fixed_point_max_iter",
                    format!(
                        "coupling.fixed_point_max_iter = {} must lie in 1..=100",
                        c.fixed_point_max_iter
                    ),
                );
            }
            if self.mechanics.mesh_h.is_some() && self.mesh.file.is_some() {
                return e(
                    "mechanics.mesh_h",
                    "mechanics.mesh_h builds a coarser rectangle mesh; with mesh.file the mechanics uses the file's mesh: remove mechanics.mesh_h".into(),
                );
            }
        }
        if self.scenario.model == ModelKind::Mechanics
            && self.mechanics.is_time_dependent()
            && t.t_end / t.dt > 1.0e6
        {
            return e(
                "time.dt",
                format!(
                    "a mechanics run with a time-dependent law solves one Newton problem per step: time.t_end / time.dt = {:.2e} steps is more than 1e6",
                    t.t_end / t.dt
                ),
            );
        }
        if let Some(name) = &self.scenario.name {
            if name.is_empty() || name.contains(['/', '\\', '\0']) || name.starts_with('.') {
                return e(
                    "scenario.name",
                    format!(
                        "scenario.name `{name}` must be a plain folder name (no path separators, not starting with `.`)"
                    ),
                );
            }
        }
        Ok(())
    }

    /// Output folder name.
    pub fn name(&self) -> &str {
        self.scenario.name.as_deref().unwrap_or("scenario")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_commented_default_is_the_default() {
        let s: Scenario = toml::from_str(DEFAULT_SCENARIO).unwrap();
        assert_eq!(s, Scenario::default());
        assert!(s.validate("default").is_ok());
        // Every key of the typed default appears in the commented text.
        let doc = toml::Table::try_from(Scenario::default()).unwrap();
        for (section, v) in doc {
            if let toml::Value::Table(t) = v {
                for key in t.keys() {
                    assert!(
                        find_key_line(DEFAULT_SCENARIO, &section, key).is_some()
                            || DEFAULT_SCENARIO.contains(&format!("# {key} =")),
                        "{section}.{key} missing from DEFAULT_SCENARIO"
                    );
                }
            }
        }
    }

    #[test]
    fn unknown_keys_get_a_suggestion_and_a_line() {
        let e = Scenario::parse("[time]\ndt = 0.1\nt_edn = 3.0\n", "s.toml", &[]).unwrap_err();
        assert_eq!(e.line, Some(3));
        assert!(e.message.contains("did you mean `t_end`"), "{}", e.message);
        assert!(e.to_string().starts_with("s.toml:3: "));
    }

    #[test]
    fn ranges_are_checked_with_key_and_line() {
        let e = Scenario::parse("[diffusion]\n\nd0 = -1.0\n", "s.toml", &[]).unwrap_err();
        assert_eq!((e.line, e.key.as_deref()), (Some(3), Some("diffusion.d0")));
        assert!(e.message.contains("must be > 0"));
        let e = Scenario::parse("[time]\ndt = 0.0\n", "s.toml", &[]).unwrap_err();
        assert_eq!(e.key.as_deref(), Some("time.dt"));
        let e = Scenario::parse("[solver]\nlinear = \"lu\"\n", "s.toml", &[]).unwrap_err();
        assert_eq!(e.line, Some(2));
        assert!(e.message.contains("lu"), "{}", e.message);
    }

    #[test]
    fn overrides_replace_values_and_reach_list_entries() {
        let text = "[[stimulus]]\nkind = \"initial\"\nregion = { shape = \"disc\", center = [1.0, 1.0], radius = 2.0 }\n";
        let s = Scenario::parse(
            text,
            "s",
            &[
                "diffusion.d0=2".into(),
                "stimulus.0.value=0.7".into(),
                "time.scheme=explicit".into(),
            ],
        )
        .unwrap();
        assert_eq!(s.diffusion.d0, 2.0);
        assert_eq!(s.stimulus[0].value, 0.7);
        assert_eq!(s.time.scheme, TimeScheme::Explicit);
        let e = Scenario::parse(text, "s", &["diffusion.dd0=2".into()]).unwrap_err();
        assert!(e.message.contains("did you mean `d0`"), "{}", e.message);
        assert!(Scenario::parse(text, "s", &["stimulus.3.value=1".into()]).is_err());
        assert!(Scenario::parse(text, "s", &["nonsense".into()]).is_err());
    }
}
