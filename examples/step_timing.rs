use mefsim::fem::{QuadratureRule, TensorField};
use mefsim::mesh::unstructured_rectangle;
use mefsim::physics::{ActiveTension, AlievPanfilov};
use mefsim::solvers::*;
use nalgebra::Matrix2;
use std::time::Instant;
fn main() {
    let h: f64 = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(1.0);
    let t = Instant::now();
    let mesh = unstructured_rectangle(250.0, 250.0, h).unwrap();
    println!("mesh {} nodes in {:?}", mesh.n_nodes(), t.elapsed());
    spmv_bench(&mesh);
    let d = TensorField::constant(&mesh, QuadratureRule::triangle(1), Matrix2::identity());
    for (mass, solver) in [
        (MassKind::Lumped, LinearSolverKind::Cholesky),
        (MassKind::Mixed, LinearSolverKind::Cholesky),
        (MassKind::Lumped, LinearSolverKind::Cg),
        (MassKind::Mixed, LinearSolverKind::Cg),
    ] {
        let params = MonodomainParams {
            dt: 0.01,
            scheme: TimeScheme::SemiImplicit,
            mass,
            solver,
            cg: CgParams {
                rel_tol: 1e-8,
                ..Default::default()
            },
            kinetics: AlievPanfilov::default(),
            tension: ActiveTension::default(),
        };
        let t = Instant::now();
        let mut st = MonodomainStepper::new(&mesh, &d, params).unwrap();
        let setup = t.elapsed();
        let mut s = EpState::uniform(mesh.n_nodes(), 0.0, 0.0, 0.0);
        for (i, p) in mesh.points.iter().enumerate() {
            if (p[0] - 125.0).hypot(p[1] - 125.0) < 10.0 {
                s.v[i] = 1.0;
            }
        }
        let stim = vec![0.0; mesh.n_nodes()];
        let n = 300;
        let t = Instant::now();
        for _ in 0..n {
            st.step(&mut s, &stim).unwrap();
        }
        let el = t.elapsed().as_secs_f64() / n as f64;
        let tm = st.timings();
        println!("{mass:?} {solver:?}: setup {setup:?}, {:.3} ms/step, {:.2e} node-steps/s; reaction {:.3} solve {:.3} ms/step; cg it/step {:.1}", el*1e3, mesh.n_nodes() as f64/el, tm.reaction.as_secs_f64()*1e3/n as f64, tm.solve.as_secs_f64()*1e3/n as f64, tm.cg_iterations as f64/n as f64);
    }
}
#[allow(dead_code)]
pub fn spmv_bench(mesh: &mefsim::mesh::Mesh) {
    let p = mefsim::fem::SparsityPattern::p1(mesh);
    let vals = vec![1.0; p.nnz()];
    let x = vec![1.0; p.n];
    let mut y = vec![0.0; p.n];
    let t = Instant::now();
    for _ in 0..100 {
        p.mul_vec(&vals, &x, &mut y);
    }
    let el = t.elapsed().as_secs_f64() / 100.0;
    println!(
        "spmv n={} nnz={} {:.3} ms, {:.2} GB/s",
        p.n,
        p.nnz(),
        el * 1e3,
        (p.nnz() * 12 + p.n * 16) as f64 / el / 1e9
    );
}
