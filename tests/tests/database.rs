//! Motions stored in a database file read back exactly.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb::database::MotionDb;
use mocapdb::formats::{BvhOptions, read_bvh};
use mocapdb::synthetic::{self, Config};
use mocapdb::{Error, FeatureSpace, MotionFeatures};
use mocapdb_tests::{files_with_ext, shared_dir};

/// Where [`temp`] puts the database `name`, without removing it.
fn temp_path(name: &str) -> std::path::PathBuf {
    std::env::temp_dir()
        .join(format!("mocapdb-dbtest-{}-{name}", std::process::id()))
        .join("motions.mocapdb")
}

/// A fresh path for the database `name`: its directory made, any old file removed.
fn temp(name: &str) -> std::path::PathBuf {
    let p = temp_path(name);
    if let Some(dir) = p.parent() {
        std::fs::create_dir_all(dir).unwrap();
    }
    let _ = std::fs::remove_file(&p);
    p
}

#[test]
fn motions_and_features_round_trip_through_a_file() {
    let path = temp("roundtrip");
    let a = synthetic::generate(&Config {
        seconds: 8.0,
        seed: 3,
        name: "walk_a".into(),
        ..Default::default()
    })
    .motion;
    let b = synthetic::generate(&Config {
        seconds: 5.0,
        seed: 4,
        fps: 30.0,
        name: "run_b".into(),
        ..Default::default()
    })
    .motion;
    {
        let db = MotionDb::create(&path).unwrap();
        db.insert(&a).unwrap();
        db.insert(&b).unwrap();
        assert!(matches!(db.insert(&a), Err(Error::MotionExists(n)) if n == "walk_a"));
    }
    let db = MotionDb::open(&path).unwrap();
    assert_eq!(db.names().unwrap(), vec!["run_b", "walk_a"]);
    for m in [&a, &b] {
        let back = db.load(m.name()).unwrap().unwrap();
        assert_eq!(&back, m, "bit-identical curves, skeleton and frame time");
        let stored = db.load_features(m.name()).unwrap().unwrap();
        let fresh = MotionFeatures::compute(m);
        assert_eq!(stored, fresh);
        assert_eq!(
            stored.get(FeatureSpace::Rotations).data(),
            fresh.rotations.data()
        );
    }
    assert!(db.load("nope").unwrap().is_none());
    let report = db.storage().check();
    assert!(report.is_clean(), "{:#?}", report.problems);
    let _ = std::fs::remove_dir_all(path.parent().unwrap());
}

#[test]
fn delete_and_rename() {
    let db = MotionDb::in_memory().unwrap();
    let m = synthetic::generate(&Config {
        seconds: 2.0,
        fps: 30.0,
        name: "clip".into(),
        ..Default::default()
    })
    .motion;
    db.insert(&m).unwrap();
    let mut other = m.clone();
    other.set_name("other");
    db.insert(&other).unwrap();
    assert!(matches!(
        db.rename("clip", "other"),
        Err(Error::MotionExists(_))
    ));
    db.rename("clip", "renamed").unwrap();
    assert!(db.load("clip").unwrap().is_none());
    let mut expect = m.clone();
    expect.set_name("renamed");
    assert_eq!(db.load("renamed").unwrap().unwrap(), expect);
    db.delete("renamed").unwrap();
    assert!(matches!(
        db.delete("renamed"),
        Err(Error::UnknownName { .. })
    ));
    assert_eq!(db.names().unwrap(), vec!["other"]);
    assert!(db.storage().check().is_clean());
    // Deleting frees the curves: the file stops growing under repeated import and delete.
    let len = |db: &MotionDb| db.storage().meta().page_count;
    for _ in 0..3 {
        db.insert(&m).unwrap();
        db.delete("clip").unwrap();
    }
    let settled = len(&db);
    for _ in 0..20 {
        db.insert(&m).unwrap();
        db.delete("clip").unwrap();
    }
    assert!(
        len(&db) <= settled + 4,
        "{} pages after 20 more rounds, {settled} before",
        len(&db)
    );
}

#[test]
fn every_shared_bvh_imports_and_reads_back() {
    let Some(main) = shared_dir("mocap") else {
        return;
    };
    let path = temp("shared");
    let db = MotionDb::create(&path).unwrap();
    let files = files_with_ext(&main, "bvh");
    for p in &files {
        let m = read_bvh(p, BvhOptions::default()).unwrap().motion;
        db.insert(&m)
            .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    }
    drop(db);
    let db = MotionDb::open(&path).unwrap();
    assert_eq!(db.names().unwrap().len(), files.len());
    for p in &files {
        let m = read_bvh(p, BvhOptions::default()).unwrap().motion;
        assert_eq!(db.load(m.name()).unwrap().unwrap(), m, "{}", p.display());
    }
    let report = db.storage().check();
    assert!(report.is_clean(), "{:#?}", report.problems);
    let _ = std::fs::remove_dir_all(path.parent().unwrap());
}

/// A power cut at any I/O of an import leaves the motion entirely present or entirely absent.
#[test]
fn an_import_is_atomic_under_power_cuts() {
    use mocapdb_storage::sim::{CrashBackend, SimRng};
    use mocapdb_storage::{Database, MemBackend};
    let first = synthetic::generate(&Config {
        seconds: 2.0,
        fps: 30.0,
        seed: 8,
        name: "first".into(),
        ..Default::default()
    })
    .motion;
    let second = synthetic::generate(&Config {
        seconds: 3.0,
        fps: 30.0,
        seed: 9,
        name: "second".into(),
        ..Default::default()
    })
    .motion;
    let base = CrashBackend::new();
    MotionDb::from_storage(Database::create_with(Box::new(base.clone())).unwrap())
        .insert(&first)
        .unwrap();
    let image = base.current();
    // Count the import's I/O operations on a copy.
    let probe = CrashBackend::from_bytes(&image);
    let before = probe.ops();
    MotionDb::from_storage(Database::open_with(Box::new(probe.clone()), false).unwrap())
        .insert(&second)
        .unwrap();
    let ops = probe.ops() - before;
    let (mut present, mut absent) = (0, 0);
    for k in 0..ops {
        let sim = CrashBackend::from_bytes(&image);
        let db = MotionDb::from_storage(Database::open_with(Box::new(sim.clone()), false).unwrap());
        sim.fail_after(k);
        assert!(db.insert(&second).is_err());
        for seed in 0..3 {
            let img = sim.crash_image(&mut SimRng::new(k * 7 + seed));
            let back = MotionDb::from_storage(
                Database::open_with(Box::new(MemBackend::from_bytes(&img)), false).unwrap(),
            );
            assert!(back.storage().check().is_clean());
            assert_eq!(back.load("first").unwrap().unwrap(), first);
            match back.load("second").unwrap() {
                Some(m) => {
                    assert_eq!(m, second, "a present import is complete");
                    present += 1;
                }
                None => absent += 1,
            }
        }
    }
    assert!(
        absent > 0 && ops >= 4,
        "{ops} I/O points, {present} present, {absent} absent"
    );
}

/// A search over the database finds, in other motions, the instances of the query's action.
#[test]
fn search_over_the_database_finds_the_other_kicks() {
    use mocapdb::matching::prepare::WeightSpec;
    use mocapdb::matching::{Band, Measure, Spec};
    use mocapdb::model::motion::FrameRange;
    use mocapdb::synthetic::Action;
    let db = MotionDb::in_memory().unwrap();
    let takes: Vec<_> = (0..3u64)
        .map(|i| {
            synthetic::generate(&Config {
                seconds: 30.0,
                fps: 30.0,
                seed: 20 + i,
                name: format!("take{i}"),
                ..Default::default()
            })
        })
        .collect();
    for t in &takes {
        db.insert(&t.motion).unwrap();
    }
    let kick = takes[0]
        .labels
        .iter()
        .find(|l| l.action == Action::Kick)
        .unwrap();
    let range = FrameRange {
        start: kick.start + 5,
        end: kick.start + 35,
    };
    let spec = Spec {
        measure: Measure::Dtw(Band::Percent(10.0)),
        k: 5,
        ..Spec::default()
    };
    let res = db
        .search(
            "take0",
            range,
            FeatureSpace::Rotations,
            &WeightSpec::default(),
            &spec,
        )
        .unwrap();
    assert_eq!(res.skipped, 0);
    assert_eq!(res.matches.len(), 5);
    let kicks: usize = takes
        .iter()
        .map(|t| t.labels.iter().filter(|l| l.action == Action::Kick).count())
        .sum::<usize>()
        - 1;
    let is_kick = |f: &mocapdb::search::Found| {
        let t = takes.iter().find(|t| t.motion.name() == f.motion).unwrap();
        t.labels.iter().any(|l| {
            l.action == Action::Kick && l.start <= f.range.start + 5 && f.range.end <= l.end + 5
        })
    };
    let hits = res
        .matches
        .iter()
        .take(kicks.min(5))
        .filter(|f| is_kick(f))
        .count();
    assert_eq!(hits, kicks.min(5), "{:#?}", res.matches);
    assert!(
        !res.matches
            .iter()
            .any(|f| f.motion == "take0" && f.range.overlaps(&range))
    );
    assert!(matches!(
        db.search(
            "tak0",
            range,
            FeatureSpace::Rotations,
            &WeightSpec::default(),
            &spec
        ),
        Err(mocapdb::Error::UnknownName {
            suggestion: Some(_),
            ..
        })
    ));
}

/// The database's index plan answers exactly what its scan plan does, in every stored space
/// and measure, and keeps doing so as motions come and go (the MBRs live in each motion's
/// record, written and freed in the same transaction as its curves).
#[test]
fn index_plan_equals_scan_plan_through_inserts_and_deletes() {
    use mocapdb::database::Config as DbConfig;
    use mocapdb::matching::prepare::WeightSpec;
    use mocapdb::matching::{Band, Measure, Spec};
    use mocapdb::model::motion::FrameRange;
    use mocapdb::search::Plan;
    let path = temp("index-plan");
    let db = MotionDb::create(&path).unwrap();
    db.set_config(&DbConfig {
        segment_frames: 8,
        ..Default::default()
    })
    .unwrap();
    assert_eq!(db.config().unwrap().segment_frames, 8);
    // t3 spans three chunks of rows (`matching::rows`): the index plan builds its rows
    // chunk by chunk from the map, the scan plan copies them whole.
    let take = |i: u64| {
        synthetic::generate(&Config {
            seconds: if i == 3 { 160.0 } else { 12.0 },
            fps: 30.0,
            seed: 40 + i,
            name: format!("t{i}"),
            ..Default::default()
        })
        .motion
    };
    for i in 0..4 {
        db.insert(&take(i)).unwrap();
    }
    assert!(
        db.set_config(&DbConfig {
            segment_frames: 16,
            ..Default::default()
        })
        .is_err(),
        "m is fixed once motions are stored"
    );
    assert_eq!(
        db.names().unwrap(),
        ["t0", "t1", "t2", "t3"],
        "the settings record is hidden"
    );
    let legs = WeightSpec {
        only: true,
        entries: vec![("legs".into(), 1.0)],
    };
    let specs = [
        Spec::default(),
        Spec {
            measure: Measure::Euclid,
            k: 4,
            ..Spec::default()
        },
        Spec {
            measure: Measure::Lcss(Band::Percent(10.0), 0.3),
            ..Spec::default()
        },
        Spec {
            stretch: Some(20.0),
            k: 3,
            ..Spec::default()
        },
        Spec {
            within: Some(0.05),
            ..Spec::default()
        },
    ];
    let check = |db: &MotionDb, round: usize| {
        for (k, spec) in specs.iter().enumerate() {
            for space in [
                FeatureSpace::Rotations,
                FeatureSpace::Positions,
                FeatureSpace::Angles,
            ] {
                let weights = if k % 2 == 0 {
                    WeightSpec::default()
                } else {
                    legs.clone()
                };
                let range = FrameRange {
                    start: 30 + 7 * k,
                    end: 70 + 7 * k,
                };
                let run = |plan| {
                    db.search_with("t1", range, space, &weights, spec, plan)
                        .unwrap()
                };
                let (a, b, auto) = (run(Plan::Index), run(Plan::Scan), run(Plan::Auto));
                let key = |r: &mocapdb::search::SearchResult| {
                    r.matches
                        .iter()
                        .map(|f| (f.motion.clone(), f.range))
                        .collect::<Vec<_>>()
                };
                assert_eq!(key(&a), key(&b), "round {round} spec {spec:?} {space:?}");
                assert_eq!(a.stats.candidates, b.stats.candidates);
                for (x, y) in a.matches.iter().zip(&b.matches) {
                    assert!((x.distance - y.distance).abs() <= 1e-5 * y.distance.max(1e-9));
                }
                // Auto runs the planner's choice, with the same answer.
                let req = mocapdb::search::Request {
                    space,
                    weights: weights.clone(),
                    spec: spec.clone(),
                    ..mocapdb::search::Request::new("t1", range)
                };
                assert_eq!(auto.plan, db.choose_plan(&req).unwrap().0);
                assert_eq!(key(&auto), key(&a));
            }
        }
    };
    check(&db, 0);
    db.delete("t2").unwrap();
    db.insert(&take(7)).unwrap();
    drop(db);
    let db = MotionDb::open(&path).unwrap();
    check(&db, 1);
    assert!(db.storage().check().problems.is_empty());
}

/// `import` commits batch by batch, overlapping feature work with writes, and stops at the
/// first bad batch with nothing of it visible (the batches before it were staged).
#[test]
fn import_commits_in_batches_and_stops_at_a_bad_one() {
    let db = MotionDb::in_memory().unwrap();
    let take = |i: u64| {
        synthetic::generate(&Config {
            seconds: 2.0,
            fps: 30.0,
            seed: 7,
            name: format!("m{i}"),
            ..Default::default()
        })
        .motion
    };
    let frames = take(0).frame_count();
    let mut seen = Vec::new();
    let done = db
        .import((0..5).map(take), frames * 2, |f| seen.push(f))
        .unwrap();
    assert_eq!(done, frames * 5);
    assert_eq!(
        seen,
        [frames * 2, frames * 4, frames * 5],
        "one progress call per batch"
    );
    assert_eq!(db.names().unwrap().len(), 5);
    // The publish put every staged motion's keys into the tree at once: exactly the keys
    // the checker derives from the features, no more.
    let tree_has_the_keys = |db: &MotionDb, motions: usize| {
        let report = mocapdb::maintenance::integrity::check_db(db);
        assert!(report.is_clean(), "{:?}", report.storage.problems);
        assert_eq!(report.motions, motions);
        assert!(report.keys > 0);
        let entries = db.storage().begin_read().rtree_len();
        assert_eq!(
            entries, report.keys,
            "every entry in the tree is a motion's key"
        );
    };
    tree_has_the_keys(&db, 5);
    // A second import publishes into a tree that already holds entries.
    let more = db.import((10..12).map(take), frames * 2, |_| {}).unwrap();
    assert_eq!(more, frames * 2);
    tree_has_the_keys(&db, 7);
    for n in ["m10", "m11"] {
        db.delete(n).unwrap();
    }
    tree_has_the_keys(&db, 5);
    // Batches of two: [m5, m6] is staged, [m7, m0] fails (m0 exists), m8 is never reached;
    // the staged batch is deleted again, so the import left nothing.
    let err = db.import([5, 6, 7, 0, 8].map(take), frames * 2, |_| {});
    assert!(matches!(err, Err(Error::MotionExists(n)) if n == "m0"));
    assert_eq!(db.names().unwrap(), ["m0", "m1", "m2", "m3", "m4"]);
    let records = db.storage().begin_read().record_names().unwrap();
    assert!(
        records.iter().all(|n| !n.starts_with("\0import/")),
        "{records:?}"
    );
    let repeated = db.insert_all(&[take(9), take(9)]);
    assert!(matches!(repeated, Err(Error::MotionExists(_))));
    assert!(
        db.load("m9").unwrap().is_none(),
        "a failed batch leaves nothing"
    );
}

/// The search cache never serves a stale answer: a commit in between (insert, rename,
/// delete) is seen by the next search with the same selection.
#[test]
fn searches_see_every_commit_despite_the_cache() {
    use mocapdb::matching::Spec;
    use mocapdb::matching::prepare::WeightSpec;
    use mocapdb::model::motion::FrameRange;
    let db = MotionDb::in_memory().unwrap();
    let mut take = synthetic::generate(&Config {
        seconds: 10.0,
        fps: 30.0,
        seed: 9,
        name: "a".into(),
        ..Default::default()
    })
    .motion;
    db.insert(&take).unwrap();
    let clip = FrameRange { start: 30, end: 90 };
    let search = |db: &MotionDb| {
        db.search(
            "a",
            clip,
            FeatureSpace::Rotations,
            &WeightSpec::default(),
            &Spec::default(),
        )
        .unwrap()
    };
    let first = search(&db);
    assert!(first.matches.iter().all(|m| m.motion == "a"));
    assert_eq!(
        search(&db),
        first,
        "a repeated search (from the cache) is identical"
    );
    take.set_name("copy");
    db.insert(&take).unwrap();
    let second = search(&db);
    assert_eq!(
        second.matches[0].motion, "copy",
        "the new exact copy ranks first"
    );
    assert_eq!(second.matches[0].range, clip);
    db.rename("copy", "dup").unwrap();
    assert_eq!(search(&db).matches[0].motion, "dup");
    db.delete("dup").unwrap();
    assert_eq!(search(&db), first);
}

/// `check_file` passes a sound database, and finds an MBR blob that disagrees with the
/// features it indexes even when every checksum is right.
#[test]
fn the_checker_compares_the_index_with_the_data() {
    use mocapdb::maintenance::integrity::check_file;
    let path = temp("check");
    {
        let db = MotionDb::create(&path).unwrap();
        let take = synthetic::generate(&Config {
            seconds: 4.0,
            fps: 30.0,
            ..Default::default()
        });
        db.insert(&take.motion).unwrap();
    }
    let r = check_file(&path, false);
    assert!(r.is_clean(), "{:?}", r.storage.problems);
    assert_eq!(r.motions, 1);
    assert!(r.segments > 0);
    // Rewrite the rotations MBR blob with one bound moved, through the storage API, so every
    // page checksum stays valid.
    {
        let db = mocapdb_storage::Database::open(&path).unwrap();
        let mut w = db.begin_write().unwrap();
        let mut rec = w.get_record("synthetic").unwrap().unwrap();
        let doc = mocapdb::database::record_json("synthetic", &rec.data).unwrap();
        let i = doc["features"][0]["mbrs"]["blob"].as_u64().unwrap() as usize;
        let bytes = w.blob(rec.blobs[i]).unwrap().into_owned();
        let mut bounds: Vec<f32> = bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        bounds[3] -= 0.5;
        rec.blobs[i] = w.write_f32_blob(&bounds).unwrap();
        mocapdb_tests::put_record_in_step(&mut w, "synthetic", &rec).unwrap();
        w.commit().unwrap();
    }
    let quick = check_file(&path, true);
    assert!(
        quick.is_clean(),
        "the storage layer alone sees nothing wrong"
    );
    let r = check_file(&path, false);
    assert_eq!(r.storage.problems.len(), 1, "{:?}", r.storage.problems);
    let p = r.storage.problems[0].to_string();
    assert!(
        p.contains("motion 'synthetic'")
            && p.contains("rotations MBRs disagree")
            && p.contains("segment 0"),
        "{p}"
    );
}

/// Rewrites blob `which` ("blob" of the rotations features, or their "mbrs") of the stored
/// take through the storage API, so every page checksum stays valid and only the record's
/// sizes or values are wrong.
fn damage_rotations(path: &std::path::Path, mbrs: bool, change: impl Fn(&mut Vec<f32>)) {
    let db = mocapdb_storage::Database::open(path).unwrap();
    let mut w = db.begin_write().unwrap();
    let mut rec = w.get_record("synthetic").unwrap().unwrap();
    let doc = mocapdb::database::record_json("synthetic", &rec.data).unwrap();
    let f = &doc["features"][0];
    assert_eq!(f["space"], "rotations");
    let i = if mbrs { &f["mbrs"]["blob"] } else { &f["blob"] };
    let i = i.as_u64().unwrap() as usize;
    let bytes = w.blob(rec.blobs[i]).unwrap().into_owned();
    let mut values: Vec<f32> = bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    change(&mut values);
    rec.blobs[i] = w.write_f32_blob(&values).unwrap();
    mocapdb_tests::put_record_in_step(&mut w, "synthetic", &rec).unwrap();
    w.commit().unwrap();
}

#[test]
fn a_search_names_a_damaged_record_instead_of_panicking() {
    /// What is damaged, whether it is the MBR blob, how, and the error expected.
    type Case = (&'static str, bool, fn(&mut Vec<f32>), &'static str);
    let cases: [Case; 3] = [
        (
            "features short",
            false,
            |v| {
                v.pop();
            },
            "features do not fill their columns",
        ),
        (
            "MBRs short",
            true,
            |v| {
                v.pop();
            },
            "MBRs do not fit the motion",
        ),
        (
            "MBR upside down",
            true,
            |v| {
                let h = v.len() / 2;
                v[0] = v[h] + 1.0;
            },
            "MBRs do not fit the motion",
        ),
    ];
    for (what, mbrs, change, want) in cases {
        let path = temp(&format!("damaged-{}", what.replace(' ', "-")));
        let take = synthetic::generate(&Config {
            seconds: 6.0,
            fps: 30.0,
            ..Default::default()
        });
        MotionDb::create(&path)
            .unwrap()
            .insert(&take.motion)
            .unwrap();
        damage_rotations(&path, mbrs, change);
        let db = MotionDb::open(&path).unwrap();
        // An external clip, so the damaged record is read only as a candidate.
        let clip = mocapdb::search::Request {
            clip: mocapdb::search::ClipSource::External(Box::new(take.motion.clone())),
            plan: mocapdb::search::Plan::Index,
            ..mocapdb::search::Request::new("synthetic", mocapdb::FrameRange { start: 30, end: 60 })
        };
        let e = db.run(&clip).unwrap_err().to_string();
        assert!(e.contains("synthetic") && e.contains(want), "{what}: {e}");
    }
}

#[test]
fn positions_are_stored_only_when_configured_and_answer_the_same_either_way() {
    use mocapdb::database::Config as DbConfig;
    use mocapdb::matching::Spec;
    use mocapdb::model::motion::FrameRange;
    use mocapdb::search::Plan;
    let takes: Vec<_> = (0..3)
        .map(|i| {
            synthetic::generate(&Config {
                seconds: 10.0,
                fps: 30.0,
                seed: 70 + i,
                name: format!("t{i}"),
                ..Default::default()
            })
            .motion
        })
        .collect();
    let lean = MotionDb::create(&temp("lean")).unwrap();
    assert_eq!(
        lean.config().unwrap().stored_spaces,
        vec![FeatureSpace::Rotations, FeatureSpace::Body],
        "the default stores the default space and the cross-skeleton one"
    );
    lean.set_config(&DbConfig {
        stored_spaces: vec![FeatureSpace::Rotations],
        ..Default::default()
    })
    .unwrap();
    lean.insert_all(&takes).unwrap();
    let default = MotionDb::create(&temp("default")).unwrap();
    default.insert_all(&takes).unwrap();
    let full = MotionDb::create(&temp("full")).unwrap();
    full.set_config(&DbConfig {
        stored_spaces: vec![FeatureSpace::Rotations, FeatureSpace::Positions],
        ..Default::default()
    })
    .unwrap();
    full.insert_all(&takes).unwrap();
    let spaces = |db: &MotionDb| -> Vec<String> {
        let r = db.storage().begin_read();
        let rec = r.get_record("t1").unwrap().unwrap();
        let doc = mocapdb::database::record_json("t1", &rec.data).unwrap();
        let f = doc["features"].as_array().unwrap();
        f.iter()
            .map(|f| f["space"].as_str().unwrap().to_string())
            .collect()
    };
    assert_eq!(spaces(&lean), ["rotations"]);
    assert_eq!(spaces(&full), ["rotations", "positions"]);
    assert_eq!(spaces(&default), ["rotations", "body"]);
    assert_eq!(
        lean.load_features("t1").unwrap().unwrap().body_space,
        default.load_features("t1").unwrap().unwrap().body_space,
        "body derived on the fly equals body read from the file"
    );
    assert!(
        std::fs::metadata(temp_path("lean")).unwrap().len()
            < std::fs::metadata(temp_path("full")).unwrap().len()
    );
    // Derived on the fly or read from the file: the same features and the same answers.
    assert_eq!(
        lean.load_features("t1").unwrap().unwrap().positions,
        full.load_features("t1").unwrap().unwrap().positions
    );
    let clip = FrameRange {
        start: 60,
        end: 100,
    };
    for plan in [Plan::Index, Plan::Scan] {
        let run = |db: &MotionDb| {
            db.search_with(
                "t0",
                clip,
                FeatureSpace::Positions,
                &Default::default(),
                &Spec::default(),
                plan,
            )
            .unwrap()
            .matches
        };
        let got = run(&lean);
        assert!(!got.is_empty());
        assert_eq!(got, run(&full), "{plan:?}");
        let body = |db: &MotionDb| {
            db.search_with(
                "t0",
                clip,
                FeatureSpace::Body,
                &Default::default(),
                &Spec::default(),
                plan,
            )
            .unwrap()
            .matches
        };
        let got = body(&default);
        assert!(!got.is_empty());
        assert_eq!(got, body(&lean), "body, {plan:?}");
    }
    // A take of another skeleton is skipped by its joint names, before any derivation.
    if let Some(main) = shared_dir("mocap") {
        let file = main.join("bvh/cmu-daz-przestr/07_01.bvh");
        lean.insert(&read_bvh(&file, BvhOptions::default()).unwrap().motion)
            .unwrap();
        let found = lean
            .search(
                "t0",
                clip,
                FeatureSpace::Positions,
                &Default::default(),
                &Spec::default(),
            )
            .unwrap();
        assert_eq!((found.searched, found.skipped), (3, 1));
        assert_eq!(
            found.skip_reasons[0].reason,
            mocapdb::search::SkipReason::OtherSkeleton
        );
        assert!(
            found.skip_summary().contains("use ON body"),
            "{}",
            found.skip_summary()
        );
    }
    for bad in [
        vec![FeatureSpace::Positions],
        vec![FeatureSpace::Rotations, FeatureSpace::Angles],
        vec![FeatureSpace::Rotations, FeatureSpace::Rotations],
    ] {
        let e = lean
            .set_config(&DbConfig {
                stored_spaces: bad.clone(),
                ..Default::default()
            })
            .unwrap_err();
        assert!(e.to_string().contains("stored spaces"), "{bad:?}: {e}");
    }
}

#[test]
fn settings_written_before_stored_spaces_read_as_both_spaces() {
    let path = temp("old-settings");
    MotionDb::create(&path).unwrap();
    {
        let db = mocapdb_storage::Database::open(&path).unwrap();
        let mut w = db.begin_write().unwrap();
        let record = mocapdb_storage::Record {
            data: br#"{"segment_frames":16}"#.to_vec(),
            blobs: Vec::new(),
        };
        w.put_record(mocapdb::database::CONFIG_RECORD, &record)
            .unwrap();
        w.commit().unwrap();
    }
    let config = MotionDb::open(&path).unwrap().config().unwrap();
    assert_eq!(
        config.stored_spaces,
        vec![FeatureSpace::Rotations, FeatureSpace::Positions]
    );
}

/// The index plan reads a long motion's rows from the map and builds only the chunks it
/// reads; a repeated search builds nothing more, and a write drops the cache (and the
/// snapshot it holds).
#[test]
fn index_searches_build_only_the_rows_they_read() {
    use mocapdb::matching::Spec;
    use mocapdb::model::motion::FrameRange;
    use mocapdb::search::Plan;
    let path = temp("chunked-rows");
    let db = MotionDb::create(&path).unwrap();
    let take = mocapdb_tests::synthetic_take;
    db.insert(&take(10.0, 1, "clip")).unwrap();
    // The generator's cycles repeat almost exactly; a slow drift on every channel (0.01
    // degrees a frame) makes far windows differ, as in a real take.
    let base = take(600.0, 2, "long");
    let frames = base.frame_count();
    let mut curves = base.curves().to_vec();
    for (i, v) in curves.iter_mut().enumerate() {
        *v += (i % frames) as f32 * 0.01;
    }
    let long = mocapdb::Motion::new(
        "long",
        base.skeleton().clone(),
        base.frame_time(),
        frames,
        curves,
    )
    .unwrap();
    db.insert(&long).unwrap();
    // A clip of the long take finds its own neighbourhood first, so the index prunes the
    // chunks far from it.
    let range = FrameRange {
        start: 9000,
        end: 9060,
    };
    let search = |plan| {
        let spec = Spec {
            k: 2,
            ..Spec::default()
        };
        db.search_with(
            "long",
            range,
            FeatureSpace::Rotations,
            &Default::default(),
            &spec,
            plan,
        )
        .unwrap()
    };
    let first = search(Plan::Index);
    let built = db.search_cache_bytes();
    assert!(built.held > 0, "the matches' rows were built");
    assert!(
        built.held * 2 < built.whole,
        "only the chunks read: {built:?}"
    );
    let again = search(Plan::Index);
    assert_eq!(
        db.search_cache_bytes(),
        built,
        "a repeated search builds nothing"
    );
    let key = |r: &mocapdb::search::SearchResult| {
        r.matches
            .iter()
            .map(|f| (f.motion.clone(), f.range))
            .collect::<Vec<_>>()
    };
    assert_eq!(key(&first), key(&again));
    // Past its budget the cache is dropped after the search, which answers the same.
    db.set_scratch_budget(built.held - 1);
    assert_eq!(key(&search(Plan::Index)), key(&first));
    assert_eq!(db.search_cache_bytes().held, 0, "over budget: nothing kept");
    db.set_scratch_budget(usize::MAX);
    assert_eq!(key(&search(Plan::Index)), key(&first));
    assert_eq!(db.search_cache_bytes(), built, "within budget: kept");
    assert_eq!(key(&first), key(&search(Plan::Scan)));
    db.insert(&take(5.0, 3, "other")).unwrap();
    assert_eq!(db.search_cache_bytes().held, 0, "a write drops the cache");
    assert!(db.storage().check().problems.is_empty());
}

/// Searches run from rayon tasks (an application searching many clips at once) finish and
/// agree with the same searches run one at a time; decoded records are reused across a
/// commit, and a rewritten record is read afresh.
#[test]
fn searches_inside_rayon_tasks_agree_with_serial_ones() {
    use mocapdb::matching::prepare::WeightSpec;
    use mocapdb::model::motion::FrameRange;
    use rayon::prelude::*;
    let db = MotionDb::in_memory().unwrap();
    for i in 0..6u64 {
        let m = synthetic::generate(&Config {
            seconds: 12.0,
            fps: 30.0,
            seed: 70 + i,
            name: format!("m{i}"),
            ..Default::default()
        })
        .motion;
        db.insert(&m).unwrap();
    }
    let legs = WeightSpec {
        only: true,
        entries: vec![("legs".into(), 1.0)],
    };
    // Alternating selections, so every search misses the one-entry candidate cache.
    let jobs: Vec<(String, FrameRange, WeightSpec)> = (0..12)
        .map(|k| {
            let w = if k % 2 == 0 {
                WeightSpec::default()
            } else {
                legs.clone()
            };
            let range = FrameRange {
                start: 20 + 9 * k,
                end: 70 + 9 * k,
            };
            (format!("m{}", k % 6), range, w)
        })
        .collect();
    let run = |job: &(String, FrameRange, WeightSpec)| answers(&db, job);
    let serial: Vec<_> = jobs.iter().map(run).collect();
    let parallel: Vec<_> = jobs.par_iter().map(run).collect();
    assert_eq!(serial, parallel);
    // Rewrite one motion (shifted by a constant turn): its matches change, the rest read the
    // same decoded records.
    let mut shifted = db.load("m3").unwrap().unwrap();
    let frames = shifted.frame_count();
    let curves: Vec<f32> = shifted.curves().iter().map(|v| v + 40.0).collect();
    shifted = mocapdb::Motion::new(
        "m3",
        shifted.skeleton().clone(),
        shifted.frame_time(),
        frames,
        curves,
    )
    .unwrap();
    db.delete("m3").unwrap();
    db.insert(&shifted).unwrap();
    let after: Vec<_> = jobs.par_iter().map(run).collect();
    let fresh = MotionDb::in_memory().unwrap();
    for i in 0..6u64 {
        let name = format!("m{i}");
        fresh.insert(&db.load(&name).unwrap().unwrap()).unwrap();
    }
    let want: Vec<_> = jobs.iter().map(|job| answers(&fresh, job)).collect();
    assert_eq!(after, want, "the rewritten record is decoded afresh");
    assert_ne!(after, serial, "the rewrite changed some answer");
}

/// The matches of one search by default spec: motion, range and the distance's bits.
fn answers(
    db: &MotionDb,
    (name, range, w): &(
        String,
        mocapdb::model::motion::FrameRange,
        mocapdb::matching::prepare::WeightSpec,
    ),
) -> Vec<(String, mocapdb::model::motion::FrameRange, u64)> {
    let spec = mocapdb::matching::Spec::default();
    let r = db
        .search(name, *range, FeatureSpace::Rotations, w, &spec)
        .unwrap();
    r.matches
        .iter()
        .map(|f| (f.motion.clone(), f.range, f.distance.to_bits()))
        .collect()
}
