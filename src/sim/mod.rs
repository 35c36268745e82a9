//! The simulation and what watches it.
//!
//! * [`Simulation`] ([`simulation`]): the EP mesh, the monodomain stepper and state, the
//!   stimuli, the probes, the time as a step count, and the optional [`crate::coupling`] to
//!   the mechanics, built from typed parts ([`SimulationBuilder`]); [`Simulation::step`] and
//!   the time loop [`Simulation::run_to_step`] ([`driver`]).
//! * [`QuasiStatic`] ([`quasi_static`]): the mechanics-only run in the same shape.
//! * [`Observer`] ([`observer`]): everything that watches a run, with its own cadence,
//!   checkpoint section and summary.json sections; the observers of `mefsim run` are in
//!   [`observers`].
//! * [`Checkpointer`] ([`checkpoint`]): checkpoints as a loop over the simulation and the
//!   observers, and resume.
//! * [`Summary`] ([`summary`]): summary.json from the contributions.
//! * [`SimError`] ([`error`]): the failure of a run, from every layer, with its
//!   [`ErrorCategory`].
//! * [`alignment`]: the stretch of a generated mesh that follows the diffusion tensor;
//!   [`mechanics_setup`]: the mechanics solver and mesh of a scenario.
//! * [`scenario`]: a scenario file made into these parts, and run into an output folder.

pub mod alignment;
pub mod checkpoint;
pub mod driver;
pub mod error;
pub mod mechanics_setup;
pub mod observer;
pub mod observers;
pub mod output_dir;
pub mod quasi_static;
pub mod regions;
pub mod scenario;
pub mod simulation;
pub mod stimuli;
pub mod summary;
pub mod tissue;
pub mod tissue_mechanics;

pub use checkpoint::Checkpointer;
pub use error::{ErrorCategory, InputError, OutputError, ResumeError, SimError};
pub use observer::{Cadence, Observer, Observers, RunEnd};
pub use quasi_static::QuasiStatic;
pub use simulation::{CouplingParts, MechanicsParts, Simulation, SimulationBuilder, StepOutcome};
pub use summary::Summary;
