//! Linking the broken pieces of a laser stripe (the laser-ring paper,
//! section 3, eqs. 11-12): the stripe of a real pipe is interrupted (a
//! joint, a dark patch, a point the eq. 10 fit rejects) and may pick up
//! bright spots that are not the laser ring.
//!
//! The paper joins an unconfirmed point to a line when its gradient
//! operator's response and direction agree with the line's boundary point:
//! `|grad f(x, y) - grad f(x', y')| <= T_grad` (eq. 11) and `|alpha(x, y) -
//! alpha(x', y')| <= A_alpha` (eq. 12). At a stripe's *peak* the first
//! derivative vanishes, so the operator here is the second-derivative
//! (ridge) one: the Hessian of the image at the stripe point, by central
//! differences 1 px apart on the [`Sampling`] of the extraction. Its
//! response is the ridge strength `s = -lambda_min` (> 0 on a bright
//! ridge) and its direction the ridge normal (the eigenvector of
//! `lambda_min`, an angle mod pi). Eq. 11 is applied relative to the
//! stronger point, `|s - s'| <= t_grad_rel max(s, s')`, because the
//! stripe's brightness varies with range and surface.
//!
//! Steps, on the circle of azimuths of a [`Stripe`]:
//!
//! 1. **Pieces.** Neighbouring azimuths `k`, `k + 1` whose points pass eqs.
//!    11-12 and whose radii differ by at most `max_rho_step_px` join one
//!    piece.
//! 2. **Outliers.** Pieces shorter than `min_piece_len` azimuths are
//!    dropped (isolated reflections, spots off the ring).
//! 3. **Gaps.** Between two consecutive pieces (around the circle) a gap of
//!    `1..=max_gap_steps` empty azimuths is closed when the two end points
//!    pass eqs. 11-12 and their radii differ by at most `max_rho_step_px`
//!    per step; the gap's radii are interpolated linearly in azimuth.
//!    Longer gaps stay open. With the defaults, gaps of up to
//!    [`DEFAULT_MAX_GAP_STEPS`] = 8 azimuth steps (2 deg at the 0.25 deg
//!    default step; 7 mm of wall on a 40 cm pipe) are closed.

use crate::ring::RingError;
use crate::ring::camera::OmniCamera;
use crate::ring::stripe::{LaserImage, Sampling, Stripe, StripePoint};

/// Default eq. 11 threshold, relative to the stronger ridge (assumed: the
/// ridge strength of one stripe varies slowly; a reflection's or a spot's
/// differs by a factor).
pub const DEFAULT_T_GRAD_REL: f64 = 0.5;

/// Default eq. 12 threshold (deg; assumed: the stripe's normal turns by the
/// azimuth step, 0.25 deg, except at a duct's corners).
pub const DEFAULT_A_ALPHA_DEG: f64 = 20.0;

/// Default largest radius change between neighbouring azimuths (px;
/// assumed: the 500 x 600 mm duct's stripe changes by at most 0.45 px per
/// 0.25 deg near its corners).
pub const DEFAULT_MAX_RHO_STEP_PX: f64 = 2.0;

/// Default longest gap closed (azimuth steps; assumed).
pub const DEFAULT_MAX_GAP_STEPS: usize = 8;

/// Default shortest piece kept (azimuth steps; assumed: a spot of a few
/// pixels at rho ~ 250 px covers 4-5 steps of 0.25 deg).
pub const DEFAULT_MIN_PIECE_LEN: usize = 6;

/// Settings of the linking.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkParams {
    /// Eq. 11's `T_grad`, relative to the stronger of the two ridges.
    pub t_grad_rel: f64,
    /// Eq. 12's `A_alpha` (deg).
    pub a_alpha_deg: f64,
    /// Largest radius change per azimuth step within a piece (px).
    pub max_rho_step_px: f64,
    /// Longest gap closed by interpolation (azimuth steps).
    pub max_gap_steps: usize,
    /// Shortest piece kept (azimuth steps).
    pub min_piece_len: usize,
    /// Interpolation of the image for the ridge operator.
    pub sampling: Sampling,
}

impl Default for LinkParams {
    fn default() -> Self {
        LinkParams {
            t_grad_rel: DEFAULT_T_GRAD_REL,
            a_alpha_deg: DEFAULT_A_ALPHA_DEG,
            max_rho_step_px: DEFAULT_MAX_RHO_STEP_PX,
            max_gap_steps: DEFAULT_MAX_GAP_STEPS,
            min_piece_len: DEFAULT_MIN_PIECE_LEN,
            sampling: Sampling::Bilinear,
        }
    }
}

impl LinkParams {
    /// Checks the ranges: `0 <= t_grad_rel <= 1`, `0 <= a_alpha_deg <= 90`,
    /// `max_rho_step_px > 0`, `min_piece_len >= 1`.
    pub fn validate(&self) -> Result<(), RingError> {
        let bad = |m: String| Err(RingError::Parameter(m));
        if !(0.0..=1.0).contains(&self.t_grad_rel) {
            return bad(format!("link.t_grad_rel = {} must be in [0, 1]", self.t_grad_rel));
        }
        if !(0.0..=90.0).contains(&self.a_alpha_deg) {
            return bad(format!("link.a_alpha_deg = {} must be in [0, 90]", self.a_alpha_deg));
        }
        if !(self.max_rho_step_px > 0.0 && self.max_rho_step_px.is_finite()) {
            return bad(format!("link.max_rho_step_px = {} must be finite and > 0", self.max_rho_step_px));
        }
        if self.min_piece_len == 0 {
            return bad("link.min_piece_len must be >= 1".to_string());
        }
        Ok(())
    }
}

/// A run of linked azimuths `start, start + 1, ..., start + len - 1` (mod
/// the azimuth count).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Piece {
    /// First azimuth index.
    pub start: usize,
    /// Number of azimuths.
    pub len: usize,
}

/// The linked stripe.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkedStripe {
    /// Azimuth step (rad), as in the [`Stripe`].
    pub azimuth_step_rad: f64,
    /// One entry per azimuth: kept and interpolated points.
    pub points: Vec<Option<StripePoint>>,
    /// Whether the point of an azimuth was interpolated across a gap.
    pub filled: Vec<bool>,
    /// The pieces kept (before gap closing), in azimuth order.
    pub pieces: Vec<Piece>,
    /// Points dropped as outliers (in pieces shorter than `min_piece_len`).
    pub dropped: usize,
    /// Gaps closed.
    pub gaps_closed: usize,
}

impl LinkedStripe {
    /// Number of azimuths with a point.
    pub fn found(&self) -> usize {
        self.points.iter().filter(|p| p.is_some()).count()
    }
}

/// The ridge operator at a stripe point: strength `-lambda_min` and the
/// normal's angle (rad, mod pi); `None` where the image is not a bright
/// ridge there or a sample is NaN.
pub fn ridge(image: &LaserImage, u: f64, v: f64, sampling: Sampling) -> Option<(f64, f64)> {
    let f = |du: f64, dv: f64| image.sample(u + du, v + dv, sampling);
    let c = f(0.0, 0.0);
    let fxx = f(1.0, 0.0) - 2.0 * c + f(-1.0, 0.0);
    let fyy = f(0.0, 1.0) - 2.0 * c + f(0.0, -1.0);
    let fxy = 0.25 * (f(1.0, 1.0) - f(1.0, -1.0) - f(-1.0, 1.0) + f(-1.0, -1.0));
    let mean = 0.5 * (fxx + fyy);
    let half = (0.5 * (fxx - fyy)).hypot(fxy);
    let strength = -(mean - half);
    if strength.is_nan() || strength <= 0.0 {
        return None;
    }
    // 0.5 atan2(2 fxy, fxx - fyy) is lambda_max's eigenvector; the normal is
    // perpendicular to it.
    let normal = (0.5 * (2.0 * fxy).atan2(fxx - fyy) + std::f64::consts::FRAC_PI_2).rem_euclid(std::f64::consts::PI);
    Some((strength, normal))
}

/// Eqs. 11-12 between two ridge responses.
fn agree(a: (f64, f64), b: (f64, f64), p: &LinkParams) -> bool {
    let eq11 = (a.0 - b.0).abs() <= p.t_grad_rel * a.0.max(b.0);
    let mut d = (a.1 - b.1).rem_euclid(std::f64::consts::PI);
    if d > std::f64::consts::FRAC_PI_2 {
        d = std::f64::consts::PI - d;
    }
    eq11 && d <= p.a_alpha_deg.to_radians()
}

/// Links the pieces of `stripe`, extracted from `image` with `camera`
/// (module docs).
pub fn link(camera: &OmniCamera, image: &LaserImage, stripe: &Stripe, params: &LinkParams) -> Result<LinkedStripe, RingError> {
    params.validate()?;
    let n = stripe.points.len();
    if n == 0 {
        return Err(RingError::NoStripe("the stripe has no azimuths".to_string()));
    }
    let features: Vec<Option<(f64, f64)>> = stripe.points.iter().map(|p| p.and_then(|p| ridge(image, p.u, p.v, params.sampling))).collect();
    let joins = |k: usize| -> bool {
        let k1 = (k + 1) % n;
        match (stripe.points[k], stripe.points[k1], features[k], features[k1]) {
            (Some(a), Some(b), Some(fa), Some(fb)) => {
                k1 != k && (a.rho_px - b.rho_px).abs() <= params.max_rho_step_px && agree(fa, fb, params)
            }
            _ => false,
        }
    };
    let join: Vec<bool> = (0..n).map(joins).collect();

    // Pieces: maximal circular runs of present points joined to the next.
    let mut all_pieces = Vec::new();
    if join.iter().all(|&j| j) {
        all_pieces.push(Piece { start: 0, len: n });
    } else {
        // Start just after a break so no run straddles the start.
        let s = (0..n).find(|&k| !join[(k + n - 1) % n]).unwrap_or(0);
        let mut k = 0;
        while k < n {
            let i = (s + k) % n;
            if stripe.points[i].is_none() {
                k += 1;
                continue;
            }
            let mut len = 1;
            while k + len < n && join[(s + k + len - 1) % n] {
                len += 1;
            }
            all_pieces.push(Piece { start: i, len });
            k += len;
        }
    }

    let mut points = vec![None; n];
    let mut pieces = Vec::new();
    let mut dropped = 0;
    for piece in all_pieces {
        if piece.len < params.min_piece_len {
            dropped += piece.len;
            continue;
        }
        for j in 0..piece.len {
            let i = (piece.start + j) % n;
            points[i] = stripe.points[i];
        }
        pieces.push(piece);
    }
    pieces.sort_by_key(|p| p.start);

    let mut filled = vec![false; n];
    let mut gaps_closed = 0;
    let m = pieces.len();
    for a in 0..m {
        let (pa, pb) = (pieces[a], pieces[(a + 1) % m]);
        if pa.len == n {
            break;
        }
        let end = (pa.start + pa.len - 1) % n;
        let gap = (pb.start + n - end - 1) % n;
        if gap == 0 || gap > params.max_gap_steps {
            continue;
        }
        let (Some(ea), Some(sb), Some(fa), Some(fb)) = (points[end], points[pb.start], features[end], features[pb.start]) else {
            continue;
        };
        if (ea.rho_px - sb.rho_px).abs() > params.max_rho_step_px * (gap + 1) as f64 || !agree(fa, fb, params) {
            continue;
        }
        for j in 1..=gap {
            let i = (end + j) % n;
            let t = j as f64 / (gap + 1) as f64;
            let rho = ea.rho_px + t * (sb.rho_px - ea.rho_px);
            let theta = i as f64 * stripe.azimuth_step_rad;
            let px = camera.sensor_to_pixel(-rho * theta.cos(), -rho * theta.sin());
            points[i] = Some(StripePoint { azimuth_rad: theta, rho_px: rho, u: px[0], v: px[1], peak: ea.peak + t * (sb.peak - ea.peak) });
            filled[i] = true;
        }
        gaps_closed += 1;
    }
    let linked = LinkedStripe { azimuth_step_rad: stripe.azimuth_step_rad, points, filled, pieces, dropped, gaps_closed };
    if linked.found() == 0 {
        return Err(RingError::NoStripe(format!(
            "every stripe piece is shorter than link.min_piece_len = {} ({} points dropped)",
            params.min_piece_len, dropped
        )));
    }
    Ok(linked)
}
