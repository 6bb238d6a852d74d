//! The pipe network built from a scene: every run's cylinder (trimmed where a
//! bend joins), every bend's torus section, every junction's main pipe and
//! branch, the end caps and the obstacles, in world coordinates.
//!
//! Junctions: of the three runs at a degree-3 node, the two that are most
//! nearly straight through form the main pipe; the third is the branch. All
//! three cylinders end at the node point on the main axis, and because the
//! free space is the union of the pipe interiors ([`crate::geometry`]), the
//! part of the main wall inside the branch is cut away (the opening) and the
//! part of the branch inside the main pipe is not there. A branch meeting
//! the main pipe within [`T_JUNCTION_TOLERANCE_DEG`] of 90 degrees makes a
//! T-junction, otherwise a Y-junction.
//!
//! Bends: at a degree-2 node where the direction changes by alpha, both runs
//! are shortened by the tangent length `R tan(alpha / 2)` and a torus
//! section of major radius `R` (the bend radius, on the axis) joins them.
//!
//! Sections ([`Section`]): round pipes, and rectangular ducts (the 500 x 600
//! mm duct of the laser-ring paper section 6.3). A rect duct's rectangle is
//! centred on the axis, `width` along the pipe frame's left, `height` along
//! its up ([`Run::left`], [`Run::up`]). Rect ducts may end open or closed,
//! join rect ducts of the same size straight on or in a bend whose sweep
//! keeps the rectangle's axes those of the next duct; they may not meet a
//! junction or a round pipe (refused with the pipe's `shape` line).
//!
//! Deformations ([`crate::deform`]): dents, bulges and ovality of round
//! pipes. A deformed pipe may not meet a junction; an oval one not a bend
//! either (its section would not match the torus); dents and bulges must
//! lie on the straight part of the pipe, so its ends stay round (or
//! elliptical) where it meets the next piece.

use crate::deform::{self, Deform, Patch, RunFrame};
use crate::error::{Result, SimError};
use crate::pattern::{Pattern, Perimeter, WallPatterns};
use crate::scene::{EndKind, ObstacleKind, PipeShape, Scene};
use glam::DVec3;
use std::collections::HashMap;
use tofpipe_core::dataset::LandmarkKind;

/// Two pipes at a node are "straight through" if their directions differ
/// from opposite by less than this.
pub const STRAIGHT_TOLERANCE_DEG: f64 = 10.0;
/// A branch within this of perpendicular to the main pipe makes a T.
pub const T_JUNCTION_TOLERANCE_DEG: f64 = 15.0;
/// Smallest angle between a branch and the main pipe that the junction
/// geometry supports (the branch cylinder ends on the main axis).
pub const MIN_BRANCH_ANGLE_DEG: f64 = 30.0;
/// Direction changes below this at a degree-2 node need no bend.
pub const BEND_MIN_DEG: f64 = 0.5;

/// The cross-section of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Section {
    /// Circular, of the run's `radius` (and its [`Run::deform`]).
    Round,
    /// Rectangular, `width` along the pipe frame's left, `height` along its
    /// up (m), centred on the axis.
    Rect { width: f64, height: f64 },
}

#[derive(Debug, Clone)]
pub struct Run {
    pub id: String,
    pub from: usize,
    pub to: usize,
    /// Round pipes: the nominal radius. Rect ducts: the inscribed radius
    /// `min(width, height) / 2`, the largest circle about the axis inside
    /// the free space, so the checks that the camera or an obstacle lies
    /// inside a pipe stay on the safe side, and the truth's pipe axis
    /// (`FrameTruth::pipe_axis.r`) is that circle's.
    pub radius: f64,
    pub albedo: f64,
    /// Unit direction from `from` to `to`.
    pub dir: DVec3,
    /// Node-to-node length.
    pub length: f64,
    /// Cut back from each end by a bend's tangent length.
    pub trim_from: f64,
    pub trim_to: f64,
    /// Down in the pipe's cross-section (world -z made perpendicular to the
    /// axis), for obstacles resting on the bottom; `None` for vertical runs.
    pub down: Option<DVec3>,
    /// The pipe frame's left and up (unit, perpendicular to `dir`), seen
    /// looking from `from` to `to`: up is `-down` (world up made
    /// perpendicular to the axis; for vertical runs world +x made
    /// perpendicular), left = up x dir. Azimuths (dents, patterns) are
    /// measured from left towards up, as in the project's pipe frame.
    pub left: DVec3,
    pub up: DVec3,
    pub section: Section,
    /// Deformations (round pipes; empty for an ideal cylinder).
    pub deform: Deform,
    /// The tessellation grid of a deformed run ([`deform::grid`]).
    pub grid: Option<deform::Grid>,
    /// Albedo patterns on the wall, `None` without any.
    pub patterns: Option<WallPatterns>,
}

impl Run {
    /// Start and end of the cylinder actually in the scene.
    pub fn cylinder_ends(&self, nodes: &[Node]) -> (DVec3, DVec3) {
        let a = nodes[self.from].position + self.dir * self.trim_from;
        let b = nodes[self.to].position - self.dir * self.trim_to;
        (a, b)
    }

    /// The other node of this run.
    pub fn other(&self, node: usize) -> usize {
        if self.from == node { self.to } else { self.from }
    }

    /// Direction of this run pointing away from `node`.
    pub fn dir_from(&self, node: usize) -> DVec3 {
        if self.from == node { self.dir } else { -self.dir }
    }

    /// The cross-section frame, with origin at the `from` node.
    pub fn frame(&self, nodes: &[Node]) -> RunFrame {
        RunFrame { origin: nodes[self.from].position, dir: self.dir, left: self.left, up: self.up }
    }

    /// Radius of the largest circle about the axis that stays inside the
    /// free space everywhere along the run (a lower bound where dents
    /// overlap): the inscribed radius of a rect duct, the minor semi-axis
    /// less the deepest dents of a deformed pipe.
    pub fn inscribed_radius(&self) -> f64 {
        match self.section {
            Section::Rect { .. } => self.radius,
            Section::Round => self.deform.semi_axes(self.radius).1 - self.deform.dents.iter().map(|d| d.amount_m).sum::<f64>(),
        }
    }

    /// Whether the run is an ideal circular cylinder (an analytic primitive).
    pub fn is_cylinder(&self) -> bool {
        self.section == Section::Round && self.deform.is_none()
    }

    /// Distance from the axis to the wall at azimuth `theta` (rad, the pipe
    /// frame) and `s` m from the `from` node: the deformed circle
    /// ([`Deform::radius`]) or where the ray from the axis at `theta` meets
    /// the rectangle.
    pub fn wall_distance(&self, theta: f64, s: f64) -> f64 {
        match self.section {
            Section::Round => self.deform.radius(self.radius, theta, s),
            Section::Rect { width, height } => {
                let (sn, cs) = theta.sin_cos();
                let tx = if cs != 0.0 { width / 2.0 / cs.abs() } else { f64::INFINITY };
                let ty = if sn != 0.0 { height / 2.0 / sn.abs() } else { f64::INFINITY };
                tx.min(ty)
            }
        }
    }

    /// The cross-section `s` m from the `from` node as `n` points in the
    /// pipe frame's (left, up) coordinates (m), azimuths `2 pi k / n`
    /// (a rect duct's corners are not among them unless they fall on one).
    pub fn cross_section(&self, s: f64, n: usize) -> Vec<[f64; 2]> {
        (0..n)
            .map(|k| {
                let theta = std::f64::consts::TAU * k as f64 / n as f64;
                let r = self.wall_distance(theta, s);
                [r * theta.cos(), r * theta.sin()]
            })
            .collect()
    }
}

/// A torus section joining two runs.
#[derive(Debug, Clone)]
pub struct Bend {
    /// Centre of the torus.
    pub centre: DVec3,
    /// Unit normal of the bend plane (torus axis).
    pub normal: DVec3,
    /// Unit vector from the centre to the arc's start.
    pub e1: DVec3,
    /// Unit tangent at the arc's start (direction of the incoming run).
    pub e2: DVec3,
    /// Bend radius (axis), m.
    pub major: f64,
    /// Pipe radius, m.
    pub minor: f64,
    /// Deflection angle, rad.
    pub angle: f64,
    /// Tangent length R tan(angle / 2).
    pub tangent: f64,
    /// Unit vector from the arc start towards the centre: the side the pipe
    /// turns to.
    pub turn: DVec3,
    pub albedo: f64,
    /// The run entering (ends at the node) and leaving (starts there), as
    /// oriented by `e2`.
    pub runs: [usize; 2],
    /// Rect ducts: the section swept along the arc, `None` for a torus.
    pub rect: Option<RectSweep>,
}

/// A rectangle swept along a bend's arc: at arc angle `phi` its left is
/// `left[0] e_r(phi) + left[1] n` and its up `up[0] e_r(phi) + up[1] n`,
/// with `e_r(phi) = cos phi e1 + sin phi e2` (the incoming duct's left and
/// up in the bend's `(e1, normal)` components).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RectSweep {
    pub width: f64,
    pub height: f64,
    pub left: [f64; 2],
    pub up: [f64; 2],
}

impl RectSweep {
    /// Left and up of the rectangle at arc angle `phi` of a bend with
    /// in-plane axes `e1`, `e2` and normal `n`.
    pub fn axes(&self, e1: DVec3, e2: DVec3, n: DVec3, phi: f64) -> (DVec3, DVec3) {
        let er = phi.cos() * e1 + phi.sin() * e2;
        (er * self.left[0] + n * self.left[1], er * self.up[0] + n * self.up[1])
    }

    /// Largest in-plane reach of the rectangle from the axis, towards or
    /// away from the bend centre.
    pub fn reach(&self) -> f64 {
        self.left[0].abs() * self.width / 2.0 + self.up[0].abs() * self.height / 2.0
    }
}

impl Bend {
    /// Point of the axis arc at angle `phi` from the start.
    pub fn arc_point(&self, phi: f64) -> DVec3 {
        self.centre + self.major * (phi.cos() * self.e1 + phi.sin() * self.e2)
    }
    /// Unit tangent of the arc at `phi`.
    pub fn arc_tangent(&self, phi: f64) -> DVec3 {
        -phi.sin() * self.e1 + phi.cos() * self.e2
    }
}

#[derive(Debug, Clone)]
pub struct Junction {
    /// The two runs that are straight through.
    pub main: [usize; 2],
    pub branch: usize,
    pub kind: LandmarkKind,
    /// Angle between the branch and the main axis, rad (0..pi/2].
    pub branch_angle: f64,
}

#[derive(Debug, Clone)]
pub enum NodeKind {
    /// Degree 1: an open end or one closed by a flat wall.
    End {
        closed: bool,
        albedo: f64,
    },
    /// Degree 2, straight on.
    Straight,
    Bend(Bend),
    Junction(Junction),
}

#[derive(Debug, Clone)]
pub struct Node {
    pub id: String,
    pub position: DVec3,
    pub runs: Vec<usize>,
    pub kind: NodeKind,
}

/// A box (or a plate, a box that fills the cross-section) in a run.
#[derive(Debug, Clone)]
pub struct Obstacle {
    pub id: String,
    pub run: usize,
    pub kind: ObstacleKind,
    pub centre: DVec3,
    /// Unit axes of the box: along (yawed run direction), across, up.
    pub axes: [DVec3; 3],
    /// Half extents along `axes`.
    pub half: [f64; 3],
    /// Size as given: along, across, height (plate: thickness, diameter, diameter).
    pub size_m: [f64; 3],
    pub albedo: f64,
}

impl Obstacle {
    /// True if `p` is inside the box (or on its surface).
    pub fn contains(&self, p: DVec3) -> bool {
        let q = p - self.centre;
        (0..3).all(|k| q.dot(self.axes[k]).abs() <= self.half[k])
    }

    /// The eight corners of the box.
    pub fn corners(&self) -> [DVec3; 8] {
        let mut c = [DVec3::ZERO; 8];
        for (i, ci) in c.iter_mut().enumerate() {
            let s = |b: usize| if i >> b & 1 == 1 { 1.0 } else { -1.0 };
            *ci = self.centre
                + self.axes[0] * (s(0) * self.half[0])
                + self.axes[1] * (s(1) * self.half[1])
                + self.axes[2] * (s(2) * self.half[2]);
        }
        c
    }
}

/// The network of a scene.
#[derive(Debug, Clone)]
pub struct Network {
    pub nodes: Vec<Node>,
    pub runs: Vec<Run>,
    pub obstacles: Vec<Obstacle>,
    /// Free-standing objects (scene version 2).
    pub objects: Vec<crate::objects::Object>,
    pub node_index: HashMap<String, usize>,
    pub run_index: HashMap<String, usize>,
}

fn angle_between(a: DVec3, b: DVec3) -> f64 {
    a.dot(b).clamp(-1.0, 1.0).acos()
}

impl Network {
    /// Builds and validates the network of a scene.
    pub fn build(scene: &Scene) -> Result<Network> {
        let f = &scene.file;
        let err = |span: std::ops::Range<usize>, m: String| scene.err(span, m);
        let d = &f.defaults;
        if !(d.diameter_m.get_ref().is_finite() && *d.diameter_m.get_ref() > 0.0) {
            return Err(err(
                d.diameter_m.span(),
                format!("defaults.diameter_m = {}: must be a positive diameter in metres", d.diameter_m.get_ref()),
            ));
        }
        check_albedo(scene, "defaults.albedo", *d.albedo.get_ref(), d.albedo.span())?;

        // Nodes.
        let mut node_index = HashMap::new();
        let mut nodes = Vec::new();
        for n in &f.nodes {
            let n = n.get_ref();
            let id = n.id.get_ref().clone();
            if node_index.insert(id.clone(), nodes.len()).is_some() {
                return Err(err(n.id.span(), format!("node id {id:?} is used twice")));
            }
            let p = *n.position.get_ref();
            if p.iter().any(|v| !v.is_finite()) {
                return Err(err(n.position.span(), format!("node {id:?}: position {p:?} must be finite")));
            }
            nodes.push(Node { id, position: DVec3::from_array(p), runs: Vec::new(), kind: NodeKind::Straight });
        }
        let objects = crate::objects::build(scene)?;
        if f.pipes.is_empty() && objects.is_empty() {
            return Err(SimError::Input { path: scene.path.clone(), line: None, message: "the scene has no [[pipes]]".into() });
        }

        // Runs.
        let mut run_index = HashMap::new();
        let mut runs = Vec::new();
        for p in &f.pipes {
            let p = p.get_ref();
            let id = p.id.get_ref().clone();
            if run_index.insert(id.clone(), runs.len()).is_some() {
                return Err(err(p.id.span(), format!("pipe id {id:?} is used twice")));
            }
            let find = |s: &toml::Spanned<String>, which: &str| -> Result<usize> {
                node_index.get(s.get_ref()).copied().ok_or_else(|| {
                    err(s.span(), format!("pipe {id:?}: {which} = {:?} is not a node id (known: {})", s.get_ref(), known(&f.nodes)))
                })
            };
            let from = find(&p.from, "from")?;
            let to = find(&p.to, "to")?;
            let delta = nodes[to].position - nodes[from].position;
            let length = delta.length();
            if length < 1e-6 {
                return Err(err(
                    p.to.span(),
                    format!("pipe {id:?} has zero length: nodes {:?} and {:?} are at the same position", p.from.get_ref(), p.to.get_ref()),
                ));
            }
            let shape = p.shape.as_ref().map(|s| *s.get_ref()).unwrap_or_default();
            let pi = runs.len();
            let section = match shape {
                PipeShape::Round => {
                    for (key, v) in [("width_m", &p.width_m), ("height_m", &p.height_m)] {
                        if let Some(v) = v {
                            return Err(err(
                                v.span(),
                                format!("pipes[{pi}].{key}: applies to shape = \"rect\"; a round pipe takes diameter_m"),
                            ));
                        }
                    }
                    Section::Round
                }
                PipeShape::Rect => {
                    if let Some(v) = &p.diameter_m {
                        return Err(err(
                            v.span(),
                            format!("pipes[{pi}].diameter_m: applies to round pipes; a rect duct takes width_m and height_m"),
                        ));
                    }
                    let mut wh = [0.0; 2];
                    for (k, (key, v)) in [("width_m", &p.width_m), ("height_m", &p.height_m)].into_iter().enumerate() {
                        let v = v.as_ref().ok_or_else(|| {
                            scene.field_err(
                                &format!("pipes[{pi}].shape"),
                                format!("pipes[{pi}].{key}: pipe {id:?} has shape = \"rect\" and needs {key}"),
                            )
                        })?;
                        if !(v.get_ref().is_finite() && *v.get_ref() > 0.0) {
                            return Err(err(v.span(), format!("pipes[{pi}].{key} = {}: must be positive (m)", v.get_ref())));
                        }
                        wh[k] = *v.get_ref();
                    }
                    Section::Rect { width: wh[0], height: wh[1] }
                }
            };
            let diameter = match section {
                Section::Round => p.diameter_m.as_ref().map(|s| *s.get_ref()).unwrap_or(*d.diameter_m.get_ref()),
                Section::Rect { width, height } => width.min(height),
            };
            if !(diameter.is_finite() && diameter > 0.0) {
                let span = p.diameter_m.as_ref().map(|s| s.span()).unwrap_or(p.id.span());
                return Err(err(span, format!("pipe {id:?}: diameter_m = {diameter}: must be a positive diameter in metres")));
            }
            let albedo = match &p.albedo {
                Some(a) => {
                    check_albedo(scene, &format!("pipe {id:?}: albedo"), *a.get_ref(), a.span())?;
                    *a.get_ref()
                }
                None => *d.albedo.get_ref(),
            };
            let dir = delta / length;
            let down_raw = DVec3::NEG_Z - dir * dir.dot(DVec3::NEG_Z);
            let down = (down_raw.length() > 0.1).then(|| down_raw.normalize());
            let up = match down {
                Some(dn) => -dn,
                None => (DVec3::X - dir * dir.dot(DVec3::X)).normalize(),
            };
            let left = up.cross(dir).normalize();
            nodes[from].runs.push(runs.len());
            nodes[to].runs.push(runs.len());
            runs.push(Run {
                id,
                from,
                to,
                radius: diameter / 2.0,
                albedo,
                dir,
                length,
                trim_from: 0.0,
                trim_to: 0.0,
                down,
                left,
                up,
                section,
                deform: Deform::default(),
                grid: None,
                patterns: None,
            });
        }
        for (pi, p) in f.pipes.iter().enumerate() {
            runs[pi].deform = deform_of(scene, pi, p.get_ref(), &runs[pi])?;
        }

        // Node kinds.
        for (ni, spec) in f.nodes.iter().enumerate() {
            let spec = spec.get_ref();
            let node_runs = nodes[ni].runs.clone();
            let id = nodes[ni].id.clone();
            let kind = match node_runs.len() {
                0 => return Err(err(spec.id.span(), format!("node {id:?} is not joined to any pipe"))),
                1 => {
                    let closed = spec.end.as_ref().map(|e| *e.get_ref() == EndKind::Closed).unwrap_or(false);
                    let albedo = match &spec.end_albedo {
                        Some(a) => {
                            check_albedo(scene, &format!("node {id:?}: end_albedo"), *a.get_ref(), a.span())?;
                            *a.get_ref()
                        }
                        None => runs[node_runs[0]].albedo,
                    };
                    NodeKind::End { closed, albedo }
                }
                2 => {
                    if let Some(e) = &spec.end {
                        return Err(err(e.span(), format!("node {id:?}: `end` applies to a pipe end, but two pipes meet here")));
                    }
                    let (r0, r1) = (node_runs[0], node_runs[1]);
                    let d_in = -runs[r0].dir_from(ni);
                    let d_out = runs[r1].dir_from(ni);
                    let angle = angle_between(d_in, d_out);
                    if let Some(rect) = [r0, r1].into_iter().find(|&r| runs[r].section != Section::Round)
                        && runs[r0].section != runs[r1].section
                    {
                        return Err(shape_err(
                            scene,
                            rect,
                            format!(
                                "node {id:?} joins pipes {:?} and {:?} of different sections: a rect duct joins only a rect duct of the same width and height",
                                runs[r0].id, runs[r1].id
                            ),
                        ));
                    }
                    if angle.to_degrees() < BEND_MIN_DEG {
                        NodeKind::Straight
                    } else {
                        for &r in &[r0, r1] {
                            if runs[r].deform.ovality > 0.0 {
                                return Err(scene.field_err(
                                    &format!("pipes[{r}].ovality"),
                                    format!("pipes[{r}].ovality: pipe {:?} meets the bend at node {id:?}, whose torus is round; an oval pipe may end or join straight on only", runs[r].id),
                                ));
                            }
                        }
                        if (runs[r0].radius - runs[r1].radius).abs() > 1e-9 {
                            return Err(err(
                                spec.id.span(),
                                format!(
                                    "bend at node {id:?} joins pipes of different diameters ({} and {} m)",
                                    2.0 * runs[r0].radius,
                                    2.0 * runs[r1].radius
                                ),
                            ));
                        }
                        if angle.to_degrees() > 135.0 {
                            return Err(err(
                                spec.id.span(),
                                format!("bend at node {id:?} turns by {:.1} degrees; at most 135 is supported", angle.to_degrees()),
                            ));
                        }
                        let (major, rspan) = match &spec.bend_radius_m {
                            Some(b) => (*b.get_ref(), b.span()),
                            None => (*d.bend_radius_m.get_ref(), d.bend_radius_m.span()),
                        };
                        let minor = runs[r0].radius;
                        let normal = d_in.cross(d_out).normalize();
                        let turn = normal.cross(d_in).normalize();
                        let rect = match runs[r0].section {
                            Section::Round => None,
                            Section::Rect { width, height } => {
                                let (l, u) = (runs[r0].left, runs[r0].up);
                                let sweep =
                                    RectSweep { width, height, left: [l.dot(-turn), l.dot(normal)], up: [u.dot(-turn), u.dot(normal)] };
                                // The sweep must arrive with the next duct's axes
                                // (either sign: the rectangle is symmetric).
                                let (_, up_end) = sweep.axes(-turn, d_in, normal, angle);
                                if (up_end.dot(runs[r1].up).abs() - 1.0).abs() > 1e-6 {
                                    return Err(shape_err(
                                        scene,
                                        r1,
                                        format!(
                                            "bend at node {id:?} would twist rect duct {:?} into {:?}: only bends in a plane that holds the ducts' up or left direction are supported",
                                            runs[r0].id, runs[r1].id
                                        ),
                                    ));
                                }
                                let reach = sweep.reach();
                                if !(major.is_finite() && major > reach * 1.0001) {
                                    return Err(err(
                                        if rspan.end == 0 { spec.id.span() } else { rspan },
                                        format!(
                                            "bend at node {id:?}: bend_radius_m = {major} must exceed the rect duct's half-extent {reach:.4} m in the bend plane"
                                        ),
                                    ));
                                }
                                Some(sweep)
                            }
                        };
                        if !(major.is_finite() && major > minor * 1.0001) {
                            return Err(err(
                                if rspan.end == 0 { spec.id.span() } else { rspan },
                                format!("bend at node {id:?}: bend_radius_m = {major} must exceed the pipe radius {minor} m"),
                            ));
                        }
                        let tangent = major * (angle / 2.0).tan();
                        let start = nodes[ni].position - d_in * tangent;
                        NodeKind::Bend(Bend {
                            centre: start + turn * major,
                            normal,
                            e1: -turn,
                            e2: d_in,
                            major,
                            minor,
                            angle,
                            tangent,
                            turn,
                            albedo: runs[r0].albedo,
                            runs: [r0, r1],
                            rect,
                        })
                    }
                }
                3 => {
                    if let Some(e) = &spec.end {
                        return Err(err(e.span(), format!("node {id:?}: `end` applies to a pipe end, but three pipes meet here")));
                    }
                    let dirs: Vec<DVec3> = node_runs.iter().map(|&r| runs[r].dir_from(ni)).collect();
                    let pairs = [(0, 1, 2), (0, 2, 1), (1, 2, 0)];
                    let &(a, b, c) =
                        pairs.iter().min_by(|x, y| dirs[x.0].dot(dirs[x.1]).total_cmp(&dirs[y.0].dot(dirs[y.1]))).unwrap_or(&pairs[0]);
                    let straight = std::f64::consts::PI - angle_between(dirs[a], dirs[b]);
                    if straight.to_degrees() > STRAIGHT_TOLERANCE_DEG {
                        return Err(err(
                            spec.id.span(),
                            format!(
                                "junction at node {id:?}: no two of its pipes run straight through (best pair is {:.1} degrees off straight; at most {STRAIGHT_TOLERANCE_DEG})",
                                straight.to_degrees()
                            ),
                        ));
                    }
                    let (ma, mb, br) = (node_runs[a], node_runs[b], node_runs[c]);
                    for &r in &node_runs {
                        if runs[r].section != Section::Round {
                            return Err(shape_err(
                                scene,
                                r,
                                format!("junction at node {id:?}: rect duct {:?} cannot meet a junction; only round pipes can", runs[r].id),
                            ));
                        }
                        if !runs[r].deform.is_none() {
                            return Err(err(
                                f.pipes[r].get_ref().id.span(),
                                format!(
                                    "pipe {:?} meets the junction at node {id:?}: dents, bulges and ovality need a pipe that meets no junction",
                                    runs[r].id
                                ),
                            ));
                        }
                    }
                    if (runs[ma].radius - runs[mb].radius).abs() > 1e-9 || runs[br].radius > runs[ma].radius + 1e-9 {
                        return Err(err(
                            spec.id.span(),
                            format!("junction at node {id:?}: the main pipe must keep one diameter and the branch must not be wider"),
                        ));
                    }
                    let main_axis = dirs[a];
                    let mut branch_angle = angle_between(main_axis, dirs[c]);
                    if branch_angle > std::f64::consts::FRAC_PI_2 {
                        branch_angle = std::f64::consts::PI - branch_angle;
                    }
                    if branch_angle.to_degrees() < MIN_BRANCH_ANGLE_DEG {
                        return Err(err(
                            spec.id.span(),
                            format!(
                                "junction at node {id:?}: branch meets the main pipe at {:.1} degrees; at least {MIN_BRANCH_ANGLE_DEG} is supported",
                                branch_angle.to_degrees()
                            ),
                        ));
                    }
                    let kind = if (90.0 - branch_angle.to_degrees()).abs() <= T_JUNCTION_TOLERANCE_DEG {
                        LandmarkKind::TJunction
                    } else {
                        LandmarkKind::YJunction
                    };
                    NodeKind::Junction(Junction { main: [ma, mb], branch: br, kind, branch_angle })
                }
                n => return Err(err(spec.id.span(), format!("node {id:?} joins {n} pipes; at most 3 (a junction) are supported"))),
            };
            if !matches!(kind, NodeKind::End { .. })
                && let Some(a) = &spec.end_albedo
            {
                return Err(err(a.span(), format!("node {id:?}: end_albedo applies only to a pipe end")));
            }
            if let NodeKind::Bend(b) = &kind {
                for &r in &b.runs {
                    if runs[r].from == ni { runs[r].trim_from = b.tangent } else { runs[r].trim_to = b.tangent }
                }
            }
            nodes[ni].kind = kind;
        }
        for (ri, r) in runs.iter().enumerate() {
            if r.trim_from + r.trim_to > r.length + 1e-9 {
                let span = f.pipes[ri].get_ref().id.span();
                return Err(err(
                    span,
                    format!(
                        "pipe {:?} is {:.3} m long but its bends need {:.3} m: shorten bend_radius_m or lengthen the pipe",
                        r.id,
                        r.length,
                        r.trim_from + r.trim_to
                    ),
                ));
            }
        }

        for (ri, p) in f.pipes.iter().enumerate() {
            let p = p.get_ref();
            let r = &runs[ri];
            let (lo, hi) = (r.trim_from, r.length - r.trim_to);
            for (what, list) in [("dents", &r.deform.dents), ("bulges", &r.deform.bulges)] {
                for (k, patch) in list.iter().enumerate() {
                    let (a, b) = patch.extent();
                    if a < lo - 1e-9 || b > hi + 1e-9 {
                        return Err(scene.field_err(
                            &format!("pipes[{ri}].{what}[{k}].at_m"),
                            format!(
                                "pipes[{ri}].{what}[{k}].at_m = {}: it spans {a:.3}..{b:.3} m, outside the straight part of pipe {:?}, {lo:.3}..{hi:.3} m from its `from` node",
                                patch.at_m, r.id
                            ),
                        ));
                    }
                }
            }
            if !r.is_cylinder() && r.section == Section::Round {
                let g = deform::grid(&r.deform, r.radius, lo, hi).ok_or_else(|| {
                    scene.field_err(
                        &format!("pipes[{ri}].dents"),
                        format!(
                            "pipe {:?}: its deformations are too sharp to tessellate within {} m (more than {} x {} vertices); widen or lengthen them",
                            r.id,
                            deform::TESSELLATION_TOLERANCE_M,
                            deform::MAX_AROUND_STEPS,
                            deform::MAX_RINGS
                        ),
                    )
                })?;
                runs[ri].grid = Some(g);
            }
            if !p.patterns.is_empty() {
                let r = &runs[ri];
                let per = match r.section {
                    Section::Round => Perimeter::Round { radius: r.radius },
                    Section::Rect { width, height } => Perimeter::Rect { width, height },
                };
                let mut pats = Vec::new();
                for (k, ps) in p.patterns.iter().enumerate() {
                    let pat = Pattern::from_spec(ps.get_ref(), per, r.length).map_err(|(key, m)| {
                        scene.field_err(&format!("pipes[{ri}].patterns[{k}].{key}"), format!("pipes[{ri}].patterns[{k}].{m}"))
                    })?;
                    pats.push(pat);
                }
                let frame = r.frame(&nodes);
                runs[ri].patterns = Some(WallPatterns { frame, perimeter: per, patterns: pats });
            }
        }

        let mut net = Network { nodes, runs, obstacles: Vec::new(), objects, node_index, run_index };
        for o in &f.obstacles {
            let ob = net.build_obstacle(scene, o.get_ref())?;
            net.obstacles.push(ob);
        }
        Ok(net)
    }

    fn build_obstacle(&self, scene: &Scene, o: &crate::scene::ObstacleSpec) -> Result<Obstacle> {
        let err = |span: std::ops::Range<usize>, m: String| scene.err(span, m);
        let id = o.id.get_ref().clone();
        let ri = *self.run_index.get(o.pipe.get_ref()).ok_or_else(|| {
            err(
                o.pipe.span(),
                format!(
                    "obstacle {id:?}: pipe = {:?} is not a pipe id (known: {})",
                    o.pipe.get_ref(),
                    self.runs.iter().map(|r| r.id.as_str()).collect::<Vec<_>>().join(", ")
                ),
            )
        })?;
        let run = &self.runs[ri];
        let albedo = match &o.albedo {
            Some(a) => {
                check_albedo(scene, &format!("obstacle {id:?}: albedo"), *a.get_ref(), a.span())?;
                *a.get_ref()
            }
            None => run.albedo,
        };
        let at = *o.at_m.get_ref();
        let size = o.size_m.get_ref().clone();
        let want = match o.kind {
            ObstacleKind::Box => 3,
            ObstacleKind::Plate => 1,
        };
        if size.len() != want || size.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(err(
                o.size_m.span(),
                format!(
                    "obstacle {id:?}: size_m = {size:?}: a {} needs {}",
                    if want == 3 { "box" } else { "plate" },
                    if want == 3 { "[along, across, height], all positive (m)" } else { "[thickness], positive (m)" }
                ),
            ));
        }
        let (a, _) = run.cylinder_ends(&self.nodes);
        let usable = run.length - run.trim_from - run.trim_to;
        let r = run.radius;
        if run.deform.ovality > 0.0 {
            return Err(err(o.pipe.span(), format!("obstacle {id:?}: pipe {:?} is oval; obstacles need a round or rect section", run.id)));
        }
        let rect = match run.section {
            Section::Rect { width, height } => Some((width, height)),
            Section::Round => None,
        };
        let (axes, half, centre_lat, centre_up, size_m) = match o.kind {
            ObstacleKind::Plate if rect.is_some() => {
                let (w, h) = rect.unwrap_or_default();
                let across = run.dir.cross(run.up).normalize();
                ([run.dir, across, run.up], [size[0] / 2.0, w / 2.0, h / 2.0], 0.0, 0.0, [size[0], w, h])
            }
            ObstacleKind::Plate => {
                let down = run.down.unwrap_or_else(|| run.dir.any_orthonormal_vector());
                let across = run.dir.cross(-down).normalize();
                ([run.dir, across, -down], [size[0] / 2.0, r, r], 0.0, 0.0, [size[0], 2.0 * r, 2.0 * r])
            }
            ObstacleKind::Box => {
                let down = run.down.ok_or_else(|| {
                    err(o.pipe.span(), format!("obstacle {id:?}: pipe {:?} is vertical, so it has no bottom to rest on", run.id))
                })?;
                let up = -down;
                let across0 = run.dir.cross(up).normalize();
                let (sy, cy) = o.yaw_deg.to_radians().sin_cos();
                let along = run.dir * cy + across0 * sy;
                let across = up.cross(along).normalize();
                let (l, w, h) = (size[0], size[1], size[2]);
                let off = o.offset_m.as_ref().map(|v| *v.get_ref()).unwrap_or(0.0);
                // Lateral extent of the footprint's corners.
                let lat = |sa: f64, sw: f64| off + (along * (sa * l / 2.0) + across * (sw * w / 2.0)).dot(across0);
                let max_lat =
                    [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)].iter().map(|&(sa, sw)| lat(sa, sw).abs()).fold(0.0, f64::max);
                if let Some((rw, rh)) = rect {
                    if max_lat >= rw / 2.0 {
                        return Err(err(
                            o.size_m.span(),
                            format!(
                                "obstacle {id:?} does not fit in rect duct {:?}: its footprint reaches {max_lat:.3} m from the axis, the duct's half-width is {:.3} m",
                                run.id,
                                rw / 2.0
                            ),
                        ));
                    }
                    let bottom = -rh / 2.0 + o.elevation_m.as_ref().map(|e| *e.get_ref()).unwrap_or(0.0);
                    if bottom + h > rh / 2.0 + 1e-12 {
                        let span = o.elevation_m.as_ref().map(|e| e.span()).unwrap_or(o.size_m.span());
                        return Err(err(
                            span,
                            format!(
                                "obstacle {id:?} does not fit in rect duct {:?}: its top lies {:.3} m above the axis, the duct's half-height is {:.3} m",
                                run.id,
                                bottom + h,
                                rh / 2.0
                            ),
                        ));
                    }
                    ([along, across, up], [l / 2.0, w / 2.0, h / 2.0], off, bottom + h / 2.0, [l, w, h])
                } else {
                    if max_lat >= r {
                        return Err(err(
                            o.size_m.span(),
                            format!(
                                "obstacle {id:?} does not fit in pipe {:?}: its footprint reaches {max_lat:.3} m from the axis, the pipe radius is {r:.3} m",
                                run.id
                            ),
                        ));
                    }
                    let bottom = -(r * r - max_lat * max_lat).sqrt() + o.elevation_m.as_ref().map(|e| *e.get_ref()).unwrap_or(0.0);
                    let top = bottom + h;
                    if top * top + max_lat * max_lat > r * r + 1e-12 {
                        let span = o.elevation_m.as_ref().map(|e| e.span()).unwrap_or(o.size_m.span());
                        return Err(err(
                            span,
                            format!(
                                "obstacle {id:?} does not fit in pipe {:?}: its top corners lie {:.3} m from the axis, the pipe radius is {r:.3} m",
                                run.id,
                                (top * top + max_lat * max_lat).sqrt()
                            ),
                        ));
                    }
                    ([along, across, up], [l / 2.0, w / 2.0, h / 2.0], off, bottom + h / 2.0, [l, w, h])
                }
            }
        };
        // Along-axis extent of the (possibly yawed) box.
        let ext = (0..3).map(|k| (axes[k].dot(run.dir) * half[k]).abs()).sum::<f64>();
        if !(at.is_finite() && at >= 0.0 && at + 2.0 * ext <= usable + 1e-9) {
            return Err(err(
                o.at_m.span(),
                format!(
                    "obstacle {id:?}: at_m = {at} puts it outside pipe {:?}, whose straight part is {usable:.3} m long (the obstacle takes {:.3} m)",
                    run.id,
                    2.0 * ext
                ),
            ));
        }
        let across0 = match o.kind {
            ObstacleKind::Box => run.dir.cross(-run.down.unwrap_or(DVec3::Z)).normalize(),
            ObstacleKind::Plate => axes[1],
        };
        let centre = a + run.dir * (at + ext) + across0 * centre_lat + axes[2] * centre_up;
        Ok(Obstacle { id, run: ri, kind: o.kind, centre, axes, half, size_m, albedo })
    }

    /// The run joining nodes `a` and `b`, if any.
    pub fn run_between(&self, a: usize, b: usize) -> Option<usize> {
        self.nodes[a].runs.iter().copied().find(|&r| self.runs[r].other(a) == b)
    }

    /// Runs that form one straight pipe with `run` (through straight nodes
    /// and junction mains): their walls are "pipe wall" seen from `run`.
    pub fn same_pipe(&self, run: usize) -> Vec<usize> {
        if run >= self.runs.len() {
            // A camera outside every pipe (a scene of objects alone).
            return Vec::new();
        }
        let mut out = vec![run];
        let mut i = 0;
        while i < out.len() {
            let r = out[i];
            for n in [self.runs[r].from, self.runs[r].to] {
                let next = match &self.nodes[n].kind {
                    NodeKind::Straight => self.nodes[n].runs.iter().copied().find(|&x| x != r),
                    NodeKind::Junction(j) if j.main.contains(&r) => j.main.iter().copied().find(|&x| x != r),
                    _ => None,
                };
                if let Some(x) = next
                    && !out.contains(&x)
                {
                    out.push(x);
                }
            }
            i += 1;
        }
        out
    }
}

/// An input error about run `r`'s `shape` key (or its table where the key
/// is not written).
fn shape_err(scene: &Scene, r: usize, message: String) -> SimError {
    scene.field_err(&format!("pipes[{r}].shape"), message)
}

/// Largest dent depth or bulge height, as a fraction of the radius: deeper
/// ones would fold the wall onto the axis region the camera rides in
/// (assumed, the profiler contract's validity range).
pub const MAX_DENT_FRACTION: f64 = 0.5;
/// Ovality must stay below this: the minor semi-axis is `R (1 - o/2)`.
pub const MAX_OVALITY: f64 = 0.5;

/// The deformations of pipe `pi`, validated (all but their position along
/// the pipe, which needs the bends' trims).
fn deform_of(scene: &Scene, pi: usize, p: &crate::scene::PipeSpec, run: &Run) -> Result<Deform> {
    let fe = |key: &str, m: String| scene.field_err(&format!("pipes[{pi}].{key}"), format!("pipes[{pi}].{key}{m}"));
    if let Section::Rect { .. } = run.section {
        for (key, there) in [
            ("dents", !p.dents.is_empty()),
            ("bulges", !p.bulges.is_empty()),
            ("ovality", p.ovality.is_some()),
            ("ovality_axis_deg", p.ovality_axis_deg.is_some()),
        ] {
            if there {
                return Err(fe(key, format!(": dents, bulges and ovality apply to round pipes; pipe {:?} has shape = \"rect\"", run.id)));
            }
        }
        return Ok(Deform::default());
    }
    let r = run.radius;
    let mut out = Deform::default();
    for (what, amount_key, list) in [
        (
            "dents",
            "depth_m",
            p.dents
                .iter()
                .map(|d| (d.get_ref().at_m, d.get_ref().azimuth_deg, d.get_ref().depth_m, d.get_ref().width_deg, d.get_ref().length_m))
                .collect::<Vec<_>>(),
        ),
        (
            "bulges",
            "height_m",
            p.bulges
                .iter()
                .map(|d| (d.get_ref().at_m, d.get_ref().azimuth_deg, d.get_ref().height_m, d.get_ref().width_deg, d.get_ref().length_m))
                .collect(),
        ),
    ] {
        for (k, (at, az, amount, width, length)) in list.into_iter().enumerate() {
            let key = |name: &str| format!("{what}[{k}].{name}");
            if !(amount > 0.0 && amount < MAX_DENT_FRACTION * r) {
                return Err(fe(
                    &key(amount_key),
                    format!(" = {amount}: must be positive and less than half the pipe radius ({} m)", MAX_DENT_FRACTION * r),
                ));
            }
            if !(width > 0.0 && width <= 180.0) {
                return Err(fe(&key("width_deg"), format!(" = {width}: must lie in (0, 180] degrees")));
            }
            if length <= 0.0 {
                return Err(fe(&key("length_m"), format!(" = {length}: must be positive (m)")));
            }
            let patch = Patch {
                at_m: at,
                azimuth_rad: az.to_radians(),
                amount_m: amount,
                half_width_rad: (width / 2.0).to_radians(),
                half_length_m: length / 2.0,
            };
            if what == "dents" { out.dents.push(patch) } else { out.bulges.push(patch) }
        }
    }
    if let Some(o) = &p.ovality {
        let o = *o.get_ref();
        if !(0.0..MAX_OVALITY).contains(&o) {
            return Err(fe("ovality", format!(" = {o}: must lie in [0, {MAX_OVALITY})")));
        }
        out.ovality = o;
    }
    if let Some(a) = &p.ovality_axis_deg {
        if p.ovality.is_none() {
            return Err(fe("ovality_axis_deg", ": applies with `ovality`".into()));
        }
        out.ovality_axis_rad = a.get_ref().to_radians();
    }
    Ok(out)
}

fn known(nodes: &[toml::Spanned<crate::scene::NodeSpec>]) -> String {
    nodes.iter().map(|n| n.get_ref().id.get_ref().as_str()).collect::<Vec<_>>().join(", ")
}

fn check_albedo(scene: &Scene, what: &str, v: f64, span: std::ops::Range<usize>) -> Result<()> {
    if !(0.0..=1.0).contains(&v) {
        return Err(scene.err(span, format!("{what} = {v}: must be between 0 and 1")));
    }
    Ok(())
}
