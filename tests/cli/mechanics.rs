//! End-to-end tests of `mefsim run` / `mefsim check` for mechanics scenarios.
//!
//! Goal: the bundled `uniaxial-stretch.toml` runs and writes VTU/PVD with the displacement and
//! stress fields, the σ₁₁ PNG and `summary.json` with `probes.<name>.cauchy_stress` and
//! `deformed`; bad mechanics input is refused with the key (and line) and exit code 2; a load
//! that cannot be reached stops with a distinct exit code, names the element or the residual
//! history, and leaves the outputs of the converged increments valid. Runs use a coarse mesh
//! (`--set mesh.h=12.5`: the solution is homogeneous, so any mesh reproduces it exactly).

use crate::common::{assert_refused, mefsim, run_text, stderr, write};
use serde_json::{json, Value};
use std::path::Path;

fn scenario() -> String {
    format!(
        "{}/scenarios/uniaxial-stretch.toml",
        env!("CARGO_MANIFEST_DIR")
    )
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// The quick-start mechanics scenario on a coarse mesh: every output, and the homogeneous
/// stretch σ₁₁ = 2(c₁+c₂)(1.2² − 1.2⁻²) = 11.92889 at every probe (to 1e-8: Newton tolerance),
/// deformed X0 = (150·1.2, 125) since the pin sits on the centre line.
/// Both formulations (`mechanics.formulation`): the homogeneous state is in both discrete
/// spaces, so each reproduces it to solver tolerance on any mesh.
#[test]
fn uniaxial_stretch_writes_outputs_and_probe_stresses() {
    for (formulation, name) in [
        ("taylor-hood", "taylor-hood P2/P1"),
        ("mixed-primal", "mixed-primal RT0/BDM1/P0"),
    ] {
        uniaxial_stretch_with(formulation, name);
    }
}

fn uniaxial_stretch_with(formulation: &str, name: &str) {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("us");
    let sc = scenario();
    let f = format!("mechanics.formulation={formulation}");
    let o = mefsim(&[
        "run",
        &sc,
        "--out",
        out.to_str().unwrap(),
        "--set",
        "mesh.h=12.5",
        "--set",
        "mechanics.load_steps=2",
        "--set",
        &f,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "state.pvd",
        "vtu/state_000000.vtu",
        "vtu/state_000002.vtu",
        "png/sigma11_load1.000.png",
        "summary.json",
    ] {
        assert!(out.join(f).exists(), "missing {f}");
    }
    let vtu = std::fs::read_to_string(out.join("vtu/state_000002.vtu")).unwrap_or_else(|_| {
        String::from_utf8_lossy(&std::fs::read(out.join("vtu/state_000002.vtu")).unwrap())
            .into_owned()
    });
    for name in [
        "displacement",
        "cauchy_stress",
        "pk2_stress",
        "pressure",
        "J",
    ] {
        assert!(
            vtu.contains(&format!("Name=\"{name}\"")),
            "VTU lacks {name}"
        );
    }
    let s = summary(&out);
    assert_eq!(s["status"], "completed");
    assert_eq!(s["dofs"]["formulation"], name);
    assert_eq!(s["increments"].as_array().unwrap().len(), 2);
    let exact = 2.0 * (6.0 + 2.0) * (1.44 - 1.0 / 1.44);
    for name in ["X0", "X1", "Y0", "Y1"] {
        let c = &s["probes"][name]["cauchy_stress"];
        let c: Vec<f64> = c
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert!(
            (c[0] - exact).abs() < 1e-8 * exact,
            "{formulation} {name}: {c:?}"
        );
        assert!(
            c[1].abs() < 1e-8 && c[2].abs() < 1e-8,
            "{formulation} {name}: {c:?}"
        );
    }
    let d = &s["probes"]["X0"]["deformed"];
    assert!((d[0].as_f64().unwrap() - 180.0).abs() < 1e-8);
    assert!((d[1].as_f64().unwrap() - 125.0).abs() < 1e-8);
    let d = &s["probes"]["Y1"]["deformed"];
    assert!((d[1].as_f64().unwrap() - (125.0 + 75.0 / 1.2)).abs() < 1e-8);
}

/// The quick-start scenario with the fibre reinforcement (a_f = 3, b_f = 1.5): with the
/// constant fibre along the stretch σ₁₁ = 2(c₁+c₂)(λ² − λ⁻²) + 2ψ₁(λ²)λ², ψ₁ = a_f(λ² − 1)
/// e^{b_f(λ² − 1)²} (Holzapfel–Gasser–Ogden), at every probe; with a `[fibres]` field across
/// it (90°) the fibre is compressed (I₄f = λ⁻²) and carries nothing. The VTU then has the
/// `fibre` cell field. Both formulations contain the homogeneous state: 1e-8 relative
/// (Newton tolerance).
#[test]
fn fibre_reinforced_uniaxial_stretch_along_and_across() {
    let tmp = tempfile::tempdir().unwrap();
    let (lambda, a_f, b_f) = (1.2f64, 3.0, 1.5);
    let i4 = lambda * lambda;
    let mooney_rivlin = 2.0 * (6.0 + 2.0) * (i4 - 1.0 / i4);
    let fibre = 2.0 * a_f * (i4 - 1.0) * (b_f * (i4 - 1.0f64).powi(2)).exp() * i4;
    let sc = scenario();
    for formulation in ["taylor-hood", "mixed-primal"] {
        for (case, extra, want) in [
            ("along", vec![], mooney_rivlin + fibre),
            (
                "across",
                vec!["fibres.source=\"constant\"", "fibres.angle=90"],
                mooney_rivlin,
            ),
        ] {
            let out = tmp.path().join(format!("{formulation}-{case}"));
            let f = format!("mechanics.formulation={formulation}");
            let mut args = vec![
                "run",
                &sc,
                "--out",
                out.to_str().unwrap(),
                "-q",
                "--set",
                "mesh.h=12.5",
                "--set",
                "mechanics.load_steps=2",
                "--set",
                "mechanics.a_f=3.0",
                "--set",
                "mechanics.b_f=1.5",
                "--set",
                &f,
            ];
            for e in &extra {
                args.extend(["--set", e]);
            }
            let o = mefsim(&args);
            assert!(o.status.success(), "{}", stderr(&o));
            let s = summary(&out);
            for name in ["X0", "X1", "Y0", "Y1"] {
                let c = s["probes"][name]["cauchy_stress"][0].as_f64().unwrap();
                assert!(
                    (c - want).abs() < 1e-8 * want,
                    "{formulation} {case} {name}: σ11 {c} vs {want}"
                );
            }
            let vtu = std::fs::read(out.join("vtu/state_000002.vtu")).unwrap();
            assert!(String::from_utf8_lossy(&vtu).contains("Name=\"fibre\""));
        }
    }
}

/// Goal: bad mechanics input is refused with exit code 2, the key or entry named, nothing
/// solved: out-of-range material and solver keys, boundary entries that do not fit their type,
/// law or mesh (a generated side named on a Gmsh mesh), rigid motions left free, and an
/// undetermined pressure (every side clamped).
#[test]
fn bad_mechanics_input_is_refused_with_exit_2() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario();
    let square = format!("{}/tests/data/square_v22.msh", env!("CARGO_MANIFEST_DIR"));
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec!["mechanics.bulk_modulus=0".into()],
            "mechanics.bulk_modulus = 0 must be > 0 (stress units)",
        ),
        (
            vec!["mechanics.load_steps=0".into()],
            "mechanics.load_steps = 0 must lie in 1..=100000",
        ),
        (
            vec![format!("mesh.file=\"{square}\"")],
            "`side` names a side of the generated rectangle; with mesh.file use the Gmsh physical curve",
        ),
        (
            vec!["mechanics.c1=-6".into()],
            "mechanics.c1 = -6 must be > 0",
        ),
        (vec!["mechanics.c3=1".into()], "did you mean `c1`"),
        (
            vec!["mechanics.pin=[]".into()],
            "rigid-body translation in y",
        ),
        (
            vec!["mechanics.boundary.1.type=\"clamped\"".into()],
            "`component` applies only to type = \"displacement\"",
        ),
        (
            vec!["mechanics.boundary.1.law=\"sin2-pulse\"".into()],
            "`value` applies only to law = \"ramp\"",
        ),
        (
            vec!["mechanics.pin.0.position=[0.0, 300.0]".into()],
            "required vertex (0, 300) lies outside [0, 250] x [0, 250]",
        ),
        (
            vec!["mechanics.active_stress=\"fiber\"".into()],
            "unknown value",
        ),
        (
            vec!["mechanics.interior_penalty=0".into()],
            "mechanics.interior_penalty = 0 must be > 0",
        ),
        (
            vec!["mechanics.formulation=\"mixed\"".into()],
            "unknown value",
        ),
        (
            vec![
                "mechanics.formulation=\"mixed-primal\"".into(),
                "mechanics.pin=[]".into(),
            ],
            "rigid-body translation in y",
        ),
    ];
    for (sets, expect) in cases {
        let mut args = vec!["check".to_string(), sc.clone()];
        for s in &sets {
            args.push("--set".into());
            args.push(s.clone());
        }
        args.push("--set".into());
        args.push("mesh.h=25".into());
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = mefsim(&a);
        assert_eq!(o.status.code(), Some(2), "{sets:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(expect), "{sets:?}: {}", stderr(&o));
    }
    // Keys in the file are reported with their line.
    let text = std::fs::read_to_string(&sc).unwrap().replace(
        "side = \"right\"\ntype = \"displacement\"",
        "side = \"right\"\ntype = \"roller\"",
    );
    let p = write(tmp.path(), "bad.toml", &text);
    let o = mefsim(&["check", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let line = text
        .lines()
        .enumerate()
        .filter(|(_, l)| l.trim() == "[[mechanics.boundary]]")
        .nth(1)
        .unwrap()
        .0
        + 1;
    assert!(
        stderr(&o).contains(&format!(":{line}")),
        "line {line} not named: {}",
        stderr(&o)
    );
    // All sides clamped: the pressure is undetermined.
    let mut all = std::fs::read_to_string(&sc).unwrap();
    for side in ["top", "bottom"] {
        all.push_str(&format!(
            "\n[[mechanics.boundary]]\nside = \"{side}\"\ntype = \"clamped\"\n"
        ));
    }
    let all = all
        .replace(
            "type = \"displacement\"\ncomponent = \"x\"\nvalue = 0.0",
            "type = \"clamped\"",
        )
        .replace(
            "component = \"x\"\nvalue = 50.0",
            "component = \"both\"\nvalue = 0.0",
        );
    let p = write(tmp.path(), "all.toml", &all);
    let o = mefsim(&["check", p.to_str().unwrap(), "--set", "mesh.h=25"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("pressure is then undetermined"),
        "{}",
        stderr(&o)
    );
}

/// Goal: bodies and meshes the mechanics cannot take are refused with exit 2 and the reason:
/// a body confined by rollers and normal displacements (both formulations), a coarser
/// mechanics mesh over a Gmsh mesh, and a single displacement component on a slanted side
/// with the mixed-primal formulation (Taylor–Hood takes it).
#[test]
fn bad_mechanics_bodies_and_meshes_are_refused_with_exit_2() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario();
    let square = format!("{}/tests/data/square_v22.msh", env!("CARGO_MANIFEST_DIR"));
    // Confined by rollers: u_x on the left and right edges, rollers on the top and bottom; a
    // constant pressure then does no work either (both formulations).
    let confined = std::fs::read_to_string(&sc).unwrap()
        + "\n[[mechanics.boundary]]\nside = \"top\"\ntype = \"roller\"\n\
           \n[[mechanics.boundary]]\nside = \"bottom\"\ntype = \"roller\"\n";
    let p = write(tmp.path(), "confined.toml", &confined);
    for formulation in ["taylor-hood", "mixed-primal"] {
        let f = format!("mechanics.formulation=\"{formulation}\"");
        let o = mefsim(&[
            "check",
            p.to_str().unwrap(),
            "--set",
            "mesh.h=25",
            "--set",
            &f,
        ]);
        assert_eq!(o.status.code(), Some(2), "{formulation}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("confined by rollers and prescribed normal displacements): with exact incompressibility the pressure is then undetermined"),
            "{formulation}: {}",
            stderr(&o)
        );
    }
    // A coarser mechanics mesh cannot be built over a Gmsh mesh.
    let coupled = format!(
        "[scenario]\nmodel = \"electromechanics\"\n[mesh]\nfile = \"{square}\"\n\
         [mechanics]\nmesh_h = 5.0\n[[mechanics.boundary]]\ntag = 4\ntype = \"clamped\"\n"
    );
    assert_refused(
        tmp.path(),
        "mesh_h",
        &coupled,
        "mechanics.mesh_h builds a coarser rectangle mesh; with mesh.file the mechanics uses the file's mesh: remove mechanics.mesh_h",
    );
    // A trapezoid whose right side (tag 2) runs from (4, 0) to (3, 2): u_x alone there is
    // neither a normal nor a tangential displacement, which the BDM1 dofs of mixed-primal need.
    write(
        tmp.path(),
        "trapezoid.msh",
        "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n4\n1 0 0 0\n2 4 0 0\n3 3 2 0\n4 0 2 0\n\
         $EndNodes\n$Elements\n6\n1 1 2 1 1 1 2\n2 1 2 2 2 2 3\n3 1 2 3 3 3 4\n4 1 2 4 4 4 1\n\
         5 2 2 10 1 1 2 3\n6 2 2 10 1 1 3 4\n$EndElements\n",
    );
    let slanted = |formulation: &str| {
        format!(
            "[scenario]\nmodel = \"mechanics\"\n[mesh]\nfile = \"trapezoid.msh\"\n\
             [mechanics]\nformulation = \"{formulation}\"\n\
             [[mechanics.boundary]]\ntag = 4\ntype = \"clamped\"\n\
             [[mechanics.boundary]]\ntag = 2\ntype = \"displacement\"\ncomponent = \"x\"\nvalue = 0.1\n"
        )
    };
    assert_refused(
        tmp.path(),
        "slanted",
        &slanted("mixed-primal"),
        "tag 2: mechanics.formulation = \"mixed-primal\" prescribes a normal or a tangential displacement per edge, but a single component is given on a side that is neither normal nor tangential to it",
    );
    let p = write(tmp.path(), "slanted-th.toml", &slanted("taylor-hood"));
    let o = mefsim(&["check", p.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// Pulling the right edge back past the left one (u_x = −300 on a 250-wide slab) cannot be
/// reached: the run stops with exit 6 (inversion) or 5 (Newton), the message names the element
/// or the residual history, summary.json says failed, and the PVD of the converged increments
/// stays readable.
#[test]
fn unreachable_load_stops_with_distinct_exit_and_valid_outputs() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("inv");
    let sc = scenario();
    let o = mefsim(&[
        "run",
        &sc,
        "--out",
        out.to_str().unwrap(),
        "--set",
        "mesh.h=25",
        "--set",
        "mechanics.boundary.1.value=-300.0",
        "--set",
        "mechanics.load_steps=4",
        "--set",
        "mechanics.max_step_cuts=3",
    ]);
    let code = o.status.code();
    let e = stderr(&o);
    assert!(code == Some(6) || code == Some(5), "exit {code:?}: {e}");
    assert!(
        e.contains("element") || e.contains("residual history"),
        "{e}"
    );
    let s = summary(&out);
    assert_eq!(s["status"], "failed");
    let pvd = std::fs::read_to_string(out.join("state.pvd")).unwrap();
    assert!(pvd.trim_end().ends_with("</VTKFile>"));
    for line in pvd.lines().filter(|l| l.contains("file=")) {
        let f = line
            .split("file=\"")
            .nth(1)
            .unwrap()
            .split('"')
            .next()
            .unwrap();
        assert!(out.join(f).exists(), "PVD names missing {f}");
    }
}

/// Goal: a coupled mechanics update that fails after its step cuts is reported at the time
/// of the update and of the update before it, not only at the failing sub-increment's time.
/// The pacing scenario, coarse (EP h = 5, mechanics h = 25), with the right edge pulled to
/// 400 from t = 0, at most 2 Newton iterations per solve and the default Newton tolerance
/// (10⁻¹², not the scenario's 10⁻⁶, which two iterations would meet): the first update
/// (t = 0 → 1) cannot converge and is cut down to a sub-increment inside (0, 1). Exit 5
/// (mechanics Newton), and stderr and summary.json carry "update at t = 1 (from t = 0)"
/// together with the Newton failure's own time. A fraction of a second: the run stops at its first update.
#[test]
fn a_failed_coupled_update_names_its_time_and_the_previous_one() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("update");
    let sc = crate::common::scenario("spiral-pacing.toml");
    let mut args = vec!["run", sc.as_str(), "--out", out.to_str().unwrap(), "-q"];
    for s in [
        "mesh.h=5",
        "mechanics.mesh_h=25",
        "mechanics.newton_max_iter=2",
        "mechanics.newton_abs_tol=1e-12",
        "mechanics.boundary.1.amplitude=400",
        "mechanics.boundary.1.start=0",
        "time.t_end=80",
        "output.vtu_every=0",
        "output.png_every=0",
        "checkpoint.every=0",
        "tips.from=0",
    ] {
        args.extend(["--set", s]);
    }
    let o = mefsim(&args);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(5), "{e}");
    let want = "the mechanics update at t = 1 (from t = 0) failed: mechanics Newton did not converge at t = 0.";
    assert!(e.contains(want), "{e}");
    let s = summary(&out);
    assert_eq!(s["status"], "failed");
    assert!(s["error"].as_str().unwrap().contains(want), "{s}");
}

/// Goal: a load ramp at t = 0 that fails names itself, its increments and the uniform initial
/// tension, and suggests what may help. The stretched target pattern, coarse (EP h = 10,
/// mechanics h = 25), with the right edge pushed to u_x = −300 (past the left edge) in its one
/// ramp increment: the solve fails after its step cuts, before the first time step, with one of
/// the mechanics' exit codes (4 linear solver, 5 Newton, 6 inversion: which depends on where
/// along the cut load it gives up; measured 5, Newton at load factor 0.8125).
#[test]
fn a_failed_load_ramp_names_its_steps_and_initial_tension() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("ramp");
    let sc = crate::common::scenario("target-pattern-stretched.toml");
    let mut args = vec!["run", sc.as_str(), "--out", out.to_str().unwrap(), "-q"];
    for s in [
        "mesh.h=10",
        "mechanics.mesh_h=25",
        "mechanics.boundary.1.value=-300",
    ] {
        args.extend(["--set", s]);
    }
    let o = mefsim(&args);
    let e = stderr(&o);
    assert!(matches!(o.status.code(), Some(4..=6)), "{e}");
    for want in [
        "the mechanics load ramp at t = 0 (mechanics.load_steps = 1, electro.ta_init = 0.2) failed: ",
        "; more mechanics.load_steps or a smaller load or electro.ta_init may help",
    ] {
        assert!(e.contains(want), "{e}");
    }
}

/// The paper's pacing law on the right edge (u_x = A sin²(π(t − t*)/T), t ≥ t*), time-stepped:
/// with A = 25, T = 4, t* = 1 and Δt = 0.5 up to t = 3, the right edge is at u_x = 25 at t = 3
/// (the pulse maximum), so σ₁₁ at the probes is the homogeneous value for λ = 1.1; one VTU per
/// time step, increments at t = 0.5 … 3, one PVD entry per time. Δt = 0.5 is also above the
/// electrophysiology's tension-ODE bound (0.2 was the old limit): it must not apply here.
#[test]
fn pacing_law_is_time_stepped() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("pace");
    let text = std::fs::read_to_string(scenario()).unwrap().replace(
        "component = \"x\"\nvalue = 50.0",
        "component = \"x\"\nlaw = \"sin2-pulse\"\namplitude = 25.0\nperiod = 4.0\nstart = 1.0",
    );
    assert!(text.contains("sin2-pulse"));
    let sc = write(tmp.path(), "pace.toml", &text);
    let o = mefsim(&[
        "run",
        sc.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--set",
        "mesh.h=25",
        "--set",
        "time.dt=0.5",
        "--set",
        "electro.epsilon0=2.0",
        "--set",
        "time.t_end=3.0",
        "--set",
        "output.vtu_every=0.5",
        "--set",
        "output.png_every=1.0",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    let incs = s["increments"].as_array().unwrap();
    // One load step at t = 0 (nothing ramped here), then 6 time steps.
    assert_eq!(incs.len(), 7, "{incs:?}");
    assert_eq!(incs.last().unwrap()["t"].as_f64().unwrap(), 3.0);
    let exact = 2.0 * (6.0 + 2.0) * (1.1f64.powi(2) - 1.1f64.powi(-2));
    let c = s["probes"]["X0"]["cauchy_stress"][0].as_f64().unwrap();
    assert!((c - exact).abs() < 1e-8 * exact, "{c} vs {exact}");
    assert!(out.join("vtu/state_000007.vtu").exists());
    assert!(out.join("png/sigma11_t00003.000.png").exists());
    let pvd = std::fs::read_to_string(out.join("state.pvd")).unwrap();
    // t = 0 (end of the ramp) and the 6 steps, one entry per time.
    assert_eq!(pvd.matches("<DataSet").count(), 7, "{pvd}");
    let mut times: Vec<&str> = pvd
        .lines()
        .filter_map(|l| l.split("timestep=\"").nth(1))
        .map(|r| r.split('"').next().unwrap())
        .collect();
    let n = times.len();
    times.dedup();
    assert_eq!(times.len(), n, "duplicate PVD times: {pvd}");
}

/// Electromechanics input: (D1, D2) that make d(σ) indefinite at the initial loaded state
/// (σ11 = 11.93: 1 − 0.5·11.93 + 0.01·11.93² < 0) are refused by `mefsim check` with exit 2,
/// the eigenvalues and the place; `mefsim ellipticity` gives the same verdict; a coupling
/// interval that is not a whole number of steps is refused.
#[test]
fn electromechanics_refuses_non_elliptic_parameters() {
    let sc = format!(
        "{}/scenarios/target-pattern-stretched.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let coarse = ["--set", "mesh.h=5", "--set", "mechanics.mesh_h=5"];
    let mut args = vec![
        "check",
        sc.as_str(),
        "--set",
        "diffusion.d1=-0.5",
        "--set",
        "diffusion.d2=0.01",
    ];
    args.extend(coarse);
    let o = mefsim(&args);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("loss of ellipticity at t = 0") && e.contains("eigenvalues"),
        "{e}"
    );
    let mut args = vec!["check", sc.as_str()];
    args.extend(coarse);
    let o = mefsim(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = mefsim(&["ellipticity", "--d1", "-0.5", "--d2", "0.01"]);
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).contains("NOT elliptic"));
    let o = mefsim(&["ellipticity", "--d1", "-0.01", "--d2", "0.01"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("= 1.5178"));
    let mut args = vec![
        "check",
        sc.as_str(),
        "--set",
        "coupling.mechanics_every=0.015",
    ];
    args.extend(coarse);
    let o = mefsim(&args);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("coupling.mechanics_every"),
        "{}",
        stderr(&o)
    );
}

/// `mefsim reproduce … --quick` writes each figure's PNG and CSV: fig2a's grid has the
/// analytic admissible count (1 + D1 + D2 > 0 on the 41 × 41 grid of [−1, 1]²: every point
/// with i + j > 19, i.e. 1681 − 210 − 11 = 1460), fig2b's stresses are the homogeneous
/// uniaxial ones, fig3's CSV has the three ratios (all measured) and the picture is a 3 × 2
/// panel; each figure writes its report FIGURE.md embedding the picture; in a batch job,
/// each of fig3's runs is named and logs its progress.
#[test]
fn reproduce_quick_writes_figures() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("figs");
    let o_str = out.to_str().unwrap();
    let o = mefsim(&["reproduce", "fig2a", "--out", o_str, "--quick"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("at 1460 of 1681 points"));
    let o = mefsim(&["reproduce", "fig2b", "--out", o_str, "--quick"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let st = std::fs::read_to_string(out.join("fig2b_stresses.csv")).unwrap();
    assert_eq!(st.lines().count(), 5, "{st}");
    for line in st.lines().skip(1) {
        let s11: f64 = line.split(',').nth(5).unwrap().parse().unwrap();
        assert!((s11 - 11.928888888888).abs() < 1e-6, "{line}");
    }
    let o = mefsim(&["reproduce", "fig3", "--out", o_str, "--quick"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // A batch job (stderr not a terminal) names each run and logs its progress to 100 %.
    let err = stderr(&o);
    assert_eq!(err.matches("mefsim: running ").count(), 3, "{err}");
    assert_eq!(err.matches("(100.0 %)").count(), 3, "{err}");
    let csv = std::fs::read_to_string(out.join("fig3.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "{csv}");
    assert!(!csv.contains("null"), "{csv}");
    for f in [
        "fig2a.png",
        "fig2a.csv",
        "fig2b.png",
        "fig2b.csv",
        "fig3.png",
    ] {
        assert!(out.join(f).exists(), "missing {f}");
    }
    // Each figure's report, side by side in the shared folder, embeds its picture and lists
    // the measured lines with paths relative to the folder.
    for fig in ["fig2a", "fig2b", "fig3"] {
        let report = std::fs::read_to_string(out.join(format!("{fig}.md"))).unwrap();
        assert!(report.contains(&format!("]({fig}.png)")), "{report}");
        assert!(report.contains(&format!("-> ./{fig}.png")), "{report}");
        assert!(!report.contains(o_str), "{report}");
    }
    let fig3 = std::fs::read_to_string(out.join("fig3.md")).unwrap();
    assert_eq!(fig3.matches("- fig3: (D1, D2) = ").count(), 3, "{fig3}");
    let o = mefsim(&["reproduce", "fig9", "--out", o_str]);
    assert_eq!(o.status.code(), Some(2));
}

/// `mefsim reproduce fig2c --quick` runs the bundled quick sweep (Figure 2c) into one folder:
/// sweep.csv has one row per point (non-elliptic points recorded as propagation faults with
/// the reason, never dropped) and fig2c.png exists. Then the sweep machinery on the copied
/// inputs: `--shard 1/2` reruns exactly the odd-indexed missing point, `--merge` counts what
/// is there, rerunning the reproduce command resumes the rest, and a folder whose inputs
/// differ from the bundled ones is refused.
#[test]
fn reproduce_fig2c_shards_merge_and_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sw");
    let o_str = out.to_str().unwrap();
    let out_of = |o: &std::process::Output| String::from_utf8_lossy(&o.stdout).to_string();
    let o = mefsim(&["reproduce", "fig2c", "--quick", "--out", o_str]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        out_of(&o).contains("16 of 16 points have results"),
        "{}",
        out_of(&o)
    );
    // A batch job (stderr not a terminal) logs every finished point with the count and an ETA.
    let log: Vec<String> = stderr(&o)
        .lines()
        .filter(|l| l.starts_with("mefsim: sweep: "))
        .map(String::from)
        .collect();
    assert_eq!(log.len(), 16, "{log:?}");
    assert!(
        log.iter()
            .any(|l| l.contains("16 of 16 points done") && l.contains("eta 0:00:00")),
        "{log:?}"
    );
    assert!(
        log.iter().any(|l| l.contains("propagation-fault in")),
        "{log:?}"
    );
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 17);
    assert!(csv.contains("propagation-fault") && csv.contains("loss of ellipticity"));
    assert!(csv.contains(",completed,"), "{csv}");
    assert!(!csv.contains("missing"));
    assert!(out.join("fig2c.png").exists());
    let file = out.join("inputs/sweeps/fig2c-quick.toml");
    let file = file.to_str().unwrap();
    for k in [5, 6] {
        std::fs::remove_file(out.join(format!("results/{k}.json"))).unwrap();
    }
    let o = mefsim(&[
        "sweep", file, "--out", o_str, "--shard", "1/2", "--jobs", "1",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        out_of(&o).contains("ran 1 points, 7 already done"),
        "{}",
        out_of(&o)
    );
    assert!(
        out_of(&o).contains("15 of 16 points have results"),
        "{}",
        out_of(&o)
    );
    let o = mefsim(&["sweep", file, "--out", o_str, "--merge"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out_of(&o).contains("15 of 16 points have results"));
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let row6 = csv.lines().find(|l| l.starts_with("6,")).unwrap();
    assert!(row6.contains(",missing,"), "{row6}");
    let o = mefsim(&["reproduce", "fig2c", "--quick", "--out", o_str]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        out_of(&o).contains("ran 1 points, 15 already done"),
        "{}",
        out_of(&o)
    );
    assert!(out_of(&o).contains("16 of 16 points have results"));
    let o = mefsim(&["sweep", file, "--out", o_str, "--shard", "2/2"]);
    assert_eq!(o.status.code(), Some(2));
    std::fs::write(file, "scenario = \"x.toml\"\n").unwrap();
    let o = mefsim(&["reproduce", "fig2c", "--quick", "--out", o_str]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("differs from the bundled input"),
        "{}",
        stderr(&o)
    );
}

/// `mefsim bench` runs in its three modes on small problems and writes its JSON: the coupled
/// bench times every stage of an update and the EP step baseline (all positive), two Newton
/// iterations per update (isotropic Tₐ only shifts the pressure, so one exact solve would
/// converge, but with the kept factorisation the bundled scenario solves the first system only
/// to the inexact-Newton forcing term η_max = 10⁻³ and the second iteration finishes), and the
/// mechanics bench reproduces the homogeneous stress.
#[test]
fn bench_modes_run_and_report() {
    let tmp = tempfile::tempdir().unwrap();
    let json = tmp.path().join("coupled.json");
    let o = mefsim(&[
        "bench",
        "--coupled",
        "--updates",
        "2",
        "--steps",
        "6",
        "--set",
        "mesh.h=5",
        "--set",
        "mechanics.mesh_h=10",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for k in [
        "ep_step_ms",
        "mechanics_ms",
        "stress_to_diffusion_ms",
        "reassembly_ms",
        "update_ms",
    ] {
        assert!(r[k].as_f64().unwrap() > 0.0, "{k}: {r}");
    }
    assert_eq!(r["newton_iterations"].as_f64(), Some(2.0), "{r}");
    assert_eq!(r["steps_per_update"].as_f64(), Some(200.0), "{r}");
    let json = tmp.path().join("mech.json");
    // One mechanics bench on the 10 × 10 grid: its stdout and its rows, each with the exact
    // homogeneous stress.
    let mechanics_bench = |formulation: &str, linear: &str| {
        let o = mefsim(&[
            "bench",
            "--mechanics",
            "--side",
            "10",
            "--formulation",
            formulation,
            "--linear",
            linear,
            "--json",
            json.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let rows: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        let rows = rows.as_array().expect("one row per configuration").clone();
        for r in &rows {
            assert!(r["sigma11_error"].as_f64().unwrap().abs() < 1e-8, "{r}");
        }
        (String::from_utf8_lossy(&o.stdout).into_owned(), rows)
    };
    let (stdout, rows) = mechanics_bench("taylor-hood,mixed-primal", "ldlt");
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[1]["formulation"], "mixed-primal RT0/BDM1/P0");
    assert_eq!(rows[1]["linear"], "static-pivot-lu");
    assert!(rows[1]["factor_nnz"].as_u64().unwrap() > 0, "{}", rows[1]);
    assert!(stdout.contains("Newton time ratio"));
    // `--linear lu` adds faer's LU of the mixed-primal system.
    let (_, rows) = mechanics_bench("mixed-primal", "ldlt,lu");
    let linear: Vec<&str> = rows.iter().map(|r| r["linear"].as_str().unwrap()).collect();
    assert_eq!(linear, ["static-pivot-lu", "lu"]);
    let o = mefsim(&["bench", "--nodes", "2000", "--steps", "5"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = mefsim(&["bench", "--coupled", "--updates", "0"]);
    assert_eq!(o.status.code(), Some(2));
}

/// `mefsim reproduce all` resumes figure by figure: with fig2b–fig6 recorded as done in
/// all.json and the pictures of fig2c–fig6 in place, a rerun makes fig2a and fig2b (whose
/// picture is gone), keeps the others with their recorded lines, records all and writes the
/// page with every figure's row; the same folder with other options is refused (exit 2), so
/// that one page never mixes resolutions.
#[test]
fn reproduce_all_resumes_figure_by_figure() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("all");
    std::fs::create_dir_all(&out).unwrap();
    let done: serde_json::Map<String, Value> = ["fig2b", "fig2c", "fig3", "fig4", "fig5", "fig6"]
        .iter()
        .map(|f| {
            (
                f.to_string(),
                json!({"wall_seconds": 12.0, "lines": [format!("{f}: earlier")]}),
            )
        })
        .collect();
    let record = json!({"quick": true, "set": [], "figures": done});
    std::fs::write(out.join("all.json"), record.to_string()).unwrap();
    for f in ["fig2c", "fig3", "fig4", "fig5", "fig6"] {
        std::fs::create_dir_all(out.join(f)).unwrap();
        std::fs::write(out.join(f).join(format!("{f}.png")), b"").unwrap();
    }
    let o_str = out.to_str().unwrap();
    let o = mefsim(&["reproduce", "all", "--quick", "--out", o_str]);
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert_eq!(
        stdout.matches("done earlier (12 s), kept").count(),
        5,
        "{stdout}"
    );
    assert!(stdout.contains("fig4: earlier"), "{stdout}");
    assert!(stdout.contains("at 1460 of 1681 points"), "{stdout}");
    assert!(stdout.contains("fig2b: admissible at"), "{stdout}");
    assert!(out.join("fig2a/fig2a.png").is_file() && out.join("fig2a/fig2a.md").is_file());
    let record: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("all.json")).unwrap()).unwrap();
    assert_eq!(record["figures"].as_object().unwrap().len(), 7, "{record}");
    let page = std::fs::read_to_string(out.join("README.md")).unwrap();
    for f in ["fig2a", "fig2b", "fig2c", "fig3", "fig4", "fig5", "fig6"] {
        assert!(page.contains(&format!("| {f}: ")), "{f}: {page}");
        assert!(page.contains(&format!("]({f}/{f}.md)")), "{f}: {page}");
    }
    assert!(page.contains("![fig2a](fig2a/fig2a.png)"), "{page}");
    assert!(
        page.contains("| fig2a: ellipticity for unit stress | no runs"),
        "{page}"
    );
    let o = mefsim(&["reproduce", "all", "--out", o_str]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("holds `reproduce all` with --quick, not full resolution"),
        "{}",
        stderr(&o)
    );
}

/// `mefsim reproduce fig4|fig5|fig6 --quick` (coarse, seconds per run) writes each figure and
/// its report: fig4 has an animation per case and the isoline tracker measures a rotating
/// spiral (period in a plausible band for Table 1 kinetics, ≥ 2 rotations) in every case;
/// fig5 writes the three glyph pictures of both states; fig6 reports the loss of ellipticity of
/// (0.275, −0.275) with its time, place and eigenvalues, and draws the other two trajectories.
#[test]
fn reproduce_spiral_figures_quick() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("f4");
    let o = mefsim(&[
        "reproduce",
        "fig4",
        "--quick",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("fig4.png").exists());
    let report = std::fs::read_to_string(out.join("fig4.md")).unwrap();
    assert!(
        report.contains("](fig4.png)"),
        "the report embeds the figure: {report}"
    );
    for case in ["d1_0_d2_0", "d1_-0.015_d2_0.015", "d1_0.15_d2_0.015"] {
        let dir = out.join(case);
        assert!(dir.join("V.gif").exists(), "{case}: no animation");
        assert!(dir.join("png/tips.png").exists(), "{case}: no tip picture");
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        let tips = &s["tips"]["isolines"];
        // The period from whole rotations about a drift line, or (when this coarse-mesh spiral
        // meanders too much for that) from the one-period sliding average. Measured 27.6–33.9
        // and 30.9 (sliding) on this mesh (28.4 at h = 2.5, Δt = 0.02; 25.6 converged): a
        // rotating spiral, not a wave that left the domain; and the tip was tracked in every
        // sample from t = 120 on.
        let period = tips["deformed"]["period"]
            .as_f64()
            .or_else(|| tips["sliding"]["period"].as_f64())
            .unwrap_or(f64::NAN);
        assert!(
            (20.0..45.0).contains(&period),
            "{case}: period {period}: {s}"
        );
        let (found, longest) = (
            tips["frames_with_tips"].as_u64().unwrap(),
            tips["longest_samples"].as_u64().unwrap(),
        );
        assert!(found >= 120 && longest * 10 >= found * 9, "{case}: {tips}");
        let csv = std::fs::read_to_string(dir.join("tips.csv")).unwrap();
        assert!(csv.contains(",isolines,") && csv.contains(",gradient-max,"));
    }
    let out = tmp.path().join("f5");
    let o = mefsim(&[
        "reproduce",
        "fig5",
        "--quick",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for state in ["stretched", "pacing"] {
        for p in ["pullback", "diffusion", "pk2"] {
            let f = out.join(format!("{state}/d1_-0.015_d2_0.015/png/glyphs_{p}.png"));
            assert!(f.exists(), "missing {}", f.display());
        }
    }
    assert!(out.join("fig5.png").exists());
    let out = tmp.path().join("f6");
    let o = mefsim(&[
        "reproduce",
        "fig6",
        "--quick",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let report = std::fs::read_to_string(out.join("fig6.md")).unwrap();
    assert!(report.contains("loss of ellipticity at t = "), "{report}");
    assert!(
        report.contains("eigenvalues") && report.contains("reference position"),
        "{report}"
    );
    for case in ["d1_-0.015_d2_0.015", "d1_-0.5_d2_0.5"] {
        assert!(out.join(case).join("png/tips.png").exists(), "{case}");
    }
    assert!(out.join("fig6.png").exists());
}

/// Figure 3's strongest case, (D1, D2) = (−0.25, 0.25), on a coarse quick setting with either
/// mechanics formulation: the stretched state is homogeneous, both reproduce it to solver
/// tolerance, and the stress feeding d(σ) (the stress unknown for mixed-primal, P̂(F) for
/// Taylor–Hood) gives the same conduction velocities: the ratio agrees to 1e-4 (measured
/// 1.5e-6 on the quick fig3 runs), far inside 1 %.
#[test]
fn cv_ratio_is_the_same_with_either_mechanics_formulation() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = format!(
        "{}/scenarios/target-pattern-stretched.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let mut ratios = Vec::new();
    for f in ["taylor-hood", "mixed-primal"] {
        let out = tmp.path().join(f);
        let form = format!("mechanics.formulation={f}");
        let o = mefsim(&[
            "run",
            &sc,
            "--out",
            out.to_str().unwrap(),
            "--set",
            &form,
            "--set",
            "mesh.h=5",
            "--set",
            "mechanics.mesh_h=12.5",
            "--set",
            "time.dt=0.05",
            "--set",
            "time.t_end=80",
            "--set",
            "coupling.mechanics_every=40",
            "--set",
            "diffusion.d1=-0.25",
            "--set",
            "diffusion.d2=0.25",
            "--set",
            "output.vtu_every=0",
            "--set",
            "output.png_every=0",
        ]);
        assert!(o.status.success(), "{f}: {}", stderr(&o));
        let s = summary(&out);
        ratios.push(
            s["conduction_velocity"]["ratio"]
                .as_f64()
                .expect("both CVs measured"),
        );
    }
    assert!(ratios[0] > 3.0, "{ratios:?}");
    assert!(
        (ratios[0] - ratios[1]).abs() < 1e-4 * ratios[0],
        "{ratios:?}"
    );
}

/// Goal: merges that run at once (shards that finish together) all succeed and leave a whole
/// sweep.csv: two `sweep --merge` started together, 50 times (130 of 150 such pairs failed
/// when both renamed one temporary file). A merge into a folder without results says so.
#[test]
fn concurrent_merges_all_succeed() {
    let tmp = tempfile::tempdir().unwrap();
    let sweep = write(
        tmp.path(),
        "s.toml",
        &format!(
            "scenario = \"{}/scenarios/target-pattern-stretched.toml\"\n[[parameter]]\nkey = \"diffusion.d1\"\nvalues = [-0.1, 0.0, 0.1]\n[[parameter]]\nkey = \"diffusion.d2\"\nvalues = [0.0, 0.01]\n",
            env!("CARGO_MANIFEST_DIR")
        ),
    );
    let out = tmp.path().join("out");
    let o = mefsim(&[
        "sweep",
        sweep.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--merge",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("no results to merge"), "{}", stderr(&o));
    // Results of every point, as finished points write them.
    std::fs::create_dir_all(out.join("results")).unwrap();
    let mut k = 0;
    for d2 in [0.0, 0.01] {
        for d1 in [-0.1, 0.0, 0.1] {
            let r = serde_json::json!({
                "index": k, "values": [d1, d2], "status": "completed", "reason": null,
                "cv_x": 1.5 + 0.1 * d1, "cv_y": 1.4, "ratio": (1.5 + 0.1 * d1) / 1.4,
                "wall_seconds": 1.0
            });
            std::fs::write(out.join(format!("results/{k}.json")), r.to_string()).unwrap();
            k += 1;
        }
    }
    let args = [
        "sweep",
        sweep.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--merge",
    ];
    for round in 0..50 {
        let children: Vec<_> = (0..2)
            .map(|_| {
                crate::common::bin()
                    .args(args)
                    .stdout(std::process::Stdio::null())
                    .stderr(std::process::Stdio::piped())
                    .spawn()
                    .unwrap()
            })
            .collect();
        for c in children {
            let o = c.wait_with_output().unwrap();
            assert!(o.status.success(), "round {round}: {}", stderr(&o));
        }
        let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
        assert_eq!(csv.lines().count(), 7, "round {round}: {csv}");
        assert!(!csv.contains("missing"), "round {round}: {csv}");
    }
}

/// A Gmsh physical curve named in `[[mechanics.boundary]]` (`physical = "left"`) is the
/// condition on its tag (`tag = 4`), bit for bit; an unknown name lists the file's curves, and
/// `physical` on a generated mesh is refused.
#[test]
fn boundaries_are_addressed_by_physical_name() {
    let tmp = tempfile::tempdir().unwrap();
    let file = format!("{}/tests/data/square_v22.msh", env!("CARGO_MANIFEST_DIR"));
    let scenario = |left: &str, right: &str| {
        format!(
            "[scenario]\nmodel = \"mechanics\"\n[mesh]\nfile = \"{file}\"\n[mechanics]\nload_steps = 2\n\
             [[mechanics.boundary]]\n{left}\ntype = \"clamped\"\n\
             [[mechanics.boundary]]\n{right}\ntype = \"displacement\"\ncomponent = \"x\"\nvalue = 1.0\n\
             [output]\npng_width = 64\n"
        )
    };
    let outputs = |name: &str, text: &str| {
        let (o, out) = run_text(tmp.path(), name, text, &[]);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let mut files = crate::common::snapshot(&out);
        files.retain(|(p, _)| p.extension().is_some_and(|e| e == "vtu"));
        assert!(!files.is_empty());
        files
    };
    let by_tag = outputs("tag", &scenario("tag = 4", "tag = 2"));
    let by_name = outputs(
        "name",
        &scenario("physical = \"left\"", "physical = \"right\""),
    );
    assert_eq!(by_tag, by_name, "the VTU of physical names and of tags");
    assert_refused(
        tmp.path(),
        "unknown",
        &scenario("physical = \"west\"", "tag = 2"),
        "the mesh file has no physical curve named \"west\" (its physical curves: \"bottom\" (1), \"right\" (2), \"top\" (3), \"left\" (4))",
    );
    let generated = scenario("physical = \"left\"", "tag = 2")
        .replace(&format!("file = \"{file}\""), "h = 10.0");
    assert_refused(
        tmp.path(),
        "generated",
        &generated,
        "`physical` names a curve of the Gmsh mesh file: set mesh.file",
    );
    assert_refused(
        tmp.path(),
        "both",
        &scenario("physical = \"left\"\ntag = 4", "tag = 2"),
        "give one of `side`, `tag` and `physical`",
    );
}

/// Bad `[sac]` input: exit 2, the key named, nothing written.
#[test]
fn bad_sac_input_is_refused_with_the_key_and_exit_2() {
    let tmp = tempfile::tempdir().unwrap();
    let coupled =
        std::fs::read_to_string(crate::common::scenario("target-pattern-stretched.toml")).unwrap();
    let ep = std::fs::read_to_string(crate::common::scenario("target-pattern-rest.toml")).unwrap();
    let cases = [
        (format!("{coupled}\n[sac]\ng_s = -1.0\n"), "sac.g_s = -1 must be >= 0"),
        (format!("{coupled}\n[sac]\ng_s = 1.0\ne_s = inf\n"), "sac.e_s = inf is not finite"),
        (format!("{coupled}\n[sac]\ngs = 1.0\n"), "unknown key `gs`; did you mean `g_s`?"),
        (
            format!("{ep}\n[sac]\ng_s = 1.0\n"),
            "sac.g_s > 0: the stretch-activated current needs the deformation of a scenario.model = \"electromechanics\" run",
        ),
    ];
    for (k, (text, want)) in cases.iter().enumerate() {
        assert_refused(tmp.path(), &format!("sac{k}"), text, want);
    }
    // G_s (λ − 1) = 2000 at the loaded state: the explicit reaction is unstable at Δt = 0.01.
    crate::common::assert_refused_with(
        tmp.path(),
        "sac-unstable",
        &format!("{coupled}\n[sac]\ng_s = 10000.0\n"),
        &[
            "--set",
            "mesh.h=5",
            "--set",
            "mechanics.mesh_h=12.5",
            "--set",
            "time.scheme=\"semi-implicit\"",
            "--set",
            "time.dt=0.01",
        ],
        "time step dt = 0.01 exceeds the stability bound 9.9592e-4 of the explicit reaction with the stretch-activated current",
    );
}

/// `mefsim reproduce mef-competition --quick`: the CSV has every (mechanism, λ) with the
/// unloaded run shared at λ = 1; at λ = 1.25 stress-assisted diffusion speeds conduction along
/// the stretch (the paper's D1 > 0 effect: q(σ₁₁) > 1), the stretch-activated current slows it
/// across the stretch (the raised rest state is less excitable), and the strong current fires
/// the slab at once (ectopic: G_s (λ − 1) = 0.1, above the step-stretch threshold 0.022 of
/// tests/verification/sac.rs); the figure and the report are written; then the spirals
/// under pacing ([`spirals_under_pacing`]). A `--set` of D1, D2 or G_s, which the study
/// varies, is refused with exit 2 before anything runs.
#[test]
fn reproduce_mef_competition_quick() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("mef");
    // A key the study varies per run is refused before anything runs.
    let o = mefsim(&[
        "reproduce",
        "mef-competition",
        "--out",
        out.to_str().unwrap(),
        "--quick",
        "--set",
        "diffusion.d1=0.1",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("diffusion.d1 is what the study varies"),
        "{}",
        stderr(&o)
    );
    assert!(!out.join("none_stretch_1.00").exists());
    let o = mefsim(&[
        "reproduce",
        "mef-competition",
        "--out",
        out.to_str().unwrap(),
        "--quick",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "mef-competition.png",
        "mef-competition.csv",
        "mef-competition.md",
    ] {
        assert!(out.join(f).exists(), "missing {f}");
    }
    let csv = std::fs::read_to_string(out.join("mef-competition.csv")).unwrap();
    let rows: Vec<Vec<String>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect();
    assert_eq!(rows.len(), 15, "{csv}");
    let cell = |mechanism: &str, stretch: &str, col: usize| -> String {
        rows.iter()
            .find(|r| r[0] == mechanism && r[1] == stretch)
            .unwrap_or_else(|| panic!("no row {mechanism} {stretch}: {csv}"))[col]
            .clone()
    };
    let cv = |m: &str, s: &str, col: usize| -> f64 { cell(m, s, col).parse().unwrap() };
    assert_eq!(
        cell("none", "1", 4),
        cell("SAC+SAD", "1", 4),
        "the unloaded run is shared"
    );
    assert!(cv("SAD", "1.25", 4) > 1.05 * cv("none", "1.25", 4), "{csv}");
    assert!(cv("SAC", "1.25", 5) < 0.97 * cv("none", "1.25", 5), "{csv}");
    assert_eq!(cell("SAC", "1.25", 8), "true");
    assert_eq!(cell("strong SAC", "1.25", 8), "false", "{csv}");
    let report = std::fs::read_to_string(out.join("mef-competition.md")).unwrap();
    assert!(report.contains("](mef-competition.png)"), "{report}");
    assert!(
        report.contains("| strong SAC | 1.25 | – | – | – | ectopic"),
        "{report}"
    );
    assert!(
        report.contains("## Spirals under mechanical pacing"),
        "{report}"
    );
    spirals_under_pacing(&out);
}

/// The spiral part of `mefsim reproduce mef-competition --quick`: four completed pacing runs
/// (none, SAD, SAC, both), each with a tracked isoline tip, and stress-assisted diffusion
/// moving it: under the same pacing the SAD tip's mean position lies more than 10 length units
/// (over three elements of the quick mesh) from the tip without feedback (about 70 apart
/// when measured).
fn spirals_under_pacing(out: &std::path::Path) {
    for f in [
        "mef-competition-tips.png",
        "mef-competition-spirals.png",
        "mef-competition-spirals.csv",
    ] {
        assert!(out.join(f).exists(), "missing {f}");
    }
    let csv = std::fs::read_to_string(out.join("mef-competition-spirals.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let isolines: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|r| r[col("method")] == "isolines")
        .collect();
    let names: Vec<&str> = isolines.iter().map(|r| r[0]).collect();
    assert_eq!(names, ["none", "SAD", "SAC", "SAC+SAD"], "{csv}");
    for r in &isolines {
        assert_eq!(r[col("status")], "completed", "{csv}");
        assert!(
            r[col("frames_with_tips")].parse::<usize>().unwrap() > 0,
            "{csv}"
        );
    }
    let mean = |r: &[&str]| -> [f64; 2] {
        [
            r[col("mean_x")].parse().unwrap(),
            r[col("mean_y")].parse().unwrap(),
        ]
    };
    let (none, sad) = (mean(&isolines[0]), mean(&isolines[1]));
    assert!((none[0] - sad[0]).hypot(none[1] - sad[1]) > 10.0, "{csv}");
}

/// Goal: a coupled run's summary.json reports the cost of a mechanics update: `coupling.timings`
/// holds the mean seconds of a mechanics solve and of the transfers, and the mean Newton
/// iterations, each the total over `mechanics_updates` (the initial ramp and one update every
/// 5 time units to t = 20: 5 solves).
#[test]
fn the_summary_reports_the_cost_per_mechanics_update() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let sc = crate::common::scenario("target-pattern-stretched.toml");
    let mut args = vec!["run", sc.as_str(), "--out", out.to_str().unwrap(), "-q"];
    for s in [
        "mesh.h=5",
        "mechanics.mesh_h=12.5",
        "time.dt=0.05",
        "time.t_end=20",
        "coupling.mechanics_every=5",
        "output.png_every=0",
        "output.vtu_every=0",
    ] {
        args.extend(["--set", s]);
    }
    let o = mefsim(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(out.join("summary.json")).unwrap();
    let summary: serde_json::Value = serde_json::from_str(&text).unwrap();
    let c = &summary["coupling"];
    let number = |v: &serde_json::Value| v.as_f64().unwrap_or_else(|| panic!("{c}"));
    let updates = number(&c["mechanics_updates"]);
    assert_eq!(updates, 5.0, "{c}");
    let t = &c["timings"];
    assert_eq!(
        number(&t["newton_iterations_per_update"]),
        number(&c["newton_iterations"]) / updates,
        "{c}"
    );
    for (mean, total) in [
        ("mechanics_seconds_per_update", "mechanics_seconds"),
        ("transfer_seconds_per_update", "transfer_seconds"),
    ] {
        let (mean, total) = (number(&t[mean]), number(&c[total]));
        assert!(mean > 0.0, "{c}");
        // The mean is the total divided by the count: equal up to the division's rounding.
        assert!((mean * updates - total).abs() <= 1e-12 * total, "{c}");
    }
}

/// Goal: SBDF2 is refused where it cannot hold (exit 2, the key named): with the fixed-point
/// coupling, which repeats each step from its start while SBDF2 keeps the previous step's
/// history; and in a region whose own tension rate ε0 puts Δt beyond the extrapolation's
/// bound 4/3 / (10 ε0): Δt = 0.01 with ε0 = 15 lies inside the paper's scheme's 2 / 150 =
/// 0.0133 (accepted) and outside SBDF2's 0.00889 (refused).
#[test]
fn sbdf2_is_refused_with_the_fixed_point_and_beyond_a_regions_tension_bound() {
    let check = |sc: &str, sets: &[&str]| {
        let sc = crate::common::scenario(sc);
        let mut args = vec!["check".to_string(), sc];
        for s in sets {
            args.extend(["--set".to_string(), s.to_string()]);
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        mefsim(&args)
    };
    let stretched = "target-pattern-stretched.toml";
    for scheme in ["sbdf2", "cnab"] {
        let set = format!("time.scheme=\"{scheme}\"");
        let o = check(stretched, &[&set, "coupling.mode=\"fixed-point\""]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        let want = format!("time.scheme = \"{scheme}\" takes the staggered coupling");
        assert!(
            stderr(&o).contains(&want) && stderr(&o).contains("set coupling.mode = \"staggered\""),
            "{}",
            stderr(&o)
        );
    }
    let o = check(stretched, &["time.scheme=\"sbdf2\""]);
    assert!(o.status.success(), "{}", stderr(&o));
    let region = ["region.0.kind=\"tissue\"", "region.0.electro.epsilon0=15"];
    let o = check("scar-electromechanics.toml", &region);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut sbdf2 = region.to_vec();
    sbdf2.push("time.scheme=\"sbdf2\"");
    let o = check("scar-electromechanics.toml", &sbdf2);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("region 0 (`scar`): time.dt = 0.01 exceeds the stability bound 8.8889e-3 of the explicit active-tension update (4/3 / (10 electro.epsilon0))"),
        "{}",
        stderr(&o)
    );
}

/// Goal: `mesh.align_to_diffusion` in electromechanics follows the loaded body's tensor. The
/// 20 % stretched slab is homogeneous: F = diag(1.2, 1/1.2), σ₁₁ = 2(c₁+c₂)(1.2² − 1.2⁻²) =
/// 11.92889, σ₂₂ = 0, so D = J F⁻¹ d F⁻ᵀ = diag(d₁₁/1.44, 1.44) with d₁₁ = 1 + D1 σ₁₁ + D2 σ₁₁²
/// exactly, and the stretch is (D_xx/D_yy)^¼ (printed to 4 decimals: the tolerance). The node
/// count stays about that of the isotropic mesh: the generator meshes the same area, and only
/// the boundary differs (125 × 500 before the stretch: 25 % longer, about 50 more boundary
/// nodes at h = 5, measured 4,821 against 4,744; 2.5 % covers that; at h = 2 the counts differ
/// by 0.03 %). Refused with the key and exit 2: without mechanics.mesh_h, with regions, with a
/// time-dependent boundary law, for a clamped body whose D_xx/D_yy varies more than one
/// stretch serves, and for a body sheared by a fibre active stress at 45°.
#[test]
fn a_coupled_mesh_aligns_with_the_loaded_tensor() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = crate::common::scenario("target-pattern-stretched.toml");
    let run = |name: &str, align: bool| {
        let out = tmp.path().join(name);
        let a = format!("mesh.align_to_diffusion={align}");
        let mut args = vec!["run", sc.as_str(), "--out", out.to_str().unwrap(), "-q"];
        for s in [
            "mesh.h=5",
            "mechanics.mesh_h=12.5",
            "time.dt=0.05",
            "time.t_end=0.5",
            "diffusion.d1=-0.25",
            "diffusion.d2=0.25",
            "output.png_every=0",
            "output.vtu_every=0",
            &a,
        ] {
            args.extend(["--set", s]);
        }
        let o = mefsim(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        summary(&out)["mesh"].clone()
    };
    let aligned = run("aligned", true);
    let isotropic = run("isotropic", false);
    let source = aligned["source"].as_str().unwrap();
    let sigma = 2.0 * 8.0 * (1.44 - 1.0 / 1.44);
    let dxx = (1.0 - 0.25 * sigma + 0.25 * sigma * sigma) / 1.44;
    let want = (dxx / 1.44_f64).powf(0.25);
    let printed = |after: &str| -> f64 {
        let rest =
            &source[source.find(after).unwrap_or_else(|| panic!("{source}")) + after.len()..];
        rest.split([' ', ',', ')']).next().unwrap().parse().unwrap()
    };
    assert!(
        (printed("(stretched ") - want).abs() < 1e-4,
        "{source}: want {want}"
    );
    assert!(
        (printed("D = diag(") - dxx).abs() < 1e-4,
        "{source}: want {dxx}"
    );
    let nodes = |m: &Value| m["nodes"].as_f64().unwrap();
    assert!(
        (nodes(&aligned) / nodes(&isotropic) - 1.0).abs() < 0.025,
        "{aligned} {isotropic}"
    );

    let pacing = crate::common::scenario("spiral-pacing.toml");
    let clamped = std::fs::read_to_string(&pacing)
        .unwrap()
        .replace("law = \"sin2-pulse\"", "value = 50.0")
        .replace("amplitude = 50.0\n", "")
        .replace("period = 50.0\n", "")
        .replace("start = 100.0\n", "");
    let p = write(tmp.path(), "clamped.toml", &clamped);
    let refused = |p: &str, sets: &[&str], want: &str| {
        let mut args = vec![
            "check",
            p,
            "--set",
            "mesh.h=5",
            "--set",
            "mesh.align_to_diffusion=true",
        ];
        for s in sets {
            args.extend(["--set", s]);
        }
        let o = mefsim(&args);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains(want), "{}", stderr(&o));
    };
    refused(
        p.to_str().unwrap(),
        &["mechanics.mesh_h=12.5"],
        "mesh.align_to_diffusion: D_xx/D_yy of the loaded body varies by a factor",
    );
    refused(
        &pacing,
        &["mechanics.mesh_h=12.5"],
        "mesh.align_to_diffusion = true needs a loading constant in time",
    );
    // Fibre active stress along 45° at t = 0 shears the loaded body: D's axes turn.
    refused(
        &sc,
        &[
            "mechanics.mesh_h=12.5",
            "mechanics.active_stress=\"fibre\"",
            "mechanics.fibre=[1.0, 1.0]",
            "electro.ta_init=1.0",
            "diffusion.d1=-0.25",
            "diffusion.d2=0.25",
        ],
        "principal axes",
    );
    let no_mesh_h = std::fs::read_to_string(&sc)
        .unwrap()
        .replace("mesh_h = 5.0\n", "");
    let p = write(tmp.path(), "no-mesh-h.toml", &no_mesh_h);
    refused(
        p.to_str().unwrap(),
        &[],
        "mesh.align_to_diffusion = true with electromechanics needs mechanics.mesh_h",
    );
    let region = std::fs::read_to_string(&sc).unwrap()
        + "\n[[region]]\nname = \"patch\"\ngeometry = { shape = \"disc\", center = [60.0, 60.0], radius = 20.0 }\n";
    let p = write(tmp.path(), "region.toml", &region);
    refused(
        p.to_str().unwrap(),
        &[],
        "mesh.align_to_diffusion = true needs one tissue",
    );
}
