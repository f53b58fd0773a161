//! Free-space management.
//!
//! A page freed by transaction T (reachable from T-1's state but not from T's) may still be
//! read by a snapshot older than T, and is still part of the state an interrupted commit
//! falls back to. So freed pages wait in a *pending group* tagged with T, and become reusable
//! only when no live reader holds a snapshot older than T. (At open no reader exists, so every
//! group becomes reusable.) The free list is stored, copy-on-write like everything else, as a
//! chain of pages holding one stream of little-endian `u64`s:
//!
//! ```text
//! [next page] ... body of each chain page: next: u64, then up to 507 u64 of the stream
//! stream: n_free, free page ids..., n_groups, (txn, n, page ids...)...
//! ```

use crate::error::{Error, PageId, Result};
use crate::page::{self, BODY_SIZE, HEADER_SIZE, PageBuf, PageHeader, PageKind};
use std::collections::BTreeSet;

/// u64 slots per free-list page after the `next` pointer.
pub const PER_PAGE: usize = BODY_SIZE / 8 - 1;

/// The allocator's view of free space.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct FreeSpace {
    /// Pages reusable now.
    pub free: BTreeSet<PageId>,
    /// Pages freed by transaction `txn`, not yet reusable.
    pub pending: Vec<(u64, Vec<PageId>)>,
}

impl FreeSpace {
    /// Moves groups that no reader older than `oldest_reader` can see into `free`.
    pub fn release(&mut self, oldest_reader: u64) {
        let (ready, keep): (Vec<_>, Vec<_>) = std::mem::take(&mut self.pending)
            .into_iter()
            .partition(|(t, _)| *t <= oldest_reader);
        self.pending = keep;
        for (_, pages) in ready {
            self.free.extend(pages);
        }
    }

    /// Serialised length in u64s.
    pub fn stream_len(&self) -> usize {
        2 + self.free.len() + self.pending.iter().map(|(_, p)| 2 + p.len()).sum::<usize>()
    }

    fn stream(&self) -> Vec<u64> {
        let mut s = Vec::with_capacity(self.stream_len());
        s.push(self.free.len() as u64);
        s.extend(self.free.iter().copied());
        s.push(self.pending.len() as u64);
        for (t, pages) in &self.pending {
            s.push(*t);
            s.push(pages.len() as u64);
            s.extend(pages.iter().copied());
        }
        s
    }

    /// Pages needed to store this free list.
    pub fn pages_needed(&self) -> usize {
        self.stream_len().div_ceil(PER_PAGE)
    }

    /// Writes the list into `pages` (already allocated, in chain order).
    pub fn encode(&self, pages: &[PageId], txn_id: u64) -> Vec<(PageId, PageBuf)> {
        let stream = self.stream();
        let mut out = Vec::with_capacity(pages.len());
        for (i, chunk) in stream.chunks(PER_PAGE).enumerate() {
            let mut p = PageBuf::zeroed();
            let next = pages.get(i + 1).copied().unwrap_or(0);
            let body = &mut p.bytes_mut()[HEADER_SIZE..];
            body[..8].copy_from_slice(&next.to_le_bytes());
            for (k, v) in chunk.iter().enumerate() {
                body[8 + k * 8..16 + k * 8].copy_from_slice(&v.to_le_bytes());
            }
            page::seal(
                p.bytes_mut(),
                PageHeader {
                    kind: PageKind::Freelist as u8,
                    level: 0,
                    flags: 0,
                    count: chunk.len() as u32,
                    page_id: pages[i],
                    txn_id,
                    crc: 0,
                    aux: 0,
                },
            );
            out.push((pages[i], p));
        }
        out
    }

    /// Reads a free list chain starting at `first`, using `read` to fetch verified pages.
    /// Returns the list and the chain's pages.
    pub fn decode<'a>(
        first: PageId,
        page_count: u64,
        mut read: impl FnMut(PageId) -> Result<&'a [u8]>,
    ) -> Result<(FreeSpace, Vec<PageId>)> {
        let mut stream = Vec::new();
        let mut chain = Vec::new();
        let mut next = first;
        while next != 0 {
            if chain.len() as u64 > page_count || next >= page_count {
                return Err(Error::corrupted(
                    next,
                    "free-list chain leaves the file or loops",
                ));
            }
            let bytes = read(next)?;
            let h = page::verify(bytes, next, PageKind::Freelist)?;
            if h.count as usize > PER_PAGE {
                return Err(Error::corrupted(
                    next,
                    format!("free-list page claims {} entries", h.count),
                ));
            }
            chain.push(next);
            let body = &bytes[HEADER_SIZE..];
            let word =
                |k: usize| u64::from_le_bytes(body[k * 8..k * 8 + 8].try_into().unwrap_or([0; 8]));
            next = word(0);
            stream.extend((0..h.count as usize).map(|k| word(k + 1)));
        }
        let at = first;
        let bad = |what: &str| Error::corrupted(at, format!("free list: {what}"));
        let mut it = stream.into_iter();
        let mut take = |what: &str| it.next().ok_or_else(|| bad(what));
        let mut fs = FreeSpace::default();
        let n_free = take("missing count")?;
        if n_free > page_count {
            return Err(bad("more free pages than pages"));
        }
        for _ in 0..n_free {
            let p = take("truncated free pages")?;
            if p < crate::format::FIRST_DATA_PAGE || p >= page_count {
                return Err(bad(&format!("free page {p} outside the file")));
            }
            fs.free.insert(p);
        }
        let n_groups = take("missing group count")?;
        if n_groups > page_count {
            return Err(bad("too many pending groups"));
        }
        for _ in 0..n_groups {
            let t = take("truncated group")?;
            let n = take("truncated group")?;
            if n > page_count {
                return Err(bad("oversized pending group"));
            }
            let mut pages = Vec::with_capacity(n as usize);
            for _ in 0..n {
                let p = take("truncated group pages")?;
                if p < crate::format::FIRST_DATA_PAGE || p >= page_count {
                    return Err(bad(&format!("pending page {p} outside the file")));
                }
                pages.push(p);
            }
            fs.pending.push((t, pages));
        }
        Ok((fs, chain))
    }
}
