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

    /// `madvise(WILLNEED)`: the map reads at random (`Advice::Random`, no read-around), so a
    /// blob's pages missing from the page cache were each a 4 KiB read of its own, in the
    /// order a query touched them; asked for at once they are one read-ahead of exactly
    /// those pages.
    fn will_need(&self, range: std::ops::Range<usize>) {
        #[cfg(unix)]
        if let Some(map) = &self.map
            && range.start < range.end
            && range.end <= map.len()
        {
            let _ = map.advise_range(memmap2::Advice::WillNeed, range.start, range.len());
        }
        #[cfg(not(unix))]
        let _ = range;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    #[test]
    fn read_hints_never_change_or_fault_the_bytes() {
        let path = std::env::temp_dir().join(format!("mocapdb-mmap-{}.bin", std::process::id()));
        let data: Vec<u8> = (0..5 * 4096 + 100).map(|i| (i % 251) as u8).collect();
        std::fs::File::create(&path)
            .and_then(|mut f| f.write_all(&data))
            .unwrap();
        let file = File::open(&path).unwrap();
        let map = FileMap::new(&file, data.len() as u64).unwrap();
        let len = data.len();
        // In range, unaligned, empty, reversed, past the end, at the very edge.
        for range in [
            0..len,
            10..4097,
            4096..4096,
            std::ops::Range { start: 9, end: 3 },
            len - 1..len + 1,
            0..usize::MAX,
        ] {
            map.will_need(range);
        }
        assert_eq!(map.bytes(), &data[..]);
        let empty = FileMap::new(&file, 0).unwrap();
        empty.will_need(0..10);
        assert!(empty.bytes().is_empty());
        drop((map, file));
        let _ = std::fs::remove_file(&path);
    }
}
