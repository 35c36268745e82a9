//! Planar front speed of the fast subsystem (r ≡ 0) against c = √(2kD)(½ − a) over h and Δt.
//! `cargo run --release --example front_speed_sweep`
use mefsim::analysis::ActivationTimes;
use mefsim::fem::{QuadratureRule, TensorField};
use mefsim::mesh::{unstructured_rectangle, PointLocator};
use mefsim::physics::{ActiveTension, AlievPanfilov};
use mefsim::solvers::*;
use nalgebra::Matrix2;

fn speed(h: f64, dt: f64, mass: MassKind, fast: bool) -> f64 {
    let (l, w) = (80.0, 3.0);
    let mesh = unstructured_rectangle(l, w, h).unwrap();

    let mut kin = AlievPanfilov::default();
    if fast {
        kin.mu1 = 0.0;
        kin.epsilon = 0.0;
    }
    let d = TensorField::constant(&mesh, QuadratureRule::triangle(1), Matrix2::identity());
    let params = MonodomainParams {
        dt,
        scheme: TimeScheme::SemiImplicit,
        mass,
        solver: LinearSolverKind::Cholesky,
        cg: CgParams::default(),
        kinetics: kin,
        tension: ActiveTension::default(),
    };
    let mut st = MonodomainStepper::new(&mesh, &d, params).unwrap();
    let mut s = EpState::uniform(mesh.n_nodes(), 0.0, 0.0, 0.0);
    for (i, p) in mesh.points.iter().enumerate() {
        if p[0] <= 5.0 {
            s.v[i] = 1.0;
        }
    }
    let loc = PointLocator::new(&mesh);
    let probes: Vec<_> = [30.0, 70.0]
        .iter()
        .map(|&x| loc.locate(&mesh, [x, w / 2.0]).unwrap())
        .collect();
    let pv = |s: &EpState| {
        probes
            .iter()
            .map(|p| p.interpolate(&mesh, &s.v))
            .collect::<Vec<_>>()
    };
    let mut act = ActivationTimes::new(0.5, 0.0, &pv(&s));
    let stim = vec![0.0; mesh.n_nodes()];
    let mut n = 0u64;
    while act.get(1).is_none() && (n as f64) * dt < 200.0 {
        st.step(&mut s, &stim).unwrap();
        n += 1;
        act.update((n - 1) as f64 * dt, n as f64 * dt, &pv(&s));
    }
    40.0 / (act.get(1).unwrap() - act.get(0).unwrap())
}

fn main() {
    let fast = std::env::args().nth(1).as_deref() != Some("full");
    for mass in [MassKind::Mixed] {
        for h in [1.5, 1.25] {
            for dt in [0.02, 0.01] {
                let c = speed(h, dt, mass, fast);
                println!(
                    "{mass:?} h={h} dt={dt} c={c:.4} err={:+.2}%",
                    (c / 1.6 - 1.0) * 100.0
                );
            }
        }
    }
}
