//! Reading and writing a run folder's files: atomic replacement, JSON, I/O errors.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::{Error, Result};

pub(super) use crate::files::{io_at, write_atomic};

/// Writes `value` as pretty JSON to `path`, atomically.
pub(super) fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    write_atomic(path, serde_json::to_string_pretty(value).expect("run files serialise").as_bytes())
}

/// Reads a JSON file into `T`.
pub(super) fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::InvalidArgument(format!("reading {}: {e}", path.display())))?;
    serde_json::from_str(&text).map_err(|e| Error::InvalidArgument(format!("parsing {}: {e}", path.display())))
}
