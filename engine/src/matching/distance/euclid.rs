//! Euclidean distance between equal-length runs, with early abandoning.

use super::{View, cost};

/// `sqrt(sum_i cost(i, i))`, or `None` once the running sum passes `abandon^2` (then the true
/// distance is known to exceed `abandon`).
pub fn euclid(q: View<'_>, x: View<'_>, abandon: f64) -> Option<f64> {
    debug_assert_eq!(q.frames(), x.frames());
    let limit = abandon * abandon;
    let mut sum = 0.0;
    for i in 0..q.frames() {
        sum += cost(q.row(i), x.row(i));
        if sum > limit {
            return None;
        }
    }
    Some(sum.sqrt())
}
