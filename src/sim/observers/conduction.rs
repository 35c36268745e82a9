//! Conduction velocities between named probe pairs: the distance between the probes' deformed
//! positions over the difference of their activation times (summary section
//! `conduction_velocity`, read from the `probes` section of [`super::ActivationObserver`],
//! which must come first).

use super::activation::ProbeEntries;
use crate::analysis::{conduction_velocity, ConductionVelocity};
use crate::sim::error::SimError;
use crate::sim::observer::{Observer, RunEnd};
use crate::sim::summary::Summary;
use crate::sim::Simulation;
use serde::{Deserialize, Serialize};

/// `summary.json`, conduction velocities.
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
pub struct CvSummary {
    /// CV from the x pair (null if not measurable).
    pub x: Option<f64>,
    /// CV from the y pair.
    pub y: Option<f64>,
    /// x / y.
    pub ratio: Option<f64>,
    /// The measurements behind x and y.
    pub pairs: Vec<ConductionVelocity>,
}

/// Measures CV along x and along y from two probe pairs.
pub struct ConductionObserver {
    pairs: [Option<[String; 2]>; 2],
}

impl ConductionObserver {
    /// CV_x from the pair `x`, CV_y from the pair `y` (probe names).
    pub fn new(x: Option<[String; 2]>, y: Option<[String; 2]>) -> Self {
        Self { pairs: [x, y] }
    }
}

impl Observer for ConductionObserver {
    fn name(&self) -> &str {
        "conduction-velocity"
    }

    fn finish(
        &mut self,
        _sim: &Simulation,
        _end: &RunEnd,
        summary: &mut Summary,
    ) -> Result<(), SimError> {
        let probes = summary
            .get::<ProbeEntries>("probes")
            .cloned()
            .unwrap_or_default();
        let mut cv = CvSummary::default();
        for (slot, pair) in self.pairs.iter().enumerate() {
            let Some([a, b]) = pair else { continue };
            let (Some(pa), Some(pb)) = (probes.get(a), probes.get(b)) else {
                continue;
            };
            let m = conduction_velocity(
                [a, b],
                [pa.deformed, pb.deformed],
                [pa.activation_time, pb.activation_time],
            );
            if slot == 0 {
                cv.x = m.velocity;
            } else {
                cv.y = m.velocity;
            }
            cv.pairs.push(m);
        }
        cv.ratio = match (cv.x, cv.y) {
            (Some(x), Some(y)) if y > 0.0 => Some(x / y),
            _ => None,
        };
        summary.insert("conduction_velocity", cv);
        Ok(())
    }
}
