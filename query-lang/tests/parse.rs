//! The parser on every statement form, golden error messages, and the print/parse round trip.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb_query::*;
use proptest::prelude::*;

fn one(src: &str) -> Statement {
    parse_statement(src).unwrap_or_else(|e| panic!("{}", e.render(src)))
}

#[test]
fn the_issue_example_parses_clause_by_clause() {
    let src = "MATCH walk_02[120:240]
      ON rotations                           -- feature space
      WITH dtw(window = 10%)
      WEIGHTS (arms = 0, \"LeftHand*\" = 2)
      EXCLUDE arms WITHIN 4
      EXCLUDE punch_01[30:75] WITHIN 6
      STRETCH 20%
      WITHIN 8
      IN 'walk*', run_01
      LIMIT 10
      CLUSTER 3;";
    let Statement::Match(m) = one(src) else {
        panic!()
    };
    assert_eq!(m.clip.source, Source::Motion(Name::new("walk_02")));
    assert_eq!(m.clip.range, Some((120, 240)));
    assert_eq!(&src[m.clip.span.start..m.clip.span.end], "walk_02[120:240]");
    assert_eq!(m.space, Some(Space::Rotations));
    assert_eq!(m.measure, Some(Measure::Dtw(Some(Window::Percent(10.0)))));
    let w = m.weights.unwrap();
    assert!(!w.only);
    assert_eq!(
        w.entries,
        vec![(Name::new("arms"), 0.0), (Name::new("LeftHand*"), 2.0)]
    );
    assert_eq!(m.excludes.len(), 2);
    assert_eq!(
        m.excludes[0],
        Exclude::Area {
            area: Name::new("arms"),
            within: 4.0
        }
    );
    let Exclude::Clip {
        clip,
        weights: None,
        within,
    } = &m.excludes[1]
    else {
        panic!()
    };
    assert_eq!((clip.range, *within), (Some((30, 75)), 6.0));
    assert_eq!(
        (m.stretch, m.within, m.limit, m.cluster),
        (Some(20.0), Some(8.0), Some(10), Some(3))
    );
    assert_eq!(
        m.scope.unwrap(),
        vec![
            Scope::Glob("walk*".into()),
            Scope::Name(Name::new("run_01"))
        ]
    );
}

#[test]
fn scopes_take_globs_tags_exclusions_and_the_other_motions() {
    let Statement::Match(m) =
        one("MATCH walk[0:9] IN '07_*', TAG 'walk' NOT IN \"07_01\", TAG 'slow'")
    else {
        panic!()
    };
    assert_eq!(
        m.scope.unwrap(),
        vec![Scope::Glob("07_*".into()), Scope::Tag("walk".into())]
    );
    assert_eq!(
        m.not_in.unwrap(),
        vec![Scope::Name(Name::new("07_01")), Scope::Tag("slow".into())]
    );
    assert!(!m.other_motions);
    let Statement::Match(m) = one("MATCH walk[0:9] IN OTHER MOTIONS NOT IN TAG 'x' LIMIT 3") else {
        panic!()
    };
    assert!(m.other_motions && m.scope.is_none());
    assert_eq!(m.not_in.unwrap(), vec![Scope::Tag("x".into())]);
}

#[test]
fn every_statement_form() {
    let cases: &[(&str, Statement)] = &[
        ("show motions", Statement::ShowMotions),
        ("SHOW SKELETONS", Statement::ShowSkeletons),
        ("SHOW $last", Statement::ShowResult(ResultSet::Last)),
        ("SHOW $12", Statement::ShowResult(ResultSet::Number(12))),
        ("SHOW GROUPS", Statement::ShowGroups(None)),
        (
            "SHOW GROUPS \"walk 02\"",
            Statement::ShowGroups(Some(Name::new("walk 02"))),
        ),
        (
            "DESCRIBE walk_02;",
            Statement::Describe(Name::new("walk_02")),
        ),
        (
            "IMPORT 'takes/*.bvh'",
            Statement::Import {
                path: "takes/*.bvh".into(),
                name: None,
            },
        ),
        (
            "IMPORT 'a.bvh' AS walk",
            Statement::Import {
                path: "a.bvh".into(),
                name: Some(Name::new("walk")),
            },
        ),
        ("DELETE MOTION walk", Statement::Delete(Name::new("walk"))),
        (
            "RENAME MOTION a TO \"b c\"",
            Statement::Rename {
                from: Name::new("a"),
                to: Name::new("b c"),
            },
        ),
        (
            "map joint \"lShldr\" to left_shoulder for skeleton of \"07_01\"",
            Statement::MapJoint {
                joint: Name::new("lShldr"),
                canonical: Name::new("left_shoulder"),
                motion: Name::new("07_01"),
            },
        ),
        (
            "DELETE MOTION '07_*'",
            Statement::DeleteMatching("07_*".into()),
        ),
        (
            "TAG \"07_01\" 'walk', 'cmu'",
            Statement::Tag {
                motion: MotionTarget::Name(Name::new("07_01")),
                tags: vec!["walk".into(), "cmu".into()],
            },
        ),
        (
            "tag '07_*' 'walk'",
            Statement::Tag {
                motion: MotionTarget::Glob("07_*".into()),
                tags: vec!["walk".into()],
            },
        ),
        (
            "UNTAG walk 'slow'",
            Statement::Untag {
                motion: MotionTarget::Name(Name::new("walk")),
                tags: Some(vec!["slow".into()]),
            },
        ),
        (
            "UNTAG '*'",
            Statement::Untag {
                motion: MotionTarget::Glob("*".into()),
                tags: None,
            },
        ),
        (
            "EXPORT $2 TO 'matches/'",
            Statement::ExportSet {
                set: ResultSet::Number(2),
                to: "matches/".into(),
            },
        ),
        (
            "export $last to 'all.glb'",
            Statement::ExportSet {
                set: ResultSet::Last,
                to: "all.glb".into(),
            },
        ),
    ];
    for (src, want) in cases {
        assert_eq!(&one(src), want, "{src}");
        // The printed form parses back to the same statement.
        assert_eq!(&one(&one(src).to_string()), want, "{src}");
    }
    let Statement::Export { clip, features, to } =
        one("EXPORT walk[0:10] FEATURES positions TO 'w.csv'")
    else {
        panic!()
    };
    assert_eq!(
        (clip.range, features, to.as_str()),
        (Some((0, 10)), Some(Space::Positions), "w.csv")
    );
    let Statement::Explain {
        analyze: true,
        query,
    } = one("EXPLAIN ANALYZE MATCH 'take.bvh'[0:60] USING SCAN")
    else {
        panic!()
    };
    assert_eq!(query.clip.source, Source::File("take.bvh".into()));
    assert_eq!(query.plan, Some(Plan::Scan));
    let Statement::Match(m) =
        one("match x[0:9] with LCSS(epsilon = 5, window = 3) weights only (legs = 1)")
    else {
        panic!()
    };
    assert_eq!(
        m.measure,
        Some(Measure::Lcss(Some(Window::Frames(3)), Some(5.0)))
    );
    assert!(m.weights.unwrap().only);
    let script = parse_script("SHOW MOTIONS;; DESCRIBE a; -- trailing comment\n").unwrap();
    assert_eq!(script.len(), 2);
}

#[test]
fn edit_statements_parse_clause_by_clause() {
    let Statement::Edit(e) = one(
        "EDIT walk_02[120:240] SET smooth(arms, sigma = 3), displace(\"LeftArm.Z*\", legs, keys = (130: 10, 180: -5)) \
         REPLICATE TO $last[1, 3, 4] STRENGTH BY SIMILARITY",
    ) else {
        panic!()
    };
    assert_eq!(e.clip.range, Some((120, 240)));
    assert_eq!(e.ops.len(), 2);
    assert_eq!(e.ops[0].kind, OpKind::Smooth(3.0));
    assert_eq!(e.ops[0].targets, vec![Name::new("arms")]);
    assert_eq!(
        e.ops[1].kind,
        OpKind::Displace(vec![(130.0, 10.0), (180.0, -5.0)])
    );
    assert_eq!(e.ops[1].targets.len(), 2);
    let r = e.replicate.unwrap();
    assert_eq!((r.set, r.picks), (ResultSet::Last, Some(vec![1, 3, 4])));
    assert!(e.by_similarity);
    let Statement::Edit(e) = one(
        "edit $2[1] set timewarp(keys = (10: 12)), blend(head, clip = nod[0:30], weight = (0: 0, 15: 1)), \
         effort(arms, bands = (1, 1.5), timing = 0.9), exaggerate(amount = 1.2), filter(lowpass = 6), \
         waveshape(arms, curve = (-1: -1, 1: 1))",
    ) else {
        panic!()
    };
    assert_eq!(e.clip.source, Source::Result(ResultSet::Number(2), 1));
    assert_eq!(e.ops[0].kind, OpKind::TimeKeys(vec![(10.0, 12.0)]));
    assert!(
        matches!(&e.ops[1].kind, OpKind::Blend { weight: Some(BlendWeight::Keys(k)), .. } if k.len() == 2)
    );
    assert_eq!(
        e.ops[2].kind,
        OpKind::Effort {
            bands: vec![1.0, 1.5],
            timing: Some(0.9)
        }
    );
    assert!(e.ops[3].targets.is_empty());
    assert_eq!(e.ops[4].kind, OpKind::LowPass(6.0));
    let Statement::Render(r) =
        one("RENDER $last TO 'm.png' FRAMES 6 CHANNELS legs, \"LeftArm.Z*\"")
    else {
        panic!()
    };
    assert_eq!(r.what, RenderSource::Result(ResultSet::Last));
    assert_eq!((r.to.as_deref(), r.frames), (Some("m.png"), Some(6)));
    assert_eq!(r.channels.unwrap().len(), 2);
    let Statement::Render(r) = one("render walk[0:30]") else {
        panic!()
    };
    assert!(matches!(r.what, RenderSource::Clip(_)));
    let Statement::Render(r) = one("RENDER $2[1] TO 'x.svg'") else {
        panic!()
    };
    assert!(matches!(
        r.what,
        RenderSource::Clip(Clip {
            source: Source::Result(ResultSet::Number(2), 1),
            ..
        })
    ));
    let Statement::Render(r) = one("RENDER EDIT 3") else {
        panic!()
    };
    assert_eq!(r.what, RenderSource::Edit(Some(3)));
    assert_eq!(one("HISTORY"), Statement::History);
    assert_eq!(one("undo;"), Statement::Undo);
}

/// Each input of `golden/errors.input` must fail with exactly the message in
/// `golden/errors.expected`. `MOCAPDB_BLESS=1` rewrites the expected file.
#[test]
fn golden_error_messages() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden");
    let input = std::fs::read_to_string(dir.join("errors.input")).unwrap();
    let mut got = String::new();
    for case in input.trim_end().split("\n---\n") {
        let err = parse_script(case).expect_err(case);
        got.push_str(&format!(
            "=== {}\n{}\n\n",
            case.replace('\n', "\\n"),
            err.render(case)
        ));
    }
    let path = dir.join("errors.expected");
    if std::env::var("MOCAPDB_BLESS").is_ok() {
        std::fs::write(&path, &got).unwrap();
    }
    let want = std::fs::read_to_string(&path).unwrap_or_default();
    if got != want {
        let (g, w): (Vec<_>, Vec<_>) = (got.lines().collect(), want.lines().collect());
        let first = g
            .iter()
            .zip(&w)
            .position(|(a, b)| a != b)
            .unwrap_or(g.len().min(w.len()));
        panic!(
            "error messages changed at line {} (MOCAPDB_BLESS=1 to accept):\n got: {:?}\nwant: {:?}",
            first + 1,
            g.get(first),
            w.get(first)
        );
    }
}

fn name() -> impl Strategy<Value = Name> {
    prop_oneof![
        "[a-z_][a-z0-9_]{0,8}".prop_map(Name::new),
        "[ -~]{1,10}".prop_map(Name::new),
        Just(Name::new("limit")),
        Just(Name::new("walk \"02\"")),
    ]
}

fn num() -> impl Strategy<Value = f64> {
    prop_oneof![
        (0u32..1000).prop_map(f64::from),
        (0.0f64..1e6),
        Just(1e-7),
        Just(0.1)
    ]
}

fn clip() -> impl Strategy<Value = Clip> {
    let source = prop_oneof![
        name().prop_map(Source::Motion),
        "[ -~]{1,12}".prop_map(Source::File),
    ];
    let range = prop::option::of((0u64..10_000, 1u64..500).prop_map(|(a, l)| (a, a + l)));
    (source, range).prop_map(|(source, range)| Clip {
        source,
        range,
        span: Span::default(),
    })
}

fn window() -> impl Strategy<Value = Window> {
    prop_oneof![
        (0u64..100).prop_map(Window::Frames),
        num().prop_map(Window::Percent)
    ]
}

fn weights() -> impl Strategy<Value = Weights> {
    (any::<bool>(), prop::collection::vec((name(), num()), 1..4))
        .prop_map(|(only, entries)| Weights { only, entries })
}

fn query() -> impl Strategy<Value = Match> {
    let measure = prop_oneof![
        Just(Measure::Euclid),
        prop::option::of(window()).prop_map(Measure::Dtw),
        (prop::option::of(window()), prop::option::of(num()))
            .prop_map(|(w, e)| Measure::Lcss(w, e)),
    ];
    let exclude = prop_oneof![
        (name(), num()).prop_map(|(area, within)| Exclude::Area { area, within }),
        (clip(), prop::option::of(weights()), num())
            .prop_filter("a clip with a range", |(c, _, _)| c.range.is_some()
                || !matches!(c.source, Source::Motion(_)))
            .prop_map(|(clip, weights, within)| Exclude::Clip {
                clip,
                weights,
                within
            }),
    ];
    let scope = prop::collection::vec(
        prop_oneof![
            name().prop_map(Scope::Name),
            "[ -~]{1,8}".prop_map(Scope::Glob),
            "[ -~]{1,8}".prop_map(Scope::Tag)
        ],
        1..4,
    );
    let not_in = prop::option::of(scope.clone());
    (
        clip(),
        prop::option::of(prop_oneof![
            Just(Space::Angles),
            Just(Space::Rotations),
            Just(Space::Positions)
        ]),
        prop::option::of(measure),
        prop::option::of(weights()),
        prop::collection::vec(exclude, 0..3),
        (
            prop::option::of(prop_oneof![
                (0u32..=100).prop_map(f64::from),
                (0.0f64..100.0),
                Just(0.1)
            ]),
            prop::option::of(num()),
            prop::option::of(scope),
            not_in,
            any::<bool>(),
        ),
        (
            prop::option::of(1u64..100),
            prop::option::of(1u64..9),
            prop::option::of(prop_oneof![Just(Plan::Index), Just(Plan::Scan)]),
        ),
    )
        .prop_map(
            |(
                clip,
                space,
                measure,
                weights,
                excludes,
                (stretch, within, scope, not_in, other_motions),
                (limit, cluster, plan),
            )| Match {
                clip,
                space,
                measure,
                weights,
                excludes,
                stretch,
                within,
                within_close: within.is_some() && other_motions,
                other_motions: other_motions && scope.is_none(),
                scope,
                not_in,
                limit,
                cluster,
                plan,
            },
        )
}

fn signed() -> impl Strategy<Value = f64> {
    prop_oneof![num(), num().prop_map(|v| -v)]
}

fn keys() -> impl Strategy<Value = Keys> {
    prop::collection::vec((signed(), signed()), 1..4)
}

fn edit() -> impl Strategy<Value = Edit> {
    let kind = prop_oneof![
        num().prop_map(OpKind::Smooth),
        (1u64..50).prop_map(OpKind::Median),
        (1u64..50).prop_map(OpKind::Average),
        num().prop_map(OpKind::LowPass),
        signed().prop_map(OpKind::Gain),
        signed().prop_map(OpKind::Cubic),
        keys().prop_map(OpKind::Curve),
        keys().prop_map(OpKind::Displace),
        num().prop_map(OpKind::TimeScale),
        keys().prop_map(OpKind::TimeKeys),
        (
            clip(),
            prop::option::of(prop_oneof![
                num().prop_map(BlendWeight::Constant),
                keys().prop_map(BlendWeight::Keys)
            ])
        )
            .prop_map(|(clip, weight)| OpKind::Blend { clip, weight }),
        (
            prop::collection::vec(signed(), 1..5),
            prop::option::of(num())
        )
            .prop_map(|(bands, timing)| OpKind::Effort { bands, timing }),
        signed().prop_map(OpKind::Exaggerate),
    ];
    let op = (kind, prop::collection::vec(name(), 0..3)).prop_map(|(kind, targets)| {
        let timewarp = matches!(kind, OpKind::TimeScale(_) | OpKind::TimeKeys(_));
        EditOp {
            kind,
            targets: if timewarp { Vec::new() } else { targets },
            span: Span::default(),
        }
    });
    let set = prop_oneof![
        Just(ResultSet::Last),
        (1u64..20).prop_map(ResultSet::Number)
    ];
    let replicate =
        (set, prop::option::of(prop::collection::vec(1u64..30, 1..4))).prop_map(|(set, picks)| {
            Replicate {
                set,
                picks,
                span: Span::default(),
            }
        });
    (
        clip(),
        prop::collection::vec(op, 1..4),
        prop::option::of(replicate),
        any::<bool>(),
    )
        .prop_map(|(clip, ops, replicate, by_similarity)| Edit {
            clip,
            ops,
            replicate,
            by_similarity,
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(
        std::env::var("MOCAPDB_PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(500)
    ))]

    /// Printing a tree and parsing the text gives the same tree.
    #[test]
    fn print_then_parse_is_the_identity(m in query(), explain in 0u8..3) {
        let s = match explain {
            0 => Statement::Match(m),
            k => Statement::Explain { analyze: k == 2, query: m },
        };
        let text = s.to_string();
        let back = parse_statement(&text).map_err(|e| TestCaseError::fail(e.render(&text)))?;
        prop_assert_eq!(back, s, "{}", text);
    }

    /// The same for edits: every operation and parameter form.
    #[test]
    fn print_then_parse_is_the_identity_for_edits(e in edit()) {
        let s = Statement::Edit(e);
        let text = s.to_string();
        let back = parse_statement(&text).map_err(|e| TestCaseError::fail(e.render(&text)))?;
        prop_assert_eq!(back, s, "{}", text);
    }

    /// The same for RENDER.
    #[test]
    fn print_then_parse_is_the_identity_for_renders(
        what in prop_oneof![
            prop_oneof![Just(ResultSet::Last), (1u64..20).prop_map(ResultSet::Number)].prop_map(RenderSource::Result),
            clip().prop_map(RenderSource::Clip),
            prop::option::of(1u64..50).prop_map(RenderSource::Edit),
        ],
        to in prop::option::of("[ -~]{1,12}"),
        frames in prop::option::of(1u64..25),
        channels in prop::option::of(prop::collection::vec(name(), 1..3)),
    ) {
        let s = Statement::Render(Render { what, to, frames, channels });
        let text = s.to_string();
        let back = parse_statement(&text).map_err(|e| TestCaseError::fail(e.render(&text)))?;
        prop_assert_eq!(back, s, "{}", text);
    }

    /// Any input gives a tree or an error, never a panic, and an error's span lies in the text.
    #[test]
    fn any_input_parses_or_fails_cleanly(src in "[ -~\n]{0,80}") {
        if let Err(e) = parse_script(&src) {
            prop_assert!(e.span.start <= src.len() && e.span.end <= src.len());
            let _ = e.render(&src);
        }
    }
}
