//! The sequential scan plan: every candidate window, a staged lower-bound cascade, exact
//! distances with early abandoning, and the exact stopping rule of [`super`].

use super::exclude::Exclusion;
use super::{Match, Measure, Query, Spec, Stats, Target, accept, lengths, score_scale};
use crate::matching::distance::lcss::{Accept, lcss_admitted};
use crate::matching::distance::{Series, dtw, euclid};
use crate::matching::lower_bound::{QueryEnvelope, RowBands, SeriesEnvelope, lb_kim, suffix_sums};
use crate::matching::rows::Rows;
use crate::model::motion::FrameRange;
use rayon::prelude::*;
use std::cmp::Ordering;
use std::collections::{BTreeMap, BinaryHeap, HashMap};

/// A queued candidate: its current lower bound (distance units), identity and cascade stage.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Item {
    pub(crate) lb: f64,
    pub(crate) rank: u32,
    pub(crate) target: u32,
    pub(crate) start: u32,
    pub(crate) len: u32,
    pub(crate) stage: u8,
}

impl PartialEq for Item {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Item {}
impl PartialOrd for Item {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Item {
    /// Reversed for a min-heap on (lb, name rank, start, len).
    fn cmp(&self, o: &Self) -> Ordering {
        o.lb.total_cmp(&self.lb)
            .then(o.rank.cmp(&self.rank))
            .then(o.start.cmp(&self.start))
            .then(o.len.cmp(&self.len))
    }
}

/// Bounds (summed in `f64`) and exact distances (cell costs summed in `f32`) round
/// differently; shaving a relative 1e-5 off every bound, far above `f32` rounding of a
/// cell sum, keeps a bound from ever rising above an equal distance.
pub(crate) fn deflate(lb: f64) -> f64 {
    lb * (1.0 - 1e-5)
}

/// Items popped per step of the search, worked on in parallel when they hold enough work.
/// W-1M DTW at 2 threads, total over 50 clips in alternating runs on a busy machine: 4,030-4,764
/// ms at 64, against 4,496-5,322 at 32, 5,521-5,836 at 16 and 4,086-4,405 at 128 (fewer runs).
/// Every item of a step is bounded against the k-th distance from before the step, so a
/// larger batch wastes more work on items the step's own results would have pruned.
const BATCH: usize = 64;

/// The ranking order `(D, name, s, L)`.
fn cmp_matches(a: &Match, b: &Match, targets: &[Target<'_>]) -> Ordering {
    a.distance
        .total_cmp(&b.distance)
        .then_with(|| targets[a.target].name.cmp(targets[b.target].name))
        .then(a.start.cmp(&b.start))
        .then(a.len.cmp(&b.len))
}

/// Orders matches by `(D, name, s, L)`.
pub fn sort_matches(v: &mut [Match], targets: &[Target<'_>]) {
    v.sort_by(|a, b| cmp_matches(a, b, targets));
}

/// What both plans share for one search: the query's envelopes and the stopping data.
pub(crate) struct Ctx<'a> {
    pub(crate) query: &'a Query,
    pub(crate) targets: &'a [Target<'a>],
    pub(crate) spec: &'a Spec,
    pub(crate) n: usize,
    pub(crate) r: usize,
    pub(crate) scale: f64,
    /// `WITHIN` in distance units (infinite if absent).
    pub(crate) within_d: f64,
    /// Each target's index in the whole search's targets, which the negative clauses count
    /// in, where `targets` is a batch of them (the scan plan's, see [`scan_in_batches`]).
    pub(crate) global: Option<&'a [usize]>,
    /// The window lengths searched.
    pub(crate) lens: std::ops::RangeInclusive<usize>,
    /// Each target's rank in name order (orders ties).
    pub(crate) rank: Vec<u32>,
    pub(crate) envelopes: Vec<QueryEnvelope>,
    /// Per window length (from the shortest): the rows' bands, if every row has one.
    bands: Vec<Option<RowBands>>,
    /// Per envelope half-width in use: each target's sliding envelope (DTW scan plan only).
    series_env: BTreeMap<usize, Vec<SeriesEnvelope>>,
    /// Envelope half-widths are rounded up to multiples of this (see [`MAX_ENVELOPES`]).
    half_step: usize,
    /// Build candidate envelopes per window instead (index plan).
    local_rows: bool,
    /// LCSS: the values matching the query's, and per window length the envelope widened
    /// by epsilon (see `distance::lcss::Accept`).
    lcss: Option<(Accept, Vec<Accept>)>,
    /// Where lazily read rows report a read error: the search stops once it is set.
    pub(crate) failure: Option<&'a super::rows::Failure>,
}

/// The most distinct sliding envelopes built per target. `STRETCH` gives each window length
/// its own band half-width; an envelope of a wider half contains the narrower one's, so its
/// bound is smaller and still a lower bound. Rounding the widths up to a few steps keeps the
/// memory at a few copies of the targets (361 lengths of a 300-frame clip at 60% asked for
/// 361 envelopes per target: gigabytes) for slightly looser bounds.
const MAX_ENVELOPES: usize = 8;

impl<'a> Ctx<'a> {
    /// The shared data of a search, or `None` if it has no candidates at all. The sliding
    /// target envelopes (`series_envelopes`) cost a pass over every target: the scan plan
    /// builds them, the index plan does without.
    pub(crate) fn new(
        query: &'a Query,
        targets: &'a [Target<'a>],
        spec: &'a Spec,
        series_envelopes: bool,
        failure: Option<&'a super::rows::Failure>,
    ) -> Option<Ctx<'a>> {
        let n = query.series.frames();
        if n == 0 || spec.k == 0 {
            return None;
        }
        let band = match spec.measure {
            Measure::Euclid => crate::matching::Band::Frames(0),
            Measure::Dtw(b) | Measure::Lcss(b, _) => b,
        };
        let r = band.radius(n);
        let lens = lengths(n, spec.measure, spec.stretch);
        let scale = score_scale(spec.measure, n, query.weight_sum);
        let within_d = spec.within.map_or(f64::INFINITY, |w| w * scale);
        let q = query.series.view();
        let envelopes: Vec<QueryEnvelope> =
            lens.clone().map(|l| QueryEnvelope::new(q, l, r)).collect();
        let bands: Vec<Option<RowBands>> = lens.clone().map(|l| RowBands::new(n, l, r)).collect();
        let mut series_env: BTreeMap<usize, Vec<SeriesEnvelope>> = BTreeMap::new();
        let widest = bands.iter().flatten().map(|b| b.half).max().unwrap_or(0);
        let half_step = widest.div_ceil(MAX_ENVELOPES).max(1);
        if series_envelopes && matches!(spec.measure, Measure::Dtw(_)) {
            for half in bands
                .iter()
                .flatten()
                .map(|b| b.half.next_multiple_of(half_step))
            {
                if failure.is_some_and(|f| f.is_set()) {
                    return None;
                }
                series_env.entry(half).or_insert_with(|| {
                    targets
                        .iter()
                        .map(|t| SeriesEnvelope::new(t.series.whole(), half))
                        .collect()
                });
            }
        }
        let lcss = match spec.measure {
            Measure::Lcss(_, eps) => Some((
                Accept::of_values(q, eps),
                envelopes.iter().map(|e| e.lcss_accept(eps)).collect(),
            )),
            _ => None,
        };
        let mut order: Vec<usize> = (0..targets.len()).collect();
        order.sort_by(|&a, &b| targets[a].name.cmp(targets[b].name));
        let mut rank = vec![0u32; targets.len()];
        for (k, &t) in order.iter().enumerate() {
            rank[t] = k as u32;
        }
        Some(Ctx {
            query,
            targets,
            spec,
            n,
            r,
            scale,
            within_d,
            global: None,
            lens,
            rank,
            envelopes,
            bands,
            series_env,
            half_step,
            local_rows: !series_envelopes,
            lcss,
            failure,
        })
    }

    pub(crate) fn env(&self, len: usize) -> &QueryEnvelope {
        let first = self.envelopes[0].len;
        &self.envelopes[len - first]
    }

    /// True if `batch` holds enough work to hand to the thread pool: waking the other
    /// threads costs more than a few cheap bounds, and most batches of a selective query are
    /// a handful of them. Work is counted in half passes of `n x width` cell costs: one for
    /// a superblock, four for a group, two for LB_Keogh, and a banded DTW's `2 (2 r + 1)` for
    /// an exact distance. Only the timing depends on this: the merge runs in pop order.
    fn worth_parallel(&self, batch: &[Item]) -> bool {
        let dtw = match self.spec.measure {
            Measure::Euclid => 1,
            Measure::Dtw(_) | Measure::Lcss(..) => 2 * self.r + 1,
        };
        let passes: usize = batch
            .iter()
            .map(|it| match it.stage {
                NODE => 0,
                SUPER | LEAF => 1,
                // A start's lengths are bounded by one pass over their union band.
                STARTS => 4 * dtw,
                GROUP => 4,
                0 if !matches!(self.spec.measure, Measure::Euclid) => 2,
                _ => 2 * dtw,
            })
            .sum();
        passes >= PARALLEL_MIN_WORK
    }

    /// The candidate-envelope per-row bound terms of a window (DTW, any length).
    fn row_bounds(&self, it: &Item, groups: Option<&dyn Expand>) -> Option<Vec<f64>> {
        let first = self.envelopes[0].len;
        let bands = self.bands.get(it.len as usize - first)?.as_ref()?;
        let mut rows = vec![0.0; self.n];
        let q = self.query.series.view();
        if groups.is_some_and(|g| g.window_rows(self, it, bands, &mut rows).is_some()) {
            return Some(rows);
        }
        if self.local_rows {
            // The index plan has no whole-target envelopes: build the window's own, which
            // is at least as tight (it sees only the window's frames).
            let t = &self.targets[it.target as usize];
            let x = t.series.window(it.start as usize, it.len as usize);
            SeriesEnvelope::window_rows(x, q, bands, &mut rows);
        } else {
            let half = bands.half.next_multiple_of(self.half_step);
            let se = self.series_env.get(&half)?.get(it.target as usize)?;
            se.lb_rows_banded(q, it.start as usize, bands, &mut rows);
        }
        Some(rows)
    }

    /// Index plan, DTW: the candidate-envelope bound of a window that passed LB_Keogh, and
    /// straight on to the exact distance (abandoning with those rows) if it stays below `tau`.
    fn reverse_or_exact(&self, it: &Item, tau: f64, by: Exacting<'_>) -> Step {
        let Some(rows) = self.row_bounds(it, by.groups) else {
            return self.exact_unless_dropped(it, tau, by);
        };
        let lb = deflate(rows.iter().sum::<f64>().sqrt()).max(it.lb);
        if lb > tau {
            return Step::Refined(lb, REVERSED);
        }
        if self.dropped(it, by.exclusions) {
            return Step::Dropped;
        }
        let suffix = suffix_sums(&rows);
        Step::Exact(self.exact_dtw(it, tau, Some(&suffix), by.groups))
    }

    /// The window's exact DTW, abandoning above `tau` with the rows' `suffix` bounds: its
    /// costs from the index plan's matrix of the target where there is one (the same
    /// values), else computed on the spot.
    fn exact_dtw(
        &self,
        it: &Item,
        tau: f64,
        suffix: Option<&[f64]>,
        groups: Option<&dyn Expand>,
    ) -> Option<f64> {
        if let Some(g) = groups {
            return g.exact_dtw(self, it, tau, suffix);
        }
        let t = &self.targets[it.target as usize];
        let x = t.series.window(it.start as usize, it.len as usize);
        dtw(self.query.series.view(), x, self.r, tau, suffix)
    }

    /// A stronger lower bound (stage 0 -> 1).
    /// The bound may stop summing once it passes `tau` (a partial sum is still a bound).
    fn refine(&self, it: &Item, tau: f64) -> f64 {
        let t = &self.targets[it.target as usize];
        let x = t.series.window(it.start as usize, it.len as usize);
        match self.spec.measure {
            Measure::Euclid => it.lb,
            Measure::Dtw(_) => {
                // Squared units; a little above tau so the deflated bound still passes it.
                let stop = if tau.is_finite() {
                    tau * tau * 1.001
                } else {
                    f64::INFINITY
                };
                let mut lb = self.env(it.len as usize).lb(x, stop);
                if !self.local_rows
                    && let Some(rows) = self.row_bounds(it, None)
                {
                    lb = lb.max(rows.iter().sum());
                }
                deflate(lb.sqrt()).max(it.lb)
            }
            Measure::Lcss(..) => {
                let Some((_, envelopes)) = &self.lcss else {
                    return it.lb;
                };
                let first = self.envelopes[0].len;
                let ub = envelopes[it.len as usize - first]
                    .count_admitted(x)
                    .min(self.n)
                    .min(it.len as usize);
                deflate(1.0 - ub as f64 / self.n.max(it.len as usize) as f64).max(it.lb)
            }
        }
    }

    /// The window's target as the negative clauses count it.
    fn global_target(&self, it: &Item) -> usize {
        let t = it.target as usize;
        self.global.map_or(t, |g| g[t])
    }

    /// True if a negative clause's cheap test drops the window.
    fn surely_dropped(&self, it: &Item, exclusions: &[Exclusion<'_>]) -> bool {
        exclusions.iter().any(|e| {
            e.surely_drops(
                self.global_target(it),
                it.start as usize,
                it.len as usize,
                self.spec.measure,
            )
        })
    }

    /// True if a negative clause drops the window.
    fn dropped(&self, it: &Item, exclusions: &[Exclusion<'_>]) -> bool {
        exclusions.iter().any(|e| {
            e.drops(
                self.global_target(it),
                it.start as usize,
                it.len as usize,
                self.spec.measure,
            )
        })
    }

    /// The exact distance of a window no negative clause drops. The clauses are asked first:
    /// a dropped window leaves the ranking whatever its distance, and the near copies of the
    /// query that a clause drops are the very windows that pass every bound, so asking first
    /// saves their exact distances (a small share of an `EXCLUDE` search as measured,
    /// docs/design.md 9.6).
    fn exact_unless_dropped(&self, it: &Item, tau: f64, by: Exacting<'_>) -> Step {
        // An abandoned window comes back at stage `ABANDONED`, already asked.
        if it.stage != ABANDONED && self.dropped(it, by.exclusions) {
            Step::Dropped
        } else {
            Step::Exact(self.exact(it, tau, by.groups))
        }
    }

    /// The exact distance, or `None` if abandoned above `tau`.
    fn exact(&self, it: &Item, tau: f64, groups: Option<&dyn Expand>) -> Option<f64> {
        let t = &self.targets[it.target as usize];
        let (s, l) = (it.start as usize, it.len as usize);
        let x = t.series.window(s, l);
        let q = self.query.series.view();
        match self.spec.measure {
            Measure::Euclid => euclid(q, x, tau),
            Measure::Dtw(_) => {
                let suffix = self.row_bounds(it, groups).map(|rows| suffix_sums(&rows));
                self.exact_dtw(it, tau, suffix.as_deref(), groups)
            }
            Measure::Lcss(..) => self
                .lcss
                .as_ref()
                .map(|(query, _)| lcss_admitted(query, x, self.r).1),
        }
    }
}

/// Runs the scan plan: the exact top-k of `spec` for `query` over `targets`.
pub fn scan_top_k(query: &Query, targets: &[Target<'_>], spec: &Spec) -> (Vec<Match>, Stats) {
    scan_top_k_excluding(query, targets, spec, &[])
}

/// The scan plan with negative clauses (see [`super::exclude`]): a candidate any of them drops
/// leaves the ranking before acceptance.
pub fn scan_top_k_excluding(
    query: &Query,
    targets: &[Target<'_>],
    spec: &Spec,
    exclusions: &[Exclusion<'_>],
) -> (Vec<Match>, Stats) {
    scan_top_k_with(query, targets, spec, exclusions, None)
}

/// Bytes of rows, sliding envelopes and first-stage candidates the scan plan holds at once.
/// The scan reads every frame, and it used to hold all of them with their envelopes: a query
/// `USING SCAN` on the 1.85 GB, 1 M-frame database of docs/design.md 9.10 peaked at 4.0 GiB
/// of anonymous memory, and under `STRETCH 20%` at 11.4 GiB, so a 3 M-frame library would not
/// have fitted in 24 GiB. Past this budget the targets are scanned in batches, each batch's
/// rows built, used and dropped, the k-th distance found so far pruning the next (design
/// 9.3). At 256 MiB the first batch of a `STRETCH` scan held too few of the clip's near
/// copies, and it computed 2.5x the exact distances it computes at 1 GiB (175.8 against
/// 72.1 s at 1 M frames); plain DTW took 11.7 against 9.3 s.
pub const SCAN_BATCH_BYTES: usize = 1 << 30;

/// [`scan_top_k_excluding`] that stops early once `failure` is set (a failed lazy read, or a
/// cancellation): the caller must then discard the answer. Memory stays within about
/// [`SCAN_BATCH_BYTES`] beyond the targets' own rows.
pub fn scan_top_k_with(
    query: &Query,
    targets: &[Target<'_>],
    spec: &Spec,
    exclusions: &[Exclusion<'_>],
    failure: Option<&super::rows::Failure>,
) -> (Vec<Match>, Stats) {
    scan_in_batches(query, targets, spec, exclusions, failure, SCAN_BATCH_BYTES)
}

/// The scan in batches of targets of about `budget` bytes each (see [`SCAN_BATCH_BYTES`]).
///
/// A first pass reads each target once for a cheap guess of how near it comes to the clip
/// (see [`nearness`]), its rows dropped after. The targets are then
/// searched in batches in that order, so the first batch holds the clip's likeliest matches
/// and its k-th distance prunes every later batch: searched in catalog order instead, batches
/// far from the clip found their own top k, and a 1 M-frame `ON angles` query computed
/// 122,169 exact distances where the scan in one piece computed 413.
///
/// Exact because trivial matches are suppressed within a target only: a target's accepted
/// windows, in answer order, are the same whichever other targets are searched beside it,
/// so every match of the whole answer is among the first `k` of its own batch's answer, and
/// the first `k` of the batches' answers merged in answer order are the whole answer. A
/// window farther than the k-th distance found so far can neither enter the answer nor
/// suppress one that could (it sorts after both), so each batch searches within it.
pub(crate) fn scan_in_batches(
    query: &Query,
    targets: &[Target<'_>],
    spec: &Spec,
    exclusions: &[Exclusion<'_>],
    failure: Option<&super::rows::Failure>,
    budget: usize,
) -> (Vec<Match>, Stats) {
    let per_frame = batch_bytes_per_frame(query, spec);
    let all: Vec<usize> = (0..targets.len()).collect();
    if batches(&all, targets, per_frame, budget).len() <= 1 {
        return scan_batch(
            query,
            targets,
            spec,
            exclusions,
            failure,
            None,
            f64::INFINITY,
        );
    }
    // One target's rows at a time per thread, dropped once guessed.
    let near: Vec<f64> = targets
        .par_iter()
        .map(|t| {
            if failure.is_some_and(|f| f.is_set()) {
                return f64::INFINITY;
            }
            let held = t.series.detached();
            let rows = held.as_ref().map_or(t.series, Rows::Whole);
            nearness(query, rows, t.exclude, spec.measure)
        })
        .collect();
    if failure.is_some_and(|f| f.is_set()) {
        return (Vec::new(), Stats::default());
    }
    let mut order = all;
    order.sort_by(|&a, &b| near[a].total_cmp(&near[b]).then(a.cmp(&b)));
    let mut found: Vec<Match> = Vec::new();
    let mut stats = Stats::default();
    for batch in batches(&order, targets, per_frame, budget) {
        if failure.is_some_and(|f| f.is_set()) {
            return (Vec::new(), stats);
        }
        let kth = kth_distance(&found, spec.k);
        let held: Vec<Option<Series>> = batch
            .par_iter()
            .map(|&t| targets[t].series.detached())
            .collect();
        let sub: Vec<Target<'_>> = batch
            .iter()
            .zip(&held)
            .map(|(&t, h)| Target {
                series: h.as_ref().map_or(targets[t].series, Rows::Whole),
                ..targets[t]
            })
            .collect();
        let (more, s) = scan_batch(query, &sub, spec, exclusions, failure, Some(&batch), kth);
        stats.add(&s);
        found.extend(more.into_iter().map(|m| Match {
            target: batch[m.target],
            ..m
        }));
        sort_matches(&mut found, targets);
        found.truncate(spec.k);
    }
    (found, stats)
}

/// The k-th distance of `accepted` (in answer order), infinite while it holds fewer than `k`.
fn kth_distance(accepted: &[Match], k: usize) -> f64 {
    match k.checked_sub(1).and_then(|i| accepted.get(i)) {
        Some(m) => m.distance,
        None => f64::INFINITY,
    }
}

/// A cheap guess of how near a target comes to the clip, which orders the scan's batches
/// (any order is exact; a good one is fast): the least first-stage bound over windows of
/// the clip's length, one start in eight of the clip's length, a tiny share of the windows
/// the scan bounds. Under LCSS, whose first stage is 0, the least count-of-admitted bound.
fn nearness(query: &Query, rows: Rows<'_>, exclude: Option<FrameRange>, measure: Measure) -> f64 {
    let q = query.series.view();
    let n = q.frames();
    if rows.width() != query.series.width || n == 0 || rows.frames() < n {
        return f64::INFINITY;
    }
    let envelope = match measure {
        Measure::Lcss(b, eps) => {
            let env = QueryEnvelope::new(q, n, b.radius(n));
            Some(env.lcss_accept(eps))
        }
        _ => None,
    };
    let step = (n / 8).max(1);
    (0..=rows.frames() - n)
        .step_by(step)
        .filter(|&s| !exclude.is_some_and(|e| s < e.end && e.start < s + n))
        .map(|s| {
            let x = rows.window(s, n);
            match &envelope {
                Some(accept) => 1.0 - accept.count_admitted(x).min(n) as f64 / n as f64,
                None => lb_kim(q, x),
            }
        })
        .fold(f64::INFINITY, f64::min)
}

/// Bytes a batch holds per target frame: its rows and sliding envelopes, and its candidates.
fn batch_bytes_per_frame(query: &Query, spec: &Spec) -> usize {
    let lens = lengths(query.series.frames(), spec.measure, spec.stretch).count();
    let envelopes = match spec.measure {
        Measure::Dtw(_) => lens.min(MAX_ENVELOPES),
        _ => 0,
    };
    let row = query.series.width * std::mem::size_of::<f32>();
    row * (1 + 2 * envelopes) + lens * std::mem::size_of::<Item>()
}

/// `order` cut into runs whose targets take about `budget` bytes each at `per_frame` bytes
/// a frame (at least one target per run).
fn batches(
    order: &[usize],
    targets: &[Target<'_>],
    per_frame: usize,
    budget: usize,
) -> Vec<Vec<usize>> {
    let mut out: Vec<Vec<usize>> = Vec::new();
    let (mut run, mut bytes) = (Vec::new(), 0usize);
    for &t in order {
        let b = targets[t].series.frames().saturating_mul(per_frame);
        if !run.is_empty() && bytes.saturating_add(b) > budget {
            out.push(std::mem::take(&mut run));
            bytes = 0;
        }
        run.push(t);
        bytes = bytes.saturating_add(b);
    }
    if !run.is_empty() {
        out.push(run);
    }
    out
}

/// Stage 0 of one target: LB_Kim (DTW, Euclid) or 0 (LCSS) for each of its candidate
/// windows, those within the search's `within_d` as items of target index `ti`.
fn first_stage(ctx: &Ctx<'_>, t: &Target<'_>, ti: usize, stats: &mut Stats) -> Vec<Item> {
    let q = ctx.query.series.view();
    let frames = t.series.frames();
    let mut items = Vec::new();
    if t.series.width() != ctx.query.series.width {
        return items;
    }
    for l in ctx.lens.clone() {
        if l > frames {
            continue;
        }
        for s in 0..=frames - l {
            if t.exclude.is_some_and(|e| s < e.end && e.start < s + l) {
                continue;
            }
            stats.candidates += 1;
            let lb = match ctx.spec.measure {
                Measure::Lcss(..) => 0.0,
                _ => {
                    stats.lower_bounds += 1;
                    deflate(lb_kim(q, t.series.window(s, l)).sqrt())
                }
            };
            if lb <= ctx.within_d {
                items.push(Item {
                    lb,
                    rank: ctx.rank[ti],
                    target: ti as u32,
                    start: s as u32,
                    len: l as u32,
                    stage: 0,
                });
            }
        }
    }
    items
}

/// The scan of `targets` in one piece: stage 0 for every window, then the search, within
/// `bound` (besides `WITHIN`). `global` gives each target's index in the whole search, which
/// the negative clauses count in, when `targets` is a batch of it.
fn scan_batch(
    query: &Query,
    targets: &[Target<'_>],
    spec: &Spec,
    exclusions: &[Exclusion<'_>],
    failure: Option<&super::rows::Failure>,
    global: Option<&[usize]>,
    bound: f64,
) -> (Vec<Match>, Stats) {
    let mut stats = Stats::default();
    let Some(mut ctx) = Ctx::new(query, targets, spec, true, failure) else {
        return (Vec::new(), stats);
    };
    ctx.global = global;
    ctx.within_d = ctx.within_d.min(bound);
    let mut items = Vec::new();
    for (ti, t) in targets.iter().enumerate() {
        if ctx.failure.is_some_and(|f| f.is_set()) {
            return (Vec::new(), stats);
        }
        items.extend(first_stage(&ctx, t, ti, &mut stats));
    }
    let found = run(&ctx, items, None, exclusions, &mut stats);
    (found, stats)
}

/// Expands a group item (stage [`GROUP`]) into its window items (or its [`STARTS`] items),
/// a [`STARTS`] item into its windows, or a superblock (stage [`SUPER`]) into its groups: the
/// index plan's hook.
pub(crate) trait Expand: Sync {
    /// The windows of group `it`, each with a bound no lower than the group's. `tau` is the
    /// search's current threshold: an expansion may abandon above it, handing back the item
    /// itself with its bound raised past it (requeued, not final: see the module docs).
    fn expand(&self, ctx: &Ctx<'_>, it: &Item, tau: f64) -> Vec<Item>;

    /// The exact DTW of window `it` as [`dtw`] gives it (`None` if abandoned above `tau`,
    /// `suffix` the rows' bounds to abandon with), its costs read from and kept in the
    /// target's cost matrix where the plan has one.
    fn exact_dtw(&self, ctx: &Ctx<'_>, it: &Item, tau: f64, suffix: Option<&[f64]>) -> Option<f64>;

    /// The candidate envelope bound's per-row terms of window `it` (the same values as the
    /// window's own envelope gives) into `rows`, and their sum; `None` (rows unspecified)
    /// where the plan keeps no envelope to read them from.
    fn window_rows(
        &self,
        ctx: &Ctx<'_>,
        it: &Item,
        bands: &RowBands,
        rows: &mut [f64],
    ) -> Option<f64>;
}

/// What a window's exact distance is asked with: the negative clauses, which may drop it
/// first, and the index plan's hook, whose cost matrices its exact DTW reads (the scan plan
/// has none and computes its costs on the spot).
#[derive(Clone, Copy)]
struct Exacting<'a> {
    exclusions: &'a [Exclusion<'a>],
    groups: Option<&'a dyn Expand>,
}

/// The stage of a window whose exact distance was abandoned above an earlier `tau`.
const ABANDONED: u8 = 2;

/// The stage of an item standing for a group of windows (index plan).
pub(crate) const GROUP: u8 = 3;
/// The stage of an item standing for a superblock of groups (index plan).
pub(crate) const SUPER: u8 = 4;

/// The stage of a window whose candidate-envelope bound (index plan) is known.
const REVERSED: u8 = 5;
/// The stage of an item standing for every window length at one start (index plan, more
/// than one length: `STRETCH`).
pub(crate) const STARTS: u8 = 6;
/// The stage of an item standing for a node of the index plan's top level (the R-tree):
/// `target` and `start` hold its page, `len` its level.
pub(crate) const NODE: u8 = 7;
/// The stage of a superblock reached through the top level, bounded by its key only: the
/// full superblock bound is computed when it is popped.
pub(crate) const LEAF: u8 = 8;
/// The stage of a group (under DTW) whose bound is the DTW of the query against its
/// segments' boxes: it is opened when popped again.
pub(crate) const BOXED: u8 = 9;

/// The least work, in half passes of `n x width` cell costs, that a batch must hold to run on
/// the thread pool (see `Ctx::worth_parallel`). W-1M DTW at 2 threads, medians of 50 queries
/// in alternating runs: 45.9, 44.8, 54.3 and 50.4 ms at 16, against 59.6 and 65.7 when every
/// batch went to the pool, 59.3 and 61.7 at 8, 72.3 and 64.4 at 32.
const PARALLEL_MIN_WORK: usize = 16;

/// What a worker did to one item.
enum Step {
    Refined(f64, u8),
    Exact(Option<f64>),
    /// A candidate a negative clause drops, asked before its exact distance.
    Dropped,
    Expanded(Vec<Item>),
}

/// The best-first search shared by both plans: pops items in bound order, tightens bounds
/// stage by stage, computes exact distances, and stops by the rule of [`super`].
pub(crate) fn run(
    ctx: &Ctx<'_>,
    items: Vec<Item>,
    groups: Option<&dyn Expand>,
    exclusions: &[Exclusion<'_>],
    stats: &mut Stats,
) -> Vec<Match> {
    let (spec, targets, n, within_d) = (ctx.spec, ctx.targets, ctx.n, ctx.within_d);
    let mut heap = BinaryHeap::from(items);
    let mut computed: Vec<Match> = Vec::new();
    let mut accepted: Vec<Match> = Vec::new();
    // Windows set aside under an accepted match they cannot outrank (see `park_under`), by
    // that match's (target, start, length); back into the queue if it stops being accepted.
    let mut parked: HashMap<(usize, usize, usize), Vec<Item>> = HashMap::new();
    while let Some(&top) = heap.peek() {
        if ctx.failure.is_some_and(|f| f.is_set()) {
            break;
        }
        let t_cur = kth_distance(&accepted, spec.k);
        if top.lb > t_cur || top.lb > within_d {
            break;
        }
        // Pop a batch of items that are all still live, and work on them in parallel. Doing
        // an item the sequential order would have pruned later wastes time, never exactness;
        // the merge below runs in pop order, so results do not depend on thread timing.
        // Accepted matches below every bound still queued are final: nothing computed later
        // can sort before them. A window within the trivial-match radius of one of them can
        // never be accepted (it sorts after it), nor suppress anything: drop it unseen.
        let frontier = top.lb;
        let radius = super::trivial_radius(n);
        let shadowed = |it: &Item| {
            (it.stage < GROUP || it.stage == STARTS)
                && accepted.iter().any(|a| {
                    a.distance < frontier
                        && a.target == it.target as usize
                        && a.start.abs_diff(it.start as usize) <= radius
                })
        };
        // A window (or a start's windows) within the trivial-match radius of an accepted
        // match whose distance is below the window's bound sorts after that match, so while
        // the match stays accepted the window is suppressed, whatever its distance: it waits,
        // uncomputed. Should the match be suppressed or pushed out of the top k, its waiting
        // windows go back into the queue. When the search stops, every waiting window lies
        // under a match of the answer, which it cannot change: it sorts after that match and
        // would be suppressed by it, and a suppressed window suppresses nothing.
        let park_under = |it: &Item| -> Option<(usize, usize, usize)> {
            if !matches!(it.stage, 0 | 1 | ABANDONED | REVERSED | STARTS) {
                return None;
            }
            accepted
                .iter()
                .find(|a| {
                    a.target == it.target as usize
                        && a.start.abs_diff(it.start as usize) <= radius
                        && it.lb > a.distance
                })
                .map(|a| (a.target, a.start, a.len))
        };
        let mut batch = Vec::with_capacity(BATCH);
        while batch.len() < BATCH {
            match heap.peek() {
                Some(it) if it.lb <= t_cur && it.lb <= within_d => {
                    let Some(it) = heap.pop() else { break };
                    if shadowed(&it) {
                        continue;
                    }
                    match park_under(&it) {
                        Some(key) => parked.entry(key).or_default().push(it),
                        None => batch.push(it),
                    }
                }
                _ => break,
            }
        }
        let tau = t_cur.min(within_d);
        // A window within the trivial-match radius of an accepted match matters only if it
        // comes under that match's distance: above it, it sorts after the match and is
        // suppressed while the match stays accepted (and waits, parked, as above). So its
        // bounds and its exact distance may stop there; an abandoned window goes back into
        // the queue just above it, a true bound, and parks under the match when popped.
        let tau_of = |it: &Item| {
            accepted
                .iter()
                .filter(|a| {
                    a.target == it.target as usize && a.start.abs_diff(it.start as usize) <= radius
                })
                .fold(tau, |t, a| t.min(a.distance))
        };
        let by = Exacting { exclusions, groups };
        let step = |it: &Item| match (it.stage, groups) {
            (GROUP | SUPER | STARTS | NODE | LEAF | BOXED, Some(g)) => {
                Step::Expanded(g.expand(ctx, it, tau))
            }
            // A window a negative clause certainly drops leaves before any bound is computed:
            // under EXCLUDE the best candidates are mostly those it drops.
            (0, _) if ctx.surely_dropped(it, exclusions) => Step::Dropped,
            (0, _) if !matches!(spec.measure, Measure::Euclid) => {
                Step::Refined(ctx.refine(it, tau_of(it)), 1)
            }
            (1, _) if ctx.local_rows && matches!(spec.measure, Measure::Dtw(_)) => {
                ctx.reverse_or_exact(it, tau_of(it), by)
            }
            _ => ctx.exact_unless_dropped(it, tau_of(it), by),
        };
        let work: Vec<Step> = if ctx.worth_parallel(&batch) {
            batch.par_iter().map(step).collect()
        } else {
            batch.iter().map(step).collect()
        };
        let mut dirty = false;
        for (mut it, step) in batch.into_iter().zip(work) {
            match step {
                Step::Expanded(windows) => {
                    match it.stage {
                        // A group only re-queued with its box bound (or part of it) is not
                        // opened yet.
                        GROUP
                            if !matches!(windows.as_slice(),
                                [w] if w.stage == BOXED || w.stage == GROUP) =>
                        {
                            stats.expanded += 1
                        }
                        BOXED => stats.expanded += 1,
                        NODE => {
                            stats.nodes += 1;
                            stats.tree_entries += windows.len() as u64;
                        }
                        LEAF => {
                            stats.leaves += 1;
                            stats.supers += 1;
                        }
                        _ => {}
                    }
                    let bounds = !matches!(spec.measure, Measure::Lcss(..))
                        || matches!(it.stage, SUPER | LEAF);
                    if bounds && it.stage != NODE {
                        stats.lower_bounds += windows.len() as u64;
                    }
                    heap.extend(windows.into_iter().filter(|w| w.lb <= within_d));
                }
                Step::Refined(lb, stage) => {
                    stats.lower_bounds += 1;
                    it.lb = lb;
                    it.stage = stage;
                    if it.lb <= within_d {
                        heap.push(it);
                    }
                }
                Step::Exact(None) => {
                    stats.exact += 1;
                    stats.abandoned += 1;
                    // Abandoned: D > tau strictly. Not final (see the module docs): requeue
                    // just above tau, so the stopping rule (bound > T) can pass it when T
                    // stays put.
                    it.lb = it.lb.max(tau_of(&it).next_up());
                    it.stage = ABANDONED;
                    if it.lb <= within_d {
                        heap.push(it);
                    }
                }
                Step::Dropped => stats.excluded += 1,
                Step::Exact(Some(d)) => {
                    stats.exact += 1;
                    if d.is_infinite() || d > within_d {
                        continue;
                    }
                    let m = Match {
                        target: it.target as usize,
                        start: it.start as usize,
                        len: it.len as usize,
                        distance: d,
                        score: d / ctx.scale,
                    };
                    let pos =
                        computed.partition_point(|c| cmp_matches(c, &m, targets) == Ordering::Less);
                    computed.insert(pos, m);
                    dirty |= d <= t_cur;
                }
            }
        }
        if dirty {
            accepted = accept(&computed, n, spec.k, spec.within);
            let still = |key: &(usize, usize, usize)| {
                accepted.iter().any(|a| (a.target, a.start, a.len) == *key)
            };
            parked.retain(|key, items| {
                if still(key) {
                    return true;
                }
                heap.extend(items.drain(..));
                false
            });
        }
    }
    accept(&computed, n, spec.k, spec.within)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::matching::Band;
    use crate::matching::exclude::ClipExclusion;
    use crate::matching::rows::ChunkedRows;

    /// A deterministic random walk of `frames x width` values, frame-major.
    fn walk(seed: u64, frames: usize, width: usize) -> Vec<f32> {
        let mut x = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
        let mut at = vec![0.0f32; width];
        let mut out = Vec::with_capacity(frames * width);
        for _ in 0..frames {
            for v in &mut at {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                *v += ((x >> 40) % 1000) as f32 / 1000.0 - 0.5;
                out.push(*v);
            }
        }
        out
    }

    /// Column-major values of a frame-major series, as a database stores them.
    fn column_major(s: &Series) -> Vec<f32> {
        let (f, w) = (s.frames(), s.width);
        (0..w)
            .flat_map(|c| (0..f).map(move |i| (i, c)))
            .map(|(i, c)| s.data[i * w + c])
            .collect()
    }

    #[test]
    fn batches_give_the_answer_of_the_scan_in_one_piece() {
        let w = 3;
        let base = walk(1, 900, w);
        // Near-copies of one walk among unrelated walks, in an order where the copies are
        // neither first nor together, so that the batches' order and bounds decide.
        let series: Vec<Series> = (0..9u64)
            .map(|k| {
                let frames = 900 - 61 * k as usize;
                let noise = walk(50 + k, frames, w);
                let data = if k % 3 == 1 {
                    (0..frames * w).map(|i| base[i] + 0.05 * noise[i]).collect()
                } else {
                    walk(200 + k, frames, w)
                };
                Series::new(w, data)
            })
            .collect();
        let chunked: Vec<ChunkedRows> = series
            .iter()
            .map(|s| {
                let values: Box<dyn super::super::rows::ColumnValues> = Box::new(column_major(s));
                ChunkedRows::new(values, s.frames(), vec![0, 1, 2], vec![1.0f32; 3])
                    .expect("columns fit")
            })
            .collect();
        let names: Vec<String> = (0..series.len()).map(|k| format!("t{k}")).collect();
        let query = Query {
            series: Series::new(w, series[4].data[200 * w..290 * w].to_vec()),
            weight_sum: 1.0,
        };
        let negative = Query {
            series: Series::new(w, series[7].data[205 * w..295 * w].to_vec()),
            weight_sum: 1.0,
        };
        for chunks in [false, true] {
            let targets: Vec<Target<'_>> = (0..series.len())
                .map(|k| Target {
                    name: &names[k],
                    series: if chunks {
                        (&chunked[k]).into()
                    } else {
                        (&series[k]).into()
                    },
                    exclude: (k == 4).then_some(FrameRange {
                        start: 200,
                        end: 290,
                    }),
                })
                .collect();
            let dtw = Measure::Dtw(Band::Percent(10.0));
            let specs = [
                (dtw, None, None, 5),
                (dtw, Some(20.0), None, 4),
                (dtw, None, Some(1.0), 100),
                (Measure::Euclid, None, None, 6),
                (Measure::Lcss(Band::Percent(10.0), 0.5), None, None, 5),
            ];
            for (measure, stretch, within, k) in specs {
                let spec = Spec {
                    measure,
                    k,
                    within,
                    stretch,
                };
                for excluding in [false, true] {
                    let rows = || targets.iter().map(|t| Some(t.series)).collect();
                    let clip = ClipExclusion::new(negative.clone(), rows(), measure, 0.3);
                    let exclusions: Vec<Exclusion<'_>> = if excluding {
                        vec![Exclusion::Clip(clip)]
                    } else {
                        Vec::new()
                    };
                    let (whole, stats) = scan_batch(
                        &query,
                        &targets,
                        &spec,
                        &exclusions,
                        None,
                        None,
                        f64::INFINITY,
                    );
                    assert!(!whole.is_empty(), "{spec:?}");
                    assert_eq!(stats.excluded > 0, excluding, "{spec:?}");
                    // One target per batch, then two or three per batch.
                    let per_frame = batch_bytes_per_frame(&query, &spec);
                    for budget in [1, 2000 * per_frame] {
                        let (parts, _) =
                            scan_in_batches(&query, &targets, &spec, &exclusions, None, budget);
                        let all: Vec<usize> = (0..targets.len()).collect();
                        assert!(batches(&all, &targets, per_frame, budget).len() > 1);
                        let key = |m: &Match| (m.target, m.start, m.len, m.distance.to_bits());
                        assert_eq!(
                            parts.iter().map(key).collect::<Vec<_>>(),
                            whole.iter().map(key).collect::<Vec<_>>(),
                            "{spec:?}, budget {budget}, chunked {chunks}, excluding {excluding}"
                        );
                    }
                }
            }
        }
    }
}
