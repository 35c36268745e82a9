//! Taylor–Hood P2/P1 against mixed-primal RT0/BDM1/P0 on the paper's 250 × 250 slab, under
//! refinement, with cost: `cargo run --release --example mechanics_formulations -- [case]
//! [h=20,10,5] [reference_h=2.5]`.
//!
//! Cases:
//! * `pacing` (default): the mechanical state of the paper's pacing protocol (Figure 6) at its
//!   peak, t = t* + T/2: left side clamped, right side u = (A, 0) with A = 50, top and bottom
//!   free (an isotropic Tₐ is absorbed by the pressure, so the state is that of the boundary
//!   data alone). The clamped corners make the field non-homogeneous (stress concentrations).
//! * `uniaxial`: the 20 % stretch (left u_x = 0, right u_x = 50, (0, 125) pinned): homogeneous,
//!   reproduced exactly by both.
//!
//! For each formulation and h it prints dofs, Newton iterations, assembly / factorisation /
//! solve seconds, and the relative L² differences of u and of the Cauchy stress σ from a
//! Taylor–Hood reference solution at `reference_h` (evaluated at degree-4 quadrature points of
//! the coarse mesh, located in the reference mesh), plus σ₁₁ at the centre and u_y at (125, 250).
use mefsim::fem::QuadratureRule;
use mefsim::mesh::{unstructured_rectangle, Mesh, PointLocator};
use mefsim::solvers::mechanics::mixed_primal::{MixedPrimal, MixedPrimalParams, MixedPrimalSolver};
use mefsim::solvers::mechanics::Mechanics;
use mefsim::solvers::mechanics::{
    newton_linear_params, MechanicsBcs, MechanicsModel, TaylorHood, TaylorHoodSolver,
};
use mefsim::solvers::newton::NewtonParams;
use mefsim::solvers::DirectMethod;
use nalgebra::Matrix2;
use std::time::Instant;

fn bcs(case: &str) -> MechanicsBcs {
    match case {
        "uniaxial" => MechanicsBcs::uniaxial_stretch(50.0, [0.0, 125.0]),
        _ => MechanicsBcs::clamped_pull(50.0),
    }
}

struct Solved {
    mesh: Mesh,
    solver: Mechanics,
    x: Vec<f64>,
    ta: Vec<f64>,
    newton: usize,
    assembly: f64,
    factor: f64,
    solve: f64,
    wall: f64,
}

fn solve(case: &str, h: f64, mixed: bool) -> Solved {
    let mesh = unstructured_rectangle(250.0, 250.0, h).expect("mesh");
    let model = MechanicsModel::default();
    let b = bcs(case);
    let newton = NewtonParams::default();
    let start = Instant::now();
    let mut solver = if mixed {
        let pb = MixedPrimal::new(&mesh, &b, MixedPrimalParams::default()).expect("BCs");
        Mechanics::MixedPrimal(
            MixedPrimalSolver::new(
                pb,
                model,
                newton,
                newton_linear_params(DirectMethod::StaticPivotLu),
            )
            .expect("symbolic"),
        )
    } else {
        let pb = TaylorHood::new(&mesh, &b, &model).expect("BCs");
        Mechanics::TaylorHood(
            TaylorHoodSolver::new(pb, model, newton, newton_linear_params(DirectMethod::Ldlt))
                .expect("symbolic"),
        )
    };
    let mut x = solver.reference_state();
    let ta = vec![0.0; mesh.n_nodes()];
    let mut infos = Vec::new();
    let steps = 2;
    for k in 1..=steps {
        let (s0, s1) = ((k - 1) as f64 / steps as f64, k as f64 / steps as f64);
        infos.extend(
            solver
                .solve_increment(&mut x, &ta, (0.0, s0), (0.0, s1))
                .expect("converges"),
        );
    }
    Solved {
        newton: infos.iter().map(|i| i.iterations).sum(),
        assembly: infos.iter().map(|i| i.assembly_seconds).sum(),
        factor: infos.iter().map(|i| i.factor_seconds).sum(),
        solve: infos.iter().map(|i| i.solve_seconds).sum(),
        wall: start.elapsed().as_secs_f64(),
        mesh,
        solver,
        x,
        ta,
    }
}

fn sym(m: &Matrix2<f64>) -> Matrix2<f64> {
    (m + m.transpose()) * 0.5
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let case = args.first().map_or("pacing", String::as_str).to_string();
    let hs: Vec<f64> = args.get(1).map_or(vec![20.0, 10.0, 5.0], |s| {
        s.split(',').map(|v| v.parse().expect("h")).collect()
    });
    let href: f64 = args.get(2).map_or(2.5, |s| s.parse().expect("reference h"));
    let reference = solve(&case, href, false);
    let ref_locator = PointLocator::new(&reference.mesh);
    let at = |s: &Solved, p: [f64; 2]| {
        let loc = PointLocator::new(&s.mesh)
            .locate(&s.mesh, p)
            .expect("inside");
        let ps = s
            .solver
            .point_stress(&s.x, &s.ta, loc.triangle, loc.barycentric)
            .expect("J > 0");
        let u = s
            .solver
            .displacement_at(&s.x, loc.triangle, loc.barycentric);
        (ps.cauchy[(0, 0)], u)
    };
    let (s_ref, u_ref) = at(&reference, [125.0, 125.0]);
    let (_, ut_ref) = at(&reference, [125.0, 250.0]);
    println!(
        "case {case}; reference Taylor–Hood h = {href}: {} dofs, sigma11(125,125) = {s_ref:.6}, u(125,125) = ({:.5}, {:.5}), u_y(125,250) = {:.5}",
        reference.solver.n_dofs(),
        u_ref[0],
        u_ref[1],
        ut_ref[1]
    );
    println!("| formulation | h | dofs | Newton its | assembly s | factorisation s | solve s | wall s | rel. L2 diff u | rel. L2 diff sigma | sigma11(125,125) | u_y(125,250) |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    let rule = QuadratureRule::triangle(4);
    for &h in &hs {
        for mixed in [false, true] {
            let s = solve(&case, h, mixed);
            let (mut du, mut nu, mut ds, mut ns) = (0.0, 0.0, 0.0, 0.0);
            for t in 0..s.mesh.n_triangles() {
                let pts = s.mesh.triangle_points(t);
                let area = 0.5
                    * ((pts[1][0] - pts[0][0]) * (pts[2][1] - pts[0][1])
                        - (pts[2][0] - pts[0][0]) * (pts[1][1] - pts[0][1]));
                for (q, &w) in rule.weights.iter().enumerate() {
                    let xq = rule.position(q, &pts);
                    let l = rule.points[q];
                    let loc = ref_locator.locate(&reference.mesh, xq).expect("inside");
                    let r = reference
                        .solver
                        .point_stress(&reference.x, &reference.ta, loc.triangle, loc.barycentric)
                        .expect("J > 0");
                    let ur = reference.solver.displacement_at(
                        &reference.x,
                        loc.triangle,
                        loc.barycentric,
                    );
                    let p = s.solver.point_stress(&s.x, &s.ta, t, l).expect("J > 0");
                    let u = s.solver.displacement_at(&s.x, t, l);
                    let wa = w * area;
                    du += wa * ((u[0] - ur[0]).powi(2) + (u[1] - ur[1]).powi(2));
                    nu += wa * (ur[0].powi(2) + ur[1].powi(2));
                    ds += wa * (sym(&p.cauchy) - sym(&r.cauchy)).norm_squared();
                    ns += wa * sym(&r.cauchy).norm_squared();
                }
            }
            let (sc, _) = at(&s, [125.0, 125.0]);
            let (_, ut) = at(&s, [125.0, 250.0]);
            println!(
                "| {} | {h} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3e} | {:.3e} | {sc:.6} | {:.5} |",
                if mixed { "mixed-primal" } else { "taylor-hood" },
                s.solver.n_dofs(),
                s.newton,
                s.assembly,
                s.factor,
                s.solve,
                s.wall,
                (du / nu).sqrt(),
                (ds / ns).sqrt(),
                ut[1]
            );
        }
    }
}
