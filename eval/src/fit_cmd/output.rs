//! `primitives.json` (format `tofpipe-primitives`, version 1) and the
//! folder `tofpipe fit` writes (docs/primitives.md has the format).

use super::truth::{TruthMatch, match_object};
use super::{FitArgs, FitOutcome, Mode};
use crate::error::{EvalError, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;
use tofpipe_core::primitives::auto::Shape;

/// Value of the `format` key.
pub const FORMAT: &str = "tofpipe-primitives";
/// Version written.
pub const VERSION: u32 = 1;
/// The document's file name (also the marker of an earlier result).
pub const FILE: &str = "primitives.json";

/// A fitted primitive as written. Points and axes in the camera frame of
/// the frame (x right, y down, z forward; metres).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PrimitiveRecord {
    /// Its index: the value of its pixels in `segments.png` is index + 1.
    pub index: usize,
    /// "plane", "sphere", "cylinder", "cone" or "box".
    pub kind: String,
    /// The sphere's or box's centre; the middle of the cylinder's or
    /// cone's fitted extent on its axis; the plane's point nearest the
    /// camera.
    pub centre_m: [f64; 3],
    /// Cylinder and cone axis (cone: from the apex), plane normal (towards
    /// the camera), a box's longest edge.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axis: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius_m: Option<f64>,
    /// Cylinder and cone: the extent of the fit along the axis (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length_m: Option<f64>,
    /// Cone: the apex and the half-angle.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub apex_m: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub half_angle_deg: Option<f64>,
    /// Plane: `n . p + d = 0`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub d_m: Option<f64>,
    /// Box: its axes (largest edge first) and edge lengths.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub box_axes: Option<[[f64; 3]; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size_m: Option<[f64; 3]>,
    /// Planes merged in: a cylinder's or cone's caps, a box's faces.
    pub parts: usize,
    /// Inlier pixels.
    pub inliers: usize,
    /// RMS orthogonal distance of the inliers (m).
    pub rms_m: f64,
    /// The nearest object of its kind in the frame's truth, with the
    /// errors, where the frame has truth.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub truth: Option<TruthMatch>,
}

/// Stage 3 as applied.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KnownPlaneRecord {
    pub given: String,
    pub shift_m: f64,
    pub tilt_deg: f64,
    pub board_pixels: usize,
    pub rms_before_m: f64,
    pub rms_after_m: f64,
}

fn is_zero_usize(v: &usize) -> bool {
    *v == 0
}

fn is_zero_f64(v: &f64) -> bool {
    *v == 0.0
}

/// `primitives.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PrimitivesDoc {
    pub format: String,
    pub version: u32,
    pub source: String,
    pub frame: usize,
    pub width: usize,
    pub height: usize,
    /// "auto" or "manual".
    pub mode: String,
    pub sigma_m: f64,
    /// Passes of the median-of-least-span filter (`--smooth`) and the
    /// jump-edge filter's noise floor (`--edge-floor-m`); absent: 0.
    #[serde(default, skip_serializing_if = "is_zero_usize")]
    pub smooth: usize,
    #[serde(default, skip_serializing_if = "is_zero_f64")]
    pub edge_floor_m: f64,
    /// The stage-2 calibration file applied, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibration: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub known_plane: Option<KnownPlaneRecord>,
    /// Pixels the jump-edge filter removed.
    pub jump_edge_pixels: usize,
    pub primitives: Vec<PrimitiveRecord>,
    /// Objects of the truth (seen by at least `min` pixels) no primitive
    /// matched.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub unmatched_objects: Vec<String>,
}

/// A truth object counts as missed when it has at least this many pixels
/// in view (fewer are too few for any fit: the automatic mode's default
/// `min_inliers`).
pub const MIN_VISIBLE_PX: usize = 40;

/// Matches farther than this from the object's centre are no match (m):
/// more than any object's size in the paper's table top.
pub const MATCH_MAX_M: f64 = 0.1;

fn record(index: usize, shape: &Shape, parts: usize, inliers: usize, rms_m: f64) -> PrimitiveRecord {
    let mut r = PrimitiveRecord {
        index,
        kind: shape.kind().into(),
        centre_m: shape.centre().to_array(),
        axis: None,
        radius_m: None,
        length_m: None,
        apex_m: None,
        half_angle_deg: None,
        d_m: None,
        box_axes: None,
        size_m: None,
        parts,
        inliers,
        rms_m,
        truth: None,
    };
    match *shape {
        Shape::Plane(p) => {
            r.axis = Some(p.normal.to_array());
            r.d_m = Some(p.d);
        }
        Shape::Sphere(s) => r.radius_m = Some(s.radius),
        Shape::Cylinder(c) => {
            r.axis = Some(c.axis.to_array());
            r.radius_m = Some(c.radius);
            r.length_m = Some(c.extent[1] - c.extent[0]);
        }
        Shape::Cone(c) => {
            r.axis = Some(c.axis.to_array());
            r.apex_m = Some(c.apex.to_array());
            r.half_angle_deg = Some(c.half_angle.to_degrees());
            r.length_m = Some(c.extent[1] - c.extent[0]);
        }
        Shape::Box(b) => {
            r.axis = Some(b.axes[0].to_array());
            r.box_axes = Some(b.axes.map(|a| a.to_array()));
            r.size_m = Some(b.size);
        }
    }
    r
}

/// The document of an outcome.
pub fn document(a: &FitArgs, o: &FitOutcome) -> PrimitivesDoc {
    let objects = o.frame.truth.as_ref().map(|t| t.objects.as_slice()).unwrap_or(&[]);
    let mut primitives: Vec<PrimitiveRecord> = o
        .found
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let mut r = record(i, &f.shape, f.parts.len(), f.pixels.len(), f.rms_m);
            r.truth = match_object(&f.shape, objects, MATCH_MAX_M);
            r
        })
        .collect();
    // One primitive per object: where two match the same object, the
    // nearer keeps the match.
    for i in 0..primitives.len() {
        for j in 0..primitives.len() {
            let (Some(a), Some(b)) = (&primitives[i].truth, &primitives[j].truth) else { continue };
            if i != j && a.id == b.id && (b.translation_err_m, j) < (a.translation_err_m, i) {
                primitives[i].truth = None;
                break;
            }
        }
    }
    let unmatched_objects = objects
        .iter()
        .filter(|ob| ob.visible_px >= MIN_VISIBLE_PX && !primitives.iter().any(|p| p.truth.as_ref().is_some_and(|t| t.id == ob.id)))
        .map(|ob| ob.id.clone())
        .collect();
    PrimitivesDoc {
        format: FORMAT.into(),
        version: VERSION,
        source: o.frame.source.clone(),
        frame: a.frame,
        width: o.frame.camera.width,
        height: o.frame.camera.height,
        mode: match o.mode {
            Mode::Auto => "auto".into(),
            Mode::Manual => "manual".into(),
        },
        sigma_m: a.sigma_m,
        smooth: a.smooth,
        edge_floor_m: a.edge_floor_m,
        calibration: a.calibration.clone(),
        known_plane: o.known_plane.as_ref().map(|k| KnownPlaneRecord {
            given: a.known_plane.clone().unwrap_or_default(),
            shift_m: k.shift_m,
            tilt_deg: k.tilt_rad.to_degrees(),
            board_pixels: k.inliers.len(),
            rms_before_m: k.rms_before_m,
            rms_after_m: k.rms_after_m,
        }),
        jump_edge_pixels: o.jump_edges,
        primitives,
        unmatched_objects,
    }
}

/// Writes `primitives.json`, `segments.png` and `overlay.png` into `out`
/// (each atomically).
pub fn write(out: &Path, doc: &PrimitivesDoc, o: &FitOutcome) -> Result<()> {
    std::fs::create_dir_all(out).map_err(|e| EvalError::io(out, e))?;
    let (w, h) = (o.frame.camera.width, o.frame.camera.height);
    let mut seg = vec![0u16; w * h];
    for (i, f) in o.found.iter().enumerate() {
        for &p in &f.pixels {
            seg[p] = (i + 1).min(u16::MAX as usize) as u16;
        }
    }
    super::overlay::write_segments(&out.join("segments.png"), w, h, &seg)?;
    super::overlay::write_overlay(&out.join("overlay.png"), w, h, &o.frame.amplitude, &seg, doc)?;
    tofpipe_core::fsutil::write_json_atomic(&out.join(FILE), doc)?;
    Ok(())
}

/// A table of what was found, for the terminal.
pub fn summary(doc: &PrimitivesDoc, out: &Path) -> String {
    let mut s = format!("{} ({} mode): {} primitives\n", doc.source, doc.mode, doc.primitives.len());
    if let Some(k) = &doc.known_plane {
        s += &format!(
            "known plane {}: board shifted {:+.1} mm, tilted {:.2} deg; rms {:.1} -> {:.1} mm over {} px\n",
            k.given,
            k.shift_m * 1e3,
            k.tilt_deg,
            k.rms_before_m * 1e3,
            k.rms_after_m * 1e3,
            k.board_pixels
        );
    }
    for p in &doc.primitives {
        let c = p.centre_m;
        s += &format!("  {:>2} {:<8} centre ({:+.3}, {:+.3}, {:+.3}) m", p.index, p.kind, c[0], c[1], c[2]);
        if let Some(r) = p.radius_m {
            s += &format!("  r {:.1} mm", r * 1e3);
        }
        s += &format!("  {} px  rms {:.1} mm", p.inliers, p.rms_m * 1e3);
        if let Some(t) = &p.truth {
            s += &format!("  = {} (off {:.1} mm", t.id, t.translation_err_m * 1e3);
            if let Some(e) = t.radius_err_m {
                s += &format!(", radius {:+.1} mm", e * 1e3);
            }
            if let Some(e) = t.axis_err_deg {
                s += &format!(", axis {e:.1} deg");
            }
            s += ")";
        }
        s += "\n";
    }
    if !doc.unmatched_objects.is_empty() {
        s += &format!("not found: {}\n", doc.unmatched_objects.join(", "));
    }
    s + &format!("wrote {}/primitives.json, segments.png, overlay.png", out.display())
}
