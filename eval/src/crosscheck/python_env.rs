//! The Python / Mitsuba environment: the build folder, the venv with the
//! pinned packages (eval/crosscheck/setup.sh) and Dr.Jit's libLLVM.

use std::path::{Path, PathBuf};
use std::process::Command;

use super::Options;

/// Build folder (target/ of the workspace, or CARGO_TARGET_DIR).
pub fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR").map(PathBuf::from).unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target"))
}

pub(super) fn libllvm19() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("DRJIT_LIBLLVM_PATH") {
        return Some(PathBuf::from(p));
    }
    let dir = Path::new("/usr/lib/x86_64-linux-gnu");
    let mut found: Vec<PathBuf> = std::fs::read_dir(dir)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.file_name().and_then(|f| f.to_str()).is_some_and(|f| f.starts_with("libLLVM") && f.contains("19")))
        .collect();
    found.sort();
    found.into_iter().next()
}

pub(super) fn python_path(opt: &Options) -> Result<PathBuf, String> {
    if let Some(p) = &opt.python {
        return Ok(p.clone());
    }
    let venv = target_dir().join("crosscheck-venv");
    let py = venv.join("bin/python");
    if !py.exists() {
        let setup = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("crosscheck/setup.sh");
        eprintln!("setting up {} ...", venv.display());
        let st = Command::new("bash").arg(&setup).arg(&venv).status().map_err(|e| format!("{}: {e}", setup.display()))?;
        if !st.success() {
            return Err(format!("{} failed ({st})", setup.display()));
        }
    }
    Ok(py)
}
