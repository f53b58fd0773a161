//! Offline compaction: every MATCH answer, every motion and the edit history survive it
//! bit for bit; the history can be dropped; a held database is refused; a stale scratch file
//! from a crashed compaction is harmless.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb::database::MotionDb;
use mocapdb::execute::Output;
use mocapdb::maintenance::compact::{CompactOptions, compact_file};
use mocapdb::{Motion, synthetic};
use std::path::{Path, PathBuf};

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mocapdb-compact-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const QUERIES: &str = "MATCH take_0[30:90] LIMIT 5; \
    MATCH take_1[10:70] WITH euclid LIMIT 3 USING SCAN; \
    MATCH take_2[100:160] ON positions STRETCH 10% LIMIT 4; \
    MATCH take_0[200:260] ON angles WEIGHTS ONLY (legs = 1) LIMIT 3";

fn answers(db: &MotionDb) -> Vec<String> {
    db.execute_text(QUERIES)
        .unwrap()
        .into_iter()
        .map(|o| match o {
            Output::Matches { result, .. } => format!("{:?}", result.matches),
            other => panic!("{other:?}"),
        })
        .collect()
}

fn motions(db: &MotionDb) -> Vec<Motion> {
    db.names()
        .unwrap()
        .iter()
        .map(|n| db.load(n).unwrap().unwrap())
        .collect()
}

/// A database with churn: deleted motions (free pages) and two edits (history).
fn churned(path: &Path) {
    let db = MotionDb::create(path).unwrap();
    for i in 0..6 {
        let take = synthetic::generate(&synthetic::Config {
            seconds: 12.0,
            fps: 30.0,
            seed: 40 + i,
            name: format!("take_{i}"),
            ..Default::default()
        });
        db.insert(&take.motion).unwrap();
    }
    db.execute_text(
        "DELETE MOTION take_4; RENAME MOTION take_5 TO take_9; \
         MATCH take_0[30:90] LIMIT 3; \
         EDIT take_0[30:90] SET smooth(arms, sigma = 2) REPLICATE TO $last; \
         EDIT take_1[0:50] SET timewarp(scale = 1.2)",
    )
    .unwrap();
}

#[test]
fn compaction_keeps_every_answer_motion_and_edit() {
    let d = dir("keep");
    let path = d.join("db.mocapdb");
    churned(&path);
    let (before_answers, before_motions, before_history, before_len) = {
        let db = MotionDb::open(&path).unwrap();
        (
            answers(&db),
            motions(&db),
            db.history().unwrap(),
            std::fs::metadata(&path).unwrap().len(),
        )
    };
    let r = compact_file(&path, None, CompactOptions::default(), |_, _| {}).unwrap();
    assert_eq!(r.out, path);
    assert!(
        r.after.bytes < before_len,
        "{} -> {}",
        before_len,
        r.after.bytes
    );
    assert_eq!(r.after.free_pages, 0);
    assert_eq!(r.samples.len(), 3);
    assert!(mocapdb::maintenance::integrity::check_file(&path, false).is_clean());
    let db = MotionDb::open(&path).unwrap();
    assert_eq!(answers(&db), before_answers);
    assert_eq!(motions(&db), before_motions);
    assert_eq!(db.history().unwrap(), before_history);
    // The history still undoes, bit for bit.
    db.execute_text("UNDO; UNDO").unwrap();
    assert!(db.history().unwrap().is_empty());
    drop(db);
    assert!(!d.join("db.mocapdb.compact-tmp").exists());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn drop_history_writes_a_new_file_without_it() {
    let d = dir("drop");
    let path = d.join("db.mocapdb");
    let out = d.join("small.mocapdb");
    churned(&path);
    let (before, history) = {
        let db = MotionDb::open(&path).unwrap();
        (motions(&db), db.history().unwrap())
    };
    let saved: usize = history.iter().map(|e| e.motions.len()).sum();
    let options = CompactOptions {
        drop_history: true,
        ..CompactOptions::default()
    };
    let r = compact_file(&path, Some(&out), options, |_, _| {}).unwrap();
    assert_eq!(
        r.copied.skipped as usize,
        history.len() + saved,
        "log entries and saved records"
    );
    let db = MotionDb::open(&out).unwrap();
    assert_eq!(motions(&db), before);
    assert!(db.history().unwrap().is_empty());
    assert!(
        !MotionDb::open(&path).unwrap().history().unwrap().is_empty(),
        "source kept"
    );
    // OUT must not exist already.
    let err = compact_file(&path, Some(&out), options, |_, _| {}).unwrap_err();
    assert!(err.to_string().contains("exists"), "{err}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_held_database_is_refused_and_a_stale_scratch_file_is_harmless() {
    let d = dir("held");
    let path = d.join("db.mocapdb");
    churned(&path);
    let holder = MotionDb::open(&path).unwrap();
    let err = compact_file(&path, None, CompactOptions::default(), |_, _| {}).unwrap_err();
    assert!(
        matches!(
            err,
            mocapdb::Error::Storage(mocapdb::storage::Error::Busy(_))
        ),
        "{err}"
    );
    drop(holder);
    // A read-only handle keeps it out too: it would go on reading the replaced file.
    let reader = MotionDb::open_read_only(&path).unwrap();
    assert!(compact_file(&path, None, CompactOptions::default(), |_, _| {}).is_err());
    drop(reader);
    // What a compaction killed before its rename leaves: a partial scratch file.
    std::fs::write(d.join("db.mocapdb.compact-tmp"), b"half a database").unwrap();
    let before = answers(&MotionDb::open_read_only(&path).unwrap());
    compact_file(&path, None, CompactOptions::default(), |_, _| {}).unwrap();
    assert!(!d.join("db.mocapdb.compact-tmp").exists());
    assert!(!d.join("db.mocapdb.compact-tmp.readers").exists());
    // The next handle that opens for writing removes what a killed compaction left.
    std::fs::write(d.join("db.mocapdb.compact-tmp"), b"half a database").unwrap();
    drop(MotionDb::open(&path).unwrap());
    assert!(
        !d.join("db.mocapdb.compact-tmp").exists(),
        "removed on open"
    );
    assert_eq!(answers(&MotionDb::open(&path).unwrap()), before);
    std::fs::remove_dir_all(&d).unwrap();
}
