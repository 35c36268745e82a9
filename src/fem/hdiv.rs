//! H(div)-conforming elements on triangles: lowest-order Raviart–Thomas (RT0) and
//! Brezzi–Douglas–Marini of degree one (BDM1), with globally oriented edge degrees of freedom.
//!
//! Owns the discrete spaces of the mixed-primal mechanics (Ruiz-Baier, J. Comput.
//! Phys. 299 (2015)): stresses row-wise in RT0, displacements in BDM1. Both are built on
//! [`EdgeSpace`], the global numbering of mesh edges with a global unit normal per edge,
//!
//! $$ \mathbf n_e = \frac{(t_y, -t_x)}{|\mathbf t|}, \qquad \mathbf t = X_b - X_a, \quad a < b, $$
//!
//! (the tangent from the lower to the higher vertex index turned clockwise). Degrees of freedom
//! are moments of the normal component against that normal, so a global coefficient vector
//! defines a field whose normal component is single-valued across every edge (H(div)
//! conformity), whichever triangle evaluates it.
//!
//! * **RT0** (P0ⁿ + x P0, 3 dofs): the flux `∫_e φ·n_e ds`. Basis on triangle T with vertices
//!   p₀, p₁, p₂ and local edge k opposite pₖ:
//!   $$ \boldsymbol\varphi_k(\mathbf x) = s_k \frac{\mathbf x - \mathbf p_k}{2|T|}, \qquad
//!   \nabla\cdot\boldsymbol\varphi_k = \frac{s_k}{|T|}, $$
//!   with s_k = ±1 the agreement of the local outward normal with n_e. This is the
//!   contravariant Piola map of the reference basis written in physical coordinates: on edge k,
//!   (x − p_k)·n_out is the height 2|T|/|e_k|, so the flux is s_k; on the other two edges x − p_k
//!   is tangent, so the flux vanishes.
//! * **BDM1** (P1ⁿ, 6 dofs): the moments `∫_e (φ·n_e) λ_a ds`, `∫_e (φ·n_e) λ_b ds` against the
//!   barycentric coordinates of the edge's endpoints a < b. A P1 vector field is Σᵥ λᵥ cᵥ with
//!   vertex vectors cᵥ; on edge (a, b) its moments are |e| (cₐ·n/3 + c_b·n/6) and
//!   |e| (cₐ·n/6 + c_b·n/3) (∫_e λₐ² = |e|/3, ∫_e λₐλ_b = |e|/6), a linear map L from the 6
//!   vertex components to the 6 dofs; the basis is the columns of L⁻¹ (the Piola-mapped
//!   reference basis in physical form, dual to the dofs by construction).
//!
//! [`interpolate_rt0`] and [`interpolate_bdm1`] are the canonical interpolants (edge moments by
//! 4-point Gauss–Legendre quadrature, exact for polynomials of degree 7 along an edge).

use crate::mesh::Mesh;
use nalgebra::{Matrix2, Matrix6, Vector2, Vector6};
use std::collections::HashMap;

/// Global edges of a triangle mesh with orientation data.
#[derive(Debug, Clone)]
pub struct EdgeSpace {
    /// Edges as (a, b) with a < b.
    pub edges: Vec<[usize; 2]>,
    /// For every triangle, the global edge of local edge k (opposite local vertex k).
    pub element_edges: Vec<[usize; 3]>,
    /// For every triangle and local edge, +1 when the outward normal equals the global normal
    /// n_e, −1 otherwise.
    pub element_signs: Vec<[f64; 3]>,
    /// Triangles adjacent to each edge (the second is `usize::MAX` on the boundary).
    pub edge_triangles: Vec<[usize; 2]>,
}

impl EdgeSpace {
    /// Numbers the edges of `mesh` in order of first appearance over the triangles.
    pub fn new(mesh: &Mesh) -> Self {
        let mut index: HashMap<(usize, usize), usize> =
            HashMap::with_capacity(3 * mesh.n_triangles() / 2 + mesh.boundary.len());
        let mut edges = Vec::new();
        let mut edge_triangles: Vec<[usize; 2]> = Vec::new();
        let mut element_edges = Vec::with_capacity(mesh.n_triangles());
        let mut element_signs = Vec::with_capacity(mesh.n_triangles());
        for (t, tri) in mesh.triangles.iter().enumerate() {
            let mut ee = [0; 3];
            let mut ss = [0.0; 3];
            for k in 0..3 {
                // Local edge k runs counter-clockwise from vertex k+1 to vertex k+2; its outward
                // normal is that tangent turned clockwise, the global one is (a → b) turned
                // clockwise: they agree when the local direction is a → b.
                let (i, j) = (tri[(k + 1) % 3], tri[(k + 2) % 3]);
                let key = (i.min(j), i.max(j));
                let next = edges.len();
                let e = *index.entry(key).or_insert(next);
                if e == next {
                    edges.push([key.0, key.1]);
                    edge_triangles.push([t, usize::MAX]);
                } else {
                    edge_triangles[e][1] = t;
                }
                ee[k] = e;
                ss[k] = if i < j { 1.0 } else { -1.0 };
            }
            element_edges.push(ee);
            element_signs.push(ss);
        }
        Self {
            edges,
            element_edges,
            element_signs,
            edge_triangles,
        }
    }

    /// Number of edges.
    pub fn n_edges(&self) -> usize {
        self.edges.len()
    }

    /// Global unit normal n_e and length of edge `e`.
    pub fn normal(&self, mesh: &Mesh, e: usize) -> (Vector2<f64>, f64) {
        let [a, b] = self.edges[e];
        let (pa, pb) = (mesh.points[a], mesh.points[b]);
        let t = Vector2::new(pb[0] - pa[0], pb[1] - pa[1]);
        let len = t.norm();
        (Vector2::new(t.y, -t.x) / len, len)
    }
}

/// 4-point Gauss–Legendre rule on [0, 1]: (s, weight), Σ weights = 1.
pub const EDGE_GAUSS: [(f64, f64); 4] = [
    (0.069_431_844_202_973_71, 0.173_927_422_568_726_93),
    (0.330_009_478_207_571_87, 0.326_072_577_431_273_07),
    (0.669_990_521_792_428_1, 0.326_072_577_431_273_07),
    (0.930_568_155_797_026_3, 0.173_927_422_568_726_93),
];

fn vertices(mesh: &Mesh, t: usize) -> [Vector2<f64>; 3] {
    let tri = mesh.triangles[t];
    tri.map(|v| Vector2::new(mesh.points[v][0], mesh.points[v][1]))
}

fn area(p: &[Vector2<f64>; 3]) -> f64 {
    let (u, v) = (p[1] - p[0], p[2] - p[0]);
    0.5 * (u.x * v.y - u.y * v.x)
}

/// RT0 on one triangle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rt0Element {
    /// Vertices p₀, p₁, p₂.
    pub vertices: [Vector2<f64>; 3],
    /// |T|.
    pub area: f64,
    /// Orientation signs s_k.
    pub signs: [f64; 3],
}

impl Rt0Element {
    /// The element of triangle `t`.
    pub fn new(mesh: &Mesh, space: &EdgeSpace, t: usize) -> Self {
        let vertices = vertices(mesh, t);
        Self {
            area: area(&vertices),
            vertices,
            signs: space.element_signs[t],
        }
    }

    /// φ_k(x).
    pub fn value(&self, k: usize, x: Vector2<f64>) -> Vector2<f64> {
        (x - self.vertices[k]) * (self.signs[k] / (2.0 * self.area))
    }

    /// ∇·φ_k (constant).
    pub fn divergence(&self, k: usize) -> f64 {
        self.signs[k] / self.area
    }
}

/// BDM1 on one triangle: basis function m = 2k + j is dual to the moment of local edge k against
/// its j-th global endpoint (j = 0: the lower vertex index a, j = 1: b).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bdm1Element {
    /// Vertices p₀, p₁, p₂.
    pub vertices: [Vector2<f64>; 3],
    /// |T|.
    pub area: f64,
    /// Basis function m as vertex vectors: φ_m = Σᵥ λᵥ `coefficients[m][v]`.
    pub coefficients: [[Vector2<f64>; 3]; 6],
    /// ∇λᵥ.
    pub gradients: [Vector2<f64>; 3],
}

impl Bdm1Element {
    /// The element of triangle `t`.
    ///
    /// # Panics
    /// If the triangle is degenerate (the mesh checks exclude it).
    pub fn new(mesh: &Mesh, space: &EdgeSpace, t: usize) -> Self {
        let p = vertices(mesh, t);
        let a = area(&p);
        let tri = mesh.triangles[t];
        // L: 6 vertex components (c₀x, c₀y, c₁x, c₁y, c₂x, c₂y) → 6 dofs.
        let mut l = Matrix6::zeros();
        for k in 0..3 {
            let e = space.element_edges[t][k];
            let (n, len) = space.normal(mesh, e);
            let [ga, gb] = space.edges[e];
            let local = |g: usize| tri.iter().position(|&v| v == g).expect("edge vertex");
            let (va, vb) = (local(ga), local(gb));
            for (j, (wa, wb)) in [(1.0 / 3.0, 1.0 / 6.0), (1.0 / 6.0, 1.0 / 3.0)]
                .into_iter()
                .enumerate()
            {
                let row = 2 * k + j;
                for d in 0..2 {
                    l[(row, 2 * va + d)] += len * wa * n[d];
                    l[(row, 2 * vb + d)] += len * wb * n[d];
                }
            }
        }
        let inv = l
            .try_inverse()
            .expect("BDM1 dof matrix of a non-degenerate triangle");
        let mut coefficients = [[Vector2::zeros(); 3]; 6];
        for (m, c) in coefficients.iter_mut().enumerate() {
            let col: Vector6<f64> = inv.column(m).into();
            for v in 0..3 {
                c[v] = Vector2::new(col[2 * v], col[2 * v + 1]);
            }
        }
        let gradients = std::array::from_fn(|i| {
            let (j, k) = ((i + 1) % 3, (i + 2) % 3);
            Vector2::new(p[j].y - p[k].y, p[k].x - p[j].x) / (2.0 * a)
        });
        Self {
            vertices: p,
            area: a,
            coefficients,
            gradients,
        }
    }

    /// Barycentric coordinates of x.
    pub fn barycentric(&self, x: Vector2<f64>) -> [f64; 3] {
        let l1 = self.gradients[1].dot(&(x - self.vertices[0]));
        let l2 = self.gradients[2].dot(&(x - self.vertices[0]));
        [1.0 - l1 - l2, l1, l2]
    }

    /// φ_m at barycentric coordinates `l`.
    pub fn value(&self, m: usize, l: [f64; 3]) -> Vector2<f64> {
        let c = &self.coefficients[m];
        c[0] * l[0] + c[1] * l[1] + c[2] * l[2]
    }

    /// ∇·φ_m = Σᵥ cᵥ·∇λᵥ (constant).
    pub fn divergence(&self, m: usize) -> f64 {
        let c = &self.coefficients[m];
        (0..3).map(|v| c[v].dot(&self.gradients[v])).sum()
    }

    /// ∇φ_m = Σᵥ cᵥ ⊗ ∇λᵥ (constant; entry (i, j) = ∂φᵢ/∂xⱼ): the displacement gradient of
    /// a BDM1 displacement, F = I + ∇u, and the volume term of an interior-penalty form.
    pub fn gradient(&self, m: usize) -> Matrix2<f64> {
        let c = &self.coefficients[m];
        (0..3).map(|v| c[v] * self.gradients[v].transpose()).sum()
    }
}

/// Tangential jump ⟦u·t_e⟧ = (u|T₁ − u|T₂)·t_e of the BDM1 field `u` at parameter s ∈ [0, 1]
/// of interior edge `e` (t_e = n_e turned +90°, T₁, T₂ as in [`EdgeSpace::edge_triangles`]);
/// `None` on a boundary edge. The normal component has no jump (H(div)); the tangential one is
/// what an interior-penalty stabilisation of the BDM1 displacement penalises.
pub fn bdm1_tangential_jump(
    mesh: &Mesh,
    space: &EdgeSpace,
    u: &[f64],
    e: usize,
    s: f64,
) -> Option<f64> {
    let [t1, t2] = space.edge_triangles[e];
    if t2 == usize::MAX {
        return None;
    }
    let (n, _) = space.normal(mesh, e);
    let tangent = Vector2::new(-n.y, n.x);
    let x = edge_point(mesh, space, e, s);
    Some((bdm1_value(mesh, space, u, t1, x) - bdm1_value(mesh, space, u, t2, x)).dot(&tangent))
}

/// A 2×2 tensor field whose rows are RT0 fields (the paper's row-wise Raviart–Thomas stress):
/// global dofs `rows[i][e]` = flux of row i across edge e, ∫_e (τᵢ·n_e) ds. Each row is normal-
/// continuous, so τ n is continuous across edges (traction continuity) and the row-wise
/// divergence ∇·τ (the equilibrium operator) is piecewise constant.
pub fn rowwise_rt0_value(
    mesh: &Mesh,
    space: &EdgeSpace,
    rows: [&[f64]; 2],
    t: usize,
    x: Vector2<f64>,
) -> Matrix2<f64> {
    let r0 = rt0_value(mesh, space, rows[0], t, x);
    let r1 = rt0_value(mesh, space, rows[1], t, x);
    Matrix2::new(r0.x, r0.y, r1.x, r1.y)
}

/// Row-wise divergence (∇·τ₀, ∇·τ₁) on triangle `t` (constant).
pub fn rowwise_rt0_divergence(
    space: &EdgeSpace,
    mesh: &Mesh,
    rows: [&[f64]; 2],
    t: usize,
) -> Vector2<f64> {
    let el = Rt0Element::new(mesh, space, t);
    let div = |u: &[f64]| -> f64 {
        (0..3)
            .map(|k| el.divergence(k) * u[space.element_edges[t][k]])
            .sum()
    };
    Vector2::new(div(rows[0]), div(rows[1]))
}

/// Position on edge `e` at parameter s ∈ [0, 1] from a to b.
fn edge_point(mesh: &Mesh, space: &EdgeSpace, e: usize, s: f64) -> Vector2<f64> {
    let [a, b] = space.edges[e];
    let (pa, pb) = (mesh.points[a], mesh.points[b]);
    Vector2::new(pa[0] + s * (pb[0] - pa[0]), pa[1] + s * (pb[1] - pa[1]))
}

/// RT0 interpolant of `f`: one flux ∫_e f·n_e ds per edge.
pub fn interpolate_rt0(
    mesh: &Mesh,
    space: &EdgeSpace,
    f: impl Fn(Vector2<f64>) -> Vector2<f64>,
) -> Vec<f64> {
    (0..space.n_edges())
        .map(|e| {
            let (n, len) = space.normal(mesh, e);
            EDGE_GAUSS
                .iter()
                .map(|&(s, w)| w * f(edge_point(mesh, space, e, s)).dot(&n))
                .sum::<f64>()
                * len
        })
        .collect()
}

/// BDM1 interpolant of `f`: per edge e = (a, b) the moments ∫_e (f·n_e) λₐ and ∫_e (f·n_e) λ_b,
/// at indices 2e and 2e + 1.
pub fn interpolate_bdm1(
    mesh: &Mesh,
    space: &EdgeSpace,
    f: impl Fn(Vector2<f64>) -> Vector2<f64>,
) -> Vec<f64> {
    let mut out = vec![0.0; 2 * space.n_edges()];
    for e in 0..space.n_edges() {
        let (n, len) = space.normal(mesh, e);
        for &(s, w) in &EDGE_GAUSS {
            let fn_ = f(edge_point(mesh, space, e, s)).dot(&n) * w * len;
            out[2 * e] += fn_ * (1.0 - s);
            out[2 * e + 1] += fn_ * s;
        }
    }
    out
}

/// Value at x (inside triangle `t`) of the RT0 field with global dofs `u`.
pub fn rt0_value(
    mesh: &Mesh,
    space: &EdgeSpace,
    u: &[f64],
    t: usize,
    x: Vector2<f64>,
) -> Vector2<f64> {
    let el = Rt0Element::new(mesh, space, t);
    (0..3)
        .map(|k| el.value(k, x) * u[space.element_edges[t][k]])
        .sum()
}

/// Value at x (inside triangle `t`) of the BDM1 field with global dofs `u`.
pub fn bdm1_value(
    mesh: &Mesh,
    space: &EdgeSpace,
    u: &[f64],
    t: usize,
    x: Vector2<f64>,
) -> Vector2<f64> {
    let el = Bdm1Element::new(mesh, space, t);
    let l = el.barycentric(x);
    (0..6)
        .map(|m| el.value(m, l) * u[2 * space.element_edges[t][m / 2] + m % 2])
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fem::QuadratureRule;
    use crate::mesh::{structured_rectangle, unstructured_rectangle};

    fn meshes() -> Vec<Mesh> {
        vec![
            unstructured_rectangle(1.3, 1.1, 0.2).unwrap(),
            structured_rectangle(1.0, 1.0, 5, 4).unwrap(),
        ]
    }

    fn noise(n: usize) -> Vec<f64> {
        let mut s = 0x2545_f491_4f6c_dd1du64;
        (0..n)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect()
    }

    fn interior_point(mesh: &Mesh, t: usize, l: [f64; 3]) -> Vector2<f64> {
        let p = vertices(mesh, t);
        p[0] * l[0] + p[1] * l[1] + p[2] * l[2]
    }

    /// Goal: a random global coefficient vector has a single-valued normal component across
    /// every interior edge (H(div) conformity through the global orientation), for RT0 and BDM1,
    /// on unstructured and structured meshes; the tangential component is generally not
    /// continuous (the check is not vacuous). Tolerance 1e-12 (round-off of O(1) values).
    #[test]
    fn normal_components_are_continuous_across_edges() {
        for mesh in meshes() {
            let sp = EdgeSpace::new(&mesh);
            let (u0, u1) = (noise(sp.n_edges()), noise(2 * sp.n_edges()));
            let mut jump_t: f64 = 0.0;
            let mut interior = 0;
            for e in 0..sp.n_edges() {
                let [t1, t2] = sp.edge_triangles[e];
                if t2 == usize::MAX {
                    continue;
                }
                interior += 1;
                let (n, _) = sp.normal(&mesh, e);
                let tang = Vector2::new(-n.y, n.x);
                for s in [0.1, 0.5, 0.8] {
                    let x = edge_point(&mesh, &sp, e, s);
                    for (a, b) in [
                        (
                            rt0_value(&mesh, &sp, &u0, t1, x),
                            rt0_value(&mesh, &sp, &u0, t2, x),
                        ),
                        (
                            bdm1_value(&mesh, &sp, &u1, t1, x),
                            bdm1_value(&mesh, &sp, &u1, t2, x),
                        ),
                    ] {
                        assert!((a - b).dot(&n).abs() < 1e-12, "normal jump on edge {e}");
                        jump_t = jump_t.max((a - b).dot(&tang).abs());
                    }
                }
            }
            assert!(interior > 10 && jump_t > 1e-3, "tangential jumps {jump_t}");
        }
    }

    /// Goal: fields of each space are reproduced exactly by its interpolant: RT0 reproduces
    /// a + b x with a constant vector a and scalar b (its space; a row-wise RT0 tensor is this
    /// per row), BDM1 reproduces every linear vector field; and the BDM1 basis is dual to its
    /// dofs. Tolerance 1e-12.
    #[test]
    fn interpolants_reproduce_their_spaces_and_bases_are_dual() {
        for mesh in meshes() {
            let sp = EdgeSpace::new(&mesh);
            let rt = |x: Vector2<f64>| Vector2::new(0.3, -1.2) + x * 0.7;
            let lin = |x: Vector2<f64>| {
                Vector2::new(0.3 + 1.1 * x.x - 0.4 * x.y, -0.2 + 0.5 * x.x + 2.0 * x.y)
            };
            let (u_rt, u_bdm) = (
                interpolate_rt0(&mesh, &sp, rt),
                interpolate_bdm1(&mesh, &sp, lin),
            );
            for t in 0..mesh.n_triangles() {
                for l in [[0.2, 0.3, 0.5], [0.6, 0.2, 0.2], [1.0 / 3.0; 3]] {
                    let x = interior_point(&mesh, t, l);
                    assert!((rt0_value(&mesh, &sp, &u_rt, t, x) - rt(x)).norm() < 1e-12);
                    assert!((bdm1_value(&mesh, &sp, &u_bdm, t, x) - lin(x)).norm() < 1e-12);
                }
                // Duality: the local moments of each basis function are the unit vectors.
                let el = Bdm1Element::new(&mesh, &sp, t);
                let tri = mesh.triangles[t];
                for m in 0..6 {
                    for k in 0..3 {
                        let e = sp.element_edges[t][k];
                        let (n, len) = sp.normal(&mesh, e);
                        let [ga, gb] = sp.edges[e];
                        let mut mom = [0.0; 2];
                        for &(s, w) in &EDGE_GAUSS {
                            let mut l = [0.0; 3];
                            l[tri.iter().position(|&v| v == ga).unwrap()] = 1.0 - s;
                            l[tri.iter().position(|&v| v == gb).unwrap()] = s;
                            let fnv = el.value(m, l).dot(&n) * w * len;
                            mom[0] += fnv * (1.0 - s);
                            mom[1] += fnv * s;
                        }
                        for (j, mj) in mom.iter().enumerate() {
                            let want = if 2 * k + j == m { 1.0 } else { 0.0 };
                            assert!(
                                (mj - want).abs() < 1e-12,
                                "moment {k},{j} of basis {m}: {mj}"
                            );
                        }
                    }
                }
            }
        }
    }

    /// Goal: building blocks of the mixed mechanics: the BDM1 gradient of an interpolated
    /// linear field is its exact gradient; a row-wise RT0 tensor reproduces rows a_i + b_i x
    /// exactly, its traction τ n is continuous across interior edges, and its row-wise
    /// divergence is that of the field (2 b_i). Tolerance 1e-12.
    #[test]
    fn bdm1_gradient_and_rowwise_rt0_tensor() {
        for mesh in meshes() {
            let sp = EdgeSpace::new(&mesh);
            let g = Matrix2::new(1.1, -0.4, 0.5, 2.0);
            let lin = |x: Vector2<f64>| Vector2::new(0.3, -0.2) + g * x;
            let u = interpolate_bdm1(&mesh, &sp, lin);
            let (a, b) = (
                [Vector2::new(0.7, -1.0), Vector2::new(0.2, 0.4)],
                [1.5, -0.3],
            );
            let rows: Vec<Vec<f64>> = (0..2)
                .map(|i| interpolate_rt0(&mesh, &sp, |x| a[i] + x * b[i]))
                .collect();
            let rows = [rows[0].as_slice(), rows[1].as_slice()];
            for t in 0..mesh.n_triangles() {
                let el = Bdm1Element::new(&mesh, &sp, t);
                let grad: Matrix2<f64> = (0..6)
                    .map(|m| el.gradient(m) * u[2 * sp.element_edges[t][m / 2] + m % 2])
                    .sum();
                assert!((grad - g).norm() < 1e-12, "BDM1 gradient on {t}: {grad}");
                let x = interior_point(&mesh, t, [0.2, 0.5, 0.3]);
                let tau = rowwise_rt0_value(&mesh, &sp, rows, t, x);
                let want = Matrix2::new(
                    a[0].x + b[0] * x.x,
                    a[0].y + b[0] * x.y,
                    a[1].x + b[1] * x.x,
                    a[1].y + b[1] * x.y,
                );
                assert!((tau - want).norm() < 1e-12);
                let div = rowwise_rt0_divergence(&sp, &mesh, rows, t);
                assert!((div - Vector2::new(2.0 * b[0], 2.0 * b[1])).norm() < 1e-12);
            }
            // Tangential jumps: none for the interpolant of a continuous (linear) field, O(1)
            // for a random BDM1 field.
            let random = noise(2 * sp.n_edges());
            let (mut smooth, mut rough) = (0.0f64, 0.0f64);
            for e in 0..sp.n_edges() {
                if let Some(j) = bdm1_tangential_jump(&mesh, &sp, &u, e, 0.3) {
                    smooth = smooth.max(j.abs());
                    rough = rough.max(
                        bdm1_tangential_jump(&mesh, &sp, &random, e, 0.3)
                            .unwrap()
                            .abs(),
                    );
                }
            }
            assert!(
                smooth < 1e-12 && rough > 1e-3,
                "tangential jumps {smooth}, {rough}"
            );
            // Traction continuity of a random row-wise field.
            let r0 = noise(sp.n_edges());
            let r1: Vec<f64> = noise(2 * sp.n_edges())[sp.n_edges()..].to_vec();
            for e in 0..sp.n_edges() {
                let [t1, t2] = sp.edge_triangles[e];
                if t2 == usize::MAX {
                    continue;
                }
                let (n, _) = sp.normal(&mesh, e);
                let x = edge_point(&mesh, &sp, e, 0.37);
                let (s1, s2) = (
                    rowwise_rt0_value(&mesh, &sp, [&r0, &r1], t1, x),
                    rowwise_rt0_value(&mesh, &sp, [&r0, &r1], t2, x),
                );
                assert!(((s1 - s2) * n).norm() < 1e-12, "traction jump on edge {e}");
            }
        }
    }

    /// Goal: the divergence theorem per element for every basis function, ∫_T ∇·φ = Σ_edges
    /// ∫_e φ·n_out, and the commuting property ∫_T ∇·(Π f) = ∫_T ∇·f for a non-polynomial f
    /// (Π = RT0 or BDM1 interpolant; ∇·Π f is the L2 projection of ∇·f on P0). Tolerance 1e-12
    /// relative (the edge rule integrates the basis exactly; f's flux is integrated by the same
    /// rule on both sides).
    #[test]
    fn divergence_theorem_and_commuting_projection() {
        let mesh = unstructured_rectangle(1.0, 1.0, 0.15).unwrap();
        let sp = EdgeSpace::new(&mesh);
        let f = |x: Vector2<f64>| Vector2::new((2.0 * x.x).sin() * x.y.exp(), x.x * x.y * x.y);
        let (u_rt, u_bdm) = (
            interpolate_rt0(&mesh, &sp, f),
            interpolate_bdm1(&mesh, &sp, f),
        );
        for t in 0..mesh.n_triangles() {
            let rt = Rt0Element::new(&mesh, &sp, t);
            let bdm = Bdm1Element::new(&mesh, &sp, t);
            let p = vertices(&mesh, t);
            let mut flux_f = 0.0;
            let mut flux_rt = [0.0; 3];
            let mut flux_bdm = [0.0; 6];
            for k in 0..3 {
                let (i, j) = ((k + 1) % 3, (k + 2) % 3);
                let tv = p[j] - p[i];
                let len = tv.norm();
                let n_out = Vector2::new(tv.y, -tv.x) / len;
                for &(s, w) in &EDGE_GAUSS {
                    let x = p[i] + tv * s;
                    flux_f += w * len * f(x).dot(&n_out);
                    for (kk, fl) in flux_rt.iter_mut().enumerate() {
                        *fl += w * len * rt.value(kk, x).dot(&n_out);
                    }
                    let mut l = [0.0; 3];
                    l[i] = 1.0 - s;
                    l[j] = s;
                    for (m, fl) in flux_bdm.iter_mut().enumerate() {
                        *fl += w * len * bdm.value(m, l).dot(&n_out);
                    }
                }
            }
            for k in 0..3 {
                assert!((rt.divergence(k) * rt.area - flux_rt[k]).abs() < 1e-12);
            }
            for m in 0..6 {
                assert!((bdm.divergence(m) * bdm.area - flux_bdm[m]).abs() < 1e-10);
            }
            let div_rt: f64 = (0..3)
                .map(|k| rt.divergence(k) * u_rt[sp.element_edges[t][k]])
                .sum();
            let div_bdm: f64 = (0..6)
                .map(|m| bdm.divergence(m) * u_bdm[2 * sp.element_edges[t][m / 2] + m % 2])
                .sum();
            let scale = flux_f.abs().max(1e-3 * rt.area);
            assert!(
                (div_rt * rt.area - flux_f).abs() < 1e-12 * scale.max(1.0),
                "RT0 on {t}"
            );
            assert!(
                (div_bdm * rt.area - flux_f).abs() < 1e-10 * scale.max(1.0),
                "BDM1 on {t}"
            );
        }
    }

    /// Goal: the interpolation error in L2 converges at the known rates, RT0 O(h) and BDM1
    /// O(h²), for a smooth field on unstructured meshes h = 0.2 … 0.025. Tolerances: fitted
    /// rates ≥ 0.9 and ≥ 1.85 (theory 1 and 2; unstructured meshes scatter the constant).
    #[test]
    fn interpolation_errors_converge_at_the_known_rates() {
        let f = |x: Vector2<f64>| {
            Vector2::new((3.0 * x.x).sin() * (2.0 * x.y).cos(), (x.x * x.y).exp())
        };
        let rule = QuadratureRule::triangle(6);
        let hs = [0.2, 0.1, 0.05, 0.025];
        let mut e_rt = Vec::new();
        let mut e_bdm = Vec::new();
        let mut h_max = Vec::new();
        for &h in &hs {
            let mesh = unstructured_rectangle(1.0, 1.0, h).unwrap();
            let sp = EdgeSpace::new(&mesh);
            let (u_rt, u_bdm) = (
                interpolate_rt0(&mesh, &sp, f),
                interpolate_bdm1(&mesh, &sp, f),
            );
            let (mut a, mut b) = (0.0, 0.0);
            for t in 0..mesh.n_triangles() {
                let rt = Rt0Element::new(&mesh, &sp, t);
                let bdm = Bdm1Element::new(&mesh, &sp, t);
                for (l, w) in rule.points.iter().zip(&rule.weights) {
                    let x = interior_point(&mesh, t, *l);
                    let vr: Vector2<f64> = (0..3)
                        .map(|k| rt.value(k, x) * u_rt[sp.element_edges[t][k]])
                        .sum();
                    let vb: Vector2<f64> = (0..6)
                        .map(|m| bdm.value(m, *l) * u_bdm[2 * sp.element_edges[t][m / 2] + m % 2])
                        .sum();
                    a += w * rt.area * (vr - f(x)).norm_squared();
                    b += w * rt.area * (vb - f(x)).norm_squared();
                }
            }
            e_rt.push(a.sqrt());
            e_bdm.push(b.sqrt());
            h_max.push(mesh.quality().h_max);
        }
        let rate = |e: &[f64]| crate::analysis::convergence::loglog_slope(&h_max, e);
        let (r_rt, r_bdm) = (rate(&e_rt), rate(&e_bdm));
        println!("h_max {h_max:?}\nRT0 L2 errors {e_rt:?} rate {r_rt:.3}\nBDM1 L2 errors {e_bdm:?} rate {r_bdm:.3}");
        assert!(r_rt >= 0.9 && r_bdm >= 1.85, "rates {r_rt} {r_bdm}");
    }
}
