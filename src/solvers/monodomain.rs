//! Time stepping of the excitable medium (paper eqs. 2.1–2.3 with eq. 2.2's tension ODE).
//!
//! The paper's scheme (§3, "Numerical method"): backward Euler in time, reaction explicit,
//! diffusion implicit. With P1 elements, mass M and stiffness K (K from the per-quadrature-point
//! tensor D), one step from t_n to t_{n+1} = t_n + Δt is
//!
//! $$ V^* = V^n + \Delta t\,\big(I_{ion}(V^n, r^n) + I_{stim}(t_n)\big), \qquad
//!    (M + \Delta t K)\,V^{n+1} = M V^*, $$
//! $$ r^{n+1} = r^n + \Delta t\, f(V^n, r^n), \qquad
//!    T_a^{n+1} = T_a^n + \Delta t\, \epsilon(V^n)(k_{T_a}V^n - T_a^n), $$
//!
//! with the reaction evaluated at the nodes ([`super::reaction`]; for a model of
//! [`crate::physics::ionic`] other than the paper's, r stands for its state variables and the
//! gates may take Rush–Larsen steps). M is lumped (default), consistent or their average
//! (mixed). The direct solver solves this system as written; CG solves the same equation for the
//! increment d = Vⁿ⁺¹ − V*, (M + Δt K) d = −Δt K V* ([`super::increment_cg`]). The explicit
//! variant replaces the solve by $V^{n+1} = V^* - \Delta t\, M_L^{-1} K V^n$ and is only accepted
//! below its stability bound, computed from the operator (Gershgorin bound on
//! $\lambda_{max}(M_L^{-1}K)$ plus the kinetics' largest rate).
//!
//! The first second-order option, SBDF2 (semi-implicit BDF2: Ascher, Ruuth & Wetton, SIAM J. Numer.
//! Anal. 32 (1995) 797), treats the same split with the BDF2 difference and the reaction
//! extrapolated linearly from the last two steps. With R = I_ion + I_stim − I_sac,
//!
//! $$ W^* = \tfrac13 (4V^n - V^{n-1}) + \tfrac23 \Delta t\,(2R^n - R^{n-1}), \qquad
//!    (M + \tfrac23 \Delta t K)\,V^{n+1} = M W^*, $$
//!
//! and every other nodal variable y (the kinetics' variables and Tₐ) takes the explicit part,
//! y^{n+1} = (4yⁿ − yⁿ⁻¹)/3 + (2Δt/3)(2gⁿ − gⁿ⁻¹). The first step is the paper's scheme
//! (first order, whose one-step error O(Δt²) keeps the global second order). The
//! extrapolated explicit part is stable for Δt |∂R/∂V| ≤ 4/3 on the negative real axis
//! (against 2 for forward Euler), so the reaction bound shrinks by a third; Rush–Larsen gates
//! are not combined with it (they are first order).
//!
//! The other second-order option, CNAB (Crank–Nicolson / Adams–Bashforth: the γ = ½, c = 0
//! member of the same paper's family), centres the diffusion at t_{n+½} and extrapolates the
//! reaction there,
//!
//! $$ W^* = V^n + \Delta t\,(\tfrac32 R^n - \tfrac12 R^{n-1}), \qquad
//!    (M + \tfrac12 \Delta t K)\,V^{n+1} = M W^* - \tfrac12 \Delta t K V^n, $$
//!
//! and every other nodal variable takes y^{n+1} = yⁿ + Δt(3/2 gⁿ − ½ gⁿ⁻¹). Its leading error
//! constants are smaller (5/12 against 2/3 for the explicit part, 1/12 against 1/3 for the
//! implicit one): on the planar front it halves SBDF2's time error at the same step
//! (docs/verification.md, section 2b). Adams–Bashforth 2 is stable for Δt |∂R/∂V| ≤ 1, and
//! Crank–Nicolson damps the stiffest diffusion modes less than BDF2 (amplification → −1 as
//! Δt λ → ∞; at the bundled Δt and h = 1, ½Δt λ_max(M⁻¹K) is below 1). The CG form solves
//! (M + ½Δt K) d = −½Δt K (W* + Vⁿ) for d = Vⁿ⁺¹ − W*.
//!
//! With adaptive steps (SBDF2 with CG, [`super::step_control`]), quiescent phases take steps of
//! 2, 4, … Δt with the variable-step coefficients, the operator M + c K formed again whenever
//! the step's c changes.

use super::increment_cg::IncrementCg;
use super::linear::{CgError, CgParams, LinearSolverError, SparseCholesky};
pub use super::reaction::TwoStep;
use super::reaction::{ReactionSlices, ReactionSweep, TwoStepSweep, CHUNK};
pub use super::reaction::{RegionalKinetics, StretchCoupling};
use super::step_control::{AdaptiveParams, StepControl, StepPlan, StepSizes};
use crate::fem::assembly::p1_elements;
use crate::fem::{
    assemble_consistent_mass, assemble_stiffness, lumped_mass, P1Triangle, SparsityPattern,
    TensorField,
};
use crate::mesh::Mesh;
use crate::physics::ionic::{StateVariable, MAX_STATE_VARIABLES};
use crate::physics::{ActiveTension, GateScheme, IonicKinetics, StretchActivatedCurrent};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};

/// Time discretisation of the diffusion term.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TimeScheme {
    /// Diffusion implicit, reaction explicit (the paper's scheme).
    SemiImplicit,
    /// Forward Euler for both; Δt limited by the stability bound.
    Explicit,
    /// SBDF2: BDF2 for the diffusion, the reaction extrapolated from the last two steps
    /// (second order; the first step is the paper's scheme).
    Sbdf2,
    /// CNAB: Crank–Nicolson for the diffusion, the reaction by the second-order
    /// Adams–Bashforth formula (second order; the first step is the paper's scheme).
    Cnab,
}

impl TimeScheme {
    /// The stable Δt times the largest rate of an explicitly advanced variable, and its
    /// printed form: 2 for forward Euler (the paper's scheme), 4/3 for SBDF2's extrapolation,
    /// 1 for Adams–Bashforth 2 (CNAB).
    pub fn explicit_stability(self) -> (f64, &'static str) {
        match self {
            Self::Sbdf2 => (4.0 / 3.0, "4/3"),
            Self::Cnab => (1.0, "1"),
            Self::SemiImplicit | Self::Explicit => (2.0, "2"),
        }
    }

    /// The two-step formula of a second-order scheme (`None` for the one-step schemes).
    pub fn two_step(self) -> Option<TwoStep> {
        match self {
            Self::Sbdf2 => Some(TwoStep::Sbdf2),
            Self::Cnab => Some(TwoStep::Cnab),
            Self::SemiImplicit | Self::Explicit => None,
        }
    }

    /// The name in scenario files (`time.scheme`).
    pub fn name(self) -> &'static str {
        match self {
            Self::SemiImplicit => "semi-implicit",
            Self::Explicit => "explicit",
            Self::Sbdf2 => "sbdf2",
            Self::Cnab => "cnab",
        }
    }
}

/// Mass matrix of the time derivative.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MassKind {
    /// Row-sum lumped mass (diagonal).
    Lumped,
    /// Consistent P1 mass.
    Consistent,
    /// The average ½(M_lumped + M_consistent). Lumping slows a front and the consistent mass
    /// speeds it up by errors of the same order and opposite sign (see the convergence table in
    /// docs/verification.md); their average cancels the leading term.
    Mixed,
}

/// Linear solver for M + Δt K.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LinearSolverKind {
    /// Sparse Cholesky, symbolic analysis reused.
    Cholesky,
    /// Jacobi-preconditioned conjugate gradient on the diffusion increment
    /// ([`IncrementCg`]).
    Cg,
}

/// Storage precision of the CG operator values (arithmetic is always double precision).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OperatorPrecision {
    /// Values rounded to `f32`: a relative perturbation ≤ 6e-8 of M + Δt K and K, which moves
    /// the diffusion increment by about that relative amount, for a third less matrix traffic.
    /// On the 2-core development machine the step is compute-bound and this does not pay
    /// (`mefsim bench` times both); it is for machines with less bandwidth per core.
    Single,
    /// Values kept in `f64` (the default).
    Double,
}

/// Parameters of [`MonodomainStepper`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MonodomainParams {
    /// Time step Δt.
    pub dt: f64,
    /// Diffusion time scheme.
    pub scheme: TimeScheme,
    /// Mass matrix.
    pub mass: MassKind,
    /// Linear solver.
    pub solver: LinearSolverKind,
    /// CG parameters (when `solver` is CG).
    pub cg: CgParams,
    /// Storage precision of the CG operator (when `solver` is CG).
    pub precision: OperatorPrecision,
    /// Excitable kinetics.
    pub kinetics: IonicKinetics,
    /// How the kinetics' gates are advanced.
    pub gates: GateScheme,
    /// Active tension.
    pub tension: ActiveTension,
    /// Adaptive steps for quiescent phases (SBDF2 with CG only; `None`: every step is Δt).
    pub adaptive: Option<AdaptiveParams>,
}

impl MonodomainParams {
    /// The defaults of the bundled scenarios at time step `dt`: semi-implicit scheme, mixed
    /// mass, CG to a relative residual of 1e-7 with the operator in double precision, Table-1
    /// kinetics and tension.
    ///
    /// Why 1e-7: the residual is relative to ‖M_L V*‖, and the predictor often meets it without
    /// an iteration. Measured on the bundled target pattern to t = 60 (114k nodes): 0.80 CG
    /// iterations per step against 1.01 at 1e-8 (solve time −17 %), activation times at the
    /// probes changed by ≤ 7e-6 (the discretisation error there is ~0.07). At 1e-6 they changed
    /// by 1.2e-4 for no further gain (0.78 iterations per step).
    pub fn with_dt(dt: f64) -> Self {
        Self {
            dt,
            scheme: TimeScheme::SemiImplicit,
            mass: MassKind::Mixed,
            solver: LinearSolverKind::Cg,
            cg: CgParams {
                rel_tol: 1e-7,
                ..CgParams::default()
            },
            precision: OperatorPrecision::Double,
            kinetics: IonicKinetics::default(),
            gates: GateScheme::default(),
            tension: ActiveTension::default(),
            adaptive: None,
        }
    }
}

/// Nodal state of the excitable medium, one array per variable.
#[derive(Debug, Clone, PartialEq)]
pub struct EpState {
    /// Transmembrane potential V.
    pub v: Vec<f64>,
    /// The kinetics' state variables besides V, in the order of
    /// [`IonicKinetics::variables`] (Aliev–Panfilov: the recovery variable r).
    pub ionic: Vec<Vec<f64>>,
    /// Active tension Ta.
    pub ta: Vec<f64>,
}

impl EpState {
    /// Uniform state on `n` nodes: V, the kinetics' variables `ionic`, Ta.
    pub fn uniform(n: usize, v: f64, ionic: &[f64], ta: f64) -> Self {
        Self {
            v: vec![v; n],
            ionic: ionic.iter().map(|&y| vec![y; n]).collect(),
            ta: vec![ta; n],
        }
    }

    /// The first state variable besides V (Aliev–Panfilov's r; the first gate of the other
    /// models), the recovery field of tip tracking.
    pub fn recovery(&self) -> &[f64] {
        &self.ionic[0]
    }
}

/// Failure of a time step.
#[derive(Debug, thiserror::Error)]
pub enum StepError {
    /// Regional kinetics of different models.
    #[error("regional kinetics mix the models {first} and {other}: every region takes the scenario's model")]
    MixedModels {
        /// The first set's model.
        first: &'static str,
        /// Another set's model.
        other: &'static str,
    },
    /// Regional kinetics that do not fit the mesh.
    #[error("regional kinetics for {nodes} nodes with {sets} parameter sets do not fit the mesh of {mesh_nodes} nodes")]
    Regions {
        /// Nodes given.
        nodes: usize,
        /// Parameter sets given.
        sets: usize,
        /// Nodes of the mesh.
        mesh_nodes: usize,
    },
    /// SBDF2 or CNAB asked for with Rush–Larsen gates.
    #[error("time.scheme = \"{scheme}\" extrapolates every state variable of {model} explicitly and cannot take Rush-Larsen gates (first order): set electro.gate_scheme = \"forward-euler\"")]
    TwoStepGates {
        /// The scheme.
        scheme: &'static str,
        /// The model.
        model: &'static str,
    },
    /// NaN or infinity appeared in the state.
    #[error("non-finite value {value} of {variable} at node {node}")]
    NonFinite {
        /// `V`, `Ta` or a state variable of the kinetics.
        variable: &'static str,
        /// Node index.
        node: usize,
        /// The value.
        value: f64,
    },
    /// Δt above the stability bound of the explicit scheme or of the explicit reaction.
    #[error("time step dt = {dt} exceeds the stability bound {bound:.4e} of the {what}")]
    Unstable {
        /// Δt requested.
        dt: f64,
        /// Largest stable Δt.
        bound: f64,
        /// Which part limits it.
        what: &'static str,
    },
    /// Adaptive steps asked for where they cannot be taken.
    #[error("adaptive steps (time.adaptive = true) {reason}")]
    Adaptive {
        /// Why not.
        reason: String,
    },
    /// The assembled diffusion operator overflows (a diffusion tensor far out of range).
    #[error("the assembled diffusion operator has an entry of magnitude {max:e} (not finite, or beyond 1e150): the diffusion tensor is out of range (diffusion.d0, diffusion.anisotropy; coupled, also diffusion.d1, diffusion.d2 and the stress)")]
    Operator {
        /// The largest magnitude found (infinite or NaN for a non-finite entry).
        max: f64,
    },
    /// The direct solver failed.
    #[error(transparent)]
    Direct(#[from] LinearSolverError),
    /// CG failed.
    #[error(transparent)]
    Iterative(#[from] CgError),
}

/// A failed step with its time and, for a non-finite value, the node's position.
#[derive(Debug)]
pub struct StepFailure {
    /// Time at the start of the failed step.
    pub t: f64,
    /// What failed.
    pub source: StepError,
    /// Position of the node of a [`StepError::NonFinite`] (NaN if unknown).
    pub position: [f64; 2],
}

impl std::fmt::Display for StepFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let t = self.t;
        match &self.source {
            StepError::NonFinite {
                variable,
                node,
                value,
            } => write!(
                f,
                "numerical failure at t = {t}: {variable} = {value} at node {node} (X = {:?}); \
                 reduce time.dt or check the kinetics parameters",
                self.position
            ),
            e @ StepError::Unstable { .. } => write!(f, "time.dt: {e}"),
            e @ StepError::Adaptive { .. } => write!(f, "time.adaptive: {e}"),
            e @ StepError::Operator { .. } => write!(f, "diffusion at t = {t}: {e}"),
            other => write!(f, "linear solver failed at t = {t}: {other}"),
        }
    }
}

impl std::error::Error for StepFailure {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.source)
    }
}

impl StepError {
    /// This failure at time `t` on `mesh` (which gives the position of a non-finite node).
    pub fn at(self, t: f64, mesh: &Mesh) -> StepFailure {
        let position = match &self {
            StepError::NonFinite { node, .. } => {
                mesh.points.get(*node).copied().unwrap_or([f64::NAN; 2])
            }
            _ => [f64::NAN; 2],
        };
        StepFailure {
            t,
            source: self,
            position,
        }
    }
}

/// Accumulated wall time per phase.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct StepTimings {
    /// Steps taken.
    pub steps: u64,
    /// Explicit reaction updates.
    pub reaction: Duration,
    /// Operator assembly and factorisation.
    pub assembly: Duration,
    /// Linear solves (or the explicit diffusion update).
    pub solve: Duration,
    /// Total CG iterations.
    pub cg_iterations: u64,
}

enum Solver {
    Cholesky(Box<SparseCholesky>),
    Cg32(Box<IncrementCg<f32>>),
    Cg64(Box<IncrementCg<f64>>),
    Explicit,
}

/// Advances [`EpState`] by one step of the semi-implicit (or explicit) scheme. Holds the operators
/// in one fixed sparsity pattern; [`Self::set_diffusion`] reassembles them for a new tensor field
/// without allocating.
pub struct MonodomainStepper {
    params: MonodomainParams,
    pattern: SparsityPattern,
    elements: Vec<P1Triangle>,
    lumped: Vec<f64>,
    consistent: Vec<f64>,
    stiffness: Vec<f64>,
    system: Vec<f64>,
    element_scratch: Vec<[[f64; 3]; 3]>,
    solver: Solver,
    v_star: Vec<f64>,
    increment: Vec<f64>,
    increment_old: Vec<f64>,
    increment_older: Vec<f64>,
    guess: Vec<f64>,
    partials: Vec<(bool, f64)>,
    rhs: Vec<f64>,
    timings: StepTimings,
    stable_dt: f64,
    regional: Option<RegionalKinetics>,
    sac: Option<StretchCoupling>,
    /// SBDF2 and CNAB: per node, the combination of the previous step's value and rate of
    /// every variable that the next step needs (empty for the one-step schemes); see
    /// [`TwoStepHistory`].
    two_step: TwoStepHistory,
    /// CNAB with CG: W* + Vⁿ, whose K-product is the increment's right-hand side; with the
    /// direct solver the product K Vⁿ (empty for the other schemes).
    v_sum: Vec<f64>,
    /// Adaptive steps: the controller and the potentials it keeps.
    control: Option<StepControl>,
    /// The implicit coefficient of the formed operator M + c K.
    system_dt: f64,
    /// The stretch-activated current's largest conductance G_s (λ − 1)⁺ at the last update (a
    /// rate added to the reaction's in the adaptive steps' stability cap).
    sac_rate: f64,
}

/// The history of SBDF2 or CNAB at the nodes: for node i, `values[i * stride ..][..stride]`
/// holds, for V, Tₐ and then each state variable y, the combination qⁿ⁻¹ of the previous step
/// that the next step needs (g the variable's rate, R for V): −yⁿ⁻¹/3 − ⅔Δt gⁿ⁻¹ for SBDF2,
/// −½Δt gⁿ⁻¹ for CNAB.
#[derive(Debug, Clone, Default)]
struct TwoStepHistory {
    values: Vec<f64>,
    stride: usize,
    /// Whether a step has filled `values` (the next step is then two-step, not the start).
    started: bool,
}

/// The largest power of two ≤ `x` (1 for x < 2).
fn largest_power_of_two(x: f64) -> u32 {
    let mut m = 1u32;
    while f64::from(m) * 2.0 <= x && m < (1 << 20) {
        m *= 2;
    }
    m
}

/// Entries per node of the SBDF2 or CNAB history for a kinetics with `variables` state
/// variables.
pub fn two_step_stride(variables: usize) -> usize {
    2 + variables
}

impl MonodomainStepper {
    /// Builds the operators on `mesh` for the tensor field `d`.
    ///
    /// # Errors
    /// [`StepError::Unstable`] if Δt exceeds the reaction's (or, for the explicit scheme, the
    /// diffusion's) stability bound; solver errors if M + Δt K cannot be factorised.
    pub fn new(mesh: &Mesh, d: &TensorField, params: MonodomainParams) -> Result<Self, StepError> {
        let pattern = SparsityPattern::p1(mesh);
        let elements = p1_elements(mesh);
        let lumped = lumped_mass(mesh, &elements);
        let mut consistent = Vec::new();
        if params.mass != MassKind::Lumped && params.scheme != TimeScheme::Explicit {
            consistent = vec![0.0; pattern.nnz()];
            assemble_consistent_mass(&elements, &pattern, &mut consistent);
            if params.mass == MassKind::Mixed {
                for v in consistent.iter_mut() {
                    *v *= 0.5;
                }
                for (i, &slot) in pattern.diag.iter().enumerate() {
                    consistent[slot as usize] += 0.5 * lumped[i];
                }
            }
        }
        let n = pattern.n;
        let solver = match (params.scheme, params.solver) {
            (TimeScheme::Explicit, _) => Solver::Explicit,
            (_, LinearSolverKind::Cholesky) => {
                Solver::Cholesky(Box::new(SparseCholesky::new(&pattern)?))
            }
            (_, LinearSolverKind::Cg) => match params.precision {
                OperatorPrecision::Single => {
                    Solver::Cg32(Box::new(IncrementCg::new(n, pattern.nnz(), params.cg)))
                }
                OperatorPrecision::Double => {
                    Solver::Cg64(Box::new(IncrementCg::new(n, pattern.nnz(), params.cg)))
                }
            },
        };
        let mut s = Self {
            params,
            stiffness: vec![0.0; pattern.nnz()],
            system: vec![0.0; pattern.nnz()],
            pattern,
            elements,
            lumped,
            consistent,
            element_scratch: Vec::new(),
            solver,
            v_star: vec![0.0; n],
            increment: vec![0.0; n],
            increment_old: vec![0.0; n],
            increment_older: vec![0.0; n],
            guess: vec![0.0; n],
            partials: Vec::new(),
            rhs: vec![0.0; n],
            timings: StepTimings::default(),
            stable_dt: f64::INFINITY,
            regional: None,
            sac: None,
            two_step: TwoStepHistory::default(),
            v_sum: Vec::new(),
            control: None,
            system_dt: 0.0,
            sac_rate: 0.0,
        };
        if params.scheme.two_step().is_some() {
            let variables = params.kinetics.variables();
            if params.gates == GateScheme::RushLarsen && variables.iter().any(|v| v.gate) {
                return Err(StepError::TwoStepGates {
                    scheme: params.scheme.name(),
                    model: params.kinetics.name(),
                });
            }
            let stride = two_step_stride(variables.len());
            s.two_step = TwoStepHistory {
                values: vec![0.0; n * stride],
                stride,
                started: false,
            };
        }
        if params.scheme == TimeScheme::Cnab {
            s.v_sum = vec![0.0; n];
        }
        let react = s.reaction_stability() / params.kinetics.reaction_rate_bound(params.gates);
        if params.dt > react {
            return Err(StepError::Unstable {
                dt: params.dt,
                bound: react,
                what: s.reaction_bound_name(
                    "explicit reaction (2 / max rate of the kinetics)",
                    "explicit reaction of SBDF2 (4/3 / max rate of the kinetics)",
                    "explicit reaction of CNAB (1 / max rate of the kinetics)",
                ),
            });
        }
        if let Some(a) = params.adaptive {
            s.control = Some(StepControl::new(n, a));
            s.limit_steps()?;
        }
        s.set_diffusion(mesh, d)?;
        Ok(s)
    }

    /// Adaptive steps: checks that they can be taken and caps the longest at the explicit
    /// reaction's stability bound, 4/3 over the kinetics' and the tension ODE's largest rates
    /// plus the stretch-activated current's G_s (λ − 1)⁺ at the last update. A longest step set
    /// above the bound without that current is refused; the current then only lowers the cap
    /// (a step chosen before an update keeps its length, one step).
    fn limit_steps(&mut self) -> Result<(), StepError> {
        let extra_rate = self.sac_rate;
        let Some(control) = &self.control else {
            return Ok(());
        };
        let reason = match (self.params.scheme, &self.solver) {
            (TimeScheme::Sbdf2, Solver::Cg32(_) | Solver::Cg64(_)) => None,
            (TimeScheme::Sbdf2, _) => Some("need solver.linear = \"cg\": every change of the step forms M + c K again, which CG takes in one pass and a direct solver would refactorise"),
            _ => Some("need time.scheme = \"sbdf2\": the error estimate and the variable-step coefficients are those of the second-order scheme"),
        };
        if let Some(reason) = reason {
            return Err(StepError::Adaptive {
                reason: reason.into(),
            });
        }
        let tension = match &self.regional {
            None => self.params.tension.epsilon0,
            Some(k) => k.sets.iter().map(|(_, t)| t.epsilon0).fold(0.0, f64::max),
        };
        let rate = self.largest_reaction_rate().max(10.0 * tension) + extra_rate;
        let bound = self.reaction_stability() / rate;
        let dt = self.params.dt;
        let stable = largest_power_of_two((bound / dt).floor());
        let asked = control.params().max_multiplier;
        if let Some(asked) = asked.filter(|&m| m > stable && extra_rate == 0.0) {
            return Err(StepError::Adaptive {
                reason: format!(
                    "need time.adaptive_max_dt = {} at most the explicit reaction's stability bound {bound:.4e} (4/3 / max rate of the kinetics and of the tension ODE)",
                    f64::from(asked) * dt
                ),
            });
        }
        if stable < 2 && extra_rate == 0.0 {
            return Err(StepError::Adaptive { reason: format!("find no stable step of 2 dt = {}: the explicit reaction's bound is {bound:.4e}", 2.0 * dt) });
        }
        if let Some(c) = &mut self.control {
            c.cap(asked.unwrap_or(stable).min(stable).max(1));
        }
        Ok(())
    }

    /// Gives the nodes their own kinetics (`params.kinetics` and `params.tension` are then
    /// unused), checking Δt against every set's reaction bound.
    ///
    /// # Errors
    /// [`StepError::Unstable`] if Δt exceeds a set's bound; [`StepError::Regions`] if
    /// `of_node` does not fit the mesh or names a set that does not exist.
    pub fn set_regional_kinetics(&mut self, k: RegionalKinetics) -> Result<(), StepError> {
        if k.of_node.len() != self.lumped.len()
            || k.of_node.iter().any(|&i| usize::from(i) >= k.sets.len())
        {
            return Err(StepError::Regions {
                nodes: k.of_node.len(),
                sets: k.sets.len(),
                mesh_nodes: self.lumped.len(),
            });
        }
        let first = k.sets.first().map(|s| s.0.kind());
        if let Some(other) = k.sets.iter().find(|s| Some(s.0.kind()) != first) {
            return Err(StepError::MixedModels {
                first: first.map_or("", |k| k.name()),
                other: other.0.name(),
            });
        }
        for (kin, _) in &k.sets {
            let react = self.reaction_stability() / kin.reaction_rate_bound(self.params.gates);
            if self.params.dt > react {
                return Err(StepError::Unstable {
                    dt: self.params.dt,
                    bound: react,
                    what: self.reaction_bound_name(
                        "explicit reaction of a region (2 / max rate of its kinetics)",
                        "explicit reaction of SBDF2 in a region (4/3 / max rate of its kinetics)",
                        "explicit reaction of CNAB in a region (1 / max rate of its kinetics)",
                    ),
                });
            }
        }
        self.regional = Some(k);
        self.limit_steps()
    }

    /// Adds the stretch-activated current at the node stretches `stretch` (from the current
    /// deformation; called again at every mechanics update), checking Δt against the reaction
    /// bound raised by the largest conductance G_s (λ − 1)⁺.
    ///
    /// # Errors
    /// [`StepError::Unstable`] if Δt exceeds that bound; [`StepError::Regions`] if `stretch`
    /// does not fit the mesh.
    pub fn set_stretch_activated_current(
        &mut self,
        current: StretchActivatedCurrent,
        stretch: &[f64],
    ) -> Result<(), StepError> {
        if stretch.len() != self.lumped.len() {
            return Err(StepError::Regions {
                nodes: stretch.len(),
                sets: 1,
                mesh_nodes: self.lumped.len(),
            });
        }
        let g_max = stretch
            .iter()
            .map(|&l| current.conductance(l))
            .fold(0.0, f64::max);
        let react = self.reaction_stability() / (self.largest_reaction_rate() + g_max);
        if self.params.dt > react {
            return Err(StepError::Unstable {
                dt: self.params.dt,
                bound: react,
                what: self.reaction_bound_name(
                    "explicit reaction with the stretch-activated current (2 / (max rate of the kinetics + G_s (λ − 1)))",
                    "explicit reaction of SBDF2 with the stretch-activated current (4/3 / (max rate of the kinetics + G_s (λ − 1)))",
                    "explicit reaction of CNAB with the stretch-activated current (1 / (max rate of the kinetics + G_s (λ − 1)))",
                ),
            });
        }
        self.sac_rate = g_max;
        self.limit_steps()?;
        match &mut self.sac {
            Some(s) => {
                s.current = current;
                s.stretch.copy_from_slice(stretch);
            }
            None => {
                self.sac = Some(StretchCoupling {
                    current,
                    stretch: stretch.to_vec(),
                })
            }
        }
        Ok(())
    }

    /// The stretch-activated current and the node stretches, if any.
    pub fn stretch_coupling(&self) -> Option<&StretchCoupling> {
        self.sac.as_ref()
    }

    /// The stable Δt times the largest rate of the explicit reaction: 2 for forward Euler,
    /// 4/3 for SBDF2's extrapolation, 1 for CNAB's Adams–Bashforth 2 (module documentation).
    fn reaction_stability(&self) -> f64 {
        self.params.scheme.explicit_stability().0
    }

    /// The name of a reaction bound: `paper` for the paper's scheme, `sbdf2` for SBDF2,
    /// `cnab` for CNAB.
    fn reaction_bound_name(
        &self,
        paper: &'static str,
        sbdf2: &'static str,
        cnab: &'static str,
    ) -> &'static str {
        match self.params.scheme {
            TimeScheme::Sbdf2 => sbdf2,
            TimeScheme::Cnab => cnab,
            TimeScheme::SemiImplicit | TimeScheme::Explicit => paper,
        }
    }

    /// The largest reaction rate bound over the kinetics in use.
    fn largest_reaction_rate(&self) -> f64 {
        let gates = self.params.gates;
        match &self.regional {
            None => self.params.kinetics.reaction_rate_bound(gates),
            Some(k) => k
                .sets
                .iter()
                .map(|(kin, _)| kin.reaction_rate_bound(gates))
                .fold(0.0, f64::max),
        }
    }

    /// Parameters in use.
    pub fn params(&self) -> &MonodomainParams {
        &self.params
    }

    /// The sparsity pattern of the operators.
    pub fn pattern(&self) -> &SparsityPattern {
        &self.pattern
    }

    /// Stiffness values K (in [`Self::pattern`]).
    pub fn stiffness(&self) -> &[f64] {
        &self.stiffness
    }

    /// Lumped mass (nodal).
    pub fn lumped_mass(&self) -> &[f64] {
        &self.lumped
    }

    /// Largest stable Δt of the explicit scheme for the current operator (Gershgorin bound);
    /// infinite for the semi-implicit scheme, whose diffusion part is unconditionally stable.
    pub fn stable_dt(&self) -> f64 {
        self.stable_dt
    }

    /// Entries of the Cholesky factor, when the direct solver is in use.
    pub fn factor_nnz(&self) -> Option<usize> {
        match &self.solver {
            Solver::Cholesky(c) => Some(c.nnz_factor()),
            _ => None,
        }
    }

    /// Accumulated timings.
    pub fn timings(&self) -> StepTimings {
        self.timings
    }

    /// The history the next step depends on besides the state: the last three diffusion
    /// increments of the CG initial guess (newest first), then the SBDF2 or CNAB history at
    /// the nodes (empty for the other schemes; [`Self::two_step_history_len`] entries).
    /// A restart that restores them with [`Self::restore_history`] continues bitwise like the
    /// uninterrupted run.
    pub fn history(&self) -> [&[f64]; 4] {
        [
            &self.increment,
            &self.increment_old,
            &self.increment_older,
            &self.two_step.values,
        ]
    }

    /// The length of the fourth entry of [`Self::history`]: nodes × (2 + the kinetics' state
    /// variables) for SBDF2 and CNAB, 0 otherwise.
    pub fn two_step_history_len(&self) -> usize {
        self.two_step.values.len()
    }

    /// Restores [`Self::history`] and the step counters of [`Self::timings`]. SBDF2 and CNAB
    /// count as started after a step (`timings.steps > 0`); its operator then needs
    /// [`Self::form_operator`] (or [`Self::set_diffusion`]) before the next step.
    ///
    /// # Panics
    /// If a length is not the one of [`Self::history`] (the caller checks).
    pub fn restore_history(&mut self, history: [&[f64]; 4], timings: StepTimings) {
        self.increment.copy_from_slice(history[0]);
        self.increment_old.copy_from_slice(history[1]);
        self.increment_older.copy_from_slice(history[2]);
        self.two_step.values.copy_from_slice(history[3]);
        self.timings = timings;
        self.two_step.started = self.params.scheme.two_step().is_some() && timings.steps > 0;
    }

    /// Forms the operator M + Δt K of the next step again from the assembled K (after
    /// [`Self::restore_history`] of a started SBDF2 or CNAB history: M + ⅔Δt K or
    /// M + ½Δt K).
    ///
    /// # Errors
    /// As [`Self::set_diffusion`].
    pub fn form_operator(&mut self) -> Result<(), StepError> {
        let start = Instant::now();
        let result = self.form_system(false);
        self.timings.assembly += start.elapsed();
        result
    }

    /// Reassembles K for a new tensor field, forms M + Δt K in place, refactorises.
    ///
    /// # Errors
    /// As [`Self::new`].
    pub fn set_diffusion(&mut self, mesh: &Mesh, d: &TensorField) -> Result<(), StepError> {
        let start = Instant::now();
        assemble_stiffness(
            mesh,
            &self.elements,
            &self.pattern,
            d,
            &mut self.element_scratch,
            &mut self.stiffness,
        );
        // CG squares residuals of the size of Δt K: entries beyond 1e150 overflow there.
        let mut max = 0.0f64;
        for k in &self.stiffness {
            if !k.is_finite() {
                max = f64::INFINITY;
                break;
            }
            max = max.max(k.abs());
        }
        if !(max * self.params.dt.max(1.0) <= 1e150) {
            return Err(StepError::Operator { max });
        }
        let result = self.form_system(false);
        self.timings.assembly += start.elapsed();
        result
    }

    /// The Δt of the implicit diffusion: Δt, or once the history is filled ⅔Δt (SBDF2) or
    /// ½Δt (CNAB); adaptive steps: the coefficient of the coming step.
    fn implicit_dt(&self) -> f64 {
        if let Some(c) = &self.control {
            c.implicit_dt(self.params.dt, self.two_step.started)
        } else if self.two_step.started {
            match self.params.scheme {
                TimeScheme::Cnab => 0.5 * self.params.dt,
                _ => 2.0 / 3.0 * self.params.dt,
            }
        } else {
            self.params.dt
        }
    }

    /// Forms M + Δt K (Δt of [`Self::implicit_dt`]) from the assembled K and hands it to the
    /// solver (factorises it for Cholesky; CG takes K too unless `same_stiffness`, a new Δt
    /// only); for the explicit scheme, checks the stability bound.
    fn form_system(&mut self, same_stiffness: bool) -> Result<(), StepError> {
        let dt = self.implicit_dt();
        self.system_dt = dt;
        match &mut self.solver {
            Solver::Explicit => {
                // λ_max(M_L⁻¹K) ≤ max_i Σ_j |K_ij| / m_i (Gershgorin).
                let p = &self.pattern;
                let lambda = (0..p.n)
                    .map(|i| {
                        let (s, e) = (p.row_ptr[i] as usize, p.row_ptr[i + 1] as usize);
                        self.stiffness[s..e].iter().map(|k| k.abs()).sum::<f64>() / self.lumped[i]
                    })
                    .fold(0.0, f64::max);
                let rate = lambda + self.largest_reaction_rate();
                self.stable_dt = 2.0 / rate;
                if dt > self.stable_dt {
                    Err(StepError::Unstable {
                        dt,
                        bound: self.stable_dt,
                        what:
                            "explicit scheme (Gershgorin bound of M_L⁻¹K plus the kinetics' rate)",
                    })
                } else {
                    Ok(())
                }
            }
            solver => {
                for (a, k) in self.system.iter_mut().zip(&self.stiffness) {
                    *a = dt * k;
                }
                if self.consistent.is_empty() {
                    for (i, &slot) in self.pattern.diag.iter().enumerate() {
                        self.system[slot as usize] += self.lumped[i];
                    }
                } else {
                    for (a, m) in self.system.iter_mut().zip(&self.consistent) {
                        *a += m;
                    }
                }
                match solver {
                    Solver::Cholesky(c) => c
                        .factorize(&self.pattern, &self.system)
                        .map_err(StepError::from),
                    Solver::Cg32(cg) if same_stiffness => {
                        cg.set_system(&self.pattern, &self.system);
                        Ok(())
                    }
                    Solver::Cg64(cg) if same_stiffness => {
                        cg.set_system(&self.pattern, &self.system);
                        Ok(())
                    }
                    Solver::Cg32(cg) => {
                        cg.set_operator(&self.pattern, &self.stiffness, &self.system);
                        Ok(())
                    }
                    Solver::Cg64(cg) => {
                        cg.set_operator(&self.pattern, &self.stiffness, &self.system);
                        Ok(())
                    }
                    Solver::Explicit => Ok(()),
                }
            }
        }
    }

    /// One step from t_n to t_n + Δt; `i_stim` is the nodal stimulus current at t_n. With
    /// adaptive steps, a step of [`Self::coming_multiplier`] Δt after which every step is Δt
    /// ([`Self::step_planned`] lets the steps grow).
    ///
    /// # Errors
    /// [`StepError::NonFinite`] when NaN/Inf appears (the state is then partially updated and
    /// must not be used); linear-solver errors.
    pub fn step(&mut self, state: &mut EpState, i_stim: &[f64]) -> Result<(), StepError> {
        let plan = StepPlan {
            start: 0,
            following_limit: 0,
        };
        self.step_planned(state, i_stim, plan)
    }

    /// The length of the coming step in multiples of Δt (1 without adaptive steps).
    pub fn coming_multiplier(&self) -> u32 {
        self.control.as_ref().map_or(1, StepControl::coming)
    }

    /// The length of the last step taken in multiples of Δt (1 without adaptive steps, and
    /// before the first step).
    pub fn last_multiplier(&self) -> u32 {
        self.control
            .as_ref()
            .map_or(1, |c| c.sizes().taken[0].max(1))
    }

    /// The adaptive controller, when steps are adaptive.
    pub fn step_control(&self) -> Option<&StepControl> {
        self.control.as_ref()
    }

    /// Restores the adaptive controller's sizes and kept potentials (after
    /// [`Self::restore_history`]).
    ///
    /// # Panics
    /// If the steps are not adaptive or a length differs from the mesh's (the caller checks).
    pub fn restore_step_control(&mut self, sizes: StepSizes, potentials: [&[f64]; 2]) {
        self.control
            .as_mut()
            .expect("adaptive steps")
            .restore(sizes, potentials);
    }

    /// One step as [`Self::step`]; with adaptive steps the coming step is the one chosen
    /// before, and `plan` (its start and where the step after it may end) bounds the choice of
    /// the step after it (module [`super::step_control`]).
    ///
    /// # Errors
    /// As [`Self::step`].
    pub fn step_planned(
        &mut self,
        state: &mut EpState,
        i_stim: &[f64],
        plan: StepPlan,
    ) -> Result<(), StepError> {
        let t0 = Instant::now();
        let variable = self.control.as_mut().map(|c| {
            c.choose_following(plan);
            c.coefficients()
        });
        let dt = self.params.dt * f64::from(self.coming_multiplier());
        self.react(state, i_stim, dt, variable);
        let finite = self.partials.iter().all(|p| p.0);
        let t1 = Instant::now();
        self.timings.reaction += t1 - t0;
        if !finite {
            let names = self.params.kinetics.variables();
            return Err(first_non_finite(&self.v_star, state, names));
        }
        if self.control.is_some() && self.implicit_dt() != self.system_dt {
            self.form_system(true)?;
        }
        let t2 = Instant::now();
        self.timings.assembly += t2 - t1;
        let v_finite = self.diffuse(state, dt)?;
        self.timings.solve += t2.elapsed();
        self.timings.steps += 1;
        if self.params.scheme.two_step().is_some() && !self.two_step.started {
            // The start is done and the history filled: from now on M + ⅔Δt K (SBDF2) or
            // M + ½Δt K (CNAB); adaptive steps form their operator when the coming step
            // needs it.
            self.two_step.started = true;
            if self.control.is_none() {
                let t3 = Instant::now();
                self.form_system(false)?;
                self.timings.assembly += t3.elapsed();
            }
        }
        let finite = v_finite.unwrap_or_else(|| {
            state
                .v
                .par_chunks(CHUNK)
                .all(|c| c.iter().all(|x| x.is_finite()))
        });
        if let Some(node) = (!finite)
            .then(|| state.v.iter().position(|x| !x.is_finite()))
            .flatten()
        {
            return Err(StepError::NonFinite {
                variable: "V",
                node,
                value: state.v[node],
            });
        }
        Ok(())
    }

    /// The reaction sweep of a step of length `dt` at the nodes into V* and the state
    /// variables; for CG in the same sweep the first iterate of the increment,
    /// x = 3dⁿ⁻¹ − 3dⁿ⁻² + dⁿ⁻³ (quadratic extrapolation of the last three increments
    /// dᵏ = Vᵏ⁺¹ − V*ᵏ), and ‖M_L V*‖² for the CG tolerance. Measured (mefsim bench, 114k
    /// nodes, first iterates of Vⁿ⁺¹): 5.2 CG iterations per step from Vⁿ, 2.9 from V* plus
    /// the linear extrapolation, 1.5 from V* + x; the solution still meets the CG
    /// tolerance, only the cost changes.
    fn react(
        &mut self,
        state: &mut EpState,
        i_stim: &[f64],
        dt: f64,
        variable: Option<super::step_control::VariableSbdf2>,
    ) {
        let two_step = self.params.scheme.two_step();
        let cg = matches!(self.solver, Solver::Cg32(_) | Solver::Cg64(_));
        let sweep = ReactionSweep {
            kinetics: &self.params.kinetics,
            tension: &self.params.tension,
            gates: self.params.gates,
            regional: self.regional.as_ref(),
            sac: self.sac.as_ref(),
            dt,
            cg,
            v: &state.v,
            stim: i_stim,
            history: [&self.increment, &self.increment_old, &self.increment_older],
            lumped: &self.lumped,
            two_step: two_step.map(|kind| TwoStepSweep {
                kind,
                stride: self.two_step.stride,
                started: self.two_step.started,
            }),
            variable,
        };
        let mut ionic: [&mut [f64]; MAX_STATE_VARIABLES] = Default::default();
        for (slot, y) in ionic.iter_mut().zip(state.ionic.iter_mut()) {
            *slot = y;
        }
        self.partials
            .resize(self.v_star.len().div_ceil(CHUNK), (true, 0.0));
        sweep.run(ReactionSlices {
            first: 0,
            guess: &mut self.guess,
            v_star: &mut self.v_star,
            ta: &mut state.ta,
            ionic,
            partials: &mut self.partials,
            history: &mut self.two_step.values,
            // W* + Vⁿ only where the CG right-hand side reads it: CNAB past its start.
            v_sum: if cg && self.two_step.started {
                &mut self.v_sum
            } else {
                &mut []
            },
        });
    }

    /// The diffusion of a step of length `dt` from V* into V; whether V is finite when the
    /// last pass checked it (CG), `None` otherwise.
    fn diffuse(&mut self, state: &mut EpState, dt: f64) -> Result<Option<bool>, StepError> {
        let implicit_dt = self.implicit_dt();
        let scale = self.partials.iter().map(|p| p.1).sum::<f64>().sqrt();
        // CNAB once started: the right-hand side −½Δt K (W* + Vⁿ) (CG), M W* − ½Δt K Vⁿ
        // (direct solve).
        let centred = self.params.scheme == TimeScheme::Cnab && self.two_step.started;
        let (pattern, v_star, guess) = (&self.pattern, &self.v_star, &mut self.guess);
        let rhs_base = if centred { &self.v_sum } else { v_star };
        let cg_info = match &mut self.solver {
            Solver::Explicit => {
                pattern.mul_vec(&self.stiffness, &state.v, &mut self.rhs);
                for i in 0..self.rhs.len() {
                    state.v[i] = v_star[i] - dt * self.rhs[i] / self.lumped[i];
                }
                None
            }
            Solver::Cholesky(chol) => {
                mass_times(
                    pattern,
                    &self.lumped,
                    &self.consistent,
                    v_star,
                    &mut self.rhs,
                );
                if centred {
                    pattern.mul_vec(&self.stiffness, &state.v, &mut self.v_sum);
                    for (b, kv) in self.rhs.iter_mut().zip(&self.v_sum) {
                        *b -= implicit_dt * kv;
                    }
                }
                state.v.copy_from_slice(&self.rhs);
                chol.solve_in_place(&mut state.v);
                None
            }
            Solver::Cg32(cg) => Some(cg.solve(pattern, implicit_dt, rhs_base, scale, guess)?),
            Solver::Cg64(cg) => Some(cg.solve(pattern, implicit_dt, rhs_base, scale, guess)?),
        };
        // The CG path checks V for NaN/Inf in its last pass; the others in the caller.
        let Some(info) = cg_info else {
            return Ok(None);
        };
        self.timings.cg_iterations += info.iterations as u64;
        // History: dⁿ ← x, the older ones shift, and the oldest buffer becomes the next
        // first iterate's storage.
        std::mem::swap(&mut self.increment_old, &mut self.increment_older);
        std::mem::swap(&mut self.increment, &mut self.increment_old);
        std::mem::swap(&mut self.increment, &mut self.guess);
        if let Some(control) = &mut self.control {
            let (old, older, weights) = control.pass();
            let (finite, miss) = state
                .v
                .par_chunks_mut(CHUNK)
                .zip(self.v_star.par_chunks(CHUNK))
                .zip(self.increment.par_chunks(CHUNK))
                .zip(old.par_chunks_mut(CHUNK).zip(older.par_chunks_mut(CHUNK)))
                .map(|(((v, vs), d), (o1, o2))| {
                    StepControl::finish_chunk(v, vs, d, [o1, o2], weights)
                })
                .reduce(|| (true, 0.0), |a, b| (a.0 & b.0, a.1.max(b.1)));
            control.taken(miss);
            return Ok(Some(finite));
        }
        Ok(Some(
            state
                .v
                .par_chunks_mut(CHUNK)
                .zip(self.v_star.par_chunks(CHUNK))
                .zip(self.increment.par_chunks(CHUNK))
                .map(|((v, vs), d)| {
                    let mut ok = true;
                    for ((v, vs), d) in v.iter_mut().zip(vs).zip(d) {
                        *v = vs + d;
                        ok &= v.is_finite();
                    }
                    ok
                })
                .reduce(|| true, |a, b| a & b),
        ))
    }
}

/// rhs = M v with the lumped mass (when `consistent` is empty) or the consistent one.
fn mass_times(
    pattern: &SparsityPattern,
    lumped: &[f64],
    consistent: &[f64],
    v: &[f64],
    rhs: &mut [f64],
) {
    if consistent.is_empty() {
        rhs.par_iter_mut()
            .zip(lumped.par_iter())
            .zip(v.par_iter())
            .with_min_len(4096)
            .for_each(|((b, m), x)| *b = m * x);
    } else {
        pattern.mul_vec(consistent, v, rhs);
    }
}

fn first_non_finite(v_star: &[f64], state: &EpState, names: &[StateVariable]) -> StepError {
    let ionic = names.iter().map(|n| n.name).zip(state.ionic.iter());
    let fields = std::iter::once(("V", v_star))
        .chain(ionic.map(|(n, y)| (n, &y[..])))
        .chain(std::iter::once(("Ta", &state.ta[..])));
    for (name, x) in fields {
        if let Some(node) = x.iter().position(|a| !a.is_finite()) {
            return StepError::NonFinite {
                variable: name,
                node,
                value: x[node],
            };
        }
    }
    StepError::NonFinite {
        variable: "V",
        node: 0,
        value: f64::NAN,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fem::QuadratureRule;
    use crate::mesh::unstructured_rectangle;
    use nalgebra::Matrix2;

    fn run(mesh: &Mesh, solver: LinearSolverKind, precision: OperatorPrecision) -> EpState {
        run_with(mesh, TimeScheme::SemiImplicit, solver, precision)
    }

    fn run_with(
        mesh: &Mesh,
        scheme: TimeScheme,
        solver: LinearSolverKind,
        precision: OperatorPrecision,
    ) -> EpState {
        let d = TensorField::constant(
            mesh,
            QuadratureRule::triangle(1),
            Matrix2::new(1.5, 0.2, 0.2, 0.8),
        );
        let params = MonodomainParams {
            scheme,
            solver,
            precision,
            cg: CgParams {
                rel_tol: 1e-8,
                ..CgParams::default()
            },
            ..MonodomainParams::with_dt(0.01)
        };
        let mut stepper = MonodomainStepper::new(mesh, &d, params).unwrap();
        let mut state = EpState::uniform(mesh.n_nodes(), 0.0, &[0.0], 0.0);
        for (i, p) in mesh.points.iter().enumerate() {
            if (p[0] - 10.0).hypot(p[1] - 10.0) < 3.0 {
                state.v[i] = 1.0;
            }
        }
        let stim = vec![0.0; mesh.n_nodes()];
        for _ in 0..600 {
            stepper.step(&mut state, &stim).unwrap();
        }
        state
    }

    /// The CG increment solve (operator in single or double precision) and the direct solve of
    /// the undivided system give the same wave: 600 steps of a target pattern, the front
    /// crossing the middle of the domain (V changes by O(1) across a few elements there).
    #[test]
    fn increment_cg_in_either_precision_follows_the_direct_solve() {
        let mesh = unstructured_rectangle(30.0, 20.0, 0.8).unwrap();
        let direct = run(&mesh, LinearSolverKind::Cholesky, OperatorPrecision::Double);
        let front = direct.v.iter().filter(|&&v| v > 0.1 && v < 0.9).count();
        assert!(
            front > 10,
            "the front must be inside the domain ({front} front nodes)"
        );
        for precision in [OperatorPrecision::Double, OperatorPrecision::Single] {
            let cg = run(&mesh, LinearSolverKind::Cg, precision);
            let err = (0..mesh.n_nodes())
                .map(|i| {
                    (cg.v[i] - direct.v[i])
                        .abs()
                        .max((cg.ionic[0][i] - direct.ionic[0][i]).abs())
                })
                .fold(0.0, f64::max);
            // CG stops at ‖r‖ ≤ 1e-8 ‖M_L V*‖ each step, and single precision perturbs the
            // operator by ≤ 6e-8 relative; over 600 steps, amplified in the steep front
            // (|∂V/∂t| ~ 1 there), that stays below 1e-5. A wrong sign or a missing term in the
            // increment form moves the front by a node spacing, i.e. O(1) differences.
            eprintln!("{precision:?}: max |ΔV|, |Δr| against the direct solve = {err:e}");
            assert!(err < 1e-5, "{precision:?}: max |ΔV|, |Δr| = {err:e}");
        }
    }

    /// The two second-order schemes take different right-hand sides in the CG increment form
    /// (−c K (W* + Vⁿ) for CNAB) and in the direct solve (M W* − c K Vⁿ): both give the same
    /// wave after 600 steps of the target pattern, to the same bound and for the same reason
    /// as [`increment_cg_in_either_precision_follows_the_direct_solve`]. A wrong or missing
    /// ½Δt K Vⁿ term changes the diffusion of every step by O(Δt) and the front by a node
    /// spacing.
    #[test]
    fn second_order_cg_and_direct_solves_give_the_same_wave() {
        let mesh = unstructured_rectangle(30.0, 20.0, 0.8).unwrap();
        for scheme in [TimeScheme::Sbdf2, TimeScheme::Cnab] {
            let direct = run_with(
                &mesh,
                scheme,
                LinearSolverKind::Cholesky,
                OperatorPrecision::Double,
            );
            let front = direct.v.iter().filter(|&&v| v > 0.1 && v < 0.9).count();
            assert!(front > 10, "{scheme:?}: {front} front nodes");
            let cg = run_with(
                &mesh,
                scheme,
                LinearSolverKind::Cg,
                OperatorPrecision::Double,
            );
            let err = (0..mesh.n_nodes())
                .map(|i| (cg.v[i] - direct.v[i]).abs())
                .fold(0.0, f64::max);
            eprintln!("{scheme:?}: max |ΔV| against the direct solve = {err:e}");
            assert!(err < 1e-5, "{scheme:?}: max |ΔV| = {err:e}");
        }
    }

    /// Goal: a diffusion tensor so large that the assembled operator overflows (here 1e300
    /// and infinity) is refused when the operator is built, naming the diffusion keys, instead
    /// of breaking CG down later; a large but representable one (1e6) is accepted.
    #[test]
    fn an_overflowing_operator_is_refused() {
        let mesh = unstructured_rectangle(10.0, 10.0, 2.0).unwrap();
        let params = MonodomainParams::with_dt(0.01);
        for scale in [1e300, f64::INFINITY] {
            let d = TensorField::constant(
                &mesh,
                QuadratureRule::triangle(1),
                Matrix2::identity() * scale,
            );
            match MonodomainStepper::new(&mesh, &d, params) {
                Err(e @ StepError::Operator { .. }) => {
                    assert!(e.to_string().contains("diffusion.d0"), "{e}")
                }
                other => panic!("{scale}: {:?}", other.map(|_| ())),
            }
        }
        let d = TensorField::constant(
            &mesh,
            QuadratureRule::triangle(1),
            Matrix2::identity() * 1e6,
        );
        assert!(MonodomainStepper::new(&mesh, &d, params).is_ok());
    }
}
