//! Matching features: the per-frame vectors that matching compares.
//!
//! Euler curves alone mislead on real data: the same pose is written as very different
//! triples across takes (+179 vs -179, or the alternative Euler solution). Three feature
//! spaces are derived from every motion, all addressable by joint so body-part weights apply:
//!
//! - [`FeatureSpace::Angles`]: the unwrapped Euler channels, as the paper indexes them. One
//!   column per channel, named `Joint.Zrotation`, in degrees (positions in file units).
//! - [`FeatureSpace::Rotations`]: each non-root joint's local rotation as the first two
//!   columns of its rotation matrix, `Joint.r1 .. Joint.r6`. No wrap and no Euler ambiguity:
//!   for two rotations whose relative rotation turns by angle theta about unit axis `u` (in
//!   the joint's frame), the squared Euclidean distance is `2 (1 - cos theta) (1 + u_z^2)`,
//!   monotonic in theta for a given axis and within a factor of 2 across axes.
//! - [`FeatureSpace::Positions`]: joint positions by forward kinematics in the body's
//!   heading-aligned frame, `Joint.px .py .pz`: the pelvis's horizontal position is
//!   subtracted, the heading turned so the body's left-right axis (left hip minus right hip,
//!   or shoulders, or the pelvis X axis) lies along +X, heights measured from the take's floor
//!   (median over frames of the lowest joint), and everything divided by the body height
//!   (median over frames of the vertical extent of joints and end sites, not the rest pose,
//!   which is not upright in every file), so takes in different units compare.
//!
//! Velocity columns (`<column>.vel`) are central differences over two frames divided by twice
//! the frame time (one-sided differences at the first and last frame), in units per second:
//! degrees per second for `angles`.

pub mod body_parts;
pub mod body_space;
pub mod canonical;
pub mod unit_grid;

use crate::features::body_parts::BodyParts;
use crate::model::kinematics::{FrameMajor, Pose, pose_of_frame};
use crate::model::motion::Motion;
use crate::model::rotation::{Vec3, apply};
use crate::model::skeleton::{JointId, Skeleton};
use std::fmt;

/// The feature spaces matching can compare.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum FeatureSpace {
    /// Unwrapped Euler channels.
    Angles,
    /// Per-joint local rotation, first two matrix columns.
    Rotations,
    /// Heading-aligned, height-normalised joint positions.
    Positions,
    /// The canonical body's joint positions, at [`body_space::BODY_FPS`]: comparable across
    /// skeletons and frame rates.
    Body,
}

impl FeatureSpace {
    /// Every feature space.
    pub const ALL: [FeatureSpace; 4] = [
        FeatureSpace::Angles,
        FeatureSpace::Rotations,
        FeatureSpace::Positions,
        FeatureSpace::Body,
    ];

    /// Lower-case name as used in queries (`angles`, `rotations`, `positions`).
    pub fn name(self) -> &'static str {
        match self {
            FeatureSpace::Angles => "angles",
            FeatureSpace::Rotations => "rotations",
            FeatureSpace::Positions => "positions",
            FeatureSpace::Body => "body",
        }
    }

    /// The frames of a motion of `frames` frames `frame_time` apart in this space: the same
    /// frames, except in `body`, which is resampled to [`body_space::BODY_FPS`].
    pub fn frames_of(self, frames: usize, frame_time: f64) -> usize {
        match self {
            FeatureSpace::Body => body_space::body_frames(frames, frame_time),
            _ => frames,
        }
    }

    /// The unit of this space's columns, which is the unit of a DTW or Euclidean score (the
    /// RMS difference per weighted column and frame) and of LCSS's `epsilon`.
    pub fn unit(self) -> &'static str {
        match self {
            FeatureSpace::Angles => "degrees",
            FeatureSpace::Rotations => "rotation-matrix entries (about radians for small turns)",
            FeatureSpace::Positions => "body heights",
            FeatureSpace::Body => "unit bone-direction components (about radians)",
        }
    }

    /// The score of a close match in this space: the median score of the 5 best matches of
    /// walk queries over the shared takes (CMU `07_01[100:220]` and `08_01[50:170]` over the 56
    /// CMU Daz takes, DTW 10%, default weights; docs/design.md 9.12). Scores of the matches
    /// ranked 30 to 40 were 2.4 to 3.5 times these in every space, so a score means about the
    /// same thing in any space once divided by it.
    pub fn close_score(self) -> f64 {
        match self {
            FeatureSpace::Angles => 3.5,
            FeatureSpace::Rotations => 0.043,
            FeatureSpace::Positions => 0.016,
            FeatureSpace::Body => 0.047,
        }
    }

    /// LCSS's default `epsilon` in this space. A frame matches when every column is within
    /// epsilon, so epsilon must cover a close match's largest column difference, several
    /// times its RMS (the close score): at the close score nothing matched. These are the
    /// values at which the best matches of the same walk queries leave 0 to 30% of their
    /// frames unmatched and the 8th best 35 to 70%, so scores spread; `epsilon = 0.5` in
    /// `rotations` matched every frame of every walk (all scores 0).
    pub fn lcss_epsilon(self) -> f64 {
        match self {
            FeatureSpace::Angles => 15.0,
            FeatureSpace::Rotations => 0.2,
            FeatureSpace::Positions => 0.04,
            FeatureSpace::Body => 0.2,
        }
    }

    /// Parses a name, case-insensitively.
    pub fn parse(s: &str) -> Option<FeatureSpace> {
        FeatureSpace::ALL
            .into_iter()
            .find(|f| f.name().eq_ignore_ascii_case(s))
    }
}

impl fmt::Display for FeatureSpace {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One feature column.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureColumn {
    /// `Joint.component`, e.g. `LeftLeg.r3`, `LeftFoot.py`, `LeftArm.Zrotation.vel`.
    pub name: String,
    /// The joint the column describes.
    pub joint: JointId,
    /// True for rotation channels in `angles` (what group weights set there); true for every
    /// column in the other spaces.
    pub rotation: bool,
    /// True for a derived velocity column.
    pub velocity: bool,
}

/// Feature columns of one motion in one space, column-major like the motion's curves.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureMatrix {
    space: FeatureSpace,
    columns: Vec<FeatureColumn>,
    frames: usize,
    data: Vec<f32>,
}

impl FeatureMatrix {
    /// Reassembles a matrix from its parts (as stored in a database), checking that the
    /// values fill `columns.len() * frames`.
    pub fn from_parts(
        space: FeatureSpace,
        columns: Vec<FeatureColumn>,
        frames: usize,
        data: Vec<f32>,
    ) -> Option<FeatureMatrix> {
        (data.len() == columns.len().checked_mul(frames)?).then_some(FeatureMatrix {
            space,
            columns,
            frames,
            data,
        })
    }

    /// The feature space.
    pub fn space(&self) -> FeatureSpace {
        self.space
    }

    /// Column descriptions.
    pub fn columns(&self) -> &[FeatureColumn] {
        &self.columns
    }

    /// Number of frames.
    pub fn frame_count(&self) -> usize {
        self.frames
    }

    /// One column's values over every frame.
    pub fn column(&self, c: usize) -> &[f32] {
        &self.data[c * self.frames..(c + 1) * self.frames]
    }

    /// All values, column-major.
    pub fn data(&self) -> &[f32] {
        &self.data
    }

    /// Index of a column by name.
    pub fn find(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c.name == name)
    }

    /// This matrix plus one velocity column per column (see the module docs for the rule).
    pub fn with_velocities(&self, frame_time: f64) -> FeatureMatrix {
        let mut out = self.clone();
        for (c, col) in self.columns.iter().enumerate() {
            if col.velocity {
                continue;
            }
            out.data.extend(velocity(self.column(c), frame_time));
            out.columns.push(FeatureColumn {
                name: format!("{}.vel", col.name),
                joint: col.joint,
                rotation: col.rotation,
                velocity: true,
            });
        }
        out
    }
}

/// Finite-difference velocity of one curve, per second.
pub fn velocity(curve: &[f32], frame_time: f64) -> Vec<f32> {
    let n = curve.len();
    let x = |i: usize| f64::from(curve[i]);
    (0..n)
        .map(|t| {
            let v = match n {
                0 | 1 => 0.0,
                _ if t == 0 => (x(1) - x(0)) / frame_time,
                _ if t == n - 1 => (x(n - 1) - x(n - 2)) / frame_time,
                _ => (x(t + 1) - x(t - 1)) / (2.0 * frame_time),
            };
            v as f32
        })
        .collect()
}

/// Where a body stands: what the `positions` space normalises by.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyFrame {
    /// The pelvis joint (see [`Skeleton::pelvis`]).
    pub pelvis: JointId,
    /// The joints whose difference gives the left-right axis, when found.
    pub across: Option<(JointId, JointId)>,
    /// Floor height in file units.
    pub floor: f64,
    /// Body height in file units (positions are divided by it).
    pub height: f64,
}

/// All three feature spaces of one motion, derived once at import.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionFeatures {
    /// The body frame used for `positions`.
    pub body: BodyFrame,
    /// The `angles` space.
    pub angles: FeatureMatrix,
    /// The `rotations` space.
    pub rotations: FeatureMatrix,
    /// The `positions` space.
    pub positions: FeatureMatrix,
    /// The `body` space (no columns if the skeleton lacks a canonical joint).
    pub body_space: FeatureMatrix,
}

impl MotionFeatures {
    /// Derives every feature space of a motion.
    ///
    /// ```
    /// use mocapdb::{MotionFeatures, FeatureSpace, synthetic};
    /// let take = synthetic::generate(&synthetic::Config { seconds: 2.0, ..Default::default() });
    /// let f = MotionFeatures::compute(&take.motion);
    /// assert!(f.get(FeatureSpace::Rotations).find("LeftLeg.r1").is_some());
    /// ```
    pub fn compute(motion: &Motion) -> MotionFeatures {
        MotionFeatures::compute_with(motion, &[])
    }

    /// [`MotionFeatures::compute`] with the canonical body's overrides for the motion's
    /// skeleton (`MAP JOINT`, see [`canonical::SkeletonMaps::overrides`]).
    pub fn compute_with(motion: &Motion, overrides: &[(JointId, usize)]) -> MotionFeatures {
        let Spatial {
            rotations,
            positions,
            body_space,
            body,
        } = Spatial::compute_with(motion, overrides, true);
        MotionFeatures {
            body,
            angles: MotionFeatures::compute_angles(motion),
            rotations,
            // Always made when asked for; an empty matrix only if that ever changed.
            positions: positions.unwrap_or_else(|| FeatureMatrix {
                space: FeatureSpace::Positions,
                columns: Vec::new(),
                frames: motion.frame_count(),
                data: Vec::new(),
            }),
            body_space,
        }
    }
}

/// The feature spaces a database stores with each motion, and the body frame they were
/// measured in. `angles` is left out: it is the motion's own channels, so an import that
/// derived it would copy every curve only to drop the copy. `positions` is made only when
/// asked for: most databases do not store it, and its frame-major world positions (`f64`)
/// were the largest buffer of an import (docs/design.md 4).
pub(crate) struct Spatial {
    pub(crate) rotations: FeatureMatrix,
    pub(crate) positions: Option<FeatureMatrix>,
    pub(crate) body_space: FeatureMatrix,
    pub(crate) body: BodyFrame,
}

/// Frames transposed to frame-major at a time: a take is never copied whole.
const SWEEP_FRAMES: usize = 1024;

/// What one pass over a take's poses collects, frame by frame.
struct Sweep {
    rot_joints: Vec<JointId>,
    across: Option<(JointId, JointId)>,
    pelvis: JointId,
    frames: usize,
    rot: Vec<f32>,
    /// Every joint's world position, frame-major; empty unless `positions` was asked for.
    world: Option<Vec<Vec3>>,
    extent: Vec<(f64, f64)>,
    heading: Vec<(f64, f64)>,
    canonical: body_space::BodyPoints,
}

impl Sweep {
    fn frame(&mut self, skeleton: &Skeleton, f: usize, p: &Pose) {
        self.canonical.push(skeleton, p);
        for (k, &j) in self.rot_joints.iter().enumerate() {
            let m = &p.local[j];
            let vals = [m[0][0], m[1][0], m[2][0], m[0][1], m[1][1], m[2][1]];
            for (i, v) in vals.iter().enumerate() {
                self.rot[(k * 6 + i) * self.frames + f] = *v as f32;
            }
        }
        let ys = p.positions.iter().map(|q| q[1]).chain(
            (0..skeleton.joint_count()).filter_map(|j| p.end_site(skeleton, j).map(|q| q[1])),
        );
        let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), y| {
            (lo.min(y), hi.max(y))
        });
        self.extent.push((lo, hi));
        let axis = match self.across {
            Some((l, r)) => {
                let (a, b) = (p.positions[l], p.positions[r]);
                [a[0] - b[0], 0.0, a[2] - b[2]]
            }
            None => apply(&p.world[self.pelvis], &[1.0, 0.0, 0.0]),
        };
        let norm = (axis[0] * axis[0] + axis[2] * axis[2]).sqrt();
        self.heading.push(if norm > 1e-12 {
            (axis[0] / norm, axis[2] / norm)
        } else {
            (1.0, 0.0)
        });
        if let Some(world) = &mut self.world {
            world.extend_from_slice(&p.positions);
        }
    }
}

impl Spatial {
    /// Derives `rotations`, `body`, the body frame and (if `positions`) `positions` of a
    /// motion, with the canonical body's overrides (`MAP JOINT`).
    pub(crate) fn compute_with(
        motion: &Motion,
        overrides: &[(JointId, usize)],
        positions: bool,
    ) -> Spatial {
        let skeleton = motion.skeleton();
        let parts = BodyParts::resolve(skeleton);
        let frames = motion.frame_count();
        let root_chain = skeleton.root_chain();
        let rot_joints: Vec<JointId> = (0..skeleton.joint_count())
            .filter(|j| !root_chain.contains(j) && !skeleton.joint(*j).rotation_order().is_empty())
            .collect();
        let mut sweep = Sweep {
            rot: vec![0.0f32; rot_joints.len() * 6 * frames],
            rot_joints,
            across: across_joints(skeleton, &parts),
            pelvis: skeleton.pelvis(),
            frames,
            world: positions.then(|| Vec::with_capacity(frames * skeleton.joint_count())),
            extent: Vec::with_capacity(frames),
            heading: Vec::with_capacity(frames),
            canonical: body_space::BodyPoints::new(skeleton, frames, overrides),
        };
        let mut p = Pose::default();
        for start in (0..frames).step_by(SWEEP_FRAMES) {
            let end = (start + SWEEP_FRAMES).min(frames);
            let rows = FrameMajor::of_range(motion, start..end);
            for f in start..end {
                pose_of_frame(skeleton, rows.frame(f - start), &mut p);
                sweep.frame(skeleton, f, &p);
            }
        }
        let floor = median(sweep.extent.iter().map(|e| e.0).collect());
        let height = median(sweep.extent.iter().map(|e| e.1 - e.0).collect());
        let height = if height.is_finite() && height > 1e-9 {
            height
        } else {
            1.0
        };
        let floor = if floor.is_finite() { floor } else { 0.0 };
        let body = BodyFrame {
            pelvis: sweep.pelvis,
            across: sweep.across,
            floor,
            height,
        };
        let positions = sweep
            .world
            .as_deref()
            .map(|world| positions_matrix(skeleton, &body, &sweep.heading, world, frames));
        let rotations = FeatureMatrix {
            space: FeatureSpace::Rotations,
            columns: sweep
                .rot_joints
                .iter()
                .flat_map(|&j| (1..=6).map(move |i| (j, i)))
                .map(|(j, i)| feature_column(skeleton, j, &format!("r{i}")))
                .collect(),
            frames,
            data: std::mem::take(&mut sweep.rot),
        };
        Spatial {
            body,
            rotations,
            positions,
            body_space: sweep.canonical.matrix(frames, motion.frame_time()),
        }
    }

    /// The matrix of a storable space (`None` for `angles`, which is never stored, and for
    /// `body` of a skeleton that lacks a canonical joint).
    pub(crate) fn get(&self, space: FeatureSpace) -> Option<&FeatureMatrix> {
        match space {
            FeatureSpace::Angles => None,
            FeatureSpace::Rotations => Some(&self.rotations),
            FeatureSpace::Positions => self.positions.as_ref(),
            FeatureSpace::Body => Some(&self.body_space).filter(|m| !m.columns.is_empty()),
        }
    }
}

/// What `mocapdb inspect` prints of a motion's feature spaces: the body frame and each
/// space's column count, derived without holding `angles` or `positions` (a long take's
/// spaces are several times its curves).
///
/// ```
/// use mocapdb::{FeatureSpace, features::FeatureOverview, synthetic};
/// let take = synthetic::generate(&synthetic::Config { seconds: 2.0, ..Default::default() });
/// let o = FeatureOverview::of(&take.motion);
/// assert_eq!(o.columns(FeatureSpace::Angles), take.motion.skeleton().channel_count());
/// assert!(o.body.height > 0.0);
/// ```
#[derive(Debug, Clone)]
pub struct FeatureOverview {
    /// The body frame `positions` is measured in.
    pub body: BodyFrame,
    /// Rows of the `body` space (at 30 fps).
    pub body_frames: usize,
    columns: [usize; 4],
}

impl FeatureOverview {
    /// Derives the overview of `motion`.
    pub fn of(motion: &Motion) -> FeatureOverview {
        let s = Spatial::compute_with(motion, &[], false);
        let skeleton = motion.skeleton();
        FeatureOverview {
            columns: [
                skeleton.channel_count(),
                s.rotations.columns.len(),
                position_joints(skeleton, s.body.pelvis).len() * 3,
                s.body_space.columns.len(),
            ],
            body: s.body,
            body_frames: s.body_space.frames,
        }
    }

    /// The number of columns of `space` (velocity columns, made on demand, not counted).
    pub fn columns(&self, space: FeatureSpace) -> usize {
        match space {
            FeatureSpace::Angles => self.columns[0],
            FeatureSpace::Rotations => self.columns[1],
            FeatureSpace::Positions => self.columns[2],
            FeatureSpace::Body => self.columns[3],
        }
    }
}

/// The joints `positions` has columns for: every joint below the pelvis.
fn position_joints(skeleton: &Skeleton, pelvis: JointId) -> Vec<JointId> {
    (0..skeleton.joint_count())
        .filter(|&j| skeleton.is_descendant(j, pelvis))
        .collect()
}

/// A column of a derived space: joint `j`'s value `suffix`.
fn feature_column(skeleton: &Skeleton, j: JointId, suffix: &str) -> FeatureColumn {
    FeatureColumn {
        name: format!("{}.{suffix}", skeleton.joint(j).name),
        joint: j,
        rotation: true,
        velocity: false,
    }
}

/// The `positions` space from every frame's world positions (frame-major): each joint below
/// the pelvis, relative to the pelvis on the floor, turned to the frame's heading, in body
/// heights.
fn positions_matrix(
    skeleton: &Skeleton,
    body: &BodyFrame,
    heading: &[(f64, f64)],
    world: &[Vec3],
    frames: usize,
) -> FeatureMatrix {
    let pos_joints = position_joints(skeleton, body.pelvis);
    let nj = skeleton.joint_count();
    let mut pos = vec![0.0f32; pos_joints.len() * 3 * frames];
    for f in 0..frames {
        let centre = world[f * nj + body.pelvis];
        let (c, s) = heading[f];
        for (k, &j) in pos_joints.iter().enumerate() {
            let q = world[f * nj + j];
            let (dx, dz) = (q[0] - centre[0], q[2] - centre[2]);
            let x = c * dx + s * dz;
            let z = -s * dx + c * dz;
            let y = q[1] - body.floor;
            for (i, v) in [x, y, z].iter().enumerate() {
                pos[(k * 3 + i) * frames + f] = (v / body.height) as f32;
            }
        }
    }
    FeatureMatrix {
        space: FeatureSpace::Positions,
        columns: pos_joints
            .iter()
            .flat_map(|&j| ["px", "py", "pz"].into_iter().map(move |s| (j, s)))
            .map(|(j, s)| feature_column(skeleton, j, s))
            .collect(),
        frames,
        data: pos,
    }
}

impl MotionFeatures {
    /// The `angles` space: the motion's channels as they are.
    pub fn compute_angles(motion: &Motion) -> FeatureMatrix {
        let skeleton = motion.skeleton();
        let frames = motion.frame_count();
        FeatureMatrix {
            space: FeatureSpace::Angles,
            columns: (0..skeleton.channel_count())
                .map(|c| {
                    let ch = skeleton.channels()[c];
                    FeatureColumn {
                        name: skeleton.channel_name(c),
                        joint: ch.joint,
                        rotation: ch.kind.is_rotation(),
                        velocity: false,
                    }
                })
                .collect(),
            frames,
            data: motion.curves().to_vec(),
        }
    }

    /// One feature space.
    pub fn get(&self, space: FeatureSpace) -> &FeatureMatrix {
        match space {
            FeatureSpace::Angles => &self.angles,
            FeatureSpace::Rotations => &self.rotations,
            FeatureSpace::Positions => &self.positions,
            FeatureSpace::Body => &self.body_space,
        }
    }

    /// One space's matrix, by value.
    pub fn take(self, space: FeatureSpace) -> FeatureMatrix {
        match space {
            FeatureSpace::Angles => self.angles,
            FeatureSpace::Rotations => self.rotations,
            FeatureSpace::Positions => self.positions,
            FeatureSpace::Body => self.body_space,
        }
    }
}

/// Left and right anchor joints for the heading: the top-most joint of each leg that does not
/// sit on the pelvis at rest (CMU's `LHipJoint` does), or else of each arm.
fn across_joints(skeleton: &Skeleton, parts: &BodyParts) -> Option<(JointId, JointId)> {
    let rest = canonical::rest_positions(skeleton);
    let pelvis = rest[skeleton.pelvis()];
    let first_away = |group: &str| {
        parts.group(group)?.iter().copied().find(|&j| {
            let d = rest[j];
            let dist = (0..3).map(|i| (d[i] - pelvis[i]).powi(2)).sum::<f64>();
            dist > 1e-12
        })
    };
    for (l, r) in [("left_leg", "right_leg"), ("left_arm", "right_arm")] {
        if let (Some(a), Some(b)) = (first_away(l), first_away(r)) {
            return Some((a, b));
        }
    }
    None
}

/// The median of the finite values of `v` (NaN if there are none).
pub(crate) fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return f64::NAN;
    }
    // A selection, not a sort: an import takes a few dozen medians over every frame of a take.
    let n = v.len();
    let (lower, &mut upper, _) = v.select_nth_unstable_by(n / 2, f64::total_cmp);
    if n % 2 == 1 {
        upper
    } else {
        let below = lower
            .iter()
            .copied()
            .max_by(f64::total_cmp)
            .unwrap_or(upper);
        0.5 * (below + upper)
    }
}

/// Joints whose channels never change over the motion (and joints without channels).
pub fn static_joints(motion: &Motion) -> Vec<bool> {
    let skeleton = motion.skeleton();
    (0..skeleton.joint_count())
        .map(|j| {
            let first = skeleton.first_channel(j);
            (first..first + skeleton.joint(j).channels.len()).all(|c| is_static(motion.curve(c)))
        })
        .collect()
}

/// True if a curve never changes (within float noise of its magnitude).
fn is_static(curve: &[f32]) -> bool {
    let (lo, hi) = curve
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    curve.is_empty() || hi - lo <= 1e-6 * hi.abs().max(lo.abs()).max(1.0)
}

/// The default weight of the `hands` group's columns in `rotations`.
///
/// Hand and finger orientations are the noisiest columns of a take and say little about a
/// whole-body action. On the retrieval benchmark (design 9.4) any hand weight from 0 to 0.5
/// lifts Bandai's P@10 from 0.786 to 0.800-0.803 and keeps CMU's at 0.972-0.975, so 0.25 sits
/// inside a plateau rather than on a tuned peak. `positions` keeps 1: there the same weight
/// costs Bandai 0.04, because a hand's position carries its whole arm's motion.
pub const ROTATIONS_HAND_WEIGHT: f32 = 0.25;

/// Default matching weights for a feature matrix of `motion`: 0 on the root chain (the pelvis
/// and above: global position and heading say where, not how, someone moves; not in `body`,
/// whose bones all move), 0 on static joints (in `positions` and `body`, on columns
/// that do not change), 0 on velocity columns and, in `angles`, on position channels;
/// [`ROTATIONS_HAND_WEIGHT`] on the hands in `rotations`; 1 elsewhere.
pub fn default_weights(motion: &Motion, matrix: &FeatureMatrix) -> Vec<f32> {
    let root_chain = motion.skeleton().root_chain();
    let stat = static_joints(motion);
    let parts = BodyParts::resolve(motion.skeleton());
    let hands = match matrix.space() {
        FeatureSpace::Rotations => parts.group("hands").unwrap_or(&[]),
        _ => &[],
    };
    // Positions move with every joint above them: a joint whose own rotations are static
    // (ACCAD's hands) still moves with its arm, so these spaces look at the column itself.
    let by_column = matches!(matrix.space(), FeatureSpace::Positions | FeatureSpace::Body);
    let root_off = matrix.space() != FeatureSpace::Body;
    matrix
        .columns()
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let still = if by_column {
                is_static(matrix.column(i))
            } else {
                stat[c.joint]
            };
            let off =
                (root_off && root_chain.contains(&c.joint)) || still || c.velocity || !c.rotation;
            if off {
                0.0
            } else if hands.contains(&c.joint) {
                ROTATIONS_HAND_WEIGHT
            } else {
                1.0
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn velocity_rule() {
        let v = velocity(&[0.0, 1.0, 4.0, 9.0], 0.5);
        assert_eq!(v, vec![2.0, 4.0, 8.0, 10.0]);
        assert_eq!(velocity(&[3.0], 0.1), vec![0.0]);
    }

    #[test]
    fn median_even_odd() {
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(vec![4.0, 1.0, 2.0, 3.0]), 2.5);
        assert_eq!(median(vec![f64::NAN, 5.0, 1.0, f64::INFINITY]), 3.0);
        assert!(median(vec![f64::NAN]).is_nan());
        // The selection agrees with sorting on many lengths.
        for n in 1..60u32 {
            let v: Vec<f64> = (0..n).map(|i| f64::from((i * 37) % 23) - 7.5).collect();
            let mut sorted = v.clone();
            sorted.sort_by(f64::total_cmp);
            let k = sorted.len();
            let want = if k % 2 == 1 {
                sorted[k / 2]
            } else {
                0.5 * (sorted[k / 2 - 1] + sorted[k / 2])
            };
            assert_eq!(median(v).to_bits(), want.to_bits(), "n = {n}");
        }
    }
}
