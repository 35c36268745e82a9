//! A run stopped on request (`RunOptions::stop`, what Ctrl-C sets in the Python package):
//! it ends after the current step with a checkpoint of that step, summary.json says
//! `interrupted`, and a resume gives the uninterrupted run's outputs bit for bit.

use crate::common::{assert_same_outputs, scenario};
use mefsim::io::config::Scenario;
use mefsim::sim::scenario::{run, RunOptions};
use mefsim::sim::{ErrorCategory, SimError};
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// Goal: a stop requested before the first step ends an EP run after step 1 (t = dt) with a
/// checkpoint of step 1 that the error names, status `interrupted` and the Interrupted
/// category; the resume completes with every output file bitwise equal to an uninterrupted
/// run's; a quasi-static mechanics run stops before its first increment.
#[test]
fn a_stopped_run_checkpoints_and_resumes_bitwise() {
    let tmp = tempfile::tempdir().unwrap();
    let overrides: Vec<String> = [
        "mesh.h=5",
        "time.dt=0.05",
        "time.t_end=80",
        "checkpoint.every=20",
        "output.vtu_every=20",
        "output.png_width=64",
    ]
    .map(String::from)
    .to_vec();
    let s = Scenario::load(Path::new(&scenario("spiral-s1s2.toml")), &overrides).unwrap();
    let opts = |d: &Path, stop: Option<Arc<AtomicBool>>, resume: bool| RunOptions {
        out_dir: d.to_path_buf(),
        resume,
        stop,
        ..RunOptions::default()
    };
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    run(&s, &opts(&a, None, false)).unwrap();
    let stop = Arc::new(AtomicBool::new(true));
    let e = run(&s, &opts(&b, Some(stop), false)).unwrap_err();
    assert_eq!(e.category(), ErrorCategory::Interrupted);
    let SimError::Interrupted { t, checkpoint } = &e else {
        panic!("{e}")
    };
    assert_eq!(*t, 0.05);
    let checkpoint = checkpoint.clone().expect("a checkpoint of the stop");
    assert!(checkpoint.is_file(), "{}", checkpoint.display());
    assert!(e.to_string().contains("interrupted at t = 0.05"), "{e}");
    let summary = std::fs::read_to_string(b.join("summary.json")).unwrap();
    assert!(summary.contains("\"status\": \"interrupted\""), "{summary}");
    run(&s, &opts(&b, None, true)).unwrap();
    assert_same_outputs(&a, &b);

    let m = Scenario::load(Path::new(&scenario("uniaxial-stretch.toml")), &[]).unwrap();
    let stop = Arc::new(AtomicBool::new(true));
    let e = run(&m, &opts(&tmp.path().join("m"), Some(stop), false)).unwrap_err();
    assert!(
        matches!(
            e,
            SimError::Interrupted {
                checkpoint: None,
                ..
            }
        ),
        "{e}"
    );
}

/// Goal: Ctrl-C (SIGINT) in `mefsim run` stops it after the current step with a checkpoint of
/// it: exit 130, the message names the time and the checkpoint, summary.json says
/// `interrupted`, and `--resume` finishes with every output file bitwise equal to an
/// uninterrupted run's. SIGTERM (what Slurm sends at a time limit) does the same.
#[test]
fn ctrl_c_in_the_cli_checkpoints_and_resumes_bitwise() {
    use crate::common::{bin, stderr};
    use std::process::Stdio;
    use std::time::{Duration, Instant};
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario("target-pattern-rest.toml");
    let extra = [
        "--set",
        "mesh.h=4",
        "--set",
        "time.dt=0.05",
        "--set",
        "time.t_end=200",
        "--set",
        "checkpoint.every=5",
        "--set",
        "output.png_width=64",
    ];
    let args = |d: &Path| {
        let mut a = vec!["run".to_string(), sc.clone(), "--out".into()];
        a.push(d.to_str().unwrap().into());
        a.push("-q".into());
        a.extend(extra.iter().map(|x| x.to_string()));
        a
    };
    let whole = tmp.path().join("whole");
    let o = bin().args(args(&whole)).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    for signal in ["-INT", "-TERM"] {
        let d = tmp.path().join(&signal[1..]);
        let child = bin().args(args(&d)).stderr(Stdio::piped()).spawn().unwrap();
        let start = Instant::now();
        while mefsim::io::checkpoint::list_steps(&d.join("checkpoints"))
            .map_or(true, |s| s.is_empty())
        {
            assert!(start.elapsed() < Duration::from_secs(60), "no checkpoint");
            std::thread::sleep(Duration::from_millis(20));
        }
        let pid = child.id().to_string();
        let sent = std::process::Command::new("kill")
            .args([signal, &pid])
            .status()
            .unwrap();
        assert!(sent.success());
        let o = child.wait_with_output().unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(130), "{signal}: {err}");
        assert!(
            err.contains("interrupted at t = ") && err.contains("ckpt_"),
            "{err}"
        );
        let summary = std::fs::read_to_string(d.join("summary.json")).unwrap();
        assert!(summary.contains("\"status\": \"interrupted\""), "{summary}");
        let mut resume = args(&d);
        resume.push("--resume".into());
        let o = bin().args(&resume).output().unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        assert_same_outputs(&whole, &d);
    }
}
