//! `SHOW MOTIONS` lists each motion's source file from one internal record, which every
//! transaction that changes the visible motions keeps in step with the records, `check`
//! verifies, and a database written before it falls back from and rebuilds.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb::database::{ImportOptions, MotionDb};
use mocapdb::execute::{ListedMotion, Output};
use mocapdb::maintenance::compact::{CompactOptions, compact_file};
use mocapdb::maintenance::integrity::check_db;
use mocapdb::model::motion::Source;
use mocapdb::synthetic::{self, Config};
use mocapdb_storage::Record;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn listing(db: &MotionDb) -> BTreeMap<String, Option<Source>> {
    let Some(Output::Motions(list)) = db.execute_text("SHOW MOTIONS").unwrap().pop() else {
        panic!("SHOW MOTIONS lists motions")
    };
    list.into_iter()
        .map(|ListedMotion { name, source, .. }| (name, source))
        .collect()
}

fn assert_clean(db: &MotionDb, when: &str) {
    let report = check_db(db);
    assert!(report.is_clean(), "{when}: {:?}", report.storage.problems);
}

fn take(seed: u64) -> mocapdb::model::motion::Motion {
    synthetic::generate(&Config {
        seconds: 3.0,
        fps: 30.0,
        seed,
        ..Default::default()
    })
    .motion
}

fn named(mut m: mocapdb::model::motion::Motion, name: &str) -> mocapdb::model::motion::Motion {
    m.set_name(name);
    m
}

fn files(dir: &Path) -> (PathBuf, PathBuf) {
    let (a, b) = (dir.join("a.bvh"), dir.join("b.bvh"));
    mocapdb::formats::write_bvh(&take(1), &a).unwrap();
    mocapdb::formats::write_bvh(&take(2), &b).unwrap();
    (
        std::fs::canonicalize(a).unwrap(),
        std::fs::canonicalize(b).unwrap(),
    )
}

/// The source `DESCRIBE` prints for `name`.
fn described(db: &MotionDb, name: &str) -> String {
    let Some(Output::Text(lines)) = db
        .execute_text(&format!("DESCRIBE \"{name}\""))
        .unwrap()
        .pop()
    else {
        panic!()
    };
    lines
        .into_iter()
        .find(|l| l.starts_with("source: "))
        .expect("DESCRIBE has a source line")
}

#[test]
fn show_motions_lists_sources_kept_in_step_by_every_write() {
    let dir = tempdir("step");
    let (a, b) = files(&dir);
    let db = MotionDb::create(&dir.join("db.mocapdb")).unwrap();
    db.execute_text(&format!("IMPORT '{}/*.bvh'", dir.display()))
        .unwrap();
    db.insert(&named(take(3), "gen")).unwrap();
    let l = listing(&db);
    let sa = l["a"].clone().expect("an imported motion has a source");
    assert_eq!(Path::new(&sa.path), a);
    assert_eq!(sa.bytes, std::fs::metadata(&a).unwrap().len());
    assert_eq!(
        described(&db, "a"),
        format!(
            "source: {} ({} bytes, sha256 {})",
            sa.path, sa.bytes, sa.sha256
        ),
        "SHOW MOTIONS and DESCRIBE agree"
    );
    assert_eq!(Path::new(&l["b"].as_ref().unwrap().path), b);
    assert_eq!(l["gen"], None, "a generated motion came from no file");
    assert_clean(&db, "after the import");

    // An edit keeps the source, and so do its undo and a re-derivation of the skeleton's
    // motions under a corrected mapping.
    for statement in [
        "EDIT a[0:30] SET smooth(sigma = 2)",
        "UNDO",
        "MAP JOINT \"LeftArm\" TO left_shoulder FOR SKELETON OF \"a\"",
    ] {
        db.execute_text(statement).unwrap();
        assert_eq!(listing(&db)["a"].as_ref(), Some(&sa), "after {statement}");
        assert_clean(&db, statement);
    }

    // A rename carries it; a replacing import changes it; a delete forgets it.
    db.execute_text("RENAME MOTION a TO z").unwrap();
    let l = listing(&db);
    assert!(!l.contains_key("a"));
    assert_eq!(l["z"].as_ref(), Some(&sa));
    let mut from_a = mocapdb::formats::read_bvh(&a, Default::default())
        .unwrap()
        .motion;
    from_a.set_name("b");
    from_a.set_source(Some(sa.clone()));
    db.import_batches_with([Ok(vec![from_a])], ImportOptions { replace: true }, |_| {})
        .unwrap();
    assert_eq!(listing(&db)["b"].as_ref(), Some(&sa));
    db.execute_text("DELETE MOTION z").unwrap();
    assert!(!db.sources().unwrap().contains_key("z"));
    assert_eq!(db.sources().unwrap().len(), 1, "only b is sourced now");
    assert_clean(&db, "after rename, replace and delete");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_database_without_the_record_lists_from_the_records_and_builds_it() {
    let dir = tempdir("old");
    let (a, _) = files(&dir);
    let path = dir.join("db.mocapdb");
    let db = MotionDb::create(&path).unwrap();
    db.execute_text(&format!("IMPORT '{}/*.bvh'", dir.display()))
        .unwrap();
    // As a database written before the record was kept.
    let mut w = db.storage().begin_write().unwrap();
    w.delete_record("\0sources").unwrap();
    w.commit().unwrap();
    assert_eq!(Path::new(&listing(&db)["a"].as_ref().unwrap().path), a);
    assert_clean(&db, "without the record");
    // The next write builds it whole, not just with the motion it wrote.
    db.insert(&named(take(3), "gen")).unwrap();
    let r = db.storage().begin_read();
    assert!(r.get_record("\0sources").unwrap().is_some());
    assert_eq!(db.sources().unwrap().len(), 2);
    // So does a compaction.
    drop(r);
    let mut w = db.storage().begin_write().unwrap();
    w.delete_record("\0sources").unwrap();
    w.commit().unwrap();
    drop(db);
    compact_file(&path, None, CompactOptions::default(), |_, _| {}).unwrap();
    let db = MotionDb::open(&path).unwrap();
    let r = db.storage().begin_read();
    assert!(r.get_record("\0sources").unwrap().is_some());
    assert_eq!(db.sources().unwrap().len(), 2);
    assert_clean(&db, "after compaction");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn check_finds_a_sources_record_that_disagrees_with_the_records() {
    let dir = tempdir("damage");
    files(&dir);
    let db = MotionDb::create(&dir.join("db.mocapdb")).unwrap();
    db.execute_text(&format!("IMPORT '{}/*.bvh'", dir.display()))
        .unwrap();
    let mut w = db.storage().begin_write().unwrap();
    let data = br#"{"a":{"path":"/elsewhere.bvh","sha256":"00","bytes":1},
                   "ghost":{"path":"/g.bvh","sha256":"00","bytes":1}}"#;
    w.put_record(
        "\0sources",
        &Record {
            data: data.to_vec(),
            blobs: Vec::new(),
        },
    )
    .unwrap();
    w.commit().unwrap();
    let problems: Vec<String> = check_db(&db)
        .storage
        .problems
        .iter()
        .map(|p| format!("{}: {}", p.object, p.message))
        .collect();
    let said = |s: &str| problems.iter().any(|p| p.contains(s));
    assert!(
        said("the sources record says it came from '/elsewhere.bvh'"),
        "{problems:?}"
    );
    assert!(said("motion 'b': its source is missing"), "{problems:?}");
    assert!(
        said("motion 'ghost': the sources record names it"),
        "{problems:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

fn tempdir(what: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mocapdb-sources-{what}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}
