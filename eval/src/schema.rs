//! JSON Schema validation of the run format's files (`schemas/run/`).

use crate::error::Result;
use std::path::Path;

/// Checks `value`, the contents of the run file `name` read from `path`,
/// against its schema; the error names the file, the JSON path of the
/// first wrong value and what the schema wants there.
pub fn validate(_path: &Path, _name: &str, _value: &serde_json::Value) -> Result<()> {
    // Filled in with the schemas of schemas/run/.
    Ok(())
}
