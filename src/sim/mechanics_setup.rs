//! The mechanics solver of a scenario on its mesh: the rectangle of `mechanics.mesh_h` (or the
//! tissue's mesh, chosen by the caller) and the Taylor–Hood or mixed-primal solver of
//! `mechanics.formulation` with its boundary conditions resolved (the paper's eq. (2.3)–(2.4)
//! discretised in `solvers::mechanics`).

use super::error::{InputError, SimError};
use crate::io::config::mechanics::{Formulation, MechanicsConfig, MechanicsLinearSolver};
use crate::io::config::Scenario;
use crate::mesh::{unstructured_rectangle_with_vertices, Mesh};
use crate::solvers::mechanics::mixed_primal::{MixedPrimal, MixedPrimalParams, MixedPrimalSolver};
use crate::solvers::mechanics::Mechanics;
use crate::solvers::mechanics::{newton_linear_params, TaylorHood, TaylorHoodSolver};
use crate::solvers::DirectMethod;

/// The mechanics solver of `mechanics.formulation` on `mesh`, boundary conditions resolved and
/// the symbolic factorisation done.
///
/// # Errors
/// [`InputError::Boundary`] for boundary-condition problems, [`SimError::Symbolic`] if the
/// symbolic analysis fails.
pub fn build_mechanics(
    mesh: &Mesh,
    m: &MechanicsConfig,
    physical_names: &[(i32, i32, String)],
) -> Result<Mechanics, SimError> {
    let bcs = m.bcs_on(physical_names)?;
    let model = m.model();
    let bc_err = InputError::Boundary;
    let sym_err = SimError::Symbolic;
    Ok(match m.formulation {
        Formulation::TaylorHood => {
            let problem = TaylorHood::new(mesh, &bcs, &model).map_err(bc_err)?;
            let linear = newton_linear_params(match m.linear {
                MechanicsLinearSolver::Ldlt => DirectMethod::Ldlt,
                MechanicsLinearSolver::Lu => DirectMethod::Lu,
            });
            let mut solver =
                TaylorHoodSolver::new(problem, model, m.newton(), linear).map_err(sym_err)?;
            solver.reuse_factorization = m.reuse_factorization;
            Mechanics::TaylorHood(solver)
        }
        Formulation::MixedPrimal => {
            let params = MixedPrimalParams {
                penalty: m.interior_penalty,
                exact_incompressibility: model.incompressibility
                    == crate::solvers::mechanics::Incompressibility::Exact,
                ..MixedPrimalParams::default()
            };
            let problem = MixedPrimal::new(mesh, &bcs, params).map_err(bc_err)?;
            let linear = newton_linear_params(DirectMethod::StaticPivotLu);
            Mechanics::MixedPrimal(
                MixedPrimalSolver::new(problem, model, m.newton(), linear).map_err(sym_err)?,
            )
        }
    })
}

/// The mechanics mesh of `mechanics.mesh_h = h`: the scenario's rectangle with its pinned
/// points as vertices, renumbered for locality.
///
/// # Errors
/// [`InputError::MeshGenerator`] naming `mechanics.mesh_h`.
pub fn mechanics_rectangle(s: &Scenario, h: f64) -> Result<Mesh, InputError> {
    let pins: Vec<[f64; 2]> = s.mechanics.pin.iter().map(|p| p.position).collect();
    let mut mesh = unstructured_rectangle_with_vertices(s.mesh.size[0], s.mesh.size[1], h, &pins)
        .map_err(|source| InputError::MeshGenerator {
        key: "mechanics.mesh_h",
        source,
    })?;
    mesh.renumber_spatially();
    Ok(mesh)
}
