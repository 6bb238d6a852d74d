//! The SR3000 profile against the pipe-navigation paper's observation (section 5.1, Figures 7
//! and 9): the straight pipe in front of a junction comes out cone-shaped,
//! its apparent radius changing with distance, where the ideal camera sees
//! a cylinder. With the profile's assumed PSF weights the cone is weak (the
//! radius falls by about 5 mm per metre); most of the distortion is
//! multipath widening the pipe.

mod common;
use common::*;
use glam::DVec3;
use tofpipe_core::frame::{Label, channels as ch};

/// Least-squares line r = a + b h through the wall points of one frame,
/// measured against the true pipe axis, for h in [0.3, 1.2] m (the seed's
/// region of interest); returns (a, b, points).
fn apparent_radius_line(camera: &str, sets: &[&str]) -> (f64, f64, usize) {
    let r = renderer("t_junction", camera, sets);
    // Frame 30: the openings' near edge 1.6 m ahead, so 0.3-1.2 m is plain pipe.
    let out = r.render(30, 5).unwrap();
    let axis = out.truth.pipe_axis.unwrap();
    let (range, label, conf) =
        (out.frame.channel(ch::RANGE).unwrap(), out.frame.channel(ch::GT_LABEL).unwrap(), out.frame.get(ch::CONFIDENCE));
    let (mut n, mut sh, mut sr, mut shh, mut shr) = (0usize, 0.0, 0.0, 0.0, 0.0);
    for row in 0..r.camera.height {
        for col in 0..r.camera.width {
            let i = row * r.camera.width + col;
            if label[i] != Label::PipeWall.code() || range[i] <= 0.0 || conf.is_some_and(|c| c[i] <= 0.0) {
                continue;
            }
            let p: DVec3 = r.camera.pixel_ray(col, row) * range[i] as f64;
            let c = axis.coords(p);
            if !(0.3..=1.2).contains(&c.h) {
                continue;
            }
            n += 1;
            sh += c.h;
            sr += c.r;
            shh += c.h * c.h;
            shr += c.h * c.r;
        }
    }
    let nf = n as f64;
    let b = (nf * shr - sh * sr) / (nf * shh - sh * sh);
    let a = (sr - b * sh) / nf;
    (a, b, n)
}

#[test]
fn sr3000_pipe_is_a_cone_where_ideal_sees_a_cylinder() {
    let (a0, b0, n0) = apparent_radius_line("ideal", &[]);
    assert!(n0 > 5000, "{n0}");
    // Ideal: exact geometry, r = 0.2 m at every h (f32 ranges: 1e-6 m).
    assert!((a0 - 0.2).abs() < 1e-5 && b0.abs() < 1e-5, "ideal a {a0} b {b0}");
    // sr3000 without its random noise (every other defect on), so that the
    // shape is not blurred: multipath lengthens the ranges, so the pipe
    // looks wider than it is (the pipe-navigation paper measured its 40 cm pipe as about
    // 60 cm), and the apparent radius falls with distance: the pipe narrows
    // with range, a cone with its apex ahead. The slope bound, 2 mm per
    // metre, is 200 times the ideal camera's numerical slope (1e-5).
    let (a1, b1, n1) = apparent_radius_line("sr3000", &["sensor.noise.enabled=false"]);
    eprintln!("ideal: r = {a0:.4} + {b0:.5} h; sr3000: r = {a1:.4} + {b1:.5} h ({n1} points)");
    assert!(n1 > 3000, "{n1}");
    assert!(a1 - 0.2 > 0.01, "sr3000 apparent radius {a1}: not wider than the pipe");
    assert!(b1 < -0.002, "sr3000 slope {b1} per metre: no cone narrowing with range");
}

/// Motion during the integration: the four taps are taken 10 ms apart while
/// the camera approaches the plate at 0.30 m/s, so tap k sees the plate
/// 3k mm nearer, and brighter by (d_0 / d_k)^2. The expected reading comes
/// from the definition of four-tap sampling, computed here from the
/// geometry: tap_k = B_k + A_k cos(phi_k - k pi / 2) with A_k = B_k =
/// albedo I0 / d_k^2 (ideal radiometry, plate facing the camera) and phi_k =
/// 4 pi f d_k / c, demodulated by atan2(t1 - t3, t0 - t2). Near phi = pi/2
/// the change of B across the taps moves the phase more than the change of
/// distance does: a real motion artefact, larger than the naive
/// "range at the mean tap time".
#[test]
fn motion_across_the_taps_matches_four_tap_sampling_of_the_moving_scene() {
    let still = renderer("obstacle_blocking", "ideal", &[]);
    let moving = renderer("obstacle_blocking", "ideal", &["sensor.motion.enabled=true", "sensor.motion.tap_spacing_s=0.01"]);
    let (a, b) = (still.render(20, 1).unwrap().frame, moving.render(20, 1).unwrap().frame);
    let (w, h) = (still.camera.width, still.camera.height);
    let i = (h / 2) * w + w / 2;
    let (r0, r1, gt) =
        (a.channel(ch::RANGE).unwrap()[i] as f64, b.channel(ch::RANGE).unwrap()[i] as f64, b.channel(ch::GT_RANGE).unwrap()[i] as f64);
    assert!((r0 - gt).abs() < 1e-5, "still {r0} vs {gt}");
    let ray = still.camera.pixel_ray(w / 2, h / 2);
    let (f, c0) = (20e6, 299_792_458.0);
    let taps: Vec<f64> = (0..4)
        .map(|k| {
            // The plate is normal to the axis: the ray's distance shrinks by
            // the axial step divided by the ray's z.
            let d = gt - 0.003 * k as f64 / ray.z;
            let amp = 0.6 * ray.z / (d * d);
            let phi = 4.0 * std::f64::consts::PI * f * d / c0;
            amp + amp * (phi - k as f64 * std::f64::consts::FRAC_PI_2).cos()
        })
        .collect();
    let phase = (taps[1] - taps[3]).atan2(taps[0] - taps[2]).rem_euclid(std::f64::consts::TAU);
    let expect = c0 * phase / (4.0 * std::f64::consts::PI * f);
    eprintln!("moving: {r1:.6} m, four-tap sampling predicts {expect:.6} m, still {r0:.6} m");
    // 0.05 mm: f32 storage of the range (0.1 um) and the polynomial atan2
    // (2e-10 rad) are far below it.
    assert!((r1 - expect).abs() < 5e-5, "{r1} vs {expect}");
    assert!((r1 - r0).abs() > 5e-4, "motion changed the range by only {}", r1 - r0);
}
