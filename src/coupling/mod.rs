//! The electrophysiology ↔ mechanics coupling: the mechanics on its own mesh, the named
//! transfers of the paper's time loop (§3), the coupling strategies and the ellipticity policy.
//!
//! * [`CoupledMechanics`] ([`mechanics`], [`transfers`]): the mechanics solver and state on its
//!   mesh (Taylor–Hood or mixed-primal, possibly coarser than the EP mesh, as in Chaste), the
//!   diffusion law d(σ) (eq. 2.5), the reference diffusion tensor at every EP quadrature point
//!   and the displacement at the EP nodes, with the transfers
//!   **potential → tension** (Tₐ of eq. 2.2 interpolated at the mechanics vertices) and
//!   **stress → diffusion** (D = J F⁻¹ d(σ) F⁻ᵀ at every EP quadrature point, and where d is
//!   least elliptic); with `[sac]`, **stretch → current** (the fibre stretch at the EP nodes for
//!   the stretch-activated current of [`crate::physics::sac`]).
//! * [`CouplingStrategy`]: how one time step interleaves the EP step with the mechanics:
//!   [`Staggered`] (a mechanics update every N steps, multirate) or [`FixedPoint`] (the
//!   paper's per-step iteration until D settles).
//! * [`Coupling`]: the mechanics, the chosen strategy and the [`EllipticityPolicy`], applied in
//!   [`Coupling::advance`] and nowhere else.

pub mod fixed_point;
pub mod mechanics;
pub mod staggered;
pub mod transfers;

pub use fixed_point::FixedPoint;
pub use mechanics::{CoupledMechanics, MechanicsSnapshot, MidpointExtrapolation};
pub use staggered::Staggered;
pub use transfers::{ElementTensors, RegionalLaws};

use crate::mesh::Mesh;
use crate::solvers::mechanics::MechanicsError;
use crate::solvers::{EpState, MonodomainStepper, StepFailure};
use serde::{Deserialize, Serialize};

/// Where d(σ) is least elliptic, at one update.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EllipticityRecord {
    /// Smallest eigenvalue of d over all EP quadrature points.
    pub min_eigenvalue: f64,
    /// The other eigenvalue there.
    pub max_eigenvalue: f64,
    /// EP triangle.
    pub element: usize,
    /// Reference position of the point.
    pub position: [f64; 2],
    /// Cauchy stress there [σ11, σ22, σ12].
    pub stress: [f64; 3],
}

impl EllipticityRecord {
    /// Whether d is positive definite at every point (false for NaN).
    pub fn is_elliptic(&self) -> bool {
        self.min_eigenvalue > 0.0
    }
}

/// What to do when d(σ) is not positive definite at some EP quadrature point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EllipticityPolicy {
    /// Stop with an error naming time, element, position, σ and the eigenvalues.
    Stop,
    /// Stop the simulation but finish the run as a "propagation-fault" result, with
    /// not-reached probes reported as not activated: for parameter sweeps.
    PropagationFault,
}

/// A loss of ellipticity: when, where, and the law that lost it.
#[derive(Debug, Clone, PartialEq)]
pub struct EllipticityLoss {
    /// Time of the update.
    pub t: f64,
    /// The least elliptic point.
    pub record: EllipticityRecord,
    /// The law in words ([`crate::physics::DiffusionLaw::describe`]).
    pub law: String,
}

impl std::fmt::Display for EllipticityLoss {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let r = &self.record;
        write!(
            f,
            "loss of ellipticity at t = {}: {} has eigenvalues ({:.4e}, {:.4e}) at EP element {} (reference position ({:.3}, {:.3})), where σ = [σ11, σ22, σ12] = [{:.4}, {:.4}, {:.4}]",
            self.t, self.law, r.min_eigenvalue, r.max_eigenvalue, r.element, r.position[0],
            r.position[1], r.stress[0], r.stress[1], r.stress[2]
        )
    }
}

impl std::error::Error for EllipticityLoss {}

/// Failure of the coupling: of a transfer, the mechanics, the EP step inside a coupled step,
/// or the fixed point.
#[derive(Debug, thiserror::Error)]
pub enum CouplingError {
    /// A point of the EP mesh lies outside the mechanics mesh.
    #[error("EP point ({x:.4}, {y:.4}) lies outside the mechanics mesh: the two meshes must cover the same body", x = point[0], y = point[1])]
    Outside {
        /// The point.
        point: [f64; 2],
    },
    /// J ≤ 0 in the mechanics state at an EP point.
    #[error("the mechanics state is inverted at EP element {element} (J = {j:.3e})")]
    Inverted {
        /// EP triangle.
        element: usize,
        /// J there.
        j: f64,
    },
    /// J ≤ 0 at an EP point after the mechanics update at time `t`.
    #[error("the mechanics state is inverted at t = {t}: J = {j:.3e} in EP element {element} (reference centroid ({:.3}, {:.3})); the load (or the active stress) is more than the mesh and the material law can carry: reduce the loading or refine the mechanics mesh", centroid[0], centroid[1])]
    InvertedAt {
        /// Time of the update.
        t: f64,
        /// EP triangle.
        element: usize,
        /// J there.
        j: f64,
        /// Its reference centroid.
        centroid: [f64; 2],
    },
    /// The mechanics solve failed.
    #[error(transparent)]
    Mechanics(#[from] MechanicsError),
    /// The mechanics update at time `t` failed (its solve may have cut the increment from
    /// `from` to `t`: the error's own time is that of the failing sub-increment).
    #[error("the mechanics update at t = {t} (from t = {from}) failed: {source}")]
    Update {
        /// Time of the update.
        t: f64,
        /// Time of the previous update.
        from: f64,
        /// The solve's failure.
        source: MechanicsError,
    },
    /// The load ramp at t = 0 failed.
    #[error("the mechanics load ramp at t = 0 (mechanics.load_steps = {load_steps}, electro.ta_init = {initial_tension}) failed: {source}; more mechanics.load_steps or a smaller load or electro.ta_init may help")]
    Ramp {
        /// Increments of the ramp.
        load_steps: usize,
        /// Uniform Tₐ of the ramp.
        initial_tension: f64,
        /// The solve's failure.
        source: MechanicsError,
    },
    /// The EP step inside a coupled step failed.
    #[error(transparent)]
    Step(#[from] StepFailure),
    /// The fixed point did not settle.
    #[error("coupled fixed point did not reach coupling.fixed_point_tol = {tol} at t = {t} in {max_iter} iterations; relative changes of D: {}", increments.iter().map(|v| format!("{v:.2e}")).collect::<Vec<_>>().join(", "))]
    FixedPointNotConverged {
        /// Time at the end of the step.
        t: f64,
        /// The tolerance.
        tol: f64,
        /// Iterations done.
        max_iter: usize,
        /// max ‖ΔD‖_F / ‖D‖_F of each iteration.
        increments: Vec<f64>,
    },
    /// d(σ) lost positive definiteness under [`EllipticityPolicy::Stop`].
    #[error(transparent)]
    Ellipticity(#[from] Box<EllipticityLoss>),
}

/// `summary.json`, `coupling` entry.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CouplingSummary {
    /// `staggered` or `fixed-point`.
    pub strategy: String,
    /// Time between mechanics updates.
    pub mechanics_every: f64,
    /// Mechanics mesh vertices.
    pub mechanics_vertices: usize,
    /// Mechanics dofs.
    pub mechanics_dofs: usize,
    /// Mechanics solves done (the t = 0 ramp counts as one).
    pub mechanics_updates: usize,
    /// Newton iterations over all solves.
    pub newton_iterations: usize,
    /// Newton iterations of the initial load ramp.
    pub initial_newton_iterations: usize,
    /// Least elliptic point of d(σ) at t = 0.
    pub initial_ellipticity: EllipticityRecord,
    /// Least elliptic point over the run.
    pub min_ellipticity: EllipticityRecord,
    /// Seconds in mechanics solves.
    pub mechanics_seconds: f64,
    /// Seconds in the transfers and the reassembly of the diffusion operator.
    pub transfer_seconds: f64,
    /// What the mechanics solves spent their time on (the ramp included).
    #[serde(default)]
    pub newton_work: NewtonWork,
    /// The cost per update, from the totals (filled when the summary is written).
    #[serde(default)]
    pub timings: CouplingTimings,
    /// Fixed-point mode: iterations over all steps.
    pub fixed_point_iterations: usize,
    /// Fixed-point mode: most iterations in one step.
    pub fixed_point_max_iterations: usize,
    /// Fixed-point mode: largest final increment (max ‖ΔD‖_F/‖D‖_F) of any step.
    pub fixed_point_max_final_increment: f64,
    /// Staggered with the midpoint extrapolation of D: the EP quadrature points, summed over
    /// the updates, where the extrapolation was limited to the last update's tensor (absent
    /// without the extrapolation).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub extrapolation_limited_points: Option<usize>,
}

/// `summary.json`, `coupling.newton_work`: the parts of the mechanics solves' cost, summed
/// over the Newton iterations of the converged solves (the load ramp included). A solve that
/// fails and is retried with a halved increment counts in `mechanics_seconds` only, so the
/// parts may add up to less than it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct NewtonWork {
    /// Seconds assembling residuals and Jacobians (line-search trials included).
    pub assembly_seconds: f64,
    /// Seconds in numeric factorisations.
    pub factorization_seconds: f64,
    /// Seconds in triangular solves and refinement.
    pub linear_solve_seconds: f64,
    /// Numeric factorisations.
    pub factorizations: usize,
    /// Newton systems solved with a kept factorisation (`mechanics.reuse_factorization`,
    /// mixed-primal).
    pub reused_factorizations: usize,
    /// Refinement steps (a triangular solve and a product each), those of a kept
    /// factorisation that was then given up included.
    pub refinement_steps: usize,
}

impl NewtonWork {
    /// Adds the work of the Newton solves `infos`.
    pub fn add(&mut self, infos: &[crate::solvers::newton::NewtonInfo]) {
        for i in infos {
            self.assembly_seconds += i.assembly_seconds;
            self.factorization_seconds += i.factor_seconds;
            self.linear_solve_seconds += i.solve_seconds;
            self.factorizations += i.factor_seconds_each.len();
            self.reused_factorizations += i.reused_factorizations;
            self.refinement_steps += i.refinement_steps;
        }
    }
}

/// `summary.json`, `coupling.timings`: the cost of a mechanics update on average, in
/// wall-clock seconds (which vary between runs by nature) and Newton iterations.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct CouplingTimings {
    /// `mechanics_seconds / mechanics_updates` (the initial load ramp counted as one update).
    pub mechanics_seconds_per_update: f64,
    /// `transfer_seconds / mechanics_updates`: stress → diffusion, displacement transfer and
    /// the EP operator's reassembly.
    pub transfer_seconds_per_update: f64,
    /// `newton_iterations / mechanics_updates`.
    pub newton_iterations_per_update: f64,
}

impl CouplingSummary {
    /// The summary with [`Self::timings`] filled from its totals.
    pub fn with_timings(&self) -> Self {
        let updates = self.mechanics_updates.max(1) as f64;
        Self {
            timings: CouplingTimings {
                mechanics_seconds_per_update: self.mechanics_seconds / updates,
                transfer_seconds_per_update: self.transfer_seconds / updates,
                newton_iterations_per_update: self.newton_iterations as f64 / updates,
            },
            ..self.clone()
        }
    }
}

/// What one coupled step did to the mechanics (a row of coupling.csv).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CouplingUpdate {
    /// A staggered mechanics update at time `t`.
    Staggered {
        /// Time of the update.
        t: f64,
        /// Newton iterations of the update.
        newton_iterations: usize,
        /// The least elliptic point after it.
        record: EllipticityRecord,
    },
    /// A converged fixed-point step ending at time `t`.
    FixedPoint {
        /// Time at the end of the step.
        t: f64,
        /// Iterations (EP step + mechanics solve each).
        iterations: usize,
        /// max ‖D^{k+1} − D^k‖_F / ‖D^k‖_F at the last iteration.
        increment: f64,
        /// The least elliptic point after the last iteration.
        record: EllipticityRecord,
    },
}

impl CouplingUpdate {
    /// The least elliptic point after the update.
    pub fn record(&self) -> &EllipticityRecord {
        match self {
            Self::Staggered { record, .. } | Self::FixedPoint { record, .. } => record,
        }
    }

    /// The time of the update.
    pub fn time(&self) -> f64 {
        match *self {
            Self::Staggered { t, .. } | Self::FixedPoint { t, .. } => t,
        }
    }
}

/// The EP side of one coupled time step: the stepper, the mesh, the state and the stimulus
/// current of the step.
pub struct EpStep<'a> {
    /// The monodomain stepper (its diffusion operator follows D).
    pub stepper: &'a mut MonodomainStepper,
    /// The EP mesh.
    pub mesh: &'a Mesh,
    /// The nodal state, advanced in place.
    pub state: &'a mut EpState,
    /// Stimulus current of the step.
    pub stimulus: &'a [f64],
    /// Time at the start of the step.
    pub t: f64,
    /// Adaptive steps: the bounds on the step after this one.
    pub plan: crate::solvers::step_control::StepPlan,
    /// Set once the EP step of this time step has completed.
    pub ep_done: bool,
    /// Set when the mechanics failed after a completed EP step.
    pub mechanics_failed: bool,
}

/// How a time step interleaves the EP step and the mechanics. A strategy is chosen once and
/// stepped; [`Coupling::advance`] applies the ellipticity policy to what it returns.
pub trait CouplingStrategy: Send {
    /// `staggered` or `fixed-point` (summary.json).
    fn name(&self) -> &'static str;

    /// Advances the EP state by one step ending at `step_after` (time `t_next`) together with
    /// the mechanics, and says what it did to the mechanics. Sets `ep.ep_done` once the EP step
    /// is complete (a failure after it fails the mechanics, not the EP step).
    ///
    /// # Errors
    /// The EP step, the mechanics or the transfers.
    fn advance(
        &mut self,
        ep: &mut EpStep<'_>,
        mechanics: &mut CoupledMechanics,
        step_after: u64,
        t_next: f64,
    ) -> Result<Option<CouplingUpdate>, CouplingError>;

    /// Whether the EP operator must be reassembled with the new D once the update is accepted
    /// (the fixed point reassembles inside its iteration).
    fn reassembles_after_update(&self) -> bool;

    /// Whether the step ending at `step_after` can complete its EP step and then fail in the
    /// mechanics, so that a failure checkpoint of the last converged state needs the state
    /// from before the step.
    fn may_fail_after_ep_step(&self, step_after: u64) -> bool;

    /// The first step after `step` that ends with a mechanics update (an adaptive step does
    /// not pass over it).
    fn next_update_after(&self, step: u64) -> u64 {
        step + 1
    }
}

/// The mechanics, the strategy that steps it with the EP, and the ellipticity policy.
pub struct Coupling {
    /// The mechanics on its mesh, with the transfers.
    pub mechanics: CoupledMechanics,
    strategy: Box<dyn CouplingStrategy>,
    policy: EllipticityPolicy,
}

impl std::fmt::Debug for Coupling {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Coupling")
            .field("strategy", &self.strategy.name())
            .field("policy", &self.policy)
            .finish()
    }
}

/// The end of a coupled step.
#[derive(Debug, Clone, PartialEq)]
pub enum CoupledStep {
    /// The step completed (with or without a mechanics update).
    Completed,
    /// d(σ) lost ellipticity and the policy ends the run as a propagation fault.
    PropagationFault(Box<EllipticityLoss>),
}

impl Coupling {
    /// Couples `mechanics` with `strategy` under `policy`.
    pub fn new(
        mechanics: CoupledMechanics,
        strategy: Box<dyn CouplingStrategy>,
        policy: EllipticityPolicy,
    ) -> Self {
        Self {
            mechanics,
            strategy,
            policy,
        }
    }

    /// The strategy's name.
    pub fn strategy_name(&self) -> &'static str {
        self.strategy.name()
    }

    /// Whether the step ending at `step_after` can complete its EP step and then fail in the
    /// mechanics ([`CouplingStrategy::may_fail_after_ep_step`]).
    pub fn may_fail_after_ep_step(&self, step_after: u64) -> bool {
        self.strategy.may_fail_after_ep_step(step_after)
    }

    /// The first step after `step` that ends with a mechanics update
    /// ([`CouplingStrategy::next_update_after`]).
    pub fn next_update_after(&self, step: u64) -> u64 {
        self.strategy.next_update_after(step)
    }

    /// One coupled step: the strategy's EP step and mechanics, then the ellipticity policy on
    /// the update, then (if the update is accepted) the EP operator with the new D. `update`
    /// receives what the step did to the mechanics, also when the step then fails.
    ///
    /// # Errors
    /// The strategy's failures, [`CouplingError::Ellipticity`] under
    /// [`EllipticityPolicy::Stop`], a failed reassembly.
    pub fn advance(
        &mut self,
        ep: &mut EpStep<'_>,
        step_after: u64,
        t_next: f64,
        update: &mut Option<CouplingUpdate>,
    ) -> Result<CoupledStep, CouplingError> {
        *update = self
            .strategy
            .advance(ep, &mut self.mechanics, step_after, t_next)
            .inspect_err(|_| ep.mechanics_failed = ep.ep_done)?;
        let Some(u) = update.as_ref() else {
            return Ok(CoupledStep::Completed);
        };
        if !u.record().is_elliptic() {
            let loss = Box::new(EllipticityLoss {
                t: t_next,
                record: *u.record(),
                law: self.mechanics.law.describe(),
            });
            return match self.policy {
                EllipticityPolicy::Stop => Err(CouplingError::Ellipticity(loss)),
                EllipticityPolicy::PropagationFault => Ok(CoupledStep::PropagationFault(loss)),
            };
        }
        if self.strategy.reassembles_after_update() {
            let start = std::time::Instant::now();
            ep.stepper
                .set_diffusion(ep.mesh, self.mechanics.ep_field())
                .map_err(|e| e.at(t_next, ep.mesh))?;
            self.mechanics
                .apply_stretch(ep.stepper)
                .map_err(|e| e.at(t_next, ep.mesh))?;
            self.mechanics.summary.transfer_seconds += start.elapsed().as_secs_f64();
        }
        Ok(CoupledStep::Completed)
    }
}
