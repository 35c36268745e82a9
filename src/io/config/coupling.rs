//! `[coupling]`: how the excitable medium and the mechanics exchange Tₐ and σ (strategy,
//! fixed-point tolerance, update interval, the tensor between updates, ellipticity policy).

use super::checks::{in_unit_interval, invalid, whole_steps};
use super::{ConfigError, Scenario};
pub use crate::coupling::EllipticityPolicy;
use serde::{Deserialize, Serialize};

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

/// The diffusion tensor the EP steps with between two staggered mechanics updates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DiffusionBetweenUpdates {
    /// The last update's D (the paper's loop at its interval; first order in the interval).
    Last,
    /// Dᵏ + ½(Dᵏ − D^{k−1}): the last two updates' D extrapolated to the middle of the coming
    /// interval (second order in the interval where D is smooth in time).
    Extrapolated,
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
    /// Staggered: the D the EP steps with between updates.
    pub diffusion_between_updates: DiffusionBetweenUpdates,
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
            diffusion_between_updates: DiffusionBetweenUpdates::Last,
            ellipticity: EllipticityPolicy::Stop,
        }
    }
}

impl CouplingConfig {
    /// The update interval > 0, at least one and a whole number of steps, the fixed-point
    /// tolerance in (0, 1) and 1..=100 iterations; no `mechanics.active_tension` (Tₐ comes
    /// from the EP); `mechanics.mesh_h` only with the generator.
    ///
    /// # Errors
    /// The first invalid value.
    pub fn validate(&self, s: &Scenario) -> Result<(), ConfigError> {
        let dt = s.time.dt;
        if !(self.mechanics_every > 0.0
            && self.mechanics_every.is_finite()
            && (self.mechanics_every / dt).round() >= 1.0
            && whole_steps(self.mechanics_every, dt))
        {
            return Err(invalid(
                "coupling.mechanics_every",
                format!(
                    "coupling.mechanics_every = {:?} must be > 0, at least one step and a whole number of steps of time.dt = {dt:?}",
                    self.mechanics_every
                ),
            ));
        }
        if self.mode == CouplingMode::FixedPoint
            && self.diffusion_between_updates == DiffusionBetweenUpdates::Extrapolated
        {
            return Err(invalid(
                "coupling.diffusion_between_updates",
                "coupling.diffusion_between_updates = \"extrapolated\" needs coupling.mode = \"staggered\": the fixed point solves the mechanics at every step, with no interval to extrapolate over".into(),
            ));
        }
        in_unit_interval("coupling.fixed_point_tol", self.fixed_point_tol)?;
        if !(1..=100).contains(&self.fixed_point_max_iter) {
            return Err(invalid(
                "coupling.fixed_point_max_iter",
                format!(
                    "coupling.fixed_point_max_iter = {} must lie in 1..=100",
                    self.fixed_point_max_iter
                ),
            ));
        }
        if s.mechanics.active_tension != 0.0 {
            return Err(invalid(
                "mechanics.active_tension",
                format!("mechanics.active_tension = {} is the uniform Ta of a model = \"mechanics\" run; a coupled run takes Ta from the excitable medium (electro.ta_init at t = 0, then eq. 2.2): remove it", s.mechanics.active_tension),
            ));
        }
        if s.mechanics.mesh_h.is_some() && s.mesh.file.is_some() {
            return Err(invalid(
                "mechanics.mesh_h",
                "mechanics.mesh_h builds a coarser rectangle mesh; with mesh.file the mechanics uses the file's mesh: remove mechanics.mesh_h".into(),
            ));
        }
        Ok(())
    }
}
