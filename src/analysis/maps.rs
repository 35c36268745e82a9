//! The maps of electrophysiology, per beat and per node: local activation time, repolarisation
//! time, action potential duration, diastolic interval and the local conduction-velocity vector.
//!
//! * **Beats** ([`BeatTracker`]). The k-th beat of a node begins at the k-th upward crossing of
//!   the activation threshold V* (its activation time, interpolated linearly between the two
//!   steps that bracket it, the rule of [`super::ActivationTimes`]; a node at or above V* at the
//!   start is activated then). It ends at the first downward crossing of the repolarisation
//!   level V_rest + (1 − x)(V_peak − V_rest), x the repolarisation fraction (0.9: APD90) and
//!   V_peak the largest V since the activation, known when V falls: the level of
//!   [`super::action_potential`]. A node that reactivates before it repolarises leaves that
//!   beat without a repolarisation time. A notch that dips below the level (possible for small
//!   x in a spike-and-dome action potential) ends the beat there.
//! * **APD** = repolarisation − activation time of a beat, the tissue convention (the
//!   activation time marks the upstroke). `mefsim cell`'s APD starts at the upward crossing of
//!   the repolarisation level instead: for a level below V* (APD90 with V* = 0.5) that one is
//!   longer by the upstroke's rise from the level to V*. The
//!   **diastolic interval** of beat k ≥ 2 is its activation time minus the repolarisation time
//!   of beat k − 1.
//! * **CV vectors** from the activation-time field T(x) of one beat, x each node's position at
//!   its activation (the deformed body in an electromechanics run): the speed is 1/|∇T| along
//!   ∇T, c = ∇T / |∇T|².
//!   * per element: ∇T of the P1 interpolant (exact for a linear field);
//!   * per node: the least-squares plane T_i + g·(x_j − x_i) through the node and its
//!     neighbours (the nodes it shares an element with) that have a time in the beat; the
//!     neighbours whose residual exceeds three times the median absolute residual and 1 % of
//!     the patch's time span are dropped and the plane fitted again (outliers: a colliding front,
//!     a breakthrough, a node of another wave). Exact for a linear field; a node with fewer
//!     than two usable neighbours, or a singular fit, has no vector.
//! * **Statistics** ([`Statistics`]) of a field's finite values, and the speed
//!   [`Histogram`].

use crate::fem::p1::P1Triangle;
use serde::Serialize;

/// One beat at every node: NaN where the node did not reach that part of the beat.
#[derive(Debug, Clone, PartialEq)]
pub struct BeatLayer {
    /// Activation time.
    pub activation: Vec<f64>,
    /// Repolarisation time.
    pub repolarisation: Vec<f64>,
    /// The node's position at its activation.
    pub position: Vec<[f64; 2]>,
}

impl BeatLayer {
    fn new(n: usize) -> Self {
        Self {
            activation: vec![f64::NAN; n],
            repolarisation: vec![f64::NAN; n],
            position: vec![[f64::NAN; 2]; n],
        }
    }

    /// APD per node (NaN where either time is missing).
    pub fn apd(&self) -> Vec<f64> {
        self.repolarisation
            .iter()
            .zip(&self.activation)
            .map(|(r, a)| r - a)
            .collect()
    }

    /// The diastolic interval before this beat, after `previous` (NaN without both times).
    pub fn diastolic_interval(&self, previous: Option<&BeatLayer>) -> Vec<f64> {
        match previous {
            Some(p) => self
                .activation
                .iter()
                .zip(&p.repolarisation)
                .map(|(a, r)| a - r)
                .collect(),
            None => vec![f64::NAN; self.activation.len()],
        }
    }
}

/// The rules of [`BeatTracker`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeatRules {
    /// Activation threshold V*.
    pub threshold: f64,
    /// Repolarisation fraction x in (0, 1) (0.9: APD90).
    pub repolarisation: f64,
    /// The model's resting potential V_rest.
    pub rest: f64,
    /// Beats recorded per node; later ones are counted, not stored.
    pub max_beats: usize,
}

/// Beats per node, updated once per time step.
#[derive(Debug, Clone, PartialEq)]
pub struct BeatTracker {
    rules: BeatRules,
    previous: Vec<f64>,
    /// Largest V of the open beat; NaN when no beat is open.
    peak: Vec<f64>,
    /// Beats begun per node.
    count: Vec<u32>,
    layers: Vec<BeatLayer>,
}

/// The saved state of a [`BeatTracker`] (a checkpoint's section).
#[derive(Debug, Clone, PartialEq)]
pub struct BeatTrackerParts {
    /// V at the last update.
    pub previous: Vec<f64>,
    /// Peak of the open beat, NaN when none.
    pub peak: Vec<f64>,
    /// Beats begun per node.
    pub count: Vec<u32>,
    /// The recorded beats.
    pub layers: Vec<BeatLayer>,
}

impl BeatTracker {
    /// Starts at time `t0` from the values `v0`; nodes at or above V* begin their first beat
    /// at `t0`, at `positions`.
    pub fn new(rules: BeatRules, t0: f64, v0: &[f64], positions: &[[f64; 2]]) -> Self {
        let n = v0.len();
        let mut tracker = Self {
            rules,
            previous: v0.to_vec(),
            peak: vec![f64::NAN; n],
            count: vec![0; n],
            layers: Vec::new(),
        };
        for i in 0..n {
            if v0[i] >= rules.threshold {
                tracker.begin_beat(i, t0, v0[i], positions[i]);
            }
        }
        tracker
    }

    /// From a checkpoint's parts.
    pub fn from_parts(rules: BeatRules, parts: BeatTrackerParts) -> Self {
        Self {
            rules,
            previous: parts.previous,
            peak: parts.peak,
            count: parts.count,
            layers: parts.layers,
        }
    }

    /// V at the last update (saved state).
    pub fn previous(&self) -> &[f64] {
        &self.previous
    }

    /// The peak of each node's open beat, NaN when none (saved state).
    pub fn peaks(&self) -> &[f64] {
        &self.peak
    }

    /// Beats begun per node (saved state).
    pub fn counts(&self) -> &[u32] {
        &self.count
    }

    /// The rules.
    pub fn rules(&self) -> BeatRules {
        self.rules
    }

    /// The recorded beats, first first.
    pub fn layers(&self) -> &[BeatLayer] {
        &self.layers
    }

    /// The most beats any node began (also those beyond `max_beats`).
    pub fn most_beats(&self) -> u32 {
        self.count.iter().copied().max().unwrap_or(0)
    }

    fn begin_beat(&mut self, i: usize, t: f64, v: f64, position: [f64; 2]) {
        let k = self.count[i] as usize;
        self.count[i] += 1;
        self.peak[i] = v;
        if k >= self.rules.max_beats {
            return;
        }
        if k == self.layers.len() {
            // A new beat's layer: once per beat of the run, not per step.
            self.layers.push(BeatLayer::new(self.previous.len()));
        }
        self.layers[k].activation[i] = t;
        self.layers[k].position[i] = position;
    }

    /// Records the step from `t_prev` to `t_next` with the new values `v`, the nodes at
    /// `positions`.
    pub fn update(&mut self, t_prev: f64, t_next: f64, v: &[f64], positions: &[[f64; 2]]) {
        let BeatRules {
            threshold: th,
            repolarisation: x,
            rest,
            max_beats,
        } = self.rules;
        let at = |a: f64, b: f64, level: f64| t_prev + (t_next - t_prev) * (level - a) / (b - a);
        for (i, &now) in v.iter().enumerate() {
            let before = self.previous[i];
            self.previous[i] = now;
            if before < th && now >= th {
                self.begin_beat(i, at(before, now, th), now, positions[i]);
                continue;
            }
            let peak = self.peak[i];
            if peak.is_nan() {
                continue;
            }
            let peak = peak.max(now);
            self.peak[i] = peak;
            let level = rest + (1.0 - x) * (peak - rest);
            if before >= level && now < level {
                self.peak[i] = f64::NAN;
                let k = self.count[i] as usize - 1;
                if k < max_beats {
                    self.layers[k].repolarisation[i] = at(before, now, level);
                }
            }
        }
    }
}

/// Per element: ∇T of the P1 interpolant of the times `t` at the nodes' `positions`, as the
/// vector c = ∇T/|∇T|²; NaN where a time is missing, the element is degenerate or ∇T = 0.
pub fn element_cv(positions: &[[f64; 2]], triangles: &[[usize; 3]], t: &[f64]) -> Vec<[f64; 2]> {
    triangles
        .iter()
        .map(|tri| {
            let g = P1Triangle::new(&tri.map(|k| positions[k])).gradients;
            let [t0, t1, t2] = tri.map(|k| t[k]);
            // ∇T = ∇λ₁ (t₁ − t₀) + ∇λ₂ (t₂ − t₀) (Σ∇λᵢ = 0): exactly zero for a uniform T.
            let grad = g[1] * (t1 - t0) + g[2] * (t2 - t0);
            velocity_of_gradient([grad.x, grad.y])
        })
        .collect()
}

/// c = g/|g|², NaN for a zero or non-finite gradient.
fn velocity_of_gradient(g: [f64; 2]) -> [f64; 2] {
    let n2 = g[0] * g[0] + g[1] * g[1];
    if n2 > 0.0 && n2.is_finite() {
        [g[0] / n2, g[1] / n2]
    } else {
        [f64::NAN; 2]
    }
}

/// The nodes each node shares an element with (itself excluded), sorted.
pub fn node_neighbours(n: usize, triangles: &[[usize; 3]]) -> Vec<Vec<usize>> {
    let mut out = vec![Vec::new(); n];
    for tri in triangles {
        for a in 0..3 {
            for b in 0..3 {
                if a != b {
                    out[tri[a]].push(tri[b]);
                }
            }
        }
    }
    for list in &mut out {
        list.sort_unstable();
        list.dedup();
    }
    out
}

/// The least-squares gradient through node `i` from the neighbours `use_j`: solves the 2×2
/// normal equations; None if singular.
fn plane_gradient(
    i: usize,
    use_j: &[usize],
    positions: &[[f64; 2]],
    t: &[f64],
) -> Option<[f64; 2]> {
    let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for &j in use_j {
        let dx = positions[j][0] - positions[i][0];
        let dy = positions[j][1] - positions[i][1];
        let dt = t[j] - t[i];
        a11 += dx * dx;
        a12 += dx * dy;
        a22 += dy * dy;
        b1 += dx * dt;
        b2 += dy * dt;
    }
    let det = a11 * a22 - a12 * a12;
    // Collinear neighbours: the determinant vanishes relative to the squared lengths.
    if use_j.len() < 2 || !(det > 1e-12 * (a11 + a22) * (a11 + a22)) {
        return None;
    }
    Some([(a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det])
}

/// Per node: the least-squares CV vector with outlier rejection (see the module
/// documentation); NaN where there is none.
pub fn nodal_cv(positions: &[[f64; 2]], neighbours: &[Vec<usize>], t: &[f64]) -> Vec<[f64; 2]> {
    let mut used = Vec::new();
    let mut residual = Vec::new();
    (0..t.len())
        .map(|i| {
            if t[i].is_nan() {
                return [f64::NAN; 2];
            }
            used.clear();
            used.extend(neighbours[i].iter().copied().filter(|&j| !t[j].is_nan()));
            let Some(g) = plane_gradient(i, &used, positions, t) else {
                return [f64::NAN; 2];
            };
            let fit = |j: usize| {
                let d = [
                    positions[j][0] - positions[i][0],
                    positions[j][1] - positions[i][1],
                ];
                (t[j] - t[i] - g[0] * d[0] - g[1] * d[1]).abs()
            };
            residual.clear();
            residual.extend(used.iter().map(|&j| fit(j)));
            let span = used
                .iter()
                .map(|&j| (t[j] - t[i]).abs())
                .fold(0.0, f64::max);
            let limit = (3.0 * median(&mut residual)).max(0.01 * span);
            let before = used.len();
            used.retain(|&j| fit(j) <= limit);
            if used.len() == before {
                return velocity_of_gradient(g);
            }
            plane_gradient(i, &used, positions, t).map_or([f64::NAN; 2], velocity_of_gradient)
        })
        .collect()
}

/// The median of `v` (reorders it); NaN if empty.
fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_unstable_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}

/// Summary statistics of a field's finite values (all NaN, and `count = 0`, without any).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Statistics {
    /// Number of finite values.
    pub count: usize,
    /// Mean.
    pub mean: f64,
    /// Standard deviation (population).
    pub std: f64,
    /// Smallest value.
    pub min: f64,
    /// 5th percentile.
    pub p5: f64,
    /// Median.
    pub median: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Largest value.
    pub max: f64,
}

/// The `q`-quantile of sorted values, linearly interpolated between order statistics.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let pos = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    sorted[lo] + (pos - lo as f64) * (sorted[hi] - sorted[lo])
}

impl Statistics {
    /// Of the finite entries of `values`.
    pub fn of(values: &[f64]) -> Self {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            let nan = f64::NAN;
            return Self {
                count: 0,
                mean: nan,
                std: nan,
                min: nan,
                p5: nan,
                median: nan,
                p95: nan,
                max: nan,
            };
        }
        v.sort_unstable_by(f64::total_cmp);
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n;
        Self {
            count: v.len(),
            mean,
            std: var.sqrt(),
            min: v[0],
            p5: quantile(&v, 0.05),
            median: quantile(&v, 0.5),
            p95: quantile(&v, 0.95),
            max: v[v.len() - 1],
        }
    }
}

/// A histogram of finite values over `[0, upper)` in equal bins, with the values at or above
/// `upper` counted apart.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Histogram {
    /// Bin edges (`bins + 1`).
    pub edges: Vec<f64>,
    /// Count per bin.
    pub counts: Vec<usize>,
    /// Values ≥ the last edge.
    pub above: usize,
}

impl Histogram {
    /// `bins` bins over [0, upper); with `upper` not positive and finite, one bin [0, 1).
    pub fn of(values: &[f64], bins: usize, upper: f64) -> Self {
        let (bins, upper) = if upper > 0.0 && upper.is_finite() {
            (bins.max(1), upper)
        } else {
            (1, 1.0)
        };
        let width = upper / bins as f64;
        let mut counts = vec![0; bins];
        let mut above = 0;
        for &x in values.iter().filter(|x| x.is_finite()) {
            if x >= upper {
                above += 1;
            } else {
                counts[((x / width) as usize).min(bins - 1)] += 1;
            }
        }
        Self {
            edges: (0..=bins).map(|k| k as f64 * width).collect(),
            counts,
            above,
        }
    }
}

/// The segments of the isoline `values = level` of a P1 field, one per element it crosses
/// (elements with a missing value are skipped).
pub fn isoline_segments(
    points: &[[f64; 2]],
    triangles: &[[usize; 3]],
    values: &[f64],
    level: f64,
) -> Vec<[[f64; 2]; 2]> {
    let mut out = Vec::new();
    for tri in triangles {
        let v = tri.map(|k| values[k] - level);
        if v.iter().any(|x| x.is_nan()) {
            continue;
        }
        let mut ends = [[0.0; 2]; 2];
        let mut found = 0;
        for (a, b) in [(0, 1), (1, 2), (2, 0)] {
            // Half-open test: a vertex exactly on the level belongs to one side only.
            if (v[a] < 0.0) != (v[b] < 0.0) && found < 2 {
                let s = v[a] / (v[a] - v[b]);
                let (p, q) = (points[tri[a]], points[tri[b]]);
                ends[found] = [p[0] + s * (q[0] - p[0]), p[1] + s * (q[1] - p[1])];
                found += 1;
            }
        }
        if found == 2 {
            out.push(ends);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::generate::{structured_rectangle, unstructured_rectangle};

    fn linear_times(points: &[[f64; 2]]) -> Vec<f64> {
        points
            .iter()
            .map(|p| 3.0 + 0.8 * p[0] - 0.3 * p[1])
            .collect()
    }

    #[test]
    fn the_cv_of_a_linear_activation_field_is_exact_to_round_off() {
        // T = 3 + 0.8 x − 0.3 y: ∇T = (0.8, −0.3), c = ∇T/|∇T|² at every node and element.
        let mesh = unstructured_rectangle(10.0, 6.0, 1.0).unwrap();
        let t = linear_times(&mesh.points);
        let exact = [0.8 / 0.73, -0.3 / 0.73];
        let nb = node_neighbours(mesh.n_nodes(), &mesh.triangles);
        let worst = |cv: &[[f64; 2]]| {
            cv.iter()
                .map(|c| (c[0] - exact[0]).abs().max((c[1] - exact[1]).abs()))
                .fold(0.0, f64::max)
        };
        // Round-off of times of size 10 differenced over lengths of 1: ~1e-14.
        assert!(worst(&element_cv(&mesh.points, &mesh.triangles, &t)) < 1e-12);
        assert!(worst(&nodal_cv(&mesh.points, &nb, &t)) < 1e-12);
    }

    #[test]
    fn an_outlier_neighbour_is_rejected() {
        let mesh = structured_rectangle(4.0, 4.0, 4, 4).unwrap();
        let mut t = linear_times(&mesh.points);
        let centre = mesh
            .points
            .iter()
            .position(|p| (p[0] - 2.0).abs() < 1e-12 && (p[1] - 2.0).abs() < 1e-12)
            .unwrap();
        let nb = node_neighbours(mesh.n_nodes(), &mesh.triangles);
        let bad = nb[centre][0];
        t[bad] += 50.0;
        let cv = nodal_cv(&mesh.points, &nb, &t);
        let exact = [0.8 / 0.73, -0.3 / 0.73];
        // The centre's other neighbours are exact: the refit is exact to round-off.
        assert!((cv[centre][0] - exact[0]).abs() < 1e-12, "{:?}", cv[centre]);
        assert!((cv[centre][1] - exact[1]).abs() < 1e-12, "{:?}", cv[centre]);
    }

    #[test]
    fn beats_have_their_activation_repolarisation_and_intervals() {
        // One node driven by two trapezoids: rise over [1, 2] to 1, plateau, fall over [10, 12];
        // again from 20. APD90 (level 0.1): 11.8 − 1.5 at V* = 0.5; DI = 21.5 − 11.8.
        let rules = BeatRules {
            threshold: 0.5,
            repolarisation: 0.9,
            rest: 0.0,
            max_beats: 8,
        };
        let shape = |t: f64| {
            let s = t % 20.0;
            if s < 1.0 {
                0.0
            } else if s < 2.0 {
                s - 1.0
            } else if s < 10.0 {
                1.0
            } else {
                (1.0 - (s - 10.0) / 2.0).max(0.0)
            }
        };
        let p = [[0.0, 0.0]];
        let mut tr = BeatTracker::new(rules, 0.0, &[0.0], &p);
        for k in 0..400 {
            let (a, b) = (f64::from(k) * 0.1, f64::from(k + 1) * 0.1);
            tr.update(a, b, &[shape(b)], &p);
        }
        let l = tr.layers();
        assert_eq!(l.len(), 2);
        assert!((l[0].activation[0] - 1.5).abs() < 1e-9);
        assert!((l[0].apd()[0] - 10.3).abs() < 1e-9, "{:?}", l[0].apd());
        assert!((l[1].activation[0] - 21.5).abs() < 1e-9);
        assert!((l[1].diastolic_interval(Some(&l[0]))[0] - 9.7).abs() < 1e-9);
        assert!(l[0].diastolic_interval(None)[0].is_nan());
    }

    #[test]
    fn statistics_and_histogram_of_known_values() {
        let v = [1.0, 2.0, 3.0, 4.0, f64::NAN];
        let s = Statistics::of(&v);
        assert_eq!(
            (s.count, s.mean, s.median, s.min, s.max),
            (4, 2.5, 2.5, 1.0, 4.0)
        );
        assert!((s.p5 - 1.15).abs() < 1e-12);
        let h = Histogram::of(&v, 2, 4.0);
        assert_eq!((h.counts.clone(), h.above), (vec![1, 2], 1));
        assert_eq!(Statistics::of(&[f64::NAN]).count, 0);
    }

    #[test]
    fn an_isoline_of_a_linear_field_lies_on_its_line() {
        let mesh = structured_rectangle(4.0, 4.0, 4, 4).unwrap();
        let t: Vec<f64> = mesh.points.iter().map(|p| p[0] + p[1]).collect();
        let segs = isoline_segments(&mesh.points, &mesh.triangles, &t, 3.3);
        assert!(!segs.is_empty());
        for s in segs {
            for p in s {
                assert!((p[0] + p[1] - 3.3).abs() < 1e-12);
            }
        }
    }
}
