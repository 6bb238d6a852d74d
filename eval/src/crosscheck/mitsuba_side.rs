//! Mitsuba's side of the comparison: eval/crosscheck/driver.py run on
//! spec.json, and its images read back.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

use super::images::{Passes, Side};
use super::python_env::{libllvm19, target_dir};
use super::range_error::range_of;
use super::settings::{SUBPIXEL_N, Setting};

fn read_f32(path: &Path, n: usize, ch: usize) -> Result<Vec<f32>, String> {
    let b = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    if b.len() != n * ch * 4 {
        return Err(format!("{}: {} bytes, want {}", path.display(), b.len(), n * ch * 4));
    }
    Ok(b.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
}

/// Runs the Mitsuba driver on `spec` and reads its images back.
pub(super) fn mitsuba_side(python: &Path, dir: &Path, n: usize, f: f64, sets: &[Setting], timing: &[u32]) -> Result<Side, String> {
    let driver = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("crosscheck/driver.py");
    let home = target_dir().join("crosscheck-home");
    std::fs::create_dir_all(&home).map_err(|e| e.to_string())?;
    let mut cmd = Command::new(python);
    cmd.arg(&driver).arg(dir.join("spec.json")).arg(dir.join("mitsuba")).env("HOME", &home);
    if let Some(l) = libllvm19() {
        cmd.env("DRJIT_LIBLLVM_PATH", l);
    }
    let st = cmd.status().map_err(|e| format!("{}: {e}", python.display()))?;
    if !st.success() {
        return Err(format!("the Mitsuba driver failed ({st})"));
    }
    let mdir = dir.join("mitsuba");
    let idx: Value =
        serde_json::from_str(&std::fs::read_to_string(mdir.join("mitsuba.json")).map_err(|e| e.to_string())?).map_err(|e| e.to_string())?;
    let renders = idx["renders"].as_array().ok_or("mitsuba.json: no renders")?;
    let get = |name: &str| renders.iter().find(|r| r["name"] == name).ok_or(format!("mitsuba.json: no render {name}"));
    let files = |r: &Value| -> Vec<PathBuf> {
        r["files"].as_array().map(|a| a.iter().filter_map(|f| f.as_str()).map(|f| mdir.join(f)).collect()).unwrap_or_default()
    };
    let one = |name: &str, ch: usize| -> Result<Vec<f32>, String> { read_f32(&files(get(name)?)[0], n, ch) };
    let depth = one("depth", 1)?.iter().map(|&v| v as f64).collect();
    let direct = one("direct", 1)?.iter().map(|&v| v as f64).collect();
    let d2 = one("direct_phasor", 3)?;
    let direct_range = (0..n).map(|i| range_of(d2[3 * i] as f64, d2[3 * i + 1] as f64, f)).collect();
    // Each render's passes (whole phasor) and, with `with_direct`, the
    // direct light alone from the same camera rays.
    let read = |name: &str| -> Result<(Passes, Passes), String> {
        let r = get(name)?;
        let mut p = Passes {
            spp_per_pass: r["spp"].as_u64().unwrap_or(0) as u32,
            seconds: r["seconds"].as_f64().unwrap_or(0.0),
            ..Default::default()
        };
        let mut d = p.clone();
        let secs = |k: &str| r[k].as_array().map(|a| a.iter().filter_map(|x| x.as_f64()).collect()).unwrap_or_default();
        p.pass_seconds = secs("pass_seconds");
        d.pass_seconds = secs("direct_pass_seconds");
        let list = |k: &str| -> Vec<PathBuf> {
            r[k].as_array().map(|a| a.iter().filter_map(|f| f.as_str()).map(|f| mdir.join(f)).collect()).unwrap_or_default()
        };
        for (q, key) in [(&mut p, "files"), (&mut d, "direct_files")] {
            for file in list(key) {
                let v = read_f32(&file, n, 3)?;
                q.re.push((0..n).map(|i| v[3 * i] as f64).collect());
                q.im.push((0..n).map(|i| v[3 * i + 1] as f64).collect());
            }
        }
        Ok((p, d))
    };
    // The phasor compared: the direct light of the 4 x 4 grid (the points
    // tofpipe traces) plus Mitsuba's indirect light, the difference of its
    // whole and its direct-only phasor from the same camera rays. Mitsuba's
    // random positions in the pixel would otherwise integrate the direct
    // light over the pixel differently from the grid, which at a depth edge
    // (obstacle_box: the box 1 m ahead over the end wall 3 m ahead, ten
    // times fainter) moves the range of the whole phasor by far more than
    // the multipath does.
    let mut multipath = Vec::new();
    for set in sets {
        let (mut p, d) = read(&set.key)?;
        if d.re.len() != p.re.len() {
            return Err(format!("mitsuba.json: {}: {} direct-only passes for {} passes", set.key, d.re.len(), p.re.len()));
        }
        for k in 0..p.re.len() {
            for i in 0..n {
                p.re[k][i] += d2[3 * i] as f64 - d.re[k][i];
                p.im[k][i] += d2[3 * i + 1] as f64 - d.im[k][i];
            }
        }
        multipath.push(p);
    }
    let (timing, timing_direct) = timing.iter().map(|t| read(&format!("timing_{t}"))).collect::<Result<Vec<_>, _>>()?.into_iter().unzip();
    let grid_direct = Passes {
        re: vec![(0..n).map(|i| d2[3 * i] as f64).collect()],
        im: vec![(0..n).map(|i| d2[3 * i + 1] as f64).collect()],
        spp_per_pass: SUBPIXEL_N * SUBPIXEL_N,
        ..Default::default()
    };
    Ok(Side { depth, direct, direct_range, multipath, timing, timing_direct, grid_direct })
}
