//! Exit codes: the one place that maps a failure's category to the process status.

use mefsim::sim::{ErrorCategory, SimError};
use mefsim::studies::StudyError;
use std::process::ExitCode;

/// The exit codes, as `mefsim --help` lists them.
pub const EXIT_CODES: &str = "\
Exit codes:
  0  success (also a run that ends as a propagation fault: a result, see summary.json)
  1  I/O failure while writing outputs (the outputs written so far stay valid)
  2  invalid input: a command-line flag, a scenario key or value, a mesh file, a probe outside
     the mesh, a stimulus that touches no node, an unstable dt, boundary conditions, --resume
     without a usable checkpoint, an output folder holding a previous run
  3  numerical failure: NaN/Inf in the state (time, node and value are reported)
  4  linear-solver failure
  5  the mechanics Newton (or the coupled fixed point) did not converge (residual history
     reported)
  6  an element inverts, J <= 0 (element, position and J reported)
  7  loss of ellipticity of d(sigma) during a coupled run (time, element, position, sigma and
     the eigenvalues reported)
  130  mefsim run stopped by Ctrl-C (or SIGTERM) after a checkpoint of its current step;
       --resume continues it (a mechanics-only run stops between load increments and has
       no checkpoints: run it again)

Examples:
  mefsim run scenarios/target-pattern-rest.toml
  mefsim run scenarios/target-pattern-rest.toml --out /tmp/tp --set diffusion.d0=2 --set time.t_end=50
  mefsim check scenarios/target-pattern-rest.toml
  mefsim config --default > my-scenario.toml";

/// The exit code of a failure category.
pub fn code(category: ErrorCategory) -> u8 {
    match category {
        ErrorCategory::Output => 1,
        ErrorCategory::Input => 2,
        ErrorCategory::Numerical => 3,
        ErrorCategory::LinearSolver => 4,
        ErrorCategory::Nonlinear => 5,
        ErrorCategory::Inverted => 6,
        ErrorCategory::Ellipticity => 7,
        ErrorCategory::Interrupted => 130,
    }
}

/// A failure of a command.
#[derive(Debug, thiserror::Error)]
pub enum CommandError {
    /// A run failed.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// A study failed.
    #[error(transparent)]
    Study(#[from] StudyError),
    /// Flags that cannot be used together or values out of range that clap does not check.
    #[error("{0}")]
    Usage(String),
}

impl From<mefsim::io::config::ConfigError> for CommandError {
    fn from(e: mefsim::io::config::ConfigError) -> Self {
        Self::Sim(SimError::Config(e))
    }
}

impl CommandError {
    fn category(&self) -> ErrorCategory {
        match self {
            Self::Sim(e) => e.category(),
            Self::Study(e) => e.category(),
            Self::Usage(_) => ErrorCategory::Input,
        }
    }
}

/// Reports the outcome of a command: nothing on success, `error: …` and the exit code of its
/// category on failure.
pub fn report(result: Result<(), CommandError>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(code(e.category()))
        }
    }
}
