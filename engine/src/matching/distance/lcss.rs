//! Longest common subsequence with a time band and a spatial threshold.

use super::{View, row_range};

/// Per frame and column, the `f32` interval `[lo, hi]` of the values that match: the LCSS
/// test `|q - x| < epsilon` (in `f64`, so its rounding is the definition's) turned into two
/// `f32` comparisons once per query, instead of two conversions, a subtraction and a
/// compare per cell. Eight columns are then tested at once, with no branch between them, so
/// the compiler vectorises the test; the answers are the definition's exactly (see
/// [`widen`]).
#[derive(Debug, Clone)]
pub struct Accept {
    width: usize,
    lo: Vec<f32>,
    hi: Vec<f32>,
}

impl Accept {
    /// The values matching each value of `q` within `epsilon` (the LCSS test of a pair).
    pub fn of_values(q: View<'_>, epsilon: f64) -> Accept {
        Self::of_bounds(q.width, q.data, q.data, epsilon)
    }

    /// The values within `epsilon` of each interval `[lo[k], hi[k]]` (`outside < epsilon`:
    /// the LCSS upper bound's test against an envelope).
    pub fn of_bounds(width: usize, lo: &[f32], hi: &[f32], epsilon: f64) -> Accept {
        let (lo, hi) = lo
            .iter()
            .zip(hi)
            .map(|(&a, &b)| widen(a, b, epsilon))
            .unzip();
        Accept { width, lo, hi }
    }

    /// Frames.
    pub fn frames(&self) -> usize {
        self.lo.len().checked_div(self.width).unwrap_or(0)
    }

    /// Frames `j` of `x` (as many as this has) whose every column lies in frame `j`'s
    /// intervals: with intervals from a query envelope, an upper bound of the LCSS length.
    pub fn count_admitted(&self, x: View<'_>) -> usize {
        (0..self.frames().min(x.frames()))
            .filter(|&j| self.admits(j, x.row(j)))
            .count()
    }

    /// True if every column of `x` lies in frame `i`'s intervals.
    #[inline]
    pub fn admits(&self, i: usize, x: &[f32]) -> bool {
        let w = self.width;
        let (lo, hi) = (&self.lo[i * w..(i + 1) * w], &self.hi[i * w..(i + 1) * w]);
        let (cx, cl, ch) = (x.chunks_exact(8), lo.chunks_exact(8), hi.chunks_exact(8));
        let tail = cx
            .remainder()
            .iter()
            .zip(cl.remainder())
            .zip(ch.remainder())
            .all(|((v, a), b)| a <= v && v <= b);
        for ((v, a), b) in cx.zip(cl).zip(ch) {
            let mut all = true;
            for k in 0..8 {
                all &= (a[k] <= v[k]) & (v[k] <= b[k]);
            }
            if !all {
                return false;
            }
        }
        tail
    }
}

/// The least and the greatest `f32` `v` with `outside(v, [lo, hi]) < epsilon`, where
/// `outside` is `f64(lo) - f64(v)` below the interval, `f64(v) - f64(hi)` above it and 0
/// inside (`lower_bound::gap`). Each side's test is monotone in `v`, so the values passing
/// are exactly those between the two ends. Each end is searched from the `f32` nearest the
/// real boundary, galloping then bisecting over the `f32` values in order: one or two tests
/// usually, a few dozen where the `f64` subtraction cancels (a value near `epsilon` itself,
/// where a whole run of tiny `f32` values gives one `f64` difference). Nothing passes when
/// `epsilon <= 0` or the interval is empty (`lo = inf`, `hi = -inf`): then the least end is
/// above the greatest.
pub fn widen(lo: f32, hi: f32, epsilon: f64) -> (f32, f32) {
    if epsilon.is_nan() || epsilon <= 0.0 || lo > hi {
        return (f32::INFINITY, f32::NEG_INFINITY);
    }
    let below = |v: f32| v >= lo || f64::from(lo) - f64::from(v) < epsilon;
    let above = |v: f32| v <= hi || f64::from(v) - f64::from(hi) < epsilon;
    let a = first_true(
        |k| below(from_key(k)),
        key((f64::from(lo) - epsilon) as f32),
    );
    let b = first_true(
        |k| !above(from_key(k)),
        key((f64::from(hi) + epsilon) as f32),
    ) - 1;
    (from_key(a), from_key(b))
}

/// `f32` values (no NaN) in order as integers: `-inf` is `-KEY_INF`, both zeros 0.
const KEY_INF: i64 = 0x7f80_0000;

fn key(v: f32) -> i64 {
    let bits = v.to_bits();
    let magnitude = i64::from(bits & 0x7fff_ffff);
    if bits >> 31 == 1 {
        -magnitude
    } else {
        magnitude
    }
}

fn from_key(k: i64) -> f32 {
    let magnitude = k.unsigned_abs().min(KEY_INF as u64) as u32;
    f32::from_bits(if k < 0 {
        magnitude | 0x8000_0000
    } else {
        magnitude
    })
}

/// The least key in `[-KEY_INF, KEY_INF]` where `test` (false, then true, in key order)
/// holds, or `KEY_INF + 1` if none: galloping away from `guess`, then bisecting.
fn first_true(test: impl Fn(i64) -> bool, guess: i64) -> i64 {
    let guess = guess.clamp(-KEY_INF, KEY_INF);
    // Invariant once bracketed: test(hi) holds (or hi = KEY_INF + 1), test(lo) fails (or
    // lo = -KEY_INF - 1).
    let (mut lo, mut hi);
    if test(guess) {
        hi = guess;
        let mut step = 1;
        loop {
            let k = hi - step;
            if k < -KEY_INF {
                lo = -KEY_INF - 1;
                break;
            }
            if !test(k) {
                lo = k;
                break;
            }
            hi = k;
            step *= 2;
        }
    } else {
        lo = guess;
        let mut step = 1;
        loop {
            let k = lo + step;
            if k > KEY_INF {
                hi = KEY_INF + 1;
                break;
            }
            if test(k) {
                hi = k;
                break;
            }
            lo = k;
            step *= 2;
        }
    }
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if test(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

/// The LCSS length and `D = 1 - LCSS / max(n, L)`.
pub fn lcss(q: View<'_>, x: View<'_>, r: usize, epsilon: f64) -> (usize, f64) {
    lcss_admitted(&Accept::of_values(q, epsilon), x, r)
}

/// [`lcss`] of the query whose matching values `q` holds (built once per query).
///
/// Only the band's cells are visited, in one row updated in place. No cell outside the band
/// can match, so (with `t` the table of the definition, non-decreasing along rows and
/// columns, and the band's ends `lo(i)`, `hi(i)` non-decreasing in `i`) row `i` equals row
/// `i - 1` left of its band, and is constant right of it: `t[i][j] = t[i][hi(i)]` for
/// `j > hi(i)`. Before a row, the cells its band newly reaches are filled with that constant
/// of the previous row; the answer is the constant of the last row with cells. The result
/// equals the full table's (`tests/tests/matching.rs`, `lcss_literal`).
pub fn lcss_admitted(q: &Accept, x: View<'_>, r: usize) -> (usize, f64) {
    let (n, l) = (q.frames(), x.frames());
    if n == 0 || l == 0 {
        return (0, 1.0);
    }
    // row[j + 1] holds t[i][j] for the rows done so far; row[0] is the empty prefix.
    let mut row = vec![0usize; l + 1];
    // Cells row[..=reach] are up to date; the rest equal row[reach].
    let mut reach = 0usize;
    for i in 0..n {
        let Some((lo, hi)) = row_range(i, n, l, r) else {
            continue;
        };
        if hi + 1 > reach {
            let v = row[reach];
            row[reach + 1..=hi + 1].fill(v);
            reach = hi + 1;
        }
        // t[i-1][lo-1], before this row overwrites it.
        let mut diag = row[lo];
        for j in lo..=hi {
            let up = row[j + 1];
            row[j + 1] = if q.admits(i, x.row(j)) {
                diag + 1
            } else {
                up.max(row[j])
            };
            diag = up;
        }
    }
    let len = row[reach];
    (len, 1.0 - len as f64 / n.max(l) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::matching::lower_bound::gap;
    use proptest::prelude::*;

    /// The test `widen` replaces, as `lower_bound` and the LCSS definition state it.
    fn passes(v: f32, lo: f32, hi: f32, epsilon: f64) -> bool {
        gap(v, v, lo, hi) < epsilon
    }

    /// `v` and the `f32` values around it.
    fn around(v: f32) -> impl Iterator<Item = f32> {
        let mut out = vec![v];
        let (mut d, mut u) = (v, v);
        for _ in 0..3 {
            d = d.next_down();
            u = u.next_up();
            out.extend([d, u]);
        }
        out.into_iter()
    }

    fn check(lo: f32, hi: f32, epsilon: f64) -> Result<(), TestCaseError> {
        let (a, b) = widen(lo, hi, epsilon);
        let probes = [
            lo,
            hi,
            a,
            b,
            (f64::from(lo) - epsilon) as f32,
            (f64::from(hi) + epsilon) as f32,
        ];
        for p in probes.into_iter().filter(|p| p.is_finite()) {
            for v in around(p).filter(|v| v.is_finite()) {
                prop_assert_eq!(
                    a <= v && v <= b,
                    passes(v, lo, hi, epsilon),
                    "v {} in [{}, {}] eps {}: widened to [{}, {}]",
                    v,
                    lo,
                    hi,
                    epsilon,
                    a,
                    b
                );
            }
        }
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(4000))]

        /// The widened interval admits exactly the values the `f64` test admits, at and
        /// around both ends (where rounding decides).
        #[test]
        fn widened_intervals_are_the_f64_test(
            lo in -1e6f32..1e6,
            len in prop_oneof![Just(0.0f32), 0.0f32..10.0],
            epsilon in prop_oneof![1e-9f64..1e-6, 1e-3f64..10.0, Just(0.25), Just(1e30)],
        ) {
            check(lo, lo + len, epsilon)?;
        }

        #[test]
        fn widened_intervals_of_tiny_and_huge_values(
            exp in -140i32..127,
            mant in 1.0f32..2.0,
            neg: bool,
            epsilon in prop_oneof![Just(f64::MIN_POSITIVE), 1e-40f64..1e-30, 1e-8f64..1.0, Just(1e39)],
        ) {
            let v = mant * 2f32.powi(exp) * if neg { -1.0 } else { 1.0 };
            check(v, v, epsilon)?;
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(4000))]

        /// `epsilon` close to the value itself: the `f64` difference cancels, and a long run
        /// of tiny `f32` values near zero shares one difference.
        #[test]
        fn widened_intervals_where_the_difference_cancels(
            v in prop_oneof![Just(0.25f32), -3.0f32..3.0],
            rel in prop_oneof![Just(0.0f64), -1e-12f64..1e-12, -1e-6f64..1e-6],
        ) {
            let epsilon = f64::from(v.abs()) * (1.0 + rel);
            prop_assume!(epsilon > 0.0);
            check(v, v, epsilon)?;
            check(v - 0.5, v, epsilon)?;
        }
    }

    #[test]
    fn f32_keys_are_in_order() {
        let vs = [
            f32::NEG_INFINITY,
            -1e30,
            -1.0,
            -1e-45,
            0.0,
            1e-45,
            1.0,
            1e30,
            f32::INFINITY,
        ];
        for w in vs.windows(2) {
            assert!(key(w[0]) < key(w[1]), "{w:?}");
            assert_eq!(from_key(key(w[0])), w[0]);
        }
        assert_eq!(key(-0.0), key(0.0));
        assert_eq!(
            (key(f32::NEG_INFINITY), key(f32::INFINITY)),
            (-KEY_INF, KEY_INF)
        );
        assert_eq!(from_key(key(1.0) + 1), 1.0f32.next_up());
    }

    #[test]
    fn nothing_is_admitted_by_empty_intervals_or_no_epsilon() {
        for (lo, hi, eps) in [
            (f32::INFINITY, f32::NEG_INFINITY, 0.5),
            (1.0, 1.0, 0.0),
            (1.0, 2.0, -1.0),
            (1.0, 2.0, f64::NAN),
        ] {
            let (a, b) = widen(lo, hi, eps);
            for v in [-1e30f32, 0.0, 1.0, 1.5, 2.0, 1e30] {
                assert!(!(a <= v && v <= b), "{lo} {hi} {eps}");
                assert!(!passes(v, lo, hi, eps) || lo > hi, "{lo} {hi} {eps}");
            }
        }
    }

    #[test]
    fn admits_tests_every_column_including_the_tail() {
        for width in [1, 7, 8, 9, 17] {
            let q: Vec<f32> = (0..width).map(|c| c as f32).collect();
            let acc = Accept::of_values(View { width, data: &q }, 0.5);
            assert!(acc.admits(0, &q));
            for c in 0..width {
                let mut x = q.clone();
                x[c] += 0.5;
                assert!(!acc.admits(0, &x), "width {width} column {c}");
                x[c] = q[c] + 0.49;
                assert!(acc.admits(0, &x), "width {width} column {c}");
            }
        }
    }
}
