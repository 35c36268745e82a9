//! A diffusion law of one's own, coupled to the mechanics: `cargo run --release --example
//! custom_diffusion_law`.
//!
//! The law: an isotropic, pressure-like dependence on the mean stress,
//! d(σ) = D0 (1 + γ tr σ) I, a `DiffusionLaw` of seven lines. Under the 20 % uniaxial stretch of
//! the incompressible Mooney–Rivlin slab the Cauchy stress is homogeneous, σ = diag(σ11, 0)
//! with σ11 = 2(c1 + c2)(λ² − λ⁻²) = 11.93, so d is isotropic and uniform: planar fronts run
//! at the same physical speed along x and along y, and that speed is the one of the law γ = 0
//! times √(1 + γ σ11) (CV ∝ √D, the planar-front scaling of the bistable equation). The example
//! runs planar fronts along x and along y for γ = 0 and γ = 0.03 on the same body and checks
//! both: each direction speeds up by √(1 + γ σ11), and by the same factor.
//!
//! What could go wrong: a γ with 1 + γ σ11 ≤ 0 makes d indefinite; the simulation is refused
//! when it is built, with the law's own description (`describe`) in the message.

use mefsim::coupling::{EllipticityPolicy, Staggered};
use mefsim::mesh::unstructured_rectangle_with_vertices;
use mefsim::physics::stimulus::{Region, Stimulus, StimulusKind, Variable};
use mefsim::physics::DiffusionLaw;
use mefsim::sim::observers::{ActivationObserver, ConductionObserver, CvSummary};
use mefsim::sim::{
    CouplingParts, MechanicsParts, Observers, RunEnd, SimError, Simulation, Summary,
};
use mefsim::solvers::mechanics::{
    newton_linear_params, Mechanics, MechanicsBcs, MechanicsModel, TaylorHood, TaylorHoodSolver,
};
use mefsim::solvers::newton::NewtonParams;
use mefsim::solvers::{DirectMethod, MonodomainParams};
use nalgebra::{Matrix2, Vector2};
use std::sync::Arc;

/// d(σ) = D0 (1 + γ tr σ) I.
#[derive(Debug, Clone, Copy)]
struct MeanStressDiffusion {
    d0: f64,
    gamma: f64,
}

impl DiffusionLaw for MeanStressDiffusion {
    fn spatial(&self, sigma: &Matrix2<f64>, _fibre: &Vector2<f64>) -> Matrix2<f64> {
        Matrix2::identity() * (self.d0 * (1.0 + self.gamma * sigma.trace()))
    }

    fn describe(&self) -> String {
        format!("d(σ) = D0 (1 + γ tr σ) I with γ = {}", self.gamma)
    }
}

/// The conduction velocity of a planar front along `axis` (0: x, 1: y) on the stretched
/// 100 × 100 slab under the law with γ, measured between two probes 40 apart on the centre line.
fn planar_cv(gamma: f64, axis: usize) -> Result<f64, SimError> {
    let side = 100.0;
    let pin = [0.0, 0.5 * side];
    let ep_mesh = unstructured_rectangle_with_vertices(side, side, 1.25, &[pin]).expect("EP mesh");
    let mech_mesh = unstructured_rectangle_with_vertices(side, side, 10.0, &[pin]).expect("mesh");
    let model = MechanicsModel::default();
    let bcs = MechanicsBcs::uniaxial_stretch(0.2 * side, pin);
    let solver = TaylorHoodSolver::new(
        TaylorHood::new(&mech_mesh, &bcs, &model)?,
        model,
        NewtonParams::default(),
        newton_linear_params(DirectMethod::Ldlt),
    )
    .map_err(SimError::Symbolic)?;
    let dt = 0.05;
    let c = 0.5 * side;
    let mut sim = Simulation::builder(ep_mesh)
        .params(MonodomainParams::with_dt(dt))
        .initial_state(0.0, vec![0.4], 0.2)
        .stimulus(Stimulus {
            kind: StimulusKind::Initial,
            region: Region::HalfPlane {
                point: [3.0, 3.0],
                normal: normal(axis),
            },
            variable: Variable::V,
            value: 1.0,
            amplitude: 1.0,
            start: 0.0,
            duration: 1.0,
        })
        .probe("P0", along(axis, 30.0, c))
        .probe("P1", along(axis, 70.0, c))
        .coupling(CouplingParts {
            mechanics: MechanicsParts {
                solver: Mechanics::TaylorHood(solver),
                mesh: mech_mesh,
                law: Arc::new(MeanStressDiffusion { d0: 1.0, gamma }),
                fibres: None,
                regional: None,
                load_steps: 1,
                initial_tension: 0.2,
                mechanics_every: 5.0,
                beyond_excitable_tissue: false,
                stretch_activated: None,
                solved_ramp: None,
                extrapolate_between_updates: false,
            },
            strategy: Box::new(Staggered::new((5.0 / dt) as u64)),
            policy: EllipticityPolicy::Stop,
        })
        .build()?;
    let mut observers = Observers::new();
    observers.push(ActivationObserver::new(0.5, None));
    observers.push(ConductionObserver::new(
        Some(["P0".into(), "P1".into()]),
        None,
    ));
    let end = sim.run_until(60.0, &mut observers);
    let mut summary = Summary::new();
    observers.finish(&sim, &end, &mut summary)?;
    if let RunEnd::Failed(e) = end {
        return Err(e);
    }
    let cv = summary
        .get::<CvSummary>("conduction_velocity")
        .and_then(|c| c.x);
    Ok(cv.unwrap_or(f64::NAN))
}

/// The unit normal of the stimulated strip along `axis` (the strip is x ≤ 3 or y ≤ 3).
fn normal(axis: usize) -> [f64; 2] {
    if axis == 0 {
        [1.0, 0.0]
    } else {
        [0.0, 1.0]
    }
}

/// The point at `s` along `axis` on the centre line `c` of the other axis.
fn along(axis: usize, s: f64, c: f64) -> [f64; 2] {
    if axis == 0 {
        [s, c]
    } else {
        [c, s]
    }
}

/// σ11 of the 20 % stretch: 2(c1 + c2)(λ² − λ⁻²) with c1 = 6, c2 = 2.
const SIGMA11: f64 = 2.0 * 8.0 * (1.44 - 1.0 / 1.44);
const GAMMA: f64 = 0.03;

/// Planar CVs [x, y] for γ = 0 and for γ = GAMMA.
struct Outcome {
    base: [f64; 2],
    law: [f64; 2],
}

fn run() -> Result<Outcome, SimError> {
    Ok(Outcome {
        base: [planar_cv(0.0, 0)?, planar_cv(0.0, 1)?],
        law: [planar_cv(GAMMA, 0)?, planar_cv(GAMMA, 1)?],
    })
}

fn report(o: &Outcome) -> String {
    format!(
        "gamma = 0:    CV_x = {:.4}, CV_y = {:.4}\ngamma = {GAMMA}: CV_x = {:.4}, CV_y = {:.4}\nCV(gamma) / CV(0): x {:.4}, y {:.4}; sqrt(1 + gamma sigma11) = {:.4}\n",
        o.base[0],
        o.base[1],
        o.law[0],
        o.law[1],
        o.law[0] / o.base[0],
        o.law[1] / o.base[1],
        (1.0 + GAMMA * SIGMA11).sqrt()
    )
}

fn check(o: &Outcome) {
    let predicted = (1.0 + GAMMA * SIGMA11).sqrt();
    for axis in 0..2 {
        let (a, b) = (o.law[axis], o.base[axis]);
        // The runs share the mesh, and its discretisation error largely cancels in the
        // quotient of two planar fronts: 1 % is the remaining resolution effect of the faster
        // front at h = 1.25.
        assert!(
            (a / b / predicted - 1.0).abs() < 0.01,
            "axis {axis}: {a} / {b} = {} vs {predicted}",
            a / b
        );
    }
    // An isotropic law scales both directions alike. The CV_x / CV_y of each run is not 1 on
    // this mesh (1.03: the pulled-back tensor c C⁻¹ has entries c/λ² and c λ², a factor 2.07
    // apart, and the x front is the less resolved one), but that mesh effect is the same for
    // both γ: their quotient is 1 to 0.5 %.
    let anisotropy = (o.law[0] / o.law[1]) / (o.base[0] / o.base[1]);
    assert!(
        (anisotropy - 1.0).abs() < 0.005,
        "anisotropy change {anisotropy}"
    );
}

fn main() {
    match run() {
        Ok(o) => {
            print!("{}", report(&o));
            check(&o);
        }
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}

#[cfg(test)]
mod tests {
    /// Goal: the example runs and what it prints holds (the checks of `main`).
    #[test]
    fn example_runs_and_its_report_holds() {
        let o = super::run().expect("the example runs");
        print!("{}", super::report(&o));
        super::check(&o);
    }
}
