//! Blobs: byte arrays (curves of `f32`) stored on a contiguous run of pages.
//!
//! ```text
//! page b        BlobHeader: byte length, then CRC32 of each data page (first 1014)
//! page b+1..    k BlobCrc pages: the remaining data-page CRCs, 1016 per page
//! page b+1+k..  n raw data pages: the bytes, contiguous, no per-page header
//! ```
//!
//! Data pages carry no header so a committed blob is one contiguous slice of the map: a
//! channel's curve is read zero-copy as `&[f32]`, and a DTW window never straddles a page
//! header. Every data page is still checksummed, its CRC kept in the header, and verified on
//! every read.

use crate::db::{PageRead, ReadTxn, WriteTxn};
use crate::error::{Error, PageId, Result};
use crate::page::{self, BODY_SIZE, HEADER_SIZE, PAGE_SIZE, PageBuf, PageHeader, PageKind};
use std::borrow::Cow;

/// A blob's id: the page number of its header.
pub type BlobId = PageId;

/// Largest blob accepted (1 GiB).
pub const MAX_BLOB: u64 = 1 << 30;

/// Blobs of at least this many data pages (128 KiB) are written to the file when they are
/// written, not held in memory until the commit ([`WriteTxn::spill`]): the curves and feature
/// columns of a long take are most of an import's memory otherwise.
const SPILL_PAGES: usize = 32;
const HEAD_CRCS: usize = (BODY_SIZE - 8) / 4;
const PAGE_CRCS: usize = BODY_SIZE / 4;

fn crc_pages_for(data_pages: usize) -> usize {
    data_pages.saturating_sub(HEAD_CRCS).div_ceil(PAGE_CRCS)
}

fn kind_header(kind: PageKind, count: u32, aux: u32) -> PageHeader {
    PageHeader {
        kind: kind as u8,
        level: 0,
        flags: 0,
        count,
        page_id: 0,
        txn_id: 0,
        crc: 0,
        aux,
    }
}

impl WriteTxn {
    /// Stores `data` as a new blob. The caller must attach it to a catalog record (or free it)
    /// in the same transaction, or `check` reports its pages as leaked.
    pub fn write_blob(&mut self, data: &[u8]) -> Result<BlobId> {
        if data.len() as u64 > MAX_BLOB {
            return Err(Error::TooLarge {
                what: "blob",
                len: data.len() as u64,
                max: MAX_BLOB,
            });
        }
        let n = data.len().div_ceil(PAGE_SIZE);
        let k = crc_pages_for(n);
        let first = self.alloc_run((1 + k + n) as u64);
        let data_start = first + 1 + k as u64;
        let crcs = if n >= SPILL_PAGES {
            self.spill(data_start, data)?
        } else {
            let mut crcs = Vec::with_capacity(n);
            for (i, chunk) in data.chunks(PAGE_SIZE).enumerate() {
                let mut p = PageBuf::zeroed();
                p.bytes_mut()[..chunk.len()].copy_from_slice(chunk);
                crcs.push(crc32fast::hash(p.bytes()));
                self.put_raw(data_start + i as u64, p);
            }
            crcs
        };
        let mut head = PageBuf::zeroed();
        let body = &mut head.bytes_mut()[HEADER_SIZE..];
        body[..8].copy_from_slice(&(data.len() as u64).to_le_bytes());
        for (i, c) in crcs.iter().take(HEAD_CRCS).enumerate() {
            body[8 + 4 * i..12 + 4 * i].copy_from_slice(&c.to_le_bytes());
        }
        page::seal(
            head.bytes_mut(),
            kind_header(PageKind::BlobHeader, n as u32, k as u32),
        );
        self.put(first, head);
        for (j, chunk) in crcs
            .get(HEAD_CRCS..)
            .unwrap_or(&[])
            .chunks(PAGE_CRCS)
            .enumerate()
        {
            let mut p = PageBuf::zeroed();
            for (i, c) in chunk.iter().enumerate() {
                p.bytes_mut()[HEADER_SIZE + 4 * i..HEADER_SIZE + 4 * i + 4]
                    .copy_from_slice(&c.to_le_bytes());
            }
            page::seal(
                p.bytes_mut(),
                kind_header(PageKind::BlobCrc, chunk.len() as u32, 0),
            );
            self.put(first + 1 + j as u64, p);
        }
        Ok(first)
    }

    /// Stores an `f32` array as a blob.
    pub fn write_f32_blob(&mut self, data: &[f32]) -> Result<BlobId> {
        self.write_blob(bytemuck::cast_slice(data))
    }

    /// Frees every page of a blob.
    pub fn free_blob(&mut self, id: BlobId) -> Result<()> {
        let layout = layout(self, id)?;
        for p in id..layout.end() {
            self.free(p);
        }
        Ok(())
    }

    /// A blob's bytes (copied for blobs written by this transaction).
    pub fn blob(&self, id: BlobId) -> Result<Cow<'_, [u8]>> {
        read_blob(self, id)
    }
}

impl ReadTxn {
    /// A blob's bytes, zero-copy from the map, every data page's CRC verified.
    pub fn blob(&self, id: BlobId) -> Result<&[u8]> {
        match read_blob(self, id)? {
            Cow::Borrowed(b) => Ok(b),
            Cow::Owned(_) => Err(Error::corrupted(id, "committed blob is not contiguous")),
        }
    }

    /// A blob as `f32` values, zero-copy.
    pub fn blob_f32(&self, id: BlobId) -> Result<&[f32]> {
        let b = self.blob(id)?;
        bytemuck::try_cast_slice(b)
            .map_err(|e| Error::corrupted(id, format!("blob is not an f32 array: {e}")))
    }

    /// A blob as `f32` values held open past this borrow: every data page is verified now,
    /// once, and the handle keeps the snapshot (and so the pages) alive, so later reads
    /// borrow the map without checking it again. A long-lived handle pins its snapshot like
    /// any reader: pages freed after it cannot be reused until it is dropped.
    ///
    /// ```
    /// use mocapdb_storage::{Database, MemBackend};
    /// use std::sync::Arc;
    /// let db = Database::create_with(Box::new(MemBackend::new())).unwrap();
    /// let mut w = db.begin_write().unwrap();
    /// let id = w.write_f32_blob(&[1.0, 2.0, 3.0]).unwrap();
    /// w.commit().unwrap();
    /// let blob = Arc::new(db.begin_read()).open_f32(id).unwrap();
    /// assert_eq!(blob.values(), &[1.0, 2.0, 3.0]);
    /// ```
    pub fn open_f32(self: &std::sync::Arc<Self>, id: BlobId) -> Result<MappedF32> {
        let l = layout(self.as_ref(), id)?;
        let bytes = match read_laid_out(self.as_ref(), &l)? {
            Cow::Borrowed(b) => b,
            Cow::Owned(_) => return Err(Error::corrupted(id, "committed blob is not contiguous")),
        };
        let len = bytemuck::try_cast_slice::<u8, f32>(bytes)
            .map_err(|e| Error::corrupted(id, format!("blob is not an f32 array: {e}")))?
            .len();
        let blob = MappedF32 {
            txn: self.clone(),
            start: l.data_start(),
            pages: l.data_pages,
            len,
        };
        // The same map, the same pages: what was read above is what `values` returns.
        if blob.values().len() != len {
            return Err(Error::corrupted(id, "committed blob is not contiguous"));
        }
        Ok(blob)
    }
}

impl ReadTxn {
    /// A blob as `f32` values held open past this borrow, like [`ReadTxn::open_f32`], but
    /// verified lazily: opening reads only the blob's header (and checksum pages), and each
    /// read checks the data pages under the values it returns, each page once per snapshot.
    /// A query that reads a tenth of a blob so touches a tenth of its pages.
    ///
    /// ```
    /// use mocapdb_storage::{Database, MemBackend};
    /// use std::sync::Arc;
    /// let db = Database::create_with(Box::new(MemBackend::new())).unwrap();
    /// let mut w = db.begin_write().unwrap();
    /// let values: Vec<f32> = (0..5000).map(|i| i as f32).collect();
    /// let id = w.write_f32_blob(&values).unwrap();
    /// w.commit().unwrap();
    /// let blob = Arc::new(db.begin_read()).open_f32_lazy(id).unwrap();
    /// assert_eq!(blob.len(), 5000);
    /// assert_eq!(blob.read(4000, 3).unwrap(), &[4000.0, 4001.0, 4002.0]);
    /// ```
    pub fn open_f32_lazy(self: &std::sync::Arc<Self>, id: BlobId) -> Result<LazyF32> {
        let l = layout(self.as_ref(), id)?;
        if !l.len.is_multiple_of(4) {
            return Err(Error::corrupted(
                id,
                format!("blob of {} bytes is not an f32 array", l.len),
            ));
        }
        if self.map_range(l.data_start(), l.data_pages).is_none() {
            return Err(Error::corrupted(id, "committed blob is not contiguous"));
        }
        // A query opens a blob when it is about to read it, in runs: ask for its pages at
        // once, unless this snapshot has read them (then they are in memory already). Some
        // of them may go unread (long takes); short ones are read almost whole.
        if !self.verified().is_set(l.data_start()) {
            self.will_need(l.data_start(), l.data_pages);
        }
        Ok(LazyF32 {
            txn: self.clone(),
            id,
            start: l.data_start(),
            len: (l.len / 4) as usize,
            crcs: l.crcs.into(),
        })
    }
}

/// A committed `f32` blob opened by [`ReadTxn::open_f32_lazy`]: values borrowed from the map
/// of the snapshot it holds, each data page's checksum verified the first time a read covers
/// it (in this snapshot).
#[derive(Clone)]
pub struct LazyF32 {
    txn: std::sync::Arc<ReadTxn>,
    id: BlobId,
    start: PageId,
    len: usize,
    crcs: std::sync::Arc<[u32]>,
}

impl std::fmt::Debug for LazyF32 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LazyF32")
            .field("blob", &self.id)
            .field("len", &self.len)
            .finish()
    }
}

impl LazyF32 {
    /// Number of values.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True if the blob holds no value.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Values `[at, at + n)`, zero-copy, every data page under them verified. An error names
    /// the first page whose checksum does not match, or a range past the end.
    pub fn read(&self, at: usize, n: usize) -> Result<&[f32]> {
        let end = at
            .checked_add(n)
            .filter(|&e| e <= self.len)
            .ok_or_else(|| {
                Error::InvalidArgument(format!(
                    "values {at}..{} of a blob of {}",
                    at.saturating_add(n),
                    self.len
                ))
            })?;
        if n > 0 {
            let (first, last) = (
                (at * 4 / PAGE_SIZE) as u64,
                ((end * 4 - 1) / PAGE_SIZE) as u64,
            );
            self.verify_pages(first, last)?;
        }
        let bytes = self
            .txn
            .map_range(self.start, self.crcs.len() as u64)
            .and_then(|b| b.get(at * 4..end * 4))
            .ok_or_else(|| Error::corrupted(self.id, "committed blob is not contiguous"))?;
        bytemuck::try_cast_slice(bytes)
            .map_err(|e| Error::corrupted(self.id, format!("blob is not an f32 array: {e}")))
    }

    /// Checks data pages `first..=last` (indices within the blob) not yet verified.
    fn verify_pages(&self, first: u64, last: u64) -> Result<()> {
        let verified = self.txn.verified();
        for i in first..=last {
            let page = self.start + i;
            if verified.is_set(page) {
                continue;
            }
            let (bytes, _) = self.txn.raw_page(page)?;
            let got = crc32fast::hash(bytes);
            let expected = self.crcs.get(i as usize).copied().unwrap_or(!got);
            if got != expected {
                return Err(Error::ChecksumMismatch {
                    page,
                    got,
                    expected,
                });
            }
            verified.set(page);
        }
        Ok(())
    }
}

/// A committed `f32` blob kept open by [`ReadTxn::open_f32`]: its pages, verified when it was
/// opened, borrowed from the map of the snapshot it holds.
#[derive(Clone)]
pub struct MappedF32 {
    txn: std::sync::Arc<ReadTxn>,
    start: PageId,
    pages: u64,
    len: usize,
}

impl std::fmt::Debug for MappedF32 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MappedF32")
            .field("start", &self.start)
            .field("len", &self.len)
            .finish()
    }
}

impl MappedF32 {
    /// The values, zero-copy from the map.
    pub fn values(&self) -> &[f32] {
        // Checked when the handle was opened; a snapshot's map and pages do not change.
        self.txn
            .map_range(self.start, self.pages)
            .and_then(|b| b.get(..self.len * 4))
            .and_then(|b| bytemuck::try_cast_slice(b).ok())
            .unwrap_or(&[])
    }
}

/// Where a blob's pages are.
#[derive(Debug, Clone)]
pub(crate) struct Layout {
    pub(crate) id: BlobId,
    pub(crate) len: u64,
    pub(crate) crc_pages: u64,
    pub(crate) data_pages: u64,
    pub(crate) crcs: Vec<u32>,
}

impl Layout {
    pub(crate) fn data_start(&self) -> PageId {
        self.id + 1 + self.crc_pages
    }

    pub(crate) fn end(&self) -> PageId {
        self.data_start() + self.data_pages
    }
}

pub(crate) fn layout(src: &impl PageRead, id: BlobId) -> Result<Layout> {
    let (head, h) = src.node(id, PageKind::BlobHeader)?;
    let body = &head[HEADER_SIZE..];
    let len = u64::from_le_bytes(body[..8].try_into().unwrap_or([0; 8]));
    let n = u64::from(h.count);
    let k = u64::from(h.aux);
    if len > MAX_BLOB
        || len.div_ceil(PAGE_SIZE as u64) != n
        || crc_pages_for(n as usize) as u64 != k
    {
        return Err(Error::corrupted(
            id,
            format!(
                "blob header is inconsistent: {len} bytes in {n} pages with {k} checksum pages"
            ),
        ));
    }
    let word =
        |b: &[u8], i: usize| u32::from_le_bytes(b[i * 4..i * 4 + 4].try_into().unwrap_or([0; 4]));
    let mut crcs: Vec<u32> = (0..(n as usize).min(HEAD_CRCS))
        .map(|i| word(&body[8..], i))
        .collect();
    for j in 0..k {
        let (p, ph) = src.node(id + 1 + j, PageKind::BlobCrc)?;
        crcs.extend((0..ph.count as usize).map(|i| word(&p[HEADER_SIZE..], i)));
    }
    if crcs.len() as u64 != n {
        return Err(Error::corrupted(id, "blob checksum table is incomplete"));
    }
    Ok(Layout {
        id,
        len,
        crc_pages: k,
        data_pages: n,
        crcs,
    })
}

/// Verifies and returns a blob's bytes: borrowed from the map when every page is committed,
/// assembled into a copy when the current write transaction wrote them.
pub(crate) fn read_blob(src: &impl PageRead, id: BlobId) -> Result<Cow<'_, [u8]>> {
    read_laid_out(src, &layout(src, id)?)
}

/// The bytes of the blob laid out as `l`, every committed data page's CRC verified.
fn read_laid_out<'a>(src: &'a impl PageRead, l: &Layout) -> Result<Cow<'a, [u8]>> {
    let len = l.len as usize;
    if let Some(mut v) = src.spilled(l.data_start(), l.data_pages)? {
        v.truncate(len);
        return Ok(Cow::Owned(v));
    }
    let verified = src.verified_bits();
    for i in 0..l.data_pages {
        let pid = l.data_start() + i;
        if verified.is_some_and(|v| v.is_set(pid)) {
            continue;
        }
        let (bytes, committed) = src.raw_page(pid)?;
        if committed {
            let got = crc32fast::hash(bytes);
            let expected = l.crcs[i as usize];
            if got != expected {
                return Err(Error::ChecksumMismatch {
                    page: pid,
                    got,
                    expected,
                });
            }
            if let Some(v) = verified {
                v.set(pid);
            }
        }
    }
    if let Some(all) = src.map_range(l.data_start(), l.data_pages) {
        return Ok(Cow::Borrowed(&all[..len]));
    }
    let mut v = Vec::with_capacity(l.data_pages as usize * PAGE_SIZE);
    for i in 0..l.data_pages {
        v.extend_from_slice(src.raw_page(l.data_start() + i)?.0);
    }
    v.truncate(len);
    Ok(Cow::Owned(v))
}
