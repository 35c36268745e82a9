//! The points of a sweep: a full grid, a list, or a space-filling design over the swept keys.
//!
//! * **grid**: every combination of the parameters' values, the first parameter varying
//!   fastest (index = i₀ + n₀ (i₁ + n₁ (i₂ + …))). A parameter's values are `values = [...]`,
//!   or `steps` values from `from` to `to` (inclusive), equally spaced, or equally spaced in
//!   log₁₀ with `scale = "log"`.
//! * **list**: point k takes the k-th entry of every parameter's `values` (equal lengths).
//! * **latin-hypercube**: `points` points; along every parameter the range is cut into
//!   `points` equal strata (in log₁₀ with `scale = "log"`) and each stratum holds exactly one
//!   point, at a uniformly random position within it (McKay, Beckman & Conover,
//!   Technometrics 21, 1979). The permutations and positions come from `seed` (SplitMix64),
//!   so a design is the same on every machine.
//! * **halton**: the first `points` points (from index 1) of the Halton sequence with the
//!   first primes as bases (2, 3, 5, …), mapped onto the ranges: deterministic and
//!   low-discrepancy for a few parameters (Halton, Numer. Math. 2, 1960).
//!
//! Values of linear ranges are rounded to 12 significant digits of the range's span, so
//! that `-0.5 + 0.05 k` reads 0.1 rather than 0.09999999999999998 in tables and file names;
//! logarithmic values to 12 significant digits of their own.

use serde::{Deserialize, Serialize};

/// How the points are laid out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Design {
    /// Every combination of the parameters' values.
    #[default]
    Grid,
    /// The k-th value of every parameter.
    List,
    /// One point per stratum of every parameter, at random positions (from `seed`).
    LatinHypercube,
    /// The Halton low-discrepancy sequence.
    Halton,
}

/// Spacing of a range's values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scale {
    /// Equal steps.
    #[default]
    Linear,
    /// Equal steps of log₁₀ (from and to > 0).
    Log,
}

/// One swept scenario key (`[[parameter]]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepParameter {
    /// The scenario key (`diffusion.d1`, `sac.g_s`, `mechanics.boundary.1.value`).
    pub key: String,
    /// First value of a range.
    pub from: Option<f64>,
    /// Last value of a range.
    pub to: Option<f64>,
    /// Values of a grid range (≥ 1).
    pub steps: Option<usize>,
    /// Explicit values (grid or list designs).
    pub values: Option<Vec<f64>>,
    /// Spacing of a range.
    #[serde(default)]
    pub scale: Scale,
}

/// The most points a sweep may have.
pub const MAX_POINTS: usize = 100_000;

fn finite_range(p: &SweepParameter) -> Result<(f64, f64), String> {
    match (p.from, p.to) {
        (Some(a), Some(b)) if a.is_finite() && b.is_finite() => {
            if p.scale == Scale::Log && !(a > 0.0 && b > 0.0) {
                return Err(format!(
                    "{}: scale = \"log\" needs from > 0 and to > 0 (from = {a}, to = {b})",
                    p.key
                ));
            }
            Ok((a, b))
        }
        (Some(a), Some(b)) => Err(format!("{}: from = {a} and to = {b} must be finite", p.key)),
        _ => Err(format!("{}: needs from and to", p.key)),
    }
}

/// 12 significant digits of `span` (linear) or of `v` itself (logarithmic).
fn tidy(v: f64, span: f64, scale: Scale) -> f64 {
    let magnitude = match scale {
        Scale::Linear => span.abs(),
        Scale::Log => v.abs(),
    };
    if magnitude == 0.0 || !magnitude.is_finite() {
        return v;
    }
    let e = 12 - magnitude.log10().floor() as i32;
    if !(0..=22).contains(&e) {
        return v;
    }
    // 10^e is exact for 0 <= e <= 22: the quotient is the correctly rounded decimal.
    let q = 10f64.powi(e);
    (v * q).round() / q
}

/// The value at fraction `u` ∈ [0, 1] of the range `(a, b)`.
fn at_fraction((a, b): (f64, f64), u: f64, scale: Scale) -> f64 {
    match scale {
        Scale::Linear => a + (b - a) * u,
        Scale::Log => 10f64.powf(a.log10() + (b.log10() - a.log10()) * u),
    }
}

/// A parameter's values on a grid.
fn axis(p: &SweepParameter) -> Result<Vec<f64>, String> {
    if let Some(values) = &p.values {
        if p.from.is_some() || p.to.is_some() || p.steps.is_some() {
            return Err(format!(
                "{}: give either values or from/to/steps, not both",
                p.key
            ));
        }
        if values.is_empty() || values.iter().any(|v| !v.is_finite()) {
            return Err(format!("{}: values must be finite and not empty", p.key));
        }
        return Ok(values.clone());
    }
    let range = finite_range(p)?;
    let steps = p
        .steps
        .ok_or_else(|| format!("{}: a grid range needs steps", p.key))?;
    if steps == 0 || steps > MAX_POINTS {
        return Err(format!(
            "{}: steps = {steps} must lie in 1..={MAX_POINTS}",
            p.key
        ));
    }
    if steps == 1 {
        return Ok(vec![range.0]);
    }
    let span = range.1 - range.0;
    Ok((0..steps)
        .map(|k| {
            let v = at_fraction(range, k as f64 / (steps - 1) as f64, p.scale);
            tidy(v, span, p.scale)
        })
        .collect())
}

/// The values along every parameter of a grid design (`None` for other designs or an
/// invalid parameter).
pub fn grid_axes(design: Design, params: &[SweepParameter]) -> Option<Vec<Vec<f64>>> {
    if design != Design::Grid {
        return None;
    }
    params.iter().map(|p| axis(p).ok()).collect()
}

/// Every combination of `axes`, the first varying fastest.
pub(crate) fn product(axes: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let total: usize = axes.iter().map(Vec::len).product();
    (0..total)
        .map(|mut k| {
            axes.iter()
                .map(|a| {
                    let v = a[k % a.len()];
                    k /= a.len();
                    v
                })
                .collect()
        })
        .collect()
}

/// SplitMix64 (Steele, Lea & Flood, OOPSLA 2014): the generator of the Latin hypercube.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1) with 53 random bits.
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in 0..n (n ≥ 1), by rejection (no modulo bias).
    fn below(&mut self, n: usize) -> usize {
        let n = n as u64;
        let zone = u64::MAX - u64::MAX % n;
        loop {
            let x = self.next_u64();
            if x < zone {
                return (x % n) as usize;
            }
        }
    }
}

/// The radical inverse of `k` in `base` (the Halton coordinate).
fn radical_inverse(mut k: usize, base: usize) -> f64 {
    let (mut f, mut r) = (1.0, 0.0);
    while k > 0 {
        f /= base as f64;
        r += f * (k % base) as f64;
        k /= base;
    }
    r
}

const PRIMES: [usize; 16] = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53];

/// The design's points in index order (each holds one value per parameter).
///
/// # Errors
/// A message naming the parameter whose range, values or count does not fit the design.
pub fn points(
    design: Design,
    params: &[SweepParameter],
    count: Option<usize>,
    seed: u64,
) -> Result<Vec<Vec<f64>>, String> {
    if params.is_empty() || params.len() > PRIMES.len() {
        return Err(format!(
            "{} [[parameter]] sections: a sweep takes 1 to {}",
            params.len(),
            PRIMES.len()
        ));
    }
    for (k, p) in params.iter().enumerate() {
        if params[..k].iter().any(|q| q.key == p.key) {
            return Err(format!("the key {} is swept twice", p.key));
        }
    }
    let space_filling = matches!(design, Design::LatinHypercube | Design::Halton);
    if space_filling != count.is_some() {
        return Err(if space_filling {
            "a latin-hypercube or halton design needs points = N".into()
        } else {
            "points = N belongs to the latin-hypercube and halton designs (a grid has the product of its parameters' steps, a list the length of its values)".into()
        });
    }
    let list = match design {
        Design::Grid => {
            let axes = params.iter().map(axis).collect::<Result<Vec<_>, _>>()?;
            let total = axes
                .iter()
                .try_fold(1usize, |n, a| n.checked_mul(a.len()))
                .filter(|&n| n <= MAX_POINTS);
            if total.is_none() {
                return Err(format!("the grid has more than {MAX_POINTS} points"));
            }
            product(&axes)
        }
        Design::List => list_points(params)?,
        Design::LatinHypercube | Design::Halton => {
            let n = count.unwrap_or(0);
            if n == 0 || n > MAX_POINTS {
                return Err(format!("points = {n} must lie in 1..={MAX_POINTS}"));
            }
            space_filling_points(design, params, n, seed)?
        }
    };
    Ok(list)
}

fn list_points(params: &[SweepParameter]) -> Result<Vec<Vec<f64>>, String> {
    let mut columns = Vec::new();
    for p in params {
        if p.from.is_some() || p.to.is_some() || p.steps.is_some() {
            return Err(format!("{}: a list design takes values only", p.key));
        }
        columns.push(axis(p)?);
    }
    let n = columns[0].len();
    if let Some((p, c)) = params.iter().zip(&columns).find(|(_, c)| c.len() != n) {
        return Err(format!(
            "{}: {} values, but {} has {n}: a list design needs equal lengths",
            p.key,
            c.len(),
            params[0].key
        ));
    }
    Ok((0..n)
        .map(|k| columns.iter().map(|c| c[k]).collect())
        .collect())
}

fn space_filling_points(
    design: Design,
    params: &[SweepParameter],
    n: usize,
    seed: u64,
) -> Result<Vec<Vec<f64>>, String> {
    let mut ranges = Vec::new();
    for p in params {
        if p.values.is_some() || p.steps.is_some() {
            return Err(format!(
                "{}: a space-filling design takes from and to only (no values or steps)",
                p.key
            ));
        }
        ranges.push(finite_range(p)?);
    }
    let mut fractions = vec![vec![0.0; params.len()]; n];
    match design {
        Design::Halton => {
            for (k, row) in fractions.iter_mut().enumerate() {
                for (d, u) in row.iter_mut().enumerate() {
                    *u = radical_inverse(k + 1, PRIMES[d]);
                }
            }
        }
        _ => {
            let mut rng = SplitMix64(seed);
            for d in 0..params.len() {
                // Fisher–Yates: stratum of every point along this parameter.
                let mut strata: Vec<usize> = (0..n).collect();
                for i in (1..n).rev() {
                    strata.swap(i, rng.below(i + 1));
                }
                for (row, s) in fractions.iter_mut().zip(strata) {
                    row[d] = (s as f64 + rng.unit()) / n as f64;
                }
            }
        }
    }
    Ok(fractions
        .iter()
        .map(|row| {
            row.iter()
                .zip(params.iter().zip(&ranges))
                .map(|(&u, (p, &r))| tidy(at_fraction(r, u, p.scale), r.1 - r.0, p.scale))
                .collect()
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn range(key: &str, from: f64, to: f64, steps: Option<usize>) -> SweepParameter {
        SweepParameter {
            key: key.into(),
            from: Some(from),
            to: Some(to),
            steps,
            values: None,
            scale: Scale::Linear,
        }
    }

    #[test]
    fn a_grid_varies_the_first_parameter_fastest_with_tidy_values() {
        let p = [
            range("a", -0.5, 0.5, Some(11)),
            range("b", 0.0, 1.0, Some(2)),
        ];
        let pts = points(Design::Grid, &p, None, 0).unwrap();
        assert_eq!(pts.len(), 22);
        assert_eq!(pts[1], vec![-0.4, 0.0]);
        assert_eq!(pts[6], vec![0.1, 0.0]);
        assert_eq!(pts[11], vec![-0.5, 1.0]);
    }

    #[test]
    fn a_log_range_has_equal_ratios() {
        let mut p = range("g", 0.001, 1.0, Some(4));
        p.scale = Scale::Log;
        let pts = points(Design::Grid, &[p], None, 0).unwrap();
        let v: Vec<f64> = pts.iter().map(|r| r[0]).collect();
        assert_eq!(v, vec![0.001, 0.01, 0.1, 1.0]);
    }

    /// Every stratum of every parameter holds exactly one point, the design depends on the
    /// seed only, and all values lie in the ranges.
    #[test]
    fn a_latin_hypercube_fills_every_stratum_once() {
        let p = [range("a", 0.0, 1.0, None), range("b", 10.0, 20.0, None)];
        let n = 50;
        let pts = points(Design::LatinHypercube, &p, Some(n), 7).unwrap();
        assert_eq!(pts, points(Design::LatinHypercube, &p, Some(n), 7).unwrap());
        assert_ne!(pts, points(Design::LatinHypercube, &p, Some(n), 8).unwrap());
        for (d, (a, b)) in [(0.0, 1.0), (10.0, 20.0)].into_iter().enumerate() {
            let mut seen = vec![0; n];
            for row in &pts {
                let u = (row[d] - a) / (b - a);
                assert!((0.0..=1.0).contains(&u));
                seen[((u * n as f64) as usize).min(n - 1)] += 1;
            }
            assert!(seen.iter().all(|&c| c == 1), "{seen:?}");
        }
    }

    #[test]
    fn halton_starts_at_its_first_nonzero_point() {
        let p = [range("a", 0.0, 1.0, None), range("b", 0.0, 1.0, None)];
        let pts = points(Design::Halton, &p, Some(3), 0).unwrap();
        // Bases 2 and 3: (1/2, 1/3), (1/4, 2/3), (3/4, 1/9).
        let expected = [[0.5, 1.0 / 3.0], [0.25, 2.0 / 3.0], [0.75, 1.0 / 9.0]];
        for (row, e) in pts.iter().zip(expected) {
            assert!((row[0] - e[0]).abs() < 1e-12 && (row[1] - e[1]).abs() < 1e-12);
        }
    }

    #[test]
    fn a_list_zips_the_values_and_mismatches_are_refused() {
        let mut a = range("a", 0.0, 0.0, None);
        (a.from, a.to, a.values) = (None, None, Some(vec![1.0, 2.0]));
        let mut b = a.clone();
        b.key = "b".into();
        b.values = Some(vec![3.0, 4.0]);
        let pts = points(Design::List, &[a.clone(), b.clone()], None, 0).unwrap();
        assert_eq!(pts, vec![vec![1.0, 3.0], vec![2.0, 4.0]]);
        b.values = Some(vec![3.0]);
        let e = points(Design::List, &[a, b], None, 0).unwrap_err();
        assert!(e.contains("equal lengths"), "{e}");
    }

    #[test]
    fn malformed_designs_name_what_is_wrong() {
        let cases: [(Design, Vec<SweepParameter>, Option<usize>, &str); 6] = [
            (
                Design::Grid,
                vec![range("a", 0.0, 1.0, None)],
                None,
                "needs steps",
            ),
            (
                Design::Grid,
                vec![range("a", 0.0, f64::NAN, Some(2))],
                None,
                "finite",
            ),
            (
                Design::Halton,
                vec![range("a", 0.0, 1.0, None)],
                None,
                "needs points",
            ),
            (
                Design::Grid,
                vec![range("a", 0.0, 1.0, Some(2))],
                Some(4),
                "belongs to",
            ),
            (
                Design::Grid,
                vec![range("a", 0.0, 1.0, Some(2)), range("a", 0.0, 1.0, Some(2))],
                None,
                "swept twice",
            ),
            (
                Design::Grid,
                vec![
                    range("a", 0.0, 1.0, Some(1000)),
                    range("b", 0.0, 1.0, Some(1000)),
                ],
                None,
                "more than",
            ),
        ];
        for (design, p, n, needle) in cases {
            let e = points(design, &p, n, 0).unwrap_err();
            assert!(e.contains(needle), "{e}");
        }
        let mut log = range("g", -1.0, 1.0, Some(3));
        log.scale = Scale::Log;
        assert!(points(Design::Grid, &[log], None, 0)
            .unwrap_err()
            .contains("from > 0"));
    }
}
