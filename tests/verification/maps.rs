//! The per-beat maps (`analysis::maps`): the CV-vector estimators under mesh refinement, a
//! planar wave's uniform APD and CV, and the CV field of the target pattern on the stretched
//! slab against its probe-pair CVs.

use mefsim::analysis::maps::{element_cv, nodal_cv, node_neighbours, BeatRules, BeatTracker};
use mefsim::io::config::Scenario;
use mefsim::mesh::{unstructured_rectangle, Mesh, PointLocator};
use mefsim::sim::scenario::build_simulation;
use mefsim::sim::Simulation;

/// The activation field of a point source at `s` outside [0, 10]², spreading at speed 1:
/// T = |x − s|, c = (x − s)/|x − s|.
const SOURCE: [f64; 2] = [-4.0, -3.0];

fn exact_cv(p: [f64; 2]) -> [f64; 2] {
    let (dx, dy) = (p[0] - SOURCE[0], p[1] - SOURCE[1]);
    let r = dx.hypot(dy);
    [dx / r, dy / r]
}

/// RMS over the nodes (or element centroids) of |c_h − c|.
fn rms_error(points: &[[f64; 2]], cv: &[[f64; 2]]) -> f64 {
    let sum: f64 = points
        .iter()
        .zip(cv)
        .map(|(&p, c)| {
            let e = exact_cv(p);
            (c[0] - e[0]).powi(2) + (c[1] - e[1]).powi(2)
        })
        .sum();
    (sum / points.len() as f64).sqrt()
}

fn centroids(mesh: &Mesh) -> Vec<[f64; 2]> {
    (0..mesh.n_triangles())
        .map(|t| {
            let [a, b, c] = mesh.triangle_points(t);
            [(a[0] + b[0] + c[0]) / 3.0, (a[1] + b[1] + c[1]) / 3.0]
        })
        .collect()
}

/// # The CV estimators converge under mesh refinement
///
/// * Goal: the nodal least-squares and the element CV vectors of a smooth, curved activation
///   field converge to the exact ∇T/|∇T|² as h → 0 (their exactness for a linear field is a
///   unit test of `analysis::maps`).
/// * Setup: T = |x − s| (a circular front from s = (−4, −3), speed 1) at the nodes of
///   unstructured meshes of [0, 10]², h = 1, 0.5, 0.25, 0.125; errors RMS over the nodes
///   (against c at the node) and over the elements (against c at the centroid).
/// * Measured (this test, printed): nodal 0.019, 0.009, 0.004, 0.002 (last order 1.19),
///   element 0.012, 0.006, 0.003, 0.002 (order 1.00): first order, as a gradient of P1 data
///   on an unstructured mesh is (the one-sided patches of boundary nodes and irregular
///   patches leave an O(h) error).
/// * Tolerances: the last observed order ≥ 0.9 for both: the expected 1 within the scatter of
///   unstructured meshes; a wrong normal equation or a transposed gradient leaves an O(1)
///   error that does not converge at all.
#[test]
fn cv_estimators_converge_under_refinement() {
    let mut nodal = Vec::new();
    let mut element = Vec::new();
    for h in [1.0, 0.5, 0.25, 0.125] {
        let mesh = unstructured_rectangle(10.0, 10.0, h).unwrap();
        let t: Vec<f64> = mesh
            .points
            .iter()
            .map(|p| (p[0] - SOURCE[0]).hypot(p[1] - SOURCE[1]))
            .collect();
        let nb = node_neighbours(mesh.n_nodes(), &mesh.triangles);
        nodal.push(rms_error(&mesh.points, &nodal_cv(&mesh.points, &nb, &t)));
        element.push(rms_error(
            &centroids(&mesh),
            &element_cv(&mesh.points, &mesh.triangles, &t),
        ));
    }
    let order = |e: &[f64]| (e[e.len() - 2] / e[e.len() - 1]).log2();
    eprintln!(
        "CV errors, h = 1 .. 0.125: nodal {nodal:.3?} (order {:.2}), element {element:.3?} (order {:.2})",
        order(&nodal),
        order(&element)
    );
    assert!(order(&nodal) >= 0.9, "nodal {nodal:?}");
    assert!(order(&element) >= 0.9, "element {element:?}");
}

/// Runs `sim` to `t_end`, feeding every step to a beat tracker with the model's rest and the
/// positions of the body.
fn track_beats(sim: &mut Simulation, t_end: f64, rules: BeatRules) -> BeatTracker {
    let mut body = sim.mesh().points.clone();
    sim.deformed_positions_into(&mut body);
    let mut tracker = BeatTracker::new(rules, sim.time(), &sim.state().v, &body);
    for _ in 0..sim.steps_to(t_end) {
        sim.step().unwrap_or_else(|e| panic!("{e}"));
        sim.deformed_positions_into(&mut body);
        tracker.update(sim.previous_time(), sim.time(), &sim.state().v, &body);
    }
    tracker
}

fn rules(max_beats: usize) -> BeatRules {
    BeatRules {
        threshold: 0.5,
        repolarisation: 0.9,
        rest: 0.0,
        max_beats,
    }
}

/// The spread (max − min) / median of `values` at the nodes where `keep` holds.
fn spread(mesh: &Mesh, values: &[f64], keep: impl Fn([f64; 2]) -> bool) -> (f64, f64) {
    let mut v: Vec<f64> = mesh
        .points
        .iter()
        .zip(values)
        .filter(|(p, _)| keep(**p))
        .map(|(_, &x)| x)
        .collect();
    assert!(v.iter().all(|x| x.is_finite()), "a missing value");
    v.sort_by(f64::total_cmp);
    let median = v[v.len() / 2];
    ((v[v.len() - 1] - v[0]) / median, median)
}

/// # A paced planar wave's APD and CV are uniform away from the boundaries
///
/// * Goal: per-node APD90 and CV of a planar wave are the same everywhere once the wave has
///   left the stimulus and before it meets the far edge.
/// * Setup: the paper's kinetics on a 100 × 6 strip (h = 0.5, Δt = 0.02, mixed mass), a
///   current of 1 on x ≤ 3 for t in [0, 2) and again in [150, 152); the maps of the second
///   (paced) beat at the nodes with x in [20, 80] and y in [1, 5]. The first beat from the resting state is
///   not steady in the paper's kinetics: its pulse is still forming (printed: APD90 20.0 at
///   x = 20 and 29.5 at x = 80, CV 1.43 → 1.53, the slow recovery ε₀ = 0.002 setting the
///   pace), so it is not the oracle.
/// * Measured (this test, printed): spreads (max − min)/median over the nodes of APD90 1.72e-2
///   (median 34.67; a monotone electrotonic decrease along the strip, 35.05 at x = 20 to 34.46
///   at x = 80) and of CV speed 2.20e-2 (median 1.557; node-to-node scatter: the x-binned
///   means agree to 3e-3), |c_y|/|c| ≤ 8.1e-3.
/// * Tolerances: spreads ≤ 3 % and |c_y| ≤ 2 % of |c|: the least-squares CV is first order in
///   h on an unstructured mesh (`cv_estimators_converge_under_refinement`) and the threshold
///   crossings are interpolated in time with an error of order c Δt² |∂²V/∂t²|; a beat
///   counted twice or an APD measured at the wrong level moves a node by far more (APD50 is
///   25 % shorter than APD90).
#[test]
fn paced_planar_wave_maps_are_uniform_away_from_the_boundaries() {
    let text = r#"
[mesh]
h = 0.5
size = [100.0, 6.0]
[time]
dt = 0.02
t_end = 300.0
[solver]
linear = "cg"
mass = "mixed"
[[stimulus]]
kind = "current"
amplitude = 1.0
start = 0.0
duration = 2.0
region = { shape = "rectangle", min = [0.0, 0.0], max = [3.0, 6.0] }
[[stimulus]]
kind = "current"
amplitude = 1.0
start = 150.0
duration = 2.0
region = { shape = "rectangle", min = [0.0, 0.0], max = [3.0, 6.0] }
"#;
    let s = Scenario::parse(text, "planar.toml", &[]).unwrap_or_else(|e| panic!("{e}"));
    let mut sim = build_simulation(&s).unwrap_or_else(|e| panic!("{e}"));
    let tracker = track_beats(&mut sim, s.time.t_end, rules(4));
    let layers = tracker.layers();
    assert_eq!(layers.len(), 2, "two beats");
    let mesh = sim.mesh().clone();
    let nb = node_neighbours(mesh.n_nodes(), &mesh.triangles);
    let inside = |p: [f64; 2]| (20.0..=80.0).contains(&p[0]) && (1.0..=5.0).contains(&p[1]);
    let mut measured = Vec::new();
    for (k, layer) in layers.iter().enumerate() {
        let apd = spread(&mesh, &layer.apd(), inside);
        let cv = nodal_cv(&layer.position, &nb, &layer.activation);
        let speed: Vec<f64> = cv.iter().map(|c| c[0].hypot(c[1])).collect();
        let sp = spread(&mesh, &speed, inside);
        let sideways = mesh
            .points
            .iter()
            .zip(&cv)
            .filter(|(p, _)| inside(**p))
            .map(|(_, c)| c[1].abs() / c[0].hypot(c[1]))
            .fold(0.0, f64::max);
        eprintln!(
            "beat {}: APD90 median {:.4} (spread {:.2e}), CV median {:.4} (spread {:.2e}), max |c_y|/|c| {sideways:.2e}",
            k + 1,
            apd.1,
            apd.0,
            sp.1,
            sp.0
        );
        measured.push((apd.0, sp.0, sideways));
    }
    let (apd, speed, sideways) = measured[1];
    assert!(
        apd <= 0.03 && speed <= 0.03 && sideways <= 0.02,
        "{measured:?}"
    );
}

/// # The CV field of the target pattern on the stretched slab agrees with its probe pairs
///
/// * Goal: the nodal CV field, integrated along the axis between a probe pair, predicts the
///   pair's delay: the pair's CV (distance over delay) equals L / ∫ ds/|c| along the segment.
/// * Setup: `scenarios/target-pattern-stretched.toml` (20 % stretch along x, stress-assisted
///   diffusion off) at h = 2, Δt = 0.02, mechanics h = 5; the pairs X0–X1 (along the stretch)
///   and Y0–Y1 (across); 200 points along each reference segment, their positions and speeds
///   interpolated (P1) from the positions at activation and the nodal speeds; the pair's delay
///   is that of the two probes' times in the same map.
/// * Measured (this test, printed): relative differences 2.1e-3 (x) and −1.9e-4 (y).
/// * Tolerance: 2 %. A speed measured in the reference instead of the deformed configuration
///   differs by the 20 % stretch along x.
#[test]
fn target_pattern_cv_field_matches_the_probe_pairs() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/target-pattern-stretched.toml"
    );
    let sets = ["mesh.h=2", "time.dt=0.02"].map(String::from);
    let s = Scenario::load(path.as_ref(), &sets).unwrap_or_else(|e| panic!("{e}"));
    let mut sim = build_simulation(&s).unwrap_or_else(|e| panic!("{e}"));
    let tracker = track_beats(&mut sim, s.time.t_end, rules(1));
    let mesh = sim.mesh().clone();
    let layer = &tracker.layers()[0];
    let nb = node_neighbours(mesh.n_nodes(), &mesh.triangles);
    let cv = nodal_cv(&layer.position, &nb, &layer.activation);
    let locator = PointLocator::new(&mesh);
    let probe = |name: &str| {
        s.probe
            .iter()
            .find(|p| p.name == name)
            .map(|p| p.position)
            .unwrap()
    };
    let sample = |x: [f64; 2]| {
        let loc = locator.locate(&mesh, x).unwrap();
        let tri = mesh.triangles[loc.triangle];
        let (mut pos, mut speed, mut t) = ([0.0; 2], 0.0, 0.0);
        for (&n, &b) in tri.iter().zip(&loc.barycentric) {
            pos[0] += b * layer.position[n][0];
            pos[1] += b * layer.position[n][1];
            speed += b * cv[n][0].hypot(cv[n][1]);
            t += b * layer.activation[n];
        }
        (pos, speed, t)
    };
    for (a, b) in [("X0", "X1"), ("Y0", "Y1")] {
        let (pa, pb) = (probe(a), probe(b));
        let n = 200;
        let points: Vec<_> = (0..=n)
            .map(|k| {
                let s = k as f64 / n as f64;
                sample([pa[0] + s * (pb[0] - pa[0]), pa[1] + s * (pb[1] - pa[1])])
            })
            .collect();
        let (mut length, mut travel) = (0.0, 0.0);
        for w in points.windows(2) {
            let ds = (w[1].0[0] - w[0].0[0]).hypot(w[1].0[1] - w[0].0[1]);
            length += ds;
            travel += ds * 0.5 * (1.0 / w[0].1 + 1.0 / w[1].1);
        }
        let field = length / travel;
        let pair = length / (points[n].2 - points[0].2);
        let rel = field / pair - 1.0;
        eprintln!("{a}-{b}: CV field {field:.5}, pair {pair:.5}, relative {rel:.2e}");
        assert!(rel.abs() <= 0.02, "{a}-{b}: {field} against {pair}");
    }
}
