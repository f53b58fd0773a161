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
//! excluded), DTW 10% band, k = 10. Each line gives median and p95 latency, the total over all queries, the pruning rate
//! (candidate windows that never reached an exact distance), the fraction of window groups
//! (segments) the index plan had to expand (the fraction of curve data it read), and the
//! index/scan ratio of medians over the same queries in the same run. Knobs:
//! `MOCAPDB_BENCH_QUERIES` (default 50), `MOCAPDB_BENCH_SCAN_QUERIES` (scan-plan queries on the
//! big workloads, default 5), `MOCAPDB_BENCH_M` (segment lengths to compare, default `8,16,32`),
//! `MOCAPDB_BENCH_ONLY` (comma-separated workload labels to run, e.g. `W-1M` or `ingest`),
//! `MOCAPDB_BENCH_VARIANTS` (comma-separated query kinds as printed, e.g. `DTW 10%`),
//! `MOCAPDB_BENCH_INGEST_FRAMES` (default 200,000), `MOCAPDB_BENCH_INGEST_RUNS` (default 5),
//! `MOCAPDB_BENCH_CHUNKS` (chunk lengths of the `rows per query` line, default the product's
//! `CHUNK_FRAMES`).

use mocapdb::features::{FeatureSpace, MotionFeatures, default_weights};
use mocapdb::formats::{BvhOptions, read_bvh};
use mocapdb::matching::distance::Series;
use mocapdb::matching::prepare::{select, series};
use mocapdb::matching::segment::Segments;
use mocapdb::matching::{Band, Match, Measure, Query, Spec, Stats, Target};
use mocapdb::model::motion::FrameRange;
use std::collections::BTreeMap;
use std::time::Instant;
mod common;

fn env_usize(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// A comma-separated list of numbers from `name`, or `default`.
fn env_list(name: &str, default: &str) -> Vec<usize> {
    std::env::var(name)
        .unwrap_or_else(|_| default.into())
        .split(',')
        .filter_map(|v| v.trim().parse().ok())
        .collect()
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
    /// Column subsets of the one skeleton (synthetic workloads): legs, arms.
    parts: Option<Parts>,
}

/// Columns of the legs and of the arms, as indices into the default columns.
#[derive(Clone)]
struct Parts {
    legs: Vec<usize>,
    arms: Vec<usize>,
}

/// `cols` of every series (weights 1).
fn columns_of(series: &[Series], cols: &[usize]) -> Vec<Series> {
    series
        .iter()
        .map(|s| {
            let mut data = Vec::with_capacity(s.frames() * cols.len());
            for t in 0..s.frames() {
                let row = s.row(t);
                data.extend(cols.iter().map(|&c| row[c]));
            }
            Series::new(cols.len(), data)
        })
        .collect()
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

fn synthetic(base: &[Series], parts: &Parts, frames: usize, label: &str) -> Workload {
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
        parts: Some(parts.clone()),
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

/// One line of the report: a measure and the columns it compares.
struct Variant {
    what: &'static str,
    spec: Spec,
    /// Compare only these columns (`WEIGHTS ONLY (legs = 1)`).
    columns: Option<Vec<usize>>,
    /// `EXCLUDE arms WITHIN x`: the arms' columns and `x`.
    exclude: Option<(Vec<usize>, f64)>,
}

/// The series, segments and clips one variant searches.
struct Prepared<'a> {
    w: &'a Workload,
    series: std::borrow::Cow<'a, [Series]>,
    segs: Vec<Segments>,
    clips: Vec<Clip>,
    /// Per series, its excluded columns (EXCLUDE), and the clips' own.
    exclude: Option<(Vec<Series>, Vec<Query>, f64)>,
}

fn prepare<'a>(w: &'a Workload, v: &Variant, base: &[Clip], m: usize) -> Prepared<'a> {
    let series: std::borrow::Cow<'a, [Series]> = match &v.columns {
        Some(cols) => std::borrow::Cow::Owned(columns_of(&w.series, cols)),
        None => std::borrow::Cow::Borrowed(&w.series),
    };
    let segs: Vec<Segments> = series.iter().map(|s| Segments::of_series(s, m)).collect();
    for seg in &segs {
        seg.wide_hulls();
    }
    let cut = |s: &Series, c: &Clip| Query {
        series: Series::new(
            s.width,
            s.window(c.range.start, c.range.len()).data.to_vec(),
        ),
        weight_sum: s.width as f64,
    };
    let clips = base
        .iter()
        .map(|c| Clip {
            motion: c.motion,
            range: c.range,
            query: cut(&series[c.motion], c),
        })
        .collect();
    let exclude = v.exclude.as_ref().map(|(cols, x)| {
        let arms = columns_of(&w.series, cols);
        let qs = base.iter().map(|c| cut(&arms[c.motion], c)).collect();
        (arms, qs, *x)
    });
    Prepared {
        w,
        series,
        segs,
        clips,
        exclude,
    }
}

/// Runs the index plan for every clip (and the scan plan for the first `scan_n`) in a pool of
/// `threads`, and prints one line.
fn measure(p: &Prepared<'_>, v: &Variant, threads: usize, scan_n: usize) {
    use mocapdb::matching::exclude::Exclusion;
    use mocapdb::matching::index::index_top_k_excluding;
    use mocapdb::matching::scan::scan_top_k_excluding;
    let Ok(pool) = rayon::ThreadPoolBuilder::new().num_threads(threads).build() else {
        return;
    };
    let (mut it, mut st, mut pruned, mut touched) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut ratios = Vec::new();
    let mut mismatches = 0;
    pool.install(|| {
        for (k, c) in p.clips.iter().enumerate() {
            let scope = scope(p.w, c);
            let t = whole_targets(p, c, &scope);
            let s: Vec<Option<&Segments>> = scope.iter().map(|&i| Some(&p.segs[i])).collect();
            let ex: Vec<Exclusion<'_>> = p
                .exclude
                .iter()
                .map(|(arms, qs, x)| {
                    let targets = scope.iter().map(|&i| Some((&arms[i]).into())).collect();
                    Exclusion::area(qs[k].clone(), targets, *x, None)
                })
                .collect();
            let clock = Instant::now();
            let (found, stats): (Vec<Match>, Stats) =
                index_top_k_excluding(&c.query, &t, &s, &v.spec, &ex);
            let ti = clock.elapsed().as_secs_f64() * 1e3;
            it.push(ti);
            pruned.push(stats.pruned());
            // Curve frames the plan could read: each expanded group's windows span m + L_max
            // frames; as a fraction of the scope's frames.
            let m = s.iter().flatten().next().map_or(16, |s| s.segment_frames());
            let lmax = *mocapdb::matching::lengths(
                c.query.series.frames(),
                v.spec.measure,
                v.spec.stretch,
            )
            .end();
            let frames: usize = t.iter().map(|t| t.series.frames()).sum();
            touched
                .push((stats.expanded as f64 * (m + lmax) as f64 / frames.max(1) as f64).min(1.0));
            if k < scan_n {
                let clock = Instant::now();
                let (want, _) = scan_top_k_excluding(&c.query, &t, &v.spec, &ex);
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
            " | scan median {:.0} ms ({} q), speed-up median {:.1}x{}",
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
        "  {:<24} {threads} thr: median {:7.1} ms, p95 {:7.1} ms, all {:6.0} ms | pruned median {:.2}% (min {:.2}%) | curve data read median {:.2}%{scan}",
        v.what,
        median(&mut it.clone()),
        p95(&mut it.clone()),
        it.iter().sum::<f64>(),
        median(&mut pruned.clone()) * 100.0,
        pruned.iter().cloned().fold(1.0, f64::min) * 100.0,
        median(&mut touched) * 100.0,
    );
}

/// The series of `scope` as targets of clip `c` (its own range excluded).
fn whole_targets<'a>(p: &'a Prepared<'_>, c: &Clip, scope: &[usize]) -> Vec<Target<'a>> {
    scope
        .iter()
        .map(|&i| Target {
            name: &p.w.names[i],
            series: (&p.series[i]).into(),
            exclude: (i == c.motion).then_some(c.range),
        })
        .collect()
}

/// Column-major values shared by every query's rows (the database's layout, in memory).
#[derive(Debug)]
struct Columns(std::sync::Arc<Vec<f32>>);

impl mocapdb::matching::rows::ColumnValues for Columns {
    fn len(&self) -> usize {
        self.0.len()
    }

    fn read(&self, at: usize, n: usize) -> mocapdb::Result<&[f32]> {
        self.0.read(at, n)
    }
}

/// The index plan as a database search runs it on its first query after a commit: every
/// target's values column-major, as stored, and its weighted rows built only for the chunks
/// the plan reads ([`mocapdb::matching::rows`]), afresh for every query. The line gives the
/// latency with those builds and the bytes built as a share of whole copies.
fn measure_chunked(p: &Prepared<'_>, v: &Variant, threads: usize, chunk: usize) {
    use mocapdb::matching::index::index_top_k;
    use mocapdb::matching::index::longest_read;
    use mocapdb::matching::rows::{ChunkedRows, overlap_for};
    let Ok(pool) = rayon::ThreadPoolBuilder::new().num_threads(threads).build() else {
        return;
    };
    let columns: Vec<std::sync::Arc<Vec<f32>>> = p
        .series
        .iter()
        .map(|s| {
            let (t, w) = (s.frames(), s.width);
            let mut c = vec![0.0f32; t * w];
            for (k, row) in s.data.chunks_exact(w.max(1)).enumerate() {
                for (j, &x) in row.iter().enumerate() {
                    c[j * t + k] = x;
                }
            }
            std::sync::Arc::new(c)
        })
        .collect();
    let (mut times, mut built, mut differ) = (Vec::new(), Vec::new(), 0);
    pool.install(|| {
        for c in &p.clips {
            let scope = scope(p.w, c);
            let clock = Instant::now();
            // The overlap a database search chooses for this query.
            let m = p.segs.first().map_or(16, Segments::segment_frames);
            let n = c.query.series.frames();
            let overlap = overlap_for(longest_read(n, &v.spec, m));
            let rows: Vec<ChunkedRows> = scope
                .iter()
                .filter_map(|&i| {
                    let w = p.series[i].width;
                    ChunkedRows::with_chunks(
                        Box::new(Columns(columns[i].clone())),
                        p.series[i].frames(),
                        (0..w).collect::<Vec<_>>(),
                        vec![1.0; w],
                        chunk,
                        overlap,
                    )
                })
                .collect();
            let t: Vec<Target<'_>> = scope
                .iter()
                .zip(&rows)
                .map(|(&i, r)| Target {
                    name: &p.w.names[i],
                    series: r.into(),
                    exclude: (i == c.motion).then_some(c.range),
                })
                .collect();
            let s: Vec<Option<&Segments>> = scope.iter().map(|&i| Some(&p.segs[i])).collect();
            let (found, _) = index_top_k(&c.query, &t, &s, &v.spec);
            times.push(clock.elapsed().as_secs_f64() * 1e3);
            let whole: usize = scope.iter().map(|&i| p.series[i].data.len() * 4).sum();
            let held: usize = rows.iter().map(ChunkedRows::built_bytes).sum();
            built.push(held as f64 / whole.max(1) as f64);
            let t = whole_targets(p, c, &scope);
            differ += usize::from(!same(&found, &index_top_k(&c.query, &t, &s, &v.spec).0));
        }
    });
    println!(
        "  {:<24} {threads} thr: median {:7.1} ms, p95 {:7.1} ms, all {:6.0} ms | rows built median {:.1}% (max {:.1}%) of whole copies{}",
        format!("{}, rows per query ({chunk})", v.what),
        median(&mut times.clone()),
        p95(&mut times.clone()),
        times.iter().sum::<f64>(),
        median(&mut built.clone()) * 100.0,
        built.iter().copied().fold(0.0, f64::max) * 100.0,
        if differ == 0 {
            String::new()
        } else {
            format!(" ({differ} ANSWERS DIFFER)")
        }
    );
}

/// The series a clip searches.
fn scope(w: &Workload, c: &Clip) -> Vec<usize> {
    match &w.groups {
        Some(g) => g
            .iter()
            .find(|g| g.contains(&c.motion))
            .cloned()
            .unwrap_or_default(),
        None => (0..w.series.len()).collect(),
    }
}

fn variants(w: &Workload, all: bool) -> Vec<Variant> {
    let dtw = Spec::default();
    let mut v = vec![Variant {
        what: "DTW 10%",
        spec: dtw.clone(),
        columns: None,
        exclude: None,
    }];
    if !all {
        return v;
    }
    v.push(Variant {
        what: "Euclid",
        spec: Spec {
            measure: Measure::Euclid,
            ..dtw.clone()
        },
        columns: None,
        exclude: None,
    });
    v.push(Variant {
        what: "LCSS 10%, eps 0.25",
        spec: Spec {
            measure: Measure::Lcss(Band::Percent(10.0), 0.25),
            ..dtw.clone()
        },
        columns: None,
        exclude: None,
    });
    v.push(Variant {
        what: "DTW 10% STRETCH 20%",
        spec: Spec {
            stretch: Some(20.0),
            ..dtw.clone()
        },
        columns: None,
        exclude: None,
    });
    if let Some(parts) = &w.parts {
        v.push(Variant {
            what: "DTW 10% legs only",
            spec: dtw.clone(),
            columns: Some(parts.legs.clone()),
            exclude: None,
        });
        v.push(Variant {
            what: "DTW 10% EXCLUDE arms 0.1",
            spec: dtw.clone(),
            columns: None,
            exclude: Some((parts.arms.clone(), 0.1)),
        });
    }
    v
}

fn report(w: &Workload, queries: usize, scan_n: usize, ms: &[usize], all: bool) {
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
    let base = clips(w, queries);
    for &m in ms {
        println!(
            "  m = {m}: MBRs are {:.1}% of the curve bytes",
            200.0 / m as f64
        );
        let chosen = std::env::var("MOCAPDB_BENCH_VARIANTS").ok();
        // Split on commas, so a kind whose name holds one (`LCSS 10%, eps 0.25`) is wanted
        // when all its pieces appear in a row.
        let pieces = |s: &str| {
            s.split(',')
                .map(|p| p.trim().to_string())
                .collect::<Vec<_>>()
        };
        let wanted = |v: &Variant| {
            chosen.as_deref().is_none_or(|c| {
                let want = pieces(v.what);
                pieces(c).windows(want.len()).any(|w| w == want.as_slice())
            })
        };
        let all_variants = variants(w, all && m == ms[0]);
        for v in all_variants.iter().filter(|v| wanted(v)) {
            let p = prepare(w, v, &base, m);
            // A STRETCH scan of a big workload runs for minutes per query: one is enough.
            let stretch_scan = match (v.spec.stretch, frames > 500_000) {
                (None, _) => scan_n,
                (Some(_), false) => scan_n.min(2),
                (Some(_), true) => scan_n.min(1),
            };
            // The issue asks for 1 and 2 threads per workload and measure.
            measure(&p, v, 1, 0);
            measure(&p, v, 2, stretch_scan);
            if v.what == "DTW 10%" {
                let product = mocapdb::matching::rows::CHUNK_FRAMES.to_string();
                for chunk in env_list("MOCAPDB_BENCH_CHUNKS", &product) {
                    measure_chunked(&p, v, 2, chunk);
                }
            }
        }
    }
}

/// Import rate: every shared take inserted (features, curves, MBRs, commit) into a fresh file
/// database, repeated under new names until `frames` frames, `runs` times (median and range:
/// one run on a shared machine says little). Then the same from the files, parsing included,
/// as `mocapdb import` runs it.
fn ingest(paths: &[std::path::PathBuf], frames: usize, runs: usize) {
    use mocapdb::database::{IMPORT_BATCH_FRAMES, MotionDb};
    let motions: Vec<mocapdb::Motion> = paths
        .iter()
        .filter_map(|p| read_bvh(p, BvhOptions::default()).ok())
        .map(|b| b.motion)
        .collect();
    let dir = std::env::temp_dir().join(format!("mocapdb-ingest-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    let path = dir.join("ingest.mocapdb");
    let fresh = || {
        let _ = std::fs::remove_file(&path);
        MotionDb::create(&path).ok()
    };
    let mut rates = Vec::new();
    let mut size = 0;
    let mut imported = 0;
    let mut last = None;
    let mut batch_times = Vec::new();
    for _ in 0..runs.max(1) {
        drop(last.take());
        let Some(db) = fresh() else { return };
        // The real takes over and over under new names, as `IMPORT 'dir/*.bvh'` would read them.
        let stream = (0..).flat_map(|round| {
            motions.iter().map(move |m| {
                let mut m = m.clone();
                m.set_name(format!("{}-{round}", m.name()));
                m
            })
        });
        let mut total = 0;
        let stream = stream.take_while(|m| {
            total += m.frame_count();
            total <= frames + m.frame_count()
        });
        let clock = Instant::now();
        // When each batch committed: long imports slow down once the disk's burst is spent.
        let mut commits = Vec::new();
        imported = db
            .import(stream, IMPORT_BATCH_FRAMES, |_| {
                commits.push(Instant::now())
            })
            .unwrap_or(0);
        rates.push(imported as f64 / clock.elapsed().as_secs_f64());
        let mut gaps: Vec<f64> = commits
            .windows(2)
            .map(|w| (w[1] - w[0]).as_secs_f64() * 1e3)
            .collect();
        if gaps.len() >= 4 {
            let half = gaps.len() / 2;
            let (early, late) = gaps.split_at_mut(half);
            batch_times.push((median(early), median(late)));
        }
        size = std::fs::metadata(&path).map_or(0, |m| m.len());
        last = Some(db);
    }
    rates.sort_by(f64::total_cmp);
    println!(
        "ingest: {imported} frames of {} real takes into a file database (parse excluded; features, curves, MBRs, commits of {IMPORT_BATCH_FRAMES} frames, {} threads), {} runs: median {:.0} frames/s (min {:.0}, max {:.0}); file {:.0} MB",
        motions.len(),
        rayon::current_num_threads(),
        rates.len(),
        median(&mut rates.clone()),
        rates[0],
        rates[rates.len() - 1],
        size as f64 / 1e6
    );
    if !batch_times.is_empty() {
        let times: Vec<String> = batch_times
            .iter()
            .map(|(e, l)| format!("{e:.0} / {l:.0}"))
            .collect();
        println!(
            "  time per {IMPORT_BATCH_FRAMES}-frame batch, median of the first / second half of the import, per run: {} ms",
            times.join(", ")
        );
    }
    if let Some(db) = last {
        search_cold_warm(&db);
    }
    ingest_files(paths, &dir.join("files.mocapdb"), runs);
    let _ = std::fs::remove_dir_all(&dir);
    let clock = Instant::now();
    let feature_frames: usize = motions
        .iter()
        .map(|m| {
            MotionFeatures::compute(m)
                .get(FeatureSpace::Rotations)
                .frame_count()
        })
        .sum();
    println!(
        "  MotionFeatures::compute alone, one thread: {:.0} frames/s",
        feature_frames as f64 / clock.elapsed().as_secs_f64()
    );
}

/// `mocapdb import`'s path from the files: read and parse (in parallel), check the names,
/// import.
fn ingest_files(paths: &[std::path::PathBuf], path: &std::path::Path, runs: usize) {
    use mocapdb::database::{IMPORT_BATCH_FRAMES, MotionDb};
    let options = mocapdb::formats::LoadOptions::default();
    let bytes: u64 = paths
        .iter()
        .filter_map(|p| std::fs::metadata(p).ok())
        .map(|m| m.len())
        .sum();
    let mut rates = Vec::new();
    let mut imported = 0;
    for _ in 0..runs.max(1) {
        let _ = std::fs::remove_file(path);
        let clock = Instant::now();
        let Ok(loaded) = mocapdb::formats::load_all(paths, &options) else {
            return;
        };
        let motions: Vec<_> = loaded.into_iter().map(|l| l.motion).collect();
        let Ok(db) = MotionDb::create(path) else {
            return;
        };
        if db.check_new(&motions).is_err() {
            return;
        }
        imported = db.import(motions, IMPORT_BATCH_FRAMES, |_| {}).unwrap_or(0);
        rates.push(imported as f64 / clock.elapsed().as_secs_f64());
    }
    rates.sort_by(f64::total_cmp);
    println!(
        "  from the files, parsing included ({} files, {:.0} MB of text, {imported} frames), {} runs: median {:.0} frames/s (min {:.0}, max {:.0})",
        paths.len(),
        bytes as f64 / 1e6,
        rates.len(),
        median(&mut rates.clone()),
        rates[0],
        rates[rates.len() - 1],
    );
}

/// The whole database path: catalog, curve reads, series building, then the index plan.
fn search_cold_warm(db: &mocapdb::database::MotionDb) {
    let (mut times, mut held) = (Vec::new(), Vec::new());
    let names = db.names().unwrap_or_default();
    let queries: Vec<(String, mocapdb::FrameRange)> = names
        .iter()
        .step_by((names.len() / 10).max(1))
        .take(10)
        .enumerate()
        .filter_map(|(k, name)| {
            let m = db.load(name).ok()??;
            let len = 60.min(m.frame_count() / 2).max(4);
            let start = (k * 37) % (m.frame_count() - len).max(1);
            Some((
                name.clone(),
                mocapdb::FrameRange {
                    start,
                    end: start + len,
                },
            ))
        })
        .collect();
    let run = |(name, clip): &(String, mocapdb::FrameRange)| {
        let clock = Instant::now();
        db.search(
            name,
            *clip,
            FeatureSpace::Rotations,
            &Default::default(),
            &Spec::default(),
        )
        .ok()
        .map(|_| clock.elapsed().as_secs_f64() * 1e3)
    };
    let Some(first) = queries.first().and_then(run) else {
        return;
    };
    for q in &queries {
        // Cold: the cache holds another skeleton's selection. Warm: the same query again.
        if let (Some(cold), Some(warm)) = (run(q), run(q)) {
            times.push((cold, warm));
            let b = db.search_cache_bytes();
            held.push(b.held as f64 / b.whole.max(1) as f64);
        }
    }
    // A commit that rewrites one record: the next search decodes only that one.
    let last = names.last().cloned().unwrap_or_default();
    let committed = db
        .rename(&last, "renamed for the bench")
        .ok()
        .and_then(|()| run(&queries[0]));
    let mut cold: Vec<f64> = times.iter().map(|t| t.0).collect();
    let mut warm: Vec<f64> = times.iter().map(|t| t.1).collect();
    println!(
        "  MotionDb::search on that database ({} motions), {} queries: first {first:.0} ms (every record decoded), then median {:.0} ms cold (another selection: blobs verified, MBRs scaled), {:.0} ms warm (the same query again); {} after a commit",
        names.len(),
        times.len(),
        median(&mut cold),
        median(&mut warm),
        committed.map_or("-".into(), |t| format!("{t:.0} ms")),
    );
    println!(
        "  weighted rows the search cache held after each query: median {:.1}% (max {:.1}%) of whole copies",
        median(&mut held.clone()) * 100.0,
        held.iter().copied().fold(0.0, f64::max) * 100.0,
    );
}

fn main() {
    let queries = env_usize("MOCAPDB_BENCH_QUERIES", 50);
    let scan_n = env_usize("MOCAPDB_BENCH_SCAN_QUERIES", 5);
    let ms = env_list("MOCAPDB_BENCH_M", "16,8,32");
    let paths = common::bvh_files(&common::shared_mocap());
    if paths.is_empty() {
        println!("../shared/mocap not found: nothing to measure");
        return;
    }
    println!(
        "rotations space, default weights, k = 10, {queries} clips of 60-240 frames per workload; \
         scan plan on the first {scan_n} clips (STRETCH: 2, or 1 on 1M+ frames) in the same run"
    );
    // Group the real takes by skeleton (joint names), rotations space, default weights.
    type Take = (String, Series, mocapdb::Motion, Vec<String>);
    let mut groups: BTreeMap<Vec<String>, Vec<Take>> = BTreeMap::new();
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
        let name = b.motion.name().to_string();
        groups
            .entry(key)
            .or_default()
            .push((name, s, b.motion, sel.names));
    }
    let mut real = Workload {
        label: "W-real".into(),
        names: Vec::new(),
        series: Vec::new(),
        groups: Some(Vec::new()),
        parts: None,
    };
    for g in groups.values() {
        let ids: Vec<usize> = (real.series.len()..real.series.len() + g.len()).collect();
        for (n, s, _, _) in g {
            real.names.push(n.clone());
            real.series.push(s.clone());
        }
        if let Some(gs) = real.groups.as_mut() {
            gs.push(ids);
        }
    }
    if std::env::var("MOCAPDB_BENCH_ONLY").map_or(true, |o| o.split(',').any(|o| o == "ingest")) {
        ingest(
            &paths,
            env_usize("MOCAPDB_BENCH_INGEST_FRAMES", 200_000),
            env_usize("MOCAPDB_BENCH_INGEST_RUNS", 5),
        );
    }
    report(&real, queries, queries, &ms, true);
    let Some(group) = groups
        .values()
        .max_by_key(|g| g.iter().map(|(_, s, _, _)| s.frames()).sum::<usize>())
    else {
        return;
    };
    let base: Vec<Series> = group.iter().map(|(_, s, _, _)| s.clone()).collect();
    let (_, _, motion, names) = &group[0];
    let parts = mocapdb::BodyParts::resolve(motion.skeleton());
    let cols_of = |g: &str| -> Vec<usize> {
        let joints = parts.group(g).unwrap_or(&[]);
        names
            .iter()
            .enumerate()
            .filter(|(_, n)| {
                let joint = n.split('.').next().unwrap_or("");
                joints
                    .iter()
                    .any(|&j| motion.skeleton().joint(j).name == joint)
            })
            .map(|(i, _)| i)
            .collect()
    };
    let parts = Parts {
        legs: cols_of("legs"),
        arms: cols_of("arms"),
    };
    let wanted = |label: &str| {
        std::env::var("MOCAPDB_BENCH_ONLY").map_or(true, |o| o.split(',').any(|o| o == label))
    };
    for (frames, label, all) in [(100_000, "W-0.1M", false), (1_000_000, "W-1M", true)] {
        if !wanted(label) {
            continue;
        }
        report(
            &synthetic(&base, &parts, frames, label),
            queries,
            scan_n,
            &ms[..1],
            all,
        );
    }
    if std::env::var("MOCAPDB_BENCH_10M").is_ok() && wanted("W-10M") {
        report(
            &synthetic(&base, &parts, 10_000_000, "W-10M"),
            queries,
            1,
            &ms[..1],
            false,
        );
    }
}
