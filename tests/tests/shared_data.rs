//! Every real file in `../shared/mocap` and `../shared/mocap-holdout` parses, keeps its bones
//! rigid under forward kinematics, and round-trips through the BVH writer.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb::Motion;
use mocapdb::formats::{self, BvhOptions, LoadOptions};
use mocapdb::model::kinematics::{local_transform, pose};
use mocapdb_tests::{files_with_ext, shared_dir};
use std::path::PathBuf;

fn all_bvh() -> Option<Vec<PathBuf>> {
    let main = shared_dir("mocap")?;
    let mut files = files_with_ext(&main, "bvh");
    if let Some(holdout) = shared_dir("mocap-holdout") {
        files.extend(files_with_ext(&holdout, "bvh"));
    }
    Some(files)
}

/// Joints whose local translation is the same in every frame.
fn rigid_joints(m: &Motion) -> Vec<usize> {
    (1..m.skeleton().joint_count())
        .filter(|&j| {
            let t0 = local_transform(m, j, 0).1;
            (0..m.frame_count()).all(|f| local_transform(m, j, f).1 == t0)
        })
        .collect()
}

fn check_bone_lengths(m: &Motion) {
    let s = m.skeleton();
    let rigid = rigid_joints(m);
    let first = pose(m, 0);
    for f in 0..m.frame_count() {
        let p = pose(m, f);
        for &j in &rigid {
            let parent = s.joint(j).parent.unwrap();
            let len = |q: &mocapdb::model::kinematics::Pose| {
                let (a, b) = (q.positions[j], q.positions[parent]);
                ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
            };
            let (l0, l) = (len(&first), len(&p));
            assert!(
                (l - l0).abs() <= 1e-3 * l0.max(1e-6),
                "{}: bone {} length {l} at frame {f}, {l0} at frame 0",
                m.name(),
                s.joint(j).name
            );
        }
    }
}

#[test]
fn every_bvh_parses_with_rigid_bones() {
    let Some(files) = all_bvh() else { return };
    assert!(
        files.len() >= 100,
        "expected the 92 + 12 shared BVH files, found {}",
        files.len()
    );
    for path in &files {
        let b = formats::read_bvh(path, BvhOptions::default())
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(
            b.warnings.is_empty(),
            "{}: {:?}",
            path.display(),
            b.warnings
        );
        assert!(b.motion.frame_count() > 0);
        check_bone_lengths(&b.motion);
    }
}

#[test]
fn every_bvh_round_trips() {
    let Some(files) = all_bvh() else { return };
    for path in &files {
        let a = formats::read_bvh(path, BvhOptions::default())
            .unwrap()
            .motion;
        let text = formats::to_bvh_string(&a);
        let b = formats::parse_bvh(
            text.as_bytes(),
            a.name(),
            "re-export",
            BvhOptions::default(),
        )
        .unwrap()
        .motion;
        assert_eq!(a.skeleton(), b.skeleton(), "{}", path.display());
        assert_eq!(a.frame_time(), b.frame_time(), "{}", path.display());
        for (x, y) in a.curves().iter().zip(b.curves()) {
            assert!((x - y).abs() <= 1e-4, "{}: {x} vs {y}", path.display());
        }
    }
}

#[test]
fn stored_rotations_equal_the_file_modulo_360() {
    let Some(files) = all_bvh() else { return };
    // A take with hundreds of +-180 wraps (Bandai).
    let path = files
        .iter()
        .find(|p| p.to_string_lossy().contains("dataset-1_dance-short"))
        .expect("Bandai dance take");
    let text = std::fs::read_to_string(path).unwrap();
    let m = formats::read_bvh(path, BvhOptions::default())
        .unwrap()
        .motion;
    let data_start = text.find("Frame Time").unwrap();
    let first_frame: Vec<f32> = text[data_start..]
        .lines()
        .nth(1)
        .unwrap()
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect();
    let mut jumps = 0;
    for (c, ch) in m.skeleton().channels().iter().enumerate() {
        let stored = m.value(0, c);
        if ch.kind.is_rotation() {
            let d = mocapdb::model::unwrap::wrap_degrees(f64::from(stored - first_frame[c]));
            assert!(
                d.abs() < 1e-3,
                "channel {c}: {stored} vs {}",
                first_frame[c]
            );
            jumps += m
                .curve(c)
                .windows(2)
                .filter(|w| (w[1] - w[0]).abs() > 180.0)
                .count();
        } else {
            assert_eq!(stored, first_frame[c]);
        }
    }
    assert_eq!(jumps, 0, "stored curves are continuous");
}

#[test]
fn every_amc_parses_with_its_asf() {
    let Some(main) = shared_dir("mocap") else {
        return;
    };
    let amcs = files_with_ext(&main, "amc");
    assert_eq!(amcs.len(), 10);
    for path in &amcs {
        let loaded = formats::load(path, &LoadOptions::default())
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(loaded.asf.is_some());
        assert_eq!(
            loaded.motion.skeleton().channel_count(),
            6 + 28 * 3,
            "{}",
            path.display()
        );
        check_bone_lengths(&loaded.motion);
    }
}

/// The AMC trial and its BVH conversion describe the same movement. The BVH conversion
/// (Hahne's MotionBuilder-friendly release) keeps the leg bones but shortens the spine, so
/// leg joints must coincide in world space and every bone must point the same way.
#[test]
fn amc_and_bvh_of_one_trial_agree() {
    let Some(main) = shared_dir("mocap") else {
        return;
    };
    let amc = formats::load(
        &main.join("asf-amc/cmu/01/01_01.amc"),
        &LoadOptions::default(),
    )
    .unwrap()
    .motion;
    let bvh = formats::read_bvh(
        &main.join("bvh/cmu-mb-fairmotion/01_01.bvh"),
        BvhOptions::default(),
    )
    .unwrap()
    .motion;
    // The BVH conversion adds a T-pose frame 0.
    assert_eq!(bvh.frame_count(), amc.frame_count() + 1);
    let (sa, sb) = (amc.skeleton(), bvh.skeleton());
    let same_place = [
        ("root", "Hips"),
        ("lfemur", "LeftUpLeg"),
        ("ltibia", "LeftLeg"),
        ("lfoot", "LeftFoot"),
        ("rfoot", "RightFoot"),
    ];
    let same_direction = [
        (("lhumerus", "lradius"), ("LeftArm", "LeftForeArm")),
        (("lradius", "lwrist"), ("LeftForeArm", "LeftHand")),
        (("rhumerus", "rradius"), ("RightArm", "RightForeArm")),
        (("lowerneck", "upperneck"), ("Neck", "Neck1")),
        (("lowerback", "upperback"), ("LowerBack", "Spine")),
        (("rfemur", "rtibia"), ("RightUpLeg", "RightLeg")),
    ];
    let j = |s: &mocapdb::Skeleton, n: &str| s.find_joint(n).unwrap();
    for f in 0..amc.frame_count() {
        let (pa, pb) = (pose(&amc, f), pose(&bvh, f + 1));
        for (a, b) in same_place {
            let (x, y) = (pa.positions[j(sa, a)], pb.positions[j(sb, b)]);
            let d = (0..3).map(|i| (x[i] - y[i]).abs()).fold(0.0, f64::max);
            assert!(d < 0.05, "frame {f}: {a} {x:?} vs {b} {y:?}");
        }
        for ((a0, a1), (b0, b1)) in same_direction {
            let dir =
                |p: &mocapdb::model::kinematics::Pose, s: &mocapdb::Skeleton, u: &str, v: &str| {
                    let (q, r) = (p.positions[j(s, u)], p.positions[j(s, v)]);
                    let w = [r[0] - q[0], r[1] - q[1], r[2] - q[2]];
                    let n = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
                    w.map(|c| c / n)
                };
            let (u, w) = (dir(&pa, sa, a0, a1), dir(&pb, sb, b0, b1));
            let cos = (u[0] * w[0] + u[1] * w[1] + u[2] * w[2]).clamp(-1.0, 1.0);
            assert!(
                cos.acos().to_degrees() < 0.05,
                "frame {f}: {a0}->{a1} vs {b0}->{b1}"
            );
        }
    }
}
