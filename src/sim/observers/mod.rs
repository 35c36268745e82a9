//! The observers of a simulation run, one file each:
//!
//! | observer | writes | summary.json |
//! |---|---|---|
//! | [`ActivationObserver`] | `png/activation_time.png` | `probes`, `activated_fraction`, `last_activation_time` |
//! | [`ConductionObserver`] | | `conduction_velocity` |
//! | [`ProbeTable`] | `probes.csv` | |
//! | [`CouplingTable`] | `coupling.csv` | |
//! | [`VtuObserver`] | `state.pvd`, `vtu/state_*.vtu` | |
//! | [`PicturesObserver`] | `png/V_t*.png`, `png/r_t*.png` | |
//! | [`TipsObserver`] | `tips.csv`, `png/tips.png` | `tips` |
//! | [`MapsObserver`] | `maps.pvd`, `maps/beat_*.vtu`, `maps.csv`, `cv_histogram.csv`, `png/maps/` | `maps` |
//! | [`GlyphsObserver`] | `png/glyphs_*.png` | |
//! | [`ProgressObserver`] | the terminal | |
//!
//! and those of a quasi-static mechanics run, in [`mechanics`].

pub mod activation;
pub mod conduction;
pub mod glyphs;
pub mod maps;
pub mod mechanics;
pub mod pictures;
pub mod progress;
pub mod tables;
pub mod tips;
pub mod vtu;

pub use activation::{ActivationObserver, ProbeEntries, ProbeEntry, SharedActivation};
pub use conduction::{ConductionObserver, CvSummary};
pub use glyphs::{write_glyph_pictures, GlyphsObserver};
pub use maps::MapsObserver;
pub use pictures::PicturesObserver;
pub use progress::{Progress, ProgressObserver};
pub use tables::{CouplingTable, ProbeTable};
pub use tips::{TipsObserver, TipsSummary};
pub use vtu::VtuObserver;
