//! Real SR4000 frames of a room (no pipe in view), read from
//! `../shared/measured/sr4000-room/` beside the workspace (never copied
//! into the repository): the MESA reader, fit failures on a scene that is
//! not a pipe, and the jump-edge filter on real flying pixels.

use std::path::PathBuf;
use tofpipe_core::config::NavConfig;
use tofpipe_core::filters::{JumpEdgeFilter, valid_range};
use tofpipe_core::frame::Frame;
use tofpipe_core::mesa::{estimate_camera, read_mesa};
use tofpipe_core::nav::Navigator;

fn frames() -> Vec<(PathBuf, Frame)> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/measured/sr4000-room");
    assert!(
        root.is_dir(),
        "measured data missing: expected the SR4000 room frames in {} (shared/measured beside the workspace)",
        root.display()
    );
    let mut out = Vec::new();
    for dir in ["Y1", "Y2"] {
        for k in 1..=4 {
            let p = root.join(dir).join(format!("frm_{k:04}.dat"));
            let f = read_mesa(&p).unwrap_or_else(|e| panic!("{e}"));
            out.push((p, f));
        }
    }
    out
}

#[test]
fn mesa_frames_read_as_176_by_144_with_a_consistent_point_cloud() {
    for (p, f) in frames() {
        assert_eq!((f.width, f.height), (176, 144), "{}", p.display());
        let amp = f.channel("amplitude").unwrap();
        let max = amp.iter().cloned().fold(0.0f32, f32::max);
        // measured/README.md: amplitude in raw counts, 0 to about 3300.
        assert!(max > 1000.0 && max < 70000.0, "{max}");
        assert!(f.get("confidence").is_some());
        // tofpipe's frame: x right (grows with the column), y down.
        let x = f.channel("x").unwrap();
        let y = f.channel("y").unwrap();
        assert!(x[72 * 176 + 170] > x[72 * 176 + 5]);
        assert!(y[140 * 176 + 88] > y[3 * 176 + 88]);
        // The calibrated vectors fit a pinhole of the SR4000's field of
        // view (datasheet 43.6 x 34.6 degrees: fx = 88 / tan 21.8 deg =
        // 220 px, fy = 72 / tan 17.3 deg = 231 px; 10 % for the nominal
        // figures). (The vectors carry the lens distortion, which the
        // pinhole misses by 6-11 px RMS here: the navigator takes its rays
        // from the vectors, `mesa::pixel_rays`.)
        let (cam, _rms) = estimate_camera(&f).unwrap();
        assert!((cam.fx - 220.0).abs() < 22.0 && (cam.fy - 231.0).abs() < 23.0, "{cam:?}");
    }
}

#[test]
fn room_frames_are_fit_failures_with_no_landmarks() {
    for (p, f) in frames() {
        let rays = tofpipe_core::mesa::pixel_rays(&f).unwrap();
        // Both amplitude scalings: the real camera's counts and the
        // default (which lets every pixel through the amplitude gates).
        for cfg in [NavConfig::counts(), NavConfig::default()] {
            let mut nav = Navigator::from_rays(rays.clone(), 176, 144, cfg).unwrap();
            for i in 0..2 {
                let out = nav.process(&f, i, i as f64).unwrap().detections;
                assert!(out.model.is_none(), "{}: {:?}", p.display(), out.model);
                assert!(out.fit_failure.is_some());
                assert!(out.landmarks.is_empty());
            }
        }
    }
}

#[test]
fn jump_edge_filter_flags_flying_pixels_at_range_discontinuities() {
    for (p, f) in frames() {
        let rays = tofpipe_core::mesa::pixel_rays(&f).unwrap();
        let filter = JumpEdgeFilter::new(&rays, 176, 144, 5f64.to_radians());
        let range = f.channel("range").unwrap();
        let mut flags = Vec::new();
        filter.apply(range, &mut flags);
        let (w, h) = (176usize, 144usize);
        let (mut near, mut near_flag, mut smooth, mut smooth_flag) = (0, 0, 0, 0);
        for row in 2..h - 2 {
            for col in 2..w - 2 {
                let i = row * w + col;
                if !valid_range(range[i]) {
                    continue;
                }
                // Independent of the filter: the range span of the 5 x 5
                // window, relative to the pixel's range.
                let (mut lo, mut hi) = (f32::INFINITY, 0.0f32);
                for r in row - 2..=row + 2 {
                    for c in col - 2..=col + 2 {
                        let v = range[r * w + c];
                        if valid_range(v) {
                            lo = lo.min(v);
                            hi = hi.max(v);
                        }
                    }
                }
                let rel = (hi - lo) / range[i];
                if rel > 0.5 {
                    near += 1;
                    near_flag += flags[i] as usize;
                } else if rel < 0.05 {
                    smooth += 1;
                    smooth_flag += flags[i] as usize;
                }
            }
        }
        let fn_ = near_flag as f64 / near as f64;
        let fs = smooth_flag as f64 / smooth as f64;
        // Measured on these frames: 95-97 % near jumps, 0 % on smooth
        // surfaces. A pixel whose 5 x 5 window spans more than half its
        // range sits at a box edge; most such pixels have a neighbour
        // lined up with their ray, but not all (the window is wider than
        // the filter's 3 x 3), hence 80 %. Smooth surfaces (span under
        // 5 %) must stay almost unflagged.
        assert!(near > 1000, "{}: only {near} pixels near jumps", p.display());
        assert!(fn_ > 0.8, "{}: {fn_:.3} of {near} pixels near jumps flagged", p.display());
        assert!(fs < 0.02, "{}: {fs:.4} of {smooth} smooth pixels flagged", p.display());
    }
}
