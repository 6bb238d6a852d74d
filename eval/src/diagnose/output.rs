//! What diagnose writes into `DIR`:
//!
//! ```text
//! DIR/diagnosis.json           the named causes, ranked, and what is left
//! DIR/report.md                the same for a person, with the maps below
//! DIR/profile.toml             the starting profile with the fitted causes set
//! DIR/maps/range_before.png    mean range residual over the training frames, baseline
//! DIR/maps/range_after.png     ... after the named causes
//! DIR/maps/amplitude_before.png, amplitude_after.png   the same for ln(A_meas / A_sim)
//! DIR/fpn_range_offset.exr     the per-pixel offsets, when fpn is named
//! ```
//!
//! Every file is written atomically; the same input gives the same bytes.
//! `DIR` may be new, empty, or an earlier diagnosis's folder.

use super::data::Data;
use super::{Diagnosis, FORMAT};
use crate::error::{EvalError, Result};
use std::fmt::Write as _;
use std::path::Path;
use tofpipe_core::fsutil::{write_atomic, write_atomic_with, write_json_atomic};
use tofpipe_sim::profile::CameraProfile;

/// Mean residual maps over the training frames, before and after.
#[derive(Debug, Clone, Default)]
pub struct Maps {
    pub width: usize,
    pub height: usize,
    pub range_before: Vec<f64>,
    pub range_after: Vec<f64>,
    pub amp_before: Vec<f64>,
    pub amp_after: Vec<f64>,
}

fn mean_map(d: &Data, w: &[Vec<f64>], r: &[Vec<f64>]) -> Vec<f64> {
    (0..d.pixels())
        .map(|p| {
            let (mut s, mut sw) = (0.0, 0.0);
            for &f in &d.train {
                s += w[f][p] * r[f][p];
                sw += w[f][p];
            }
            if sw > 0.0 { s / sw } else { f64::NAN }
        })
        .collect()
}

impl Maps {
    pub fn new(d: &Data, r0: &[Vec<f64>], a0: &[Vec<f64>], r1: &[Vec<f64>], a1: &[Vec<f64>]) -> Maps {
        Maps {
            width: d.width,
            height: d.height,
            range_before: mean_map(d, &d.w_range, r0),
            range_after: mean_map(d, &d.w_range, r1),
            amp_before: mean_map(d, &d.w_amp, a0),
            amp_after: mean_map(d, &d.w_amp, a1),
        }
    }
}

/// `dir` may take a diagnosis: it does not exist, is empty, or holds an
/// earlier `diagnosis.json`.
pub fn check_out_dir(dir: &Path) -> Result<()> {
    check_out_dir_marked(dir, "diagnosis.json", Some(FORMAT))
}

/// `dir` may take a result: it does not exist, is empty, or holds the
/// file `marker` of an earlier one (a JSON file whose `format` is
/// `format`, or any file by that name when `format` is `None`).
pub fn check_out_dir_marked(dir: &Path, marker: &str, format: Option<&str>) -> Result<()> {
    let meta = match std::fs::symlink_metadata(dir) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(EvalError::io(dir, e)),
    };
    let refuse = |why: &str| EvalError::input(format!("--out {}", dir.display()), format!("{why}; nothing was written"));
    if !meta.is_dir() {
        return Err(refuse("exists and is not a folder"));
    }
    let mut entries = std::fs::read_dir(dir).map_err(|e| EvalError::io(dir, e))?;
    if entries.next().is_none() {
        return Ok(());
    }
    let bytes = std::fs::read(dir.join(marker)).ok();
    let ours = match format {
        None => bytes.is_some(),
        Some(format) => bytes
            .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
            .is_some_and(|v| v.get("format").and_then(|f| f.as_str()) == Some(format)),
    };
    if ours { Ok(()) } else { Err(refuse(&format!("is not empty and holds no earlier {marker}"))) }
}

/// Diverging colour map: blue (-1) .. white (0) .. red (+1).
fn diverging(x: f64) -> [u8; 3] {
    let x = x.clamp(-1.0, 1.0);
    let c = |v: f64| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    if x >= 0.0 { [255, c(1.0 - x), c(1.0 - x)] } else { [c(1.0 + x), c(1.0 + x), 255] }
}

/// Writes a map scaled to `[-scale, scale]` (NaN grey), 2x enlarged.
fn write_map(path: &Path, w: usize, h: usize, map: &[f64], scale: f64) -> Result<()> {
    const Z: usize = 2;
    let mut pix = Vec::with_capacity(w * h * Z * Z * 3);
    for y in 0..h * Z {
        for x in 0..w * Z {
            let v = map[(y / Z) * w + x / Z];
            pix.extend_from_slice(&if v.is_finite() { diverging(v / scale) } else { [128, 128, 128] });
        }
    }
    let img = image::RgbImage::from_raw((w * Z) as u32, (h * Z) as u32, pix)
        .ok_or_else(|| EvalError::Plot { path: path.to_path_buf(), message: "image buffer size".into() })?;
    write_atomic_with(path, |tmp| {
        img.save_with_format(tmp, image::ImageFormat::Png)
            .map_err(|e| tofpipe_core::CoreError::Invalid { path: path.to_path_buf(), message: e.to_string() })
    })?;
    Ok(())
}

/// The colour scale of a pair of maps: the 98th percentile of |before|.
fn scale_of(before: &[f64]) -> f64 {
    let mut v: Vec<f64> = before.iter().filter(|x| x.is_finite()).map(|x| x.abs()).collect();
    if v.is_empty() {
        return 1.0;
    }
    v.sort_by(f64::total_cmp);
    let s = v[((v.len() - 1) as f64 * 0.98) as usize];
    if s > 0.0 { s } else { 1.0 }
}

/// The starting profile with every named cause's assignments applied, as
/// TOML text loadable by `tofpipe render --camera`.
pub fn profile_text(d: &Diagnosis, start: &CameraProfile) -> Result<String> {
    let mut table = toml::Table::try_from(start).map_err(|e| EvalError::input("profile.toml", e.to_string()))?;
    for c in &d.causes {
        for s in &c.profile_sets {
            tofpipe_sim::profile::apply_override(&mut table, s)?;
        }
    }
    table.insert("name".into(), toml::Value::String(format!("{}-diagnosed", start.name)));
    table.insert("description".into(), toml::Value::String(format!("{} with the causes fitted by tofpipe diagnose", start.name)));
    let body = toml::to_string(&table).map_err(|e| EvalError::input("profile.toml", e.to_string()))?;
    let mut head = String::new();
    let _ = writeln!(head, "# Written by tofpipe diagnose: the profile {} with the fitted causes set.", d.camera);
    for c in &d.causes {
        let params: Vec<String> = c.parameters.iter().map(|(k, v)| format!("{k} = {v:.6}")).collect();
        if c.profile_sets.is_empty() {
            let _ = writeln!(head, "# {} (not in the sensor model, not set here): {}", c.cause, params.join(", "));
        } else {
            let _ = writeln!(head, "# {}: {}", c.cause, c.profile_sets.join(" "));
        }
    }
    let text = format!("{head}\n{body}");
    // Loadable as is.
    tofpipe_sim::profile::CameraProfile::parse(&text, Path::new("profile.toml"), &[])?;
    Ok(text)
}

fn report(d: &Diagnosis) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Diagnosis of {}\n", d.measured);
    let _ = writeln!(
        s,
        "Twin `{}`, starting profile `{}`{}; held out `{}`: frames {:?}; {:.1} % of the pixels valid.\n",
        d.twin,
        d.camera,
        if d.sets.is_empty() { String::new() } else { format!(" with `{}`", d.sets.join(" ")) },
        d.holdout,
        d.held_out_frames,
        100.0 * d.valid_fraction
    );
    let _ = writeln!(s, "## Named causes, best first\n");
    if d.causes.is_empty() {
        let _ = writeln!(s, "None: no cause of the library explains the residual (docs/diagnose.md).\n");
    } else {
        let _ = writeln!(s, "| # | cause | quantity | parameters | explained | criterion delta | held-out rms before | after |");
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
        for (i, c) in d.causes.iter().enumerate() {
            let params: Vec<String> = c.parameters.iter().map(|(k, v)| format!("{k} = {v:.4}")).collect();
            let _ = writeln!(
                s,
                "| {} | `{}` | {} | {} | {:.3} | {:.1} | {:.5} | {:.5} |",
                i + 1,
                c.key.clone().unwrap_or_else(|| c.cause.clone()),
                c.quantity.label(),
                params.join(", "),
                c.explained_fraction,
                c.criterion_delta,
                c.held_out.rms_before,
                c.held_out.rms_after
            );
        }
        let _ = writeln!(s);
        for c in &d.causes {
            for n in &c.notes {
                let _ = writeln!(s, "- `{}`: {n}", c.cause);
            }
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s, "## What is left\n");
    let _ = writeln!(s, "| residual | rms | noise rms | smoothed rms | structure index | structure |");
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for (k, l) in &d.unexplained {
        let _ = writeln!(
            s,
            "| {k} | {:.5} | {:.5} | {:.5} | {:.2} | {} |",
            l.rms,
            l.noise_rms,
            l.smoothed_rms,
            l.structure_index,
            if l.has_structure { "yes: unexplained" } else { "no" }
        );
    }
    let _ = writeln!(s, "\n## Every candidate, by round\n");
    let _ = writeln!(s, "| round | cause | explained | criterion delta | verdict |");
    let _ = writeln!(s, "|---|---|---|---|---|");
    for c in &d.candidates {
        let _ = writeln!(s, "| {} | {} | {:.4} | {:.1} | {} |", c.round, c.cause, c.explained_fraction, c.criterion_delta, c.verdict);
    }
    if let Some(t) = &d.spread {
        let (title, what) = match t.statistic {
            super::causes::noise::SpreadStatistic::Temporal => ("Temporal", "over frames of one pose"),
            super::causes::noise::SpreadStatistic::Spatial => ("Spatial", "between neighbouring pixels of one frame"),
        };
        let _ = writeln!(s, "\n## {title} spread of range against amplitude\n");
        let _ = writeln!(s, "Per amplitude bin (counts): the spread {what} (mm) and the noise laws' (docs/diagnose.md).\n");
        for (name, rows) in [("training", &t.train), ("held-out", &t.held_out)] {
            if rows.is_empty() {
                continue;
            }
            let _ = writeln!(s, "| {name} amplitude | pixels | measured | law, start | law, fitted |\n|---|---|---|---|---|");
            for r in rows {
                let _ = writeln!(
                    s,
                    "| {:.0} | {} | {:.2} | {:.2} | {:.2} |",
                    r.amplitude,
                    r.pixels,
                    1e3 * r.sigma_m,
                    1e3 * r.law_start_m,
                    1e3 * r.law_fitted_m
                );
            }
            let _ = writeln!(s);
        }
    }
    if d.maps.width == 0 {
        let _ = writeln!(s, "\nNo residual maps: a recording without a twin has no residual.");
        return s;
    }
    let _ = writeln!(s, "\n## Residual maps (mean over the training frames)\n");
    let _ = writeln!(s, "Blue reads short / dark, red long / bright; grey: no valid pixel.\n");
    let _ = writeln!(s, "| | before | after |\n|---|---|---|");
    let _ = writeln!(s, "| range | ![](maps/range_before.png) | ![](maps/range_after.png) |");
    let _ = writeln!(s, "| log amplitude | ![](maps/amplitude_before.png) | ![](maps/amplitude_after.png) |");
    s
}

/// Writes every file of the diagnosis into `dir`; `data` is the twin-based
/// diagnosis's (the residual maps), `None` for a recording without a twin.
pub fn write(dir: &Path, d: &Diagnosis, start: &CameraProfile, data: Option<&Data>, twin_scene: Option<&str>) -> Result<()> {
    check_out_dir(dir)?;
    if let Some(text) = twin_scene {
        std::fs::create_dir_all(dir).map_err(|e| EvalError::io(dir, e))?;
        write_atomic(&dir.join("twin.toml"), text.as_bytes())?;
    }
    if let Some(data) = data {
        let maps_dir = dir.join("maps");
        std::fs::create_dir_all(&maps_dir).map_err(|e| EvalError::io(&maps_dir, e))?;
        let m = &d.maps;
        let rs = scale_of(&m.range_before);
        let as_ = scale_of(&m.amp_before);
        write_map(&maps_dir.join("range_before.png"), m.width, m.height, &m.range_before, rs)?;
        write_map(&maps_dir.join("range_after.png"), m.width, m.height, &m.range_after, rs)?;
        write_map(&maps_dir.join("amplitude_before.png"), m.width, m.height, &m.amp_before, as_)?;
        write_map(&maps_dir.join("amplitude_after.png"), m.width, m.height, &m.amp_after, as_)?;
        if let Some(map) = d.causes.iter().find_map(|c| c.pixel_map.as_ref()) {
            let mut f = tofpipe_core::frame::Frame::new(data.width, data.height);
            f.insert("fpn.range_offset", map.iter().map(|&v| v as f32).collect())?;
            f.write_exr(&dir.join("fpn_range_offset.exr"))?;
        }
    } else {
        std::fs::create_dir_all(dir).map_err(|e| EvalError::io(dir, e))?;
    }
    write_atomic(&dir.join("profile.toml"), profile_text(d, start)?.as_bytes())?;
    write_atomic(&dir.join("report.md"), report(d).as_bytes())?;
    // Last: it marks the folder as a diagnosis's.
    write_json_atomic(&dir.join("diagnosis.json"), d)?;
    Ok(())
}

/// The command's answer: the named causes, one a line.
pub fn summary(d: &Diagnosis, dir: &Path) -> String {
    let mut s = String::new();
    if d.causes.is_empty() {
        let _ = writeln!(s, "no cause named");
    }
    for (i, c) in d.causes.iter().enumerate() {
        let p = c.parameters.get(&c.main_parameter).copied().unwrap_or(f64::NAN);
        let _ = writeln!(
            s,
            "{}. {} ({} = {:.4}): explains {:.1} % of the {} residual, criterion {:.0}; held-out rms {:.5} -> {:.5}",
            i + 1,
            c.key.clone().unwrap_or_else(|| c.cause.clone()),
            c.main_parameter,
            p,
            100.0 * c.explained_fraction,
            c.quantity.label(),
            c.criterion_delta,
            c.held_out.rms_before,
            c.held_out.rms_after
        );
    }
    for (k, l) in &d.unexplained {
        let _ = writeln!(
            s,
            "left, {k}: rms {:.5} (noise {:.5}), structure index {:.2}{}",
            l.rms,
            l.noise_rms,
            l.structure_index,
            if l.has_structure { ": unexplained structure" } else { "" }
        );
    }
    let _ = write!(s, "wrote {0}/diagnosis.json, {0}/report.md, {0}/profile.toml", dir.display());
    if d.maps.width > 0 {
        let _ = write!(s, ", {}/maps/", dir.display());
    }
    s
}
