//! Albedo patterns on pipe walls: cracks, corrosion patches, roots and dark
//! openings, so that the texture panorama of the laser-ring profiler (the
//! laser-ring paper section 6.5: defects found in the texture panoramic
//! image) shows something, and defect detection has truth to find.
//!
//! A pattern lives on the unrolled wall of its run: coordinates `s` (m along
//! the run from its `from` node) and `c` (m around the nominal section from
//! azimuth 0, towards up; `c = R theta` on a round pipe, the perimeter
//! length on a rect duct, [`Perimeter`]). A wall point takes the albedo of
//! the last listed pattern that covers it, else its primitive's own albedo
//! ([`WallPatterns::albedo_at`]). Dents do not move patterns: they are
//! painted on the nominal wall and follow it radially.
//!
//! | kind | keys | shape |
//! |---|---|---|
//! | `crack` | `at_m`, `azimuth_deg`, `end_at_m`, `end_azimuth_deg`, `width_m`, `albedo`, optional `seed` | a line of width `width_m` from the start to the end (the shorter way around); with `seed`, a polyline of [`CRACK_SEGMENTS`] whose inner vertices are moved sideways by up to [`CRACK_JITTER`] of a segment |
//! | `corrosion` | `at_m`, `azimuth_deg`, `radius_m`, `albedo`, optional `seed` | a disc; with `seed`, its edge `radius (1 + sum_k a_k cos(k phi + p_k))`, `k` = 2..6, `sum a_k <=` [`CORROSION_EDGE`] |
//! | `roots` | `at_m`, `azimuth_deg`, `length_m`, `width_m`, `albedo`, optional `seed` (0), `branches` (4) | `branches` roots of `length_m` from the point, each of [`ROOT_SEGMENTS`] turning by up to [`ROOT_TURN_DEG`], with side roots |
//! | `dark_branch` | `at_m`, `azimuth_deg`, `width_m` (around), `length_m` (along), `albedo` | an ellipse: a lateral connection seen as a dark opening |
//! | `stains` | `at_m`, `end_at_m`, `radius_m`, `albedo`, optional `seed` (0), `count` ([`DEFAULT_STAIN_COUNT`]) | `count` discs of radius up to `radius_m` scattered uniformly over the whole wall between `at_m` and `end_at_m` (`azimuth_deg` is where the scatter's coordinate starts): the mottled surface of a used pipe, which gives the texture panorama features to match (the paper's section 4) |

use crate::deform::RunFrame;
use crate::scene::{PatternKind, PatternSpec};
use rand::{Rng, SeedableRng};
use std::f64::consts::TAU;

/// Segments of a seeded crack.
pub const CRACK_SEGMENTS: usize = 8;
/// Sideways jitter of a seeded crack's inner vertices, in segment lengths (assumed).
pub const CRACK_JITTER: f64 = 0.3;
/// Largest relative roughness of a seeded corrosion patch's edge (assumed).
pub const CORROSION_EDGE: f64 = 0.3;
/// Segments of one root.
pub const ROOT_SEGMENTS: usize = 6;
/// Largest turn between a root's segments (assumed).
pub const ROOT_TURN_DEG: f64 = 30.0;
/// Chance that a root segment grows a side root (assumed).
pub const ROOT_SIDE_CHANCE: f64 = 0.5;
/// Default number of roots.
pub const DEFAULT_ROOT_BRANCHES: u32 = 4;
/// Default number of stains.
pub const DEFAULT_STAIN_COUNT: u32 = 200;
/// The smallest stain's radius, as a fraction of `radius_m` (assumed).
pub const STAIN_MIN_RADIUS: f64 = 0.3;

/// The nominal section a pattern is painted on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Perimeter {
    Round { radius: f64 },
    Rect { width: f64, height: f64 },
}

impl Perimeter {
    /// Length around.
    pub fn length(&self) -> f64 {
        match *self {
            Perimeter::Round { radius } => TAU * radius,
            Perimeter::Rect { width, height } => 2.0 * (width + height),
        }
    }

    /// `c` of the wall point at azimuth `theta` (rad), in [0, length).
    pub fn coord(&self, theta: f64) -> f64 {
        let theta = theta.rem_euclid(TAU);
        match *self {
            Perimeter::Round { radius } => radius * theta,
            Perimeter::Rect { width, height } => {
                let (w, h) = (width / 2.0, height / 2.0);
                let (sn, cs) = theta.sin_cos();
                // Where the ray at theta leaves the rectangle (left = +x, up = +y).
                let t = (if cs.abs() > 0.0 { w / cs.abs() } else { f64::INFINITY }).min(if sn.abs() > 0.0 {
                    h / sn.abs()
                } else {
                    f64::INFINITY
                });
                let (x, y) = (t * cs, t * sn);
                let vertical = x.abs() / w >= y.abs() / h;
                let c = if vertical && x > 0.0 {
                    if y >= 0.0 { y } else { 3.0 * h + 2.0 * width + (y + h) }
                } else if !vertical && y > 0.0 {
                    h + (w - x)
                } else if vertical {
                    h + width + (h - y)
                } else {
                    3.0 * h + width + (x + w)
                };
                c.rem_euclid(self.length())
            }
        }
    }
}

/// A pattern's shape in `(s, dc)`, `dc` around from its anchor (m).
#[derive(Debug, Clone, PartialEq)]
enum Outline {
    Lines {
        segs: Vec<[[f64; 2]; 2]>,
        half_width: f64,
    },
    Blob {
        centre: [f64; 2],
        radius: f64,
        harmonics: Vec<(f64, f64, f64)>,
    },
    Ellipse {
        centre: [f64; 2],
        half_along: f64,
        half_around: f64,
    },
    /// Discs `(s, dc, radius)`, sorted by `s` for the lookup.
    Discs {
        discs: Vec<[f64; 3]>,
        max_radius: f64,
    },
}

/// One compiled pattern.
#[derive(Debug, Clone, PartialEq)]
pub struct Pattern {
    pub kind: PatternKind,
    pub albedo: f64,
    /// `c` of the anchor (the pattern's `azimuth_deg`).
    anchor_c: f64,
    outline: Outline,
    /// Bounds in `(s, dc)`: s_lo, s_hi, dc_lo, dc_hi.
    bbox: [f64; 4],
}

fn seg_dist2(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0) } else { 0.0 };
    let (ex, ey) = (p[0] - a[0] - t * dx, p[1] - a[1] - t * dy);
    ex * ex + ey * ey
}

/// `x` wrapped to [-p/2, p/2).
fn wrap(x: f64, p: f64) -> f64 {
    (x + p / 2.0).rem_euclid(p) - p / 2.0
}

impl Pattern {
    /// Compiles `spec` for a wall of section `per` on a run `run_len` long.
    /// Errors are `(key, message)`: the key under the pattern's table and
    /// what is wrong with it.
    pub fn from_spec(spec: &PatternSpec, per: Perimeter, run_len: f64) -> Result<Pattern, (String, String)> {
        let kind_name = match spec.kind {
            PatternKind::Crack => "crack",
            PatternKind::Corrosion => "corrosion",
            PatternKind::Roots => "roots",
            PatternKind::DarkBranch => "dark_branch",
            PatternKind::Stains => "stains",
        };
        let (need, allow): (&[&str], &[&str]) = match spec.kind {
            PatternKind::Crack => (&["end_at_m", "end_azimuth_deg", "width_m"], &["seed"]),
            PatternKind::Corrosion => (&["radius_m"], &["seed"]),
            PatternKind::Roots => (&["length_m", "width_m"], &["seed", "branches"]),
            PatternKind::DarkBranch => (&["width_m", "length_m"], &[]),
            PatternKind::Stains => (&["end_at_m", "radius_m"], &["seed", "count"]),
        };
        let given = [
            ("end_at_m", spec.end_at_m.is_some()),
            ("end_azimuth_deg", spec.end_azimuth_deg.is_some()),
            ("width_m", spec.width_m.is_some()),
            ("length_m", spec.length_m.is_some()),
            ("radius_m", spec.radius_m.is_some()),
            ("seed", spec.seed.is_some()),
            ("branches", spec.branches.is_some()),
            ("count", spec.count.is_some()),
        ];
        for (key, there) in given {
            if there && !need.contains(&key) && !allow.contains(&key) {
                let takes = need.iter().chain(allow).copied().collect::<Vec<_>>().join(", ");
                return Err((key.into(), format!("{key} does not apply to kind = \"{kind_name}\" (it takes {takes})")));
            }
        }
        for (key, there) in given {
            if !there && need.contains(&key) {
                return Err(("kind".into(), format!("kind = \"{kind_name}\" needs {key}")));
            }
        }
        let positive = |key: &str, v: Option<f64>| -> Result<f64, (String, String)> {
            match v {
                Some(x) if x > 0.0 => Ok(x),
                Some(x) => Err((key.into(), format!("{key} = {x}: must be positive"))),
                None => Err((key.into(), format!("{key}: missing"))),
            }
        };
        let within = |key: &str, v: f64| -> Result<f64, (String, String)> {
            if (0.0..=run_len).contains(&v) {
                Ok(v)
            } else {
                Err((key.into(), format!("{key} = {v}: must lie on the pipe, 0..{run_len:.3} m")))
            }
        };
        let s0 = within("at_m", spec.at_m)?;
        let anchor_c = per.coord(spec.azimuth_deg.to_radians());
        let p = per.length();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(spec.seed.unwrap_or(0));
        let outline = match spec.kind {
            PatternKind::Crack => {
                let s1 = within("end_at_m", spec.end_at_m.unwrap_or(0.0))?;
                let w = positive("width_m", spec.width_m)?;
                let c1 = wrap(per.coord(spec.end_azimuth_deg.unwrap_or(0.0).to_radians()) - anchor_c, p);
                let (a, b) = ([s0, 0.0], [s1, c1]);
                let n = if spec.seed.is_some() { CRACK_SEGMENTS } else { 1 };
                let (dx, dy) = ((b[0] - a[0]) / n as f64, (b[1] - a[1]) / n as f64);
                let seg = dx.hypot(dy);
                let (nx, ny) = if seg > 0.0 { (-dy / seg, dx / seg) } else { (0.0, 0.0) };
                let pts: Vec<[f64; 2]> = (0..=n)
                    .map(|i| {
                        let j = if i == 0 || i == n { 0.0 } else { rng.random_range(-1.0..1.0) * CRACK_JITTER * seg };
                        [a[0] + dx * i as f64 + nx * j, a[1] + dy * i as f64 + ny * j]
                    })
                    .collect();
                Outline::Lines { segs: pts.windows(2).map(|w| [w[0], w[1]]).collect(), half_width: w / 2.0 }
            }
            PatternKind::Corrosion => {
                let radius = positive("radius_m", spec.radius_m)?;
                let harmonics = if spec.seed.is_some() {
                    (2..=6).map(|k| (rng.random_range(0.0..CORROSION_EDGE / 5.0), rng.random_range(0.0..TAU), k as f64)).collect()
                } else {
                    Vec::new()
                };
                Outline::Blob { centre: [s0, 0.0], radius, harmonics }
            }
            PatternKind::Roots => {
                let len = positive("length_m", spec.length_m)?;
                let w = positive("width_m", spec.width_m)?;
                let branches = spec.branches.unwrap_or(DEFAULT_ROOT_BRANCHES);
                if branches == 0 {
                    return Err(("branches".into(), "branches = 0: must be at least 1".into()));
                }
                let step = len / ROOT_SEGMENTS as f64;
                let turn = ROOT_TURN_DEG.to_radians();
                let mut segs = Vec::new();
                for _ in 0..branches {
                    let mut heading = rng.random_range(0.0..TAU);
                    let mut at = [s0, 0.0];
                    for k in 0..ROOT_SEGMENTS {
                        heading += rng.random_range(-turn..turn);
                        let next = [at[0] + step * heading.cos(), at[1] + step * heading.sin()];
                        segs.push([at, next]);
                        if k > 0 && rng.random::<f64>() < ROOT_SIDE_CHANCE {
                            let side = if rng.random::<bool>() { 1.0 } else { -1.0 };
                            let mut h2 = heading + side * rng.random_range(turn..2.0 * turn);
                            let mut b = at;
                            for _ in 0..3 {
                                h2 += rng.random_range(-turn..turn);
                                let nb = [b[0] + 0.5 * step * h2.cos(), b[1] + 0.5 * step * h2.sin()];
                                segs.push([b, nb]);
                                b = nb;
                            }
                        }
                        at = next;
                    }
                }
                Outline::Lines { segs, half_width: w / 2.0 }
            }
            PatternKind::Stains => {
                let s1 = within("end_at_m", spec.end_at_m.unwrap_or(0.0))?;
                let r = positive("radius_m", spec.radius_m)?;
                let count = spec.count.unwrap_or(DEFAULT_STAIN_COUNT);
                if count == 0 {
                    return Err(("count".into(), "count = 0: must be at least 1".into()));
                }
                let (lo, hi) = (s0.min(s1), s0.max(s1));
                let mut discs: Vec<[f64; 3]> = (0..count)
                    .map(|_| {
                        let s = if hi > lo { rng.random_range(lo..hi) } else { lo };
                        [s, rng.random_range(-p / 2.0..p / 2.0), r * rng.random_range(STAIN_MIN_RADIUS..=1.0)]
                    })
                    .collect();
                discs.sort_by(|a, b| a[0].total_cmp(&b[0]));
                Outline::Discs { discs, max_radius: r }
            }
            PatternKind::DarkBranch => {
                let w = positive("width_m", spec.width_m)?;
                let l = positive("length_m", spec.length_m)?;
                Outline::Ellipse { centre: [s0, 0.0], half_along: l / 2.0, half_around: w / 2.0 }
            }
        };
        let bbox = match &outline {
            Outline::Lines { segs, half_width } => {
                let mut b = [f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY];
                for q in segs.iter().flatten() {
                    b = [b[0].min(q[0]), b[1].max(q[0]), b[2].min(q[1]), b[3].max(q[1])];
                }
                [b[0] - half_width, b[1] + half_width, b[2] - half_width, b[3] + half_width]
            }
            Outline::Blob { centre, radius, harmonics } => {
                let r = radius * (1.0 + harmonics.iter().map(|h| h.0).sum::<f64>());
                [centre[0] - r, centre[0] + r, centre[1] - r, centre[1] + r]
            }
            Outline::Ellipse { centre, half_along, half_around } => {
                [centre[0] - half_along, centre[0] + half_along, centre[1] - half_around, centre[1] + half_around]
            }
            // All the way around: `covers` wraps each disc itself.
            Outline::Discs { discs, max_radius } => {
                let (s_lo, s_hi) = (discs.first().map_or(0.0, |d| d[0]), discs.last().map_or(0.0, |d| d[0]));
                [s_lo - max_radius, s_hi + max_radius, f64::NEG_INFINITY, f64::INFINITY]
            }
        };
        if !matches!(outline, Outline::Discs { .. }) && bbox[3] - bbox[2] >= p {
            return Err(("kind".into(), format!("the {kind_name} is {:.3} m around, more than the wall's {p:.3} m", bbox[3] - bbox[2])));
        }
        Ok(Pattern { kind: spec.kind, albedo: spec.albedo, anchor_c, outline, bbox })
    }

    /// Whether the wall point at `(s, c)` lies in the pattern, on a wall
    /// `perimeter` m around.
    pub fn covers(&self, s: f64, c: f64, perimeter: f64) -> bool {
        let dc = wrap(c - self.anchor_c, perimeter);
        let b = &self.bbox;
        if s < b[0] || s > b[1] || dc < b[2] || dc > b[3] {
            return false;
        }
        let q = [s, dc];
        match &self.outline {
            Outline::Lines { segs, half_width } => segs.iter().any(|g| seg_dist2(q, g[0], g[1]) <= half_width * half_width),
            Outline::Blob { centre, radius, harmonics } => {
                let (dx, dy) = (q[0] - centre[0], q[1] - centre[1]);
                let phi = dy.atan2(dx);
                let edge = radius * (1.0 + harmonics.iter().map(|&(a, ph, k)| a * (k * phi + ph).cos()).sum::<f64>());
                dx * dx + dy * dy <= edge * edge
            }
            Outline::Ellipse { centre, half_along, half_around } => {
                let (dx, dy) = ((q[0] - centre[0]) / half_along, (q[1] - centre[1]) / half_around);
                dx * dx + dy * dy <= 1.0
            }
            Outline::Discs { discs, max_radius } => {
                let start = discs.partition_point(|d| d[0] < s - max_radius);
                discs[start..].iter().take_while(|d| d[0] <= s + max_radius).any(|d| {
                    let (ds, dd) = (s - d[0], wrap(dc - d[1], perimeter));
                    ds * ds + dd * dd <= d[2] * d[2]
                })
            }
        }
    }
}

/// The patterns of one run's wall, with the frame to find `(s, c)`.
#[derive(Debug, Clone, PartialEq)]
pub struct WallPatterns {
    pub frame: RunFrame,
    pub perimeter: Perimeter,
    pub patterns: Vec<Pattern>,
}

impl WallPatterns {
    /// The albedo at world point `p` on this run's wall: the last pattern
    /// that covers it, else `base`.
    pub fn albedo_at(&self, p: glam::DVec3, base: f64) -> f64 {
        let (s, theta, _) = self.frame.coords(p);
        let c = self.perimeter.coord(theta);
        let per = self.perimeter.length();
        self.patterns.iter().rev().find(|q| q.covers(s, c, per)).map_or(base, |q| q.albedo)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rect_perimeter_coordinate_walks_the_walls() {
        let per = Perimeter::Rect { width: 0.5, height: 0.6 };
        assert!((per.length() - 2.2).abs() < 1e-12);
        // Azimuth 0: middle of the left wall; pi/2: middle of the top; pi:
        // middle of the right wall; 3 pi / 2: middle of the bottom.
        for (deg, c) in [(0.0, 0.0), (90.0, 0.3 + 0.25), (180.0, 0.3 + 0.5 + 0.3), (270.0, 0.9 + 0.5 + 0.25)] {
            assert!((per.coord(f64::to_radians(deg)) - c).abs() < 1e-12, "{deg}: {}", per.coord(f64::to_radians(deg)));
        }
        // The top-left corner at atan(0.3 / 0.25).
        assert!((per.coord(0.3f64.atan2(0.25)) - 0.3).abs() < 1e-12);
    }

    #[test]
    fn stains_cover_the_wall_as_a_poisson_field_of_discs() {
        use crate::scene::{PatternKind, PatternSpec};
        let spec = PatternSpec {
            kind: PatternKind::Stains,
            albedo: 0.2,
            at_m: 0.0,
            azimuth_deg: 0.0,
            end_at_m: Some(1.0),
            end_azimuth_deg: None,
            width_m: None,
            length_m: None,
            radius_m: Some(0.02),
            seed: Some(4),
            branches: None,
            count: Some(200),
        };
        let per = Perimeter::Round { radius: 0.2 };
        let pat = Pattern::from_spec(&spec, per, 1.0).unwrap();
        // Radii uniform in [0.3 r, r]: E[r^2] = (b^3 - a^3) / (3 (b - a)).
        let (a, b) = (STAIN_MIN_RADIUS * 0.02, 0.02);
        let mean_area = std::f64::consts::PI * (b * b * b - a * a * a) / (3.0 * (b - a));
        let expected = 1.0 - (-(200.0 / per.length()) * mean_area).exp();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
        let n = 20000;
        // Away from the ends, where the discs' centres are uniform.
        let hits = (0..n).filter(|_| pat.covers(rng.random_range(0.1..0.9), rng.random_range(0.0..per.length()), per.length())).count();
        let got = hits as f64 / n as f64;
        // 200 discs of ~6e-4 m^2 on 1.26 m^2: the covered fraction of one
        // draw spreads by ~0.007 around its expectation (4 sigma below).
        assert!((got - expected).abs() < 0.028, "covered {got:.4}, expected {expected:.4}");
        // Off the stretch nothing is covered.
        assert!(!pat.covers(1.5, 0.3, per.length()));
    }
}
