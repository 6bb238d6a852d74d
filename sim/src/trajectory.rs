//! Camera trajectories: a route through the network (the camera follows the
//! pipe axis, along the arc through bends and along a fillet of one pipe
//! radius where the route turns at a junction) at constant speed and frame
//! rate, or an explicit list of poses.
//!
//! The camera frame is carried along the path by parallel transport (on a
//! circular arc: rotation about the arc's normal), starting level: x right,
//! y down (world -z where the pipe is not vertical), z forward. The mount
//! (offset from the axis, yaw, pitch) is applied on top.

use crate::error::Result;
use crate::network::{Network, NodeKind, STRAIGHT_TOLERANCE_DEG};
use crate::scene::Scene;
use glam::{DMat3, DQuat, DVec3};

#[derive(Debug, Clone)]
pub enum Piece {
    Line { start: DVec3, dir: DVec3, len: f64 },
    Arc { centre: DVec3, e1: DVec3, e2: DVec3, normal: DVec3, radius: f64, angle: f64 },
}

impl Piece {
    pub fn len(&self) -> f64 {
        match self {
            Piece::Line { len, .. } => *len,
            Piece::Arc { radius, angle, .. } => radius * angle,
        }
    }
    pub fn is_empty(&self) -> bool {
        self.len() <= 0.0
    }
    /// Point and the rotation carried from the piece start, at arc length `s`.
    fn at(&self, s: f64) -> (DVec3, DQuat) {
        match self {
            Piece::Line { start, dir, .. } => (*start + *dir * s, DQuat::IDENTITY),
            Piece::Arc { centre, e1, e2, normal, radius, .. } => {
                let phi = s / radius;
                (*centre + *radius * (phi.cos() * *e1 + phi.sin() * *e2), DQuat::from_axis_angle(*normal, phi))
            }
        }
    }
}

/// Where a pose is in the network: the run it is in and the node ahead.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Place {
    pub run: usize,
    /// The node at the end of `run` in the direction of travel.
    pub ahead: usize,
}

impl Place {
    /// Outside every pipe: a camera in a scene of objects alone.
    pub const OUTSIDE: Place = Place { run: usize::MAX, ahead: usize::MAX };

    /// Whether the pose is in a pipe run.
    pub fn in_pipe(&self) -> bool {
        self.run != usize::MAX
    }
}

/// Refuses a camera at `pos` inside a scene object or within 1 mm of its
/// surface (a camera cannot see from within a solid, and closer than its
/// near clip every ray would start behind the surface).
fn check_clear_of_objects(scene: &Scene, net: &Network, pos: DVec3, field: &str) -> Result<()> {
    if let Some(o) = net.objects.iter().find(|o| o.contains(pos, OBJECT_CLEARANCE_M)) {
        return Err(scene.field_err(
            field,
            format!(
                "{field}: the camera at {:?} is inside object {:?} (a {}) or within {} mm of it; move the camera or the object",
                pos.to_array(),
                o.id,
                o.kind(),
                OBJECT_CLEARANCE_M * 1e3
            ),
        ));
    }
    Ok(())
}

/// Clearance the camera must keep from a scene object's surface (m).
pub const OBJECT_CLEARANCE_M: f64 = 0.001;

/// One camera pose of the trajectory.
#[derive(Debug, Clone, Copy)]
pub struct CameraPose {
    pub time_s: f64,
    pub position: DVec3,
    /// Camera-to-world rotation.
    pub rotation: DQuat,
    pub place: Place,
}

impl CameraPose {
    pub fn forward(&self) -> DVec3 {
        self.rotation * DVec3::Z
    }
}

/// The camera's path: pieces with the run each lies in.
#[derive(Debug, Clone)]
pub struct RoutePath {
    pub pieces: Vec<(Piece, Place)>,
    /// Frame at the start of each piece (camera-to-world, before the mount).
    starts: Vec<DQuat>,
    pub total: f64,
}

fn level_frame(forward: DVec3) -> DQuat {
    let mut right = forward.cross(DVec3::Z);
    if right.length() < 1e-6 {
        right = forward.cross(DVec3::X);
    }
    let right = right.normalize();
    let down = forward.cross(right);
    DQuat::from_mat3(&DMat3::from_cols(right, down, forward)).normalize()
}

impl RoutePath {
    /// Builds the path of a route (already checked to name known nodes).
    pub fn build(net: &Network, route: &[usize], mut err: impl FnMut(usize, String) -> crate::SimError) -> Result<RoutePath> {
        let mut legs = Vec::new();
        for (i, w) in route.windows(2).enumerate() {
            let run = net.run_between(w[0], w[1]).ok_or_else(|| {
                err(i + 1, format!("route is not connected: no pipe joins {:?} and {:?}", net.nodes[w[0]].id, net.nodes[w[1]].id))
            })?;
            if i > 0 && legs.last().map(|&(r, _)| r) == Some(run) {
                return Err(err(i + 1, format!("route turns back along pipe {:?} at {:?}", net.runs[run].id, net.nodes[w[0]].id)));
            }
            legs.push((run, net.runs[run].dir_from(w[0])));
        }
        // Trim at each route node and the joint piece there.
        let n = route.len();
        let mut trim = vec![0.0; n];
        let mut joints: Vec<Option<Piece>> = vec![None; n];
        for k in 0..n {
            let node = &net.nodes[route[k]];
            if let NodeKind::Bend(b) = &node.kind {
                trim[k] = b.tangent;
            }
            if k == 0 || k == n - 1 {
                continue;
            }
            let (d_in, d_out) = (legs[k - 1].1, legs[k].1);
            let angle = d_in.dot(d_out).clamp(-1.0, 1.0).acos();
            let radius = match &node.kind {
                NodeKind::Bend(b) => b.major,
                NodeKind::Junction(_) if angle.to_degrees() > STRAIGHT_TOLERANCE_DEG => net.runs[legs[k - 1].0].radius,
                _ => continue,
            };
            let t = radius * (angle / 2.0).tan();
            trim[k] = t;
            let normal = d_in.cross(d_out).normalize();
            let turn = normal.cross(d_in).normalize();
            let start = node.position - d_in * t;
            joints[k] = Some(Piece::Arc { centre: start + turn * radius, e1: -turn, e2: d_in, normal, radius, angle });
        }
        let mut pieces = Vec::new();
        for (i, &(run, dir)) in legs.iter().enumerate() {
            let place = Place { run, ahead: route[i + 1] };
            let len = net.runs[run].length - trim[i] - trim[i + 1];
            if len < -1e-9 {
                return Err(err(i + 1, format!("pipe {:?} is too short for the turns at both its ends", net.runs[run].id)));
            }
            pieces.push((Piece::Line { start: net.nodes[route[i]].position + dir * trim[i], dir, len: len.max(0.0) }, place));
            if let Some(j) = joints[i + 1].take() {
                let next = legs[i + 1].0;
                pieces.push((j, Place { run: next, ahead: route[i + 2] }));
            }
        }
        let first_dir = legs[0].1;
        let mut starts = Vec::with_capacity(pieces.len());
        let mut q = level_frame(first_dir);
        for (p, _) in &pieces {
            starts.push(q);
            let (_, dq) = p.at(p.len());
            q = (dq * q).normalize();
        }
        let total = pieces.iter().map(|(p, _)| p.len()).sum();
        Ok(RoutePath { pieces, starts, total })
    }

    /// Position, rotation (before the mount) and place at arc length `s`.
    pub fn at(&self, s: f64) -> (DVec3, DQuat, Place) {
        let mut rem = s.clamp(0.0, self.total);
        for (i, (p, place)) in self.pieces.iter().enumerate() {
            if rem <= p.len() || i + 1 == self.pieces.len() {
                let (pos, dq) = p.at(rem.min(p.len()));
                return (pos, (dq * self.starts[i]).normalize(), *place);
            }
            rem -= p.len();
        }
        unreachable!("a route path has at least one piece")
    }
}

/// A scene's trajectory: its frames' poses, and for a route the pose at
/// any time (the sensor's taps are captured one after another while the
/// camera moves). Poses of a route are computed when asked for, so a long
/// trajectory (a high frame rate, a long route) costs nothing until its
/// frames are rendered.
#[derive(Debug, Clone)]
pub struct Trajectory {
    pub fps: f64,
    frames: Frames,
}

#[derive(Debug, Clone)]
enum Frames {
    /// Explicit poses (`[[trajectory.poses]]`), or a route of one pose.
    Listed(Vec<CameraPose>),
    /// `count` poses along a route, one every `1 / fps` seconds.
    Route { motion: RouteMotion, count: usize },
}

#[derive(Debug, Clone)]
struct RouteMotion {
    path: RoutePath,
    start: f64,
    speed: f64,
    offset: DVec3,
    mount: DQuat,
}

impl RouteMotion {
    fn at_time(&self, t: f64) -> CameraPose {
        let (pos, rot, place) = self.path.at(self.start + self.speed * t);
        CameraPose { time_s: t, position: pos + rot * self.offset, rotation: (rot * self.mount).normalize(), place }
    }
}

impl Trajectory {
    /// Number of frames.
    pub fn len(&self) -> usize {
        match &self.frames {
            Frames::Listed(p) => p.len(),
            Frames::Route { count, .. } => *count,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The pose of frame `i`, or `None` beyond the last frame.
    /// The pose of frame `index` of a render: a single-pose trajectory
    /// repeats its pose (at the frame's time), a longer one must have the
    /// frame.
    pub fn frame_pose(&self, index: usize) -> Result<CameraPose> {
        if self.len() == 1
            && let Some(mut p) = self.pose(0)
        {
            p.time_s = index as f64 / self.fps;
            return Ok(p);
        }
        self.pose(index).ok_or_else(|| crate::SimError::Render(format!("frame {index} is beyond the trajectory's {} frames", self.len())))
    }

    pub fn pose(&self, i: usize) -> Option<CameraPose> {
        match &self.frames {
            Frames::Listed(p) => p.get(i).copied(),
            Frames::Route { motion, count } => (i < *count).then(|| motion.at_time(i as f64 / self.fps)),
        }
    }

    /// The arc length along the route, in metres from its first node, of
    /// frame `i`'s pose (where the camera rides the route's axis); `None`
    /// for explicit poses, a route of a single pose, or beyond the last
    /// frame.
    pub fn route_arc_m(&self, i: usize) -> Option<f64> {
        match &self.frames {
            Frames::Route { motion, count } if i < *count => {
                Some((motion.start + motion.speed * (i as f64 / self.fps)).clamp(0.0, motion.path.total))
            }
            _ => None,
        }
    }

    /// Every frame's pose, computed as it is asked for.
    pub fn poses(&self) -> impl Iterator<Item = CameraPose> + '_ {
        (0..self.len()).filter_map(|i| self.pose(i))
    }

    /// True when the camera moves between frames (a route of more than one
    /// frame).
    pub fn moves(&self) -> bool {
        matches!(self.frames, Frames::Route { .. })
    }

    /// The pose at time `t` (s) after the first frame. Explicit poses do not
    /// move between frames: the nearest earlier frame's pose is returned.
    pub fn at_time(&self, t: f64) -> CameraPose {
        match &self.frames {
            Frames::Route { motion, .. } => motion.at_time(t),
            Frames::Listed(frames) => {
                let i = frames.iter().rposition(|p| p.time_s <= t).unwrap_or(0);
                match frames.get(i) {
                    Some(p) => CameraPose { time_s: t, ..*p },
                    None => CameraPose { time_s: t, position: DVec3::ZERO, rotation: DQuat::IDENTITY, place: Place { run: 0, ahead: 0 } },
                }
            }
        }
    }
}

/// All poses of a scene's trajectory (computed now: for tests and tools
/// that want them all; renders ask [`Trajectory::pose`] frame by frame).
pub fn poses(scene: &Scene, net: &Network) -> Result<Vec<CameraPose>> {
    Ok(trajectory(scene, net)?.poses().collect())
}

/// Smallest distance (m) the camera must keep from a pipe wall: the mount
/// offset plus this must stay inside the narrowest pipe of the route.
pub const MIN_WALL_CLEARANCE_M: f64 = 0.005;

/// The trajectory of a scene.
pub fn trajectory(scene: &Scene, net: &Network) -> Result<Trajectory> {
    let t = scene.file.trajectory.get_ref();
    let tspan = scene.file.trajectory.span();
    let mount = &t.mount;
    let mount_rot = DQuat::from_rotation_y(mount.yaw_deg.to_radians()) * DQuat::from_rotation_x(mount.pitch_deg.to_radians());
    let fps = match &t.fps {
        Some(f) if !(f.get_ref().is_finite() && *f.get_ref() > 0.0) => {
            return Err(scene.err(f.span(), format!("trajectory.fps = {}: must be a positive frame rate", f.get_ref())));
        }
        Some(f) => *f.get_ref(),
        None => 10.0,
    };
    if let Some(poses) = &t.poses {
        if t.route.is_some() {
            return Err(scene.err(poses.span(), "trajectory: give either `route` or `poses`, not both".into()));
        }
        let mut out = Vec::new();
        for (i, p) in poses.get_ref().iter().enumerate() {
            let field = |k: &str| format!("trajectory.poses[{i}].{k}");
            let pos = DVec3::from_array(p.position);
            let fwd = DVec3::from_array(p.look_at) - pos;
            if fwd.length() < 1e-9 {
                return Err(scene.field_err(&field("look_at"), format!("trajectory.poses[{i}]: look_at equals position")));
            }
            let base = match p.up {
                Some(up) => {
                    let fwd = fwd.normalize();
                    let right = fwd.cross(DVec3::from_array(up));
                    if right.length() < 1e-6 {
                        return Err(scene.field_err(
                            &field("up"),
                            format!(
                                "trajectory.poses[{i}].up = {up:?}: must not be zero or parallel to the view direction {:?}",
                                fwd.to_array()
                            ),
                        ));
                    }
                    let right = right.normalize();
                    DQuat::from_mat3(&DMat3::from_cols(right, fwd.cross(right), fwd))
                }
                None => level_frame(fwd.normalize()),
            };
            let place = if net.runs.is_empty() {
                Place::OUTSIDE
            } else {
                locate(net, pos, fwd).ok_or_else(|| {
                    scene.field_err(&field("position"), format!("trajectory.poses[{i}]: position {:?} is not inside any pipe", p.position))
                })?
            };
            check_clear_of_objects(scene, net, pos, &field("position"))?;
            if let Some(o) = net.obstacles.iter().find(|o| o.contains(pos)) {
                return Err(scene.field_err(
                    &field("position"),
                    format!("trajectory.poses[{i}]: position {:?} is inside obstacle {:?}", p.position, o.id),
                ));
            }
            out.push(CameraPose {
                time_s: p.time_s.unwrap_or(i as f64 / fps),
                position: pos,
                rotation: (base * mount_rot).normalize(),
                place,
            });
        }
        return Ok(Trajectory { frames: Frames::Listed(out), fps });
    }
    let route =
        t.route.as_ref().ok_or_else(|| scene.err(tspan.clone(), "trajectory needs a `route` (list of node ids) or `poses`".into()))?;
    let ids = route.get_ref();
    if ids.len() < 2 {
        return Err(scene.err(route.span(), "trajectory.route needs at least two node ids".into()));
    }
    let mut nodes = Vec::new();
    for id in ids {
        nodes.push(
            *net.node_index
                .get(id.get_ref())
                .ok_or_else(|| scene.err(id.span(), format!("trajectory.route: {:?} is not a node id", id.get_ref())))?,
        );
    }
    let path = RoutePath::build(net, &nodes, |i, m| scene.err(ids[i].span(), format!("trajectory.route: {m}")))?;
    let speed = match &t.speed_mps {
        Some(v) if !(v.get_ref().is_finite() && *v.get_ref() > 0.0) => {
            return Err(scene.err(v.span(), format!("trajectory.speed_mps = {}: must be a positive speed", v.get_ref())));
        }
        Some(v) => *v.get_ref(),
        None => 0.3,
    };
    let start = t.start_m.as_ref().map(|s| *s.get_ref()).unwrap_or(0.0);
    let end = t.end_m.as_ref().map(|s| *s.get_ref()).unwrap_or(path.total);
    if !(0.0..=path.total + 1e-9).contains(&start) {
        let span = t.start_m.as_ref().map(|s| s.span()).unwrap_or(tspan);
        return Err(scene.err(span, format!("trajectory.start_m = {start}: must lie on the route, 0..{:.3} m", path.total)));
    }
    if !(start..=path.total + 1e-9).contains(&end) {
        let span = t.end_m.as_ref().map(|s| s.span()).unwrap_or(tspan);
        return Err(scene
            .err(span, format!("trajectory.end_m = {end}: must lie between start_m = {start} and the route's end, {:.3} m", path.total)));
    }
    // The camera rides the axis at the mount offset: it must stay inside the
    // narrowest pipe it passes.
    let off = DVec3::new(mount.offset_m[0], mount.offset_m[1], 0.0);
    let narrowest = path.pieces.iter().map(|(_, place)| net.runs[place.run].inscribed_radius()).fold(f64::INFINITY, f64::min);
    if off.length() + MIN_WALL_CLEARANCE_M >= narrowest {
        return Err(scene.field_err(
            "trajectory.mount.offset_m",
            format!(
                "trajectory.mount.offset_m = {:?}: puts the camera {:.3} m from the axis, outside the free space of the narrowest pipe on the route (radius {narrowest} m, keep {MIN_WALL_CLEARANCE_M} m from the wall)",
                mount.offset_m,
                off.length()
            ),
        ));
    }
    // Bounded by the ranges of speed, fps and route length (scene::LIMITS).
    let step = speed / fps;
    let count = ((end - start) / step + 1e-9).floor() as usize + 1;
    let motion = RouteMotion { path, start, speed, offset: off, mount: mount_rot };
    let first = motion.at_time(0.0);
    if let Some(o) = net.obstacles.iter().find(|o| o.contains(first.position)) {
        let span = t.start_m.as_ref().map(|s| s.span()).unwrap_or(tspan);
        return Err(
            scene.err(span, format!("trajectory: the camera starts inside obstacle {:?}; start the route before or after it", o.id))
        );
    }
    check_clear_of_objects(scene, net, first.position, "trajectory.start_m")?;
    // A single pose stands still: repeated frames are noise draws.
    let frames = if count == 1 { Frames::Listed(vec![first]) } else { Frames::Route { motion, count } };
    Ok(Trajectory { frames, fps })
}

/// The run whose interior contains `p` (nearest axis), and the node ahead
/// when looking along `fwd`.
pub fn locate(net: &Network, p: DVec3, fwd: DVec3) -> Option<Place> {
    let mut best: Option<(f64, usize)> = None;
    for (ri, r) in net.runs.iter().enumerate() {
        let a = net.nodes[r.from].position;
        let s = (p - a).dot(r.dir);
        if s < -1e-9 || s > r.length + 1e-9 {
            continue;
        }
        let d = (p - a - r.dir * s).length();
        if d < r.radius && best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, ri));
        }
    }
    best.map(|(_, run)| {
        let r = &net.runs[run];
        Place { run, ahead: if fwd.dot(r.dir) >= 0.0 { r.to } else { r.from } }
    })
}
