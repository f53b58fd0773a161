//! Motions: a skeleton plus one contiguous `f32` curve per channel.
//!
//! Frame ranges are half-open everywhere in mocapdb: `[start, end)` holds the frames
//! `start, start + 1, ..., end - 1`, so a range's length is `end - start` and adjacent ranges
//! share no frame.

use crate::error::{Error, Result};
use crate::model::skeleton::Skeleton;
use crate::model::unwrap::unwrap_degrees;

/// A half-open frame range `[start, end)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct FrameRange {
    /// First frame in the range.
    pub start: usize,
    /// One past the last frame in the range.
    pub end: usize,
}

impl FrameRange {
    /// A range, checked to be non-empty and to fit a motion of `frames` frames.
    pub fn new(start: usize, end: usize, frames: usize) -> Result<FrameRange> {
        if start >= end || end > frames {
            return Err(Error::FrameRange { start, end, frames });
        }
        Ok(FrameRange { start, end })
    }

    /// Number of frames in the range.
    pub fn len(&self) -> usize {
        self.end - self.start
    }

    /// True for an empty range.
    pub fn is_empty(&self) -> bool {
        self.end <= self.start
    }

    /// True if the two ranges share at least one frame.
    pub fn overlaps(&self, other: &FrameRange) -> bool {
        self.start < other.end && other.start < self.end
    }
}

/// A motion: name, frame time, skeleton and channel-major curves.
///
/// `curve(c)` is channel `c`'s values over every frame, one contiguous slice; rotation curves
/// are stored unwrapped (see [`crate::model::unwrap`]).
///
/// ```
/// use mocapdb::{Motion, synthetic};
/// let take = synthetic::generate(&synthetic::Config { seconds: 2.0, seed: 7, ..Default::default() });
/// let m: &Motion = &take.motion;
/// assert_eq!(m.curve(0).len(), m.frame_count());
/// ```
#[derive(Debug, Clone)]
pub struct Motion {
    name: String,
    skeleton: Skeleton,
    frame_time: f64,
    frames: usize,
    curves: Vec<f32>,
    source: Option<Source>,
}

/// Two motions are equal when their name, skeleton, timing and curves are: where they were
/// read from ([`Motion::source`]) is not part of the motion.
impl PartialEq for Motion {
    fn eq(&self, other: &Motion) -> bool {
        self.name == other.name
            && self.skeleton == other.skeleton
            && self.frame_time == other.frame_time
            && self.frames == other.frames
            && self.curves == other.curves
    }
}

/// The file a motion was read from: what `DESCRIBE` says of its origin (and, as JSON, what
/// the `\0sources` record keeps per motion).
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Source {
    /// The path as it was given.
    pub path: String,
    /// SHA-256 of the file's bytes, in hex.
    pub sha256: String,
    /// The file's length.
    pub bytes: u64,
}

impl Motion {
    /// Builds a motion from channel-major curves (`curves.len() == channels * frames`).
    ///
    /// Rotation curves are unwrapped here, so every motion obeys the same rule whatever its
    /// source. Values must be finite and `frame_time` positive.
    pub fn new(
        name: impl Into<String>,
        skeleton: Skeleton,
        frame_time: f64,
        frames: usize,
        mut curves: Vec<f32>,
    ) -> Result<Motion> {
        check_frame_time(frame_time)?;
        let channels = skeleton.channel_count();
        if curves.len() != channels.saturating_mul(frames) {
            return Err(Error::InvalidMotion(format!(
                "{} values do not fill {} channels x {} frames",
                curves.len(),
                channels,
                frames
            )));
        }
        if let Some(i) = curves.iter().position(|v| !v.is_finite()) {
            return Err(Error::InvalidMotion(format!(
                "channel {} frame {} is not a finite number",
                skeleton.channel_name(i / frames.max(1)),
                i % frames.max(1)
            )));
        }
        if frames > 0 {
            for (c, ch) in skeleton.channels().iter().enumerate() {
                if ch.kind.is_rotation() {
                    unwrap_degrees(&mut curves[c * frames..(c + 1) * frames]);
                }
            }
        }
        Ok(Motion {
            name: name.into(),
            skeleton,
            frame_time,
            frames,
            curves,
            source: None,
        })
    }

    /// Builds a motion from frame-major values (one row of `channels` values per frame, as in
    /// a BVH MOTION section).
    pub fn from_frame_major(
        name: impl Into<String>,
        skeleton: Skeleton,
        frame_time: f64,
        values: &[f32],
    ) -> Result<Motion> {
        let channels = skeleton.channel_count();
        let frames = values.len().checked_div(channels).unwrap_or(0);
        if frames * channels != values.len() {
            return Err(Error::InvalidMotion(format!(
                "{} values are not a whole number of frames of {} channels",
                values.len(),
                channels
            )));
        }
        let mut curves = vec![0.0f32; values.len()];
        for (f, row) in values.chunks_exact(channels.max(1)).enumerate() {
            for (c, &v) in row.iter().enumerate() {
                curves[c * frames + f] = v;
            }
        }
        Motion::new(name, skeleton, frame_time, frames, curves)
    }

    /// The file the motion was read from, if it was (kept through the database and edits).
    pub fn source(&self) -> Option<&Source> {
        self.source.as_ref()
    }

    /// Records (or forgets) the file the motion was read from.
    pub fn set_source(&mut self, source: Option<Source>) {
        self.source = source;
    }

    /// The motion's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Renames the motion.
    pub fn set_name(&mut self, name: impl Into<String>) {
        self.name = name.into();
    }

    /// The skeleton.
    pub fn skeleton(&self) -> &Skeleton {
        &self.skeleton
    }

    /// Seconds per frame.
    pub fn frame_time(&self) -> f64 {
        self.frame_time
    }

    /// Frames per second.
    pub fn fps(&self) -> f64 {
        1.0 / self.frame_time
    }

    /// Replaces the frame time (for files whose header is wrong).
    pub fn set_frame_time(&mut self, frame_time: f64) -> Result<()> {
        check_frame_time(frame_time)?;
        self.frame_time = frame_time;
        Ok(())
    }

    /// Number of frames.
    pub fn frame_count(&self) -> usize {
        self.frames
    }

    /// Duration in seconds (`frames * frame_time`).
    pub fn duration(&self) -> f64 {
        self.frames as f64 * self.frame_time
    }

    /// Channel `c`'s curve over all frames.
    pub fn curve(&self, c: usize) -> &[f32] {
        &self.curves[c * self.frames..(c + 1) * self.frames]
    }

    /// All curves, channel-major.
    pub fn curves(&self) -> &[f32] {
        &self.curves
    }

    /// The value of channel `c` at `frame`.
    pub fn value(&self, frame: usize, c: usize) -> f32 {
        self.curves[c * self.frames + frame]
    }

    /// The values of every channel at one frame, in file order.
    pub fn frame(&self, frame: usize) -> Vec<f32> {
        (0..self.skeleton.channel_count())
            .map(|c| self.value(frame, c))
            .collect()
    }

    /// A copy of the frames in `range` (half-open), named `name`.
    pub fn slice(&self, range: FrameRange, name: impl Into<String>) -> Result<Motion> {
        let range = FrameRange::new(range.start, range.end, self.frames)?;
        let mut curves = Vec::with_capacity(self.skeleton.channel_count() * range.len());
        for c in 0..self.skeleton.channel_count() {
            curves.extend_from_slice(&self.curve(c)[range.start..range.end]);
        }
        Motion::new(
            name,
            self.skeleton.clone(),
            self.frame_time,
            range.len(),
            curves,
        )
    }
}

/// The shortest frame time accepted, in seconds (10,000 frames per second).
pub const MIN_FRAME_TIME: f64 = 1e-4;
/// The longest frame time accepted, in seconds (one frame every 10 s).
pub const MAX_FRAME_TIME: f64 = 10.0;

/// Refuses a frame time outside [`MIN_FRAME_TIME`]..=[`MAX_FRAME_TIME`]: no capture runs
/// there, and times derived from it (seconds in JSON, resampling, timewarps) would overflow
/// or lose every digit.
pub fn check_frame_time(frame_time: f64) -> Result<()> {
    if (MIN_FRAME_TIME..=MAX_FRAME_TIME).contains(&frame_time) {
        return Ok(());
    }
    Err(Error::InvalidMotion(format!(
        "frame time {frame_time} s is outside {MIN_FRAME_TIME}..={MAX_FRAME_TIME} s \
         (10,000 to 0.1 frames per second)"
    )))
}

/// Columns of `frames` values each, scaled and interleaved frame by frame:
/// `out[t * w + k] = columns[k].0[t] * columns[k].1` for `w = columns.len()`.
///
/// Motions and feature matrices store channel-major; every per-frame pass wants frame-major.
/// Column by column over a whole take, each write would land on its own cache line, so the
/// copy goes in blocks of 64 frames, where the block's rows stay in cache.
pub(crate) fn interleave(frames: usize, columns: &[(&[f32], f32)]) -> Vec<f32> {
    const BLOCK: usize = 64;
    let w = columns.len();
    let mut out = vec![0.0f32; frames * w];
    for start in (0..frames).step_by(BLOCK) {
        let end = (start + BLOCK).min(frames);
        for (k, &(col, scale)) in columns.iter().enumerate() {
            for (t, &v) in (start..end).zip(&col[start..end]) {
                out[t * w + k] = v * scale;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::interleave;

    /// `interleave` against its definition, value by value, for widths and frame counts
    /// around its block of 64 frames.
    #[test]
    fn interleave_is_its_definition_bit_for_bit() {
        for w in [0, 1, 7, 8, 9, 23, 252] {
            for frames in [0, 1, 63, 64, 65, 200] {
                let data: Vec<f32> = (0..frames * w)
                    .map(|i| ((i * 7919) % 1013) as f32 * 0.37 - 50.0)
                    .collect();
                let columns: Vec<(&[f32], f32)> = (0..w)
                    .map(|k| (&data[k * frames..(k + 1) * frames], 0.5 + k as f32 * 0.013))
                    .collect();
                let out = interleave(frames, &columns);
                assert_eq!(out.len(), frames * w);
                for t in 0..frames {
                    for (k, &(col, scale)) in columns.iter().enumerate() {
                        let want = col[t] * scale;
                        assert_eq!(
                            out[t * w + k].to_bits(),
                            want.to_bits(),
                            "w {w} t {t} k {k}"
                        );
                    }
                }
            }
        }
    }
}
