//! Mesh generators for rectangles [0, Lx] × [0, Ly].
//!
//! * [`structured_rectangle`]: nx × ny cells, each split into two triangles with alternating
//!   diagonals (for tests and convergence studies: exact refinement sequences).
//! * [`unstructured_rectangle`]: a quality constrained-Delaunay triangulation (spade's
//!   Ruppert/Chew refinement) with a target element size h: the boundary is split uniformly at
//!   spacing ≤ h, interior triangles are refined until their area is below √3/4·h² (the area of the
//!   equilateral triangle of side h) and no angle is below 30°.
//!
//! Boundary edges are tagged with [`super::side`].

use super::{side, Mesh, MeshError};
use spade::{
    AngleLimit, ConstrainedDelaunayTriangulation, Point2, RefinementParameters, Triangulation,
};

fn check_size(lx: f64, ly: f64) -> Result<(), MeshError> {
    if !(lx.is_finite() && ly.is_finite() && lx > 0.0 && ly > 0.0) {
        return Err(MeshError::Generator(format!(
            "rectangle size must be positive and finite, got [{lx}, {ly}]"
        )));
    }
    Ok(())
}

/// Tags each boundary edge of a rectangle mesh with the side it lies on.
fn tag_rectangle_sides(mesh: &mut Mesh, lx: f64, ly: f64) {
    let tol = 1e-9 * lx.max(ly);
    let points = &mesh.points;
    for (e, tag) in &mut mesh.boundary {
        let (a, b) = (points[e[0]], points[e[1]]);
        let on = |f: &dyn Fn([f64; 2]) -> bool| f(a) && f(b);
        *tag = if on(&|p| p[1].abs() < tol) {
            side::BOTTOM
        } else if on(&|p| (p[0] - lx).abs() < tol) {
            side::RIGHT
        } else if on(&|p| (p[1] - ly).abs() < tol) {
            side::TOP
        } else if on(&|p| p[0].abs() < tol) {
            side::LEFT
        } else {
            0
        };
    }
}

/// Structured mesh of [0, lx] × [0, ly] with nx × ny cells, two triangles per cell, diagonals
/// alternating in a checkerboard so that the mesh has no preferred diagonal direction.
///
/// # Errors
/// [`MeshError::Generator`] when a size is not positive or a count is zero.
pub fn structured_rectangle(lx: f64, ly: f64, nx: usize, ny: usize) -> Result<Mesh, MeshError> {
    check_size(lx, ly)?;
    if nx == 0 || ny == 0 {
        return Err(MeshError::Generator(format!(
            "cell counts must be positive, got {nx} × {ny}"
        )));
    }
    let id = |i: usize, j: usize| j * (nx + 1) + i;
    let points = (0..=ny)
        .flat_map(|j| (0..=nx).map(move |i| [lx * i as f64 / nx as f64, ly * j as f64 / ny as f64]))
        .collect();
    let mut triangles = Vec::with_capacity(2 * nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            if (i + j) % 2 == 0 {
                triangles.push([a, b, c]);
                triangles.push([a, c, d]);
            } else {
                triangles.push([a, b, d]);
                triangles.push([b, c, d]);
            }
        }
    }
    let mut mesh = Mesh::new(points, triangles, vec![])?;
    tag_rectangle_sides(&mut mesh, lx, ly);
    Ok(mesh)
}

/// The stretch [s_x, s_y] = [(A_xx/A_yy)^¼, (A_yy/A_xx)^¼] that makes a mesh aligned with a
/// constant diagonal diffusion tensor A: generate an isotropic mesh of size h on
/// [0, L_x/s_x] × [0, L_y/s_y], then [`Mesh::stretch`] it. In the coordinates x/√A_xx, y/√A_yy,
/// where the diffusion is isotropic, the elements are then isotropic of size h/(A_xx A_yy)^¼,
/// and the node count is that of the isotropic mesh of size h (s_x s_y = 1).
///
/// Why: on a mesh isotropic in x, y the P1 error of a front crossing the weak direction grows
/// with the anisotropy ratio (the front sees the mesh stretched in its own scaled frame), and
/// the mixed-mass cancellation of the leading error holds only for isotropic elements in that
/// frame. Measured (tests/electrophysiology_oracles.rs, D = diag(2, 0.5), h = 1): the
/// CV-ratio error is −3.2 % on the isotropic mesh and −0.17 % on the aligned one.
pub fn diffusion_aligned_stretch(axx: f64, ayy: f64) -> [f64; 2] {
    let s = (axx / ayy).powf(0.25);
    [s, 1.0 / s]
}

/// Unstructured quality mesh of [0, lx] × [0, ly] with target element size `h` (edge length).
///
/// # Errors
/// [`MeshError::Generator`] when sizes are not positive, or h would give more than 20 million
/// triangles, or the refinement did not complete.
pub fn unstructured_rectangle(lx: f64, ly: f64, h: f64) -> Result<Mesh, MeshError> {
    unstructured_rectangle_with_vertices(lx, ly, h, &[])
}

/// Positions along one side of length `len` split into `n` segments, with the `extra`
/// positions (strictly inside the side) inserted: a uniform position closer than a third of
/// the spacing to an extra one is dropped so that no boundary edge becomes a sliver. The side
/// is walked from its first corner: ascending from 0 (excluding `len`, the next side's first
/// corner), or with `descending` from `len` down (excluding 0). Positions are coordinates
/// along the side's axis, so an extra position is reproduced exactly.
fn side_positions(n: usize, len: f64, extra: &[f64], descending: bool) -> Vec<f64> {
    let spacing = len / n as f64;
    let (first, range) = if descending {
        (len, 1..=n)
    } else {
        (0.0, 0..=n - 1)
    };
    let mut out: Vec<f64> = range
        // The corner exactly: len · n / n may differ from len in the last bit.
        .map(|i| {
            if i == n {
                len
            } else {
                len * i as f64 / n as f64
            }
        })
        .filter(|&u| u == first || extra.iter().all(|&e| (u - e).abs() > spacing / 3.0))
        .collect();
    out.extend(extra.iter().copied().filter(|&e| e > 0.0 && e < len));
    out.sort_by(f64::total_cmp);
    out.dedup();
    if descending {
        out.reverse();
    }
    out
}

/// [`unstructured_rectangle`] that also has every point of `required` as a mesh vertex
/// (points on the boundary are inserted into the boundary polyline, interior points before
/// the refinement), e.g. the pinned points of a mechanics problem or probe positions.
///
/// # Errors
/// As [`unstructured_rectangle`]; a required point outside the rectangle.
pub fn unstructured_rectangle_with_vertices(
    lx: f64,
    ly: f64,
    h: f64,
    required: &[[f64; 2]],
) -> Result<Mesh, MeshError> {
    check_size(lx, ly)?;
    if !(h.is_finite() && h > 0.0) {
        return Err(MeshError::Generator(format!(
            "element size h must be positive, got {h}"
        )));
    }
    let max_area = 3f64.sqrt() / 4.0 * h * h;
    let expected = lx * ly / max_area;
    if expected > 2.0e7 {
        return Err(MeshError::Generator(format!(
            "h = {h} on [{lx}, {ly}] would give about {expected:.0} triangles (limit 2e7)"
        )));
    }
    let tol = 1e-9 * lx.max(ly);
    let (mut on_side, mut interior) = ([vec![], vec![], vec![], vec![]], vec![]);
    for &p in required {
        let inside = p[0].is_finite()
            && p[1].is_finite()
            && (-tol..=lx + tol).contains(&p[0])
            && (-tol..=ly + tol).contains(&p[1]);
        if !inside {
            return Err(MeshError::Generator(format!(
                "required vertex ({}, {}) lies outside [0, {lx}] x [0, {ly}]",
                p[0], p[1]
            )));
        }
        // Sides in the polyline's order (bottom, right, top, left), by the coordinate along
        // each side.
        if p[1].abs() <= tol {
            on_side[0].push(p[0]);
        } else if (p[0] - lx).abs() <= tol {
            on_side[1].push(p[1]);
        } else if (p[1] - ly).abs() <= tol {
            on_side[2].push(p[0]);
        } else if p[0].abs() <= tol {
            on_side[3].push(p[1]);
        } else {
            interior.push(p);
        }
    }
    let nx = (lx / h).ceil() as usize;
    let ny = (ly / h).ceil() as usize;
    let mut corners = Vec::with_capacity(2 * (nx + ny) + required.len());
    corners.extend(
        side_positions(nx, lx, &on_side[0], false)
            .iter()
            .map(|&x| [x, 0.0]),
    );
    corners.extend(
        side_positions(ny, ly, &on_side[1], false)
            .iter()
            .map(|&y| [lx, y]),
    );
    corners.extend(
        side_positions(nx, lx, &on_side[2], true)
            .iter()
            .map(|&x| [x, ly]),
    );
    corners.extend(
        side_positions(ny, ly, &on_side[3], true)
            .iter()
            .map(|&y| [0.0, y]),
    );
    let generator_error =
        |e: spade::InsertionError| MeshError::Generator(format!("triangulation failed: {e:?}"));
    let mut cdt = ConstrainedDelaunayTriangulation::<Point2<f64>>::new();
    let handles = corners
        .iter()
        .map(|p| cdt.insert(Point2::new(p[0], p[1])))
        .collect::<Result<Vec<_>, _>>()
        .map_err(generator_error)?;
    for k in 0..handles.len() {
        cdt.add_constraint(handles[k], handles[(k + 1) % handles.len()]);
    }
    for p in &interior {
        cdt.insert(Point2::new(p[0], p[1]))
            .map_err(generator_error)?;
    }
    let result = cdt.refine(
        RefinementParameters::new()
            .with_max_allowed_area(max_area)
            .with_angle_limit(AngleLimit::from_deg(30.0))
            .with_max_additional_vertices((4.0 * expected) as usize + 1000)
            .exclude_outer_faces(true),
    );
    if !result.refinement_complete {
        return Err(MeshError::Generator(format!(
            "mesh refinement for h = {h} did not complete"
        )));
    }
    let points: Vec<[f64; 2]> = cdt
        .vertices()
        .map(|v| [v.position().x, v.position().y])
        .collect();
    // Ruppert's splitting of the boundary segments can leave a zero-area face between three
    // (numerically) collinear boundary vertices; it covers no area, so it is dropped (its two
    // short edges then become boundary edges, and the geometry is unchanged).
    let tiny = 1e-9 * h * h;
    let triangles: Vec<[usize; 3]> = cdt
        .inner_faces()
        .map(|f| f.vertices().map(|v| v.fix().index()))
        .filter(|t| super::signed_area(points[t[0]], points[t[1]], points[t[2]]).abs() > tiny)
        .collect();
    let mut mesh = Mesh::new(points, triangles, vec![])?;
    tag_rectangle_sides(&mut mesh, lx, ly);
    mesh.renumber_spatially();
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::signed_area;

    fn total_area(m: &Mesh) -> f64 {
        (0..m.n_triangles())
            .map(|t| {
                let p = m.triangle_points(t);
                signed_area(p[0], p[1], p[2])
            })
            .sum()
    }

    #[test]
    fn structured_mesh_covers_the_rectangle() {
        let m = structured_rectangle(3.0, 2.0, 6, 4).unwrap();
        assert_eq!(m.n_nodes(), 35);
        assert_eq!(m.n_triangles(), 48);
        assert!((total_area(&m) - 6.0).abs() < 1e-12);
        assert_eq!(m.boundary.len(), 2 * (6 + 4));
        assert!(m.boundary.iter().all(|(_, t)| *t != 0));
        assert_eq!(m.boundary_nodes(side::LEFT).len(), 5);
    }

    #[test]
    fn unstructured_mesh_has_quality_and_size() {
        let h = 0.5;
        let m = unstructured_rectangle(10.0, 6.0, h).unwrap();
        let q = m.quality();
        // Ruppert refinement with a 30° bound; boundary splitting may leave slightly smaller
        // angles at the corners only if the input angle is small, which a rectangle's is not.
        assert!(q.min_angle_deg >= 29.0, "min angle {}", q.min_angle_deg);
        assert!(q.h_max <= 2.0 * h, "h_max {}", q.h_max);
        assert!((total_area(&m) - 60.0).abs() < 1e-9);
        assert!(m.boundary.iter().all(|(_, t)| *t != 0));
        assert!(unstructured_rectangle(1.0, 1.0, -1.0).is_err());
    }

    #[test]
    fn required_vertices_are_mesh_vertices() {
        // h = 10 does not put (0, 125) on the left side's uniform split of 250 (spacing 10
        // gives 120, 130); the boundary and interior points must still be vertices.
        let req = [
            [0.0, 125.0],
            [250.0, 3.3],
            [77.7, 250.0],
            [12.5, 0.0],
            [101.1, 99.9],
        ];
        let m = unstructured_rectangle_with_vertices(250.0, 250.0, 10.0, &req).unwrap();
        for p in req {
            let d = m
                .points
                .iter()
                .map(|q| (q[0] - p[0]).hypot(q[1] - p[1]))
                .fold(f64::INFINITY, f64::min);
            assert!(d < 1e-12, "{p:?}: nearest vertex at {d}");
        }
        assert!((total_area(&m) - 250.0 * 250.0).abs() < 1e-6);
        assert!(m.quality().min_angle_deg > 20.0, "{:?}", m.quality());
        assert!(m.boundary.iter().all(|(_, t)| *t != 0));
        assert!(unstructured_rectangle_with_vertices(1.0, 1.0, 0.1, &[[2.0, 0.5]]).is_err());
    }

    #[test]
    fn boundary_slivers_of_the_refinement_are_dropped() {
        // This size produced a zero-area boundary face (area 2.5e-15) before the filter.
        let m = unstructured_rectangle(100.50966799187809, 55.254833995939045, 0.7).unwrap();
        assert!((total_area(&m) - 100.50966799187809 * 55.254833995939045).abs() < 1e-6);
        assert!(m.quality().min_angle_deg > 20.0);
    }
}
