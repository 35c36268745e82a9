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
//!   pulled-back tensor D = J F⁻¹ d(σ) F⁻ᵀ (Piola pull-back of the flux) of the paper's
//!   d(σ) = D0 (A + D1 σ + D2 σσ), eq. (2.5). It is known once the mechanics load ramp at
//!   t = 0 is solved, and that ramp needs no EP mesh when the mechanics has its own
//!   (`mechanics.mesh_h`). The ramp is solved on that mesh, D is averaged over it
//!   (area-weighted, one point per element) and the mesh is aligned with the mean. A
//!   wavefront sees this passive tensor: Tₐ rises behind it.

use super::error::{InputError, SimError};
use super::mechanics_setup::{build_mechanics, mechanics_rectangle};
use super::regions::BodyView;
use super::{tissue, tissue_mechanics};
use crate::coupling::mechanics::{MechanicsParts, RampState};
use crate::coupling::CoupledMechanics;
use crate::io::config::{ModelKind, Scenario};
use crate::mesh::regions::centroid;
use crate::mesh::{diffusion_aligned_stretch, signed_area, Mesh};
use crate::physics::diffusion::symmetric_eigenvalues;
use crate::solvers::mechanics::Mechanics;
use nalgebra::Matrix2;
use std::sync::Arc;

/// The largest angle (degrees) between an element's principal axes and x, y that the
/// alignment accepts. The generator can stretch along x and y only; 1° off leaves an element
/// aligned for a 16 : 1 tensor about 3 % off isotropic in the diffusion frame.
const MAX_AXIS_ANGLE_DEG: f64 = 1.0;

/// Below this eigenvalue ratio the axes do not matter: the elements stay within 1.1^¼ ≈ 1.024
/// of isotropic in the diffusion frame whatever the axes.
const NEAR_ISOTROPIC: f64 = 1.1;

/// The largest spread (max / min over the body) of D_xx / D_yy that one stretch serves: at 1.5
/// every element stays within 1.5^¼ ≈ 1.11 of isotropic in its own diffusion frame.
const MAX_RATIO_SPREAD: f64 = 1.5;

/// The largest stretch (and its inverse the smallest): D_xx / D_yy up to 10⁴, far beyond the
/// strongest admissible case of the paper (16 at (D1, D2) = (−0.25, 0.25)); beyond it one
/// side of the generator's rectangle would hold 100 times the other's elements.
const MAX_STRETCH: f64 = 10.0;

fn refuse(message: impl Into<String>) -> SimError {
    SimError::Input(InputError::Alignment(message.into()))
}

/// The loaded body that an electromechanical alignment solved: the mechanics mesh
/// (`mechanics.mesh_h`), the solver and its load ramp. The run's mechanics is the same
/// problem, so it starts from this ramp instead of solving it again.
pub struct LoadedBody {
    /// The mechanics mesh.
    pub mesh: Mesh,
    /// The solver, its kept factorisation included.
    pub solver: Mechanics,
    /// The ramp it solved.
    pub ramp: RampState,
}

impl std::fmt::Debug for LoadedBody {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LoadedBody")
            .field("mechanics_vertices", &self.mesh.n_nodes())
            .field("ramp_newton_iterations", &self.ramp.newton_iterations)
            .finish()
    }
}

/// How the mesh is aligned: the tensor it follows and the stretch.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshAlignment {
    /// The (mean) reference-configuration diffusion tensor.
    pub tensor: Matrix2<f64>,
    /// (s, 1/s); (1, 1) where the alignment was skipped.
    pub stretch: [f64; 2],
    /// max / min of D_xx / D_yy over the mechanics elements (1 for a constant tensor).
    pub ratio_spread: f64,
    /// Whether the tensor is the loaded body's (electromechanics) or the scenario's.
    pub loaded: bool,
    /// Why the mesh is not aligned, if it is not (a loaded tensor that is not positive
    /// definite: the run's ellipticity check then decides).
    pub skipped: Option<String>,
}

impl MeshAlignment {
    /// The mesh description's words for it.
    pub fn describe(&self) -> String {
        if let Some(why) = &self.skipped {
            return format!("not aligned to the diffusion tensor: {why}");
        }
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

/// The alignment of `s`'s generated mesh, or `None` without `mesh.align_to_diffusion`; in
/// electromechanics also the loaded body it solved.
///
/// # Errors
/// The load ramp's failure; a loaded tensor whose axes are not x and y somewhere, whose
/// anisotropy varies over the body by more than one stretch serves, or whose stretch exceeds
/// [`MAX_STRETCH`] ([`InputError::Alignment`]).
pub fn mesh_alignment(
    s: &Scenario,
) -> Result<Option<(MeshAlignment, Option<LoadedBody>)>, SimError> {
    if !s.mesh.align_to_diffusion {
        return Ok(None);
    }
    if s.scenario.model != ModelKind::Electromechanics {
        let [axx, ayy, _] = s.diffusion.anisotropy;
        return Ok(Some((
            MeshAlignment {
                tensor: Matrix2::new(axx, 0.0, 0.0, ayy) * s.diffusion.d0,
                stretch: diffusion_aligned_stretch(axx, ayy),
                ratio_spread: 1.0,
                loaded: false,
                skipped: None,
            },
            None,
        )));
    }
    let Some(h) = s.mechanics.mesh_h else {
        return Err(refuse("needs mechanics.mesh_h with electromechanics"));
    };
    let mesh = mechanics_rectangle(s, h)?;
    let (field, body) = loaded_tensors(s, mesh)?;
    let stats = tensor_statistics(&body.mesh, &field);
    let stats = match stats {
        Ok(stats) => stats,
        Err(why) => {
            return Ok(Some((
                MeshAlignment {
                    tensor: Matrix2::identity(),
                    stretch: [1.0, 1.0],
                    ratio_spread: f64::NAN,
                    loaded: true,
                    skipped: Some(why),
                },
                Some(body),
            )))
        }
    };
    check_alignable(&stats)?;
    // Rounded to 6 decimals: the generator's mesh would otherwise follow the ramp's round-off
    // (a last-bit change of the stretch moves boundary nodes and the node count).
    let [sx, _] = diffusion_aligned_stretch(stats.mean[(0, 0)], stats.mean[(1, 1)]);
    let sx = (sx * 1e6).round() / 1e6;
    Ok(Some((
        MeshAlignment {
            tensor: stats.mean,
            stretch: [sx, 1.0 / sx],
            ratio_spread: stats.ratio_spread,
            loaded: true,
            skipped: None,
        },
        Some(body),
    )))
}

/// The loaded tensor over the mechanics elements.
struct TensorStatistics {
    /// Area-weighted mean.
    mean: Matrix2<f64>,
    /// max / min of D_xx / D_yy.
    ratio_spread: f64,
    /// The largest angle (degrees) between an anisotropic element's axes and x, y, with the
    /// element's centroid.
    worst_angle: (f64, [f64; 2]),
}

/// Refuses a loaded tensor that one stretch along x and y cannot follow.
fn check_alignable(st: &TensorStatistics) -> Result<(), SimError> {
    if st.ratio_spread > MAX_RATIO_SPREAD {
        return Err(refuse(format!(
            "D_xx/D_yy of the loaded body varies by a factor {:.3} over it (at most {MAX_RATIO_SPREAD}): one stretch of the mesh cannot make its elements isotropic in the diffusion frame everywhere; leave it false (the isotropic mesh) for this body",
            st.ratio_spread
        )));
    }
    let (angle, at) = st.worst_angle;
    if angle > MAX_AXIS_ANGLE_DEG {
        return Err(refuse(format!(
            "the loaded body's diffusion tensor has its principal axes {angle:.2}° off x and y at ({:.3}, {:.3}) (at most {MAX_AXIS_ANGLE_DEG}° where D is anisotropic): the generator stretches along x and y only; leave it false (the isotropic mesh) for this body",
            at[0], at[1]
        )));
    }
    let ratio = st.mean[(0, 0)] / st.mean[(1, 1)];
    let limit = MAX_STRETCH.powi(4);
    if !(1.0 / limit..=limit).contains(&ratio) {
        return Err(refuse(format!(
            "the loaded body's D_xx/D_yy = {ratio:.4e} would stretch the mesh by {:.3e} (at most {MAX_STRETCH} either way)",
            ratio.powf(0.25)
        )));
    }
    Ok(())
}

/// The reference-frame D of every mechanics element (one point each) after the load ramp,
/// with the mechanics law of every element as the run has it; and the solver with the ramp
/// it solved, which the run starts from.
fn loaded_tensors(s: &Scenario, mesh: Mesh) -> Result<(Vec<Matrix2<f64>>, LoadedBody), SimError> {
    let m = &s.mechanics;
    let mut solver = build_mechanics(&mesh, m, &[])?;
    let body = BodyView {
        mesh: &mesh,
        labels: None,
        fibres: None,
    };
    let laws = tissue_mechanics::mechanics_laws(s, solver.model(), body, &mesh)?;
    solver.set_tissue(laws.map(Arc::new));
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
        solved_ramp: None,
        extrapolate_between_updates: false,
    };
    let mut coupled = CoupledMechanics::new(parts, &mesh, "alignment")?;
    let field = std::mem::take(&mut coupled.field.values);
    let (solver, ramp) = coupled.into_ramp();
    Ok((field, LoadedBody { mesh, solver, ramp }))
}

/// The statistics of `field` (one tensor per triangle of `mesh`); the reason, if a tensor is
/// not positive definite or not finite.
fn tensor_statistics(mesh: &Mesh, field: &[Matrix2<f64>]) -> Result<TensorStatistics, String> {
    let mut sum = Matrix2::zeros();
    let mut area_sum = 0.0;
    let (mut lo, mut hi) = (f64::INFINITY, 0.0_f64);
    let mut worst_angle = (0.0, [0.0; 2]);
    for (t, d) in field.iter().enumerate() {
        let centroid = centroid(mesh, t);
        let [e_lo, e_hi] = symmetric_eigenvalues(d);
        if !(e_lo > 0.0 && e_hi.is_finite()) {
            return Err(format!(
                "the loaded tensor is not positive definite at mechanics element {t} (centroid ({:.3}, {:.3}); eigenvalues {e_lo:.4e}, {e_hi:.4e}); the run's ellipticity check decides",
                centroid[0], centroid[1]
            ));
        }
        let [a, b, c] = mesh.triangle_points(t);
        let area = signed_area(a, b, c).abs();
        sum += d * area;
        area_sum += area;
        let ratio = d[(0, 0)] / d[(1, 1)];
        lo = lo.min(ratio);
        hi = hi.max(ratio);
        if e_hi / e_lo > NEAR_ISOTROPIC {
            let angle = 0.5 * (2.0 * d[(0, 1)]).atan2(d[(0, 0)] - d[(1, 1)]);
            let deg = angle.to_degrees().abs();
            let off = deg.min((90.0 - deg).abs());
            if off > worst_angle.0 {
                worst_angle = (off, centroid);
            }
        }
    }
    Ok(TensorStatistics {
        mean: sum / area_sum,
        ratio_spread: hi / lo,
        worst_angle,
    })
}
