//! Which rigid motions a set of displacement constraints leaves free, piece by piece.
//!
//! Each connected piece of the body (see [`crate::mesh::pieces`]) has its own three rigid
//! motions r ∈ {(1, 0), (0, 1), (−y, x)} (coordinates relative to the piece's bounding-box
//! centre, divided by its size, so that the rotation is as well scaled as the translations).
//! The constraints on a piece exclude them exactly when the 3 × 3 Gram matrix
//! G = Σ v vᵀ is nonsingular, where each constraint functional ℓ of the piece contributes
//! v = (ℓ(r₁), ℓ(r₂), ℓ(r₃)). A nodal constraint on component c at X gives v = (r_k(X)_c)_k.

use super::{BcError, PieceOfBody};
use nalgebra::{Matrix3, Vector2, Vector3};

/// An eigenvalue of G below this fraction of the largest (or of 1) is a free motion.
const FREE_EIGENVALUE: f64 = 1e-10;

/// The Gram matrices of the constraints, one per piece.
pub(crate) struct RigidMotions {
    boxes: Vec<([f64; 2], [f64; 2])>,
    gram: Vec<Matrix3<f64>>,
}

impl RigidMotions {
    /// No constraints yet on the pieces `piece_of_point` labels (`n_pieces` of them).
    pub fn new(points: &[[f64; 2]], piece_of_point: &[usize], n_pieces: usize) -> Self {
        let mut boxes = vec![([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]); n_pieces];
        for (p, &k) in points.iter().zip(piece_of_point) {
            let (lo, hi) = &mut boxes[k];
            for d in 0..2 {
                lo[d] = lo[d].min(p[d]);
                hi[d] = hi[d].max(p[d]);
            }
        }
        Self {
            boxes,
            gram: vec![Matrix3::zeros(); n_pieces],
        }
    }

    /// The three rigid motions of `piece` at `x`, in its scaled coordinates.
    pub fn motions_at(&self, piece: usize, x: [f64; 2]) -> [Vector2<f64>; 3] {
        let (lo, hi) = self.boxes[piece];
        let c = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
        let size = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(f64::MIN_POSITIVE);
        let (px, py) = ((x[0] - c[0]) / size, (x[1] - c[1]) / size);
        [
            Vector2::new(1.0, 0.0),
            Vector2::new(0.0, 1.0),
            Vector2::new(-py, px),
        ]
    }

    /// One constraint functional on `piece`: `v` holds its values on the three motions.
    pub fn add(&mut self, piece: usize, v: Vector3<f64>) {
        self.gram[piece] += v * v.transpose();
    }

    /// A nodal constraint on component `c` (0 = x, 1 = y) at `x` of `piece`.
    pub fn add_component(&mut self, piece: usize, x: [f64; 2], c: usize) {
        let r = self.motions_at(piece, x);
        self.add(piece, Vector3::new(r[0][c], r[1][c], r[2][c]));
    }

    /// The first piece (in order) that keeps a rigid motion free.
    ///
    /// # Errors
    /// [`BcError::RigidMotion`] naming the motions and, for a body in several pieces, the piece.
    pub fn check(&self) -> Result<(), BcError> {
        let names = ["translation in x", "translation in y", "rotation"];
        for (k, g) in self.gram.iter().enumerate() {
            let eig = g.symmetric_eigen();
            let scale = eig.eigenvalues.max().max(1.0);
            let mut free = Vec::new();
            for m in 0..3 {
                if eig.eigenvalues[m] <= FREE_EIGENVALUE * scale {
                    let (i, _) = eig.eigenvectors.column(m).iamax_full();
                    free.push(names[i]);
                }
            }
            if !free.is_empty() {
                free.sort_unstable();
                free.dedup();
                return Err(BcError::RigidMotion {
                    mode: free.join(" and "),
                    piece: self.piece(k),
                });
            }
        }
        Ok(())
    }

    /// `piece` described for a message, `None` for a body in one piece.
    pub fn piece(&self, piece: usize) -> Option<PieceOfBody> {
        (self.boxes.len() > 1).then(|| PieceOfBody {
            number: piece + 1,
            count: self.boxes.len(),
            bounding_box: self.boxes[piece],
        })
    }
}
