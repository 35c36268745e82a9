//! The error of a simulation run: every lower layer's error, converted with `From`, plus the
//! run's own input problems (mesh, probes, stimuli, resume, output folder) and output failures.
//! [`SimError::category`] classifies them; the command line maps categories to exit codes.

use crate::coupling::{CouplingError, EllipticityLoss};
use crate::fem::FibreFieldError;
use crate::io::checkpoint::CheckpointError;
use crate::io::config::ConfigError;
use crate::io::png::PngError;
use crate::io::samples::SamplesError;
use crate::io::vtu::VtuError;
use crate::mesh::gmsh::GmshError;
use crate::mesh::MeshError;
use crate::physics::Region;
use crate::solvers::mechanics::{BcError, Inversion, MechanicsError};
use crate::solvers::{SparseDirectError, StepError, StepFailure};
use std::path::PathBuf;

/// What kind of failure ended a run (the command line gives each its exit code).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorCategory {
    /// Writing outputs failed.
    Output,
    /// Invalid input: scenario, mesh, probes, stimuli, Δt, boundary conditions, resume.
    Input,
    /// NaN/Inf in the state.
    Numerical,
    /// A linear solver failed.
    LinearSolver,
    /// Newton (or the coupled fixed point) did not converge.
    Nonlinear,
    /// An element inverted (J ≤ 0).
    Inverted,
    /// d(σ) lost positive definiteness during a coupled run.
    Ellipticity,
    /// The caller asked the run to stop (Ctrl-C in Python); a checkpoint was written.
    Interrupted,
}

/// Why a run's inputs are refused.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// The Gmsh file cannot be read.
    #[error("mesh.file: {0}")]
    MeshFile(#[from] GmshError),
    /// The Gmsh file's mesh is invalid.
    #[error("mesh.file {path}: {described}", path = path.display())]
    MeshInvalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        source: MeshError,
        /// The same in the file's terms (node and element tags, lines).
        described: String,
    },
    /// The Gmsh file's mesh is in several pieces or has unglued seams.
    #[error("mesh.file {path}: {described}; merge the nodes (Gmsh: Coherence) or, if the pieces or the slit are meant, set mesh.allow_unglued = true", path = path.display())]
    MeshUnglued {
        /// The file.
        path: PathBuf,
        /// The pieces and seams in the file's terms.
        described: String,
    },
    /// A mesh generator failed (`key`: `mesh` or `mechanics.mesh_h`).
    #[error("{key}: {source}")]
    MeshGenerator {
        /// The scenario key of the mesh.
        key: &'static str,
        /// What is wrong.
        source: MeshError,
    },
    /// The mesh would need more memory than the machine has available.
    #[error("mesh.h = {h} on {size:?} gives about {nodes:.2e} nodes, about {gib:.1} GiB for the mesh and the EP operators ({per_node} bytes per node, measured), more than the {available_gib:.1} GiB this machine has available: choose a larger mesh.h")]
    TooLarge {
        /// The element size.
        h: f64,
        /// The rectangle.
        size: [f64; 2],
        /// Estimated nodes.
        nodes: f64,
        /// Estimated memory (GiB).
        gib: f64,
        /// Bytes per node of the estimate.
        per_node: u64,
        /// Available memory (GiB).
        available_gib: f64,
    },
    /// A stimulus region holds no mesh node.
    #[error(
        "stimulus.{index}: region {region:?} contains no mesh node (mesh bounding box {bbox:?})"
    )]
    EmptyStimulus {
        /// Index in the scenario.
        index: usize,
        /// The region.
        region: Region,
        /// The mesh's bounding box.
        bbox: ([f64; 2], [f64; 2]),
    },
    /// An initial stimulus sets a variable the kinetics do not have.
    #[error("stimulus.{index}: variable `{variable}` is not a state variable of {model} (its variables: {known})")]
    StimulusVariable {
        /// Index in the scenario.
        index: usize,
        /// The variable named.
        variable: &'static str,
        /// The kinetics.
        model: &'static str,
        /// The variables it has.
        known: String,
    },
    /// An initial state that does not fit the kinetics.
    #[error(
        "the initial state gives {given} state variables besides V, but {model} has {expected}"
    )]
    InitialState {
        /// The kinetics.
        model: &'static str,
        /// Values given.
        given: usize,
        /// Variables of the model.
        expected: usize,
    },
    /// A probe lies outside the mesh.
    #[error("probe `{name}` at {position:?} lies outside the mesh (bounding box {bbox:?})")]
    ProbeOutside {
        /// Probe name.
        name: String,
        /// Its position.
        position: [f64; 2],
        /// The mesh's bounding box.
        bbox: ([f64; 2], [f64; 2]),
    },
    /// The mechanics boundary conditions are invalid.
    #[error("[mechanics] boundary conditions: {0}")]
    Boundary(#[from] BcError),
    /// (D1, D2) make d(σ) indefinite in the initial loaded state.
    #[error("diffusion.d1/d2: {0}; such (D1, D2) are not admissible for this loading (see `mefsim ellipticity`)")]
    NotAdmissible(Box<EllipticityLoss>),
    /// The fibre CSV cannot be read or is invalid.
    #[error(transparent)]
    FibreFile(#[from] SamplesError),
    /// A view of the mesh file cannot give the fibres.
    #[error("mesh.file {path}: {message}", path = path.display())]
    FibreView {
        /// The mesh file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The fibre data give no direction somewhere.
    #[error("{origin}: {source}")]
    Fibres {
        /// Where the data come from.
        origin: String,
        /// What is wrong.
        source: FibreFieldError,
    },
    /// A region cannot be placed on the mesh.
    #[error("region.{index} (`{name}`): {message}")]
    Region {
        /// Index in `[[region]]`.
        index: usize,
        /// Its name.
        name: String,
        /// What is wrong.
        message: String,
    },
    /// An element of the mechanics mesh lies outside the tissue it should carry.
    #[error("mechanics.mesh_h: mechanics element {element} (centroid {position:?}) lies outside the tissue mesh, so it has no region or fibre; the mechanics mesh must cover the same body")]
    MechanicsOutsideTissue {
        /// The mechanics element.
        element: usize,
        /// Its centroid.
        position: [f64; 2],
    },
    /// The loaded body's diffusion tensor cannot be aligned with by one stretch of the mesh.
    #[error("mesh.align_to_diffusion: {0}")]
    Alignment(String),
    /// A run cannot be resumed.
    #[error(transparent)]
    Resume(#[from] ResumeError),
    /// The output folder cannot take this run.
    #[error(transparent)]
    OutputFolder(#[from] OutputFolderError),
}

/// Why `--resume` cannot continue a run.
#[derive(Debug, thiserror::Error)]
pub enum ResumeError {
    /// The checkpoint folder cannot be read.
    #[error("--resume: {0}")]
    Listing(CheckpointError),
    /// No checkpoint passed the checks.
    #[error("--resume: no usable checkpoint in {}{}; run without --resume to start afresh", dir.display(), reasons_text(skipped))]
    NoCheckpoint {
        /// The checkpoint folder.
        dir: PathBuf,
        /// Each file skipped and why.
        skipped: Vec<(PathBuf, CheckpointError)>,
    },
    /// The checkpoint is at or past the run's last step.
    #[error("--resume: the checkpoint is at step {step} but the run has {steps} steps")]
    PastTheEnd {
        /// Step of the checkpoint.
        step: u64,
        /// Steps of the run.
        steps: u64,
    },
    /// A section of the checkpoint does not fit this run.
    #[error("--resume: checkpoint: {section}: {source}")]
    Section {
        /// The section (`simulation`, an observer's name).
        section: String,
        /// What does not fit.
        source: CheckpointError,
    },
    /// A table of the run is shorter than the checkpoint recorded.
    #[error("--resume: {}: {source}", path.display())]
    Table {
        /// The table.
        path: PathBuf,
        /// Why it cannot be cut back.
        source: std::io::Error,
    },
    /// Quasi-static mechanics runs have no checkpoints.
    #[error("--resume: a model = \"mechanics\" run is a quasi-static load ramp without checkpoints; run it again (with --force)")]
    Mechanics,
}

fn reasons_text(skipped: &[(PathBuf, CheckpointError)]) -> String {
    if skipped.is_empty() {
        return String::new();
    }
    let why: Vec<String> = skipped
        .iter()
        .map(|(p, e)| format!("{}: {e}", p.display()))
        .collect();
    format!(" ({})", why.join("; "))
}

/// Why an output folder cannot take a run.
#[derive(Debug, thiserror::Error)]
pub enum OutputFolderError {
    /// It holds a previous run's outputs (and `--force` was not given).
    #[error("--out {}: it holds the outputs of a previous run{}; `--force` overwrites them, or choose another output folder", dir.display(), if *resumable { "; `--resume` continues it from its newest checkpoint" } else { "" })]
    PreviousRun {
        /// The folder.
        dir: PathBuf,
        /// It has checkpoints.
        resumable: bool,
    },
    /// Another process is writing into it.
    #[error("--out {}: another mefsim (PID {holder}) is writing into it; wait for it to finish, or choose another output folder", dir.display())]
    Locked {
        /// The folder.
        dir: PathBuf,
        /// The PID the lock file records.
        holder: String,
    },
    /// It holds a `vtu/` or `png/` folder that mefsim did not write.
    #[error("--out {}: it already holds a {sub}/ folder that mefsim did not write; choose another output folder", dir.display())]
    Foreign {
        /// The folder.
        dir: PathBuf,
        /// `vtu` or `png`.
        sub: &'static str,
    },
}

/// Writing an output failed.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {}: {source}", path.display())]
pub struct OutputError {
    /// The file or folder.
    pub path: PathBuf,
    /// The cause.
    pub source: Box<dyn std::error::Error + Send + Sync>,
}

impl OutputError {
    /// Writing `path` failed with `source`. A writer's own "cannot write" error is reduced to
    /// its cause, so that the message names the file once.
    pub fn new(
        path: impl Into<PathBuf>,
        source: impl Into<Box<dyn std::error::Error + Send + Sync>>,
    ) -> Self {
        type Boxed = Box<dyn std::error::Error + Send + Sync>;
        let source: Boxed = source.into();
        let source: Boxed = match source.downcast::<VtuError>() {
            Ok(e) => match *e {
                VtuError::Io { source, .. } => Box::new(source),
                other => Box::new(other),
            },
            Err(s) => match s.downcast::<PngError>() {
                Ok(e) => match *e {
                    PngError::Io { source, .. } => Box::new(source),
                    other => Box::new(other),
                },
                Err(s) => s,
            },
        };
        Self {
            path: path.into(),
            source,
        }
    }
}

/// The failure of a simulation run.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// Invalid scenario.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Invalid input other than a scenario key.
    #[error(transparent)]
    Input(#[from] InputError),
    /// Writing outputs failed.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// An EP step failed.
    #[error(transparent)]
    Step(#[from] StepFailure),
    /// The coupled mechanics failed.
    #[error(transparent)]
    Coupling(#[from] CouplingError),
    /// A quasi-static mechanics increment failed.
    #[error(transparent)]
    Mechanics(#[from] MechanicsError),
    /// An element of a converged mechanics state is inverted (stress recovery).
    #[error("element {} is inverted (J = {:.3e} at ({:.3}, {:.3}))", .0.element, .0.j, .0.position[0], .0.position[1])]
    Recovery(Inversion),
    /// The symbolic analysis of the mechanics Jacobian failed.
    #[error("mechanics symbolic analysis: {0}")]
    Symbolic(SparseDirectError),
    /// The caller asked the run to stop ([`crate::sim::scenario::RunOptions::stop`]).
    #[error("interrupted at t = {t}{}", match checkpoint { Some(p) => format!("; --resume (Python: resume=True) continues it from {}", p.display()), None => String::new() })]
    Interrupted {
        /// The time reached.
        t: f64,
        /// The checkpoint written at `t` (none where the run has no checkpoints).
        checkpoint: Option<PathBuf>,
    },
}

impl From<ResumeError> for SimError {
    fn from(e: ResumeError) -> Self {
        Self::Input(InputError::Resume(e))
    }
}

impl From<OutputFolderError> for SimError {
    fn from(e: OutputFolderError) -> Self {
        Self::Input(InputError::OutputFolder(e))
    }
}

impl From<BcError> for SimError {
    fn from(e: BcError) -> Self {
        Self::Input(InputError::Boundary(e))
    }
}

fn step_category(e: &StepError) -> ErrorCategory {
    match e {
        StepError::NonFinite { .. } => ErrorCategory::Numerical,
        StepError::Unstable { .. }
        | StepError::Operator { .. }
        | StepError::Regions { .. }
        | StepError::MixedModels { .. }
        | StepError::TwoStepGates { .. }
        | StepError::Adaptive { .. } => ErrorCategory::Input,
        StepError::Direct(_) | StepError::Iterative(_) => ErrorCategory::LinearSolver,
    }
}

fn mechanics_category(e: &MechanicsError) -> ErrorCategory {
    match e {
        MechanicsError::NoConvergence { .. } => ErrorCategory::Nonlinear,
        MechanicsError::Inverted { .. } => ErrorCategory::Inverted,
        MechanicsError::NonFinite { .. } => ErrorCategory::Numerical,
        MechanicsError::Linear { .. } => ErrorCategory::LinearSolver,
    }
}

impl SimError {
    /// The kind of failure.
    pub fn category(&self) -> ErrorCategory {
        match self {
            Self::Config(_) | Self::Input(_) => ErrorCategory::Input,
            Self::Output(_) => ErrorCategory::Output,
            Self::Step(f) => step_category(&f.source),
            Self::Mechanics(e) => mechanics_category(e),
            Self::Recovery(_) => ErrorCategory::Inverted,
            Self::Symbolic(_) => ErrorCategory::LinearSolver,
            Self::Interrupted { .. } => ErrorCategory::Interrupted,
            Self::Coupling(c) => match c {
                CouplingError::Outside { .. } => ErrorCategory::Input,
                CouplingError::Inverted { .. } | CouplingError::InvertedAt { .. } => {
                    ErrorCategory::Inverted
                }
                CouplingError::Mechanics(e)
                | CouplingError::Update { source: e, .. }
                | CouplingError::Ramp { source: e, .. } => mechanics_category(e),
                CouplingError::Step(f) => step_category(&f.source),
                CouplingError::FixedPointNotConverged { .. } => ErrorCategory::Nonlinear,
                CouplingError::Ellipticity(_) => ErrorCategory::Ellipticity,
            },
        }
    }

    /// Writing `path` failed with `source`.
    pub fn output(
        path: impl Into<PathBuf>,
        source: impl Into<Box<dyn std::error::Error + Send + Sync>>,
    ) -> Self {
        Self::Output(OutputError::new(path, source))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Goal: an output failure names the file once, also when the writer's own error already
    /// said "cannot write <file>" (a full disk under a VTU or PNG writer).
    #[test]
    fn output_errors_name_the_file_once() {
        let io = || std::io::Error::new(std::io::ErrorKind::StorageFull, "No space left on device");
        let vtu = VtuError::Io {
            path: "out/vtu/state_00000001.vtu".into(),
            source: io(),
        };
        let e = OutputError::new("out/vtu/state_00000001.vtu", vtu);
        assert_eq!(
            e.to_string(),
            "cannot write out/vtu/state_00000001.vtu: No space left on device"
        );
        let png = PngError::Io {
            path: "out/png/V.png".into(),
            source: io(),
        };
        assert_eq!(
            OutputError::new("out/png/V.png", png).to_string(),
            "cannot write out/png/V.png: No space left on device"
        );
        assert_eq!(
            OutputError::new("out/probes.csv", io()).to_string(),
            "cannot write out/probes.csv: No space left on device"
        );
    }
}
