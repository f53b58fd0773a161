//! The paper's index layout against mocapdb's: `cargo bench -p mocapdb --bench layout`.
//!
//! The paper stores every channel's segment MBRs as 2-D rectangles (time x value) in one
//! R-tree, each channel at its own position on the time axis. mocapdb stores each motion's
//! MBRs as one contiguous blob in its record. For the 56 CMU takes (or generated takes when
//! `../shared` is missing), `rotations` space, m = 16, this builds both in file databases and
//! prints their size next to the raw feature bytes, the build time, and the time to read every
//! MBR back (a query's first pass touches all of them: the superblock bounds, or the paper's
//! shifted query MBRs against every position). One run, medians of 5 reads.

use mocapdb::features::{FeatureSpace, MotionFeatures};
use mocapdb::matching::segment::Segments;
use mocapdb_storage::{Database, Query, Rect};
use std::time::Instant;
mod common;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut motions = Vec::new();
    for p in common::bvh_files(&common::shared_mocap().join("bvh/cmu-daz-przestr")) {
        if let Ok(l) = mocapdb::formats::load(&p, &Default::default()) {
            motions.push(l.motion);
        }
    }
    if motions.is_empty() {
        println!("SKIPPED the CMU takes: ../shared/mocap is missing; generated takes instead");
        for seed in 0..20 {
            let cfg = mocapdb::synthetic::Config {
                seconds: 60.0,
                seed,
                ..Default::default()
            };
            motions.push(mocapdb::synthetic::generate(&cfg).motion);
        }
    }
    let m = 16;
    let segs: Vec<(Segments, usize)> = motions
        .iter()
        .map(|mo| {
            let f = MotionFeatures::compute(mo);
            let x = f.get(FeatureSpace::Rotations);
            let cols: Vec<&[f32]> = (0..x.columns().len()).map(|c| x.column(c)).collect();
            (
                Segments::of_columns(&cols, m),
                x.frame_count() * x.columns().len() * 4,
            )
        })
        .collect();
    let raw: usize = segs.iter().map(|s| s.1).sum();
    let dir = std::env::temp_dir().join(format!("mocapdb-layout-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    // The paper's layout: one rectangle per segment and channel; channel c of motion k sits at
    // time offset (k * channels + c) * span, so no two channels or motions overlap in time.
    let paper = dir.join("paper.mocapdb");
    let t = Instant::now();
    let entries = {
        let db = Database::create(&paper)?;
        let mut all = Vec::new();
        let span = segs.iter().map(|s| s.0.frames()).max().unwrap_or(0) as f32 + 1.0;
        for (k, (s, _)) in segs.iter().enumerate() {
            for c in 0..s.width() {
                let base = (k * s.width() + c) as f32 * span;
                for g in 0..s.count() {
                    let (lo, hi) = s.bounds(g, c);
                    let t0 = base + (g * m) as f32;
                    let rect = Rect::new(t0, t0 + m as f32, lo, hi)?;
                    let mut p = [0u8; 16];
                    p[..4].copy_from_slice(&(k as u32).to_le_bytes());
                    p[4..8].copy_from_slice(&(c as u32).to_le_bytes());
                    p[8..12].copy_from_slice(&(g as u32).to_le_bytes());
                    all.push((rect, p));
                }
            }
        }
        let n = all.len();
        let mut w = db.begin_write()?;
        w.rtree_bulk_load(all)?;
        w.commit()?;
        n
    };
    let paper_build = t.elapsed().as_secs_f64();
    // mocapdb's layout: one MBR blob per motion, segment-major lo then hi.
    let ours = dir.join("ours.mocapdb");
    let t = Instant::now();
    let blobs = {
        let db = Database::create(&ours)?;
        let mut w = db.begin_write()?;
        let mut ids = Vec::new();
        for (s, _) in &segs {
            let mut b = s.all_lo().to_vec();
            b.extend_from_slice(s.all_hi());
            ids.push(w.write_f32_blob(&b)?);
        }
        w.commit()?;
        ids
    };
    let ours_build = t.elapsed().as_secs_f64();
    let size = |p: &std::path::Path| std::fs::metadata(p).map(|m| m.len()).unwrap_or(0) as f64;
    let db = Database::open_read_only(&paper)?;
    let all = Rect::new(f32::MIN, f32::MAX, f32::MIN, f32::MAX)?;
    let mut paper_read = Vec::new();
    for _ in 0..5 {
        let t = Instant::now();
        let n = db.begin_read().rtree_search(&all, Query::Overlaps)?.len();
        assert_eq!(n, entries);
        paper_read.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let db2 = Database::open_read_only(&ours)?;
    let mut ours_read = Vec::new();
    for _ in 0..5 {
        let t = Instant::now();
        let r = db2.begin_read();
        let mut n = 0;
        for &b in &blobs {
            n += r.blob_f32(b)?.len() / 2;
        }
        assert_eq!(n, entries);
        ours_read.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let mb = |b: f64| b / 1048576.0;
    println!(
        "{} takes, rotations, m = {m}: {entries} channel-segment MBRs; raw feature bytes {:.1} MiB",
        motions.len(),
        mb(raw as f64)
    );
    println!("| layout | file | / raw features | build | read every MBR (median of 5) |");
    println!("|---|---:|---:|---:|---:|");
    for (name, path, build, read) in [
        (
            "paper: 2-D R-tree, channels along time",
            &paper,
            paper_build,
            median(paper_read),
        ),
        (
            "mocapdb: one MBR blob per motion",
            &ours,
            ours_build,
            median(ours_read),
        ),
    ] {
        println!(
            "| {name} | {:.1} MiB | {:.1}% | {:.0} ms | {read:.1} ms |",
            mb(size(path)),
            100.0 * size(path) / raw as f64,
            build * 1e3
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}
