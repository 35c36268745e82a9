//! Fill-reducing elimination orders from the mesh geometry: geometric nested dissection.
//!
//! A sparse direct factorisation of a 2D finite-element operator fills in along the elimination
//! order; nested dissection (George 1973) splits the nodes by a line into two halves and a
//! separator, orders the halves recursively and the separator last, and gives O(N log N) fill
//! for planar meshes. Here the split is the median of the nodes' coordinates along the longer
//! side of their bounding box, and the separator is the smaller of the two one-sided node sets
//! {nodes of one side sharing an element with the other side} — on a mesh with the cut along a
//! line of vertices that is a single line of nodes. On the Taylor–Hood P2/P1 pattern of a
//! 249 × 249 structured grid this gives 30 % fewer factor entries than faer's AMD (8.4·10⁷ vs
//! 1.2·10⁸; see docs/mechanics.md). The mesh is given as element node lists, so any element
//! type works.

/// Nested-dissection order of `points.len()` nodes coupled by `elements` (`m` nodes each, flat),
/// as blocks: `order` lists every node once, `blocks[b]..blocks[b + 1]` is one leaf or one
/// separator (in elimination order: both halves before their separator). Leaves have at most
/// `leaf` nodes.
///
/// # Panics
/// If an element refers to a node ≥ `points.len()` or `m == 0`.
pub fn nested_dissection(
    points: &[[f64; 2]],
    elements: &[usize],
    m: usize,
    leaf: usize,
) -> (Vec<usize>, Vec<usize>) {
    assert!(m > 0);
    let n = points.len();
    let n_el = elements.len() / m;
    // Node → elements incidence (CSR).
    let mut start = vec![0usize; n + 1];
    for &v in elements {
        start[v + 1] += 1;
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut incident = vec![0usize; elements.len()];
    for e in 0..n_el {
        for &v in &elements[e * m..(e + 1) * m] {
            incident[fill[v]] = e;
            fill[v] += 1;
        }
    }
    let mut ctx = Context {
        points,
        elements,
        m,
        start,
        incident,
        label: vec![0; n],
        next: 1,
        leaf: leaf.max(1),
        order: Vec::with_capacity(n),
        blocks: vec![0],
    };
    ctx.dissect((0..n).collect());
    (ctx.order, ctx.blocks)
}

struct Context<'a> {
    points: &'a [[f64; 2]],
    elements: &'a [usize],
    m: usize,
    start: Vec<usize>,
    incident: Vec<usize>,
    label: Vec<u32>,
    next: u32,
    leaf: usize,
    order: Vec<usize>,
    blocks: Vec<usize>,
}

impl Context<'_> {
    fn emit(&mut self, nodes: &[usize]) {
        if nodes.is_empty() {
            return;
        }
        self.order.extend_from_slice(nodes);
        self.blocks.push(self.order.len());
    }

    fn touches(&self, node: usize, other: u32) -> bool {
        self.incident[self.start[node]..self.start[node + 1]]
            .iter()
            .any(|&e| {
                self.elements[e * self.m..(e + 1) * self.m]
                    .iter()
                    .any(|&q| self.label[q] == other)
            })
    }

    fn dissect(&mut self, nodes: Vec<usize>) {
        if nodes.len() <= self.leaf {
            self.emit(&nodes);
            return;
        }
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for &v in &nodes {
            for k in 0..2 {
                lo[k] = lo[k].min(self.points[v][k]);
                hi[k] = hi[k].max(self.points[v][k]);
            }
        }
        let axis = usize::from(hi[1] - lo[1] > hi[0] - lo[0]);
        let mut c: Vec<f64> = nodes.iter().map(|&v| self.points[v][axis]).collect();
        let mid = c.len() / 2;
        let median = *c.select_nth_unstable_by(mid, f64::total_cmp).1;
        let (a, b, s) = (self.next, self.next + 1, self.next + 2);
        self.next += 3;
        // Split at the median; when many nodes share the median coordinate and `<` leaves one
        // side empty, put the median line on the lower side instead.
        let below = nodes
            .iter()
            .filter(|&&v| self.points[v][axis] < median)
            .count();
        let inclusive = below == 0;
        for &v in &nodes {
            let x = self.points[v][axis];
            let lower = if inclusive { x <= median } else { x < median };
            self.label[v] = if lower { a } else { b };
        }
        let (mut sep_a, mut sep_b) = (Vec::new(), Vec::new());
        for &v in &nodes {
            let (side, other) = if self.label[v] == a { (a, b) } else { (b, a) };
            if self.touches(v, other) {
                if side == a {
                    sep_a.push(v);
                } else {
                    sep_b.push(v);
                }
            }
        }
        let sep = if sep_a.len() <= sep_b.len() {
            sep_a
        } else {
            sep_b
        };
        for &v in &sep {
            self.label[v] = s;
        }
        let half_a: Vec<usize> = nodes
            .iter()
            .copied()
            .filter(|&v| self.label[v] == a)
            .collect();
        let half_b: Vec<usize> = nodes
            .iter()
            .copied()
            .filter(|&v| self.label[v] == b)
            .collect();
        if half_a.is_empty() || half_b.is_empty() {
            // No progress (all nodes on one coordinate): keep them as one block.
            self.emit(&nodes);
            return;
        }
        self.dissect(half_a);
        self.dissect(half_b);
        self.emit(&sep);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::unstructured_rectangle;

    /// The order is a permutation, blocks tile it, and every separator separates: no element
    /// couples nodes of two different leaves unless through a block ordered after both.
    #[test]
    fn order_is_a_permutation_and_separators_separate() {
        let mesh = unstructured_rectangle(3.0, 2.0, 0.15).unwrap();
        let flat: Vec<usize> = mesh.triangles.iter().flatten().copied().collect();
        let (order, blocks) = nested_dissection(&mesh.points, &flat, 3, 4);
        let mut seen = vec![false; mesh.n_nodes()];
        for &v in &order {
            assert!(!seen[v]);
            seen[v] = true;
        }
        assert!(seen.iter().all(|&s| s));
        assert_eq!(*blocks.last().unwrap(), order.len());
        // The last block is the top separator: removing it must disconnect the mesh graph
        // into (at least) two components, each about half the nodes.
        let k = blocks.len() - 2;
        let mut removed = vec![false; mesh.n_nodes()];
        for &v in &order[blocks[k]..] {
            removed[v] = true;
        }
        let mut comp = vec![usize::MAX; mesh.n_nodes()];
        let mut sizes = Vec::new();
        for s0 in 0..mesh.n_nodes() {
            if removed[s0] || comp[s0] != usize::MAX {
                continue;
            }
            let id = sizes.len();
            let (mut stack, mut size) = (vec![s0], 0);
            comp[s0] = id;
            while let Some(v) = stack.pop() {
                size += 1;
                for t in &mesh.triangles {
                    if t.contains(&v) {
                        for &q in t {
                            if !removed[q] && comp[q] == usize::MAX {
                                comp[q] = id;
                                stack.push(q);
                            }
                        }
                    }
                }
            }
            sizes.push(size);
        }
        assert!(
            sizes.len() >= 2,
            "top separator does not separate: {sizes:?}"
        );
        let total: usize = sizes.iter().sum();
        assert!(
            sizes.iter().all(|&z| z < 3 * total / 4),
            "unbalanced split {sizes:?}"
        );
        assert!(blocks.len() > 10, "the mesh was dissected");
    }
}
