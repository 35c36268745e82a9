//! H(div) spaces assembled into mefsim's sparse machinery and solved: the mixed Poisson problem
//! with RT0–P0 and BDM1–P0 (the spaces of the mixed-primal mechanics).
//!
//! Problem: σ = ∇u, −∇·σ = f in Ω = (0, 1)², u = g on ∂Ω (natural in the mixed form). Find
//! σ_h ∈ Σ_h (RT0 or BDM1 with global edge orientation, `fem::hdiv`), u_h ∈ P0:
//!
//!   ∫ σ_h·τ + ∫ u_h ∇·τ = ∫_∂Ω g τ·n      for all τ ∈ Σ_h,
//!   ∫ (∇·σ_h) v        = −∫ f v          for all v ∈ P0,
//!
//! assembled element by element into one `ElementSparsity` (local dofs: the 3 or 6 edge dofs of
//! the triangle, then its P0 dof) and solved by `SparseDirectSolver` (LDLᵀ, the mechanics'
//! solver). Exact solution u = sin(πx) sin(πy) + xy (so g = xy ≠ 0 exercises the boundary
//! term). Known rates (Brezzi–Fortin; Raviart–Thomas 1977, Brezzi–Douglas–Marini 1985):
//! ‖σ − σ_h‖ = O(h) for RT0 and O(h²) for BDM1, ‖u − u_h‖ = O(h) for both (P0), and ∇·σ_h = −P0 f
//! exactly on every element (the commuting projection): checked to round-off.

use mefsim::fem::dofmap::ElementSparsity;
use mefsim::fem::hdiv::{Bdm1Element, EdgeSpace, Rt0Element, EDGE_GAUSS};
use mefsim::fem::QuadratureRule;
use mefsim::mesh::{unstructured_rectangle, Mesh};
use mefsim::solvers::{SparseDirectParams, SparseDirectSolver};
use nalgebra::Vector2;
use std::f64::consts::PI;

fn exact_u(x: Vector2<f64>) -> f64 {
    (PI * x.x).sin() * (PI * x.y).sin() + x.x * x.y
}
fn exact_sigma(x: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(
        PI * (PI * x.x).cos() * (PI * x.y).sin() + x.y,
        PI * (PI * x.x).sin() * (PI * x.y).cos() + x.x,
    )
}
fn f(x: Vector2<f64>) -> f64 {
    2.0 * PI * PI * (PI * x.x).sin() * (PI * x.y).sin()
}

#[derive(Clone, Copy, PartialEq)]
enum Space {
    Rt0,
    Bdm1,
}

/// Local basis of triangle t: values at barycentric l, divergences, global dofs.
struct Local {
    k: usize,
    dofs: Vec<usize>,
    div: Vec<f64>,
    rt: Option<Rt0Element>,
    bdm: Option<Bdm1Element>,
    p: [Vector2<f64>; 3],
    area: f64,
}

impl Local {
    fn new(mesh: &Mesh, sp: &EdgeSpace, t: usize, space: Space) -> Self {
        let tri = mesh.triangles[t];
        let p = tri.map(|v| Vector2::new(mesh.points[v][0], mesh.points[v][1]));
        match space {
            Space::Rt0 => {
                let el = Rt0Element::new(mesh, sp, t);
                Self {
                    k: 3,
                    dofs: (0..3).map(|k| sp.element_edges[t][k]).collect(),
                    div: (0..3).map(|k| el.divergence(k)).collect(),
                    area: el.area,
                    rt: Some(el),
                    bdm: None,
                    p,
                }
            }
            Space::Bdm1 => {
                let el = Bdm1Element::new(mesh, sp, t);
                Self {
                    k: 6,
                    dofs: (0..6)
                        .map(|m| 2 * sp.element_edges[t][m / 2] + m % 2)
                        .collect(),
                    div: (0..6).map(|m| el.divergence(m)).collect(),
                    area: el.area,
                    rt: None,
                    bdm: Some(el),
                    p,
                }
            }
        }
    }
    fn x(&self, l: [f64; 3]) -> Vector2<f64> {
        self.p[0] * l[0] + self.p[1] * l[1] + self.p[2] * l[2]
    }
    fn value(&self, i: usize, l: [f64; 3]) -> Vector2<f64> {
        match (&self.rt, &self.bdm) {
            (Some(rt), _) => rt.value(i, self.x(l)),
            (_, Some(b)) => b.value(i, l),
            _ => unreachable!(),
        }
    }
}

/// Solves on `mesh`; returns (h_max, ‖σ − σ_h‖, ‖u − u_h‖, max |∇·σ_h + P0 f|).
fn solve(mesh: &Mesh, space: Space) -> (f64, f64, f64, f64) {
    let sp = EdgeSpace::new(mesh);
    let n_sigma = match space {
        Space::Rt0 => sp.n_edges(),
        Space::Bdm1 => 2 * sp.n_edges(),
    };
    let n_t = mesh.n_triangles();
    let n = n_sigma + n_t;
    let m = match space {
        Space::Rt0 => 4,
        Space::Bdm1 => 7,
    };
    let locals: Vec<Local> = (0..n_t).map(|t| Local::new(mesh, &sp, t, space)).collect();
    let mut element_dofs = Vec::with_capacity(n_t * m);
    for (t, loc) in locals.iter().enumerate() {
        element_dofs.extend(loc.dofs.iter().map(|&d| d as u32));
        element_dofs.push((n_sigma + t) as u32);
    }
    let pattern = ElementSparsity::new(n, m, element_dofs);
    let mut values = vec![0.0; pattern.nnz()];
    let mut rhs = vec![0.0; n];
    let rule = QuadratureRule::triangle(4);
    for (t, loc) in locals.iter().enumerate() {
        let mut ke = vec![0.0; m * m];
        for (l, w) in rule.points.iter().zip(&rule.weights) {
            let phi: Vec<Vector2<f64>> = (0..loc.k).map(|i| loc.value(i, *l)).collect();
            for i in 0..loc.k {
                for j in 0..loc.k {
                    ke[i * m + j] += w * loc.area * phi[i].dot(&phi[j]);
                }
            }
            rhs[n_sigma + t] -= w * loc.area * f(loc.x(*l));
        }
        // ∫_T v ∇·τ with v = 1 on T: |T| ∇·τ_i, in both off-diagonal blocks.
        for i in 0..loc.k {
            ke[i * m + loc.k] = loc.area * loc.div[i];
            ke[loc.k * m + i] = loc.area * loc.div[i];
        }
        for (slot, v) in pattern.slots[t * m * m..(t + 1) * m * m].iter().zip(&ke) {
            values[*slot as usize] += v;
        }
    }
    // ∫_∂Ω g τ·n_out on boundary edges.
    for e in 0..sp.n_edges() {
        let [t, other] = sp.edge_triangles[e];
        if other != usize::MAX {
            continue;
        }
        let loc = &locals[t];
        let k = sp.element_edges[t].iter().position(|&x| x == e).unwrap();
        let (i, j) = ((k + 1) % 3, (k + 2) % 3);
        let tv = loc.p[j] - loc.p[i];
        let len = tv.norm();
        let n_out = Vector2::new(tv.y, -tv.x) / len;
        for &(s, w) in &EDGE_GAUSS {
            let mut l = [0.0; 3];
            l[i] = 1.0 - s;
            l[j] = s;
            let x = loc.x(l);
            let g = x.x * x.y;
            for b in 0..loc.k {
                rhs[loc.dofs[b]] += w * len * g * loc.value(b, l).dot(&n_out);
            }
        }
    }
    let signs: Vec<i8> = (0..n).map(|i| if i < n_sigma { 1 } else { -1 }).collect();
    let mut solver = SparseDirectSolver::new(
        n,
        &pattern.row_ptr,
        &pattern.col_idx,
        &signs,
        SparseDirectParams::default(),
    )
    .unwrap();
    solver.factorize(&values).unwrap();
    solver.solve_in_place(&mut rhs).unwrap();
    let sol = rhs;
    let err_rule = QuadratureRule::triangle(6);
    let (mut es, mut eu, mut div_err) = (0.0, 0.0, 0.0f64);
    for (t, loc) in locals.iter().enumerate() {
        let uh = sol[n_sigma + t];
        for (l, w) in err_rule.points.iter().zip(&err_rule.weights) {
            let x = loc.x(*l);
            let sh: Vector2<f64> = (0..loc.k)
                .map(|i| loc.value(i, *l) * sol[loc.dofs[i]])
                .sum();
            es += w * loc.area * (sh - exact_sigma(x)).norm_squared();
            eu += w * loc.area * (uh - exact_u(x)).powi(2);
        }
        // The mean of f by the rule of the assembled right-hand side.
        let f_mean: f64 = rule
            .points
            .iter()
            .zip(&rule.weights)
            .map(|(l, w)| w * f(loc.x(*l)))
            .sum();
        let div_h: f64 = (0..loc.k).map(|i| loc.div[i] * sol[loc.dofs[i]]).sum();
        div_err = div_err.max((div_h + f_mean).abs());
    }
    (mesh.quality().h_max, es.sqrt(), eu.sqrt(), div_err)
}

use mefsim::analysis::convergence::loglog_slope as fitted_rate;

/// Goal: RT0–P0 and BDM1–P0 mixed Poisson converge at the known rates on unstructured meshes
/// h = 0.2 … 0.025, and ∇·σ_h equals −P0 f on every element. Tolerances: fitted rates
/// ≥ 0.9 (theory 1) and ≥ 1.85 (theory 2) — unstructured meshes scatter the constants; the
/// divergence identity to 1e-8 (the saddle solver's refinement tolerance is 1e-12 relative to
/// the right-hand side, of size ~f·|T|).
#[test]
fn mixed_poisson_converges_at_the_known_rates() {
    let hs = [0.2, 0.1, 0.05, 0.025];
    let meshes: Vec<Mesh> = hs
        .iter()
        .map(|&h| unstructured_rectangle(1.0, 1.0, h).unwrap())
        .collect();
    for (space, name, want_sigma) in [(Space::Rt0, "RT0", 0.9), (Space::Bdm1, "BDM1", 1.85)] {
        let r: Vec<(f64, f64, f64, f64)> = meshes.iter().map(|m| solve(m, space)).collect();
        let h: Vec<f64> = r.iter().map(|x| x.0).collect();
        let es: Vec<f64> = r.iter().map(|x| x.1).collect();
        let eu: Vec<f64> = r.iter().map(|x| x.2).collect();
        let (rs, ru) = (fitted_rate(&h, &es), fitted_rate(&h, &eu));
        let div = r.iter().map(|x| x.3).fold(0.0, f64::max);
        let sci = |v: &[f64]| v.iter().map(|x| format!("{x:.3e}")).collect::<Vec<_>>();
        let (es_s, eu_s) = (sci(&es), sci(&eu));
        println!(
            "{name}-P0: h_max {h:.4?}\n  sigma L2 {es_s:?} rate {rs:.3}\n  u L2 {eu_s:?} rate {ru:.3}\n  max |div sigma_h + P0 f| {div:.1e}"
        );
        assert!(rs >= want_sigma, "{name}: sigma rate {rs}");
        assert!(ru >= 0.9, "{name}: u rate {ru}");
        assert!(div < 1e-8, "{name}: divergence identity {div}");
    }
}
