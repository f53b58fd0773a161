//! Re-timing a frame range: a monotone time map from the range's old frames to its new ones,
//! and resampling of every channel through it. Rotations are interpolated per joint as
//! quaternions (slerp), positions linearly; the motion's frame count changes by the range's
//! change in length.

use crate::error::{Error, Result};
use crate::model::motion::{FrameRange, Motion};
use crate::model::rotation::{from_euler, from_quat, slerp, to_euler, to_quat};
use crate::model::skeleton::{Axis, ChannelKind};

/// How many times longer a re-timed range may become.
pub const MAX_STRETCH: usize = 100;

/// The most frames a re-timed motion may have.
pub const MAX_FRAMES: usize = 10_000_000;

/// A strictly increasing, piecewise-linear map from old to new time within a range, both
/// measured in frames from the range's start: it maps old frame 0 to new frame 0 and the
/// range's last frame `len - 1` to the new last frame `new_len - 1`, a whole number, so both
/// ends of the range stay where the motion around them is.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeMap {
    points: Vec<(f64, f64)>,
}

impl TimeMap {
    /// Uniform scaling: a range of `len` frames becomes `round((len - 1) * scale) + 1`
    /// frames (`scale` 2 plays it at half speed).
    pub fn scale(len: usize, scale: f64) -> Result<TimeMap> {
        if !(scale.is_finite() && scale > 0.0) {
            return Err(Error::Edit(format!(
                "a time scale must be a number > 0, got {scale}"
            )));
        }
        let last = (len.saturating_sub(1)) as f64;
        TimeMap::new(vec![(0.0, 0.0), (last, (last * scale).round().max(1.0))])
    }

    /// A keyed map: `keys` are `(old frame, new frame)` pairs in the motion's absolute frame
    /// numbers, strictly inside `range`. The range start stays put and the frames after the
    /// last key keep their speed, so the range's end moves by `new - old` of the last key.
    pub fn keys(range: FrameRange, keys: &[(f64, f64)]) -> Result<TimeMap> {
        let (s, last) = (range.start as f64, (range.end - 1) as f64);
        let mut points = vec![(0.0, 0.0)];
        for &(old, new) in keys {
            if !(old > s && old < last && old.fract() == 0.0 && new.fract() == 0.0) {
                return Err(Error::Edit(format!(
                    "time key {old} -> {new}: keys are whole frames strictly inside [{}:{}]",
                    range.start,
                    range.end - 1
                )));
            }
            points.push((old - s, new - s));
        }
        let (lo, ln) = *points.last().unwrap_or(&(0.0, 0.0));
        points.push((last - s, last - s + (ln - lo)));
        TimeMap::new(points)
    }

    /// The map through the new times of each old frame `0, 1, ...`, made strictly increasing
    /// and stretched so that its end is a whole frame.
    pub fn from_samples(new_times: &[f64]) -> Result<TimeMap> {
        let mut points = Vec::with_capacity(new_times.len());
        let mut prev = f64::NEG_INFINITY;
        for (j, &t) in new_times.iter().enumerate() {
            let t = if j == 0 { 0.0 } else { t.max(prev + 1e-3) };
            points.push((j as f64, t));
            prev = t;
        }
        let end = points.last().map_or(0.0, |p| p.1);
        let whole = end.round().max(1.0);
        for p in &mut points {
            p.1 *= whole / end.max(1e-9);
        }
        TimeMap::new(points)
    }

    fn new(points: Vec<(f64, f64)>) -> Result<TimeMap> {
        let ok = points.len() >= 2
            && points.iter().all(|p| p.0.is_finite() && p.1.is_finite())
            && points
                .windows(2)
                .all(|w| w[1].0 > w[0].0 && w[1].1 > w[0].1);
        if !ok {
            return Err(Error::Edit(
                "a time map must run forward: each key's old and new frames after the last's"
                    .into(),
            ));
        }
        Ok(TimeMap { points })
    }

    /// Old frames covered (`len`).
    pub fn old_len(&self) -> usize {
        self.points.last().map_or(0, |p| p.0 as usize + 1)
    }

    /// Frames of the range after the warp.
    pub fn new_len(&self) -> usize {
        // Saturating: a hostile key may ask for more frames than exist; resample refuses it.
        self.points
            .last()
            .map_or(0, |p| (p.1.round() as usize).saturating_add(1))
    }

    /// New time of old time `t` (extended linearly beyond the ends).
    pub fn forward(&self, t: f64) -> f64 {
        interpolate(&self.points, t, |p| p.0, |p| p.1)
    }

    /// Old time of new time `u`.
    pub fn inverse(&self, u: f64) -> f64 {
        interpolate(&self.points, u, |p| p.1, |p| p.0)
    }

    /// The map scaled towards the identity: `t + strength * (map(t) - t)`.
    pub fn with_strength(&self, strength: f64) -> Result<TimeMap> {
        let last = self.points.last().map_or(0.0, |p| p.0);
        let samples: Vec<f64> = (0..=last as usize)
            .map(|j| {
                let t = j as f64;
                t + strength * (self.forward(t) - t)
            })
            .collect();
        TimeMap::from_samples(&samples)
    }
}

/// Piecewise-linear interpolation of `y(x)` through sorted points, extended linearly.
fn interpolate(
    points: &[(f64, f64)],
    v: f64,
    x: impl Fn(&(f64, f64)) -> f64,
    y: impl Fn(&(f64, f64)) -> f64,
) -> f64 {
    let i = points
        .partition_point(|p| x(p) <= v)
        .clamp(1, points.len() - 1);
    let (a, b) = (&points[i - 1], &points[i]);
    y(a) + (v - x(a)) * (y(b) - y(a)) / (x(b) - x(a))
}

/// `motion` with the frames `range` replaced by their resampling through `map`; returns the
/// motion and the range's new extent. The range may grow to [`MAX_STRETCH`] times its length.
pub fn resample(motion: &Motion, range: FrameRange, map: &TimeMap) -> Result<(Motion, FrameRange)> {
    resample_within(motion, range, map, MAX_STRETCH * range.len().max(1))
}

/// [`resample`], with the range allowed to grow to `max_len` frames at most: what a chain of
/// re-timings of one clip has left of its [`MAX_STRETCH`] budget, checked before anything
/// is allocated.
pub fn resample_within(
    motion: &Motion,
    range: FrameRange,
    map: &TimeMap,
    max_len: usize,
) -> Result<(Motion, FrameRange)> {
    if map.old_len() != range.len() {
        return Err(Error::Edit(format!(
            "a time map of {} frames applied to a range of {}",
            map.old_len(),
            range.len()
        )));
    }
    let new_len = map.new_len();
    let frames = (motion.frame_count() - range.len()).saturating_add(new_len);
    if new_len > max_len.min(MAX_STRETCH * range.len().max(1)) || frames > MAX_FRAMES {
        return Err(Error::Edit(format!(
            "re-timing [{}:{}) to {new_len} frames is beyond the limits ({MAX_STRETCH}x the \
             clip as the statement gave it, over all its steps; {MAX_FRAMES} frames in a motion)",
            range.start, range.end
        )));
    }
    let s = motion.skeleton();
    let mut curves = vec![0.0f32; s.channel_count() * frames];
    let times: Vec<f64> = (0..new_len)
        .map(|u| {
            let t = map.inverse(u as f64).clamp(0.0, (range.len() - 1) as f64);
            range.start as f64 + t
        })
        .collect();
    for c in 0..s.channel_count() {
        let src = motion.curve(c);
        let dst = &mut curves[c * frames..(c + 1) * frames];
        dst[..range.start].copy_from_slice(&src[..range.start]);
        dst[range.start + new_len..].copy_from_slice(&src[range.end..]);
        for (u, &t) in times.iter().enumerate() {
            dst[range.start + u] = lerp(src, t) as f32;
        }
    }
    for joint in 0..s.joint_count() {
        let chans: Vec<(usize, Axis)> = s
            .channels()
            .iter()
            .enumerate()
            .filter(|(_, ch)| ch.joint == joint)
            .filter_map(|(i, ch)| match ch.kind {
                ChannelKind::Rotation(a) => Some((i, a)),
                ChannelKind::Position(_) => None,
            })
            .collect();
        let distinct = chans.len() == 3
            && chans[0].1 != chans[1].1
            && chans[1].1 != chans[2].1
            && chans[0].1 != chans[2].1;
        if !distinct {
            continue; // 1 or 2 rotation channels: linear interpolation is the arc already
        }
        let order = [chans[0].1, chans[1].1, chans[2].1];
        for (u, &t) in times.iter().enumerate() {
            let f = range.start + u;
            let reference = [0, 1, 2].map(|k| f64::from(curves[chans[k].0 * frames + f]));
            let best = nearest_euler(slerp_at(motion, &chans, order, t), reference);
            for (k, &(c, _)) in chans.iter().enumerate() {
                curves[c * frames + f] = best[k] as f32;
            }
        }
    }
    let out = Motion::new(
        motion.name(),
        s.clone(),
        motion.frame_time(),
        frames,
        curves,
    )?;
    Ok((
        out,
        FrameRange {
            start: range.start,
            end: range.start + new_len,
        },
    ))
}

fn lerp(curve: &[f32], t: f64) -> f64 {
    let i = (t.floor() as usize).min(curve.len() - 1);
    let j = (i + 1).min(curve.len() - 1);
    let a = t - i as f64;
    f64::from(curve[i]) * (1.0 - a) + f64::from(curve[j]) * a
}

/// The joint's rotation at fractional frame `t`, slerped between its neighbouring frames.
fn slerp_at(motion: &Motion, chans: &[(usize, Axis)], order: [Axis; 3], t: f64) -> [f64; 3] {
    let last = motion.frame_count() - 1;
    let i = (t.floor() as usize).min(last);
    let j = (i + 1).min(last);
    let euler =
        |f: usize| -> [f64; 3] { [0, 1, 2].map(|k| f64::from(motion.value(f, chans[k].0))) };
    let qa = to_quat(&from_euler(&order, &euler(i)));
    let qb = to_quat(&from_euler(&order, &euler(j)));
    to_euler(&from_quat(&slerp(&qa, &qb, t - i as f64)), order)
}

/// Of the two Euler triples of a rotation (`(a, b, c)` and `(a + 180, 180 - b, c + 180)`),
/// each angle shifted by whole turns, the one closest to `reference` (the linear
/// interpolation): keeps the resampled curves continuous with their neighbours.
fn nearest_euler(e: [f64; 3], reference: [f64; 3]) -> [f64; 3] {
    let near = |v: f64, r: f64| v + 360.0 * ((r - v) / 360.0).round();
    let fit = |c: [f64; 3]| -> ([f64; 3], f64) {
        let c = [0, 1, 2].map(|k| near(c[k], reference[k]));
        let d = (0..3).map(|k| (c[k] - reference[k]).powi(2)).sum();
        (c, d)
    };
    let (a, da) = fit(e);
    let (b, db) = fit([e[0] + 180.0, 180.0 - e[1], e[2] + 180.0]);
    if db < da { b } else { a }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic;

    fn take() -> Motion {
        synthetic::generate(&synthetic::Config {
            seconds: 4.0,
            fps: 30.0,
            seed: 3,
            ..Default::default()
        })
        .motion
    }

    #[test]
    fn scale_two_doubles_the_range_and_keeps_the_rest() {
        let m = take();
        let r = FrameRange { start: 30, end: 61 };
        let (out, nr) = resample(&m, r, &TimeMap::scale(r.len(), 2.0).unwrap()).unwrap();
        assert_eq!(nr, FrameRange { start: 30, end: 91 });
        assert_eq!(out.frame_count(), m.frame_count() + 30);
        for c in 0..m.skeleton().channel_count() {
            assert_eq!(&out.curve(c)[..30], &m.curve(c)[..30]);
            assert_eq!(&out.curve(c)[91..], &m.curve(c)[61..]);
            // Even new frames are the old frames exactly (up to the Euler round trip).
            for k in 0..=30 {
                let (a, b) = (out.curve(c)[30 + 2 * k], m.curve(c)[30 + k]);
                assert!((a - b).abs() < 1e-3, "channel {c} frame {k}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn keys_pin_the_start_and_shift_the_end() {
        let r = FrameRange {
            start: 100,
            end: 200,
        };
        let map = TimeMap::keys(r, &[(150.0, 170.0)]).unwrap();
        assert_eq!(map.new_len(), 120);
        assert_eq!(map.forward(50.0), 70.0);
        assert_eq!(map.inverse(70.0), 50.0);
        assert!(TimeMap::keys(r, &[(150.0, 170.0), (160.0, 165.0)]).is_err());
        assert!(TimeMap::keys(r, &[(100.0, 110.0)]).is_err());
    }

    #[test]
    fn identity_strength_zero_changes_nothing() {
        let m = take();
        let r = FrameRange { start: 10, end: 50 };
        let map = TimeMap::scale(r.len(), 1.7)
            .unwrap()
            .with_strength(0.0)
            .unwrap();
        assert_eq!(map.new_len(), r.len());
        let (out, _) = resample(&m, r, &map).unwrap();
        for c in 0..m.skeleton().channel_count() {
            for (a, b) in out.curve(c).iter().zip(m.curve(c)) {
                assert!((a - b).abs() < 1e-3);
            }
        }
    }
}
