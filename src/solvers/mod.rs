//! Solvers: sparse linear systems and time stepping.
//!
//! * [`linear`]: faer's supernodal sparse Cholesky (symbolic analysis once, numeric factorisation
//!   into a reused buffer) and a Jacobi-preconditioned conjugate gradient, both for the symmetric
//!   positive-definite systems M + Δt K of the diffusion step.
//! * [`monodomain`]: the paper's semi-implicit backward-Euler step of the excitable medium
//!   (diffusion implicit, reaction explicit) and an explicit variant with an enforced stability
//!   bound.

pub mod linear;
pub mod monodomain;

pub use linear::{CgError, CgInfo, CgParams, ConjugateGradient, LinearSolverError, SparseCholesky};
pub use monodomain::{
    EpState, LinearSolverKind, MassKind, MonodomainParams, MonodomainStepper, StepError,
    StepTimings, TimeScheme,
};
