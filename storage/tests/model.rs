//! Property tests: the R-tree and catalog against an in-memory model.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb_storage::{Database, MemBackend, Query, Record, Rect};
use proptest::prelude::*;
use std::collections::BTreeMap;

fn cases(default: u32) -> u32 {
    std::env::var("MOCAPDB_PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

#[derive(Debug, Clone)]
enum Op {
    Insert(u16, u16, u8, u8),
    InsertMany(u16, u64),
    DeleteMany(u16),
    Delete(usize),
    BulkLoad(u16),
    PutRecord(u8, u16),
    DeleteRecord(u8),
    Commit,
    Abort,
    Reopen,
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        20 => (0u16..1000, 0u16..1000, 0u8..40, 0u8..40).prop_map(|(x, y, w, h)| Op::Insert(x, y, w, h)),
        8 => any::<usize>().prop_map(Op::Delete),
        2 => (0u16..300, any::<u64>()).prop_map(|(n, s)| Op::InsertMany(n, s)),
        2 => (0u16..300).prop_map(Op::DeleteMany),
        1 => (0u16..600).prop_map(Op::BulkLoad),
        3 => (0u8..20, 0u16..3000).prop_map(|(n, l)| Op::PutRecord(n, l)),
        2 => (0u8..20).prop_map(Op::DeleteRecord),
        4 => Just(Op::Commit),
        1 => Just(Op::Abort),
        1 => Just(Op::Reopen),
    ]
}

fn rect(x: u16, y: u16, w: u8, h: u8) -> Rect {
    Rect::new(
        f32::from(x),
        f32::from(x) + f32::from(w),
        f32::from(y),
        f32::from(y) + f32::from(h),
    )
    .unwrap()
}

#[derive(Debug, Clone, Default, PartialEq)]
struct Model {
    entries: Vec<(Rect, [u8; 16])>,
    records: BTreeMap<String, Vec<u8>>,
}

fn sorted(mut v: Vec<(Rect, [u8; 16])>) -> Vec<[u8; 16]> {
    v.sort_by_key(|e| e.1);
    v.into_iter().map(|e| e.1).collect()
}

fn brute(m: &Model, q: &Rect, mode: Query) -> Vec<[u8; 16]> {
    sorted(
        m.entries
            .iter()
            .filter(|(r, _)| match mode {
                Query::Overlaps => r.overlaps(q),
                Query::ContainedIn => q.contains(r),
                Query::Contains => r.contains(q),
            })
            .cloned()
            .collect(),
    )
}

fn verify(db: &Database, committed: &Model) {
    let report = db.check();
    assert!(report.is_clean(), "{:#?}", report.problems);
    let r = db.begin_read();
    assert_eq!(r.rtree_len() as usize, committed.entries.len());
    for q in [
        rect(0, 0, 255, 255),
        rect(300, 300, 200, 100),
        rect(900, 0, 150, 250),
        rect(500, 500, 0, 0),
    ] {
        for mode in [Query::Overlaps, Query::ContainedIn, Query::Contains] {
            let got = sorted(r.rtree_search(&q, mode).unwrap());
            assert_eq!(got, brute(committed, &q, mode), "{mode:?} {q:?}");
        }
    }
    // Best-first by distance from a point pops entries in non-decreasing order, and all of them.
    let d = |r: mocapdb_storage::RectRef<'_>| {
        let dx = (r.lo(0) - 500.0).max(0.0).max(500.0 - r.hi(0));
        let dy = (r.lo(1) - 500.0).max(0.0).max(500.0 - r.hi(1));
        Some(f64::from(dx * dx + dy * dy))
    };
    let scores: Vec<f64> = r
        .rtree_best_first(d, |r, _| d(r))
        .unwrap()
        .map(|x| x.unwrap().0)
        .collect();
    assert_eq!(scores.len(), committed.entries.len());
    assert!(scores.windows(2).all(|w| w[0] <= w[1]));
    let names = r.record_names().unwrap();
    assert_eq!(names, committed.records.keys().cloned().collect::<Vec<_>>());
    for (name, data) in &committed.records {
        let rec = r.get_record(name).unwrap().unwrap();
        assert_eq!(r.blob(rec.blobs[0]).unwrap(), &data[..]);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(48), ..ProptestConfig::default() })]

    #[test]
    fn rtree_and_catalog_match_the_model(ops in prop::collection::vec(op(), 1..160)) {
        let mem = MemBackend::new();
        let mut db = Database::create_with(Box::new(mem.reopen())).unwrap();
        let mut committed = Model::default();
        let mut working = committed.clone();
        let mut w = Some(db.begin_write().unwrap());
        let mut next_id = 0u64;
        for op in ops {
            let txn = w.as_mut().unwrap();
            match op {
                Op::Insert(x, y, wd, h) => {
                    let mut p = [0u8; 16];
                    p[..8].copy_from_slice(&next_id.to_le_bytes());
                    next_id += 1;
                    txn.rtree_insert(rect(x, y, wd, h), p).unwrap();
                    working.entries.push((rect(x, y, wd, h), p));
                }
                Op::Delete(i) => {
                    if !working.entries.is_empty() {
                        let (r, p) = working.entries.remove(i % working.entries.len());
                        prop_assert!(txn.rtree_delete(&r, &p).unwrap());
                        prop_assert!(!txn.rtree_delete(&r, &p).unwrap());
                    }
                }
                Op::InsertMany(n, seed) => {
                    let mut x = seed | 1;
                    for _ in 0..n {
                        x ^= x << 13;
                        x ^= x >> 7;
                        x ^= x << 17;
                        let r = rect((x % 1000) as u16, ((x >> 20) % 1000) as u16, ((x >> 40) % 30) as u8, ((x >> 50) % 30) as u8);
                        let mut p = [2u8; 16];
                        p[..8].copy_from_slice(&next_id.to_le_bytes());
                        next_id += 1;
                        txn.rtree_insert(r.clone(), p).unwrap();
                        working.entries.push((r, p));
                    }
                }
                Op::DeleteMany(n) => {
                    for k in 0..n as usize {
                        if working.entries.is_empty() {
                            break;
                        }
                        let (r, p) = working.entries.swap_remove((k * 7919) % working.entries.len());
                        prop_assert!(txn.rtree_delete(&r, &p).unwrap());
                    }
                }
                Op::BulkLoad(n) => {
                    let extra: Vec<(Rect, [u8; 16])> = (0..n).map(|i| {
                        let mut p = [1u8; 16];
                        p[..8].copy_from_slice(&(next_id + u64::from(i)).to_le_bytes());
                        (rect((i * 7) % 1000, (i * 13) % 1000, (i % 30) as u8, (i % 17) as u8), p)
                    }).collect();
                    next_id += u64::from(n);
                    working.entries.extend(extra.iter().cloned());
                    txn.rtree_bulk_load(working.entries.clone()).unwrap();
                }
                Op::PutRecord(n, len) => {
                    let name = format!("rec{n}");
                    let data: Vec<u8> = (0..len).map(|i| (i as u8).wrapping_mul(n)).collect();
                    let b = txn.write_blob(&data).unwrap();
                    txn.put_record(&name, &Record { data: vec![n], blobs: vec![b] }).unwrap();
                    working.records.insert(name, data);
                }
                Op::DeleteRecord(n) => {
                    let name = format!("rec{n}");
                    let had = working.records.remove(&name).is_some();
                    prop_assert_eq!(txn.delete_record(&name).is_ok(), had);
                }
                Op::Commit => {
                    w.take().unwrap().commit().unwrap();
                    committed = working.clone();
                    verify(&db, &committed);
                    w = Some(db.begin_write().unwrap());
                }
                Op::Abort => {
                    drop(w.take());
                    working = committed.clone();
                    w = Some(db.begin_write().unwrap());
                }
                Op::Reopen => {
                    drop(w.take());
                    drop(db);
                    db = Database::open_with(Box::new(mem.reopen()), false).unwrap();
                    working = committed.clone();
                    verify(&db, &committed);
                    w = Some(db.begin_write().unwrap());
                }
            }
        }
        w.take().unwrap().commit().unwrap();
        verify(&db, &working);
    }
}

/// A large tree: thousands of inserts and deletes keep the structure valid (fill, MBRs,
/// depth) and answers exact.
#[test]
fn many_inserts_and_deletes() {
    let db = Database::create_with(Box::new(MemBackend::new())).unwrap();
    let mut model = Model::default();
    let mut w = db.begin_write().unwrap();
    let mut x = 12345u64;
    let mut rnd = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    for i in 0..20_000u64 {
        let r = rect(
            (rnd() % 1000) as u16,
            (rnd() % 1000) as u16,
            (rnd() % 20) as u8,
            (rnd() % 20) as u8,
        );
        let mut p = [0u8; 16];
        p[..8].copy_from_slice(&i.to_le_bytes());
        w.rtree_insert(r.clone(), p).unwrap();
        model.entries.push((r, p));
    }
    w.commit().unwrap();
    verify(&db, &model);
    let mut w = db.begin_write().unwrap();
    for _ in 0..15_000 {
        let i = (rnd() as usize) % model.entries.len();
        let (r, p) = model.entries.swap_remove(i);
        assert!(w.rtree_delete(&r, &p).unwrap());
    }
    w.commit().unwrap();
    verify(&db, &model);
}

/// A `dims`-dimensional box from a seed: small extents around a point in a 0..1000 cube, the
/// first dimension constant on a few values (like the motion index's family dimension).
fn nd_rect(dims: usize, seed: u64) -> Rect {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s
    };
    let family = (next() % 3) as f32;
    let mut b = vec![(family, family)];
    for _ in 1..dims {
        let x = (next() % 1000) as f32;
        let w = (next() % 60) as f32;
        b.push((x, x + w));
    }
    Rect::from_bounds(&b).unwrap()
}

#[derive(Debug, Clone)]
enum NdOp {
    Insert(u64),
    InsertMany(u16, u64),
    Delete(usize),
    BulkLoad(u16, u64),
    Commit,
    Reopen,
}

fn nd_op() -> impl Strategy<Value = NdOp> {
    prop_oneof![
        20 => any::<u64>().prop_map(NdOp::Insert),
        8 => any::<usize>().prop_map(NdOp::Delete),
        2 => (0u16..400, any::<u64>()).prop_map(|(n, s)| NdOp::InsertMany(n, s)),
        1 => (0u16..500, any::<u64>()).prop_map(|(n, s)| NdOp::BulkLoad(n, s)),
        4 => Just(NdOp::Commit),
        1 => Just(NdOp::Reopen),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(24), ..ProptestConfig::default() })]

    /// Trees of 3, 7 and 31 dimensions (volume, then margin criteria; bisection bulk loads)
    /// against a list: range searches, best-first order and the checker after every commit.
    #[test]
    fn rtrees_of_many_dimensions_match_the_model(
        dims in prop::sample::select(vec![3usize, 7, 31]),
        ops in prop::collection::vec(nd_op(), 1..120),
    ) {
        let mem = MemBackend::new();
        let mut db = Database::create_with(Box::new(mem.reopen())).unwrap();
        let mut committed: Vec<(Rect, [u8; 16])> = Vec::new();
        let mut working = committed.clone();
        let mut w = Some(db.begin_write().unwrap());
        let mut next_id = 0u64;
        let payload = |id: u64| {
            let mut p = [0u8; 16];
            p[..8].copy_from_slice(&id.to_le_bytes());
            p
        };
        for op in ops {
            let txn = w.as_mut().unwrap();
            match op {
                NdOp::Insert(seed) => {
                    let r = nd_rect(dims, seed);
                    txn.rtree_insert(r.clone(), payload(next_id)).unwrap();
                    working.push((r, payload(next_id)));
                    next_id += 1;
                }
                NdOp::Delete(i) => {
                    if !working.is_empty() {
                        let (r, p) = working.remove(i % working.len());
                        prop_assert!(txn.rtree_delete(&r, &p).unwrap());
                    }
                }
                NdOp::InsertMany(n, seed) => {
                    let batch: Vec<(Rect, [u8; 16])> = (0..u64::from(n))
                        .map(|k| (nd_rect(dims, seed ^ k), payload(next_id + k)))
                        .collect();
                    next_id += u64::from(n);
                    working.extend(batch.iter().cloned());
                    txn.rtree_insert_many(batch).unwrap();
                }
                NdOp::BulkLoad(n, seed) => {
                    working = (0..u64::from(n))
                        .map(|k| (nd_rect(dims, seed ^ k), payload(next_id + k)))
                        .collect();
                    next_id += u64::from(n);
                    txn.rtree_bulk_load(working.clone()).unwrap();
                }
                NdOp::Commit => {
                    w.take().unwrap().commit().unwrap();
                    committed = working.clone();
                    nd_verify(&db, &committed, dims);
                    w = Some(db.begin_write().unwrap());
                }
                NdOp::Reopen => {
                    drop(w.take());
                    drop(db);
                    db = Database::open_with(Box::new(mem.reopen()), false).unwrap();
                    working = committed.clone();
                    nd_verify(&db, &committed, dims);
                    w = Some(db.begin_write().unwrap());
                }
            }
        }
    }
}

fn nd_verify(db: &Database, committed: &[(Rect, [u8; 16])], dims: usize) {
    let report = db.check();
    assert!(report.is_clean(), "{:#?}", report.problems);
    let r = db.begin_read();
    assert_eq!(r.rtree_len() as usize, committed.len());
    if committed.is_empty() {
        return;
    }
    assert_eq!(r.rtree_dims(), dims);
    for seed in 0..4u64 {
        let mut q = nd_rect(dims, seed ^ 0x5555).bounds().to_vec();
        for v in q.iter_mut().skip(2).step_by(2) {
            *v -= 200.0;
        }
        for v in q.iter_mut().skip(3).step_by(2) {
            *v += 200.0;
        }
        let q = Rect::from_interleaved(q).unwrap();
        let model = Model {
            entries: committed.to_vec(),
            records: BTreeMap::new(),
        };
        for mode in [Query::Overlaps, Query::ContainedIn, Query::Contains] {
            let got = sorted(r.rtree_search(&q, mode).unwrap());
            assert_eq!(got, brute(&model, &q, mode), "{mode:?}");
        }
    }
    // Best-first by the box distance from a point: every entry, in non-decreasing order.
    let d = |b: mocapdb_storage::RectRef<'_>| {
        let mut s = 0.0f64;
        for k in 0..b.dims() {
            let g = f64::from((b.lo(k) - 500.0).max(0.0).max(500.0 - b.hi(k)));
            s += g * g;
        }
        Some(s)
    };
    let scores: Vec<f64> = r
        .rtree_best_first(d, |b, _| d(b))
        .unwrap()
        .map(|x| x.unwrap().0)
        .collect();
    assert_eq!(scores.len(), committed.len());
    assert!(scores.windows(2).all(|w| w[0] <= w[1]));
}
