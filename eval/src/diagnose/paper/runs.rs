//! One scene of one variant, end to end: rendered through the variant's
//! profile, navigated by the built-in navigator, scored against the truth
//! (a [`crate::pipeline::Scenario`]); and what the observations read off
//! the result.

use super::observations::SceneKey;
use crate::error::{EvalError, Result};
use crate::navigator::Navigator;
use crate::pipeline::Scenario;
use crate::runformat::RunData;
use crate::score::tracks::SpeedRow;
use crate::score::{Score, ScoreSettings};
use std::path::Path;
use tofpipe_core::dataset::Dataset;
use tofpipe_core::nav::FrameDetections;

/// What the observations need of one scene's run.
#[derive(Debug)]
pub struct SceneRun {
    pub dataset: Dataset,
    pub score: Score,
    pub detections: Vec<FrameDetections>,
    pub run: RunData,
}

/// Renders, navigates and scores `scene` with `camera` and `sets` into
/// `dir` (a scenario folder); the scene's text is written beside it.
pub fn run_scene(scene: SceneKey, camera: &str, sets: &[String], dir: &Path) -> Result<SceneRun> {
    std::fs::create_dir_all(dir).map_err(|e| EvalError::io(dir, e))?;
    let scene_file = dir.join(format!("{}.toml", scene.stem()));
    tofpipe_core::fsutil::write_atomic(&scene_file, scene.text().as_bytes())?;
    let scenario = Scenario { scene: scene_file, camera: camera.into(), sets: sets.to_vec(), ..Default::default() };
    let work = dir.join("scenario");
    let score = scenario.run(&Navigator::BuiltIn { config: None }, &work, &ScoreSettings::default(), None)?;
    let data = work.join("data");
    let run_dir = work.join("run");
    let dataset = Dataset::open(&data)?;
    let det_path = run_dir.join("detections.json");
    let bytes = std::fs::read(&det_path).map_err(|e| EvalError::io(&det_path, e))?;
    let detections: Vec<FrameDetections> =
        serde_json::from_slice(&bytes).map_err(|e| EvalError::run(&det_path, format!("not the built-in navigator's detections: {e}")))?;
    let run = RunData::load(&run_dir, &dataset)?;
    Ok(SceneRun { dataset, score, detections, run })
}

impl SceneRun {
    /// The first frame's cone fit: `(r(0), k)`.
    pub fn first_cone(&self) -> std::result::Result<(f64, f64), String> {
        let d = self.detections.first().ok_or("the run has no frame")?;
        match &d.cone {
            Some(c) => Ok((c.r, c.steepness)),
            None => Err(format!("no cone fit: {}", d.cone_failure.as_deref().unwrap_or("no reason given"))),
        }
    }

    /// Every frame's cone fit: `(frame position, r(0), k)`.
    pub fn cones(&self) -> Vec<(usize, f64, f64)> {
        self.detections.iter().enumerate().filter_map(|(i, d)| d.cone.as_ref().map(|c| (i, c.r, c.steepness))).collect()
    }

    /// The true distance of the obstacle `obstacle` in frame position `i`.
    pub fn obstacle_distance(&self, i: usize) -> Option<f64> {
        self.dataset.meta.frames.get(i)?.truth.obstacles.iter().find(|o| o.id == "obstacle").map(|o| o.distance_m)
    }

    /// Speed deviation (%) of each truth landmark's longest confirmed
    /// track: one speed per approach, as the paper's Table 1 has (short
    /// tracks that a landmark's image breaks into late in an approach are
    /// left out).
    pub fn landmark_deviations(&self) -> Vec<f64> {
        longest(&self.score.tracks.rows, |_| true).into_iter().filter_map(|r| r.deviation_pct).collect()
    }

    /// Speed deviation (%) of the obstacle's longest track (Table 2).
    pub fn obstacle_deviations(&self) -> Vec<f64> {
        self.obstacle_track().and_then(|r| r.deviation_pct).into_iter().collect()
    }

    fn obstacle_track(&self) -> Option<&SpeedRow> {
        let o = self.score.obstacles.as_ref()?;
        longest(&o.tracks.rows, |id| id == "obstacle").into_iter().next()
    }

    /// The obstacle's true distance in the last frame of its longest
    /// track: where it "disappears from the graph" of the paper's Figure
    /// 13, the along-axis view being lost.
    pub fn view_lost_m(&self) -> Option<f64> {
        let last = self.obstacle_track()?.last_index;
        let i = self.dataset.meta.frames.iter().position(|f| f.index == last)?;
        self.obstacle_distance(i)
    }
}

/// Per truth item whose id passes `keep`, its track with the most frames
/// (ties: the first), in the order of the items' first tracks.
fn longest(rows: &[SpeedRow], keep: impl Fn(&str) -> bool) -> Vec<&SpeedRow> {
    let mut best: Vec<&SpeedRow> = Vec::new();
    for r in rows {
        let Some(id) = r.truth_id.as_deref() else { continue };
        if !keep(id) {
            continue;
        }
        match best.iter_mut().find(|b| b.truth_id == r.truth_id) {
            Some(b) if r.frames > b.frames => *b = r,
            Some(_) => {}
            None => best.push(r),
        }
    }
    best
}
