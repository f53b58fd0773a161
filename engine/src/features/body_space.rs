//! The `body` feature space: the directions of the canonical body's bones
//! ([`super::canonical`]), comparable across skeletons and frame rates (docs/design.md 9.11).
//!
//! Per frame, each canonical joint but the pelvis gives the unit vector from its canonical
//! parent (SMPL's tree: hips and `spine1` hang from the pelvis, collars from `spine3`, ...)
//! to itself, in the body's heading-aligned frame (turned about the vertical so the
//! canonical hips' left-right axis lies along +X). Columns `<joint>.dx .dy .dz` for the 16
//! joints of [`BONES`] (48 columns; [`RIG_BONES`] says why five are left out): `left_knee.dx`
//! is the thigh's direction. Directions do not depend on bone lengths, units, the actor's
//! height or where the floor is, and only weakly on where a rig puts a joint along its
//! bone; on the shared data they beat joint positions (heading-aligned, scaled by body size,
//! [`joint_positions`]) across skeletons (P@10 0.929 vs 0.897) and within them (CMU 0.965 vs
//! 0.936, Bandai 0.803 vs 0.776). A bone that has no length on a rig (CMU's `LowerBack`
//! sits on the pelvis) takes its direction from the nearest canonical ancestor that is away
//! from the joint; with none, its columns stay 0 (and weigh 0 by default, being static).
//!
//! The space is then resampled to [`BODY_FPS`] by linear interpolation (and renormalised),
//! so a one-second clip is 30 rows whatever the take's rate: a 30 fps clip finds one-second
//! occurrences in 120 fps takes and back. Frame ranges are converted at the edges of a search
//! ([`to_body_range`], [`from_body_range`]).

use crate::features::canonical::{CANONICAL_JOINTS, CanonicalMap, Slot, dist, joint};
use crate::features::{FeatureColumn, FeatureMatrix, FeatureSpace, median, unit_grid};
use crate::model::kinematics::Pose;
use crate::model::motion::{FrameRange, Motion};
use crate::model::rotation::Vec3;
use crate::model::skeleton::Skeleton;

/// The rate every motion's `body` space is sampled at, in frames per second.
pub const BODY_FPS: f64 = 30.0;

/// The `body` frames of a motion of `frames` frames `frame_time` seconds apart: one every
/// 1/[`BODY_FPS`] s from the first frame to the last (0 for an empty motion).
pub fn body_frames(frames: usize, frame_time: f64) -> usize {
    if frames == 0 {
        return 0;
    }
    let span = (frames - 1) as f64 * frame_time * BODY_FPS;
    // Slack of a hundredth of a frame: 120 fps frame times are written rounded (0.008333).
    (span + 0.01).floor() as usize + 1
}

/// A motion's frame range in `body` frames (rounded to the nearest, at least one frame,
/// inside `body` frames).
pub fn to_body_range(range: FrameRange, frame_time: f64, body: usize) -> FrameRange {
    let at = |f: usize| ((f as f64 * frame_time * BODY_FPS).round() as usize).min(body);
    let start = at(range.start).min(body.saturating_sub(1));
    let end = at(range.end).max(start + 1).min(body.max(1));
    FrameRange { start, end }
}

/// A `body` frame range in a motion's own frames (rounded to the nearest, inside
/// `frames`, at least one frame).
pub fn from_body_range(range: FrameRange, frame_time: f64, frames: usize) -> FrameRange {
    let at = |c: usize| ((c as f64 / BODY_FPS / frame_time).round() as usize).min(frames);
    let start = at(range.start).min(frames.saturating_sub(1));
    let end = at(range.end).max(start + 1).min(frames.max(1));
    FrameRange { start, end }
}

/// The canonical joints' world positions at each frame, collected during forward kinematics.
pub(crate) struct BodyPoints {
    slots: Option<[Slot; 22]>,
    /// Each frame's 22 points, `f32` to halve the largest buffer of an import: `x` and `z`
    /// relative to the frame's pelvis (every use takes differences within a frame or
    /// subtracts the pelvis anyway), so a take far from the origin keeps its precision.
    points: Vec<[f32; 3]>,
}

impl BodyPoints {
    /// Points of `skeleton`'s canonical joints (with `overrides`, see
    /// [`CanonicalMap::resolve_with`]), none if it lacks one.
    pub(crate) fn new(
        skeleton: &Skeleton,
        frames: usize,
        overrides: &[(crate::model::skeleton::JointId, usize)],
    ) -> BodyPoints {
        let slots = CanonicalMap::resolve_with(skeleton, overrides).complete();
        BodyPoints {
            points: Vec::with_capacity(if slots.is_some() { frames * 22 } else { 0 }),
            slots,
        }
    }

    /// Records one frame's pose.
    pub(crate) fn push(&mut self, skeleton: &Skeleton, p: &Pose) {
        let Some(slots) = &self.slots else {
            return;
        };
        let point = |s: &Slot| match *s {
            Slot::Joint(j) => p.positions[j],
            Slot::EndSite(j) => p.end_site(skeleton, j).unwrap_or(p.positions[j]),
            Slot::Between(a, b) => {
                let (x, y) = (p.positions[a], p.positions[b]);
                [
                    (x[0] + y[0]) / 2.0,
                    (x[1] + y[1]) / 2.0,
                    (x[2] + y[2]) / 2.0,
                ]
            }
        };
        let pelvis = point(&slots[joint::PELVIS]);
        for s in slots {
            let q = point(s);
            self.points.push([
                (q[0] - pelvis[0]) as f32,
                q[1] as f32,
                (q[2] - pelvis[2]) as f32,
            ]);
        }
    }

    /// The `body` matrix (no columns if the skeleton lacks a canonical joint).
    pub(crate) fn matrix(&self, frames: usize, frame_time: f64) -> FeatureMatrix {
        self.resampled(frames, frame_time, ["dx", "dy", "dz"], || {
            let from = self.direction_sources(frames);
            let headings = self.headings(frames);
            move |k| self.bone_directions(frames, &from, &headings, k)
        })
    }

    /// The measured alternative of [`joint_positions`].
    fn positions_matrix(&self, frames: usize, frame_time: f64) -> FeatureMatrix {
        self.resampled(frames, frame_time, ["px", "py", "pz"], || {
            let (size, floor) = (self.size(frames), self.floor(frames));
            let headings = self.headings(frames);
            move |k| self.bone_positions(frames, size, floor, &headings, k)
        })
    }

    /// Three columns per bone of [`BONES`], made at the motion's rate by the function
    /// `prepare` returns (the `k`-th bone's three, column-major; `prepare` runs only if
    /// every canonical joint has points) and resampled to [`BODY_FPS`] one bone at a time, so
    /// a long take's columns are never all held at its own rate.
    fn resampled<B: Fn(usize) -> Vec<f32>>(
        &self,
        frames: usize,
        frame_time: f64,
        suffixes: [&str; 3],
        prepare: impl FnOnce() -> B,
    ) -> FeatureMatrix {
        let out_frames = body_frames(frames, frame_time);
        let Some(slots) = self.slots.filter(|_| self.points.len() == frames * 22) else {
            return FeatureMatrix {
                space: FeatureSpace::Body,
                columns: Vec::new(),
                frames: out_frames,
                data: Vec::new(),
            };
        };
        let columns: Vec<FeatureColumn> = BONES
            .iter()
            .copied()
            .flat_map(|c| suffixes.map(|s| (c, s)))
            .map(|(c, s)| FeatureColumn {
                name: format!("{}.{s}", CANONICAL_JOINTS[c]),
                joint: slots[c].joint(),
                rotation: true,
                velocity: false,
            })
            .collect();
        let bone = prepare();
        let mut data = Vec::with_capacity(columns.len() * out_frames);
        for k in 0..BONES.len() {
            let values = bone(k);
            for column in values.chunks(frames.max(1)) {
                resample(column, frame_time, out_frames, &mut data);
            }
        }
        if suffixes[0] == "dx" {
            renormalise(&mut data, out_frames);
            onto_grid(&mut data);
        }
        FeatureMatrix {
            space: FeatureSpace::Body,
            columns,
            frames: out_frames,
            data,
        }
    }

    fn pt(&self, f: usize, c: usize) -> Vec3 {
        self.points[f * 22 + c].map(f64::from)
    }

    /// Every frame's [`BodyPoints::heading`], made once for the 16 bones that turn by it
    /// (each bone recomputing it was a square root and two divides per bone and frame).
    fn headings(&self, frames: usize) -> Vec<(f64, f64)> {
        (0..frames).map(|f| self.heading(f)).collect()
    }

    /// Each frame's heading: cosine and sine of the turn that puts the hips along +X.
    fn heading(&self, f: usize) -> (f64, f64) {
        let (l, r) = (self.pt(f, joint::LEFT_HIP), self.pt(f, joint::RIGHT_HIP));
        let (ax, az) = (l[0] - r[0], l[2] - r[2]);
        let norm = (ax * ax + az * az).sqrt();
        if norm > 1e-12 {
            (ax / norm, az / norm)
        } else {
            (1.0, 0.0)
        }
    }

    /// The body's size: the median over frames of the mean leg length (hip, knee, ankle)
    /// plus pelvis to `spine3` to head.
    fn size(&self, frames: usize) -> f64 {
        let d = |f: usize, a: usize, b: usize| dist(self.pt(f, a), self.pt(f, b));
        let size = median(
            (0..frames)
                .map(|f| {
                    let leg = |h, k, a| d(f, h, k) + d(f, k, a);
                    0.5 * (leg(joint::LEFT_HIP, joint::LEFT_KNEE, joint::LEFT_ANKLE)
                        + leg(joint::RIGHT_HIP, joint::RIGHT_KNEE, joint::RIGHT_ANKLE))
                        + d(f, joint::PELVIS, joint::SPINE3)
                        + d(f, joint::SPINE3, joint::HEAD)
                })
                .collect(),
        );
        if size.is_finite() && size > 1e-9 {
            size
        } else {
            1.0
        }
    }

    /// The ancestor each canonical joint's direction is measured from: its canonical
    /// parent, or further up while the bone has (almost) no length on this rig.
    fn direction_sources(&self, frames: usize) -> Vec<Option<usize>> {
        let size = self.size(frames);
        (0..22)
            .map(|j| {
                let mut p = PARENT[j];
                while p != j {
                    let len = median(
                        (0..frames)
                            .map(|f| dist(self.pt(f, j), self.pt(f, p)))
                            .collect(),
                    );
                    if len > 0.02 * size {
                        return Some(p);
                    }
                    if p == 0 {
                        break;
                    }
                    p = PARENT[p];
                }
                None
            })
            .collect()
    }

    /// The `k`-th bone's direction at the motion's rate, three columns (see the module
    /// docs); zero where the bone has no source joint or no length.
    fn bone_directions(
        &self,
        frames: usize,
        from: &[Option<usize>],
        headings: &[(f64, f64)],
        k: usize,
    ) -> Vec<f32> {
        let j = BONES[k];
        let mut out = vec![0.0f32; 3 * frames];
        let Some(p) = from[j] else {
            return out;
        };
        for (f, &(c, s)) in headings.iter().enumerate().take(frames) {
            let (a, b) = (self.pt(f, p), self.pt(f, j));
            let v = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let v = [c * v[0] + s * v[2], v[1], -s * v[0] + c * v[2]];
            let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            if len > 0.0 {
                for (i, x) in v.iter().enumerate() {
                    out[i * frames + f] = (x / len) as f32;
                }
            }
        }
        out
    }

    /// The floor: the median over frames of the lowest canonical joint's height.
    fn floor(&self, frames: usize) -> f64 {
        let floor = median(
            (0..frames)
                .map(|f| {
                    (0..22)
                        .map(|c| self.pt(f, c)[1])
                        .fold(f64::INFINITY, f64::min)
                })
                .collect(),
        );
        if floor.is_finite() { floor } else { 0.0 }
    }

    /// The `k`-th bone's end joint's position at the motion's rate, three columns: the
    /// pelvis's horizontal position subtracted, heading-aligned, heights from the `floor`,
    /// all divided by the body's `size`.
    fn bone_positions(
        &self,
        frames: usize,
        size: f64,
        floor: f64,
        headings: &[(f64, f64)],
        k: usize,
    ) -> Vec<f32> {
        let j = BONES[k];
        let mut out = vec![0.0f32; 3 * frames];
        for (f, &(c, s)) in headings.iter().enumerate().take(frames) {
            let centre = self.pt(f, joint::PELVIS);
            let q = self.pt(f, j);
            let (dx, dz) = (q[0] - centre[0], q[2] - centre[2]);
            let v = [c * dx + s * dz, q[1] - floor, -s * dx + c * dz];
            for (i, x) in v.iter().enumerate() {
                out[i * frames + f] = (x / size) as f32;
            }
        }
        out
    }
}

/// The canonical joints whose bones (from their canonical parents) are `body`'s columns: every
/// one but the pelvis and [`RIG_BONES`].
pub const BONES: [usize; 16] = [
    joint::LEFT_KNEE,
    joint::RIGHT_KNEE,
    joint::SPINE2,
    joint::LEFT_ANKLE,
    joint::RIGHT_ANKLE,
    joint::SPINE3,
    joint::LEFT_FOOT,
    joint::RIGHT_FOOT,
    joint::NECK,
    joint::HEAD,
    joint::LEFT_SHOULDER,
    joint::RIGHT_SHOULDER,
    joint::LEFT_ELBOW,
    joint::RIGHT_ELBOW,
    joint::LEFT_WRIST,
    joint::RIGHT_WRIST,
];

/// The bones left out of `body`: the pelvis to the hips and to `spine1`, and `spine3` to the
/// collars. They are rigid with the pelvis or chest, so their directions say where a rig puts
/// those joints more than how the body moves: for the same walk they are the columns that
/// differ most between rigs, and weighted 0 they left every retrieval figure at least as
/// high as with them (docs/design.md 9.11), so they are not stored at all.
pub const RIG_BONES: [usize; 5] = [
    joint::LEFT_HIP,
    joint::RIGHT_HIP,
    joint::SPINE1,
    joint::LEFT_COLLAR,
    joint::RIGHT_COLLAR,
];

/// Each canonical joint's parent in SMPL's tree (the pelvis its own).
const PARENT: [usize; 22] = [
    0, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19,
];

/// Interpolated directions are shorter than 1 between frames: each (dx, dy, dz) triple of
/// `data` (column-major, `frames` rows) is scaled back to unit length.
fn renormalise(data: &mut [f32], frames: usize) {
    for b in 0..data.len() / (3 * frames.max(1)) {
        for f in 0..frames {
            let at = |i: usize| (b * 3 + i) * frames + f;
            let v = [data[at(0)], data[at(1)], data[at(2)]];
            let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            if len > 1e-6 {
                for i in 0..3 {
                    data[at(i)] = v[i] / len;
                }
            }
        }
    }
}

/// Directions are rounded onto [`unit_grid`]'s steps so the database stores them in 16 bits
/// and every read, stored or derived, sees the same values.
fn onto_grid(data: &mut [f32]) {
    for v in data.iter_mut().filter(|v| v.is_finite()) {
        *v = unit_grid::unit16_value(unit_grid::unit16_step(*v));
    }
}

/// The canonical joints' positions of a motion, heading-aligned and scaled by body size, at
/// [`BODY_FPS`]: the alternative to bone directions that docs/design.md 9.11 measured (and
/// the retrieval bench still prints). No columns if the skeleton lacks a canonical joint.
pub fn joint_positions(motion: &Motion) -> FeatureMatrix {
    let skeleton = motion.skeleton();
    let frames = motion.frame_count();
    let mut points = BodyPoints::new(skeleton, frames, &[]);
    let rows = crate::model::kinematics::FrameMajor::of(motion);
    let mut p = Pose::default();
    for f in 0..frames {
        crate::model::kinematics::pose_of_frame(skeleton, rows.frame(f), &mut p);
        points.push(skeleton, &p);
    }
    points.positions_matrix(frames, motion.frame_time())
}

/// The columns of a `body` matrix whose canonical joint is in body-part group `group`
/// (velocity columns left out; none for a name that is not a group).
pub fn group_columns(matrix: &FeatureMatrix, group: &str) -> Vec<usize> {
    use crate::features::canonical::{canonical_group, column_joint};
    let joints = canonical_group(group).unwrap_or_default();
    matrix
        .columns()
        .iter()
        .enumerate()
        .filter(|(_, c)| !c.velocity && column_joint(&c.name).is_some_and(|j| joints.contains(&j)))
        .map(|(i, _)| i)
        .collect()
}

/// Appends `curve` (one value per `frame_time`) sampled every 1/[`BODY_FPS`] s, `n` values,
/// by linear interpolation.
fn resample(curve: &[f32], frame_time: f64, n: usize, out: &mut Vec<f32>) {
    let last = curve.len().saturating_sub(1);
    for k in 0..n {
        let t = k as f64 / BODY_FPS / frame_time;
        let i = (t.floor() as usize).min(last);
        let w = (t - i as f64).clamp(0.0, 1.0);
        let a = f64::from(curve[i]);
        let b = f64::from(curve[(i + 1).min(last)]);
        out.push((a + (b - a) * w) as f32);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_counts_and_ranges_convert_both_ways() {
        assert_eq!(body_frames(0, 1.0 / 120.0), 0);
        assert_eq!(body_frames(1, 1.0 / 120.0), 1);
        assert_eq!(body_frames(100, 1.0 / 30.0), 100);
        assert_eq!(body_frames(121, 0.008333), 31);
        assert_eq!(body_frames(120, 1.0 / 120.0), 30);
        let r = FrameRange {
            start: 120,
            end: 240,
        };
        let b = to_body_range(r, 1.0 / 120.0, 100);
        assert_eq!(b, FrameRange { start: 30, end: 60 });
        assert_eq!(from_body_range(b, 1.0 / 120.0, 1000), r);
        // At 30 fps the two are the identity.
        let r = FrameRange { start: 7, end: 19 };
        assert_eq!(to_body_range(r, 1.0 / 30.0, 50), r);
        assert_eq!(from_body_range(r, 1.0 / 30.0, 50), r);
        // Never empty, never past the end.
        let e = to_body_range(FrameRange { start: 5, end: 6 }, 1.0 / 120.0, 3);
        assert!(e.start < e.end && e.end <= 3);
    }

    #[test]
    fn resampling_interpolates_between_frames() {
        let mut out = Vec::new();
        resample(&[0.0, 1.0, 2.0, 3.0, 4.0], 1.0 / 60.0, 3, &mut out);
        assert_eq!(out, vec![0.0, 2.0, 4.0]);
        out.clear();
        resample(&[0.0, 3.0], 1.0 / 20.0, 2, &mut out);
        assert_eq!(out, vec![0.0, 2.0]);
    }
}
