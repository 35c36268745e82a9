//! The application layer behind the `mefsim` command: scenario runner and benchmarks.
//!
//! Owns the mapping from a validated [`Scenario`](crate::io::config::Scenario) to a mesh, a
//! stepper, stimuli and probes; the time loop with its outputs (VTU/PVD, PNG, probes.csv,
//! summary.json); and the error classes with their exit codes:
//!
//! | code | meaning |
//! |------|---------|
//! | 0 | success |
//! | 1 | I/O failure while writing outputs |
//! | 2 | invalid input: scenario key, value, mesh file, probe outside the mesh, unstable Δt |
//! | 3 | numerical failure: NaN/Inf in the state (time, node and value are reported) |
//! | 4 | linear-solver failure (matrix not positive definite, CG not converged, singular saddle point) |
//! | 5 | mechanics Newton did not converge (after line search and step cuts; residual history reported) |
//! | 6 | an element inverts (J ≤ 0; element, position and J reported) |
//! | 7 | loss of ellipticity of d(σ) during a coupled run (time, element, position, σ, eigenvalues) |

pub mod bench;
pub mod reproduce;
pub mod sweep;

use crate::io::config::ConfigError;

/// A failure of a `mefsim` command, classified by exit code.
#[derive(Debug, thiserror::Error)]
pub enum AppError {
    /// Invalid scenario.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Invalid input other than a scenario key (mesh file, probe position, stimulus region,
    /// unstable time step).
    #[error("{0}")]
    Input(String),
    /// Writing outputs failed.
    #[error("{0}")]
    Output(String),
    /// NaN/Inf in the state.
    #[error("{0}")]
    Numerical(String),
    /// A linear solver failed.
    #[error("{0}")]
    LinearSolver(String),
    /// Newton's method did not converge.
    #[error("{0}")]
    Nonlinear(String),
    /// An element inverted (J ≤ 0).
    #[error("{0}")]
    Inverted(String),
    /// d(σ) lost positive definiteness during a coupled run.
    #[error("{0}")]
    Ellipticity(String),
}

impl AppError {
    /// Process exit code of this error class.
    pub fn exit_code(&self) -> i32 {
        match self {
            AppError::Output(_) => 1,
            AppError::Config(_) | AppError::Input(_) => 2,
            AppError::Numerical(_) => 3,
            AppError::LinearSolver(_) => 4,
            AppError::Nonlinear(_) => 5,
            AppError::Inverted(_) => 6,
            AppError::Ellipticity(_) => 7,
        }
    }
}

impl From<crate::sim::SimError> for AppError {
    fn from(e: crate::sim::SimError) -> Self {
        use crate::sim::{ErrorCategory as C, SimError};
        match e {
            SimError::Config(c) => AppError::Config(c),
            other => {
                let m = other.to_string();
                match other.category() {
                    C::Output => AppError::Output(m),
                    C::Input => AppError::Input(m),
                    C::Numerical => AppError::Numerical(m),
                    C::LinearSolver => AppError::LinearSolver(m),
                    C::Nonlinear => AppError::Nonlinear(m),
                    C::Inverted => AppError::Inverted(m),
                    C::Ellipticity => AppError::Ellipticity(m),
                }
            }
        }
    }
}
