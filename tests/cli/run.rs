//! End-to-end tests of the `mefsim` command as a user runs it.
//!
//! Goal: the README's quick-start scenario runs and writes every promised output (VTU/PVD, PNG,
//! probes.csv, summary.json with the stable keys); bad input gives a one-line message naming the
//! key or position, exit code 2 and no output folder; a numerical failure gives exit code 3 with
//! time and node, and leaves the outputs written so far valid. Runs use the bundled scenario at a
//! coarse resolution (`--set mesh.h=…`) so the whole file takes a few seconds; all outputs go to
//! temporary directories.

use crate::common::{assert_refused_with, mefsim, scenario, stderr, write};

/// h = 3 (≈13k nodes) with a disc of radius 10: at h = 5 the coarse mesh no longer propagates a
/// wave (propagation failure of under-resolved fronts), which is physics, not a bug.
const COARSE: [&str; 10] = [
    "--set",
    "mesh.h=3",
    "--set",
    "stimulus.0.region.radius=10",
    "--set",
    "time.dt=0.05",
    "--set",
    "time.t_end=60",
    "--set",
    "output.png_width=200",
];

#[test]
fn quick_start_scenario_writes_every_output() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("tp");
    let sc = scenario("target-pattern-rest.toml");
    let mut args = vec!["run", sc.as_str(), "--out", out.to_str().unwrap()];
    args.extend(COARSE);
    let o = mefsim(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "state.pvd",
        "probes.csv",
        "summary.json",
        "png/activation_time.png",
        "png/V_t00050.00.png",
        "png/r_t00060.00.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    // Every VTU referenced by the PVD exists.
    let pvd = std::fs::read_to_string(out.join("state.pvd")).unwrap();
    let files: Vec<&str> = pvd
        .split("file=\"")
        .skip(1)
        .filter_map(|s| s.split('"').next())
        .collect();
    assert_eq!(files.len(), 7, "snapshots at t = 0, 10, …, 60");
    for f in files {
        assert!(out.join(f).is_file(), "{f}");
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "completed");
    for name in ["X0", "X1", "Y0", "Y1"] {
        let p = &s["probes"][name];
        assert_eq!(p["reference"], p["deformed"]);
        assert!(p["activation_time"].as_f64().is_some(), "{name} activated");
    }
    let cv = &s["conduction_velocity"];
    let ratio = cv["ratio"].as_f64().unwrap();
    // An isotropic medium: the ratio is 1 up to the mesh's directional bias at h = 5 (coarse).
    assert!((ratio - 1.0).abs() < 0.05, "ratio {ratio}");
    assert!(cv["x"].as_f64().unwrap() > 0.5);
    for key in ["mesh", "time", "wall_seconds"] {
        assert!(!s[key].is_null(), "{key}");
    }
    assert!(s["mesh"]["min_angle_deg"].as_f64().unwrap() >= 29.0);
    assert_eq!(s["time"]["steps"], 1200);
    // Running again into the same folder is refused (the previous run is never lost by
    // accident) unless --force …
    let o = mefsim(&args);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    let mut forced = args.clone();
    forced.push("--force");
    let o = mefsim(&forced);
    assert!(o.status.success(), "{}", stderr(&o));
    // … but a folder with a `vtu/` that mefsim did not write is refused.
    let foreign = tmp.path().join("foreign");
    std::fs::create_dir_all(foreign.join("vtu")).unwrap();
    let mut again = args.clone();
    again[3] = foreign.to_str().unwrap();
    let o = mefsim(&again);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(foreign.join("vtu").is_dir());
    let csv = std::fs::read_to_string(out.join("probes.csv")).unwrap();
    assert!(csv.starts_with("t,X0_V,X0_r,X0_Ta,X1_V"));
    assert_eq!(csv.lines().count(), 1 + 121, "header + t = 0, 0.5, …, 60");
}

#[test]
fn check_and_default_config_work() {
    let o = mefsim(&[
        "check",
        &scenario("target-pattern-rest.toml"),
        "--set",
        "mesh.h=5",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains(": ok ("));
    let o = mefsim(&["config", "--default"]);
    assert!(o.status.success());
    let tmp = tempfile::tempdir().unwrap();
    let p = write(
        tmp.path(),
        "default.toml",
        &String::from_utf8_lossy(&o.stdout),
    );
    let o = mefsim(&["check", p.to_str().unwrap(), "--set", "mesh.h=10"]);
    assert!(
        o.status.success(),
        "the printed default is a valid scenario: {}",
        stderr(&o)
    );
    let o = mefsim(&["--help"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("Exit codes"));
}

/// Each bad input: (scenario text or override, expected fragment of the message).
#[test]
fn bad_input_is_refused_with_the_key_and_exit_code_2_and_nothing_written() {
    let tmp = tempfile::tempdir().unwrap();
    // The paper's scheme at Δt = 0.01, for the stability messages of docs/bad-input.md.
    let base = std::fs::read_to_string(scenario("target-pattern-rest.toml"))
        .unwrap()
        .replace("scheme = \"cnab\"\ndt = 0.02", "dt = 0.01");
    assert!(base.contains("dt = 0.01"));
    let cases: Vec<(String, Vec<&str>, &str)> = vec![
        (
            base.replace("t_end = 150.0", "t_edn = 150.0"),
            vec![],
            "did you mean `t_end`",
        ),
        (
            base.replace("dt = 0.01", "dt = -0.01"),
            vec![],
            "time.dt = -0.01 is invalid",
        ),
        (
            base.clone(),
            vec!["--set", "diffusion.d0=-1"],
            "diffusion.d0",
        ),
        (
            base.clone(),
            vec!["--set", "diffusion.anisotropy=[1.0, 1.0, 2.0]"],
            "not positive definite",
        ),
        (
            base.replace("position = [200.0, 125.0]", "position = [300.0, 125.0]"),
            vec![],
            "outside the mesh",
        ),
        (
            base.clone(),
            vec!["--set", "time.dt=0.5"],
            "stability bound",
        ),
        (
            base.clone(),
            vec!["--set", "time.scheme=\"cnab\"", "--set", "time.dt=0.125"],
            "time.dt: time step dt = 0.125 exceeds the stability bound 1.2195e-1 of the explicit reaction of CNAB (1 / max rate of the kinetics)",
        ),
        (base.clone(), vec!["--set", "solver.linear=lu"], "unknown"),
        (
            base.clone(),
            vec!["--set", "output.colormap=\"coolwarm\""],
            "unknown value `coolwarm`, expected one of `viridis`, `cividis`, `turbo`",
        ),
        (
            base.clone(),
            vec![
                "--set",
                "mesh.align_to_diffusion=true",
                "--set",
                "diffusion.anisotropy=[2.0, 0.5, 0.1]",
            ],
            "mesh.align_to_diffusion = true needs a diagonal",
        ),
        (
            base.clone(),
            vec!["--set", "solver.cg_precision=half"],
            "expected `single` or `double`",
        ),
        (
            base.replace("[mesh]", "[mesh]\nfile = \"missing.msh\""),
            vec![],
            "missing.msh",
        ),
        (
            base.replace("radius = 5.0", "radius = 0.01"),
            vec!["--set", "mesh.h=5"],
            "contains no mesh node",
        ),
        ("this is = = not toml".to_string(), vec![], ":1:"),
        (
            base.clone(),
            vec!["--set", "electro.epsilon0=1.5", "--set", "time.dt=0.2"],
            "active-tension",
        ),
        (
            base.clone(),
            vec!["--set", "time.scheme=explicit"],
            "lumped",
        ),
        (
            base.clone(),
            vec!["--set", "time.t_end=150.005"],
            "whole number of steps",
        ),
        (
            base.clone(),
            vec!["--set", "output.vtu_every=0.015"],
            "whole number of steps",
        ),
        (
            base.replace("name = \"X0\"", "name = \"X,0\""),
            vec![],
            "CSV column",
        ),
        (
            base.clone(),
            vec![
                "--set",
                "mesh.size=[1e12, 1e-12]",
                "--set",
                "mesh.kind=structured",
            ],
            "limit",
        ),
        (base.clone(), vec!["--set", "stimulus.0.value=-0.5"], "mu2"),
        (
            base.clone(),
            vec!["--set", "checkpoint.every=0.015"],
            "checkpoint.every = 0.015 is not a whole number of steps",
        ),
        (
            base.clone(),
            vec!["--set", "checkpoint.keep=0"],
            "checkpoint.keep = 0 must lie in 1..=100",
        ),
    ];
    let spiral = std::fs::read_to_string(scenario("spiral-s1s2.toml")).unwrap();
    let mut cases = cases;
    cases.push((
        spiral.clone(),
        vec!["--set", "stimulus.1.duration=0.001"],
        "shorter than time.dt",
    ));
    cases.push((
        spiral,
        vec!["--set", "stimulus.1.start=600"],
        "outside the run",
    ));
    for (i, (text, extra, fragment)) in cases.iter().enumerate() {
        assert_refused_with(tmp.path(), &format!("bad{i}"), text, extra, fragment);
    }
}

/// A misspelt key's message names its file and line.
#[test]
fn a_misspelt_key_is_named_with_its_line() {
    let tmp = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(scenario("target-pattern-rest.toml")).unwrap();
    let p = write(
        tmp.path(),
        "line.toml",
        &base.replace("t_end = 150.0", "t_edn = 150.0"),
    );
    let o = mefsim(&["check", p.to_str().unwrap()]);
    let line = base.lines().position(|l| l.starts_with("t_end")).unwrap() + 1;
    assert!(
        stderr(&o).contains(&format!("line.toml:{line}:")),
        "{}",
        stderr(&o)
    );
}

#[test]
fn gmsh_meshes_run_like_generated_ones() {
    let tmp = tempfile::tempdir().unwrap();
    let text = format!(
        "[mesh]\nfile = \"{}/tests/data/square_v41.msh\"\n[time]\ndt = 0.05\nt_end = 5.0\n\
         [[stimulus]]\nkind = \"initial\"\nregion = {{ shape = \"half-plane\", point = [2.0, 0.0], normal = [1.0, 0.0] }}\n\
         [[probe]]\nname = \"P\"\nposition = [8.0, 5.0]\n",
        env!("CARGO_MANIFEST_DIR")
    );
    let p = write(tmp.path(), "gmsh.toml", &text);
    let out = tmp.path().join("g");
    let o = mefsim(&[
        "run",
        p.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["mesh"]["triangles"], 66);
    // A corrupted file is refused with its line.
    let bad = std::fs::read_to_string(format!(
        "{}/tests/data/square_v22.msh",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap()
    .replacen("$Nodes\n44\n", "$Nodes\n44\n1 abc 0 0\n", 1);
    write(tmp.path(), "bad.msh", &bad);
    let p = write(
        tmp.path(),
        "bad.toml",
        &text.replace(
            &format!("{}/tests/data/square_v41.msh", env!("CARGO_MANIFEST_DIR")),
            "bad.msh",
        ),
    );
    let o = mefsim(&[
        "run",
        p.to_str().unwrap(),
        "--out",
        tmp.path().join("b").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("bad.msh:"), "{}", stderr(&o));
    // Problems of the mesh itself are reported in the file's terms: node tags and lines.
    let square = std::fs::read_to_string(format!(
        "{}/tests/data/square_v22.msh",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let duplicated = square
        .replacen("$Nodes\n44\n", "$Nodes\n45\n", 1)
        .replacen(
            "$EndNodes",
            "45 6.705676034824085 3.96448858445506 0\n$EndNodes",
            1,
        )
        .replacen("24 2 2 10 1 25 26 33", "24 2 2 10 1 25 45 33", 1);
    let far: String = square
        .lines()
        .map(|l| match l.split(' ').collect::<Vec<_>>()[..] {
            [tag, x, y, z] if tag.parse::<u32>().is_ok() && x.parse::<f64>().is_ok() => {
                format!("{tag} {x}e160 {y}e160 {z}\n")
            }
            _ => format!("{l}\n"),
        })
        .collect();
    for (mesh, needle) in [
        (
            duplicated,
            "node tag 26 (line 39) and node tag 45 (line 58) coincide",
        ),
        (far, "lies beyond 1e100 in magnitude"),
    ] {
        write(tmp.path(), "m.msh", &mesh);
        let p = write(
            tmp.path(),
            "m.toml",
            &text.replace(
                &format!("{}/tests/data/square_v41.msh", env!("CARGO_MANIFEST_DIR")),
                "m.msh",
            ),
        );
        let o = mefsim(&["check", p.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{}", stderr(&o));
    }
}

#[test]
fn nan_stops_the_run_with_exit_3_and_keeps_outputs_valid() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("nan");
    // V = 1e150 overflows the cubic kinetics to infinity in the first step.
    let sc = scenario("target-pattern-rest.toml");
    let mut args = vec!["run", sc.as_str(), "--out", out.to_str().unwrap()];
    args.extend(COARSE);
    args.extend(["--set", "stimulus.0.value=1e150"]);
    let o = mefsim(&args);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let msg = stderr(&o);
    assert!(msg.contains("t = 0") && msg.contains("node"), "{msg}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "failed");
    let pvd = std::fs::read_to_string(out.join("state.pvd")).unwrap();
    assert!(
        pvd.trim_end().ends_with("</VTKFile>"),
        "the PVD stays a complete document"
    );
}

/// Goal: flags out of range or of an unknown value are usage errors (exit 2) that name the
/// flag and what it accepts, before any work is done (`bench --mechanics --side 0` was a
/// numerical failure, exit 3; `bench --nodes 0` ran nothing and said "see the messages above").
#[test]
fn bad_flags_are_usage_errors_naming_the_flag() {
    let sweep = format!("{}/sweeps/fig2c-quick.toml", env!("CARGO_MANIFEST_DIR"));
    for (args, needle) in [
        (vec!["bench", "--mechanics", "--side", "0"], "--side"),
        (vec!["bench", "--nodes", "0"], "--nodes"),
        (vec!["bench", "--dt", "-1"], "--dt"),
        (
            vec!["bench", "--mechanics", "--linear", "qr"],
            "possible values: ldlt, lu",
        ),
        (vec!["bench", "--coupled", "--updates", "0"], "--updates"),
        (
            vec!["sweep", sweep.as_str(), "--shard", "3/2"],
            "0 <= I < N",
        ),
        (vec!["sweep", sweep.as_str(), "--jobs", "0"], "--jobs"),
        (vec!["reproduce", "fig9"], "possible values: fig2a"),
        (
            vec!["ellipticity", "--d1", "0.1", "--d2", "0", "--d0", "-1"],
            "D0 must be > 0",
        ),
    ] {
        let o = mefsim(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

/// A Gmsh v2.2 file of two 10 × 10 halves, each an `n × n` grid, the right one shifted by
/// `gap` along x and sharing no node with the left one: line tag 4 on the left side of the
/// left half, tag 2 on the right side of the right half, 14 on the right half's left side.
fn two_halves_msh(n: usize, gap: f64) -> String {
    let h = 10.0 / n as f64;
    let mut nodes = Vec::new();
    let mut elements = Vec::new();
    for half in 0..2 {
        let x0 = half as f64 * (10.0 + gap);
        let first = nodes.len();
        for j in 0..=n {
            for i in 0..=n {
                nodes.push([x0 + i as f64 * h, j as f64 * h]);
            }
        }
        let id = |i: usize, j: usize| first + j * (n + 1) + i + 1;
        for j in 0..n {
            for i in 0..n {
                elements.push(format!(
                    "2 2 10 1 {} {} {}",
                    id(i, j),
                    id(i + 1, j),
                    id(i + 1, j + 1)
                ));
                elements.push(format!(
                    "2 2 10 1 {} {} {}",
                    id(i, j),
                    id(i + 1, j + 1),
                    id(i, j + 1)
                ));
            }
        }
        let (left_tag, right_tag) = if half == 0 { (4, 0) } else { (14, 2) };
        for j in 0..n {
            elements.push(format!("1 2 {left_tag} 1 {} {}", id(0, j), id(0, j + 1)));
            if right_tag != 0 {
                elements.push(format!("1 2 {right_tag} 1 {} {}", id(n, j), id(n, j + 1)));
            }
        }
    }
    let mut s = String::from(
        "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$PhysicalNames\n4\n1 2 \"right\"\n1 4 \"left\"\n\
         1 14 \"seam\"\n2 10 \"tissue\"\n$EndPhysicalNames\n",
    );
    s.push_str(&format!("$Nodes\n{}\n", nodes.len()));
    for (k, p) in nodes.iter().enumerate() {
        s.push_str(&format!("{} {} {} 0\n", k + 1, p[0], p[1]));
    }
    s.push_str(&format!("$EndNodes\n$Elements\n{}\n", elements.len()));
    for (k, e) in elements.iter().enumerate() {
        s.push_str(&format!("{} {e}\n", k + 1));
    }
    s.push_str("$EndElements\n");
    s
}

/// Goal: a mesh in two pieces that touch without being glued (nodes 1e-6 apart) is refused
/// with the pieces and the seam's positions in the file's terms (exit 2); allowed by
/// `mesh.allow_unglued`, the wave stops at the seam as the model says it must; with mechanics
/// the piece without constraints is named instead of a singular saddle-point matrix.
#[test]
fn meshes_in_several_pieces_are_refused_unless_allowed() {
    let tmp = tempfile::tempdir().unwrap();
    write(tmp.path(), "halves.msh", &two_halves_msh(10, 1e-6));
    let ep = "[mesh]\nfile = \"halves.msh\"\n[time]\ndt = 0.05\nt_end = 40.0\n\
              [[stimulus]]\nkind = \"initial\"\nregion = { shape = \"half-plane\", point = [1.5, 0.0], normal = [1.0, 0.0] }\n\
              [[probe]]\nname = \"L\"\nposition = [8.0, 5.0]\n[[probe]]\nname = \"R\"\nposition = [12.0, 5.0]\n";
    let p = write(tmp.path(), "ep.toml", ep);
    let o = mefsim(&["check", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let msg = stderr(&o);
    for needle in [
        "halves.msh",
        "the mesh is in 2 pieces that share no node (piece 1: 200 triangles, 121 nodes, in [0, 0]–[10, 10], node tag 1 (line 13); piece 2: 200 triangles, 121 nodes, in [10.000001, 0]–[20.000000999999997, 10], node tag 122 (line 134))",
        "11 pair(s) of boundary nodes nearly coincide",
        "node tag 11 (line 23) at (10, 0) and node tag 122 (line 134) at distance 1.000e-6",
        "mesh.allow_unglued = true",
    ] {
        assert!(msg.contains(needle), "missing {needle:?} in {msg}");
    }

    let out = tmp.path().join("ep");
    let o = mefsim(&[
        "run",
        p.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "-q",
        "--set",
        "mesh.allow_unglued=true",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(s["probes"]["L"]["activation_time"].is_number(), "{s}");
    assert!(s["probes"]["R"]["activation_time"].is_null(), "{s}");
    let source = s["mesh"]["source"].as_str().unwrap_or_default();
    assert!(
        source.ends_with(
            "2 piece(s) and 11 unglued seam node pair(s), allowed by mesh.allow_unglued"
        ),
        "{s}"
    );

    let mech = "[scenario]\nmodel = \"mechanics\"\n[mesh]\nfile = \"halves.msh\"\nallow_unglued = true\n\
                [mechanics]\nload_steps = 1\n\
                [[mechanics.boundary]]\ntag = 4\ntype = \"clamped\"\n\
                [[mechanics.boundary]]\ntag = 2\ntype = \"displacement\"\ncomponent = \"x\"\nvalue = 1.0\n";
    let p = write(tmp.path(), "mech.toml", mech);
    let o = mefsim(&["check", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("the boundary conditions leave a rigid-body translation in y free on piece 2 of 2 of the mesh (in [10.000001, 0]–[20.000000999999997, 10]; each piece needs its own constraints)"),
        "{}",
        stderr(&o)
    );
    let glued = mech.replace(
        "value = 1.0\n",
        "value = 1.0\n[[mechanics.boundary]]\ntag = 14\ntype = \"clamped\"\n",
    );
    let p = write(tmp.path(), "mech2.toml", &glued);
    let o = mefsim(&["check", p.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// In a batch job (stderr not a terminal, as here) a run without `-q` logs its progress: one
/// line at every tenth of the run, the last at 100 %, each with the time, steps/s and the ETA;
/// `-q` keeps it quiet.
#[test]
fn batch_runs_log_their_progress() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = crate::common::scenario("target-pattern-rest.toml");
    let out = tmp.path().join("log");
    let args = [
        "run",
        sc.as_str(),
        "--out",
        out.to_str().unwrap(),
        "--set",
        "mesh.h=5",
        "--set",
        "time.t_end=10",
        "--set",
        "output.png_every=0",
        "--set",
        "output.vtu_every=0",
    ];
    let o = mefsim(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let e = stderr(&o);
    let lines: Vec<&str> = e
        .lines()
        .filter(|l| l.starts_with("mefsim: t = "))
        .collect();
    assert_eq!(lines.len(), 10, "{e}");
    assert!(
        lines[0].contains("t = 1.00 of 10.00 (10.0 %), step 50 of 500"),
        "{e}"
    );
    assert!(
        lines[9].contains("(100.0 %)") && lines[9].contains("steps/s") && lines[9].contains("eta"),
        "{e}"
    );
    let quiet = tmp.path().join("quiet");
    let mut q: Vec<&str> = args.to_vec();
    q[3] = quiet.to_str().unwrap();
    q.push("-q");
    let o = mefsim(&q);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("mefsim: t = "), "{}", stderr(&o));
}

/// Goal: `analysis.stop_when_probes_activated` ends the run at the step in which the last
/// probe activates: the probes' activation times and the CVs are bitwise those of the run to
/// t_end (an activation time is final once the crossing is seen), time.t_end is the time
/// reached (within one step of the last probe's activation), the probe table ends there; and
/// without probes the key is refused (exit 2).
#[test]
fn a_run_stops_when_every_probe_has_activated() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario("target-pattern-rest.toml");
    let run = |name: &str, stop: bool| -> serde_json::Value {
        let out = tmp.path().join(name);
        let key = format!("analysis.stop_when_probes_activated={stop}");
        let o = mefsim(&[
            "run",
            &sc,
            "--out",
            out.to_str().unwrap(),
            "-q",
            "--set",
            "mesh.h=4",
            "--set",
            "output.png_every=0",
            "--set",
            "output.vtu_every=0",
            "--set",
            &key,
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        crate::common::read_summary(&out)
    };
    let (full, stopped) = (run("full", false), run("stopped", true));
    assert_eq!(full["probes"], stopped["probes"]);
    assert_eq!(full["conduction_velocity"], stopped["conduction_velocity"]);
    let last = ["X0", "X1", "Y0", "Y1"]
        .map(|p| stopped["probes"][p]["activation_time"].as_f64().unwrap())
        .into_iter()
        .fold(0.0, f64::max);
    let t_end = stopped["time"]["t_end"].as_f64().unwrap();
    assert!(
        t_end >= last && t_end < last + 0.025 + 1e-9,
        "{t_end} after {last}"
    );
    assert_eq!(full["time"]["t_end"].as_f64(), Some(150.0));
    let rows = std::fs::read_to_string(tmp.path().join("stopped/probes.csv")).unwrap();
    let t_last: f64 = rows
        .lines()
        .last()
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        (t_last - t_end).abs() < 1e-9,
        "probe table ends at {t_last}, run at {t_end}"
    );
    crate::common::assert_refused(
        tmp.path(),
        "no-probes",
        "[time]\ndt = 0.05\nt_end = 10.0\n[analysis]\nstop_when_probes_activated = true\n",
        "analysis.stop_when_probes_activated = true needs at least one [[probe]]",
    );
}
