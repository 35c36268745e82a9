//! Pictures of V and r: `png/V_tTTTT.TT.png` and `png/r_tTTTT.TT.png` every `output.png_every`
//! (and at the start when that is set) and at the last step, on the deformed body when coupled,
//! with the probes marked. The colour range is [0, 1] for V and [0, 2.5] for r, widened to the
//! field's extremes; t in the file names has enough decimals to tell two pictures apart.

use crate::io::png::{render_field_with_markers, Colormap, FieldImage};
use crate::sim::error::SimError;
use crate::sim::observer::{Cadence, Observer};
use crate::sim::Simulation;
use std::path::PathBuf;

/// Draws the V and r pictures.
pub struct PicturesObserver {
    dir: PathBuf,
    cadence: Cadence,
    width: u32,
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
            time_decimals: ((-(every.max(dt)).log10()).ceil().max(0.0) as usize).max(2),
        }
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
        for (name, values, range, map) in [
            ("V", &state.v, (0.0f64, 1.0f64), Colormap::Turbo),
            ("r", &state.r, (0.0, 2.5), Colormap::Viridis),
        ] {
            let d = self.time_decimals;
            let path = self
                .dir
                .join(format!("png/{name}_t{t:0w$.d$}.png", w = d + 6));
            let title = format!("{name}   t = {t:.2}");
            let (lo, hi) = values.iter().fold(range, |(a, b), &v| (a.min(v), b.max(v)));
            let image = FieldImage {
                points,
                triangles: &sim.mesh().triangles,
                values,
                range: Some((lo, hi)),
                colormap: map,
                title: &title,
                width: self.width,
                draw_edges: false,
            };
            render_field_with_markers(&image, &markers)
                .and_then(|c| c.save(&path))
                .map_err(|e| SimError::output(&path, e))?;
        }
        Ok(())
    }
}

impl Observer for PicturesObserver {
    fn name(&self) -> &str {
        "pictures"
    }

    fn start(&mut self, sim: &Simulation) -> Result<(), SimError> {
        if self.cadence.is_set() {
            self.draw(sim)?;
        }
        Ok(())
    }

    fn after_step(&mut self, sim: &Simulation, last: bool) -> Result<(), SimError> {
        if self.cadence.is_due(sim.step_count()) || last {
            self.draw(sim)?;
        }
        Ok(())
    }
}
