//! The realistic workload of the product-path benchmark (issue 18): copies of the 56 CMU takes
//! of `../shared/mocap/bvh/cmu-daz-przestr` (43 joints, 120 fps), each with its own variation,
//! written as BVH files for `mocapdb import`.
//!
//! A copy of a take (its first [`DROP_FRAMES`] frames, a T-pose ramp, dropped) gets:
//! - a piecewise-linear speed profile: the take cut into [`SPEED_PIECES`] equal pieces, each
//!   played at its own speed in `0.8..=1.2`, resampled by linear interpolation;
//! - every Euler rotation channel scaled about its mean by its own factor in `0.9..=1.1`;
//! - Gaussian noise of [`NOISE_DEGREES`] degrees on every rotation value.
//!
//! Values are rounded to six significant digits, as the source files hold them (the writer's
//! shortest round-trip form then prints them as such). Everything is
//! deterministic in the seed, so two runs of the benchmark measure the same files.

use mocapdb::formats::{BvhOptions, read_bvh};
use mocapdb::model::motion::FrameRange;
use mocapdb::{Motion, Result};
use std::path::{Path, PathBuf};

/// Frames dropped at the start of every source take (the T-pose ramp).
pub const DROP_FRAMES: usize = 10;
/// Pieces of a copy's speed profile.
pub const SPEED_PIECES: usize = 4;
/// Standard deviation of the noise added to every rotation value, in degrees.
pub const NOISE_DEGREES: f64 = 0.2;

/// A small deterministic generator (xorshift64*), so the workload does not depend on a crate's
/// stream staying the same across versions.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// A generator from a seed (any value; 0 is remapped).
    pub fn new(seed: u64) -> Rng {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `[lo, hi]`.
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform in `0..n` (`n > 0`).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n.max(1) as u64) as usize
    }

    /// Standard normal (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        let u = self.unit().max(f64::MIN_POSITIVE);
        let v = self.unit();
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
}

/// The source takes: every BVH of `dir`, sorted by name, without their first
/// [`DROP_FRAMES`] frames.
pub fn source_takes(dir: &Path) -> Result<Vec<Motion>> {
    let mut out = Vec::new();
    for path in crate::files_with_ext(dir, "bvh") {
        let m = read_bvh(&path, BvhOptions::default())?.motion;
        if m.frame_count() <= DROP_FRAMES + 1 {
            continue;
        }
        let name = m.name().to_string();
        out.push(m.slice(
            FrameRange {
                start: DROP_FRAMES,
                end: m.frame_count(),
            },
            name,
        )?);
    }
    Ok(out)
}

/// One varied copy of `src`, named `name` (see the module docs).
pub fn variant(src: &Motion, name: &str, rng: &mut Rng) -> Result<Motion> {
    let frames = src.frame_count();
    let skeleton = src.skeleton();
    // Source time of each output frame: pieces of equal source length, each at its own speed.
    let piece = (frames - 1) as f64 / SPEED_PIECES as f64;
    let speeds: Vec<f64> = (0..SPEED_PIECES).map(|_| rng.range(0.8, 1.2)).collect();
    let mut times = Vec::with_capacity(frames * 5 / 4);
    let mut t = 0.0;
    while t <= (frames - 1) as f64 {
        times.push(t);
        let k = ((t / piece) as usize).min(SPEED_PIECES - 1);
        t += speeds[k];
    }
    let out_frames = times.len();
    let channels = skeleton.channel_count();
    let mut curves = Vec::with_capacity(channels * out_frames);
    for (c, ch) in skeleton.channels().iter().enumerate() {
        let curve = src.curve(c);
        let rotation = ch.kind.is_rotation();
        let mean = curve.iter().map(|&v| f64::from(v)).sum::<f64>() / frames as f64;
        let factor = if rotation { rng.range(0.9, 1.1) } else { 1.0 };
        for &t in &times {
            let i = t.floor() as usize;
            let j = (i + 1).min(frames - 1);
            let f = t - i as f64;
            let v = f64::from(curve[i]) * (1.0 - f) + f64::from(curve[j]) * f;
            let v = if rotation {
                mean + (v - mean) * factor + NOISE_DEGREES * rng.normal()
            } else {
                v
            };
            curves.push(round6(v) as f32);
        }
    }
    Motion::new(name, skeleton.clone(), src.frame_time(), out_frames, curves)
}

/// `v` rounded to six significant digits, as `%g` writes it.
fn round6(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let digits = 5 - v.abs().log10().floor() as i32;
    let scale = 10f64.powi(digits);
    (v * scale).round() / scale
}

/// The files of one workload, in import order, and their frames.
#[derive(Debug, Clone)]
pub struct Written {
    /// BVH files, named `<take>_v<copy>.bvh`.
    pub files: Vec<PathBuf>,
    /// Frames over all files.
    pub frames: usize,
}

/// Copies of `sources`, round-robin over the takes, until `target_frames` frames; written in
/// parallel into `dir` (which must exist). Copy `k` of take `t` draws from the seed
/// `seed ^ (k * takes + t)`, so a larger workload starts with the smaller one's files.
pub fn write_workload(
    sources: &[Motion],
    dir: &Path,
    target_frames: usize,
    seed: u64,
) -> Result<Written> {
    use rayon::prelude::*;
    // Plan first (frame counts depend on the speeds drawn), then write in parallel.
    let mut plan = Vec::new();
    let mut frames = 0;
    let mut k = 0usize;
    while frames < target_frames && !sources.is_empty() {
        for (t, src) in sources.iter().enumerate() {
            if frames >= target_frames {
                break;
            }
            let id = (k * sources.len() + t) as u64;
            let name = format!("{}_v{k:04}", src.name());
            let m = variant(src, &name, &mut Rng::new(seed ^ id))?;
            frames += m.frame_count();
            plan.push((t, id, name));
        }
        k += 1;
    }
    let files: Vec<PathBuf> = plan
        .par_iter()
        .map(|(t, id, name)| {
            let m = variant(&sources[*t], name, &mut Rng::new(seed ^ id))?;
            let path = dir.join(format!("{name}.bvh"));
            std::fs::write(&path, mocapdb::formats::to_bvh_string(&m)).map_err(|source| {
                mocapdb::Error::Io {
                    path: path.clone(),
                    source,
                }
            })?;
            Ok(path)
        })
        .collect::<Result<_>>()?;
    Ok(Written { files, frames })
}

/// `count` query clips: a length of 60, 120 or 240 frames at a random position of a random
/// motion of at least 600 frames, among `motions` (name, frames).
pub fn queries(motions: &[(String, usize)], count: usize, seed: u64) -> Vec<(String, FrameRange)> {
    let long: Vec<&(String, usize)> = motions.iter().filter(|(_, f)| *f >= 600).collect();
    let mut rng = Rng::new(seed);
    (0..count)
        .filter_map(|_| {
            let (name, frames) = long.get(rng.below(long.len()))?;
            let len = [60, 120, 240][rng.below(3)];
            let start = rng.below(frames - len + 1);
            Some((
                name.clone(),
                FrameRange {
                    start,
                    end: start + len,
                },
            ))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round6_keeps_six_significant_digits() {
        assert_eq!(round6(49.98953), 49.9895);
        assert_eq!(round6(-0.002403191), -0.00240319);
        assert_eq!(round6(-171.2624), -171.262);
        assert_eq!(round6(0.0), 0.0);
    }

    #[test]
    fn a_variant_is_deterministic_and_varies_speed_and_amplitude() {
        let take = mocapdb::synthetic::generate(&mocapdb::synthetic::Config {
            seconds: 4.0,
            fps: 120.0,
            ..Default::default()
        });
        let a = variant(&take.motion, "a", &mut Rng::new(7)).unwrap();
        let b = variant(&take.motion, "a", &mut Rng::new(7)).unwrap();
        assert_eq!(a, b, "same seed, same copy");
        let c = variant(&take.motion, "a", &mut Rng::new(8)).unwrap();
        assert_ne!(a, c);
        let n = take.motion.frame_count() as f64;
        for m in [&a, &c] {
            let ratio = m.frame_count() as f64 / n;
            assert!((0.8..=1.26).contains(&ratio), "speeds 0.8-1.2: {ratio}");
        }
        // Six significant digits survive the writer's shortest form: the text reads back
        // to the same values.
        let text = mocapdb::formats::to_bvh_string(&a);
        let back = mocapdb::formats::parse_bvh(text.as_bytes(), "a", "a.bvh", Default::default())
            .unwrap()
            .motion;
        assert_eq!(back, a);
    }
}
