//! Whether a mesh is one glued body: its connected pieces and its unglued seams.
//!
//! Two triangles belong to the same piece when a chain of triangles sharing nodes joins them;
//! fields of P1 and P2 spaces couple only within a piece, so a wave stops at a piece's boundary
//! and every piece needs its own mechanics constraints. A *seam* is a pair of boundary nodes,
//! not shared by any triangle, closer than [`SEAM_RELATIVE_DISTANCE`] times the shortest edge at
//! either node: two sides that touch in space but were never merged (Gmsh's `Coherence` glues
//! them). Nodes of one well-formed piece are never that close: two nodes closer than the
//! shortest edge at one of them cannot share an edge.

use super::{boundary_edges, dist, Mesh, MeshError};
use std::collections::HashMap;

/// A seam's two nodes are closer than this fraction of the shortest edge at either node (1 %:
/// a distance no valid triangle of either node can span, far above rounding).
pub const SEAM_RELATIVE_DISTANCE: f64 = 1e-2;

/// One connected piece of a mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct Piece {
    /// Number of triangles.
    pub triangles: usize,
    /// Number of nodes.
    pub nodes: usize,
    /// A node of the piece (the lowest index).
    pub first_node: usize,
    /// Bounding box (min, max).
    pub bounding_box: ([f64; 2], [f64; 2]),
}

/// Two boundary nodes that nearly coincide without being the same node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Seam {
    /// The lower node index.
    pub a: usize,
    /// The other node.
    pub b: usize,
    /// Position of `a`.
    pub at: [f64; 2],
    /// Their distance.
    pub distance: f64,
}

/// The pieces of a mesh and the piece of each node.
#[derive(Debug, Clone, PartialEq)]
pub struct Pieces {
    /// Piece index of every node (pieces numbered by their lowest node).
    pub of_node: Vec<usize>,
    /// The pieces.
    pub pieces: Vec<Piece>,
}

impl Pieces {
    /// Number of pieces.
    pub fn len(&self) -> usize {
        self.pieces.len()
    }

    /// Whether there is no piece (an empty mesh).
    pub fn is_empty(&self) -> bool {
        self.pieces.is_empty()
    }
}

/// Labels the nodes `0..n_nodes` by the connected piece of `cells` (cells sharing a node are
/// joined), pieces numbered in the order of their lowest node; returns the labels and the
/// number of pieces. Nodes in no cell are pieces of their own.
pub fn label_pieces<const K: usize>(n_nodes: usize, cells: &[[usize; K]]) -> (Vec<usize>, usize) {
    let mut parent: Vec<usize> = (0..n_nodes).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for c in cells {
        for k in 1..K {
            let (ra, rb) = (root(&mut parent, c[0]), root(&mut parent, c[k]));
            if ra != rb {
                // The lower index stays the root, so a piece's root is its lowest node.
                parent[ra.max(rb)] = ra.min(rb);
            }
        }
    }
    let mut label = vec![usize::MAX; n_nodes];
    let mut count = 0;
    for i in 0..n_nodes {
        let r = root(&mut parent, i);
        if label[r] == usize::MAX {
            label[r] = count;
            count += 1;
        }
        label[i] = label[r];
    }
    (label, count)
}

impl Mesh {
    /// The connected pieces (triangles joined through shared nodes).
    pub fn pieces(&self) -> Pieces {
        let (of_node, count) = label_pieces(self.n_nodes(), &self.triangles);
        let mut pieces: Vec<Option<Piece>> = vec![None; count];
        for (i, (&k, &p)) in of_node.iter().zip(&self.points).enumerate() {
            let piece = pieces[k].get_or_insert(Piece {
                triangles: 0,
                nodes: 0,
                first_node: i,
                bounding_box: (p, p),
            });
            piece.nodes += 1;
            let (lo, hi) = &mut piece.bounding_box;
            *lo = [lo[0].min(p[0]), lo[1].min(p[1])];
            *hi = [hi[0].max(p[0]), hi[1].max(p[1])];
        }
        let mut pieces: Vec<Piece> = pieces.into_iter().flatten().collect();
        for t in &self.triangles {
            pieces[of_node[t[0]]].triangles += 1;
        }
        Pieces { of_node, pieces }
    }

    /// Pairs of boundary nodes closer than [`SEAM_RELATIVE_DISTANCE`] times the shortest edge
    /// at either node, sorted by node; the search hashes the boundary nodes into cells of the
    /// largest such distance, so each is compared with O(1) others.
    pub fn seams(&self) -> Vec<Seam> {
        let mut shortest = vec![f64::INFINITY; self.n_nodes()];
        for t in &self.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                let l = dist(self.points[a], self.points[b]);
                shortest[a] = shortest[a].min(l);
                shortest[b] = shortest[b].min(l);
            }
        }
        let mut on_boundary: Vec<usize> = boundary_edges(&self.triangles)
            .into_iter()
            .flatten()
            .collect();
        on_boundary.sort_unstable();
        on_boundary.dedup();
        let reach = |i: usize| SEAM_RELATIVE_DISTANCE * shortest[i];
        let cell = on_boundary
            .iter()
            .map(|&i| reach(i))
            .fold(0.0f64, f64::max)
            .max(f64::MIN_POSITIVE);
        let key = |p: [f64; 2]| ((p[0] / cell).floor() as i64, (p[1] / cell).floor() as i64);
        let mut grid: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
        let mut seams = Vec::new();
        for &i in &on_boundary {
            let p = self.points[i];
            let (kx, ky) = key(p);
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for &j in grid.get(&(kx + dx, ky + dy)).into_iter().flatten() {
                        let d = dist(self.points[j], p);
                        if d < reach(i).min(reach(j)) {
                            seams.push(Seam {
                                a: j,
                                b: i,
                                at: self.points[j],
                                distance: d,
                            });
                        }
                    }
                }
            }
            grid.entry((kx, ky)).or_default().push(i);
        }
        seams.sort_by_key(|s| (s.a, s.b));
        seams
    }

    /// One glued body: a single piece without seams.
    ///
    /// # Errors
    /// [`MeshError::Unglued`] with the pieces and the seams.
    pub fn check_glued(&self) -> Result<(), MeshError> {
        let pieces = self.pieces();
        let seams = self.seams();
        if pieces.len() <= 1 && seams.is_empty() {
            return Ok(());
        }
        Err(MeshError::Unglued {
            pieces: pieces.pieces,
            seams,
        })
    }
}

/// How many pieces and seams a message lists.
const LISTED: usize = 5;

/// The text of [`MeshError::Unglued`], naming nodes with `node` (0-based indices, or the
/// file's tags and lines).
pub fn describe_unglued(
    pieces: &[Piece],
    seams: &[Seam],
    node: &dyn Fn(usize) -> String,
) -> String {
    let mut parts = Vec::new();
    if pieces.len() > 1 {
        let listed: Vec<String> = pieces
            .iter()
            .take(LISTED)
            .enumerate()
            .map(|(k, p)| {
                let (lo, hi) = p.bounding_box;
                format!(
                    "piece {}: {} triangles, {} nodes, in [{}, {}]–[{}, {}], {}",
                    k + 1,
                    p.triangles,
                    p.nodes,
                    lo[0],
                    lo[1],
                    hi[0],
                    hi[1],
                    node(p.first_node)
                )
            })
            .collect();
        let more = pieces.len().saturating_sub(LISTED);
        parts.push(format!(
            "the mesh is in {} pieces that share no node ({}{})",
            pieces.len(),
            listed.join("; "),
            if more > 0 {
                format!("; {more} more")
            } else {
                String::new()
            }
        ));
    }
    if !seams.is_empty() {
        let listed: Vec<String> = seams
            .iter()
            .take(LISTED)
            .map(|s| {
                format!(
                    "{} at ({}, {}) and {} at distance {:.3e}",
                    node(s.a),
                    s.at[0],
                    s.at[1],
                    node(s.b),
                    s.distance
                )
            })
            .collect();
        let more = seams.len().saturating_sub(LISTED);
        parts.push(format!(
            "{} pair(s) of boundary nodes nearly coincide (closer than {} % of their shortest edge) without being shared, an unglued seam: {}{}",
            seams.len(),
            SEAM_RELATIVE_DISTANCE * 100.0,
            listed.join("; "),
            if more > 0 { format!("; {more} more") } else { String::new() }
        ));
    }
    parts.join("; and ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::structured_rectangle;

    /// Two unit squares side by side, the right one moved by `gap` along x, its nodes not shared.
    fn two_squares(gap: f64) -> Mesh {
        let left = structured_rectangle(1.0, 1.0, 4, 4).unwrap();
        let n = left.n_nodes();
        let mut points = left.points.clone();
        points.extend(left.points.iter().map(|p| [p[0] + 1.0 + gap, p[1]]));
        let mut triangles = left.triangles.clone();
        triangles.extend(left.triangles.iter().map(|t| t.map(|v| v + n)));
        Mesh::new(points, triangles, vec![]).unwrap()
    }

    #[test]
    fn one_rectangle_is_one_piece_without_seams() {
        let m = structured_rectangle(3.0, 2.0, 6, 4).unwrap();
        let p = m.pieces();
        assert_eq!(p.len(), 1);
        assert_eq!(p.pieces[0].triangles, m.n_triangles());
        assert_eq!(p.pieces[0].nodes, m.n_nodes());
        assert_eq!(p.pieces[0].bounding_box, ([0.0, 0.0], [3.0, 2.0]));
        assert!(m.seams().is_empty());
    }

    #[test]
    fn touching_unglued_halves_are_two_pieces_with_a_seam_of_every_shared_side_node() {
        let m = two_squares(1e-6);
        let p = m.pieces();
        assert_eq!(p.len(), 2);
        assert_eq!(p.pieces[0].triangles, 32);
        assert_eq!(p.pieces[1].triangles, 32);
        assert_eq!(p.pieces[1].bounding_box.0, [1.0 + 1e-6, 0.0]);
        let seams = m.seams();
        // The 5 nodes of x = 1 face the 5 nodes of x = 1 + 1e-6.
        assert_eq!(seams.len(), 5);
        for s in &seams {
            assert!((s.distance - 1e-6).abs() < 1e-12, "{s:?}");
            assert_eq!(s.at[0], 1.0);
            assert_eq!(p.of_node[s.a], 0);
            assert_eq!(p.of_node[s.b], 1);
        }
    }

    #[test]
    fn the_refusal_lists_pieces_and_seams_with_positions() {
        let err = two_squares(1e-6).check_glued().unwrap_err();
        let text = err.to_string();
        assert!(text.starts_with("the mesh is in 2 pieces that share no node (piece 1: 32 triangles, 25 nodes, in [0, 0]–[1, 1], node 0; piece 2: 32 triangles, 25 nodes, in [1.000001, 0]–[2.000001, 1], node 25)"), "{text}");
        assert!(
            text.contains("5 pair(s) of boundary nodes nearly coincide"),
            "{text}"
        );
        assert!(
            text.contains("node 4 at (1, 0) and node 25 at distance 1.000e-6"),
            "{text}"
        );
        assert!(structured_rectangle(1.0, 1.0, 3, 3)
            .unwrap()
            .check_glued()
            .is_ok());
    }

    #[test]
    fn separate_pieces_far_apart_have_no_seam() {
        // 0.5 apart, edges 0.25: no two boundary nodes within 1 % of an edge.
        let m = two_squares(0.5);
        assert_eq!(m.pieces().len(), 2);
        assert!(m.seams().is_empty());
    }

    #[test]
    fn a_slit_inside_one_piece_is_a_seam() {
        // The 2 × 1 rectangle cut along x = 1 for y < 0.5 (the slit's two lips 1e-7 apart),
        // glued above: one piece, and the lips' nodes below the top of the slit are seams.
        let left = structured_rectangle(1.0, 1.0, 4, 4).unwrap();
        let n = left.n_nodes();
        let mut points = left.points.clone();
        let mut triangles = left.triangles.clone();
        // The right square's nodes: those on x = 1 with y ≥ 0.5 are the left square's own
        // (glued), those below are new nodes 1e-7 to the right (the slit's right lip).
        let mut right_index = Vec::with_capacity(n);
        for p in &left.points {
            let q = [p[0] + 1.0, p[1]];
            if q[0] == 1.0 && q[1] >= 0.5 {
                right_index.push(left.points.iter().position(|r| *r == q).unwrap());
            } else {
                right_index.push(points.len());
                points.push(if q[0] == 1.0 { [1.0 + 1e-7, q[1]] } else { q });
            }
        }
        triangles.extend(left.triangles.iter().map(|t| t.map(|v| right_index[v])));
        let slit = Mesh::new(points, triangles, vec![]).unwrap();
        assert_eq!(slit.pieces().len(), 1);
        let seams = slit.seams();
        // Lips at y = 0 and y = 0.25 (the node at y = 0.5 is shared).
        assert_eq!(seams.len(), 2, "{seams:?}");
        assert!(seams.iter().all(|s| s.at[0] == 1.0 && s.at[1] < 0.5));
    }
}
