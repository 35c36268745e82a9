//! The observed order of a convergence study: the least-squares slope of log e against log h
//! over all refinement levels (as deal.II's `ConvergenceTable` fits it), which weighs every
//! mesh of an unstructured family, where the rate between two consecutive meshes scatters.

/// Least-squares slope of log `e` against log `h` (≥ 2 points, all positive).
pub fn loglog_slope(h: &[f64], e: &[f64]) -> f64 {
    let n = h.len().min(e.len()) as f64;
    let (lx, ly): (Vec<f64>, Vec<f64>) = h.iter().zip(e).map(|(h, e)| (h.ln(), e.ln())).unzip();
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let sxy: f64 = lx.iter().zip(&ly).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = lx.iter().map(|x| (x - mx).powi(2)).sum();
    sxy / sxx
}

/// The rate between consecutive levels k − 1 and k, log(e_{k−1}/e_k) / log(h_{k−1}/h_k)
/// (deal.II's `reduction_rate_log2` for a non-uniform refinement factor).
pub fn local_rate(h: &[f64], e: &[f64], k: usize) -> f64 {
    (e[k - 1] / e[k]).ln() / (h[k - 1] / h[k]).ln()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Goal: e = C h^p is fitted to p exactly (to rounding), for any C and refinement factors.
    #[test]
    fn power_laws_give_their_exponent() {
        let h = [0.2, 0.13, 0.05, 0.031];
        for p in [1.0, 2.0, 3.5] {
            let e: Vec<f64> = h.iter().map(|h: &f64| 7.0 * h.powf(p)).collect();
            assert!((loglog_slope(&h, &e) - p).abs() < 1e-12);
            assert!((local_rate(&h, &e, 2) - p).abs() < 1e-12);
        }
    }
}
