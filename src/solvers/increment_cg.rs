//! Conjugate gradient for the diffusion increment of the semi-implicit monodomain step.
//!
//! The step (M + Δt K) Vⁿ⁺¹ = M V* is solved for the increment d = Vⁿ⁺¹ − V*,
//!
//! $$ (M + \Delta t K)\, d = -\Delta t\, K V^*, $$
//!
//! which is the same equation (subtract (M + Δt K) V* from both sides) but needs no product
//! with M for the right-hand side, and whose unknown is small: the predictor of the first
//! iterate (an extrapolation of the previous increments, formed by the caller) is already
//! close, and rounding in the operator values perturbs d, not V. Two consequences are used:
//!
//! * **K V\* in difference form**, (K V*)_i = Σ_j K_ij (V*_j − V*_i). This is exact because the
//!   rows of the P1 stiffness sum to zero (Σ_j ∇φ_j = 0), and it stays exact when the values are
//!   rounded: a uniform V* gives zero, so rounding K never acts as a source on resting tissue.
//! * **Operator values in single precision** are possible (`IncrementCg<f32>`, accumulated in
//!   double): the CG then solves (M + Δt K)~ d = −Δt K~ V* exactly (to its tolerance) for
//!   matrices whose entries are within 6e-8 relative of the assembled ones, a relative
//!   perturbation of that size in d, far below the scheme's error, for two thirds of the matrix
//!   traffic of a product. `IncrementCg<f64>` is the default; on the 2-core development machine
//!   the two run at the same speed (the step is compute-bound there).
//!
//! Every pass is fused: one sweep forms the right-hand side, the initial residual, the
//! preconditioned residual and its dot products; each iteration is the product (with pᵀAp), one
//! update pass (x, r and the dot products) and the new search direction. Dot products are summed
//! per chunk of rows and the chunk sums added in index order, so the iteration is bitwise the same
//! for any number of threads (resumed runs continue bitwise).

use super::linear::{cg_iterate, sum2, CgError, CgInfo, CgParams, CgWork, CG_CHUNK};
use crate::fem::{MatrixValue, SparsityPattern};
use rayon::prelude::*;

const CHUNK: usize = CG_CHUNK;

/// Jacobi-preconditioned CG for (M + Δt K) d = −Δt K V*, with the operator stored as `T`.
#[derive(Debug, Clone)]
pub struct IncrementCg<T> {
    /// Tolerances: ‖r‖₂ ≤ max(rel_tol · scale, abs_tol), `scale` given to [`Self::solve`].
    pub params: CgParams,
    stiffness: Vec<T>,
    system: Vec<T>,
    inv_diag: Vec<T>,
    work: CgWork,
}

impl<T: MatrixValue> IncrementCg<T> {
    /// Work space for a pattern with `n` rows and `nnz` entries.
    pub fn new(n: usize, nnz: usize, params: CgParams) -> Self {
        Self {
            params,
            stiffness: vec![T::default(); nnz],
            system: vec![T::default(); nnz],
            inv_diag: vec![T::default(); n],
            work: CgWork::new(n),
        }
    }

    /// Stores K and A = M + Δt K (both in the pattern's order) and the Jacobi preconditioner.
    ///
    /// # Panics
    /// If the lengths differ from those given to [`Self::new`].
    pub fn set_operator(&mut self, pattern: &SparsityPattern, stiffness: &[f64], system: &[f64]) {
        assert!(stiffness.len() == self.stiffness.len());
        for (s, &k) in self.stiffness.iter_mut().zip(stiffness) {
            *s = T::from_f64(k);
        }
        self.set_system(pattern, system);
    }

    /// Stores A = M + Δt K for a new Δt (K unchanged since [`Self::set_operator`]) and its
    /// Jacobi preconditioner.
    ///
    /// # Panics
    /// If the length differs from the one given to [`Self::new`].
    pub fn set_system(&mut self, pattern: &SparsityPattern, system: &[f64]) {
        assert!(system.len() == self.system.len());
        for (s, &a) in self.system.iter_mut().zip(system) {
            *s = T::from_f64(a);
        }
        for (d, &k) in self.inv_diag.iter_mut().zip(&pattern.diag) {
            let a = self.system[k as usize].get();
            *d = T::from_f64(if a > 0.0 { 1.0 / a } else { 1.0 });
        }
    }

    /// Solves (M + Δt K) d = −Δt K V* starting from the predictor in `x`; returns with d in `x`.
    /// `scale` sets the residual target rel_tol · scale (the caller passes a norm of M V*, so
    /// that the target is the one of the undivided system).
    ///
    /// # Errors
    /// [`CgError`] on non-convergence or breakdown; `x` then holds the last iterate.
    ///
    /// # Panics
    /// If a length differs from the pattern's.
    pub fn solve(
        &mut self,
        pattern: &SparsityPattern,
        dt: f64,
        v_star: &[f64],
        scale: f64,
        x: &mut [f64],
    ) -> Result<CgInfo, CgError> {
        let n = pattern.n;
        assert!(v_star.len() == n && x.len() == n && self.work.r.len() == n);
        let (k, a, inv_d) = (&self.stiffness, &self.system, &self.inv_diag);
        let (row_ptr, col_idx) = (&pattern.row_ptr, &pattern.col_idx);
        // r = −Δt K V* − A x, p = z = D⁻¹ r, and rᵀz, rᵀr, in one sweep.
        {
            let x: &[f64] = x;
            let w = &mut self.work;
            w.r.par_chunks_mut(CHUNK)
                .zip(w.p.par_chunks_mut(CHUNK))
                .enumerate()
                .map(|(c, (r, p))| {
                    let mut acc = (0.0, 0.0);
                    for l in 0..r.len() {
                        let i = c * CHUNK + l;
                        let (s, e) = (row_ptr[i] as usize, row_ptr[i + 1] as usize);
                        let vi = v_star[i];
                        let (mut kv, mut ax) = (0.0, 0.0);
                        for ((&j, kij), aij) in col_idx[s..e].iter().zip(&k[s..e]).zip(&a[s..e]) {
                            let j = j as usize;
                            kv += kij.get() * (v_star[j] - vi);
                            ax += aij.get() * x[j];
                        }
                        let ri = -dt * kv - ax;
                        let zi = ri * inv_d[i].get();
                        r[l] = ri;
                        p[l] = zi;
                        acc.0 += ri * zi;
                        acc.1 += ri * ri;
                    }
                    acc
                })
                .collect_into_vec(&mut w.partials2);
        }
        let rz_rr = sum2(&self.work.partials2);
        let target = (self.params.rel_tol * scale).max(self.params.abs_tol);
        cg_iterate(
            pattern,
            a,
            inv_d,
            x,
            &mut self.work,
            rz_rr,
            target,
            self.params.max_iter,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solvers::linear::mass_and_stiffness;
    use crate::solvers::SparseCholesky;
    use nalgebra::Matrix2;

    /// The increment solve reproduces the direct solve of (M + Δt K) V = M V*, in double and in
    /// single precision, and a uniform V* gives exactly d = 0 in both.
    #[test]
    fn increment_solve_matches_the_direct_solve_of_the_full_system() {
        let (m, p, mass, k) = mass_and_stiffness(6.0, 4.0, 0.3, Matrix2::new(2.0, 0.3, 0.3, 0.5));
        let dt = 0.05;
        let a: Vec<f64> = mass.iter().zip(&k).map(|(m, k)| m + dt * k).collect();
        let v_star: Vec<f64> = m
            .points
            .iter()
            .map(|q| (-(q[0] - 3.0).powi(2) - (q[1] - 2.0).powi(2)).exp())
            .collect();
        let mut reference = vec![0.0; p.n];
        p.mul_vec(&mass, &v_star, &mut reference);
        let scale = reference.iter().map(|b| b * b).sum::<f64>().sqrt();
        let mut chol = SparseCholesky::new(&p).unwrap();
        chol.factorize(&p, &a).unwrap();
        chol.solve_in_place(&mut reference);
        let params = CgParams {
            rel_tol: 1e-12,
            ..CgParams::default()
        };
        // Single precision: the operator is perturbed by ≤ 6e-8 relative, which moves d (of size
        // ~1e-2 here) by about that relative amount; 1e-7 absolute leaves a factor ~10 of margin.
        for (tol, single) in [(1e-11, false), (1e-7, true)] {
            let mut x = vec![0.0; p.n];
            let info = if single {
                let mut cg = IncrementCg::<f32>::new(p.n, p.nnz(), params);
                cg.set_operator(&p, &k, &a);
                cg.solve(&p, dt, &v_star, scale, &mut x).unwrap()
            } else {
                let mut cg = IncrementCg::<f64>::new(p.n, p.nnz(), params);
                cg.set_operator(&p, &k, &a);
                cg.solve(&p, dt, &v_star, scale, &mut x).unwrap()
            };
            let err = (0..p.n)
                .map(|i| (v_star[i] + x[i] - reference[i]).abs())
                .fold(0.0, f64::max);
            assert!(err < tol, "single {single}: error {err} after {info:?}");
            assert!(info.iterations > 0);
        }
        let uniform = vec![0.7; p.n];
        let mut cg = IncrementCg::<f32>::new(p.n, p.nnz(), params);
        cg.set_operator(&p, &k, &a);
        let mut x = vec![0.0; p.n];
        let info = cg.solve(&p, dt, &uniform, 1.0, &mut x).unwrap();
        assert_eq!(info.iterations, 0);
        assert!(x.iter().all(|&d| d == 0.0));
    }
}
