//! The files a database keeps beside its own: the storage's reader table
//! (`<db>.readers/`, [`mocapdb_storage::readers`]) and a compaction's scratch copy
//! (`<db>.compact-tmp`, with a reader table of its own while it is verified).

use std::path::{Path, PathBuf};

/// The scratch file a compaction of `target` writes before renaming it over `target`.
pub fn compact_scratch(target: &Path) -> PathBuf {
    let mut name = target.file_name().unwrap_or_default().to_os_string();
    name.push(".compact-tmp");
    target.with_file_name(name)
}

/// Removes a scratch file (and its reader table) that a killed or failed compaction of
/// `target` left. Call it only where no compaction can run: a handle registered in the
/// reader table knows that, since a compaction keeps every other handle out.
pub fn remove_stale_scratch(target: &Path) -> std::io::Result<()> {
    let scratch = compact_scratch(target);
    match std::fs::remove_file(&scratch) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(e),
    }
    match std::fs::remove_dir_all(mocapdb_storage::readers::table_dir(&scratch)) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(e),
    }
}
