//! Text in pictures: anti-aliased glyphs of the bundled DejaVu Sans
//! (`assets/fonts/DejaVuSans-subset.ttf`, compiled into the binary), rasterised
//! from their outlines with exact area coverage (ab_glyph) and blended over the
//! picture; characters the font lacks fall back to 8x8 bitmap glyphs
//! (font8x8), drawn at the same size.
//!
//! Sizes are in multiples of a `scale`: a line of text is laid out in a box
//! `8 * scale` pixels high (the bitmap font's cell), the baseline lies
//! `7 * scale` below its top, and the font's capital height is `7 * scale`
//! (DejaVu Sans: 0.729 em, so the em is `9.6 * scale` pixels). Advances and
//! kerning are the font's, at sub-pixel positions.

use ab_glyph::{point, Font, FontRef, GlyphId, PxScale, ScaleFont};
use font8x8::{UnicodeFonts, BASIC_FONTS, GREEK_FONTS, LATIN_FONTS};
use std::sync::OnceLock;

/// DejaVu Sans, subset to the characters the pictures use (see
/// `assets/fonts/README.md`).
static DEJAVU_SANS: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans-subset.ttf");

/// The bundled font, parsed once; `None` only if the embedded file were unreadable, in
/// which case every character takes the bitmap fallback.
fn bundled_font() -> Option<&'static FontRef<'static>> {
    static FONT: OnceLock<Option<FontRef<'static>>> = OnceLock::new();
    FONT.get_or_init(|| FontRef::try_from_slice(DEJAVU_SANS).ok())
        .as_ref()
}

/// The font size at `scale` that makes capitals `7 * scale` pixels high. ab_glyph's
/// [`PxScale`] is the pixel height of ascent − descent, so the capital height (the outline
/// height of `H` in font units) is converted through the font's unscaled height.
fn px_scale(font: &FontRef<'static>, scale: u32) -> PxScale {
    let cap_units = font
        .outline(font.glyph_id('H'))
        .map_or(0.729 * font.units_per_em().unwrap_or(2048.0), |o| {
            (o.bounds.max.y - o.bounds.min.y).abs()
        });
    PxScale::from(7.0 * scale as f32 * font.height_unscaled() / cap_units)
}

/// One laid-out character: the font's glyph at a pen position, or a bitmap
/// fallback at a whole-pixel position.
enum Placed {
    Outline(ab_glyph::Glyph),
    Bitmap { x: f32, bits: [u8; 8] },
}

/// Lays out `s` from the pen position `x` on the baseline `baseline` and
/// returns the placed characters and the pen position after the last one.
fn layout(s: &str, x: f32, baseline: f32, scale: u32) -> (Vec<Placed>, f32) {
    let scale = scale.max(1);
    let mut pen = x;
    let mut placed = Vec::with_capacity(s.len());
    let Some(font) = bundled_font() else {
        for ch in s.chars() {
            placed.push(Placed::Bitmap {
                x: pen,
                bits: bitmap_glyph(ch),
            });
            pen += 8.0 * scale as f32;
        }
        return (placed, pen);
    };
    let px = px_scale(font, scale);
    let scaled = font.as_scaled(px);
    let mut previous: Option<GlyphId> = None;
    let mut before = None;
    let mut chars = s.chars().peekable();
    while let Some(typed) = chars.next() {
        let ch = typographic(typed, before, chars.peek().copied());
        before = Some(typed);
        let id = font.glyph_id(ch);
        if id.0 == 0 {
            placed.push(Placed::Bitmap {
                x: pen.round(),
                bits: bitmap_glyph(ch),
            });
            pen = pen.round() + 8.0 * scale as f32;
            previous = None;
            continue;
        }
        if let Some(p) = previous {
            pen += scaled.kern(p, id);
        }
        placed.push(Placed::Outline(
            id.with_scale_and_position(px, point(pen, baseline)),
        ));
        pen += scaled.h_advance(id);
        previous = Some(id);
    }
    (placed, pen)
}

/// The character drawn for `ch` between `before` and `after`: a hyphen-minus that signs a
/// number (a digit or a point follows, no letter or digit precedes: "-0.5", "(-1, 2)") is
/// drawn as the minus sign U+2212, as typeset mathematics has it; "mixed-primal" and "1e-6"
/// keep their hyphens.
fn typographic(ch: char, before: Option<char>, after: Option<char>) -> char {
    let signs_number = after.is_some_and(|c| c.is_ascii_digit() || c == '.');
    let after_word = before.is_some_and(char::is_alphanumeric);
    if ch == '-' && signs_number && !after_word {
        '\u{2212}'
    } else {
        ch
    }
}

/// Calls `paint(x, y, coverage)` for every pixel that `s` covers, drawn with
/// the top-left corner of its line box at `(x, y)`; coverage is in `(0, 1]`.
pub(crate) fn rasterise(s: &str, x: i32, y: i32, scale: u32, mut paint: impl FnMut(i64, i64, f32)) {
    let scale = scale.max(1);
    let baseline = y as f32 + 7.0 * scale as f32;
    let (placed, _) = layout(s, x as f32, baseline, scale);
    for p in placed {
        match p {
            Placed::Outline(glyph) => {
                let Some(outline) = bundled_font().and_then(|f| f.outline_glyph(glyph)) else {
                    continue;
                };
                let b = outline.px_bounds();
                let (x0, y0) = (b.min.x as i64, b.min.y as i64);
                outline.draw(|gx, gy, c| {
                    if c > 0.0 {
                        paint(x0 + i64::from(gx), y0 + i64::from(gy), c.min(1.0));
                    }
                });
            }
            Placed::Bitmap { x: gx, bits } => {
                let s = i64::from(scale);
                for (row, line) in bits.iter().enumerate() {
                    for col in 0..8 {
                        if (line >> col) & 1 == 1 {
                            for (dx, dy) in (0..s).flat_map(|dx| (0..s).map(move |dy| (dx, dy))) {
                                paint(
                                    gx as i64 + col * s + dx,
                                    i64::from(y) + row as i64 * s + dy,
                                    1.0,
                                );
                            }
                        }
                    }
                }
            }
        }
    }
}

/// Width in whole pixels of `s` laid out at `scale` (the pen advance, rounded up).
pub(crate) fn width(s: &str, scale: u32) -> u32 {
    let (_, end) = layout(s, 0.0, 0.0, scale);
    end.max(0.0).ceil() as u32
}

/// The 8x8 bitmap of `ch`: basic Latin, then Latin-1 and Greek, else `?`.
fn bitmap_glyph(ch: char) -> [u8; 8] {
    BASIC_FONTS
        .get(ch)
        .or_else(|| LATIN_FONTS.get(ch))
        .or_else(|| GREEK_FONTS.get(ch))
        .or_else(|| BASIC_FONTS.get('?'))
        .unwrap_or([0; 8])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every character the pictures' titles, labels and legends use has an outline in the
    /// bundled font (none takes the bitmap fallback).
    #[test]
    fn the_bundled_font_covers_the_labels() {
        let font = bundled_font().expect("the embedded font parses");
        let labels = "AZaz09 .,:;()[]+-=/%_|<>'\"σ₁₂ λ τ Δ ∇ ‖ ᵀ × ≤ ≥ − · … ½ ⊗ ∈ √ ± ° π α \
                      Ω θ φ ψ ε δ μ κ ∞ ≈ ⁻¹ ² ³ ⁿ ⁺ ₀ ₄ ₐ ₖ ᵢ ᵥ → ← é ü";
        for ch in labels.chars().filter(|c| !c.is_whitespace()) {
            assert_ne!(font.glyph_id(ch).0, 0, "no glyph for {ch:?}");
        }
    }

    /// Capitals span `7 * scale` rows above the baseline: "H" at scale 2 covers rows 0..14
    /// of its line box (edge rows may be partly covered: one row of slack each side).
    #[test]
    fn capitals_are_seven_scale_units_high() {
        let mut rows = Vec::new();
        rasterise("H", 0, 100, 2, |_, y, c| {
            if c > 0.5 {
                rows.push(y - 100);
            }
        });
        let (top, bottom) = (*rows.iter().min().unwrap(), *rows.iter().max().unwrap());
        assert!((0..=1).contains(&top), "top row {top}");
        assert!((12..=13).contains(&bottom), "bottom row {bottom}");
    }

    /// The edges are anti-aliased: a round glyph has partly covered pixels, and its
    /// coverage sums to its ink area, between a filled box and nothing.
    #[test]
    fn edges_are_anti_aliased() {
        let (mut partial, mut full) = (0, 0);
        rasterise("O", 0, 0, 3, |_, _, c| {
            if c < 0.95 {
                partial += 1;
            } else {
                full += 1;
            }
        });
        assert!(partial > 20 && full > 20, "partial {partial}, full {full}");
    }

    /// Widths are proportional (an "i" is narrower than an "m") and add up along a line up
    /// to kerning and rounding (under a pixel per pair at this size).
    #[test]
    fn widths_are_proportional_and_additive() {
        assert!(width("i", 2) < width("m", 2));
        let (ab, a, b) = (width("ab", 2), width("a", 2), width("b", 2));
        assert!(ab <= a + b && ab + 2 >= a + b, "{ab} vs {a} + {b}");
        assert_eq!(width("", 2), 0);
    }

    /// Negative numbers get the minus sign, words keep their hyphens.
    #[test]
    fn numbers_take_the_minus_sign() {
        let t = |s: &str| -> String {
            let v: Vec<char> = s.chars().collect();
            (0..v.len())
                .map(|k| typographic(v[k], k.checked_sub(1).map(|j| v[j]), v.get(k + 1).copied()))
                .collect()
        };
        assert_eq!(t("-0.5"), "\u{2212}0.5");
        assert_eq!(t("(-1, -.5)"), "(\u{2212}1, \u{2212}.5)");
        assert_eq!(t("x = -2"), "x = \u{2212}2");
        assert_eq!(t("mixed-primal"), "mixed-primal");
        assert_eq!(t("1e-6"), "1e-6");
        assert_eq!(t("a - b"), "a - b");
        assert!(width("-1", 2) > width("1", 2));
    }

    /// A character the font lacks is drawn as an 8x8 bitmap glyph (`?` where the bitmap
    /// font has none either) of `8 * scale` pixels, fully covered.
    #[test]
    fn missing_characters_fall_back_to_the_bitmap_font() {
        let ch = '漢';
        assert_eq!(bundled_font().unwrap().glyph_id(ch).0, 0);
        assert_eq!(width("漢", 3), 24);
        let mut ink = 0;
        rasterise("漢", 0, 0, 1, |x, y, c| {
            assert!((0..8).contains(&x) && (0..8).contains(&y) && c == 1.0);
            ink += 1;
        });
        let expected: u32 = bitmap_glyph('?').iter().map(|r| r.count_ones()).sum();
        assert_eq!(ink, expected);
    }
}
