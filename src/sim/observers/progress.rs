//! A progress bar on a terminal (t, percentage, estimated time left), updated every 64 steps.

use crate::sim::error::SimError;
use crate::sim::observer::{Observer, RunEnd};
use crate::sim::summary::Summary;
use crate::sim::Simulation;
use indicatif::{ProgressBar, ProgressStyle};

/// The progress bar of a run to `final_step`.
pub struct ProgressObserver {
    bar: ProgressBar,
}

impl ProgressObserver {
    /// A bar to `final_step` (hidden unless `visible`).
    pub fn new(final_step: u64, visible: bool) -> Self {
        let bar = if visible {
            let b = ProgressBar::new(final_step);
            b.set_style(
                ProgressStyle::with_template("{spinner} t = {msg} [{bar:40}] {percent}% eta {eta}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            b
        } else {
            ProgressBar::hidden()
        };
        Self { bar }
    }
}

impl Observer for ProgressObserver {
    fn name(&self) -> &str {
        "progress"
    }

    fn start(&mut self, sim: &Simulation) -> Result<(), SimError> {
        self.bar.set_position(sim.step_count());
        Ok(())
    }

    fn resume(
        &mut self,
        sim: &Simulation,
        _d: &mut crate::io::checkpoint::Decoder,
    ) -> Result<(), SimError> {
        self.bar.reset_eta();
        self.bar.set_position(sim.step_count());
        Ok(())
    }

    fn after_step(&mut self, sim: &Simulation, last: bool) -> Result<(), SimError> {
        let n = sim.step_count();
        if n.is_multiple_of(64) || last {
            self.bar.set_position(n);
            self.bar.set_message(format!("{:.2}", sim.time()));
        }
        Ok(())
    }

    fn finish(&mut self, _: &Simulation, _: &RunEnd, _: &mut Summary) -> Result<(), SimError> {
        self.bar.finish_and_clear();
        Ok(())
    }
}
