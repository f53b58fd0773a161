//! The curves a sheet plots under its figures: which ones, and their values at a row's times.
//!
//! Euler channels make poor default plots: near gimbal configurations two channels of a joint
//! swing by half a turn in opposite directions while the joint barely moves, and unwrapped
//! curves can drift by several turns (a Bandai `Spine.Yrotation` spans 748 .. -776 degrees).
//! So the default curves are chosen and drawn in rotation space: the joints whose local
//! rotation moves most over the reference clip, each plotted as its rotation (in degrees)
//! about its main axis of motion, relative to the clip's mean rotation. Channels the user
//! names are plotted as they are stored, wrapped into the one turn around the reference
//! clip's circular mean, so a drift of whole turns never stretches the axis.

use super::sheet::Row;
use crate::error::Result;
use crate::model::kinematics::local_transform;
use crate::model::motion::Motion;
use crate::model::rotation::{Mat3, Quat, Vec3, from_quat, mul, to_quat, transpose};

/// One plotted curve.
#[derive(Debug, Clone, PartialEq)]
pub enum Curve {
    /// A stored channel, wrapped into `[centre - 180, centre + 180)` for rotations.
    Channel {
        /// The channel's name (`Joint.Xrotation`).
        name: String,
        /// The centre of the turn rotations are wrapped into; `None` for positions.
        centre: Option<f64>,
    },
    /// A joint's rotation about `axis` relative to `reference`, in degrees.
    Swing {
        /// The joint's name.
        joint: String,
        /// The reference (mean) local rotation.
        reference: Mat3,
        /// The unit axis (in the reference's frame) the joint mostly turns about.
        axis: Vec3,
    },
}

impl Curve {
    /// The text beside the plot.
    pub fn label(&self) -> String {
        match self {
            Curve::Channel { name, .. } => name.clone(),
            Curve::Swing { joint, .. } => format!("{joint} swing"),
        }
    }

    /// The curve's value at each of the row's times, or `None` if the row's skeleton lacks
    /// the channel or joint.
    pub fn sample(&self, row: &Row) -> Option<Vec<f64>> {
        let s = row.motion.skeleton();
        match self {
            Curve::Channel { name, centre } => {
                let c = (0..s.channel_count()).find(|&c| s.channel_name(c) == *name)?;
                let curve = row.motion.curve(c);
                let values = row.times.iter().map(|&t| value_at(curve, t));
                Some(match centre {
                    Some(centre) => values.map(|v| wrap(v, *centre)).collect(),
                    None => values.collect(),
                })
            }
            Curve::Swing {
                joint,
                reference,
                axis,
            } => {
                let j = s.find_joint(joint)?;
                let at = |f: usize| {
                    let w = relative(&row.motion, j, f, reference);
                    w[0] * axis[0] + w[1] * axis[1] + w[2] * axis[2]
                };
                let last = row.motion.frame_count() - 1;
                Some(
                    row.times
                        .iter()
                        .map(|&t| {
                            let i = (t.floor().max(0.0) as usize).min(last);
                            let a = (t - i as f64).clamp(0.0, 1.0);
                            at(i) * (1.0 - a) + at((i + 1).min(last)) * a
                        })
                        .collect(),
                )
            }
        }
    }
}

fn value_at(curve: &[f32], t: f64) -> f64 {
    let last = curve.len() - 1;
    let i = (t.floor().max(0.0) as usize).min(last);
    let j = (i + 1).min(last);
    let a = (t - i as f64).clamp(0.0, 1.0);
    f64::from(curve[i]) * (1.0 - a) + f64::from(curve[j]) * a
}

/// `v` moved by whole turns into `[centre - 180, centre + 180)`.
pub fn wrap(v: f64, centre: f64) -> f64 {
    centre + (v - centre + 180.0).rem_euclid(360.0) - 180.0
}

/// The circular mean of angles in degrees.
fn circular_mean(values: impl Iterator<Item = f64>) -> f64 {
    let (s, c) = values.fold((0.0, 0.0), |(s, c), v| {
        let r = v.to_radians();
        (s + r.sin(), c + r.cos())
    });
    s.atan2(c).to_degrees()
}

/// The rotation vector (axis times angle in degrees) of `reference^T R(frame)`.
fn relative(motion: &Motion, joint: usize, frame: usize, reference: &Mat3) -> Vec3 {
    relative_to(reference, &local_transform(motion, joint, frame).0)
}

/// The rotation vector of `reference^T r`.
fn relative_to(reference: &Mat3, r: &Mat3) -> Vec3 {
    log(&mul(&transpose(reference), r))
}

fn log(m: &Mat3) -> Vec3 {
    let mut q = to_quat(m);
    if q[0] < 0.0 {
        q = q.map(|v| -v);
    }
    let n = (q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if n < 1e-12 {
        return [0.0; 3];
    }
    let angle = 2.0 * n.atan2(q[0]).to_degrees();
    [q[1] / n * angle, q[2] / n * angle, q[3] / n * angle]
}

/// The normalised sum of quaternions, each turned to the first one's hemisphere: close to
/// the mean rotation when the rotations are near each other, which is what it is used for.
fn mean_rotation(rotations: &[Mat3]) -> Mat3 {
    let first = rotations.first().map_or([1.0, 0.0, 0.0, 0.0], to_quat);
    let mut sum: Quat = [0.0; 4];
    for r in rotations {
        let mut q = to_quat(r);
        if q.iter().zip(&first).map(|(a, b)| a * b).sum::<f64>() < 0.0 {
            q = q.map(|v| -v);
        }
        for k in 0..4 {
            sum[k] += q[k];
        }
    }
    let n = sum.iter().map(|v| v * v).sum::<f64>().sqrt();
    if n < 1e-12 {
        return from_quat(&first);
    }
    from_quat(&sum.map(|v| v / n))
}

/// The main eigenvector of `sum w w^T` (power iteration from the largest diagonal axis).
fn main_axis(vectors: &[Vec3]) -> Vec3 {
    let mut c = [[0.0; 3]; 3];
    for w in vectors {
        for a in 0..3 {
            for b in 0..3 {
                c[a][b] += w[a] * w[b];
            }
        }
    }
    let start = (0..3)
        .max_by(|&a, &b| c[a][a].total_cmp(&c[b][b]))
        .unwrap_or(0);
    let mut v = [0.0; 3];
    v[start] = 1.0;
    for _ in 0..50 {
        let next = [0, 1, 2].map(|a| (0..3).map(|b| c[a][b] * v[b]).sum::<f64>());
        let n = next.iter().map(|x| x * x).sum::<f64>().sqrt();
        if n < 1e-12 {
            break;
        }
        v = next.map(|x| x / n);
    }
    v
}

/// The `keep` joints of the reference row (below the pelvis chain, with rotation channels)
/// whose local rotation moves most over its clip, as [`Curve::Swing`]s; joints moving less
/// than a tenth of the top one's RMS angle are left out.
pub fn moving_joints(reference: &Row, keep: usize) -> Vec<Curve> {
    let m = &reference.motion;
    let s = m.skeleton();
    let chain = s.root_chain();
    let frames: Vec<usize> = (reference.range.start..reference.range.end).collect();
    let scored: Vec<(f64, Curve)> = (0..s.joint_count())
        .filter(|&j| !chain.contains(&j))
        .filter(|&j| s.joint(j).channels.iter().any(|k| k.is_rotation()))
        .map(|j| {
            let rotations: Vec<Mat3> = frames.iter().map(|&f| local_transform(m, j, f).0).collect();
            let reference = mean_rotation(&rotations);
            let w: Vec<Vec3> = rotations
                .iter()
                .map(|r| relative_to(&reference, r))
                .collect();
            let rms = (w
                .iter()
                .map(|v| v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
                .sum::<f64>()
                / w.len().max(1) as f64)
                .sqrt();
            let axis = main_axis(&w);
            let curve = Curve::Swing {
                joint: s.joint(j).name.clone(),
                reference,
                axis,
            };
            (rms, curve)
        })
        .collect();
    strongest(scored, keep, 0.1, true)
}

/// The `keep` curves of highest score, leaving out those under `share` of the top one's (a
/// flat line says nothing) and, if `moving`, those that do not move at all.
fn strongest(mut scored: Vec<(f64, Curve)>, keep: usize, share: f64, moving: bool) -> Vec<Curve> {
    scored.sort_by(|a, b| b.0.total_cmp(&a.0));
    let floor = scored.first().map_or(0.0, |f| f.0 * share);
    scored
        .into_iter()
        .take(keep)
        .filter(|(v, _)| (!moving || *v > 1e-9) && *v >= floor)
        .map(|(_, c)| c)
        .collect()
}

/// The variance of a channel over the reference clip, rotations wrapped first.
fn spread(values: &[f64]) -> f64 {
    let mean = values.iter().sum::<f64>() / values.len().max(1) as f64;
    values.iter().map(|v| (v - mean).powi(2)).sum()
}

/// The stored channels of `channels`, each wrapped around the reference clip's circular
/// mean if a rotation.
fn channel_curve(reference: &Row, channel: usize) -> Curve {
    let m = &reference.motion;
    let s = m.skeleton();
    let r = reference.range;
    let curve = &m.curve(channel)[r.start..r.end];
    let centre = s.channels()[channel]
        .kind
        .is_rotation()
        .then(|| circular_mean(curve.iter().map(|&v| f64::from(v))));
    Curve::Channel {
        name: s.channel_name(channel),
        centre,
    }
}

/// The most varied (over the reference clip, wrapped) of the channels `targets` (groups or
/// globs) select: at most 6, leaving out any under 1% of the top one's variance.
pub fn selected_channels(reference: &Row, targets: &[String]) -> Result<Vec<Curve>> {
    let channels = crate::edit::channels(&reference.motion, targets)?;
    let scored: Vec<(f64, Curve)> = channels
        .into_iter()
        .map(|c| {
            let curve = channel_curve(reference, c);
            let values = curve.sample(reference).unwrap_or_default();
            (spread(&values), curve)
        })
        .collect();
    Ok(strongest(scored, 6, 0.01, false))
}

/// The channels an edit changed most: for each channel of the rows' skeletons, the largest
/// (wrapped) difference between a row and the ghost beneath it; at most 6, leaving out any
/// under 1% of the top one.
pub fn edited_channels(rows: &[Row]) -> Vec<Curve> {
    let Some(first) = rows.iter().find(|r| r.before.is_some()) else {
        return Vec::new();
    };
    let s = first.motion.skeleton();
    let scored: Vec<(f64, Curve)> = (0..s.channel_count())
        .map(|c| {
            let curve = channel_curve(first, c);
            let change = rows
                .iter()
                .filter_map(|r| {
                    let before = r.before.as_deref()?;
                    let (a, b) = (curve.sample(r)?, curve.sample(before)?);
                    Some(
                        a.iter()
                            .zip(&b)
                            .map(|(x, y)| wrap(x - y, 0.0).abs())
                            .fold(0.0, f64::max),
                    )
                })
                .fold(0.0, f64::max);
            (change, curve)
        })
        .collect();
    strongest(scored, 6, 0.01, true)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrapping_keeps_values_within_one_turn_of_the_centre() {
        assert_eq!(wrap(725.0, 0.0), 5.0);
        assert_eq!(wrap(-540.0, 10.0), 180.0);
        assert!((wrap(-179.0, 170.0) - 181.0).abs() < 1e-9);
        assert!((circular_mean([350.0, 10.0].into_iter())).abs() < 1e-9);
    }

    #[test]
    fn the_log_of_a_rotation_is_its_axis_times_its_angle() {
        let m = crate::model::rotation::axis_rotation(crate::model::skeleton::Axis::Y, 30.0);
        let w = log(&m);
        assert!(w[0].abs() < 1e-9 && (w[1] - 30.0).abs() < 1e-9 && w[2].abs() < 1e-9);
    }
}
