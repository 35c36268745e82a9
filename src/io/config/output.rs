//! `[output]` (cadences and sizes of the VTU, PNG and probe outputs, glyphs) and
//! `[checkpoint]` (restart files for `mefsim run --resume`).

use super::checks::{interval, invalid};
use super::ConfigError;
use crate::io::png::Colormap;
use crate::io::vtu::VtuCompression;
use serde::{Deserialize, Serialize};

/// `[output]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputConfig {
    /// Interval of VTU snapshots (time units); 0 = only the first and last.
    pub vtu_every: f64,
    /// How the VTU files store their arrays: `none` (raw, base64) or `zlib` (compressed).
    pub vtu_compression: VtuCompression,
    /// Mechanics runs with Taylor–Hood: also write the P2 displacement on quadratic triangles
    /// (`state_quadratic.pvd`, VTK type 22).
    pub vtu_quadratic: bool,
    /// Interval of PNG snapshots of V and r; 0 = only the last.
    pub png_every: f64,
    /// Interval of probe samples in probes.csv; 0 = every step.
    pub probe_every: f64,
    /// Width of PNG pictures in pixels, 64..=4096.
    pub png_width: u32,
    /// Colour map of the field pictures (V, r, activation and APD maps, stresses, glyph
    /// backgrounds): `viridis`, `cividis` (colour-blind safe) or `turbo`.
    pub colormap: Colormap,
    /// Electromechanics: glyphs per side of the tensor-glyph pictures of the final state
    /// (png/glyphs_*.png: D0 C⁻¹, D and S); 0 = none.
    pub glyphs: usize,
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            vtu_every: 10.0,
            vtu_compression: VtuCompression::None,
            vtu_quadratic: false,
            png_every: 25.0,
            probe_every: 0.5,
            png_width: 600,
            colormap: Colormap::default(),
            glyphs: 0,
        }
    }
}

/// `[checkpoint]`: periodic restart files (`mefsim run --resume`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CheckpointConfig {
    /// Time between checkpoints (time units, a whole number of steps); 0 = none.
    pub every: f64,
    /// Checkpoints kept (the newest), 1..=100.
    pub keep: usize,
}

impl Default for CheckpointConfig {
    fn default() -> Self {
        Self {
            every: 50.0,
            keep: 2,
        }
    }
}

impl OutputConfig {
    /// The cadences: ≥ 0, at least one step and whole numbers of steps of `dt` (0: see each
    /// key).
    ///
    /// # Errors
    /// The first invalid value.
    pub fn validate_cadences(&self, dt: f64) -> Result<(), ConfigError> {
        interval(
            "output.vtu_every",
            self.vtu_every,
            dt,
            "only the first and the last",
        )?;
        interval("output.png_every", self.png_every, dt, "only the last")?;
        interval("output.probe_every", self.probe_every, dt, "every step")
    }

    /// `vtu_quadratic` only where there is a nodal P2 displacement: a `model = "mechanics"`
    /// run with Taylor–Hood.
    ///
    /// # Errors
    /// `output.vtu_quadratic = true` in another run.
    pub fn validate_quadratic(
        &self,
        model: super::ModelKind,
        taylor_hood: bool,
    ) -> Result<(), ConfigError> {
        if self.vtu_quadratic && (model != super::ModelKind::Mechanics || !taylor_hood) {
            return Err(invalid(
                "output.vtu_quadratic",
                "output.vtu_quadratic = true: the quadratic series is the P2 displacement of a scenario.model = \"mechanics\" run with mechanics.formulation = \"taylor-hood\" (a coupled run writes the displacement on the EP mesh; mixed-primal's BDM1 displacement is not nodal)".into(),
            ));
        }
        Ok(())
    }

    /// Glyphs per side in 0..=60 and a picture width in 64..=4096 pixels.
    ///
    /// # Errors
    /// The first invalid value.
    pub fn validate_pictures(&self) -> Result<(), ConfigError> {
        if self.glyphs > 60 {
            return Err(invalid(
                "output.glyphs",
                format!(
                    "output.glyphs = {} must lie in 0..=60 (glyphs per side)",
                    self.glyphs
                ),
            ));
        }
        if !(64..=4096).contains(&self.png_width) {
            return Err(invalid(
                "output.png_width",
                format!(
                    "output.png_width = {} must lie in 64..=4096 pixels",
                    self.png_width
                ),
            ));
        }
        Ok(())
    }
}

impl CheckpointConfig {
    /// every ≥ 0, at least one step and a whole number of steps of `dt`; keep in 1..=100.
    ///
    /// # Errors
    /// The first invalid value.
    pub fn validate(&self, dt: f64) -> Result<(), ConfigError> {
        interval("checkpoint.every", self.every, dt, "no checkpoints")?;
        if !(1..=100).contains(&self.keep) {
            return Err(invalid(
                "checkpoint.keep",
                format!("checkpoint.keep = {} must lie in 1..=100", self.keep),
            ));
        }
        Ok(())
    }
}
