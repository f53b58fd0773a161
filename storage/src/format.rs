//! The file header (page 0) and the two meta slots (pages 1 and 2).
//!
//! ```text
//! page 0  FileHeader  magic "\x89MOCAPDB\r\n\x1a\n", format version, page size, created, id
//! page 1  Meta slot A  written by odd transactions
//! page 2  Meta slot B  written by even transactions
//! page 3.. R-tree nodes, catalog nodes, blobs, free-list pages, free pages
//! ```
//!
//! A meta slot is a whole page (so one torn page write cannot damage both): a [`Meta`] after
//! the page header, sealed by the page CRC. It names the committed state: transaction id,
//! page count, file length, and the roots of the catalog, the R-tree and the free list, each
//! with the CRC of its root page.

use crate::error::{Error, PageId, Result};
use crate::page::{self, HEADER_SIZE, PAGE_SIZE, PageBuf, PageHeader, PageKind};
use bytemuck::{Pod, Zeroable};

/// The file magic, PNG-style: a high byte, the name, and line-ending canaries.
pub const MAGIC: [u8; 12] = *b"\x89MOCAPDB\r\n\x1a\n";
/// Format version written by this build. Version 2 added the R-tree's dimension to the meta
/// (`rtree_dims`, with nodes of any dimension) and catalog leaves that carry each record's
/// writer and summary. Version 1 files read unchanged; the first write transaction on one
/// raises its header to version 2 (synced before anything of version 2 is written), so a
/// build that knows only version 1 refuses the file instead of misreading it.
pub const FORMAT_VERSION: u32 = 2;
/// Pages before the first data page.
pub const FIRST_DATA_PAGE: PageId = 3;

/// Body of page 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
#[repr(C)]
pub struct FileHeader {
    /// [`MAGIC`] padded with zeros.
    pub magic: [u8; 16],
    /// Format version.
    pub version: u32,
    /// Page size in bytes.
    pub page_size: u32,
    /// Creation time, seconds since the Unix epoch.
    pub created: u64,
    /// Random-ish identity of the file.
    pub file_id: [u8; 16],
}

/// A root pointer: page 0 means "empty".
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Pod, Zeroable)]
#[repr(C)]
pub struct Root {
    /// Root page.
    pub page: u64,
    /// CRC of the root page when the meta was written.
    pub crc: u32,
    /// Tree height (levels above the leaves), or page count for a chain.
    pub height: u32,
}

/// Body of a meta slot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Pod, Zeroable)]
#[repr(C)]
pub struct Meta {
    /// Committed transaction id (0 = the freshly created file).
    pub txn_id: u64,
    /// Pages in use: every page id is below this.
    pub page_count: u64,
    /// File length at commit (`page_count * PAGE_SIZE`).
    pub file_len: u64,
    /// Catalog B+tree.
    pub catalog: Root,
    /// R-tree.
    pub rtree: Root,
    /// Free-space list chain.
    pub freelist: Root,
    /// Entries in the R-tree.
    pub rtree_count: u64,
    /// Records in the catalog.
    pub catalog_count: u64,
    /// Dimension of the R-tree's boxes (0 in files written before it existed: 2).
    pub rtree_dims: u32,
    /// Zero.
    pub reserved: u32,
}

/// Builds page 0 of a new file.
pub fn file_header_page() -> PageBuf {
    let mut magic = [0u8; 16];
    magic[..MAGIC.len()].copy_from_slice(&MAGIC);
    let created = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let seed = created ^ (u64::from(std::process::id()) << 32);
    let mut file_id = [0u8; 16];
    file_id[..8].copy_from_slice(&seed.wrapping_mul(0x9E37_79B9_7F4A_7C15).to_le_bytes());
    file_id[8..].copy_from_slice(
        &(seed ^ 0xA5A5_5A5A)
            .wrapping_mul(0xBF58_476D_1CE4_E5B9)
            .to_le_bytes(),
    );
    header_page(&FileHeader {
        magic,
        version: FORMAT_VERSION,
        page_size: PAGE_SIZE as u32,
        created,
        file_id,
    })
}

/// Page 0 holding `h`.
pub fn header_page(h: &FileHeader) -> PageBuf {
    let mut p = PageBuf::zeroed();
    p.bytes_mut()[HEADER_SIZE..HEADER_SIZE + size_of::<FileHeader>()]
        .copy_from_slice(bytemuck::bytes_of(h));
    page::seal(
        p.bytes_mut(),
        PageHeader {
            kind: PageKind::FileHeader as u8,
            level: 0,
            flags: 0,
            count: 0,
            page_id: 0,
            txn_id: 0,
            crc: 0,
            aux: 0,
        },
    );
    p
}

/// Checks page 0 and returns its header.
pub fn check_file_header(bytes: &[u8]) -> Result<FileHeader> {
    if bytes.len() < PAGE_SIZE {
        return Err(Error::NotADatabase(format!(
            "file is {} bytes, shorter than one page",
            bytes.len()
        )));
    }
    let h: FileHeader =
        bytemuck::pod_read_unaligned(&bytes[HEADER_SIZE..HEADER_SIZE + size_of::<FileHeader>()]);
    if h.magic[..MAGIC.len()] != MAGIC {
        return Err(Error::NotADatabase(
            "the file does not start with the mocapdb magic".into(),
        ));
    }
    if h.version > FORMAT_VERSION {
        return Err(Error::UnsupportedVersion {
            found: h.version,
            supported: FORMAT_VERSION,
        });
    }
    if h.page_size as usize != PAGE_SIZE {
        return Err(Error::NotADatabase(format!(
            "page size {} is not {PAGE_SIZE}",
            h.page_size
        )));
    }
    page::verify(&bytes[..PAGE_SIZE], 0, PageKind::FileHeader)?;
    Ok(h)
}

/// Builds a meta slot page for `meta` (slot page 1 or 2).
pub fn meta_page(meta: &Meta, slot_page: PageId) -> PageBuf {
    let mut p = PageBuf::zeroed();
    p.bytes_mut()[HEADER_SIZE..HEADER_SIZE + size_of::<Meta>()]
        .copy_from_slice(bytemuck::bytes_of(meta));
    page::seal(
        p.bytes_mut(),
        PageHeader {
            kind: PageKind::Meta as u8,
            level: 0,
            flags: 0,
            count: 0,
            page_id: slot_page,
            txn_id: meta.txn_id,
            crc: 0,
            aux: 0,
        },
    );
    p
}

/// Decodes a meta slot: CRC, kind, self-address and internal consistency. A slot that fails
/// here was never completely written (a torn meta write) or has rotted; the other slot is used.
pub fn decode_meta(bytes: &[u8], slot_page: PageId) -> Result<Meta> {
    let h = page::verify(bytes, slot_page, PageKind::Meta)?;
    let m: Meta =
        bytemuck::pod_read_unaligned(&bytes[HEADER_SIZE..HEADER_SIZE + size_of::<Meta>()]);
    if h.txn_id != m.txn_id {
        return Err(Error::corrupted(
            slot_page,
            "meta header and body disagree on the transaction id",
        ));
    }
    if m.page_count < FIRST_DATA_PAGE || m.file_len != m.page_count.saturating_mul(PAGE_SIZE as u64)
    {
        return Err(Error::corrupted(
            slot_page,
            format!(
                "implausible page count {} / file length {}",
                m.page_count, m.file_len
            ),
        ));
    }
    for (name, r) in [
        ("catalog", m.catalog),
        ("R-tree", m.rtree),
        ("free-list", m.freelist),
    ] {
        if r.page != 0 && (r.page < FIRST_DATA_PAGE || r.page >= m.page_count) {
            return Err(Error::corrupted(
                slot_page,
                format!("{name} root page {} is outside the file", r.page),
            ));
        }
    }
    Ok(m)
}

/// Decodes a meta slot and checks it fits a file of `file_len` bytes.
pub fn read_meta(bytes: &[u8], slot_page: PageId, file_len: u64) -> Result<Meta> {
    let m = decode_meta(bytes, slot_page)?;
    if m.file_len > file_len {
        return Err(Error::corrupted(
            slot_page,
            format!(
                "committed length {} exceeds the file's {} bytes (file truncated?)",
                m.file_len, file_len
            ),
        ));
    }
    Ok(m)
}
