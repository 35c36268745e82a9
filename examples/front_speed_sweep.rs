//! Planar front speed against McKean's c = √(2kD)(½ − a) = 1.6 over h, Δt and the mass matrix.
//!
//! Strip [0, 80] × [0, 3] (unstructured, target size h), V = 1 for x ≤ 5 at t = 0, activation
//! (V* = 0.5) at x = 30 and x = 70 on the centre line, speed = 40 / Δt_act. By default the fast
//! subsystem (r ≡ 0: μ1 = ε = 0); the argument `full` uses the full Table-1 kinetics, and
//! `sbdf2` or `cnab` a second-order scheme instead of the paper's (with Δt up to 0.08).
//! `cargo run --release --example front_speed_sweep [full] [sbdf2|cnab]` — the tables in
//! docs/verification.md (sections 2 and 2b; SBDF2's there, CNAB's by the same command).
use mefsim::analysis::ActivationTimes;
use mefsim::fem::{QuadratureRule, TensorField};
use mefsim::mesh::{unstructured_rectangle, PointLocator};
use mefsim::physics::{ActiveTension, AlievPanfilov};
use mefsim::solvers::*;
use nalgebra::Matrix2;

fn speed(h: f64, dt: f64, mass: MassKind, fast: bool, scheme: TimeScheme) -> f64 {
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
        scheme,
        mass,
        solver: LinearSolverKind::Cholesky,
        cg: CgParams::default(),
        precision: OperatorPrecision::Double,
        kinetics: kin.into(),
        gates: Default::default(),
        tension: ActiveTension::default(),
        adaptive: None,
    };
    let mut st = MonodomainStepper::new(&mesh, &d, params).unwrap();
    let mut s = EpState::uniform(mesh.n_nodes(), 0.0, &[0.0], 0.0);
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
    let args: Vec<String> = std::env::args().skip(1).collect();
    let fast = !args.iter().any(|a| a == "full");
    let (scheme, dts) = if args.iter().any(|a| a == "sbdf2") {
        (TimeScheme::Sbdf2, [0.08, 0.04, 0.02, 0.01])
    } else if args.iter().any(|a| a == "cnab") {
        (TimeScheme::Cnab, [0.08, 0.04, 0.02, 0.01])
    } else {
        (TimeScheme::SemiImplicit, [0.04, 0.02, 0.01, 0.005])
    };
    for mass in [MassKind::Lumped, MassKind::Consistent, MassKind::Mixed] {
        for h in [2.0, 1.0, 0.5, 0.25] {
            for dt in dts {
                let c = speed(h, dt, mass, fast, scheme);
                println!(
                    "{mass:?} h={h} dt={dt} c={c:.4} err={:+.2}%",
                    (c / 1.6 - 1.0) * 100.0
                );
            }
        }
    }
}
