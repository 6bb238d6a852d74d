//! Intrinsics and lens distortion from views of a planar checkerboard
//! (Zhang's method): stage 1 of the grasping paper's calibration (section
//! II.B, where the MATLAB Camera Calibration Toolbox fits the lens to 50
//! intensity images; the toolbox implements the same method and lens model).
//!
//! The corners come from [`crate::checkerboard::find_corners`] (board order:
//! corner `(i, j)` at index `j nx + i`, board point `(i s, j s, 0)`), one
//! `Vec` per view.
//!
//! | step | what |
//! |---|---|
//! | homographies | per view, the board-to-image homography by the normalised direct linear transform (Hartley) |
//! | closed form | Zhang's linear solution for `B = K^-T K^-1` from the homographies (two constraints per view, image coordinates scaled to about 1 first), then `fx, fy, cx, cy` (the skew is dropped: [`CameraModel`] has none); each view's pose from `K^-1 H` (rotation made orthonormal by SVD) |
//! | radial start | `k1, k2` by linear least squares given the closed form and the poses (Zhang's section 3.3) |
//! | refinement | Levenberg-Marquardt (nalgebra, Marquardt's diagonal damping) on the sum of squared reprojection errors over `fx, fy, cx, cy, k1, k2` (plus `k3` and `p1, p2` where [`CalibrationOptions`] asks) and every view's rotation (axis-angle) and translation; analytic Jacobian for the lens, central differences for the rotations |
//! | errors | standard errors from `sigma^2 (J^T J)^-1`, `sigma^2 = SSR / (2 N - P)` |
//!
//! The lens model is [`crate::camera::Distortion`] (OpenCV's and the
//! toolbox's `k1, k2, p1, p2, k3`), the same parameterisation the ray fit of
//! [`crate::lens_fit`] uses.

use crate::camera::{CameraModel, Distortion, lens_jacobian};
use glam::DVec3;
use nalgebra::{DMatrix, DVector, Matrix3, Rotation3, SMatrix, Vector3};

/// Everything that can go wrong in a calibration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ZhangError {
    /// Zhang's closed form needs at least three views of the board.
    #[error("a calibration needs at least {need} views of the board; got {got}")]
    TooFewViews { got: usize, need: usize },
    /// A view with a number of corners other than the board's.
    #[error("view {view}: {got} corners; the board has {expected}")]
    CornerCount { view: usize, got: usize, expected: usize },
    /// A view with a corner that is not finite.
    #[error("view {view}: corner {corner} is not finite")]
    NonFinite { view: usize, corner: usize },
    /// A board geometry or image size that describes no board or image.
    #[error("invalid board or image: {0}")]
    Input(String),
    /// The views do not determine the intrinsics (parallel boards, a
    /// homography or closed form without solution).
    #[error("degenerate views: {0}")]
    Degenerate(String),
    /// The refined model is no camera ([`CameraModel::validate`]).
    #[error("the fitted lens is no camera: {0}")]
    InvalidLens(String),
}

/// Result of this module.
pub type Result<T> = std::result::Result<T, ZhangError>;

/// Views a calibration needs at least.
pub const MIN_VIEWS: usize = 3;

/// A planar checkerboard: `inner = (nx, ny)` inner corners, squares of
/// `square_m` metres (the corner `(i, j)` at `(i s, j s, 0)` in the board
/// frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoardGeometry {
    pub inner: (usize, usize),
    pub square_m: f64,
}

impl BoardGeometry {
    /// The board points in corner order (index `j nx + i`), metres, `z = 0`.
    pub fn object_points(&self) -> Vec<DVec3> {
        let (nx, ny) = self.inner;
        (0..nx * ny).map(|k| DVec3::new((k % nx) as f64 * self.square_m, (k / nx) as f64 * self.square_m, 0.0)).collect()
    }

    /// Number of corners.
    pub fn corners(&self) -> usize {
        self.inner.0 * self.inner.1
    }
}

/// Which lens terms beyond `fx, fy, cx, cy, k1, k2` are fitted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationOptions {
    /// Fit the sixth-order radial `k3` (else 0).
    pub k3: bool,
    /// Fit the tangential `p1, p2` (else 0).
    pub tangential: bool,
    /// Levenberg-Marquardt iterations at most.
    pub max_iterations: usize,
}

impl Default for CalibrationOptions {
    fn default() -> Self {
        CalibrationOptions { k3: false, tangential: false, max_iterations: 200 }
    }
}

/// A board's pose: camera-frame point `= R p + t` of board point `p`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoardPose {
    /// Rotation as axis times angle (rad).
    pub rotation: DVec3,
    /// Translation, m (the board's corner `(0, 0)` in the camera frame).
    pub translation: DVec3,
}

impl BoardPose {
    /// The camera-frame point of board point `p`.
    pub fn transform(&self, p: DVec3) -> DVec3 {
        let r = rotation(&[self.rotation.x, self.rotation.y, self.rotation.z]);
        let q = r * Vector3::new(p.x, p.y, p.z);
        DVec3::new(q.x, q.y, q.z) + self.translation
    }

    /// The board's normal (its `z` axis) in the camera frame.
    pub fn normal(&self) -> DVec3 {
        self.transform(DVec3::Z) - self.translation
    }
}

/// Standard errors of the intrinsics (same units as the parameters; 0 for
/// a term that is not fitted).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct IntrinsicErrors {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub k1: f64,
    pub k2: f64,
    pub k3: f64,
    pub p1: f64,
    pub p2: f64,
}

/// What [`calibrate`] gives.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// The refined camera.
    pub camera: CameraModel,
    /// Zhang's closed form (no distortion): the refinement's start.
    pub closed_form: CameraModel,
    /// Each view's board pose.
    pub poses: Vec<BoardPose>,
    /// rms reprojection error over every corner, px (both axes: the square
    /// root of the mean squared distance).
    pub rms_px: f64,
    /// rms reprojection error per view, px.
    pub view_rms_px: Vec<f64>,
    /// Standard errors of the intrinsics.
    pub std_errors: IntrinsicErrors,
    /// Levenberg-Marquardt iterations taken.
    pub iterations: usize,
}

/// Calibrates a `width x height` camera from the corners of `board` seen
/// in `views` (module docs).
pub fn calibrate(
    views: &[Vec<(f64, f64)>],
    board: &BoardGeometry,
    width: usize,
    height: usize,
    opts: &CalibrationOptions,
) -> Result<Calibration> {
    let (nx, ny) = board.inner;
    if nx < 2 || ny < 2 || !(board.square_m.is_finite() && board.square_m > 0.0) || width == 0 || height == 0 {
        return Err(ZhangError::Input(format!(
            "board of {nx} x {ny} inner corners of {} m, image {width} x {height}: at least 2 x 2 corners, a positive square, a non-empty image",
            board.square_m
        )));
    }
    if views.len() < MIN_VIEWS {
        return Err(ZhangError::TooFewViews { got: views.len(), need: MIN_VIEWS });
    }
    for (v, pts) in views.iter().enumerate() {
        if pts.len() != board.corners() {
            return Err(ZhangError::CornerCount { view: v, got: pts.len(), expected: board.corners() });
        }
        if let Some(k) = pts.iter().position(|p| !(p.0.is_finite() && p.1.is_finite())) {
            return Err(ZhangError::NonFinite { view: v, corner: k });
        }
    }
    let obj = board.object_points();
    let planar: Vec<(f64, f64)> = obj.iter().map(|p| (p.x, p.y)).collect();
    let homs = views.iter().enumerate().map(|(v, pts)| homography(&planar, pts, v)).collect::<Result<Vec<_>>>()?;
    let k = closed_form(&homs, width, height)?;
    let closed =
        CameraModel { width, height, fx: k[(0, 0)], fy: k[(1, 1)], cx: k[(0, 2)], cy: k[(1, 2)], distortion: Distortion::default() };
    let kinv = k.try_inverse().ok_or_else(|| ZhangError::Degenerate("the closed form's K has no inverse".into()))?;
    let mut poses: Vec<[f64; 6]> = homs.iter().map(|h| pose_from_homography(&kinv, h)).collect();
    let mut intr = [closed.fx, closed.fy, closed.cx, closed.cy, 0.0, 0.0, 0.0, 0.0, 0.0];
    let problem = Problem { obj: &obj, views, free: free_mask(opts) };
    if let Some((k1, k2)) = radial_start(&problem, &intr, &poses)
        && problem.cost(&with_radial(&intr, k1, k2), &poses) < problem.cost(&intr, &poses)
    {
        intr = with_radial(&intr, k1, k2);
    }
    let iterations = problem.levenberg_marquardt(&mut intr, &mut poses, opts.max_iterations);
    let camera = to_camera(&intr, width, height);
    camera.validate().map_err(|e| ZhangError::InvalidLens(e.to_string()))?;
    let mut view_rms_px = Vec::with_capacity(views.len());
    let (mut total, mut n) = (0.0, 0usize);
    for (v, pts) in views.iter().enumerate() {
        let mut s = 0.0;
        for (p, o) in obj.iter().zip(pts) {
            let (u, w) = project(&intr, &poses[v], *p);
            s += (u - o.0).powi(2) + (w - o.1).powi(2);
        }
        view_rms_px.push((s / pts.len() as f64).sqrt());
        total += s;
        n += pts.len();
    }
    let std_errors = problem.std_errors(&intr, &poses);
    Ok(Calibration {
        camera,
        closed_form: closed,
        poses: poses
            .iter()
            .map(|p| BoardPose { rotation: DVec3::new(p[0], p[1], p[2]), translation: DVec3::new(p[3], p[4], p[5]) })
            .collect(),
        rms_px: (total / n as f64).sqrt(),
        view_rms_px,
        std_errors,
        iterations,
    })
}

const INTRINSICS: usize = 9;

fn free_mask(opts: &CalibrationOptions) -> [bool; INTRINSICS] {
    [true, true, true, true, true, true, opts.k3, opts.tangential, opts.tangential]
}

fn with_radial(intr: &[f64; INTRINSICS], k1: f64, k2: f64) -> [f64; INTRINSICS] {
    let mut p = *intr;
    p[4] = k1;
    p[5] = k2;
    p
}

fn to_camera(p: &[f64; INTRINSICS], width: usize, height: usize) -> CameraModel {
    CameraModel {
        width,
        height,
        fx: p[0],
        fy: p[1],
        cx: p[2],
        cy: p[3],
        distortion: Distortion { k1: p[4], k2: p[5], k3: p[6], p1: p[7], p2: p[8] },
    }
}

fn rotation(w: &[f64]) -> Matrix3<f64> {
    *Rotation3::new(Vector3::new(w[0], w[1], w[2])).matrix()
}

/// Image point of board point `p` through intrinsics `intr` and pose
/// `pose` (axis-angle, translation).
fn project(intr: &[f64; INTRINSICS], pose: &[f64; 6], p: DVec3) -> (f64, f64) {
    let q = rotation(&pose[..3]) * Vector3::new(p.x, p.y, p.z) + Vector3::new(pose[3], pose[4], pose[5]);
    let d = Distortion { k1: intr[4], k2: intr[5], k3: intr[6], p1: intr[7], p2: intr[8] };
    let (xd, yd) = d.distort(q.x / q.z, q.y / q.z);
    (intr[0] * xd + intr[2], intr[1] * yd + intr[3])
}

/// Centroid to the origin, mean distance sqrt(2) (Hartley).
fn normaliser(pts: &[(f64, f64)]) -> Matrix3<f64> {
    let n = pts.len() as f64;
    let (mx, my) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
    let md = pts.iter().map(|p| (p.0 - mx).hypot(p.1 - my)).sum::<f64>() / n;
    let s = if md > 0.0 { std::f64::consts::SQRT_2 / md } else { 1.0 };
    Matrix3::new(s, 0.0, -s * mx, 0.0, s, -s * my, 0.0, 0.0, 1.0)
}

fn apply(t: &Matrix3<f64>, p: (f64, f64)) -> (f64, f64) {
    let q = t * Vector3::new(p.0, p.1, 1.0);
    (q.x / q.z, q.y / q.z)
}

/// The homography from board plane points to image points (normalised
/// DLT), scaled to unit Frobenius norm.
fn homography(obj: &[(f64, f64)], img: &[(f64, f64)], view: usize) -> Result<Matrix3<f64>> {
    let (to, ti) = (normaliser(obj), normaliser(img));
    let mut ata = SMatrix::<f64, 9, 9>::zeros();
    for (o, i) in obj.iter().zip(img) {
        let (x, y) = apply(&to, *o);
        let (u, v) = apply(&ti, *i);
        let r1 = SMatrix::<f64, 9, 1>::from_column_slice(&[x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, -u]);
        let r2 = SMatrix::<f64, 9, 1>::from_column_slice(&[0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y, -v]);
        ata += r1 * r1.transpose() + r2 * r2.transpose();
    }
    let eig = ata.symmetric_eigen();
    let (kmin, _) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .ok_or_else(|| ZhangError::Degenerate(format!("view {view}: no homography")))?;
    let h = eig.eigenvectors.column(kmin);
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let tinv = ti.try_inverse().ok_or_else(|| ZhangError::Degenerate(format!("view {view}: corners at one point")))?;
    let hm = tinv * hn * to;
    let norm = hm.norm();
    if !(norm.is_finite() && norm > 0.0) {
        return Err(ZhangError::Degenerate(format!("view {view}: no homography")));
    }
    Ok(hm / norm)
}

/// Zhang's closed form for `K` from the homographies; image coordinates
/// are scaled by `2 / max(width, height)` about the image centre first (the
/// linear system is badly conditioned in pixels).
fn closed_form(homs: &[Matrix3<f64>], width: usize, height: usize) -> Result<Matrix3<f64>> {
    let s = 2.0 / width.max(height) as f64;
    let (c0, c1) = (0.5 * width as f64, 0.5 * height as f64);
    let n = Matrix3::new(s, 0.0, -s * c0, 0.0, s, -s * c1, 0.0, 0.0, 1.0);
    let mut vtv = SMatrix::<f64, 6, 6>::zeros();
    for h in homs {
        let hp = n * h;
        let hp = hp / hp.norm();
        let v = |i: usize, j: usize| {
            let (a, b) = (hp.column(i), hp.column(j));
            SMatrix::<f64, 6, 1>::from_column_slice(&[
                a[0] * b[0],
                a[0] * b[1] + a[1] * b[0],
                a[1] * b[1],
                a[2] * b[0] + a[0] * b[2],
                a[2] * b[1] + a[1] * b[2],
                a[2] * b[2],
            ])
        };
        let v12 = v(0, 1);
        let d = v(0, 0) - v(1, 1);
        vtv += v12 * v12.transpose() + d * d.transpose();
    }
    let eig = vtv.symmetric_eigen();
    let (kmin, _) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .ok_or_else(|| ZhangError::Degenerate("no closed form".into()))?;
    let mut b = eig.eigenvectors.column(kmin).into_owned();
    if b[0] < 0.0 {
        b = -b;
    }
    let (b11, b12, b22, b13, b23, b33) = (b[0], b[1], b[2], b[3], b[4], b[5]);
    let den = b11 * b22 - b12 * b12;
    let fail = || {
        ZhangError::Degenerate("the views do not determine the intrinsics (closed form has no positive solution; boards parallel?)".into())
    };
    if !(den > 0.0 && b11 > 0.0) {
        return Err(fail());
    }
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    let alpha2 = lambda / b11;
    let beta2 = lambda * b11 / den;
    if !(alpha2 > 0.0 && beta2 > 0.0) {
        return Err(fail());
    }
    let (alpha, beta) = (alpha2.sqrt(), beta2.sqrt());
    let gamma = -b12 * alpha * alpha * beta / lambda;
    let u0 = gamma * v0 / beta - b13 * alpha * alpha / lambda;
    // Back to pixels: K = N^-1 K'.
    let (fx, fy, cx, cy) = (alpha / s, beta / s, u0 / s + c0, v0 / s + c1);
    if !(fx.is_finite() && fy.is_finite() && cx.is_finite() && cy.is_finite()) {
        return Err(fail());
    }
    Ok(Matrix3::new(fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0))
}

/// A view's pose from its homography: `[r1 r2 t] = K^-1 H / |K^-1 h1|`,
/// the board in front of the camera, the rotation made orthonormal.
fn pose_from_homography(kinv: &Matrix3<f64>, h: &Matrix3<f64>) -> [f64; 6] {
    let m = kinv * h;
    let mut lambda = 1.0 / m.column(0).norm();
    if m[(2, 2)] * lambda < 0.0 {
        lambda = -lambda;
    }
    let r1: Vector3<f64> = m.column(0) * lambda;
    let r2: Vector3<f64> = m.column(1) * lambda;
    let t: Vector3<f64> = m.column(2) * lambda;
    let r = Matrix3::from_columns(&[r1, r2, r1.cross(&r2)]);
    let svd = r.svd(true, true);
    let rot = match (svd.u, svd.v_t) {
        (Some(u), Some(vt)) => {
            let mut q = u * vt;
            if q.determinant() < 0.0 {
                let mut u2 = u;
                u2.column_mut(2).neg_mut();
                q = u2 * vt;
            }
            q
        }
        _ => Matrix3::identity(),
    };
    let w = Rotation3::from_matrix_unchecked(rot).scaled_axis();
    [w.x, w.y, w.z, t.x, t.y, t.z]
}

struct Problem<'a> {
    obj: &'a [DVec3],
    views: &'a [Vec<(f64, f64)>],
    free: [bool; INTRINSICS],
}

impl Problem<'_> {
    fn cost(&self, intr: &[f64; INTRINSICS], poses: &[[f64; 6]]) -> f64 {
        let mut c = 0.0;
        for (v, pts) in self.views.iter().enumerate() {
            for (p, o) in self.obj.iter().zip(pts) {
                let (u, w) = project(intr, &poses[v], *p);
                c += (u - o.0).powi(2) + (w - o.1).powi(2);
            }
        }
        if c.is_finite() { c } else { f64::INFINITY }
    }

    fn parameters(&self) -> usize {
        INTRINSICS + 6 * self.views.len()
    }

    /// `J^T J`, `J^T e` and the cost.
    fn normal_equations(&self, intr: &[f64; INTRINSICS], poses: &[[f64; 6]]) -> (DMatrix<f64>, DVector<f64>, f64) {
        let m = self.parameters();
        let mut jtj = DMatrix::<f64>::zeros(m, m);
        let mut jte = DVector::<f64>::zeros(m);
        let mut cost = 0.0;
        let (fx, fy, cx, cy) = (intr[0], intr[1], intr[2], intr[3]);
        let (k1, k2, k3, p1, p2) = (intr[4], intr[5], intr[6], intr[7], intr[8]);
        let d = Distortion { k1, k2, k3, p1, p2 };
        const L: usize = INTRINSICS + 6;
        for (v, pts) in self.views.iter().enumerate() {
            let pose = &poses[v];
            let rot = rotation(&pose[..3]);
            let t = Vector3::new(pose[3], pose[4], pose[5]);
            // Rotations a central difference away, per axis.
            let h = 1e-7;
            let rots: Vec<(Matrix3<f64>, Matrix3<f64>)> = (0..3)
                .map(|a| {
                    let (mut wp, mut wm) = ([pose[0], pose[1], pose[2]], [pose[0], pose[1], pose[2]]);
                    wp[a] += h;
                    wm[a] -= h;
                    (rotation(&wp), rotation(&wm))
                })
                .collect();
            let (mut block, mut grad) = (SMatrix::<f64, L, L>::zeros(), SMatrix::<f64, L, 1>::zeros());
            for (p, o) in self.obj.iter().zip(pts) {
                let pv = Vector3::new(p.x, p.y, p.z);
                let q = rot * pv + t;
                if q.z <= 0.0 {
                    continue;
                }
                let (x, y) = (q.x / q.z, q.y / q.z);
                let (xd, yd) = d.distort(x, y);
                let eu = fx * xd + cx - o.0;
                let ev = fy * yd + cy - o.1;
                if !(eu.is_finite() && ev.is_finite()) {
                    continue;
                }
                let (dxx, dxy, dyy) = d.jacobian(x, y);
                // d(u, v) / dq through x = qx / qz, y = qy / qz.
                let iz = 1.0 / q.z;
                let dx_q = [iz, 0.0, -x * iz];
                let dy_q = [0.0, iz, -y * iz];
                let du_q: [f64; 3] = std::array::from_fn(|k| fx * (dxx * dx_q[k] + dxy * dy_q[k]));
                let dv_q: [f64; 3] = std::array::from_fn(|k| fy * (dxy * dx_q[k] + dyy * dy_q[k]));
                let mut ju = SMatrix::<f64, L, 1>::zeros();
                let mut jv = SMatrix::<f64, L, 1>::zeros();
                let (lu, lv) = lens_jacobian(fx, fy, x, y, xd, yd);
                ju.as_mut_slice()[..INTRINSICS].copy_from_slice(&lu);
                jv.as_mut_slice()[..INTRINSICS].copy_from_slice(&lv);
                for a in 0..3 {
                    let dq = (rots[a].0 * pv - rots[a].1 * pv) / (2.0 * h);
                    ju[INTRINSICS + a] = du_q[0] * dq.x + du_q[1] * dq.y + du_q[2] * dq.z;
                    jv[INTRINSICS + a] = dv_q[0] * dq.x + dv_q[1] * dq.y + dv_q[2] * dq.z;
                    ju[INTRINSICS + 3 + a] = du_q[a];
                    jv[INTRINSICS + 3 + a] = dv_q[a];
                }
                for k in 0..INTRINSICS {
                    if !self.free[k] {
                        ju[k] = 0.0;
                        jv[k] = 0.0;
                    }
                }
                block += ju * ju.transpose() + jv * jv.transpose();
                grad += eu * ju + ev * jv;
                cost += eu * eu + ev * ev;
            }
            // Scatter the view's block: intrinsics at 0.., its pose at
            // 9 + 6 v...
            let index = |k: usize| if k < INTRINSICS { k } else { INTRINSICS + 6 * v + (k - INTRINSICS) };
            for a in 0..L {
                jte[index(a)] += grad[a];
                for b in 0..L {
                    jtj[(index(a), index(b))] += block[(a, b)];
                }
            }
        }
        (jtj, jte, cost)
    }

    fn free_parameter(&self, k: usize) -> bool {
        k >= INTRINSICS || self.free[k]
    }

    /// `J^T J` with the fixed terms' rows and columns made identity.
    fn fixed_to_identity(&self, a: &mut DMatrix<f64>) {
        for k in 0..INTRINSICS {
            if !self.free[k] {
                a.row_mut(k).fill(0.0);
                a.column_mut(k).fill(0.0);
                a[(k, k)] = 1.0;
            }
        }
    }

    fn unpack(&self, x: &DVector<f64>) -> ([f64; INTRINSICS], Vec<[f64; 6]>) {
        let intr = std::array::from_fn(|k| x[k]);
        let poses = (0..self.views.len()).map(|v| std::array::from_fn(|k| x[INTRINSICS + 6 * v + k])).collect();
        (intr, poses)
    }

    fn pack(&self, intr: &[f64; INTRINSICS], poses: &[[f64; 6]]) -> DVector<f64> {
        let mut x = DVector::<f64>::zeros(self.parameters());
        x.as_mut_slice()[..INTRINSICS].copy_from_slice(intr);
        for (v, p) in poses.iter().enumerate() {
            x.as_mut_slice()[INTRINSICS + 6 * v..INTRINSICS + 6 * v + 6].copy_from_slice(p);
        }
        x
    }

    /// Levenberg-Marquardt in place; returns the iterations taken.
    fn levenberg_marquardt(&self, intr: &mut [f64; INTRINSICS], poses: &mut [[f64; 6]], max_iterations: usize) -> usize {
        let mut x = self.pack(intr, poses);
        let mut lambda = 1e-3;
        let (mut jtj, mut jte, mut c) = self.normal_equations(intr, poses);
        let mut it = 0;
        while it < max_iterations {
            it += 1;
            let mut a = jtj.clone();
            for k in 0..a.nrows() {
                if self.free_parameter(k) {
                    a[(k, k)] += lambda * jtj[(k, k)].max(1e-12);
                }
            }
            self.fixed_to_identity(&mut a);
            let mut g = -jte.clone();
            for k in 0..INTRINSICS {
                if !self.free[k] {
                    g[k] = 0.0;
                }
            }
            let Some(step) = a.clone().cholesky().map(|ch| ch.solve(&g)).or_else(|| a.lu().solve(&g)) else {
                lambda *= 10.0;
                if lambda > 1e12 {
                    break;
                }
                continue;
            };
            let xq = &x + step;
            let (qi, qp) = self.unpack(&xq);
            let cq = self.cost(&qi, &qp);
            if cq < c {
                let gain = (c - cq) / c.max(f64::MIN_POSITIVE);
                x = xq;
                *intr = qi;
                poses.copy_from_slice(&qp);
                (jtj, jte, c) = self.normal_equations(intr, poses);
                lambda = (lambda / 3.0).max(1e-12);
                // A relative decrease below 1e-12 is the rounding of the sum.
                if gain < 1e-12 {
                    break;
                }
            } else {
                lambda *= 4.0;
                if lambda > 1e12 {
                    break;
                }
            }
        }
        it
    }

    /// Standard errors of the intrinsics from `sigma^2 (J^T J)^-1`.
    fn std_errors(&self, intr: &[f64; INTRINSICS], poses: &[[f64; 6]]) -> IntrinsicErrors {
        let (mut jtj, _, c) = self.normal_equations(intr, poses);
        self.fixed_to_identity(&mut jtj);
        let free = (0..self.parameters()).filter(|&k| self.free_parameter(k)).count();
        let residuals = 2 * self.obj.len() * self.views.len();
        let sigma2 = if residuals > free { c / (residuals - free) as f64 } else { f64::NAN };
        let Some(cov) = jtj.try_inverse() else {
            return IntrinsicErrors {
                fx: f64::NAN,
                fy: f64::NAN,
                cx: f64::NAN,
                cy: f64::NAN,
                k1: f64::NAN,
                k2: f64::NAN,
                k3: f64::NAN,
                p1: f64::NAN,
                p2: f64::NAN,
            };
        };
        let se = |k: usize| if self.free[k] { (sigma2 * cov[(k, k)]).max(0.0).sqrt() } else { 0.0 };
        IntrinsicErrors { fx: se(0), fy: se(1), cx: se(2), cy: se(3), k1: se(4), k2: se(5), k3: se(6), p1: se(7), p2: se(8) }
    }
}

/// Zhang's linear estimate of `k1, k2` given the intrinsics and poses:
/// `(u - cx) (k1 r^2 + k2 r^4) = u_obs - u` per axis.
fn radial_start(problem: &Problem, intr: &[f64; INTRINSICS], poses: &[[f64; 6]]) -> Option<(f64, f64)> {
    let mut a = SMatrix::<f64, 2, 2>::zeros();
    let mut b = SMatrix::<f64, 2, 1>::zeros();
    for (v, pts) in problem.views.iter().enumerate() {
        let rot = rotation(&poses[v][..3]);
        let t = Vector3::new(poses[v][3], poses[v][4], poses[v][5]);
        for (p, o) in problem.obj.iter().zip(pts) {
            let q = rot * Vector3::new(p.x, p.y, p.z) + t;
            if q.z <= 0.0 {
                continue;
            }
            let (x, y) = (q.x / q.z, q.y / q.z);
            let r2 = x * x + y * y;
            let (u, w) = (intr[0] * x + intr[2], intr[1] * y + intr[3]);
            for (d, e) in [(u - intr[2], o.0 - u), (w - intr[3], o.1 - w)] {
                let row = SMatrix::<f64, 2, 1>::new(d * r2, d * r2 * r2);
                a += row * row.transpose();
                b += e * row;
            }
        }
    }
    let k = a.cholesky()?.solve(&b);
    (k[0].is_finite() && k[1].is_finite()).then_some((k[0], k[1]))
}
