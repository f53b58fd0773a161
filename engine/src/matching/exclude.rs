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

use super::{Measure, Query, Target, score_scale};
use crate::matching::distance::lcss::{Accept, lcss_admitted};
use crate::matching::distance::{Series, dtw, euclid, lcss};
use crate::matching::lower_bound::{QueryEnvelope, lb_kim};

/// One negative clause, prepared for the targets of a search (same order as the targets).
#[derive(Debug, Clone)]
pub enum Exclusion<'a> {
    /// Drop candidates scoring `<= within` on these columns alone.
    Area {
        /// The query clip on the excluded columns (unscaled: weight 1).
        query: Query,
        /// Each target's excluded columns, or `None` if it lacks them (then nothing is dropped).
        targets: Vec<Option<&'a Series>>,
        /// The threshold.
        within: f64,
    },
    /// Drop candidates overlapping a window that matches the negative clip.
    Clip {
        /// Per target, the sorted starts of windows of length `len` that match the clip.
        starts: Vec<Vec<usize>>,
        /// The negative clip's length P.
        len: usize,
    },
}

/// The distance of `x` to `q` under `measure`, or infinity if it is certainly above
/// `limit` (DTW and Euclid abandon there: only whether the score passes `WITHIN` matters).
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
        Measure::Dtw(_) => dtw(v, x, r, limit, None).unwrap_or(f64::INFINITY),
        Measure::Lcss(_, eps) => lcss(v, x, r, eps).1,
    }
}

fn radius(measure: Measure, n: usize) -> usize {
    match measure {
        Measure::Euclid => 0,
        Measure::Dtw(b) | Measure::Lcss(b, _) => b.radius(n),
    }
}

impl Exclusion<'_> {
    /// True if the candidate `[start, start + len)` of target `t` must be dropped.
    pub fn drops(&self, t: usize, start: usize, len: usize, measure: Measure) -> bool {
        match self {
            Exclusion::Area {
                query,
                targets,
                within,
            } => {
                let Some(series) = targets.get(t).copied().flatten() else {
                    return false;
                };
                let n = query.series.frames();
                let scale = score_scale(measure, n, query.weight_sum);
                // Above this the score is certainly above `within`, whatever the rounding of
                // the division below: abandoning there decides the same as the full distance.
                let limit = within * scale * (1.0 + 1e-9);
                let d = distance(
                    query,
                    series.window(start, len),
                    measure,
                    radius(measure, n),
                    limit,
                    None,
                );
                d / scale <= *within
            }
            Exclusion::Clip { starts, len: p } => {
                let need = p.div_ceil(2);
                starts.get(t).is_some_and(|v| {
                    // Windows V = [v, v+P) overlapping W = [start, start+len) by >= need.
                    let lo = start.saturating_sub(*p);
                    let first = v.partition_point(|&x| x < lo);
                    v[first..]
                        .iter()
                        .take_while(|&&x| x < start + len)
                        .any(|&x| {
                            let overlap = (x + p).min(start + len).saturating_sub(x.max(start));
                            overlap >= need
                        })
                })
            }
        }
    }
}

/// Every window of length P (the negative clip's length) of every target that scores
/// `<= within` against the negative clip: the data of an [`Exclusion::Clip`]. LB_Kim and the
/// query-envelope bound skip most windows before an exact distance.
pub fn clip_matches(
    neg: &Query,
    targets: &[Target<'_>],
    measure: Measure,
    within: f64,
) -> Vec<Vec<usize>> {
    let p = neg.series.frames();
    let r = radius(measure, p);
    let scale = score_scale(measure, p, neg.weight_sum);
    let limit = within * scale;
    let env = QueryEnvelope::new(neg.series.view(), p, r);
    // Built once: every window of every target is compared with the clip.
    let accept = match measure {
        Measure::Lcss(_, eps) => Some(Accept::of_values(neg.series.view(), eps)),
        _ => None,
    };
    targets
        .iter()
        .map(|t| {
            let frames = t.series.frames();
            if frames < p || t.series.width() != neg.series.width {
                return Vec::new();
            }
            (0..=frames - p)
                .filter(|&s| {
                    let x = t.series.window(s, p);
                    if !matches!(measure, Measure::Lcss(..)) {
                        let cut = (limit / (1.0 - 1e-5)).powi(2);
                        if lb_kim(neg.series.view(), x) > cut || env.lb(x, cut) > cut {
                            return false;
                        }
                    }
                    distance(neg, x, measure, r, limit * (1.0 + 1e-9), accept.as_ref()) <= limit
                })
                .collect()
        })
        .collect()
}
