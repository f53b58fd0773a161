//! A paged 2-D R-tree (R*-tree insertion, STR bulk loading) on copy-on-write pages.
//!
//! Node page: the page header (`level`: 0 = leaf; `count`: entries) and up to [`MAX_ENTRIES`]
//! entries of 32 bytes:
//!
//! ```text
//! offset size field
//!      0   16 x_lo, x_hi, y_lo, y_hi: f32
//!     16   16 leaf: the caller's payload; branch: child page id (u64) and 8 zero bytes
//! ```
//!
//! Rectangles are closed: `[x_lo, x_hi] x [y_lo, y_hi]`. Every branch entry's rectangle is
//! exactly the union of its child's entries, every leaf is at depth `height`, and every node
//! but the root holds between [`MIN_ENTRIES`] and [`MAX_ENTRIES`] entries (checked by
//! [`crate::check()`]).

mod bulk;
mod delete;
mod insert;
mod search;
mod split;

pub use search::{BestFirst, Query, TreeShape};

use crate::db::PageRead;
use crate::error::{Error, PageId, Result};
use crate::page::{BODY_SIZE, HEADER_SIZE, PageBuf, PageHeader, PageKind};
use bytemuck::{Pod, Zeroable};

/// Entries per node: (4096 - 32) / 32.
pub const MAX_ENTRIES: usize = BODY_SIZE / 32;
/// Minimum entries per non-root node (40% of the maximum, as R* recommends).
pub const MIN_ENTRIES: usize = MAX_ENTRIES * 2 / 5;
/// Deepest tree accepted when reading.
pub const MAX_HEIGHT: u32 = 24;

/// The opaque fixed-size record a leaf entry carries.
pub type Payload = [u8; 16];

/// A closed axis-aligned rectangle with finite coordinates, `lo <= hi` on both axes.
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
#[repr(C)]
pub struct Rect {
    /// Left edge.
    pub x_lo: f32,
    /// Right edge.
    pub x_hi: f32,
    /// Bottom edge.
    pub y_lo: f32,
    /// Top edge.
    pub y_hi: f32,
}

impl Rect {
    /// A rectangle, checked to be finite and ordered.
    pub fn new(x_lo: f32, x_hi: f32, y_lo: f32, y_hi: f32) -> Result<Rect> {
        let r = Rect {
            x_lo,
            x_hi,
            y_lo,
            y_hi,
        };
        if !r.is_valid() {
            return Err(Error::InvalidArgument(format!(
                "rectangle [{x_lo}, {x_hi}] x [{y_lo}, {y_hi}] is not finite and ordered"
            )));
        }
        Ok(r)
    }

    /// True if finite with `lo <= hi`.
    pub fn is_valid(&self) -> bool {
        [self.x_lo, self.x_hi, self.y_lo, self.y_hi]
            .iter()
            .all(|v| v.is_finite())
            && self.x_lo <= self.x_hi
            && self.y_lo <= self.y_hi
    }

    /// Smallest rectangle holding both.
    pub fn union(&self, o: &Rect) -> Rect {
        Rect {
            x_lo: self.x_lo.min(o.x_lo),
            x_hi: self.x_hi.max(o.x_hi),
            y_lo: self.y_lo.min(o.y_lo),
            y_hi: self.y_hi.max(o.y_hi),
        }
    }

    /// True if the closed rectangles share a point.
    pub fn overlaps(&self, o: &Rect) -> bool {
        self.x_lo <= o.x_hi && o.x_lo <= self.x_hi && self.y_lo <= o.y_hi && o.y_lo <= self.y_hi
    }

    /// True if `o` lies inside `self`.
    pub fn contains(&self, o: &Rect) -> bool {
        self.x_lo <= o.x_lo && o.x_hi <= self.x_hi && self.y_lo <= o.y_lo && o.y_hi <= self.y_hi
    }

    /// Area, in f64 to avoid overflow.
    pub fn area(&self) -> f64 {
        (f64::from(self.x_hi) - f64::from(self.x_lo))
            * (f64::from(self.y_hi) - f64::from(self.y_lo))
    }

    /// Half the perimeter (the R* "margin").
    pub fn margin(&self) -> f64 {
        (f64::from(self.x_hi) - f64::from(self.x_lo))
            + (f64::from(self.y_hi) - f64::from(self.y_lo))
    }

    /// Area of the intersection (0 if disjoint).
    pub fn overlap_area(&self, o: &Rect) -> f64 {
        let w = f64::from(self.x_hi.min(o.x_hi)) - f64::from(self.x_lo.max(o.x_lo));
        let h = f64::from(self.y_hi.min(o.y_hi)) - f64::from(self.y_lo.max(o.y_lo));
        if w <= 0.0 || h <= 0.0 { 0.0 } else { w * h }
    }

    fn centre(&self, axis: usize) -> f64 {
        if axis == 0 {
            (f64::from(self.x_lo) + f64::from(self.x_hi)) / 2.0
        } else {
            (f64::from(self.y_lo) + f64::from(self.y_hi)) / 2.0
        }
    }

    fn lo(&self, axis: usize) -> f32 {
        if axis == 0 { self.x_lo } else { self.y_lo }
    }

    fn hi(&self, axis: usize) -> f32 {
        if axis == 0 { self.x_hi } else { self.y_hi }
    }
}

/// One node entry (see the module docs for the layout).
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
#[repr(C)]
pub struct Entry {
    /// The entry's rectangle.
    pub rect: Rect,
    /// Payload (leaf) or child page id in the first 8 bytes (branch).
    pub data: Payload,
}

impl Entry {
    /// A branch entry pointing at `child`.
    pub fn branch(rect: Rect, child: PageId) -> Entry {
        let mut data = [0u8; 16];
        data[..8].copy_from_slice(&child.to_le_bytes());
        Entry { rect, data }
    }

    /// The child page of a branch entry.
    pub fn child(&self) -> PageId {
        u64::from_le_bytes(self.data[..8].try_into().unwrap_or([0; 8]))
    }
}

/// A decoded node.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Node {
    pub(crate) level: u32,
    pub(crate) entries: Vec<Entry>,
}

impl Node {
    pub(crate) fn mbr(&self) -> Option<Rect> {
        let mut it = self.entries.iter();
        let first = it.next()?.rect;
        Some(it.fold(first, |a, e| a.union(&e.rect)))
    }

    pub(crate) fn encode(&self) -> PageBuf {
        let mut p = PageBuf::zeroed();
        let bytes: &[u8] = bytemuck::cast_slice(&self.entries);
        p.bytes_mut()[HEADER_SIZE..HEADER_SIZE + bytes.len()].copy_from_slice(bytes);
        let h = PageHeader {
            kind: PageKind::RtreeNode as u8,
            level: self.level as u8,
            flags: 0,
            count: self.entries.len() as u32,
            page_id: 0,
            txn_id: 0,
            crc: 0,
            aux: 0,
        };
        p.bytes_mut()[..HEADER_SIZE].copy_from_slice(bytemuck::bytes_of(&h));
        p
    }
}

/// A validated node's entries, borrowed zero-copy from the page (the map for committed pages).
pub(crate) fn node_entries(src: &impl PageRead, id: PageId, level: u32) -> Result<&[Entry]> {
    let (bytes, h) = src.node(id, PageKind::RtreeNode)?;
    if u32::from(h.level) != level {
        return Err(Error::corrupted(
            id,
            format!(
                "R-tree node at level {} where level {level} was expected",
                h.level
            ),
        ));
    }
    let n = h.count as usize;
    if n > MAX_ENTRIES {
        return Err(Error::corrupted(
            id,
            format!("R-tree node claims {n} entries (at most {MAX_ENTRIES})"),
        ));
    }
    let raw = &bytes[HEADER_SIZE..HEADER_SIZE + n * size_of::<Entry>()];
    // Pages start 4096-aligned in the map and 8-aligned in page buffers, so the cast holds.
    let entries: &[Entry] = bytemuck::try_cast_slice(raw)
        .map_err(|e| Error::corrupted(id, format!("misaligned R-tree page: {e}")))?;
    if let Some(bad) = entries.iter().position(|e| !e.rect.is_valid()) {
        return Err(Error::corrupted(
            id,
            format!("R-tree entry {bad} has an invalid rectangle"),
        ));
    }
    Ok(entries)
}

/// Reads and validates a node into an owned, modifiable copy.
pub(crate) fn read_node(src: &impl PageRead, id: PageId, level: u32) -> Result<Node> {
    Ok(Node {
        level,
        entries: node_entries(src, id, level)?.to_vec(),
    })
}
