//! The stretch of a generated EP mesh that makes its elements isotropic in the frame where
//! the diffusion is isotropic (`mesh.align_to_diffusion`).
//!
//! P1 with the mixed mass converges fastest on elements that are isotropic in the
//! coordinates (x/√D_xx, y/√D_yy) of a diagonal tensor D (docs/verification.md, section 3).
//! The generator then meshes [0, L_x/s] × [0, L_y/s⁻¹] and maps it by (s, 1/s),
//! s = (D_xx/D_yy)^¼: the same node count, elements stretched s along x.
//!
//! * Electrophysiology: D = D0 A, the constant `diffusion.anisotropy`.
//! * Electromechanics: the EP problem is solved in the reference configuration with the
//!   pulled-back tensor D = J F⁻¹ d(σ) F⁻ᵀ of the paper's eq. (2.6), d(σ) = D0 (A + D1 σ +
//!   D2 σσ). It is known once the mechanics load ramp at t = 0 is solved, and that ramp needs
//!   no EP mesh when the mechanics has its own (`mechanics.mesh_h`). The ramp is solved on that
//!   mesh, D is averaged over it (area-weighted, one point per element) and the mesh is aligned
//!   with the mean. A wavefront sees this passive tensor: Tₐ rises behind it.

use super::error::{InputError, SimError};
use super::scenario::{build_mechanics, mechanics_rectangle};
use super::tissue;
use crate::coupling::mechanics::MechanicsParts;
use crate::coupling::CoupledMechanics;
use crate::io::config::{ModelKind, Scenario};
use crate::mesh::{diffusion_aligned_stretch, Mesh};
use crate::physics::diffusion::symmetric_eigenvalues;
use nalgebra::Matrix2;

/// The largest angle (degrees) between the mean tensor's principal axes and x, y that the
/// alignment accepts. The generator can stretch along x and y only; 1° off leaves an element
/// aligned for a 16 : 1 tensor about 3 % off isotropic in the diffusion frame.
const MAX_AXIS_ANGLE_DEG: f64 = 1.0;

/// Below this eigenvalue ratio the axes do not matter: the elements stay within 1.1^¼ ≈ 1.024
/// of isotropic in the diffusion frame whatever the axes.
const NEAR_ISOTROPIC: f64 = 1.1;

/// The largest spread (max / min over the body) of D_xx / D_yy that one stretch serves: at 1.5
/// every element stays within 1.5^¼ ≈ 1.11 of isotropic in its own diffusion frame.
const MAX_RATIO_SPREAD: f64 = 1.5;

fn refuse(message: impl Into<String>) -> SimError {
    SimError::Input(InputError::Alignment(message.into()))
}

/// How the mesh is aligned: the tensor it follows and the stretch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshAlignment {
    /// The (mean) reference-configuration diffusion tensor.
    pub tensor: Matrix2<f64>,
    /// (s, 1/s).
    pub stretch: [f64; 2],
    /// max / min of D_xx / D_yy over the mechanics elements (1 for a constant tensor).
    pub ratio_spread: f64,
    /// Whether the tensor is the loaded body's (electromechanics) or the scenario's.
    pub loaded: bool,
}

impl MeshAlignment {
    /// The mesh description's words for it.
    pub fn describe(&self) -> String {
        let d = &self.tensor;
        let what = if self.loaded {
            format!(
                "the reference-frame diffusion tensor of the loaded body, D = diag({:.4}, {:.4}) \
                 (mean after the load ramp; D_xx/D_yy spread {:.4})",
                d[(0, 0)],
                d[(1, 1)],
                self.ratio_spread
            )
        } else {
            "the diffusion tensor".to_string()
        };
        format!(
            "aligned to {what} (stretched {:.4} along x, {:.4} along y)",
            self.stretch[0], self.stretch[1]
        )
    }
}

/// The alignment of `s`'s generated mesh, or `None` without `mesh.align_to_diffusion` (or for
/// an electromechanics body whose loaded tensor is not positive definite: the run is then
/// refused by its ellipticity check, on the unaligned mesh).
///
/// # Errors
/// The load ramp's failure; a loaded tensor whose axes are not x and y, or whose anisotropy
/// varies over the body by more than one stretch serves ([`InputError::Alignment`]).
pub fn mesh_alignment(s: &Scenario) -> Result<Option<MeshAlignment>, SimError> {
    if !s.mesh.align_to_diffusion {
        return Ok(None);
    }
    if s.scenario.model != ModelKind::Electromechanics {
        let [axx, ayy, _] = s.diffusion.anisotropy;
        return Ok(Some(MeshAlignment {
            tensor: Matrix2::new(axx, 0.0, 0.0, ayy) * s.diffusion.d0,
            stretch: diffusion_aligned_stretch(axx, ayy),
            ratio_spread: 1.0,
            loaded: false,
        }));
    }
    let Some(h) = s.mechanics.mesh_h else {
        return Err(refuse("needs mechanics.mesh_h with electromechanics"));
    };
    let mesh = mechanics_rectangle(s, h)?;
    let field = loaded_tensors(s, mesh.clone())?;
    let Some((mean, spread)) = mean_and_spread(&mesh, &field) else {
        return Ok(None);
    };
    let angle = 0.5 * (2.0 * mean[(0, 1)]).atan2(mean[(0, 0)] - mean[(1, 1)]);
    let angle_deg = angle
        .to_degrees()
        .abs()
        .min(90.0 - angle.to_degrees().abs());
    let [lo, hi] = symmetric_eigenvalues(&mean);
    if angle_deg > MAX_AXIS_ANGLE_DEG && hi / lo > NEAR_ISOTROPIC {
        return Err(refuse(format!(
            "the loaded body's mean diffusion tensor [[{:.4}, {:.4}], [{:.4}, {:.4}]] has its principal axes {angle_deg:.2}° off x and y (at most {MAX_AXIS_ANGLE_DEG}°): the generator stretches along x and y only",
            mean[(0, 0)], mean[(0, 1)], mean[(1, 0)], mean[(1, 1)]
        )));
    }
    if spread > MAX_RATIO_SPREAD {
        return Err(refuse(format!(
            "D_xx/D_yy of the loaded body varies by a factor {spread:.3} over it (at most {MAX_RATIO_SPREAD}): one stretch of the mesh cannot make its elements isotropic in the diffusion frame everywhere; leave it false (the isotropic mesh) for this body"
        )));
    }
    // Rounded to 6 decimals: the generator's mesh would otherwise follow the ramp's round-off
    // (a last-bit change of the stretch moves boundary nodes and the node count).
    let [sx, _] = diffusion_aligned_stretch(mean[(0, 0)], mean[(1, 1)]);
    let sx = (sx * 1e6).round() / 1e6;
    Ok(Some(MeshAlignment {
        tensor: mean,
        stretch: [sx, 1.0 / sx],
        ratio_spread: spread,
        loaded: true,
    }))
}

/// The reference-frame D of every mechanics element (one point each) after the load ramp.
fn loaded_tensors(s: &Scenario, mesh: Mesh) -> Result<Vec<Matrix2<f64>>, SimError> {
    let m = &s.mechanics;
    let solver = build_mechanics(&mesh, m, &[])?;
    let parts = MechanicsParts {
        solver,
        mesh: mesh.clone(),
        law: tissue::diffusion_law(s),
        fibres: None,
        regional: None,
        load_steps: m.load_steps,
        initial_tension: s.electro.ta_init,
        mechanics_every: s.coupling.mechanics_every,
        beyond_excitable_tissue: false,
        stretch_activated: None,
    };
    let coupled = CoupledMechanics::new(parts, &mesh, "alignment")?;
    Ok(coupled.field.values)
}

/// The area-weighted mean of `field` (one tensor per triangle of `mesh`) and the spread of
/// D_xx/D_yy; `None` if a tensor is not positive definite on its diagonal or not finite.
fn mean_and_spread(mesh: &Mesh, field: &[Matrix2<f64>]) -> Option<(Matrix2<f64>, f64)> {
    let mut sum = Matrix2::zeros();
    let mut area_sum = 0.0;
    let (mut lo, mut hi) = (f64::INFINITY, 0.0_f64);
    for (t, d) in field.iter().enumerate() {
        let det = d[(0, 0)] * d[(1, 1)] - d[(0, 1)] * d[(1, 0)];
        if !(d[(0, 0)] > 0.0 && d[(1, 1)] > 0.0 && det > 0.0 && det.is_finite()) {
            return None;
        }
        let [a, b, c] = mesh.triangle_points(t);
        let area = 0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])).abs();
        sum += d * area;
        area_sum += area;
        let ratio = d[(0, 0)] / d[(1, 1)];
        lo = lo.min(ratio);
        hi = hi.max(ratio);
    }
    Some((sum / area_sum, hi / lo))
}
