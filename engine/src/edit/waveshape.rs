//! Motion waveshaping (Bruderlin & Williams 1995): a transfer function applied to a channel's
//! values. The values of the range are first normalised to `x` in [-1, 1] about the middle of
//! their extent (`x = (v - mid) / half`, `mid` and `half` the centre and half-width of the
//! range's min..max), shaped to `y = f(x)`, and mapped back (`v' = mid + half * y`).

use super::spline::Spline;

/// A shaping function `f` on normalised values.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// `f(x) = g x`: every swing about the middle scaled by `g` (`g > 1` exaggerates).
    Gain(f64),
    /// `f(x) = x + a (x - x^3)`, `-1 <= a <= 0.5`: keeps the extremes `-1, 0, 1` and is
    /// monotone; `a > 0` pushes values out towards the extremes (a snappier, held swing),
    /// `a < 0` pulls them in towards the middle.
    Cubic(f64),
    /// A natural cubic spline through `(x, y)` keys (keys should span -1..1; values outside
    /// the keys take the end keys' `y`).
    Keys(Spline),
}

impl Shape {
    /// `f(x)`.
    pub fn apply(&self, x: f64) -> f64 {
        match self {
            Shape::Gain(g) => g * x,
            Shape::Cubic(a) => x + a * (x - x * x * x),
            Shape::Keys(s) => s.at(x),
        }
    }
}

/// The shaped values of `values`.
pub fn shape(values: &[f32], f: &Shape) -> Vec<f64> {
    let (lo, hi) = values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(f64::from(v)), b.max(f64::from(v)))
        });
    let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
    values
        .iter()
        .map(|&v| {
            let v = f64::from(v);
            if half < 1e-9 {
                v
            } else {
                mid + half * f.apply((v - mid) / half)
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gain_scales_about_the_middle_and_cubic_keeps_the_extremes() {
        let v = [0.0f32, 10.0, 20.0, 5.0];
        assert_eq!(shape(&v, &Shape::Gain(2.0)), vec![-10.0, 10.0, 30.0, 0.0]);
        let c = shape(&v, &Shape::Cubic(0.5));
        assert_eq!((c[0], c[1], c[2]), (0.0, 10.0, 20.0));
        assert!(c[3] < 5.0, "pushed out towards the low extreme: {}", c[3]);
        let keys = Spline::new(&[(-1.0, -1.0), (1.0, 1.0)]).unwrap();
        assert_eq!(shape(&v, &Shape::Keys(keys)), vec![0.0, 10.0, 20.0, 5.0]);
    }
}
