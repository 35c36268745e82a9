//! Point location: which triangle contains a point, and its barycentric coordinates.
//!
//! A uniform bucket grid over the triangles' bounding boxes; a query tests the triangles of one
//! bucket. Used for probes (P1 interpolation at arbitrary points) and, later, for transferring
//! fields between meshes.

use super::{signed_area, Mesh};

/// A located point: its triangle and barycentric coordinates (λ0, λ1, λ2), Σλ = 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointLocation {
    /// Triangle index.
    pub triangle: usize,
    /// Barycentric coordinates with respect to the triangle's nodes.
    pub barycentric: [f64; 3],
}

impl PointLocation {
    /// P1 interpolation of a nodal field at the located point.
    pub fn interpolate(&self, mesh: &Mesh, field: &[f64]) -> f64 {
        let t = mesh.triangles[self.triangle];
        (0..3).map(|i| self.barycentric[i] * field[t[i]]).sum()
    }
}

/// Bucket grid for point location in a fixed mesh.
#[derive(Debug, Clone)]
pub struct PointLocator {
    origin: [f64; 2],
    cell: [f64; 2],
    dims: [usize; 2],
    start: Vec<usize>,
    items: Vec<usize>,
}

fn barycentric(p: [[f64; 2]; 3], x: [f64; 2]) -> [f64; 3] {
    let a = signed_area(p[0], p[1], p[2]);
    let l1 = signed_area(p[0], x, p[2]) / a;
    let l2 = signed_area(p[0], p[1], x) / a;
    [1.0 - l1 - l2, l1, l2]
}

impl PointLocator {
    /// Builds the bucket grid (about one triangle per bucket).
    pub fn new(mesh: &Mesh) -> Self {
        let (lo, hi) = mesh.bounding_box();
        let n = mesh.n_triangles().max(1);
        let (w, h) = ((hi[0] - lo[0]).max(1e-300), (hi[1] - lo[1]).max(1e-300));
        let per_axis = (n as f64).sqrt();
        let nx = ((per_axis * (w / h).sqrt()).ceil() as usize).clamp(1, 4096);
        let ny = ((per_axis * (h / w).sqrt()).ceil() as usize).clamp(1, 4096);
        let cell = [w / nx as f64, h / ny as f64];
        let bucket_range = |t: usize| {
            let p = mesh.triangle_points(t);
            let (mut a, mut b) = ([usize::MAX; 2], [0usize; 2]);
            for q in p {
                for d in 0..2 {
                    let i =
                        (((q[d] - lo[d]) / cell[d]).floor().max(0.0) as usize).min([nx, ny][d] - 1);
                    a[d] = a[d].min(i);
                    b[d] = b[d].max(i);
                }
            }
            (a, b)
        };
        let mut count = vec![0usize; nx * ny + 1];
        for t in 0..mesh.n_triangles() {
            let (a, b) = bucket_range(t);
            for j in a[1]..=b[1] {
                for i in a[0]..=b[0] {
                    count[j * nx + i + 1] += 1;
                }
            }
        }
        for k in 1..count.len() {
            count[k] += count[k - 1];
        }
        let mut fill = count.clone();
        let mut items = vec![0; count[nx * ny]];
        for t in 0..mesh.n_triangles() {
            let (a, b) = bucket_range(t);
            for j in a[1]..=b[1] {
                for i in a[0]..=b[0] {
                    items[fill[j * nx + i]] = t;
                    fill[j * nx + i] += 1;
                }
            }
        }
        Self {
            origin: lo,
            cell,
            dims: [nx, ny],
            start: count,
            items,
        }
    }

    /// Locates `x` in `mesh` (the mesh this locator was built for). Points on an edge or within a
    /// relative tolerance of 1e-10 outside the boundary are accepted; `None` if outside.
    pub fn locate(&self, mesh: &Mesh, x: [f64; 2]) -> Option<PointLocation> {
        let mut idx = [0usize; 2];
        for d in 0..2 {
            let f = (x[d] - self.origin[d]) / self.cell[d];
            if !(f.is_finite()) || f < -1e-9 || f > self.dims[d] as f64 + 1e-9 {
                return None;
            }
            idx[d] = (f.floor().max(0.0) as usize).min(self.dims[d] - 1);
        }
        let b = idx[1] * self.dims[0] + idx[0];
        let tol = 1e-10;
        let mut best: Option<(f64, PointLocation)> = None;
        for &t in &self.items[self.start[b]..self.start[b + 1]] {
            let l = barycentric(mesh.triangle_points(t), x);
            let worst = l.iter().cloned().fold(f64::INFINITY, f64::min);
            if worst >= -tol && best.is_none_or(|(w, _)| worst > w) {
                best = Some((
                    worst,
                    PointLocation {
                        triangle: t,
                        barycentric: l,
                    },
                ));
            }
        }
        best.map(|(_, p)| p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::unstructured_rectangle;

    #[test]
    fn locates_and_interpolates_linear_fields_exactly() {
        let m = unstructured_rectangle(10.0, 5.0, 1.0).unwrap();
        let loc = PointLocator::new(&m);
        let f: Vec<f64> = m
            .points
            .iter()
            .map(|p| 2.0 * p[0] - 3.0 * p[1] + 1.0)
            .collect();
        for x in [
            [0.0, 0.0],
            [10.0, 5.0],
            [3.3, 2.7],
            [9.99, 0.01],
            [5.0, 5.0],
        ] {
            let p = loc.locate(&m, x).expect("inside");
            assert!((p.interpolate(&m, &f) - (2.0 * x[0] - 3.0 * x[1] + 1.0)).abs() < 1e-10);
        }
        assert!(loc.locate(&m, [10.5, 1.0]).is_none());
        assert!(loc.locate(&m, [f64::NAN, 1.0]).is_none());
    }
}
