//! `DIR/sweep.json`: what a sweep folder holds, the grid it is of, and
//! which part of it.
//!
//! A rerun into the same folder must be of the same grid ([`GridSpec`]:
//! scene, camera, parameters, seed, frames, map, navigator, tofpipe's
//! version) and the same shard; `sweep merge` checks that its parts are
//! of one grid.

use super::grid::{Grid, Param};
use super::shard::Shard;
use crate::error::{EvalError, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// `format` of `sweep.json`.
pub const FORMAT: &str = "tofpipe-sweep";
/// Its version.
pub const VERSION: u32 = 1;
/// Its file name.
pub const FILE: &str = "sweep.json";

/// Everything that decides a sweep's results.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridSpec {
    /// The scene file as given (not compared: the digest is).
    pub scene: String,
    /// FNV-1a 64 of the scene file's bytes.
    pub scene_digest: String,
    /// The camera profile as given: a built-in name or a file.
    pub camera: String,
    /// FNV-1a 64 of the profile's text (a built-in one's or the file's).
    pub camera_digest: String,
    pub params: Vec<Param>,
    pub points: usize,
    pub seed: Option<u64>,
    pub frames: Option<usize>,
    pub map: bool,
    /// `built-in` or the `--navigator` command.
    pub navigator: String,
    /// The tofpipe version that rendered and scored it.
    pub tofpipe: String,
}

impl GridSpec {
    /// The grid of these options; reads the scene (and a profile file) for
    /// their digests.
    pub fn new(
        grid: &Grid,
        scene: &Path,
        camera: &str,
        seed: Option<u64>,
        frames: Option<usize>,
        map: bool,
        navigator: String,
    ) -> Result<GridSpec> {
        let scene_digest = digest(&std::fs::read(scene).map_err(|e| EvalError::io(scene, e))?);
        let camera_digest = match tofpipe_sim::profile::BUILTIN.iter().find(|(n, _)| *n == camera) {
            Some((_, text)) => digest(text.as_bytes()),
            None => digest(&std::fs::read(camera).map_err(|e| EvalError::io(camera, e))?),
        };
        Ok(GridSpec {
            scene: scene.display().to_string(),
            scene_digest,
            camera: camera.to_string(),
            camera_digest,
            params: grid.params.clone(),
            points: grid.len(),
            seed,
            frames,
            map,
            navigator,
            tofpipe: env!("CARGO_PKG_VERSION").to_string(),
        })
    }

    /// The grid of the parameters.
    pub fn grid(&self) -> Result<Grid> {
        Grid::new(self.params.clone())
    }

    /// What differs from `other`, one line each (none: the same grid);
    /// `this` and `that` name where each is from.
    pub fn differences(&self, other: &GridSpec, this: &str, that: &str) -> Vec<String> {
        let mut out = Vec::new();
        let mut diff = |what: &str, a: String, b: String| {
            if a != b {
                out.push(format!("{what}: {a} in {this}, {b} in {that}"));
            }
        };
        let params = |g: &GridSpec| g.params.iter().map(|p| format!("--param {}", p.display())).collect::<Vec<_>>().join(" ");
        diff("parameters", params(self), params(other));
        if self.scene_digest != other.scene_digest {
            diff("scene file", format!("{} ({})", self.scene, self.scene_digest), format!("{} ({})", other.scene, other.scene_digest));
        }
        if self.camera_digest != other.camera_digest {
            diff("camera", format!("{} ({})", self.camera, self.camera_digest), format!("{} ({})", other.camera, other.camera_digest));
        }
        let opt = |v: Option<String>| v.unwrap_or_else(|| "not given".into());
        diff("--seed", opt(self.seed.map(|s| s.to_string())), opt(other.seed.map(|s| s.to_string())));
        diff("--frames", opt(self.frames.map(|s| s.to_string())), opt(other.frames.map(|s| s.to_string())));
        diff("--map", self.map.to_string(), other.map.to_string());
        diff("navigator", self.navigator.clone(), other.navigator.clone());
        diff("tofpipe version", self.tofpipe.clone(), other.tofpipe.clone());
        out
    }
}

/// What kind of folder a sweep folder is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// Points were run here (`DIR/points/`).
    Run,
    /// `sweep merge` wrote it from the parts it lists.
    Merge,
}

/// `sweep.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub format: String,
    pub version: u32,
    pub kind: Kind,
    pub grid: GridSpec,
    /// The part of the grid run here; `None`: all of it.
    pub shard: Option<Shard>,
    /// A merge's parts, as given.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub parts: Vec<String>,
}

impl Manifest {
    pub fn new(kind: Kind, grid: GridSpec, shard: Option<Shard>) -> Manifest {
        Manifest { format: FORMAT.into(), version: VERSION, kind, grid, shard, parts: Vec::new() }
    }

    /// `dir/sweep.json`; `Ok(None)` when there is none.
    pub fn load(dir: &Path) -> Result<Option<Manifest>> {
        let path = dir.join(FILE);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(EvalError::io(&path, e)),
        };
        let bad = |m: String| EvalError::input(path.display().to_string(), m);
        let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| bad(format!("not JSON: {e}")))?;
        if v.get("format").and_then(|f| f.as_str()) != Some(FORMAT) {
            return Err(bad(format!("not a tofpipe sweep manifest (format is not \"{FORMAT}\")")));
        }
        let version = v.get("version").and_then(|f| f.as_u64()).unwrap_or(0);
        if version != u64::from(VERSION) {
            return Err(bad(format!("version {version}; this build reads version {VERSION}")));
        }
        serde_json::from_value(v).map(Some).map_err(|e| bad(e.to_string()))
    }

    pub fn save(&self, dir: &Path) -> Result<()> {
        tofpipe_core::fsutil::write_json_atomic(&dir.join(FILE), self)?;
        Ok(())
    }
}

/// FNV-1a, 64 bits, as `fnv1a64:` and 16 hex digits.
pub fn digest(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("fnv1a64:{h:016x}")
}
