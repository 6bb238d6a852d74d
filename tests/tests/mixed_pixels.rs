//! Mixed ("flying") pixels: with n x n sub-pixel rays summed as phasors, a
//! pixel on a jump edge sees both the near and the far surface and reads a
//! range between them.

mod common;
use common::*;
use tofpipe_core::frame::{Label, channels as ch};

#[test]
fn jump_edge_pixels_read_between_foreground_and_background() {
    // The 8 cm box 1.0 m ahead, the pipe wall and end wall behind it.
    let r = renderer("obstacle_small", "ideal", &["sensor.subpixel.enabled=true", "sensor.subpixel.n=4"]);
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
