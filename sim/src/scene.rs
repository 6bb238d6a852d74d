//! Scene files: a pipe network as a graph, obstacles, materials and a camera
//! trajectory, in TOML. Parsing is strict (`deny_unknown_fields`) and every
//! error names the file, the line and the field or value, and says what
//! would be valid.
//!
//! ```toml
//! format = "tofpipe-scene"      # required
//! version = 2                   # schema version; this build reads 1 and 2
//! name = "straight"
//! seed = 0                      # default seed of renders (overridable)
//!
//! [defaults]                    # all optional
//! diameter_m = 0.40             # inner diameter of pipes (m)
//! albedo = 0.5                  # near-infrared albedo of walls
//! bend_radius_m = 0.60          # bend radius at direction changes (m, axis)
//!
//! [[nodes]]
//! id = "a"
//! position = [0.0, 0.0, 0.0]    # world frame, z up (m)
//! end = "open"                  # degree-1 nodes: "open" (default) or "closed"
//! # end_albedo = 0.5            # albedo of the closing wall
//! # bend_radius_m = 0.6         # degree-2 nodes with a direction change
//!
//! [[pipes]]
//! id = "main"
//! from = "a"
//! to = "b"
//! # diameter_m = 0.40, albedo = 0.5
//!
//! # shape = "round"             # or "rect", with width_m, height_m (m)
//! # ovality = 0.0, ovality_axis_deg = 0.0   # round: elliptical section
//! # [[pipes.dents]]  at_m, azimuth_deg, depth_m, width_deg, length_m
//! # [[pipes.bulges]] at_m, azimuth_deg, height_m, width_deg, length_m
//! # [[pipes.patterns]] kind = "crack" | "corrosion" | "roots" | "dark_branch",
//! #   albedo, at_m, azimuth_deg, and per kind end_at_m, end_azimuth_deg,
//! #   width_m, length_m, radius_m, seed, branches, count (crate::pattern)
//!
//! [[obstacles]]
//! id = "box"
//! pipe = "main"
//! kind = "box"                  # "box" or "plate" (blocks the cross-section)
//! at_m = 2.0                    # from the pipe's `from` node to the near face
//! size_m = [0.10, 0.30, 0.10]   # box: along, across, height; plate: [thickness]
//! # yaw_deg = 0, offset_m = 0 (lateral, + = right looking from->to),
//! # elevation_m = (height of the bottom above the pipe bottom; default resting)
//!
//! [trajectory]
//! route = ["a", "b"]            # node ids, consecutive ones joined by a pipe
//! speed_mps = 0.30
//! fps = 10.0
//! start_m = 0.0                 # along the route from its first node
//! # end_m = 2.2                 # default: the end of the route
//! [trajectory.mount]            # optional
//! offset_m = [0.0, 0.0]         # camera x right, y down, from the axis
//! yaw_deg = 0.0
//! pitch_deg = 0.0
//! # or, instead of a route: [[trajectory.poses]] position = [..], look_at = [..]
//!
//! [[objects]]                   # version 2: free-standing surfaces (crate::objects)
//! id = "ball"
//! kind = "sphere"               # "plane", "box", "cylinder", "cone" or "sphere"
//! position = [1.0, 0.0, 0.05]   # the object's centre, world frame (m)
//! radius_m = 0.045              # sphere, cylinder, cone (its base)
//! # top_radius_m = 0.0          # cone: radius at the top (frustum)
//! # height_m = 0.1              # cylinder, cone
//! # size_m = [w, h] (plane) or [x, y, z] (box)
//! # axis = [0, 0, 1]            # local z (plane normal, cylinder/cone base -> top),
//! # spin_deg = 0                #   turned about it by spin_deg; or instead
//! # yaw_deg, pitch_deg, roll_deg  # z-y-x rotations of the local frame
//! # albedo = 0.5
//! # checkerboard = { square_m = 0.03, albedo = [0.05, 0.9] }   # planes only
//! ```
//!
//! Version 2 adds `[[objects]]`, and a scene of objects alone needs no
//! `[[nodes]]` or `[[pipes]]` (then the camera takes `trajectory.poses`).
//! Version 1 files load as before.
//!
//! The pipe keys `shape`, `width_m`, `height_m`, `ovality`,
//! `ovality_axis_deg` and the tables `dents`, `bulges`, `patterns` are
//! optional and additive (the format stays version 1): rect ducts
//! ([`crate::network::Section`]), deformations ([`crate::deform`]) and
//! albedo patterns ([`crate::pattern`]), for the laser-ring profiler (the
//! laser-ring paper section 6.3). `docs/scene-format.md` has what each
//! supports.
//!
//! ## Ranges
//!
//! Every number in a scene must be finite (TOML's `nan` and `inf` are
//! rejected with their line) and lie in the range of [`LIMITS`]; the checks
//! between fields (a bend radius above the pipe radius, an obstacle inside
//! its pipe, the camera inside the free space, ...) follow when the network
//! and the trajectory are built. Ids must be non-empty and unique within
//! nodes, pipes and obstacles.
//!
//! The ranges are listed, with those of the other formats, in
//! `docs/limits.md` (the output of `tofpipe limits`).

use crate::error::{Result, SimError, line_of};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use tofpipe_core::tomldoc::{Limit, TomlDoc, check_limits};
use toml::Spanned;

/// Value of the `format` key.
pub const FORMAT: &str = "tofpipe-scene";
/// Newest schema version this build reads (it reads every one from 1).
pub const VERSION: u32 = 2;

/// Default inner diameter: the 40 cm sewer pipe of the pipe-navigation paper section 4.
pub const DEFAULT_DIAMETER_M: f64 = 0.40;
/// Default wall albedo.
pub const DEFAULT_ALBEDO: f64 = 0.5;
/// Default bend radius (axis): 1.5 diameters, a long-radius elbow.
pub const DEFAULT_BEND_RADIUS_M: f64 = 0.60;

/// The range of every number in a scene file (`docs/limits.md`).
pub const LIMITS: &[Limit] = &[
    Limit::new("version", 1.0, VERSION as f64, ""),
    Limit::new("seed", 0.0, i64::MAX as f64, ""),
    Limit::new("defaults.diameter_m", 0.02, 1000.0, "m"),
    Limit::new("defaults.albedo", 0.0, 1.0, ""),
    Limit::new("defaults.bend_radius_m", 0.01, 1000.0, "m"),
    Limit::new("nodes[].position[]", -1e4, 1e4, "m"),
    Limit::new("nodes[].end_albedo", 0.0, 1.0, ""),
    Limit::new("nodes[].bend_radius_m", 0.01, 1000.0, "m"),
    Limit::new("pipes[].diameter_m", 0.02, 1000.0, "m"),
    Limit::new("pipes[].albedo", 0.0, 1.0, ""),
    Limit::new("pipes[].width_m", 0.02, 1000.0, "m"),
    Limit::new("pipes[].height_m", 0.02, 1000.0, "m"),
    Limit::new("pipes[].ovality", 0.0, 0.5, ""),
    Limit::new("pipes[].ovality_axis_deg", -180.0, 180.0, "degrees"),
    Limit::new("pipes[].dents[].at_m", 0.0, 2e4, "m"),
    Limit::new("pipes[].dents[].azimuth_deg", -360.0, 360.0, "degrees"),
    Limit::new("pipes[].dents[].depth_m", 0.0, 500.0, "m"),
    Limit::new("pipes[].dents[].width_deg", 0.0, 180.0, "degrees"),
    Limit::new("pipes[].dents[].length_m", 0.0, 2e4, "m"),
    Limit::new("pipes[].bulges[].at_m", 0.0, 2e4, "m"),
    Limit::new("pipes[].bulges[].azimuth_deg", -360.0, 360.0, "degrees"),
    Limit::new("pipes[].bulges[].height_m", 0.0, 500.0, "m"),
    Limit::new("pipes[].bulges[].width_deg", 0.0, 180.0, "degrees"),
    Limit::new("pipes[].bulges[].length_m", 0.0, 2e4, "m"),
    Limit::new("pipes[].patterns[].albedo", 0.0, 1.0, ""),
    Limit::new("pipes[].patterns[].at_m", 0.0, 2e4, "m"),
    Limit::new("pipes[].patterns[].azimuth_deg", -360.0, 360.0, "degrees"),
    Limit::new("pipes[].patterns[].end_at_m", 0.0, 2e4, "m"),
    Limit::new("pipes[].patterns[].end_azimuth_deg", -360.0, 360.0, "degrees"),
    Limit::new("pipes[].patterns[].width_m", 0.0, 100.0, "m"),
    Limit::new("pipes[].patterns[].length_m", 0.0, 100.0, "m"),
    Limit::new("pipes[].patterns[].radius_m", 0.0, 100.0, "m"),
    Limit::new("pipes[].patterns[].seed", 0.0, i64::MAX as f64, ""),
    Limit::new("pipes[].patterns[].branches", 1.0, 64.0, ""),
    Limit::new("pipes[].patterns[].count", 1.0, 10000.0, ""),
    Limit::new("obstacles[].at_m", 0.0, 2e4, "m"),
    Limit::new("obstacles[].size_m[]", 0.0, 10.0, "m"),
    Limit::new("obstacles[].yaw_deg", -180.0, 180.0, "degrees"),
    Limit::new("obstacles[].offset_m", -10.0, 10.0, "m"),
    Limit::new("obstacles[].elevation_m", 0.0, 10.0, "m"),
    Limit::new("obstacles[].albedo", 0.0, 1.0, ""),
    Limit::new("objects[].position[]", -1e4, 1e4, "m"),
    Limit::new("objects[].radius_m", 0.0, 100.0, "m"),
    Limit::new("objects[].top_radius_m", 0.0, 100.0, "m"),
    Limit::new("objects[].height_m", 0.0, 100.0, "m"),
    Limit::new("objects[].size_m[]", 0.0, 1000.0, "m"),
    Limit::new("objects[].axis[]", -1000.0, 1000.0, ""),
    Limit::new("objects[].spin_deg", -360.0, 360.0, "degrees"),
    Limit::new("objects[].yaw_deg", -360.0, 360.0, "degrees"),
    Limit::new("objects[].pitch_deg", -360.0, 360.0, "degrees"),
    Limit::new("objects[].roll_deg", -360.0, 360.0, "degrees"),
    Limit::new("objects[].albedo", 0.0, 1.0, ""),
    Limit::new("objects[].checkerboard.square_m", 0.0, 100.0, "m"),
    Limit::new("objects[].checkerboard.albedo[]", 0.0, 1.0, ""),
    Limit::new("trajectory.speed_mps", 0.001, 100.0, "m/s"),
    Limit::new("trajectory.fps", 0.01, 1000.0, "frames/s"),
    Limit::new("trajectory.start_m", 0.0, 1e5, "m"),
    Limit::new("trajectory.end_m", 0.0, 1e5, "m"),
    Limit::new("trajectory.mount.offset_m[]", -10.0, 10.0, "m"),
    Limit::new("trajectory.mount.yaw_deg", -180.0, 180.0, "degrees"),
    Limit::new("trajectory.mount.pitch_deg", -180.0, 180.0, "degrees"),
    Limit::new("trajectory.poses[].position[]", -1e4, 1e4, "m"),
    Limit::new("trajectory.poses[].look_at[]", -1e4, 1e4, "m"),
    Limit::new("trajectory.poses[].up[]", -1000.0, 1000.0, ""),
    Limit::new("trajectory.poses[].time_s", 0.0, 1e6, "s"),
];

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    pub format: Spanned<String>,
    pub version: Spanned<u32>,
    #[serde(default)]
    pub name: String,
    #[serde(default)]
    pub description: String,
    #[serde(default)]
    pub seed: u64,
    #[serde(default)]
    pub defaults: Defaults,
    #[serde(default)]
    pub nodes: Vec<Spanned<NodeSpec>>,
    #[serde(default)]
    pub pipes: Vec<Spanned<PipeSpec>>,
    #[serde(default)]
    pub obstacles: Vec<Spanned<ObstacleSpec>>,
    /// Version 2: free-standing surfaces ([`crate::objects`]).
    #[serde(default)]
    pub objects: Vec<Spanned<ObjectSpec>>,
    pub trajectory: Spanned<TrajectorySpec>,
}

/// Kinds of free-standing objects ([`crate::objects`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectKind {
    Plane,
    Box,
    Cylinder,
    Cone,
    Sphere,
}

/// `[[objects]]` (version 2). Which keys a kind takes is checked by
/// [`crate::objects::Object::from_spec`].
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    pub id: Spanned<String>,
    pub kind: Spanned<ObjectKind>,
    pub position: Spanned<[f64; 3]>,
    #[serde(default)]
    pub radius_m: Option<Spanned<f64>>,
    #[serde(default)]
    pub top_radius_m: Option<Spanned<f64>>,
    #[serde(default)]
    pub height_m: Option<Spanned<f64>>,
    #[serde(default)]
    pub size_m: Option<Spanned<Vec<f64>>>,
    #[serde(default)]
    pub axis: Option<Spanned<[f64; 3]>>,
    #[serde(default)]
    pub spin_deg: Option<Spanned<f64>>,
    #[serde(default)]
    pub yaw_deg: Option<Spanned<f64>>,
    #[serde(default)]
    pub pitch_deg: Option<Spanned<f64>>,
    #[serde(default)]
    pub roll_deg: Option<Spanned<f64>>,
    #[serde(default)]
    pub albedo: Option<Spanned<f64>>,
    #[serde(default)]
    pub checkerboard: Option<Spanned<CheckerboardSpec>>,
}

/// A checkerboard albedo on a plane object: squares of `square_m` from the
/// rectangle's corner at local (-w/2, -h/2), that corner's square
/// `albedo[0]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckerboardSpec {
    pub square_m: f64,
    pub albedo: [f64; 2],
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Defaults {
    pub diameter_m: Spanned<f64>,
    pub albedo: Spanned<f64>,
    pub bend_radius_m: Spanned<f64>,
}

impl Default for Defaults {
    fn default() -> Self {
        Defaults {
            diameter_m: Spanned::new(0..0, DEFAULT_DIAMETER_M),
            albedo: Spanned::new(0..0, DEFAULT_ALBEDO),
            bend_radius_m: Spanned::new(0..0, DEFAULT_BEND_RADIUS_M),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum EndKind {
    #[default]
    Open,
    Closed,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeSpec {
    pub id: Spanned<String>,
    pub position: Spanned<[f64; 3]>,
    #[serde(default)]
    pub end: Option<Spanned<EndKind>>,
    #[serde(default)]
    pub end_albedo: Option<Spanned<f64>>,
    #[serde(default)]
    pub bend_radius_m: Option<Spanned<f64>>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipeSpec {
    pub id: Spanned<String>,
    pub from: Spanned<String>,
    pub to: Spanned<String>,
    #[serde(default)]
    pub diameter_m: Option<Spanned<f64>>,
    #[serde(default)]
    pub albedo: Option<Spanned<f64>>,
    /// Cross-section: "round" (default) or "rect".
    #[serde(default)]
    pub shape: Option<Spanned<PipeShape>>,
    /// Rect ducts: inner width (horizontal, across) and height (m).
    #[serde(default)]
    pub width_m: Option<Spanned<f64>>,
    #[serde(default)]
    pub height_m: Option<Spanned<f64>>,
    /// Round pipes: (D_max - D_min) / D of an elliptical section, [0, 0.5).
    #[serde(default)]
    pub ovality: Option<Spanned<f64>>,
    /// Azimuth of the ellipse's major axis (degrees from the horizontal).
    #[serde(default)]
    pub ovality_axis_deg: Option<Spanned<f64>>,
    #[serde(default)]
    pub dents: Vec<Spanned<DentSpec>>,
    #[serde(default)]
    pub bulges: Vec<Spanned<BulgeSpec>>,
    #[serde(default)]
    pub patterns: Vec<Spanned<PatternSpec>>,
}

/// Cross-section of a pipe.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PipeShape {
    #[default]
    Round,
    Rect,
}

/// `[[pipes.dents]]`: an inward cos^2 x cos^2 patch ([`crate::deform`]).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DentSpec {
    pub at_m: f64,
    pub azimuth_deg: f64,
    pub depth_m: f64,
    pub width_deg: f64,
    pub length_m: f64,
}

/// `[[pipes.bulges]]`: the same outwards.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BulgeSpec {
    pub at_m: f64,
    pub azimuth_deg: f64,
    pub height_m: f64,
    pub width_deg: f64,
    pub length_m: f64,
}

/// Kinds of albedo patterns ([`crate::pattern`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PatternKind {
    Crack,
    Corrosion,
    Roots,
    DarkBranch,
    Stains,
}

/// `[[pipes.patterns]]`: an albedo pattern on the wall. Which keys a kind
/// takes is checked by [`crate::pattern::Pattern::from_spec`].
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PatternSpec {
    pub kind: PatternKind,
    pub albedo: f64,
    pub at_m: f64,
    pub azimuth_deg: f64,
    #[serde(default)]
    pub end_at_m: Option<f64>,
    #[serde(default)]
    pub end_azimuth_deg: Option<f64>,
    #[serde(default)]
    pub width_m: Option<f64>,
    #[serde(default)]
    pub length_m: Option<f64>,
    #[serde(default)]
    pub radius_m: Option<f64>,
    #[serde(default)]
    pub seed: Option<u64>,
    #[serde(default)]
    pub branches: Option<u32>,
    #[serde(default)]
    pub count: Option<u32>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObstacleKind {
    Box,
    Plate,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSpec {
    pub id: Spanned<String>,
    pub pipe: Spanned<String>,
    pub kind: ObstacleKind,
    pub at_m: Spanned<f64>,
    pub size_m: Spanned<Vec<f64>>,
    #[serde(default)]
    pub yaw_deg: f64,
    #[serde(default)]
    pub offset_m: Option<Spanned<f64>>,
    #[serde(default)]
    pub elevation_m: Option<Spanned<f64>>,
    #[serde(default)]
    pub albedo: Option<Spanned<f64>>,
}

#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct MountSpec {
    pub offset_m: [f64; 2],
    pub yaw_deg: f64,
    pub pitch_deg: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    pub position: [f64; 3],
    pub look_at: [f64; 3],
    /// World up used to level the camera (default +z).
    #[serde(default)]
    pub up: Option<[f64; 3]>,
    #[serde(default)]
    pub time_s: Option<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectorySpec {
    #[serde(default)]
    pub route: Option<Spanned<Vec<Spanned<String>>>>,
    #[serde(default)]
    pub speed_mps: Option<Spanned<f64>>,
    #[serde(default)]
    pub fps: Option<Spanned<f64>>,
    #[serde(default)]
    pub start_m: Option<Spanned<f64>>,
    #[serde(default)]
    pub end_m: Option<Spanned<f64>>,
    #[serde(default)]
    pub mount: MountSpec,
    #[serde(default)]
    pub poses: Option<Spanned<Vec<PoseSpec>>>,
}

/// A scene file read from disk, with its text for error lines.
#[derive(Debug, Clone)]
pub struct Scene {
    pub path: PathBuf,
    pub text: String,
    pub file: SceneFile,
}

impl Scene {
    /// Reads and parses a scene file (syntax and schema; the network is
    /// checked by [`crate::network::Network::build`]).
    pub fn load(path: &Path) -> Result<Scene> {
        let text = std::fs::read_to_string(path).map_err(|e| SimError::Io { path: path.to_path_buf(), source: e })?;
        Scene::parse(&text, path)
    }

    pub fn parse(text: &str, path: &Path) -> Result<Scene> {
        let file: SceneFile = toml::from_str(text).map_err(|e| SimError::Input {
            path: path.to_path_buf(),
            line: e.span().map(|s| line_of(text, s.start)),
            message: e.message().trim().to_string(),
        })?;
        let scene = Scene { path: path.to_path_buf(), text: text.to_string(), file };
        if scene.file.format.get_ref() != FORMAT {
            return Err(scene.err(scene.file.format.span(), format!("format = {:?}: expected \"{FORMAT}\"", scene.file.format.get_ref())));
        }
        if *scene.file.version.get_ref() > VERSION || *scene.file.version.get_ref() == 0 {
            return Err(scene.err(
                scene.file.version.span(),
                format!("version = {}: this build reads scene version {VERSION}", scene.file.version.get_ref()),
            ));
        }
        if *scene.file.version.get_ref() < 2
            && let Some(o) = scene.file.objects.first()
        {
            return Err(scene.err(o.span(), "[[objects]] need scene version 2 (set version = 2)".into()));
        }
        if scene.file.pipes.is_empty() && scene.file.objects.is_empty() {
            return Err(SimError::Input {
                path: path.to_path_buf(),
                line: None,
                message: "the scene has no [[pipes]] and no [[objects]]: nothing to render".into(),
            });
        }
        scene.check_values()?;
        Ok(scene)
    }

    /// Every number finite and in its [`LIMITS`] range; ids non-empty, and
    /// obstacle ids unique (node and pipe ids are checked where the network
    /// is built).
    fn check_values(&self) -> Result<()> {
        let table: toml::Table = toml::from_str(&self.text).map_err(|e| SimError::Input {
            path: self.path.clone(),
            line: e.span().map(|s| line_of(&self.text, s.start)),
            message: e.message().trim().to_string(),
        })?;
        if let Err(e) = check_limits(&table, LIMITS) {
            return Err(self.field_err(&e.field, e.to_string()));
        }
        let f = &self.file;
        let ids = f.nodes.iter().map(|n| ("node", &n.get_ref().id));
        let ids = ids.chain(f.pipes.iter().map(|p| ("pipe", &p.get_ref().id)));
        let ids = ids.chain(f.objects.iter().map(|o| ("object", &o.get_ref().id)));
        for (what, id) in ids.chain(f.obstacles.iter().map(|o| ("obstacle", &o.get_ref().id))) {
            if id.get_ref().trim().is_empty() {
                return Err(self.err(id.span(), format!("{what} id {:?}: must not be empty", id.get_ref())));
            }
        }
        let mut seen = std::collections::HashSet::new();
        for o in &f.obstacles {
            let id = &o.get_ref().id;
            if !seen.insert(id.get_ref().as_str()) {
                return Err(self.err(id.span(), format!("obstacle id {:?} is used twice", id.get_ref())));
            }
        }
        let mut seen = std::collections::HashSet::new();
        for o in &f.objects {
            let id = &o.get_ref().id;
            if !seen.insert(id.get_ref().as_str()) {
                return Err(self.err(id.span(), format!("object id {:?} is used twice", id.get_ref())));
            }
        }
        Ok(())
    }

    /// An input error about the field at dotted path `field` (its line
    /// looked up in the file's text).
    pub fn field_err(&self, field: &str, message: String) -> SimError {
        SimError::Input { path: self.path.clone(), line: TomlDoc::parse(&self.text).and_then(|d| d.line_of(field)), message }
    }

    /// An input error at byte span `span` of the file.
    pub fn err(&self, span: std::ops::Range<usize>, message: String) -> SimError {
        SimError::Input { path: self.path.clone(), line: if span.end == 0 { None } else { Some(line_of(&self.text, span.start)) }, message }
    }

    /// File name for `dataset.json`.
    pub fn file_name(&self) -> String {
        self.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scene that writes every numeric field of the format, once with a
    /// route and once with explicit poses.
    const EVERY_FIELD: &str = r#"format = "tofpipe-scene"
version = 2
seed = 3
[defaults]
diameter_m = 0.4
albedo = 0.5
bend_radius_m = 0.6
[[nodes]]
id = "a"
position = [0.0, 0.0, 0.0]
end_albedo = 0.3
[[nodes]]
id = "b"
position = [3.0, 0.0, 0.0]
bend_radius_m = 0.7
[[pipes]]
id = "p"
from = "a"
to = "b"
diameter_m = 0.4
albedo = 0.5
width_m = 0.5
height_m = 0.6
ovality = 0.03
ovality_axis_deg = 10.0
[[pipes.dents]]
at_m = 1.5
azimuth_deg = 90.0
depth_m = 0.01
width_deg = 40.0
length_m = 0.3
[[pipes.bulges]]
at_m = 1.5
azimuth_deg = 270.0
height_m = 0.01
width_deg = 40.0
length_m = 0.3
[[pipes.patterns]]
kind = "crack"
albedo = 0.1
at_m = 1.0
azimuth_deg = 0.0
end_at_m = 2.0
end_azimuth_deg = 10.0
width_m = 0.01
length_m = 0.1
radius_m = 0.1
seed = 1
branches = 3
[[obstacles]]
id = "o"
pipe = "p"
kind = "box"
at_m = 2.0
size_m = [0.1, 0.1, 0.1]
yaw_deg = 10.0
offset_m = 0.01
elevation_m = 0.0
albedo = 0.4
[[objects]]
id = "board"
kind = "plane"
position = [2.5, 0.0, 0.0]
radius_m = 0.1
top_radius_m = 0.0
height_m = 0.1
size_m = [0.2, 0.1]
axis = [-1.0, 0.0, 0.0]
spin_deg = 0.0
yaw_deg = 0.0
pitch_deg = 0.0
roll_deg = 0.0
albedo = 0.5
checkerboard = { square_m = 0.02, albedo = [0.1, 0.9] }
[trajectory]
route = ["a", "b"]
speed_mps = 0.3
fps = 10.0
start_m = 0.0
end_m = 1.0
[trajectory.mount]
offset_m = [0.0, 0.0]
yaw_deg = 0.0
pitch_deg = 0.0
[[trajectory.poses]]
position = [0.5, 0.0, 0.0]
look_at = [1.0, 0.0, 0.0]
up = [0.0, 0.0, 1.0]
time_s = 0.0
"#;

    #[test]
    fn every_numeric_field_of_the_format_has_a_range() {
        let table: toml::Table = toml::from_str(EVERY_FIELD).unwrap();
        assert_eq!(tofpipe_core::tomldoc::unlimited_fields(&table, LIMITS), Vec::<String>::new());
        // The text holds every field the schema has: it parses strictly.
        let e = Scene::parse(EVERY_FIELD, Path::new("s.toml")).map(|_| ());
        assert!(e.is_ok(), "{e:?}");
    }

    #[test]
    fn out_of_range_and_nan_values_name_line_and_field() {
        for (from, to, message) in [
            ("yaw_deg = 10.0", "yaw_deg = 400.0", "obstacles[0].yaw_deg: 400 is out of range; valid: [-180, 180] degrees"),
            ("time_s = 0.0", "time_s = nan", "trajectory.poses[0].time_s: NaN is not a finite number; valid: [0, 1e6] s"),
            ("size_m = [0.1, 0.1, 0.1]", "size_m = [0.1, inf, 0.1]", "obstacles[0].size_m[1]: inf is not a finite number"),
        ] {
            let text = EVERY_FIELD.replace(from, to);
            let line = text.lines().position(|l| l == to).unwrap() + 1;
            let e = Scene::parse(&text, Path::new("s.toml")).unwrap_err().to_string();
            assert!(e.starts_with(&format!("s.toml:{line}: {message}")), "{e}");
        }
    }
}
