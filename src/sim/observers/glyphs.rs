//! Tensor pictures of the final state of a coupled run (the paper's Figure 5): for the Piola
//! pull-back of the unstressed diffusion (D0 C⁻¹ for the paper's law), the stress-assisted
//! reference tensor D = J F⁻¹ d(σ) F⁻ᵀ and the second Piola–Kirchhoff stress S, ellipse glyphs
//! (eigenvectors and eigenvalues) on a regular sub-sample of the reference body, outlines
//! coloured by the pressure, over a colour map of the tensor's Frobenius norm:
//! `png/glyphs_pullback.png`, `png/glyphs_diffusion.png`, `png/glyphs_pk2.png`. The same
//! tensors are the VTU cell data ([`super::VtuObserver`]), where ParaView's Tensor Glyph filter
//! draws them.

use crate::coupling::ElementTensors;
use crate::io::plot::{render_tensor_glyphs, sample_glyph_points, Background, Glyph, GlyphFigure};
use crate::io::png::Colormap;
use crate::mesh::PointLocator;
use crate::sim::error::SimError;
use crate::sim::observer::{Observer, RunEnd};
use crate::sim::summary::Summary;
use crate::sim::Simulation;
use nalgebra::Matrix2;
use std::path::{Path, PathBuf};

/// Draws the glyph pictures at the end of a coupled run (whatever its outcome).
pub struct GlyphsObserver {
    dir: PathBuf,
    per_side: usize,
    width: u32,
    colormap: Colormap,
}

impl GlyphsObserver {
    /// `per_side` × `per_side` glyphs, pictures `width` pixels wide, into `dir/png/`.
    pub fn new(dir: PathBuf, per_side: usize, width: u32) -> Self {
        Self {
            dir,
            per_side,
            width,
            colormap: Colormap::default(),
        }
    }

    /// The backgrounds in `colormap` (default: [`Colormap::default`]).
    #[must_use]
    pub fn coloured(mut self, colormap: Colormap) -> Self {
        self.colormap = colormap;
        self
    }
}

impl Observer for GlyphsObserver {
    fn name(&self) -> &str {
        "glyphs"
    }

    fn finish(
        &mut self,
        sim: &Simulation,
        _end: &RunEnd,
        _summary: &mut Summary,
    ) -> Result<(), SimError> {
        if sim.coupling().is_some() {
            write_glyph_pictures(&self.dir, sim, self.per_side, (self.width, self.colormap))?;
        }
        Ok(())
    }
}

fn sym(m: &Matrix2<f64>) -> [f64; 3] {
    [m[(0, 0)], m[(1, 1)], 0.5 * (m[(0, 1)] + m[(1, 0)])]
}

/// Writes `png/glyphs_pullback.png`, `png/glyphs_diffusion.png`, `png/glyphs_pk2.png` of the
/// state of the coupled `sim` with `per_side` × `per_side` glyphs; returns the paths (none
/// without mechanics).
///
/// # Errors
/// Output failures.
pub fn write_glyph_pictures(
    dir: &Path,
    sim: &Simulation,
    per_side: usize,
    (width, colormap): (u32, Colormap),
) -> Result<Vec<PathBuf>, SimError> {
    let Some(c) = sim.coupling() else {
        return Ok(Vec::new());
    };
    let (mesh, t) = (sim.mesh(), sim.time());
    let tensors = c.mechanics.element_tensors(mesh);
    let locator = PointLocator::new(mesh);
    let (lo, hi) = mesh.bounding_box();
    let centres = sample_glyph_points([lo, hi], per_side, per_side);
    let located: Vec<(usize, [f64; 2])> = centres
        .iter()
        .filter_map(|&p| locator.locate(mesh, p).map(|l| (l.triangle, p)))
        .collect();
    type Pick = fn(&ElementTensors) -> &Matrix2<f64>;
    let ell = "loss of ellipticity";
    let panels: [(&str, &str, &str, &str, Pick); 3] = [
        (
            "pullback",
            "D0 C^-1 (Piola pull-back)",
            "|D0 C^-1|",
            ell,
            |e| &e.pullback,
        ),
        ("diffusion", "D = J F^-1 d(sigma) F^-T", "|D|", ell, |e| {
            &e.diffusion
        }),
        (
            "pk2",
            "S (second Piola-Kirchhoff)",
            "|S|",
            "compression",
            |e| &e.pk2,
        ),
    ];
    let pressure: Vec<f64> = located.iter().map(|(k, _)| tensors[*k].pressure).collect();
    let finite = |v: &[f64]| {
        v.iter()
            .filter(|x| x.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            })
    };
    // A (numerically) uniform field still needs a readable colour range: widen ranges below
    // 1e-9 relative (round-off of a homogeneous state) to ±1 % of the value.
    let range = |(lo, hi): (f64, f64)| {
        let scale = lo.abs().max(hi.abs()).max(1e-300);
        if hi - lo > 1e-9 * scale {
            (lo, hi)
        } else {
            let m = 0.5 * (lo + hi);
            (m - 0.01 * scale, m + 0.01 * scale)
        }
    };
    // The pressure on the diverging map, centred on p = 0 whatever the range of this state:
    // grey p = 0, red p > 0, blue p < 0.
    let (p_lo, p_hi) = finite(&pressure);
    let p_max = p_lo.abs().max(p_hi.abs());
    let prange = if p_max.is_finite() && p_max > 0.0 {
        (-p_max, p_max)
    } else {
        range((p_lo, p_hi))
    };
    let mut paths = Vec::new();
    for (name, title, label, negative_label, pick) in panels {
        let norm: Vec<f64> = tensors.iter().map(|e| pick(e).norm()).collect();
        let glyphs: Vec<Glyph> = located
            .iter()
            .zip(&pressure)
            .map(|((k, p), &pv)| Glyph {
                centre: *p,
                tensor: sym(pick(&tensors[*k])),
                colour_value: pv,
            })
            .collect();
        let title = format!("{title}, t = {t:.1}, outline: pressure p");
        let fig = GlyphFigure {
            points: &mesh.points,
            triangles: &mesh.triangles,
            background: Background::Cellwise(&norm),
            background_range: Some(range(finite(&norm))),
            background_colormap: colormap,
            background_label: label,
            glyphs: &glyphs,
            glyph_colormap: Colormap::Coolwarm,
            glyph_range: Some(prange),
            glyph_label: "p",
            glyph_size: None,
            negative_label,
            title: &title,
            width,
        };
        let path = dir.join(format!("png/glyphs_{name}.png"));
        render_tensor_glyphs(&fig)
            .and_then(|canvas| canvas.save(&path))
            .map_err(|e| SimError::output(&path, e))?;
        paths.push(path);
    }
    Ok(paths)
}
