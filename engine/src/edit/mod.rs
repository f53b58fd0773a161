//! Motion editing: operations on a frame range of a motion, and their replication onto
//! matches ([`replicate`]).
//!
//! Every operation works on the motion's channel curves (Euler angles in degrees, unwrapped,
//! and positions in the file's units). Value operations compute new values for the frames of
//! the range on the selected channels, and the result is faded in and out:
//! `v'(t) = v(t) + strength * fade(t) * (new(t) - v(t))` where `fade` is 0 on the range's
//! first and last frame and rises to 1 over [`fade_frames`] frames (smoothstep), so an edit
//! never leaves a jump at a range boundary. Time operations resample the range
//! instead (its ends stay in place, so no jump either) and change the frame count.
//!
//! | operation | what it does | source |
//! |---|---|---|
//! | `smooth(sigma)` | Gaussian smoothing, `sigma` in frames, kernel cut at 3 sigma | |
//! | `filter(median = w)` | running median over `w` frames: removes spikes | |
//! | `filter(average = w)` | moving average over `w` frames | |
//! | `filter(lowpass = hz)` | zero-phase Hamming-windowed sinc, cutoff in Hz | |
//! | `waveshape(gain / cubic / curve)` | transfer function on normalised values ([`waveshape`]) | Bruderlin & Williams 1995 |
//! | `displace(keys)` | displacement map: keyed offsets, natural cubic spline, zero at the range ends | Witkin & Popovic 1995 |
//! | `timewarp(scale)` / `timewarp(keys)` | re-time the range; rotations slerped per joint | Witkin & Popovic 1995 |
//! | `blend(clip, weight)` | mix a clip in, aligned to the range by DTW | |
//! | `effort(bands, timing)` | per-band gains of a multiresolution decomposition plus a time scale ([`multires`]) | Bruderlin & Williams 1995; EMOTE (Chi et al. 2000) |
//! | `exaggerate(amount)` | `effort` with every band scaled by `amount` around the trend | |

pub mod blend;
pub mod filter;
pub mod multires;
pub mod replicate;
pub mod spline;
pub mod timewarp;
pub mod waveshape;

use crate::error::{Error, Result};
use crate::features::body_parts::{BodyParts, GROUP_NAMES, nearest};
use crate::model::glob;
use crate::model::motion::{FrameRange, Motion};
use spline::Spline;
use timewarp::{MAX_STRETCH, TimeMap, resample_within};
use waveshape::Shape;

/// A weight curve for `blend`.
#[derive(Debug, Clone, PartialEq)]
pub enum Weight {
    /// The same weight on every frame.
    Constant(f64),
    /// `(frame, weight)` keys in the motion's frame numbers, interpolated by a natural cubic
    /// spline (held constant beyond the first and last key).
    Keys(Vec<(f64, f64)>),
}

/// One edit operation.
#[derive(Debug, Clone, PartialEq)]
pub enum Op {
    /// Gaussian smoothing, `sigma` frames.
    Smooth(f64),
    /// Running median over this many frames.
    Median(usize),
    /// Moving average over this many frames.
    Average(usize),
    /// Low-pass with this cutoff in Hz.
    LowPass(f64),
    /// Waveshaping with a gain.
    Gain(f64),
    /// Waveshaping with the cubic `x + a (x - x^3)`.
    Cubic(f64),
    /// Waveshaping through keyed `(x, y)` pairs on normalised values.
    Curve(Vec<(f64, f64)>),
    /// Displacement map: `(frame, offset)` keys strictly inside the range.
    Displace(Vec<(f64, f64)>),
    /// Uniform re-timing: the range lasts `scale` times as long.
    TimeScale(f64),
    /// Keyed re-timing: `(old frame, new frame)` keys strictly inside the range.
    TimeKeys(Vec<(f64, f64)>),
    /// Blend a clip in with a weight curve.
    Blend {
        /// The clip (its own frames only).
        clip: Box<Motion>,
        /// How much of it.
        weight: Weight,
    },
    /// Per-band gains (finest band first) and a time scale.
    Effort {
        /// One gain per band.
        bands: Vec<f64>,
        /// Time scale (`1` keeps the timing; `1.2` is 20% slower).
        timing: f64,
    },
    /// Every band of the decomposition scaled by this amount.
    Exaggerate(f64),
}

/// How an operation is carried to a match (see [`replicate`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Re-applied to the match's own frames (filters, waveshaping, effort, time scale).
    Filter,
    /// The query's per-frame displacement remapped through the alignment (displace, blend).
    Displacement,
    /// The query's time map composed with the alignment (keyed timewarp).
    Retime,
}

impl Op {
    /// The operation's name in the query language.
    pub fn name(&self) -> &'static str {
        match self {
            Op::Smooth(_) => "smooth",
            Op::Median(_) | Op::Average(_) | Op::LowPass(_) => "filter",
            Op::Gain(_) | Op::Cubic(_) | Op::Curve(_) => "waveshape",
            Op::Displace(_) => "displace",
            Op::TimeScale(_) | Op::TimeKeys(_) => "timewarp",
            Op::Blend { .. } => "blend",
            Op::Effort { .. } => "effort",
            Op::Exaggerate(_) => "exaggerate",
        }
    }

    /// How the operation replicates.
    pub fn kind(&self) -> Kind {
        match self {
            Op::Displace(_) | Op::Blend { .. } => Kind::Displacement,
            Op::TimeKeys(_) => Kind::Retime,
            _ => Kind::Filter,
        }
    }

    /// True if the operation can change the range's length.
    pub fn retimes(&self) -> bool {
        match self {
            Op::TimeScale(s) => *s != 1.0,
            Op::TimeKeys(_) => true,
            Op::Effort { timing, .. } => *timing != 1.0,
            _ => false,
        }
    }
}

/// An operation and the channels it changes.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// The operation.
    pub op: Op,
    /// Body-part groups, joint globs (`"LeftArm*"`) or channel globs (`"LeftArm.Z*"`);
    /// empty for every channel. Time operations always move every channel.
    pub targets: Vec<String>,
}

/// The largest Gaussian sigma, in frames (its kernel spans 6 sigma).
pub const MAX_SIGMA: f64 = 1000.0;

/// The widest median or moving-average window, in frames.
pub const MAX_FILTER_WIDTH: usize = 1001;

/// Frames over which an edit fades in (and out) at each end of a range of `len` frames.
pub fn fade_frames(len: usize) -> usize {
    (len / 8).clamp(1, 8)
}

/// The fade factor of frame `t` of a range of `len` frames: 0 on the range's first and last
/// frame (so the frames either side of each boundary keep their values and their jump),
/// rising by smoothstep to 1 over [`fade_frames`] frames.
pub fn fade(t: usize, len: usize) -> f64 {
    let f = fade_frames(len) as f64;
    let x = (t.min(len - 1 - t) as f64 / f).min(1.0);
    x * x * (3.0 - 2.0 * x)
}

/// The channels of `motion` that `targets` select (every channel if empty).
pub fn channels(motion: &Motion, targets: &[String]) -> Result<Vec<usize>> {
    let s = motion.skeleton();
    if targets.is_empty() {
        return Ok((0..s.channel_count()).collect());
    }
    let parts = BodyParts::resolve(s);
    let mut out = Vec::new();
    for t in targets {
        let of_joints = |joints: &[usize]| -> Vec<usize> {
            (0..s.channel_count())
                .filter(|&c| joints.contains(&s.channels()[c].joint))
                .collect()
        };
        let found: Vec<usize> = if let Some(g) = parts.group(t) {
            of_joints(g)
        } else if t.contains('.') {
            (0..s.channel_count())
                .filter(|&c| glob::matches(t, &s.channel_name(c)))
                .collect()
        } else {
            let joints: Vec<usize> = (0..s.joint_count())
                .filter(|&j| glob::matches(t, &s.joint(j).name))
                .collect();
            of_joints(&joints)
        };
        if found.is_empty() {
            let candidates = GROUP_NAMES
                .iter()
                .map(|g| g.to_string())
                .chain(s.joints().iter().map(|j| j.name.clone()));
            return Err(Error::UnknownName {
                kind: "group, joint or channel",
                name: format!("{t}' in motion '{}", motion.name()),
                suggestion: nearest(t, candidates),
            });
        }
        out.extend(found);
    }
    out.sort_unstable();
    out.dedup();
    Ok(out)
}

/// Applies one step to frames `range` of `motion` at `strength` (0 leaves it unchanged, 1 is
/// the full edit); returns the edited motion and the range's new extent.
pub fn apply(
    motion: &Motion,
    range: FrameRange,
    step: &Step,
    strength: f64,
) -> Result<(Motion, FrameRange)> {
    apply_within(
        motion,
        range,
        step,
        strength,
        MAX_STRETCH * range.len().max(1),
    )
}

/// [`apply`], with a re-timed range allowed to grow to `max_len` frames (see
/// [`timewarp::resample_within`]).
pub fn apply_within(
    motion: &Motion,
    range: FrameRange,
    step: &Step,
    strength: f64,
    max_len: usize,
) -> Result<(Motion, FrameRange)> {
    let resample = |m: &Motion, r: FrameRange, map: &TimeMap| resample_within(m, r, map, max_len);
    let range = FrameRange::new(range.start, range.end, motion.frame_count())?;
    if range.len() < 2 {
        return Err(Error::Edit(format!(
            "an edit needs a range of at least 2 frames, [{}:{}) has {}",
            range.start,
            range.end,
            range.len()
        )));
    }
    let mix = |g: f64| 1.0 + strength * (g - 1.0);
    match &step.op {
        Op::TimeScale(scale) => resample(motion, range, &TimeMap::scale(range.len(), mix(*scale))?),
        Op::TimeKeys(keys) => resample(
            motion,
            range,
            &TimeMap::keys(range, keys)?.with_strength(strength)?,
        ),
        Op::Effort { bands, timing } => {
            let gains: Vec<f64> = bands.iter().map(|&g| mix(g)).collect();
            let shaped = values(motion, range, step, strength, |_, curve, _| {
                effort_values(curve, range, &gains)
            })?;
            if *timing == 1.0 {
                return Ok((shaped, range));
            }
            resample(&shaped, range, &TimeMap::scale(range.len(), mix(*timing))?)
        }
        Op::Blend { clip, weight } => {
            let chans = channels(motion, &step.targets)?;
            let aligned = blend::aligned_clip(motion, range, clip, &chans)?;
            let w = weight_curve(range, weight)?;
            let out = values(motion, range, step, strength, |c, _, v| {
                let k = chans
                    .binary_search(&c)
                    .map_err(|_| Error::Edit("blend channel".into()))?;
                Ok(v.iter()
                    .zip(&aligned[k])
                    .zip(&w)
                    .map(|((&x, &a), &w)| f64::from(x) + w * (a - f64::from(x)))
                    .collect())
            })?;
            Ok((out, range))
        }
        _ => Ok((
            values(motion, range, step, strength, |_, curve, v| {
                new_values(motion, range, &step.op, curve, v)
            })?,
            range,
        )),
    }
}

fn effort_values(curve: &[f32], range: FrameRange, gains: &[f64]) -> Result<Vec<f64>> {
    let most = multires::max_bands(range.len());
    if gains.is_empty() || gains.len() > most {
        return Err(Error::Edit(format!(
            "effort takes 1 to {most} band gains for a range of {} frames, got {}",
            range.len(),
            gains.len()
        )));
    }
    Ok(multires::band_gains(curve, range, gains))
}

/// The largest magnitude an edit may give a channel: far beyond any angle in degrees or
/// position in a capture's units, and well inside `f32`. Past it, unwrapping a rotation into
/// one turn loses every digit (`displace(keys = (160: 1e20))`), and what is stored would no
/// longer be what the edit computed.
pub const MAX_EDITED_VALUE: f64 = 1e7;

/// The edited motion from its new curves, refused (naming the first value) if an edit left a
/// value that is not finite or beyond [`MAX_EDITED_VALUE`]: nothing is written then.
pub(crate) fn edited(original: &Motion, frames: usize, curves: Vec<f32>) -> Result<Motion> {
    if let Some(i) = curves
        .iter()
        .position(|v| !(v.is_finite() && f64::from(v.abs()) <= MAX_EDITED_VALUE))
    {
        return Err(Error::Edit(format!(
            "the edit would set {} of motion '{}' at frame {} to {}, beyond the {MAX_EDITED_VALUE:e} \
             any channel may hold; nothing was changed",
            original.skeleton().channel_name(i / frames.max(1)),
            original.name(),
            i % frames.max(1),
            curves[i]
        )));
    }
    Motion::new(
        original.name(),
        original.skeleton().clone(),
        original.frame_time(),
        frames,
        curves,
    )
}

/// Runs `f(channel, curve, range values)` on every selected channel and mixes its output in with the
/// fade and the strength.
fn values(
    motion: &Motion,
    range: FrameRange,
    step: &Step,
    strength: f64,
    f: impl Fn(usize, &[f32], &[f32]) -> Result<Vec<f64>>,
) -> Result<Motion> {
    let chans = channels(motion, &step.targets)?;
    let frames = motion.frame_count();
    let mut curves = motion.curves().to_vec();
    for c in chans {
        let curve = motion.curve(c);
        let new = f(c, curve, &curve[range.start..range.end])?;
        let dst = &mut curves[c * frames + range.start..c * frames + range.end];
        for (t, (d, n)) in dst.iter_mut().zip(&new).enumerate() {
            let v = f64::from(*d);
            *d = (v + strength * fade(t, range.len()) * (n - v)) as f32;
        }
    }
    edited(motion, frames, curves)
}

/// The unfaded new values of one channel under a value operation.
fn new_values(
    motion: &Motion,
    range: FrameRange,
    op: &Op,
    curve: &[f32],
    v: &[f32],
) -> Result<Vec<f64>> {
    let positive = |what: &str, x: f64| {
        if x.is_finite() && x > 0.0 {
            Ok(())
        } else {
            Err(Error::Edit(format!("{what} must be a number > 0, got {x}")))
        }
    };
    // Bounds that keep a hostile parameter from taking unbounded memory or time.
    let width = |what: &str, w: usize| {
        if (1..=MAX_FILTER_WIDTH).contains(&w) {
            Ok(w)
        } else {
            Err(Error::Edit(format!(
                "a {what} window of {w} frames: the limit is {MAX_FILTER_WIDTH}"
            )))
        }
    };
    Ok(match op {
        Op::Smooth(sigma) => {
            positive("smooth's sigma", *sigma)?;
            if *sigma > MAX_SIGMA {
                return Err(Error::Edit(format!(
                    "smooth's sigma of {sigma} frames is above the limit of {MAX_SIGMA}"
                )));
            }
            filter::gaussian(curve, range, *sigma)
        }
        Op::Median(w) => filter::median(curve, range, width("median", *w)?),
        Op::Average(w) => filter::moving_average(curve, range, width("moving-average", *w)?),
        Op::LowPass(hz) => {
            positive("the low-pass cutoff", *hz)?;
            let nyquist = motion.fps() / 2.0;
            if *hz >= nyquist {
                return Err(Error::Edit(format!(
                    "a low-pass cutoff of {hz} Hz is not below the Nyquist frequency of a \
                     {} fps motion ({nyquist} Hz)",
                    motion.fps()
                )));
            }
            filter::low_pass(curve, range, *hz, motion.fps())
        }
        Op::Gain(g) => waveshape::shape(v, &Shape::Gain(*g)),
        Op::Cubic(a) => {
            if !(-1.0..=0.5).contains(a) {
                return Err(Error::Edit(format!(
                    "waveshape's cubic amount must lie in [-1, 0.5] to stay monotone, got {a}"
                )));
            }
            waveshape::shape(v, &Shape::Cubic(*a))
        }
        Op::Curve(keys) => waveshape::shape(v, &Shape::Keys(spline_of(keys, "waveshape curve")?)),
        Op::Displace(keys) => {
            let map = displacement(range, keys)?;
            v.iter()
                .enumerate()
                .map(|(t, &x)| f64::from(x) + map.at((range.start + t) as f64))
                .collect()
        }
        Op::Exaggerate(a) => {
            let k = multires::max_bands(range.len()).min(5);
            multires::band_gains(curve, range, &vec![*a; k])
        }
        Op::Blend { .. } | Op::TimeScale(_) | Op::TimeKeys(_) | Op::Effort { .. } => {
            return Err(Error::Edit(format!(
                "{} is not a per-channel value edit",
                op.name()
            )));
        }
    })
}

/// The blend weight of each frame of `range`.
fn weight_curve(range: FrameRange, weight: &Weight) -> Result<Vec<f64>> {
    let ok = |w: f64| {
        if (0.0..=1.0).contains(&w) {
            Ok(w)
        } else {
            Err(Error::Edit(format!(
                "a blend weight must lie in [0, 1], got {w}"
            )))
        }
    };
    match weight {
        Weight::Constant(w) => Ok(vec![ok(*w)?; range.len()]),
        Weight::Keys(keys) => {
            for k in keys {
                ok(k.1)?;
            }
            let s = spline_of(keys, "a blend weight curve")?;
            Ok((range.start..range.end)
                .map(|t| s.at(t as f64).clamp(0.0, 1.0))
                .collect())
        }
    }
}

fn spline_of(keys: &[(f64, f64)], what: &str) -> Result<Spline> {
    Spline::new(keys).ok_or_else(|| {
        Error::Edit(format!(
            "{what} needs two or more keys in increasing order, with finite values"
        ))
    })
}

/// The displacement spline: zero at the range's first and last frame, through the keys.
fn displacement(range: FrameRange, keys: &[(f64, f64)]) -> Result<Spline> {
    let (s, e) = (range.start as f64, (range.end - 1) as f64);
    if let Some(k) = keys.iter().find(|k| !(k.0 > s && k.0 < e)) {
        return Err(Error::Edit(format!(
            "displacement key at frame {}: keys lie strictly inside the range [{}:{}) because \
             the displacement eases to zero at its ends",
            k.0, range.start, range.end
        )));
    }
    let mut all = vec![(s, 0.0)];
    all.extend_from_slice(keys);
    all.push((e, 0.0));
    spline_of(&all, "displace")
}
