//! Negative matches: `EXCLUDE <group|glob> WITHIN x` and `EXCLUDE <clip> WITHIN x`.
//!
//! - **Area**: a candidate is dropped if its score on the excluded columns alone, each with
//!   weight 1, under the same measure and band as the query, is `<= x`: "similar legs, but not
//!   the same arms".
//! - **Clip**: a candidate window W of motion M is dropped if some window V of M, of the
//!   negative clip's length P, scores `<= x` against the negative clip (same measure) and
//!   overlaps W by at least `ceil(P/2)` frames: "a kick without a simultaneous punch".
//!
//! Dropped candidates leave the ranking before acceptance: they neither count toward `k` nor
//! suppress their neighbours as trivial matches. Because dropping only removes candidates, the
//! scan's stopping rule stays exact.

use super::rows::Rows;
use super::{Measure, Query, Target, score_scale};
use crate::matching::distance::costs::KeptCosts;
use crate::matching::distance::dtw::dtw_in;
use crate::matching::distance::lcss::{Accept, lcss_admitted};
use crate::matching::distance::{dtw, euclid, lcss};
use crate::matching::lower_bound::lb_kim_in;
use crate::matching::lower_bound::{QueryEnvelope, lb_kim};
use std::sync::OnceLock;

/// Bytes a negative area clause's kept costs may take in one search.
const AREA_COST_BYTES: usize = 64 << 20;

/// One negative clause, prepared for the targets of a search (same order as the targets).
/// Both read a target's rows only when a candidate of that target is asked about, so a
/// clause costs what the search reaches, not the database.
#[derive(Debug)]
pub enum Exclusion<'a> {
    /// Drop candidates scoring `<= within` on these columns alone.
    Area {
        /// The query clip on the excluded columns (unscaled: weight 1).
        query: Query,
        /// Each target's excluded columns, or `None` if it lacks them (then nothing is dropped).
        targets: Vec<Option<Rows<'a>>>,
        /// The threshold.
        within: f64,
        /// Each target's MBRs on the excluded columns, if the plan may read them: the index
        /// plan then drops whole groups and superblocks whose every window is certainly
        /// excluded (an upper bound of their area score is within the threshold), unread.
        mbrs: Option<&'a dyn super::index::SegmentSource>,
        /// The costs its DTWs computed, per target: neighbouring windows share all but one
        /// diagonal of their bands, and under a deep `EXCLUDE` most of a run of starts is
        /// asked about.
        kept: KeptCosts,
    },
    /// Drop candidates overlapping a window that matches the negative clip.
    Clip(ClipExclusion<'a>),
}

/// `EXCLUDE <clip> WITHIN x` prepared for a search: the windows of a target that match the
/// clip are found the first time one of its candidates is asked about, and kept.
#[derive(Debug)]
pub struct ClipExclusion<'a> {
    neg: Query,
    targets: Vec<Option<Rows<'a>>>,
    measure: Measure,
    within: f64,
    env: QueryEnvelope,
    accept: Option<Accept>,
    starts: Vec<OnceLock<Vec<usize>>>,
}

impl<'a> ClipExclusion<'a> {
    /// The clause for the negative clip `neg`, over each target's rows on the clip's columns
    /// (`None` where a target lacks them: nothing of it is dropped).
    pub fn new(
        neg: Query,
        targets: Vec<Option<Rows<'a>>>,
        measure: Measure,
        within: f64,
    ) -> ClipExclusion<'a> {
        let p = neg.series.frames();
        let env = QueryEnvelope::new(neg.series.view(), p, radius(measure, p));
        let accept = match measure {
            Measure::Lcss(_, eps) => Some(Accept::of_values(neg.series.view(), eps)),
            _ => None,
        };
        let starts = targets.iter().map(|_| OnceLock::new()).collect();
        ClipExclusion {
            neg,
            targets,
            measure,
            within,
            env,
            accept,
            starts,
        }
    }

    /// The negative clip's length P.
    pub fn len(&self) -> usize {
        self.neg.series.frames()
    }

    /// True for an empty clip (nothing can match it).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The sorted starts of target `t`'s windows of length P that match the clip.
    pub fn starts(&self, t: usize) -> &[usize] {
        let Some(slot) = self.starts.get(t) else {
            return &[];
        };
        slot.get_or_init(|| match self.targets.get(t).copied().flatten() {
            Some(rows) => matches_in(
                &self.neg,
                rows,
                self.measure,
                self.within,
                &self.env,
                self.accept.as_ref(),
            ),
            None => Vec::new(),
        })
    }
}

/// Whether `x` lies within `limit` of `q` under `measure`: a value at most `limit` exactly
/// when the distance is (the distance itself, or an upper bound of it under the limit), and
/// infinity when it is certainly above (DTW and Euclid abandon there: only whether the score
/// passes `WITHIN` matters).
/// `accept`: `q`'s LCSS matching values, if built already (see [`clip_matches`]).
fn distance(
    q: &Query,
    x: crate::matching::distance::View<'_>,
    measure: Measure,
    r: usize,
    limit: f64,
    accept: Option<&Accept>,
) -> f64 {
    let v = q.series.view();
    match measure {
        Measure::Lcss(..) if let Some(a) = accept => lcss_admitted(a, x, r).1,
        Measure::Euclid if v.frames() == x.frames() => euclid(v, x, limit).unwrap_or(f64::INFINITY),
        Measure::Euclid => f64::INFINITY,
        Measure::Dtw(_) if lb_kim(v, x) > limit * limit => f64::INFINITY,
        Measure::Dtw(_) => {
            // The diagonal is a path of the band, so the Euclidean distance bounds DTW from
            // above (in floating point too: the same costs, summed in the same order): within
            // the limit, it decides for a fraction of the cost.
            if v.frames() == x.frames()
                && let Some(e) = euclid(v, x, limit)
            {
                return e;
            }
            dtw(v, x, r, limit, None).unwrap_or(f64::INFINITY)
        }
        Measure::Lcss(_, eps) => lcss(v, x, r, eps).1,
    }
}

fn radius(measure: Measure, n: usize) -> usize {
    match measure {
        Measure::Euclid => 0,
        Measure::Dtw(b) | Measure::Lcss(b, _) => b.radius(n),
    }
}

/// The frames `[start, start + len)` of target `t` on an area's columns, if the target has
/// those columns and the window fits in it (otherwise the area drops nothing).
fn area_window<'a>(
    targets: &[Option<Rows<'a>>],
    t: usize,
    start: usize,
    len: usize,
) -> Option<crate::matching::distance::View<'a>> {
    let series = targets.get(t).copied().flatten()?;
    (start + len <= series.frames()).then(|| series.window(start, len))
}

impl<'a> Exclusion<'a> {
    /// The area clause "drop candidates scoring `<= within` on `query`'s columns alone",
    /// over each target's rows on those columns (`None`: nothing of it is dropped), with the
    /// targets' MBRs on them if the index plan may read them.
    pub fn area(
        query: Query,
        targets: Vec<Option<Rows<'a>>>,
        within: f64,
        mbrs: Option<&'a dyn super::index::SegmentSource>,
    ) -> Exclusion<'a> {
        let kept = KeptCosts::new(targets.len(), AREA_COST_BYTES);
        Exclusion::Area {
            query,
            targets,
            within,
            mbrs,
            kept,
        }
    }
}

impl Exclusion<'_> {
    /// True if the candidate is certainly dropped by a cheap test: for an area, its distance
    /// along the diagonal (an upper bound of DTW's, for a window of the clip's length) within
    /// the threshold; for a clip, the full test (a look-up in the matching windows, found
    /// once per target). `false` says nothing: [`Exclusion::drops`] decides.
    pub fn surely_drops(&self, t: usize, start: usize, len: usize, measure: Measure) -> bool {
        match self {
            Exclusion::Area {
                query,
                targets,
                within,
                ..
            } => {
                let n = query.series.frames();
                if len != n || matches!(measure, Measure::Lcss(..)) {
                    return false;
                }
                let Some(window) = area_window(targets, t, start, len) else {
                    return false;
                };
                let scale = score_scale(measure, n, query.weight_sum);
                euclid(query.series.view(), window, within * scale)
                    .is_some_and(|d| d / scale <= *within)
            }
            Exclusion::Clip(_) => self.drops(t, start, len, measure),
        }
    }

    /// True if the candidate `[start, start + len)` of target `t` must be dropped.
    pub fn drops(&self, t: usize, start: usize, len: usize, measure: Measure) -> bool {
        match self {
            Exclusion::Area {
                query,
                targets,
                within,
                kept,
                ..
            } => {
                let Some(window) = area_window(targets, t, start, len) else {
                    return false;
                };
                let n = query.series.frames();
                let scale = score_scale(measure, n, query.weight_sum);
                // Above this the score is certainly above `within`, whatever the rounding of
                // the division below: abandoning there decides the same as the full distance.
                let limit = within * scale * (1.0 + 1e-9);
                let r = radius(measure, n);
                let d = match measure {
                    // `distance`'s DTW, its costs kept per target. Its diagonal shortcut is
                    // left out: where the diagonal is within the limit so is the DTW (no
                    // larger), so the decision is the same, and `surely_drops` has already
                    // asked the diagonal of most windows that come here.
                    Measure::Dtw(_) => {
                        let frames = targets.get(t).copied().flatten().map_or(0, |s| s.frames());
                        let q = query.series.view();
                        kept.with_cells(t, frames, q, window, start, |cells| {
                            if lb_kim_in(cells, n, 0, len) > limit * limit {
                                return f64::INFINITY;
                            }
                            dtw_in(cells, n, len, r, limit, None).unwrap_or(f64::INFINITY)
                        })
                    }
                    _ => distance(query, window, measure, r, limit, None),
                };
                d / scale <= *within
            }
            Exclusion::Clip(clip) => {
                let p = clip.len();
                let need = p.div_ceil(2);
                let v = clip.starts(t);
                // Windows V = [v, v+P) overlapping W = [start, start+len) by >= need.
                let lo = start.saturating_sub(p);
                let first = v.partition_point(|&x| x < lo);
                v[first..]
                    .iter()
                    .take_while(|&&x| x < start + len)
                    .any(|&x| {
                        let overlap = (x + p).min(start + len).saturating_sub(x.max(start));
                        overlap >= need
                    })
            }
        }
    }
}

/// Every window of length P (the negative clip's length) of every target that scores
/// `<= within` against the negative clip, computed at once: what [`ClipExclusion::starts`]
/// finds target by target. LB_Kim and the query-envelope bound skip most windows before an
/// exact distance.
pub fn clip_matches(
    neg: &Query,
    targets: &[Target<'_>],
    measure: Measure,
    within: f64,
) -> Vec<Vec<usize>> {
    let clip = ClipExclusion::new(
        neg.clone(),
        targets.iter().map(|t| Some(t.series)).collect(),
        measure,
        within,
    );
    (0..targets.len())
        .map(|t| clip.starts(t).to_vec())
        .collect()
}

/// The starts of `rows`' windows of length P that score `<= within` against `neg`.
fn matches_in(
    neg: &Query,
    rows: Rows<'_>,
    measure: Measure,
    within: f64,
    env: &QueryEnvelope,
    accept: Option<&Accept>,
) -> Vec<usize> {
    let p = neg.series.frames();
    let r = radius(measure, p);
    let scale = score_scale(measure, p, neg.weight_sum);
    let limit = within * scale;
    let frames = rows.frames();
    if frames < p || rows.width() != neg.series.width {
        return Vec::new();
    }
    (0..=frames - p)
        .filter(|&s| {
            let x = rows.window(s, p);
            if !matches!(measure, Measure::Lcss(..)) {
                let cut = (limit / (1.0 - 1e-5)).powi(2);
                if lb_kim(neg.series.view(), x) > cut || env.lb(x, cut) > cut {
                    return false;
                }
            }
            distance(neg, x, measure, r, limit * (1.0 + 1e-9), accept) <= limit
        })
        .collect()
}
