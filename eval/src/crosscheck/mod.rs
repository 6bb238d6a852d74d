//! `tofpipe crosscheck`: the same frame rendered by tofpipe and by Mitsuba 3
//! (with mitransient), compared quantity by quantity.
//!
//! * Export: the frame's geometry tessellated into triangles (one PLY per
//!   albedo), the pinhole camera, the point emitter at the camera centre
//!   (radiant intensity `pi * I0`, so that Mitsuba's radiance
//!   `rho / pi * I * cos / d^2` equals tofpipe's amplitude
//!   `rho * I0 * cos / d^2`: the global scale between the two is exactly 1)
//!   and the albedos, as `spec.json`, read by `eval/crosscheck/driver.py`.
//! * tofpipe renders the same frame on the same triangles (vertices rounded
//!   to f32 as in the PLY) and on its analytic geometry.
//! * Compared: depth along the pixel-centre ray, direct amplitude at the
//!   pixel centre, and the multipath range error (range of the whole
//!   phasor minus range of the direct phasor over the pixel) with 1 and 2
//!   indirect bounces and without a limit, as image means and ring / label
//!   region means, with the noise of each estimate from independent passes.
//!
//! Surfaces: two-sided Lambertian triangles in both renderers (Mitsuba's
//! `twosided` BSDF, tofpipe's two-sided triangles). The mesh cuts junction
//! openings to within one facet, so a few rays there reach the back of a
//! facet; Mitsuba always stops a ray at a back face (and a one-sided BSDF
//! would make it black) while tofpipe's one-sided triangles let it pass:
//! two-sided surfaces make both treat those facets alike.
//!
//! Camera conventions: tofpipe's camera frame is x right, y down, z forward
//! with pixel centres at integer coordinates; Mitsuba's is x left, y up,
//! z forward with pixel centres at +0.5. The camera-to-world matrix given
//! to Mitsuba is therefore `R diag(-1, -1, 1)` (a half turn about the view
//! axis), and a principal point at tofpipe's `((W - 1) / 2, (H - 1) / 2)` is
//! Mitsuba's film centre.

use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;
use tofpipe_sim::geometry::SceneGeometry;
use tofpipe_sim::mesh::{Mesh, tessellate};
use tofpipe_sim::network::Network;
use tofpipe_sim::profile::{C, CameraProfile};
use tofpipe_sim::render::Renderer;
use tofpipe_sim::scene::Scene;
use tofpipe_sim::sensor::{phase_of, range_of_phase};

use crate::bench::{self, NoisePoint};
use tofpipe_core::error::CoreError;
use tofpipe_core::fsutil::{write_atomic_with, write_json_atomic};

/// Tolerances of the must-show checks (issue 4).
pub const DEPTH_TOL_MM: f64 = 0.5;
pub const AMPLITUDE_TOL_REL: f64 = 0.005;
pub const MULTIPATH_TOL_MM: f64 = 1.0;
pub const MULTIPATH_TOL_REL: f64 = 0.05;
/// Round-off allowance of the analytic depth check on top of the sagitta
/// (Mitsuba intersects in f32: ~1e-6 relative, a few um at 3 m).
pub const ANALYTIC_SLACK_MM: f64 = 0.05;
/// Pixels whose centre ray one renderer sees pass through the mesh and
/// the other not, allowed as a fraction of the image: Mitsuba's f32
/// ray-triangle test is not watertight, and on the axis of a straight pipe
/// the rays of the image diagonals run exactly along the quads' diagonal
/// edges (about 20 such pixels of 25 344 in `straight.toml`, 18 to 26
/// depending on the tessellation).
pub const EDGE_CRACK_MAX_FRACTION: f64 = 5e-3;
/// Direct-amplitude outlier pixels allowed, as a fraction of the image.
pub const AMPLITUDE_OUTLIER_MAX_FRACTION: f64 = 1e-3;
/// Sub-pixel grid (n x n) over which both renderers integrate the multipath
/// phasors: tofpipe with `sensor.subpixel.n = n`, Mitsuba's direct phasor
/// with a stratified n x n sampler without jitter (the same points).
pub const SUBPIXEL_N: u32 = 4;
/// Depth-edge pixels, counted apart from the multipath comparison: a pixel
/// whose centre depth (analytic geometry) differs from one of its 8
/// neighbours' by more than this fraction of the smaller. Such a pixel may
/// hold two surfaces at different distances, and its phasor then depends on
/// how the pixel is integrated: tofpipe's 4 x 4 grid and Mitsuba's random
/// positions see different fractions of each surface (obstacle_box frame
/// 50: the box's top edge 1 m ahead over the end wall 3 m ahead, ten times
/// brighter, moves the range error of that row of pixels by some 100 mm
/// either way). A smooth wall changes its centre depth by at most 7 % per
/// pixel in these scenes (the pipe wall next to straight.toml's end wall:
/// cot(3.8 deg) x 0.27 deg); a depth edge by 20 % (T-junction openings) to
/// 200 % (the box).
pub const DEPTH_EDGE_REL: f64 = 0.2;
/// Largest number of samples per pixel in one Mitsuba render call.
pub const MAX_PASS_SPP: u32 = 512;

/// What to run.
#[derive(Debug, Clone)]
pub struct Options {
    pub scene: PathBuf,
    pub frame: usize,
    /// Multipath samples per pixel (each renderer, each bounce setting).
    pub spp: u32,
    /// Mitsuba's multipath samples per pixel with 1 and 2 bounces (default:
    /// spp): its BSDF-sampled estimate converges more slowly.
    pub mitsuba_spp: Option<u32>,
    /// Samples per pixel of the unlimited-bounce render (default: spp; 0:
    /// not rendered).
    pub spp_unlimited: Option<u32>,
    /// Tessellation: segments around each pipe.
    pub segments: usize,
    /// Bounces tofpipe uses for the "unlimited" comparison.
    pub tof_unlimited_bounces: u32,
    pub out: PathBuf,
    /// Deliberate errors on the Mitsuba side: `albedo=FACTOR`,
    /// `camera_offset_m=D` (along the view direction).
    pub perturb: Vec<String>,
    /// Python of the venv with the pinned packages (default
    /// target/crosscheck-venv/bin/python, created by
    /// eval/crosscheck/setup.sh when missing).
    pub python: Option<PathBuf>,
    pub seed: u64,
    /// Check the multipath agreement of every ring / label region, not
    /// only of the image mean.
    pub check_regions: bool,
    /// Time to a per-pixel noise of TIMING_TARGET_MM of the one-bounce
    /// multipath range error: samples per pixel to measure at (empty: not
    /// measured), and draws (independent renders) at each.
    pub timing: Vec<u32>,
    pub timing_draws: usize,
    /// Also compare tof_unlimited_bounces bounces on both sides.
    pub like_for_like: bool,
}

/// Per-pixel noise target of the timing measurement (issue 4: "the time
/// each renderer needs for the one-bounce multipath phasor of
/// straight.toml at 2 mm per-pixel noise").
pub const TIMING_TARGET_MM: f64 = 2.0;

/// One bounce setting: tofpipe's indirect bounces and Mitsuba's max_depth.
#[derive(Debug, Clone)]
pub struct Setting {
    pub key: String,
    pub tof_bounces: u32,
    pub mi_max_depth: i32,
    /// Part of the must-show checks (unlimited bounces are only reported).
    pub checked: bool,
}

/// The bounce settings: 1 and 2 indirect bounces (checked), with
/// `like_for_like` the same `tof_unlimited` bounces on both sides
/// (reported), and tofpipe's `tof_unlimited` bounces against Mitsuba's
/// unlimited depth (reported).
pub fn settings(tof_unlimited: u32, like_for_like: bool) -> Vec<Setting> {
    let mut v = vec![
        Setting { key: "bounces_1".into(), tof_bounces: 1, mi_max_depth: 3, checked: true },
        Setting { key: "bounces_2".into(), tof_bounces: 2, mi_max_depth: 4, checked: true },
    ];
    if like_for_like {
        v.push(Setting {
            key: format!("bounces_{tof_unlimited}"),
            tof_bounces: tof_unlimited,
            mi_max_depth: tof_unlimited as i32 + 2,
            checked: false,
        });
    }
    v.push(Setting { key: "unlimited".into(), tof_bounces: tof_unlimited, mi_max_depth: -1, checked: false });
    v
}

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
}

fn wrap(x: f64, period: f64) -> f64 {
    x - period * (x / period).round()
}

fn range_of(re: f64, im: f64, f: f64) -> f64 {
    range_of_phase(phase_of(re, im), f)
}

/// Which passes of an estimate to combine.
#[derive(Debug, Clone, Copy)]
enum Use {
    All,
    Only(usize),
    AllBut(usize),
}

/// Multipath range error per pixel (m) of the mean phasor of the passes
/// `which`, against `direct_range`.
fn range_error(p: &Passes, direct_range: &[f64], f: f64, which: Use) -> Vec<f64> {
    let amb = C / (2.0 * f);
    let ks: Vec<usize> = match which {
        Use::All => (0..p.re.len()).collect(),
        Use::Only(k) => vec![k],
        Use::AllBut(k) => (0..p.re.len()).filter(|&j| j != k).collect(),
    };
    (0..direct_range.len())
        .map(|i| {
            let (re, im) = ks.iter().fold((0.0, 0.0), |(a, b), &k| (a + p.re[k][i], b + p.im[k][i]));
            wrap(range_of(re, im, f) - direct_range[i], amb)
        })
        .collect()
}

/// The range-error images an estimate's statistics need: of all passes,
/// of each pass alone and of all passes but one (jackknife).
struct ErrorImages {
    all: Vec<f64>,
    per_pass: Vec<Vec<f64>>,
    leave_one_out: Vec<Vec<f64>>,
}

impl ErrorImages {
    fn new(p: &Passes, direct_range: &[f64], f: f64) -> Self {
        let k = p.re.len();
        ErrorImages {
            all: range_error(p, direct_range, f, Use::All),
            per_pass: (0..k).map(|j| range_error(p, direct_range, f, Use::Only(j))).collect(),
            leave_one_out: if k >= 2 { (0..k).map(|j| range_error(p, direct_range, f, Use::AllBut(j))).collect() } else { Vec::new() },
        }
    }
}

fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn std_err(v: &[f64]) -> f64 {
    let n = v.len() as f64;
    if n < 2.0 {
        return f64::NAN;
    }
    let m = mean(v);
    (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0) / n).sqrt()
}

/// Regions for the averages: rings of radius (px) about the principal
/// point, and tofpipe's labels.
pub const RINGS_PX: [f64; 6] = [0.0, 20.0, 40.0, 60.0, 80.0, f64::INFINITY];

fn regions(fr: &Frame, valid: &[bool]) -> Vec<(String, Vec<usize>)> {
    let mut out = vec![("image".to_string(), (0..valid.len()).filter(|&i| valid[i]).collect::<Vec<_>>())];
    for k in 0..RINGS_PX.len() - 1 {
        let (lo, hi) = (RINGS_PX[k], RINGS_PX[k + 1]);
        let px: Vec<usize> = (0..valid.len())
            .filter(|&i| {
                let (c, r) = ((i % fr.width) as f64, (i / fr.width) as f64);
                let rad = (c - fr.cx).hypot(r - fr.cy);
                valid[i] && rad >= lo && rad < hi
            })
            .collect();
        let name = if hi.is_finite() { format!("ring_{lo:.0}_{hi:.0}px") } else { format!("ring_{lo:.0}px_out") };
        out.push((name, px));
    }
    for (code, name) in [(1.0, "label_pipe_wall"), (2.0, "label_branch_or_bend"), (3.0, "label_end_wall"), (4.0, "label_obstacle")] {
        let px: Vec<usize> = (0..valid.len()).filter(|&i| valid[i] && fr.label[i] == code).collect();
        out.push((name.to_string(), px));
    }
    // Regions under 50 pixels are too noisy to mean anything.
    out.retain(|(_, px)| px.len() >= 50);
    out
}

/// Depth-edge pixels (see [`DEPTH_EDGE_REL`]) of a centre-depth image
/// (0 where the ray escapes, which counts as infinitely far).
fn depth_edges(fr: &Frame, depth: &[f64]) -> Vec<bool> {
    let (w, h) = (fr.width as i64, fr.height as i64);
    let d = |c: i64, r: i64| {
        let v = depth[(r * w + c) as usize];
        if v > 0.0 { v } else { f64::INFINITY }
    };
    (0..w * h)
        .map(|i| {
            let (c, r) = (i % w, i / w);
            let a = d(c, r);
            (-1..=1).any(|dr| {
                (-1..=1).any(|dc| {
                    let (cc, rr) = (c + dc, r + dr);
                    if (dc == 0 && dr == 0) || cc < 0 || rr < 0 || cc >= w || rr >= h {
                        return false;
                    }
                    let b = d(cc, rr);
                    if a.is_infinite() || b.is_infinite() {
                        return a.is_infinite() != b.is_infinite();
                    }
                    (a - b).abs() > DEPTH_EDGE_REL * a.min(b)
                })
            })
        })
        .collect()
}

/// A region mean of the range error from K passes.
///
/// The range error of a pixel is a nonlinear function (the phase) of its
/// phasor estimate, so the mean over pixels of the range error of a noisy
/// estimate is biased: by O(1/N) at N samples per pixel once the estimate
/// is well converged, and by far more while rare, bright contributions are
/// still missing from most pixels (Mitsuba's BSDF sampling seen from far
/// surfaces: the wall next to the camera, lit hundreds of times brighter,
/// is found by few samples). The plain mean is therefore corrected by the
/// jackknife over the passes: `K m - (K - 1) mean_k m_(-k)`, with `m_(-k)`
/// the region mean of the estimate without pass k; its standard error is
/// the jackknife's `sqrt((K - 1) / K sum_k (m_(-k) - mean)^2)`, and the
/// correction itself (`bias`) is reported: where it is not small, the
/// estimate has not reached the O(1/N) regime and needs more samples.
#[derive(Debug, Clone, Copy)]
struct RegionStat {
    /// Jackknife (bias-corrected) mean.
    mean: f64,
    se: f64,
    /// Plain mean minus the corrected one.
    bias: f64,
    /// Plain mean and the standard error of the per-pass means (the figure
    /// reported before the correction; it ignores the bias).
    plain: f64,
    plain_se: f64,
}

fn region_stat(e: &ErrorImages, px: &[usize]) -> RegionStat {
    let m = |img: &[f64]| px.iter().map(|&i| img[i]).sum::<f64>() / px.len() as f64;
    let plain = m(&e.all);
    let means: Vec<f64> = e.per_pass.iter().map(|v| m(v)).collect();
    let loo: Vec<f64> = e.leave_one_out.iter().map(|v| m(v)).collect();
    let k = loo.len() as f64;
    if k < 2.0 {
        return RegionStat { mean: plain, se: f64::NAN, bias: 0.0, plain, plain_se: f64::NAN };
    }
    let lm = mean(&loo);
    let jack = k * plain - (k - 1.0) * lm;
    let se = ((k - 1.0) / k * loo.iter().map(|x| (x - lm).powi(2)).sum::<f64>()).sqrt();
    RegionStat { mean: jack, se, bias: plain - jack, plain, plain_se: std_err(&means) }
}

/// Median over `px` of the per-pixel standard deviation of one pass.
fn per_pass_pixel_noise(per_pass: &[Vec<f64>], px: &[usize]) -> f64 {
    let k = per_pass.len() as f64;
    if k < 2.0 {
        return f64::NAN;
    }
    let sd: Vec<f64> = px
        .iter()
        .map(|&i| {
            let m = per_pass.iter().map(|e| e[i]).sum::<f64>() / k;
            (per_pass.iter().map(|e| (e[i] - m).powi(2)).sum::<f64>() / (k - 1.0)).sqrt()
        })
        .collect();
    quantile(sd, 0.5)
}

/// The comparison of tofpipe (`mesh` on the shared triangles, `analytic`
/// on its own geometry) with Mitsuba (`mi`). Returns the report; its
/// `agree` is false when any must-show check fails.
pub fn compare(fr: &Frame, mesh: &Side, analytic: &Side, mi: &Side, sets: &[Setting], check_regions: bool) -> Value {
    let n = fr.width * fr.height;
    let f = fr.modulation_hz;
    let mut failures: Vec<String> = Vec::new();
    // Depth on the shared mesh.
    let hit = |s: &Side, i: usize| s.depth[i] > 0.0;
    let hit_mismatch = (0..n).filter(|&i| hit(mesh, i) != hit(mi, i)).count();
    let both_all: Vec<usize> = (0..n).filter(|&i| hit(mesh, i) && hit(mi, i)).collect();
    let depth_max_raw = both_all.iter().map(|&i| (mesh.depth[i] - mi.depth[i]).abs() * 1e3).fold(0.0, f64::max);
    // Crack pixels: the ray slips through a shared triangle edge in one
    // renderer (and hits whatever lies behind, or nothing).
    let crack: Vec<bool> =
        (0..n).map(|i| hit(mesh, i) != hit(mi, i) || (hit(mesh, i) && (mesh.depth[i] - mi.depth[i]).abs() * 1e3 > DEPTH_TOL_MM)).collect();
    let cracks = crack.iter().filter(|&&c| c).count();
    let both: Vec<usize> = both_all.iter().copied().filter(|&i| !crack[i]).collect();
    let depth_diff: Vec<f64> = (0..n).map(|i| if hit(mesh, i) && hit(mi, i) { mesh.depth[i] - mi.depth[i] } else { 0.0 }).collect();
    let depth_abs: Vec<f64> = both.iter().map(|&i| depth_diff[i].abs() * 1e3).collect();
    let depth_max = depth_abs.iter().cloned().fold(0.0, f64::max);
    if depth_max > DEPTH_TOL_MM || cracks as f64 > EDGE_CRACK_MAX_FRACTION * n as f64 {
        failures.push(format!("depth: max |diff| {depth_max:.3} mm (tolerance {DEPTH_TOL_MM}) outside {cracks} crack pixels (at most {:.0} allowed; raw max {depth_max_raw:.1} mm)", EDGE_CRACK_MAX_FRACTION * n as f64));
    }
    // Depth of the analytic geometry: inside the true surface by at most
    // the sagitta, measured along the surface normal, where both see the
    // same surface (junction openings are cut to within one facet).
    // Pixels at junction-opening rims, where the mesh's cut (to within one
    // facet) shows another surface than the exact cut, are counted apart:
    // a gap over 1 mm along the normal.
    let candidates: Vec<usize> = both.iter().copied().filter(|&i| hit(analytic, i) && fr.label_analytic[i] == fr.label[i]).collect();
    let rim = |i: usize| ((analytic.depth[i] - mi.depth[i]) * fr.cos_analytic[i]).abs() > 1e-3;
    let rims = candidates.iter().filter(|&&i| rim(i)).count();
    let same: Vec<usize> = candidates.iter().copied().filter(|&i| !rim(i)).collect();
    let gaps: Vec<f64> = same.iter().map(|&i| (analytic.depth[i] - mi.depth[i]) * fr.cos_analytic[i] * 1e3).collect();
    let gap_max = gaps.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let gap_min = gaps.iter().cloned().fold(f64::INFINITY, f64::min);
    let an_abs_max = same.iter().map(|&i| (analytic.depth[i] - mi.depth[i]).abs() * 1e3).fold(0.0, f64::max);
    let (sag_mm, bulge_mm) = (fr.sagitta_m * 1e3, fr.bulge_m * 1e3);
    if gap_max > sag_mm + ANALYTIC_SLACK_MM || gap_min < -bulge_mm - ANALYTIC_SLACK_MM || rims as f64 > 0.01 * n as f64 {
        failures.push(format!("analytic depth: normal gap {gap_min:.4}..{gap_max:.4} mm outside -{bulge_mm:.4}..{sag_mm:.4} mm (bulge..sagitta) or {rims} opening-rim pixels (at most 1 %)"));
    }
    // Direct amplitude, global scale fixed by the units: 1.
    let scale = 1.0;
    let lit: Vec<usize> = both.iter().copied().filter(|&i| mesh.direct[i] > 0.0).collect();
    let amp_rel: Vec<f64> =
        (0..n).map(|i| if mesh.direct[i] > 0.0 && hit(mi, i) { mi.direct[i] * scale / mesh.direct[i] - 1.0 } else { 0.0 }).collect();
    let amp_abs: Vec<f64> = lit.iter().map(|&i| amp_rel[i].abs()).collect();
    let amp_max_raw = amp_abs.iter().cloned().fold(0.0, f64::max);
    // Outlier pixels (single pixels at junction-opening rims, where facets
    // of two pipes cross and the two renderers' shadow-ray offsets decide
    // differently whether the emitter is visible) are counted apart.
    let amp_outliers = amp_abs.iter().filter(|&&a| a > AMPLITUDE_TOL_REL).count();
    let amp_abs: Vec<f64> = amp_abs
        .into_iter()
        .filter(|&a| a <= AMPLITUDE_TOL_REL || amp_outliers as f64 > AMPLITUDE_OUTLIER_MAX_FRACTION * n as f64)
        .collect();
    let amp_max = amp_abs.iter().cloned().fold(0.0, f64::max);
    let fitted = quantile(lit.iter().map(|&i| mi.direct[i] / mesh.direct[i]).collect(), 0.5);
    if amp_max > AMPLITUDE_TOL_REL {
        failures.push(format!("amplitude: max relative diff {amp_max:.5} (tolerance {AMPLITUDE_TOL_REL})"));
    }
    let an_lit: Vec<usize> = same.iter().copied().filter(|&i| analytic.direct[i] > 0.0).collect();
    let an_amp: Vec<f64> = an_lit.iter().map(|&i| (mi.direct[i] / analytic.direct[i] - 1.0).abs()).collect();
    // Multipath.
    let edge = depth_edges(fr, &analytic.depth);
    let edges = edge.iter().filter(|&&e| e).count();
    let valid: Vec<bool> = (0..n).map(|i| hit(mesh, i) && hit(mi, i) && !crack[i] && !edge[i] && mesh.direct[i] > 0.0).collect();
    let edge_px: Vec<usize> = (0..n).filter(|&i| edge[i] && hit(mesh, i) && hit(mi, i) && !crack[i] && mesh.direct[i] > 0.0).collect();
    let regs = regions(fr, &valid);
    let mut mp = serde_json::Map::new();
    for (s, set) in sets.iter().enumerate() {
        let (Some(tp), Some(mp_mi)) = (mesh.multipath.get(s), mi.multipath.get(s)) else { continue };
        if regs.is_empty() {
            failures.push(format!("{}: no pixels to compare", set.key));
            continue;
        }
        let (e_tof, e_mi) = (ErrorImages::new(tp, &mesh.direct_range, f), ErrorImages::new(mp_mi, &mi.direct_range, f));
        let diff: Vec<f64> = (0..n).map(|i| if valid[i] { e_tof.all[i] - e_mi.all[i] } else { 0.0 }).collect();
        let absd: Vec<f64> = (0..n).filter(|&i| valid[i]).map(|i| diff[i].abs() * 1e3).collect();
        let image_px = &regs[0].1;
        let (noise_tof, noise_mi) =
            (per_pass_pixel_noise(&e_tof.per_pass, image_px) * 1e3, per_pass_pixel_noise(&e_mi.per_pass, image_px) * 1e3);
        let mut rows = serde_json::Map::new();
        let mut ok_all = true;
        let mut meaningful_all = true;
        let mut worst: Option<(f64, String)> = None;
        for (name, px) in &regs {
            let (t, m) = (region_stat(&e_tof, px), region_stat(&e_mi, px));
            let tol = (MULTIPATH_TOL_MM * 1e-3).max(MULTIPATH_TOL_REL * m.mean.abs());
            let d = t.mean - m.mean;
            let sigma = t.se.hypot(m.se);
            let ok = d.abs() <= tol;
            // Meaningful: the noise of the difference is under a third of
            // the tolerance, and neither side's bias correction exceeds a
            // third of it (the correction removes the O(1/N) bias; where it
            // is large the next order may not be negligible).
            let meaningful = 3.0 * sigma <= tol && 3.0 * t.bias.abs().max(m.bias.abs()) <= tol;
            ok_all &= ok;
            meaningful_all &= meaningful;
            let line = format!(
                "{name}: tofpipe {:.2} +- {:.2} mm vs mitsuba {:.2} +- {:.2} mm (diff {:+.2}, tolerance {:.2})",
                t.mean * 1e3,
                t.se * 1e3,
                m.mean * 1e3,
                m.se * 1e3,
                d * 1e3,
                tol * 1e3
            );
            if worst.as_ref().is_none_or(|(r, _)| d.abs() / tol > *r) {
                worst = Some((d.abs() / tol, line.clone()));
            }
            rows.insert(
                name.clone(),
                json!({
                    "pixels": px.len(),
                    "tofpipe_mean_mm": t.mean * 1e3, "tofpipe_se_mm": t.se * 1e3, "tofpipe_bias_correction_mm": t.bias * 1e3,
                    "tofpipe_plain_mean_mm": t.plain * 1e3, "tofpipe_plain_se_mm": t.plain_se * 1e3,
                    "mitsuba_mean_mm": m.mean * 1e3, "mitsuba_se_mm": m.se * 1e3, "mitsuba_bias_correction_mm": m.bias * 1e3,
                    "mitsuba_plain_mean_mm": m.plain * 1e3, "mitsuba_plain_se_mm": m.plain_se * 1e3,
                    "diff_mm": d * 1e3, "diff_sigma_mm": sigma * 1e3, "tolerance_mm": tol * 1e3,
                    "within": ok, "noise_small_enough": meaningful,
                }),
            );
            if set.checked && !ok && (check_regions || name == "image") {
                failures.push(format!("{} {line}", set.key));
            }
        }
        let img = &rows["image"];
        mp.insert(
            set.key.to_string(),
            json!({
                "tofpipe_bounces": set.tof_bounces, "mitsuba_max_depth": set.mi_max_depth, "checked": set.checked,
                "tofpipe_spp": tp.spp_per_pass as usize * tp.re.len(), "tofpipe_passes": tp.re.len(), "tofpipe_seconds": tp.seconds,
                "mitsuba_spp": mp_mi.spp_per_pass as usize * mp_mi.re.len(), "mitsuba_passes": mp_mi.re.len(), "mitsuba_seconds": mp_mi.seconds,
                "multipath_mean_abs_diff_mm": mean(&absd), "multipath_p95_abs_diff_mm": quantile(absd.clone(), 0.95),
                "tofpipe_mean_range_error_mm": img["tofpipe_mean_mm"], "tofpipe_mean_range_error_se_mm": img["tofpipe_se_mm"],
                "mitsuba_mean_range_error_mm": img["mitsuba_mean_mm"], "mitsuba_mean_range_error_se_mm": img["mitsuba_se_mm"],
                "tofpipe_pixel_noise_median_mm": noise_tof / (tp.re.len() as f64).sqrt(),
                "mitsuba_pixel_noise_median_mm": noise_mi / (mp_mi.re.len() as f64).sqrt(),
                "tofpipe_pixel_noise_per_pass_mm": noise_tof, "mitsuba_pixel_noise_per_pass_mm": noise_mi,
                "all_regions_within": ok_all, "all_regions_noise_small_enough": meaningful_all,
                "depth_edge_pixels": edge_px.len(),
                "depth_edge_tofpipe_mean_mm": edge_px.iter().map(|&i| e_tof.all[i]).sum::<f64>() / edge_px.len().max(1) as f64 * 1e3,
                "depth_edge_mitsuba_mean_mm": edge_px.iter().map(|&i| e_mi.all[i]).sum::<f64>() / edge_px.len().max(1) as f64 * 1e3,
                "worst_region": worst.map(|w| w.1),
                "regions": rows,
            }),
        );
    }
    json!({
        "agree": failures.is_empty(),
        "failures": failures,
        "pixels": n,
        "depth_max_abs_mm": depth_max,
        "depth_p95_abs_mm": quantile(depth_abs, 0.95),
        "depth_hit_mismatch_pixels": hit_mismatch,
        "depth_crack_pixels": cracks,
        "depth_max_abs_mm_including_cracks": depth_max_raw,
        "multipath_depth_edge_pixels": edges,
        "multipath_checks": if check_regions { "image and regions" } else { "image mean (regions reported)" },
        "depth_analytic_max_abs_mm": an_abs_max,
        "depth_analytic_normal_gap_min_mm": gap_min,
        "depth_analytic_normal_gap_max_mm": gap_max,
        "depth_analytic_compared_pixels": same.len(),
        "depth_analytic_other_surface_pixels": both.len() - candidates.len(),
        "depth_analytic_opening_rim_pixels": rims,
        "sagitta_mm": sag_mm,
        "bulge_mm": bulge_mm,
        "amplitude_scale": scale,
        "amplitude_scale_fitted_median": fitted,
        "amplitude_max_rel": amp_max,
        "amplitude_outlier_pixels": amp_outliers,
        "amplitude_max_rel_including_outliers": amp_max_raw,
        "amplitude_p95_rel": quantile(amp_abs, 0.95),
        "amplitude_analytic_max_rel": an_amp.iter().cloned().fold(0.0, f64::max),
        "amplitude_analytic_p95_rel": quantile(an_amp, 0.95),
        "multipath": mp,
    })
}

/// Diverging colour map (blue - white - red) of `v / scale`; pixels
/// `!valid` are grey.
pub fn write_diff_png(path: &Path, w: usize, h: usize, v: &[f64], valid: &[bool], scale: f64) -> Result<(), String> {
    let mut img = image::RgbImage::new(w as u32, h as u32);
    for i in 0..w * h {
        let px = if !valid[i] {
            [96, 96, 96]
        } else {
            let x = (v[i] / scale).clamp(-1.0, 1.0);
            let a = (255.0 * (1.0 - x.abs())).round() as u8;
            if x >= 0.0 { [255, a, a] } else { [a, a, 255] }
        };
        img.put_pixel((i % w) as u32, (i / w) as u32, image::Rgb(px));
    }
    write_atomic_with(path, |tmp| {
        img.save_with_format(tmp, image::ImageFormat::Png)
            .map_err(|e| CoreError::Invalid { path: tmp.to_path_buf(), message: e.to_string() })
    })
    .map_err(|e| e.to_string())
}

/// Raw little-endian f32 image (row-major), written atomically.
fn write_f32(path: &Path, v: &[f64]) -> Result<(), String> {
    let bytes: Vec<u8> = v.iter().flat_map(|&x| (x as f32).to_le_bytes()).collect();
    tofpipe_core::fsutil::write_atomic(path, &bytes).map_err(|e| e.to_string())
}

/// Build folder (target/ of the workspace, or CARGO_TARGET_DIR).
pub fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR").map(PathBuf::from).unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target"))
}

fn libllvm19() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("DRJIT_LIBLLVM_PATH") {
        return Some(PathBuf::from(p));
    }
    let dir = Path::new("/usr/lib/x86_64-linux-gnu");
    let mut found: Vec<PathBuf> = std::fs::read_dir(dir)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.file_name().and_then(|f| f.to_str()).is_some_and(|f| f.starts_with("libLLVM") && f.contains("19")))
        .collect();
    found.sort();
    found.into_iter().next()
}

/// Passes: at least 4 (for the noise and the jackknife), 8 from 128
/// samples on (the jackknife's standard error then has 7 degrees of
/// freedom), each at most MAX_PASS_SPP and a multiple of the sub-pixel
/// grid.
pub fn passes_for(spp: u32) -> (u32, u32) {
    let n2 = SUBPIXEL_N * SUBPIXEL_N;
    let passes = spp.div_ceil(MAX_PASS_SPP).max((spp / n2).clamp(4, 8));
    let per = spp.div_ceil(passes).div_ceil(n2).max(1) * n2;
    (passes, per)
}

/// tofpipe's side: depth, direct amplitude (pixel centre), direct range
/// over the sub-pixel grid and the multipath passes.
pub fn tofpipe_side(
    scene: &Scene,
    geom: impl Fn() -> Option<SceneGeometry>,
    frame: usize,
    sets: &[Setting],
    spp: &[u32],
    seed: u64,
) -> Result<(Side, Vec<f32>, Vec<f64>), String> {
    let e = |e: tofpipe_sim::SimError| e.to_string();
    let mk = |sets_: &[String]| -> Result<Renderer, String> {
        let p = CameraProfile::load("ideal", sets_).map_err(e)?;
        match geom() {
            Some(g) => Renderer::with_geometry(scene, p, g).map_err(e),
            None => Renderer::new(scene, p).map_err(e),
        }
    };
    let r1 = mk(&[])?;
    let pose = r1.pose(frame).map_err(e)?;
    let (light, truth) = r1.render_light(&pose, seed, frame as u64);
    let depth: Vec<f64> = truth.range.iter().map(|&t| t as f64).collect();
    let n = depth.len();
    let cos: Vec<f64> = (0..n)
        .map(|i| {
            let (c, r) = (i % r1.camera.width, i / r1.camera.width);
            let d = r1.camera.pixel_ray(c, r);
            -(d.x * truth.normal[0][i] as f64 + d.y * truth.normal[1][i] as f64 + d.z * truth.normal[2][i] as f64)
        })
        .collect();
    let mut rn = mk(&["sensor.subpixel.enabled=true".to_string(), format!("sensor.subpixel.n={SUBPIXEL_N}")])?;
    let (_, tn) = rn.render_light(&pose, seed, frame as u64);
    let direct_range: Vec<f64> = tn.range_direct.iter().map(|&t| t as f64).collect();
    let mut multipath: Vec<Passes> = Vec::new();
    for (s, set) in sets.iter().enumerate() {
        // The like-for-like and the unlimited setting share tofpipe's render.
        if let Some(j) = (0..s).find(|&j| sets[j].tof_bounces == set.tof_bounces && spp[j] == spp[s]) {
            multipath.push(multipath[j].clone());
            continue;
        }
        let (passes, per) = passes_for(spp[s]);
        rn.multipath = Some((set.tof_bounces, per));
        let t0 = Instant::now();
        let mut p = Passes { spp_per_pass: per, ..Default::default() };
        for k in 0..passes {
            let (l, _) = rn.render_light(&pose, seed.wrapping_add(1 + s as u64 * 1000 + k as u64), frame as u64);
            p.re.push(l.re);
            p.im.push(l.im);
        }
        p.seconds = t0.elapsed().as_secs_f64();
        multipath.push(p);
    }
    Ok((
        Side {
            depth,
            direct: light.dc.clone(),
            direct_range,
            multipath,
            timing: Vec::new(),
            timing_direct: Vec::new(),
            grid_direct: Passes::default(),
        },
        truth.label,
        cos,
    ))
}

fn read_f32(path: &Path, n: usize, ch: usize) -> Result<Vec<f32>, String> {
    let b = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    if b.len() != n * ch * 4 {
        return Err(format!("{}: {} bytes, want {}", path.display(), b.len(), n * ch * 4));
    }
    Ok(b.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
}

/// Runs the Mitsuba driver on `spec` and reads its images back.
fn mitsuba_side(python: &Path, dir: &Path, n: usize, f: f64, sets: &[Setting], timing: &[u32]) -> Result<Side, String> {
    let driver = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("crosscheck/driver.py");
    let home = target_dir().join("crosscheck-home");
    std::fs::create_dir_all(&home).map_err(|e| e.to_string())?;
    let mut cmd = Command::new(python);
    cmd.arg(&driver).arg(dir.join("spec.json")).arg(dir.join("mitsuba")).env("HOME", &home);
    if let Some(l) = libllvm19() {
        cmd.env("DRJIT_LIBLLVM_PATH", l);
    }
    let st = cmd.status().map_err(|e| format!("{}: {e}", python.display()))?;
    if !st.success() {
        return Err(format!("the Mitsuba driver failed ({st})"));
    }
    let mdir = dir.join("mitsuba");
    let idx: Value =
        serde_json::from_str(&std::fs::read_to_string(mdir.join("mitsuba.json")).map_err(|e| e.to_string())?).map_err(|e| e.to_string())?;
    let renders = idx["renders"].as_array().ok_or("mitsuba.json: no renders")?;
    let get = |name: &str| renders.iter().find(|r| r["name"] == name).ok_or(format!("mitsuba.json: no render {name}"));
    let files = |r: &Value| -> Vec<PathBuf> {
        r["files"].as_array().map(|a| a.iter().filter_map(|f| f.as_str()).map(|f| mdir.join(f)).collect()).unwrap_or_default()
    };
    let one = |name: &str, ch: usize| -> Result<Vec<f32>, String> { read_f32(&files(get(name)?)[0], n, ch) };
    let depth = one("depth", 1)?.iter().map(|&v| v as f64).collect();
    let direct = one("direct", 1)?.iter().map(|&v| v as f64).collect();
    let d2 = one("direct_phasor", 3)?;
    let direct_range = (0..n).map(|i| range_of(d2[3 * i] as f64, d2[3 * i + 1] as f64, f)).collect();
    // Each render's passes (whole phasor) and, with `with_direct`, the
    // direct light alone from the same camera rays.
    let read = |name: &str| -> Result<(Passes, Passes), String> {
        let r = get(name)?;
        let mut p = Passes {
            spp_per_pass: r["spp"].as_u64().unwrap_or(0) as u32,
            seconds: r["seconds"].as_f64().unwrap_or(0.0),
            ..Default::default()
        };
        let mut d = p.clone();
        let secs = |k: &str| r[k].as_array().map(|a| a.iter().filter_map(|x| x.as_f64()).collect()).unwrap_or_default();
        p.pass_seconds = secs("pass_seconds");
        d.pass_seconds = secs("direct_pass_seconds");
        let list = |k: &str| -> Vec<PathBuf> {
            r[k].as_array().map(|a| a.iter().filter_map(|f| f.as_str()).map(|f| mdir.join(f)).collect()).unwrap_or_default()
        };
        for (q, key) in [(&mut p, "files"), (&mut d, "direct_files")] {
            for file in list(key) {
                let v = read_f32(&file, n, 3)?;
                q.re.push((0..n).map(|i| v[3 * i] as f64).collect());
                q.im.push((0..n).map(|i| v[3 * i + 1] as f64).collect());
            }
        }
        Ok((p, d))
    };
    // The phasor compared: the direct light of the 4 x 4 grid (the points
    // tofpipe traces) plus Mitsuba's indirect light, the difference of its
    // whole and its direct-only phasor from the same camera rays. Mitsuba's
    // random positions in the pixel would otherwise integrate the direct
    // light over the pixel differently from the grid, which at a depth edge
    // (obstacle_box: the box 1 m ahead over the end wall 3 m ahead, ten
    // times fainter) moves the range of the whole phasor by far more than
    // the multipath does.
    let mut multipath = Vec::new();
    for set in sets {
        let (mut p, d) = read(&set.key)?;
        if d.re.len() != p.re.len() {
            return Err(format!("mitsuba.json: {}: {} direct-only passes for {} passes", set.key, d.re.len(), p.re.len()));
        }
        for k in 0..p.re.len() {
            for i in 0..n {
                p.re[k][i] += d2[3 * i] as f64 - d.re[k][i];
                p.im[k][i] += d2[3 * i + 1] as f64 - d.im[k][i];
            }
        }
        multipath.push(p);
    }
    let (timing, timing_direct) = timing.iter().map(|t| read(&format!("timing_{t}"))).collect::<Result<Vec<_>, _>>()?.into_iter().unzip();
    let grid_direct = Passes {
        re: vec![(0..n).map(|i| d2[3 * i] as f64).collect()],
        im: vec![(0..n).map(|i| d2[3 * i + 1] as f64).collect()],
        spp_per_pass: SUBPIXEL_N * SUBPIXEL_N,
        ..Default::default()
    };
    Ok(Side { depth, direct, direct_range, multipath, timing, timing_direct, grid_direct })
}

/// One renderer's timing curve as JSON: the points, the noise exponent
/// between the first and the last point (-0.5 for the 1/sqrt(S) law; a
/// stratified estimate such as tofpipe's falls faster), the samples and
/// seconds per frame to the target by the 1/sqrt(S) law from the last
/// point, and, where two measured points bracket the target, by log-log
/// interpolation between them.
fn timing_curve(points: &[NoisePoint], what: &str) -> Value {
    let pts: Vec<Value> = points.iter().map(|p| json!({"spp": p.spp, "seconds_per_frame": p.seconds_per_frame, "pixel_noise_median_mm": p.median_mm, "pixel_noise_p95_mm": p.p95_mm, "mean_range_error_mm": p.mean_error_mm})).collect();
    let (Some(first), Some(last)) = (points.first(), points.last()) else { return json!({"what": what, "points": pts}) };
    let exponent =
        if last.spp != first.spp { (last.median_mm / first.median_mm).ln() / (last.spp as f64 / first.spp as f64).ln() } else { f64::NAN };
    let (s_med, t_med) = last.at_target(last.median_mm, TIMING_TARGET_MM);
    let (s_p95, t_p95) = last.at_target(last.p95_mm, TIMING_TARGET_MM);
    let bracket = points
        .windows(2)
        .find(|w| w[0].median_mm >= TIMING_TARGET_MM && w[1].median_mm <= TIMING_TARGET_MM && w[1].spp > w[0].spp)
        .map(|w| {
            let (a, b) = (&w[0], &w[1]);
            let ls = (b.spp as f64 / a.spp as f64).ln();
            let s = a.spp as f64 * ((a.median_mm / TIMING_TARGET_MM).ln() / (a.median_mm / b.median_mm).ln() * ls).exp();
            let t = a.seconds_per_frame * (s / a.spp as f64).powf((b.seconds_per_frame / a.seconds_per_frame).ln() / ls);
            (s, t)
        });
    json!({
        "what": what, "points": pts, "noise_exponent": exponent,
        "spp_to_target_median_pixel": s_med, "seconds_to_target_median_pixel": t_med,
        "spp_to_target_p95_pixel": s_p95, "seconds_to_target_p95_pixel": t_p95,
        "spp_to_target_median_pixel_interpolated": bracket.map(|b| b.0), "seconds_to_target_median_pixel_interpolated": bracket.map(|b| b.1),
    })
}

/// Mitsuba's timing renders as noise points (the measurement of
/// [`bench::multipath_noise`]: per-pixel standard deviation over the draws of
/// the range error; its median and 95th percentile over the pixels hit).
/// `indirect_only`: the noise of the indirect light alone (the grid's direct
/// light plus the difference of the whole and the direct-only render from
/// the same camera rays), timed as both renders; otherwise the whole
/// phasor as one render gives it, whose noise also holds that of where in
/// the pixel the samples fell.
fn mitsuba_noise_points(mi: &Side, grid: &Passes, spps: &[u32], f: f64, indirect_only: bool) -> Vec<NoisePoint> {
    let px: Vec<usize> = (0..mi.depth.len()).filter(|&i| mi.depth[i] > 0.0).collect();
    spps.iter()
        .zip(mi.timing.iter().zip(&mi.timing_direct))
        .map(|(&spp, (w, d))| {
            let mut p = w.clone();
            let mut secs = w.pass_seconds.clone();
            if indirect_only {
                for k in 0..p.re.len() {
                    for i in 0..p.re[k].len() {
                        p.re[k][i] += grid.re[0][i] - d.re[k][i];
                        p.im[k][i] += grid.im[0][i] - d.im[k][i];
                    }
                }
                secs = secs.iter().zip(&d.pass_seconds).map(|(a, b)| a + b).collect();
            }
            let draws: Vec<Vec<f64>> = (0..p.re.len()).map(|k| range_error(&p, &mi.direct_range, f, Use::Only(k))).collect();
            let m = draws.len() as f64;
            let mut sd: Vec<f64> = px
                .iter()
                .map(|&i| {
                    let mu = draws.iter().map(|d| d[i]).sum::<f64>() / m;
                    (draws.iter().map(|d| (d[i] - mu).powi(2)).sum::<f64>() / (m - 1.0)).sqrt() * 1e3
                })
                .collect();
            let mean_err = draws.iter().map(|d| px.iter().map(|&i| d[i]).sum::<f64>()).sum::<f64>() / (m * px.len() as f64) * 1e3;
            sd.sort_by(f64::total_cmp);
            NoisePoint {
                spp,
                seconds_per_frame: quantile(secs, 0.5),
                median_mm: sd[sd.len() / 2],
                p95_mm: sd[sd.len() * 95 / 100],
                mean_error_mm: mean_err,
            }
        })
        .collect()
}

fn machine() -> Value {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| t.lines().find(|l| l.starts_with("model name")).and_then(|l| l.split_once(':')).map(|(_, v)| v.trim().to_string()));
    let load = std::fs::read_to_string("/proc/loadavg").ok().map(|t| t.split_whitespace().take(3).collect::<Vec<_>>().join(" "));
    json!({"cpu": cpu, "threads": rayon::current_num_threads(), "load_average_1_5_15_min": load})
}

/// The timing measurement: for each renderer the per-pixel noise (median
/// pixel) of the one-bounce multipath range error against samples per
/// pixel and seconds per frame, and the extrapolated samples and seconds
/// to TIMING_TARGET_MM. tofpipe is measured by [`bench::multipath_noise`] as
/// compared here (shared mesh, 4 x 4 sub-pixel grid, which Mitsuba's
/// random positions in the pixel also integrate) and as `tofpipe bench
/// --multipath 1` runs it (analytic geometry, pixel centre).
fn timing(scene: &Scene, mesh: &Mesh, opt: &Options, mi: &Side, f: f64) -> Result<Value, String> {
    let e = |e: tofpipe_sim::SimError| e.to_string();
    let before = machine();
    let sub = ["sensor.subpixel.enabled=true".to_string(), format!("sensor.subpixel.n={SUBPIXEL_N}")];
    // Each point in turn, up to the first below the target (the target is
    // then bracketed; larger S would only cost time).
    let curve = |r: &mut Renderer| -> Result<Vec<NoisePoint>, String> {
        let mut pts = Vec::new();
        for &s in &opt.timing {
            pts.extend(bench::multipath_noise(r, opt.frame, 1, &[s], opt.timing_draws).map_err(|e| e.to_string())?);
            if pts.last().is_some_and(|p| p.median_mm < TIMING_TARGET_MM) {
                break;
            }
        }
        Ok(pts)
    };
    let mut rm = Renderer::with_geometry(scene, CameraProfile::load("ideal", &sub).map_err(e)?, SceneGeometry::from_mesh_sided(mesh, true))
        .map_err(e)?;
    let tm = curve(&mut rm)?;
    let mut ra = Renderer::new(scene, CameraProfile::load("ideal", &[]).map_err(e)?).map_err(e)?;
    let ta = curve(&mut ra)?;
    let mp = mitsuba_noise_points(mi, &mi.grid_direct, &opt.timing, f, false);
    let mpi = mitsuba_noise_points(mi, &mi.grid_direct, &opt.timing, f, true);
    Ok(json!({
        "target_mm": TIMING_TARGET_MM,
        "bounces": 1,
        "draws": opt.timing_draws,
        "machine_before": before,
        "machine_after": machine(),
        "tofpipe_mesh_subpixel": timing_curve(&tm, "tofpipe, shared mesh, 4 x 4 sub-pixel grid (as compared), seconds per frame of Renderer::render"),
        "tofpipe_analytic_centre": timing_curve(&ta, "tofpipe, analytic geometry, pixel centre (tofpipe bench --multipath 1), seconds per frame of Renderer::render"),
        "mitsuba": timing_curve(&mp, "Mitsuba transient_path max_depth 3 + phasor_hdr_film, independent sampler (random positions in the pixel), median seconds of mi.render per draw"),
        "mitsuba_indirect_only": timing_curve(&mpi, "Mitsuba as above, the indirect light alone (whole minus direct-only render from the same camera rays, plus the 4 x 4 grid's direct light), median seconds of both renders per draw"),
    }))
}

fn parse_perturb(p: &[String]) -> Result<(f64, f64), String> {
    let (mut albedo, mut offset) = (1.0, 0.0);
    for s in p {
        let (k, v) = s.split_once('=').ok_or(format!("--perturb {s}: expected KEY=VALUE"))?;
        let v: f64 = v.parse().map_err(|_| format!("--perturb {s}: not a number"))?;
        match k {
            "albedo" => albedo = v,
            "camera_offset_m" => offset = v,
            _ => return Err(format!("--perturb {k}: known keys are albedo (factor), camera_offset_m (along the view)")),
        }
    }
    Ok((albedo, offset))
}

/// The mesh in a frame with its origin at `origin` (the camera centre),
/// vertices rounded to f32 as the PLY stores them. Mitsuba traces in f32
/// and offsets secondary rays by about 1e-4 (1 + |p|) along the normal, so
/// coordinates near the origin keep both small: with the camera 4 m from
/// the world origin the shadow rays of points seen past an edge at 0.5 mm
/// (the floor under obstacle_box's box) were blocked by the edge.
fn local_f32_mesh(m: &Mesh, origin: glam::DVec3) -> Mesh {
    let mut m = m.clone();
    for v in &mut m.vertices {
        *v = (*v - origin).as_vec3().as_dvec3();
    }
    m
}

/// The same triangles back in the world frame (what tofpipe renders).
fn world_mesh(local: &Mesh, origin: glam::DVec3) -> Mesh {
    let mut m = local.clone();
    for v in &mut m.vertices {
        *v += origin;
    }
    m
}

/// Writes spec.json and the PLYs of `mesh` (in the frame of `origin`, see
/// [`local_f32_mesh`]); returns the spec.
#[allow(clippy::too_many_arguments)]
fn export(
    dir: &Path,
    scene_name: &str,
    mesh: &Mesh,
    origin: glam::DVec3,
    r: &Renderer,
    frame: usize,
    sets: &[Setting],
    spp: &[u32],
    perturb: (f64, f64),
    seed: u64,
    timing: &[u32],
    timing_draws: usize,
) -> Result<Value, String> {
    let cam = &r.camera;
    if (cam.fx - cam.fy).abs() > 1e-9 || cam.distortion != Default::default() {
        return Err("crosscheck supports square pixels without distortion only".into());
    }
    let ppo = [(cam.cx + 0.5 - cam.width as f64 / 2.0) / cam.width as f64, (cam.cy + 0.5 - cam.height as f64 / 2.0) / cam.height as f64];
    if ppo[0].abs() > 1e-12 || ppo[1].abs() > 1e-12 {
        return Err("crosscheck supports a centred principal point ((W - 1) / 2, (H - 1) / 2) only".into());
    }
    let pose = r.pose(frame).map_err(|e| e.to_string())?;
    let rot = pose.rotation;
    let (xm, ym, zm) = (-(rot * glam::DVec3::X), -(rot * glam::DVec3::Y), rot * glam::DVec3::Z);
    let p = pose.position - origin + zm * perturb.1;
    let to_world = json!([[xm.x, ym.x, zm.x, p.x], [xm.y, ym.y, zm.y, p.y], [xm.z, ym.z, zm.z, p.z], [0.0, 0.0, 0.0, 1.0]]);
    let mut albedos: Vec<f64> = mesh.albedo.clone();
    albedos.sort_by(f64::total_cmp);
    albedos.dedup();
    let mut meshes = Vec::new();
    for (k, &a) in albedos.iter().enumerate() {
        let name = format!("mesh_{k}.ply");
        mesh.write_ply_filtered(&dir.join(&name), |i| mesh.albedo[i] == a).map_err(|e| e.to_string())?;
        meshes.push(json!({"file": name, "albedo": a * perturb.0}));
    }
    let i0 = r.profile.emitter.intensity;
    let fov = 2.0 * (cam.width as f64 / (2.0 * cam.fx)).atan().to_degrees();
    let mut renders = vec![
        json!({"name": "depth", "kind": "depth"}),
        json!({"name": "direct", "kind": "direct"}),
        json!({"name": "direct_phasor", "kind": "phasor", "max_depth": 2, "spp": SUBPIXEL_N * SUBPIXEL_N, "sampler": "grid", "passes": 1}),
    ];
    for (s, set) in sets.iter().enumerate() {
        let (passes, per) = passes_for(spp[s]);
        // The same seeds for every setting, and the direct light alone
        // with them too: the indirect light is the difference (see
        // mitsuba_side).
        renders.push(json!({"name": set.key, "kind": "phasor", "max_depth": set.mi_max_depth, "spp": per, "passes": passes, "seed": seed, "with_direct": true}));
    }
    for (j, &t) in timing.iter().enumerate() {
        // Timed: the scene is loaded and the kernels compiled by an untimed
        // call first; each draw's seconds are those of mi.render alone.
        renders.push(json!({"name": format!("timing_{t}"), "kind": "phasor", "max_depth": 3, "spp": t, "passes": timing_draws, "seed": seed + 100 + j as u64, "warm_up": true, "with_direct": true}));
    }
    let spec = json!({
        "scene": scene_name,
        "frame": frame,
        "camera": {"width": cam.width, "height": cam.height, "fov_x_deg": fov, "principal_point_offset": ppo, "to_world": to_world},
        "emitter": {"position": [p.x, p.y, p.z], "intensity": std::f64::consts::PI * i0},
        "meshes": meshes,
        "modulation_hz": r.profile.modulation_hz,
        "renders": renders,
        "perturb": {"albedo_factor": perturb.0, "camera_offset_m": perturb.1},
    });
    write_json_atomic(&dir.join("spec.json"), &spec).map_err(|e| e.to_string())?;
    Ok(spec)
}

fn python_path(opt: &Options) -> Result<PathBuf, String> {
    if let Some(p) = &opt.python {
        return Ok(p.clone());
    }
    let venv = target_dir().join("crosscheck-venv");
    let py = venv.join("bin/python");
    if !py.exists() {
        let setup = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("crosscheck/setup.sh");
        eprintln!("setting up {} ...", venv.display());
        let st = Command::new("bash").arg(&setup).arg(&venv).status().map_err(|e| format!("{}: {e}", setup.display()))?;
        if !st.success() {
            return Err(format!("{} failed ({st})", setup.display()));
        }
    }
    Ok(py)
}

/// Runs the cross-check; `Ok((report, agree))`.
pub fn run(opt: &Options) -> crate::error::Result<(String, bool)> {
    run_steps(opt).map_err(crate::error::EvalError::Crosscheck)
}

fn run_steps(opt: &Options) -> Result<(String, bool), String> {
    let t_all = Instant::now();
    let perturb = parse_perturb(&opt.perturb)?;
    std::fs::create_dir_all(&opt.out).map_err(|e| format!("{}: {e}", opt.out.display()))?;
    let scene = Scene::load(&opt.scene).map_err(|e| e.to_string())?;
    let net = Network::build(&scene).map_err(|e| e.to_string())?;
    let exact = tessellate(&net, opt.segments).map_err(|e| e.to_string())?;
    let mut sets = settings(opt.tof_unlimited_bounces, opt.like_for_like);
    if opt.spp_unlimited == Some(0) {
        sets.retain(|s| s.checked);
    }
    let spp: Vec<u32> = sets.iter().map(|s| if s.checked { opt.spp } else { opt.spp_unlimited.unwrap_or(opt.spp) }).collect();
    let mi_spp: Vec<u32> =
        sets.iter().map(|s| if s.checked { opt.mitsuba_spp.unwrap_or(opt.spp) } else { opt.spp_unlimited.unwrap_or(opt.spp) }).collect();
    if !opt.timing.is_empty() && opt.timing_draws < 2 {
        return Err("--timing needs at least 2 draws".into());
    }
    let r = Renderer::new(&scene, CameraProfile::load("ideal", &[]).map_err(|e| e.to_string())?).map_err(|e| e.to_string())?;
    let (w, h) = (r.camera.width, r.camera.height);
    let origin = r.pose(opt.frame).map_err(|e| e.to_string())?.position;
    let local = local_f32_mesh(&exact, origin);
    let mesh = world_mesh(&local, origin);
    export(&opt.out, &scene.file.name, &local, origin, &r, opt.frame, &sets, &mi_spp, perturb, opt.seed, &opt.timing, opt.timing_draws)?;
    let py = python_path(opt)?;
    let t0 = Instant::now();
    let mi = mitsuba_side(&py, &opt.out, w * h, r.profile.modulation_hz, &sets, &opt.timing)?;
    let t_mi = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let (mesh_side, label, _) =
        tofpipe_side(&scene, || Some(SceneGeometry::from_mesh_sided(&mesh, true)), opt.frame, &sets, &spp, opt.seed)?;
    let (an_side, label_an, cos_an) = tofpipe_side(&scene, || None, opt.frame, &sets[..0], &[], opt.seed)?;
    let t_tof = t0.elapsed().as_secs_f64();
    let fr = Frame {
        width: w,
        height: h,
        cx: r.camera.cx,
        cy: r.camera.cy,
        modulation_hz: r.profile.modulation_hz,
        label,
        label_analytic: label_an,
        cos_analytic: cos_an,
        sagitta_m: mesh.sagitta_m,
        bulge_m: mesh.bulge_m,
    };
    let mut report = compare(&fr, &mesh_side, &an_side, &mi, &sets, opt.check_regions);
    if !opt.timing.is_empty() {
        let t = timing(&scene, &mesh, opt, &mi, r.profile.modulation_hz)?;
        if let Some(o) = report.as_object_mut() {
            o.insert("timing".into(), t);
        }
    }
    // Maps.
    let n = w * h;
    let hit = |s: &Side, i: usize| s.depth[i] > 0.0;
    let both: Vec<bool> = (0..n).map(|i| hit(&mesh_side, i) && hit(&mi, i)).collect();
    let dd: Vec<f64> = (0..n).map(|i| if both[i] { mesh_side.depth[i] - mi.depth[i] } else { 0.0 }).collect();
    write_diff_png(&opt.out.join("depth_diff.png"), w, h, &dd, &both, DEPTH_TOL_MM * 1e-3)?;
    let da: Vec<f64> = (0..n).map(|i| if both[i] && an_side.depth[i] > 0.0 { an_side.depth[i] - mi.depth[i] } else { 0.0 }).collect();
    let ba: Vec<bool> = (0..n).map(|i| both[i] && an_side.depth[i] > 0.0).collect();
    write_diff_png(&opt.out.join("depth_analytic_diff.png"), w, h, &da, &ba, DEPTH_TOL_MM * 1e-3)?;
    let lit: Vec<bool> = (0..n).map(|i| both[i] && mesh_side.direct[i] > 0.0).collect();
    let ar: Vec<f64> = (0..n).map(|i| if lit[i] { mi.direct[i] / mesh_side.direct[i] - 1.0 } else { 0.0 }).collect();
    write_diff_png(&opt.out.join("amplitude_rel_diff.png"), w, h, &ar, &lit, AMPLITUDE_TOL_REL)?;
    for (s, set) in sets.iter().enumerate() {
        let f = r.profile.modulation_hz;
        let e_t = range_error(&mesh_side.multipath[s], &mesh_side.direct_range, f, Use::All);
        let e_m = range_error(&mi.multipath[s], &mi.direct_range, f, Use::All);
        let d: Vec<f64> = (0..n).map(|i| if lit[i] { e_t[i] - e_m[i] } else { 0.0 }).collect();
        write_diff_png(&opt.out.join(format!("multipath_{}_diff.png", set.key)), w, h, &d, &lit, 5e-3)?;
        for (who, e) in [("tofpipe", &e_t), ("mitsuba", &e_m)] {
            write_f32(&opt.out.join(format!("multipath_{}_range_error_{who}.f32", set.key)), e)?;
        }
    }
    if let Some(o) = report.as_object_mut() {
        o.insert("scene".into(), json!(opt.scene.display().to_string()));
        o.insert("frame".into(), json!(opt.frame));
        o.insert("segments".into(), json!(opt.segments));
        o.insert("triangles".into(), json!(mesh.triangles.len()));
        o.insert("perturb".into(), json!({"albedo_factor": perturb.0, "camera_offset_m": perturb.1}));
        o.insert("mitsuba_seconds".into(), json!(t_mi));
        o.insert("tofpipe_seconds".into(), json!(t_tof));
        o.insert(
            "maps".into(),
            json!([
                "depth_diff.png (+-0.5 mm)",
                "depth_analytic_diff.png (+-0.5 mm)",
                "amplitude_rel_diff.png (+-0.5 %)",
                "multipath_<setting>_diff.png (+-5 mm)",
                "multipath_<setting>_range_error_{tofpipe,mitsuba}.f32 (m, raw little-endian f32, row-major)"
            ]),
        );
    }
    write_json_atomic(&opt.out.join("report.json"), &report).map_err(|e| e.to_string())?;
    let agree = report["agree"].as_bool().unwrap_or(false);
    Ok((summary(&report, &opt.out, t_all.elapsed().as_secs_f64()), agree))
}

/// One screen of text from a report.
pub fn summary(r: &Value, out: &Path, seconds: f64) -> String {
    let g = |k: &str| r[k].as_f64().unwrap_or(f64::NAN);
    let mut s = format!(
        "crosscheck {} frame {} ({} triangles, sagitta {:.1} um) in {:.0} s: {}\n",
        r["scene"].as_str().unwrap_or("?"),
        r["frame"],
        r["triangles"],
        g("sagitta_mm") * 1e3,
        seconds,
        if r["agree"].as_bool() == Some(true) { "AGREE" } else { "MISMATCH" }
    );
    s += &format!(
        "  depth, shared mesh:   max |diff| {:.4} mm (tol {DEPTH_TOL_MM}), {} crack pixels (edge leaks, raw max {:.1} mm)\n",
        g("depth_max_abs_mm"),
        r["depth_crack_pixels"],
        g("depth_max_abs_mm_including_cracks")
    );
    s += &format!(
        "  depth, analytic:      normal gap {:.4}..{:.4} mm (-{:.4}..{:.4}), max |diff| along ray {:.3} mm, {} pixels see another surface, {} at opening rims\n",
        g("depth_analytic_normal_gap_min_mm"),
        g("depth_analytic_normal_gap_max_mm"),
        g("bulge_mm"),
        g("sagitta_mm"),
        g("depth_analytic_max_abs_mm"),
        r["depth_analytic_other_surface_pixels"],
        r["depth_analytic_opening_rim_pixels"]
    );
    s += &format!(
        "  amplitude (scale {}): max rel {:.2e} (tol {AMPLITUDE_TOL_REL}), fitted scale {:.6}, {} outlier pixels; analytic p95 rel {:.2e}\n",
        g("amplitude_scale"),
        g("amplitude_max_rel"),
        g("amplitude_scale_fitted_median"),
        r["amplitude_outlier_pixels"],
        g("amplitude_analytic_p95_rel")
    );
    s += "  multipath range error, image mean (mm, jackknife)  tofpipe    mitsuba     |diff| mean  p95   regions\n";
    if let Some(m) = r["multipath"].as_object() {
        for (k, v) in m {
            let f = |x: &str| v[x].as_f64().unwrap_or(f64::NAN);
            s += &format!(
                "    {:10} (tof {} / mi {:2}) {:7.2} +- {:.2}  {:7.2} +- {:.2}   {:6.2} {:6.2}  {}\n",
                k,
                v["tofpipe_bounces"],
                v["mitsuba_max_depth"],
                f("tofpipe_mean_range_error_mm"),
                f("tofpipe_mean_range_error_se_mm"),
                f("mitsuba_mean_range_error_mm"),
                f("mitsuba_mean_range_error_se_mm"),
                f("multipath_mean_abs_diff_mm"),
                f("multipath_p95_abs_diff_mm"),
                if v["all_regions_within"].as_bool() == Some(true) {
                    "all within"
                } else if v["checked"].as_bool() == Some(true) {
                    "OUTSIDE"
                } else {
                    "differ (reported only)"
                }
            );
        }
    }
    if let Some(m) = r["multipath"].as_object() {
        for (k, v) in m {
            if let Some(w) = v["worst_region"].as_str() {
                s += &format!(
                    "    {k:10} worst region {w}{}\n",
                    if v["all_regions_noise_small_enough"].as_bool() == Some(false) {
                        " [some regions too noisy or unconverged to judge]"
                    } else {
                        ""
                    }
                );
            }
        }
    }
    if let Some(t) = r["timing"].as_object() {
        s += &format!(
            "  time to {} mm per-pixel noise (median pixel), one bounce, {} draws per point, {} threads, {}:\n",
            t["target_mm"],
            t["draws"],
            t["machine_after"]["threads"],
            t["machine_after"]["cpu"].as_str().unwrap_or("?")
        );
        for key in ["tofpipe_mesh_subpixel", "tofpipe_analytic_centre", "mitsuba", "mitsuba_indirect_only"] {
            let c = &t[key];
            let pts: Vec<String> = c["points"]
                .as_array()
                .map(|a| {
                    a.iter()
                        .map(|p| {
                            format!(
                                "S={} {:.2} mm {:.2} s",
                                p["spp"],
                                p["pixel_noise_median_mm"].as_f64().unwrap_or(f64::NAN),
                                p["seconds_per_frame"].as_f64().unwrap_or(f64::NAN)
                            )
                        })
                        .collect()
                })
                .unwrap_or_default();
            let interp =
                match (c["spp_to_target_median_pixel_interpolated"].as_f64(), c["seconds_to_target_median_pixel_interpolated"].as_f64()) {
                    (Some(s), Some(t)) => format!("; interpolated S = {s:.0}, {t:.2} s"),
                    _ => String::new(),
                };
            s += &format!(
                "    {key:24} 1/sqrt(S) law: S = {:6.0}, {:7.2} s per frame{interp} (exponent {:.2}; {})\n",
                c["spp_to_target_median_pixel"].as_f64().unwrap_or(f64::NAN),
                c["seconds_to_target_median_pixel"].as_f64().unwrap_or(f64::NAN),
                c["noise_exponent"].as_f64().unwrap_or(f64::NAN),
                pts.join(", ")
            );
        }
    }
    if let Some(f) = r["failures"].as_array() {
        for x in f.iter().take(6) {
            s += &format!("  FAIL {}\n", x.as_str().unwrap_or(""));
        }
    }
    s += &format!("  report: {}/report.json, maps: *_diff.png", out.display());
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small synthetic frame: a wall at 1..2 m, amplitude 0.5 cos / d^2,
    /// multipath phasors with a known range error, identical on both sides.
    fn side(w: usize, h: usize, f: f64, depth_add: f64, albedo: f64, mp_shift: f64) -> Side {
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

    fn frame(w: usize, h: usize) -> Frame {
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
        }
    }

    #[test]
    fn identical_renders_agree_and_deliberate_errors_are_caught() {
        let (w, h, f) = (40, 30, 20e6);
        let fr = frame(w, h);
        let sets = &settings(8, false)[..2];
        let good = side(w, h, f, 0.0, 0.5, 0.0);
        let r = compare(&fr, &good, &good, &good, sets, true);
        assert_eq!(r["agree"], true, "{r:#}");
        assert!(r["depth_max_abs_mm"].as_f64().unwrap() < 1e-9);
        assert!((r["multipath"]["bounces_1"]["mitsuba_mean_range_error_mm"].as_f64().unwrap() - 50.0).abs() < 1e-3, "{r:#}");
        // A wrong albedo on one side.
        let r = compare(&fr, &good, &good, &side(w, h, f, 0.0, 0.55, 0.0), sets, true);
        assert_eq!(r["agree"], false);
        assert!(r["amplitude_max_rel"].as_f64().unwrap() > 0.09);
        // A camera 1 cm off: every depth 1 cm longer.
        let r = compare(&fr, &good, &good, &side(w, h, f, 0.01, 0.5, 0.0), sets, true);
        assert_eq!(r["agree"], false);
        assert!((r["depth_max_abs_mm_including_cracks"].as_f64().unwrap() - 10.0).abs() < 1e-6);
        // A multipath error 10 % larger (5 mm of 50): outside max(1 mm, 5 %).
        let r = compare(&fr, &good, &good, &side(w, h, f, 0.0, 0.5, 0.005), sets, true);
        assert_eq!(r["agree"], false, "{r:#}");
        assert!(r["failures"].as_array().unwrap().iter().any(|x| x.as_str().unwrap().starts_with("bounces_1 image")));
    }

    /// The range error is the phase of a noisy phasor: averaged over
    /// pixels, noise along a direction where the phase curves biases it
    /// (here by about -7 mm with 8 passes). The jackknife over the passes
    /// removes the O(1/N) part; its standard error matches the spread.
    #[test]
    fn jackknife_removes_the_bias_of_the_phase_of_a_noisy_phasor() {
        let (n, k, f) = (20_000, 8, 20e6);
        // splitmix64: uniforms in [0, 1).
        let mut state = 7u64;
        let mut uniform = || {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            (z ^ (z >> 31)) as f64 / 2f64.powi(64)
        };
        // True phasor 1 at phase 0 (range 0), noise t (1 + i) / sqrt 2 per
        // pass, t uniform with standard deviation a: the phase of the mean
        // is t/sqrt2 - t^2/2 + ..., so its mean is biased by -a^2 / (2 k).
        let a: f64 = 0.3;
        let mut p = Passes { spp_per_pass: 1, ..Default::default() };
        for _ in 0..k {
            let t: Vec<f64> = (0..n).map(|_| a * 3f64.sqrt() * (2.0 * uniform() - 1.0)).collect();
            p.re.push(t.iter().map(|t| 1.0 + t / 2f64.sqrt()).collect());
            // Phase convention: C = a exp(-i phi); a positive phase is a
            // negative imaginary part.
            p.im.push(t.iter().map(|t| -t / 2f64.sqrt()).collect());
        }
        let e = ErrorImages::new(&p, &vec![0.0; n], f);
        let px: Vec<usize> = (0..n).collect();
        let st = region_stat(&e, &px);
        let to_m = C / (4.0 * std::f64::consts::PI * f);
        let expected_bias = -a * a / (2.0 * k as f64) * to_m;
        eprintln!(
            "plain {:.2} mm, corrected {:.2} +- {:.2} mm, expected bias {:.2} mm",
            st.plain * 1e3,
            st.mean * 1e3,
            st.se * 1e3,
            expected_bias * 1e3
        );
        assert!((st.plain - expected_bias).abs() < 0.2 * expected_bias.abs(), "plain {} vs {expected_bias}", st.plain);
        // Residual after the correction: O(1/k^2) plus the noise of the
        // mean (se, ~0.6 mm here).
        assert!(st.mean.abs() < 0.15 * expected_bias.abs() + 3.0 * st.se, "corrected {} (se {})", st.mean, st.se);
        assert!((st.bias - st.plain + st.mean).abs() < 1e-15);
        // The standard error of the region mean: per-pixel phase noise
        // a / sqrt(2 k) over sqrt(n) pixels.
        let se = a / (2.0 * k as f64).sqrt() / (n as f64).sqrt() * to_m;
        assert!((st.se / se - 1.0).abs() < 0.6, "se {} vs {se}", st.se);
    }

    /// A step from 1 m to 3 m is flagged on both sides (8-neighbourhood),
    /// a smooth ramp of 7 % per pixel (the steepest pipe wall of the
    /// scenes) and a single escaping ray's absence are not confused.
    #[test]
    fn depth_edges_flag_steps_not_ramps() {
        let (w, h) = (12, 10);
        let fr = frame(w, h);
        // Ramp: 7 % per column, no edge.
        let ramp: Vec<f64> = (0..w * h).map(|i| 1.07f64.powi((i % w) as i32)).collect();
        assert!(depth_edges(&fr, &ramp).iter().all(|&e| !e));
        // Step between rows 4 and 5: rows 4 and 5 flagged, nothing else.
        let step: Vec<f64> = (0..w * h).map(|i| if i / w < 5 { 3.0 } else { 1.0 }).collect();
        let e = depth_edges(&fr, &step);
        for (i, &flag) in e.iter().enumerate() {
            assert_eq!(flag, i / w == 4 || i / w == 5, "pixel {i}");
        }
        // A pixel whose ray escapes (depth 0) and its 8 neighbours.
        let mut hole = vec![2.0; w * h];
        hole[3 * w + 3] = 0.0;
        assert_eq!(depth_edges(&fr, &hole).iter().filter(|&&e| e).count(), 9);
    }

    #[test]
    fn passes_split_into_subpixel_multiples() {
        assert_eq!(passes_for(16), (4, 16));
        assert_eq!(passes_for(64), (4, 16));
        assert_eq!(passes_for(128), (8, 16));
        assert_eq!(passes_for(2048), (8, 256));
        assert_eq!(passes_for(4096), (8, 512));
        assert_eq!(passes_for(16384), (32, 512));
    }
}
