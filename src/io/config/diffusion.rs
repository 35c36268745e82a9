//! `[diffusion]`: the stress-assisted law d(σ) = D0 (A + D1 σ + D2 σσ) (paper eq. 2.5) with a
//! constant base anisotropy A (the identity in the paper), or, on fibred tissue (`[fibres]`),
//! the tissue tensor D_t = σ_t I + (σ_l − σ_t) f⊗f with the stress acting on it by
//! `combination` (`physics::diffusion`).

use super::checks::{bounded, invalid, positive};
use super::fibres::FibreSource;
use super::{ConfigError, ModelKind, Scenario};
use crate::physics::diffusion::Combination;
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
    /// σ_l: diffusivity along the fibre (length²/time, > 0; needs `[fibres]`); default D0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sigma_l: Option<f64>,
    /// σ_t: diffusivity across the fibre (length²/time, > 0; needs `[fibres]`); default D0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sigma_t: Option<f64>,
    /// How the stress acts on D_t (needs `[fibres]`); default multiplicative.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub combination: Option<Combination>,
}

impl Default for DiffusionConfig {
    fn default() -> Self {
        Self {
            d0: 1.0,
            d1: 0.0,
            d2: 0.0,
            anisotropy: [1.0, 1.0, 0.0],
            sigma_l: None,
            sigma_t: None,
            combination: None,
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
    /// only where it applies (the generator without a fibre field; electrophysiology with a
    /// diagonal A; electromechanics with `mechanics.mesh_h` and without regions).
    ///
    /// # Errors
    /// The first invalid value.
    pub fn validate(&self, s: &Scenario) -> Result<(), ConfigError> {
        self.validate_values()?;
        let axy = self.anisotropy[2];
        self.validate_tissue(s)?;
        if s.mesh.align_to_diffusion {
            let why = if s.mesh.file.is_some() {
                Some("needs the generator: remove mesh.file (a file mesh is used as it is)")
            } else if s.fibres.source != FibreSource::None {
                Some("needs a constant diffusion tensor: with [fibres] it follows the fibre field")
            } else if s.scenario.model == ModelKind::Mechanics {
                Some("is for electrophysiology and electromechanics scenarios")
            } else if s.scenario.model == ModelKind::Electromechanics {
                if s.mechanics.mesh_h.is_none() {
                    Some("with electromechanics needs mechanics.mesh_h: the mesh follows the loaded body's tensor, from a load ramp solved on the mechanics' own mesh before the EP mesh is made")
                } else if !s.region.is_empty() {
                    Some("needs one tissue: with [[region]] the tensor differs between regions")
                } else if s.mechanics.is_time_dependent() {
                    Some("needs a loading constant in time: with a time-dependent boundary law the tensor after the load ramp at t = 0 is not the one the waves see")
                } else {
                    None
                }
            } else if axy != 0.0 {
                Some("needs a diagonal diffusion.anisotropy [Axx, Ayy, 0]")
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

    /// The ranges of the values alone (also for a region's overrides): D0 > 0; D0, D1, D2, σ_l,
    /// σ_t and the entries of A at most 1e6 in magnitude; σ_l, σ_t > 0; A symmetric positive
    /// definite.
    ///
    /// # Errors
    /// The first invalid value.
    pub fn validate_values(&self) -> Result<(), ConfigError> {
        positive("diffusion.d0", self.d0, "diffusivity, length^2/time")?;
        bounded("diffusion.d0", self.d0, LIMIT, PHYSICAL)?;
        bounded("diffusion.d1", self.d1, LIMIT, PHYSICAL)?;
        bounded("diffusion.d2", self.d2, LIMIT, PHYSICAL)?;
        for (key, v) in [
            ("diffusion.sigma_l", self.sigma_l),
            ("diffusion.sigma_t", self.sigma_t),
        ] {
            if let Some(v) = v {
                positive(key, v, "diffusivity, length^2/time")?;
                bounded(key, v, LIMIT, PHYSICAL)?;
            }
        }
        let [axx, ayy, axy] = self.anisotropy;
        for v in self.anisotropy {
            bounded("diffusion.anisotropy", v, LIMIT, PHYSICAL)?;
        }
        if !(axx > 0.0 && ayy > 0.0 && axx * ayy - axy * axy > 0.0 && (axx + ayy + axy).is_finite())
        {
            return Err(invalid("diffusion.anisotropy", format!(
                "diffusion.anisotropy = {:?} is not positive definite (need Axx > 0, Ayy > 0, Axx*Ayy > Axy^2)", self.anisotropy)));
        }
        Ok(())
    }

    /// σ_l, σ_t and `combination` only with a fibre field, which replaces `anisotropy`; D0
    /// only where it acts.
    pub(super) fn validate_tissue(&self, s: &Scenario) -> Result<(), ConfigError> {
        let fibred = s.fibres.source != FibreSource::None;
        for (key, v) in [
            ("diffusion.sigma_l", self.sigma_l),
            ("diffusion.sigma_t", self.sigma_t),
        ] {
            let Some(v) = v else { continue };
            positive(key, v, "diffusivity, length^2/time")?;
            bounded(key, v, LIMIT, PHYSICAL)?;
            if !fibred {
                return Err(invalid(key, format!(
                    "{key} is the diffusivity along or across the fibres: it needs a fibre field ([fibres] source = ...)")));
            }
        }
        if self.combination.is_some() && !fibred {
            return Err(invalid("diffusion.combination", "diffusion.combination says how the stress acts on the fibred tissue tensor: it needs a fibre field ([fibres] source = ...)".into()));
        }
        if fibred && self.anisotropy != [1.0, 1.0, 0.0] {
            return Err(invalid("diffusion.anisotropy", format!(
                "diffusion.anisotropy = {:?} and [fibres] both give the base tensor: with fibres use diffusion.sigma_l and diffusion.sigma_t, and leave anisotropy at [1.0, 1.0, 0.0]", self.anisotropy)));
        }
        let multiplicative =
            self.combination.unwrap_or(Combination::Multiplicative) == Combination::Multiplicative;
        if fibred
            && multiplicative
            && self.sigma_l.is_some()
            && self.sigma_t.is_some()
            && self.d0 != 1.0
        {
            return Err(invalid("diffusion.d0", format!(
                "diffusion.d0 = {} has no effect: the multiplicative combination D_t^1/2 (I + D1 sigma + D2 sigma sigma) D_t^1/2 takes its scale from sigma_l and sigma_t (remove d0, or use combination = \"additive\", where D0 scales the stress term)", self.d0)));
        }
        Ok(())
    }

    /// (σ_l, σ_t), each D0 where not given.
    pub fn tissue_diffusivities(&self) -> (f64, f64) {
        (
            self.sigma_l.unwrap_or(self.d0),
            self.sigma_t.unwrap_or(self.d0),
        )
    }
}
