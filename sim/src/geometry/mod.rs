//! Analytic primitives in an obvhs BVH.
//!
//! The free space of a network is the union of the pipe interiors (run
//! cylinders and bend torus sections). A hit on a pipe wall counts only if
//! the hit point is not strictly inside another pipe's interior: that one
//! rule cuts junction openings into the main wall, removes the part of a
//! branch inside the main pipe and joins bends to their runs, exactly, with
//! no tessellation. Intersections are computed in f64 (obvhs traverses in
//! f32 and only orders candidates); hits are exact to f64 round-off.
//!
//! What the analytic primitives cannot express is tessellated by
//! [`crate::deform`] into one-sided triangles facing the free space, owned
//! by their run, bend or cap so labels stay those of the round pipes: rect
//! ducts (exact flat walls; bends swept within 0.1 mm) and deformed round
//! runs (within 0.05 mm of the displaced surface). Triangles clip nothing
//! and are clipped by nothing, which is why such runs may not meet a
//! junction ([`crate::network`]). Ideal round runs stay analytic cylinders,
//! so scenes without the new keys give the same primitives, in the same
//! order, as before.
//!
//! Albedo: [`SceneGeometry::albedo_at`] is a primitive's albedo, unless an
//! albedo pattern of its run ([`crate::pattern`]) covers the point.

pub mod boxes;
pub mod cone;
pub mod cylinder;
pub mod disk;
pub mod rect;
pub mod shape;
pub mod sphere;
pub mod torus;
pub mod triangle;

pub use boxes::Cuboid;
pub use cone::Frustum;
pub use cylinder::Cylinder;
pub use disk::Disk;
pub use rect::Rect;
pub use shape::{Roots4, Shape, Surface};
pub use sphere::Sphere;
pub use torus::Torus;
pub use triangle::Triangle;

use crate::deform;
use crate::lanes::{F4, V4};
use crate::network::{Network, NodeKind, Section};
use crate::pattern::WallPatterns;
use crate::scene::ObstacleKind;
use glam::{DVec3, Vec3A};
use obvhs::{BvhBuildParams, aabb::Aabb, cwbvh::CwBvh, ray::Ray};
use tofpipe_core::frame::Label;

/// Tolerance of the interior test (m): a point closer than this to another
/// pipe's wall is not inside it, so seams between a run and its bend (where
/// the two surfaces touch) stay closed.
pub const INTERIOR_EPS: f64 = 1e-9;

/// What a primitive belongs to, for labels and truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Owner {
    Run(usize),
    Bend(usize),
    Cap(usize),
    Obstacle(usize),
    /// A free-standing object of the scene (`[[objects]]`, [`crate::objects`]).
    Object(usize),
}

#[derive(Debug, Clone)]
pub struct Primitive {
    pub shape: Shape,
    pub albedo: f64,
    pub owner: Owner,
    /// Indices of pipe primitives whose interior hides parts of this one.
    pub clip: Vec<u32>,
}

impl obvhs::Boundable for Primitive {
    fn aabb(&self) -> Aabb {
        let (lo, hi) = self.bounds();
        Aabb::new(Vec3A::from(lo.as_vec3()) - 1e-4, Vec3A::from(hi.as_vec3()) + 1e-4)
    }
}

/// A surface hit.
#[derive(Debug, Clone, Copy)]
pub struct Hit {
    pub t: f64,
    pub point: DVec3,
    /// Unit normal facing the ray origin.
    pub normal: DVec3,
    pub prim: usize,
}

/// The hits of four rays, lane by lane (see [`SceneGeometry::trace_among4`]).
#[derive(Debug, Clone, Copy)]
pub struct Hits4 {
    /// Ray parameter of the hit; the search limit where `prim` is [`Hits4::NONE`].
    pub t: F4,
    pub prim: [u32; 4],
    pub point: V4,
    /// Unit normal facing the ray origin.
    pub normal: V4,
}

impl Hits4 {
    /// `prim` of a lane without a hit.
    pub const NONE: u32 = u32::MAX;

    /// No hit in any lane, the search limits `tmax`.
    #[inline(always)]
    fn none(tmax: F4) -> Hits4 {
        Hits4 { t: tmax, prim: [Hits4::NONE; 4], point: V4::splat(DVec3::ZERO), normal: V4::splat(DVec3::ZERO) }
    }

    #[inline(always)]
    fn set(&mut self, m: crate::lanes::M4, t: F4, id: u32, point: V4, normal: V4) {
        self.t = F4::select(m, t, self.t);
        self.point = V4::select(m, point, self.point);
        self.normal = V4::select(m, normal, self.normal);
        for k in 0..4 {
            if m.lane(k) {
                self.prim[k] = id;
            }
        }
    }

    #[inline(always)]
    fn set_lane(&mut self, k: usize, h: Hit) {
        self.t.0[k] = h.t;
        self.prim[k] = h.prim as u32;
        self.point.set_lane(k, h.point);
        self.normal.set_lane(k, h.normal);
    }

    /// Lane `k` as a [`Hit`].
    #[inline(always)]
    pub fn lane(&self, k: usize) -> Option<Hit> {
        (self.prim[k] != Self::NONE).then(|| Hit {
            t: self.t.0[k],
            point: self.point.lane(k),
            normal: self.normal.lane(k),
            prim: self.prim[k] as usize,
        })
    }
}

impl Primitive {
    /// World-space bounds (lo, hi).
    pub fn bounds(&self) -> (DVec3, DVec3) {
        self.shape.bounds()
    }

    /// True if `p` is strictly inside this pipe primitive's interior.
    #[inline(always)]
    pub fn contains(&self, p: DVec3) -> bool {
        self.shape.contains(p)
    }
}

/// The scene's primitives in a CWBVH, in BVH order.
pub struct SceneGeometry {
    pub prims: Vec<Primitive>,
    pub bvh: CwBvh,
    /// World-space bounds of each primitive (BVH order), padded by
    /// [`CULL_PAD_M`], for [`SceneGeometry::cull`].
    bounds: Vec<(DVec3, DVec3)>,
    /// Every primitive as a candidate with lower bound 0 (for
    /// [`SceneGeometry::trace4`] on small scenes).
    all: Vec<(f64, u32)>,
    /// Albedo patterns by run index; empty when no run has any.
    patterns: Vec<Option<WallPatterns>>,
    /// Checkerboards by object index; empty when no object has one.
    checkerboards: Vec<Option<crate::objects::Checkerboard>>,
}

/// Padding of the bounds that [`SceneGeometry::cull`] tests (m): far above
/// the round-off of a bound, far below any primitive's size.
pub const CULL_PAD_M: f64 = 1e-6;

/// Scenes with at most this many primitives trace single rays by testing
/// every primitive: for so few, faster than walking the BVH (a straight
/// pipe has two or three).
pub const BRUTE_FORCE_MAX_PRIMS: usize = 4;

/// Scenes with at most this many primitives trace bundles of primary rays by
/// [`SceneGeometry::cull`] + [`SceneGeometry::trace_among`]; larger ones
/// (tessellated meshes) through the BVH, whose cost grows with log N.
pub const CULL_MAX_PRIMS: usize = 64;

/// A bundle of rays that share an origin, bounded by four planes through
/// that origin: every ray `d` of the bundle has `n . d <= 0` for each of the
/// four outward `normals`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayPyramid {
    pub normals: [DVec3; 4],
}

impl RayPyramid {
    /// A pyramid that contains every ray of `rays` (unit vectors, all within
    /// 80 degrees of their mean): the bounding rectangle of the rays in the
    /// gnomonic projection about their mean direction, each side a plane
    /// through the origin. Exact for the rays given, up to a relative 1e-12
    /// widening against round-off. `None` for no rays, or rays that are not
    /// all within 80 degrees of their mean (the projection degenerates).
    pub fn enclosing(rays: &[DVec3]) -> Option<RayPyramid> {
        let a = rays.iter().copied().sum::<DVec3>().try_normalize()?;
        let (u, v) = a.any_orthonormal_pair();
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for d in rays {
            let z = d.dot(a);
            // Negated so that a NaN ray fails the test too.
            #[allow(clippy::neg_cmp_op_on_partial_ord)]
            if !(z > 0.17) {
                return None;
            }
            let (x, y) = (d.dot(u) / z, d.dot(v) / z);
            (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
        }
        let pad = 1e-12 * (1.0 + x0.abs().max(x1.abs()).max(y0.abs()).max(y1.abs()));
        // x <= x1  <=>  d.u - x1 (d.a) <= 0, and so on.
        Some(RayPyramid { normals: [u - a * (x1 + pad), -u + a * (x0 - pad), v - a * (y1 + pad), -v + a * (y0 - pad)] })
    }

    /// The pyramid turned by `rot` (camera frame to world frame).
    pub fn rotated(&self, rot: &glam::DMat3) -> RayPyramid {
        RayPyramid { normals: self.normals.map(|n| *rot * n) }
    }
}

impl SceneGeometry {
    /// The geometry of a network: analytic primitives, and triangles where
    /// a run is a rect duct or deformed ([`crate::deform`]).
    pub fn from_network(net: &Network) -> SceneGeometry {
        let mut prims = Vec::new();
        let tri = |t: [DVec3; 3], albedo: f64, owner: Owner| Primitive {
            shape: Shape::Triangle(Triangle { a: t[0], b: t[1], c: t[2], two_sided: false }),
            albedo,
            owner,
            clip: Vec::new(),
        };
        for (ri, r) in net.runs.iter().enumerate() {
            let (a, b) = r.cylinder_ends(&net.nodes);
            let len = (b - a).length();
            if len <= 1e-9 {
                continue;
            }
            match r.section {
                Section::Round if r.deform.is_none() => prims.push(Primitive {
                    shape: Shape::Cylinder(Cylinder::pipe(a, r.dir, len, r.radius)),
                    albedo: r.albedo,
                    owner: Owner::Run(ri),
                    clip: Vec::new(),
                }),
                Section::Round => {
                    let (lo, hi) = (r.trim_from, r.length - r.trim_to);
                    // The network checked the grid; recomputing gives the same.
                    if let Some(g) = r.grid.clone().or_else(|| deform::grid(&r.deform, r.radius, lo, hi)) {
                        let tris = deform::deformed_run_triangles(&r.frame(&net.nodes), &r.deform, r.radius, &g);
                        prims.extend(tris.into_iter().map(|t| tri(t, r.albedo, Owner::Run(ri))));
                    }
                }
                Section::Rect { width, height } => {
                    let tris = deform::rect_run_triangles(a, r.dir, r.left, r.up, len, width, height);
                    prims.extend(tris.into_iter().map(|t| tri(t, r.albedo, Owner::Run(ri))));
                }
            }
        }
        for (ni, n) in net.nodes.iter().enumerate() {
            match &n.kind {
                NodeKind::Bend(b) => match &b.rect {
                    None => prims.push(Primitive {
                        shape: Shape::Torus(Torus {
                            c: b.centre,
                            n: b.normal,
                            e1: b.e1,
                            e2: b.e2,
                            major: b.major,
                            minor: b.minor,
                            angle: b.angle,
                        }),
                        albedo: b.albedo,
                        owner: Owner::Bend(ni),
                        clip: Vec::new(),
                    }),
                    Some(sw) => {
                        let steps = deform::rect_bend_steps(b.angle, b.major + sw.reach());
                        let at = |i: usize| {
                            let phi = b.angle * i as f64 / steps as f64;
                            let (l, u) = sw.axes(b.e1, b.e2, b.normal, phi);
                            deform::rect_corners(b.arc_point(phi), l, u, sw.width, sw.height)
                        };
                        for i in 0..steps {
                            let (c0, c1) = (at(i), at(i + 1));
                            let axis = b.arc_point(b.angle * (i as f64 + 0.5) / steps as f64);
                            for k in 0..4 {
                                let m = (k + 1) % 4;
                                let mid = (c0[k] + c0[m] + c1[k] + c1[m]) * 0.25;
                                for t in deform::quad([c0[k], c1[k], c1[m], c0[m]], axis - mid) {
                                    prims.push(tri(t, b.albedo, Owner::Bend(ni)));
                                }
                            }
                        }
                    }
                },
                NodeKind::End { closed: true, albedo } => {
                    let r = &net.runs[n.runs[0]];
                    let facing = r.dir_from(ni);
                    match r.section {
                        Section::Round if r.deform.is_none() => prims.push(Primitive {
                            shape: Shape::Disk(Disk { c: n.position, n: facing, r: r.radius }),
                            albedo: *albedo,
                            owner: Owner::Cap(ni),
                            clip: Vec::new(),
                        }),
                        Section::Round => {
                            let s = if r.from == ni { r.trim_from } else { r.length - r.trim_to };
                            let around = r.grid.as_ref().map_or(256, |g| g.around);
                            let ring = deform::ring(&r.frame(&net.nodes), &r.deform, r.radius, s, around);
                            prims.extend(deform::fan(n.position, &ring, facing).into_iter().map(|t| tri(t, *albedo, Owner::Cap(ni))));
                        }
                        Section::Rect { width, height } => {
                            let c = deform::rect_corners(n.position, r.left, r.up, width, height);
                            prims.extend(deform::quad(c, facing).into_iter().map(|t| tri(t, *albedo, Owner::Cap(ni))));
                        }
                    }
                }
                _ => {}
            }
        }
        for (oi, o) in net.obstacles.iter().enumerate() {
            let shape = match o.kind {
                ObstacleKind::Box | ObstacleKind::Plate => Shape::Box(Cuboid { c: o.centre, axes: o.axes, half: o.half }),
            };
            let mut p = Primitive { shape, albedo: o.albedo, owner: Owner::Obstacle(oi), clip: Vec::new() };
            if o.kind == ObstacleKind::Plate && net.runs[o.run].section == Section::Round {
                // A plate's faces are disks of the pipe's radius; its rim is
                // the pipe wall itself.
                let r = net.runs[o.run].radius;
                for s in [-1.0, 1.0] {
                    prims.push(Primitive {
                        shape: Shape::Disk(Disk { c: o.centre + o.axes[0] * (s * o.half[0]), n: o.axes[0] * s, r }),
                        albedo: o.albedo,
                        owner: Owner::Obstacle(oi),
                        clip: Vec::new(),
                    });
                }
                continue;
            }
            p.clip.clear();
            prims.push(p);
        }
        for (i, o) in net.objects.iter().enumerate() {
            prims.extend(o.primitives(i));
        }
        let mut geom = Self::from_prims(prims);
        if net.runs.iter().any(|r| r.patterns.is_some()) {
            geom.patterns = net.runs.iter().map(|r| r.patterns.clone()).collect();
        }
        if net.objects.iter().any(|o| o.checkerboard.is_some()) {
            geom.checkerboards = net.objects.iter().map(|o| o.checkerboard).collect();
        }
        geom
    }

    /// The albedo at `point` on primitive `prim`: the primitive's own,
    /// unless an albedo pattern of its run covers the point, or it is a
    /// checkerboard object's.
    #[inline(always)]
    pub fn albedo_at(&self, prim: usize, point: DVec3) -> f64 {
        let p = &self.prims[prim];
        if self.patterns.is_empty() && self.checkerboards.is_empty() {
            return p.albedo;
        }
        match p.owner {
            Owner::Run(r) => match self.patterns.get(r) {
                Some(Some(w)) => w.albedo_at(point, p.albedo),
                _ => p.albedo,
            },
            Owner::Object(o) => match self.checkerboards.get(o) {
                Some(Some(c)) => c.albedo_at(point),
                _ => p.albedo,
            },
            _ => p.albedo,
        }
    }

    /// A triangle mesh (from [`crate::mesh::tessellate`]) as one-sided
    /// triangle primitives with the mesh's albedos and owners, so labels
    /// and radiometry work as on the analytic geometry.
    pub fn from_mesh(mesh: &crate::mesh::Mesh) -> SceneGeometry {
        Self::from_mesh_sided(mesh, false)
    }

    /// [`SceneGeometry::from_mesh`] with two-sided triangles.
    pub fn from_mesh_sided(mesh: &crate::mesh::Mesh, two_sided: bool) -> SceneGeometry {
        let prims = (0..mesh.triangles.len())
            .map(|i| {
                let [a, b, c] = mesh.triangle(i);
                Primitive {
                    shape: Shape::Triangle(Triangle { a, b, c, two_sided }),
                    albedo: mesh.albedo[i],
                    owner: mesh.owner[i],
                    clip: Vec::new(),
                }
            })
            .collect();
        Self::from_prims(prims)
    }

    /// Builds the BVH over `prims` (pipe primitives get their clip lists
    /// from overlapping bounds).
    pub fn from_prims(mut prims: Vec<Primitive>) -> SceneGeometry {
        // Triangles (meshes) are already cut at junctions: they clip nothing
        // and are clipped by nothing.
        let pipes: Vec<usize> = (0..prims.len())
            .filter(|&i| matches!(prims[i].owner, Owner::Run(_) | Owner::Bend(_)) && !matches!(prims[i].shape, Shape::Triangle(_)))
            .collect();
        let bounds: Vec<(DVec3, DVec3)> = prims.iter().map(|p| p.bounds()).collect();
        let overlap = |i: usize, j: usize| {
            let (a, b) = (bounds[i], bounds[j]);
            (a.0.cmple(b.1 + 1e-6) & b.0.cmple(a.1 + 1e-6)).all()
        };
        let mut clips = vec![Vec::new(); prims.len()];
        for &i in &pipes {
            for &j in &pipes {
                if i != j && overlap(i, j) {
                    clips[i].push(j);
                }
            }
        }
        let mut t = std::time::Duration::ZERO;
        let bvh = obvhs::cwbvh::builder::build_cwbvh(&prims, BvhBuildParams::medium_build(), &mut t);
        // Reorder primitives into BVH order so hit ids index them directly.
        let order: Vec<usize> = bvh.primitive_indices.iter().map(|&i| i as usize).collect();
        let mut new_index = vec![0u32; prims.len()];
        for (new, &old) in order.iter().enumerate() {
            new_index[old] = new as u32;
        }
        for (i, p) in prims.iter_mut().enumerate() {
            p.clip = clips[i].iter().map(|&j| new_index[j]).collect();
        }
        let mut slots: Vec<Option<Primitive>> = prims.into_iter().map(Some).collect();
        let prims: Vec<Primitive> = order.iter().map(|&old| slots[old].take().expect("BVH order is a permutation")).collect();
        let bounds = prims.iter().map(|p| p.bounds()).map(|(lo, hi)| (lo - CULL_PAD_M, hi + CULL_PAD_M)).collect();
        let all = (0..prims.len() as u32).map(|i| (0.0, i)).collect();
        SceneGeometry { prims, bvh, bounds, all, patterns: Vec::new(), checkerboards: Vec::new() }
    }

    /// The closest visible hit of the ray on primitive `id` in
    /// `(tmin, limit)`: its first root outside every clipping interior.
    #[inline]
    fn visible_hit(&self, id: usize, o: DVec3, d: DVec3, tmin: f64, limit: f64) -> Option<Hit> {
        let p = &self.prims[id];
        let mut hit = None;
        p.shape.candidates(o, d, tmin, limit, |t, n| {
            let point = o + d * t;
            if p.clip.iter().any(|&j| self.prims[j as usize].contains(point)) {
                return false;
            }
            let normal = if n.dot(d) > 0.0 { -n } else { n };
            hit = Some(Hit { t, point, normal, prim: id });
            true
        });
        hit
    }

    /// Whether bundles of primary rays should be traced by [`Self::cull`] and
    /// [`Self::trace_among`] rather than through the BVH.
    pub fn culls(&self) -> bool {
        self.prims.len() <= CULL_MAX_PRIMS
    }

    /// The primitives that a ray of `pyramid` (world frame) from `o` can
    /// hit, each with a lower bound of the hit distance (the distance from
    /// `o` to its bounds), nearest first, into `out`. A primitive is left out
    /// only when its bounds lie wholly outside one of the pyramid's planes,
    /// so no ray of the bundle can reach it.
    pub fn cull(&self, o: DVec3, pyramid: &RayPyramid, out: &mut Vec<(f64, u32)>) {
        out.clear();
        for (id, &(lo, hi)) in self.bounds.iter().enumerate() {
            let (c, e) = ((lo + hi) * 0.5 - o, (hi - lo) * 0.5);
            if pyramid.normals.iter().any(|n| n.dot(c) - n.abs().dot(e) > 0.0) {
                continue;
            }
            let gap = (lo - o).max(o - hi).max(DVec3::ZERO);
            out.push((gap.length(), id as u32));
        }
        out.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    }

    /// Closest visible hit of the ray `o + t d` among `cands` (from
    /// [`Self::cull`] for a pyramid that contains `d`): the same hit as
    /// [`Self::trace`], found without the BVH.
    pub fn trace_among(&self, cands: &[(f64, u32)], o: DVec3, d: DVec3, tmin: f64, tmax: f64) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        for &(lower, id) in cands {
            let limit = best.map_or(tmax, |b| b.t);
            if lower > limit {
                break;
            }
            if let Some(h) = self.visible_hit(id as usize, o, d, tmin, limit) {
                best = Some(h);
            }
        }
        best
    }

    /// Four rays from one origin `o` traced together among `cands` (from
    /// [`Self::cull`] for a pyramid that holds all four): the same hits,
    /// bit for bit, as four calls of [`Self::trace_among`]. The kinds with
    /// lane code ([`Surface::roots4`]: cylinders, disks, spheres and
    /// rectangles, what most primary rays meet) are intersected in four
    /// SIMD lanes ([`crate::lanes`]) with the scalar code's arithmetic; the
    /// others lane by lane by the scalar code.
    #[inline(always)]
    pub fn trace_among4(&self, cands: &[(f64, u32)], o: DVec3, d: &V4, tmin: f64, tmax: F4) -> Hits4 {
        let mut best = Hits4::none(tmax);
        let tmin4 = F4::splat(tmin);
        for &(lower, id) in cands {
            // A lane whose hit lies nearer than `lower` can gain nothing
            // here (every root is at least `lower`), so no lane need be
            // masked: its limit `best.t` rejects the roots.
            if lower > best.t.max_lane() {
                break;
            }
            let p = &self.prims[id as usize];
            let Some(roots) = p.shape.roots4(o, d, tmin4, best.t) else {
                for k in 0..4 {
                    if lower > best.t.0[k] {
                        continue;
                    }
                    if let Some(h) = self.visible_hit(id as usize, o, d.lane(k), tmin, best.t.0[k]) {
                        best.set_lane(k, h);
                    }
                }
                continue;
            };
            let [v0, v1] = roots.valid;
            let v = v0 | v1;
            if !v.any() {
                continue;
            }
            if p.clip.is_empty() {
                // The nearer valid root of each lane.
                let (t, aux) = (F4::select(v0, roots.t[0], roots.t[1]), F4::select(v0, roots.aux[0], roots.aux[1]));
                let point = d.point_at(o, t);
                let n = p.shape.normal4(&point, aux);
                best.set(v, t, id, point, n.facing(d));
            } else {
                for k in 0..4 {
                    for j in 0..2 {
                        if !roots.valid[j].lane(k) {
                            continue;
                        }
                        let (t, aux, dk) = (roots.t[j].0[k], roots.aux[j].0[k], d.lane(k));
                        let point = o + dk * t;
                        if p.clip.iter().any(|&c| self.prims[c as usize].contains(point)) {
                            continue;
                        }
                        let n = p.shape.normal1(point, aux);
                        best.set_lane(k, Hit { t, point, normal: if n.dot(dk) > 0.0 { -n } else { n }, prim: id as usize });
                        break;
                    }
                }
            }
        }
        best
    }

    /// Four rays from `o`, each with its own `tmax`: [`Self::trace`] lane by
    /// lane (the same hits). Scenes of at most [`BRUTE_FORCE_MAX_PRIMS`]
    /// primitives are traced in SIMD lanes ([`Self::trace_among4`] over
    /// every primitive); larger ones ray by ray through the BVH.
    #[inline(always)]
    pub fn trace4(&self, o: DVec3, d: &V4, tmin: f64, tmax: F4) -> Hits4 {
        if self.prims.len() <= BRUTE_FORCE_MAX_PRIMS {
            return self.trace_among4(&self.all, o, d, tmin, tmax);
        }
        let mut h = Hits4::none(tmax);
        for k in 0..4 {
            if let Some(hit) = self.trace(o, d.lane(k), tmin, tmax.0[k]) {
                h.set_lane(k, hit);
            }
        }
        h
    }

    /// [`Self::occluded`] of four rays from `o`, each with its own `tmax`.
    #[inline(always)]
    pub fn occluded4(&self, o: DVec3, d: &V4, tmin: f64, tmax: F4) -> [bool; 4] {
        if self.prims.len() <= BRUTE_FORCE_MAX_PRIMS {
            let h = self.trace_among4(&self.all, o, d, tmin, tmax);
            return crate::lanes::lanes(|k| h.prim[k] != Hits4::NONE);
        }
        crate::lanes::lanes(|k| self.occluded(o, d.lane(k), tmin, tmax.0[k]))
    }

    /// Closest visible hit of the ray `o + t d` (unit `d`) with `t` in
    /// `(tmin, tmax)`. Scenes of at most [`BRUTE_FORCE_MAX_PRIMS`]
    /// primitives test each one (the same hit, found faster than by a BVH
    /// walk).
    pub fn trace(&self, o: DVec3, d: DVec3, tmin: f64, tmax: f64) -> Option<Hit> {
        if self.prims.len() <= BRUTE_FORCE_MAX_PRIMS {
            return self.trace_brute_force(o, d, tmin, tmax);
        }
        let ray =
            Ray::new(Vec3A::from(o.as_vec3()), Vec3A::from(d.as_vec3()), (tmin as f32 - 1e-4).max(0.0), tmax.min(f32::MAX as f64) as f32);
        let mut hit = obvhs::ray::RayHit::none();
        let mut best: Option<Hit> = None;
        self.bvh.ray_traverse(ray, &mut hit, |r, id| {
            let limit = best.map_or(tmax, |b| b.t);
            match self.visible_hit(id, o, d, tmin, limit) {
                Some(h) => {
                    best = Some(h);
                    // obvhs orders candidates in f32: shrink its tmax
                    // strictly so that ties cannot stop the search early.
                    (h.t as f32).min(r.tmax.next_down())
                }
                None => f32::INFINITY,
            }
        });
        best
    }

    /// Whether the ray `o + t d` (unit `d`) meets any visible surface with
    /// `t` in `(tmin, tmax)`: `trace(..).is_none()` negated, stopping at the
    /// first surface found (shadow rays).
    pub fn occluded(&self, o: DVec3, d: DVec3, tmin: f64, tmax: f64) -> bool {
        if self.prims.len() <= BRUTE_FORCE_MAX_PRIMS {
            return (0..self.prims.len()).any(|id| self.visible_hit(id, o, d, tmin, tmax).is_some());
        }
        let ray =
            Ray::new(Vec3A::from(o.as_vec3()), Vec3A::from(d.as_vec3()), (tmin as f32 - 1e-4).max(0.0), tmax.min(f32::MAX as f64) as f32);
        // obvhs stops at the first primitive whose test returns a t below
        // its tmax; ours only says hit (0) or not (infinity).
        !self.bvh.ray_traverse_miss(ray, |_, id| if self.visible_hit(id, o, d, tmin, tmax).is_some() { 0.0 } else { f32::INFINITY })
    }

    /// The same as [`SceneGeometry::trace`] without the BVH: every primitive
    /// is tested. A second method to check the BVH against, and the baseline
    /// the BVH's speed is measured against.
    pub fn trace_brute_force(&self, o: DVec3, d: DVec3, tmin: f64, tmax: f64) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        for id in 0..self.prims.len() {
            if let Some(h) = self.visible_hit(id, o, d, tmin, best.map_or(tmax, |b| b.t)) {
                best = Some(h);
            }
        }
        best
    }

    /// The label of a primitive seen from a camera in run `run` (see
    /// [`Label`]); `same_pipe` lists the runs that count as "pipe wall".
    pub fn label(&self, prim: usize, same_pipe: &[usize]) -> Label {
        match self.prims[prim].owner {
            Owner::Run(r) if same_pipe.contains(&r) => Label::PipeWall,
            Owner::Run(_) | Owner::Bend(_) => Label::BranchOrBend,
            Owner::Cap(_) => Label::EndWall,
            Owner::Obstacle(_) => Label::Obstacle,
            Owner::Object(_) => Label::Object,
        }
    }
}
