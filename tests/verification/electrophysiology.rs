//! Physics oracles of the excitable medium (verification ladder, rung 4: analytic oracles).
//!
//! Each test opens with a header: reference, goal, mesh sketch, initial conditions (ICs),
//! boundary conditions (BCs), parameters and why the tolerance is what it is.
//!
//! Default resolution of mefsim used throughout unless a test says otherwise: unstructured mesh
//! with target size h = 1.0, Δt = 0.01, semi-implicit scheme, mixed mass ½(M_L + M_C), Jacobi-CG
//! with rel_tol = 1e-7. All BCs are the natural (homogeneous Neumann, no-flux) ones of the
//! monodomain equation: the stepper has no other kind.
//!
//! `cargo test --release --test electrophysiology_oracles -- --nocapture` prints the measured
//! numbers.

use anyhow::{anyhow, Result};
use mefsim::analysis::{conduction_velocity, ActivationTimes};
use mefsim::fem::{QuadratureRule, TensorField};
use mefsim::mesh::{
    diffusion_aligned_stretch, unstructured_rectangle, Mesh, PointLocation, PointLocator,
};
use mefsim::physics::AlievPanfilov;
use mefsim::solvers::step_control::{AdaptiveParams, StepPlan};
use mefsim::solvers::{
    EpState, MassKind, MonodomainParams, MonodomainStepper, StepError, TimeScheme,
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

/// The default resolution's parameters (semi-implicit, mixed mass, CG 1e-7) with `kinetics`.
fn default_params(kinetics: AlievPanfilov) -> MonodomainParams {
    MonodomainParams {
        kinetics: kinetics.into(),
        ..MonodomainParams::with_dt(DT)
    }
}

pub(crate) fn isotropic(mesh: &Mesh, d: f64) -> TensorField {
    TensorField::constant(mesh, QuadratureRule::triangle(1), Matrix2::identity() * d)
}

/// Runs from V = 1 where `excited(X)` (the kinetics' resting state elsewhere, Ta = 0) until
/// every probe has activated (or `t_max`), and returns the probes' activation times (first
/// upward crossing of V* of the P1-interpolated V, linear in time between steps).
pub(crate) fn activation_times(
    mesh: &Mesh,
    d: &TensorField,
    params: MonodomainParams,
    excited: impl Fn([f64; 2]) -> bool,
    probes: &[[f64; 2]],
    t_max: f64,
) -> Result<Vec<f64>> {
    let mut stepper = MonodomainStepper::new(mesh, d, params)?;
    let (v0, y0) = params.kinetics.resting_state();
    let mut state = EpState::uniform(mesh.n_nodes(), v0, &y0, 0.0);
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
    // t = n·dt from an integer step counter, not an accumulated sum.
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
/// * Mesh: unstructured strip, target size h = 1 (587 nodes):
///   ```text
///   y=3 +------------------------------------------------------------+
///       |######|           o(30,1.5)                       o(70,1.5)   |
///   y=0 +------------------------------------------------------------+
///       x=0   x=5                                                  x=80
///   ```
/// * ICs: V = 1 for x ≤ 5 (#), V = 0 elsewhere; r = Ta = 0.
/// * BCs: no flux on all sides (the front is planar: the solution does not depend on y).
/// * Parameters: Table-1 k, a with ε = μ1 = 0 (r frozen at 0, f ≡ 0); D = I; Δt = 0.01,
///   semi-implicit, mixed mass, CG 1e-7. Speed = 40 / (t_act(70) − t_act(30)), V* = 0.5, after
///   the front has travelled 25 units, far beyond its width √(D/k)·(a few) ≈ 1.
/// * Tolerance: 1 %, the accuracy the default resolution is chosen for. The measured error (≈ −0.5 %) is dominated by the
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

/// Target pattern in D = diag(dxx, dyy) on the unstructured rectangle [0, lx] × [0, ly] (size
/// h) from the elliptic stimulus that is the image of the disc of radius `rho0` about the centre
/// under the stretch X ↦ (x/√dxx, y/√dyy); probes at the images of the stretched radii `rho` on
/// the two axes through the centre. Returns (CV_x, CV_y, nodes).
fn target_pattern_speeds(
    [lx, ly]: [f64; 2],
    h: f64,
    [dxx, dyy]: [f64; 2],
    aligned: bool,
    rho0: f64,
    rho: [f64; 2],
) -> Result<(f64, f64, usize)> {
    let stretch = if aligned {
        diffusion_aligned_stretch(dxx, dyy)
    } else {
        [1.0, 1.0]
    };
    let mut mesh = unstructured_rectangle(lx / stretch[0], ly / stretch[1], h)?;
    mesh.stretch(stretch);
    let d = TensorField::constant(
        &mesh,
        QuadratureRule::triangle(1),
        Matrix2::new(dxx, 0.0, 0.0, dyy),
    );
    let (sx, sy) = (dxx.sqrt(), dyy.sqrt());
    let (cx, cy) = (0.5 * lx, 0.5 * ly);
    let probes = [
        [cx + rho[0] * sx, cy],
        [cx + rho[1] * sx, cy],
        [cx, cy + rho[0] * sy],
        [cx, cy + rho[1] * sy],
    ];
    let ellipse = |p: [f64; 2]| ((p[0] - cx) / sx).hypot((p[1] - cy) / sy) <= rho0;
    let params = default_params(AlievPanfilov::default());
    let t = activation_times(&mesh, &d, params, ellipse, &probes, 400.0)?;
    let speed = |a: usize, b: usize| {
        conduction_velocity(["a", "b"], [probes[a], probes[b]], [Some(t[a]), Some(t[b])])
            .velocity
            .ok_or_else(|| anyhow!("no positive delay between probes {a} and {b}: {t:?}"))
    };
    Ok((speed(0, 1)?, speed(2, 3)?, mesh.n_nodes()))
}

/// # Conduction-velocity ratio of an anisotropic medium: CV_x / CV_y = √(Dxx / Dyy)
///
/// * Reference: the scaling argument behind the eikonal description of cardiac propagation
///   (Keener & Sneyd, *Mathematical Physiology*, §6.2 and the eikonal-curvature relation of
///   Keener, J. Math. Biol. 29 (1991)): with constant D = diag(Dxx, Dyy) the stretch
///   x' = x/√Dxx, y' = y/√Dyy maps the monodomain equation onto the isotropic one with D = 1, so
///   a speed c' in the stretched frame is √Dxx·c' along x and √Dyy·c' along y.
/// * Goal: the 2D anisotropic operator (per-quadrature-point tensor) reproduces the ratio within
///   2 % for D = diag(2, 0.5) (ratio 2) and D = diag(1.5, 1) (ratio √1.5 ≈ 1.2247).
/// * Mesh: unstructured rectangle, centre C; probes on the two axes through C:
///   ```text
///   +--------------------------------------------+
///   |                     o y2                   |
///   |                     o y1                   |
///   |                  (##C##)    o x1     o x2  |   (##C##) = stimulus ellipse about C
///   |                                            |
///   +--------------------------------------------+
///   ```
///   diag(2, 0.5): [0, 102] × [0, 56], h = 0.5 (≈ 41 000 nodes); diag(1.5, 1): [0, 90] × [0, 74],
///   h = 1 (the default, ≈ 12 000 nodes). Probes at the images of the stretched radii ρ = 15 and
///   32: x_i = C_x + ρ_i√Dxx, y_i = C_y + ρ_i√Dyy (for diag(2, 0.5): 21.2 and 45.3 along x, 10.6
///   and 22.6 along y); the outer probes are ≥ 5 from the walls.
/// * ICs: V = 1 inside the ellipse ((x − C_x)²/Dxx + (y − C_y)²/Dyy ≤ 3², the image of a disc of
///   radius 3), V = 0 elsewhere. r = 0: the resting state of the kinetics, so the medium is fully
///   excitable from t = 0 and the front speed is stationary; with the paper's r = 0.4 the tissue
///   starts partly refractory (the −rV current lowers the excitability, and r relaxes only on
///   the time scale 1/(ε + μ1 r/μ2) ≈ 6), so the speed would drift during the measurement.
/// * BCs: no flux; the probes are activated long before the front reaches the walls near them.
/// * Parameters: full Table-1 kinetics (AlievPanfilov::default()), Δt = 0.01, semi-implicit,
///   mixed mass, CG 1e-7; CV_x and CV_y from the probe pairs on each axis.
/// * Why the stimulus and the probes are scaled: in the stretched frame the stimulus is a disc
///   and both probe pairs sit at the same radii, so the continuous problem is radially symmetric
///   there and the activation times of the x and y pairs are *equal*: the curvature slow-down of
///   the expanding front (eikonal c(κ) = c0 − Dκ, here ≈ 2.8 % at ρ = 15…32, as measured)
///   cancels in the ratio exactly rather than only partly. With an unscaled set-up
///   (disc of radius 3, probes at 20 and 45 on both axes, [0, 120]², h = 1) the curvature bias
///   was −1.4 % of the ratio (measured ratio error −4.2 %, against −2.9 % with scaled probes on
///   the same mesh).
/// * Tolerance: 2 %. The discretisation error of a speed depends on h/√D per direction and on the
///   anisotropy across the front, so the two directions have different relative errors which do
///   not cancel in the ratio. For diag(2, 0.5) this error is large at the default h = 1: the
///   front along y (slow, h/√Dyy = 1.41) sees a tangential diffusion 4× its normal one, and the
///   consistent mass's overshoot grows with it (planar strip [0, 42.4] × [0, 8], front across
///   Dyy = 0.5 with Dxx = 2 along it, h = 1, Δt = 0.01: lumped −1.3 %, consistent +8.5 %,
///   mixed +3.2 %; whereas for isotropic D = 1 the lumped and consistent errors, −2.6 % and
///   +3.3 % as Δt → 0, cancel in the mixed mass), so the mixed mass no longer cancels it.
///   Measured ratio errors for diag(2, 0.5): −3.2 % (h = 1; printed, not asserted), −1.0 %
///   (h = 0.5, asserted); on the slightly different rectangle [0, 100.5] × [0, 55.3] they were
///   −3.6 % (h = 1), −2.2 % (h = 0.75), −0.9 % (h = 0.5). diag(1.5, 1) at h = 1: −0.1 %.
///   The cure is the mesh, not the tolerance: a mesh *aligned with D* (isotropic in the
///   stretched frame: `mesh.align_to_diffusion`, elements stretched (Dxx/Dyy)^¼ = √2 along x and
///   1/√2 along y, the same node count) restores the isotropic case's cancellation. Measured at
///   h = 1 for diag(2, 0.5): −0.17 % (asserted, 10,611 nodes), against −3.2 % on the isotropic
///   mesh of the same size; at h = 0.5, −0.03 %.
#[test]
fn cv_ratio_follows_sqrt_of_diffusion_ratio() -> Result<()> {
    let rho = [15.0, 32.0];
    /// D, domain, h, mesh aligned with D, asserted.
    struct Case([f64; 2], [f64; 2], f64, bool, bool);
    let cases = [
        Case([2.0, 0.5], [102.0, 56.0], 0.5, false, true),
        Case([1.5, 1.0], [90.0, 74.0], 1.0, false, true),
        // Documents the default resolution's error for anisotropy 4 (see the header).
        Case([2.0, 0.5], [102.0, 56.0], 1.0, false, false),
        // The same at h = 1 on the mesh aligned with D.
        Case([2.0, 0.5], [102.0, 56.0], 1.0, true, true),
    ];
    for Case(d, size, h, aligned, asserted) in cases {
        let want = (d[0] / d[1]).sqrt();
        let (cvx, cvy, nodes) = target_pattern_speeds(size, h, d, aligned, 3.0, rho)?;
        let planar = |dii: f64| 1.6 * dii.sqrt();
        let err = cvx / cvy / want - 1.0;
        println!(
            "D = diag({}, {}), h = {h}{}, {nodes} nodes: CV_x = {cvx:.4} ({:+.2} % vs planar 1.6·√Dxx), \
             CV_y = {cvy:.4} ({:+.2} %), CV_x/CV_y = {:.4} vs √(Dxx/Dyy) = {want:.4}: {:+.2} %{}",
            d[0],
            d[1],
            if aligned { " (aligned mesh)" } else { "" },
            100.0 * (cvx / planar(d[0]) - 1.0),
            100.0 * (cvy / planar(d[1]) - 1.0),
            cvx / cvy,
            100.0 * err,
            if asserted { "" } else { " (not asserted)" }
        );
        if asserted {
            assert!(
                err.abs() < 0.02,
                "D = diag({}, {}), h = {h}: CV ratio {:.4} differs from {want:.4} by {:+.2} % (tolerance 2 %)",
                d[0],
                d[1],
                cvx / cvy,
                100.0 * err
            );
        }
    }
    Ok(())
}

/// # Explicit scheme: the stability bound is enforced and the scheme agrees below it
///
/// * Reference: forward Euler on M_L dV/dt = −K V + M_L I_ion is stable for
///   Δt ≤ 2/λ_max(M_L⁻¹K + ∂I_ion/∂V); the stepper bounds λ_max by Gershgorin's row sums plus the
///   kinetics' largest rate (src/solvers/monodomain.rs) and must refuse a larger Δt.
/// * Goal: (i) Δt = 1.01 × stable_dt gives StepError::Unstable from MonodomainStepper::new,
///   naming that bound; the semi-implicit scheme accepts the same Δt (its diffusion is
///   unconditionally stable). (ii) Δt = 0.5 × stable_dt runs and gives the planar front speed of
///   the semi-implicit scheme at the same Δt within 2 %.
/// * Mesh: the strip of `planar_front_speed_of_the_fast_subsystem_matches_mckean`,
///   [0, 80] × [0, 3], unstructured h = 1.
/// * ICs: V = 1 for x ≤ 5, r = Ta = 0. BCs: no flux.
/// * Parameters: fast subsystem (ε = μ1 = 0), D = I; speed between (30, 1.5) and (70, 1.5).
///   The explicit scheme uses the lumped mass M_L by construction, so it is compared with the
///   semi-implicit scheme with the lumped mass: same space discretisation, the two differ only
///   in the time treatment of the diffusion.
/// * Tolerance: 2 %, as required. The difference is O(Δt) and measured 0.08 % at Δt ≈ 0.015;
///   the gap to the semi-implicit *mixed*-mass speed (≈ 2.8 %) is the lumped-mass error at
///   h = 1, not a time-scheme effect, and is printed for reference.
#[test]
fn explicit_scheme_refuses_unstable_dt_and_matches_semi_implicit_below_it() -> Result<()> {
    let kin = fast_subsystem();
    let mesh = unstructured_rectangle(80.0, 3.0, 1.0)?;
    let d = isotropic(&mesh, 1.0);
    let with = |dt: f64, scheme: TimeScheme, mass: MassKind| MonodomainParams {
        dt,
        scheme,
        mass,
        ..default_params(kin)
    };

    let stable = MonodomainStepper::new(
        &mesh,
        &d,
        with(1e-4, TimeScheme::Explicit, MassKind::Lumped),
    )?
    .stable_dt();
    println!("explicit scheme on the strip, h = 1: stable_dt = {stable:.5}");
    assert!(stable.is_finite() && stable > 0.0, "stable_dt = {stable}");
    let semi = MonodomainStepper::new(
        &mesh,
        &d,
        with(1.01 * stable, TimeScheme::SemiImplicit, MassKind::Mixed),
    )?;
    assert!(
        semi.stable_dt().is_infinite(),
        "semi-implicit diffusion is unconditionally stable"
    );

    match MonodomainStepper::new(
        &mesh,
        &d,
        with(1.01 * stable, TimeScheme::Explicit, MassKind::Lumped),
    ) {
        Err(StepError::Unstable { dt, bound, what }) => {
            println!("  dt = {dt:.5} refused: bound {bound:.5} of the {what}");
            assert_eq!(dt, 1.01 * stable);
            assert!(
                (bound / stable - 1.0).abs() < 1e-12,
                "bound {bound} vs stable_dt {stable}"
            );
            assert!(what.contains("explicit scheme"), "{what}");
        }
        Err(e) => panic!("dt above stable_dt: expected StepError::Unstable, got {e}"),
        Ok(_) => panic!(
            "dt = 1.01 × stable_dt = {} was accepted by the explicit scheme",
            1.01 * stable
        ),
    }

    let dt = 0.5 * stable;
    let speed =
        |scheme, mass| strip_speed(80.0, 3.0, 1.0, with(dt, scheme, mass), 30.0, 70.0).map(|r| r.0);
    let explicit = speed(TimeScheme::Explicit, MassKind::Lumped)?;
    let semi_lumped = speed(TimeScheme::SemiImplicit, MassKind::Lumped)?;
    let semi_mixed = speed(TimeScheme::SemiImplicit, MassKind::Mixed)?;
    let diff = explicit / semi_lumped - 1.0;
    println!(
        "  dt = {dt:.5}: explicit c = {explicit:.5}, semi-implicit lumped c = {semi_lumped:.5} \
         (explicit differs by {:+.3} %), semi-implicit mixed c = {semi_mixed:.5} ({:+.3} %)",
        100.0 * diff,
        100.0 * (explicit / semi_mixed - 1.0)
    );
    assert!(
        diff.abs() < 0.02,
        "explicit speed {explicit:.5} vs semi-implicit {semi_lumped:.5}: {:+.3} % (tolerance 2 %)",
        100.0 * diff
    );
    Ok(())
}

/// # A NaN in the state is reported with its node
///
/// * Reference: the contract of MonodomainStepper::step (StepError::NonFinite names the
///   variable, node and value; STYLE: an error value, never a silent NaN).
/// * Goal: a NaN put into V at one node before a step makes that step fail with
///   StepError::NonFinite { variable: "V", node, value: NaN } naming that node, wherever the node
///   lies in the parallel chunks of the reaction update (first node, inside, last).
/// * Mesh: unstructured [0, 100] × [0, 30], h = 1 (5 751 nodes, three 2048-node chunks).
/// * ICs: the resting state V = r = Ta = 0 except the NaN. BCs: no flux.
/// * Parameters: the default resolution with the full Table-1 kinetics.
/// * Tolerance: none; the error must name exactly the node.
#[test]
fn nan_in_the_state_is_reported_with_the_node() -> Result<()> {
    let mesh = unstructured_rectangle(100.0, 30.0, 1.0)?;
    let n = mesh.n_nodes();
    assert!(
        n > 2048,
        "the mesh should span several chunks, has {n} nodes"
    );
    let d = isotropic(&mesh, 1.0);
    let mut stepper = MonodomainStepper::new(&mesh, &d, default_params(AlievPanfilov::default()))?;
    let stim = vec![0.0; n];
    for bad in [0, 2049, n / 2 + 7, n - 1] {
        let mut state = EpState::uniform(n, 0.0, &[0.0], 0.0);
        state.v[bad] = f64::NAN;
        let err = match stepper.step(&mut state, &stim) {
            Err(e) => e,
            Ok(()) => panic!("NaN at node {bad}: the step succeeded"),
        };
        let message = err.to_string();
        println!("NaN at node {bad}: {message}");
        match err {
            StepError::NonFinite {
                variable,
                node,
                value,
            } => {
                assert_eq!((variable, node), ("V", bad), "NaN put at node {bad}");
                assert!(value.is_nan(), "value {value}");
                assert!(message.contains(&format!("node {bad}")), "{message}");
            }
            other => panic!("NaN at node {bad}: expected StepError::NonFinite, got {other}"),
        }
    }
    Ok(())
}

/// Reference: docs/spirals.md, "Verification: a spiral about a fixed core" (the refinement
/// table there). Goal: in unstretched tissue with constant isotropic D (no mechanics, (D1, D2)
/// = (0, 0)) the S1–S2 spiral of scenarios/spiral-s1s2.toml rotates about a fixed core: the
/// isoline tip completes ≥ 7 rotations over t = 250–500 with a period in the band of the
/// refinement table, a core radius of about one element, a drift below 0.5 % of the planar
/// speed; the paper's max-|∇r| tip, averaged over the same window, sits on the same core
/// centre. Mesh: the bundled scenario at h = 2.5, Δt = 0.02 (CI cost; ~30 s). ICs/BCs:
/// the scenario's (rest, S1 from the left edge, S2 on the lower-left quadrant at t = 70;
/// no-flux). Tolerances: period 27–31 (h = 2.5 spans 28.4–29.3 over Δt = 0.04 … 0.001 and
/// core positions; h → 0 tends to ≈ 25.6); drift < 0.5 % (measured 0.06–0.26 % on every mesh
/// of the table); core radius 1.5–3 (2.0–2.1 at h = 2.5); centres within 0.4 h = 1.0
/// (measured 0.45–0.72 at h = 2.5, 0.11–0.21 for h ≤ 2: the max-|∇r| tip is an element
/// centroid).
#[test]
fn unstretched_spiral_circles_a_fixed_core() -> Result<()> {
    use mefsim::sim::observers::{CvSummary, TipsSummary};
    let summary = run_spiral_s1s2(&["time.dt=0.02".to_string()])?;
    let tips = summary
        .get::<TipsSummary>("tips")
        .cloned()
        .ok_or_else(|| anyhow!("no tips"))?;
    let cv = summary
        .get::<CvSummary>("conduction_velocity")
        .cloned()
        .unwrap_or_default();
    let iso = tips.isolines.ok_or_else(|| anyhow!("no isoline tips"))?;
    let gm = tips
        .gradient_max
        .ok_or_else(|| anyhow!("no max |grad r| tips"))?;
    let st = iso
        .reference
        .as_ref()
        .ok_or_else(|| anyhow!("no rotation statistics: {:?}", iso.reason))?;
    let drift = iso
        .drift_percent_of_planar_speed
        .ok_or_else(|| anyhow!("no planar speed"))?;
    let dc =
        (st.core_centre[0] - gm.mean_position[0]).hypot(st.core_centre[1] - gm.mean_position[1]);
    println!(
        "spiral h = 2.5, dt = 0.02: period {:.3}, rotations {}, core {:?} radius {:.3}, drift {drift:.3} % of {:?}; max |grad r| mean {:?} (distance {dc:.3}), trajectories {} / {}",
        st.period,
        st.rotations,
        st.core_centre,
        st.core_radius,
        cv.x,
        gm.mean_position,
        iso.trajectories,
        gm.trajectories
    );
    assert!((27.0..31.0).contains(&st.period), "period {}", st.period);
    assert!(st.rotations >= 7, "rotations {}", st.rotations);
    assert!(
        (1.5..3.0).contains(&st.core_radius),
        "core radius {}",
        st.core_radius
    );
    assert!(drift < 0.5, "drift {drift} %");
    assert!(
        dc < 1.0,
        "core centres {:?} vs {:?}",
        st.core_centre,
        gm.mean_position
    );
    Ok(())
}

/// Least-squares slope of log |c(Δt) − c_ref| against log Δt.
fn fitted_order(dts: &[f64], errors: &[f64]) -> f64 {
    let xs: Vec<f64> = dts.iter().map(|d| d.ln()).collect();
    let ys: Vec<f64> = errors.iter().map(|e| e.abs().ln()).collect();
    let n = xs.len() as f64;
    let (mx, my) = (xs.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    sxy / sxx
}

/// # SBDF2 and CNAB: second order in Δt on the planar front speed, the paper's scheme first order
///
/// * Reference: Ascher, Ruuth & Wetton, SIAM J. Numer. Anal. 32 (1995) 797: SBDF2 (BDF2 for the
///   implicit diffusion, the reaction extrapolated linearly) and CNAB (Crank–Nicolson with
///   Adams–Bashforth 2) are second order, CNAB with the smaller error constants (5/12 and
///   1/12 against 2/3 and 1/3); the paper's scheme (backward Euler with the reaction
///   explicit) is first order. The reference speed is
///   each scheme's own at Δt = 0.0025 on the same mesh (self-convergence in time: the space
///   discretisation is the same for every Δt, so the differences are the time error alone).
/// * Goal: the fitted order of the speed error over Δt = 0.08, 0.04, 0.02 is in [1.8, 2.3]
///   for SBDF2 and CNAB and in [0.8, 1.2] for the paper's scheme; SBDF2 at Δt = 0.04 is more
///   accurate than the paper's scheme at Δt = 0.01 (a quarter of the steps); CNAB's error is
///   below 0.6 of SBDF2's at every Δt.
/// * Mesh: the strip of `planar_front_speed_of_the_fast_subsystem_matches_mckean`.
/// * ICs: V = 1 for x ≤ 5, the resting state elsewhere. BCs: no flux.
/// * Parameters: the full Table-1 kinetics (r active), D = I, mixed mass, CG 1e-9 (so that
///   the solver's error, ≤ 1e-9 relative, stays far below the smallest time error measured,
///   about 1e-5); speed between x = 30 and 70.
/// * Tolerance: the order bands allow the deviation of a three-point fit from the asymptotic
///   rate at these Δt (measured: 2.01, 2.04 for CNAB, and 1.02); the accuracy comparison has
///   a margin of 1.7 (measured: 4.5e-3 for SBDF2 at Δt = 0.04, 7.8e-3 for the paper's scheme at
///   Δt = 0.01). CNAB / SBDF2 measured 0.51, 0.50, 0.50 (a 1D finite-difference cross-check
///   of the same kinetics gave 0.50 too); 0.6 leaves room for the fit's scatter and fails
///   for a scheme no better than SBDF2 (ratio 1).
#[test]
fn sbdf2_and_cnab_are_second_order_on_the_front_speed() -> Result<()> {
    let with = |dt: f64, scheme: TimeScheme| {
        let mut p = MonodomainParams {
            scheme,
            ..default_params(AlievPanfilov::default())
        };
        p.dt = dt;
        p.cg.rel_tol = 1e-9;
        p
    };
    let speed = |dt, scheme| strip_speed(80.0, 3.0, 1.0, with(dt, scheme), 30.0, 70.0);
    // CNAB's error against SBDF2's at every Δt: see the doc comment.
    const CNAB_TO_SBDF2: f64 = 0.6;
    let dts = [0.08, 0.04, 0.02];
    let mut errors_at = Vec::new();
    for scheme in [
        TimeScheme::Sbdf2,
        TimeScheme::SemiImplicit,
        TimeScheme::Cnab,
    ] {
        let reference = speed(0.0025, scheme)?.0;
        let errors: Vec<f64> = dts
            .iter()
            .map(|&dt| speed(dt, scheme).map(|c| c.0 - reference))
            .collect::<Result<_>>()?;
        let order = fitted_order(&dts, &errors);
        println!(
            "{scheme:?}: c(0.0025) = {reference:.6}, errors at dt = {dts:?}: {errors:?}, fitted order {order:.3}"
        );
        let band = if scheme == TimeScheme::SemiImplicit {
            0.8..=1.2
        } else {
            1.8..=2.3
        };
        assert!(band.contains(&order), "{scheme:?}: order {order:.3}");
        errors_at.push((reference, errors));
    }
    let sbdf2_at_004 = errors_at[0].1[1].abs();
    let paper_at_001 = (speed(0.01, TimeScheme::SemiImplicit)?.0 - errors_at[1].0).abs();
    println!("|error| of SBDF2 at dt = 0.04: {sbdf2_at_004:.3e}; of the paper's scheme at dt = 0.01: {paper_at_001:.3e}");
    assert!(
        sbdf2_at_004 < paper_at_001,
        "SBDF2 at 0.04 is not more accurate"
    );
    for ((dt, cnab), sbdf2) in dts.iter().zip(&errors_at[2].1).zip(&errors_at[0].1) {
        let ratio = (cnab / sbdf2).abs();
        println!("dt = {dt}: |error| CNAB / SBDF2 = {ratio:.3}");
        assert!(
            ratio < CNAB_TO_SBDF2,
            "dt = {dt}: CNAB / SBDF2 = {ratio:.3}"
        );
    }
    Ok(())
}

/// The time error at t = 10 of the manufactured solution of
/// [`sbdf2_and_cnab_are_second_order_on_a_manufactured_solution`] at step `dt` with `scheme`;
/// with `adaptive`, SBDF2 in the steps of
/// [`variable_step_sbdf2_is_second_order_on_a_manufactured_solution`] (CG, lumped mass).
fn manufactured_error_with(
    mesh: &Mesh,
    scheme: TimeScheme,
    dt: f64,
    adaptive: bool,
) -> Result<(f64, u64)> {
    let kinetics = fast_subsystem();
    let mut params = MonodomainParams {
        scheme,
        mass: MassKind::Lumped,
        solver: mefsim::solvers::LinearSolverKind::Cholesky,
        ..MonodomainParams {
            dt,
            ..default_params(kinetics)
        }
    };
    if adaptive {
        params.solver = mefsim::solvers::LinearSolverKind::Cg;
        params.cg.rel_tol = 1e-13;
        params.adaptive = Some(AdaptiveParams {
            tolerance: 1e3,
            max_multiplier: Some(2),
        });
    }
    let mut stepper = MonodomainStepper::new(mesh, &isotropic(mesh, 1.0), params)?;
    let (lx, ly) = (40.0, 20.0);
    let shape: Vec<f64> = mesh
        .points
        .iter()
        .map(|p| {
            (std::f64::consts::PI * p[0] / lx).cos() * (std::f64::consts::PI * p[1] / ly).cos()
        })
        .collect();
    let exact = |t: f64, out: &mut [f64]| {
        for (o, s) in out.iter_mut().zip(&shape) {
            *o = 0.85 + 0.1 * (0.2 * t).sin() * s;
        }
    };
    // M_L⁻¹ K applied to the nodal shape: the semi-discrete operator on V_e.
    let mut k_shape = vec![0.0; shape.len()];
    stepper
        .pattern()
        .mul_vec(stepper.stiffness(), &shape, &mut k_shape);
    for (k, m) in k_shape.iter_mut().zip(stepper.lumped_mass()) {
        *k /= m;
    }
    let n = mesh.n_nodes();
    let mut state = EpState::uniform(n, 0.0, &[0.0], 0.0);
    exact(0.0, &mut state.v);
    let (mut v_e, mut forcing) = (vec![0.0; n], vec![0.0; n]);
    let steps = (10.0 / dt).round() as u64;
    let mut step = 0;
    while step < steps {
        let t = step as f64 * dt;
        exact(t, &mut v_e);
        let (a, da) = (0.1 * (0.2 * t).sin(), 0.02 * (0.2 * t).cos());
        for i in 0..n {
            forcing[i] = da * shape[i] + a * k_shape[i] - kinetics.ionic_current(v_e[i], 0.0);
        }
        // The step after the coming one ends by the next multiple of 5 steps.
        let m = u64::from(stepper.coming_multiplier());
        let following = step + m;
        let following_limit = if following >= steps {
            following + 1
        } else {
            ((following / 5 + 1) * 5).min(steps)
        };
        let plan = StepPlan {
            start: step,
            following_limit,
        };
        stepper.step_planned(&mut state, &forcing, plan)?;
        step += m;
    }
    exact(steps as f64 * dt, &mut v_e);
    let error = state
        .v
        .iter()
        .zip(&v_e)
        .map(|(v, e)| (v - e).abs())
        .fold(0.0, f64::max);
    let long = stepper.step_control().map_or(0, |c| c.sizes().long_steps);
    Ok((error, long))
}

/// [`manufactured_error_with`] at fixed steps.
fn manufactured_error(mesh: &Mesh, scheme: TimeScheme, dt: f64) -> Result<f64> {
    Ok(manufactured_error_with(mesh, scheme, dt, false)?.0)
}

/// # SBDF2, CNAB and the paper's scheme on a manufactured solution: orders 2, 2 and 1
///
/// * Reference: the method of manufactured solutions (Roache, *Verification and Validation in
///   Computational Science and Engineering*, 1998, ch. 3) applied to the semi-discrete system
///   M_L V' = −K V + M_L (I_ion(V) + s): the source s = V_e' + M_L⁻¹K V_e − I_ion(V_e) at the
///   nodes makes the nodal values of V_e = 0.85 + 0.1 sin(0.2 t) cos(πx/40) cos(πy/20) its exact
///   solution, so the error measured is the time discretisation's alone (no space error).
///   V_e stays in [0.75, 0.95], where the cubic is stable (∂I_ion/∂V ≤ −1.1): about V = 0.5
///   (∂I_ion/∂V = 2) the errors would grow as e^{2t} and saturate.
///   The source enters as the stimulus current at t_n, as any stimulus does.
/// * Goal: the fitted order of max_i |V_i(10) − V_e,i(10)| over Δt = 0.05, 0.025, 0.0125, 0.00625
///   is in [1.85, 2.1] for SBDF2 and CNAB and [0.9, 1.1] for the paper's scheme.
/// * Mesh: unstructured [0, 40] × [0, 20], h = 2. No-flux boundaries (V_e satisfies them).
/// * Parameters: the fast subsystem (ε = μ1 = 0: r ≡ 0) with its cubic I_ion, the nonlinear
///   term; D = I; lumped mass and the direct solver (no iteration error).
/// * Tolerance: ±0.1 about the asymptotic orders, with the lower bound at 1.85: SBDF2's
///   measured error ratios per halving, 3.73, 3.81, 3.91 (fitted order 1.93), approach 4 from
///   below as the error of the first-order start decays (CNAB: 3.88, 3.94, 3.97, order 1.975);
///   the paper's scheme measured 1.00.
///   SBDF2's errors (5.6e-8 to 1.0e-9) lie three to four orders above the direct solver's
///   round-off.
#[test]
fn sbdf2_and_cnab_are_second_order_on_a_manufactured_solution() -> Result<()> {
    let mesh = unstructured_rectangle(40.0, 20.0, 2.0)?;
    let dts = [0.05, 0.025, 0.0125, 0.00625];
    for (scheme, band) in [
        (TimeScheme::Sbdf2, 1.85..=2.1),
        (TimeScheme::Cnab, 1.85..=2.1),
        (TimeScheme::SemiImplicit, 0.9..=1.1),
    ] {
        let errors: Vec<f64> = dts
            .iter()
            .map(|&dt| manufactured_error(&mesh, scheme, dt))
            .collect::<Result<_>>()?;
        let order = fitted_order(&dts, &errors);
        println!("{scheme:?}: max errors at dt = {dts:?}: {errors:?}, fitted order {order:.3}");
        assert!(band.contains(&order), "{scheme:?}: order {order:.3}");
    }
    Ok(())
}

/// # Variable-step SBDF2 on the manufactured solution: order 2
///
/// * Reference: Wang & Ruuth, J. Comput. Math. 26 (2008) 838: variable-step SBDF2 is second
///   order for step ratios bounded away from its zero-stability limit 1 + √2. The manufactured
///   solution of [`sbdf2_and_cnab_are_second_order_on_a_manufactured_solution`] isolates the
///   time error.
/// * Goal: with the steps of the adaptive controller forced into a pattern that changes
///   length every few steps (the following step ends by the next multiple of 5 Δt, the longest
///   is 2 Δt: after six steps of Δt, 2, 2, 2, 2, 1, 1 repeated, ratios 2 and ½), the same
///   pattern in units of Δt at every Δt, the fitted order over Δt = 0.05 … 0.003125 lies in
///   [1.85, 2.1], and long steps were taken (at least 40 % of the 10/(2Δt) steps of 2 Δt the
///   interval could hold; measured 78 of 100 at Δt = 0.05).
/// * Mesh, ICs, BCs, parameters: as the fixed-step test, with CG at 1e-13 (adaptive steps take
///   CG; its error stays far below the smallest time error, about 1e-9) and an estimate
///   tolerance of 1e3 (the pattern alone decides).
/// * Tolerance: the band of the fixed-step test. Measured: 1.51e-7 … 7.7e-10, error ratios
///   per halving 3.52, 3.73, 3.80, 3.91 (fitted order 1.905), approaching 4 from below as in
///   the fixed-step test (3.73, 3.81, 3.91); a first-order defect in the variable-step
///   coefficients would give ratios near 2.
#[test]
fn variable_step_sbdf2_is_second_order_on_a_manufactured_solution() -> Result<()> {
    let mesh = unstructured_rectangle(40.0, 20.0, 2.0)?;
    let dts = [0.05, 0.025, 0.0125, 0.00625, 0.003125];
    let mut errors = Vec::new();
    for &dt in &dts {
        let (error, long) = manufactured_error_with(&mesh, TimeScheme::Sbdf2, dt, true)?;
        println!("variable-step SBDF2, dt = {dt}: max error {error:.3e}, {long} steps of 2 dt");
        assert!(
            long as f64 > 0.4 * 10.0 / dt / 2.0,
            "{long} long steps at dt = {dt}"
        );
        errors.push(error);
    }
    let order = fitted_order(&dts, &errors);
    println!("variable-step SBDF2: fitted order {order:.3}");
    assert!(
        (1.85..=2.1).contains(&order),
        "order {order:.3}: {errors:?}"
    );
    Ok(())
}

/// `scenarios/spiral-s1s2.toml` at h = 2.5 without pictures or checkpoints, with `extra`
/// overrides (Δt, scheme), run into a temporary folder; its summary.
fn run_spiral_s1s2(extra: &[String]) -> Result<mefsim::sim::Summary> {
    use mefsim::io::config::Scenario;
    use mefsim::sim::scenario::{run, RunOptions};
    let dir = env!("CARGO_MANIFEST_DIR");
    let mut overrides: Vec<String> = [
        "mesh.h=2.5",
        "output.vtu_every=0",
        "output.png_every=0",
        "output.png_width=64",
        "checkpoint.every=0",
    ]
    .map(String::from)
    .to_vec();
    overrides.extend_from_slice(extra);
    let s = Scenario::load(
        std::path::Path::new(&format!("{dir}/scenarios/spiral-s1s2.toml")),
        &overrides,
    )?;
    let tmp = tempfile::tempdir()?;
    Ok(run(
        &s,
        &RunOptions {
            out_dir: tmp.path().to_path_buf(),
            ..RunOptions::default()
        },
    )?)
}

/// Goal: SBDF2's order on the spiral period. The verification spiral
/// (`scenarios/spiral-s1s2.toml`) at h = 2.5 circles a fixed core
/// (`unstretched_spiral_circles_a_fixed_core`), so its
/// period has no Doppler shift from a drift and converges in Δt alone. Measured (isoline
/// tips, t = 250–500, 8 rotations): 28.9083, 28.7665, 28.7230, 28.7164 for Δt = 0.1, 0.05,
/// 0.025, 0.0125; differences 0.1418, 0.0435, 0.0066, orders 1.70 and 2.72 (the last
/// difference is near the period's resolution by the tip sampling); the paper's first-order
/// scheme halves its differences (0.107, 0.051 to Δt = 0.001, docs/spirals.md). The test runs
/// the first three: the order from their two differences lies in [1.4, 2.6], a band that
/// excludes first order (ratio 2, order 1) and admits the tip-timing scatter of 0.003 in the
/// smaller difference. The core centre moves by less than 0.1 between the runs (measured
/// 0.07): the same rotor.
#[test]
fn sbdf2_is_second_order_on_the_spiral_period() -> Result<()> {
    assert_second_order_on_the_spiral_period("sbdf2", [0.1, 0.05, 0.025], 1.4..=2.6)
}

/// Goal: CNAB's order on the spiral period of
/// [`sbdf2_is_second_order_on_the_spiral_period`] (the same rotor). At Δt = 0.1, near
/// Adams–Bashforth 2's stability bound 1/8.2 = 0.122, the S1–S2 protocol induces another
/// rotor (core at (63.9, 130.9) against (54.9, 135.5), period 28.153), so the test runs
/// Δt = 1/16, 1/32, 1/64. Measured (isoline tips, t = 250–500): 28.7545, 28.7210, 28.7158;
/// differences 0.0335, 0.0052, order 2.70 (SBDF2's finer pair gave 2.72 too; at Δt = 0.05,
/// 0.025, 0.0125 CNAB gave 28.7397, 28.7180, 28.7156, whose last difference, 0.0024, is below
/// the tip timing's scatter). With that scatter of 0.003 in the smaller difference the order
/// can read from 2.0 to 3.9: the band [1.5, 4.0] asserts at least second order within that
/// resolution and excludes first order (1).
#[test]
fn cnab_is_second_order_on_the_spiral_period() -> Result<()> {
    assert_second_order_on_the_spiral_period("cnab", [0.0625, 0.03125, 0.015625], 1.5..=4.0)
}

/// The spiral period of `scenarios/spiral-s1s2.toml` at h = 2.5 with `scheme` at the steps
/// `dts` (each half the one before): the order from its two differences in `band`, the core
/// centre within 0.1 of the first run's.
fn assert_second_order_on_the_spiral_period(
    scheme: &str,
    dts: [f64; 3],
    band: std::ops::RangeInclusive<f64>,
) -> Result<()> {
    use mefsim::sim::observers::TipsSummary;
    let mut periods = Vec::new();
    let mut centres = Vec::new();
    for dt in dts {
        let summary =
            run_spiral_s1s2(&[format!("time.scheme=\"{scheme}\""), format!("time.dt={dt}")])?;
        let tips = summary
            .get::<TipsSummary>("tips")
            .cloned()
            .ok_or_else(|| anyhow!("no tips"))?;
        let iso = tips.isolines.ok_or_else(|| anyhow!("no isoline tips"))?;
        let st = iso
            .reference
            .ok_or_else(|| anyhow!("no rotation statistics at dt = {dt}"))?;
        println!(
            "{scheme} spiral h = 2.5, dt = {dt}: period {:.4}, rotations {}, core {:?}",
            st.period, st.rotations, st.core_centre
        );
        periods.push(st.period);
        centres.push(st.core_centre);
    }
    let (d1, d2) = (periods[0] - periods[1], periods[1] - periods[2]);
    let order = (d1 / d2).log2();
    println!("{scheme}: differences {d1:.4}, {d2:.4}: order {order:.2}");
    assert!(band.contains(&order), "order {order}: {periods:?}");
    for c in &centres[1..] {
        let moved = (c[0] - centres[0][0]).hypot(c[1] - centres[0][1]);
        assert!(moved < 0.1, "core moved by {moved}: {centres:?}");
    }
    Ok(())
}
