//! The ionic models as a user selects them: a Fenton–Karma run writes its state variables by
//! name, and bad `[electro]` input is refused with the key and exit 2.

use crate::common::{assert_refused, run_text, scenario, stderr};

/// The bundled Fenton–Karma spiral at a resolution a test affords.
fn fenton_karma(extra: &str) -> String {
    let base = std::fs::read_to_string(scenario("spiral-fenton-karma.toml")).unwrap();
    format!("{base}\n{extra}\n")
}

/// h = 1 mm (26,542 nodes) to t = 450 ms, through S2: the coarsest mesh on which the front
/// still propagates at D = 0.025 (at h = 2 it fails).
const SMALL: [&str; 10] = [
    "--set",
    "mesh.h=1",
    "--set",
    "time.t_end=450",
    "--set",
    "output.vtu_every=150",
    "--set",
    "output.png_every=150",
    "--set",
    "tips.every=0",
];

/// Goal: a run of another model writes V, its gates and Ta to the VTU and probes.csv by name,
/// and its S1 front reaches the far probe.
#[test]
fn a_fenton_karma_run_writes_its_variables_by_name() {
    let tmp = tempfile::tempdir().unwrap();
    let text = fenton_karma("");
    let (o, out) = run_text(tmp.path(), "fk", &text, &SMALL);
    assert!(o.status.success(), "{}", stderr(&o));
    let probes = std::fs::read_to_string(out.join("probes.csv")).unwrap();
    let header = probes.lines().next().unwrap();
    assert!(
        header.starts_with("t,P0_V,P0_v,P0_w,P0_Ta,P1_V"),
        "{header}"
    );
    let vtu = std::fs::read_dir(out.join("vtu"))
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|x| x == "vtu"))
        .unwrap();
    let xml = std::fs::read_to_string(vtu).unwrap();
    for name in ["\"V\"", "\"v\"", "\"w\"", "\"Ta\""] {
        assert!(xml.contains(&format!("Name={name}")), "{name} missing");
    }
    let pictures: Vec<String> = std::fs::read_dir(out.join("png"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        pictures.iter().any(|p| p.starts_with("v_gate_t")),
        "the fast gate's picture: {pictures:?}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let cv = summary["conduction_velocity"]["x"].as_f64();
    // MLR-I at D = 0.025 mm²/ms: 0.309 mm/ms resolved (docs/ionic-models.md, scaled by √D);
    // h = 1 mm gives 0.214 (measured), 31 % slow. The bounds admit that coarse-mesh error and
    // refuse a front that fails (none) or a wrong time unit or model (factors of 2 and more).
    assert!(
        cv.is_some_and(|c| c > 0.15 && c < 0.35),
        "{}",
        summary["conduction_velocity"]
    );
    assert_eq!(summary["ionic_model"]["model"], "fenton-karma");
    assert_eq!(summary["ionic_model"]["parameter_set"], "mlr-i");
}

/// A disc region with `[region.electro]` lines `body` (under `[region.electro.parameters]`
/// unless they name the tension or Aliev–Panfilov keys).
fn region(body: &str) -> String {
    let table = if body.starts_with("k_ta") {
        "[region.electro]"
    } else {
        "[region.electro.parameters]"
    };
    format!("[[region]]\nname = \"slow\"\ngeometry = {{ shape = \"disc\", center = [60.0, 60.0], radius = 10.0 }}\n{table}\n{body}\n")
}

/// Goal: a region replaces single parameters of the scenario's model: a region with a slower
/// fast inward current (τ_d doubled) is accepted and takes its own kinetics.
#[test]
fn a_region_takes_its_own_parameters_of_the_model() {
    let tmp = tempfile::tempdir().unwrap();
    let text = fenton_karma(&region("tau_d = 0.35"));
    let (o, out) = run_text(tmp.path(), "fk-region", &text, &SMALL);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let regions = summary["regions"].as_array().unwrap();
    assert_eq!(regions[1]["name"], "slow");
    assert!(
        regions[1]["nodes"].as_u64().unwrap() > 100,
        "{}",
        summary["regions"]
    );
}

/// Goal: every bad `[electro]` model input is refused before anything is written, naming the
/// key (docs/bad-input.md).
#[test]
fn bad_model_input_is_refused_with_the_key_and_exit_2() {
    let tmp = tempfile::tempdir().unwrap();
    let ap = std::fs::read_to_string(scenario("target-pattern-rest.toml")).unwrap();
    let fk = |from: &str, to: &str| fenton_karma("").replace(from, to);
    let cases: Vec<(String, &str)> = vec![
        (fk("model = \"fenton-karma\"", "model = \"hodgkin-huxley\""), "unknown value `hodgkin-huxley`, expected one of `aliev-panfilov`, `mitchell-schaeffer`, `fenton-karma`, `bueno-orovio`"),
        (fk("parameter_set = \"mlr-i\"", "parameter_set = \"gp\""), "electro.parameter_set = \"gp\" is not a published set of fenton-karma (known: br, mlr-i)"),
        (fenton_karma("[electro.parameters]\ntau_dd = 0.3"), "electro.parameters.tau_dd: fenton-karma has no parameter \"tau_dd\""),
        (fenton_karma("[electro.parameters]\ntau_d = -0.3"), "electro.parameters.tau_d = -0.3 is invalid: must be > 0"),
        (fk("ta_init = 0.0", "ta_init = 0.0\nk = 9.0"), "electro.k = 9 is a parameter of aliev-panfilov, but electro.model = \"fenton-karma\""),
        (fk("ta_init = 0.0", "ta_init = 0.0\nr_init = 0.1"), "electro.r_init = 0.1 is a parameter of aliev-panfilov"),
        (format!("{ap}\n[electro.parameters]\ntau_d = 0.3\n"), "electro.parameters.tau_d: aliev-panfilov takes its parameters as the keys electro.k"),
        (format!("{ap}\n[electro]\ngate_scheme = \"forward-euler\"\n"), "electro.gate_scheme has no effect: aliev-panfilov has no gates"),
        (format!("{ap}\n[electro]\nparameter_set = \"br\"\n"), "electro.parameter_set = \"br\" is not a published set of aliev-panfilov (known: paper)"),
        (
            fenton_karma("[[stimulus]]\nkind = \"initial\"\nvariable = \"r\"\nvalue = 0.5\nregion = { shape = \"disc\", center = [60.0, 60.0], radius = 5.0 }"),
            "stimulus 2: variable = \"r\" is not a state variable of electro.model = \"fenton-karma\" (its variables: V, v, w, Ta)",
        ),
        (
            fenton_karma("[[stimulus]]\nkind = \"initial\"\nvariable = \"w\"\nvalue = 1.5\nregion = { shape = \"disc\", center = [60.0, 60.0], radius = 5.0 }"),
            "stimulus 2: value 1.5 is invalid for w",
        ),
        (fk("dt = 0.05", "dt = 0.5"), "exceeds the stability bound"),
        (fk("dt = 0.05", "dt = 0.05\nscheme = \"sbdf2\""), "time.scheme = \"sbdf2\" extrapolates every state variable of fenton-karma explicitly and cannot take Rush-Larsen gates (first order): set electro.gate_scheme = \"forward-euler\""),
        (fk("dt = 0.05", "dt = 0.05\nscheme = \"cnab\""), "time.scheme = \"cnab\" extrapolates every state variable of fenton-karma explicitly and cannot take Rush-Larsen gates (first order): set electro.gate_scheme = \"forward-euler\""),
        (fenton_karma(&region("tau_d = -0.1")), "region 0 (`slow`): electro.parameters.tau_d = -0.1 is invalid: must be > 0"),
        (fenton_karma(&region("k_ta = 1.0\nk = 9.0")), "region 0 (`slow`): electro.k = 9 is a parameter of aliev-panfilov"),
    ];
    for (k, (text, want)) in cases.into_iter().enumerate() {
        assert_refused(tmp.path(), &format!("case{k}"), &text, want);
    }
}

/// APD90 of the Aliev–Panfilov cell of the quick-start scenario, by `mefsim cell` at `dt`
/// with `scheme`, from rest (V = r = 0) and 0.5 per unit during [1, 2) as
/// tests/data/ionic/reference.json's protocol; with the scheme cell.json reports.
fn aliev_panfilov_apd90(dir: &std::path::Path, scheme: &str, dt: f64) -> (f64, String) {
    let out = dir.join(format!("{scheme}-{dt}"));
    let sc = scenario("target-pattern-rest.toml");
    let (scheme_key, dt_key) = (format!("time.scheme=\"{scheme}\""), format!("time.dt={dt}"));
    let o = crate::common::mefsim(&[
        "cell",
        &sc,
        "--out",
        out.to_str().unwrap(),
        "--set",
        &scheme_key,
        "--set",
        &dt_key,
        "--set",
        "electro.r_init=0",
        "--amplitude",
        "0.5",
        "--start",
        "1",
        "--duration",
        "1",
        "--t-end",
        "100",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("cell.json")).unwrap()).unwrap();
    let apd90 = c["action_potential"]["apd90"].as_f64().unwrap();
    (apd90, c["scheme"].as_str().unwrap().to_string())
}

/// Goal: `mefsim cell` advances the cell with the scenario's time scheme, the tissue's node
/// update without diffusion. Against the stiff reference APD90 = 47.0753152916 (Radau at
/// rtol 1e-10, tests/data/ionic/reference.json), the error at Δt = 0.02, 0.01, 0.005 falls
/// with order 2 under SBDF2 and CNAB (Adams–Bashforth 2 for a cell) and order 1 under the
/// paper's scheme (forward Euler for a cell); measured 1.99/1.94, 2.02/1.94 and 1.00 (the
/// table of docs/ionic-models.md). The bands [1.6, 2.4] and [0.8, 1.2] leave room
/// for the crossing times' linear interpolation between samples and the stimulus edges, which
/// every scheme sees at step boundaries.
#[test]
fn cell_follows_the_time_scheme_with_its_order() {
    const REFERENCE_APD90: f64 = 47.07531529160993;
    let tmp = tempfile::tempdir().unwrap();
    for (scheme, band) in [
        ("sbdf2", 1.6..=2.4),
        ("cnab", 1.6..=2.4),
        ("semi-implicit", 0.8..=1.2),
    ] {
        let errors: Vec<f64> = [0.02, 0.01, 0.005]
            .iter()
            .map(|&dt| {
                let (apd90, reported) = aliev_panfilov_apd90(tmp.path(), scheme, dt);
                assert_eq!(reported, scheme);
                (apd90 - REFERENCE_APD90).abs()
            })
            .collect();
        for w in errors.windows(2) {
            let order = (w[0] / w[1]).log2();
            assert!(
                band.contains(&order),
                "{scheme}: errors {errors:?}, order {order}"
            );
        }
    }
}

/// Goal: `mefsim cell` gives a model's action potential as the 0D verification computes it:
/// Fenton–Karma MLR-I at Δt = 0.0025 from rest with 0.2 per ms during [1, 2) has APD90 within
/// 0.03 ms of the stiff reference (244.7837 ms, tests/data/ionic/reference.json; measured
/// 244.7868, the first-order error of the explicit step). A protocol that ends before its
/// stimulus is refused with the flag and exit 2.
#[test]
fn cell_gives_the_reference_action_potential() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("cell");
    let sc = scenario("spiral-fenton-karma.toml");
    let o = crate::common::mefsim(&[
        "cell",
        &sc,
        "--out",
        out.to_str().unwrap(),
        "--set",
        "time.dt=0.0025",
        "--amplitude",
        "0.2",
        "--t-end",
        "500",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("cell.json")).unwrap()).unwrap();
    let apd90 = c["action_potential"]["apd90"].as_f64().unwrap();
    assert!((apd90 - 244.7837).abs() < 0.03, "{apd90}");
    let csv = std::fs::read_to_string(out.join("cell.csv")).unwrap();
    assert!(csv.starts_with("t,V,v,w,Ta\n"));
    assert_eq!(csv.lines().count(), 200_002);
    let o = crate::common::mefsim(&["cell", &sc, "--out", out.to_str().unwrap(), "--t-end", "1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("--t-end: 1 is out of range"),
        "{}",
        stderr(&o)
    );
}
