//! The VTU/PVD series read back by the two readers the field uses outside ParaView: VTK's XML
//! reader (ParaView's own) and meshio. `tools/check_vtu.py --reader both` reads every file of a
//! series with both and requires the same points, connectivity, array names and every value bit
//! for bit.
//!
//! The Python modules are not a dependency of mefsim. `.ci/run` installs them (pinned in
//! `tools/requirements-interop.txt`) and sets `MEFSIM_PYTHON` to that interpreter, which makes
//! their absence a failure; without `MEFSIM_PYTHON` the test uses `python3` and, when vtk or
//! meshio is missing there, says so on stderr and checks nothing.

use crate::common::{mefsim, scenario, stderr};
use std::process::Command;

/// The interpreter and whether a missing reader module is a failure.
fn python() -> (String, bool) {
    match std::env::var("MEFSIM_PYTHON") {
        Ok(p) if !p.is_empty() => (p, true),
        _ => ("python3".to_string(), false),
    }
}

fn readers_available(python: &str) -> bool {
    Command::new(python)
        .args(["-c", "import vtk, meshio, numpy"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

fn check_both(python: &str, pvd: &std::path::Path) {
    let out = Command::new(python)
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/tools/check_vtu.py"))
        .args(["--reader", "both"])
        .arg(pvd)
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "{}: {}{}",
        pvd.display(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("reader: vtk and meshio (compared)"), "{text}");
    assert!(text.trim_end().ends_with("OK"), "{text}");
}

/// An EP series with 224 nodes (a node count at which meshio 5.3.5 misread raw appended data),
/// a coupled series with displacement and 3 × 3 cell tensors, and a mechanics-only series.
#[test]
fn vtk_and_meshio_read_every_series_identically() {
    let (python, required) = python();
    if !readers_available(&python) {
        assert!(
            !required,
            "MEFSIM_PYTHON={python} lacks the vtk, meshio or numpy module"
        );
        eprintln!("interop: {python} lacks vtk/meshio/numpy; VTU cross-read not checked");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let runs: [(&str, &str, &[&str]); 3] = [
        (
            "ep",
            "target-pattern-rest.toml",
            &[
                "mesh.h=25",
                "stimulus.0.region.radius=30",
                "time.t_end=2",
                "output.vtu_every=1",
            ],
        ),
        (
            "coupled",
            "target-pattern-stretched.toml",
            &["mesh.h=10", "mechanics.mesh_h=50", "time.t_end=4"],
        ),
        ("mechanics", "uniaxial-stretch.toml", &["mesh.h=5"]),
    ];
    for (name, file, sets) in runs {
        let out_dir = dir.path().join(name);
        let mut args = vec![
            "run".to_string(),
            scenario(file),
            "--out".to_string(),
            out_dir.display().to_string(),
        ];
        for s in sets {
            args.extend(["--set".to_string(), s.to_string()]);
        }
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = mefsim(&refs);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        check_both(&python, &out_dir.join("state.pvd"));
    }
}
