//! Pairing a frame's detections with its truth (`docs/scoring.md`,
//! "Matching").
//!
//! A detection and a truth item may pair when their distances differ by
//! at most the distance gate and, where both have an angle around the
//! pipe, their angles by at most the angle gate. Among the allowed pairs
//! the cheapest are taken first, cost `|dd| / gate_m + |dtheta| / gate`,
//! each detection and each truth item at most once (greedy; ties go to
//! the lower indices, so the result does not depend on the sort).

use tofpipe_core::track::angle_diff;

/// What is matched: a distance along the pipe and, for landmarks, an angle
/// around it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Item {
    pub distance_m: f64,
    pub theta_rad: Option<f64>,
}

/// For each detection, the index of the truth item it matches.
pub fn match_items(detections: &[Item], truth: &[Item], gate_m: f64, gate_rad: f64) -> Vec<Option<usize>> {
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (i, d) in detections.iter().enumerate() {
        for (j, t) in truth.iter().enumerate() {
            let dd = (d.distance_m - t.distance_m).abs();
            if dd.is_nan() || dd > gate_m {
                continue;
            }
            let da = match (d.theta_rad, t.theta_rad) {
                (Some(a), Some(b)) => angle_diff(a, b).abs(),
                _ => 0.0,
            };
            if da.is_nan() || da > gate_rad {
                continue;
            }
            pairs.push((dd / gate_m + if gate_rad > 0.0 { da / gate_rad } else { 0.0 }, i, j));
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut out = vec![None; detections.len()];
    let mut taken = vec![false; truth.len()];
    for (_, i, j) in pairs {
        if out[i].is_none() && !taken[j] {
            out[i] = Some(j);
            taken[j] = true;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn it(d: f64, t: f64) -> Item {
        Item { distance_m: d, theta_rad: Some(t) }
    }

    #[test]
    fn nearest_pairs_first_each_once() {
        use std::f64::consts::PI;
        // Two openings at the same distance, left (0) and right (pi); two
        // detections near each; a third detection far off.
        let truth = [it(1.0, 0.0), it(1.0, PI)];
        let det = [it(1.05, PI - 0.1), it(0.98, 0.05), it(2.0, 0.0)];
        assert_eq!(match_items(&det, &truth, 0.3, 45f64.to_radians()), vec![Some(1), Some(0), None]);
        // Two detections of one opening: the closer one takes it.
        let det = [it(1.2, 0.0), it(1.01, 0.0)];
        assert_eq!(match_items(&det, &truth, 0.3, 45f64.to_radians()), vec![None, Some(0)]);
        // Just outside the angle gate: no match.
        let det = [it(1.0, 46f64.to_radians())];
        assert_eq!(match_items(&det, &truth, 0.3, 45f64.to_radians()), vec![None]);
        // Without angles only the distance counts.
        let det = [Item { distance_m: 1.29, theta_rad: None }];
        assert_eq!(match_items(&det, &truth[..1], 0.3, 0.1), vec![Some(0)]);
    }
}
