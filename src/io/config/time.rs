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
    /// `semi-implicit` (the paper's), `explicit` or `sbdf2` (second order).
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

impl TimeConfig {
    /// Δt and t_end > 0, at most 1e9 steps, t_end at least one and a whole number of steps
    /// (a shorter t_end would silently run one step); the explicit scheme
    /// with the lumped mass; SBDF2 with forward-Euler gates; and (electrophysiology) Δt below
    /// the stability bound of the explicit active-tension update, 2 / (10 ε0) (rate up to
    /// 10 ε0, forward Euler; 4/3 / (10 ε0) for SBDF2's extrapolation).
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
        let sbdf2 = self.scheme == TimeScheme::Sbdf2;
        if sbdf2
            && s.electro.model != IonicModelKind::AlievPanfilov
            && s.electro.gate_scheme == GateScheme::RushLarsen
        {
            return Err(invalid("electro.gate_scheme", format!(
                "time.scheme = \"sbdf2\" extrapolates every state variable of {} explicitly and cannot take Rush-Larsen gates (first order): set electro.gate_scheme = \"forward-euler\"", s.electro.model.name())));
        }
        if sbdf2 && s.coupling.mode == CouplingMode::FixedPoint {
            return Err(invalid("coupling.mode", "time.scheme = \"sbdf2\" takes the staggered coupling: the fixed point repeats each step from its start, which SBDF2's history of the previous step does not allow; set coupling.mode = \"staggered\", or time.scheme = \"semi-implicit\" (the paper's scheme) for the fixed point".into()));
        }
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
