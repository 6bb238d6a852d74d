//! The pixel regions of the averages (the image, rings about the principal
//! point, tofpipe's labels, the object regions of object scenes) and the
//! depth-edge pixels kept out of them.

use super::images::Frame;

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

/// Regions for the averages: rings of radius (px) about the principal
/// point, and tofpipe's labels; object scenes add theirs
/// ([`super::object_regions`]).
pub const RINGS_PX: [f64; 6] = [0.0, 20.0, 40.0, 60.0, 80.0, f64::INFINITY];

pub(super) fn regions(fr: &Frame, valid: &[bool]) -> Vec<(String, Vec<usize>)> {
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
    for (code, name) in
        [(1.0, "label_pipe_wall"), (2.0, "label_branch_or_bend"), (3.0, "label_end_wall"), (4.0, "label_obstacle"), (5.0, "label_object")]
    {
        let px: Vec<usize> = (0..valid.len()).filter(|&i| valid[i] && fr.label[i] == code).collect();
        out.push((name.to_string(), px));
    }
    for (name, mask) in &fr.object_regions {
        out.push((name.clone(), (0..valid.len()).filter(|&i| valid[i] && mask[i]).collect()));
    }
    // Regions under 50 pixels are too noisy to mean anything.
    out.retain(|(_, px)| px.len() >= 50);
    out
}

/// Depth-edge pixels (see [`DEPTH_EDGE_REL`]) of a centre-depth image
/// (0 where the ray escapes, which counts as infinitely far).
pub(super) fn depth_edges(fr: &Frame, depth: &[f64]) -> Vec<bool> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::crosscheck::fixtures::frame;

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
}
