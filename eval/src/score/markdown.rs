//! `score.md`: the score's tables for people.

use super::Score;
use super::stats::Stats;
use super::tracks::TrackScore;
use std::fmt::Write;

fn opt(v: Option<f64>, scale: f64, digits: usize) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{:.*}", digits, v * scale))
}

fn pct(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{:.1} %", 100.0 * v))
}

fn stats_mm(s: &Option<Stats>) -> [String; 3] {
    match s {
        Some(s) => [format!("{:.1}", 1e3 * s.median), format!("{:.1}", 1e3 * s.p95), format!("{:.1}", 1e3 * s.max)],
        None => ["-".into(), "-".into(), "-".into()],
    }
}

fn speed_table(out: &mut String, t: &TrackScore) {
    let _ = writeln!(out, "| section | truth | side | track | frames | true speed (m/s) | estimated (m/s) | deviation |");
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|");
    for r in &t.rows {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} ({}..{}) | {} | {} | {} |",
            r.section,
            r.truth_id.as_deref().unwrap_or("(false track)"),
            r.side.map_or("-", |s| s.name()),
            r.track_id,
            r.frames,
            r.first_index,
            r.last_index,
            opt(r.true_speed_mps, 1.0, 4),
            opt(r.estimated_mps, 1.0, 4),
            r.deviation_pct.map_or_else(|| "-".into(), |d| format!("{d:+.1} %"))
        );
    }
    let _ = writeln!(
        out,
        "\n{} confirmed tracks, {} false; {} of {} truth items seen in the window tracked.\n",
        t.confirmed, t.false_tracks, t.truth_tracked, t.truth_in_window
    );
}

/// The Markdown of `score.md`.
pub fn render(s: &Score) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "# Score: {} ({} frames, camera {})\n", s.scene, s.frames, s.camera);
    let _ = writeln!(o, "Navigator: {}. Dataset `{}`, run `{}`.\n", s.navigator, s.data.display(), s.run.display());
    let l = &s.landmarks;
    let w = s.settings.window_m;
    let _ = writeln!(o, "## Landmarks ({:.1}-{:.1} m)\n", w[0], w[1]);
    let [m, p, x] = stats_mm(&l.range_error_m);
    let _ = writeln!(o, "| figure | value |\n|---|---|");
    let _ = writeln!(o, "| detection rate | {} ({} of {} landmark-frames) |", pct(l.detection_rate), l.detected, l.window_frames);
    let _ = writeln!(o, "| range error median / p95 / max (mm) | {m} / {p} / {x} |");
    let _ = writeln!(o, "| false detections | {} ({:.3} per frame) |", l.false_detections, l.false_per_frame);
    let _ = writeln!(o, "| side correct | {} |\n", pct(l.side_correct));
    let _ = writeln!(o, "| landmark | kind | side | frames in window | detected | rate | median error (mm) | bias (mm) |");
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|");
    for r in &l.per_landmark {
        let _ = writeln!(
            o,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            r.id,
            r.kind,
            r.side.name(),
            r.window_frames,
            r.detected,
            pct(r.detection_rate),
            stats_mm(&r.range_error_m)[0],
            opt(r.bias_m, 1e3, 1)
        );
    }
    let _ = writeln!(o, "\n## Landmark tracks (the pipe-navigation paper's Table 1)\n");
    speed_table(&mut o, &s.tracks);
    if let Some(ob) = &s.obstacles {
        let [m, p, x] = stats_mm(&ob.distance_error_m);
        let _ = writeln!(o, "## Obstacles\n\n| figure | value |\n|---|---|");
        let _ = writeln!(o, "| detection rate | {} ({} of {} obstacle-frames) |", pct(ob.detection_rate), ob.detected, ob.window_frames);
        let _ = writeln!(o, "| distance error median / p95 / max (mm) | {m} / {p} / {x} |");
        let _ = writeln!(o, "| the wall straight ahead (T, bend, closed end) | {} detections |", ob.structure_detections);
        let _ = writeln!(o, "| false detections | {} ({:.3} per frame) |\n", ob.false_detections, ob.false_per_frame);
        let _ = writeln!(o, "### Obstacle tracks (Table 2)\n");
        speed_table(&mut o, &ob.tracks);
    }
    if let Some(p) = &s.paths {
        let _ = writeln!(o, "## Paths\n\n| figure | value |\n|---|---|");
        let _ = writeln!(o, "| ok / blocked / no_view | {} / {} / {} of {} |", p.ok, p.blocked, p.no_view, p.frames);
        let _ = writeln!(
            o,
            "| collision-free (true geometry) | {} ({} of {} checked) |",
            pct(p.collision_free_rate),
            p.collision_free,
            p.checked
        );
        let lr = p.length_ratio.map_or_else(|| "-".into(), |r| format!("{:.4} / {:.4}", r.median, r.max));
        let _ = writeln!(o, "| length over straight line, median / max | {lr} |\n");
        if !p.availability_by_distance.is_empty() {
            let _ = writeln!(o, "| nearest obstacle (m) | frames | ok | blocked | no_view |\n|---|---|---|---|---|");
            for b in &p.availability_by_distance {
                let _ = writeln!(o, "| {:.2}-{:.2} | {} | {} | {} | {} |", b.from_m, b.to_m, b.frames, b.ok, b.blocked, b.no_view);
            }
            let _ = writeln!(o);
        }
    }
    if let Some(l) = &s.localisation {
        let _ = writeln!(o, "## Localisation\n\n| figure | value |\n|---|---|");
        let _ = writeln!(o, "| frames | {} |", l.frames);
        let _ = writeln!(
            o,
            "| RMS / max / final error, all frames (mm) | {:.1} / {:.1} / {:.1} |",
            1e3 * l.rms_m,
            1e3 * l.max_m,
            1e3 * l.final_m
        );
        let _ = writeln!(
            o,
            "| RMS / max error once settled (spread below {:.0} mm), from frame {} (mm) | {} / {} |\n",
            1e3 * super::localisation::SETTLED_STD_M,
            l.settled_from_index.map_or_else(|| "-".into(), |i| i.to_string()),
            opt(l.settled_rms_m, 1e3, 1),
            opt(l.settled_max_m, 1e3, 1)
        );
    }
    o
}
