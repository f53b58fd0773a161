//! Sort-Tile-Recursive bulk loading (Leutenegger, Lopez, Edgington 1997).
//!
//! Each level: with `P = ceil(n / fill)` nodes, cut the entries sorted by x-centre into
//! `S = ceil(sqrt(P))` vertical slices of nearly equal size, sort each slice by y-centre and
//! pack it into nodes of nearly equal size. Equal sizes keep every node above the minimum fill
//! (a slice holds at least fill/2 entries). The node MBRs become the next level's entries
//! until one node remains.

use super::search::all_entries;
use super::{Entry, MAX_ENTRIES, Node, Payload, Rect};
use crate::db::WriteTxn;
use crate::error::{Error, Result};
use crate::format::Root;

/// Entries per node when bulk loading: 90% full, leaving room for later inserts.
pub const BULK_FILL: usize = MAX_ENTRIES * 9 / 10;

/// Splits `n` items into `k` nearly equal consecutive runs.
fn runs(n: usize, k: usize) -> impl Iterator<Item = std::ops::Range<usize>> {
    let k = k.max(1);
    (0..k).map(move |i| (i * n / k)..((i + 1) * n / k))
}

fn pack(mut entries: Vec<Entry>) -> Vec<Vec<Entry>> {
    let n = entries.len();
    let nodes = n.div_ceil(BULK_FILL).max(1);
    let slices = (nodes as f64).sqrt().ceil() as usize;
    entries.sort_by(|a, b| a.rect.centre(0).total_cmp(&b.rect.centre(0)));
    let mut out = Vec::with_capacity(nodes);
    for range in runs(n, slices) {
        let mut slice = entries[range].to_vec();
        slice.sort_by(|a, b| a.rect.centre(1).total_cmp(&b.rect.centre(1)));
        let len = slice.len();
        for r in runs(len, len.div_ceil(BULK_FILL)) {
            if !r.is_empty() {
                out.push(slice[r].to_vec());
            }
        }
    }
    out
}

impl WriteTxn {
    /// Replaces the whole tree by an STR-packed tree of `entries` (the old pages are freed).
    pub fn rtree_bulk_load(&mut self, entries: Vec<(Rect, Payload)>) -> Result<()> {
        if let Some(bad) = entries.iter().position(|(r, _)| !r.is_valid()) {
            return Err(Error::InvalidArgument(format!(
                "rectangle {bad} is not finite and ordered"
            )));
        }
        let old = self.meta.rtree;
        self.free_subtree(old)?;
        let count = entries.len() as u64;
        self.meta.rtree = Root::default();
        self.meta.rtree_count = count;
        if entries.is_empty() {
            return Ok(());
        }
        let mut level_entries: Vec<Entry> = entries
            .into_iter()
            .map(|(rect, data)| Entry { rect, data })
            .collect();
        let mut level = 0u32;
        loop {
            let groups = pack(level_entries);
            let mut next = Vec::with_capacity(groups.len());
            for g in groups {
                let node = Node { level, entries: g };
                let mbr = node
                    .mbr()
                    .ok_or_else(|| Error::InvalidArgument("empty STR group".into()))?;
                let id = self.alloc();
                self.put(id, node.encode());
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
    /// touches O(log N) pages), otherwise by rebuilding everything with STR.
    pub fn rtree_insert_many(&mut self, batch: Vec<(Rect, Payload)>) -> Result<()> {
        if (batch.len() as u64) < self.meta.rtree_count / 2 || batch.len() < 64 {
            for (r, p) in batch {
                self.rtree_insert(r, p)?;
            }
            return Ok(());
        }
        let mut all: Vec<(Rect, Payload)> = all_entries(self, self.meta.rtree)?
            .into_iter()
            .map(|e| (e.rect, e.data))
            .collect();
        all.extend(batch);
        self.rtree_bulk_load(all)
    }
}
