//! Animated GIF from a sequence of pictures (e.g. V snapshots of a spiral run), with the `gif`
//! crate's NeuQuant palette quantisation per frame.

use super::png::Canvas;
use std::path::Path;

/// Writes `frames` (all of one size) as a looping GIF with `delay_cs` hundredths of a second per
/// frame, atomically (a temporary file renamed into place).
///
/// # Errors
/// No frames, frames of different sizes, pictures larger than 65535 pixels per side, I/O.
pub fn write_gif(path: &Path, frames: &[Canvas], delay_cs: u16) -> Result<(), String> {
    let first = frames
        .first()
        .ok_or("an animation needs at least one frame")?;
    let (w, h) = (first.width, first.height);
    let (w16, h16) = (
        u16::try_from(w).map_err(|_| format!("frame width {w} exceeds 65535"))?,
        u16::try_from(h).map_err(|_| format!("frame height {h} exceeds 65535"))?,
    );
    let mut bytes = Vec::new();
    {
        let mut enc = gif::Encoder::new(&mut bytes, w16, h16, &[]).map_err(|e| e.to_string())?;
        enc.set_repeat(gif::Repeat::Infinite)
            .map_err(|e| e.to_string())?;
        for (k, c) in frames.iter().enumerate() {
            if (c.width, c.height) != (w, h) {
                return Err(format!(
                    "frame {k} is {}x{}, the first is {w}x{h}",
                    c.width, c.height
                ));
            }
            let mut frame = gif::Frame::from_rgb_speed(w16, h16, &c.rgb, 10);
            frame.delay = delay_cs;
            enc.write_frame(&frame).map_err(|e| e.to_string())?;
        }
    }
    super::atomic_write(path, &bytes).map_err(|e| format!("{}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Goal: a two-frame animation decodes back to two frames of the right size whose colours
    /// survive the palette quantisation (pure colours are in every palette).
    #[test]
    fn two_frames_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.gif");
        let mut a = Canvas::new(20, 10);
        a.fill_rect(0, 0, 10, 10, [255, 0, 0]);
        let mut b = Canvas::new(20, 10);
        b.fill_rect(10, 0, 10, 10, [0, 0, 255]);
        write_gif(&p, &[a, b], 5).unwrap();
        let mut opts = gif::DecodeOptions::new();
        opts.set_color_output(gif::ColorOutput::RGBA);
        let mut dec = opts.read_info(std::fs::File::open(&p).unwrap()).unwrap();
        let f = dec.read_next_frame().unwrap().unwrap();
        assert_eq!((f.width, f.height, f.delay), (20, 10, 5));
        assert_eq!(&f.buffer[0..3], &[255, 0, 0]);
        let f = dec.read_next_frame().unwrap().unwrap();
        assert_eq!(
            &f.buffer[(10 * 4) as usize..(10 * 4 + 3) as usize],
            &[0, 0, 255]
        );
        assert!(dec.read_next_frame().unwrap().is_none());
        assert!(write_gif(&p, &[], 5).is_err());
        assert!(write_gif(&p, &[Canvas::new(2, 2), Canvas::new(3, 2)], 5).is_err());
    }
}
