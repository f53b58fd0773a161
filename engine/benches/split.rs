//! Equal-length segments vs the paper's greedy split: `cargo bench -p mocapdb --bench split`.
//!
//! For every take of `../shared/mocap/bvh/cmu-daz-przestr` (and a generated take), in the
//! `rotations` space with default weights, both segmentations at the same segment count
//! (frames / m, m = 8, 16, 32): the total MBR area (length x value extent, summed over
//! columns; smaller is tighter, and tighter MBRs give larger lower bounds), and the time the
//! greedy split takes. One run, medians over the takes.

use mocapdb::features::{FeatureSpace, MotionFeatures, default_weights};
use mocapdb::matching::segment::greedy::{greedy_split, split_area};
use std::time::Instant;
mod common;

fn main() {
    let mut motions = Vec::new();
    for p in common::bvh_files(&common::shared_mocap().join("bvh/cmu-daz-przestr")) {
        if let Ok(l) = mocapdb::formats::load(&p, &Default::default()) {
            motions.push(l.motion);
        }
    }
    if motions.is_empty() {
        println!("SKIPPED the CMU takes: ../shared/mocap is missing; a generated take only");
    }
    motions.push(
        mocapdb::synthetic::generate(&mocapdb::synthetic::Config {
            seconds: 60.0,
            ..Default::default()
        })
        .motion,
    );
    println!("{} takes, rotations, default weights", motions.len());
    println!(
        "| m | segments | greedy area / equal area (median) | best | worst | greedy split time per 1000 frames (median) |"
    );
    println!("|---:|---:|---:|---:|---:|---:|");
    for m in [8usize, 16, 32] {
        let (mut ratios, mut times, mut segs) = (Vec::new(), Vec::new(), 0);
        for motion in &motions {
            let f = MotionFeatures::compute(motion);
            let x = f.get(FeatureSpace::Rotations);
            let w = default_weights(motion, x);
            let cols: Vec<&[f32]> = (0..x.columns().len())
                .filter(|&c| w[c] > 0.0)
                .map(|c| x.column(c))
                .collect();
            let frames = x.frame_count();
            let count = frames.div_ceil(m);
            segs += count;
            let equal: Vec<usize> = (0..count).map(|k| k * m).collect();
            let t = Instant::now();
            let greedy = greedy_split(&cols, count);
            times.push(t.elapsed().as_secs_f64() * 1e3 * 1000.0 / frames as f64);
            let a = split_area(&cols, &equal);
            if a > 0.0 {
                ratios.push(split_area(&cols, &greedy) / a);
            }
        }
        ratios.sort_by(f64::total_cmp);
        times.sort_by(f64::total_cmp);
        println!(
            "| {m} | {segs} | {:.3} | {:.3} | {:.3} | {:.2} ms |",
            ratios[ratios.len() / 2],
            ratios[0],
            ratios[ratios.len() - 1],
            times[times.len() / 2]
        );
    }
}
