//! Behaviour of the storage engine on small workloads.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb_storage::{Backend, Database, Error, MemBackend, Query, Record, Rect};

fn rect(x: f32, y: f32, w: f32, h: f32) -> Rect {
    Rect::new(x, x + w, y, y + h).unwrap()
}

fn payload(i: u64) -> [u8; 16] {
    let mut p = [0u8; 16];
    p[..8].copy_from_slice(&i.to_le_bytes());
    p
}

fn assert_clean(db: &Database) {
    let r = db.check();
    assert!(r.is_clean(), "{:#?}", r.problems);
}

#[test]
fn records_blobs_and_rtree_survive_reopen() {
    let mem = MemBackend::new();
    let db = Database::create_with(Box::new(mem.reopen())).unwrap();
    let mut w = db.begin_write().unwrap();
    let curve: Vec<f32> = (0..5000).map(|i| i as f32 * 0.5).collect();
    let b = w.write_f32_blob(&curve).unwrap();
    w.put_record(
        "walk_01",
        &Record {
            data: b"skeleton".to_vec(),
            blobs: vec![b],
        },
    )
    .unwrap();
    for i in 0..1000u64 {
        w.rtree_insert(rect(i as f32, (i % 7) as f32, 1.0, 1.0), payload(i))
            .unwrap();
    }
    w.commit().unwrap();
    assert_clean(&db);
    drop(db);
    let db = Database::open_with(Box::new(mem.reopen()), false).unwrap();
    let r = db.begin_read();
    let rec = r.get_record("walk_01").unwrap().unwrap();
    assert_eq!(rec.data, b"skeleton");
    assert_eq!(r.blob_f32(rec.blobs[0]).unwrap(), &curve[..]);
    assert_eq!(r.rtree_len(), 1000);
    let hits = r
        .rtree_search(&rect(10.0, 0.0, 5.0, 10.0), Query::Overlaps)
        .unwrap();
    let mut ids: Vec<u64> = hits
        .iter()
        .map(|(_, p)| u64::from_le_bytes(p[..8].try_into().unwrap()))
        .collect();
    ids.sort();
    assert_eq!(ids, (9..=15).collect::<Vec<_>>());
    assert_clean(&db);
}

#[test]
fn rewrites_do_not_grow_the_file() {
    let mem = MemBackend::new();
    let db = Database::create_with(Box::new(mem.reopen())).unwrap();
    let curve: Vec<f32> = (0..20_000).map(|i| i as f32).collect();
    let mut sizes = Vec::new();
    for round in 0..1000u64 {
        let mut w = db.begin_write().unwrap();
        let b = w.write_f32_blob(&curve).unwrap();
        w.put_record(
            "take",
            &Record {
                data: round.to_le_bytes().to_vec(),
                blobs: vec![b],
            },
        )
        .unwrap();
        if round % 10 == 0 {
            w.rtree_insert(rect(round as f32, 0.0, 1.0, 1.0), payload(round))
                .unwrap();
        }
        w.commit().unwrap();
        sizes.push(mem.len().unwrap());
    }
    let live = 20_000 * 4 + 100 * 32;
    eprintln!(
        "sizes: first {} at 10 {} at 500 {} last {}",
        sizes[0], sizes[10], sizes[500], sizes[999]
    );
    let last = *sizes.last().unwrap();
    assert!(
        last < 4 * live as u64 + 64 * 4096,
        "file {last} bytes for {live} live bytes"
    );
    assert_eq!(
        sizes[999], sizes[500],
        "the file stops growing once pages are reused"
    );
    assert_clean(&db);
}

#[test]
fn second_writer_is_refused() {
    let mem = MemBackend::new();
    let db = Database::create_with(Box::new(mem.reopen())).unwrap();
    db.set_lock_timeout(std::time::Duration::ZERO);
    let w = db.begin_write().unwrap();
    assert!(matches!(db.begin_write(), Err(Error::Locked)));
    drop(w);
    assert!(db.begin_write().is_ok());
    // A second handle on the same file (another "process") opens and reads; its write
    // transaction waits for the first one's, and fails after the timeout.
    let other = Database::open_with(Box::new(mem.reopen()), false).unwrap();
    other.set_lock_timeout(std::time::Duration::from_millis(30));
    let w = db.begin_write().unwrap();
    let t = std::time::Instant::now();
    assert!(matches!(other.begin_write(), Err(Error::Locked)));
    assert!(
        t.elapsed() >= std::time::Duration::from_millis(30),
        "it waited"
    );
    drop(w);
    assert!(other.begin_write().is_ok());
    let msg = Error::Locked.to_string();
    assert!(msg.contains("database is locked"), "{msg}");
}

#[test]
fn handles_in_two_processes_read_beside_one_writer() {
    let dir = std::env::temp_dir().join(format!("mocapdb-lock-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("a.mocapdb");
    let _ = std::fs::remove_file(&path);
    let db = Database::create(&path).unwrap();
    put_version(&db, "one");
    // Another handle (as another process would) opens for reading and for writing.
    let ro = Database::open_read_only(&path).unwrap();
    let rw = Database::open(&path).unwrap();
    assert!(ro.begin_write().is_err());
    let old = ro.begin_read();
    // A commit by the second handle is seen by the first and by new snapshots of the
    // reader; the reader's old snapshot keeps reading the old state.
    put_version(&rw, "two");
    assert_eq!(version(&db.begin_read()), "two");
    assert_eq!(version(&ro.begin_read()), "two");
    assert_eq!(version(&old), "one");
    // The writer may not reuse the pages the old snapshot reads, however much it writes.
    for i in 0..50 {
        put_version(&db, &format!("v{i}"));
    }
    assert_eq!(version(&old), "one");
    drop(old);
    // Compaction's exclusive open waits for no one: it is refused while handles are open.
    assert!(matches!(
        Database::open_exclusive(&path),
        Err(Error::Busy(_))
    ));
    drop((db, ro, rw));
    let only = Database::open_exclusive(&path).unwrap();
    assert!(matches!(Database::open(&path), Err(Error::Busy(_))));
    drop(only);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The text of record "m" in snapshot `r`.
fn version(r: &mocapdb_storage::ReadTxn) -> String {
    let rec = r.get_record("m").unwrap().unwrap();
    String::from_utf8(r.blob(rec.blobs[0]).unwrap().to_vec()).unwrap()
}

/// Commits `text` as the only blob of record "m".
fn put_version(db: &Database, text: &str) {
    let mut w = db.begin_write().unwrap();
    let b = w.write_blob(text.as_bytes()).unwrap();
    w.put_record(
        "m",
        &Record {
            data: vec![],
            blobs: vec![b],
        },
    )
    .unwrap();
    w.commit().unwrap();
}

#[test]
fn readers_keep_their_snapshot_while_a_writer_commits() {
    let db = Database::create_with(Box::new(MemBackend::new())).unwrap();
    put_version(&db, "version 1");
    let old = db.begin_read();
    for v in 2..50u32 {
        put_version(&db, &format!("version {v}"));
    }
    let rec = old.get_record("m").unwrap().unwrap();
    assert_eq!(old.blob(rec.blobs[0]).unwrap(), b"version 1");
    let new = db.begin_read();
    let rec = new.get_record("m").unwrap().unwrap();
    assert_eq!(new.blob(rec.blobs[0]).unwrap(), b"version 49");
    drop(old);
    assert_clean(&db);
}

#[test]
fn threads_read_consistent_snapshots() {
    let db = Database::create_with(Box::new(MemBackend::new())).unwrap();
    let writer = {
        let db = db.clone();
        std::thread::spawn(move || {
            for i in 0..200u64 {
                let mut w = db.begin_write().unwrap();
                // Two records that must always agree.
                let a = w.write_blob(&i.to_le_bytes()).unwrap();
                let b = w.write_blob(&i.to_le_bytes()).unwrap();
                w.put_record(
                    "a",
                    &Record {
                        data: vec![],
                        blobs: vec![a],
                    },
                )
                .unwrap();
                w.put_record(
                    "b",
                    &Record {
                        data: vec![],
                        blobs: vec![b],
                    },
                )
                .unwrap();
                w.commit().unwrap();
            }
        })
    };
    let readers: Vec<_> = (0..3)
        .map(|_| {
            let db = db.clone();
            std::thread::spawn(move || {
                for _ in 0..300 {
                    let r = db.begin_read();
                    let get = |n: &str| {
                        r.get_record(n)
                            .unwrap()
                            .map(|rec| r.blob(rec.blobs[0]).unwrap().to_vec())
                    };
                    assert_eq!(get("a"), get("b"), "a snapshot saw half a transaction");
                }
            })
        })
        .collect();
    writer.join().unwrap();
    for r in readers {
        r.join().unwrap();
    }
    assert_clean(&db);
}

#[test]
fn catalog_names_rename_delete() {
    let db = Database::create_with(Box::new(MemBackend::new())).unwrap();
    let mut w = db.begin_write().unwrap();
    for i in 0..600 {
        let b = w.write_blob(&[i as u8; 100]).unwrap();
        w.insert_record(
            &format!("motion_{i:04}_with_a_fairly_long_name"),
            &Record {
                data: vec![1, 2, 3],
                blobs: vec![b],
            },
        )
        .unwrap();
    }
    assert!(matches!(
        w.insert_record("motion_0001_with_a_fairly_long_name", &Record::default()),
        Err(Error::NameExists(_))
    ));
    w.commit().unwrap();
    assert_clean(&db);
    let mut w = db.begin_write().unwrap();
    w.rename_record("motion_0005_with_a_fairly_long_name", "renamed")
        .unwrap();
    assert!(matches!(
        w.rename_record("nope", "x"),
        Err(Error::NotFound(_))
    ));
    assert!(matches!(
        w.rename_record("renamed", "motion_0006_with_a_fairly_long_name"),
        Err(Error::NameExists(_))
    ));
    for i in 100..600 {
        w.delete_record(&format!("motion_{i:04}_with_a_fairly_long_name"))
            .unwrap();
    }
    w.commit().unwrap();
    let r = db.begin_read();
    let names = r.record_names().unwrap();
    assert_eq!(names.len(), 100);
    assert!(names.contains(&"renamed".to_string()));
    assert!(
        r.get_record("motion_0005_with_a_fairly_long_name")
            .unwrap()
            .is_none()
    );
    assert_eq!(r.meta().catalog_count, 100);
    drop(r);
    assert_clean(&db);
}

#[test]
fn aborted_transactions_leave_no_trace() {
    let mem = MemBackend::new();
    let db = Database::create_with(Box::new(mem.reopen())).unwrap();
    let before = mem.to_vec();
    let mut w = db.begin_write().unwrap();
    w.rtree_insert(rect(0.0, 0.0, 1.0, 1.0), payload(1))
        .unwrap();
    w.write_blob(&[1; 9000]).unwrap();
    drop(w);
    assert_eq!(mem.to_vec(), before);
    assert_eq!(db.begin_read().rtree_len(), 0);
    assert_clean(&db);
}

#[test]
fn invalid_arguments_are_errors() {
    let db = Database::create_with(Box::new(MemBackend::new())).unwrap();
    assert!(Rect::new(f32::NAN, 1.0, 0.0, 1.0).is_err());
    assert!(Rect::new(2.0, 1.0, 0.0, 1.0).is_err());
    let mut w = db.begin_write().unwrap();
    assert!(w.put_record("", &Record::default()).is_err());
    assert!(w.put_record(&"x".repeat(300), &Record::default()).is_err());
    assert!(Rect::from_bounds(&[(0.0, f32::INFINITY), (0.0, 1.0)]).is_err());
    assert!(Rect::from_bounds(&[]).is_err(), "no dimension");
    assert!(
        Rect::from_bounds(&vec![(0.0, 1.0); 65]).is_err(),
        "too many dimensions"
    );
    w.rtree_insert(Rect::new(0.0, 1.0, 0.0, 1.0).unwrap(), payload(0))
        .unwrap();
    let three = Rect::from_bounds(&[(0.0, 1.0); 3]).unwrap();
    assert!(
        w.rtree_insert(three, payload(1)).is_err(),
        "a 3-D box in a 2-D tree"
    );
}

#[test]
fn an_open_blob_survives_later_commits_that_free_it() {
    let db = Database::create_with(Box::new(MemBackend::new())).unwrap();
    let curve: Vec<f32> = (0..5000).map(|i| i as f32 * 0.5).collect();
    let mut w = db.begin_write().unwrap();
    let id = w.write_f32_blob(&curve).unwrap();
    let rec = Record {
        data: vec![],
        blobs: vec![id],
    };
    w.put_record("walk", &rec).unwrap();
    w.commit().unwrap();
    let blob = std::sync::Arc::new(db.begin_read()).open_f32(id).unwrap();
    // Free the blob and write others: the handle's snapshot keeps its pages from reuse.
    for k in 0..4 {
        let mut w = db.begin_write().unwrap();
        if let Some(old) = w.get_record("walk").unwrap() {
            for b in old.blobs {
                w.free_blob(b).unwrap();
            }
        }
        let fresh = w.write_f32_blob(&vec![-1.0 - k as f32; 5000]).unwrap();
        let rec = Record {
            data: vec![],
            blobs: vec![fresh],
        };
        w.put_record("walk", &rec).unwrap();
        w.commit().unwrap();
    }
    assert_eq!(blob.values(), &curve[..]);
    drop(blob);
    assert_clean(&db);
}

#[test]
fn record_refs_name_the_same_bytes_until_rewritten() {
    let db = Database::create_with(Box::new(MemBackend::new())).unwrap();
    let put = |name: &str, data: &[u8]| {
        let mut w = db.begin_write().unwrap();
        let rec = Record {
            data: data.to_vec(),
            blobs: vec![],
        };
        w.put_record(name, &rec).unwrap();
        w.commit().unwrap();
    };
    put("walk", b"first");
    put("run", b"other");
    let refs = db.begin_read().record_refs().unwrap();
    let walk = refs.iter().find(|(n, _)| n == "walk").unwrap().1;
    // A rename moves the name, not the record: the reference stays.
    let mut w = db.begin_write().unwrap();
    w.rename_record("walk", "stroll").unwrap();
    w.commit().unwrap();
    let after = db.begin_read().record_refs().unwrap();
    assert_eq!(after.iter().find(|(n, _)| n == "stroll").unwrap().1, walk);
    // Rewritten records get new references; the old one reads its own bytes or fails, until
    // its page is reused, and never reads another record.
    let mut reused = false;
    for k in 0..40 {
        put("stroll", format!("rewrite {k}").as_bytes());
        let r = db.begin_read();
        let now = r.record_refs().unwrap();
        assert_ne!(now.iter().find(|(n, _)| n == "stroll").unwrap().1, walk);
        match r.record_at(walk) {
            Ok(rec) => assert_eq!(rec.data, b"first"),
            Err(_) => reused = true,
        }
    }
    assert!(reused, "the freed page was reused within 40 commits");
}

#[test]
fn summaries_live_beside_names_and_follow_renames() {
    let db = Database::create_with(Box::new(MemBackend::new())).unwrap();
    let mut w = db.begin_write().unwrap();
    let rec = Record {
        data: b"x".to_vec(),
        blobs: vec![],
    };
    assert!(
        w.put_record_with("a", &rec, &[0; 97]).is_err(),
        "at most 96 bytes"
    );
    // Enough records to split the catalog's leaves several times.
    for i in 0..500u32 {
        w.put_record_with(&format!("m{i:04}"), &rec, &i.to_le_bytes())
            .unwrap();
    }
    let txn = w.txn_id();
    w.commit().unwrap();
    let mut w = db.begin_write().unwrap();
    w.rename_record("m0007", "zz").unwrap();
    w.put_record("m0008", &rec).unwrap();
    w.commit().unwrap();
    let r = db.begin_read();
    let entries = r.entries().unwrap();
    assert_eq!(entries.len(), 500);
    let zz = r.entry("zz").unwrap().unwrap();
    assert_eq!(zz.summary, 7u32.to_le_bytes(), "a rename keeps the summary");
    assert_eq!(zz.record.written, txn, "and the writer");
    assert!(
        r.entry("m0008").unwrap().unwrap().summary.is_empty(),
        "a put replaces it"
    );
    for e in entries
        .iter()
        .filter(|e| e.name.starts_with('m') && e.name != "m0008")
    {
        let i: u32 = e.name[1..].parse().unwrap();
        assert_eq!(e.summary, i.to_le_bytes());
        assert_eq!(r.record_at(e.record).unwrap().data, b"x");
    }
    assert!(db.check().is_clean());
}

#[test]
fn a_lazy_blob_verifies_only_the_pages_it_reads() {
    let mem = MemBackend::new();
    let db = Database::create_with(Box::new(mem.reopen())).unwrap();
    let values: Vec<f32> = (0..10_000).map(|i| i as f32).collect();
    let mut w = db.begin_write().unwrap();
    let id = w.write_f32_blob(&values).unwrap();
    w.put_record(
        "c",
        &Record {
            data: vec![],
            blobs: vec![id],
        },
    )
    .unwrap();
    w.commit().unwrap();
    drop(db);
    // Damage the blob's third data page (values 2048..3072).
    let mut img = mem.to_vec();
    let third = (id as usize + 1 + 2) * 4096 + 100;
    img[third] ^= 0x40;
    let db = Database::open_with(Box::new(MemBackend::from_bytes(&img)), true).unwrap();
    let r = std::sync::Arc::new(db.begin_read());
    let lazy = r.open_f32_lazy(id).unwrap();
    assert_eq!(lazy.read(0, 2048).unwrap(), &values[..2048]);
    assert_eq!(lazy.read(3072, 5000).unwrap(), &values[3072..8072]);
    let bad = id + 1 + 2;
    match lazy.read(2000, 100) {
        Err(mocapdb_storage::Error::ChecksumMismatch { page, .. }) => assert_eq!(page, bad),
        other => panic!("expected a checksum mismatch, got {other:?}"),
    }
    assert!(lazy.read(9_999, 2).is_err(), "past the end");
    assert!(r.open_f32(id).is_err(), "an eager open checks every page");
}
