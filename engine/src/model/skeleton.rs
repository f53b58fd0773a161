//! Skeletons: the joint tree, rest offsets and the channel list in file order.

use crate::error::{Error, Result};
use std::fmt;

/// Index of a joint in [`Skeleton::joints`]. Parents always have smaller indices than children.
pub type JointId = usize;

/// A coordinate axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Axis {
    /// The X axis.
    X,
    /// The Y axis (up, in BVH and ASF conventions).
    Y,
    /// The Z axis.
    Z,
}

impl Axis {
    /// 0 for X, 1 for Y, 2 for Z.
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }

    /// Upper-case letter of the axis.
    pub fn letter(self) -> char {
        match self {
            Axis::X => 'X',
            Axis::Y => 'Y',
            Axis::Z => 'Z',
        }
    }
}

/// One animated degree of freedom of a joint, named as BVH names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ChannelKind {
    /// Translation along an axis; replaces that component of the joint's OFFSET.
    Position(Axis),
    /// Rotation about an axis, in degrees.
    Rotation(Axis),
}

impl ChannelKind {
    /// The BVH spelling: `Xposition`, `Zrotation`, ...
    pub fn bvh_name(self) -> &'static str {
        match self {
            ChannelKind::Position(Axis::X) => "Xposition",
            ChannelKind::Position(Axis::Y) => "Yposition",
            ChannelKind::Position(Axis::Z) => "Zposition",
            ChannelKind::Rotation(Axis::X) => "Xrotation",
            ChannelKind::Rotation(Axis::Y) => "Yrotation",
            ChannelKind::Rotation(Axis::Z) => "Zrotation",
        }
    }

    /// Parses a BVH channel name, case-insensitively.
    pub fn from_bvh_name(s: &str) -> Option<ChannelKind> {
        let lower = s.to_ascii_lowercase();
        let (axis, rest) = lower.split_at_checked(1)?;
        let axis = match axis {
            "x" => Axis::X,
            "y" => Axis::Y,
            "z" => Axis::Z,
            _ => return None,
        };
        match rest {
            "position" => Some(ChannelKind::Position(axis)),
            "rotation" => Some(ChannelKind::Rotation(axis)),
            _ => None,
        }
    }

    /// True for rotation channels.
    pub fn is_rotation(self) -> bool {
        matches!(self, ChannelKind::Rotation(_))
    }
}

impl fmt::Display for ChannelKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.bvh_name())
    }
}

/// A joint of the skeleton.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Unique name.
    pub name: String,
    /// Parent joint, `None` for a root.
    pub parent: Option<JointId>,
    /// Rest translation from the parent joint, in the parent's frame (BVH `OFFSET`).
    pub offset: [f64; 3],
    /// Animated channels in file order. Rotation channels compose intrinsically in this order.
    pub channels: Vec<ChannelKind>,
    /// Offset of the `End Site` below this joint, if it has one.
    pub end_site: Option<[f64; 3]>,
}

impl Joint {
    /// The axes of the rotation channels in the order they compose (the rotation order).
    pub fn rotation_order(&self) -> Vec<Axis> {
        self.channels
            .iter()
            .filter_map(|c| match c {
                ChannelKind::Rotation(a) => Some(*a),
                ChannelKind::Position(_) => None,
            })
            .collect()
    }
}

/// A reference to one channel: its joint and kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Channel {
    /// The joint the channel animates.
    pub joint: JointId,
    /// What the channel animates.
    pub kind: ChannelKind,
}

/// The joint tree of a motion, with its channel list in file order.
///
/// Invariants (checked by [`Skeleton::new`]): names are unique and non-empty, joints are
/// listed in depth-first pre-order (the order of a BVH file: every joint comes right after its
/// parent's earlier subtrees, so a BVH writer never reorders channels), no joint has the same
/// channel twice, offsets are finite.
#[derive(Debug, Clone, PartialEq)]
pub struct Skeleton {
    joints: Vec<Joint>,
    channels: Vec<Channel>,
    first_channel: Vec<usize>,
    children: Vec<Vec<JointId>>,
}

impl Skeleton {
    /// Builds a skeleton from joints listed in depth-first pre-order.
    pub fn new(joints: Vec<Joint>) -> Result<Skeleton> {
        if joints.is_empty() {
            return Err(Error::InvalidSkeleton(
                "a skeleton needs at least one joint".into(),
            ));
        }
        let mut names = std::collections::HashSet::new();
        let mut channels = Vec::new();
        let mut first_channel = Vec::with_capacity(joints.len());
        let mut children = vec![Vec::new(); joints.len()];
        // The ancestor chain of the previous joint: a pre-order parent must be on it.
        let mut chain: Vec<JointId> = Vec::new();
        for (id, joint) in joints.iter().enumerate() {
            if joint.name.is_empty() {
                return Err(Error::InvalidSkeleton(format!(
                    "joint {id} has an empty name"
                )));
            }
            if !names.insert(joint.name.as_str()) {
                return Err(Error::InvalidSkeleton(format!(
                    "joint name '{}' is used twice",
                    joint.name
                )));
            }
            if let Some(p) = joint.parent {
                if p >= id {
                    return Err(Error::InvalidSkeleton(format!(
                        "joint '{}' is listed before its parent",
                        joint.name
                    )));
                }
                while chain.last().is_some_and(|&top| top != p) {
                    chain.pop();
                }
                if chain.is_empty() {
                    return Err(Error::InvalidSkeleton(format!(
                        "joint '{}' is not in depth-first order: its parent '{}' \
                         is not an ancestor of the joint listed before it",
                        joint.name, joints[p].name
                    )));
                }
                children[p].push(id);
            } else {
                chain.clear();
            }
            chain.push(id);
            for (i, c) in joint.channels.iter().enumerate() {
                if joint.channels[..i].contains(c) {
                    return Err(Error::InvalidSkeleton(format!(
                        "joint '{}' has channel {} twice",
                        joint.name, c
                    )));
                }
            }
            let all_finite = joint.offset.iter().chain(joint.end_site.iter().flatten());
            if all_finite.clone().any(|v| !v.is_finite()) {
                return Err(Error::InvalidSkeleton(format!(
                    "joint '{}' has a non-finite offset",
                    joint.name
                )));
            }
            first_channel.push(channels.len());
            channels.extend(
                joint
                    .channels
                    .iter()
                    .map(|&kind| Channel { joint: id, kind }),
            );
        }
        Ok(Skeleton {
            joints,
            channels,
            first_channel,
            children,
        })
    }

    /// All joints, parents first.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// One joint.
    pub fn joint(&self, id: JointId) -> &Joint {
        &self.joints[id]
    }

    /// Number of joints.
    pub fn joint_count(&self) -> usize {
        self.joints.len()
    }

    /// Children of a joint in file order.
    pub fn children(&self, id: JointId) -> &[JointId] {
        &self.children[id]
    }

    /// Finds a joint by exact name.
    pub fn find_joint(&self, name: &str) -> Option<JointId> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Every channel in file order (the order of values on a BVH frame line).
    pub fn channels(&self) -> &[Channel] {
        &self.channels
    }

    /// Number of channels.
    pub fn channel_count(&self) -> usize {
        self.channels.len()
    }

    /// Index of the first channel of a joint (its channels are consecutive).
    pub fn first_channel(&self, id: JointId) -> usize {
        self.first_channel[id]
    }

    /// `Joint.Kind`, e.g. `LeftUpLeg.Zrotation`.
    pub fn channel_name(&self, index: usize) -> String {
        let c = self.channels[index];
        format!("{}.{}", self.joints[c.joint].name, c.kind)
    }

    /// Finds a channel by its `Joint.Kind` name.
    pub fn find_channel(&self, name: &str) -> Option<usize> {
        let (joint, kind) = name.rsplit_once('.')?;
        let joint = self.find_joint(joint)?;
        let kind = ChannelKind::from_bvh_name(kind)?;
        let first = self.first_channel[joint];
        self.joints[joint]
            .channels
            .iter()
            .position(|&k| k == kind)
            .map(|i| first + i)
    }

    /// The body's root: the pelvis, taken as the first joint (in file order) with more than one
    /// child. BVH files often put a static node above it (Bandai's `joint_Root`); the pelvis is
    /// where the legs and the spine meet, which is what "root motion" means for matching.
    /// Falls back to the first joint for chains without branches.
    pub fn pelvis(&self) -> JointId {
        (0..self.joints.len())
            .find(|&j| self.children[j].len() > 1)
            .unwrap_or(0)
    }

    /// The pelvis and every joint above it: the joints that carry global position and heading.
    pub fn root_chain(&self) -> Vec<JointId> {
        let mut chain = Vec::new();
        let mut j = Some(self.pelvis());
        while let Some(id) = j {
            chain.push(id);
            j = self.joints[id].parent;
        }
        chain.reverse();
        chain
    }

    /// True if `joint` is `ancestor` or lies below it.
    pub fn is_descendant(&self, joint: JointId, ancestor: JointId) -> bool {
        let mut j = Some(joint);
        while let Some(id) = j {
            if id == ancestor {
                return true;
            }
            j = self.joints[id].parent;
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn joint(name: &str, parent: Option<JointId>) -> Joint {
        Joint {
            name: name.into(),
            parent,
            offset: [0.0; 3],
            channels: vec![ChannelKind::Rotation(Axis::X)],
            end_site: None,
        }
    }

    #[test]
    fn rejects_what_bvh_cannot_express() {
        // a -> b -> c, a -> d is pre-order; a -> b, a -> c, b -> d is not.
        let ok = Skeleton::new(vec![
            joint("a", None),
            joint("b", Some(0)),
            joint("c", Some(1)),
            joint("d", Some(0)),
        ]);
        assert!(ok.is_ok());
        let bad = Skeleton::new(vec![
            joint("a", None),
            joint("b", Some(0)),
            joint("c", Some(0)),
            joint("d", Some(1)),
        ]);
        assert!(matches!(bad, Err(Error::InvalidSkeleton(m)) if m.contains("depth-first")));
        let dup = Skeleton::new(vec![joint("a", None), joint("a", Some(0))]);
        assert!(matches!(dup, Err(Error::InvalidSkeleton(m)) if m.contains("twice")));
        let later = Skeleton::new(vec![joint("a", Some(1)), joint("b", None)]);
        assert!(later.is_err());
        assert!(Skeleton::new(vec![]).is_err());
    }

    #[test]
    fn names_and_pelvis() {
        let s = Skeleton::new(vec![
            joint("top", None),
            joint("hips", Some(0)),
            joint("l", Some(1)),
            joint("r", Some(1)),
        ])
        .unwrap();
        assert_eq!(s.pelvis(), 1);
        assert_eq!(s.root_chain(), vec![0, 1]);
        assert_eq!(s.channel_name(2), "l.Xrotation");
        assert_eq!(s.find_channel("r.Xrotation"), Some(3));
        assert_eq!(s.find_channel("r.Yrotation"), None);
    }
}
