//! The time loop: steps the simulation to a final step while the observers watch, writes the
//! checkpoints, and ends at the first failure (after a failure checkpoint of the last
//! converged state when the failed step can be undone).

use super::checkpoint::{display_time, Checkpointer};
use super::error::SimError;
use super::observer::{Observers, RunEnd};
use super::simulation::{Simulation, StepOutcome};
use super::summary::Summary;

impl Simulation {
    /// Runs to step `final_step` with `observers` watching and, if given, `checkpoints`
    /// written, or until an observer says the run is complete
    /// ([`super::observer::Observer::completes_run`]). The observers must have been started
    /// ([`Observers::start`]) or resumed.
    pub fn run_to_step(
        &mut self,
        final_step: u64,
        observers: &mut Observers,
        mut checkpoints: Option<&mut Checkpointer>,
    ) -> RunEnd {
        self.keep_rollback(checkpoints.as_ref().is_some_and(|c| c.is_enabled()));
        while self.step_count() < final_step {
            observers.before_step(self);
            let horizon = self.horizon(final_step, observers, checkpoints.as_deref());
            let outcome = self.step_within(horizon);
            if let Err(e) = observers.after_attempt(self) {
                return RunEnd::Failed(e);
            }
            match outcome {
                Ok(StepOutcome::Completed) => {}
                Ok(StepOutcome::PropagationFault(loss)) => return RunEnd::PropagationFault(loss),
                Err(e) => {
                    if let (true, Some(c)) = (self.rolled_back(), checkpoints.as_deref_mut()) {
                        if let Err(w) = c.write(self, observers, true) {
                            return RunEnd::Failed(w);
                        }
                    }
                    return RunEnd::Failed(e);
                }
            }
            let last = self.step_count() == final_step || observers.completes_run(self);
            if let Err(e) = observers.after_step(self, last) {
                return RunEnd::Failed(e);
            }
            if let Some(c) = checkpoints.as_deref_mut() {
                let stop = c.stop_requested() && !last;
                if c.is_due(self.step_count(), last) || stop {
                    if let Err(e) = c.write(self, observers, false) {
                        return RunEnd::Failed(e);
                    }
                }
                if stop {
                    return RunEnd::Failed(SimError::Interrupted {
                        t: display_time(self.step_count(), self.dt()),
                        checkpoint: c.last_written().map(|p| p.to_path_buf()),
                    });
                }
            }
            if last {
                break;
            }
        }
        RunEnd::Completed
    }

    /// Where an adaptive step after the coming one may end at the latest: the next step an
    /// observer or a checkpoint needs, or the final step (a step after the final one stays
    /// one Δt).
    fn horizon(
        &self,
        final_step: u64,
        observers: &Observers,
        checkpoints: Option<&Checkpointer>,
    ) -> u64 {
        if self.stepper().step_control().is_none() {
            return 0;
        }
        let following = self.step_count() + u64::from(self.stepper().coming_multiplier());
        if following >= final_step {
            return following + 1;
        }
        let checkpoint = checkpoints.map_or(u64::MAX, |c| c.next_due_after(following));
        final_step
            .min(observers.next_event_after(following))
            .min(checkpoint)
    }

    /// Starts `observers` and runs to `t_end` without checkpoints: the loop of a program
    /// that uses the library.
    pub fn run_until(&mut self, t_end: f64, observers: &mut Observers) -> RunEnd {
        if let Err(e) = observers.start(self) {
            return RunEnd::Failed(e);
        }
        let final_step = self.steps_to(t_end);
        self.run_to_step(final_step, observers, None)
    }

    /// The simulation's sections of summary.json: `mesh`, `time` and (coupled) `coupling`.
    pub fn summarize(&self, summary: &mut Summary) {
        let p = self.stepper().params();
        let timings = self.stepper().timings();
        summary.insert(
            "mesh",
            MeshSummary {
                source: self.mesh_source().to_string(),
                quality: self.mesh().quality(),
            },
        );
        summary.insert(
            "time",
            TimeSummary {
                dt: p.dt,
                t_end: self.time(),
                steps: self.step_count(),
                scheme: p.scheme,
                linear_solver: p.solver,
                mass: p.mass,
                cg_iterations_per_step: timings.cg_iterations as f64
                    / (timings.steps.max(1)) as f64,
                adaptive: self.stepper().step_control().map(|c| {
                    let s = c.sizes();
                    AdaptiveSummary {
                        tolerance: c.params().tolerance,
                        max_dt: f64::from(c.longest_allowed()) * p.dt,
                        steps_taken: timings.steps,
                        long_steps: s.long_steps,
                        longest_dt: f64::from(s.longest) * p.dt,
                    }
                }),
            },
        );
        if let Some(c) = self.coupling() {
            summary.insert("coupling", c.mechanics.summary.with_timings());
        }
    }
}

/// `summary.json`, mesh entry.
#[derive(Debug, Clone, serde::Serialize)]
pub struct MeshSummary {
    /// Generator or file.
    pub source: String,
    /// Quality figures.
    #[serde(flatten)]
    pub quality: crate::mesh::MeshQuality,
}

/// `summary.json`, time entry.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TimeSummary {
    /// Δt.
    pub dt: f64,
    /// Final time reached.
    pub t_end: f64,
    /// Steps of Δt to `t_end` (with adaptive steps the steps taken are
    /// `adaptive.steps_taken`).
    pub steps: u64,
    /// Diffusion scheme.
    pub scheme: crate::solvers::TimeScheme,
    /// Linear solver.
    pub linear_solver: crate::solvers::LinearSolverKind,
    /// Mass matrix.
    pub mass: crate::solvers::MassKind,
    /// Mean CG iterations per step taken (0 for Cholesky).
    pub cg_iterations_per_step: f64,
    /// Adaptive steps (absent when every step is Δt).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub adaptive: Option<AdaptiveSummary>,
}

/// `summary.json`, `time.adaptive`: the steps of an adaptive run (`time.steps` counts Δt).
#[derive(Debug, Clone, serde::Serialize)]
pub struct AdaptiveSummary {
    /// Bound on the error estimate τ³ max|V'''|/6 of a step longer than Δt.
    pub tolerance: f64,
    /// The longest step allowed at the end (the stability bound and `time.adaptive_max_dt`).
    pub max_dt: f64,
    /// Steps taken.
    pub steps_taken: u64,
    /// Of these, steps longer than Δt.
    pub long_steps: u64,
    /// The longest step taken.
    pub longest_dt: f64,
}

/// `summary.json`, wall-clock split (seconds; varies between runs).
#[derive(Debug, Clone, serde::Serialize, Default)]
pub struct TimingSummary {
    /// Mesh, assembly, factorisation.
    pub setup: f64,
    /// Reaction updates.
    pub reaction: f64,
    /// Linear solves.
    pub solve: f64,
    /// Observers: outputs, analysis, checkpoints.
    pub output: f64,
}
