//! Running a navigator over a dataset: the built-in one
//! (`tofpipe_core::nav`, as `tofpipe navigate`) or the user's program,
//! `--navigator 'CMD {data} {run}'`, which must write a run folder of the
//! run format (`crate::runformat`, `docs/run-format.md`).

use crate::error::{EvalError, Result};
use std::path::{Path, PathBuf};

/// Which navigator runs.
#[derive(Debug, Clone, PartialEq)]
pub enum Navigator {
    /// `tofpipe navigate` with the given configuration file (default: the
    /// dataset's default), with the map when the scenario has one.
    BuiltIn { config: Option<PathBuf> },
    /// A command line with `{data}` and `{run}` in it, run by `sh -c`
    /// with both replaced by the (quoted) folders.
    Command(String),
}

impl Navigator {
    /// `--navigator`'s value: it must name `{data}` and `{run}`.
    pub fn command(template: &str) -> Result<Navigator> {
        for key in ["{data}", "{run}"] {
            if !template.contains(key) {
                return Err(EvalError::input(
                    format!("--navigator {template:?}"),
                    format!("has no {key}: give a command such as 'python3 my_nav.py {{data}} {{run}}'"),
                ));
            }
        }
        Ok(Navigator::Command(template.to_string()))
    }

    /// What the reports call it.
    pub fn describe(&self) -> String {
        match self {
            Navigator::BuiltIn { config: None } => "built-in".into(),
            Navigator::BuiltIn { config: Some(c) } => format!("built-in, {}", c.display()),
            Navigator::Command(c) => c.clone(),
        }
    }

    /// Navigates `data` into the run folder `run` (`map`: the landmark map
    /// for the built-in navigator). Returns the navigator's summary line.
    pub fn run(&self, data: &Path, run: &Path, map: Option<&Path>) -> Result<String> {
        match self {
            Navigator::BuiltIn { config } => crate::navigate::run(data, run, config.as_deref(), false, map, None),
            Navigator::Command(template) => run_command(template, data, run),
        }
    }
}

/// A path as one single-quoted shell word.
fn quote(p: &Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', r"'\''"))
}

fn run_command(template: &str, data: &Path, run: &Path) -> Result<String> {
    let line = template.replace("{data}", &quote(data)).replace("{run}", &quote(run));
    let err = |message: String| EvalError::Navigator { command: line.clone(), message };
    std::fs::create_dir_all(run).map_err(|e| EvalError::io(run, e))?;
    let out = std::process::Command::new("sh").arg("-c").arg(&line).output().map_err(|e| err(format!("could not start sh: {e}")))?;
    let stderr = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        let tail: Vec<&str> = stderr.lines().rev().take(20).collect();
        let tail: Vec<&str> = tail.into_iter().rev().collect();
        return Err(err(format!("exited with {}; its last error output:\n{}", out.status, tail.join("\n"))));
    }
    let stdout = String::from_utf8_lossy(&out.stdout);
    Ok(stdout.lines().last().unwrap_or("").to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn command_needs_both_placeholders_and_quotes_paths() {
        assert!(Navigator::command("nav {data}").is_err());
        assert!(Navigator::command("nav {data} {run}").is_ok());
        assert_eq!(quote(Path::new("/a b/it's")), r"'/a b/it'\''s'");
        // A failing command's exit status and stderr are in the error.
        let tmp = tempfile::tempdir().unwrap();
        let nav = Navigator::command("echo broken >&2; exit 3 # {data} {run}").unwrap();
        let e = nav.run(tmp.path(), &tmp.path().join("run"), None).unwrap_err().to_string();
        assert!(e.contains("broken") && e.contains('3'), "{e}");
    }
}
