//! Retrieval quality of the defaults, by the protocol of `mocapdb_tests::retrieval`: every
//! feature space with its default weights, DTW 10%, must reach the reference
//! precision@10 on the real takes (CMU and Bandai, read from `../shared/mocap`), and the
//! default space must find the synthetic generator's labelled actions. The whole table,
//! Euclid and the other weightings included, is the `retrieval` bench's (docs/design.md 9.4).

use mocapdb::features::FeatureSpace;
use mocapdb_tests::retrieval::{Quality, Setup, Take, bandai_takes, cmu_takes, evaluate};
use mocapdb_tests::{retrieval, shared_dir};

/// The reference's P@10 per space (an independent brute-force measurement, quoted in the
/// issue): CMU takes at 30 fps, and Bandai on the queries whose class has another take.
const REFERENCE: [(FeatureSpace, f64, f64); 3] = [
    (FeatureSpace::Rotations, 0.966, 0.797),
    (FeatureSpace::Positions, 0.935, 0.777),
    (FeatureSpace::Angles, 0.885, 0.592),
];

fn report(set: &str, space: FeatureSpace, q: &Quality) {
    eprintln!(
        "{set} {}: P@10 {:.3}, multi-take classes {:.3} (best possible {:.3}), {} queries, {:.1} ms/query",
        space.name(),
        q.p10,
        q.multi.0,
        q.multi.1,
        q.queries,
        q.ms_per_query
    );
}

/// The real takes, or `None` (after saying so) when `../shared/mocap` is absent.
fn real(load: fn(&std::path::Path) -> Vec<Take>) -> Option<Vec<Take>> {
    let takes = load(&shared_dir("mocap")?);
    assert!(
        !takes.is_empty(),
        "../shared/mocap is present but none of its takes loaded"
    );
    Some(takes)
}

#[test]
fn defaults_reach_the_reference_on_cmu() {
    let Some(takes) = real(cmu_takes) else {
        return;
    };
    assert_eq!(takes.len(), 56, "the CMU takes labelled run, walk or jump");
    for (space, cmu, _) in REFERENCE {
        let q = evaluate(&takes, &Setup::defaults(space));
        report("CMU", space, &q);
        // Three clips per take, less those that do not fit in a short take (the 33-44 frame
        // takes 02_03 and 09_01-09_11 lose their 75% clip).
        assert_eq!(q.queries, 156);
        assert!(
            q.p10 >= cmu,
            "{}: CMU P@10 {:.3} below the reference {cmu}",
            space.name(),
            q.p10
        );
    }
}

#[test]
fn defaults_reach_the_reference_on_bandai() {
    let Some(takes) = real(bandai_takes) else {
        return;
    };
    assert_eq!(takes.len(), 27, "the Bandai takes");
    for (space, _, bandai) in REFERENCE {
        let q = evaluate(&takes, &Setup::defaults(space));
        report("Bandai", space, &q);
        assert_eq!(
            q.queries, 73,
            "three clips per take, less those that do not fit"
        );
        // The reference's "best possible 0.935" names the query set it scored: the queries
        // whose class has another take.
        assert!(
            (q.multi.1 - 0.935).abs() < 0.005,
            "best possible {:.3}: not the reference's query set",
            q.multi.1
        );
        assert!(
            q.multi.0 >= bandai,
            "{}: Bandai P@10 {:.3} below the reference {bandai}",
            space.name(),
            q.multi.0
        );
    }
}

#[test]
fn the_default_space_finds_the_synthetic_actions() {
    let takes = retrieval::synthetic_takes();
    // The space a search runs in when it names none.
    let space =
        mocapdb::search::Request::new("any", mocapdb::FrameRange { start: 0, end: 4 }).space;
    assert_eq!(
        space,
        FeatureSpace::Rotations,
        "the default the retrieval table chose"
    );
    let q = evaluate(&takes, &Setup::defaults(space));
    report("synthetic", space, &q);
    assert!(q.queries >= 40, "{} queries", q.queries);
    assert!(q.p10 >= 0.95, "synthetic P@10 {:.3}", q.p10);
    for (class, p) in &q.classes {
        assert!(*p >= 0.8, "synthetic {class}: P@10 {p:.3}");
    }
}

/// Cross-skeleton retrieval `ON body` (issue 20's target): 1 s clips of Bandai walks and
/// runs (dash counts as run) searched among the CMU takes only find CMU walks and runs, and
/// CMU walk and run clips find Bandai ones: P@10 averaged over the four directions x classes
/// at least 0.85, each well above its chance level (at least halfway from chance to 1).
#[test]
fn body_matches_walks_and_runs_across_skeletons() {
    let (Some(cmu), Some(bandai)) = (real(cmu_takes), real(bandai_takes)) else {
        return;
    };
    let setup = Setup::defaults(FeatureSpace::Body);
    let mut sum = 0.0;
    let mut below = Vec::new();
    let sets = [
        (&bandai, &cmu, "Bandai", "CMU"),
        (&cmu, &bandai, "CMU", "Bandai"),
    ];
    for (from, among, fname, aname) in sets {
        for class in ["walk", "run"] {
            let a = retrieval::evaluate_across(from, among, class, &setup, &retrieval::body_matrix);
            eprintln!(
                "ON body, {fname} {class} clips among {aname}: P@10 {:.3} (chance {:.3}), {} queries",
                a.p10, a.chance, a.queries
            );
            assert!(a.queries > 0, "no {fname} {class} clips");
            if a.p10 < a.chance + 0.5 * (1.0 - a.chance) {
                below.push(format!(
                    "{fname} {class}: P@10 {:.3}, chance {:.3}",
                    a.p10, a.chance
                ));
            }
            sum += a.p10;
        }
    }
    let mean = sum / 4.0;
    eprintln!("ON body across skeletons: mean P@10 {mean:.3}");
    assert!(
        below.is_empty(),
        "not well above chance: {}",
        below.join("; ")
    );
    assert!(
        mean >= 0.85,
        "mean cross-skeleton P@10 {mean:.3} below 0.85"
    );
}
