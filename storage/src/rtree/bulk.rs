//! Bulk loading: packing a whole level of entries into nodes at once.
//!
//! - **2-D**: Sort-Tile-Recursive (Leutenegger, Lopez, Edgington 1997). With
//!   `P = ceil(n / fill)` nodes, cut the entries sorted by x-centre into `S = ceil(sqrt(P))`
//!   vertical slices of nearly equal size, sort each slice by y-centre and pack it into nodes
//!   of nearly equal size.
//! - **More dimensions**: STR's slices per axis degenerate (`P^(1/D)` is 1 for `D = 31`), so
//!   the entries are cut recursively in two along the axis where their centres spread
//!   widest, each half holding a whole number of nodes, until a run fits one node (a
//!   top-down packing; docs/design.md 8.4).
//!
//! Both cut runs into nearly equal sizes, which keeps every node above the minimum fill (a
//! node holds at least `fill / 2` entries). The node boxes become the next level's entries
//! until one node remains.

use super::search::all_entries;
use super::{Entry, Node, Payload, Rect, capacity, min_fill};
use crate::db::WriteTxn;
use crate::error::{Error, Result};
use crate::format::Root;

/// Entries per node when bulk loading a `dims`-dimensional tree: 90% full, leaving room for
/// later inserts, and never below the minimum fill.
pub fn bulk_fill(dims: usize) -> usize {
    (capacity(dims) * 9 / 10).max(min_fill(dims))
}

/// Entries per node when bulk loading a 2-D tree.
pub const BULK_FILL: usize = super::MAX_ENTRIES * 9 / 10;

/// Splits `n` items into `k` nearly equal consecutive runs.
fn runs(n: usize, k: usize) -> impl Iterator<Item = std::ops::Range<usize>> {
    let k = k.max(1);
    (0..k).map(move |i| (i * n / k)..((i + 1) * n / k))
}

fn str_pack(mut entries: Vec<Entry>, fill: usize) -> Vec<Vec<Entry>> {
    let n = entries.len();
    let nodes = n.div_ceil(fill).max(1);
    let slices = (nodes as f64).sqrt().ceil() as usize;
    entries.sort_by(|a, b| a.rect.centre(0).total_cmp(&b.rect.centre(0)));
    let mut out = Vec::with_capacity(nodes);
    for range in runs(n, slices) {
        let mut slice = entries[range].to_vec();
        slice.sort_by(|a, b| a.rect.centre(1).total_cmp(&b.rect.centre(1)));
        let len = slice.len();
        for r in runs(len, len.div_ceil(fill)) {
            if !r.is_empty() {
                out.push(slice[r].to_vec());
            }
        }
    }
    out
}

/// Recursive bisection along the widest spread of centres (see the module docs).
fn bisect_pack(entries: Vec<Entry>, fill: usize, out: &mut Vec<Vec<Entry>>) {
    let nodes = entries.len().div_ceil(fill).max(1);
    if nodes == 1 {
        if !entries.is_empty() {
            out.push(entries);
        }
        return;
    }
    let dims = entries[0].rect.dims();
    let spread = |d: usize| {
        let (lo, hi) = entries
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), e| {
                let c = e.rect.centre(d);
                (a.min(c), b.max(c))
            });
        hi - lo
    };
    let axis = (0..dims)
        .max_by(|&a, &b| spread(a).total_cmp(&spread(b)))
        .unwrap_or(0);
    let mut entries = entries;
    entries.sort_by(|a, b| a.rect.centre(axis).total_cmp(&b.rect.centre(axis)));
    // The left part holds half the nodes, in proportion, so every run stays nearly equal.
    let left = entries.len() * (nodes / 2) / nodes;
    let right = entries.split_off(left);
    bisect_pack(entries, fill, out);
    bisect_pack(right, fill, out);
}

fn pack(entries: Vec<Entry>, dims: usize) -> Vec<Vec<Entry>> {
    let fill = bulk_fill(dims);
    if dims <= 2 {
        return str_pack(entries, fill);
    }
    let mut out = Vec::with_capacity(entries.len().div_ceil(fill));
    bisect_pack(entries, fill, &mut out);
    out
}

impl WriteTxn {
    /// Replaces the whole tree by a packed tree of `entries` (the old pages are freed). The
    /// tree takes the entries' dimension, which they must all share.
    pub fn rtree_bulk_load(&mut self, entries: Vec<(Rect, Payload)>) -> Result<()> {
        if let Some(bad) = entries.iter().position(|(r, _)| !r.is_valid()) {
            return Err(Error::InvalidArgument(format!(
                "box {bad} is not finite and ordered"
            )));
        }
        let dims = entries.first().map_or(self.tree_dims(), |(r, _)| r.dims());
        if let Some(bad) = entries.iter().position(|(r, _)| r.dims() != dims) {
            return Err(Error::InvalidArgument(format!(
                "box {bad} has {} dimensions where the first has {dims}",
                entries[bad].0.dims()
            )));
        }
        let old = self.meta.rtree;
        self.free_subtree(old)?;
        let count = entries.len() as u64;
        self.meta.rtree = Root::default();
        self.meta.rtree_count = count;
        self.meta.rtree_dims = dims as u32;
        if entries.is_empty() {
            return Ok(());
        }
        let mut level_entries: Vec<Entry> = entries
            .into_iter()
            .map(|(rect, data)| Entry { rect, data })
            .collect();
        let mut level = 0u32;
        loop {
            let groups = pack(level_entries, dims);
            let mut next = Vec::with_capacity(groups.len());
            for g in groups {
                let node = Node { level, entries: g };
                let mbr = node
                    .mbr()
                    .ok_or_else(|| Error::InvalidArgument("empty bulk-load group".into()))?;
                let id = self.alloc();
                self.put(id, node.encode(dims));
                next.push(Entry::branch(mbr, id));
            }
            if next.len() == 1 {
                self.meta.rtree = Root {
                    page: next[0].child(),
                    crc: 0,
                    height: level,
                };
                return Ok(());
            }
            level_entries = next;
            level += 1;
        }
    }

    /// Inserts many entries: one by one when the batch is small next to the tree (each insert
    /// touches O(log N) pages), otherwise by rebuilding everything with a bulk load.
    pub fn rtree_insert_many(&mut self, batch: Vec<(Rect, Payload)>) -> Result<()> {
        if (batch.len() as u64) < self.meta.rtree_count / 2 || batch.len() < 64 {
            for (r, p) in batch {
                self.rtree_insert(r, p)?;
            }
            return Ok(());
        }
        for (r, _) in &batch {
            self.check_box(r)?;
        }
        let mut all: Vec<(Rect, Payload)> = all_entries(self, self.meta.rtree, self.tree_dims())?
            .into_iter()
            .map(|e| (e.rect, e.data))
            .collect();
        all.extend(batch);
        self.rtree_bulk_load(all)
    }
}
