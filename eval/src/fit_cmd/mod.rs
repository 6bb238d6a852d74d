//! `tofpipe fit`: the grasping paper's primitive recognition (section III)
//! on one frame: calibration (stage 2 lookup table, stage 3 known plane),
//! the jump-edge filter, then the automatic mode
//! ([`tofpipe_core::primitives::auto`]) or the manual mode (a kind and a
//! seed pixel), written as `primitives.json` (format
//! `tofpipe-primitives`, [`output`]), `segments.png` and an overlay
//! `overlay.png` ([`overlay`]). Where the frame has truth (a dataset of a
//! scene with objects), each primitive is matched to the nearest object
//! of its kind and its errors are reported ([`truth`]).

pub mod input;
pub mod output;
pub mod overlay;
pub mod truth;

use crate::error::{EvalError, Result};
use glam::DVec3;
use std::path::{Path, PathBuf};
use tofpipe_core::filters::{JumpEdgeFilter, median_of_least_span};
use tofpipe_core::plane::{PlaneFitSettings, fit_plane_robust};
use tofpipe_core::primitives::auto::{self, AutoSettings, Found, Shape};
use tofpipe_core::primitives::{
    Cylinder, FitSettings, Sphere, fit_cone, fit_cylinder, fit_cylinder_fixed_radius, fit_sphere, fit_sphere_fixed_radius,
};

pub use input::KnownPlane;

/// The primitive kinds of the manual mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ManualKind {
    Plane,
    Sphere,
    Cylinder,
    Cone,
}

/// Which mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    /// Hypotheses from principal curvatures; the cloud segmented into all
    /// its primitives.
    Auto,
    /// One primitive of a given kind from a seed pixel.
    Manual,
}

/// What `tofpipe fit` is asked to do.
#[derive(Debug, Clone, clap::Args)]
pub struct FitArgs {
    /// A dataset folder, a MESA export folder, or a measured recording's
    /// sidecar (.toml, docs/measured-format.md).
    #[arg(long)]
    pub data: PathBuf,
    /// The frame to fit (0-based).
    #[arg(long, default_value_t = 0)]
    pub frame: usize,
    #[arg(long, value_enum, default_value_t = Mode::Auto)]
    pub mode: Mode,
    /// Manual mode: the primitive's kind.
    #[arg(long, value_enum)]
    pub kind: Option<ManualKind>,
    /// Manual mode: a pixel on the primitive, COL,ROW.
    #[arg(long)]
    pub seed_pixel: Option<String>,
    /// Manual mode, instead of --seed-pixel: an initial guess of the
    /// primitive's position in the camera frame, X,Y,Z (m; a sphere's
    /// centre, a point on a cylinder's axis). The pixel whose point lies
    /// nearest it seeds the blob.
    #[arg(long)]
    pub position: Option<String>,
    /// Manual mode: hold the shape fixed, as the grasping paper's manual
    /// mode does (a sphere's or cylinder's radius stays --radius-m; only
    /// the pose is fitted).
    #[arg(long)]
    pub fix_shape: bool,
    /// Manual mode: the starting radius (m; sphere, cylinder). Default 0.05.
    #[arg(long)]
    pub radius_m: Option<f64>,
    /// Manual mode: the cylinder's starting axis in the camera frame,
    /// X,Y,Z. Default: the normal of the frame's dominant plane (objects
    /// standing on a table), else the camera's up (-y).
    #[arg(long)]
    pub axis: Option<String>,
    /// Noise level of the points (m): every inlier band is a multiple of it.
    #[arg(long, default_value_t = 0.004)]
    pub sigma_m: f64,
    /// Fit every n-th pixel in each direction (auto mode; 1 = all).
    #[arg(long)]
    pub decimation: Option<usize>,
    /// Passes of the grasping paper's median-of-least-span filter over the
    /// range first (0 = none). Each pass halves the variance of white
    /// noise on a smooth surface about as a 3 x 3 median does, and keeps
    /// jump edges sharp; for frames whose per-pixel noise is above the
    /// pixel pitch (the MLX75027 table top: 3-5 mm at 1-2 mm pitch).
    #[arg(long, default_value_t = 0)]
    pub smooth: usize,
    /// A neighbour marks a jump edge only where the two ranges also differ
    /// by more than this (m; 0 = the paper's filter). Close to the camera
    /// the filter's band falls below the noise and flags smooth surfaces;
    /// a few noise sigmas keep only the steps noise cannot make.
    #[arg(long, default_value_t = 0.0)]
    pub edge_floor_m: f64,
    /// Calibration files applied first, comma-separated: a stage-1 lens
    /// (`tofpipe calibrate --stage 1`) and/or a stage-2 range map
    /// (`--stage 2`).
    #[arg(long)]
    pub calibration: Option<String>,
    /// Stage 3: correct the frame onto this known plane first: the id of a
    /// plane object of the dataset's truth (e.g. table), or NX,NY,NZ,D in
    /// the camera frame (n . p + d = 0).
    #[arg(long)]
    pub known_plane: Option<String>,
    /// Camera profile for the pixel rays of a recording without a lens
    /// (e.g. mlx75027 for the MLX75027 sidecars).
    #[arg(long)]
    pub camera: Option<String>,
    /// The folder of a sidecar's arrays, when not beside it.
    #[arg(long)]
    pub data_dir: Option<PathBuf>,
    /// Output folder: primitives.json, segments.png, overlay.png.
    #[arg(long)]
    pub out: PathBuf,
}

impl FitArgs {
    /// The command line's defaults: the automatic mode on frame 0 of
    /// `data`, written to `out`.
    pub fn new(data: PathBuf, out: PathBuf) -> FitArgs {
        FitArgs {
            data,
            frame: 0,
            mode: Mode::Auto,
            kind: None,
            seed_pixel: None,
            position: None,
            fix_shape: false,
            radius_m: None,
            axis: None,
            sigma_m: 0.004,
            decimation: None,
            smooth: 0,
            edge_floor_m: 0.0,
            calibration: None,
            known_plane: None,
            camera: None,
            data_dir: None,
            out,
        }
    }
}

/// The result of a fit, before it is written.
pub struct FitOutcome {
    pub frame: input::FitFrame,
    pub found: Vec<Found>,
    pub known_plane: Option<tofpipe_core::known_plane::KnownPlaneCorrection>,
    pub mode: Mode,
    /// Pixels the jump-edge filter removed.
    pub jump_edges: usize,
}

/// Parses `A,B` or `A,B,C` numbers.
fn numbers(what: &str, s: &str, n: usize) -> Result<Vec<f64>> {
    let v: std::result::Result<Vec<f64>, _> = s.split(',').map(|p| p.trim().parse::<f64>()).collect();
    match v {
        Ok(v) if v.len() == n && v.iter().all(|x| x.is_finite()) => Ok(v),
        _ => Err(EvalError::input(format!("{what} {s}"), format!("expected {n} comma-separated numbers"))),
    }
}

/// `range` after `passes` of the grasping paper's median-of-least-span
/// filter (its first filter, section II.C).
pub fn smoothed(range: &[f32], w: usize, h: usize, passes: usize) -> Vec<f32> {
    let mut cur = range.to_vec();
    let (mut next, mut span, mut median) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..passes {
        median_of_least_span(&cur, w, h, &mut next, &mut span, &mut median);
        std::mem::swap(&mut cur, &mut next);
    }
    cur
}

/// The camera-frame points of a range image, NaN where there is no
/// measurement or the jump-edge filter flags a mixed pixel.
pub fn points_of(camera: &tofpipe_core::camera::CameraModel, range: &[f32]) -> (Vec<DVec3>, usize) {
    points_above_noise(camera, range, 0.0)
}

/// As [`points_of`], with the jump-edge filter's noise floor `edge_floor_m`
/// ([`JumpEdgeFilter::apply_above_noise`]).
pub fn points_above_noise(camera: &tofpipe_core::camera::CameraModel, range: &[f32], edge_floor_m: f64) -> (Vec<DVec3>, usize) {
    let rays = camera.pixel_rays();
    // The grasping paper's jump-edge filter (section II.C) with the
    // navigation's default half-angle: mixed pixels between an object and
    // the table behind it belong to neither.
    let phi = tofpipe_core::NavConfig::default().filters.jump_edge_angle_deg.to_radians();
    let filter = JumpEdgeFilter::new(&rays, camera.width, camera.height, phi);
    let mut edges = Vec::new();
    filter.apply_above_noise(range, edge_floor_m as f32, &mut edges);
    let mut removed = 0;
    let pts = rays
        .iter()
        .zip(range)
        .zip(&edges)
        .map(|((u, &r), &edge)| {
            if edge {
                removed += 1;
            }
            if r > 0.0 && r.is_finite() && !edge { *u * r as f64 } else { DVec3::NAN }
        })
        .collect();
    (pts, removed)
}

/// Runs the fit (no file written).
pub fn fit(a: &FitArgs) -> Result<FitOutcome> {
    let profile_camera = match &a.camera {
        Some(name) => Some(tofpipe_sim::profile::CameraProfile::load(name, &[])?.camera()),
        None => None,
    };
    let mut frame = input::read(&a.data, a.frame, a.data_dir.as_deref(), profile_camera.as_ref())?;
    if let Some(cal) = &a.calibration {
        for c in cal.split(',').filter(|c| !c.is_empty()) {
            input::apply_calibration(&mut frame, Path::new(c))?;
        }
    }
    let known_plane = match &a.known_plane {
        Some(k) => Some(input::apply_known_plane(&mut frame, &KnownPlane::parse(k)?)?),
        None => None,
    };
    if !(a.sigma_m > 0.0 && a.sigma_m.is_finite()) {
        return Err(EvalError::input(format!("--sigma-m {}", a.sigma_m), "must be a positive noise level in metres"));
    }
    if !(a.edge_floor_m >= 0.0 && a.edge_floor_m.is_finite()) {
        return Err(EvalError::input(format!("--edge-floor-m {}", a.edge_floor_m), "must be a range step of 0 m or more"));
    }
    let (w, h) = (frame.camera.width, frame.camera.height);
    frame.range = smoothed(&frame.range, w, h, a.smooth);
    let (points, jump_edges) = points_above_noise(&frame.camera, &frame.range, a.edge_floor_m);
    let found = match a.mode {
        Mode::Auto => {
            let mut s = AutoSettings { sigma_m: a.sigma_m, ..AutoSettings::default() };
            if let Some(d) = a.decimation {
                s.decimation = d;
            }
            auto::find_primitives(&points, w, h, &s)
                .map_err(|e| EvalError::input(format!("fit {}", frame.path.display()), e.to_string()))?
        }
        Mode::Manual => vec![manual(&ManualRequest::from_args(a)?, &points, w, h)?],
    };
    Ok(FitOutcome { frame, found, known_plane, mode: a.mode, jump_edges })
}

/// What the manual mode is given.
#[derive(Debug, Clone, PartialEq)]
pub struct ManualRequest {
    pub kind: ManualKind,
    /// A pixel on the primitive (column, row); ignored where `position`
    /// is given.
    pub seed: (usize, usize),
    /// An initial guess of the position (camera frame, m).
    pub position: Option<DVec3>,
    /// Hold the radius at `radius_m` (sphere, cylinder).
    pub fix_shape: bool,
    /// The starting radius (m).
    pub radius_m: f64,
    /// The cylinder's starting axis (camera frame); `None`: the dominant
    /// plane's normal, else the camera's up.
    pub axis: Option<DVec3>,
    pub sigma_m: f64,
}

impl ManualRequest {
    fn from_args(a: &FitArgs) -> Result<ManualRequest> {
        let kind = a.kind.ok_or_else(|| EvalError::input("--mode manual", "needs --kind plane|sphere|cylinder|cone"))?;
        let position = a.position.as_deref().map(|s| numbers("--position", s, 3).map(|v| DVec3::from_slice(&v))).transpose()?;
        let seed = match (a.seed_pixel.as_deref(), position) {
            (Some(_), Some(_)) => return Err(EvalError::input("--seed-pixel and --position", "give one of them, not both")),
            (None, Some(_)) => (0, 0),
            (None, None) => return Err(EvalError::input("--mode manual", "needs --seed-pixel COL,ROW or --position X,Y,Z")),
            (Some(seed), None) => {
                let v = numbers("--seed-pixel", seed, 2)?;
                if v[0] < 0.0 || v[1] < 0.0 {
                    return Err(EvalError::input(format!("--seed-pixel {seed}"), "must not be negative"));
                }
                (v[0] as usize, v[1] as usize)
            }
        };
        if a.fix_shape && !matches!(kind, ManualKind::Sphere | ManualKind::Cylinder) {
            return Err(EvalError::input(
                format!("--fix-shape with --kind {kind:?}"),
                "holds a sphere's or a cylinder's radius; a plane has no shape parameter and a cone's is fitted",
            ));
        }
        let axis = a.axis.as_deref().map(|s| numbers("--axis", s, 3).map(|v| DVec3::from_slice(&v))).transpose()?;
        Ok(ManualRequest { kind, seed, position, fix_shape: a.fix_shape, radius_m: a.radius_m.unwrap_or(0.05), axis, sigma_m: a.sigma_m })
    }
}

/// Neighbouring pixels of one surface lie closer than this in space (m):
/// at 1 m a pixel spans 5 mm, a surface seen at 70 degrees 15 mm.
pub const JOIN_M: f64 = 0.02;

/// A plane in a cylinder's blob whose normal is within 15 degrees of the
/// start axis is its cap (assumed: objects stand within a few degrees of
/// upright, and the camera model tilts them by up to about 10).
const CAP_COS: f64 = 0.966;

/// The manual mode: the dominant plane (the table) set aside, the seed
/// pixel's blob (pixels joined to it through neighbours closer than
/// [`JOIN_M`], within three radii of it) fitted as the given kind from a
/// start at the seed (the paper's "seed pixel or initial pose").
pub fn manual(r: &ManualRequest, points: &[DVec3], w: usize, h: usize) -> Result<Found> {
    let (kind, radius) = (r.kind, r.radius_m);
    if points.len() != w * h {
        return Err(EvalError::input("--mode manual", format!("{} points for a {w} x {h} frame", points.len())));
    }
    // An initial position seeds the blob at the pixel whose point lies
    // nearest it.
    let (col, row) = match r.position {
        Some(p) if !p.is_finite() => return Err(EvalError::input(format!("--position {p}"), "must be three finite numbers")),
        Some(p) => {
            let nearest = (0..points.len())
                .filter(|&i| points[i].is_finite())
                .min_by(|&a, &b| (points[a] - p).length_squared().total_cmp(&(points[b] - p).length_squared()))
                .ok_or_else(|| EvalError::input("--position", "the frame has no valid pixel"))?;
            (nearest % w, nearest / w)
        }
        None => r.seed,
    };
    if col >= w || row >= h {
        return Err(EvalError::input(format!("--seed-pixel {col},{row}"), format!("outside the {w} x {h} frame")));
    }
    let seed_point = points[row * w + col];
    if !seed_point.is_finite() {
        return Err(EvalError::input(
            format!("--seed-pixel {col},{row}"),
            "that pixel has no valid range (or is a jump edge); choose another",
        ));
    }
    if !(radius > 0.0 && radius.is_finite()) {
        return Err(EvalError::input(format!("--radius-m {radius}"), "must be positive"));
    }
    let sigma = r.sigma_m;
    let settings = FitSettings { sigma_m: sigma, ..FitSettings::default() };
    let fail = |e: tofpipe_core::primitives::PrimitiveError| EvalError::input(format!("--mode manual --kind {kind:?}"), e.to_string());
    // The dominant plane: its normal is the default axis, its inliers are
    // not the object's (unless the plane is what is asked for).
    let dominant = fit_plane_robust(points, &PlaneFitSettings { inlier_threshold_m: 3.0 * sigma, ..PlaneFitSettings::default() }).ok();
    let reach = (3.0 * radius).max(0.05);
    let on_plane =
        |i: usize| dominant.as_ref().is_some_and(|d| kind != ManualKind::Plane && d.plane.signed_distance(points[i]).abs() < 3.0 * sigma);
    // The seed's blob: pixels joined to it through neighbours less than
    // JOIN_M apart in space, off the dominant plane, within reach.
    let ok = |i: usize| points[i].is_finite() && (points[i] - seed_point).length() <= reach && !on_plane(i);
    let mut seen = vec![false; points.len()];
    let mut idx = Vec::new();
    let mut stack = vec![row * w + col];
    seen[row * w + col] = true;
    while let Some(i) = stack.pop() {
        idx.push(i);
        let (c, r) = ((i % w) as i64, (i / w) as i64);
        for (dc, dr) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
            let (nc, nr) = (c + dc, r + dr);
            if nc < 0 || nr < 0 || nc >= w as i64 || nr >= h as i64 {
                continue;
            }
            let j = nr as usize * w + nc as usize;
            if !seen[j] && ok(j) && (points[j] - points[i]).length() < JOIN_M {
                seen[j] = true;
                stack.push(j);
            }
        }
    }
    idx.sort_unstable();
    let axis = r.axis.unwrap_or_else(|| dominant.as_ref().map_or(DVec3::NEG_Y, |d| d.plane.normal));
    // A cylinder's or cone's flat top in the blob: the pixels of its upper
    // part (the top quarter of its extent along the axis) that lie on a
    // plane across the axis are the cap's, not the side's.
    if matches!(kind, ManualKind::Cylinder | ManualKind::Cone) && !idx.is_empty() {
        let up = axis.normalize_or_zero();
        let hs: Vec<f64> = idx.iter().map(|&i| points[i].dot(up)).collect();
        let (lo, hi) = hs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| (l.min(*v), h.max(*v)));
        let top: Vec<usize> = idx.iter().zip(&hs).filter(|(_, h)| **h >= hi - 0.25 * (hi - lo)).map(|(i, _)| *i).collect();
        let pts: Vec<DVec3> = top.iter().map(|&i| points[i]).collect();
        let s = PlaneFitSettings { inlier_threshold_m: 2.0 * sigma, min_inliers: 20, ..PlaneFitSettings::default() };
        if let Ok(cap) = fit_plane_robust(&pts, &s)
            && cap.plane.normal.dot(up).abs() > CAP_COS
        {
            // Every blob pixel on the cap's plane (its rim included).
            idx.retain(|&i| cap.plane.signed_distance(points[i]).abs() > 2.0 * sigma);
        }
    }
    let region: Vec<DVec3> = idx.iter().map(|&i| points[i]).collect();
    let (shape, inliers, rms_m) = match kind {
        ManualKind::Plane => {
            let f = fit_plane_robust(&region, &PlaneFitSettings { inlier_threshold_m: 3.0 * sigma, ..PlaneFitSettings::default() })
                .map_err(|e| EvalError::input("--mode manual --kind plane", e.to_string()))?;
            (Shape::Plane(f.plane), f.inliers, f.rms_m)
        }
        ManualKind::Sphere => {
            let start = match r.position {
                Some(p) => Some(Sphere { centre: p, radius }),
                None => Sphere::from_seed(seed_point, radius),
            };
            let f = match (r.fix_shape, start) {
                (true, Some(st)) => fit_sphere_fixed_radius(&region, st, &settings),
                _ => fit_sphere(&region, start, &settings),
            }
            .map_err(fail)?;
            (as_shape(f.primitive), f.inliers, f.rms_m)
        }
        ManualKind::Cylinder => {
            let start = match r.position {
                Some(p) => axis.try_normalize().map(|a| Cylinder { point: p, axis: a, radius, extent: [0.0, 0.0] }),
                None => Cylinder::from_seed(seed_point, axis, radius),
            };
            let f = match (r.fix_shape, start) {
                (true, Some(st)) => fit_cylinder_fixed_radius(&region, st, &settings),
                _ => fit_cylinder(&region, start, &settings),
            }
            .map_err(fail)?;
            (as_shape(f.primitive), f.inliers, f.rms_m)
        }
        ManualKind::Cone => {
            let f = fit_cone(&region, None, &settings).map_err(fail)?;
            (as_shape(f.primitive), f.inliers, f.rms_m)
        }
    };
    let mut pixels: Vec<usize> = inliers.iter().map(|&k| idx[k]).collect();
    pixels.sort_unstable();
    Ok(Found { shape, parts: Vec::new(), pixels, rms_m })
}

fn as_shape(p: tofpipe_core::primitives::Primitive) -> Shape {
    use tofpipe_core::primitives::Primitive as P;
    match p {
        P::Plane(x) => Shape::Plane(x),
        P::Sphere(x) => Shape::Sphere(x),
        P::Cylinder(x) => Shape::Cylinder(x),
        P::Cone(x) => Shape::Cone(x),
    }
}

/// `tofpipe fit`: fits, writes the folder, returns a summary.
pub fn run(a: &FitArgs) -> Result<String> {
    crate::diagnose::output::check_out_dir_marked(&a.out, output::FILE, Some(output::FORMAT))?;
    let outcome = fit(a)?;
    let doc = output::document(a, &outcome);
    output::write(&a.out, &doc, &outcome)?;
    Ok(output::summary(&doc, &a.out))
}

/// The folder's files.
pub fn files(out: &Path) -> [PathBuf; 3] {
    [out.join(output::FILE), out.join("segments.png"), out.join("overlay.png")]
}
