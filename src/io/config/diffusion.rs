//! `[diffusion]`: the stress-assisted law d(σ) = D0 (A + D1 σ + D2 σσ) (paper eq. 2.5) with a
//! constant base anisotropy A (the identity in the paper).

use super::checks::{bounded, invalid, positive};
use super::{ConfigError, ModelKind, Scenario};
use serde::{Deserialize, Serialize};

/// `[diffusion]`: d(σ) = D0 (A + D1 σ + D2 σσ) (eq. 2.5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DiffusionConfig {
    /// D0 (length²/time), > 0.
    pub d0: f64,
    /// D1 (1/stress); used once mechanics is coupled.
    pub d1: f64,
    /// D2 (1/stress²); used once mechanics is coupled.
    pub d2: f64,
    /// Constant base anisotropy A = [[Axx, Axy], [Axy, Ayy]] given as [Axx, Ayy, Axy]; must be
    /// positive definite. Identity in the paper.
    pub anisotropy: [f64; 3],
}

impl Default for DiffusionConfig {
    fn default() -> Self {
        Self {
            d0: 1.0,
            d1: 0.0,
            d2: 0.0,
            anisotropy: [1.0, 1.0, 0.0],
        }
    }
}

/// The largest magnitude of D0, D1, D2 and the entries of A: 1e6 times the paper's values,
/// far beyond any tissue, and far below where the assembled operator overflows.
const LIMIT: f64 = 1e6;
const PHYSICAL: &str = "1e6 times the paper's scale: not a tissue value";

impl DiffusionConfig {
    /// D0 > 0; D0, D1, D2 and the entries of A at most 1e6 in magnitude; A symmetric positive
    /// definite; and `mesh.align_to_diffusion`
    /// only where it applies (the generator, a diagonal A, electrophysiology).
    ///
    /// # Errors
    /// The first invalid value.
    pub fn validate(&self, s: &Scenario) -> Result<(), ConfigError> {
        positive("diffusion.d0", self.d0, "diffusivity, length^2/time")?;
        bounded("diffusion.d0", self.d0, LIMIT, PHYSICAL)?;
        bounded("diffusion.d1", self.d1, LIMIT, PHYSICAL)?;
        bounded("diffusion.d2", self.d2, LIMIT, PHYSICAL)?;
        let [axx, ayy, axy] = self.anisotropy;
        for v in self.anisotropy {
            bounded("diffusion.anisotropy", v, LIMIT, PHYSICAL)?;
        }
        if !(axx > 0.0 && ayy > 0.0 && axx * ayy - axy * axy > 0.0 && (axx + ayy + axy).is_finite())
        {
            return Err(invalid("diffusion.anisotropy", format!(
                "diffusion.anisotropy = {:?} is not positive definite (need Axx > 0, Ayy > 0, Axx*Ayy > Axy^2)", self.anisotropy)));
        }
        if s.mesh.align_to_diffusion {
            let why = if s.mesh.file.is_some() {
                Some("needs the generator: remove mesh.file (a file mesh is used as it is)")
            } else if axy != 0.0 {
                Some("needs a diagonal diffusion.anisotropy [Axx, Ayy, 0]")
            } else if s.scenario.model != ModelKind::Electrophysiology {
                Some("is for electrophysiology scenarios (with mechanics the tensor follows the stress)")
            } else {
                None
            };
            if let Some(why) = why {
                return Err(invalid(
                    "mesh.align_to_diffusion",
                    format!("mesh.align_to_diffusion = true {why}"),
                ));
            }
        }
        Ok(())
    }
}
