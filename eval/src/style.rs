//! The look of every plot: the font, DejaVu Sans, shipped in
//! `eval/assets/` (its licence beside it) so that plots draw the same on
//! any machine, fontconfig or not; and the colours.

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

/// The colours of a plot's series, in order (Tableau's ten, grey left out:
/// it is [`GREY`], for what matches nothing).
pub const PALETTE: [plotters::style::RGBColor; 9] = [
    plotters::style::RGBColor(31, 119, 180),
    plotters::style::RGBColor(255, 127, 14),
    plotters::style::RGBColor(44, 160, 44),
    plotters::style::RGBColor(214, 39, 40),
    plotters::style::RGBColor(148, 103, 189),
    plotters::style::RGBColor(140, 86, 75),
    plotters::style::RGBColor(227, 119, 194),
    plotters::style::RGBColor(188, 189, 34),
    plotters::style::RGBColor(23, 190, 207),
];

/// Grey: detections that match nothing.
pub const GREY: plotters::style::RGBColor = plotters::style::RGBColor(150, 150, 150);
