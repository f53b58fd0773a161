//! Longest common subsequence with a time band and a spatial threshold.

use super::{View, allowed};

/// True if every column of the two frames differs by less than `epsilon`.
#[inline]
pub fn close(a: &[f32], b: &[f32], epsilon: f64) -> bool {
    a.iter()
        .zip(b)
        .all(|(x, y)| (f64::from(*x) - f64::from(*y)).abs() < epsilon)
}

/// The LCSS length and `D = 1 - LCSS / max(n, L)`.
pub fn lcss(q: View<'_>, x: View<'_>, r: usize, epsilon: f64) -> (usize, f64) {
    let (n, l) = (q.frames(), x.frames());
    if n == 0 || l == 0 {
        return (0, 1.0);
    }
    let mut prev = vec![0usize; l + 1];
    let mut cur = vec![0usize; l + 1];
    for i in 0..n {
        for j in 0..l {
            cur[j + 1] = if allowed(i, j, n, l, r) && close(q.row(i), x.row(j), epsilon) {
                prev[j] + 1
            } else {
                prev[j + 1].max(cur[j])
            };
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    let len = prev[l];
    (len, 1.0 - len as f64 / n.max(l) as f64)
}
