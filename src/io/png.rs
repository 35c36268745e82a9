//! Pictures of fields: rasterising P1 fields on triangles to PNG images with
//! a title, a framed plot area with axis ticks and a vertical colour bar.
//!
//! The layers are exposed so other figures can reuse them:
//! [`Colormap`] maps `[0, 1]` to colours, [`Canvas`] is an RGB image with
//! triangle filling, anti-aliased lines, anti-aliased text ([`super::text`]) and
//! PNG saving, and [`render_field`] / [`write_field_png`] compose a complete
//! figure from a [`FieldImage`].
//!
//! Canvas coordinates are pixels with the origin at the top-left corner of
//! the image and y pointing down; pixel `(i, j)` covers `[i, i+1) x [j, j+1)`
//! and is sampled at its centre. The field plot flips y so that larger
//! physical y is at the top.

use std::path::Path;

/// Colour painted where a value is NaN.
const NAN_GREY: [u8; 3] = [150, 150, 150];
/// Text, frame and tick colour.
const INK: [u8; 3] = [0, 0, 0];
/// Colour of the mesh-edge overlay.
const EDGE_INK: [u8; 3] = [35, 35, 35];
/// Largest accepted plot width or height in pixels.
const MAX_PLOT_SIDE: u32 = 8192;
/// Sub-pixel precision of the rasteriser (bits).
const SUB_BITS: u32 = 8;
/// One pixel in rasteriser fixed-point units.
const SUB: i64 = 1 << SUB_BITS;
/// Vertex coordinates are clamped to this many pixels so that the
/// fixed-point edge functions cannot overflow `i64`.
const MAX_COORD: f64 = (1u64 << 21) as f64;

/// Colour maps, sampled at 33 evenly spaced control points and interpolated
/// linearly in between. The sequential maps a scenario chooses for its fields
/// (`output.colormap`) are [`Viridis`](Self::Viridis), [`Cividis`](Self::Cividis)
/// and [`Turbo`](Self::Turbo).
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Colormap {
    /// Sequential, perceptually uniform (monotone lightness, uniform steps in
    /// CAM02-UCS), readable with colour-vision deficiency and in grey scale:
    /// dark purple to yellow (van der Walt and Smith, matplotlib 2015). The default of
    /// the field pictures.
    #[default]
    Viridis,
    /// Sequential, perceptually uniform, optimised for deuteranopia and
    /// protanopia: blue to yellow only, nearly identical as seen with normal and
    /// deficient colour vision (Nuñez, Anderton and Renslow, PLoS ONE 13, 2018).
    Cividis,
    /// Rainbow-like with a smooth lightness profile (dark blue to dark red; Mikhailov,
    /// Google 2019): close to the jet map of the paper's figures, not perceptually
    /// uniform (its lightness rises and falls) nor colour-blind safe.
    Turbo,
    /// Diverging blue - grey - red with matched lightness on both sides (Moreland
    /// 2009), for signed quantities around zero (not a field map: no scenario key).
    #[serde(skip)]
    Coolwarm,
    /// Cyclic, perceptually uniform, equal colours at both ends (matplotlib's
    /// twilight), for angles such as the fibre angle in (−90°, 90°] (not a field map: no
    /// scenario key).
    #[serde(skip)]
    Twilight,
}

impl Colormap {
    /// The colour at `t`, clamped to `[0, 1]`; NaN gives grey.
    pub fn rgb(&self, t: f64) -> [u8; 3] {
        if t.is_nan() {
            return NAN_GREY;
        }
        let table = self.table();
        let x = t.clamp(0.0, 1.0) * (table.len() - 1) as f64;
        let i = (x.floor() as usize).min(table.len() - 2);
        let f = x - i as f64;
        let (a, b) = (table[i], table[i + 1]);
        [0, 1, 2].map(|k| lerp_u8(a[k], b[k], f))
    }

    /// The control points of the map.
    fn table(&self) -> &'static [[u8; 3]; 33] {
        match self {
            Colormap::Viridis => &VIRIDIS,
            Colormap::Cividis => &CIVIDIS,
            Colormap::Turbo => &TURBO,
            Colormap::Coolwarm => &COOLWARM,
            Colormap::Twilight => &TWILIGHT,
        }
    }
}

/// Linear interpolation between two channel values, rounded.
fn lerp_u8(a: u8, b: u8, f: f64) -> u8 {
    (f64::from(a) + (f64::from(b) - f64::from(a)) * f)
        .round()
        .clamp(0.0, 255.0) as u8
}

/// Viridis (van der Walt and Smith), 33 samples.
#[rustfmt::skip]
const VIRIDIS: [[u8; 3]; 33] = [
    [68, 1, 84], [71, 13, 96], [72, 24, 106], [72, 35, 116],
    [71, 45, 123], [69, 54, 129], [66, 64, 134], [63, 73, 137],
    [59, 82, 139], [55, 90, 141], [51, 99, 141], [47, 106, 142],
    [44, 114, 142], [41, 122, 142], [38, 129, 142], [35, 137, 142],
    [33, 144, 140], [31, 152, 139], [31, 159, 136], [33, 166, 133],
    [40, 174, 128], [49, 181, 123], [62, 188, 116], [76, 194, 108],
    [93, 201, 99], [110, 206, 88], [130, 211, 76], [150, 216, 63],
    [171, 220, 50], [192, 223, 36], [213, 226, 26], [234, 229, 26],
    [253, 231, 37],
];

/// Turbo (Mikhailov), 33 samples.
#[rustfmt::skip]
const TURBO: [[u8; 3]; 33] = [
    [48, 18, 59], [57, 42, 115], [64, 64, 161], [68, 86, 199],
    [70, 107, 227], [70, 127, 246], [66, 147, 255], [55, 167, 250],
    [41, 187, 236], [29, 205, 216], [24, 220, 195], [30, 232, 176],
    [49, 242, 153], [76, 249, 126], [107, 253, 100], [138, 255, 77],
    [163, 253, 60], [184, 247, 53], [204, 237, 52], [222, 224, 55],
    [237, 208, 58], [248, 192, 58], [253, 174, 53], [254, 152, 44],
    [251, 128, 34], [245, 104, 23], [236, 82, 15], [224, 64, 9],
    [210, 49, 5], [192, 35, 2], [172, 23, 1], [149, 13, 1],
    [122, 4, 3],
];

/// Cool-warm diverging map (Moreland), 33 samples.
#[rustfmt::skip]
const COOLWARM: [[u8; 3]; 33] = [
    [59, 76, 192], [68, 90, 204], [77, 104, 215], [87, 117, 225],
    [98, 130, 234], [108, 142, 241], [119, 154, 247], [130, 165, 251],
    [141, 176, 254], [152, 185, 255], [163, 194, 254], [174, 201, 252],
    [184, 208, 249], [194, 213, 244], [204, 217, 238], [213, 219, 230],
    [221, 221, 221], [229, 216, 209], [236, 211, 197], [241, 204, 185],
    [244, 196, 173], [247, 187, 160], [247, 177, 148], [247, 166, 135],
    [244, 154, 123], [241, 141, 111], [236, 127, 99], [229, 112, 88],
    [222, 96, 77], [213, 80, 66], [203, 62, 56], [192, 40, 47],
    [180, 4, 38],
];

/// Cividis (Nuñez, Anderton and Renslow 2018), 33 samples of matplotlib 3.11's table.
#[rustfmt::skip]
const CIVIDIS: [[u8; 3]; 33] = [
    [0, 34, 78], [0, 40, 91], [0, 46, 106], [5, 51, 113],
    [26, 56, 111], [39, 62, 110], [50, 67, 109], [59, 73, 108],
    [67, 78, 108], [75, 84, 108], [83, 90, 109], [90, 95, 110],
    [97, 101, 111], [104, 106, 113], [111, 112, 115], [118, 118, 118],
    [125, 124, 120], [132, 130, 121], [140, 136, 120], [147, 142, 120],
    [155, 148, 118], [163, 154, 116], [171, 160, 114], [180, 167, 111],
    [188, 174, 108], [196, 180, 104], [205, 187, 99], [213, 194, 94],
    [222, 201, 88], [231, 209, 80], [240, 216, 70], [249, 224, 58],
    [254, 232, 56],
];

/// Twilight (cyclic; Smith, matplotlib 3.0), 33 samples of matplotlib 3.11's table.
#[rustfmt::skip]
const TWILIGHT: [[u8; 3]; 33] = [
    [226, 217, 226], [215, 215, 221], [196, 206, 212], [172, 194, 204],
    [149, 181, 199], [129, 166, 195], [114, 151, 193], [104, 135, 190],
    [98, 118, 186], [95, 100, 181], [94, 81, 173], [93, 61, 161],
    [89, 42, 143], [81, 27, 119], [69, 19, 92], [56, 17, 69],
    [47, 20, 54], [58, 17, 58], [74, 19, 66], [95, 23, 74],
    [116, 30, 79], [135, 39, 80], [152, 53, 80], [166, 69, 80],
    [178, 86, 82], [187, 105, 88], [194, 124, 99], [200, 144, 115],
    [204, 163, 137], [209, 182, 163], [216, 199, 190], [223, 212, 214],
    [226, 217, 226],
];

/// Errors of picture writing.
#[derive(Debug, thiserror::Error)]
pub enum PngError {
    /// The file could not be written or renamed.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The destination path.
        path: String,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The PNG encoder failed.
    #[error("png encoding of {path} failed: {message}")]
    Encode {
        /// The destination path.
        path: String,
        /// The encoder's message.
        message: String,
    },
    /// Inconsistent or unusable input (lengths, indices, sizes, ranges).
    #[error("{0}")]
    Input(String),
}

/// An RGB8 image, row-major from the top-left corner, 3 bytes per pixel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Canvas {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height * 3` bytes, row-major.
    pub rgb: Vec<u8>,
}

impl Canvas {
    /// A white canvas of `width x height` pixels (allocates
    /// `3 * width * height` bytes).
    pub fn new(width: u32, height: u32) -> Self {
        let len = width as usize * height as usize * 3;
        Canvas {
            width,
            height,
            rgb: vec![255; len],
        }
    }

    /// The colour of pixel `(x, y)`, `None` outside the canvas.
    pub fn pixel(&self, x: u32, y: u32) -> Option<[u8; 3]> {
        let i = self.index(i64::from(x), i64::from(y))?;
        let p = self.rgb.get(i..i + 3)?;
        Some([p[0], p[1], p[2]])
    }

    /// Byte offset of pixel `(x, y)`, `None` outside the canvas.
    fn index(&self, x: i64, y: i64) -> Option<usize> {
        let inside =
            (0..i64::from(self.width)).contains(&x) && (0..i64::from(self.height)).contains(&y);
        inside.then(|| (y as usize * self.width as usize + x as usize) * 3)
    }

    /// Sets pixel `(x, y)`; pixels outside the canvas are ignored.
    fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if let Some(i) = self.index(x, y) {
            if let Some(p) = self.rgb.get_mut(i..i + 3) {
                p.copy_from_slice(&c);
            }
        }
    }

    /// Blends `c` over pixel `(x, y)` with opacity `alpha` in `[0, 1]`.
    fn blend(&mut self, x: i64, y: i64, c: [u8; 3], alpha: f64) {
        let a = alpha.clamp(0.0, 1.0);
        if let Some(i) = self.index(x, y) {
            if let Some(p) = self.rgb.get_mut(i..i + 3) {
                for (dst, &src) in p.iter_mut().zip(&c) {
                    *dst = (f64::from(*dst) * (1.0 - a) + f64::from(src) * a).round() as u8;
                }
            }
        }
    }

    /// Fills the axis-aligned rectangle with top-left corner `(x, y)`,
    /// clipped to the canvas.
    pub fn fill_rect(&mut self, x: i32, y: i32, w: u32, h: u32, c: [u8; 3]) {
        let x0 = i64::from(x).max(0);
        let y0 = i64::from(y).max(0);
        let x1 = (i64::from(x) + i64::from(w)).min(i64::from(self.width));
        let y1 = (i64::from(y) + i64::from(h)).min(i64::from(self.height));
        for yy in y0..y1 {
            for xx in x0..x1 {
                self.put(xx, yy, c);
            }
        }
    }

    /// Draws a one-pixel outline just outside the rectangle with top-left
    /// corner `(x, y)` and size `w x h`.
    pub fn frame(&mut self, x: i32, y: i32, w: u32, h: u32, c: [u8; 3]) {
        let (w2, h2) = (w.saturating_add(2), h.saturating_add(2));
        let (right, bottom) = (x.saturating_add(w as i32), y.saturating_add(h as i32));
        self.fill_rect(x - 1, y - 1, w2, 1, c);
        self.fill_rect(x - 1, bottom, w2, 1, c);
        self.fill_rect(x - 1, y - 1, 1, h2, c);
        self.fill_rect(right, y - 1, 1, h2, c);
    }

    /// Fills a triangle (either orientation) with colours interpolated
    /// linearly (Gouraud shading) from the vertex colours `c`.
    ///
    /// Pixels are sampled at their centres with a top-left fill rule on a
    /// 1/256-pixel grid, so triangles sharing an edge cover every pixel
    /// along it exactly once.
    pub fn fill_triangle_gouraud(&mut self, p: [[f64; 2]; 3], c: [[u8; 3]; 3]) {
        self.fill_triangle_with(p, |l| {
            [0, 1, 2].map(|k| {
                let v = l[0] * f64::from(c[0][k])
                    + l[1] * f64::from(c[1][k])
                    + l[2] * f64::from(c[2][k]);
                v.round().clamp(0.0, 255.0) as u8
            })
        });
    }

    /// Fills a triangle (either orientation), colouring each covered pixel
    /// with `shade(barycentric coordinates of its centre)`; the coordinates
    /// refer to the vertices in the order given. Same coverage rule as
    /// [`fill_triangle_gouraud`](Self::fill_triangle_gouraud). Degenerate
    /// triangles and non-finite vertices draw nothing.
    pub fn fill_triangle_with(
        &mut self,
        p: [[f64; 2]; 3],
        mut shade: impl FnMut([f64; 3]) -> [u8; 3],
    ) {
        let Some(tri) = FixedTriangle::new(p) else {
            return;
        };
        let Some((x0, x1, y0, y1)) = tri.pixel_box(self.width, self.height) else {
            return;
        };
        let edges = tri.edges();
        let start = [x0 * SUB + SUB / 2, y0 * SUB + SUB / 2];
        let mut row = edges.map(|e| e.eval(start));
        let inv_area = 1.0 / tri.area as f64;
        for y in y0..=y1 {
            let mut w = row;
            for x in x0..=x1 {
                if (0..3).all(|k| w[k] + edges[k].bias >= 0) {
                    let mut l = [0.0; 3];
                    for k in 0..3 {
                        l[tri.order[k]] = w[k] as f64 * inv_area;
                    }
                    let c = shade(l);
                    self.put(x, y, c);
                }
                for k in 0..3 {
                    w[k] += edges[k].step_x;
                }
            }
            for k in 0..3 {
                row[k] += edges[k].step_y;
            }
        }
    }

    /// Draws an anti-aliased one-pixel line from `a` to `b` (canvas
    /// coordinates). Lines through pixel centres (`n + 0.5`) that are
    /// horizontal or vertical come out crisp.
    pub fn line(&mut self, a: [f64; 2], b: [f64; 2], c: [u8; 3]) {
        if !(a.iter().chain(&b).all(|v| v.is_finite())) {
            return;
        }
        // Shift so that pixel centres sit on integers.
        let (mut p, mut q) = ([a[0] - 0.5, a[1] - 0.5], [b[0] - 0.5, b[1] - 0.5]);
        let steep = (q[1] - p[1]).abs() > (q[0] - p[0]).abs();
        if steep {
            p.swap(0, 1);
            q.swap(0, 1);
        }
        if p[0] > q[0] {
            std::mem::swap(&mut p, &mut q);
        }
        let major_len = if steep { self.height } else { self.width };
        let dx = q[0] - p[0];
        let slope = if dx > 0.0 { (q[1] - p[1]) / dx } else { 0.0 };
        let first = p[0].round().max(0.0);
        let last = q[0].round().min(f64::from(major_len) - 1.0);
        if first > last {
            return;
        }
        for i in first as i64..=last as i64 {
            let y = p[1] + slope * (i as f64 - p[0]);
            if !(-2.0..f64::from(self.width.max(self.height)) + 2.0).contains(&y) {
                continue;
            }
            let j = y.floor();
            let f = y - j;
            let j = j as i64;
            if steep {
                self.blend(j, i, c, 1.0 - f);
                self.blend(j + 1, i, c, f);
            } else {
                self.blend(i, j, c, 1.0 - f);
                self.blend(i, j + 1, c, f);
            }
        }
    }

    /// Draws `s` with the top-left corner of its line box at `(x, y)`: anti-aliased
    /// glyphs of the bundled font, capitals `7 * scale` pixels high on a line `8 * scale`
    /// pixels high (descenders reach below it), 8x8 bitmap glyphs for characters the font
    /// lacks ([`super::text`]).
    pub fn text(&mut self, x: i32, y: i32, s: &str, c: [u8; 3], scale: u32) {
        super::text::rasterise(s, x, y, scale, |px, py, coverage| {
            self.blend(px, py, c, f64::from(coverage));
        });
    }

    /// Width in pixels of `s` drawn by [`text`](Self::text) at `scale`.
    pub fn text_width(s: &str, scale: u32) -> u32 {
        super::text::width(s, scale)
    }

    /// Encodes the canvas as an 8-bit RGB PNG in memory.
    ///
    /// # Errors
    /// The encoder's message, e.g. for an empty canvas or a pixel buffer
    /// whose length does not match the size.
    pub fn encode(&self) -> Result<Vec<u8>, String> {
        let expected = self.width as usize * self.height as usize * 3;
        if self.rgb.len() != expected {
            return Err(format!(
                "canvas has {} bytes, expected {expected} for {}x{}",
                self.rgb.len(),
                self.width,
                self.height
            ));
        }
        let mut out = Vec::new();
        let mut encoder = ::png::Encoder::new(&mut out, self.width, self.height);
        encoder.set_color(::png::ColorType::Rgb);
        encoder.set_depth(::png::BitDepth::Eight);
        let mut writer = encoder.write_header().map_err(|e| e.to_string())?;
        writer
            .write_image_data(&self.rgb)
            .map_err(|e| e.to_string())?;
        writer.finish().map_err(|e| e.to_string())?;
        Ok(out)
    }

    /// Writes the canvas as a PNG file (through a temporary file in the same
    /// directory that is renamed over `path`).
    ///
    /// # Errors
    /// [`PngError::Encode`] if encoding fails, [`PngError::Io`] if the file
    /// cannot be written.
    pub fn save(&self, path: &Path) -> Result<(), PngError> {
        let bytes = self.encode().map_err(|message| PngError::Encode {
            path: path.display().to_string(),
            message,
        })?;
        super::atomic_write(path, &bytes).map_err(|source| PngError::Io {
            path: path.display().to_string(),
            source,
        })
    }
}

/// A triangle snapped to the rasteriser's fixed-point grid, positively
/// oriented.
struct FixedTriangle {
    v: [[i64; 2]; 3],
    /// `order[k]` is the caller's index of vertex `k`.
    order: [usize; 3],
    /// Twice the area in fixed-point units squared, `> 0`.
    area: i64,
}

/// One edge function of a [`FixedTriangle`].
#[derive(Clone, Copy)]
struct Edge {
    a: [i64; 2],
    b: [i64; 2],
    /// `0` for top-left edges (boundary pixels included), `-1` otherwise.
    bias: i64,
    step_x: i64,
    step_y: i64,
}

impl Edge {
    /// Builds the edge `a -> b` of a positively oriented triangle.
    fn new(a: [i64; 2], b: [i64; 2]) -> Self {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let top_left = dy < 0 || (dy == 0 && dx > 0);
        Edge {
            a,
            b,
            bias: if top_left { 0 } else { -1 },
            step_x: -dy * SUB,
            step_y: dx * SUB,
        }
    }

    /// The edge function at `p`: positive inside the triangle.
    fn eval(&self, p: [i64; 2]) -> i64 {
        orient(self.a, self.b, p)
    }
}

/// Twice the signed area of `(a, b, p)`, positive when `p` is on the inner
/// side of a positively oriented triangle edge `a -> b` (y down).
fn orient(a: [i64; 2], b: [i64; 2], p: [i64; 2]) -> i64 {
    (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
}

/// A canvas coordinate in fixed-point units, clamped against overflow.
fn to_fixed(v: f64) -> i64 {
    (v.clamp(-MAX_COORD, MAX_COORD) * SUB as f64).round() as i64
}

impl FixedTriangle {
    /// Snaps and orients the triangle; `None` if degenerate or not finite.
    fn new(p: [[f64; 2]; 3]) -> Option<Self> {
        if !p.iter().flatten().all(|v| v.is_finite()) {
            return None;
        }
        let mut v = p.map(|q| [to_fixed(q[0]), to_fixed(q[1])]);
        let mut order = [0, 1, 2];
        let mut area = orient(v[0], v[1], v[2]);
        if area == 0 {
            return None;
        }
        if area < 0 {
            v.swap(1, 2);
            order.swap(1, 2);
            area = -area;
        }
        Some(FixedTriangle { v, order, area })
    }

    /// Edge functions; edge `k` is opposite vertex `k`, so its value over
    /// the area is the barycentric coordinate of vertex `k`.
    fn edges(&self) -> [Edge; 3] {
        let v = self.v;
        [
            Edge::new(v[1], v[2]),
            Edge::new(v[2], v[0]),
            Edge::new(v[0], v[1]),
        ]
    }

    /// Inclusive pixel ranges `(x0, x1, y0, y1)` whose centres may be
    /// covered, clipped to the canvas; `None` if empty.
    fn pixel_box(&self, width: u32, height: u32) -> Option<(i64, i64, i64, i64)> {
        let lo = |k: usize| self.v.iter().map(|q| q[k]).min().unwrap_or(0);
        let hi = |k: usize| self.v.iter().map(|q| q[k]).max().unwrap_or(0);
        let first = |m: i64| (m - SUB / 2 + SUB - 1).div_euclid(SUB);
        let last = |m: i64| (m - SUB / 2).div_euclid(SUB);
        let x0 = first(lo(0)).max(0);
        let x1 = last(hi(0)).min(i64::from(width) - 1);
        let y0 = first(lo(1)).max(0);
        let y1 = last(hi(1)).min(i64::from(height) - 1);
        (x0 <= x1 && y0 <= y1).then_some((x0, x1, y0, y1))
    }
}

/// A P1 field on a triangle mesh to be drawn by [`write_field_png`].
#[derive(Debug, Clone, Copy)]
pub struct FieldImage<'a> {
    /// Node positions (may be a deformed configuration); the plotted region
    /// is their bounding box.
    pub points: &'a [[f64; 2]],
    /// Triangles as node indices.
    pub triangles: &'a [[usize; 3]],
    /// Nodal values, interpolated linearly inside each triangle.
    pub values: &'a [f64],
    /// Colour range; `None` uses the min/max of the finite values (a
    /// constant field gets a small range around its value).
    pub range: Option<(f64, f64)>,
    /// The colour map.
    pub colormap: Colormap,
    /// Drawn above the plot, e.g. `"V  t = 12.50"`.
    pub title: &'a str,
    /// Width of the plot area in pixels; the height follows the aspect
    /// ratio of the bounding box.
    pub width: u32,
    /// Overlay the mesh edges as thin dark lines.
    pub draw_edges: bool,
}

/// Renders `image` and writes it as a PNG file.
///
/// # Errors
/// [`PngError::Input`] for inconsistent input (see [`render_field`]),
/// otherwise the errors of [`Canvas::save`].
pub fn write_field_png(path: &Path, image: &FieldImage) -> Result<(), PngError> {
    render_field(image)?.save(path)
}

/// Renders `image` to a canvas: title on top, the field in a framed plot
/// area with axis ticks (y up), a colour bar with tick labels on the right.
///
/// # Errors
/// [`PngError::Input`] if the number of values differs from the number of
/// points, a triangle refers to a missing node, the width is not in
/// `1..=8192`, no node position is finite, or a given colour range is not
/// an ordered pair of finite numbers.
pub fn render_field(image: &FieldImage) -> Result<Canvas, PngError> {
    let plan = Plan::new(image)?;
    let l = &plan.layout;
    let mut canvas = Canvas::new(l.width, l.height);
    let origin = [f64::from(l.plot_x), f64::from(l.plot_y)];
    draw_field(&mut canvas, image, &plan.view, origin, plan.range);
    if image.draw_edges {
        draw_edges(&mut canvas, image, &plan.view, origin);
    }
    canvas.frame(l.plot_x, l.plot_y, l.plot_w, l.plot_h, INK);
    draw_axes(&mut canvas, l, &plan.view, &plan.x_ticks, &plan.y_ticks);
    draw_colour_bar(&mut canvas, l, image.colormap, plan.range, &plan.bar_ticks);
    canvas.text(l.title_x, l.title_y, image.title, INK, l.scale);
    Ok(canvas)
}

/// As [`render_field`], with labelled markers (a cross and the label) at physical positions,
/// e.g. probe points on the deformed body.
///
/// # Errors
/// As [`render_field`].
pub fn render_field_with_markers(
    image: &FieldImage,
    markers: &[([f64; 2], String)],
) -> Result<Canvas, PngError> {
    let plan = Plan::new(image)?;
    let mut canvas = render_field(image)?;
    let l = &plan.layout;
    let origin = [f64::from(l.plot_x), f64::from(l.plot_y)];
    let arm = 4.0 * f64::from(l.scale);
    for (p, label) in markers {
        let [x, y] = plan.view.map(*p, origin);
        // A white cross with a dark shadow one pixel to the right: visible on any colour.
        for (dx, c) in [(1.0, INK), (0.0, [255, 255, 255])] {
            canvas.line([x - arm + dx, y - arm], [x + arm + dx, y + arm], c);
            canvas.line([x - arm + dx, y + arm], [x + arm + dx, y - arm], c);
        }
        canvas.text(
            (x + arm + 2.0) as i32,
            (y - arm - 8.0 * f64::from(l.scale)) as i32,
            label,
            [255, 255, 255],
            l.scale,
        );
    }
    Ok(canvas)
}

/// Lines and arrows drawn over a field by [`render_field_with_overlay`], in the field's
/// physical coordinates.
#[derive(Debug, Clone, Copy, Default)]
pub struct Overlay<'a> {
    /// Segments drawn as thin dark lines (e.g. isochrones).
    pub segments: &'a [[[f64; 2]; 2]],
    /// Arrows `(tail, vector)`, white with a dark shadow (visible on any colour).
    pub arrows: &'a [([f64; 2], [f64; 2])],
}

/// As [`render_field`], with the segments and arrows of `overlay` over the field (clipped to
/// the canvas).
///
/// # Errors
/// As [`render_field`].
pub fn render_field_with_overlay(
    image: &FieldImage,
    overlay: &Overlay,
) -> Result<Canvas, PngError> {
    let plan = Plan::new(image)?;
    let mut canvas = render_field(image)?;
    let l = &plan.layout;
    let origin = [f64::from(l.plot_x), f64::from(l.plot_y)];
    for [a, b] in overlay.segments {
        canvas.line(plan.view.map(*a, origin), plan.view.map(*b, origin), INK);
    }
    for (tail, v) in overlay.arrows {
        let a = plan.view.map(*tail, origin);
        let b = plan.view.map([tail[0] + v[0], tail[1] + v[1]], origin);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = dx.hypot(dy);
        if !(len.is_finite() && len >= 1.0) {
            continue;
        }
        // Head: two strokes of a third of the shaft (at most 8 pixels per scale) at ±25°.
        let head = (len / 3.0).min(8.0 * f64::from(l.scale));
        let (c, s) = (25f64.to_radians().cos(), 25f64.to_radians().sin());
        let (ux, uy) = (-dx / len * head, -dy / len * head);
        let left = [b[0] + c * ux - s * uy, b[1] + s * ux + c * uy];
        let right = [b[0] + c * ux + s * uy, b[1] - s * ux + c * uy];
        for (shift, colour) in [(1.0, INK), (0.0, [255, 255, 255])] {
            let o = |p: [f64; 2]| [p[0] + shift, p[1] + shift];
            canvas.line(o(a), o(b), colour);
            canvas.line(o(b), o(left), colour);
            canvas.line(o(b), o(right), colour);
        }
    }
    Ok(canvas)
}

/// Tiles canvases in a grid of `columns` (row-major), on white, each cell as large as the
/// largest canvas.
pub fn tile(canvases: &[Canvas], columns: usize) -> Canvas {
    let columns = columns.max(1);
    let rows = canvases.len().div_ceil(columns);
    let w = canvases.iter().map(|c| c.width).max().unwrap_or(1);
    let h = canvases.iter().map(|c| c.height).max().unwrap_or(1);
    let mut out = Canvas::new(w * columns as u32, h * rows.max(1) as u32);
    for (k, c) in canvases.iter().enumerate() {
        let (ox, oy) = ((k % columns) as u32 * w, (k / columns) as u32 * h);
        for y in 0..c.height {
            let src = (y * c.width * 3) as usize;
            let dst = (((oy + y) * out.width + ox) * 3) as usize;
            out.rgb[dst..dst + (c.width * 3) as usize]
                .copy_from_slice(&c.rgb[src..src + (c.width * 3) as usize]);
        }
    }
    out
}

/// Everything decided before drawing: colour range, mapping, ticks, layout.
struct Plan {
    range: (f64, f64),
    view: View,
    x_ticks: Vec<Tick>,
    y_ticks: Vec<Tick>,
    bar_ticks: Vec<Tick>,
    layout: Layout,
}

impl Plan {
    /// Validates `image` and lays the figure out.
    fn new(image: &FieldImage) -> Result<Self, PngError> {
        validate(image)?;
        let bbox = bounding_box(image.points)
            .ok_or_else(|| PngError::Input("no finite node positions".to_string()))?;
        let range = colour_range(image.values, image.range)?;
        let scale = if image.width >= 480 { 2 } else { 1 };
        let plot_w = image.width;
        let plot_h = plot_height(plot_w, &bbox);
        let bar_h = plot_h.max(160 * scale);
        let x_ticks = axis_ticks(bbox.x0, bbox.x1, plot_w, scale, true);
        let y_ticks = axis_ticks(bbox.y0, bbox.y1, plot_h, scale, false);
        let bar_ticks = axis_ticks(range.0, range.1, bar_h, scale, false);
        let layout = Layout::new(&LayoutInput {
            plot_w,
            plot_h,
            bar_h,
            scale,
            title_w: Canvas::text_width(image.title, scale),
            y_label_w: max_label_width(&y_ticks, scale),
            x_label_w: max_label_width(&x_ticks, scale),
            bar_label_w: max_label_width(&bar_ticks, scale),
        });
        Ok(Plan {
            range,
            view: View::new(bbox, plot_w, plot_h),
            x_ticks,
            y_ticks,
            bar_ticks,
            layout,
        })
    }
}

/// Checks lengths, indices and sizes.
fn validate(image: &FieldImage) -> Result<(), PngError> {
    let n = image.points.len();
    if image.values.len() != n {
        return Err(PngError::Input(format!(
            "{} values for {n} points",
            image.values.len()
        )));
    }
    if let Some((k, t)) = image
        .triangles
        .iter()
        .enumerate()
        .find(|(_, t)| t.iter().any(|&i| i >= n))
    {
        return Err(PngError::Input(format!(
            "triangle {k} {t:?} refers to a node beyond the {n} points"
        )));
    }
    if image.width == 0 || image.width > MAX_PLOT_SIDE {
        return Err(PngError::Input(format!(
            "plot width {} is not in 1..={MAX_PLOT_SIDE}",
            image.width
        )));
    }
    Ok(())
}

/// An axis-aligned box `[x0, x1] x [y0, y1]` (also the data box of `io::plot`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct BBox {
    pub(super) x0: f64,
    pub(super) x1: f64,
    pub(super) y0: f64,
    pub(super) y1: f64,
}

/// Bounding box of the finite points, widened where it is flat so that it
/// always has a positive width and height; `None` without finite points.
pub(super) fn bounding_box(points: &[[f64; 2]]) -> Option<BBox> {
    let mut finite = points
        .iter()
        .filter(|p| p[0].is_finite() && p[1].is_finite());
    let first = finite.next()?;
    let mut b = BBox {
        x0: first[0],
        x1: first[0],
        y0: first[1],
        y1: first[1],
    };
    for p in finite {
        b.x0 = b.x0.min(p[0]);
        b.x1 = b.x1.max(p[0]);
        b.y0 = b.y0.min(p[1]);
        b.y1 = b.y1.max(p[1]);
    }
    let (dx, dy) = (b.x1 - b.x0, b.y1 - b.y0);
    let side = if dx > 0.0 || dy > 0.0 {
        dx.max(dy)
    } else {
        1.0
    };
    if dx <= 0.0 {
        b.x0 -= side / 2.0;
        b.x1 += side / 2.0;
    }
    if dy <= 0.0 {
        b.y0 -= side / 2.0;
        b.y1 += side / 2.0;
    }
    Some(b)
}

/// Plot height for a plot `width` pixels wide with the aspect ratio of `b`.
fn plot_height(width: u32, b: &BBox) -> u32 {
    let h = f64::from(width) * (b.y1 - b.y0) / (b.x1 - b.x0);
    if h.is_finite() {
        h.round().clamp(16.0, f64::from(MAX_PLOT_SIDE)) as u32
    } else {
        width
    }
}

/// The colour range `(lo, hi)` with `lo < hi`.
fn colour_range(values: &[f64], range: Option<(f64, f64)>) -> Result<(f64, f64), PngError> {
    let (lo, hi) = match range {
        Some((lo, hi)) => {
            if !(lo.is_finite() && hi.is_finite()) || lo > hi {
                return Err(PngError::Input(format!(
                    "colour range ({lo}, {hi}) is not an ordered pair of finite numbers"
                )));
            }
            (lo, hi)
        }
        None => finite_min_max(values).unwrap_or((0.0, 1.0)),
    };
    Ok(if lo < hi { (lo, hi) } else { widen(lo) })
}

/// Minimum and maximum of the finite values.
fn finite_min_max(values: &[f64]) -> Option<(f64, f64)> {
    values
        .iter()
        .copied()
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

/// Maps physical coordinates into the plot area (y up).
struct View {
    b: BBox,
    sx: f64,
    sy: f64,
    h: f64,
}

impl View {
    /// The map from `b` onto a `w x h` pixel plot.
    fn new(b: BBox, w: u32, h: u32) -> Self {
        View {
            b,
            sx: f64::from(w) / (b.x1 - b.x0),
            sy: f64::from(h) / (b.y1 - b.y0),
            h: f64::from(h),
        }
    }

    /// Plot-relative pixel position of physical `x` (left edge = 0).
    fn px(&self, x: f64) -> f64 {
        (x - self.b.x0) * self.sx
    }

    /// Plot-relative pixel position of physical `y` (top edge = 0).
    fn py(&self, y: f64) -> f64 {
        self.h - (y - self.b.y0) * self.sy
    }

    /// Canvas position of physical `p` for a plot whose top-left is `origin`.
    fn map(&self, p: [f64; 2], origin: [f64; 2]) -> [f64; 2] {
        [origin[0] + self.px(p[0]), origin[1] + self.py(p[1])]
    }
}

/// Fills every triangle, interpolating the value and mapping it through
/// the colour map per pixel (NaN vertices give grey).
fn draw_field(
    canvas: &mut Canvas,
    image: &FieldImage,
    view: &View,
    origin: [f64; 2],
    (lo, hi): (f64, f64),
) {
    let inv = 1.0 / (hi - lo);
    for t in image.triangles {
        let p = t.map(|i| view.map(image.points[i], origin));
        let v = t.map(|i| image.values[i]);
        canvas.fill_triangle_with(p, |l| {
            let value = l[0] * v[0] + l[1] * v[1] + l[2] * v[2];
            image.colormap.rgb((value - lo) * inv)
        });
    }
}

/// Draws each mesh edge once.
fn draw_edges(canvas: &mut Canvas, image: &FieldImage, view: &View, origin: [f64; 2]) {
    let mut edges: Vec<(usize, usize)> = image
        .triangles
        .iter()
        .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
        .map(|(a, b)| (a.min(b), a.max(b)))
        .collect();
    edges.sort_unstable();
    edges.dedup();
    for (a, b) in edges {
        let pa = view.map(image.points[a], origin);
        let pb = view.map(image.points[b], origin);
        canvas.line(pa, pb, EDGE_INK);
    }
}

/// A tick: its value and label.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Tick {
    pub(super) value: f64,
    pub(super) label: String,
}

/// At most this many ticks on an axis or the colour bar.
const MAX_TICKS: usize = 7;

/// Nicely rounded, labelled ticks for `[lo, hi]` drawn along `pixels`
/// pixels: the finest 1-2-2.5-5 step that gives at most [`MAX_TICKS`]
/// ticks whose labels do not crowd each other.
pub(super) fn axis_ticks(lo: f64, hi: f64, pixels: u32, scale: u32, horizontal: bool) -> Vec<Tick> {
    let span = hi - lo;
    if !(span > 0.0 && span.is_finite()) {
        return Vec::new();
    }
    let glyph = 8.0 * f64::from(scale);
    let mut last = Vec::new();
    for step in candidate_steps(span) {
        let values = multiples_in(lo, hi, step);
        if values.len() > MAX_TICKS {
            continue;
        }
        let labels = format_ticks(&values, step);
        let spacing = f64::from(pixels) * step / span;
        let needed = if horizontal {
            let widest = labels.iter().map(|l| Canvas::text_width(l, scale)).max();
            f64::from(widest.unwrap_or(0)) + 2.0 * glyph
        } else {
            2.5 * glyph
        };
        let ticks: Vec<Tick> = values
            .into_iter()
            .zip(labels)
            .map(|(value, label)| Tick { value, label })
            .collect();
        if spacing >= needed {
            return ticks;
        }
        last = ticks;
    }
    last
}

/// Steps `m * 10^k` with `m` in {1, 2, 2.5, 5}, ascending, from below
/// `span / MAX_TICKS` up to `span`.
fn candidate_steps(span: f64) -> impl Iterator<Item = f64> {
    let k0 = (span / MAX_TICKS as f64).log10().floor() as i32 - 1;
    let k1 = span.log10().ceil() as i32;
    (k0..=k1).flat_map(|k| [1.0, 2.0, 2.5, 5.0].map(|m| m * 10f64.powi(k)))
}

/// The multiples of `step` in `[lo, hi]` (with a little tolerance).
fn multiples_in(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let first = (lo / step - 1e-9).ceil();
    let last = (hi / step + 1e-9).floor();
    if !(first.is_finite() && last.is_finite()) || last - first > 1000.0 {
        return Vec::new();
    }
    (first as i64..=last as i64)
        .map(|i| i as f64 * step)
        .collect()
}

/// Compact labels for ticks spaced by `step`: fixed notation with the
/// decimals the step needs ("0.25", "120") for magnitudes in
/// `[0.01, 1e5)`, otherwise scientific with trailing zeros trimmed
/// ("1.2e-3", "5e6").
pub(super) fn format_ticks(values: &[f64], step: f64) -> Vec<String> {
    let max_abs = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let scientific = max_abs >= 1e5 || (max_abs > 0.0 && max_abs < 1e-2);
    let step_exp = step.abs().log10().floor();
    let mantissa = step.abs() / 10f64.powf(step_exp);
    let extra = if (mantissa - mantissa.round()).abs() > 1e-6 {
        1.0
    } else {
        0.0
    };
    values
        .iter()
        .map(|&v| {
            if v.abs() < step.abs() * 1e-6 {
                "0".to_string()
            } else if scientific {
                let digits = (v.abs().log10().floor() - step_exp + extra).clamp(0.0, 10.0) as usize;
                trim_mantissa(&format!("{v:.digits$e}"))
            } else {
                let decimals = (extra - step_exp).clamp(0.0, 10.0) as usize;
                format!("{v:.decimals$}")
            }
        })
        .collect()
}

/// Removes trailing zeros (and a bare point) from the mantissa of a
/// number in `{:e}` notation: "1.50e-3" becomes "1.5e-3", "2.0e4" "2e4".
pub(super) fn trim_mantissa(s: &str) -> String {
    match s.split_once('e') {
        Some((m, e)) if m.contains('.') => {
            format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.'))
        }
        _ => s.to_string(),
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

/// Sizes that determine the layout.
struct LayoutInput {
    plot_w: u32,
    plot_h: u32,
    bar_h: u32,
    scale: u32,
    title_w: u32,
    y_label_w: u32,
    x_label_w: u32,
    bar_label_w: u32,
}

/// Positions of the figure's parts on the canvas (pixels).
struct Layout {
    width: u32,
    height: u32,
    scale: u32,
    plot_x: i32,
    plot_y: i32,
    plot_w: u32,
    plot_h: u32,
    bar_x: i32,
    bar_y: i32,
    bar_w: u32,
    bar_h: u32,
    tick_len: u32,
    title_x: i32,
    title_y: i32,
}

impl Layout {
    /// Left to right: margin, y labels, ticks, plot, gap (at least half the widest x
    /// label plus a glyph), colour bar, ticks,
    /// bar labels, margin. Top to bottom: margin, title, gap, plot, ticks,
    /// x labels, margin.
    fn new(i: &LayoutInput) -> Self {
        let g = 8 * i.scale;
        let pad = 2 * g;
        let tick_len = 3 * i.scale + 1;
        let label_gap = g / 2;
        let left = (pad + i.y_label_w + label_gap + tick_len + 1).max(pad + i.x_label_w / 2);
        let plot_x = left;
        let plot_y = pad + g + g + 1;
        // The last x label is centred on the plot's right edge: the gap keeps it clear of
        // the colour bar.
        let bar_x = plot_x + i.plot_w + 1 + (2 * g).max(i.x_label_w / 2 + g);
        let bar_w = 2 * g;
        let content_w = bar_x + bar_w + 1 + tick_len + label_gap + i.bar_label_w + pad;
        // A very long title is clipped rather than widening the canvas without bound.
        let width = content_w.max(i.title_w.min(2 * MAX_PLOT_SIDE) + 2 * pad);
        let below_plot = 1 + tick_len + label_gap + g + pad;
        let height = plot_y + i.plot_h.max(i.bar_h) + below_plot;
        let centre = plot_x + i.plot_w / 2;
        let title_x = centre.saturating_sub(i.title_w / 2).clamp(
            pad,
            width.saturating_sub(pad.saturating_add(i.title_w)).max(pad),
        );
        Layout {
            width,
            height,
            scale: i.scale,
            plot_x: plot_x as i32,
            plot_y: plot_y as i32,
            plot_w: i.plot_w,
            plot_h: i.plot_h,
            bar_x: bar_x as i32,
            bar_y: plot_y as i32,
            bar_w,
            bar_h: i.bar_h,
            tick_len,
            title_x: title_x as i32,
            title_y: pad as i32,
        }
    }
}

/// Ticks and labels below and left of the plot frame.
fn draw_axes(canvas: &mut Canvas, l: &Layout, view: &View, x_ticks: &[Tick], y_ticks: &[Tick]) {
    let g = 8 * l.scale as i32;
    let bottom = l.plot_y + l.plot_h as i32 + 1;
    for t in x_ticks {
        let x = l.plot_x + (view.px(t.value).round() as i32).clamp(0, l.plot_w as i32 - 1);
        canvas.fill_rect(x, bottom, 1, l.tick_len, INK);
        let w = Canvas::text_width(&t.label, l.scale) as i32;
        let y = bottom + l.tick_len as i32 + g / 2;
        canvas.text(x - w / 2 + 1, y, &t.label, INK, l.scale);
    }
    for t in y_ticks {
        let y = l.plot_y + (view.py(t.value).round() as i32).clamp(0, l.plot_h as i32 - 1);
        let x = l.plot_x - 1 - l.tick_len as i32;
        canvas.fill_rect(x, y, l.tick_len, 1, INK);
        let w = Canvas::text_width(&t.label, l.scale) as i32;
        canvas.text(x - g / 2 - w, y - g / 2 + 1, &t.label, INK, l.scale);
    }
}

/// The colour bar (maximum at the top), its frame, ticks and labels.
fn draw_colour_bar(
    canvas: &mut Canvas,
    l: &Layout,
    map: Colormap,
    (lo, hi): (f64, f64),
    ticks: &[Tick],
) {
    let h = l.bar_h.max(1);
    for r in 0..h {
        let t = 1.0 - (f64::from(r) + 0.5) / f64::from(h);
        canvas.fill_rect(l.bar_x, l.bar_y + r as i32, l.bar_w, 1, map.rgb(t));
    }
    canvas.frame(l.bar_x, l.bar_y, l.bar_w, h, INK);
    let g = 8 * l.scale as i32;
    let right = l.bar_x + l.bar_w as i32 + 1;
    for t in ticks {
        let frac = (t.value - lo) / (hi - lo);
        let y = l.bar_y + ((1.0 - frac) * f64::from(h - 1)).round() as i32;
        canvas.fill_rect(right, y, l.tick_len, 1, INK);
        canvas.fill_rect(l.bar_x, y, l.tick_len.min(l.bar_w), 1, INK);
        let x = right + l.tick_len as i32 + g / 2;
        canvas.text(x, y - g / 2 + 1, &t.label, INK, l.scale);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const WHITE: [u8; 3] = [255, 255, 255];

    fn count(canvas: &Canvas, c: [u8; 3]) -> usize {
        canvas.rgb.chunks_exact(3).filter(|p| *p == c).count()
    }

    #[test]
    fn colormap_endpoints_and_nan() {
        assert_eq!(Colormap::Viridis.rgb(0.0), [68, 1, 84]);
        assert_eq!(Colormap::Viridis.rgb(1.0), [253, 231, 37]);
        assert_eq!(Colormap::Viridis.rgb(-3.0), [68, 1, 84]);
        assert_eq!(Colormap::Viridis.rgb(7.0), [253, 231, 37]);
        assert_eq!(Colormap::Turbo.rgb(0.0), [48, 18, 59]);
        assert_eq!(Colormap::Turbo.rgb(1.0), [122, 4, 3]);
        assert_eq!(Colormap::Coolwarm.rgb(0.5), [221, 221, 221]);
        assert_eq!(Colormap::Coolwarm.rgb(0.0), [59, 76, 192]);
        for m in [Colormap::Viridis, Colormap::Turbo, Colormap::Coolwarm] {
            assert_eq!(m.rgb(f64::NAN), NAN_GREY);
        }
        // Halfway between two control points.
        assert_eq!(Colormap::Viridis.rgb(0.5 / 32.0), [70, 7, 90]);
    }

    /// CIELAB lightness L* of an sRGB colour (D65).
    fn lightness(c: [u8; 3]) -> f64 {
        let lin = |v: u8| {
            let v = f64::from(v) / 255.0;
            if v <= 0.04045 {
                v / 12.92
            } else {
                ((v + 0.055) / 1.055).powf(2.4)
            }
        };
        let y = 0.2126 * lin(c[0]) + 0.7152 * lin(c[1]) + 0.0722 * lin(c[2]);
        let f = if y > (6.0f64 / 29.0).powi(3) {
            y.cbrt()
        } else {
            y / (3.0 * (6.0f64 / 29.0).powi(2)) + 4.0 / 29.0
        };
        116.0 * f - 16.0
    }

    /// The sequential maps offered for fields are perceptually ordered: L* rises at every
    /// one of the 32 steps, by 2.03..2.89 (Viridis) and 2.03..3.16 (Cividis) in CIELAB. The
    /// bounds [1.5, 3.5] allow for CIELAB not being the CAM02-UCS space the maps were made
    /// uniform in; a rainbow fails them (Turbo's L* falls by up to 6.65 per step, which is
    /// why it is documented as not uniform). Twilight is cyclic (equal ends); Coolwarm has
    /// matched lightness either side of its centre.
    #[test]
    fn colour_maps_are_perceptually_ordered() {
        let samples = |m: Colormap| -> Vec<f64> {
            (0..=32)
                .map(|k| lightness(m.rgb(f64::from(k) / 32.0)))
                .collect()
        };
        for map in [Colormap::Viridis, Colormap::Cividis] {
            let l = samples(map);
            for w in l.windows(2) {
                let step = w[1] - w[0];
                assert!((1.5..=3.5).contains(&step), "{map:?}: L* step {step}");
            }
        }
        let turbo = samples(Colormap::Turbo);
        assert!(turbo.windows(2).any(|w| w[1] - w[0] < -3.0));
        assert_eq!(Colormap::Twilight.rgb(0.0), Colormap::Twilight.rgb(1.0));
        let cw = samples(Colormap::Coolwarm);
        for k in 0..=16 {
            assert!((cw[k] - cw[32 - k]).abs() < 3.0, "Coolwarm L* at {k}");
        }
    }

    #[test]
    fn viridis_lightness_increases() {
        let luma =
            |c: [u8; 3]| 0.3 * f64::from(c[0]) + 0.59 * f64::from(c[1]) + 0.11 * f64::from(c[2]);
        let l: Vec<f64> = (0..=64)
            .map(|i| luma(Colormap::Viridis.rgb(i as f64 / 64.0)))
            .collect();
        assert!(l.windows(2).all(|w| w[1] > w[0]));
    }

    #[test]
    fn two_triangles_cover_a_square_without_gaps_or_overlap() {
        for (a, b) in [([3.3, 2.7], [41.6, 37.2]), ([0.0, 0.0], [40.0, 40.0])] {
            let mut canvas = Canvas::new(50, 50);
            let red = [255, 0, 0];
            let blue = [0, 0, 255];
            let (p00, p10, p11, p01) = (a, [b[0], a[1]], b, [a[0], b[1]]);
            // Opposite orientations on purpose.
            canvas.fill_triangle_gouraud([p00, p10, p11], [red; 3]);
            canvas.fill_triangle_gouraud([p00, p01, p11], [blue; 3]);
            let mut inside = 0;
            for y in 0..50u32 {
                for x in 0..50u32 {
                    let c = [f64::from(x) + 0.5, f64::from(y) + 0.5];
                    let covered = canvas.pixel(x, y) != Some(WHITE);
                    let strictly = c[0] > a[0] && c[0] < b[0] && c[1] > a[1] && c[1] < b[1];
                    let outside = c[0] < a[0] || c[0] > b[0] || c[1] < a[1] || c[1] > b[1];
                    if strictly {
                        inside += 1;
                        assert!(covered, "gap at {x},{y}");
                    }
                    if outside {
                        assert!(!covered, "spill at {x},{y}");
                    }
                }
            }
            assert!(inside > 1000);
        }
    }

    #[test]
    fn shared_edges_are_filled_exactly_once() {
        // A fan of triangles around a centre; count writes per pixel.
        let centre = [20.3, 19.7];
        let n = 13;
        let ring: Vec<[f64; 2]> = (0..n)
            .map(|k| {
                let a = k as f64 / n as f64 * std::f64::consts::TAU;
                [centre[0] + 17.0 * a.cos(), centre[1] + 17.0 * a.sin()]
            })
            .collect();
        let mut hits = vec![0u32; 40 * 40];
        let mut canvas = Canvas::new(40, 40);
        for k in 0..n {
            let tri = [centre, ring[k], ring[(k + 1) % n]];
            let before = canvas.rgb.clone();
            canvas.rgb.fill(255);
            canvas.fill_triangle_gouraud(tri, [[0, 0, 0]; 3]);
            for (i, px) in canvas.rgb.chunks_exact(3).enumerate() {
                if px[0] == 0 {
                    hits[i] += 1;
                }
            }
            canvas.rgb = before;
        }
        assert!(hits.iter().all(|&h| h <= 1));
        // The centre pixel is covered by exactly one triangle.
        assert_eq!(hits[19 * 40 + 20], 1);
    }

    #[test]
    fn gouraud_interpolates_and_ignores_degenerate() {
        let mut canvas = Canvas::new(10, 10);
        canvas.fill_triangle_gouraud(
            [[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]],
            [[0, 0, 0], [200, 0, 0], [0, 0, 200]],
        );
        assert_eq!(canvas.pixel(0, 0), Some([10, 0, 10]));
        assert_eq!(canvas.pixel(9, 9), Some(WHITE));
        let mut flat = Canvas::new(10, 10);
        flat.fill_triangle_gouraud([[0.0, 0.0], [5.0, 5.0], [9.0, 9.0]], [[0; 3]; 3]);
        flat.fill_triangle_gouraud([[f64::NAN, 0.0], [5.0, 5.0], [9.0, 0.0]], [[0; 3]; 3]);
        flat.fill_triangle_gouraud([[-1e300, -1e300], [1e300, 0.0], [0.0, 1e300]], [[0; 3]; 3]);
        assert_eq!(count(&flat, WHITE), 100 - count(&flat, [0, 0, 0]));
    }

    /// The last x tick label, centred on the plot's right edge, ends at least a glyph
    /// (8 * scale pixels) left of the colour bar, however wide the labels.
    #[test]
    fn the_colour_bar_clears_the_last_x_label() {
        for x_label_w in [0, 40, 120, 400] {
            let l = Layout::new(&LayoutInput {
                plot_w: 300,
                plot_h: 200,
                bar_h: 200,
                scale: 2,
                title_w: 100,
                y_label_w: 30,
                x_label_w,
                bar_label_w: 30,
            });
            let label_end = l.plot_x + l.plot_w as i32 + (x_label_w / 2) as i32;
            assert!(l.bar_x - label_end >= 16, "label width {x_label_w}");
        }
    }

    #[test]
    fn lines_and_text_stay_inside_canvas() {
        let mut canvas = Canvas::new(20, 10);
        canvas.line([0.5, 4.5], [19.5, 4.5], [0, 0, 0]);
        assert_eq!(count(&canvas, [0, 0, 0]), 20);
        canvas.line([-100.0, -50.0], [1e9, 3e8], [0, 0, 0]);
        canvas.line([f64::NAN, 0.0], [1.0, 1.0], [0, 0, 0]);
        canvas.text(-5, -3, "Hello σ", [0, 0, 255], 2);
        canvas.text(15, 8, "x", [0, 0, 255], 3);
        assert_eq!(canvas.rgb.len(), 20 * 10 * 3);
        let blue = canvas.rgb.chunks(3).filter(|p| p[2] > p[0]).count();
        assert!(blue > 0, "the text left no ink");
        // Proportional glyphs: narrower than the three 16-pixel cells of the bitmap font.
        assert!((24..48).contains(&Canvas::text_width("abc", 2)));
    }

    fn labels(lo: f64, hi: f64) -> Vec<String> {
        axis_ticks(lo, hi, 1000, 1, false)
            .into_iter()
            .map(|t| t.label)
            .collect()
    }

    #[test]
    fn tick_labels_are_compact() {
        assert_eq!(labels(0.0, 1.0), ["0", "0.2", "0.4", "0.6", "0.8", "1.0"]);
        assert_eq!(
            labels(-0.99, 0.99),
            ["-0.75", "-0.50", "-0.25", "0", "0.25", "0.50", "0.75"]
        );
        assert_eq!(labels(0.0, 250.0), ["0", "50", "100", "150", "200", "250"]);
        assert_eq!(
            labels(0.0, 0.0012),
            ["0", "2e-4", "4e-4", "6e-4", "8e-4", "1e-3", "1.2e-3"]
        );
        assert_eq!(
            labels(-0.0091, 0.0042),
            ["-8e-3", "-6e-3", "-4e-3", "-2e-3", "0", "2e-3", "4e-3"]
        );
        assert_eq!(labels(-0.013, 0.0042)[0], "-0.0125");
        assert_eq!(
            labels(1e6, 2.6e6),
            ["1e6", "1.25e6", "1.5e6", "1.75e6", "2e6", "2.25e6", "2.5e6"]
        );
        assert_eq!(format_ticks(&[2.5e6, 5e6], 2.5e6), ["2.5e6", "5e6"]);
        assert!(labels(1.0, 1.0).is_empty());
        // Wide labels on a short horizontal axis are thinned out.
        let thin = axis_ticks(0.0, 250.0, 100, 2, true);
        assert!(thin.len() <= 2, "{thin:?}");
    }

    #[test]
    fn colour_range_guards() {
        assert_eq!(
            colour_range(&[1.0, f64::NAN, 3.0], None).unwrap(),
            (1.0, 3.0)
        );
        assert_eq!(colour_range(&[2.0, 2.0], None).unwrap(), (1.8, 2.2));
        assert_eq!(colour_range(&[f64::NAN], None).unwrap(), (0.0, 1.0));
        assert_eq!(colour_range(&[], Some((0.0, 0.0))).unwrap(), (-1.0, 1.0));
        assert!(colour_range(&[], Some((1.0, 0.0))).is_err());
        assert!(colour_range(&[], Some((f64::NAN, 0.0))).is_err());
    }

    fn grid(n: usize, side: f64) -> (Vec<[f64; 2]>, Vec<[usize; 3]>) {
        let h = side / n as f64;
        let mut p = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                p.push([i as f64 * h, j as f64 * h]);
            }
        }
        let mut t = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let a = j * (n + 1) + i;
                t.push([a, a + 1, a + n + 2]);
                t.push([a, a + n + 2, a + n + 1]);
            }
        }
        (p, t)
    }

    fn sample<'a>(p: &'a [[f64; 2]], t: &'a [[usize; 3]], v: &'a [f64]) -> FieldImage<'a> {
        FieldImage {
            points: p,
            triangles: t,
            values: v,
            range: None,
            colormap: Colormap::Viridis,
            title: "V  t = 12.50",
            width: 300,
            draw_edges: false,
        }
    }

    #[test]
    fn png_decodes_to_the_rendered_size_and_pixels() {
        let (p, t) = grid(10, 2.0);
        let v: Vec<f64> = p.iter().map(|q| q[1]).collect();
        let image = sample(&p, &t, &v);
        let canvas = render_field(&image).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f.png");
        write_field_png(&path, &image).unwrap();
        let file = std::io::BufReader::new(std::fs::File::open(&path).unwrap());
        let mut reader = ::png::Decoder::new(file).read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (canvas.width, canvas.height));
        assert_eq!(info.color_type, ::png::ColorType::Rgb);
        assert_eq!(&buf[..info.buffer_size()], &canvas.rgb[..]);
        assert!(canvas.width > 300 && canvas.height > 300);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn plot_is_filled_and_y_points_up() {
        let (p, t) = grid(8, 1.0);
        let v: Vec<f64> = p.iter().map(|q| q[1]).collect();
        let image = sample(&p, &t, &v);
        let canvas = render_field(&image).unwrap();
        let l = Plan::new(&image).unwrap().layout;
        let (x0, y0, w, h) = (l.plot_x as u32, l.plot_y as u32, l.plot_w, l.plot_h);
        assert_eq!((w, h), (300, 300));
        // No white pixel inside the plot area, black frame around it.
        for y in y0..y0 + h {
            for x in x0..x0 + w {
                assert_ne!(canvas.pixel(x, y), Some(WHITE), "{x},{y}");
            }
        }
        assert_eq!(canvas.pixel(x0 - 1, y0 - 1), Some(INK));
        assert_eq!(canvas.pixel(x0 + w, y0 + h), Some(INK));
        // Top row is the maximum colour, bottom row the minimum.
        let top = canvas.pixel(x0 + w / 2, y0).unwrap();
        let bottom = canvas.pixel(x0 + w / 2, y0 + h - 1).unwrap();
        assert!(top[1] > 220 && top[2] < 60, "{top:?}");
        assert!(bottom[0] < 75 && bottom[2] < 90, "{bottom:?}");
        // The colour bar has its maximum at the top too.
        let bar = canvas
            .pixel(l.bar_x as u32 + l.bar_w / 2, l.bar_y as u32 + 1)
            .unwrap();
        assert!(bar[1] > 220, "{bar:?}");
    }

    #[test]
    fn nan_values_are_grey_and_bad_input_is_rejected() {
        let (p, t) = grid(4, 1.0);
        let mut v = vec![1.0; p.len()];
        v[12] = f64::NAN;
        let image = FieldImage {
            draw_edges: true,
            ..sample(&p, &t, &v)
        };
        let canvas = render_field(&image).unwrap();
        assert!(count(&canvas, NAN_GREY) > 100);

        let short = [1.0];
        assert!(matches!(
            render_field(&sample(&p, &t, &short)),
            Err(PngError::Input(_))
        ));
        let bad = [[0, 1, 99]];
        assert!(matches!(
            render_field(&sample(&p, &bad, &v)),
            Err(PngError::Input(_))
        ));
        let zero = FieldImage {
            width: 0,
            ..sample(&p, &t, &v)
        };
        assert!(matches!(render_field(&zero), Err(PngError::Input(_))));
        let none: [[f64; 2]; 0] = [];
        assert!(render_field(&sample(&none, &[], &[])).is_err());
        // A single point or a flat strip still renders.
        let line_pts = [[0.0, 1.0], [5.0, 1.0]];
        assert!(render_field(&sample(&line_pts, &[], &[0.0, 1.0])).is_ok());
        let one = [[3.0, 3.0]];
        assert!(render_field(&sample(&one, &[], &[0.0])).is_ok());
        // Extreme aspect ratios and a very long title stay bounded.
        let tall = [[0.0, 0.0], [1e-9, 1e3]];
        let c = render_field(&sample(&tall, &[], &[0.0, 1.0])).unwrap();
        assert!(c.height <= MAX_PLOT_SIDE + 200);
        let title = "x".repeat(100_000);
        let long = FieldImage {
            title: &title,
            ..sample(&p, &t, &v)
        };
        assert!(render_field(&long).unwrap().width <= 3 * MAX_PLOT_SIDE);
    }

    #[test]
    fn save_reports_bad_paths_and_sizes() {
        let dir = tempfile::tempdir().unwrap();
        let err = Canvas::new(4, 4)
            .save(&dir.path().join("no").join("x.png"))
            .unwrap_err();
        assert!(matches!(err, PngError::Io { .. }));
        let mut broken = Canvas::new(4, 4);
        broken.rgb.pop();
        let err = broken.save(&dir.path().join("y.png")).unwrap_err();
        assert!(matches!(err, PngError::Encode { .. }));
        let err = Canvas::new(0, 4)
            .save(&dir.path().join("z.png"))
            .unwrap_err();
        assert!(matches!(err, PngError::Encode { .. }));
    }
}
