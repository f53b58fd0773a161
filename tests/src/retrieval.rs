//! Retrieval quality: the precision@10 protocol of the independent measurement, shared
//! by the `retrieval` test (the defaults must reach the reference figures, in CI) and the
//! `retrieval` bench (the whole table, docs/design.md 9.4).
//!
//! For every take, 1 s query clips centred at 25%, 50% and 75% of it; the top 10 (exact scan
//! plan, DTW 10% unless told otherwise) among the *other* takes of the same data set;
//! precision@10 = the share of the 10 from a take with the query's action label. Takes are
//! resampled to 30 fps. Labels: Bandai from file names (`dataset-1_{action}_{style}_{id}`),
//! CMU from the descriptions in `../shared/mocap/README.md` (run, walk or jump), synthetic
//! takes from the generator's ground truth (a match is relevant if it overlaps an instance of
//! the query's action by at least half its length; queries are instances' middle seconds).

use mocapdb::features::{FeatureMatrix, FeatureSpace, MotionFeatures, default_weights};
use mocapdb::formats::{BvhOptions, read_bvh};
use mocapdb::matching::distance::Series;
use mocapdb::matching::prepare::{WeightSpec, query, resolve_weights, select, series};
use mocapdb::matching::scan::scan_top_k;
use mocapdb::matching::{Band, Measure, Spec, Target};
use mocapdb::model::motion::{FrameRange, Motion};
use mocapdb::synthetic::{self, Label};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// One labelled take, resampled to 30 fps, with its features.
#[derive(Clone)]
pub struct Take {
    /// File stem (Bandai), file name (CMU) or `synthetic-N`.
    pub name: String,
    /// The action label (empty for synthetic takes, which carry `instances`).
    pub label: String,
    /// The motion at 30 fps.
    pub motion: Motion,
    /// Its feature spaces.
    pub features: MotionFeatures,
    /// `rotations` plus its velocity columns.
    pub rot_vel: FeatureMatrix,
    /// Ground-truth instances (synthetic only).
    pub instances: Vec<Label>,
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

/// The Bandai takes under `mocap/bvh/bandai-namco-ds1`, labelled by the action in their
/// names. Empty if the folder is missing; a file that does not parse is left out.
pub fn bandai_takes(mocap: &Path) -> Vec<Take> {
    let dir = mocap.join("bvh/bandai-namco-ds1");
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Vec::new();
    };
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "bvh"))
        .collect();
    paths.sort();
    let mut out = Vec::new();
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

/// The CMU takes under `mocap/bvh/cmu-daz-przestr` whose description in `mocap/README.md`
/// says run, walk or jump, labelled so. Empty if the README or the folder is missing.
pub fn cmu_takes(mocap: &Path) -> Vec<Take> {
    let readme = std::fs::read_to_string(mocap.join("README.md")).unwrap_or_default();
    let mut labels = BTreeMap::new();
    for line in readme.lines() {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        if cells.len() > 8 && cells[1].starts_with('`') && cells[1].ends_with(".bvh`") {
            let file = cells[1].trim_matches('`').to_string();
            let desc = cells[8].split('—').next().unwrap_or("").to_lowercase();
            // Checked in this order: a take described as both running and walking is a run.
            let Some(class) = ["run", "walk", "jump"]
                .into_iter()
                .find(|c| desc.contains(c))
            else {
                continue;
            };
            labels.insert(file, class.to_string());
        }
    }
    let dir = mocap.join("bvh/cmu-daz-przestr");
    let mut out = Vec::new();
    for (file, class) in labels {
        if let Ok(b) = read_bvh(&dir.join(&file), BvhOptions::default()) {
            out.push(take(file, class, b.motion));
        }
    }
    out
}

/// Four 60 s synthetic takes (seeds 100-103, 30 fps) with their ground-truth instances.
pub fn synthetic_takes() -> Vec<Take> {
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

/// What one row of the table compares.
#[derive(Debug, Clone)]
pub struct Setup {
    /// A feature space, or `None` for `rotations` with its velocity columns.
    pub space: Option<FeatureSpace>,
    /// `WEIGHTS` entries applied on top of the space's defaults.
    pub weights: Vec<(String, f32)>,
    /// The weight of a weighted joint's velocity columns (`space: None` only).
    pub vel_weight: f32,
    /// Start each clip at 25/50/75% of its take instead of centring it there (a check of
    /// how much the protocol's own choices move the figures).
    pub clip_start: bool,
    /// The measure.
    pub measure: Measure,
}

impl Setup {
    /// A space with its default weights, DTW 10%, centred clips: the protocol as given.
    pub fn defaults(space: FeatureSpace) -> Setup {
        Setup {
            space: Some(space),
            weights: Vec::new(),
            vel_weight: 0.01,
            clip_start: false,
            measure: Measure::Dtw(Band::Percent(10.0)),
        }
    }

    fn matrix<'t>(&self, t: &'t Take) -> &'t FeatureMatrix {
        match self.space {
            Some(s) => t.features.get(s),
            None => &t.rot_vel,
        }
    }

    /// The space's defaults with the `WEIGHTS` entries on top, and `vel_weight` on the
    /// velocity columns of weighted joints.
    fn weights(&self, t: &Take, m: &FeatureMatrix) -> Vec<f32> {
        let ws = WeightSpec {
            only: false,
            entries: self.weights.clone(),
        };
        let mut w =
            resolve_weights(&t.motion, m, &ws).unwrap_or_else(|_| default_weights(&t.motion, m));
        for (c, col) in m.columns().iter().enumerate() {
            if col.velocity {
                let base = m
                    .find(col.name.trim_end_matches(".vel"))
                    .map_or(0.0, |b| w[b]);
                w[c] = if base > 0.0 { self.vel_weight } else { 0.0 };
            }
        }
        w
    }

    /// The query clips of take `q` with their labels.
    fn clips(&self, q: &Take) -> Vec<(FrameRange, String)> {
        let len = (q.motion.fps().round() as usize).max(4);
        let range = |start: usize| FrameRange {
            start,
            end: start + len,
        };
        if !q.instances.is_empty() {
            return q
                .instances
                .iter()
                .filter(|l| l.end - l.start >= len)
                .map(|l| {
                    (
                        range((l.start + l.end) / 2 - len / 2),
                        l.action.name().to_string(),
                    )
                })
                .collect();
        }
        [0.25, 0.5, 0.75]
            .iter()
            .filter_map(|p| {
                let mid = (q.motion.frame_count() as f64 * p) as usize;
                let start = if self.clip_start {
                    mid
                } else {
                    mid.saturating_sub(len / 2)
                };
                (start + len <= q.motion.frame_count()).then(|| (range(start), q.label.clone()))
            })
            .collect()
    }
}

/// What [`evaluate`] measures.
#[derive(Debug, Clone)]
pub struct Quality {
    /// Mean precision@10 over every query.
    pub p10: f64,
    /// Per class.
    pub classes: BTreeMap<String, f64>,
    /// Mean precision@10 over the queries whose class has another take (single-take classes
    /// cannot score under this protocol), and the best any engine could reach on those:
    /// per query, the most non-trivial windows the other takes of its class can supply.
    /// `(0, 0)` on synthetic takes, scored on instances.
    pub multi: (f64, f64),
    /// Queries run.
    pub queries: usize,
    /// Wall time per query.
    pub ms_per_query: f64,
}

/// Precision@10 of `setup` over `takes`.
pub fn evaluate(takes: &[Take], setup: &Setup) -> Quality {
    let mut per: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    let (mut multi, mut best, mut multi_n) = (0.0, 0.0, 0usize);
    let started = Instant::now();
    let mut queries = 0;
    for (qi, q) in takes.iter().enumerate() {
        let qm = setup.matrix(q);
        let Ok(sel) = select(qm, &setup.weights(q, qm)) else {
            continue;
        };
        let others: Vec<(usize, Series)> = takes
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != qi)
            .filter_map(|(i, t)| series(setup.matrix(t), &sel).map(|s| (i, s)))
            .collect();
        let targets: Vec<Target<'_>> = others
            .iter()
            .map(|(i, s)| Target {
                name: &takes[*i].name,
                series: s.into(),
                exclude: None,
            })
            .collect();
        for (range, label) in setup.clips(q) {
            let Some(found) = top10(setup, qm, range, &sel, &targets) else {
                continue;
            };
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
            let supply = supply(others.iter().map(|(i, _)| &takes[*i]), &label, range.len());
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
    let m = multi_n.max(1) as f64;
    Quality {
        p10: total / n.max(1) as f64,
        classes: per
            .into_iter()
            .map(|(k, (s, c))| (k, s / c as f64))
            .collect(),
        multi: (multi / m, best / m),
        queries,
        ms_per_query: started.elapsed().as_secs_f64() * 1e3 / queries.max(1) as f64,
    }
}

/// The exact top 10 under `setup`'s measure of clip `range` of `qm` among `targets`, or
/// `None` if the clip does not make a query.
fn top10(
    setup: &Setup,
    qm: &FeatureMatrix,
    range: FrameRange,
    sel: &mocapdb::matching::prepare::Selection,
    targets: &[Target<'_>],
) -> Option<Vec<mocapdb::matching::Match>> {
    let qq = query(qm, range, sel).ok()?;
    let spec = Spec {
        measure: setup.measure,
        k: 10,
        within: None,
        stretch: None,
    };
    Some(scan_top_k(&qq, targets, &spec).0)
}

/// Non-trivial windows of `n` frames (starts more than the trivial-match radius apart, as
/// the engine accepts them) that the labelled takes among `others` with `label` hold.
fn supply<'t>(others: impl Iterator<Item = &'t Take>, label: &str, n: usize) -> usize {
    let spacing = mocapdb::matching::trivial_radius(n) + 1;
    others
        .filter(|t| t.instances.is_empty() && t.label == label)
        .map(|t| {
            let f = t.motion.frame_count();
            if f < n { 0 } else { (f - n) / spacing + 1 }
        })
        .sum()
}

fn overlap(a0: usize, a1: usize, b0: usize, b1: usize) -> usize {
    a1.min(b1).saturating_sub(a0.max(b0))
}

/// The class a take counts as across data sets: Bandai's `dash` is a run.
pub fn cross_class(label: &str) -> &str {
    match label {
        "dash" => "run",
        l => l,
    }
}

/// What [`evaluate_across`] measures for one direction and class.
#[derive(Debug, Clone)]
pub struct Across {
    /// Mean precision@10.
    pub p10: f64,
    /// The chance level: the share of the targets' frames in takes of the class.
    pub chance: f64,
    /// Queries run.
    pub queries: usize,
}

/// Precision@10 of clips of `from`'s takes of class `class` (by [`cross_class`]) searched
/// among `among`'s takes only, in the matrices `matrix` gives (default weights of that
/// matrix with the setup's `WEIGHTS` entries, the setup's measure): the cross-skeleton protocol of docs/design.md 9.11.
pub fn evaluate_across(
    from: &[Take],
    among: &[Take],
    class: &str,
    setup: &Setup,
    matrix: &dyn Fn(&Take) -> FeatureMatrix,
) -> Across {
    let mats: Vec<FeatureMatrix> = among.iter().map(matrix).collect();
    let mut total = 0.0;
    let mut queries = 0;
    for q in from.iter().filter(|t| cross_class(&t.label) == class) {
        let qm = matrix(q);
        let Ok(sel) = select(&qm, &setup.weights(q, &qm)) else {
            continue;
        };
        let series: Vec<Option<Series>> = mats.iter().map(|m| series(m, &sel)).collect();
        let idx: Vec<usize> = (0..among.len()).filter(|&i| series[i].is_some()).collect();
        let targets: Vec<Target<'_>> = idx
            .iter()
            .filter_map(|&i| {
                Some(Target {
                    name: &among[i].name,
                    series: series[i].as_ref()?.into(),
                    exclude: None,
                })
            })
            .collect();
        for (range, _) in setup.clips(q) {
            let Some(found) = top10(setup, &qm, range, &sel, &targets) else {
                continue;
            };
            let relevant = found
                .iter()
                .filter(|m| cross_class(&among[idx[m.target]].label) == class)
                .count();
            total += relevant as f64 / 10.0;
            queries += 1;
        }
    }
    let frames = |keep: &dyn Fn(&Take) -> bool| -> usize {
        among
            .iter()
            .filter(|t| keep(t))
            .map(|t| t.motion.frame_count())
            .sum()
    };
    Across {
        p10: total / queries.max(1) as f64,
        chance: frames(&|t| cross_class(&t.label) == class) as f64
            / frames(&|_| true).max(1) as f64,
        queries,
    }
}

/// The `body` matrix of a take.
pub fn body_matrix(t: &Take) -> FeatureMatrix {
    t.features.body_space.clone()
}

/// The canonical joints' positions of a take (the alternative to `body`'s bone directions
/// that docs/design.md 9.11 measured).
pub fn joint_position_matrix(t: &Take) -> FeatureMatrix {
    mocapdb::features::body_space::joint_positions(&t.motion)
}
