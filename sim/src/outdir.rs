//! The output folder of a render (`--out DIR`): what may be replaced, the
//! lock against a second render to the same folder, and the partial folder
//! that frames are written into.
//!
//! What tofpipe promises about a user's files:
//!
//! - `DIR` is replaced only if it does not exist, is an empty folder, or is
//!   a tofpipe dataset (its `dataset.json` reads as format
//!   `tofpipe-dataset`, or `tofpipe-ring-dataset`, of a version this build reads) holding nothing but
//!   the files that dataset lists (`dataset.json`, `scene.toml`, its frames, their
//!   previews). Anything else is an error that says what is there; nothing
//!   is deleted.
//! - While a render runs, `PARENT/.NAME.lock` is held with an exclusive
//!   advisory lock (`flock`), so a second render to the same `DIR` fails at
//!   once. The operating system releases the lock when the process ends,
//!   however it ends, so a lock is never stale.
//! - Frames go to `PARENT/.NAME.partial-PID/`, renamed to `DIR` only once
//!   `dataset.json` is written. A render that fails or is interrupted
//!   removes it; one killed outright (SIGKILL, power loss) leaves it, and the
//!   next render to `DIR` removes it: whoever holds the lock knows that no
//!   live render owns a partial folder of that name (nor a `.NAME.old-PID`
//!   folder, a replaced dataset not yet removed).
//! - The dataset being replaced is moved aside and then removed file by
//!   file (only the files it lists); a folder that is not empty after that
//!   is left in place with a warning.

use crate::error::{Result, SimError};
use std::fs::File;
use std::path::{Path, PathBuf};
use tofpipe_core::dataset::Dataset;

/// Lists at most this many foreign files in an error.
const LIST_MAX: usize = 5;

fn io_err(path: &Path, e: std::io::Error) -> SimError {
    SimError::Io { path: path.to_path_buf(), source: e }
}

/// A locked output folder with its partial folder, ready to write into.
/// Dropping it without [`OutDir::commit`] removes the partial folder;
/// dropping it releases the lock and removes the lock file.
#[derive(Debug)]
pub struct OutDir {
    out: PathBuf,
    partial: PathBuf,
    lock_path: PathBuf,
    lock: Option<File>,
    /// Files of the dataset at `out` that the commit replaces (relative).
    replaces: Option<Vec<PathBuf>>,
    /// Messages for the user (stale partial folders removed, leftovers).
    notes: Vec<String>,
}

impl OutDir {
    /// Checks that `out` may be written, takes the lock and creates the
    /// partial folder.
    pub fn prepare(out: &Path) -> Result<OutDir> {
        let name = out
            .file_name()
            .filter(|n| !n.is_empty())
            .ok_or_else(|| SimError::Output { path: out.to_path_buf(), message: "--out must name a folder (not `.`, `..` or `/`)".into() })?
            .to_string_lossy()
            .into_owned();
        let parent = out.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        std::fs::create_dir_all(parent).map_err(|e| io_err(parent, e))?;
        let lock_path = parent.join(format!(".{name}.lock"));
        let lock = take_lock(&lock_path, out)?;
        let mut dir = OutDir {
            out: out.to_path_buf(),
            partial: parent.join(format!(".{name}.partial-{}", std::process::id())),
            lock_path,
            lock: Some(lock),
            replaces: None,
            notes: Vec::new(),
        };
        dir.remove_stale_partials(parent, &name)?;
        dir.replaces = replaceable(out)?;
        std::fs::create_dir(&dir.partial).map_err(|e| io_err(&dir.partial, e))?;
        Ok(dir)
    }

    /// The folder to write the dataset into.
    pub fn partial(&self) -> &Path {
        &self.partial
    }

    /// Puts the finished partial folder in place of `out`; returns the
    /// notes for the user (those of [`OutDir::prepare`] and any of its own).
    pub fn commit(mut self) -> Result<Vec<String>> {
        let old = self.partial.with_file_name(format!(
            ".{}.old-{}",
            self.out.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
            std::process::id()
        ));
        let replaced = match self.replaces.take() {
            Some(files) if self.out.exists() => {
                std::fs::rename(&self.out, &old).map_err(|e| io_err(&self.out, e))?;
                Some(files)
            }
            _ => None,
        };
        if let Err(e) = std::fs::rename(&self.partial, &self.out) {
            if replaced.is_some() {
                let _ = std::fs::rename(&old, &self.out);
            }
            return Err(io_err(&self.out, e));
        }
        if let Some(files) = replaced
            && let Some(left) = remove_listed(&old, &files)
        {
            self.notes.push(format!(
                "the replaced dataset's folder {} still holds {left} (added while rendering?); it was left in place",
                old.display()
            ));
        }
        Ok(std::mem::take(&mut self.notes))
    }

    /// Removes partial folders (and replaced datasets) of earlier renders
    /// to the same `out`: with the lock held, none of them belongs to a live
    /// render. A folder with files that a render does not write is left
    /// alone.
    fn remove_stale_partials(&mut self, parent: &Path, name: &str) -> Result<()> {
        // Partial folders, and replaced datasets a render was stopped from
        // removing (between its two renames and the removal).
        let prefixes = [format!(".{name}.partial-"), format!(".{name}.old-")];
        let Ok(entries) = std::fs::read_dir(parent) else { return Ok(()) };
        for e in entries.flatten() {
            let fname = e.file_name().to_string_lossy().into_owned();
            if !prefixes.iter().any(|p| fname.starts_with(p)) || !e.path().is_dir() {
                continue;
            }
            let p = e.path();
            match foreign_files(&p, &|rel: &Path| is_render_output(rel)) {
                Ok(f) if f.is_empty() => {
                    std::fs::remove_dir_all(&p).map_err(|e| io_err(&p, e))?;
                    self.notes.push(format!("removed {} left by an earlier render that did not finish", p.display()));
                }
                _ => self.notes.push(format!("left {} in place: it holds files a render does not write", p.display())),
            }
        }
        Ok(())
    }
}

impl Drop for OutDir {
    fn drop(&mut self) {
        if self.partial.exists() {
            let _ = std::fs::remove_dir_all(&self.partial);
        }
        if let Some(lock) = self.lock.take() {
            // Removed while still held, so no other render can have locked it.
            let _ = std::fs::remove_file(&self.lock_path);
            drop(lock);
        }
    }
}

/// Opens and locks `path`; fails at once if another process holds it.
fn take_lock(path: &Path, out: &Path) -> Result<File> {
    for _ in 0..8 {
        let f = std::fs::OpenOptions::new().create(true).truncate(false).read(true).write(true).open(path).map_err(|e| io_err(path, e))?;
        match f.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                return Err(SimError::Output {
                    path: out.to_path_buf(),
                    message: format!(
                        "another tofpipe render is writing this folder (it holds {}); wait for it or choose another --out",
                        path.display()
                    ),
                });
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(io_err(path, e)),
        }
        // The holder before us may have removed the file between our open and
        // our lock: then we hold a lock on a file nobody else can find.
        if same_file(&f, path) {
            return Ok(f);
        }
    }
    Err(SimError::Output { path: out.to_path_buf(), message: format!("could not take the lock {}", path.display()) })
}

#[cfg(unix)]
fn same_file(f: &File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (f.metadata(), std::fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_file(_: &File, path: &Path) -> bool {
    path.exists()
}

/// Whether `out` may be replaced: `Ok(None)` if it does not exist or is an
/// empty folder, `Ok(Some(files))` for a tofpipe dataset holding only
/// `files`, else an error saying what is there.
fn replaceable(out: &Path) -> Result<Option<Vec<PathBuf>>> {
    let meta = match std::fs::symlink_metadata(out) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io_err(out, e)),
    };
    let refuse = |message: String| Err(SimError::Output { path: out.to_path_buf(), message });
    if !meta.is_dir() {
        return refuse(
            "exists and is not a folder; tofpipe writes a dataset only into a new folder, an empty one or one of its own datasets".into(),
        );
    }
    let entries: Vec<_> = std::fs::read_dir(out).map_err(|e| io_err(out, e))?.flatten().collect();
    if entries.is_empty() {
        return Ok(None);
    }
    if !out.join("dataset.json").is_file() {
        let names: Vec<String> = entries.iter().take(LIST_MAX).map(|e| e.file_name().to_string_lossy().into_owned()).collect();
        return refuse(format!(
            "exists and is not a tofpipe dataset (no dataset.json; it holds {}{}); choose another --out or empty it",
            names.join(", "),
            if entries.len() > LIST_MAX { ", ..." } else { "" }
        ));
    }
    let mut files: Vec<PathBuf> = vec![PathBuf::from("dataset.json"), PathBuf::from(tofpipe_core::dataset::SCENE_FILE)];
    match Dataset::open(out) {
        Ok(ds) => {
            for f in &ds.meta.frames {
                files.push(PathBuf::from(&f.file));
                files.push(PathBuf::from(format!("preview/{:06}_range.png", f.index)));
                files.push(PathBuf::from(format!("preview/{:06}_amplitude.png", f.index)));
            }
        }
        // A ring dataset (crate::ring::output) is one of tofpipe's own too.
        Err(e) => match tofpipe_core::ring::dataset::RingDataset::open(out) {
            Ok(ds) => {
                for f in &ds.meta.frames {
                    files.push(PathBuf::from(&f.file));
                    files.extend(crate::ring::output::preview_files(f.index).map(PathBuf::from));
                }
            }
            Err(_) => return refuse(format!("holds a dataset.json that tofpipe cannot read as its own ({e}); nothing was replaced")),
        },
    }
    let foreign = foreign_files(out, &|rel: &Path| files.iter().any(|f| f == rel))?;
    if !foreign.is_empty() {
        let names: Vec<String> = foreign.iter().take(LIST_MAX).map(|p| p.display().to_string()).collect();
        return refuse(format!(
            "is a tofpipe dataset but also holds {} file(s) that tofpipe did not write ({}{}); move them out or choose another --out",
            foreign.len(),
            names.join(", "),
            if foreign.len() > LIST_MAX { ", ..." } else { "" }
        ));
    }
    Ok(Some(files))
}

/// What a render writes into its partial folder (relative paths).
fn is_render_output(rel: &Path) -> bool {
    let s = rel.to_string_lossy();
    s == "dataset.json"
        || s == tofpipe_core::dataset::SCENE_FILE
        || s.ends_with(".tmp")
        || (s.starts_with("frames/") && s.ends_with(".exr"))
        || (s.starts_with("preview/") && s.ends_with(".png"))
}

/// Files (and symlinks, and other non-folders) under `dir` that `owned`
/// does not accept, as paths relative to `dir`.
fn foreign_files(dir: &Path, owned: &dyn Fn(&Path) -> bool) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut stack = vec![PathBuf::new()];
    while let Some(rel) = stack.pop() {
        let abs = dir.join(&rel);
        for e in std::fs::read_dir(&abs).map_err(|e| io_err(&abs, e))?.flatten() {
            let r = rel.join(e.file_name());
            match e.file_type() {
                Ok(t) if t.is_dir() => stack.push(r),
                _ if owned(&r) => {}
                _ => out.push(r),
            }
        }
    }
    out.sort();
    Ok(out)
}

/// Removes `files` under `dir`, then the folders that are left empty.
/// Returns what is left if `dir` could not be removed.
fn remove_listed(dir: &Path, files: &[PathBuf]) -> Option<String> {
    for f in files {
        let _ = std::fs::remove_file(dir.join(f));
    }
    for sub in ["frames", "preview"] {
        let _ = std::fs::remove_dir(dir.join(sub));
    }
    match std::fs::remove_dir(dir) {
        Ok(()) => None,
        Err(_) => {
            let left = foreign_files(dir, &|_| false).unwrap_or_default();
            Some(left.iter().take(LIST_MAX).map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "))
        }
    }
}
