//! The outputs of a quasi-static mechanics run ([`crate::sim::QuasiStatic`]):
//!
//! * [`MechanicsVtu`]: `state.pvd` + `vtu/state_NNNNNN.vtu` on the reference mesh:
//!   `displacement` (ParaView's Warp By Vector shows the deformed body), `pressure`, `J`,
//!   `cauchy_stress`, `pk2_stress`, `deformation_gradient`, principal Cauchy and second
//!   Piola–Kirchhoff stresses and their first directions (vertex values are area-weighted
//!   averages of element means; the same tensors per cell). A load ramp opens its series
//!   with the reference state (time = load factor 0) and writes every ramp increment; a
//!   time-stepped run opens with the end of its ramp (t = 0) and writes every
//!   `output.vtu_every`. A failed run closes its series with the last converged state.
//! * [`MechanicsPictures`]: `png/sigma11_*.png`, the deformed mesh coloured by σ₁₁ at the end
//!   (and every `output.png_every` for time-dependent loads).

use crate::io::png::{write_field_png, Colormap, FieldImage};
use crate::io::vtu::{write_vtu, write_vtu_cells, Cells, Field, PvdWriter, VtuCompression};
use crate::mesh::Mesh;
use crate::sim::error::SimError;
use crate::sim::observer::{Cadence, Observer, RunEnd};
use crate::sim::quasi_static::QuasiStatic;
use crate::sim::summary::Summary;
use crate::solvers::mechanics::recovery::{flat, Recovered};
use std::path::{Path, PathBuf};

/// Where increment `k` (0-based) of `sim`'s schedule lies: whether it ends the run, its
/// time-step count after the ramp (0 in the ramp), and whether it is in the ramp.
fn position(sim: &QuasiStatic, k: usize) -> (bool, usize, bool) {
    let schedule = sim.schedule();
    let load_steps = schedule.load_steps;
    (
        k + 1 == schedule.len(),
        k + 1 - load_steps.min(k + 1),
        k < load_steps,
    )
}

/// The time coordinate of increment `k` in the series: its time for time-dependent data,
/// its load factor for a ramp.
fn series_time(sim: &QuasiStatic, k: usize) -> f64 {
    let inc = sim.schedule().get(k);
    if sim.schedule().is_time_dependent() {
        inc.t
    } else {
        inc.s
    }
}

fn write_state(
    dir: &Path,
    sim: &QuasiStatic,
    pvd: &mut PvdWriter,
    (index, time): (usize, f64),
    (r, c): (&Recovered, &CellArrays),
    compression: VtuCompression,
) -> Result<(), SimError> {
    let mesh = sim.mesh();
    let name = format!("vtu/state_{index:06}.vtu");
    let path = dir.join(&name);
    // The stresses are those of the 2D law (hyperelastic.rs): it has no out-of-plane
    // component, written as zz = 0.
    let points = [
        Field::vector2("displacement", &r.displacement),
        Field::scalar("pressure", &r.pressure),
        Field::scalar("J", &r.j),
        Field::tensor2("cauchy_stress", &r.cauchy),
        Field::tensor2("pk2_stress", &r.pk2),
        // F of the 2D body with the out-of-plane direction unstretched: F33 = 1, det F = J.
        Field::tensor2_with_zz("deformation_gradient", &r.grad, 1.0),
        Field::scalar("cauchy_principal_1", &r.principal[0]),
        Field::scalar("cauchy_principal_2", &r.principal[1]),
        Field::vector2("cauchy_principal_direction_1", &r.direction),
        Field::scalar("pk2_principal_1", &r.pk2_principal[0]),
        Field::scalar("pk2_principal_2", &r.pk2_principal[1]),
        Field::vector2("pk2_principal_direction_1", &r.pk2_direction),
    ];
    // The reference fibre of every element, where the law reads one ((0, 0) elsewhere).
    let fibres: Option<Vec<[f64; 2]>> = sim.solver().tissue().and_then(|t| {
        t.laws.iter().any(|l| l.fibre().is_some()).then(|| {
            t.laws
                .iter()
                .map(|l| l.fibre().map_or([0.0; 2], |f| [f.x, f.y]))
                .collect()
        })
    });
    let mut cells = c.fields();
    if let Some(f) = &fibres {
        cells.push(Field::vector2("fibre", f));
    }
    write_vtu(
        &path,
        &mesh.points,
        &mesh.triangles,
        &points,
        &cells,
        compression,
    )
    .map_err(|e| SimError::output(&path, e))?;
    pvd.push(time, &name)
        .map_err(|e| SimError::output(dir.join("state.pvd"), e))
}

fn write_png(
    dir: &Path,
    mesh: &Mesh,
    r: &Recovered,
    label: &str,
    title: &str,
    (width, colormap): (u32, Colormap),
) -> Result<(), SimError> {
    let deformed: Vec<[f64; 2]> = mesh
        .points
        .iter()
        .zip(&r.displacement)
        .map(|(p, u)| [p[0] + u[0], p[1] + u[1]])
        .collect();
    let s11: Vec<f64> = r.cauchy.iter().map(|s| s[0]).collect();
    let (lo, hi) = s11
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    // A field uniform to rounding (the homogeneous stretch) must look uniform, not like noise
    // stretched over a 1e-12 colour range: widen to ±1% (at least ±0.01) around its value.
    let mid = 0.5 * (lo + hi);
    let range = if hi - lo <= 1e-8 * mid.abs().max(1.0) {
        let w = (0.01 * mid.abs()).max(0.01);
        (mid - w, mid + w)
    } else {
        (lo, hi)
    };
    let path = dir.join(format!("png/sigma11_{label}.png"));
    let image = FieldImage {
        points: &deformed,
        triangles: &mesh.triangles,
        values: &s11,
        range: Some(range),
        colormap,
        title,
        width,
        draw_edges: mesh.n_triangles() <= 20_000,
    };
    write_field_png(&path, &image).map_err(|e| SimError::output(&path, e))
}

/// The per-element stresses, J and pressure of a recovered state.
struct CellArrays {
    cauchy: Vec<[f64; 4]>,
    pk2: Vec<[f64; 4]>,
    j: Vec<f64>,
    p: Vec<f64>,
}

impl CellArrays {
    fn of(r: &Recovered) -> Self {
        Self {
            cauchy: r.cells.iter().map(|c| flat(&c.cauchy)).collect(),
            pk2: r.cells.iter().map(|c| flat(&c.pk2)).collect(),
            j: r.cells.iter().map(|c| c.j).collect(),
            p: r.cells.iter().map(|c| c.p).collect(),
        }
    }

    fn fields(&self) -> Vec<Field<'_>> {
        vec![
            Field::tensor2("cauchy_stress", &self.cauchy),
            Field::tensor2("pk2_stress", &self.pk2),
            Field::scalar("J", &self.j),
            Field::scalar("pressure", &self.p),
        ]
    }
}

/// The Taylor–Hood state on quadratic triangles: the P2 displacement at every P2 node, the
/// P1 pressure interpolated at the edge midpoints (exact for P1), the cell stresses. Nothing
/// for mixed-primal, whose displacement is not nodal.
fn write_quadratic_state(
    dir: &Path,
    sim: &QuasiStatic,
    pvd: &mut PvdWriter,
    (index, time): (usize, f64),
    (r, cells): (&Recovered, &CellArrays),
    compression: VtuCompression,
) -> Result<(), SimError> {
    let Some((space, displacement)) = sim.solver().p2_displacement(sim.state()) else {
        return Ok(());
    };
    let pressure = space.interpolate_p1(&r.pressure);
    let name = format!("vtu/quadratic_{index:06}.vtu");
    let path = dir.join(&name);
    let points = [
        Field::vector2("displacement", &displacement),
        Field::scalar("pressure", &pressure),
    ];
    write_vtu_cells(
        &path,
        &space.points,
        Cells::QuadraticTriangles(&space.elements),
        &points,
        &cells.fields(),
        compression,
    )
    .map_err(|e| SimError::output(&path, e))?;
    pvd.push(time, &name)
        .map_err(|e| SimError::output(dir.join("state_quadratic.pvd"), e))
}

/// The VTU/PVD series of a mechanics run.
pub struct MechanicsVtu {
    dir: PathBuf,
    cadence: Cadence,
    pvd: PvdWriter,
    written: usize,
    any_written: bool,
    compression: VtuCompression,
    quadratic: Option<PvdWriter>,
}

impl MechanicsVtu {
    /// A series in `dir`, every `cadence` time steps after the ramp.
    pub fn new(dir: PathBuf, cadence: Cadence) -> Self {
        Self {
            pvd: PvdWriter::new(&dir.join("state.pvd")),
            dir,
            cadence,
            written: 0,
            any_written: false,
            compression: VtuCompression::None,
            quadratic: None,
        }
    }

    /// The same series, and with `quadratic` a second one of the Taylor–Hood state on
    /// quadratic triangles (`state_quadratic.pvd`, `vtu/quadratic_*.vtu`).
    pub fn with_quadratic(self, quadratic: bool) -> Self {
        Self {
            quadratic: quadratic.then(|| PvdWriter::new(&self.dir.join("state_quadratic.pvd"))),
            ..self
        }
    }

    /// The same series with its arrays stored as `compression` says.
    pub fn compressed(self, compression: VtuCompression) -> Self {
        Self {
            compression,
            ..self
        }
    }

    fn write(&mut self, sim: &QuasiStatic, index: usize, time: f64) -> Result<(), SimError> {
        let r = sim.recovered()?;
        let cells = CellArrays::of(r);
        let at = (index, time);
        write_state(
            &self.dir,
            sim,
            &mut self.pvd,
            at,
            (r, &cells),
            self.compression,
        )?;
        if let Some(pvd) = &mut self.quadratic {
            write_quadratic_state(&self.dir, sim, pvd, at, (r, &cells), self.compression)?;
        }
        self.written = index;
        self.any_written = true;
        Ok(())
    }
}

impl Observer<QuasiStatic> for MechanicsVtu {
    fn name(&self) -> &str {
        "vtu"
    }

    fn start(&mut self, sim: &QuasiStatic) -> Result<(), SimError> {
        sim.recovered()?;
        if !sim.schedule().is_time_dependent() {
            self.write(sim, 0, 0.0)?;
        }
        Ok(())
    }

    fn after_step(&mut self, sim: &QuasiStatic, _last: bool) -> Result<(), SimError> {
        let k = sim.done() - 1;
        let (last, n_time, in_ramp) = position(sim, k);
        let time_dependent = sim.schedule().is_time_dependent();
        let ramp = in_ramp && (!time_dependent || k + 1 == sim.schedule().load_steps);
        if last || ramp || (!in_ramp && self.cadence.is_due(n_time as u64)) {
            self.write(sim, k + 1, series_time(sim, k))?;
        }
        Ok(())
    }

    /// A failed run keeps its last converged state in the series.
    fn finish(&mut self, sim: &QuasiStatic, end: &RunEnd, _: &mut Summary) -> Result<(), SimError> {
        let RunEnd::Failed(e) = end else {
            return Ok(());
        };
        let done = sim.done();
        let already_written = done <= self.written && self.any_written;
        if matches!(e, SimError::Output(_)) || already_written {
            return Ok(());
        }
        if sim.recovered().is_err() {
            return Ok(());
        }
        let time = if done == 0 {
            0.0
        } else {
            series_time(sim, done - 1)
        };
        self.write(sim, done, time)
    }
}

/// The σ₁₁ pictures of a mechanics run.
pub struct MechanicsPictures {
    dir: PathBuf,
    cadence: Cadence,
    width: u32,
    colormap: Colormap,
}

impl MechanicsPictures {
    /// Pictures `width` pixels wide into `dir/png/`, every `cadence` time steps after the
    /// ramp of a time-dependent run, and at the end.
    pub fn new(dir: PathBuf, cadence: Cadence, width: u32) -> Self {
        Self {
            dir,
            cadence,
            width,
            colormap: Colormap::default(),
        }
    }

    /// The pictures in `colormap` (default: [`Colormap::default`]).
    #[must_use]
    pub fn coloured(mut self, colormap: Colormap) -> Self {
        self.colormap = colormap;
        self
    }
}

impl Observer<QuasiStatic> for MechanicsPictures {
    fn name(&self) -> &str {
        "pictures"
    }

    fn after_step(&mut self, sim: &QuasiStatic, _last: bool) -> Result<(), SimError> {
        let k = sim.done() - 1;
        let (last, n_time, in_ramp) = position(sim, k);
        let time_dependent = sim.schedule().is_time_dependent();
        if !(last || (time_dependent && !in_ramp && self.cadence.is_due(n_time as u64))) {
            return Ok(());
        }
        let inc = sim.schedule().get(k);
        let (label, title) = if time_dependent {
            (
                format!("t{:09.3}", inc.t),
                format!("σ₁₁ (Cauchy), deformed, t = {:.2}", inc.t),
            )
        } else {
            (
                format!("load{:.3}", inc.s),
                format!("σ₁₁ (Cauchy), deformed, load {:.3}", inc.s),
            )
        };
        write_png(
            &self.dir,
            sim.mesh(),
            sim.recovered()?,
            &label,
            &title,
            (self.width, self.colormap),
        )
    }
}
