//! Sparse direct solver for the Newton systems of the mechanics: symmetric indefinite
//! saddle-point matrices (Taylor–Hood, LDLᵀ or LU) and non-symmetric ones on a symmetric
//! pattern (mixed-primal, the static-pivot LU).
//!
//! $$ A = \begin{pmatrix} K & B \\ B^\top & -C \end{pmatrix}, $$
//!
//! the Jacobian of the mixed (displacement / pressure) mechanics, with C = 0 (exactly
//! incompressible) or C symmetric positive semi-definite (nearly incompressible). K is usually
//! SPD but may lose definiteness at large strain.
//!
//! [`SparseDirectSolver::new`] does the symbolic analysis of the pattern once;
//! [`SparseDirectSolver::factorize`] refactorises new values on that pattern (Newton iterations,
//! load steps); [`SparseDirectSolver::solve_in_place`] solves and iteratively refines against the
//! stored exact matrix until the residual meets [`SparseDirectParams::refinement_rel_tol`], and reports
//! the residual reached.
//!
//! Every factorisation first equilibrates A symmetrically (Ruiz scaling Â = S A S with S
//! diagonal, rounded to powers of two so that Â is exact): K, B and C then have comparable
//! magnitudes whatever the units, and the regularisation thresholds are relative to entries of
//! order one.
//!
//! Methods ([`DirectMethod`]):
//! * [`DirectMethod::Ldlt`] (default): faer's supernodal LDLᵀ (AMD ordering) with *dynamic
//!   regularisation*: a pivot with |d| ≤ ε is replaced by ±δ. The zero pressure pivots that AMD
//!   eliminates before any of their displacement neighbours become −δ, so the factor is that of a
//!   matrix within δ of Â, and refinement removes the difference (one step at δ = 1e-8). No sign
//!   is imposed otherwise ([`PivotSigns::Natural`]), so an indefinite K is factorised as it is.
//! * [`DirectMethod::Lu`]: faer's supernodal LU with partial pivoting (COLAMD ordering), the
//!   fallback: no assumption on the structure, but about 10× the time and memory of LDLᵀ on
//!   these systems (measured in `examples/saddle_solver_timing.rs`). The values need not be
//!   symmetric (the pattern must be).
//! * [`DirectMethod::StaticPivotLu`]: the multifrontal LU of [`super::static_pivot_lu`] on the
//!   pattern's Cholesky structure, in the given elimination order (or AMD), with each pressure
//!   moved after its couplings and pivoting only inside the supernodes: the fill of LDLᵀ in
//!   twice its storage, for non-symmetric values on a symmetric pattern (the mixed-primal
//!   mechanics' Jacobian). Refinement removes the growth that static pivoting allows.
//!
//! Singular matrices are reported as [`SparseDirectError::Singular`] when the factorisation breaks down
//! or yields non-finite values; when a regularised LDLᵀ pivot, recomputed from the factor, is
//! zero only by cancellation (|d| ≤ τ Σ|L²d| of its updates) or belongs to an isolated zero row;
//! and, with [`SparseDirectParams::singularity_probe`], when one solve with a fixed right-hand side
//! returns an implausibly large vector. The probe is what catches the common case, a pressure
//! defined only up to a constant (velocity prescribed on the whole boundary): the regularised
//! factor of that matrix is nonsingular, and a consistent b would otherwise be solved silently
//! with an arbitrary pressure level. Without the probe such a b is solved (one of the solutions),
//! and an inconsistent one ends in [`SparseDirectError::NotConverged`].

use super::static_pivot_lu::{self, StaticPivotLu, StaticPivotLuError};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::ldlt::factor::{LdltError, LdltRegularization};
use faer::sparse::linalg::cholesky::supernodal::{SupernodalLdltRef, SymbolicSupernodalCholesky};
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LdltRef, SymbolicCholesky,
    SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::linalg::lu::{
    factorize_symbolic_lu, LuRef, LuSymbolicParams, NumericLu, SymbolicLu,
};
use faer::sparse::linalg::{LuError, SupernodalThreshold};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};
use rayon::prelude::*;

/// Factorisation used by [`SparseDirectSolver`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DirectMethod {
    /// Supernodal LDLᵀ with dynamic pivot regularisation (symmetric: half the storage of LU).
    Ldlt,
    /// Supernodal LU with partial pivoting (robust, more fill).
    Lu,
    /// Multifrontal LU on the pattern's Cholesky structure, pivoting only inside each
    /// supernode's diagonal block ([`super::static_pivot_lu`]): the fill of LDLᵀ, twice its
    /// storage, for non-symmetric values on a symmetric pattern.
    StaticPivotLu,
}

/// Which sign the LDLᵀ regularisation gives a pivot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PivotSigns {
    /// Pivots keep their computed sign; only |d| ≤ ε is replaced, by ±δ with the pivot's own
    /// sign, and by −δ for an exactly zero pressure pivot (a zero diagonal not yet updated). An
    /// indefinite K is factorised as it is, and [`DirectFactorInfo::negative_pivots`] is the
    /// inertia of A (up to the δ perturbation).
    Natural,
    /// Every pivot gets the sign of `signs` (faer's `dynamic_regularization_signs`): a
    /// displacement pivot ≤ ε becomes +δ, a pressure pivot ≥ −ε becomes −δ. Exactly right while
    /// K is positive definite; once K is indefinite a pivot of the wrong sign is replaced, the
    /// factor is far from A and refinement fails.
    Enforce,
}

/// Parameters of [`SparseDirectSolver`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SparseDirectParams {
    /// Factorisation.
    pub method: DirectMethod,
    /// Maximum number of refinement steps after the first solve.
    pub refinement_max_iter: usize,
    /// Target ‖b − A x‖₂ ≤ `refinement_rel_tol` ‖b‖₂.
    pub refinement_rel_tol: f64,
    /// LDLᵀ: magnitude δ of a regularised pivot (relative to the equilibrated matrix, whose rows
    /// have largest entry ≈ 1). The factor is of a matrix within δ of Â; refinement contracts the
    /// error by about δ‖Â⁻¹‖ per step.
    pub regularization_delta: f64,
    /// LDLᵀ: a pivot is regularised when |d| ≤ ε.
    pub regularization_epsilon: f64,
    /// LDLᵀ: sign rule of the regularisation.
    pub pivot_signs: PivotSigns,
    /// LDLᵀ: a regularised pivot with |d| ≤ τ Σₖ|L²ₚₖ dₖ| (cancellation to rounding level) means
    /// a singular matrix.
    pub singular_pivot_tol: f64,
    /// After each factorisation, solve once with a fixed right-hand side w (+1 on pressure, ±1 on
    /// displacement unknowns) and report [`SparseDirectError::Singular`] when ‖F⁻¹w‖∞ is implausibly
    /// large: ≥ 10⁻²/δ for LDLᵀ (a singular A is factorised as A + E with ‖E‖ ≤ δ, whose inverse
    /// then has norm ≳ 1/δ; the constant-pressure mode of an all-clamped body gives ≫ 1/δ), ≥
    /// 10⁻⁴/ε_mach for LU (a rounding-level pivot). Costs one solve (6–10 % of an LDLᵀ
    /// factorisation); it is what detects a singular A whose regularised factor is nonsingular.
    pub singularity_probe: bool,
    /// Run the numeric factorisation and the triangular solves on rayon's global pool (refinement
    /// products always use it).
    pub parallel: bool,
}

impl Default for SparseDirectParams {
    fn default() -> Self {
        Self {
            method: DirectMethod::Ldlt,
            refinement_max_iter: 10,
            refinement_rel_tol: 1e-12,
            regularization_delta: 1e-8,
            regularization_epsilon: 1e-8,
            pivot_signs: PivotSigns::Natural,
            singular_pivot_tol: 1e-12,
            singularity_probe: true,
            parallel: false,
        }
    }
}

/// What a solve did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DirectSolveInfo {
    /// Refinement steps performed after the first solve.
    pub refinement_iterations: usize,
    /// ‖b − A x‖₂ / ‖b‖₂ of the returned x (0 for b = 0).
    pub relative_residual: f64,
    /// The same in the equilibrated norm, ‖S(b − A x)‖₂ / ‖S b‖₂ (unit-independent).
    pub scaled_relative_residual: f64,
}

/// Pivots of the last LDLᵀ factorisation (see [`SparseDirectSolver::factor_info`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DirectFactorInfo {
    /// Pivots replaced by ±δ.
    pub regularized_pivots: usize,
    /// Negative pivots: by Sylvester's law of inertia the number of negative eigenvalues of the
    /// factorised (regularised) matrix. With [`PivotSigns::Natural`], a nonsingular A and C = 0
    /// this is n_p + (negative eigenvalues of K restricted to ker Bᵀ); for C SPD it is n_p +
    /// (negative eigenvalues of K + B C⁻¹ Bᵀ). More than n_p signals a loss of stability of the
    /// constrained problem (buckling, a limit point).
    pub negative_pivots: usize,
}

/// Failure of [`SparseDirectSolver`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SparseDirectError {
    /// The pattern or the signs are malformed (lengths, unsorted or out-of-range columns, missing
    /// diagonal, unsymmetric pattern, a sign other than ±1).
    #[error("invalid saddle-point pattern: {0}")]
    InvalidPattern(String),
    /// The symbolic analysis failed (out of memory).
    #[error("saddle-point symbolic analysis failed: {0}")]
    Symbolic(String),
    /// A matrix entry is NaN or infinite.
    #[error("saddle-point matrix entry {entry} is not finite")]
    NonFiniteValue {
        /// Position in the value array.
        entry: usize,
    },
    /// The right-hand side has a NaN or infinite entry.
    #[error("saddle-point right-hand side is not finite")]
    NonFiniteRhs,
    /// The matrix is (numerically) singular: a pivot vanished by cancellation, a zero row, a
    /// breakdown of the factorisation, or non-finite factor or solution values.
    #[error("saddle-point matrix is singular (pivot {pivot:?} in elimination order)")]
    Singular {
        /// Offending pivot in the elimination order, when known.
        pivot: Option<usize>,
    },
    /// Iterative refinement did not reach the tolerance: the factorisation is too far from the
    /// matrix (e.g. [`PivotSigns::Enforce`] with an indefinite K), the matrix is too
    /// ill-conditioned, or it is singular and b lies outside its range.
    #[error("saddle-point refinement did not converge in {iterations} iterations (relative residual {relative_residual:e})")]
    NotConverged {
        /// Refinement steps performed.
        iterations: usize,
        /// ‖b − A x‖₂ / ‖b‖₂ of the best iterate (returned in `rhs`).
        relative_residual: f64,
    },
    /// [`SparseDirectSolver::solve_in_place`] without a successful factorisation.
    #[error("saddle-point solve before a successful factorisation")]
    NotFactorized,
    /// faer reported an internal failure (out of memory).
    #[error("saddle-point factorisation failed: {0}")]
    Internal(String),
}

enum Factor {
    Ldlt {
        symbolic: SymbolicCholesky<u32>,
        l_values: Vec<f64>,
        reg_signs: Vec<i8>,
    },
    Lu {
        symbolic: SymbolicLu<u32>,
        numeric: NumericLu<u32, f64>,
    },
    StaticPivotLu(Box<StaticPivotLu>),
}

/// Sparse direct solver for symmetric indefinite saddle-point matrices with reusable symbolic
/// analysis and iterative refinement.
pub struct SparseDirectSolver {
    params: SparseDirectParams,
    n: usize,
    row_ptr: Vec<u32>,
    col_idx: Vec<u32>,
    /// Position of the diagonal entry of each row.
    diag_pos: Vec<u32>,
    /// Pressure rows (sign −1).
    pressure: Vec<bool>,
    /// Equilibrated values Â = S A S (exact: S holds powers of two).
    scaled: Vec<f64>,
    /// Diagonal of S.
    scale: Vec<f64>,
    factor: Factor,
    factor_info: Option<DirectFactorInfo>,
    factor_buffer: MemBuffer,
    solve_buffer: MemBuffer,
    // Refinement work vectors (scaled space).
    bs: Vec<f64>,
    y: Vec<f64>,
    r: Vec<f64>,
    y_best: Vec<f64>,
    factorized: bool,
    /// Per-chunk partial norms, added in index order: bitwise the same for any thread count.
    partials: Vec<(f64, f64)>,
}

impl std::fmt::Debug for SparseDirectSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SparseDirectSolver")
            .field("n", &self.n)
            .field("nnz", &self.col_idx.len())
            .field("method", &self.params.method)
            .field("nnz_factor", &self.nnz_factor())
            .field("factorized", &self.factorized)
            .finish()
    }
}

/// Checks that (row_ptr, col_idx) is a square pattern with sorted in-range columns, a diagonal
/// entry in every row and a symmetric structure; returns the diagonal positions.
fn check_pattern(n: usize, row_ptr: &[u32], col_idx: &[u32]) -> Result<Vec<u32>, String> {
    if row_ptr.len() != n + 1 {
        return Err(format!(
            "row_ptr has length {}, expected {}",
            row_ptr.len(),
            n + 1
        ));
    }
    if row_ptr[0] != 0 || row_ptr[n] as usize != col_idx.len() {
        return Err("row_ptr must start at 0 and end at col_idx.len()".into());
    }
    let mut diag_pos = Vec::with_capacity(n);
    for i in 0..n {
        let (s, e) = (row_ptr[i] as usize, row_ptr[i + 1] as usize);
        if e < s || e > col_idx.len() {
            return Err(format!("row_ptr decreases or overruns at row {i}"));
        }
        let cols = &col_idx[s..e];
        if cols.windows(2).any(|w| w[0] >= w[1]) {
            return Err(format!("columns of row {i} are not strictly increasing"));
        }
        if cols.last().is_some_and(|&c| c as usize >= n) {
            return Err(format!("column index out of range in row {i}"));
        }
        match cols.binary_search(&(i as u32)) {
            Ok(k) => diag_pos.push((s + k) as u32),
            Err(_) => return Err(format!("row {i} has no diagonal entry")),
        }
    }
    let asymmetric = (0..n).into_par_iter().find_any(|&i| {
        let (s, e) = (row_ptr[i] as usize, row_ptr[i + 1] as usize);
        col_idx[s..e].iter().any(|&j| {
            let (sj, ej) = (
                row_ptr[j as usize] as usize,
                row_ptr[j as usize + 1] as usize,
            );
            col_idx[sj..ej].binary_search(&(i as u32)).is_err()
        })
    });
    if let Some(i) = asymmetric {
        return Err(format!("pattern is not symmetric (row {i})"));
    }
    Ok(diag_pos)
}

/// 2^round(log2 x) for x > 0 finite.
fn pow2_round(x: f64) -> f64 {
    x.log2().round().exp2()
}

/// Inspects the pivots of a supernodal LDLᵀ factor: counts the negative and the regularised
/// (|d| = δ) ones, and recomputes each regularised pivot d_p = â_pp − Σₖ L²ₚₖ dₖ from the factor
/// to tell a structurally zero pivot (no updates yet, coupled to later unknowns: a pressure
/// eliminated first) from a singular one (zero by cancellation, or an isolated zero row).
///
/// `diag(p)` is the equilibrated diagonal entry of pivot p (elimination order).
fn inspect_pivots(
    sn: &SymbolicSupernodalCholesky<u32>,
    l_values: &[f64],
    diag: impl Fn(usize) -> f64,
    delta: f64,
    tol: f64,
) -> Result<DirectFactorInfo, SparseDirectError> {
    let n = sn.nrows();
    let f = SupernodalLdltRef::new(sn, l_values);
    let mut d = vec![0.0; n];
    let mut marked = vec![false; n];
    let mut info = DirectFactorInfo {
        regularized_pivots: 0,
        negative_pivots: 0,
    };
    for s in 0..sn.n_supernodes() {
        let (m, start) = (f.supernode(s).val(), f.supernode(s).start());
        for j in 0..m.ncols() {
            let dj = m[(j, j)];
            if !dj.is_finite() {
                return Err(SparseDirectError::Singular {
                    pivot: Some(start + j),
                });
            }
            d[start + j] = dj;
            info.negative_pivots += usize::from(dj < 0.0);
            if dj.abs() == delta {
                marked[start + j] = true;
                info.regularized_pivots += 1;
            }
        }
    }
    if info.regularized_pivots == 0 {
        return Ok(info);
    }
    // Σₖ L²ₚₖ dₖ and Σₖ |L²ₚₖ dₖ| over the rows p that were regularised, and whether column p
    // has entries below the diagonal.
    let mut update = vec![0.0; n];
    let mut update_abs = vec![0.0; n];
    let mut coupled_below = vec![false; n];
    for s in 0..sn.n_supernodes() {
        let sup = f.supernode(s);
        let (m, start, pattern) = (sup.val(), sup.start(), sup.pattern());
        let ncols = m.ncols();
        let mut add = |row: usize, local: usize, ncols_before: usize| {
            for j in 0..ncols_before {
                let l = m[(local, j)];
                let t = l * l * d[start + j];
                update[row] += t;
                update_abs[row] += t.abs();
            }
        };
        for r in 0..ncols {
            if marked[start + r] {
                add(start + r, r, r);
            }
        }
        for (k, &row) in pattern.iter().enumerate() {
            if marked[row as usize] {
                add(row as usize, ncols + k, ncols);
            }
        }
        for j in 0..ncols {
            if marked[start + j] {
                coupled_below[start + j] = (j + 1..m.nrows()).any(|i| m[(i, j)] != 0.0);
            }
        }
    }
    for p in (0..n).filter(|&p| marked[p]) {
        let a = diag(p);
        let scale = a.abs() + update_abs[p];
        let singular = if scale == 0.0 {
            !coupled_below[p]
        } else {
            (a - update[p]).abs() <= tol * scale
        };
        if singular {
            return Err(SparseDirectError::Singular { pivot: Some(p) });
        }
    }
    Ok(info)
}

impl SparseDirectSolver {
    /// Symbolic analysis of the pattern: a full symmetric CSR matrix (both triangles stored,
    /// strictly increasing columns per row, diagonal present in every row, also when it is zero);
    /// `signs[i]` is +1 for displacement and −1 for pressure unknowns.
    ///
    /// # Errors
    /// [`SparseDirectError::InvalidPattern`] for a malformed pattern or signs,
    /// [`SparseDirectError::Symbolic`] if faer's analysis fails (out of memory).
    pub fn new(
        n: usize,
        row_ptr: &[u32],
        col_idx: &[u32],
        signs: &[i8],
        params: SparseDirectParams,
    ) -> Result<Self, SparseDirectError> {
        Self::with_ordering(n, row_ptr, col_idx, signs, None, params)
    }

    /// As [`Self::new`], with a fill-reducing elimination order for LDLᵀ and the static-pivot
    /// LU (`ordering[k]` = the unknown eliminated k-th, a permutation of 0..n) instead of faer's
    /// AMD, e.g. a nested dissection computed from the mesh geometry. faer's LU keeps its own
    /// column ordering.
    ///
    /// # Errors
    /// As [`Self::new`]; [`SparseDirectError::InvalidPattern`] if `ordering` is not a permutation.
    pub fn with_ordering(
        n: usize,
        row_ptr: &[u32],
        col_idx: &[u32],
        signs: &[i8],
        ordering: Option<&[u32]>,
        params: SparseDirectParams,
    ) -> Result<Self, SparseDirectError> {
        let inverse = match ordering {
            None => None,
            Some(fwd) => {
                let mut inv = vec![u32::MAX; n];
                if fwd.len() != n {
                    return Err(SparseDirectError::InvalidPattern(
                        "ordering must have length n".into(),
                    ));
                }
                for (k, &d) in fwd.iter().enumerate() {
                    if d as usize >= n || inv[d as usize] != u32::MAX {
                        return Err(SparseDirectError::InvalidPattern(
                            "ordering is not a permutation of 0..n".into(),
                        ));
                    }
                    inv[d as usize] = k as u32;
                }
                Some(inv)
            }
        };
        let diag_pos =
            check_pattern(n, row_ptr, col_idx).map_err(SparseDirectError::InvalidPattern)?;
        if signs.len() != n || signs.iter().any(|&s| s != 1 && s != -1) {
            return Err(SparseDirectError::InvalidPattern(
                "signs must have length n and entries ±1".into(),
            ));
        }
        let pattern = SymbolicSparseColMatRef::new_checked(n, n, row_ptr, None, col_idx);
        let par = Self::par_of(&params);
        let (factor, factor_req, solve_req) = match params.method {
            DirectMethod::Ldlt => {
                let ordering_kind = match (ordering, &inverse) {
                    (Some(fwd), Some(inv)) => {
                        SymmetricOrdering::Custom(faer::perm::PermRef::new_checked(fwd, inv, n))
                    }
                    _ => SymmetricOrdering::Amd,
                };
                let symbolic = factorize_symbolic_cholesky(
                    pattern,
                    Side::Lower,
                    ordering_kind,
                    CholeskySymbolicParams {
                        // One code path (and a supernodal D to inspect) at every size.
                        supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
                        ..Default::default()
                    },
                )
                .map_err(|e| SparseDirectError::Symbolic(format!("{e:?}")))?;
                let factor_req =
                    symbolic.factorize_numeric_ldlt_scratch::<f64>(par, Default::default());
                let solve_req = symbolic.solve_in_place_scratch::<f64>(1, par);
                let reg_signs = match params.pivot_signs {
                    PivotSigns::Enforce => signs.to_vec(),
                    PivotSigns::Natural => vec![0; n],
                };
                let l_values = vec![0.0; symbolic.len_val()];
                (
                    Factor::Ldlt {
                        symbolic,
                        l_values,
                        reg_signs,
                    },
                    factor_req,
                    solve_req,
                )
            }
            DirectMethod::Lu => {
                let symbolic = factorize_symbolic_lu(pattern, LuSymbolicParams::default())
                    .map_err(|e| SparseDirectError::Symbolic(format!("{e:?}")))?;
                let factor_req =
                    symbolic.factorize_numeric_lu_scratch::<f64>(par, Default::default());
                let solve_req = symbolic.solve_in_place_scratch::<f64>(1, par);
                (
                    Factor::Lu {
                        symbolic,
                        numeric: NumericLu::new(),
                    },
                    factor_req,
                    solve_req,
                )
            }
            DirectMethod::StaticPivotLu => {
                let symbolic_error =
                    |e: StaticPivotLuError| SparseDirectError::Symbolic(e.to_string());
                let order = match ordering {
                    Some(o) => o.to_vec(),
                    None => {
                        static_pivot_lu::amd_order(n, row_ptr, col_idx).map_err(symbolic_error)?
                    }
                };
                let pressure: Vec<bool> = signs.iter().map(|&s| s < 0).collect();
                let order =
                    static_pivot_lu::delay_zero_diagonals(&order, row_ptr, col_idx, &pressure);
                let position = static_pivot_lu::inverse(&order);
                let order = Some((&order[..], &position[..]));
                let lu = StaticPivotLu::new(n, row_ptr, col_idx, order, params.parallel)
                    .map_err(symbolic_error)?;
                (
                    Factor::StaticPivotLu(Box::new(lu)),
                    StackReq::empty(),
                    StackReq::empty(),
                )
            }
        };
        Ok(Self {
            params,
            n,
            row_ptr: row_ptr.to_vec(),
            col_idx: col_idx.to_vec(),
            diag_pos,
            pressure: signs.iter().map(|&s| s < 0).collect(),
            scaled: vec![0.0; col_idx.len()],
            scale: vec![1.0; n],
            factor,
            factor_info: None,
            factor_buffer: MemBuffer::new(factor_req),
            solve_buffer: MemBuffer::new(StackReq::or(solve_req, StackReq::empty())),
            bs: vec![0.0; n],
            y: vec![0.0; n],
            r: vec![0.0; n],
            partials: Vec::new(),
            y_best: vec![0.0; n],
            factorized: false,
        })
    }

    fn par_of(params: &SparseDirectParams) -> Par {
        if params.parallel {
            Par::rayon(0)
        } else {
            Par::Seq
        }
    }

    /// The factorisation in use.
    pub fn method(&self) -> DirectMethod {
        self.params.method
    }

    /// The parameters.
    pub fn params(&self) -> &SparseDirectParams {
        &self.params
    }

    /// Stored entries of the factor (L for LDLᵀ, L and U for the static-pivot LU: fixed by the
    /// symbolic analysis, dense supernodal blocks included). 0 for faer's LU, whose fill depends
    /// on the pivoting and is not reported by faer.
    pub fn nnz_factor(&self) -> usize {
        match &self.factor {
            Factor::Ldlt { l_values, .. } => l_values.len(),
            Factor::Lu { .. } => 0,
            Factor::StaticPivotLu(lu) => lu.nnz_factor(),
        }
    }

    /// Pivot statistics of the last successful LDLᵀ factorisation (`None` for LU or before one).
    pub fn factor_info(&self) -> Option<DirectFactorInfo> {
        self.factor_info
    }

    /// Symmetric Ruiz equilibration of `values` into `self.scaled` and `self.scale`.
    fn equilibrate(&mut self, values: &[f64]) {
        const MAX_SWEEPS: usize = 8;
        const CHUNK: usize = 2048;
        let (row_ptr, col_idx) = (&self.row_ptr, &self.col_idx);
        let scale = &mut self.scale;
        scale.fill(1.0);
        let mut row_max = vec![0.0; self.n];
        for _ in 0..MAX_SWEEPS {
            let s: &[f64] = scale;
            row_max
                .par_chunks_mut(CHUNK)
                .enumerate()
                .for_each(|(c, m)| {
                    for (k, m) in m.iter_mut().enumerate() {
                        let i = c * CHUNK + k;
                        let (a, b) = (row_ptr[i] as usize, row_ptr[i + 1] as usize);
                        *m = col_idx[a..b]
                            .iter()
                            .zip(&values[a..b])
                            .fold(0.0f64, |acc, (&j, v)| acc.max(v.abs() * s[j as usize]))
                            * s[i];
                    }
                });
            let mut changed = false;
            for (s, &m) in scale.iter_mut().zip(&row_max) {
                if m > 0.0 {
                    let f = pow2_round(1.0 / m.sqrt());
                    if f != 1.0 {
                        *s *= f;
                        changed = true;
                    }
                }
            }
            if !changed {
                break;
            }
        }
        self.fill_scaled(values);
    }

    /// `scaled` ← S A S for the current scaling S.
    fn fill_scaled(&mut self, values: &[f64]) {
        const CHUNK: usize = 2048;
        let (row_ptr, col_idx) = (&self.row_ptr, &self.col_idx);
        let s: &[f64] = &self.scale;
        self.scaled
            .par_chunks_mut(CHUNK)
            .zip(values.par_chunks(CHUNK))
            .enumerate()
            .for_each(|(c, (out, v))| {
                // Chunks of the value array do not align with rows: find the row of each entry.
                let start = c * CHUNK;
                let mut i = row_ptr.partition_point(|&p| p as usize <= start) - 1;
                for (k, (o, &v)) in out.iter_mut().zip(v).enumerate() {
                    let e = start + k;
                    while row_ptr[i + 1] as usize <= e {
                        i += 1;
                    }
                    *o = s[i] * v * s[col_idx[e] as usize];
                }
            });
    }

    /// Numeric factorisation of the matrix with `values` (in the order of the pattern given to
    /// [`Self::new`]); reuses the symbolic analysis and keeps an (equilibrated, exact) copy of the
    /// values for the refinement.
    ///
    /// # Errors
    /// [`SparseDirectError::NonFiniteValue`] for a NaN or infinite entry; [`SparseDirectError::Singular`]
    /// for a singular matrix (see the module documentation for what is detected);
    /// [`SparseDirectError::Internal`] if faer runs out of memory. After an error the solver is not
    /// factorised.
    ///
    /// # Panics
    /// If `values.len()` differs from the number of stored entries.
    pub fn factorize(&mut self, values: &[f64]) -> Result<(), SparseDirectError> {
        assert_eq!(
            values.len(),
            self.col_idx.len(),
            "one value per stored entry"
        );
        self.factorized = false;
        self.factor_info = None;
        if let Some(entry) = values.iter().position(|v| !v.is_finite()) {
            return Err(SparseDirectError::NonFiniteValue { entry });
        }
        self.equilibrate(values);
        let result = match self.params.method {
            DirectMethod::Ldlt => self.factorize_ldlt(),
            DirectMethod::Lu => self.factorize_lu(),
            DirectMethod::StaticPivotLu => self.factorize_static_pivot_lu(),
        }
        .and_then(|()| {
            if self.params.singularity_probe {
                self.probe()
            } else {
                Ok(())
            }
        });
        match result {
            Ok(()) => self.factorized = true,
            Err(_) => self.factor_info = None,
        }
        result
    }

    /// Replaces the matrix that [`Self::solve_in_place`] refines against by `values` (same
    /// pattern, scaled by the equilibration of the last factorisation) while keeping that
    /// factorisation: the solve then iterates x ← x + F_old⁻¹ (b − A_new x), which converges to
    /// the solution of the *new* system when A_new is close to the factorised matrix (Newton
    /// steps of nearby states), and reports [`SparseDirectError::NotConverged`] otherwise, after which
    /// the caller factorises A_new. Costs one scaling pass instead of a factorisation.
    ///
    /// # Errors
    /// [`SparseDirectError::NotFactorized`] without a previous factorisation;
    /// [`SparseDirectError::NonFiniteValue`] for a NaN or infinite entry.
    ///
    /// # Panics
    /// If `values.len()` differs from the number of stored entries.
    pub fn update_values_keep_factor(&mut self, values: &[f64]) -> Result<(), SparseDirectError> {
        assert_eq!(
            values.len(),
            self.col_idx.len(),
            "one value per stored entry"
        );
        if !self.factorized {
            return Err(SparseDirectError::NotFactorized);
        }
        if let Some(entry) = values.iter().position(|v| !v.is_finite()) {
            return Err(SparseDirectError::NonFiniteValue { entry });
        }
        self.fill_scaled(values);
        Ok(())
    }

    /// The singularity probe of [`SparseDirectParams::singularity_probe`].
    fn probe(&mut self) -> Result<(), SparseDirectError> {
        let mut h = 0x9e37_79b9_7f4a_7c15u64;
        for (y, &p) in self.y.iter_mut().zip(&self.pressure) {
            h ^= h << 13;
            h ^= h >> 7;
            h ^= h << 17;
            *y = if p || h & (1 << 40) == 0 { 1.0 } else { -1.0 };
        }
        self.apply_factor(Which::Y);
        let growth = self.y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let limit = match self.params.method {
            DirectMethod::Ldlt => 1e-2 / self.params.regularization_delta,
            DirectMethod::Lu | DirectMethod::StaticPivotLu => 1e-4 / f64::EPSILON,
        };
        if !(growth < limit) {
            return Err(SparseDirectError::Singular { pivot: None });
        }
        Ok(())
    }

    fn factorize_ldlt(&mut self) -> Result<(), SparseDirectError> {
        let Factor::Ldlt {
            symbolic,
            l_values,
            reg_signs,
        } = &mut self.factor
        else {
            unreachable!("LDLᵀ factor");
        };
        let par = Self::par_of(&self.params);
        let (delta, natural) = (
            self.params.regularization_delta,
            self.params.pivot_signs == PivotSigns::Natural,
        );
        // Natural signs: faer regularises an exactly zero pivot to +δ. A zero pressure diagonal is
        // set to −f64::MIN_POSITIVE (−2.2e-308, below the rounding of any update) so that it
        // becomes −δ instead, which keeps the regularised matrix quasi-definite while K is SPD;
        // the exact value is restored below for the refinement.
        let mut biased = Vec::new();
        if natural {
            for (i, &k) in self.diag_pos.iter().enumerate() {
                if self.pressure[i] && self.scaled[k as usize] == 0.0 {
                    self.scaled[k as usize] = -f64::MIN_POSITIVE;
                    biased.push(k as usize);
                }
            }
        }
        let a = SparseColMatRef::new(
            SymbolicSparseColMatRef::new_checked(
                self.n,
                self.n,
                &self.row_ptr,
                None,
                &self.col_idx,
            ),
            &self.scaled[..],
        );
        let result = symbolic.factorize_numeric_ldlt(
            l_values,
            a,
            Side::Lower,
            LdltRegularization {
                dynamic_regularization_signs: Some(reg_signs),
                dynamic_regularization_delta: delta,
                dynamic_regularization_epsilon: self.params.regularization_epsilon,
            },
            par,
            MemStack::new(&mut self.factor_buffer),
            Default::default(),
        );
        for k in biased {
            self.scaled[k] = 0.0;
        }
        result.map_err(|e| match e {
            LdltError::ZeroPivot { index } => SparseDirectError::Singular { pivot: Some(index) },
        })?;
        let SymbolicCholeskyRaw::Supernodal(sn) = symbolic.raw() else {
            unreachable!("the symbolic analysis is forced supernodal")
        };
        let fwd = symbolic.perm().map(|p| p.arrays().0);
        let (scaled, diag_pos) = (&self.scaled, &self.diag_pos);
        let info = inspect_pivots(
            sn,
            l_values,
            |p| {
                let old = fwd.map_or(p, |f| f[p] as usize);
                scaled[diag_pos[old] as usize]
            },
            delta,
            self.params.singular_pivot_tol,
        )?;
        // Non-finite entries of L (overflow) surface as a non-finite probe or solve.
        self.factor_info = Some(info);
        Ok(())
    }

    fn factorize_lu(&mut self) -> Result<(), SparseDirectError> {
        let Factor::Lu { symbolic, numeric } = &mut self.factor else {
            unreachable!("LU factor");
        };
        let a = SparseColMatRef::new(
            SymbolicSparseColMatRef::new_checked(
                self.n,
                self.n,
                &self.row_ptr,
                None,
                &self.col_idx,
            ),
            &self.scaled[..],
        );
        symbolic
            .factorize_numeric_lu(
                numeric,
                a,
                Self::par_of(&self.params),
                MemStack::new(&mut self.factor_buffer),
                Default::default(),
            )
            .map_err(|e| match e {
                LuError::SymbolicSingular { index } => {
                    SparseDirectError::Singular { pivot: Some(index) }
                }
                LuError::Generic(e) => SparseDirectError::Internal(format!("{e:?}")),
            })?;
        Ok(())
    }

    fn factorize_static_pivot_lu(&mut self) -> Result<(), SparseDirectError> {
        let Factor::StaticPivotLu(lu) = &mut self.factor else {
            unreachable!("static-pivot LU factor");
        };
        lu.factorize(&self.row_ptr, &self.col_idx, &self.scaled)
            .map_err(|e| match e {
                StaticPivotLuError::Singular { pivot } => {
                    SparseDirectError::Singular { pivot: Some(pivot) }
                }
                StaticPivotLuError::Symbolic(m) => SparseDirectError::Internal(m),
            })
    }

    /// v ← F⁻¹ v with the factor of the equilibrated matrix.
    fn apply_factor(&mut self, which: Which) {
        let par = Self::par_of(&self.params);
        let v = match which {
            Which::Y => &mut self.y,
            Which::R => &mut self.r,
        };
        let n = v.len();
        let rhs = MatMut::from_column_major_slice_mut(v, n, 1);
        let stack = MemStack::new(&mut self.solve_buffer);
        match &mut self.factor {
            Factor::Ldlt {
                symbolic, l_values, ..
            } => LdltRef::<'_, u32, f64>::new(symbolic, l_values).solve_in_place_with_conj(
                Conj::No,
                rhs,
                par,
                stack,
            ),
            // The CSR arrays read as CSC are Aᵀ, so faer factorises Aᵀ = LU and A x = b is its
            // transposed solve: correct for non-symmetric values on a symmetric pattern too
            // (the mixed-primal mechanics), identical in exact arithmetic when A = Aᵀ.
            Factor::Lu { symbolic, numeric } => {
                LuRef::<'_, u32, f64>::new_unchecked(symbolic, numeric)
                    .solve_transpose_in_place_with_conj(Conj::No, rhs, par, stack)
            }
            Factor::StaticPivotLu(lu) => lu.solve_in_place(v),
        }
    }

    /// r ← S b − Â y (scaled residual); returns (‖S⁻¹ r‖₂², ‖r‖₂²), where S⁻¹r = b − A x for
    /// x = S y.
    fn residual(&mut self) -> (f64, f64) {
        const CHUNK: usize = 4096;
        let (row_ptr, col_idx, vals) = (&self.row_ptr, &self.col_idx, &self.scaled);
        let (y, bs, s) = (&self.y, &self.bs, &self.scale);
        self.r
            .par_chunks_mut(CHUNK)
            .enumerate()
            .map(|(c, rs)| {
                let (mut acc, mut acc_s) = (0.0, 0.0);
                for (k, ri) in rs.iter_mut().enumerate() {
                    let i = c * CHUNK + k;
                    let (a, b) = (row_ptr[i] as usize, row_ptr[i + 1] as usize);
                    // Two accumulators break the floating-point add dependency chain.
                    let (mut a0, mut a1) = (0.0, 0.0);
                    let cols = &col_idx[a..b];
                    let v = &vals[a..b];
                    let mut pairs = cols.chunks_exact(2).zip(v.chunks_exact(2));
                    for (c2, v2) in &mut pairs {
                        a0 += v2[0] * y[c2[0] as usize];
                        a1 += v2[1] * y[c2[1] as usize];
                    }
                    if cols.len() % 2 == 1 {
                        a0 += v[v.len() - 1] * y[cols[cols.len() - 1] as usize];
                    }
                    *ri = bs[i] - (a0 + a1);
                    let u = *ri / s[i];
                    acc += u * u;
                    acc_s += *ri * *ri;
                }
                (acc, acc_s)
            })
            .collect_into_vec(&mut self.partials);
        self.partials
            .iter()
            .fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1))
    }

    /// Solves A x = b in place (`rhs` holds b on entry, x on return): one solve with the factor
    /// followed by iterative refinement x ← x + F⁻¹(b − A x) against the stored matrix, until
    /// ‖b − A x‖₂ ≤ `refinement_rel_tol` ‖b‖₂.
    ///
    /// # Errors
    /// As [`Self::solve_in_place_to`].
    ///
    /// # Panics
    /// If `rhs.len()` differs from the matrix size.
    pub fn solve_in_place(
        &mut self,
        rhs: &mut [f64],
    ) -> Result<DirectSolveInfo, SparseDirectError> {
        let tol = self.params.refinement_rel_tol;
        self.solve_in_place_to(rhs, tol, None)
    }

    /// [`Self::solve_in_place`] to the relative residual `rel_tol` (not below
    /// `refinement_rel_tol`), giving up early with `step_limit`: after each refinement step the
    /// contraction ρ = rₖ/rₖ₋₁ predicts the steps still needed, ln(tol/rₖ)/ln ρ, and the solve
    /// stops with [`SparseDirectError::NotConverged`] once the total would exceed the limit (a
    /// kept factorisation too far from the matrix, for which a new one is cheaper).
    ///
    /// # Errors
    /// [`SparseDirectError::NotFactorized`] without a successful [`Self::factorize`];
    /// [`SparseDirectError::NonFiniteRhs`] for a NaN or infinite entry of b;
    /// [`SparseDirectError::Singular`] when the solve produces non-finite values;
    /// [`SparseDirectError::NotConverged`] when the tolerance is not met within
    /// `refinement_max_iter` steps (or the predicted `step_limit`) or the residual stops
    /// decreasing (`rhs` then holds the iterate of smallest residual).
    ///
    /// # Panics
    /// If `rhs.len()` differs from the matrix size.
    pub fn solve_in_place_to(
        &mut self,
        rhs: &mut [f64],
        rel_tol: f64,
        step_limit: Option<usize>,
    ) -> Result<DirectSolveInfo, SparseDirectError> {
        assert_eq!(rhs.len(), self.n, "right-hand side length");
        if !self.factorized {
            return Err(SparseDirectError::NotFactorized);
        }
        let b_norm = rhs.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !b_norm.is_finite() {
            return Err(SparseDirectError::NonFiniteRhs);
        }
        if b_norm == 0.0 {
            rhs.fill(0.0);
            return Ok(DirectSolveInfo {
                refinement_iterations: 0,
                relative_residual: 0.0,
                scaled_relative_residual: 0.0,
            });
        }
        for ((bs, y), (&b, &s)) in self
            .bs
            .iter_mut()
            .zip(self.y.iter_mut())
            .zip(rhs.iter().zip(&self.scale))
        {
            *bs = s * b;
            *y = *bs;
        }
        let bs_norm = self.bs.iter().map(|v| v * v).sum::<f64>().sqrt();
        self.apply_factor(Which::Y);
        if self.y.iter().any(|v| !v.is_finite()) {
            return Err(SparseDirectError::Singular { pivot: None });
        }
        let tol = rel_tol.max(self.params.refinement_rel_tol);
        let mut best = (f64::INFINITY, f64::INFINITY);
        let mut iterations = 0;
        let result = loop {
            let (rr, rr_s) = self.residual();
            let (rel, rel_s) = (rr.sqrt() / b_norm, rr_s.sqrt() / bs_norm);
            if !(rel < best.0) {
                // No progress (or NaN): keep the best iterate and stop.
                break Err(SparseDirectError::NotConverged {
                    iterations,
                    relative_residual: best.0,
                });
            }
            let previous = best.0;
            best = (rel, rel_s);
            self.y_best.copy_from_slice(&self.y);
            if rel > tol && iterations >= 1 {
                let needed = (tol / rel).ln() / (rel / previous).ln();
                if step_limit.is_some_and(|limit| iterations as f64 + needed > limit as f64) {
                    break Err(SparseDirectError::NotConverged {
                        iterations,
                        relative_residual: rel,
                    });
                }
            }
            if rel <= tol {
                break Ok(DirectSolveInfo {
                    refinement_iterations: iterations,
                    relative_residual: rel,
                    scaled_relative_residual: rel_s,
                });
            }
            if iterations == self.params.refinement_max_iter {
                break Err(SparseDirectError::NotConverged {
                    iterations,
                    relative_residual: rel,
                });
            }
            self.apply_factor(Which::R);
            for (y, r) in self.y.iter_mut().zip(&self.r) {
                *y += r;
            }
            iterations += 1;
        };
        for ((x, y), s) in rhs.iter_mut().zip(&self.y_best).zip(&self.scale) {
            *x = s * y;
        }
        result
    }
}

#[derive(Clone, Copy)]
enum Which {
    Y,
    R,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fem::p1::consistent_mass;
    use crate::fem::P1Triangle;
    use crate::mesh::structured_rectangle;
    use std::collections::HashMap;

    /// Velocity boundary condition of [`stokes`].
    #[derive(Clone, Copy, PartialEq)]
    enum Clamp {
        /// Clamped at x = 0, y = 0, y = ly; the side x = lx is free (no constant-pressure mode).
        ThreeSides,
        /// Clamped on the whole boundary: constant pressure is in the kernel (singular).
        All,
    }

    /// Options of [`stokes`].
    #[derive(Clone, Copy)]
    struct Opts {
        clamp: Clamp,
        /// Length unit: the domain is [0, 2L] × [0, L].
        length: f64,
        /// Shear modulus in K = ∫ 2μ ε(u):ε(v) − σ ∫ u·v.
        mu: f64,
        /// Shift σ (σ > 0 large enough makes K indefinite).
        shift: f64,
        /// Pressure block −c M_p.
        c: f64,
    }

    impl Default for Opts {
        fn default() -> Self {
            Self {
                clamp: Clamp::ThreeSides,
                length: 1.0,
                mu: 1.0,
                shift: 0.0,
                c: 0.0,
            }
        }
    }

    /// A saddle-point matrix in full symmetric CSR.
    struct System {
        n_u: usize,
        /// Node of each velocity unknown pair (2k, 2k + 1).
        coords: Vec<[f64; 2]>,
        row_ptr: Vec<u32>,
        col_idx: Vec<u32>,
        values: Vec<f64>,
        signs: Vec<i8>,
    }

    impl System {
        fn n(&self) -> usize {
            self.signs.len()
        }

        fn mul(&self, x: &[f64]) -> Vec<f64> {
            (0..self.n())
                .map(|i| {
                    let (a, b) = (self.row_ptr[i] as usize, self.row_ptr[i + 1] as usize);
                    (a..b)
                        .map(|k| self.values[k] * x[self.col_idx[k] as usize])
                        .sum()
                })
                .collect()
        }

        fn solver(&self, params: SparseDirectParams) -> SparseDirectSolver {
            SparseDirectSolver::new(self.n(), &self.row_ptr, &self.col_idx, &self.signs, params)
                .unwrap()
        }
    }

    /// Stokes-like saddle-point system: P1-iso-P2 velocity (P1 on the uniform refinement of the
    /// pressure mesh, the pattern of Taylor–Hood P2) and P1 pressure on a structured nc × nc
    /// mesh; an inf-sup stable pair, so the matrix is nonsingular for `Clamp::ThreeSides`.
    fn stokes(nc: usize, o: Opts) -> System {
        let (lx, ly) = (2.0 * o.length, o.length);
        let coarse = structured_rectangle(lx, ly, nc, nc).unwrap();
        let np = coarse.n_nodes();
        let mut points = coarse.points.clone();
        let mut mid: HashMap<(usize, usize), usize> = HashMap::new();
        let mut midpoint = |a: usize, b: usize, points: &mut Vec<[f64; 2]>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                let (p, q) = (points[a], points[b]);
                points.push([0.5 * (p[0] + q[0]), 0.5 * (p[1] + q[1])]);
                points.len() - 1
            })
        };
        // Fine triangles, parent, and barycentric coordinates of their vertices in the parent.
        let mut fine: Vec<([usize; 3], usize, [[f64; 3]; 3])> = Vec::new();
        for (t, &[v0, v1, v2]) in coarse.triangles.iter().enumerate() {
            let m01 = midpoint(v0, v1, &mut points);
            let m12 = midpoint(v1, v2, &mut points);
            let m20 = midpoint(v2, v0, &mut points);
            let (b0, b1, b2) = ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]);
            let (b01, b12, b20) = ([0.5, 0.5, 0.0], [0.0, 0.5, 0.5], [0.5, 0.0, 0.5]);
            fine.push(([v0, m01, m20], t, [b0, b01, b20]));
            fine.push(([m01, v1, m12], t, [b01, b1, b12]));
            fine.push(([m20, m12, v2], t, [b20, b12, b2]));
            fine.push(([m01, m12, m20], t, [b01, b12, b20]));
        }
        let tol = 1e-9 * o.length;
        let clamped = |p: [f64; 2]| {
            p[0] < tol
                || p[1] < tol
                || p[1] > ly - tol
                || (o.clamp == Clamp::All && p[0] > lx - tol)
        };
        let mut vel_dof = vec![[usize::MAX; 2]; points.len()];
        let (mut n_u, mut coords) = (0, Vec::new());
        for (a, &p) in points.iter().enumerate() {
            if !clamped(p) {
                vel_dof[a] = [n_u, n_u + 1];
                n_u += 2;
                coords.push(p);
            }
        }
        let n = n_u + np;
        let mut trip: Vec<(u32, u32, f64)> = (n_u..n).map(|i| (i as u32, i as u32, 0.0)).collect();
        for (tri, parent, bary) in &fine {
            let e = P1Triangle::new(&[points[tri[0]], points[tri[1]], points[tri[2]]]);
            let (g, m) = (e.gradients, consistent_mass(e.area));
            let pv = coarse.triangles[*parent];
            for a in 0..3 {
                for ca in 0..2 {
                    let i = vel_dof[tri[a]][ca];
                    if i == usize::MAX {
                        continue;
                    }
                    for b in 0..3 {
                        let j = vel_dof[tri[b]][ca];
                        if j != usize::MAX {
                            let v = o.mu * e.area * g[a].dot(&g[b]) - o.shift * m[a][b];
                            trip.push((i as u32, j as u32, v));
                        }
                        for cb in 0..2 {
                            let j = vel_dof[tri[b]][cb];
                            if j != usize::MAX {
                                let v = o.mu * e.area * g[a][cb] * g[b][ca];
                                trip.push((i as u32, j as u32, v));
                            }
                        }
                    }
                    // B_ik = −∫_T q_k ∂φ_a/∂x_ca, ∫_T q_k = |T| · mean of q_k at the vertices.
                    for k in 0..3 {
                        let q_mean = (bary[0][k] + bary[1][k] + bary[2][k]) / 3.0;
                        let v = -g[a][ca] * e.area * q_mean;
                        let p = (n_u + pv[k]) as u32;
                        trip.push((i as u32, p, v));
                        trip.push((p, i as u32, v));
                    }
                }
            }
        }
        if o.c != 0.0 {
            for (t, tri) in coarse.triangles.iter().enumerate() {
                let m = consistent_mass(P1Triangle::new(&coarse.triangle_points(t)).area);
                for a in 0..3 {
                    for b in 0..3 {
                        let (i, j) = ((n_u + tri[a]) as u32, (n_u + tri[b]) as u32);
                        trip.push((i, j, -o.c * m[a][b]));
                    }
                }
            }
        }
        trip.sort_unstable_by_key(|&(i, j, _)| ((i as u64) << 32) | j as u64);
        let mut row_ptr = vec![0u32; n + 1];
        let (mut col_idx, mut values) = (Vec::new(), Vec::<f64>::new());
        let mut last = (u32::MAX, u32::MAX);
        for (i, j, v) in trip {
            if (i, j) == last {
                *values.last_mut().unwrap() += v;
            } else {
                col_idx.push(j);
                values.push(v);
                row_ptr[i as usize + 1] += 1;
                last = (i, j);
            }
        }
        for i in 0..n {
            row_ptr[i + 1] += row_ptr[i];
        }
        let signs = (0..n).map(|i| if i < n_u { 1 } else { -1 }).collect();
        System {
            n_u,
            coords,
            row_ptr,
            col_idx,
            values,
            signs,
        }
    }

    /// Deterministic pseudo-random vector in [−0.5, 0.5) plus a smooth part.
    fn manufactured(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed | 1;
        (0..n)
            .map(|i| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (i as f64 * 3e-3).sin() + (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect()
    }

    fn rel_diff(x: &[f64], y: &[f64]) -> f64 {
        let d: f64 = x.iter().zip(y).map(|(a, b)| (a - b).powi(2)).sum();
        (d / y.iter().map(|b| b * b).sum::<f64>()).sqrt()
    }

    /// Solves A x = A x_true; returns (info, relative error).
    fn recover(
        s: &mut SparseDirectSolver,
        sys: &System,
        seed: u64,
    ) -> Result<(DirectSolveInfo, f64), SparseDirectError> {
        let x_true = manufactured(sys.n(), seed);
        let mut x = sys.mul(&x_true);
        let info = s.solve_in_place(&mut x)?;
        Ok((info, rel_diff(&x, &x_true)))
    }

    fn params(method: DirectMethod) -> SparseDirectParams {
        SparseDirectParams {
            method,
            ..Default::default()
        }
    }

    const METHODS: [DirectMethod; 3] = [
        DirectMethod::Ldlt,
        DirectMethod::Lu,
        DirectMethod::StaticPivotLu,
    ];

    // (a) Exactly incompressible Stokes-like system (zero pressure block): every method, serial
    // and parallel, recovers a manufactured solution. The solver guarantees the relative residual
    // (≤ 1e-12 by default); the error is at most κ times that, and κ ≲ 1e3 here (h = 1/24, unit
    // coefficients; the probe measures ‖Â⁻¹‖∞ ≈ 50), so 1e-10 is a safe bound (observed ≈ 1e-14).
    // LDLᵀ regularises the zero pressure pivots that AMD eliminates first, so it takes one
    // refinement step; the static-pivot LU eliminates each pressure after its couplings.
    #[test]
    fn zero_pressure_block_is_solved_by_every_method() {
        let sys = stokes(24, Opts::default());
        for method in METHODS {
            for parallel in [false, true] {
                let mut s = sys.solver(SparseDirectParams {
                    parallel,
                    ..params(method)
                });
                assert_eq!(s.method(), method);
                s.factorize(&sys.values).unwrap();
                let (info, err) = recover(&mut s, &sys, 1).unwrap();
                assert!(info.relative_residual <= 1e-12, "{method:?}: {info:?}");
                assert!(err < 1e-10, "{method:?}: error {err:e}");
                if method == DirectMethod::Ldlt {
                    let f = s.factor_info().unwrap();
                    assert!(f.regularized_pivots > 0, "{f:?}");
                    // Inertia of a stable saddle matrix with K SPD: exactly n_p negative pivots.
                    assert_eq!(f.negative_pivots, sys.n() - sys.n_u);
                    assert!(info.refinement_iterations >= 1);
                    assert!(s.nnz_factor() > sys.col_idx.len() / 2);
                }
            }
        }
    }

    // (a′) Non-symmetric values on the symmetric pattern (B scaled by 1.5 above the diagonal,
    // K made non-symmetric by 0.3 of a skew part): both LUs recover the solution to the bound of
    // (a), and LDLᵀ, which reads one triangle, is not what this is for.
    #[test]
    fn non_symmetric_values_are_solved_by_both_lus() {
        let mut sys = stokes(24, Opts::default());
        for i in 0..sys.n() {
            for k in sys.row_ptr[i] as usize..sys.row_ptr[i + 1] as usize {
                let j = sys.col_idx[k] as usize;
                if i < sys.n_u && j >= sys.n_u {
                    sys.values[k] *= 1.5;
                } else if i < sys.n_u && j < sys.n_u && i != j {
                    sys.values[k] *= if i < j { 1.3 } else { 0.7 };
                }
            }
        }
        for method in [DirectMethod::Lu, DirectMethod::StaticPivotLu] {
            let mut s = sys.solver(params(method));
            s.factorize(&sys.values).unwrap();
            let (info, err) = recover(&mut s, &sys, 7).unwrap();
            assert!(
                info.relative_residual <= 1e-12 && err < 1e-10,
                "{method:?}: {info:?} {err:e}"
            );
        }
    }

    // (b) Nearly incompressible variant, pressure block −C with C = M_p/κ SPD: the matrix is
    // quasi-definite, no pivot needs regularisation and the first solve is already at rounding
    // level. Same error bound as (a), with the same κ estimate.
    #[test]
    fn negative_definite_pressure_block_needs_no_regularisation() {
        let sys = stokes(
            24,
            Opts {
                c: 1e-2,
                ..Default::default()
            },
        );
        for method in METHODS {
            let mut s = sys.solver(params(method));
            s.factorize(&sys.values).unwrap();
            let (info, err) = recover(&mut s, &sys, 2).unwrap();
            assert!(
                info.relative_residual <= 1e-12 && err < 1e-10,
                "{method:?}: {info:?} {err:e}"
            );
            if method == DirectMethod::Ldlt {
                assert_eq!(s.factor_info().unwrap().regularized_pivots, 0);
                assert_eq!(info.refinement_iterations, 0);
            }
        }
    }

    // (c) K = ∫ 2με:ε − σ ∫ u·v with σ = 60 above its lowest eigenvalues (shown by a smooth field
    // of negative energy), the saddle matrix still nonsingular. Natural-sign LDLᵀ and LU recover
    // the solution (bound as in (a); the probe's ‖Â⁻¹‖∞ grows only to ≈ 140); the LDLᵀ
    // inertia counts the extra negative directions of K on ker Bᵀ. Forcing displacement pivots
    // positive (`PivotSigns::Enforce`) replaces genuinely negative pivots, and that failure must
    // be reported, not returned as a solution.
    #[test]
    fn indefinite_displacement_block_is_handled() {
        let sys = stokes(
            24,
            Opts {
                shift: 60.0,
                ..Default::default()
            },
        );
        // v = (sin(πx/4) sin(πy), 0): vᵀ K v < 0.
        let v: Vec<f64> = (0..sys.n_u)
            .map(|i| {
                let p = sys.coords[i / 2];
                if i % 2 == 0 {
                    (std::f64::consts::PI * p[0] / 4.0).sin() * (std::f64::consts::PI * p[1]).sin()
                } else {
                    0.0
                }
            })
            .collect();
        let energy: f64 = (0..sys.n_u)
            .map(|i| {
                (sys.row_ptr[i] as usize..sys.row_ptr[i + 1] as usize)
                    .filter(|&k| (sys.col_idx[k] as usize) < sys.n_u)
                    .map(|k| v[i] * sys.values[k] * v[sys.col_idx[k] as usize])
                    .sum::<f64>()
            })
            .sum();
        assert!(energy < 0.0, "K should be indefinite: vᵀKv = {energy}");
        for method in METHODS {
            let mut s = sys.solver(params(method));
            s.factorize(&sys.values).unwrap();
            let (info, err) = recover(&mut s, &sys, 3).unwrap();
            assert!(
                info.relative_residual <= 1e-12 && err < 1e-10,
                "{method:?}: {info:?} {err:e}"
            );
        }
        let mut s = sys.solver(params(DirectMethod::Ldlt));
        s.factorize(&sys.values).unwrap();
        assert!(s.factor_info().unwrap().negative_pivots > sys.n() - sys.n_u);
        let mut s = sys.solver(SparseDirectParams {
            pivot_signs: PivotSigns::Enforce,
            ..params(DirectMethod::Ldlt)
        });
        let r = s
            .factorize(&sys.values)
            .and_then(|_| recover(&mut s, &sys, 3));
        assert!(
            matches!(
                r,
                Err(SparseDirectError::Singular { .. } | SparseDirectError::NotConverged { .. })
            ),
            "{r:?}"
        );
    }

    // (d) One symbolic analysis, several numeric factorisations on the same pattern: a second
    // matrix in physical units (μ = 10 kPa in Pa, lengths in m, L = 1 cm, plus a mass shift)
    // differs from the first by orders of magnitude in every block, which the equilibration
    // absorbs. The manufactured solution has physical magnitudes too (u ~ 1e-3 L, p ~ 1e-2 μ),
    // for which κ of the equilibrated system is as in (a); the residual is again asserted at
    // 1e-12 and the error at 1e-10. Finally the first matrix again, to check no state leaks.
    #[test]
    fn refactorisation_reuses_the_symbolic_analysis() {
        let unit = stokes(24, Opts::default());
        let physical = stokes(
            24,
            Opts {
                length: 1e-2,
                mu: 1e4,
                shift: 1e4 * 30.0 / 1e-4,
                ..Default::default()
            },
        );
        assert_eq!(unit.col_idx, physical.col_idx);
        for method in METHODS {
            let mut s = unit.solver(params(method));
            for (sys, u_scale, p_scale) in
                [(&unit, 1.0, 1.0), (&physical, 1e-5, 1e2), (&unit, 1.0, 1.0)]
            {
                s.factorize(&sys.values).unwrap();
                let mut x_true = manufactured(sys.n(), 4);
                for (i, x) in x_true.iter_mut().enumerate() {
                    *x *= if i < sys.n_u { u_scale } else { p_scale };
                }
                let mut x = sys.mul(&x_true);
                let info = s.solve_in_place(&mut x).unwrap();
                let err = rel_diff(&x, &x_true);
                assert!(
                    info.relative_residual <= 1e-12 && err < 1e-10,
                    "{method:?}: {info:?} {err:e}"
                );
            }
        }
    }

    // (f) A kept factorisation refined against a nearby matrix (K with μ 2 % higher, as a
    // Newton Jacobian of a nearby state): the refinement contracts the residual by about 0.02
    // per step, so the solver's own tolerance (1e-12) takes several steps, a looser one fewer.
    // With a step limit below what the contraction predicts, the solve gives up early
    // (NotConverged after fewer steps than the limit), and with a limit above it, it converges
    // exactly as without one.
    #[test]
    fn a_kept_factorisation_refines_to_the_asked_tolerance_or_gives_up_early() {
        let old = stokes(24, Opts::default());
        let new = stokes(
            24,
            Opts {
                mu: 1.02,
                ..Default::default()
            },
        );
        for method in METHODS {
            let mut s = old.solver(params(method));
            s.factorize(&old.values).unwrap();
            s.update_values_keep_factor(&new.values).unwrap();
            let b = new.mul(&manufactured(new.n(), 5));
            let mut tight_x = b.clone();
            let tight = s.solve_in_place(&mut tight_x).unwrap();
            let steps = tight.refinement_iterations;
            assert!(
                tight.relative_residual <= 1e-12 && steps >= 4,
                "{method:?}: {tight:?}"
            );
            let mut x = b.clone();
            let loose = s.solve_in_place_to(&mut x, 1e-4, None).unwrap();
            assert!(
                loose.relative_residual <= 1e-4 && loose.refinement_iterations < steps,
                "{method:?}: {loose:?} against {tight:?}"
            );
            let mut x = b.clone();
            match s.solve_in_place_to(&mut x, 0.0, Some(steps - 2)) {
                Err(SparseDirectError::NotConverged { iterations, .. }) => {
                    assert!(
                        (1..steps - 2).contains(&iterations),
                        "{method:?}: {iterations}"
                    )
                }
                other => panic!("{method:?}: {other:?}"),
            }
            let mut x = b.clone();
            let limited = s.solve_in_place_to(&mut x, 0.0, Some(steps + 1)).unwrap();
            assert_eq!(limited, tight, "{method:?}");
            assert_eq!(x, tight_x, "{method:?}");
        }
    }

    // (e) Singular matrices give typed errors. All-clamped velocity leaves the pressure defined up
    // to a constant: with the default probe, both methods refuse the factorisation (the
    // regularised LDLᵀ factor is itself nonsingular, so only the probe sees it). Without the
    // probe, a right-hand side outside the range cannot be matched and refinement reports
    // NotConverged. A pivot that vanishes by cancellation (C ≈ 0 but nonzero) is caught by the
    // LDLᵀ pivot inspection without the probe, and so is a zero row (a pressure unknown decoupled
    // from everything), which LU reports through its breakdown.
    #[test]
    fn singular_matrices_give_typed_errors() {
        let sys = stokes(
            24,
            Opts {
                clamp: Clamp::All,
                ..Default::default()
            },
        );
        for method in METHODS {
            let mut s = sys.solver(params(method));
            assert_eq!(
                s.factorize(&sys.values),
                Err(SparseDirectError::Singular { pivot: None }),
                "{method:?}"
            );
            assert_eq!(
                s.solve_in_place(&mut vec![1.0; sys.n()]),
                Err(SparseDirectError::NotFactorized)
            );
        }
        let no_probe = SparseDirectParams {
            singularity_probe: false,
            ..params(DirectMethod::Ldlt)
        };
        let mut s = sys.solver(no_probe);
        s.factorize(&sys.values).unwrap();
        // b with a nonzero mean pressure residual is outside the range (Σ_p (Bᵀu)_p = 0).
        let mut b = sys.mul(&manufactured(sys.n(), 5));
        for v in &mut b[sys.n_u..] {
            *v += 1e-3;
        }
        assert!(
            matches!(
                s.solve_in_place(&mut b),
                Err(SparseDirectError::NotConverged { .. })
            ),
            "inconsistent right-hand side"
        );
        let tiny_c = stokes(
            24,
            Opts {
                clamp: Clamp::All,
                c: 1e-30,
                ..Default::default()
            },
        );
        let mut s = tiny_c.solver(no_probe);
        assert!(matches!(
            s.factorize(&tiny_c.values),
            Err(SparseDirectError::Singular { pivot: Some(_) })
        ));
        // Zero row and column of the last pressure unknown (pattern unchanged).
        let ok = stokes(24, Opts::default());
        let last = ok.n() - 1;
        let mut values = ok.values.clone();
        for i in 0..ok.n() {
            for k in ok.row_ptr[i] as usize..ok.row_ptr[i + 1] as usize {
                if i == last || ok.col_idx[k] as usize == last {
                    values[k] = 0.0;
                }
            }
        }
        for method in METHODS {
            for probe in [true, false] {
                let mut s = ok.solver(SparseDirectParams {
                    singularity_probe: probe,
                    ..params(method)
                });
                let r = s
                    .factorize(&values)
                    .and_then(|_| recover(&mut s, &ok, 6).map(|_| ()));
                assert!(
                    matches!(r, Err(SparseDirectError::Singular { .. })),
                    "{method:?} {probe}: {r:?}"
                );
            }
        }
    }

    // Malformed input gives typed errors (pattern, signs, non-finite values or right-hand side);
    // b = 0 returns x = 0 without a solve.
    #[test]
    fn invalid_input_is_rejected() {
        let sys = stokes(4, Opts::default());
        let n = sys.n();
        let new = |rp: &[u32], ci: &[u32], signs: &[i8]| {
            SparseDirectSolver::new(n, rp, ci, signs, SparseDirectParams::default()).map(|_| ())
        };
        assert!(new(&sys.row_ptr, &sys.col_idx, &sys.signs).is_ok());
        assert!(matches!(
            new(&sys.row_ptr[..n], &sys.col_idx, &sys.signs),
            Err(SparseDirectError::InvalidPattern(_))
        ));
        let mut signs = sys.signs.clone();
        signs[0] = 0;
        assert!(matches!(
            new(&sys.row_ptr, &sys.col_idx, &signs),
            Err(SparseDirectError::InvalidPattern(_))
        ));
        // Unsorted columns, then an unsymmetric pattern (row 0 drops its last neighbour).
        let mut ci = sys.col_idx.clone();
        ci.swap(0, 1);
        assert!(matches!(
            new(&sys.row_ptr, &ci, &sys.signs),
            Err(SparseDirectError::InvalidPattern(_))
        ));
        let (mut rp, mut ci) = (sys.row_ptr.clone(), sys.col_idx.clone());
        ci.remove(rp[1] as usize - 1);
        for p in &mut rp[1..] {
            *p -= 1;
        }
        assert!(matches!(
            new(&rp, &ci, &sys.signs),
            Err(SparseDirectError::InvalidPattern(_))
        ));
        let mut s = sys.solver(SparseDirectParams::default());
        let mut values = sys.values.clone();
        values[3] = f64::NAN;
        assert_eq!(
            s.factorize(&values),
            Err(SparseDirectError::NonFiniteValue { entry: 3 })
        );
        s.factorize(&sys.values).unwrap();
        let mut b = vec![0.0; n];
        let info = s.solve_in_place(&mut b).unwrap();
        assert_eq!(
            (info.relative_residual, b.iter().all(|&v| v == 0.0)),
            (0.0, true)
        );
        b[1] = f64::INFINITY;
        assert_eq!(
            s.solve_in_place(&mut b),
            Err(SparseDirectError::NonFiniteRhs)
        );
    }
}
