//! `tofpipe score`: a navigation run held against the truth of the dataset
//! it was run on (`docs/scoring.md` defines every figure).
//!
//! One file a part: [`matching`] pairs detections with the truth,
//! [`landmarks`], [`tracks`] (the pipe-navigation paper's Tables 1 and 2),
//! [`obstacles`], [`paths`] (collisions against the true geometry),
//! [`localisation`]; [`stats`] the summaries; [`markdown`] and [`plots`]
//! what `score` writes besides `score.json`.

pub mod geometry;
pub mod landmarks;
pub mod localisation;
pub mod markdown;
pub mod matching;
pub mod obstacles;
pub mod paths;
pub mod plots;
pub mod stats;
pub mod tracks;

use crate::error::{EvalError, Result};
use crate::runformat::RunData;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use tofpipe_core::dataset::Dataset;
use tofpipe_core::occupancy::RobotConfig;

pub use stats::Stats;

/// `format` of `score.json`.
pub const SCORE_FORMAT: &str = "tofpipe-score";
/// Its version.
pub const SCORE_VERSION: u32 = 1;

/// How detections are held against the truth (`docs/scoring.md`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScoreSettings {
    /// Truth distances that count for detection rates and range errors
    /// (m): the pipe-navigation paper's 0.7-1.5 m, where its landmarks
    /// are detected (section 5.2).
    pub window_m: [f64; 2],
    /// A detection matches a truth landmark within this distance (m).
    pub gate_m: f64,
    /// ... and this angle around the pipe (degrees): 45, half a side's
    /// quadrant, so a match may still be on the wrong side.
    pub gate_deg: f64,
    /// An obstacle detection matches a truth obstacle within this
    /// distance (m).
    pub obstacle_gate_m: f64,
    /// The robot whose paths are checked for collisions.
    pub robot: RobotConfig,
    /// Width of the bins of planning availability against obstacle
    /// distance (m).
    pub availability_bin_m: f64,
}

impl Default for ScoreSettings {
    fn default() -> Self {
        ScoreSettings {
            window_m: [0.7, 1.5],
            gate_m: 0.3,
            gate_deg: 45.0,
            obstacle_gate_m: 0.3,
            robot: RobotConfig::default(),
            availability_bin_m: 0.25,
        }
    }
}

/// Everything `score.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Score {
    pub format: String,
    pub version: u32,
    /// The dataset and run scored (as given).
    pub data: PathBuf,
    pub run: PathBuf,
    pub scene: String,
    /// Camera profile of the dataset.
    pub camera: String,
    /// `navigator` of the run's manifest.
    pub navigator: String,
    pub frames: usize,
    pub settings: ScoreSettings,
    pub landmarks: landmarks::LandmarkScore,
    /// Confirmed landmark tracks against the truth (Table 1).
    pub tracks: tracks::TrackScore,
    /// `None` when the run has no `obstacles.json`.
    pub obstacles: Option<obstacles::ObstacleScore>,
    /// `None` when the run has no `paths.json`.
    pub paths: Option<paths::PathScore>,
    /// `None` when the run has no `localisation.json` or the dataset no
    /// `route_arc_m` truth.
    pub localisation: Option<localisation::LocalisationScore>,
}

/// Which way a metric gets better.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Better {
    Higher,
    Lower,
}

impl Score {
    /// Every figure as a flat `name -> value` table, for `regress` and
    /// `sweep` (`docs/scoring.md` lists the names). Figures without data
    /// (no landmark in the window, no path) are left out.
    pub fn metrics(&self) -> BTreeMap<String, f64> {
        let mut m = BTreeMap::new();
        self.landmarks.metrics(&mut m);
        self.tracks.metrics("tracks", &mut m);
        if let Some(o) = &self.obstacles {
            o.metrics(&mut m);
        }
        if let Some(p) = &self.paths {
            p.metrics(&mut m);
        }
        if let Some(l) = &self.localisation {
            l.metrics(&mut m);
        }
        m
    }
}

/// Which way the metric `name` (of [`Score::metrics`]) gets better.
pub fn better(name: &str) -> Better {
    // Rates and shares (`_rate`, `side_correct`, `availability`) are
    // better higher; errors, deviations, false counts and the path length
    // ratio lower.
    let higher = ["_rate", "side_correct", "availability"];
    let leaf = name.rsplit('.').next().unwrap_or(name);
    if higher.iter().any(|h| leaf.contains(h)) { Better::Higher } else { Better::Lower }
}

/// Scores `run` against `ds`.
pub fn score(ds: &Dataset, run: &RunData, settings: &ScoreSettings) -> Result<Score> {
    let landmarks = landmarks::score(ds, run, settings);
    let tracks = tracks::score_landmark_tracks(ds, &run.tracks, settings);
    let truth = geometry::TrueGeometry::of(ds)?;
    let obstacles =
        run.obstacles.as_ref().map(|o| obstacles::score(ds, o, run.obstacle_tracks.as_deref().unwrap_or(&[]), settings, truth.as_ref()));
    let paths = run.paths.as_ref().map(|p| paths::score(ds, p, settings, truth.as_ref()));
    let localisation = run.localisation.as_ref().and_then(|l| localisation::score(ds, l));
    Ok(Score {
        format: SCORE_FORMAT.into(),
        version: SCORE_VERSION,
        data: ds.dir.clone(),
        run: run.dir.clone(),
        scene: ds.meta.scene.clone(),
        camera: ds.meta.camera.profile.clone(),
        navigator: run.manifest.navigator.clone(),
        frames: ds.len(),
        settings: settings.clone(),
        landmarks,
        tracks,
        obstacles,
        paths,
        localisation,
    })
}

/// Opens `data` and `run`, checks the run and scores it.
pub fn score_dirs(data: &Path, run: &Path, settings: &ScoreSettings) -> Result<(Score, Dataset, RunData)> {
    let ds = Dataset::open(data)?;
    let run = RunData::load(run, &ds)?;
    let s = score(&ds, &run, settings)?;
    Ok((s, ds, run))
}

/// Writes `out/score.json`, `out/score.md` and the plots `out/plots/*.png`
/// (each atomically).
pub fn write_score(out: &Path, score: &Score, ds: &Dataset, run: &RunData) -> Result<()> {
    std::fs::create_dir_all(out).map_err(|e| EvalError::io(out, e))?;
    tofpipe_core::fsutil::write_json_atomic(&out.join("score.json"), score)?;
    tofpipe_core::fsutil::write_atomic(&out.join("score.md"), markdown::render(score).as_bytes())?;
    plots::write_all(&out.join("plots"), score, ds, run)?;
    Ok(())
}
