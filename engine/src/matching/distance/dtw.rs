//! Banded dynamic time warping (see [`super`] for the band rule), with early abandoning.

use super::{View, cost, row_range};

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
    if n == 0 || l == 0 {
        return Some(f64::INFINITY);
    }
    let limit = abandon * abandon;
    let mut prev = vec![f64::INFINITY; l];
    let mut cur = vec![f64::INFINITY; l];
    let mut prev_range: Option<(usize, usize)> = None;
    for i in 0..n {
        let Some((lo, hi)) = row_range(i, n, l, r) else {
            return Some(f64::INFINITY);
        };
        let mut row_min = f64::INFINITY;
        for j in lo..=hi {
            let c = cost(q.row(i), x.row(j));
            let best = if i == 0 && j == 0 {
                0.0
            } else {
                let up = if i > 0 { prev[j] } else { f64::INFINITY };
                let left = if j > lo { cur[j - 1] } else { f64::INFINITY };
                let diag = if i > 0 && j > 0 {
                    prev[j - 1]
                } else {
                    f64::INFINITY
                };
                up.min(left).min(diag)
            };
            let v = c + best;
            cur[j] = v;
            row_min = row_min.min(v);
        }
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
