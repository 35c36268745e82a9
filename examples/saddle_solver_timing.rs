//! Times [`SparseDirectSolver`] on a Stokes-like saddle-point system (P1-iso-P2 velocity / P1
//! pressure on a structured mesh, the pattern of Taylor–Hood P2/P1):
//! `cargo run --release --example saddle_solver_timing -- [nc=250] [methods=ldlt,lu]
//! [par=seq,rayon] [shift=0] [c=0] [delta=1e-8] [probe=true]` (`methods` may include `lblt`, the
//! evaluated alternative: faer's intranode Bunch–Kaufman on the same structure).
//!
//! The pressure mesh has nc × nc cells, the velocity mesh is its uniform refinement (2nc × 2nc
//! cells), with the velocity clamped on three sides: about 8 nc² velocity and nc² pressure
//! unknowns (nc = 250: ≈ 563k; nc = 125: ≈ 142k). K is the linear-elasticity operator
//! ∫ 2μ ε(u):ε(v), B the divergence coupling, and the pressure block is zero. For each method and
//! parallelism the example times the symbolic analysis, a first and a repeated numeric
//! factorisation (new values, same pattern), and a solve with refinement of a manufactured
//! right-hand side, and prints the peak resident memory that each method adds (VmHWM after it,
//! minus VmRSS before it, the peak being reset in between).
use mefsim::fem::p1::consistent_mass;
use mefsim::fem::P1Triangle;
use mefsim::mesh::structured_rectangle;
use mefsim::solvers::sparse_direct::{
    DirectMethod, DirectSolveInfo, SparseDirectParams, SparseDirectSolver,
};
use std::collections::HashMap;
use std::time::Instant;

/// A saddle-point matrix in full symmetric CSR with its unknown signs.
struct System {
    n_u: usize,
    n_p: usize,
    row_ptr: Vec<u32>,
    col_idx: Vec<u32>,
    values: Vec<f64>,
    signs: Vec<i8>,
}

/// Stokes-like system on [0, 2] × [0, 1]: K = ∫ 2μ ε(u):ε(v) − σ ∫ u·v (`mu`, `shift` σ), and
/// pressure block −c·M_p.
fn stokes(nc: usize, mu: f64, shift: f64, c: f64) -> System {
    let (lx, ly) = (2.0, 1.0);
    let coarse = structured_rectangle(lx, ly, nc, nc).expect("mesh");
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
    // Fine triangles with their parent and the barycentric coordinates (in the parent) of their
    // vertices: the coarse hat functions are linear on each fine triangle.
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
    let tol = 1e-9;
    let clamped = |p: [f64; 2]| p[0] < tol || p[1] < tol || p[1] > ly - tol;
    let mut vel_dof = vec![[usize::MAX; 2]; points.len()];
    let mut n_u = 0;
    for (a, &p) in points.iter().enumerate() {
        if !clamped(p) {
            vel_dof[a] = [n_u, n_u + 1];
            n_u += 2;
        }
    }
    let n = n_u + np;
    let mut trip: Vec<(u32, u32, f64)> = Vec::with_capacity(fine.len() * 80);
    for i in n_u..n {
        trip.push((i as u32, i as u32, 0.0));
    }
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
                        let v = mu * e.area * g[a].dot(&g[b]) - shift * m[a][b];
                        trip.push((i as u32, j as u32, v));
                    }
                    for cb in 0..2 {
                        let j = vel_dof[tri[b]][cb];
                        if j != usize::MAX {
                            let v = mu * e.area * g[a][cb] * g[b][ca];
                            trip.push((i as u32, j as u32, v));
                        }
                    }
                }
                // B_{i,k} = −∫_T q_k ∂_ca φ_a, with ∫_T q_k = |T| · mean of q_k at the vertices.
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
    if c != 0.0 {
        for (t, tri) in coarse.triangles.iter().enumerate() {
            let m = consistent_mass(P1Triangle::new(&coarse.triangle_points(t)).area);
            for a in 0..3 {
                for b in 0..3 {
                    trip.push(((n_u + tri[a]) as u32, (n_u + tri[b]) as u32, -c * m[a][b]));
                }
            }
        }
    }
    trip.sort_unstable_by_key(|&(i, j, _)| ((i as u64) << 32) | j as u64);
    let mut row_ptr = vec![0u32; n + 1];
    let mut col_idx = Vec::with_capacity(trip.len() / 3);
    let mut values: Vec<f64> = Vec::with_capacity(trip.len() / 3);
    let mut last = (u32::MAX, u32::MAX);
    for (i, j, v) in trip {
        if (i, j) == last {
            *values.last_mut().expect("an entry") += v;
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
        n_p: np,
        row_ptr,
        col_idx,
        values,
        signs,
    }
}

/// y = A x for full symmetric CSR.
fn mul(s: &System, values: &[f64], x: &[f64]) -> Vec<f64> {
    (0..s.n_u + s.n_p)
        .map(|i| {
            let (a, b) = (s.row_ptr[i] as usize, s.row_ptr[i + 1] as usize);
            (a..b).map(|k| values[k] * x[s.col_idx[k] as usize]).sum()
        })
        .collect()
}

/// A field of /proc/self/status in MiB (NaN where unavailable).
fn proc_status_mib(field: &str) -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with(field))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

/// Peak resident memory so far (VmHWM), MiB.
fn vm_hwm_mib() -> f64 {
    proc_status_mib("VmHWM:")
}

/// Resets the peak to the current resident set (Linux `clear_refs` 5) and returns VmRSS, so
/// that a later [`vm_hwm_mib`] minus this is the peak added by what ran in between.
fn reset_peak_mib() -> f64 {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
    proc_status_mib("VmRSS:")
}

fn main() {
    let mut nc = 250usize;
    let (mut methods, mut pars) = ("ldlt,lu".to_string(), "seq,rayon".to_string());
    let (mut shift, mut c, mut delta, mut probe) = (0.0f64, 0.0f64, 1e-8f64, true);
    let mut reps = 3usize;
    for arg in std::env::args().skip(1) {
        let (k, v) = arg.split_once('=').expect("arguments are key=value");
        match k {
            "nc" => nc = v.parse().expect("nc"),
            "methods" => methods = v.into(),
            "par" => pars = v.into(),
            "shift" => shift = v.parse().expect("shift"),
            "c" => c = v.parse().expect("c"),
            "delta" => delta = v.parse().expect("delta"),
            "probe" => probe = v.parse().expect("probe"),
            "reps" => reps = v.parse().expect("reps"),
            _ => panic!("unknown argument {k} (nc, methods, par, shift, c, delta, probe, reps)"),
        }
    }
    let t = Instant::now();
    let sys = stokes(nc, 1.0, shift, c);
    let n = sys.n_u + sys.n_p;
    println!(
        "nc = {nc}: {} velocity + {} pressure = {n} unknowns, nnz(A) = {}, assembled in {:.2} s, \
         {} rayon threads, VmHWM {:.0} MiB",
        sys.n_u,
        sys.n_p,
        sys.col_idx.len(),
        t.elapsed().as_secs_f64(),
        rayon::current_num_threads(),
        vm_hwm_mib()
    );
    // Manufactured solution: a smooth field plus a pseudo-random one.
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let x_true: Vec<f64> = (0..n)
        .map(|i| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (i as f64 * 1e-4).sin() + (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
        .collect();
    // The "new values" for the repeated factorisation: μ changed (another Newton iterate).
    let values2: Vec<f64> = {
        let s2 = stokes(nc, 1.7, shift, c);
        assert_eq!(s2.col_idx, sys.col_idx);
        s2.values
    };
    let b = mul(&sys, &sys.values, &x_true);
    let b2 = mul(&sys, &values2, &x_true);
    println!(
        "method par   | symbolic s | 1st numeric s | repeat numeric s min / median | solve+refine \
         s min / median | refinements, rel. residual (μ = 1.7 ; μ = 1) | rel. error | nnz(L) | \
         peak MiB added | pivots"
    );
    for method in methods.split(',') {
        for par in pars.split(',') {
            if method == "lblt" {
                let base = reset_peak_mib();
                lblt(&sys, &b, &x_true, par == "rayon", base);
                continue;
            }
            let method = match method {
                "ldlt" => DirectMethod::Ldlt,
                "lu" => DirectMethod::Lu,
                m => panic!("unknown method {m} (ldlt, lu, lblt)"),
            };
            let base = reset_peak_mib();
            let params = SparseDirectParams {
                method,
                parallel: par == "rayon",
                regularization_delta: delta,
                singularity_probe: probe,
                ..Default::default()
            };
            let t = Instant::now();
            let mut s = SparseDirectSolver::new(n, &sys.row_ptr, &sys.col_idx, &sys.signs, params)
                .expect("symbolic");
            let t_sym = t.elapsed().as_secs_f64();
            let t = Instant::now();
            s.factorize(&sys.values).expect("factorize");
            let t_num1 = t.elapsed().as_secs_f64();
            // Repeated factorisations (alternating values) and solves: min and median, since the
            // machine may be shared.
            let (mut t_num, mut t_solve) = (Vec::new(), Vec::new());
            let (mut info, mut info2, mut err) = (None, None, 0.0);
            for r in 0..reps.max(1) {
                let (vals, rhs) = if r % 2 == 0 {
                    (&values2, &b2)
                } else {
                    (&sys.values, &b)
                };
                let t = Instant::now();
                s.factorize(vals).expect("refactorize");
                t_num.push(t.elapsed().as_secs_f64());
                let mut x = rhs.clone();
                let t = Instant::now();
                let i = s.solve_in_place(&mut x).expect("solve");
                t_solve.push(t.elapsed().as_secs_f64());
                if r % 2 == 0 {
                    info2 = Some(i);
                } else {
                    info = Some(i);
                }
                err = x
                    .iter()
                    .zip(&x_true)
                    .map(|(a, b)| (a - b).powi(2))
                    .sum::<f64>()
                    .sqrt()
                    / x_true.iter().map(|a| a * a).sum::<f64>().sqrt();
            }
            let stats = |v: &mut Vec<f64>| {
                v.sort_by(f64::total_cmp);
                (v[0], v[v.len() / 2])
            };
            let (num_min, num_med) = stats(&mut t_num);
            let (solve_min, solve_med) = stats(&mut t_solve);
            let fmt_info = |i: Option<DirectSolveInfo>| {
                i.map_or("-".to_string(), |i| {
                    format!(
                        "{} it, {:.1e}",
                        i.refinement_iterations, i.relative_residual
                    )
                })
            };
            println!(
                "{:<6} {par:<5} | {t_sym:.2} | {t_num1:.2} | {num_min:.2} / {num_med:.2} | \
                 {solve_min:.3} / {solve_med:.3} | {} ; {} | {err:.1e} | {} | {:.0} | {:?}",
                format!("{method:?}"),
                fmt_info(info2),
                fmt_info(info),
                s.nnz_factor(),
                vm_hwm_mib() - base,
                s.factor_info()
            );
        }
    }
}

/// The evaluated alternative: faer's intranode Bunch–Kaufman LBLᵀ on the same supernodal
/// structure. It pivots only inside supernodes and stops at nothing, so the exact zero pressure
/// pivots of a singleton supernode give NaN; −δ (1e-8) is added to every pressure diagonal first
/// (static regularisation), then plain refinement against the exact matrix. Prints the relative
/// residual after the solve and after each of 3 refinement steps.
fn lblt(sys: &System, b: &[f64], x_true: &[f64], parallel: bool, base_mib: f64) {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::sparse::linalg::cholesky::{
        factorize_symbolic_cholesky, CholeskySymbolicParams, SymmetricOrdering,
    };
    use faer::sparse::linalg::SupernodalThreshold;
    use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
    use faer::{Conj, MatMut, Par, Side};
    let n = sys.n_u + sys.n_p;
    let par = if parallel { Par::rayon(0) } else { Par::Seq };
    let t = Instant::now();
    let pat = SymbolicSparseColMatRef::new_checked(n, n, &sys.row_ptr, None, &sys.col_idx);
    let symbolic = factorize_symbolic_cholesky(
        pat,
        Side::Lower,
        SymmetricOrdering::Amd,
        CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
            ..Default::default()
        },
    )
    .expect("symbolic");
    let t_sym = t.elapsed().as_secs_f64();
    let mut l = vec![0.0; symbolic.len_val()];
    let (mut sub, mut fwd, mut inv) = (vec![0.0; n], vec![0u32; n], vec![0u32; n]);
    let mut buf = MemBuffer::new(
        symbolic
            .factorize_numeric_intranode_lblt_scratch::<f64>(par, Default::default())
            .or(symbolic.solve_in_place_scratch::<f64>(1, par)),
    );
    let mut reg = sys.values.clone();
    for i in sys.n_u..n {
        let (a, e) = (sys.row_ptr[i] as usize, sys.row_ptr[i + 1] as usize);
        let k = sys.col_idx[a..e]
            .binary_search(&(i as u32))
            .expect("diagonal");
        reg[a + k] -= 1e-8;
    }
    let t = Instant::now();
    let f = symbolic.factorize_numeric_intranode_lblt(
        &mut l,
        &mut sub,
        &mut fwd,
        &mut inv,
        SparseColMatRef::new(pat, &reg[..]),
        Side::Lower,
        par,
        MemStack::new(&mut buf),
        Default::default(),
    );
    let t_num = t.elapsed().as_secs_f64();
    let b_norm = b.iter().map(|v| v * v).sum::<f64>().sqrt();
    let (mut x, mut res, mut t_solve) = (vec![0.0; n], Vec::new(), 0.0);
    for _ in 0..4 {
        let ax = mul(sys, &sys.values, &x);
        let mut r: Vec<f64> = b.iter().zip(&ax).map(|(b, a)| b - a).collect();
        if !res.is_empty() {
            res.push(r.iter().map(|v| v * v).sum::<f64>().sqrt() / b_norm);
        } else {
            res.push(f64::NAN);
        }
        let t = Instant::now();
        f.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(&mut r, n, 1),
            par,
            MemStack::new(&mut buf),
        );
        t_solve += t.elapsed().as_secs_f64();
        for (x, r) in x.iter_mut().zip(&r) {
            *x += r;
        }
    }
    let ax = mul(sys, &sys.values, &x);
    res.push(
        b.iter()
            .zip(&ax)
            .map(|(b, a)| (b - a).powi(2))
            .sum::<f64>()
            .sqrt()
            / b_norm,
    );
    let err = x
        .iter()
        .zip(x_true)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        .sqrt()
        / x_true.iter().map(|a| a * a).sum::<f64>().sqrt();
    println!(
        "Lblt   {:<5} | {t_sym:.2} | {t_num:.2} | - | {:.3} per solve | residual after 0..3 \
         refinements {} | {err:.1e} | {} | {:.0} |",
        if parallel { "rayon" } else { "seq" },
        t_solve / 4.0,
        res[1..]
            .iter()
            .map(|r| format!("{r:.1e}"))
            .collect::<Vec<_>>()
            .join(", "),
        symbolic.len_val(),
        vm_hwm_mib() - base_mib
    );
}
