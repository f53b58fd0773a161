//! `mocapdb demo`: the main job on generated data.
//!
//! What it shows grows with the engine. Today: a labelled synthetic take is generated, written
//! as BVH, read back (checking the round trip and timing the parse), and its body model,
//! groups and feature spaces are reported next to the ground-truth labels.

use super::CliError;
use mocapdb::formats::{self, BvhOptions};
use mocapdb::synthetic::{self, Action};
use mocapdb::{BodyParts, FeatureSpace, MotionFeatures, default_weights};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub fn run(seconds: f64, seed: u64, keep: Option<&Path>) -> Result<(), CliError> {
    if !(seconds.is_finite() && seconds > 0.0 && seconds <= 3600.0) {
        return Err(CliError::Message(format!(
            "--seconds must be in (0, 3600], got {seconds}"
        )));
    }
    let dir = match keep {
        Some(d) => {
            std::fs::create_dir_all(d)
                .map_err(|e| CliError::Message(format!("{}: {e}", d.display())))?;
            d.to_path_buf()
        }
        None => std::env::temp_dir().join(format!("mocapdb-demo-{}", std::process::id())),
    };
    std::fs::create_dir_all(&dir)
        .map_err(|e| CliError::Message(format!("{}: {e}", dir.display())))?;
    let result = demo_in(&dir, seconds, seed);
    if keep.is_none() {
        let _ = std::fs::remove_dir_all(&dir);
    }
    result
}

fn demo_in(dir: &Path, seconds: f64, seed: u64) -> Result<(), CliError> {
    println!("mocapdb demo: a {seconds} s synthetic take (seed {seed})\n");
    let t = Instant::now();
    let take = synthetic::generate(&synthetic::Config {
        seconds,
        seed,
        name: "demo".into(),
        ..Default::default()
    });
    let path: PathBuf = dir.join("demo.bvh");
    formats::write_bvh(&take.motion, &path)?;
    let gen_ms = t.elapsed().as_secs_f64() * 1e3;
    let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    println!(
        "generated   {} frames x {} channels at {} fps -> {} ({:.1} MB) in {gen_ms:.0} ms",
        take.motion.frame_count(),
        take.motion.skeleton().channel_count(),
        take.motion.fps(),
        path.display(),
        bytes as f64 / 1e6
    );
    let t = Instant::now();
    let back = formats::read_bvh(&path, BvhOptions::default())?;
    let secs = t.elapsed().as_secs_f64();
    println!(
        "parsed      in {:.1} ms ({:.0} MB/s)",
        secs * 1e3,
        bytes as f64 / 1e6 / secs.max(1e-9)
    );
    let max_diff = take
        .motion
        .curves()
        .iter()
        .zip(back.motion.curves())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    let same_shape = back.motion.skeleton() == take.motion.skeleton()
        && back.motion.frame_time() == take.motion.frame_time();
    println!(
        "round trip  hierarchy and frame time {}, largest value difference {max_diff:e}",
        if same_shape { "identical" } else { "DIFFERENT" }
    );
    let mut per_action: BTreeMap<Action, (usize, usize)> = BTreeMap::new();
    for l in &take.labels {
        let e = per_action.entry(l.action).or_default();
        e.0 += 1;
        e.1 += l.end - l.start;
    }
    println!(
        "\nground truth ({} labelled instances; ranges are half-open [start, end))",
        take.labels.len()
    );
    for (a, (n, frames)) in &per_action {
        println!(
            "  {:<6} {n:>3} instances, {:>6.1} s",
            a.name(),
            *frames as f64 / take.motion.fps()
        );
    }
    for l in take.labels.iter().take(8) {
        println!("    {:<6} [{}:{})", l.action.name(), l.start, l.end);
    }
    if take.labels.len() > 8 {
        println!("    ... {} more", take.labels.len() - 8);
    }
    let m = &back.motion;
    let t = Instant::now();
    let features = MotionFeatures::compute(m);
    let feat_ms = t.elapsed().as_secs_f64() * 1e3;
    let s = m.skeleton();
    println!(
        "\nfeatures derived in {feat_ms:.0} ms; body root {}, height {:.1}",
        s.joint(features.body.pelvis).name,
        features.body.height
    );
    for space in FeatureSpace::ALL {
        let f = features.get(space);
        let w = default_weights(m, f);
        let on = w.iter().filter(|&&x| x > 0.0).count();
        println!(
            "  {:<9} {:>3} columns, {on} weighted by default (root and static joints are 0)",
            space.name(),
            f.columns().len()
        );
    }
    let parts = BodyParts::resolve(s);
    let legs: Vec<&str> = parts
        .group("legs")
        .unwrap_or(&[])
        .iter()
        .map(|&j| s.joint(j).name.as_str())
        .collect();
    println!("  group legs = {}", legs.join(" "));
    println!("\nnext: matching (MATCH ... WITH dtw) arrives with the matching-engine issue.");
    Ok(())
}
