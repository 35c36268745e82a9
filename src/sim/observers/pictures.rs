//! Pictures of V and r: `png/V_tTTTT.TT.png` and `png/r_tTTTT.TT.png` every `output.png_every`
//! (and at the start when that is set) and at the last step, on the deformed body when coupled,
//! with the probes marked. The colour range is [0, 1] for V and [0, 2.5] for r, widened to the
//! field's extremes; t in the file names has enough decimals to tell two pictures apart. On
//! fibred tissue `png/fibres.png`, drawn at the start, shows the reference fibre field: the
//! fibre angle in degrees (−90, 90] per element (a cyclic colour map: ±90° look alike) and a 24 × 24 sample of the fibres as thin
//! glyphs (ellipses of f₀⊗f₀ + 0.04 I, i.e. line-like along f₀).

use crate::io::plot::{render_tensor_glyphs, sample_glyph_points, Background, Glyph, GlyphFigure};
use crate::io::png::{render_field_with_markers, Colormap, FieldImage};
use crate::mesh::PointLocator;
use crate::physics::IonicKinetics;
use crate::sim::error::SimError;
use crate::sim::observer::{Cadence, Observer};
use crate::sim::tissue::axis_angle_degrees;
use crate::sim::Simulation;
use rayon::prelude::*;
use std::path::PathBuf;

/// Draws the V and r pictures.
pub struct PicturesObserver {
    dir: PathBuf,
    cadence: Cadence,
    width: u32,
    colormap: Colormap,
    time_decimals: usize,
}

impl PicturesObserver {
    /// Pictures `width` pixels wide into `dir/png/` every `every` time units (0: only the last)
    /// at step `dt`.
    pub fn new(dir: PathBuf, every: f64, dt: f64, width: u32) -> Self {
        Self {
            dir,
            cadence: Cadence::from_interval(every, dt),
            width,
            colormap: Colormap::default(),
            time_decimals: ((-(every.max(dt)).log10()).ceil().max(0.0) as usize).max(2),
        }
    }

    /// The pictures in `colormap` (default: [`Colormap::default`]).
    #[must_use]
    pub fn coloured(mut self, colormap: Colormap) -> Self {
        self.colormap = colormap;
        self
    }

    fn draw(&self, sim: &Simulation) -> Result<(), SimError> {
        let t = sim.time();
        let deformation = sim.output_deformation();
        let points = deformation
            .as_ref()
            .map_or(&sim.mesh().points, |d| &d.deformed);
        let markers: Vec<([f64; 2], String)> = sim
            .probes()
            .iter()
            .enumerate()
            .map(|(k, p)| (sim.probe_position(k), p.name.clone()))
            .collect();
        let state = sim.state();
        let kinetics = &sim.stepper().params().kinetics;
        let (v_range, recovery) = picture_ranges(kinetics);
        let triangles = &sim.mesh().triangles[..];
        let fields = [
            ("V", &state.v[..], v_range),
            (recovery.0, state.recovery(), recovery.1),
        ];
        // The two pictures are drawn and written side by side (each one thread's work); the
        // first failure in the order V, recovery is the one reported.
        let results: Vec<Result<(), SimError>> = fields
            .par_iter()
            .map(|&(name, values, range)| {
                let d = self.time_decimals;
                let path = self
                    .dir
                    .join(format!("png/{name}_t{t:0w$.d$}.png", w = d + 6));
                let title = format!("{name}   t = {t:.2}");
                let (lo, hi) = values.iter().fold(range, |(a, b), &v| (a.min(v), b.max(v)));
                let image = FieldImage {
                    points,
                    triangles,
                    values,
                    range: Some((lo, hi)),
                    colormap: self.colormap,
                    title: &title,
                    width: self.width,
                    draw_edges: false,
                };
                render_field_with_markers(&image, &markers)
                    .and_then(|c| c.save(&path))
                    .map_err(|e| SimError::output(&path, e))
            })
            .collect();
        results.into_iter().collect::<Result<(), SimError>>()?;
        Ok(())
    }
}

/// A colour range (low, high).
type Range = (f64, f64);

/// The colour ranges (widened to the data) of V and of the recovery variable, and the
/// recovery variable's file prefix: Aliev–Panfilov V ∈ [0, 1] and r ∈ [0, 2.5]; a gate in
/// [0, 1]; the minimal model's u up to u_u. A gate named `v` is written as `v_gate`, so that
/// its files do not differ from V's by case only.
fn picture_ranges(kinetics: &IonicKinetics) -> (Range, (&'static str, Range)) {
    let v_range = kinetics.potential_range();
    let first = kinetics.variables()[0];
    let name = if first.name == "v" {
        "v_gate"
    } else {
        first.name
    };
    let range = if first.gate { (0.0, 1.0) } else { (0.0, 2.5) };
    (v_range, (name, range))
}

/// Fibre glyphs per side of `png/fibres.png`.
const FIBRE_GLYPHS_PER_SIDE: usize = 24;

/// Writes `png/fibres.png` of the reference fibre field of `sim` (nothing without one).
///
/// # Errors
/// Output failures.
pub fn write_fibre_picture(
    dir: &std::path::Path,
    sim: &Simulation,
    width: u32,
) -> Result<(), SimError> {
    let Some(fibres) = sim.fibres() else {
        return Ok(());
    };
    let mesh = sim.mesh();
    let dirs = fibres.directions();
    // The angle of the axis f₀ ~ −f₀, in (−90°, 90°].
    let angle: Vec<f64> = dirs.iter().map(axis_angle_degrees).collect();
    let locator = PointLocator::new(mesh);
    let (lo, hi) = mesh.bounding_box();
    let glyphs: Vec<Glyph> =
        sample_glyph_points([lo, hi], FIBRE_GLYPHS_PER_SIDE, FIBRE_GLYPHS_PER_SIDE)
            .into_iter()
            .filter_map(|p| locator.locate(mesh, p).map(|l| (l.triangle, p)))
            .map(|(t, centre)| {
                let d = dirs[t];
                Glyph {
                    centre,
                    tensor: [d.x * d.x + 0.04, d.y * d.y + 0.04, d.x * d.y],
                    colour_value: 0.0,
                }
            })
            .collect();
    let figure = GlyphFigure {
        points: &mesh.points,
        triangles: &mesh.triangles,
        background: Background::Cellwise(&angle),
        background_range: Some((-90.0, 90.0)),
        background_colormap: Colormap::Twilight,
        background_label: "fibre angle (deg)",
        glyphs: &glyphs,
        // Value 0 in the middle of the diverging map: grey outlines.
        glyph_colormap: Colormap::Coolwarm,
        glyph_range: Some((-1.0, 1.0)),
        glyph_label: "",
        glyph_size: None,
        negative_label: "",
        title: "reference fibre field f0",
        width,
    };
    let path = dir.join("png/fibres.png");
    render_tensor_glyphs(&figure)
        .and_then(|c| c.save(&path))
        .map_err(|e| SimError::output(&path, e))
}

impl Observer for PicturesObserver {
    fn name(&self) -> &str {
        "pictures"
    }

    fn start(&mut self, sim: &Simulation) -> Result<(), SimError> {
        write_fibre_picture(&self.dir, sim, self.width)?;
        if self.cadence.is_set() {
            self.draw(sim)?;
        }
        Ok(())
    }

    fn next_event_after(&self, step: u64) -> Option<u64> {
        self.cadence.next_after(step)
    }

    fn after_step(&mut self, sim: &Simulation, last: bool) -> Result<(), SimError> {
        if self.cadence.is_due(sim.step_count()) || last {
            self.draw(sim)?;
        }
        Ok(())
    }
}
