//! Planes of a real room: the SR4000 frames in
//! `../shared/measured/sr4000-room/{Y1,Y2}` (four frames each of a static
//! scene; read beside the workspace, never copied into the repository).
//! On the four-frame mean of each folder, [`segment_planes`] finds the
//! dominant planes; per plane the test prints its normal, pixels, mean
//! range, mean cosine of incidence, the RMS of the residual along the ray,
//! the RMS of that residual smoothed with sigma 6 px (the smooth per-pixel
//! offset pattern, as opposed to per-pixel noise), and the median over its
//! pixels of the temporal standard deviation (over the four frames).
//! Without the folder the test skips (`tofpipe_core::testdata`), or fails
//! with `TOFPIPE_REQUIRE_MEASURED=1`.
//!
//! The segmentation runs with the default settings (2 cm M-SAC threshold,
//! image connectivity). The camera's temporal noise here is some 25-30 mm
//! on the floor and walls, not the data sheet's 4 mm (low amplitudes: see
//! the last assertion), so the noise of the four-frame mean, about 14 mm,
//! fills much of the 2 cm band on the frontal back wall at 4.7 m: the RMS
//! figures are those of the inliers within the band (a 5 cm threshold
//! gives that wall 50 % more pixels and twice the RMS, but then also
//! fits "planes" through the camera centre to the flying pixels at jump
//! edges, which lie along the rays).

use glam::DVec3;
use std::path::Path;
use tofpipe_core::frame::channels;
use tofpipe_core::mesa::{pixel_rays, read_mesa};
use tofpipe_core::plane::{Plane, SegmentSettings, SegmentedPlane, points_from_ranges, ray_residual_image, segment_planes, smooth_masked};

const W: usize = 176;
const H: usize = 144;

/// Ranges below this are the camera's "no measurement" (zero amplitude,
/// ranges of a few centimetres); the room is seen from 0.8 m on
/// (measured/README.md).
const MIN_RANGE_M: f32 = 0.3;

/// The four frames of a folder averaged per pixel.
struct Mean {
    rays: Vec<DVec3>,
    /// Mean range, NaN where any frame has no valid measurement.
    range: Vec<f32>,
    /// Temporal standard deviation of the range (n - 1), NaN likewise.
    std: Vec<f64>,
    /// Mean amplitude (raw counts), NaN likewise.
    amp: Vec<f64>,
    /// The four frames' ranges.
    frames: Vec<Vec<f32>>,
}

fn mean_of(dir: &Path) -> Mean {
    let frames: Vec<_> = (1..=4).map(|k| read_mesa(&dir.join(format!("frm_{k:04}.dat"))).unwrap_or_else(|e| panic!("{e}"))).collect();
    let rays = pixel_rays(&frames[0]).unwrap_or_else(|e| panic!("{e}"));
    let ranges: Vec<&[f32]> = frames.iter().map(|f| f.channel(channels::RANGE).unwrap_or_else(|e| panic!("{e}"))).collect();
    let amps: Vec<&[f32]> = frames.iter().map(|f| f.channel(channels::AMPLITUDE).unwrap_or_else(|e| panic!("{e}"))).collect();
    let mut range = vec![f32::NAN; W * H];
    let mut std = vec![f64::NAN; W * H];
    let mut amp = vec![f64::NAN; W * H];
    for i in 0..W * H {
        let ok = (0..4).all(|k| ranges[k][i].is_finite() && ranges[k][i] >= MIN_RANGE_M && amps[k][i] > 0.0);
        if !ok {
            continue;
        }
        let m = (0..4).map(|k| ranges[k][i] as f64).sum::<f64>() / 4.0;
        let v = (0..4).map(|k| (ranges[k][i] as f64 - m).powi(2)).sum::<f64>() / 3.0;
        range[i] = m as f32;
        std[i] = v.sqrt();
        amp[i] = (0..4).map(|k| amps[k][i] as f64).sum::<f64>() / 4.0;
    }
    Mean { rays, range, std, amp, frames: ranges.iter().map(|r| r.to_vec()).collect() }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for x in v.filter(|x| x.is_finite()) {
        s += x * x;
        n += 1;
    }
    (s / n as f64).sqrt()
}

/// What the test prints of one plane.
struct Stats {
    plane: Plane,
    pixels: usize,
    mean_range_m: f64,
    mean_cos: f64,
    rms_orth_m: f64,
    rms_ray_m: f64,
    /// RMS of the along-ray residual smoothed with sigma 6 px.
    rms_smooth_m: f64,
    /// RMS of what the smoothing leaves (per-pixel noise and offsets).
    rms_rest_m: f64,
    std_median_m: f64,
    /// Mean of each frame's range minus the mean range over the plane.
    frame_offsets_m: [f64; 4],
    /// Temporal std median once each frame's offset is taken out.
    std_median_less_offsets_m: f64,
    /// (median amplitude, median temporal std) of the dimmer and the
    /// brighter half of the plane's pixels.
    dim: (f64, f64),
    bright: (f64, f64),
}

fn stats(m: &Mean, p: &SegmentedPlane) -> Stats {
    let px = &p.pixels;
    let n = px.len() as f64;
    let res = ray_residual_image(&p.plane, &m.rays, &m.range, px).unwrap_or_else(|e| panic!("{e}"));
    let smooth = smooth_masked(&res, W, 6.0).unwrap_or_else(|e| panic!("{e}"));
    let mut frame_offsets_m = [0.0; 4];
    for (k, o) in frame_offsets_m.iter_mut().enumerate() {
        *o = px.iter().map(|&i| m.frames[k][i] as f64 - m.range[i] as f64).sum::<f64>() / n;
    }
    let less_offsets = px.iter().map(|&i| {
        let v: Vec<f64> = (0..4).map(|k| m.frames[k][i] as f64 - frame_offsets_m[k]).collect();
        let mean = v.iter().sum::<f64>() / 4.0;
        (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 3.0).sqrt()
    });
    let mut by_amp = px.clone();
    by_amp.sort_by(|&a, &b| m.amp[a].total_cmp(&m.amp[b]));
    let (dim, bright) = by_amp.split_at(by_amp.len() / 2);
    let med = |set: &[usize], v: &[f64]| median(set.iter().map(|&i| v[i]).collect());
    Stats {
        plane: p.plane,
        pixels: px.len(),
        mean_range_m: px.iter().map(|&i| m.range[i] as f64).sum::<f64>() / n,
        mean_cos: px.iter().map(|&i| p.plane.cos_incidence(m.rays[i])).sum::<f64>() / n,
        rms_orth_m: p.rms_m,
        rms_ray_m: rms(px.iter().map(|&i| res[i])),
        rms_smooth_m: rms(px.iter().map(|&i| smooth[i])),
        rms_rest_m: rms(px.iter().map(|&i| res[i] - smooth[i])),
        std_median_m: med(px, &m.std),
        frame_offsets_m,
        std_median_less_offsets_m: median(less_offsets.collect()),
        dim: (med(dim, &m.amp), med(dim, &m.std)),
        bright: (med(bright, &m.amp), med(bright, &m.std)),
    }
}

fn angle_deg(a: DVec3, b: DVec3) -> f64 {
    a.dot(b).clamp(-1.0, 1.0).acos().to_degrees()
}

#[test]
fn room_planes_floor_and_walls() {
    let Some(root) = tofpipe_core::testdata::measured_dir("sr4000-room").unwrap_or_else(|e| panic!("{e}")) else { return };
    for dir in ["Y1", "Y2"] {
        let m = mean_of(&root.join(dir));
        let valid = m.range.iter().filter(|r| r.is_finite()).count();
        println!("{dir}: {valid} pixels valid in all 4 frames, temporal std median {:.2} mm", median(m.std.clone()) * 1e3);
        let pts = points_from_ranges(&m.rays, &m.range).unwrap_or_else(|e| panic!("{e}"));
        let planes = segment_planes(&pts, Some(W), &SegmentSettings::default()).unwrap_or_else(|e| panic!("{e}"));
        let all: Vec<Stats> = planes.iter().map(|p| stats(&m, p)).collect();
        for (k, s) in all.iter().enumerate() {
            let n = s.plane.normal;
            println!(
                "{dir} plane {k}: normal ({:+.3}, {:+.3}, {:+.3}), d {:.3} m, {} px, mean range {:.3} m, mean cos incidence {:.3}, \
                 rms orthogonal {:.2} mm, rms along ray {:.2} mm, smoothed 6 px {:.2} mm, rest {:.2} mm, temporal std median {:.2} mm \
                 ({:.2} mm without the per-frame offsets {:+.1} {:+.1} {:+.1} {:+.1} mm); \
                 dim half amp {:.0} std {:.2} mm, bright half amp {:.0} std {:.2} mm",
                n.x,
                n.y,
                n.z,
                s.plane.d,
                s.pixels,
                s.mean_range_m,
                s.mean_cos,
                s.rms_orth_m * 1e3,
                s.rms_ray_m * 1e3,
                s.rms_smooth_m * 1e3,
                s.rms_rest_m * 1e3,
                s.std_median_m * 1e3,
                s.std_median_less_offsets_m * 1e3,
                s.frame_offsets_m[0] * 1e3,
                s.frame_offsets_m[1] * 1e3,
                s.frame_offsets_m[2] * 1e3,
                s.frame_offsets_m[3] * 1e3,
                s.dim.0,
                s.dim.1 * 1e3,
                s.bright.0,
                s.bright.1 * 1e3,
            );
        }
        // The floor: the largest plane whose normal (towards the camera)
        // is within 20 degrees of the camera's up, -y. Measured: 9.2 and
        // 9.4 degrees (the camera looks down a little), 0.537 m below the
        // camera in both folders.
        let floor = all
            .iter()
            .filter(|s| angle_deg(s.plane.normal, DVec3::NEG_Y) < 20.0)
            .max_by_key(|s| s.pixels)
            .unwrap_or_else(|| panic!("{dir}: no floor among {} planes", all.len()));
        println!(
            "{dir} floor: {:.1} degrees from -y, {:.3} m below the camera",
            angle_deg(floor.plane.normal, DVec3::NEG_Y),
            floor.plane.d
        );
        // Walls: planes more than 60 degrees from the floor. Walls stand
        // perpendicular to a floor: measured 87.3 / 87.4 degrees (the
        // left wall, seen at a cosine of incidence of 0.3) and 89.6 / 89.8
        // (the back wall); bound 5 degrees for the camera's own range
        // distortions (the floor near that wall comes out tilted by 6
        // degrees, planes 2 and 1, but those planes are not walls).
        // Both folders see the left and the back wall.
        let mut walls: Vec<&Stats> = all.iter().filter(|s| s.plane.angle_to(&floor.plane).to_degrees() > 60.0).collect();
        walls.sort_by_key(|s| std::cmp::Reverse(s.pixels));
        assert!(walls.len() >= 2, "{dir}: {} walls", walls.len());
        for w in &walls {
            let a = w.plane.angle_to(&floor.plane).to_degrees();
            println!("{dir} wall normal {:+.3?}: {a:.1} degrees to the floor", w.plane.normal);
            assert!((a - 90.0).abs() < 5.0, "{dir}: wall {:?} at {a:.1} degrees to the floor", w.plane);
        }
        println!("{dir} the two largest walls: {:.1} degrees apart", walls[0].plane.angle_to(&walls[1].plane).to_degrees());
        // Temporal noise against amplitude (Lange's law, shared/notes/
        // sr3000.md: sigma ~ sqrt(B) / A with B the offset): B grows with
        // A at most in proportion, so the noise falls at least as 1 /
        // sqrt(A). On the floor and the walls the brighter half's median
        // std is at most sqrt(A_dim / A_bright) of the dimmer half's, 5 %
        // allowed for the medians' own scatter. Measured: 0.35-0.38 of it
        // on the floor against a bound of 0.74-0.76, 0.68-0.80 on the walls
        // against 0.88-0.93. (The 4 mm repeatability of the data sheet
        // does not hold here: the floor's median is 27 mm, 17 mm on its
        // brighter half, the pixels' amplitudes being low, 230-430 counts.)
        for s in std::iter::once(floor).chain(walls.iter().copied()) {
            let bound = (s.dim.0 / s.bright.0).sqrt() * 1.05;
            let ratio = s.bright.1 / s.dim.1;
            assert!(ratio < bound, "{dir}: plane {:?}: bright/dim std {ratio:.3}, bound {bound:.3}", s.plane);
        }
    }
}
