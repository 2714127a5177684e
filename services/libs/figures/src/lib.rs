//! # wec-figures: what the project's PNG figures share
//!
//! `wec-eval` and `wec-soak` draw their figures with plotters' bitmap backend. Text is rendered
//! with a font compiled into the binary (DejaVu Sans, `fonts/`, licence in
//! `fonts/LICENSE-DejaVu.txt`) through plotters' `ab_glyph` feature, so drawing needs no system
//! font libraries (no fontconfig, no freetype) and gives the same pixels on every machine.
//!
//! Call [`init`] before drawing; it registers the font as [`FONT`] once per process.

use std::sync::OnceLock;

/// The font family every figure uses: the embedded DejaVu Sans.
pub const FONT: &str = "sans-serif";

/// The embedded font file.
const DEJAVU_SANS: &[u8] = include_bytes!("../fonts/DejaVuSans.ttf");

/// Registers the embedded font with plotters (once; later calls return the first result).
/// An error means the embedded file is not a font, which the tests rule out.
pub fn init() -> Result<(), FontError> {
    static DONE: OnceLock<Result<(), FontError>> = OnceLock::new();
    *DONE.get_or_init(|| {
        plotters::style::register_font(FONT, plotters::style::FontStyle::Normal, DEJAVU_SANS)
            .map_err(|_| FontError)
    })
}

/// The embedded font could not be parsed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FontError;

impl std::fmt::Display for FontError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("the embedded font (DejaVu Sans) could not be parsed")
    }
}

impl std::error::Error for FontError {}

#[cfg(test)]
mod tests {
    use plotters::prelude::*;

    #[test]
    fn text_renders_with_the_embedded_font() {
        super::init().unwrap();
        let (w, h) = (200u32, 60u32);
        let mut pixels = vec![255u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut pixels, (w, h)).into_drawing_area();
            root.draw(&Text::new("f_ex 123", (5, 10), (super::FONT, 30)))
                .unwrap();
            root.present().unwrap();
        }
        let dark = pixels.chunks(3).filter(|p| p[0] < 128).count();
        assert!(dark > 50, "the text left {dark} dark pixels");
    }
}
