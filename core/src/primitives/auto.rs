//! The automatic mode of the primitive recognition (the grasping paper,
//! section III): an organised point cloud is segmented into all its
//! identifiable planes, spheres, cylinders, cones and boxes.
//!
//! Algorithm ([`find_primitives`]):
//!
//! 1. The cloud (row-major `width x height`, camera frame; non-finite
//!    points are invalid pixels) is optionally decimated to every
//!    `decimation`-th pixel in both directions (the working grid).
//! 2. Rounds. Each round draws `seeds_per_round` seed pixels at random
//!    (seeded PCG generator) among the valid pixels not yet taken. Around a
//!    seed the pixels of a `(2 window_px + 1)^2` neighbourhood (closer than
//!    `2 window_px` pixel pitches in space, so that jump edges cut it) get
//!    a local principal-component frame and a quadric height fit
//!    `w = a u^2 + b u v + c v^2 + d u + e v + f`; its Hessian gives the
//!    principal curvatures `k1 >= k2` (positive for a surface bulging
//!    towards the camera) and their directions (the analysis of principal
//!    curvatures of the paper's reference 14, here by a local quadric). A
//!    seed whose quadric leaves an RMS residual above `seed_rms_sigmas *
//!    sigma` straddles an edge and is dropped.
//! 3. Hypotheses. A curvature is "zero" below `max(flat_sigmas * s_k,
//!    1 / max_radius_m)`, `s_k` its standard deviation from the quadric
//!    fit's normal equations and the noise the quadric leaves (floored at
//!    `sigma_m / 10`: a frame less noisy than `sigma_m` shows curvature in
//!    the small window). Both zero: a
//!    plane (normal of the local frame). Otherwise a sphere of radius
//!    `2 / (k1 + k2)` (equal curvatures) and a cylinder of radius `1 / k1`
//!    along the direction of `k2` (one zero), and a cone started from the
//!    fitted cylinder (curvature varying along the axis: the cone fit moves
//!    its half-angle away from 0 only where the data ask for it); where
//!    the smaller curvature is zero also a plane. Each hypothesis is
//!    fitted by the existing fits ([`super::fit_sphere`],
//!    [`super::fit_cylinder`], [`super::fit_cone`] with the hypothesis as
//!    the initial pose, on the free pixels within `reach_m` of the seed
//!    and within twice the start's radius of its centre or axis; cones
//!    from four starts, nearly the cylinder and 0.3 rad, opening either
//!    way, a further start winning only by the RMS rule of step 4;
//!    planes by least squares over all free pixels), segmented at `k *
//!    sigma` and cut to the 4-connected image region of its inliers that
//!    holds the seed (else the largest), so that two separate objects of
//!    the same radius are not merged.
//!    A pixel joins a model only if its own normal (principal-component
//!    plane of its `(2 normal_window_px + 1)^2` window) lies within
//!    `normal_tol_deg` of the model's surface normal there, so that no
//!    model runs over an edge (a cone over a cap's rim, a sphere over a
//!    box's corner). A model is refused when the RMS distance of its
//!    region exceeds `max_rms_sigmas * sigma`, and a curved one when its
//!    region's width across the axis bends by a sagitta below the band (a
//!    plane fits it as well) or its surface faces away from the camera.
//! 4. Selection rule: the hypothesis with most pixels in that region
//!    wins, where a curved model must beat a plane of the same seed by the
//!    factor `1 + curved_margin` and a cone the cylinder by `1 +
//!    cone_margin` (and open at least `min_cone_half_angle_deg`): the
//!    simpler model is kept unless the richer one explains clearly more.
//!    Between two curved models of one surface (half their pixels shared) within
//!    `cone_margin` of each other's pixel count, the one leaving
//!    `rms_ratio` times less RMS wins (a `sigma_m` above the real noise
//!    lets a wrong surface gather a few pixels more in its wide band).
//!    A cone refitted below `min_cone_half_angle_deg` becomes a cylinder.
//!    Curved models with a radius outside `[min_radius_m, max_radius_m]`
//!    are refused. The round's winner (most pixels) is refitted on its
//!    region, its region is taken, and the rounds go on until
//!    `max_failed_rounds` rounds in a row find no model with
//!    `min_inliers` pixels. A cap found on a cylinder (step 5) has the
//!    side refitted without the pixels in the cap plane's band.
//! 5. Composites ("separate geometric primitives may be combined to form
//!    composite model features"): a plane is a part when the spread
//!    (bounding-box diagonal) of its points is below `large_plane_m`;
//!    larger planes (table, wall) stay planes. A part plane within
//!    `part_angle_deg` of perpendicular to a cylinder's (or cone's) axis,
//!    with its centroid within half the radius of the axis and its plane
//!    within `edge_gap_m` of an end of the side's extent, becomes that
//!    end's cap: the extent ends at the cap plane. Two or three part planes,
//!    pairwise within `part_angle_deg` of perpendicular and meeting at edges
//!    (pixels within 2 grid steps and `edge_gap_m` in space), form a box:
//!    axes the nearest rotation to the face normals, sizes and centre from
//!    the faces' points along them. An end of a cylinder, cone or box
//!    within `edge_gap_m` of a large plane perpendicular to its axis (the
//!    table it stands on; the band of that plane took its lowest pixels) is
//!    moved onto that plane.
//! 6. With decimation, each found model's pixels are given at full
//!    resolution: the pixels of its grid cells within `k * sigma` of it.
//!
//! The same points, settings and seed give the same result. Degenerate
//! input (no valid pixel, pure noise) gives an empty list; a wrong size or
//! an invalid setting an [`AutoError`]; never a panic.

use super::{Cone, Cylinder, FitSettings, Primitive, PrimitiveError, Sphere};
use super::{fit_cone, fit_cylinder, fit_sphere, moments};
use crate::plane::Plane;
use glam::DVec3;
use nalgebra::{Matrix3, SMatrix, SVector};
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

/// Why the automatic mode refused its input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum AutoError {
    #[error("the cloud has {got} points, expected width x height = {expected}")]
    SizeMismatch { expected: usize, got: usize },
    #[error("invalid setting: {0}")]
    InvalidSetting(String),
    #[error(transparent)]
    Fit(#[from] PrimitiveError),
}

/// Settings of [`find_primitives`]. Lengths in metres; `sigma_m` ties
/// every band and the curvature test to the noise level.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AutoSettings {
    /// Noise level `sigma` orthogonal to the surface. Default 0.004 m: the
    /// SR4000's 4 mm repeatability, as [`FitSettings::sigma_m`].
    pub sigma_m: f64,
    /// Inliers lie within `k * sigma`. Default 3, as [`FitSettings::k`].
    pub k: f64,
    /// Seed of the PCG generator drawing the seed pixels. Default 0.
    pub seed: u64,
    /// Work on every `decimation`-th pixel in rows and columns. Default 1
    /// (176 x 144 frames); 2 or 3 keep 640 x 480 frames fast (assumed).
    pub decimation: usize,
    /// Half-width of the curvature neighbourhood in grid pixels. Default 3
    /// (7 x 7 pixels, 2-3 cm at 1 m with 176 x 144 pixels; assumed).
    pub window_px: usize,
    /// Seeds drawn per round. Default 8 (assumed).
    pub seeds_per_round: usize,
    /// Rounds in a row without a model that end the search. Default 4
    /// (assumed).
    pub max_failed_rounds: usize,
    /// Most models found. Default 64 (assumed).
    pub max_primitives: usize,
    /// Fewest grid pixels of a model. Default 20 (assumed; a cap of 2 cm
    /// radius seen at 1.1 m has about 30).
    pub min_inliers: usize,
    /// Largest radius of a sphere, cylinder or cone; curvature radii
    /// beyond count as flat. Default 0.25 m (assumed: hand-size objects).
    pub max_radius_m: f64,
    /// Smallest radius. Default 0.005 m (assumed: about one pixel pitch).
    pub min_radius_m: f64,
    /// Curved hypotheses are fitted on the free pixels within this
    /// distance of the seed. Default 0.2 m (assumed: hand-size objects).
    pub reach_m: f64,
    /// Half-width (grid pixels) of the window of each pixel's normal (a
    /// principal-component plane). Default 2 (5 x 5; at 2 mm noise and a
    /// 5 mm pitch its normal scatters by about 3 degrees).
    pub normal_window_px: usize,
    /// A pixel joins a model only if its normal lies within this angle of
    /// the model's surface normal there (degrees). Default 30 (assumed:
    /// ten times the normal's scatter at 2 mm noise, a third of a box's or
    /// cap's 90-degree edge), so that a model does not run over an edge.
    pub normal_tol_deg: f64,
    /// A curvature is zero below this many of its standard deviations.
    /// Default 3 (assumed).
    pub flat_sigmas: f64,
    /// Seeds whose local quadric leaves more RMS than this many `sigma`
    /// are dropped. Default 2 (assumed).
    pub seed_rms_sigmas: f64,
    /// A model is accepted only if the RMS distance of its pixels is at
    /// most this many `sigma`. Default 1.5 (assumed: Gaussian noise cut at
    /// 3 sigma has an RMS of 0.99 sigma, a wrong surface crossing the
    /// band evenly band / sqrt 3 = 1.73 sigma).
    pub max_rms_sigmas: f64,
    /// A curved model must have this fraction more pixels than the plane
    /// of the same seed. Default 0.1 (assumed).
    pub curved_margin: f64,
    /// A cone must have this fraction more pixels than the cylinder.
    /// Default 0.05 (assumed).
    pub cone_margin: f64,
    /// Smallest half-angle of a cone (degrees). Default 4 (assumed).
    pub min_cone_half_angle_deg: f64,
    /// Of two models of one surface (sharing most pixels), the one with
    /// at least `1 - cone_margin` of the other's pixels also wins when the
    /// other's RMS exceeds its own by this factor: with `sigma_m` set well
    /// above the frame's real noise the wide band lets a wrong surface (a
    /// cylinder on a cone) gather a few pixels more. Default 1.3 (assumed:
    /// a misfit adds in quadrature to the noise, so 1.3 needs a misfit of
    /// 0.83 times the noise; a cone on a true cylinder, one parameter
    /// more, lowers the RMS by far less).
    pub rms_ratio: f64,
    /// Planes whose points spread (bounding-box diagonal) beyond this stay
    /// planes; smaller ones may become caps or box faces. Default 0.3 m
    /// (assumed: hand-size objects).
    pub large_plane_m: f64,
    /// Angle tolerance of caps, box faces and supports (degrees). Default
    /// 10 (assumed).
    pub part_angle_deg: f64,
    /// Largest gap between parts that meet (metres). Default 0.02 m
    /// (assumed: a few pixel pitches at 1 m plus the band).
    pub edge_gap_m: f64,
}

impl Default for AutoSettings {
    fn default() -> Self {
        AutoSettings {
            sigma_m: 0.004,
            k: 3.0,
            seed: 0,
            decimation: 1,
            window_px: 3,
            seeds_per_round: 8,
            max_failed_rounds: 4,
            max_primitives: 64,
            min_inliers: 20,
            max_radius_m: 0.25,
            min_radius_m: 0.005,
            reach_m: 0.2,
            normal_window_px: 2,
            normal_tol_deg: 30.0,
            flat_sigmas: 3.0,
            seed_rms_sigmas: 2.0,
            max_rms_sigmas: 1.5,
            curved_margin: 0.1,
            cone_margin: 0.05,
            min_cone_half_angle_deg: 4.0,
            rms_ratio: 1.3,
            large_plane_m: 0.3,
            part_angle_deg: 10.0,
            edge_gap_m: 0.02,
        }
    }
}

impl AutoSettings {
    fn band(&self) -> f64 {
        self.k * self.sigma_m
    }

    fn validate(&self) -> Result<(), AutoError> {
        let pos = [
            ("sigma_m", self.sigma_m),
            ("k", self.k),
            ("max_radius_m", self.max_radius_m),
            ("min_radius_m", self.min_radius_m),
            ("reach_m", self.reach_m),
            ("flat_sigmas", self.flat_sigmas),
            ("seed_rms_sigmas", self.seed_rms_sigmas),
            ("max_rms_sigmas", self.max_rms_sigmas),
            ("large_plane_m", self.large_plane_m),
            ("part_angle_deg", self.part_angle_deg),
            ("normal_tol_deg", self.normal_tol_deg),
            ("edge_gap_m", self.edge_gap_m),
            ("rms_ratio", self.rms_ratio),
        ];
        for (name, v) in pos {
            if !(v > 0.0 && v.is_finite()) {
                return Err(AutoError::InvalidSetting(format!("{name} = {v} (must be > 0)")));
            }
        }
        for (name, v) in [
            ("curved_margin", self.curved_margin),
            ("cone_margin", self.cone_margin),
            ("min_cone_half_angle_deg", self.min_cone_half_angle_deg),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(AutoError::InvalidSetting(format!("{name} = {v} (must be >= 0)")));
            }
        }
        if self.normal_tol_deg >= 90.0 {
            return Err(AutoError::InvalidSetting("normal_tol_deg must be below 90".into()));
        }
        if self.decimation == 0
            || self.window_px == 0
            || self.normal_window_px == 0
            || self.seeds_per_round == 0
            || self.max_failed_rounds == 0
        {
            return Err(AutoError::InvalidSetting(
                "decimation, window_px, normal_window_px, seeds_per_round and max_failed_rounds must be >= 1".into(),
            ));
        }
        if self.min_radius_m >= self.max_radius_m {
            return Err(AutoError::InvalidSetting("min_radius_m must be below max_radius_m".into()));
        }
        Ok(())
    }

    fn fit_settings(&self) -> FitSettings {
        FitSettings { sigma_m: self.sigma_m, k: self.k, min_inliers: self.min_inliers.max(7), ..FitSettings::default() }
    }
}

/// An oriented box: centre, unit axes (a right-handed rotation's columns,
/// sorted by size, largest first) and full edge lengths along them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cuboid {
    pub centre: DVec3,
    pub axes: [DVec3; 3],
    pub size: [f64; 3],
}

/// What was found, with its pose and shape parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Shape {
    Plane(Plane),
    Sphere(Sphere),
    /// The cylinder; its `extent` runs between its caps (or the support
    /// plane) where these were found, else over the side's pixels.
    Cylinder(Cylinder),
    /// The cone; `extent` as for the cylinder.
    Cone(Cone),
    Box(Cuboid),
}

impl Shape {
    /// "plane", "sphere", "cylinder", "cone" or "box".
    pub fn kind(&self) -> &'static str {
        match self {
            Shape::Plane(_) => "plane",
            Shape::Sphere(_) => "sphere",
            Shape::Cylinder(_) => "cylinder",
            Shape::Cone(_) => "cone",
            Shape::Box(_) => "box",
        }
    }

    /// The fitted primitive (`None` for a box, a composite of planes).
    pub fn primitive(&self) -> Option<Primitive> {
        match *self {
            Shape::Plane(p) => Some(Primitive::Plane(p)),
            Shape::Sphere(s) => Some(Primitive::Sphere(s)),
            Shape::Cylinder(c) => Some(Primitive::Cylinder(c)),
            Shape::Cone(c) => Some(Primitive::Cone(c)),
            Shape::Box(_) => None,
        }
    }

    /// A centre: the sphere's or box's; the middle of the cylinder's or
    /// cone's extent on the axis; the plane's point nearest the camera.
    pub fn centre(&self) -> DVec3 {
        match *self {
            Shape::Plane(p) => -p.d * p.normal,
            Shape::Sphere(s) => s.centre,
            Shape::Cylinder(c) => c.point + 0.5 * (c.extent[0] + c.extent[1]) * c.axis,
            Shape::Cone(c) => c.apex + 0.5 * (c.extent[0] + c.extent[1]) * c.axis,
            Shape::Box(b) => b.centre,
        }
    }
}

/// One primitive of the segmentation.
#[derive(Debug, Clone, PartialEq)]
pub struct Found {
    pub shape: Shape,
    /// Planes merged into it: a cylinder's or cone's caps, a box's faces.
    pub parts: Vec<Plane>,
    /// Its pixels (indices into the full-resolution cloud), ascending.
    pub pixels: Vec<usize>,
    /// RMS orthogonal distance of its pixels' points to its surfaces.
    pub rms_m: f64,
}

impl Found {
    pub fn kind(&self) -> &'static str {
        self.shape.kind()
    }
}

/// The working grid: decimated points and their full-resolution indices.
struct Grid {
    w: usize,
    h: usize,
    pts: Vec<DVec3>,
    full: Vec<usize>,
    /// Unit normal of each pixel (towards the camera), NaN where none.
    nrm: Vec<DVec3>,
    /// Cosine of the normal tolerance.
    cos_tol: f64,
}

impl Grid {
    fn new(points: &[DVec3], width: usize, height: usize, st: &AutoSettings) -> Grid {
        let s = st.decimation;
        let (w, h) = (width.div_ceil(s), height.div_ceil(s));
        let mut pts = Vec::with_capacity(w * h);
        let mut full = Vec::with_capacity(w * h);
        for r in 0..h {
            for c in 0..w {
                let i = r * s * width + c * s;
                full.push(i);
                pts.push(points[i]);
            }
        }
        let mut g = Grid { w, h, pts, full, nrm: Vec::new(), cos_tol: st.normal_tol_deg.to_radians().cos() };
        g.nrm = (0..g.pts.len())
            .map(|i| g.window(i, st.normal_window_px, st.band()).and_then(|idx| pixel_normal(&g.pts, &idx)).unwrap_or(DVec3::NAN))
            .collect();
        g
    }

    /// The valid pixels of the `(2 half + 1)^2` window around `i` closer
    /// to it than `2 half` pixel pitches plus `extra` (so that jump edges
    /// cut the window); `None` when `i` is invalid or isolated.
    fn window(&self, i: usize, half: usize, extra: f64) -> Option<Vec<usize>> {
        let p = self.pts[i];
        if !p.is_finite() {
            return None;
        }
        let (r0, c0) = ((i / self.w) as i64, (i % self.w) as i64);
        let mut nd: Vec<f64> = [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)]
            .iter()
            .filter_map(|&(dr, dc)| {
                let (r, c) = (r0 + dr, c0 + dc);
                (r >= 0 && c >= 0 && (r as usize) < self.h && (c as usize) < self.w).then(|| self.pts[r as usize * self.w + c as usize])
            })
            .filter(|q| q.is_finite())
            .map(|q| (q - p).length())
            .collect();
        if nd.len() < 2 {
            return None;
        }
        let pitch = super::median_of(&mut nd);
        let win = half as i64;
        let cutoff = 2.0 * win as f64 * pitch + extra;
        let mut idx = Vec::new();
        for r in (r0 - win).max(0)..=(r0 + win).min(self.h as i64 - 1) {
            for c in (c0 - win).max(0)..=(c0 + win).min(self.w as i64 - 1) {
                let j = r as usize * self.w + c as usize;
                let q = self.pts[j];
                if q.is_finite() && (q - p).length() <= cutoff {
                    idx.push(j);
                }
            }
        }
        Some(idx)
    }

    /// Whether pixel `i`'s normal agrees with the surface normal of `m`
    /// there.
    fn agrees(&self, m: &Primitive, i: usize) -> bool {
        let n = self.nrm[i];
        n.is_finite() && model_normal(m, self.pts[i]).dot(n).abs() >= self.cos_tol
    }
}

/// Unit normal of the points `idx` (smallest principal axis), towards the
/// camera; `None` for fewer than 5 points or a degenerate spread.
fn pixel_normal(pts: &[DVec3], idx: &[usize]) -> Option<DVec3> {
    if idx.len() < 5 {
        return None;
    }
    let (o, e) = moments(pts, idx, false).ok()?;
    let n = e.vectors[0];
    Some(if n.dot(o) > 0.0 { -n } else { n })
}

/// Unit surface normal of `m` at (near) `p`: the gradient of its distance
/// (central differences of 0.1 mm; exact enough for a 30-degree test).
fn model_normal(m: &Primitive, p: DVec3) -> DVec3 {
    if let Primitive::Plane(pl) = m {
        return pl.normal;
    }
    let e = 1e-4;
    let d = |v: DVec3| m.distance(p + v) - m.distance(p - v);
    DVec3::new(d(DVec3::X * e), d(DVec3::Y * e), d(DVec3::Z * e)).normalize_or_zero()
}

/// The local surface at a seed.
struct Local {
    point: DVec3,
    /// Unit normal towards the camera.
    normal: DVec3,
    /// Principal curvatures, `k1 >= k2`, positive bulging to the camera.
    k1: f64,
    k2: f64,
    /// Direction of `k2` (unit, tangent).
    dir2: DVec3,
    /// Curvatures below this count as zero.
    flat: f64,
}

fn local_surface(g: &Grid, seed: usize, s: &AutoSettings) -> Option<Local> {
    let p = g.pts[seed];
    let idx = g.window(seed, s.window_px, s.band())?;
    if idx.len() < 12 {
        return None;
    }
    let (o, e) = moments(&g.pts, &idx, false).ok()?;
    let mut n = e.vectors[0];
    if n.dot(o) > 0.0 {
        n = -n;
    }
    let t1 = e.vectors[2];
    let t2 = n.cross(t1);
    let mut ata = SMatrix::<f64, 6, 6>::zeros();
    let mut atb = SVector::<f64, 6>::zeros();
    let rows: Vec<(SVector<f64, 6>, f64)> = idx
        .iter()
        .map(|&i| {
            let q = g.pts[i] - o;
            let (u, v, w) = (q.dot(t1), q.dot(t2), q.dot(n));
            (SVector::<f64, 6>::from_column_slice(&[u * u, u * v, v * v, u, v, 1.0]), w)
        })
        .collect();
    for (a, w) in &rows {
        ata += a * a.transpose();
        atb += a * *w;
    }
    let inv = ata.try_inverse()?;
    let x = inv * atb;
    let ss: f64 = rows.iter().map(|(a, w)| (a.dot(&x) - w).powi(2)).sum();
    let rms = (ss / rows.len() as f64).sqrt();
    if rms.is_nan() || rms > s.seed_rms_sigmas * s.sigma_m {
        return None;
    }
    // Hessian of w(u, v); the surface bulging to the camera has w falling
    // away from the centre: curvature = -eigenvalue.
    let hes = nalgebra::Matrix2::new(2.0 * x[0], x[1], x[1], 2.0 * x[2]);
    let eig = hes.symmetric_eigen();
    let (l0, l1) = (eig.eigenvalues[0], eig.eigenvalues[1]);
    let (ka, kb) = (-l0, -l1);
    let (va, vb) = (eig.eigenvectors.column(0), eig.eigenvectors.column(1));
    let (k1, k2, d2) = if ka.abs() >= kb.abs() { (ka, kb, vb) } else { (kb, ka, va) };
    let dir2 = (d2[0] * t1 + d2[1] * t2).normalize_or_zero();
    // The curvature's standard deviation from the noise the quadric
    // leaves (its residual with 6 parameters fitted), floored at a tenth
    // of `sigma_m`: `sigma_m` bounds the noise from above (the RMS tests),
    // and a surface less noisy than that shows its curvature in a smaller
    // window.
    let dof = (rows.len() as f64 - 6.0).max(1.0);
    let noise = (ss / dof).sqrt().max(0.1 * s.sigma_m);
    let sk = 2.0 * noise * inv[(0, 0)].max(inv[(2, 2)]).max(0.0).sqrt();
    let flat = (s.flat_sigmas * sk).max(1.0 / s.max_radius_m);
    let q = p - o;
    let (u, v) = (q.dot(t1), q.dot(t2));
    let w = x[0] * u * u + x[1] * u * v + x[2] * v * v + x[3] * u + x[4] * v + x[5];
    let point = o + u * t1 + v * t2 + w * n;
    point.is_finite().then_some(Local { point, normal: n, k1, k2, dir2, flat })
}

/// The 4-connected region of `mask` holding `seed` if it is set, else the
/// largest (ties: the lowest first pixel), ascending.
fn region(mask: &[bool], w: usize, seed: usize) -> Vec<usize> {
    if mask[seed] {
        let mut seen = vec![false; mask.len()];
        let mut r = flood(mask, w, seed, &mut seen);
        r.sort_unstable();
        return r;
    }
    let mut seen = vec![false; mask.len()];
    let mut best: Vec<usize> = Vec::new();
    for i in 0..mask.len() {
        if mask[i] && !seen[i] {
            let c = flood(mask, w, i, &mut seen);
            if c.len() > best.len() {
                best = c;
            }
        }
    }
    best.sort_unstable();
    best
}

fn flood(mask: &[bool], w: usize, start: usize, seen: &mut [bool]) -> Vec<usize> {
    let n = mask.len();
    let mut out = Vec::new();
    let mut stack = vec![start];
    seen[start] = true;
    while let Some(i) = stack.pop() {
        out.push(i);
        let (row, col) = (i / w, i % w);
        let mut nb = [usize::MAX; 4];
        if col > 0 {
            nb[0] = i - 1;
        }
        if col + 1 < w {
            nb[1] = i + 1;
        }
        if row > 0 {
            nb[2] = i - w;
        }
        if i + w < n {
            nb[3] = i + w;
        }
        for j in nb {
            if j != usize::MAX && mask[j] && !seen[j] {
                seen[j] = true;
                stack.push(j);
            }
        }
    }
    out
}

/// A model and its region (grid indices).
#[derive(Clone)]
struct Cand {
    model: Primitive,
    pixels: Vec<usize>,
}

/// Whether `c` beats `b` (the selection rule): more pixels, unless both
/// are curved and `b` covers the same surface (half of the smaller set shared) with at least
/// `1 - cone_margin` of `c`'s pixels and `rms_ratio` times less RMS;
/// `c` wins in the mirrored case with fewer pixels too.
fn better(g: &Grid, c: &Cand, b: &Cand, s: &AutoSettings) -> bool {
    let (nc, nb) = (c.pixels.len() as f64, b.pixels.len() as f64);
    let curved = |m: &Primitive| !matches!(m, Primitive::Plane(_));
    let close = curved(&c.model) && curved(&b.model) && nc.min(nb) >= (1.0 - s.cone_margin) * nc.max(nb);
    if close && shared(&c.pixels, &b.pixels) * 2 >= c.pixels.len().min(b.pixels.len()) {
        let (rc, rb) = (rms_of(g, &c.model, &c.pixels), rms_of(g, &b.model, &b.pixels));
        if s.rms_ratio * rc < rb {
            return true;
        }
        if s.rms_ratio * rb < rc {
            return false;
        }
    }
    nc > nb
}

/// Pixels in both ascending lists.
fn shared(a: &[usize], b: &[usize]) -> usize {
    let (mut i, mut j, mut n) = (0, 0, 0);
    while i < a.len() && j < b.len() {
        match a[i].cmp(&b[j]) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                n += 1;
                i += 1;
                j += 1;
            }
        }
    }
    n
}

/// The RMS distance of `pixels` to `model` (infinite for none).
fn rms_of(g: &Grid, model: &Primitive, pixels: &[usize]) -> f64 {
    if pixels.is_empty() {
        return f64::INFINITY;
    }
    (pixels.iter().map(|&i| model.distance(g.pts[i]).powi(2)).sum::<f64>() / pixels.len() as f64).sqrt()
}

/// Whether the RMS distance of `pixels` to `model` is within
/// `max_rms_sigmas * sigma`.
fn rms_ok(g: &Grid, model: &Primitive, pixels: &[usize], s: &AutoSettings) -> bool {
    if pixels.is_empty() {
        return false;
    }
    let ss: f64 = pixels.iter().map(|&i| model.distance(g.pts[i]).powi(2)).sum();
    (ss / pixels.len() as f64).sqrt() <= s.max_rms_sigmas * s.sigma_m
}

/// Whether a curved model's curvature shows in its pixels: their width
/// across the axis (the sphere: their spread) bends by a sagitta
/// `width^2 / (8 r)` of at least the band (else a plane would fit them as
/// well), and the surface faces the camera (its outward normal at the
/// pixels' centroid points to the camera: the outside of a convex object).
fn identifiable(g: &Grid, m: &Primitive, pixels: &[usize], s: &AutoSettings) -> bool {
    if pixels.len() < 3 {
        return false;
    }
    let axis = match m {
        Primitive::Cylinder(c) => Some(c.axis),
        Primitive::Cone(c) => Some(c.axis),
        _ => None,
    };
    let across: Vec<DVec3> = pixels
        .iter()
        .map(|&i| {
            let p = g.pts[i];
            axis.map_or(p, |a| p - p.dot(a) * a)
        })
        .collect();
    let all: Vec<usize> = (0..across.len()).collect();
    let width = super::spread(&across, &all);
    let r = radius_of(m);
    let c = centroid(&g.pts, pixels);
    // The distance grows outwards: its gradient at the centroid (inside a
    // convex surface seen from outside) points to the camera.
    let faces = model_normal(m, c).dot(-c) > 0.0;
    width * width / (8.0 * r) >= s.band() && faces
}

fn plane_lsq(pts: &[DVec3], idx: &[usize]) -> Option<Plane> {
    let (o, e) = moments(pts, idx, false).ok()?;
    Plane::from_normal_point(e.vectors[0], o)
}

/// The plane through the seed's local frame, refitted on its region of
/// free inliers until the region stops changing.
fn plane_hypothesis(g: &Grid, free: &[bool], seed: usize, start: Plane, s: &AutoSettings) -> Option<Cand> {
    let band = s.band();
    let mut plane = start;
    let mut pixels: Vec<usize> = Vec::new();
    for _ in 0..10 {
        let m = Primitive::Plane(plane);
        let mask: Vec<bool> =
            (0..g.pts.len()).map(|i| free[i] && plane.signed_distance(g.pts[i]).abs() <= band && g.agrees(&m, i)).collect();
        let next = region(&mask, g.w, seed);
        if next.len() < 3 {
            return None;
        }
        let same = next == pixels;
        pixels = next;
        if same {
            break;
        }
        plane = plane_lsq(&g.pts, &pixels)?;
    }
    let model = Primitive::Plane(plane);
    rms_ok(g, &model, &pixels, s).then_some(Cand { model, pixels })
}

fn radius_of(m: &Primitive) -> f64 {
    match m {
        Primitive::Sphere(x) => x.radius,
        Primitive::Cylinder(x) => x.radius,
        Primitive::Cone(x) => x.mid_radius(),
        Primitive::Plane(_) => f64::INFINITY,
    }
}

/// Fit `init` (a sphere, cylinder or cone) on the free pixels in `near`,
/// cut to the region of its inliers around the seed.
fn fit_curved(g: &Grid, near: &[usize], seed: usize, init: Primitive, s: &AutoSettings) -> Option<Cand> {
    let pts: Vec<DVec3> = near.iter().map(|&i| g.pts[i]).collect();
    let fs = s.fit_settings();
    let fit = match init {
        Primitive::Sphere(x) => fit_sphere(&pts, Some(x), &fs),
        Primitive::Cylinder(x) => fit_cylinder(&pts, Some(x), &fs),
        Primitive::Cone(x) => fit_cone(&pts, Some(x), &fs),
        Primitive::Plane(_) => return None,
    }
    .ok()?;
    let r = radius_of(&fit.primitive);
    if !(r >= s.min_radius_m && r <= s.max_radius_m) {
        return None;
    }
    let mut mask = vec![false; g.pts.len()];
    for &k in &fit.inliers {
        mask[near[k]] = g.agrees(&fit.primitive, near[k]);
    }
    let pixels = region(&mask, g.w, seed);
    (rms_ok(g, &fit.primitive, &pixels, s) && identifiable(g, &fit.primitive, &pixels, s)).then_some(Cand { model: fit.primitive, pixels })
}

/// The initial cone from a fitted cylinder: half-angle `th` (radians),
/// the cylinder's radius at its point, apex behind it along `-axis`.
fn cone_from(c: &Cylinder, th: f64) -> Cone {
    let t = c.radius / th.tan();
    Cone { apex: c.point - t * c.axis, axis: c.axis, half_angle: th, extent: [0.0, 0.0] }
}

/// All hypotheses of one seed; the best by the selection rule.
fn best_for_seed(g: &Grid, free: &[bool], seed: usize, s: &AutoSettings) -> Option<Cand> {
    let loc = local_surface(g, seed, s)?;
    let flat1 = loc.k1.abs() < loc.flat;
    let mut plane = Plane::from_normal_point(loc.normal, loc.point).and_then(|p| plane_hypothesis(g, free, seed, p, s));
    if g.nrm[seed].is_finite()
        && let Some(p2) = Plane::from_normal_point(g.nrm[seed], g.pts[seed]).and_then(|p| plane_hypothesis(g, free, seed, p, s))
        && plane.as_ref().is_none_or(|p| p2.pixels.len() > p.pixels.len())
    {
        plane = Some(p2);
    }
    if flat1 {
        return plane;
    }
    let near: Vec<usize> = (0..g.pts.len()).filter(|&i| free[i] && (g.pts[i] - loc.point).length() <= s.reach_m).collect();
    let mut best_curved: Option<Cand> = None;
    let consider = |best: &mut Option<Cand>, c: Option<Cand>| {
        if let Some(c) = c
            && best.as_ref().is_none_or(|b| better(g, &c, b, s))
        {
            *best = Some(c);
        }
    };
    if loc.k1 > 0.0 {
        let clamp = |r: f64| r.clamp(s.min_radius_m, s.max_radius_m);
        let rs = clamp(2.0 / (loc.k1 + loc.k2.max(0.0)));
        let sphere = Sphere { centre: loc.point - rs * loc.normal, radius: rs };
        // Each hypothesis is fitted on the pixels near its own surface
        // (within twice its radius of its centre or axis): the start's
        // median distance sets the robust fit's first band, and the other
        // objects within `reach_m` would widen it beyond the object.
        let around = |keep: &dyn Fn(DVec3) -> bool| -> Vec<usize> { near.iter().copied().filter(|&i| keep(g.pts[i])).collect() };
        let near_s = around(&|p: DVec3| (p - sphere.centre).length() <= 2.0 * rs);
        consider(&mut best_curved, fit_curved(g, &near_s, seed, Primitive::Sphere(sphere), s));
        let rc = clamp(1.0 / loc.k1);
        if loc.dir2.length() > 0.5 {
            let cyl = Cylinder { point: loc.point - rc * loc.normal, axis: loc.dir2, radius: rc, extent: [0.0, 0.0] };
            let near_c = around(&|p: DVec3| {
                let q = p - cyl.point;
                (q - q.dot(cyl.axis) * cyl.axis).length() <= 2.0 * rc
            });
            let fitted = fit_curved(g, &near_c, seed, Primitive::Cylinder(cyl), s);
            if let Some(Cand { model: Primitive::Cylinder(fc), pixels }) = &fitted {
                let n_cyl = pixels.len();
                // Starts: nearly the cylinder (half-angle 0.05 rad), and
                // further ones (opening the other way; 0.3 rad, a
                // hand-size cone's) for where the wide band of a high
                // `sigma_m` lets the near start settle on a poor cone. A
                // cone from a further start wins only by a clearly lower
                // RMS (it can also settle on a cone covering a cylinder's
                // rim and the table's edge: more pixels, not a cone).
                let flipped = Cylinder { axis: -fc.axis, ..*fc };
                let mut cone: Option<Cand> = None;
                let mut far = false;
                for (k, (c, th)) in [(fc, 0.05), (&flipped, 0.05), (fc, 0.3), (&flipped, 0.3)].into_iter().enumerate() {
                    if let Some(c2) = fit_curved(g, &near, seed, Primitive::Cone(cone_from(c, th)), s)
                        && cone.as_ref().is_none_or(|c1| better(g, &c2, c1, s))
                    {
                        cone = Some(c2);
                        far = k > 0;
                    }
                }
                let min_angle = s.min_cone_half_angle_deg.to_radians();
                let mut cyl = fitted.clone();
                let mut cone_ok = false;
                if let Some(Cand { model: Primitive::Cone(k), pixels: cp }) = &cone
                    && k.half_angle >= min_angle
                {
                    // A fair rival: the cylinder started from the cone
                    // itself (its axis and middle radius).
                    let mid = 0.5 * (k.extent[0] + k.extent[1]);
                    let start = Cylinder { point: k.apex + mid * k.axis, axis: k.axis, radius: k.radius_at(mid), extent: [0.0, 0.0] };
                    let rival = fit_curved(g, &near, seed, Primitive::Cylinder(start), s);
                    let n_rival = rival.as_ref().map_or(0, |c| c.pixels.len());
                    if n_rival > n_cyl {
                        cyl = rival;
                    }
                    let n_best = n_cyl.max(n_rival);
                    // A cone that explains about as many pixels (within
                    // the margin) but leaves clearly less RMS than the
                    // cylinder (the band of a noise level set well above
                    // the frame's real noise lets a cylinder cover a cone):
                    // a systematic misfit adds in quadrature to the noise.
                    let cyl_rms = cyl.as_ref().map_or(f64::INFINITY, |c| rms_of(g, &c.model, &c.pixels));
                    let tighter = cp.len() as f64 >= (1.0 - s.cone_margin) * n_best as f64
                        && s.rms_ratio * rms_of(g, &Primitive::Cone(*k), cp) < cyl_rms;
                    cone_ok = tighter || (!far && cp.len() as f64 > (1.0 + s.cone_margin) * n_best as f64);
                }
                consider(&mut best_curved, if cone_ok { cone } else { cyl });
            }
        }
    }
    match (plane, best_curved) {
        (Some(p), Some(c)) => Some(if c.pixels.len() as f64 > (1.0 + s.curved_margin) * p.pixels.len() as f64 { c } else { p }),
        (p, c) => p.or(c),
    }
}

/// The winner refitted on its region, then re-segmented among the free
/// pixels (cut to the region around its first pixel).
fn refine(g: &Grid, free: &[bool], c: Cand, s: &AutoSettings) -> Cand {
    let seed = c.pixels[0];
    match c.model {
        Primitive::Plane(p) => {
            let start = plane_lsq(&g.pts, &c.pixels).unwrap_or(p);
            plane_hypothesis(g, free, seed, start, s).filter(|r| r.pixels.len() >= c.pixels.len() / 2).unwrap_or(c)
        }
        m => {
            let centre = c.pixels.iter().fold(DVec3::ZERO, |a, &i| a + g.pts[i]) / c.pixels.len() as f64;
            let near: Vec<usize> = (0..g.pts.len()).filter(|&i| free[i] && (g.pts[i] - centre).length() <= s.reach_m).collect();
            let pts: Vec<DVec3> = c.pixels.iter().map(|&i| g.pts[i]).collect();
            let fs = s.fit_settings();
            let refit = match m {
                Primitive::Sphere(x) => fit_sphere(&pts, Some(x), &fs),
                Primitive::Cylinder(x) => fit_cylinder(&pts, Some(x), &fs),
                Primitive::Cone(x) => fit_cone(&pts, Some(x), &fs),
                Primitive::Plane(_) => return c,
            };
            let Ok(refit) = refit else { return c };
            let mut model = refit.primitive;
            // A cone refitted on its region to below the smallest
            // half-angle is a cylinder (started from its axis and middle
            // radius).
            if let Primitive::Cone(k) = model
                && k.half_angle < s.min_cone_half_angle_deg.to_radians()
            {
                let mid = 0.5 * (k.extent[0] + k.extent[1]);
                let start = Cylinder { point: k.apex + mid * k.axis, axis: k.axis, radius: k.radius_at(mid), extent: [0.0, 0.0] };
                let Ok(cf) = fit_cylinder(&pts, Some(start), &fs) else { return c };
                model = cf.primitive;
            }
            let band = s.band();
            let mut mask = vec![false; g.pts.len()];
            for &i in &near {
                mask[i] = model.distance(g.pts[i]).abs() <= band && g.agrees(&model, i);
            }
            let pixels = region(&mask, g.w, seed);
            if pixels.len() < c.pixels.len() / 2 {
                return c;
            }
            Cand { model: with_extent(model, &g.pts, &pixels), pixels }
        }
    }
}

/// The model with its extent taken over `pixels`.
fn with_extent(m: Primitive, pts: &[DVec3], pixels: &[usize]) -> Primitive {
    let span = |o: DVec3, a: DVec3| {
        pixels.iter().map(|&i| (pts[i] - o).dot(a)).fold([f64::INFINITY, f64::NEG_INFINITY], |e, t| [e[0].min(t), e[1].max(t)])
    };
    match m {
        Primitive::Cylinder(c) => Primitive::Cylinder(Cylinder { extent: span(c.point, c.axis), ..c }),
        Primitive::Cone(c) => Primitive::Cone(Cone { extent: span(c.apex, c.axis), ..c }),
        m => m,
    }
}

/// Find all identifiable primitives of the organised cloud `points`
/// (`width x height`, row-major; see the module documentation).
/// Errors: `points.len() != width * height`, invalid settings.
pub fn find_primitives(points: &[DVec3], width: usize, height: usize, settings: &AutoSettings) -> Result<Vec<Found>, AutoError> {
    settings.validate()?;
    if width.checked_mul(height) != Some(points.len()) {
        return Err(AutoError::SizeMismatch { expected: width.saturating_mul(height), got: points.len() });
    }
    if points.is_empty() {
        return Ok(Vec::new());
    }
    let s = settings;
    let g = Grid::new(points, width, height, s);
    let mut free: Vec<bool> = g.pts.iter().map(|p| p.is_finite()).collect();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(s.seed);
    let mut found: Vec<Cand> = Vec::new();
    let mut failed = 0;
    while found.len() < s.max_primitives && failed < s.max_failed_rounds {
        let avail: Vec<usize> = (0..g.pts.len()).filter(|&i| free[i]).collect();
        if avail.len() < s.min_inliers {
            break;
        }
        let mut best: Option<Cand> = None;
        for _ in 0..s.seeds_per_round {
            let seed = avail[rng.random_range(0..avail.len())];
            if let Some(c) = best_for_seed(&g, &free, seed, s)
                && best.as_ref().is_none_or(|b| better(&g, &c, b, s))
            {
                best = Some(c);
            }
        }
        match best {
            Some(c) if c.pixels.len() >= s.min_inliers => {
                let c = refine(&g, &free, c, s);
                for &i in &c.pixels {
                    free[i] = false;
                }
                found.push(c);
                failed = 0;
            }
            _ => failed += 1,
        }
    }
    Ok(compose(&g, &free, found, points, width, s))
}

fn spread(pts: &[DVec3], idx: &[usize]) -> f64 {
    super::spread(pts, idx)
}

fn centroid(pts: &[DVec3], idx: &[usize]) -> DVec3 {
    idx.iter().fold(DVec3::ZERO, |a, &i| a + pts[i]) / idx.len().max(1) as f64
}

/// Axis position where `plane` meets the line `o + t a`; `None` when
/// nearly parallel.
fn meet(plane: &Plane, o: DVec3, a: DVec3) -> Option<f64> {
    let na = plane.normal.dot(a);
    (na.abs() > 1e-6).then(|| -(plane.normal.dot(o) + plane.d) / na)
}

/// Move the end of `extent` nearest the plane's crossing `t` onto it when
/// within `gap`; returns whether it moved.
fn snap(extent: &mut [f64; 2], t: f64, gap: f64, tol_inside: f64) -> bool {
    let (d0, d1) = ((t - extent[0]).abs(), (t - extent[1]).abs());
    let k = if d0 <= d1 { 0 } else { 1 };
    // The cap lies at or just beyond the end (it may also cut slightly
    // into the extent by the band).
    let beyond = if k == 0 { extent[0] - t } else { t - extent[1] };
    if beyond >= -tol_inside && beyond <= gap {
        extent[k] = t;
        return true;
    }
    false
}

struct Part {
    plane: Plane,
    pixels: Vec<usize>,
    used: bool,
}

fn compose(g: &Grid, free: &[bool], found: Vec<Cand>, points: &[DVec3], width: usize, s: &AutoSettings) -> Vec<Found> {
    let cos_tol = s.part_angle_deg.to_radians().cos();
    let sin_tol = s.part_angle_deg.to_radians().sin();
    let band = s.band();
    let mut large: Vec<(Plane, Vec<usize>)> = Vec::new();
    let mut parts: Vec<Part> = Vec::new();
    let mut solids: Vec<(Primitive, Vec<usize>, Vec<usize>)> = Vec::new(); // model, pixels, part indices
    for c in found {
        match c.model {
            Primitive::Plane(p) => {
                if spread(&g.pts, &c.pixels) >= s.large_plane_m {
                    large.push((p, c.pixels));
                } else {
                    parts.push(Part { plane: p, pixels: c.pixels, used: false });
                }
            }
            m => solids.push((m, c.pixels, Vec::new())),
        }
    }
    // Caps.
    for (m, px, caps) in solids.iter_mut() {
        let (o, a) = match *m {
            Primitive::Cylinder(c) => (c.point, c.axis),
            Primitive::Cone(c) => (c.apex, c.axis),
            _ => continue,
        };
        for (pi, part) in parts.iter_mut().enumerate() {
            if part.used || part.plane.normal.dot(a).abs() < cos_tol {
                continue;
            }
            let m0 = centroid(&g.pts, &part.pixels);
            let Some(t) = meet(&part.plane, o, a) else { continue };
            let q = m0 - o;
            let off_axis = (q - q.dot(a) * a).length();
            let r = match *m {
                Primitive::Cylinder(c) => c.radius,
                Primitive::Cone(c) => c.radius_at(t).abs(),
                _ => continue,
            };
            if off_axis > 0.5 * r.max(s.min_radius_m) || spread(&g.pts, &part.pixels) > 3.0 * r + s.edge_gap_m {
                continue;
            }
            let mut e = match m {
                Primitive::Cylinder(c) => c.extent,
                Primitive::Cone(c) => c.extent,
                _ => continue,
            };
            if snap(&mut e, t, s.edge_gap_m, band) {
                part.used = true;
                caps.push(pi);
            }
        }
        if caps.is_empty() {
            continue;
        }
        // The side's pixels within the band of a cap plane hold the cap's
        // rim (inside the side's band too): refit without them, then end
        // the extent at the caps.
        let side: Vec<usize> =
            px.iter().copied().filter(|&i| caps.iter().all(|&c| parts[c].plane.signed_distance(g.pts[i]).abs() > band)).collect();
        let pts: Vec<DVec3> = side.iter().map(|&i| g.pts[i]).collect();
        let fs = s.fit_settings();
        let refit = match *m {
            Primitive::Cylinder(c) => fit_cylinder(&pts, Some(c), &fs).ok().map(|f| f.primitive),
            Primitive::Cone(c) => fit_cone(&pts, Some(c), &fs).ok().map(|f| f.primitive),
            _ => None,
        };
        if let Some(r) = refit.filter(|r| r.kind() == m.kind()) {
            *m = with_extent(r, &g.pts, &side);
        }
        for &c in caps.iter() {
            let pl = parts[c].plane;
            match m {
                Primitive::Cylinder(x) => {
                    if let Some(t) = meet(&pl, x.point, x.axis) {
                        snap(&mut x.extent, t, s.edge_gap_m + band, band);
                    }
                }
                Primitive::Cone(x) => {
                    if let Some(t) = meet(&pl, x.apex, x.axis) {
                        snap(&mut x.extent, t, s.edge_gap_m + band, band);
                    }
                }
                _ => {}
            }
        }
    }
    // Boxes: adjacency of free parts.
    let np = parts.len();
    let mut label = vec![usize::MAX; g.pts.len()];
    for (pi, p) in parts.iter().enumerate() {
        if !p.used {
            for &i in &p.pixels {
                label[i] = pi;
            }
        }
    }
    let mut adj = vec![vec![false; np]; np];
    for i in 0..g.pts.len() {
        let a = label[i];
        if a == usize::MAX {
            continue;
        }
        let (r0, c0) = ((i / g.w) as i64, (i % g.w) as i64);
        for dr in -2i64..=2 {
            for dc in -2i64..=2 {
                let (r, c) = (r0 + dr, c0 + dc);
                if r < 0 || c < 0 || r as usize >= g.h || c as usize >= g.w {
                    continue;
                }
                let j = r as usize * g.w + c as usize;
                let b = label[j];
                if b != usize::MAX && b != a && (g.pts[i] - g.pts[j]).length() <= s.edge_gap_m {
                    adj[a][b] = true;
                }
            }
        }
    }
    let mut uf: Vec<usize> = (0..np).collect();
    fn root(uf: &mut [usize], mut i: usize) -> usize {
        while uf[i] != i {
            uf[i] = uf[uf[i]];
            i = uf[i];
        }
        i
    }
    for a in 0..np {
        for b in (a + 1)..np {
            if adj[a][b] && adj[b][a] && parts[a].plane.normal.dot(parts[b].plane.normal).abs() <= sin_tol {
                let (ra, rb) = (root(&mut uf, a), root(&mut uf, b));
                if ra != rb {
                    uf[ra.max(rb)] = ra.min(rb);
                }
            }
        }
    }
    let mut groups: Vec<Vec<usize>> = vec![Vec::new(); np];
    for (a, part) in parts.iter().enumerate() {
        if !part.used {
            let r = root(&mut uf, a);
            groups[r].push(a);
        }
    }
    let mut boxes: Vec<(Cuboid, Vec<usize>)> = Vec::new();
    for grp in groups.into_iter().filter(|g| g.len() >= 2) {
        if let Some(b) = make_box(g, free, &parts, &grp, &large, s) {
            for &a in &grp {
                parts[a].used = true;
            }
            boxes.push((b, grp));
        }
    }
    // Supports: ends of solids onto a large plane perpendicular to the axis.
    for (m, _, _) in solids.iter_mut() {
        let (o, a) = match *m {
            Primitive::Cylinder(c) => (c.point, c.axis),
            Primitive::Cone(c) => (c.apex, c.axis),
            _ => continue,
        };
        for (lp, _) in &large {
            if lp.normal.dot(a).abs() < cos_tol {
                continue;
            }
            let Some(t) = meet(lp, o, a) else { continue };
            let moved = match m {
                Primitive::Cylinder(c) => snap(&mut c.extent, t, s.edge_gap_m, band),
                Primitive::Cone(c) => snap(&mut c.extent, t, s.edge_gap_m, band),
                _ => false,
            };
            if moved {
                break;
            }
        }
    }
    // Output, in full-resolution pixels.
    let dec = s.decimation;
    let gw = g.w;
    let full_pixels = |grid_px: &[usize], dist: &dyn Fn(DVec3) -> f64| -> Vec<usize> {
        if dec == 1 {
            return grid_px.iter().map(|&i| g.full[i]).collect();
        }
        let mut out = Vec::new();
        for &gi in grid_px {
            let (gr, gc) = (gi / gw, gi % gw);
            for r in gr * dec..(gr * dec + dec).min(points.len() / width) {
                for c in gc * dec..(gc * dec + dec).min(width) {
                    let i = r * width + c;
                    if points[i].is_finite() && dist(points[i]).abs() <= band {
                        out.push(i);
                    }
                }
            }
        }
        out.sort_unstable();
        out
    };
    let rms = |px: &[usize], dist: &dyn Fn(DVec3) -> f64| -> f64 {
        if px.is_empty() {
            return f64::NAN;
        }
        (px.iter().map(|&i| dist(points[i]).powi(2)).sum::<f64>() / px.len() as f64).sqrt()
    };
    let mut out = Vec::new();
    for (p, px) in large {
        let d = move |q: DVec3| p.signed_distance(q);
        let pixels = full_pixels(&px, &d);
        out.push(Found { shape: Shape::Plane(p), parts: Vec::new(), pixels: pixels.clone(), rms_m: rms(&pixels, &d) });
    }
    for (m, px, caps) in solids {
        let mut planes: Vec<Plane> = caps.iter().map(|&c| parts[c].plane).collect();
        planes.sort_by(|a, b| a.d.total_cmp(&b.d));
        let dm = move |q: DVec3| m.distance(q);
        let mut pixels = full_pixels(&px, &dm);
        let mut ss = pixels.iter().map(|&i| dm(points[i]).powi(2)).sum::<f64>();
        for &c in &caps {
            let pl = parts[c].plane;
            let d = move |q: DVec3| pl.signed_distance(q);
            let cp = full_pixels(&parts[c].pixels, &d);
            ss += cp.iter().map(|&i| d(points[i]).powi(2)).sum::<f64>();
            pixels.extend(cp);
        }
        pixels.sort_unstable();
        pixels.dedup();
        let shape = match m {
            Primitive::Sphere(x) => Shape::Sphere(x),
            Primitive::Cylinder(x) => Shape::Cylinder(x),
            Primitive::Cone(x) => Shape::Cone(x),
            Primitive::Plane(x) => Shape::Plane(x),
        };
        let rms_m = if pixels.is_empty() { f64::NAN } else { (ss / pixels.len() as f64).sqrt() };
        out.push(Found { shape, parts: planes, pixels, rms_m });
    }
    for (b, grp) in boxes {
        let mut pixels = Vec::new();
        let mut ss = 0.0;
        for &a in &grp {
            let pl = parts[a].plane;
            let d = move |q: DVec3| pl.signed_distance(q);
            let cp = full_pixels(&parts[a].pixels, &d);
            ss += cp.iter().map(|&i| d(points[i]).powi(2)).sum::<f64>();
            pixels.extend(cp);
        }
        pixels.sort_unstable();
        pixels.dedup();
        let rms_m = if pixels.is_empty() { f64::NAN } else { (ss / pixels.len() as f64).sqrt() };
        out.push(Found { shape: Shape::Box(b), parts: grp.iter().map(|&a| parts[a].plane).collect(), pixels, rms_m });
    }
    for p in parts.into_iter().filter(|p| !p.used) {
        let pl = p.plane;
        let d = move |q: DVec3| pl.signed_distance(q);
        let pixels = full_pixels(&p.pixels, &d);
        out.push(Found { shape: Shape::Plane(pl), parts: Vec::new(), pixels: pixels.clone(), rms_m: rms(&pixels, &d) });
    }
    out
}

/// A box from mutually perpendicular face planes `grp` (2 or 3).
fn make_box(g: &Grid, free: &[bool], parts: &[Part], grp: &[usize], large: &[(Plane, Vec<usize>)], s: &AutoSettings) -> Option<Cuboid> {
    let mut grp = grp.to_vec();
    // Largest faces first; at most three.
    grp.sort_by_key(|&a| std::cmp::Reverse(parts[a].pixels.len()));
    grp.truncate(3);
    let n0 = parts[grp[0]].plane.normal;
    let n1 = parts[grp[1]].plane.normal;
    let n2 = if grp.len() > 2 {
        let n = parts[grp[2]].plane.normal;
        if n.dot(n0.cross(n1)) < 0.0 { -n } else { n }
    } else {
        n0.cross(n1).normalize_or_zero()
    };
    // Nearest rotation to the normals (polar decomposition).
    let m = Matrix3::new(n0.x, n1.x, n2.x, n0.y, n1.y, n2.y, n0.z, n1.z, n2.z);
    let svd = m.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let rot = u * vt;
    let axes: Vec<DVec3> = (0..3).map(|k| DVec3::new(rot[(0, k)], rot[(1, k)], rot[(2, k)])).collect();
    let band = s.band();
    // Pixels in the band of a large plane (the table under the box) are
    // ambiguous: they do not extend the box (its end snaps to the plane).
    let off_large = |i: usize| large.iter().all(|(lp, _)| lp.signed_distance(g.pts[i]).abs() > band);
    let mut idx: Vec<usize> = grp.iter().flat_map(|&a| parts[a].pixels.iter().copied()).filter(|&i| off_large(i)).collect();
    let extents = |idx: &[usize]| -> ([f64; 3], [f64; 3]) {
        let mut lo = [0.0; 3];
        let mut hi = [0.0; 3];
        for k in 0..3 {
            let (l, h) =
                idx.iter().map(|&i| g.pts[i].dot(axes[k])).fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), t| (l.min(t), h.max(t)));
            lo[k] = l;
            hi[k] = h;
        }
        (lo, hi)
    };
    // The normal test trims each face's edge pixels (their normal windows
    // straddle the edge): take back the unassigned pixels in the band of a
    // face plane within `edge_gap_m` of the box so far.
    let (lo0, hi0) = extents(&idx);
    for &f in grp.iter() {
        let pl = parts[f].plane;
        for (i, &p) in g.pts.iter().enumerate() {
            if free[i]
                && pl.signed_distance(p).abs() <= band
                && (0..3).all(|k| {
                    let t = p.dot(axes[k]);
                    t >= lo0[k] - s.edge_gap_m && t <= hi0[k] + s.edge_gap_m
                })
                && off_large(i)
            {
                idx.push(i);
            }
        }
    }
    let cos_tol = s.part_angle_deg.to_radians().cos();
    let (mut lo, mut hi) = extents(&idx);
    // Planes meet the axis through the box's centre so far.
    let mid = (0..3).fold(DVec3::ZERO, |c, k| c + 0.5 * (lo[k] + hi[k]) * axes[k]);
    for k in 0..3 {
        let a = axes[k];
        let along = |pl: &Plane| meet(pl, mid, a).map(|t| (mid + t * a).dot(a));
        // The face on this axis fixes one end exactly.
        for &f in &grp {
            let pl = parts[f].plane;
            if pl.normal.dot(a).abs() >= cos_tol
                && let Some(t) = along(&pl)
            {
                let mut e = [lo[k], hi[k]];
                snap(&mut e, t, s.edge_gap_m, band);
                lo[k] = e[0];
                hi[k] = e[1];
            }
        }
        for (lp, _) in large {
            if lp.normal.dot(a).abs() >= cos_tol
                && let Some(t) = along(lp)
            {
                let mut e = [lo[k], hi[k]];
                if snap(&mut e, t, s.edge_gap_m + band, band) {
                    lo[k] = e[0];
                    hi[k] = e[1];
                    break;
                }
            }
        }
    }
    let centre = (0..3).fold(DVec3::ZERO, |c, k| c + 0.5 * (lo[k] + hi[k]) * axes[k]);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| (hi[b] - lo[b]).total_cmp(&(hi[a] - lo[a])));
    let mut ax = [axes[order[0]], axes[order[1]], axes[order[2]]];
    if ax[0].cross(ax[1]).dot(ax[2]) < 0.0 {
        ax[2] = -ax[2];
    }
    let size = [hi[order[0]] - lo[order[0]], hi[order[1]] - lo[order[1]], hi[order[2]] - lo[order[2]]];
    (centre.is_finite() && size.iter().all(|x| x.is_finite() && *x > 0.0)).then_some(Cuboid { centre, axes: ax, size })
}
