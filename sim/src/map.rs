//! The landmark map of a scene's route ([`tofpipe_core::map::LandmarkMap`]):
//! what a robot driving the route would be given beforehand to localise
//! itself by (the pipe-navigation paper, section 3.3).
//!
//! The route is the scene's `trajectory.route`, its path
//! ([`RoutePath`]) the one the camera follows: straight along each run's
//! axis, along the arc through bends and along a fillet of one pipe radius
//! where the route turns at a junction. Arc length `s` runs along that path
//! from the route's first node; a frame's `truth.route_arc_m` is its `s`.
//!
//! - **Runs**: consecutive pieces of the path in the same pipe run (a run
//!   is entered where the bend or fillet into it begins, as in the frames'
//!   `truth.run`) make one [`MapRun`] spanning their arc lengths.
//! - **Landmarks**: for each run, those of the node ahead with the
//!   definitions of the per-frame truth ([`crate::truth::frame_truth`]): a
//!   bend's at the start of its arc, a junction's openings (every pipe at
//!   the node but the one the camera is in and the one straight on, the one
//!   the route turns into included: the camera sees it as an opening) at
//!   the near point of the opening's edge ([`opening_near_h`]), sided by
//!   the theta the camera sees them at ([`Side::of_theta`]). Its `arc_m` is
//!   the arc length at the start of the run's straight piece plus the
//!   near point's h along the run's axis from there: on the run's straight
//!   piece, with the camera on the axis looking along it, `arc_m - s` is
//!   exactly the truth's `distance_m`. On a bend or fillet the truth
//!   measures h along the next run's axis from where the focal plane
//!   crosses it, which is not the distance along the curve: with the
//!   camera an angle `psi` before the end of an arc of radius `R`, the
//!   truth's distance exceeds `arc_m - s` by
//!   `R (sin psi + (1 - cos psi) tan psi - psi)` (13 cm at the start of the
//!   45 degree, 0.6 m bend of `network.toml`, 0 at its end).
//!
//! Landmarks beyond the route's ends (junction openings at its last node)
//! are left out: the robot never gets to them.

use crate::error::{Result, SimError};
use crate::network::{Network, NodeKind, STRAIGHT_TOLERANCE_DEG};
use crate::scene::Scene;
use crate::trajectory::{Piece, RoutePath};
use crate::truth::opening_near_h;
use glam::{DQuat, DVec3};
use tofpipe_core::dataset::LandmarkKind;
use tofpipe_core::map::{LandmarkMap, MapLandmark, MapRun};
use tofpipe_core::pipe::theta_of;
use tofpipe_core::track::Side;

/// Computed arc lengths within this of the route's ends are taken as the
/// end (a bend at the route's last node starts exactly where it ends, up
/// to rounding).
const END_TOLERANCE_M: f64 = 1e-9;

/// The path of the scene's `trajectory.route`.
pub fn route_path(scene: &Scene, net: &Network) -> Result<RoutePath> {
    let t = scene.file.trajectory.get_ref();
    let Some(route) = &t.route else {
        return Err(scene
            .field_err("trajectory", "trajectory: a landmark map needs a `route` (list of node ids); explicit `poses` have none".into()));
    };
    let ids = route.get_ref();
    if ids.len() < 2 {
        return Err(scene.err(route.span(), "trajectory.route needs at least two node ids".into()));
    }
    let mut nodes = Vec::with_capacity(ids.len());
    for id in ids {
        nodes.push(
            *net.node_index
                .get(id.get_ref())
                .ok_or_else(|| scene.err(id.span(), format!("trajectory.route: {:?} is not a node id", id.get_ref())))?,
        );
    }
    RoutePath::build(net, &nodes, |i, m| scene.err(ids[i].span(), format!("trajectory.route: {m}")))
}

/// The landmark map of a scene's route (module docs).
pub fn landmark_map(scene: &Scene, net: &Network) -> Result<LandmarkMap> {
    let path = route_path(scene, net)?;
    let mount = &scene.file.trajectory.get_ref().mount;
    let mount_rot = DQuat::from_rotation_y(mount.yaw_deg.to_radians()) * DQuat::from_rotation_x(mount.pitch_deg.to_radians());
    let total = path.total;
    let mut runs: Vec<MapRun> = Vec::new();
    let mut landmarks: Vec<MapLandmark> = Vec::new();
    let mut s = 0.0;
    let mut i = 0;
    while i < path.pieces.len() {
        // The pieces of one visit of a run, and where its straight piece starts.
        let place = path.pieces[i].1;
        let start = s;
        let mut line: Option<(f64, DVec3, f64)> = None;
        while i < path.pieces.len() && path.pieces[i].1.run == place.run {
            let (piece, _) = &path.pieces[i];
            if let Piece::Line { start: p0, len, .. } = piece {
                line = Some((s, *p0, *len));
            }
            s += piece.len();
            i += 1;
        }
        let run = &net.runs[place.run];
        runs.push(MapRun { id: run.id.clone(), start_m: start, end_m: if i == path.pieces.len() { total } else { s } });
        let Some((s0, p0, len)) = line else { continue };
        // The run's axis in the direction of travel, and the camera's
        // rotation on its straight piece (the truth's theta depends on it).
        let u = if run.to == place.ahead { run.dir } else { -run.dir };
        let (_, rot, _) = path.at(s0 + 0.5 * len);
        let to_cam = (rot * mount_rot).normalize().inverse();
        let side = |v: DVec3| Side::of_theta(theta_of(to_cam * (v - u * v.dot(u)), to_cam * u));
        let arc_of = |p: DVec3| s0 + (p - p0).dot(u);
        let node = &net.nodes[place.ahead];
        let q = node.position;
        let mut found: Vec<(String, LandmarkKind, Side, f64)> = Vec::new();
        match &node.kind {
            NodeKind::Bend(b) => found.push((format!("{}:bend", node.id), LandmarkKind::Bend, side(b.turn), arc_of(q - u * b.tangent))),
            NodeKind::Junction(j) => {
                for &k in &node.runs {
                    if k == place.run {
                        continue;
                    }
                    let dk = net.runs[k].dir_from(place.ahead);
                    if dk.dot(u).clamp(-1.0, 1.0).acos().to_degrees() < STRAIGHT_TOLERANCE_DEG {
                        continue; // straight on: no opening
                    }
                    if let Some(x) = opening_near_h(u, run.radius, dk, net.runs[k].radius) {
                        found.push((format!("{}:{}", node.id, net.runs[k].id), j.kind, side(dk), arc_of(q) + x));
                    }
                }
            }
            _ => {}
        }
        for (id, kind, side, arc) in found {
            if arc < -END_TOLERANCE_M || arc > total + END_TOLERANCE_M {
                continue;
            }
            landmarks.push(MapLandmark { id, kind, side, arc_m: arc.clamp(0.0, total) });
        }
    }
    landmarks.sort_by(|a, b| a.arc_m.total_cmp(&b.arc_m));
    LandmarkMap::new(scene.file_name(), runs, landmarks).map_err(|e| match e {
        tofpipe_core::CoreError::Field { field, message, .. } => SimError::Input {
            path: scene.path.clone(),
            line: None,
            message: format!("the route's landmark map is not valid: {field}: {message}"),
        },
        e => SimError::Core(e),
    })
}

/// Loads a scene file and derives its map.
pub fn scene_map(scene_path: &std::path::Path) -> Result<LandmarkMap> {
    let scene = Scene::load(scene_path)?;
    let net = Network::build(&scene)?;
    landmark_map(&scene, &net)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(name: &str) -> Scene {
        Scene::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../scenes/{name}.toml"))).unwrap()
    }

    #[test]
    fn network_map_by_hand() {
        // scenes/network.toml: 1 -> 2 is 3 m; the 45 degree bend at 2 (R =
        // 0.6 m) trims R tan(22.5 deg) = 0.24853 m from both runs and adds
        // an arc of R pi/4 = 0.47124 m; 2 -> 3 and 3 -> 4 are 3 m each (the
        // Y at 3 is straight through); the T at 4 turns 90 degrees along a
        // fillet of r = 0.2 m (trim 0.2 m, arc 0.31416 m); 4 -> 5 is 2 m,
        // and the 90 degree bend at 5 trims R tan 45 = 0.6 m.
        let s = scene("network");
        let net = Network::build(&s).unwrap();
        let m = landmark_map(&s, &net).unwrap();
        let t45 = 0.6 * (std::f64::consts::PI / 8.0).tan();
        let a1 = 3.0 - t45;
        let a2 = a1 + 0.6 * std::f64::consts::FRAC_PI_4;
        let a3 = a2 + 3.0 - t45;
        let a4 = a3 + 3.0 - 0.2;
        let a5 = a4 + 0.2 * std::f64::consts::FRAC_PI_2;
        let end = a5 + 2.0 - 0.2 - 0.6;
        let ids: Vec<&str> = m.runs.iter().map(|r| r.id.as_str()).collect();
        assert_eq!(ids, ["1-2", "2-3", "3-4", "4-5"]);
        // Node coordinates are given to 1e-6 m.
        let close = |a: f64, b: f64| (a - b).abs() < 1e-5;
        for (r, (lo, hi)) in m.runs.iter().zip([(0.0, a1), (a1, a3), (a3, a4), (a4, end)]) {
            assert!(close(r.start_m, lo) && close(r.end_m, hi), "{r:?} vs {lo} {hi}");
        }
        // (By id: the T's two openings share their arc up to rounding.)
        let mut lms = m.landmarks.clone();
        lms.sort_by(|a, b| a.id.cmp(&b.id));
        let lm: Vec<(&str, LandmarkKind, Side)> = lms.iter().map(|l| (l.id.as_str(), l.kind, l.side)).collect();
        // Bend 2 turns left, the Y's branch to 8 leaves on the left, the T
        // opens left (to 7) and right (to 5), bend 5 turns right.
        assert_eq!(
            lm,
            [
                ("2:bend", LandmarkKind::Bend, Side::Left),
                ("3:3-8", LandmarkKind::YJunction, Side::Left),
                ("4:4-5", LandmarkKind::TJunction, Side::Right),
                ("4:4-7", LandmarkKind::TJunction, Side::Left),
                ("5:bend", LandmarkKind::Bend, Side::Right),
            ]
        );
        // Y seen along the main pipe: (1 - sqrt 2) r before node 3; T from
        // its stem: r before node 4 (= where the fillet starts).
        let y = a3 - (2f64.sqrt() - 1.0) * 0.2;
        let arcs = [a1, y, a4, a4, end];
        for (l, a) in lms.iter().zip(arcs) {
            assert!(close(l.arc_m, a), "{} at {} vs {a}", l.id, l.arc_m);
        }
    }

    #[test]
    fn a_scene_without_a_route_has_no_map() {
        let s = scene("straight");
        let net = Network::build(&s).unwrap();
        // straight.toml has a route of one pose: still a map (of its
        // route); a scene of explicit poses has none.
        assert!(landmark_map(&s, &net).is_ok());
        let text = "format = \"tofpipe-scene\"\nversion = 1\n[[nodes]]\nid = \"a\"\nposition = [0.0, 0.0, 0.0]\n[[nodes]]\nid = \"b\"\nposition = [2.0, 0.0, 0.0]\n[[pipes]]\nid = \"p\"\nfrom = \"a\"\nto = \"b\"\n[trajectory]\n[[trajectory.poses]]\nposition = [0.5, 0.0, 0.0]\nlook_at = [1.0, 0.0, 0.0]\n";
        let s = Scene::parse(text, std::path::Path::new("poses.toml")).unwrap();
        let net = Network::build(&s).unwrap();
        let e = landmark_map(&s, &net).unwrap_err().to_string();
        assert!(e.starts_with("poses.toml:13: trajectory: a landmark map needs a `route`"), "{e}");
    }
}
