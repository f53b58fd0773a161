//! Fast, exact decimal parsing for the MOTION section.
//!
//! Most mocap values have at most seven significant digits and a small exponent; for those
//! the mantissa and the power of ten are both exact `f32`s, so one IEEE multiply or divide
//! gives the correctly rounded result (Clinger's fast path). Everything else falls back to the
//! standard library's correctly rounded parser, so the result is always the same as
//! `str::parse::<f32>`.

const POW10: [f32; 11] = [1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10];

/// Parses one token as `f32`, or `None` if it is not a number.
pub fn parse_f32(tok: &[u8]) -> Option<f32> {
    fast_path(tok).or_else(|| std::str::from_utf8(tok).ok()?.parse::<f32>().ok())
}

fn fast_path(tok: &[u8]) -> Option<f32> {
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
    let mut mantissa: u32 = 0;
    let mut digits = 0usize;
    let mut frac = 0i32;
    let mut seen_dot = false;
    while i < tok.len() {
        let b = tok[i];
        if b.is_ascii_digit() {
            mantissa = mantissa.checked_mul(10)?.checked_add(u32::from(b - b'0'))?;
            if mantissa >= 1 << 24 {
                return None;
            }
            digits += 1;
            if seen_dot {
                frac += 1;
            }
        } else if b == b'.' && !seen_dot {
            seen_dot = true;
        } else {
            break;
        }
        i += 1;
    }
    if digits == 0 {
        return None;
    }
    let mut exp: i32 = 0;
    if i < tok.len() {
        if tok[i] != b'e' && tok[i] != b'E' {
            return None;
        }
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
        if i == start || i != tok.len() {
            return None;
        }
        if eneg {
            exp = -exp;
        }
    }
    let e = exp - frac;
    let m = mantissa as f32;
    let v = if e >= 0 {
        m * *POW10.get(e as usize)?
    } else {
        m / *POW10.get((-e) as usize)?
    };
    Some(if neg { -v } else { v })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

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
            assert_eq!(
                parse_f32(s.as_bytes()).map(f32::to_bits),
                s.parse::<f32>().ok().map(f32::to_bits),
                "{s}"
            );
        }
        assert_eq!(parse_f32(b"abc"), None);
        assert_eq!(parse_f32(b"1.2.3"), None);
        assert_eq!(parse_f32(b"-"), None);
        assert_eq!(parse_f32(b"1e"), None);
        assert!(parse_f32(b"1e999").is_some_and(f32::is_infinite));
    }

    proptest! {
        #[test]
        fn agrees_with_std(v in proptest::num::f32::ANY, prec in 0usize..9) {
            prop_assume!(v.is_finite());
            for s in [format!("{v}"), format!("{v:.prec$}"), format!("{v:e}")] {
                let ours = parse_f32(s.as_bytes()).map(f32::to_bits);
                let std = s.parse::<f32>().ok().map(f32::to_bits);
                prop_assert_eq!(ours, std, "{}", s);
            }
        }
    }
}
