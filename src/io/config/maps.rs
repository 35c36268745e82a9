//! `[maps]`: the per-beat maps of a run ([`crate::analysis::maps`]): local activation and
//! repolarisation times, APD, diastolic interval, CV vectors, their statistics and pictures.
//! Off by default.

use super::checks::{in_unit_interval, invalid, non_negative};
use super::{ConfigError, ModelKind};
use serde::{Deserialize, Serialize};

/// `[maps]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MapsConfig {
    /// Record the maps (maps.pvd, maps/beat_*.vtu, maps.csv, cv_histogram.csv, png/maps/,
    /// summary.json `maps`).
    pub enabled: bool,
    /// Repolarisation fraction x in (0, 1): the APD is APD_x (0.9: APD90).
    pub repolarisation: f64,
    /// Beats recorded per node, 1..=1000 (later beats are counted, not stored).
    pub max_beats: usize,
    /// Time between two isochrones in the activation pictures (time units); 0: none.
    pub isochrones: f64,
    /// CV arrows along the longer side of the CV pictures, 0..=80; 0: no CV pictures.
    pub cv_arrows: usize,
}

impl Default for MapsConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            repolarisation: 0.9,
            max_beats: 20,
            isochrones: 10.0,
            cv_arrows: 20,
        }
    }
}

impl MapsConfig {
    /// Whether the section is at its defaults (off; not written with the scenario).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// The APD field's name, `apd<100 x>` (`apd90`).
    pub fn apd_name(&self) -> String {
        format!("apd{}", fraction_label(self.repolarisation))
    }

    /// Every key in range; maps only of a run with electrophysiology.
    ///
    /// # Errors
    /// The first invalid key, `maps.<key>`.
    pub fn validate(&self, model: ModelKind) -> Result<(), ConfigError> {
        in_unit_interval("maps.repolarisation", self.repolarisation)?;
        if !(1..=1000).contains(&self.max_beats) {
            return Err(invalid(
                "maps.max_beats",
                format!("maps.max_beats = {} must lie in 1..=1000", self.max_beats),
            ));
        }
        non_negative("maps.isochrones", self.isochrones)?;
        if self.cv_arrows > 80 {
            return Err(invalid(
                "maps.cv_arrows",
                format!(
                    "maps.cv_arrows = {} must lie in 0..=80 (arrows along the longer side)",
                    self.cv_arrows
                ),
            ));
        }
        if self.enabled && model == ModelKind::Mechanics {
            return Err(invalid("maps.enabled", "maps.enabled = true: a scenario.model = \"mechanics\" run has no electrophysiology to map".into()));
        }
        Ok(())
    }
}

/// 100 x without a trailing `.0` (0.9 → `90`, 0.875 → `87.5`).
fn fraction_label(x: f64) -> String {
    let p = (x * 1e6).round() / 1e4;
    if p.fract() == 0.0 {
        format!("{p:.0}")
    } else {
        format!("{p}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_apd_name_says_its_fraction() {
        let mut m = MapsConfig::default();
        assert_eq!(m.apd_name(), "apd90");
        m.repolarisation = 0.875;
        assert_eq!(m.apd_name(), "apd87.5");
        m.repolarisation = 0.5;
        assert_eq!(m.apd_name(), "apd50");
    }
}
