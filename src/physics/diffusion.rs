//! Diffusion laws: the spatial diffusion tensor d as a function of the Cauchy stress σ and of
//! the local fibre direction, and its pull-back to the reference configuration.
//!
//! Paper eq. (2.5): $d(\sigma) = D_0 (I + D_1\sigma + D_2\sigma\sigma)$. The reference-configuration
//! operator uses $\mathbf D = J F^{-1} d F^{-T}$ (Piola pull-back of the flux). With no mechanics
//! F = I and σ = 0, so $\mathbf D = D_0 A$ for the optional constant anisotropy A.
//!
//! Fibred tissue ([`TissueDiffusion`]): the unstressed tensor is
//! $D_t = \sigma_t I + (\sigma_l - \sigma_t) f\otimes f$ with the fibre carried by the deformation,
//! $f = F f_0 / |F f_0|$, and the stress acts on it in one of two ways ([`Combination`]):
//!
//! * multiplicative: $d = D_t^{1/2} (I + D_1\sigma + D_2\sigma\sigma) D_t^{1/2}$;
//! * additive: $d = D_t + D_0 (D_1\sigma + D_2\sigma\sigma)$.
//!
//! Both are the paper's law when σ_l = σ_t = D0. The multiplicative form is a congruence of the
//! paper's factor $M = I + D_1\sigma + D_2\sigma\sigma$ by the invertible $D_t^{1/2}$, so by
//! Sylvester's law of inertia d is positive definite exactly when M is: the paper's ellipticity
//! region (Figure 2a–b) holds unchanged for every fibre field and every σ_l, σ_t > 0. The
//! additive form keeps the stress increment independent of the fibres; its ellipticity depends
//! on the angle between the fibre and the principal stresses. In the reference configuration
//! the unstressed part pulls back in closed form:
//! $J F^{-1} D_t F^{-T} = J\sigma_t C^{-1} + J(\sigma_l - \sigma_t) f_0\otimes f_0 / I_{4f}$,
//! $I_{4f} = f_0\cdot C f_0$.

use nalgebra::{Matrix2, Vector2};

/// A law d(σ) giving the spatial diffusion tensor from the Cauchy stress. The coupling
/// evaluates it at every EP quadrature point in parallel, so it is `Send + Sync`.
pub trait DiffusionLaw: Send + Sync + std::fmt::Debug {
    /// Spatial diffusion tensor d at Cauchy stress `sigma` where the unit fibre direction in the
    /// current configuration is `fibre` (laws of isotropic tissue ignore it).
    fn spatial(&self, sigma: &Matrix2<f64>, fibre: &Vector2<f64>) -> Matrix2<f64>;

    /// The law and its parameters in words, for messages (e.g. a loss of ellipticity).
    fn describe(&self) -> String {
        "d(σ)".into()
    }

    /// The unstressed tensor d(0) pulled back to the reference configuration, J F⁻¹ d(0) F⁻ᵀ,
    /// for the reference fibre `fibre0`: the diffusion the deformation alone produces (the
    /// Piola pull-back of Figure 5). `None` if F is singular.
    fn unstressed_reference(
        &self,
        f: &Matrix2<f64>,
        j: f64,
        fibre0: &Vector2<f64>,
    ) -> Option<Matrix2<f64>> {
        let f_inv = f.try_inverse()?;
        let d = self.spatial(&Matrix2::zeros(), &current_fibre(f, fibre0)?);
        Some(f_inv * d * f_inv.transpose() * j)
    }

    /// Reference-configuration tensor D = J F⁻¹ d(σ, f) F⁻ᵀ with f = F f₀ / |F f₀| for the
    /// reference fibre `fibre0`. Returns `None` if det F ≤ 0.
    fn reference(
        &self,
        f: &Matrix2<f64>,
        sigma: &Matrix2<f64>,
        fibre0: &Vector2<f64>,
    ) -> Option<Matrix2<f64>> {
        piola_pull_back(f, || Some(self.spatial(sigma, &current_fibre(f, fibre0)?)))
    }
}

/// J F⁻¹ d F⁻ᵀ for the spatial tensor `d()`; `None` if det F ≤ 0 or `d()` is `None`.
fn piola_pull_back(
    f: &Matrix2<f64>,
    d: impl FnOnce() -> Option<Matrix2<f64>>,
) -> Option<Matrix2<f64>> {
    let j = f.determinant();
    if j <= 0.0 || !j.is_finite() {
        return None;
    }
    let f_inv = f.try_inverse()?;
    Some(f_inv * d()? * f_inv.transpose() * j)
}

/// The fibre in the current configuration, f = F f₀ / |F f₀|; `None` if F f₀ vanishes or is not
/// finite.
pub fn current_fibre(f: &Matrix2<f64>, fibre0: &Vector2<f64>) -> Option<Vector2<f64>> {
    let ff = f * fibre0;
    let n = ff.norm();
    (n > 0.0 && n.is_finite()).then(|| ff / n)
}

/// The fibre of isotropic tissue, passed where a run has no fibre field (laws of isotropic
/// tissue do not read it).
pub const NO_FIBRE: Vector2<f64> = Vector2::new(1.0, 0.0);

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
    fn spatial(&self, sigma: &Matrix2<f64>, _fibre: &Vector2<f64>) -> Matrix2<f64> {
        (self.base + sigma * self.d1 + sigma * sigma * self.d2) * self.d0
    }

    fn describe(&self) -> String {
        format!(
            "d(σ) = D0 (I + D1 σ + D2 σσ) with (D1, D2) = ({}, {})",
            self.d1, self.d2
        )
    }

    /// D0 J F⁻¹ A F⁻ᵀ (= D0 C⁻¹ for A = I and J = 1).
    fn unstressed_reference(
        &self,
        f: &Matrix2<f64>,
        j: f64,
        _fibre0: &Vector2<f64>,
    ) -> Option<Matrix2<f64>> {
        let f_inv = f.try_inverse()?;
        Some(f_inv * self.base * f_inv.transpose() * (j * self.d0))
    }

    /// The fibre is not read (and not computed).
    fn reference(
        &self,
        f: &Matrix2<f64>,
        sigma: &Matrix2<f64>,
        _fibre0: &Vector2<f64>,
    ) -> Option<Matrix2<f64>> {
        piola_pull_back(f, || Some(self.spatial(sigma, &NO_FIBRE)))
    }
}

/// How the stress acts on the tissue tensor of fibred tissue (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Combination {
    /// d = D_t^½ (I + D1 σ + D2 σσ) D_t^½: elliptic exactly where the paper's law is.
    Multiplicative,
    /// d = D_t + D0 (D1 σ + D2 σσ).
    Additive,
}

/// Stress-assisted diffusion on fibred tissue: the tissue tensor
/// D_t = σ_t I + (σ_l − σ_t) f⊗f with the stress acting by [`Combination`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TissueDiffusion {
    /// σ_l: diffusivity along the fibre (> 0, length²/time).
    pub sigma_l: f64,
    /// σ_t: diffusivity across the fibre (> 0, length²/time).
    pub sigma_t: f64,
    /// D0: the scale of the stress increment of the additive form (unused by the
    /// multiplicative form).
    pub d0: f64,
    /// D1: coefficient of σ.
    pub d1: f64,
    /// D2: coefficient of σσ.
    pub d2: f64,
    /// How the stress combines with D_t.
    pub combination: Combination,
}

impl TissueDiffusion {
    /// D_t = σ_t I + (σ_l − σ_t) f⊗f for the unit fibre `fibre`.
    pub fn tissue(&self, fibre: &Vector2<f64>) -> Matrix2<f64> {
        Matrix2::identity() * self.sigma_t
            + fibre * fibre.transpose() * (self.sigma_l - self.sigma_t)
    }

    /// D_t^½ = √σ_t I + (√σ_l − √σ_t) f⊗f (f is an eigenvector of D_t, f⊥ the other).
    pub fn tissue_sqrt(&self, fibre: &Vector2<f64>) -> Matrix2<f64> {
        let (l, t) = (self.sigma_l.sqrt(), self.sigma_t.sqrt());
        Matrix2::identity() * t + fibre * fibre.transpose() * (l - t)
    }
}

impl DiffusionLaw for TissueDiffusion {
    /// The sums run in the order of [`StressAssistedDiffusion::spatial`], I + D1 σ + D2 σσ from
    /// the left, so that σ_l = σ_t = D0 = 1 (D_t^½ = I and D_t = I exactly, whatever the
    /// fibre) gives the paper's tensor bit for bit; another D0 gives it to round-off (√D0 √D0
    /// and the distributed D0 are rounded differently).
    fn spatial(&self, sigma: &Matrix2<f64>, fibre: &Vector2<f64>) -> Matrix2<f64> {
        match self.combination {
            Combination::Multiplicative => {
                let r = self.tissue_sqrt(fibre);
                r * (Matrix2::identity() + sigma * self.d1 + sigma * sigma * self.d2) * r
            }
            Combination::Additive => {
                self.tissue(fibre)
                    + sigma * (self.d1 * self.d0)
                    + sigma * sigma * (self.d2 * self.d0)
            }
        }
    }

    fn describe(&self) -> String {
        let (l, t) = (self.sigma_l, self.sigma_t);
        let form = match self.combination {
            Combination::Multiplicative => "D_t^1/2 (I + D1 σ + D2 σσ) D_t^1/2".to_string(),
            Combination::Additive => format!("D_t + D0 (D1 σ + D2 σσ) with D0 = {}", self.d0),
        };
        format!(
            "d(σ) = {form}, D_t = σ_t I + (σ_l − σ_t) f⊗f with (σ_l, σ_t) = ({l}, {t}) and (D1, D2) = ({}, {})",
            self.d1, self.d2
        )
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
            .reference(&Matrix2::identity(), &Matrix2::zeros(), &NO_FIBRE)
            .unwrap();
        assert!((d - Matrix2::new(2.0, 0.0, 0.0, 1.0)).norm() < 1e-15);
        // Uniaxial σ = diag(s, 0): d_xx = D0 (1 + D1 s + D2 s²).
        let s = 1.5;
        let d = law.spatial(&Matrix2::new(s, 0.0, 0.0, 0.0), &NO_FIBRE);
        assert!((d[(0, 0)] - 2.0 * (1.0 + 0.3 * s - 0.1 * s * s)).abs() < 1e-14);
        assert!(law
            .reference(
                &Matrix2::new(1.0, 0.0, 0.0, -1.0),
                &Matrix2::zeros(),
                &NO_FIBRE
            )
            .is_none());
        let e = symmetric_eigenvalues(&Matrix2::new(2.0, 1.0, 1.0, 2.0));
        assert!((e[0] - 1.0).abs() < 1e-14 && (e[1] - 3.0).abs() < 1e-14);
    }

    fn tissue(l: f64, t: f64, combination: Combination) -> TissueDiffusion {
        TissueDiffusion {
            sigma_l: l,
            sigma_t: t,
            d0: 1.5,
            d1: -0.04,
            d2: 0.01,
            combination,
        }
    }

    fn unit(angle: f64) -> Vector2<f64> {
        Vector2::new(angle.cos(), angle.sin())
    }

    /// Goal: σ_l = σ_t = D0: both combinations are the paper's law d = D0 (I + D1 σ + D2 σσ)
    /// for any fibre: bit for bit when D0 = 1 (D_t^½ = D_t = I exactly and the sums run in
    /// the paper's order), to round-off otherwise (a few ulps of |d|: √D0 √D0 and the
    /// distributed D0 round differently from the paper's single product by D0).
    #[test]
    fn equal_diffusivities_reduce_to_the_paper() {
        let sigma = Matrix2::new(11.9, -2.0, -2.0, 3.5);
        for d0 in [1.0, 1.5] {
            let paper = StressAssistedDiffusion {
                d0,
                d1: -0.04,
                d2: 0.01,
                base: Matrix2::identity(),
            };
            for c in [Combination::Multiplicative, Combination::Additive] {
                for angle in [0.0, 0.4, 2.0] {
                    let law = TissueDiffusion {
                        d0,
                        ..tissue(d0, d0, c)
                    };
                    let (a, b) = (
                        law.spatial(&sigma, &unit(angle)),
                        paper.spatial(&sigma, &NO_FIBRE),
                    );
                    if d0 == 1.0 {
                        assert_eq!(a, b, "{c:?}, fibre at {angle} rad");
                    } else {
                        assert!((a - b).norm() <= 1e-14 * b.norm(), "{c:?}: {a} vs {b}");
                    }
                }
            }
        }
    }

    /// Along and across the fibre at zero stress: D_t has the eigenvalues σ_l (along f) and σ_t
    /// (across); D_t^½ squares to D_t.
    #[test]
    fn tissue_tensor_has_the_fibre_as_eigenvector() {
        let law = tissue(4.0, 0.25, Combination::Multiplicative);
        let f = unit(0.7);
        let n = Vector2::new(-f.y, f.x);
        let d = law.spatial(&Matrix2::zeros(), &f);
        assert!((d * f - f * 4.0).norm() < 1e-14 && (d * n - n * 0.25).norm() < 1e-14);
        let r = law.tissue_sqrt(&f);
        assert!((r * r - law.tissue(&f)).norm() < 1e-14);
    }

    /// The multiplicative form is elliptic exactly where the paper's factor I + D1 σ + D2 σσ is
    /// (Sylvester's law of inertia), for stresses on both sides of the paper's boundary.
    #[test]
    fn multiplicative_form_keeps_the_papers_ellipticity_region() {
        let law = TissueDiffusion {
            d1: -0.5,
            d2: 0.05,
            ..tissue(9.0, 0.5, Combination::Multiplicative)
        };
        let mut both = [0, 0];
        for k in 0..200 {
            let s = Matrix2::new(
                -5.0 + 0.37 * k as f64 % 20.0,
                0.1 * (k % 7) as f64,
                0.1 * (k % 7) as f64,
                (k % 11) as f64,
            );
            let m = Matrix2::identity() + s * law.d1 + s * s * law.d2;
            let paper = symmetric_eigenvalues(&m)[0] > 0.0;
            let ours = symmetric_eigenvalues(&law.spatial(&s, &unit(0.1 * k as f64)))[0] > 0.0;
            assert_eq!(paper, ours, "stress {s}");
            both[usize::from(paper)] += 1;
        }
        assert!(both[0] > 10 && both[1] > 10, "both sides sampled: {both:?}");
    }

    /// The pull-back of the unstressed tissue tensor in closed form,
    /// J F⁻¹ D_t F⁻ᵀ = J σ_t C⁻¹ + J (σ_l − σ_t) f₀⊗f₀ / (f₀·C f₀), with f = F f₀/|F f₀|.
    #[test]
    fn unstressed_pull_back_matches_closed_form() {
        let law = tissue(3.0, 0.5, Combination::Additive);
        let f = Matrix2::new(1.2, 0.3, -0.1, 0.9);
        let j = f.determinant();
        let f0 = unit(0.3);
        let c = f.transpose() * f;
        let i4 = (f0.transpose() * c * f0)[(0, 0)];
        let want = c.try_inverse().unwrap() * (j * 0.5) + f0 * f0.transpose() * (j * 2.5 / i4);
        let got = law.unstressed_reference(&f, j, &f0).unwrap();
        assert!((got - want).norm() < 1e-13 * want.norm(), "{got} vs {want}");
        let stressed = law.reference(&f, &Matrix2::zeros(), &f0).unwrap();
        assert!((stressed - want).norm() < 1e-13 * want.norm());
    }
}
