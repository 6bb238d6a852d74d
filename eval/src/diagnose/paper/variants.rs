//! The profiles each observation is computed with: the starting profile,
//! each defect of the sensor model switched off in turn, and the fitted
//! profile.

use serde::Serialize;

/// The defects switched off in turn: the `sensor.<name>` stage and what it
/// models (the pipe-navigation paper's suspects: "secondary reflections
/// from the pipeline, lens scattering, poor camera calibration and other
/// camera imperfections").
pub const DEFECTS: [(&str, &str); 9] = [
    ("multipath", "secondary reflections between surfaces"),
    ("psf", "lens scattering"),
    ("wiggling", "range error periodic in range (calibration)"),
    ("fpn", "per-pixel offsets and gains (calibration)"),
    ("vignetting", "lens vignetting"),
    ("emitter_pattern", "the emitter's fall-off with angle"),
    ("noise", "shot and read noise"),
    ("subpixel", "mixed pixels at jump edges"),
    ("motion", "motion during the four taps"),
];

/// One profile the observations are computed with.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Variant {
    /// `defaults`, `no_<defect>`, `fitted`.
    pub key: String,
    pub label: String,
    /// `--set` assignments on top of the starting profile and its sets.
    pub sets: Vec<String>,
}

/// The starting profile.
pub fn defaults() -> Variant {
    Variant { key: "defaults".into(), label: "defaults".into(), sets: Vec::new() }
}

/// Each defect off in turn; only the defects the starting profile has on
/// (`enabled(name)`).
pub fn defects_off(enabled: &dyn Fn(&str) -> bool) -> Vec<Variant> {
    DEFECTS
        .iter()
        .filter(|(name, _)| enabled(name))
        .map(|(name, _)| Variant {
            key: format!("no_{name}"),
            label: format!("{name} off"),
            sets: vec![format!("sensor.{name}.enabled=false")],
        })
        .collect()
}

/// The fitted profile.
pub fn fitted(sets: Vec<String>) -> Variant {
    Variant { key: "fitted".into(), label: "fitted".into(), sets }
}

/// What a defect models, by its `sensor.<name>`.
pub fn describe(name: &str) -> &'static str {
    DEFECTS.iter().find(|(n, _)| *n == name).map_or("", |(_, d)| d)
}
