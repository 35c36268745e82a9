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

/// The interpreter when it has vtk, meshio and numpy; without them `None` after saying on
/// stderr what is `not_checked`, or a failure where `.ci/run` set `MEFSIM_PYTHON`.
fn python_with_readers(not_checked: &str) -> Option<String> {
    let (python, required) = python();
    if readers_available(&python) {
        return Some(python);
    }
    assert!(
        !required,
        "MEFSIM_PYTHON={python} lacks the vtk, meshio or numpy module"
    );
    eprintln!("interop: {python} lacks vtk/meshio/numpy; {not_checked}");
    None
}

/// Runs the Python `script` with `args` and requires it to succeed (its output in the message).
fn run_script(python: &str, script: &str, args: &[&std::path::Path]) {
    let out = Command::new(python)
        .args(["-c", script])
        .args(args)
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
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
/// a coupled series with displacement and 3 × 3 cell tensors (and its maps, NaN where not
/// measured), and a mechanics-only series; the coupled and mechanics runs again with
/// zlib-compressed arrays, which both readers read as the uncompressed files, value for
/// value, from files at most half as large; and the mechanics run's P2 displacement on
/// quadratic triangles.
#[test]
fn vtk_and_meshio_read_every_series_identically() {
    let Some(python) = python_with_readers("VTU cross-read not checked") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let runs: [(&str, &str, &[&str]); 8] = [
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
            &[
                "mesh.h=10",
                "mechanics.mesh_h=50",
                "time.t_end=4",
                "maps.enabled=true",
            ],
        ),
        ("mechanics", "uniaxial-stretch.toml", &["mesh.h=5"]),
        (
            "coupled-zlib",
            "target-pattern-stretched.toml",
            &[
                "mesh.h=10",
                "mechanics.mesh_h=50",
                "time.t_end=4",
                "maps.enabled=true",
                "output.vtu_compression=\"zlib\"",
            ],
        ),
        (
            "mechanics-quadratic",
            "uniaxial-stretch.toml",
            &["mesh.h=5", "output.vtu_quadratic=true"],
        ),
        (
            "mechanics-zlib",
            "uniaxial-stretch.toml",
            &["mesh.h=5", "output.vtu_compression=\"zlib\""],
        ),
        (
            "fibres",
            "fibre-rotation.toml",
            &[
                "mesh.h=25",
                "stimulus.0.region.radius=30",
                "time.t_end=2",
                "output.vtu_every=1",
            ],
        ),
        (
            "scar",
            "scar-reentry.toml",
            &["time.dt=0.1", "time.t_end=64", "output.vtu_every=32"],
        ),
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
        if name.starts_with("coupled") {
            check_both(&python, &out_dir.join("maps.pvd"));
        }
        if name == "mechanics-quadratic" {
            check_both(&python, &out_dir.join("state_quadratic.pvd"));
            quadratic_displacement_is_the_exact_one(&python, &out_dir);
        }
    }
    determinant_of_f_is_j(&python, &dir.path().join("mechanics"));
    for name in ["coupled", "mechanics"] {
        same_values(
            &python,
            &dir.path().join(name),
            &dir.path().join(format!("{name}-zlib")),
        );
    }
}

/// The P2 displacement on quadratic triangles (meshio's `triangle6`) of the homogeneous
/// uniaxial stretch is the exact solution u = (0.2 X, (1/1.2 − 1)(Y − 125)) at every P2 node,
/// mid-edge nodes included, to 1e-10 (Newton's tolerance on a displacement of size 50; seen:
/// 3e-14).
fn quadratic_displacement_is_the_exact_one(python: &str, run: &std::path::Path) {
    let script = r#"
import glob, sys, meshio, numpy as np
files = sorted(glob.glob(sys.argv[1] + "/vtu/quadratic_*.vtu"))
assert len(files) == 2, files
m = meshio.read(files[-1])
assert [c.type for c in m.cells] == ["triangle6"], [c.type for c in m.cells]
X, u = m.points[:, :2], m.point_data["displacement"][:, :2]
exact = np.c_[0.2 * X[:, 0], (1 / 1.2 - 1) * (X[:, 1] - 125.0)]
err = float(np.abs(u - exact).max())
print(len(X), err)
assert err < 1e-10, err
"#;
    run_script(python, script, &[run]);
}

/// meshio reads every VTU of run `b` (compressed) with the points, cells and arrays of the
/// same file of run `a`, bit for bit, and `b`'s files take at most half of `a`'s bytes.
fn same_values(python: &str, a: &std::path::Path, b: &std::path::Path) {
    let script = r#"
import glob, os, sys, meshio, numpy as np
a, b = sys.argv[1], sys.argv[2]
files = sorted(glob.glob(a + "/vtu/*.vtu") + glob.glob(a + "/maps/*.vtu"))
assert files, "no VTU files"
size_a = size_b = 0
for fa in files:
    fb = b + fa[len(a):]
    ma, mb = meshio.read(fa), meshio.read(fb)
    assert open(fb, "rb").read().find(b'compressor="vtkZLibDataCompressor"') > 0, fb
    assert np.array_equal(ma.points, mb.points), fb
    for x, y in zip(ma.cells, mb.cells):
        assert x.type == y.type and np.array_equal(x.data, y.data), fb
    for k, v in ma.point_data.items():
        assert np.array_equal(v, mb.point_data[k], equal_nan=True), (fb, k)
    for k, v in ma.cell_data.items():
        for x, y in zip(v, mb.cell_data[k]):
            assert np.array_equal(x, y, equal_nan=True), (fb, k)
    size_a += os.path.getsize(fa)
    size_b += os.path.getsize(fb)
print(len(files), size_a, size_b)
assert 2 * size_b <= size_a, (size_a, size_b)
"#;
    run_script(python, script, &[a, b]);
}

/// numpy's 3 × 3 determinant of the written `deformation_gradient` (F₃₃ = 1) equals the written
/// `J` at every node of every snapshot, to 1e-12 (the two are computed from the same F in
/// double precision; the uniaxial stretch has |F| ≈ 1.2).
fn determinant_of_f_is_j(python: &str, run: &std::path::Path) {
    let script = r#"
import glob, sys, meshio, numpy as np
files = sorted(glob.glob(sys.argv[1] + "/vtu/*.vtu"))
assert files, "no VTU files"
worst = 0.0
for f in files:
    m = meshio.read(f)
    F = m.point_data["deformation_gradient"].reshape(-1, 3, 3)
    assert np.all(F[:, 2, 2] == 1.0) and np.all(F[:, :2, 2] == 0.0) and np.all(F[:, 2, :2] == 0.0)
    worst = max(worst, float(np.abs(np.linalg.det(F) - m.point_data["J"].reshape(-1)).max()))
    for name in ("cauchy_stress", "pk2_stress"):
        assert np.all(m.point_data[name].reshape(-1, 9)[:, [2, 5, 6, 7, 8]] == 0.0), name
print(len(files), worst)
assert worst < 1e-12, worst
"#;
    run_script(python, script, &[run]);
}

/// mefsim reads the VTU files the other writers make: meshio's ASCII, binary and
/// zlib-compressed binary, VTK's ASCII (with its InformationKey elements), appended raw and
/// base64 and inline binary, uncompressed and zlib, with UInt32 and UInt64 headers, each with Float64 points and a Float32 and a Float64 point
/// array (t = x + 2 y, and a 3-component vector). Every value equals the writer's, bit for bit
/// after the conversion of Float32 to f64.
#[test]
fn foreign_vtu_files_are_read() {
    let Some(python) = python_with_readers("foreign VTU files not read") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let script = r#"
import sys, os, numpy as np, meshio, vtk
from vtk.util.numpy_support import numpy_to_vtk
out = sys.argv[1]
pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0.5, 0.3, 0]], float)
tri = np.array([[0, 1, 4], [1, 3, 4], [3, 2, 4], [2, 0, 4]])
t = (pts[:, 0] + 2 * pts[:, 1]).astype(np.float32)
v = np.c_[pts[:, 0], -pts[:, 1], np.full(5, 7.0)]
m = meshio.Mesh(pts, [("triangle", tri)], point_data={"t": t, "v": v})
meshio.write(os.path.join(out, "meshio-ascii.vtu"), m, binary=False)
meshio.write(os.path.join(out, "meshio-binary.vtu"), m, compression=None)
meshio.write(os.path.join(out, "meshio-zlib.vtu"), m)
grid = vtk.vtkUnstructuredGrid()
p = vtk.vtkPoints(); p.SetData(numpy_to_vtk(pts, deep=True)); grid.SetPoints(p)
for c in tri:
    ids = vtk.vtkIdList()
    for k in c: ids.InsertNextId(int(k))
    grid.InsertNextCell(vtk.VTK_TRIANGLE, ids)
for name, arr in (("t", t), ("v", v)):
    a = numpy_to_vtk(arr, deep=True); a.SetName(name); grid.GetPointData().AddArray(a)
for name, mode, zlib, header64 in (("vtk-raw", "raw", False, False), ("vtk-raw-zlib", "raw", True, True),
                                   ("vtk-base64", "base64", False, True), ("vtk-base64-zlib", "base64", True, False),
                                   ("vtk-inline", "binary", False, True), ("vtk-inline-zlib", "binary", True, False),
                                   ("vtk-ascii", "ascii", False, False)):
    w = vtk.vtkXMLUnstructuredGridWriter()
    w.SetFileName(os.path.join(out, name + ".vtu")); w.SetInputData(grid)
    if mode in ("raw", "base64"):
        w.SetDataModeToAppended()
        if mode == "raw": w.EncodeAppendedDataOff()
        else: w.EncodeAppendedDataOn()
    elif mode == "ascii":
        w.SetDataModeToAscii()
    else:
        w.SetDataModeToBinary()
    if zlib: w.SetCompressorTypeToZLib()
    else: w.SetCompressorTypeToNone()
    if header64: w.SetHeaderTypeToUInt64()
    else: w.SetHeaderTypeToUInt32()
    assert w.Write() == 1
"#;
    run_script(&python, script, &[dir.path()]);
    let names = [
        "meshio-ascii",
        "meshio-binary",
        "meshio-zlib",
        "vtk-raw",
        "vtk-raw-zlib",
        "vtk-base64",
        "vtk-base64-zlib",
        "vtk-inline",
        "vtk-inline-zlib",
        "vtk-ascii",
    ];
    for name in names {
        let path = dir.path().join(format!("{name}.vtu"));
        let d =
            mefsim::io::vtu_read::read_point_data(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(d.points.len(), 5, "{name}");
        assert_eq!(d.points[4], [0.5, 0.3, 0.0], "{name}");
        let t = &d
            .array("t")
            .unwrap_or_else(|| panic!("{name}: no t"))
            .values;
        for (p, &tv) in d.points.iter().zip(t) {
            assert_eq!(tv, f64::from((p[0] + 2.0 * p[1]) as f32), "{name}");
        }
        let v = d.array("v").unwrap_or_else(|| panic!("{name}: no v"));
        assert_eq!(v.components, 3, "{name}");
        assert_eq!(v.values[12..15], [0.5, -0.3, 7.0], "{name}");
    }
}
