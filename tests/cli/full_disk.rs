//! A full disk under a run: every table ends with a whole line, the run exits 1 with one
//! "cannot write <file>: No space left on device", and summary.json records the failure.
//!
//! Each test mounts a small tmpfs (1 MiB) and runs there until the disk is full: an EP run that
//! writes probes.csv every step, a spiral that samples tips every step, a coupled run with a
//! mechanics update every step (coupling.csv). Atomic writes (summary.json, sweep results,
//! VTU, PNG) on a full disk fail without a partial file, and so does a sweep's merge into
//! sweep.csv (its points run on a 4 MiB tmpfs, which is then filled up). `reproduce all` on a
//! disk too small for its figures is refused before it starts. Mounting needs root;
//! where it is not possible the tests say so and pass without running (the reason is printed).

use crate::common::{assert_no_temporaries, mefsim, scenario, stderr};
use std::path::{Path, PathBuf};

/// A tmpfs of `kib` KiB, unmounted on drop.
struct SmallDisk {
    _dir: tempfile::TempDir,
    mount: PathBuf,
}

impl SmallDisk {
    fn mount(kib: usize) -> Result<Self, String> {
        let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
        let mount = dir.path().join("disk");
        std::fs::create_dir(&mount).map_err(|e| e.to_string())?;
        let o = std::process::Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={kib}k"), "tmpfs"])
            .arg(&mount)
            .output()
            .map_err(|e| format!("mount: {e}"))?;
        if !o.status.success() {
            return Err(format!(
                "mount -t tmpfs failed: {}",
                String::from_utf8_lossy(&o.stderr).trim()
            ));
        }
        Ok(Self { _dir: dir, mount })
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = std::process::Command::new("umount")
            .arg(&self.mount)
            .output();
    }
}

/// Runs `file` with `sets` into a fresh small disk until it is full and checks what is left.
fn fill_the_disk_with(file: &str, sets: &[&str], table: &str) {
    let disk = match SmallDisk::mount(1024) {
        Ok(d) => d,
        Err(why) => {
            println!("skipped: a full disk needs a small tmpfs, and {why}");
            return;
        }
    };
    let out = disk.mount.join("run");
    let sc = scenario(file);
    let mut args = vec!["run", sc.as_str(), "--out", out.to_str().unwrap(), "-q"];
    for s in sets {
        args.extend(["--set", s]);
    }
    let o = mefsim(&args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let line = err.lines().find(|l| l.starts_with("error:")).unwrap_or("");
    assert!(line.contains("No space left on device"), "{err}");
    assert_eq!(line.matches("cannot write").count(), 1, "{line}");
    let bytes = std::fs::read(out.join(table)).unwrap();
    assert!(bytes.len() > 10_000, "{table} has {} bytes", bytes.len());
    assert!(bytes.ends_with(b"\n"), "{table} ends mid-line");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "failed");
    assert!(summary["error"]
        .as_str()
        .unwrap()
        .contains("No space left on device"));
    assert_no_temporaries(&out);
}

/// Goal: probes.csv, written every step, fills the disk: it ends with a whole line.
#[test]
fn probes_table_on_a_full_disk_ends_with_a_whole_line() {
    fill_the_disk_with(
        "target-pattern-rest.toml",
        &[
            "mesh.h=8",
            "stimulus.0.region.radius=20",
            "time.dt=0.05",
            "time.t_end=100000",
            "output.vtu_every=0",
            "output.png_every=0",
            "output.probe_every=0",
            "checkpoint.every=0",
        ],
        "probes.csv",
    );
}

/// Goal: tips.csv, sampled every step (the max-|∇r| tip is found in every sample), fills the
/// disk: it ends with a whole line.
#[test]
fn tips_table_on_a_full_disk_ends_with_a_whole_line() {
    fill_the_disk_with(
        "spiral-s1s2.toml",
        &[
            "mesh.h=8",
            "time.dt=0.05",
            "time.t_end=100000",
            "tips.from=0",
            "tips.every=0.05",
            "tips.method=\"gradient-max\"",
            "output.vtu_every=0",
            "output.png_every=0",
            "output.probe_every=1000",
            "checkpoint.every=0",
        ],
        "tips.csv",
    );
}

/// Goal: coupling.csv, one row per mechanics update at every step, fills the disk: it ends
/// with a whole line.
#[test]
fn coupling_table_on_a_full_disk_ends_with_a_whole_line() {
    fill_the_disk_with(
        "target-pattern-stretched.toml",
        &[
            "mesh.size=[50.0, 50.0]",
            "mesh.h=5",
            "mechanics.mesh_h=25",
            "mechanics.boundary.1.value=10.0",
            "mechanics.pin.0.position=[0.0, 0.0]",
            "stimulus.0.region.center=[25.0, 25.0]",
            "probe.0.position=[30.0, 25.0]",
            "probe.1.position=[40.0, 25.0]",
            "probe.2.position=[25.0, 30.0]",
            "probe.3.position=[25.0, 40.0]",
            "time.dt=0.2",
            "time.scheme=\"semi-implicit\"",
            "mesh.align_to_diffusion=false",
            "time.t_end=1000000",
            "coupling.mechanics_every=0.2",
            "output.vtu_every=0",
            "output.png_every=0",
            "output.probe_every=100000",
            "checkpoint.every=0",
        ],
        "coupling.csv",
    );
}

/// Goal: an atomic write (summary.json, a sweep result, a VTU or PNG) that does not fit fails
/// and leaves neither a partial target nor its temporary file.
#[test]
fn atomic_writes_on_a_full_disk_leave_nothing_partial() {
    let disk = match SmallDisk::mount(256) {
        Ok(d) => d,
        Err(why) => {
            println!("skipped: a full disk needs a small tmpfs, and {why}");
            return;
        }
    };
    let target = disk.mount.join("result.json");
    mefsim::io::atomic_write(&target, b"{\"old\": true}").unwrap();
    let big = vec![b'x'; 512 * 1024];
    let e = mefsim::io::atomic_write(&target, &big).unwrap_err();
    assert!(e.to_string().contains("No space left"), "{e}");
    assert_eq!(std::fs::read(&target).unwrap(), b"{\"old\": true}");
    assert_no_temporaries(&disk.mount);
}

/// Fills the free space of the disk holding `dir` with one file, until a write fails for want
/// of space (nothing is left on a tmpfs then, not even a page for a small file).
fn fill_up(dir: &Path) {
    use std::io::Write;
    let mut f = std::fs::File::create(dir.join("ballast")).unwrap();
    let chunk = vec![b'x'; 64 * 1024];
    loop {
        if let Err(e) = f.write_all(&chunk).and_then(|()| f.flush()) {
            assert!(e.to_string().contains("No space left"), "{e}");
            return;
        }
    }
}

/// Goal: a sweep's merge into sweep.csv on a full disk fails with exit 1 and one
/// "cannot write …/sweep.csv: No space left on device", and leaves the previous table whole
/// and unchanged (no partial line, no row of the new result) and no temporary file. A sweep of
/// two points of the resting target pattern (h = 10, to t = 30: a fraction of a second each)
/// on a 4 MiB tmpfs: point 0 runs and is merged, point 1 runs, then the disk is filled and
/// both ways of merging are tried: `--merge`, and the sweep itself (every point done, so it
/// only merges).
#[test]
fn sweep_table_on_a_full_disk_keeps_the_previous_table_whole() {
    let disk = match SmallDisk::mount(4096) {
        Ok(d) => d,
        Err(why) => {
            println!("skipped: a full disk needs a small tmpfs, and {why}");
            return;
        }
    };
    let inputs = tempfile::tempdir().unwrap();
    let file = inputs.path().join("d0.toml");
    let text = format!(
        r#"scenario = "{}"
set = ["mesh.h=10", "time.dt=0.05", "time.t_end=30", "output.vtu_every=0",
       "output.png_every=0", "output.png_width=64", "output.probe_every=0"]

[[parameter]]
key = "diffusion.d0"
values = [1.0, 1.5]
"#,
        scenario("target-pattern-rest.toml")
    );
    std::fs::write(&file, text).unwrap();
    let out = disk.mount.join("sweep");
    let sweep = |args: &[&str]| {
        let mut a = vec![
            "sweep",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        a.extend_from_slice(args);
        mefsim(&a)
    };
    for args in [
        &["--point", "0"][..],
        &["--merge"][..],
        &["--point", "1"][..],
    ] {
        let o = sweep(args);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    }
    let table = std::fs::read(out.join("sweep.csv")).unwrap();
    let text = String::from_utf8_lossy(&table).into_owned();
    assert!(text.contains("\n1,1.5,missing,"), "{text}");
    assert!(out.join("results/1.json").is_file());
    fill_up(&disk.mount);
    for args in [&["--merge"][..], &[][..]] {
        let o = sweep(args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        let line = err.lines().find(|l| l.starts_with("error:")).unwrap_or("");
        assert!(line.contains("No space left on device"), "{args:?}: {err}");
        assert_eq!(line.matches("cannot write").count(), 1, "{line}");
        assert!(line.contains("sweep.csv"), "{line}");
        assert_eq!(
            std::fs::read(out.join("sweep.csv")).unwrap(),
            table,
            "{args:?}: sweep.csv changed"
        );
        assert_no_temporaries(&out);
    }
}

/// Goal: `mefsim reproduce all` on a disk too small for its figures is refused before any
/// figure starts, with exit 1, the space needed and free, and nothing created: at full
/// resolution (43.6 GB asked) and with `--quick` (528 MB asked) on a 1 MiB tmpfs.
#[test]
fn reproduce_all_refuses_a_disk_too_small_for_its_figures() {
    let disk = match SmallDisk::mount(1024) {
        Ok(d) => d,
        Err(why) => {
            println!("skipped: a small disk needs a tmpfs, and {why}");
            return;
        }
    };
    for (quick, needed) in [(false, "need about 43.6 GB"), (true, "need about 528 MB")] {
        let out = disk.mount.join("job");
        let mut args = vec!["reproduce", "all", "--out", out.to_str().unwrap()];
        if quick {
            args.push("--quick");
        }
        let o = mefsim(&args);
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        let e = stderr(&o);
        assert!(
            e.contains(needed) && e.contains("MB free") && e.contains("--out on a larger disk"),
            "{e}"
        );
        assert!(!out.exists(), "the job created {}", out.display());
    }
}
