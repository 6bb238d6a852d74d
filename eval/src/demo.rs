//! `tofpipe demo`, the whole pipeline on the pipe-navigation paper's test
//! network (its Figure 6, `scenes/network.toml`): render the route with a
//! camera profile (default `sr3000`), derive the route's landmark map,
//! navigate with it, score the run against the truth and write the report.
//! Everything goes into one scenario folder (`crate::pipeline`), default
//! `out/demo/`: `data/`, `run/`, `score.json`, `score.md`, `plots/`,
//! `report.html`.

use crate::error::Result;
use crate::navigator::Navigator;
use crate::pipeline::Scenario;
use crate::score::{Score, ScoreSettings};
use indicatif::{ProgressBar, ProgressStyle};
use std::fmt::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// The network scene: beside the executable's source tree, else relative
/// to the current folder.
pub fn network_scene() -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenes/network.toml");
    match std::fs::canonicalize(&p) {
        Ok(p) => p,
        Err(_) => PathBuf::from("scenes/network.toml"),
    }
}

fn pct(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{:.1} %", 100.0 * v))
}

fn mm(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{:.1} mm", 1e3 * v))
}

/// The summary table the demo prints.
pub fn summary(s: &Score) -> String {
    let mut o = String::new();
    let l = &s.landmarks;
    let rows: Vec<(&str, String)> = vec![
        ("frames", format!("{} ({} camera)", s.frames, s.camera)),
        ("landmark detection (0.7-1.5 m)", format!("{} of {} landmark-frames", pct(l.detection_rate), l.window_frames)),
        (
            "landmark range error, median / p95",
            format!("{} / {}", mm(l.range_error_m.map(|r| r.median)), mm(l.range_error_m.map(|r| r.p95))),
        ),
        ("false landmark detections", format!("{} ({:.3} per frame)", l.false_detections, l.false_per_frame)),
        (
            "landmark tracks",
            format!(
                "{} confirmed, {} false; largest speed error {}",
                s.tracks.confirmed,
                s.tracks.false_tracks,
                s.tracks.max_abs_deviation_pct.map_or_else(|| "-".into(), |d| format!("{d:.1} %"))
            ),
        ),
        (
            "paths ok / blocked / no_view",
            s.paths.as_ref().map_or_else(
                || "-".into(),
                |p| format!("{} / {} / {}; collision-free {}", p.ok, p.blocked, p.no_view, pct(p.collision_free_rate)),
            ),
        ),
        (
            "localisation error, RMS / max",
            s.localisation.as_ref().map_or_else(
                || "-".into(),
                |l| format!("{} / {} (settled: {} / {})", mm(Some(l.rms_m)), mm(Some(l.max_m)), mm(l.settled_rms_m), mm(l.settled_max_m)),
            ),
        ),
    ];
    let w = rows.iter().map(|r| r.0.len()).max().unwrap_or(0);
    for (k, v) in rows {
        let _ = writeln!(o, "  {k:<w$}  {v}");
    }
    o
}

/// Runs the demo into `out`.
pub fn run(out: &Path, camera: &str, frames: Option<usize>, cancel: Option<Arc<AtomicBool>>) -> Result<String> {
    let t0 = std::time::Instant::now();
    let scenario =
        Scenario { scene: network_scene(), camera: camera.to_string(), frames, map: true, previews: true, ..Scenario::default() };
    scenario.validate()?;
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len}, eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let score =
        scenario.run_with_progress(&Navigator::BuiltIn { config: None }, out, &ScoreSettings::default(), cancel, &|stage, done, total| {
            bar.set_message(format!("demo: {stage}"));
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        });
    bar.finish_and_clear();
    let score = score?;
    let report = crate::report::run(&crate::report::ReportCli { dir: out.to_path_buf() })?;
    let mut o = String::new();
    let _ = writeln!(o, "tofpipe demo: {} along its route, camera {camera}, {:.0} s", scenario.scene.display(), t0.elapsed().as_secs_f64());
    o.push_str(&summary(&score));
    let _ = writeln!(o, "wrote {}/: data/ (dataset), run/ (navigation), score.json, score.md, plots/", out.display());
    let _ = write!(o, "{report}\nreport: {}", out.join("report.html").display());
    Ok(o)
}
