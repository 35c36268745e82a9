//! Quasi-static finite-strain mechanics: Taylor–Hood P2/P1, total Lagrangian, Newton.
//!
//! Owns the discrete equilibrium (paper eq. 2.2, ∂σ_ij/∂x_i = 0, pulled back to the reference
//! body) with the incompressibility constraint: find the displacement u (P2, vector) and the
//! pressure p (P1) with
//!
//! $$ R_u = \int_{Ω_0} P(F, p, T_a) : ∇_X v \,dX − \int_{Ω_0} f\cdot v\,dX = 0, \qquad
//!    R_p = −\int_{Ω_0} q\,\Big[(J − 1) + \tfrac{p − p_0}{κ}\Big] dX = 0 $$
//!
//! for all test functions (v, q), where P = P_MR(F) + P_act(F, Tₐ) − p cof F
//! ([`crate::physics::hyperelastic`]); 1/κ = 0 is the exactly incompressible model (J = 1, the
//! paper's), a finite bulk modulus κ the optional nearly incompressible variant (p₀ = 2(c₁ − c₂)
//! keeps the reference state stress free). The Jacobian [[K, B], [Bᵀ, −C]] is symmetric,
//! indefinite, and consistent (checked against finite differences in the tests).
//!
//! Dirichlet data (clamped, roller, prescribed displacement laws, pinned points) are imposed by
//! symmetric elimination: constrained rows and columns become identity rows, and the jump
//! between the current and the prescribed value of a constrained dof ("gap") is lifted into the
//! right-hand side as −K_fc·gap, so that each load increment's first Newton step is the
//! linearised response to the new boundary data.
//!
//! Dof layout: u_x, u_y of P2 node k at 2k, 2k+1; pressure of vertex v at 2·n_nodes + v.

use super::element_law::{element_law, ElementLaw, TissueMechanics};
use super::newton::{
    self, increment_with_cuts, Forcing, NewtonPolicy, NewtonProblem, NewtonSystem,
};
use super::rigid::RigidMotions;
use super::{
    element_means_with, project_to_vertices, BcError, BodyForce, Component, DisplacementLaw,
    EdgeCondition, EliminationOrder, Incompressibility, Inversion, MechanicsBcs, MechanicsError,
    MechanicsModel, PointStress,
};
use crate::fem::dofmap::ElementSparsity;
use crate::fem::p2::{p2_gradients, p2_values, P2Space};
use crate::fem::{P1Triangle, QuadratureRule};
use crate::mesh::Mesh;
use crate::physics::hyperelastic::{cofactor, jacobian_minus_one, COFACTOR_DERIVATIVE};
use crate::solvers::newton::{NewtonInfo, NewtonParams};
use crate::solvers::{SparseDirectError, SparseDirectParams, SparseDirectSolver};
use nalgebra::{Matrix2, Vector2};
use rayon::prelude::*;
use std::sync::Arc;

/// Local dofs of a Taylor–Hood element: 12 displacement + 3 pressure.
pub const ELEMENT_DOFS: usize = 15;

/// A constrained dof and its law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Constraint {
    /// Global dof.
    pub dof: usize,
    /// Prescribed value law.
    pub law: DisplacementLaw,
}

/// The discrete Taylor–Hood problem: spaces, pattern, constraints.
pub struct TaylorHood {
    /// P2 nodes of the mesh.
    pub space: P2Space,
    /// Element geometry (straight-sided triangles).
    pub geometry: Vec<P1Triangle>,
    /// Vertices of each triangle (pressure dofs are vertex-based).
    pub triangles: Vec<[usize; 3]>,
    /// Quadrature (degree 4, 6 points).
    pub rule: QuadratureRule,
    /// Pattern of the 15×15 element couplings.
    pub pattern: ElementSparsity,
    /// Constrained dofs with their laws.
    pub constraints: Vec<Constraint>,
    /// Per dof: index into `constraints`, or `u32::MAX` when free.
    pub constrained: Vec<u32>,
    /// Diagonal slot of every dof.
    pub diag: Vec<u32>,
    /// Area of the reference body.
    pub area: f64,
}

impl std::fmt::Debug for TaylorHood {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TaylorHood")
            .field("n_dofs", &self.n_dofs())
            .field("nnz", &self.pattern.nnz())
            .field("constraints", &self.constraints.len())
            .finish()
    }
}

impl TaylorHood {
    /// Builds spaces and pattern on `mesh` and resolves `bcs` into constrained dofs.
    ///
    /// # Errors
    /// [`BcError`] for unknown tags, non-axis-aligned rollers, conflicting values, pins off the
    /// mesh, rigid motions left free, or an undetermined pressure (exact incompressibility only).
    pub fn new(mesh: &Mesh, bcs: &MechanicsBcs, model: &MechanicsModel) -> Result<Self, BcError> {
        let mut this = Self::unconstrained(mesh);
        this.set_constraints(bcs, model)?;
        Ok(this)
    }

    /// Spaces and pattern with no constraints yet (for problems whose Dirichlet data are set
    /// dof by dof with [`Self::constrain`], e.g. manufactured solutions). No rigid-motion check.
    pub fn unconstrained(mesh: &Mesh) -> Self {
        let space = P2Space::new(mesh);
        let nn = space.n_nodes();
        let n = 2 * nn + space.n_vertices;
        let mut element_dofs = Vec::with_capacity(mesh.n_triangles() * ELEMENT_DOFS);
        for (e, t) in space.elements.iter().zip(&mesh.triangles) {
            for &a in e {
                element_dofs.push((2 * a) as u32);
                element_dofs.push((2 * a + 1) as u32);
            }
            for &v in t {
                element_dofs.push((2 * nn + v) as u32);
            }
        }
        let pattern = ElementSparsity::new(n, ELEMENT_DOFS, element_dofs);
        let diag = (0..n)
            .map(|i| pattern.find(i, i).expect("diagonal in pattern") as u32)
            .collect();
        let geometry: Vec<P1Triangle> = (0..mesh.n_triangles())
            .map(|t| P1Triangle::new(&mesh.triangle_points(t)))
            .collect();
        let area = geometry.iter().map(|g| g.area).sum();
        Self {
            space,
            geometry,
            triangles: mesh.triangles.clone(),
            rule: QuadratureRule::triangle(4),
            pattern,
            constraints: Vec::new(),
            constrained: vec![u32::MAX; n],
            diag,
            area,
        }
    }

    /// Prescribes dof `dof` (displacement 2k + c or pressure) by `law`.
    ///
    /// # Errors
    /// [`BcError::Conflict`] if the dof already has a different law.
    pub fn constrain(&mut self, dof: usize, law: DisplacementLaw) -> Result<(), BcError> {
        self.add_constraint(dof, law)
    }

    /// Nested-dissection elimination order of the dofs ([`crate::fem::ordering`]) for the
    /// saddle-point LDLᵀ. Within each leaf or separator block the displacement dofs come before
    /// the pressure dofs, so that a pressure pivot is eliminated after the displacements it
    /// couples to in its block (its diagonal is then −BK⁻¹Bᵀ ≠ 0 rather than the structural 0).
    pub fn elimination_order(&self) -> Vec<u32> {
        let flat: Vec<usize> = self.space.elements.iter().flatten().copied().collect();
        let (order, blocks) =
            crate::fem::ordering::nested_dissection(&self.space.points, &flat, 6, 8);
        let nn = self.n_nodes();
        let mut dofs = Vec::with_capacity(self.n_dofs());
        for b in 0..blocks.len() - 1 {
            let block = &order[blocks[b]..blocks[b + 1]];
            for &k in block {
                dofs.push((2 * k) as u32);
                dofs.push((2 * k + 1) as u32);
            }
            for &k in block {
                if k < self.space.n_vertices {
                    dofs.push((2 * nn + k) as u32);
                }
            }
        }
        dofs
    }

    /// Number of dofs (2 × P2 nodes + vertices).
    pub fn n_dofs(&self) -> usize {
        self.pattern.n
    }

    /// Number of P2 nodes.
    pub fn n_nodes(&self) -> usize {
        self.space.n_nodes()
    }

    /// First pressure dof.
    pub fn pressure_offset(&self) -> usize {
        2 * self.n_nodes()
    }

    fn add_constraint(&mut self, dof: usize, law: DisplacementLaw) -> Result<(), BcError> {
        let c = self.constrained[dof];
        if c != u32::MAX {
            if self.constraints[c as usize].law != law {
                return Err(BcError::Conflict {
                    position: self.space.points[(dof / 2).min(self.n_nodes() - 1)],
                    component: dof % 2,
                });
            }
            return Ok(());
        }
        self.constrained[dof] = self.constraints.len() as u32;
        self.constraints.push(Constraint { dof, law });
        Ok(())
    }

    /// Holds pressure dof of `vertex` at `value` (a gauge for all-Dirichlet test problems).
    pub fn pin_pressure(&mut self, vertex: usize, value: f64) {
        let dof = self.pressure_offset() + vertex;
        self.constrained[dof] = self.constraints.len() as u32;
        self.constraints.push(Constraint {
            dof,
            law: DisplacementLaw::Ramp { value },
        });
    }

    fn set_constraints(
        &mut self,
        bcs: &MechanicsBcs,
        model: &MechanicsModel,
    ) -> Result<(), BcError> {
        for &(tag, cond) in &bcs.edges {
            let edges: Vec<[usize; 3]> = self
                .space
                .boundary
                .iter()
                .filter(|(_, t)| *t == tag)
                .map(|(e, _)| *e)
                .collect();
            if edges.is_empty() {
                return Err(BcError::UnknownTag { tag });
            }
            let (component, law) = match cond {
                EdgeCondition::TractionFree => continue,
                EdgeCondition::Clamped => (Component::Both, DisplacementLaw::ZERO),
                EdgeCondition::Displacement { component, law } => (component, law),
                EdgeCondition::Roller => {
                    let p = &self.space.points;
                    let first = edges[0];
                    let (a0, b0) = (p[first[0]], p[first[1]]);
                    let horizontal = (a0[1] - b0[1]).abs() <= (a0[0] - b0[0]).abs();
                    let (axis, coord) = if horizontal { (1, a0[1]) } else { (0, a0[0]) };
                    let (lo, hi) = bounds(p);
                    let scale = 1e-9 * (hi[0] - lo[0]).max(hi[1] - lo[1]).max(coord.abs());
                    for e in &edges {
                        for &v in &e[..2] {
                            if (p[v][axis] - coord).abs() > scale {
                                return Err(BcError::RollerNotAxisAligned {
                                    tag,
                                    a: p[e[0]],
                                    b: p[e[1]],
                                });
                            }
                        }
                    }
                    let c = if horizontal {
                        Component::Y
                    } else {
                        Component::X
                    };
                    (c, DisplacementLaw::ZERO)
                }
            };
            for e in &edges {
                for &node in e {
                    for &c in component.list() {
                        self.add_constraint(2 * node + c, law)?;
                    }
                }
            }
        }
        for &(point, component) in &bcs.pinned {
            let (mut best, mut dist) = (0, f64::INFINITY);
            for v in 0..self.space.n_vertices {
                let q = self.space.points[v];
                let d = ((q[0] - point[0]).powi(2) + (q[1] - point[1]).powi(2)).sqrt();
                if d < dist {
                    best = v;
                    dist = d;
                }
            }
            let size = self.area.sqrt();
            if dist > 1e-6 * size {
                return Err(BcError::PinNotAVertex {
                    point,
                    distance: dist,
                });
            }
            for &c in component.list() {
                self.add_constraint(2 * best + c, DisplacementLaw::ZERO)?;
            }
        }
        self.check_rigid_motions()?;
        if model.incompressibility == Incompressibility::Exact {
            self.check_pressure_determined()?;
        }
        Ok(())
    }

    /// The piece of every P2 node (elements joined through shared nodes) and their number.
    fn pieces(&self) -> (Vec<usize>, usize) {
        crate::mesh::pieces::label_pieces(self.n_nodes(), &self.space.elements)
    }

    /// A piece whose constant pressure is invisible to the equilibrium: the coupling of p ≡ 1
    /// on the piece to the free displacement dofs at the reference state,
    /// g_{a,i} = ∫ ∂N_a/∂X_i dX (= ∮ N_a n_i ds), vanishes. True when every boundary component
    /// of the piece is prescribed, and also for confined bodies (rollers on straight sides plus
    /// prescribed normal displacements: the free tangential components have n_i = 0). Then the
    /// exactly incompressible problem is singular.
    fn check_pressure_determined(&self) -> Result<(), BcError> {
        let mut g = vec![0.0; 2 * self.n_nodes()];
        for (e, nodes) in self.space.elements.iter().enumerate() {
            let geo = &self.geometry[e];
            for (l, &w) in self.rule.points.iter().zip(&self.rule.weights) {
                let grads = p2_gradients(geo, *l);
                for (a, &nd) in nodes.iter().enumerate() {
                    g[2 * nd] += w * geo.area * grads[a].x;
                    g[2 * nd + 1] += w * geo.area * grads[a].y;
                }
            }
        }
        let (piece, n_pieces) = self.pieces();
        // Scale: the boundary length times a typical basis value, ~ perimeter (per piece).
        let mut scale = vec![0.0f64; n_pieces];
        let mut free = vec![0.0f64; n_pieces];
        for (i, v) in g.iter().enumerate() {
            scale[piece[i / 2]] += v.abs();
            if self.constrained[i] == u32::MAX {
                free[piece[i / 2]] += v.abs();
            }
        }
        let motions = RigidMotions::new(&self.space.points, &piece, n_pieces);
        for k in 0..n_pieces {
            if free[k] <= 1e-10 * scale[k].max(f64::MIN_POSITIVE) {
                return Err(BcError::PressureUndetermined {
                    piece: motions.piece(k),
                });
            }
        }
        Ok(())
    }

    /// The rigid motions (1,0), (0,1), (−y, x) of every piece must be excluded by the
    /// constrained components (see [`RigidMotions`]).
    fn check_rigid_motions(&self) -> Result<(), BcError> {
        let (piece, n_pieces) = self.pieces();
        let mut motions = RigidMotions::new(&self.space.points, &piece, n_pieces);
        for con in &self.constraints {
            if con.dof >= self.pressure_offset() {
                continue;
            }
            let node = con.dof / 2;
            motions.add_component(piece[node], self.space.points[node], con.dof % 2);
        }
        motions.check()
    }

    /// Sets the constrained dofs of `x` to their values at (t, s).
    pub fn apply_constraints(&self, x: &mut [f64], t: f64, s: f64) {
        for c in &self.constraints {
            x[c.dof] = c.law.value(t, s);
        }
    }

    /// Whether any constraint depends on time.
    pub fn is_time_dependent(&self) -> bool {
        self.constraints.iter().any(|c| c.law.is_time_dependent())
    }

    /// Initial state: u = 0, p = the rest pressure p₀ (stress-free reference).
    pub fn initial_state(&self, model: &MechanicsModel) -> Vec<f64> {
        let mut x = vec![0.0; self.n_dofs()];
        let p0 = model.material.rest_pressure();
        x[self.pressure_offset()..].fill(p0);
        x
    }

    /// Displacement of P2 node `k`.
    pub fn displacement(&self, x: &[f64], k: usize) -> [f64; 2] {
        [x[2 * k], x[2 * k + 1]]
    }
}

fn bounds(points: &[[f64; 2]]) -> ([f64; 2], [f64; 2]) {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for p in points {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

/// Per-element kernel result.
struct ElementOut {
    r: [f64; ELEMENT_DOFS],
    k: [f64; ELEMENT_DOFS * ELEMENT_DOFS],
}

/// Residual (and tangent when `k` is `Some`) of one Taylor–Hood element.
#[allow(clippy::too_many_arguments)]
fn element_kernel(
    geom: &P1Triangle,
    vertices: [[f64; 2]; 3],
    rule: &QuadratureRule,
    model: &MechanicsModel,
    law: &ElementLaw,
    ue: &[f64; 12],
    pe: &[f64; 3],
    tae: &[f64; 3],
    body_force: Option<&BodyForce>,
    r: &mut [f64; ELEMENT_DOFS],
    mut k: Option<&mut [f64; ELEMENT_DOFS * ELEMENT_DOFS]>,
) -> Result<(), (f64, [f64; 2])> {
    r.fill(0.0);
    if let Some(k) = k.as_deref_mut() {
        k.fill(0.0);
    }
    let (inv_kappa, p0) = match model.incompressibility {
        Incompressibility::Exact => (0.0, 0.0),
        Incompressibility::Penalty { bulk_modulus } => {
            (1.0 / bulk_modulus, model.material.rest_pressure())
        }
    };
    for (l, &wq) in rule.points.iter().zip(&rule.weights) {
        let w = wq * geom.area;
        let g = p2_gradients(geom, *l);
        let mut grad_u = Matrix2::zeros();
        for a in 0..6 {
            for i in 0..2 {
                grad_u[(i, 0)] += ue[2 * a + i] * g[a].x;
                grad_u[(i, 1)] += ue[2 * a + i] * g[a].y;
            }
        }
        let jm1 = jacobian_minus_one(&grad_u);
        let f = Matrix2::identity() + grad_u;
        let position = || {
            [
                l[0] * vertices[0][0] + l[1] * vertices[1][0] + l[2] * vertices[2][0],
                l[0] * vertices[0][1] + l[1] * vertices[1][1] + l[2] * vertices[2][1],
            ]
        };
        if !(1.0 + jm1 > 0.0) {
            return Err((1.0 + jm1, position()));
        }
        let p = l[0] * pe[0] + l[1] * pe[1] + l[2] * pe[2];
        let ta = l[0] * tae[0] + l[1] * tae[1] + l[2] * tae[2];
        let cof = cofactor(&f);
        let (pm, mut a) = law
            .passive_pk1_and_tangent(&f)
            .map_err(|e| (e.j, position()))?;
        let stress = pm + law.active_pk1(&f, ta) - cof * p;
        let body = body_force.map(|bf| {
            let b = bf(position());
            Vector2::new(b[0], b[1])
        });
        let n = if body.is_some() {
            p2_values(*l)
        } else {
            [0.0; 6]
        };
        for aa in 0..6 {
            let pg = stress * g[aa];
            r[2 * aa] += w * pg.x;
            r[2 * aa + 1] += w * pg.y;
            if let Some(b) = body {
                r[2 * aa] -= w * b.x * n[aa];
                r[2 * aa + 1] -= w * b.y * n[aa];
            }
        }
        let c_res = jm1 + (p - p0) * inv_kappa;
        for b in 0..3 {
            r[12 + b] -= w * l[b] * c_res;
        }
        let Some(k) = k.as_deref_mut() else {
            continue;
        };
        law.add_active_tangent(ta, &mut a);
        for rr in 0..4 {
            for ss in 0..4 {
                a[rr][ss] -= p * COFACTOR_DERIVATIVE[rr][ss];
            }
        }
        // t[a][i][kk][ll] = Σ_j A[2i+j][2kk+ll] G_a,j
        let mut t = [[[0.0f64; 4]; 2]; 6];
        for aa in 0..6 {
            for i in 0..2 {
                for s in 0..4 {
                    t[aa][i][s] = a[2 * i][s] * g[aa].x + a[2 * i + 1][s] * g[aa].y;
                }
            }
        }
        const M: usize = ELEMENT_DOFS;
        for aa in 0..6 {
            for i in 0..2 {
                let row = 2 * aa + i;
                let tr = &t[aa][i];
                for cc in 0..6 {
                    let gc = g[cc];
                    k[row * M + 2 * cc] += w * (tr[0] * gc.x + tr[1] * gc.y);
                    k[row * M + 2 * cc + 1] += w * (tr[2] * gc.x + tr[3] * gc.y);
                }
            }
            let cg = cof * g[aa];
            for b in 0..3 {
                let v0 = -w * l[b] * cg.x;
                let v1 = -w * l[b] * cg.y;
                k[(2 * aa) * M + 12 + b] += v0;
                k[(2 * aa + 1) * M + 12 + b] += v1;
                k[(12 + b) * M + 2 * aa] += v0;
                k[(12 + b) * M + 2 * aa + 1] += v1;
            }
        }
        if inv_kappa > 0.0 {
            for b in 0..3 {
                for c in 0..3 {
                    k[(12 + b) * M + 12 + c] -= w * l[b] * l[c] * inv_kappa;
                }
            }
        }
    }
    Ok(())
}

/// Scaled residual: sqrt(‖R_u‖²/(μL)² + ‖R_p‖²/|Ω|²) over the free dofs, μ = 2(c₁ + c₂),
/// L = |Ω|^½ — dimensionless, so one tolerance serves every mesh and stiffness.
fn scaled_norm(problem: &TaylorHood, model: &MechanicsModel, r: &[f64]) -> f64 {
    let mu = 2.0 * (model.material.c1 + model.material.c2);
    let l = problem.area.sqrt();
    let off = problem.pressure_offset();
    let (mut su, mut sp) = (0.0, 0.0);
    for (i, &v) in r.iter().enumerate() {
        if problem.constrained[i] != u32::MAX {
            continue;
        }
        if i < off {
            su += v * v;
        } else {
            sp += v * v;
        }
    }
    (su / (mu * l).powi(2) + sp / problem.area.powi(2)).sqrt()
}

/// The Newton policy with [`TaylorHoodSolver::reuse_factorization`]: the kept LDLᵀ factor is
/// refined against the new Jacobian and given up once its contraction predicts more than 6
/// refinement steps (one step, a triangular solve and a product, costs about a seventh of a
/// factorisation: 0.016 s against 0.107 s on 42,168 dofs, a mechanics mesh of h = 5 on
/// Figure 6's domain, 2 cores); each Newton system is solved to the inexact-Newton forcing
/// term with η_max = 10⁻³.
/// Under mechanical pacing a single solve with a factor of the previous update reaches about
/// 4·10⁻³, so the first iteration of an update costs one or two steps, and the forcing term
/// tightens quadratically after it (docs/performance.md has the measured gain).
const REUSE_POLICY: NewtonPolicy = NewtonPolicy {
    reuse_factorization: true,
    refinement_step_limit: Some(6),
    forcing: Some(Forcing { max: 1e-3 }),
    stall: None,
};

/// Newton solver of the Taylor–Hood problem with a reusable saddle-point factorisation.
pub struct TaylorHoodSolver {
    /// The discrete problem.
    pub problem: TaylorHood,
    /// Constitutive model.
    pub model: MechanicsModel,
    /// Newton settings.
    pub params: NewtonParams,
    /// Optional body force (manufactured solutions).
    pub body_force: Option<BodyForce>,
    /// The law of every element, if the body is not one material.
    pub tissue: Option<Arc<TissueMechanics>>,
    /// Solve a Newton step with the last factorisation refined against the new Jacobian,
    /// factorising only when that refinement does not converge or would take too many steps,
    /// and each Newton system only as accurately as inexact Newton needs (off: factorise and
    /// solve to the linear tolerance at every iteration). The converged state meets the same
    /// Newton tolerance either way.
    pub reuse_factorization: bool,
    system: NewtonSystem<Vec<ElementOut>>,
}

impl std::fmt::Debug for TaylorHoodSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TaylorHoodSolver")
            .field("problem", &self.problem)
            .field("model", &self.model)
            .finish()
    }
}

const CHUNK: usize = 4096;

/// The Taylor–Hood equations as Newton's method sees them.
struct TaylorHoodEquations<'a> {
    problem: &'a TaylorHood,
    model: &'a MechanicsModel,
    tissue: Option<&'a TissueMechanics>,
    body: Option<&'a BodyForce>,
}

impl NewtonProblem for TaylorHoodEquations<'_> {
    type Scratch = Vec<ElementOut>;

    fn constraint_gap(&self, x: &[f64], t: f64, s: f64, gap: &mut [f64]) -> bool {
        let mut has_gap = false;
        for c in &self.problem.constraints {
            let gv = c.law.value(t, s) - x[c.dof];
            gap[c.dof] = gv;
            has_gap |= gv != 0.0;
        }
        has_gap
    }

    fn is_free(&self, i: usize) -> bool {
        self.problem.constrained[i] == u32::MAX
    }

    fn assemble(
        &self,
        scratch: &mut Vec<ElementOut>,
        x: &[f64],
        ta: &[f64],
        _time_and_load: (f64, f64),
        mut jacobian: Option<&mut [f64]>,
        gap: Option<&[f64]>,
        out: &mut [f64],
    ) -> Result<(), Inversion> {
        let pb = self.problem;
        out.fill(0.0);
        if let Some(values) = jacobian.as_deref_mut() {
            values.fill(0.0);
        }
        let nn = pb.n_nodes();
        let n_el = pb.triangles.len();
        let m = ELEMENT_DOFS;
        let model = *self.model;
        let body = self.body;
        for start in (0..n_el).step_by(CHUNK) {
            let end = (start + CHUNK).min(n_el);
            let buf = &mut scratch[..end - start];
            let failed: Option<Inversion> = buf
                .par_iter_mut()
                .enumerate()
                .filter_map(|(i, eo)| {
                    let e = start + i;
                    let nodes = &pb.space.elements[e];
                    let tri = pb.triangles[e];
                    let mut ue = [0.0; 12];
                    for (a, &nd) in nodes.iter().enumerate() {
                        ue[2 * a] = x[2 * nd];
                        ue[2 * a + 1] = x[2 * nd + 1];
                    }
                    let pe = [x[2 * nn + tri[0]], x[2 * nn + tri[1]], x[2 * nn + tri[2]]];
                    let tae = [ta[tri[0]], ta[tri[1]], ta[tri[2]]];
                    let verts = [
                        pb.space.points[tri[0]],
                        pb.space.points[tri[1]],
                        pb.space.points[tri[2]],
                    ];
                    element_kernel(
                        &pb.geometry[e],
                        verts,
                        &pb.rule,
                        &model,
                        &element_law(self.tissue, &model, e),
                        &ue,
                        &pe,
                        &tae,
                        body,
                        &mut eo.r,
                        if jacobian.is_some() {
                            Some(&mut eo.k)
                        } else {
                            None
                        },
                    )
                    .err()
                    .map(|(j, position)| Inversion {
                        element: e,
                        position,
                        j,
                    })
                })
                .min_by_key(|inv| inv.element);
            if let Some(inv) = failed {
                return Err(inv);
            }
            for (i, eo) in buf.iter().enumerate() {
                let e = start + i;
                let dofs = pb.pattern.dofs(e);
                let slots = &pb.pattern.slots[e * m * m..(e + 1) * m * m];
                for a in 0..m {
                    let ra = dofs[a] as usize;
                    let a_free = pb.constrained[ra] == u32::MAX;
                    if a_free {
                        out[ra] += eo.r[a];
                    }
                    let Some(values) = jacobian.as_deref_mut() else {
                        continue;
                    };
                    for b in 0..m {
                        let cb = dofs[b] as usize;
                        let b_free = pb.constrained[cb] == u32::MAX;
                        if a_free && b_free {
                            values[slots[a * m + b] as usize] += eo.k[a * m + b];
                        } else if a_free {
                            if let Some(g) = gap {
                                out[ra] += eo.k[a * m + b] * g[cb];
                            }
                        }
                    }
                }
            }
        }
        if let Some(values) = jacobian {
            for c in &pb.constraints {
                values[pb.diag[c.dof] as usize] = 1.0;
            }
        }
        Ok(())
    }

    fn scaled_norm(&self, r: &[f64]) -> f64 {
        scaled_norm(self.problem, self.model, r)
    }

    fn impose_constraints(&self, x: &mut [f64], t: f64, s: f64) {
        self.problem.apply_constraints(x, t, s);
    }
}

impl TaylorHoodSolver {
    /// Symbolic analysis of the saddle-point pattern, eliminated in nested-dissection order.
    ///
    /// # Errors
    /// [`SparseDirectError`] if the symbolic analysis fails.
    pub fn new(
        problem: TaylorHood,
        model: MechanicsModel,
        params: NewtonParams,
        linear: SparseDirectParams,
    ) -> Result<Self, SparseDirectError> {
        Self::with_elimination_order(
            problem,
            model,
            params,
            linear,
            EliminationOrder::NestedDissection,
        )
    }

    /// As [`Self::new`] with a chosen elimination order (for comparisons).
    ///
    /// # Errors
    /// [`SparseDirectError`] if the symbolic analysis fails.
    pub fn with_elimination_order(
        problem: TaylorHood,
        model: MechanicsModel,
        params: NewtonParams,
        linear: SparseDirectParams,
        order: EliminationOrder,
    ) -> Result<Self, SparseDirectError> {
        let n = problem.n_dofs();
        let off = problem.pressure_offset();
        let signs: Vec<i8> = (0..n).map(|i| if i < off { 1 } else { -1 }).collect();
        let p = &problem.pattern;
        let order = match order {
            EliminationOrder::NestedDissection => Some(problem.elimination_order()),
            EliminationOrder::Amd => None,
        };
        let linear = SparseDirectSolver::with_ordering(
            n,
            &p.row_ptr,
            &p.col_idx,
            &signs,
            order.as_deref(),
            linear,
        )?;
        let chunk = CHUNK.min(problem.triangles.len());
        let scratch = (0..chunk)
            .map(|_| ElementOut {
                r: [0.0; ELEMENT_DOFS],
                k: [0.0; ELEMENT_DOFS * ELEMENT_DOFS],
            })
            .collect();
        Ok(Self {
            reuse_factorization: false,
            system: NewtonSystem::new(n, problem.pattern.nnz(), linear, scratch),
            problem,
            model,
            params,
            body_force: None,
            tissue: None,
        })
    }

    /// Drops the factorisation kept for reuse (with [`Self::reuse_factorization`]): the next
    /// Newton iteration factorises.
    pub fn forget_factorization(&mut self) {
        self.system.forget_factorization();
    }

    /// Number of stored entries of the saddle-point factor.
    pub fn nnz_factor(&self) -> usize {
        self.system.linear().nnz_factor()
    }

    /// Solves the equilibrium at time `t` and load factor `s` from the state `x` (updated in
    /// place; on error `x` is left at the last accepted iterate), with the active tension `ta`
    /// at the mesh vertices: [`newton::solve`] with a new factorisation per iteration (or the
    /// last one refined, with [`Self::reuse_factorization`]), no step cuts (see
    /// [`Self::solve_increment`]).
    ///
    /// # Errors
    /// [`MechanicsError`] on non-convergence, inversion at every line-search step, a non-finite
    /// residual or a linear-solver failure.
    pub fn solve(
        &mut self,
        x: &mut [f64],
        ta: &[f64],
        t: f64,
        s: f64,
    ) -> Result<NewtonInfo, MechanicsError> {
        assert!(x.len() == self.problem.n_dofs() && ta.len() == self.problem.space.n_vertices);
        let eq = TaylorHoodEquations {
            problem: &self.problem,
            model: &self.model,
            tissue: self.tissue.as_deref(),
            body: self.body_force.as_ref(),
        };
        let policy = if self.reuse_factorization {
            REUSE_POLICY
        } else {
            NewtonPolicy::default()
        };
        newton::solve(&eq, &mut self.system, &self.params, policy, x, ta, t, s)
    }

    /// Advances the load factor from `s0` to `s1` (at time `t`), or the time from `t0` to `t1`
    /// for time-dependent data, cutting the increment in half (up to `max_step_cuts` times)
    /// when a Newton solve fails; `x` is the converged state at the start and is updated to the
    /// converged state at the end (on error it is restored to the start state).
    ///
    /// # Errors
    /// The last [`MechanicsError`] once the cuts are exhausted (with `cuts` filled in).
    pub fn solve_increment(
        &mut self,
        x: &mut [f64],
        ta: &[f64],
        from: (f64, f64),
        to: (f64, f64),
    ) -> Result<Vec<NewtonInfo>, MechanicsError> {
        let cuts = self.params.max_step_cuts;
        increment_with_cuts(x, from, to, cuts, |x, t, s| self.solve(x, ta, t, s))
    }

    /// The residual R(x) with constrained rows zeroed (`jacobian` false) or the assembled
    /// Jacobian values on `self.problem.pattern` (`jacobian` true), for tests.
    fn assembled(&mut self, x: &[f64], ta: &[f64], jacobian: bool) -> Result<Vec<f64>, Inversion> {
        let eq = TaylorHoodEquations {
            problem: &self.problem,
            model: &self.model,
            tissue: self.tissue.as_deref(),
            body: self.body_force.as_ref(),
        };
        let sys = &mut self.system;
        let values = jacobian.then_some(&mut sys.values[..]);
        eq.assemble(
            &mut sys.scratch,
            x,
            ta,
            (0.0, 1.0),
            values,
            None,
            &mut sys.residual,
        )?;
        Ok(if jacobian {
            sys.values.clone()
        } else {
            sys.residual.clone()
        })
    }

    /// Residual R(x) with constrained rows zeroed, for tests and diagnostics.
    ///
    /// # Errors
    /// The inverted quadrature point, if any.
    pub fn residual(&mut self, x: &[f64], ta: &[f64]) -> Result<Vec<f64>, Inversion> {
        self.assembled(x, ta, false)
    }

    /// Assembled Jacobian values (pattern `self.problem.pattern`) at x, for tests.
    ///
    /// # Errors
    /// The inverted quadrature point, if any.
    pub fn jacobian(&mut self, x: &[f64], ta: &[f64]) -> Result<Vec<f64>, Inversion> {
        self.assembled(x, ta, true)
    }
}

impl TaylorHoodSolver {
    /// F, J, p, σ and S at barycentric point `l` of element `e` for the state `x`.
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
        let pb = &self.problem;
        let nn = pb.n_nodes();
        let g = p2_gradients(&pb.geometry[e], l);
        let mut grad_u = Matrix2::zeros();
        for (a, &nd) in pb.space.elements[e].iter().enumerate() {
            for i in 0..2 {
                grad_u[(i, 0)] += x[2 * nd + i] * g[a].x;
                grad_u[(i, 1)] += x[2 * nd + i] * g[a].y;
            }
        }
        let tri = pb.triangles[e];
        let p: f64 = (0..3).map(|b| l[b] * x[2 * nn + tri[b]]).sum();
        let t: f64 = (0..3).map(|b| l[b] * ta[tri[b]]).sum();
        let f = Matrix2::identity() + grad_u;
        let j = 1.0 + jacobian_minus_one(&grad_u);
        let position = [
            (0..3).map(|b| l[b] * pb.space.points[tri[b]][0]).sum(),
            (0..3).map(|b| l[b] * pb.space.points[tri[b]][1]).sum(),
        ];
        let inv = Inversion {
            element: e,
            position,
            j,
        };
        if !(j > 0.0) {
            return Err(inv);
        }
        let law = element_law(self.tissue.as_deref(), &self.model, e);
        let pm = law.passive_pk1(&f).map_err(|_| inv)?;
        let pk1 = pm + law.active_pk1(&f, t) - cofactor(&f) * p;
        let cauchy = pk1 * f.transpose() / j;
        let pk2 = cofactor(&f).transpose() * pk1 / j;
        Ok(PointStress {
            f,
            j,
            p,
            ta: t,
            cauchy,
            pk2,
        })
    }

    /// Quadrature-point averages of F, J, p, σ, S per element (cell data).
    ///
    /// # Errors
    /// The first inverted point, if any.
    pub fn element_means(&self, x: &[f64], ta: &[f64]) -> Result<Vec<PointStress>, Inversion> {
        element_means_with(self.problem.triangles.len(), &self.problem.rule, |e, l| {
            self.point_stress(x, ta, e, l)
        })
    }

    /// Area-weighted average of per-element values at the mesh vertices (lumped L² projection of
    /// a piecewise-constant field onto P1).
    pub fn project_to_vertices<T>(&self, per_element: &[T]) -> Vec<T>
    where
        T: Copy + std::ops::Add<Output = T> + std::ops::Mul<f64, Output = T> + Default,
    {
        let areas: Vec<f64> = self.problem.geometry.iter().map(|g| g.area).collect();
        project_to_vertices(
            &self.problem.triangles,
            &areas,
            self.problem.space.n_vertices,
            per_element,
        )
    }
}
