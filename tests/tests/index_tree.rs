//! The storage R-tree on the query path (docs/design.md 9.10): on file databases, through
//! inserts, deletes, renames, edits, undo, reopen and compaction, the index plan (with its
//! R-tree top level, and without it) returns exactly the scan plan's answer, and the checker
//! finds the tree holding exactly the motions' keys; a query reads only a little of the file;
//! a database of the first format answers the same and compaction indexes it.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb::database::MotionDb;
use mocapdb::maintenance::integrity::check_db;
use mocapdb::matching::{Band, Measure, Spec};
use mocapdb::search::{Plan, Request};
use mocapdb::synthetic::{self, Config};
use mocapdb::{FrameRange, Joint, Motion, Skeleton};
use proptest::prelude::*;
use std::path::PathBuf;

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mocapdb-tree-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir.join("db.mocapdb")
}

fn take(seed: u64, seconds: f64, name: &str) -> Motion {
    mocapdb_tests::synthetic_take(seconds, seed, name)
}

/// `m` with one more joint (a static child of the last joint, which depth-first order makes
/// a leaf; rotation channels at 0): its
/// columns are a superset of `m`'s, so it forms another family whose motions still answer
/// queries of the first (and the other way round, the extra joint being static).
fn with_extra_joint(m: &Motion) -> Motion {
    let s = m.skeleton();
    let mut joints: Vec<Joint> = s.joints().to_vec();
    let leaf = joints.len() - 1;
    let mut extra = joints[0].clone();
    extra.name = "ExtraProp".into();
    extra.parent = Some(leaf);
    extra.offset = [0.0, 1.0, 0.0];
    extra.channels = joints[0]
        .channels
        .iter()
        .copied()
        .filter(|c| c.is_rotation())
        .collect();
    extra.end_site = Some([0.0, 1.0, 0.0]);
    let extra_channels = extra.channels.len();
    joints.push(extra);
    let skeleton = Skeleton::new(joints).unwrap();
    let frames = m.frame_count();
    let mut curves = m.curves().to_vec();
    curves.extend(std::iter::repeat_n(0.0, extra_channels * frames));
    Motion::new(m.name(), skeleton, m.frame_time(), frames, curves).unwrap()
}

/// Every plan gives the same answer for `req`: the scan, the index with its R-tree, and the
/// index with the linear pass.
fn same_answer_every_way(db: &MotionDb, mut req: Request, what: &str) {
    req.plan = Plan::Scan;
    let scan = db.run(&req).unwrap();
    req.plan = Plan::Index;
    let tree = db.run(&req).unwrap();
    req.tree = false;
    let linear = db.run(&req).unwrap();
    assert_eq!(tree.matches, scan.matches, "{what}: r-tree against scan");
    assert_eq!(
        linear.matches, scan.matches,
        "{what}: linear pass against scan"
    );
    assert_eq!(tree.stats.candidates, scan.stats.candidates, "{what}");
}

#[derive(Debug, Clone)]
enum Op {
    Insert(u64, bool),
    Delete(usize),
    Rename(usize),
    Edit(usize),
    Undo,
    Reopen,
    Compact,
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        4 => (any::<u64>(), any::<bool>()).prop_map(|(s, x)| Op::Insert(s, x)),
        2 => any::<usize>().prop_map(Op::Delete),
        2 => any::<usize>().prop_map(Op::Rename),
        2 => any::<usize>().prop_map(Op::Edit),
        1 => Just(Op::Undo),
        1 => Just(Op::Reopen),
        1 => Just(Op::Compact),
    ]
}

fn spec(k: u8) -> Spec {
    let mut s = Spec {
        k: 3,
        ..Spec::default()
    };
    match k % 4 {
        0 => {}
        1 => s.measure = Measure::Euclid,
        2 => s.stretch = Some(20.0),
        _ => s.measure = Measure::Dtw(Band::Frames(2)),
    }
    s
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: mocapdb_tests::proptest_cases(16),
        ..ProptestConfig::default()
    })]

    #[test]
    fn the_tree_answers_as_the_scan_through_every_change(
        ops in prop::collection::vec(op(), 1..9),
        queries in prop::collection::vec((any::<usize>(), any::<u16>(), 0u8..8), 2),
    ) {
        let path = temp("changes");
        let mut db = MotionDb::create(&path).unwrap();
        let mut names: Vec<String> = Vec::new();
        for i in 0..4u64 {
            let name = format!("m{i}");
            let mut m = take(100 + i, 5.0, &name);
            if i % 2 == 1 {
                m = with_extra_joint(&m);
            }
            db.insert(&m).unwrap();
            names.push(name);
        }
        let mut next = 10u64;
        for op in ops {
            match op {
                Op::Insert(seed, extra) => {
                    let name = format!("m{next}");
                    next += 1;
                    let mut m = take(seed % 1000, 3.0 + (seed % 4) as f64, &name);
                    if seed % 3 == 0 {
                        // Another frame rate: `body` resamples it, the other spaces skip it.
                        m = synthetic::generate(&Config {
                            seconds: 3.0,
                            fps: 60.0,
                            seed: seed % 1000,
                            name: name.clone(),
                            ..Default::default()
                        })
                        .motion;
                    }
                    if extra {
                        m = with_extra_joint(&m);
                    }
                    db.insert(&m).unwrap();
                    names.push(name);
                }
                Op::Delete(i) if names.len() > 2 => {
                    let n = names.remove(i % names.len());
                    db.delete(&n).unwrap();
                }
                Op::Rename(i) => {
                    let i = i % names.len();
                    let to = format!("r{next}");
                    next += 1;
                    db.rename(&names[i], &to).unwrap();
                    names[i] = to;
                }
                Op::Edit(i) => {
                    let n = &names[i % names.len()];
                    db.execute_text(&format!("EDIT \"{n}\"[10:60] SET smooth(legs, sigma = 2)")).unwrap();
                }
                Op::Undo => {
                    // Undo may find nothing to undo, or a motion renamed since: both refused.
                    let _ = db.undo();
                }
                Op::Reopen => {
                    drop(db);
                    db = MotionDb::open(&path).unwrap();
                }
                Op::Compact => {
                    drop(db);
                    mocapdb::maintenance::compact::compact_file(&path, None, Default::default(), |_, _| {}).unwrap();
                    db = MotionDb::open(&path).unwrap();
                }
                Op::Delete(_) => {}
            }
            // The names may have moved under undo (an undone rename is not in the history,
            // but an undone edit restores the record): read them back.
            names = db.names().unwrap();
            let report = check_db(&db);
            prop_assert!(report.is_clean(), "{:#?}", report.storage.problems);
            for &(qi, start, k) in &queries {
                let name = &names[qi % names.len()];
                let frames = db.load(name).unwrap().unwrap().frame_count();
                // Long enough for 4 `body` frames at 30 fps from a 60 fps take.
                let len = [12usize, 24, 40][k as usize % 3].min(frames - 1).max(8);
                let s = start as usize % (frames - len);
                let mut req = Request::new(name, FrameRange { start: s, end: s + len });
                req.spec = spec(k);
                if start % 3 == 0 {
                    req.space = mocapdb::FeatureSpace::Body;
                }
                if k >= 6 {
                    req.weights = mocapdb::matching::prepare::WeightSpec {
                        only: true,
                        entries: vec![("legs".into(), 1.0)],
                    };
                }
                same_answer_every_way(&db, req, &format!("{name}[{s}:{}] spec {k}", s + len));
            }
        }
    }
}

#[test]
fn a_query_reads_a_small_part_of_the_file() {
    // A library of takes of one action each, seven actions over 42 takes: a query on a kick
    // must read the kicks and little else, and never the whole file as the scan plan does.
    let path = temp("lazy");
    {
        let db = MotionDb::create(&path).unwrap();
        let motions: Vec<Motion> = (0..42u64)
            .map(|i| {
                synthetic::generate(&Config {
                    seconds: 40.0,
                    seed: i + 1,
                    fps: 30.0,
                    actions: vec![synthetic::Action::ALL[i as usize % 7]],
                    name: format!("t{i:02}"),
                    ..Default::default()
                })
                .motion
            })
            .collect();
        db.insert_all(&motions).unwrap();
    }
    let req = Request {
        spec: Spec {
            k: 3,
            ..Spec::default()
        },
        ..Request::new(
            "t03",
            FrameRange {
                start: 200,
                end: 260,
            },
        )
    };
    let pages_read = |req: &Request| {
        let db = MotionDb::open(&path).unwrap();
        let r = db.run(req).unwrap();
        (r, db.storage().begin_read().verified_pages())
    };
    let (r, tree) = pages_read(&req);
    assert_eq!(r.plan, Plan::Index);
    assert!(r.stats.nodes > 0, "the r-tree was traversed: {:?}", r.stats);
    let linear = pages_read(&Request {
        tree: false,
        ..req.clone()
    })
    .1;
    let (s, scan) = pages_read(&Request {
        plan: Plan::Scan,
        ..req.clone()
    });
    assert_eq!(s.matches, r.matches);
    eprintln!("blob pages verified: r-tree {tree}, linear pass {linear}, scan {scan}");
    // Synthetic takes are alike (one generator, one skeleton: the bounds reach about two
    // thirds of the superblocks here, against 14% on the CMU workload of the benchmark), so
    // the margin asked is modest; what must never happen is reading what the plan did not
    // reach, which the scoped query below pins down.
    assert!(
        tree * 4 < scan * 3,
        "the r-tree plan read {tree} pages, the scan {scan}: a query must read less"
    );
    assert!(tree <= linear, "the r-tree read more than the linear pass");
    let (_, scoped) = pages_read(&Request {
        scope: Some(vec!["t03".into(), "t10".into()]),
        ..req.clone()
    });
    eprintln!("blob pages verified IN t03, t10: {scoped}");
    assert!(
        scoped * 10 < scan,
        "a query on 2 of 42 motions read {scoped} pages of the scan's {scan}"
    );
}

#[test]
fn a_database_of_the_first_format_answers_and_compaction_indexes_it() {
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/motions-v1.mocapdb");
    let path = temp("v1");
    std::fs::copy(&src, &path).unwrap();
    let query = || {
        let mut req = Request::new("take_a", FrameRange { start: 20, end: 60 });
        req.spec.k = 4;
        req
    };
    let before = {
        let db = MotionDb::open(&path).unwrap();
        assert!(
            check_db(&db).is_clean(),
            "{:#?}",
            check_db(&db).storage.problems
        );
        same_answer_every_way(&db, query(), "version 1");
        assert_eq!(db.storage().begin_read().rtree_len(), 0, "no keys yet");
        db.run(&query()).unwrap().matches
    };
    mocapdb::maintenance::compact::compact_file(&path, None, Default::default(), |_, _| {})
        .unwrap();
    let db = MotionDb::open(&path).unwrap();
    assert!(
        check_db(&db).is_clean(),
        "{:#?}",
        check_db(&db).storage.problems
    );
    assert!(
        db.storage().begin_read().rtree_len() > 0,
        "compaction wrote the keys"
    );
    assert_eq!(db.run(&query()).unwrap().matches, before);
    same_answer_every_way(&db, query(), "compacted");
}
