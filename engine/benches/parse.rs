//! BVH parse throughput: `cargo bench -p mocapdb --bench parse [-- DIR]`.
//!
//! Reads every `.bvh` under DIR (default `../shared/mocap` beside the repository) into
//! memory, then parses all of them once per round on one thread, for several rounds, and
//! prints the median and best round as MB/s of BVH text. Falls back to generated takes, and
//! says so, when the folder is absent.

use mocapdb::formats::{BvhOptions, parse_bvh};
use mocapdb::synthetic;
mod common;

use std::path::PathBuf;
use std::time::Instant;

fn main() {
    let arg = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let dir = arg.map(PathBuf::from).unwrap_or_else(common::shared_mocap);
    let paths = common::bvh_files(&dir);
    let inputs: Vec<(String, Vec<u8>)> = if paths.is_empty() {
        println!(
            "{} has no BVH files: benchmarking 4 generated 60 s takes instead",
            dir.display()
        );
        (0..4)
            .map(|seed| {
                let take = synthetic::generate(&synthetic::Config {
                    seed,
                    ..Default::default()
                });
                (
                    format!("synthetic-{seed}"),
                    mocapdb::formats::to_bvh_string(&take.motion).into_bytes(),
                )
            })
            .collect()
    } else {
        paths
            .iter()
            .filter_map(|p| std::fs::read(p).ok().map(|b| (p.display().to_string(), b)))
            .collect()
    };
    let total: usize = inputs.iter().map(|(_, b)| b.len()).sum();
    let rounds = 9;
    let mut times = Vec::with_capacity(rounds);
    let mut frames = 0;
    for _ in 0..rounds {
        let t = Instant::now();
        frames = 0;
        for (name, bytes) in &inputs {
            match parse_bvh(bytes, "bench", name, BvhOptions::default()) {
                Ok(b) => frames += b.motion.frame_count(),
                Err(e) => eprintln!("{e}"),
            }
        }
        times.push(t.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    let mb = total as f64 / 1e6;
    println!(
        "BVH parse: {} files, {:.1} MB, {} frames; {} rounds on one thread",
        inputs.len(),
        mb,
        frames,
        rounds
    );
    println!(
        "  median {:.1} MB/s ({:.1} ms per round), best {:.1} MB/s",
        mb / times[rounds / 2],
        times[rounds / 2] * 1e3,
        mb / times[0]
    );
}
