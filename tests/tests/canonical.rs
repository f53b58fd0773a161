//! The canonical body (docs/design.md 9.11): every skeleton of the shared data maps all 22
//! canonical joints, each to the joint its convention means; rigs of other conventions
//! (Mixamo, SMPL, 3ds Max Biped, Rokoko) resolve from names built here.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb::features::canonical::{CANONICAL_JOINTS, CanonicalMap, Found, Slot};
use mocapdb::formats::{LoadOptions, load};
use mocapdb::{Joint, Skeleton};
use mocapdb_tests::{files_with_ext, shared_dir};
use std::collections::BTreeMap;
use std::path::PathBuf;

fn index(name: &str) -> usize {
    CANONICAL_JOINTS
        .iter()
        .position(|&c| c == name)
        .unwrap_or_else(|| panic!("{name} is not canonical"))
}

fn describe(map: &CanonicalMap, skeleton: &Skeleton, c: &str) -> String {
    map.slot(index(c))
        .map_or_else(|| "-".to_string(), |s| s.describe(skeleton))
}

/// One file per distinct skeleton (by joint names) of the shared data, both sets.
fn shared_skeletons() -> Option<BTreeMap<String, (PathBuf, Skeleton)>> {
    let mut out = BTreeMap::new();
    for set in ["mocap", "mocap-holdout"] {
        let dir = shared_dir(set)?;
        let files = files_with_ext(&dir, "bvh")
            .into_iter()
            .chain(files_with_ext(&dir, "amc"));
        for f in files {
            let loaded = load(&f, &LoadOptions::default())
                .unwrap_or_else(|e| panic!("{}: {e}", f.display()));
            let s = loaded.motion.skeleton().clone();
            let key: Vec<&str> = s.joints().iter().map(|j| j.name.as_str()).collect();
            out.entry(key.join(",")).or_insert((f, s));
        }
    }
    Some(out)
}

#[test]
fn every_shared_skeleton_maps_all_22_canonical_joints() {
    let Some(skeletons) = shared_skeletons() else {
        return;
    };
    assert!(
        skeletons.len() >= 8,
        "{} distinct skeletons",
        skeletons.len()
    );
    let mut lacking = Vec::new();
    for (path, s) in skeletons.values() {
        let map = CanonicalMap::resolve(s);
        let row: Vec<String> = CANONICAL_JOINTS
            .iter()
            .map(|c| format!("{c}={}", describe(&map, s, c)))
            .collect();
        eprintln!("{}: {}", path.display(), row.join(", "));
        if !map.missing().is_empty() {
            lacking.push(format!(
                "{}: lacks {}",
                path.display(),
                map.missing().join(", ")
            ));
        }
    }
    assert!(lacking.is_empty(), "{}", lacking.join("\n"));
}

/// What each convention's limbs must map to (the joints whose names are ambiguous across
/// conventions: `Shoulder`, `Foot`, `Hand`).
#[test]
fn shared_rigs_map_the_joints_their_conventions_mean() {
    let Some(skeletons) = shared_skeletons() else {
        return;
    };
    let expect: &[(&str, &[(&str, &str)])] = &[
        (
            "cmu-mb-fairmotion",
            &[
                ("left_collar", "LeftShoulder"),
                ("left_shoulder", "LeftArm"),
                ("left_elbow", "LeftForeArm"),
                ("left_wrist", "LeftHand"),
                ("left_hip", "LeftUpLeg"),
                ("left_knee", "LeftLeg"),
                ("left_ankle", "LeftFoot"),
                ("left_foot", "LeftToeBase"),
                ("spine3", "Spine1"),
                ("neck", "Neck"),
            ],
        ),
        (
            "cmu-max-bvh11",
            &[
                ("left_collar", "LeftCollar"),
                ("left_shoulder", "LeftShoulder"),
                ("left_elbow", "LeftElbow"),
                ("left_wrist", "LeftWrist"),
                ("left_hip", "LeftHip"),
                ("left_ankle", "LeftAnkle"),
                ("left_foot", "LeftToe"),
            ],
        ),
        (
            "cmu-daz",
            &[
                ("left_collar", "lCollar"),
                ("left_shoulder", "lShldr"),
                ("left_hip", "lThigh"),
                ("left_knee", "lShin"),
                ("left_ankle", "lFoot"),
                ("left_foot", "end site of lFoot"),
                ("spine2", "between abdomen and chest"),
            ],
        ),
        (
            "bandai-namco-ds1",
            &[
                ("pelvis", "Hips"),
                ("left_collar", "Shoulder_L"),
                ("left_shoulder", "UpperArm_L"),
                ("left_wrist", "Hand_L"),
                ("right_hip", "UpperLeg_R"),
                ("right_foot", "Toes_R"),
            ],
        ),
        (
            "asf-amc/cmu",
            &[
                ("left_collar", "lclavicle"),
                ("left_shoulder", "lhumerus"),
                ("left_elbow", "lradius"),
                ("left_wrist", "lwrist"),
                ("left_hip", "lfemur"),
                ("left_knee", "ltibia"),
                ("left_foot", "ltoes"),
                ("spine3", "thorax"),
                ("neck", "lowerneck"),
            ],
        ),
    ];
    for (folder, joints) in expect {
        let (path, s) = skeletons
            .values()
            .find(|(p, _)| p.to_string_lossy().contains(folder))
            .unwrap_or_else(|| panic!("no skeleton from {folder}"));
        let map = CanonicalMap::resolve(s);
        for (c, want) in *joints {
            assert_eq!(describe(&map, s, c), *want, "{}: {c}", path.display());
        }
    }
}

/// A skeleton from `(name, parent, offset)` rows, every joint with three rotation channels
/// (the root with positions too).
fn rig(rows: &[(&str, Option<usize>, [f64; 3])]) -> Skeleton {
    use mocapdb::{Axis, ChannelKind};
    let rot = [Axis::Z, Axis::X, Axis::Y].map(ChannelKind::Rotation);
    let joints = rows
        .iter()
        .map(|(name, parent, offset)| Joint {
            name: name.to_string(),
            parent: *parent,
            offset: *offset,
            channels: if parent.is_none() {
                [Axis::X, Axis::Y, Axis::Z]
                    .map(ChannelKind::Position)
                    .into_iter()
                    .chain(rot)
                    .collect()
            } else {
                rot.to_vec()
            },
            end_site: None,
        })
        .collect();
    Skeleton::new(joints).expect("a valid rig")
}

/// A humanoid in SMPL's topology with the given 22 names (SMPL order), plus a leaf per
/// wrist, foot and head so every limb has an end.
fn humanoid(names: [&str; 22]) -> Skeleton {
    // SMPL's parents of its first 22 joints; offsets of a standing body facing +Z, left +X.
    let parents = [
        None,
        Some(0),
        Some(0),
        Some(0),
        Some(1),
        Some(2),
        Some(3),
        Some(4),
        Some(5),
        Some(6),
        Some(7),
        Some(8),
        Some(9),
        Some(9),
        Some(9),
        Some(12),
        Some(13),
        Some(14),
        Some(16),
        Some(17),
        Some(18),
        Some(19),
    ];
    let offsets: [[f64; 3]; 22] = [
        [0.0, 95.0, 0.0],
        [9.0, -5.0, 0.0],
        [-9.0, -5.0, 0.0],
        [0.0, 10.0, 0.0],
        [0.0, -40.0, 0.0],
        [0.0, -40.0, 0.0],
        [0.0, 12.0, 0.0],
        [0.0, -40.0, 0.0],
        [0.0, -40.0, 0.0],
        [0.0, 12.0, 0.0],
        [0.0, -5.0, 12.0],
        [0.0, -5.0, 12.0],
        [0.0, 15.0, 0.0],
        [5.0, 10.0, 0.0],
        [-5.0, 10.0, 0.0],
        [0.0, 10.0, 0.0],
        [12.0, 0.0, 0.0],
        [-12.0, 0.0, 0.0],
        [27.0, 0.0, 0.0],
        [-27.0, 0.0, 0.0],
        [25.0, 0.0, 0.0],
        [-25.0, 0.0, 0.0],
    ];
    // Depth-first pre-order, as a Skeleton requires: visit children in index order.
    let mut order = Vec::new();
    let mut stack = vec![0usize];
    while let Some(j) = stack.pop() {
        order.push(j);
        let mut kids: Vec<usize> = (0..22).filter(|&c| parents[c] == Some(j)).collect();
        kids.reverse();
        stack.extend(kids);
    }
    let pos = |j: usize| order.iter().position(|&x| x == j).unwrap_or(0);
    let rows: Vec<(&str, Option<usize>, [f64; 3])> = order
        .iter()
        .map(|&j| (names[j], parents[j].map(pos), offsets[j]))
        .collect();
    rig(&rows)
}

fn assert_maps_to_itself(names: [&str; 22], what: &str) {
    let s = humanoid(names);
    let map = CanonicalMap::resolve(&s);
    for (c, want) in CANONICAL_JOINTS.iter().zip(names) {
        assert_eq!(describe(&map, &s, c), want, "{what}: {c}");
    }
}

#[test]
fn smpl_names_map_to_themselves() {
    assert_maps_to_itself(CANONICAL_JOINTS, "SMPL");
}

#[test]
fn mixamo_shoulder_is_the_collar_and_arm_the_shoulder() {
    let n = [
        "mixamorig:Hips",
        "mixamorig:LeftUpLeg",
        "mixamorig:RightUpLeg",
        "mixamorig:Spine",
        "mixamorig:LeftLeg",
        "mixamorig:RightLeg",
        "mixamorig:Spine1",
        "mixamorig:LeftFoot",
        "mixamorig:RightFoot",
        "mixamorig:Spine2",
        "mixamorig:LeftToeBase",
        "mixamorig:RightToeBase",
        "mixamorig:Neck",
        "mixamorig:LeftShoulder",
        "mixamorig:RightShoulder",
        "mixamorig:Head",
        "mixamorig:LeftArm",
        "mixamorig:RightArm",
        "mixamorig:LeftForeArm",
        "mixamorig:RightForeArm",
        "mixamorig:LeftHand",
        "mixamorig:RightHand",
    ];
    assert_maps_to_itself(n, "Mixamo");
}

#[test]
fn biped_and_rokoko_names_resolve() {
    let biped = [
        "Bip01 Pelvis",
        "Bip01 L Thigh",
        "Bip01 R Thigh",
        "Bip01 Spine",
        "Bip01 L Calf",
        "Bip01 R Calf",
        "Bip01 Spine1",
        "Bip01 L Foot",
        "Bip01 R Foot",
        "Bip01 Spine2",
        "Bip01 L Toe0",
        "Bip01 R Toe0",
        "Bip01 Neck",
        "Bip01 L Clavicle",
        "Bip01 R Clavicle",
        "Bip01 Head",
        "Bip01 L UpperArm",
        "Bip01 R UpperArm",
        "Bip01 L Forearm",
        "Bip01 R Forearm",
        "Bip01 L Hand",
        "Bip01 R Hand",
    ];
    assert_maps_to_itself(biped, "3ds Max Biped");
    let rokoko = [
        "Hips",
        "LeftThigh",
        "RightThigh",
        "Spine1",
        "LeftShin",
        "RightShin",
        "Spine2",
        "LeftFoot",
        "RightFoot",
        "Spine4",
        "LeftToe",
        "RightToe",
        "Neck",
        "LeftShoulder",
        "RightShoulder",
        "Head",
        "LeftArm",
        "RightArm",
        "LeftForeArm",
        "RightForeArm",
        "LeftHand",
        "RightHand",
    ];
    assert_maps_to_itself(rokoko, "Rokoko");
}

#[test]
fn unknown_names_fall_back_on_the_tree_and_rest_pose() {
    let names: [&str; 22] = std::array::from_fn(|i| {
        [
            "j00", "j01", "j02", "j03", "j04", "j05", "j06", "j07", "j08", "j09", "j10", "j11",
            "j12", "j13", "j14", "j15", "j16", "j17", "j18", "j19", "j20", "j21",
        ][i]
    });
    let mut s = humanoid(names);
    // Only the head is named: the spine's top is found from it, the limbs from the tree.
    let renamed: Vec<Joint> = s
        .joints()
        .iter()
        .map(|j| Joint {
            name: if j.name == "j15" {
                "Head".into()
            } else {
                j.name.clone()
            },
            ..j.clone()
        })
        .collect();
    s = Skeleton::new(renamed).expect("valid");
    let map = CanonicalMap::resolve(&s);
    assert!(map.missing().is_empty(), "lacks {:?}", map.missing());
    for (c, want) in [
        ("left_hip", "j01"),
        ("right_knee", "j05"),
        ("left_foot", "j10"),
        ("left_collar", "j13"),
        ("right_wrist", "j21"),
        ("spine3", "j09"),
        ("neck", "j12"),
    ] {
        assert_eq!(describe(&map, &s, c), want, "{c}");
        assert_eq!(map.found(index(c)).map(|f| f.1), Some(Found::Tree), "{c}");
    }
}

#[test]
fn a_rig_without_legs_has_no_body_and_says_what_it_lacks() {
    let s = rig(&[
        ("Root", None, [0.0, 0.0, 0.0]),
        ("Spine", Some(0), [0.0, 10.0, 0.0]),
        ("Head", Some(1), [0.0, 10.0, 0.0]),
        ("Tail", Some(0), [0.0, 0.0, -10.0]),
    ]);
    let map = CanonicalMap::resolve(&s);
    assert!(map.complete().is_none());
    let missing = map.missing();
    assert!(
        missing.contains(&"left_knee") && missing.contains(&"right_wrist"),
        "{missing:?}"
    );
    assert!(!missing.contains(&"head"));
    let _ = Slot::Joint(0);
}
