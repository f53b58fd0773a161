//! Body-part groups resolved from joint names.
//!
//! Motion files name joints in many conventions: CMU MotionBuilder (`LeftUpLeg`, `LHipJoint`),
//! 3dsMax (`LeftHip`, `LeftCollar`), Daz (`lThigh`, `rShldr`), plain CMU/ASF (`lfemur`,
//! `rhumerus`), Bandai (`UpperLeg_L`), ACCAD, Mixamo (`mixamorig:LeftArm`). A joint's group is
//! found from two things in its name: a *side* (a `left`/`right` prefix, an `l`/`r` prefix
//! before a capital or a known part word, or an `_L`/`.R` style suffix) and a *part keyword*
//! (`foot`, `hand`, `thigh`, `spine`, ...). Joints whose name says nothing (a Daz `lIndex1`
//! finger, say, if its keyword were unknown) inherit the group of their parent. The pelvis and
//! everything above it form `root`.

use crate::error::{Error, Result};
use crate::model::glob;
use crate::model::skeleton::{JointId, Skeleton};
use std::collections::BTreeMap;

/// The named groups every skeleton is resolved into.
pub const GROUP_NAMES: [&str; 15] = [
    "root",
    "torso",
    "head",
    "left_arm",
    "right_arm",
    "arms",
    "left_hand",
    "right_hand",
    "hands",
    "left_leg",
    "right_leg",
    "legs",
    "left_foot",
    "right_foot",
    "feet",
];

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    Left,
    Right,
    Centre,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Part {
    Root,
    Torso,
    Head,
    Arm,
    Hand,
    Leg,
    Foot,
}

/// What each joint of a skeleton belongs to.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyParts {
    groups: BTreeMap<&'static str, Vec<JointId>>,
    unassigned: Vec<JointId>,
    warnings: Vec<String>,
}

impl BodyParts {
    /// Resolves the groups of a skeleton from its joint names.
    ///
    /// ```
    /// use mocapdb::{BodyParts, synthetic};
    /// let skeleton = synthetic::skeleton();
    /// let parts = BodyParts::resolve(&skeleton);
    /// let legs = parts.group("legs").unwrap();
    /// assert!(legs.contains(&skeleton.find_joint("LeftFoot").unwrap()));
    /// ```
    pub fn resolve(skeleton: &Skeleton) -> BodyParts {
        let root_chain = skeleton.root_chain();
        let mut assigned: Vec<Option<(Side, Part)>> = vec![None; skeleton.joint_count()];
        for (id, joint) in skeleton.joints().iter().enumerate() {
            if root_chain.contains(&id) {
                assigned[id] = Some((Side::Centre, Part::Root));
                continue;
            }
            let parent = joint.parent.and_then(|p| assigned[p]);
            assigned[id] = classify(&joint.name, parent);
        }
        let mut groups: BTreeMap<&'static str, Vec<JointId>> =
            GROUP_NAMES.iter().map(|&g| (g, Vec::new())).collect();
        let mut unassigned = Vec::new();
        for (id, a) in assigned.iter().enumerate() {
            let Some((side, part)) = *a else {
                unassigned.push(id);
                continue;
            };
            for g in group_names_of(side, part) {
                groups.entry(g).or_default().push(id);
            }
        }
        let mut warnings = Vec::new();
        let empty: Vec<&str> = GROUP_NAMES
            .iter()
            .copied()
            .filter(|g| groups.get(g).is_none_or(|v| v.is_empty()))
            .collect();
        if !empty.is_empty() {
            warnings.push(format!(
                "no joints recognised for group(s) {}: the joint names follow a convention \
                 mocapdb does not know; select joints with globs instead (e.g. \"Left*\")",
                empty.join(", ")
            ));
        }
        if !unassigned.is_empty() {
            let names: Vec<&str> = unassigned
                .iter()
                .map(|&j| skeleton.joint(j).name.as_str())
                .collect();
            warnings.push(format!(
                "{} joint(s) belong to no group: {}",
                names.len(),
                names.join(", ")
            ));
        }
        BodyParts {
            groups,
            unassigned,
            warnings,
        }
    }

    /// The joints of a named group (see [`GROUP_NAMES`]), or `None` for an unknown name.
    pub fn group(&self, name: &str) -> Option<&[JointId]> {
        self.groups
            .get(name.to_ascii_lowercase().as_str())
            .map(Vec::as_slice)
    }

    /// Every group with its joints.
    pub fn groups(&self) -> impl Iterator<Item = (&'static str, &[JointId])> {
        self.groups.iter().map(|(k, v)| (*k, v.as_slice()))
    }

    /// Joints no rule placed in a group.
    pub fn unassigned(&self) -> &[JointId] {
        &self.unassigned
    }

    /// Messages for the user about what could not be resolved.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// Resolves a group name or a joint-name glob to joints. An unknown plain name is an error
    /// that suggests the nearest group or joint.
    pub fn select(&self, skeleton: &Skeleton, spec: &str) -> Result<Vec<JointId>> {
        if let Some(g) = self.group(spec) {
            return Ok(g.to_vec());
        }
        let found: Vec<JointId> = (0..skeleton.joint_count())
            .filter(|&j| glob::matches(spec, &skeleton.joint(j).name))
            .collect();
        if found.is_empty() {
            let candidates = GROUP_NAMES
                .iter()
                .map(|s| s.to_string())
                .chain(skeleton.joints().iter().map(|j| j.name.clone()));
            return Err(Error::UnknownName {
                kind: "group or joint",
                name: spec.to_string(),
                suggestion: nearest(spec, candidates),
            });
        }
        Ok(found)
    }
}

fn group_names_of(side: Side, part: Part) -> Vec<&'static str> {
    use Part::*;
    use Side::*;
    match (part, side) {
        (Root, _) => vec!["root"],
        (Torso, _) => vec!["torso"],
        (Head, _) => vec!["head"],
        (Arm, Left) => vec!["left_arm", "arms"],
        (Arm, Right) => vec!["right_arm", "arms"],
        (Arm, Centre) => vec!["arms"],
        (Hand, Left) => vec!["left_arm", "arms", "left_hand", "hands"],
        (Hand, Right) => vec!["right_arm", "arms", "right_hand", "hands"],
        (Hand, Centre) => vec!["arms", "hands"],
        (Leg, Left) => vec!["left_leg", "legs"],
        (Leg, Right) => vec!["right_leg", "legs"],
        (Leg, Centre) => vec!["legs"],
        (Foot, Left) => vec!["left_leg", "legs", "left_foot", "feet"],
        (Foot, Right) => vec!["right_leg", "legs", "right_foot", "feet"],
        (Foot, Centre) => vec!["legs", "feet"],
    }
}

const PART_WORDS: &[(&str, Part)] = &[
    ("eye", Part::Head),
    ("head", Part::Head),
    ("jaw", Part::Head),
    ("nose", Part::Head),
    ("foot", Part::Foot),
    ("toe", Part::Foot),
    ("ankle", Part::Foot),
    ("hand", Part::Hand),
    ("finger", Part::Hand),
    ("thumb", Part::Hand),
    ("index", Part::Hand),
    ("middle", Part::Hand),
    ("mid", Part::Hand),
    ("ring", Part::Hand),
    ("pinky", Part::Hand),
    ("wrist", Part::Hand),
    ("carpal", Part::Hand),
    ("clavicle", Part::Arm),
    ("collar", Part::Arm),
    ("shoulder", Part::Arm),
    ("shldr", Part::Arm),
    ("humerus", Part::Arm),
    ("radius", Part::Arm),
    ("elbow", Part::Arm),
    ("arm", Part::Arm),
    ("thigh", Part::Leg),
    ("femur", Part::Leg),
    ("tibia", Part::Leg),
    ("shin", Part::Leg),
    ("knee", Part::Leg),
    ("calf", Part::Leg),
    ("buttock", Part::Leg),
    ("hip", Part::Leg),
    ("leg", Part::Leg),
    ("neck", Part::Torso),
    ("spine", Part::Torso),
    ("chest", Part::Torso),
    ("abdomen", Part::Torso),
    ("back", Part::Torso),
    ("thorax", Part::Torso),
    ("torso", Part::Torso),
    ("waist", Part::Torso),
];

/// Splits a joint name into its side and the rest, lower-cased, without namespace.
fn side_of(name: &str) -> (Side, String) {
    let base = name.rsplit(':').next().unwrap_or(name);
    let lower = base.to_ascii_lowercase();
    for (prefix, side) in [("left", Side::Left), ("right", Side::Right)] {
        if let Some(rest) = lower.strip_prefix(prefix) {
            return (
                side,
                rest.trim_start_matches(['_', '.', ' ', '-']).to_string(),
            );
        }
    }
    for (suffixes, side) in [
        (["_l", ".l", "-l", " l", "_left"], Side::Left),
        (["_r", ".r", "-r", " r", "_right"], Side::Right),
    ] {
        for s in suffixes {
            if let Some(rest) = lower.strip_suffix(s) {
                return (side, rest.to_string());
            }
        }
    }
    // `Character1_LeftUpLeg`: a side word somewhere inside the name.
    for (word, side) in [("left", Side::Left), ("right", Side::Right)] {
        if let Some(pos) = lower.find(word) {
            let rest = format!("{}{}", &lower[..pos], &lower[pos + word.len()..]);
            return (side, rest);
        }
    }
    let bytes = base.as_bytes();
    if bytes.len() > 1 {
        let side = match bytes[0] {
            b'l' | b'L' => Side::Left,
            b'r' | b'R' => Side::Right,
            _ => Side::Centre,
        };
        if side != Side::Centre {
            let rest = &lower[1..];
            // `lShldr`, `LHipJoint`: a side letter before a capital. `lfemur`: before a part word.
            let camel = bytes[1].is_ascii_uppercase();
            let word = PART_WORDS.iter().any(|(w, _)| rest.starts_with(w));
            if camel || word {
                return (side, rest.to_string());
            }
        }
    }
    (Side::Centre, lower)
}

fn classify(name: &str, parent: Option<(Side, Part)>) -> Option<(Side, Part)> {
    let (side, rest) = side_of(name);
    let part = PART_WORDS
        .iter()
        .find(|(w, _)| rest.contains(w))
        .map(|&(_, p)| p);
    let inherited_side = |s: Side| match (s, parent) {
        (Side::Centre, Some((ps, _))) => ps,
        _ => s,
    };
    match (part, parent) {
        // A centred "hip" is a pelvis-like node, not a leg.
        (Some(Part::Leg), _) if side == Side::Centre && rest.contains("hip") => {
            parent.or(Some((Side::Centre, Part::Torso)))
        }
        (Some(p), _) => {
            // Below a hand or foot every joint stays in the hand or foot.
            let p = match parent {
                Some((_, Part::Hand)) => Part::Hand,
                Some((_, Part::Foot)) if p != Part::Head => Part::Foot,
                _ => p,
            };
            Some((inherited_side(side), p))
        }
        (None, Some((ps, pp))) if pp != Part::Root => {
            Some((if side == Side::Centre { ps } else { side }, pp))
        }
        _ => None,
    }
}

/// The candidate closest to `name` by edit distance, if it is reasonably close.
pub fn nearest(name: &str, candidates: impl IntoIterator<Item = String>) -> Option<String> {
    let target = name.to_ascii_lowercase();
    let mut best: Option<(usize, String)> = None;
    for c in candidates {
        let d = edit_distance(&target, &c.to_ascii_lowercase());
        if best.as_ref().is_none_or(|(bd, _)| d < *bd) {
            best = Some((d, c));
        }
    }
    best.filter(|(d, _)| *d <= (target.len() / 3).max(2))
        .map(|(_, c)| c)
}

/// Levenshtein distance over characters.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != *cb);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn group_of(name: &str) -> Option<(Side, Part)> {
        classify(name, None)
    }

    #[test]
    fn naming_conventions() {
        use Part::*;
        use Side::*;
        let cases = [
            ("LeftUpLeg", Left, Leg),
            ("LHipJoint", Left, Leg),
            ("RightToeBase", Right, Foot),
            ("lThigh", Left, Leg),
            ("rShldr", Right, Arm),
            ("lfemur", Left, Leg),
            ("rhumerus", Right, Arm),
            ("UpperLeg_L", Left, Leg),
            ("Hand_R", Right, Hand),
            ("mixamorig:LeftForeArm", Left, Arm),
            ("mixamorig:RightHandIndex1", Right, Hand),
            ("leftEye", Left, Head),
            ("lowerback", Centre, Torso),
            ("Neck1", Centre, Torso),
            ("ToSpine", Centre, Torso),
            ("LeftCollar", Left, Arm),
            ("rButtock", Right, Leg),
            ("lhand", Left, Hand),
            ("LThumb", Left, Hand),
        ];
        for (name, side, part) in cases {
            assert_eq!(group_of(name), Some((side, part)), "{name}");
        }
    }

    #[test]
    fn nearest_suggests() {
        let c = GROUP_NAMES.iter().map(|s| s.to_string());
        assert_eq!(nearest("lges", c.clone()), Some("legs".into()));
        assert_eq!(nearest("left_amr", c.clone()), Some("left_arm".into()));
        assert_eq!(nearest("qqqqqqqq", c), None);
    }
}
