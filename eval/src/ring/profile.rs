//! `tofpipe profile --data DATASET --out RUN [--shape auto|circle|rect]
//! [--motion odometry|texture] [--debug]`: the laser-ring paper's
//! reconstruction over a ring dataset (a rendered one, or a real recording
//! converted to the ring dataset format). Per frame: the stripe along each
//! azimuth (eq. 10), linking of its pieces (eqs. 11-12), the points on the
//! laser plane (eqs. 6, 9, 13), the nominal shape and the deviations from
//! it; all frames stacked along the route into one point cloud.
//!
//! Like a real camera's user, the reconstruction reads only the `laser` and
//! `texture` channels, the camera, the baseline and the poses (or, with
//! `--motion texture`, not even the poses beyond the first: the motion is
//! estimated from consecutive texture panoramas); never a `gt.*` channel
//! or a frame's `truth`.

use super::run::{self, CrossSections, Deformations, FittedShape, FrameDeformations, SectionRecord};
use crate::error::{EvalError, Result};
use glam::{DQuat, DVec3};
use std::path::{Path, PathBuf};
use tofpipe_core::fsutil::write_json_atomic;
use tofpipe_core::ring::dataset::{RingDataset, channels};
use tofpipe_core::ring::deform::{self, DeformParams, NominalKind};
use tofpipe_core::ring::link::{self, LinkParams};
use tofpipe_core::ring::motion::{self, MotionConfig};
use tofpipe_core::ring::reconstruct::{CrossSection, PlyFormat, PointCloud};
use tofpipe_core::ring::stripe::{self, LaserImage, StripeParams};

/// Which nominal shape the sections are measured against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ShapeArg {
    /// Each frame's shape is the one of circle and rectangle that fits its
    /// points with the smaller robust spread.
    Auto,
    Circle,
    Rect,
}

/// Where the poses that stack the sections come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MotionArg {
    /// The dataset's poses (the robot's odometry).
    Odometry,
    /// The first pose, then the motion estimated between consecutive
    /// texture panoramas (the paper's section 4), its length from the
    /// laser's cross-section.
    Texture,
}

#[derive(Debug, clap::Args)]
pub struct ProfileCli {
    /// A ring dataset (from `tofpipe render --camera asodvs`).
    #[arg(long)]
    pub data: PathBuf,
    /// Run folder to write cross_sections.json, deformations.json and pipe.ply into.
    #[arg(long)]
    pub out: PathBuf,
    /// Nominal shape of the pipe.
    #[arg(long, value_enum, default_value = "auto")]
    pub shape: ShapeArg,
    /// Poses of the point cloud: the dataset's odometry, or estimated from the texture panoramas.
    #[arg(long, value_enum, default_value = "odometry")]
    pub motion: MotionArg,
    /// Also write each frame's panoramas with the extracted stripe drawn in (RUN/debug/*.png).
    #[arg(long)]
    pub debug: bool,
}

/// What one frame gave.
struct FrameResult {
    record: SectionRecord,
    deformations: FrameDeformations,
    section: Option<CrossSection>,
}

/// The settings of one reconstruction.
#[derive(Debug, Clone, Default)]
pub struct ProfileSettings {
    pub stripe: StripeParams,
    pub link: LinkParams,
    pub deform: DeformParams,
    /// The camera model to reconstruct with in place of the dataset's (a
    /// calibration of one's own; or a deliberately wrong one, to see what a
    /// calibration error costs).
    pub camera: Option<tofpipe_core::ring::camera::OmniCamera>,
}

/// The reconstruction of one frame (module docs).
fn reconstruct_frame(ds: &RingDataset, index: usize, shape: ShapeArg, settings: &ProfileSettings) -> Result<(FrameResult, Vec<[f64; 2]>)> {
    let meta = &ds.meta.frames[index];
    let frame = ds.frame(index)?;
    let cam = ds.camera();
    let path = ds.frame_path(index).unwrap_or_default();
    let in_file = |e: tofpipe_core::ring::RingError| EvalError::from(tofpipe_core::CoreError::from(e).in_file(&path));
    let image = LaserImage::from_frame(&frame, channels::LASER).map_err(in_file)?;
    let mut record = SectionRecord {
        index,
        odometry_m: meta.odometry_m,
        azimuths: settings.stripe.azimuth_count(),
        found: 0,
        linked: 0,
        points: Vec::new(),
        pixels: Vec::new(),
        fit: None,
        failure: None,
    };
    let mut defs = FrameDeformations { index, odometry_m: meta.odometry_m, measures: None, failure: None };
    let fail = |mut record: SectionRecord, mut defs: FrameDeformations, why: String| {
        record.failure = Some(why.clone());
        defs.failure = Some(why);
        Ok((FrameResult { record, deformations: defs, section: None }, Vec::new()))
    };
    let stripe = match stripe::extract(cam, &image, &settings.stripe) {
        Ok(s) => s,
        Err(e @ tofpipe_core::ring::RingError::NoStripe(_)) => return fail(record, defs, e.to_string()),
        Err(e) => return Err(in_file(e)),
    };
    record.found = stripe.found();
    let linked = match link::link(cam, &image, &stripe, &settings.link) {
        Ok(l) => l,
        Err(e @ tofpipe_core::ring::RingError::NoStripe(_)) => return fail(record, defs, e.to_string()),
        Err(e) => return Err(in_file(e)),
    };
    record.linked = linked.filled.iter().filter(|f| **f).count();
    let pixels: Vec<[f64; 2]> = linked.points.iter().flatten().map(|p| [p.u, p.v]).collect();
    let section = match CrossSection::from_stripe(cam, ds.meta.baseline_m, &linked.points) {
        Ok(s) => s,
        Err(e) => return fail(record, defs, e.to_string()),
    };
    record.points = section.points.clone();
    record.pixels = pixels.clone();
    let measured = match shape {
        ShapeArg::Circle => deform::measure(&section, NominalKind::Circle, &settings.deform),
        ShapeArg::Rect => deform::measure(&section, NominalKind::Rect, &settings.deform),
        ShapeArg::Auto => {
            let c = deform::measure(&section, NominalKind::Circle, &settings.deform);
            let r = deform::measure(&section, NominalKind::Rect, &settings.deform);
            match (c, r) {
                (Ok(c), Ok(r)) => Ok(if r.noise_m < c.noise_m { r } else { c }),
                (Ok(c), Err(_)) => Ok(c),
                (Err(_), r) => r,
            }
        }
    };
    match measured {
        Ok(m) => {
            record.fit = match (m.round, m.rect) {
                (Some(r), _) => Some(FittedShape::Circle { centre: r.centre, radius_m: r.radius_m, rms_m: m.noise_m }),
                (None, Some(r)) => Some(FittedShape::Rect {
                    centre: r.centre,
                    width_m: r.width_m,
                    height_m: r.height_m,
                    angle_deg: r.angle_deg,
                    rms_m: m.noise_m,
                }),
                (None, None) => None,
            };
            defs.measures = Some(m);
        }
        Err(e) => {
            record.failure = Some(e.to_string());
            defs.failure = Some(e.to_string());
        }
    }
    Ok((FrameResult { record, deformations: defs, section: Some(section) }, pixels))
}

/// The panoramas of frame `index` as PNGs with the stripe's points drawn
/// in red: `debug/NNNNNN_laser.png`, `debug/NNNNNN_texture.png`.
fn write_debug(ds: &RingDataset, index: usize, pixels: &[[f64; 2]], dir: &Path) -> Result<()> {
    let frame = ds.frame(index)?;
    let cam = ds.camera();
    let (w, h) = (cam.width, cam.height);
    for ch in [channels::LASER, channels::TEXTURE] {
        let data = frame.channel(ch)?;
        let mut v: Vec<f32> = data.iter().copied().filter(|x| x.is_finite()).collect();
        v.sort_by(f32::total_cmp);
        let hi = v.get((v.len() * 999) / 1000).copied().unwrap_or(1.0).max(f32::MIN_POSITIVE);
        let mut img = image::RgbImage::from_fn(w as u32, h as u32, |x, y| {
            let p = data[y as usize * w + x as usize];
            let g = if p.is_finite() { (p / hi * 255.0).clamp(0.0, 255.0) as u8 } else { 0 };
            image::Rgb([g, g, g])
        });
        for p in pixels {
            let (x, y) = (p[0].round() as i64, p[1].round() as i64);
            if x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h {
                img.put_pixel(x as u32, y as u32, image::Rgb([255, 40, 40]));
            }
        }
        let path = dir.join(format!("{index:06}_{ch}.png"));
        let mut bytes = Vec::new();
        img.write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)
            .map_err(|e| EvalError::input(path.display().to_string(), format!("PNG encoding: {e}")))?;
        tofpipe_core::fsutil::write_atomic(&path, &bytes)?;
    }
    Ok(())
}

/// What `profile` wrote, for the command's summary line.
#[derive(Debug, Clone)]
pub struct ProfileSummary {
    pub frames: usize,
    pub measured: usize,
    pub points: usize,
    /// Frames whose motion was estimated from the texture, and those where
    /// the estimate failed (the previous motion is kept).
    pub motion_estimated: usize,
    pub motion_failed: usize,
}

/// Runs the reconstruction over `data` and writes the run into `out`.
pub fn run(cli: &ProfileCli, progress: &(dyn Fn(usize, usize) + Sync)) -> Result<ProfileSummary> {
    run_with(cli, &ProfileSettings::default(), progress)
}

/// [`run`] with explicit settings.
pub fn run_with(cli: &ProfileCli, settings: &ProfileSettings, progress: &(dyn Fn(usize, usize) + Sync)) -> Result<ProfileSummary> {
    settings.stripe.validate().map_err(tofpipe_core::CoreError::from)?;
    settings.link.validate().map_err(tofpipe_core::CoreError::from)?;
    settings.deform.validate().map_err(tofpipe_core::CoreError::from)?;
    let mut ds = RingDataset::open(&cli.data)?;
    if let Some(cam) = &settings.camera {
        cam.validate().map_err(tofpipe_core::CoreError::from)?;
        if (cam.width, cam.height) != (ds.meta.camera.width, ds.meta.camera.height) {
            return Err(EvalError::input(
                "camera",
                format!(
                    "{} x {} px, but the frames of {} are {} x {}",
                    cam.width,
                    cam.height,
                    cli.data.display(),
                    ds.meta.camera.width,
                    ds.meta.camera.height
                ),
            ));
        }
        ds.meta.camera = cam.clone();
    }
    if ds.is_empty() {
        return Err(EvalError::input(cli.data.display().to_string(), "the ring dataset has no frames"));
    }
    std::fs::create_dir_all(&cli.out).map_err(|e| EvalError::io(&cli.out, e))?;
    let debug_dir = cli.out.join("debug");
    if cli.debug {
        std::fs::create_dir_all(&debug_dir).map_err(|e| EvalError::io(&debug_dir, e))?;
    }
    use rayon::prelude::*;
    let done = std::sync::atomic::AtomicUsize::new(0);
    let n = ds.len();
    let results: Vec<Result<FrameResult>> = (0..n)
        .into_par_iter()
        .map(|i| {
            let (r, pixels) = reconstruct_frame(&ds, i, cli.shape, settings)?;
            if cli.debug {
                write_debug(&ds, i, &pixels, &debug_dir)?;
            }
            progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1, n);
            Ok(r)
        })
        .collect();
    let results: Vec<FrameResult> = results.into_iter().collect::<Result<_>>()?;

    // Poses: the dataset's, or chained from the texture motion.
    let pose = |i: usize| {
        let p = &ds.meta.frames[i].pose;
        (p.position(), p.rotation())
    };
    let mut poses: Vec<(DVec3, DQuat)> = (0..n).map(pose).collect();
    let (mut estimated, mut failed) = (0, 0);
    if cli.motion == MotionArg::Texture {
        let cam = ds.camera();
        let mut prev = ds.frame(0)?;
        let mut last: Option<(DVec3, DQuat)> = None;
        for i in 1..n {
            let cur = ds.frame(i)?;
            let est = motion::estimate(
                prev.channel(channels::TEXTURE)?,
                cur.channel(channels::TEXTURE)?,
                cam,
                results[i - 1].section.as_ref().map(|s| s.points.as_slice()),
                &MotionConfig { seed: ds.meta.seed.wrapping_add(i as u64), ..MotionConfig::default() },
            );
            let step = match est {
                Ok(m) => match m.sensor_displacement(None) {
                    Some(d) => {
                        estimated += 1;
                        Some((d, m.rotation.inverse()))
                    }
                    None => None,
                },
                Err(_) => None,
            };
            let step = step.or_else(|| {
                failed += 1;
                last
            });
            let (p0, q0) = poses[i - 1];
            poses[i] = match step {
                // Sensor 2 at d in frame 1, rotated by q: world = q0 * (q x + d) + p0.
                Some((d, q)) => (p0 + q0 * d, (q0 * q).normalize()),
                None => (p0, q0),
            };
            last = step;
            prev = cur;
        }
    }
    let mut cloud = PointCloud::new();
    for (i, r) in results.iter().enumerate() {
        if let Some(s) = &r.section {
            cloud.push_section(i as u32, s, ds.meta.baseline_m, poses[i].0, poses[i].1);
        }
    }
    let generator = format!("tofpipe {}", env!("CARGO_PKG_VERSION"));
    let shape = match cli.shape {
        ShapeArg::Auto => "auto",
        ShapeArg::Circle => "circle",
        ShapeArg::Rect => "rect",
    };
    let measured = results.iter().filter(|r| r.record.fit.is_some()).count();
    let points = results.iter().map(|r| r.record.points.len()).sum();
    let (records, defs): (Vec<SectionRecord>, Vec<FrameDeformations>) = results.into_iter().map(|r| (r.record, r.deformations)).unzip();
    write_json_atomic(
        &cli.out.join("cross_sections.json"),
        &CrossSections { format: run::FORMAT.into(), version: run::VERSION, generator, shape: shape.into(), frames: records },
    )?;
    write_json_atomic(
        &cli.out.join("deformations.json"),
        &Deformations { format: run::FORMAT.into(), version: run::VERSION, frames: defs },
    )?;
    let ply = cli.out.join("pipe.ply");
    cloud.write_ply(&ply, PlyFormat::BinaryLittleEndian).map_err(|e| tofpipe_core::CoreError::from(e).in_file(&ply))?;
    Ok(ProfileSummary { frames: n, measured, points, motion_estimated: estimated, motion_failed: failed })
}

/// Reads a run folder back (`cross_sections.json`, `deformations.json`),
/// checking format and version.
pub fn read_run(dir: &Path) -> Result<(CrossSections, Deformations)> {
    fn read<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
        let text = std::fs::read_to_string(path).map_err(|e| EvalError::io(path, e))?;
        serde_json::from_str(&text).map_err(|e| EvalError::run(path, format!("line {}: {e}", e.line())))
    }
    let cs: CrossSections = read(&dir.join("cross_sections.json"))?;
    let path = dir.join("cross_sections.json");
    if cs.format != run::FORMAT {
        return Err(EvalError::run(&path, format!("format is {:?}, not {:?}", cs.format, run::FORMAT)));
    }
    if cs.version > run::VERSION {
        return Err(EvalError::run(&path, format!("version {} is newer than this build reads ({})", cs.version, run::VERSION)));
    }
    let defs: Deformations = read(&dir.join("deformations.json"))?;
    Ok((cs, defs))
}
