//! Multiresolution filtering (Bruderlin & Williams 1995, "Motion Signal Processing"): a curve
//! is split into frequency bands, each band is scaled by its own gain, and the bands are
//! added back.
//!
//! The bands come from an "a trous" pyramid, which keeps every band at full length instead of
//! decimating (B&W's Gaussian pyramid halves the length per level; without decimation no
//! frame count needs to be a power of two): `G_0 = x`, `G_{k+1} = G_k * h_k` with the B3
//! spline kernel `h = [1, 4, 6, 4, 1] / 16` dilated by `2^k`, and band `B_k = G_k - G_{k+1}`.
//! Then `x = B_0 + B_1 + ... + B_{K-1} + G_K` exactly, and the result is
//! `x' = g_0 B_0 + ... + g_{K-1} B_{K-1} + G_K`: band 0 holds the finest detail (jitter),
//! higher bands ever slower movement, `G_K` the overall trend, never scaled.

use crate::model::motion::FrameRange;

const B3: [f64; 3] = [6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0];

/// The frames `range` of `curve` with band `k` scaled by `gains[k]` (band 0 finest).
pub fn band_gains(curve: &[f32], range: FrameRange, gains: &[f64]) -> Vec<f64> {
    let levels = gains.len();
    // Reach of the deepest smoothing: sum over levels of 2 * 2^k frames.
    let reach = (0..levels).map(|k| 2usize << k).sum::<usize>();
    let lo = range.start.saturating_sub(reach);
    let hi = (range.end + reach).min(curve.len());
    let mut g: Vec<f64> = curve[lo..hi].iter().map(|&v| f64::from(v)).collect();
    let mut out = vec![0.0; g.len()];
    for (k, &gain) in gains.iter().enumerate() {
        let next = smooth(&g, 1 << k);
        for ((o, a), b) in out.iter_mut().zip(&g).zip(&next) {
            *o += gain * (a - b);
        }
        g = next;
    }
    for (o, r) in out.iter_mut().zip(&g) {
        *o += r;
    }
    out[range.start - lo..range.end - lo].to_vec()
}

/// One level of the pyramid: the B3 kernel with holes of `step` frames, ends clamped.
fn smooth(x: &[f64], step: usize) -> Vec<f64> {
    let last = x.len() as isize - 1;
    let get = |t: isize| x[t.clamp(0, last) as usize];
    (0..x.len() as isize)
        .map(|t| {
            let s = step as isize;
            B3[0] * get(t)
                + B3[1] * (get(t - s) + get(t + s))
                + B3[2] * (get(t - 2 * s) + get(t + 2 * s))
        })
        .collect()
}

/// The largest useful number of bands for a range of `len` frames: the deepest level's
/// kernel (`4 * 2^(K-1)` frames wide) should fit in the range.
pub fn max_bands(len: usize) -> usize {
    let mut k = 1;
    while (4usize << k) <= len && k < 8 {
        k += 1;
    }
    k
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_gains_reconstruct_the_curve_exactly() {
        let c: Vec<f32> = (0..120).map(|t| ((t as f32) * 0.2).sin() * 30.0).collect();
        let r = FrameRange {
            start: 20,
            end: 100,
        };
        let out = band_gains(&c, r, &[1.0, 1.0, 1.0, 1.0]);
        for (k, v) in out.iter().enumerate() {
            assert!((v - f64::from(c[20 + k])).abs() < 1e-4);
        }
    }

    #[test]
    fn zero_fine_gain_removes_jitter_and_keeps_the_slow_swing() {
        let c: Vec<f32> = (0..200)
            .map(|t| {
                let t = t as f32;
                20.0 * (t * 0.05).sin()
                    + if (t as usize).is_multiple_of(2) {
                        1.0
                    } else {
                        -1.0
                    }
            })
            .collect();
        let r = FrameRange {
            start: 50,
            end: 150,
        };
        let out = band_gains(&c, r, &[0.0, 1.0, 1.0]);
        for (k, v) in out.iter().enumerate() {
            let slow = 20.0 * ((50 + k) as f64 * 0.05).sin();
            assert!((v - slow).abs() < 0.5, "frame {k}: {v} vs {slow}");
        }
    }
}
