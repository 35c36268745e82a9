//! # mefsim — mechano-electric feedback in active deformable media
//!
//! An excitable reaction–diffusion system (Nash–Panfilov / Aliev–Panfilov kinetics) on 2D
//! unstructured triangle meshes, built to be coupled to finite elasticity through a
//! stress-dependent diffusion tensor (Cherubini, Filippi, Gizzi, Ruiz-Baier, "A note on
//! stress-driven anisotropic diffusion and its role in active deformable media").
//!
//! ## Module map (each layer uses only the ones above it)
//! - [`mesh`]: reference-configuration triangle meshes, generators, Gmsh import, point location.
//! - [`fem`]: quadrature, P1 and P2 elements, sparse assembly into a fixed pattern with a
//!   per-quadrature-point diffusion tensor, mixed-element sparsity, nested-dissection orders.
//! - [`physics`]: ionic kinetics (eq. 2.3), active tension (eq. 2.2), diffusion law (eq. 2.5),
//!   incompressible Mooney–Rivlin with active stress (eq. 2.4), stimuli.
//! - [`solvers`]: sparse Cholesky / CG, the semi-implicit monodomain step, the saddle-point
//!   LDLᵀ, Newton for the Taylor–Hood finite-strain mechanics.
//! - [`coupling`]: the EP ↔ mechanics transfers (potential → tension, stress → diffusion) and
//!   the ellipticity check of d(σ).
//! - [`analysis`]: activation times, probes, conduction velocities.
//! - [`io`]: scenario configuration, VTU/PVD, PNG, CSV/JSON.
//! - [`app`]: the scenario runner and benchmarks behind the `mefsim` command.
//!
//! ## Limitations (this version)
//! Electrophysiology and mechanics run as separate models: the excitable medium lives on the
//! fixed reference body with D = D0·A (constant anisotropy A), and the mechanics takes a uniform
//! Ta; the stress-assisted coupling comes next. In an exactly incompressible isotropic material a
//! purely hydrostatic active stress Ta·I is absorbed by the pressure (u and σ unchanged, p → p +
//! Ta; tested), so only the fibre active-stress option or the penalty variant lets Ta deform the
//! body.
#![deny(missing_docs)]
// Index loops mirror the formulas (k_e[i][j] = …) in element kernels, and `!(x > 0.0)` is the
// NaN-aware test (it is true for NaN, which `x <= 0.0` is not): both are intended.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

pub mod analysis;
pub mod coupling;
pub mod fem;
pub mod io;
pub mod mesh;
pub mod physics;
pub mod sim;
pub mod solvers;
pub mod studies;
