//! Index plan vs scan plan: `cargo bench -p mocapdb --bench index`.
//!
//! Workloads, all in the `rotations` space with default weights:
//! - **W-real**: every BVH in `../shared/mocap`; a query searches the takes sharing its
//!   skeleton.
//! - **W-0.1M / W-1M** (and **W-10M** with `MOCAPDB_BENCH_10M=1`): copies of the real takes
//!   of the largest skeleton group, each time-warped by up to +-20%, amplitude-scaled by up to
//!   +-10% and given small noise, until the frame count is reached.
//!
//! Query mix: clips of 60-240 frames cut from random motions of the workload (their own range
//! excluded), DTW 10% band, k = 10. Each line gives median and p95 latency, the pruning rate
//! (candidate windows that never reached an exact distance), the fraction of window groups
//! (segments) the index plan had to expand (the fraction of curve data it read), and the
//! index/scan ratio of medians over the same queries in the same run. Knobs:
//! `MOCAPDB_BENCH_QUERIES` (default 50), `MOCAPDB_BENCH_SCAN_QUERIES` (scan-plan queries on the
//! big workloads, default 5), `MOCAPDB_BENCH_M` (segment lengths to compare, default `8,16,32`),
//! `MOCAPDB_BENCH_ONLY` (comma-separated workload labels to run, e.g. `W-1M`).

use mocapdb::distance::Series;
use mocapdb::features::{FeatureSpace, MotionFeatures, default_weights};
use mocapdb::formats::{BvhOptions, read_bvh};
use mocapdb::matching::index::index_top_k;
use mocapdb::matching::prepare::{query, select, series};
use mocapdb::matching::scan::scan_top_k;
use mocapdb::matching::{Band, Match, Measure, Query, Spec, Stats, Target};
use mocapdb::motion::FrameRange;
use mocapdb::segment::Segments;
use std::collections::BTreeMap;
use std::time::Instant;
mod common;

fn env_usize(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A workload: named series, all of one width.
struct Workload {
    label: String,
    names: Vec<String>,
    series: Vec<Series>,
    /// Which series a query may search (same skeleton); all of them if `None`.
    groups: Option<Vec<Vec<usize>>>,
}

impl Workload {
    fn frames(&self) -> usize {
        self.series.iter().map(Series::frames).sum()
    }
}

/// A warped, scaled, noisy copy of `s`.
fn warp(s: &Series, rng: &mut Rng) -> Series {
    let f = 0.8 + 0.4 * rng.unit();
    let a = (0.9 + 0.2 * rng.unit()) as f32;
    let (n, w) = (s.frames(), s.width);
    let len = ((n as f64 * f).round() as usize).max(2);
    let mut data = Vec::with_capacity(len * w);
    for t in 0..len {
        let x = t as f64 * (n - 1) as f64 / (len - 1) as f64;
        let (i, frac) = (x.floor() as usize, (x - x.floor()) as f32);
        let j = (i + 1).min(n - 1);
        for c in 0..w {
            let v = s.data[i * w + c] * (1.0 - frac) + s.data[j * w + c] * frac;
            let noise = (rng.unit() as f32 - 0.5) * 0.02;
            data.push(v * a + noise);
        }
    }
    Series::new(w, data)
}

fn synthetic(base: &[Series], frames: usize, label: &str) -> Workload {
    let mut rng = Rng(0x5DEE_CE66_D1CE_4E5B);
    let (mut names, mut series, mut total) = (Vec::new(), Vec::new(), 0);
    while total < frames {
        let k = series.len();
        let s = warp(&base[k % base.len()], &mut rng);
        total += s.frames();
        names.push(format!("copy{k:06}"));
        series.push(s);
    }
    Workload {
        label: label.to_string(),
        names,
        series,
        groups: None,
    }
}

/// One query of the mix: a clip of `series[motion]`.
struct Clip {
    motion: usize,
    range: FrameRange,
    query: Query,
}

fn clips(w: &Workload, count: usize) -> Vec<Clip> {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let mut out = Vec::new();
    while out.len() < count {
        let motion = (rng.next() % w.series.len() as u64) as usize;
        let s = &w.series[motion];
        let len = 60 + (rng.next() % 181) as usize;
        if s.frames() < len + 10 {
            continue;
        }
        let start = (rng.next() % (s.frames() - len) as u64) as usize;
        out.push(Clip {
            motion,
            range: FrameRange {
                start,
                end: start + len,
            },
            query: Query {
                series: Series::new(s.width, s.window(start, len).data.to_vec()),
                weight_sum: s.width as f64,
            },
        });
    }
    out
}

fn targets<'a>(w: &'a Workload, c: &Clip) -> Vec<Target<'a>> {
    let scope: Vec<usize> = match &w.groups {
        Some(g) => g
            .iter()
            .find(|g| g.contains(&c.motion))
            .cloned()
            .unwrap_or_default(),
        None => (0..w.series.len()).collect(),
    };
    scope
        .into_iter()
        .map(|i| Target {
            name: &w.names[i],
            series: &w.series[i],
            exclude: (i == c.motion).then_some(c.range),
        })
        .collect()
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn p95(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[(v.len() * 95 / 100).min(v.len() - 1)]
}

fn same(a: &[Match], b: &[Match]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| (x.target, x.start, x.len) == (y.target, y.start, y.len))
}

/// Runs the index plan for every clip (and the scan plan for the first `scan_n`) in a pool of
/// `threads`, and prints one line.
fn measure(
    w: &Workload,
    segs: &[Segments],
    clips: &[Clip],
    spec: &Spec,
    what: &str,
    threads: usize,
    scan_n: usize,
) {
    let Ok(pool) = rayon::ThreadPoolBuilder::new().num_threads(threads).build() else {
        return;
    };
    let (mut it, mut st, mut pruned, mut expanded) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut ratios = Vec::new();
    let mut mismatches = 0;
    pool.install(|| {
        for (k, c) in clips.iter().enumerate() {
            let t = targets(w, c);
            let s: Vec<&Segments> = t
                .iter()
                .map(|t| {
                    let i = w.names.iter().position(|n| n == t.name).unwrap_or(0);
                    &segs[i]
                })
                .collect();
            let clock = Instant::now();
            let (found, stats): (Vec<Match>, Stats) = index_top_k(&c.query, &t, &s, spec);
            let ti = clock.elapsed().as_secs_f64() * 1e3;
            it.push(ti);
            pruned.push(stats.pruned());
            expanded.push(stats.expanded as f64 / stats.groups.max(1) as f64);
            if k < scan_n {
                let clock = Instant::now();
                let (want, _) = scan_top_k(&c.query, &t, spec);
                let ts = clock.elapsed().as_secs_f64() * 1e3;
                st.push(ts);
                ratios.push(ts / ti);
                mismatches += usize::from(!same(&found, &want));
            }
        }
    });
    let scan = if st.is_empty() {
        String::new()
    } else {
        format!(
            "; scan median {:.1} ms over {} queries, index/scan speed-up median {:.1}x{}",
            median(&mut st),
            st.len(),
            median(&mut ratios),
            if mismatches == 0 {
                String::new()
            } else {
                format!(" ({mismatches} ANSWERS DIFFER)")
            }
        )
    };
    println!(
        "  {what:<22} {threads} thr: index median {:7.1} ms, p95 {:7.1} ms; pruned median {:.2}% (min {:.2}%); groups expanded median {:.2}%{scan}",
        median(&mut it.clone()),
        p95(&mut it),
        median(&mut pruned.clone()) * 100.0,
        pruned.iter().cloned().fold(1.0, f64::min) * 100.0,
        median(&mut expanded) * 100.0,
    );
}

fn segments(w: &Workload, m: usize) -> (Vec<Segments>, f64) {
    let clock = Instant::now();
    let s: Vec<Segments> = w.series.iter().map(|s| Segments::of_series(s, m)).collect();
    for seg in &s {
        seg.wide_hulls();
    }
    (s, clock.elapsed().as_secs_f64())
}

fn report(w: &Workload, queries: usize, scan_n: usize, ms: &[usize]) {
    if std::env::var("MOCAPDB_BENCH_ONLY").is_ok_and(|o| !o.split(',').any(|o| o == w.label)) {
        return;
    }
    let frames = w.frames();
    let width = w.series.first().map_or(0, |s| s.width);
    println!(
        "{}: {} motions, {frames} frames x {width} columns ({:.0} MB of curves)",
        w.label,
        w.series.len(),
        (frames * width * 4) as f64 / 1e6
    );
    let cs = clips(w, queries);
    let dtw = Spec {
        measure: Measure::Dtw(Band::Percent(10.0)),
        ..Spec::default()
    };
    for &m in ms {
        let (segs, secs) = segments(w, m);
        println!(
            "  m = {m}: segments built at {:.0} frames/s; MBRs {:.1}% of the curve bytes",
            frames as f64 / secs.max(1e-9),
            200.0 / m as f64
        );
        for threads in [1, 2] {
            measure(
                w,
                &segs,
                &cs,
                &dtw,
                &format!("DTW 10% m={m}"),
                threads,
                if threads == 2 { scan_n } else { 0 },
            );
        }
    }
}

fn main() {
    let queries = env_usize("MOCAPDB_BENCH_QUERIES", 50);
    let scan_n = env_usize("MOCAPDB_BENCH_SCAN_QUERIES", 5);
    let ms: Vec<usize> = std::env::var("MOCAPDB_BENCH_M")
        .unwrap_or_else(|_| "8,16,32".into())
        .split(',')
        .filter_map(|v| v.trim().parse().ok())
        .collect();
    let paths = common::bvh_files(&common::shared_mocap());
    if paths.is_empty() {
        println!("../shared/mocap not found: nothing to measure");
        return;
    }
    // Group the real takes by skeleton (joint names), rotations space, default weights.
    let mut groups: BTreeMap<Vec<String>, Vec<(String, Series)>> = BTreeMap::new();
    for p in &paths {
        let Ok(b) = read_bvh(p, BvhOptions::default()) else {
            continue;
        };
        let f = MotionFeatures::compute(&b.motion);
        let m = f.get(FeatureSpace::Rotations);
        let Ok(sel) = select(m, &default_weights(&b.motion, m)) else {
            continue;
        };
        let Some(s) = series(m, &sel) else { continue };
        let key = b
            .motion
            .skeleton()
            .joints()
            .iter()
            .map(|j| j.name.clone())
            .collect();
        groups
            .entry(key)
            .or_default()
            .push((b.motion.name().to_string(), s));
    }
    let _ = query; // the real clips are cut from the series directly
    let mut real = Workload {
        label: "W-real".into(),
        names: Vec::new(),
        series: Vec::new(),
        groups: Some(Vec::new()),
    };
    for g in groups.values() {
        let ids: Vec<usize> = (real.series.len()..real.series.len() + g.len()).collect();
        for (n, s) in g {
            real.names.push(n.clone());
            real.series.push(s.clone());
        }
        if let Some(gs) = real.groups.as_mut() {
            gs.push(ids);
        }
    }
    report(&real, queries, queries, &ms);
    let Some(base) = groups
        .values()
        .max_by_key(|g| g.iter().map(|(_, s)| s.frames()).sum::<usize>())
    else {
        return;
    };
    let base: Vec<Series> = base.iter().map(|(_, s)| s.clone()).collect();
    for (frames, label) in [(100_000, "W-0.1M"), (1_000_000, "W-1M")] {
        report(&synthetic(&base, frames, label), queries, scan_n, &ms);
    }
    if std::env::var("MOCAPDB_BENCH_10M").is_ok() {
        report(
            &synthetic(&base, 10_000_000, "W-10M"),
            queries,
            scan_n,
            &[16],
        );
    }
}
