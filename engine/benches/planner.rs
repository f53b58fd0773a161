//! Does the planner pick the faster plan? `cargo bench -p mocapdb --bench planner`.
//!
//! For each workload and query shape, both plans run 5 times each (warm: the first run of
//! each loads the candidates); the line shows the medians, the planner's estimate and choice,
//! the faster plan, and the regret (chosen median / best median). Workloads: one generated
//! 60 s take (1,893 frames), 20 such takes (37,860 frames), and the 56 CMU takes of
//! `../shared/mocap/bvh/cmu-daz-przestr` when present. Knob: `MOCAPDB_BENCH_RUNS` (default 5).

// A failed setup step ends the benchmark with its message: there is nothing to measure.
#![allow(clippy::expect_used)]

use mocapdb::database::MotionDb;
use mocapdb::search::Plan;
use mocapdb::search::Request;
use mocapdb::{FrameRange, synthetic};
use std::time::Instant;
mod common;

fn median_ms(db: &MotionDb, req: &Request, runs: usize) -> Option<f64> {
    let mut t = Vec::new();
    for _ in 0..runs {
        let c = Instant::now();
        db.run(req).ok()?;
        t.push(c.elapsed().as_secs_f64() * 1e3);
    }
    t.sort_by(f64::total_cmp);
    Some(t[t.len() / 2])
}

fn takes(n: usize) -> MotionDb {
    let db = MotionDb::in_memory().expect("database");
    for i in 0..n {
        let t = synthetic::generate(&synthetic::Config {
            seconds: 60.0,
            fps: 30.0,
            seed: 1 + i as u64,
            name: format!("take_{i:02}"),
            ..Default::default()
        });
        db.insert(&t.motion).expect("insert");
    }
    db
}

fn main() {
    let runs = std::env::var("MOCAPDB_BENCH_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(5usize)
        .max(2);
    let mut workloads: Vec<(String, MotionDb, String)> = vec![
        ("1 take".into(), takes(1), "take_00".into()),
        ("20 takes".into(), takes(20), "take_00".into()),
    ];
    let cmu = common::bvh_files(&common::shared_mocap().join("bvh/cmu-daz-przestr"));
    if cmu.is_empty() {
        println!("SKIPPED the CMU workload: ../shared/mocap is missing");
    } else {
        let db = MotionDb::in_memory().expect("database");
        for p in &cmu {
            if let Ok(l) = mocapdb::formats::load(p, &Default::default()) {
                let _ = db.insert(&l.motion);
            }
        }
        let first = db.names().expect("names").remove(0);
        workloads.push((format!("CMU {} takes", cmu.len()), db, first));
    }
    println!(
        "| workload | query | estimate index / scan | chosen | index ms | scan ms | faster | regret |"
    );
    println!("|---|---|---:|---|---:|---:|---|---:|");
    let (mut right, mut total, mut worst) = (0, 0, 1.0f64);
    for (label, db, name) in &workloads {
        let frames = db.load(name).ok().flatten().map_or(0, |m| m.frame_count());
        for (n, k, exclude, legs) in [
            (30usize, 10usize, false, false),
            (30, 3, false, false),
            (60, 10, false, false),
            (120, 10, false, false),
            (120, 10, true, true),
            (120, 3, false, true),
        ] {
            if frames < 200 + n {
                continue;
            }
            let mut req = Request::new(
                name,
                FrameRange {
                    start: 200,
                    end: 200 + n,
                },
            );
            req.spec.k = k;
            if legs {
                req.weights.only = true;
                req.weights.entries = vec![("legs".into(), 1.0)];
            }
            if exclude {
                req.exclude_areas.push(("arms".into(), 0.05));
            }
            let Ok((chosen, Some(e))) = db.choose_plan(&req) else {
                continue;
            };
            let timed = |p: Plan| {
                let mut r = req.clone();
                r.plan = p;
                median_ms(db, &r, runs)
            };
            let (Some(ti), Some(ts)) = (timed(Plan::Index), timed(Plan::Scan)) else {
                continue;
            };
            let faster = if ti <= ts { Plan::Index } else { Plan::Scan };
            let regret = if chosen == Plan::Index { ti } else { ts } / ti.min(ts);
            total += 1;
            if chosen == faster {
                right += 1;
            }
            worst = worst.max(regret);
            println!(
                "| {label} | n={n} k={k}{}{} | {:.2e} / {:.2e} | {chosen:?} | {ti:.1} | {ts:.1} | {faster:?} | {regret:.2} |",
                if legs { " legs" } else { "" },
                if exclude { " EXCLUDE arms" } else { "" },
                e.index_cost,
                e.scan_cost,
            );
        }
    }
    println!();
    println!(
        "the planner chose the faster plan in {right} of {total} cases; worst regret {worst:.2}x"
    );
}
