//! Landmark tracking and approach speed (the pipe-navigation paper section 3.3).
//!
//! Each detection of a frame is associated with the nearest live track in
//! `(h, theta)`, provided its difference from the track's predicted
//! position is within both gates (10 cm, 23 degrees); `r` is not used, as
//! in the seed. The seed compares with the track's last detection
//! (`TrackingConfig::predict = false`); by default the prediction is h
//! extrapolated along the least-squares line of h over time of the track's
//! recent detections, and the circular mean of their thetas, so that the
//! gates bound one detection's noise rather than that noise twice plus
//! the motion since the last detection (see [`Tracker::predict`]).
//! Pairs are taken greedily in order of normalised distance
//! `(dh / gate_h)^2 + (dtheta / gate_theta)^2`, each track and detection at
//! most once. A detection left over starts a track. A track missing from
//! more than `max_missed_frames` frames in a row ends. A track is confirmed
//! once it holds `confirm_frames` detections (consecutive but for tolerated
//! single-frame drop-outs). Its approach speed is minus the slope of the
//! least-squares line of distance over time.

use crate::config::TrackingConfig;
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

/// One detection in a track.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackPoint {
    pub index: usize,
    pub time_s: f64,
    pub distance_m: f64,
    pub theta_rad: f64,
}

/// Which side of the pipe a landmark is on, by its theta (pipe frame: 0
/// left, pi/2 up, pi right, 3 pi/2 down): the quadrant of 90 degrees
/// centred on each direction. The pipe-navigation paper (section 5.2) only
/// split left from right; an opening straight up is `Top` here, not
/// `Right`. A theta on a quadrant boundary (45, 135, ... degrees) goes to
/// the side rounding puts it in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    Left,
    Right,
    Top,
    Bottom,
}

impl Side {
    /// The side of theta (radians, any range).
    pub fn of_theta(theta: f64) -> Side {
        // Quadrant index of theta + 45 degrees: 0 left, 1 top, 2 right, 3 bottom.
        let q = ((theta + std::f64::consts::FRAC_PI_4).rem_euclid(TAU) / std::f64::consts::FRAC_PI_2) as usize;
        match q {
            0 => Side::Left,
            1 => Side::Top,
            2 => Side::Right,
            _ => Side::Bottom,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
            Side::Top => "top",
            Side::Bottom => "bottom",
        }
    }
}

/// A track as written to `tracks.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Track {
    pub track_id: usize,
    pub side: Side,
    pub confirmed: bool,
    pub frames: Vec<TrackPoint>,
    /// Approach speed (m/s, positive when closing in); `None` with fewer
    /// than two detections at distinct times.
    pub speed_mps: Option<f64>,
}

/// Signed difference of two angles, in (-pi, pi].
pub fn angle_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(TAU);
    if d > PI { d - TAU } else { d }
}

/// Least-squares slope of `y` over `x`; `None` if `x` does not vary.
pub fn regression_slope(xy: impl Iterator<Item = (f64, f64)> + Clone) -> Option<f64> {
    regression_line(xy).map(|(slope, _, _)| slope)
}

/// Least-squares line of `y` over `x` as `(slope, mean x, mean y)`; `None`
/// if `x` does not vary.
fn regression_line(xy: impl Iterator<Item = (f64, f64)> + Clone) -> Option<(f64, f64, f64)> {
    let n = xy.clone().count() as f64;
    if n < 2.0 {
        return None;
    }
    let (sx, sy) = xy.clone().fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    let (mx, my) = (sx / n, sy / n);
    let (sxy, sxx) = xy.fold((0.0, 0.0), |(a, b), (x, y)| (a + (x - mx) * (y - my), b + (x - mx) * (x - mx)));
    (sxx > 0.0).then(|| (sxy / sxx, mx, my))
}

#[derive(Debug, Clone)]
struct Live {
    id: usize,
    points: Vec<TrackPoint>,
    missed: usize,
    alive: bool,
}

/// The tracker's state across frames.
#[derive(Debug, Clone)]
pub struct Tracker {
    cfg: TrackingConfig,
    tracks: Vec<Live>,
}

impl Tracker {
    pub fn new(cfg: TrackingConfig) -> Self {
        Tracker { cfg, tracks: Vec::new() }
    }

    /// Where track `t` is expected at `time_s`: `(h, theta)`. Without
    /// prediction, its last detection. With it, over the last
    /// `prediction_window_frames` detections: h on their least-squares line
    /// of h over time (the last h when their times do not vary), theta
    /// their circular mean.
    fn predict(&self, t: &Live, time_s: f64) -> Option<(f64, f64)> {
        let last = t.points.last()?;
        if !self.cfg.predict {
            return Some((last.distance_m, last.theta_rad));
        }
        let n = t.points.len().min(self.cfg.prediction_window_frames);
        let w = &t.points[t.points.len() - n..];
        let h = match regression_line(w.iter().map(|p| (p.time_s, p.distance_m))) {
            Some((slope, mx, my)) => my + slope * (time_s - mx),
            None => last.distance_m,
        };
        let (s, c) = w.iter().fold((0.0, 0.0), |(s, c), p| (s + p.theta_rad.sin(), c + p.theta_rad.cos()));
        let theta = if s == 0.0 && c == 0.0 { last.theta_rad } else { s.atan2(c) };
        Some((h, theta))
    }

    /// Feeds one frame's detections `(distance_m, theta_rad)`; returns the
    /// track id each was given.
    pub fn update(&mut self, index: usize, time_s: f64, dets: &[(f64, f64)]) -> Vec<usize> {
        let gh = self.cfg.gate_distance_m;
        let ga = self.cfg.gate_angle_deg.to_radians();
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (ti, t) in self.tracks.iter().enumerate() {
            if !t.alive {
                continue;
            }
            let Some((ph, pth)) = self.predict(t, time_s) else { continue };
            for (di, &(h, th)) in dets.iter().enumerate() {
                let dh = h - ph;
                let da = angle_diff(th, pth);
                if dh.abs() <= gh && da.abs() <= ga {
                    pairs.push(((dh / gh).powi(2) + (da / ga).powi(2), ti, di));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut track_used = vec![false; self.tracks.len()];
        let mut assigned: Vec<Option<usize>> = vec![None; dets.len()];
        for (_, ti, di) in pairs {
            if track_used[ti] || assigned[di].is_some() {
                continue;
            }
            track_used[ti] = true;
            assigned[di] = Some(ti);
        }
        for (ti, t) in self.tracks.iter_mut().enumerate() {
            if t.alive && !track_used[ti] {
                t.missed += 1;
                if t.missed > self.cfg.max_missed_frames {
                    t.alive = false;
                }
            }
        }
        let mut ids = Vec::with_capacity(dets.len());
        for (di, &(h, th)) in dets.iter().enumerate() {
            let p = TrackPoint { index, time_s, distance_m: h, theta_rad: th };
            let ti = match assigned[di] {
                Some(ti) => ti,
                None => {
                    self.tracks.push(Live { id: self.tracks.len(), points: Vec::new(), missed: 0, alive: true });
                    self.tracks.len() - 1
                }
            };
            let t = &mut self.tracks[ti];
            t.points.push(p);
            t.missed = 0;
            ids.push(t.id);
        }
        ids
    }

    /// Whether track `track_id` is confirmed as of the last update (holds
    /// `confirm_frames` detections); false for an unknown id.
    pub fn is_confirmed(&self, track_id: usize) -> bool {
        self.tracks.iter().find(|t| t.id == track_id).is_some_and(|t| t.points.len() >= self.cfg.confirm_frames)
    }

    /// All tracks so far, confirmed or not.
    pub fn tracks(&self) -> Vec<Track> {
        self.tracks
            .iter()
            .map(|t| {
                let (s, c) = t.points.iter().fold((0.0, 0.0), |(s, c), p| (s + p.theta_rad.sin(), c + p.theta_rad.cos()));
                Track {
                    track_id: t.id,
                    side: Side::of_theta(s.atan2(c)),
                    confirmed: t.points.len() >= self.cfg.confirm_frames,
                    frames: t.points.clone(),
                    speed_mps: regression_slope(t.points.iter().map(|p| (p.time_s, p.distance_m))).map(|s| -s),
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn side_is_the_quadrant_of_theta() {
        // Theta 0 left, pi/2 up, pi right, 3 pi/2 down; quadrants of 90
        // degrees centred on each (boundaries themselves are left to rounding).
        let cases = [
            (0.0, Side::Left),
            (44.9, Side::Left),
            (45.1, Side::Top),
            (90.0, Side::Top),
            (134.9, Side::Top),
            (135.1, Side::Right),
            (180.0, Side::Right),
            (225.0, Side::Bottom),
            (270.0, Side::Bottom),
            (314.9, Side::Bottom),
            (315.1, Side::Left),
            (359.9, Side::Left),
            (-90.0, Side::Bottom),
            (450.0, Side::Top),
        ];
        for (deg, side) in cases {
            assert_eq!(Side::of_theta(f64::to_radians(deg)), side, "{deg} degrees");
        }
    }

    #[test]
    fn angle_diff_wraps() {
        assert!((angle_diff(0.1, TAU - 0.1) - 0.2).abs() < 1e-12);
        assert!((angle_diff(TAU - 0.1, 0.1) + 0.2).abs() < 1e-12);
    }

    #[test]
    fn two_landmarks_with_dropouts_and_clutter() {
        // A left opening (theta 0.3) and a right one (theta 2.9) approached
        // at 0.3 m/s, 25 frames/s (1.2 cm per frame), 2 mm detection noise,
        // every 7th frame of the left and every 5th of the right dropped,
        // plus a spurious detection every 10th frame far from both.
        for seed in 0..20u64 {
            let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
            let mut tr = Tracker::new(TrackingConfig::default());
            let v = 0.3;
            for f in 0..60usize {
                let t = f as f64 / 25.0;
                let mut dets = Vec::new();
                if f % 7 != 3 {
                    dets.push((1.5 - v * t + rng.random_range(-0.002..0.002), 0.3));
                }
                if f % 5 != 2 {
                    dets.push((1.3 - v * t + rng.random_range(-0.002..0.002), 2.9));
                }
                if f % 10 == 9 {
                    dets.push((rng.random_range(0.5..2.0), rng.random_range(4.0..5.5)));
                }
                tr.update(f, t, &dets);
            }
            let tracks = tr.tracks();
            let confirmed: Vec<_> = tracks.iter().filter(|t| t.confirmed).collect();
            assert_eq!(confirmed.len(), 2, "seed {seed}: {tracks:?}");
            let left = confirmed.iter().find(|t| t.side == Side::Left).unwrap();
            let right = confirmed.iter().find(|t| t.side == Side::Right).unwrap();
            // All detections but the dropped ones: 60 - 9 and 60 - 12.
            assert_eq!(left.frames.len(), 51);
            assert_eq!(right.frames.len(), 48);
            // Regression over 2.4 s of +-2 mm noise: slope error well
            // under 1 %.
            for t in [left, right] {
                let s = t.speed_mps.unwrap();
                assert!((s - v).abs() < 0.01 * v, "seed {seed}: {s}");
            }
            // The clutter never reached 5 detections.
            assert!(tracks.iter().filter(|t| !t.confirmed).all(|t| t.frames.len() < 5));
        }
    }

    #[test]
    fn prediction_holds_a_track_whose_theta_jitters_beyond_the_gate() {
        // Theta steady at 3.0 rad for 4 frames, then alternating +-15
        // degrees about it: 30 degrees between consecutive detections
        // (over the 23 degree gate), at most 15 plus a few from their mean.
        // At 0.3 m/s and 10 frames/s, with a drop-out every 6th frame. (A
        // track's first two detections have no mean to be compared with:
        // the prediction cannot absorb a jump beyond the gate there.)
        let run = |predict: bool| {
            let cfg = TrackingConfig { predict, ..TrackingConfig::default() };
            let mut tr = Tracker::new(cfg);
            for f in 0..40usize {
                let t = f as f64 / 10.0;
                let jitter: f64 = if f < 4 {
                    0.0
                } else if f % 2 == 0 {
                    15.0
                } else {
                    -15.0
                };
                let th = 3.0 + jitter.to_radians();
                let dets = if f % 6 == 5 { vec![] } else { vec![(2.0 - 0.3 * t, th)] };
                tr.update(f, t, &dets);
            }
            tr.tracks()
        };
        let t = run(true);
        assert_eq!(t.len(), 1, "{t:?}");
        assert!((t[0].speed_mps.unwrap() - 0.3).abs() < 1e-9);
        // The seed's comparison with the last detection splits it.
        assert!(run(false).len() > 1);
    }

    #[test]
    fn gates_split_tracks() {
        let mut tr = Tracker::new(TrackingConfig::default());
        // A jump of 11 cm (> 10 cm gate) starts a new track; a jump of 22
        // degrees stays, one of 24 does not.
        tr.update(0, 0.0, &[(1.0, 1.0)]);
        tr.update(1, 0.1, &[(0.89, 1.0)]);
        tr.update(2, 0.2, &[(0.88, 1.0 + 22f64.to_radians())]);
        tr.update(3, 0.3, &[(0.87, 1.0 + 46f64.to_radians())]);
        let t = tr.tracks();
        assert_eq!(t.len(), 3);
        assert_eq!(t[0].frames.len(), 1);
        assert_eq!(t[1].frames.len(), 2);
        assert_eq!(t[2].frames.len(), 1);
    }

    #[test]
    fn two_missed_frames_end_a_track_and_four_do_not_confirm() {
        let mut tr = Tracker::new(TrackingConfig::default());
        for f in 0..4 {
            tr.update(f, f as f64, &[(1.0 - 0.01 * f as f64, 0.5)]);
        }
        tr.update(4, 4.0, &[]);
        tr.update(5, 5.0, &[]);
        tr.update(6, 6.0, &[(0.94, 0.5)]);
        let t = tr.tracks();
        assert_eq!(t.len(), 2);
        assert!(!t[0].confirmed && t[0].frames.len() == 4);
        // One drop-out is tolerated: 4 + 1 gap + 1 = confirmed at 5 hits.
        let mut tr = Tracker::new(TrackingConfig::default());
        for f in 0..6 {
            if f != 2 {
                tr.update(f, f as f64, &[(1.0 - 0.01 * f as f64, 0.5)]);
            } else {
                tr.update(f, f as f64, &[]);
            }
        }
        let t = tr.tracks();
        assert_eq!(t.len(), 1);
        assert!(t[0].confirmed);
        assert!((t[0].speed_mps.unwrap() - 0.01).abs() < 1e-12);
    }
}
