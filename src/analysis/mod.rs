//! Analysis of computed fields: activation times, probes, conduction velocities.
//!
//! * [`ActivationTimes`]: per node (or per probe), the first upward crossing of a threshold V*,
//!   linearly interpolated in time between the two steps that bracket it.
//! * [`Probe`]: a named point, located once in the reference mesh, interpolated with P1.
//! * [`conduction_velocity`]: distance between two probes' (deformed) positions over the
//!   difference of their activation times.
//! * [`action_potential`]: resting potential, peak and APD50/APD90 of a trace V(t).
//! * [`convergence`]: observed orders of convergence studies (log–log slopes).
//! * [`ellipticity`]: eigenvalues and admissible (D1, D2) of the stress-assisted diffusion law.
//! * [`tips`]: spiral-tip detection (max |∇r|, V–r or V–∂V/∂t isoline crossings), tip linking
//!   and trajectory statistics (core centre and radius, period, drift).

pub mod action_potential;
pub mod convergence;
pub mod ellipticity;
pub mod maps;
pub mod tips;

use crate::mesh::{Mesh, PointLocation, PointLocator};
use serde::{Deserialize, Serialize};

/// First upward threshold crossing per entry, linearly interpolated in time.
#[derive(Debug, Clone, PartialEq)]
pub struct ActivationTimes {
    /// Threshold V*.
    pub threshold: f64,
    /// Activation time per entry; NaN while not activated.
    pub times: Vec<f64>,
    previous: Vec<f64>,
}

impl ActivationTimes {
    /// Starts tracking from values `v0` at time `t0`; entries already at or above the threshold
    /// are activated at `t0` (e.g. an initial-condition stimulus).
    pub fn new(threshold: f64, t0: f64, v0: &[f64]) -> Self {
        Self {
            threshold,
            times: v0
                .iter()
                .map(|&v| if v >= threshold { t0 } else { f64::NAN })
                .collect(),
            previous: v0.to_vec(),
        }
    }

    /// Records the step from `t_prev` to `t_next` with new values `v`.
    pub fn update(&mut self, t_prev: f64, t_next: f64, v: &[f64]) {
        let th = self.threshold;
        for ((time, prev), &now) in self.times.iter_mut().zip(self.previous.iter_mut()).zip(v) {
            if time.is_nan() && *prev < th && now >= th {
                *time = t_prev + (t_next - t_prev) * (th - *prev) / (now - *prev);
            }
            *prev = now;
        }
    }

    /// The values of the last update (the crossing test's left end).
    pub fn previous(&self) -> &[f64] {
        &self.previous
    }

    /// From saved parts (a checkpoint): `times` (NaN = not activated) and `previous` values.
    pub fn from_parts(threshold: f64, times: Vec<f64>, previous: Vec<f64>) -> Self {
        Self {
            threshold,
            times,
            previous,
        }
    }

    /// Activation time of entry `i`, `None` if not activated.
    pub fn get(&self, i: usize) -> Option<f64> {
        let t = self.times[i];
        (!t.is_nan()).then_some(t)
    }

    /// Number of activated entries.
    pub fn activated(&self) -> usize {
        self.times.iter().filter(|t| !t.is_nan()).count()
    }
}

/// A named point of the reference configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Probe {
    /// Name (e.g. `X0`).
    pub name: String,
    /// Reference position.
    pub reference: [f64; 2],
    /// Location in the mesh.
    pub location: PointLocation,
}

impl Probe {
    /// Locates a probe; `None` if the point is outside the mesh.
    pub fn new(
        name: &str,
        reference: [f64; 2],
        mesh: &Mesh,
        locator: &PointLocator,
    ) -> Option<Self> {
        Some(Self {
            name: name.to_string(),
            reference,
            location: locator.locate(mesh, reference)?,
        })
    }

    /// P1 value of a nodal field at the probe.
    pub fn value(&self, mesh: &Mesh, field: &[f64]) -> f64 {
        self.location.interpolate(mesh, field)
    }

    /// Deformed position: reference + interpolated nodal displacement (`None` = no mechanics).
    pub fn deformed(&self, mesh: &Mesh, displacement: Option<(&[f64], &[f64])>) -> [f64; 2] {
        match displacement {
            None => self.reference,
            Some((ux, uy)) => [
                self.reference[0] + self.value(mesh, ux),
                self.reference[1] + self.value(mesh, uy),
            ],
        }
    }
}

/// A conduction velocity measured between two probes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConductionVelocity {
    /// First and second probe names.
    pub probes: [String; 2],
    /// Distance between the (deformed) probe positions.
    pub distance: f64,
    /// Activation-time difference t₁ − t₀ (`None` if either probe never activated).
    pub delay: Option<f64>,
    /// distance / delay (`None` if not measurable: a probe not activated or delay ≤ 0).
    pub velocity: Option<f64>,
}

/// CV between two positions with activation times (each `None` if never activated).
pub fn conduction_velocity(
    names: [&str; 2],
    positions: [[f64; 2]; 2],
    times: [Option<f64>; 2],
) -> ConductionVelocity {
    let distance = (positions[1][0] - positions[0][0]).hypot(positions[1][1] - positions[0][1]);
    let delay = match times {
        [Some(a), Some(b)] => Some(b - a),
        _ => None,
    };
    ConductionVelocity {
        probes: [names[0].to_string(), names[1].to_string()],
        distance,
        delay,
        velocity: delay.filter(|&d| d > 0.0).map(|d| distance / d),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_is_interpolated_linearly_in_time() {
        let mut a = ActivationTimes::new(0.5, 0.0, &[0.0, 0.7]);
        assert_eq!(a.get(1), Some(0.0));
        a.update(0.0, 0.1, &[0.25, 0.2]);
        assert_eq!(a.get(0), None);
        a.update(0.1, 0.2, &[0.75, 0.9]);
        assert!((a.get(0).unwrap() - 0.15).abs() < 1e-15);
        assert_eq!(a.get(1), Some(0.0), "only the first crossing counts");
        let cv = conduction_velocity(["a", "b"], [[0.0, 0.0], [3.0, 4.0]], [Some(1.0), Some(3.5)]);
        assert_eq!(cv.velocity, Some(2.0));
        assert_eq!(
            conduction_velocity(["a", "b"], [[0.0; 2], [1.0, 0.0]], [Some(1.0), None]).velocity,
            None
        );
    }
}
