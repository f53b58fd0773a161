//! Crash safety: power cuts at every I/O of many transactions, torn and reordered writes, and
//! failed writes (the ENOSPC case).
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb_storage::sim::{CrashBackend, SimRng};
use mocapdb_storage::{Database, Error, MemBackend, Query, Record, Rect};
use std::collections::BTreeMap;

fn knob(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// What a state holds, comparable across reopenings.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
struct State {
    entries: Vec<Vec<u8>>,
    records: BTreeMap<String, Vec<u8>>,
}

fn state_of(db: &Database) -> State {
    let r = db.begin_read();
    let everything = Rect::new(-1e9, 1e9, -1e9, 1e9).unwrap();
    let mut entries: Vec<Vec<u8>> = r
        .rtree_search(&everything, Query::Overlaps)
        .unwrap()
        .into_iter()
        .map(|(rect, p)| [bytemuck_bytes(&rect), p.to_vec()].concat())
        .collect();
    entries.sort();
    let records = r
        .record_names()
        .unwrap()
        .into_iter()
        .map(|n| {
            let rec = r.get_record(&n).unwrap().unwrap();
            let mut v = rec.data.clone();
            for b in rec.blobs {
                v.extend_from_slice(r.blob(b).unwrap());
            }
            (n, v)
        })
        .collect();
    State { entries, records }
}

fn bytemuck_bytes(r: &Rect) -> Vec<u8> {
    r.bounds().iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// One random transaction: R-tree inserts and deletes, record puts, deletes and renames.
fn transaction(db: &Database, rng: &mut SimRng, t: u64) -> Result<(), Error> {
    let mut w = db.begin_write()?;
    let r = rng.below(100);
    if r < 55 {
        for k in 0..1 + rng.below(40) {
            let x = rng.below(1000) as f32;
            let y = rng.below(1000) as f32;
            let mut p = [0u8; 16];
            p[..8].copy_from_slice(&(t * 1000 + k).to_le_bytes());
            w.rtree_insert(
                Rect::new(x, x + rng.below(20) as f32, y, y + rng.below(20) as f32)?,
                p,
            )?;
        }
    } else if r < 70 {
        let all = w.rtree_search(&Rect::new(0.0, 2000.0, 0.0, 2000.0)?, Query::Overlaps)?;
        for (rect, p) in all.iter().take(1 + rng.below(30) as usize) {
            w.rtree_delete(rect, p)?;
        }
    } else if r < 90 {
        // One blob in ten is large enough to be written to the file before the commit.
        let len = if rng.below(10) == 0 {
            131_072 + rng.below(40_000)
        } else {
            rng.below(12_000)
        } as usize;
        let data: Vec<u8> = (0..len).map(|i| (i as u64 ^ t) as u8).collect();
        let b = w.write_blob(&data)?;
        assert_eq!(
            &*w.blob(b)?,
            &data[..],
            "a blob reads back in its transaction"
        );
        w.put_record(
            &format!("rec{}", rng.below(12)),
            &Record {
                data: t.to_le_bytes().to_vec(),
                blobs: vec![b],
            },
        )?;
    } else if r < 95 {
        let names = w.record_names()?;
        if let Some(n) = names.get(rng.below(names.len() as u64 + 1) as usize) {
            w.delete_record(n)?;
        }
    } else {
        let names = w.record_names()?;
        if let Some(n) = names.first() {
            let to = format!("renamed{t}");
            w.rename_record(n, &to)?;
        }
    }
    w.commit()
}

/// Every crash point of every transaction of a random workload: the reopened file passes the
/// checker and holds exactly the last committed state (or, when the crash came after the
/// commit's first sync, possibly the in-flight one).
#[test]
fn every_crash_point_recovers_to_a_committed_state() {
    let txns = knob("MOCAPDB_CRASH_TXNS", 300);
    let seeds = knob("MOCAPDB_CRASH_SEEDS", 3);
    let mut rng = SimRng::new(7);
    let main = CrashBackend::new();
    let db = Database::create_with(Box::new(main.clone())).unwrap();
    drop(db);
    let (mut points, mut images, mut torn, mut in_flight) = (0u64, 0u64, 0u64, 0u64);
    let mut before = main.current();
    let mut before_state = State::default();
    for t in 0..txns {
        // The full transaction on a copy, to learn its I/O count and resulting state.
        let probe = CrashBackend::from_bytes(&before);
        let pdb = Database::open_with(Box::new(probe.clone()), false).unwrap();
        let start_ops = probe.ops();
        let mut trng = rng.clone();
        transaction(&pdb, &mut trng, t).unwrap();
        let ops = probe.ops() - start_ops;
        let after_state = state_of(&pdb);
        drop(pdb);
        for k in 0..ops {
            let sim = CrashBackend::from_bytes(&before);
            let db = Database::open_with(Box::new(sim.clone()), false).unwrap();
            sim.fail_after(k);
            let mut crng = rng.clone();
            let res = transaction(&db, &mut crng, t);
            assert!(
                res.is_err(),
                "txn {t}: the crash at I/O {k} of {ops} must fail the commit"
            );
            assert!(
                matches!(db.begin_write(), Err(Error::Poisoned)),
                "a failed commit poisons the handle"
            );
            points += 1;
            for s in 0..seeds {
                let img = sim.crash_image(&mut SimRng::new(t * 1_000_003 + k * 101 + s));
                images += 1;
                let reopened = Database::open_with(Box::new(MemBackend::from_bytes(&img)), false)
                    .unwrap_or_else(|e| {
                        panic!("txn {t} crash at I/O {k} seed {s}: reopen failed: {e}")
                    });
                let report = reopened.check();
                assert!(
                    report.is_clean(),
                    "txn {t} crash at I/O {k} seed {s}: {:#?}",
                    report.problems
                );
                let got = state_of(&reopened);
                if got == after_state && got != before_state {
                    // Only possible once the data pages were synced: the meta landed.
                    assert_eq!(
                        k + 1,
                        ops,
                        "txn {t}: new state visible after a crash at I/O {k} of {ops} (before its meta write)"
                    );
                    in_flight += 1;
                } else {
                    assert_eq!(
                        got, before_state,
                        "txn {t} crash at I/O {k} seed {s}: neither the old nor the new state"
                    );
                }
            }
            torn += sim.torn_writes();
        }
        // Advance the main line by committing the transaction for real.
        let db = Database::open_with(Box::new(main.clone()), false).unwrap();
        transaction(&db, &mut rng, t).unwrap();
        assert_eq!(state_of(&db), after_state);
        drop(db);
        before = main.current();
        before_state = after_state;
    }
    eprintln!(
        "crash test: {txns} transactions, {points} crash points, {images} crash images, {torn} torn writes, {in_flight} images held the in-flight commit"
    );
    assert!(points >= txns * 4, "every commit has at least 4 I/O points");
    assert!(torn > 0);
}

/// A write that fails (disk full) makes the commit fail cleanly: the handle refuses further
/// writes, and a reopen shows the previous state, whatever the commit had written.
#[test]
fn failed_write_leaves_the_previous_state() {
    let sim = CrashBackend::new();
    let db = Database::create_with(Box::new(sim.clone())).unwrap();
    let mut w = db.begin_write().unwrap();
    let b = w.write_blob(b"kept").unwrap();
    w.put_record(
        "a",
        &Record {
            data: vec![],
            blobs: vec![b],
        },
    )
    .unwrap();
    w.commit().unwrap();
    let expected = state_of(&db);
    let mut w = db.begin_write().unwrap();
    let b = w.write_blob(&vec![9u8; 50_000]).unwrap();
    w.put_record(
        "a",
        &Record {
            data: vec![1],
            blobs: vec![b],
        },
    )
    .unwrap();
    sim.fail_after(1);
    let err = w.commit().unwrap_err();
    assert!(matches!(err, Error::Io { .. }), "{err}");
    assert!(matches!(db.begin_write(), Err(Error::Poisoned)));
    // Readers still see the committed state on the old handle.
    assert_eq!(state_of(&db), expected);
    let after =
        Database::open_with(Box::new(MemBackend::from_bytes(&sim.current())), false).unwrap();
    assert_eq!(state_of(&after), expected);
    assert!(after.check().is_clean());
}
