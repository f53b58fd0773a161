//! Forward kinematics: joint positions and orientations per frame.
//!
//! A joint's local transform is `T(t) * R`: `t` is its OFFSET with each component that has a
//! position channel *replaced* by that channel's value (Bandai's files give every joint
//! position channels equal to its OFFSET; adding them would double every bone), and `R` is the
//! intrinsic composition of its rotation channels in file order. World transforms chain from
//! the root: `W_j = W_parent * T(t_j) * R_j`.

use crate::model::motion::{Motion, interleave};
use crate::model::rotation::{IDENTITY, Mat3, Vec3, apply, mul, turn};
use crate::model::skeleton::{ChannelKind, JointId, Skeleton};
use crate::model::trig::{SinCos, sin_cos_degrees};

/// Every joint's world orientation and position at one frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Pose {
    /// Local rotation of each joint relative to its parent.
    pub local: Vec<Mat3>,
    /// World rotation of each joint.
    pub world: Vec<Mat3>,
    /// World position of each joint.
    pub positions: Vec<Vec3>,
}

impl Pose {
    /// World position of a joint's End Site, if it has one.
    pub fn end_site(&self, skeleton: &Skeleton, joint: JointId) -> Option<Vec3> {
        let off = skeleton.joint(joint).end_site?;
        let d = apply(&self.world[joint], &off);
        let p = self.positions[joint];
        Some([p[0] + d[0], p[1] + d[1], p[2] + d[2]])
    }
}

/// The local rotation and translation of `joint` at `frame`.
pub fn local_transform(motion: &Motion, joint: JointId, frame: usize) -> (Mat3, Vec3) {
    let first = motion.skeleton().first_channel(joint);
    let value = |i| motion.value(frame, first + i);
    local_from(motion.skeleton(), joint, value, |i| {
        sin_cos_degrees(f64::from(value(i)))
    })
}

/// A joint's local transform from its `i`-th channel values, and their sines and cosines.
#[inline(always)]
fn local_from(
    skeleton: &Skeleton,
    joint: JointId,
    value: impl Fn(usize) -> f32,
    trig: impl Fn(usize) -> (f64, f64),
) -> (Mat3, Vec3) {
    let j = skeleton.joint(joint);
    let mut r = IDENTITY;
    let mut t = j.offset;
    for (i, kind) in j.channels.iter().enumerate() {
        match kind {
            ChannelKind::Position(a) => t[a.index()] = f64::from(value(i)),
            ChannelKind::Rotation(a) => {
                let (s, c) = trig(i);
                turn(&mut r, *a, s, c);
            }
        }
    }
    (r, t)
}

thread_local! {
    /// [`pose_of_frame`]'s sines and cosines, kept from frame to frame.
    static TRIG: std::cell::RefCell<SinCos> = std::cell::RefCell::default();
}

/// The pose of the whole skeleton at one frame.
pub fn pose(motion: &Motion, frame: usize) -> Pose {
    let mut out = Pose::default();
    pose_of_frame(motion.skeleton(), &motion.frame(frame), &mut out);
    out
}

/// The pose for one frame's channel values in file order (`values[c]` is channel `c`; a
/// value past the end of `values` reads as 0), into `out`, reusing its buffers.
///
/// A pass over a whole take should use [`FrameMajor`]: the motion stores its curves channel
/// by channel, and reading one frame across them misses the cache once per channel.
pub fn pose_of_frame(skeleton: &Skeleton, values: &[f32], out: &mut Pose) {
    TRIG.with_borrow_mut(|trig| {
        trig.fill(values);
        pose_with(skeleton, values, trig, out);
    });
}

/// [`pose_of_frame`] with the values' sines and cosines computed.
fn pose_with(skeleton: &Skeleton, values: &[f32], trig: &SinCos, out: &mut Pose) {
    out.local.clear();
    out.world.clear();
    out.positions.clear();
    for id in 0..skeleton.joint_count() {
        let first = skeleton.first_channel(id);
        let value = |i| values.get(first + i).copied().unwrap_or(0.0);
        let (r, t) = local_from(skeleton, id, value, |i| {
            match (trig.sin.get(first + i), trig.cos.get(first + i)) {
                (Some(&s), Some(&c)) => (s, c),
                // A value past the end reads as 0.
                _ => (0.0, 1.0),
            }
        });
        let (w, p) = match skeleton.joint(id).parent {
            None => (r, t),
            Some(parent) => {
                let d = apply(&out.world[parent], &t);
                let pp = out.positions[parent];
                (
                    mul(&out.world[parent], &r),
                    [pp[0] + d[0], pp[1] + d[1], pp[2] + d[2]],
                )
            }
        };
        out.local.push(r);
        out.world.push(w);
        out.positions.push(p);
    }
}

/// A motion's channel values frame by frame: `frame(f)[c]` is channel `c` at frame `f`.
pub struct FrameMajor {
    values: Vec<f32>,
    channels: usize,
}

impl FrameMajor {
    /// Transposes a motion's curves (see `motion::interleave`).
    pub fn of(motion: &Motion) -> FrameMajor {
        let channels = motion.skeleton().channel_count();
        let columns: Vec<(&[f32], f32)> = (0..channels).map(|c| (motion.curve(c), 1.0)).collect();
        FrameMajor {
            values: interleave(motion.frame_count(), &columns),
            channels,
        }
    }

    /// [`FrameMajor::of`] of the frames `range` only: `frame(0)` is frame `range.start`.
    pub fn of_range(motion: &Motion, range: std::ops::Range<usize>) -> FrameMajor {
        let channels = motion.skeleton().channel_count();
        let columns: Vec<(&[f32], f32)> = (0..channels)
            .map(|c| (&motion.curve(c)[range.clone()], 1.0))
            .collect();
        FrameMajor {
            values: interleave(range.len(), &columns),
            channels,
        }
    }

    /// Every channel's value at one frame.
    pub fn frame(&self, f: usize) -> &[f32] {
        &self.values[f * self.channels..(f + 1) * self.channels]
    }
}

/// World positions of every joint at every frame, frame-major: `result[f * joints + j]`.
pub fn joint_positions(motion: &Motion) -> Vec<Vec3> {
    let mut out = Vec::with_capacity(motion.frame_count() * motion.skeleton().joint_count());
    let rows = FrameMajor::of(motion);
    let mut p = Pose::default();
    for f in 0..motion.frame_count() {
        pose_of_frame(motion.skeleton(), rows.frame(f), &mut p);
        out.extend_from_slice(&p.positions);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::skeleton::{Axis, Joint};

    fn chain() -> Skeleton {
        let rot = vec![
            ChannelKind::Rotation(Axis::Z),
            ChannelKind::Rotation(Axis::X),
            ChannelKind::Rotation(Axis::Y),
        ];
        let mut root_ch = vec![
            ChannelKind::Position(Axis::X),
            ChannelKind::Position(Axis::Y),
            ChannelKind::Position(Axis::Z),
        ];
        root_ch.extend(rot.clone());
        Skeleton::new(vec![
            Joint {
                name: "root".into(),
                parent: None,
                offset: [0.0, 0.0, 0.0],
                channels: root_ch,
                end_site: None,
            },
            Joint {
                name: "upper".into(),
                parent: Some(0),
                offset: [0.0, 10.0, 0.0],
                channels: rot.clone(),
                end_site: None,
            },
            Joint {
                name: "lower".into(),
                parent: Some(1),
                offset: [0.0, 5.0, 0.0],
                channels: rot,
                end_site: Some([0.0, 2.0, 0.0]),
            },
        ])
        .unwrap()
    }

    fn motion(values: Vec<f32>) -> Motion {
        Motion::from_frame_major("m", chain(), 1.0 / 30.0, &values).unwrap()
    }

    fn close(a: Vec3, b: Vec3) -> bool {
        a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-9)
    }

    #[test]
    fn frame_major_rows_are_the_frames_and_give_the_same_poses() {
        // 130 frames: two full transposition blocks and a partial one.
        let values: Vec<f32> = (0..130 * 12)
            .map(|i| ((i * 37) % 181) as f32 - 90.0)
            .collect();
        let m = motion(values);
        let rows = FrameMajor::of(&m);
        let mut p = Pose::default();
        for f in 0..m.frame_count() {
            assert_eq!(rows.frame(f), m.frame(f).as_slice(), "frame {f}");
            pose_of_frame(m.skeleton(), rows.frame(f), &mut p);
            assert_eq!(p, pose(&m, f), "frame {f}");
        }
        assert_eq!(joint_positions(&m)[129 * 3 + 2], pose(&m, 129).positions[2]);
    }

    #[test]
    fn rest_pose_is_the_offsets() {
        let m = motion(vec![0.0; 12]);
        let p = pose(&m, 0);
        assert!(close(p.positions[1], [0.0, 10.0, 0.0]));
        assert!(close(p.positions[2], [0.0, 15.0, 0.0]));
        assert!(close(
            p.end_site(m.skeleton(), 2).unwrap(),
            [0.0, 17.0, 0.0]
        ));
    }

    #[test]
    fn ninety_degree_turn_moves_the_children() {
        // upper.Zrotation = 90: the chain below it swings from +Y to -X.
        let mut v = vec![0.0; 12];
        v[6] = 90.0;
        let m = motion(v);
        let p = pose(&m, 0);
        assert!(
            close(p.positions[1], [0.0, 10.0, 0.0]),
            "the joint itself stays"
        );
        assert!(close(p.positions[2], [-5.0, 10.0, 0.0]));
        assert!(close(
            p.end_site(m.skeleton(), 2).unwrap(),
            [-7.0, 10.0, 0.0]
        ));
    }

    #[test]
    fn rotation_order_matters() {
        // Z=90 then X=90 (intrinsic) vs the reverse give different positions.
        let mut a = vec![0.0; 12];
        a[6] = 90.0;
        a[7] = 90.0;
        let pa = pose(&motion(a), 0).end_site(&chain(), 2).unwrap();
        // Rz(90) * Rx(90) applied to (0, 7, 0): Rx turns +Y into +Z, Rz leaves Z alone.
        assert!(close(pa, [0.0, 10.0, 7.0]), "{pa:?}");
    }

    #[test]
    fn position_channels_replace_the_offset() {
        let mut v = vec![0.0; 12];
        v[0] = 1.0;
        v[1] = 2.0;
        v[2] = 3.0;
        let p = pose(&motion(v), 0);
        assert!(close(p.positions[0], [1.0, 2.0, 3.0]));
        assert!(close(p.positions[1], [1.0, 12.0, 3.0]));
    }
}
