//! Progress of a run: a bar on a terminal (t, percentage, estimated time left, updated every
//! 64 steps), or, for batch jobs (Slurm, nohup, CI: stderr is not a terminal), one log line at
//! every tenth of the run and at least once a minute: simulated time, percentage, steps per
//! second and the estimated time left.

use crate::sim::error::SimError;
use crate::sim::observer::{Observer, RunEnd};
use crate::sim::summary::Summary;
use crate::sim::Simulation;
use indicatif::{ProgressBar, ProgressStyle};
use std::time::Instant;

/// How a run shows its progress.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Progress {
    /// Nothing.
    #[default]
    Hidden,
    /// A bar (a terminal).
    Bar,
    /// Log lines on stderr (a batch job).
    Log,
}

/// The log lines of a batch run: one at every tenth of the steps, and one whenever a minute
/// has passed since the last (checked every 64 steps).
struct LogLines {
    final_step: u64,
    every: u64,
    first_step: u64,
    started: Instant,
    last_line: Instant,
}

/// The longest time between two log lines.
const LOG_INTERVAL: std::time::Duration = std::time::Duration::from_secs(60);

/// The progress of a run to `final_step`.
pub struct ProgressObserver {
    bar: ProgressBar,
    log: Option<LogLines>,
}

impl ProgressObserver {
    /// The progress of a run to `final_step`, shown as `progress` says.
    pub fn new(final_step: u64, progress: Progress) -> Self {
        let bar = if progress == Progress::Bar {
            let b = ProgressBar::new(final_step);
            b.set_style(
                ProgressStyle::with_template("{spinner} t = {msg} [{bar:40}] {percent}% eta {eta}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            b
        } else {
            ProgressBar::hidden()
        };
        let log = (progress == Progress::Log).then(|| LogLines {
            final_step,
            every: final_step.div_ceil(10).max(1),
            first_step: 0,
            started: Instant::now(),
            last_line: Instant::now(),
        });
        Self { bar, log }
    }

    fn restart_log(&mut self, step: u64) {
        if let Some(l) = &mut self.log {
            l.first_step = step;
            l.started = Instant::now();
            l.last_line = l.started;
        }
    }
}

/// `h:mm:ss` of `seconds`.
pub fn clock(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
}

impl LogLines {
    /// The line at step `n` (time `t`, final time `t_end`).
    fn line(&self, n: u64, t: f64, t_end: f64) -> String {
        let wall = self.started.elapsed().as_secs_f64();
        let done = n.saturating_sub(self.first_step);
        let rate = if wall > 0.0 { done as f64 / wall } else { 0.0 };
        let left = self.final_step.saturating_sub(n) as f64;
        let eta = if rate > 0.0 {
            clock(left / rate)
        } else {
            "-".to_string()
        };
        format!(
            "mefsim: t = {t:.2} of {t_end:.2} ({:.1} %), step {n} of {}, {rate:.0} steps/s, elapsed {}, eta {eta}",
            100.0 * n as f64 / self.final_step.max(1) as f64,
            self.final_step,
            clock(wall),
        )
    }
}

impl Observer for ProgressObserver {
    fn name(&self) -> &str {
        "progress"
    }

    fn start(&mut self, sim: &Simulation) -> Result<(), SimError> {
        self.bar.set_position(sim.step_count());
        self.restart_log(sim.step_count());
        Ok(())
    }

    fn resume(
        &mut self,
        sim: &Simulation,
        _d: &mut crate::io::checkpoint::Decoder,
    ) -> Result<(), SimError> {
        self.bar.reset_eta();
        self.bar.set_position(sim.step_count());
        self.restart_log(sim.step_count());
        Ok(())
    }

    fn after_step(&mut self, sim: &Simulation, last: bool) -> Result<(), SimError> {
        // Adaptive steps may pass over a multiple: an event is due when one was crossed.
        let (n, before) = (sim.step_count(), sim.previous_step());
        let crossed = |k: u64| n / k > before / k;
        if crossed(64) || last {
            self.bar.set_position(n);
            self.bar.set_message(format!("{:.2}", sim.time()));
        }
        if let Some(l) = &mut self.log {
            let overdue = crossed(64) && l.last_line.elapsed() >= LOG_INTERVAL;
            if crossed(l.every) || last || overdue {
                let t_end = l.final_step as f64 * sim.dt();
                eprintln!("{}", l.line(n, sim.time(), t_end));
                l.last_line = Instant::now();
            }
        }
        Ok(())
    }

    fn finish(&mut self, _: &Simulation, _: &RunEnd, _: &mut Summary) -> Result<(), SimError> {
        self.bar.finish_and_clear();
        Ok(())
    }
}
