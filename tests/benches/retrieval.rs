//! Retrieval quality: `cargo bench -p mocapdb-tests --bench retrieval`.
//!
//! Prints the precision@10 table of docs/design.md 9.4 for every feature space and measure,
//! by the protocol of `mocapdb_tests::retrieval` (the independent measurement). A
//! fourth row per data set adds the rotations' velocity columns at weight 0.01, and a fifth
//! gives `rotations` uniform weights (`WEIGHTS (hands = 1)`), the reference's weighting.
//! Knobs: `MOCAPDB_BENCH_SETS` (`synthetic,cmu,bandai`, default all), `MOCAPDB_BENCH_WEIGHTS`
//! (extra WEIGHTS entries, e.g. `hands=0.5`), `MOCAPDB_BENCH_VEL_WEIGHT`,
//! `MOCAPDB_BENCH_CLIP=start` (clips start at 25/50/75%). The `retrieval` test checks the
//! defaults' rows against the reference in every `cargo test`. A last table measures
//! retrieval across skeletons (`body`'s bone directions, and the canonical joint positions it
//! was measured against, docs/design.md 9.11): Bandai walk/run clips among the CMU takes and
//! back; and a last one the joint positions within each data set.

use mocapdb::features::FeatureMatrix;
use mocapdb::features::FeatureSpace;
use mocapdb::matching::Measure;
use mocapdb_tests::retrieval::{
    Setup, Take, bandai_takes, body_matrix, cmu_takes, evaluate, evaluate_across,
    joint_position_matrix, synthetic_takes,
};

/// `MOCAPDB_BENCH_WEIGHTS="torso=2,hands=0.5"`: extra WEIGHTS entries on every row.
fn env_weights() -> Vec<(String, f32)> {
    std::env::var("MOCAPDB_BENCH_WEIGHTS")
        .unwrap_or_default()
        .split(',')
        .filter_map(|e| e.split_once('='))
        .filter_map(|(k, v)| Some((k.trim().to_string(), v.trim().parse().ok()?)))
        .collect()
}

/// The rows of one data set: each space with its defaults, rotations with velocity columns,
/// and rotations with uniform weights; each under DTW 10% and Euclid.
fn rows() -> Vec<(String, Setup)> {
    let vel_weight = std::env::var("MOCAPDB_BENCH_VEL_WEIGHT")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.01);
    let clip_start = std::env::var("MOCAPDB_BENCH_CLIP").is_ok_and(|v| v == "start");
    let extra = env_weights();
    let setup = |space, weights: &[(&str, f32)]| Setup {
        space,
        weights: weights
            .iter()
            .map(|(k, v)| (k.to_string(), *v))
            .chain(extra.iter().cloned())
            .collect(),
        vel_weight,
        clip_start,
        ..Setup::defaults(FeatureSpace::Rotations)
    };
    let mut bases: Vec<(String, Setup)> = FeatureSpace::ALL
        .into_iter()
        .map(|s| (s.name().to_string(), setup(Some(s), &[])))
        .collect();
    bases.push((
        format!("rotations + .vel (w {vel_weight})"),
        setup(None, &[]),
    ));
    bases.push((
        "rotations WEIGHTS (hands = 1)".into(),
        setup(Some(FeatureSpace::Rotations), &[("hands", 1.0)]),
    ));
    let mut out = Vec::new();
    for (label, base) in bases {
        out.push((format!("{label} | DTW 10%"), base.clone()));
        let euclid = Setup {
            measure: Measure::Euclid,
            ..base
        };
        out.push((format!("{label} | Euclid"), euclid));
    }
    out
}

fn main() {
    let wanted = |k: &str| {
        std::env::var("MOCAPDB_BENCH_SETS").map_or(true, |v| v.split(',').any(|v| v == k))
    };
    // `MOCAPDB_SHARED` moves it, as for the tests.
    let mocap = mocapdb_tests::shared_dir("mocap");
    let real =
        |load: fn(&std::path::Path) -> Vec<Take>| mocap.as_deref().map(load).unwrap_or_default();
    let mut sets: Vec<(&str, Vec<Take>)> = Vec::new();
    if wanted("synthetic") {
        sets.push(("synthetic (4 x 60 s)", synthetic_takes()));
    }
    if wanted("cmu") {
        sets.push(("CMU daz (56 takes)", real(cmu_takes)));
    }
    if wanted("bandai") {
        sets.push(("Bandai (27 takes)", real(bandai_takes)));
    }
    println!(
        "P@10 (all queries); P@10 on the queries whose class has another take, with the best possible there for CMU/Bandai"
    );
    println!(
        "| data | space | measure | P@10 | P@10 multi-take classes (best possible) | per class | ms/query |"
    );
    println!("|---|---|---|---:|---:|---|---:|");
    for (name, takes) in &sets {
        if takes.is_empty() {
            println!("| {name} | - | - | - | missing: ../shared/mocap not found | - |");
            continue;
        }
        for (row, setup) in rows() {
            let q = evaluate(takes, &setup);
            let cls: Vec<String> = q
                .classes
                .iter()
                .map(|(k, v)| format!("{k} {v:.2}"))
                .collect();
            // Synthetic queries are scored on labelled instances: no take-level basis.
            let multi = if q.multi.1 > 0.0 {
                format!("{:.3} ({:.3})", q.multi.0, q.multi.1)
            } else {
                "-".to_string()
            };
            println!(
                "| {name} | {row} | {:.3} | {multi} | {} | {:.1} |",
                q.p10,
                cls.join(", "),
                q.ms_per_query
            );
        }
    }
    across(&sets);
    within_directions(&sets);
}

/// Joint positions within one skeleton, beside the table's `body` (bone directions) rows.
fn within_directions(sets: &[(&str, Vec<Take>)]) {
    println!();
    println!("| data | feature | measure | P@10 | P@10 multi-take classes (best possible) |");
    println!("|---|---|---|---:|---:|");
    for (name, takes) in sets {
        if takes.is_empty() {
            continue;
        }
        let swapped: Vec<Take> = takes
            .iter()
            .map(|t| {
                let mut t = t.clone();
                t.features.body_space = joint_position_matrix(&t);
                t
            })
            .collect();
        let q = evaluate(&swapped, &Setup::defaults(FeatureSpace::Body));
        println!(
            "| {name} | canonical joint positions | DTW 10% | {:.3} | {:.3} ({:.3}) |",
            q.p10, q.multi.0, q.multi.1
        );
    }
}

/// The cross-skeleton table: each feature of the canonical body, both directions, both classes.
fn across(sets: &[(&str, Vec<Take>)]) {
    let find = |prefix: &str| {
        sets.iter()
            .find(|(n, _)| n.starts_with(prefix))
            .map(|s| &s.1)
    };
    let (Some(cmu), Some(bandai)) = (find("CMU"), find("Bandai")) else {
        return;
    };
    if cmu.is_empty() || bandai.is_empty() {
        return;
    }
    println!();
    println!(
        "Across skeletons: 1 s clips of one data set's walks and runs among the other's takes only"
    );
    println!(
        "| feature | measure | Bandai walk -> CMU | Bandai run -> CMU | CMU walk -> Bandai | CMU run -> Bandai | mean |"
    );
    println!("|---|---|---:|---:|---:|---:|---:|");
    type Feature = fn(&Take) -> FeatureMatrix;
    let features: [(&str, Feature); 2] = [
        ("body: bone directions", body_matrix),
        ("joint positions", joint_position_matrix),
    ];
    for (fname, f) in features {
        for (mname, measure) in [
            (
                "DTW 10%",
                Measure::Dtw(mocapdb::matching::Band::Percent(10.0)),
            ),
            ("Euclid", Measure::Euclid),
        ] {
            let setup = Setup {
                measure,
                weights: env_weights(),
                ..Setup::defaults(FeatureSpace::Body)
            };
            let mut cells = Vec::new();
            let mut sum = 0.0;
            for (from, among) in [(bandai, cmu), (cmu, bandai)] {
                for class in ["walk", "run"] {
                    let a = evaluate_across(from, among, class, &setup, &f);
                    cells.push(format!(
                        "{:.3} (chance {:.2}, {} q)",
                        a.p10, a.chance, a.queries
                    ));
                    sum += a.p10;
                }
            }
            println!(
                "| {fname} | {mname} | {} | {:.3} |",
                cells.join(" | "),
                sum / 4.0
            );
        }
    }
}
