//! The embedded font. plotters' `ab_glyph` feature renders text only with fonts registered at
//! run time; we register DejaVu Sans (Bitstream Vera licence, see `assets/`) once per process.

use std::sync::OnceLock;

use plotters::style::{FontStyle, register_font};

use crate::error::{PlotError, Result};

static DEJAVU_SANS: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Registers the font under [`crate::FONT`]; cheap after the first call.
pub(crate) fn ensure_registered() -> Result<()> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        // Bold and italic fall back to the normal face (plotters looks up Normal when a style
        // is missing), which keeps the binary to one font file.
        register_font(crate::FONT, FontStyle::Normal, DEJAVU_SANS).is_ok()
    });
    if ok { Ok(()) } else { Err(PlotError::Font) }
}

#[cfg(test)]
mod tests {
    #[test]
    fn font_registers() {
        super::ensure_registered().unwrap();
        super::ensure_registered().unwrap();
    }
}
