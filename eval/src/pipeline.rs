//! One scenario end to end: render a scene with a camera profile, navigate
//! the dataset, score the run. `demo`, `regress` and every `sweep` point
//! run this.
//!
//! A scenario's folder holds
//!
//! ```text
//! DIR/scenario.json  what was run (written first: it marks the folder as a
//!                    scenario's, which a later run may replace)
//! DIR/NAME.toml    the scene (named as its file) with the scenario's scene
//!                  overrides applied
//! DIR/map.toml     the landmark map of its route (when it has one)
//! DIR/data/        the dataset (tofpipe render)
//! DIR/run/         the run (tofpipe navigate, or the user's navigator)
//! DIR/score.json, DIR/score.md, DIR/plots/   the score (tofpipe score)
//! ```

use crate::error::{EvalError, Result};
use crate::navigator::Navigator;
use crate::score::{Score, ScoreSettings};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use tofpipe_sim::output::{RenderOptions, render_dataset};

/// What a scenario renders.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scenario {
    /// Scene file.
    pub scene: PathBuf,
    /// Camera profile: a built-in name or a file.
    pub camera: String,
    /// Profile overrides `key=value` (as `render --set`).
    pub sets: Vec<String>,
    /// Scene overrides `key=value`, keys without the `scene.` prefix
    /// (`defaults.albedo=0.3`).
    pub scene_sets: Vec<String>,
    /// Seed (default: the scene's).
    pub seed: Option<u64>,
    /// Render only the first frames.
    pub frames: Option<usize>,
    /// Localise along the route's map (built-in navigator, scenes with a
    /// route).
    pub map: bool,
    /// Write PNG previews into the dataset.
    pub previews: bool,
}

/// The scene text with `sets` applied; each set is checked by parsing the
/// result (unknown keys, wrong types, invalid values are errors naming
/// the set).
pub fn scene_text(scene: &Path, sets: &[String]) -> Result<String> {
    let text = std::fs::read_to_string(scene).map_err(|e| EvalError::io(scene, e))?;
    if sets.is_empty() {
        return Ok(text);
    }
    let mut table: toml::Table = text.parse().map_err(|e| EvalError::input(scene.display().to_string(), format!("{e}")))?;
    for s in sets {
        tofpipe_sim::profile::apply_override(&mut table, s).map_err(|e| EvalError::input(format!("scene.{s}"), e.to_string()))?;
    }
    let out = toml::to_string(&table).map_err(|e| EvalError::input(scene.display().to_string(), format!("{e}")))?;
    let parsed =
        tofpipe_sim::scene::Scene::parse(&out, scene).and_then(|s| tofpipe_sim::network::Network::build(&s).map(|_| ())).map_err(|e| {
            EvalError::input(
                format!("scene overrides {}", sets.iter().map(|s| format!("scene.{s}")).collect::<Vec<_>>().join(" ")),
                e.to_string(),
            )
        });
    parsed?;
    Ok(out)
}

/// The marker file of a scenario folder.
pub const SCENARIO_FILE: &str = "scenario.json";
/// Its `format`.
pub const SCENARIO_FORMAT: &str = "tofpipe-scenario";

/// `dir` may take a scenario: it does not exist, is empty, or holds the
/// marker of an earlier scenario run.
pub fn check_scenario_dir(dir: &Path) -> Result<()> {
    let meta = match std::fs::symlink_metadata(dir) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(EvalError::io(dir, e)),
    };
    let refuse =
        |why: &str| EvalError::input(dir.display().to_string(), format!("{why}; nothing was written (choose another folder or empty it)"));
    if !meta.is_dir() {
        return Err(refuse("exists and is not a folder"));
    }
    let mut entries = std::fs::read_dir(dir).map_err(|e| EvalError::io(dir, e))?;
    if entries.next().is_none() {
        return Ok(());
    }
    let marker = dir.join(SCENARIO_FILE);
    let ours = std::fs::read(&marker)
        .ok()
        .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
        .is_some_and(|v| v.get("format").and_then(|f| f.as_str()) == Some(SCENARIO_FORMAT));
    if ours { Ok(()) } else { Err(refuse("is not empty and was not written by a tofpipe scenario run (it has no scenario.json)")) }
}

impl Scenario {
    /// Checks everything that can be checked without rendering: the scene
    /// with its overrides, the camera profile with its overrides.
    pub fn validate(&self) -> Result<()> {
        scene_text(&self.scene, &self.scene_sets)?;
        tofpipe_sim::profile::CameraProfile::load(&self.camera, &self.sets)?;
        Ok(())
    }

    /// Renders, navigates and scores into `dir` (layout: module docs),
    /// replacing what a previous run of a scenario left there; any other
    /// non-empty folder is refused. `cancel` stops the render between
    /// frames.
    pub fn run(&self, nav: &Navigator, dir: &Path, settings: &ScoreSettings, cancel: Option<Arc<AtomicBool>>) -> Result<Score> {
        self.run_with_progress(nav, dir, settings, cancel, &|_, _, _| {})
    }

    /// [`Scenario::run`], calling `progress(stage, done, total)` as it goes
    /// (stage `render`, `navigate`, `score`).
    pub fn run_with_progress(
        &self,
        nav: &Navigator,
        dir: &Path,
        settings: &ScoreSettings,
        cancel: Option<Arc<AtomicBool>>,
        progress: &(dyn Fn(&str, usize, usize) + Sync),
    ) -> Result<Score> {
        check_scenario_dir(dir)?;
        std::fs::create_dir_all(dir).map_err(|e| EvalError::io(dir, e))?;
        let marker = serde_json::json!({
            "format": SCENARIO_FORMAT,
            "version": 1,
            "scene": self.scene,
            "camera": self.camera,
            "sets": self.sets,
            "scene_sets": self.scene_sets,
            "seed": self.seed,
            "frames": self.frames,
            "map": self.map,
            "navigator": nav.describe(),
        });
        tofpipe_core::fsutil::write_json_atomic(&dir.join(SCENARIO_FILE), &marker)?;
        // Under the scene file's own name: the dataset records it.
        let scene = dir.join(self.scene.file_name().unwrap_or(std::ffi::OsStr::new("scene.toml")));
        tofpipe_core::fsutil::write_atomic(&scene, scene_text(&self.scene, &self.scene_sets)?.as_bytes())?;
        let data = dir.join("data");
        render_dataset(
            &RenderOptions {
                scene: scene.clone(),
                out: data.clone(),
                camera: self.camera.clone(),
                sets: self.sets.clone(),
                frames: self.frames,
                seed: self.seed,
                previews: self.previews,
                cancel,
            },
            &|done, total| progress("render", done, total),
        )?;
        let map = if self.map {
            let m = tofpipe_sim::map::scene_map(&scene)?;
            let path = dir.join("map.toml");
            m.save(&path)?;
            Some(path)
        } else {
            None
        };
        let run = dir.join("run");
        if run.exists() {
            std::fs::remove_dir_all(&run).map_err(|e| EvalError::io(&run, e))?;
        }
        progress("navigate", 0, 1);
        nav.run(&data, &run, map.as_deref())?;
        progress("score", 0, 1);
        let (score, ds, rd) = crate::score::score_dirs(&data, &run, settings)?;
        crate::score::write_score(dir, &score, &ds, &rd)?;
        Ok(score)
    }
}
