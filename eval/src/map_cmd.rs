//! `tofpipe map --scene FILE --out MAP.toml`: derives the landmark map of a
//! scene's route (`tofpipe_sim::map`) and writes it
//! (`tofpipe_core::map`), for `tofpipe navigate --map`.
//!
//! The file is written to a temporary name and renamed into place. An
//! existing file is replaced only if it is a tofpipe map (its `format` is
//! `"tofpipe-map"`), so that a mistyped `--out` cannot overwrite a scene or
//! anything else.

use crate::error::{EvalError, Result};
use std::path::Path;
use tofpipe_core::CoreError;
use tofpipe_core::map::{FORMAT, is_map_text};

/// Whether the file at `out` may be replaced: it does not exist, or it is
/// a tofpipe map. An error says why not.
fn check_replaceable(out: &Path) -> Result<()> {
    let refuse = |why: String| {
        EvalError::Core(CoreError::Invalid {
            path: out.to_path_buf(),
            message: format!("{why}; not replaced (remove it or choose another --out)"),
        })
    };
    let meta = match std::fs::symlink_metadata(out) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(EvalError::Core(CoreError::Io { path: out.to_path_buf(), source: e })),
    };
    if !meta.is_file() {
        return Err(refuse("exists and is not a regular file".into()));
    }
    let text = std::fs::read_to_string(out).map_err(|_| refuse("exists and is not a text file".into()))?;
    if is_map_text(&text) { Ok(()) } else { Err(refuse(format!("exists and is not a tofpipe map (format = \"{FORMAT}\")"))) }
}

/// Derives and writes the map; returns a summary.
pub fn run(scene: &Path, out: &Path) -> Result<String> {
    let map = tofpipe_sim::map::scene_map(scene)?;
    check_replaceable(out)?;
    map.save(out)?;
    let mut text = format!(
        "route of {}: {} runs, {:.3} m; {} landmarks -> {}",
        scene.display(),
        map.runs.len(),
        map.route_end_m() - map.route_start_m(),
        map.landmarks.len(),
        out.display()
    );
    for l in &map.landmarks {
        let kind = serde_json::to_value(l.kind).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default();
        text.push_str(&format!("\n  {:>8.3} m  {:<6} {:<10} {}", l.arc_m, l.side.name(), kind, l.id));
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/network.toml")
    }

    #[test]
    fn writes_a_map_and_replaces_only_a_map() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("net.toml");
        let msg = run(&scene(), &out).unwrap();
        assert!(msg.contains("4 runs") && msg.contains("5 landmarks"), "{msg}");
        let m = tofpipe_core::map::LandmarkMap::load(&out).unwrap();
        assert_eq!(m.landmarks.len(), 5);
        // A map is replaced.
        run(&scene(), &out).unwrap();
        // Anything else is not, and stays as it was.
        let other = dir.path().join("scene.toml");
        std::fs::copy(scene(), &other).unwrap();
        let e = run(&scene(), &other).unwrap_err().to_string();
        assert!(e.contains("exists and is not a tofpipe map"), "{e}");
        assert_eq!(std::fs::read(&other).unwrap(), std::fs::read(scene()).unwrap());
        let e = run(&scene(), dir.path()).unwrap_err().to_string();
        assert!(e.contains("is not a regular file"), "{e}");
        // Nothing left but the two files.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
    }
}
