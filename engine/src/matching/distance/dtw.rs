//! Banded dynamic time warping (see [`super`] for the band rule), with early abandoning.

use super::costs::{Cells, Direct};
use super::{View, cost, min_f64, row_range};
use std::cell::RefCell;
use std::sync::Arc;

/// DTW distance with band radius `r`; `None` once every cell of a row, plus `suffix_lb[i + 1]`
/// (a lower bound of what the remaining rows must add, or all zeros), exceeds `abandon^2`.
/// Returns `Some(inf)` when the band admits no path.
pub fn dtw(
    q: View<'_>,
    x: View<'_>,
    r: usize,
    abandon: f64,
    suffix_lb: Option<&[f64]>,
) -> Option<f64> {
    let (n, l) = (q.frames(), x.frames());
    dtw_in(&mut Direct { q, x }, n, l, r, abandon, suffix_lb)
}

/// [`dtw`] of a query of `n` rows against a window of `l` frames, the costs from `cells`: a
/// [`super::costs::CostMatrix`] shared by the overlapping windows of one target gives the
/// same costs, each computed once (neighbouring starts share all but one diagonal of their
/// bands).
pub fn dtw_in(
    cells: &mut impl Cells,
    n: usize,
    l: usize,
    r: usize,
    abandon: f64,
    suffix_lb: Option<&[f64]>,
) -> Option<f64> {
    if n == 0 || l == 0 {
        return Some(f64::INFINITY);
    }
    let limit = abandon * abandon;
    let mut prev = vec![f64::INFINITY; l];
    let mut cur = vec![f64::INFINITY; l];
    let mut costs = vec![0.0; l];
    let mut prev_range: Option<(usize, usize)> = None;
    for i in 0..n {
        let Some((lo, hi)) = row_range(i, n, l, r) else {
            return Some(f64::INFINITY);
        };
        let row = &mut costs[..=hi - lo];
        cells.row(i, lo, row);
        let row_min = dtw_row(i, lo, 1, row, &prev, &mut cur[lo..=hi]);
        let rest = suffix_lb.and_then(|s| s.get(i + 1)).copied().unwrap_or(0.0);
        if row_min + rest > limit {
            return if row_min.is_infinite() {
                Some(f64::INFINITY)
            } else {
                None
            };
        }
        // Clear the previous row's cells so the swap leaves only this row's values live.
        if let Some((plo, phi)) = prev_range {
            for v in &mut prev[plo..=phi] {
                *v = f64::INFINITY;
            }
        }
        std::mem::swap(&mut prev, &mut cur);
        prev_range = Some((lo, hi));
    }
    Some(prev[l - 1].sqrt())
}

/// One row of [`dtw_in`]'s and [`dtw_starts_in`]'s programs: `cur[k]`, the cell at column
/// `lo + k`, is its cost plus the least of the cell above, the one to its left and the one
/// above that, with `prev` the row above (infinite outside its band); in the first row, a
/// path may start at any of the first `starts` columns. Returns the row's least cell. The
/// left neighbour is carried in a register, so the chain from cell to cell is one `min` and
/// one add (the other two neighbours do not depend on it); the minimum of the same three
/// values is the same in any order, so every cell is what the plain recurrence gives.
#[inline]
fn dtw_row(i: usize, lo: usize, starts: usize, row: &[f64], prev: &[f64], cur: &mut [f64]) -> f64 {
    let mut row_min = f64::INFINITY;
    let mut left = f64::INFINITY;
    if i == 0 {
        for (k, (&c, out)) in row.iter().zip(cur.iter_mut()).enumerate() {
            let best = if lo + k < starts { 0.0 } else { left };
            let v = c + best;
            *out = v;
            left = v;
            row_min = min_f64(row_min, v);
        }
        return row_min;
    }
    let mut diag = if lo > 0 { prev[lo - 1] } else { f64::INFINITY };
    for ((&c, out), &up) in row.iter().zip(cur.iter_mut()).zip(&prev[lo..]) {
        let v = c + min_f64(min_f64(up, diag), left);
        *out = v;
        left = v;
        diag = up;
        row_min = min_f64(row_min, v);
    }
    row_min
}

/// A lower bound of the DTW distance of `q` to each prefix `x[..L]` of `x`, `L` in `lens`
/// (band radius `r` for every length, as [`dtw`] has it), from one pass of [`dtw_starts`]
/// with one start. Lengths past `x` or without an admissible path get infinity. `None` once
/// every cell of a row exceeds `abandon^2`: no length can come under `abandon`.
pub fn dtw_lengths(
    q: View<'_>,
    x: View<'_>,
    r: usize,
    lens: std::ops::RangeInclusive<usize>,
    abandon: f64,
) -> Option<Vec<f64>> {
    let (n, frames) = (q.frames(), x.frames());
    dtw_lengths_in(&mut Direct { q, x }, n, frames, r, lens, abandon)
}

/// [`dtw_lengths`] for a query of `n` rows over `frames` frames, the costs from `cells`.
pub fn dtw_lengths_in(
    cells: &mut impl Cells,
    n: usize,
    frames: usize,
    r: usize,
    lens: std::ops::RangeInclusive<usize>,
    abandon: f64,
) -> Option<Vec<f64>> {
    let first = *lens.start();
    let mut out = vec![f64::INFINITY; lens.end().saturating_sub(first) + 1];
    let ends = dtw_starts_in(cells, n, frames, r, 1, lens.clone(), abandon)?;
    for l in lens.filter(|&l| l >= 1 && l <= ends.len()) {
        out[l - first] = ends[l - 1];
    }
    Some(out)
}

/// Per query row of `n`, the frames of a series of `frames` frames that some window
/// `x[s..s + L]`, `s < starts`, `L` in `lens`, may align with it under band radius `r`: the
/// union of those windows' bands, shifted by their starts and cut at the last frame, over
/// the lengths up to `frames` that have a cell in every row; `None` if no length has.
pub fn starts_band(
    n: usize,
    frames: usize,
    r: usize,
    starts: usize,
    lens: std::ops::RangeInclusive<usize>,
) -> Option<Vec<(usize, usize)>> {
    if n == 0 || *lens.start() == 0 || starts == 0 || frames == 0 {
        return None;
    }
    let bands = LengthBands::of(n, r, lens);
    let k = bands.live.partition_point(|&l| l <= frames);
    if k == 0 {
        return None;
    }
    let rows = bands.prefix.chunks_exact(bands.live.len());
    let band = rows.map(|row| {
        let (lo, hi) = row[k - 1];
        (lo, (hi + starts - 1).min(frames - 1))
    });
    Some(band.collect())
}

/// The bands of one query length and radius over a `STRETCH` range of lengths, made once:
/// a search passes over thousands of groups and starts with the same `n`, `r` and lengths,
/// and remaking them per pass (every row of every length) was a sixth of its time.
#[derive(Debug)]
struct LengthBands {
    /// The lengths with a cell in every row, ascending.
    live: Vec<usize>,
    /// Row-major `n * live.len()`: per row, over the first `k + 1` live lengths, the least
    /// first frame and the greatest last frame of their bands (a window that is cut at a
    /// take's end keeps the lengths that fit, a prefix).
    prefix: Vec<(usize, usize)>,
}

impl LengthBands {
    /// The bands of `(n, r, lens)`, kept per thread for the last such triple asked.
    fn of(n: usize, r: usize, lens: std::ops::RangeInclusive<usize>) -> Arc<LengthBands> {
        type Key = (usize, usize, usize, usize);
        thread_local! {
            static LAST: RefCell<Option<(Key, Arc<LengthBands>)>> = const { RefCell::new(None) };
        }
        let key = (n, r, *lens.start(), *lens.end());
        let hit = LAST.with_borrow(|last| {
            let (k, bands) = last.as_ref()?;
            (*k == key).then(|| bands.clone())
        });
        hit.unwrap_or_else(|| {
            let bands = Arc::new(LengthBands::make(n, r, lens));
            LAST.with_borrow_mut(|last| *last = Some((key, bands.clone())));
            bands
        })
    }

    fn make(n: usize, r: usize, lens: std::ops::RangeInclusive<usize>) -> LengthBands {
        let live: Vec<usize> = lens
            .filter(|&l| (0..n).all(|i| row_range(i, n, l, r).is_some()))
            .collect();
        let mut prefix = Vec::with_capacity(n * live.len());
        for i in 0..n {
            let mut acc = (usize::MAX, 0);
            for &l in &live {
                if let Some((lo, hi)) = row_range(i, n, l, r) {
                    acc = (acc.0.min(lo), acc.1.max(hi));
                }
                prefix.push(acc);
            }
        }
        LengthBands { live, prefix }
    }
}

/// A lower bound of the DTW distance of `q` to every window `x[s..s + L]`, `s < starts`,
/// `L` in `lens` (band radius `r`, as [`dtw`] has it), from one pass: the DP over the union of
/// those windows' bands (`starts_band`), where a path may begin at any start of row 0.
/// `out[e]` bounds every window ending at frame `e` (`s + L - 1 = e`): each window's paths
/// lie in the union, and the cells' costs and their sums are the same floating-point
/// operations as the window's own DTW, so by induction (a minimum over more predecessors is
/// no larger, and adding the same cost keeps the order) no cell exceeds the window's.
/// `STRETCH` searches many lengths at each of a group's starts; this bounds them all for
/// about the work of two DTWs. Frames no window ends at get infinity. `None` once every cell
/// of a row exceeds `abandon^2`: no window can come under `abandon`.
pub fn dtw_starts(
    q: View<'_>,
    x: View<'_>,
    r: usize,
    starts: usize,
    lens: std::ops::RangeInclusive<usize>,
    abandon: f64,
) -> Option<Vec<f64>> {
    let (n, frames) = (q.frames(), x.frames());
    dtw_starts_in(&mut Direct { q, x }, n, frames, r, starts, lens, abandon)
}

/// [`dtw_starts`] for a query of `n` rows over `frames` frames, the cells' costs taken from
/// `cells` (a [`super::costs::CostMatrix`] shared by overlapping passes gives the same costs).
pub fn dtw_starts_in(
    cells: &mut impl Cells,
    n: usize,
    frames: usize,
    r: usize,
    starts: usize,
    lens: std::ops::RangeInclusive<usize>,
    abandon: f64,
) -> Option<Vec<f64>> {
    let mut out = vec![f64::INFINITY; frames];
    let Some(band) = starts_band(n, frames, r, starts, lens) else {
        return Some(out);
    };
    let limit = abandon * abandon;
    let mut prev = vec![f64::INFINITY; frames];
    let mut cur = vec![f64::INFINITY; frames];
    let mut prev_range: Option<(usize, usize)> = None;
    let mut costs = vec![0.0; frames];
    for (i, &(lo, hi)) in band.iter().enumerate() {
        cells.row(i, lo, &mut costs[lo..=hi]);
        let row_min = dtw_row(i, lo, starts, &costs[lo..=hi], &prev, &mut cur[lo..=hi]);
        if row_min > limit {
            return if row_min.is_infinite() {
                Some(out)
            } else {
                None
            };
        }
        if let Some((plo, phi)) = prev_range {
            for v in &mut prev[plo..=phi] {
                *v = f64::INFINITY;
            }
        }
        std::mem::swap(&mut prev, &mut cur);
        prev_range = Some((lo, hi));
    }
    if let Some((lo, hi)) = prev_range {
        for e in lo..=hi {
            out[e] = prev[e].sqrt();
        }
    }
    Some(out)
}

/// The DTW distance and one optimal warping path (cells `(i, j)` from `(0, 0)` to
/// `(n-1, L-1)`), or `None` if the band admits no path. Ties prefer the diagonal step.
pub fn dtw_path(q: View<'_>, x: View<'_>, r: usize) -> Option<(f64, Vec<(usize, usize)>)> {
    let (n, l) = (q.frames(), x.frames());
    if n == 0 || l == 0 {
        return None;
    }
    let mut acc = vec![f64::INFINITY; n * l];
    for i in 0..n {
        let (lo, hi) = row_range(i, n, l, r)?;
        for j in lo..=hi {
            let c = cost(q.row(i), x.row(j));
            let best = if i == 0 && j == 0 {
                0.0
            } else {
                let up = if i > 0 {
                    acc[(i - 1) * l + j]
                } else {
                    f64::INFINITY
                };
                let left = if j > 0 {
                    acc[i * l + j - 1]
                } else {
                    f64::INFINITY
                };
                let diag = if i > 0 && j > 0 {
                    acc[(i - 1) * l + j - 1]
                } else {
                    f64::INFINITY
                };
                up.min(left).min(diag)
            };
            acc[i * l + j] = c + best;
        }
    }
    let total = acc[n * l - 1];
    if total.is_infinite() {
        return None;
    }
    let mut path = vec![(n - 1, l - 1)];
    let (mut i, mut j) = (n - 1, l - 1);
    while i > 0 || j > 0 {
        let get = |a: usize, b: usize| acc[a * l + b];
        let diag = if i > 0 && j > 0 {
            get(i - 1, j - 1)
        } else {
            f64::INFINITY
        };
        let up = if i > 0 { get(i - 1, j) } else { f64::INFINITY };
        let left = if j > 0 { get(i, j - 1) } else { f64::INFINITY };
        if diag <= up && diag <= left {
            i -= 1;
            j -= 1;
        } else if up <= left {
            i -= 1;
        } else {
            j -= 1;
        }
        path.push((i, j));
    }
    path.reverse();
    Some((total.sqrt(), path))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::matching::distance::{CostMatrix, Series};

    fn series(seed: u64, frames: usize, width: usize) -> Series {
        let mut x = seed | 1;
        let data = (0..frames * width)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                ((x >> 40) % 1000) as f32 / 500.0 - 1.0
            })
            .collect();
        Series::new(width, data)
    }

    #[test]
    fn one_pass_over_every_length_bounds_each_length_and_equals_one() {
        for (n, r, seed) in [(20, 2, 1), (37, 4, 2), (12, 0, 3), (50, 6, 4), (5, 1, 5)] {
            let q = series(seed, n, 3);
            let (lmin, lmax) = ((n * 4).div_ceil(5), n * 6 / 5);
            let x = series(seed ^ 99, lmax + 3, 3);
            let all =
                dtw_lengths(q.view(), x.window(0, lmax), r, lmin..=lmax, f64::INFINITY).unwrap();
            for l in lmin..=lmax {
                let exact = dtw(q.view(), x.window(0, l), r, f64::INFINITY, None).unwrap();
                let b = all[l - lmin];
                assert!(b <= exact, "n {n} r {r} l {l}: {b} > {exact}");
                let single =
                    dtw_lengths(q.view(), x.window(0, l), r, l..=l, f64::INFINITY).unwrap()[0];
                assert_eq!(
                    single.to_bits(),
                    exact.to_bits(),
                    "one length is DTW itself"
                );
            }
            // Abandoning under the least of them is refused; above, every value comes back.
            let least = all.iter().copied().fold(f64::INFINITY, f64::min);
            if least.is_finite() && least > 0.0 {
                assert!(
                    dtw_lengths(q.view(), x.window(0, lmax), r, lmin..=lmax, least * 0.5).is_none()
                        || least * 0.5 >= least
                );
            }
        }
    }

    #[test]
    fn one_pass_over_every_start_bounds_each_window() {
        for (n, r, starts, seed) in [(20, 2, 16, 1), (37, 4, 5, 2), (12, 0, 16, 3), (30, 3, 1, 4)] {
            let q = series(seed, n, 3);
            let (lmin, lmax) = ((n * 4).div_ceil(5), n * 6 / 5);
            let x = series(seed ^ 7, starts + lmax + 2, 3);
            let view = x.window(0, starts - 1 + lmax);
            let ends = dtw_starts(q.view(), view, r, starts, lmin..=lmax, f64::INFINITY).unwrap();
            let mut least = f64::INFINITY;
            for s in 0..starts {
                for l in lmin..=lmax {
                    let exact = dtw(q.view(), x.window(s, l), r, f64::INFINITY, None).unwrap();
                    let b = ends[s + l - 1];
                    assert!(b <= exact, "n {n} start {s} l {l}: {b} > {exact}");
                    least = least.min(exact);
                }
            }
            // Abandoning above every window is refused; below the least bound, it abandons.
            assert!(dtw_starts(q.view(), view, r, starts, lmin..=lmax, least).is_some());
            let floor = ends.iter().copied().fold(f64::INFINITY, f64::min);
            if floor > 1e-6 {
                assert!(
                    dtw_starts(q.view(), view, r, starts, lmin..=lmax, floor * 0.3).is_none(),
                    "n {n}: no window is under {}",
                    floor * 0.3
                );
            }
            if starts == 1 {
                let lengths = dtw_lengths(q.view(), view, r, lmin..=lmax, f64::INFINITY).unwrap();
                for l in lmin..=lmax {
                    assert_eq!(lengths[l - lmin].to_bits(), ends[l - 1].to_bits());
                }
            }
        }
    }

    /// The band as its definition has it, made from scratch for every length.
    fn band_by_definition(
        n: usize,
        frames: usize,
        r: usize,
        starts: usize,
        lens: std::ops::RangeInclusive<usize>,
    ) -> Option<Vec<(usize, usize)>> {
        let live: Vec<usize> = lens
            .filter(|&l| l <= frames && (0..n).all(|i| row_range(i, n, l, r).is_some()))
            .collect();
        if live.is_empty() || starts == 0 {
            return None;
        }
        let rows = (0..n).map(|i| {
            let ranges = live.iter().filter_map(|&l| row_range(i, n, l, r));
            let (lo, hi) = ranges.fold((usize::MAX, 0), |(a, b), (lo, hi)| (a.min(lo), b.max(hi)));
            (lo, (hi + starts - 1).min(frames - 1))
        });
        Some(rows.collect())
    }

    #[test]
    fn the_kept_bands_cut_at_any_end_are_the_bands_by_definition() {
        for (n, r, starts, a, b) in [(20, 2, 16, 16, 24), (8, 0, 3, 7, 9), (30, 5, 1, 24, 36)] {
            for frames in [1, a - 1, a, a + 3, b, b + starts - 1, b + 40] {
                let kept = starts_band(n, frames, r, starts, a..=b);
                assert_eq!(
                    kept,
                    band_by_definition(n, frames, r, starts, a..=b),
                    "{frames}"
                );
            }
        }
        assert_eq!(
            starts_band(5, 3, 1, 2, 9..=12),
            None,
            "no length fits three frames"
        );
    }

    #[test]
    fn passes_over_overlapping_spans_read_kept_costs_and_give_the_same_bounds() {
        let (n, r, starts) = (24, 3, 8);
        let (lmin, lmax) = (20, 28);
        let q = series(21, n, 4);
        let x = series(22, 80, 4);
        let mut matrix = CostMatrix::new(n, x.frames());
        let budget = std::sync::atomic::AtomicUsize::new(usize::MAX);
        for first in [10, 14, 10, 40] {
            let span = starts - 1 + lmax;
            let direct = dtw_starts(q.view(), x.window(first, span), r, starts, lmin..=lmax, 9.0);
            let mut cells = matrix.cells(q.view(), x.window(first, span), first, &budget);
            let kept = dtw_starts_in(&mut cells, n, span, r, starts, lmin..=lmax, 9.0);
            let bits =
                |v: Option<Vec<f64>>| v.map(|v| v.iter().map(|e| e.to_bits()).collect::<Vec<_>>());
            assert_eq!(bits(kept), bits(direct), "span from {first}");
        }
    }

    #[test]
    fn overlapping_windows_read_kept_costs_and_give_the_same_distances() {
        let (n, r) = (24, 3);
        let q = series(23, n, 4);
        let x = series(24, 90, 4);
        let mut matrix = CostMatrix::new(n, x.frames());
        let budget = std::sync::atomic::AtomicUsize::new(usize::MAX);
        let mut abandoned = 0;
        // Neighbouring and repeated starts, several lengths, with and without abandoning.
        for (s, l, abandon) in [
            (10, 24, f64::INFINITY),
            (11, 24, f64::INFINITY),
            (10, 24, 1.0),
            (12, 20, 2.0),
            (40, 30, f64::INFINITY),
            (41, 28, 0.5),
            (60, 24, f64::INFINITY),
        ] {
            let window = x.window(s, l);
            let direct = dtw(q.view(), window, r, abandon, None);
            let mut cells = matrix.cells(q.view(), window, s, &budget);
            let kept = dtw_in(&mut cells, n, l, r, abandon, None);
            assert_eq!(kept.map(f64::to_bits), direct.map(f64::to_bits), "{s} {l}");
            abandoned += usize::from(direct.is_none());
        }
        assert!(abandoned > 0, "some window abandons");
    }
}
