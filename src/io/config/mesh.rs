//! `[mesh]`: the generated rectangle (size, element size, generator) or a Gmsh file.

use super::checks::{finite, invalid, positive};
use super::ConfigError;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Mesh generator for a rectangle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MeshKind {
    /// Constrained-Delaunay quality mesh (≥ 30° angles).
    Unstructured,
    /// Structured, two triangles per square cell.
    Structured,
}

/// `[mesh]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MeshConfig {
    /// Target element size h (edge length), length units, > 0.
    pub h: f64,
    /// Rectangle [Lx, Ly], length units, > 0.
    pub size: [f64; 2],
    /// Generator used when no file is given.
    pub kind: MeshKind,
    /// A Gmsh .msh file (v2.2 or v4.1 ASCII) instead of the generator; relative to the scenario.
    pub file: Option<PathBuf>,
    /// Generate the mesh aligned with the diffusion tensor, isotropic in the coordinates where
    /// the diffusion is (see `mesh::diffusion_aligned_stretch`): the constant diagonal
    /// `diffusion.anisotropy`, or in electromechanics the loaded body's reference-frame tensor
    /// after the load ramp (`sim::alignment`).
    pub align_to_diffusion: bool,
    /// Accept a mesh file in several pieces or with unglued seams (boundary nodes that nearly
    /// coincide without being shared): waves stop at them, and each piece needs its own
    /// mechanics constraints. Off, such a mesh is refused.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub allow_unglued: bool,
}

impl Default for MeshConfig {
    fn default() -> Self {
        Self {
            h: 1.0,
            size: [250.0, 250.0],
            kind: MeshKind::Unstructured,
            file: None,
            align_to_diffusion: false,
            allow_unglued: false,
        }
    }
}

impl MeshConfig {
    /// The generator's size and resolution (a file mesh is checked when it is read): h > 0,
    /// a finite positive rectangle, at most 1e5 elements per side and about 2e7 triangles.
    ///
    /// # Errors
    /// The first invalid value.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.file.is_some() {
            return Ok(());
        }
        positive("mesh.h", self.h, "element size, length units")?;
        positive(
            "mesh.size",
            self.size[0].min(self.size[1]),
            "rectangle [Lx, Ly], length units",
        )?;
        finite("mesh.size", self.size[0] + self.size[1])?;
        let per_axis = self.size[0].max(self.size[1]) / self.h;
        if per_axis > 1.0e5 {
            return Err(invalid("mesh.h", format!("mesh.h = {} gives {per_axis:.2e} elements along one side of {:?}; the limit is 1e5 per side", self.h, self.size)));
        }
        // Area per triangle of the generators: 0.276 h² (measured: 226,571 triangles on 250²
        // at h = 1, the unstructured generator; the structured one makes 0.5 h²).
        let n = self.size[0] * self.size[1] / (0.276 * self.h * self.h);
        if n > 2.0e7 {
            return Err(invalid(
                "mesh.h",
                format!(
                    "mesh.h = {} gives about {n:.2e} triangles on {:?}; the limit is 2e7",
                    self.h, self.size
                ),
            ));
        }
        Ok(())
    }
}
