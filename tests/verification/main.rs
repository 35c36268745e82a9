//! Verification: every discretisation's convergence rates and every model's oracle (closed
//! forms, independent integrations, published values), one module per part of the source.
//!
//! | module | source | what |
//! |---|---|---|
//! | `diffusion_rates` | `fem`, `solvers::monodomain` | P1 diffusion L²/H¹ rates, backward Euler rate 1 |
//! | `electrophysiology` | `solvers::monodomain`, `analysis` | McKean front speed, CV ∝ √D, explicit stability, spiral core, SBDF2's second order (manufactured solution, front speed, spiral period) |
//! | `hdiv_mixed_poisson` | `fem::hdiv` | RT0/BDM1 mixed Poisson rates |
//! | `ionic_models` | `physics::ionic`, `solvers::reaction` | every model's action potential against a stiff reference integration, first order in Δt, both gate schemes |
//! | `ionic_spirals` | `physics::ionic`, `sim::observers::tips` | an S1–S2 spiral of every other model (Mitchell–Schaeffer, minimal model EPI, Fenton–Karma BR): re-entry, its period, a tip |
//! | `ionic_tissue` | `physics::ionic`, `solvers::monodomain` | planar CV of every model under Δt and h refinement |
//! | `maps` | `analysis::maps` | CV estimators' rates, a planar wave's uniform APD/CV/DI, the stretched target pattern's CV field against its probe pairs |
//! | `mechanics` | `solvers::mechanics::taylor_hood` | uniaxial stretch closed form, FD Jacobians, MMS rates, quadratic Newton |
//! | `mixed_primal` | `solvers::mechanics::mixed_primal` | uniaxial stress, agreement with Taylor–Hood |
//! | `mixed_primal_rates` | `solvers::mechanics::mixed_primal` | MMS rates at small and finite strain |
//! | `coupling` | `coupling` | planar-front CV ratios against √q(s), staggered → fixed point at first order |
//! | `properties` | `mesh`, `physics::diffusion` | proptest invariants |
//! | `sac` | `physics::sac`, `coupling::transfers`, `solvers::monodomain` | the rest state under a uniform stretch against its closed-form root, the ectopic-beat threshold against a 0D RK4 integration |
//! | `regions` | `mesh::regions`, `sim::regions` | a front into a slower region, around a scar, re-entry, regions that change nothing |
//! | `tissue` | `fem::fibres`, `physics::diffusion`, `sim::tissue` | CV along and across fibres, rotated fibres |
//! | `tissue_mechanics` | `solvers::mechanics::element_law`, both formulations | uniaxial stretch along and across the fibre, passive and stiff layers, FD Jacobians of per-element laws |

#[path = "../common/mod.rs"]
mod common;

mod coupling;
mod diffusion_rates;
mod electrophysiology;
mod hdiv_mixed_poisson;
mod ionic_models;
mod ionic_spirals;
mod ionic_tissue;
mod maps;
mod mechanics;
mod mixed_primal;
mod mixed_primal_rates;
mod properties;
mod regions;
mod sac;
mod tissue;
mod tissue_mechanics;
