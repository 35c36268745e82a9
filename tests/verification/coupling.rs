//! Verification of the stress-assisted coupling: conduction-velocity anisotropy
//! under the 20 % uniaxial stretch against the planar-front scaling CV ∝ √(eigenvalue of d).
//!
//! Set-up (both tests): `scenarios/target-pattern-stretched.toml` on a 150 × 150 slab (h = 1,
//! ≈ 41k EP nodes; mechanics h = 5), stretched by u_x = 30 on the right edge (λ = 1.2), left
//! edge u_x = 0, (0, 75) pinned; central disc stimulus of radius 5 at (75, 75); probes on the
//! centre lines at the same physical distances 18 and 48 from the centre in the stretched body:
//! reference (90, 75), (115, 75), (75, 96.6), (75, 132.6) (x stretched by 1.2, y compressed by
//! 1/1.2; equal distances make the target pattern's early transient bias both axes alike).
//! Δt = 0.02, t_end = 90.
//! The homogeneous Cauchy stress is σ = diag(s, 0), s = 2(c1 + c2)(λ² − λ⁻²) = 11.9289, so
//! d = D0 diag(q(s), 1) with q(s) = 1 + D1 s + D2 s², and planar fronts run at CV_x / CV_y =
//! √q(s) in the physical body.

use mefsim::analysis::ellipticity::predicted_cv_ratio;
use mefsim::io::config::Scenario;
use mefsim::sim::observers::CvSummary;
use mefsim::sim::scenario::{run, RunOptions};
use mefsim::sim::Summary;

/// The conduction velocities of a run's summary.
fn cv_of(summary: &Summary) -> CvSummary {
    summary
        .get::<CvSummary>("conduction_velocity")
        .cloned()
        .expect("conduction velocities measured")
}

/// Runs `scenarios/target-pattern-stretched.toml` with `overrides` in a temporary folder.
fn run_stretched(overrides: &[String]) -> Summary {
    run_scenario("target-pattern-stretched.toml", overrides)
}

/// Runs the bundled scenario `file` with `overrides` in a temporary folder.
fn run_scenario(file: &str, overrides: &[String]) -> Summary {
    let dir = env!("CARGO_MANIFEST_DIR");
    let s = Scenario::load(
        std::path::Path::new(&format!("{dir}/scenarios/{file}")),
        overrides,
    )
    .expect("scenario loads");
    let tmp = tempfile::tempdir().unwrap();
    run(
        &s,
        &RunOptions {
            out_dir: tmp.path().to_path_buf(),
            progress: Default::default(),
            ..RunOptions::default()
        },
    )
    .expect("run completes")
}

fn cv_ratio(d1: f64, d2: f64) -> (f64, serde_json::Value) {
    let o: Vec<String> = [
        "mesh.size=[150.0, 150.0]",
        "mechanics.boundary.1.value=30.0",
        "mechanics.pin.0.position=[0.0, 75.0]",
        "stimulus.0.region.center=[75.0, 75.0]",
        "probe.0.position=[90.0, 75.0]",
        "probe.1.position=[115.0, 75.0]",
        "probe.2.position=[75.0, 96.6]",
        "probe.3.position=[75.0, 132.6]",
        "time.dt=0.02",
        "time.t_end=90.0",
        "output.vtu_every=0",
        "output.png_every=0",
        "output.png_width=64",
        "output.probe_every=0",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([format!("diffusion.d1={d1}"), format!("diffusion.d2={d2}")])
    .collect();
    let summary = run_stretched(&o);
    let v = summary.to_value();
    let ratio = cv_of(&summary).ratio.expect("both CVs measured");
    (ratio, v)
}

/// (D1, D2) = (0, 0): only the pull-back D0 C⁻¹ acts; the physical wave stays circular.
/// Asserted: |CV_x / CV_y − 1| ≤ 2 % (the reference-configuration tensor is
/// diag(1/λ², λ²), anisotropy 2.07, which the h = 1 mesh resolves to about 1 %).
#[test]
fn pull_back_alone_keeps_the_wave_isotropic() {
    let (r, v) = cv_ratio(0.0, 0.0);
    println!("(0, 0): CV ratio {r:.4}; cv = {}", v["conduction_velocity"]);
    assert!((r - 1.0).abs() <= 0.02, "ratio {r}");
}

/// Planar-front conduction velocity along `axis` (0 = x, 1 = y) on a strip of the stretched
/// body of the bundled scenario `file`: 150 × 20 (x) or 20 × 150 (y), h = 0.5, mechanics
/// h = 2.5, stretched by 20 % along x (right edge u_x = 0.2·Lx, left u_x = 0, corner (0, 0)
/// pinned: the same homogeneous state as the slab), a half-plane stimulus at the near end
/// (reference coordinate ≤ 5), probes at reference coordinates 50 and 100 on the strip's centre
/// line; `extra` overrides. Returns the physical CV.
pub(crate) fn stretched_strip_cv(file: &str, axis: usize, extra: &[String]) -> f64 {
    let (size, right, stim, p0, p1, q0, q1) = if axis == 0 {
        (
            "[150.0, 20.0]",
            30.0,
            "{shape=\"half-plane\", point=[5.0, 0.0], normal=[1.0, 0.0]}",
            "[50.0, 10.0]",
            "[100.0, 10.0]",
            "[60.0, 5.0]",
            "[90.0, 5.0]",
        )
    } else {
        (
            "[20.0, 150.0]",
            4.0,
            "{shape=\"half-plane\", point=[0.0, 5.0], normal=[0.0, 1.0]}",
            "[5.0, 60.0]",
            "[5.0, 90.0]",
            "[10.0, 50.0]",
            "[10.0, 100.0]",
        )
    };
    let mut o: Vec<String> = vec![
        format!("mesh.size={size}"),
        "mesh.h=0.5".into(),
        "mechanics.mesh_h=2.5".into(),
        format!("mechanics.boundary.1.value={right}"),
        "mechanics.pin.0.position=[0.0, 0.0]".into(),
        format!("stimulus.0.region={stim}"),
        format!("probe.0.position={p0}"),
        format!("probe.1.position={p1}"),
        format!("probe.2.position={q0}"),
        format!("probe.3.position={q1}"),
        "time.t_end=90.0".into(),
        "time.dt=0.02".into(),
        "output.vtu_every=0".into(),
        "output.png_every=0".into(),
        "output.png_width=64".into(),
        "output.probe_every=0".into(),
    ];
    o.extend_from_slice(extra);
    let summary = run_scenario(file, &o);
    let cv = cv_of(&summary);
    if axis == 0 { cv.x } else { cv.y }.expect("front reached both probes")
}

/// [`stretched_strip_cv`] of target-pattern-stretched.toml with (D1, D2).
fn planar_cv(d1: f64, d2: f64, axis: usize) -> f64 {
    let law = [format!("diffusion.d1={d1}"), format!("diffusion.d2={d2}")];
    stretched_strip_cv("target-pattern-stretched.toml", axis, &law)
}

/// Planar-front scaling: for four admissible (D1, D2) and (0, 0), CV_x / CV_y from
/// planar fronts on strips of the stretched body against √q(s), s = σ11 = 11.9289. Asserted
/// within 3 %; the h = 0.5 fronts are resolved to well under 1 % in each
/// direction (the pulled-back tensor diag(q/λ², λ²) has entries 0.69 … 1.6).
#[test]
fn cv_ratio_follows_the_stress_assisted_eigenvalues() {
    let s = 2.0 * (6.0 + 2.0) * (1.44 - 1.0 / 1.44);
    for (d1, d2) in [
        (0.0, 0.0),
        (0.02, 0.0),
        (0.0, 0.005),
        (0.1, -0.005),
        (-0.01, 0.01),
    ] {
        let predicted = predicted_cv_ratio(d1, d2, [s, 0.0]).unwrap();
        let (cx, cy) = (planar_cv(d1, d2, 0), planar_cv(d1, d2, 1));
        let r = cx / cy;
        let err = r / predicted - 1.0;
        println!(
            "(D1, D2) = ({d1}, {d2}): planar CV_x {cx:.4}, CV_y {cy:.4}, ratio {r:.4}, predicted sqrt(q) {predicted:.4}, error {:+.2} %",
            100.0 * err
        );
        assert!(err.abs() <= 0.03, "({d1}, {d2}): {r} vs {predicted}");
    }
}

/// The 100 × 100 slab of the coupling-strategy tests: EP h = 2 (paper's scheme, Δt = 0.05,
/// t = 40), mechanics h = 10 pinned at the origin, D1 = 0.02, the stimulus at the centre, the
/// probes at distances 10 and 35 along x and 12 and 42 along y, no field output.
const SLAB: [&str; 17] = [
    "mesh.size=[100.0, 100.0]",
    "mesh.h=2",
    "mechanics.mesh_h=10",
    "mechanics.pin.0.position=[0.0, 0.0]",
    "stimulus.0.region.center=[50.0, 50.0]",
    "probe.0.position=[60.0, 50.0]",
    "probe.1.position=[85.0, 50.0]",
    "probe.2.position=[50.0, 62.0]",
    "probe.3.position=[50.0, 92.0]",
    "time.dt=0.05",
    "time.t_end=40.0",
    "time.scheme=\"semi-implicit\"",
    "diffusion.d1=0.02",
    "output.vtu_every=0",
    "output.png_every=0",
    "output.png_width=64",
    "output.probe_every=0",
];

/// Coupling strategies: the paper's per-step fixed point against the staggered
/// (multirate) mode, on a case where σ changes in time: fibre active stress along x (Tₐ up to
/// ≈ 9.6 in the excited tissue), D1 = 0.02, the 100 × 100 slab stretched 20 %, EP h = 2,
/// Δt = 0.05, mechanics h = 10. The fixed point converges in 2 iterations per step (the tension
/// update is explicit, so the second iteration only confirms D). Asserted: staggered updates
/// every step agree with the fixed point to 0.2 % in the CV ratio (a one-step lag), and the
/// staggered error is first order in the update interval (halving the interval from 1.0 to 0.5
/// divides it by 1.5–2.5).
#[test]
fn staggered_coupling_converges_to_the_fixed_point_at_first_order() {
    let ratio = |mode: &str, every: f64| -> (f64, serde_json::Value) {
        let o: Vec<String> = SLAB
            .iter()
            .chain(&[
                "mechanics.boundary.1.value=20.0",
                "mechanics.active_stress=\"fibre\"",
            ])
            .map(|s| s.to_string())
            .chain([
                format!("coupling.mode=\"{mode}\""),
                format!("coupling.mechanics_every={every}"),
            ])
            .collect();
        let summary = run_stretched(&o);
        let v = summary.to_value();
        (cv_of(&summary).ratio.expect("measured"), v)
    };
    let (fp, v) = ratio("fixed-point", 0.05);
    let c = &v["coupling"];
    println!(
        "fixed point: ratio {fp:.4}, iterations {} (max {} per step), largest final increment {}",
        c["fixed_point_iterations"],
        c["fixed_point_max_iterations"],
        c["fixed_point_max_final_increment"]
    );
    assert_eq!(c["fixed_point_max_iterations"], 2);
    let mut errs = Vec::new();
    for every in [0.05, 0.5, 1.0] {
        let (r, _) = ratio("staggered", every);
        let e = r / fp - 1.0;
        println!(
            "staggered every {every}: ratio {r:.4}, relative to fixed point {:+.3} %",
            100.0 * e
        );
        errs.push(e.abs());
    }
    assert!(errs[0] < 0.002, "{errs:?}");
    let order = errs[2] / errs[1];
    assert!(
        (1.5..=2.5).contains(&order),
        "error ratio {order} ({errs:?})"
    );
}

/// The midpoint extrapolation of D between staggered updates, D^k + ½(D^k − D^{k−1}), is
/// second order in the update interval where D is smooth in time; the last update's D is first
/// order. Case: the 100 × 100 slab of the test above, EP h = 2, Δt = 0.05, mechanics h = 10,
/// D1 = 0.02, t = 40, with the right edge pulled by the sin² pulse u_x = 20 sin²(πt/40)
/// instead of the constant stretch, so that σ, and D, follow the load smoothly (the paper's
/// isotropic Tₐ leaves σ unchanged in the incompressible body). Reference: the extrapolation
/// with an update every step (its error, C·0.05² with the C = 5.8e-4 measured at interval 1,
/// is 1.4e-6).
///
/// Measured, relative error of the CV ratio at intervals 0.5, 1, 2: extrapolated 1.51e-4,
/// 5.76e-4, 2.02e-3 (ratios 3.80 and 3.50: second order, the second ratio lowered by the
/// next term at 20 updates per pulse); last update's 1.41e-3, 2.99e-3, 6.66e-3 (ratios 2.13,
/// 2.22). Asserted: the extrapolated ratios in [3.0, 4.6] (4 is second order; 2 would be
/// first order), the last update's in [1.6, 2.6], and the extrapolation at interval 1 at
/// least 4× more accurate than the last update's (measured 5.2×), with no limited point.
#[test]
fn extrapolated_staggering_is_second_order_in_the_update_interval() {
    let text = pulsed_slab();
    let (reference, _) = pulsed_cv_ratio(&text, "extrapolated", 0.05);
    let mut errors = std::collections::BTreeMap::new();
    for between in ["extrapolated", "last"] {
        let mut e = Vec::new();
        for every in [0.5, 1.0, 2.0] {
            let (r, v) = pulsed_cv_ratio(&text, between, every);
            let limited = &v["coupling"]["extrapolation_limited_points"];
            println!(
                "{between} every {every}: ratio {r:.8}, error {:+.3e}, limited points {limited}",
                r / reference - 1.0
            );
            if between == "extrapolated" {
                assert_eq!(limited, 0, "no point limited under a smooth load");
            } else {
                assert!(limited.is_null(), "reported only with the extrapolation");
            }
            e.push((r / reference - 1.0).abs());
        }
        errors.insert(between, e);
    }
    let (extrapolated, last) = (&errors["extrapolated"], &errors["last"]);
    for k in 0..2 {
        let order = extrapolated[k + 1] / extrapolated[k];
        assert!(
            (3.0..=4.6).contains(&order),
            "extrapolated ratio {order} ({extrapolated:?})"
        );
        let order = last[k + 1] / last[k];
        assert!(
            (1.6..=2.6).contains(&order),
            "last-update ratio {order} ({last:?})"
        );
    }
    assert!(
        last[1] >= 4.0 * extrapolated[1],
        "interval 1: {} against {}",
        extrapolated[1],
        last[1]
    );
}

/// `scenarios/target-pattern-stretched.toml` with the right edge pulled by the sin² pulse
/// u_x = 20 sin²(πt/40) instead of the constant stretch.
fn pulsed_slab() -> String {
    let dir = env!("CARGO_MANIFEST_DIR");
    let file = format!("{dir}/scenarios/target-pattern-stretched.toml");
    let text = std::fs::read_to_string(&file).unwrap();
    let constant = "component = \"x\"\nvalue = 50.0\n";
    assert!(text.contains(constant), "the scenario's stretch");
    let pulse =
        "component = \"x\"\nlaw = \"sin2-pulse\"\namplitude = 20.0\nperiod = 40.0\nstart = 0.0\n";
    text.replace(constant, pulse)
}

/// The CV ratio and summary of the [`SLAB`] run of `text` (on a mesh not aligned to the
/// diffusion: the tensor changes in time) with updates every `every` and the tensor
/// `between` them.
fn pulsed_cv_ratio(text: &str, between: &str, every: f64) -> (f64, serde_json::Value) {
    let o: Vec<String> = SLAB
        .iter()
        .chain(&["mesh.align_to_diffusion=false"])
        .map(|s| s.to_string())
        .chain([
            format!("coupling.mechanics_every={every}"),
            format!("coupling.diffusion_between_updates=\"{between}\""),
        ])
        .collect();
    let s = Scenario::parse(text, "target-pattern-stretched.toml", &o).expect("parses");
    let tmp = tempfile::tempdir().unwrap();
    let summary = run(
        &s,
        &RunOptions {
            out_dir: tmp.path().to_path_buf(),
            ..RunOptions::default()
        },
    )
    .expect("run completes");
    (cv_of(&summary).ratio.expect("measured"), summary.to_value())
}
