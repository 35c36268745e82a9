//! Quasi-static finite-strain mechanics (paper eqs. 2.2 and 2.4, total Lagrangian): what both
//! discretisations share, and [`Mechanics`], one solver over them.
//!
//! * [`taylor_hood`]: P2 displacement, P1 pressure, the symmetric saddle-point Jacobian.
//! * [`mixed_primal`]: row-wise RT0 stress, stabilised BDM1 displacement, P0 pressure (the
//!   paper's discretisation), a non-symmetric Jacobian.
//! * [`newton`]: the one Newton driver of both (consistent tangent, line search, step cuts).
//! * [`recovery`]: element means and vertex fields of a state for output.
//!
//! Shared here: the constitutive model (Mooney–Rivlin with active stress, exact or penalised
//! incompressibility), the boundary conditions and their errors, the failure of a solve, and
//! the kinematics and stresses at a point. [`Mechanics`] gives the runners and the coupling the
//! reference state, Newton increments with step cuts, point evaluations (for the mixed-primal
//! formulation the stress is its unknown P_h, so the diffusion law reads it directly), element
//! means and their vertex projection.

pub mod element_law;
pub mod mixed_primal;
pub mod newton;
pub mod recovery;
mod rigid;
pub mod taylor_hood;

pub use element_law::{ElementLaw, TissueMechanics};
pub use mixed_primal::{MixedPrimal, MixedPrimalParams, MixedPrimalSolver};
pub use taylor_hood::{Constraint, TaylorHood, TaylorHoodSolver};

use crate::fem::QuadratureRule;
use crate::physics::hyperelastic::{ActiveStress, MooneyRivlin};
use crate::solvers::newton::NewtonInfo;
use crate::solvers::{SparseDirectError, SparseDirectParams};
use nalgebra::Matrix2;
use rayon::prelude::*;
use std::sync::Arc;

/// How incompressibility is imposed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Incompressibility {
    /// J = 1 exactly (Lagrange-multiplier pressure), the paper's model.
    Exact,
    /// Nearly incompressible: p = p₀ − κ(J − 1) (perturbed Lagrangian), κ the bulk modulus.
    Penalty {
        /// Bulk modulus κ > 0 (stress units).
        bulk_modulus: f64,
    },
}

/// The constitutive model of the mechanics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MechanicsModel {
    /// Passive law.
    pub material: MooneyRivlin,
    /// How Tₐ enters the stress.
    pub active: ActiveStress,
    /// Exact or penalised incompressibility.
    pub incompressibility: Incompressibility,
}

impl Default for MechanicsModel {
    fn default() -> Self {
        Self {
            material: MooneyRivlin::default(),
            active: ActiveStress::Isotropic,
            incompressibility: Incompressibility::Exact,
        }
    }
}

/// A prescribed displacement component as a function of time t and load factor s ∈ [0, 1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DisplacementLaw {
    /// u = s·value: reached at the end of the load ramp, held afterwards.
    Ramp {
        /// Final displacement.
        value: f64,
    },
    /// The paper's pacing law u = A sin²(π(t − t*)/T) for t ≥ t*, 0 before.
    Sin2Pulse {
        /// A (length).
        amplitude: f64,
        /// T (time).
        period: f64,
        /// t* (time).
        start: f64,
    },
}

impl DisplacementLaw {
    /// Zero displacement (clamped or roller component).
    pub const ZERO: Self = Self::Ramp { value: 0.0 };

    /// Value at time `t` and load factor `s`.
    pub fn value(&self, t: f64, s: f64) -> f64 {
        match *self {
            Self::Ramp { value } => s * value,
            Self::Sin2Pulse {
                amplitude,
                period,
                start,
            } => {
                if t < start {
                    0.0
                } else {
                    let x = (std::f64::consts::PI * (t - start) / period).sin();
                    amplitude * x * x
                }
            }
        }
    }

    /// Whether the value depends on time (not only on the load factor).
    pub fn is_time_dependent(&self) -> bool {
        matches!(self, Self::Sin2Pulse { .. })
    }
}

/// Which displacement components a condition fixes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Component {
    /// u_x only.
    X,
    /// u_y only.
    Y,
    /// Both.
    Both,
}

impl Component {
    fn list(self) -> &'static [usize] {
        match self {
            Self::X => &[0],
            Self::Y => &[1],
            Self::Both => &[0, 1],
        }
    }
}

/// Condition on the boundary edges carrying one tag.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EdgeCondition {
    /// No constraint (zero traction).
    TractionFree,
    /// u = 0.
    Clamped,
    /// Normal component 0, tangential free (the side must be straight and axis-aligned).
    Roller,
    /// Prescribed component(s) following a law.
    Displacement {
        /// Components fixed.
        component: Component,
        /// Their value.
        law: DisplacementLaw,
    },
}

/// Boundary conditions of the mechanics problem.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MechanicsBcs {
    /// (boundary tag, condition); untagged edges are traction free.
    pub edges: Vec<(i32, EdgeCondition)>,
    /// Points (mesh vertices) whose listed components are held at zero (e.g. to remove a
    /// rigid translation).
    pub pinned: Vec<([f64; 2], Component)>,
}

/// Why boundary conditions were rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BcError {
    /// No boundary edge carries the tag.
    #[error("no boundary edge has tag {tag}")]
    UnknownTag {
        /// The tag.
        tag: i32,
    },
    /// A roller on a side that is not straight and aligned with x or y.
    #[error(
        "roller on tag {tag}: the side is not a straight axis-aligned line (edge {a:?}–{b:?})"
    )]
    RollerNotAxisAligned {
        /// The tag.
        tag: i32,
        /// Offending edge start.
        a: [f64; 2],
        /// Offending edge end.
        b: [f64; 2],
    },
    /// Mixed-primal: one displacement component prescribed on a side that is neither normal
    /// nor tangential to it (the BDM1 dofs are normal moments per edge).
    #[error(
        "tag {tag}: mechanics.formulation = \"mixed-primal\" prescribes a normal or a tangential displacement per edge, but a single component is given on a side that is neither normal nor tangential to it (edge {a:?}–{b:?}); prescribe both components, or use an axis-aligned side, or Taylor–Hood"
    )]
    ComponentNotAligned {
        /// The tag.
        tag: i32,
        /// Offending edge start.
        a: [f64; 2],
        /// Offending edge end.
        b: [f64; 2],
    },
    /// Two conditions prescribe different values for the same dof.
    #[error("conflicting conditions on component {component} at node ({x:.4}, {y:.4})", x = position[0], y = position[1])]
    Conflict {
        /// Node position.
        position: [f64; 2],
        /// 0 = x, 1 = y.
        component: usize,
    },
    /// A pinned point is not a mesh vertex.
    #[error("pinned point ({x}, {y}) is not a mesh vertex (nearest vertex at distance {distance:.3e})", x = point[0], y = point[1])]
    PinNotAVertex {
        /// Requested point.
        point: [f64; 2],
        /// Distance to the nearest vertex.
        distance: f64,
    },
    /// The constraints leave a rigid motion free.
    #[error("the boundary conditions leave a rigid-body {mode} free{}: constrain more displacement components (e.g. pin a point or clamp an edge)", on_piece(piece))]
    RigidMotion {
        /// "translation in x", "translation in y", "rotation", or a combination.
        mode: String,
        /// The piece, for a body in several pieces.
        piece: Option<PieceOfBody>,
    },
    /// Exactly incompressible and a constant pressure invisible to the free dofs: p undetermined.
    #[error("a constant pressure{} does no work on the free displacements (the boundary is fully prescribed, or confined by rollers and prescribed normal displacements): with exact incompressibility the pressure is then undetermined up to a constant; leave part of the boundary traction-free or use the penalty variant", on_piece(piece))]
    PressureUndetermined {
        /// The piece, for a body in several pieces.
        piece: Option<PieceOfBody>,
    },
}

/// One piece of a body in several pieces, as a boundary-condition error names it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PieceOfBody {
    /// 1-based number, pieces ordered by their lowest node.
    pub number: usize,
    /// How many pieces the body has.
    pub count: usize,
    /// The piece's bounding box (min, max).
    pub bounding_box: ([f64; 2], [f64; 2]),
}

fn on_piece(piece: &Option<PieceOfBody>) -> String {
    match piece {
        None => String::new(),
        Some(p) => {
            let (lo, hi) = p.bounding_box;
            format!(
                " on piece {} of {} of the mesh (in [{}, {}]–[{}, {}]; each piece needs its own constraints)",
                p.number, p.count, lo[0], lo[1], hi[0], hi[1]
            )
        }
    }
}

impl MechanicsBcs {
    /// The uniaxial stretch of a generated rectangle: left side u_x = 0, right side
    /// u_x = `displacement` (ramped), `pin` held in both components, top and bottom free.
    pub fn uniaxial_stretch(displacement: f64, pin: [f64; 2]) -> Self {
        Self {
            edges: vec![
                (
                    crate::mesh::side::LEFT,
                    EdgeCondition::Displacement {
                        component: Component::X,
                        law: DisplacementLaw::ZERO,
                    },
                ),
                (
                    crate::mesh::side::RIGHT,
                    EdgeCondition::Displacement {
                        component: Component::X,
                        law: DisplacementLaw::Ramp {
                            value: displacement,
                        },
                    },
                ),
            ],
            pinned: vec![(pin, Component::Both)],
        }
    }
}

impl MechanicsBcs {
    /// The state of the paper's pacing protocol at its peak: left side clamped, right side
    /// u = (`displacement`, 0) (ramped), top and bottom free.
    pub fn clamped_pull(displacement: f64) -> Self {
        Self {
            edges: vec![
                (crate::mesh::side::LEFT, EdgeCondition::Clamped),
                (
                    crate::mesh::side::RIGHT,
                    EdgeCondition::Displacement {
                        component: Component::X,
                        law: DisplacementLaw::Ramp {
                            value: displacement,
                        },
                    },
                ),
                (
                    crate::mesh::side::RIGHT,
                    EdgeCondition::Displacement {
                        component: Component::Y,
                        law: DisplacementLaw::ZERO,
                    },
                ),
            ],
            pinned: vec![],
        }
    }
}

/// Body force f(X) per unit reference area (manufactured solutions).
pub type BodyForce = Arc<dyn Fn([f64; 2]) -> [f64; 2] + Send + Sync>;
/// A quadrature point where J ≤ 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inversion {
    /// Triangle index.
    pub element: usize,
    /// Reference position of the quadrature point.
    pub position: [f64; 2],
    /// The Jacobian found there.
    pub j: f64,
}

/// Failure of a mechanics solve.
#[derive(Debug, thiserror::Error)]
pub enum MechanicsError {
    /// Newton did not reach the tolerance (after the line search and all step cuts).
    #[error("mechanics Newton did not converge at t = {time} (load factor {load}): {iterations} iterations, scaled residual {residual:.3e} after {cuts} step cuts; scaled residual history [{}]", fmt_history(.history))]
    NoConvergence {
        /// Time of the failing increment.
        time: f64,
        /// Load factor of the failing increment.
        load: f64,
        /// Iterations of the last attempt.
        iterations: usize,
        /// Last scaled residual.
        residual: f64,
        /// Residual history of the last attempt.
        history: Vec<f64>,
        /// Step cuts performed.
        cuts: usize,
    },
    /// Every step length of the line search inverts an element.
    #[error("element {element} inverts (J = {j:.3e} at reference point ({x:.3}, {y:.3})) at t = {time} (load factor {load}), even with the smallest line-search step and after {cuts} step cuts", element = at.element, j = at.j, x = at.position[0], y = at.position[1])]
    Inverted {
        /// Where.
        at: Inversion,
        /// Time.
        time: f64,
        /// Load factor.
        load: f64,
        /// Step cuts performed.
        cuts: usize,
    },
    /// The residual became NaN or infinite.
    #[error("mechanics residual is not finite at t = {time}")]
    NonFinite {
        /// Time (or load factor).
        time: f64,
    },
    /// The saddle-point linear solver failed.
    #[error("mechanics linear solve failed at t = {time}: {source}")]
    Linear {
        /// Time (or load factor).
        time: f64,
        /// Cause.
        #[source]
        source: SparseDirectError,
    },
}

/// Fill-reducing elimination order of the saddle-point LDLᵀ.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EliminationOrder {
    /// Geometric nested dissection of the P2 nodes ([`TaylorHood::elimination_order`]).
    NestedDissection,
    /// faer's approximate minimum degree on the dof graph.
    Amd,
}

/// Linear-solver settings for the Newton systems: `method`, refinement to 1e-10 relative
/// residual (Newton needs far less; the remaining error is below the Newton tolerances used),
/// and rayon's pool for the static-pivot LU only.
pub fn newton_linear_params(method: crate::solvers::DirectMethod) -> SparseDirectParams {
    SparseDirectParams {
        method,
        refinement_rel_tol: 1e-10,
        // faer's parallel LDLᵀ is slower on 2 cores (docs/performance.md); the static-pivot
        // LU's subtree tasks are faster (docs/mixed-primal.md).
        parallel: method == crate::solvers::DirectMethod::StaticPivotLu,
        ..SparseDirectParams::default()
    }
}

/// Kinematics and stresses at one point of the body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointStress {
    /// Deformation gradient F.
    pub f: Matrix2<f64>,
    /// J = det F.
    pub j: f64,
    /// Pressure p.
    pub p: f64,
    /// Active tension Tₐ.
    pub ta: f64,
    /// Total Cauchy stress σ = P Fᵀ/J (eq. 2.4 when J = 1).
    pub cauchy: Matrix2<f64>,
    /// Second Piola–Kirchhoff stress S = F⁻¹P.
    pub pk2: Matrix2<f64>,
}

/// Means over `rule`'s points of F, J, p, Tₐ, σ, S in each of `n_elements` elements, from a
/// point evaluation `at(e, barycentric)` (either mechanics formulation).
///
/// # Errors
/// The first inverted point, if any.
pub fn element_means_with(
    n_elements: usize,
    rule: &QuadratureRule,
    at: impl Fn(usize, [f64; 3]) -> Result<PointStress, Inversion> + Sync,
) -> Result<Vec<PointStress>, Inversion> {
    (0..n_elements)
        .into_par_iter()
        .map(|e| {
            let mut acc = PointStress {
                f: Matrix2::zeros(),
                j: 0.0,
                p: 0.0,
                ta: 0.0,
                cauchy: Matrix2::zeros(),
                pk2: Matrix2::zeros(),
            };
            for (l, &w) in rule.points.iter().zip(&rule.weights) {
                let s = at(e, *l)?;
                acc.f += s.f * w;
                acc.j += s.j * w;
                acc.p += s.p * w;
                acc.ta += s.ta * w;
                acc.cauchy += s.cauchy * w;
                acc.pk2 += s.pk2 * w;
            }
            Ok(acc)
        })
        .collect()
}

/// Area-weighted average at the `n_vertices` mesh vertices of per-triangle values (lumped L²
/// projection of a piecewise-constant field onto P1).
pub fn project_to_vertices<T>(
    triangles: &[[usize; 3]],
    areas: &[f64],
    n_vertices: usize,
    per_element: &[T],
) -> Vec<T>
where
    T: Copy + std::ops::Add<Output = T> + std::ops::Mul<f64, Output = T> + Default,
{
    let mut acc = vec![T::default(); n_vertices];
    let mut weight = vec![0.0; n_vertices];
    for (e, tri) in triangles.iter().enumerate() {
        for &v in tri {
            acc[v] = acc[v] + per_element[e] * areas[e];
            weight[v] += areas[e];
        }
    }
    for (v, w) in acc.iter_mut().zip(&weight) {
        *v = *v * (1.0 / w);
    }
    acc
}

fn fmt_history(h: &[f64]) -> String {
    h.iter()
        .map(|v| format!("{v:.2e}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A mechanics solver of either formulation. One value lives per run, so the size difference
/// of the variants (the solvers' inline buffers) does not matter.
#[derive(Debug)]
#[allow(clippy::large_enum_variant)]
pub enum Mechanics {
    /// P2 displacement, P1 pressure.
    TaylorHood(TaylorHoodSolver),
    /// Row-wise RT0 stress, stabilised BDM1 displacement, P0 pressure.
    MixedPrimal(MixedPrimalSolver),
}

/// Unknown counts of a discretisation.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DofCounts {
    /// Name of the formulation.
    pub formulation: &'static str,
    /// Stress unknowns (0 for Taylor–Hood).
    pub stress: usize,
    /// Displacement unknowns.
    pub displacement: usize,
    /// Pressure unknowns.
    pub pressure: usize,
    /// Eliminated (Dirichlet) unknowns.
    pub constrained: usize,
    /// Stored entries of the Jacobian.
    pub jacobian_nnz: usize,
}

impl Mechanics {
    /// The constitutive model.
    pub fn model(&self) -> &MechanicsModel {
        match self {
            Self::TaylorHood(s) => &s.model,
            Self::MixedPrimal(s) => &s.model,
        }
    }

    /// Gives every element its own law (fibred or heterogeneous tissue); `None`: the model's
    /// law everywhere.
    ///
    /// # Panics
    /// If `tissue` has not one law per element.
    pub fn set_tissue(&mut self, tissue: Option<Arc<TissueMechanics>>) {
        let n = self.triangles_and_areas().0.len();
        if let Some(t) = &tissue {
            assert_eq!(t.laws.len(), n, "one law per mechanics element");
        }
        match self {
            Self::TaylorHood(m) => m.tissue = tissue,
            Self::MixedPrimal(m) => m.tissue = tissue,
        }
    }

    /// The law of every element, if the body is not one material.
    pub fn tissue(&self) -> Option<&TissueMechanics> {
        match self {
            Self::TaylorHood(m) => m.tissue.as_deref(),
            Self::MixedPrimal(m) => m.tissue.as_deref(),
        }
    }

    /// Stress-free reference state with the boundary data at (t, s).
    pub fn initial_state(&self, t: f64, s: f64) -> Vec<f64> {
        match self {
            Self::TaylorHood(m) => {
                let mut x = m.problem.initial_state(&m.model);
                m.problem.apply_constraints(&mut x, t, s);
                x
            }
            Self::MixedPrimal(m) => {
                let mut x = m.problem.initial_state(&m.model);
                m.problem.apply_constraints(&mut x, t, s);
                x
            }
        }
    }

    /// The reference state without boundary data (the start of a load ramp).
    pub fn reference_state(&self) -> Vec<f64> {
        match self {
            Self::TaylorHood(m) => m.problem.initial_state(&m.model),
            Self::MixedPrimal(m) => m.problem.initial_state(&m.model),
        }
    }

    /// Whether the boundary data depend on time.
    pub fn is_time_dependent(&self) -> bool {
        match self {
            Self::TaylorHood(m) => m.problem.is_time_dependent(),
            Self::MixedPrimal(m) => m.problem.is_time_dependent(),
        }
    }

    /// Number of unknowns.
    pub fn n_dofs(&self) -> usize {
        match self {
            Self::TaylorHood(m) => m.problem.n_dofs(),
            Self::MixedPrimal(m) => m.problem.n_dofs(),
        }
    }

    /// Unknown counts and pattern size.
    pub fn dof_counts(&self) -> DofCounts {
        match self {
            Self::TaylorHood(m) => {
                let pb = &m.problem;
                DofCounts {
                    formulation: "taylor-hood P2/P1",
                    stress: 0,
                    displacement: 2 * pb.n_nodes(),
                    pressure: pb.space.n_vertices,
                    constrained: pb.constraints.len(),
                    jacobian_nnz: pb.pattern.nnz(),
                }
            }
            Self::MixedPrimal(m) => {
                let pb = &m.problem;
                DofCounts {
                    formulation: "mixed-primal RT0/BDM1/P0",
                    stress: 2 * pb.n_edges(),
                    displacement: 2 * pb.n_edges(),
                    pressure: pb.mesh.n_triangles(),
                    constrained: pb.constraints.len(),
                    jacobian_nnz: pb.pattern.nnz(),
                }
            }
        }
    }

    /// Stored entries of the factor (LDLᵀ; 0 where faer does not report it, LU).
    pub fn nnz_factor(&self) -> usize {
        match self {
            Self::TaylorHood(m) => m.nnz_factor(),
            Self::MixedPrimal(m) => m.nnz_factor(),
        }
    }

    /// Newton increment from (t0, s0) to (t1, s1) with step cuts.
    ///
    /// # Errors
    /// The [`MechanicsError`] of the last failed attempt.
    pub fn solve_increment(
        &mut self,
        x: &mut [f64],
        ta: &[f64],
        from: (f64, f64),
        to: (f64, f64),
    ) -> Result<Vec<NewtonInfo>, MechanicsError> {
        match self {
            Self::TaylorHood(m) => m.solve_increment(x, ta, from, to),
            Self::MixedPrimal(m) => m.solve_increment(x, ta, from, to),
        }
    }

    /// Drops a factorisation kept for reuse by the next solve (mixed-primal, and Taylor–Hood
    /// with `reuse_factorization`; otherwise Taylor–Hood factorises at every Newton iteration
    /// and this changes nothing).
    pub fn forget_factorization(&mut self) {
        match self {
            Self::TaylorHood(m) => m.forget_factorization(),
            Self::MixedPrimal(m) => m.forget_factorization(),
        }
    }

    /// F, J, p, σ, S at barycentric point `l` of triangle `e`.
    ///
    /// # Errors
    /// The point, if J ≤ 0 there.
    pub fn point_stress(
        &self,
        x: &[f64],
        ta: &[f64],
        e: usize,
        l: [f64; 3],
    ) -> Result<PointStress, Inversion> {
        match self {
            Self::TaylorHood(m) => m.point_stress(x, ta, e, l),
            Self::MixedPrimal(m) => m.point_stress(x, ta, e, l),
        }
    }

    /// The P2 space of a Taylor–Hood solver and the displacement at each of its nodes in state
    /// `x`; `None` for mixed-primal (its displacement is BDM1 per triangle, not nodal).
    pub fn p2_displacement(&self, x: &[f64]) -> Option<(&crate::fem::p2::P2Space, Vec<[f64; 2]>)> {
        match self {
            Self::TaylorHood(m) => {
                let space = &m.problem.space;
                let u = (0..space.n_nodes())
                    .map(|nd| [x[2 * nd], x[2 * nd + 1]])
                    .collect();
                Some((space, u))
            }
            Self::MixedPrimal(_) => None,
        }
    }

    /// Displacement at barycentric point `l` of triangle `e` (P2, or BDM1 in that triangle).
    pub fn displacement_at(&self, x: &[f64], e: usize, l: [f64; 3]) -> [f64; 2] {
        match self {
            Self::TaylorHood(m) => {
                let n = crate::fem::p2::p2_values(l);
                let mut u = [0.0; 2];
                for (a, &nd) in m.problem.space.elements[e].iter().enumerate() {
                    u[0] += n[a] * x[2 * nd];
                    u[1] += n[a] * x[2 * nd + 1];
                }
                u
            }
            Self::MixedPrimal(m) => m.problem.displacement_at(x, e, l),
        }
    }

    /// Displacement at the mesh vertices (nodal for Taylor–Hood; the mean of the adjacent
    /// triangles' values for the tangentially discontinuous BDM1 field).
    pub fn vertex_displacements(&self, x: &[f64]) -> Vec<[f64; 2]> {
        match self {
            Self::TaylorHood(m) => (0..m.problem.space.n_vertices)
                .map(|v| m.problem.displacement(x, v))
                .collect(),
            Self::MixedPrimal(m) => m.problem.vertex_displacements(x),
        }
    }

    /// Pressure at the mesh vertices (the P1 values, or the P0 values averaged).
    pub fn vertex_pressure(&self, x: &[f64]) -> Vec<f64> {
        match self {
            Self::TaylorHood(m) => {
                let off = m.problem.pressure_offset();
                x[off..off + m.problem.space.n_vertices].to_vec()
            }
            Self::MixedPrimal(m) => {
                let off = m.problem.pressure_offset();
                self.project_to_vertices(&x[off..])
            }
        }
    }

    fn triangles_and_areas(&self) -> (&[[usize; 3]], &QuadratureRule, Vec<f64>, usize) {
        match self {
            Self::TaylorHood(m) => (
                &m.problem.triangles,
                &m.problem.rule,
                m.problem.geometry.iter().map(|g| g.area).collect(),
                m.problem.space.n_vertices,
            ),
            Self::MixedPrimal(m) => (
                &m.problem.mesh.triangles,
                &m.problem.rule,
                m.problem.rt.iter().map(|r| r.area).collect(),
                m.problem.mesh.n_nodes(),
            ),
        }
    }

    /// Quadrature-point averages of F, J, p, σ, S per element.
    ///
    /// # Errors
    /// The first inverted point, if any.
    pub fn element_means(&self, x: &[f64], ta: &[f64]) -> Result<Vec<PointStress>, Inversion> {
        let (tris, rule, _, _) = self.triangles_and_areas();
        element_means_with(tris.len(), rule, |e, l| self.point_stress(x, ta, e, l))
    }

    /// Area-weighted average of per-element values at the mesh vertices.
    pub fn project_to_vertices<T>(&self, per_element: &[T]) -> Vec<T>
    where
        T: Copy + std::ops::Add<Output = T> + std::ops::Mul<f64, Output = T> + Default,
    {
        let (tris, _, areas, nv) = self.triangles_and_areas();
        project_to_vertices(tris, &areas, nv, per_element)
    }
}
