//! Fibred tissue: conduction along and across a fibre field, and a fibre rotation followed by
//! the waves. Every case runs through the scenario path (`[fibres]`, `diffusion.sigma_l`,
//! `diffusion.sigma_t` → fibre field → per-element tissue tensor → stepper).
//!
//! Common set-up unless a test says otherwise: Table-1 kinetics with r = 0 at t = 0 (the
//! resting state, so the speed is stationary from the start), Δt = 0.01, semi-implicit, mixed
//! mass, Cholesky, unstructured mesh; activation at a probe is the first time its interpolated
//! V crosses 0.5 (linear in time between steps). BCs: no flux.
//!
//! `cargo test --release --test verification tissue -- --nocapture` prints the measurements.

use crate::coupling::stretched_strip_cv;
use crate::regions::probe_crossings;
use std::f64::consts::PI;

/// The first activation time of every probe of the scenario `text` run to `t_end` (`None`
/// where V never crossed 0.5).
fn probe_activation(text: &str, t_end: f64) -> Vec<Option<f64>> {
    probe_crossings(text, t_end)
        .0
        .into_iter()
        .map(|t| t.first().copied())
        .collect()
}

/// The common head of every scenario here: mesh, kinetics, tissue, time and solver.
fn head(size: [f64; 2], h: f64, sigma: [f64; 2], fibres: &str) -> String {
    format!(
        "[mesh]\nh = {h}\nsize = [{}, {}]\n[electro]\nr_init = 0.0\n\
         [diffusion]\nsigma_l = {}\nsigma_t = {}\n[fibres]\n{fibres}\n\
         [time]\ndt = 0.01\nt_end = 100.0\n[solver]\nlinear = \"cholesky\"\nmass = \"mixed\"\n\
         [output]\nvtu_every = 0.0\npng_every = 0.0\n",
        size[0], size[1], sigma[0], sigma[1]
    )
}

/// The planar front speed along the strip [0, 120] × [0, 8] (stimulus x ≤ 5) between probes
/// at x = 40 and x = 100 on its centre line, for a constant fibre at `angle_deg`.
fn strip_speed(h: f64, sigma: [f64; 2], angle_deg: f64) -> f64 {
    let text = head(
        [120.0, 8.0],
        h,
        sigma,
        &format!("source = \"constant\"\nangle = {angle_deg}"),
    ) + "[[stimulus]]\nkind = \"initial\"\nvariable = \"V\"\nvalue = 1.0\n\
           region = { shape = \"rectangle\", min = [0.0, 0.0], max = [5.0, 8.0] }\n\
           [[probe]]\nname = \"A\"\nposition = [40.0, 4.0]\n\
           [[probe]]\nname = \"B\"\nposition = [100.0, 4.0]\n";
    let t = probe_activation(&text, 100.0);
    let (a, b) = (
        t[0].expect("front reached A"),
        t[1].expect("front reached B"),
    );
    60.0 / (b - a)
}

/// # Conduction along and across a constant fibre: CV_l / CV_t = √(σ_l / σ_t)
///
/// * Reference: the scaling argument of `cv_ratio_follows_sqrt_of_diffusion_ratio`
///   (electrophysiology.rs; Keener & Sneyd §6.2): with D = σ_t I + (σ_l − σ_t) f⊗f constant, a
///   planar front with normal n moves at c₀ √(n·D n), so the speed along f over the speed across
///   it is √(σ_l/σ_t).
/// * Goal: the fibre field gives the tissue tensor per element: the same strip and front with
///   the fibre along the strip (0°) and across it (90°).
/// * Mesh: the strip [0, 120] × [0, 8], unstructured; probes at (40, 4) and (100, 4):
///   ```text
///   +##----------o A------------------------o B-----+
///   |##  front →                                     |  fibre 0°: ──  fibre 90°: │
///   +##----------------------------------------------+
///   ```
/// * ICs: V = 1 for x ≤ 5. Parameters: σ_t = 1 (the paper's D0, so the across-fibre front is
///   resolved as the paper's isotropic one), σ_l = 2 and 4.
/// * Tolerance: 1 % at the default h = 1 for σ_l/σ_t = 2 (measured −0.8 %). The error is in the
///   across-fibre speed: the front there sees a tangential diffusion σ_l/σ_t times its normal
///   one, and on an unstructured mesh the mixed mass's cancellation of the mass errors degrades
///   with that ratio (the along-fibre speed at h = 1 is within 0.1 % of its h → 0 limit). For
///   σ_l/σ_t = 4 the ratio error is −1.9 % at h = 1 (printed, not asserted) and −0.6 % at
///   h = 0.5 (asserted within 1 %); the across-fibre speeds 1.6176 (h = 1), 1.5973 (0.5),
///   1.5904 (0.25) converge to about 1.588.
#[test]
fn cv_ratio_along_and_across_a_constant_fibre() {
    for (sigma_l, h, asserted) in [(2.0, 1.0, true), (4.0, 0.5, true), (4.0, 1.0, false)] {
        let sigma = [sigma_l, 1.0];
        let (along, across) = (strip_speed(h, sigma, 0.0), strip_speed(h, sigma, 90.0));
        let want = sigma_l.sqrt();
        let err = along / across / want - 1.0;
        println!(
            "sigma_l/sigma_t = {sigma_l}, h = {h}: CV along {along:.4}, across {across:.4}, ratio {:.4} vs sqrt {want:.4}: {:+.2} %{}",
            along / across,
            100.0 * err,
            if asserted { "" } else { " (not asserted)" }
        );
        if asserted {
            assert!(
                err.abs() < 0.01,
                "sigma_l/sigma_t = {sigma_l}, h = {h}: {:+.2} %",
                100.0 * err
            );
        }
    }
}

/// # A rotated fibre in a channel: the front tilts and its speed along the channel is c₀/√(e·D⁻¹e)
///
/// * Reference: in a channel along e = e_x with no-flux walls, a steady front must satisfy
///   e_y·D∇V = 0 on the walls, so its normal is n ∝ D⁻¹e (the front tilts towards the fibre);
///   it moves at c₀√(n·Dn) along n, hence at c₀/√(e·D⁻¹e) along the channel. Relative to the
///   fibre across the channel (e·D⁻¹e = 1/σ_t) the speed ratio is
///   1/√(σ_t (cos²θ/σ_l + sin²θ/σ_t)); for σ_l = 2, σ_t = 1: 1.2649 at θ = ±30°, 1.0690 at 60°.
/// * Goal: the fibre angle enters the tensor with its sign and size: a fibre rotated by θ gives
///   the predicted channel speed (the naive √(e·De) would be 1.3229 and 1.1180).
/// * Mesh, ICs, probes: as `cv_ratio_along_and_across_a_constant_fibre`, h = 1, σ_l/σ_t = 2.
/// * Tolerance: 1 %, as for the ratio at 0° (measured −0.64 %, −0.20 %, −0.63 % for 30°, 60°, −30°).
#[test]
fn a_rotated_fibre_sets_the_channel_speed() {
    let sigma = [2.0, 1.0];
    let across = strip_speed(1.0, sigma, 90.0);
    for theta in [30.0f64, 60.0, -30.0] {
        let (c, s) = (theta.to_radians().cos(), theta.to_radians().sin());
        let want = 1.0 / (c * c / sigma[0] + s * s / sigma[1]).sqrt();
        let got = strip_speed(1.0, sigma, theta) / across;
        let err = got / want - 1.0;
        println!(
            "theta = {theta}: channel speed / across-fibre speed {got:.4} vs {want:.4}: {:+.2} %",
            100.0 * err
        );
        assert!(err.abs() < 0.01, "theta = {theta}: {got:.4} vs {want:.4}");
    }
}

/// # A target pattern's fastest direction follows the fibre
///
/// * Reference: from a small disc in D = σ_t I + (σ_l − σ_t) f⊗f the activation time t(φ) at
///   the radius R is a function of the stretched radius R √(cos²(φ−θ)/σ_l + sin²(φ−θ)/σ_t), which
///   is symmetric about the fibre angle θ: the second harmonic of t(φ) has its minimum exactly
///   at φ = θ, whatever the curvature delay (a function of the stretched radius too).
/// * Goal: the fitted direction of fastest propagation equals the fibre angle, for θ = 30° and
///   θ = −50°.
/// * Mesh: [0, 90]², h = 1, centre C = (45, 45); stimulus: V = 1 in the disc of radius 3 about
///   C; 36 probes on the circle of radius 25 about C (every 10°).
/// * Method: least squares t(φ) ≈ a + b cos 2φ + c sin 2φ over the 36 probes (uniform in φ, so
///   the harmonics separate); the fastest direction is ½ atan2(−c, −b).
/// * Tolerance: 1°. The symmetry is exact in the continuum; what breaks it is the unstructured
///   mesh (its local orientation errors average out over the ring) and the probe interpolation.
#[test]
fn a_target_patterns_fastest_direction_follows_the_fibre() {
    let (c, r) = (45.0, 25.0);
    for theta in [30.0f64, -50.0] {
        let mut text = head(
            [90.0, 90.0],
            1.0,
            [2.0, 1.0],
            &format!("source = \"constant\"\nangle = {theta}"),
        ) + &format!(
            "[[stimulus]]\nkind = \"initial\"\nvariable = \"V\"\nvalue = 1.0\n\
             region = {{ shape = \"disc\", center = [{c}, {c}], radius = 3.0 }}\n"
        );
        let phis: Vec<f64> = (0..36).map(|k| k as f64 * PI / 18.0).collect();
        for (k, phi) in phis.iter().enumerate() {
            text += &format!(
                "[[probe]]\nname = \"P{k}\"\nposition = [{}, {}]\n",
                c + r * phi.cos(),
                c + r * phi.sin()
            );
        }
        let t: Vec<f64> = probe_activation(&text, 40.0)
            .into_iter()
            .map(|t| t.expect("every probe activated"))
            .collect();
        // Uniform samples: the harmonic coefficients are the discrete Fourier projections.
        let n = t.len() as f64;
        let b = 2.0 / n
            * t.iter()
                .zip(&phis)
                .map(|(t, p)| t * (2.0 * p).cos())
                .sum::<f64>();
        let cc = 2.0 / n
            * t.iter()
                .zip(&phis)
                .map(|(t, p)| t * (2.0 * p).sin())
                .sum::<f64>();
        let fitted = 0.5 * (-cc).atan2(-b).to_degrees();
        // The fibre is an axis: compare modulo 180°.
        let diff = ((fitted - theta) + 90.0).rem_euclid(180.0) - 90.0;
        let (fast, slow) = t
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, z), &x| (a.min(x), z.max(x)));
        println!(
            "fibre {theta}°: fastest direction {fitted:.2}° ({diff:+.2}°), activation at R = {r} from {fast:.2} to {slow:.2}"
        );
        assert!(
            diff.abs() < 1.0,
            "fibre {theta}°: fastest direction {fitted:.2}°"
        );
    }
}

/// # Stretched fibred tissue: CV_x / CV_y from the combined tensor
///
/// * Reference: the planar-front scaling CV ∝ √(n·d n) in the physical body, with the
///   homogeneous 20 % stretch of incompressible Mooney–Rivlin (c1 = 6, c2 = 2): F = diag(1.2,
///   1/1.2), σ = diag(s, 0), s = 2(c1 + c2)(1.2² − 1.2⁻²) = 11.9289. Fibres along x stay along x
///   (f = F f₀/|F f₀| = e_x), so d is diagonal: multiplicative d = diag(σ_l q(s), σ_t), additive
///   d = diag(σ_l + D0 (q(s) − 1), σ_t), with q(s) = 1 + D1 s + D2 s².
/// * Goal: the coupled path (stress → spatial fibre → d(σ, f) → pull-back) gives the planar
///   ratio √(d_xx/d_yy) for the mild (D1, D2) = (0.02, 0), σ_l = 2, σ_t = 1: 1.5739
///   (multiplicative) and 1.4962 (additive; D0 = 1).
/// * Mesh, BCs: strips of the stretched body, as `coupling::stretched_strip_cv` says (the
///   set-up of `coupling::cv_ratio_follows_the_stress_assisted_eigenvalues`).
/// * Tolerance: 2 %, the accuracy this project asks of a CV ratio (the anisotropic target
///   pattern of docs/verification.md asserts the same). The entries of the pulled-back tensor,
///   diag(σ_l q/λ², σ_t λ²) = diag(1.72, 1.44), are resolved at h = 0.5 to well under 1 % per
///   direction (the unfibred strips of coupling.rs at the same h agree with √q to under 1 %).
#[test]
fn stretched_fibres_follow_the_combined_tensor() {
    let s: f64 = 2.0 * (6.0 + 2.0) * (1.44 - 1.0 / 1.44);
    let q: f64 = 1.0 + 0.02 * s;
    for (combination, dxx) in [("multiplicative", 2.0 * q), ("additive", 2.0 + (q - 1.0))] {
        let extra = vec![format!("diffusion.combination=\"{combination}\"")];
        let cv = |axis| stretched_strip_cv("stretched-fibres.toml", axis, &extra);
        let (cx, cy) = (cv(0), cv(1));
        let want: f64 = f64::sqrt(dxx);
        let err = cx / cy / want - 1.0;
        println!(
            "{combination}: planar CV_x {cx:.4}, CV_y {cy:.4}, ratio {:.4}, predicted sqrt(d_xx/d_yy) {want:.4}: {:+.2} %",
            cx / cy,
            100.0 * err
        );
        assert!(
            err.abs() <= 0.02,
            "{combination}: {:.4} vs {want:.4}",
            cx / cy
        );
    }
}
