//! The soak test: a long random mix of imports, queries, edits with replication, undo,
//! deletes, renames, compactions and reopenings, with power cuts injected at random I/O
//! points, checked after every step against an in-memory model:
//! - no committed change is lost and no uncommitted one is visible (after a cut, the reopened
//!   database equals the model either before or after the interrupted step, exactly);
//! - every MATCH equals the model's answer (the scan plan over a fresh database of the model's
//!   motions, itself property-tested against brute force);
//! - the full checker finds the file clean (storage, and every motion and saved record
//!   against its MBRs).
//!
//! Bounded for CI by `MOCAPDB_SOAK_STEPS` (default 150) and `MOCAPDB_SOAK_SEED` (default 1);
//! e.g. `MOCAPDB_SOAK_STEPS=5000 cargo test --release -p mocapdb-tests --test soak -- --nocapture`.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb::database::MotionDb;
use mocapdb::database::history::EditRequest;
use mocapdb::edit::replicate::{Alignment, Target, replicate};
use mocapdb::edit::{Op, Step};
use mocapdb::matching::{Band, Measure, Spec};
use mocapdb::search::Plan;
use mocapdb::search::Request;
use mocapdb::{FeatureSpace, FrameRange, Motion, synthetic};
use mocapdb_storage::Database;
use mocapdb_storage::sim::{CrashBackend, SimRng};
use mocapdb_tests::knob;
use std::collections::BTreeMap;

/// One undoable edit in the model: what it touched, before and after.
#[derive(Debug, Clone, PartialEq)]
struct Undo {
    before: BTreeMap<String, Motion>,
    after: BTreeMap<String, Motion>,
}

#[derive(Debug, Clone, PartialEq, Default)]
struct Model {
    motions: BTreeMap<String, Motion>,
    undo: Vec<Undo>,
}

/// A step of the workload, chosen before it runs so the model can apply it too.
#[derive(Debug, Clone)]
enum Action {
    Import(Motion),
    Delete(String),
    Rename(String, String),
    Edit(EditRequest),
    Undo,
}

impl Model {
    /// The model after `a`, or `None` if the engine must refuse it (state unchanged).
    fn apply(&self, a: &Action) -> Option<Model> {
        let mut m = self.clone();
        match a {
            Action::Import(x) => {
                if m.motions.contains_key(x.name()) {
                    return None;
                }
                m.motions.insert(x.name().to_string(), x.clone());
            }
            Action::Delete(n) => {
                m.motions.remove(n)?;
            }
            Action::Rename(a, b) => {
                if m.motions.contains_key(b) {
                    return None;
                }
                let mut x = m.motions.remove(a)?;
                x.set_name(b.clone());
                m.motions.insert(b.clone(), x);
            }
            Action::Edit(req) => {
                let mut touched = BTreeMap::new();
                for n in std::iter::once(&req.motion).chain(req.targets.iter().map(|t| &t.motion)) {
                    touched.insert(n.clone(), m.motions.get(n)?.clone());
                }
                let before = touched.clone();
                replicate(
                    &mut touched,
                    &req.motion,
                    req.range,
                    &req.targets,
                    &req.steps,
                    &req.alignment,
                )
                .ok()?;
                m.motions.extend(touched.clone());
                m.undo.push(Undo {
                    before,
                    after: touched,
                });
            }
            Action::Undo => {
                let last = m.undo.pop()?;
                for (n, after) in &last.after {
                    if m.motions.get(n) != Some(after) {
                        return None; // changed since: UNDO refuses
                    }
                }
                m.motions.extend(last.before);
            }
        }
        Some(m)
    }
}

fn run(db: &MotionDb, a: &Action) -> mocapdb::Result<()> {
    match a {
        Action::Import(x) => db.insert(x),
        Action::Delete(n) => db.delete(n),
        Action::Rename(a, b) => db.rename(a, b),
        Action::Edit(req) => db.edit(req).map(|_| ()),
        Action::Undo => db.undo().and_then(|u| {
            u.map(|_| ())
                .ok_or_else(|| mocapdb::Error::Edit("nothing to undo".into()))
        }),
    }
}

/// The database's state in model terms (motions exact; the history by length).
fn observed(db: &MotionDb) -> (BTreeMap<String, Motion>, usize) {
    let motions = db
        .names()
        .unwrap()
        .into_iter()
        .map(|n| {
            let m = db.load(&n).unwrap().unwrap();
            (n, m)
        })
        .collect();
    (motions, db.history().unwrap().len())
}

fn matches_model(db: &MotionDb, m: &Model) -> bool {
    let (motions, h) = observed(db);
    motions.len() == m.motions.len()
        && motions.iter().zip(&m.motions).all(|((a, x), (b, y))| {
            a == b && x.curves() == y.curves() && x.frame_count() == y.frame_count()
        })
        && h == m.undo.len()
}

fn open(image: &[u8]) -> (CrashBackend, MotionDb) {
    let sim = CrashBackend::from_bytes(image);
    let db = MotionDb::from_storage(Database::open_with(Box::new(sim.clone()), false).unwrap());
    (sim, db)
}

fn choose<'a, T>(rng: &mut SimRng, v: &'a [T]) -> &'a T {
    &v[rng.below(v.len() as u64) as usize]
}

fn random_range(rng: &mut SimRng, frames: usize, min: usize, max: usize) -> FrameRange {
    let len = (min + rng.below((max - min) as u64) as usize).min(frames);
    let start = rng.below((frames - len + 1) as u64) as usize;
    FrameRange {
        start,
        end: start + len,
    }
}

fn random_step(rng: &mut SimRng) -> Step {
    let targets = vec![choose(rng, &["arms", "legs", "torso", "head"]).to_string()];
    match rng.below(4) {
        0 => Step {
            op: Op::Smooth(1.0 + rng.below(4) as f64),
            targets,
        },
        1 => Step {
            op: Op::Gain(0.7 + 0.1 * rng.below(8) as f64),
            targets,
        },
        2 => Step {
            op: Op::TimeScale(0.8 + 0.1 * rng.below(5) as f64),
            targets: Vec::new(),
        },
        _ => Step {
            op: Op::Median(3),
            targets,
        },
    }
}

#[test]
fn soak() {
    let steps = knob("MOCAPDB_SOAK_STEPS", 150);
    let mut rng = SimRng::new(knob("MOCAPDB_SOAK_SEED", 1));
    let base = CrashBackend::new();
    drop(Database::create_with(Box::new(base.clone())).unwrap());
    let (mut sim, mut db) = open(&base.current());
    let mut model = Model::default();
    let mut next_name = 0;
    let mut counts: BTreeMap<&str, u64> = BTreeMap::new();
    let (mut cuts, mut queries, mut refused) = (0u64, 0u64, 0u64);
    for step in 0..steps {
        let names: Vec<String> = model.motions.keys().cloned().collect();
        let roll = rng.below(100);
        let kind = if names.len() < 2 || roll < 15 {
            "import"
        } else if roll < 40 {
            "query"
        } else if roll < 60 {
            "edit"
        } else if roll < 70 {
            "undo"
        } else if roll < 76 {
            "delete"
        } else if roll < 82 {
            "rename"
        } else if roll < 90 {
            "compact"
        } else {
            "reopen"
        };
        *counts.entry(kind).or_default() += 1;
        if std::env::var("MOCAPDB_SOAK_TRACE").is_ok() {
            eprintln!("step {step}: {kind} on {names:?}");
        }
        let action = match kind {
            "import" => {
                next_name += 1;
                // One import in twenty is a long take, whose blobs go to the file before the
                // commit (storage's large-blob path meets the power cuts too).
                let seconds = if rng.below(20) == 0 {
                    45.0
                } else {
                    3.0 + rng.below(5) as f64
                };
                Some(Action::Import(
                    synthetic::generate(&synthetic::Config {
                        seconds,
                        fps: 30.0,
                        seed: rng.next_u64() % 1000,
                        name: format!("m{next_name:03}"),
                        ..Default::default()
                    })
                    .motion,
                ))
            }
            "delete" => Some(Action::Delete(choose(&mut rng, &names).clone())),
            "rename" => {
                next_name += 1;
                Some(Action::Rename(
                    choose(&mut rng, &names).clone(),
                    format!("m{next_name:03}"),
                ))
            }
            "undo" => Some(Action::Undo),
            "edit" => {
                let name = choose(&mut rng, &names).clone();
                let frames = model.motions[&name].frame_count();
                let range = random_range(&mut rng, frames, 16, 60);
                let spec = Spec {
                    k: rng.below(3) as usize,
                    ..Spec::default()
                };
                let targets = if spec.k == 0 {
                    Vec::new()
                } else {
                    db.search(
                        &name,
                        range,
                        FeatureSpace::Rotations,
                        &Default::default(),
                        &spec,
                    )
                    .unwrap()
                    .matches
                    .into_iter()
                    .map(|m| Target {
                        motion: m.motion,
                        range: m.range,
                        strength: 0.5 + 0.5 * rng.below(2) as f64,
                    })
                    .collect()
                };
                let chain = (0..1 + rng.below(2))
                    .map(|_| random_step(&mut rng))
                    .collect();
                Some(Action::Edit(EditRequest {
                    motion: name,
                    range,
                    steps: chain,
                    targets,
                    alignment: Alignment {
                        space: FeatureSpace::Rotations,
                        weights: Default::default(),
                        measure: Measure::default(),
                        maps: Default::default(),
                    },
                    statement: format!("soak step {step}"),
                }))
            }
            _ => None,
        };
        match kind {
            "query" => {
                let name = choose(&mut rng, &names).clone();
                let frames = model.motions[&name].frame_count();
                let mut req = Request::new(&name, random_range(&mut rng, frames, 8, 40));
                req.spec.k = 1 + rng.below(5) as usize;
                if rng.below(2) == 0 {
                    req.spec.measure = Measure::Dtw(Band::Frames(rng.below(6) as usize));
                }
                let got = db.run(&req).unwrap().matches;
                let oracle = MotionDb::in_memory().unwrap();
                let all: Vec<Motion> = model.motions.values().cloned().collect();
                oracle.insert_all(&all).unwrap();
                req.plan = Plan::Scan;
                let want = oracle.run(&req).unwrap().matches;
                assert_eq!(got, want, "step {step}: MATCH differs from the model");
                queries += 1;
            }
            "compact" => {
                let fresh = CrashBackend::new();
                let dst = Database::create_with(Box::new(fresh.clone())).unwrap();
                mocapdb::maintenance::compact::copy_into(db.storage(), dst, |_| true, |_, _| {})
                    .unwrap();
                drop(db);
                (sim, db) = open(&fresh.current());
            }
            "reopen" => {
                let image = sim.current();
                drop(db);
                (sim, db) = open(&image);
            }
            _ => {
                let action = action.unwrap();
                let after = model.apply(&action);
                let cut = rng.below(4) == 0;
                if cut {
                    sim.fail_after(rng.below(10));
                }
                let result = run(&db, &action);
                match (&result, &after) {
                    (Ok(()), Some(a)) => model = a.clone(),
                    (Err(_), None) => refused += 1,
                    (Err(_), Some(_)) if sim.crashed() => {} // decided after reopening
                    (r, a) => panic!(
                        "step {step} {kind}: engine {r:?}, model expected {}",
                        if a.is_some() { "success" } else { "refusal" }
                    ),
                }
                if cut {
                    // Power cut (or not, if the step ended first): reopen what the disk holds.
                    let image = if sim.crashed() {
                        cuts += 1;
                        sim.crash_image(&mut SimRng::new(rng.next_u64()))
                    } else {
                        sim.current()
                    };
                    drop(db);
                    (sim, db) = open(&image);
                    if result.is_err() && sim_state_is(&db, after.as_ref()) {
                        model = after.unwrap();
                    }
                }
            }
        }
        assert!(
            matches_model(&db, &model),
            "step {step} {kind}: the database differs from the model"
        );
        let report = mocapdb::maintenance::integrity::check_db(&db);
        assert!(report.is_clean(), "step {step} {kind}: {report:#?}");
    }
    eprintln!(
        "soak: {steps} steps {counts:?}, {queries} queries checked, {cuts} power cuts, {refused} refusals, final {} motions, {} undoable edits",
        model.motions.len(),
        model.undo.len()
    );
}

/// True if the reopened database holds the model's state after the interrupted step (the
/// commit reached the disk before the cut); false if it holds the state before.
fn sim_state_is(db: &MotionDb, after: Option<&Model>) -> bool {
    after.is_some_and(|a| matches_model(db, a))
}
