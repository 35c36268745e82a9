//! Parameters and report of Newton's method (Params / Info, as faer's CG; the failure is
//! [`super::mechanics::MechanicsError`]).
//!
//! The iteration is [`super::mechanics::newton::solve`], over either mechanics formulation: each step
//! solves J δ = −R with the consistent tangent J = ∂R/∂x and takes x ← x + αδ, where α is found
//! by backtracking (α = 1, ½, ¼, …) until the scaled residual norm decreases by the Armijo factor
//! (1 − c α) and no quadrature point inverts (J ≤ 0).

/// Settings of a Newton solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonParams {
    /// Converged when the scaled residual ≤ `rel_tol` × the first residual of this solve with
    /// the boundary data in place (after the step that imposes new data, if any) …
    pub rel_tol: f64,
    /// … or ≤ `abs_tol` (the scaled residual is dimensionless, see `TaylorHoodSolver`).
    pub abs_tol: f64,
    /// Newton iterations before giving up.
    pub max_iter: usize,
    /// Halvings of the step length tried by the line search.
    pub max_line_search: usize,
    /// Armijo constant c of the sufficient-decrease test ρ(α) ≤ (1 − cα) ρ(0).
    pub armijo: f64,
    /// Times a failed load (or time) increment is halved and retried before the run stops.
    pub max_step_cuts: usize,
}

impl Default for NewtonParams {
    fn default() -> Self {
        Self {
            rel_tol: 1e-9,
            abs_tol: 1e-12,
            max_iter: 25,
            max_line_search: 10,
            armijo: 1e-4,
            max_step_cuts: 6,
        }
    }
}

/// What a converged Newton solve did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NewtonInfo {
    /// Newton iterations (linear solves) performed.
    pub iterations: usize,
    /// Scaled residual norm before each iteration and at convergence.
    pub residual_history: Vec<f64>,
    /// Accepted step length of each iteration.
    pub step_lengths: Vec<f64>,
    /// Seconds spent assembling residuals and Jacobians.
    pub assembly_seconds: f64,
    /// Seconds spent in numeric factorisations.
    pub factor_seconds: f64,
    /// Seconds of each numeric factorisation, in order.
    pub factor_seconds_each: Vec<f64>,
    /// Seconds spent in triangular solves (with iterative refinement).
    pub solve_seconds: f64,
    /// Iterations whose linear system was solved with an earlier factorisation, refined against
    /// the new matrix, instead of a new one.
    pub reused_factorizations: usize,
    /// Refinement steps of all linear solves, those of a kept factorisation that was then given
    /// up included (each a triangular solve and a matrix product).
    pub refinement_steps: usize,
}

/// Observed convergence order estimated from the last three residuals before convergence,
/// log(ρₖ₊₁/ρₖ) / log(ρₖ/ρₖ₋₁) (≈ 2 for Newton with the exact tangent).
pub fn observed_order(history: &[f64]) -> Option<f64> {
    let n = history.len();
    if n < 3 {
        return None;
    }
    let (a, b, c) = (history[n - 3], history[n - 2], history[n - 1]);
    if !(a > 0.0 && b > 0.0 && c > 0.0) || a == b {
        return None;
    }
    Some((c / b).ln() / (b / a).ln())
}
