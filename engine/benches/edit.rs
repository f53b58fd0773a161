//! Replicated editing: `cargo bench -p mocapdb --bench edit`.
//!
//! 1. **Replication**: a chained edit (`smooth(arms)`, `displace(legs)`, `waveshape(arms)`)
//!    on a 90-frame clip, replicated onto its best 10 and 100 matches (DTW 10%, rotations) in a
//!    file database of synthetic takes. Prints the median time of the whole `EDIT` (load,
//!    alignment paths, the edits, features and MBRs of the changed motions, one commit) and of
//!    its compute part alone, and the `UNDO` that follows each run.
//! 2. **Index update vs database size**: the same one-motion edit in databases of 10, 40 and
//!    160 takes; the update is per motion, so its cost should stay flat (ratios printed).
//!
//! Knobs: `MOCAPDB_BENCH_RUNS` (repetitions per figure, default 5), `MOCAPDB_BENCH_TAKES`
//! (takes in the replication database, default 40), `MOCAPDB_BENCH_SIZES` (default
//! `10,40,160`).
// A failed setup step ends the benchmark with its message: there is nothing to measure.
#![allow(clippy::expect_used)]

use mocapdb::database::MotionDb;
use mocapdb::database::history::EditRequest;
use mocapdb::edit::replicate::{Alignment, Target, replicate};
use mocapdb::edit::{Op, Step};
use mocapdb::matching::Spec;
use mocapdb::{FeatureSpace, FrameRange, synthetic};
use std::time::{Duration, Instant};

fn env_usize(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn median(mut v: Vec<Duration>) -> f64 {
    v.sort();
    v[v.len() / 2].as_secs_f64() * 1e3
}

fn database(dir: &std::path::Path, takes: usize, seconds: f64) -> MotionDb {
    let path = dir.join(format!("edit-{takes}.mocapdb"));
    let _ = std::fs::remove_file(&path);
    let db = MotionDb::create(&path).expect("create the bench database");
    let motions: Vec<_> = (0..takes)
        .map(|i| {
            synthetic::generate(&synthetic::Config {
                seconds,
                fps: 30.0,
                seed: 100 + i as u64,
                name: format!("take_{i:03}"),
                ..Default::default()
            })
            .motion
        })
        .collect();
    db.import(motions, 200_000, |_| {}).expect("import");
    db
}

fn steps() -> Vec<Step> {
    vec![
        Step {
            op: Op::Smooth(2.0),
            targets: vec!["arms".into()],
        },
        Step {
            op: Op::Displace(vec![(330.0, 6.0), (360.0, -4.0)]),
            targets: vec!["legs".into()],
        },
        Step {
            op: Op::Gain(1.2),
            targets: vec!["arms".into()],
        },
    ]
}

fn request(targets: Vec<Target>) -> EditRequest {
    EditRequest {
        motion: "take_000".into(),
        range: FrameRange {
            start: 300,
            end: 390,
        },
        steps: steps(),
        targets,
        alignment: Alignment {
            space: FeatureSpace::Rotations,
            weights: Default::default(),
            measure: Default::default(),
            maps: Default::default(),
        },
        statement: "bench".into(),
    }
}

fn main() {
    let runs = env_usize("MOCAPDB_BENCH_RUNS", 5).max(1);
    let dir = std::env::temp_dir().join(format!("mocapdb-bench-edit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let takes = env_usize("MOCAPDB_BENCH_TAKES", 40);
    let db = database(&dir, takes, 30.0);
    let spec = Spec {
        k: 100,
        ..Spec::default()
    };
    let clip = FrameRange {
        start: 300,
        end: 390,
    };
    let found = db
        .search(
            "take_000",
            clip,
            FeatureSpace::Rotations,
            &Default::default(),
            &spec,
        )
        .expect("search");
    println!(
        "replication: {takes} takes x 30 s at 30 fps ({} frames), a 90-frame clip, {} matches found, {runs} runs",
        takes * 900,
        found.matches.len()
    );
    println!(
        "| matches | motions changed | EDIT median (ms) | compute only (ms) | per match (ms) | UNDO median (ms) |"
    );
    println!("|---:|---:|---:|---:|---:|---:|");
    for k in [10usize, 100] {
        let targets: Vec<Target> = found
            .matches
            .iter()
            .take(k)
            .map(|m| Target {
                motion: m.motion.clone(),
                range: m.range,
                strength: 1.0,
            })
            .collect();
        let n = targets.len();
        let req = request(targets);
        let (mut edit, mut undo, mut compute) = (Vec::new(), Vec::new(), Vec::new());
        let mut changed = 0;
        for _ in 0..runs {
            let mut motions = db.edit_motions(&req).expect("load");
            let t = Instant::now();
            replicate(
                &mut motions,
                &req.motion,
                req.range,
                &req.targets,
                &req.steps,
                &req.alignment,
            )
            .expect("replicate");
            compute.push(t.elapsed());
            let t = Instant::now();
            let entry = db.edit(&req).expect("edit");
            edit.push(t.elapsed());
            changed = entry.motions.len();
            let t = Instant::now();
            db.undo().expect("undo");
            undo.push(t.elapsed());
        }
        let e = median(edit);
        println!(
            "| {n} | {changed} | {e:.1} | {:.1} | {:.2} | {:.1} |",
            median(compute),
            e / n.max(1) as f64,
            median(undo)
        );
    }
    drop(db);

    println!();
    println!("index update vs database size: one EDIT smooth(arms) on one 20 s take, {runs} runs");
    println!("| takes | frames | EDIT median (ms) | ratio to smallest |");
    println!("|---:|---:|---:|---:|");
    let sizes: Vec<usize> = std::env::var("MOCAPDB_BENCH_SIZES")
        .unwrap_or_else(|_| "10,40,160".into())
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    let mut first = None;
    for n in sizes {
        let db = database(&dir, n, 20.0);
        let req = EditRequest {
            steps: vec![Step {
                op: Op::Smooth(2.0),
                targets: vec!["arms".into()],
            }],
            ..request(Vec::new())
        };
        let mut times = Vec::new();
        for _ in 0..runs {
            let t = Instant::now();
            db.edit(&req).expect("edit");
            times.push(t.elapsed());
            db.undo().expect("undo");
        }
        let m = median(times);
        let base = *first.get_or_insert(m);
        println!("| {n} | {} | {m:.1} | {:.2} |", n * 600, m / base);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
