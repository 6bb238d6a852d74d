//! Recordings the navigator can run on: a folder of frames, whichever kind
//! it is.
//!
//! [`Recording::open`] looks at a folder and decides:
//!
//! | the folder holds                 | kind                     | camera | frame times | truth |
//! |----------------------------------|--------------------------|--------|-------------|-------|
//! | `dataset.json`                   | [`RecordingKind::Dataset`] (tofpipe dataset, [`crate::dataset`]) | `dataset.json` | `time_s` | yes |
//! | no `dataset.json`, `*.dat` files | [`RecordingKind::Mesa`] (MESA text exports, [`crate::mesa`]) | estimated from the first file | unknown: [`MESA_FRAME_INTERVAL_S`] apart | no |
//!
//! Anything else is an error that says what the folder holds and what
//! would be valid (a parent of recordings gets its sub-folders named).
//!
//! A MESA folder's frames are its `*.dat` files (any case of `.dat`)
//! sorted by file name; other files are ignored. Every frame must have the
//! first one's size. The navigator takes its pixel rays from the first
//! frame's calibrated point cloud ([`crate::mesa::pixel_rays`]); the
//! pinhole of [`crate::mesa::estimate_camera`] is what [`Recording::camera`]
//! reports. MESA amplitudes are raw counts, so a MESA recording's
//! [`FrameSource::default_config`] is [`NavConfig::counts`]; a dataset's is
//! [`NavConfig::counts`] too when its camera profile reports counts (the
//! `sr3000` and `sr4000` profiles, [`Dataset::reports_counts`]), else
//! [`NavConfig::default`] (the simulator's ideal amplitude).
//!
//! Every error from reading a frame names its file.

use crate::camera::CameraModel;
use crate::config::NavConfig;
use crate::dataset::Dataset;
use crate::error::{CoreError, Result};
use crate::frame::{Frame, channels};
use crate::nav::Navigator;
use std::path::{Path, PathBuf};

/// Frame interval given to MESA frames, whose export carries no usable
/// time (the sample viewer's time stamp block is NaN): frame `k` is at
/// `k` seconds, so approach speeds in `tracks.json` are per frame.
pub const MESA_FRAME_INTERVAL_S: f64 = 1.0;

/// Channels [`crate::nav::navigate`] reads from every frame: the range,
/// and the amplitude every gate compares with.
pub const NAV_CHANNELS: [&str; 2] = [channels::RANGE, channels::AMPLITUDE];

/// Where a frame of a recording comes from and when it was taken.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameInfo {
    /// The frame's index (`index` in `dataset.json`, the position in a MESA
    /// folder).
    pub index: usize,
    /// Time of the frame (s).
    pub time_s: f64,
    /// The file it is read from.
    pub path: PathBuf,
}

/// A sequence of frames of one camera: what the navigator runs on.
pub trait FrameSource {
    /// Number of frames.
    fn len(&self) -> usize;
    /// True for a source with no frames.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Frame `i` (position, 0-based): index, time and file.
    fn frame_info(&self, i: usize) -> Option<FrameInfo>;
    /// Reads frame `i`; errors name its file.
    fn read_frame(&self, i: usize) -> Result<Frame>;
    /// A navigator for this source's camera.
    fn navigator(&self, cfg: NavConfig) -> Result<Navigator>;
    /// The configuration that suits the source's amplitude unit.
    fn default_config(&self) -> NavConfig;
}

impl FrameSource for Dataset {
    fn len(&self) -> usize {
        self.meta.frames.len()
    }

    fn frame_info(&self, i: usize) -> Option<FrameInfo> {
        let m = self.meta.frames.get(i)?;
        Some(FrameInfo { index: m.index, time_s: m.time_s, path: self.dir.join(&m.file) })
    }

    fn read_frame(&self, i: usize) -> Result<Frame> {
        self.frame(i)
    }

    fn navigator(&self, cfg: NavConfig) -> Result<Navigator> {
        Navigator::new(&self.camera(), cfg).map_err(|e| e.in_file(&self.dir.join("dataset.json")))
    }

    /// The paper's raw-count gates when the dataset's camera profile
    /// reports counts (its `sensor.radiometry` is enabled, as in the
    /// `sr3000` and `sr4000` profiles), else the ideal profile's scaling.
    fn default_config(&self) -> NavConfig {
        if self.reports_counts() { NavConfig::counts() } else { NavConfig::default() }
    }
}

/// A folder of MESA SwissRanger text exports (`*.dat`).
#[derive(Debug, Clone)]
pub struct MesaFolder {
    pub dir: PathBuf,
    /// The frames' files, sorted by name.
    pub files: Vec<PathBuf>,
    /// Pinhole fitted to the first frame's point cloud.
    pub camera: CameraModel,
    /// RMS residual of that fit (pixels): the lens distortion the pinhole
    /// misses (the navigator's rays come from the point cloud instead).
    pub camera_rms_px: f64,
    rays: Vec<glam::DVec3>,
}

impl MesaFolder {
    /// Opens the `*.dat` files of `dir` (sorted by name; at least one) and
    /// reads the first to find the camera.
    pub fn open(dir: &Path) -> Result<MesaFolder> {
        let files = dat_files(dir)?;
        let Some(first_path) = files.first() else {
            return Err(CoreError::NotFound { path: dir.to_path_buf(), message: "no *.dat files (MESA exports)".into() });
        };
        let first = crate::mesa::read_mesa(first_path)?;
        let (camera, camera_rms_px) = crate::mesa::estimate_camera(&first).map_err(|e| e.in_file(first_path))?;
        let rays = crate::mesa::pixel_rays(&first).map_err(|e| e.in_file(first_path))?;
        Ok(MesaFolder { dir: dir.to_path_buf(), files, camera, camera_rms_px, rays })
    }
}

impl FrameSource for MesaFolder {
    fn len(&self) -> usize {
        self.files.len()
    }

    fn frame_info(&self, i: usize) -> Option<FrameInfo> {
        let path = self.files.get(i)?.clone();
        Some(FrameInfo { index: i, time_s: i as f64 * MESA_FRAME_INTERVAL_S, path })
    }

    fn read_frame(&self, i: usize) -> Result<Frame> {
        let path = self.files.get(i).ok_or_else(|| CoreError::Invalid {
            path: self.dir.clone(),
            message: format!("frame {i} out of range (the folder has {} .dat files)", self.files.len()),
        })?;
        let frame = crate::mesa::read_mesa(path)?;
        if (frame.width, frame.height) != (self.camera.width, self.camera.height) {
            let first = self.files.first().map_or_else(String::new, |p| p.display().to_string());
            return Err(CoreError::Invalid {
                path: path.clone(),
                message: format!(
                    "frame is {} x {} pixels, but the first frame of the folder ({first}) is {} x {}",
                    frame.width, frame.height, self.camera.width, self.camera.height
                ),
            });
        }
        Ok(frame)
    }

    fn navigator(&self, cfg: NavConfig) -> Result<Navigator> {
        let first = self.files.first().cloned().unwrap_or_else(|| self.dir.clone());
        Navigator::from_rays(self.rays.clone(), self.camera.width, self.camera.height, cfg).map_err(|e| e.in_file(&first))
    }

    fn default_config(&self) -> NavConfig {
        NavConfig::counts()
    }
}

/// Which kind of folder a [`Recording`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RecordingKind {
    /// A tofpipe dataset (`dataset.json` + EXR frames).
    Dataset,
    /// A folder of MESA SwissRanger text exports.
    Mesa,
}

/// A folder of frames of either kind (module docs).
#[derive(Debug, Clone)]
pub enum Recording {
    Dataset(Dataset),
    Mesa(MesaFolder),
}

impl Recording {
    /// Opens `dir` as a dataset if it holds `dataset.json`, else as a MESA
    /// folder if it holds `*.dat` files; anything else is an error naming
    /// what the folder holds.
    pub fn open(dir: &Path) -> Result<Recording> {
        if !dir.exists() {
            return Err(CoreError::NotFound { path: dir.to_path_buf(), message: format!("no such folder ({VALID})") });
        }
        if !dir.is_dir() {
            return Err(CoreError::Invalid { path: dir.to_path_buf(), message: format!("is a file, not a folder ({VALID})") });
        }
        if dir.join("dataset.json").exists() {
            return Ok(Recording::Dataset(Dataset::open(dir)?));
        }
        if !dat_files(dir)?.is_empty() {
            return Ok(Recording::Mesa(MesaFolder::open(dir)?));
        }
        Err(CoreError::Invalid { path: dir.to_path_buf(), message: format!("not a recording: {}; {VALID}", describe_folder(dir)?) })
    }

    pub fn kind(&self) -> RecordingKind {
        match self {
            Recording::Dataset(_) => RecordingKind::Dataset,
            Recording::Mesa(_) => RecordingKind::Mesa,
        }
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        match self {
            Recording::Dataset(d) => &d.dir,
            Recording::Mesa(m) => &m.dir,
        }
    }

    /// The camera: from `dataset.json`, or the pinhole estimated from a
    /// MESA folder's first frame.
    pub fn camera(&self) -> CameraModel {
        match self {
            Recording::Dataset(d) => d.camera(),
            Recording::Mesa(m) => m.camera.clone(),
        }
    }

    /// The dataset, for a dataset (its truth, poses and scene).
    pub fn dataset(&self) -> Option<&Dataset> {
        match self {
            Recording::Dataset(d) => Some(d),
            Recording::Mesa(_) => None,
        }
    }

    /// One line on what was opened, e.g. `MESA folder, 4 frames (*.dat),
    /// 176 x 144, no frame times (1 s apart), amplitude in raw counts`.
    pub fn describe(&self) -> String {
        let cam = self.camera();
        match self {
            Recording::Dataset(d) => {
                format!("tofpipe dataset, {} frames, {} x {} ({} camera)", d.len(), cam.width, cam.height, d.meta.camera.profile)
            }
            Recording::Mesa(m) => format!(
                "MESA folder, {} frames (*.dat), {} x {}, no frame times ({MESA_FRAME_INTERVAL_S} s apart), amplitude in raw counts",
                m.len(),
                cam.width,
                cam.height
            ),
        }
    }
}

const VALID: &str = "expected a tofpipe dataset (a folder with dataset.json) or a folder of MESA exports (*.dat)";

impl FrameSource for Recording {
    fn len(&self) -> usize {
        match self {
            Recording::Dataset(d) => FrameSource::len(d),
            Recording::Mesa(m) => m.len(),
        }
    }

    fn frame_info(&self, i: usize) -> Option<FrameInfo> {
        match self {
            Recording::Dataset(d) => d.frame_info(i),
            Recording::Mesa(m) => m.frame_info(i),
        }
    }

    fn read_frame(&self, i: usize) -> Result<Frame> {
        match self {
            Recording::Dataset(d) => d.read_frame(i),
            Recording::Mesa(m) => m.read_frame(i),
        }
    }

    fn navigator(&self, cfg: NavConfig) -> Result<Navigator> {
        match self {
            Recording::Dataset(d) => d.navigator(cfg),
            Recording::Mesa(m) => m.navigator(cfg),
        }
    }

    fn default_config(&self) -> NavConfig {
        match self {
            Recording::Dataset(d) => d.default_config(),
            Recording::Mesa(m) => m.default_config(),
        }
    }
}

/// Checks that `frame` (read from `path`) has every channel of `names`;
/// the error names the file, the channel and the channels it has.
pub fn require_channels(frame: &Frame, path: &Path, names: &[&str]) -> Result<()> {
    for &name in names {
        if frame.get(name).is_none() {
            return Err(CoreError::FrameChannel {
                path: path.to_path_buf(),
                channel: name.to_string(),
                available: frame.channel_names().map(str::to_string).collect(),
            });
        }
    }
    Ok(())
}

/// The `*.dat` files of `dir` (case-insensitive extension), sorted by name.
fn dat_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| CoreError::io(dir, e))? {
        let path = entry.map_err(|e| CoreError::io(dir, e))?.path();
        if path.is_file() && path.extension().is_some_and(|x| x.eq_ignore_ascii_case("dat")) {
            files.push(path);
        }
    }
    files.sort_by(|a, b| a.file_name().cmp(&b.file_name()));
    Ok(files)
}

/// What a folder holds, for an error: `empty`, or its files and
/// sub-folders (the first few of each by name).
fn describe_folder(dir: &Path) -> Result<String> {
    let (mut files, mut folders) = (Vec::new(), Vec::new());
    for entry in std::fs::read_dir(dir).map_err(|e| CoreError::io(dir, e))? {
        let entry = entry.map_err(|e| CoreError::io(dir, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if entry.path().is_dir() { folders.push(name) } else { files.push(name) }
    }
    if files.is_empty() && folders.is_empty() {
        return Ok("the folder is empty".into());
    }
    let only_folders = files.is_empty();
    let list = |what: &str, mut names: Vec<String>| {
        names.sort();
        let n = names.len();
        let shown: Vec<String> = names.into_iter().take(5).collect();
        let more = if n > 5 { format!(", ... ({} more)", n - 5) } else { String::new() };
        format!("{n} {what}{} ({}{more})", if n == 1 { "" } else { "s" }, shown.join(", "))
    };
    let mut parts = Vec::new();
    if !files.is_empty() {
        parts.push(list("file", files));
    }
    if !folders.is_empty() {
        parts.push(list("folder", folders));
    }
    let hint = if only_folders { " (a recording may be one of the folders)" } else { "" };
    Ok(format!("it holds {}{hint}", parts.join(" and ")))
}
