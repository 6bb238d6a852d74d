//! What the renderers give: the passes of a phasor estimate, one
//! renderer's images of the frame, and the frame both render.

// For the link in Frame's docs.
#[cfg(doc)]
use tofpipe_sim::mesh::Mesh;

/// Independent passes of a phasor estimate: per pass (re, im) per pixel.
#[derive(Debug, Clone, Default)]
pub struct Passes {
    pub re: Vec<Vec<f64>>,
    pub im: Vec<Vec<f64>>,
    pub spp_per_pass: u32,
    pub seconds: f64,
    /// Seconds of each pass (Mitsuba: inside mi.render only).
    pub pass_seconds: Vec<f64>,
}

/// One renderer's images of the frame.
#[derive(Debug, Clone, Default)]
pub struct Side {
    /// Distance along the pixel-centre ray (m); 0 where the ray escapes.
    pub depth: Vec<f64>,
    /// Direct amplitude (tofpipe units) at the pixel centre.
    pub direct: Vec<f64>,
    /// Range of the direct phasor over the pixel's sub-pixel grid (m).
    pub direct_range: Vec<f64>,
    /// Per bounce setting, the passes of the whole phasor.
    pub multipath: Vec<Passes>,
    /// Timing renders (one bounce), one per samples-per-pixel setting, each
    /// pass one draw; and the direct light alone from the same camera rays.
    pub timing: Vec<Passes>,
    pub timing_direct: Vec<Passes>,
    /// Mitsuba: the direct phasor of the 4 x 4 sub-pixel grid (one pass).
    pub grid_direct: Passes,
}

pub struct Frame {
    pub width: usize,
    pub height: usize,
    pub cx: f64,
    pub cy: f64,
    pub modulation_hz: f64,
    /// tofpipe's labels on the mesh (region averages).
    pub label: Vec<f32>,
    /// Analytic geometry: label and cos of incidence at the pixel centre.
    pub label_analytic: Vec<f32>,
    pub cos_analytic: Vec<f64>,
    pub sagitta_m: f64,
    /// Largest distance of a facet behind the true surface (inner side of
    /// bends), see [`Mesh::bulge_m`].
    pub bulge_m: f64,
    /// Per pixel: the analytic and the mesh centre rays hit the same
    /// surface (owner and normal, `centre_hits::same_surface`).
    pub same_surface: Vec<bool>,
    /// Scenes with objects: named pixel masks of the object regions
    /// (`object_regions`), empty otherwise.
    pub object_regions: Vec<(String, Vec<bool>)>,
}
