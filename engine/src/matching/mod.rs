//! Exact top-k subsequence matching: the semantics, and the sequential scan plan.
//!
//! **Candidates.** For a query of `n >= 4` frames, every window `[s, s+L)` of every
//! candidate series, with `L = n` or, under `STRETCH k%`, every
//! `ceil(n(1-k/100)) <= L <= floor(n(1+k/100))`. Windows overlapping the query's own range in
//! its own motion are excluded.
//!
//! **Score.** Euclid and DTW: `D / sqrt(n * sum_c w_c)`, an RMS deviation per weighted column
//! and frame in the feature space's units. LCSS: `D`.
//!
//! **Top-k without trivial matches.** Sort all candidates by `(D, motion name, s, L)`, then
//! accept greedily. Skip a candidate whose start is within `ceil(n/2)` frames
//! (`|s - s'| <= ceil(n/2)`) of an accepted match's start in the same motion. Stop at `k`,
//! or at the first score above `WITHIN`.
//!
//! **How the scan stays exact.** Candidates are processed in order of a lower bound that
//! tightens in stages: LB_Kim, then LB_Keogh, then the exact distance with early abandoning.
//! The greedy answer over the candidates computed so far has a k-th accepted distance `T`.
//! The search ends when the smallest bound still queued exceeds `T`: every candidate not yet
//! computed then sorts after the k-th acceptance. Early abandoning against the current `T` is
//! *not* final. A better match found later can suppress accepted ones and raise `T`. So an
//! abandoned candidate goes back into the queue with its bound raised to the abandon
//! threshold, and is computed again if the search ever reaches that bound.

pub mod cluster;
pub mod distance;
pub mod exclude;
pub mod index;
pub mod index_keys;
pub mod lower_bound;
pub mod prepare;
pub mod projection;
pub mod rows;
pub mod scan;
pub mod segment;
pub mod sliding_envelope;

use crate::matching::distance::Series;
use crate::model::motion::FrameRange;
use std::ops::RangeInclusive;

/// DTW/LCSS time band: a radius in frames, or a percentage of the query length
/// (`r = ceil(p * n / 100)`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Band {
    /// Radius in frames.
    Frames(usize),
    /// Radius as a percentage of the query length.
    Percent(f64),
}

impl Default for Band {
    fn default() -> Band {
        Band::Percent(10.0)
    }
}

impl Band {
    /// The radius in frames for a query of `n` frames. A radius of `n` or more already
    /// allows every cell (the band is measured in query frames), so it is capped there: the
    /// band arithmetic then never overflows, whatever `window =` a query gives.
    pub fn radius(self, n: usize) -> usize {
        let r = match self {
            Band::Frames(r) => r,
            Band::Percent(p) if p.is_nan() => 0,
            Band::Percent(p) => (p.max(0.0) * n as f64 / 100.0).ceil().min(n as f64) as usize,
        };
        r.min(n)
    }
}

/// A similarity measure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Measure {
    /// Euclidean distance (no stretch).
    Euclid,
    /// Banded DTW.
    Dtw(Band),
    /// LCSS with a time band and a spatial threshold (in the feature space's units).
    Lcss(Band, f64),
}

impl Default for Measure {
    fn default() -> Measure {
        Measure::Dtw(Band::default())
    }
}

/// What to search for.
#[derive(Debug, Clone, PartialEq)]
pub struct Spec {
    /// The measure.
    pub measure: Measure,
    /// Matches to return (default 10).
    pub k: usize,
    /// Score threshold: matches scoring above it are not returned.
    pub within: Option<f64>,
    /// Temporal stretch in percent (`STRETCH k%`), DTW and LCSS only.
    pub stretch: Option<f64>,
}

impl Default for Spec {
    fn default() -> Spec {
        Spec {
            measure: Measure::default(),
            k: 10,
            within: None,
            stretch: None,
        }
    }
}

/// A query: the clip's weighted columns scaled by `sqrt(w_c)`, and the sum of the weights.
#[derive(Debug, Clone, PartialEq)]
pub struct Query {
    /// `n` frames of scaled columns.
    pub series: Series,
    /// `sum_c w_c` over the query's columns.
    pub weight_sum: f64,
}

/// A series to search, with the range to exclude (the query's own range in its own motion).
#[derive(Debug, Clone, Copy)]
pub struct Target<'a> {
    /// Motion name (orders ties).
    pub name: &'a str,
    /// Scaled columns in the query's column order (`(&series).into()` for a series in
    /// memory).
    pub series: rows::Rows<'a>,
    /// Windows overlapping this range are not candidates.
    pub exclude: Option<FrameRange>,
}

/// One returned match.
#[derive(Debug, Clone, PartialEq)]
pub struct Match {
    /// Index of the target in the slice searched.
    pub target: usize,
    /// First frame of the window.
    pub start: usize,
    /// Window length.
    pub len: usize,
    /// The measure's distance `D`.
    pub distance: f64,
    /// The score (see the module docs).
    pub score: f64,
}

/// What a search did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Candidate windows considered.
    pub candidates: u64,
    /// Lower bounds computed.
    pub lower_bounds: u64,
    /// Exact distances computed (including abandoned ones).
    pub exact: u64,
    /// Exact computations abandoned early.
    pub abandoned: u64,
    /// Candidates dropped by EXCLUDE clauses.
    pub excluded: u64,
    /// Window groups the index plan bounded (0 for the scan plan).
    pub groups: u64,
    /// Window groups whose windows the index plan had to visit.
    pub expanded: u64,
    /// Superblocks the index plan bounded in full (the linear pass's, and those reached
    /// through the R-tree).
    pub supers: u64,
    /// R-tree nodes read.
    pub nodes: u64,
    /// R-tree entries that passed their node's bound (branches and superblock keys queued).
    pub tree_entries: u64,
    /// Superblocks reached through the R-tree (their keys popped).
    pub leaves: u64,
    /// CPU time spent before the candidate superblocks, in microseconds: bounding
    /// superblocks (the linear pass's, and those reached through the R-tree) and reading
    /// the R-tree's nodes. The one figure here that depends on the machine.
    pub top_micros: u64,
}

impl Stats {
    /// Adds the counts of `o` (a search made in parts).
    pub fn add(&mut self, o: &Stats) {
        self.candidates += o.candidates;
        self.lower_bounds += o.lower_bounds;
        self.exact += o.exact;
        self.abandoned += o.abandoned;
        self.excluded += o.excluded;
        self.groups += o.groups;
        self.expanded += o.expanded;
        self.supers += o.supers;
        self.nodes += o.nodes;
        self.tree_entries += o.tree_entries;
        self.leaves += o.leaves;
        self.top_micros += o.top_micros;
    }

    /// Fraction of candidate windows that never reached an exact distance.
    pub fn pruned(&self) -> f64 {
        if self.candidates == 0 {
            0.0
        } else {
            1.0 - self.exact as f64 / self.candidates as f64
        }
    }
}

/// The window lengths searched for a query of `n` frames.
pub fn lengths(n: usize, measure: Measure, stretch: Option<f64>) -> RangeInclusive<usize> {
    match (measure, stretch) {
        (Measure::Euclid, _) | (_, None) => n..=n,
        (_, Some(k)) => {
            let k = k.clamp(0.0, 100.0);
            let lo = (n as f64 * (1.0 - k / 100.0)).ceil().max(1.0) as usize;
            let hi = (n as f64 * (1.0 + k / 100.0)).floor() as usize;
            lo..=hi.max(lo)
        }
    }
}

/// The normaliser from distance to score.
pub fn score_scale(measure: Measure, n: usize, weight_sum: f64) -> f64 {
    match measure {
        Measure::Lcss(..) => 1.0,
        _ => (n as f64 * weight_sum).sqrt().max(f64::MIN_POSITIVE),
    }
}

/// The suppression distance for trivial matches: `ceil(n / 2)`.
pub fn trivial_radius(n: usize) -> usize {
    n.div_ceil(2)
}

/// Greedy acceptance over candidates already sorted by `(D, name, s, L)`: skips trivial
/// matches, stops at `k` or at the first score above `within`.
pub fn accept<'a>(
    sorted: impl IntoIterator<Item = &'a Match>,
    n: usize,
    k: usize,
    within: Option<f64>,
) -> Vec<Match> {
    let radius = trivial_radius(n);
    // Grown as matches are accepted: `k` comes from the query.
    let mut out: Vec<Match> = Vec::new();
    for m in sorted {
        if out.len() >= k || within.is_some_and(|w| m.score > w) || !m.distance.is_finite() {
            break;
        }
        let trivial = out
            .iter()
            .any(|a| a.target == m.target && a.start.abs_diff(m.start) <= radius);
        if !trivial {
            out.push(m.clone());
        }
    }
    out
}
