//! A skeleton animated in a scene format (FBX, glTF) as a [`Motion`].
//!
//! Scene formats give each node a full affine transform (translation, rotation, scale,
//! FBX pre/post-rotations and pivots, non-joint ancestors such as an armature object) where
//! the motion model has BVH's: an offset or position channels, and Euler rotations, no scale.
//! Both readers evaluate every joint's *world* matrix at the rest pose and at each frame;
//! [`bake`] turns those into the motion model the same way for both, so FBX and glTF agree
//! by construction with the forward kinematics of the stored motion: a joint's position is
//! exactly its parent's position plus its parent's world rotation applied to its local
//! translation, and scale (of ancestors or joints) is folded into the translations.

use crate::error::{Error, Result};
use crate::model::motion::Motion;
use crate::model::rotation::{self, Mat3, Vec3};
use crate::model::skeleton::{Axis, ChannelKind, Joint, Skeleton};

/// A 4x4 affine matrix, row-major, for column vectors (`p' = M p`).
pub type Mat4 = [[f64; 4]; 4];

/// The identity transform.
pub const IDENTITY4: Mat4 = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
];

/// Product `a * b` of two affine matrices.
pub fn mul4(a: &Mat4, b: &Mat4) -> Mat4 {
    let mut r = [[0.0; 4]; 4];
    for (i, row) in r.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    r
}

/// The affine matrix of translation `t`, rotation `q` (`[w, x, y, z]`) and scale `s`,
/// applied scale first (glTF's and FBX's TRS order).
pub fn trs(t: Vec3, q: rotation::Quat, s: Vec3) -> Mat4 {
    let r = rotation::from_quat(&normalized(q));
    let mut m = IDENTITY4;
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = r[i][j] * s[j];
        }
        m[i][3] = t[i];
    }
    m
}

fn normalized(q: rotation::Quat) -> rotation::Quat {
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    if n > 1e-12 && n.is_finite() {
        q.map(|v| v / n)
    } else {
        [1.0, 0.0, 0.0, 0.0]
    }
}

/// A joint of a scene skeleton, before ordering.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneJoint {
    /// Its name (made unique, and given one if empty, by [`bake`]).
    pub name: String,
    /// Its parent among the joints (the nearest ancestor node that is a joint).
    pub parent: Option<usize>,
    /// The channels the file asks for (a GLB written by mocapdb records each joint's BVH
    /// channels, so a round trip gives the same curves); `None`: positions where the joint
    /// moves, then `Zrotation Xrotation Yrotation`.
    pub channels: Option<Vec<ChannelKind>>,
    /// The offset of the joint's BVH `End Site`, where the file recorded one.
    pub end_site: Option<[f64; 3]>,
}

impl SceneJoint {
    /// The requested channels when usable: three distinct rotations and none or all three
    /// positions, none twice.
    fn requested(&self) -> Option<&[ChannelKind]> {
        let ch = self.channels.as_deref()?;
        let rotations = ch.iter().filter(|c| c.is_rotation()).count();
        let positions = ch.len() - rotations;
        let distinct = (1..ch.len()).all(|i| !ch[..i].contains(&ch[i]));
        (rotations == 3 && (positions == 0 || positions == 3) && distinct).then_some(ch)
    }

    /// The joint's rotation order: its requested channels', else [`ORDER`].
    fn order(&self) -> [Axis; 3] {
        let Some(ch) = self.requested() else {
            return ORDER;
        };
        let mut axes = ch.iter().filter_map(|c| match c {
            ChannelKind::Rotation(a) => Some(*a),
            ChannelKind::Position(_) => None,
        });
        match (axes.next(), axes.next(), axes.next()) {
            (Some(a), Some(b), Some(c)) => [a, b, c],
            _ => ORDER,
        }
    }
}

/// The rotation (scale removed) and position of a world matrix.
fn rigid(m: &Mat4) -> (Mat3, Vec3) {
    let mut r = [[0.0; 3]; 3];
    for j in 0..3 {
        let n = (0..3).map(|i| m[i][j] * m[i][j]).sum::<f64>().sqrt();
        for i in 0..3 {
            r[i][j] = if n > 1e-12 {
                m[i][j] / n
            } else {
                f64::from(i == j)
            };
        }
    }
    // Re-orthonormalise (shear, rounding): through the quaternion, which is always a rotation.
    let r = rotation::from_quat(&normalized(rotation::to_quat(&r)));
    (r, [m[0][3], m[1][3], m[2][3]])
}

/// Local rotation and translation of each joint in its parent's frame, with world
/// rotations taken relative to the rest pose's (`rest_inv[j]` = the rest world rotation,
/// transposed): BVH's convention, where every joint's rotation is the identity at rest and
/// offsets are world-aligned, so a take's rotation curves mean the same whichever format
/// it came from.
fn locals(joints: &[SceneJoint], world: &[Mat4], rest_inv: &[Mat3]) -> Vec<(Mat3, Vec3)> {
    let rigid: Vec<(Mat3, Vec3)> = world
        .iter()
        .zip(rest_inv)
        .map(|(m, g)| {
            let (r, p) = rigid(m);
            (rotation::mul(&r, g), p)
        })
        .collect();
    joints
        .iter()
        .enumerate()
        .map(|(j, joint)| match joint.parent {
            None => rigid[j],
            Some(p) => {
                let rt = rotation::transpose(&rigid[p].0);
                let d = [0, 1, 2].map(|i| rigid[j].1[i] - rigid[p].1[i]);
                (rotation::mul(&rt, &rigid[j].0), rotation::apply(&rt, &d))
            }
        })
        .collect()
}

/// Depth-first pre-order of the joints (children in their given order); an error on a
/// parent index out of range or a cycle.
fn preorder(joints: &[SceneJoint]) -> Result<Vec<usize>> {
    let mut children = vec![Vec::new(); joints.len()];
    let mut roots = Vec::new();
    for (j, joint) in joints.iter().enumerate() {
        match joint.parent {
            Some(p) if p < joints.len() && p != j => children[p].push(j),
            Some(_) => {
                return Err(Error::InvalidSkeleton(format!(
                    "joint '{}' has a parent that is not a joint",
                    joint.name
                )));
            }
            None => roots.push(j),
        }
    }
    let mut order = Vec::with_capacity(joints.len());
    let mut stack: Vec<usize> = roots.into_iter().rev().collect();
    while let Some(j) = stack.pop() {
        order.push(j);
        stack.extend(children[j].iter().rev());
    }
    if order.len() != joints.len() {
        return Err(Error::InvalidSkeleton(
            "the joints' parent links form a cycle".into(),
        ));
    }
    Ok(order)
}

/// Unique, non-empty names: an empty name becomes `joint<i>` (its index in the file's
/// joint list, so it is stable), a repeated one gets `_<i>`.
fn unique_names(joints: &[SceneJoint]) -> Vec<String> {
    let mut seen = std::collections::HashSet::new();
    joints
        .iter()
        .enumerate()
        .map(|(i, j)| {
            let base = if j.name.trim().is_empty() {
                format!("joint{i}")
            } else {
                j.name.clone()
            };
            let name = if seen.contains(&base) {
                format!("{base}_{i}")
            } else {
                base
            };
            seen.insert(name.clone());
            name
        })
        .collect()
}

/// A scene file's bytes (bounded like every motion file) and the stem its motions are named
/// after (`fallback` for a path without one).
pub(crate) fn read_scene(path: &std::path::Path, fallback: &str) -> Result<(Vec<u8>, String)> {
    let bytes = super::read_file(path)?;
    let stem = path.file_stem().map_or_else(
        || fallback.to_string(),
        |s| s.to_string_lossy().into_owned(),
    );
    Ok((bytes, stem))
}

/// The motions of a scene file, each recording the file it was read from.
pub(crate) fn sourced(
    mut motions: Vec<Motion>,
    path: &std::path::Path,
    bytes: &[u8],
) -> Vec<Motion> {
    let source = super::source::source_of(path, bytes);
    for m in &mut motions {
        m.set_source(Some(source.clone()));
    }
    motions
}

/// A reader's error about a file's content, prefixed with the file's path.
pub(crate) fn in_file(path: &std::path::Path, e: Error) -> Error {
    match e {
        Error::InvalidMotion(m) => Error::InvalidMotion(format!("{}: {m}", path.display())),
        Error::InvalidSkeleton(m) => Error::InvalidSkeleton(format!("{}: {m}", path.display())),
        e => e,
    }
}

/// The motion names of a file's takes or clips: the stem for one; `stem/take` for several,
/// with a prefix that every take shares up to a `|` (Blender's `Armature|`) left out, and
/// an empty or repeated take name replaced by its number.
pub fn motion_names(stem: &str, takes: &[&str]) -> Vec<String> {
    if takes.len() == 1 {
        return vec![stem.to_string()];
    }
    let prefix = takes
        .first()
        .and_then(|t| t.rfind('|').map(|i| &t[..=i]))
        .filter(|p| takes.iter().all(|t| t.starts_with(p)))
        .unwrap_or("");
    let mut seen = std::collections::HashSet::new();
    takes
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let t = &t[prefix.len()..];
            let t = if t.trim().is_empty() || seen.contains(t) {
                format!("{}", i + 1)
            } else {
                t.to_string()
            };
            seen.insert(t.clone());
            format!("{stem}/{t}")
        })
        .collect()
}

/// The rotation order of baked joints: BVH's most common (CMU's), so a BVH export of an
/// FBX or glTF take reads like a CMU file.
const ORDER: [Axis; 3] = [Axis::Z, Axis::X, Axis::Y];

/// Most joint-frames (joints x frames, over all takes of a file) one bake holds: 24 bytes
/// each while the skeleton's layout is decided, so at most about 2.4 GB, whatever time span
/// or frame rate a hostile file claims.
pub const MAX_JOINT_FRAMES: usize = 100_000_000;

/// The largest offset or translation accepted (in the file's units converted to metres, or
/// glTF's): far beyond any body or stage, far inside `f32`'s range.
pub const MAX_LENGTH: f64 = 1e12;

/// Most frames one take may bake to (a day at 120 fps is 10 M frames; a hostile time span
/// or frame rate should not allocate without bound).
pub const MAX_BAKED_FRAMES: usize = 10_000_000;

/// Frames of a span of `seconds` at `rate`: both ends included (a key time stored as
/// float32 may fall a hair short of its frame, so a thousandth of a frame counts as whole).
pub(crate) fn frame_count(seconds: f64, rate: f64) -> Result<usize> {
    let n = (seconds * rate + 1e-3).floor() + 1.0;
    if !(n.is_finite() && n >= 1.0 && n <= MAX_BAKED_FRAMES as f64) {
        return Err(Error::InvalidMotion(format!(
            "a take of {seconds} s at {rate} fps would bake to more than {MAX_BAKED_FRAMES} frames"
        )));
    }
    Ok(n as usize)
}

/// One take of a scene skeleton: every joint's world matrix at each frame, evaluated on
/// demand (so a long take is never held as matrices).
pub struct Take<'a> {
    /// The motion's name.
    pub name: String,
    /// Frames.
    pub frames: usize,
    /// Seconds per frame.
    pub frame_time: f64,
    /// The world matrices of frame `f`, joint by joint.
    pub world: Box<dyn Fn(usize) -> Vec<Mat4> + 'a>,
}

/// A take's local transforms, frame-major: Euler angles (continuous) and translation.
type Locals = Vec<[f32; 6]>;

/// Builds the motions of `joints`' takes from their world matrices at rest and at each
/// frame. Rotations are relative to the rest pose (the identity at rest, as in BVH),
/// offsets the rest pose's world-aligned bone vectors. All takes share one skeleton (one
/// skeleton group): roots get position channels, another joint gets them where its local
/// translation moves away from its rest offset (by more than a thousandth of the longest
/// rest offset) in any take; every joint gets `Zrotation Xrotation Yrotation`, each frame's
/// Euler angles chosen nearest the frame before (the two equivalent solutions and whole
/// turns), so curves stay continuous through fast turns and near gimbal lock.
pub fn bake(joints: &[SceneJoint], rest: &[Mat4], takes: &[Take<'_>]) -> Result<Vec<Motion>> {
    let total = takes.iter().map(|t| t.frames).sum::<usize>();
    if total.saturating_mul(joints.len()) > MAX_JOINT_FRAMES {
        return Err(Error::InvalidMotion(format!(
            "{} joints x {total} frames is more than the {MAX_JOINT_FRAMES} joint-frames one file may bake to",
            joints.len()
        )));
    }
    if rest.len() != joints.len() {
        return Err(Error::InvalidMotion(
            "the rest pose does not give every joint a transform".into(),
        ));
    }
    let order = preorder(joints)?;
    let rest_inv: Vec<Mat3> = rest
        .iter()
        .map(|m| rotation::transpose(&rigid(m).0))
        .collect();
    let rest_local = locals(joints, rest, &rest_inv);
    // Offsets are kept as f64 but curves, BVH and glTF hold f32: a file whose rest pose
    // leaves f32's range (found by cargo-fuzz) is refused rather than turned into infinities.
    if let Some(j) = rest_local
        .iter()
        .position(|(_, t)| t.iter().any(|v| !v.is_finite() || v.abs() > MAX_LENGTH))
    {
        return Err(Error::InvalidSkeleton(format!(
            "joint '{}' sits {:e} units from its parent: beyond any body (limit {MAX_LENGTH:e})",
            joints[j].name,
            rest_local[j].1.iter().map(|v| v.abs()).fold(0.0, f64::max)
        )));
    }
    let local = takes
        .iter()
        .map(|t| take_locals(joints, t, &rest_inv))
        .collect::<Result<Vec<Locals>>>()?;
    let longest = rest_local
        .iter()
        .map(|(_, t)| t.iter().map(|v| v * v).sum::<f64>().sqrt())
        .fold(0.0, f64::max);
    let n = joints.len();
    let moves = |j: usize| {
        joints[j].parent.is_none()
            || local
                .iter()
                .flat_map(|l| l.iter().skip(j).step_by(n))
                .any(|v| {
                    let d = (0..3).map(|i| (f64::from(v[3 + i]) - rest_local[j].1[i]).abs());
                    d.fold(0.0, f64::max) > 1e-3 * longest.max(1e-9)
                })
    };
    let moving: Vec<bool> = order
        .iter()
        .map(|&j| match joints[j].requested() {
            Some(ch) => ch.iter().any(|c| !c.is_rotation()),
            None => moves(j),
        })
        .collect();
    let skeleton = skeleton_of(joints, &order, &rest_local, &moving)?;
    takes
        .iter()
        .zip(&local)
        .map(|(take, local)| {
            let curves = curves_of(&skeleton, &order, local, n);
            Motion::new(
                &take.name,
                skeleton.clone(),
                take.frame_time,
                take.frames,
                curves,
            )
        })
        .collect()
}

/// Evaluates a take frame by frame into its local transforms.
fn take_locals(joints: &[SceneJoint], take: &Take<'_>, rest_inv: &[Mat3]) -> Result<Locals> {
    let n = joints.len();
    let mut out = Vec::with_capacity(take.frames * n);
    let mut prev: Vec<Option<Vec3>> = vec![None; n];
    for f in 0..take.frames {
        let world = (take.world)(f);
        if world.len() != n {
            return Err(Error::InvalidMotion(format!(
                "{}: frame {f} does not give every joint a transform",
                take.name
            )));
        }
        for (j, (r, t)) in locals(joints, &world, rest_inv).into_iter().enumerate() {
            let e = euler_near(&r, joints[j].order(), prev[j]);
            prev[j] = Some(e);
            out.push([e[0], e[1], e[2], t[0], t[1], t[2]].map(|v| v as f32));
        }
    }
    Ok(out)
}

/// The skeleton of the joints in `order` (`moving[i]`: joint `order[i]` gets positions).
fn skeleton_of(
    joints: &[SceneJoint],
    order: &[usize],
    rest_local: &[(Mat3, Vec3)],
    moving: &[bool],
) -> Result<Skeleton> {
    let names = unique_names(joints);
    let mut index = vec![0; joints.len()];
    for (new, &old) in order.iter().enumerate() {
        index[old] = new;
    }
    let mut out = Vec::with_capacity(joints.len());
    for (&j, &positions) in order.iter().zip(moving) {
        let channels = match joints[j].requested() {
            Some(ch) => ch.to_vec(),
            None => {
                let mut channels = Vec::with_capacity(6);
                if positions {
                    channels.extend([Axis::X, Axis::Y, Axis::Z].map(ChannelKind::Position));
                }
                channels.extend(ORDER.map(ChannelKind::Rotation));
                channels
            }
        };
        out.push(Joint {
            name: names[j].clone(),
            parent: joints[j].parent.map(|p| index[p]),
            offset: rest_local[j].1,
            channels,
            end_site: joints[j].end_site,
        });
    }
    Skeleton::new(out)
}

/// Channel-major curves of one take's local transforms (`local[f * joints + j]`: Euler
/// angles in the joint's rotation order, then the translation).
fn curves_of(skeleton: &Skeleton, order: &[usize], local: &[[f32; 6]], joints: usize) -> Vec<f32> {
    let n = local.len() / joints.max(1);
    let mut curves = vec![0.0f32; skeleton.channel_count() * n];
    for (new, &j) in order.iter().enumerate() {
        let mut rotation = 0;
        let first = skeleton.first_channel(new);
        for (c, kind) in (first..).zip(&skeleton.joint(new).channels) {
            let k = match kind {
                ChannelKind::Position(a) => 3 + a.index(),
                ChannelKind::Rotation(_) => {
                    rotation += 1;
                    rotation - 1
                }
            };
            for f in 0..n {
                curves[c * n + f] = local[f * joints + j][k];
            }
        }
    }
    curves
}

/// The Euler angles of `m` in `order` nearest `prev` (degrees): of the two equivalent
/// solutions, each moved by whole turns next to `prev`, the one that moves least.
fn euler_near(m: &Mat3, order: [Axis; 3], prev: Option<Vec3>) -> Vec3 {
    let [a, b, c] = rotation::to_euler(m, order);
    let Some(p) = prev else { return [a, b, c] };
    let near = |x: f64, r: f64| x + 360.0 * ((r - x) / 360.0).round();
    let candidates = [[a, b, c], [a + 180.0, 180.0 - b, c + 180.0]];
    let fitted = candidates.map(|e| [near(e[0], p[0]), near(e[1], p[1]), near(e[2], p[2])]);
    let cost = |e: &Vec3| (0..3).map(|i| (e[i] - p[i]).abs()).sum::<f64>();
    if cost(&fitted[1]) < cost(&fitted[0]) {
        fitted[1]
    } else {
        fitted[0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::kinematics::joint_positions;

    fn chain() -> Vec<SceneJoint> {
        vec![
            SceneJoint {
                name: "hips".into(),
                parent: None,
                channels: None,
                end_site: None,
            },
            SceneJoint {
                name: String::new(),
                parent: Some(0),
                channels: None,
                end_site: None,
            },
            SceneJoint {
                name: "hips".into(),
                parent: Some(1),
                channels: None,
                end_site: None,
            },
        ]
    }

    fn one(joints: &[SceneJoint], rest: &[Mat4], frames: Vec<Vec<Mat4>>) -> Motion {
        let take = Take {
            name: "t".into(),
            frames: frames.len(),
            frame_time: 1.0 / 30.0,
            world: Box::new(move |f| frames[f].clone()),
        };
        bake(joints, rest, &[take]).unwrap().remove(0)
    }

    fn world(turn: f64, scale: f64) -> Vec<Mat4> {
        let q = |deg: f64| {
            let h = deg.to_radians() / 2.0;
            [h.cos(), 0.0, h.sin(), 0.0]
        };
        let root = trs([1.0, 2.0, 3.0], q(turn), [scale; 3]);
        let mid = mul4(&root, &trs([0.0, 1.0, 0.0], q(2.0 * turn), [1.0; 3]));
        let tip = mul4(&mid, &trs([0.0, 0.0, 1.0], q(0.0), [1.0; 3]));
        vec![root, mid, tip]
    }

    #[test]
    fn positions_survive_scale_and_names_are_made_unique() {
        let frames: Vec<Vec<Mat4>> = (0..50).map(|f| world(f as f64 * 9.0, 0.5)).collect();
        let m = one(&chain(), &world(0.0, 0.5), frames.clone());
        let names: Vec<&str> = m
            .skeleton()
            .joints()
            .iter()
            .map(|j| j.name.as_str())
            .collect();
        assert_eq!(names, ["hips", "joint1", "hips_2"]);
        let fk = joint_positions(&m);
        for (f, frame) in frames.iter().enumerate() {
            for (j, w) in frame.iter().enumerate() {
                let p = fk[f * 3 + j];
                for i in 0..3 {
                    assert!((p[i] - w[i][3]).abs() < 1e-4, "frame {f} joint {j}");
                }
            }
        }
    }

    #[test]
    fn a_full_turn_stays_continuous() {
        let frames: Vec<Vec<Mat4>> = (0..80).map(|f| world(f as f64 * 10.0, 1.0)).collect();
        let m = one(&chain(), &world(0.0, 1.0), frames);
        for c in 0..m.skeleton().channel_count() {
            let v = m.curve(c);
            assert!(
                v.windows(2).all(|w| (w[1] - w[0]).abs() < 30.0),
                "channel {c}"
            );
        }
    }

    #[test]
    fn a_cycle_is_an_error() {
        let mut j = chain();
        j[0].parent = Some(2);
        let take = Take {
            name: "t".into(),
            frames: 1,
            frame_time: 0.1,
            world: Box::new(|_| world(0.0, 1.0)),
        };
        let r = bake(&j, &world(0.0, 1.0), &[take]);
        assert!(matches!(r, Err(Error::InvalidSkeleton(_))));
    }
}
