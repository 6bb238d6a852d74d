//! The measured frames, the twin and its baseline simulation, and the
//! residuals between them.
//!
//! Only the `range` and `amplitude` channels of a measured frame are kept
//! (the EXR reader decodes the file; every other channel, `gt.*` among
//! them, is dropped at once), and of `dataset.json` only the camera size,
//! the frames' times and their poses: never a frame's `truth`.

use crate::error::{EvalError, Result};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use tofpipe_core::dataset::Dataset;
use tofpipe_core::frame::channels;
use tofpipe_sim::profile::{C, CameraProfile};
use tofpipe_sim::render::Renderer;
use tofpipe_sim::scene::Scene;
use tofpipe_sim::sensor::Sensor;
use tofpipe_sim::trajectory::{CameraPose, locate};

/// Seed of every twin render (it keys only the multipath estimate's
/// streams; the baseline has no sensor noise). Fixed, and never the
/// measured dataset's own seed: a real camera has none.
pub const TWIN_SEED: u64 = 0x0d1a_9005;

/// The least range noise (m) added in quadrature to the noise law's
/// prediction in the weights, so that the brightest pixels do not outweigh
/// all others; the noise measured beyond the law (the multipath estimate's
/// own, 2.3 mm median at 16 samples in range and several per cent in
/// amplitude, docs/sensor-model.md) replaces it when larger.
pub const SIGMA_FLOOR_M: f64 = 0.002;

/// One measured frame: what a real camera gives.
#[derive(Debug, Clone)]
pub struct Measured {
    pub range: Vec<f32>,
    pub amplitude: Vec<f32>,
}

/// What the twin simulates of one frame.
#[derive(Debug, Clone)]
pub struct SimFrame {
    pub range: Vec<f32>,
    pub amplitude: Vec<f32>,
    pub intensity: Vec<f32>,
    /// The simulation flags the pixel (saturated, dark, no return).
    pub flagged: Vec<bool>,
}

/// How the twin renders a measured frame's pose.
#[derive(Debug, Clone, Copy)]
enum TwinPose {
    /// The twin's own trajectory has this frame's pose (motion during
    /// the integration is then simulated as `render` does).
    Trajectory(usize),
    /// Any other pose (no motion blur).
    Given(CameraPose, u64),
}

/// The twin: scene, poses, and the baseline profile (the starting profile
/// with its sensor noise off, so that its frames are the expected value).
pub struct Twin {
    pub scene: Scene,
    pub scene_path: PathBuf,
    /// The starting profile, as given (noise on).
    pub start: CameraProfile,
    /// The baseline: `start` with `sensor.noise` off.
    pub baseline: CameraProfile,
    poses: Vec<TwinPose>,
    /// The scene's text, for a twin derived from the frames
    /// ([`super::twin`]): written as `DIR/twin.toml`.
    pub derived_scene: Option<String>,
}

impl Twin {
    /// The baseline profile changed by `edit`, validated.
    pub fn variant(&self, edit: impl FnOnce(&mut CameraProfile)) -> Result<CameraProfile> {
        let mut p = self.baseline.clone();
        edit(&mut p);
        p.validate().map_err(|e| EvalError::input("diagnose: a candidate profile", e.to_string()))?;
        Ok(p)
    }

    /// Renders every frame's pose through `profile`.
    pub fn render(&self, profile: &CameraProfile) -> Result<Vec<SimFrame>> {
        let r = Renderer::new(&self.scene, profile.clone())?;
        self.poses
            .par_iter()
            .map(|p| -> Result<SimFrame> {
                let (range, amplitude, intensity, confidence) = match p {
                    TwinPose::Trajectory(i) => {
                        let f = r.render(*i, TWIN_SEED)?.frame;
                        let ch = |n: &str| f.channel(n).map(|c| c.to_vec());
                        (ch(channels::RANGE)?, ch(channels::AMPLITUDE)?, ch(channels::INTENSITY)?, ch(channels::CONFIDENCE)?)
                    }
                    TwinPose::Given(pose, index) => {
                        let (light, _) = r.render_light(pose, TWIN_SEED, index * 4);
                        let o = r.sensor.read_out(&light, TWIN_SEED, *index);
                        (o.range, o.amplitude, o.intensity, o.confidence)
                    }
                };
                let flagged = confidence.iter().map(|&c| c.is_nan() || c <= 0.0).collect();
                Ok(SimFrame { range, amplitude, intensity, flagged })
            })
            .collect()
    }
}

/// Everything a fit works on.
pub struct Data {
    pub width: usize,
    pub height: usize,
    pub modulation_hz: f64,
    /// Frame times (s), from `dataset.json`.
    pub times: Vec<f64>,
    pub measured: Vec<Measured>,
    pub sim: Vec<SimFrame>,
    /// Inverse-variance weights of the range residual (1/m^2), 0 where a
    /// pixel is not used.
    pub w_range: Vec<Vec<f64>>,
    /// The same for the log amplitude ratio.
    pub w_amp: Vec<Vec<f64>>,
    /// Range noise per pixel (m) by the starting profile's noise law
    /// alone (no floor).
    pub sigma: Vec<Vec<f64>>,
    /// `cos` of each pixel's ray angle to the optical axis.
    pub cos_theta: Vec<f64>,
    pub train: Vec<usize>,
    pub held: Vec<usize>,
    /// Fraction of pixels valid in the measured frames and the baseline.
    pub valid_fraction: f64,
    /// The noise floor of each residual's weights: the white noise beyond
    /// the noise law ([`SIGMA_FLOOR_M`] at least).
    pub floor_range_m: f64,
    pub floor_log_amplitude: f64,
    /// Frames of one pose (the camera standing still), each group in
    /// frame order: the `noise` cause's temporal spread.
    pub groups: Vec<Vec<usize>>,
    /// The starting profile's dark gate (counts; 0 without one).
    pub gate_counts: f64,
}

impl Data {
    pub fn pixels(&self) -> usize {
        self.width * self.height
    }

    /// Ambiguity range c / (2 f), m.
    pub fn ambiguity_m(&self) -> f64 {
        C / (2.0 * self.modulation_hz)
    }

    /// Range residual of the baseline, wrapped into half an ambiguity
    /// range, per frame and pixel (0 where unused).
    pub fn range_residual(&self) -> Vec<Vec<f64>> {
        let amb = self.ambiguity_m();
        self.measured
            .iter()
            .zip(&self.sim)
            .zip(&self.w_range)
            .map(|((m, s), w)| {
                (0..self.pixels()).map(|p| if w[p] > 0.0 { wrap(m.range[p] as f64 - s.range[p] as f64, amb) } else { 0.0 }).collect()
            })
            .collect()
    }

    /// Log amplitude ratio `ln(A_meas / A_sim)`, per frame and pixel, less
    /// the bias that noise gives a demodulated amplitude (`|A + noise|`
    /// reads high by `(sigma_c / A)^2 / 2` in the log, with `sigma_c / A =
    /// sigma_d 4 pi f / c` by the noise law).
    pub fn amp_residual(&self) -> Vec<Vec<f64>> {
        let k = 4.0 * std::f64::consts::PI * self.modulation_hz / C;
        (0..self.measured.len())
            .map(|f| {
                let (m, s, w, sg) = (&self.measured[f], &self.sim[f], &self.w_amp[f], &self.sigma[f]);
                (0..self.pixels())
                    .map(
                        |p| if w[p] > 0.0 { (m.amplitude[p] as f64 / s.amplitude[p] as f64).ln() - 0.5 * (sg[p] * k).powi(2) } else { 0.0 },
                    )
                    .collect()
            })
            .collect()
    }
}

/// `d` wrapped into `[-amb/2, amb/2)`.
pub fn wrap(d: f64, amb: f64) -> f64 {
    (d + 0.5 * amb).rem_euclid(amb) - 0.5 * amb
}

/// Loads the measured dataset and its twin, renders the baseline.
pub fn load(
    measured: &Path,
    twin: Option<&Path>,
    camera: &str,
    sets: &[String],
    holdout: &super::Holdout,
    bar: &indicatif::ProgressBar,
) -> Result<(Twin, Data)> {
    let ds = Dataset::open(measured)?;
    let scene_path = match twin {
        Some(t) => t.to_path_buf(),
        None => {
            let p = ds.dir.join(tofpipe_core::dataset::SCENE_FILE);
            if !p.is_file() {
                return Err(EvalError::input(
                    measured.display().to_string(),
                    "the dataset has no scene.toml to take as the twin; give --twin SCENE".to_string(),
                ));
            }
            p
        }
    };
    let scene = Scene::load(&scene_path)?;
    let start = CameraProfile::load(camera, sets)?;
    let (w, h) = (start.optics.width, start.optics.height);
    let cam = &ds.meta.camera;
    if (cam.width, cam.height) != (w, h) {
        return Err(EvalError::input(
            format!("--camera {camera}"),
            format!(
                "the profile's frames are {w} x {h} pixels, the measured frames {} x {}; give a profile of the measured camera's size",
                cam.width, cam.height
            ),
        ));
    }
    if (cam.modulation_hz - start.modulation_hz).abs() > 1e-6 * start.modulation_hz {
        return Err(EvalError::input(
            format!("--camera {camera}"),
            format!("the profile modulates at {} Hz, the measured camera at {} Hz", start.modulation_hz, cam.modulation_hz),
        ));
    }
    let count = ds.len();
    let (train, held) = holdout.split(count)?;
    let mut baseline = start.clone();
    baseline.sensor.noise.enabled = false;
    // Poses: the twin trajectory's own where they agree, else as given.
    let probe = Renderer::new(&scene, baseline.clone())?;
    let mut poses = Vec::with_capacity(count);
    for (i, fm) in ds.meta.frames.iter().enumerate() {
        let (pos, rot) = (fm.pose.position(), fm.pose.rotation());
        let own = probe.pose(fm.index).ok().filter(|p| (p.position - pos).length() < 1e-6 && p.rotation.dot(rot).abs() > 1.0 - 1e-9);
        poses.push(match own {
            Some(_) => TwinPose::Trajectory(fm.index),
            None => {
                let fwd = rot * glam::DVec3::Z;
                let place = locate(&probe.net, pos, fwd).ok_or_else(|| {
                    EvalError::TwinMismatch(format!(
                        "the camera of frame {i} (at {:.3}, {:.3}, {:.3} m) is not inside any pipe of the twin {}",
                        pos.x,
                        pos.y,
                        pos.z,
                        scene_path.display()
                    ))
                })?;
                TwinPose::Given(CameraPose { time_s: fm.time_s, position: pos, rotation: rot, place }, fm.index as u64)
            }
        });
    }
    drop(probe);
    let groups = pose_groups(&ds.meta.frames.iter().map(|f| (f.pose.position(), f.pose.rotation())).collect::<Vec<_>>());
    let twin = Twin { scene, scene_path, start, baseline, poses, derived_scene: None };
    bar.set_message("reading the measured frames");
    let measured: Vec<Measured> = (0..count)
        .into_par_iter()
        .map(|i| -> Result<Measured> {
            let f = ds.frame(i)?;
            Ok(Measured { range: f.channel(channels::RANGE)?.to_vec(), amplitude: f.channel(channels::AMPLITUDE)?.to_vec() })
        })
        .collect::<Result<_>>()?;
    let times = ds.meta.frames.iter().map(|f| f.time_s).collect();
    baseline_data(twin, measured, times, groups, train, held, bar)
}

/// A twin whose scene's own trajectory holds one pose per measured frame,
/// in order (a twin derived from the frames, [`super::twin`]).
pub fn own_poses_twin(scene: Scene, scene_path: PathBuf, text: String, start: CameraProfile, frames: usize) -> Twin {
    let mut baseline = start.clone();
    baseline.sensor.noise.enabled = false;
    Twin { scene, scene_path, start, baseline, poses: (0..frames).map(TwinPose::Trajectory).collect(), derived_scene: Some(text) }
}

/// Renders the twin's baseline and weighs the residuals of `measured`
/// against it.
pub fn baseline_data(
    twin: Twin,
    measured: Vec<Measured>,
    times: Vec<f64>,
    groups: Vec<Vec<usize>>,
    train: Vec<usize>,
    held: Vec<usize>,
    bar: &indicatif::ProgressBar,
) -> Result<(Twin, Data)> {
    bar.set_message("rendering the baseline");
    let sim = twin.render(&twin.baseline)?;
    let mut data = weigh(&twin, measured, sim, times, train, held)?;
    data.groups = groups;
    Ok((twin, data))
}

/// Two poses are the same when their positions agree to this (m) and
/// their rotations to `1 - |q1 . q2|` below [`SAME_ROTATION`]: the
/// precision `dataset.json` writes them with.
pub const SAME_POSITION_M: f64 = 1e-6;
pub const SAME_ROTATION: f64 = 1e-9;

/// Frames of the same pose, grouped in order of first appearance.
pub fn pose_groups(poses: &[(glam::DVec3, glam::DQuat)]) -> Vec<Vec<usize>> {
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for (i, (p, q)) in poses.iter().enumerate() {
        let same = |j: usize| (poses[j].0 - *p).length() < SAME_POSITION_M && poses[j].1.dot(*q).abs() > 1.0 - SAME_ROTATION;
        match groups.iter_mut().find(|g| same(g[0])) {
            Some(g) => g.push(i),
            None => groups.push(vec![i]),
        }
    }
    groups
}

/// The weights and validity of every pixel: finite and positive in both,
/// amplitude above the floor, not flagged by the simulation.
fn weigh(twin: &Twin, measured: Vec<Measured>, sim: Vec<SimFrame>, times: Vec<f64>, train: Vec<usize>, held: Vec<usize>) -> Result<Data> {
    let start = &twin.start;
    let camera = start.camera();
    let n = camera.len();
    let cos_theta: Vec<f64> = camera.pixel_rays().iter().map(|r| r.z).collect();
    // The noise law of the starting profile.
    let sensor = Sensor::new(&start.sensor, start.modulation_hz, &camera);
    let e = start.sensor.radiometry.electrons_per_count;
    let floor = if start.sensor.confidence.enabled { start.sensor.confidence.min_amplitude_counts as f32 } else { 0.0 };
    // log amplitude noise = range noise * 4 pi f / c (module docs of diagnose)
    let k_amp = 4.0 * std::f64::consts::PI * start.modulation_hz / C;
    let amb = C / (2.0 * start.modulation_hz);
    // Validity and the noise law, per frame and pixel.
    let mut valid = Vec::with_capacity(measured.len());
    let mut sigma_all = Vec::with_capacity(measured.len());
    let (mut used, mut total) = (0usize, 0usize);
    for (m, s) in measured.iter().zip(&sim) {
        if m.range.len() != n || m.amplitude.len() != n {
            return Err(EvalError::input("diagnose", "a measured frame's channels differ in size from the camera".to_string()));
        }
        let mut ok_f = vec![false; n];
        let mut sg = vec![0.0; n];
        for p in 0..n {
            let (rm, am, rs, as_) = (m.range[p], m.amplitude[p], s.range[p], s.amplitude[p]);
            total += 1;
            // A starting profile without noise predicts none: the floor alone.
            let law = if start.sensor.noise.enabled { sensor.predicted_sigma_m(as_ as f64 * e, s.intensity[p] as f64 * e) } else { 0.0 };
            let ok = rm.is_finite()
                && am.is_finite()
                && rs.is_finite()
                && as_.is_finite()
                && rm > 0.0
                && rs > 0.0
                && (rm as f64) < amb
                && am > floor.max(0.0)
                && as_ > floor.max(0.0)
                && !s.flagged[p]
                && law.is_finite();
            sg[p] = if law.is_finite() { law } else { 0.0 };
            ok_f[p] = ok;
            used += ok as usize;
        }
        valid.push(ok_f);
        sigma_all.push(sg);
    }
    // Noise beyond the law (the multipath estimate's, model error): the
    // white part of each residual, from differences of horizontal
    // neighbours (smooth signatures cancel in them), less the law's share.
    let excess = |value: &dyn Fn(usize, usize) -> f64, law_scale: f64| -> f64 {
        let mut d = Vec::new();
        let mut law2 = Vec::new();
        for &f in &train {
            for p in 0..n {
                if p % camera.width + 1 < camera.width && valid[f][p] && valid[f][p + 1] {
                    d.push((value(f, p + 1) - value(f, p)).abs());
                    law2.push((sigma_all[f][p] * law_scale).powi(2));
                }
            }
        }
        if d.is_empty() {
            return 0.0;
        }
        d.sort_by(f64::total_cmp);
        law2.sort_by(f64::total_cmp);
        // MAD of a difference of two normals: 0.6745 sqrt(2) sigma
        let white = d[d.len() / 2] / (0.6745 * std::f64::consts::SQRT_2);
        (white * white - law2[law2.len() / 2]).max(0.0).sqrt()
    };
    let r_of = |f: usize, p: usize| wrap(measured[f].range[p] as f64 - sim[f].range[p] as f64, amb);
    let a_of = |f: usize, p: usize| (measured[f].amplitude[p] as f64 / sim[f].amplitude[p] as f64).ln();
    let floor_r = excess(&r_of, 1.0).max(SIGMA_FLOOR_M);
    let floor_a = excess(&a_of, k_amp).max(SIGMA_FLOOR_M * k_amp);
    let weights = |law_scale: f64, fl: f64| -> Vec<Vec<f64>> {
        (0..measured.len())
            .map(|f| (0..n).map(|p| if valid[f][p] { 1.0 / ((sigma_all[f][p] * law_scale).powi(2) + fl * fl) } else { 0.0 }).collect())
            .collect()
    };
    let w_range = weights(1.0, floor_r);
    let w_amp = weights(k_amp, floor_a);
    Ok(Data {
        width: camera.width,
        height: camera.height,
        modulation_hz: start.modulation_hz,
        times,
        measured,
        sim,
        w_range,
        w_amp,
        sigma: sigma_all,
        cos_theta,
        train,
        held,
        valid_fraction: used as f64 / total.max(1) as f64,
        floor_range_m: floor_r,
        floor_log_amplitude: floor_a,
        groups: Vec::new(),
        gate_counts: floor.max(0.0) as f64,
    })
}
