//! What watches a run: the [`Observer`] trait, the [`Observers`] that the time loop calls in
//! the order they were added, the output [`Cadence`], and how a run ended ([`RunEnd`]).
//!
//! An observer has its own cadence, its own section of a checkpoint ([`Observer::save`] /
//! [`Observer::resume`]) and its own contribution to summary.json ([`Observer::finish`]), so
//! that adding an output is one new observer. Observers watch: they read the simulation and
//! never change it.

use super::error::{ResumeError, SimError};
use super::summary::Summary;
use crate::coupling::EllipticityLoss;
use crate::io::checkpoint::{Decoder, Encoder};
use std::time::Instant;

/// How a run ended.
#[derive(Debug)]
pub enum RunEnd {
    /// Every step was taken.
    Completed,
    /// A loss of ellipticity ended the run as a propagation fault (a result, not an error).
    PropagationFault(Box<EllipticityLoss>),
    /// A step or an observer failed.
    Failed(SimError),
}

impl RunEnd {
    /// `completed`, `propagation-fault`, `interrupted` (stopped on request, resumable) or
    /// `failed` (summary.json `status`).
    pub fn status(&self) -> &'static str {
        match self {
            Self::Completed => "completed",
            Self::PropagationFault(_) => "propagation-fault",
            Self::Failed(SimError::Interrupted { .. }) => "interrupted",
            Self::Failed(_) => "failed",
        }
    }

    /// The message of a fault or failure (summary.json `error`).
    pub fn message(&self) -> Option<String> {
        match self {
            Self::Completed => None,
            Self::PropagationFault(loss) => Some(loss.to_string()),
            Self::Failed(e) => Some(e.to_string()),
        }
    }

    /// Whether the run reached a result (completed, or ended as a propagation fault).
    pub fn has_result(&self) -> bool {
        !matches!(self, Self::Failed(_))
    }
}

/// Every `every_steps` steps (`None`: never; the last step is the caller's decision).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Cadence {
    /// Steps between two events.
    pub every_steps: Option<u64>,
}

impl Cadence {
    /// An interval `every` in time units at step `dt`, rounded to whole steps (at least one);
    /// `every ≤ 0` is never.
    pub fn from_interval(every: f64, dt: f64) -> Self {
        Self {
            every_steps: (every > 0.0).then(|| ((every / dt).round() as u64).max(1)),
        }
    }

    /// Every step.
    pub fn every_step() -> Self {
        Self {
            every_steps: Some(1),
        }
    }

    /// Whether the event is due after step `step`.
    pub fn is_due(&self, step: u64) -> bool {
        self.every_steps.is_some_and(|k| step.is_multiple_of(k))
    }

    /// The first step after `step` at which the event is due; `None` when it never is or is
    /// due at every step (then at every step taken, whatever its length).
    pub fn next_after(&self, step: u64) -> Option<u64> {
        self.every_steps
            .filter(|&k| k > 1)
            .map(|k| (step / k + 1) * k)
    }

    /// Whether the cadence ever fires.
    pub fn is_set(&self) -> bool {
        self.every_steps.is_some()
    }
}

/// Something that watches a run of `S` (a [`super::Simulation`] by default). Every method has
/// a default that does nothing.
pub trait Observer<S = super::Simulation>: Send {
    /// The name of its checkpoint section.
    fn name(&self) -> &str;

    /// A fresh run starts (step 0): write the initial outputs, create the tables.
    ///
    /// # Errors
    /// Output failures.
    fn start(&mut self, _sim: &S) -> Result<(), SimError> {
        Ok(())
    }

    /// A resumed run starts: read back the section [`Self::save`] wrote (`d` holds exactly
    /// it) and reopen the outputs where the checkpoint left them.
    ///
    /// # Errors
    /// A section that does not fit, outputs that cannot be reopened.
    fn resume(&mut self, _sim: &S, _d: &mut Decoder) -> Result<(), SimError> {
        Ok(())
    }

    /// The first step after `step` at which it must see the state, so that an adaptive step
    /// does not pass over it (`None`: any step will do).
    fn next_event_after(&self, _step: u64) -> Option<u64> {
        None
    }

    /// Whether the state after the step just taken completes what the run is for (asked before
    /// [`Self::after_step`], which then sees that step as the last).
    fn completes_run(&self, _sim: &S) -> bool {
        false
    }

    /// Before each step.
    fn before_step(&mut self, _sim: &S) {}

    /// After each step attempt, also one that failed: records of what the attempt did.
    ///
    /// # Errors
    /// Output failures.
    fn after_attempt(&mut self, _sim: &S) -> Result<(), SimError> {
        Ok(())
    }

    /// After each completed step; `last` for the run's final step.
    ///
    /// # Errors
    /// Output failures.
    fn after_step(&mut self, _sim: &S, _last: bool) -> Result<(), SimError> {
        Ok(())
    }

    /// Writes its checkpoint section (flushing its tables first).
    ///
    /// # Errors
    /// Output failures.
    fn save(&mut self, _e: &mut Encoder) -> Result<(), SimError> {
        Ok(())
    }

    /// The run ended: final outputs and the observer's sections of summary.json (earlier
    /// observers' sections are in `summary` already).
    ///
    /// # Errors
    /// Output failures.
    fn finish(&mut self, _sim: &S, _end: &RunEnd, _summary: &mut Summary) -> Result<(), SimError> {
        Ok(())
    }
}

/// The observers of a run, called in the order they were added, with the time they take.
pub struct Observers<S = super::Simulation> {
    list: Vec<Box<dyn Observer<S>>>,
    seconds: f64,
}

impl<S> Default for Observers<S> {
    fn default() -> Self {
        Self {
            list: Vec::new(),
            seconds: 0.0,
        }
    }
}

impl<S> Observers<S> {
    /// No observers.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds an observer after the others.
    pub fn push(&mut self, o: impl Observer<S> + 'static) {
        self.list.push(Box::new(o));
    }

    /// Adds a boxed observer after the others.
    pub fn push_boxed(&mut self, o: Box<dyn Observer<S>>) {
        self.list.push(o);
    }

    /// Seconds spent in the observers (and in checkpoints, added by the driver).
    pub fn seconds(&self) -> f64 {
        self.seconds
    }

    /// Adds `s` seconds to [`Self::seconds`].
    pub fn add_seconds(&mut self, s: f64) {
        self.seconds += s;
    }

    fn each(
        &mut self,
        mut f: impl FnMut(&mut dyn Observer<S>) -> Result<(), SimError>,
    ) -> Result<(), SimError> {
        let start = Instant::now();
        let result = self.list.iter_mut().try_for_each(|o| f(o.as_mut()));
        self.seconds += start.elapsed().as_secs_f64();
        result
    }

    /// [`Observer::start`] of each.
    ///
    /// # Errors
    /// The first failure.
    pub fn start(&mut self, sim: &S) -> Result<(), SimError> {
        self.each(|o| o.start(sim))
    }

    /// The first step after `step` that some observer must see ([`Observer::next_event_after`];
    /// `u64::MAX` when none must).
    pub fn next_event_after(&self, step: u64) -> u64 {
        self.list
            .iter()
            .filter_map(|o| o.next_event_after(step))
            .min()
            .unwrap_or(u64::MAX)
    }

    /// Whether some observer's [`Observer::completes_run`] holds.
    pub fn completes_run(&self, sim: &S) -> bool {
        self.list.iter().any(|o| o.completes_run(sim))
    }

    /// [`Observer::before_step`] of each.
    pub fn before_step(&mut self, sim: &S) {
        let _ = self.each(|o| {
            o.before_step(sim);
            Ok(())
        });
    }

    /// [`Observer::after_attempt`] of each.
    ///
    /// # Errors
    /// The first failure.
    pub fn after_attempt(&mut self, sim: &S) -> Result<(), SimError> {
        self.each(|o| o.after_attempt(sim))
    }

    /// [`Observer::after_step`] of each.
    ///
    /// # Errors
    /// The first failure.
    pub fn after_step(&mut self, sim: &S, last: bool) -> Result<(), SimError> {
        self.each(|o| o.after_step(sim, last))
    }

    /// Each observer's section, named by [`Observer::name`].
    ///
    /// # Errors
    /// The first failure.
    pub fn save(&mut self, e: &mut Encoder) -> Result<(), SimError> {
        self.each(|o| {
            let name = o.name().to_string();
            e.try_section(&name, |e| o.save(e))
        })
    }

    /// Each observer's [`Observer::resume`] with its section.
    ///
    /// # Errors
    /// A missing or damaged section, or the observer's failure.
    pub fn resume(&mut self, sim: &S, d: &mut Decoder) -> Result<(), SimError> {
        self.each(|o| {
            let name = o.name().to_string();
            let bad = |source| ResumeError::Section {
                section: name.clone(),
                source,
            };
            let mut section = d.section(&name).map_err(bad)?;
            o.resume(sim, &mut section)?;
            section.finish().map_err(bad)?;
            Ok(())
        })
    }

    /// [`Observer::finish`] of every observer, also after one fails (so that each writes
    /// what it can); returns the first failure.
    ///
    /// # Errors
    /// The first failure.
    pub fn finish(&mut self, sim: &S, end: &RunEnd, summary: &mut Summary) -> Result<(), SimError> {
        let start = Instant::now();
        let mut first = None;
        for o in &mut self.list {
            if let Err(e) = o.finish(sim, end, summary) {
                first.get_or_insert(e);
            }
        }
        self.seconds += start.elapsed().as_secs_f64();
        first.map_or(Ok(()), Err)
    }
}
