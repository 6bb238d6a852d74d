//! A whole render into a dataset folder (layout in
//! [`tofpipe_core::dataset`]).
//!
//! Nothing is written before the scene, profile and trajectory have been
//! validated, so bad input leaves no folder behind. Frames are written into
//! a partial folder that is renamed to `DIR` only once `dataset.json` is in
//! it: an interrupted render never leaves a folder that looks like a
//! dataset. What may be replaced, the lock and the partial folder:
//! [`crate::outdir`].

use crate::error::{Result, SimError};
use crate::profile::CameraProfile;
use crate::render::Renderer;
use crate::scene::Scene;
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use tofpipe_core::dataset::{self, CameraInfo, DatasetMeta, FrameMeta, Pose};
use tofpipe_core::frame::Label;
use tofpipe_core::fsutil::write_json_atomic;

/// What to render.
#[derive(Debug, Clone)]
pub struct RenderOptions {
    pub scene: PathBuf,
    pub out: PathBuf,
    /// Built-in profile name or profile file.
    pub camera: String,
    /// `--set key=value` overrides of the profile.
    pub sets: Vec<String>,
    /// Render the first N frames (a single-pose scene: N frames of its pose).
    pub frames: Option<usize>,
    /// Seed; default: the scene's.
    pub seed: Option<u64>,
    /// Write PNG previews.
    pub previews: bool,
    /// Set (by a signal handler, say) to stop the render: frames in flight
    /// finish, no new one starts, the partial folder is removed and
    /// [`SimError::Interrupted`] returned.
    pub cancel: Option<Arc<AtomicBool>>,
}

/// The most frames one render writes (a 176 x 144 frame with truth is
/// about 0.7 MB: 100 000 frames are 70 GB, an hour of frames at 30 fps).
pub const MAX_FRAMES: usize = 100_000;

/// What was written.
#[derive(Debug, Clone)]
pub struct RenderSummary {
    pub out: PathBuf,
    pub frames: usize,
    pub seed: u64,
    pub bytes: u64,
    /// What the user should know (stale partial folders removed, ...).
    pub notes: Vec<String>,
}

fn io_err(path: &Path, e: std::io::Error) -> SimError {
    SimError::Io { path: path.to_path_buf(), source: e }
}

/// The number of frames to render: `--frames` (at least 1; up to the
/// trajectory's length, or any number for a single pose), else the whole
/// trajectory; at most [`MAX_FRAMES`].
pub(crate) fn frame_count(requested: Option<usize>, len: usize, scene: &Path) -> Result<usize> {
    let count = match requested {
        Some(0) => return Err(SimError::Render("--frames 0: nothing to render; give at least 1".into())),
        Some(n) if len > 1 && n > len => {
            return Err(SimError::Render(format!("--frames {n}: the trajectory of {} has only {len} frames", scene.display())));
        }
        Some(n) => n,
        None => len,
    };
    if count > MAX_FRAMES {
        let what = if requested.is_some() {
            format!("--frames {count}")
        } else {
            format!("the trajectory of {} has {count} frames", scene.display())
        };
        return Err(SimError::Render(format!(
            "{what}: at most {MAX_FRAMES} frames per render; give --frames, or lower trajectory.fps or the route's length"
        )));
    }
    Ok(count)
}

/// Renders a scene into a dataset folder. `progress` is called with the
/// number of frames done so far (from worker threads).
pub fn render_dataset(opts: &RenderOptions, progress: &(dyn Fn(usize, usize) + Sync)) -> Result<RenderSummary> {
    let scene = Scene::load(&opts.scene)?;
    let profile = CameraProfile::load(&opts.camera, &opts.sets)?;
    let renderer = Renderer::new(&scene, profile)?;
    let seed = opts.seed.unwrap_or(scene.file.seed);
    let count = frame_count(opts.frames, renderer.len(), &opts.scene)?;
    let dir = crate::outdir::OutDir::prepare(&opts.out)?;
    let meta = write_into(&renderer, &scene, opts, seed, count, dir.partial(), progress)?;
    let notes = dir.commit()?;
    let bytes = dir_size(&opts.out);
    Ok(RenderSummary { out: opts.out.clone(), frames: meta.frames.len(), seed, bytes, notes })
}

fn dir_size(p: &Path) -> u64 {
    let mut total = 0;
    if let Ok(rd) = std::fs::read_dir(p) {
        for e in rd.flatten() {
            let path = e.path();
            total += if path.is_dir() { dir_size(&path) } else { e.metadata().map(|m| m.len()).unwrap_or(0) };
        }
    }
    total
}

fn write_into(
    renderer: &Renderer,
    scene: &Scene,
    opts: &RenderOptions,
    seed: u64,
    count: usize,
    dir: &Path,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<DatasetMeta> {
    let frames_dir = dir.join("frames");
    let preview_dir = dir.join("preview");
    std::fs::create_dir_all(&frames_dir).map_err(|e| io_err(&frames_dir, e))?;
    if opts.previews {
        std::fs::create_dir_all(&preview_dir).map_err(|e| io_err(&preview_dir, e))?;
    }
    let done = AtomicUsize::new(0);
    let metas: Vec<Result<(FrameMeta, Vec<String>)>> = (0..count)
        .into_par_iter()
        .map(|i| {
            if let Some(c) = &opts.cancel
                && c.load(Ordering::Relaxed)
            {
                return Err(SimError::Interrupted { done: done.load(Ordering::Relaxed), total: count });
            }
            let r = renderer.render(i, seed)?;
            let file = format!("frames/{i:06}.exr");
            r.frame.write_exr(&dir.join(&file))?;
            if opts.previews {
                let (w, h) = (r.frame.width, r.frame.height);
                crate::preview::write_range(&preview_dir.join(format!("{i:06}_range.png")), w, h, r.frame.channel("range")?)?;
                crate::preview::write_amplitude(&preview_dir.join(format!("{i:06}_amplitude.png")), w, h, r.frame.channel("amplitude")?)?;
            }
            let n = done.fetch_add(1, Ordering::Relaxed) + 1;
            progress(n, count);
            let channels = r.frame.channel_names().map(String::from).collect();
            Ok((
                FrameMeta {
                    index: i,
                    time_s: r.pose.time_s,
                    file,
                    pose: Pose::from_glam(r.pose.position, r.pose.rotation),
                    truth: r.truth,
                },
                channels,
            ))
        })
        .collect();
    let mut frames = Vec::with_capacity(count);
    let mut channels = Vec::new();
    for m in metas {
        let (fm, ch) = m?;
        frames.push(fm);
        channels = ch;
    }
    let p = &renderer.profile;
    let cam = renderer.camera.clone();
    let meta = DatasetMeta {
        format: dataset::FORMAT.to_string(),
        version: dataset::VERSION,
        scene: scene.file_name(),
        seed,
        generator: format!("tofpipe {}", env!("CARGO_PKG_VERSION")),
        camera: CameraInfo {
            electrons_per_count: Some(p.sensor.radiometry.electrons_per_count),
            effective_profile: Some(p.to_json()),
            ..CameraInfo::from_model(&p.name, &cam, p.modulation_hz)
        },
        channels,
        labels: Label::ALL
            .iter()
            .map(|l| (serde_json::to_value(l).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default(), *l as u8))
            .collect(),
        frames,
    };
    // The scene as it was read, so that the dataset carries the geometry
    // its truth was derived from (the evaluator checks paths against it).
    tofpipe_core::fsutil::write_atomic(&dir.join(dataset::SCENE_FILE), scene.text.as_bytes())?;
    write_json_atomic(&dir.join("dataset.json"), &meta)?;
    Ok(meta)
}
