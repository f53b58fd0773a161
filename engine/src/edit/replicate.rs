//! Replicated editing: an edit made on the query clip, carried to every selected match.
//!
//! For each match the DTW alignment path between the query and the match is computed in the
//! result set's feature space, with its weights and its measure's band (Euclid: the diagonal;
//! LCSS: DTW with the LCSS window). Then each step of the edit, in order:
//! - **filter-type** steps ([`Kind::Filter`]: smooth, filter, waveshape, effort, exaggerate,
//!   scale timewarp) are re-applied to the match's own frames, at the match's strength;
//! - **displacement-type** steps ([`Kind::Displacement`]: displace, blend) are applied to the
//!   query, and the query's per-frame displacement `d(i) = edited(i) - original(i)` of each
//!   changed channel becomes the match's displacement `d_m(j) = mean of d(i) over the path
//!   cells (i, j)`, times the strength and the match's own fade (so its boundaries keep
//!   their values whatever the path pairs there), on the match's channel of the same name;
//! - **retime** steps ([`Kind::Retime`]: keyed timewarp) compose the query's time map `tau`
//!   with the path: `tau_m = P_m . tau . P_q`, where `P_q(j)` is the mean query frame paired
//!   with match frame `j` and `P_m(u)` the mean match frame paired with query time `u`
//!   (linear between frames and beyond the ends), blended towards the identity by the strength.
//!
//! A path is recomputed after a step changes a clip's length. Matches in one motion are edited
//! one after the other; a step that changes lengths refuses overlapping clips, since
//! re-timing one would move the frames of the other.

use super::timewarp::{MAX_STRETCH, TimeMap, resample_within};
use super::{Kind, Op, Step, apply_within, channels};
use crate::error::{Error, Result};
use crate::features::canonical::SkeletonMaps;
use crate::features::{FeatureSpace, MotionFeatures};
use crate::matching::Measure;
use crate::matching::distance::{Series, dtw_path};
use crate::matching::prepare::{Selection, WeightSpec, resolve_weights, select, series};
use crate::model::motion::{FrameRange, Motion};
use std::collections::BTreeMap;

/// How matches are aligned to the query: the result set's space, weights and measure.
#[derive(Debug, Clone, PartialEq)]
pub struct Alignment {
    /// Feature space.
    pub space: FeatureSpace,
    /// Weights.
    pub weights: WeightSpec,
    /// Measure (its band bounds the path).
    pub measure: Measure,
    /// The database's `MAP JOINT` corrections: how `body` and channels carried to another
    /// skeleton map each rig (empty: the inferred mappings).
    pub maps: SkeletonMaps,
}

/// A match an edit is replicated to.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// Motion name.
    pub motion: String,
    /// The match's frames.
    pub range: FrameRange,
    /// Strength in [0, 1] (see [`strengths`]).
    pub strength: f64,
}

/// `STRENGTH BY SIMILARITY`: `strength = clamp(1 - score / T, 0, 1)`, linear in the score,
/// 1 for a perfect match and 0 at the threshold `T`: the query's `WITHIN` if it had one,
/// else the worst selected score (a worst score of 0 gives every match strength 1).
pub fn strengths(scores: &[f64], within: Option<f64>) -> Vec<f64> {
    let t = within.unwrap_or_else(|| scores.iter().copied().fold(0.0, f64::max));
    scores
        .iter()
        .map(|&s| {
            if t <= 0.0 {
                1.0
            } else {
                (1.0 - s / t).clamp(0.0, 1.0)
            }
        })
        .collect()
}

/// Where the query and each target ended up.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The query clip's frames after the edit.
    pub query: FrameRange,
    /// Each target's frames after the edit, in target order.
    pub targets: Vec<FrameRange>,
}

/// Applies `steps` to frames `query` of motion `query_motion` and replicates them onto
/// `targets`, editing `motions` (which must hold every motion named) in place.
pub fn replicate(
    motions: &mut BTreeMap<String, Motion>,
    query_motion: &str,
    query: FrameRange,
    targets: &[Target],
    steps: &[Step],
    align: &Alignment,
) -> Result<Outcome> {
    let mut clips: Vec<(String, FrameRange)> = vec![(query_motion.to_string(), query)];
    clips.extend(targets.iter().map(|t| (t.motion.clone(), t.range)));
    let mut paths: Vec<Option<Vec<(usize, usize)>>> = vec![None; clips.len()];
    // Each clip may grow to MAX_STRETCH times its length as given, over all the steps: a
    // chain of re-timings must not multiply past it.
    let budget: Vec<usize> = clips
        .iter()
        .map(|c| MAX_STRETCH * c.1.len().max(1))
        .collect();
    for step in steps {
        if step.op.retimes() {
            refuse_overlaps(&clips)?;
        }
        if step.op.kind() != Kind::Filter && paths[1..].iter().any(Option::is_none) {
            let query = clip_series(motions, &clips[0], align, None)?;
            for k in 1..clips.len() {
                if paths[k].is_none() {
                    paths[k] = Some(path_to(motions, &query, &clips[0], &clips[k], align)?);
                }
            }
        }
        let before = get(motions, &clips[0].0)?.clone();
        let q_range = clips[0].1;
        // The paths pair the clips as they were before this step; a re-timed query makes
        // them all stale, but only after the targets have used them.
        let query_retimed = set(
            motions,
            &mut clips,
            0,
            apply_within(&before, q_range, step, 1.0, budget[0])?,
        );
        for k in 1..clips.len() {
            let (name, range) = clips[k].clone();
            let m = get(motions, &name)?;
            let s = targets[k - 1].strength;
            let path = paths[k].as_deref();
            let out = match step.op.kind() {
                // A match of another skeleton (found `ON body`): the step's named joints and
                // channels are carried over through the canonical body.
                Kind::Filter => {
                    let carried = carry_step(&before, m, step, &align.maps)?;
                    apply_within(m, range, &carried, s, budget[k])?
                }
                Kind::Displacement => {
                    let (path, now) = (path.unwrap_or(&[]), get(motions, &clips[0].0)?);
                    (
                        displaced(&before, q_range, now, m, range, step, path, s, &align.maps)?,
                        range,
                    )
                }
                Kind::Retime => {
                    let Op::TimeKeys(keys) = &step.op else {
                        return Err(Error::Edit("only keyed timewarps re-time a match".into()));
                    };
                    let tau = TimeMap::keys(q_range, keys)?;
                    let map = compose(path.unwrap_or(&[]), q_range.len(), range.len(), &tau)?;
                    resample_within(m, range, &map.with_strength(s)?, budget[k])?
                }
            };
            if set(motions, &mut clips, k, out) || query_retimed {
                paths[k] = None;
            }
        }
    }
    Ok(Outcome {
        query: clips[0].1,
        targets: clips[1..].iter().map(|c| c.1).collect(),
    })
}

fn get<'m>(motions: &'m BTreeMap<String, Motion>, name: &str) -> Result<&'m Motion> {
    motions
        .get(name)
        .ok_or_else(|| Error::Edit(format!("motion '{name}' is not loaded")))
}

/// Stores clip `k`'s edited motion and shifts the clips after it in the same motion by its
/// change in length; true if its length changed.
fn set(
    motions: &mut BTreeMap<String, Motion>,
    clips: &mut [(String, FrameRange)],
    k: usize,
    (motion, range): (Motion, FrameRange),
) -> bool {
    let (name, old) = clips[k].clone();
    let delta = range.end as isize - old.end as isize;
    for (j, (n, r)) in clips.iter_mut().enumerate() {
        if j != k && *n == name && r.start >= old.end {
            r.start = (r.start as isize + delta) as usize;
            r.end = (r.end as isize + delta) as usize;
        }
    }
    clips[k].1 = range;
    motions.insert(name, motion);
    delta != 0
}

fn refuse_overlaps(clips: &[(String, FrameRange)]) -> Result<()> {
    for (i, a) in clips.iter().enumerate() {
        for b in &clips[i + 1..] {
            if a.0 == b.0 && a.1.overlaps(&b.1) {
                return Err(Error::Edit(format!(
                    "'{}' [{}:{}] and [{}:{}] overlap, and a timewarp of one would move the \
                     other's frames: replicate to non-overlapping matches (e.g. $last[1,3])",
                    a.0, a.1.start, a.1.end, b.1.start, b.1.end
                )));
            }
        }
    }
    Ok(())
}

/// The DTW path `(query frame, match frame)` between two clips under `align`.
pub fn alignment_path(
    motions: &BTreeMap<String, Motion>,
    query: &(String, FrameRange),
    target: &(String, FrameRange),
    align: &Alignment,
) -> Result<Vec<(usize, usize)>> {
    let q = clip_series(motions, query, align, None)?;
    path_to(motions, &q, query, target, align)
}

/// A clip's scaled feature series under `align` (the query's own selection if `sel` is
/// `None`), and the selection.
fn clip_series(
    motions: &BTreeMap<String, Motion>,
    clip: &(String, FrameRange),
    align: &Alignment,
    sel: Option<&Selection>,
) -> Result<(Series, Selection)> {
    let m = get(motions, &clip.0)?.slice(clip.1, clip.0.clone())?;
    let f = MotionFeatures::compute_with(&m, &align.maps.overrides(m.skeleton()));
    let x = f.get(align.space);
    let sel = match sel {
        Some(s) => s.clone(),
        None => select(x, &resolve_weights(&m, x, &align.weights)?)?,
    };
    let s = series(x, &sel)
        .ok_or_else(|| Error::Edit(format!("'{}' lacks a column the query weights", clip.0)))?;
    Ok((s, sel))
}

/// The path from the query's series to a target clip, in the clips' own frames (`body`
/// aligns at 30 fps; its path is carried back to each clip's rate).
fn path_to(
    motions: &BTreeMap<String, Motion>,
    q: &(Series, Selection),
    query: &(String, FrameRange),
    target: &(String, FrameRange),
    align: &Alignment,
) -> Result<Vec<(usize, usize)>> {
    let path = series_path(motions, q, target, align)?;
    if align.space != FeatureSpace::Body {
        return Ok(path);
    }
    let own = |c: &(String, FrameRange)| -> Result<(usize, f64)> {
        Ok((c.1.len(), get(motions, &c.0)?.frame_time()))
    };
    Ok(own_frame_path(&path, own(query)?, own(target)?))
}

/// A path between two clips' `body` rows (30 fps) as a path between their own frames: each
/// frame of either clip is paired with the mean frame of the other that its nearest body
/// row is paired with, so every frame of both appears (what [`remap`] and [`compose`] need).
pub fn own_frame_path(
    path: &[(usize, usize)],
    (nq, ftq): (usize, f64),
    (nt, ftt): (usize, f64),
) -> Vec<(usize, usize)> {
    use crate::features::body_space::BODY_FPS;
    let (bq, bt) = path
        .iter()
        .fold((0, 0), |(a, b), &(i, j)| (a.max(i + 1), b.max(j + 1)));
    if path.is_empty() || nq == 0 || nt == 0 {
        return Vec::new();
    }
    // The mean partner of each body row of one side.
    let partners = |len: usize, key: fn(&(usize, usize)) -> (usize, usize)| -> Vec<f64> {
        let mut sum = vec![0.0; len];
        let mut count = vec![0usize; len];
        for p in path {
            let (k, v) = key(p);
            sum[k] += v as f64;
            count[k] += 1;
        }
        sum.iter()
            .zip(&count)
            .map(|(s, &c)| s / c.max(1) as f64)
            .collect()
    };
    let of_q = partners(bq, |p| (p.0, p.1));
    let of_t = partners(bt, |p| (p.1, p.0));
    let row = |f: usize, ft: f64, rows: usize| {
        ((f as f64 * ft * BODY_FPS).round() as usize).min(rows - 1)
    };
    let frame = |r: f64, ft: f64, len: usize| ((r / BODY_FPS / ft).round() as usize).min(len - 1);
    let mut out: Vec<(usize, usize)> = (0..nq)
        .map(|a| (a, frame(of_q[row(a, ftq, bq)], ftt, nt)))
        .chain((0..nt).map(|b| (frame(of_t[row(b, ftt, bt)], ftq, nq), b)))
        .collect();
    out.sort_unstable();
    out.dedup();
    out
}

/// A step as it applies to `target`: unchanged for the query's own skeleton and for group
/// names (which every rig resolves itself); on another skeleton each named joint or channel
/// becomes the target's joint of the same canonical role, with the same channel kind.
fn carry_step(query: &Motion, target: &Motion, step: &Step, maps: &SkeletonMaps) -> Result<Step> {
    use crate::features::body_parts::GROUP_NAMES;
    let same = query.skeleton().joints().iter().map(|j| &j.name).eq(target
        .skeleton()
        .joints()
        .iter()
        .map(|j| &j.name));
    if same || step.targets.is_empty() {
        return Ok(step.clone());
    }
    let mut targets = Vec::new();
    for t in &step.targets {
        if GROUP_NAMES.iter().any(|g| g.eq_ignore_ascii_case(t)) {
            targets.push(t.clone());
            continue;
        }
        for c in channels(query, std::slice::from_ref(t))? {
            let tc = carry_channel(query, target, c, maps)?;
            targets.push(target.skeleton().channel_name(tc));
        }
    }
    Ok(Step {
        op: step.op.clone(),
        targets,
    })
}

/// The channel of `target` that `query`'s channel `c` corresponds to: the same name on the
/// same skeleton, else the channel of the same kind (axis) on the joint of the same
/// canonical role. The axis is carried by name: rigs whose joints share axis conventions
/// (the BVH rigs of the shared data) move alike; an error if the target lacks the joint or
/// the channel.
fn carry_channel(query: &Motion, target: &Motion, c: usize, maps: &SkeletonMaps) -> Result<usize> {
    use crate::features::canonical::{CANONICAL_JOINTS, Slot};
    let (qs, ts) = (query.skeleton(), target.skeleton());
    let name = qs.channel_name(c);
    if let Some(k) = (0..ts.channel_count()).find(|&k| ts.channel_name(k) == name) {
        return Ok(k);
    }
    let ch = qs.channels()[c];
    let qmap = maps.map_of(qs);
    let role = (0..CANONICAL_JOINTS.len()).find(|&r| qmap.slot(r) == Some(Slot::Joint(ch.joint)));
    let Some(role) = role else {
        return Err(Error::Edit(format!(
            "cannot carry {name} to '{}' (another skeleton): {} is not a joint of the \
             canonical body; edit a group (legs, left_arm, ...) instead",
            target.name(),
            qs.joint(ch.joint).name
        )));
    };
    let Some(Slot::Joint(tj)) = maps.map_of(ts).slot(role) else {
        return Err(Error::Edit(format!(
            "cannot carry {name} to '{}': its skeleton has no joint for {}",
            target.name(),
            CANONICAL_JOINTS[role]
        )));
    };
    let first = ts.first_channel(tj);
    ts.joint(tj)
        .channels
        .iter()
        .position(|&k| k == ch.kind)
        .map(|i| first + i)
        .ok_or_else(|| {
            Error::Edit(format!(
                "cannot carry {name} to '{}': its {} ({}) has no {} channel",
                target.name(),
                CANONICAL_JOINTS[role],
                ts.joint(tj).name,
                ch.kind.bvh_name()
            ))
        })
}

/// The DTW path between the query's series and a target clip's, in the space's rows.
fn series_path(
    motions: &BTreeMap<String, Motion>,
    (qs, sel): &(Series, Selection),
    target: &(String, FrameRange),
    align: &Alignment,
) -> Result<Vec<(usize, usize)>> {
    // Rows, not frames: a `body` clip's rows are at 30 fps.
    let rows = align
        .space
        .frames_of(target.1.len(), get(motions, &target.0)?.frame_time());
    let (n, l) = (qs.frames(), rows);
    if n.saturating_mul(l) > super::blend::MAX_ALIGNMENT_CELLS {
        return Err(Error::Edit(format!(
            "aligning the {n}-frame clip with the {l}-frame match in '{}' would take {} DTW \
             cells (the limit is {}): edit a shorter clip",
            target.0,
            n.saturating_mul(l),
            super::blend::MAX_ALIGNMENT_CELLS
        )));
    }
    let radius = match align.measure {
        Measure::Euclid if n == l => return Ok((0..n).map(|i| (i, i)).collect()),
        Measure::Euclid => 0,
        Measure::Dtw(b) | Measure::Lcss(b, _) => b.radius(n),
    };
    let (ms, _) = clip_series(motions, target, align, Some(sel))?;
    dtw_path(qs.view(), ms.view(), radius)
        .or_else(|| dtw_path(qs.view(), ms.view(), n.max(l)))
        .map(|(_, p)| p)
        .ok_or_else(|| Error::Edit(format!("'{}' cannot be aligned to the query", target.0)))
}

/// The match's edit for a displacement-type step: the query's displacement on each channel
/// it changed, remapped through the path, scaled by `strength`.
#[allow(clippy::too_many_arguments)]
fn displaced(
    before: &Motion,
    q_range: FrameRange,
    after: &Motion,
    m: &Motion,
    range: FrameRange,
    step: &Step,
    path: &[(usize, usize)],
    strength: f64,
    maps: &SkeletonMaps,
) -> Result<Motion> {
    let frames = m.frame_count();
    let mut curves = m.curves().to_vec();
    for c in channels(before, &step.targets)? {
        let d: Vec<f64> = (q_range.start..q_range.end)
            .map(|t| f64::from(after.value(t, c)) - f64::from(before.value(t, c)))
            .collect();
        let mc = carry_channel(before, m, c, maps)?;
        let dm = remap(path, &d, range.len());
        let dst = &mut curves[mc * frames + range.start..mc * frames + range.end];
        let len = range.len();
        for (j, (v, x)) in dst.iter_mut().zip(&dm).enumerate() {
            *v = (f64::from(*v) + strength * super::fade(j, len) * x) as f32;
        }
    }
    super::edited(m, frames, curves)
}

/// `d_m(j)`: the mean of `d(i)` over the path cells `(i, j)`.
pub fn remap(path: &[(usize, usize)], d: &[f64], len: usize) -> Vec<f64> {
    if path.is_empty() {
        // No path (the caller had none): stretch linearly.
        return (0..len)
            .map(|j| d[(j * d.len().saturating_sub(1)) / len.saturating_sub(1).max(1)])
            .collect();
    }
    let mut sum = vec![0.0; len];
    let mut count = vec![0usize; len];
    for &(i, j) in path {
        sum[j] += d[i];
        count[j] += 1;
    }
    sum.iter()
        .zip(&count)
        .map(|(s, &c)| s / c.max(1) as f64)
        .collect()
}

/// `tau_m = P_m . tau . P_q` sampled at each match frame.
pub fn compose(path: &[(usize, usize)], n: usize, l: usize, tau: &TimeMap) -> Result<TimeMap> {
    let mean_of =
        |count: usize, key: fn(&(usize, usize)) -> usize, val: fn(&(usize, usize)) -> usize| {
            let mut sum = vec![0.0; count];
            let mut c = vec![0usize; count];
            for p in path {
                sum[key(p)] += val(p) as f64;
                c[key(p)] += 1;
            }
            sum.iter()
                .zip(&c)
                .enumerate()
                .map(|(k, (s, &c))| if c == 0 { k as f64 } else { s / c as f64 })
                .collect::<Vec<f64>>()
        };
    let pq = mean_of(l, |p| p.1, |p| p.0);
    let pm = mean_of(n, |p| p.0, |p| p.1);
    let slope = (l.max(2) - 1) as f64 / (n.max(2) - 1) as f64;
    let p_m = |u: f64| -> f64 {
        let last = (n - 1) as f64;
        if u <= 0.0 {
            return pm[0] + u * slope;
        }
        if u >= last {
            return pm[n - 1] + (u - last) * slope;
        }
        let i = u.floor() as usize;
        let a = u - i as f64;
        pm[i] * (1.0 - a) + pm[(i + 1).min(n - 1)] * a
    };
    let samples: Vec<f64> = (0..l).map(|j| p_m(tau.forward(pq[j]))).collect();
    let first = samples[0];
    TimeMap::from_samples(&samples.iter().map(|v| v - first).collect::<Vec<f64>>())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn similarity_strength_is_linear_down_to_the_threshold() {
        assert_eq!(strengths(&[0.0, 1.0, 2.0], Some(4.0)), vec![1.0, 0.75, 0.5]);
        assert_eq!(strengths(&[0.0, 1.0, 2.0], None), vec![1.0, 0.5, 0.0]);
        assert_eq!(strengths(&[0.0, 0.0], None), vec![1.0, 1.0]);
        assert_eq!(strengths(&[5.0], Some(4.0)), vec![0.0]);
    }

    #[test]
    fn remap_averages_over_the_cells_of_each_match_frame() {
        // Match frame 1 pairs with query frames 1 and 2.
        let path = [(0, 0), (1, 1), (2, 1), (3, 2)];
        assert_eq!(remap(&path, &[0.0, 2.0, 4.0, 6.0], 3), vec![0.0, 3.0, 6.0]);
    }

    #[test]
    fn composing_with_a_diagonal_path_keeps_the_time_map() {
        let path: Vec<(usize, usize)> = (0..40).map(|i| (i, i)).collect();
        let r = FrameRange { start: 0, end: 40 };
        let tau = TimeMap::keys(r, &[(20.0, 30.0)]).unwrap();
        let m = compose(&path, 40, 40, &tau).unwrap();
        assert_eq!(m.new_len(), tau.new_len());
        assert!((m.forward(20.0) - 30.0).abs() < 1e-9);
    }

    #[test]
    fn composing_with_a_half_speed_path_doubles_the_shift() {
        // The match is the query at half speed: match frame j pairs with query frame j / 2.
        let path: Vec<(usize, usize)> = (0..79).map(|j| (j / 2, j)).collect();
        let r = FrameRange { start: 0, end: 40 };
        let tau = TimeMap::keys(r, &[(20.0, 25.0)]).unwrap(); // +5 query frames from 20 on
        let m = compose(&path, 40, 79, &tau).unwrap();
        assert_eq!(m.new_len(), 79 + 10);
    }
}
