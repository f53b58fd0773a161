//! Linear and non-linear filters over one channel curve: Gaussian smoothing, median,
//! moving average and a windowed-sinc low-pass.
//!
//! Each filter returns the filtered values of the frames `range` only, but reads the frames
//! around the range too (clamped at the motion's ends), so the filter does not see an edge at
//! the range boundary that the motion does not have.

use crate::model::motion::FrameRange;

/// The value at frame `t` of `curve`, the end frames repeated outside it.
fn at(curve: &[f32], t: isize) -> f64 {
    let last = curve.len().saturating_sub(1) as isize;
    f64::from(curve[t.clamp(0, last) as usize])
}

/// Convolves the frames of `range` with a symmetric kernel `h[0..=m]` (`h[k]` weighs the
/// frames `t - k` and `t + k`).
fn convolve(curve: &[f32], range: FrameRange, h: &[f64]) -> Vec<f64> {
    (range.start..range.end)
        .map(|t| {
            let t = t as isize;
            let mut acc = h[0] * at(curve, t);
            for (k, &w) in h.iter().enumerate().skip(1) {
                let k = k as isize;
                acc += w * (at(curve, t - k) + at(curve, t + k));
            }
            acc
        })
        .collect()
}

/// Normalises a half kernel so that the full symmetric kernel sums to 1 (unit gain at DC:
/// a constant curve stays where it is).
fn normalised(mut h: Vec<f64>) -> Vec<f64> {
    let sum: f64 = h[0] + 2.0 * h[1..].iter().sum::<f64>();
    for w in &mut h {
        *w /= sum;
    }
    h
}

/// Gaussian smoothing with standard deviation `sigma` frames (kernel cut at 3 sigma).
pub fn gaussian(curve: &[f32], range: FrameRange, sigma: f64) -> Vec<f64> {
    let m = (3.0 * sigma).ceil().max(1.0) as usize;
    let h = (0..=m)
        .map(|k| (-(k as f64).powi(2) / (2.0 * sigma * sigma)).exp())
        .collect();
    convolve(curve, range, &normalised(h))
}

/// Centred moving average over `width` frames (an even width leans one frame forward).
pub fn moving_average(curve: &[f32], range: FrameRange, width: usize) -> Vec<f64> {
    window_map(curve, range, width, |w| {
        w.iter().sum::<f64>() / w.len() as f64
    })
}

/// Centred running median over `width` frames: removes spikes, keeps steps.
pub fn median(curve: &[f32], range: FrameRange, width: usize) -> Vec<f64> {
    window_map(curve, range, width, |w| crate::features::median(w.to_vec()))
}

fn window_map(
    curve: &[f32],
    range: FrameRange,
    width: usize,
    f: impl Fn(&[f64]) -> f64,
) -> Vec<f64> {
    let width = width.max(1) as isize;
    let before = (width - 1) / 2;
    let mut buf = Vec::with_capacity(width as usize);
    (range.start..range.end)
        .map(|t| {
            buf.clear();
            let t = t as isize;
            buf.extend((t - before..t - before + width).map(|u| at(curve, u)));
            f(&buf)
        })
        .collect()
}

/// Zero-phase low-pass: a Hamming-windowed sinc with cutoff `cutoff_hz` at `fps` frames per
/// second, normalised to unit DC gain. The caller checks `cutoff_hz < fps / 2`.
pub fn low_pass(curve: &[f32], range: FrameRange, cutoff_hz: f64, fps: f64) -> Vec<f64> {
    let fc = cutoff_hz / fps; // cycles per frame, < 0.5
    // Transition width ~ 3.3 / (2m+1) cycles per frame for a Hamming window: a half-length
    // of 2 / fc frames keeps it well under the cutoff.
    let m = ((2.0 / fc).ceil() as usize).clamp(4, 256);
    let h = (0..=m)
        .map(|k| {
            let x = k as f64;
            let sinc = if k == 0 {
                2.0 * fc
            } else {
                (2.0 * std::f64::consts::PI * fc * x).sin() / (std::f64::consts::PI * x)
            };
            let window = 0.54 + 0.46 * (std::f64::consts::PI * x / (m as f64 + 1.0)).cos();
            sinc * window
        })
        .collect();
    convolve(curve, range, &normalised(h))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all(n: usize) -> FrameRange {
        FrameRange { start: 0, end: n }
    }

    #[test]
    fn filters_keep_constants_and_lines_inside() {
        // The low-pass reads 12 frames either side: keep them on the line.
        let c: Vec<f32> = (0..80).map(|t| 3.0 + 0.5 * t as f32).collect();
        let r = FrameRange { start: 20, end: 50 };
        for out in [
            gaussian(&c, r, 2.0),
            moving_average(&c, r, 5),
            median(&c, r, 5),
            low_pass(&c, r, 5.0, 30.0),
        ] {
            for (k, v) in out.iter().enumerate() {
                let want = f64::from(c[20 + k]);
                assert!((v - want).abs() < 1e-3, "{v} vs {want}");
            }
        }
    }

    #[test]
    fn median_removes_a_spike_and_smoothing_spreads_it() {
        let mut c = vec![0.0f32; 21];
        c[10] = 100.0;
        assert!(median(&c, all(21), 3).iter().all(|&v| v == 0.0));
        let g = gaussian(&c, all(21), 1.0);
        // A unit-area Gaussian of sigma 1 peaks at 1/sqrt(2 pi) ~ 0.399.
        assert!((g[10] - 39.9).abs() < 0.5, "{}", g[10]);
        assert!((g.iter().sum::<f64>() - 100.0).abs() < 1e-6);
    }

    #[test]
    fn low_pass_removes_high_frequencies_and_keeps_low_ones() {
        let fps = 120.0;
        let wave = |hz: f64| -> Vec<f32> {
            (0..600)
                .map(|t| (2.0 * std::f64::consts::PI * hz * t as f64 / fps).sin() as f32)
                .collect()
        };
        let mid = FrameRange {
            start: 200,
            end: 400,
        };
        let amp = |v: &[f64]| v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        assert!(amp(&low_pass(&wave(1.0), mid, 6.0, fps)) > 0.97);
        assert!(amp(&low_pass(&wave(30.0), mid, 6.0, fps)) < 0.02);
    }
}
