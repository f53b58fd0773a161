//! Retrieval quality: `cargo bench -p mocapdb-tests --bench retrieval`.
//!
//! Prints the precision@10 table of docs/design.md 9.4 for every feature space and measure,
//! by the protocol of `mocapdb_tests::retrieval` (the independent measurement). A
//! fourth row per data set adds the rotations' velocity columns at weight 0.01, and a fifth
//! gives `rotations` uniform weights (`WEIGHTS (hands = 1)`), the reference's weighting.
//! Knobs: `MOCAPDB_BENCH_SETS` (`synthetic,cmu,bandai`, default all), `MOCAPDB_BENCH_WEIGHTS`
//! (extra WEIGHTS entries, e.g. `hands=0.5`), `MOCAPDB_BENCH_VEL_WEIGHT`,
//! `MOCAPDB_BENCH_CLIP=start` (clips start at 25/50/75%). The `retrieval` test checks the
//! defaults' rows against the reference in every `cargo test`.

use mocapdb::features::FeatureSpace;
use mocapdb::matching::Measure;
use mocapdb_tests::retrieval::{Setup, Take, bandai_takes, cmu_takes, evaluate, synthetic_takes};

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
}
