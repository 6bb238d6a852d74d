//! Mixed ("flying") pixels: with n x n sub-pixel rays summed as phasors, a
//! pixel on a jump edge sees both the near and the far surface and reads a
//! range between them.

mod common;
use common::*;
use tofpipe_core::frame::{Label, channels as ch};

#[test]
fn jump_edge_pixels_read_between_foreground_and_background() {
    jump_edges(&["sensor.subpixel.enabled=true", "sensor.subpixel.n=4"]);
}

#[test]
fn adaptive_subpixel_keeps_the_mixed_pixels() {
    jump_edges(&["sensor.subpixel.enabled=true", "sensor.subpixel.n=4", "sensor.subpixel.adaptive=true"]);
}

fn jump_edges(sets: &[&str]) {
    // The 8 cm box 1.0 m ahead, the pipe wall and end wall behind it.
    let r = renderer("obstacle_small", "ideal", sets);
    let f = r.render(50, 1).unwrap().frame;
    let (w, h) = (r.camera.width, r.camera.height);
    let (range, gt, label) = (f.channel(ch::RANGE).unwrap(), f.channel(ch::GT_RANGE).unwrap(), f.channel(ch::GT_LABEL).unwrap());
    let (mut edge, mut mixed) = (0, 0);
    for row in 1..h - 1 {
        for col in 1..w - 1 {
            let i = row * w + col;
            // A jump edge: the obstacle's outline, where a 4-neighbour sees a
            // surface at least 0.3 m farther.
            let nb = [i - 1, i + 1, i - w, i + w];
            let far = nb.iter().map(|&j| gt[j]).fold(gt[i], f32::max);
            let near = nb.iter().map(|&j| gt[j]).fold(gt[i], f32::min);
            let on_obstacle_edge = nb.iter().chain([&i]).any(|&j| label[j] == Label::Obstacle.code());
            if !(on_obstacle_edge && far - near > 0.3) {
                continue;
            }
            edge += 1;
            // Within the span of the neighbourhood (1 mm slack for the
            // phasor sum of surfaces that are not flat within a pixel).
            assert!(range[i] >= near - 1e-3 && range[i] <= far + 1e-3, "({col},{row}): {} not in [{near}, {far}]", range[i]);
            if range[i] > near + 0.02 && range[i] < far - 0.02 {
                mixed += 1;
            }
        }
    }
    assert!(edge > 20, "edge pixels {edge}");
    // Pixels straddling the outline mix: a good share reads clearly in
    // between, neither surface.
    assert!(mixed * 4 >= edge, "mixed {mixed} of {edge}");
    // Without sub-pixel rays there is no mixing: every pixel reads exactly
    // one surface.
    let r1 = renderer("obstacle_small", "ideal", &[]);
    let f1 = r1.render(50, 1).unwrap().frame;
    let (range1, gt1) = (f1.channel(ch::RANGE).unwrap(), f1.channel(ch::GT_RANGE).unwrap());
    assert!(range1.iter().zip(gt1).all(|(a, b)| (a - b).abs() < 1e-4));
}

/// `sensor.subpixel.adaptive` supersamples the pixels at edges only: there
/// it gives the same bits as the full n x n grid, elsewhere the centre ray's
/// light, which on a smooth surface differs from the n x n average by the
/// quadrature error of the pixel-area integral alone.
#[test]
fn adaptive_subpixel_matches_the_full_grid() {
    let cases: &[(&str, &[usize])] =
        &[("obstacle_small", &[50]), ("network", &[0, 60, 120, 200, 300]), ("bend90", &[10, 60]), ("t_junction", &[30])];
    let full_set = ["sensor.subpixel.enabled=true", "sensor.subpixel.n=4"];
    let adapt_set = ["sensor.subpixel.enabled=true", "sensor.subpixel.n=4", "sensor.subpixel.adaptive=true"];
    let mut worst_range = 0.0f32;
    let mut worst_amp = 0.0f32;
    let (mut same, mut total) = (0usize, 0usize);
    let mut diffs = Vec::new();
    for (scene, frames) in cases {
        let full = renderer(scene, "ideal", &full_set);
        let adapt = renderer(scene, "ideal", &adapt_set);
        for &k in frames.iter() {
            let (a, b) = (full.render(k, 1).unwrap().frame, adapt.render(k, 1).unwrap().frame);
            let (ra, rb) = (a.channel(ch::RANGE).unwrap(), b.channel(ch::RANGE).unwrap());
            let (aa, ab) = (a.channel(ch::AMPLITUDE).unwrap(), b.channel(ch::AMPLITUDE).unwrap());
            assert_eq!(a.channel(ch::GT_RANGE).unwrap(), b.channel(ch::GT_RANGE).unwrap(), "{scene} {k}: truth");
            for i in 0..ra.len() {
                total += 1;
                if ra[i] == rb[i] && aa[i] == ab[i] {
                    same += 1;
                    continue;
                }
                let dr = (ra[i] - rb[i]).abs();
                diffs.push(dr);
                worst_range = worst_range.max(dr);
                if aa[i] > 0.0 {
                    worst_amp = worst_amp.max((aa[i] - ab[i]).abs() / aa[i]);
                }
            }
        }
    }
    diffs.sort_by(f32::total_cmp);
    let p99 = diffs.get(diffs.len() * 99 / 100).copied().unwrap_or(0.0);
    eprintln!(
        "adaptive vs full: {same} of {total} pixels identical; range diff p99 {p99:e} m, worst {worst_range:e} m; amplitude worst {worst_amp:e}"
    );
    // Edge pixels (supersampled) come out identical; there must be many.
    assert!(same * 50 > total, "{same} of {total} identical");
    // Elsewhere the two quadratures of a smooth surface differ by the
    // curvature of range and shading across a pixel: measured 0.35 mm at
    // the 99th percentile, 1.8 mm at worst (grazing walls far down the pipe),
    // 0.5 % in amplitude; bounds with margin, far below a real camera's
    // centimetre of noise at those pixels.
    assert!(p99 < 5e-4, "p99 {p99}");
    assert!(worst_range < 3e-3, "worst {worst_range}");
    assert!(worst_amp < 1e-2, "amplitude {worst_amp}");
}
