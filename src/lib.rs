//! # mefsim — mechano-electric feedback in active deformable media
//!
//! An excitable reaction–diffusion system (Nash–Panfilov / Aliev–Panfilov kinetics, paper eq.
//! 2.3) on 2D unstructured triangle meshes, coupled to quasi-static finite elasticity
//! (incompressible Mooney–Rivlin with active stress, eqs. 2.2 and 2.4) through a
//! stress-dependent diffusion tensor (eq. 2.5) (Cherubini, Filippi, Gizzi, Ruiz-Baier, "A note
//! on stress-driven anisotropic diffusion and its role in active deformable media").
//!
//! ## Module map (each layer uses only the ones above it; docs/architecture.md)
//! - [`mesh`]: reference-configuration triangle meshes, generators, Gmsh import, point location.
//! - [`fem`]: quadrature, P1 and P2 elements, RT0/BDM1, sparse assembly into a fixed pattern
//!   with a per-quadrature-point diffusion tensor, mixed-element sparsity, nested dissection.
//! - [`physics`]: pointwise laws: ionic kinetics (eq. 2.3), active tension (eq. 2.2), the
//!   diffusion law (eq. 2.5, a trait), Mooney–Rivlin with active stress (eq. 2.4), stimuli.
//! - [`solvers`]: sparse Cholesky and CG, the semi-implicit monodomain step, the sparse direct
//!   solver of the Newton systems, and the finite-strain mechanics in two discretisations
//!   (Taylor–Hood, mixed-primal) with one Newton driver.
//! - [`coupling`]: the EP ↔ mechanics coupling: the mechanics on its mesh, the transfers
//!   (potential → tension, stress → diffusion), the strategies (staggered, fixed point) and the
//!   ellipticity policy.
//! - [`analysis`]: activation times, probes, conduction velocities, spiral tips, ellipticity,
//!   convergence orders.
//! - [`io`]: scenario configuration, VTU/PVD, PNG figures, CSV tables, checkpoints, atomic files.
//! - [`sim`]: the [`sim::Simulation`] and its time loop, the observers that watch a run, the
//!   checkpointer, summary.json, and a scenario file made into these parts.
//! - [`studies`]: `reproduce`, `sweep` and `bench`, programs of many runs.
//!
//! The `mefsim` binary (src/cli) parses a command, calls the library and maps failures to exit
//! codes.
//!
//! ## Limitations
//! 2D only (triangles); one ionic model (Aliev–Panfilov) and one diffusion law in the scenario
//! files (a program may couple its own [`physics::DiffusionLaw`]); a constant base anisotropy
//! and one fibre direction for the active stress. In an exactly incompressible isotropic body
//! the paper's purely hydrostatic active stress Tₐ·I is absorbed by the pressure (u and σ
//! unchanged, p → p + Tₐ; tested), so only the fibre active stress or the nearly
//! incompressible variant lets Tₐ deform the body.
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
