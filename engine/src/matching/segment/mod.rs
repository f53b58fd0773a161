//! Segmentation of feature curves into minimum bounding rectangles (MBRs) of `m` frames.
//!
//! Segment `g` of a series covers frames `[g m, min((g + 1) m, frames))`; its MBR holds, per
//! column, the least and greatest value over those frames. These are the paper's MBRs: the
//! time extent is implied by `g`, the value extent is stored. They are kept segment-major
//! (`[segment][column]`), because a window's bound needs every column of a few consecutive
//! segments at once (see `docs/design.md`, section 9.8).
//!
//! ```
//! use mocapdb::matching::distance::Series;
//! use mocapdb::matching::segment::Segments;
//!
//! // One column, 5 frames, segments of 2 frames: [0, 2), [2, 4), [4, 5).
//! let s = Series::new(1, vec![1.0, 3.0, -2.0, 0.5, 7.0]);
//! let mbrs = Segments::of_series(&s, 2);
//! assert_eq!(mbrs.count(), 3);
//! assert_eq!(mbrs.bounds(1, 0), (-2.0, 0.5));
//! assert_eq!(mbrs.bounds(2, 0), (7.0, 7.0));
//! ```

pub mod greedy;

use crate::matching::distance::Series;

/// The default segment length in frames (chosen by measurement; see `docs/design.md` 9.8).
pub const DEFAULT_SEGMENT_FRAMES: usize = 16;

/// Per-segment, per-column value bounds of one series.
#[derive(Debug, Clone, PartialEq)]
pub struct Segments {
    m: usize,
    width: usize,
    frames: usize,
    lo: Vec<f32>,
    hi: Vec<f32>,
    /// [`Segments::pair_hulls`], built on first use and kept: every query needs them.
    hulls: std::sync::OnceLock<Box<Segments>>,
    /// [`Segments::wide_hulls`], likewise.
    wide: std::sync::OnceLock<Box<Segments>>,
}

/// Segments per superblock, the index plan's coarse level: its bounds cover the windows
/// starting in `SUPER_SEGMENTS` consecutive segments at once.
pub const SUPER_SEGMENTS: usize = 8;

impl Segments {
    fn from_bounds(m: usize, width: usize, frames: usize, lo: Vec<f32>, hi: Vec<f32>) -> Segments {
        Segments {
            m,
            width,
            frames,
            lo,
            hi,
            hulls: Default::default(),
            wide: Default::default(),
        }
    }

    /// MBRs of a frame-major series.
    pub fn of_series(series: &Series, m: usize) -> Segments {
        let w = series.width;
        Segments::build(m.max(1), w, series.frames(), |t, c| series.data[t * w + c])
    }

    /// MBRs of channel-major columns of equal length (the stored layout).
    pub fn of_columns(columns: &[&[f32]], m: usize) -> Segments {
        let m = m.max(1);
        let frames = columns.first().map_or(0, |c| c.len());
        let (width, count) = (columns.len(), frames.div_ceil(m));
        let mut lo = vec![f32::INFINITY; count * width];
        let mut hi = vec![f32::NEG_INFINITY; count * width];
        // Column by column: each segment's values are contiguous here.
        for (c, col) in columns.iter().enumerate() {
            for (g, chunk) in col.chunks(m).enumerate().take(count) {
                // Folding in registers, not through `lo[k]`, lets the loop vectorise.
                let (l, h) = chunk
                    .iter()
                    .fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), &v| {
                        (l.min(v), h.max(v))
                    });
                lo[g * width + c] = l;
                hi[g * width + c] = h;
            }
        }
        Segments::from_bounds(m, width, frames, lo, hi)
    }

    fn build(
        m: usize,
        width: usize,
        frames: usize,
        value: impl Fn(usize, usize) -> f32,
    ) -> Segments {
        let count = frames.div_ceil(m);
        let mut lo = vec![f32::INFINITY; count * width];
        let mut hi = vec![f32::NEG_INFINITY; count * width];
        for t in 0..frames {
            let g = t / m;
            for c in 0..width {
                let v = value(t, c);
                let k = g * width + c;
                lo[k] = lo[k].min(v);
                hi[k] = hi[k].max(v);
            }
        }
        Segments::from_bounds(m, width, frames, lo, hi)
    }

    /// Rebuilds segments from their stored parts, checking that the sizes agree.
    pub fn from_parts(
        m: usize,
        width: usize,
        frames: usize,
        lo: Vec<f32>,
        hi: Vec<f32>,
    ) -> Option<Segments> {
        let count = frames.div_ceil(m.max(1));
        let ok = m > 0
            && lo.len() == count * width
            && hi.len() == lo.len()
            && lo.iter().zip(&hi).all(|(a, b)| a <= b);
        ok.then(|| Segments::from_bounds(m, width, frames, lo, hi))
    }

    /// The columns `cols` (in that order), each multiplied by `scales[k] >= 0`: the MBRs of
    /// the series [`crate::matching::prepare::series`] builds from the same columns. Exact:
    /// rounding a product is monotone, so the scaled bound is the bound of the scaled values.
    /// `None` if a column is out of range or `scales` is not as long as `cols`.
    pub fn select(&self, cols: &[usize], scales: &[f32]) -> Option<Segments> {
        Segments::select_bounds(self.m, self.frames, &self.lo, &self.hi, cols, scales)
    }

    /// [`Segments::select`] straight from stored bounds (`lo.len() / segments` columns,
    /// segment-major), without building the whole set first: a search reads them in place
    /// from the map. `None` if the sizes disagree, a column is out of range, or a selected
    /// pair is not `lo <= hi` (a damaged record).
    pub fn select_bounds(
        m: usize,
        frames: usize,
        lo: &[f32],
        hi: &[f32],
        cols: &[usize],
        scales: &[f32],
    ) -> Option<Segments> {
        let count = frames.div_ceil(m.max(1));
        let width = lo.len().checked_div(count).unwrap_or(0);
        let fits = m > 0
            && hi.len() == lo.len()
            && count * width == lo.len()
            && cols.len() == scales.len()
            && cols.iter().all(|&c| c < width);
        if !fits {
            return None;
        }
        let w = cols.len();
        let mut out_lo = vec![0.0; count * w];
        let mut out_hi = vec![0.0; count * w];
        let mut ordered = true;
        for g in 0..count {
            let (src_lo, src_hi) = (&lo[g * width..][..width], &hi[g * width..][..width]);
            let (dst_lo, dst_hi) = (&mut out_lo[g * w..][..w], &mut out_hi[g * w..][..w]);
            for (k, (&c, &s)) in cols.iter().zip(scales).enumerate() {
                ordered &= src_lo[c] <= src_hi[c];
                dst_lo[k] = src_lo[c] * s;
                dst_hi[k] = src_hi[c] * s;
            }
        }
        ordered.then(|| Segments::from_bounds(m, w, frames, out_lo, out_hi))
    }

    /// Segment length in frames.
    pub fn segment_frames(&self) -> usize {
        self.m
    }

    /// Columns per segment.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Frames of the series segmented.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Number of segments.
    pub fn count(&self) -> usize {
        self.frames.div_ceil(self.m)
    }

    /// The `(lo, hi)` bounds of column `c` in segment `g`.
    pub fn bounds(&self, g: usize, c: usize) -> (f32, f32) {
        let k = g * self.width + c;
        (self.lo[k], self.hi[k])
    }

    /// Lower bounds of segment `g`, one per column.
    pub fn lo(&self, g: usize) -> &[f32] {
        &self.lo[g * self.width..(g + 1) * self.width]
    }

    /// Upper bounds of segment `g`, one per column.
    pub fn hi(&self, g: usize) -> &[f32] {
        &self.hi[g * self.width..(g + 1) * self.width]
    }

    /// All lower bounds, segment-major (for storage).
    pub fn all_lo(&self) -> &[f32] {
        &self.lo
    }

    /// All upper bounds, segment-major (for storage).
    pub fn all_hi(&self) -> &[f32] {
        &self.hi
    }

    /// Per segment `g`, the hull of segments `g` and `g + 1` (the last one alone): every frame
    /// a window starting inside segment `g - b` reaches with its `b`-th block of `m` frames.
    pub fn pair_hulls(&self) -> &Segments {
        self.hulls.get_or_init(|| Box::new(self.pairs()))
    }

    /// [`Segments::pair_hulls`], computed: one pass, no scratch.
    fn pairs(&self) -> Segments {
        let mut lo = vec![0.0; self.lo.len()];
        let mut hi = vec![0.0; self.hi.len()];
        pair_hulls_into(self.width, (&self.lo, &self.hi), (&mut lo, &mut hi));
        Segments::from_bounds(self.m, self.width, self.frames, lo, hi)
    }

    /// Per segment `p`, the hull of segments `[p, p + SUPER_SEGMENTS]` (clamped to the last):
    /// every frame the `b`-th block of a window starting in superblock `h` can reach, with
    /// `p = h * SUPER_SEGMENTS + b`.
    pub fn wide_hulls(&self) -> &Segments {
        self.wide
            .get_or_init(|| Box::new(self.sliding(SUPER_SEGMENTS + 1)))
    }

    /// Per segment `p`, the hull of segments `[p, p + window)` (clamped to the last), every
    /// column at once: van Herk and Gil-Werman's running extrema, within blocks of `window`
    /// segments forwards and backwards, so each hull costs three comparisons per value
    /// whatever the window, and whole rows of columns are compared at a time.
    fn sliding(&self, window: usize) -> Segments {
        let (w, count) = (self.width, self.count());
        let window = window.max(1);
        fn run(
            src: &[f32],
            (w, count, window): (usize, usize, usize),
            pick: impl Fn(f32, f32) -> f32,
        ) -> Vec<f32> {
            // Backward within each block: the extremum from `g` to the block's end.
            let mut back = src.to_vec();
            // Forward within each block: the extremum from the block's start to `g`.
            let mut fwd = src.to_vec();
            for start in (0..count).step_by(window) {
                let end = (start + window).min(count);
                for g in start + 1..end {
                    let (prev, cur) = fwd.split_at_mut(g * w);
                    for (c, v) in cur[..w].iter_mut().enumerate() {
                        *v = pick(*v, prev[(g - 1) * w + c]);
                    }
                }
                for g in (start..end.saturating_sub(1)).rev() {
                    let (cur, next) = back.split_at_mut((g + 1) * w);
                    for (c, v) in cur[g * w..].iter_mut().enumerate() {
                        *v = pick(*v, next[c]);
                    }
                }
            }
            // The window [p, p + window) spans the end of p's block and the start of the
            // next: back[p] and fwd[p + window - 1], clamped to the last segment.
            for p in 0..count {
                let q = (p + window - 1).min(count - 1);
                if q / window != p / window {
                    for c in 0..w {
                        back[p * w + c] = pick(back[p * w + c], fwd[q * w + c]);
                    }
                }
            }
            back
        }
        if count == 0 {
            return self.bare();
        }
        let lo = run(&self.lo, (w, count, window), f32::min);
        let hi = run(&self.hi, (w, count, window), f32::max);
        Segments::from_bounds(self.m, w, self.frames, lo, hi)
    }

    /// A copy without the cached hulls.
    fn bare(&self) -> Segments {
        Segments::from_bounds(
            self.m,
            self.width,
            self.frames,
            self.lo.clone(),
            self.hi.clone(),
        )
    }
}

/// Per box `g` of `lo` / `hi` (`w` columns each, box-major), the hull of boxes `g` and
/// `g + 1`, the last box alone, into `out` (as long as the input): what
/// [`Segments::pair_hulls`] holds, and what the index plan computes the same way over the
/// stored boxes it reads in place.
pub(crate) fn pair_hulls_into(
    w: usize,
    (lo, hi): (&[f32], &[f32]),
    (out_lo, out_hi): (&mut [f32], &mut [f32]),
) {
    out_lo.copy_from_slice(lo);
    out_hi.copy_from_slice(hi);
    let count = lo.len().checked_div(w).unwrap_or(0);
    for g in 0..count.saturating_sub(1) {
        let (a, b) = (g * w, (g + 1) * w);
        for c in 0..w {
            out_lo[a + c] = out_lo[a + c].min(lo[b + c]);
            out_hi[a + c] = out_hi[a + c].max(hi[b + c]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_bound_every_frame_and_select_scales_exactly() {
        let data: Vec<f32> = (0..37 * 3)
            .map(|k| ((k * 7919) % 101) as f32 - 50.0)
            .collect();
        let s = Series::new(3, data);
        let seg = Segments::of_series(&s, 8);
        assert_eq!(seg.count(), 5);
        for t in 0..37 {
            for c in 0..3 {
                let (lo, hi) = seg.bounds(t / 8, c);
                let v = s.data[t * 3 + c];
                assert!(lo <= v && v <= hi);
            }
        }
        let sel = seg.select(&[2, 0], &[0.5, 3.0]).unwrap();
        assert!(seg.select(&[3], &[1.0]).is_none(), "column out of range");
        let scaled = Series::new(
            2,
            (0..37)
                .flat_map(|t| [s.data[t * 3 + 2] * 0.5, s.data[t * 3] * 3.0])
                .collect(),
        );
        assert_eq!(sel, Segments::of_series(&scaled, 8));
        let hulls = seg.pair_hulls();
        assert_eq!(hulls.bounds(4, 1), seg.bounds(4, 1));
        let (a, b) = (seg.bounds(1, 1), seg.bounds(2, 1));
        assert_eq!(hulls.bounds(1, 1), (a.0.min(b.0), a.1.max(b.1)));
    }

    #[test]
    fn wide_hulls_cover_the_next_superblock_span() {
        let data: Vec<f32> = (0..203 * 2).map(|k| ((k * 7919) % 211) as f32).collect();
        let seg = Segments::of_series(&Series::new(2, data), 3);
        let wide = seg.wide_hulls();
        for p in 0..seg.count() {
            for c in 0..2 {
                let last = (p + SUPER_SEGMENTS).min(seg.count() - 1);
                let lo = (p..=last)
                    .map(|q| seg.bounds(q, c).0)
                    .fold(f32::INFINITY, f32::min);
                let hi = (p..=last)
                    .map(|q| seg.bounds(q, c).1)
                    .fold(f32::NEG_INFINITY, f32::max);
                assert_eq!(wide.bounds(p, c), (lo, hi), "p {p} c {c}");
            }
        }
    }

    #[test]
    fn columns_and_rows_give_the_same_segments() {
        let data: Vec<f32> = (0..53 * 4).map(|k| ((k * 31) % 97) as f32).collect();
        let s = Series::new(4, data);
        let cols: Vec<Vec<f32>> = (0..4)
            .map(|c| (0..53).map(|t| s.data[t * 4 + c]).collect())
            .collect();
        let refs: Vec<&[f32]> = cols.iter().map(Vec::as_slice).collect();
        assert_eq!(Segments::of_columns(&refs, 6), Segments::of_series(&s, 6));
    }

    #[test]
    fn from_parts_rejects_inconsistent_sizes() {
        let seg = Segments::of_series(&Series::new(2, vec![0.0; 20]), 4);
        let ok = Segments::from_parts(4, 2, 10, seg.all_lo().to_vec(), seg.all_hi().to_vec());
        assert_eq!(ok.as_ref(), Some(&seg));
        assert!(
            Segments::from_parts(4, 2, 13, seg.all_lo().to_vec(), seg.all_hi().to_vec()).is_none()
        );
        assert!(Segments::from_parts(0, 2, 10, vec![], vec![]).is_none());
    }
}
