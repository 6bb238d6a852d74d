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

use crate::error::{Result, SimError};
use crate::scene::{EndKind, ObstacleKind, Scene};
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

#[derive(Debug, Clone)]
pub struct Run {
    pub id: String,
    pub from: usize,
    pub to: usize,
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
        if f.pipes.is_empty() {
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
            let diameter = p.diameter_m.as_ref().map(|s| *s.get_ref()).unwrap_or(*d.diameter_m.get_ref());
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
            nodes[from].runs.push(runs.len());
            nodes[to].runs.push(runs.len());
            runs.push(Run { id, from, to, radius: diameter / 2.0, albedo, dir, length, trim_from: 0.0, trim_to: 0.0, down });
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
                    if angle.to_degrees() < BEND_MIN_DEG {
                        NodeKind::Straight
                    } else {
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
                        if !(major.is_finite() && major > minor * 1.0001) {
                            return Err(err(
                                if rspan.end == 0 { spec.id.span() } else { rspan },
                                format!("bend at node {id:?}: bend_radius_m = {major} must exceed the pipe radius {minor} m"),
                            ));
                        }
                        let tangent = major * (angle / 2.0).tan();
                        let normal = d_in.cross(d_out).normalize();
                        let turn = normal.cross(d_in).normalize();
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

        let mut net = Network { nodes, runs, obstacles: Vec::new(), node_index, run_index };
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
        let (axes, half, centre_lat, centre_up, size_m) = match o.kind {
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

fn known(nodes: &[toml::Spanned<crate::scene::NodeSpec>]) -> String {
    nodes.iter().map(|n| n.get_ref().id.get_ref().as_str()).collect::<Vec<_>>().join(", ")
}

fn check_albedo(scene: &Scene, what: &str, v: f64, span: std::ops::Range<usize>) -> Result<()> {
    if !(0.0..=1.0).contains(&v) {
        return Err(scene.err(span, format!("{what} = {v}: must be between 0 and 1")));
    }
    Ok(())
}
