//! Scores across feature spaces: each space's close score (`FeatureSpace::close_score`) still
//! describes close matches of the shared CMU walks, LCSS's default epsilon spreads their
//! scores, and the result says what its scores are.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb::FeatureSpace;
use mocapdb::database::MotionDb;
use mocapdb::execute::Output;
use mocapdb::formats::{self, LoadOptions};
use mocapdb::search::SearchResult;

fn result(db: &MotionDb, statement: &str) -> SearchResult {
    match db.execute_text(statement).unwrap().pop() {
        Some(Output::Matches { result, .. }) => result,
        other => panic!("{statement}: {other:?}"),
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn close_scores_describe_close_matches_in_every_space() {
    let Some(mocap) = mocapdb_tests::shared_dir("mocap") else {
        return;
    };
    let files: Vec<_> = mocapdb_tests::files_with_ext(&mocap.join("bvh/cmu-daz-przestr"), "bvh")
        .into_iter()
        .filter(|p| {
            let n = p.file_name().unwrap().to_string_lossy().into_owned();
            n.starts_with("07_") || n.starts_with("08_")
        })
        .collect();
    let db = MotionDb::in_memory().unwrap();
    let all = formats::load_all(&files, &LoadOptions::default()).unwrap();
    db.insert_all(&all.into_iter().map(|l| l.motion).collect::<Vec<_>>())
        .unwrap();
    for space in FeatureSpace::ALL {
        let r = result(
            &db,
            &format!("MATCH \"07_01\"[100:220] ON {} LIMIT 5", space.name()),
        );
        let top = median(r.matches.iter().map(|m| m.score).collect());
        let ratio = top / space.close_score();
        assert!(
            (0.5..=2.0).contains(&ratio),
            "{space}: the 5 best score {top:.4} (median), {ratio:.2} x the close score"
        );
        assert!(r.score_unit().contains(space.unit()), "{}", r.score_unit());
    }
    // WITHIN k CLOSE means the same in every space: the walks the 07_01 clip finds within
    // 2 close scores are about as many in each.
    let counts: Vec<usize> = FeatureSpace::ALL
        .iter()
        .map(|space| {
            result(
                &db,
                &format!(
                    "MATCH \"07_01\"[100:220] ON {} WITHIN 2 CLOSE LIMIT 100",
                    space.name()
                ),
            )
            .matches
            .len()
        })
        .collect();
    let (lo, hi) = (*counts.iter().min().unwrap(), *counts.iter().max().unwrap());
    assert!(
        lo >= 5 && hi <= 4 * lo,
        "matches within 2 close scores: {counts:?}"
    );
    // LCSS without epsilon takes the space's default: the best matches are other walks,
    // most of their frames matched, and the scores spread.
    let r = result(
        &db,
        "MATCH \"07_01\"[100:220] WITH lcss(window = 10%) LIMIT 5",
    );
    assert_eq!(
        r.measure,
        mocapdb::matching::Measure::Lcss(
            mocapdb::matching::Band::Percent(10.0),
            FeatureSpace::Rotations.lcss_epsilon()
        )
    );
    assert!(r.score_unit().starts_with("the share of the clip's frames"));
    let scores: Vec<f64> = r.matches.iter().map(|m| m.score).collect();
    assert!(scores[0] < 0.5 && scores[4] > 0.0, "{scores:?}");
    assert!(
        r.matches.iter().all(|m| m.motion.starts_with("07_")),
        "{:?}",
        r.matches
    );
}
