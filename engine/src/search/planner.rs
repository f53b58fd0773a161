//! Choosing the plan of a `MATCH` by a cost estimate from catalog statistics.
//!
//! The statistics come from the catalog records alone, no curve read: each motion in scope's
//! frame count and whether MBRs of the space are stored. From them and the query (length `n`,
//! window lengths, band `r`, `k`, the `EXCLUDE` clauses) both plans get a cost in the same
//! unit: one column of one frame compared (the column count multiplies both alike).
//!
//! - `W` windows, `F` frames, `G = F / m` groups of `m`-frame segments, `B = 2 (n / m + 1)`
//!   blocks per group bound; a DTW window costs `n (2r + 1)`, Euclid `n`.
//! - The **depth** `d` is the matches the estimate expects: `k`, or under `WITHIN` at most
//!   [`WITHIN_DEPTH`]. A threshold, not `LIMIT`, then ends the answer (`WITHIN 1 CLOSE LIMIT
//!   1000` asks for every close occurrence), and how many windows lie under it is not in the
//!   catalog; costing `LIMIT 1000` as a thousand matches made every such query a scan.
//! - The **competitive fraction** `c` is the share of windows whose lower bounds cannot rule
//!   them out before the k-th match is known, those that reach the exact distance:
//!   `c = min(1, max(RHO, C k' / W))`, `k' = d (1 + number of EXCLUDE clauses)`, `RHO` =
//!   [`COMPETING_SHARE`], `C` = [`COMPETING_PER_MATCH`]. On the realistic workload
//!   (docs/design.md 9.10) the exact distances hardly depend on the clip's length and grow
//!   with the data, like the near-copies of the clip that a larger library holds: about
//!   `RHO W`. A small scope still computes some per match asked for.
//! - The index **expands** groups near the matches (about half of a segment's worth of
//!   neighbours per window of a match's neighbourhood), and a share of every scope's groups
//!   that the bounds cannot close: `e = min(1, b (0.004 + (k' n / F) (1 + m / n)))`, where
//!   `b = B + (1 - B) min(1, 2 k' n / F)` under DTW (`B` = [`BOXED_OPEN_SHARE`]: a group
//!   opens only if its box bound stays live, but in a crowded scope every group is near a
//!   match) and 1 otherwise.
//! - `scan  = F + W (4 + n) + c W exact`: the envelope, LB_Kim and LB_Keogh on every window,
//!   exact distances on the competitive ones.
//! - `index = [F if the MBRs must be built] + 1.125 G B + e W 2n + c W exact`: superblock and
//!   group bounds, then LB_Keogh and the window's own envelope on the expanded windows.
//!
//! A space that is not indexed in the whole scope (`angles`, whose MBRs are not stored) runs
//! the scan whatever the estimate; `USING INDEX` still builds its MBRs for the query, and the
//! estimate then includes that pass.
//!
//! The index wins when the scope is large next to `k n` (then `e` is tiny), and loses when
//! nearly every window is competitive (a small take, a long query, many exclusions), where
//! its bounds are pure overhead. The constants come from the measurements in
//! docs/design.md 9.9 and 13; the estimate is a guide, and `USING INDEX | SCAN` overrides it.

use crate::database::MotionDb;
use crate::error::Result;
use crate::features::FeatureSpace;
use crate::matching::{Measure, lengths};
use crate::search::listing::Listing;
use crate::search::{Plan, Request};
use mocapdb_storage::ReadTxn;

/// Share of a scope's windows expected to reach the exact distance (`RHO` of the module
/// docs). Exact distances per `LIMIT 10` query on the realistic workload, DTW 10%, 20 clips
/// of 60-240 frames: medians of about 300, 900 and 4,300 at 1 M, 3 M and 10 M frames.
pub const COMPETING_SHARE: f64 = 3e-4;

/// Windows expected to reach the exact distance per match asked for, at least (`C` of the
/// module docs): the floor for scopes too small for [`COMPETING_SHARE`] to hold a match.
pub const COMPETING_PER_MATCH: f64 = 10.0;

/// Under DTW, the share of the groups the segment bounds leave that the box bound (DTW of
/// the query against the segments' MBRs, docs/design.md 9.10) leaves too: on the realistic
/// workload at 1 M frames, 20 queries, the median ratio of expected to opened groups went
/// from 1.01 to 3.33 when the box bound came in.
pub const BOXED_OPEN_SHARE: f64 = 0.3;

/// The most matches the estimate expects of a query with a `WITHIN` threshold (the depth `d`
/// of the module docs), whatever its `LIMIT`. The index stops at the threshold, however deep
/// the answer, while the scan bounds every window: on the realistic workload at 1 M frames
/// (docs/design.md 9.10), one 240-frame clip under `LIMIT 100000` took 0.21 / 0.47 / 4.8 s
/// by the index at `WITHIN` 0.02 / 0.043 / 0.1 (19, 40 and 99 matches) against 16 / 23 /
/// 30 s by the scan, and at `WITHIN 1`, where every window is within and 4,322 matches come
/// back, 913 s against 675 s: a bad guess here costs the index 1.35x at worst, the scan up
/// to 75x.
pub const WITHIN_DEPTH: usize = 10;

/// Catalog statistics and the two plans' estimated costs.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// Motions in scope.
    pub motions: usize,
    /// Their frames.
    pub frames: u64,
    /// Candidate windows (every window length counted).
    pub windows: u64,
    /// Segment groups the index bounds.
    pub groups: u64,
    /// Segment length of the database.
    pub segment_frames: usize,
    /// True if every motion in scope has stored MBRs of the space.
    pub indexed: bool,
    /// Matches expected per clause: `k`, or at most [`WITHIN_DEPTH`] under `WITHIN`.
    pub depth: usize,
    /// Share of windows expected to compete with the k-th match.
    pub competitive: f64,
    /// Share of groups the index is expected to expand.
    pub expanded: f64,
    /// Cost of the scan plan (column-frame comparisons).
    pub scan_cost: f64,
    /// Cost of the index plan.
    pub index_cost: f64,
}

impl Estimate {
    /// The plan `Plan::Auto` runs: the scan when the space is not indexed in the whole scope
    /// (`angles`, or records written before the index), else the cheaper plan.
    pub fn cheaper(&self) -> Plan {
        if self.indexed && self.index_cost < self.scan_cost {
            Plan::Index
        } else {
            Plan::Scan
        }
    }
}

/// The estimate for `req` over motions of the given frame counts (and whether each has
/// stored MBRs), with segments of `m` frames.
pub fn estimate(req: &Request, scope: &[(u64, bool)], m: usize) -> Estimate {
    let n = req.range.len().max(1);
    let lens = lengths(n, req.spec.measure, req.spec.stretch);
    let frames: u64 = scope.iter().map(|s| s.0).sum();
    let mut windows = 0u64;
    let mut groups = 0u64;
    for &(f, _) in scope {
        for l in lens.clone() {
            windows += (f + 1).saturating_sub(l as u64);
        }
        groups += f.saturating_sub(*lens.start() as u64) / m.max(1) as u64 + 1;
    }
    let exact_per_window = match req.spec.measure {
        Measure::Euclid => n as f64,
        Measure::Dtw(b) | Measure::Lcss(b, _) => (n * (2 * b.radius(n) + 1)) as f64,
    };
    let excludes = req.exclude_areas.len() + req.exclude_clips.len();
    let depth = match req.spec.within {
        Some(_) => req.spec.k.clamp(1, WITHIN_DEPTH),
        None => req.spec.k.max(1),
    };
    let k = (depth * (1 + excludes)) as f64;
    let (nf, mf, w, f) = (
        n as f64,
        m.max(1) as f64,
        windows as f64,
        frames.max(1) as f64,
    );
    let competitive = COMPETING_SHARE
        .max(COMPETING_PER_MATCH * k / w.max(1.0))
        .min(1.0);
    // Near-copies a crowded scope is made of open whatever their boxes say: the share
    // goes from BOXED_OPEN_SHARE in a large scope to 1 where every window is near a match.
    let near = (2.0 * k * nf / f).min(1.0);
    let boxed = match req.spec.measure {
        Measure::Dtw(_) => BOXED_OPEN_SHARE + (1.0 - BOXED_OPEN_SHARE) * near,
        _ => 1.0,
    };
    let expanded = (boxed * (0.004 + 0.5 * near * (1.0 + mf / nf))).min(1.0);
    let indexed = scope.iter().all(|s| s.1);
    let blocks = 2.0 * (nf / mf + 1.0);
    let scan_cost = f + w * (4.0 + nf) + competitive * w * exact_per_window;
    let index_cost = if indexed { 0.0 } else { f }
        + 1.125 * groups as f64 * blocks
        + expanded * w * 2.0 * nf
        + competitive * w * exact_per_window;
    Estimate {
        motions: scope.len(),
        frames,
        windows,
        groups,
        segment_frames: m,
        indexed,
        depth,
        competitive,
        expanded,
        scan_cost,
        index_cost,
    }
}

impl MotionDb {
    /// The catalog statistics of `req`'s scope: each motion's frame count and whether it has
    /// stored MBRs of the space (`angles` never do). They come from the catalog's summaries,
    /// no record read (records written before summaries are decoded).
    pub fn scope_stats(&self, req: &Request) -> Result<Vec<(u64, bool)>> {
        let r = self.storage().begin_read();
        let listing = self.listing(&r)?;
        self.scope_stats_in(&r, &listing, req)
    }

    fn scope_stats_in(
        &self,
        r: &ReadTxn,
        listing: &Listing,
        req: &Request,
    ) -> Result<Vec<(u64, bool)>> {
        listing
            .motions
            .iter()
            .filter(|l| req.in_scope(&l.name))
            .map(|l| {
                let (t, s) = self.space_summary(r, l, req.space)?;
                let frames = t.frames_in(req.space);
                let stored =
                    req.space != FeatureSpace::Angles && s.is_some_and(|s| s.mbrs.is_some());
                Ok((frames as u64, stored))
            })
            .collect()
    }

    /// The plan `req` runs: the forced one (`USING`), or the cheaper by [`estimate`]; with the
    /// estimate when one was made.
    pub fn choose_plan(&self, req: &Request) -> Result<(Plan, Option<Estimate>)> {
        let r = self.storage().begin_read();
        let listing = self.listing(&r)?;
        self.choose_plan_in(&r, &listing, req)
    }

    /// [`MotionDb::choose_plan`] on a snapshot and its listing.
    pub(crate) fn choose_plan_in(
        &self,
        r: &ReadTxn,
        listing: &Listing,
        req: &Request,
    ) -> Result<(Plan, Option<Estimate>)> {
        if req.plan != Plan::Auto {
            return Ok((req.plan, None));
        }
        let e = estimate(
            req,
            &self.scope_stats_in(r, listing, req)?,
            self.config()?.segment_frames,
        );
        Ok((e.cheaper(), Some(e)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::motion::FrameRange;

    fn req(n: usize, k: usize) -> Request {
        let mut r = Request::new("q", FrameRange { start: 0, end: n });
        r.spec.k = k;
        r
    }

    #[test]
    fn a_large_scope_takes_the_index_and_a_crowded_one_the_scan() {
        let big = vec![(10_000u64, true); 100];
        assert_eq!(estimate(&req(120, 10), &big, 16).cheaper(), Plan::Index);
        // One short take where every window competes: the bounds are pure overhead.
        let small = [(500u64, true)];
        let mut r = req(123, 10);
        r.exclude_areas.push(("arms".into(), 0.05));
        let e = estimate(&r, &small, 16);
        assert!(e.competitive > 0.5, "{e:?}");
        // Every group opens; about half of each opened group's windows pass its bound.
        assert!(e.expanded > 0.5, "{e:?}");
        assert_eq!(e.cheaper(), Plan::Scan);
    }

    #[test]
    fn a_threshold_not_the_limit_sets_the_depth() {
        let big = vec![(10_000u64, true); 100];
        let deep = req(240, 100_000);
        assert_eq!(estimate(&deep, &big, 16).cheaper(), Plan::Scan);
        let mut within = deep.clone();
        within.spec.within = Some(0.02);
        let e = estimate(&within, &big, 16);
        assert_eq!(e.depth, WITHIN_DEPTH);
        assert_eq!(e.cheaper(), Plan::Index, "{e:?}");
        // A shallower LIMIT stays the depth, and a crowded scope still takes the scan.
        within.spec.k = 3;
        assert_eq!(estimate(&within, &big, 16).depth, 3);
        let mut small = req(123, 100_000);
        small.spec.within = Some(0.02);
        assert_eq!(
            estimate(&small, &[(500u64, true)], 16).cheaper(),
            Plan::Scan
        );
    }

    #[test]
    fn unindexed_spaces_run_the_scan_whatever_the_estimate() {
        let scope = vec![(10_000u64, false); 100];
        let e = estimate(&req(120, 10), &scope, 16);
        assert!(!e.indexed);
        assert!(
            e.index_cost < e.scan_cost,
            "a forced index would still pay off"
        );
        assert_eq!(e.cheaper(), Plan::Scan);
    }
}
