//! The `body` space across frame rates and skeletons (docs/design.md 9.11): a 30 fps clip
//! finds the same action in a 120 fps take, matches come back in each motion's own frames,
//! and every skipped motion is counted with its reason and remedy.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb::database::MotionDb;
use mocapdb::search::{Request, SearchResult, SkipReason};
use mocapdb::synthetic::{self, Action, Config};
use mocapdb::{FeatureSpace, FrameRange, Joint, Motion, Skeleton};

fn generated(fps: f64, name: &str) -> synthetic::Take {
    synthetic::generate(&Config {
        seconds: 30.0,
        fps,
        seed: 21,
        name: name.into(),
        ..Default::default()
    })
}

/// `m` with every joint renamed by `rename`, as motion `name`.
fn with_names(m: &Motion, name: &str, rename: impl Fn(&str) -> String) -> Motion {
    let joints: Vec<Joint> = m
        .skeleton()
        .joints()
        .iter()
        .map(|j| Joint {
            name: rename(&j.name),
            ..j.clone()
        })
        .collect();
    let s = Skeleton::new(joints).unwrap();
    Motion::new(
        name,
        s,
        m.frame_time(),
        m.frame_count(),
        m.curves().to_vec(),
    )
    .unwrap()
}

/// `m` with every joint renamed (`Hips` to `rig:Hips`): another skeleton to the name-based
/// spaces, the same body to `body` (the namespace is not part of a joint's role).
fn renamed(m: &Motion, name: &str) -> Motion {
    with_names(m, name, |n| format!("rig:{n}"))
}

#[test]
fn a_30_fps_clip_finds_its_kick_in_the_same_take_at_120_fps() {
    let g30 = generated(30.0, "g30");
    let g120 = generated(120.0, "g120");
    let db = MotionDb::in_memory().unwrap();
    db.insert(&g30.motion).unwrap();
    db.insert(&g120.motion).unwrap();
    let kick = g30
        .labels
        .iter()
        .find(|l| l.action == Action::Kick && l.end - l.start >= 30)
        .expect("a kick in the take");
    let clip = FrameRange {
        start: kick.start,
        end: kick.end,
    };
    let mut req = Request::new("g30", clip);
    req.space = FeatureSpace::Body;
    req.scope = Some(vec!["g120".into()]);
    let found = db.run(&req).unwrap();
    let best = &found.matches[0];
    assert_eq!(best.motion, "g120");
    // The same seconds, in the 120 fps take's own frames.
    let seconds = |r: FrameRange, ft: f64| (r.start as f64 * ft, r.end as f64 * ft);
    let (a, b) = seconds(clip, 1.0 / 30.0);
    let (c, d) = seconds(best.range, best.frame_time);
    assert!(
        (a - c).abs() < 0.1 && (b - d).abs() < 0.1,
        "clip {a:.2}-{b:.2} s, match {c:.2}-{d:.2} s"
    );
    let kick120 = g120.labels.iter().find(|l| {
        l.action == Action::Kick
            && l.start as f64 / 120.0 <= c + 0.1
            && l.end as f64 / 120.0 >= d - 0.1
    });
    assert!(
        kick120.is_some(),
        "the match {:?} is not a kick of g120",
        best.range
    );
    assert!((best.range.len() as f64 / 4.0 - clip.len() as f64).abs() <= 2.0);

    // In `rotations` the 120 fps take is skipped, with the reason and the remedy.
    req.space = FeatureSpace::Rotations;
    let r = db.run(&req).unwrap();
    assert_one_skip(
        &r,
        0,
        SkipReason::OtherFrameRate,
        "another frame rate; use ON body",
    );
}

/// `r` searched `searched` motions and skipped one, for `reason`, saying `text`.
fn assert_one_skip(r: &SearchResult, searched: usize, reason: SkipReason, text: &str) {
    assert_eq!((r.searched, r.skipped), (searched, 1));
    assert_eq!(r.skip_reasons[0].reason, reason);
    assert!(r.skip_summary().contains(text), "{}", r.skip_summary());
}

#[test]
fn other_skeletons_are_skipped_with_the_remedy_and_found_on_body() {
    let g = generated(30.0, "g");
    let db = MotionDb::in_memory().unwrap();
    db.insert(&g.motion).unwrap();
    db.insert(&renamed(&g.motion, "other")).unwrap();
    let clip = FrameRange {
        start: 100,
        end: 160,
    };
    let mut req = Request::new("g", clip);
    let r = db.run(&req).unwrap();
    assert_one_skip(
        &r,
        1,
        SkipReason::OtherSkeleton,
        "their joints differ; use ON body",
    );
    assert_eq!(r.skip_reasons[0].skeletons, 1);
    req.space = FeatureSpace::Body;
    let r = db.run(&req).unwrap();
    assert_eq!((r.searched, r.skipped), (2, 0));
    // The renamed copy's own frames are the clip's: distance 0, found first.
    let best = &r.matches[0];
    assert_eq!((best.motion.as_str(), best.range), ("other", clip));
    assert!(best.distance < 1e-9, "{}", best.distance);
}

#[test]
fn a_rig_without_a_body_is_skipped_with_its_reason() {
    let g = generated(30.0, "g");
    // Only the root chain and one limb: no canonical body.
    let s = g.motion.skeleton();
    let keep: Vec<usize> = (0..s.joint_count())
        .filter(|&j| s.joint(j).parent.is_none() || s.joint(j).parent == Some(0))
        .take(2)
        .collect();
    let joints: Vec<Joint> = keep
        .iter()
        .map(|&j| Joint {
            parent: s.joint(j).parent.map(|_| 0),
            ..s.joint(j).clone()
        })
        .collect();
    let stub = Skeleton::new(joints).unwrap();
    let channels: Vec<usize> = keep
        .iter()
        .flat_map(|&j| {
            let first = s.first_channel(j);
            first..first + s.joint(j).channels.len()
        })
        .collect();
    let frames = g.motion.frame_count();
    let curves: Vec<f32> = channels
        .iter()
        .flat_map(|&c| g.motion.curve(c).to_vec())
        .collect();
    let stub = Motion::new("stub", stub, g.motion.frame_time(), frames, curves).unwrap();
    let db = MotionDb::in_memory().unwrap();
    db.insert(&g.motion).unwrap();
    db.insert(&stub).unwrap();
    let mut req = Request::new("g", FrameRange { start: 30, end: 90 });
    req.space = FeatureSpace::Body;
    let r = db.run(&req).unwrap();
    assert_one_skip(&r, 1, SkipReason::NoBody, "lacks canonical joints");
    // Its own clip cannot be searched on body: the error says why.
    let e = db
        .run(&Request {
            space: FeatureSpace::Body,
            ..Request::new("stub", FrameRange { start: 0, end: 30 })
        })
        .unwrap_err()
        .to_string();
    assert!(e.contains("canonical"), "{e}");
}

/// Storing `body` adds at most 20% to a database's bytes per frame (issue 20's budget) on the
/// shared BVH library as a whole, on its 120 fps CMU takes (whose body rows are a quarter of
/// their frames) and on the 30 fps Bandai takes alone, the hardest case (one body row per
/// frame, 253 frames a take, so per-motion page overhead weighs): `body` values are stored
/// in 16 bits (`database::values`), which is what brings Bandai from +24% to +17%.
#[test]
fn storing_body_costs_at_most_a_fifth_more_bytes_per_frame() {
    use mocapdb::database::Config;
    let Some(mocap) = mocapdb_tests::shared_dir("mocap") else {
        return;
    };
    for set in ["bvh/cmu-daz-przestr", "bvh/bandai-namco-ds1", "bvh"] {
        let files = mocapdb_tests::files_with_ext(&mocap.join(set), "bvh");
        let motions: Vec<Motion> = files
            .iter()
            .map(|f| {
                mocapdb::formats::read_bvh(f, Default::default())
                    .unwrap()
                    .motion
            })
            .collect();
        let frames: usize = motions.iter().map(Motion::frame_count).sum();
        let size = |spaces: Vec<FeatureSpace>, tag: &str| -> u64 {
            let dir = std::env::temp_dir()
                .join(format!("mocapdb-body-size-{}-{tag}", std::process::id()));
            let _ = std::fs::remove_dir_all(&dir);
            std::fs::create_dir_all(&dir).unwrap();
            let path = dir.join("db.mocapdb");
            let db = MotionDb::create(&path).unwrap();
            db.set_config(&Config {
                stored_spaces: spaces,
                ..Default::default()
            })
            .unwrap();
            db.insert_all(&motions).unwrap();
            drop(db);
            let bytes = std::fs::metadata(&path).unwrap().len();
            let _ = std::fs::remove_dir_all(&dir);
            bytes
        };
        let without = size(vec![FeatureSpace::Rotations], "rot");
        let with = size(vec![FeatureSpace::Rotations, FeatureSpace::Body], "body");
        let ratio = with as f64 / without as f64;
        eprintln!(
            "{set}: {frames} frames, {:.0} bytes/frame with rotations, {:.0} with body too: +{:.1}%",
            without as f64 / frames as f64,
            with as f64 / frames as f64,
            (ratio - 1.0) * 100.0
        );
        let budget = 1.20;
        assert!(
            ratio <= budget,
            "{set}: body adds {:.1}%",
            (ratio - 1.0) * 100.0
        );
    }
}

#[test]
fn an_exclude_clip_of_another_skeleton_is_an_error_except_on_body() {
    let g = generated(30.0, "g");
    let db = MotionDb::in_memory().unwrap();
    db.insert(&g.motion).unwrap();
    db.insert(&renamed(&g.motion, "other")).unwrap();
    let statement = |space: &str| {
        format!("MATCH \"g\"[100:160] ON {space} EXCLUDE \"other\"[0:60] WITHIN 0.5 LIMIT 3")
    };
    let e = db
        .execute_text(&statement("rotations"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("another skeleton") && e.contains("ON body"),
        "{e}"
    );
    let out = db.execute_text(&statement("body")).unwrap();
    assert_eq!(out.len(), 1);
}

/// `m` in Bandai's naming convention (`UpperArm_L` for `LeftArm`, ...): another skeleton to
/// every name-based space and to the edits' channel names, the same body to `body`.
fn bandai_named(m: &Motion, name: &str) -> Motion {
    let rename = |n: &str| -> String {
        let table = [
            ("LeftUpLeg", "UpperLeg_L"),
            ("LeftLeg", "LowerLeg_L"),
            ("LeftFoot", "Foot_L"),
            ("LeftToeBase", "Toes_L"),
            ("RightUpLeg", "UpperLeg_R"),
            ("RightLeg", "LowerLeg_R"),
            ("RightFoot", "Foot_R"),
            ("RightToeBase", "Toes_R"),
            ("Spine1", "Chest"),
            ("LeftShoulder", "Shoulder_L"),
            ("LeftArm", "UpperArm_L"),
            ("LeftForeArm", "LowerArm_L"),
            ("LeftHand", "Hand_L"),
            ("RightShoulder", "Shoulder_R"),
            ("RightArm", "UpperArm_R"),
            ("RightForeArm", "LowerArm_R"),
            ("RightHand", "Hand_R"),
        ];
        table
            .iter()
            .find(|(a, _)| *a == n)
            .map_or_else(|| format!("rig:{n}"), |(_, b)| b.to_string())
    };
    with_names(m, name, rename)
}

#[test]
fn edits_replicate_across_skeletons_through_the_canonical_body() {
    let g = generated(30.0, "g");
    let db = MotionDb::in_memory().unwrap();
    db.insert(&g.motion).unwrap();
    let other = bandai_named(&g.motion, "other");
    db.insert(&other).unwrap();
    let before = db.load("other").unwrap().unwrap();
    // A channel edit on the query's LeftArm lands on the match's UpperArm_L, the same
    // canonical joint (left_shoulder); the match is the query's own frames, so the two agree.
    db.execute_text(
        "MATCH \"g\"[100:160] ON body IN \"other\" LIMIT 1; EDIT \"g\"[100:160] SET displace(\"LeftArm.Zrotation\", keys = (130: 20)), smooth(legs, sigma = 2) REPLICATE TO $1",
    )
    .unwrap();
    let (g2, o2) = (
        db.load("g").unwrap().unwrap(),
        db.load("other").unwrap().unwrap(),
    );
    let gc = g2.skeleton().find_channel("LeftArm.Zrotation").unwrap();
    let oc = o2.skeleton().find_channel("UpperArm_L.Zrotation").unwrap();
    let oc_before = before
        .skeleton()
        .find_channel("UpperArm_L.Zrotation")
        .unwrap();
    assert!(
        (o2.value(130, oc) - before.value(130, oc_before) - 20.0).abs() < 1e-3,
        "the displacement reached the match"
    );
    // Inside the match's fade (its first and last 7 frames blend into the untouched ones).
    for t in 108..152 {
        assert!(
            (g2.value(t, gc) - o2.value(t, oc)).abs() < 1e-3,
            "frame {t}"
        );
    }
    // Legs were smoothed on the match's own legs.
    let knee = o2.skeleton().find_channel("LowerLeg_L.Xrotation").unwrap();
    let gknee = g2.skeleton().find_channel("LeftLeg.Xrotation").unwrap();
    assert!((o2.value(120, knee) - g2.value(120, gknee)).abs() < 1e-3);
    db.execute_text("UNDO").unwrap();
    assert_eq!(
        db.load("other").unwrap().unwrap().curves(),
        before.curves(),
        "UNDO is bit-exact"
    );
    // A joint the canonical body does not have cannot be carried: a clear refusal.
    let e = db
        .execute_text(
            "MATCH \"g\"[100:160] ON body IN \"other\" LIMIT 1; EDIT \"g\"[100:160] SET displace(\"LHipJoint.Zrotation\", keys = (130: 5)) REPLICATE TO $1",
        )
        .unwrap_err()
        .to_string();
    assert!(e.contains("not a joint of the canonical body"), "{e}");
    assert_eq!(db.load("other").unwrap().unwrap().curves(), before.curves());
}

#[test]
fn a_30_fps_edit_replicates_onto_its_120_fps_match() {
    let g30 = generated(30.0, "g30");
    let g120 = generated(120.0, "g120");
    let db = MotionDb::in_memory().unwrap();
    db.insert(&g30.motion).unwrap();
    db.insert(&g120.motion).unwrap();
    db.execute_text(
        "MATCH \"g30\"[90:150] ON body IN \"g120\" LIMIT 1; EDIT \"g30\"[90:150] SET displace(\"LeftArm.Zrotation\", keys = (120: 30)) REPLICATE TO $1",
    )
    .unwrap();
    let before = g120.motion.clone();
    let after = db.load("g120").unwrap().unwrap();
    let c = after.skeleton().find_channel("LeftArm.Zrotation").unwrap();
    // The displacement peaks near 4 s (frame 120 at 30 fps is frame 480 at 120 fps).
    let peak = (0..after.frame_count())
        .max_by(|&a, &b| {
            let d = |t: usize| (after.value(t, c) - before.value(t, c)).abs();
            d(a).total_cmp(&d(b))
        })
        .unwrap();
    assert!((peak as i64 - 480).abs() <= 8, "peak at frame {peak}");
    let d = after.value(peak, c) - before.value(peak, c);
    assert!((d - 30.0).abs() < 3.0, "peak displacement {d}");
}

/// `positions` weighs a joint by its own position columns: ACCAD's hands have static
/// rotation channels but move with the arms, and keep their default weight.
#[test]
fn positions_keep_joints_whose_rotations_are_static_but_which_move() {
    let Some(holdout) = mocapdb_tests::shared_dir("mocap-holdout") else {
        return;
    };
    let file = holdout.join("accad-possumwood/Male2_Extended_1.bvh");
    let m = mocapdb::formats::read_bvh(&file, Default::default())
        .unwrap()
        .motion;
    let hand = m.skeleton().find_joint("LeftHand").unwrap();
    assert!(
        mocapdb::features::static_joints(&m)[hand],
        "ACCAD's LeftHand rotations are static"
    );
    let f = mocapdb::MotionFeatures::compute(&m);
    for space in [FeatureSpace::Positions, FeatureSpace::Body] {
        let x = f.get(space);
        let w = mocapdb::default_weights(&m, x);
        let weighted: Vec<&str> = x
            .columns()
            .iter()
            .zip(&w)
            .filter(|(c, w)| c.joint == hand && **w > 0.0)
            .map(|(c, _)| c.name.as_str())
            .collect();
        assert!(
            !weighted.is_empty(),
            "{space}: the hand's columns lost their weight"
        );
    }
}

#[test]
fn show_skeletons_and_describe_say_which_group_and_mapping() {
    use mocapdb::execute::Output;
    let g = generated(30.0, "g");
    let db = MotionDb::in_memory().unwrap();
    db.insert(&g.motion).unwrap();
    db.insert(&bandai_named(&g.motion, "other")).unwrap();
    db.insert(&renamed(&g.motion, "copy")).unwrap();
    let text = |src: &str| -> Vec<String> {
        match db.execute_text(src).unwrap().pop() {
            Some(Output::Text(lines)) => lines,
            other => panic!("{other:?}"),
        }
    };
    let lines = text("SHOW SKELETONS");
    assert_eq!(lines[0], "3 skeleton(s)");
    let other = lines
        .iter()
        .position(|l| l.contains(": other"))
        .expect("a group holding 'other'");
    assert!(
        lines[other].contains("1 motion(s) at 30.000 fps"),
        "{}",
        lines[other]
    );
    let mapping = lines[other + 1..other + 6].join(" ");
    assert!(mapping.contains("all 22 canonical joints"), "{mapping}");
    assert!(mapping.contains("left_shoulder=UpperArm_L"), "{mapping}");
    let d = text("DESCRIBE \"other\"").join("\n");
    assert!(d.contains("skeleton group: ") && d.contains(" of 3"), "{d}");
    assert!(d.contains("left_knee=LowerLeg_L"), "{d}");
    let Some(Output::Motions(rows)) = db.execute_text("SHOW MOTIONS").unwrap().pop() else {
        panic!("SHOW MOTIONS")
    };
    let groups: std::collections::BTreeSet<usize> = rows.iter().map(|r| r.skeleton).collect();
    assert_eq!(groups.len(), 3, "{rows:?}");
}

#[test]
fn map_joint_corrects_a_skeleton_in_the_database_and_persists() {
    use mocapdb::maintenance::integrity::check_db;
    let g = generated(30.0, "g");
    let dir = std::env::temp_dir().join(format!("mocapdb-map-joint-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("db.mocapdb");
    let db = MotionDb::create(&path).unwrap();
    db.insert(&g.motion).unwrap();
    db.insert(&bandai_named(&g.motion, "other")).unwrap();
    let clip = FrameRange {
        start: 100,
        end: 160,
    };
    let best = |db: &MotionDb| {
        let mut req = Request::new("g", clip);
        req.space = FeatureSpace::Body;
        req.scope = Some(vec!["other*".into()]);
        let r = db.run(&req).unwrap();
        (r.matches[0].motion.clone(), r.matches[0].distance)
    };
    assert!(best(&db).1 < 1e-9);
    // A wrong correction moves the body: the copy no longer matches exactly.
    let out = db
        .execute_text("MAP JOINT \"LowerArm_L\" TO left_shoulder FOR SKELETON OF \"other\"")
        .unwrap();
    let text = format!("{out:?}");
    assert!(
        text.contains("body derived again for 1 motion(s)"),
        "{text}"
    );
    assert!(
        text.contains("left_shoulder=LowerArm_L (MAP JOINT)"),
        "{text}"
    );
    assert!(best(&db).1 > 1.0, "{:?}", best(&db));
    assert!(check_db(&db).is_clean());
    // It is stored: a reopened database keeps it, and a new motion of the skeleton gets it.
    drop(db);
    let db = MotionDb::open(&path).unwrap();
    db.insert(&bandai_named(&g.motion, "other2")).unwrap();
    let f = |n: &str| db.load_features(n).unwrap().unwrap().body_space;
    assert_eq!(f("other"), f("other2"));
    assert_ne!(f("other"), f("g"));
    // Mapping the shoulder back restores the exact match, for both motions.
    db.execute_text("MAP JOINT \"UpperArm_L\" TO left_shoulder FOR SKELETON OF \"other\"")
        .unwrap();
    assert_eq!(f("other"), f("g"));
    assert_eq!(f("other2"), f("g"));
    assert!(best(&db).1 < 1e-9);
    let report = check_db(&db);
    assert!(report.is_clean(), "{:#?}", report.storage.problems);
    // Unknown joints and canonical names are refused with a suggestion.
    let e = db
        .execute_text("MAP JOINT \"UpperArm_X\" TO left_shoulder FOR SKELETON OF \"other\"")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("UpperArm_X") && e.contains("did you mean"),
        "{e}"
    );
    let e = db
        .execute_text("MAP JOINT \"UpperArm_L\" TO left_sholder FOR SKELETON OF \"other\"")
        .unwrap_err()
        .to_string();
    assert!(e.contains("left_shoulder"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
