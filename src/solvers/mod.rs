//! Solvers: sparse linear systems and time stepping.
//!
//! * [`linear`]: faer's supernodal sparse Cholesky (symbolic analysis once, numeric factorisation
//!   into a reused buffer) and a Jacobi-preconditioned conjugate gradient, both for the symmetric
//!   positive-definite systems M + Δt K of the diffusion step.
//! * [`increment_cg`]: the fused CG of the monodomain step, solved for the diffusion increment
//!   with the operator stored in single (or double) precision.
//! * [`monodomain`]: the paper's semi-implicit backward-Euler step of the excitable medium
//!   (diffusion implicit, reaction explicit) and an explicit variant with an enforced stability
//!   bound.
//! * [`step_control`]: adaptive SBDF2 steps for quiescent phases (variable-step coefficients,
//!   the local error estimate, the choice of the next step).
//! * [`newton`]: Newton parameters and report.
//! * [`sparse_direct`]: sparse direct solver (regularised LDLᵀ or LU, reusable symbolic
//!   analysis, iterative refinement) for the Newton systems of both mechanics formulations:
//!   symmetric indefinite saddle points (Taylor–Hood) and non-symmetric matrices on a
//!   symmetric pattern (mixed-primal).
//! * [`mechanics`]: quasi-static finite-strain mechanics in two discretisations, Taylor–Hood
//!   P2/P1 and mixed-primal RT0/BDM1/P0 (the paper's), with one Newton driver (consistent
//!   tangent, line search, load increments and step cuts) and stress recovery.

pub mod increment_cg;
pub mod linear;
pub mod mechanics;
pub mod monodomain;
pub mod newton;
pub mod reaction;
pub mod sparse_direct;
pub mod static_pivot_lu;
pub mod step_control;

pub use linear::{CgError, CgInfo, CgParams, ConjugateGradient, LinearSolverError, SparseCholesky};
pub use monodomain::{
    EpState, LinearSolverKind, MassKind, MonodomainParams, MonodomainStepper, OperatorPrecision,
    RegionalKinetics, StepError, StepFailure, StepTimings, TimeScheme, TwoStep,
};
pub use sparse_direct::{
    DirectFactorInfo, DirectMethod, DirectSolveInfo, PivotSigns, SparseDirectError,
    SparseDirectParams, SparseDirectSolver,
};
