//! The storage R-tree as the index plan's top level (docs/design.md 9.10): its nodes enter
//! the plan's queue bounded by the query's projected envelope, so the superblocks a search
//! ever bounds in full are those whose key can still beat the k-th match.

use crate::database::family::Family;
use crate::database::motion_index::{payload_parts, space_byte, tree_dims};
use crate::error::Error;
use crate::features::{FeatureMatrix, FeatureSpace};
use crate::matching::distance::col_range;
use crate::matching::index::TopLevel;
use crate::matching::index_keys::{self, FamilyQuery, TAIL_BLOCK};
use crate::matching::prepare::Selection;
use crate::matching::rows::Failure;
use crate::matching::scan::{Ctx, Item, LEAF, NODE, deflate};
use crate::matching::segment::SUPER_SEGMENTS;
use crate::matching::{Measure, Spec, lengths};
use crate::model::motion::FrameRange;
use crate::search::targets::TargetSet;
use mocapdb_storage::ReadTxn;
use std::collections::HashMap;

/// A scope smaller than this share of the tree's entries takes the linear pass instead: a
/// traversal costs about the same whatever the scope, and would mostly meet other motions.
pub const MIN_SCOPE_SHARE: f64 = 1.0 / 8.0;

/// The R-tree top level of one search.
pub(crate) struct TreeTop<'a> {
    txn: &'a ReadTxn,
    families: Vec<FamilyQuery>,
    by_record: &'a HashMap<u64, u32>,
    keyed: Vec<bool>,
    space: u8,
    m: usize,
    failure: &'a Failure,
}

impl<'a> TreeTop<'a> {
    /// The top level for a search of `set` by the query `range` of `matrix` (the query
    /// motion's features, unweighted) under `sel` and `spec`, or `None` where the tree
    /// cannot serve: another dimension than this build's keys, LCSS (whose keys bound
    /// nothing yet), no keyed family in scope, or a scope too small a share of the tree.
    pub(crate) fn new(
        set: &'a TargetSet,
        matrix: &FeatureMatrix,
        range: FrameRange,
        sel: &Selection,
        spec: &Spec,
        space: FeatureSpace,
    ) -> Option<TreeTop<'a>> {
        let txn = set.txn.as_ref();
        let entries = txn.rtree_len();
        if entries == 0 || txn.rtree_dims() != tree_dims() {
            return None;
        }
        if matches!(spec.measure, Measure::Lcss(..)) {
            return None;
        }
        let keyed: Vec<bool> = set.targets.iter().map(|t| t.keyed.is_some()).collect();
        let scope_supers: u64 = set
            .targets
            .iter()
            .filter(|t| t.keyed.is_some())
            .map(|t| index_keys::superblocks(t.rows.rows().frames(), set.m) as u64)
            .sum();
        if scope_supers == 0 || (scope_supers as f64) < MIN_SCOPE_SHARE * entries as f64 {
            return None;
        }
        let blocks = block_rows(range.len(), spec, set.m)?;
        let weights: HashMap<&str, f32> = sel
            .names
            .iter()
            .zip(&sel.scales)
            .map(|(n, s)| (n.as_str(), s * s))
            .collect();
        let families: Vec<FamilyQuery> = set
            .families
            .iter()
            .map(|f| family_query(f, matrix, range, &blocks, &weights))
            .filter(|q| !q.is_blind())
            .collect();
        if families.is_empty() {
            return None;
        }
        Some(TreeTop {
            txn,
            families,
            by_record: &set.by_record,
            keyed,
            space: space_byte(space),
            m: set.m,
            failure: &set.failure,
        })
    }
}

/// For each block of `m` window frames over the frames every searched length has (the
/// first `L_min`), the query rows its LB_Keogh envelope can reach under any length, and the
/// block's frame count. `None` if no length has an admissible path.
fn block_rows(n: usize, spec: &Spec, m: usize) -> Option<Vec<(usize, usize, f64)>> {
    let lens = lengths(n, spec.measure, spec.stretch);
    let r = match spec.measure {
        Measure::Euclid => 0,
        Measure::Dtw(b) | Measure::Lcss(b, _) => b.radius(n),
    };
    let first = *lens.start();
    // Lengths whose envelope is empty somewhere admit no window: the plan drops them too.
    let live: Vec<usize> = lens
        .filter(|&l| (0..l).all(|j| col_range(j, n, l, r).is_some()))
        .collect();
    if live.is_empty() {
        return None;
    }
    let m = m.max(1);
    let blocks = first.div_ceil(m).min(TAIL_BLOCK + 1);
    Some(
        (0..blocks)
            .map(|b| {
                let (a, e) = (b * m, ((b + 1) * m).min(first));
                let (mut lo, mut hi) = (usize::MAX, 0);
                for j in a..e {
                    for &l in &live {
                        if let Some((x, y)) = col_range(j, n, l, r) {
                            lo = lo.min(x);
                            hi = hi.max(y);
                        }
                    }
                }
                (lo.min(hi), hi, (e - a) as f64)
            })
            .collect(),
    )
}

/// A family's bound data: the query's unweighted rows over the family's columns (by name;
/// NaN where the query motion lacks one) and the query's weight of each.
fn family_query(
    f: &Family,
    matrix: &FeatureMatrix,
    range: FrameRange,
    blocks: &[(usize, usize, f64)],
    weights: &HashMap<&str, f32>,
) -> FamilyQuery {
    let width = f.columns.len();
    let n = range.len();
    let by_name: HashMap<&str, usize> = matrix
        .columns()
        .iter()
        .enumerate()
        .map(|(i, c)| (c.name.as_str(), i))
        .collect();
    let mut q = vec![f32::NAN; n * width];
    let mut w = vec![0.0f32; width];
    for (k, name) in f.columns.iter().enumerate() {
        w[k] = weights.get(name.as_str()).copied().unwrap_or(0.0);
        if let Some(&c) = by_name.get(name.as_str()) {
            for (t, &v) in matrix.column(c)[range.start..range.end].iter().enumerate() {
                q[t * width + k] = v;
            }
        }
    }
    FamilyQuery::new(f.id, &f.projection, &q, width, blocks, &w)
}

/// An item's page: `target` holds the high half, `start` the low one.
fn node_item(page: u64, level: u32, lb: f64) -> Item {
    Item {
        lb,
        rank: 0,
        target: (page >> 32) as u32,
        start: page as u32,
        len: level,
        stage: NODE,
    }
}

impl TopLevel for TreeTop<'_> {
    fn covers(&self, t: usize) -> bool {
        self.keyed.get(t).copied().unwrap_or(false)
    }

    fn roots(&self) -> Vec<Item> {
        let root = self.txn.rtree_root();
        if root.page == 0 {
            return Vec::new();
        }
        vec![node_item(root.page, root.height, 0.0)]
    }

    fn expand(&self, ctx: &Ctx<'_>, it: &Item) -> Vec<Item> {
        let page = (u64::from(it.target) << 32) | u64::from(it.start);
        let node = match self.txn.rtree_node(page, it.len) {
            Ok(n) => n,
            Err(e) => {
                self.failure.fail(Error::Storage(e));
                return Vec::new();
            }
        };
        let mut out = Vec::with_capacity(node.len());
        for i in 0..node.len() {
            let Some(b) = index_keys::bound_sq(&self.families, node.rect(i).bounds()) else {
                continue;
            };
            let lb = deflate(b.sqrt() * (1.0 - 1e-4)).max(it.lb);
            if lb > ctx.within_d {
                continue;
            }
            if it.len > 0 {
                out.push(node_item(node.child(i), it.len - 1, lb));
                continue;
            }
            let (record, h, space) = payload_parts(node.payload(i));
            if space != self.space {
                continue;
            }
            let Some(&t) = self.by_record.get(&record) else {
                continue;
            };
            // Targets come in name order, so a target's index is its rank.
            out.push(Item {
                lb,
                rank: t,
                target: t,
                start: (h as usize * SUPER_SEGMENTS * self.m) as u32,
                len: 0,
                stage: LEAF,
            });
        }
        out
    }
}
