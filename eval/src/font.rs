//! The font of every plot: DejaVu Sans, shipped in `eval/assets/` (its
//! licence beside it), so that plots draw the same on any machine,
//! fontconfig or not.

use std::sync::OnceLock;

/// The family name plots ask for.
pub const FAMILY: &str = "sans-serif";

static REGISTERED: OnceLock<bool> = OnceLock::new();

/// Registers the font with `plotters` once; false if it could not be.
pub fn ensure_registered() -> bool {
    *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FAMILY, plotters::style::FontStyle::Normal, include_bytes!("../assets/DejaVuSans.ttf")).is_ok()
    })
}
