//! `mocapdb demo`: the main job on generated data.
//!
//! What it shows grows with the engine. Today: a labelled synthetic take is generated, written
//! as BVH, read back (checking the round trip and timing the parse), its body model, groups
//! and feature spaces are reported next to the ground-truth labels. It is then imported into a
//! database file, and two MATCH statements of the query language (every kick; every walk by
//! the legs only) run on it with the index plan and again `USING SCAN`, each match shown
//! beside its ground-truth label. Then an edit: a kick is exaggerated and the edit replicated
//! onto the other kicks through their alignments, scored before and after, drawn as a contact
//! sheet and a before/after picture, and undone.

use super::CliError;
use mocapdb::database::MotionDb;
use mocapdb::execute::Output;
use mocapdb::formats::{self, BvhOptions};
use mocapdb::search::SearchResult;
use mocapdb::synthetic::{self, Action, Label};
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
    let db_path = dir.join("demo.mocapdb");
    let _ = std::fs::remove_file(&db_path);
    let db = MotionDb::create(&db_path)?;
    let t = Instant::now();
    db.import([back.motion.clone()], 50_000, |_| {})?;
    println!(
        "\nimported into {} in {:.0} ms (curves, rotations and positions features, segment MBRs: one transaction)",
        db_path.display(),
        t.elapsed().as_secs_f64() * 1e3
    );
    for (action, clauses, title) in [
        (
            Action::Kick,
            "",
            "find every kick (rotations, DTW 10%, default weights)",
        ),
        (
            Action::Walk,
            " WEIGHTS ONLY (legs = 1)",
            "find every walk by the legs only",
        ),
        (
            Action::Walk,
            " WEIGHTS ONLY (legs = 1) EXCLUDE arms WITHIN 0.05",
            "walks by the legs, but not with the query's arm swing",
        ),
    ] {
        demo_match(&db, m, &take.labels, action, clauses, title)?;
    }
    if let Some(kick) = take.labels.iter().find(|l| l.action == Action::Kick) {
        let statement = format!(
            "EXPLAIN ANALYZE MATCH demo[{}:{}] LIMIT 10",
            kick.start,
            kick.end.min(kick.start + take.motion.fps() as usize)
        );
        println!("\n{statement}");
        for out in db.execute_text(&statement)? {
            if let Output::Explain(lines) = out {
                for l in lines.iter().skip(1) {
                    println!("  {l}");
                }
            }
        }
    }
    demo_edit(&db, &take.labels, m, dir)?;
    println!(
        "\nEach MATCH ran USING INDEX and again USING SCAN, and the two answers were checked equal"
    );
    println!(
        "(the index plan is exact: docs/design.md 9.8). Try `mocapdb import` and `mocapdb query` on your own takes."
    );
    Ok(())
}

fn run_match(db: &MotionDb, statement: &str) -> Result<(SearchResult, f64), CliError> {
    let t = Instant::now();
    match db.execute_text(statement)?.pop() {
        Some(Output::Matches { result, .. }) => Ok((result, t.elapsed().as_secs_f64() * 1e3)),
        _ => Err(CliError::Message(format!(
            "'{statement}' returned no matches"
        ))),
    }
}

/// One MATCH: the middle second of the first instance of `action` as the query, the top 10 in
/// the rest of the take.
fn demo_match(
    db: &MotionDb,
    m: &mocapdb::Motion,
    labels: &[Label],
    action: Action,
    clauses: &str,
    title: &str,
) -> Result<(), CliError> {
    let Some(q) = labels.iter().find(|l| l.action == action) else {
        return Ok(());
    };
    let second = m.fps().round() as usize;
    let start = ((q.start + q.end) / 2)
        .saturating_sub(second / 2)
        .max(q.start);
    let range = mocapdb::FrameRange {
        start,
        end: (start + second).min(q.end),
    };
    let statement = format!(
        "MATCH demo[{}:{}]{clauses} LIMIT 10",
        range.start, range.end
    );
    let (result, ms) = run_match(db, &format!("{statement} USING INDEX"))?;
    let (scan, scan_ms) = run_match(db, &format!("{statement} USING SCAN"))?;
    let same = result.matches == scan.matches;
    let (found, stats) = (&result.matches, result.stats);
    println!("\n{statement}\n  ({} frames: {title})", range.len());
    println!("  rank  range          score   ground truth");
    let mut relevant = 0;
    for (i, f) in found.iter().enumerate() {
        let (f_start, f_len) = (f.range.start, f.range.len());
        let truth = labels
            .iter()
            .map(|l| {
                (
                    l,
                    l.end
                        .min(f_start + f_len)
                        .saturating_sub(l.start.max(f_start)),
                )
            })
            .max_by_key(|(_, o)| *o)
            .filter(|(_, o)| *o > 0);
        let label = match truth {
            Some((l, o)) => {
                if l.action == action && o * 2 >= f_len {
                    relevant += 1;
                }
                format!("{} [{}:{})", l.action.name(), l.start, l.end)
            }
            None => "transition".to_string(),
        };
        println!(
            "  {:>4}  [{:>5}:{:>5})  {:>6.3}  {label}",
            i + 1,
            f_start,
            f_start + f_len,
            f.score
        );
    }
    let others = labels
        .iter()
        .filter(|l| l.action == action && !l.range().overlaps(&range))
        .count();
    println!(
        "  {relevant} of the top 10 lie on a {} instance (the take has {others} besides the query's)",
        action.name(),
    );
    println!(
        "  index plan {ms:.0} ms: {} candidate windows, {} exact distances ({:.1}% pruned); USING SCAN {scan_ms:.0} ms: {}",
        stats.candidates,
        stats.exact,
        stats.pruned() * 100.0,
        if same {
            "the same 10 matches"
        } else {
            "DIFFERENT MATCHES"
        }
    );
    if !same {
        return Err(CliError::Message(
            "the index and scan plans disagree".into(),
        ));
    }
    Ok(())
}

/// The editing half: exaggerate the query kick's legs, replicate onto its matches, compare the
/// scores, draw the sheets, undo.
fn demo_edit(
    db: &MotionDb,
    labels: &[Label],
    m: &mocapdb::Motion,
    dir: &Path,
) -> Result<(), CliError> {
    let Some(kick) = labels.iter().find(|l| l.action == Action::Kick) else {
        return Ok(());
    };
    let end = kick.end.min(kick.start + m.fps() as usize);
    let clip = format!("demo[{}:{end}]", kick.start);
    let mut session = mocapdb::execute::Session::new();
    let mut lines = Vec::new();
    let mut scores = Vec::new();
    let sheet = dir.join("kicks.png");
    let edit = dir.join("edit.png");
    let script = format!(
        "MATCH {clip} LIMIT 3; \
         EDIT {clip} SET exaggerate(legs, amount = 1.5) REPLICATE TO $1; \
         MATCH {clip} LIMIT 3; \
         RENDER $1 TO '{}' FRAMES 5 CHANNELS legs; \
         RENDER EDIT TO '{}' FRAMES 4; \
         UNDO",
        sheet.display(),
        edit.display()
    );
    println!("\nEDIT {clip} SET exaggerate(legs, amount = 1.5) REPLICATE TO its 3 best matches");
    db.execute_each_in(&mut session, &script, |out| match out {
        Output::Matches { result, .. } => scores.push(
            result
                .matches
                .iter()
                .map(|f| (f.range, f.score))
                .collect::<Vec<_>>(),
        ),
        Output::Text(t) => lines.extend(t),
        _ => {}
    })?;
    for l in &lines {
        println!("  {l}");
    }
    if let [before, after] = scores.as_slice() {
        println!("  the same MATCH before and after the replicated edit (scores):");
        for ((r, a), (_, b)) in before.iter().zip(after) {
            println!("    [{:>5}:{:>5})  {a:.4} -> {b:.4}", r.start, r.end);
        }
    }
    println!(
        "  (the pictures are in {}; `mocapdb demo --keep DIR` keeps them)",
        dir.display()
    );
    Ok(())
}
