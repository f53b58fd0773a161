//! Natural cubic splines through keys: the smooth interpolation of displacement maps and
//! keyed transfer curves.

/// A natural cubic spline (second derivative 0 at both ends) through `(x, y)` keys with
/// strictly increasing `x`. Outside the keys it holds the end values.
#[derive(Debug, Clone, PartialEq)]
pub struct Spline {
    x: Vec<f64>,
    y: Vec<f64>,
    /// Second derivatives at the keys.
    m: Vec<f64>,
}

impl Spline {
    /// The spline through `keys`, or `None` unless there are two or more keys with strictly
    /// increasing, finite `x` and finite `y`.
    pub fn new(keys: &[(f64, f64)]) -> Option<Spline> {
        let n = keys.len();
        let finite = keys.iter().all(|(x, y)| x.is_finite() && y.is_finite());
        if n < 2 || !finite || keys.windows(2).any(|w| w[1].0 <= w[0].0) {
            return None;
        }
        let x: Vec<f64> = keys.iter().map(|k| k.0).collect();
        let y: Vec<f64> = keys.iter().map(|k| k.1).collect();
        // Tridiagonal system for the inner second derivatives (Thomas algorithm).
        let mut m = vec![0.0; n];
        let mut c = vec![0.0; n];
        let mut d = vec![0.0; n];
        for i in 1..n - 1 {
            let (h0, h1) = (x[i] - x[i - 1], x[i + 1] - x[i]);
            let rhs = 6.0 * ((y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0);
            let diag = 2.0 * (h0 + h1) - h0 * c[i - 1];
            c[i] = h1 / diag;
            d[i] = (rhs - h0 * d[i - 1]) / diag;
        }
        for i in (1..n - 1).rev() {
            m[i] = d[i] - c[i] * m[i + 1];
        }
        Some(Spline { x, y, m })
    }

    /// The spline's value at `t`.
    pub fn at(&self, t: f64) -> f64 {
        let n = self.x.len();
        if t <= self.x[0] {
            return self.y[0];
        }
        if t >= self.x[n - 1] {
            return self.y[n - 1];
        }
        let i = self.x.partition_point(|&v| v <= t) - 1;
        let h = self.x[i + 1] - self.x[i];
        let (a, b) = ((self.x[i + 1] - t) / h, (t - self.x[i]) / h);
        a * self.y[i]
            + b * self.y[i + 1]
            + ((a * a * a - a) * self.m[i] + (b * b * b - b) * self.m[i + 1]) * h * h / 6.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passes_through_its_keys_and_reproduces_lines() {
        let keys = [(0.0, 1.0), (2.0, 5.0), (3.0, -1.0), (7.0, 2.0)];
        let s = Spline::new(&keys).unwrap();
        for (x, y) in keys {
            assert!((s.at(x) - y).abs() < 1e-12);
        }
        let line = Spline::new(&[(0.0, 0.0), (1.0, 2.0), (5.0, 10.0)]).unwrap();
        assert!((line.at(3.3) - 6.6).abs() < 1e-12);
        assert_eq!(s.at(-5.0), 1.0);
        assert_eq!(s.at(50.0), 2.0);
    }

    #[test]
    fn refuses_unordered_or_too_few_keys() {
        assert!(Spline::new(&[(0.0, 1.0)]).is_none());
        assert!(Spline::new(&[(1.0, 1.0), (1.0, 2.0)]).is_none());
        assert!(Spline::new(&[(0.0, f64::NAN), (1.0, 2.0)]).is_none());
    }
}
