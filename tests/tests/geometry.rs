//! The ideal renderer against analytic geometry computed here, independently
//! of the simulator's geometry code.

mod common;
use common::*;
use glam::DVec3;
use tofpipe_core::frame::{Label, channels as ch};

/// `straight.toml`: camera on the axis at the entrance of a pipe of radius
/// 0.20 m whose end wall is 3.00 m ahead. In the camera frame the axis is z,
/// so a wall pixel's range is r / sqrt(dx^2 + dy^2) and the end wall's is
/// 3 / dz; cos(theta) is sqrt(dx^2 + dy^2) on the wall and dz on the end.
#[test]
fn straight_pipe_matches_ray_cylinder_and_ray_plane() {
    let r = renderer("straight", "ideal", &[]);
    let f = r.render(0, 1).unwrap().frame;
    let cam = &r.camera;
    let (gt, range, amp, label) = (
        f.channel(ch::GT_RANGE).unwrap(),
        f.channel(ch::RANGE).unwrap(),
        f.channel(ch::AMPLITUDE).unwrap(),
        f.channel(ch::GT_LABEL).unwrap(),
    );
    let (mut walls, mut ends) = (0, 0);
    for row in 0..cam.height {
        for col in 0..cam.width {
            let i = row * cam.width + col;
            let d = cam.pixel_ray(col, row);
            let rho = d.x.hypot(d.y);
            let t_wall = 0.2 / rho;
            let (t, cos, want) = if t_wall * d.z < 3.0 { (t_wall, rho, Label::PipeWall) } else { (3.0 / d.z, d.z, Label::EndWall) };
            if want == Label::PipeWall {
                walls += 1
            } else {
                ends += 1
            }
            assert_eq!(label[i], want.code(), "pixel ({col},{row})");
            // 0.1 mm: the bound; f32 storage of ~3 m is exact to 0.2 um.
            assert!((gt[i] as f64 - t).abs() < 1e-4, "gt.range ({col},{row}): {} vs {t}", gt[i]);
            assert!((range[i] as f64 - t).abs() < 1e-4, "range ({col},{row}): {} vs {t}", range[i]);
            let a = 0.5 * 1.0 * cos / (t * t);
            // 1e-4 relative: f32 storage is 6e-8 relative.
            assert!(((amp[i] as f64 - a) / a).abs() < 1e-4, "amplitude ({col},{row}): {} vs {a}", amp[i]);
        }
    }
    assert!(walls > 20_000 && ends > 400, "walls {walls}, ends {ends}");
}

/// In the T seen from its stem (axis x, node at x = 4, crossing pipe along
/// y, closed at y = +-1.5), a ray whose stem-wall crossing lies inside the
/// crossing pipe must pass into it: its hit is then the crossing pipe's wall
/// (distance from the crossing axis 0.2) or one of its end caps, farther than
/// the stem wall would have been.
#[test]
fn rays_into_t_opening_enter_the_crossing_pipe() {
    let r = renderer("t_junction", "ideal", &[]);
    let k = 40;
    let out = r.render(k, 1).unwrap();
    let pose = out.pose;
    let f = out.frame;
    let cam = &r.camera;
    let (gt, label) = (f.channel(ch::GT_RANGE).unwrap(), f.channel(ch::GT_LABEL).unwrap());
    let node = DVec3::new(4.0, 0.0, 0.0);
    let (mut into, mut checked_wall) = (0, 0);
    for row in 0..cam.height {
        for col in 0..cam.width {
            let i = row * cam.width + col;
            let d = pose.rotation * cam.pixel_ray(col, row);
            let o = pose.position;
            // Stem wall crossing (stem axis = world x through the origin).
            let rho = d.y.hypot(d.z);
            let t_stem = (0.2 - o.y.hypot(o.z)) / rho; // camera is on the axis
            let p = o + d * t_stem;
            let q = p - node;
            let in_crossing = q.x.hypot(q.z) < 0.2 - 1e-6 && q.y.abs() < 1.5;
            if !in_crossing || p.x < 3.8 - 1e-6 {
                continue;
            }
            into += 1;
            let l = label[i];
            assert!(l == Label::BranchOrBend.code() || l == Label::EndWall.code(), "({col},{row}) label {l}");
            assert!(gt[i] as f64 > t_stem, "({col},{row}) {} <= stem {t_stem}", gt[i]);
            // Exit through the crossing cylinder (axis y through the node):
            // |(o + t d - node)_xz| = 0.2, larger root.
            let w = o - node;
            let a = d.x * d.x + d.z * d.z;
            let b = 2.0 * (w.x * d.x + w.z * d.z);
            let c = w.x * w.x + w.z * w.z - 0.04;
            let t_exit = (-b + (b * b - 4.0 * a * c).sqrt()) / (2.0 * a);
            let y_exit = (o + d * t_exit).y;
            if y_exit.abs() < 1.5 {
                assert_eq!(l, Label::BranchOrBend.code());
                assert!((gt[i] as f64 - t_exit).abs() < 1e-4, "({col},{row}) {} vs {t_exit}", gt[i]);
                checked_wall += 1;
            } else {
                assert_eq!(l, Label::EndWall.code(), "({col},{row})");
                let t_cap = (1.5f64.copysign(d.y) - o.y) / d.y;
                assert!((gt[i] as f64 - t_cap).abs() < 1e-4);
            }
        }
    }
    assert!(into > 500 && checked_wall > 300, "into {into}, wall {checked_wall}");
}

/// The Y: main pipe along x, branch at 45 degrees to the right (-y) from
/// the node at x = 4. A ray crossing the main wall inside the branch pipe
/// continues into the branch.
#[test]
fn rays_into_y_opening_enter_the_branch() {
    let r = renderer("y_junction", "ideal", &[]);
    let out = r.render(60, 1).unwrap();
    let pose = out.pose;
    let f = out.frame;
    let cam = &r.camera;
    let (gt, label) = (f.channel(ch::GT_RANGE).unwrap(), f.channel(ch::GT_LABEL).unwrap());
    let node = DVec3::new(4.0, 0.0, 0.0);
    let b = DVec3::new(1.0, -1.0, 0.0).normalize();
    let mut into = 0;
    for row in 0..cam.height {
        for col in 0..cam.width {
            let i = row * cam.width + col;
            let d = pose.rotation * cam.pixel_ray(col, row);
            let o = pose.position;
            let t_main = 0.2 / d.y.hypot(d.z);
            let p = o + d * t_main;
            if p.x > 6.0 {
                continue;
            }
            let q = p - node;
            let s = q.dot(b);
            let in_branch = s > 0.0 && s < 2.0 && (q - b * s).length() < 0.2 - 1e-6;
            if !in_branch {
                assert!((gt[i] as f64 - t_main).abs() < 1e-4 || label[i] != Label::PipeWall.code(), "({col},{row})");
                continue;
            }
            into += 1;
            assert!(label[i] == Label::BranchOrBend.code() || label[i] == Label::EndWall.code(), "({col},{row}) label {}", label[i]);
            assert!(gt[i] as f64 > t_main, "({col},{row})");
            // The hit lies on the branch wall (0.2 from its axis) or its cap.
            let h = o + d * gt[i] as f64 - node;
            let sh = h.dot(b);
            let dist = (h - b * sh).length();
            assert!((dist - 0.2).abs() < 1e-5 || (sh - 2.0).abs() < 1e-5, "({col},{row}) dist {dist} s {sh}");
        }
    }
    assert!(into > 300, "into {into}");
}

/// The landmark distance of `t_junction.toml` starts at 2.5 m and falls by
/// speed / fps = 0.03 m per frame; both openings are seen, left (theta 0)
/// and right (theta pi).
#[test]
fn t_junction_landmark_distance_falls_by_speed_over_fps() {
    let r = renderer("t_junction", "ideal", &[]);
    assert_eq!(r.len(), 74);
    for k in 0..r.len() {
        let t = tofpipe_sim::truth::frame_truth(&r.net, &r.pose(k).unwrap());
        assert_eq!(t.landmarks.len(), 2, "frame {k}");
        for lm in &t.landmarks {
            let want = 2.5 - 0.03 * k as f64;
            // 1e-9: the edge search is exact to golden-section tolerance.
            assert!((lm.distance_m - want).abs() < 1e-7, "frame {k} {}: {} vs {want}", lm.id, lm.distance_m);
        }
        let mut th: Vec<f64> = t.landmarks.iter().map(|l| l.theta_rad).collect();
        th.sort_by(f64::total_cmp);
        assert!(th[0].abs() < 1e-9 && (th[1] - std::f64::consts::PI).abs() < 1e-9, "{th:?}");
        let axis = t.pipe_axis.unwrap();
        assert!(axis.x0.abs() < 1e-9 && axis.y1.abs() < 1e-9 && (axis.r - 0.2).abs() < 1e-12);
    }
}

/// Bends: every hit on the torus lies one pipe radius from the bend's axis
/// arc (computed here from the scene's numbers: 90 degrees, centre at
/// (2.9, -0.6), radius 0.6).
#[test]
fn bend_hits_lie_on_the_torus() {
    let r = renderer("bend90", "ideal", &[]);
    let mut on_torus = 0;
    for k in [0, 40, 73] {
        let out = r.render(k, 1).unwrap();
        let f = out.frame;
        let gt = f.channel(ch::GT_RANGE).unwrap();
        for row in 0..r.camera.height {
            for col in 0..r.camera.width {
                let i = row * r.camera.width + col;
                let p = out.pose.position + out.pose.rotation * r.camera.pixel_ray(col, row) * gt[i] as f64;
                let c = DVec3::new(2.9, -0.6, 0.0);
                let q = p - c;
                let in_quadrant = q.x >= -1e-9 && q.y >= -1e-9;
                if !in_quadrant {
                    continue;
                }
                let rho = q.x.hypot(q.y) - 0.6;
                let dist = rho.hypot(q.z);
                // 1e-5 m: the bound; quartic roots are polished to f64.
                assert!((dist - 0.2).abs() < 1e-5, "frame {k} ({col},{row}): {dist}");
                on_torus += 1;
            }
        }
    }
    assert!(on_torus > 5000, "{on_torus}");
}

/// Poses between frames (for taps captured while the camera moves) lie on
/// the route at speed x time, through the bend's arc too.
#[test]
fn pose_between_frames_moves_at_the_route_speed() {
    let r = renderer("bend90", "ideal", &[]);
    let (a, b) = (r.trajectory.at_time(0.0), r.trajectory.at_time(0.05));
    // Straight part: 0.30 m/s x 0.05 s = 15 mm along +x.
    assert!(((b.position - a.position) - DVec3::new(0.015, 0.0, 0.0)).length() < 1e-12);
    // Far along: the camera is on the bend's arc (centre (2.9, -0.6), radius 0.6).
    let s_arc = 0.3; // 0.3 m into the arc
    let t = (2.9 - 0.4 + s_arc) / 0.3;
    let p = r.trajectory.at_time(t);
    let q = p.position - DVec3::new(2.9, -0.6, 0.0);
    assert!((q.length() - 0.6).abs() < 1e-9, "{}", q.length());
    // Parallel transport: the camera looks along the arc's tangent.
    let phi = s_arc / 0.6;
    let tangent = DVec3::new(phi.cos(), -phi.sin(), 0.0);
    assert!((p.forward() - tangent).length() < 1e-9);
}

/// The camera mount: 5 cm to the right of the axis and yawed 10 degrees to
/// the right, the axis appears 5 cm to the camera's left at the focal plane
/// and runs leftwards by tan(10 deg) per metre: the seed's five cylinder
/// parameters say exactly that.
#[test]
fn camera_mount_offset_and_yaw_show_in_the_pipe_axis_truth() {
    let text = std::fs::read_to_string(scene_path("straight"))
        .unwrap()
        .replace("end_m = 0.0          # one pose", "end_m = 0.5\n[trajectory.mount]\noffset_m = [0.05, 0.0]\nyaw_deg = 10.0");
    let r = renderer_from_text(&text, "ideal");
    let t = tofpipe_sim::truth::frame_truth(&r.net, &r.pose(0).unwrap());
    let a = t.pipe_axis.unwrap();
    let yaw = 10f64.to_radians();
    // Axis point at z = 0 in the camera frame: the camera centre is 5 cm
    // right of the axis (before the yaw), so the axis crosses the focal
    // plane at x = -0.05 / cos(yaw).
    assert!((a.x0 + 0.05 / yaw.cos()).abs() < 1e-9, "{a:?}");
    assert!(((a.x1 - a.x0) + yaw.tan()).abs() < 1e-9, "{a:?}");
    assert!(a.y0.abs() < 1e-12 && a.y1.abs() < 1e-12);
    // The renderer agrees: the pixel looking straight along the axis
    // direction sees the end wall, whose distance is then 3 m along it.
    let f = r.render(0, 1).unwrap().frame;
    let dir = glam::DVec3::new(-yaw.sin(), 0.0, yaw.cos());
    let (u, v) = r.camera.project(dir).unwrap();
    let gt = f.at("gt.range", u.round() as usize, v.round() as usize).unwrap() as f64;
    // The ray from 5 cm beside the axis, parallel to it, hits the end wall
    // after the 3 m run (to within the pixel's 0.3 degree offset from the
    // exact direction: < 2 mm over 3 m).
    assert!((gt - 3.0).abs() < 2e-3, "{gt}");
}
