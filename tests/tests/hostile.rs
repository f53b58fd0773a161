//! Issue 19's list of ways to crash, exhaust or mislead the engine, one regression test each
//! (the item number is in the test's name): each statement must fail with a clear error,
//! quickly and in bounded memory, or give the right answer, and leave the database as it was.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb::database::MotionDb;
use mocapdb::execute::Output;

use std::time::{Duration, Instant};

use mocapdb_tests::synthetic_take as take;

fn db() -> MotionDb {
    let db = MotionDb::in_memory().unwrap();
    db.insert(&take(8.0, 1, "walk")).unwrap();
    db.insert(&take(8.0, 2, "other")).unwrap();
    db
}

/// `stmt` fails within a few seconds with a message containing `want`.
fn refused(db: &MotionDb, stmt: &str, want: &str) -> String {
    let t = Instant::now();
    let e = db.execute_text(stmt).expect_err(stmt).to_string();
    assert!(e.contains(want), "{stmt}: {e}");
    assert!(
        t.elapsed() < Duration::from_secs(10),
        "{stmt} took {:?}",
        t.elapsed()
    );
    assert!(e.len() < 2000, "a short message: {} bytes", e.len());
    e
}

fn matches(db: &MotionDb, stmt: &str) -> Vec<(String, usize, usize, String)> {
    let out = db.execute_text(stmt).unwrap();
    let Some(Output::Matches { result, .. }) = out.into_iter().next() else {
        panic!("{stmt}: no matches output");
    };
    result
        .matches
        .iter()
        .map(|m| {
            (
                m.motion.clone(),
                m.range.start,
                m.range.end,
                format!("{:.9}", m.distance),
            )
        })
        .collect()
}

#[test]
fn item01_clip_and_import_files_must_be_regular_and_bounded() {
    let db = db();
    refused(&db, "MATCH '/dev/zero'[0:10]", "not a regular file");
    refused(&db, "IMPORT '/dev/zero'", "not a regular file");
    refused(&db, "MATCH '/'[0:10]", "not a regular file");
    assert_eq!(db.names().unwrap().len(), 2);
}

#[test]
fn item02_huge_limits_are_refused_not_allocated() {
    let db = db();
    refused(
        &db,
        "MATCH walk[0:60] LIMIT 18446744073709551615",
        "from 1 to 100000",
    );
    refused(&db, "MATCH walk[0:60] LIMIT 1000000000", "from 1 to 100000");
    refused(&db, "MATCH walk[0:60] LIMIT 0", "from 1 to 100000");
    // The largest LIMIT runs, and returns what there is.
    let all = matches(&db, "MATCH walk[0:60] LIMIT 100000");
    assert!(!all.is_empty() && all.len() < 1000, "{}", all.len());
    // The library refuses it too.
    let mut req = mocapdb::search::Request::new(
        "walk",
        mocapdb::model::motion::FrameRange { start: 0, end: 60 },
    );
    req.spec.k = usize::MAX;
    assert!(db.run(&req).unwrap_err().to_string().contains("LIMIT"));
}

#[test]
fn item05_clause_counts_and_stretch_are_bounded() {
    let db = db();
    let many = format!(
        "MATCH walk[0:60]{}",
        " EXCLUDE arms WITHIN 0.1".repeat(2000)
    );
    refused(&db, &many, "more than 16 EXCLUDE clauses");
    refused(&db, "MATCH walk[0:60] STRETCH 1e308%", "from 0 to 100");
    refused(&db, "MATCH walk[0:60] STRETCH 101%", "from 0 to 100");
    assert!(!matches(&db, "MATCH walk[0:60] STRETCH 100% LIMIT 2").is_empty());
}

#[test]
fn item06_a_huge_band_is_the_full_band_on_both_plans() {
    let db = db();
    for plan in ["INDEX", "SCAN"] {
        let full = matches(
            &db,
            &format!("MATCH walk[100:160] WITH dtw(window = 100%) LIMIT 3 USING {plan}"),
        );
        assert_eq!(full.len(), 3);
        for window in ["100000000000000000", "1e20%", "18446744073709551615"] {
            let got = matches(
                &db,
                &format!("MATCH walk[100:160] WITH dtw(window = {window}) LIMIT 3 USING {plan}"),
            );
            assert_eq!(got, full, "window = {window}, {plan}");
        }
    }
}

#[test]
fn item10_messages_cut_long_tokens() {
    let db = db();
    let nul = "\0".repeat(1 << 20);
    refused(&db, &nul, "unexpected character");
    let word = "x".repeat(1 << 20);
    refused(
        &db,
        &format!("MATCH walk[0:10] {word}"),
        "limited to 4096 bytes",
    );
    let word = "x".repeat(3000);
    let e = refused(
        &db,
        &format!("MATCH walk[0:10] {word}"),
        "(3000 characters)",
    );
    assert!(e.len() < 600, "{e}");
}

/// A copy of `fixtures/zero-frames.mocapdb`: `walk` (134 frames) and `empty` (0 frames,
/// imported by a version that accepted it).
fn zero_frames_db(name: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let d = std::env::temp_dir().join(format!("mocapdb-hostile-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/zero-frames.mocapdb");
    let path = d.join("db.mocapdb");
    std::fs::copy(src, &path).unwrap();
    (d, path)
}

#[test]
fn item03_empty_motions_are_refused_and_stored_ones_are_handled() {
    let db = db();
    let t = take(1.0, 3, "x");
    let m =
        mocapdb::Motion::new("empty", t.skeleton().clone(), t.frame_time(), 0, Vec::new()).unwrap();
    let e = db.insert(&m).unwrap_err().to_string();
    assert!(e.contains("has no frames"), "{e}");
    let d = std::env::temp_dir().join(format!("mocapdb-hostile-{}-bvh0", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let bvh = d.join("empty.bvh");
    mocapdb::formats::write_bvh(&take(1.0, 3, "x"), &bvh).unwrap();
    let text = std::fs::read_to_string(&bvh).unwrap();
    let head = &text[..text.find("MOTION").unwrap()];
    std::fs::write(
        &bvh,
        format!("{head}MOTION\nFrames: 0\nFrame Time: 0.0333333\n"),
    )
    .unwrap();
    refused(&db, &format!("IMPORT '{}'", bvh.display()), "has no frames");
    assert_eq!(db.names().unwrap().len(), 2);
    std::fs::remove_dir_all(&d).unwrap();

    // A file written before: searches (both plans), replicated edits, check and compaction
    // work, and check says what is odd.
    let (d, path) = zero_frames_db("stored");
    {
        let db = MotionDb::open(&path).unwrap();
        for plan in ["INDEX", "SCAN"] {
            let got = matches(&db, &format!("MATCH walk[10:40] LIMIT 2 USING {plan}"));
            assert_eq!(got.len(), 2, "{plan}");
        }
        db.execute_text(
            "MATCH walk[10:40] LIMIT 2; EDIT walk[10:40] SET smooth(sigma = 2) REPLICATE TO $1",
        )
        .unwrap();
        db.execute_text("UNDO").unwrap();
    }
    let r = mocapdb::maintenance::integrity::check_file(&path, false);
    assert!(r.is_clean(), "{:?}", r.storage.problems);
    assert!(
        r.storage
            .warnings
            .iter()
            .any(|w| w.contains("motion 'empty' has no frames")),
        "{:?}",
        r.storage.warnings
    );
    mocapdb::maintenance::compact::compact_file(&path, None, Default::default(), |_, _| {})
        .unwrap();
    let db = MotionDb::open(&path).unwrap();
    assert_eq!(matches(&db, "MATCH walk[10:40] LIMIT 2").len(), 2);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn item09_edits_that_leave_wild_values_are_refused() {
    let db = db();
    let joint = db
        .load("walk")
        .unwrap()
        .unwrap()
        .skeleton()
        .joint(1)
        .name
        .clone();
    for op in [
        format!("displace(\"{joint}.*\", keys = (20: 1e20))"),
        "exaggerate(amount = -1e30)".to_string(),
    ] {
        let before = db.load("walk").unwrap();
        let e = db
            .execute_text(&format!("EDIT walk[10:60] SET {op}"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("nothing was changed"), "{op}: {e}");
        assert_eq!(db.load("walk").unwrap(), before, "{op}");
        assert!(db.history().unwrap().is_empty());
    }
    // A large but sane edit still goes in and undoes.
    db.execute_text("EDIT walk[10:60] SET exaggerate(amount = 3)")
        .unwrap();
    db.execute_text("UNDO").unwrap();
}

#[test]
fn item12_the_history_is_not_addressable_as_motions() {
    let db = db();
    db.execute_text("EDIT walk[10:60] SET smooth(sigma = 2)")
        .unwrap();
    for stmt in [
        "DESCRIBE \"\0undo/0000000001/walk\"",
        "MATCH \"\0undo/0000000001/walk\"[0:30]",
        "DELETE MOTION \"\0log/0000000001\"",
    ] {
        refused(&db, stmt, "control character");
    }
    assert_eq!(db.load("\0undo/0000000001/walk").unwrap(), None);
    let mut req = mocapdb::search::Request::new(
        "\0undo/0000000001/walk",
        mocapdb::model::motion::FrameRange { start: 0, end: 30 },
    );
    req.spec.k = 3;
    let e = db.run(&req).unwrap_err().to_string();
    assert!(e.contains("no motion") || e.contains("unknown"), "{e}");
    assert!(db.execute_text("UNDO").is_ok());
}

#[test]
fn item14_frame_times_must_be_plausible() {
    let t = take(1.0, 3, "x");
    for ft in [1e-45, 1e300, 0.0, -1.0, f64::NAN, 11.0, 5e-5] {
        let m = mocapdb::Motion::new(
            "m",
            t.skeleton().clone(),
            ft,
            t.frame_count(),
            t.curves().to_vec(),
        );
        let e = m.unwrap_err().to_string();
        assert!(e.contains("frame time"), "{ft}: {e}");
    }
    for ft in [1e-4, 1.0 / 120.0, 10.0] {
        assert!(
            mocapdb::Motion::new(
                "m",
                t.skeleton().clone(),
                ft,
                t.frame_count(),
                t.curves().to_vec()
            )
            .is_ok()
        );
    }
    let d = std::env::temp_dir().join(format!("mocapdb-hostile-{}-ft", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let bvh = d.join("t.bvh");
    mocapdb::formats::write_bvh(&t, &bvh).unwrap();
    let text = std::fs::read_to_string(&bvh).unwrap();
    let line = text
        .lines()
        .find(|l| l.starts_with("Frame Time:"))
        .unwrap()
        .to_string();
    for bad in ["1e-45", "1e300"] {
        std::fs::write(&bvh, text.replace(&line, &format!("Frame Time: {bad}"))).unwrap();
        let db = db();
        refused(
            &db,
            &format!("IMPORT '{}'", bvh.display()),
            "expected a frame time from 0.0001 to 10 seconds",
        );
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn item04_chained_timewarps_share_one_budget() {
    let db = db();
    refused(
        &db,
        "EDIT walk[10:60] SET timewarp(scale = 99), timewarp(scale = 99), timewarp(scale = 99)",
        "beyond the limits",
    );
    refused(
        &db,
        "EDIT walk[10:60] SET timewarp(scale = 100), timewarp(scale = 100)",
        "beyond the limits",
    );
    assert!(db.history().unwrap().is_empty());
    // Within the budget a chain runs: 10 x 5 = 50 times the clip.
    db.execute_text("EDIT walk[10:60] SET timewarp(scale = 10), timewarp(scale = 5)")
        .unwrap();
    db.execute_text("UNDO").unwrap();
}

#[test]
fn item15_the_interrupt_flag_cancels_searches_and_imports_with_nothing_written() {
    let db = db();
    let flag = db.interrupt_flag();
    flag.store(true, std::sync::atomic::Ordering::SeqCst);
    let e = db.execute_text("MATCH walk[0:60] LIMIT 3").unwrap_err();
    assert!(matches!(e, mocapdb::Error::Cancelled), "{e}");
    let batches = vec![
        Ok(vec![take(2.0, 7, "new1")]),
        Ok(vec![take(2.0, 8, "new2")]),
    ];
    let e = db.import_batches(batches, |_| {}).unwrap_err();
    assert!(matches!(e, mocapdb::Error::Cancelled), "{e}");
    assert_eq!(db.names().unwrap(), ["other", "walk"]);
    // Cancelled part-way: the first batch was staged, then the flag went up.
    flag.store(false, std::sync::atomic::Ordering::SeqCst);
    let f = flag.clone();
    let batches = (0..3).map(move |i| {
        if i == 1 {
            f.store(true, std::sync::atomic::Ordering::SeqCst);
        }
        Ok(vec![take(2.0, 9 + i, &format!("late{i}"))])
    });
    let e = db.import_batches(batches, |_| {}).unwrap_err();
    assert!(matches!(e, mocapdb::Error::Cancelled), "{e}");
    assert_eq!(db.names().unwrap(), ["other", "walk"]);
    let records = db.storage().begin_read().record_names().unwrap();
    assert!(
        !records.iter().any(|n| n.starts_with("\0import/")),
        "{records:?}"
    );
    // Cleared, everything works again.
    flag.store(false, std::sync::atomic::Ordering::SeqCst);
    assert_eq!(matches(&db, "MATCH walk[0:60] LIMIT 3").len(), 3);
}
