//! Fast, exact decimal parsing for the MOTION section.
//!
//! Most mocap values have at most fifteen significant digits and a decimal exponent within
//! ±22; for those the mantissa and the power of ten are both exact `f64`s, so one IEEE
//! multiply or divide gives the correctly rounded `f64` (Clinger's fast path). Rounding that
//! `f64` to `f32` gives the correctly rounded `f32` unless the `f64` sits exactly on a point
//! halfway between two `f32`s: if the true value and its nearest `f64` lay on opposite sides of
//! such a midpoint, the midpoint (which is itself an `f64`) would be nearer. That one case,
//! values outside the `f32` normal range, and everything else fall back to the standard
//! library's correctly rounded parser, so the result is always the same as
//! `str::parse::<f32>`. (CMU's exported takes write rest channels as `7.72273e-14`, which an
//! `f32`-only fast path, exact only to ±10, sent to the slow parser.)

const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// The `f64` bits an `f32` drops, and the pattern of a point halfway between two `f32`s.
const DROPPED: u64 = (1 << 29) - 1;
const HALFWAY: u64 = 1 << 28;

/// Parses one token as `f32`, or `None` if it is not a number.
pub fn parse_f32(tok: &[u8]) -> Option<f32> {
    fast_prefix(tok)
        .filter(|&(_, used)| used == tok.len())
        .map(|(v, _)| v)
        .or_else(|| std::str::from_utf8(tok).ok()?.parse::<f32>().ok())
}

/// The number at the start of `tok` by the fast path, and the bytes it took: what a reader
/// scanning a line can use to parse and tokenise in one pass. `None` means "not decided here"
/// (no number, or one the fast path cannot round exactly): take the token and call
/// [`parse_f32`]. The caller must check that the number ends the token.
pub fn fast_prefix(tok: &[u8]) -> Option<(f32, usize)> {
    let mut i = 0;
    let neg = match tok.first()? {
        b'-' => {
            i = 1;
            true
        }
        b'+' => {
            i = 1;
            false
        }
        _ => false,
    };
    // Digits accumulate without overflow checks: 19 of them stay below 2^64, and a longer
    // mantissa goes to the slow path.
    let mut mantissa: u64 = 0;
    let int_start = i;
    while let Some(&b) = tok.get(i).filter(|b| b.is_ascii_digit()) {
        mantissa = mantissa.wrapping_mul(10).wrapping_add(u64::from(b - b'0'));
        i += 1;
    }
    let mut digits = i - int_start;
    let mut frac = 0i32;
    if tok.get(i) == Some(&b'.') {
        i += 1;
        let frac_start = i;
        while let Some(&b) = tok.get(i).filter(|b| b.is_ascii_digit()) {
            mantissa = mantissa.wrapping_mul(10).wrapping_add(u64::from(b - b'0'));
            i += 1;
        }
        digits += i - frac_start;
        frac = (i - frac_start) as i32;
    }
    if digits == 0 || digits > 19 || mantissa >= 1 << 53 {
        return None;
    }
    let mut exp: i32 = 0;
    if i < tok.len() && (tok[i] == b'e' || tok[i] == b'E') {
        i += 1;
        let eneg = match tok.get(i) {
            Some(b'-') => {
                i += 1;
                true
            }
            Some(b'+') => {
                i += 1;
                false
            }
            _ => false,
        };
        let start = i;
        while i < tok.len() && tok[i].is_ascii_digit() {
            exp = exp.checked_mul(10)?.checked_add(i32::from(tok[i] - b'0'))?;
            if exp > 1000 {
                return None;
            }
            i += 1;
        }
        if i == start {
            return None;
        }
        if eneg {
            exp = -exp;
        }
    }
    let e = exp - frac;
    let m = mantissa as f64;
    let q = if e >= 0 {
        m * *POW10.get(e as usize)?
    } else {
        m / *POW10.get((-e) as usize)?
    };
    let normal = q == 0.0 || (f64::from(f32::MIN_POSITIVE)..f64::from(f32::MAX)).contains(&q);
    if !normal || q.to_bits() & DROPPED == HALFWAY {
        return None;
    }
    let v = q as f32;
    Some((if neg { -v } else { v }, i))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Our parse and the standard library's, as bits (`None`: not a number).
    fn both(s: &str) -> (Option<u32>, Option<u32>) {
        (
            parse_f32(s.as_bytes()).map(f32::to_bits),
            s.parse::<f32>().ok().map(f32::to_bits),
        )
    }

    #[test]
    fn forms() {
        for s in [
            "0",
            "-0",
            "1.5",
            "-4.54261",
            "5.1072e-06",
            "+3",
            "1.",
            ".5",
            "1E3",
            "-1.3905e-06",
            "123456789.123",
            "3.64024e-015",
            "1e-45",
            "16777216",
            "0.0083333",
        ] {
            let (ours, std) = both(s);
            assert_eq!(ours, std, "{s}");
        }
        assert_eq!(parse_f32(b"abc"), None);
        assert_eq!(parse_f32(b"1.2.3"), None);
        assert_eq!(parse_f32(b"-"), None);
        assert_eq!(parse_f32(b"1e"), None);
        assert!(parse_f32(b"1e999").is_some_and(f32::is_infinite));
    }

    #[test]
    fn halfway_cases_take_the_exact_parser() {
        // 1 + 2^-24 lies halfway between 1 and the next f32; its decimal expansion is exact.
        for s in [
            "1.000000059604644775390625",
            "16777217",
            "3.4028235e38",
            "1.1754943e-38",
        ] {
            let (ours, std) = both(s);
            assert_eq!(ours, std, "{s}");
        }
    }

    proptest! {
        #[test]
        fn agrees_with_std_on_mantissa_and_exponent(
            m in 0u64..(1 << 53),
            e in -45i32..45,
            digits in 1usize..17,
        ) {
            let m = m % 10u64.pow(digits as u32 - 1).max(1) * 10 + m % 10;
            for s in [format!("{m}e{e}"), format!("-{m}e{e}"), format!("0.{m:0>20}")] {
                let (ours, std) = both(&s);
                prop_assert_eq!(ours, std, "{}", s);
            }
        }

        #[test]
        fn agrees_with_std_near_midpoints(bits in 0x0080_0000u32..0x7f7f_ffff) {
            // The exact decimal of a midpoint between two neighbouring f32s, and its
            // neighbours one unit in the 17th digit away.
            let mid = (f64::from(f32::from_bits(bits)) + f64::from(f32::from_bits(bits + 1))) / 2.0;
            for s in [format!("{mid:e}"), format!("{mid:.16e}"), format!("{:.16e}", mid * (1.0 + 1e-16))] {
                let (ours, std) = both(&s);
                prop_assert_eq!(ours, std, "{}", s);
            }
        }

        #[test]
        fn agrees_with_std(
            v in proptest::num::f32::NORMAL | proptest::num::f32::SUBNORMAL | proptest::num::f32::ZERO,
            prec in 0usize..9,
        ) {
            prop_assume!(v.is_finite());
            for s in [format!("{v}"), format!("{v:.prec$}"), format!("{v:e}")] {
                let (ours, std) = both(&s);
                prop_assert_eq!(ours, std, "{}", s);
            }
        }
    }
}
