//! The crate's only `unsafe` code: a read-only memory map of the database file.
//!
//! `memmap2` marks file mapping `unsafe` because the program must guarantee the mapped bytes
//! do not change underneath it. mocapdb upholds that as follows:
//!
//! - Committed pages are immutable: a transaction writes only pages that no committed meta
//!   slot, and no live reader snapshot, can reach (copy-on-write with deferred reuse).
//! - The map never extends past the file's length at the moment it is made, and the database
//!   never shrinks a file it has open (compaction writes a new file).
//! - The database holds an OS lock on the file while it is open. Another program that truncates
//!   or rewrites the file anyway breaks the contract (as with LMDB or tantivy); that is
//!   documented in the design notes, and `check` reads through `pread`, not the map, so it
//!   reports damage as errors.

use crate::backend::Mapping;
use std::fs::File;
use std::io;

/// A read-only map of `[0, len)` of a file (or an empty view for `len == 0`).
pub(crate) struct FileMap {
    map: Option<memmap2::Mmap>,
}

impl FileMap {
    /// Maps the first `len` bytes of `file`, refusing to map past its current end.
    pub(crate) fn new(file: &File, len: u64) -> io::Result<FileMap> {
        let file_len = file.metadata()?.len();
        if len > file_len {
            return Err(io::Error::new(
                io::ErrorKind::UnexpectedEof,
                format!("cannot map {len} bytes of a {file_len}-byte file"),
            ));
        }
        if len == 0 {
            return Ok(FileMap { map: None });
        }
        let len = usize::try_from(len).map_err(|_| io::Error::other("file too large to map"))?;
        // SAFETY: the mapping is read-only and covers only bytes that exist now; the database
        // never rewrites or truncates the pages a live map can reach (see the module docs),
        // so the bytes behind this map stay valid and unchanged while it is alive.
        let map = unsafe { memmap2::MmapOptions::new().len(len).map(file)? };
        #[cfg(unix)]
        let _ = map.advise(memmap2::Advice::Random);
        Ok(FileMap { map: Some(map) })
    }
}

impl Mapping for FileMap {
    fn bytes(&self) -> &[u8] {
        self.map.as_deref().unwrap_or(&[])
    }
}
