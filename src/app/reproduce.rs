//! `mefsim reproduce FIGURE --out DIR [--quick]`: the paper's figures, each from one command,
//! written as PNG + CSV.
//!
//! * `fig2a`: the theoretical map for unit stress σ₁ = σ₂ = 1 over a (D1, D2) grid: the paper's
//!   f(D1, D2) = 1 + D1/D2 + 1/D2 and the eigenvalue 1 + D1 + D2 of d/D0 (admissible where > 0).
//! * `fig2b`: the Cauchy stresses computed at X0, X1, Y0, Y1 under the 20 % uniaxial stretch
//!   (`scenarios/uniaxial-stretch.toml`) and the (D1, D2) region where d stays positive
//!   definite at all four points.
//! * `fig2c`: the CV_x / CV_y map of target patterns on the stretched slab over a (D1, D2) grid:
//!   the bundled sweep `sweeps/fig2c.toml` (`--quick`: `sweeps/fig2c-quick.toml`) run by
//!   [`super::sweep`]. Its inputs are copied into `DIR/inputs/` first, so that the output folder
//!   records what produced it and a rerun resumes the same sweep.
//! * `fig3`: target patterns on the stretched slab (`scenarios/target-pattern-stretched.toml`)
//!   for (D1, D2) = (0, 0), (−0.01, 0.01), (−0.25, 0.25): V (top row) and r (bottom row) on the
//!   deformed body with the probes marked, and the three CV ratios next to the planar-front
//!   prediction and the paper's.
//!
//! Grey grid cells are not admissible. `--quick` uses coarser grids and meshes (for CI).

use super::mechanics_run;
use super::run::{run, RunOptions};
use super::AppError;
use crate::analysis::ellipticity::{paper_unit_stress_map, predicted_cv_ratio};
use crate::io::atomic_write;
use crate::io::config::Scenario;
use crate::io::png::{render_field, tile, Canvas, Colormap, FieldImage};
use crate::physics::diffusion::symmetric_eigenvalues;
use nalgebra::Matrix2;
use std::fmt::Write as _;
use std::path::Path;

const UNIAXIAL: &str = include_str!("../../scenarios/uniaxial-stretch.toml");
const STRETCHED: &str = include_str!("../../scenarios/target-pattern-stretched.toml");
const FIG2C: &str = include_str!("../../sweeps/fig2c.toml");
const FIG2C_QUICK: &str = include_str!("../../sweeps/fig2c-quick.toml");

/// A reproducible figure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Figure {
    /// Theoretical ellipticity map for unit stress.
    Fig2a,
    /// Computed stresses at the probes and the admissible region.
    Fig2b,
    /// The CV-ratio map over a (D1, D2) sweep.
    Fig2c,
    /// Target patterns under stretch for three (D1, D2).
    Fig3,
}

impl std::str::FromStr for Figure {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "fig2a" => Ok(Self::Fig2a),
            "fig2b" => Ok(Self::Fig2b),
            "fig2c" => Ok(Self::Fig2c),
            "fig3" => Ok(Self::Fig3),
            other => Err(format!(
                "unknown figure `{other}`: expected fig2a, fig2b, fig2c or fig3"
            )),
        }
    }
}

fn io_err(p: &Path, e: impl std::fmt::Display) -> AppError {
    AppError::Output(format!("cannot write {}: {e}", p.display()))
}

fn write_text(p: &Path, text: &str) -> Result<(), AppError> {
    atomic_write(p, text.as_bytes()).map_err(|e| io_err(p, e))
}

/// Points and triangles of an n × n grid over [lo, hi]² (D1 along x, D2 along y).
fn grid(n: usize, lo: f64, hi: f64) -> (Vec<[f64; 2]>, Vec<[usize; 3]>) {
    let step = (hi - lo) / (n - 1) as f64;
    let mut pts = Vec::with_capacity(n * n);
    for j in 0..n {
        for i in 0..n {
            pts.push([lo + i as f64 * step, lo + j as f64 * step]);
        }
    }
    let mut tris = Vec::with_capacity(2 * (n - 1) * (n - 1));
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let a = j * n + i;
            tris.push([a, a + 1, a + n + 1]);
            tris.push([a, a + n + 1, a + n]);
        }
    }
    (pts, tris)
}

fn grid_png(
    pts: &[[f64; 2]],
    tris: &[[usize; 3]],
    values: &[f64],
    range: Option<(f64, f64)>,
    title: &str,
) -> Result<Canvas, AppError> {
    render_field(&FieldImage {
        points: pts,
        triangles: tris,
        values,
        range,
        colormap: Colormap::Viridis,
        title,
        width: 420,
        draw_edges: false,
    })
    .map_err(|e| AppError::Output(e.to_string()))
}

fn save(c: &Canvas, p: &Path) -> Result<(), AppError> {
    c.save(p).map_err(|e| io_err(p, e))
}

/// Runs one figure into `out`; returns the lines to print.
///
/// # Errors
/// Output failures; the failure of a run behind the figure.
pub fn reproduce(fig: Figure, out: &Path, quick: bool) -> Result<Vec<String>, AppError> {
    std::fs::create_dir_all(out).map_err(|e| io_err(out, e))?;
    match fig {
        Figure::Fig2a => fig2a(out, quick),
        Figure::Fig2b => fig2b(out, quick),
        Figure::Fig2c => fig2c(out, quick),
        Figure::Fig3 => fig3(out, quick),
    }
}

fn fig2a(out: &Path, quick: bool) -> Result<Vec<String>, AppError> {
    let n = if quick { 41 } else { 201 };
    let (pts, tris) = grid(n, -1.0, 1.0);
    let mut csv = String::from("d1,d2,f,eigenvalue,admissible\n");
    let (mut f, mut eig) = (Vec::with_capacity(pts.len()), Vec::with_capacity(pts.len()));
    let mut admissible = 0;
    for p in &pts {
        let (d1, d2) = (p[0], p[1]);
        let fv = paper_unit_stress_map(d1, d2);
        let e = 1.0 + d1 + d2;
        let ok = e > 0.0;
        admissible += usize::from(ok);
        writeln!(csv, "{d1},{d2},{fv},{e},{ok}").ok();
        f.push(if fv.is_finite() { fv } else { f64::NAN });
        eig.push(if ok { e } else { f64::NAN });
    }
    write_text(&out.join("fig2a.csv"), &csv)?;
    let a = grid_png(
        &pts,
        &tris,
        &f,
        Some((-10.0, 10.0)),
        "f = 1 + D1/D2 + 1/D2 (x: D1, y: D2)",
    )?;
    let b = grid_png(
        &pts,
        &tris,
        &eig,
        None,
        "1 + D1 + D2 where > 0 (grey: not elliptic)",
    )?;
    save(&tile(&[a, b], 2), &out.join("fig2a.png"))?;
    Ok(vec![format!(
        "fig2a: {n}x{n} grid over D1, D2 in [-1, 1]; admissible (1 + D1 + D2 > 0) at {admissible} of {} points -> {}/fig2a.png, fig2a.csv",
        pts.len(),
        out.display()
    )])
}

fn fig2b(out: &Path, quick: bool) -> Result<Vec<String>, AppError> {
    let h = if quick { "mesh.h=5" } else { "mesh.h=2.5" };
    let s = Scenario::parse(UNIAXIAL, "uniaxial-stretch.toml", &[h.to_string()])?;
    let dir = out.join("uniaxial-stretch");
    let summary = mechanics_run::run(
        &s,
        &RunOptions {
            out_dir: dir,
            progress: false,
        },
    )?;
    let mut csv = String::from("probe,x,y,x_deformed,y_deformed,sigma11,sigma22,sigma12\n");
    let mut stresses = Vec::new();
    let mut lines = Vec::new();
    for (name, p) in &summary.probes {
        let v = |k: &str, i: usize| p[k][i].as_f64().unwrap_or(f64::NAN);
        let sig = [
            v("cauchy_stress", 0),
            v("cauchy_stress", 1),
            v("cauchy_stress", 2),
        ];
        writeln!(
            csv,
            "{name},{},{},{},{},{},{},{}",
            v("reference", 0),
            v("reference", 1),
            v("deformed", 0),
            v("deformed", 1),
            sig[0],
            sig[1],
            sig[2]
        )
        .ok();
        lines.push(format!(
            "fig2b: {name}: sigma = [{:.4}, {:.4}, {:.4}]",
            sig[0], sig[1], sig[2]
        ));
        stresses.push(Matrix2::new(sig[0], sig[2], sig[2], sig[1]));
    }
    write_text(&out.join("fig2b_stresses.csv"), &csv)?;
    let n = if quick { 41 } else { 201 };
    let (pts, tris) = grid(n, -1.0, 1.0);
    let mut grid_csv = String::from("d1,d2,min_eigenvalue,admissible\n");
    let mut vals = Vec::with_capacity(pts.len());
    let mut admissible = 0;
    for p in &pts {
        let (d1, d2) = (p[0], p[1]);
        let m = stresses
            .iter()
            .map(|s| symmetric_eigenvalues(&(Matrix2::identity() + s * d1 + s * s * d2))[0])
            .fold(f64::INFINITY, f64::min);
        let ok = m > 0.0;
        admissible += usize::from(ok);
        writeln!(grid_csv, "{d1},{d2},{m},{ok}").ok();
        vals.push(if ok { m } else { f64::NAN });
    }
    write_text(&out.join("fig2b.csv"), &grid_csv)?;
    let img = grid_png(
        &pts,
        &tris,
        &vals,
        None,
        "min eigenvalue of d/D0 at X0, X1, Y0, Y1 (grey: not elliptic)",
    )?;
    save(&img, &out.join("fig2b.png"))?;
    lines.push(format!(
        "fig2b: admissible at {admissible} of {} grid points (D1, D2 in [-1, 1]) -> {}/fig2b.png, fig2b.csv, fig2b_stresses.csv",
        pts.len(),
        out.display()
    ));
    Ok(lines)
}

fn read_png(p: &Path) -> Result<Canvas, AppError> {
    let bad = |e: String| AppError::Output(format!("cannot read {}: {e}", p.display()));
    let file = std::fs::File::open(p).map_err(|e| bad(e.to_string()))?;
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .map_err(|e| bad(e.to_string()))?;
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| bad("image too large".into()))?;
    let mut buf = vec![0; size];
    let info = reader
        .next_frame(&mut buf)
        .map_err(|e| bad(e.to_string()))?;
    if info.color_type != png::ColorType::Rgb || info.bit_depth != png::BitDepth::Eight {
        return Err(bad("not an 8-bit RGB picture".into()));
    }
    buf.truncate(info.buffer_size());
    Ok(Canvas {
        width: info.width,
        height: info.height,
        rgb: buf,
    })
}

/// Writes `text` to `p` unless `p` already holds it; refuses to replace different content
/// (the folder then belongs to another sweep, whose results must not be mixed with these).
fn write_input(p: &Path, text: &str) -> Result<(), AppError> {
    match std::fs::read_to_string(p) {
        Ok(old) if old == text => Ok(()),
        Ok(_) => Err(AppError::Input(format!(
            "{} differs from the bundled input of this figure: the output folder holds another sweep; choose another --out",
            p.display()
        ))),
        Err(_) => {
            if let Some(d) = p.parent() {
                std::fs::create_dir_all(d).map_err(|e| io_err(d, e))?;
            }
            write_text(p, text)
        }
    }
}

fn fig2c(out: &Path, quick: bool) -> Result<Vec<String>, AppError> {
    let (name, text) = if quick {
        ("fig2c-quick.toml", FIG2C_QUICK)
    } else {
        ("fig2c.toml", FIG2C)
    };
    let inputs = out.join("inputs");
    write_input(
        &inputs.join("scenarios/target-pattern-stretched.toml"),
        STRETCHED,
    )?;
    let sweep_file = inputs.join("sweeps").join(name);
    write_input(&sweep_file, text)?;
    let mut lines = super::sweep::sweep(
        &sweep_file,
        &super::sweep::SweepOptions {
            out: out.to_path_buf(),
            shard: (0, 1),
            jobs: rayon::current_num_threads(),
        },
    )?;
    lines.push(format!(
        "fig2c: CV_x / CV_y over the (D1, D2) grid of {} -> {}/fig2c.png, {}/sweep.csv (rerun the same command to resume an interrupted sweep)",
        sweep_file.display(),
        out.display(),
        out.display()
    ));
    Ok(lines)
}

fn fig3(out: &Path, quick: bool) -> Result<Vec<String>, AppError> {
    let cases = [
        (0.0, 0.0, "1 (no anisotropy)"),
        (-0.01, 0.01, "mild"),
        (-0.25, 0.25, "about 3"),
    ];
    let snapshot = 30.0;
    let mut csv = String::from("d1,d2,cv_x,cv_y,ratio,predicted_sqrt_q,paper\n");
    let mut lines = Vec::new();
    let (mut top, mut bottom) = (Vec::new(), Vec::new());
    let stress = crate::physics::hyperelastic::MooneyRivlin::default().uniaxial_cauchy_stress(1.2);
    for (d1, d2, paper) in cases {
        let mut o = vec![
            format!("diffusion.d1={d1}"),
            format!("diffusion.d2={d2}"),
            "output.png_every=10".to_string(),
            "output.vtu_every=0".to_string(),
        ];
        if quick {
            o.extend(
                [
                    "mesh.h=2.5",
                    "time.dt=0.02",
                    "time.t_end=80",
                    "output.png_width=300",
                ]
                .map(String::from),
            );
        }
        let s = Scenario::parse(STRETCHED, "target-pattern-stretched.toml", &o)?;
        let dir = out.join(format!("d1_{d1}_d2_{d2}"));
        let summary = run(
            &s,
            &RunOptions {
                out_dir: dir.clone(),
                progress: false,
            },
        )?;
        let cv = &summary.conduction_velocity;
        let predicted = predicted_cv_ratio(d1, d2, [stress, 0.0]);
        let f = |v: Option<f64>| v.map_or("null".to_string(), |x| format!("{x:.4}"));
        writeln!(
            csv,
            "{d1},{d2},{},{},{},{},{paper}",
            f(cv.x),
            f(cv.y),
            f(cv.ratio),
            f(predicted)
        )
        .ok();
        lines.push(format!(
            "fig3: (D1, D2) = ({d1}, {d2}): CV_x = {}, CV_y = {}, ratio = {} (planar-front prediction sqrt(q) = {}, paper: {paper})",
            f(cv.x),
            f(cv.y),
            f(cv.ratio),
            f(predicted)
        ));
        top.push(read_png(&dir.join(format!("png/V_t{snapshot:08.2}.png")))?);
        bottom.push(read_png(&dir.join(format!("png/r_t{snapshot:08.2}.png")))?);
    }
    write_text(&out.join("fig3.csv"), &csv)?;
    top.extend(bottom);
    save(&tile(&top, 3), &out.join("fig3.png"))?;
    lines.push(format!(
        "fig3: V (top) and r (bottom) at t = {snapshot} on the deformed body, probes marked -> {}/fig3.png, fig3.csv (full runs in {}/d1_*_d2_*/)",
        out.display(),
        out.display()
    ));
    Ok(lines)
}
