//! `tofpipe sweep`: render, navigate and score every point of a grid of
//! profile and scene parameters (`docs/sweeps.md`).
//!
//! One file a concept: [`grid`] (the `--param` options and the point
//! order), [`shard`] (which part of the grid a machine runs),
//! [`manifest`] (`sweep.json`: the grid a folder holds), [`runner`]
//! (running and resuming the points), [`rows`] (a point's result file,
//! `sweep.csv`), [`plots`], [`merge`] (`sweep merge`), [`sbatch`]
//! (`--emit-sbatch`).

pub mod grid;
pub mod manifest;
pub mod merge;
pub mod plots;
pub mod rows;
pub mod runner;
pub mod sbatch;
pub mod shard;

use crate::error::{EvalError, Result};
use crate::navigator::Navigator;
use crate::pipeline::Scenario;
use grid::Grid;
use manifest::{GridSpec, Kind, Manifest};
use runner::{Outcome, RunOptions, Sweep};
use shard::Shard;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// `tofpipe sweep`'s arguments.
#[derive(Debug, Clone, clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepCli {
    #[command(subcommand)]
    pub command: Option<SweepCommand>,
    /// Scene file (TOML).
    #[arg(long, required = true)]
    pub scene: Option<PathBuf>,
    /// Camera profile: a built-in name (ideal, sr3000, sr4000, mlx75027) or a .toml file.
    #[arg(long, default_value = "ideal")]
    pub camera: String,
    /// A swept parameter and its values, e.g. --param sensor.psf.tail.weight=0,0.01,0.05 or --param scene.defaults.albedo=0.2,0.5 (repeatable; the grid is their Cartesian product, the first --param varying slowest).
    #[arg(long = "param", value_name = "KEY=V1,V2,...", required = true)]
    pub params: Vec<String>,
    /// Sweep folder: sweep.json, points/, sweep.csv, plots/ (a rerun with the same grid resumes).
    #[arg(long, required = true)]
    pub out: Option<PathBuf>,
    /// Points run at once (each render uses every core).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=256))]
    pub jobs: u32,
    /// Render only the first N frames of each point.
    #[arg(long)]
    pub frames: Option<usize>,
    /// Seed of every random draw (default: the scene's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Navigate with this command instead of the built-in navigator: 'CMD {data} {run}'.
    #[arg(long, value_name = "'CMD {data} {run}'")]
    pub navigator: Option<String>,
    /// Also localise along the route's landmark map (the built-in navigator).
    #[arg(long)]
    pub map: bool,
    /// Write sweep.csv only, no plots.
    #[arg(long)]
    pub no_plots: bool,
    /// Keep each point's rendered frames (data/frames; removed once the point is scored otherwise).
    #[arg(long)]
    pub keep_data: bool,
    /// Run shard I of N: the points k with k mod N = I (default: from SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT when set).
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Number of shards, the index from JOB_COMPLETION_INDEX (a Kubernetes Indexed Job) or SLURM_ARRAY_TASK_ID; with --emit-sbatch, the array's size (default: one task per point).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub shard_count: Option<u64>,
    /// Write a Slurm array script (sbatch) that runs this sweep in --shard-count shards into OUT/shard-I, and run nothing.
    #[arg(long, value_name = "FILE", conflicts_with = "shard")]
    pub emit_sbatch: Option<PathBuf>,
}

/// `tofpipe sweep`'s subcommands.
#[derive(Debug, Clone, clap::Subcommand)]
pub enum SweepCommand {
    /// Merge the folders of a sharded sweep into one sweep.csv and its plots (checks that they are of one grid and hold every point exactly once).
    Merge(MergeCli),
}

/// `tofpipe sweep merge`'s arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct MergeCli {
    /// The shards' sweep folders.
    #[arg(required = true, value_name = "DIR")]
    pub parts: Vec<PathBuf>,
    /// Folder to write sweep.json, sweep.csv and plots/ into (may hold the parts).
    #[arg(long)]
    pub out: PathBuf,
    /// Write sweep.csv only, no plots.
    #[arg(long)]
    pub no_plots: bool,
}

/// The interrupt flag: the sweep stops starting points, stops its renders
/// between frames and exits with status 130.
fn interrupt_flag() -> Arc<AtomicBool> {
    crate::interrupt::flag("stopping the points in flight; the complete points are kept")
}

/// Runs `tofpipe sweep` (or `sweep merge`); an interrupted sweep exits
/// with status 130.
pub fn run(cli: &SweepCli) -> Result<String> {
    if let Some(SweepCommand::Merge(m)) = &cli.command {
        return merge_cmd(m);
    }
    let env = |name: &str| std::env::var(name).ok();
    if let Some(file) = &cli.emit_sbatch {
        return emit_sbatch(cli, file);
    }
    let shard = Shard::resolve(cli.shard.as_deref(), cli.shard_count.map(|n| n as usize), &env)?;
    if shard.is_none()
        && cli.shard_count.is_none()
        && let Some(i) = env("JOB_COMPLETION_INDEX")
    {
        eprintln!("note: JOB_COMPLETION_INDEX={i} is set but --shard-count is not: running the whole grid");
    }
    let sweep = prepare(cli, shard)?;
    let out = cli.out.clone().unwrap_or_default();
    let opts =
        RunOptions { out: out.clone(), jobs: cli.jobs as usize, keep_data: cli.keep_data, plots: !cli.no_plots, cancel: interrupt_flag() };
    match sweep.run(&opts)? {
        Outcome::Interrupted { done, total } => {
            eprintln!("error: interrupted: {done} of {total} points complete in {}; rerun the same command to resume", out.display());
            std::process::exit(130);
        }
        Outcome::Done(s) => {
            let what = match sweep.manifest.shard {
                Some(sh) => format!("shard {sh}: {} of the grid's {} points", s.points, sweep.grid.len()),
                None => format!("{} points", s.points),
            };
            let rate =
                if s.ran > 0 && s.seconds > 0.0 { format!(", {:.2} points/min", s.ran as f64 * 60.0 / s.seconds) } else { String::new() };
            let plots = match (s.plots, sweep.manifest.shard) {
                (Some(0), _) => "\n  no plots: no parameter has more than one value".to_string(),
                (Some(n), _) => format!("\n  {}/plots/: {n} PNG (each metric against each parameter)", out.display()),
                (None, Some(sh)) if sh.count > 1 => format!("\n  plots: after `tofpipe sweep merge` of the shards (this is shard {sh})"),
                (None, _) => String::new(),
            };
            Ok(format!(
                "sweep {} ({}) of {what}: {} run now in {:.1} s ({} job(s){rate}), {} complete before\n  {}: {} rows, {} metrics{plots}",
                sweep.grid.shape(),
                sweep.grid.params.iter().map(|p| p.key.as_str()).collect::<Vec<_>>().join(" x "),
                s.ran,
                s.seconds,
                cli.jobs,
                s.skipped,
                s.csv.display(),
                s.points,
                s.metrics,
            ))
        }
    }
}

/// Parses and checks everything before anything is written.
fn prepare(cli: &SweepCli, shard: Option<Shard>) -> Result<Sweep> {
    let scene = cli.scene.clone().ok_or_else(|| EvalError::input("sweep", "--scene is required"))?;
    if cli.out.is_none() {
        return Err(EvalError::input("sweep", "--out is required"));
    }
    let grid = Grid::parse(&cli.params)?;
    let navigator = match &cli.navigator {
        Some(t) => Navigator::command(t)?,
        None => Navigator::BuiltIn { config: None },
    };
    if cli.map && matches!(navigator, Navigator::Command(_)) {
        return Err(EvalError::input("--map", "localises with the built-in navigator; --navigator runs another one"));
    }
    let base = Scenario {
        scene: scene.clone(),
        camera: cli.camera.clone(),
        seed: cli.seed,
        frames: cli.frames,
        map: cli.map,
        previews: false,
        ..Scenario::default()
    };
    grid.validate(&base)?;
    let spec = GridSpec::new(&grid, &scene, &cli.camera, cli.seed, cli.frames, cli.map, navigator.describe())?;
    Ok(Sweep { grid, manifest: Manifest::new(Kind::Run, spec, shard), base, navigator })
}

fn merge_cmd(m: &MergeCli) -> Result<String> {
    let s = merge::merge(&m.parts, &m.out, !m.no_plots)?;
    let plots = match s.plots {
        Some(n) => format!("\n  {}/plots/: {n} PNG (each metric against each parameter)", m.out.display()),
        None => String::new(),
    };
    Ok(format!("merged {} parts into {}: {} rows, {} metrics{plots}", s.parts, s.csv.display(), s.points, s.metrics))
}

/// `sweep`'s options for the tasks: all but --out, --shard, --shard-count
/// and --emit-sbatch.
fn task_args(cli: &SweepCli, scene: &Path) -> Vec<String> {
    let mut a = vec!["--scene".to_string(), scene.display().to_string(), "--camera".into(), cli.camera.clone()];
    for p in &cli.params {
        a.push("--param".into());
        a.push(p.clone());
    }
    if let Some(n) = cli.frames {
        a.extend(["--frames".into(), n.to_string()]);
    }
    if let Some(s) = cli.seed {
        a.extend(["--seed".into(), s.to_string()]);
    }
    if let Some(n) = &cli.navigator {
        a.extend(["--navigator".into(), n.clone()]);
    }
    if cli.map {
        a.push("--map".into());
    }
    if cli.keep_data {
        a.push("--keep-data".into());
    }
    if cli.no_plots {
        a.push("--no-plots".into());
    }
    if cli.jobs != 1 {
        a.extend(["--jobs".into(), cli.jobs.to_string()]);
    }
    a
}

fn emit_sbatch(cli: &SweepCli, file: &Path) -> Result<String> {
    let sweep = prepare(cli, None)?;
    let out = cli.out.clone().unwrap_or_default();
    let points = sweep.grid.len();
    let tasks = cli.shard_count.map(|n| n as usize).unwrap_or(points);
    if tasks > points {
        return Err(EvalError::input(format!("--shard-count {tasks}"), format!("is more than the grid's {points} points")));
    }
    let bin = std::env::current_exe().map_err(|e| EvalError::io("the tofpipe binary", e))?;
    let cwd = std::env::current_dir().map_err(|e| EvalError::io(".", e))?;
    let scene = cli.scene.clone().unwrap_or_default();
    let args = task_args(cli, &scene);
    let text = sbatch::Script { bin: &bin, cwd: &cwd, args: &args, out: &out, tasks, points, shape: sweep.grid.shape() }.text();
    std::fs::create_dir_all(&out).map_err(|e| EvalError::io(&out, e))?;
    tofpipe_core::fsutil::write_atomic(file, text.as_bytes())?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(file, std::fs::Permissions::from_mode(0o755)).map_err(|e| EvalError::io(file, e))?;
    }
    let q = |p: &Path| sbatch::quote(&p.display().to_string());
    Ok(format!(
        "wrote {}: a Slurm array of {tasks} tasks over the {points} points ({}), task I into {}/shard-I\n  submit: sbatch --wait {}\n  then:   tofpipe sweep merge {}/shard-* --out {}",
        file.display(),
        sweep.grid.shape(),
        out.display(),
        q(file),
        q(&out),
        q(&out)
    ))
}
