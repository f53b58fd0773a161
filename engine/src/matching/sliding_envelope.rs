//! A target's sliding envelope, kept in blocks made where windows go, so that the candidate
//! envelope bound of neighbouring windows costs a row lookup per query row.
//!
//! The index plan bounds every window that passes LB_Keogh by its own envelope
//! ([`SeriesEnvelope::window_rows`]): per query row `i`, the extremes of the window's frames
//! within `centre_i +- h`, clipped to the window. Built per window that is about three
//! passes over its frames, and the windows that get there come in runs of neighbouring
//! starts (about nine of a group's sixteen on the benchmark's 240-frame queries), whose
//! envelopes agree everywhere but near their ends: a row whose range `[c - h, c + h]` lies
//! inside the window reads the target's own sliding envelope at `s + c`, the extremes of the
//! same frames. Only the rows whose range the window clips (at most `2 h` frames at each end)
//! need extremes of their own, a prefix run from the window's first frame and a suffix run
//! from its last. The extremes of a set of `f32` values do not depend on the order they are
//! taken in (a tie of `0.0` and `-0.0` gives a gap of zero either way), so every row's term,
//! and the bound, is the same to the bit as the window's own envelope gives.
//!
//! [`SeriesEnvelope::window_rows`]: crate::matching::lower_bound::SeriesEnvelope::window_rows

use crate::matching::distance::costs::kept_slot;
use crate::matching::distance::{View, max_f32, min_f32};
use crate::matching::lower_bound::{RowBands, SeriesEnvelope, envelope_cost};
use std::sync::atomic::AtomicUsize;

/// Frames per block of a [`SlidingEnvelope`].
const BLOCK: usize = 64;

/// The sliding envelope of half-width `half` over one target's rows: `lo[f]` and `hi[f]` the
/// extremes of frames `[f - half, f + half]` clipped to the target, per column, in blocks of
/// 64 frames made on first use.
#[derive(Debug)]
pub struct SlidingEnvelope {
    half: usize,
    width: usize,
    frames: usize,
    /// Per block: `lo` of its frames, then `hi`, frame-major (`2 * BLOCK * width` values).
    blocks: Vec<Option<Box<[f32]>>>,
}

impl SlidingEnvelope {
    /// An empty envelope of half-width `half` over a target of `frames` frames of `width`
    /// columns whose rows read up to `overlap + 1` frames as one slice (`None`: any);
    /// `None` where a block's frames with their margins could not be read as one slice
    /// (which would build the whole target).
    pub fn new(
        half: usize,
        width: usize,
        frames: usize,
        overlap: Option<usize>,
    ) -> Option<SlidingEnvelope> {
        let fits = overlap.is_none_or(|v| SlidingEnvelope::read_len(half) <= v);
        fits.then(|| SlidingEnvelope {
            half,
            width,
            frames,
            blocks: (0..frames.div_ceil(BLOCK)).map(|_| None).collect(),
        })
    }

    /// The frames one block reads at half-width `half`: its own and `half` each side.
    pub fn read_len(half: usize) -> usize {
        BLOCK + 2 * half
    }

    /// The half-width it was made for.
    pub fn half(&self) -> usize {
        self.half
    }

    /// The per-row terms of the candidate envelope bound of the window of `len` frames at
    /// `start` of the target, exactly as [`SeriesEnvelope::window_rows`] computes them from
    /// the window's rows; `rows_of(a, n)` gives the target's frames `[a, a + n)`. Returns
    /// their sum, or `None` (the rows then unspecified) if `budget` cannot take a block this
    /// needs, the bands are not this envelope's, or the window is too short for any row to
    /// lie inside it (`len < 2 half + 2`: the window's own envelope is as cheap).
    #[allow(clippy::too_many_arguments)]
    pub fn window_rows<'r>(
        &mut self,
        rows_of: impl Fn(usize, usize) -> View<'r>,
        q: View<'_>,
        start: usize,
        len: usize,
        bands: &RowBands,
        rows: &mut [f64],
        budget: &AtomicUsize,
    ) -> Option<f64> {
        let (h, w, n) = (self.half, self.width, q.frames());
        let fits = start.checked_add(len).is_some_and(|end| end <= self.frames);
        if bands.half != h || len < 2 * h + 2 || !fits || !bands.centres.is_sorted() {
            return None;
        }
        let centres = bands.centres.get(..n)?;
        let inside = |c: usize| c >= h && c + h < len;
        for &c in centres.iter().filter(|&&c| inside(c)) {
            self.block(start + c, &rows_of, budget)?;
        }
        let x = rows_of(start, len);
        // Rows clipped at the left extend a prefix run forward, row by row; rows clipped at
        // the right a suffix run backward, so they are taken last to first.
        let mut run = Run::new(w);
        for (i, &c) in centres.iter().enumerate().filter(|&(_, &c)| c + h < len) {
            let (lo, hi) = if c >= h {
                let f = start + c;
                let block = self.blocks.get(f / BLOCK)?.as_deref()?;
                let at = (f % BLOCK) * w;
                (&block[at..at + w], &block[BLOCK * w + at..][..w])
            } else {
                run.forward_to(x, c + h)
            };
            rows[i] = envelope_cost(q.row(i), lo, hi);
        }
        let mut run = Run::new(w);
        for (i, &c) in centres
            .iter()
            .enumerate()
            .rev()
            .filter(|&(_, &c)| c + h >= len)
        {
            let (lo, hi) = run.backward_to(x, c - h);
            rows[i] = envelope_cost(q.row(i), lo, hi);
        }
        // Summed in row order, as the window's own envelope sums them.
        let mut sum = 0.0;
        for &r in &rows[..n] {
            sum += r;
        }
        Some(sum)
    }

    /// Makes the block holding frame `f` if it is not made yet.
    fn block<'r>(
        &mut self,
        f: usize,
        rows_of: &impl Fn(usize, usize) -> View<'r>,
        budget: &AtomicUsize,
    ) -> Option<()> {
        let (h, w, frames) = (self.half, self.width, self.frames);
        let b = f / BLOCK;
        let slot = self.blocks.get_mut(b)?;
        let fresh = slot.is_none();
        let block = kept_slot(slot, block_len(w), budget)?;
        if fresh {
            let (first, end) = (b * BLOCK, ((b + 1) * BLOCK).min(frames));
            let (a, z) = (first.saturating_sub(h), (end + h).min(frames));
            // Clipping at the span's ends is the target's: the span starts at frame 0 or
            // `h` before the block, and ends at the last frame or `h` after it.
            let (lo, hi) = block.split_at_mut(BLOCK * w);
            let frames = first - a..end - a;
            SeriesEnvelope::extremes_at(rows_of(a, z - a), h, frames, |k, l, u| {
                lo[k * w..][..w].copy_from_slice(l);
                hi[k * w..][..w].copy_from_slice(u);
            });
        }
        Some(())
    }

    /// The bytes one block takes from the budget.
    pub fn block_bytes(width: usize) -> usize {
        block_len(width) * std::mem::size_of::<f32>()
    }
}

/// The values of one block: `lo`, then `hi`, of `BLOCK` frames of `width` columns.
fn block_len(width: usize) -> usize {
    2 * BLOCK * width
}

/// The extremes of a run of a window's frames from its first (forward) or from its last
/// (backward), extended a frame at a time.
struct Run {
    lo: Vec<f32>,
    hi: Vec<f32>,
    /// The frame the run reaches, once started.
    at: Option<usize>,
}

impl Run {
    fn new(width: usize) -> Run {
        Run {
            lo: Vec::with_capacity(width),
            hi: Vec::with_capacity(width),
            at: None,
        }
    }

    /// The extremes of frames `[0, to]` of `x` (`to` no lower than any asked before).
    fn forward_to(&mut self, x: View<'_>, to: usize) -> (&[f32], &[f32]) {
        let mut f = self.start(x, 0);
        while f < to {
            f += 1;
            self.take(x.row(f));
        }
        self.at = Some(f);
        (&self.lo, &self.hi)
    }

    /// The extremes of frames `[from, last]` of `x` (`from` no higher than any asked before).
    fn backward_to(&mut self, x: View<'_>, from: usize) -> (&[f32], &[f32]) {
        let mut f = self.start(x, x.frames() - 1);
        while f > from {
            f -= 1;
            self.take(x.row(f));
        }
        self.at = Some(f);
        (&self.lo, &self.hi)
    }

    /// The frame reached, starting the run at `first` if it has not started.
    fn start(&mut self, x: View<'_>, first: usize) -> usize {
        if let Some(f) = self.at {
            return f;
        }
        self.lo.clear();
        self.lo.extend_from_slice(x.row(first));
        self.hi.clone_from(&self.lo);
        first
    }

    fn take(&mut self, row: &[f32]) {
        let w = row.len();
        let (lo, hi) = (&mut self.lo[..w], &mut self.hi[..w]);
        for c in 0..w {
            lo[c] = min_f32(row[c], lo[c]);
            hi[c] = max_f32(row[c], hi[c]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::matching::distance::Series;

    /// [`crate::matching::lower_bound::tests::values`] with signed zeros mixed in, so that
    /// ties of `0.0` and `-0.0` occur too.
    fn values(seed: u64, n: usize) -> Vec<f32> {
        let v = crate::matching::lower_bound::tests::values(seed, n);
        v.into_iter()
            .enumerate()
            .map(|(i, x)| match i % 11 {
                3 => 0.0,
                7 => -0.0,
                _ => x,
            })
            .collect()
    }

    #[test]
    fn kept_rows_equal_each_windows_own_envelope_bit_for_bit() {
        let budget = AtomicUsize::new(usize::MAX);
        let mut kept = 0;
        for (seed, w) in [(1u64, 1usize), (2, 7), (3, 13), (4, 24)] {
            let frames = 300;
            let x = Series::new(w, values(seed, frames * w));
            for (n, l, r) in [
                (40, 40, 4),
                (40, 36, 4),
                (40, 47, 6),
                (60, 60, 0),
                (9, 9, 4),
            ] {
                let q = Series::new(w, values(seed * 7 + n as u64, n * w));
                let Some(bands) = RowBands::new(n, l, r) else {
                    continue;
                };
                let mut env = SlidingEnvelope::new(bands.half, w, frames, None).unwrap();
                // Starts out of order, so blocks are made by one window and read by others.
                for s in (0..=frames - l).rev().step_by(3).chain(0..frames - l) {
                    let mut want = vec![0.0; n];
                    let total =
                        SeriesEnvelope::window_rows(x.window(s, l), q.view(), &bands, &mut want);
                    let mut got = vec![f64::NAN; n];
                    let rows_of = |a, len| x.window(a, len);
                    let Some(sum) =
                        env.window_rows(rows_of, q.view(), s, l, &bands, &mut got, &budget)
                    else {
                        assert!(l < 2 * bands.half + 2, "n {n} l {l} r {r}");
                        continue;
                    };
                    assert_eq!(sum.to_bits(), total.to_bits(), "w {w} n {n} l {l} s {s}");
                    assert_eq!(got, want, "w {w} n {n} l {l} s {s}");
                    kept += 1;
                }
            }
        }
        assert!(kept > 1000, "{kept}");
    }

    #[test]
    fn an_exhausted_budget_or_other_bands_hand_back_none() {
        let (w, frames, n) = (5, 200, 30);
        let x = Series::new(w, values(9, frames * w));
        let q = Series::new(w, values(10, n * w));
        let bands = RowBands::new(n, n, 3).unwrap();
        let mut rows = vec![0.0; n];
        let rows_of = |a, len| x.window(a, len);
        let none = AtomicUsize::new(SlidingEnvelope::block_bytes(w) - 1);
        let mut env = SlidingEnvelope::new(bands.half, w, frames, None).unwrap();
        assert!(
            env.window_rows(rows_of, q.view(), 10, n, &bands, &mut rows, &none)
                .is_none()
        );
        let plenty = AtomicUsize::new(usize::MAX);
        let mut other = SlidingEnvelope::new(bands.half + 1, w, frames, None).unwrap();
        assert!(
            other
                .window_rows(rows_of, q.view(), 10, n, &bands, &mut rows, &plenty)
                .is_none()
        );
        // Past the target's end.
        assert!(
            env.window_rows(
                rows_of,
                q.view(),
                frames - n + 1,
                n,
                &bands,
                &mut rows,
                &plenty
            )
            .is_none()
        );
        // A block with its margins must be one slice of the rows.
        let v = 127;
        let fits = (v - BLOCK) / 2;
        assert!(SlidingEnvelope::new(fits, w, frames, Some(v)).is_some());
        assert!(SlidingEnvelope::new(fits + 1, w, frames, Some(v)).is_none());
        assert!(SlidingEnvelope::new(fits + 1, w, frames, None).is_some());
    }
}
