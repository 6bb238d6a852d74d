//! Synthetic frames for the folder's unit tests.

use tofpipe_sim::profile::C;

use super::images::{Frame, Passes, Side};

/// A small synthetic frame: a wall at 1..2 m, amplitude 0.5 cos / d^2,
/// multipath phasors with a known range error, identical on both sides.
pub(super) fn side(w: usize, h: usize, f: f64, depth_add: f64, albedo: f64, mp_shift: f64) -> Side {
    let n = w * h;
    let depth: Vec<f64> = (0..n).map(|i| 1.0 + (i % w) as f64 / w as f64 + depth_add).collect();
    let direct: Vec<f64> = depth.iter().map(|d| albedo * 0.8 / (d * d)).collect();
    let k = std::f64::consts::TAU * f / C;
    let mut p = Passes { spp_per_pass: 16, ..Default::default() };
    for pass in 0..4 {
        let jitter = (pass as f64 - 1.5) * 1e-4;
        let l: Vec<f64> = depth.iter().map(|d| 2.0 * d + 2.0 * (0.05 + mp_shift + jitter)).collect();
        p.re.push(l.iter().zip(&direct).map(|(l, a)| a * (k * l).cos()).collect());
        p.im.push(l.iter().zip(&direct).map(|(l, a)| -a * (k * l).sin()).collect());
    }
    Side {
        direct_range: depth.clone(),
        depth,
        direct,
        multipath: vec![p.clone(), p],
        timing: Vec::new(),
        timing_direct: Vec::new(),
        grid_direct: Passes::default(),
    }
}

pub(super) fn frame(w: usize, h: usize) -> Frame {
    let n = w * h;
    Frame {
        width: w,
        height: h,
        cx: (w as f64 - 1.0) / 2.0,
        cy: (h as f64 - 1.0) / 2.0,
        modulation_hz: 20e6,
        label: vec![1.0; n],
        label_analytic: vec![1.0; n],
        cos_analytic: vec![0.5; n],
        sagitta_m: 1.5e-5,
        bulge_m: 0.0,
        same_surface: vec![true; n],
        object_regions: Vec::new(),
    }
}
