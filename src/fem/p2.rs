//! The P2 (quadratic Lagrange) triangle and its global node numbering on a P1 mesh.
//!
//! Local nodes: vertices 0, 1, 2, then edge midpoints 3 = (0,1), 4 = (1,2), 5 = (2,0). With
//! barycentric coordinates λ_i the basis is
//!
//! $$ N_i = λ_i (2λ_i − 1)\ (i < 3), \quad N_3 = 4λ_0λ_1,\ N_4 = 4λ_1λ_2,\ N_5 = 4λ_2λ_0, $$
//!
//! and, since ∇λ_i is constant on a straight-sided triangle, ∇N_i = (4λ_i − 1)∇λ_i and
//! ∇N_3 = 4(λ_0∇λ_1 + λ_1∇λ_0) (cyclically). [`P2Space`] numbers the mesh vertices first (so a
//! P2 node index below `n_vertices` is the P1 node of the same index) and the edge midpoints
//! after them.

use super::p1::P1Triangle;
use crate::mesh::Mesh;
use nalgebra::Vector2;
use std::collections::HashMap;

/// Local vertex pairs of the edge nodes 3, 4, 5.
pub const EDGE_VERTICES: [[usize; 2]; 3] = [[0, 1], [1, 2], [2, 0]];

/// P2 basis values at barycentric point `l`.
pub fn p2_values(l: [f64; 3]) -> [f64; 6] {
    [
        l[0] * (2.0 * l[0] - 1.0),
        l[1] * (2.0 * l[1] - 1.0),
        l[2] * (2.0 * l[2] - 1.0),
        4.0 * l[0] * l[1],
        4.0 * l[1] * l[2],
        4.0 * l[2] * l[0],
    ]
}

/// Reference-configuration gradients of the P2 basis at barycentric point `l` on triangle `tri`.
pub fn p2_gradients(tri: &P1Triangle, l: [f64; 3]) -> [Vector2<f64>; 6] {
    let g = &tri.gradients;
    [
        g[0] * (4.0 * l[0] - 1.0),
        g[1] * (4.0 * l[1] - 1.0),
        g[2] * (4.0 * l[2] - 1.0),
        (g[1] * l[0] + g[0] * l[1]) * 4.0,
        (g[2] * l[1] + g[1] * l[2]) * 4.0,
        (g[0] * l[2] + g[2] * l[0]) * 4.0,
    ]
}

/// Global P2 node numbering of a mesh: vertices, then one node per edge.
#[derive(Debug, Clone)]
pub struct P2Space {
    /// Number of mesh vertices (= P1 nodes; P2 nodes `0..n_vertices` are those vertices).
    pub n_vertices: usize,
    /// Reference positions of all P2 nodes.
    pub points: Vec<[f64; 2]>,
    /// The six P2 nodes of every triangle (local order of [`EDGE_VERTICES`]).
    pub elements: Vec<[usize; 6]>,
    /// Boundary edges as (vertex a, vertex b, midpoint node, tag), from the mesh's boundary.
    pub boundary: Vec<([usize; 3], i32)>,
}

impl P2Space {
    /// Numbers the edges of `mesh` (in order of first appearance over the triangles).
    pub fn new(mesh: &Mesh) -> Self {
        let n_vertices = mesh.n_nodes();
        let mut points = mesh.points.clone();
        let mut edge_node: HashMap<(usize, usize), usize> =
            HashMap::with_capacity(3 * mesh.n_triangles() / 2 + mesh.boundary.len());
        let mut elements = Vec::with_capacity(mesh.n_triangles());
        for t in &mesh.triangles {
            let mut e = [t[0], t[1], t[2], 0, 0, 0];
            for (k, [a, b]) in EDGE_VERTICES.iter().enumerate() {
                let (va, vb) = (t[*a], t[*b]);
                let key = (va.min(vb), va.max(vb));
                let next = points.len();
                let node = *edge_node.entry(key).or_insert(next);
                if node == next {
                    let (pa, pb) = (mesh.points[va], mesh.points[vb]);
                    points.push([0.5 * (pa[0] + pb[0]), 0.5 * (pa[1] + pb[1])]);
                }
                e[3 + k] = node;
            }
            elements.push(e);
        }
        let boundary = mesh
            .boundary
            .iter()
            .filter_map(|(e, tag)| {
                let key = (e[0].min(e[1]), e[0].max(e[1]));
                edge_node.get(&key).map(|&m| ([e[0], e[1], m], *tag))
            })
            .collect();
        Self {
            n_vertices,
            points,
            elements,
            boundary,
        }
    }

    /// Number of P2 nodes.
    pub fn n_nodes(&self) -> usize {
        self.points.len()
    }

    /// A P1 field (one value per vertex) at every P2 node: the vertex values, then the mean
    /// of its edge's two vertices at every midpoint (exact for a P1 field).
    pub fn interpolate_p1(&self, vertex_values: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.n_nodes()];
        out[..self.n_vertices].copy_from_slice(&vertex_values[..self.n_vertices]);
        for e in &self.elements {
            for (k, [a, b]) in EDGE_VERTICES.iter().enumerate() {
                out[e[3 + k]] = 0.5 * (vertex_values[e[*a]] + vertex_values[e[*b]]);
            }
        }
        out
    }

    /// P2 nodes on boundary edges tagged `tag`, sorted and unique.
    pub fn boundary_nodes(&self, tag: i32) -> Vec<usize> {
        let mut nodes: Vec<usize> = self
            .boundary
            .iter()
            .filter(|(_, t)| *t == tag)
            .flat_map(|(e, _)| *e)
            .collect();
        nodes.sort_unstable();
        nodes.dedup();
        nodes
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fem::quadrature::QuadratureRule;
    use crate::mesh::{structured_rectangle, unstructured_rectangle};

    /// Partition of unity, Kronecker property at the nodes, and exact reproduction of a
    /// quadratic (P2 interpolation of x² − 3xy + y is exact, gradients included, to rounding).
    #[test]
    fn basis_is_nodal_and_reproduces_quadratics() {
        let nodes_l = [
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.5, 0.5, 0.0],
            [0.0, 0.5, 0.5],
            [0.5, 0.0, 0.5],
        ];
        for (i, l) in nodes_l.iter().enumerate() {
            let v = p2_values(*l);
            for (j, vj) in v.iter().enumerate() {
                assert!((vj - f64::from(u8::from(i == j))).abs() < 1e-15);
            }
        }
        let p = [[0.3, 0.1], [1.7, 0.4], [0.6, 1.9]];
        let tri = P1Triangle::new(&p);
        let x = |l: [f64; 3]| {
            [
                l[0] * p[0][0] + l[1] * p[1][0] + l[2] * p[2][0],
                l[0] * p[0][1] + l[1] * p[1][1] + l[2] * p[2][1],
            ]
        };
        let f = |q: [f64; 2]| q[0] * q[0] - 3.0 * q[0] * q[1] + q[1];
        let grad = |q: [f64; 2]| [2.0 * q[0] - 3.0 * q[1], -3.0 * q[0] + 1.0];
        let nodal: Vec<f64> = nodes_l.iter().map(|l| f(x(*l))).collect();
        for l in QuadratureRule::triangle(4).points {
            let v = p2_values(l);
            let g = p2_gradients(&tri, l);
            let (mut s, mut val, mut gx, mut gy) = (0.0, 0.0, 0.0, 0.0);
            for k in 0..6 {
                s += v[k];
                val += v[k] * nodal[k];
                gx += g[k].x * nodal[k];
                gy += g[k].y * nodal[k];
            }
            let q = x(l);
            assert!((s - 1.0).abs() < 1e-14);
            assert!((val - f(q)).abs() < 1e-12);
            assert!((gx - grad(q)[0]).abs() < 1e-12 && (gy - grad(q)[1]).abs() < 1e-12);
        }
    }

    /// Euler's formula for a triangulated disc: edges = vertices + triangles − 1, so the P2
    /// node count is V + E; shared edges get one node; boundary midpoints lie on their side.
    #[test]
    fn numbering_counts_and_boundary() {
        for mesh in [
            structured_rectangle(2.0, 1.0, 4, 3).unwrap(),
            unstructured_rectangle(3.0, 2.0, 0.4).unwrap(),
        ] {
            let s = P2Space::new(&mesh);
            let edges = mesh.n_nodes() + mesh.n_triangles() - 1;
            assert_eq!(s.n_nodes(), mesh.n_nodes() + edges);
            assert_eq!(s.boundary.len(), mesh.boundary.len());
            let (_, hi) = mesh.bounding_box();
            for n in s.boundary_nodes(crate::mesh::side::RIGHT) {
                assert!((s.points[n][0] - hi[0]).abs() < 1e-12);
            }
        }
    }
}
