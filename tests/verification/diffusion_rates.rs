//! Verification: convergence rates of the P1 diffusion operator (ladder rung 3 of STYLE.md).
//!
//! Two studies, each asserting the least-squares slope of log(error) against log(step):
//!
//! 1. `spatial_rates_anisotropic_inhomogeneous_tensor_unstructured_meshes`: manufactured
//!    solution of a steady reaction–diffusion problem with a full, variable tensor on a sequence
//!    of unstructured meshes; L2 rate ≈ 2 and H1-seminorm rate ≈ 1.
//! 2. `backward_euler_time_rate_is_one`: the heat equation with the same tensor on one fixed
//!    mesh, backward Euler with a lumped mass at four time steps against a much finer-step
//!    reference on the same mesh; rate ≈ 1.
//!
//! Tables are printed in the style of deal.II's `ConvergenceTable` (run with `--nocapture`).
//! References: deal.II step-7 (manufactured solutions, convergence tables); Ciarlet, *The Finite
//! Element Method for Elliptic Problems*, Thm 3.2.2 and §3.2 (P1: ‖u − u_h‖_1 = O(h),
//! ‖u − u_h‖_0 = O(h²) by Aubin–Nitsche); Thomée, *Galerkin Finite Element Methods for Parabolic
//! Problems*, ch. 1 and 15 (backward Euler: first order in time, also with a lumped mass).

use mefsim::fem::assembly::{assemble_load, p1_elements};
use mefsim::fem::{
    assemble_consistent_mass, assemble_stiffness, lumped_mass, P1Triangle, QuadratureRule,
    SparsityPattern, TensorField,
};
use mefsim::mesh::{unstructured_rectangle, Mesh};
use mefsim::solvers::SparseCholesky;
use nalgebra::{Matrix2, Vector2};
use std::f64::consts::PI;

// ---------------------------------------------------------------------------------------------
// Shared problem data
// ---------------------------------------------------------------------------------------------

/// The diffusion tensor of both studies,
/// D(x, y) = [[2 + sin(πx)·y, 0.5·x·y], [0.5·x·y, 1 + x²]].
///
/// On the unit square D11 ≥ 2, D22 ≥ 1 and |D12| ≤ 0.5, so det D ≥ 2 − 0.25 > 0: symmetric
/// positive definite everywhere, anisotropic (eigenvectors rotate with position) and
/// inhomogeneous.
fn tensor(x: [f64; 2]) -> Matrix2<f64> {
    let (x, y) = (x[0], x[1]);
    let d12 = 0.5 * x * y;
    Matrix2::new(2.0 + (PI * x).sin() * y, d12, d12, 1.0 + x * x)
}

/// Manufactured solution u = sin(πx)·cos(πy/2)·exp(xy): smooth, not polynomial, zero on x = 0,
/// x = 1 and y = 1, equal to sin(πx) on y = 0 (so the Dirichlet data are not homogeneous).
fn exact_u(x: [f64; 2]) -> f64 {
    let (x, y) = (x[0], x[1]);
    (PI * x).sin() * (0.5 * PI * y).cos() * (x * y).exp()
}

/// ∇u, derived by hand: with s = sin πx, C = cos πx, c = cos(πy/2), S = sin(πy/2), e = exp(xy),
/// u_x = c e (πC + y s) and u_y = s e (x c − (π/2) S).
fn exact_grad(x: [f64; 2]) -> Vector2<f64> {
    let (x, y) = (x[0], x[1]);
    let (s, cx) = ((PI * x).sin(), (PI * x).cos());
    let (c, sy) = ((0.5 * PI * y).cos(), (0.5 * PI * y).sin());
    let e = (x * y).exp();
    Vector2::new(c * e * (PI * cx + y * s), s * e * (x * c - 0.5 * PI * sy))
}

/// f = −∇·(D∇u) + u, derived by hand (same abbreviations as [`exact_grad`]):
/// u_xx = c e (2π y C + (y² − π²) s),
/// u_yy = s e ((x² − π²/4) c − π x S),
/// u_xy = e ((x c − (π/2) S)(πC + y s) + c s),
/// ∇·(D∇u) = ∂x D11 u_x + D11 u_xx + ∂x D12 u_y + ∂y D12 u_x + 2 D12 u_xy + ∂y D22 u_y + D22 u_yy
/// with ∂x D11 = π C y, ∂x D12 = y/2, ∂y D12 = x/2, ∂y D22 = 0.
/// [`manufactured_source_matches_finite_differences_of_the_flux`] checks this against central
/// differences of the flux D∇u.
fn source(x: [f64; 2]) -> f64 {
    let d = tensor(x);
    let g = exact_grad(x);
    let (x, y) = (x[0], x[1]);
    let (s, cx) = ((PI * x).sin(), (PI * x).cos());
    let (c, sy) = ((0.5 * PI * y).cos(), (0.5 * PI * y).sin());
    let e = (x * y).exp();
    let u = s * c * e;
    let uxx = c * e * (2.0 * PI * y * cx + (y * y - PI * PI) * s);
    let uyy = s * e * ((x * x - 0.25 * PI * PI) * c - PI * x * sy);
    let uxy = e * ((x * c - 0.5 * PI * sy) * (PI * cx + y * s) + c * s);
    let div = PI * cx * y * g[0]
        + d[(0, 0)] * uxx
        + 0.5 * y * g[1]
        + 0.5 * x * g[0]
        + 2.0 * d[(0, 1)] * uxy
        + d[(1, 1)] * uyy;
    -div + u
}

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

use mefsim::analysis::convergence::loglog_slope as fitted_rate;

/// [`mefsim::analysis::convergence::local_rate`] as a table cell ("-" for the first row).
fn local_rate(h: &[f64], e: &[f64], k: usize) -> String {
    if k == 0 {
        "-".to_string()
    } else {
        format!("{:.2}", mefsim::analysis::convergence::local_rate(h, e, k))
    }
}

/// Nodes on any boundary edge, sorted and unique.
fn all_boundary_nodes(mesh: &Mesh) -> Vec<usize> {
    let mut nodes: Vec<usize> = mesh.boundary.iter().flat_map(|(e, _)| *e).collect();
    nodes.sort_unstable();
    nodes.dedup();
    nodes
}

/// Imposes u_b = g_b strongly on the nodes flagged in `fixed`, keeping the pattern and the
/// symmetry: known values move to the right-hand side of the free rows, fixed rows and columns
/// are zeroed, the diagonal of a fixed row becomes 1 and its right-hand side g_b. The matrix stays
/// SPD (a direct sum of the free block of A and the identity).
fn eliminate_dirichlet(
    p: &SparsityPattern,
    values: &mut [f64],
    rhs: &mut [f64],
    fixed: &[bool],
    g: &[f64],
) {
    for i in 0..p.n {
        let (s, e) = (p.row_ptr[i] as usize, p.row_ptr[i + 1] as usize);
        for (&j, a) in p.col_idx[s..e].iter().zip(&mut values[s..e]) {
            let j = j as usize;
            if fixed[i] {
                *a = if i == j { 1.0 } else { 0.0 };
            } else if fixed[j] {
                rhs[i] -= *a * g[j];
                *a = 0.0;
            }
        }
    }
    for i in 0..p.n {
        if fixed[i] {
            rhs[i] = g[i];
        }
    }
}

/// (‖u − u_h‖_{L2}, ‖∇u − ∇u_h‖_{L2}) with the degree-5 rule on every triangle: u_h at a point is
/// Σ λ_i u_i, ∇u_h is the constant P1 gradient of the triangle. The rule's own error,
/// O(h⁶) per unit area for the integrand, is far below the discretisation error.
fn errors(mesh: &Mesh, elements: &[P1Triangle], uh: &[f64]) -> (f64, f64) {
    let rule = QuadratureRule::triangle(5);
    let (mut l2, mut h1) = (0.0, 0.0);
    for (t, (tri, el)) in mesh.triangles.iter().zip(elements).enumerate() {
        let p = mesh.triangle_points(t);
        let nodal = [uh[tri[0]], uh[tri[1]], uh[tri[2]]];
        let grad_h = el.gradient(nodal);
        for (q, (l, &w)) in rule.points.iter().zip(&rule.weights).enumerate() {
            let x = rule.position(q, &p);
            let u_h = l[0] * nodal[0] + l[1] * nodal[1] + l[2] * nodal[2];
            l2 += w * el.area * (exact_u(x) - u_h).powi(2);
            h1 += w * el.area * (exact_grad(x) - grad_h).norm_squared();
        }
    }
    (l2.sqrt(), h1.sqrt())
}

// ---------------------------------------------------------------------------------------------
// Study 1: spatial rates
// ---------------------------------------------------------------------------------------------

/// Guards the hand-derived [`source`]: compares it with f = −∇·q + u where the divergence of the
/// analytic flux q = D∇u is taken by second-order central differences with step δ = 1e-4
/// (truncation ~δ²·|q'''| ≈ 1e-7, round-off ~ε|q|/δ ≈ 1e-11) at interior points of the square.
/// Tolerance 1e-5 relative to |f| + 1: well above the finite-difference error, far below any
/// sign or factor slip in the derivation (which would be O(1)).
#[test]
fn manufactured_source_matches_finite_differences_of_the_flux() {
    let flux = |x: [f64; 2]| tensor(x) * exact_grad(x);
    let delta = 1e-4;
    for i in 1..10 {
        for j in 1..10 {
            let x = [i as f64 / 10.0, j as f64 / 10.0];
            let dqx =
                (flux([x[0] + delta, x[1]])[0] - flux([x[0] - delta, x[1]])[0]) / (2.0 * delta);
            let dqy =
                (flux([x[0], x[1] + delta])[1] - flux([x[0], x[1] - delta])[1]) / (2.0 * delta);
            let fd = -(dqx + dqy) + exact_u(x);
            let f = source(x);
            assert!(
                (fd - f).abs() < 1e-5 * (1.0 + f.abs()),
                "source at {x:?}: hand-derived {f}, finite differences {fd}"
            );
            // The gradient itself, by central differences of u.
            let gx =
                (exact_u([x[0] + delta, x[1]]) - exact_u([x[0] - delta, x[1]])) / (2.0 * delta);
            let gy =
                (exact_u([x[0], x[1] + delta]) - exact_u([x[0], x[1] - delta])) / (2.0 * delta);
            let g = exact_grad(x);
            assert!(
                (g[0] - gx).abs() < 1e-6 && (g[1] - gy).abs() < 1e-6,
                "gradient at {x:?}: hand-derived {g:?}, finite differences ({gx}, {gy})"
            );
        }
    }
}

/// Spatial convergence of P1 for an anisotropic, inhomogeneous, full diffusion tensor.
///
/// Reference: manufactured solution (deal.II step-7); P1 a-priori estimates (Ciarlet Thm 3.2.2,
/// Aubin–Nitsche for L2).
/// Goal: ‖u − u_h‖_{L2} = O(h²) and |u − u_h|_{H1} = O(h) with the crate's assembly (stiffness
/// with the tensor given per quadrature point of the degree-2 rule, consistent mass, load by
/// [`assemble_load`]) on meshes with no structure to lean on.
/// Problem: −∇·(D(X)∇u) + u = f on Ω = (0,1)², D from [`tensor`], u from [`exact_u`], f from
/// [`source`] (hand-derived, checked by finite differences in
/// [`manufactured_source_matches_finite_differences_of_the_flux`]).
/// Mesh sketch: `unstructured_rectangle(1, 1, h)`, h = 0.2, 0.1, 0.05, 0.025 (Delaunay–Ruppert,
/// angles ≥ 30°, not nested):
/// ```text
///   (0,1) +------------------+ (1,1)      u = 0 on left, right and top,
///         | /\  /\/\  /\  /\ |            u = sin(πx) on the bottom
///         |/  \/    \/  \/  \|            (strongly imposed on boundary nodes,
///         |\  /\ /\ /\  /\  /|             symmetric elimination keeps A SPD)
///   (0,0) +------------------+ (1,0)
/// ```
/// BCs: Dirichlet u = exact_u on ∂Ω, interpolated at the boundary nodes.
/// Parameters: the step is h_max of `Mesh::quality()` (the longest edge), the error integrals use
/// the 7-point degree-5 rule, the load the degree-5 rule.
/// Tolerance: asymptotic rates are 2 (L2) and 1 (H1). The meshes are not nested and h_max is a
/// single extreme edge, so the ratio h_max/h of the four meshes wobbles and the fitted slope
/// fluctuates by about ±0.1 around the asymptotic value; the coarsest mesh (h = 0.2, 5 cells
/// across) is also slightly pre-asymptotic. Hence L2 rate ∈ [1.85, 2.2], H1 rate ∈ [0.9, 1.2]: a
/// lost order (L2 ≈ 1, e.g. a wrong load or boundary lift) or a wrong tensor (no convergence)
/// falls far outside.
#[test]
fn spatial_rates_anisotropic_inhomogeneous_tensor_unstructured_meshes() {
    let sizes = [0.2, 0.1, 0.05, 0.025];
    let (mut hs, mut l2s, mut h1s, mut nodes) = (vec![], vec![], vec![], vec![]);
    for &h in &sizes {
        let mesh = unstructured_rectangle(1.0, 1.0, h)
            .unwrap_or_else(|e| panic!("unstructured mesh for h = {h}: {e}"));
        let elements = p1_elements(&mesh);
        let pattern = SparsityPattern::p1(&mesh);
        let d = TensorField::from_fn(&mesh, QuadratureRule::triangle(2), tensor);
        let mut a = vec![0.0; pattern.nnz()];
        assemble_stiffness(&mesh, &elements, &pattern, &d, &mut Vec::new(), &mut a);
        let mut mass = vec![0.0; pattern.nnz()];
        assemble_consistent_mass(&elements, &pattern, &mut mass);
        for (ak, mk) in a.iter_mut().zip(&mass) {
            *ak += mk;
        }
        let mut rhs = vec![0.0; mesh.n_nodes()];
        assemble_load(
            &mesh,
            &elements,
            &QuadratureRule::triangle(5),
            source,
            &mut rhs,
        );

        let mut fixed = vec![false; mesh.n_nodes()];
        for b in all_boundary_nodes(&mesh) {
            fixed[b] = true;
        }
        let g: Vec<f64> = mesh.points.iter().map(|&x| exact_u(x)).collect();
        eliminate_dirichlet(&pattern, &mut a, &mut rhs, &fixed, &g);

        let mut chol = SparseCholesky::new(&pattern)
            .unwrap_or_else(|e| panic!("symbolic Cholesky for h = {h}: {e}"));
        chol.factorize(&pattern, &a)
            .unwrap_or_else(|e| panic!("K + M with Dirichlet rows must be SPD (h = {h}): {e}"));
        chol.solve_in_place(&mut rhs);

        let (l2, h1) = errors(&mesh, &elements, &rhs);
        hs.push(mesh.quality().h_max);
        l2s.push(l2);
        h1s.push(h1);
        nodes.push(mesh.n_nodes());
    }

    let rate_l2 = fitted_rate(&hs, &l2s);
    let rate_h1 = fitted_rate(&hs, &h1s);
    println!("\nP1, -div(D grad u) + u = f, unstructured meshes, h = h_max");
    println!(
        "{:>8} {:>7} {:>11} {:>6} {:>11} {:>6}",
        "h", "nodes", "L2", "rate", "H1-semi", "rate"
    );
    for k in 0..hs.len() {
        println!(
            "{:>8.5} {:>7} {:>11.4e} {:>6} {:>11.4e} {:>6}",
            hs[k],
            nodes[k],
            l2s[k],
            local_rate(&hs, &l2s, k),
            h1s[k],
            local_rate(&hs, &h1s, k)
        );
    }
    println!("least-squares rates: L2 {rate_l2:.3}, H1 {rate_h1:.3}");
    assert!(
        (1.85..=2.2).contains(&rate_l2),
        "L2 rate {rate_l2:.3} outside [1.85, 2.2]"
    );
    assert!(
        (0.9..=1.2).contains(&rate_h1),
        "H1 rate {rate_h1:.3} outside [0.9, 1.2]"
    );
}

// ---------------------------------------------------------------------------------------------
// Study 2: backward Euler in time
// ---------------------------------------------------------------------------------------------

/// Backward Euler with a lumped mass from t = 0 to `t_end` in `steps` steps:
/// (M_L + dt K) u^{n+1} = M_L u^n. Returns u at `t_end`.
fn backward_euler(
    pattern: &SparsityPattern,
    k: &[f64],
    m_lumped: &[f64],
    u0: &[f64],
    t_end: f64,
    steps: usize,
) -> Vec<f64> {
    let dt = t_end / steps as f64;
    let mut a: Vec<f64> = k.iter().map(|v| dt * v).collect();
    for (i, &m) in m_lumped.iter().enumerate() {
        a[pattern.diag[i] as usize] += m;
    }
    let mut chol = SparseCholesky::new(pattern)
        .unwrap_or_else(|e| panic!("symbolic Cholesky of M + dt K: {e}"));
    chol.factorize(pattern, &a)
        .unwrap_or_else(|e| panic!("M_L + dt K must be SPD (dt = {dt}): {e}"));
    let mut u = u0.to_vec();
    for _ in 0..steps {
        for (ui, m) in u.iter_mut().zip(m_lumped) {
            *ui *= m;
        }
        chol.solve_in_place(&mut u);
    }
    u
}

/// Temporal convergence of backward Euler for the diffusion step.
///
/// Reference: Thomée, *Galerkin FEM for Parabolic Problems*, ch. 1 (backward Euler, O(dt)) and
/// ch. 15 (lumped mass); the test isolates the time error as in deal.II step-26's time studies.
/// Goal: ‖u_h(T) − U^N‖ = O(dt) for the scheme the monodomain solver uses for its diffusion part,
/// (M_L + dt K) U^{n+1} = M_L U^n.
/// Problem: u_t = ∇·(D∇u) on Ω = (0,1)², D = 0.1·[`tensor`] (scaled so that the slowest modes
/// have λ·dt ≈ 0.15 at the coarsest step: the error is then in its asymptotic regime, while the
/// fast modes are damped to nothing by both the scheme and the reference), smooth off-centre bump
/// u0 = exp(−4((x − 0.35)² + (y − 0.6)²)) + x·y.
/// Mesh sketch: one `unstructured_rectangle(1, 1, 0.05)` (834 nodes), the same for every dt:
/// ```text
///   +-----------+
///   |  (bump)   |   natural BCs: D∇u·n = 0 on all sides
///   |    o      |
///   +-----------+
/// ```
/// BCs: homogeneous Neumann (natural; M_L + dt K is SPD without any Dirichlet row).
/// Parameters: T = 0.5, dt = T/8, T/16, T/32, T/64; reference U_ref with dt = T/4096 on the same
/// mesh, so the spatial error cancels exactly and only the time error remains; errors in the
/// lumped-mass norm ‖v‖² = Σ m_i v_i².
/// Tolerance: the asymptotic rate is 1. The reference carries its own O(T/4096) error, so the
/// measured error is ≈ C (dt − dt_ref), which raises the fitted slope by < 0.01; the O(dt²)
/// terms change it by a few hundredths at dt = T/8. [0.9, 1.1] leaves room for both and still
/// rejects a first-order scheme turned into something else (Crank–Nicolson ≈ 2, an inconsistent
/// one ≈ 0).
#[test]
fn backward_euler_time_rate_is_one() {
    let mesh = unstructured_rectangle(1.0, 1.0, 0.05)
        .unwrap_or_else(|e| panic!("unstructured mesh for h = 0.05: {e}"));
    let elements = p1_elements(&mesh);
    let pattern = SparsityPattern::p1(&mesh);
    let d = TensorField::from_fn(&mesh, QuadratureRule::triangle(2), |x| 0.1 * tensor(x));
    let mut k = vec![0.0; pattern.nnz()];
    assemble_stiffness(&mesh, &elements, &pattern, &d, &mut Vec::new(), &mut k);
    let m = lumped_mass(&mesh, &elements);
    let u0: Vec<f64> = mesh
        .points
        .iter()
        .map(|x| {
            let r2 = (x[0] - 0.35).powi(2) + (x[1] - 0.6).powi(2);
            (-4.0 * r2).exp() + x[0] * x[1]
        })
        .collect();

    let t_end = 0.5;
    let reference = backward_euler(&pattern, &k, &m, &u0, t_end, 4096);
    let norm = |v: &[f64]| -> f64 {
        v.iter()
            .zip(&m)
            .map(|(a, mi)| mi * a * a)
            .sum::<f64>()
            .sqrt()
    };
    let steps = [8usize, 16, 32, 64];
    let (mut dts, mut errs) = (vec![], vec![]);
    for &n in &steps {
        let u = backward_euler(&pattern, &k, &m, &u0, t_end, n);
        let diff: Vec<f64> = u.iter().zip(&reference).map(|(a, b)| a - b).collect();
        dts.push(t_end / n as f64);
        errs.push(norm(&diff));
    }
    let rate = fitted_rate(&dts, &errs);
    println!(
        "\nBackward Euler, lumped mass, {} nodes, T = {t_end}, reference dt = T/4096",
        mesh.n_nodes()
    );
    println!(
        "{:>10} {:>6} {:>11} {:>6}",
        "dt", "steps", "L2(M_L)", "rate"
    );
    for k in 0..dts.len() {
        println!(
            "{:>10.6} {:>6} {:>11.4e} {:>6}",
            dts[k],
            steps[k],
            errs[k],
            local_rate(&dts, &errs, k)
        );
    }
    println!("least-squares rate: {rate:.3}");
    assert!(
        (0.9..=1.1).contains(&rate),
        "backward Euler rate {rate:.3} outside [0.9, 1.1]"
    );
}
