//! Stress recovery of a mechanics state for output: element means of F, J, p, σ and S over the
//! quadrature points, their area-weighted averages at the vertices, and the principal values
//! and directions of σ and S (θ with tan 2θ = 2a₁₂/(a₁₁ − a₂₂)).

use super::{Inversion, Mechanics, PointStress};
use crate::physics::diffusion::symmetric_eigenvalues;
use nalgebra::Matrix2;

/// Recovered vertex and cell fields of one state.
#[derive(Debug, Clone)]
pub struct Recovered {
    /// Element means of F, J, p, σ, S (and Tₐ).
    pub cells: Vec<PointStress>,
    /// Displacement at the vertices.
    pub displacement: Vec<[f64; 2]>,
    /// Pressure at the vertices.
    pub pressure: Vec<f64>,
    /// J at the vertices (area-weighted average of element means).
    pub j: Vec<f64>,
    /// Cauchy stress at the vertices (row-major 2×2).
    pub cauchy: Vec<[f64; 4]>,
    /// Second Piola–Kirchhoff stress at the vertices.
    pub pk2: Vec<[f64; 4]>,
    /// Deformation gradient F at the vertices.
    pub grad: Vec<[f64; 4]>,
    /// Principal Cauchy stresses at the vertices (larger first).
    pub principal: [Vec<f64>; 2],
    /// Direction of the larger principal Cauchy stress.
    pub direction: Vec<[f64; 2]>,
    /// Principal values of S.
    pub pk2_principal: [Vec<f64>; 2],
    /// Direction of the larger principal value of S.
    pub pk2_direction: Vec<[f64; 2]>,
}

/// Principal values (larger first) and the direction of the larger one of symmetric 2×2
/// tensors: θ with tan 2θ = 2a₁₂/(a₁₁ − a₂₂).
fn principal(tensors: &[Matrix2<f64>]) -> ([Vec<f64>; 2], Vec<[f64; 2]>) {
    let mut values = [
        Vec::with_capacity(tensors.len()),
        Vec::with_capacity(tensors.len()),
    ];
    let mut direction = Vec::with_capacity(tensors.len());
    for m in tensors {
        let sym = (m + m.transpose()) * 0.5;
        let [l1, l2] = symmetric_eigenvalues(&sym);
        values[0].push(l1.max(l2));
        values[1].push(l1.min(l2));
        let theta = 0.5 * (2.0 * sym[(0, 1)]).atan2(sym[(0, 0)] - sym[(1, 1)]);
        direction.push([theta.cos(), theta.sin()]);
    }
    (values, direction)
}

/// A 2×2 tensor as row-major components.
pub fn flat(m: &Matrix2<f64>) -> [f64; 4] {
    [m[(0, 0)], m[(0, 1)], m[(1, 0)], m[(1, 1)]]
}

/// The vertex and cell fields of the state `x` with active tension `ta`.
///
/// # Errors
/// The first inverted point.
pub fn recover(solver: &Mechanics, x: &[f64], ta: &[f64]) -> Result<Recovered, Inversion> {
    let cells = solver.element_means(x, ta)?;
    let displacement = solver.vertex_displacements(x);
    let pressure = solver.vertex_pressure(x);
    let cell_j: Vec<f64> = cells.iter().map(|c| c.j).collect();
    let j = solver.project_to_vertices(&cell_j);
    let sig: Vec<Matrix2<f64>> =
        solver.project_to_vertices(&cells.iter().map(|c| c.cauchy).collect::<Vec<_>>());
    let pk2: Vec<Matrix2<f64>> =
        solver.project_to_vertices(&cells.iter().map(|c| c.pk2).collect::<Vec<_>>());
    let grad: Vec<Matrix2<f64>> =
        solver.project_to_vertices(&cells.iter().map(|c| c.f).collect::<Vec<_>>());
    let (principal_values, direction) = principal(&sig);
    let (pk2_principal, pk2_direction) = principal(&pk2);
    Ok(Recovered {
        cells,
        displacement,
        pressure,
        j,
        cauchy: sig.iter().map(flat).collect(),
        pk2: pk2.iter().map(flat).collect(),
        grad: grad.iter().map(flat).collect(),
        principal: principal_values,
        direction,
        pk2_principal,
        pk2_direction,
    })
}
