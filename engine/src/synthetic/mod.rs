//! A deterministic generator of long, labelled motion-capture takes.
//!
//! [`generate`] strings action instances (walk, run, jump, kick, punch, wave, idle) together
//! on a CMU-like skeleton. Every instance varies in speed (duration x0.8-1.25), amplitude
//! (x0.85-1.15), start phase and noise (two slow sinusoids of about half a degree plus a
//! little white noise per channel), and is joined to the next by a 0.3 s smoothstep
//! transition in which the heading may turn. The take comes with **ground-truth labels**: the
//! half-open frame range of every instance (transitions are unlabelled). The same
//! configuration always gives the same take, bit for bit.

mod actions;
mod rng;
mod skeleton;

pub use actions::Action;
pub use rng::Rng;
pub use skeleton::skeleton;

use crate::model::motion::{FrameRange, Motion};
use crate::model::skeleton::{Axis, ChannelKind, Skeleton};
use serde::Serialize;
use std::f64::consts::TAU;

/// Generator settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    /// Length of the take in seconds (the last instance may end a little later).
    pub seconds: f64,
    /// Random seed.
    pub seed: u64,
    /// Frames per second.
    pub fps: f64,
    /// Actions to draw from (all of them if empty).
    pub actions: Vec<Action>,
    /// Noise level factor (1 = default, 0 = none).
    pub noise: f64,
    /// Motion name.
    pub name: String,
}

impl Default for Config {
    fn default() -> Config {
        Config {
            seconds: 60.0,
            seed: 1,
            fps: 120.0,
            actions: Vec::new(),
            noise: 1.0,
            name: "synthetic".into(),
        }
    }
}

/// One labelled action instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Label {
    /// What happens.
    pub action: Action,
    /// First frame of the instance.
    pub start: usize,
    /// One past its last frame.
    pub end: usize,
}

impl Label {
    /// The label's frame range.
    pub fn range(&self) -> FrameRange {
        FrameRange {
            start: self.start,
            end: self.end,
        }
    }
}

/// A generated take and its labels.
#[derive(Debug, Clone, PartialEq)]
pub struct Take {
    /// The motion.
    pub motion: Motion,
    /// Every action instance, in time order.
    pub labels: Vec<Label>,
}

struct Channels {
    index: Vec<(String, char, usize)>,
    count: usize,
}

impl Channels {
    fn new(s: &Skeleton) -> Channels {
        let index = s
            .channels()
            .iter()
            .enumerate()
            .filter_map(|(i, c)| match c.kind {
                ChannelKind::Rotation(a) => Some((s.joint(c.joint).name.clone(), a.letter(), i)),
                ChannelKind::Position(_) => None,
            })
            .collect();
        Channels {
            index,
            count: s.channel_count(),
        }
    }

    fn find(&self, joint: &str, axis: char) -> Option<usize> {
        self.index
            .iter()
            .find(|(j, a, _)| j == joint && *a == axis)
            .map(|x| x.2)
    }
}

struct Noise {
    // Per channel: (amplitude, frequency Hz, phase) x 2, and white-noise amplitude.
    params: Vec<[(f64, f64, f64); 2]>,
    white: f64,
}

impl Noise {
    fn new(rng: &mut Rng, channels: usize, level: f64) -> Noise {
        let params = (0..channels)
            .map(|_| {
                [0, 1].map(|_| {
                    (
                        level * rng.range(0.2, 0.6),
                        rng.range(0.2, 1.5),
                        rng.range(0.0, TAU),
                    )
                })
            })
            .collect();
        Noise {
            params,
            white: 0.05 * level,
        }
    }

    fn at(&self, c: usize, t: f64, rng: &mut Rng) -> f64 {
        let p = &self.params[c];
        p.iter()
            .map(|(a, f, ph)| a * (TAU * f * t + ph).sin())
            .sum::<f64>()
            + self.white * rng.normal()
    }
}

/// Generates a take.
///
/// ```
/// use mocapdb::synthetic::{generate, Config};
/// let take = generate(&Config { seconds: 10.0, seed: 3, ..Default::default() });
/// assert!(take.motion.frame_count() >= 1200);
/// assert!(!take.labels.is_empty());
/// assert_eq!(take, generate(&Config { seconds: 10.0, seed: 3, ..Default::default() }));
/// ```
pub fn generate(config: &Config) -> Take {
    let skeleton = skeleton();
    let ch = Channels::new(&skeleton);
    let mut rng = Rng::new(config.seed);
    let fps = if config.fps.is_finite() && config.fps > 0.0 {
        config.fps
    } else {
        120.0
    };
    let dt = 1.0 / fps;
    let pool: Vec<Action> = if config.actions.is_empty() {
        Action::ALL.to_vec()
    } else {
        config.actions.clone()
    };
    let noise = Noise::new(&mut rng, ch.count, config.noise.max(0.0));
    let target = (config.seconds.max(0.0) * fps).ceil() as usize;
    let mut rows: Vec<Vec<f64>> = Vec::with_capacity(target + 1);
    let mut labels = Vec::new();
    let mut root = [0.0f64, 0.0]; // x, z
    let mut heading = 0.0f64;
    let mut bag: Vec<Action> = Vec::new();
    while rows.len() < target.max(1) {
        if bag.is_empty() {
            bag = pool.clone();
            // Fisher-Yates, so every action appears once per round in a random order.
            for i in (1..bag.len()).rev() {
                bag.swap(i, rng.below(i + 1));
            }
        }
        let Some(action) = bag.pop() else { break };
        let duration = action.base_seconds() * rng.range(0.8, 1.25);
        let amp = rng.range(0.85, 1.15);
        let frames = (duration * fps).round().max(2.0) as usize;
        let mut instance: Vec<Vec<f64>> = Vec::with_capacity(frames);
        for f in 0..frames {
            let u = f as f64 / frames as f64;
            let p = actions::pose(action, u, amp, duration);
            let mut row = vec![0.0; ch.count];
            for (joint, axis, v) in &p.angles {
                if let Some(c) = ch.find(joint, *axis) {
                    row[c] = *v;
                }
            }
            root[0] += p.speed * dt * heading.to_radians().sin();
            root[1] += p.speed * dt * heading.to_radians().cos();
            row[0] = root[0];
            row[1] = skeleton::HIP_HEIGHT + p.lift;
            row[2] = root[1];
            if let Some(c) = ch.find("Hips", Axis::Y.letter()) {
                row[c] = heading;
            }
            instance.push(row);
        }
        if let (Some(prev), Some(next)) = (rows.last().cloned(), instance.first().cloned()) {
            let turn = if rng.unit() < 0.5 {
                rng.range(-90.0, 90.0)
            } else {
                0.0
            };
            let n = (0.3 * fps).round().max(1.0) as usize;
            let hy = ch.find("Hips", 'Y');
            for k in 1..=n {
                let x = k as f64 / (n + 1) as f64;
                let s = x * x * (3.0 - 2.0 * x);
                let mut row: Vec<f64> = prev
                    .iter()
                    .zip(&next)
                    .map(|(a, b)| a + (b - a) * s)
                    .collect();
                row[0] = prev[0];
                row[2] = prev[2];
                if let Some(c) = hy {
                    row[c] = heading + turn * s;
                }
                rows.push(row);
            }
            heading += turn;
            // The instance was generated at the old heading: turn it about its first frame.
            let (sin, cos) = turn.to_radians().sin_cos();
            let (x0, z0) = (next[0], next[2]);
            for row in &mut instance {
                let (dx, dz) = (row[0] - x0, row[2] - z0);
                row[0] = prev[0] + cos * dx + sin * dz;
                row[2] = prev[2] - sin * dx + cos * dz;
                if let Some(c) = hy {
                    row[c] += turn;
                }
            }
            if let Some(last) = instance.last() {
                root = [last[0], last[2]];
            }
        }
        let start = rows.len();
        rows.extend(instance);
        labels.push(Label {
            action,
            start,
            end: rows.len(),
        });
    }
    let mut values = Vec::with_capacity(rows.len() * ch.count);
    for (f, row) in rows.iter().enumerate() {
        let t = f as f64 * dt;
        for (c, v) in row.iter().enumerate() {
            let n = if c < 3 { 0.0 } else { noise.at(c, t, &mut rng) };
            values.push((v + n) as f32);
        }
    }
    // Every value is finite and the row width equals the channel count by construction.
    #[allow(clippy::expect_used)]
    let motion = Motion::from_frame_major(config.name.clone(), skeleton, dt, &values)
        .expect("generated curves fit the generated skeleton");
    Take { motion, labels }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deterministic_and_labelled() {
        let c = Config {
            seconds: 30.0,
            seed: 11,
            ..Default::default()
        };
        let a = generate(&c);
        let b = generate(&c);
        assert_eq!(a, b);
        assert!(a.motion.frame_count() as f64 >= 30.0 * 120.0);
        for w in a.labels.windows(2) {
            assert!(w[0].end <= w[1].start, "labels overlap");
        }
        let last = a.labels.last().unwrap();
        assert!(last.end <= a.motion.frame_count());
        // Every action appears in 30 s (each round of 7 lasts about 13 s).
        for action in Action::ALL {
            assert!(
                a.labels.iter().any(|l| l.action == action),
                "{action} missing"
            );
        }
        let other = generate(&Config { seed: 12, ..c });
        assert_ne!(a.motion, other.motion);
    }

    #[test]
    fn instances_of_one_action_differ() {
        let take = generate(&Config {
            seconds: 60.0,
            seed: 5,
            actions: vec![Action::Kick],
            ..Default::default()
        });
        let lens: Vec<usize> = take.labels.iter().map(|l| l.end - l.start).collect();
        assert!(lens.len() > 5);
        assert!(lens.iter().any(|&l| l != lens[0]), "speeds vary: {lens:?}");
    }
}
