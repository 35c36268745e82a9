//! Linear solvers for symmetric positive-definite sparse matrices stored in a
//! [`SparsityPattern`](crate::fem::SparsityPattern).
//!
//! [`SparseCholesky`] wraps faer's low-level API: the AMD ordering and supernodal symbolic
//! factorisation are computed once per pattern; [`SparseCholesky::factorize`] recomputes only the
//! numeric factor into a reused buffer (needed each step once the diffusion tensor follows the
//! stress), and [`SparseCholesky::solve_in_place`] uses a preallocated workspace.
//! [`ConjugateGradient`] is Jacobi-preconditioned CG with preallocated vectors; for M + Δt K at
//! the time steps of interest it converges in a handful of iterations.

use crate::fem::{MatrixValue, SparsityPattern};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky,
    SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};
use rayon::prelude::*;

/// Failure of a direct solver.
#[derive(Debug, thiserror::Error)]
pub enum LinearSolverError {
    /// The symbolic analysis failed (out of memory or an invalid pattern).
    #[error("sparse Cholesky symbolic analysis failed: {0}")]
    Symbolic(String),
    /// The matrix is not numerically positive definite.
    #[error("sparse Cholesky failed: matrix is not positive definite (pivot {pivot})")]
    NotPositiveDefinite {
        /// Index (in the permuted ordering) of the failing pivot.
        pivot: usize,
    },
}

/// Sparse Cholesky factorisation A = L Lᵀ with reusable symbolic analysis.
pub struct SparseCholesky {
    symbolic: SymbolicCholesky<u32>,
    l_values: Vec<f64>,
    factor_buffer: MemBuffer,
    solve_buffer: MemBuffer,
    factorized: bool,
}

impl std::fmt::Debug for SparseCholesky {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SparseCholesky")
            .field("n", &self.symbolic.nrows())
            .field("nnz_l", &self.l_values.len())
            .finish()
    }
}

fn symbolic_ref(p: &SparsityPattern) -> SymbolicSparseColMatRef<'_, u32> {
    SymbolicSparseColMatRef::new_checked(p.n, p.n, &p.row_ptr, None, &p.col_idx)
}

impl SparseCholesky {
    /// Symbolic analysis (AMD ordering, supernodal structure) of the pattern.
    ///
    /// # Errors
    /// [`LinearSolverError::Symbolic`] if faer fails (e.g. out of memory).
    pub fn new(pattern: &SparsityPattern) -> Result<Self, LinearSolverError> {
        let symbolic = factorize_symbolic_cholesky(
            symbolic_ref(pattern),
            Side::Lower,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams::default(),
        )
        .map_err(|e| LinearSolverError::Symbolic(format!("{e:?}")))?;
        let par = Par::Seq;
        let factor_req = symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default());
        let solve_req = symbolic.solve_in_place_scratch::<f64>(1, par);
        Ok(Self {
            l_values: vec![0.0; symbolic.len_val()],
            factor_buffer: MemBuffer::new(factor_req),
            solve_buffer: MemBuffer::new(StackReq::or(solve_req, StackReq::empty())),
            symbolic,
            factorized: false,
        })
    }

    /// Number of stored entries of L.
    pub fn nnz_factor(&self) -> usize {
        self.l_values.len()
    }

    /// Numeric factorisation of the matrix with `values` in `pattern` (the pattern given to
    /// [`Self::new`]); reuses the symbolic analysis and the factor storage.
    ///
    /// # Errors
    /// [`LinearSolverError::NotPositiveDefinite`] when a pivot is not positive.
    pub fn factorize(
        &mut self,
        pattern: &SparsityPattern,
        values: &[f64],
    ) -> Result<(), LinearSolverError> {
        self.factorized = false;
        let a = SparseColMatRef::new(symbolic_ref(pattern), values);
        self.symbolic
            .factorize_numeric_llt(
                &mut self.l_values,
                a,
                Side::Lower,
                LltRegularization::default(),
                Par::Seq,
                MemStack::new(&mut self.factor_buffer),
                Default::default(),
            )
            .map_err(|e| match e {
                faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index } => {
                    LinearSolverError::NotPositiveDefinite { pivot: index }
                }
            })?;
        self.factorized = true;
        Ok(())
    }

    /// Solves A x = b in place (`rhs` holds b on entry, x on return).
    ///
    /// # Panics
    /// If called before a successful [`Self::factorize`] or with a wrong length.
    pub fn solve_in_place(&mut self, rhs: &mut [f64]) {
        assert!(self.factorized, "solve before a successful factorisation");
        let n = rhs.len();
        let llt = LltRef::<'_, u32, f64>::new(&self.symbolic, &self.l_values);
        let rhs = MatMut::from_column_major_slice_mut(rhs, n, 1);
        llt.solve_in_place_with_conj(
            Conj::No,
            rhs,
            Par::Seq,
            MemStack::new(&mut self.solve_buffer),
        );
    }
}

/// Parameters of [`ConjugateGradient`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CgParams {
    /// Stop when ‖r‖₂ ≤ rel_tol ‖b‖₂ …
    pub rel_tol: f64,
    /// … or ‖r‖₂ ≤ abs_tol.
    pub abs_tol: f64,
    /// Iteration limit.
    pub max_iter: usize,
}

impl Default for CgParams {
    fn default() -> Self {
        Self {
            rel_tol: 1e-10,
            abs_tol: 1e-14,
            max_iter: 1000,
        }
    }
}

/// What a CG solve did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CgInfo {
    /// Iterations performed.
    pub iterations: usize,
    /// Final residual norm ‖b − Ax‖₂ (recursively updated).
    pub residual: f64,
}

/// CG failure.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum CgError {
    /// The iteration limit was reached.
    #[error("conjugate gradient did not converge in {iterations} iterations (residual {residual:e}, target {target:e})")]
    NoConvergence {
        /// Iterations performed.
        iterations: usize,
        /// Residual norm reached.
        residual: f64,
        /// Target residual norm.
        target: f64,
    },
    /// A non-positive curvature pᵀAp ≤ 0 or NaN: the matrix is not SPD.
    #[error("conjugate gradient broke down at iteration {iteration}: matrix not positive definite or NaN in the data")]
    Breakdown {
        /// Iteration of the breakdown.
        iteration: usize,
    },
}

/// Rows per parallel task of the CG vector passes.
pub(crate) const CG_CHUNK: usize = 4096;

/// Work vectors of a Jacobi-preconditioned CG iteration, and the per-chunk partial sums of its
/// dot products (added in index order afterwards: the iteration is bitwise the same for any
/// number of threads).
#[derive(Debug, Clone)]
pub(crate) struct CgWork {
    /// Residual.
    pub r: Vec<f64>,
    /// Search direction.
    pub p: Vec<f64>,
    q: Vec<f64>,
    /// Partial sums (rᵀD⁻¹r, rᵀr) per chunk.
    pub partials2: Vec<(f64, f64)>,
    partials1: Vec<f64>,
}

impl CgWork {
    pub(crate) fn new(n: usize) -> Self {
        Self {
            r: vec![0.0; n],
            p: vec![0.0; n],
            q: vec![0.0; n],
            partials2: Vec::new(),
            partials1: Vec::new(),
        }
    }
}

/// Sums per-chunk pairs in index order.
pub(crate) fn sum2(partials: &[(f64, f64)]) -> (f64, f64) {
    partials
        .iter()
        .fold((0.0, 0.0), |a, c| (a.0 + c.0, a.1 + c.1))
}

/// The iterations of Jacobi-preconditioned CG on the matrix `a` (in `pattern`) with
/// preconditioner D⁻¹ = `inv_d`, from an initial residual in `w.r`, direction `w.p` = D⁻¹ r and
/// (rz, rr) = (rᵀD⁻¹r, rᵀr); stops when ‖r‖₂ ≤ `target`. Each iteration is the product (with
/// pᵀAp), one pass updating x and r with both dot products, and, unless that converged, the
/// new direction p = D⁻¹r + βp.
///
/// # Errors
/// [`CgError`] on non-convergence or breakdown; `x` then holds the last iterate.
#[allow(clippy::too_many_arguments)]
pub(crate) fn cg_iterate<T: MatrixValue>(
    pattern: &SparsityPattern,
    a: &[T],
    inv_d: &[T],
    x: &mut [f64],
    w: &mut CgWork,
    (mut rz, mut rr): (f64, f64),
    target: f64,
    max_iter: usize,
) -> Result<CgInfo, CgError> {
    const CHUNK: usize = CG_CHUNK;
    for it in 0..max_iter {
        if rr.sqrt() <= target {
            return Ok(CgInfo {
                iterations: it,
                residual: rr.sqrt(),
            });
        }
        let pq = pattern.mul_vec_dot(a, &w.p, &mut w.q, &mut w.partials1);
        if !(pq > 0.0) {
            return Err(CgError::Breakdown { iteration: it });
        }
        let alpha = rz / pq;
        x.par_chunks_mut(CHUNK)
            .zip(w.r.par_chunks_mut(CHUNK))
            .zip(w.p.par_chunks(CHUNK))
            .zip(w.q.par_chunks(CHUNK))
            .zip(inv_d.par_chunks(CHUNK))
            .map(|((((x, r), p), q), d)| {
                let mut acc = (0.0, 0.0);
                for ((((x, r), p), q), d) in x.iter_mut().zip(r).zip(p).zip(q).zip(d) {
                    *x += alpha * p;
                    *r -= alpha * q;
                    let rr = *r * *r;
                    acc.0 += rr * d.get();
                    acc.1 += rr;
                }
                acc
            })
            .collect_into_vec(&mut w.partials2);
        let (rz_new, rr_new) = sum2(&w.partials2);
        if rr_new.sqrt() <= target {
            // Converged: the next search direction is not needed (most monodomain steps end
            // here, after one iteration, so this saves a pass per step).
            return Ok(CgInfo {
                iterations: it + 1,
                residual: rr_new.sqrt(),
            });
        }
        let beta = rz_new / rz;
        rz = rz_new;
        rr = rr_new;
        w.p.par_chunks_mut(CHUNK)
            .zip(w.r.par_chunks(CHUNK))
            .zip(inv_d.par_chunks(CHUNK))
            .for_each(|((p, r), d)| {
                for ((p, r), d) in p.iter_mut().zip(r).zip(d) {
                    *p = r * d.get() + beta * *p;
                }
            });
    }
    if rr.sqrt() <= target {
        return Ok(CgInfo {
            iterations: max_iter,
            residual: rr.sqrt(),
        });
    }
    Err(CgError::NoConvergence {
        iterations: max_iter,
        residual: rr.sqrt(),
        target,
    })
}

/// Jacobi-preconditioned conjugate gradient with preallocated work vectors, for A x = b.
#[derive(Debug, Clone)]
pub struct ConjugateGradient {
    /// Parameters.
    pub params: CgParams,
    inv_diag: Vec<f64>,
    work: CgWork,
    partials3: Vec<(f64, f64, f64)>,
}

impl ConjugateGradient {
    /// Work space for systems of size `n`.
    pub fn new(n: usize, params: CgParams) -> Self {
        Self {
            params,
            inv_diag: vec![0.0; n],
            work: CgWork::new(n),
            partials3: Vec::new(),
        }
    }

    /// Sets the Jacobi preconditioner from the matrix diagonal (call when the values change).
    pub fn set_matrix(&mut self, pattern: &SparsityPattern, values: &[f64]) {
        for (d, &k) in self.inv_diag.iter_mut().zip(&pattern.diag) {
            let a = values[k as usize];
            *d = if a > 0.0 { 1.0 / a } else { 1.0 };
        }
    }

    /// Solves A x = b, starting from the `x` given (a good initial guess: the previous step):
    /// one pass for the initial residual, then [`cg_iterate`].
    ///
    /// # Errors
    /// [`CgError`] on non-convergence or breakdown; `x` then holds the last iterate.
    pub fn solve(
        &mut self,
        pattern: &SparsityPattern,
        values: &[f64],
        b: &[f64],
        x: &mut [f64],
    ) -> Result<CgInfo, CgError> {
        const CHUNK: usize = CG_CHUNK;
        let w = &mut self.work;
        pattern.mul_vec(values, x, &mut w.q);
        w.r.par_chunks_mut(CHUNK)
            .zip(w.p.par_chunks_mut(CHUNK))
            .zip(w.q.par_chunks(CHUNK))
            .zip(b.par_chunks(CHUNK))
            .zip(self.inv_diag.par_chunks(CHUNK))
            .map(|((((r, p), q), b), d)| {
                let mut acc = (0.0, 0.0, 0.0);
                for ((((r, p), q), b), d) in r.iter_mut().zip(p).zip(q).zip(b).zip(d) {
                    *r = b - q;
                    *p = *r * d;
                    acc.0 += b * b;
                    acc.1 += *r * *p;
                    acc.2 += *r * *r;
                }
                acc
            })
            .collect_into_vec(&mut self.partials3);
        let (bb, rz, rr) = self
            .partials3
            .iter()
            .fold((0.0, 0.0, 0.0), |a, c| (a.0 + c.0, a.1 + c.1, a.2 + c.2));
        let target = (self.params.rel_tol * bb.sqrt()).max(self.params.abs_tol);
        cg_iterate(
            pattern,
            values,
            &self.inv_diag,
            x,
            w,
            (rz, rr),
            target,
            self.params.max_iter,
        )
    }
}

/// Test fixture of the solver tests: an unstructured mesh of [0, lx] × [0, ly] (size h), its P1
/// pattern, consistent mass and the stiffness of the constant tensor `d`.
#[cfg(test)]
pub(crate) fn mass_and_stiffness(
    lx: f64,
    ly: f64,
    h: f64,
    d: nalgebra::Matrix2<f64>,
) -> (crate::mesh::Mesh, SparsityPattern, Vec<f64>, Vec<f64>) {
    use crate::fem::{
        assemble_consistent_mass, assemble_stiffness, assembly::p1_elements, QuadratureRule,
        TensorField,
    };
    let m = crate::mesh::unstructured_rectangle(lx, ly, h).unwrap();
    let el = p1_elements(&m);
    let p = SparsityPattern::p1(&m);
    let (mut mass, mut k) = (vec![0.0; p.nnz()], vec![0.0; p.nnz()]);
    assemble_consistent_mass(&el, &p, &mut mass);
    let d = TensorField::constant(&m, QuadratureRule::triangle(1), d);
    assemble_stiffness(&m, &el, &p, &d, &mut Vec::new(), &mut k);
    (m, p, mass, k)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix2;

    #[test]
    fn cholesky_and_cg_solve_the_same_spd_system() {
        let (m, p, mut a, k) = mass_and_stiffness(4.0, 3.0, 0.3, Matrix2::new(2.0, 0.5, 0.5, 1.0));
        for (a, k) in a.iter_mut().zip(&k) {
            *a += 0.1 * k;
        }
        let x_true: Vec<f64> = m.points.iter().map(|q| (q[0] * 1.3).sin() + q[1]).collect();
        let mut b = vec![0.0; p.n];
        p.mul_vec(&a, &x_true, &mut b);
        let mut chol = SparseCholesky::new(&p).unwrap();
        chol.factorize(&p, &a).unwrap();
        let mut x = b.clone();
        chol.solve_in_place(&mut x);
        let err = x
            .iter()
            .zip(&x_true)
            .map(|(u, v)| (u - v).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-10, "cholesky error {err}");
        let mut cg = ConjugateGradient::new(p.n, CgParams::default());
        cg.set_matrix(&p, &a);
        let mut y = vec![0.0; p.n];
        let info = cg.solve(&p, &a, &b, &mut y).unwrap();
        let err = y
            .iter()
            .zip(&x_true)
            .map(|(u, v)| (u - v).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-7, "cg error {err} after {info:?}");
        // Refactorising new values reuses the symbolic analysis.
        for v in a.iter_mut() {
            *v *= 2.0;
        }
        chol.factorize(&p, &a).unwrap();
        let mut x2 = b.clone();
        chol.solve_in_place(&mut x2);
        assert!((x2[3] - 0.5 * x_true[3]).abs() < 1e-10);
        // An indefinite matrix is reported, not solved.
        for v in a.iter_mut() {
            *v = -*v;
        }
        assert!(matches!(
            chol.factorize(&p, &a),
            Err(LinearSolverError::NotPositiveDefinite { .. })
        ));
    }
}
