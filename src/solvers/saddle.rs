//! Sparse direct solver for symmetric indefinite saddle-point systems
//!
//! $$ A = \begin{pmatrix} K & B \\ B^\top & -C \end{pmatrix}, $$
//!
//! the Jacobian of the mixed (displacement / pressure) mechanics, with C = 0 (exactly
//! incompressible) or C symmetric positive semi-definite (nearly incompressible). K is usually
//! SPD but may lose definiteness at large strain.
//!
//! [`SaddlePointSolver::new`] does the symbolic analysis of the pattern once;
//! [`SaddlePointSolver::factorize`] refactorises new values on that pattern (Newton iterations,
//! load steps); [`SaddlePointSolver::solve_in_place`] solves and iteratively refines against the
//! stored exact matrix until the residual meets [`SaddleParams::refinement_rel_tol`], and reports
//! the residual reached.
//!
//! Every factorisation first equilibrates A symmetrically (Ruiz scaling Â = S A S with S
//! diagonal, rounded to powers of two so that Â is exact): K, B and C then have comparable
//! magnitudes whatever the units, and the regularisation thresholds are relative to entries of
//! order one.
//!
//! Methods ([`SaddleMethod`]):
//! * [`SaddleMethod::Ldlt`] (default): faer's supernodal LDLᵀ (AMD ordering) with *dynamic
//!   regularisation*: a pivot with |d| ≤ ε is replaced by ±δ. The zero pressure pivots that AMD
//!   eliminates before any of their displacement neighbours become −δ, so the factor is that of a
//!   matrix within δ of Â, and refinement removes the difference (one step at δ = 1e-8). Each
//!   regularised pivot is then recomputed from the factor: one that is ≈ 0 only by cancellation
//!   (|d| ≤ τ Σ|L²d| of its updates), or an isolated zero row, means a singular matrix and is
//!   reported as [`SaddleError::Singular`], also when the right-hand side would be consistent.
//! * [`SaddleMethod::Lu`]: faer's supernodal LU with partial pivoting (COLAMD ordering), the
//!   fallback: no sign assumptions, but several times the fill and time. Singularity shows as a
//!   breakdown, or as an enormous response to a probe solve done after each factorisation.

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

/// Factorisation used by [`SaddlePointSolver`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SaddleMethod {
    /// Supernodal LDLᵀ with dynamic pivot regularisation (symmetric: half the storage of LU).
    Ldlt,
    /// Supernodal LU with partial pivoting (robust, more fill).
    Lu,
}

/// Which sign the LDLᵀ regularisation gives a pivot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PivotSigns {
    /// Pivots keep their computed sign; only |d| ≤ ε is replaced, by −δ for a pressure unknown
    /// whose diagonal entry is zero and by ±δ with the pivot's own sign otherwise. An indefinite K
    /// is factorised as it is, and [`SaddleFactorInfo::negative_pivots`] is the true inertia.
    Natural,
    /// Every pivot gets the sign of `signs` (faer's `dynamic_regularization_signs`): a
    /// displacement pivot ≤ ε becomes +δ, a pressure pivot ≥ −ε becomes −δ. Exactly right while
    /// K is positive definite; once K is indefinite a pivot of the wrong sign is replaced, the
    /// factor is far from A and refinement fails.
    Enforce,
}

/// Parameters of [`SaddlePointSolver`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SaddleParams {
    /// Factorisation.
    pub method: SaddleMethod,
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
    /// displacement unknowns) and report [`SaddleError::Singular`] when ‖F⁻¹w‖∞ is implausibly
    /// large: ≥ 10⁻²/δ for LDLᵀ (a singular A is factorised as A + E with ‖E‖ ≤ δ, whose inverse
    /// then has norm ≳ 1/δ; the constant-pressure mode of an all-clamped body gives ≫ 1/δ), ≥
    /// 10⁻⁴/ε_mach for LU (a rounding-level pivot). Costs one solve (≈ 7 % of an LDLᵀ
    /// factorisation); it is what detects a singular A whose regularised factor is nonsingular.
    pub singularity_probe: bool,
    /// Run the numeric factorisation and the triangular solves on rayon's global pool (refinement
    /// products always use it).
    pub parallel: bool,
}

impl Default for SaddleParams {
    fn default() -> Self {
        Self {
            method: SaddleMethod::Ldlt,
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
pub struct SaddleSolveInfo {
    /// Refinement steps performed after the first solve.
    pub refinement_iterations: usize,
    /// ‖b − A x‖₂ / ‖b‖₂ of the returned x (0 for b = 0).
    pub relative_residual: f64,
    /// The same in the equilibrated norm, ‖S(b − A x)‖₂ / ‖S b‖₂ (unit-independent).
    pub scaled_relative_residual: f64,
}

/// Pivots of the last LDLᵀ factorisation (see [`SaddlePointSolver::factor_info`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SaddleFactorInfo {
    /// Pivots replaced by ±δ.
    pub regularized_pivots: usize,
    /// Negative pivots: by Sylvester's law of inertia the number of negative eigenvalues of the
    /// factorised (regularised) matrix. With [`PivotSigns::Natural`] and a nonsingular A this is
    /// n_p + (negative eigenvalues of K on the kernel of Bᵀ): more than the number of pressure
    /// unknowns signals a loss of stability of the constrained problem.
    pub negative_pivots: usize,
}

/// Failure of [`SaddlePointSolver`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SaddleError {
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
    /// [`SaddlePointSolver::solve_in_place`] without a successful factorisation.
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
}

/// Sparse direct solver for symmetric indefinite saddle-point matrices with reusable symbolic
/// analysis and iterative refinement.
pub struct SaddlePointSolver {
    params: SaddleParams,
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
    factor_info: Option<SaddleFactorInfo>,
    factor_buffer: MemBuffer,
    solve_buffer: MemBuffer,
    // Refinement work vectors (scaled space).
    bs: Vec<f64>,
    y: Vec<f64>,
    r: Vec<f64>,
    y_best: Vec<f64>,
    factorized: bool,
    /// TEMP
    pub lu_probe: f64,
}

impl std::fmt::Debug for SaddlePointSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SaddlePointSolver")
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
        if e < s {
            return Err(format!("row_ptr decreases at row {i}"));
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
) -> Result<SaddleFactorInfo, SaddleError> {
    let n = sn.nrows();
    let f = SupernodalLdltRef::new(sn, l_values);
    let mut d = vec![0.0; n];
    let mut marked = vec![false; n];
    let mut info = SaddleFactorInfo {
        regularized_pivots: 0,
        negative_pivots: 0,
    };
    for s in 0..sn.n_supernodes() {
        let (m, start) = (f.supernode(s).val(), f.supernode(s).start());
        for j in 0..m.ncols() {
            let dj = m[(j, j)];
            if !dj.is_finite() {
                return Err(SaddleError::Singular {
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
        if std::env::var("SADDLE_DEBUG").is_ok() && scale > 0.0 {
            eprintln!(
                "  reg pivot {p}: a {a:e} orig {:e} scale {scale:e} ratio {:e}",
                a - update[p],
                (a - update[p]).abs() / scale
            );
        }
        let singular = if scale == 0.0 {
            !coupled_below[p]
        } else {
            (a - update[p]).abs() <= tol * scale
        };
        if singular {
            return Err(SaddleError::Singular { pivot: Some(p) });
        }
    }
    Ok(info)
}

impl SaddlePointSolver {
    /// Symbolic analysis of the pattern: a full symmetric CSR matrix (both triangles stored,
    /// strictly increasing columns per row, diagonal present in every row, also when it is zero);
    /// `signs[i]` is +1 for displacement and −1 for pressure unknowns.
    ///
    /// # Errors
    /// [`SaddleError::InvalidPattern`] for a malformed pattern or signs,
    /// [`SaddleError::Symbolic`] if faer's analysis fails (out of memory).
    pub fn new(
        n: usize,
        row_ptr: &[u32],
        col_idx: &[u32],
        signs: &[i8],
        params: SaddleParams,
    ) -> Result<Self, SaddleError> {
        let diag_pos = check_pattern(n, row_ptr, col_idx).map_err(SaddleError::InvalidPattern)?;
        if signs.len() != n || signs.iter().any(|&s| s != 1 && s != -1) {
            return Err(SaddleError::InvalidPattern(
                "signs must have length n and entries ±1".into(),
            ));
        }
        let pattern = SymbolicSparseColMatRef::new_checked(n, n, row_ptr, None, col_idx);
        let par = Self::par_of(&params);
        let (factor, factor_req, solve_req) = match params.method {
            SaddleMethod::Ldlt => {
                let symbolic = factorize_symbolic_cholesky(
                    pattern,
                    Side::Lower,
                    SymmetricOrdering::Amd,
                    CholeskySymbolicParams {
                        // One code path (and a supernodal D to inspect) at every size.
                        supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
                        ..Default::default()
                    },
                )
                .map_err(|e| SaddleError::Symbolic(format!("{e:?}")))?;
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
            SaddleMethod::Lu => {
                let symbolic = factorize_symbolic_lu(pattern, LuSymbolicParams::default())
                    .map_err(|e| SaddleError::Symbolic(format!("{e:?}")))?;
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
            y_best: vec![0.0; n],
            factorized: false,
            lu_probe: 0.0,
        })
    }

    fn par_of(params: &SaddleParams) -> Par {
        if params.parallel {
            Par::rayon(0)
        } else {
            Par::Seq
        }
    }

    /// The factorisation in use.
    pub fn method(&self) -> SaddleMethod {
        self.params.method
    }

    /// The parameters.
    pub fn params(&self) -> &SaddleParams {
        &self.params
    }

    /// Stored entries of the factor L (LDLᵀ: fixed by the symbolic analysis, dense supernodal
    /// blocks included). 0 for LU, whose fill depends on the pivoting and is not reported by
    /// faer.
    pub fn nnz_factor(&self) -> usize {
        match &self.factor {
            Factor::Ldlt { l_values, .. } => l_values.len(),
            Factor::Lu { .. } => 0,
        }
    }

    /// Pivot statistics of the last successful LDLᵀ factorisation (`None` for LU or before one).
    pub fn factor_info(&self) -> Option<SaddleFactorInfo> {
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
        let s: &[f64] = scale;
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
    /// [`SaddleError::NonFiniteValue`] for a NaN or infinite entry; [`SaddleError::Singular`]
    /// for a singular matrix (see the module documentation for what is detected);
    /// [`SaddleError::Internal`] if faer runs out of memory. After an error the solver is not
    /// factorised.
    ///
    /// # Panics
    /// If `values.len()` differs from the number of stored entries.
    pub fn factorize(&mut self, values: &[f64]) -> Result<(), SaddleError> {
        assert_eq!(
            values.len(),
            self.col_idx.len(),
            "one value per stored entry"
        );
        self.factorized = false;
        self.factor_info = None;
        if let Some(entry) = values.iter().position(|v| !v.is_finite()) {
            return Err(SaddleError::NonFiniteValue { entry });
        }
        self.equilibrate(values);
        match self.params.method {
            SaddleMethod::Ldlt => self.factorize_ldlt()?,
            SaddleMethod::Lu => self.factorize_lu()?,
        }
        if self.params.singularity_probe {
            self.probe()?;
        }
        self.factorized = true;
        Ok(())
    }

    /// The singularity probe of [`SaddleParams::singularity_probe`].
    fn probe(&mut self) -> Result<(), SaddleError> {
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
            SaddleMethod::Ldlt => 1e-2 / self.params.regularization_delta,
            SaddleMethod::Lu => 1e-4 / f64::EPSILON,
        };
        self.lu_probe = growth;
        if !(growth < limit) {
            return Err(SaddleError::Singular { pivot: None });
        }
        Ok(())
    }

    fn factorize_ldlt(&mut self) -> Result<(), SaddleError> {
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
        // Natural signs: a zero pressure diagonal is given the sign −0·ε (a subnormal −1e-308, far
        // below rounding of any update) so that faer regularises it to −δ, not +δ; restored below.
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
            LdltError::ZeroPivot { index } => SaddleError::Singular { pivot: Some(index) },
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
        if l_values.iter().any(|v| !v.is_finite()) {
            return Err(SaddleError::Singular { pivot: None });
        }
        self.factor_info = Some(info);
        Ok(())
    }

    fn factorize_lu(&mut self) -> Result<(), SaddleError> {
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
                LuError::SymbolicSingular { index } => SaddleError::Singular { pivot: Some(index) },
                LuError::Generic(e) => SaddleError::Internal(format!("{e:?}")),
            })?;
        Ok(())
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
        match &self.factor {
            Factor::Ldlt {
                symbolic, l_values, ..
            } => LdltRef::<'_, u32, f64>::new(symbolic, l_values).solve_in_place_with_conj(
                Conj::No,
                rhs,
                par,
                stack,
            ),
            Factor::Lu { symbolic, numeric } => LuRef::<'_, u32, f64>::new_unchecked(
                symbolic, numeric,
            )
            .solve_in_place_with_conj(Conj::No, rhs, par, stack),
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
            .reduce(|| (0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1))
    }

    /// Solves A x = b in place (`rhs` holds b on entry, x on return): one solve with the factor
    /// followed by iterative refinement x ← x + F⁻¹(b − A x) against the stored matrix, until
    /// ‖b − A x‖₂ ≤ `refinement_rel_tol` ‖b‖₂.
    ///
    /// # Errors
    /// [`SaddleError::NotFactorized`] without a successful [`Self::factorize`];
    /// [`SaddleError::NonFiniteRhs`] for a NaN or infinite entry of b;
    /// [`SaddleError::Singular`] when the solve produces non-finite values;
    /// [`SaddleError::NotConverged`] when the tolerance is not met within
    /// `refinement_max_iter` steps or the residual stops decreasing (`rhs` then holds the
    /// iterate of smallest residual).
    ///
    /// # Panics
    /// If `rhs.len()` differs from the matrix size.
    pub fn solve_in_place(&mut self, rhs: &mut [f64]) -> Result<SaddleSolveInfo, SaddleError> {
        assert_eq!(rhs.len(), self.n, "right-hand side length");
        if !self.factorized {
            return Err(SaddleError::NotFactorized);
        }
        let b_norm = rhs.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !b_norm.is_finite() {
            return Err(SaddleError::NonFiniteRhs);
        }
        if b_norm == 0.0 {
            rhs.fill(0.0);
            return Ok(SaddleSolveInfo {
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
            return Err(SaddleError::Singular { pivot: None });
        }
        let tol = self.params.refinement_rel_tol;
        let mut best = (f64::INFINITY, f64::INFINITY);
        let mut iterations = 0;
        let result = loop {
            let (rr, rr_s) = self.residual();
            let (rel, rel_s) = (rr.sqrt() / b_norm, rr_s.sqrt() / bs_norm);
            if !(rel < best.0) {
                // No progress (or NaN): keep the best iterate and stop.
                break Err(SaddleError::NotConverged {
                    iterations,
                    relative_residual: best.0,
                });
            }
            best = (rel, rel_s);
            self.y_best.copy_from_slice(&self.y);
            if rel <= tol {
                break Ok(SaddleSolveInfo {
                    refinement_iterations: iterations,
                    relative_residual: rel,
                    scaled_relative_residual: rel_s,
                });
            }
            if iterations == self.params.refinement_max_iter {
                break Err(SaddleError::NotConverged {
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

        fn solver(&self, params: SaddleParams) -> SaddlePointSolver {
            SaddlePointSolver::new(self.n(), &self.row_ptr, &self.col_idx, &self.signs, params)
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
        let mut n_u = 0;
        for (a, &p) in points.iter().enumerate() {
            if !clamped(p) {
                vel_dof[a] = [n_u, n_u + 1];
                n_u += 2;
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
        s: &mut SaddlePointSolver,
        sys: &System,
        seed: u64,
    ) -> Result<(SaddleSolveInfo, f64), SaddleError> {
        let x_true = manufactured(sys.n(), seed);
        let mut x = sys.mul(&x_true);
        let info = s.solve_in_place(&mut x)?;
        Ok((info, rel_diff(&x, &x_true)))
    }

    #[test]
    #[ignore]
    fn experiment() {
        let cases: Vec<(&str, Opts)> = vec![
            ("zero C", Opts::default()),
            (
                "-C",
                Opts {
                    c: 1e-2,
                    ..Default::default()
                },
            ),
            (
                "-C big",
                Opts {
                    c: 1e2,
                    ..Default::default()
                },
            ),
            (
                "indef K",
                Opts {
                    shift: 60.0,
                    ..Default::default()
                },
            ),
            (
                "indef K2",
                Opts {
                    shift: 200.0,
                    ..Default::default()
                },
            ),
            (
                "units",
                Opts {
                    mu: 1e4,
                    length: 1e-2,
                    ..Default::default()
                },
            ),
            (
                "singular",
                Opts {
                    clamp: Clamp::All,
                    ..Default::default()
                },
            ),
            (
                "sing -C",
                Opts {
                    clamp: Clamp::All,
                    c: 1e-30,
                    ..Default::default()
                },
            ),
            (
                "sing ind",
                Opts {
                    clamp: Clamp::All,
                    shift: 60.0,
                    ..Default::default()
                },
            ),
        ];
        for (name, o) in cases {
            let sys = stokes(24, o);
            for (label, method, signs) in [
                ("ldlt enforce", SaddleMethod::Ldlt, PivotSigns::Enforce),
                ("ldlt natural", SaddleMethod::Ldlt, PivotSigns::Natural),
                ("lu", SaddleMethod::Lu, PivotSigns::Natural),
            ] {
                let mut s = sys.solver(SaddleParams {
                    method,
                    pivot_signs: signs,
                    ..Default::default()
                });
                let f = s.factorize(&sys.values);
                let r = f.clone().and_then(|_| recover(&mut s, &sys, 7));
                println!(
                    "{name:>9} n={} {label:>14}: {:?} {:?} probe {:e}",
                    sys.n(),
                    r,
                    s.factor_info(),
                    s.lu_probe
                );
            }
        }
    }
}
