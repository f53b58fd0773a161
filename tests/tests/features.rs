//! The feature spaces do what they promise: `rotations` and `positions` see through Euler
//! ambiguity, wrap-around, global placement, heading and units; `angles` does not.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb::model::rotation::{from_euler, to_euler};
use mocapdb::synthetic::{self, Config};
use mocapdb::{Axis, ChannelKind, FeatureSpace, Motion, MotionFeatures, default_weights};

fn take() -> Motion {
    synthetic::generate(&Config {
        seconds: 8.0,
        seed: 9,
        fps: 30.0,
        ..Default::default()
    })
    .motion
}

/// Rewrites every non-root joint's rotation with the *other* Euler solution
/// (a + 180, 180 - b, c + 180 for a Tait-Bryan order), plus a turn of 360: the same pose.
fn alternative_euler(m: &Motion) -> Motion {
    let s = m.skeleton().clone();
    let frames = m.frame_count();
    let mut curves = m.curves().to_vec();
    for j in 1..s.joint_count() {
        let order = s.joint(j).rotation_order();
        if order.len() != 3 {
            continue;
        }
        let first = s.first_channel(j);
        let offs: Vec<usize> = s
            .joint(j)
            .channels
            .iter()
            .enumerate()
            .filter(|(_, c)| c.is_rotation())
            .map(|(i, _)| first + i)
            .collect();
        for f in 0..frames {
            let a = offs
                .iter()
                .map(|&c| f64::from(curves[c * frames + f]))
                .collect::<Vec<_>>();
            let alt = [a[0] + 180.0 + 360.0, 180.0 - a[1], a[2] - 180.0];
            // Check it really is the same rotation before using it.
            let (r1, r2) = (from_euler(&order, &a), from_euler(&order, &alt));
            for (x, y) in r1.iter().flatten().zip(r2.iter().flatten()) {
                assert!((x - y).abs() < 1e-9);
            }
            for (k, &c) in offs.iter().enumerate() {
                curves[c * frames + f] = alt[k] as f32;
            }
        }
    }
    Motion::new("alt", s, m.frame_time(), frames, curves).unwrap()
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

#[test]
fn rotations_and_positions_ignore_the_euler_solution() {
    let m = take();
    let alt = alternative_euler(&m);
    let (fa, fb) = (MotionFeatures::compute(&m), MotionFeatures::compute(&alt));
    assert!(
        max_diff(fa.angles.data(), fb.angles.data()) > 90.0,
        "angles see a different motion"
    );
    assert!(max_diff(fa.rotations.data(), fb.rotations.data()) < 1e-5);
    assert!(max_diff(fa.positions.data(), fb.positions.data()) < 1e-4);
}

#[test]
fn positions_ignore_placement_heading_and_units() {
    let m = take();
    let s = m.skeleton();
    let frames = m.frame_count();
    // Move the whole take 500 units away, turn it 130 degrees, and scale it to inches.
    let scale = 1.0 / 2.54;
    let mut joints = s.joints().to_vec();
    for j in &mut joints {
        j.offset = j.offset.map(|v| v * scale);
        j.end_site = j.end_site.map(|e| e.map(|v| v * scale));
    }
    let s2 = mocapdb::Skeleton::new(joints).unwrap();
    let mut curves = m.curves().to_vec();
    let turn = from_euler(&[Axis::Y], &[130.0]);
    let order = s.joint(0).rotation_order();
    let pos: Vec<usize> = (0..3).map(|i| s.first_channel(0) + i).collect();
    let rot: Vec<usize> = s
        .joint(0)
        .channels
        .iter()
        .enumerate()
        .filter(|(_, c)| c.is_rotation())
        .map(|(i, _)| s.first_channel(0) + i)
        .collect();
    assert_eq!(
        s.joint(0).channels[..3],
        [
            ChannelKind::Position(Axis::X),
            ChannelKind::Position(Axis::Y),
            ChannelKind::Position(Axis::Z)
        ]
    );
    for f in 0..frames {
        let p: Vec<f64> = pos
            .iter()
            .map(|&c| f64::from(curves[c * frames + f]))
            .collect();
        let q = mocapdb::model::rotation::apply(&turn, &[p[0], p[1], p[2]]);
        let moved = [q[0] * scale + 500.0, q[1] * scale, q[2] * scale - 300.0];
        for (k, &c) in pos.iter().enumerate() {
            curves[c * frames + f] = moved[k] as f32;
        }
        let a: Vec<f64> = rot
            .iter()
            .map(|&c| f64::from(curves[c * frames + f]))
            .collect();
        let r = mocapdb::model::rotation::mul(&turn, &from_euler(&order, &a));
        let e = to_euler(&r, [order[0], order[1], order[2]]);
        for (k, &c) in rot.iter().enumerate() {
            curves[c * frames + f] = e[k] as f32;
        }
    }
    let moved = Motion::new("moved", s2, m.frame_time(), frames, curves).unwrap();
    let (fa, fb) = (MotionFeatures::compute(&m), MotionFeatures::compute(&moved));
    assert!(max_diff(fa.positions.data(), fb.positions.data()) < 1e-3);
    assert!(max_diff(fa.rotations.data(), fb.rotations.data()) < 1e-5);
    assert!((fa.body.height * scale - fb.body.height).abs() < 1e-6 * fa.body.height);
}

#[test]
fn rotation_feature_distance_grows_with_angle() {
    // For a fixed axis the 6-D distance is monotonic in the angle.
    let mut last = -1.0;
    for deg in (0..=180).step_by(10) {
        let r = from_euler(&[Axis::X], &[f64::from(deg)]);
        let d: f64 = [
            (r[0][0] - 1.0),
            r[1][0],
            r[2][0],
            r[0][1],
            (r[1][1] - 1.0),
            r[2][1],
        ]
        .iter()
        .map(|v| v * v)
        .sum();
        assert!(d > last);
        last = d;
    }
}

#[test]
fn default_weights_skip_root_and_static_joints_and_lower_the_hands_in_rotations() {
    let m = take();
    let f = MotionFeatures::compute(&m);
    for space in FeatureSpace::ALL {
        let matrix = f.get(space);
        let w = default_weights(&m, matrix);
        for (c, col) in matrix.columns().iter().enumerate() {
            let joint = &m.skeleton().joint(col.joint).name;
            if joint == "Hips" {
                assert_eq!(w[c], 0.0, "{}", col.name);
            }
            if joint == "LeftLeg" && col.rotation {
                assert_eq!(w[c], 1.0, "{}", col.name);
            }
            if joint == "LeftHand" && col.rotation {
                let hand = match space {
                    FeatureSpace::Rotations => mocapdb::features::ROTATIONS_HAND_WEIGHT,
                    _ => 1.0,
                };
                assert_eq!(w[c], hand, "{} in {space}", col.name);
            }
        }
    }
    let rot = &f.rotations;
    assert!(
        rot.columns()
            .iter()
            .any(|c| c.name.starts_with("LeftHand.")),
        "the take has hand columns to weight"
    );
    let v = f.angles.with_velocities(m.frame_time());
    let c = v.find("LeftLeg.Xrotation.vel").unwrap();
    let w = default_weights(&m, &v);
    assert_eq!(w[c], 0.0, "velocity columns are opt-in");
}

#[test]
fn groups_resolve_on_every_shared_skeleton() {
    let Some(main) = mocapdb_tests::shared_dir("mocap") else {
        return;
    };
    let mut files = mocapdb_tests::files_with_ext(&main, "bvh");
    files.extend(mocapdb_tests::files_with_ext(&main, "asf"));
    if let Some(h) = mocapdb_tests::shared_dir("mocap-holdout") {
        files.extend(mocapdb_tests::files_with_ext(&h, "bvh"));
    }
    for path in files {
        let skeleton = if path.extension().is_some_and(|e| e == "asf") {
            mocapdb::formats::read_asf(&path).unwrap().skeleton
        } else {
            mocapdb::formats::read_bvh(&path, Default::default())
                .unwrap()
                .motion
                .skeleton()
                .clone()
        };
        let parts = mocapdb::BodyParts::resolve(&skeleton);
        for g in [
            "torso",
            "head",
            "left_arm",
            "right_arm",
            "left_leg",
            "right_leg",
            "hands",
            "feet",
        ] {
            assert!(
                !parts.group(g).unwrap().is_empty(),
                "{}: group {g} is empty",
                path.display()
            );
        }
        let left = parts.group("left_leg").unwrap();
        let right = parts.group("right_leg").unwrap();
        assert!(
            left.iter().all(|j| !right.contains(j)),
            "{}: a joint on both sides",
            path.display()
        );
        assert!(
            parts.unassigned().is_empty(),
            "{}: unassigned {:?}",
            path.display(),
            parts
                .unassigned()
                .iter()
                .map(|&j| &skeleton.joint(j).name)
                .collect::<Vec<_>>()
        );
    }
}
