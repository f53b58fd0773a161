//! Scan-plan latency on W-real: `cargo bench -p mocapdb --bench scan`.
//!
//! Every BVH in `../shared/mocap`, grouped by skeleton (identical joint names). 50 query clips
//! of 60-240 frames cut from random takes; each searches the takes that share its skeleton
//! (its own range excluded), rotations space, default weights, DTW 10%, k = 10. Prints the
//! median and p95 latency and the pruning rate (windows that never reached an exact distance).
//! This is the baseline the index plan has to beat. `RAYON_NUM_THREADS=1` for one thread.

use mocapdb::features::{FeatureSpace, MotionFeatures, default_weights};
use mocapdb::formats::{BvhOptions, read_bvh};
use mocapdb::matching::distance::Series;
use mocapdb::matching::prepare::{query, select, series};
use mocapdb::matching::scan::scan_top_k;
use mocapdb::matching::{Band, Measure, Spec, Target};
use mocapdb::model::motion::{FrameRange, Motion};
use std::collections::BTreeMap;
mod common;
use std::time::Instant;

fn main() {
    let paths = common::bvh_files(&common::shared_mocap());
    if paths.is_empty() {
        println!("../shared/mocap not found: nothing to measure");
        return;
    }
    let motions: Vec<(String, Motion, MotionFeatures)> = paths
        .iter()
        .filter_map(|p| read_bvh(p, BvhOptions::default()).ok())
        .map(|b| {
            let f = MotionFeatures::compute(&b.motion);
            (b.motion.name().to_string(), b.motion, f)
        })
        .collect();
    let mut groups: BTreeMap<Vec<String>, Vec<usize>> = BTreeMap::new();
    for (i, (_, m, _)) in motions.iter().enumerate() {
        groups
            .entry(
                m.skeleton()
                    .joints()
                    .iter()
                    .map(|j| j.name.clone())
                    .collect(),
            )
            .or_default()
            .push(i);
    }
    let frames: usize = motions.iter().map(|(_, m, _)| m.frame_count()).sum();
    for (label, stretch, queries) in [("", None, 50usize), (", STRETCH 20%", Some(20.0), 20)] {
        run(&motions, &groups, stretch, queries, label, frames);
    }
}

type Loaded = (String, Motion, MotionFeatures);

fn run(
    motions: &[Loaded],
    groups: &BTreeMap<Vec<String>, Vec<usize>>,
    stretch: Option<f64>,
    queries: usize,
    label: &str,
    frames: usize,
) {
    let mut x = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    let (mut times, mut pruned, mut windows) = (Vec::new(), Vec::new(), 0u64);
    while times.len() < queries {
        let qi = (next() % motions.len() as u64) as usize;
        let (_, qm, qf) = &motions[qi];
        let len = 60 + (next() % 181) as usize;
        if qm.frame_count() < len + 10 {
            continue;
        }
        let start = (next() % (qm.frame_count() - len) as u64) as usize;
        let matrix = qf.get(FeatureSpace::Rotations);
        let Ok(sel) = select(matrix, &default_weights(qm, matrix)) else {
            continue;
        };
        let range = FrameRange {
            start,
            end: start + len,
        };
        let Ok(q) = query(matrix, range, &sel) else {
            continue;
        };
        let group = groups
            .values()
            .find(|g| g.contains(&qi))
            .cloned()
            .unwrap_or_default();
        let owned: Vec<(usize, Series)> = group
            .iter()
            .filter_map(|&i| {
                series(motions[i].2.get(FeatureSpace::Rotations), &sel).map(|s| (i, s))
            })
            .collect();
        let targets: Vec<Target<'_>> = owned
            .iter()
            .map(|(i, s)| Target {
                name: &motions[*i].0,
                series: s.into(),
                exclude: (*i == qi).then_some(range),
            })
            .collect();
        let spec = Spec {
            measure: Measure::Dtw(Band::Percent(10.0)),
            k: 10,
            within: None,
            stretch,
        };
        let t = Instant::now();
        let (_, stats) = scan_top_k(&q, &targets, &spec);
        times.push(t.elapsed().as_secs_f64() * 1e3);
        pruned.push(stats.pruned());
        windows += stats.candidates;
    }
    times.sort_by(f64::total_cmp);
    pruned.sort_by(f64::total_cmp);
    let (med, p95) = (queries / 2, (queries * 95 / 100).min(queries - 1));
    println!(
        "W-real scan plan: {} takes, {frames} frames, {} skeleton groups; {queries} queries of 60-240 frames",
        motions.len(),
        groups.len()
    );
    println!(
        "  rotations, default weights, DTW 10%{label}, k = 10, {} thread(s) (RAYON_NUM_THREADS)",
        rayon::current_num_threads()
    );
    println!(
        "  latency median {:.1} ms, p95 {:.1} ms; pruned median {:.1}% (min {:.1}%); {:.0} candidate windows per query",
        times[med],
        times[p95],
        pruned[med] * 100.0,
        pruned[0] * 100.0,
        windows as f64 / queries as f64
    );
}
