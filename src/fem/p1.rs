//! The P1 (linear Lagrange) triangle: basis φ_i = λ_i, constant gradients.
//!
//! ∇λ_i = (1 / 2|T|) (y_j − y_k, x_k − x_j) for (i, j, k) a cyclic permutation of (0, 1, 2).

use crate::mesh::signed_area;
use nalgebra::{Matrix2, Vector2};

/// Geometry of one P1 triangle: area and the constant basis gradients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct P1Triangle {
    /// Area |T| (> 0 for counter-clockwise triangles).
    pub area: f64,
    /// ∇φ_i, i = 0, 1, 2.
    pub gradients: [Vector2<f64>; 3],
}

impl P1Triangle {
    /// Area and gradients of the triangle with vertices `p` (counter-clockwise).
    pub fn new(p: &[[f64; 2]; 3]) -> Self {
        let area = signed_area(p[0], p[1], p[2]);
        let s = 1.0 / (2.0 * area);
        let g = |i: usize| {
            let (j, k) = ((i + 1) % 3, (i + 2) % 3);
            Vector2::new((p[j][1] - p[k][1]) * s, (p[k][0] - p[j][0]) * s)
        };
        Self {
            area,
            gradients: [g(0), g(1), g(2)],
        }
    }

    /// Element stiffness |T| ∇φ_i · D̄ ∇φ_j for the area-averaged tensor D̄ (exact for P1, whose
    /// gradients are constant: ∫_T ∇φ_i·D∇φ_j = ∇φ_i·(∫_T D)∇φ_j).
    pub fn stiffness(&self, d_mean: &Matrix2<f64>) -> [[f64; 3]; 3] {
        let mut k = [[0.0; 3]; 3];
        for i in 0..3 {
            let dg = d_mean * self.gradients[i];
            for j in 0..3 {
                k[i][j] = self.area * dg.dot(&self.gradients[j]);
            }
        }
        k
    }

    /// Gradient of the P1 interpolant with nodal values `u`.
    pub fn gradient(&self, u: [f64; 3]) -> Vector2<f64> {
        self.gradients[0] * u[0] + self.gradients[1] * u[1] + self.gradients[2] * u[2]
    }
}

/// Consistent element mass |T|/12 · [[2,1,1],[1,2,1],[1,1,2]].
pub fn consistent_mass(area: f64) -> [[f64; 3]; 3] {
    let (d, o) = (area / 6.0, area / 12.0);
    [[d, o, o], [o, d, o], [o, o, d]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradients_reproduce_linear_functions_and_sum_to_zero() {
        let p = [[0.3, 0.1], [2.0, 0.5], [0.7, 1.9]];
        let e = P1Triangle::new(&p);
        let f = |x: [f64; 2]| 1.5 * x[0] - 0.25 * x[1] + 3.0;
        let g = e.gradient([f(p[0]), f(p[1]), f(p[2])]);
        assert!((g - Vector2::new(1.5, -0.25)).norm() < 1e-13);
        let s = e.gradients[0] + e.gradients[1] + e.gradients[2];
        assert!(s.norm() < 1e-13);
        let k = e.stiffness(&Matrix2::new(2.0, 0.3, 0.3, 1.0));
        for row in k {
            assert!(
                row.iter().sum::<f64>().abs() < 1e-13,
                "constants are in the kernel"
            );
        }
    }
}
