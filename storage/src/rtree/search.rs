//! R-tree queries: range search, best-first traversal, and the zero-copy node view a caller's
//! own traversal reads (the matching engine interleaves the tree with its own queue).

use super::{Entry, MAX_HEIGHT, Payload, Rect, RectRef, child_of, dims_of, entry_size, node_ref};
use crate::db::{PageRead, ReadTxn, WriteTxn};
use crate::error::{Error, PageId, Result};
use crate::format::Root;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Which entries a range search returns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Query {
    /// Entries whose box shares a point with the query.
    Overlaps,
    /// Entries whose box lies inside the query.
    ContainedIn,
    /// Entries whose box contains the query.
    Contains,
}

/// A validated R-tree node borrowed from its page: the entries' boxes and payloads, zero-copy.
#[derive(Debug, Clone, Copy)]
pub struct NodeRef<'a> {
    raw: &'a [u8],
    floats: &'a [f32],
    dims: usize,
    level: u32,
}

impl<'a> NodeRef<'a> {
    pub(crate) fn new(raw: &'a [u8], dims: usize, level: u32, id: PageId) -> Result<NodeRef<'a>> {
        // Pages are 4096-aligned in the map and 8-aligned in page buffers, and entries are a
        // multiple of 8 bytes, so the cast holds.
        let floats: &[f32] = bytemuck::try_cast_slice(raw)
            .map_err(|e| Error::corrupted(id, format!("misaligned R-tree page: {e}")))?;
        Ok(NodeRef {
            raw,
            floats,
            dims,
            level,
        })
    }

    /// Entries in the node.
    pub fn len(&self) -> usize {
        self.raw.len() / entry_size(self.dims)
    }

    /// True if the node holds no entry (only an empty tree's root can be empty).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The node's level: 0 for a leaf.
    pub fn level(&self) -> u32 {
        self.level
    }

    /// Entry `i`'s box.
    pub fn rect(&self, i: usize) -> RectRef<'a> {
        let stride = entry_size(self.dims) / 4;
        RectRef(&self.floats[i * stride..i * stride + 2 * self.dims])
    }

    /// Entry `i`'s payload (a leaf's; in a branch it holds the child page).
    pub fn payload(&self, i: usize) -> &'a Payload {
        let es = entry_size(self.dims);
        let at = i * es + 8 * self.dims;
        self.raw[at..at + 16].try_into().unwrap_or(&[0; 16])
    }

    /// Entry `i`'s child page (branch nodes).
    pub fn child(&self, i: usize) -> PageId {
        child_of(self.payload(i))
    }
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
    dims: usize,
    q: &Rect,
    mode: Query,
) -> Result<Vec<(Rect, Payload)>> {
    let mut out = Vec::new();
    if root.page == 0 {
        return Ok(out);
    }
    check_root(root)?;
    if q.dims() != dims {
        return Err(Error::InvalidArgument(format!(
            "a {}-dimensional query on a {dims}-dimensional R-tree",
            q.dims()
        )));
    }
    let mut stack: Vec<(PageId, u32)> = vec![(root.page, root.height)];
    while let Some((page, level)) = stack.pop() {
        let node = node_ref(src, page, level, dims)?;
        for i in 0..node.len() {
            let r = node.rect(i).to_rect();
            // A subtree can hold a match only if its box overlaps (or contains) the query.
            let descend = match mode {
                Query::Overlaps | Query::ContainedIn => r.overlaps(q),
                Query::Contains => r.contains(q),
            };
            if !descend {
                continue;
            }
            if level == 0 {
                let hit = match mode {
                    Query::Overlaps => true,
                    Query::ContainedIn => q.contains(&r),
                    Query::Contains => r.contains(q),
                };
                if hit {
                    out.push((r, *node.payload(i)));
                }
            } else {
                stack.push((node.child(i), level - 1));
            }
        }
    }
    Ok(out)
}

/// Every leaf entry (for checks and rebuilds).
pub(crate) fn all_entries(src: &impl PageRead, root: Root, dims: usize) -> Result<Vec<Entry>> {
    let mut out = Vec::new();
    if root.page == 0 {
        return Ok(out);
    }
    check_root(root)?;
    let mut stack = vec![(root.page, root.height)];
    while let Some((page, level)) = stack.pop() {
        let node = node_ref(src, page, level, dims)?;
        for i in 0..node.len() {
            if level == 0 {
                out.push(Entry {
                    rect: node.rect(i).to_rect(),
                    data: *node.payload(i),
                });
            } else {
                stack.push((node.child(i), level - 1));
            }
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
/// `node_score(box)` must be a lower bound of `entry_score` for every entry below a node
/// (that is what makes the order exact); both may return `None` to prune. The tree pops the
/// lowest-scored item first, so a search can stop as soon as the next score cannot beat the
/// k-th answer.
pub struct BestFirst<'a, R, N, E> {
    src: &'a R,
    dims: usize,
    heap: BinaryHeap<Scored>,
    seq: u64,
    node_score: N,
    entry_score: E,
    /// Nodes read so far.
    pub nodes_visited: u64,
}

impl<'a, R, N, E> BestFirst<'a, R, N, E>
where
    R: PageRead,
    N: FnMut(RectRef<'_>) -> Option<f64>,
    E: FnMut(RectRef<'_>, &Payload) -> Option<f64>,
{
    fn new(src: &'a R, root: Root, dims: usize, node_score: N, entry_score: E) -> Result<Self> {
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
            dims,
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

impl<R, N, E> Iterator for BestFirst<'_, R, N, E>
where
    R: PageRead,
    N: FnMut(RectRef<'_>) -> Option<f64>,
    E: FnMut(RectRef<'_>, &Payload) -> Option<f64>,
{
    type Item = Result<(f64, Rect, Payload)>;

    fn next(&mut self) -> Option<Self::Item> {
        while let Some(Scored(score, _, item)) = self.heap.pop() {
            match item {
                Item::Entry(r, p) => return Some(Ok((score, r, p))),
                Item::Node(page, level) => {
                    self.nodes_visited += 1;
                    let node = match node_ref(self.src, page, level, self.dims) {
                        Ok(n) => n,
                        Err(e) => return Some(Err(e)),
                    };
                    for i in 0..node.len() {
                        let (s, item) = if level == 0 {
                            (
                                (self.entry_score)(node.rect(i), node.payload(i)),
                                Item::Entry(node.rect(i).to_rect(), *node.payload(i)),
                            )
                        } else {
                            (
                                (self.node_score)(node.rect(i)),
                                Item::Node(node.child(i), level - 1),
                            )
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
    /// Dimensions of its boxes.
    pub dims: usize,
    /// Nodes, leaves included.
    pub nodes: u64,
    /// Leaf nodes.
    pub leaves: u64,
    /// Leaf entries.
    pub entries: u64,
    /// Mean entries per node over the node capacity, in [0, 1] (0 when empty).
    pub fill: f64,
}

fn shape(src: &impl PageRead, root: Root, dims: usize) -> Result<TreeShape> {
    let mut s = TreeShape {
        height: root.height,
        dims,
        ..TreeShape::default()
    };
    if root.page == 0 {
        return Ok(s);
    }
    check_root(root)?;
    let mut slots = 0u64;
    let mut stack: Vec<(PageId, u32)> = vec![(root.page, root.height)];
    while let Some((page, level)) = stack.pop() {
        let node = node_ref(src, page, level, dims)?;
        s.nodes += 1;
        slots += node.len() as u64;
        if level == 0 {
            s.leaves += 1;
            s.entries += node.len() as u64;
        } else {
            stack.extend((0..node.len()).map(|i| (node.child(i), level - 1)));
        }
    }
    s.fill = slots as f64 / (s.nodes as f64 * super::capacity(dims) as f64);
    Ok(s)
}

macro_rules! queries {
    ($t:ty) => {
        impl $t {
            /// Leaf entries matching `q` under `mode` (`q` must have the tree's dimension).
            pub fn rtree_search(&self, q: &Rect, mode: Query) -> Result<Vec<(Rect, Payload)>> {
                search(self, self.rtree_root(), self.rtree_dims(), q, mode)
            }

            /// Best-first traversal by caller-supplied scores (see [`BestFirst`]).
            pub fn rtree_best_first<N, E>(
                &self,
                node_score: N,
                entry_score: E,
            ) -> Result<BestFirst<'_, Self, N, E>>
            where
                N: FnMut(RectRef<'_>) -> Option<f64>,
                E: FnMut(RectRef<'_>, &Payload) -> Option<f64>,
            {
                BestFirst::new(
                    self,
                    self.rtree_root(),
                    self.rtree_dims(),
                    node_score,
                    entry_score,
                )
            }

            /// Number of entries in the tree.
            pub fn rtree_len(&self) -> u64 {
                self.rtree_count()
            }

            /// The tree's shape: height, nodes, leaves and how full they are.
            pub fn rtree_shape(&self) -> Result<TreeShape> {
                shape(self, self.rtree_root(), self.rtree_dims())
            }

            /// The dimension of the tree's boxes (2 until a first entry of another dimension
            /// goes into an empty tree).
            pub fn rtree_dims(&self) -> usize {
                dims_of(self.rtree_meta_dims())
            }

            /// The root page and height, for a caller's own traversal with
            /// [`Self::rtree_node`] (page 0: the tree is empty).
            pub fn rtree_root(&self) -> Root {
                self.rtree_meta_root()
            }

            /// Node `page` at `level` of the tree, validated, borrowed zero-copy.
            pub fn rtree_node(&self, page: PageId, level: u32) -> Result<NodeRef<'_>> {
                node_ref(self, page, level, self.rtree_dims())
            }
        }
    };
}

impl ReadTxn {
    fn rtree_meta_root(&self) -> Root {
        self.meta().rtree
    }
    fn rtree_meta_dims(&self) -> u32 {
        self.meta().rtree_dims
    }
    fn rtree_count(&self) -> u64 {
        self.meta().rtree_count
    }
}

impl WriteTxn {
    fn rtree_meta_root(&self) -> Root {
        self.meta.rtree
    }
    fn rtree_meta_dims(&self) -> u32 {
        self.meta.rtree_dims
    }
    fn rtree_count(&self) -> u64 {
        self.meta.rtree_count
    }
}

queries!(ReadTxn);
queries!(WriteTxn);
