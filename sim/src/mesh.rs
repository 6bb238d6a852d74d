//! The analytic geometry as a triangle mesh, for viewing and for renderers
//! that take meshes (the Mitsuba cross-check).
//!
//! Tessellation: `segments` vertices around each pipe's circumference, on the
//! exact surface, so the polygon is inscribed and its flat facets lie inside
//! the true wall by at most the sagitta `r (1 - cos(pi / segments))` (15 um
//! for r = 0.20 m and 256 segments). Cylinders get rings every four
//! circumferential steps; torus sections a ring every `2 pi / segments` (or
//! less) of bend angle, whose chords add a sagitta along the bend: in front
//! of the wall (on the free-space side, like the circumferential chords) by
//! up to `(R + r) (1 - cos(dphi / 2))` at the outer side of the bend, and
//! behind it by up to `(R - r) (1 - cos(dphi / 2))` at the inner side, where
//! the torus is saddle-shaped (60 and 30 um for R = 0.6 m, r = 0.2 m, 256
//! segments). Triangles whose centroid lies inside another pipe's interior
//! are dropped, which cuts junction openings to within one facet. Every
//! triangle faces into the free space (pipe walls and end caps inwards,
//! obstacles outwards), as one-sided renderers need.
//!
//! Rect ducts and deformed runs are triangles in the geometry already
//! ([`crate::deform`]) and are copied as they are: flat duct walls exactly,
//! rect bends within 0.1 mm, deformed runs within 0.05 mm (both sides).
//! Albedo patterns are not in the mesh: a triangle carries its primitive's
//! constant albedo.

use crate::error::{Result, SimError};
use crate::geometry::{Owner, Primitive, SceneGeometry};
use crate::network::Network;
use glam::DVec3;
use std::io::Write;
use std::path::Path;

/// A triangle soup with one albedo and owner per triangle.
#[derive(Debug, Clone, Default)]
pub struct Mesh {
    pub vertices: Vec<DVec3>,
    pub triangles: Vec<[u32; 3]>,
    pub albedo: Vec<f64>,
    pub owner: Vec<Owner>,
    /// Largest distance by which a facet lies in front of the true surface,
    /// on its free-space side (m).
    pub sagitta_m: f64,
    /// Largest distance by which a facet lies behind the true surface (m):
    /// only at the inner side of bends, 0 without bends.
    pub bulge_m: f64,
}

/// How far a primitive's facets may lie from its true surface (m): in
/// front of it (on the free-space side) and behind it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Facets {
    pub front_m: f64,
    pub behind_m: f64,
}

impl Facets {
    /// Facets on the surface itself (flat primitives).
    pub const EXACT: Facets = Facets { front_m: 0.0, behind_m: 0.0 };
}

impl Mesh {
    pub(crate) fn tri(&mut self, a: DVec3, b: DVec3, c: DVec3, albedo: f64, owner: Owner) {
        let i = self.vertices.len() as u32;
        self.vertices.extend([a, b, c]);
        self.triangles.push([i, i + 1, i + 2]);
        self.albedo.push(albedo);
        self.owner.push(owner);
    }

    /// Adds a quad (a, b, c, d in order) as two triangles whose normal is
    /// `(b - a) x (d - a)`, flipped to face `towards` where given.
    pub(crate) fn quad(&mut self, q: [DVec3; 4], facing: DVec3, albedo: f64, owner: Owner) {
        let n = (q[1] - q[0]).cross(q[3] - q[0]);
        let q = if n.dot(facing) < 0.0 { [q[0], q[3], q[2], q[1]] } else { q };
        self.tri(q[0], q[1], q[2], albedo, owner);
        self.tri(q[0], q[2], q[3], albedo, owner);
    }

    /// A triangle turned to face `facing`.
    pub(crate) fn tri_facing(&mut self, t: [DVec3; 3], facing: DVec3, albedo: f64, owner: Owner) {
        if (t[1] - t[0]).cross(t[2] - t[0]).dot(facing) < 0.0 {
            self.tri(t[0], t[2], t[1], albedo, owner);
        } else {
            self.tri(t[0], t[1], t[2], albedo, owner);
        }
    }

    /// [`Mesh::quad`], or one triangle where two corners coincide (a
    /// cone's apex).
    pub(crate) fn quad_or_tri(&mut self, q: [DVec3; 4], facing: DVec3, albedo: f64, owner: Owner) {
        if q[0] == q[3] {
            self.tri_facing([q[0], q[1], q[2]], facing, albedo, owner);
        } else if q[1] == q[2] {
            self.tri_facing([q[0], q[1], q[3]], facing, albedo, owner);
        } else {
            self.quad(q, facing, albedo, owner);
        }
    }

    /// Writes a binary little-endian PLY (float x, y, z; uchar/int faces),
    /// atomically. Only triangles with `keep(i)` are written.
    pub fn write_ply_filtered(&self, path: &Path, keep: impl Fn(usize) -> bool) -> Result<()> {
        let tris: Vec<usize> = (0..self.triangles.len()).filter(|&i| keep(i)).collect();
        let mut buf = Vec::with_capacity(64 + tris.len() * (36 + 13));
        write!(buf, "ply\nformat binary_little_endian 1.0\ncomment tofpipe mesh, metres, world frame (z up)\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n", tris.len() * 3, tris.len()).map_err(|e| SimError::Io { path: path.to_path_buf(), source: e })?;
        for &t in &tris {
            for &v in &self.triangles[t] {
                for c in self.vertices[v as usize].to_array() {
                    buf.extend_from_slice(&(c as f32).to_le_bytes());
                }
            }
        }
        for k in 0..tris.len() as i32 {
            buf.push(3);
            for j in 0..3 {
                buf.extend_from_slice(&(3 * k + j).to_le_bytes());
            }
        }
        tofpipe_core::fsutil::write_atomic(path, &buf)?;
        Ok(())
    }

    pub fn write_ply(&self, path: &Path) -> Result<()> {
        self.write_ply_filtered(path, |_| true)
    }

    /// The mesh as BVH primitives are not needed: renderers that trace the
    /// mesh build their own triangle BVH from `vertices`/`triangles`.
    pub fn triangle(&self, i: usize) -> [DVec3; 3] {
        let t = self.triangles[i];
        [self.vertices[t[0] as usize], self.vertices[t[1] as usize], self.vertices[t[2] as usize]]
    }
}

/// Tessellates the network's geometry.
pub fn tessellate(net: &Network, segments: usize) -> Result<Mesh> {
    if !(8..=4096).contains(&segments) {
        return Err(SimError::Render(format!("--segments {segments}: must be 8..=4096")));
    }
    let geom = SceneGeometry::from_network(net);
    let mut mesh = Mesh::default();
    let (mut front, mut behind): (f64, f64) = (0.0, 0.0);
    for (pi, p) in geom.prims.iter().enumerate() {
        let start = mesh.triangles.len();
        let f = p.shape.tessellate(segments, p.albedo, p.owner, &mut mesh);
        (front, behind) = (front.max(f.front_m), behind.max(f.behind_m));
        clip(&geom, pi, p, &mut mesh, start);
    }
    mesh.sagitta_m = front;
    mesh.bulge_m = behind;
    // Triangles of the geometry itself (crate::deform): deformed runs lie
    // within its tolerance of their surface on either side; rect bends'
    // chords in front of the outer walls and behind the inner ones.
    if net.runs.iter().any(|r| r.grid.is_some()) {
        mesh.sagitta_m = mesh.sagitta_m.max(crate::deform::TESSELLATION_TOLERANCE_M);
        mesh.bulge_m = mesh.bulge_m.max(crate::deform::TESSELLATION_TOLERANCE_M);
    }
    if net.nodes.iter().any(|n| matches!(&n.kind, crate::network::NodeKind::Bend(b) if b.rect.is_some())) {
        mesh.sagitta_m = mesh.sagitta_m.max(crate::deform::RECT_BEND_CHORD_TOLERANCE_M);
        mesh.bulge_m = mesh.bulge_m.max(crate::deform::RECT_BEND_CHORD_TOLERANCE_M);
    }
    Ok(mesh)
}

/// Drops triangles of primitive `p` (added from `start` on) whose centroid
/// lies inside another pipe's interior.
fn clip(geom: &SceneGeometry, _pi: usize, p: &Primitive, mesh: &mut Mesh, start: usize) {
    if p.clip.is_empty() {
        return;
    }
    let mut keep = Vec::new();
    for t in start..mesh.triangles.len() {
        let [a, b, c] = mesh.triangle(t);
        let centroid = (a + b + c) / 3.0;
        // Push the centroid out onto the true surface direction-agnostically:
        // an inscribed facet's centroid lies inside its own pipe, never inside
        // a neighbour's unless the true surface point is too (to one facet).
        if !p.clip.iter().any(|&j| geom.prims[j as usize].contains(centroid)) {
            keep.push(t);
        }
    }
    let tris: Vec<[u32; 3]> = keep.iter().map(|&t| mesh.triangles[t]).collect();
    let alb: Vec<f64> = keep.iter().map(|&t| mesh.albedo[t]).collect();
    let own: Vec<Owner> = keep.iter().map(|&t| mesh.owner[t]).collect();
    mesh.triangles.truncate(start);
    mesh.albedo.truncate(start);
    mesh.owner.truncate(start);
    mesh.triangles.extend(tris);
    mesh.albedo.extend(alb);
    mesh.owner.extend(own);
}
