//! Fast, exact decimal parsing for the MOTION section.
//!
//! Most mocap values have at most fifteen significant digits and a decimal exponent within
//! ±22; for those the mantissa is an exact `f64`, and so is `10^e` for `e >= 0`: one IEEE
//! multiply gives the correctly rounded `f64` (Clinger's fast path). For `e < 0` it multiplies
//! by the nearest `f64` to `10^e` instead of dividing by `10^-e` (a divide's latency was a
//! quarter of the parse), which lands within two units in the last place of the true value.
//! Rounding that `f64` to `f32` gives the correctly rounded `f32` unless an `f32` midpoint
//! (itself an `f64`) lies between it and the true value, so an `f64` within a few units of
//! a midpoint, values outside the `f32` normal range, and everything else fall back to the
//! standard library's correctly rounded parser: the result is always the same as
//! `str::parse::<f32>`. (CMU's exported takes write rest channels as `7.72273e-14`, which an
//! `f32`-only fast path, exact only to ±10, sent to the slow parser.)

const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// The nearest `f64`s to `10^-k`.
const POW10_INV: [f64; 23] = [
    1e0, 1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12, 1e-13, 1e-14,
    1e-15, 1e-16, 1e-17, 1e-18, 1e-19, 1e-20, 1e-21, 1e-22,
];

/// The `f64` bits an `f32` drops, and the pattern of a point halfway between two `f32`s.
const DROPPED: u64 = (1 << 29) - 1;
const HALFWAY: u64 = 1 << 28;

/// Units in the last place of an `f64` within which a value is sent to the exact parser
/// for being near an `f32` midpoint: twice the error of [`finish`]'s product.
const MIDPOINT_WINDOW: u64 = 4;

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
///
/// A mocap value is nearly always `-12.3456`: a sign, then an integer and a fraction part
/// of at most seven digits each. Those two runs are read eight bytes at a time (SWAR: find
/// the first non-digit byte, then combine the digits with three multiplies), so the length
/// of a number costs no branch; anything else (an exponent, a longer run) goes digit by
/// digit, to the same result.
#[inline]
pub fn fast_prefix(tok: &[u8]) -> Option<(f32, usize)> {
    let start = usize::from(matches!(tok.first()?, b'-' | b'+'));
    let neg = tok[0] == b'-';
    let (int_digits, int_value) = leading_digits(load8(tok, start));
    if int_digits == 8 {
        return fast_prefix_by_digit(tok);
    }
    let mut i = start + int_digits;
    let (mut mantissa, mut frac) = (int_value, 0);
    if tok.get(i) == Some(&b'.') {
        let (frac_digits, frac_value) = leading_digits(load8(tok, i + 1));
        if frac_digits == 8 {
            return fast_prefix_by_digit(tok);
        }
        mantissa = mantissa * POW10_INT[frac_digits] + frac_value;
        frac = frac_digits;
        i += 1 + frac_digits;
    }
    if int_digits + frac == 0 {
        return None;
    }
    if matches!(tok.get(i), Some(b'e' | b'E')) {
        return fast_prefix_by_digit(tok);
    }
    // At most 14 digits: the mantissa is below 2^53, so exact as an f64.
    finish(neg, mantissa, -(frac as i32), i)
}

/// Powers of ten below 10^8, as integers.
const POW10_INT: [u64; 8] = [1, 10, 100, 1_000, 10_000, 100_000, 1_000_000, 10_000_000];

/// The eight bytes of `tok` from `i`, little-endian, zeros past its end (a zero byte is not a
/// digit, so a number ends there).
#[inline(always)]
fn load8(tok: &[u8], i: usize) -> u64 {
    let mut bytes = [0u8; 8];
    match tok.get(i..i + 8) {
        Some(b) => bytes.copy_from_slice(b),
        None => {
            let rest = tok.get(i..).unwrap_or_default();
            bytes[..rest.len()].copy_from_slice(rest);
        }
    }
    u64::from_le_bytes(bytes)
}

/// How many of `chunk`'s bytes, from its first (lowest), are ASCII digits before the first
/// that is not (8 if all are), and the value of those digits.
#[inline(always)]
fn leading_digits(chunk: u64) -> (usize, u64) {
    const ONES: u64 = 0x0101_0101_0101_0101;
    // A digit byte becomes 0-9; any other byte 10 or more.
    let x = chunk ^ (0x30 * ONES);
    // A byte's high bit is set where it is 10 or more (x + 0x76 carries into bit 7 from
    // 10 up; a byte of 0x80 or more has it set already). A carry out of such a byte may
    // spoil the flags above it, but never those below the first non-digit.
    let non_digit = (x.wrapping_add(0x76 * ONES) | x) & (0x80 * ONES);
    let n = (non_digit.trailing_zeros() / 8) as usize;
    if n == 0 {
        return (0, 0);
    }
    // The digits moved to the top bytes, zeros below them: the same value with leading
    // zeros, read as eight digits (first byte most significant).
    let v = x << (64 - 8 * n);
    let v = v.wrapping_mul(10).wrapping_add(v >> 8);
    let v = ((v & 0x0000_00FF_0000_00FF).wrapping_mul(100 + (1_000_000 << 32)))
        .wrapping_add(((v >> 16) & 0x0000_00FF_0000_00FF).wrapping_mul(1 + (10_000 << 32)))
        >> 32;
    (n, v & 0xFFFF_FFFF)
}

/// [`fast_prefix`] one digit at a time, for the forms its SWAR path leaves: an exponent, or
/// a run of eight digits or more.
fn fast_prefix_by_digit(tok: &[u8]) -> Option<(f32, usize)> {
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
    finish(neg, mantissa, exp - frac, i)
}

/// The `f32` nearest `±mantissa × 10^e` by one exact `f64` operation, or `None` where that
/// could round differently from the exact parser (see the module's documentation); `used`
/// is passed through.
#[inline(always)]
fn finish(neg: bool, mantissa: u64, e: i32, used: usize) -> Option<(f32, usize)> {
    // Both callers keep the mantissa below 2^53: through `i64`, one conversion instruction
    // (an unsigned one takes five without AVX-512), and exact.
    let m = mantissa as i64 as f64;
    let q = if e >= 0 {
        m * *POW10.get(e as usize)?
    } else {
        // A multiply by the nearest f64 to 10^-k, not a divide by 10^k: the divide's latency
        // was a quarter of the parse. The product is within 2 units in the last place of
        // the true quotient (two roundings of at most half a unit relative each), so it
        // rounds to the same f32 unless an f32 midpoint lies within that distance, which
        // the window below sends to the exact parser.
        m * *POW10_INV.get((-e) as usize)?
    };
    let normal = q == 0.0 || (f64::from(f32::MIN_POSITIVE)..f64::from(f32::MAX)).contains(&q);
    let off_midpoint = (q.to_bits() & DROPPED).abs_diff(HALFWAY);
    if !normal || off_midpoint <= MIDPOINT_WINDOW {
        return None;
    }
    let v = q as f32;
    Some((if neg { -v } else { v }, used))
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

    /// `fast_prefix` as bits, to compare NaN-free results exactly.
    fn bits(r: Option<(f32, usize)>) -> Option<(u32, usize)> {
        r.map(|(v, n)| (v.to_bits(), n))
    }

    #[test]
    fn the_eight_byte_path_agrees_with_the_digit_path_at_its_edges() {
        for s in [
            "1234567",
            "12345678",
            "123456789",
            "-1234567.1234567",
            "-1234567.12345678",
            "0.1234567",
            "0.12345678",
            "7.",
            ".0000001",
            "-.",
            "1.e5",
            "12a",
            "-0",
            "+7.25",
            "9999999.9999999",
            "55.2597 83.6",
            "-0.0665214\t",
            "1\u{80}2",
            "3.\u{ff}",
        ] {
            let t = s.as_bytes();
            assert_eq!(bits(fast_prefix(t)), bits(fast_prefix_by_digit(t)), "{s:?}");
        }
        assert_eq!(
            leading_digits(u64::from_le_bytes(*b"0123456x")),
            (7, 123_456)
        );
        assert_eq!(
            leading_digits(u64::from_le_bytes(*b"98765432")),
            (8, 98_765_432)
        );
        assert_eq!(leading_digits(u64::from_le_bytes(*b"x1234567")), (0, 0));
    }

    proptest! {
        #[test]
        fn the_eight_byte_path_agrees_with_the_digit_path(
            tok in proptest::collection::vec(
                proptest::sample::select(b"0123456789.-+eE \t\x80/:".to_vec()),
                0..24,
            ),
        ) {
            prop_assert_eq!(bits(fast_prefix(&tok)), bits(fast_prefix_by_digit(&tok)));
        }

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
