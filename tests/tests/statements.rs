//! Query-language statements run against a database: every clause reaches the engine, and
//! errors point at the offending text.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb::database::MotionDb;
use mocapdb::execute::Output;
use mocapdb::matching::prepare::WeightSpec;
use mocapdb::matching::{Band, Measure, Spec};
use mocapdb::search::Plan;
use mocapdb::search::SearchResult;
use mocapdb::synthetic::{self, Config};
use mocapdb::{Error, FeatureSpace, FrameRange};

fn db() -> MotionDb {
    let db = MotionDb::in_memory().unwrap();
    for i in 0..3u64 {
        let t = synthetic::generate(&Config {
            seconds: 20.0,
            fps: 30.0,
            seed: 60 + i,
            name: format!("take{i}"),
            ..Default::default()
        });
        db.insert(&t.motion).unwrap();
    }
    db
}

fn matches(db: &MotionDb, src: &str) -> SearchResult {
    match db.execute_text(src).unwrap_or_else(|e| panic!("{e}")).pop() {
        Some(Output::Matches { result, .. }) => result,
        other => panic!("{other:?}"),
    }
}

fn key(r: &SearchResult) -> Vec<(String, FrameRange)> {
    r.matches
        .iter()
        .map(|m| (m.motion.clone(), m.range))
        .collect()
}

#[test]
fn match_clauses_reach_the_engine() {
    let db = db();
    let range = FrameRange {
        start: 40,
        end: 100,
    };
    let spec = Spec {
        measure: Measure::Dtw(Band::Frames(5)),
        k: 4,
        within: Some(0.5),
        stretch: Some(10.0),
    };
    let legs = WeightSpec {
        only: true,
        entries: vec![("legs".into(), 1.0), ("LeftLeg*".into(), 2.0)],
    };
    let want = db
        .search_with(
            "take0",
            range,
            FeatureSpace::Positions,
            &legs,
            &spec,
            Plan::Scan,
        )
        .unwrap();
    let text = "match take0[40:100] on positions with dtw(window = 5) weights only (legs = 1, \"LeftLeg*\" = 2) stretch 10% within 0.5 limit 4";
    for plan in ["", " USING INDEX", " USING SCAN"] {
        let got = matches(&db, &format!("{text}{plan}"));
        assert_eq!(key(&got), key(&want), "{plan}");
        // `positions` is not stored by default: an unindexed space, so the planner scans.
        let expected = match plan {
            " USING INDEX" => Plan::Index,
            _ => Plan::Scan,
        };
        assert_eq!(got.plan, expected);
    }
    // Angles have no stored MBRs: an unindexed space runs the scan.
    assert_eq!(
        matches(&db, "MATCH take0[40:100] ON angles").plan,
        Plan::Scan
    );
}

#[test]
fn scope_exclusions_and_clusters() {
    let db = db();
    let all = matches(&db, "MATCH take0[40:100] LIMIT 20");
    let scoped = matches(&db, "MATCH take0[40:100] IN take1, 'take2*' LIMIT 20");
    assert!(scoped.matches.iter().all(|m| m.motion != "take0"));
    assert_eq!(scoped.searched, 2);
    assert!(all.matches.iter().any(|m| m.motion == "take0"));
    // Every candidate scores below a huge threshold on the arms: all are dropped.
    assert!(
        matches(&db, "MATCH take0[40:100] EXCLUDE arms WITHIN 1e9")
            .matches
            .is_empty()
    );
    let none = matches(&db, "MATCH take0[40:100] EXCLUDE arms WITHIN 0 LIMIT 20");
    assert_eq!(key(&none), key(&all));
    // A negative clip drops the windows overlapping its own matches; the clip itself
    // matches its own frames, so nothing overlapping take1[100:160] by half survives.
    let neg = matches(
        &db,
        "MATCH take0[40:100] EXCLUDE take1[100:160] WITHIN 0.01 LIMIT 20",
    );
    assert!(
        !neg.matches
            .iter()
            .any(|m| m.motion == "take1" && m.range.start.max(100) + 30 <= m.range.end.min(160))
    );
    let c = matches(&db, "MATCH take0[40:100] LIMIT 8 CLUSTER 3");
    let ids: Vec<(usize, bool)> = c.matches.iter().map(|m| m.cluster.unwrap()).collect();
    assert_eq!(ids[0].0, 0, "cluster 0 holds the best match");
    assert_eq!(ids.iter().filter(|(_, medoid)| *medoid).count(), 3);
}

fn text_of(db: &MotionDb, src: &str) -> Vec<String> {
    let mut out = Vec::new();
    for o in db
        .execute_text(src)
        .unwrap_or_else(|e| panic!("{src}: {e}"))
    {
        match o {
            Output::Text(t) => out.extend(t),
            Output::Motions(m) => {
                out.extend(m.into_iter().map(|m| format!("{} {:?}", m.name, m.tags)))
            }
            _ => {}
        }
    }
    out
}

#[test]
fn not_in_other_motions_and_tags_narrow_the_scope() {
    let db = db();
    let all = matches(&db, "MATCH take0[40:100] LIMIT 30");
    assert!(all.matches.iter().any(|m| m.motion == "take0"));
    let others = matches(&db, "MATCH take0[40:100] IN OTHER MOTIONS LIMIT 30");
    assert!(others.matches.iter().all(|m| m.motion != "take0"));
    assert_eq!(others.searched, 2);
    // The same as NOT IN the query's motion, and the matches are those of the whole
    // search minus take0's, in order, as far as the shorter list goes.
    let not_in = matches(&db, "MATCH take0[40:100] NOT IN take0 LIMIT 30");
    assert_eq!(key(&not_in), key(&others));
    let rest: Vec<_> = key(&all)
        .into_iter()
        .filter(|(m, _)| m != "take0")
        .collect();
    assert_eq!(key(&others)[..rest.len()], rest[..]);
    let glob = matches(&db, "MATCH take0[40:100] NOT IN 'take*' LIMIT 30");
    assert!(
        glob.matches.is_empty(),
        "every motion left out: no match, no error"
    );
    // Tags: stored, listed, searchable, moved by RENAME and gone with DELETE.
    assert_eq!(
        text_of(&db, "TAG take1 'walk', 'cmu'"),
        ["tagged 1 motion(s) 'walk', 'cmu': take1"]
    );
    text_of(&db, "TAG 'take2*' 'walk'");
    let listed = text_of(&db, "SHOW MOTIONS");
    assert_eq!(
        listed,
        ["take0 []", "take1 [\"cmu\", \"walk\"]", "take2 [\"walk\"]"]
    );
    let walks = matches(&db, "MATCH take0[40:100] IN TAG 'walk' LIMIT 30");
    assert_eq!(walks.searched, 2);
    assert!(walks.matches.iter().all(|m| m.motion != "take0"));
    let not_cmu = matches(
        &db,
        "MATCH take0[40:100] IN TAG 'walk' NOT IN TAG 'cmu' LIMIT 30",
    );
    assert!(not_cmu.matches.iter().all(|m| m.motion == "take2"));
    let e = db
        .execute_text("MATCH take0[40:100] IN TAG 'run'")
        .unwrap_err()
        .to_string();
    assert!(e.contains("no motion is tagged 'run'"), "{e}");
    for (bad, want) in [
        ("TAG take1 ''", "is not a tag"),
        ("TAG nosuch 'x'", "nosuch"),
        ("TAG 'zz*' 'x'", "no motion matches 'zz*'"),
    ] {
        let e = db.execute_text(bad).unwrap_err().to_string();
        assert!(e.contains(want), "{bad}: {e}");
    }
    text_of(&db, "UNTAG take1 'cmu'; RENAME MOTION take2 TO walker");
    assert_eq!(db.tagged("walk").unwrap(), ["take1", "walker"]);
    text_of(&db, "DELETE MOTION walker; UNTAG take1");
    assert!(db.tags().unwrap().is_empty());
}

#[test]
fn within_close_is_a_multiple_of_the_spaces_close_score() {
    let db = db();
    for space in FeatureSpace::ALL {
        let t = 1.5 * space.close_score();
        let plain = matches(
            &db,
            &format!(
                "MATCH take0[40:100] ON {} WITHIN {t} LIMIT 50",
                space.name()
            ),
        );
        let close = matches(
            &db,
            &format!(
                "MATCH take0[40:100] ON {} WITHIN 1.5 CLOSE LIMIT 50",
                space.name()
            ),
        );
        assert_eq!(key(&plain), key(&close), "{space}");
        assert!(close.matches.iter().all(|m| m.score <= t));
    }
    let e = db
        .execute_text("MATCH take0[40:100] WITH lcss WITHIN 1 CLOSE")
        .unwrap_err()
        .to_string();
    assert!(e.contains("already a share"), "{e}");
}

#[test]
fn a_result_set_exports_as_a_bvh_per_match_named_motion_start_end() {
    let db = db();
    let dir = std::env::temp_dir().join(format!("mocapdb-export-set-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let r = matches(&db, "MATCH take0[40:100] LIMIT 3");
    let lines = text_of(
        &db,
        &format!(
            "MATCH take0[40:100] LIMIT 3; EXPORT $1 TO '{}/'",
            dir.display()
        ),
    );
    assert!(lines[0].starts_with("wrote 3 BVH file(s)"), "{lines:?}");
    for m in &r.matches {
        let path = dir.join(format!(
            "{}_{}_{}.bvh",
            m.motion, m.range.start, m.range.end
        ));
        let back = mocapdb::formats::read_bvh(&path, Default::default())
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
            .motion;
        let original = db.load(&m.motion).unwrap().unwrap();
        assert_eq!(back.frame_count(), m.range.len());
        for c in 0..original.skeleton().channel_count() {
            let want = &original.curve(c)[m.range.start..m.range.end];
            for (a, b) in back.curve(c).iter().zip(want) {
                assert!((a - b).abs() < 1e-3, "{}: channel {c}", path.display());
            }
        }
    }
    text_of(
        &db,
        &format!(
            "MATCH take0[40:100] LIMIT 2; EXPORT $1 TO '{}/glb/*.glb'",
            dir.display()
        ),
    );
    assert_eq!(
        mocapdb_tests::files_with_ext(&dir.join("glb"), "glb").len(),
        2
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn errors_point_at_the_statement_text() {
    let db = db();
    let msg = |src: &str| match db.execute_text(src) {
        Err(Error::Query { message, .. }) => message,
        other => panic!("{other:?}"),
    };
    assert_eq!(
        msg("MATCH tkae0[0:30]"),
        "error: unknown motion 'tkae0'; did you mean 'take0'?\n  MATCH tkae0[0:30]\n        ^^^^^"
    );
    let m = msg("SHOW MOTIONS; MATCH take0[500:9000]");
    assert!(m.contains("does not fit a motion of"), "{m}");
    let carets = format!(
        "\n  {}{}",
        " ".repeat("SHOW MOTIONS; MATCH ".len()),
        "^".repeat(15)
    );
    assert!(m.ends_with(&carets), "{m}");
    assert!(msg("MATCH take0[0:30] WITH dwt").contains("did you mean 'dtw'?"));
    assert!(matches!(
        db.execute_text("MATCH take0[0:30] IN nothing"),
        Err(Error::Query { .. }) | Err(Error::UnknownName { .. })
    ));
}

#[test]
fn import_export_show_describe_rename_delete() {
    let db = db();
    let dir = std::env::temp_dir().join(format!("mocapdb-stmt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let take = synthetic::generate(&Config {
        seconds: 3.0,
        fps: 30.0,
        seed: 5,
        ..Default::default()
    });
    for n in ["a", "b"] {
        mocapdb::formats::write_bvh(&take.motion, &dir.join(format!("{n}.bvh"))).unwrap();
    }
    let d = dir.display();
    db.execute_text(&format!("IMPORT '{d}/*.bvh'")).unwrap();
    db.execute_text(&format!("IMPORT '{d}/a.bvh' AS \"third one\""))
        .unwrap();
    let Some(Output::Motions(list)) = db.execute_text("SHOW MOTIONS").unwrap().pop() else {
        panic!()
    };
    let names: Vec<&str> = list.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["a", "b", "take0", "take1", "take2", "third one"]);
    // Each remembers its file (canonical path), its length and its SHA-256.
    let a = std::fs::canonicalize(dir.join("a.bvh")).unwrap();
    let described = db.execute_text("DESCRIBE \"third one\"").unwrap();
    let Some(Output::Text(lines)) = described.first() else {
        panic!()
    };
    let bytes = std::fs::read(dir.join("a.bvh")).unwrap();
    assert!(
        lines.iter().any(|l| l.starts_with(&format!(
            "source: {} ({} bytes, sha256 ",
            a.display(),
            bytes.len()
        ))),
        "{lines:?}"
    );
    assert!(
        db.execute_text(&format!("IMPORT '{d}/*.bvh' AS x"))
            .is_err(),
        "AS names one file"
    );
    let csv = dir.join("a.csv");
    db.execute_text(&format!("EXPORT a[2:5] TO '{}'", csv.display()))
        .unwrap();
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 4, "a header and 3 frames");
    let s = take.motion.skeleton();
    assert_eq!(lines[0].split(',').count(), s.channel_count());
    assert_eq!(lines[0].split(',').next().unwrap(), s.channel_name(0));
    let stored = db.load("a").unwrap().unwrap();
    let first: Vec<f32> = lines[1].split(',').map(|v| v.parse().unwrap()).collect();
    assert_eq!(
        first,
        (0..s.channel_count())
            .map(|c| stored.value(2, c))
            .collect::<Vec<_>>()
    );
    let bvh = dir.join("out.bvh");
    db.execute_text(&format!("EXPORT a[0:20] TO '{}'", bvh.display()))
        .unwrap();
    let back = mocapdb::formats::read_bvh(&bvh, Default::default()).unwrap();
    assert_eq!(back.motion.frame_count(), 20);
    let feat = dir.join("f.csv");
    db.execute_text(&format!(
        "EXPORT a[0:4] FEATURES rotations TO '{}'",
        feat.display()
    ))
    .unwrap();
    assert!(
        std::fs::read_to_string(&feat)
            .unwrap()
            .starts_with(&db.load_features("a").unwrap().unwrap().rotations.columns()[0].name)
    );
    let json = dir.join("a.json");
    db.execute_text(&format!("EXPORT a[2:5] TO '{}'", json.display()))
        .unwrap();
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["columns"][0], s.channel_name(0));
    let row: Vec<f32> = v["frames"][0]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap() as f32)
        .collect();
    assert_eq!(row, first, "JSON holds the stored values exactly");
    assert!(
        db.execute_text(&format!(
            "EXPORT a[0:2] TO '{}'",
            dir.join("a.txt").display()
        ))
        .is_err()
    );
    let Some(Output::Text(d)) = db.execute_text("DESCRIBE a").unwrap().pop() else {
        panic!()
    };
    assert!(d[0].contains("frames at 30.000 fps"), "{d:?}");
    db.execute_text("RENAME MOTION a TO z; DELETE MOTION b")
        .unwrap();
    assert_eq!(
        db.names().unwrap(),
        ["take0", "take1", "take2", "third one", "z"]
    );
    // A quoted glob deletes every motion it matches, in one transaction, and says which.
    let Some(Output::Text(t)) = db.execute_text("DELETE MOTION 'take*'").unwrap().pop() else {
        panic!()
    };
    assert_eq!(t, ["deleted 3 motion(s): take0, take1, take2"]);
    assert_eq!(db.names().unwrap(), ["third one", "z"]);
    let e = db.execute_text("DELETE MOTION 'take*'").unwrap_err();
    assert!(e.to_string().contains("no motion matches 'take*'"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn explain_shows_the_plan_the_estimate_and_with_analyze_the_counts() {
    let db = db();
    let lines = |src: &str| match db.execute_text(src).unwrap().pop() {
        Some(Output::Explain(l)) => l,
        other => panic!("{other:?}"),
    };
    let plain = lines("EXPLAIN MATCH take0[40:100] IN take1");
    assert!(plain[1].starts_with("plan: "), "{plain:?}");
    assert!(
        plain[1].contains("the cheaper by the cost estimate"),
        "{plain:?}"
    );
    let frames = db.load("take1").unwrap().unwrap().frame_count();
    let scan = plain
        .iter()
        .find(|l| l.contains(" scan: rotations"))
        .unwrap();
    assert!(
        scan.contains(&format!("~{} windows of length 60..=60", frames - 60 + 1)),
        "{plain:?}"
    );
    assert!(
        plain.iter().all(|l| !l.contains("[actual")),
        "no ANALYZE, no run"
    );
    let analyzed = lines("EXPLAIN ANALYZE MATCH take0[40:100] ON angles USING SCAN");
    assert!(
        analyzed[1].starts_with("plan: sequential scan, forced by USING"),
        "{analyzed:?}"
    );
    let windows = analyzed.iter().find(|l| l.contains("windows: ")).unwrap();
    assert!(
        windows.contains("[actual:") && windows.contains("pruned"),
        "{analyzed:?}"
    );
    let index = lines("EXPLAIN ANALYZE MATCH take0[40:100] ON angles USING INDEX");
    assert!(
        index
            .iter()
            .any(|l| l.contains("MBRs built for this query")),
        "{index:?}"
    );
    assert!(
        index
            .iter()
            .any(|l| l.contains("groups: ") && l.contains("opened]"))
    );
    assert!(
        index
            .iter()
            .any(|l| l.starts_with("curve data read: at most"))
    );
    let auto = lines("EXPLAIN MATCH take0[40:100] ON angles");
    assert!(
        auto[1].starts_with("plan: sequential scan (angles is not indexed in this scope"),
        "{auto:?}"
    );
    let excluded = lines("EXPLAIN MATCH take0[40:100] EXCLUDE arms WITHIN 0.1");
    assert!(
        excluded
            .iter()
            .any(|l| l == "  exclude: body area arms WITHIN 0.1"),
        "{excluded:?}"
    );
}

/// The planner's choice follows its cost estimate: a query short next to a large scope takes
/// the index; one whose windows nearly all compete (here: the whole scope is one short motion
/// and k is large) takes the scan.
#[test]
fn the_planner_chooses_by_cost() {
    let db = db();
    let plan_of = |src: &str| match db.execute_text(src).unwrap().pop() {
        Some(Output::Matches { result, .. }) => result.plan,
        other => panic!("{other:?}"),
    };
    assert_eq!(plan_of("MATCH take0[40:70] LIMIT 3"), Plan::Index);
    assert_eq!(plan_of("MATCH take0[40:160] IN take1 LIMIT 50"), Plan::Scan);
    assert_eq!(plan_of("MATCH take0[40:70] LIMIT 3 USING SCAN"), Plan::Scan);
}

/// Why it matched: per body part scores along the alignment. Under Euclid the match's score
/// is a weighted mean of the parts' (in squares), so it lies between the best and the worst
/// part; an exact copy agrees everywhere.
#[test]
fn matches_explain_themselves_by_body_part() {
    let db = db();
    let mut copy = db.load("take1").unwrap().unwrap();
    copy.set_name("copy1");
    db.insert(&copy).unwrap();
    let r = matches(&db, "MATCH take1[40:100] WITH euclid LIMIT 5");
    let best = &r.matches[0];
    assert_eq!(
        (best.motion.as_str(), best.range),
        (
            "copy1",
            FrameRange {
                start: 40,
                end: 100
            }
        )
    );
    assert!(
        best.parts.iter().all(|(_, s)| *s == 0.0),
        "{:?}",
        best.parts
    );
    assert!(best.joints.iter().all(|(_, s)| *s == 0.0));
    for m in &r.matches[1..] {
        let names: Vec<&str> = m.parts.iter().map(|(n, _)| n.as_str()).collect();
        assert!(
            names.contains(&"left_leg") && names.contains(&"head"),
            "{names:?}"
        );
        assert!(
            m.parts.windows(2).all(|w| w[0].1 <= w[1].1),
            "sorted best first"
        );
        // The same split by joint: a part's score is a weighted RMS of its joints', so the
        // worst joint differs at least as much as the worst part.
        assert!(m.joints.len() > m.parts.len(), "{:?}", m.joints);
        assert!(m.joints.windows(2).all(|w| w[0].1 <= w[1].1));
        let worst_joint = m.joints[m.joints.len() - 1].1;
        assert!(worst_joint >= m.parts[m.parts.len() - 1].1 * (1.0 - 1e-9));
        let (lo, hi) = (m.parts[0].1, m.parts[m.parts.len() - 1].1);
        assert!(
            lo <= m.score * (1.0 + 1e-6) && m.score <= hi * (1.0 + 1e-6),
            "{lo} {} {hi}",
            m.score
        );
    }
    let d = matches(&db, "MATCH take1[40:100] LIMIT 3");
    assert!(
        d.matches.iter().all(|m| !m.parts.is_empty()),
        "DTW explains too"
    );
    let l = matches(&db, "MATCH take1[40:100] WITH lcss(epsilon = 0.5) LIMIT 3");
    assert!(
        l.matches.iter().all(|m| m.parts.is_empty()),
        "LCSS has no per-part distance"
    );
}

/// Result sets: every MATCH is kept as `$n` in the session; `$last[k]` and `$n[k]` name a
/// match as a clip (find more like it, export it), and `SHOW $n` prints a set again.
#[test]
fn result_sets_are_kept_and_referenced() {
    use mocapdb::execute::Session;
    let db = db();
    let mut session = Session::new();
    let mut outs = Vec::new();
    db.execute_each_in(
        &mut session,
        "MATCH take0[40:100] LIMIT 3; MATCH $last[2] LIMIT 2; SHOW $1",
        |o| outs.push(o),
    )
    .unwrap();
    let [
        Output::Matches {
            set: 1,
            result: first,
        },
        Output::Matches {
            set: 2,
            result: second,
        },
        Output::Matches {
            set: 1,
            result: shown,
        },
    ] = &outs[..]
    else {
        panic!("{outs:?}")
    };
    assert_eq!(shown, first);
    // `$last[2]` was the second match of $1: its own range is excluded from $2.
    let clip = &first.matches[1];
    assert!(
        second
            .matches
            .iter()
            .all(|m| m.motion != clip.motion || !m.range.overlaps(&clip.range))
    );
    assert_eq!(session.len(), 2);
    // The session persists across calls; a set or match that does not exist is an error
    // pointing at the reference.
    let dir = std::env::temp_dir().join(format!("mocapdb-sets-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("m.bvh");
    db.execute_each_in(
        &mut session,
        &format!("EXPORT $1[1] TO '{}'", out.display()),
        |_| {},
    )
    .unwrap();
    let back = mocapdb::formats::read_bvh(&out, Default::default()).unwrap();
    assert_eq!(back.motion.frame_count(), first.matches[0].range.len());
    let err = db
        .execute_each_in(&mut session, "MATCH $9[1]", |_| {})
        .unwrap_err();
    assert!(
        err.to_string()
            .contains("no result set $9: this session has 2"),
        "{err}"
    );
    let err = db
        .execute_each_in(&mut session, "MATCH $2[7]", |_| {})
        .unwrap_err();
    assert!(
        err.to_string().contains("has 2 match(es), not 7") && err.to_string().contains("^^^^^"),
        "{err}"
    );
    // Without a session (execute_text), nothing is kept between calls.
    assert!(db.execute_text("SHOW $last").is_err());
    let _ = std::fs::remove_dir_all(&dir);
}
