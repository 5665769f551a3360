//! Files written so that a crash or a full disk never leaves half of one: the bytes go to a
//! temporary file in the same folder, which is synced and then renamed over the target (the
//! previous version stays whole until the rename). Run folders (checkpoints, records) and
//! figures are written this way.

use std::io::Write;
use std::path::Path;

use crate::{Error, Result};

/// Maps an I/O error on `path` to the crate's error ("writing PATH: No space left on device").
pub fn io_at(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io { context: format!("writing {}", path.display()), source }
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, fsync, rename. On an
/// error the temporary file is removed and `path` is as it was.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let tmp = dir.join(format!(".{}.tmp", path.file_name().and_then(|n| n.to_str()).unwrap_or("file")));
    let written = (|| {
        let mut f = std::fs::File::create(&tmp).map_err(io_at(&tmp))?;
        f.write_all(bytes).map_err(io_at(path))?;
        f.sync_all().map_err(io_at(path))?;
        std::fs::rename(&tmp, path).map_err(io_at(path))
    })();
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}
