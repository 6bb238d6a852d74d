//! A whole ring render into a ring dataset folder (layout in
//! [`tofpipe_core::ring::dataset`]), with the guarantees of the ToF
//! datasets ([`crate::output`]): nothing is written before scene, profile
//! and trajectory are valid; frames go into a partial folder that becomes
//! `--out` only once `dataset.json` is in it ([`crate::outdir`]: what may
//! be replaced, the lock); every file is written atomically.

use super::profile::RingProfile;
use super::render::RingRenderer;
use crate::error::{Result, SimError};
use crate::scene::Scene;
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use tofpipe_core::dataset::{Pose, SCENE_FILE};
use tofpipe_core::frame::Label;
use tofpipe_core::fsutil::{write_atomic, write_json_atomic};
use tofpipe_core::ring::dataset::{self, RingDatasetMeta, RingFrameMeta, channels};

/// What to render.
#[derive(Debug, Clone)]
pub struct RingRenderOptions {
    pub scene: PathBuf,
    pub out: PathBuf,
    /// Built-in ring profile name (`asodvs`) or profile file.
    pub profile: String,
    /// `--set key=value` overrides of the profile.
    pub sets: Vec<String>,
    /// Render the first N frames (a single-pose scene: N frames of its pose).
    pub frames: Option<usize>,
    /// Seed; default: the scene's.
    pub seed: Option<u64>,
    /// Write PNG previews (`preview/NNNNNN_laser.png`, `_texture.png`).
    pub previews: bool,
    /// Set to stop the render ([`SimError::Interrupted`], nothing left).
    pub cancel: Option<Arc<AtomicBool>>,
}

/// What was written.
#[derive(Debug, Clone)]
pub struct RingRenderSummary {
    pub out: PathBuf,
    pub frames: usize,
    pub seed: u64,
    /// Frames whose laser plane met no wall (empty cross-section).
    pub empty_sections: Vec<usize>,
    /// What the user should know (replaced folders, empty sections, ...).
    pub notes: Vec<String>,
}

/// The preview file names of frame `index`.
pub fn preview_files(index: usize) -> [String; 2] {
    [format!("preview/{index:06}_laser.png"), format!("preview/{index:06}_texture.png")]
}

/// Loads scene and profile, renders and writes the dataset to `opts.out`.
/// `progress(done, total)` is called from worker threads.
pub fn render_ring_dataset(opts: &RingRenderOptions, progress: &(dyn Fn(usize, usize) + Sync)) -> Result<RingRenderSummary> {
    let scene = Scene::load(&opts.scene)?;
    let profile = RingProfile::load(&opts.profile, &opts.sets)?;
    let renderer = RingRenderer::new(&scene, profile)?;
    let seed = opts.seed.unwrap_or(scene.file.seed);
    let count = crate::output::frame_count(opts.frames, renderer.len(), &opts.scene)?;
    let dir = crate::outdir::OutDir::prepare(&opts.out)?;
    let meta = write_ring_dataset(&renderer, &scene, dir.partial(), count, seed, opts.previews, opts.cancel.as_deref(), progress)?;
    let mut notes = dir.commit()?;
    let empty_sections: Vec<usize> = meta.frames.iter().filter(|f| f.truth.is_empty()).map(|f| f.index).collect();
    if !empty_sections.is_empty() {
        notes.push(format!(
            "{} of {} frames: the laser plane meets no wall (empty cross-section; first: frame {})",
            empty_sections.len(),
            meta.frames.len(),
            empty_sections[0]
        ));
    }
    Ok(RingRenderSummary { out: opts.out.clone(), frames: meta.frames.len(), seed, empty_sections, notes })
}

/// Renders frames `0..count` into the folder `dir` (which must exist;
/// normally [`crate::outdir::OutDir::partial`]): `frames/*.exr`, previews,
/// `scene.toml`, and `dataset.json` last. Returns what `dataset.json` holds.
#[allow(clippy::too_many_arguments)]
pub fn write_ring_dataset(
    renderer: &RingRenderer,
    scene: &Scene,
    dir: &Path,
    count: usize,
    seed: u64,
    previews: bool,
    cancel: Option<&AtomicBool>,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<RingDatasetMeta> {
    let io = |p: &Path, e: std::io::Error| SimError::Io { path: p.to_path_buf(), source: e };
    let frames_dir = dir.join("frames");
    std::fs::create_dir_all(&frames_dir).map_err(|e| io(&frames_dir, e))?;
    if previews {
        let p = dir.join("preview");
        std::fs::create_dir_all(&p).map_err(|e| io(&p, e))?;
    }
    let full_scale = renderer.profile.noise.full_scale();
    let done = AtomicUsize::new(0);
    let metas: Vec<Result<RingFrameMeta>> = (0..count)
        .into_par_iter()
        .map(|i| {
            if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
                return Err(SimError::Interrupted { done: done.load(Ordering::Relaxed), total: count });
            }
            let r = renderer.render(i, seed)?;
            let file = format!("frames/{i:06}.exr");
            r.frame.write_exr(&dir.join(&file))?;
            if previews {
                let (w, h) = (r.frame.width, r.frame.height);
                let [lp, tp] = preview_files(i);
                super::preview::write_grey(&dir.join(lp), w, h, r.frame.channel(channels::LASER)?, full_scale)?;
                super::preview::write_grey(&dir.join(tp), w, h, r.frame.channel(channels::TEXTURE)?, full_scale)?;
            }
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, count);
            Ok(RingFrameMeta {
                index: i,
                file,
                time_s: r.pose.time_s,
                pose: Pose::from_glam(r.pose.position, r.pose.rotation),
                odometry_m: r.odometry_m,
                truth: r.truth,
            })
        })
        .collect();
    let frames = metas.into_iter().collect::<Result<Vec<_>>>()?;
    let p = &renderer.profile;
    let meta = RingDatasetMeta {
        format: dataset::FORMAT.to_string(),
        version: dataset::VERSION,
        scene: scene.file_name(),
        seed,
        generator: format!("tofpipe {}", env!("CARGO_PKG_VERSION")),
        profile: p.to_json(),
        camera: p.camera.clone(),
        baseline_m: p.laser.baseline_m,
        channels: channels::ALL.iter().map(|c| c.to_string()).collect(),
        labels: Label::ALL
            .iter()
            .map(|l| (serde_json::to_value(l).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default(), *l as u8))
            .collect(),
        frames,
    };
    write_atomic(&dir.join(SCENE_FILE), scene.text.as_bytes())?;
    write_json_atomic(&dir.join("dataset.json"), &meta)?;
    Ok(meta)
}
