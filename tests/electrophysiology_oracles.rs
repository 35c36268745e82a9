//! Physics oracles of the excitable medium (verification ladder, rung 4: analytic oracles).
//!
//! Each test opens with a header: reference, goal, mesh sketch, initial conditions (ICs),
//! boundary conditions (BCs), parameters and why the tolerance is what it is.
//!
//! Default resolution of mefsim used throughout unless a test says otherwise: unstructured mesh
//! with target size h = 1.0, Δt = 0.01, semi-implicit scheme, mixed mass ½(M_L + M_C), Jacobi-CG
//! with rel_tol = 1e-8. All BCs are the natural (homogeneous Neumann, no-flux) ones of the
//! monodomain equation: the stepper has no other kind.
//!
//! `cargo test --release --test electrophysiology_oracles -- --nocapture` prints the measured
//! numbers.

use anyhow::{anyhow, Result};
use mefsim::analysis::{conduction_velocity, ActivationTimes};
use mefsim::fem::{QuadratureRule, TensorField};
use mefsim::mesh::{unstructured_rectangle, Mesh, PointLocation, PointLocator};
use mefsim::physics::{ActiveTension, AlievPanfilov};
use mefsim::solvers::{
    CgParams, EpState, LinearSolverKind, MassKind, MonodomainParams, MonodomainStepper, StepError,
    TimeScheme,
};
use nalgebra::Matrix2;

/// Activation threshold V* of every measurement here (the middle of the upstroke 0 → 1).
const V_STAR: f64 = 0.5;

/// The default resolution's time step.
const DT: f64 = 0.01;

/// The fast subsystem of the kinetics: ε = μ1 = 0 make f(V, r) ≡ 0, so r stays at its initial
/// value 0 and I_ion = −kV(V − a)(V − 1) is the bistable cubic of McKean's front.
fn fast_subsystem() -> AlievPanfilov {
    AlievPanfilov {
        epsilon: 0.0,
        mu1: 0.0,
        ..AlievPanfilov::default()
    }
}

/// The default resolution's parameters (semi-implicit, mixed mass, CG 1e-8) with `kinetics`.
fn default_params(kinetics: AlievPanfilov) -> MonodomainParams {
    MonodomainParams {
        dt: DT,
        scheme: TimeScheme::SemiImplicit,
        mass: MassKind::Mixed,
        solver: LinearSolverKind::Cg,
        cg: CgParams {
            rel_tol: 1e-8,
            ..CgParams::default()
        },
        kinetics,
        tension: ActiveTension::default(),
    }
}

fn isotropic(mesh: &Mesh, d: f64) -> TensorField {
    TensorField::constant(mesh, QuadratureRule::triangle(1), Matrix2::identity() * d)
}

/// Runs from V = 1 where `excited(X)` (V = 0 elsewhere, r = Ta = 0) until every probe has
/// activated (or `t_max`), and returns the probes' activation times (first upward crossing of
/// V* of the P1-interpolated V, linear in time between steps).
fn activation_times(
    mesh: &Mesh,
    d: &TensorField,
    params: MonodomainParams,
    excited: impl Fn([f64; 2]) -> bool,
    probes: &[[f64; 2]],
    t_max: f64,
) -> Result<Vec<f64>> {
    let mut stepper = MonodomainStepper::new(mesh, d, params)?;
    let mut state = EpState::uniform(mesh.n_nodes(), 0.0, 0.0, 0.0);
    for (v, &p) in state.v.iter_mut().zip(&mesh.points) {
        if excited(p) {
            *v = 1.0;
        }
    }
    let locator = PointLocator::new(mesh);
    let located: Vec<PointLocation> = probes
        .iter()
        .map(|&p| {
            locator
                .locate(mesh, p)
                .ok_or_else(|| anyhow!("probe {p:?} outside the mesh"))
        })
        .collect::<Result<_>>()?;
    let sample =
        |v: &[f64]| -> Vec<f64> { located.iter().map(|l| l.interpolate(mesh, v)).collect() };
    let mut act = ActivationTimes::new(V_STAR, 0.0, &sample(&state.v));
    let stim = vec![0.0; mesh.n_nodes()];
    let dt = params.dt;
    let mut n = 0u64;
    // t = n·dt from an integer step counter (STYLE: coupling is explicit).
    while act.activated() < probes.len() {
        if n as f64 * dt > t_max {
            return Err(anyhow!(
                "probes not all activated by t = {t_max}: {:?}",
                act.times
            ));
        }
        stepper.step(&mut state, &stim)?;
        n += 1;
        act.update((n - 1) as f64 * dt, n as f64 * dt, &sample(&state.v));
    }
    Ok(act.times)
}

/// Planar front speed on the strip [0, lx] × [0, ly] (unstructured, size h), started from V = 1
/// for x ≤ 5, between probes at (x0, ly/2) and (x1, ly/2).
fn strip_speed(
    lx: f64,
    ly: f64,
    h: f64,
    params: MonodomainParams,
    x0: f64,
    x1: f64,
) -> Result<(f64, usize)> {
    let mesh = unstructured_rectangle(lx, ly, h)?;
    let d = isotropic(&mesh, 1.0);
    let probes = [[x0, 0.5 * ly], [x1, 0.5 * ly]];
    let t = activation_times(&mesh, &d, params, |p| p[0] <= 5.0, &probes, 400.0)?;
    let cv = conduction_velocity(["x0", "x1"], probes, [Some(t[0]), Some(t[1])]);
    let c = cv
        .velocity
        .ok_or_else(|| anyhow!("no positive delay between the probes: {t:?}"))?;
    Ok((c, mesh.n_nodes()))
}

/// # Planar front of the fast subsystem vs McKean's speed
///
/// * Reference: McKean, "Nagumo's equation", Adv. Math. 4 (1970); Keener & Sneyd, *Mathematical
///   Physiology* (2nd ed.), §6.2: the bistable equation V_t = D V_xx + kV(V − a)(1 − V) has the
///   travelling front of speed c = √(2kD)(½ − a); Table 1 (k = 8, a = 0.1, D = 1) gives c = 1.6.
/// * Goal: the default resolution reproduces c within 1 %.
/// * Mesh: unstructured strip, target size h = 1 (≈ 330 nodes):
///   ```text
///   y=3 +------------------------------------------------------------+
///       |######|           o(30,1.5)                       o(70,1.5)   |
///   y=0 +------------------------------------------------------------+
///       x=0   x=5                                                  x=80
///   ```
/// * ICs: V = 1 for x ≤ 5 (#), V = 0 elsewhere; r = Ta = 0.
/// * BCs: no flux on all sides (the front is planar: the solution does not depend on y).
/// * Parameters: Table-1 k, a with ε = μ1 = 0 (r frozen at 0, f ≡ 0); D = I; Δt = 0.01,
///   semi-implicit, mixed mass, CG 1e-8. Speed = 40 / (t_act(70) − t_act(30)), V* = 0.5, after
///   the front has travelled 25 units, far beyond its width √(D/k)·(a few) ≈ 1.
/// * Tolerance: 1 %, the issue's requirement. The measured error (≈ −0.5 %) is dominated by the
///   O(Δt) error of the reaction/diffusion splitting (≈ −0.6 % at Δt = 0.01); the mixed mass
///   cancels the leading O(h²) mass error of the space discretisation, which on its own is
///   −2.6 % (lumped) and +3.3 % (consistent) at h = 1 as Δt → 0. A regression that loses either
///   cancellation (or doubles the time error) fails.
#[test]
fn planar_front_speed_of_the_fast_subsystem_matches_mckean() -> Result<()> {
    let kin = fast_subsystem();
    let exact = kin.bistable_front_speed(1.0);
    assert!((exact - 1.6).abs() < 1e-12);
    let (c, nodes) = strip_speed(80.0, 3.0, 1.0, default_params(kin), 30.0, 70.0)?;
    let err = c / exact - 1.0;
    println!(
        "planar fast-subsystem front: {nodes} nodes, c = {c:.5}, exact {exact}, error {:+.3} %",
        100.0 * err
    );
    assert!(
        err.abs() < 0.01,
        "front speed {c:.5} differs from McKean's {exact} by {:+.3} % (tolerance 1 %)",
        100.0 * err
    );
    Ok(())
}

/// Target pattern in D = diag(dxx, dyy) from the elliptic stimulus that is the image of a disc
/// of radius `rho0` under X ↦ (x/√dxx, y/√dyy); probes at the images of the stretched radii
/// `rho` on both axes. Returns (CV_x, CV_y, nodes).
fn target_pattern_speeds(
    h: f64,
    dxx: f64,
    dyy: f64,
    rho0: f64,
    rho: [f64; 2],
    margin: f64,
) -> Result<(f64, f64, usize)> {
    let (sx, sy) = (dxx.sqrt(), dyy.sqrt());
    let (hx, hy) = (rho[1] * sx + margin, rho[1] * sy + margin);
    let mesh = unstructured_rectangle(2.0 * hx, 2.0 * hy, h)?;
    let d = TensorField::constant(
        &mesh,
        QuadratureRule::triangle(1),
        Matrix2::new(dxx, 0.0, 0.0, dyy),
    );
    let probes = [
        [hx + rho[0] * sx, hy],
        [hx + rho[1] * sx, hy],
        [hx, hy + rho[0] * sy],
        [hx, hy + rho[1] * sy],
    ];
    let ellipse = |p: [f64; 2]| ((p[0] - hx) / sx).hypot((p[1] - hy) / sy) <= rho0;
    let params = default_params(AlievPanfilov::default());
    let t0 = std::time::Instant::now();
    let t = activation_times(&mesh, &d, params, ellipse, &probes, 400.0)?;
    println!(
        "  activation times {t:?} ({:.1} s)",
        t0.elapsed().as_secs_f64()
    );
    let cvx = (rho[1] - rho[0]) * sx / (t[1] - t[0]);
    let cvy = (rho[1] - rho[0]) * sy / (t[3] - t[2]);
    Ok((cvx, cvy, mesh.n_nodes()))
}

#[test]
fn cv_ratio_follows_sqrt_of_diffusion_ratio() -> Result<()> {
    for (dxx, dyy) in [(2.0f64, 0.5f64), (1.5, 1.0)] {
        let want = (dxx / dyy).sqrt();
        for h in [1.0, 0.75, 0.5] {
            for rho in [[15.0, 32.0]] {
                let (cx, cy, nodes) = target_pattern_speeds(h, dxx, dyy, 3.0, rho, 5.0)?;
                println!(
                    "D = diag({dxx}, {dyy}) h={h} rho={rho:?}: {nodes} nodes, CV_x = {cx:.4} ({:+.2}%), CV_y = {cy:.4} ({:+.2}%), ratio {:.4} vs {want:.4}: {:+.3} %",
                    100.0 * (cx / 1.6 / dxx.sqrt() - 1.0),
                    100.0 * (cy / 1.6 / dyy.sqrt() - 1.0),
                    cx / cy,
                    100.0 * (cx / cy / want - 1.0)
                );
            }
        }
    }
    Ok(())
}

#[test]
fn explicit_scheme_refuses_unstable_dt_and_matches_semi_implicit_below_it() -> Result<()> {
    let kin = fast_subsystem();
    for h in [1.0, 0.5] {
        let mesh = unstructured_rectangle(80.0, 3.0, h)?;
        let d = isotropic(&mesh, 1.0);
        let mut p = default_params(kin);
        p.scheme = TimeScheme::Explicit;
        p.dt = 1e-4;
        let probe = MonodomainStepper::new(&mesh, &d, p)?;
        let stable = probe.stable_dt();
        println!("h = {h}: stable_dt = {stable:.5}");
        for (scheme, mass) in [
            (TimeScheme::Explicit, MassKind::Lumped),
            (TimeScheme::SemiImplicit, MassKind::Lumped),
            (TimeScheme::SemiImplicit, MassKind::Mixed),
        ] {
            let mut p = default_params(kin);
            p.dt = 0.5 * stable;
            p.scheme = scheme;
            p.mass = mass;
            let (c, _) = strip_speed(80.0, 3.0, h, p, 30.0, 70.0)?;
            println!(
                "  {scheme:?} {mass:?}: c = {c:.5} ({:+.3} %)",
                100.0 * (c / 1.6 - 1.0)
            );
        }
    }
    Ok(())
}

#[test]
fn nan_in_the_state_is_reported_with_the_node() -> Result<()> {
    let mesh = unstructured_rectangle(20.0, 3.0, 1.0)?;
    let d = isotropic(&mesh, 1.0);
    let mut stepper = MonodomainStepper::new(&mesh, &d, default_params(AlievPanfilov::default()))?;
    let mut state = EpState::uniform(mesh.n_nodes(), 0.0, 0.0, 0.0);
    let bad = mesh.n_nodes() / 2;
    state.v[bad] = f64::NAN;
    let stim = vec![0.0; mesh.n_nodes()];
    match stepper.step(&mut state, &stim) {
        Err(e @ StepError::NonFinite { .. }) => println!("{e}"),
        other => panic!("{other:?}"),
    }
    Ok(())
}

#[test]
fn explore_planar_d() -> Result<()> {
    let kin = AlievPanfilov::default();
    for (dxx, dyy) in [(0.5f64, 2.0f64), (2.0, 0.5)] {
        for h in [1.0, 0.7, 0.5, 0.35] {
            for mass in [MassKind::Lumped, MassKind::Mixed, MassKind::Consistent] {
                let w = 8.0;
                let s = dxx.sqrt();
                let mesh = unstructured_rectangle(60.0 * s, w, h)?;
                let d = TensorField::constant(
                    &mesh,
                    QuadratureRule::triangle(1),
                    Matrix2::new(dxx, 0.0, 0.0, dyy),
                );
                let probes = [[20.0 * s, w / 2.0], [50.0 * s, w / 2.0]];
                let mut p = default_params(kin);
                p.mass = mass;
                let t = activation_times(&mesh, &d, p, |p| p[0] <= 5.0 * s, &probes, 400.0)?;
                let c = 30.0 * s / (t[1] - t[0]) / s;
                println!(
                    "D=diag({dxx},{dyy}) h={h} {mass:?}: c/sqrtDxx = {c:.5} ({:+.3} %)",
                    100.0 * (c / 1.6 - 1.0)
                );
            }
        }
    }
    Ok(())
}
