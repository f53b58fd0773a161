//! The index plan: window groups bounded from segment MBRs, expanded only when their bound
//! can still beat the k-th match.
//!
//! A *group* is every candidate window of one target whose start lies in one segment
//! `[g m, (g + 1) m)`, for every window length searched. For the `b`-th block of `m` window
//! frames, `[b m, (b + 1) m)`, every such window reads frames inside segments `g + b` and
//! `g + b + 1`, so those frames lie in the hull `H` of the two segments' MBRs. With `E` the
//! query envelope of a window frame (the least and greatest query value over the rows its
//! band allows, the envelope of LB_Keogh), and `B_b` the hull of `E` over the block's frames,
//! every frame `j` of the block has
//!
//! ```text
//! gap(x[s + j], E_j) >= gap(H, B_b)    (per column: x in H, E_j inside B_b)
//! ```
//!
//! so `sum_b count_b sum_c gap(H_c, B_bc)^2 <= LB_Keogh <= DTW^2` for every window of the
//! group (Euclid is the case `r = 0`). Under `STRETCH` the envelopes of all lengths are
//! united over the frames every length has (the first `L_min`), which bounds each length.
//! For LCSS the same gaps bound the similarity from above: a block whose hull is at least
//! `epsilon` away from `B_b` in some column can match none of its frames, so with `u` the
//! other blocks' frame count, a window of length `L` has `LCSS <= min(n, L, u + L - L_min)`
//! (its frames past `L_min` are not bounded), and the group's bound is the least resulting
//! `1 - LCSS / max(n, L)` over the lengths.
//!
//! Groups enter the same best-first search as windows (`scan::run`): a popped
//! group turns into its windows (bound: the larger of the group's and LB_Kim), which then go
//! through the scan plan's cascade. A group is never expanded if its bound exceeds the k-th
//! accepted distance, so its windows are never touched: that is all the pruning the index
//! adds, and it cannot dismiss a true match. Under DTW a popped group first goes back with
//! a second bound, DTW of the query against its segments' boxes (`Groups::box_bound`,
//! stage `BOXED`), and is opened only if that one too is under the k-th distance.

use super::exclude::Exclusion;
use super::scan::{BOXED, Ctx, Expand, GROUP, Item, LEAF, NODE, STARTS, SUPER, deflate, run};
use super::{Match, Measure, Query, Spec, Stats, Target};
use crate::matching::distance::{
    CostMatrix, Costs, dtw_in, dtw_lengths_in, dtw_starts_in, kept_slot, max_f32, starts_band,
};
use crate::matching::lower_bound::{RowBands, gap, lb_kim, lb_kim_in};
use crate::matching::segment::{SUPER_SEGMENTS, Segments, pair_hulls_into};
use crate::matching::sliding_envelope::SlidingEnvelope;
use crate::model::motion::FrameRange;
use rayon::prelude::*;

/// The query envelope cut into blocks of `m` window frames.
struct Blocks {
    width: usize,
    /// Frames per block (the last may be shorter).
    count: Vec<f64>,
    lo: Vec<f32>,
    hi: Vec<f32>,
    /// Per start phase `p = s mod m`: the sub-blocks of one window (see [`Phase`]).
    phases: Vec<Vec<Phase>>,
}

/// Window frames `[b m, b m + m - p)` of a window starting at `g m + p` lie in segment
/// `g + b`, and `[b m + m - p, (b + 1) m)` in segment `g + b + 1`: one sub-block each, with
/// the envelope's hull over its frames.
struct Phase {
    /// Segment offset from the window's first segment.
    segment: usize,
    /// Frames in the sub-block.
    count: f64,
    lo: Vec<f32>,
    hi: Vec<f32>,
}

impl Blocks {
    /// The union over every searched length of the envelope of frames `[0, L_min)`, in
    /// blocks of `m` frames. `None` if no length has an admissible path (nothing can match).
    fn new(ctx: &Ctx<'_>, m: usize) -> Option<Blocks> {
        let w = ctx.query.series.width;
        let first = *ctx.lens.start();
        let live: Vec<_> = ctx.envelopes.iter().filter(|e| !e.empty).collect();
        if live.is_empty() {
            return None;
        }
        // The united envelope, frame by frame.
        let mut flo = vec![f32::INFINITY; first * w];
        let mut fhi = vec![f32::NEG_INFINITY; first * w];
        for j in 0..first {
            for env in &live {
                let (lo, hi) = env.frame(j);
                for c in 0..w {
                    flo[j * w + c] = flo[j * w + c].min(lo[c]);
                    fhi[j * w + c] = fhi[j * w + c].max(hi[c]);
                }
            }
        }
        let hull = |rows: std::ops::Range<usize>, segment: usize| {
            let mut p = Phase {
                segment,
                count: rows.len() as f64,
                lo: vec![f32::INFINITY; w],
                hi: vec![f32::NEG_INFINITY; w],
            };
            for j in rows {
                for c in 0..w {
                    p.lo[c] = p.lo[c].min(flo[j * w + c]);
                    p.hi[c] = p.hi[c].max(fhi[j * w + c]);
                }
            }
            p
        };
        let nb = first.div_ceil(m);
        let mut b = Blocks {
            width: w,
            count: vec![0.0; nb],
            lo: Vec::with_capacity(nb * w),
            hi: Vec::with_capacity(nb * w),
            phases: Vec::with_capacity(m),
        };
        for k in 0..nb {
            let whole = hull(k * m..((k + 1) * m).min(first), k);
            b.count[k] = whole.count;
            b.lo.extend_from_slice(&whole.lo);
            b.hi.extend_from_slice(&whole.hi);
        }
        for p in 0..m {
            let mut subs = Vec::with_capacity(2 * nb);
            for k in 0..nb {
                let (start, split, end) =
                    (k * m, (k * m + m - p).min(first), ((k + 1) * m).min(first));
                for (rows, segment) in [(start..split, k), (split..end, k + 1)] {
                    if !rows.is_empty() {
                        subs.push(hull(rows, segment));
                    }
                }
            }
            b.phases.push(subs);
        }
        Some(b)
    }

    fn blocks(&self) -> usize {
        self.count.len()
    }
}

/// The buffers of [`sliding_hulls`], kept per thread: a query bounds thousands of
/// superblocks, and fresh buffers for each cost more in malloc and first-touch page faults
/// (a rayon thread's arena grows and shrinks with them) than the hulls themselves.
#[derive(Default)]
struct HullScratch {
    /// The selected, scaled columns of the boxes held (input).
    sel_lo: Vec<f32>,
    sel_hi: Vec<f32>,
    end_lo: Vec<f32>,
    end_hi: Vec<f32>,
    start_lo: Vec<f32>,
    start_hi: Vec<f32>,
    /// The hulls (output), `nb * w` each.
    out_lo: Vec<f32>,
    out_hi: Vec<f32>,
}

/// `v` holding exactly `n` values (their contents left for the caller to overwrite).
fn sized(v: &mut Vec<f32>, n: usize) -> &mut [f32] {
    v.resize(n, 0.0);
    &mut v[..n]
}

/// The selected columns of every segment `rows` holds, gathered once into `s.sel_lo` /
/// `s.sel_hi` (scaled: rounding a product is monotone, so the scaled hull holds the scaled
/// values); `false` if some box is upside down or NaN.
fn select_scaled(rows: &StoredRows<'_>, w: usize, held: usize, s: &mut HullScratch) -> bool {
    let sel_lo = sized(&mut s.sel_lo, held * w);
    let sel_hi = sized(&mut s.sel_hi, held * w);
    let mut ordered = true;
    // The default selection reads every stored column in order: copy runs, not gathers.
    let in_order = rows.cols.iter().enumerate().all(|(k, &c)| k == c) && w <= rows.stride;
    for g in 0..held {
        let (sl, sh) = (&rows.lo[g * rows.stride..], &rows.hi[g * rows.stride..]);
        let (dl, dh) = (&mut sel_lo[g * w..][..w], &mut sel_hi[g * w..][..w]);
        if in_order {
            for (k, &sc) in rows.scales.iter().enumerate() {
                ordered &= sl[k] <= sh[k];
                dl[k] = sl[k] * sc;
                dh[k] = sh[k] * sc;
            }
            continue;
        }
        for (k, (&c, &sc)) in rows.cols.iter().zip(rows.scales).enumerate() {
            ordered &= sl[c] <= sh[c];
            dl[k] = sl[c] * sc;
            dh[k] = sh[c] * sc;
        }
    }
    ordered
}

/// Per block `b < nb`, the hull of the `held` boxes (`w` columns each, frame-major, in
/// `s.sel_lo` / `s.sel_hi`) from `b` to `b + SUPER_SEGMENTS`, both clamped to the last: what
/// a superblock's blocks of frames lie in, into `s.out_lo` / `s.out_hi`. Van Herk /
/// Gil-Werman over runs of `SUPER_SEGMENTS + 1` boxes (the extremes from each box to its
/// run's end and from its run's start), so each hull is one merge of two instead of nine;
/// extremes do not depend on order, so the hulls are the same values as box by box.
fn sliding_hulls(s: &mut HullScratch, w: usize, held: usize, nb: usize) {
    use crate::matching::distance::min_f32;
    let k = SUPER_SEGMENTS + 1;
    let (lo, hi) = (&s.sel_lo[..held * w], &s.sel_hi[..held * w]);
    // end_*: extremes from box g to the end of its run; start_*: from its run's start to g.
    let end_lo = sized(&mut s.end_lo, held * w);
    let end_hi = sized(&mut s.end_hi, held * w);
    end_lo.copy_from_slice(lo);
    end_hi.copy_from_slice(hi);
    for g in (0..held.saturating_sub(1)).rev() {
        if (g + 1) % k != 0 {
            let (cur, next) = end_lo.split_at_mut((g + 1) * w);
            let (cur_h, next_h) = end_hi.split_at_mut((g + 1) * w);
            let (cur, cur_h) = (&mut cur[g * w..], &mut cur_h[g * w..]);
            for c in 0..w {
                cur[c] = min_f32(cur[c], next[c]);
                cur_h[c] = max_f32(cur_h[c], next_h[c]);
            }
        }
    }
    let start_lo = sized(&mut s.start_lo, held * w);
    let start_hi = sized(&mut s.start_hi, held * w);
    start_lo.copy_from_slice(lo);
    start_hi.copy_from_slice(hi);
    for g in 1..held {
        if g % k != 0 {
            let (prev, cur) = start_lo.split_at_mut(g * w);
            let (prev_h, cur_h) = start_hi.split_at_mut(g * w);
            let (p, ph) = (&prev[(g - 1) * w..], &prev_h[(g - 1) * w..]);
            for c in 0..w {
                cur[c] = min_f32(cur[c], p[c]);
                cur_h[c] = max_f32(cur_h[c], ph[c]);
            }
        }
    }
    let out_lo = sized(&mut s.out_lo, nb * w);
    let out_hi = sized(&mut s.out_hi, nb * w);
    for b in 0..nb {
        let (a, e) = (b.min(held - 1), (b + SUPER_SEGMENTS).min(held - 1));
        let (dl, dh) = (&mut out_lo[b * w..][..w], &mut out_hi[b * w..][..w]);
        if a / k == e / k {
            // One run: from a to e is from a to the run's end only if e ends it or is the
            // last box; otherwise a starts the run.
            if a % k == 0 {
                dl.copy_from_slice(&start_lo[e * w..][..w]);
                dh.copy_from_slice(&start_hi[e * w..][..w]);
            } else {
                dl.copy_from_slice(&end_lo[a * w..][..w]);
                dh.copy_from_slice(&end_hi[a * w..][..w]);
            }
        } else {
            for c in 0..w {
                dl[c] = min_f32(end_lo[a * w + c], start_lo[e * w + c]);
                dh[c] = max_f32(end_hi[a * w + c], start_hi[e * w + c]);
            }
        }
    }
}

/// The pair hulls ([`Segments::pair_hulls`]) of the `held` boxes in `s.sel_lo` / `s.sel_hi`
/// (`w` columns each), into `s.out_lo` / `s.out_hi`: the same function, so the same values.
fn pair_hulls(s: &mut HullScratch, w: usize, held: usize) {
    let (lo, hi) = (&s.sel_lo[..held * w], &s.sel_hi[..held * w]);
    let out = (
        sized(&mut s.out_lo, held * w),
        sized(&mut s.out_hi, held * w),
    );
    pair_hulls_into(w, (lo, hi), out);
}

/// `f` on this thread's [`HullScratch`], taken out for the call (so a nested call finds an
/// empty one instead of a borrowed one).
fn with_scratch<R>(f: impl FnOnce(&mut HullScratch) -> R) -> R {
    thread_local! {
        static SCRATCH: std::cell::RefCell<HullScratch> = std::cell::RefCell::default();
    }
    let mut s = SCRATCH.with(|cell| cell.take());
    let out = f(&mut s);
    SCRATCH.with(|cell| cell.replace(s));
    out
}

/// `sum_c gap([hl_c, hh_c], [bl_c, bh_c])^2`, branch-free in `f32` lanes so it vectorises:
/// this loop is most of the index plan's fixed cost. Four accumulators of four lanes, each
/// lane's sum its own chain: written as eight lanes in one array, the compiler vectorised
/// two of them, four and two more with branches, and one add chain held it to about 120 ns
/// for 252 columns, against about 85 ns so (a micro-benchmark, same compiler and target).
#[inline]
fn block_gaps(hl: &[f32], hh: &[f32], bl: &[f32], bh: &[f32]) -> f64 {
    #[inline(always)]
    fn quad(acc: &mut [f32; 4], a: &[f32], b: &[f32], lo: &[f32], hi: &[f32]) {
        for k in 0..4 {
            let d = max_f32(max_f32(lo[k] - b[k], a[k] - hi[k]), 0.0);
            acc[k] += d * d;
        }
    }
    let mut acc = [[0.0f32; 4]; 4];
    let sixteen = hl
        .chunks_exact(16)
        .zip(hh.chunks_exact(16))
        .zip(bl.chunks_exact(16).zip(bh.chunks_exact(16)));
    for ((a, b), (lo, hi)) in sixteen {
        for (q, acc) in acc.iter_mut().enumerate() {
            let r = q * 4..q * 4 + 4;
            quad(acc, &a[r.clone()], &b[r.clone()], &lo[r.clone()], &hi[r]);
        }
    }
    // Where the sixteen-column chunks stopped: they run to the shortest slice.
    let n = hl.len().min(hh.len()).min(bl.len()).min(bh.len());
    let mut at = n / 16 * 16;
    while at + 4 <= n {
        let r = at..at + 4;
        quad(
            &mut acc[0],
            &hl[r.clone()],
            &hh[r.clone()],
            &bl[r.clone()],
            &bh[r],
        );
        at += 4;
    }
    let mut sum: f64 = acc.iter().flatten().map(|&v| f64::from(v)).sum();
    for c in at..n {
        let d = gap(hl[c], hh[c], bl[c], bh[c]);
        sum += d * d;
    }
    sum
}

/// Where the index plan finds each target's segment MBRs, asked the first time a target's
/// superblock is bounded: a search over a database reads a motion's MBRs only when the
/// R-tree (or the linear pass) reaches it.
pub trait SegmentSource: Sync + std::fmt::Debug {
    /// The segment length of every target's MBRs.
    fn segment_frames(&self) -> usize;
    /// Target `t`'s MBRs of its series' columns, or `None` to have them built from the
    /// series (a target whose record stores none).
    fn segments(&self, t: usize) -> Option<&Segments>;
    /// Target `t`'s stored MBRs of segments `[a, b)` read in place, unweighted, with the
    /// selection's columns and scales: what superblock, group, box and window bounds are
    /// computed from, a few dozen segments at a time in a per-thread scratch, so a
    /// motion's MBRs are never copied whole on this path (only an `EXCLUDE` area's hulls
    /// are). `None`: bound from [`SegmentSource::segments`].
    fn stored_rows(&self, _t: usize, _a: usize, _b: usize) -> Option<StoredRows<'_>> {
        None
    }
}

/// Some segments of a target's stored MBRs, in place (see [`SegmentSource::stored_rows`]).
#[derive(Debug, Clone, Copy)]
pub struct StoredRows<'a> {
    /// The first segment held.
    pub first: usize,
    /// Per segment from `first`, every stored column's lower bound.
    pub lo: &'a [f32],
    /// Likewise the upper bounds.
    pub hi: &'a [f32],
    /// Stored columns per segment.
    pub stride: usize,
    /// The selection's stored columns, in its order.
    pub cols: &'a [usize],
    /// The selection's scales (`sqrt(w)`), per selected column.
    pub scales: &'a [f32],
}

/// MBRs held in a slice, one entry per target (a missing entry: built from the series).
#[derive(Debug, Clone, Copy)]
pub struct SliceSegments<'a> {
    m: usize,
    segments: &'a [Option<&'a Segments>],
}

impl<'a> SliceSegments<'a> {
    /// The MBRs `segments[t]` of each target `t`, all of segment length `m`.
    pub fn new(m: usize, segments: &'a [Option<&'a Segments>]) -> SliceSegments<'a> {
        SliceSegments { m, segments }
    }
}

impl SegmentSource for SliceSegments<'_> {
    fn segment_frames(&self) -> usize {
        self.m
    }

    fn segments(&self, t: usize) -> Option<&Segments> {
        self.segments.get(t).copied().flatten()
    }
}

/// The index plan's top level for the targets it covers: a tree (the storage R-tree) whose
/// leaves stand for superblocks, traversed best-first inside the plan's own queue, so only
/// the superblocks whose tree bound can still beat the k-th match are ever bounded. Targets
/// it does not cover get the linear pass: every superblock bounded up front.
pub(crate) trait TopLevel: Sync {
    /// True if target `t`'s superblocks come from the tree.
    fn covers(&self, t: usize) -> bool;
    /// The items the search starts from ([`NODE`] items for the tree's roots).
    fn roots(&self) -> Vec<Item>;
    /// The children of a popped [`NODE`] item, each bounded: [`NODE`] items for branches,
    /// [`LEAF`] items (target, superblock start) for superblocks. Every bound is a lower
    /// bound of every window below it, and at least the parent's.
    fn expand(&self, ctx: &Ctx<'_>, it: &Item) -> Vec<Item>;
}

/// The per-search state of the index plan.
struct Groups<'a> {
    m: usize,
    blocks: Blocks,
    /// Per target: its MBRs (their hulls are cached on them).
    source: &'a dyn SegmentSource,
    /// MBRs built from the series, for targets the source has none for (or of another
    /// shape).
    built: Vec<std::sync::OnceLock<Segments>>,
    top: Option<&'a dyn TopLevel>,
    targets: &'a [Target<'a>],
    /// The area clauses whose MBRs the plan reads, with the query's hull per block of `m`
    /// frames on their columns: what drops whole groups and superblocks.
    areas: Vec<AreaBlocks<'a>>,
    /// Windows dropped with whole groups and superblocks.
    dropped: std::sync::atomic::AtomicU64,
    /// CPU nanoseconds spent bounding superblocks and reading the top level.
    top_nanos: std::sync::atomic::AtomicU64,
    /// Per target: the cell costs its group passes (`STRETCH`) and exact DTWs have
    /// computed, which the passes of overlapping groups and the exact DTWs of neighbouring
    /// windows read back (see [`CostMatrix`]).
    costs: Vec<std::sync::Mutex<Option<CostMatrix>>>,
    /// Bytes the cost matrices and box gaps may still take ([`COST_MATRIX_BYTES`] at first).
    cost_budget: std::sync::atomic::AtomicUsize,
    /// Per target, under DTW: the gaps from each query row to each segment's box that
    /// [`Groups::box_bound`] computed, which the bounds of neighbouring groups read back.
    /// Taken from the same budget.
    box_gaps: Vec<std::sync::Mutex<Option<BoxGaps>>>,
    /// Box bounds set down part-way while no k-th distance existed yet, by (target,
    /// group): picked up at their next row when the group is popped again.
    box_rows: std::sync::Mutex<std::collections::HashMap<(u32, u32), BoxRows>>,
    /// Per target, under DTW: its sliding envelope at each band half-width asked, kept in blocks
    /// where the candidate envelope bounds of its windows read it (see
    /// [`SlidingEnvelope`]). Taken from the same budget.
    envelopes: Vec<std::sync::Mutex<Vec<SlidingEnvelope>>>,
}

/// A box bound's dynamic program stopped after some query rows (see [`Groups::box_bound`]).
struct BoxRows {
    /// The next query row.
    row: usize,
    /// The first segment of the last row computed.
    first: usize,
    /// The last row's costs, per segment from `first`.
    costs: Vec<f64>,
}

/// One target's box gaps, made a segment at a time: a group's bound reads only the
/// segments its band crosses (about 17 at n = 240), where a whole target's `n x segments`
/// gaps (364 KiB for a 3,000-frame take), made and filled up front, took the shared budget
/// for segments no bound reads.
struct BoxGaps {
    n: usize,
    /// Per segment: its gap from each query row, negative until computed.
    segments: Vec<Option<Box<[f64]>>>,
}

impl BoxGaps {
    /// Segment `k`'s gaps, made on first use while `budget` lasts.
    fn segment(&mut self, k: usize, budget: &std::sync::atomic::AtomicUsize) -> Option<&mut [f64]> {
        kept_slot(self.segments.get_mut(k)?, self.n, budget)
    }
}

/// What a box bound's dynamic program runs over: group `g` of target `t`, its first start,
/// the target's segments, and per query row the frames (from `first`) its band reaches.
struct BoxProgram<'b> {
    t: usize,
    g: usize,
    first: usize,
    segments: usize,
    band: &'b [(usize, usize)],
}

/// What one call of [`Groups::box_bound`] found.
enum BoxBound {
    /// The bound (distance units, deflated), all rows computed or past `tau`.
    Done(f64),
    /// Set down with no k-th distance yet: the bound of the rows so far.
    Partial(f64),
}

/// Query rows a box bound computes per pop while there is no k-th distance: with none to
/// abandon against, a bound finished then computes every row, where most bounds finished
/// later are past the k-th distance after about a seventh of them (W-1M, n = 240: 33 rows
/// a bound once a k-th distance exists, against 240 before it).
const BOX_ROWS_BEFORE_TAU: usize = 32;

/// What one search's cost matrices and box gaps may hold in all: past it, passes compute
/// the costs of frames no block holds, and box bounds their gaps, on the spot. The benchmark's slowest `STRETCH` query (n = 240,
/// 2,706 groups opened in 123 targets) would keep about 70 MiB: with 64 it ran as fast as
/// without a limit, with 16 MiB 1.6x slower.
const COST_MATRIX_BYTES: usize = 64 << 20;

impl Groups<'_> {
    /// `f`, its time added to the top level's.
    fn timed<T>(&self, f: impl FnOnce() -> T) -> T {
        let clock = std::time::Instant::now();
        let out = f();
        self.top_nanos.fetch_add(
            clock.elapsed().as_nanos() as u64,
            std::sync::atomic::Ordering::Relaxed,
        );
        out
    }
}

/// An `EXCLUDE <area>` clause as the index plan sees it: the clip's values on the area's
/// columns hulled per block of `m` frames (values, not envelopes: the upper bound follows
/// the diagonal path), its score scale, threshold and the targets' area MBRs.
struct AreaBlocks<'a> {
    count: Vec<f64>,
    lo: Vec<f32>,
    hi: Vec<f32>,
    width: usize,
    limit: f64,
    mbrs: &'a dyn SegmentSource,
}

impl<'a> AreaBlocks<'a> {
    /// The clause's data, or `None` where whole groups cannot be dropped by it: LCSS, or
    /// several window lengths (the diagonal path needs windows of the query's length), or
    /// MBRs the plan does not read.
    fn of(ctx: &Ctx<'_>, e: &Exclusion<'a>, m: usize) -> Option<AreaBlocks<'a>> {
        let Exclusion::Area {
            query,
            within,
            mbrs: Some(mbrs),
            ..
        } = e
        else {
            return None;
        };
        if matches!(ctx.spec.measure, Measure::Lcss(..)) || ctx.lens.start() != ctx.lens.end() {
            return None;
        }
        let (n, w) = (query.series.frames(), query.series.width);
        let nb = n.div_ceil(m);
        let mut b = AreaBlocks {
            count: Vec::with_capacity(nb),
            lo: vec![f32::INFINITY; nb * w],
            hi: vec![f32::NEG_INFINITY; nb * w],
            width: w,
            limit: within * super::score_scale(ctx.spec.measure, n, query.weight_sum),
            mbrs: *mbrs,
        };
        for k in 0..nb {
            let (a, e) = (k * m, ((k + 1) * m).min(n));
            b.count.push((e - a) as f64);
            for j in a..e {
                for (c, &v) in query.series.row(j).iter().enumerate() {
                    b.lo[k * w + c] = b.lo[k * w + c].min(v);
                    b.hi[k * w + c] = b.hi[k * w + c].max(v);
                }
            }
        }
        Some(b)
    }

    /// True if every window whose `b`-th block lies in `hull`'s entry `first + b` scores
    /// within the threshold on the area: the distance along the diagonal, which bounds the
    /// clause's distance from above, is at most the largest gap between the block's hull
    /// and the clip's values there.
    fn covers(&self, hull: &Segments, first: usize) -> bool {
        if hull.width() != self.width {
            return false;
        }
        let w = self.width;
        let last = hull.count().saturating_sub(1);
        let mut sum = 0.0f64;
        for (b, &count) in self.count.iter().enumerate() {
            let g = (first + b).min(last);
            let (hl, hh) = (hull.lo(g), hull.hi(g));
            let (ql, qh) = (&self.lo[b * w..][..w], &self.hi[b * w..][..w]);
            let mut s = 0.0f64;
            for c in 0..w {
                let d = f64::from(hh[c] - ql[c])
                    .max(f64::from(qh[c] - hl[c]))
                    .max(0.0);
                s += d * d;
            }
            sum += count * s;
            if sum.sqrt() * (1.0 + 1e-4) > self.limit {
                return false;
            }
        }
        true
    }
}

impl Groups<'_> {
    /// True if an area clause drops every window of group `g` (or, `wide`, of superblock
    /// `g / 8`) of target `t`: they leave the ranking unread.
    fn all_excluded(&self, t: usize, g: usize, wide: bool) -> bool {
        self.areas.iter().any(|a| {
            a.mbrs.segments(t).is_some_and(|s| {
                let hull = if wide { s.wide_hulls() } else { s.pair_hulls() };
                a.covers(hull, g)
            })
        })
    }

    /// Target `t`'s MBRs: the source's if they fit its series, else built from the series.
    fn segs(&self, t: usize) -> &Segments {
        let series = self.targets[t].series;
        match self.source.segments(t) {
            Some(s)
                if s.width() == series.width()
                    && s.frames() == series.frames()
                    && s.segment_frames() == self.m =>
            {
                s
            }
            _ => self.built[t].get_or_init(|| Segments::of_series(series.whole(), self.m)),
        }
    }

    /// The bound of group `g` of target `t`, in distance units.
    fn bound(&self, ctx: &Ctx<'_>, t: usize, g: usize) -> f64 {
        self.bound_from(ctx, self.segs(t).pair_hulls(), g)
    }

    /// The bound of superblock `h` (groups `[h G, (h + 1) G)`) of target `t`.
    fn super_bound(&self, ctx: &Ctx<'_>, t: usize, h: usize) -> f64 {
        self.bound_from(ctx, self.segs(t).wide_hulls(), h * SUPER_SEGMENTS)
    }

    /// A superblock reached through the tree, bounded in full: the [`SUPER`] item of its
    /// windows, or nothing if it holds no window start or its bound passes `WITHIN`.
    fn leaf(&self, ctx: &Ctx<'_>, it: &Item) -> Vec<Item> {
        let t = it.target as usize;
        let h = it.start as usize / (self.m * SUPER_SEGMENTS);
        let supers = self
            .group_count(t, *ctx.lens.start())
            .div_ceil(SUPER_SEGMENTS);
        if h >= supers {
            return Vec::new();
        }
        let lb = self
            .stored_super_bound(ctx, t, h)
            .unwrap_or_else(|| self.super_bound(ctx, t, h))
            .max(it.lb);
        if lb > ctx.within_d {
            return Vec::new();
        }
        vec![Item {
            lb,
            stage: SUPER,
            ..*it
        }]
    }

    /// Groups of target `t`.
    fn group_count(&self, t: usize, first: usize) -> usize {
        let frames = self.targets[t].series.frames();
        if frames < first {
            0
        } else {
            (frames - first) / self.m + 1
        }
    }

    /// The superblock bound of superblock `h` of target `t` from its stored MBRs in place
    /// (the same value as [`Groups::super_bound`], computed without copying or hulling the
    /// motion's MBRs), or `None` if the source reads none in place.
    fn stored_super_bound(&self, ctx: &Ctx<'_>, t: usize, h: usize) -> Option<f64> {
        let (first, nb, w) = (h * SUPER_SEGMENTS, self.blocks.blocks(), self.blocks.width);
        self.with_selected(t, first, first + nb + SUPER_SEGMENTS, |s, held| {
            sliding_hulls(s, w, held, nb);
            let (lo, hi) = (&s.out_lo, &s.out_hi);
            Some(self.bound_rows(ctx, |b| (&lo[b * w..][..w], &hi[b * w..][..w])))
        })
    }

    /// The bounds of groups `groups` (of one superblock) of target `t` from its stored MBRs
    /// in place: the same values as [`Groups::bound`] gives each, without copying the
    /// motion's MBRs or their pair hulls whole (those copies were a quarter of a one-shot
    /// query's page faults, design 9.10). `None` if the source reads none in place.
    fn stored_group_bounds(
        &self,
        ctx: &Ctx<'_>,
        t: usize,
        groups: std::ops::Range<usize>,
    ) -> Option<Vec<f64>> {
        let (first, nb, w) = (groups.start, self.blocks.blocks(), self.blocks.width);
        // Group g reads the pair hulls of segments g .. g + nb - 1, the last of them the
        // hull of segments g + nb - 1 and g + nb: segments [first, end + nb) in all, fewer
        // where the motion ends (then its last segment is the last one held).
        self.with_selected(t, first, groups.end + nb, |s, held| {
            pair_hulls(s, w, held);
            let (lo, hi, last) = (&s.out_lo, &s.out_hi, held - 1);
            let bounds = groups.map(|g| {
                self.bound_rows(ctx, |b| {
                    let p = (g - first + b).min(last);
                    (&lo[p * w..][..w], &hi[p * w..][..w])
                })
            });
            Some(bounds.collect())
        })
    }

    /// The bound over the windows whose `b`-th block of frames lies in `hull`'s entry `g + b`.
    fn bound_from(&self, ctx: &Ctx<'_>, hull: &Segments, g: usize) -> f64 {
        let last = hull.count() - 1;
        self.bound_rows(ctx, |b| {
            let seg = (g + b).min(last);
            (hull.lo(seg), hull.hi(seg))
        })
    }

    /// The bound over the windows whose `b`-th block of frames lies in the box `row(b)`
    /// (lower and upper bound per selected column, scaled).
    fn bound_rows<'r>(&self, ctx: &Ctx<'_>, row: impl Fn(usize) -> (&'r [f32], &'r [f32])) -> f64 {
        let w = self.blocks.width;
        match ctx.spec.measure {
            Measure::Lcss(_, eps) => {
                let mut ub = 0.0;
                for b in 0..self.blocks.blocks() {
                    let (hl, hh) = row(b);
                    let (bl, bh) = (&self.blocks.lo[b * w..][..w], &self.blocks.hi[b * w..][..w]);
                    if (0..w).all(|c| gap(hl[c], hh[c], bl[c], bh[c]) < eps) {
                        ub += self.blocks.count[b];
                    }
                }
                // Frames past the first L_min are not bounded: count them as matching.
                let (n, first) = (ctx.n as f64, *ctx.lens.start() as f64);
                let d = ctx
                    .lens
                    .clone()
                    .map(|l| {
                        let l = l as f64;
                        1.0 - (ub + l - first).min(n).min(l) / n.max(l)
                    })
                    .fold(f64::INFINITY, f64::min);
                deflate(d)
            }
            _ => {
                let mut sum = 0.0;
                for b in 0..self.blocks.blocks() {
                    let (hl, hh) = row(b);
                    let (bl, bh) = (&self.blocks.lo[b * w..][..w], &self.blocks.hi[b * w..][..w]);
                    sum += self.blocks.count[b] * block_gaps(hl, hh, bl, bh);
                }
                // The gaps are summed in f32 (8 lanes, a few dozen terms each): shave more
                // than their rounding could add, on top of the usual deflation.
                deflate(sum.sqrt() * (1.0 - 1e-4))
            }
        }
    }

    /// The segment bound of each window start in `starts` (all in group `g` of target `t`;
    /// squared distance units, without deflation): like the group bound, but each block
    /// split where the window crosses a segment boundary, so every sub-block faces one
    /// segment's MBR instead of two. Read from the stored MBRs in place where the source
    /// has them, else from the target's [`Segments`]; the same values either way.
    fn window_bounds(&self, t: usize, g: usize, starts: std::ops::Range<usize>) -> Vec<f64> {
        let last = self.segment_count(t) - 1;
        // A sub-block faces at most segment g + nb (its block's start split off).
        let end = (g + self.blocks.blocks() + 1).min(last + 1);
        let in_place = self.with_stored(t, g, end, |lo, hi, w| {
            let seg = |k: usize| (&lo[(k - g) * w..][..w], &hi[(k - g) * w..][..w]);
            starts
                .clone()
                .map(|s| self.window_bound(s, last, seg))
                .collect()
        });
        in_place.unwrap_or_else(|| {
            let seg = self.segs(t);
            starts
                .map(|s| self.window_bound(s, last, |k| (seg.lo(k), seg.hi(k))))
                .collect()
        })
    }

    /// The segment bound of the windows starting at `s`, segment `k`'s box `seg(k)`, the
    /// target's last segment `last`.
    fn window_bound<'r>(
        &self,
        s: usize,
        last: usize,
        seg: impl Fn(usize) -> (&'r [f32], &'r [f32]),
    ) -> f64 {
        let g = s / self.m;
        let mut sum = 0.0;
        for p in &self.blocks.phases[s % self.m] {
            let (lo, hi) = seg((g + p.segment).min(last));
            sum += p.count * block_gaps(lo, hi, &p.lo, &p.hi);
        }
        // The gaps are summed in f32 lanes: shave more than their rounding could add.
        sum * (1.0 - 2e-4)
    }

    /// Segments of target `t` (its series' frames in segments of `m`).
    fn segment_count(&self, t: usize) -> usize {
        self.targets[t].series.frames().div_ceil(self.m)
    }

    /// `f(lo, hi, w)` on target `t`'s stored MBRs of segments `[a, b)`, selected and scaled
    /// (`w` per segment, from segment `a`; see [`Groups::with_selected`]), or `None` if the
    /// source holds fewer or reads none in place. A bound reads a few dozen segments; a
    /// copy of the motion's MBRs, and its hulls, took a quarter of a one-shot query's page
    /// faults.
    fn with_stored<R>(
        &self,
        t: usize,
        a: usize,
        b: usize,
        f: impl FnOnce(&[f32], &[f32], usize) -> R,
    ) -> Option<R> {
        let w = self.blocks.width;
        self.with_selected(t, a, b, |s, held| {
            (b > a && held == b - a).then(|| f(&s.sel_lo, &s.sel_hi, w))
        })
    }

    /// `f(scratch, held)` once target `t`'s stored MBRs of segments `[a, b)` (`held` of
    /// them: fewer where the motion ends) are read in place and their selected columns
    /// scaled into this thread's scratch (`s.sel_lo`, `s.sel_hi`); `None` if the source
    /// reads none in place or a box is damaged (NaN or upside down: the copying path then
    /// refuses the record with an error naming the motion).
    fn with_selected<R>(
        &self,
        t: usize,
        a: usize,
        b: usize,
        f: impl FnOnce(&mut HullScratch, usize) -> Option<R>,
    ) -> Option<R> {
        let rows = self.source.stored_rows(t, a, b)?;
        let w = self.blocks.width;
        let held = rows.lo.len() / rows.stride.max(1);
        if rows.cols.len() != w || rows.scales.len() != w || held == 0 || rows.first != a {
            return None;
        }
        with_scratch(|s| {
            if !select_scaled(&rows, w, held, s) {
                return None;
            }
            f(s, held)
        })
    }

    /// The candidate windows of group `g` of target `t` (what dropping the group drops).
    fn group_windows(&self, ctx: &Ctx<'_>, t: usize, g: usize) -> u64 {
        let target = &self.targets[t];
        ctx.lens
            .clone()
            .map(|l| {
                self.starts(t, g, l)
                    .filter(|&s| !target.exclude.is_some_and(|e| s < e.end && e.start < s + l))
                    .count() as u64
            })
            .sum()
    }

    /// The starts of group `g` of target `t` for windows of length `l`.
    fn starts(&self, t: usize, g: usize, l: usize) -> std::ops::Range<usize> {
        let frames = self.targets[t].series.frames();
        let first = g * self.m;
        if frames < l {
            return first..first;
        }
        first..(first + self.m).min(frames - l + 1).max(first)
    }
}

impl Expand for Groups<'_> {
    fn exact_dtw(&self, ctx: &Ctx<'_>, it: &Item, tau: f64, suffix: Option<&[f64]>) -> Option<f64> {
        let (t, s, l) = (it.target as usize, it.start as usize, it.len as usize);
        let q = ctx.query.series.view();
        let window = self.targets[t].series.window(s, l);
        let mut kept = self.cost_matrix(t, q.frames());
        let matrix = kept.as_deref_mut().and_then(Option::as_mut);
        let mut cells = Costs::new(matrix, q, window, s, &self.cost_budget);
        dtw_in(&mut cells, q.frames(), l, ctx.r, tau, suffix)
    }

    fn window_rows(
        &self,
        ctx: &Ctx<'_>,
        it: &Item,
        bands: &RowBands,
        rows: &mut [f64],
    ) -> Option<f64> {
        let (t, s, l) = (it.target as usize, it.start as usize, it.len as usize);
        // Another thread on this target: its caller builds the window's own envelope.
        let mut kept = self.envelopes[t].try_lock().ok()?;
        let series = &self.targets[t].series;
        // One envelope per half-width: under `STRETCH` each length has its own.
        let at = match kept.iter().position(|e| e.half() == bands.half) {
            Some(at) => at,
            None => {
                let new = SlidingEnvelope::new(
                    bands.half,
                    series.width(),
                    series.frames(),
                    series.overlap(),
                )?;
                kept.push(new);
                kept.len() - 1
            }
        };
        let envelope = &mut kept[at];
        let q = ctx.query.series.view();
        envelope.window_rows(
            |a, n| series.window(a, n),
            q,
            s,
            l,
            bands,
            rows,
            &self.cost_budget,
        )
    }

    fn expand(&self, ctx: &Ctx<'_>, it: &Item, tau: f64) -> Vec<Item> {
        let t = it.target as usize;
        match (it.stage, self.top) {
            (NODE, Some(top)) => return self.timed(|| top.expand(ctx, it)),
            (NODE, None) => return Vec::new(),
            (LEAF, _) => return self.timed(|| self.leaf(ctx, it)),
            _ => {}
        }
        if it.stage == SUPER {
            let h = it.start as usize / (self.m * SUPER_SEGMENTS);
            let count = self.group_count(t, *ctx.lens.start());
            if self.all_excluded(t, h * SUPER_SEGMENTS, true) {
                let windows: u64 = (h * SUPER_SEGMENTS..((h + 1) * SUPER_SEGMENTS).min(count))
                    .map(|g| self.group_windows(ctx, t, g))
                    .sum();
                self.dropped
                    .fetch_add(windows, std::sync::atomic::Ordering::Relaxed);
                return Vec::new();
            }
            let groups = h * SUPER_SEGMENTS..((h + 1) * SUPER_SEGMENTS).min(count);
            let bounds = self
                .stored_group_bounds(ctx, t, groups.clone())
                .unwrap_or_else(|| groups.clone().map(|g| self.bound(ctx, t, g)).collect());
            return groups
                .zip(bounds)
                .map(|(g, lb)| Item {
                    lb: lb.max(it.lb),
                    start: (g * self.m) as u32,
                    stage: GROUP,
                    ..*it
                })
                .collect();
        }
        if it.stage == STARTS {
            return self.lengths_at(ctx, it, tau);
        }
        let target = &self.targets[t];
        let q = ctx.query.series.view();
        let g = it.start as usize / self.m;
        let first_start = g * self.m;
        if self.all_excluded(t, g, false) {
            self.dropped.fetch_add(
                self.group_windows(ctx, t, g),
                std::sync::atomic::Ordering::Relaxed,
            );
            return Vec::new();
        }
        // Under DTW a group is first bounded by DTW against its segments' boxes, and goes
        // back into the queue with that bound: opened only if it is still live when popped.
        if matches!(ctx.spec.measure, Measure::Dtw(_)) && it.stage == GROUP {
            let (lb, stage) = match self.box_bound(ctx, t, g, tau) {
                BoxBound::Done(lb) => (lb, BOXED),
                BoxBound::Partial(lb) => (lb, GROUP),
            };
            return vec![Item {
                lb: lb.max(it.lb),
                stage,
                ..*it
            }];
        }
        // Each start's own segment bound (squared units), shared by every length.
        let window_bound: Vec<f64> = match ctx.spec.measure {
            Measure::Lcss(..) => Vec::new(),
            _ => self.window_bounds(t, g, self.starts(t, g, *ctx.lens.start())),
        };
        let ends = match ctx.spec.measure {
            // Without STRETCH the pass costs about four LB_Keoghs of the group's windows, and
            // W-1M medians rose with it (54 to 73 ms; exact DTWs fell from 336 to 134 at the
            // slowest): the window cascade is cheaper there.
            Measure::Dtw(_) if ctx.lens.start() != ctx.lens.end() => {
                match self.group_pass(ctx, t, g, tau) {
                    Some(ends) => Some(ends),
                    None => {
                        return vec![Item {
                            lb: it.lb.max(tau.next_up()),
                            ..*it
                        }];
                    }
                }
            }
            _ => None,
        };
        if ctx.lens.start() != ctx.lens.end() && !matches!(ctx.spec.measure, Measure::Lcss(..)) {
            return self.starts_of(ctx, it, &window_bound, ends.as_deref());
        }
        let mut out = Vec::new();
        for l in ctx.lens.clone() {
            for s in self.starts(t, g, l) {
                if target.exclude.is_some_and(|e| s < e.end && e.start < s + l) {
                    continue;
                }
                let lb = match ctx.spec.measure {
                    Measure::Lcss(..) => it.lb,
                    _ => {
                        let kim = lb_kim(q, target.series.window(s, l));
                        let pass = ends.as_ref().map_or(0.0, |e| e[s - first_start + l - 1]);
                        deflate(kim.max(window_bound[s - first_start]).sqrt())
                            .max(pass)
                            .max(it.lb)
                    }
                };
                out.push(Item {
                    lb,
                    rank: it.rank,
                    target: it.target,
                    start: s as u32,
                    len: l as u32,
                    stage: 0,
                });
            }
        }
        out
    }
}

impl Groups<'_> {
    /// Under DTW with `STRETCH`, one [`dtw_starts`] pass over every window of group `g` of
    /// target `t`: per frame `e` of the group's span, a bound of the windows ending there
    /// (distance units, deflated), or `None` if the pass abandons above `tau`. The cost of
    /// about two DTWs bounds the group's `m` starts times every length, where the segment
    /// bounds above are LB_Keogh's relatives and too loose to prune most of them.
    fn group_pass(&self, ctx: &Ctx<'_>, t: usize, g: usize, tau: f64) -> Option<Vec<f64>> {
        let x = &self.targets[t].series;
        let starts = self.starts(t, g, *ctx.lens.start());
        if starts.is_empty() {
            return Some(Vec::new());
        }
        let span = self.span(ctx, t, &starts);
        let q = ctx.query.series.view();
        let (count, lens) = (starts.len(), ctx.lens.clone());
        let mut kept = self.cost_matrix(t, q.frames());
        let matrix = kept.as_deref_mut().and_then(Option::as_mut);
        let window = x.window(starts.start, span);
        let mut cells = Costs::new(matrix, q, window, starts.start, &self.cost_budget);
        let ends = dtw_starts_in(&mut cells, q.frames(), span, ctx.r, count, lens, tau)?;
        Some(ends.into_iter().map(deflate).collect())
    }

    /// The frames of target `t` from the first of `starts` (not empty) that some window
    /// starting there, of any searched length, covers: what a group's passes run over.
    fn span(&self, ctx: &Ctx<'_>, t: usize, starts: &std::ops::Range<usize>) -> usize {
        let frames = self.targets[t].series.frames();
        (starts.end - 1 + *ctx.lens.end()).min(frames) - starts.start
    }

    /// Under DTW, a bound of every window of group `g` of target `t` (distance units,
    /// deflated): DTW of the query against the segments' MBRs. A window's path, read
    /// at segment resolution, is a path from the group's segment through boxes, each step
    /// moving on by at most one row and one segment; every cell it visits costs at least the
    /// gap from its query row to the box of its frame, so the least such path bounds it.
    /// Every path crosses every query row and no gap is negative, so the least cost of any
    /// row bounds it too: once that is past `tau` it is the bound (the group is pruned all
    /// the same, without the rows below), and with no `tau` yet the program stops after
    /// [`BOX_ROWS_BEFORE_TAU`] rows with that partial bound, to go on from there if the
    /// group is popped again.
    fn box_bound(&self, ctx: &Ctx<'_>, t: usize, g: usize, tau: f64) -> BoxBound {
        let starts = self.starts(t, g, *ctx.lens.start());
        if starts.is_empty() {
            return BoxBound::Done(0.0);
        }
        let span = self.span(ctx, t, &starts);
        let q = ctx.query.series.view();
        let (n, count) = (q.frames(), starts.len());
        let Some(band) = starts_band(n, span, ctx.r, count, ctx.lens.clone()) else {
            return BoxBound::Done(0.0);
        };
        let segments = self.segment_count(t);
        // The band's rows reach segments g up to this one (the last segment at most).
        let end = band
            .iter()
            .map(|&(_, hi)| (starts.start + hi) / self.m + 1)
            .max()
            .unwrap_or(g + 1)
            .min(segments);
        let program = BoxProgram {
            t,
            g,
            first: starts.start,
            segments,
            band: &band,
        };
        let in_place = self.with_stored(t, g, end, |lo, hi, w| {
            let seg = |k: usize| (&lo[(k - g) * w..][..w], &hi[(k - g) * w..][..w]);
            self.box_program(ctx, &program, tau, seg)
        });
        in_place.unwrap_or_else(|| {
            let seg = self.segs(t);
            self.box_program(ctx, &program, tau, |k| (seg.lo(k), seg.hi(k)))
        })
    }

    /// The dynamic program of [`Groups::box_bound`], segment `k`'s box `seg(k)`.
    fn box_program<'r>(
        &self,
        ctx: &Ctx<'_>,
        p: &BoxProgram<'_>,
        tau: f64,
        seg: impl Fn(usize) -> (&'r [f32], &'r [f32]),
    ) -> BoxBound {
        let (t, g, first, segments, band) = (p.t, p.g, p.first, p.segments, p.band);
        let (q, m) = (ctx.query.series.view(), self.m);
        let n = q.frames();
        let mut kept = self.box_gaps(t, n, segments);
        let mut gaps = kept.as_deref_mut().and_then(Option::as_mut);
        let budget = &self.cost_budget;
        let mut gap_at = |i: usize, k: usize, row: &[f32]| match gaps
            .as_mut()
            .and_then(|g| g.segment(k, budget))
        {
            Some(g) if g[i] >= 0.0 => g[i],
            Some(g) => {
                let (lo, hi) = seg(k);
                g[i] = block_gaps(lo, hi, row, row);
                g[i]
            }
            None => {
                let (lo, hi) = seg(k);
                block_gaps(lo, hi, row, row)
            }
        };
        let key = (t as u32, g as u32);
        let saved = self.box_rows.lock().ok().and_then(|mut m| m.remove(&key));
        let mut prev = vec![f64::INFINITY; segments];
        let mut cur = vec![f64::INFINITY; segments];
        let (mut prev_range, from) = match saved {
            Some(r) if r.row < n && !r.costs.is_empty() && r.first + r.costs.len() <= segments => {
                prev[r.first..][..r.costs.len()].copy_from_slice(&r.costs);
                ((r.first, r.first + r.costs.len() - 1), r.row)
            }
            _ => ((0, 0), 0),
        };
        // Every query row is in `band`, and a saved program stops short of the last: at least
        // one row is computed here.
        let mut bound = 0.0;
        for (i, &(lo, hi)) in band.iter().enumerate().skip(from) {
            let (a, b) = ((first + lo) / m, ((first + hi) / m).min(segments - 1));
            let row = q.row(i);
            for k in a..=b {
                let best = if i == 0 {
                    if k == g {
                        0.0
                    } else if k > a {
                        cur[k - 1]
                    } else {
                        f64::INFINITY
                    }
                } else {
                    let left = if k > a { cur[k - 1] } else { f64::INFINITY };
                    let diag = if k > 0 { prev[k - 1] } else { f64::INFINITY };
                    prev[k].min(left).min(diag)
                };
                cur[k] = best + gap_at(i, k, row);
            }
            let row_least = (a..=b).map(|k| cur[k]).fold(f64::INFINITY, f64::min);
            // The gaps are summed in f32 lanes: shave more than their rounding could add.
            bound = deflate((row_least * (1.0 - 2e-4)).sqrt());
            if bound > tau {
                return BoxBound::Done(bound);
            }
            if tau.is_infinite() && i + 1 - from >= BOX_ROWS_BEFORE_TAU && i + 1 < n {
                let costs = cur[a..=b].to_vec();
                if let Ok(mut m) = self.box_rows.lock() {
                    m.insert(
                        key,
                        BoxRows {
                            row: i + 1,
                            first: a,
                            costs,
                        },
                    );
                }
                return BoxBound::Partial(bound);
            }
            for v in &mut prev[prev_range.0..=prev_range.1] {
                *v = f64::INFINITY;
            }
            std::mem::swap(&mut prev, &mut cur);
            prev_range = (a, b);
        }
        // The last row's least cost: every path ends in it.
        BoxBound::Done(bound)
    }

    /// Target `t`'s box gaps for `n` query rows and `segments` segments, made on first use
    /// (empty: each segment's are made as the budget lasts); `None` if another thread holds
    /// them.
    fn box_gaps(
        &self,
        t: usize,
        n: usize,
        segments: usize,
    ) -> Option<std::sync::MutexGuard<'_, Option<BoxGaps>>> {
        let mut kept = self.box_gaps[t].try_lock().ok()?;
        if kept.is_none() {
            *kept = Some(BoxGaps {
                n,
                segments: vec![None; segments],
            });
        }
        Some(kept)
    }

    /// Target `t`'s cost matrix for a query of `n` rows, made on first use; `None` if
    /// another thread holds it (its caller then computes its costs on the spot, the same
    /// values).
    fn cost_matrix(
        &self,
        t: usize,
        n: usize,
    ) -> Option<std::sync::MutexGuard<'_, Option<CostMatrix>>> {
        let mut kept = self.costs[t].try_lock().ok()?;
        if kept.is_none() {
            *kept = Some(CostMatrix::new(n, self.targets[t].series.frames()));
        }
        Some(kept)
    }

    /// Under `STRETCH`, group `it` as one item per start standing for all its lengths, bound
    /// by the least of their bounds: a group holds `m` starts times every length (1,552
    /// windows at n = 240, `STRETCH 20%`, m = 16), and queueing each window made the heap's
    /// pops a sixth of a `STRETCH` search. A start's bound is no higher than any of its
    /// windows', so it is expanded before any of them could have been needed. `ends` is the
    /// group pass's bound per window end, if there was one.
    fn starts_of(
        &self,
        ctx: &Ctx<'_>,
        it: &Item,
        window_bound: &[f64],
        ends: Option<&[f64]>,
    ) -> Vec<Item> {
        let t = it.target as usize;
        let first_start = it.start as usize;
        let q = ctx.query.series.view();
        let starts = self.starts(t, first_start / self.m, *ctx.lens.start());
        if starts.is_empty() {
            return Vec::new();
        }
        let x = &self.targets[t].series;
        let span = self.span(ctx, t, &starts);
        let mut kept = self.cost_matrix(t, q.frames());
        let matrix = kept.as_deref_mut().and_then(Option::as_mut);
        let window = x.window(first_start, span);
        let mut cells = Costs::new(matrix, q, window, first_start, &self.cost_budget);
        starts
            .filter_map(|s| {
                let (kim, pass) = self.lengths_of(ctx, t, s).fold(None, |acc, l| {
                    let kim = lb_kim_in(&mut cells, q.frames(), s - first_start, l);
                    let pass = ends.map_or(0.0, |e| e[s - first_start + l - 1]);
                    let (k0, p0) = acc.unwrap_or((f64::INFINITY, f64::INFINITY));
                    Some((kim.min(k0), pass.min(p0)))
                })?;
                Some(Item {
                    lb: deflate(kim.max(window_bound[s - first_start]).sqrt())
                        .max(pass)
                        .max(it.lb),
                    start: s as u32,
                    len: 0,
                    stage: STARTS,
                    ..*it
                })
            })
            .collect()
    }

    /// The windows of a [`STARTS`] item, each bound by LB_Kim, its start's segment bound (in
    /// the item's own bound) and, for DTW, the one-pass bound of every length at once
    /// ([`dtw_lengths`]). If that pass
    /// abandons above `tau`, no length can come under it: the item goes back into the queue
    /// with its bound raised past `tau`, as an abandoned window does.
    fn lengths_at(&self, ctx: &Ctx<'_>, it: &Item, tau: f64) -> Vec<Item> {
        let (t, s) = (it.target as usize, it.start as usize);
        let lens: Vec<usize> = self.lengths_of(ctx, t, s).collect();
        let (Some(&first), Some(&last)) = (lens.first(), lens.last()) else {
            return Vec::new();
        };
        let target = &self.targets[t];
        let (q, n) = (ctx.query.series.view(), ctx.query.series.frames());
        let mut kept = self.cost_matrix(t, n);
        let matrix = kept.as_deref_mut().and_then(Option::as_mut);
        let window = target.series.window(s, last);
        let mut cells = Costs::new(matrix, q, window, s, &self.cost_budget);
        let all = match ctx.spec.measure {
            Measure::Dtw(_) => {
                match dtw_lengths_in(&mut cells, n, last, ctx.r, first..=last, tau) {
                    Some(v) => Some(v),
                    None => {
                        return vec![Item {
                            lb: it.lb.max(tau.next_up()),
                            ..*it
                        }];
                    }
                }
            }
            _ => None,
        };
        // The start's segment bound is in `it.lb` already ([`Groups::starts_of`] put it
        // there, deflated): `deflate(sqrt(max(kim, wb)))` is `max` of the two deflated
        // roots, both monotone, so leaving `wb` out here gives every window the same bound.
        lens.iter()
            .map(|&l| {
                let kim = lb_kim_in(&mut cells, n, 0, l);
                let pass = all.as_ref().map_or(0.0, |v| deflate(v[l - first]));
                Item {
                    lb: deflate(kim.sqrt()).max(pass).max(it.lb),
                    len: l as u32,
                    stage: 0,
                    ..*it
                }
            })
            .collect()
    }

    /// The lengths searched whose window at start `s` of target `t` fits and does not
    /// overlap the excluded range.
    fn lengths_of<'b>(
        &'b self,
        ctx: &'b Ctx<'_>,
        t: usize,
        s: usize,
    ) -> impl Iterator<Item = usize> + 'b {
        let target = &self.targets[t];
        let frames = target.series.frames();
        ctx.lens.clone().filter(move |&l| {
            s + l <= frames && !target.exclude.is_some_and(|e| s < e.end && e.start < s + l)
        })
    }
}

/// The most consecutive frames of a target the index plan reads at once for a query of `n`
/// frames under `spec`, segments of `m` frames: the longest window, a group's starts with
/// its longest window (a `STRETCH` group's pass), or a sliding-envelope block with its
/// margins. Rows that read this many frames as one slice never build a whole target.
///
/// ```
/// use mocapdb::matching::{Spec, index::longest_read};
///
/// // 240 frames, DTW 10%: a group's 16 starts and its 240-frame windows.
/// assert_eq!(longest_read(240, &Spec::default(), 16), 255);
/// ```
pub fn longest_read(n: usize, spec: &Spec, m: usize) -> usize {
    let band = match spec.measure {
        Measure::Euclid => super::Band::Frames(0),
        Measure::Dtw(b) | Measure::Lcss(b, _) => b,
    };
    let r = band.radius(n);
    let lens = super::lengths(n, spec.measure, spec.stretch);
    let half = lens
        .clone()
        .filter_map(|l| RowBands::new(n, l, r))
        .map(|b| b.half)
        .max()
        .unwrap_or(0);
    (lens.end() + m.saturating_sub(1)).max(SlidingEnvelope::read_len(half))
}

/// Candidate windows of length `l` in a series of `frames` frames, less those overlapping
/// `exclude` (the count the scan plan reaches one window at a time).
pub fn window_count(frames: usize, l: usize, exclude: Option<FrameRange>) -> u64 {
    if frames < l {
        return 0;
    }
    let all = frames - l + 1;
    let Some(e) = exclude else {
        return all as u64;
    };
    // Overlapping starts: e.start - l < s < e.end, within [0, frames - l].
    let lo = (e.start + 1).saturating_sub(l);
    let hi = e.end.min(all);
    (all - hi.saturating_sub(lo)) as u64
}

/// The index plan: the same answer as [`super::scan::scan_top_k`], from `segments[i]`, the
/// MBRs of `targets[i].series`. Missing segments (`None`, or fewer entries than targets) and
/// segments of the wrong shape are built from the series, with the first one's length.
pub fn index_top_k(
    query: &Query,
    targets: &[Target<'_>],
    segments: &[Option<&Segments>],
    spec: &Spec,
) -> (Vec<Match>, Stats) {
    index_top_k_excluding(query, targets, segments, spec, &[])
}

/// The index plan with negative clauses (see [`super::exclude`]).
pub fn index_top_k_excluding(
    query: &Query,
    targets: &[Target<'_>],
    segments: &[Option<&Segments>],
    spec: &Spec,
    exclusions: &[Exclusion<'_>],
) -> (Vec<Match>, Stats) {
    let m = segments
        .iter()
        .flatten()
        .next()
        .map_or(crate::matching::segment::DEFAULT_SEGMENT_FRAMES, |s| {
            s.segment_frames()
        });
    let source = SliceSegments { m, segments };
    index_plan(query, targets, &source, None, spec, exclusions, None)
}

/// The index plan over MBRs from `source`, with the superblocks of the targets `top` covers
/// found through it (the others by the linear pass). `failure`: the slot lazily read data
/// reports errors to; the search stops at its next step once it is set.
pub(crate) fn index_plan(
    query: &Query,
    targets: &[Target<'_>],
    source: &dyn SegmentSource,
    top: Option<&dyn TopLevel>,
    spec: &Spec,
    exclusions: &[Exclusion<'_>],
    failure: Option<&super::rows::Failure>,
) -> (Vec<Match>, Stats) {
    let mut stats = Stats::default();
    let Some(ctx) = Ctx::new(query, targets, spec, false, failure) else {
        return (Vec::new(), stats);
    };
    let m = source.segment_frames().max(1);
    let Some(blocks) = Blocks::new(&ctx, m) else {
        return (Vec::new(), stats);
    };
    let groups = Groups {
        m,
        blocks,
        source,
        built: (0..targets.len())
            .map(|_| std::sync::OnceLock::new())
            .collect(),
        top,
        targets,
        areas: exclusions
            .iter()
            .filter_map(|e| AreaBlocks::of(&ctx, e, m))
            .collect(),
        dropped: std::sync::atomic::AtomicU64::new(0),
        top_nanos: std::sync::atomic::AtomicU64::new(0),
        costs: (0..targets.len())
            .map(|_| std::sync::Mutex::new(None))
            .collect(),
        cost_budget: std::sync::atomic::AtomicUsize::new(COST_MATRIX_BYTES),
        box_gaps: (0..targets.len())
            .map(|_| std::sync::Mutex::new(None))
            .collect(),
        box_rows: std::sync::Mutex::new(std::collections::HashMap::new()),
        envelopes: (0..targets.len())
            .map(|_| std::sync::Mutex::new(Vec::new()))
            .collect(),
    };
    let first = *ctx.lens.start();
    let live: Vec<usize> = (0..targets.len())
        .filter(|&t| targets[t].series.width() == query.series.width)
        .collect();
    for &t in &live {
        let frames = targets[t].series.frames();
        for l in ctx.lens.clone() {
            stats.candidates += window_count(frames, l, targets[t].exclude);
        }
    }
    // The linear pass: every superblock of every target the tree does not cover.
    let linear: Vec<usize> = live
        .iter()
        .copied()
        .filter(|&t| top.is_none_or(|tl| !tl.covers(t)))
        .collect();
    let mut items: Vec<Item> = linear
        .par_iter()
        .flat_map_iter(|&t| {
            let supers = groups.group_count(t, first).div_ceil(SUPER_SEGMENTS);
            let (groups, ctx) = (&groups, &ctx);
            groups.timed(|| {
                (0..supers)
                    .filter_map(|h| {
                        let lb = groups.super_bound(ctx, t, h);
                        (lb <= ctx.within_d).then_some(Item {
                            lb,
                            rank: ctx.rank[t],
                            target: t as u32,
                            start: (h * SUPER_SEGMENTS * m) as u32,
                            len: 0,
                            stage: SUPER,
                        })
                    })
                    .collect::<Vec<_>>()
            })
        })
        .collect();
    stats.supers += linear
        .iter()
        .map(|&t| groups.group_count(t, first).div_ceil(SUPER_SEGMENTS) as u64)
        .sum::<u64>();
    if let Some(tl) = top {
        items.extend(tl.roots());
    }
    stats.groups = live
        .iter()
        .map(|&t| groups.group_count(t, first) as u64)
        .sum();
    stats.lower_bounds += items.len() as u64;
    let found = run(&ctx, items, Some(&groups), exclusions, &mut stats);
    stats.excluded += groups.dropped.load(std::sync::atomic::Ordering::Relaxed);
    stats.top_micros = groups.top_nanos.load(std::sync::atomic::Ordering::Relaxed) / 1000;
    (found, stats)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::matching::Band;
    use crate::matching::distance::Series;

    #[test]
    fn sliding_hulls_equal_the_boxes_hulled_one_by_one() {
        let w = 5;
        for held in 1..40 {
            let lo: Vec<f32> = (0..held * w)
                .map(|i| ((i * 37 % 23) as f32) - 11.0)
                .collect();
            let hi: Vec<f32> = lo
                .iter()
                .enumerate()
                .map(|(i, v)| v + (i % 7) as f32)
                .collect();
            for nb in [1, held, held + 3] {
                let mut s = HullScratch {
                    sel_lo: lo.clone(),
                    sel_hi: hi.clone(),
                    ..HullScratch::default()
                };
                sliding_hulls(&mut s, w, held, nb);
                let (got_lo, got_hi) = (&s.out_lo, &s.out_hi);
                for b in 0..nb {
                    let (a, e) = (b.min(held - 1), (b + SUPER_SEGMENTS).min(held - 1));
                    for c in 0..w {
                        let want_lo = (a..=e).map(|g| lo[g * w + c]).fold(f32::INFINITY, f32::min);
                        let want_hi = (a..=e)
                            .map(|g| hi[g * w + c])
                            .fold(f32::NEG_INFINITY, f32::max);
                        assert_eq!(got_lo[b * w + c], want_lo, "held {held} nb {nb} b {b}");
                        assert_eq!(got_hi[b * w + c], want_hi, "held {held} nb {nb} b {b}");
                    }
                }
            }
        }
    }

    /// Stored MBRs of every column of `raw`, offered in place the way a file database's
    /// are (see `TargetSet::stored_rows`), and their selected copies for the other paths.
    #[derive(Debug)]
    struct InPlace<'a> {
        m: usize,
        raw: &'a [Segments],
        cols: Vec<usize>,
        scales: Vec<f32>,
        copies: &'a [Segments],
    }

    impl SegmentSource for InPlace<'_> {
        fn segment_frames(&self) -> usize {
            self.m
        }

        fn segments(&self, t: usize) -> Option<&Segments> {
            self.copies.get(t)
        }

        fn stored_rows(&self, t: usize, a: usize, b: usize) -> Option<StoredRows<'_>> {
            let s = self.raw.get(t)?;
            let (w, count) = (s.width(), s.count());
            let (a, b) = (a.min(count), b.min(count));
            Some(StoredRows {
                first: a,
                lo: &s.all_lo()[a * w..b * w],
                hi: &s.all_hi()[a * w..b * w],
                stride: w,
                cols: &self.cols,
                scales: &self.scales,
            })
        }
    }

    /// A smooth pseudo-random walk of `frames` frames of `width` columns.
    fn walk(seed: u64, frames: usize, width: usize) -> Vec<f32> {
        let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        let mut step = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 40) as f32 / (1u64 << 24) as f32 - 0.5
        };
        let mut v = vec![0.0f32; width];
        let mut out = Vec::with_capacity(frames * width);
        for _ in 0..frames {
            for c in v.iter_mut() {
                *c += 0.1 * step();
            }
            out.extend_from_slice(&v);
        }
        out
    }

    #[test]
    fn bounds_read_in_place_equal_the_copied_ones() {
        let (m, raw_w) = (16, 4);
        let (cols, scales) = (vec![3, 0, 2], vec![0.5f32, 1.5, 1.0]);
        let base = walk(7, 1200, raw_w);
        // Near-copies of one walk, of several lengths, so that groups open and box bounds,
        // window bounds and group bounds all decide.
        let raws: Vec<Series> = (0..6)
            .map(|k| {
                let frames = 1200 - 97 * k;
                let noise = walk(100 + k as u64, frames, raw_w);
                let data = (0..frames * raw_w)
                    .map(|i| base[i] + 0.02 * noise[i])
                    .collect();
                Series::new(raw_w, data)
            })
            .collect();
        let selected: Vec<Series> = raws
            .iter()
            .map(|r| {
                let data = (0..r.frames())
                    .flat_map(|f| cols.iter().zip(&scales).map(move |(&c, &s)| (f, c, s)))
                    .map(|(f, c, s)| r.data[f * raw_w + c] * s)
                    .collect();
                Series::new(cols.len(), data)
            })
            .collect();
        let raw: Vec<Segments> = raws.iter().map(|r| Segments::of_series(r, m)).collect();
        let copies: Vec<Segments> = selected.iter().map(|s| Segments::of_series(s, m)).collect();
        let targets: Vec<Target<'_>> = selected
            .iter()
            .map(|s| Target {
                name: "t",
                series: s.into(),
                exclude: None,
            })
            .collect();
        let query = Query {
            series: Series::new(
                cols.len(),
                selected[2].data[300 * cols.len()..420 * cols.len()].to_vec(),
            ),
            weight_sum: 1.0,
        };
        let in_place = InPlace {
            m,
            raw: &raw,
            cols,
            scales,
            copies: &copies,
        };
        let refs: Vec<Option<&Segments>> = copies.iter().map(Some).collect();
        let copied = SliceSegments::new(m, &refs);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        for (measure, stretch) in [
            (Measure::Dtw(Band::Percent(10.0)), None),
            (Measure::Dtw(Band::Percent(10.0)), Some(20.0)),
            (Measure::Euclid, None),
        ] {
            let spec = Spec {
                measure,
                k: 5,
                within: None,
                stretch,
            };
            let run = |source: &dyn SegmentSource| {
                one.install(|| index_plan(&query, &targets, source, None, &spec, &[], None))
            };
            let (want, ws) = run(&copied);
            let (got, gs) = run(&in_place);
            assert_eq!(got, want, "{spec:?}");
            let counts = |s: &Stats| (s.lower_bounds, s.exact, s.abandoned, s.groups, s.expanded);
            assert_eq!(counts(&gs), counts(&ws), "{spec:?}");
            assert!(
                ws.expanded > 0 && ws.groups > ws.expanded,
                "{spec:?}: {ws:?}"
            );
        }
    }

    #[test]
    fn window_count_matches_enumeration() {
        for frames in 0usize..30 {
            for l in 1usize..12 {
                for ex in [
                    None,
                    Some((0, 3)),
                    Some((5, 9)),
                    Some((20, 40)),
                    Some((2, 3)),
                ] {
                    let ex = ex.map(|(a, b)| FrameRange { start: a, end: b });
                    let want = (0..(frames + 1).saturating_sub(l))
                        .filter(|&s| !ex.is_some_and(|e| s < e.end && e.start < s + l))
                        .count() as u64;
                    assert_eq!(window_count(frames, l, ex), want, "{frames} {l} {ex:?}");
                }
            }
        }
    }
}
