//! Lower bounds of the DTW, Euclidean and LCSS distances (squared for DTW and Euclid), each
//! proven against the band rule of [`crate::matching::distance`].
//!
//! - **LB_Kim** (first and last cells): every path visits `(0, 0)` and `(n-1, L-1)`, so
//!   `cost(0,0) + cost(n-1,L-1) <= DTW^2` (and `<= Euclid^2`).
//! - **LB_Keogh, query envelope** (any `L`): every path visits every column `j` in some row of
//!   `col_range(j)`. So `sum_j sum_c dist(x'[j,c], [min, max] of q' over those rows)^2 <= DTW^2`.
//!   The envelope depends only on the query, `L` and `r`, so it is built once per length.
//! - **LB_Keogh, candidate envelope** (any `L`): every path visits every row `i` somewhere in
//!   its band, which [`RowBands`] places within `centre_i +- H` of the window. A sliding min/max
//!   of half-width `H` over the whole motion contains it (clipping only widens it), so
//!   `sum_i sum_c dist(q'[i,c], env(s + centre_i))^2 <= DTW^2`. Its per-row terms give the
//!   suffix bound UCR uses to abandon DTW early.
//! - **LCSS**: a column can match only if its frame lies strictly within the query envelope
//!   widened by `epsilon` on every column; the count of such columns bounds the LCSS from
//!   above, so `1 - min(count, n, L) / max(n, L) <= D_LCSS`.

use crate::matching::distance::lcss::Accept;
use crate::matching::distance::{Cells, Direct, Series, View, col_range, max_f32, min_f32};

/// `cost(q[0], x[0]) + cost(q[n-1], x[L-1])`.
pub fn lb_kim(q: View<'_>, x: View<'_>) -> f64 {
    let (n, l) = (q.frames(), x.frames());
    lb_kim_in(&mut Direct { q, x }, n, 0, l)
}

/// [`lb_kim`] of the window of `l` frames from frame `s` of the series `cells` pass over,
/// for a query of `n` rows: the same two costs, read where a cost matrix keeps them.
pub fn lb_kim_in(cells: &mut impl Cells, n: usize, s: usize, l: usize) -> f64 {
    cells.cost(0, s) + cells.cost(n - 1, s + l - 1)
}

/// Distance from the interval `[a, b]` to `[lo, hi]` (0 if they meet), in `f64` like every
/// bound. A point is the interval `[v, v]`.
#[inline]
pub(crate) fn gap(a: f32, b: f32, lo: f32, hi: f32) -> f64 {
    if b < lo {
        f64::from(lo) - f64::from(b)
    } else if a > hi {
        f64::from(a) - f64::from(hi)
    } else {
        0.0
    }
}

/// `sum_c outside(v_c, [lo_c, hi_c])^2`, the cost of one frame against an envelope, in `f32`
/// lanes like [`cost`](crate::matching::distance::cost) so it vectorises (the cascade's bounds are deflated for this rounding).
#[inline]
pub fn envelope_cost(v: &[f32], lo: &[f32], hi: &[f32]) -> f64 {
    let mut lanes = [0.0f32; 8];
    let (cv, cl, ch) = (v.chunks_exact(8), lo.chunks_exact(8), hi.chunks_exact(8));
    let (rv, rl, rh) = (cv.remainder(), cl.remainder(), ch.remainder());
    for ((x, a), b) in cv.zip(cl).zip(ch) {
        for k in 0..8 {
            let d = max_f32(max_f32(a[k] - x[k], x[k] - b[k]), 0.0);
            lanes[k] += d * d;
        }
    }
    let mut tail = 0.0f32;
    for ((&x, &a), &b) in rv.iter().zip(rl).zip(rh) {
        let d = max_f32(max_f32(a - x, x - b), 0.0);
        tail += d * d;
    }
    f64::from(lanes.iter().sum::<f32>() + tail)
}

/// The query's envelope seen from each column of a window of length `l`.
#[derive(Debug, Clone)]
pub struct QueryEnvelope {
    /// Window length it was built for.
    pub len: usize,
    width: usize,
    lo: Vec<f32>,
    hi: Vec<f32>,
    /// True if some column has no allowed row (then no window of this length has a path).
    pub empty: bool,
}

impl QueryEnvelope {
    /// Builds the envelope of `q` for windows of length `l` and band radius `r`.
    pub fn new(q: View<'_>, l: usize, r: usize) -> QueryEnvelope {
        let (n, w) = (q.frames(), q.width);
        let mut lo = vec![f32::INFINITY; l * w];
        let mut hi = vec![f32::NEG_INFINITY; l * w];
        let mut empty = false;
        for j in 0..l {
            let Some((a, b)) = col_range(j, n, l, r) else {
                empty = true;
                continue;
            };
            for i in a..=b {
                for (c, &v) in q.row(i).iter().enumerate() {
                    lo[j * w + c] = lo[j * w + c].min(v);
                    hi[j * w + c] = hi[j * w + c].max(v);
                }
            }
        }
        QueryEnvelope {
            len: l,
            width: w,
            lo,
            hi,
            empty,
        }
    }

    /// `sum_j sum_c dist(x[j,c], env_j,c)^2`; stops early (returning a partial, still valid
    /// bound) once it exceeds `stop`.
    pub fn lb(&self, x: View<'_>, stop: f64) -> f64 {
        if self.empty {
            return f64::INFINITY;
        }
        let w = self.width;
        let mut sum = 0.0;
        for j in 0..self.len {
            let (lo, hi) = (&self.lo[j * w..(j + 1) * w], &self.hi[j * w..(j + 1) * w]);
            sum += envelope_cost(x.row(j), lo, hi);
            if sum > stop {
                break;
            }
        }
        sum
    }

    /// The envelope of window frame `j`: per column, the least and greatest query value over
    /// the rows allowed with `j` (infinite bounds if no row is).
    pub fn frame(&self, j: usize) -> (&[f32], &[f32]) {
        let w = self.width;
        (&self.lo[j * w..(j + 1) * w], &self.hi[j * w..(j + 1) * w])
    }

    /// Columns whose frame lies strictly inside the envelope widened by `epsilon` everywhere
    /// (an upper bound of the LCSS length).
    pub fn lcss_upper(&self, x: View<'_>, epsilon: f64) -> usize {
        self.lcss_accept(epsilon).count_admitted(x)
    }

    /// The envelope widened by `epsilon`, as the matching intervals [`Accept::count_admitted`]
    /// counts against: built once per query, [`QueryEnvelope::lcss_upper`] for every window.
    /// A column with no allowed row has an empty envelope (lo = inf, hi = -inf) and never
    /// counts; unlike DTW, the other columns can still match.
    pub fn lcss_accept(&self, epsilon: f64) -> Accept {
        Accept::of_bounds(self.width, &self.lo, &self.hi, epsilon)
    }
}

/// Sliding min/max of half-width `r` over a whole series: `lo[t] = min x[t-r ..= t+r]`.
#[derive(Debug, Clone)]
pub struct SeriesEnvelope {
    width: usize,
    lo: Vec<f32>,
    hi: Vec<f32>,
}

impl SeriesEnvelope {
    /// Builds the envelope in O(frames * width) with monotone deques.
    pub fn new(x: &Series, r: usize) -> SeriesEnvelope {
        let (t, w) = (x.frames(), x.width);
        let mut lo = vec![0.0f32; t * w];
        let mut hi = vec![0.0f32; t * w];
        let mut dmin: std::collections::VecDeque<usize> = std::collections::VecDeque::new();
        let mut dmax: std::collections::VecDeque<usize> = std::collections::VecDeque::new();
        for c in 0..w {
            dmin.clear();
            dmax.clear();
            let v = |k: usize| x.data[k * w + c];
            let mut next = 0;
            for center in 0..t {
                let right = (center + r).min(t - 1);
                while next <= right {
                    while dmin.back().is_some_and(|&b| v(b) >= v(next)) {
                        dmin.pop_back();
                    }
                    dmin.push_back(next);
                    while dmax.back().is_some_and(|&b| v(b) <= v(next)) {
                        dmax.pop_back();
                    }
                    dmax.push_back(next);
                    next += 1;
                }
                let left = center.saturating_sub(r);
                while dmin.front().is_some_and(|&f| f < left) {
                    dmin.pop_front();
                }
                while dmax.front().is_some_and(|&f| f < left) {
                    dmax.pop_front();
                }
                lo[center * w + c] = dmin.front().map_or(f32::INFINITY, |&k| v(k));
                hi[center * w + c] = dmax.front().map_or(f32::NEG_INFINITY, |&k| v(k));
            }
        }
        SeriesEnvelope { width: w, lo, hi }
    }
}

/// Where each query row's band lies in a window of length `l`: row `i` may use window columns
/// `[a_i, b_i]`, which lie within `centre_i +- half` for `centre_i = (a_i + b_i) / 2` and
/// `half = max_i ceil((b_i - a_i) / 2)`. A sliding envelope of half-width `half` around
/// `start + centre_i` therefore contains the row's band, for any `l` (not only `l = n`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RowBands {
    /// Per row, the band's centre in window coordinates.
    pub centres: Vec<usize>,
    /// The envelope half-width that covers every row's band.
    pub half: usize,
}

impl RowBands {
    /// The row bands of a query of `n` frames against windows of `l`, radius `r`; `None` if
    /// some row has no allowed cell (then no window of this length has a path).
    pub fn new(n: usize, l: usize, r: usize) -> Option<RowBands> {
        let mut centres = Vec::with_capacity(n);
        let mut half = 0;
        for i in 0..n {
            let (a, b) = crate::matching::distance::row_range(i, n, l, r)?;
            centres.push((a + b) / 2);
            half = half.max((b - a).div_ceil(2));
        }
        Some(RowBands { centres, half })
    }
}

impl SeriesEnvelope {
    /// The envelope of one window's frames at half-width `r` (van Herk / Gil-Werman: block
    /// prefix and suffix extremes, about three comparisons per value, every column at once).
    /// At frame `t` it holds the extremes over exactly `[t - r, t + r]` clipped to the window:
    /// a row's allowed cells lie within its band centre +- `r` and inside the window, so this
    /// is at least as tight as the whole series' envelope for [`SeriesEnvelope::lb_rows_banded`].
    pub fn of_window(x: View<'_>, r: usize) -> SeriesEnvelope {
        let (t, w) = (x.frames(), x.width);
        let k = 2 * r + 1;
        // g: extremes from the block start to t; h: from t to the block end.
        let mut glo = x.data.to_vec();
        let mut ghi = x.data.to_vec();
        let mut hlo = x.data.to_vec();
        let mut hhi = x.data.to_vec();
        for f in 1..t {
            if f % k != 0 {
                let (prev, cur) = glo.split_at_mut(f * w);
                let (prev_h, cur_h) = ghi.split_at_mut(f * w);
                let p = &prev[(f - 1) * w..];
                let ph = &prev_h[(f - 1) * w..];
                for c in 0..w {
                    cur[c] = min_f32(cur[c], p[c]);
                    cur_h[c] = max_f32(cur_h[c], ph[c]);
                }
            }
        }
        for f in (0..t.saturating_sub(1)).rev() {
            if (f + 1) % k != 0 {
                let (cur, next) = hlo.split_at_mut((f + 1) * w);
                let (cur_h, next_h) = hhi.split_at_mut((f + 1) * w);
                let (cur, cur_h) = (&mut cur[f * w..], &mut cur_h[f * w..]);
                for c in 0..w {
                    cur[c] = min_f32(cur[c], next[c]);
                    cur_h[c] = max_f32(cur_h[c], next_h[c]);
                }
            }
        }
        let mut lo = vec![0.0f32; t * w];
        let mut hi = vec![0.0f32; t * w];
        for f in 0..t {
            let (a, b) = (f.saturating_sub(r), (f + r).min(t - 1));
            let (lo, hi) = (&mut lo[f * w..][..w], &mut hi[f * w..][..w]);
            if a / k != b / k {
                // Adjacent blocks: [a, block end] and [block start, b] make exactly [a, b].
                for c in 0..w {
                    lo[c] = min_f32(hlo[a * w + c], glo[b * w + c]);
                    hi[c] = max_f32(hhi[a * w + c], ghi[b * w + c]);
                }
            } else if a % k == 0 {
                // One block from its start (the window is clipped at the left or is a block).
                lo.copy_from_slice(&glo[b * w..][..w]);
                hi.copy_from_slice(&ghi[b * w..][..w]);
            } else {
                // One block, not from its start: then b is the last frame (clipped right).
                lo.copy_from_slice(&hlo[a * w..][..w]);
                hi.copy_from_slice(&hhi[a * w..][..w]);
            }
        }
        SeriesEnvelope { width: w, lo, hi }
    }

    /// [`SeriesEnvelope::of_window`]`(x, bands.half)` followed by
    /// [`SeriesEnvelope::lb_rows_banded`]`(q, 0, bands, rows)`, with the same values bit for
    /// bit, without building the envelope. The index plan computes this for every window
    /// that passes LB_Keogh: a per-thread scratch holds the block suffix extremes, the prefix
    /// extremes run along in one row, and each envelope row is formed only where a query row
    /// needs it. That touches two arrays of the window's size instead of six, plus four
    /// copies, which kept the envelope out of cache. Returns the sum of `rows`.
    pub fn window_rows(x: View<'_>, q: View<'_>, bands: &RowBands, rows: &mut [f64]) -> f64 {
        if !bands.centres.is_sorted() {
            return SeriesEnvelope::of_window(x, bands.half).lb_rows_banded(q, 0, bands, rows);
        }
        let mut sum = 0.0;
        let centres = bands
            .centres
            .iter()
            .copied()
            .take(q.frames().min(rows.len()));
        SeriesEnvelope::extremes_at(x, bands.half, centres, |i, lo, hi| {
            let s = envelope_cost(q.row(i), lo, hi);
            rows[i] = s;
            sum += s;
        });
        sum
    }

    /// For each frame `f` of `centres` (sorted), the `k`-th of them, calls `each(k, lo,
    /// hi)` with the extremes of `x`'s frames `[f - r, f + r]` clipped to `x`: the values
    /// [`SeriesEnvelope::of_window`]`(x, r)` holds at `f`, without building it. A per-thread
    /// scratch holds the block suffix extremes, the prefix extremes run along in one row,
    /// and each row is formed only where it is asked for.
    pub fn extremes_at(
        x: View<'_>,
        r: usize,
        centres: impl Iterator<Item = usize>,
        mut each: impl FnMut(usize, &[f32], &[f32]),
    ) {
        thread_local! {
            static SCRATCH: std::cell::RefCell<Vec<f32>> = const { std::cell::RefCell::new(Vec::new()) };
        }
        SCRATCH.with(|cell| {
            let mut scratch = cell.borrow_mut();
            let (t, w) = (x.frames(), x.width);
            if scratch.len() < 2 * t * w + 4 * w {
                scratch.resize(2 * t * w + 4 * w, 0.0);
            }
            let (hlo, rest) = scratch.split_at_mut(t * w);
            let (hhi, rest) = rest.split_at_mut(t * w);
            let (glo, rest) = rest.split_at_mut(w);
            let (ghi, rest) = rest.split_at_mut(w);
            let (lo, rest) = rest.split_at_mut(w);
            let hi = &mut rest[..w];
            let k = 2 * r + 1;
            block_suffix(x, k, hlo, hhi);
            let mut g_at = usize::MAX;
            for (i, f) in centres.enumerate() {
                let (a, b) = (f.saturating_sub(r), (f + r).min(t - 1));
                // The prefix extremes of frame b's block, advanced one frame at a time.
                while g_at != b {
                    g_at = g_at.wrapping_add(1);
                    let row = x.row(g_at);
                    if g_at % k == 0 {
                        glo.copy_from_slice(row);
                        ghi.copy_from_slice(row);
                    } else {
                        for c in 0..w {
                            glo[c] = min_f32(row[c], glo[c]);
                            ghi[c] = max_f32(row[c], ghi[c]);
                        }
                    }
                }
                let (ha, hb) = (&hlo[a * w..][..w], &hhi[a * w..][..w]);
                let (lo, hi): (&[f32], &[f32]) = if a / k != b / k {
                    for c in 0..w {
                        lo[c] = min_f32(ha[c], glo[c]);
                        hi[c] = max_f32(hb[c], ghi[c]);
                    }
                    (lo, hi)
                } else if a % k == 0 {
                    (glo, ghi)
                } else {
                    (ha, hb)
                };
                each(i, lo, hi);
            }
        })
    }

    /// Per-row terms for a window of any length at `start`, with `self` built at half-width
    /// `bands.half`: `sum_c dist(q[i,c], env(start + centre_i))^2`. Returns their sum.
    pub fn lb_rows_banded(
        &self,
        q: View<'_>,
        start: usize,
        bands: &RowBands,
        rows: &mut [f64],
    ) -> f64 {
        let w = self.width;
        let mut sum = 0.0;
        for (i, out) in rows.iter_mut().enumerate().take(q.frames()) {
            let t = start + bands.centres[i];
            let (lo, hi) = (&self.lo[t * w..(t + 1) * w], &self.hi[t * w..(t + 1) * w]);
            let s = envelope_cost(q.row(i), lo, hi);
            *out = s;
            sum += s;
        }
        sum
    }
}

/// The extremes of each frame of `x` to the end of its block of `k` frames (the last block may
/// be shorter), as [`SeriesEnvelope::of_window`] computes them.
fn block_suffix(x: View<'_>, k: usize, hlo: &mut [f32], hhi: &mut [f32]) {
    let (t, w) = (x.frames(), x.width);
    for f in (0..t).rev() {
        let row = x.row(f);
        let (cur, next) = hlo.split_at_mut((f + 1) * w);
        let (cur_h, next_h) = hhi.split_at_mut((f + 1) * w);
        let (cur, cur_h) = (&mut cur[f * w..], &mut cur_h[f * w..]);
        if f + 1 == t || (f + 1) % k == 0 {
            cur.copy_from_slice(row);
            cur_h.copy_from_slice(row);
        } else {
            for c in 0..w {
                cur[c] = min_f32(row[c], next[c]);
                cur_h[c] = max_f32(row[c], next_h[c]);
            }
        }
    }
}

/// Suffix sums: `suffix[i] = sum of rows[i..]`, with `suffix[n] = 0`.
pub fn suffix_sums(rows: &[f64]) -> Vec<f64> {
    let mut s = vec![0.0; rows.len() + 1];
    for i in (0..rows.len()).rev() {
        s[i] = s[i + 1] + rows[i];
    }
    s
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Deterministic values in [-1, 1) with ties, so equal extremes occur.
    pub(crate) fn values(seed: u64, n: usize) -> Vec<f32> {
        let mut x = seed | 1;
        (0..n)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                ((x >> 40) % 64) as f32 / 32.0 - 1.0
            })
            .collect()
    }

    #[test]
    fn window_rows_equal_the_built_envelope_bit_for_bit() {
        let mut cases = 0;
        for (seed, w) in [(1u64, 1usize), (2, 7), (3, 13), (4, 24)] {
            for n in [1usize, 2, 5, 16, 33] {
                for l in [n.saturating_sub(3).max(1), n, n + 4] {
                    for r in 0..6 {
                        let Some(bands) = RowBands::new(n, l, r) else {
                            continue;
                        };
                        let q = Series::new(w, values(seed * 31 + n as u64, n * w));
                        let x = Series::new(w, values(seed * 17 + l as u64, l * w));
                        let mut want = vec![0.0; n];
                        let total = SeriesEnvelope::of_window(x.view(), bands.half).lb_rows_banded(
                            q.view(),
                            0,
                            &bands,
                            &mut want,
                        );
                        let mut got = vec![f64::NAN; n];
                        let fused =
                            SeriesEnvelope::window_rows(x.view(), q.view(), &bands, &mut got);
                        assert_eq!(fused.to_bits(), total.to_bits(), "w {w} n {n} l {l} r {r}");
                        assert_eq!(got, want, "w {w} n {n} l {l} r {r}");
                        cases += 1;
                    }
                }
            }
        }
        assert!(cases > 200, "{cases}");
    }
}
