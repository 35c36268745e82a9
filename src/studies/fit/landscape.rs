//! `landscape.csv` and `landscape.png`: the misfit over the coarse grid, and what the search
//! made of it.
//!
//! **Along one parameter** the picture is a line plot of the grid's misfit, with the feasible
//! Nelder–Mead evaluations as dots, the estimate as a vertical line, and its 95 % interval
//! drawn at the estimate's misfit.
//!
//! **Over two parameters** it is a colour map of the grid's misfit. Inside a grid cell the
//! colour is the bilinear interpolant of the misfit over the cell's feasible corners,
//! renormalised by their weights,
//!
//! v(x) = Σ_feasible w_c(x) v_c / Σ_feasible w_c(x),
//!
//! and grey marks the points whose nearest grid point (in grid steps) is infeasible. So every
//! grid point colours the quarter-cells around it: a feasible point keeps its colour next to an
//! infeasible one, and grey covers the infeasible points' quarter-cells and nothing else. (In
//! a feasible quarter-cell the weight of its own corner is at least ¼, so the quotient is
//! well defined.) Over the map: the best grid point (a white cross), the estimate after
//! Nelder–Mead (a white disc), the Nelder–Mead evaluations inside the box (small dots), and,
//! where the linearised covariance C exists, the 95 % confidence ellipse of the pair,
//! (θ − θ*)ᵀ C⁻¹ (θ − θ*) = χ²₂(0.95) = 5.991 (a white line). The ellipse is a joint region
//! of the two parameters: its shadow on an axis is θ*ⱼ ± 2.45 √Cⱼⱼ, wider than the
//! parameter's own 95 % interval (± 1.96 √Cⱼⱼ). A legend under the map names the marks.
//!
//! **Over three and more**, one such map per pair of parameters with more than one grid value:
//! the profile (the least misfit over the other parameters' grid values), the marks projected
//! onto the pair, and the ellipse of the pair's marginal 2×2 block of C.
//!
//! The maps use [`render_field`] for the title, the axes, the ticks and the colour bar. The
//! plot area is found as the pixels that differ between two renderings with different
//! fields, so the marks follow `png`'s layout whatever it is.

use super::objective::{Evaluation, Feasibility};
use super::report::{table, write_text};
use super::uncertainty::Uncertainty;
use super::{FitFile, FittedParameter};
use crate::io::plot::{render_line_plot, LinePlot, Series};
use crate::io::png::{render_field, tile, Canvas, Colormap, FieldImage, PngError};
use crate::studies::StudyError;
use std::path::Path;

/// χ²₂(0.95) = −2 ln 0.05: the squared Mahalanobis radius of a 95 % region of two parameters.
const CHI2_2_95: f64 = 5.991_464_547_107_979;
/// Marks: white with a black shadow, visible on any colour of the map.
const WHITE: [u8; 3] = [255, 255, 255];
/// Text and shadows.
const INK: [u8; 3] = [0, 0, 0];

/// What the search made of the grid: drawn over the landscape once the fit is done.
#[derive(Debug, Clone, Copy)]
pub struct SearchMarks<'a> {
    /// The Nelder–Mead evaluations, in order.
    pub local: &'a [Evaluation],
    /// The estimate.
    pub estimate: &'a Evaluation,
    /// Its uncertainty (the ellipse, where the covariance exists).
    pub uncertainty: &'a Uncertainty,
}

/// `landscape.csv` (every grid point) and `landscape.png` (see the module documentation);
/// `marks`, once the fit is done, adds the estimate, the Nelder–Mead evaluations and the
/// confidence ellipse.
///
/// # Errors
/// Outputs that cannot be written.
pub fn write_landscape(
    out: &Path,
    fit: &FitFile,
    grid: &[Evaluation],
    marks: Option<&SearchMarks>,
) -> Result<(), StudyError> {
    let rows: Vec<(String, &Evaluation)> = grid
        .iter()
        .enumerate()
        .map(|(k, e)| (format!("grid {k}"), e))
        .collect();
    write_text(&out.join("landscape.csv"), &table(fit, &rows))?;
    let path = out.join("landscape.png");
    let covariance = marks.and_then(|m| covariance(m.uncertainty));
    let canvas = match fit.parameter.as_slice() {
        [p] => line_landscape(p, grid, marks, covariance.as_deref()),
        [p, q] if p.grid > 1 && q.grid > 1 => {
            let values: Vec<f64> = grid.iter().map(|e| e.rms.unwrap_or(f64::NAN)).collect();
            let panel = pair_panel(fit, [0, 1], &values, grid, marks, covariance.as_deref());
            render_map(&panel, "RMS misfit of the grid", 600)
        }
        [_, _] => return Ok(()),
        params => {
            let panels = pair_profiles(fit, params, grid, marks, covariance.as_deref())
                .map_err(|e| StudyError::output(&path, e))?;
            if panels.is_empty() {
                return Ok(());
            }
            Ok(tile(&panels, panels.len().min(3)))
        }
    };
    canvas
        .and_then(|c| c.save(&path))
        .map_err(|e| StudyError::output(&path, e))
}

/// The covariance C of the estimates, from their standard errors and correlation matrix;
/// `None` where the uncertainty has none.
pub fn covariance(u: &Uncertainty) -> Option<Vec<Vec<f64>>> {
    let se: Vec<f64> = u.standard_error.iter().copied().collect::<Option<_>>()?;
    let r = u.correlation.as_ref()?;
    Some(
        (0..se.len())
            .map(|a| (0..se.len()).map(|b| r[a][b] * se[a] * se[b]).collect())
            .collect(),
    )
}

/// `n` points of the ellipse (θ − centre)ᵀ C⁻¹ (θ − centre) = χ²₂(0.95) of the 2×2
/// covariance `c` (a closed polyline: the last point is the first); `None` unless `c` is
/// positive definite (a correlation of ±1 gives a segment, drawn as such).
pub fn confidence_ellipse(centre: [f64; 2], c: [[f64; 2]; 2], n: usize) -> Option<Vec<[f64; 2]>> {
    let l11 = c[0][0].sqrt();
    if !(l11 > 0.0 && l11.is_finite() && c[1][1].is_finite() && c[0][1].is_finite()) {
        return None;
    }
    let l21 = c[0][1] / l11;
    let l22 = (c[1][1] - l21 * l21).max(0.0).sqrt();
    let k = CHI2_2_95.sqrt();
    let mut pts: Vec<[f64; 2]> = (0..n)
        .map(|m| {
            let t = std::f64::consts::TAU * m as f64 / n as f64;
            let (s, co) = t.sin_cos();
            [
                centre[0] + k * l11 * co,
                centre[1] + k * (l21 * co + l22 * s),
            ]
        })
        .collect();
    pts.push(pts[0]);
    Some(pts)
}

/// The misfit at `(x, y)` of the values on the grid `xs × ys` (x fastest, NaN infeasible):
/// the bilinear interpolant over the cell's feasible corners, renormalised; NaN where the
/// nearest grid point (in grid steps) is infeasible or `(x, y)` lies outside the grid.
pub fn masked_bilinear(xs: &[f64], ys: &[f64], values: &[f64], x: f64, y: f64) -> f64 {
    let locate = |axis: &[f64], v: f64| -> Option<(usize, f64)> {
        let (lo, hi) = (axis[0], axis[axis.len() - 1]);
        if !(lo..=hi).contains(&v) || axis.len() < 2 {
            return None;
        }
        let t = (v - lo) / (hi - lo) * (axis.len() - 1) as f64;
        let i = (t.floor() as usize).min(axis.len() - 2);
        Some((i, t - i as f64))
    };
    let (Some((i, fx)), Some((j, fy))) = (locate(xs, x), locate(ys, y)) else {
        return f64::NAN;
    };
    let n1 = xs.len();
    let corner = |di: usize, dj: usize| values[(j + dj) * n1 + i + di];
    let nearest = corner(usize::from(fx >= 0.5), usize::from(fy >= 0.5));
    if !nearest.is_finite() {
        return f64::NAN;
    }
    let (mut sum, mut weight) = (0.0, 0.0);
    for (di, dj, w) in [
        (0, 0, (1.0 - fx) * (1.0 - fy)),
        (1, 0, fx * (1.0 - fy)),
        (0, 1, (1.0 - fx) * fy),
        (1, 1, fx * fy),
    ] {
        let v = corner(di, dj);
        if v.is_finite() {
            sum += w * v;
            weight += w;
        }
    }
    sum / weight
}

/// One colour map of a pair of parameters with its marks, in the parameters' values.
#[derive(Debug, Clone, Default)]
pub struct MapPanel {
    /// The keys (x, y).
    pub keys: [String; 2],
    /// The grid values along x and along y (increasing, at least two each).
    pub axes: [Vec<f64>; 2],
    /// One misfit per grid point, x fastest; NaN: infeasible.
    pub values: Vec<f64>,
    /// The best grid point.
    pub best_grid: Option<[f64; 2]>,
    /// The estimate.
    pub estimate: Option<[f64; 2]>,
    /// The Nelder–Mead evaluations.
    pub local: Vec<[f64; 2]>,
    /// The 95 % confidence ellipse (a closed polyline).
    pub ellipse: Option<Vec<[f64; 2]>>,
}

/// The panel of parameters `[i, j]` of `fit`, with `values` over their grid.
fn pair_panel(
    fit: &FitFile,
    [i, j]: [usize; 2],
    values: &[f64],
    grid: &[Evaluation],
    marks: Option<&SearchMarks>,
    covariance: Option<&[Vec<f64>]>,
) -> MapPanel {
    let (p, q) = (&fit.parameter[i], &fit.parameter[j]);
    let pair = |e: &Evaluation| [e.values[i], e.values[j]];
    let ellipse = marks.zip(covariance).and_then(|(m, c)| {
        let block = [[c[i][i], c[i][j]], [c[j][i], c[j][j]]];
        confidence_ellipse(pair(m.estimate), block, 180)
    });
    MapPanel {
        keys: [p.key.clone(), q.key.clone()],
        axes: [p.grid_values(), q.grid_values()],
        values: values.to_vec(),
        best_grid: super::best_of(grid).map(pair),
        estimate: marks.map(|m| pair(m.estimate)),
        local: marks.map_or(Vec::new(), |m| m.local.iter().map(pair).collect()),
        ellipse,
    }
}

/// Where the plot area of a map lies on its canvas, and the parameter box it shows.
struct Frame {
    /// Left, top, width, height in pixels.
    rect: [f64; 4],
    /// x0, x1 and y0, y1 of the box (y scaled).
    bbox: [f64; 4],
    /// The factor of the y values.
    y_factor: f64,
}

impl Frame {
    /// The canvas position of the parameter point `p` (y unscaled).
    fn map(&self, p: [f64; 2]) -> [f64; 2] {
        let [l, t, w, h] = self.rect;
        let [x0, x1, y0, y1] = self.bbox;
        [
            l + (p[0] - x0) / (x1 - x0) * w,
            t + h - (p[1] * self.y_factor - y0) / (y1 - y0) * h,
        ]
    }

    /// Whether the canvas position `c` lies in the plot area.
    fn contains(&self, c: [f64; 2]) -> bool {
        let [l, t, w, h] = self.rect;
        (l..=l + w).contains(&c[0]) && (t..=t + h).contains(&c[1])
    }
}

/// The bounding box `[left, top, width, height]` of the pixels where `a` and `b` differ.
fn differing_box(a: &Canvas, b: &Canvas) -> Option<[f64; 4]> {
    let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0, 0);
    for (k, (pa, pb)) in a.rgb.chunks_exact(3).zip(b.rgb.chunks_exact(3)).enumerate() {
        if pa != pb {
            let (x, y) = (k as u32 % a.width, k as u32 / a.width);
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
        }
    }
    (x0 <= x1).then(|| [x0, y0, x1 - x0 + 1, y1 - y0 + 1].map(f64::from))
}

/// Renders `panel`: the colour map of the module documentation, `width` pixels wide, titled
/// by `quantity`, its marks and a legend under it.
///
/// # Errors
/// [`PngError::Input`] for fewer than two grid values along an axis or a value count that is
/// not the grid's, otherwise as [`render_field`].
pub fn render_map(panel: &MapPanel, quantity: &str, width: u32) -> Result<Canvas, PngError> {
    let (canvas, frame) = draw_map(panel, quantity, width)?;
    let scale = if width >= 480 { 2.0 } else { 1.0 };
    Ok(with_legend(canvas, &frame, panel, scale))
}

/// The map of [`render_map`] and its marks, without the legend, and where its plot area lies.
fn draw_map(panel: &MapPanel, quantity: &str, width: u32) -> Result<(Canvas, Frame), PngError> {
    let [xs, ys] = &panel.axes;
    if xs.len() < 2 || ys.len() < 2 || panel.values.len() != xs.len() * ys.len() {
        return Err(PngError::Input(format!(
            "a misfit map needs at least 2 x 2 grid values and one misfit per point ({} x {} grid, {} values)",
            xs.len(),
            ys.len(),
            panel.values.len()
        )));
    }
    let span = |v: &[f64]| (v[v.len() - 1] - v[0]).abs().max(f64::MIN_POSITIVE);
    // y scaled by a power of ten so that the map is roughly square, as io::plot's grid maps.
    let exp = (span(xs) / span(ys)).log10().round() as i32;
    let y_factor = 10f64.powi(exp);
    let bbox = [
        xs[0],
        xs[xs.len() - 1],
        ys[0] * y_factor,
        ys[ys.len() - 1] * y_factor,
    ];
    let y_name = if exp == 0 {
        panel.keys[1].clone()
    } else {
        format!("{} x 1e{exp}", panel.keys[1])
    };
    let title = format!("{quantity} (x: {}, y: {y_name})", panel.keys[0]);
    let finite = panel.values.iter().copied().filter(|v| v.is_finite());
    let range = finite.fold(None, |r: Option<(f64, f64)>, v| {
        Some(r.map_or((v, v), |(a, b)| (a.min(v), b.max(v))))
    });
    let (lo, hi) = match range {
        Some((a, b)) if a < b => (a, b),
        Some((a, _)) => (a - 0.5, a + 0.5),
        None => (0.0, 1.0),
    };
    let corners = [
        [bbox[0], bbox[2]],
        [bbox[1], bbox[2]],
        [bbox[1], bbox[3]],
        [bbox[0], bbox[3]],
    ];
    let (grey, dark) = ([f64::NAN; 4], [lo; 4]);
    let image = |values: &[f64; 4]| {
        render_field(&FieldImage {
            points: &corners,
            triangles: &[[0, 1, 2], [0, 2, 3]],
            values,
            range: Some((lo, hi)),
            colormap: Colormap::Viridis,
            title: &title,
            width,
            draw_edges: false,
        })
    };
    let mut canvas = image(&grey)?;
    let other = image(&dark)?;
    let rect = differing_box(&canvas, &other)
        .ok_or_else(|| PngError::Input("the map's plot area was not found".into()))?;
    let frame = Frame {
        rect,
        bbox,
        y_factor,
    };
    paint_misfit(&mut canvas, &frame, panel, (lo, hi));
    let scale = if width >= 480 { 2.0 } else { 1.0 };
    draw_marks(&mut canvas, &frame, panel, scale);
    Ok((canvas, frame))
}

/// Colours every pixel of the plot area by [`masked_bilinear`] at its centre.
fn paint_misfit(canvas: &mut Canvas, frame: &Frame, panel: &MapPanel, (lo, hi): (f64, f64)) {
    let [l, t, w, h] = frame.rect;
    let [x0, x1, y0, y1] = frame.bbox;
    let [xs, ys] = &panel.axes;
    for r in 0..h as i32 {
        let y = (y1 - (f64::from(r) + 0.5) / h * (y1 - y0)) / frame.y_factor;
        for c in 0..w as i32 {
            let x = x0 + (f64::from(c) + 0.5) / w * (x1 - x0);
            let v = masked_bilinear(xs, ys, &panel.values, x, y);
            let colour = Colormap::Viridis.rgb((v - lo) / (hi - lo));
            canvas.fill_rect(l as i32 + c, t as i32 + r, 1, 1, colour);
        }
    }
}

/// A filled disc of radius `r` at canvas position `c` (a 32-gon).
fn disc(canvas: &mut Canvas, c: [f64; 2], r: f64, colour: [u8; 3]) {
    let at = |k: usize| {
        let a = std::f64::consts::TAU * k as f64 / 32.0;
        [c[0] + r * a.cos(), c[1] + r * a.sin()]
    };
    for k in 0..32 {
        canvas.fill_triangle_with([c, at(k), at(k + 1)], |_| colour);
    }
}

/// A white cross with arms of `arm` pixels and a black shadow, at `c`.
fn cross(canvas: &mut Canvas, c: [f64; 2], arm: f64) {
    let [x, y] = c;
    for (d, colour) in [(1.0, INK), (0.0, WHITE)] {
        for s in [0.0, 0.5] {
            let (x, y) = (x + d + s, y + s);
            canvas.line([x - arm, y - arm], [x + arm, y + arm], colour);
            canvas.line([x - arm, y + arm], [x + arm, y - arm], colour);
        }
    }
}

/// The estimate's mark: a white disc ringed in black.
fn estimate_mark(canvas: &mut Canvas, c: [f64; 2], scale: f64) {
    disc(canvas, c, 4.0 * scale, INK);
    disc(canvas, c, 4.0 * scale - 1.5, WHITE);
}

/// A Nelder–Mead evaluation's mark: a small black dot with a white rim.
fn evaluation_mark(canvas: &mut Canvas, c: [f64; 2], scale: f64) {
    disc(canvas, c, 1.5 * scale + 1.0, WHITE);
    disc(canvas, c, 1.5 * scale, INK);
}

/// The polyline `pts` (canvas positions) in white over a black shadow, segments with an end
/// outside the plot area left out.
fn white_polyline(canvas: &mut Canvas, frame: &Frame, pts: &[[f64; 2]], scale: f64) {
    for (d, colour) in [(1.0, INK), (0.0, WHITE)] {
        for w in pts.windows(2) {
            if !(frame.contains(w[0]) && frame.contains(w[1])) {
                continue;
            }
            for s in 0..scale as usize {
                let o = d + s as f64 * 0.7;
                canvas.line(
                    [w[0][0] + o, w[0][1] + o],
                    [w[1][0] + o, w[1][1] + o],
                    colour,
                );
            }
        }
    }
}

/// The ellipse, the Nelder–Mead evaluations, the best grid point and the estimate, in that
/// order (the estimate on top), each only inside the plot area.
fn draw_marks(canvas: &mut Canvas, frame: &Frame, panel: &MapPanel, scale: f64) {
    if let Some(e) = &panel.ellipse {
        let pts: Vec<[f64; 2]> = e.iter().map(|&p| frame.map(p)).collect();
        white_polyline(canvas, frame, &pts, scale);
    }
    for &p in &panel.local {
        let c = frame.map(p);
        if frame.contains(c) {
            evaluation_mark(canvas, c, scale);
        }
    }
    if let Some(c) = panel.best_grid.map(|p| frame.map(p)) {
        cross(canvas, c, 4.0 * scale);
    }
    if let Some(c) = panel.estimate.map(|p| frame.map(p)) {
        if frame.contains(c) {
            estimate_mark(canvas, c, scale);
        }
    }
}

/// `canvas` with a legend strip under it: one entry per kind of mark the panel has, each
/// mark on a swatch of the map's middle colour (grey for the infeasible region).
fn with_legend(canvas: Canvas, frame: &Frame, panel: &MapPanel, scale: f64) -> Canvas {
    let s = scale as u32;
    let g = 8 * s;
    let in_box = panel
        .local
        .iter()
        .filter(|&&p| frame.contains(frame.map(p)))
        .count();
    let mut entries: Vec<(u8, String)> = Vec::new();
    if panel.best_grid.is_some() {
        entries.push((0, "best grid point".into()));
    }
    if panel.estimate.is_some() {
        entries.push((1, "estimate (after Nelder–Mead)".into()));
    }
    if in_box > 0 {
        entries.push((2, format!("Nelder–Mead evaluations ({in_box})")));
    }
    if panel.ellipse.is_some() {
        entries.push((3, "95 % confidence ellipse".into()));
    }
    entries.push((4, "infeasible (nearest grid point)".into()));
    let row = g + g / 2;
    let extra = row * entries.len() as u32 + g;
    let mut out = Canvas::new(canvas.width, canvas.height + extra);
    out.rgb[..canvas.rgb.len()].copy_from_slice(&canvas.rgb);
    let (x, swatch) = (2 * g as i32, 3 * g);
    for (k, (kind, label)) in entries.iter().enumerate() {
        let y = (canvas.height + row * k as u32) as i32;
        let fill = if *kind == 4 {
            Colormap::Viridis.rgb(f64::NAN)
        } else {
            Colormap::Viridis.rgb(0.5)
        };
        out.fill_rect(x, y, swatch, g + 2, fill);
        let c = [
            f64::from(x) + f64::from(swatch) / 2.0,
            f64::from(y) + f64::from(g + 2) / 2.0,
        ];
        match kind {
            0 => cross(&mut out, c, 3.0 * scale),
            1 => estimate_mark(&mut out, c, scale),
            2 => evaluation_mark(&mut out, c, scale),
            3 => {
                let half = f64::from(swatch) / 2.0 - 3.0;
                let seg = [[c[0] - half, c[1]], [c[0] + half, c[1]]];
                let frame = Frame {
                    rect: [0.0, 0.0, f64::from(out.width), f64::from(out.height)],
                    bbox: [0.0, 1.0, 0.0, 1.0],
                    y_factor: 1.0,
                };
                white_polyline(&mut out, &frame, &seg, scale);
            }
            _ => {}
        }
        out.text(x + swatch as i32 + g as i32 / 2, y + 1, label, INK, s);
    }
    out
}

/// Splits `points` by NaN, so that a series draws them as separate dots.
fn dots(points: impl Iterator<Item = [f64; 2]>) -> Vec<[f64; 2]> {
    points.flat_map(|p| [p, [f64::NAN; 2]]).collect()
}

/// The one-parameter landscape: the grid's misfit, and once the fit is done the Nelder–Mead
/// evaluations, the estimate and its 95 % interval at the estimate's misfit.
fn line_landscape(
    p: &FittedParameter,
    grid: &[Evaluation],
    marks: Option<&SearchMarks>,
    covariance: Option<&[Vec<f64>]>,
) -> Result<Canvas, PngError> {
    let misfit = |e: &Evaluation| [e.values[0], e.rms.unwrap_or(f64::NAN)];
    let on_grid: Vec<[f64; 2]> = grid.iter().map(misfit).collect();
    let local: Vec<[f64; 2]> = marks.map_or(Vec::new(), |m| {
        let feasible = m.local.iter().filter(|e| e.status == Feasibility::Feasible);
        dots(feasible.map(misfit))
    });
    // The estimate as a vertical line over the misfits drawn, so that no dot hides it.
    let finite = on_grid
        .iter()
        .chain(&local)
        .map(|p| p[1])
        .filter(|r| r.is_finite());
    let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), r| {
        (a.min(r), b.max(r))
    });
    let estimate: Vec<[f64; 2]> = marks.filter(|_| lo <= hi).map_or(Vec::new(), |m| {
        let v = m.estimate.values[0];
        vec![[v, lo], [v, hi]]
    });
    let interval: Vec<[f64; 2]> = marks.zip(covariance).map_or(Vec::new(), |(m, c)| {
        let [v, r] = misfit(m.estimate);
        let half = 1.96 * c[0][0].max(0.0).sqrt();
        vec![[v - half, r], [v + half, r]]
    });
    let mut series = vec![Series {
        label: "RMS misfit over the grid",
        points: &on_grid,
        colour: None,
        markers: true,
    }];
    for (label, points, markers) in [
        ("Nelder–Mead evaluations", &local, true),
        ("estimate", &estimate, false),
        ("95 % interval", &interval, false),
    ] {
        if !points.is_empty() {
            series.push(Series {
                label,
                points,
                colour: None,
                markers,
            });
        }
    }
    render_line_plot(&LinePlot {
        title: "RMS misfit (gaps: infeasible)",
        x_label: &p.key,
        y_label: "RMS",
        series: &series,
        x_range: Some((p.from, p.to)),
        y_range: None,
        equal_aspect: false,
        legend: None,
        size: [640, 400],
    })
}

/// The least of `rms` (one value per grid point, the first parameter's index fastest, NaN
/// where infeasible) over every grid point with the same indices `(a, b)` of parameters `i`
/// and `j`: a profile of the misfit on the `counts[i] × counts[j]` grid, `i`'s index fastest
/// (NaN where every point is infeasible).
pub fn pair_profile(counts: &[usize], rms: &[f64], i: usize, j: usize) -> Vec<f64> {
    let mut profile = vec![f64::NAN; counts[i] * counts[j]];
    let mut index = vec![0; counts.len()];
    for (k, &r) in rms.iter().enumerate() {
        let mut rest = k;
        for (d, &n) in counts.iter().enumerate() {
            index[d] = rest % n;
            rest /= n;
        }
        let cell = &mut profile[index[j] * counts[i] + index[i]];
        if r.is_finite() && !(r >= *cell) {
            *cell = r;
        }
    }
    profile
}

/// One profile map per pair of parameters with more than one grid value, with the marks.
fn pair_profiles(
    fit: &FitFile,
    params: &[FittedParameter],
    grid: &[Evaluation],
    marks: Option<&SearchMarks>,
    covariance: Option<&[Vec<f64>]>,
) -> Result<Vec<Canvas>, PngError> {
    let counts: Vec<usize> = params.iter().map(|p| p.grid).collect();
    let rms: Vec<f64> = grid.iter().map(|e| e.rms.unwrap_or(f64::NAN)).collect();
    let mut panels = Vec::new();
    for i in 0..params.len() {
        for j in i + 1..params.len() {
            if params[i].grid < 2 || params[j].grid < 2 {
                continue;
            }
            let values = pair_profile(&counts, &rms, i, j);
            let panel = pair_panel(fit, [i, j], &values, grid, marks, covariance);
            panels.push(render_map(&panel, "least RMS misfit over the others", 400)?);
        }
    }
    Ok(panels)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Goal: a pair profile is the least misfit over the other parameters. On a 3 × 2 × 4
    /// grid with rms = a + 10 b + 100 |c − 2| (indices a, b, c), the (a, b) profile is
    /// a + 10 b (c = 2), the (a, c) profile 100 |c − 2| + a (b = 0); an all-infeasible (a, b)
    /// cell is NaN, an infeasible point elsewhere is skipped. Exact: only minima are taken.
    #[test]
    fn a_pair_profile_is_the_least_misfit_over_the_rest() {
        let counts = [3, 2, 4];
        let mut rms = Vec::new();
        for c in 0..4 {
            for b in 0..2 {
                for a in 0..3 {
                    rms.push(a as f64 + 10.0 * b as f64 + 100.0 * (c as f64 - 2.0).abs());
                }
            }
        }
        rms[0] = f64::NAN; // (0, 0, 0): infeasible, its (a, b) cell keeps c = 2's value
        let ab = pair_profile(&counts, &rms, 0, 1);
        assert_eq!(ab, vec![0.0, 1.0, 2.0, 10.0, 11.0, 12.0]);
        let ac = pair_profile(&counts, &rms, 0, 2);
        assert_eq!(ac[0], 210.0); // (a, c) = (0, 0): b = 0 is infeasible, b = 1 gives 210
        assert_eq!(ac[2 * 3 + 1], 1.0);
        let all_nan = vec![f64::NAN; rms.len()];
        assert!(pair_profile(&counts, &all_nan, 1, 2)
            .iter()
            .all(|v| v.is_nan()));
    }

    /// Goal: the map greys exactly the quarter-cells of infeasible grid points. On a 3 × 3
    /// grid over [0, 2]² with v = 1 + x + 10 y and (0, 0) infeasible: the grid points keep
    /// their values; a point nearer (0, 0) than any other grid point is NaN; a point of the
    /// same cell nearer (1, 0) is the bilinear interpolant renormalised over the three
    /// feasible corners, and a cell without infeasible corners is plain bilinear (exact for
    /// this linear v). Tolerance 1e-12: a few roundings of numbers below 30.
    #[test]
    fn grey_covers_only_the_infeasible_points_quarter_cells() {
        let axis = [0.0, 1.0, 2.0];
        let f = |x: f64, y: f64| 1.0 + x + 10.0 * y;
        let mut v: Vec<f64> = (0..9).map(|k| f((k % 3) as f64, (k / 3) as f64)).collect();
        v[0] = f64::NAN;
        for k in 1..9 {
            let (x, y) = ((k % 3) as f64, (k / 3) as f64);
            assert_eq!(masked_bilinear(&axis, &axis, &v, x, y), v[k]);
        }
        assert!(masked_bilinear(&axis, &axis, &v, 0.0, 0.0).is_nan());
        assert!(masked_bilinear(&axis, &axis, &v, 0.4, 0.45).is_nan());
        let (x, y) = (0.7, 0.2);
        let w = [
            (0.7 * 0.8, f(1.0, 0.0)),
            (0.3 * 0.2, f(0.0, 1.0)),
            (0.7 * 0.2, f(1.0, 1.0)),
        ];
        let want =
            w.iter().map(|(w, v)| w * v).sum::<f64>() / w.iter().map(|(w, _)| w).sum::<f64>();
        assert!((masked_bilinear(&axis, &axis, &v, x, y) - want).abs() < 1e-12);
        assert!((masked_bilinear(&axis, &axis, &v, 1.3, 1.6) - f(1.3, 1.6)).abs() < 1e-12);
        assert!(masked_bilinear(&axis, &axis, &v, 2.1, 1.0).is_nan());
    }

    /// Goal: every point of the drawn ellipse lies at the 95 % Mahalanobis radius of two
    /// parameters, (θ − θ*)ᵀ C⁻¹ (θ − θ*) = 5.991, for a correlated C (the documented fit's
    /// scales and correlation −0.98); a singular C (correlation 1) gives a segment and a
    /// non-positive variance none. Tolerance 1e-9 relative: C⁻¹ of a correlation of −0.98
    /// amplifies round-off by 1/(1 − 0.98²) ≈ 25.
    #[test]
    fn the_ellipse_is_the_95_percent_region_of_the_pair() {
        let (s1, s2, r) = (0.011, 0.00125, -0.98);
        let c = [[s1 * s1, r * s1 * s2], [r * s1 * s2, s2 * s2]];
        let det = c[0][0] * c[1][1] - c[0][1] * c[1][0];
        let e = confidence_ellipse([0.035, -0.0015], c, 64).unwrap();
        assert_eq!(e.len(), 65);
        assert_eq!(e[0], e[64]);
        for p in &e {
            let (dx, dy) = (p[0] - 0.035, p[1] + 0.0015);
            let m = (c[1][1] * dx * dx - 2.0 * c[0][1] * dx * dy + c[0][0] * dy * dy) / det;
            assert!((m / CHI2_2_95 - 1.0).abs() < 1e-9, "{m}");
        }
        let singular = [[1.0, 2.0], [2.0, 4.0]];
        let seg = confidence_ellipse([0.0, 0.0], singular, 8).unwrap();
        assert!(seg.iter().all(|p| (p[1] - 2.0 * p[0]).abs() < 1e-12));
        assert!(confidence_ellipse([0.0, 0.0], [[0.0, 0.0], [0.0, 1.0]], 8).is_none());
    }

    /// Goal: the picture greys only infeasible points and shows the marks where they are. A
    /// 5 × 5 map over the documented fit's box with the lower-left 2 × 2 grid points
    /// infeasible: the pixels at the feasible (0.15, −0.01) and in a feasible quarter of a
    /// cell with infeasible corners have colours of the map, those at infeasible grid points
    /// are grey; the estimate's disc is white at its centre; a legend strip lies under the map.
    #[test]
    fn the_map_greys_only_infeasible_points_and_marks_the_estimate() {
        let xs: Vec<f64> = (0..5).map(|k| -0.15 + 0.075 * k as f64).collect();
        let ys: Vec<f64> = (0..5).map(|k| -0.02 + 0.01 * k as f64).collect();
        let mut values = Vec::new();
        for (j, y) in ys.iter().enumerate() {
            for (i, x) in xs.iter().enumerate() {
                let misfit = 1.0 + x.abs() + 100.0 * y.abs();
                values.push(if i < 2 && j < 2 { f64::NAN } else { misfit });
            }
        }
        let bare = MapPanel {
            keys: ["diffusion.d1".into(), "diffusion.d2".into()],
            axes: [xs, ys],
            values,
            ..MapPanel::default()
        };
        let marked = MapPanel {
            best_grid: Some([0.0, 0.0]),
            estimate: Some([0.035, -0.0015]),
            local: vec![[0.03, 0.001], [0.04, -0.002]],
            ellipse: confidence_ellipse(
                [0.035, -0.0015],
                [[1.21e-4, -1.35e-5], [-1.35e-5, 1.5625e-6]],
                90,
            ),
            ..bare.clone()
        };
        let (plain, frame) = draw_map(&bare, "RMS misfit", 600).unwrap();
        let (with_marks, _) = draw_map(&marked, "RMS misfit", 600).unwrap();
        let at = |c: &Canvas, p: [f64; 2]| {
            let [l, t, w, h] = frame.rect;
            let [x, y] = frame.map(p);
            let x = x.clamp(l, l + w - 1.0) as u32;
            c.pixel(x, y.clamp(t, t + h - 1.0) as u32).unwrap()
        };
        let grey = Colormap::Viridis.rgb(f64::NAN);
        assert_ne!(at(&plain, [0.15, -0.01]), grey);
        assert_ne!(at(&plain, [-0.02, -0.008]), grey, "a feasible quarter-cell");
        assert_eq!(at(&plain, [-0.15, -0.02]), grey);
        assert_eq!(at(&plain, [-0.075, -0.01]), grey);
        assert_eq!(at(&with_marks, [0.035, -0.0015]), WHITE);
        let full = render_map(&marked, "RMS misfit", 600).unwrap();
        assert!(full.height > with_marks.height, "the legend");
    }
}
