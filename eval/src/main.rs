//! `tofpipe`: render pipe-network scenes into ToF datasets, export meshes,
//! run the demo and the benchmarks.

use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use tofpipe_eval::error::EvalError;
use tofpipe_eval::{bench, calibrate, crosscheck, demo, diagnose, fit_cmd, limits, map_cmd, navigate, regress, report, score, sweep};
use tofpipe_sim::SimError;
use tofpipe_sim::output::{RenderOptions, render_dataset};

/// mimalloc keeps the pages of freed frame buffers for the next frame;
/// glibc's malloc hands them back to the kernel (frames are a few 100 kB
/// per channel), and the page faults of taking them again cost more than
/// rendering an ideal frame.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[derive(Parser)]
#[command(name = "tofpipe", version, about = "Time-of-flight camera simulator and evaluator for pipe-inspecting robots")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a scene into a dataset folder (frames as EXR, dataset.json, PNG previews).
    Render {
        /// Scene file (TOML).
        #[arg(long)]
        scene: PathBuf,
        /// Output dataset folder.
        #[arg(long)]
        out: PathBuf,
        /// Camera profile: a built-in name (ideal, sr3000, sr4000, mlx75027; asodvs, the laser-ring profiler, writes a ring dataset) or a .toml file.
        #[arg(long, default_value = "ideal")]
        camera: String,
        /// Render the first N frames; for a single-pose scene, N frames of that pose.
        #[arg(long)]
        frames: Option<usize>,
        /// Seed of every random draw (default: the scene's `seed`).
        #[arg(long)]
        seed: Option<u64>,
        /// Override a profile value, e.g. --set sensor.subpixel.n=3 (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Do not write PNG previews.
        #[arg(long)]
        no_preview: bool,
    },
    /// The whole pipeline on network.toml (the pipe-navigation paper's Figure 6): render its route, navigate with the route's map, score against the truth, write out/demo/report.html.
    Demo {
        /// The demo's folder (replaced only if it is empty or an earlier demo's).
        #[arg(long, default_value = "out/demo")]
        out: PathBuf,
        /// Camera profile: a built-in name (sr3000, sr4000, mlx75027, ideal) or a .toml file.
        #[arg(long, default_value = "sr3000")]
        camera: String,
        /// Render only the first N frames (a quicker look).
        #[arg(long)]
        frames: Option<usize>,
    },
    /// Write the scene's geometry as a triangle mesh (binary little-endian PLY).
    Mesh {
        #[arg(long)]
        scene: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Segments around each pipe's circumference.
        #[arg(long, default_value_t = 256)]
        segments: usize,
    },
    /// Run the navigation library (pipe fit, landmarks, tracking, obstacles, paths, localisation) over a dataset.
    Navigate {
        /// A dataset folder (from `tofpipe render`) or a folder of MESA `.dat` exports (a real SR3000/SR4000 recording).
        #[arg(long)]
        data: PathBuf,
        /// Run folder to write detections.json, tracks.json, obstacles.json, obstacle_tracks.json, paths.json (and localisation.json with --map) into.
        #[arg(long)]
        out: PathBuf,
        /// Navigation configuration (TOML); default: the pipe-navigation paper's values (its raw-count gates for a MESA folder and for datasets of a profile that reports counts, such as sr3000).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Also write each frame's deviation image (EXR) and along-axis view with its path (PNG).
        #[arg(long)]
        debug: bool,
        /// Landmark map of the route (from `tofpipe map`): also localise the robot along it (writes localisation.json).
        #[arg(long)]
        map: Option<PathBuf>,
        /// A calibration file: a stage-2 range map (`tofpipe calibrate --stage 2`), each frame's range corrected with it first; or a stage-1 lens (`--stage 1`), whose pixel rays replace the recording's.
        #[arg(long)]
        calibration: Option<PathBuf>,
    },
    /// Fit the grasping paper's calibration from a dataset of a known target: stage 1, intrinsics and lens distortion from checkerboard corners (Zhang's method; scenes/checkerboard.toml), or stage 2, the per-pixel range map c = m d + o (scenes/wall_sweep.toml). Stage 3 is `fit --known-plane`.
    Calibrate {
        /// Calibration stage: 1 (the lens from a checkerboard) or 2 (the per-pixel range map from a wall at known distances).
        #[arg(long, value_parser = clap::value_parser!(u8).range(1..=3))]
        stage: u8,
        /// Stage 1: the board's inner corners, NXxNY (default: from the dataset's truth).
        #[arg(long)]
        board: Option<String>,
        /// Stage 1: the board's square size in metres (with --board).
        #[arg(long)]
        square_m: Option<f64>,
        /// Dataset of the target (its gt.range is the known geometry); with --planes also a MESA folder or a measured recording's sidecar.
        #[arg(long)]
        data: PathBuf,
        /// Calibration file to write (TOML); an existing file is replaced only if it is a calibration of the same stage.
        #[arg(long)]
        out: PathBuf,
        /// Stage 1 without a checkerboard: the lens that makes these pixel rectangles of one frame flattest, C0,R0,C1,R1;... (columns C0..C1, rows R0..R1, ends excluded; each shows one plane, e.g. a wall and a table).
        #[arg(long)]
        planes: Option<String>,
        /// With --planes: pairs of regions known to be perpendicular, A-B,... (0-based), e.g. 0-1 for a wall and the table before it.
        #[arg(long)]
        perpendicular: Option<String>,
        /// With --planes: fit the radial term k2 too (else only the focal length and k1).
        #[arg(long)]
        fit_k2: bool,
        /// With --planes: also fit a range offset and write it here as a stage-2 file (the same offset at every pixel).
        #[arg(long)]
        range_out: Option<PathBuf>,
        /// With --planes: the frame (0-based).
        #[arg(long, default_value_t = 0)]
        frame: usize,
        /// With --planes: camera profile of the start lens, for a recording without one (e.g. mlx75027).
        #[arg(long)]
        camera: Option<String>,
        /// With --planes: the folder of a sidecar's arrays, when not beside it.
        #[arg(long)]
        data_dir: Option<PathBuf>,
    },
    /// Score a navigation run against the truth of its dataset: writes DIR/score.json, DIR/score.md and DIR/plots/*.png.
    Score {
        /// The dataset the run was navigated on.
        #[arg(long)]
        data: PathBuf,
        /// The run folder (tofpipe navigate's, or any navigator's in the run format: docs/run-format.md).
        #[arg(long)]
        run: PathBuf,
        /// Folder to write the score into.
        #[arg(long)]
        out: PathBuf,
    },
    /// The laser-ring paper's reconstruction over a ring dataset (rendered with a ring profile such as asodvs): cross-sections, point cloud, deformations (RUN/cross_sections.json, pipe.ply, deformations.json).
    Profile(tofpipe_eval::ring::profile::ProfileCli),
    /// Write DIR/report.html: one self-contained page of a score folder (plots, tables, key frames, the scene and profile).
    Report(report::ReportCli),
    /// Render, navigate and score the named scenarios of eval/baselines/ and compare each metric with its baseline (exit status 1 naming each metric that got worse).
    Regress(regress::RegressCli),
    /// Render, navigate and score every point of a grid of camera-profile and scene parameters (sweep.csv, plots); `sweep merge` joins the shards of a cluster run.
    Sweep(sweep::SweepCli),
    /// The grasping paper's primitive recognition on one frame: planes, spheres, cylinders, cones and boxes found automatically (or one of a given kind from a seed pixel), after the stage-2 and stage-3 calibrations; writes DIR/primitives.json, segments.png and overlay.png.
    Fit(fit_cmd::FitArgs),
    /// Derive the landmark map of a scene's route (runs and landmarks by arc length) for `navigate --map`.
    Map {
        /// Scene file (TOML) whose trajectory.route the map describes.
        #[arg(long)]
        scene: PathBuf,
        /// Map file to write (TOML); an existing file is replaced only if it is a tofpipe map.
        #[arg(long)]
        out: PathBuf,
    },
    /// Render one frame with tofpipe and with Mitsuba 3 (mitransient) and
    /// compare depth, direct amplitude and multipath (writes DIR/report.json
    /// and difference maps; exit status 1 on a mismatch).
    Crosscheck {
        #[arg(long)]
        scene: PathBuf,
        #[arg(long, default_value_t = 0)]
        frame: usize,
        /// Multipath samples per pixel, each renderer, each bounce setting.
        #[arg(long, default_value_t = 2048)]
        spp: u32,
        /// Mitsuba's samples per pixel with 1 and 2 bounces (default: --spp).
        #[arg(long)]
        mitsuba_spp: Option<u32>,
        /// Samples per pixel with unlimited bounces (default: --spp; 0: skip
        /// the unlimited and like-for-like settings).
        #[arg(long)]
        spp_unlimited: Option<u32>,
        /// Segments around each pipe's circumference of the shared mesh.
        #[arg(long, default_value_t = 256)]
        segments: usize,
        /// Indirect bounces tofpipe renders against Mitsuba's unlimited depth.
        #[arg(long, default_value_t = 8)]
        unlimited_bounces: u32,
        #[arg(long)]
        out: PathBuf,
        /// A deliberate error on the Mitsuba side: albedo=FACTOR or
        /// camera_offset_m=D (along the view); the comparison must then fail.
        #[arg(long, value_name = "KEY=VALUE")]
        perturb: Vec<String>,
        /// Python with the pinned packages (default: target/crosscheck-venv,
        /// set up by eval/crosscheck/setup.sh when missing).
        #[arg(long)]
        python: Option<PathBuf>,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Check the multipath agreement of the image mean only (the ring and
        /// label regions are still reported).
        #[arg(long)]
        image_mean_only: bool,
        /// Also measure each renderer's time to 2 mm per-pixel noise of the
        /// one-bounce multipath range error, at these samples per pixel.
        #[arg(long, value_delimiter = ',')]
        timing: Vec<u32>,
        /// Independent renders per --timing point.
        #[arg(long, default_value_t = 8)]
        timing_draws: usize,
        /// Also compare --unlimited-bounces bounces on both sides (Mitsuba
        /// max_depth = bounces + 2), besides Mitsuba's unlimited depth.
        #[arg(long)]
        like_for_like: bool,
    },
    /// Hold measured frames (range and amplitude) against the simulation of their twin: name the camera-model defect that explains the residual, fit it, check it on held-out frames (writes DIR/diagnosis.json, DIR/report.md, DIR/profile.toml; docs/diagnose.md).
    Diagnose {
        /// The measured frames: a tofpipe dataset folder (only its range and amplitude channels and its poses are read), a folder of MESA exports (*.dat), or NumPy arrays with their sidecar TOML (docs/measured-format.md).
        #[arg(long, required_unless_present = "paper", conflicts_with = "paper")]
        measured: Option<PathBuf>,
        /// Instead of measured frames: a paper's own measurements of its camera, each computed from simulated runs with the starting profile, with each defect off in turn and with the free parameters fitted (writes DIR/paper.json, DIR/paper.md, DIR/profile.toml).
        #[arg(long, value_enum)]
        paper: Option<tofpipe_eval::diagnose::paper::Paper>,
        /// With --paper: only the straight pipe's observations (a few minutes instead of about 15).
        #[arg(long, requires = "paper")]
        quick: bool,
        /// The twin's scene (default: the dataset's scene.toml), or pipe:DIAMETER for a recording of a camera standing still in a straight pipe of that inner diameter (m): the twin is derived from the frames.
        #[arg(long)]
        twin: Option<PathBuf>,
        /// Starting camera profile: a built-in name or a .toml file.
        #[arg(long, default_value = "sr3000")]
        camera: String,
        /// Override a starting-profile value (repeatable), as for `render`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Frames held out of the fit: every:N or frames:A-B (positions from 0).
        #[arg(long, default_value = "every:4")]
        holdout: String,
        /// Folder to write the diagnosis into.
        #[arg(long)]
        out: PathBuf,
    },
    /// Print the valid range of every number in scenes, camera profiles,
    /// navigation configurations and dataset.json (Markdown; docs/limits.md
    /// is this output).
    Limits,
    /// Measure rendering speed, no file writing: frames per second with frames in flight as `render` runs them, and the latency of one frame at a time.
    Bench {
        /// Scenes to measure (default: scenes/straight.toml and scenes/network.toml).
        #[arg(long)]
        scene: Vec<PathBuf>,
        #[arg(long, default_value = "ideal")]
        camera: String,
        /// Seconds to measure each scene for (0.1 to 3600).
        #[arg(long, default_value_t = 3.0, value_parser = bench_seconds)]
        seconds: f64,
        /// Override a profile value (repeatable), as for `render`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Instead: the multipath estimate's per-pixel noise against samples
        /// per pixel, with this many indirect bounces (on --scene, default
        /// scenes/straight.toml).
        #[arg(long)]
        multipath: Option<u32>,
        /// Samples per pixel to try with --multipath.
        #[arg(long, value_delimiter = ',', default_value = "16,64,256")]
        spp: Vec<u32>,
        /// Noise draws per setting with --multipath.
        #[arg(long, default_value_t = 6)]
        draws: usize,
    },
}

/// `--seconds` of `bench`: a finite measuring time, 0.1 s to an hour.
fn bench_seconds(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|e| format!("{s:?}: {e}"))?;
    if (0.1..=3600.0).contains(&v) { Ok(v) } else { Err(format!("{s}: give 0.1 to 3600 seconds")) }
}

fn progress_bar(len: usize, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(len as u64);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} frames, {per_sec}, eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
}

/// The interrupt flag of `render` and `demo`: renders stop starting
/// frames, remove their partial folder and exit with status 130.
fn interrupt_flag() -> Arc<AtomicBool> {
    tofpipe_eval::interrupt::flag("finishing the frames in flight and removing the partial dataset")
}

/// Runs a render under a progress bar: an interrupted render exits with
/// [`tofpipe_eval::interrupt::EXIT_INTERRUPTED`], and the summary's notes
/// (`notes(summary)`) are printed to stderr.
fn with_render_bar<S>(
    render: impl FnOnce(&(dyn Fn(usize, usize) + Sync)) -> Result<S, SimError>,
    notes: impl Fn(&S) -> &Vec<String>,
) -> Result<S, EvalError> {
    let bar = progress_bar(0, "render");
    let summary = render(&|done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    });
    bar.finish_and_clear();
    let summary = match summary {
        Ok(s) => s,
        Err(e @ SimError::Interrupted { .. }) => {
            eprintln!("error: {e}");
            std::process::exit(tofpipe_eval::interrupt::EXIT_INTERRUPTED.into());
        }
        Err(e) => return Err(e.into()),
    };
    for n in notes(&summary) {
        eprintln!("note: {n}");
    }
    Ok(summary)
}

fn render(opts: &RenderOptions) -> Result<String, EvalError> {
    let t0 = std::time::Instant::now();
    let opts = RenderOptions { cancel: Some(interrupt_flag()), ..opts.clone() };
    let summary = with_render_bar(|progress| render_dataset(&opts, progress), |s| &s.notes)?;
    let out = summary.out.display();
    let previews = if opts.previews { format!("\n  {out}/preview/000000_range.png, _amplitude.png ..") } else { String::new() };
    Ok(format!(
        "wrote {} frames (seed {}) to {out} ({:.1} MB) in {:.2} s:\n  {out}/dataset.json\n  {out}/scene.toml\n  {out}/frames/000000.exr ..{previews}",
        summary.frames,
        summary.seed,
        summary.bytes as f64 / 1e6,
        t0.elapsed().as_secs_f64(),
    ))
}

/// Whether `--camera` names a ring profile (the laser-ring profiler): a
/// built-in ring name or a file whose `format` says so.
fn is_ring_profile(camera: &str) -> bool {
    use tofpipe_sim::ring::profile::{BUILTIN, FORMAT};
    if BUILTIN.iter().any(|(n, _)| *n == camera) {
        return true;
    }
    std::fs::read_to_string(camera)
        .ok()
        .and_then(|t| t.parse::<toml::Table>().ok())
        .is_some_and(|t| t.get("format").and_then(|v| v.as_str()) == Some(FORMAT))
}

fn render_ring(opts: &tofpipe_sim::ring::output::RingRenderOptions) -> Result<String, EvalError> {
    let t0 = std::time::Instant::now();
    let summary = with_render_bar(|progress| tofpipe_sim::ring::output::render_ring_dataset(opts, progress), |s| &s.notes)?;
    let out = summary.out.display();
    Ok(format!(
        "wrote {} ring frames (seed {}) to {out} in {:.2} s:\n  {out}/dataset.json\n  {out}/frames/000000.exr (laser, texture, truth) ..",
        summary.frames,
        summary.seed,
        t0.elapsed().as_secs_f64(),
    ))
}

fn run(cli: Cli) -> Result<String, EvalError> {
    match cli.command {
        Command::Render { scene, out, camera, frames, seed, sets, no_preview } if is_ring_profile(&camera) => {
            render_ring(&tofpipe_sim::ring::output::RingRenderOptions {
                scene,
                out,
                profile: camera,
                sets,
                frames,
                seed,
                previews: !no_preview,
                cancel: Some(interrupt_flag()),
            })
        }
        Command::Render { scene, out, camera, frames, seed, sets, no_preview } => {
            render(&RenderOptions { scene, out, camera, sets, frames, seed, previews: !no_preview, cancel: None })
        }
        Command::Profile(a) => {
            let bar = progress_bar(0, "profile");
            let t0 = std::time::Instant::now();
            let s = tofpipe_eval::ring::profile::run(&a, &|done, total| {
                bar.set_length(total as u64);
                bar.set_position(done as u64);
            });
            bar.finish_and_clear();
            let s = s?;
            let motion = if a.motion == tofpipe_eval::ring::profile::MotionArg::Texture {
                format!("; motion from the texture in {} steps ({} failed: the previous step kept)", s.motion_estimated, s.motion_failed)
            } else {
                String::new()
            };
            Ok(format!(
                "profiled {} frames ({} measured, {} points{motion}) in {:.2} s:\n  {out}/cross_sections.json\n  {out}/deformations.json\n  {out}/pipe.ply",
                s.frames,
                s.measured,
                s.points,
                t0.elapsed().as_secs_f64(),
                out = a.out.display()
            ))
        }
        Command::Demo { out, camera, frames } => match demo::run(&out, &camera, frames, Some(interrupt_flag())) {
            Err(e @ EvalError::Sim(SimError::Interrupted { .. })) => {
                eprintln!("error: {e}");
                std::process::exit(tofpipe_eval::interrupt::EXIT_INTERRUPTED.into());
            }
            r => r,
        },
        Command::Mesh { scene, out, segments } => {
            let s = tofpipe_sim::scene::Scene::load(&scene)?;
            let net = tofpipe_sim::network::Network::build(&s)?;
            let mesh = tofpipe_sim::mesh::tessellate(&net, segments)?;
            mesh.write_ply(&out)?;
            Ok(format!(
                "wrote {} triangles ({} segments, sagitta {:.1} um) to {}",
                mesh.triangles.len(),
                segments,
                mesh.sagitta_m * 1e6,
                out.display()
            ))
        }
        Command::Navigate { data, out, config, debug, map, calibration } => {
            navigate::run(&data, &out, config.as_deref(), debug, map.as_deref(), calibration.as_deref())
        }
        Command::Calibrate {
            stage,
            data,
            out,
            board,
            square_m,
            planes: Some(planes),
            perpendicular,
            fit_k2,
            range_out,
            frame,
            camera,
            data_dir,
        } => {
            if stage != 1 || board.is_some() || square_m.is_some() {
                return Err(tofpipe_eval::error::EvalError::input(
                    "--planes",
                    "is stage 1 without a checkerboard: give --stage 1 and no --board/--square-m",
                ));
            }
            tofpipe_eval::calibrate_planes::run(&tofpipe_eval::calibrate_planes::PlanesArgs {
                data,
                frame,
                data_dir,
                camera,
                planes,
                perpendicular,
                fit_k2,
                out,
                range_out,
            })
        }
        Command::Calibrate { stage, data, out, board, square_m, perpendicular, fit_k2, range_out, camera, data_dir, .. } => {
            if perpendicular.is_some() || fit_k2 || range_out.is_some() || camera.is_some() || data_dir.is_some() {
                return Err(tofpipe_eval::error::EvalError::input(
                    "--perpendicular/--fit-k2/--range-out/--camera/--data-dir",
                    "belong to --planes (stage 1 from flat surfaces)",
                ));
            }
            calibrate::run(stage, &data, &out, board.as_deref(), square_m)
        }
        Command::Map { scene, out } => map_cmd::run(&scene, &out),
        Command::Fit(a) => fit_cmd::run(&a),
        Command::Report(a) => report::run(&a),
        Command::Regress(a) => regress::run(&a),
        Command::Sweep(a) => sweep::run(&a),
        Command::Score { data, run, out } if tofpipe_eval::ring::is_ring_dataset(&data) => {
            let (_, md) = tofpipe_eval::ring::score_dirs(&data, &run, &out)?;
            Ok(format!("{}\nwrote {}/score.json, score.md, plots/", md.trim_end(), out.display()))
        }
        Command::Score { data, run, out } => {
            let (s, ds, rd) = score::score_dirs(&data, &run, &score::ScoreSettings::default())?;
            score::write_score(&out, &s, &ds, &rd)?;
            Ok(format!("{}\nwrote {}/score.json, score.md, plots/", score::markdown::render(&s).trim_end(), out.display()))
        }
        Command::Crosscheck {
            scene,
            frame,
            spp,
            mitsuba_spp,
            spp_unlimited,
            segments,
            unlimited_bounces,
            out,
            perturb,
            python,
            seed,
            image_mean_only,
            timing,
            timing_draws,
            like_for_like,
        } => {
            let (text, agree) = crosscheck::run(&crosscheck::Options {
                scene,
                frame,
                spp,
                mitsuba_spp,
                spp_unlimited,
                segments,
                tof_unlimited_bounces: unlimited_bounces,
                out,
                perturb,
                python,
                seed,
                check_regions: !image_mean_only,
                timing,
                timing_draws,
                like_for_like,
            })?;
            if agree { Ok(text) } else { Err(EvalError::Mismatch(text)) }
        }
        Command::Diagnose { measured, paper, quick, twin, camera, sets, holdout, out } => {
            let Some(measured) = measured else {
                if paper == Some(diagnose::paper::Paper::Grasping) {
                    let opts = diagnose::grasping::GraspingOptions { camera, sets, out: out.clone(), progress: true };
                    let d = diagnose::grasping::run(&opts)?;
                    return Ok(diagnose::grasping::summary(&d, &out));
                }
                let opts = diagnose::paper::PaperOptions {
                    paper: paper.unwrap_or(diagnose::paper::Paper::PipeNavigation),
                    camera,
                    sets,
                    quick,
                    out: out.clone(),
                    progress: true,
                };
                let d = diagnose::paper::run(&opts)?;
                return Ok(diagnose::paper::report::summary(&d, &out));
            };
            let opts = diagnose::Options {
                measured,
                twin,
                camera,
                sets,
                holdout: diagnose::Holdout::parse(&holdout)?,
                out: Some(out.clone()),
                progress: true,
            };
            let d = diagnose::run(&opts)?;
            Ok(diagnose::output::summary(&d, &out))
        }
        Command::Limits => Ok(limits::markdown()),
        Command::Bench { scene, camera, seconds, sets, multipath, spp, draws } => match multipath {
            Some(b) => {
                let path =
                    scene.first().cloned().unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenes/straight.toml"));
                bench::multipath(&path, b, &spp, draws.max(2), 2.0)
            }
            None => bench::run(&scene, &camera, &sets, seconds),
        },
    }
}

/// Prints a command's answer; a reader that stopped reading (`tofpipe
/// limits | head`) is not an error.
fn print_answer(text: &str) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{text}").and_then(|()| out.flush());
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(msg) => {
            print_answer(&msg);
            ExitCode::SUCCESS
        }
        // The regression table is the answer, failing or not.
        Err(EvalError::Regression(table)) => {
            print_answer(&table);
            ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
