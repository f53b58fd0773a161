//! R*-tree insertion on copy-on-write pages: one root-to-leaf path is copied per insert, so an
//! insert touches O(height) = O(log N) pages.

use super::split::rstar_split;
use super::{Entry, MAX_DIMS, Node, Payload, Rect, capacity, dims_of, read_node};
use crate::db::WriteTxn;
use crate::error::{Error, PageId, Result};
use crate::format::Root;
use crate::page::PageKind;

/// Candidates examined for the overlap criterion at the level above the leaves (R* uses 32).
const OVERLAP_CANDIDATES: usize = 32;

fn enlargement(r: &Rect, add: &Rect) -> f64 {
    r.union(add).area() - r.area()
}

/// R* ChooseSubtree: above the leaves, least overlap enlargement among the children with the
/// least area enlargement; higher up, least area enlargement (ties: smaller area). A child that
/// already contains the rectangle wins outright (the smallest such).
pub(crate) fn choose_subtree(node: &Node, r: &Rect) -> usize {
    let containing = node
        .entries
        .iter()
        .enumerate()
        .filter(|(_, e)| e.rect.contains(r))
        .min_by(|a, b| a.1.rect.area().total_cmp(&b.1.rect.area()));
    if let Some((i, _)) = containing {
        return i;
    }
    // (area enlargement, area) of each child, computed once.
    let keys: Vec<(f64, f64)> = node
        .entries
        .iter()
        .map(|e| (enlargement(&e.rect, r), e.rect.area()))
        .collect();
    let mut order: Vec<usize> = (0..node.entries.len()).collect();
    order.sort_by(|&a, &b| {
        keys[a]
            .0
            .total_cmp(&keys[b].0)
            .then(keys[a].1.total_cmp(&keys[b].1))
    });
    if node.level != 1 {
        return order[0];
    }
    let overlap_growth = |i: usize| {
        let grown = node.entries[i].rect.union(r);
        node.entries
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .map(|(_, e)| grown.overlap_area(&e.rect) - node.entries[i].rect.overlap_area(&e.rect))
            .sum::<f64>()
    };
    let mut best = order[0];
    let mut best_key = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
    for &i in order.iter().take(OVERLAP_CANDIDATES) {
        let key = (overlap_growth(i), keys[i].0, keys[i].1);
        if key < best_key {
            best_key = key;
            best = i;
        }
    }
    best
}

pub(crate) struct Inserted {
    pub(crate) page: PageId,
    pub(crate) mbr: Rect,
    pub(crate) split: Option<(Rect, PageId)>,
}

impl WriteTxn {
    /// The dimension of this transaction's tree.
    pub(crate) fn tree_dims(&self) -> usize {
        dims_of(self.meta.rtree_dims)
    }

    /// Writes `node` to `id` (a page this transaction owns), splitting it if overfull.
    pub(crate) fn write_rnode(&mut self, id: PageId, node: Node) -> Result<Inserted> {
        let level = node.level;
        let dims = self.tree_dims();
        if node.entries.len() <= capacity(dims) {
            let mbr = node
                .mbr()
                .ok_or_else(|| Error::corrupted(id, "writing an empty R-tree node"))?;
            self.put(id, node.encode(dims));
            return Ok(Inserted {
                page: id,
                mbr,
                split: None,
            });
        }
        let (a, b) = rstar_split(node.entries, dims);
        let (na, nb) = (Node { level, entries: a }, Node { level, entries: b });
        let (ma, mb) = (na.mbr(), nb.mbr());
        let (Some(ma), Some(mb)) = (ma, mb) else {
            return Err(Error::corrupted(id, "R* split produced an empty group"));
        };
        self.put(id, na.encode(dims));
        let bid = self.alloc();
        self.put(bid, nb.encode(dims));
        Ok(Inserted {
            page: id,
            mbr: ma,
            split: Some((mb, bid)),
        })
    }

    /// Inserts `entry` into a node at `target` level of the subtree rooted at `page`.
    pub(crate) fn insert_at(
        &mut self,
        page: PageId,
        level: u32,
        entry: Entry,
        target: u32,
    ) -> Result<Inserted> {
        let mut node = read_node(self, page, level, self.tree_dims())?;
        if level == target {
            node.entries.push(entry);
        } else {
            if node.entries.is_empty() {
                return Err(Error::corrupted(page, "empty R-tree branch"));
            }
            let i = choose_subtree(&node, &entry.rect);
            let child = node.entries[i].child();
            let c = self.insert_at(child, level - 1, entry, target)?;
            node.entries[i] = Entry::branch(c.mbr.clone(), c.page);
            if let Some((r, p)) = c.split {
                node.entries.push(Entry::branch(r, p));
            }
        }
        let (id, _) = self.cow(page, PageKind::RtreeNode)?;
        self.write_rnode(id, node)
    }

    /// Inserts an entry at `target` level of the whole tree, growing a new root on a root split.
    pub(crate) fn insert_entry(&mut self, entry: Entry, target: u32) -> Result<()> {
        let root = self.meta.rtree;
        if root.page == 0 {
            if target != 0 {
                return Err(Error::InvalidArgument(
                    "branch entry inserted into an empty tree".into(),
                ));
            }
            // An empty tree takes the dimension of its first entry.
            let dims = entry.rect.dims();
            self.meta.rtree_dims = dims as u32;
            let id = self.alloc();
            self.put(
                id,
                Node {
                    level: 0,
                    entries: vec![entry],
                }
                .encode(dims),
            );
            self.meta.rtree = Root {
                page: id,
                crc: 0,
                height: 0,
            };
            return Ok(());
        }
        let r = self.insert_at(root.page, root.height, entry, target)?;
        let mut root = Root {
            page: r.page,
            crc: 0,
            height: root.height,
        };
        if let Some((srect, sid)) = r.split {
            let id = self.alloc();
            let level = root.height + 1;
            self.put(
                id,
                Node {
                    level,
                    entries: vec![Entry::branch(r.mbr, r.page), Entry::branch(srect, sid)],
                }
                .encode(self.tree_dims()),
            );
            root = Root {
                page: id,
                crc: 0,
                height: level,
            };
        }
        self.meta.rtree = root;
        Ok(())
    }

    /// Inserts one box with its payload. An empty tree takes the box's dimension; a
    /// non-empty one accepts only boxes of its own.
    pub fn rtree_insert(&mut self, rect: Rect, payload: Payload) -> Result<()> {
        self.check_box(&rect)?;
        self.insert_entry(
            Entry {
                rect,
                data: payload,
            },
            0,
        )?;
        self.meta.rtree_count += 1;
        Ok(())
    }

    /// An error unless `rect` is valid and fits the tree (any dimension up to [`MAX_DIMS`]
    /// while the tree is empty).
    pub(crate) fn check_box(&self, rect: &Rect) -> Result<()> {
        if !rect.is_valid() {
            return Err(Error::InvalidArgument(format!(
                "R-tree boxes must have 1 to {MAX_DIMS} finite dimensions with lo <= hi"
            )));
        }
        if self.meta.rtree.page != 0 && rect.dims() != self.tree_dims() {
            return Err(Error::InvalidArgument(format!(
                "a {}-dimensional box in a {}-dimensional R-tree",
                rect.dims(),
                self.tree_dims()
            )));
        }
        Ok(())
    }
}
