//! Symmetric quadrature rules on the reference triangle (Strang–Fix / Dunavant).
//!
//! Points are barycentric coordinates (λ0, λ1, λ2); weights sum to 1 and are scaled by the
//! triangle area |T| at use. A rule of degree p integrates every polynomial of degree ≤ p exactly.

/// A quadrature rule on triangles.
#[derive(Debug, Clone, PartialEq)]
pub struct QuadratureRule {
    /// Polynomial degree integrated exactly.
    pub degree: usize,
    /// Barycentric coordinates of the points.
    pub points: Vec<[f64; 3]>,
    /// Weights, Σ = 1.
    pub weights: Vec<f64>,
}

fn orbit3(a: f64, w: f64, pts: &mut Vec<[f64; 3]>, ws: &mut Vec<f64>) {
    let b = 1.0 - 2.0 * a;
    for p in [[b, a, a], [a, b, a], [a, a, b]] {
        pts.push(p);
        ws.push(w);
    }
}

impl QuadratureRule {
    /// The cheapest rule of the table exact for degree `degree` (1, 2, 4 or 5; 3 uses 4).
    ///
    /// # Panics
    /// Never for degree ≤ 5; degrees above 5 are clamped to the 7-point degree-5 rule.
    pub fn triangle(degree: usize) -> Self {
        let (mut points, mut weights) = (Vec::new(), Vec::new());
        let degree = match degree {
            0 | 1 => {
                points.push([1.0 / 3.0; 3]);
                weights.push(1.0);
                1
            }
            2 => {
                orbit3(1.0 / 6.0, 1.0 / 3.0, &mut points, &mut weights);
                2
            }
            3 | 4 => {
                // Dunavant (1985), 6 points, degree 4.
                orbit3(
                    0.445_948_490_915_965,
                    0.223_381_589_678_011,
                    &mut points,
                    &mut weights,
                );
                orbit3(
                    0.091_576_213_509_771,
                    0.109_951_743_655_322,
                    &mut points,
                    &mut weights,
                );
                4
            }
            _ => {
                // Dunavant (1985), 7 points, degree 5.
                points.push([1.0 / 3.0; 3]);
                weights.push(0.225);
                orbit3(
                    0.470_142_064_105_115,
                    0.132_394_152_788_506,
                    &mut points,
                    &mut weights,
                );
                orbit3(
                    0.101_286_507_323_456,
                    0.125_939_180_544_827,
                    &mut points,
                    &mut weights,
                );
                5
            }
        };
        Self {
            degree,
            points,
            weights,
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.weights.len()
    }

    /// True when the rule has no points (never for rules built by [`Self::triangle`]).
    pub fn is_empty(&self) -> bool {
        self.weights.is_empty()
    }

    /// Physical position of point `q` in the triangle with vertices `p`.
    pub fn position(&self, q: usize, p: &[[f64; 2]; 3]) -> [f64; 2] {
        let l = self.points[q];
        [
            l[0] * p[0][0] + l[1] * p[1][0] + l[2] * p[2][0],
            l[0] * p[0][1] + l[1] * p[1][1] + l[2] * p[2][1],
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// (1/|T|) ∫_T λ0^a λ1^b λ2^c = 2 a! b! c! / (a+b+c+2)!  (exact formula).
    fn exact(a: u32, b: u32, c: u32) -> f64 {
        let f = |n: u32| (1..=n).map(f64::from).product::<f64>();
        2.0 * f(a) * f(b) * f(c) / f(a + b + c + 2)
    }

    #[test]
    fn rules_integrate_monomials_of_their_degree_exactly() {
        for deg in [1, 2, 4, 5] {
            let r = QuadratureRule::triangle(deg);
            assert!((r.weights.iter().sum::<f64>() - 1.0).abs() < 1e-14);
            for a in 0..=deg as u32 {
                for b in 0..=(deg as u32 - a) {
                    let c = deg as u32 - a - b;
                    let q: f64 = r
                        .points
                        .iter()
                        .zip(&r.weights)
                        .map(|(l, w)| {
                            w * l[0].powi(a as i32) * l[1].powi(b as i32) * l[2].powi(c as i32)
                        })
                        .sum();
                    // Weights are relative to |T|: Σ w λ^α = (1/|T|) ∫_T λ^α; the Dunavant
                    // tables are given to 15 digits, hence 1e-12.
                    assert!(
                        (q - exact(a, b, c)).abs() < 1e-12,
                        "deg {deg} ({a},{b},{c})"
                    );
                }
            }
        }
    }
}
