//! Page format: every structured page starts with a 32-byte [`PageHeader`] whose CRC32
//! covers the whole page (with the CRC field zeroed).
//!
//! ```text
//! offset  size  field
//!      0     1  kind      (PageKind)
//!      1     1  level     (R-tree/catalog: 0 = leaf)
//!      2     2  flags     (reserved, 0)
//!      4     4  count     (entries in the page)
//!      8     8  page_id   (the page's own number: catches misdirected writes)
//!     16     8  txn_id    (the transaction that wrote it)
//!     24     4  crc32     (over the page with this field zeroed)
//!     28     4  aux       (kind-specific)
//!     32  4064  body
//! ```
//! All integers are little-endian (the crate refuses to build for big-endian targets).

use crate::error::{Error, PageId, Result};
use bytemuck::{Pod, Zeroable};

#[cfg(target_endian = "big")]
compile_error!(
    "mocapdb-storage stores native little-endian structs; big-endian targets are not supported"
);

/// Bytes per page. 4 KiB: the OS page size on the targets we run on (so page-aligned offsets
/// keep mapped structs aligned), the unit the kernel writes back and most SSDs program
/// atomically, and large enough for 127 R-tree entries or 1016 `f32` samples per page.
pub const PAGE_SIZE: usize = 4096;
/// Size of [`PageHeader`].
pub const HEADER_SIZE: usize = 32;
/// Usable bytes after the header.
pub const BODY_SIZE: usize = PAGE_SIZE - HEADER_SIZE;

/// What a page holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum PageKind {
    /// Page 0: magic, version, page size.
    FileHeader = 1,
    /// Pages 1 and 2: the two meta slots.
    Meta = 2,
    /// R-tree node.
    RtreeNode = 3,
    /// First page of a blob: length and data-page checksums.
    BlobHeader = 4,
    /// More data-page checksums of a large blob.
    BlobCrc = 5,
    /// Catalog B+tree node.
    CatalogNode = 6,
    /// Free-space list.
    Freelist = 7,
}

impl PageKind {
    /// Decodes a kind byte.
    pub fn from_u8(b: u8) -> Option<PageKind> {
        Some(match b {
            1 => PageKind::FileHeader,
            2 => PageKind::Meta,
            3 => PageKind::RtreeNode,
            4 => PageKind::BlobHeader,
            5 => PageKind::BlobCrc,
            6 => PageKind::CatalogNode,
            7 => PageKind::Freelist,
            _ => return None,
        })
    }
}

/// The header at the start of every structured page.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
#[repr(C)]
pub struct PageHeader {
    /// [`PageKind`] as a byte.
    pub kind: u8,
    /// Tree level (0 = leaf).
    pub level: u8,
    /// Reserved.
    pub flags: u16,
    /// Number of entries.
    pub count: u32,
    /// The page's own number.
    pub page_id: u64,
    /// Writing transaction.
    pub txn_id: u64,
    /// CRC32 of the page with this field zeroed.
    pub crc: u32,
    /// Kind-specific.
    pub aux: u32,
}

const CRC_OFFSET: usize = 24;

/// CRC32 of a page with its CRC field treated as zero.
pub fn page_crc(page: &[u8]) -> u32 {
    let mut h = crc32fast::Hasher::new();
    h.update(&page[..CRC_OFFSET]);
    h.update(&[0; 4]);
    h.update(&page[CRC_OFFSET + 4..]);
    h.finalize()
}

/// Reads the header of a page (copying 32 bytes, so any alignment works).
pub fn header(page: &[u8]) -> PageHeader {
    bytemuck::pod_read_unaligned(&page[..HEADER_SIZE])
}

/// Writes `h` into the page and seals it: stores the CRC of the final contents.
pub fn seal(page: &mut [u8], mut h: PageHeader) -> u32 {
    h.crc = 0;
    page[..HEADER_SIZE].copy_from_slice(bytemuck::bytes_of(&h));
    let crc = page_crc(page);
    page[CRC_OFFSET..CRC_OFFSET + 4].copy_from_slice(&crc.to_le_bytes());
    crc
}

/// Checks a page's CRC, kind and self-address; returns its header.
pub fn verify(page: &[u8], id: PageId, kind: PageKind) -> Result<PageHeader> {
    let h = header(page);
    let got = page_crc(page);
    if got != h.crc {
        return Err(Error::ChecksumMismatch {
            page: id,
            got,
            expected: h.crc,
        });
    }
    if h.kind != kind as u8 {
        return Err(Error::corrupted(
            id,
            format!("expected a {kind:?} page, found kind byte {}", h.kind),
        ));
    }
    if h.page_id != id {
        return Err(Error::corrupted(
            id,
            format!(
                "page claims to be page {} (misdirected or stale write)",
                h.page_id
            ),
        ));
    }
    Ok(h)
}

/// A zeroed, 8-byte-aligned page buffer.
#[derive(Clone)]
pub struct PageBuf(Box<[u64; PAGE_SIZE / 8]>);

impl PageBuf {
    /// A page of zeros.
    pub fn zeroed() -> PageBuf {
        PageBuf(Box::new([0; PAGE_SIZE / 8]))
    }

    /// A copy of `bytes` (one page).
    pub fn from_bytes(bytes: &[u8]) -> PageBuf {
        let mut p = PageBuf::zeroed();
        p.bytes_mut().copy_from_slice(&bytes[..PAGE_SIZE]);
        p
    }

    /// The page's bytes.
    pub fn bytes(&self) -> &[u8] {
        bytemuck::cast_slice(&self.0[..])
    }

    /// The page's bytes, mutable.
    pub fn bytes_mut(&mut self) -> &mut [u8] {
        bytemuck::cast_slice_mut(&mut self.0[..])
    }
}

impl std::fmt::Debug for PageBuf {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "PageBuf({:?})", header(self.bytes()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seal_then_verify() {
        let mut p = PageBuf::zeroed();
        p.bytes_mut()[100] = 7;
        let h = PageHeader {
            kind: PageKind::RtreeNode as u8,
            level: 0,
            flags: 0,
            count: 3,
            page_id: 9,
            txn_id: 4,
            crc: 0,
            aux: 0,
        };
        seal(p.bytes_mut(), h);
        assert!(verify(p.bytes(), 9, PageKind::RtreeNode).is_ok());
        assert!(matches!(
            verify(p.bytes(), 10, PageKind::RtreeNode),
            Err(Error::Corrupted { .. })
        ));
        assert!(matches!(
            verify(p.bytes(), 9, PageKind::Meta),
            Err(Error::Corrupted { .. })
        ));
        p.bytes_mut()[200] ^= 1;
        assert!(matches!(
            verify(p.bytes(), 9, PageKind::RtreeNode),
            Err(Error::ChecksumMismatch { page: 9, .. })
        ));
    }
}
