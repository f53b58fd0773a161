//! Euler angle unwrapping.
//!
//! Real files jump between +179 and -179 degrees when a rotation crosses the wrap point
//! (Bandai and ACCAD takes do it hundreds of times). A jump of 358 degrees between two frames
//! that are really 2 degrees apart wrecks every distance measure, so every rotation curve is
//! stored made continuous by this rule:
//!
//! 1. Walking forward from frame 1, add the multiple of 360 to each value that brings it
//!    within 180 degrees of the (already unwrapped) previous value.
//! 2. Shift the whole curve by the one multiple of 360 that puts its mean in (-180, 180].
//!
//! Every stored value equals the file's value modulo 360, so exporting the stored curves
//! writes an equivalent BVH; unwrapping an unwrapped curve changes nothing.

/// Unwraps one rotation curve in degrees, in place, by the rule above.
pub fn unwrap_degrees(curve: &mut [f32]) {
    if curve.is_empty() {
        return;
    }
    // Fast path, and the common case: no step of 180 degrees or more, and the mean already
    // in range, so nothing changes (`round` of a ratio under one half is 0).
    let smooth = curve
        .windows(2)
        .all(|w| (f64::from(w[0]) - f64::from(w[1])).abs() < 180.0);
    if smooth {
        let mean = curve.iter().map(|&v| f64::from(v)).sum::<f64>() / curve.len() as f64;
        if 360.0 * ((mean - 180.0) / 360.0).ceil() == 0.0 {
            return;
        }
    }
    let mut prev = f64::from(curve[0]);
    let mut values: Vec<f64> = Vec::with_capacity(curve.len());
    values.push(prev);
    for &v in &curve[1..] {
        let v = f64::from(v);
        let k = ((prev - v) / 360.0).round();
        let u = v + 360.0 * k;
        values.push(u);
        prev = u;
    }
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    let shift = 360.0 * ((mean - 180.0) / 360.0).ceil();
    for (dst, v) in curve.iter_mut().zip(values) {
        *dst = (v - shift) as f32;
    }
}

/// Reduces an angle in degrees to (-180, 180].
pub fn wrap_degrees(v: f64) -> f64 {
    let r = v - 360.0 * ((v - 180.0) / 360.0).ceil();
    if r <= -180.0 { r + 360.0 } else { r }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn removes_jumps_and_centres_the_mean() {
        let mut c = vec![170.0, 179.0, -179.0, -170.0, -160.0];
        unwrap_degrees(&mut c);
        for w in c.windows(2) {
            assert!((w[1] - w[0]).abs() <= 180.0);
        }
        // Continuous values around 180 keep a mean in (-180, 180].
        let mean: f32 = c.iter().sum::<f32>() / c.len() as f32;
        assert!(mean > -180.0 && mean <= 180.0, "{c:?}");
        assert!((c[2] - 181.0).abs() < 1e-4 || (c[2] + 179.0).abs() < 1e-4);
    }

    #[test]
    fn values_equal_the_input_modulo_360() {
        let input = [350.0f32, -5.0, 720.5, 12.0, -700.0];
        let mut c = input.to_vec();
        unwrap_degrees(&mut c);
        for (a, b) in input.iter().zip(&c) {
            let d = wrap_degrees(f64::from(a - b));
            assert!(d.abs() < 1e-3, "{a} vs {b}");
        }
    }

    #[test]
    fn idempotent() {
        let mut c = vec![100.0, 179.0, -179.0, -100.0, 10.0, 200.0];
        unwrap_degrees(&mut c);
        let once = c.clone();
        unwrap_degrees(&mut c);
        assert_eq!(once, c);
    }

    #[test]
    fn mean_shift_uses_whole_turns() {
        let mut c = vec![900.0, 905.0, 910.0];
        unwrap_degrees(&mut c);
        assert_eq!(c, vec![-180.0, -175.0, -170.0]);
        let mut c = vec![-181.0, -181.0];
        unwrap_degrees(&mut c);
        assert_eq!(c, vec![179.0, 179.0]);
    }

    #[test]
    fn wrap_range() {
        assert_eq!(wrap_degrees(180.0), 180.0);
        assert_eq!(wrap_degrees(-180.0), 180.0);
        assert_eq!(wrap_degrees(540.0), 180.0);
        assert!((wrap_degrees(-190.0) - 170.0).abs() < 1e-12);
    }
}
