//! The Newton driver of both mechanics formulations.
//!
//! A [`NewtonProblem`] assembles the residual R(x) and the consistent tangent J = ∂R/∂x of its
//! discretisation, measures residuals in its own dimensionless norm, and knows its
//! constrained dofs. [`solve`] iterates: lift the new boundary data (gap g = prescribed − x on
//! the constrained dofs, −K_fc·g into the free rows), test convergence, solve
//! J δ = −(R + K_fc g) (δ = g on constrained rows), and take x ← x + αδ with α from the
//! backtracking [`line_search`] (α = 1, ½, ¼, … until the Armijo decrease (1 − cα) and no
//! inversion). [`NewtonPolicy`] holds what the formulations do differently: whether the last
//! factorisation is tried first (refined against the new matrix), how accurately each Newton
//! system is then solved ([`Forcing`]: inexact Newton, ‖J δ + R‖ ≤ ηₖ ‖R‖), and a stall rule
//! for a residual at its rounding floor. [`increment_with_cuts`] halves a failing load or time
//! increment.

use super::{Inversion, MechanicsError};
use crate::solvers::newton::{NewtonInfo, NewtonParams};
use crate::solvers::{SparseDirectError, SparseDirectSolver};
use std::time::Instant;

/// A discretised quasi-static mechanics problem, as Newton's method sees it.
pub trait NewtonProblem: Sync {
    /// Scratch space of the assembly (element buffers).
    type Scratch: Send;

    /// Sets `gap[dof]` = prescribed value at (t, s) − `x[dof]` on every constrained dof and
    /// says whether any is non-zero (other entries are not read).
    fn constraint_gap(&self, x: &[f64], t: f64, s: f64, gap: &mut [f64]) -> bool;

    /// Whether dof `i` is free (not eliminated).
    fn is_free(&self, i: usize) -> bool;

    /// The residual R(x) at (t, s) into `out` (constrained rows zero), plus −K_fc·gap on the
    /// free rows when `gap` is given; with `jacobian`, the tangent (identity on the
    /// constrained rows and columns) into it.
    ///
    /// # Errors
    /// The inverted quadrature point of lowest element index, if any.
    #[allow(clippy::too_many_arguments)]
    fn assemble(
        &self,
        scratch: &mut Self::Scratch,
        x: &[f64],
        ta: &[f64],
        time_and_load: (f64, f64),
        jacobian: Option<&mut [f64]>,
        gap: Option<&[f64]>,
        out: &mut [f64],
    ) -> Result<(), Inversion>;

    /// The dimensionless norm of a residual (free rows).
    fn scaled_norm(&self, r: &[f64]) -> f64;

    /// Sets the constrained dofs of `x` to their values at (t, s).
    fn impose_constraints(&self, x: &mut [f64], t: f64, s: f64);
}

/// Accepting a residual that has stopped decreasing at its rounding floor: converged when the
/// last full step reduced it by less than `reduction` and it lies within `factor` × the
/// tolerance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StallRule {
    /// How far above the tolerance a stalled residual may be.
    pub factor: f64,
    /// A full step that keeps more than this fraction of the residual has stalled.
    pub reduction: f64,
}

/// The forcing term of inexact Newton (Eisenstat & Walker, SIAM J. Sci. Comput. 17 (1996)
/// 16–32, their choice 2 with γ = 0.9, α = 2): the Newton system of iteration k is solved to
/// the relative linear residual
///
/// ηₖ = min(η_max, max(γ (ρₖ/ρₖ₋₁)², γ ηₖ₋₁² if that exceeds 0.1, ½ τ/ρₖ)),
///
/// with ρ the scaled residual and τ the Newton tolerance; η₀ = η_max. Far from the solution
/// the system is solved loosely; as ρ falls quadratically so does η, which keeps Newton's
/// local convergence superlinear with the consistent tangent (their Theorem 2.2); and the last
/// term stops solving more accurately than the tolerance asks. The converged state meets the
/// same nonlinear tolerance as with exact solves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Forcing {
    /// η_max: the loosest relative linear residual.
    pub max: f64,
}

impl Forcing {
    const GAMMA: f64 = 0.9;

    /// ηₖ for the residual `rho` after `previous` = (ρₖ₋₁, ηₖ₋₁) (None at the first
    /// iteration) and the Newton tolerance `tol`.
    pub fn eta(&self, rho: f64, previous: Option<(f64, f64)>, tol: f64) -> f64 {
        let Some((rho_prev, eta_prev)) = previous else {
            return self.max;
        };
        let mut eta = Self::GAMMA * (rho / rho_prev).powi(2);
        let safeguard = Self::GAMMA * eta_prev * eta_prev;
        if safeguard > 0.1 {
            eta = eta.max(safeguard);
        }
        eta.max(0.5 * tol / rho).min(self.max)
    }
}

/// What the two formulations' Newton iterations do differently.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NewtonPolicy {
    /// Try the last factorisation first (refined against the new matrix), and factorise only
    /// when that refinement does not converge, or is predicted to need more than
    /// `refinement_step_limit` steps.
    pub reuse_factorization: bool,
    /// With `reuse_factorization`, give up refining the kept factorisation once the refinement's
    /// contraction predicts more steps than this (a refinement step costs a triangular solve
    /// and a product, a fraction of a factorisation); `None`: only when it fails to converge.
    pub refinement_step_limit: Option<usize>,
    /// Inexact Newton: solve each Newton system to the forcing term's relative residual
    /// instead of the linear solver's own tolerance (`None`: that tolerance).
    pub forcing: Option<Forcing>,
    /// Accept a stalled residual near the tolerance.
    pub stall: Option<StallRule>,
}

/// The linear algebra and work vectors of the Newton iterations, kept between solves.
pub struct NewtonSystem<S> {
    /// Jacobian values on the problem's pattern.
    pub values: Vec<f64>,
    /// Right-hand side, then Newton step.
    pub rhs: Vec<f64>,
    /// Residual of a line-search trial point.
    pub residual: Vec<f64>,
    trial: Vec<f64>,
    saved_rhs: Vec<f64>,
    gap: Vec<f64>,
    linear: SparseDirectSolver,
    factorized: bool,
    /// Assembly scratch.
    pub scratch: S,
}

impl<S> NewtonSystem<S> {
    /// Work vectors for `n` dofs and `nnz` Jacobian entries around `linear` (its symbolic
    /// analysis done).
    pub fn new(n: usize, nnz: usize, linear: SparseDirectSolver, scratch: S) -> Self {
        Self {
            values: vec![0.0; nnz],
            rhs: vec![0.0; n],
            residual: vec![0.0; n],
            trial: vec![0.0; n],
            saved_rhs: vec![0.0; n],
            gap: vec![0.0; n],
            linear,
            factorized: false,
            scratch,
        }
    }

    /// The linear solver.
    pub fn linear(&self) -> &SparseDirectSolver {
        &self.linear
    }

    /// Drops the factorisation kept for reuse: the next iteration factorises.
    pub fn forget_factorization(&mut self) {
        self.factorized = false;
    }

    /// Solves the Newton system in `rhs` in place to the relative residual `eta` (at least the
    /// linear solver's tolerance): with the kept factorisation when the policy reuses it and
    /// its refinement converges, else with a new one.
    fn solve_step(
        &mut self,
        policy: &NewtonPolicy,
        eta: f64,
        t: f64,
        info: &mut NewtonInfo,
    ) -> Result<(), MechanicsError> {
        let linear_err = |source: SparseDirectError| MechanicsError::Linear { time: t, source };
        if policy.reuse_factorization && self.factorized {
            let t2 = Instant::now();
            self.saved_rhs.copy_from_slice(&self.rhs);
            self.linear
                .update_values_keep_factor(&self.values)
                .map_err(linear_err)?;
            let limit = policy.refinement_step_limit;
            let solved = match self.linear.solve_in_place_to(&mut self.rhs, eta, limit) {
                Ok(solve) => {
                    info.reused_factorizations += 1;
                    info.refinement_steps += solve.refinement_iterations;
                    true
                }
                Err(SparseDirectError::NotConverged { iterations, .. }) => {
                    info.refinement_steps += iterations;
                    self.rhs.copy_from_slice(&self.saved_rhs);
                    false
                }
                Err(source) => return Err(linear_err(source)),
            };
            info.solve_seconds += t2.elapsed().as_secs_f64();
            if solved {
                return Ok(());
            }
        }
        let t1 = Instant::now();
        self.factorized = false;
        self.linear.factorize(&self.values).map_err(linear_err)?;
        self.factorized = true;
        let t2 = Instant::now();
        info.factor_seconds += (t2 - t1).as_secs_f64();
        info.factor_seconds_each.push((t2 - t1).as_secs_f64());
        let solve = self
            .linear
            .solve_in_place_to(&mut self.rhs, eta, None)
            .map_err(linear_err)?;
        info.refinement_steps += solve.refinement_iterations;
        info.solve_seconds += t2.elapsed().as_secs_f64();
        Ok(())
    }
}

/// Whether the residual `rho` has stalled under `rule`: the last full step reduced the
/// residual by less than the rule's fraction, and `rho` is within its factor of `tol`.
fn stalled(rule: Option<StallRule>, info: &NewtonInfo, rho: f64, tol: f64) -> bool {
    let Some(rule) = rule else {
        return false;
    };
    let n = info.residual_history.len();
    n >= 2
        && info.step_lengths.last() == Some(&1.0)
        && rho > rule.reduction * info.residual_history[n - 2]
        && rho <= rule.factor * tol
}

/// Solves the equilibrium of `problem` at time `t` and load factor `s` from `x` (updated in
/// place; on error `x` is left at the last accepted iterate), with the active tension `ta`.
/// One Newton solve, no step cuts (see [`increment_with_cuts`]).
///
/// # Errors
/// [`MechanicsError`] on non-convergence, inversion at every line-search step, a non-finite
/// residual or a linear-solver failure.
#[allow(clippy::too_many_arguments)]
pub fn solve<P: NewtonProblem>(
    problem: &P,
    sys: &mut NewtonSystem<P::Scratch>,
    params: &NewtonParams,
    policy: NewtonPolicy,
    x: &mut [f64],
    ta: &[f64],
    t: f64,
    s: f64,
) -> Result<NewtonInfo, MechanicsError> {
    let mut info = NewtonInfo::default();
    // Reference of the relative test: the first residual with the boundary data in place
    // (never raised later, so a diverging excursion cannot loosen the tolerance).
    let mut rho_ref: Option<f64> = None;
    // (ρ, η) of the last iteration, for the forcing term.
    let mut last_forcing: Option<(f64, f64)> = None;
    for it in 0..=params.max_iter {
        let has_gap = problem.constraint_gap(x, t, s, &mut sys.gap);
        let t0 = Instant::now();
        let assembled = problem.assemble(
            &mut sys.scratch,
            x,
            ta,
            (t, s),
            Some(&mut sys.values),
            Some(&sys.gap),
            &mut sys.rhs,
        );
        info.assembly_seconds += t0.elapsed().as_secs_f64();
        if let Err(at) = assembled {
            return Err(MechanicsError::Inverted {
                at,
                time: t,
                load: s,
                cuts: 0,
            });
        }
        // rhs holds R + K_fc·gap on free rows; the lifted term vanishes once gap = 0.
        let rho = problem.scaled_norm(&sys.rhs);
        if !rho.is_finite() {
            return Err(MechanicsError::NonFinite { time: t });
        }
        info.residual_history.push(rho);
        if !has_gap && rho_ref.is_none() {
            rho_ref = Some(rho);
        }
        let tol = params.abs_tol.max(params.rel_tol * rho_ref.unwrap_or(0.0));
        if !has_gap && (rho <= tol || stalled(policy.stall, &info, rho, tol)) {
            info.iterations = it;
            return Ok(info);
        }
        if it == params.max_iter {
            break;
        }
        // Newton system: J δ = −(R + K_fc gap) on free rows, δ = gap on constrained rows.
        for (i, v) in sys.rhs.iter_mut().enumerate() {
            *v = if problem.is_free(i) { -*v } else { sys.gap[i] };
        }
        let eta = match policy.forcing {
            Some(forcing) => {
                let eta = forcing.eta(rho, last_forcing, tol);
                last_forcing = Some((rho, eta));
                eta
            }
            None => 0.0,
        };
        sys.solve_step(&policy, eta, t, &mut info)?;
        let alpha = line_search(
            params,
            (x, &sys.rhs, &mut sys.trial),
            (rho, has_gap),
            (t, s),
            |tr| {
                let t3 = Instant::now();
                let res = problem.assemble(
                    &mut sys.scratch,
                    tr,
                    ta,
                    (t, s),
                    None,
                    None,
                    &mut sys.residual,
                );
                info.assembly_seconds += t3.elapsed().as_secs_f64();
                res.map(|()| problem.scaled_norm(&sys.residual))
            },
        )?;
        x.copy_from_slice(&sys.trial);
        if alpha == 1.0 {
            // x + (g − x) may differ from g by an ulp: set the data exactly.
            problem.impose_constraints(x, t, s);
        }
        info.step_lengths.push(alpha);
    }
    Err(MechanicsError::NoConvergence {
        time: t,
        load: s,
        iterations: params.max_iter,
        residual: *info.residual_history.last().unwrap_or(&f64::NAN),
        history: info.residual_history,
        cuts: 0,
    })
}

/// Backtracking line search of one Newton step (both formulations): x + αδ for α = 1, ½, …
/// (`max_line_search` halvings) into `trial`, accepting the first with a finite scaled residual
/// that decreases by the Armijo factor (1 − cα) from `rho`, or any finite one when the boundary
/// data just changed (`has_gap`) or at the last halving; points that invert are rejected.
/// `residual_norm(trial)` assembles and measures. Returns the accepted α (`trial` holds the
/// point).
///
/// # Errors
/// [`MechanicsError::Inverted`] (the last inversion) or [`MechanicsError::NonFinite`] when no
/// step length is accepted.
pub fn line_search(
    params: &NewtonParams,
    (x, delta, trial): (&[f64], &[f64], &mut [f64]),
    (rho, has_gap): (f64, bool),
    (t, s): (f64, f64),
    mut residual_norm: impl FnMut(&[f64]) -> Result<f64, Inversion>,
) -> Result<f64, MechanicsError> {
    let mut alpha = 1.0;
    let mut last_inversion = None;
    for ls in 0..=params.max_line_search {
        for ((tr, &xi), &d) in trial.iter_mut().zip(x).zip(delta) {
            *tr = xi + alpha * d;
        }
        match residual_norm(trial) {
            Err(at) => last_inversion = Some(at),
            Ok(rho_t) => {
                let last = ls == params.max_line_search;
                if rho_t.is_finite()
                    && (has_gap || rho_t <= (1.0 - params.armijo * alpha) * rho || last)
                {
                    return Ok(alpha);
                }
            }
        }
        alpha *= 0.5;
    }
    Err(match last_inversion {
        Some(at) => MechanicsError::Inverted {
            at,
            time: t,
            load: s,
            cuts: 0,
        },
        None => MechanicsError::NonFinite { time: t },
    })
}

/// The increment (t0, s0) → (t1, s1) by Newton solves `solve(x, t, s)`, halving a failing
/// sub-increment up to `max_cuts` times and growing back after a success; `x` ends at the
/// converged state, or is restored to its start on failure (shared by both formulations).
///
/// # Errors
/// The last failure once the cuts are exhausted (with `cuts` filled in).
pub fn increment_with_cuts(
    x: &mut [f64],
    (t0, s0): (f64, f64),
    (t1, s1): (f64, f64),
    max_cuts: usize,
    mut solve: impl FnMut(&mut [f64], f64, f64) -> Result<NewtonInfo, MechanicsError>,
) -> Result<Vec<NewtonInfo>, MechanicsError> {
    let start = x.to_vec();
    let mut infos = Vec::new();
    let mut cuts = 0;
    let mut from: f64 = 0.0; // fraction of the increment done
    let mut step: f64 = 1.0;
    while from < 1.0 {
        let to = (from + step).min(1.0);
        let (t, s) = (t0 + to * (t1 - t0), s0 + to * (s1 - s0));
        let saved = x.to_vec();
        match solve(x, t, s) {
            Ok(info) => {
                infos.push(info);
                from = to;
                // Grow back after a success, so that one hard spot does not make the rest of
                // the increment take 2^cuts solves.
                step = (2.0 * step).min(1.0);
            }
            Err(e) => {
                x.copy_from_slice(&saved);
                if cuts >= max_cuts {
                    x.copy_from_slice(&start);
                    return Err(with_cuts(e, cuts));
                }
                cuts += 1;
                step *= 0.5;
            }
        }
    }
    Ok(infos)
}

fn with_cuts(e: MechanicsError, n: usize) -> MechanicsError {
    match e {
        MechanicsError::NoConvergence {
            time,
            load,
            iterations,
            residual,
            history,
            ..
        } => MechanicsError::NoConvergence {
            time,
            load,
            iterations,
            residual,
            history,
            cuts: n,
        },
        MechanicsError::Inverted { at, time, load, .. } => MechanicsError::Inverted {
            at,
            time,
            load,
            cuts: n,
        },
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // The forcing term of Eisenstat & Walker's choice 2 (γ = 0.9, α = 2) with its two
    // safeguards, on residual sequences whose value follows by hand.
    #[test]
    fn the_forcing_term_follows_the_residual_and_its_safeguards() {
        let f = Forcing { max: 1e-3 };
        let tol = 1e-12;
        // First iteration: the loosest.
        assert_eq!(f.eta(0.3, None, tol), 1e-3);
        // Quadratic phase: ρ fell by 10⁻³, so η = 0.9 · 10⁻⁶.
        let eta = f.eta(3e-4, Some((0.3, 1e-3)), tol);
        assert!((eta - 0.9e-6).abs() < 1e-18, "{eta:e}");
        // Near the tolerance: no more accurate than ½ τ/ρ (here 5·10⁻³, capped at η_max).
        assert_eq!(f.eta(1e-10, Some((1e-4, 1e-3)), tol), 1e-3);
        let eta = f.eta(1e-7, Some((1e-4, 1e-3)), tol);
        assert!((eta - 5e-6).abs() < 1e-18, "{eta:e}");
        // A large previous η keeps η from dropping abruptly: γ η₋₁² = 0.225 > 0.1.
        let loose = Forcing { max: 0.9 };
        let eta = loose.eta(1e-2, Some((1.0, 0.5)), tol);
        assert!((eta - 0.225).abs() < 1e-15, "{eta:e}");
        // … but not once it is small: γ η₋₁² = 0.081 ≤ 0.1, so η = 0.9 · 10⁻⁴.
        let eta = loose.eta(1e-2, Some((1.0, 0.3)), tol);
        assert!((eta - 0.9e-4).abs() < 1e-18, "{eta:e}");
    }
}
