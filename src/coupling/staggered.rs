//! The staggered (multirate) strategy: every `every_steps` steps the mechanics is updated at
//! the end of the step (potential → tension, Newton solve, stress → diffusion), and in between
//! the EP steps with [`super::CoupledMechanics::ep_field`]: the last update's tensor, whose
//! error against the paper's per-step fixed point is first order in the update interval, or
//! its midpoint extrapolation, second order (docs/coupling.md).

use super::{CoupledMechanics, CouplingError, CouplingStrategy, CouplingUpdate, EpStep};

/// A mechanics update every `every_steps` EP steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Staggered {
    /// EP steps between mechanics updates (≥ 1).
    pub every_steps: u64,
}

impl Staggered {
    /// Updates every `every_steps` steps (at least every step).
    pub fn new(every_steps: u64) -> Self {
        Self {
            every_steps: every_steps.max(1),
        }
    }
}

impl CouplingStrategy for Staggered {
    fn name(&self) -> &'static str {
        "staggered"
    }

    fn advance(
        &mut self,
        ep: &mut EpStep<'_>,
        mechanics: &mut CoupledMechanics,
        step_after: u64,
        t_next: f64,
    ) -> Result<Option<CouplingUpdate>, CouplingError> {
        ep.stepper
            .step_planned(ep.state, ep.stimulus, ep.plan)
            .map_err(|e| e.at(ep.t, ep.mesh))?;
        ep.ep_done = true;
        if !step_after.is_multiple_of(self.every_steps) {
            return Ok(None);
        }
        let newton_before = mechanics.summary.newton_iterations;
        let record = mechanics.update(ep.mesh, &ep.state.ta, t_next)?;
        Ok(Some(CouplingUpdate::Staggered {
            t: t_next,
            newton_iterations: mechanics.summary.newton_iterations - newton_before,
            record,
        }))
    }

    fn reassembles_after_update(&self) -> bool {
        true
    }

    fn may_fail_after_ep_step(&self, step_after: u64) -> bool {
        step_after.is_multiple_of(self.every_steps)
    }

    fn next_update_after(&self, step: u64) -> u64 {
        (step / self.every_steps + 1) * self.every_steps
    }
}
