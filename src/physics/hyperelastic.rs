//! Hyperelasticity at a point: kinematics, the incompressible Mooney–Rivlin law, active stress.
//!
//! Paper eq. (2.4) gives the total Cauchy stress of the incompressible isotropic tissue,
//!
//! $$ σ = 2c_1 b − 2c_2 b^{-1} − p I + T_a I, \qquad b = F F^T, \ J = \det F = 1. $$
//!
//! In the reference configuration (total Lagrangian) the same law is the first Piola–Kirchhoff
//! stress P = J σ F⁻ᵀ. The passive part derives from the strain energy (per unit reference area)
//!
//! $$ W(F) = c_1(\operatorname{tr} C − 2) + c_2(\operatorname{tr} C^{-1} − 2),
//!    \qquad C = F^T F, $$
//!
//! whose derivative is P = 2c₁F − 2c₂F⁻ᵀC⁻¹ (and J σ F⁻ᵀ with σ as above when J = 1). In 2D,
//! Cayley–Hamilton gives tr C⁻¹ = |F|²/J², so W = c₁(|F|² − 2) + c₂(|F|²/J² − 2) and, with the
//! cofactor cof F = J F⁻ᵀ = [[F₂₂, −F₂₁], [−F₁₂, F₁₁]] (linear in F),
//!
//! $$ P = 2c_1 F + 2c_2\left(\frac{F}{J^2} − \frac{|F|^2}{J^3}\operatorname{cof}F\right). $$
//!
//! The pressure and the isotropic active tension enter as −(p − Tₐ) cof F: a purely hydrostatic
//! Tₐ only shifts the pressure, so in the exactly incompressible body it produces **no
//! deformation** (the mechanics returns the same u and σ, with p replaced by p + Tₐ). The
//! optional fibre active stress S_act = Tₐ f₀⊗f₀ (P_act = Tₐ F f₀⊗f₀, energy ½Tₐ f₀·C f₀) does
//! deform the body.
//!
//! Tensors are `Matrix2`; fourth-order tangents ∂P/∂F are 4×4 arrays indexed by the flattened
//! component `2i + j` of F_ij.

use nalgebra::{Matrix2, Vector2};

/// Fourth-order tangent ∂P_ij/∂F_kl as `a[2i + j][2k + l]`.
pub type Tangent = [[f64; 4]; 4];

/// Deformation gradient F = I + ∇u from the displacement gradient (∇u)_ij = ∂u_i/∂X_j.
pub fn deformation_gradient(grad_u: &Matrix2<f64>) -> Matrix2<f64> {
    Matrix2::identity() + grad_u
}

/// J − 1 = tr ∇u + det ∇u (2D), computed without the cancellation of det F − 1 near F = I.
pub fn jacobian_minus_one(grad_u: &Matrix2<f64>) -> f64 {
    grad_u.trace() + grad_u.determinant()
}

/// Cofactor cof F = J F⁻ᵀ (2D: [[F₂₂, −F₂₁], [−F₁₂, F₁₁]]), defined for every F.
pub fn cofactor(f: &Matrix2<f64>) -> Matrix2<f64> {
    Matrix2::new(f[(1, 1)], -f[(1, 0)], -f[(0, 1)], f[(0, 0)])
}

/// Right Cauchy–Green tensor C = FᵀF.
pub fn right_cauchy_green(f: &Matrix2<f64>) -> Matrix2<f64> {
    f.transpose() * f
}

/// Left Cauchy–Green tensor b = F Fᵀ.
pub fn left_cauchy_green(f: &Matrix2<f64>) -> Matrix2<f64> {
    f * f.transpose()
}

/// ∂(cof F)_ij/∂F_kl, a constant (cof is linear in F in 2D).
pub const COFACTOR_DERIVATIVE: Tangent = {
    let mut a = [[0.0; 4]; 4];
    a[0][3] = 1.0; // cof_00 = F_11
    a[1][2] = -1.0; // cof_01 = −F_10
    a[2][1] = -1.0; // cof_10 = −F_01
    a[3][0] = 1.0; // cof_11 = F_00
    a
};

fn flat(m: &Matrix2<f64>) -> [f64; 4] {
    [m[(0, 0)], m[(0, 1)], m[(1, 0)], m[(1, 1)]]
}

/// The deformation is not admissible: J = det F ≤ 0 (an inverted or collapsed point).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("non-positive Jacobian J = {j:.3e} (element inverted)")]
pub struct InvertedError {
    /// The offending J.
    pub j: f64,
}

/// A hyperelastic law W(F) with its first Piola–Kirchhoff stress and tangent.
pub trait HyperelasticMaterial {
    /// Strain energy per unit reference area.
    ///
    /// # Errors
    /// [`InvertedError`] if J ≤ 0.
    fn energy(&self, f: &Matrix2<f64>) -> Result<f64, InvertedError>;
    /// P = ∂W/∂F.
    ///
    /// # Errors
    /// [`InvertedError`] if J ≤ 0.
    fn pk1(&self, f: &Matrix2<f64>) -> Result<Matrix2<f64>, InvertedError>;
    /// P and the tangent ∂P/∂F.
    ///
    /// # Errors
    /// [`InvertedError`] if J ≤ 0.
    fn pk1_and_tangent(&self, f: &Matrix2<f64>) -> Result<(Matrix2<f64>, Tangent), InvertedError>;
}

/// Incompressible Mooney–Rivlin passive law (paper eq. 2.4; c₁ = 6, c₂ = 2 in Table 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MooneyRivlin {
    /// c₁ (stress units).
    pub c1: f64,
    /// c₂ (stress units).
    pub c2: f64,
}

impl Default for MooneyRivlin {
    fn default() -> Self {
        Self { c1: 6.0, c2: 2.0 }
    }
}

impl MooneyRivlin {
    /// Pressure of the stress-free reference state, 2(c₁ − c₂): σ(F = I) = 0 needs p = 2(c₁ − c₂).
    pub fn rest_pressure(&self) -> f64 {
        2.0 * (self.c1 - self.c2)
    }

    /// Cauchy stress of the homogeneous incompressible uniaxial stretch λ along x with the lateral
    /// faces free: σ₁₁ = 2(c₁ + c₂)(λ² − λ⁻²), σ₂₂ = σ₁₂ = 0 (Ogden, Non-linear elastic
    /// deformations, §5.3; F = diag(λ, 1/λ)).
    pub fn uniaxial_cauchy_stress(&self, lambda: f64) -> f64 {
        2.0 * (self.c1 + self.c2) * (lambda * lambda - 1.0 / (lambda * lambda))
    }
}

fn checked_j(f: &Matrix2<f64>) -> Result<f64, InvertedError> {
    let j = f.determinant();
    if j > 0.0 {
        Ok(j)
    } else {
        Err(InvertedError { j })
    }
}

impl HyperelasticMaterial for MooneyRivlin {
    fn energy(&self, f: &Matrix2<f64>) -> Result<f64, InvertedError> {
        let j = checked_j(f)?;
        let n2 = f.norm_squared();
        Ok(self.c1 * (n2 - 2.0) + self.c2 * (n2 / (j * j) - 2.0))
    }

    fn pk1(&self, f: &Matrix2<f64>) -> Result<Matrix2<f64>, InvertedError> {
        let j = checked_j(f)?;
        let n2 = f.norm_squared();
        let cof = cofactor(f);
        Ok(f * (2.0 * self.c1) + (f / (j * j) - cof * (n2 / (j * j * j))) * (2.0 * self.c2))
    }

    fn pk1_and_tangent(&self, f: &Matrix2<f64>) -> Result<(Matrix2<f64>, Tangent), InvertedError> {
        let j = checked_j(f)?;
        let n2 = f.norm_squared();
        let cof = cofactor(f);
        let (j2, j3, j4) = (j * j, j * j * j, j * j * j * j);
        let p = f * (2.0 * self.c1) + (f / j2 - cof * (n2 / j3)) * (2.0 * self.c2);
        let (ff, cf) = (flat(f), flat(&cof));
        let mut a = [[0.0; 4]; 4];
        for r in 0..4 {
            for s in 0..4 {
                let id = if r == s { 1.0 } else { 0.0 };
                a[r][s] = 2.0 * self.c1 * id
                    + self.c2
                        * (2.0 * id / j2
                            - 4.0 * (ff[r] * cf[s] + cf[r] * ff[s]) / j3
                            - 2.0 * n2 * COFACTOR_DERIVATIVE[r][s] / j3
                            + 6.0 * n2 * cf[r] * cf[s] / j4);
            }
        }
        Ok((p, a))
    }
}

/// How the active tension Tₐ enters the stress.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ActiveStress {
    /// Paper eq. (2.4): + Tₐ I in σ, i.e. P_act = Tₐ cof F (absorbed by p when J = 1).
    Isotropic,
    /// Along the reference fibre f₀ (unit): S_act = Tₐ f₀⊗f₀, P_act = Tₐ F f₀⊗f₀.
    Fibre(Vector2<f64>),
}

impl ActiveStress {
    /// Active first Piola–Kirchhoff stress for tension `ta`.
    pub fn pk1(&self, f: &Matrix2<f64>, ta: f64) -> Matrix2<f64> {
        match self {
            Self::Isotropic => cofactor(f) * ta,
            Self::Fibre(f0) => f * (f0 * f0.transpose()) * ta,
        }
    }

    /// Adds ∂P_act/∂F to `a`.
    pub fn add_tangent(&self, ta: f64, a: &mut Tangent) {
        match self {
            Self::Isotropic => {
                for r in 0..4 {
                    for s in 0..4 {
                        a[r][s] += ta * COFACTOR_DERIVATIVE[r][s];
                    }
                }
            }
            Self::Fibre(f0) => {
                // ∂(F f₀⊗f₀)_ij/∂F_kl = δ_ik (f₀)_l (f₀)_j.
                for i in 0..2 {
                    for jj in 0..2 {
                        for l in 0..2 {
                            a[2 * i + jj][2 * i + l] += ta * f0[l] * f0[jj];
                        }
                    }
                }
            }
        }
    }
}

/// Cauchy stress σ = P Fᵀ / J.
pub fn cauchy_from_pk1(p: &Matrix2<f64>, f: &Matrix2<f64>) -> Matrix2<f64> {
    p * f.transpose() / f.determinant()
}

/// Second Piola–Kirchhoff stress S = F⁻¹ P (symmetric for a frame-indifferent law).
pub fn pk2_from_pk1(p: &Matrix2<f64>, f: &Matrix2<f64>) -> Matrix2<f64> {
    cofactor(f).transpose() * p / f.determinant()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_f() -> Vec<Matrix2<f64>> {
        vec![
            Matrix2::identity(),
            Matrix2::new(1.2, 0.0, 0.0, 1.0 / 1.2),
            Matrix2::new(1.1, 0.3, -0.2, 0.95),
            Matrix2::new(0.7, -0.4, 0.25, 1.6),
        ]
    }

    /// P = ∂W/∂F by central differences. Step 1e-6 on O(1) entries: truncation O(h²) ≈ 1e-12,
    /// rounding ≈ ε·W/h ≈ 1e-9 relative; 1e-7 is a safe bound on the relative error.
    #[test]
    fn pk1_is_energy_derivative() {
        let m = MooneyRivlin::default();
        let h = 1e-6;
        for f in sample_f() {
            let p = m.pk1(&f).unwrap();
            for i in 0..2 {
                for j in 0..2 {
                    let mut fp = f;
                    fp[(i, j)] += h;
                    let mut fm = f;
                    fm[(i, j)] -= h;
                    let fd = (m.energy(&fp).unwrap() - m.energy(&fm).unwrap()) / (2.0 * h);
                    assert!(
                        (fd - p[(i, j)]).abs() <= 1e-7 * (1.0 + p.norm()),
                        "{fd} {p}"
                    );
                }
            }
        }
    }

    /// Tangent = ∂P/∂F by central differences (same step and bound as above), for the passive
    /// law and both active-stress variants.
    #[test]
    fn tangent_is_stress_derivative() {
        let m = MooneyRivlin { c1: 6.0, c2: 2.0 };
        let h = 1e-6;
        let actives = [
            ActiveStress::Isotropic,
            ActiveStress::Fibre(Vector2::new(0.6, 0.8)),
        ];
        for f in sample_f() {
            for act in actives {
                let ta = 1.7;
                let (_, mut a) = m.pk1_and_tangent(&f).unwrap();
                act.add_tangent(ta, &mut a);
                let total = |g: &Matrix2<f64>| m.pk1(g).unwrap() + act.pk1(g, ta);
                for k in 0..2 {
                    for l in 0..2 {
                        let mut fp = f;
                        fp[(k, l)] += h;
                        let mut fm = f;
                        fm[(k, l)] -= h;
                        let d = (total(&fp) - total(&fm)) / (2.0 * h);
                        for i in 0..2 {
                            for j in 0..2 {
                                let exact = a[2 * i + j][2 * k + l];
                                assert!(
                                    (d[(i, j)] - exact).abs() <= 1e-7 * (1.0 + exact.abs()),
                                    "{act:?} ∂P{i}{j}/∂F{k}{l}: fd {} vs {exact}",
                                    d[(i, j)]
                                );
                            }
                        }
                    }
                }
            }
        }
    }

    /// With J = 1, JσF⁻ᵀ from eq. (2.4) equals P − p cof F: the 2D energy reproduces the paper's
    /// Cauchy stress 2c₁b − 2c₂b⁻¹ exactly (to rounding), and the uniaxial formula follows with
    /// the lateral-traction-free pressure.
    #[test]
    fn matches_paper_cauchy_stress_and_uniaxial_formula() {
        let m = MooneyRivlin::default();
        let f: Matrix2<f64> = Matrix2::new(1.3, 0.4, 0.1, (1.0 + 0.4 * 0.1) / 1.3); // det = 1
        assert!((f.determinant() - 1.0).abs() < 1e-14);
        let b = left_cauchy_green(&f);
        let sigma_paper = b * (2.0 * m.c1) - b.try_inverse().unwrap() * (2.0 * m.c2);
        let sigma = cauchy_from_pk1(&m.pk1(&f).unwrap(), &f);
        assert!((sigma - sigma_paper).norm() < 1e-12);
        let l = 1.2;
        let f = Matrix2::new(l, 0.0, 0.0, 1.0 / l);
        let s = cauchy_from_pk1(&m.pk1(&f).unwrap(), &f);
        let p = s[(1, 1)]; // makes σ₂₂ = 0
        assert!((s[(0, 0)] - p - m.uniaxial_cauchy_stress(l)).abs() < 1e-12);
        assert!(
            (cauchy_from_pk1(&m.pk1(&Matrix2::identity()).unwrap(), &Matrix2::identity())
                - Matrix2::identity() * m.rest_pressure())
            .norm()
                < 1e-14
        );
    }

    /// J ≤ 0 is an error value, never a NaN; J − 1 has no cancellation for tiny ∇u.
    #[test]
    fn inversion_is_an_error_and_jm1_is_accurate() {
        let m = MooneyRivlin::default();
        assert!(m.pk1(&Matrix2::new(-1.0, 0.0, 0.0, 1.0)).is_err());
        assert!(m.energy(&Matrix2::zeros()).is_err());
        let g = Matrix2::new(1e-12, 0.0, 0.0, 2e-12);
        // tr + det = 3e-12 + 2e-24 exactly representable to ~1e-28; det F − 1 would be off by 1e-16.
        assert!((jacobian_minus_one(&g) - 3e-12).abs() < 1e-23);
        let s = pk2_from_pk1(&m.pk1(&sample_f()[2]).unwrap(), &sample_f()[2]);
        assert!((s[(0, 1)] - s[(1, 0)]).abs() < 1e-12);
    }
}
