//! The run format, `tofpipe-run` version 1: what a navigator writes into a
//! run folder and what `tofpipe score` reads (`docs/run-format.md`, JSON
//! Schemas in `schemas/run/`).
//!
//! A run folder holds
//!
//! - `run.json`, the manifest: format, version, the navigator, and the
//!   dataset it was run on (scene, seed, frame count), so that a run is
//!   never scored against another dataset;
//! - `detections.json`, one entry per dataset frame, in order, with its
//!   landmarks (required);
//! - `tracks.json`, the landmark tracks (required);
//! - `obstacles.json`, `obstacle_tracks.json`, `paths.json`,
//!   `localisation.json` (each optional: a navigator that does not do
//!   that leaves it out, and its scores are absent).
//!
//! The types here are the scorer's view: only the fields it reads. Every
//! other field a navigator writes (the built-in one writes its fits,
//! blob features and rejected candidates) is allowed and ignored.

use crate::error::{EvalError, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use tofpipe_core::dataset::Dataset;
use tofpipe_core::path::PathStatus;
use tofpipe_core::track::{Side, TrackPoint};

/// `format` of `run.json`.
pub const RUN_FORMAT: &str = "tofpipe-run";
/// The version this build reads and writes.
pub const RUN_VERSION: u32 = 1;

/// The dataset a run was made from, as `run.json` names it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetRef {
    /// `scene` of the dataset's `dataset.json`.
    pub scene: String,
    /// `seed` of the dataset's `dataset.json`.
    pub seed: u64,
    /// Number of frames of the dataset.
    pub frames: usize,
}

impl DatasetRef {
    pub fn of(ds: &Dataset) -> DatasetRef {
        DatasetRef { scene: ds.meta.scene.clone(), seed: ds.meta.seed, frames: ds.len() }
    }
}

/// `run.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunManifest {
    pub format: String,
    pub version: u32,
    /// Who wrote the run: `tofpipe <version>` or the user's program.
    pub navigator: String,
    pub dataset: DatasetRef,
}

impl RunManifest {
    pub fn new(navigator: impl Into<String>, ds: &Dataset) -> RunManifest {
        RunManifest { format: RUN_FORMAT.into(), version: RUN_VERSION, navigator: navigator.into(), dataset: DatasetRef::of(ds) }
    }
}

/// Writes `dir/run.json` (atomically).
pub fn write_manifest(dir: &Path, manifest: &RunManifest) -> Result<()> {
    tofpipe_core::fsutil::write_json_atomic(&dir.join("run.json"), manifest)?;
    Ok(())
}

/// A landmark of `detections.json`, as scored.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct RunLandmark {
    pub distance_m: f64,
    pub theta_rad: f64,
    #[serde(default)]
    pub track_id: Option<usize>,
}

/// A frame of `detections.json`, as scored.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct RunFrame {
    pub index: usize,
    pub time_s: f64,
    pub landmarks: Vec<RunLandmark>,
}

/// A track of `tracks.json` or `obstacle_tracks.json`, as scored.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct RunTrack {
    pub track_id: usize,
    #[serde(default)]
    pub side: Option<Side>,
    pub confirmed: bool,
    pub frames: Vec<TrackPoint>,
    #[serde(default)]
    pub speed_mps: Option<f64>,
}

/// An obstacle of `obstacles.json`, as scored.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct RunObstacle {
    pub distance_m: f64,
    pub x_m: f64,
    pub y_m: f64,
    pub width_m: f64,
    pub height_m: f64,
    #[serde(default)]
    pub track_id: Option<usize>,
}

/// A frame of `obstacles.json`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct RunObstacleFrame {
    pub index: usize,
    pub time_s: f64,
    pub obstacles: Vec<RunObstacle>,
}

/// A frame of `paths.json`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct RunPath {
    pub index: usize,
    pub status: PathStatus,
    #[serde(default)]
    pub path_pipe: Vec<[f64; 3]>,
    /// Path points in the camera frame (m): what is checked against the
    /// true geometry.
    #[serde(default)]
    pub path_camera: Vec<[f64; 3]>,
}

/// A frame of `localisation.json`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct RunLocalisation {
    pub index: usize,
    pub time_s: f64,
    pub arc_m: f64,
    #[serde(default)]
    pub std_m: Option<f64>,
    #[serde(default)]
    pub run: Option<String>,
}

/// A run folder, read and checked against its dataset.
#[derive(Debug, Clone)]
pub struct RunData {
    pub dir: PathBuf,
    pub manifest: RunManifest,
    /// One per dataset frame, in the dataset's order.
    pub detections: Vec<RunFrame>,
    pub tracks: Vec<RunTrack>,
    pub obstacles: Option<Vec<RunObstacleFrame>>,
    pub obstacle_tracks: Option<Vec<RunTrack>>,
    pub paths: Option<Vec<RunPath>>,
    pub localisation: Option<Vec<RunLocalisation>>,
}

/// The files of a run: name, required.
pub const RUN_FILES: [(&str, bool); 7] = [
    ("run.json", true),
    ("detections.json", true),
    ("tracks.json", true),
    ("obstacles.json", false),
    ("obstacle_tracks.json", false),
    ("paths.json", false),
    ("localisation.json", false),
];

fn read_json(dir: &Path, name: &str) -> Result<Option<serde_json::Value>> {
    let path = dir.join(name);
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(EvalError::io(path, e)),
    };
    serde_json::from_slice(&bytes).map(Some).map_err(|e| EvalError::run(&path, format!("not valid JSON: {e}")))
}

fn typed<T: serde::de::DeserializeOwned>(path: &Path, v: serde_json::Value) -> Result<T> {
    serde_json::from_value(v).map_err(|e| EvalError::run(path, format!("{e}")))
}

impl RunData {
    /// Reads `dir` and checks it against `ds`: every file against its
    /// schema ([`crate::schema`]), the manifest's dataset against `ds`,
    /// and each per-frame file's indices against the dataset's frames.
    pub fn load(dir: &Path, ds: &Dataset) -> Result<RunData> {
        if !dir.is_dir() {
            return Err(EvalError::run(dir, "no such run folder"));
        }
        let mut values = Vec::new();
        for (name, required) in RUN_FILES {
            let v = read_json(dir, name)?;
            match &v {
                None if required => {
                    let hint = if name == "run.json" {
                        " (a run of tofpipe-run v1 starts with its manifest: docs/run-format.md; runs of tofpipe before v1 had none, navigate again)"
                    } else {
                        ""
                    };
                    return Err(EvalError::run(dir.join(name), format!("missing, and every run must have it{hint}")));
                }
                Some(v) => crate::schema::validate(&dir.join(name), name, v)?,
                None => {}
            }
            values.push(v);
        }
        let mut it = values.into_iter();
        let mut next = |name: &str| it.next().flatten().map(|v| (dir.join(name), v));
        let (p, v) = next("run.json").ok_or_else(|| EvalError::run(dir, "no run.json"))?;
        let manifest: RunManifest = typed(&p, v)?;
        if manifest.format != RUN_FORMAT || manifest.version != RUN_VERSION {
            return Err(EvalError::run(
                p,
                format!("format {:?} version {}: this build reads {RUN_FORMAT:?} version {RUN_VERSION}", manifest.format, manifest.version),
            ));
        }
        let want = DatasetRef::of(ds);
        if manifest.dataset != want {
            return Err(EvalError::run(
                p,
                format!(
                    "the run was made from scene {:?} (seed {}, {} frames), the dataset {} is scene {:?} (seed {}, {} frames): \
                     score a run against the dataset it was navigated on",
                    manifest.dataset.scene,
                    manifest.dataset.seed,
                    manifest.dataset.frames,
                    ds.dir.display(),
                    want.scene,
                    want.seed,
                    want.frames
                ),
            ));
        }
        let detections: Vec<RunFrame> = match next("detections.json") {
            Some((p, v)) => per_frame(&p, v, ds, |d: &RunFrame| d.index)?,
            None => return Err(EvalError::run(dir, "no detections.json")),
        };
        let tracks = match next("tracks.json") {
            Some((p, v)) => tracks_of(&p, v, ds)?,
            None => return Err(EvalError::run(dir, "no tracks.json")),
        };
        let obstacles = next("obstacles.json").map(|(p, v)| per_frame(&p, v, ds, |f: &RunObstacleFrame| f.index)).transpose()?;
        let obstacle_tracks = next("obstacle_tracks.json").map(|(p, v)| tracks_of(&p, v, ds)).transpose()?;
        let paths = next("paths.json").map(|(p, v)| per_frame(&p, v, ds, |f: &RunPath| f.index)).transpose()?;
        let localisation = next("localisation.json").map(|(p, v)| per_frame(&p, v, ds, |f: &RunLocalisation| f.index)).transpose()?;
        Ok(RunData { dir: dir.to_path_buf(), manifest, detections, tracks, obstacles, obstacle_tracks, paths, localisation })
    }
}

/// A per-frame file read as `T`, its frames (`index`) checked against the
/// dataset's.
fn per_frame<T: serde::de::DeserializeOwned>(path: &Path, v: serde_json::Value, ds: &Dataset, index: fn(&T) -> usize) -> Result<Vec<T>> {
    let frames: Vec<T> = typed(path, v)?;
    check_frames(path, ds, frames.iter().map(index))?;
    Ok(frames)
}

/// A track file read, its points checked against the dataset's frames.
fn tracks_of(path: &Path, v: serde_json::Value, ds: &Dataset) -> Result<Vec<RunTrack>> {
    let tracks: Vec<RunTrack> = typed(path, v)?;
    check_track_frames(path, ds, &tracks)?;
    Ok(tracks)
}

/// The indices of a per-frame file against the dataset's: the same frames
/// in the same order.
fn check_frames(path: &Path, ds: &Dataset, indices: impl Iterator<Item = usize>) -> Result<()> {
    let got: Vec<usize> = indices.collect();
    let want: Vec<usize> = ds.meta.frames.iter().map(|f| f.index).collect();
    if got.len() != want.len() {
        return Err(EvalError::run(
            path,
            format!("{} frames, the dataset {} has {}: one entry per dataset frame, in order", got.len(), ds.dir.display(), want.len()),
        ));
    }
    if let Some(k) = got.iter().zip(&want).position(|(a, b)| a != b) {
        return Err(EvalError::run(path, format!("entry {k} is frame {}, the dataset's frame {k} has index {}", got[k], want[k])));
    }
    Ok(())
}

/// Every track point names a frame of the dataset.
fn check_track_frames(path: &Path, ds: &Dataset, tracks: &[RunTrack]) -> Result<()> {
    let known: std::collections::BTreeSet<usize> = ds.meta.frames.iter().map(|f| f.index).collect();
    for (k, t) in tracks.iter().enumerate() {
        if let Some(p) = t.frames.iter().find(|p| !known.contains(&p.index)) {
            return Err(EvalError::run(
                path,
                format!("track {k} (id {}) has a point in frame {}, which the dataset does not have", t.track_id, p.index),
            ));
        }
    }
    Ok(())
}
