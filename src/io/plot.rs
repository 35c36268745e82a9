//! Scientific figures drawn on a [`Canvas`]: tensor glyphs over a colour map (the paper's
//! Figure 5), spiral-tip trajectories with a zoomed inset (Figure 6) and x–y line plots.
//!
//! Everything here is built on the public layer of [`png`](super::png) ([`Canvas`],
//! [`Colormap`]) and follows its conventions: black ink, a title above the plot, ticks and
//! numeric labels outside the bottom and left edges of the framed plot area, vertical colour
//! bars (maximum at the top) with labels on their right, 8×8 bitmap text magnified ×2 for
//! figures at least 480 pixels wide, physical y pointing up.
//!
//! * [`render_tensor_glyphs`]: a scalar field (nodal or per cell) as a colour map, with one
//!   ellipse per [`Glyph`]. For a symmetric tensor
//!   $T = \lambda_1 e_1 e_1^\top + \lambda_2 e_2 e_2^\top$ the ellipse is
//!   $c + s\,(|\lambda_1| \cos\theta\, e_1 + |\lambda_2| \sin\theta\, e_2)$, with one scale
//!   $s$ for all glyphs chosen so that the largest semi-axis is 0.45 of the glyph spacing. An
//!   axis with $\lambda < 0$ (loss of ellipticity of a diffusion tensor) is drawn as a red
//!   dashed line and counted in the legend. The outline colour encodes a second scalar
//!   (e.g. the pressure) with its own colour bar.
//! * [`sample_glyph_points`]: a regular grid of glyph centres.
//! * [`render_trajectories`]: polylines on equal-aspect axes over a domain box, a legend, and
//!   an optional inset zooming into a rectangle that is marked (dashed) on the main axes.
//! * [`render_line_plot`]: x–y series with axes, ticks, axis labels and a legend.
//! * [`render_grid_map`]: a scalar over a tensor grid of two parameters (a sweep, a misfit
//!   landscape) as a colour map, the second parameter scaled by a power of ten so that the
//!   map is roughly square; grid cells split into two triangles each.
//! * [`symmetric_eigen`]: eigenvalues and unit eigenvectors of a symmetric 2×2 tensor.
//!
//! Pure drawing: nothing is read from files; save a figure with [`Canvas::save`].
//!
//! Limitations: text is horizontal only (the y-axis label sits above the axis), lines are
//! drawn as filled quadrilaterals with anti-aliased borders (no mitre joins, round joins for
//! strokes of 2 pixels or more), and the glyph spacing is found by an O(n²) search over the
//! centres (meant for at most a few thousand glyphs).

use nalgebra::Matrix2;

use super::png::trim_mantissa;
use super::png::{axis_ticks, bounding_box, BBox, Canvas, Colormap, PngError, Tick};
use crate::physics::diffusion::symmetric_eigenvalues;

/// Text, frame and tick colour (as in `png`).
const INK: [u8; 3] = [0, 0, 0];
/// The canvas background.
const WHITE: [u8; 3] = [255, 255, 255];
/// Frame of legends and of the inset panel.
const LIGHT_INK: [u8; 3] = [150, 150, 150];
/// Whether eigenvalue `l` of a tensor with eigenvalues `lambda` counts as negative: below
/// −10⁻⁹ of the largest |eigenvalue| (a zero eigenvalue with round-off, e.g. σ₂₂ of a uniaxial
/// stress, is not).
fn is_negative(lambda: [f64; 2], l: f64) -> bool {
    l < -1e-9 * lambda[0].abs().max(lambda[1].abs())
}

/// Colour of a glyph axis whose eigenvalue is negative.
pub const NEGATIVE_AXIS_RED: [u8; 3] = [255, 0, 0];
/// Default series colours (Okabe and Ito, colour-blind safe; yellow left out, black last).
pub const PALETTE: [[u8; 3]; 7] = [
    [0, 114, 178],
    [213, 94, 0],
    [0, 158, 115],
    [204, 121, 167],
    [230, 159, 0],
    [86, 180, 233],
    [0, 0, 0],
];
/// Largest accepted side of a plot area or canvas in pixels (as in `png`).
const MAX_SIDE: u32 = 8192;
/// Smallest usable side of a plot area in pixels.
const MIN_PLOT_SIDE: u32 = 16;
/// The largest glyph semi-axis as a fraction of the glyph spacing.
const GLYPH_FILL: f64 = 0.45;
/// Segments of a glyph ellipse.
const ELLIPSE_SEGMENTS: usize = 72;

// ---------------------------------------------------------------------------------------------
// Public data types
// ---------------------------------------------------------------------------------------------

/// One tensor glyph.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Glyph {
    /// Centre in physical coordinates (the same configuration as the mesh points).
    pub centre: [f64; 2],
    /// The symmetric tensor as `[xx, yy, xy]`.
    pub tensor: [f64; 3],
    /// The value that colours the outline through [`GlyphFigure::glyph_colormap`] (e.g. the
    /// pressure at the centre).
    pub colour_value: f64,
}

/// The background scalar of a glyph figure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Background<'a> {
    /// One value per mesh point, interpolated linearly in each triangle.
    Nodal(&'a [f64]),
    /// One value per triangle, constant in it.
    Cellwise(&'a [f64]),
}

/// A colour map of a scalar on a triangle mesh with tensor glyphs, drawn by
/// [`render_tensor_glyphs`].
#[derive(Debug, Clone, Copy)]
pub struct GlyphFigure<'a> {
    /// Node positions (may be a deformed configuration); the plotted region is their bounding
    /// box.
    pub points: &'a [[f64; 2]],
    /// Triangles as node indices.
    pub triangles: &'a [[usize; 3]],
    /// The background scalar, e.g. the Frobenius norm of the tensor.
    pub background: Background<'a>,
    /// Colour range of the background; `None`: min/max of its finite values.
    pub background_range: Option<(f64, f64)>,
    /// Colour map of the background.
    pub background_colormap: Colormap,
    /// Drawn above the background colour bar, e.g. `"|σ|"`.
    pub background_label: &'a str,
    /// The glyphs.
    pub glyphs: &'a [Glyph],
    /// Colour map of the glyph outlines.
    pub glyph_colormap: Colormap,
    /// Colour range of [`Glyph::colour_value`]; `None`: min/max of the finite values.
    pub glyph_range: Option<(f64, f64)>,
    /// Drawn above the glyph colour bar and in the legend, e.g. `"p"`; empty: no glyph
    /// colour bar (outlines of one colour).
    pub glyph_label: &'a str,
    /// Physical length of the longest semi-axis over all glyphs; `None`: 0.45 times the
    /// smallest distance between two glyph centres (0.1 of the larger side of the bounding
    /// box with fewer than two distinct centres).
    pub glyph_size: Option<f64>,
    /// What a negative eigenvalue means, for the legend: `"loss of ellipticity"` for a
    /// diffusion tensor, `"compression"` for a stress; empty: no such legend line (tensors
    /// that are positive by construction).
    pub negative_label: &'a str,
    /// Drawn above the plot.
    pub title: &'a str,
    /// Width of the plot area in pixels (`1..=8192`); the height follows the aspect ratio of
    /// the bounding box.
    pub width: u32,
}

/// A corner of a plot area, for legends and insets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Corner {
    /// Upper left.
    TopLeft,
    /// Upper right.
    TopRight,
    /// Lower left.
    BottomLeft,
    /// Lower right.
    BottomRight,
}

/// One x–y series: a polyline through `points`; a non-finite point breaks the line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Series<'a> {
    /// Legend entry; an empty label leaves the series out of the legend.
    pub label: &'a str,
    /// The points `(x, y)` in data coordinates.
    pub points: &'a [[f64; 2]],
    /// Line colour; `None`: the `k`-th colour of [`PALETTE`] for the `k`-th series.
    pub colour: Option<[u8; 3]>,
    /// Also draw a dot at every point.
    pub markers: bool,
}

/// An x–y line plot drawn by [`render_line_plot`].
#[derive(Debug, Clone, Copy)]
pub struct LinePlot<'a> {
    /// Drawn above the plot.
    pub title: &'a str,
    /// Drawn below the x tick labels (may be empty).
    pub x_label: &'a str,
    /// Drawn above the y axis (may be empty).
    pub y_label: &'a str,
    /// The series, drawn in order.
    pub series: &'a [Series<'a>],
    /// Range of the x axis; `None`: the finite data range widened by 4 % on each side.
    pub x_range: Option<(f64, f64)>,
    /// Range of the y axis; `None`: as for x.
    pub y_range: Option<(f64, f64)>,
    /// One physical unit is as long in x as in y (the plot area shrinks to fit).
    pub equal_aspect: bool,
    /// The corner of the legend box; `None`: the corner where it hides the least data.
    pub legend: Option<Corner>,
    /// Canvas size `[width, height]` in pixels (each `64..=8192`).
    pub size: [u32; 2],
}

/// A zoomed inset of a trajectory figure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inset {
    /// The zoomed region `[[x0, y0], [x1, y1]]` in data coordinates (e.g. the spiral core).
    pub region: [[f64; 2]; 2],
    /// The corner of the main plot area the inset panel sits in.
    pub corner: Corner,
    /// Width of the inset panel as a fraction of the main plot width (clamped to
    /// `[0.15, 0.7]`).
    pub fraction: f64,
}

/// Trajectories (e.g. spiral-tip paths) drawn by [`render_trajectories`].
#[derive(Debug, Clone, Copy)]
pub struct TrajectoryFigure<'a> {
    /// Drawn above the plot.
    pub title: &'a str,
    /// Drawn below the x tick labels (may be empty).
    pub x_label: &'a str,
    /// Drawn above the y axis (may be empty).
    pub y_label: &'a str,
    /// The trajectories; a dot marks the first finite point of each.
    pub trajectories: &'a [Series<'a>],
    /// The axes' box `[[x0, y0], [x1, y1]]`, e.g. `[[0, 0], [250, 250]]`; drawn with equal
    /// aspect.
    pub domain: [[f64; 2]; 2],
    /// An optional zoom panel.
    pub inset: Option<Inset>,
    /// The corner of the legend box (not the inset's); `None`: the other corner where it
    /// hides the least data.
    pub legend: Option<Corner>,
    /// Canvas size `[width, height]` in pixels (each `64..=8192`).
    pub size: [u32; 2],
}

// ---------------------------------------------------------------------------------------------
// Public functions
// ---------------------------------------------------------------------------------------------

/// Eigenvalues (ascending) and matching unit eigenvectors of the symmetric tensor
/// `t = [xx, yy, xy]`: `([λ_min, λ_max], [e_min, e_max])` with `T e = λ e`, `e_min` the
/// major eigenvector turned by +90°. An isotropic tensor gives the coordinate axes
/// (`e_max = [1, 0]`). Non-finite input gives non-finite output.
pub fn symmetric_eigen(t: [f64; 3]) -> ([f64; 2], [[f64; 2]; 2]) {
    let [a, c, b] = t;
    let lambda = symmetric_eigenvalues(&Matrix2::new(a, b, b, c));
    let hi = lambda[1];
    // Two candidate eigenvectors of λ_max (rows of T − λ I turned); take the better
    // conditioned one.
    let v1 = [b, hi - a];
    let v2 = [hi - c, b];
    let (n1, n2) = (v1[0].hypot(v1[1]), v2[0].hypot(v2[1]));
    let major = if n1.is_nan() || n2.is_nan() {
        [f64::NAN; 2]
    } else if n1.max(n2) == 0.0 {
        [1.0, 0.0]
    } else if n1 >= n2 {
        [v1[0] / n1, v1[1] / n1]
    } else {
        [v2[0] / n2, v2[1] / n2]
    };
    (lambda, [[-major[1], major[0]], major])
}

/// Cell-centred regular grid of glyph centres in `bbox = [[x0, y0], [x1, y1]]`:
/// `x_i = x0 + (i + ½)(x1 − x0)/n_x`, likewise y, row by row from the bottom
/// (`n_x · n_y` points; empty if either count is 0).
pub fn sample_glyph_points(bbox: [[f64; 2]; 2], n_x: usize, n_y: usize) -> Vec<[f64; 2]> {
    let [[x0, y0], [x1, y1]] = bbox;
    let (dx, dy) = ((x1 - x0) / n_x as f64, (y1 - y0) / n_y as f64);
    let mut out = Vec::with_capacity(n_x * n_y);
    for j in 0..n_y {
        for i in 0..n_x {
            out.push([x0 + (i as f64 + 0.5) * dx, y0 + (j as f64 + 0.5) * dy]);
        }
    }
    out
}

/// Renders `fig`: title on top; the background scalar as a colour map in a framed plot area
/// with axis ticks; one ellipse per glyph (semi-axes `s·|λ|` along the eigenvectors, outline
/// coloured by `colour_value`, a red dashed axis where `λ < 0`); on the right the background
/// colour bar and a half-height glyph colour bar, each with its label above; below, a legend
/// giving the scale `s` and the number of glyphs with a negative eigenvalue. Glyphs with a
/// non-finite centre or tensor are skipped.
///
/// # Errors
/// [`PngError::Input`] if the number of background values does not match the points (nodal)
/// or the triangles (per cell), a triangle refers to a missing node, the width is not in
/// `1..=8192`, no node position is finite, a colour range is not an ordered pair of finite
/// numbers, or `glyph_size` is given and not positive and finite.
pub fn render_tensor_glyphs(fig: &GlyphFigure) -> Result<Canvas, PngError> {
    let plan = GlyphPlan::new(fig)?;
    let mut canvas = Canvas::new(plan.width, plan.height);
    let ax = &plan.axes;
    draw_background(&mut canvas, fig, ax, plan.bg_range);
    let stroke = 1.0 + f64::from(plan.scale);
    let clip = ax.pixel_box();
    for g in fig.glyphs {
        draw_glyph(&mut canvas, g, &plan, stroke, &clip, fig.glyph_colormap);
    }
    canvas.frame(ax.x, ax.y, ax.w, ax.h, INK);
    draw_ticks(&mut canvas, ax, &plan.x_ticks, &plan.y_ticks, plan.scale);
    let s = plan.scale;
    let g = 8 * s as i32;
    let bars = if fig.glyph_label.is_empty() {
        vec![&plan.bg_bar]
    } else {
        vec![&plan.bg_bar, &plan.glyph_bar]
    };
    for bar in bars {
        draw_colour_bar(&mut canvas, bar, s);
        canvas.text(bar.x, bar.y - g - g / 2, bar.label, INK, s);
    }
    canvas.text(plan.title_x, plan.title_y, fig.title, INK, s);
    // Legend: the scale, then the meaning of a red dashed axis.
    let (lx, ly) = (plan.legend_x, plan.legend_y);
    canvas.text(lx, ly, &plan.legend_scale_text(fig), INK, s);
    if fig.negative_label.is_empty() {
        return Ok(canvas);
    }
    let y2 = ly + g + g / 2;
    let sample_w = f64::from(3 * g);
    let mid = f64::from(y2) + f64::from(g) / 2.0;
    stroke_dashed(
        &mut canvas,
        &[[f64::from(lx), mid], [f64::from(lx) + sample_w, mid]],
        stroke + 1.0,
        NEGATIVE_AXIS_RED,
        f64::from(2 * s + 2),
        f64::from(s + 1),
    );
    let text = format!(
        "eigenvalue < 0 ({}): {} of {} glyphs",
        fig.negative_label, plan.negative, plan.drawn
    );
    canvas.text(lx + 3 * g + g / 2, y2, &text, INK, s);
    Ok(canvas)
}

/// A scalar over the tensor grid `x × y` of two parameters, drawn by [`render_grid_map`].
#[derive(Debug, Clone, Copy)]
pub struct GridMap<'a> {
    /// What the colour shows (the title's start).
    pub quantity: &'a str,
    /// Name of the first parameter (the x axis).
    pub x_name: &'a str,
    /// Its values, increasing or decreasing (at least two).
    pub x: &'a [f64],
    /// Name of the second parameter (the y axis).
    pub y_name: &'a str,
    /// Its values (at least two).
    pub y: &'a [f64],
    /// One value per grid point, x varying fastest; not finite: drawn grey.
    pub values: &'a [f64],
    /// Labelled markers at parameter values `(x, y)`.
    pub markers: &'a [([f64; 2], String)],
    /// Width of the plot area in pixels.
    pub width: u32,
}

/// Two triangles per cell of an `n1 × n2` grid of points numbered with the first index
/// fastest (point (i, j) is `j n1 + i`).
pub fn grid_triangles(n1: usize, n2: usize) -> Vec<[usize; 3]> {
    let mut triangles = Vec::with_capacity(2 * n1.saturating_sub(1) * n2.saturating_sub(1));
    for j in 0..n2.saturating_sub(1) {
        for i in 0..n1.saturating_sub(1) {
            let a = j * n1 + i;
            triangles.push([a, a + 1, a + n1 + 1]);
            triangles.push([a, a + n1 + 1, a + n1]);
        }
    }
    triangles
}

/// Renders `map`: the values as a P1 field on the grid with y multiplied by 10^e, e the
/// rounded log₁₀ of the ratio of the x span to the y span, so that the tick labels are the
/// parameters' values (y's times 10^e, as the title states).
///
/// # Errors
/// [`PngError::Input`] for fewer than two values along an axis or a value count that is not
/// the grid's, otherwise as [`render_field`](super::png::render_field).
pub fn render_grid_map(map: &GridMap) -> Result<Canvas, PngError> {
    let (n1, n2) = (map.x.len(), map.y.len());
    if n1 < 2 || n2 < 2 || map.values.len() != n1 * n2 {
        return Err(PngError::Input(format!(
            "a grid map needs at least 2 x 2 values and one value per point ({n1} x {n2} grid, {} values)",
            map.values.len()
        )));
    }
    let span = |v: &[f64]| {
        let (lo, hi) = v
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        (hi - lo).abs().max(f64::MIN_POSITIVE)
    };
    let exp = (span(map.x) / span(map.y)).log10().round() as i32;
    let factor = 10f64.powi(exp);
    let points: Vec<[f64; 2]> = map
        .y
        .iter()
        .flat_map(|&b| map.x.iter().map(move |&a| [a, b * factor]))
        .collect();
    let triangles = grid_triangles(n1, n2);
    let y_axis = if exp == 0 {
        map.y_name.to_string()
    } else {
        format!("{} x 1e{exp}", map.y_name)
    };
    let title = format!(
        "{} (x: {}, y: {y_axis}; grey: none)",
        map.quantity, map.x_name
    );
    let markers: Vec<([f64; 2], String)> = map
        .markers
        .iter()
        .map(|([a, b], l)| ([*a, b * factor], l.clone()))
        .collect();
    let image = super::png::FieldImage {
        points: &points,
        triangles: &triangles,
        values: map.values,
        range: None,
        colormap: Colormap::Viridis,
        title: &title,
        width: map.width,
        draw_edges: false,
    };
    super::png::render_field_with_markers(&image, &markers)
}

/// Renders `plot`: title, framed axes with ticks and numeric labels, axis labels, the series
/// (clipped to the axes) and a legend box in the chosen corner.
///
/// # Errors
/// [`PngError::Input`] if a canvas side is not in `64..=8192`, the plot area left after the
/// margins is smaller than 16 pixels, or a given range is not an ordered pair of finite
/// numbers.
pub fn render_line_plot(plot: &LinePlot) -> Result<Canvas, PngError> {
    let x = axis_range(plot.x_range, plot.series.iter().map(|s| s.points), 0, "x")?;
    let y = axis_range(plot.y_range, plot.series.iter().map(|s| s.points), 1, "y")?;
    let bbox = BBox {
        x0: x.0,
        x1: x.1,
        y0: y.0,
        y1: y.1,
    };
    let spec = PanelSpec {
        size: plot.size,
        title: plot.title,
        x_label: plot.x_label,
        y_label: plot.y_label,
        bbox,
        equal_aspect: plot.equal_aspect,
    };
    let (mut canvas, panel) = draw_panel(&spec)?;
    draw_series_set(&mut canvas, &panel, plot.series, false);
    draw_legend(&mut canvas, &panel, plot.series, plot.legend, None);
    Ok(canvas)
}

/// Renders `fig`: the trajectories on equal-aspect axes over `domain` with ticks, numeric
/// labels and a legend; with an inset, the zoomed region is marked by a dashed rectangle on
/// the main axes and drawn again, with its own ticks, in a white panel in the inset's corner.
///
/// # Errors
/// [`PngError::Input`] if the domain or the inset region is not a box with finite,
/// increasing corners, the legend and the inset share a corner, or as for
/// [`render_line_plot`].
pub fn render_trajectories(fig: &TrajectoryFigure) -> Result<Canvas, PngError> {
    let bbox = BBox::from_corners(fig.domain, "domain")?;
    let spec = PanelSpec {
        size: fig.size,
        title: fig.title,
        x_label: fig.x_label,
        y_label: fig.y_label,
        bbox,
        equal_aspect: true,
    };
    let inset = match &fig.inset {
        Some(i) => {
            if Some(i.corner) == fig.legend {
                return Err(PngError::Input(format!(
                    "the legend and the inset are both in the {:?} corner",
                    i.corner
                )));
            }
            Some((i, BBox::from_corners(i.region, "inset region")?))
        }
        None => None,
    };
    let (mut canvas, panel) = draw_panel(&spec)?;
    draw_series_set(&mut canvas, &panel, fig.trajectories, true);
    if let Some((inset, region)) = inset {
        draw_zoom_marker(&mut canvas, &panel, &region);
        draw_inset(&mut canvas, &panel, inset, region, fig.trajectories);
    }
    let exclude = fig.inset.map(|i| i.corner);
    draw_legend(&mut canvas, &panel, fig.trajectories, fig.legend, exclude);
    Ok(canvas)
}

// ---------------------------------------------------------------------------------------------
// Geometry: data boxes, the data-to-pixel map, clipping
// ---------------------------------------------------------------------------------------------

impl BBox {
    /// The box with corners `[[x0, y0], [x1, y1]]`, which must be finite and increasing.
    fn from_corners(c: [[f64; 2]; 2], what: &str) -> Result<Self, PngError> {
        let [[x0, y0], [x1, y1]] = c;
        let ok = [x0, y0, x1, y1].iter().all(|v| v.is_finite()) && x1 > x0 && y1 > y0;
        if !ok {
            return Err(PngError::Input(format!(
                "{what} {c:?} is not a box with finite, increasing corners"
            )));
        }
        Ok(BBox { x0, x1, y0, y1 })
    }

    /// Whether `p` lies in the closed box.
    fn contains(&self, p: [f64; 2]) -> bool {
        (self.x0..=self.x1).contains(&p[0]) && (self.y0..=self.y1).contains(&p[1])
    }
}

/// A plot area on the canvas (top-left pixel `(x, y)`, `w × h` pixels) showing the data box
/// `b` with y up.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Axes {
    x: i32,
    y: i32,
    w: u32,
    h: u32,
    b: BBox,
}

impl Axes {
    /// Canvas position of data point `p`.
    fn map(&self, p: [f64; 2]) -> [f64; 2] {
        let b = &self.b;
        [
            f64::from(self.x) + (p[0] - b.x0) / (b.x1 - b.x0) * f64::from(self.w),
            f64::from(self.y) + f64::from(self.h)
                - (p[1] - b.y0) / (b.y1 - b.y0) * f64::from(self.h),
        ]
    }

    /// Pixels per data unit along x.
    fn pixels_per_unit_x(&self) -> f64 {
        f64::from(self.w) / (self.b.x1 - self.b.x0)
    }

    /// The plot area in canvas coordinates (y down), for clipping.
    fn pixel_box(&self) -> BBox {
        BBox {
            x0: f64::from(self.x),
            x1: f64::from(self.x) + f64::from(self.w),
            y0: f64::from(self.y),
            y1: f64::from(self.y) + f64::from(self.h),
        }
    }
}

/// The part of segment `a`–`b` inside `r` (Liang–Barsky); `None` if it misses `r` or an end
/// is not finite.
fn clip_segment(a: [f64; 2], b: [f64; 2], r: &BBox) -> Option<([f64; 2], [f64; 2])> {
    if !a.iter().chain(&b).all(|v| v.is_finite()) {
        return None;
    }
    let d = [b[0] - a[0], b[1] - a[1]];
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-d[0], a[0] - r.x0),
        (d[0], r.x1 - a[0]),
        (-d[1], a[1] - r.y0),
        (d[1], r.y1 - a[1]),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    (t0 <= t1).then(|| {
        (
            [a[0] + t0 * d[0], a[1] + t0 * d[1]],
            [a[0] + t1 * d[0], a[1] + t1 * d[1]],
        )
    })
}

// ---------------------------------------------------------------------------------------------
// Strokes
// ---------------------------------------------------------------------------------------------

/// Fills the quadrilateral `q` (convex, either orientation) with `c`.
fn fill_quad(canvas: &mut Canvas, q: [[f64; 2]; 4], c: [u8; 3]) {
    canvas.fill_triangle_with([q[0], q[1], q[2]], |_| c);
    canvas.fill_triangle_with([q[0], q[2], q[3]], |_| c);
}

/// Fills a disc of radius `r` around `p` (a 16-gon).
fn fill_disc(canvas: &mut Canvas, p: [f64; 2], r: f64, c: [u8; 3]) {
    const N: usize = 16;
    let at = |k: usize| {
        let a = k as f64 / N as f64 * std::f64::consts::TAU;
        [p[0] + r * a.cos(), p[1] + r * a.sin()]
    };
    for k in 0..N {
        canvas.fill_triangle_with([p, at(k), at(k + 1)], |_| c);
    }
}

/// A straight stroke of `width` pixels from `a` to `b` (canvas coordinates): a filled
/// quadrilateral with anti-aliased long edges; strokes under 1.5 pixels are plain
/// anti-aliased lines.
fn stroke_segment(canvas: &mut Canvas, a: [f64; 2], b: [f64; 2], width: f64, c: [u8; 3]) {
    if width < 1.5 {
        canvas.line(a, b, c);
        return;
    }
    let d = [b[0] - a[0], b[1] - a[1]];
    let len = d[0].hypot(d[1]);
    if !(len > 1e-9) {
        if len.is_finite() {
            fill_disc(canvas, a, width / 2.0, c);
        }
        return;
    }
    let n = [-d[1] / len * width / 2.0, d[0] / len * width / 2.0];
    let (ap, an) = ([a[0] + n[0], a[1] + n[1]], [a[0] - n[0], a[1] - n[1]]);
    let (bp, bn) = ([b[0] + n[0], b[1] + n[1]], [b[0] - n[0], b[1] - n[1]]);
    fill_quad(canvas, [ap, bp, bn, an], c);
    canvas.line(ap, bp, c);
    canvas.line(an, bn, c);
}

/// A polyline in canvas coordinates, clipped to `clip`, with round joins at interior
/// vertices inside `clip` (for strokes of 2 pixels or more); non-finite points break it.
fn stroke_polyline(canvas: &mut Canvas, pts: &[[f64; 2]], width: f64, c: [u8; 3], clip: &BBox) {
    for w in pts.windows(2) {
        if let Some((a, b)) = clip_segment(w[0], w[1], clip) {
            stroke_segment(canvas, a, b, width, c);
        }
    }
    if width >= 2.0 && pts.len() > 2 {
        for k in 1..pts.len() - 1 {
            let p = pts[k];
            let finite = [pts[k - 1], p, pts[k + 1]]
                .iter()
                .all(|q| q[0].is_finite() && q[1].is_finite());
            if finite && clip.contains(p) {
                fill_disc(canvas, p, width / 2.0, c);
            }
        }
    }
}

/// A dashed polyline in canvas coordinates: dashes of `on` pixels separated by `off`
/// pixels, the pattern running on across vertices and starting with a dash.
fn stroke_dashed(canvas: &mut Canvas, pts: &[[f64; 2]], width: f64, c: [u8; 3], on: f64, off: f64) {
    let period = on + off;
    if !(period > 0.0) {
        return;
    }
    let mut phase = 0.0; // arc length position within the pattern
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let d = [b[0] - a[0], b[1] - a[1]];
        let len = d[0].hypot(d[1]);
        if !(len > 0.0 && len.is_finite()) {
            continue;
        }
        let mut s = 0.0;
        while s < len {
            let in_dash = phase < on;
            let step = if in_dash { on - phase } else { period - phase }.min(len - s);
            if in_dash {
                let p = |t: f64| [a[0] + d[0] * t / len, a[1] + d[1] * t / len];
                stroke_segment(canvas, p(s), p(s + step), width, c);
            }
            s += step;
            phase = (phase + step) % period;
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Tick labels (the ticks themselves are png's `axis_ticks`)
// ---------------------------------------------------------------------------------------------

/// `v` with three significant digits, without trailing zeros ("0.0123", "4.5e-5", "120").
fn three_digits(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let e = v.abs().log10().floor();
    if (-2.0..5.0).contains(&e) {
        let decimals = (2.0 - e).max(0.0) as usize;
        let s = format!("{v:.decimals$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    } else {
        trim_mantissa(&format!("{v:.2e}"))
    }
}

/// Widest label of `ticks` in pixels.
fn max_label_width(ticks: &[Tick], scale: u32) -> u32 {
    ticks
        .iter()
        .map(|t| Canvas::text_width(&t.label, scale))
        .max()
        .unwrap_or(0)
}

/// Tick marks and labels below and left of the frame of `ax`.
fn draw_ticks(canvas: &mut Canvas, ax: &Axes, x_ticks: &[Tick], y_ticks: &[Tick], scale: u32) {
    let g = 8 * scale as i32;
    let tick_len = 3 * scale + 1;
    let bottom = ax.y + ax.h as i32 + 1;
    for t in x_ticks {
        let px = ax.map([t.value, ax.b.y0])[0].round() as i32;
        let x = px.clamp(ax.x, ax.x + ax.w as i32 - 1);
        canvas.fill_rect(x, bottom, 1, tick_len, INK);
        let w = Canvas::text_width(&t.label, scale) as i32;
        canvas.text(
            x - w / 2 + 1,
            bottom + tick_len as i32 + g / 2,
            &t.label,
            INK,
            scale,
        );
    }
    for t in y_ticks {
        let py = ax.map([ax.b.x0, t.value])[1].round() as i32;
        let y = py.clamp(ax.y, ax.y + ax.h as i32 - 1);
        let x = ax.x - 1 - tick_len as i32;
        canvas.fill_rect(x, y, tick_len, 1, INK);
        let w = Canvas::text_width(&t.label, scale) as i32;
        canvas.text(x - g / 2 - w, y - g / 2 + 1, &t.label, INK, scale);
    }
}

// ---------------------------------------------------------------------------------------------
// Colour ranges and bars
// ---------------------------------------------------------------------------------------------

/// The colour range `(lo, hi)`, `lo < hi`: the given one, or the finite min/max of `values`
/// (`(0, 1)` without finite values), widened around a constant.
fn colour_range(
    values: impl Iterator<Item = f64>,
    given: Option<(f64, f64)>,
    what: &str,
) -> Result<(f64, f64), PngError> {
    let (lo, hi) = match given {
        Some((lo, hi)) => {
            if !(lo.is_finite() && hi.is_finite()) || lo > hi {
                return Err(PngError::Input(format!(
                    "{what} range ({lo}, {hi}) is not an ordered pair of finite numbers"
                )));
            }
            (lo, hi)
        }
        None => finite_min_max(values).unwrap_or((0.0, 1.0)),
    };
    Ok(if lo < hi { (lo, hi) } else { widen(lo) })
}

/// Minimum and maximum of the finite values.
fn finite_min_max(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// A non-empty range around the constant `v`.
fn widen(v: f64) -> (f64, f64) {
    let d = if v == 0.0 { 1.0 } else { v.abs() * 0.1 };
    (v - d, v + d)
}

/// The range of one axis of a line plot: the given one, or the data range widened by 4 %.
fn axis_range<'a>(
    given: Option<(f64, f64)>,
    series: impl Iterator<Item = &'a [[f64; 2]]>,
    k: usize,
    what: &str,
) -> Result<(f64, f64), PngError> {
    match given {
        Some((lo, hi)) => {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(PngError::Input(format!(
                    "{what} range ({lo}, {hi}) is not an increasing pair of finite numbers"
                )));
            }
            Ok((lo, hi))
        }
        None => {
            let values = series.flat_map(|s| s.iter().map(move |p| p[k]));
            let (lo, hi) = match finite_min_max(values) {
                Some((lo, hi)) if lo < hi => (lo, hi),
                Some((v, _)) => widen(v),
                None => (0.0, 1.0),
            };
            let m = 0.04 * (hi - lo);
            Ok((lo - m, hi + m))
        }
    }
}

/// A vertical colour bar: position, size, map, range, ticks and label.
struct ColourBar<'a> {
    x: i32,
    y: i32,
    w: u32,
    h: u32,
    map: Colormap,
    range: (f64, f64),
    ticks: Vec<Tick>,
    label: &'a str,
}

/// The bar (maximum at the top), its frame, ticks and labels, as in `png`.
fn draw_colour_bar(canvas: &mut Canvas, bar: &ColourBar, scale: u32) {
    let h = bar.h.max(1);
    for r in 0..h {
        let t = 1.0 - (f64::from(r) + 0.5) / f64::from(h);
        canvas.fill_rect(bar.x, bar.y + r as i32, bar.w, 1, bar.map.rgb(t));
    }
    canvas.frame(bar.x, bar.y, bar.w, h, INK);
    let g = 8 * scale as i32;
    let tick_len = 3 * scale + 1;
    let right = bar.x + bar.w as i32 + 1;
    let (lo, hi) = bar.range;
    for t in &bar.ticks {
        let frac = (t.value - lo) / (hi - lo);
        let y = bar.y + ((1.0 - frac) * f64::from(h - 1)).round() as i32;
        canvas.fill_rect(right, y, tick_len, 1, INK);
        canvas.fill_rect(bar.x, y, tick_len.min(bar.w), 1, INK);
        canvas.text(
            right + tick_len as i32 + g / 2,
            y - g / 2 + 1,
            &t.label,
            INK,
            scale,
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Tensor glyph figure
// ---------------------------------------------------------------------------------------------

/// Everything decided before drawing a glyph figure.
struct GlyphPlan<'a> {
    scale: u32,
    width: u32,
    height: u32,
    axes: Axes,
    x_ticks: Vec<Tick>,
    y_ticks: Vec<Tick>,
    bg_range: (f64, f64),
    bg_bar: ColourBar<'a>,
    glyph_range: (f64, f64),
    glyph_bar: ColourBar<'a>,
    /// Physical semi-axis length per unit eigenvalue.
    glyph_scale: f64,
    title_x: i32,
    title_y: i32,
    legend_x: i32,
    legend_y: i32,
    /// Glyphs drawn (finite centre and tensor).
    drawn: usize,
    /// Drawn glyphs with a negative eigenvalue.
    negative: usize,
}

impl<'a> GlyphPlan<'a> {
    /// Validates `fig` and lays the figure out.
    fn new(fig: &GlyphFigure<'a>) -> Result<Self, PngError> {
        validate_glyph_figure(fig)?;
        let bbox = bounding_box(fig.points)
            .ok_or_else(|| PngError::Input("no finite node positions".to_string()))?;
        let bg_values = match fig.background {
            Background::Nodal(v) | Background::Cellwise(v) => v,
        };
        let bg_range = colour_range(
            bg_values.iter().copied(),
            fig.background_range,
            "background",
        )?;
        let glyph_range = colour_range(
            fig.glyphs.iter().map(|g| g.colour_value),
            fig.glyph_range,
            "glyph colour",
        )?;
        let finite: Vec<&Glyph> = fig.glyphs.iter().filter(|g| glyph_is_finite(g)).collect();
        let negative = finite
            .iter()
            .filter(|g| {
                let (l, _) = symmetric_eigen(g.tensor);
                is_negative(l, l[0])
            })
            .count();
        let glyph_scale = glyph_scale(fig, &finite, &bbox)?;

        let scale = if fig.width >= 480 { 2 } else { 1 };
        let g = 8 * scale;
        let pad = 2 * g;
        let tick_len = 3 * scale + 1;
        let lg = g / 2;
        let plot_w = fig.width;
        let plot_h = {
            let h = f64::from(plot_w) * (bbox.y1 - bbox.y0) / (bbox.x1 - bbox.x0);
            if h.is_finite() {
                h.round()
                    .clamp(f64::from(MIN_PLOT_SIDE), f64::from(MAX_SIDE)) as u32
            } else {
                plot_w
            }
        };
        let bar_h = plot_h.max(160 * scale);
        let glyph_bar_h = bar_h / 2;
        let x_ticks = axis_ticks(bbox.x0, bbox.x1, plot_w, scale, true);
        let y_ticks = axis_ticks(bbox.y0, bbox.y1, plot_h, scale, false);
        let bg_ticks = axis_ticks(bg_range.0, bg_range.1, bar_h, scale, false);
        let gl_ticks = axis_ticks(glyph_range.0, glyph_range.1, glyph_bar_h, scale, false);

        let left = (pad + max_label_width(&y_ticks, scale) + lg + tick_len + 1)
            .max(pad + max_label_width(&x_ticks, scale) / 2);
        let plot_y = pad + g + g + g + lg;
        let bar_w = 2 * g;
        let column = |ticks: &[Tick], label: &str| {
            (bar_w + 1 + tick_len + lg + max_label_width(ticks, scale))
                .max(Canvas::text_width(label, scale))
        };
        let bar1_x = left + plot_w + 1 + 2 * g;
        let bar2_x = bar1_x + column(&bg_ticks, fig.background_label) + 2 * g;
        let content_w = if fig.glyph_label.is_empty() {
            bar2_x - 2 * g + pad
        } else {
            bar2_x + column(&gl_ticks, fig.glyph_label) + pad
        };
        let below_plot = 1 + tick_len + lg + g + g;
        let legend_y = plot_y + plot_h.max(bar_h) + below_plot;
        let height = legend_y + 2 * g + lg + pad;
        let title_w = Canvas::text_width(fig.title, scale);
        let mut plan = GlyphPlan {
            scale,
            width: 0,
            height,
            axes: Axes {
                x: left as i32,
                y: plot_y as i32,
                w: plot_w,
                h: plot_h,
                b: bbox,
            },
            x_ticks,
            y_ticks,
            bg_range,
            bg_bar: ColourBar {
                x: bar1_x as i32,
                y: plot_y as i32,
                w: bar_w,
                h: bar_h,
                map: fig.background_colormap,
                range: bg_range,
                ticks: bg_ticks,
                label: fig.background_label,
            },
            glyph_range,
            glyph_bar: ColourBar {
                x: bar2_x as i32,
                y: plot_y as i32,
                w: bar_w,
                h: glyph_bar_h,
                map: fig.glyph_colormap,
                range: glyph_range,
                ticks: gl_ticks,
                label: fig.glyph_label,
            },
            glyph_scale,
            title_x: 0,
            title_y: pad as i32,
            legend_x: left as i32,
            legend_y: legend_y as i32,
            drawn: finite.len(),
            negative,
        };
        let legend_w = Canvas::text_width(&plan.legend_scale_text(fig), scale).max(
            3 * g
                + lg
                + Canvas::text_width(
                    "eigenvalue < 0 (loss of ellipticity): 0000 of 0000 glyphs",
                    scale,
                ),
        );
        let width = content_w
            .max(title_w.min(2 * MAX_SIDE) + 2 * pad)
            .max(left + legend_w + pad);
        let centre = left + plot_w / 2;
        let title_x = centre
            .saturating_sub(title_w / 2)
            .clamp(pad, width.saturating_sub(pad + title_w).max(pad));
        plan.width = width;
        plan.title_x = title_x as i32;
        Ok(plan)
    }

    /// The first legend line: the glyph scale and what colours the outlines.
    fn legend_scale_text(&self, fig: &GlyphFigure) -> String {
        let mut s = format!(
            "ellipse semi-axes = {} × |eigenvalues|",
            three_digits(self.glyph_scale)
        );
        if !fig.glyph_label.is_empty() {
            s.push_str(&format!(", outline colour: {}", fig.glyph_label));
        }
        s
    }
}

/// Lengths and indices of a glyph figure.
fn validate_glyph_figure(fig: &GlyphFigure) -> Result<(), PngError> {
    let n = fig.points.len();
    let (values, expected, what) = match fig.background {
        Background::Nodal(v) => (v, n, "points"),
        Background::Cellwise(v) => (v, fig.triangles.len(), "triangles"),
    };
    if values.len() != expected {
        return Err(PngError::Input(format!(
            "{} background values for {expected} {what}",
            values.len()
        )));
    }
    if let Some((k, t)) = fig
        .triangles
        .iter()
        .enumerate()
        .find(|(_, t)| t.iter().any(|&i| i >= n))
    {
        return Err(PngError::Input(format!(
            "triangle {k} {t:?} refers to a node beyond the {n} points"
        )));
    }
    if fig.width == 0 || fig.width > MAX_SIDE {
        return Err(PngError::Input(format!(
            "plot width {} is not in 1..={MAX_SIDE}",
            fig.width
        )));
    }
    if let Some(s) = fig.glyph_size {
        if !(s > 0.0 && s.is_finite()) {
            return Err(PngError::Input(format!(
                "glyph size {s} is not positive and finite"
            )));
        }
    }
    Ok(())
}

/// Whether a glyph's centre and tensor are finite.
fn glyph_is_finite(g: &Glyph) -> bool {
    g.centre.iter().chain(&g.tensor).all(|v| v.is_finite())
}

/// Physical semi-axis length per unit eigenvalue: the longest semi-axis becomes
/// `glyph_size`, or 0.45 of the smallest centre distance.
fn glyph_scale(fig: &GlyphFigure, glyphs: &[&Glyph], bbox: &BBox) -> Result<f64, PngError> {
    let largest = glyphs
        .iter()
        .map(|g| {
            let (l, _) = symmetric_eigen(g.tensor);
            l[0].abs().max(l[1].abs())
        })
        .fold(0.0f64, f64::max);
    let size = match fig.glyph_size {
        Some(s) => s,
        None => {
            let mut spacing = f64::INFINITY;
            for (i, a) in glyphs.iter().enumerate() {
                for b in &glyphs[i + 1..] {
                    let d = (a.centre[0] - b.centre[0]).hypot(a.centre[1] - b.centre[1]);
                    if d > 0.0 {
                        spacing = spacing.min(d);
                    }
                }
            }
            if spacing.is_finite() {
                GLYPH_FILL * spacing
            } else {
                0.1 * (bbox.x1 - bbox.x0).max(bbox.y1 - bbox.y0)
            }
        }
    };
    Ok(if largest > 0.0 { size / largest } else { 0.0 })
}

/// The background: interpolated per node, or constant per cell.
fn draw_background(canvas: &mut Canvas, fig: &GlyphFigure, ax: &Axes, (lo, hi): (f64, f64)) {
    let inv = 1.0 / (hi - lo);
    let map = fig.background_colormap;
    for (k, t) in fig.triangles.iter().enumerate() {
        let p = t.map(|i| ax.map(fig.points[i]));
        match fig.background {
            Background::Nodal(v) => {
                let v = t.map(|i| v[i]);
                canvas.fill_triangle_with(p, |l| {
                    map.rgb((l[0] * v[0] + l[1] * v[1] + l[2] * v[2] - lo) * inv)
                });
            }
            Background::Cellwise(v) => {
                let c = map.rgb((v[k] - lo) * inv);
                canvas.fill_triangle_with(p, |_| c);
            }
        }
    }
}

/// One glyph: a black halo, the outline in the glyph colour, then a red dashed line on a white
/// one along each axis with a negative eigenvalue; clipped to the plot area.
fn draw_glyph(
    canvas: &mut Canvas,
    g: &Glyph,
    plan: &GlyphPlan,
    stroke: f64,
    clip: &BBox,
    map: Colormap,
) {
    if !glyph_is_finite(g) {
        return;
    }
    let (lambda, e) = symmetric_eigen(g.tensor);
    let s = plan.glyph_scale;
    let (a, b) = (s * lambda[1].abs(), s * lambda[0].abs());
    let (u, v) = (e[1], e[0]);
    let c = g.centre;
    let ellipse: Vec<[f64; 2]> = (0..=ELLIPSE_SEGMENTS)
        .map(|k| {
            let th = k as f64 / ELLIPSE_SEGMENTS as f64 * std::f64::consts::TAU;
            let (co, si) = (a * th.cos(), b * th.sin());
            plan.axes
                .map([c[0] + co * u[0] + si * v[0], c[1] + co * u[1] + si * v[1]])
        })
        .collect();
    let (lo, hi) = plan.glyph_range;
    let colour = map.rgb((g.colour_value - lo) / (hi - lo));
    stroke_polyline(canvas, &ellipse, stroke + 2.0, INK, clip);
    stroke_polyline(canvas, &ellipse, stroke, colour, clip);
    let px = plan.axes.pixels_per_unit_x();
    for (l, dir) in lambda.iter().zip(&e) {
        if is_negative(lambda, *l) {
            let half = s * l.abs();
            let p = plan.axes.map([c[0] - half * dir[0], c[1] - half * dir[1]]);
            let q = plan.axes.map([c[0] + half * dir[0], c[1] + half * dir[1]]);
            if let Some((p, q)) = clip_segment(p, q, clip) {
                let dash = (half * px / 4.0).clamp(2.0, 3.0 * stroke + 2.0);
                // Red dashes on a white line: visible on any outline and background colour.
                stroke_segment(canvas, p, q, stroke + 2.0, WHITE);
                stroke_dashed(
                    canvas,
                    &[p, q],
                    stroke + 1.0,
                    NEGATIVE_AXIS_RED,
                    dash,
                    dash * 0.6,
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Axes panels, series, legends, insets
// ---------------------------------------------------------------------------------------------

/// What a framed axes panel needs.
struct PanelSpec<'a> {
    size: [u32; 2],
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    bbox: BBox,
    equal_aspect: bool,
}

/// A drawn axes panel.
struct Panel {
    axes: Axes,
    scale: u32,
}

/// Lays out and draws the title, frame, ticks and axis labels on a white canvas of the
/// requested size; the plot area is centred in the space the margins leave.
fn draw_panel(spec: &PanelSpec) -> Result<(Canvas, Panel), PngError> {
    let [width, height] = spec.size;
    for (side, what) in [(width, "width"), (height, "height")] {
        if !(64..=MAX_SIDE).contains(&side) {
            return Err(PngError::Input(format!(
                "canvas {what} {side} is not in 64..={MAX_SIDE}"
            )));
        }
    }
    let b = spec.bbox;
    let scale = if width.min(height) >= 480 { 2 } else { 1 };
    let g = 8 * scale;
    let pad = 2 * g;
    let lg = g / 2;
    let tick_len = 3 * scale + 1;
    let title_h = if spec.title.is_empty() { 0 } else { g + g };
    let y_label_h = if spec.y_label.is_empty() { 0 } else { g + g };
    let x_label_h = if spec.x_label.is_empty() { 0 } else { lg + g };
    let top = pad + title_h + y_label_h;
    let bottom = 1 + tick_len + lg + g + x_label_h + pad;
    let too_small = || {
        PngError::Input(format!(
            "canvas {width}x{height} leaves no plot area of at least {MIN_PLOT_SIDE} pixels"
        ))
    };
    let avail_h = height
        .checked_sub(top + bottom)
        .filter(|&h| h >= MIN_PLOT_SIDE)
        .ok_or_else(too_small)?;
    let y_ticks = axis_ticks(b.y0, b.y1, avail_h, scale, false);
    let left = pad + max_label_width(&y_ticks, scale) + lg + tick_len + 1;
    let right = pad + g;
    let avail_w = width
        .checked_sub(left + right)
        .filter(|&w| w >= MIN_PLOT_SIDE)
        .ok_or_else(too_small)?;
    let (mut w, mut h) = (avail_w, avail_h);
    if spec.equal_aspect {
        let aspect = (b.y1 - b.y0) / (b.x1 - b.x0);
        if f64::from(avail_h) > f64::from(avail_w) * aspect {
            h = (f64::from(avail_w) * aspect).round().max(1.0) as u32;
        } else {
            w = (f64::from(avail_h) / aspect).round().max(1.0) as u32;
        }
        if w < MIN_PLOT_SIDE || h < MIN_PLOT_SIDE {
            return Err(too_small());
        }
    }
    let axes = Axes {
        x: (left + (avail_w - w) / 2) as i32,
        y: (top + (avail_h - h) / 2) as i32,
        w,
        h,
        b,
    };
    let x_ticks = axis_ticks(b.x0, b.x1, w, scale, true);
    let y_ticks = axis_ticks(b.y0, b.y1, h, scale, false);
    let mut canvas = Canvas::new(width, height);
    canvas.frame(axes.x, axes.y, w, h, INK);
    draw_ticks(&mut canvas, &axes, &x_ticks, &y_ticks, scale);
    let (g, lg) = (g as i32, lg as i32);
    let centred = |s: &str| {
        let tw = Canvas::text_width(s, scale) as i32;
        (axes.x + w as i32 / 2 - tw / 2).clamp(lg, (width as i32 - tw - lg).max(lg))
    };
    if !spec.title.is_empty() {
        let y = axes.y - y_label_h as i32 - g - g;
        canvas.text(centred(spec.title), y, spec.title, INK, scale);
    }
    if !spec.y_label.is_empty() {
        let x =
            (axes.x - 1 - tick_len as i32 - lg - max_label_width(&y_ticks, scale) as i32).max(lg);
        canvas.text(x, axes.y - g - g, spec.y_label, INK, scale);
    }
    if !spec.x_label.is_empty() {
        let y = axes.y + h as i32 + 1 + tick_len as i32 + lg + g + lg;
        canvas.text(centred(spec.x_label), y, spec.x_label, INK, scale);
    }
    Ok((canvas, Panel { axes, scale }))
}

/// Line width of series in pixels.
fn series_width(scale: u32) -> f64 {
    f64::from(scale) + 0.5
}

/// The colour of series `k`.
fn series_colour(s: &Series, k: usize) -> [u8; 3] {
    s.colour.unwrap_or(PALETTE[k % PALETTE.len()])
}

/// Draws every series on `ax`, clipped to it; `start_dots` marks each first finite point.
fn draw_series_on(canvas: &mut Canvas, ax: &Axes, scale: u32, series: &[Series], start_dots: bool) {
    let width = series_width(scale);
    let clip = ax.pixel_box();
    for (k, s) in series.iter().enumerate() {
        let c = series_colour(s, k);
        let pts: Vec<[f64; 2]> = s.points.iter().map(|&p| ax.map(p)).collect();
        stroke_polyline(canvas, &pts, width, c, &clip);
        let dot = |canvas: &mut Canvas, p: [f64; 2], r: f64| {
            if p[0].is_finite() && p[1].is_finite() && clip.contains(p) {
                fill_disc(canvas, p, r, c);
            }
        };
        if s.markers {
            for &p in &pts {
                dot(canvas, p, width + 0.5);
            }
        }
        if start_dots {
            if let Some(&p) = pts.iter().find(|p| p[0].is_finite() && p[1].is_finite()) {
                dot(canvas, p, 2.0 * width);
            }
        }
    }
}

/// [`draw_series_on`] on the main axes of `panel`.
fn draw_series_set(canvas: &mut Canvas, panel: &Panel, series: &[Series], start_dots: bool) {
    draw_series_on(canvas, &panel.axes, panel.scale, series, start_dots);
}

/// A white legend box in `corner` of the plot area (`None`: the corner other than `exclude`
/// where the box hides the fewest data points, sampled along the segments): a line sample and
/// the label per series with a non-empty label.
fn draw_legend(
    canvas: &mut Canvas,
    panel: &Panel,
    series: &[Series],
    corner: Option<Corner>,
    exclude: Option<Corner>,
) {
    let entries: Vec<(&str, [u8; 3])> = series
        .iter()
        .enumerate()
        .filter(|(_, s)| !s.label.is_empty())
        .map(|(k, s)| (s.label, series_colour(s, k)))
        .collect();
    if entries.is_empty() {
        return;
    }
    let scale = panel.scale;
    let g = 8 * scale as i32;
    let lg = g / 2;
    let row = g + lg;
    let sample = 3 * g;
    let text_w = entries
        .iter()
        .map(|(l, _)| Canvas::text_width(l, scale) as i32)
        .max()
        .unwrap_or(0);
    let (bw, bh) = (
        lg + sample + lg + text_w + lg,
        lg + row * entries.len() as i32,
    );
    let corner = corner.unwrap_or_else(|| {
        let candidates = [
            Corner::TopRight,
            Corner::TopLeft,
            Corner::BottomRight,
            Corner::BottomLeft,
        ];
        let hidden = |c: Corner| {
            let (x, y) = corner_origin(&panel.axes, c, bw, bh, lg);
            let r = BBox {
                x0: f64::from(x),
                x1: f64::from(x + bw),
                y0: f64::from(y),
                y1: f64::from(y + bh),
            };
            series
                .iter()
                .flat_map(|s| s.points.windows(2))
                .flat_map(|w| {
                    (0..8).map(move |k| {
                        let t = f64::from(k) / 8.0;
                        let p = [
                            w[0][0] + t * (w[1][0] - w[0][0]),
                            w[0][1] + t * (w[1][1] - w[0][1]),
                        ];
                        panel.axes.map(p)
                    })
                })
                .filter(|p| r.contains(*p))
                .count()
        };
        candidates
            .into_iter()
            .filter(|&c| Some(c) != exclude)
            .min_by_key(|&c| hidden(c))
            .unwrap_or(Corner::TopRight)
    });
    let (x, y) = corner_origin(&panel.axes, corner, bw, bh, lg);
    canvas.fill_rect(x, y, bw as u32, bh as u32, WHITE);
    canvas.frame(x, y, bw as u32, bh as u32, LIGHT_INK);
    let width = series_width(scale);
    for (k, (label, c)) in entries.iter().enumerate() {
        let ty = y + lg + row * k as i32;
        let mid = f64::from(ty) + f64::from(g) / 2.0;
        let x0 = f64::from(x + lg);
        stroke_segment(canvas, [x0, mid], [x0 + f64::from(sample), mid], width, *c);
        canvas.text(x + lg + sample + lg, ty, label, INK, scale);
    }
}

/// Top-left pixel of a `w × h` box in `corner` of the plot area, `margin` pixels inside it.
fn corner_origin(ax: &Axes, corner: Corner, w: i32, h: i32, margin: i32) -> (i32, i32) {
    let (left, top) = (ax.x + margin, ax.y + margin);
    let right = ax.x + ax.w as i32 - margin - w;
    let bottom = ax.y + ax.h as i32 - margin - h;
    match corner {
        Corner::TopLeft => (left, top),
        Corner::TopRight => (right, top),
        Corner::BottomLeft => (left, bottom),
        Corner::BottomRight => (right, bottom),
    }
}

/// The zoomed region as a dashed rectangle on the main axes.
fn draw_zoom_marker(canvas: &mut Canvas, panel: &Panel, region: &BBox) {
    let ax = &panel.axes;
    let corners = [
        [region.x0, region.y0],
        [region.x1, region.y0],
        [region.x1, region.y1],
        [region.x0, region.y1],
        [region.x0, region.y0],
    ]
    .map(|p| ax.map(p));
    let s = f64::from(panel.scale);
    stroke_dashed(canvas, &corners, s, INK, 4.0 * s, 3.0 * s);
}

/// Layout of an inset panel.
struct InsetPlan {
    /// The whole white panel (labels included): top-left and size.
    panel: (i32, i32, u32, u32),
    axes: Axes,
    x_ticks: Vec<Tick>,
    y_ticks: Vec<Tick>,
}

/// Lays out an inset in its corner of the main axes; text at scale 1.
fn plan_inset(main: &Axes, inset: &Inset, region: BBox, scale: u32) -> InsetPlan {
    let s = 1;
    let tick_len = 3 * s + 1;
    let margin = 4 * scale as i32;
    let fraction = if inset.fraction.is_finite() {
        inset.fraction.clamp(0.15, 0.7)
    } else {
        0.35
    };
    let panel_w = (fraction * f64::from(main.w)).round() as u32;
    let aspect = (region.y1 - region.y0) / (region.x1 - region.x0);
    let mut y_label_w = 3 * 8;
    let mut plan = None;
    for _ in 0..2 {
        let ml = 6 + y_label_w + 4 + tick_len + 1;
        let mr = 12;
        let inner_w = panel_w.saturating_sub(ml + mr).max(MIN_PLOT_SIDE);
        let inner_h = ((f64::from(inner_w) * aspect).round() as u32)
            .clamp(MIN_PLOT_SIDE, main.h.saturating_sub(40).max(MIN_PLOT_SIDE));
        let (mt, mb) = (8, 1 + tick_len + 4 + 8 + 6);
        let x_ticks = axis_ticks(region.x0, region.x1, inner_w, s, true);
        let y_ticks = axis_ticks(region.y0, region.y1, inner_h, s, false);
        let (pw, ph) = (ml + inner_w + mr, mt + inner_h + mb);
        let (px, py) = corner_origin(main, inset.corner, pw as i32, ph as i32, margin);
        let axes = Axes {
            x: px + ml as i32,
            y: py + mt as i32,
            w: inner_w,
            h: inner_h,
            b: region,
        };
        y_label_w = max_label_width(&y_ticks, s);
        plan = Some(InsetPlan {
            panel: (px, py, pw, ph),
            axes,
            x_ticks,
            y_ticks,
        });
    }
    plan.expect("the loop runs")
}

/// The inset: a white panel with a light frame, framed axes with ticks at scale 1, the
/// trajectories clipped to the region.
fn draw_inset(canvas: &mut Canvas, panel: &Panel, inset: &Inset, region: BBox, series: &[Series]) {
    let plan = plan_inset(&panel.axes, inset, region, panel.scale);
    let (px, py, pw, ph) = plan.panel;
    canvas.fill_rect(px, py, pw, ph, WHITE);
    canvas.frame(px, py, pw, ph, LIGHT_INK);
    draw_series_on(canvas, &plan.axes, panel.scale, series, true);
    let a = &plan.axes;
    canvas.frame(a.x, a.y, a.w, a.h, INK);
    draw_ticks(canvas, a, &plan.x_ticks, &plan.y_ticks, 1);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pixel at canvas position `p` (floored).
    fn at(canvas: &Canvas, p: [f64; 2]) -> [u8; 3] {
        canvas
            .pixel(p[0].floor() as u32, p[1].floor() as u32)
            .expect("inside the canvas")
    }

    /// A square `[0, side]²` split into `n × n` squares of two triangles each.
    fn square_mesh(side: f64, n: usize) -> (Vec<[f64; 2]>, Vec<[usize; 3]>) {
        let h = side / n as f64;
        let mut points = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                points.push([i as f64 * h, j as f64 * h]);
            }
        }
        let id = |i: usize, j: usize| j * (n + 1) + i;
        let mut triangles = Vec::new();
        for j in 0..n {
            for i in 0..n {
                triangles.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                triangles.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        (points, triangles)
    }

    /// One glyph at (50, 50) on a constant background over [0, 100]², longest semi-axis 30.
    fn one_glyph_figure<'a>(
        points: &'a [[f64; 2]],
        triangles: &'a [[usize; 3]],
        background: &'a [f64],
        glyphs: &'a [Glyph],
    ) -> GlyphFigure<'a> {
        GlyphFigure {
            points,
            triangles,
            background: Background::Nodal(background),
            background_range: Some((0.0, 1.0)),
            background_colormap: Colormap::Viridis,
            background_label: "|T|",
            glyphs,
            glyph_colormap: Colormap::Coolwarm,
            glyph_range: Some((0.0, 1.0)),
            glyph_label: "p",
            glyph_size: Some(30.0),
            negative_label: "loss of ellipticity",
            title: "glyph test",
            width: 400,
        }
    }

    #[test]
    fn eigen_decomposition_of_symmetric_tensors() {
        let cases = [
            [2.0, 1.0, 0.0],
            [1.0, 2.0, 0.0],
            [1.5, 1.5, 0.5],
            [2.0, -1.0, 0.0],
            [0.3, -0.7, 1.1],
            [1.0, 1.0, 0.0],
            [1.0, 1.0, 1e-12],
        ];
        for t in cases {
            let (l, e) = symmetric_eigen(t);
            assert!(l[0] <= l[1]);
            let m = Matrix2::new(t[0], t[2], t[2], t[1]);
            assert_eq!(l, symmetric_eigenvalues(&m));
            for k in 0..2 {
                let v = nalgebra::Vector2::new(e[k][0], e[k][1]);
                assert!((v.norm() - 1.0).abs() < 1e-12, "{t:?}");
                assert!((m * v - v * l[k]).norm() < 1e-12, "{t:?} eigenpair {k}");
            }
            // Right-handed: e_min is e_max turned by +90°.
            assert_eq!(e[0], [-e[1][1], e[1][0]]);
        }
        let (l, e) = symmetric_eigen([1.5, 1.5, 0.5]);
        assert!((l[1] - 2.0).abs() < 1e-14 && (l[0] - 1.0).abs() < 1e-14);
        let r = std::f64::consts::FRAC_1_SQRT_2;
        assert!((e[1][0].abs() - r).abs() < 1e-14 && (e[1][0] - e[1][1]).abs() < 1e-14);
        assert_eq!(symmetric_eigen([1.0, 1.0, 0.0]).1[1], [1.0, 0.0]);
        assert!(symmetric_eigen([f64::NAN, 1.0, 0.0]).0[0].is_nan());
    }

    #[test]
    fn glyph_sample_grid_is_cell_centred() {
        let p = sample_glyph_points([[0.0, 10.0], [100.0, 30.0]], 4, 2);
        assert_eq!(p.len(), 8);
        assert_eq!(p[0], [12.5, 15.0]);
        assert_eq!(p[3], [87.5, 15.0]);
        assert_eq!(p[4], [12.5, 25.0]);
        assert_eq!(p[7], [87.5, 25.0]);
        assert!(sample_glyph_points([[0.0, 0.0], [1.0, 1.0]], 0, 3).is_empty());
    }

    #[test]
    fn glyph_major_axis_ends_are_drawn_and_rotate_with_the_tensor() {
        let (points, triangles) = square_mesh(100.0, 4);
        let background = vec![0.0; points.len()];
        let bg = Colormap::Viridis.rgb(0.0);
        let outline = Colormap::Coolwarm.rgb(1.0);
        let end = |ax: &Axes, d: [f64; 2], r: f64| ax.map([50.0 + r * d[0], 50.0 + r * d[1]]);
        let r45 = std::f64::consts::FRAC_1_SQRT_2;
        // (tensor, major direction, minor direction); the longest semi-axis is 30 (λ = 2).
        let cases = [
            ([2.0, 1.0, 0.0], [1.0, 0.0], [0.0, 1.0]),
            ([1.0, 2.0, 0.0], [0.0, 1.0], [1.0, 0.0]),
            ([1.5, 1.5, 0.5], [r45, r45], [-r45, r45]),
        ];
        for (tensor, major, minor) in cases {
            let glyphs = [Glyph {
                centre: [50.0, 50.0],
                tensor,
                colour_value: 1.0,
            }];
            let fig = one_glyph_figure(&points, &triangles, &background, &glyphs);
            let plan = GlyphPlan::new(&fig).unwrap();
            assert!((plan.glyph_scale - 15.0).abs() < 1e-12);
            let canvas = render_tensor_glyphs(&fig).unwrap();
            let ax = plan.axes;
            let ppu = ax.pixels_per_unit_x();
            for sign in [1.0, -1.0] {
                let (maj, min) = (
                    [sign * major[0], sign * major[1]],
                    [sign * minor[0], sign * minor[1]],
                );
                // On the outline at the ends of both axes: the outline colour.
                assert_eq!(
                    at(&canvas, end(&ax, maj, 30.0)),
                    outline,
                    "{tensor:?} major end"
                );
                assert_eq!(
                    at(&canvas, end(&ax, min, 15.0)),
                    outline,
                    "{tensor:?} minor end"
                );
                // Just beyond the ends (4 pixels past the 30-unit end): background.
                assert_eq!(
                    at(&canvas, end(&ax, maj, 30.0 + 4.0 / ppu)),
                    bg,
                    "{tensor:?}"
                );
                assert_eq!(
                    at(&canvas, end(&ax, min, 15.0 + 4.0 / ppu)),
                    bg,
                    "{tensor:?}"
                );
                // The major length along the minor direction is outside the ellipse.
                assert_eq!(
                    at(&canvas, end(&ax, min, 30.0)),
                    bg,
                    "{tensor:?} swapped axes"
                );
                // Inside the ellipse: background, no fill.
                assert_eq!(at(&canvas, end(&ax, maj, 15.0)), bg, "{tensor:?} interior");
            }
            // A positive definite tensor draws no red.
            let red = (0..ax.h)
                .flat_map(|y| (0..ax.w).map(move |x| (x, y)))
                .filter(|&(x, y)| {
                    canvas.pixel(ax.x as u32 + x, ax.y as u32 + y) == Some(NEGATIVE_AXIS_RED)
                })
                .count();
            assert_eq!(red, 0, "{tensor:?}: red in the plot area");
        }
    }

    #[test]
    fn negative_eigenvalue_axis_is_red_and_dashed() {
        let (points, triangles) = square_mesh(100.0, 4);
        let background = vec![0.0; points.len()];
        let glyphs = [Glyph {
            centre: [50.0, 50.0],
            tensor: [2.0, -1.0, 0.0],
            colour_value: 0.0,
        }];
        let fig = one_glyph_figure(&points, &triangles, &background, &glyphs);
        let plan = GlyphPlan::new(&fig).unwrap();
        assert_eq!((plan.drawn, plan.negative), (1, 1));
        let canvas = render_tensor_glyphs(&fig).unwrap();
        let ax = plan.axes;
        // Walk the vertical (negative) axis through the centre: red dashes and gaps.
        let x = ax.map([50.0, 50.0])[0].floor() as u32;
        let (top, bottom) = (ax.map([50.0, 65.0])[1], ax.map([50.0, 35.0])[1]);
        let column: Vec<bool> = (top.ceil() as u32 + 1..bottom.floor() as u32 - 1)
            .map(|y| canvas.pixel(x, y) == Some(NEGATIVE_AXIS_RED))
            .collect();
        let red = column.iter().filter(|&&r| r).count();
        let switches = column.windows(2).filter(|w| w[0] != w[1]).count();
        assert!(red > column.len() / 3, "{red} red of {}", column.len());
        assert!(switches >= 4, "dashed: {switches} dash boundaries");
        // Nothing red along the positive (horizontal) axis away from the centre.
        let y = ax.map([50.0, 50.0])[1].floor() as u32;
        let x_in = ax.map([60.0, 50.0])[0].floor() as u32;
        assert_ne!(canvas.pixel(x_in, y), Some(NEGATIVE_AXIS_RED));
        // The outline passes the ends of the positive axis (semi-axis 30) in its colour, and
        // the red axis is as long as the outline's other semi-axis (|λ| s = 15): it starts with
        // a dash there and stops there.
        let outline = Colormap::Coolwarm.rgb(0.0);
        assert_eq!(at(&canvas, ax.map([80.0, 50.0])), outline);
        assert_eq!(at(&canvas, ax.map([20.0, 50.0])), outline);
        let beyond = 4.0 / ax.pixels_per_unit_x();
        let inside = 1.5 / ax.pixels_per_unit_x();
        assert_eq!(
            at(&canvas, ax.map([50.0, 35.0 + inside])),
            NEGATIVE_AXIS_RED
        );
        assert_ne!(
            at(&canvas, ax.map([50.0, 35.0 - beyond])),
            NEGATIVE_AXIS_RED
        );
    }

    #[test]
    fn cellwise_background_and_automatic_glyph_size() {
        let (points, triangles) = square_mesh(100.0, 2);
        let cells: Vec<f64> = (0..triangles.len()).map(|k| k as f64).collect();
        let centres = sample_glyph_points([[0.0, 0.0], [100.0, 100.0]], 2, 2);
        let glyphs: Vec<Glyph> = centres
            .iter()
            .map(|&centre| Glyph {
                centre,
                tensor: [4.0, 1.0, 0.0],
                colour_value: 0.5,
            })
            .collect();
        let mut fig = one_glyph_figure(&points, &triangles, &[], &glyphs);
        fig.background = Background::Cellwise(&cells);
        fig.background_range = None;
        fig.glyph_size = None;
        let plan = GlyphPlan::new(&fig).unwrap();
        // Spacing 50, largest semi-axis 0.45 · 50 for λ = 4.
        assert!((plan.glyph_scale - 0.45 * 50.0 / 4.0).abs() < 1e-12);
        assert_eq!(plan.bg_range, (0.0, 7.0));
        let canvas = render_tensor_glyphs(&fig).unwrap();
        // The lower-left cell (index 1: above the diagonal of the first square) is constant.
        let p = plan.axes.map([5.0, 20.0]);
        assert_eq!(at(&canvas, p), Colormap::Viridis.rgb(1.0 / 7.0));
        assert_eq!((canvas.width, canvas.height), (plan.width, plan.height));
        assert_eq!(&canvas.encode().unwrap()[..8], b"\x89PNG\r\n\x1a\n");
    }

    #[test]
    fn glyph_figure_rejects_inconsistent_input() {
        let (points, triangles) = square_mesh(100.0, 1);
        let glyphs = [];
        let short = [0.0; 3];
        let fig = one_glyph_figure(&points, &triangles, &short, &glyphs);
        assert!(matches!(
            render_tensor_glyphs(&fig),
            Err(PngError::Input(_))
        ));
        let values = [0.0; 4];
        let bad_tri = [[0, 1, 4]];
        let fig = one_glyph_figure(&points, &bad_tri, &values, &glyphs);
        assert!(matches!(
            render_tensor_glyphs(&fig),
            Err(PngError::Input(_))
        ));
        let mut fig = one_glyph_figure(&points, &triangles, &values, &glyphs);
        fig.glyph_size = Some(-1.0);
        assert!(matches!(
            render_tensor_glyphs(&fig),
            Err(PngError::Input(_))
        ));
        fig.glyph_size = None;
        fig.width = 0;
        assert!(matches!(
            render_tensor_glyphs(&fig),
            Err(PngError::Input(_))
        ));
    }

    /// Main axes of a trajectory figure, as laid out by `draw_panel`.
    fn trajectory_axes(fig: &TrajectoryFigure) -> Axes {
        let spec = PanelSpec {
            size: fig.size,
            title: fig.title,
            x_label: fig.x_label,
            y_label: fig.y_label,
            bbox: BBox::from_corners(fig.domain, "domain").unwrap(),
            equal_aspect: true,
        };
        draw_panel(&spec).unwrap().1.axes
    }

    #[test]
    fn trajectory_lines_pass_where_expected_and_the_inset_is_framed() {
        let blue = [0, 0, 255];
        let green = [0, 170, 0];
        let horizontal = [[20.0, 100.0], [230.0, 100.0]];
        let vertical = [[60.0, 20.0], [60.0, 230.0]];
        let series = [
            Series {
                label: "horizontal",
                points: &horizontal,
                colour: Some(blue),
                markers: false,
            },
            Series {
                label: "vertical",
                points: &vertical,
                colour: Some(green),
                markers: false,
            },
        ];
        let inset = Inset {
            region: [[100.0, 80.0], [150.0, 130.0]],
            corner: Corner::TopRight,
            fraction: 0.4,
        };
        let fig = TrajectoryFigure {
            title: "tip trajectories",
            x_label: "x",
            y_label: "y",
            trajectories: &series,
            domain: [[0.0, 0.0], [250.0, 250.0]],
            inset: Some(inset),
            legend: Some(Corner::BottomLeft),
            size: [640, 600],
        };
        let canvas = render_trajectories(&fig).unwrap();
        assert_eq!((canvas.width, canvas.height), (640, 600));
        let ax = trajectory_axes(&fig);
        assert_eq!(ax.w, ax.h, "equal aspect on a square domain");
        for x in [30.0, 90.0, 120.0, 200.0] {
            assert_eq!(at(&canvas, ax.map([x, 100.0])), blue, "x = {x}");
        }
        for y in [110.0, 150.0] {
            assert_eq!(at(&canvas, ax.map([60.0, y])), green, "y = {y}");
        }
        // Clipped at the ends, white away from the lines.
        assert_eq!(at(&canvas, ax.map([10.0, 100.0])), WHITE);
        assert_eq!(at(&canvas, ax.map([180.0, 60.0])), WHITE);
        // The inset: its axes frame is ink, the horizontal line crosses it at y = 100, the
        // vertical one (x = 60) is outside its region.
        let plan = plan_inset(
            &ax,
            &inset,
            BBox::from_corners(inset.region, "").unwrap(),
            2,
        );
        let ia = plan.axes;
        assert!(
            ia.x > ax.x + ax.w as i32 / 2 && ia.y < ax.y + ax.h as i32 / 2,
            "top right"
        );
        for k in 0..ia.w as i32 {
            assert_eq!(
                canvas.pixel((ia.x + k) as u32, (ia.y - 1) as u32),
                Some(INK)
            );
            assert_eq!(
                canvas.pixel((ia.x + k) as u32, ia.y as u32 + ia.h),
                Some(INK)
            );
        }
        for k in 0..ia.h as i32 {
            assert_eq!(
                canvas.pixel((ia.x - 1) as u32, (ia.y + k) as u32),
                Some(INK)
            );
        }
        assert_eq!(at(&canvas, ia.map([125.0, 100.0])), blue);
        assert_eq!(at(&canvas, ia.map([125.0, 120.0])), WHITE);
        // The zoomed region is marked on the main axes: ink dashes along its top edge.
        let y = ax.map([0.0, 130.0])[1].round() as u32;
        let (x0, x1) = (
            ax.map([100.0, 0.0])[0] as u32,
            ax.map([150.0, 0.0])[0] as u32,
        );
        let dark = (x0..x1)
            .filter(|&x| canvas.pixel(x, y).is_some_and(|p| p[0] < 80 && p[2] < 80))
            .count();
        assert!(
            dark > (x1 - x0) as usize / 3 && dark < (x1 - x0) as usize,
            "{dark}"
        );
        // The legend and the inset may not share a corner.
        let clash = TrajectoryFigure {
            legend: Some(Corner::TopRight),
            ..fig
        };
        assert!(matches!(
            render_trajectories(&clash),
            Err(PngError::Input(_))
        ));
    }

    #[test]
    fn line_plot_draws_series_legend_and_encodes() {
        let line: Vec<[f64; 2]> = (0..=10).map(|i| [i as f64, 2.0 * i as f64]).collect();
        let series = [Series {
            label: "y = 2x",
            points: &line,
            colour: None,
            markers: true,
        }];
        let plot = LinePlot {
            title: "test",
            x_label: "x",
            y_label: "y",
            series: &series,
            x_range: Some((0.0, 10.0)),
            y_range: Some((0.0, 20.0)),
            equal_aspect: false,
            legend: Some(Corner::TopLeft),
            size: [500, 300],
        };
        let canvas = render_line_plot(&plot).unwrap();
        assert_eq!((canvas.width, canvas.height), (500, 300));
        let spec = PanelSpec {
            size: plot.size,
            title: plot.title,
            x_label: plot.x_label,
            y_label: plot.y_label,
            bbox: BBox {
                x0: 0.0,
                x1: 10.0,
                y0: 0.0,
                y1: 20.0,
            },
            equal_aspect: false,
        };
        let ax = draw_panel(&spec).unwrap().1.axes;
        for x in [3.0, 5.5, 9.0] {
            assert_eq!(at(&canvas, ax.map([x, 2.0 * x])), PALETTE[0], "x = {x}");
        }
        assert_eq!(at(&canvas, ax.map([8.0, 4.0])), WHITE);
        // The legend's line sample near the top-left corner.
        let row = (ax.y + 4..ax.y + 40).any(|y| {
            (ax.x + 4..ax.x + 40).any(|x| canvas.pixel(x as u32, y as u32) == Some(PALETTE[0]))
        });
        assert!(row, "legend sample");
        assert_eq!(&canvas.encode().unwrap()[..8], b"\x89PNG\r\n\x1a\n");
        // An automatic legend avoids a series along the top: it goes to the lower right.
        let top: Vec<[f64; 2]> = (0..=10).map(|i| [i as f64, 19.0]).collect();
        let along_top = [Series {
            label: "top",
            points: &top,
            colour: Some([0, 0, 255]),
            markers: false,
        }];
        let auto = LinePlot {
            series: &along_top,
            legend: None,
            ..plot
        };
        let canvas = render_line_plot(&auto).unwrap();
        let blue_in = |x0: i32, x1: i32, y0: i32, y1: i32| {
            (y0..y1)
                .any(|y| (x0..x1).any(|x| canvas.pixel(x as u32, y as u32) == Some([0, 0, 255])))
        };
        let (right, bottom) = (ax.x + ax.w as i32, ax.y + ax.h as i32);
        assert!(
            blue_in(right - 100, right, bottom - 30, bottom),
            "legend lower right"
        );
        assert!(
            !blue_in(ax.x, right - 100, bottom - 30, bottom),
            "nothing lower left"
        );
        // Too small a canvas, a reversed range.
        let tiny = LinePlot {
            size: [64, 64],
            ..plot
        };
        assert!(matches!(render_line_plot(&tiny), Err(PngError::Input(_))));
        let reversed = LinePlot {
            x_range: Some((1.0, 0.0)),
            ..plot
        };
        assert!(matches!(
            render_line_plot(&reversed),
            Err(PngError::Input(_))
        ));
    }

    #[test]
    fn clipping_keeps_the_part_inside() {
        let r = BBox {
            x0: 0.0,
            x1: 10.0,
            y0: 0.0,
            y1: 10.0,
        };
        assert_eq!(
            clip_segment([-5.0, 5.0], [15.0, 5.0], &r),
            Some(([0.0, 5.0], [10.0, 5.0]))
        );
        assert_eq!(clip_segment([-5.0, -5.0], [-1.0, 20.0], &r), None);
        assert_eq!(clip_segment([f64::NAN, 0.0], [1.0, 1.0], &r), None);
        assert_eq!(
            clip_segment([2.0, 2.0], [3.0, 3.0], &r),
            Some(([2.0, 2.0], [3.0, 3.0]))
        );
    }

    #[test]
    fn labels_have_three_significant_digits() {
        assert_eq!(three_digits(12.345), "12.3");
        assert_eq!(three_digits(0.012345), "0.0123");
        assert_eq!(three_digits(120.0), "120");
        assert_eq!(three_digits(4.5e-5), "4.5e-5");
    }

    /// Colours used by a picture.
    fn distinct_colours(c: &Canvas) -> usize {
        let set: std::collections::HashSet<&[u8]> = c.rgb.chunks(3).collect();
        set.len()
    }

    /// Goal: the three figure kinds render a realistic input (glyphs over a field that loses
    /// ellipticity in a core, two meandering tip paths with a zoomed inset, a line plot of
    /// 1,500 points per series) at their requested sizes, with content (a blank or
    /// single-colour picture has at most a few colours; these have hundreds, from the colour
    /// maps), and save as PNG files that decode to the same size. Set
    /// `MEFSIM_PLOT_DEMO_DIR` to keep the pictures for a visual check.
    #[test]
    fn demo_figures_render_with_content() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = std::env::var_os("MEFSIM_PLOT_DEMO_DIR")
            .map(std::path::PathBuf::from)
            .unwrap_or_else(|| tmp.path().to_path_buf());
        std::fs::create_dir_all(&dir).unwrap();
        let check = |c: &Canvas, size: [u32; 2], name: &str| {
            assert_eq!([c.width, c.height], size, "{name}");
            let n = distinct_colours(c);
            assert!(n > 50, "{name}: {n} colours");
            c.save(&dir.join(name)).unwrap();
            let f = std::fs::File::open(dir.join(name)).unwrap();
            let info = png::Decoder::new(std::io::BufReader::new(f))
                .read_info()
                .unwrap()
                .info()
                .clone();
            assert_eq!([info.width, info.height], size, "{name} decoded");
        };
        // A synthetic stress on Ω = (0, 250)²: a tension band with a compressed core in which
        // the diffusion-like tensor loses ellipticity.
        let (points, triangles) = square_mesh(250.0, 40);
        let tensor = |p: [f64; 2]| {
            let (x, y) = ((p[0] - 125.0) / 125.0, (p[1] - 125.0) / 125.0);
            let r2 = x * x + y * y;
            let xx = 1.0 + 0.8 * x - 2.2 * (-6.0 * r2).exp();
            let yy = 0.6 + 0.4 * y * y;
            let xy = 0.5 * x * y;
            [xx, yy, xy]
        };
        let frob = |t: [f64; 3]| (t[0] * t[0] + t[1] * t[1] + 2.0 * t[2] * t[2]).sqrt();
        let background: Vec<f64> = points.iter().map(|&p| frob(tensor(p))).collect();
        let glyphs: Vec<Glyph> = sample_glyph_points([[0.0, 0.0], [250.0, 250.0]], 12, 12)
            .into_iter()
            .map(|c| Glyph {
                centre: c,
                tensor: tensor(c),
                colour_value: -0.5 * (tensor(c)[0] + tensor(c)[1]),
            })
            .collect();
        let fig = GlyphFigure {
            points: &points,
            triangles: &triangles,
            background: Background::Nodal(&background),
            background_range: None,
            background_colormap: Colormap::Viridis,
            background_label: "|σ|_F",
            glyphs: &glyphs,
            glyph_colormap: Colormap::Coolwarm,
            glyph_range: None,
            glyph_label: "p",
            glyph_size: None,
            negative_label: "loss of ellipticity",
            title: "stress glyphs  t = 120.00",
            width: 600,
        };
        let glyphs = render_tensor_glyphs(&fig).unwrap();
        // `width` is the plot's; the colour bars of the field and of the glyphs widen it.
        assert!(glyphs.width > 600, "{}", glyphs.width);
        check(&glyphs, [glyphs.width, glyphs.height], "glyphs.png");

        // Two meandering tip paths around the centre (epicycloid-like).
        let path = |r0: f64, r1: f64, w1: f64, drift: f64| -> Vec<[f64; 2]> {
            (0..1500)
                .map(|k| {
                    let t = k as f64 * 0.02;
                    [
                        125.0 + drift * t + r0 * t.cos() + r1 * (w1 * t).cos(),
                        125.0 + r0 * t.sin() + r1 * (w1 * t).sin(),
                    ]
                })
                .collect()
        };
        let a = path(8.0, 3.0, 4.3, 0.0);
        let b = path(6.0, 4.0, -3.1, 0.5);
        let series = [
            Series {
                label: "D1 = 0",
                points: &a,
                colour: None,
                markers: false,
            },
            Series {
                label: "D1 = 0.5",
                points: &b,
                colour: None,
                markers: false,
            },
        ];
        let fig = TrajectoryFigure {
            title: "spiral tip trajectories",
            x_label: "x",
            y_label: "y",
            trajectories: &series,
            domain: [[0.0, 0.0], [250.0, 250.0]],
            inset: Some(Inset {
                region: [[105.0, 105.0], [145.0, 145.0]],
                corner: Corner::TopRight,
                fraction: 0.4,
            }),
            legend: None,
            size: [720, 720],
        };
        check(
            &render_trajectories(&fig).unwrap(),
            [720, 720],
            "trajectories.png",
        );

        let tx: Vec<[f64; 2]> = a
            .iter()
            .enumerate()
            .map(|(k, p)| [k as f64 * 0.02 * 10.0, p[0]])
            .collect();
        let ty: Vec<[f64; 2]> = b
            .iter()
            .enumerate()
            .map(|(k, p)| [k as f64 * 0.02 * 10.0, p[0]])
            .collect();
        let series = [
            Series {
                label: "tip x, D1 = 0",
                points: &tx,
                colour: None,
                markers: false,
            },
            Series {
                label: "tip x, D1 = 0.5",
                points: &ty,
                colour: None,
                markers: false,
            },
        ];
        let plot = LinePlot {
            title: "tip x(t)",
            x_label: "t",
            y_label: "x",
            series: &series,
            x_range: None,
            y_range: None,
            equal_aspect: false,
            legend: None,
            size: [800, 480],
        };
        check(
            &render_line_plot(&plot).unwrap(),
            [800, 480],
            "line_plot.png",
        );
    }
}
