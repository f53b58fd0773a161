//! Distances between a query clip and a candidate window, exactly as mocapdb defines them.
//!
//! Both sides are [`Series`]: frame-major `f32` rows holding only the query's weighted
//! columns, each already multiplied by `sqrt(w_c)`. The weights then disappear from every
//! formula: `sum_c w_c (q - x)^2 = sum_c (q' - x')^2`, and the LCSS test
//! `sqrt(w_c) |q - x| < epsilon` becomes `|q' - x'| < epsilon`.
//!
//! - **Euclidean** (equal lengths): `D = sqrt(sum_i cost(i, i))`.
//! - **DTW** with band radius `r`: cells `(i, j)`, `0 <= i < n`, `0 <= j < L`, allowed iff
//!   `|i (L-1) - j (n-1)| <= r (L-1)` (for `L = n`: `|i - j| <= r`); paths from `(0, 0)` to
//!   `(n-1, L-1)` with steps (1,0), (0,1), (1,1); `D = sqrt(min path sum of cost)`. A window
//!   with no admissible path has `D = inf` and is never a match.
//! - **LCSS** with the same band and spatial `epsilon`: `(i, j)` may match iff allowed and
//!   `|q'[i,c] - x'[j,c]| < epsilon` for every column; `D = 1 - LCSS / max(n, L)`.
//!
//! `cost(i, j) = sum_c (q'[i,c] - x'[j,c])^2`. Sums run in `f64`. The LCSS test runs as two
//! `f32` comparisons per column against intervals computed once per query, which give the
//! `f64` test's answers exactly (`lcss::Accept`, `lcss::widen`).

pub mod costs;
pub mod dtw;
pub mod euclid;
pub mod lcss;

pub use costs::{Cells, CostMatrix, Costs, Direct, kept_slot};
pub use dtw::{
    dtw, dtw_in, dtw_lengths, dtw_lengths_in, dtw_path, dtw_starts, dtw_starts_in, starts_band,
};
pub use euclid::euclid;
pub use lcss::lcss;

/// Frame-major rows of scaled feature values.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Columns per frame.
    pub width: usize,
    /// `frames * width` values, frame by frame.
    pub data: Vec<f32>,
}

impl Series {
    /// A series from frame-major values.
    pub fn new(width: usize, data: Vec<f32>) -> Series {
        Series { width, data }
    }

    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.data.len().checked_div(self.width).unwrap_or(0)
    }

    /// One frame's values.
    pub fn row(&self, t: usize) -> &[f32] {
        &self.data[t * self.width..(t + 1) * self.width]
    }

    /// The frames `[start, start + len)` as a borrowed view.
    pub fn window(&self, start: usize, len: usize) -> View<'_> {
        View {
            width: self.width,
            data: &self.data[start * self.width..(start + len) * self.width],
        }
    }

    /// The whole series as a view.
    pub fn view(&self) -> View<'_> {
        View {
            width: self.width,
            data: &self.data,
        }
    }
}

/// A borrowed run of frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View<'a> {
    /// Columns per frame.
    pub width: usize,
    /// Frame-major values.
    pub data: &'a [f32],
}

impl<'a> View<'a> {
    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.data.len().checked_div(self.width).unwrap_or(0)
    }

    /// One frame.
    pub fn row(&self, t: usize) -> &'a [f32] {
        &self.data[t * self.width..(t + 1) * self.width]
    }
}

/// `sum_c (a_c - b_c)^2`, summed in `f32` over eight independent lanes (so the compiler
/// vectorises it) and returned as `f64` for the path sums. The relative rounding error is
/// about 1e-7; bounds are deflated by more than that (see `matching::scan`).
#[inline]
pub fn cost(a: &[f32], b: &[f32]) -> f64 {
    let mut lanes = [0.0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            let d = x[k] - y[k];
            lanes[k] += d * d;
        }
    }
    let mut tail = 0.0f32;
    for (x, y) in ra.iter().zip(rb) {
        let d = x - y;
        tail += d * d;
    }
    f64::from(lanes.iter().sum::<f32>() + tail)
}

/// `max(a, b)` as one `maxps`: `f32::max` must return the other operand for a NaN, which costs
/// a compare and a blend per lane in the bound kernels' inner loops. Feature values are finite
/// (imports refuse NaN), and for finite inputs the two agree exactly.
#[inline(always)]
pub(crate) fn max_f32(a: f32, b: f32) -> f32 {
    if a > b { a } else { b }
}

/// `min(a, b)` as one `minps`; see [`max_f32`].
#[inline(always)]
pub(crate) fn min_f32(a: f32, b: f32) -> f32 {
    if a < b { a } else { b }
}

/// `min(a, b)` as one `minsd`, for the DP's sums: `f64::min`'s NaN handling cost a compare
/// and two masks per call in the `STRETCH` pass's inner loop, and the sums are never NaN
/// (finite costs, or infinity for cells outside the band).
#[inline(always)]
pub(crate) fn min_f64(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

/// The allowed `j` range `[lo, hi]` of row `i` for query length `n`, window length `l` and
/// band radius `r`, or `None` if the row has no allowed cell.
pub fn row_range(i: usize, n: usize, l: usize, r: usize) -> Option<(usize, usize)> {
    if l == 1 {
        return Some((0, 0));
    }
    if n == 1 {
        return Some((0, l - 1));
    }
    // r >= n allows every cell already; capping it keeps the products below in range.
    let (i, n1, l1, r) = (i as i64, n as i64 - 1, l as i64 - 1, r.min(n) as i64);
    // |i*l1 - j*n1| <= r*l1  <=>  (i - r) l1 <= j n1 <= (i + r) l1
    let lo = ((i - r) * l1).div_euclid(n1) + i64::from(((i - r) * l1).rem_euclid(n1) != 0);
    let hi = ((i + r) * l1).div_euclid(n1);
    let (lo, hi) = (lo.max(0), hi.min(l1));
    (lo <= hi).then_some((lo as usize, hi as usize))
}

/// The allowed `i` range of column `j` (the same band seen from the window's side).
pub fn col_range(j: usize, n: usize, l: usize, r: usize) -> Option<(usize, usize)> {
    if l == 1 {
        return Some((0, n - 1));
    }
    if n == 1 {
        return Some((0, 0));
    }
    let (j, n1, l1, r) = (j as i64, n as i64 - 1, l as i64 - 1, r.min(n) as i64);
    // (j n1 - r l1) <= i l1 <= (j n1 + r l1)
    let a = j * n1 - r * l1;
    let b = j * n1 + r * l1;
    let lo = a.div_euclid(l1) + i64::from(a.rem_euclid(l1) != 0);
    let hi = b.div_euclid(l1);
    let (lo, hi) = (lo.max(0), hi.min(n1));
    (lo <= hi).then_some((lo as usize, hi as usize))
}

/// True if `(i, j)` is an allowed cell (the defining inequality, for tests).
pub fn allowed(i: usize, j: usize, n: usize, l: usize, r: usize) -> bool {
    let (i, j, n, l, r) = (i as i64, j as i64, n as i64, l as i64, r.min(n) as i64);
    (i * (l - 1) - j * (n - 1)).abs() <= r * (l - 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_match_the_definition() {
        for n in 4..14 {
            for l in 1..18 {
                for r in 0..6 {
                    for i in 0..n {
                        let want: Vec<usize> = (0..l).filter(|&j| allowed(i, j, n, l, r)).collect();
                        let got: Vec<usize> = row_range(i, n, l, r)
                            .map(|(a, b)| (a..=b).collect())
                            .unwrap_or_default();
                        assert_eq!(got, want, "row {i} n {n} l {l} r {r}");
                    }
                    for j in 0..l {
                        let want: Vec<usize> = (0..n).filter(|&i| allowed(i, j, n, l, r)).collect();
                        let got: Vec<usize> = col_range(j, n, l, r)
                            .map(|(a, b)| (a..=b).collect())
                            .unwrap_or_default();
                        assert_eq!(got, want, "col {j} n {n} l {l} r {r}");
                    }
                }
            }
        }
    }
}
