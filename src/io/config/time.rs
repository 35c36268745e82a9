//! `[time]` (Δt, final time, diffusion scheme of paper §3) and `[solver]` (the linear solver
//! and mass matrix of the EP step).

use super::checks::{in_unit_interval, invalid, positive, whole_steps};
use super::{ConfigError, CouplingMode, ModelKind, Scenario};
use crate::physics::{GateScheme, IonicModelKind};
use crate::solvers::{LinearSolverKind, MassKind, OperatorPrecision, TimeScheme};
use serde::{Deserialize, Serialize};

/// `[time]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimeConfig {
    /// Time step Δt, > 0.
    pub dt: f64,
    /// Final time, > 0.
    pub t_end: f64,
    /// `semi-implicit` (the paper's), `explicit`, or the second-order `sbdf2` or `cnab`.
    pub scheme: TimeScheme,
    /// Adaptive steps for quiescent phases (SBDF2 with CG): whole multiples of `dt` chosen by
    /// the local error estimate.
    pub adaptive: bool,
    /// Adaptive: bound on the estimate τ³ max|V'''|/6 of a step longer than `dt`, > 0.
    pub adaptive_tolerance: f64,
    /// Adaptive: the longest step, a power-of-two multiple of `dt` (0: the longest the explicit
    /// reaction's stability bound allows).
    pub adaptive_max_dt: f64,
}

impl Default for TimeConfig {
    fn default() -> Self {
        Self {
            dt: 0.02,
            t_end: 150.0,
            scheme: TimeScheme::SemiImplicit,
            adaptive: false,
            adaptive_tolerance: ADAPTIVE_TOLERANCE,
            adaptive_max_dt: 0.0,
        }
    }
}

/// The default of `time.adaptive_tolerance` (docs/verification.md, section 2c).
pub const ADAPTIVE_TOLERANCE: f64 = 1e-6;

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

impl TimeConfig {
    /// The stepper's adaptive settings, `None` when the steps are fixed.
    pub fn adaptive_params(&self) -> Option<crate::solvers::step_control::AdaptiveParams> {
        self.adaptive
            .then(|| crate::solvers::step_control::AdaptiveParams {
                tolerance: self.adaptive_tolerance,
                max_multiplier: (self.adaptive_max_dt > 0.0)
                    .then(|| (self.adaptive_max_dt / self.dt).round() as u32),
            })
    }

    /// The adaptive keys: SBDF2 with CG; a positive tolerance; a longest step of 0 or a
    /// power-of-two multiple (≥ 2) of Δt.
    fn validate_adaptive(&self, s: &Scenario) -> Result<(), ConfigError> {
        if !self.adaptive {
            return Ok(());
        }
        if self.scheme != TimeScheme::Sbdf2 {
            return Err(invalid("time.adaptive", "time.adaptive = true needs time.scheme = \"sbdf2\": the error estimate and the variable-step coefficients are those of the second-order scheme".into()));
        }
        if s.solver.linear != LinearSolverKind::Cg {
            return Err(invalid("solver.linear", "time.adaptive = true needs solver.linear = \"cg\": every change of the step forms M + c K again, which CG takes in one pass and a direct solver would refactorise".into()));
        }
        positive(
            "time.adaptive_tolerance",
            self.adaptive_tolerance,
            "error estimate bound",
        )?;
        let m = self.adaptive_max_dt / self.dt;
        let power = m.round() >= 2.0 && (m.round() as u64).is_power_of_two();
        if self.adaptive_max_dt != 0.0 && !(whole_steps(self.adaptive_max_dt, self.dt) && power) {
            return Err(invalid("time.adaptive_max_dt", format!(
                "time.adaptive_max_dt = {:?} must be 0 (the stability bound) or 2, 4, 8, ... times time.dt = {:?}", self.adaptive_max_dt, self.dt)));
        }
        Ok(())
    }

    /// Δt and t_end > 0, at most 1e9 steps, t_end at least one and a whole number of steps
    /// (a shorter t_end would silently run one step); the explicit scheme
    /// with the lumped mass; SBDF2 and CNAB with forward-Euler gates; and (electrophysiology)
    /// Δt below the stability bound of the explicit active-tension update, 2 / (10 ε0) (rate
    /// up to 10 ε0, forward Euler; 4/3 / (10 ε0) for SBDF2's extrapolation, 1 / (10 ε0) for
    /// CNAB's Adams–Bashforth).
    ///
    /// # Errors
    /// The first invalid value.
    pub fn validate(&self, s: &Scenario) -> Result<(), ConfigError> {
        positive("time.dt", self.dt, "time step")?;
        positive("time.t_end", self.t_end, "final time")?;
        if self.t_end / self.dt > 1.0e9 {
            return Err(invalid(
                "time.dt",
                format!(
                    "time.t_end / time.dt = {:.2e} steps is more than 1e9",
                    self.t_end / self.dt
                ),
            ));
        }
        if (self.t_end / self.dt).round() < 1.0 {
            return Err(invalid(
                "time.t_end",
                format!(
                    "time.t_end = {:?} is shorter than one step of time.dt = {:?}",
                    self.t_end, self.dt
                ),
            ));
        }
        if !whole_steps(self.t_end, self.dt) {
            return Err(invalid(
                "time.t_end",
                format!(
                    "time.t_end = {} is not a whole number of steps of time.dt = {}",
                    self.t_end, self.dt
                ),
            ));
        }
        if self.scheme == TimeScheme::Explicit && s.solver.mass != MassKind::Lumped {
            return Err(invalid(
                "solver.mass",
                "the explicit scheme uses the lumped mass: set solver.mass = \"lumped\"".into(),
            ));
        }
        let two_step = self.scheme.two_step().is_some();
        let scheme = self.scheme.name();
        if two_step
            && s.electro.model != IonicModelKind::AlievPanfilov
            && s.electro.gate_scheme == GateScheme::RushLarsen
        {
            return Err(invalid("electro.gate_scheme", format!(
                "time.scheme = \"{scheme}\" extrapolates every state variable of {} explicitly and cannot take Rush-Larsen gates (first order): set electro.gate_scheme = \"forward-euler\"", s.electro.model.name())));
        }
        if two_step && s.coupling.mode == CouplingMode::FixedPoint {
            return Err(invalid("coupling.mode", format!("time.scheme = \"{scheme}\" takes the staggered coupling: the fixed point repeats each step from its start, which the two-step history of the previous step does not allow; set coupling.mode = \"staggered\", or time.scheme = \"semi-implicit\" (the paper's scheme) for the fixed point")));
        }
        self.validate_adaptive(s)?;
        let (factor, name) = self.scheme.explicit_stability();
        let ta_bound = factor / (10.0 * s.electro.epsilon0);
        if s.scenario.model == ModelKind::Electrophysiology && self.dt >= ta_bound {
            return Err(invalid("time.dt", format!(
                "time.dt = {} exceeds the stability bound {ta_bound:.4e} of the explicit active-tension update ({name} / (10 electro.epsilon0))", self.dt)));
        }
        Ok(())
    }
}

impl SolverConfig {
    /// The CG tolerance in (0, 1) and at least one iteration.
    ///
    /// # Errors
    /// The first invalid value.
    pub fn validate(&self) -> Result<(), ConfigError> {
        in_unit_interval("solver.cg_rel_tol", self.cg_rel_tol)?;
        if self.cg_max_iter == 0 {
            return Err(invalid(
                "solver.cg_max_iter",
                "solver.cg_max_iter must be >= 1".into(),
            ));
        }
        Ok(())
    }
}
