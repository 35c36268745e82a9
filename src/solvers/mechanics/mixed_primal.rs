//! Quasi-static finite-strain mechanics in mixed-primal form: row-wise RT0 stress, stabilised
//! BDM1 displacement, P0 pressure (the spaces of Ruiz-Baier, J. Comput. Phys. 299
//! (2015), cited by the paper's §3). The derivation is in `docs/mixed-primal.md`.
//!
//! Unknowns on the reference mesh: the first Piola–Kirchhoff stress P_h ∈ Σ_h (each row in
//! RT0, so the traction P_h n is continuous across edges), the displacement u_h ∈ V_h = BDM1
//! (normal component continuous, tangential component broken) and the pressure p_h ∈ Q_h = P0.
//! With F_h = I + ∇_h u_h (piecewise constant) and the constitutive stress
//! P̂ = P_MR(F_h) + P_act(F_h, Tₐ) − p_h cof F_h of [`crate::physics::hyperelastic`]:
//!
//! $$ R_Σ(Q) = \int_Ω (P_h − \hat P):Q + κ \int_Ω (∇·P_h + f)\cdot(∇·Q) = 0
//!    \qquad ∀ Q ∈ Σ_h, $$
//! $$ R_V(v) = \sum_T \int_T \hat P : ∇v − \sum_{e} \int_e (P_h n_e)\cdot⟦v⟧
//!    − \sum_e \int_e (μ\{∇v\} n_e)\cdot⟦u_h⟧ + \sum_e \frac{η μ}{h_e}\int_e ⟦u_h⟧\cdot⟦v⟧
//!    − \int_Ω f\cdot v − \int_{Γ_N} \bar t\cdot v = 0 \qquad ∀ v ∈ V_h, $$
//! $$ R_Q(q) = −\int_Ω q\,(\det F_h − 1) = 0 \qquad ∀ q ∈ Q_h $$
//! (or −∫ q [(det F_h − 1) + (p_h − p₀)/κ_b] for the nearly incompressible variant),
//!
//! sums over interior edges and the boundary edges with a prescribed tangential displacement
//! (where ⟦u_h⟧ is the tangential gap to the data, Nitsche's method). The equilibrium (paper eq.
//! 2.2 pulled back, Div P + f = 0) is tested with the broken BDM1 space: element-wise
//! integration by parts of the exact solution gives exactly the first two terms, with the
//! single-valued traction of the stress unknown on the edges, so the scheme is consistent.
//! The stress equation is the constitutive law tested in Σ_h, augmented by the equilibrium
//! residual (a Galerkin least-squares term with weight κ, a length²): P_h is the H(div)
//! stress closest to P̂ that is (nearly) in equilibrium. Interior-penalty terms (η, scaled by the
//! shear modulus μ = 2(c₁ + c₂)) control the tangential jumps of the BDM1 displacement; the
//! symmetrising term uses the reference modulus and vanishes for the exact solution.
//! Incompressibility is imposed element by element: det F_h = 1 exactly, as F_h is constant.
//!
//! Newton uses the consistent tangent of these residuals (not symmetric: the flux term couples
//! P_h to v, not v to P_h); the linear systems are solved by the sparse LU of
//! [`crate::solvers::sparse_direct`]. Dirichlet data: normal components on a boundary edge are BDM1 dofs
//! (moments of u·n_e), imposed by elimination as in [`super::taylor_hood`]; a tangential component
//! goes through Nitsche's terms; a pinned point is held by a stiff spring (BDM1 has no vertex
//! values).
//!
//! Dof layout (n = 4E + T for E edges, T triangles): row i of P across edge e at i·E + e; BDM1
//! moments of edge e at 2E + 2e, 2E + 2e + 1 (against the lower and the higher vertex index);
//! pressure of triangle t at 4E + t.

use super::element_law::{element_law, TissueMechanics};
use super::newton::{
    self, increment_with_cuts, NewtonPolicy, NewtonProblem, NewtonSystem, StallRule,
};
use super::rigid::RigidMotions;
use super::{
    BcError, BodyForce, Component, DisplacementLaw, EdgeCondition, Incompressibility, Inversion,
    MechanicsBcs, MechanicsError, MechanicsModel, PointStress,
};
use crate::fem::dofmap::ElementSparsity;
use crate::fem::hdiv::{Bdm1Element, EdgeSpace, Rt0Element, EDGE_GAUSS};
use crate::fem::QuadratureRule;
use crate::mesh::Mesh;
use crate::physics::hyperelastic::{cofactor, jacobian_minus_one, Tangent, COFACTOR_DERIVATIVE};
use crate::solvers::newton::{NewtonInfo, NewtonParams};
use crate::solvers::sparse_direct::{
    DirectMethod, SparseDirectError, SparseDirectParams, SparseDirectSolver,
};
use nalgebra::{Matrix2, Vector2};
use rayon::prelude::*;
use std::sync::Arc;

/// Dofs of one assembly patch (element: 6 stress + 6 displacement + 1 pressure + 1 repeat;
/// edge: 6 + 6 displacement of the two sides + 2 stress dofs of the edge).
pub const PATCH: usize = 14;

/// Traction t̄(X, n) on the boundary (manufactured solutions; `None` = traction free).
pub type BoundaryTraction = Arc<dyn Fn([f64; 2], [f64; 2]) -> [f64; 2] + Send + Sync>;

/// Parameters of the discretisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MixedPrimalParams {
    /// Interior-penalty constant η (dimensionless, multiplies μ/h_e). Must exceed a
    /// mesh-shape-dependent bound for stability; 10 is well above it on 30°-meshes.
    pub penalty: f64,
    /// Weight κ of the equilibrium least-squares term (length²); `None` = the body's area.
    pub equilibrium_weight: Option<f64>,
    /// Exactly incompressible model: boundary data that leave a constant pressure free are
    /// refused (the penalty variant determines it).
    pub exact_incompressibility: bool,
}

impl Default for MixedPrimalParams {
    fn default() -> Self {
        Self {
            penalty: 10.0,
            equilibrium_weight: None,
            exact_incompressibility: true,
        }
    }
}

/// A constrained BDM1 moment: value = `scale` × law(t, s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MomentConstraint {
    /// Global dof.
    pub dof: usize,
    /// Law of the prescribed displacement component.
    pub law: DisplacementLaw,
    /// Moment per unit displacement: (n_e · e_c) |e| / 2.
    pub scale: f64,
}

/// Edge term of the stabilisation: an interior edge, or a boundary edge with Nitsche data.
#[derive(Debug, Clone, PartialEq)]
pub struct EdgeTerm {
    /// Global edge.
    pub edge: usize,
    /// Triangle whose outward normal is n_e (interior) or the boundary triangle.
    pub minus: usize,
    /// The other triangle, `usize::MAX` on the boundary.
    pub plus: usize,
    /// Normal used: n_e (interior) or the outward normal (boundary).
    pub normal: Vector2<f64>,
    /// Sign s with P_h n = s (P₀ₑ, P₁ₑ)/|e|.
    pub sign: f64,
    /// Prescribed components (component, law) whose tangential part is imposed weakly.
    pub data: Vec<(usize, DisplacementLaw)>,
}

/// A pinned point held by a spring of stiffness `stiffness` on `component`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spring {
    /// Triangle evaluating the displacement.
    pub triangle: usize,
    /// Barycentric coordinates of the point in it.
    pub barycentric: [f64; 3],
    /// 0 = x, 1 = y.
    pub component: usize,
}

/// The discrete mixed-primal problem: spaces, pattern, edge terms, constraints.
pub struct MixedPrimal {
    /// Reference mesh.
    pub mesh: Mesh,
    /// Global edges and orientations.
    pub edges: EdgeSpace,
    /// RT0 element of every triangle.
    pub rt: Vec<Rt0Element>,
    /// BDM1 element of every triangle.
    pub bdm: Vec<Bdm1Element>,
    /// Element quadrature (degree 4).
    pub rule: QuadratureRule,
    /// Pattern: element patches 0..T, then one patch per edge term.
    pub pattern: ElementSparsity,
    /// Interior edges and weakly constrained boundary edges.
    pub edge_terms: Vec<EdgeTerm>,
    /// Eliminated BDM1 moments.
    pub constraints: Vec<MomentConstraint>,
    /// Per dof: index into `constraints` or `u32::MAX`.
    pub constrained: Vec<u32>,
    /// Diagonal slot of every dof.
    pub diag: Vec<u32>,
    /// Pinned points.
    pub springs: Vec<Spring>,
    /// Area of the body.
    pub area: f64,
    /// Discretisation parameters.
    pub params: MixedPrimalParams,
}

impl std::fmt::Debug for MixedPrimal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MixedPrimal")
            .field("n_dofs", &self.n_dofs())
            .field("nnz", &self.pattern.nnz())
            .field("constraints", &self.constraints.len())
            .finish()
    }
}

fn axis_of(v: &Vector2<f64>) -> Option<usize> {
    if v.y.abs() <= 1e-9 * v.x.abs() {
        Some(0)
    } else if v.x.abs() <= 1e-9 * v.y.abs() {
        Some(1)
    } else {
        None
    }
}

impl MixedPrimal {
    /// Builds spaces, pattern and constraints on `mesh` for `bcs`.
    ///
    /// # Errors
    /// [`BcError`] for unknown tags, single components on sides that are neither normal nor
    /// tangential to them, conflicting values, pins off the mesh, or an undetermined pressure.
    pub fn new(
        mesh: &Mesh,
        bcs: &MechanicsBcs,
        params: MixedPrimalParams,
    ) -> Result<Self, BcError> {
        let this = Self::build(mesh, bcs, params)?;
        this.check_rigid_motions()?;
        if params.exact_incompressibility {
            this.check_pressure_determined()?;
        }
        Ok(this)
    }

    /// Spaces and pattern with no boundary conditions and no checks, for problems whose data
    /// are set moment by moment with [`Self::constrain_moment`] (manufactured solutions).
    pub fn unconstrained(mesh: &Mesh, params: MixedPrimalParams) -> Self {
        Self::build(mesh, &MechanicsBcs::default(), params).expect("no conditions to resolve")
    }

    fn build(mesh: &Mesh, bcs: &MechanicsBcs, params: MixedPrimalParams) -> Result<Self, BcError> {
        let edges = EdgeSpace::new(mesh);
        let ne = edges.n_edges();
        let nt = mesh.n_triangles();
        let rt: Vec<Rt0Element> = (0..nt).map(|t| Rt0Element::new(mesh, &edges, t)).collect();
        let bdm: Vec<Bdm1Element> = (0..nt).map(|t| Bdm1Element::new(mesh, &edges, t)).collect();
        let area: f64 = rt.iter().map(|e| e.area).sum();
        let prescribed = prescribed_components(mesh, &edges, bcs)?;
        let n = 4 * ne + nt;
        let (constraints, constrained, edge_terms) = edge_conditions(mesh, &edges, &prescribed)?;
        let pattern = patch_pattern(&edges, nt, &edge_terms);
        let diag = (0..n)
            .map(|i| pattern.find(i, i).expect("diagonal in pattern") as u32)
            .collect();
        let springs = pin_springs(mesh, bcs, area)?;
        Ok(Self {
            mesh: mesh.clone(),
            edges,
            rt,
            bdm,
            rule: QuadratureRule::triangle(4),
            pattern,
            edge_terms,
            constraints,
            constrained,
            diag,
            springs,
            area,
            params,
        })
    }

    /// The rigid motions r ∈ {(1, 0), (0, 1), (−y, x)} of every piece must be excluded by the
    /// data: the 3 × 3 Gram matrix of their values under every constraint functional of the
    /// piece (the eliminated normal moments ∫_e (r·n_e) λ, the Nitsche edges' tangential
    /// moments ∫_e (r·t) λ, the pins' components, each normalised) must be nonsingular.
    fn check_rigid_motions(&self) -> Result<(), BcError> {
        let pieces = self.mesh.pieces();
        let of_node = &pieces.of_node;
        let mut motions = RigidMotions::new(&self.mesh.points, of_node, pieces.len());
        let normalised = |v: nalgebra::Vector3<f64>| {
            let n = v.norm();
            (n > 0.0).then(|| v / n)
        };
        // Edge moments of the piece's rigid motions: ∫_e (r·d) λ_j for a direction d.
        let moments = |motions: &RigidMotions, e: usize, d: Vector2<f64>| {
            let [va, vb] = self.edges.edges[e];
            let (pa, pb) = (self.mesh.points[va], self.mesh.points[vb]);
            let mut m = [nalgebra::Vector3::zeros(); 2];
            for &(sq, w) in &EDGE_GAUSS {
                let x = [pa[0] + sq * (pb[0] - pa[0]), pa[1] + sq * (pb[1] - pa[1])];
                let r = motions.motions_at(of_node[va], x);
                for k in 0..3 {
                    m[0][k] += w * (1.0 - sq) * r[k].dot(&d);
                    m[1][k] += w * sq * r[k].dot(&d);
                }
            }
            m
        };
        let ne = self.n_edges();
        for con in &self.constraints {
            let e = (con.dof - 2 * ne) / 2;
            let (n, _) = self.edges.normal(&self.mesh, e);
            let m = moments(&motions, e, n)[(con.dof - 2 * ne) % 2];
            if let Some(v) = normalised(m) {
                motions.add(of_node[self.edges.edges[e][0]], v);
            }
        }
        for term in self.edge_terms.iter().filter(|t| t.plus == usize::MAX) {
            let t = Vector2::new(-term.normal.y, term.normal.x);
            for m in moments(&motions, term.edge, t) {
                if let Some(v) = normalised(m) {
                    motions.add(of_node[self.edges.edges[term.edge][0]], v);
                }
            }
        }
        for sp in &self.springs {
            let x = self.position(sp.triangle, sp.barycentric);
            let piece = of_node[self.mesh.triangles[sp.triangle][0]];
            let r = motions.motions_at(piece, [x.x, x.y]);
            let v =
                nalgebra::Vector3::new(r[0][sp.component], r[1][sp.component], r[2][sp.component]);
            if let Some(v) = normalised(v) {
                motions.add(piece, v);
            }
        }
        motions.check()
    }

    /// A constant pressure on a piece does work only through the normal displacement on its
    /// boundary (∫ q div v = q ∮ v·n at the reference state): it is undetermined when every
    /// boundary edge of the piece has its normal moments prescribed.
    fn check_pressure_determined(&self) -> Result<(), BcError> {
        let ne = self.n_edges();
        let pieces = self.mesh.pieces();
        let mut has_free_normal = vec![false; pieces.len()];
        for e in 0..ne {
            if self.edges.edge_triangles[e][1] == usize::MAX
                && self.constrained[2 * ne + 2 * e] == u32::MAX
            {
                has_free_normal[pieces.of_node[self.edges.edges[e][0]]] = true;
            }
        }
        match has_free_normal.iter().position(|free| !free) {
            None => Ok(()),
            Some(k) => Err(BcError::PressureUndetermined {
                piece: RigidMotions::new(&self.mesh.points, &pieces.of_node, pieces.len()).piece(k),
            }),
        }
    }

    /// Eliminates BDM1 moment `dof` (≥ 2E) at `value` (manufactured solutions: data that vary
    /// along a side).
    ///
    /// # Errors
    /// [`BcError::Conflict`] if the moment is already prescribed differently.
    pub fn constrain_moment(&mut self, dof: usize, value: f64) -> Result<(), BcError> {
        let law = DisplacementLaw::Ramp { value };
        let idx = self.constrained[dof];
        if idx != u32::MAX {
            let c = self.constraints[idx as usize];
            if c.law != law || c.scale != 1.0 {
                let e = (dof - self.displacement_offset()) / 2;
                return Err(BcError::Conflict {
                    position: self.mesh.points[self.edges.edges[e][0]],
                    component: 0,
                });
            }
            return Ok(());
        }
        self.constrained[dof] = self.constraints.len() as u32;
        self.constraints.push(MomentConstraint {
            dof,
            law,
            scale: 1.0,
        });
        Ok(())
    }

    /// Number of edges E.
    pub fn n_edges(&self) -> usize {
        self.edges.n_edges()
    }

    /// Number of dofs 4E + T.
    pub fn n_dofs(&self) -> usize {
        self.pattern.n
    }

    /// First displacement dof (2E).
    pub fn displacement_offset(&self) -> usize {
        2 * self.n_edges()
    }

    /// First pressure dof (4E).
    pub fn pressure_offset(&self) -> usize {
        4 * self.n_edges()
    }

    /// Fill-reducing elimination order of the dofs for the static-pivot LU
    /// ([`crate::solvers::static_pivot_lu`]): geometric nested dissection
    /// ([`crate::fem::ordering`]) of the dofs placed at their edge midpoints and triangle
    /// centroids and coupled by the assembly patches; in each block the stress and displacement
    /// dofs come before the pressures. (The solver then moves each pressure after the last dof
    /// of its triangle, [`crate::solvers::static_pivot_lu::delay_zero_diagonals`].)
    pub fn elimination_order(&self) -> Vec<u32> {
        let (ne, n, po) = (self.n_edges(), self.n_dofs(), self.pressure_offset());
        let mut points = vec![[0.0; 2]; n];
        for (e, &[a, b]) in self.edges.edges.iter().enumerate() {
            let (p, q) = (self.mesh.points[a], self.mesh.points[b]);
            let mid = [0.5 * (p[0] + q[0]), 0.5 * (p[1] + q[1])];
            for d in [e, ne + e, 2 * ne + 2 * e, 2 * ne + 2 * e + 1] {
                points[d] = mid;
            }
        }
        for (t, tri) in self.mesh.triangles.iter().enumerate() {
            let v = tri.map(|k| self.mesh.points[k]);
            points[po + t] = [
                (v[0][0] + v[1][0] + v[2][0]) / 3.0,
                (v[0][1] + v[1][1] + v[2][1]) / 3.0,
            ];
        }
        let m = self.pattern.m;
        let patches: Vec<usize> = self
            .pattern
            .element_dofs
            .iter()
            .map(|&d| d as usize)
            .collect();
        let (order, blocks) = crate::fem::ordering::nested_dissection(&points, &patches, m, 8);
        let mut dofs: Vec<usize> = Vec::with_capacity(n);
        for w in blocks.windows(2) {
            let block = &order[w[0]..w[1]];
            dofs.extend(block.iter().filter(|&&d| d < po));
            dofs.extend(block.iter().filter(|&&d| d >= po));
        }
        dofs.into_iter().map(|d| d as u32).collect()
    }

    /// Global dofs of the six BDM1 basis functions of triangle `t`.
    fn u_dofs(&self, t: usize) -> [usize; 6] {
        let ne = self.n_edges();
        let ee = self.edges.element_edges[t];
        std::array::from_fn(|m| 2 * ne + 2 * ee[m / 2] + m % 2)
    }

    /// The reference state: P = 0, u = 0, p = 2(c₁ − c₂) (stress free).
    pub fn initial_state(&self, model: &MechanicsModel) -> Vec<f64> {
        let mut x = vec![0.0; self.n_dofs()];
        let off = self.pressure_offset();
        x[off..].fill(model.material.rest_pressure());
        x
    }

    /// Sets the eliminated moments of `x` to their values at (t, s).
    pub fn apply_constraints(&self, x: &mut [f64], t: f64, s: f64) {
        for c in &self.constraints {
            x[c.dof] = c.scale * c.law.value(t, s);
        }
    }

    /// Whether any boundary data depend on time.
    pub fn is_time_dependent(&self) -> bool {
        self.constraints.iter().any(|c| c.law.is_time_dependent())
            || self
                .edge_terms
                .iter()
                .any(|t| t.data.iter().any(|(_, l)| l.is_time_dependent()))
    }

    /// ∇u_h on triangle `t` (constant).
    pub fn displacement_gradient(&self, x: &[f64], t: usize) -> Matrix2<f64> {
        let el = &self.bdm[t];
        self.u_dofs(t)
            .iter()
            .enumerate()
            .map(|(m, &d)| el.gradient(m) * x[d])
            .sum()
    }

    /// u_h at barycentric point `l` of triangle `t`.
    pub fn displacement_at(&self, x: &[f64], t: usize, l: [f64; 3]) -> [f64; 2] {
        let el = &self.bdm[t];
        let u: Vector2<f64> = self
            .u_dofs(t)
            .iter()
            .enumerate()
            .map(|(m, &d)| el.value(m, l) * x[d])
            .sum();
        [u.x, u.y]
    }

    /// Displacement at the mesh vertices: the mean over the triangles sharing each vertex
    /// (the tangential component of a BDM1 field is discontinuous).
    pub fn vertex_displacements(&self, x: &[f64]) -> Vec<[f64; 2]> {
        let nv = self.mesh.n_nodes();
        let mut acc = vec![[0.0; 2]; nv];
        let mut count = vec![0.0; nv];
        for (t, tri) in self.mesh.triangles.iter().enumerate() {
            for (i, &v) in tri.iter().enumerate() {
                let mut l = [0.0; 3];
                l[i] = 1.0;
                let u = self.displacement_at(x, t, l);
                acc[v][0] += u[0];
                acc[v][1] += u[1];
                count[v] += 1.0;
            }
        }
        for (a, c) in acc.iter_mut().zip(&count) {
            a[0] /= c;
            a[1] /= c;
        }
        acc
    }

    /// P_h (the stress unknown) at reference point `xp` of triangle `t`.
    pub fn stress_at(&self, x: &[f64], t: usize, xp: Vector2<f64>) -> Matrix2<f64> {
        let ne = self.n_edges();
        let el = &self.rt[t];
        let ee = self.edges.element_edges[t];
        let mut p = Matrix2::zeros();
        for k in 0..3 {
            let phi = el.value(k, xp);
            for i in 0..2 {
                let c = x[i * ne + ee[k]];
                p[(i, 0)] += c * phi.x;
                p[(i, 1)] += c * phi.y;
            }
        }
        p
    }

    /// Row-wise divergence of P_h on triangle `t`.
    pub fn stress_divergence(&self, x: &[f64], t: usize) -> Vector2<f64> {
        let ne = self.n_edges();
        let el = &self.rt[t];
        let ee = self.edges.element_edges[t];
        let mut d = Vector2::zeros();
        for k in 0..3 {
            for i in 0..2 {
                d[i] += el.divergence(k) * x[i * ne + ee[k]];
            }
        }
        d
    }

    fn position(&self, t: usize, l: [f64; 3]) -> Vector2<f64> {
        let v = &self.rt[t].vertices;
        v[0] * l[0] + v[1] * l[1] + v[2] * l[2]
    }
}

/// Per-patch kernel output.
struct PatchOut {
    r: [f64; PATCH],
    k: [f64; PATCH * PATCH],
}

/// (A[G])ᵢⱼ = Σₖₗ A[2i+j][2k+l] Gₖₗ.
fn apply_tangent(a: &Tangent, g: &Matrix2<f64>) -> Matrix2<f64> {
    let gf = [g[(0, 0)], g[(0, 1)], g[(1, 0)], g[(1, 1)]];
    let mut out = Matrix2::zeros();
    for i in 0..2 {
        for j in 0..2 {
            out[(i, j)] = (0..4).map(|s| a[2 * i + j][s] * gf[s]).sum();
        }
    }
    out
}

/// Everything the kernels need besides the problem.
struct Inputs<'a> {
    x: &'a [f64],
    ta: &'a [f64],
    model: &'a MechanicsModel,
    tissue: Option<&'a TissueMechanics>,
    body: Option<&'a BodyForce>,
    traction: Option<&'a BoundaryTraction>,
    t: f64,
    s: f64,
    kappa: f64,
    mu: f64,
}

impl MixedPrimal {
    /// Element patch of triangle `t`: local 0..6 stress (row i, edge k at 3i + k), 6..12
    /// displacement, 12 pressure, 13 unused.
    fn element_kernel(
        &self,
        t: usize,
        inp: &Inputs<'_>,
        out: &mut PatchOut,
        matrix: bool,
    ) -> Result<(), Inversion> {
        out.r.fill(0.0);
        if matrix {
            out.k.fill(0.0);
        }
        let ne = self.n_edges();
        let x = inp.x;
        let (rt, bdm) = (&self.rt[t], &self.bdm[t]);
        let ee = self.edges.element_edges[t];
        let tri = self.mesh.triangles[t];
        let ud = self.u_dofs(t);
        let grads: [Matrix2<f64>; 6] = std::array::from_fn(|m| bdm.gradient(m));
        let mut gu = Matrix2::zeros();
        for m in 0..6 {
            gu += grads[m] * x[ud[m]];
        }
        let jm1 = jacobian_minus_one(&gu);
        let f = Matrix2::identity() + gu;
        let centroid = self.position(t, [1.0 / 3.0; 3]);
        let inverted = |j: f64| Inversion {
            element: t,
            position: [centroid.x, centroid.y],
            j,
        };
        if !(1.0 + jm1 > 0.0) {
            return Err(inverted(1.0 + jm1));
        }
        let law = element_law(inp.tissue, inp.model, t);
        let (pm, a_passive) = law.passive_pk1_and_tangent(&f).map_err(|e| inverted(e.j))?;
        let cof = cofactor(&f);
        let p = x[4 * ne + t];
        let pc: [[f64; 3]; 2] = std::array::from_fn(|i| std::array::from_fn(|k| x[i * ne + ee[k]]));
        let area = rt.area;
        let m = PATCH;
        let mut f_int = Vector2::zeros();
        for (l, &wq) in self.rule.points.iter().zip(&self.rule.weights) {
            let w = wq * area;
            let xq = self.position(t, *l);
            let ta: f64 = (0..3).map(|b| l[b] * inp.ta[tri[b]]).sum();
            let phat = pm + law.active_pk1(&f, ta) - cof * p;
            let phi: [Vector2<f64>; 3] = std::array::from_fn(|k| rt.value(k, xq));
            let mut ph = Matrix2::zeros();
            for i in 0..2 {
                for k in 0..3 {
                    ph[(i, 0)] += pc[i][k] * phi[k].x;
                    ph[(i, 1)] += pc[i][k] * phi[k].y;
                }
            }
            let diff = ph - phat;
            let body = inp.body.map(|b| {
                let v = b([xq.x, xq.y]);
                Vector2::new(v[0], v[1])
            });
            if let Some(b) = body {
                f_int += b * w;
            }
            for i in 0..2 {
                for k in 0..3 {
                    out.r[3 * i + k] += w * (diff[(i, 0)] * phi[k].x + diff[(i, 1)] * phi[k].y);
                }
            }
            let vals: [Vector2<f64>; 6] = std::array::from_fn(|mm| bdm.value(mm, *l));
            for mm in 0..6 {
                let mut rv = phat.component_mul(&grads[mm]).sum();
                if let Some(b) = body {
                    rv -= b.dot(&vals[mm]);
                }
                out.r[6 + mm] += w * rv;
            }
            if !matrix {
                continue;
            }
            let mut a = a_passive;
            law.add_active_tangent(ta, &mut a);
            for r in 0..4 {
                for s in 0..4 {
                    a[r][s] -= p * COFACTOR_DERIVATIVE[r][s];
                }
            }
            let ag: [Matrix2<f64>; 6] = std::array::from_fn(|n| apply_tangent(&a, &grads[n]));
            for i in 0..2 {
                for k in 0..3 {
                    let row = 3 * i + k;
                    for l2 in 0..3 {
                        out.k[row * m + 3 * i + l2] += w * phi[l2].dot(&phi[k]);
                    }
                    for n in 0..6 {
                        out.k[row * m + 6 + n] -=
                            w * (ag[n][(i, 0)] * phi[k].x + ag[n][(i, 1)] * phi[k].y);
                    }
                    out.k[row * m + 12] += w * (cof[(i, 0)] * phi[k].x + cof[(i, 1)] * phi[k].y);
                }
            }
            for mm in 0..6 {
                let row = 6 + mm;
                for n in 0..6 {
                    out.k[row * m + 6 + n] += w * ag[n].component_mul(&grads[mm]).sum();
                }
                let c = w * cof.component_mul(&grads[mm]).sum();
                out.k[row * m + 12] -= c;
                out.k[12 * m + row] -= c;
            }
        }
        // Equilibrium least squares: κ ∫ (Div P_h + f)·Div Q, Div Q of row i, edge k = e_i s_k/|T|.
        let div: [f64; 3] = std::array::from_fn(|k| rt.divergence(k));
        for i in 0..2 {
            let dp: f64 = (0..3).map(|k| div[k] * pc[i][k]).sum();
            let res = dp * area + f_int[i];
            for k in 0..3 {
                out.r[3 * i + k] += inp.kappa * div[k] * res;
                if matrix {
                    for l2 in 0..3 {
                        out.k[(3 * i + k) * m + 3 * i + l2] += inp.kappa * div[k] * div[l2] * area;
                    }
                }
            }
        }
        // Incompressibility: −∫ q [(J − 1) + (p − p₀)/κ_b] (1/κ_b = 0 for the exact constraint,
        // the penalty variant of [`super::mechanics::Incompressibility`] otherwise).
        let (inv_bulk, p0) = match inp.model.incompressibility {
            Incompressibility::Exact => (0.0, 0.0),
            Incompressibility::Penalty { bulk_modulus } => {
                (1.0 / bulk_modulus, inp.model.material.rest_pressure())
            }
        };
        out.r[12] -= area * (jm1 + (p - p0) * inv_bulk);
        if matrix {
            out.k[12 * m + 12] -= area * inv_bulk;
        }
        self.add_pin_springs(t, &ud, x, inp.mu, out, matrix);
        Ok(())
    }

    /// The pinned points of triangle `t` (displacement dofs `ud` of `x`): energy ½ k (u·e_c)²
    /// with k = `mu`, added to the patch's displacement rows.
    fn add_pin_springs(
        &self,
        t: usize,
        ud: &[usize; 6],
        x: &[f64],
        mu: f64,
        out: &mut PatchOut,
        matrix: bool,
    ) {
        let bdm = &self.bdm[t];
        let m = PATCH;
        for sp in self.springs.iter().filter(|s| s.triangle == t) {
            let vals: [f64; 6] =
                std::array::from_fn(|mm| bdm.value(mm, sp.barycentric)[sp.component]);
            let u: f64 = (0..6).map(|mm| vals[mm] * x[ud[mm]]).sum();
            for a in 0..6 {
                out.r[6 + a] += mu * u * vals[a];
                if matrix {
                    for b in 0..6 {
                        out.k[(6 + a) * m + 6 + b] += mu * vals[a] * vals[b];
                    }
                }
            }
        }
    }

    /// Edge patch: local 0..6 displacement of `minus`, 6..12 of `plus` (unused on the
    /// boundary), 12, 13 the two stress rows across the edge.
    fn edge_kernel(&self, term: &EdgeTerm, inp: &Inputs<'_>, out: &mut PatchOut, matrix: bool) {
        out.r.fill(0.0);
        if matrix {
            out.k.fill(0.0);
        }
        let ne = self.n_edges();
        let x = inp.x;
        let e = term.edge;
        let [va, vb] = self.edges.edges[e];
        let (pa, pb) = (self.mesh.points[va], self.mesh.points[vb]);
        let a = Vector2::new(pa[0], pa[1]);
        let d = Vector2::new(pb[0] - pa[0], pb[1] - pa[1]);
        let len = d.norm();
        let n = term.normal;
        let boundary = term.plus == usize::MAX;
        let tangent = Vector2::new(-n.y, n.x);
        let traction = Vector2::new(x[e], x[ne + e]) * (term.sign / len);
        let pen = self.params.penalty * inp.mu / len;
        let g_t: f64 = term
            .data
            .iter()
            .map(|&(c, law)| law.value(inp.t, inp.s) * tangent[c])
            .sum();
        let all_sides = [term.minus, term.plus];
        let sides = &all_sides[..if boundary { 1 } else { 2 }];
        let mut dofs = [0usize; 12];
        let mut grads = [Matrix2::zeros(); 12];
        for (si, &tt) in sides.iter().enumerate() {
            dofs[6 * si..6 * si + 6].copy_from_slice(&self.u_dofs(tt));
            for mm in 0..6 {
                grads[6 * si + mm] = self.bdm[tt].gradient(mm);
            }
        }
        let nb = 6 * sides.len();
        let avg = if boundary { 1.0 } else { 0.5 };
        let m = PATCH;
        for &(sq, wq) in &EDGE_GAUSS {
            let w = wq * len;
            let xq = a + d * sq;
            // Jump of each basis function: + on minus, − on plus; tangential part on the boundary.
            let mut jump = [Vector2::zeros(); 12];
            for (si, &tt) in sides.iter().enumerate() {
                let el = &self.bdm[tt];
                let l = el.barycentric(xq);
                let sign = if si == 0 { 1.0 } else { -1.0 };
                for mm in 0..6 {
                    let v = el.value(mm, l) * sign;
                    jump[6 * si + mm] = if boundary {
                        tangent * v.dot(&tangent)
                    } else {
                        v
                    };
                }
            }
            let mut ju = Vector2::zeros();
            for b in 0..nb {
                ju += jump[b] * x[dofs[b]];
            }
            if boundary {
                ju -= tangent * g_t;
            }
            for b in 0..nb {
                let gn = grads[b] * n * (avg * inp.mu);
                out.r[b] += w * (-traction.dot(&jump[b]) - gn.dot(&ju) + pen * ju.dot(&jump[b]));
                if !matrix {
                    continue;
                }
                for i in 0..2 {
                    out.k[b * m + 12 + i] -= w * term.sign / len * jump[b][i];
                }
                for c in 0..nb {
                    out.k[b * m + c] += w * (-gn.dot(&jump[c]) + pen * jump[c].dot(&jump[b]));
                }
            }
        }
    }

    /// Boundary traction loads ∫_e t̄·v on every boundary edge (eliminated rows are skipped by
    /// the caller).
    fn add_loads(&self, inp: &Inputs<'_>, out: &mut [f64]) {
        let Some(trac) = inp.traction else {
            return;
        };
        for e in 0..self.n_edges() {
            let [t1, t2] = self.edges.edge_triangles[e];
            if t2 != usize::MAX {
                continue;
            }
            let k1 = self.edges.element_edges[t1]
                .iter()
                .position(|&x| x == e)
                .unwrap();
            let (n_e, len) = self.edges.normal(&self.mesh, e);
            let n_out = n_e * self.edges.element_signs[t1][k1];
            let [va, vb] = self.edges.edges[e];
            let (pa, pb) = (self.mesh.points[va], self.mesh.points[vb]);
            let el = &self.bdm[t1];
            let ud = self.u_dofs(t1);
            for &(sq, wq) in &EDGE_GAUSS {
                let xq = Vector2::new(pa[0] + sq * (pb[0] - pa[0]), pa[1] + sq * (pb[1] - pa[1]));
                let tv = trac([xq.x, xq.y], [n_out.x, n_out.y]);
                let l = el.barycentric(xq);
                for mm in 0..6 {
                    let v = el.value(mm, l);
                    out[ud[mm]] -= wq * len * (tv[0] * v.x + tv[1] * v.y);
                }
            }
        }
    }
}

/// Newton solver of the mixed-primal problem (sparse LU, reused symbolic analysis, the last
/// factorisation tried first).
pub struct MixedPrimalSolver {
    /// The discrete problem.
    pub problem: MixedPrimal,
    /// Constitutive model.
    pub model: MechanicsModel,
    /// Newton settings.
    pub params: NewtonParams,
    /// Optional body force (manufactured solutions).
    pub body_force: Option<BodyForce>,
    /// Optional boundary traction (manufactured solutions).
    pub traction: Option<BoundaryTraction>,
    /// The law of every element, if the body is not one material.
    pub tissue: Option<Arc<TissueMechanics>>,
    system: NewtonSystem<Vec<PatchOut>>,
}

impl std::fmt::Debug for MixedPrimalSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MixedPrimalSolver")
            .field("problem", &self.problem)
            .field("model", &self.model)
            .finish()
    }
}

/// The prescribed displacement components of every edge, by boundary condition.
///
/// # Errors
/// An unknown tag, a roller not aligned with an axis, or two laws for one component.
fn prescribed_components(
    mesh: &Mesh,
    edges: &EdgeSpace,
    bcs: &MechanicsBcs,
) -> Result<Vec<Vec<(usize, DisplacementLaw)>>, BcError> {
    let ne = edges.n_edges();
    let mut edge_of: std::collections::HashMap<(usize, usize), usize> =
        std::collections::HashMap::with_capacity(ne);
    for (e, &[a, b]) in edges.edges.iter().enumerate() {
        edge_of.insert((a, b), e);
    }
    let mut prescribed: Vec<Vec<(usize, DisplacementLaw)>> = vec![Vec::new(); ne];
    for &(tag, cond) in &bcs.edges {
        let tagged: Vec<usize> = mesh
            .boundary
            .iter()
            .filter(|(_, t)| *t == tag)
            .map(|([a, b], _)| edge_of[&((*a).min(*b), (*a).max(*b))])
            .collect();
        if tagged.is_empty() {
            return Err(BcError::UnknownTag { tag });
        }
        for &e in &tagged {
            let list: Vec<(usize, DisplacementLaw)> = match cond {
                EdgeCondition::TractionFree => continue,
                EdgeCondition::Clamped => {
                    vec![(0, DisplacementLaw::ZERO), (1, DisplacementLaw::ZERO)]
                }
                EdgeCondition::Roller => {
                    let (n, _) = edges.normal(mesh, e);
                    let Some(c) = axis_of(&n) else {
                        let [a, b] = edges.edges[e];
                        return Err(BcError::RollerNotAxisAligned {
                            tag,
                            a: mesh.points[a],
                            b: mesh.points[b],
                        });
                    };
                    vec![(c, DisplacementLaw::ZERO)]
                }
                EdgeCondition::Displacement { component, law } => match component {
                    Component::X => vec![(0, law)],
                    Component::Y => vec![(1, law)],
                    Component::Both => vec![(0, law), (1, law)],
                },
            };
            for (c, law) in list {
                if let Some(&(_, old)) = prescribed[e].iter().find(|(k, _)| *k == c) {
                    if old != law {
                        let [a, _] = edges.edges[e];
                        return Err(BcError::Conflict {
                            position: mesh.points[a],
                            component: c,
                        });
                    }
                    continue;
                }
                prescribed[e].push((c, law));
            }
        }
    }
    Ok(prescribed)
}

/// The moment constraints (strong normal data), the constrained-dof map and the edge terms
/// (interior jumps and weak tangential data) from the prescribed components.
///
/// # Errors
/// A component aligned with neither the normal nor the tangent, or conflicting laws.
#[allow(clippy::type_complexity)]
fn edge_conditions(
    mesh: &Mesh,
    edges: &EdgeSpace,
    prescribed: &[Vec<(usize, DisplacementLaw)>],
) -> Result<(Vec<MomentConstraint>, Vec<u32>, Vec<EdgeTerm>), BcError> {
    let ne = edges.n_edges();
    let n = 4 * ne + mesh.n_triangles();
    let mut constraints = Vec::new();
    let mut constrained = vec![u32::MAX; n];
    let mut edge_terms = Vec::new();
    for e in 0..ne {
        let [t1, t2] = edges.edge_triangles[e];
        let (n_e, len) = edges.normal(mesh, e);
        if t2 != usize::MAX {
            let k1 = edges.element_edges[t1]
                .iter()
                .position(|&x| x == e)
                .unwrap();
            let (minus, plus) = if edges.element_signs[t1][k1] > 0.0 {
                (t1, t2)
            } else {
                (t2, t1)
            };
            edge_terms.push(EdgeTerm {
                edge: e,
                minus,
                plus,
                normal: n_e,
                sign: 1.0,
                data: Vec::new(),
            });
            continue;
        }
        if prescribed[e].is_empty() {
            continue;
        }
        let k1 = edges.element_edges[t1]
            .iter()
            .position(|&x| x == e)
            .unwrap();
        let s = edges.element_signs[t1][k1];
        let n_out = n_e * s;
        let tangent = Vector2::new(-n_out.y, n_out.x);
        let list = &prescribed[e];
        // Normal part: strong on the two moments when it is determined by the data.
        let both = list.len() == 2;
        let normal_axis = axis_of(&n_out);
        let tangential_axis = axis_of(&tangent);
        let mut weak = Vec::new();
        for &(c, law) in list {
            let normal_c = both || normal_axis == Some(c);
            let tangential_c = both || tangential_axis == Some(c);
            if !normal_c && !tangential_c {
                let [a, b] = edges.edges[e];
                return Err(BcError::ComponentNotAligned {
                    tag: mesh
                        .boundary
                        .iter()
                        .find(|(ab, _)| ab.contains(&a) && ab.contains(&b))
                        .map_or(0, |(_, t)| *t),
                    a: mesh.points[a],
                    b: mesh.points[b],
                });
            }
            if normal_c && n_e[c].abs() > 1e-12 {
                for j in 0..2 {
                    let dof = 2 * ne + 2 * e + j;
                    let scale = n_e[c] * len / 2.0;
                    let idx = constrained[dof];
                    if idx == u32::MAX {
                        constrained[dof] = constraints.len() as u32;
                        constraints.push(MomentConstraint { dof, law, scale });
                    } else {
                        // Both components: the moment is the sum of their parts, which
                        // only works when they share the law (ZERO or equal ramps).
                        let con = &mut constraints[idx as usize];
                        if con.law != law {
                            let [a, _] = edges.edges[e];
                            return Err(BcError::Conflict {
                                position: mesh.points[a],
                                component: c,
                            });
                        }
                        con.scale += scale;
                    }
                }
            }
            if tangential_c && tangent[c].abs() > 1e-12 {
                weak.push((c, law));
            }
        }
        if !weak.is_empty() {
            edge_terms.push(EdgeTerm {
                edge: e,
                minus: t1,
                plus: usize::MAX,
                normal: n_out,
                sign: s,
                data: weak,
            });
        }
    }
    Ok((constraints, constrained, edge_terms))
}

/// The assembly patches: per triangle its stress, displacement and pressure dofs, per edge term
/// the displacements of its two triangles and the edge's stress dofs.
fn patch_pattern(edges: &EdgeSpace, nt: usize, edge_terms: &[EdgeTerm]) -> ElementSparsity {
    let ne = edges.n_edges();
    let mut dofs: Vec<u32> = Vec::with_capacity((nt + edge_terms.len()) * PATCH);
    let u_dofs = |t: usize| -> [u32; 6] {
        let ee = edges.element_edges[t];
        std::array::from_fn(|m| (2 * ne + 2 * ee[m / 2] + m % 2) as u32)
    };
    for t in 0..nt {
        let ee = edges.element_edges[t];
        for i in 0..2 {
            for k in 0..3 {
                dofs.push((i * ne + ee[k]) as u32);
            }
        }
        dofs.extend_from_slice(&u_dofs(t));
        let p = (4 * ne + t) as u32;
        dofs.push(p);
        dofs.push(p);
    }
    for term in edge_terms {
        dofs.extend_from_slice(&u_dofs(term.minus));
        let other = if term.plus == usize::MAX {
            term.minus
        } else {
            term.plus
        };
        dofs.extend_from_slice(&u_dofs(other));
        dofs.push(term.edge as u32);
        dofs.push((ne + term.edge) as u32);
    }
    ElementSparsity::new(4 * ne + nt, PATCH, dofs)
}

/// The springs of the pinned points (each a mesh vertex).
///
/// # Errors
/// [`BcError::PinNotAVertex`] for a point farther than 1e-6 √|Ω| from every vertex.
fn pin_springs(mesh: &Mesh, bcs: &MechanicsBcs, area: f64) -> Result<Vec<Spring>, BcError> {
    let mut springs = Vec::new();
    for &(point, component) in &bcs.pinned {
        let (mut best, mut dist) = (0, f64::INFINITY);
        for (v, q) in mesh.points.iter().enumerate() {
            let d = (q[0] - point[0]).hypot(q[1] - point[1]);
            if d < dist {
                best = v;
                dist = d;
            }
        }
        if dist > 1e-6 * area.sqrt() {
            return Err(BcError::PinNotAVertex {
                point,
                distance: dist,
            });
        }
        let t = mesh
            .triangles
            .iter()
            .position(|tri| tri.contains(&best))
            .expect("a vertex belongs to a triangle");
        let barycentric = std::array::from_fn(|i| {
            if mesh.triangles[t][i] == best {
                1.0
            } else {
                0.0
            }
        });
        let comps: &[usize] = match component {
            Component::X => &[0],
            Component::Y => &[1],
            Component::Both => &[0, 1],
        };
        for &c in comps {
            springs.push(Spring {
                triangle: t,
                barycentric,
                component: c,
            });
        }
    }
    Ok(springs)
}

const CHUNK: usize = 4096;

/// The Newton policy of this formulation: the last factorisation (of a nearby state: the
/// previous iteration or solve) is tried first, refined against the new matrix; and the
/// residual bottoms out near 1e-11 (the least-squares weight κ = |Ω| makes the stress rows'
/// terms large against their sum), so a residual within 100× of the tolerance that the last
/// full step reduced by less than 2× has left Newton's quadratic phase: it is converged to
/// rounding.
const POLICY: NewtonPolicy = NewtonPolicy {
    reuse_factorization: true,
    refinement_step_limit: None,
    forcing: None,
    stall: Some(StallRule {
        factor: 100.0,
        reduction: 0.5,
    }),
};

/// The mixed-primal equations as Newton's method sees them.
struct MixedPrimalEquations<'a> {
    problem: &'a MixedPrimal,
    model: &'a MechanicsModel,
    tissue: Option<&'a TissueMechanics>,
    body: Option<&'a BodyForce>,
    traction: Option<&'a BoundaryTraction>,
}

impl MixedPrimalEquations<'_> {
    fn kappa(&self) -> f64 {
        self.problem
            .params
            .equilibrium_weight
            .unwrap_or(self.problem.area)
    }

    fn mu(&self) -> f64 {
        2.0 * (self.model.material.c1 + self.model.material.c2)
    }
}

impl NewtonProblem for MixedPrimalEquations<'_> {
    type Scratch = Vec<PatchOut>;

    fn constraint_gap(&self, x: &[f64], t: f64, s: f64, gap: &mut [f64]) -> bool {
        let mut has_gap = false;
        for c in &self.problem.constraints {
            let gv = c.scale * c.law.value(t, s) - x[c.dof];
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
        scratch: &mut Vec<PatchOut>,
        x: &[f64],
        ta: &[f64],
        (t, s): (f64, f64),
        mut jacobian: Option<&mut [f64]>,
        gap: Option<&[f64]>,
        out: &mut [f64],
    ) -> Result<(), Inversion> {
        let kappa = self.kappa();
        let mu = self.mu();
        let pb = self.problem;
        out.fill(0.0);
        if let Some(values) = jacobian.as_deref_mut() {
            values.fill(0.0);
        }
        let matrix = jacobian.is_some();
        let inp = Inputs {
            x,
            ta,
            model: self.model,
            tissue: self.tissue,
            body: self.body,
            traction: self.traction,
            t,
            s,
            kappa,
            mu,
        };
        let nt = pb.mesh.n_triangles();
        let n_patch = pb.pattern.n_elements();
        let m = PATCH;
        for start in (0..n_patch).step_by(CHUNK) {
            let end = (start + CHUNK).min(n_patch);
            let buf = &mut scratch[..end - start];
            let failed: Option<Inversion> = buf
                .par_iter_mut()
                .enumerate()
                .filter_map(|(i, po)| {
                    let patch = start + i;
                    if patch < nt {
                        pb.element_kernel(patch, &inp, po, matrix).err()
                    } else {
                        pb.edge_kernel(&pb.edge_terms[patch - nt], &inp, po, matrix);
                        None
                    }
                })
                .min_by_key(|inv| inv.element);
            if let Some(inv) = failed {
                return Err(inv);
            }
            for (i, po) in buf.iter().enumerate() {
                let patch = start + i;
                let dofs = pb.pattern.dofs(patch);
                let slots = &pb.pattern.slots[patch * m * m..(patch + 1) * m * m];
                // The element patch repeats its pressure dof (local 13): skip it.
                let active = if patch < nt { 13 } else { m };
                let boundary_edge = patch >= nt && pb.edge_terms[patch - nt].plus == usize::MAX;
                for a in 0..active {
                    if boundary_edge && (6..12).contains(&a) {
                        continue;
                    }
                    let ra = dofs[a] as usize;
                    let a_free = pb.constrained[ra] == u32::MAX;
                    if a_free {
                        out[ra] += po.r[a];
                    }
                    let Some(values) = jacobian.as_deref_mut() else {
                        continue;
                    };
                    for b in 0..active {
                        if boundary_edge && (6..12).contains(&b) {
                            continue;
                        }
                        let cb = dofs[b] as usize;
                        let b_free = pb.constrained[cb] == u32::MAX;
                        let v = po.k[a * m + b];
                        if a_free && b_free {
                            values[slots[a * m + b] as usize] += v;
                        } else if a_free {
                            if let Some(g) = gap {
                                out[ra] += v * g[cb];
                            }
                        }
                    }
                }
            }
        }
        let mut loads = vec![0.0; 0];
        if inp.traction.is_some() {
            loads = vec![0.0; out.len()];
            pb.add_loads(&inp, &mut loads);
        }
        for (i, l) in loads.iter().enumerate() {
            if pb.constrained[i] == u32::MAX {
                out[i] += l;
            }
        }
        if let Some(values) = jacobian {
            for c in &pb.constraints {
                values[pb.diag[c.dof] as usize] = 1.0;
            }
        }
        Ok(())
    }

    /// Dimensionless residual norm: stress rows / (μ L), displacement rows / μ, pressure rows
    /// / |Ω| (L = |Ω|^½; the units of the three tests), free rows only.
    fn scaled_norm(&self, r: &[f64]) -> f64 {
        let pb = self.problem;
        let mu = self.mu();
        let l = pb.area.sqrt();
        let (uo, po) = (pb.displacement_offset(), pb.pressure_offset());
        let mut acc = 0.0;
        for (i, &v) in r.iter().enumerate() {
            if pb.constrained[i] != u32::MAX {
                continue;
            }
            let s = if i < uo {
                mu * l
            } else if i < po {
                mu
            } else {
                pb.area
            };
            acc += (v / s).powi(2);
        }
        acc.sqrt()
    }

    fn impose_constraints(&self, x: &mut [f64], t: f64, s: f64) {
        self.problem.apply_constraints(x, t, s);
    }
}

impl MixedPrimalSolver {
    /// Symbolic LU analysis of the pattern: the static-pivot LU in the order of
    /// [`MixedPrimal::elimination_order`], or faer's partial-pivoting LU (COLAMD) when
    /// `linear.method` is [`DirectMethod::Lu`].
    ///
    /// # Errors
    /// [`SparseDirectError`] if the analysis fails.
    pub fn new(
        problem: MixedPrimal,
        model: MechanicsModel,
        params: NewtonParams,
        linear: SparseDirectParams,
    ) -> Result<Self, SparseDirectError> {
        let n = problem.n_dofs();
        let off = problem.pressure_offset();
        let signs: Vec<i8> = (0..n).map(|i| if i < off { 1 } else { -1 }).collect();
        // LDLᵀ needs symmetric values: the static-pivot LU unless faer's LU is asked for.
        let method = match linear.method {
            DirectMethod::Lu => DirectMethod::Lu,
            DirectMethod::Ldlt | DirectMethod::StaticPivotLu => DirectMethod::StaticPivotLu,
        };
        let order = (method == DirectMethod::StaticPivotLu).then(|| problem.elimination_order());
        let linear = SparseDirectSolver::with_ordering(
            n,
            &problem.pattern.row_ptr,
            &problem.pattern.col_idx,
            &signs,
            order.as_deref(),
            SparseDirectParams { method, ..linear },
        )?;
        let chunk = CHUNK.min(problem.pattern.n_elements());
        let scratch = (0..chunk)
            .map(|_| PatchOut {
                r: [0.0; PATCH],
                k: [0.0; PATCH * PATCH],
            })
            .collect();
        Ok(Self {
            system: NewtonSystem::new(n, problem.pattern.nnz(), linear, scratch),
            problem,
            model,
            params,
            body_force: None,
            traction: None,
            tissue: None,
        })
    }

    /// Newton solve at (t, s) from `x` (updated in place): [`newton::solve`] with this
    /// formulation's policy (factorisation reuse, stall rule), no step cuts.
    ///
    /// # Errors
    /// [`MechanicsError`] on non-convergence, inversion, non-finite residuals or a linear-solver
    /// failure.
    pub fn solve(
        &mut self,
        x: &mut [f64],
        ta: &[f64],
        t: f64,
        s: f64,
    ) -> Result<NewtonInfo, MechanicsError> {
        assert!(x.len() == self.problem.n_dofs() && ta.len() == self.problem.mesh.n_nodes());
        let eq = MixedPrimalEquations {
            problem: &self.problem,
            model: &self.model,
            tissue: self.tissue.as_deref(),
            body: self.body_force.as_ref(),
            traction: self.traction.as_ref(),
        };
        newton::solve(&eq, &mut self.system, &self.params, POLICY, x, ta, t, s)
    }

    /// Load or time increment with step cuts, as
    /// [`super::TaylorHoodSolver::solve_increment`].
    ///
    /// # Errors
    /// The last [`MechanicsError`] once the cuts are exhausted.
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

    /// The residual (`jacobian` false) or the Jacobian values (`jacobian` true) at x and (t, s).
    fn assembled(
        &mut self,
        x: &[f64],
        ta: &[f64],
        (t, s): (f64, f64),
        jacobian: bool,
    ) -> Result<Vec<f64>, Inversion> {
        let eq = MixedPrimalEquations {
            problem: &self.problem,
            model: &self.model,
            tissue: self.tissue.as_deref(),
            body: self.body_force.as_ref(),
            traction: self.traction.as_ref(),
        };
        let sys = &mut self.system;
        let values = jacobian.then_some(&mut sys.values[..]);
        eq.assemble(
            &mut sys.scratch,
            x,
            ta,
            (t, s),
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

    /// Residual at x and (t, s), eliminated rows zero (tests).
    ///
    /// # Errors
    /// The inverted element, if any.
    pub fn residual(
        &mut self,
        x: &[f64],
        ta: &[f64],
        t: f64,
        s: f64,
    ) -> Result<Vec<f64>, Inversion> {
        self.assembled(x, ta, (t, s), false)
    }

    /// Jacobian values (pattern `self.problem.pattern`) at x (tests).
    ///
    /// # Errors
    /// The inverted element, if any.
    pub fn jacobian(
        &mut self,
        x: &[f64],
        ta: &[f64],
        t: f64,
        s: f64,
    ) -> Result<Vec<f64>, Inversion> {
        self.assembled(x, ta, (t, s), true)
    }

    /// Drops the reusable factorisation: the next Newton iteration factorises. The coupled
    /// run calls it at every checkpoint, so that a run resumed there (which starts without
    /// one) repeats the uninterrupted run bitwise.
    pub fn forget_factorization(&mut self) {
        self.system.forget_factorization();
    }

    /// Number of stored entries of the pattern.
    pub fn nnz(&self) -> usize {
        self.problem.pattern.nnz()
    }

    /// Stored entries of the LU factor (0 with faer's LU, which does not report them).
    pub fn nnz_factor(&self) -> usize {
        self.system.linear().nnz_factor()
    }

    /// F, J, p, σ and S at barycentric point `l` of triangle `e`: F from the BDM1 displacement,
    /// the stresses from the stress unknown P_h (σ = P_h Fᵀ/J, S = F⁻¹P_h), p the P0 pressure.
    ///
    /// # Errors
    /// The element, if J ≤ 0 there.
    pub fn point_stress(
        &self,
        x: &[f64],
        ta: &[f64],
        e: usize,
        l: [f64; 3],
    ) -> Result<PointStress, Inversion> {
        let pb = &self.problem;
        let gu = pb.displacement_gradient(x, e);
        let f = Matrix2::identity() + gu;
        let j = 1.0 + jacobian_minus_one(&gu);
        let xp = pb.position(e, l);
        if !(j > 0.0) {
            return Err(Inversion {
                element: e,
                position: [xp.x, xp.y],
                j,
            });
        }
        let pk1 = pb.stress_at(x, e, xp);
        let tri = pb.mesh.triangles[e];
        let t: f64 = (0..3).map(|b| l[b] * ta[tri[b]]).sum();
        Ok(PointStress {
            f,
            j,
            p: x[pb.pressure_offset() + e],
            ta: t,
            cauchy: pk1 * f.transpose() / j,
            pk2: cofactor(&f).transpose() * pk1 / j,
        })
    }
}
