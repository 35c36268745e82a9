//! Checkpoints of a run: the [`Checkpointer`] writes, at its cadence, the simulation's section,
//! then each observer's section, then its own (the wall-clock time so far) into the
//! versioned, checksummed container of [`crate::io::checkpoint`]; [`Checkpointer::resume`]
//! reads the newest valid one back in the same order.

use super::error::{ResumeError, SimError};
use super::observer::{Cadence, Observers};
use super::simulation::Simulation;
use crate::io::checkpoint::{newest_valid_checkpoint, write_checkpoint, Decoder, Encoder};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// The time of step `step` for messages: n·Δt rounded to 1e-9 (0.95, not 0.9500000000000001).
pub fn display_time(step: u64, dt: f64) -> f64 {
    (step as f64 * dt * 1e9).round() / 1e9
}

/// Writes and reads the checkpoints of one run.
pub struct Checkpointer {
    dir: PathBuf,
    fingerprint: u64,
    cadence: Cadence,
    keep: usize,
    started: Instant,
    wall_before: f64,
    stop: Option<Arc<AtomicBool>>,
    last_written: Option<PathBuf>,
}

/// Where a resumed run continues.
#[derive(Debug, Clone, PartialEq)]
pub struct Resumed {
    /// The checkpoint file.
    pub path: PathBuf,
    /// Its step.
    pub step: u64,
}

impl Checkpointer {
    /// Checkpoints of the run identified by `fingerprint` into `dir`, every `cadence`, the
    /// newest `keep` kept.
    pub fn new(dir: &Path, fingerprint: u64, cadence: Cadence, keep: usize) -> Self {
        Self {
            dir: dir.to_path_buf(),
            fingerprint,
            cadence,
            keep,
            started: Instant::now(),
            wall_before: 0.0,
            stop: None,
            last_written: None,
        }
    }

    /// Stops the run after the step during which `stop` became true, with a checkpoint of that
    /// step (also where the cadence writes none), so that a resume continues there.
    pub fn stopped_by(mut self, stop: Option<Arc<AtomicBool>>) -> Self {
        self.stop = stop;
        self
    }

    /// Whether the caller asked the run to stop.
    pub fn stop_requested(&self) -> bool {
        self.stop
            .as_ref()
            .is_some_and(|s| s.load(Ordering::Relaxed))
    }

    /// The checkpoint file this checkpointer wrote last (none before its first).
    pub fn last_written(&self) -> Option<&Path> {
        self.last_written.as_deref()
    }

    /// Counts the run's wall-clock time from `started` (the start of its set-up).
    pub fn started_at(mut self, started: Instant) -> Self {
        self.started = started;
        self
    }

    /// The checkpoint folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Whether checkpoints are written at all.
    pub fn is_enabled(&self) -> bool {
        self.cadence.is_set()
    }

    /// Wall-clock seconds of the run, the time before a resume included.
    pub fn wall_seconds(&self) -> f64 {
        self.wall_before + self.started.elapsed().as_secs_f64()
    }

    /// The first step after `step` at which a checkpoint is due (`u64::MAX`: none).
    pub fn next_due_after(&self, step: u64) -> u64 {
        if self.is_enabled() {
            self.cadence.next_after(step).unwrap_or(u64::MAX)
        } else {
            u64::MAX
        }
    }

    /// Whether a checkpoint is due after `step` (never after the last step: the run's outputs
    /// are complete then).
    pub fn is_due(&self, step: u64, last: bool) -> bool {
        self.cadence.is_due(step) && !last
    }

    /// Writes a checkpoint of `sim` and `observers` (from the state before a failed step with
    /// `from_rollback`).
    ///
    /// # Errors
    /// [`SimError::Output`], or an observer's failure to flush its tables.
    pub fn write(
        &mut self,
        sim: &mut Simulation,
        observers: &mut Observers,
        from_rollback: bool,
    ) -> Result<(), SimError> {
        let start = Instant::now();
        let mut e = Encoder::new();
        let step = sim.checkpoint_step(from_rollback);
        sim.encode(&mut e, from_rollback);
        observers.save(&mut e)?;
        let (output, wall) = (observers.seconds(), self.wall_seconds());
        e.section("run", |e| {
            e.f64(output);
            e.f64(wall);
        });
        write_checkpoint(
            &self.dir,
            self.fingerprint,
            step,
            &e.into_bytes(),
            self.keep,
        )
        .map_err(|err| SimError::output(&self.dir, err))?;
        self.last_written = Some(self.dir.join(crate::io::checkpoint::checkpoint_name(step)));
        observers.add_seconds(start.elapsed().as_secs_f64());
        Ok(())
    }

    /// Restores `sim` and `observers` from the newest valid checkpoint of this run, reporting
    /// the ones skipped on standard error; the checkpoint must lie before `final_step`.
    ///
    /// # Errors
    /// [`ResumeError`] when there is none or it does not fit; the simulation's reassembly.
    pub fn resume(
        &mut self,
        sim: &mut Simulation,
        observers: &mut Observers,
        final_step: u64,
    ) -> Result<Resumed, SimError> {
        let (found, skipped) =
            newest_valid_checkpoint(&self.dir, self.fingerprint).map_err(ResumeError::Listing)?;
        for (p, why) in &skipped {
            eprintln!("mefsim: skipping checkpoint {}: {why}", p.display());
        }
        let Some(file) = found else {
            return Err(ResumeError::NoCheckpoint {
                dir: self.dir.clone(),
                skipped,
            }
            .into());
        };
        eprintln!(
            "mefsim: resuming from {} (t = {})",
            file.path.display(),
            display_time(file.step, sim.dt())
        );
        let mut d = Decoder::new(&file.payload);
        sim.decode(&mut d)?;
        if sim.step_count() >= final_step {
            return Err(ResumeError::PastTheEnd {
                step: sim.step_count(),
                steps: final_step,
            }
            .into());
        }
        observers.resume(sim, &mut d)?;
        let bad = |source| ResumeError::Section {
            section: "run".into(),
            source,
        };
        let mut run = d.section("run").map_err(bad)?;
        let output = run.f64().map_err(bad)?;
        self.wall_before = run.f64().map_err(bad)?;
        run.finish().map_err(bad)?;
        d.finish().map_err(bad)?;
        observers.add_seconds(output);
        Ok(Resumed {
            path: file.path,
            step: file.step,
        })
    }
}
