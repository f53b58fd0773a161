//! A paged R-tree of `D`-dimensional boxes (R*-tree insertion, bulk loading, condense-tree
//! deletion) on copy-on-write pages. A tree's dimension is fixed when its first entry goes
//! in and is recorded in the meta (`rtree_dims`; 0 in files written before it existed,
//! which read as 2).
//!
//! Node page: the page header (`level`: 0 = leaf; `count`: entries; `aux`: the tree's
//! dimension) and up to [`capacity`]`(D)` entries of `8 D + 16` bytes:
//!
//! ```text
//! offset  size  field
//!      0   8 D  lo_0, hi_0, lo_1, hi_1, ... lo_{D-1}, hi_{D-1}: f32
//!    8 D    16  leaf: the caller's payload; branch: child page id (u64) and 8 zero bytes
//! ```
//!
//! With `D = 2` this is the layout of the first format version byte for byte (127 entries of
//! 32 bytes), so 2-D trees written before read unchanged.
//!
//! Boxes are closed: `[lo_d, hi_d]` in every dimension. Every branch entry's box is exactly
//! the union of its child's entries, every leaf is at depth `height`, and every node but the
//! root holds between [`min_fill`] and [`capacity`] entries (checked by [`crate::check()`]).

mod bulk;
mod delete;
mod insert;
mod search;
mod split;

pub use bulk::{BULK_FILL, bulk_fill};
pub use search::{BestFirst, NodeRef, Query, TreeShape};

use crate::db::PageRead;
use crate::error::{Error, PageId, Result};
use crate::page::{BODY_SIZE, HEADER_SIZE, PageBuf, PageHeader, PageKind};

/// Largest dimension a tree may have.
pub const MAX_DIMS: usize = 64;
/// Entries per node of a 2-D tree: (4096 - 32) / 32.
pub const MAX_ENTRIES: usize = BODY_SIZE / 32;
/// Minimum entries per non-root node of a 2-D tree (40% of the maximum, as R* recommends).
pub const MIN_ENTRIES: usize = MAX_ENTRIES * 2 / 5;
/// Deepest tree accepted when reading.
pub const MAX_HEIGHT: u32 = 24;

/// The opaque fixed-size record a leaf entry carries.
pub type Payload = [u8; 16];

/// Bytes per entry of a `dims`-dimensional tree.
pub const fn entry_size(dims: usize) -> usize {
    8 * dims + 16
}

/// Entries per node of a `dims`-dimensional tree.
pub const fn capacity(dims: usize) -> usize {
    BODY_SIZE / entry_size(dims)
}

/// Minimum entries per non-root node of a `dims`-dimensional tree: 40% of the capacity, as
/// R* recommends, and at least 2 so a split always leaves both halves non-trivial.
pub const fn min_fill(dims: usize) -> usize {
    let m = capacity(dims) * 2 / 5;
    if m < 2 { 2 } else { m }
}

/// The dimension a tree's meta field means: 0, in files written before the field, is 2.
pub(crate) fn dims_of(meta_dims: u32) -> usize {
    if meta_dims == 0 {
        2
    } else {
        meta_dims as usize
    }
}

/// Above this many dimensions, "area" means the margin (the sum of the extents): a volume
/// in many dimensions is 0 as soon as one extent is, and tells boxes apart by nothing else.
const VOLUME_DIMS: usize = 4;

/// A closed axis-aligned box with finite bounds, `lo <= hi` in every dimension.
#[derive(Debug, Clone, PartialEq)]
pub struct Rect {
    /// `lo_0, hi_0, lo_1, hi_1, ...`: the page layout.
    b: Vec<f32>,
}

/// A box borrowed from a page (or from a [`Rect`]): `lo_0, hi_0, lo_1, hi_1, ...`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RectRef<'a>(&'a [f32]);

impl<'a> RectRef<'a> {
    /// Dimensions.
    pub fn dims(&self) -> usize {
        self.0.len() / 2
    }

    /// Lower bound in dimension `d`.
    pub fn lo(&self, d: usize) -> f32 {
        self.0[2 * d]
    }

    /// Upper bound in dimension `d`.
    pub fn hi(&self, d: usize) -> f32 {
        self.0[2 * d + 1]
    }

    /// The bounds, interleaved: `lo_0, hi_0, lo_1, hi_1, ...`.
    pub fn bounds(&self) -> &'a [f32] {
        self.0
    }

    /// An owned copy.
    pub fn to_rect(&self) -> Rect {
        Rect { b: self.0.to_vec() }
    }
}

impl Rect {
    /// A 2-D rectangle `[x_lo, x_hi] x [y_lo, y_hi]`, checked to be finite and ordered.
    pub fn new(x_lo: f32, x_hi: f32, y_lo: f32, y_hi: f32) -> Result<Rect> {
        Rect::from_bounds(&[(x_lo, x_hi), (y_lo, y_hi)])
    }

    /// A box from `(lo, hi)` per dimension, checked: 1 to [`MAX_DIMS`] dimensions, finite,
    /// `lo <= hi`.
    pub fn from_bounds(bounds: &[(f32, f32)]) -> Result<Rect> {
        let r = Rect {
            b: bounds.iter().flat_map(|&(lo, hi)| [lo, hi]).collect(),
        };
        if !r.is_valid() {
            return Err(Error::InvalidArgument(format!(
                "box {bounds:?} is not 1 to {MAX_DIMS} finite, ordered dimensions"
            )));
        }
        Ok(r)
    }

    /// A box from interleaved bounds `lo_0, hi_0, lo_1, hi_1, ...` (the page layout).
    pub fn from_interleaved(b: Vec<f32>) -> Result<Rect> {
        let r = Rect { b };
        if !r.is_valid() {
            return Err(Error::InvalidArgument(
                "box bounds are not 1 to 64 finite, ordered dimensions".into(),
            ));
        }
        Ok(r)
    }

    /// The borrowed view.
    pub fn view(&self) -> RectRef<'_> {
        RectRef(&self.b)
    }

    /// Dimensions.
    pub fn dims(&self) -> usize {
        self.b.len() / 2
    }

    /// Lower bound in dimension `d`.
    pub fn lo(&self, d: usize) -> f32 {
        self.b[2 * d]
    }

    /// Upper bound in dimension `d`.
    pub fn hi(&self, d: usize) -> f32 {
        self.b[2 * d + 1]
    }

    /// The bounds, interleaved: `lo_0, hi_0, lo_1, hi_1, ...`.
    pub fn bounds(&self) -> &[f32] {
        &self.b
    }

    /// True if it has 1 to [`MAX_DIMS`] dimensions, all finite with `lo <= hi`.
    pub fn is_valid(&self) -> bool {
        valid_bounds(&self.b)
    }

    /// Smallest box holding both (of the same dimension).
    pub fn union(&self, o: &Rect) -> Rect {
        let mut b = self.b.clone();
        for d in 0..self.dims().min(o.dims()) {
            b[2 * d] = b[2 * d].min(o.lo(d));
            b[2 * d + 1] = b[2 * d + 1].max(o.hi(d));
        }
        Rect { b }
    }

    /// True if the closed boxes share a point.
    pub fn overlaps(&self, o: &Rect) -> bool {
        (0..self.dims()).all(|d| self.lo(d) <= o.hi(d) && o.lo(d) <= self.hi(d))
    }

    /// True if `o` lies inside `self`.
    pub fn contains(&self, o: &Rect) -> bool {
        (0..self.dims()).all(|d| self.lo(d) <= o.lo(d) && o.hi(d) <= self.hi(d))
    }

    fn extent(&self, d: usize) -> f64 {
        f64::from(self.hi(d)) - f64::from(self.lo(d))
    }

    /// Volume (area in 2-D), in f64 to avoid overflow; the margin above 4 dimensions (see
    /// `VOLUME_DIMS`): what the R* criteria compare.
    pub fn area(&self) -> f64 {
        if self.dims() > VOLUME_DIMS {
            return self.margin();
        }
        (0..self.dims()).map(|d| self.extent(d)).product()
    }

    /// The sum of the extents (half the perimeter in 2-D: the R* "margin").
    pub fn margin(&self) -> f64 {
        (0..self.dims()).map(|d| self.extent(d)).sum()
    }

    /// The [`Rect::area`] of the intersection (0 if disjoint).
    pub fn overlap_area(&self, o: &Rect) -> f64 {
        let volume = self.dims() <= VOLUME_DIMS;
        let mut acc = if volume { 1.0 } else { 0.0 };
        for d in 0..self.dims() {
            let e = f64::from(self.hi(d).min(o.hi(d))) - f64::from(self.lo(d).max(o.lo(d)));
            if e < 0.0 {
                return 0.0;
            }
            if volume {
                acc *= e;
            } else {
                acc += e;
            }
        }
        acc
    }

    fn centre(&self, axis: usize) -> f64 {
        (f64::from(self.lo(axis)) + f64::from(self.hi(axis))) / 2.0
    }
}

fn valid_bounds(b: &[f32]) -> bool {
    let dims = b.len() / 2;
    b.len().is_multiple_of(2)
        && (1..=MAX_DIMS).contains(&dims)
        && b.chunks_exact(2)
            .all(|p| p[0].is_finite() && p[1].is_finite() && p[0] <= p[1])
}

/// One node entry (see the module docs for the layout).
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// The entry's box.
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
        child_of(&self.data)
    }
}

fn child_of(data: &[u8]) -> PageId {
    data.get(..8)
        .and_then(|b| b.try_into().ok())
        .map_or(0, u64::from_le_bytes)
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
        let first = it.next()?.rect.clone();
        Some(it.fold(first, |a, e| a.union(&e.rect)))
    }

    pub(crate) fn encode(&self, dims: usize) -> PageBuf {
        let mut p = PageBuf::zeroed();
        let es = entry_size(dims);
        for (i, e) in self.entries.iter().enumerate() {
            let at = HEADER_SIZE + i * es;
            let raw = &mut p.bytes_mut()[at..at + es];
            raw[..8 * dims].copy_from_slice(bytemuck::cast_slice(&e.rect.b));
            raw[8 * dims..].copy_from_slice(&e.data);
        }
        let h = PageHeader {
            kind: PageKind::RtreeNode as u8,
            level: self.level as u8,
            flags: 0,
            count: self.entries.len() as u32,
            page_id: 0,
            txn_id: 0,
            crc: 0,
            // The first format wrote 0 here for its 2-D trees.
            aux: if dims == 2 { 0 } else { dims as u32 },
        };
        p.bytes_mut()[..HEADER_SIZE].copy_from_slice(bytemuck::bytes_of(&h));
        p
    }
}

/// A validated node, borrowed zero-copy from the page (the map for committed pages): every
/// box finite and ordered, the level and dimension those expected.
pub(crate) fn node_ref(
    src: &impl PageRead,
    id: PageId,
    level: u32,
    dims: usize,
) -> Result<NodeRef<'_>> {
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
    let page_dims = dims_of(h.aux);
    if page_dims != dims {
        return Err(Error::corrupted(
            id,
            format!("R-tree node of {page_dims} dimensions in a tree of {dims}"),
        ));
    }
    let n = h.count as usize;
    let cap = capacity(dims);
    if n > cap {
        return Err(Error::corrupted(
            id,
            format!("R-tree node claims {n} entries (at most {cap})"),
        ));
    }
    let node = NodeRef::new(
        &bytes[HEADER_SIZE..HEADER_SIZE + n * entry_size(dims)],
        dims,
        level,
        id,
    )?;
    if let Some(bad) = (0..n).find(|&i| !valid_bounds(node.rect(i).bounds())) {
        return Err(Error::corrupted(
            id,
            format!("R-tree entry {bad} has an invalid box"),
        ));
    }
    Ok(node)
}

/// Reads and validates a node into an owned, modifiable copy.
pub(crate) fn read_node(src: &impl PageRead, id: PageId, level: u32, dims: usize) -> Result<Node> {
    let n = node_ref(src, id, level, dims)?;
    Ok(Node {
        level,
        entries: (0..n.len())
            .map(|i| Entry {
                rect: n.rect(i).to_rect(),
                data: *n.payload(i),
            })
            .collect(),
    })
}
