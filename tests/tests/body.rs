//! The `body` space across frame rates and skeletons (docs/design.md 9.11): a 30 fps clip
//! finds the same action in a 120 fps take, matches come back in each motion's own frames,
//! and every skipped motion is counted with its reason and remedy.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb::database::MotionDb;
use mocapdb::search::{Request, SkipReason};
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

/// `m` with every joint renamed (`Hips` to `bone_Hips`): another skeleton to the name-based
/// spaces, the same body to `body` (its names still say what each joint is).
fn renamed(m: &Motion, name: &str) -> Motion {
    let joints: Vec<Joint> = m
        .skeleton()
        .joints()
        .iter()
        .map(|j| Joint {
            name: format!("rig:{}", j.name),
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
    assert_eq!((r.searched, r.skipped), (0, 1));
    assert_eq!(r.skip_reasons[0].reason, SkipReason::OtherFrameRate);
    assert!(
        r.skip_summary().contains("another frame rate; use ON body"),
        "{}",
        r.skip_summary()
    );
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
    assert_eq!((r.searched, r.skipped), (1, 1));
    assert_eq!(r.skip_reasons[0].reason, SkipReason::OtherSkeleton);
    assert_eq!(r.skip_reasons[0].skeletons, 1);
    assert!(
        r.skip_summary()
            .contains("their joints differ; use ON body")
    );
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
    assert_eq!((r.searched, r.skipped), (1, 1));
    assert_eq!(r.skip_reasons[0].reason, SkipReason::NoBody);
    assert!(
        r.skip_summary().contains("lacks canonical joints"),
        "{}",
        r.skip_summary()
    );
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
