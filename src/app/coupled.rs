//! Set-up and updates of `scenario.model = "electromechanics"` for the scenario runner.
//!
//! [`build`] makes the mechanics mesh (the EP mesh, or a generated rectangle of
//! `mechanics.mesh_h`), the Taylor–Hood problem with the scenario's boundary conditions, solves
//! the load ramp at t = 0 with Tₐ = `electro.ta_init`, and fills the EP diffusion field by the
//! stress → diffusion transfer; (D1, D2) that make d(σ) indefinite in that initial loaded state
//! are refused here, so `mefsim check` reports them. [`CoupledSetup::update`] is one coupling
//! step of the staggered strategy: potential → tension, mechanics solve, stress → diffusion.

use super::mechanics_run::classify;
use super::AppError;
use crate::coupling::{CouplingError, EllipticityRecord, MechanicsCoupling};
use crate::fem::{QuadratureRule, TensorField};
use crate::io::config::Scenario;
use crate::io::mechanics_config::MechanicsLinearSolver;
use crate::mesh::{unstructured_rectangle, Mesh};
use crate::physics::diffusion::StressAssistedDiffusion;
use crate::solvers::mechanics::{newton_linear_params, MechanicsSolver, TaylorHood};
use crate::solvers::SaddleMethod;
use nalgebra::Matrix2;
use serde::Serialize;
use std::time::Instant;

/// The coupled state next to the EP stepper.
pub struct CoupledSetup {
    /// Transfers and mechanics state.
    pub coupling: MechanicsCoupling,
    /// Reference-configuration diffusion tensor at the EP quadrature points.
    pub field: TensorField,
    /// Displacement at the EP nodes.
    pub displacement: (Vec<f64>, Vec<f64>),
    /// Bookkeeping for summary.json.
    pub summary: CouplingSummary,
    last_time: f64,
}

/// `summary.json`, `coupling` entry.
#[derive(Debug, Clone, Serialize)]
pub struct CouplingSummary {
    /// `staggered`: mechanics every `mechanics_every` time units.
    pub strategy: String,
    /// Time between mechanics updates.
    pub mechanics_every: f64,
    /// Mechanics mesh vertices.
    pub mechanics_vertices: usize,
    /// Mechanics dofs.
    pub mechanics_dofs: usize,
    /// Mechanics solves done (the t = 0 ramp counts as one).
    pub mechanics_updates: usize,
    /// Newton iterations over all solves.
    pub newton_iterations: usize,
    /// Newton iterations of the initial load ramp.
    pub initial_newton_iterations: usize,
    /// Least elliptic point of d(σ) at t = 0.
    pub initial_ellipticity: EllipticityRecord,
    /// Least elliptic point over the run.
    pub min_ellipticity: EllipticityRecord,
    /// Seconds in mechanics solves.
    pub mechanics_seconds: f64,
    /// Seconds in the transfers and the reassembly of the diffusion operator.
    pub transfer_seconds: f64,
}

fn coupling_err(e: CouplingError) -> AppError {
    match e {
        CouplingError::Mechanics(m) => classify(m),
        CouplingError::Inverted { .. } => AppError::Inverted(e.to_string()),
        CouplingError::Outside { .. } => AppError::Input(e.to_string()),
    }
}

/// The message of a loss of ellipticity.
pub fn ellipticity_message(t: f64, r: &EllipticityRecord, d1: f64, d2: f64) -> String {
    format!(
        "loss of ellipticity at t = {t}: d(σ) = D0 (I + D1 σ + D2 σσ) with (D1, D2) = ({d1}, {d2}) has eigenvalues ({:.4e}, {:.4e}) at EP element {} (reference position ({:.3}, {:.3})), where σ = [σ11, σ22, σ12] = [{:.4}, {:.4}, {:.4}]",
        r.min_eigenvalue, r.max_eigenvalue, r.element, r.position[0], r.position[1],
        r.stress[0], r.stress[1], r.stress[2]
    )
}

/// Builds the mechanics, solves the initial load ramp and the initial diffusion field.
///
/// # Errors
/// [`AppError::Input`] for bad boundary conditions or (D1, D2) that make d indefinite in the
/// initial loaded state; the mechanics failure classes if the ramp cannot be solved.
pub fn build(s: &Scenario, ep_mesh: &Mesh) -> Result<CoupledSetup, AppError> {
    let m = &s.mechanics;
    let mesh = match m.mesh_h {
        None => ep_mesh.clone(),
        Some(h) => {
            let mut mm = unstructured_rectangle(s.mesh.size[0], s.mesh.size[1], h)
                .map_err(|e| AppError::Input(format!("mechanics.mesh_h: {e}")))?;
            mm.renumber_spatially();
            mm
        }
    };
    let model = m.model();
    let problem = TaylorHood::new(&mesh, &m.bcs(), &model)
        .map_err(|e| AppError::Input(format!("[mechanics] boundary conditions: {e}")))?;
    let linear = newton_linear_params(match m.linear {
        MechanicsLinearSolver::Ldlt => SaddleMethod::Ldlt,
        MechanicsLinearSolver::Lu => SaddleMethod::Lu,
    });
    let mut solver = MechanicsSolver::new(problem, model, m.newton(), linear)
        .map_err(|e| AppError::LinearSolver(format!("mechanics symbolic analysis: {e}")))?;
    let tension = vec![s.electro.ta_init; mesh.n_nodes()];
    let mut state = solver.problem.initial_state(&model);
    let start = Instant::now();
    let mut its = 0;
    for k in 1..=m.load_steps {
        let (s0, s1) = (
            (k - 1) as f64 / m.load_steps as f64,
            k as f64 / m.load_steps as f64,
        );
        let infos = solver
            .solve_increment(&mut state, &tension, (0.0, s0), (0.0, s1))
            .map_err(classify)?;
        its += infos.iter().map(|i| i.iterations).sum::<usize>();
    }
    let mechanics_seconds = start.elapsed().as_secs_f64();
    let [axx, ayy, axy] = s.diffusion.anisotropy;
    let law = StressAssistedDiffusion {
        d0: s.diffusion.d0,
        d1: s.diffusion.d1,
        d2: s.diffusion.d2,
        base: Matrix2::new(axx, axy, axy, ayy),
    };
    let rule = QuadratureRule::triangle(1);
    let n_vertices = mesh.n_nodes();
    let dofs = solver.problem.n_dofs();
    let coupling = MechanicsCoupling::new(solver, mesh, state, tension, law, ep_mesh, rule.clone())
        .map_err(coupling_err)?;
    let mut field = TensorField::constant(ep_mesh, rule, Matrix2::zeros());
    let start = Instant::now();
    let record = coupling
        .stress_to_diffusion(&mut field)
        .map_err(coupling_err)?;
    if !(record.min_eigenvalue > 0.0) {
        return Err(AppError::Input(format!(
            "diffusion.d1/d2: {}; such (D1, D2) are not admissible for this loading (see `mefsim ellipticity`)",
            ellipticity_message(0.0, &record, law.d1, law.d2)
        )));
    }
    let displacement = coupling.displacement_at_ep_nodes();
    Ok(CoupledSetup {
        displacement,
        summary: CouplingSummary {
            strategy: "staggered".into(),
            mechanics_every: s.coupling.mechanics_every,
            mechanics_vertices: n_vertices,
            mechanics_dofs: dofs,
            mechanics_updates: 1,
            newton_iterations: its,
            initial_newton_iterations: its,
            initial_ellipticity: record,
            min_ellipticity: record,
            mechanics_seconds,
            transfer_seconds: start.elapsed().as_secs_f64(),
        },
        coupling,
        field,
        last_time: 0.0,
    })
}

impl CoupledSetup {
    /// One staggered coupling step at time `t`: potential → tension (from the EP Tₐ), mechanics
    /// solve, stress → diffusion into `self.field`. Returns the least elliptic point; the caller
    /// reassembles the EP operator and applies the ellipticity policy.
    ///
    /// # Errors
    /// The mechanics failure classes; [`AppError::Inverted`] for J ≤ 0 at an EP point.
    pub fn update(
        &mut self,
        ep_mesh: &Mesh,
        ta_ep: &[f64],
        t: f64,
    ) -> Result<EllipticityRecord, AppError> {
        let start = Instant::now();
        self.coupling.potential_to_tension(ep_mesh, ta_ep);
        let infos = self
            .coupling
            .solve_mechanics(self.last_time, t)
            .map_err(coupling_err)?;
        self.last_time = t;
        let mid = Instant::now();
        self.summary.mechanics_seconds += (mid - start).as_secs_f64();
        self.summary.mechanics_updates += 1;
        self.summary.newton_iterations += infos.iter().map(|i| i.iterations).sum::<usize>();
        let record = self
            .coupling
            .stress_to_diffusion(&mut self.field)
            .map_err(coupling_err)?;
        if record.min_eigenvalue < self.summary.min_ellipticity.min_eigenvalue {
            self.summary.min_ellipticity = record;
        }
        self.displacement = self.coupling.displacement_at_ep_nodes();
        self.summary.transfer_seconds += mid.elapsed().as_secs_f64();
        Ok(record)
    }
}
