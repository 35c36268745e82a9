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
//! * [`newton`]: Newton parameters, report and errors.
//! * [`saddle`]: sparse direct solver (regularised LDLᵀ or LU, reusable symbolic analysis,
//!   iterative refinement) for the symmetric indefinite saddle-point Jacobians of the mixed
//!   mechanics.
//! * [`mechanics`]: quasi-static finite-strain Taylor–Hood P2/P1 mechanics with Newton, line
//!   search, load increments and step cuts.
//! * [`formulation`]: one solver type over both mechanics discretisations.
//! * [`mixed_primal`]: the same problem with row-wise RT0 stress, stabilised BDM1 displacement
//!   and P0 pressure (the paper's discretisation), Newton with the consistent tangent, LU.

pub mod formulation;
pub mod increment_cg;
pub mod linear;
pub mod mechanics;
pub mod mixed_primal;
pub mod monodomain;
pub mod newton;
pub mod recovery;
pub mod saddle;

pub use linear::{CgError, CgInfo, CgParams, ConjugateGradient, LinearSolverError, SparseCholesky};
pub use monodomain::{
    EpState, LinearSolverKind, MassKind, MonodomainParams, MonodomainStepper, OperatorPrecision,
    StepError, StepFailure, StepTimings, TimeScheme,
};
pub use saddle::{
    PivotSigns, SaddleError, SaddleFactorInfo, SaddleMethod, SaddleParams, SaddlePointSolver,
    SaddleSolveInfo,
};
