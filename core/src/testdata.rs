//! Where tests find the measured data: real cameras' frames kept beside the
//! checkout in `../shared/measured/` and never copied into the repository
//! (its README: internal evaluation only). A public clone has no such
//! folder, so a test that reads it skips, with one line on stderr, unless
//! `TOFPIPE_REQUIRE_MEASURED=1` makes the absence a failure (as on the
//! machines that hold the data, so that a moved folder cannot turn the
//! tests silently green).
//!
//! | variable                    | effect |
//! |-----------------------------|--------|
//! | `TOFPIPE_MEASURED_DIR`      | the measured root instead of `../shared/measured` beside the workspace |
//! | `TOFPIPE_REQUIRE_MEASURED`  | `1`: a missing folder is an error, not a skip |
//!
//! A test starts with
//!
//! ```no_run
//! let Some(dir) = tofpipe_core::testdata::measured_dir("sr4000-room").unwrap() else { return };
//! ```

use crate::error::{CoreError, Result};
use std::path::{Path, PathBuf};

/// Overrides the measured root.
pub const MEASURED_DIR_ENV: &str = "TOFPIPE_MEASURED_DIR";
/// `1` turns a missing measured folder into an error.
pub const REQUIRE_MEASURED_ENV: &str = "TOFPIPE_REQUIRE_MEASURED";

/// How the default root is named in messages.
const DEFAULT_ROOT_NAME: &str = "../shared/measured";

/// The default measured root: `shared/measured` beside the workspace.
pub fn default_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/measured")
}

/// The measured folder `name` (e.g. `sr4000-room`) under the root
/// (`TOFPIPE_MEASURED_DIR`, else [`default_root`]). `Ok(None)` when it is
/// absent, after printing the skip line on stderr; an error when it is
/// absent and `TOFPIPE_REQUIRE_MEASURED=1`.
pub fn measured_dir(name: &str) -> Result<Option<PathBuf>> {
    let (root, shown) = match std::env::var_os(MEASURED_DIR_ENV) {
        Some(r) if !r.is_empty() => {
            let r = PathBuf::from(r);
            let shown = r.join(name).display().to_string();
            (r, shown)
        }
        _ => (default_root(), format!("{DEFAULT_ROOT_NAME}/{name}")),
    };
    let require = std::env::var(REQUIRE_MEASURED_ENV).is_ok_and(|v| v == "1");
    let found = measured_dir_in(&root, name, require)?;
    if found.is_none() {
        eprintln!("{}", skip_message(&shown));
    }
    Ok(found)
}

/// The decision of [`measured_dir`] without the environment: `root/name`
/// if it is a folder, else `Ok(None)`, or an error naming the folder when
/// `require`.
pub fn measured_dir_in(root: &Path, name: &str, require: bool) -> Result<Option<PathBuf>> {
    let dir = root.join(name);
    if dir.is_dir() {
        return Ok(Some(dir));
    }
    if require {
        return Err(CoreError::NotFound {
            path: dir,
            message: format!("measured data not found, and {REQUIRE_MEASURED_ENV}=1 requires it"),
        });
    }
    Ok(None)
}

/// The line a test prints when it skips for want of `shown`.
pub fn skip_message(shown: &str) -> String {
    format!("skipped: {shown} not found (set {REQUIRE_MEASURED_ENV}=1 to make this a failure)")
}
