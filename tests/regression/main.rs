//! Scenario regression: every bundled scenario, and the variants that reach each branch of the
//! run loop (fixed-point coupling, mixed-primal mechanics, glyphs, the ellipticity policies, a
//! mechanics inversion, a NaN), run by the `mefsim` binary at a resolution CI affords, against
//! `tests/regression/reference/<case>.json`.
//!
//! Goal: any change of any output is seen. A reference records, for its command:
//! * the exit code and the `error:` line;
//! * the names of the checkpoints left in `checkpoints/` (their bytes are a private format);
//! * every other output file (VTU, PVD, PNG, GIF, CSV) by size and 64-bit FNV-1a hash;
//! * summary.json without its wall-clock fields, as text lines, and as values.
//!
//! Two tiers:
//! * **bitwise** (files and summary text identical) on the platform the references were
//!   recorded on, x86_64 Linux: the runs are deterministic for any thread count, so any
//!   difference there is a change of behaviour. Elsewhere another libm (exp, ln, sin) changes
//!   the last bits, so the differences are printed, not asserted.
//! * **values** everywhere: every number in summary.json within 1e-6 relative (plus 1e-9
//!   absolute for quantities that are zero up to rounding, such as Newton residuals of 1e-13
//!   and stresses of 1e-15): far above the 1e-12 effect of another libm over these short runs,
//!   far below any change of the discretisation (a changed CG tolerance moved activation times
//!   by 3.6e-6 relative).
//!
//! The references change only in a commit of their own that says why: regenerate with
//! `MEFSIM_BLESS=1 cargo test --release --test regression`.

#[path = "../common/mod.rs"]
mod common;

use common::{fnv1a64_hex, mefsim, scenario, snapshot, stderr, strip_wall_clock};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::path::Path;

/// Figures of every case: 160 pixels wide (cheap to draw, every element of the picture still
/// drawn).
const SMALL_PICTURES: &str = "output.png_width=160";

/// The bitwise tier applies on the platform of the references.
const BITWISE_PLATFORM: bool = cfg!(all(target_arch = "x86_64", target_os = "linux"));

/// A case: a bundled scenario, optionally with one text replacement (for what `--set` cannot
/// express, such as replacing a key by others), and `--set` overrides.
struct Case<'a> {
    file: &'a str,
    replace: Option<(&'a str, &'a str)>,
    overrides: &'a [&'a str],
}

/// `text` with this checkout's absolute path written `<repository>`: summary.json names a
/// mesh file by its resolved path, and the references hold on any checkout.
fn without_checkout_path(text: &str) -> String {
    text.replace(env!("CARGO_MANIFEST_DIR"), "<repository>")
}

/// What a case leaves behind, in the form of its reference.
fn observe(case: &Case) -> Value {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let sc = match case.replace {
        None => scenario(case.file),
        Some((from, to)) => {
            let text = std::fs::read_to_string(scenario(case.file)).unwrap();
            assert!(text.contains(from), "{}: no `{from}` to replace", case.file);
            let p = tmp.path().join(case.file);
            std::fs::write(&p, text.replace(from, to)).unwrap();
            p.to_string_lossy().into_owned()
        }
    };
    let (file, overrides) = (case.file, case.overrides);
    let mut args = vec!["run", sc.as_str(), "--out", out.to_str().unwrap(), "-q"];
    for o in overrides.iter().copied().chain([SMALL_PICTURES]) {
        args.extend(["--set", o]);
    }
    let o = mefsim(&args);
    let err = stderr(&o);
    let error_line = err
        .lines()
        .find(|l| l.starts_with("error:"))
        .map(str::to_owned);
    let mut files = BTreeMap::new();
    let mut summary_lines = Vec::new();
    for (rel, bytes) in snapshot(&out) {
        let name = rel.to_string_lossy().replace('\\', "/");
        if name == "summary.json" {
            let text = without_checkout_path(&String::from_utf8(bytes).unwrap());
            summary_lines = text.lines().map(str::to_owned).collect();
        } else {
            files.insert(
                name,
                format!("{} bytes, fnv1a64 {}", bytes.len(), fnv1a64_hex(&bytes)),
            );
        }
    }
    let mut summary: Value = std::fs::read_to_string(out.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&without_checkout_path(&t)).ok())
        .unwrap_or(Value::Null);
    strip_wall_clock(&mut summary);
    let mut checkpoints: Vec<String> = std::fs::read_dir(out.join("checkpoints"))
        .map(|rd| {
            rd.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    checkpoints.sort();
    json!({
        "scenario": file,
        "replace": case.replace.map(|(a, b)| [a, b]),
        "overrides": overrides,
        "exit_code": o.status.code(),
        "error_line": error_line,
        "checkpoints": checkpoints,
        "files": files,
        "summary_lines": summary_lines,
        "summary": summary,
    })
}

/// Numbers within 1e-6 relative + 1e-9 absolute, everything else equal; differences are
/// collected as `path: got …, reference …`.
fn compare_values(path: &str, got: &Value, want: &Value, diffs: &mut Vec<String>) {
    match (got, want) {
        (Value::Number(a), Value::Number(b)) => {
            let (a, b) = (a.as_f64().unwrap(), b.as_f64().unwrap());
            if (a - b).abs() > 1e-6 * b.abs() + 1e-9 {
                diffs.push(format!("{path}: got {a}, reference {b}"));
            }
        }
        (Value::Object(a), Value::Object(b)) => {
            let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
            for k in keys {
                let (x, y) = (
                    a.get(k).unwrap_or(&Value::Null),
                    b.get(k).unwrap_or(&Value::Null),
                );
                compare_values(&format!("{path}.{k}"), x, y, diffs);
            }
        }
        (Value::Array(a), Value::Array(b)) if a.len() == b.len() => {
            for (i, (x, y)) in a.iter().zip(b).enumerate() {
                compare_values(&format!("{path}[{i}]"), x, y, diffs);
            }
        }
        _ if got != want => diffs.push(format!("{path}: got {got}, reference {want}")),
        _ => {}
    }
}

/// The bitwise differences: files and summary lines that are not identical.
fn bitwise_differences(got: &Value, want: &Value) -> Vec<String> {
    let mut diffs = Vec::new();
    for key in ["exit_code", "error_line", "checkpoints"] {
        if got[key] != want[key] {
            diffs.push(format!("{key}: got {}, reference {}", got[key], want[key]));
        }
    }
    let (gf, wf) = (got["files"].as_object(), want["files"].as_object());
    let (gf, wf) = (
        gf.cloned().unwrap_or_default(),
        wf.cloned().unwrap_or_default(),
    );
    let names: std::collections::BTreeSet<&String> = gf.keys().chain(wf.keys()).collect();
    for n in names {
        if gf.get(n) != wf.get(n) {
            diffs.push(format!(
                "{n}: got {}, reference {}",
                gf.get(n).unwrap_or(&Value::Null),
                wf.get(n).unwrap_or(&Value::Null)
            ));
        }
    }
    let lines = |v: &Value| -> Vec<String> {
        v["summary_lines"]
            .as_array()
            .map(|a| {
                a.iter()
                    .map(|l| l.as_str().unwrap_or("").to_owned())
                    .collect()
            })
            .unwrap_or_default()
    };
    let (gl, wl) = (lines(got), lines(want));
    if gl != wl {
        let first = gl
            .iter()
            .zip(&wl)
            .position(|(a, b)| a != b)
            .unwrap_or(gl.len().min(wl.len()));
        diffs.push(format!(
            "summary.json line {}: got {:?}, reference {:?}",
            first + 1,
            gl.get(first),
            wl.get(first)
        ));
    }
    diffs
}

fn check(case: &str, file: &str, overrides: &[&str]) {
    check_case(
        case,
        &Case {
            file,
            replace: None,
            overrides,
        },
    );
}

fn check_case(name: &str, c: &Case) {
    let case = name;
    let got = observe(c);
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/regression/reference")
        .join(format!("{case}.json"));
    if std::env::var_os("MEFSIM_BLESS").is_some() {
        std::fs::write(&path, serde_json::to_string_pretty(&got).unwrap() + "\n").unwrap();
        println!("{case}: reference written");
        return;
    }
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (record it with MEFSIM_BLESS=1)", path.display()));
    let want: Value = serde_json::from_str(&text).unwrap();
    for key in ["scenario", "replace", "overrides"] {
        assert_eq!(
            got[key], want[key],
            "{case}: the reference is of another command"
        );
    }
    let mut value_diffs = Vec::new();
    for key in ["exit_code", "error_line", "checkpoints"] {
        compare_values(key, &got[key], &want[key], &mut value_diffs);
    }
    compare_values(
        "summary",
        &got["summary"],
        &want["summary"],
        &mut value_diffs,
    );
    let files = |v: &Value| -> Vec<String> {
        v["files"]
            .as_object()
            .map(|m| m.keys().cloned().collect())
            .unwrap_or_default()
    };
    if files(&got) != files(&want) {
        value_diffs.push(format!(
            "output files: got {:?}, reference {:?}",
            files(&got),
            files(&want)
        ));
    }
    assert!(
        value_diffs.is_empty(),
        "{case}: values differ:\n{}",
        value_diffs.join("\n")
    );
    let bitwise = bitwise_differences(&got, &want);
    if bitwise.is_empty() {
        println!(
            "{case}: {} files and summary.json bitwise identical",
            files(&got).len()
        );
    } else if BITWISE_PLATFORM {
        panic!("{case}: not bitwise identical:\n{}", bitwise.join("\n"));
    } else {
        println!(
            "{case}: values agree; bitwise differences (another platform):\n{}",
            bitwise.join("\n")
        );
    }
}

/// The quick-start target pattern (h = 2, Δt = 0.02, 28,779 nodes, 3,000 steps).
#[test]
fn target_pattern_rest() {
    check(
        "target-pattern-rest",
        "target-pattern-rest.toml",
        &[
            "mesh.h=2",
            "time.dt=0.02",
            "time.t_end=60",
            "output.vtu_every=20",
            "output.png_every=30",
        ],
    );
}

/// The quick-start target pattern with SBDF2 instead of the scenario's CNAB (the same mesh,
/// Δt and outputs as `target_pattern_rest`): the uncoupled fixed-step SBDF2.
#[test]
fn target_pattern_rest_sbdf2() {
    check(
        "target-pattern-rest-sbdf2",
        "target-pattern-rest.toml",
        &[
            "mesh.h=2",
            "time.dt=0.02",
            "time.t_end=60",
            "time.scheme=\"sbdf2\"",
            "output.vtu_every=20",
            "output.png_every=30",
        ],
    );
}

/// The quick-start target pattern with SBDF2's adaptive steps to t = 300 (h = 4,
/// Δt = 0.025): the fronts at Δt, the quiescent phase after t ≈ 230 in steps of 4 Δt.
#[test]
fn target_pattern_rest_adaptive() {
    check(
        "target-pattern-rest-adaptive",
        "target-pattern-rest.toml",
        &[
            "mesh.h=4",
            "time.t_end=300",
            "time.scheme=\"sbdf2\"",
            "time.dt=0.025",
            "time.adaptive=true",
            "output.vtu_every=50",
            "output.png_every=150",
        ],
    );
}

/// The S1–S2 spiral, tips from t = 100, checkpoints every 50 (h = 2.5, Δt = 0.02).
#[test]
fn spiral_s1s2() {
    check(
        "spiral-s1s2",
        "spiral-s1s2.toml",
        &[
            "mesh.h=2.5",
            "time.dt=0.02",
            "time.t_end=130",
            "tips.from=100",
            "output.vtu_every=40",
            "output.png_every=40",
        ],
    );
}

/// The cross-field spiral with its tips from t = 100.
#[test]
fn spiral_cross_field() {
    check(
        "spiral-cross-field",
        "spiral-cross-field.toml",
        &[
            "mesh.h=2.5",
            "time.dt=0.02",
            "time.t_end=130",
            "output.vtu_every=40",
            "output.png_every=40",
        ],
    );
}

/// The S1–S2 spiral with its maps: two beats at the nodes the spiral re-excites, their
/// diastolic intervals, the CV field of a rotating wave.
#[test]
fn spiral_s1s2_maps() {
    check(
        "spiral-s1s2-maps",
        "spiral-s1s2.toml",
        &[
            "mesh.h=2.5",
            "time.dt=0.02",
            "time.t_end=130",
            "output.vtu_every=0",
            "output.png_every=0",
            "maps.enabled=true",
        ],
    );
}

/// The stretched target pattern with its maps (positions at activation on the deforming body).
#[test]
fn target_pattern_stretched_maps() {
    check(
        "target-pattern-stretched-maps",
        "target-pattern-stretched.toml",
        &[
            "mesh.h=2.5",
            "time.dt=0.02",
            "time.t_end=60",
            "mechanics.mesh_h=12.5",
            "diffusion.d1=0.05",
            "output.vtu_every=0",
            "output.png_every=0",
            "maps.enabled=true",
        ],
    );
}

/// The 20 % uniaxial stretch (mechanics only, Taylor–Hood).
#[test]
fn uniaxial_stretch() {
    check("uniaxial-stretch", "uniaxial-stretch.toml", &["mesh.h=10"]);
}

/// The same with the mixed-primal formulation.
#[test]
fn uniaxial_stretch_mixed_primal() {
    check(
        "uniaxial-stretch-mixed-primal",
        "uniaxial-stretch.toml",
        &["mesh.h=25", "mechanics.formulation=\"mixed-primal\""],
    );
}

/// A time-stepped mechanics-only run: the pacing law on the right edge.
#[test]
fn mechanics_pacing_law() {
    check_case(
        "mechanics-pacing-law",
        &Case {
            file: "uniaxial-stretch.toml",
            replace: Some((
                "component = \"x\"\nvalue = 50.0",
                "component = \"x\"\nlaw = \"sin2-pulse\"\namplitude = 25.0\nperiod = 4.0\nstart = 1.0",
            )),
            overrides: &[
                "mesh.h=25",
                "time.dt=0.5",
                "time.t_end=3.0",
                "output.vtu_every=0.5",
                "output.png_every=1.0",
            ],
        },
    );
}

/// The target pattern on the stretched slab (staggered coupling every 5 time units).
#[test]
fn target_pattern_stretched() {
    check(
        "target-pattern-stretched",
        "target-pattern-stretched.toml",
        &[
            "mesh.h=2.5",
            "time.dt=0.02",
            "time.t_end=40",
            "mechanics.mesh_h=12.5",
            "diffusion.d1=0.05",
        ],
    );
}

/// The per-step fixed point on a 100 × 100 slab stretched 20 % with fibre active stress (σ
/// changes in time), for the cases below.
const FIXED_POINT_SLAB: [&str; 19] = [
    "mesh.size=[100.0, 100.0]",
    "mesh.h=2.5",
    "mechanics.mesh_h=10",
    "mechanics.boundary.1.value=20.0",
    "mechanics.pin.0.position=[0.0, 0.0]",
    "mechanics.active_stress=\"fibre\"",
    "stimulus.0.region.center=[50.0, 50.0]",
    "probe.0.position=[60.0, 50.0]",
    "probe.1.position=[85.0, 50.0]",
    "probe.2.position=[50.0, 62.0]",
    "probe.3.position=[50.0, 92.0]",
    "time.dt=0.05",
    "time.t_end=15.0",
    "diffusion.d1=0.02",
    "coupling.mode=\"fixed-point\"",
    "coupling.mechanics_every=0.05",
    "time.scheme=\"semi-implicit\"",
    "output.vtu_every=5",
    "output.png_every=5",
];

/// The paper's per-step fixed point, on a case where σ changes in time (fibre active stress).
#[test]
fn target_pattern_stretched_fixed_point() {
    check(
        "target-pattern-stretched-fixed-point",
        "target-pattern-stretched.toml",
        &FIXED_POINT_SLAB,
    );
}

/// Electromechanics with the mixed-primal mechanics (factorisation reuse across updates).
#[test]
fn target_pattern_stretched_mixed_primal() {
    check(
        "target-pattern-stretched-mixed-primal",
        "target-pattern-stretched.toml",
        &[
            "mesh.h=2.5",
            "time.dt=0.02",
            "time.t_end=30",
            "mechanics.mesh_h=25",
            "mechanics.formulation=\"mixed-primal\"",
            "diffusion.d1=0.05",
            "checkpoint.every=10",
        ],
    );
}

/// The spiral on the stretched slab with tips and tensor glyphs.
#[test]
fn spiral_stretched() {
    check(
        "spiral-stretched",
        "spiral-stretched.toml",
        &[
            "mesh.h=2.5",
            "time.dt=0.02",
            "time.t_end=140",
            "mechanics.mesh_h=12.5",
            "tips.from=100",
            "diffusion.d1=0.05",
            "output.glyphs=5",
            "output.vtu_every=40",
            "output.png_every=40",
        ],
    );
}

/// The spiral under mechanical pacing (the pacing starts at t = 80, tips from t = 100).
#[test]
fn spiral_pacing() {
    check(
        "spiral-pacing",
        "spiral-pacing.toml",
        &[
            "mesh.h=2.5",
            "time.dt=0.02",
            "time.t_end=140",
            "mechanics.mesh_h=12.5",
            "mechanics.boundary.1.start=80",
            "tips.from=100",
            "output.vtu_every=40",
            "output.png_every=40",
        ],
    );
}

/// Loss of ellipticity under pacing with (D1, D2) = (0.275, −0.275): the run stops (exit 7).
#[test]
fn spiral_pacing_ellipticity_stop() {
    check(
        "spiral-pacing-ellipticity-stop",
        "spiral-pacing.toml",
        &[
            "mesh.h=5",
            "time.dt=0.05",
            "time.t_end=80",
            "mechanics.mesh_h=25",
            "mechanics.boundary.1.start=20",
            "diffusion.d1=0.275",
            "diffusion.d2=-0.275",
            "checkpoint.every=10",
        ],
    );
}

/// The same with the propagation-fault policy: recorded, and the run ends.
#[test]
fn spiral_pacing_propagation_fault() {
    check(
        "spiral-pacing-propagation-fault",
        "spiral-pacing.toml",
        &[
            "mesh.h=5",
            "time.dt=0.05",
            "time.t_end=80",
            "mechanics.mesh_h=25",
            "mechanics.boundary.1.start=20",
            "diffusion.d1=0.275",
            "diffusion.d2=-0.275",
            "coupling.ellipticity=\"propagation-fault\"",
        ],
    );
}

/// The right edge pushed through the body: the mechanics inverts at t = 111 (exit 6), leaving
/// a checkpoint of the last converged state.
#[test]
fn spiral_pacing_inversion() {
    check(
        "spiral-pacing-inversion",
        "spiral-pacing.toml",
        &[
            "mesh.h=5",
            "mechanics.mesh_h=25",
            "time.dt=0.05",
            "time.t_end=150",
            "checkpoint.every=50",
            "mechanics.boundary.1.amplitude=-300",
        ],
    );
}

/// V = 1e150 overflows the kinetics in the first step (exit 3).
#[test]
fn target_pattern_nan() {
    check(
        "target-pattern-nan",
        "target-pattern-rest.toml",
        &[
            "mesh.h=3",
            "time.dt=0.05",
            "time.t_end=60",
            "stimulus.0.value=1e150",
        ],
    );
}

/// Fibres rotating from +60° to −60° across y (σ_l = 4, σ_t = 1): the fibre field, its VTU cell
/// vector and `png/fibres.png`.
#[test]
fn fibre_rotation() {
    check(
        "fibre-rotation",
        "fibre-rotation.toml",
        &[
            "mesh.h=2.5",
            "time.dt=0.02",
            "time.t_end=40",
            "output.vtu_every=20",
            "output.png_every=20",
        ],
    );
}

/// Stress-assisted diffusion on fibred tissue under the paper's stretch, both combinations.
#[test]
fn stretched_fibres() {
    for (case, combination) in [
        ("stretched-fibres", "\"multiplicative\""),
        ("stretched-fibres-additive", "\"additive\""),
    ] {
        let combination = format!("diffusion.combination={combination}");
        check(
            case,
            "stretched-fibres.toml",
            &[
                "mesh.h=2.5",
                "time.dt=0.02",
                "time.t_end=40",
                "mechanics.mesh_h=12.5",
                &combination,
            ],
        );
    }
}

/// The spiral anchored to a non-conducting scar of a Gmsh mesh (physical surface "scar").
#[test]
fn scar_reentry() {
    check(
        "scar-reentry",
        "scar-reentry.toml",
        &[
            "time.dt=0.02",
            "time.t_end=120",
            "tips.from=100",
            "output.vtu_every=40",
            "output.png_every=60",
        ],
    );
}

/// A planar wave past a stiff, passive, non-conducting scar in a fibred, fibre-reinforced
/// slab with fibre active stress (the mechanics covers the scar), and the same slab in the
/// mixed-primal formulation.
#[test]
fn scar_electromechanics() {
    for (case, formulation) in [
        ("scar-electromechanics", "taylor-hood"),
        ("scar-electromechanics-mixed-primal", "mixed-primal"),
    ] {
        let formulation = format!("mechanics.formulation={formulation}");
        check(
            case,
            "scar-electromechanics.toml",
            &[
                "mesh.h=2.0",
                "mechanics.mesh_h=5.0",
                "time.dt=0.02",
                "time.t_end=40",
                "coupling.mechanics_every=2.0",
                &formulation,
            ],
        );
    }
}

/// The stretch-activated current on the stretched slab (staggered) and with the per-step
/// fixed point under fibre active stress (the stretch changes in time).
#[test]
fn stretch_activated_current() {
    check(
        "target-pattern-stretched-sac",
        "target-pattern-stretched.toml",
        &[
            "mesh.h=2.5",
            "time.dt=0.02",
            "time.t_end=40",
            "mechanics.mesh_h=12.5",
            "diffusion.d1=0.05",
            "sac.g_s=0.1",
        ],
    );
    check(
        "target-pattern-stretched-sac-fixed-point",
        "target-pattern-stretched.toml",
        &[FIXED_POINT_SLAB.as_slice(), &["sac.g_s=0.1"]].concat(),
    );
}

/// The Fenton–Karma spiral through S2 (h = 1 mm, to t = 450 ms).
#[test]
fn spiral_fenton_karma() {
    check(
        "spiral-fenton-karma",
        "spiral-fenton-karma.toml",
        &[
            "mesh.h=1",
            "time.t_end=450",
            "output.vtu_every=150",
            "output.png_every=150",
            "tips.every=0",
        ],
    );
}
