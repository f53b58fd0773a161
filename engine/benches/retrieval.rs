//! Retrieval quality: `cargo bench -p mocapdb --bench retrieval`.
//!
//! Protocol (the independent measurement): for every take, 1 s query clips centred at
//! 25%, 50% and 75% of it; the top 10 (exact scan plan) among the *other* takes of the same
//! dataset; precision@10 = the share of the 10 from a take with the same action label. Takes
//! are resampled to 30 fps. Labels: Bandai from file names (`dataset-1_{action}_{style}_{id}`),
//! CMU from the descriptions in `../shared/mocap/README.md` (run, walk or jump), synthetic
//! takes from the generator's ground truth (a match is relevant if it overlaps an instance of
//! the query's action by at least half its length; queries are instances' middle seconds).
//! A fourth row per data set adds the rotations' velocity columns at weight 0.01.
//! Knobs: `MOCAPDB_BENCH_WEIGHTS` (extra WEIGHTS entries, e.g. `hands=0.5`),
//! `MOCAPDB_BENCH_VEL_WEIGHT`, `MOCAPDB_BENCH_CLIP=start` (clips start at 25/50/75%).

mod common;

use mocapdb::features::{FeatureMatrix, FeatureSpace, MotionFeatures, default_weights};
use mocapdb::formats::{BvhOptions, read_bvh};
use mocapdb::matching::prepare::{query, select, series};
use mocapdb::matching::scan::scan_top_k;
use mocapdb::matching::{Band, Measure, Spec, Target};
use mocapdb::motion::{FrameRange, Motion};
use mocapdb::synthetic::{self, Label};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

struct Take {
    name: String,
    label: String,
    motion: Motion,
    features: MotionFeatures,
    /// `rotations` plus its velocity columns.
    rot_vel: FeatureMatrix,
    /// Ground-truth instances (synthetic only).
    instances: Vec<Label>,
}

fn resample(m: &Motion, fps: f64) -> Motion {
    let step = (m.fps() / fps).round().max(1.0) as usize;
    if step == 1 {
        return m.clone();
    }
    let frames = m.frame_count().div_ceil(step);
    let mut curves = Vec::with_capacity(frames * m.skeleton().channel_count());
    for c in 0..m.skeleton().channel_count() {
        curves.extend(m.curve(c).iter().step_by(step));
    }
    Motion::new(
        m.name(),
        m.skeleton().clone(),
        m.frame_time() * step as f64,
        frames,
        curves,
    )
    .unwrap_or_else(|_| m.clone())
}

fn take(name: String, label: String, motion: Motion) -> Take {
    let motion = resample(&motion, 30.0);
    let features = MotionFeatures::compute(&motion);
    let rot_vel = features.rotations.with_velocities(motion.frame_time());
    Take {
        name,
        label,
        motion,
        features,
        rot_vel,
        instances: Vec::new(),
    }
}

fn bandai() -> Vec<Take> {
    let dir = common::shared_mocap().join("bvh/bandai-namco-ds1");
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return out;
    };
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "bvh"))
        .collect();
    paths.sort();
    for p in paths {
        let stem = p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let label = stem.split('_').nth(1).unwrap_or("?").to_string();
        if let Ok(b) = read_bvh(&p, BvhOptions::default()) {
            out.push(take(stem, label, b.motion));
        }
    }
    out
}

fn cmu() -> Vec<Take> {
    let readme =
        std::fs::read_to_string(common::shared_mocap().join("README.md")).unwrap_or_default();
    let mut labels = BTreeMap::new();
    for line in readme.lines() {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        if cells.len() > 8 && cells[1].starts_with('`') && cells[1].ends_with(".bvh`") {
            let file = cells[1].trim_matches('`').to_string();
            let desc = cells[8].split('—').next().unwrap_or("").to_lowercase();
            let class = if desc.contains("run") {
                "run"
            } else if desc.contains("walk") {
                "walk"
            } else if desc.contains("jump") {
                "jump"
            } else {
                continue;
            };
            labels.insert(file, class.to_string());
        }
    }
    let dir = common::shared_mocap().join("bvh/cmu-daz-przestr");
    let mut out = Vec::new();
    for (file, class) in labels {
        let p = dir.join(&file);
        if let Ok(b) = read_bvh(&p, BvhOptions::default()) {
            out.push(take(file, class, b.motion));
        }
    }
    out
}

fn synthetic_takes() -> Vec<Take> {
    (0..4u64)
        .map(|seed| {
            let t = synthetic::generate(&synthetic::Config {
                seconds: 60.0,
                seed: 100 + seed,
                fps: 30.0,
                ..Default::default()
            });
            let mut tk = take(format!("synthetic-{seed}"), String::new(), t.motion);
            tk.instances = t.labels;
            tk
        })
        .collect()
}

/// A feature space, or `None` for rotations with velocity columns.
fn matrix(t: &Take, space: Option<FeatureSpace>) -> &FeatureMatrix {
    match space {
        Some(s) => t.features.get(s),
        None => &t.rot_vel,
    }
}

/// `MOCAPDB_BENCH_CLIP=start` starts each take's query clips at 25, 50 and 75% instead of
/// centring them there: a check of how much the protocol's own choices move the figures.
fn clips_start_at_p() -> bool {
    std::env::var("MOCAPDB_BENCH_CLIP").is_ok_and(|v| v == "start")
}

/// Default weights, plus `VEL_WEIGHT` on velocity columns of joints that are weighted
/// (`MOCAPDB_BENCH_VEL_WEIGHT` overrides it, to compare values).
fn vel_weight() -> f32 {
    std::env::var("MOCAPDB_BENCH_VEL_WEIGHT")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.01)
}

fn weights(t: &Take, m: &FeatureMatrix, extra: &[(&str, f32)]) -> Vec<f32> {
    // `extra` are WEIGHTS entries on top of the defaults; MOCAPDB_BENCH_WEIGHTS=
    // "torso=2,hands=0.5" adds more, to compare joint weightings.
    let mut entries: Vec<(String, f32)> = extra.iter().map(|(k, v)| (k.to_string(), *v)).collect();
    if let Ok(spec) = std::env::var("MOCAPDB_BENCH_WEIGHTS") {
        entries.extend(
            spec.split(',')
                .filter_map(|e| e.split_once('='))
                .filter_map(|(k, v)| Some((k.trim().to_string(), v.trim().parse().ok()?))),
        );
    }
    let ws = mocapdb::matching::prepare::WeightSpec {
        only: false,
        entries,
    };
    let mut w = mocapdb::matching::prepare::resolve_weights(&t.motion, m, &ws)
        .unwrap_or_else(|_| default_weights(&t.motion, m));
    for (c, col) in m.columns().iter().enumerate() {
        if col.velocity {
            let base = m
                .find(col.name.trim_end_matches(".vel"))
                .map_or(0.0, |b| w[b]);
            w[c] = if base > 0.0 { vel_weight() } else { 0.0 };
        }
    }
    w
}

/// One row of the table: a space (`None`: rotations with velocity columns) and WEIGHTS
/// entries on top of its defaults.
type Row = (Option<FeatureSpace>, &'static [(&'static str, f32)]);

/// Mean precision@10 and per-class means.
/// What [`evaluate`] measures.
struct Quality {
    /// Mean precision@10 over every query.
    p10: f64,
    /// Per class.
    classes: BTreeMap<String, f64>,
    /// Mean precision@10 over the queries whose class has another take (single-take classes
    /// cannot score under this protocol), and the best any engine could reach on those:
    /// per query, the most non-trivial windows the other takes of its class can supply.
    multi: (f64, f64),
    ms_per_query: f64,
}

fn evaluate(
    takes: &[Take],
    space: Option<FeatureSpace>,
    extra: &[(&str, f32)],
    measure: Measure,
) -> Quality {
    let mut per: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    let (mut multi, mut best, mut multi_n) = (0.0, 0.0, 0usize);
    let started = Instant::now();
    let mut queries = 0;
    for (qi, q) in takes.iter().enumerate() {
        let qm = matrix(q, space);
        let Ok(sel) = select(qm, &weights(q, qm, extra)) else {
            continue;
        };
        let len = (q.motion.fps().round() as usize).max(4);
        let clips: Vec<(FrameRange, String)> = if q.instances.is_empty() {
            [0.25, 0.5, 0.75]
                .iter()
                .filter_map(|p| {
                    let mid = (q.motion.frame_count() as f64 * p) as usize;
                    let start = if clips_start_at_p() {
                        mid
                    } else {
                        mid.saturating_sub(len / 2)
                    };
                    (start + len <= q.motion.frame_count()).then(|| {
                        (
                            FrameRange {
                                start,
                                end: start + len,
                            },
                            q.label.clone(),
                        )
                    })
                })
                .collect()
        } else {
            q.instances
                .iter()
                .filter(|l| l.end - l.start >= len)
                .map(|l| {
                    let start = (l.start + l.end) / 2 - len / 2;
                    (
                        FrameRange {
                            start,
                            end: start + len,
                        },
                        l.action.name().to_string(),
                    )
                })
                .collect()
        };
        let others: Vec<(usize, mocapdb::distance::Series)> = takes
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != qi)
            .filter_map(|(i, t)| series(matrix(t, space), &sel).map(|s| (i, s)))
            .collect();
        let targets: Vec<Target<'_>> = others
            .iter()
            .map(|(i, s)| Target {
                name: &takes[*i].name,
                series: s.into(),
                exclude: None,
            })
            .collect();
        for (range, label) in clips {
            let Ok(qq) = query(qm, range, &sel) else {
                continue;
            };
            let spec = Spec {
                measure,
                k: 10,
                within: None,
                stretch: None,
            };
            let (found, _) = scan_top_k(&qq, &targets, &spec);
            queries += 1;
            let relevant = found
                .iter()
                .filter(|m| {
                    let t = &takes[others[m.target].0];
                    if t.instances.is_empty() {
                        t.label == label
                    } else {
                        t.instances.iter().any(|l| {
                            l.action.name() == label
                                && overlap(l.start, l.end, m.start, m.start + m.len) * 2 >= m.len
                        })
                    }
                })
                .count();
            // Non-trivial windows of n frames a take of F frames holds: starts more than
            // ceil(n/2) apart.
            let n = range.len();
            let supply: usize = others
                .iter()
                .map(|(i, _)| &takes[*i])
                .filter(|t| t.instances.is_empty() && t.label == label)
                .map(|t| {
                    let f = t.motion.frame_count();
                    if f < n {
                        0
                    } else {
                        (f - n) / (n.div_ceil(2) + 1) + 1
                    }
                })
                .sum();
            if supply > 0 {
                multi += relevant as f64 / 10.0;
                best += supply.min(10) as f64 / 10.0;
                multi_n += 1;
            }
            let e = per.entry(label).or_default();
            e.0 += relevant as f64 / 10.0;
            e.1 += 1;
        }
    }
    let total: f64 = per.values().map(|(s, _)| s).sum();
    let n: usize = per.values().map(|(_, c)| c).sum();
    let classes = per
        .into_iter()
        .map(|(k, (s, c))| (k, s / c as f64))
        .collect();
    let ms_per_query = started.elapsed().as_secs_f64() * 1e3 / queries.max(1) as f64;
    let m = multi_n.max(1) as f64;
    Quality {
        p10: total / n.max(1) as f64,
        classes,
        multi: (multi / m, best / m),
        ms_per_query,
    }
}

fn overlap(a0: usize, a1: usize, b0: usize, b1: usize) -> usize {
    a1.min(b1).saturating_sub(a0.max(b0))
}

fn main() {
    // MOCAPDB_BENCH_SETS=synthetic,cmu,bandai picks data sets (default: all).
    let wanted = |k: &str| {
        std::env::var("MOCAPDB_BENCH_SETS").map_or(true, |v| v.split(',').any(|v| v == k))
    };
    let mut sets: Vec<(&str, Vec<Take>)> = Vec::new();
    if wanted("synthetic") {
        sets.push(("synthetic (4 x 60 s)", synthetic_takes()));
    }
    if wanted("cmu") {
        sets.push(("CMU daz (56 takes)", cmu()));
    }
    if wanted("bandai") {
        sets.push(("Bandai (27 takes)", bandai()));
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
        // Rows: each space with its defaults; rotations plus velocity columns; and rotations
        // with uniform weights (WEIGHTS (hands = 1)), the reference's weighting.
        let rows: Vec<Row> = FeatureSpace::ALL
            .into_iter()
            .map(|s| (Some(s), &[][..]))
            .chain([
                (None, &[][..]),
                (Some(FeatureSpace::Rotations), &[("hands", 1.0)][..]),
            ])
            .collect();
        for (space, extra) in rows {
            let label = match (space, extra.is_empty()) {
                (None, _) => format!("rotations + .vel (w {})", vel_weight()),
                (Some(s), true) => s.name().to_string(),
                (Some(s), false) => format!("{} WEIGHTS (hands = 1)", s.name()),
            };
            for (mname, measure) in [
                ("DTW 10%", Measure::Dtw(Band::Percent(10.0))),
                ("Euclid", Measure::Euclid),
            ] {
                let q = evaluate(takes, space, extra, measure);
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
                    "| {name} | {label} | {mname} | {:.3} | {multi} | {} | {:.1} |",
                    q.p10,
                    cls.join(", "),
                    q.ms_per_query
                );
            }
        }
    }
}
