//! # mefsim — mechano-electric feedback in active deformable media
//!
//! An excitable reaction–diffusion system (Nash–Panfilov / Aliev–Panfilov kinetics, paper eq.
//! 2.3) on 2D unstructured triangle meshes, coupled to quasi-static finite elasticity
//! (incompressible Mooney–Rivlin with active stress, eqs. 2.2 and 2.4) through a
//! stress-dependent diffusion tensor (eq. 2.5) (Cherubini, Filippi, Gizzi, Ruiz-Baier, "A note
//! on stress-driven anisotropic diffusion and its role in active deformable media"). Beyond the
//! paper: three more ionic models, fibred and heterogeneous tissue, a stretch-activated
//! current, and studies of many runs (sweeps, fits to an activation map).
//!
//! ## Module map (each layer uses only the ones above it; docs/architecture.md)
//! - [`mesh`]: reference-configuration triangle meshes, generators, Gmsh import, point location.
//! - [`fem`]: quadrature, P1 and P2 elements, RT0/BDM1, sparse assembly into a fixed pattern
//!   with a per-quadrature-point diffusion tensor, mixed-element sparsity, nested dissection.
//! - [`physics`]: pointwise laws: the ionic models (Aliev–Panfilov, eq. 2.3; Mitchell–Schaeffer,
//!   Fenton–Karma, Bueno-Orovio), active tension (eq. 2.2), the stretch-activated current, the
//!   diffusion law (eq. 2.5 and its fibred-tissue form, a trait), Mooney–Rivlin with active
//!   stress (eq. 2.4), the fibre reinforcement, stimuli.
//! - [`solvers`]: sparse Cholesky and CG, the semi-implicit monodomain step, the sparse direct
//!   solver of the Newton systems, and the finite-strain mechanics in two discretisations
//!   (Taylor–Hood, mixed-primal) with one Newton driver.
//! - [`coupling`]: the EP ↔ mechanics coupling: the mechanics on its mesh, the transfers
//!   (potential → tension, stress → diffusion), the strategies (staggered, fixed point) and the
//!   ellipticity policy.
//! - [`analysis`]: activation times, probes, conduction velocities, action potentials, per-beat
//!   maps (APD, diastolic interval, CV vectors), spiral tips, ellipticity, convergence orders.
//! - [`io`]: scenario configuration, VTU/PVD, PNG figures, CSV tables, checkpoints, atomic files.
//! - [`sim`]: the [`sim::Simulation`] and its time loop, the observers that watch a run, the
//!   checkpointer, summary.json, and a scenario file made into these parts.
//! - [`studies`]: programs over the library: `reproduce` (the paper's figures), `sweep`, `fit`
//!   (parameters fitted to an activation map), `cell` (one cell's kinetics) and `bench`.
//!
//! The `mefsim` binary (src/cli) parses a command, calls the library and maps failures to exit
//! codes.
//!
//! ## Limitations
//! 2D only (triangles) and the monodomain equation. The ionic models are four phenomenological
//! ones (docs/ionic-models.md), one per run: a region may change the model's parameters, not the
//! model. The reaction step is explicit, so Δt is bounded by its stability (checked before a
//! run). The scenario files have one diffusion law, the paper's d(σ), on isotropic tissue or on
//! a fibred tissue tensor in one of two combinations (docs/tissue.md); a program may couple its
//! own [`physics::DiffusionLaw`]. A fibre field gives one fibre per element (at its centroid),
//! read by the tissue tensor, the fibre reinforcement and the fibre active stress, and no sheet
//! direction. In an exactly incompressible isotropic body the paper's purely hydrostatic active
//! stress Tₐ·I is absorbed by the pressure (u and σ unchanged, p → p + Tₐ; tested), so only the
//! fibre active stress or the nearly incompressible variant lets Tₐ deform the body.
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
