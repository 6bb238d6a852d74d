//! `tofpipe report --dir DIR`: one self-contained `DIR/report.html` of a
//! score folder (`docs/report.md`).
//!
//! The page holds everything inline: the plots of `DIR/plots/` and the
//! preview frames of a few key moments as `data:` URIs, the score's
//! tables (rendered from `score.json`), the scene that made the dataset
//! and its camera profile. It loads no URL, font, script or stylesheet;
//! a small inline script counts the images that loaded into the body's
//! `data-images-loaded` attribute (`"N/M"`) for `scripts/check-report`.
//!
//! `score.json` names the dataset and run as `score` was given them
//! (relative to its current folder). Each is looked for there, then
//! relative to `DIR/..`, then as `DIR/<its last name>` and `DIR/data`
//! (`DIR/run`), then beside `DIR`: a scenario folder holding `data/` and
//! `run/` beside its `score.json` still reports after it was moved.

use crate::error::{EvalError, Result};
use crate::runformat::RunData;
use crate::score::landmarks::frame_matches;
use crate::score::localisation::SETTLED_STD_M;
use crate::score::plots::PLOTS;
use crate::score::stats::Stats;
use crate::score::tracks::TrackScore;
use crate::score::{Score, ScoreSettings};
use base64::Engine;
use std::fmt::Write;
use std::path::{Path, PathBuf};
use tofpipe_core::dataset::{Dataset, SCENE_FILE};

/// `tofpipe report`'s arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct ReportCli {
    /// A score folder (`tofpipe score --out`, a demo or a scenario folder): holds score.json.
    #[arg(long)]
    pub dir: PathBuf,
}

/// The file written into the score folder.
pub const REPORT_FILE: &str = "report.html";

/// Writes `DIR/report.html`; returns a line naming it and what it embeds.
pub fn run(cli: &ReportCli) -> Result<String> {
    let r = render(&cli.dir)?;
    let path = cli.dir.join(REPORT_FILE);
    tofpipe_core::fsutil::write_atomic(&path, r.html.as_bytes())?;
    let mut line = format!(
        "wrote {} ({:.1} kB): {} images embedded ({} plots, {} preview frames)",
        path.display(),
        r.html.len() as f64 / 1e3,
        r.plots + r.previews,
        r.plots,
        r.previews
    );
    for n in &r.notes {
        let _ = write!(line, "\n  note: {n}");
    }
    Ok(line)
}

/// A rendered report.
#[derive(Debug, Clone)]
pub struct Report {
    pub html: String,
    /// Plots embedded.
    pub plots: usize,
    /// Preview images embedded.
    pub previews: usize,
    /// What is missing (no previews, dataset not found, ...), as the page
    /// says it.
    pub notes: Vec<String>,
}

/// The report of the score folder `dir`.
pub fn render(dir: &Path) -> Result<Report> {
    let score_path = dir.join("score.json");
    if !score_path.is_file() {
        return Err(EvalError::input(
            score_path.display().to_string(),
            "no score.json: report a folder that `tofpipe score --out` (or demo, regress, sweep) wrote",
        ));
    }
    let text = std::fs::read_to_string(&score_path).map_err(|e| EvalError::io(&score_path, e))?;
    let score: Score =
        serde_json::from_str(&text).map_err(|e| EvalError::input(score_path.display().to_string(), format!("not a tofpipe score: {e}")))?;
    let mut notes = Vec::new();
    let data = resolve(dir, &score.data, "dataset.json", "data");
    let ds = match &data {
        Some(p) => match Dataset::open(p) {
            Ok(ds) => Some(ds),
            Err(e) => {
                notes.push(format!("the dataset {} does not open: {e}", p.display()));
                None
            }
        },
        None => {
            notes.push(format!("the dataset {} was not found (nor beside {})", score.data.display(), dir.display()));
            None
        }
    };
    let run_dir = resolve(dir, &score.run, "run.json", "run");
    let run = match (&ds, &run_dir) {
        (Some(ds), Some(p)) => match RunData::load(p, ds) {
            Ok(r) => Some(r),
            Err(e) => {
                notes.push(format!("the run {} does not load: {e}", p.display()));
                None
            }
        },
        (_, None) => {
            notes.push(format!("the run {} was not found (nor beside {})", score.run.display(), dir.display()));
            None
        }
        _ => None,
    };
    let mut page = Page { html: String::new(), images: 0 };
    let plots = page.build(dir, &score, data.as_deref(), ds.as_ref(), run_dir.as_deref(), run.as_ref(), &mut notes);
    let previews = page.images - plots;
    Ok(Report { html: page.html, plots, previews, notes })
}

/// The first of the places module docs list that holds `marker`.
fn resolve(dir: &Path, given: &Path, marker: &str, default_name: &str) -> Option<PathBuf> {
    let mut candidates = vec![given.to_path_buf()];
    if given.is_relative() {
        candidates.push(dir.join("..").join(given));
    }
    if let Some(name) = given.file_name() {
        candidates.push(dir.join(name));
    }
    candidates.push(dir.join(default_name));
    if let Some(name) = given.file_name() {
        candidates.push(dir.join("..").join(name));
    }
    candidates.into_iter().find(|c| c.join(marker).is_file())
}

/// `s` with `& < > " '` escaped, for text and attribute values.
pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    o
}

fn opt(v: Option<f64>, scale: f64, digits: usize) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{:.*}", digits, v * scale))
}

fn pct(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{:.1} %", 100.0 * v))
}

fn stats_mm(s: &Option<Stats>) -> String {
    match s {
        Some(s) => format!("{:.1} / {:.1} / {:.1}", 1e3 * s.median, 1e3 * s.p95, 1e3 * s.max),
        None => "- / - / -".into(),
    }
}

fn data_uri(png: &[u8]) -> String {
    format!("data:image/png;base64,{}", base64::engine::general_purpose::STANDARD.encode(png))
}

/// A moment of the dataset worth seeing: its position in `frames`, its
/// `index`, and why (several reasons when they fall on one frame).
#[derive(Debug, Clone, PartialEq)]
pub struct KeyMoment {
    pub position: usize,
    pub index: usize,
    pub time_s: f64,
    pub reasons: Vec<String>,
}

/// Up to five key moments, in frame order: the first frame, the first
/// with a truth landmark in the window, the worst landmark range error of
/// the run (with `run`), the first with a true obstacle within 1 m, the
/// last frame.
pub fn key_moments(ds: &Dataset, run: Option<&RunData>, s: &ScoreSettings) -> Vec<KeyMoment> {
    let frames = &ds.meta.frames;
    let mut found: Vec<(usize, String)> = Vec::new();
    if frames.is_empty() {
        return Vec::new();
    }
    found.push((0, "first frame".into()));
    let in_window = |d: f64| (s.window_m[0]..=s.window_m[1]).contains(&d);
    if let Some((i, l)) =
        frames.iter().enumerate().find_map(|(i, f)| f.truth.landmarks.iter().find(|l| in_window(l.distance_m)).map(|l| (i, l)))
    {
        found.push((i, format!("first landmark in the window: {} at {:.2} m", l.id, l.distance_m)));
    }
    if let Some(run) = run {
        let matches = frame_matches(ds, run, s);
        let mut worst: Option<(usize, f64, String)> = None;
        for (i, ((f, d), m)) in frames.iter().zip(&run.detections).zip(&matches).enumerate() {
            for (k, j) in m.iter().enumerate() {
                let Some(t) = j.and_then(|j| f.truth.landmarks.get(j)) else { continue };
                if !in_window(t.distance_m) {
                    continue;
                }
                let e = d.landmarks[k].distance_m - t.distance_m;
                if worst.as_ref().is_none_or(|w| e.abs() > w.1.abs()) {
                    worst = Some((i, e, t.id.clone()));
                }
            }
        }
        if let Some((i, e, id)) = worst {
            found.push((i, format!("worst landmark range error in the window: {:+.1} mm ({id})", 1e3 * e)));
        }
    }
    if let Some((i, o)) =
        frames.iter().enumerate().find_map(|(i, f)| f.truth.obstacles.iter().find(|o| (0.0..=1.0).contains(&o.distance_m)).map(|o| (i, o)))
    {
        found.push((i, format!("first true obstacle within 1 m: {} at {:.2} m", o.id, o.distance_m)));
    }
    found.push((frames.len() - 1, "last frame".into()));
    let mut out: Vec<KeyMoment> = Vec::new();
    for (i, why) in found {
        match out.iter_mut().find(|m| m.position == i) {
            Some(m) => m.reasons.push(why),
            None => out.push(KeyMoment { position: i, index: frames[i].index, time_s: frames[i].time_s, reasons: vec![why] }),
        }
    }
    out.sort_by_key(|m| m.position);
    out
}

const STYLE: &str = "body{font-family:sans-serif;margin:2em auto;max-width:1200px;padding:0 1em;color:#222;line-height:1.4}\
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}\
table{border-collapse:collapse;margin:.8em 0}th,td{border:1px solid #bbb;padding:.25em .6em;text-align:left}\
th{background:#f0f0f0}td.n{text-align:right;font-variant-numeric:tabular-nums}\
figure{margin:1em 0}figure img{max-width:100%;border:1px solid #ddd}figcaption{font-size:.9em;color:#555}\
.frames{display:flex;gap:1em;flex-wrap:wrap}.frames figure{margin:0}\
.frames img{width:528px;max-width:100%;image-rendering:pixelated}\
pre{background:#f6f6f6;border:1px solid #ddd;padding:.8em;overflow-x:auto;font-size:.85em}\
.note{color:#8a5300}";

const SCRIPT: &str = "window.addEventListener('load',function(){var a=document.images,n=0;\
for(var i=0;i<a.length;i++){if(a[i].complete&&a[i].naturalWidth>0){n++;}}\
document.body.dataset.imagesLoaded=n+'/'+a.length;});";

struct Page {
    html: String,
    images: usize,
}

impl Page {
    fn line(&mut self, s: &str) {
        self.html.push_str(s);
        self.html.push('\n');
    }

    fn note(&mut self, s: &str) {
        let _ = writeln!(self.html, "<p class=\"note\">{}</p>", escape(s));
    }

    fn img(&mut self, png: &[u8], alt: &str) {
        let _ = writeln!(self.html, "<img src=\"{}\" alt=\"{}\">", data_uri(png), escape(alt));
        self.images += 1;
    }

    /// A two-column table of figures.
    fn figures(&mut self, rows: &[(&str, String)]) {
        self.line("<table><tr><th>figure</th><th>value</th></tr>");
        for (k, v) in rows {
            let _ = writeln!(self.html, "<tr><td>{}</td><td>{}</td></tr>", escape(k), escape(v));
        }
        self.line("</table>");
    }

    /// A table with a header row; every cell is text.
    fn table(&mut self, head: &[&str], rows: &[Vec<String>]) {
        self.html.push_str("<table><tr>");
        for h in head {
            let _ = write!(self.html, "<th>{}</th>", escape(h));
        }
        self.line("</tr>");
        for r in rows {
            self.html.push_str("<tr>");
            for c in r {
                let _ = write!(self.html, "<td class=\"n\">{}</td>", escape(c));
            }
            self.line("</tr>");
        }
        self.line("</table>");
    }

    fn speed_table(&mut self, t: &TrackScore) {
        let rows: Vec<Vec<String>> = t
            .rows
            .iter()
            .map(|r| {
                vec![
                    r.section.clone(),
                    r.truth_id.clone().unwrap_or_else(|| "(false track)".into()),
                    r.side.map_or("-", |s| s.name()).into(),
                    r.track_id.to_string(),
                    format!("{} ({}..{})", r.frames, r.first_index, r.last_index),
                    opt(r.true_speed_mps, 1.0, 4),
                    opt(r.estimated_mps, 1.0, 4),
                    r.deviation_pct.map_or_else(|| "-".into(), |d| format!("{d:+.1} %")),
                ]
            })
            .collect();
        if rows.is_empty() {
            self.line("<p>No confirmed tracks.</p>");
        } else {
            self.table(&["section", "truth", "side", "track", "frames", "true speed (m/s)", "estimated (m/s)", "deviation"], &rows);
        }
        let _ = writeln!(
            self.html,
            "<p>{} confirmed tracks, {} false; {} of {} truth items seen in the window tracked.</p>",
            t.confirmed, t.false_tracks, t.truth_tracked, t.truth_in_window
        );
    }

    /// The plots of `section` found in `dir/plots/`; returns how many.
    fn plots(&mut self, dir: &Path, section: &str) -> usize {
        let mut n = 0;
        for p in PLOTS.iter().filter(|p| p.section == section) {
            let path = dir.join("plots").join(p.file);
            let Ok(png) = std::fs::read(&path) else { continue };
            self.line("<figure>");
            self.img(&png, p.file);
            let _ = writeln!(self.html, "<figcaption><b>{}</b>: {}</figcaption>", escape(p.file), escape(p.caption));
            self.line("</figure>");
            n += 1;
        }
        n
    }

    #[allow(clippy::too_many_arguments)]
    fn build(
        &mut self,
        dir: &Path,
        s: &Score,
        data: Option<&Path>,
        ds: Option<&Dataset>,
        run_dir: Option<&Path>,
        run: Option<&RunData>,
        notes: &mut Vec<String>,
    ) -> usize {
        let title = format!("tofpipe report: {}, camera {}", s.scene, s.camera);
        self.line("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">");
        let _ = writeln!(
            self.html,
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>{}</title>",
            escape(&title)
        );
        let _ = writeln!(self.html, "<style>{STYLE}</style>\n<script>{SCRIPT}</script>\n</head>\n<body>");
        let _ = writeln!(self.html, "<h1>{}</h1>", escape(&title));
        let shown = |p: Option<&Path>, given: &Path| match p {
            Some(p) if p == given => p.display().to_string(),
            Some(p) => format!("{} (score.json names {})", p.display(), given.display()),
            None => format!("{} (not found)", given.display()),
        };
        let w = s.settings.window_m;
        self.figures(&[
            ("scene", s.scene.clone()),
            ("camera profile", s.camera.clone()),
            ("navigator", s.navigator.clone()),
            ("frames", s.frames.to_string()),
            ("dataset", shown(data, &s.data)),
            ("run", shown(run_dir, &s.run)),
            ("window", format!("{:.2}-{:.2} m", w[0], w[1])),
            ("landmark gate", format!("{:.2} m, {:.0} degrees", s.settings.gate_m, s.settings.gate_deg)),
            ("obstacle gate", format!("{:.2} m", s.settings.obstacle_gate_m)),
        ]);
        let first_note = self.html.len();
        let mut plots = 0;

        let l = &s.landmarks;
        let _ = writeln!(self.html, "<h2 id=\"landmarks\">Landmarks ({:.1}-{:.1} m)</h2>", w[0], w[1]);
        self.figures(&[
            ("detection rate", format!("{} ({} of {} landmark-frames)", pct(l.detection_rate), l.detected, l.window_frames)),
            ("range error median / p95 / max (mm)", stats_mm(&l.range_error_m)),
            ("false detections", format!("{} ({:.3} per frame)", l.false_detections, l.false_per_frame)),
            ("side correct", pct(l.side_correct)),
        ]);
        let rows: Vec<Vec<String>> = l
            .per_landmark
            .iter()
            .map(|r| {
                vec![
                    r.id.clone(),
                    r.kind.clone(),
                    r.side.name().into(),
                    r.window_frames.to_string(),
                    r.detected.to_string(),
                    pct(r.detection_rate),
                    r.range_error_m.map_or_else(|| "-".into(), |e| format!("{:.1}", 1e3 * e.median)),
                    opt(r.bias_m, 1e3, 1),
                ]
            })
            .collect();
        if rows.is_empty() {
            self.line("<p>The dataset has no truth landmarks.</p>");
        } else {
            self.table(&["landmark", "kind", "side", "frames in window", "detected", "rate", "median error (mm)", "bias (mm)"], &rows);
        }
        plots += self.plots(dir, "landmarks");
        self.line("<h2 id=\"tracks\">Landmark tracks (the pipe-navigation paper's Table 1)</h2>");
        self.speed_table(&s.tracks);

        self.line("<h2 id=\"obstacles\">Obstacles</h2>");
        match &s.obstacles {
            Some(o) => {
                self.figures(&[
                    ("detection rate", format!("{} ({} of {} obstacle-frames)", pct(o.detection_rate), o.detected, o.window_frames)),
                    ("distance error median / p95 / max (mm)", stats_mm(&o.distance_error_m)),
                    ("the wall straight ahead (T, bend, closed end)", format!("{} detections", o.structure_detections)),
                    ("false detections", format!("{} ({:.3} per frame)", o.false_detections, o.false_per_frame)),
                ]);
                plots += self.plots(dir, "obstacles");
                self.line("<h3>Obstacle tracks (the pipe-navigation paper's Table 2)</h3>");
                self.speed_table(&o.tracks);
            }
            None => self.line("<p>The run has no obstacles.json: no obstacle figures.</p>"),
        }

        self.line("<h2 id=\"paths\">Paths</h2>");
        match &s.paths {
            Some(p) => {
                let collisions = if p.collisions.is_empty() {
                    "none".to_string()
                } else {
                    p.collisions.iter().map(|i| i.to_string()).collect::<Vec<_>>().join(", ")
                };
                self.figures(&[
                    ("ok / blocked / no_view", format!("{} / {} / {} of {}", p.ok, p.blocked, p.no_view, p.frames)),
                    ("ok rate", pct(Some(p.ok_rate))),
                    ("availability (ok or blocked)", pct(Some(p.availability))),
                    (
                        "collision-free (true geometry)",
                        format!("{} ({} of {} checked)", pct(p.collision_free_rate), p.collision_free, p.checked),
                    ),
                    ("frames whose path collides", collisions),
                    (
                        "length over straight line, median / max",
                        p.length_ratio.map_or_else(|| "-".into(), |r| format!("{:.4} / {:.4}", r.median, r.max)),
                    ),
                ]);
                if !p.availability_by_distance.is_empty() {
                    let rows: Vec<Vec<String>> = p
                        .availability_by_distance
                        .iter()
                        .map(|b| {
                            vec![
                                format!("{:.2}-{:.2}", b.from_m, b.to_m),
                                b.frames.to_string(),
                                b.ok.to_string(),
                                b.blocked.to_string(),
                                b.no_view.to_string(),
                            ]
                        })
                        .collect();
                    self.table(&["nearest obstacle (m)", "frames", "ok", "blocked", "no_view"], &rows);
                }
                plots += self.plots(dir, "paths");
            }
            None => self.line("<p>The run has no paths.json: no path figures.</p>"),
        }

        self.line("<h2 id=\"localisation\">Localisation</h2>");
        match &s.localisation {
            Some(l) => {
                self.figures(&[
                    ("frames", l.frames.to_string()),
                    (
                        "RMS / max / final error, all frames (mm)",
                        format!("{:.1} / {:.1} / {:.1}", 1e3 * l.rms_m, 1e3 * l.max_m, 1e3 * l.final_m),
                    ),
                    (
                        &format!("RMS / max error once settled (spread below {:.0} mm)", 1e3 * SETTLED_STD_M),
                        match l.settled_from_index {
                            Some(i) => format!("{} / {} from frame {i}", opt(l.settled_rms_m, 1e3, 1), opt(l.settled_max_m, 1e3, 1)),
                            None => "never settled".into(),
                        },
                    ),
                ]);
                plots += self.plots(dir, "localisation");
            }
            None => self.line("<p>No localisation figures: the run has no localisation.json, or the dataset no route truth.</p>"),
        }
        if plots == 0 {
            let n = format!("no plots in {}", dir.join("plots").display());
            self.note(&format!("{n} (tofpipe score writes them)."));
            notes.push(n);
        }

        self.line("<h2 id=\"frames\">Key frames</h2>");
        match ds {
            Some(ds) => self.key_frames(ds, run, &s.settings, notes),
            None => self.note("The dataset was not found: no key frames."),
        }

        self.line("<h2 id=\"scene\">Scene</h2>");
        match ds.map(|d| d.dir.join(SCENE_FILE)) {
            Some(p) if p.is_file() => match std::fs::read_to_string(&p) {
                Ok(t) => {
                    let _ = writeln!(self.html, "<p>{}</p>\n<pre>{}</pre>", escape(&p.display().to_string()), escape(&t));
                }
                Err(e) => self.note(&format!("{} does not read: {e}", p.display())),
            },
            Some(p) => self.note(&format!("The dataset has no {} (a recording, or a dataset written before it was kept).", p.display())),
            None => self.note("The dataset was not found: no scene."),
        }

        self.line("<h2 id=\"camera\">Camera profile</h2>");
        match ds {
            Some(ds) => {
                let c = &ds.meta.camera;
                self.figures(&[
                    ("profile", c.profile.clone()),
                    ("size (pixels)", format!("{} x {}", c.width, c.height)),
                    ("fx, fy, cx, cy (pixels)", format!("{:.3}, {:.3}, {:.3}, {:.3}", c.fx, c.fy, c.cx, c.cy)),
                    ("modulation", format!("{:.3} MHz", c.modulation_hz / 1e6)),
                    ("ambiguity range", format!("{:.3} m", c.ambiguity_range_m)),
                ]);
                match &c.effective_profile {
                    Some(p) => {
                        let text = serde_json::to_string_pretty(p).unwrap_or_default();
                        let _ = writeln!(
                            self.html,
                            "<p>Effective profile (dataset.json, camera.effective_profile):</p>\n<pre>{}</pre>",
                            escape(&text)
                        );
                    }
                    None => self.note("The dataset does not record its effective camera profile."),
                }
            }
            None => self.note("The dataset was not found: no camera profile."),
        }

        if !notes.is_empty() {
            let mut block = String::from("<div class=\"notes\">\n");
            for n in notes.iter() {
                let _ = writeln!(block, "<p class=\"note\">Note: {}</p>", escape(n));
            }
            block.push_str("</div>\n");
            self.html.insert_str(first_note, &block);
        }
        self.line("</body>\n</html>");
        plots
    }

    fn key_frames(&mut self, ds: &Dataset, run: Option<&RunData>, s: &ScoreSettings, notes: &mut Vec<String>) {
        let moments = key_moments(ds, run, s);
        if moments.is_empty() {
            self.note("The dataset has no frames.");
            return;
        }
        let preview = ds.dir.join("preview");
        let any = moments.iter().any(|m| ["range", "amplitude"].iter().any(|k| preview.join(format!("{:06}_{k}.png", m.index)).is_file()));
        if !any {
            let n = format!("the dataset has no preview images ({}): key frames listed without pictures", preview.display());
            self.note(&format!("The dataset has no preview images in {}: the key frames are listed without pictures.", preview.display()));
            notes.push(n);
        } else {
            self.line("<p>Left: range (turbo colour map), right: amplitude (log grey), each enlarged from the dataset's preview.</p>");
        }
        for m in &moments {
            let f = &ds.meta.frames[m.position];
            let _ = writeln!(self.html, "<h3>Frame {} (t = {:.2} s): {}</h3>", m.index, m.time_s, escape(&m.reasons.join("; ")));
            let lm: Vec<String> = f.truth.landmarks.iter().map(|l| format!("{} {:.2} m", l.id, l.distance_m)).collect();
            let ob: Vec<String> = f.truth.obstacles.iter().map(|o| format!("{} {:.2} m", o.id, o.distance_m)).collect();
            let mut truth =
                format!("Truth: pipe run {}; landmarks: {}", f.truth.run, if lm.is_empty() { "none".into() } else { lm.join(", ") });
            let _ = write!(truth, "; obstacles: {}", if ob.is_empty() { "none".into() } else { ob.join(", ") });
            if let Some(a) = f.truth.route_arc_m {
                let _ = write!(truth, "; route arc {a:.2} m");
            }
            if let Some(d) = run.and_then(|r| r.detections.get(m.position)) {
                let det: Vec<String> =
                    d.landmarks.iter().map(|l| format!("{:.3} m at {:.0} degrees", l.distance_m, l.theta_rad.to_degrees())).collect();
                let _ = write!(truth, ". Detected landmarks: {}", if det.is_empty() { "none".into() } else { det.join(", ") });
            }
            let _ = writeln!(self.html, "<p>{}.</p>", escape(&truth));
            if !any {
                continue;
            }
            self.line("<div class=\"frames\">");
            for k in ["range", "amplitude"] {
                let p = preview.join(format!("{:06}_{k}.png", m.index));
                match std::fs::read(&p) {
                    Ok(png) => {
                        self.line("<figure>");
                        self.img(&png, &format!("frame {} {k}", m.index));
                        let _ = writeln!(self.html, "<figcaption>{k}</figcaption>\n</figure>");
                    }
                    Err(_) => {
                        let _ = writeln!(self.html, "<p class=\"note\">No {k} preview of frame {}.</p>", m.index);
                    }
                }
            }
            self.line("</div>");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::score::plots::sample;

    /// A scenario-like folder `root/demo` with `data/` (dataset.json,
    /// scene.toml, previews when `previews`) and the score, whose
    /// score.json names its dataset by a path that no longer exists.
    fn folder(root: &Path, previews: bool) -> (PathBuf, Score) {
        let dir = root.join("demo");
        let (ds, run) = sample(&dir.join("data"));
        std::fs::create_dir_all(&ds.dir).unwrap();
        tofpipe_core::fsutil::write_json_atomic(&ds.dir.join("dataset.json"), &ds.meta).unwrap();
        if previews {
            std::fs::create_dir_all(ds.dir.join("preview")).unwrap();
            let img = image::RgbImage::from_fn(8, 6, |x, y| image::Rgb([(x * 30) as u8, (y * 40) as u8, 90]));
            for f in &ds.meta.frames {
                for k in ["range", "amplitude"] {
                    img.save(ds.dir.join(format!("preview/{:06}_{k}.png", f.index))).unwrap();
                }
            }
        }
        let mut score = crate::score::score(&ds, &run, &ScoreSettings::default()).unwrap();
        crate::score::write_score(&dir, &score, &ds, &run).unwrap();
        // Not a scene the scorer could read: written after scoring.
        std::fs::write(ds.dir.join(SCENE_FILE), "# a <pipe> & \"its\" 'scene'\nname = \"a<b>&c\"\n").unwrap();
        score.data = PathBuf::from("out/moved/demo/data");
        tofpipe_core::fsutil::write_json_atomic(&dir.join("score.json"), &score).unwrap();
        (dir, score)
    }

    #[test]
    fn report_is_self_contained_with_plots_tables_and_escaped_scene() {
        let tmp = tempfile::tempdir().unwrap();
        let (dir, score) = folder(tmp.path(), true);
        let line = run(&ReportCli { dir: dir.clone() }).unwrap();
        let html = std::fs::read_to_string(dir.join(REPORT_FILE)).unwrap();
        assert!(line.contains("report.html") && line.contains("images embedded"), "{line}");
        for p in &PLOTS {
            let png = std::fs::read(dir.join("plots").join(p.file)).unwrap();
            assert!(html.contains(&format!("<img src=\"{}\"", data_uri(&png))), "{} not embedded", p.file);
        }
        for bad in ["http", "src=\"/", "<link", "url("] {
            assert!(!html.contains(bad), "the report holds {bad:?}");
        }
        // Every image is a data URI, and the summary counts them.
        let imgs = html.matches("<img ").count();
        assert_eq!(imgs, html.matches("<img src=\"data:image/png;base64,").count());
        let r = render(&dir).unwrap();
        assert_eq!(r.plots, PLOTS.len());
        assert!((3..=5).contains(&(r.previews / 2)), "{} previews", r.previews);
        assert_eq!(r.plots + r.previews, imgs);
        assert!(line.contains(&format!("{imgs} images embedded")), "{line}");
        // Table figures.
        let rate = pct(score.landmarks.detection_rate);
        assert!(
            html.contains(&format!("<td>{rate} ({} of {} landmark-frames)</td>", score.landmarks.detected, score.landmarks.window_frames))
        );
        assert!(html.contains("t:left") && html.contains("Table 1") && html.contains("Table 2"));
        let o = score.obstacles.as_ref().unwrap();
        assert!(html.contains(&format!("{} ({} of {} obstacle-frames)", pct(o.detection_rate), o.detected, o.window_frames)));
        // The scene, escaped; the dataset found beside score.json.
        assert!(html.contains("name = &quot;a&lt;b&gt;&amp;c&quot;"));
        assert!(html.contains("# a &lt;pipe&gt; &amp; &quot;its&quot; &#39;scene&#39;"));
        assert!(!html.contains("a<b>&c") && !html.contains("<pipe>"));
        assert!(html.contains("score.json names out/moved/demo/data"));
        assert!(html.contains("data-images-loaded") || html.contains("dataset.imagesLoaded"));
        // Same folder, same page.
        assert_eq!(render(&dir).unwrap().html, r.html);
    }

    #[test]
    fn report_without_previews_or_run_says_so() {
        let tmp = tempfile::tempdir().unwrap();
        let (dir, _) = folder(tmp.path(), false);
        let r = render(&dir).unwrap();
        assert_eq!(r.previews, 0);
        assert!(r.html.contains("no preview images"));
        // The sample's run folder was never written.
        assert!(r.notes.iter().any(|n| n.contains("the run") && n.contains("not found")), "{:?}", r.notes);
        assert!(r.html.contains("Key frames") && r.html.contains("first frame"));
        assert!(render(&tmp.path().join("nothing")).is_err());
    }

    #[test]
    fn key_moments_of_the_sample() {
        let tmp = tempfile::tempdir().unwrap();
        let (ds, run) = sample(tmp.path());
        let s = ScoreSettings::default();
        let m = key_moments(&ds, Some(&run), &s);
        assert!((3..=5).contains(&m.len()), "{m:?}");
        assert_eq!(m.first().unwrap().position, 0);
        assert_eq!(m.last().unwrap().position, ds.len() - 1);
        assert!(m.windows(2).all(|w| w[0].position < w[1].position));
        let reasons: Vec<&str> = m.iter().flat_map(|k| k.reasons.iter().map(String::as_str)).collect();
        assert!(reasons.iter().any(|r| r.starts_with("worst landmark range error")), "{reasons:?}");
        assert!(reasons.iter().any(|r| r.starts_with("first true obstacle within 1 m")), "{reasons:?}");
        // The first landmark in the window: 2.2 - 0.3 t <= 1.5 from t = 2.4 s (frame 24).
        let first = m.iter().find(|k| k.reasons.iter().any(|r| r.starts_with("first landmark in the window"))).unwrap();
        assert_eq!(first.index, 24);
        // Without a run there is no worst error.
        assert!(key_moments(&ds, None, &s).iter().all(|k| k.reasons.iter().all(|r| !r.starts_with("worst"))));
        assert_eq!(escape("<a href='x'>&\"</a>"), "&lt;a href=&#39;x&#39;&gt;&amp;&quot;&lt;/a&gt;");
    }
}
