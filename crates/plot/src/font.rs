//! The embedded DejaVu Sans font, registered with plotters once, so plots draw in slim containers
//! without system fonts.

use std::sync::Once;

use plotters::style::FontStyle;

/// The font family name under which the embedded font is registered.
pub const FONT: &str = "sans-serif";

static FONT_BYTES: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// Registers the embedded font with plotters (idempotent, cheap after the first call).
pub fn ensure_font() {
    REGISTER.call_once(|| {
        for style in [FontStyle::Normal, FontStyle::Bold] {
            // The bytes are a valid TrueType file compiled into the binary.
            if plotters::style::register_font(FONT, style, FONT_BYTES).is_err() {
                panic!("the embedded font does not parse");
            }
        }
    });
}
