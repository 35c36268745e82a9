//! Divan benchmarks of the mechanics kernels on a structured grid of the 250 × 250 slab in the
//! 20%-stretched state, for both formulations on the same grids: Jacobian + residual assembly,
//! residual-only assembly (the line search), and a whole Newton solve from rest (assembly,
//! reused-symbolic factorisations, solves); `mixed_*` are the mixed-primal RT0/BDM1/P0
//! counterparts of the Taylor–Hood P2/P1 benches. `cargo bench --bench mechanics`;
//! `mefsim bench --mechanics --formulation taylor-hood,mixed-primal` times the full-size Newton
//! solves with the split and their ratio.

use mefsim::mesh::structured_rectangle;
use mefsim::solvers::mechanics::mixed_primal::{MixedPrimal, MixedPrimalParams, MixedPrimalSolver};
use mefsim::solvers::mechanics::{
    newton_linear_params, MechanicsBcs, MechanicsModel, TaylorHood, TaylorHoodSolver,
};
use mefsim::solvers::newton::NewtonParams;
use mefsim::solvers::DirectMethod;

fn main() {
    divan::main();
}

/// Cells per side: 60 → 3,721 vertices (33k dofs), 120 → 14,641 vertices (131k dofs).
const SIDES: [usize; 2] = [60, 120];

fn solver(side_cells: usize) -> (TaylorHoodSolver, Vec<f64>, Vec<f64>) {
    let mesh = structured_rectangle(250.0, 250.0, side_cells, side_cells).expect("mesh");
    let model = MechanicsModel::default();
    let bcs = MechanicsBcs::uniaxial_stretch(50.0, [0.0, 0.0]);
    let problem = TaylorHood::new(&mesh, &bcs, &model).expect("BCs");
    let s = TaylorHoodSolver::new(
        problem,
        model,
        NewtonParams::default(),
        newton_linear_params(DirectMethod::Ldlt),
    )
    .expect("symbolic");
    let x = s.problem.initial_state(&model);
    let ta = vec![0.0; mesh.n_nodes()];
    (s, x, ta)
}

fn stretched(side_cells: usize) -> (TaylorHoodSolver, Vec<f64>, Vec<f64>) {
    let (mut s, mut x, ta) = solver(side_cells);
    s.solve(&mut x, &ta, 0.0, 1.0).expect("converges");
    (s, x, ta)
}

#[divan::bench(args = SIDES, sample_count = 10)]
fn jacobian_assembly(bencher: divan::Bencher, n: usize) {
    let (mut s, x, ta) = stretched(n);
    bencher.bench_local(|| s.jacobian(&x, &ta).expect("no inversion").len());
}

#[divan::bench(args = SIDES, sample_count = 10)]
fn residual_assembly(bencher: divan::Bencher, n: usize) {
    let (mut s, x, ta) = stretched(n);
    bencher.bench_local(|| s.residual(&x, &ta).expect("no inversion").len());
}

#[divan::bench(args = SIDES, sample_count = 5)]
fn newton_solve_20_percent(bencher: divan::Bencher, n: usize) {
    let (mut s, x0, ta) = solver(n);
    bencher.bench_local(|| {
        let mut x = x0.clone();
        s.solve(&mut x, &ta, 0.0, 1.0)
            .expect("converges")
            .iterations
    });
}

fn mixed_solver(side_cells: usize) -> (MixedPrimalSolver, Vec<f64>, Vec<f64>) {
    let mesh = structured_rectangle(250.0, 250.0, side_cells, side_cells).expect("mesh");
    let model = MechanicsModel::default();
    let bcs = MechanicsBcs::uniaxial_stretch(50.0, [0.0, 0.0]);
    let problem = MixedPrimal::new(&mesh, &bcs, MixedPrimalParams::default()).expect("BCs");
    let s = MixedPrimalSolver::new(
        problem,
        model,
        NewtonParams::default(),
        newton_linear_params(DirectMethod::StaticPivotLu),
    )
    .expect("symbolic");
    let x = s.problem.initial_state(&model);
    let ta = vec![0.0; mesh.n_nodes()];
    (s, x, ta)
}

fn mixed_stretched(side_cells: usize) -> (MixedPrimalSolver, Vec<f64>, Vec<f64>) {
    let (mut s, mut x, ta) = mixed_solver(side_cells);
    s.solve(&mut x, &ta, 0.0, 1.0).expect("converges");
    (s, x, ta)
}

#[divan::bench(args = SIDES, sample_count = 10)]
fn mixed_jacobian_assembly(bencher: divan::Bencher, n: usize) {
    let (mut s, x, ta) = mixed_stretched(n);
    bencher.bench_local(|| s.jacobian(&x, &ta, 0.0, 1.0).expect("no inversion").len());
}

#[divan::bench(args = SIDES, sample_count = 10)]
fn mixed_residual_assembly(bencher: divan::Bencher, n: usize) {
    let (mut s, x, ta) = mixed_stretched(n);
    bencher.bench_local(|| s.residual(&x, &ta, 0.0, 1.0).expect("no inversion").len());
}

/// A fresh solver per sample (as for Taylor–Hood): the first Newton step factorises, later
/// ones may reuse a factorisation.
#[divan::bench(args = [60], sample_count = 3)]
fn mixed_newton_solve_20_percent(bencher: divan::Bencher, n: usize) {
    bencher
        .with_inputs(|| mixed_solver(n))
        .bench_local_values(|(mut s, mut x, ta)| {
            s.solve(&mut x, &ta, 0.0, 1.0)
                .expect("converges")
                .iterations
        });
}
