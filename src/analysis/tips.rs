//! Spiral-wave tips on P1 triangle meshes, and the analysis of their trajectories.
//!
//! Owns: tip detection from nodal P1 fields (two methods), a frame-to-frame tip linker and the
//! statistics of one tracked tip (core centre and radius, rotation period, drift). Pure library
//! code: no I/O, no solver state.
//!
//! ## Tip definitions
//! * **Maximum of |∇r|** ([`gradient_max_tip`]): the method of Cherubini, Filippi, Gizzi &
//!   Ruiz-Baier (stress-assisted diffusion, Figure 6): "the tip is the point of maximum |∇r| per
//!   output time". The P1 gradient of the recovery variable r is constant on each triangle,
//!   ∇r|_T = Σᵢ rᵢ ∇λᵢ; the tip is the centroid of the triangle where |∇r|_T| is largest (ties go
//!   to the lowest triangle index, non-finite gradients are skipped). Its resolution is one
//!   element, and it finds one tip per field.
//! * **Isoline crossing** ([`isoline_tips`]): the tip is a point where the isolines
//!   {V = V*} and {w = w*} cross. On each triangle the P1 interpolants are affine, V_h(ξ, η) =
//!   V₀ + (V₁ − V₀) ξ + (V₂ − V₀) η in reference coordinates (and likewise w_h), so the crossing
//!   solves a 2×2 linear system; it is a tip when its barycentric coordinates (1 − ξ − η, ξ, η)
//!   are all ≥ −10⁻¹². Two choices of w are common: w = r with w* = r* (the V–r crossing), and
//!   w = ∂V/∂t ≈ (Vⁿ − Vⁿ⁻¹)/Δt with w* = 0 (the front meets the back: Fenton & Karma 1998;
//!   [`time_derivative_into`] forms the difference). The position is sub-element: fields that
//!   are linear in space are reproduced to round-off, smooth fields to O(h²). Every crossing in
//!   the mesh is returned (several spirals give several tips); a crossing on a shared edge or
//!   vertex, found by each triangle that touches it, is reported once.
//!
//! ## Trajectories
//! [`trajectory_stats`] takes the samples (t, x) of one tracked tip and measures its rotation
//! about a moving centre c(t) = c̄ + v (t − t̄) (a straight drift line), iterated to a fixed
//! point from c(t) = mean position:
//! 1. θ(t) = the polar angle of x(t) − c(t), unwrapped; the number of whole rotations N is
//!    ⌊|θ_end − θ_start| / 2π⌋ (at least 2 are required).
//! 2. The rotation boundaries τ_k are the first times where |θ − θ_start| reaches 2πk (linear
//!    interpolation between samples); the centre of rotation k is the time average of the
//!    piecewise-linear path over [τ_k, τ_{k+1}].
//! 3. c̄ is the mean of the per-rotation centres, t̄ the mean of their mid-times, v their
//!    least-squares slope against time.
//!
//! The period is 2π/|ω| with ω the least-squares slope of θ(t) over the whole rotations (all
//! samples contribute, so sample noise averages out); the core radius is the mean of |x − c(t)|
//! over the same window. The unwrapping needs a few samples per rotation (angle steps below π)
//! and a centre line that stays inside the tip's circle, i.e. drift and meander small compared
//! with the core radius over the series. [`TipLinker`] / [`link_tips`] turn the tips of
//! consecutive frames into such trajectories.
//!
//! [`sliding_drift`] measures a tip that drifts too fast, or is tracked too briefly, for whole
//! rotations about a straight drift line (the paced spiral of Figure 6):
//! 1. a first period T = 2π/|ω| with ω the least-squares slope of the unwrapped *heading* (the
//!    direction of x(tᵢ) − x(tᵢ₋₁)): a tip on a drifting circle, x = c + vt + R(cos ωt, sin ωt),
//!    turns its heading once per period whenever |v| < R|ω|, whatever the drift;
//! 2. the one-period sliding average m(t) = (1/T)∫_{t−T/2}^{t+T/2} x dt, which removes the
//!    rotation exactly for that path (m(t) = c + vt), at every sample time with a full window;
//! 3. T is refined from the unwrapped polar angle about the least-squares line through m(t)
//!    (the heading turns non-uniformly under drift, the angle about the drift line does not),
//!    and 2–3 repeat to a fixed point; the drift velocity is the least-squares slope of m(t).
//!
//! It needs 1.25 heading turns (one window and a quarter period of slope).

use crate::fem::P1Triangle;
use crate::mesh::Mesh;
use std::f64::consts::TAU;

/// Barycentric tolerance of [`isoline_tips`]: a crossing counts as inside its triangle when every
/// barycentric coordinate is ≥ −`BARYCENTRIC_TOLERANCE`.
pub const BARYCENTRIC_TOLERANCE: f64 = 1e-12;

/// Isolines with |sin(angle)| below this (in reference coordinates) are treated as parallel: the
/// crossing is skipped. Round-off in the crossing grows like 10⁻¹⁶/|sin|, so this keeps it well
/// below [`MERGE_TOLERANCE`].
const PARALLEL_TOLERANCE: f64 = 1e-10;

/// Two crossings closer than `MERGE_TOLERANCE` × (diameter of the triangle that found the second)
/// are one tip.
pub const MERGE_TOLERANCE: f64 = 1e-6;

/// A spiral-wave tip found in one triangle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tip {
    /// Position in the reference configuration.
    pub position: [f64; 2],
    /// The triangle it was found in (the lowest index when several triangles share it).
    pub triangle: usize,
    /// How well the tip is defined. [`gradient_max_tip`]: |∇r| on the triangle.
    /// [`isoline_tips`]: |∇V_h × ∇w_h|, the product of the two gradients and the sine of the
    /// crossing angle (small = grazing isolines, an ill-conditioned position).
    pub strength: f64,
}

/// The paper's tip (Figure 6): the centroid of the triangle with the largest |∇r_h|.
///
/// Ties go to the lowest triangle index; triangles with a non-finite gradient (a NaN value) are
/// skipped. `None` when no triangle has a finite, positive |∇r_h| (e.g. r uniform).
///
/// # Panics
/// If `r.len()` differs from the number of mesh nodes.
pub fn gradient_max_tip(mesh: &Mesh, r: &[f64]) -> Option<Tip> {
    assert_eq!(
        r.len(),
        mesh.n_nodes(),
        "r must have one value per mesh node"
    );
    let mut best: Option<(usize, f64)> = None;
    for (t, tri) in mesh.triangles.iter().enumerate() {
        // ∇r = ∇λ₁ (r₁ − r₀) + ∇λ₂ (r₂ − r₀) (as Σ∇λᵢ = 0): exactly zero for a uniform r.
        let g = P1Triangle::new(&mesh.triangle_points(t)).gradients;
        let [r0, r1, r2] = tri.map(|n| r[n]);
        let m2 = (g[1] * (r1 - r0) + g[2] * (r2 - r0)).norm_squared();
        // Strict `>`: the first (lowest-index) triangle keeps a tie; NaN compares false.
        if m2.is_finite() && m2 > best.map_or(0.0, |b| b.1) {
            best = Some((t, m2));
        }
    }
    best.map(|(t, m2)| Tip {
        position: centroid(&mesh.triangle_points(t)),
        triangle: t,
        strength: m2.sqrt(),
    })
}

/// All crossings of the isolines {v = v_star} and {w = w_star} of two P1 fields (see the
/// module documentation); allocates the result, see [`isoline_tips_into`] to reuse a buffer.
///
/// # Panics
/// If `v` or `w` does not have one value per mesh node.
pub fn isoline_tips(mesh: &Mesh, v: &[f64], w: &[f64], v_star: f64, w_star: f64) -> Vec<Tip> {
    let mut tips = Vec::new();
    isoline_tips_into(mesh, v, w, v_star, w_star, &mut tips);
    tips
}

/// [`isoline_tips`] into a caller-provided vector (cleared first), in increasing triangle order.
///
/// Triangles with a non-finite value, with (nearly) parallel isolines, or where either field is
/// constant are skipped: a crossing that is a whole segment or area is not a tip. A crossing
/// closer than [`MERGE_TOLERANCE`] × the triangle's diameter to one already found is dropped.
///
/// # Panics
/// If `v` or `w` does not have one value per mesh node.
pub fn isoline_tips_into(
    mesh: &Mesh,
    v: &[f64],
    w: &[f64],
    v_star: f64,
    w_star: f64,
    tips: &mut Vec<Tip>,
) {
    assert_eq!(
        v.len(),
        mesh.n_nodes(),
        "v must have one value per mesh node"
    );
    assert_eq!(
        w.len(),
        mesh.n_nodes(),
        "w must have one value per mesh node"
    );
    tips.clear();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let p = mesh.triangle_points(t);
        let Some((position, strength)) =
            crossing_in_triangle(&p, tri.map(|n| v[n] - v_star), tri.map(|n| w[n] - w_star))
        else {
            continue;
        };
        let tol = MERGE_TOLERANCE * diameter(&p);
        if tips.iter().all(|q| dist2(q.position, position) > tol * tol) {
            tips.push(Tip {
                position,
                triangle: t,
                strength,
            });
        }
    }
}

/// The crossing of the zero lines of two affine functions on one triangle, given their values
/// `a`, `b` at the vertices `p`: (position, |∇a × ∇b|), or `None` when they do not cross inside
/// (barycentric tolerance [`BARYCENTRIC_TOLERANCE`]) or the crossing is not a point.
fn crossing_in_triangle(p: &[[f64; 2]; 3], a: [f64; 3], b: [f64; 3]) -> Option<([f64; 2], f64)> {
    let finite = a.iter().chain(&b).all(|x| x.is_finite());
    // Cheap rejection: a zero line meets the closed triangle iff the values bracket 0.
    let brackets = |f: [f64; 3]| f.iter().any(|&x| x <= 0.0) && f.iter().any(|&x| x >= 0.0);
    if !(finite && brackets(a) && brackets(b)) {
        return None;
    }
    // a(ξ, η) = a₀ + a₁ ξ + a₂ η in reference coordinates; solve a = b = 0 by Cramer's rule.
    let (a1, a2, b1, b2) = (a[1] - a[0], a[2] - a[0], b[1] - b[0], b[2] - b[0]);
    let det = a1 * b2 - a2 * b1;
    if !(det.abs() > PARALLEL_TOLERANCE * a1.hypot(a2) * b1.hypot(b2)) {
        return None;
    }
    let xi = (a2 * b[0] - b2 * a[0]) / det;
    let eta = (b1 * a[0] - a1 * b[0]) / det;
    if [1.0 - xi - eta, xi, eta]
        .iter()
        .any(|&l| !(l >= -BARYCENTRIC_TOLERANCE))
    {
        return None;
    }
    let position = [
        p[0][0] + xi * (p[1][0] - p[0][0]) + eta * (p[2][0] - p[0][0]),
        p[0][1] + xi * (p[1][1] - p[0][1]) + eta * (p[2][1] - p[0][1]),
    ];
    // ∇a × ∇b = det(reference gradients) / det(J), with det J = twice the signed area.
    let det_j =
        (p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[2][0] - p[0][0]) * (p[1][1] - p[0][1]);
    Some((position, (det / det_j).abs()))
}

/// Backward difference `out[i] = (v_now[i] − v_prev[i]) / dt`, the ∂V/∂t field of the V–∂V/∂t
/// tip definition (use w* = 0), into a caller-provided buffer.
///
/// # Panics
/// If the three slices differ in length or `dt` is not positive and finite.
pub fn time_derivative_into(v_now: &[f64], v_prev: &[f64], dt: f64, out: &mut [f64]) {
    assert!(dt.is_finite() && dt > 0.0, "dt must be positive, got {dt}");
    assert_eq!(
        v_now.len(),
        v_prev.len(),
        "v_now and v_prev differ in length"
    );
    assert_eq!(v_now.len(), out.len(), "out must have one entry per node");
    let inv = 1.0 / dt;
    for ((o, &a), &b) in out.iter_mut().zip(v_now).zip(v_prev) {
        *o = (a - b) * inv;
    }
}

/// Reusable buffers for per-output-step tip detection: no allocation once warmed up.
#[derive(Debug, Clone, Default)]
pub struct TipFinder {
    rate: Vec<f64>,
    tips: Vec<Tip>,
}

impl TipFinder {
    /// Empty buffers (they grow on first use).
    pub fn new() -> Self {
        Self::default()
    }

    /// Crossings of {V = v_star} and {r = r_star}.
    ///
    /// # Panics
    /// As [`isoline_tips_into`].
    pub fn v_r(&mut self, mesh: &Mesh, v: &[f64], r: &[f64], v_star: f64, r_star: f64) -> &[Tip] {
        isoline_tips_into(mesh, v, r, v_star, r_star, &mut self.tips);
        &self.tips
    }

    /// Crossings of {V = v_star} and {∂V/∂t = 0}, with ∂V/∂t ≈ (v_now − v_prev)/dt.
    ///
    /// # Panics
    /// As [`time_derivative_into`] and [`isoline_tips_into`].
    pub fn v_dvdt(
        &mut self,
        mesh: &Mesh,
        v_now: &[f64],
        v_prev: &[f64],
        dt: f64,
        v_star: f64,
    ) -> &[Tip] {
        self.rate.resize(v_now.len(), 0.0);
        time_derivative_into(v_now, v_prev, dt, &mut self.rate);
        isoline_tips_into(mesh, v_now, &self.rate, v_star, 0.0, &mut self.tips);
        &self.tips
    }
}

/// The samples (t, position) of one tracked tip, in increasing time.
pub type Trajectory = Vec<(f64, [f64; 2])>;

/// Links tips of consecutive frames into trajectories, one frame at a time.
///
/// Each new tip continues the track of the nearest tip of the previous frame within
/// `max_distance`; pairs are assigned greedily in increasing distance (ties: lower track, then
/// lower tip index), each track and each tip at most once. A tip left over starts a new track; a
/// track that is not continued in a frame ends (a tip that vanishes and reappears becomes a new
/// track). Tips with a non-finite coordinate are ignored.
#[derive(Debug, Clone)]
pub struct TipLinker {
    max_distance: f64,
    max_gap: usize,
    tracks: Vec<Trajectory>,
    /// (track, frames missed since its last tip).
    active: Vec<(usize, usize)>,
    next_active: Vec<(usize, usize)>,
    pairs: Vec<(f64, usize, usize)>,
    track_taken: Vec<bool>,
    tip_taken: Vec<bool>,
}

impl TipLinker {
    /// A linker that joins tips at most `max_distance` apart between consecutive frames.
    pub fn new(max_distance: f64) -> Self {
        Self::with_max_gap(max_distance, 0)
    }

    /// A linker whose tracks survive up to `max_gap` frames without a tip within reach (e.g.
    /// the single max-|∇r| tip jumping to a wave collision for one frame and coming back): the
    /// track then continues from its last tip.
    pub fn with_max_gap(max_distance: f64, max_gap: usize) -> Self {
        Self {
            max_distance,
            max_gap,
            tracks: Vec::new(),
            active: Vec::new(),
            next_active: Vec::new(),
            pairs: Vec::new(),
            track_taken: Vec::new(),
            tip_taken: Vec::new(),
        }
    }

    /// Adds the tips found at time `t` (frames in increasing time).
    pub fn push(&mut self, t: f64, tips: &[[f64; 2]]) {
        let max2 = self.max_distance * self.max_distance;
        self.pairs.clear();
        for (slot, &(k, _)) in self.active.iter().enumerate() {
            let last = self.tracks[k].last().map_or([f64::NAN; 2], |s| s.1);
            for (j, &p) in tips.iter().enumerate() {
                let d2 = dist2(last, p);
                if d2 <= max2 {
                    self.pairs.push((d2, slot, j));
                }
            }
        }
        self.pairs
            .sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        self.track_taken.clear();
        self.track_taken.resize(self.active.len(), false);
        self.tip_taken.clear();
        self.tip_taken.resize(tips.len(), false);
        self.next_active.clear();
        for &(_, slot, j) in &self.pairs {
            if !self.track_taken[slot] && !self.tip_taken[j] {
                self.track_taken[slot] = true;
                self.tip_taken[j] = true;
                let k = self.active[slot].0;
                self.tracks[k].push((t, tips[j]));
                self.next_active.push((k, 0));
            }
        }
        for (slot, &(k, missed)) in self.active.iter().enumerate() {
            if !self.track_taken[slot] && missed < self.max_gap {
                self.next_active.push((k, missed + 1));
            }
        }
        for (j, &p) in tips.iter().enumerate() {
            if !self.tip_taken[j] && p[0].is_finite() && p[1].is_finite() {
                self.next_active.push((self.tracks.len(), 0));
                self.tracks.push(vec![(t, p)]);
            }
        }
        std::mem::swap(&mut self.active, &mut self.next_active);
    }

    /// The tracks so far, in order of their first appearance.
    pub fn tracks(&self) -> &[Trajectory] {
        &self.tracks
    }

    /// The tracks, consuming the linker.
    pub fn into_tracks(self) -> Vec<Trajectory> {
        self.tracks
    }
}

/// Links the tips of a sequence of frames (time, tip positions) with a
/// [`TipLinker::with_max_gap`].
pub fn link_tips<P: AsRef<[[f64; 2]]>>(
    frames: &[(f64, P)],
    max_distance: f64,
    max_gap: usize,
) -> Vec<Trajectory> {
    let mut linker = TipLinker::with_max_gap(max_distance, max_gap);
    for (t, tips) in frames {
        linker.push(*t, tips.as_ref());
    }
    linker.into_tracks()
}

/// Rotation statistics of one tracked tip (see the module documentation for the method).
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryStats {
    /// Mean of the per-rotation centres: the drift line's position at [`Self::centre_time`].
    pub core_centre: [f64; 2],
    /// Mean mid-time of the whole rotations.
    pub centre_time: f64,
    /// Mean distance of the tip from the moving centre over the whole rotations.
    pub core_radius: f64,
    /// Standard deviation of that distance (meander, noise, a non-circular core).
    pub radius_std: f64,
    /// Rotation period 2π/|ω|.
    pub period: f64,
    /// ω, the least-squares slope of the unwrapped angle: > 0 counter-clockwise, < 0 clockwise.
    pub angular_velocity: f64,
    /// Number of whole rotations used (≥ 2).
    pub rotations: usize,
    /// Total turns of the series, |θ_end − θ_start| / 2π.
    pub turns: f64,
    /// Drift velocity v of the centre, the least-squares slope of the per-rotation centres.
    pub drift_velocity: [f64; 2],
    /// |v|.
    pub drift_speed: f64,
    /// (mid-time, centre) of each whole rotation.
    pub rotation_centres: Vec<(f64, [f64; 2])>,
}

/// Why [`trajectory_stats`] could not measure a trajectory.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    /// Fewer than 3 samples.
    #[error("a tip trajectory needs at least 3 samples, got {samples}")]
    TooShort {
        /// number of samples
        samples: usize,
    },
    /// A time or coordinate is NaN or infinite.
    #[error("tip sample {index} has a non-finite time or position")]
    NonFinite {
        /// sample index
        index: usize,
    },
    /// Times do not increase strictly.
    #[error("tip sample times must increase strictly; sample {index} does not")]
    NotIncreasing {
        /// sample index
        index: usize,
    },
    /// Fewer than 2 whole rotations about the centre.
    #[error(
        "the tip turned {turns:.3} times about its centre; at least 2 whole rotations are needed"
    )]
    TooFewRotations {
        /// turns measured
        turns: f64,
    },
    /// Fewer than [`SLIDING_MIN_TURNS`] turns of the heading ([`sliding_drift`]).
    #[error("the tip's heading turned {turns:.3} times; a one-period sliding average needs at least 1.25")]
    TooFewHeadingTurns {
        /// heading turns measured
        turns: f64,
    },
}

/// Drift of a tip measured by a one-period sliding average ([`sliding_drift`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SlidingDrift {
    /// Rotation period 2π/|ω| from the heading.
    pub period: f64,
    /// Heading turns over the series.
    pub turns: f64,
    /// Least-squares slope of the sliding average.
    pub drift_velocity: [f64; 2],
    /// |drift velocity|.
    pub drift_speed: f64,
    /// Sliding average at the first and last full window: [t, x, y] each.
    pub first_last: [[f64; 3]; 2],
    /// Number of window centres used.
    pub windows: usize,
}

/// Heading turns [`sliding_drift`] needs: one period for the window plus a quarter for the slope.
pub const SLIDING_MIN_TURNS: f64 = 1.25;

/// Period and drift of a tip from the one-period sliding average of its path (module docs).
///
/// # Errors
/// [`TrajectoryError::TooShort`], [`TrajectoryError::NonFinite`],
/// [`TrajectoryError::NotIncreasing`] as [`trajectory_stats`];
/// [`TrajectoryError::TooFewHeadingTurns`] below [`SLIDING_MIN_TURNS`] heading turns.
pub fn sliding_drift(samples: &[(f64, [f64; 2])]) -> Result<SlidingDrift, TrajectoryError> {
    validate(samples)?;
    // Unwrapped heading at the mid-times of the steps that move.
    let mut heading: Vec<(f64, f64)> = Vec::with_capacity(samples.len());
    let mut offset = 0.0;
    for w in samples.windows(2) {
        let d = [w[1].1[0] - w[0].1[0], w[1].1[1] - w[0].1[1]];
        if d == [0.0, 0.0] {
            continue;
        }
        let raw = d[1].atan2(d[0]);
        if let Some(&(_, prev)) = heading.last() {
            offset -= TAU * ((raw + offset - prev) / TAU).round();
        }
        heading.push((0.5 * (w[0].0 + w[1].0), raw + offset));
    }
    let turns = match (heading.first(), heading.last()) {
        (Some(a), Some(b)) => (b.1 - a.1).abs() / TAU,
        _ => 0.0,
    };
    if !(turns >= SLIDING_MIN_TURNS) {
        return Err(TrajectoryError::TooFewHeadingTurns { turns });
    }
    let (t_first, t_last) = (samples[0].0, samples[samples.len() - 1].0);
    let sliding_means = |period: f64| -> Vec<(f64, [f64; 2])> {
        let half = 0.5 * period;
        samples
            .iter()
            .map(|s| s.0)
            .filter(|&t| t - half >= t_first && t + half <= t_last)
            .map(|t| (t, mean_position(samples, t - half, t + half)))
            .collect()
    };
    // The heading turns at a non-uniform rate when the tip drifts; refine the period with the
    // polar angle about the drift line of the sliding averages (uniform for a drifting circle).
    let mut period = TAU / ls_slope(heading.iter().copied()).abs();
    let mut means = sliding_means(period);
    for _ in 0..10 {
        if means.len() < 2 {
            break;
        }
        let line = fit_line(&means);
        let mut offset = 0.0;
        let mut prev = f64::NAN;
        let angles: Vec<(f64, f64)> = samples
            .iter()
            .map(|&(t, p)| {
                let c = line.at(t);
                let raw = (p[1] - c[1]).atan2(p[0] - c[0]);
                if prev.is_finite() {
                    offset -= TAU * ((raw + offset - prev) / TAU).round();
                }
                prev = raw + offset;
                (t, prev)
            })
            .collect();
        let next = TAU / ls_slope(angles.into_iter()).abs();
        let change = (next - period).abs();
        period = next;
        means = sliding_means(period);
        if !(change > 1e-12 * period) {
            break;
        }
    }
    if means.len() < 2 || !period.is_finite() {
        return Err(TrajectoryError::TooFewHeadingTurns { turns });
    }
    let v = [
        ls_slope(means.iter().map(|&(t, m)| (t, m[0]))),
        ls_slope(means.iter().map(|&(t, m)| (t, m[1]))),
    ];
    let (a, b) = (means[0], means[means.len() - 1]);
    Ok(SlidingDrift {
        period,
        turns,
        drift_velocity: v,
        drift_speed: v[0].hypot(v[1]),
        first_last: [[a.0, a.1[0], a.1[1]], [b.0, b.1[0], b.1[1]]],
        windows: means.len(),
    })
}

/// Least-squares slope of y against t (≥ 2 distinct t).
fn ls_slope(points: impl Iterator<Item = (f64, f64)> + Clone) -> f64 {
    let (mut n, mut st, mut sy) = (0.0, 0.0, 0.0);
    for (t, y) in points.clone() {
        n += 1.0;
        st += t;
        sy += y;
    }
    let (tm, ym) = (st / n, sy / n);
    let (mut sty, mut stt) = (0.0, 0.0);
    for (t, y) in points {
        sty += (t - tm) * (y - ym);
        stt += (t - tm) * (t - tm);
    }
    sty / stt
}

/// The sample checks shared by [`trajectory_stats`] and [`sliding_drift`].
fn validate(samples: &[(f64, [f64; 2])]) -> Result<(), TrajectoryError> {
    let n = samples.len();
    if n < 3 {
        return Err(TrajectoryError::TooShort { samples: n });
    }
    for (i, &(t, p)) in samples.iter().enumerate() {
        if !(t.is_finite() && p[0].is_finite() && p[1].is_finite()) {
            return Err(TrajectoryError::NonFinite { index: i });
        }
        if i > 0 && !(t > samples[i - 1].0) {
            return Err(TrajectoryError::NotIncreasing { index: i });
        }
    }
    Ok(())
}

/// Straight drift line c(t) = c + v (t − t0).
#[derive(Debug, Clone, Copy, PartialEq)]
struct CentreLine {
    c: [f64; 2],
    t0: f64,
    v: [f64; 2],
}

impl CentreLine {
    fn at(&self, t: f64) -> [f64; 2] {
        [
            self.c[0] + self.v[0] * (t - self.t0),
            self.c[1] + self.v[1] * (t - self.t0),
        ]
    }
}

/// One pass of the rotation analysis about a given centre line.
struct Rotations {
    theta: Vec<f64>,
    turns: f64,
    boundaries: Vec<f64>,
    centres: Vec<(f64, [f64; 2])>,
}

/// Rotation period, core centre and radius, and drift velocity of one tracked tip.
///
/// # Errors
/// [`TrajectoryError::TooShort`] below 3 samples, [`TrajectoryError::NonFinite`],
/// [`TrajectoryError::NotIncreasing`] times, [`TrajectoryError::TooFewRotations`] when the tip
/// does not complete 2 rotations about its centre.
pub fn trajectory_stats(samples: &[(f64, [f64; 2])]) -> Result<TrajectoryStats, TrajectoryError> {
    validate(samples)?;
    let n = samples.len();
    let mean = samples
        .iter()
        .fold([0.0; 2], |m, s| [m[0] + s.1[0], m[1] + s.1[1]])
        .map(|m| m / n as f64);
    let t_mean = samples.iter().map(|s| s.0).sum::<f64>() / n as f64;
    let mut line = CentreLine {
        c: mean,
        t0: t_mean,
        v: [0.0; 2],
    };
    let mut rot = rotations(samples, &line)?;
    for _ in 0..20 {
        let next = fit_line(&rot.centres);
        let radius = dist2(samples[0].1, next.at(samples[0].0)).sqrt();
        let change = dist2(next.c, line.c).sqrt()
            + dist2(next.v, line.v).sqrt() * (samples[n - 1].0 - samples[0].0);
        line = next;
        rot = rotations(samples, &line)?;
        if change <= 1e-13 * radius {
            break;
        }
    }
    let (t_a, t_b) = (rot.boundaries[0], *rot.boundaries.last().unwrap());
    let window = samples
        .iter()
        .zip(&rot.theta)
        .filter(|(s, _)| s.0 >= t_a && s.0 <= t_b);
    let (mut m, mut st, mut sth) = (0usize, 0.0, 0.0);
    for (s, &th) in window.clone() {
        m += 1;
        st += s.0;
        sth += th;
    }
    let (tm, thm) = (st / m as f64, sth / m as f64);
    let (mut sxy, mut sxx) = (0.0, 0.0);
    let (mut r_sum, mut r2_sum) = (0.0, 0.0);
    for (s, &th) in window {
        sxy += (s.0 - tm) * (th - thm);
        sxx += (s.0 - tm) * (s.0 - tm);
        let r = dist2(s.1, line.at(s.0)).sqrt();
        r_sum += r;
        r2_sum += r * r;
    }
    let omega = sxy / sxx;
    let radius = r_sum / m as f64;
    let speed = line.v[0].hypot(line.v[1]);
    Ok(TrajectoryStats {
        core_centre: line.c,
        centre_time: line.t0,
        core_radius: radius,
        radius_std: (r2_sum / m as f64 - radius * radius).max(0.0).sqrt(),
        period: TAU / omega.abs(),
        angular_velocity: omega,
        rotations: rot.centres.len(),
        turns: rot.turns,
        drift_velocity: line.v,
        drift_speed: speed,
        rotation_centres: rot.centres,
    })
}

/// Unwrapped angles about `line`, whole-rotation boundaries and per-rotation mean positions.
fn rotations(samples: &[(f64, [f64; 2])], line: &CentreLine) -> Result<Rotations, TrajectoryError> {
    let mut theta = Vec::with_capacity(samples.len());
    let mut prev = f64::NAN;
    let mut offset = 0.0;
    for &(t, p) in samples {
        let c = line.at(t);
        let raw = (p[1] - c[1]).atan2(p[0] - c[0]);
        if prev.is_finite() {
            let jump = raw + offset - prev;
            offset -= TAU * (jump / TAU).round();
        }
        prev = raw + offset;
        theta.push(prev);
    }
    let total = theta[theta.len() - 1] - theta[0];
    let turns = total.abs() / TAU;
    if !(turns >= 2.0) {
        return Err(TrajectoryError::TooFewRotations { turns });
    }
    let sense = total.signum();
    let mut whole = turns.floor() as usize;
    // turns = |total| / 2π may round up to an integer: keep 2πN ≤ |total| so every boundary
    // below is reached.
    while TAU * whole as f64 > total.abs() {
        whole -= 1;
    }
    if whole < 2 {
        return Err(TrajectoryError::TooFewRotations { turns });
    }
    let mut boundaries = vec![samples[0].0];
    let mut i = 1;
    for k in 1..=whole {
        let target = TAU * k as f64;
        while sense * (theta[i] - theta[0]) < target {
            i += 1;
        }
        let (a, b) = (
            sense * (theta[i - 1] - theta[0]),
            sense * (theta[i] - theta[0]),
        );
        let (ta, tb) = (samples[i - 1].0, samples[i].0);
        boundaries.push(ta + (tb - ta) * (target - a) / (b - a));
    }
    let centres = boundaries
        .windows(2)
        .map(|w| (0.5 * (w[0] + w[1]), mean_position(samples, w[0], w[1])))
        .collect();
    Ok(Rotations {
        theta,
        turns,
        boundaries,
        centres,
    })
}

/// Position at time `t` on the piecewise-linear path through the samples (clamped at the ends).
fn position_at(samples: &[(f64, [f64; 2])], t: f64) -> [f64; 2] {
    let j = samples
        .partition_point(|s| s.0 <= t)
        .clamp(1, samples.len() - 1);
    let ((ta, pa), (tb, pb)) = (samples[j - 1], samples[j]);
    let s = ((t - ta) / (tb - ta)).clamp(0.0, 1.0);
    [pa[0] + s * (pb[0] - pa[0]), pa[1] + s * (pb[1] - pa[1])]
}

/// Time average of the piecewise-linear path over [t_a, t_b] (t_a < t_b, inside the samples).
fn mean_position(samples: &[(f64, [f64; 2])], t_a: f64, t_b: f64) -> [f64; 2] {
    let mut acc = [0.0; 2];
    let mut t = t_a;
    let mut p = position_at(samples, t_a);
    let first = samples.partition_point(|s| s.0 <= t_a);
    for &(ts, ps) in samples[first..].iter().take_while(|s| s.0 < t_b) {
        acc = [
            acc[0] + 0.5 * (ts - t) * (p[0] + ps[0]),
            acc[1] + 0.5 * (ts - t) * (p[1] + ps[1]),
        ];
        (t, p) = (ts, ps);
    }
    let q = position_at(samples, t_b);
    acc = [
        acc[0] + 0.5 * (t_b - t) * (p[0] + q[0]),
        acc[1] + 0.5 * (t_b - t) * (p[1] + q[1]),
    ];
    acc.map(|a| a / (t_b - t_a))
}

/// Least-squares line through (time, centre) points (≥ 2 distinct times).
fn fit_line(centres: &[(f64, [f64; 2])]) -> CentreLine {
    let k = centres.len() as f64;
    let t0 = centres.iter().map(|c| c.0).sum::<f64>() / k;
    let c = centres
        .iter()
        .fold([0.0; 2], |m, s| [m[0] + s.1[0], m[1] + s.1[1]])
        .map(|m| m / k);
    let (mut sx, mut sy, mut stt) = (0.0, 0.0, 0.0);
    for &(t, p) in centres {
        sx += (t - t0) * (p[0] - c[0]);
        sy += (t - t0) * (p[1] - c[1]);
        stt += (t - t0) * (t - t0);
    }
    CentreLine {
        c,
        t0,
        v: [sx / stt, sy / stt],
    }
}

fn centroid(p: &[[f64; 2]; 3]) -> [f64; 2] {
    [
        (p[0][0] + p[1][0] + p[2][0]) / 3.0,
        (p[0][1] + p[1][1] + p[2][1]) / 3.0,
    ]
}

fn diameter(p: &[[f64; 2]; 3]) -> f64 {
    dist2(p[0], p[1])
        .max(dist2(p[1], p[2]))
        .max(dist2(p[2], p[0]))
        .sqrt()
}

fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{structured_rectangle, unstructured_rectangle};

    fn nodal(mesh: &Mesh, f: impl Fn(f64, f64) -> f64) -> Vec<f64> {
        mesh.points.iter().map(|p| f(p[0], p[1])).collect()
    }

    fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
        dist2(a, b).sqrt()
    }

    /// Number of triangles whose own crossing exists (before merging), to show that a case
    /// really exercises the merge.
    fn raw_crossings(mesh: &Mesh, v: &[f64], w: &[f64], vs: f64, ws: f64) -> usize {
        (0..mesh.n_triangles())
            .filter(|&t| {
                let tri = mesh.triangles[t];
                crossing_in_triangle(
                    &mesh.triangle_points(t),
                    tri.map(|n| v[n] - vs),
                    tri.map(|n| w[n] - ws),
                )
                .is_some()
            })
            .count()
    }

    /// Verification ladder rung 1 (polynomial exactness). Goal: affine V and r, which P1
    /// interpolates exactly, give their exact isoline crossing. Meshes: unstructured (h = 0.07)
    /// and structured (13 × 11 cells, checkerboard diagonals) on [0, 1.3] × [0, 1.1]; the crossing
    /// (0.611, 0.487) is generic (not on a vertex or edge). Tolerance 1e-9: the only error is the
    /// round-off of a 2×2 Cramer solve with O(1) condition, ~1e-16.
    #[test]
    fn affine_fields_give_the_exact_crossing() {
        let (x0, y0) = (0.611, 0.487);
        let meshes = [
            unstructured_rectangle(1.3, 1.1, 0.07).unwrap(),
            structured_rectangle(1.3, 1.1, 13, 11).unwrap(),
        ];
        for mesh in &meshes {
            let v = nodal(mesh, |x, y| 0.5 + 0.8 * (x - x0) - 0.3 * (y - y0));
            let r = nodal(mesh, |x, y| 0.2 + 0.25 * (x - x0) + 0.6 * (y - y0));
            let tips = isoline_tips(mesh, &v, &r, 0.5, 0.2);
            assert_eq!(tips.len(), 1, "{tips:?}");
            let err = dist(tips[0].position, [x0, y0]);
            let cross = 0.8 * 0.6 + 0.3 * 0.25;
            println!(
                "affine: {} triangles, error {err:.2e}, strength {:.6} (exact {cross})",
                mesh.n_triangles(),
                tips[0].strength
            );
            assert!(err <= 1e-9, "error {err:e}");
            assert!((tips[0].strength - cross).abs() < 1e-12);
            // The V–∂V/∂t definition: choose Vⁿ⁻¹ so that (Vⁿ − Vⁿ⁻¹)/Δt = r − 0.2, whose zero
            // line is that of r = 0.2: the same crossing.
            let v_prev: Vec<f64> = v
                .iter()
                .zip(&r)
                .map(|(a, b)| a - 0.01 * (b - 0.2))
                .collect();
            let mut finder = TipFinder::new();
            let tips = finder.v_dvdt(mesh, &v, &v_prev, 0.01, 0.5);
            assert_eq!(tips.len(), 1);
            assert!(dist(tips[0].position, [x0, y0]) <= 1e-9);
        }
    }

    /// The smooth test pair: a twisted ("rotating spiral") frame about (x0, y0),
    /// f = x' cos κρ² + y' sin κρ² + 2x'y', g = −x' sin κρ² + y' cos κρ² + 1.5x'² − y'²,
    /// V = ½ + ½ tanh(f/ℓ), r = 0.3 + ½ tanh(g/ℓ); V = ½ and r = 0.3 cross at (x0, y0) and
    /// nowhere else within 0.1 of it (the Jacobian of (f, g) there is the identity).
    fn spiral_fields(mesh: &Mesh, c: [f64; 2]) -> (Vec<f64>, Vec<f64>) {
        let (kappa, ell) = (6.0, 0.15);
        let fg = |x: f64, y: f64| {
            let (xp, yp) = (x - c[0], y - c[1]);
            let (s, co) = (kappa * (xp * xp + yp * yp)).sin_cos();
            let f = xp * co + yp * s + 2.0 * xp * yp;
            let g = -xp * s + yp * co + 1.5 * xp * xp - yp * yp;
            (f, g)
        };
        (
            nodal(mesh, |x, y| 0.5 + 0.5 * (fg(x, y).0 / ell).tanh()),
            nodal(mesh, |x, y| 0.3 + 0.5 * (fg(x, y).1 / ell).tanh()),
        )
    }

    fn sci(x: &[f64]) -> String {
        x.iter()
            .map(|e| format!("{e:.3e}"))
            .collect::<Vec<_>>()
            .join(", ")
    }

    use crate::analysis::convergence::loglog_slope as rate;

    /// Verification ladder rung 3 (convergence rate). Goal: the P1 isoline crossing of smooth
    /// fields converges at O(h²) (the crossing error is J⁻¹ times the P1 interpolation error at
    /// the tip, ≤ C h² |D²f|). Fields: [`spiral_fields`], crossing at 24 quasi-random centres in
    /// [0.3, 0.7]² of the unit square, so that the error is not that of one lucky position
    /// relative to the mesh. Meshes: unstructured h = 0.08 … 0.01 and structured 12² … 96²
    /// cells. Measure: RMS error over the centres; rate = log–log least-squares slope.
    /// Tolerance rate > 1.7: the theory gives 2; on unstructured meshes the local interpolation
    /// constant at each centre changes from mesh to mesh, and the RMS over 24 centres keeps that
    /// scatter to a few per cent per mesh, i.e. ±0.1 on a slope fitted over a factor 8 in h.
    #[test]
    fn smooth_fields_converge_at_second_order() {
        let centres: Vec<[f64; 2]> = (1..=24)
            .map(|k| {
                let k = k as f64;
                [
                    0.3 + 0.4 * (k * 0.618_033_988_749_895).fract(),
                    0.3 + 0.4 * (k * 0.414_213_562_373_095).fract(),
                ]
            })
            .collect();
        let rms_error = |mesh: &Mesh| {
            let mut tips = Vec::new();
            let mut s = 0.0;
            for &c in &centres {
                let (v, r) = spiral_fields(mesh, c);
                isoline_tips_into(mesh, &v, &r, 0.5, 0.3, &mut tips);
                let near: Vec<&Tip> = tips.iter().filter(|t| dist(t.position, c) < 0.1).collect();
                assert_eq!(near.len(), 1, "centre {c:?}: {near:?}");
                s += dist2(near[0].position, c);
            }
            (s / centres.len() as f64).sqrt()
        };
        let hs = [0.08, 0.04, 0.02, 0.01];
        let errs: Vec<f64> = hs
            .iter()
            .map(|&h| rms_error(&unstructured_rectangle(1.0, 1.0, h).unwrap()))
            .collect();
        let rate_u = rate(&hs, &errs);
        println!(
            "unstructured: h {hs:?} rms error {} rate {rate_u:.3}",
            sci(&errs)
        );
        let ns = [12usize, 24, 48, 96];
        let hs_s: Vec<f64> = ns.iter().map(|&n| 1.0 / n as f64).collect();
        let errs_s: Vec<f64> = ns
            .iter()
            .map(|&n| rms_error(&structured_rectangle(1.0, 1.0, n, n).unwrap()))
            .collect();
        let rate_s = rate(&hs_s, &errs_s);
        println!(
            "structured: n {ns:?} rms error {} rate {rate_s:.3}",
            sci(&errs_s)
        );
        assert!(rate_u > 1.7 && rate_s > 1.7, "rates {rate_u} {rate_s}");
        assert!(errs[3] < 1e-3 && errs_s[3] < 1e-3);
    }

    /// Goal: several tips are all found, and a crossing on a shared vertex or edge, which each
    /// touching triangle finds, is reported once. Structured 20 × 20 mesh of the unit square:
    /// V = ½ + (x − ½) has its isoline on the mesh line x = ½, r = (x−½)² + (y−½)² − 1/16 is zero
    /// at the vertices (½, ¼) and (½, ¾): P1 reproduces both crossings exactly. Then affine
    /// crossings placed on a vertex and on an interior edge midpoint of an unstructured mesh, and
    /// the circle case there (generic positions, error O(h²)).
    #[test]
    fn separated_tips_are_found_once_each() {
        let mesh = structured_rectangle(1.0, 1.0, 20, 20).unwrap();
        let v = nodal(&mesh, |x, _| 0.5 + (x - 0.5));
        let r = nodal(&mesh, |x, y| (x - 0.5).powi(2) + (y - 0.5).powi(2) - 0.0625);
        let raw = raw_crossings(&mesh, &v, &r, 0.5, 0.0);
        let mut tips = isoline_tips(&mesh, &v, &r, 0.5, 0.0);
        tips.sort_by(|a, b| a.position[1].total_cmp(&b.position[1]));
        println!(
            "structured vertices: {raw} raw crossings -> {} tips {tips:?}",
            tips.len()
        );
        assert!(raw > 2, "the case must exercise the merge");
        assert_eq!(tips.len(), 2);
        assert!(dist(tips[0].position, [0.5, 0.25]) < 1e-12);
        assert!(dist(tips[1].position, [0.5, 0.75]) < 1e-12);
        // An edge midpoint of the structured mesh: x = ½ is a mesh line, y = 0.275 halfway
        // between two vertices.
        let w = nodal(&mesh, |_, y| y - 0.275);
        let raw = raw_crossings(&mesh, &v, &w, 0.5, 0.0);
        let tips = isoline_tips(&mesh, &v, &w, 0.5, 0.0);
        println!(
            "structured edge: {raw} raw crossings -> {} tips",
            tips.len()
        );
        assert!(raw >= 2);
        assert_eq!(tips.len(), 1);
        assert!(dist(tips[0].position, [0.5, 0.275]) < 1e-12);

        let mesh = unstructured_rectangle(1.0, 1.0, 0.05).unwrap();
        let h = mesh.quality().h_max;
        // The node nearest the centre, and an edge of the triangle nearest the centre.
        let node = (0..mesh.n_nodes())
            .min_by(|&a, &b| {
                dist(mesh.points[a], [0.5; 2]).total_cmp(&dist(mesh.points[b], [0.5; 2]))
            })
            .unwrap();
        let tri = mesh.triangles[(0..mesh.n_triangles())
            .min_by(|&a, &b| {
                let (ca, cb) = (
                    centroid(&mesh.triangle_points(a)),
                    centroid(&mesh.triangle_points(b)),
                );
                dist(ca, [0.3; 2]).total_cmp(&dist(cb, [0.3; 2]))
            })
            .unwrap()];
        let (pa, pb) = (mesh.points[tri[0]], mesh.points[tri[1]]);
        let mid = [0.5 * (pa[0] + pb[0]), 0.5 * (pa[1] + pb[1])];
        for (what, c) in [("vertex", mesh.points[node]), ("edge midpoint", mid)] {
            let v = nodal(&mesh, |x, y| 0.5 + 0.7 * (x - c[0]) + 0.2 * (y - c[1]));
            let r = nodal(&mesh, |x, y| 0.3 - 0.1 * (x - c[0]) + 0.9 * (y - c[1]));
            let raw = raw_crossings(&mesh, &v, &r, 0.5, 0.3);
            let tips = isoline_tips(&mesh, &v, &r, 0.5, 0.3);
            let err = dist(tips[0].position, c);
            println!(
                "unstructured {what}: {raw} raw crossings -> {} tips, error {err:.1e}",
                tips.len()
            );
            assert!(raw >= 2, "{what}: the case must exercise the merge");
            assert_eq!(tips.len(), 1, "{what}: {tips:?}");
            assert!(err < 1e-12);
        }
        let v = nodal(&mesh, |x, _| 0.5 + (x - 0.5));
        let tips = isoline_tips(
            &mesh,
            &v,
            &nodal(&mesh, |x, y| (x - 0.5).powi(2) + (y - 0.5).powi(2) - 0.0625),
            0.5,
            0.0,
        );
        assert_eq!(tips.len(), 2, "{tips:?}");
        for truth in [[0.5, 0.25], [0.5, 0.75]] {
            let e = tips
                .iter()
                .map(|t| dist(t.position, truth))
                .fold(f64::INFINITY, f64::min);
            println!(
                "unstructured circle: tip near {truth:?} error {e:.2e} (h_max² = {:.2e})",
                h * h
            );
            assert!(e < h * h, "error {e} vs h² {}", h * h);
        }
        // NaN values and constant fields yield nothing, never a NaN tip.
        let mut bad = v.clone();
        bad.iter_mut().for_each(|x| *x = f64::NAN);
        assert!(isoline_tips(&mesh, &bad, &v, 0.5, 0.5).is_empty());
        assert!(isoline_tips(&mesh, &vec![0.5; mesh.n_nodes()], &v, 0.5, 0.5).is_empty());
        assert!(
            isoline_tips(&mesh, &v, &v, 0.5, 0.5).is_empty(),
            "parallel isolines"
        );
    }

    /// Goal: the paper's max-|∇r| tip lands within one element diameter of the true maximum.
    /// Field r = x' exp(−ρ²/2s²), s = 0.15, about (x0, y0) = (0.437, 0.561): |∇r| = 1 at the
    /// centre and < 1 elsewhere (|∇r|² = e^{−u}(1 − 2ξ² + ξ²u) with u = ρ²/s², ξ = x'/s, whose
    /// maximum over u > 0 is e^{−3}·4 ≈ 0.2 away from the centre). Tolerance one diameter
    /// (h_max): the tip is a centroid, and near the peak |∇r| falls by only O(h²/s²) per element
    /// while the P1 gradient error is of the same order.
    #[test]
    fn gradient_maximum_is_within_one_element() {
        let c = [0.437, 0.561];
        let s = 0.15;
        let field = |x: f64, y: f64| {
            let (xp, yp) = (x - c[0], y - c[1]);
            xp * (-(xp * xp + yp * yp) / (2.0 * s * s)).exp()
        };
        for mesh in [
            unstructured_rectangle(1.0, 1.0, 0.02).unwrap(),
            structured_rectangle(1.0, 1.0, 50, 50).unwrap(),
        ] {
            let h = mesh.quality().h_max;
            let mut r = nodal(&mesh, field);
            let tip = gradient_max_tip(&mesh, &r).unwrap();
            let err = dist(tip.position, c);
            println!(
                "gradient max: h_max {h:.4}, distance {err:.4} = {:.2} h, |∇r| {:.5}",
                err / h,
                tip.strength
            );
            assert!(err <= h, "distance {err} > h_max {h}");
            assert!((tip.strength - 1.0).abs() < 0.01);
            // A NaN far away changes nothing; an all-NaN field gives no tip.
            r[0] = f64::NAN;
            assert_eq!(gradient_max_tip(&mesh, &r), Some(tip));
            r.iter_mut().for_each(|x| *x = f64::NAN);
            assert_eq!(gradient_max_tip(&mesh, &r), None);
            assert_eq!(gradient_max_tip(&mesh, &vec![0.3; mesh.n_nodes()]), None);
        }
        // Tie-break: r = x on the 1 × 1 structured mesh, both triangles have ∇r = (1, 0) exactly.
        let mesh = structured_rectangle(1.0, 1.0, 1, 1).unwrap();
        assert_eq!(
            gradient_max_tip(&mesh, &nodal(&mesh, |x, _| x))
                .unwrap()
                .triangle,
            0
        );
    }

    /// Deterministic pseudo-noise in [−1, 1] (a 64-bit LCG, top 53 bits).
    struct Noise(u64);
    impl Noise {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            2.0 * (self.0 >> 11) as f64 / (1u64 << 53) as f64 - 1.0
        }
    }

    /// Goal: the trajectory statistics recover a drifting circular tip path. Path:
    /// x(t) = c0 + vd t + R (cos 2πt/T, ±sin 2πt/T) with c0 = (3, −1), R = 2, T = 10,
    /// vd = (0.03, −0.02), sampled every 0.1 over 4.6 periods, plus uniform noise of amplitude
    /// 0.02 (1 % of R) per coordinate. Tolerances: period 0.1 % and radius 0.2 % (the LS slope and
    /// the mean use ~460 samples, so the noise contributes ~1e-4 relative); centre 5e-3 (each
    /// per-rotation centre averages ~100 samples, noise ~0.02/√100 = 2e-3, and the centre is the
    /// mean of 4); drift 2 % of |vd| = 7e-4 (a slope through 4 centres with ~2e-3 noise spread
    /// over 30 time units: ~1e-4, plus the bias of the piecewise-linear path average).
    #[test]
    fn trajectory_stats_recover_a_drifting_circle() {
        let (c0, radius, period, vd) = ([3.0, -1.0], 2.0, 10.0, [0.03, -0.02]);
        for sense in [1.0, -1.0] {
            let mut noise = Noise(12345);
            let samples: Trajectory = (0..=460)
                .map(|i| {
                    let t = 0.1 * i as f64 + 0.7;
                    let a = TAU * t / period;
                    let x = c0[0] + vd[0] * t + radius * a.cos() + 0.02 * noise.next();
                    let y = c0[1] + vd[1] * t + sense * radius * a.sin() + 0.02 * noise.next();
                    (t, [x, y])
                })
                .collect();
            let s = trajectory_stats(&samples).unwrap();
            let truth = [c0[0] + vd[0] * s.centre_time, c0[1] + vd[1] * s.centre_time];
            let (e_t, e_r) = (
                (s.period - period).abs() / period,
                (s.core_radius - radius).abs() / radius,
            );
            let e_c = dist(s.core_centre, truth);
            let e_v = dist(s.drift_velocity, vd) / vd[0].hypot(vd[1]);
            println!(
                "sense {sense}: period {:.5} (rel err {e_t:.1e}), radius {:.5} (rel err {e_r:.1e}), centre err {e_c:.1e}, drift {:?} speed {:.5} (rel err {e_v:.1e}), rotations {}, turns {:.3}, radius std {:.4}",
                s.period, s.core_radius, s.drift_velocity, s.drift_speed, s.rotations, s.turns, s.radius_std
            );
            assert!(e_t < 1e-3 && e_r < 2e-3 && e_c < 5e-3 && e_v < 2e-2);
            assert_eq!(s.rotations, 4);
            assert!((s.turns - 4.6).abs() < 0.01);
            assert_eq!(s.angular_velocity.signum(), sense);
        }
        // Too short: 1.5 turns, 2 samples, unsorted times, NaN.
        let circle = |n: usize, dt: f64| -> Trajectory {
            (0..n)
                .map(|i| {
                    (
                        i as f64 * dt,
                        [(i as f64 * dt).cos(), (i as f64 * dt).sin()],
                    )
                })
                .collect()
        };
        let short = circle(95, 0.1);
        assert!(
            matches!(trajectory_stats(&short), Err(TrajectoryError::TooFewRotations { turns }) if turns < 2.0)
        );
        assert_eq!(
            trajectory_stats(&short[..2]),
            Err(TrajectoryError::TooShort { samples: 2 })
        );
        let mut bad = circle(200, 0.1);
        bad[5].0 = bad[4].0;
        assert_eq!(
            trajectory_stats(&bad),
            Err(TrajectoryError::NotIncreasing { index: 5 })
        );
        bad[5] = (0.5, [f64::NAN, 0.0]);
        assert_eq!(
            trajectory_stats(&bad),
            Err(TrajectoryError::NonFinite { index: 5 })
        );
        assert!(trajectory_stats(&circle(200, 0.1)).is_ok());
    }

    /// Goal: the one-period sliding average measures period and drift of a tip that drifts too
    /// far for whole rotations about its mean: the drifting circle of the test above with 1.6
    /// turns only and a drift of 0.15 per time unit (a quarter of the tip speed R·2π/T = 1.26).
    /// Tolerances: period 0.2 % (the polar angle about the fitted drift line, noise 0.02/R =
    /// 0.01 rad per sample on 160 samples, plus the error of the fitted line); drift 2 % (a
    /// slope of one-period averages spread over 6 time units, noise ~2e-3/√100 per average).
    /// On the 4.6-turn series it agrees with [`trajectory_stats`] to 1e-3 in period and 2 % in
    /// drift. Fewer than 1.25 turns is an error.
    #[test]
    fn sliding_drift_measures_a_fast_drifting_tip() {
        let (radius, period) = (2.0, 10.0);
        let path = |vd: [f64; 2], n: usize, sense: f64| -> Trajectory {
            let mut noise = Noise(777);
            (0..=n)
                .map(|i| {
                    let t = 0.1 * i as f64 + 0.3;
                    let a = TAU * t / period;
                    (
                        t,
                        [
                            1.0 + vd[0] * t + radius * a.cos() + 0.02 * noise.next(),
                            2.0 + vd[1] * t + sense * radius * a.sin() + 0.02 * noise.next(),
                        ],
                    )
                })
                .collect()
        };
        for sense in [1.0, -1.0] {
            let vd = [0.12, -0.09];
            let fast = path(vd, 160, sense);
            let s = sliding_drift(&fast).unwrap();
            let e_t = (s.period - period).abs() / period;
            let e_v = dist(s.drift_velocity, vd) / vd[0].hypot(vd[1]);
            println!(
                "sliding, sense {sense}: period {:.4} (rel err {e_t:.1e}), drift {:?} (rel err {e_v:.1e}), turns {:.3}, windows {}",
                s.period, s.drift_velocity, s.turns, s.windows
            );
            assert!(e_t < 2e-3 && e_v < 2e-2, "{s:?}");
            assert!(matches!(
                trajectory_stats(&fast),
                Err(TrajectoryError::TooFewRotations { .. })
            ));
            let slow = path([0.03, -0.02], 460, sense);
            let (a, b) = (
                sliding_drift(&slow).unwrap(),
                trajectory_stats(&slow).unwrap(),
            );
            let e_p = (a.period - b.period).abs() / b.period;
            let e_d = dist(a.drift_velocity, b.drift_velocity) / b.drift_speed;
            println!(
                "sliding vs whole rotations: period {:.5} / {:.5}, drift {:?} / {:?}",
                a.period, b.period, a.drift_velocity, b.drift_velocity
            );
            assert!(e_p < 1e-3 && e_d < 2e-2);
        }
        let short = path([0.1, 0.0], 110, 1.0);
        assert!(matches!(
            sliding_drift(&short),
            Err(TrajectoryError::TooFewHeadingTurns { turns }) if turns < 1.25
        ));
        assert_eq!(
            sliding_drift(&short[..2]),
            Err(TrajectoryError::TooShort { samples: 2 })
        );
    }

    /// Goal: two tips circling far apart stay on two tracks; a tip that vanishes starts a new
    /// track when it comes back; nearest-first greedy assignment.
    #[test]
    fn linker_follows_two_tips() {
        let frames: Vec<(f64, Vec<[f64; 2]>)> = (0..50)
            .map(|i| {
                let t = i as f64 * 0.1;
                let a = [1.0 + 0.3 * t.cos(), 1.0 + 0.3 * t.sin()];
                let b = [4.0 + 0.3 * (-t).cos(), 1.0 + 0.3 * (-t).sin()];
                // b listed first on odd frames; a missing in frames 20 and 21.
                let tips = match i {
                    20 | 21 => vec![b],
                    _ if i % 2 == 1 => vec![b, a],
                    _ => vec![a, b],
                };
                (t, tips)
            })
            .collect();
        let tracks = link_tips(&frames, 0.2, 0);
        let lengths: Vec<usize> = tracks.iter().map(Vec::len).collect();
        println!("linker: track lengths {lengths:?}");
        assert_eq!(lengths, vec![20, 50, 28]);
        // Allowing a gap of 2 frames, a's track survives its absence: two tracks of 48 and 50.
        let gapped: Vec<usize> = link_tips(&frames, 0.2, 2).iter().map(Vec::len).collect();
        assert_eq!(gapped, vec![48, 50]);
        // A single tip that jumps away for one frame (the max-|grad r| tip at a wave
        // collision) and comes back: with a gap of 1 one long track and a singleton.
        let single: Vec<(f64, Vec<[f64; 2]>)> = (0..10)
            .map(|i| {
                (
                    i as f64,
                    vec![if i == 4 {
                        [9.0, 9.0]
                    } else {
                        [0.01 * i as f64, 0.0]
                    }],
                )
            })
            .collect();
        let l: Vec<usize> = link_tips(&single, 0.5, 1).iter().map(Vec::len).collect();
        assert_eq!(l, vec![9, 1]);
        let l: Vec<usize> = link_tips(&single, 0.5, 0).iter().map(Vec::len).collect();
        assert_eq!(l, vec![4, 1, 5]);
        for track in &tracks {
            let x0 = track[0].1[0];
            assert!(
                track.iter().all(|s| (s.1[0] - x0).abs() < 0.7),
                "a track jumped between tips"
            );
            assert!(track.windows(2).all(|w| w[1].0 > w[0].0));
        }
        // Greedy nearest-first: the closer pair wins even when listed second.
        let mut linker = TipLinker::new(1.0);
        linker.push(0.0, &[[0.0, 0.0], [0.5, 0.0]]);
        linker.push(1.0, &[[0.45, 0.0]]);
        assert_eq!(linker.tracks()[1].len(), 2);
        assert_eq!(linker.tracks()[0].len(), 1);
    }
}
