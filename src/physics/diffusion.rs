//! Diffusion laws: the spatial diffusion tensor d as a function of the Cauchy stress σ, and its
//! pull-back to the reference configuration.
//!
//! Paper eq. (2.5): $d(\sigma) = D_0 (I + D_1\sigma + D_2\sigma\sigma)$. The reference-configuration
//! operator uses $\mathbf D = J F^{-1} d F^{-T}$ (Piola pull-back of the flux). With no mechanics
//! F = I and σ = 0, so $\mathbf D = D_0 A$ for the optional constant anisotropy A.

use nalgebra::Matrix2;

/// A law d(σ) giving the spatial diffusion tensor from the Cauchy stress. The coupling
/// evaluates it at every EP quadrature point in parallel, so it is `Send + Sync`.
pub trait DiffusionLaw: Send + Sync + std::fmt::Debug {
    /// Spatial diffusion tensor d at Cauchy stress `sigma`.
    fn spatial(&self, sigma: &Matrix2<f64>) -> Matrix2<f64>;

    /// The law and its parameters in words, for messages (e.g. a loss of ellipticity).
    fn describe(&self) -> String {
        "d(σ)".into()
    }

    /// The unstressed tensor d(0) pulled back to the reference configuration, J F⁻¹ d(0) F⁻ᵀ:
    /// the diffusion the deformation alone produces (the Piola pull-back of Figure 5).
    /// `None` if F is singular.
    fn unstressed_reference(&self, f: &Matrix2<f64>, j: f64) -> Option<Matrix2<f64>> {
        let f_inv = f.try_inverse()?;
        Some(f_inv * self.spatial(&Matrix2::zeros()) * f_inv.transpose() * j)
    }

    /// Reference-configuration tensor D = J F⁻¹ d(σ) F⁻ᵀ. Returns `None` if det F ≤ 0.
    fn reference(&self, f: &Matrix2<f64>, sigma: &Matrix2<f64>) -> Option<Matrix2<f64>> {
        let j = f.determinant();
        if j <= 0.0 || !j.is_finite() {
            return None;
        }
        let f_inv = f.try_inverse()?;
        Some(f_inv * self.spatial(sigma) * f_inv.transpose() * j)
    }
}

/// The paper's stress-assisted diffusion d = D0 (A + D1 σ + D2 σσ); A is a constant symmetric
/// base anisotropy (the identity in the paper).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StressAssistedDiffusion {
    /// D0 (> 0).
    pub d0: f64,
    /// D1: coefficient of σ.
    pub d1: f64,
    /// D2: coefficient of σσ.
    pub d2: f64,
    /// Base anisotropy A (symmetric positive definite; identity in the paper).
    pub base: Matrix2<f64>,
}

impl DiffusionLaw for StressAssistedDiffusion {
    fn spatial(&self, sigma: &Matrix2<f64>) -> Matrix2<f64> {
        (self.base + sigma * self.d1 + sigma * sigma * self.d2) * self.d0
    }

    fn describe(&self) -> String {
        format!(
            "d(σ) = D0 (I + D1 σ + D2 σσ) with (D1, D2) = ({}, {})",
            self.d1, self.d2
        )
    }

    /// D0 J F⁻¹ A F⁻ᵀ (= D0 C⁻¹ for A = I and J = 1).
    fn unstressed_reference(&self, f: &Matrix2<f64>, j: f64) -> Option<Matrix2<f64>> {
        let f_inv = f.try_inverse()?;
        Some(f_inv * self.base * f_inv.transpose() * (j * self.d0))
    }
}

/// Eigenvalues (ascending) of a symmetric 2×2 matrix (uses the symmetric part).
pub fn symmetric_eigenvalues(m: &Matrix2<f64>) -> [f64; 2] {
    let (a, b, c) = (m[(0, 0)], 0.5 * (m[(0, 1)] + m[(1, 0)]), m[(1, 1)]);
    let mean = 0.5 * (a + c);
    let rad = (0.5 * (a - c)).hypot(b);
    [mean - rad, mean + rad]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identity_deformation_and_zero_stress_give_d0_times_base() {
        let law = StressAssistedDiffusion {
            d0: 2.0,
            d1: 0.3,
            d2: -0.1,
            base: Matrix2::new(1.0, 0.0, 0.0, 0.5),
        };
        let d = law
            .reference(&Matrix2::identity(), &Matrix2::zeros())
            .unwrap();
        assert!((d - Matrix2::new(2.0, 0.0, 0.0, 1.0)).norm() < 1e-15);
        // Uniaxial σ = diag(s, 0): d_xx = D0 (1 + D1 s + D2 s²).
        let s = 1.5;
        let d = law.spatial(&Matrix2::new(s, 0.0, 0.0, 0.0));
        assert!((d[(0, 0)] - 2.0 * (1.0 + 0.3 * s - 0.1 * s * s)).abs() < 1e-14);
        assert!(law
            .reference(&Matrix2::new(1.0, 0.0, 0.0, -1.0), &Matrix2::zeros())
            .is_none());
        let e = symmetric_eigenvalues(&Matrix2::new(2.0, 1.0, 1.0, 2.0));
        assert!((e[0] - 1.0).abs() < 1e-14 && (e[1] - 3.0).abs() < 1e-14);
    }
}
