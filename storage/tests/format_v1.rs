//! Files of the first format (`tests/fixtures/format-v1.db`, written by the build before
//! format version 2: 300 entries in a 2-D R-tree, 12 records with curves, one deleted and
//! one renamed) read unchanged, take writes, and are raised to version 2 by the first one.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb_storage::{Database, FileBackend, Query, Record, Rect};
use std::path::PathBuf;

fn fixture_copy(name: &str) -> (tempdir::Dir, PathBuf) {
    let dir = tempdir::Dir::new(name);
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/format-v1.db");
    let path = dir.path().join("v1.db");
    std::fs::copy(&src, &path).unwrap();
    (dir, path)
}

mod tempdir {
    /// A folder under the system temporary directory, removed on drop.
    pub struct Dir(std::path::PathBuf);
    impl Dir {
        pub fn new(name: &str) -> Dir {
            let p = std::env::temp_dir().join(format!("mocapdb-v1-{name}-{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&p);
            std::fs::create_dir_all(&p).unwrap();
            Dir(p)
        }
        pub fn path(&self) -> &std::path::Path {
            &self.0
        }
    }
    impl Drop for Dir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

fn everything() -> Rect {
    Rect::new(-1e9, 1e9, -1e9, 1e9).unwrap()
}

#[test]
fn a_version_1_file_reads_unchanged() {
    let (_dir, path) = fixture_copy("read");
    let before = std::fs::read(&path).unwrap();
    let db = Database::open_read_only(&path).unwrap();
    assert_eq!(db.format_version(), 1);
    assert!(db.check().is_clean(), "{:#?}", db.check().problems);
    let r = db.begin_read();
    assert_eq!(r.rtree_dims(), 2);
    assert_eq!(
        r.rtree_search(&everything(), Query::Overlaps)
            .unwrap()
            .len(),
        300
    );
    let entries = r.entries().unwrap();
    assert_eq!(entries.len(), 11);
    assert!(entries.iter().any(|e| e.name == "renamed"));
    assert!(entries.iter().all(|e| e.summary.is_empty()));
    for e in &entries {
        // The writer comes from the record's header page in a leaf of the first format.
        let rec = r.record_at(e.record).unwrap();
        assert!(String::from_utf8(rec.data).unwrap().starts_with("meta "));
        assert!(!r.blob_f32(rec.blobs[0]).unwrap().is_empty());
    }
    drop(r);
    drop(db);
    assert_eq!(
        std::fs::read(&path).unwrap(),
        before,
        "reading wrote nothing"
    );
}

#[test]
fn the_first_write_raises_the_version_and_old_leaves_mix_with_new_ones() {
    let (_dir, path) = fixture_copy("write");
    let db = Database::open(&path).unwrap();
    let mut w = db.begin_write().unwrap();
    assert_eq!(db.format_version(), 2, "raised before anything is written");
    let b = w.write_f32_blob(&[1.0, 2.0]).unwrap();
    let rec = Record {
        data: b"new".to_vec(),
        blobs: vec![b],
    };
    w.put_record_with("zz_new", &rec, b"summary").unwrap();
    w.rtree_insert(Rect::new(0.0, 1.0, 0.0, 1.0).unwrap(), [9; 16])
        .unwrap();
    w.commit().unwrap();
    drop(db);
    let db =
        Database::open_with(Box::new(FileBackend::open(&path, false).unwrap()), false).unwrap();
    assert_eq!(db.format_version(), 2);
    assert!(db.check().is_clean(), "{:#?}", db.check().problems);
    let r = db.begin_read();
    let entries = r.entries().unwrap();
    assert_eq!(entries.len(), 12);
    let new = entries.iter().find(|e| e.name == "zz_new").unwrap();
    assert_eq!(new.summary, b"summary");
    assert_eq!(r.record_at(new.record).unwrap().data, b"new");
    assert_eq!(
        r.rtree_search(&everything(), Query::Overlaps)
            .unwrap()
            .len(),
        301
    );
}
