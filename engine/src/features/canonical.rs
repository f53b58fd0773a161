//! The canonical body: every humanoid skeleton mapped onto one joint set, so motions of
//! different rigs compare in the `body` space (docs/design.md 9.11).
//!
//! The set is the 22 joints research uses (SMPL's first 22, in SMPL's order). A rig's joints
//! are resolved in three steps:
//!
//! 1. **Names.** Each joint name is split into a side (`Left`/`l`/`_L`/` L `/`left_` ...) and
//!    the rest, lower-cased without separators; the rest is looked up per canonical joint in
//!    the words the known conventions use (CMU MotionBuilder, 3dsMax, Daz and ASF, Bandai,
//!    Mixamo, Rokoko, 3ds Max Biped, SMPL). Two words mean different joints in different
//!    rigs and are settled by what else the side has: `Shoulder` is the collar where an
//!    `Arm`/`UpperArm`/`Humerus`/`Shldr` exists (MotionBuilder, Mixamo, Bandai) and the
//!    shoulder where a `Collar`/`Clavicle` does (3dsMax); `Foot` is the ankle unless an
//!    `Ankle` exists (SMPL, whose `foot` is the toe).
//! 2. **The tree.** The spine is the path from the pelvis to the head: `spine3` is the joint
//!    the collars hang from, `neck` the next one up, `spine1` and `spine2` the first and last
//!    joints between the pelvis and `spine3`. A limb whose names say nothing is read from the
//!    tree and rest pose: the pelvis's two lowest branches are the legs, the spine's two
//!    side branches the arms, left the one at +X (the BVH convention of a body facing +Z).
//! 3. **Stand-ins** for what a rig lacks: a missing `spine2` is the midpoint of `spine1` and
//!    `spine3` (Daz and Bandai have one joint there), a missing `spine1` the midpoint of the
//!    pelvis and `spine3`, a missing `neck` the midpoint of `spine3` and the head, a missing
//!    `foot` the ankle's end site (Daz ends the leg at the ankle), a missing collar the
//!    midpoint of `spine3` and the shoulder. A rig without a hip, knee, ankle, shoulder,
//!    elbow, wrist or head on either side has no `body` space.
//!
//! A user overrides any of this per skeleton with `MAP JOINT "lShldr" TO left_shoulder FOR
//! SKELETON OF "07_01"`: the database keeps every skeleton's corrections in one record
//! ([`SkeletonMaps`]), and every mapping of a skeleton applies them first
//! ([`CanonicalMap::resolve_with`]).

use crate::model::skeleton::{JointId, Skeleton};
use std::fmt;

/// The canonical joints, in SMPL's order.
pub const CANONICAL_JOINTS: [&str; 22] = [
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
];

/// Indices into [`CANONICAL_JOINTS`].
#[allow(missing_docs)]
pub mod joint {
    pub const PELVIS: usize = 0;
    pub const LEFT_HIP: usize = 1;
    pub const RIGHT_HIP: usize = 2;
    pub const SPINE1: usize = 3;
    pub const LEFT_KNEE: usize = 4;
    pub const RIGHT_KNEE: usize = 5;
    pub const SPINE2: usize = 6;
    pub const LEFT_ANKLE: usize = 7;
    pub const RIGHT_ANKLE: usize = 8;
    pub const SPINE3: usize = 9;
    pub const LEFT_FOOT: usize = 10;
    pub const RIGHT_FOOT: usize = 11;
    pub const NECK: usize = 12;
    pub const LEFT_COLLAR: usize = 13;
    pub const RIGHT_COLLAR: usize = 14;
    pub const HEAD: usize = 15;
    pub const LEFT_SHOULDER: usize = 16;
    pub const RIGHT_SHOULDER: usize = 17;
    pub const LEFT_ELBOW: usize = 18;
    pub const RIGHT_ELBOW: usize = 19;
    pub const LEFT_WRIST: usize = 20;
    pub const RIGHT_WRIST: usize = 21;
}

/// The index of a canonical joint by name (case-insensitive).
pub fn canonical_index(name: &str) -> Option<usize> {
    CANONICAL_JOINTS
        .iter()
        .position(|c| c.eq_ignore_ascii_case(name))
}

/// The canonical joints of a body-part group (see [`crate::BodyParts`]'s group names), or
/// `None` for a name that is not a group. The `body` space resolves `WEIGHTS (legs = 2)` and
/// its index directions with these, so a group means the same joints on every rig.
pub fn canonical_group(group: &str) -> Option<Vec<usize>> {
    use joint::*;
    let left_leg = [LEFT_HIP, LEFT_KNEE, LEFT_ANKLE, LEFT_FOOT];
    let right_leg = [RIGHT_HIP, RIGHT_KNEE, RIGHT_ANKLE, RIGHT_FOOT];
    let left_arm = [LEFT_COLLAR, LEFT_SHOULDER, LEFT_ELBOW, LEFT_WRIST];
    let right_arm = [RIGHT_COLLAR, RIGHT_SHOULDER, RIGHT_ELBOW, RIGHT_WRIST];
    let cat = |a: &[usize], b: &[usize]| [a, b].concat();
    Some(match group.to_ascii_lowercase().as_str() {
        "root" => vec![PELVIS],
        "torso" => vec![SPINE1, SPINE2, SPINE3, NECK],
        "head" => vec![HEAD],
        "left_arm" => left_arm.to_vec(),
        "right_arm" => right_arm.to_vec(),
        "arms" => cat(&left_arm, &right_arm),
        "left_hand" => vec![LEFT_WRIST],
        "right_hand" => vec![RIGHT_WRIST],
        "hands" => vec![LEFT_WRIST, RIGHT_WRIST],
        "left_leg" => left_leg.to_vec(),
        "right_leg" => right_leg.to_vec(),
        "legs" => cat(&left_leg, &right_leg),
        "left_foot" => vec![LEFT_ANKLE, LEFT_FOOT],
        "right_foot" => vec![RIGHT_ANKLE, RIGHT_FOOT],
        "feet" => vec![LEFT_ANKLE, LEFT_FOOT, RIGHT_ANKLE, RIGHT_FOOT],
        _ => return None,
    })
}

/// The canonical joint a `body` column describes (`left_knee.py` is `left_knee`'s).
pub fn column_joint(column: &str) -> Option<usize> {
    canonical_index(column.split('.').next()?)
}

/// The `MAP JOINT` corrections of every skeleton: for each skeleton (by [`skeleton_key`]),
/// the rig joints the user put at canonical joints, by name. Stored as JSON in one database
/// record, so one read gives every skeleton's.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct SkeletonMaps {
    /// Skeleton key to `(rig joint, canonical joint)` pairs, in the order they were set.
    pub skeletons: std::collections::BTreeMap<String, Vec<(String, String)>>,
}

impl SkeletonMaps {
    /// The overrides of `skeleton`, as `(joint id, canonical index)` (pairs naming a joint
    /// or canonical joint that does not exist are left out).
    pub fn overrides(&self, skeleton: &Skeleton) -> Vec<(JointId, usize)> {
        let Some(pairs) = self.skeletons.get(&skeleton_key(skeleton)) else {
            return Vec::new();
        };
        pairs
            .iter()
            .filter_map(|(j, c)| Some((skeleton.find_joint(j)?, canonical_index(c)?)))
            .collect()
    }

    /// The canonical body of `skeleton` with its overrides.
    pub fn map_of(&self, skeleton: &Skeleton) -> CanonicalMap {
        CanonicalMap::resolve_with(skeleton, &self.overrides(skeleton))
    }

    /// Puts canonical joint `canonical` at rig joint `joint` of `skeleton`: a joint holds one
    /// canonical role, and a role one joint, so earlier pairs naming either are dropped.
    pub fn set(&mut self, skeleton: &Skeleton, joint: &str, canonical: &str) {
        let pairs = self.skeletons.entry(skeleton_key(skeleton)).or_default();
        pairs.retain(|(j, c)| j != joint && !c.eq_ignore_ascii_case(canonical));
        pairs.push((joint.to_string(), canonical.to_ascii_lowercase()));
    }
}

/// A skeleton's identity for [`SkeletonMaps`]: FNV-1a of its joint names and parents, hex.
pub fn skeleton_key(skeleton: &Skeleton) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for j in skeleton.joints() {
        let parent = j.parent.map_or(u32::MAX, |p| p as u32);
        for &b in j
            .name
            .as_bytes()
            .iter()
            .chain(&parent.to_le_bytes())
            .chain(b"\n")
        {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    format!("{h:016x}")
}

/// Where a canonical joint is on a rig.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Slot {
    /// At a joint of the rig.
    Joint(JointId),
    /// At the end site below a joint.
    EndSite(JointId),
    /// Halfway between two joints.
    Between(JointId, JointId),
}

impl Slot {
    /// The rig joint the slot is named by (the first of a pair).
    pub fn joint(self) -> JointId {
        match self {
            Slot::Joint(j) | Slot::EndSite(j) | Slot::Between(j, _) => j,
        }
    }

    /// The slot as the user reads it (`lShldr`, `end site of lFoot`, `between a and b`).
    pub fn describe(self, skeleton: &Skeleton) -> String {
        let n = |j: JointId| skeleton.joint(j).name.clone();
        match self {
            Slot::Joint(j) => n(j),
            Slot::EndSite(j) => format!("end site of {}", n(j)),
            Slot::Between(a, b) => format!("between {} and {}", n(a), n(b)),
        }
    }
}

/// How a canonical joint was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Found {
    /// From the joint's name.
    Name,
    /// From the skeleton's tree and rest pose.
    Tree,
    /// A stand-in for a joint the rig lacks.
    StandIn,
    /// Set by a `MAP JOINT` statement (or a caller of [`CanonicalMap::resolve_with`]).
    User,
}

impl fmt::Display for Found {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Found::Name => "name",
            Found::Tree => "tree",
            Found::StandIn => "stand-in",
            Found::User => "MAP JOINT",
        })
    }
}

/// A skeleton's canonical joints.
#[derive(Debug, Clone, PartialEq)]
pub struct CanonicalMap {
    slots: [Option<(Slot, Found)>; 22],
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    Left,
    Right,
    Centre,
}

/// A joint name split into its side and the rest, lower-cased, without namespace, rig prefix
/// or separators.
fn split_name(name: &str) -> (Side, String) {
    let base = name.rsplit([':', '|']).next().unwrap_or(name);
    let lower = base.to_ascii_lowercase();
    let tokens: Vec<&str> = lower
        .split([' ', '_', '.', '-'])
        .filter(|t| !t.is_empty() && !matches!(*t, "bip01" | "bip001" | "bip" | "b"))
        .collect();
    let side_token = |t: &str| match t {
        "l" | "left" | "lf" => Some(Side::Left),
        "r" | "right" | "rt" => Some(Side::Right),
        _ => None,
    };
    // `UpperLeg_L`, `Bip01 L Thigh`, `left_hip`: a side token of its own.
    if tokens.len() > 1
        && let Some((i, side)) = tokens
            .iter()
            .enumerate()
            .find_map(|(i, t)| side_token(t).map(|s| (i, s)))
    {
        let rest: String = tokens
            .iter()
            .enumerate()
            .filter(|(k, _)| *k != i)
            .map(|(_, t)| *t)
            .collect();
        return (side, rest);
    }
    let joined: String = tokens.concat();
    for (prefix, side) in [("left", Side::Left), ("right", Side::Right)] {
        if let Some(rest) = joined.strip_prefix(prefix) {
            return (side, rest.to_string());
        }
    }
    // `Character1_LeftUpLeg`: the side word inside.
    for (word, side) in [("left", Side::Left), ("right", Side::Right)] {
        if let Some(pos) = joined.find(word) {
            return (side, joined[pos + word.len()..].to_string());
        }
    }
    // `lShldr`, `LHipJoint`: a side letter before a capital; `lfemur`: before a known word.
    let original: Vec<char> = base.chars().filter(|c| c.is_alphanumeric()).collect();
    if original.len() > 2 {
        let side = match original[0] {
            'l' | 'L' => Side::Left,
            'r' | 'R' => Side::Right,
            _ => Side::Centre,
        };
        let rest = &joined[1..];
        let known = ALL_WORDS.iter().any(|w| rest.starts_with(w));
        if side != Side::Centre && (original[1].is_uppercase() || known) {
            return (side, rest.to_string());
        }
    }
    (Side::Centre, joined)
}

/// Limb words, by canonical role; the first list that names a joint of a side wins.
const HIP: &[&str] = &[
    "upleg",
    "thigh",
    "femur",
    "upperleg",
    "hip",
    "uleg",
    "upperthigh",
];
const KNEE: &[&str] = &[
    "leg", "shin", "tibia", "lowerleg", "knee", "calf", "loleg", "lleg",
];
const ANKLE: &[&str] = &["ankle", "foot"];
const TOE: &[&str] = &["toebase", "toe", "toes", "toe0", "ball", "toesbase", "toe1"];
const COLLAR: &[&str] = &["collar", "clavicle"];
const ARM: &[&str] = &["arm", "upperarm", "humerus", "shldr", "uparm", "shoulder"];
const ELBOW: &[&str] = &["forearm", "lowerarm", "radius", "elbow", "loarm", "larm"];
const WRIST: &[&str] = &["wrist", "hand"];
const ALL_WORDS: &[&str] = &[
    "upleg", "thigh", "femur", "upperleg", "hip", "leg", "shin", "tibia", "lowerleg", "knee",
    "calf", "ankle", "foot", "toe", "collar", "clavicle", "arm", "upperarm", "humerus", "shldr",
    "shoulder", "forearm", "lowerarm", "radius", "elbow", "wrist", "hand", "buttock",
];

impl CanonicalMap {
    /// Resolves a skeleton's canonical joints (see the module docs).
    ///
    /// ```
    /// use mocapdb::features::canonical::{CanonicalMap, CANONICAL_JOINTS};
    /// use mocapdb::synthetic;
    /// let skeleton = synthetic::skeleton();
    /// let map = CanonicalMap::resolve(&skeleton);
    /// assert!(map.missing().is_empty());
    /// let knee = map.slot(CANONICAL_JOINTS.iter().position(|&c| c == "left_knee").unwrap());
    /// assert_eq!(skeleton.joint(knee.unwrap().joint()).name, "LeftLeg");
    /// ```
    pub fn resolve(skeleton: &Skeleton) -> CanonicalMap {
        CanonicalMap::resolve_with(skeleton, &[])
    }

    /// [`CanonicalMap::resolve`] with user overrides: each `(rig joint, canonical index)`
    /// puts that canonical joint at that rig joint, before anything is inferred from it.
    pub fn resolve_with(skeleton: &Skeleton, overrides: &[(JointId, usize)]) -> CanonicalMap {
        let mut m = CanonicalMap { slots: [None; 22] };
        for &(j, c) in overrides {
            if c < 22 && j < skeleton.joint_count() {
                m.slots[c] = Some((Slot::Joint(j), Found::User));
            }
        }
        let pelvis = skeleton.pelvis();
        m.fill(joint::PELVIS, Slot::Joint(pelvis), Found::Tree);
        let names: Vec<(Side, String)> = skeleton
            .joints()
            .iter()
            .map(|j| split_name(&j.name))
            .collect();
        let below = |j: JointId| j != pelvis && skeleton.is_descendant(j, pelvis);
        for (side, off) in [(Side::Left, 0), (Side::Right, 1)] {
            let find = |words: &[&str]| -> Option<JointId> {
                words.iter().find_map(|w| {
                    (0..skeleton.joint_count())
                        .find(|&j| below(j) && names[j].0 == side && names[j].1 == *w)
                })
            };
            let has = |words: &[&str]| find(words).is_some();
            m.fill_opt(joint::LEFT_HIP + off, find(HIP), Found::Name);
            m.fill_opt(joint::LEFT_KNEE + off, find(KNEE), Found::Name);
            let ankle = find(&ANKLE[..1]).or_else(|| find(&ANKLE[1..]));
            m.fill_opt(joint::LEFT_ANKLE + off, ankle, Found::Name);
            let toe = find(TOE).or_else(|| has(&ANKLE[..1]).then(|| find(&ANKLE[1..])).flatten());
            m.fill_opt(joint::LEFT_FOOT + off, toe, Found::Name);
            let arm_named = has(&ARM[..5]);
            let collar = find(COLLAR).or_else(|| arm_named.then(|| find(&["shoulder"])).flatten());
            m.fill_opt(joint::LEFT_COLLAR + off, collar, Found::Name);
            let shoulder =
                find(&ARM[..5]).or_else(|| has(COLLAR).then(|| find(&["shoulder"])).flatten());
            m.fill_opt(joint::LEFT_SHOULDER + off, shoulder, Found::Name);
            m.fill_opt(joint::LEFT_ELBOW + off, find(ELBOW), Found::Name);
            let wrist = find(&WRIST[..1]).or_else(|| find(&WRIST[1..]));
            m.fill_opt(joint::LEFT_WRIST + off, wrist, Found::Name);
        }
        let head = (0..skeleton.joint_count())
            .filter(|&j| below(j) && names[j].0 == Side::Centre)
            .find(|&j| names[j].1 == "head")
            .or_else(|| {
                (0..skeleton.joint_count()).find(|&j| {
                    below(j) && names[j].0 == Side::Centre && names[j].1.contains("head")
                })
            });
        m.fill_opt(joint::HEAD, head, Found::Name);
        m.limbs_from_tree(skeleton);
        m.spine_from_tree(skeleton);
        m.stand_ins(skeleton);
        m
    }

    fn fill(&mut self, c: usize, slot: Slot, how: Found) {
        if self.slots[c].is_none() {
            self.slots[c] = Some((slot, how));
        }
    }

    fn fill_opt(&mut self, c: usize, j: Option<JointId>, how: Found) {
        if let Some(j) = j {
            self.fill(c, Slot::Joint(j), how);
        }
    }

    fn at(&self, c: usize) -> Option<JointId> {
        self.slots[c].and_then(|(s, _)| match s {
            Slot::Joint(j) => Some(j),
            _ => None,
        })
    }

    /// Legs and arms whose names said nothing, from the tree and the rest pose.
    fn limbs_from_tree(&mut self, skeleton: &Skeleton) {
        let rest = rest_positions(skeleton);
        let pelvis = skeleton.pelvis();
        // Legs: the pelvis's two branches that reach lowest at rest.
        let lowest = |root: JointId| {
            (0..skeleton.joint_count())
                .filter(|&j| skeleton.is_descendant(j, root))
                .map(|j| rest[j][1])
                .fold(f64::INFINITY, f64::min)
        };
        let mut branches: Vec<JointId> = skeleton.children(pelvis).to_vec();
        branches.sort_by(|&a, &b| lowest(a).total_cmp(&lowest(b)));
        if branches.len() >= 3 {
            let legs = sided(branches[0], branches[1], &rest, skeleton);
            let limb = [
                joint::LEFT_HIP,
                joint::LEFT_KNEE,
                joint::LEFT_ANKLE,
                joint::LEFT_FOOT,
            ];
            self.limbs_along(skeleton, &rest, legs, limb, true);
        }
        // Arms: branches of the spine (above the pelvis) that are not the head's.
        let Some(head) = self.at(joint::HEAD) else {
            return;
        };
        let spine = path_up(skeleton, head, pelvis);
        // The pelvis's other branches are the legs.
        let arms: Vec<JointId> = spine[1..]
            .iter()
            .flat_map(|&s| skeleton.children(s).iter().copied())
            .filter(|c| !spine.contains(c))
            .filter(|&c| {
                (0..skeleton.joint_count())
                    .filter(|&j| skeleton.is_descendant(j, c))
                    .count()
                    >= 3
            })
            .collect();
        if arms.len() == 2 {
            let arms = sided(arms[0], arms[1], &rest, skeleton);
            let limb = [
                joint::LEFT_COLLAR,
                joint::LEFT_SHOULDER,
                joint::LEFT_ELBOW,
                joint::LEFT_WRIST,
            ];
            self.limbs_along(skeleton, &rest, arms, limb, false);
        }
    }

    /// Fills the left limb `limb` (its four canonical joints, the right ones one index up)
    /// along the chains below `(left, right)`, from the tree. With `skip_stub`, the chain's
    /// first long bone starts the limb: a hip stub (CMU's `LHipJoint`) is shorter than half
    /// the longest bone.
    fn limbs_along(
        &mut self,
        skeleton: &Skeleton,
        rest: &[[f64; 3]],
        (left, right): (JointId, JointId),
        limb: [usize; 4],
        skip_stub: bool,
    ) {
        for (root, off) in [(left, 0), (right, 1)] {
            let chain = moving_chain(skeleton, root, rest);
            let skip = if skip_stub {
                long_bone_start(&chain, rest)
            } else {
                0
            };
            for (k, &c) in limb.iter().enumerate() {
                if let Some(&j) = chain.get(skip + k) {
                    self.fill(c + off, Slot::Joint(j), Found::Tree);
                }
            }
        }
    }

    /// `spine1..3` and `neck` from the path between the pelvis and the head.
    fn spine_from_tree(&mut self, skeleton: &Skeleton) {
        let (Some(pelvis), Some(head)) = (self.at(joint::PELVIS), self.at(joint::HEAD)) else {
            return;
        };
        let path = path_up(skeleton, head, pelvis); // pelvis .. head
        if path.len() < 2 {
            return;
        }
        let inner = &path[1..path.len() - 1];
        // spine3: the deepest path joint above both collars (or shoulders).
        let anchor = |c: usize| self.at(c);
        let limbs = [
            anchor(joint::LEFT_COLLAR).or(anchor(joint::LEFT_SHOULDER)),
            anchor(joint::RIGHT_COLLAR).or(anchor(joint::RIGHT_SHOULDER)),
        ];
        let spine3 = match limbs {
            [Some(a), Some(b)] => inner
                .iter()
                .rposition(|&s| skeleton.is_descendant(a, s) && skeleton.is_descendant(b, s)),
            _ => None,
        }
        .or(if inner.is_empty() {
            None
        } else {
            Some(inner.len().saturating_sub(2))
        });
        let Some(k3) = spine3 else {
            return;
        };
        self.fill(joint::SPINE3, Slot::Joint(inner[k3]), Found::Tree);
        if let Some(&n) = inner.get(k3 + 1) {
            self.fill(joint::NECK, Slot::Joint(n), Found::Tree);
        }
        let lower = &inner[..k3];
        if let Some(&s1) = lower.first() {
            self.fill(joint::SPINE1, Slot::Joint(s1), Found::Tree);
        }
        if lower.len() >= 2 {
            self.fill(
                joint::SPINE2,
                Slot::Joint(lower[lower.len() - 1]),
                Found::Tree,
            );
        }
    }

    /// Stand-ins for the joints a rig lacks (see the module docs).
    fn stand_ins(&mut self, skeleton: &Skeleton) {
        use joint::*;
        let between = |m: &CanonicalMap, a: usize, b: usize| match (m.at(a), m.at(b)) {
            (Some(x), Some(y)) => Some(Slot::Between(x, y)),
            _ => None,
        };
        let pairs = [
            (SPINE1, PELVIS, SPINE3),
            (SPINE2, SPINE1, SPINE3),
            (NECK, SPINE3, HEAD),
            (LEFT_COLLAR, SPINE3, LEFT_SHOULDER),
            (RIGHT_COLLAR, SPINE3, RIGHT_SHOULDER),
        ];
        for (c, a, b) in pairs {
            if self.slots[c].is_none()
                && let Some(s) = between(self, a, b)
            {
                self.slots[c] = Some((s, Found::StandIn));
            }
        }
        for (foot, ankle) in [(LEFT_FOOT, LEFT_ANKLE), (RIGHT_FOOT, RIGHT_ANKLE)] {
            if self.slots[foot].is_none()
                && let Some(a) = self.at(ankle)
            {
                let slot = match skeleton.children(a).first() {
                    Some(&c) => Slot::Joint(c),
                    None if skeleton.joint(a).end_site.is_some() => Slot::EndSite(a),
                    None => continue,
                };
                self.slots[foot] = Some((slot, Found::StandIn));
            }
        }
    }

    /// Where canonical joint `c` is, if the rig has it.
    pub fn slot(&self, c: usize) -> Option<Slot> {
        self.slots.get(c).copied().flatten().map(|(s, _)| s)
    }

    /// Where canonical joint `c` is and how it was found.
    pub fn found(&self, c: usize) -> Option<(Slot, Found)> {
        self.slots.get(c).copied().flatten()
    }

    /// The canonical joints the rig lacks (empty: the rig has a `body` space).
    pub fn missing(&self) -> Vec<&'static str> {
        (0..22)
            .filter(|&c| self.slots[c].is_none())
            .map(|c| CANONICAL_JOINTS[c])
            .collect()
    }

    /// Every slot, when the map is complete.
    pub fn complete(&self) -> Option<[Slot; 22]> {
        let mut out = [Slot::Joint(0); 22];
        for (c, s) in self.slots.iter().enumerate() {
            out[c] = s.as_ref()?.0;
        }
        Some(out)
    }
}

/// Rest-pose world positions of every joint.
pub(crate) fn rest_positions(skeleton: &Skeleton) -> Vec<[f64; 3]> {
    let mut out: Vec<[f64; 3]> = Vec::with_capacity(skeleton.joint_count());
    for j in skeleton.joints() {
        let p = match j.parent {
            None => j.offset,
            Some(p) => {
                let q = out[p];
                [q[0] + j.offset[0], q[1] + j.offset[1], q[2] + j.offset[2]]
            }
        };
        out.push(p);
    }
    out
}

/// Two branches ordered left then right: the one further along +X first.
fn sided(a: JointId, b: JointId, rest: &[[f64; 3]], skeleton: &Skeleton) -> (JointId, JointId) {
    let mean_x = |root: JointId| {
        let js: Vec<JointId> = (0..skeleton.joint_count())
            .filter(|&j| skeleton.is_descendant(j, root))
            .collect();
        js.iter().map(|&j| rest[j][0]).sum::<f64>() / js.len().max(1) as f64
    };
    if mean_x(a) >= mean_x(b) {
        (a, b)
    } else {
        (b, a)
    }
}

/// The chain from `root` down its deepest branch, leaving out joints that sit where their
/// parent does (zero-length bones).
fn moving_chain(skeleton: &Skeleton, root: JointId, rest: &[[f64; 3]]) -> Vec<JointId> {
    let depth = |j: JointId| -> usize {
        let mut best = 0;
        let mut stack = vec![(j, 0usize)];
        while let Some((x, d)) = stack.pop() {
            best = best.max(d);
            stack.extend(skeleton.children(x).iter().map(|&c| (c, d + 1)));
        }
        best
    };
    let mut chain = vec![root];
    let mut j = root;
    while let Some(&next) = skeleton.children(j).iter().max_by_key(|&&c| depth(c)) {
        let d = dist(rest[next], rest[j]);
        if d > 1e-9 {
            chain.push(next);
        } else if let Some(last) = chain.last_mut() {
            *last = next;
        }
        j = next;
    }
    chain
}

/// The index in `chain` of the first joint whose bone to the next is at least half the
/// longest bone of the chain.
fn long_bone_start(chain: &[JointId], rest: &[[f64; 3]]) -> usize {
    let bones: Vec<f64> = chain
        .windows(2)
        .map(|w| dist(rest[w[0]], rest[w[1]]))
        .collect();
    let longest = bones.iter().copied().fold(0.0, f64::max);
    bones.iter().position(|&b| b >= 0.5 * longest).unwrap_or(0)
}

/// The Euclidean distance between two points.
pub(crate) fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The path from `ancestor` down to `j`, both included (just `[j]` if `j` is not below it).
fn path_up(skeleton: &Skeleton, j: JointId, ancestor: JointId) -> Vec<JointId> {
    let mut path = vec![j];
    let mut x = j;
    while x != ancestor {
        match skeleton.joint(x).parent {
            Some(p) => {
                path.push(p);
                x = p;
            }
            None => return vec![j],
        }
    }
    path.reverse();
    path
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_come_before_anything_inferred() {
        let s = crate::synthetic::skeleton();
        let arm = s.find_joint("LeftArm").unwrap_or(0);
        let fore = s.find_joint("LeftForeArm").unwrap_or(0);
        // Say the forearm is the shoulder: the name rule no longer fills that slot.
        let m = CanonicalMap::resolve_with(&s, &[(fore, joint::LEFT_SHOULDER)]);
        assert_eq!(
            m.found(joint::LEFT_SHOULDER),
            Some((Slot::Joint(fore), Found::User))
        );
        assert_ne!(m.slot(joint::LEFT_SHOULDER), Some(Slot::Joint(arm)));
        // Out-of-range overrides are ignored rather than trusted.
        let m = CanonicalMap::resolve_with(&s, &[(10_000, 0), (0, 99)]);
        assert_eq!(m, CanonicalMap::resolve(&s));
    }

    #[test]
    fn names_split_into_side_and_rest() {
        let cases = [
            ("LeftUpLeg", Side::Left, "upleg"),
            ("mixamorig:RightForeArm", Side::Right, "forearm"),
            ("lShldr", Side::Left, "shldr"),
            ("LHipJoint", Side::Left, "hipjoint"),
            ("lfemur", Side::Left, "femur"),
            ("rhumerus", Side::Right, "humerus"),
            ("UpperLeg_L", Side::Left, "upperleg"),
            ("Bip01 R Thigh", Side::Right, "thigh"),
            ("left_hip", Side::Left, "hip"),
            ("Hips", Side::Centre, "hips"),
            ("lowerback", Side::Centre, "lowerback"),
            ("Spine1", Side::Centre, "spine1"),
            ("rButtock", Side::Right, "buttock"),
            ("Character1_LeftHand", Side::Left, "hand"),
        ];
        for (name, side, rest) in cases {
            assert_eq!(split_name(name), (side, rest.to_string()), "{name}");
        }
    }
}
