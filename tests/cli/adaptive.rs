//! Adaptive steps as a user runs them: what the long steps change in a target pattern's
//! outputs, and the refusals of bad adaptive input.

use crate::common::{assert_refused, mefsim, scenario, stderr};

/// Goal: bad adaptive input is refused before anything is written, naming the key (exit 2):
/// the paper's scheme, a direct solver, a longest step that is no power-of-two multiple of Δt
/// or beyond the explicit reaction's stability bound, a Δt whose double is beyond it, a
/// tolerance ≤ 0.
#[test]
fn bad_adaptive_input_is_refused_with_the_key_and_exit_2() {
    let tmp = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(scenario("target-pattern-rest.toml")).unwrap();
    // The quick start with SBDF2 at Δt = 0.025, the adaptive scheme.
    let base = base.replace(
        "scheme = \"cnab\"\ndt = 0.02",
        "scheme = \"sbdf2\"\ndt = 0.025",
    );
    let time = |extra: &str| {
        base.replace(
            "t_end = 150.0",
            &format!("t_end = 150.0\nadaptive = true\n{extra}"),
        )
    };
    let cases: Vec<(String, &str)> = vec![
        (time("").replace("scheme = \"sbdf2\"\ndt = 0.025", "dt = 0.01"), "time.adaptive = true needs time.scheme = \"sbdf2\""),
        (time("").replace("scheme = \"sbdf2\"", "scheme = \"cnab\""), "time.adaptive = true needs time.scheme = \"sbdf2\""),
        (time("").replace("linear = \"cg\"", "linear = \"cholesky\""), "time.adaptive = true needs solver.linear = \"cg\""),
        (time("adaptive_max_dt = 0.075"), "time.adaptive_max_dt = 0.075 must be 0 (the stability bound) or 2, 4, 8, ... times time.dt = 0.025"),
        (time("adaptive_max_dt = 0.8"), "time.adaptive: adaptive steps (time.adaptive = true) need time.adaptive_max_dt = 0.8 at most the explicit reaction's stability bound 1.6260e-1"),
        (time("").replace("dt = 0.025", "dt = 0.1"), "time.adaptive: adaptive steps (time.adaptive = true) find no stable step of 2 dt = 0.2: the explicit reaction's bound is 1.6260e-1"),
        (time("adaptive_tolerance = 0.0"), "time.adaptive_tolerance"),
    ];
    for (k, (text, want)) in cases.into_iter().enumerate() {
        assert_refused(tmp.path(), &format!("case{k}"), &text, want);
    }
}

/// The summary of the quick-start target pattern at h = 4 on the paper's domain to t = 300
/// (the last node activates at t ≈ 120) with SBDF2 at Δt = 0.025, with `extra` overrides.
fn target_pattern(dir: &std::path::Path, name: &str, extra: &[&str]) -> serde_json::Value {
    let out = dir.join(name);
    let sc = scenario("target-pattern-rest.toml");
    let mut args = vec![
        "run",
        &sc,
        "--out",
        out.to_str().unwrap(),
        "-q",
        "--set",
        "mesh.h=4",
        "--set",
        "time.t_end=300",
        "--set",
        "output.png_every=0",
        "--set",
        "output.vtu_every=0",
        "--set",
        "time.scheme=\"sbdf2\"",
        "--set",
        "time.dt=0.025",
    ];
    for e in extra {
        args.extend(["--set", e]);
    }
    let o = mefsim(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    crate::common::read_summary(&out)
}

/// Goal: adaptive steps take the quiescent phase in long steps and change nothing a front
/// decides. The target pattern's fronts keep Δt (their estimate, about 1e-5, is above the
/// tolerance 1e-6), so the probes' activation times agree with the fixed-step run to
/// round-off (the variable-step coefficients are evaluated in another order); later the
/// steps reach the stability bound's 4 Δt (measured: 8,149 steps instead of 12,000, of which
/// 1,277 of 4 Δt and 20 of 2 Δt, from t ≈ 170 on). Tolerance of the activation times: 1e-9,
/// far below their discretisation error (about 1e-2 at this Δt).
#[test]
fn adaptive_steps_take_the_quiescent_phase_in_long_steps_and_keep_the_fronts() {
    let tmp = tempfile::tempdir().unwrap();
    let fixed = target_pattern(tmp.path(), "fixed", &[]);
    let adaptive = target_pattern(tmp.path(), "adaptive", &["time.adaptive=true"]);
    let a = &adaptive["time"]["adaptive"];
    println!("adaptive: {a}");
    assert!(fixed["time"]["adaptive"].is_null());
    assert_eq!(a["longest_dt"].as_f64(), Some(0.1), "{a}");
    let taken = a["steps_taken"].as_u64().unwrap();
    assert!(
        taken < 10000,
        "{a}: 12000 steps of dt without adaptive steps"
    );
    for probe in ["X0", "X1", "Y0", "Y1"] {
        let t = |s: &serde_json::Value| s["probes"][probe]["activation_time"].as_f64().unwrap();
        let (f, v) = (t(&fixed), t(&adaptive));
        assert!((f - v).abs() < 1e-9, "{probe}: {f} against {v}");
    }
}
