//! The uncertainty of a fit: the linearised covariance of weighted nonlinear least squares at
//! the best point θ*,
//!
//! C = s² (JᵀWJ)⁻¹,  s² = Σ wᵢ rᵢ² / (n − p − 1),
//!
//! with r the residuals after the offset elimination (so the offset is the (p + 1)-th
//! parameter, profiled out), W = diag(w), and J = ∂r/∂θ by central differences of step
//! `optimiser.step` × (to − from) (one-sided at a bound or next to an infeasible point). The
//! standard errors are √C_jj and the 95 % intervals θ*_j ± 1.96 √C_jj (the normal quantile:
//! with few degrees of freedom a Student t interval is wider). The estimate assumes
//! independent errors and a misfit that is quadratic over a few standard errors.

use super::objective::{Evaluation, Feasibility, Problem};
use super::FitFile;
use crate::studies::StudyError;
use nalgebra::DMatrix;
use rayon::prelude::*;
use serde::Serialize;

/// The uncertainty of the best point.
#[derive(Debug, Clone, Serialize)]
pub struct Uncertainty {
    /// How it was estimated.
    pub method: &'static str,
    /// Standard error per parameter (null where it could not be estimated).
    pub standard_error: Vec<Option<f64>>,
    /// Correlation matrix of the estimates (null without standard errors).
    pub correlation: Option<Vec<Vec<f64>>>,
    /// s: the residual standard deviation (time units).
    pub residual_sd: Option<f64>,
    /// Degrees of freedom n − p − 1.
    pub degrees_of_freedom: i64,
    /// Evaluations made for the derivatives.
    #[serde(skip)]
    pub evaluations: usize,
    /// Why the estimate is missing, if it is.
    pub note: Option<String>,
}

fn ok(e: &Option<Evaluation>) -> Option<&Evaluation> {
    e.as_ref().filter(|e| e.status == Feasibility::Feasible)
}

/// The derivative columns ∂r/∂θ_j from the evaluations at θ* ± h e_j.
fn jacobian(
    best: &Evaluation,
    sides: &[(Option<Evaluation>, Option<Evaluation>)],
) -> Option<DMatrix<f64>> {
    let n = best.residuals.len();
    let mut j = DMatrix::zeros(n, sides.len());
    for (col, (plus, minus)) in sides.iter().enumerate() {
        let (a, b, h) = match (ok(plus), ok(minus)) {
            (Some(p), Some(m)) => (&p.residuals, &m.residuals, p.values[col] - m.values[col]),
            (Some(p), None) => (
                &p.residuals,
                &best.residuals,
                p.values[col] - best.values[col],
            ),
            (None, Some(m)) => (
                &best.residuals,
                &m.residuals,
                best.values[col] - m.values[col],
            ),
            (None, None) => return None,
        };
        for i in 0..n {
            j[(i, col)] = (a[i] - b[i]) / h;
        }
    }
    Some(j)
}

/// Estimates the uncertainty of `best`, the derivative runs `jobs` at a time.
///
/// # Errors
/// Only evaluations that cannot be cached.
pub fn estimate(
    problem: &Problem,
    fit: &FitFile,
    best: &Evaluation,
    jobs: usize,
) -> Result<Uncertainty, StudyError> {
    let params = &fit.parameter;
    let p = params.len();
    let n = best.residuals.len();
    let dof = n as i64 - p as i64 - 1;
    let mut out = Uncertainty {
        method: "linearised least squares: s^2 (J^T W J)^-1, central differences",
        standard_error: vec![None; p],
        correlation: None,
        residual_sd: None,
        degrees_of_freedom: dof,
        evaluations: 0,
        note: None,
    };
    if dof <= 0 {
        out.note = Some(format!(
            "{n} observed points leave no degrees of freedom for {p} parameters and the offset"
        ));
        return Ok(out);
    }
    let shifted = |j: usize, sign: f64| -> Option<Vec<f64>> {
        let h = fit.optimiser.step * (params[j].to - params[j].from);
        let mut v = best.values.clone();
        v[j] += sign * h;
        (params[j].from..=params[j].to).contains(&v[j]).then_some(v)
    };
    let points: Vec<Option<Vec<f64>>> = (0..p)
        .flat_map(|j| [shifted(j, 1.0), shifted(j, -1.0)])
        .collect();
    out.evaluations = points.iter().flatten().count();
    let pool = crate::studies::job_pool(jobs)?;
    let evals: Vec<Option<Evaluation>> = pool.install(|| {
        points
            .par_iter()
            .map(|v| v.as_ref().map(|v| problem.evaluate(v)).transpose())
            .collect::<Result<_, _>>()
    })?;
    let sides: Vec<(Option<Evaluation>, Option<Evaluation>)> = evals
        .chunks(2)
        .map(|c| (c[0].clone(), c[1].clone()))
        .collect();
    let w = &problem.data.weights;
    let ss: f64 = best.residuals.iter().zip(w).map(|(r, w)| w * r * r).sum();
    let s2 = ss / dof as f64;
    out.residual_sd = Some(s2.sqrt());
    let Some(jac) = jacobian(best, &sides) else {
        out.note =
            Some("both neighbours of the best point along a parameter are infeasible".into());
        return Ok(out);
    };
    let mut jtwj = DMatrix::zeros(p, p);
    for a in 0..p {
        for b in 0..p {
            jtwj[(a, b)] = (0..n).map(|i| jac[(i, a)] * w[i] * jac[(i, b)]).sum();
        }
    }
    let Some(inverse) = jtwj.try_inverse() else {
        out.note =
            Some("J^T W J is singular: the data do not determine the parameters separately".into());
        return Ok(out);
    };
    let cov = inverse * s2;
    let se: Vec<f64> = (0..p).map(|j| cov[(j, j)].max(0.0).sqrt()).collect();
    out.standard_error = se.iter().map(|&s| Some(s)).collect();
    out.correlation = Some(
        (0..p)
            .map(|a| (0..p).map(|b| cov[(a, b)] / (se[a] * se[b])).collect())
            .collect(),
    );
    Ok(out)
}
