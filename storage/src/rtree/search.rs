//! R-tree queries: range search and best-first traversal.

use super::{Entry, MAX_HEIGHT, Payload, Rect, node_entries};
use crate::db::{PageRead, ReadTxn, WriteTxn};
use crate::error::{Error, PageId, Result};
use crate::format::Root;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Which entries a range search returns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Query {
    /// Entries whose rectangle shares a point with the query.
    Overlaps,
    /// Entries whose rectangle lies inside the query.
    ContainedIn,
    /// Entries whose rectangle contains the query.
    Contains,
}

fn check_root(root: Root) -> Result<()> {
    if root.height > MAX_HEIGHT {
        return Err(Error::corrupted(
            root.page,
            format!("R-tree height {} is implausible", root.height),
        ));
    }
    Ok(())
}

pub(crate) fn search(
    src: &impl PageRead,
    root: Root,
    q: &Rect,
    mode: Query,
) -> Result<Vec<(Rect, Payload)>> {
    let mut out = Vec::new();
    if root.page == 0 {
        return Ok(out);
    }
    check_root(root)?;
    let mut stack: Vec<(PageId, u32)> = vec![(root.page, root.height)];
    while let Some((page, level)) = stack.pop() {
        for e in node_entries(src, page, level)? {
            // A subtree can hold a match only if its MBR overlaps (or contains) the query.
            let descend = match mode {
                Query::Overlaps | Query::ContainedIn => e.rect.overlaps(q),
                Query::Contains => e.rect.contains(q),
            };
            if !descend {
                continue;
            }
            if level == 0 {
                let hit = match mode {
                    Query::Overlaps => true,
                    Query::ContainedIn => q.contains(&e.rect),
                    Query::Contains => e.rect.contains(q),
                };
                if hit {
                    out.push((e.rect, e.data));
                }
            } else {
                stack.push((e.child(), level - 1));
            }
        }
    }
    Ok(out)
}

/// Every leaf entry (for checks and rebuilds).
pub(crate) fn all_entries(src: &impl PageRead, root: Root) -> Result<Vec<Entry>> {
    let mut out = Vec::new();
    if root.page == 0 {
        return Ok(out);
    }
    check_root(root)?;
    let mut stack = vec![(root.page, root.height)];
    while let Some((page, level)) = stack.pop() {
        let entries = node_entries(src, page, level)?;
        if level == 0 {
            out.extend_from_slice(entries);
        } else {
            stack.extend(entries.iter().map(|e| (e.child(), level - 1)));
        }
    }
    Ok(out)
}

enum Item {
    Node(PageId, u32),
    Entry(Rect, Payload),
}

struct Scored(f64, u64, Item);

impl PartialEq for Scored {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Scored {}
impl PartialOrd for Scored {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Scored {
    // Min-heap on score; ties by insertion order for determinism.
    fn cmp(&self, o: &Self) -> Ordering {
        o.0.total_cmp(&self.0).then_with(|| o.1.cmp(&self.1))
    }
}

/// Best-first traversal: yields leaf entries in ascending order of a caller-supplied score.
///
/// `node_score(mbr)` must be a lower bound of `entry_score` for every entry below a node
/// (that is what makes the order exact); both may return `None` to prune. The query engine's
/// lower-bound scans use this: the tree pops the lowest-scored item first, so a search can
/// stop as soon as the next score cannot beat the k-th answer.
pub struct BestFirst<'a, R, N, E> {
    src: &'a R,
    heap: BinaryHeap<Scored>,
    seq: u64,
    node_score: N,
    entry_score: E,
    /// Nodes read so far.
    pub nodes_visited: u64,
}

impl<'a, R: PageRead, N: FnMut(&Rect) -> Option<f64>, E: FnMut(&Rect, &Payload) -> Option<f64>>
    BestFirst<'a, R, N, E>
{
    fn new(src: &'a R, root: Root, node_score: N, entry_score: E) -> Result<Self> {
        check_root(root)?;
        let mut heap = BinaryHeap::new();
        if root.page != 0 {
            heap.push(Scored(
                f64::NEG_INFINITY,
                0,
                Item::Node(root.page, root.height),
            ));
        }
        Ok(BestFirst {
            src,
            heap,
            seq: 1,
            node_score,
            entry_score,
            nodes_visited: 0,
        })
    }

    /// The smallest score still queued (what the next entry can at best score).
    pub fn peek_score(&self) -> Option<f64> {
        self.heap.peek().map(|s| s.0)
    }
}

impl<R: PageRead, N: FnMut(&Rect) -> Option<f64>, E: FnMut(&Rect, &Payload) -> Option<f64>> Iterator
    for BestFirst<'_, R, N, E>
{
    type Item = Result<(f64, Rect, Payload)>;

    fn next(&mut self) -> Option<Self::Item> {
        while let Some(Scored(score, _, item)) = self.heap.pop() {
            match item {
                Item::Entry(r, p) => return Some(Ok((score, r, p))),
                Item::Node(page, level) => {
                    self.nodes_visited += 1;
                    let entries = match node_entries(self.src, page, level) {
                        Ok(n) => n,
                        Err(e) => return Some(Err(e)),
                    };
                    for e in entries {
                        let (s, item) = if level == 0 {
                            (
                                (self.entry_score)(&e.rect, &e.data),
                                Item::Entry(e.rect, e.data),
                            )
                        } else {
                            ((self.node_score)(&e.rect), Item::Node(e.child(), level - 1))
                        };
                        if let Some(s) = s {
                            self.seq += 1;
                            self.heap.push(Scored(s, self.seq, item));
                        }
                    }
                }
            }
        }
        None
    }
}

/// The shape of an R-tree (what compaction reports before and after).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TreeShape {
    /// Levels above the leaves (0 for a tree of one leaf; 0 when empty too).
    pub height: u32,
    /// Nodes, leaves included.
    pub nodes: u64,
    /// Leaf nodes.
    pub leaves: u64,
    /// Leaf entries.
    pub entries: u64,
    /// Mean entries per node over the node capacity, in [0, 1] (0 when empty).
    pub fill: f64,
}

fn shape(src: &impl PageRead, root: Root) -> Result<TreeShape> {
    let mut s = TreeShape {
        height: root.height,
        ..TreeShape::default()
    };
    if root.page == 0 {
        return Ok(s);
    }
    check_root(root)?;
    let mut slots = 0u64;
    let mut stack: Vec<(PageId, u32)> = vec![(root.page, root.height)];
    while let Some((page, level)) = stack.pop() {
        let entries = node_entries(src, page, level)?;
        s.nodes += 1;
        slots += entries.len() as u64;
        if level == 0 {
            s.leaves += 1;
            s.entries += entries.len() as u64;
        } else {
            stack.extend(entries.iter().map(|e| (e.child(), level - 1)));
        }
    }
    s.fill = slots as f64 / (s.nodes as f64 * super::MAX_ENTRIES as f64);
    Ok(s)
}

macro_rules! queries {
    ($t:ty, $root:ident) => {
        impl $t {
            /// Leaf entries matching `q` under `mode`.
            pub fn rtree_search(&self, q: &Rect, mode: Query) -> Result<Vec<(Rect, Payload)>> {
                search(self, self.$root(), q, mode)
            }

            /// Best-first traversal by caller-supplied scores (see [`BestFirst`]).
            pub fn rtree_best_first<N, E>(
                &self,
                node_score: N,
                entry_score: E,
            ) -> Result<BestFirst<'_, Self, N, E>>
            where
                N: FnMut(&Rect) -> Option<f64>,
                E: FnMut(&Rect, &Payload) -> Option<f64>,
            {
                BestFirst::new(self, self.$root(), node_score, entry_score)
            }

            /// Number of entries in the tree.
            pub fn rtree_len(&self) -> u64 {
                self.rtree_count()
            }

            /// The tree's shape: height, nodes, leaves and how full they are.
            pub fn rtree_shape(&self) -> Result<TreeShape> {
                shape(self, self.$root())
            }
        }
    };
}

impl ReadTxn {
    fn rtree_root(&self) -> Root {
        self.meta().rtree
    }
    fn rtree_count(&self) -> u64 {
        self.meta().rtree_count
    }
}

impl WriteTxn {
    fn rtree_root(&self) -> Root {
        self.meta.rtree
    }
    fn rtree_count(&self) -> u64 {
        self.meta.rtree_count
    }
}

queries!(ReadTxn, rtree_root);
queries!(WriteTxn, rtree_root);
