//! Blending another clip into a range: the clip is aligned to the range by DTW on the blended
//! channels (any lengths, no band), then mixed in with a weight curve.

use crate::error::{Error, Result};
use crate::matching::distance::{Series, dtw_path};
use crate::model::motion::{FrameRange, Motion};

/// The largest DTW matrix an alignment may fill (cells of 8 bytes: 400 MB).
pub const MAX_ALIGNMENT_CELLS: usize = 50_000_000;

/// For each blended channel (by index into `motion`), the clip's values aligned to the frames
/// of `range`: frame `j` of the range gets the mean of the clip frames the DTW path pairs
/// with it.
pub fn aligned_clip(
    motion: &Motion,
    range: FrameRange,
    clip: &Motion,
    channels: &[usize],
) -> Result<Vec<Vec<f64>>> {
    let s = motion.skeleton();
    let mut clip_cols = Vec::with_capacity(channels.len());
    for &c in channels {
        let name = s.channel_name(c);
        let k = (0..clip.skeleton().channel_count())
            .find(|&k| clip.skeleton().channel_name(k) == name)
            .ok_or_else(|| {
                Error::Edit(format!(
                    "the blended clip '{}' has no channel {name}",
                    clip.name()
                ))
            })?;
        clip_cols.push(k);
    }
    let rows = |m: &Motion, cols: &[usize], r: FrameRange| -> Series {
        let mut data = Vec::with_capacity(cols.len() * r.len());
        for t in r.start..r.end {
            data.extend(cols.iter().map(|&c| m.value(t, c)));
        }
        Series::new(cols.len(), data)
    };
    let target = rows(motion, channels, range);
    let whole = FrameRange {
        start: 0,
        end: clip.frame_count(),
    };
    let source = rows(clip, &clip_cols, whole);
    let cells = range.len().saturating_mul(clip.frame_count());
    if cells > MAX_ALIGNMENT_CELLS {
        return Err(Error::Edit(format!(
            "aligning a clip of {} frames to a range of {} would take {cells} DTW cells (the \
             limit is {MAX_ALIGNMENT_CELLS}): blend a shorter clip or range",
            clip.frame_count(),
            range.len()
        )));
    }
    let radius = range.len().max(clip.frame_count());
    let (_, path) = dtw_path(target.view(), source.view(), radius)
        .ok_or_else(|| Error::Edit("the blended clip cannot be aligned".into()))?;
    let mut sums = vec![vec![0.0; range.len()]; channels.len()];
    let mut counts = vec![0usize; range.len()];
    for &(j, i) in &path {
        counts[j] += 1;
        for (k, &c) in clip_cols.iter().enumerate() {
            sums[k][j] += f64::from(clip.value(i, c));
        }
    }
    for col in &mut sums {
        for (v, &n) in col.iter_mut().zip(&counts) {
            *v /= n.max(1) as f64;
        }
    }
    Ok(sums)
}
