//! Replicated editing end to end: the oracle tests of the editing issue (matches that are
//! known time-warped copies of the query), UNDO bit for bit and across reopening, atomicity
//! under injected crashes, and the boundary-continuity rule on every replicated edit.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb::database::MotionDb;
use mocapdb::edit::timewarp::{TimeMap, resample};
use mocapdb::edit::{Op, Step, apply, channels};
use mocapdb::execute::{Output, Session};
use mocapdb::{FrameRange, Motion, synthetic};
use mocapdb_storage::Database;
use mocapdb_storage::sim::{CrashBackend, SimRng};
use mocapdb_tests::knob;

/// The query take (a 4 s walk-like synthetic take) and copies of its frames [30:90) under
/// known time warps: scale 1.2, scale 0.85 and a keyed warp, each its own motion.
fn oracle_motions() -> (Motion, FrameRange, Vec<(Motion, TimeMap)>) {
    let take = synthetic::generate(&synthetic::Config {
        seconds: 4.0,
        fps: 30.0,
        seed: 11,
        noise: 0.0,
        name: "query".into(),
        ..Default::default()
    })
    .motion;
    let q = FrameRange { start: 30, end: 90 };
    let clip = take.slice(q, "clip").unwrap();
    let whole = FrameRange { start: 0, end: 60 };
    let warps = [
        ("slow", TimeMap::scale(60, 1.2).unwrap()),
        ("fast", TimeMap::scale(60, 0.85).unwrap()),
        (
            "keyed",
            TimeMap::keys(whole, &[(20.0, 26.0), (40.0, 44.0)]).unwrap(),
        ),
    ];
    let copies = warps
        .into_iter()
        .map(|(name, map)| {
            let (mut m, _) = resample(&clip, whole, &map).unwrap();
            m.set_name(name);
            (m, map)
        })
        .collect();
    (take, q, copies)
}

fn db_with(motions: &[&Motion]) -> MotionDb {
    let db = MotionDb::in_memory().unwrap();
    for m in motions {
        db.insert(m).unwrap();
    }
    db
}

fn run(db: &MotionDb, s: &mut Session, text: &str) -> Vec<Output> {
    let mut out = Vec::new();
    db.execute_each_in(s, text, |o| out.push(o))
        .unwrap_or_else(|e| panic!("{text}: {e}"));
    out
}

fn matches(db: &MotionDb, s: &mut Session, text: &str) -> Vec<(String, FrameRange)> {
    match run(db, s, text).pop() {
        Some(Output::Matches { result, .. }) => result
            .matches
            .into_iter()
            .map(|m| (m.motion, m.range))
            .collect(),
        other => panic!("{other:?}"),
    }
}

/// Largest frame-to-frame jump of channel `c` at the boundaries of `r`, and inside `m`.
fn boundary_ok(before: &Motion, after: &Motion, r: FrameRange) {
    for c in 0..after.skeleton().channel_count() {
        let jump = |m: &Motion, t: usize| (m.curve(c)[t + 1] - m.curve(c)[t]).abs();
        let inside = (0..before.frame_count() - 1)
            .map(|t| jump(before, t))
            .fold(0.0f32, f32::max);
        for t in [r.start.checked_sub(1), Some(r.end - 1)]
            .into_iter()
            .flatten()
        {
            if t + 1 < after.frame_count() {
                let j = jump(after, t);
                assert!(
                    j <= 1.5 * inside + 1e-3,
                    "{} channel {} jumps {j} at frame {t} (largest inside: {inside})",
                    after.name(),
                    after.skeleton().channel_name(c)
                );
            }
        }
    }
}

#[test]
fn match_finds_the_warped_copies() {
    let (take, _, copies) = oracle_motions();
    let db = db_with(&[&take, &copies[0].0, &copies[1].0, &copies[2].0]);
    let mut s = Session::new();
    let mut found = matches(&db, &mut s, "MATCH query[30:90] STRETCH 25% LIMIT 3");
    found.sort();
    let want: Vec<(String, FrameRange)> = ["fast", "keyed", "slow"]
        .iter()
        .map(|n| {
            let len = copies
                .iter()
                .find(|c| c.0.name() == *n)
                .unwrap()
                .0
                .frame_count();
            (n.to_string(), FrameRange { start: 0, end: len })
        })
        .collect();
    assert_eq!(found, want);
}

#[test]
fn replicated_displacement_equals_the_edited_query_under_the_same_warp() {
    let (take, q, copies) = oracle_motions();
    let db = db_with(&[&take, &copies[0].0, &copies[1].0, &copies[2].0]);
    let mut s = Session::new();
    matches(&db, &mut s, "MATCH query[30:90] STRETCH 25% LIMIT 3");
    run(
        &db,
        &mut s,
        "EDIT query[30:90] SET displace(arms, keys = (45: 12, 60: -6, 75: 9)) REPLICATE TO $last",
    );
    let edited = db.load("query").unwrap().unwrap();
    let chans = channels(&edited, &["arms".into()]).unwrap();
    let clip = edited.slice(q, "clip").unwrap();
    let whole = FrameRange { start: 0, end: 60 };
    let mut worst = 0.0f32;
    for (orig, map) in &copies {
        let (expected, _) = resample(&clip, whole, map).unwrap();
        let got = db.load(orig.name()).unwrap().unwrap();
        for c in 0..got.skeleton().channel_count() {
            for t in 0..got.frame_count() {
                let err = (got.value(t, c) - expected.value(t, c)).abs();
                if chans.contains(&c) {
                    worst = worst.max(err);
                } else {
                    assert_eq!(got.value(t, c), orig.value(t, c), "untouched channel moved");
                }
            }
        }
        boundary_ok(
            orig,
            &got,
            FrameRange {
                start: 0,
                end: got.frame_count(),
            },
        );
    }
    // The stated tolerance: one frame's change of the query's displacement. The path is
    // discrete, so a match frame that lies between two query frames takes the displacement
    // of one of them (or their mean); the warped copies are also resampled between frames.
    let step = chans
        .iter()
        .flat_map(|&c| (q.start..q.end - 1).map(move |t| (c, t)))
        .map(|(c, t)| {
            let d = |t: usize| edited.value(t, c) - take.value(t, c);
            (d(t + 1) - d(t)).abs()
        })
        .fold(0.0f32, f32::max);
    eprintln!(
        "oracle: worst deviation {worst} degrees, tolerance (one frame of displacement) {step}"
    );
    assert!(step > 1.0, "the displacement should be substantial: {step}");
    assert!(
        worst <= step,
        "largest deviation from the oracle: {worst} degrees, one frame's change: {step}"
    );
}

#[test]
fn replicated_smooth_equals_smoothing_each_match() {
    let (take, _, copies) = oracle_motions();
    let db = db_with(&[&take, &copies[0].0, &copies[1].0, &copies[2].0]);
    let mut s = Session::new();
    let found = matches(&db, &mut s, "MATCH query[30:90] STRETCH 25% LIMIT 3");
    run(
        &db,
        &mut s,
        "EDIT query[30:90] SET smooth(legs, sigma = 2.5) REPLICATE TO $last[1, 3]",
    );
    let step = Step {
        op: Op::Smooth(2.5),
        targets: vec!["legs".into()],
    };
    for (k, (name, range)) in found.iter().enumerate() {
        let orig = copies
            .iter()
            .find(|c| c.0.name() == name)
            .unwrap()
            .0
            .clone();
        let got = db.load(name).unwrap().unwrap();
        if k == 1 {
            assert_eq!(got, orig, "match 2 was not picked");
            continue;
        }
        let (want, _) = apply(&orig, *range, &step, 1.0).unwrap();
        assert_eq!(got, want);
        assert_ne!(got, orig);
        boundary_ok(&orig, &got, *range);
    }
}

#[test]
fn strength_by_similarity_scales_the_displacement() {
    let (take, _, copies) = oracle_motions();
    let db = db_with(&[&take, &copies[0].0, &copies[1].0, &copies[2].0]);
    let mut s = Session::new();
    let out = run(
        &db,
        &mut s,
        "MATCH query[30:90] STRETCH 25% LIMIT 3 WITHIN 50",
    );
    let Some(Output::Matches { result, .. }) = out.last() else {
        panic!()
    };
    let first = result.matches[0].clone();
    run(
        &db,
        &mut s,
        "EDIT query[30:90] SET waveshape(arms, gain = 1.5) REPLICATE TO $last STRENGTH BY SIMILARITY",
    );
    let h = db.history().unwrap();
    let clip = h[0]
        .clips
        .iter()
        .find(|c| c.motion == first.motion)
        .unwrap();
    let want = (1.0 - first.score / 50.0).clamp(0.0, 1.0);
    assert!((clip.strength - want).abs() < 1e-12);
    let orig = copies
        .iter()
        .find(|c| c.0.name() == first.motion)
        .unwrap()
        .0
        .clone();
    let step = Step {
        op: Op::Gain(1.5),
        targets: vec!["arms".into()],
    };
    let (expected, _) = apply(&orig, first.range, &step, want).unwrap();
    assert_eq!(db.load(&first.motion).unwrap().unwrap(), expected);
}

#[test]
fn keyed_timewarp_replicates_through_the_path() {
    let (take, q, copies) = oracle_motions();
    let db = db_with(&[&take, &copies[0].0]);
    let mut s = Session::new();
    matches(&db, &mut s, "MATCH query[30:90] STRETCH 25% LIMIT 1");
    run(
        &db,
        &mut s,
        "EDIT query[30:90] SET timewarp(keys = (60: 66)) REPLICATE TO $last",
    );
    // The query's range grew by 6 frames; the copy at 1.2x speed grows by about 7.
    let after = db.load("query").unwrap().unwrap();
    assert_eq!(after.frame_count(), take.frame_count() + 6);
    let slow = db.load("slow").unwrap().unwrap();
    let grown = slow.frame_count() as i64 - copies[0].0.frame_count() as i64;
    assert!((6..=8).contains(&grown), "grew by {grown}");
    let h = db.history().unwrap();
    assert_eq!(h[0].clips[0].after, (q.start, q.end + 6));
}

#[test]
fn every_operation_runs_from_a_statement_and_keeps_boundaries() {
    let (take, _, copies) = oracle_motions();
    let nod = synthetic::generate(&synthetic::Config {
        seconds: 2.0,
        fps: 30.0,
        seed: 5,
        name: "nod".into(),
        ..Default::default()
    })
    .motion;
    let db = db_with(&[&take, &copies[0].0, &copies[1].0, &nod]);
    let ops = [
        "smooth(arms, sigma = 3)",
        "filter(legs, median = 5)",
        "filter(average = 3)",
        "filter(arms, lowpass = 4)",
        "waveshape(arms, gain = 1.3)",
        "waveshape(arms, cubic = 0.4)",
        "waveshape(\"LeftArm*\", curve = (-1: -1, 0: 0.2, 1: 1))",
        "displace(\"LeftUpLeg.X*\", keys = (50: -8))",
        "blend(head, clip = nod[0:40], weight = 0.5)",
        "blend(head, clip = nod[0:40], weight = (40: 0, 60: 1, 80: 0))",
        "effort(arms, bands = (0.5, 1.5, 1.5), timing = 1.1)",
        "exaggerate(arms, amount = 1.4)",
        "timewarp(scale = 0.9)",
    ];
    for op in ops {
        let mut s = Session::new();
        let found = matches(&db, &mut s, "MATCH query[30:90] STRETCH 25% LIMIT 2");
        let before: Vec<Motion> = ["query", "slow", "fast"]
            .iter()
            .map(|n| db.load(n).unwrap().unwrap())
            .collect();
        run(
            &db,
            &mut s,
            &format!("EDIT query[30:90] SET {op} REPLICATE TO $last"),
        );
        let h = db.history().unwrap();
        let entry = h.last().unwrap();
        for clip in &entry.clips {
            let orig = before.iter().find(|m| m.name() == clip.motion).unwrap();
            let now = db.load(&clip.motion).unwrap().unwrap();
            assert_ne!(&now, orig, "{op}: {} unchanged", clip.motion);
            let r = FrameRange {
                start: clip.after.0,
                end: clip.after.1,
            };
            boundary_ok(orig, &now, r);
        }
        assert_eq!(entry.clips.len(), 1 + found.len());
        run(&db, &mut s, "UNDO");
        for m in &before {
            assert_eq!(&db.load(m.name()).unwrap().unwrap(), m, "{op}: undo");
        }
    }
}

#[test]
fn chained_edit_and_undo_are_bit_exact_and_survive_reopening() {
    let dir = std::env::temp_dir().join(format!("mocapdb-edit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("edit.mocapdb");
    let _ = std::fs::remove_file(&path);
    let (take, _, copies) = oracle_motions();
    let before_text;
    {
        let db = MotionDb::create(&path).unwrap();
        for m in [&take, &copies[0].0, &copies[1].0, &copies[2].0] {
            db.insert(m).unwrap();
        }
        let mut s = Session::new();
        let answer = "MATCH query[0:40] LIMIT 5";
        before_text = format!("{:?}", run(&db, &mut s, answer));
        matches(&db, &mut s, "MATCH query[30:90] STRETCH 25% LIMIT 3");
        run(
            &db,
            &mut s,
            "EDIT query[30:90] SET smooth(arms, sigma = 2), displace(legs, keys = (60: 5)), timewarp(scale = 1.1) REPLICATE TO $last",
        );
        run(&db, &mut s, "EDIT slow[0:30] SET waveshape(gain = 1.2)");
        assert_eq!(db.history().unwrap().len(), 2);
        assert!(db.storage().check().is_clean());
    }
    let db = MotionDb::open(&path).unwrap();
    let h = db.history().unwrap();
    assert_eq!(h.len(), 2, "history survives reopening");
    assert!(
        h[0].statement
            .starts_with("EDIT query[30:90] SET smooth(arms, sigma = 2)")
    );
    let mut s = Session::new();
    run(&db, &mut s, "UNDO; UNDO");
    for m in [&take, &copies[0].0, &copies[1].0, &copies[2].0] {
        assert_eq!(&db.load(m.name()).unwrap().unwrap(), m);
    }
    let after_text = format!("{:?}", run(&db, &mut s, "MATCH query[0:40] LIMIT 5"));
    assert_eq!(before_text, after_text, "MATCH answers after UNDO");
    match run(&db, &mut s, "UNDO").pop() {
        Some(Output::Text(t)) => assert_eq!(t, vec!["nothing to undo".to_string()]),
        other => panic!("{other:?}"),
    }
    drop(db);
    let report = mocapdb::maintenance::integrity::check_file(&path, false);
    assert!(report.is_clean(), "{report:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn undo_refuses_when_a_motion_changed_since() {
    let (take, _, copies) = oracle_motions();
    let db = db_with(&[&take, &copies[0].0]);
    let mut s = Session::new();
    run(&db, &mut s, "EDIT slow[10:50] SET smooth(sigma = 2)");
    run(&db, &mut s, "RENAME MOTION slow TO slower");
    let err = db.execute_text("UNDO").unwrap_err().to_string();
    assert!(err.contains("'slow' is gone"), "{err}");
    run(&db, &mut s, "RENAME MOTION slower TO slow; UNDO");
    assert_eq!(db.load("slow").unwrap().unwrap(), copies[0].0);
}

#[test]
fn bad_edits_are_errors_and_change_nothing() {
    let (take, _, copies) = oracle_motions();
    let db = db_with(&[&take, &copies[0].0]);
    let mut s = Session::new();
    matches(&db, &mut s, "MATCH query[30:90] STRETCH 25% LIMIT 1");
    for (text, want) in [
        (
            "EDIT query[30:90] SET smooth(arms, sigma = 0)",
            "sigma must be",
        ),
        ("EDIT query[30:90] SET filter(lowpass = 20)", "Nyquist"),
        (
            "EDIT query[30:90] SET displace(arms, keys = (30: 5))",
            "strictly inside",
        ),
        (
            "EDIT query[30:90] SET smooth(armz, sigma = 2)",
            "did you mean 'arms'",
        ),
        (
            "EDIT query[30:90] SET timewarp(keys = (60: 50, 70: 45))",
            "run forward",
        ),
        (
            "EDIT query[30:90] SET effort(arms, bands = (1, 1, 1, 1, 1, 1, 1))",
            "band gains",
        ),
        (
            "EDIT query[30:90] SET smooth(sigma = 2) REPLICATE TO $last[2]",
            "not 2",
        ),
        (
            "EDIT query[30:90] SET smooth(sigma = 2) STRENGTH BY SIMILARITY",
            "needs REPLICATE",
        ),
        (
            "EDIT query[30:90] SET smooth(sigma = 2) REPLICATE TO $4",
            "no result set $4",
        ),
        ("EDIT query[30:900] SET smooth(sigma = 2)", "does not fit"),
        (
            "EDIT query[30:90] SET blend(head, clip = slow[0:20], weight = 2)",
            "[0, 1]",
        ),
    ] {
        let err = db
            .execute_each_in(&mut s, text, |_| {})
            .unwrap_err()
            .to_string();
        assert!(err.contains(want), "{text}: {err}");
    }
    assert!(db.history().unwrap().is_empty());
    assert_eq!(db.load("query").unwrap().unwrap(), take);
}

/// A crash at every I/O of an edit's commit leaves either every target changed or none.
#[test]
fn an_edit_is_atomic_under_crashes() {
    let (take, _, copies) = oracle_motions();
    let base = CrashBackend::new();
    {
        let db = MotionDb::from_storage(Database::create_with(Box::new(base.clone())).unwrap());
        for m in [&take, &copies[0].0, &copies[1].0] {
            db.insert(m).unwrap();
        }
    }
    let image = base.current();
    let text = "MATCH query[30:90] STRETCH 25% LIMIT 2; \
                EDIT query[30:90] SET smooth(arms, sigma = 2) REPLICATE TO $last";
    let names = ["query", "slow", "fast"];
    let state = |db: &MotionDb| -> Vec<Motion> {
        names.iter().map(|n| db.load(n).unwrap().unwrap()).collect()
    };
    let probe = CrashBackend::from_bytes(&image);
    let pdb = MotionDb::from_storage(Database::open_with(Box::new(probe.clone()), false).unwrap());
    let before = state(&pdb);
    let start = probe.ops();
    pdb.execute_text(text).unwrap();
    let ops = probe.ops() - start;
    let after = state(&pdb);
    drop(pdb);
    let seeds = knob("MOCAPDB_CRASH_SEEDS", 2);
    let (mut points, mut images) = (0, 0);
    for k in 0..ops {
        let sim = CrashBackend::from_bytes(&image);
        let db = MotionDb::from_storage(Database::open_with(Box::new(sim.clone()), false).unwrap());
        sim.fail_after(k);
        assert!(db.execute_text(text).is_err(), "crash at I/O {k} of {ops}");
        points += 1;
        for seed in 0..seeds {
            let img = sim.crash_image(&mut SimRng::new(k * 31 + seed));
            let back = MotionDb::from_storage(
                Database::open_with(
                    Box::new(mocapdb_storage::MemBackend::from_bytes(&img)),
                    false,
                )
                .unwrap(),
            );
            let now = state(&back);
            let history = back.history().unwrap().len();
            assert!(
                (now == before && history == 0) || (now == after && history == 1),
                "crash at I/O {k} seed {seed}: a partial edit is visible"
            );
            assert!(back.storage().check().is_clean());
            images += 1;
        }
    }
    assert!(points >= 4, "only {points} crash points");
    eprintln!("edit atomicity: {points} crash points, {images} images");
}

#[test]
fn the_checker_verifies_the_saved_records_of_the_history() {
    let dir = std::env::temp_dir().join(format!("mocapdb-editcheck-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("c.mocapdb");
    let _ = std::fs::remove_file(&path);
    let (take, _, _) = oracle_motions();
    {
        let db = MotionDb::create(&path).unwrap();
        db.insert(&take).unwrap();
        db.execute_text("EDIT query[10:50] SET smooth(sigma = 2)")
            .unwrap();
    }
    assert!(mocapdb::maintenance::integrity::check_file(&path, false).is_clean());
    {
        let db = Database::open(&path).unwrap();
        let mut w = db.begin_write().unwrap();
        w.rename_record("\0undo/0000000001/query", "\0undo/0000000009/query")
            .unwrap();
        w.commit().unwrap();
    }
    let report = mocapdb::maintenance::integrity::check_file(&path, false);
    let text: Vec<String> = report
        .storage
        .problems
        .iter()
        .map(|p| p.to_string())
        .collect();
    assert!(
        text.iter()
            .any(|p| p.contains("missing: UNDO of this edit cannot restore it")),
        "{text:?}"
    );
    assert!(
        text.iter()
            .any(|p| p.contains("no edit in the history refers to")),
        "{text:?}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The index is updated in the edit's transaction: a MATCH right after, on the index plan,
/// answers exactly what a fresh database of the edited motions answers on the scan plan.
#[test]
fn a_match_right_after_an_edit_sees_the_new_curves() {
    let (take, _, copies) = oracle_motions();
    let db = db_with(&[&take, &copies[0].0, &copies[1].0, &copies[2].0]);
    let mut s = Session::new();
    matches(&db, &mut s, "MATCH query[30:90] STRETCH 25% LIMIT 3");
    run(
        &db,
        &mut s,
        "EDIT query[30:90] SET displace(legs, keys = (60: 20)), timewarp(scale = 1.1) REPLICATE TO $last",
    );
    let got = matches(
        &db,
        &mut s,
        "MATCH query[20:80] STRETCH 25% LIMIT 4 USING INDEX",
    );
    let fresh = MotionDb::in_memory().unwrap();
    for n in db.names().unwrap() {
        fresh.insert(&db.load(&n).unwrap().unwrap()).unwrap();
    }
    let want = matches(
        &fresh,
        &mut Session::new(),
        "MATCH query[20:80] STRETCH 25% LIMIT 4 USING SCAN",
    );
    assert_eq!(got, want);
    assert!(mocapdb::maintenance::integrity::check_db(&db).is_clean());
}

/// A tree built by hand may pick match 0, which the parser never produces: an error, not an
/// underflow.
#[test]
fn a_hand_built_pick_of_match_zero_is_an_error() {
    use mocapdb_query as q;
    let (take, _, copies) = oracle_motions();
    let db = db_with(&[&take, &copies[0].0]);
    let mut s = Session::new();
    matches(&db, &mut s, "MATCH query[30:90] STRETCH 25% LIMIT 1");
    let q::Statement::Edit(mut e) =
        q::parse_statement("EDIT query[30:90] SET smooth(sigma = 2) REPLICATE TO $last[1]")
            .unwrap()
    else {
        panic!()
    };
    if let Some(r) = e.replicate.as_mut() {
        r.picks = Some(vec![0]);
    }
    let err = db
        .execute_in(&mut s, &q::Statement::Edit(e))
        .unwrap_err()
        .to_string();
    assert!(err.contains("not 0"), "{err}");
    assert!(db.history().unwrap().is_empty());
}

/// An alignment that would need an enormous DTW matrix is refused before it is allocated.
#[test]
fn a_blend_too_long_to_align_is_refused() {
    let long = synthetic::generate(&synthetic::Config {
        seconds: 300.0,
        fps: 30.0,
        seed: 4,
        name: "long".into(),
        ..Default::default()
    })
    .motion;
    let db = db_with(&[&long]);
    let err = db
        .execute_text("EDIT long[0:8000] SET blend(head, clip = long[0:8000])")
        .unwrap_err()
        .to_string();
    assert!(err.contains("DTW cells"), "{err}");
    assert!(db.history().unwrap().is_empty());
}
