//! Sine and cosine of an Euler channel's angle, for forward kinematics.
//!
//! Forward kinematics takes three of these per joint and frame; through the C library's
//! `sincos` they were an eighth of an import's CPU. A channel's angle is a small number of
//! degrees, so this skips the library's general argument reduction: it reduces by π/2 in two
//! parts (Cody and Waite, the first part short enough that `k × part` is exact) and evaluates
//! FreeBSD's `__kernel_sin` and `__kernel_cos` minimax polynomials (msun, error below one
//! unit in the last place on [-π/4, π/4]). An angle too large for that reduction to stay
//! accurate, or one that is not finite, goes to the library.

/// First 33 bits of π/2: `k × PIO2_HI` is exact for `|k| < 2^20`.
const PIO2_HI: f64 = 1.5707963267341256;
/// π/2 − [`PIO2_HI`].
const PIO2_LO: f64 = 6.077100506506192e-11;
/// 2/π.
const INV_PIO2: f64 = std::f64::consts::FRAC_2_PI;
/// The largest |angle| in radians reduced here (`k` stays far below 2^20).
const FAST_LIMIT: f64 = 100000.0;

const S1: f64 = -0.16666666666666632;
const S2: f64 = 0.00833333333332249;
const S3: f64 = -0.0001984126982985795;
const S4: f64 = 2.7557313707070068e-06;
const S5: f64 = -2.5050760253406863e-08;
const S6: f64 = 1.58969099521155e-10;

const C1: f64 = 0.0416666666666666;
const C2: f64 = -0.001388888888887411;
const C3: f64 = 2.480158728947673e-05;
const C4: f64 = -2.7557314351390663e-07;
const C5: f64 = 2.087572321298175e-09;
const C6: f64 = -1.1359647557788195e-11;

/// `(sin, cos)` of `degrees`, as `degrees.to_radians().sin_cos()` within a unit or two in
/// the last place.
///
/// ```
/// use mocapdb::model::trig::sin_cos_degrees;
/// let (s, c) = sin_cos_degrees(30.0);
/// assert!((s - 0.5).abs() < 1e-15 && (c - 0.75f64.sqrt()).abs() < 1e-15);
/// ```
#[inline]
pub fn sin_cos_degrees(degrees: f64) -> (f64, f64) {
    let x = degrees.to_radians();
    if reduced_here(x) {
        reduced(x)
    } else {
        x.sin_cos()
    }
}

/// The sines and cosines of a frame's channel values, computed together: forward kinematics
/// needs them all, and a loop with no branch in it runs several at once, where one call after
/// another waits on each polynomial's chain of multiplies.
#[derive(Debug, Clone, Default)]
pub struct SinCos {
    /// `sin[i]` is the sine of value `i`.
    pub sin: Vec<f64>,
    /// `cos[i]` is its cosine.
    pub cos: Vec<f64>,
}

impl SinCos {
    /// Replaces the contents with the sines and cosines of `degrees`, each equal to
    /// [`sin_cos_degrees`] of the value.
    ///
    /// ```
    /// use mocapdb::model::trig::{SinCos, sin_cos_degrees};
    /// let mut t = SinCos::default();
    /// t.fill(&[0.0, 90.0, -45.5]);
    /// assert_eq!((t.sin[2], t.cos[2]), sin_cos_degrees(-45.5));
    /// ```
    pub fn fill(&mut self, degrees: &[f32]) {
        self.sin.clear();
        self.cos.clear();
        self.sin.resize(degrees.len(), 0.0);
        self.cos.resize(degrees.len(), 0.0);
        for ((d, s), c) in degrees.iter().zip(&mut self.sin).zip(&mut self.cos) {
            (*s, *c) = reduced(f64::from(*d).to_radians());
        }
        // The rare value the reduction does not hold for (huge, or not finite): the library.
        for (i, d) in degrees.iter().enumerate() {
            let x = f64::from(*d).to_radians();
            if !reduced_here(x) {
                (self.sin[i], self.cos[i]) = x.sin_cos();
            }
        }
    }
}

/// True if [`reduced`] is accurate for `x` (false for NaN).
#[inline(always)]
fn reduced_here(x: f64) -> bool {
    x.abs() < FAST_LIMIT
}

/// `(sin x, cos x)` for `|x| <` [`FAST_LIMIT`], with no branch and no float-to-integer
/// conversion (neither has a packed form before AVX-512), so a loop of it vectorises: the
/// nearest multiple `k` of π/2 by adding 1.5 × 2^52 (the sum's low bits are `k` mod 4),
/// the two-part reduction, both kernels, then the quadrant's swap and signs as bit masks.
#[inline(always)]
fn reduced(x: f64) -> (f64, f64) {
    const ROUNDER: f64 = 6_755_399_441_055_744.0;
    let big = x * INV_PIO2 + ROUNDER;
    let q = big.to_bits();
    let k = big - ROUNDER;
    let r = (x - k * PIO2_HI) - k * PIO2_LO;
    let (s, c) = (kernel_sin(r).to_bits(), kernel_cos(r).to_bits());
    // Odd quadrants swap sine and cosine; quadrants 2 and 3 negate the sine, 1 and 2 the
    // cosine.
    let swap = 0u64.wrapping_sub(q & 1);
    let (s, c) = ((s & !swap) | (c & swap), (c & !swap) | (s & swap));
    let s = s ^ ((q & 2) << 62);
    let c = c ^ ((q.wrapping_add(1) & 2) << 62);
    (f64::from_bits(s), f64::from_bits(c))
}

/// sin(x) for |x| <= π/4 (msun's `__kernel_sin` without the tail term).
#[inline(always)]
fn kernel_sin(x: f64) -> f64 {
    let z = x * x;
    let r = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
    x + z * x * (S1 + z * r)
}

/// cos(x) for |x| <= π/4 (msun's `__kernel_cos` without the tail term).
#[inline(always)]
fn kernel_cos(x: f64) -> f64 {
    let z = x * x;
    let w = z * z;
    let r = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    let hz = 0.5 * z;
    let one_minus = 1.0 - hz;
    one_minus + (((1.0 - one_minus) - hz) + z * r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Distance in units in the last place, with an absolute floor near zero (where the
    /// library's own result is only as good as the reduced argument).
    fn close(ours: f64, libm: f64) -> bool {
        (ours - libm).abs() <= 2.0 * f64::EPSILON * libm.abs().max(0.5)
    }

    #[test]
    fn quadrants_and_exact_angles() {
        for (deg, s, c) in [
            (0.0, 0.0, 1.0),
            (90.0, 1.0, 0.0),
            (180.0, 0.0, -1.0),
            (-90.0, -1.0, 0.0),
            (270.0, -1.0, 0.0),
            (30.0, 0.5, 0.75f64.sqrt()),
            (-150.0, -0.5, -(0.75f64.sqrt())),
        ] {
            let (a, b) = sin_cos_degrees(deg);
            assert!(
                (a - s).abs() < 1e-15 && (b - c).abs() < 1e-15,
                "{deg}: {a} {b}"
            );
        }
        let (s, c) = sin_cos_degrees(f64::NAN);
        assert!(s.is_nan() && c.is_nan());
        let big = 1.0e9;
        assert_eq!(sin_cos_degrees(big), big.to_radians().sin_cos());
    }

    #[test]
    fn agrees_with_the_library_on_a_sweep_of_channel_angles() {
        // Every 1/64 degree across four turns each way, and f32 steps near the quadrants.
        for i in -92_160..=92_160 {
            let deg = f64::from(i) / 64.0;
            let (s, c) = sin_cos_degrees(deg);
            let (ls, lc) = deg.to_radians().sin_cos();
            assert!(close(s, ls) && close(c, lc), "{deg}: {s} {c} vs {ls} {lc}");
        }
        for q in -8i32..=8 {
            let mut v = (q * 90) as f32;
            for _ in 0..64 {
                v = f32::from_bits(v.to_bits() + 1);
                let deg = f64::from(v);
                let (s, c) = sin_cos_degrees(deg);
                let (ls, lc) = deg.to_radians().sin_cos();
                assert!(close(s, ls) && close(c, lc), "{deg}");
            }
        }
    }

    proptest! {
        #[test]
        fn agrees_with_the_library(deg in -5.0e6f64..5.0e6) {
            let (s, c) = sin_cos_degrees(deg);
            let (ls, lc) = deg.to_radians().sin_cos();
            prop_assert!(close(s, ls) && close(c, lc), "{} {} {} vs {} {}", deg, s, c, ls, lc);
        }
    }
}
