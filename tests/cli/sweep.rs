//! `mefsim sweep` over any scenario keys: a sweep over two keys that are not (D1, D2) runs,
//! merges and plots, and the documented GNU parallel recipe (one `--point` per job) gives the
//! single-process sweep's table bit for bit; listing, `--shard slurm` and bad sweep input.
//!
//! `.ci/run` installs GNU parallel and sets `MEFSIM_REQUIRE_PARALLEL=1`, which makes its
//! absence a failure; without it, a machine lacking `parallel` runs the recipe's points with
//! a plain loop of `--point` and says so on stderr.

use crate::common::{mefsim, stderr, write};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The bundled sweeps/sac-stretch.toml on a 2 x 2 grid (G_s ∈ {0, 0.1}, right-edge
/// displacement ∈ {0, 50}, i.e. no stretch and 20 %).
fn sac_stretch_sweep(dir: &Path) -> PathBuf {
    let root = env!("CARGO_MANIFEST_DIR");
    let text = std::fs::read_to_string(format!("{root}/sweeps/sac-stretch.toml")).unwrap();
    let text = text
        .replace("\"../scenarios/", &format!("\"{root}/scenarios/"))
        .replace("values = [0.0, 0.05, 0.1]", "values = [0.0, 0.1]")
        .replace("values = [0.0, 25.0, 50.0]", "values = [0.0, 50.0]");
    assert!(text.contains("[0.0, 0.1]") && text.contains("[0.0, 50.0]"));
    write(dir, "sac-stretch.toml", &text)
}

/// sweep.csv's rows without the wall-time column.
fn rows_without_wall_time(csv: &str) -> Vec<String> {
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let wall = header.iter().position(|h| *h == "wall_seconds").unwrap();
    csv.lines()
        .map(|l| {
            let mut cells: Vec<&str> = l.split(',').collect();
            cells.remove(wall);
            cells.join(",")
        })
        .collect()
}

/// The GNU parallel recipe of docs/cluster.md (the block after its marker comment).
fn parallel_recipe() -> String {
    let doc =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/cluster.md")).unwrap();
    let start = doc
        .find("<!-- gnu-parallel recipe -->")
        .expect("the recipe's marker");
    let block = &doc[start..];
    let open = block.find("```sh\n").unwrap() + 6;
    let close = open + block[open..].find("```").unwrap();
    block[open..close].to_string()
}

fn has_parallel() -> bool {
    Command::new("parallel")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Goal: a sweep over two keys other than (D1, D2) (the SAC conductance and the stretch of
/// the slab) runs, merges into one column per key and plots its map; every recorded fibre
/// stretch is the prescribed one (a homogeneous uniaxial stretch: λ = 1 + 50/250 exactly,
/// to round-off 1e-9); and the documented GNU parallel recipe, one point per job, resumed
/// from its job log, merges into the same table bit for bit (wall times aside).
#[test]
fn a_sweep_over_other_keys_runs_merges_plots_and_splits_over_gnu_parallel() {
    let tmp = tempfile::tempdir().unwrap();
    let file = sac_stretch_sweep(tmp.path());
    let f = file.to_str().unwrap();
    let o = mefsim(&["sweep", f, "--list"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let listing = String::from_utf8_lossy(&o.stdout).to_string();
    assert_eq!(
        listing.lines().collect::<Vec<_>>(),
        [
            "index,sac.g_s,mechanics.boundary.1.value",
            "0,0,0",
            "1,0.1,0",
            "2,0,50",
            "3,0.1,50"
        ]
    );
    let single = tmp.path().join("single");
    let o = mefsim(&["sweep", f, "--out", single.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("4 of 4 points have results (4 with a CV ratio)"),
        "{stdout}"
    );
    assert!(stdout.contains("picture ->"), "{stdout}");
    let png = std::fs::read(single.join("sweep.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let csv = std::fs::read_to_string(single.join("sweep.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert_eq!(
        header[..7],
        [
            "index",
            "sac.g_s",
            "mechanics.boundary.1.value",
            "status",
            "cv_x",
            "cv_y",
            "ratio"
        ]
    );
    let stretch_col = header
        .iter()
        .position(|h| *h == "stretch_activated_current.final_fibre_stretch_range.1")
        .unwrap();
    for line in csv.lines().skip(1) {
        let c: Vec<&str> = line.split(',').collect();
        assert_eq!(c[3], "completed", "{line}");
        assert!(c[4].parse::<f64>().unwrap() > 0.5, "{line}");
        let (g_s, u) = (c[1].parse::<f64>().unwrap(), c[2].parse::<f64>().unwrap());
        if g_s == 0.0 {
            // No current, no SAC section in summary.json: an empty cell.
            assert_eq!(c[stretch_col], "", "{line}");
        } else {
            let lambda: f64 = c[stretch_col].parse().unwrap();
            assert!((lambda - (1.0 + u / 250.0)).abs() < 1e-9, "{line}");
        }
    }
    // The recipe, as documented, with this build's binary as `mefsim`.
    let split = tmp.path().join("split");
    let recipe = parallel_recipe();
    let script = if has_parallel() {
        recipe.clone()
    } else {
        assert!(
            std::env::var_os("MEFSIM_REQUIRE_PARALLEL").is_none(),
            "MEFSIM_REQUIRE_PARALLEL is set but GNU parallel is not installed"
        );
        eprintln!("sweep: GNU parallel not installed; the recipe's points run in a loop");
        "mefsim sweep \"$SWEEP\" --list | tail -n +2 | cut -d, -f1 | while read k; do mefsim sweep \"$SWEEP\" --out \"$OUT\" --point \"$k\"; done\nmefsim sweep \"$SWEEP\" --out \"$OUT\" --merge\n".to_string()
    };
    let bin_dir = Path::new(env!("CARGO_BIN_EXE_mefsim")).parent().unwrap();
    let path = format!(
        "{}:{}",
        bin_dir.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let run_recipe = |script: &str| {
        Command::new("bash")
            .args(["-euo", "pipefail", "-c", script])
            .env("PATH", &path)
            .env("SWEEP", f)
            .env("OUT", &split)
            .env("JOBS", "2")
            .output()
            .unwrap()
    };
    let o = run_recipe(&script);
    assert!(o.status.success(), "{}\n{}", recipe, stderr(&o));
    let merged = std::fs::read_to_string(split.join("sweep.csv")).unwrap();
    assert_eq!(
        rows_without_wall_time(&merged),
        rows_without_wall_time(&csv)
    );
    if has_parallel() {
        // Resumed: the job log has every point, so nothing runs again.
        let log = std::fs::read_to_string(split.join("parallel.log")).unwrap();
        assert_eq!(log.lines().count(), 5, "{log}");
        let o = run_recipe(&script);
        assert!(o.status.success(), "{}", stderr(&o));
        let again = std::fs::read_to_string(split.join("parallel.log")).unwrap();
        assert_eq!(again, log);
    }
}

/// Goal: `--shard slurm` takes the shard from the array task relative to its first id, so
/// that `--array=1-5` keeps shard 0 (id 1) and its last task is shard 4/5, evenly stepped
/// arrays map onto consecutive shards, and outside an array (or with an id the array cannot
/// have) it is an input error naming the variable.
#[test]
fn shard_slurm_counts_from_the_first_array_task() {
    let tmp = tempfile::tempdir().unwrap();
    let file = sac_stretch_sweep(tmp.path());
    let f = file.to_str().unwrap();
    let out = tmp.path().join("o");
    let shard = |vars: &[(&str, &str)]| {
        let mut c = crate::common::bin();
        c.args([
            "sweep",
            f,
            "--out",
            out.to_str().unwrap(),
            "--shard",
            "slurm",
        ]);
        for v in [
            "SLURM_ARRAY_TASK_ID",
            "SLURM_ARRAY_TASK_MIN",
            "SLURM_ARRAY_TASK_COUNT",
            "SLURM_ARRAY_TASK_STEP",
        ] {
            c.env_remove(v);
        }
        c.envs(vars.iter().copied()).output().unwrap()
    };
    // Shards 4/5 and 5/6 of a 4-point design hold no point: nothing runs.
    for (vars, want) in [
        (
            vec![
                ("SLURM_ARRAY_TASK_ID", "5"),
                ("SLURM_ARRAY_TASK_MIN", "1"),
                ("SLURM_ARRAY_TASK_COUNT", "5"),
            ],
            "shard 4/5: ran 0 points",
        ),
        (
            vec![
                ("SLURM_ARRAY_TASK_ID", "10"),
                ("SLURM_ARRAY_TASK_MIN", "0"),
                ("SLURM_ARRAY_TASK_STEP", "2"),
                ("SLURM_ARRAY_TASK_COUNT", "6"),
            ],
            "shard 5/6: ran 0 points",
        ),
    ] {
        let o = shard(&vars);
        assert!(o.status.success(), "{vars:?}: {}", stderr(&o));
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(stdout.contains(want), "{vars:?}: {stdout}");
    }
    for (vars, want) in [
        (vec![], "SLURM_ARRAY_TASK_ID is not set"),
        (
            vec![
                ("SLURM_ARRAY_TASK_ID", "6"),
                ("SLURM_ARRAY_TASK_MIN", "1"),
                ("SLURM_ARRAY_TASK_COUNT", "5"),
            ],
            "task 6 is not one of the 5 tasks",
        ),
        (
            vec![
                ("SLURM_ARRAY_TASK_ID", "x"),
                ("SLURM_ARRAY_TASK_MIN", "1"),
                ("SLURM_ARRAY_TASK_COUNT", "5"),
            ],
            "SLURM_ARRAY_TASK_ID = `x`",
        ),
    ] {
        let o = shard(&vars);
        assert_eq!(o.status.code(), Some(2), "{vars:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(want), "{vars:?}: {}", stderr(&o));
    }
}

/// Goal: a malformed sweep file, a point the scenario refuses, a point outside the design and
/// a folder holding another sweep's results are input errors (exit 2) naming what is wrong,
/// before anything runs.
#[test]
fn bad_sweep_input_is_refused_naming_the_key() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = format!(
        "{}/scenarios/target-pattern-stretched.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let head = format!("scenario = \"{scenario}\"\n");
    let param = |key: &str, rest: &str| format!("[[parameter]]\nkey = \"{key}\"\n{rest}\n");
    let cases: Vec<(String, &str)> = vec![
        (
            format!("{head}d1 = {{ from = -0.1, to = 0.1, steps = 3 }}\n"),
            "[[parameter]] tables",
        ),
        (head.clone(), "0 [[parameter]] sections"),
        (
            format!(
                "{head}plot = \"speed\"\n{}",
                param("sac.g_s", "values = [0.0]")
            ),
            "plot = \"speed\"",
        ),
        (
            format!(
                "{head}record = [\"probes..x\"]\n{}",
                param("sac.g_s", "values = [0.0]")
            ),
            "record `probes..x`",
        ),
        (
            format!(
                "{head}{}",
                param(
                    "sac.g_s",
                    "from = -1.0\nto = 1.0\nsteps = 3\nscale = \"log\""
                )
            ),
            "from > 0",
        ),
        (
            format!("{head}{}", param("sac.nope", "values = [0.0]")),
            "nope",
        ),
        (
            format!("{head}{}", param("mesh.h", "values = [5.0, -1.0]")),
            "point 1 (mesh.h = -1)",
        ),
        (
            format!(
                "{head}design = \"halton\"\n{}",
                param("sac.g_s", "from = 0.0\nto = 1.0")
            ),
            "needs points = N",
        ),
    ];
    for (k, (text, want)) in cases.iter().enumerate() {
        let file = write(tmp.path(), &format!("bad{k}.toml"), text);
        let o = mefsim(&["sweep", file.to_str().unwrap(), "--list"]);
        assert_eq!(o.status.code(), Some(2), "case {k}: {}", stderr(&o));
        assert!(stderr(&o).contains(want), "case {k}: {}", stderr(&o));
    }
    let file = sac_stretch_sweep(tmp.path());
    let f = file.to_str().unwrap();
    let out = tmp.path().join("o");
    let o = mefsim(&["sweep", f, "--out", out.to_str().unwrap(), "--point", "4"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("point 4 does not exist: the sweep has points 0..=3"),
        "{}",
        stderr(&o)
    );
    // A result of another design (point 0 with other values) is not silently kept.
    std::fs::create_dir_all(out.join("results")).unwrap();
    let other = serde_json::json!({
        "index": 0, "values": [0.5, 0.0], "status": "completed", "reason": null,
        "cv_x": 1.0, "cv_y": 1.0, "ratio": 1.0, "recorded": [null, null], "wall_seconds": 1.0
    });
    std::fs::write(out.join("results/0.json"), other.to_string()).unwrap();
    for args in [vec!["--point", "0"], vec!["--merge"]] {
        let mut a = vec!["sweep", f, "--out", out.to_str().unwrap()];
        a.extend(args.iter().copied());
        let o = mefsim(&a);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("holds another sweep"),
            "{args:?}: {}",
            stderr(&o)
        );
    }
    let o = mefsim(&["sweep", f, "--merge", "--point", "1"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

/// Goal: a sweep's start removes what interrupted writes left in `OUT` and `OUT/results` (a
/// killed merge's `.sweep.csv.….tmp`, a killed point's `.<k>.json.….tmp`) once they are old
/// enough to be stale (10 minutes: a result is written in milliseconds), and keeps a younger
/// one, which may be another shard's write in progress into the same folder. `--point 0` with
/// point 0's result in place runs nothing, so only the start's clean-up acts.
#[test]
fn a_sweep_start_removes_stale_temporaries_but_not_a_shards_write_in_progress() {
    let tmp = tempfile::tempdir().unwrap();
    let file = sac_stretch_sweep(tmp.path());
    let out = tmp.path().join("o");
    let results = out.join("results");
    std::fs::create_dir_all(&results).unwrap();
    let done = serde_json::json!({
        "index": 0, "values": [0.0, 0.0], "status": "completed", "reason": null,
        "cv_x": 1.0, "cv_y": 1.0, "ratio": 1.0, "recorded": [null, null], "wall_seconds": 1.0
    });
    std::fs::write(results.join("0.json"), done.to_string()).unwrap();
    let an_hour_ago = std::time::SystemTime::now() - std::time::Duration::from_secs(3600);
    let plant = |p: PathBuf, old: bool| {
        std::fs::write(&p, b"half a file").unwrap();
        if old {
            let f = std::fs::File::options().write(true).open(&p).unwrap();
            f.set_modified(an_hour_ago).unwrap();
        }
        p
    };
    let stale = [
        plant(out.join(".sweep.csv.k1lled.tmp"), true),
        plant(results.join(".1.json.k1lled.tmp"), true),
    ];
    let in_progress = plant(results.join(".2.json.wr1tng.tmp"), false);
    let o = mefsim(&[
        "sweep",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--point",
        "0",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("point 0 of 4: already done"), "{stdout}");
    for p in &stale {
        assert!(!p.exists(), "{} is left", p.display());
    }
    assert!(in_progress.exists(), "a write in progress was removed");
    assert!(results.join("0.json").exists());
}
