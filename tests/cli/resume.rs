//! Checkpoints, restart and determinism as a user meets them: a run killed by SIGKILL (at an arbitrary
//! instant, and half-way through writing a checkpoint) and continued with `mefsim run --resume`
//! gives outputs bitwise identical to those of an uninterrupted run (VTU, PVD, PNG, probes.csv,
//! coupling.csv, tips.csv, and summary.json apart from its wall-clock fields); the tables of the
//! killed run end with a whole line; a damaged newest checkpoint is skipped for the one before;
//! a resume with another scenario is refused; a previous run's folder is not overwritten
//! without `--force`.
//!
//! The runs are small (h = 4–5, Δt = 0.05, a few seconds each) but use the bundled spiral
//! scenarios, with tips, probes and (for pacing) the staggered mechanics, so every piece of
//! checkpointed state is exercised.

use crate::common::{
    assert_no_temporaries, assert_same_outputs, bin, mefsim, scenario, snapshot, stderr,
    strip_wall_clock, RUN_OUTPUT_FOLDERS,
};
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

/// The spiral scenario at h = 4, Δt = 0.05 to t = 300 (6,000 steps, tips from t = 250),
/// checkpoints every 20 time units.
const SPIRAL: [&str; 12] = [
    "--set",
    "mesh.h=4",
    "--set",
    "time.dt=0.05",
    "--set",
    "time.t_end=300",
    "--set",
    "checkpoint.every=20",
    "--set",
    "output.png_width=128",
    "--set",
    "output.vtu_every=20",
];

fn run_args<'a>(sc: &'a str, out: &'a Path, extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec!["run", sc, "--out", out.to_str().unwrap(), "-q"];
    a.extend_from_slice(extra);
    a
}

/// Starts a run and SIGKILLs it once `min_checkpoints` checkpoints exist (plus `extra` of wall
/// time, so the kill lands between checkpoints at no particular step).
fn kill_after_checkpoints(args: &[&str], dir: &Path, min_checkpoints: usize, extra: Duration) {
    let mut child = bin()
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let ck = dir.join("checkpoints");
    loop {
        let n = std::fs::read_dir(&ck)
            .map(|r| {
                r.flatten()
                    .filter(|e| e.file_name().to_string_lossy().ends_with(".bin"))
                    .count()
            })
            .unwrap_or(0);
        if n >= min_checkpoints {
            break;
        }
        if let Ok(Some(status)) = child.try_wait() {
            panic!("the run ended ({status}) before {min_checkpoints} checkpoints");
        }
        assert!(start.elapsed() < Duration::from_secs(120), "no checkpoint");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(extra);
    child.kill().unwrap(); // SIGKILL on Unix
    let status = child.wait().unwrap();
    assert!(
        !status.success(),
        "the run was killed, not finished: {status}"
    );
}

/// The folders of a run's outputs that a resume clears of interrupted writes.
/// Puts a stale temporary file of an interrupted write, `.x.tmp`, into each of `folders` of
/// `dir` (creating the folder: an empty one is not part of [`snapshot`]).
fn plant_interrupted_writes(dir: &Path, folders: &[&str]) {
    for sub in folders {
        let d = dir.join(sub);
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join(".x.tmp"), b"half a file").unwrap();
    }
}

fn assert_tables_end_with_whole_lines(dir: &Path) {
    for t in ["probes.csv", "tips.csv", "coupling.csv"] {
        let p = dir.join(t);
        if let Ok(b) = std::fs::read(&p) {
            assert!(
                b.is_empty() || b.ends_with(b"\n"),
                "{t} of the killed run ends mid-line"
            );
        }
    }
    let pvd = std::fs::read_to_string(dir.join("state.pvd")).unwrap();
    assert!(pvd.trim_end().ends_with("</VTKFile>"), "state.pvd is whole");
}

/// Goal: SIGKILL at an arbitrary instant, then `--resume`, reproduces the uninterrupted run
/// bitwise (electrophysiology with tips and probes).
#[test]
fn killed_spiral_run_resumes_bitwise() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario("spiral-s1s2.toml");
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let o = mefsim(&run_args(&sc, &a, &SPIRAL));
    assert!(o.status.success(), "{}", stderr(&o));
    kill_after_checkpoints(
        &run_args(&sc, &b, &SPIRAL),
        &b,
        2,
        Duration::from_millis(150),
    );
    assert_tables_end_with_whole_lines(&b);
    let mut args = run_args(&sc, &b, &SPIRAL);
    args.push("--resume");
    let o = mefsim(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("resuming from"), "{}", stderr(&o));
    assert_same_outputs(&a, &b);
    // A second --resume of the finished run starts again from its last checkpoint and ends
    // with the same outputs (no duplicated rows or PVD entries).
    let o = mefsim(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_same_outputs(&a, &b);
}

/// Goal: one writer per output folder. While a run writes into a folder, a second run, a
/// `--resume` and a `--force` into it are refused with exit 2, naming the holder's PID, and
/// leave its outputs alone; once the holder is SIGKILLed, its stale lock file does not block
/// `--resume`, which completes the run as if uninterrupted.
#[test]
fn a_second_writer_is_refused_and_a_killed_holder_does_not_block() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario("spiral-s1s2.toml");
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let o = mefsim(&run_args(&sc, &a, &SPIRAL));
    assert!(o.status.success(), "{}", stderr(&o));
    let mut holder = bin()
        .args(run_args(&sc, &b, &SPIRAL))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while !b.join("checkpoints").exists() {
        assert!(start.elapsed() < Duration::from_secs(120), "no checkpoint");
        assert!(holder.try_wait().unwrap().is_none(), "the run ended early");
        std::thread::sleep(Duration::from_millis(20));
    }
    let pid = holder.id().to_string();
    for extra in [&[][..], &["--resume"][..], &["--force"][..]] {
        let mut args = run_args(&sc, &b, &SPIRAL);
        args.extend_from_slice(extra);
        let o = mefsim(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(
            err.contains(&format!("another mefsim (PID {pid}) is writing into it")),
            "{extra:?}: {err}"
        );
    }
    assert!(
        holder.try_wait().unwrap().is_none(),
        "the holder kept running"
    );
    holder.kill().unwrap();
    assert!(!holder.wait().unwrap().success());
    assert!(
        b.join(".mefsim.lock").exists(),
        "a killed holder leaves its lock file"
    );
    let mut args = run_args(&sc, &b, &SPIRAL);
    args.push("--resume");
    let o = mefsim(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        !b.join(".mefsim.lock").exists(),
        "a finished run removes its lock file"
    );
    assert_same_outputs(&a, &b);
}

/// Goal: the same for the coupled electromechanics (staggered mechanics of the pacing scenario:
/// mechanics state, diffusion field, displacement, coupling.csv), SIGKILLed half-way through
/// its 4th checkpoint write (a fault hook stops the write there and waits for the kill): a
/// partial temporary file and no new checkpoint are left.
#[test]
fn pacing_run_killed_mid_checkpoint_resumes_bitwise() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario("spiral-pacing.toml");
    let extra = PACING;
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let o = mefsim(&run_args(&sc, &a, &extra));
    assert!(o.status.success(), "{}", stderr(&o));
    // The fault hook stops the 4th checkpoint write half-way and waits there; SIGKILL it then.
    let mut child = bin()
        .args(run_args(&sc, &b, &extra))
        .env("MEFSIM_FAULT_STALL_IN_CHECKPOINT", "4")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let marker = b.join("checkpoints/.ckpt_000000000800.bin.stalled");
    let start = Instant::now();
    while !marker.exists() {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no stalled checkpoint"
        );
        assert!(child.try_wait().unwrap().is_none(), "the run ended early");
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap();
    assert!(!child.wait().unwrap().success());
    std::fs::remove_file(&marker).unwrap();
    let ck: Vec<String> = std::fs::read_dir(b.join("checkpoints"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        ck.iter().any(|n| n.ends_with(".tmp")),
        "a partial checkpoint is left: {ck:?}"
    );
    assert_tables_end_with_whole_lines(&b);
    let mut args = run_args(&sc, &b, &extra);
    args.push("--resume");
    let o = mefsim(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    // The newest complete checkpoint is the 3rd: t = 30.
    assert!(stderr(&o).contains("(t = 30)"), "{}", stderr(&o));
    assert_same_outputs(&a, &b);
    // The resume removed what the killed attempt left half-written.
    assert_no_temporaries(&b);
}

/// Goal: a damaged newest checkpoint is skipped with the reason and the one before is used; a
/// resume with another scenario (a changed --set) is refused with exit 2 and says why; a folder
/// with a previous run is refused without --force and overwritten with it; --resume without
/// checkpoints says so.
#[test]
fn damaged_or_foreign_checkpoints_and_previous_runs_are_handled() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario("spiral-s1s2.toml");
    let short = [
        "--set",
        "mesh.h=5",
        "--set",
        "time.dt=0.05",
        "--set",
        "time.t_end=100",
        "--set",
        "checkpoint.every=20",
        "--set",
        "checkpoint.keep=3",
        "--set",
        "output.png_width=128",
    ];
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let o = mefsim(&run_args(&sc, &a, &short));
    assert!(o.status.success(), "{}", stderr(&o));
    // Same run into b, then damage its newest checkpoint (t = 80) and resume.
    let o = mefsim(&run_args(&sc, &b, &short));
    assert!(o.status.success(), "{}", stderr(&o));
    let newest = b.join("checkpoints/ckpt_000000001600.bin");
    let mut bytes = std::fs::read(&newest).unwrap();
    let k = bytes.len() / 3;
    bytes[k] ^= 0xff;
    std::fs::write(&newest, bytes).unwrap();
    let mut args = run_args(&sc, &b, &short);
    args.push("--resume");
    let o = mefsim(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("checksum mismatch") && err.contains("(t = 60)"),
        "{err}"
    );
    assert_same_outputs(&a, &b);
    // Another scenario: refused, exit 2, nothing changed.
    let mut other = run_args(&sc, &b, &short);
    other.extend(["--set", "diffusion.d0=1.5", "--resume"]);
    let o = mefsim(&other);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("another scenario"), "{}", stderr(&o));
    assert_same_outputs(&a, &b);
    // A previous run's folder: refused without --force (exit 2, outputs intact), then --force.
    let o = mefsim(&run_args(&sc, &b, &short));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    assert_same_outputs(&a, &b);
    let mut force = run_args(&sc, &b, &short);
    force.push("--force");
    let o = mefsim(&force);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_same_outputs(&a, &b);
    // --resume with --force is a contradiction; a quasi-static mechanics run has no
    // checkpoints to resume.
    let mut both = run_args(&sc, &b, &short);
    both.extend(["--resume", "--force"]);
    let o = mefsim(&both);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("cannot be used with"), "{}", stderr(&o));
    let mech = scenario("uniaxial-stretch.toml");
    let m = tmp.path().join("m");
    let mut margs = run_args(&mech, &m, &[]);
    margs.push("--resume");
    let o = mefsim(&margs);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("without checkpoints"), "{}", stderr(&o));
    // No checkpoints at all.
    let c = tmp.path().join("c");
    let mut none = run_args(&sc, &c, &short);
    none.push("--resume");
    let o = mefsim(&none);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("no usable checkpoint"),
        "{}",
        stderr(&o)
    );
}

/// Goal: a checkpoint written by another checkpoint format (here version 2, the layout
/// before the mechanics' Newton work was counted) is never misread: `--resume` refuses it
/// naming both format versions and exits 2, and the outputs of the run stay as they were.
#[test]
fn checkpoints_of_another_format_are_refused_naming_both_versions() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario("spiral-s1s2.toml");
    let a = tmp.path().join("a");
    let short = [
        "--set",
        "mesh.h=5",
        "--set",
        "time.dt=0.05",
        "--set",
        "time.t_end=80",
        "--set",
        "checkpoint.every=20",
        "--set",
        "output.png_width=64",
    ];
    let o = mefsim(&run_args(&sc, &a, &short));
    assert!(o.status.success(), "{}", stderr(&o));
    // Every checkpoint of the run made a version-2 file: bytes 8..12 hold the format.
    let ck = a.join("checkpoints");
    for e in std::fs::read_dir(&ck).unwrap().flatten() {
        let mut b = std::fs::read(e.path()).unwrap();
        b[8..12].copy_from_slice(&2u32.to_le_bytes());
        std::fs::write(e.path(), b).unwrap();
    }
    let before = snapshot(&a);
    let mut args = run_args(&sc, &a, &short);
    args.push("--resume");
    let o = mefsim(&args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("format version 2, this mefsim reads version 3"),
        "{err}"
    );
    assert!(err.contains("run without --resume"), "{err}");
    assert_eq!(before, snapshot(&a), "the outputs are untouched");
}

/// Goal: the same scenario gives bitwise the same outputs with 1 and 2 threads (the parallel
/// dot products sum per-chunk partials in index order; everything else in parallel is
/// elementwise). Electromechanics, so the EP CG, the assembly, the transfers and the mechanics
/// direct solver are all covered.
#[test]
fn one_and_two_threads_give_bitwise_identical_outputs() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario("spiral-pacing.toml");
    let extra = [
        "--set",
        "mesh.h=5",
        "--set",
        "mechanics.mesh_h=12.5",
        "--set",
        "time.dt=0.05",
        "--set",
        "time.t_end=130",
        "--set",
        "tips.from=100",
        "--set",
        "output.png_width=128",
    ];
    let mut dirs = Vec::new();
    for threads in ["1", "2"] {
        let d = tmp.path().join(format!("t{threads}"));
        let o = bin()
            .args(run_args(&sc, &d, &extra))
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        dirs.push(d);
    }
    assert_same_outputs(&dirs[0], &dirs[1]);
}

/// Goal: `run_or_resume` (what `sweep` and `reproduce` use per run) starts afresh without a
/// checkpoint, continues from one of the same scenario (here a finished run, redone from its
/// last checkpoint: the same outputs), and overwrites a folder whose checkpoints belong to
/// another scenario.
#[test]
fn run_or_resume_continues_or_starts_afresh() {
    use mefsim::io::config::Scenario;
    use mefsim::sim::driver::TimeSummary;
    use mefsim::sim::scenario::{run_or_resume, RunOptions};
    let tmp = tempfile::tempdir().unwrap();
    let load = |extra: &[&str]| {
        let mut o: Vec<String> = [
            "mesh.h=5",
            "time.dt=0.05",
            "time.t_end=100",
            "checkpoint.every=20",
            "output.png_width=64",
        ]
        .map(String::from)
        .to_vec();
        o.extend(extra.iter().map(|x| x.to_string()));
        Scenario::load(Path::new(&scenario("spiral-s1s2.toml")), &o).unwrap()
    };
    let opts = |d: &Path| RunOptions {
        out_dir: d.to_path_buf(),
        ..RunOptions::default()
    };
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let s = load(&[]);
    let first = run_or_resume(&s, &opts(&a)).unwrap();
    assert_eq!(first.get::<String>("status").unwrap(), "completed");
    // b: another scenario's run first, then this scenario: a fresh run over it.
    run_or_resume(&load(&["diffusion.d0=1.2"]), &opts(&b)).unwrap();
    run_or_resume(&s, &opts(&b)).unwrap();
    assert_same_outputs(&a, &b);
    // b again: resumed from its last checkpoint (t = 80), the same outputs once more.
    let again = run_or_resume(&s, &opts(&b)).unwrap();
    let steps = |s: &mefsim::sim::Summary| s.get::<TimeSummary>("time").unwrap().steps;
    assert_eq!(steps(&again), steps(&first));
    assert_same_outputs(&a, &b);
}

/// Goal: a numerical fault leaves the last converged state checkpointed. The pacing scenario
/// with the right edge pushed 300 to the left (through the body) inverts elements at t = 111,
/// in the mechanics update after a time step: the run stops with exit 6, naming time, element
/// and J, and writes a checkpoint of the state before that step (t = 110.95, mechanics as last
/// converged). `--resume` from it repeats that one step and meets the same fault with the
/// same message, and the outputs it leaves are bitwise those of the first attempt, but for
/// `coupling.newton_work`: the first attempt had the factorisation kept from the updates before
/// it, the repeated one starts without (as every resume does), so the two count their
/// factorisations and refinement steps differently (the Newton iterations are the same).
#[test]
fn a_fault_leaves_the_last_converged_state_checkpointed() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario("spiral-pacing.toml");
    let extra = [
        "--set",
        "mesh.h=5",
        "--set",
        "mechanics.mesh_h=25",
        "--set",
        "time.dt=0.05",
        "--set",
        "time.t_end=150",
        "--set",
        "checkpoint.every=50",
        "--set",
        "mechanics.boundary.1.amplitude=-300",
        "--set",
        "output.png_width=128",
    ];
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let o = mefsim(&run_args(&sc, &a, &extra));
    assert_eq!(o.status.code(), Some(6), "{}", stderr(&o));
    let first = stderr(&o);
    assert!(
        first.contains("inverted at t = 111") && first.contains("EP element"),
        "{first}"
    );
    assert!(
        a.join("checkpoints/ckpt_000000002219.bin").exists(),
        "{first}"
    );
    // Copy the failed run and resume the copy.
    std::fs::create_dir_all(&b).unwrap();
    for (rel, bytes) in snapshot(&a) {
        let p = b.join(&rel);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, bytes).unwrap();
    }
    std::fs::create_dir_all(b.join("checkpoints")).unwrap();
    std::fs::copy(
        a.join("checkpoints/ckpt_000000002219.bin"),
        b.join("checkpoints/ckpt_000000002219.bin"),
    )
    .unwrap();
    std::fs::copy(a.join("summary.json"), b.join("summary.json")).unwrap();
    let mut args = run_args(&sc, &b, &extra);
    args.push("--resume");
    let o = mefsim(&args);
    assert_eq!(o.status.code(), Some(6), "{}", stderr(&o));
    let again = stderr(&o);
    assert!(again.contains("(t = 110.95)"), "{again}");
    let msg = |s: &str| {
        s.lines()
            .find(|l| l.starts_with("error:"))
            .map(str::to_owned)
    };
    assert_eq!(msg(&first), msg(&again));
    let others = |d: &Path| -> Vec<(PathBuf, Vec<u8>)> {
        let mut s = snapshot(d);
        s.retain(|(p, _)| p != Path::new("summary.json"));
        s
    };
    assert!(
        others(&a) == others(&b),
        "outputs other than summary.json differ"
    );
    let summary = |d: &Path| {
        let text = std::fs::read_to_string(d.join("summary.json")).unwrap();
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        strip_wall_clock(&mut v);
        let work = v["coupling"].as_object_mut().unwrap().remove("newton_work");
        assert!(work.is_some(), "{text}");
        v
    };
    assert_eq!(summary(&a), summary(&b));
}

/// Goal: the mixed-primal mechanics keeps a factorisation across coupled updates; the runner
/// drops it at every checkpoint and after a restore, so a SIGKILLed and resumed electro-
/// mechanics run with `mechanics.formulation = "mixed-primal"` is still bitwise identical to
/// the uninterrupted one (without the drop the first update after the resume differs in the
/// last bits, seen in probes.csv from t = 45.5 on).
#[test]
fn killed_mixed_primal_electromechanics_resumes_bitwise() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario("target-pattern-stretched.toml");
    let extra = [
        "--set",
        "mechanics.formulation=mixed-primal",
        "--set",
        "mesh.h=5",
        "--set",
        "mechanics.mesh_h=12.5",
        "--set",
        "time.dt=0.05",
        "--set",
        "time.t_end=80",
        "--set",
        "checkpoint.every=20",
        "--set",
        "output.png_every=0",
        "--set",
        "diffusion.d1=-0.25",
        "--set",
        "diffusion.d2=0.25",
    ];
    killed_run_resumes_bitwise(&sc, &tmp.path().join("a"), &tmp.path().join("b"), &extra);
}

/// The stretched target pattern coupled with SAD (D1 = 0.02) and the stretch-activated
/// current (G_s = 0.1) under the fibre active stress (the node stretches change at every
/// update): EP h = 5, mechanics h = 12.5, Δt = 0.05 to t = 80, checkpoints every 20.
const STRETCHED_SAC: [&str; 18] = [
    "--set",
    "mesh.h=5",
    "--set",
    "mechanics.mesh_h=12.5",
    "--set",
    "mechanics.active_stress=\"fibre\"",
    "--set",
    "time.dt=0.05",
    "--set",
    "time.t_end=80",
    "--set",
    "checkpoint.every=20",
    "--set",
    "output.png_every=0",
    "--set",
    "diffusion.d1=0.02",
    "--set",
    "sac.g_s=0.1",
];

/// The pacing scenario at EP h = 5, mechanics h = 25, Δt = 0.05 to t = 150 (3,000 steps, 50
/// mechanics updates, tips from t = 100), checkpoints every 10 time units.
const PACING: [&str; 14] = [
    "--set",
    "mesh.h=5",
    "--set",
    "mechanics.mesh_h=25",
    "--set",
    "time.dt=0.05",
    "--set",
    "time.t_end=150",
    "--set",
    "checkpoint.every=10",
    "--set",
    "tips.from=100",
    "--set",
    "output.png_width=128",
];

/// Runs `sc` with `extra` into `a` uninterrupted and into `b` killed after two checkpoints
/// and resumed; the two output folders must be bitwise identical. With maps on, a stale
/// `.x.tmp` of an interrupted write is put into every output folder, maps/ and png/maps/
/// included, before the resume, which must remove them all.
fn killed_run_resumes_bitwise(sc: &str, a: &Path, b: &Path, extra: &[&str]) {
    let o = mefsim(&run_args(sc, a, extra));
    assert!(o.status.success(), "{}", stderr(&o));
    kill_after_checkpoints(&run_args(sc, b, extra), b, 2, Duration::from_millis(100));
    if extra.contains(&"maps.enabled=true") {
        plant_interrupted_writes(b, &RUN_OUTPUT_FOLDERS);
    }
    let mut args = run_args(sc, b, extra);
    args.push("--resume");
    let o = mefsim(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("resuming from"), "{}", stderr(&o));
    assert_no_temporaries(b);
    assert_same_outputs(a, b);
}

/// Goal: a SIGKILLed and resumed run with the stretch-activated current (fibre active stress,
/// so the node stretches change at every update, and the fixed point) is bitwise identical to
/// the uninterrupted one: the stretches are recomputed from the restored mechanics state; so
/// are its maps (the positions at activation of a deforming body). The resume also removes a
/// stale temporary file from every output folder, maps/ and png/maps/ included.
#[test]
fn killed_run_with_stretch_activated_current_resumes_bitwise() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario("target-pattern-stretched.toml");
    let mut extra: Vec<&str> = STRETCHED_SAC.to_vec();
    // The paper's scheme (the SBDF2 and CNAB variants are in killed_two_step_runs_resume_bitwise).
    extra.extend([
        "--set",
        "maps.enabled=true",
        "--set",
        "time.scheme=\"semi-implicit\"",
    ]);
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    killed_run_resumes_bitwise(&sc, &a, &b, &extra);
    assert!(a.join("maps/beat_001.vtu").is_file());
    let vtu = std::fs::read(a.join("vtu/state_00000000.vtu")).unwrap();
    assert!(String::from_utf8_lossy(&vtu).contains("Name=\"fibre_stretch\""));
}

/// Goal: a SIGKILLed and resumed run of another ionic model (Fenton–Karma: the gates v and w in
/// the checkpoint by name, through S2) is bitwise identical to the uninterrupted one, and so
/// are its maps of two beats (open beats and their peaks in the checkpoint); stale temporary
/// files in the output folders, maps/ and png/maps/ included, are removed by the resume.
#[test]
fn killed_fenton_karma_run_resumes_bitwise() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario("spiral-fenton-karma.toml");
    let extra = [
        "--set",
        "mesh.h=1",
        "--set",
        "time.t_end=450",
        "--set",
        "checkpoint.every=100",
        "--set",
        "output.png_every=0",
        "--set",
        "output.vtu_every=150",
        "--set",
        "tips.from=400",
        "--set",
        "maps.enabled=true",
    ];
    let a = tmp.path().join("a");
    killed_run_resumes_bitwise(&sc, &a, &tmp.path().join("b"), &extra);
    assert!(a.join("maps/beat_002.vtu").is_file());
}

/// Goal: with the second-order schemes (SBDF2 and CNAB: one value of the previous step per
/// variable and node in the checkpoint, the operator M + ⅔Δt K or M + ½Δt K formed again on
/// resume) a SIGKILLed and resumed run is bitwise identical to the uninterrupted one, for
/// electrophysiology (the spiral) and for a coupled run with the stretch-activated current
/// (the operator reassembled from the restored stress).
#[test]
fn killed_two_step_runs_resume_bitwise() {
    let tmp = tempfile::tempdir().unwrap();
    for scheme in ["sbdf2", "cnab"] {
        let set = format!("time.scheme=\"{scheme}\"");
        let dir = |x: &str| tmp.path().join(format!("{scheme}-{x}"));
        let mut extra: Vec<&str> = SPIRAL.to_vec();
        extra.extend(["--set", &set]);
        let sc = scenario("spiral-s1s2.toml");
        killed_run_resumes_bitwise(&sc, &dir("a"), &dir("b"), &extra);
        let sc = scenario("target-pattern-stretched.toml");
        let mut extra: Vec<&str> = STRETCHED_SAC.to_vec();
        extra.extend(["--set", &set]);
        killed_run_resumes_bitwise(&sc, &dir("c"), &dir("d"), &extra);
    }
}

/// Goal: with the Taylor–Hood factorisation reused across Newton iterations and updates
/// (`mechanics.reuse_factorization`: each Newton system refined with the kept factor to the
/// inexact-Newton forcing term), mechanical pacing gives the outputs of the default (a new
/// factorisation and a solve to 10⁻¹⁰ per iteration) within the Newton tolerance both
/// converge to (the default 10⁻¹²): probes within 1e-10, the same Newton iterations on this
/// coarse mechanics mesh; and a SIGKILLed, resumed run is bitwise identical to the
/// uninterrupted one (a checkpoint drops the kept factorisation, as a resume starts without
/// one).
#[test]
fn reused_taylor_hood_factorisation_matches_and_resumes_bitwise() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario("spiral-pacing.toml");
    // Both converged to the default Newton tolerance (10⁻¹², not the scenario's 10⁻⁶), so that
    // their states differ by the linear solves' accuracy alone.
    let tight = ["--set", "mechanics.newton_abs_tol=1e-12"];
    let mut base: Vec<&str> = PACING.to_vec();
    base.extend(tight);
    base.extend(["--set", "mechanics.reuse_factorization=false"]);
    let mut reuse: Vec<&str> = PACING.to_vec();
    reuse.extend(tight);
    reuse.extend(["--set", "mechanics.reuse_factorization=true"]);
    let fresh = tmp.path().join("fresh");
    let o = mefsim(&run_args(&sc, &fresh, &base));
    assert!(o.status.success(), "{}", stderr(&o));
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    killed_run_resumes_bitwise(&sc, &a, &b, &reuse);
    let probes = |d: &Path| -> Vec<Vec<f64>> {
        std::fs::read_to_string(d.join("probes.csv"))
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
            .collect()
    };
    let (p, q) = (probes(&fresh), probes(&a));
    assert_eq!(p.len(), q.len());
    let worst = p
        .iter()
        .zip(&q)
        .flat_map(|(r, s)| r.iter().zip(s).map(|(x, y)| (x - y).abs()))
        .fold(0.0, f64::max);
    assert!(worst < 1e-10, "probes differ by {worst:e}");
    let newton = |d: &Path| -> serde_json::Value {
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap())
                .unwrap();
        s["coupling"]["newton_iterations"].clone()
    };
    assert_eq!(newton(&fresh), newton(&a));
}

/// Goal: with adaptive steps (`time.adaptive`: the sizes of the last steps, the chosen next
/// ones and the kept potentials Vⁿ⁻¹, Vⁿ⁻² in the checkpoint) a SIGKILLed and resumed run is
/// bitwise identical to the uninterrupted one: a target pattern whose quiescent phase takes
/// long steps (from t ≈ 170), killed after the checkpoints at t = 100 and 200, and a coupled
/// run on the stretched slab with the stretch-activated current (the stability cap follows
/// the stretch at every update; at G_s = 0.5 the current excites the whole stretched slab at
/// once, at t ≈ 4.6, which then recovers to rest), killed and resumed in the middle of its
/// long steps.
#[test]
fn killed_adaptive_runs_resume_bitwise() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario("target-pattern-rest.toml");
    let extra = [
        "--set",
        "mesh.h=5",
        "--set",
        "time.t_end=400",
        "--set",
        "time.scheme=\"sbdf2\"",
        "--set",
        "time.dt=0.025",
        "--set",
        "time.adaptive=true",
        "--set",
        "checkpoint.every=100",
        "--set",
        "output.png_every=0",
        "--set",
        "output.vtu_every=50",
    ];
    let a = tmp.path().join("a");
    killed_run_resumes_bitwise(&sc, &a, &tmp.path().join("b"), &extra);
    assert!(crate::common::long_steps(&a) > 1000);
    let steps = &crate::common::read_summary(&a)["time"]["steps"];
    assert_eq!(steps, 16000, "time.steps counts steps of dt");
    let sc = scenario("target-pattern-stretched.toml");
    let extra = [
        "--set",
        "mesh.h=5",
        "--set",
        "mechanics.mesh_h=12.5",
        "--set",
        "time.dt=0.05",
        "--set",
        "time.t_end=400",
        "--set",
        "time.adaptive=true",
        "--set",
        "sac.g_s=0.5",
        "--set",
        "checkpoint.every=100",
        "--set",
        "output.png_every=0",
        "--set",
        "output.vtu_every=100",
    ];
    let c = tmp.path().join("c");
    killed_run_resumes_bitwise(&sc, &c, &tmp.path().join("d"), &extra);
    assert!(crate::common::long_steps(&c) > 100);
}
