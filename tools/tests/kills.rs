//! SIGKILLs of `mocapdb` at random moments of multi-file imports, replicated edits, undos
//! and compactions (issue 19): after every kill the database checks clean and is in the
//! state before the command or the state after it, never between (an import's files all in
//! or none), and the next command works.
//!
//! Rounds: `MOCAPDB_KILL_ROUNDS` (default 12; the 1,000-kill run of docs/design.md 8.6 sets
//! it to 1000).
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

mod common;
use common::*;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// What the model compares: the motions (name and frames) and the history's length.
#[derive(Debug, Clone, PartialEq)]
struct State {
    motions: Vec<String>,
    edits: usize,
}

fn state(db: &Path) -> State {
    let o = mocapdb(&["query", &s(db), "SHOW MOTIONS; HISTORY"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    let motions = out
        .lines()
        .filter(|l| l.starts_with("  ") && l.contains("frames at"))
        .map(|l| l.trim().to_string())
        .collect();
    let edits = out.lines().filter(|l| l.starts_with("edit ")).count();
    State { motions, edits }
}

/// Runs `args` to the end, timed.
fn timed(args: &[String], batch: bool) -> Duration {
    let t = Instant::now();
    let o = command(args, batch).output().unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    t.elapsed()
}

fn command(args: &[String], batch: bool) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mocapdb"));
    c.args(args).stdout(Stdio::null()).stderr(Stdio::null());
    if batch {
        // One file per transaction: many commits for a kill to fall between.
        c.env("MOCAPDB_IMPORT_BATCH_BYTES", "1");
    }
    c
}

#[test]
fn sigkills_during_import_edit_undo_and_compact_leave_a_whole_state() {
    let rounds: usize = std::env::var("MOCAPDB_KILL_ROUNDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(12);
    let d = std::env::temp_dir().join(format!("mocapdb-kills-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let db = d.join("db.mocapdb");
    let templates: Vec<PathBuf> = (0..3)
        .map(|i| {
            let t = d.join(format!("template{i}.bvh"));
            let seed = (i + 1).to_string();
            let o = mocapdb(&["generate", &s(&t), "--seconds", "30", "--seed", &seed]);
            assert!(o.status.success());
            t
        })
        .collect();
    let o = mocapdb(&["import", &s(&db), &s(&templates[0]), "--as", "base"]);
    assert!(o.status.success());
    let mut rng = 0x2545_F491_4F6C_DD1Du64;
    let mut next = || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        rng
    };
    let (mut kills, mut finished, mut imports) = (0, 0, 0usize);
    let mut times = std::collections::HashMap::new();
    for round in 0..rounds {
        let before = state(&db);
        let (kind, args) = match round % 4 {
            0 => {
                // Three new files, copies of the templates under fresh names.
                imports += 1;
                let mut args = vec!["import".to_string(), s(&db)];
                for (i, t) in templates.iter().enumerate() {
                    let f = d.join(format!("i{imports}_{i}.bvh"));
                    std::fs::copy(t, &f).unwrap();
                    args.push(s(&f));
                }
                ("import", args)
            }
            1 => (
                "edit",
                vec![
                    "query".into(),
                    s(&db),
                    "MATCH base[60:150] LIMIT 3; EDIT base[60:150] SET smooth(sigma = 2) REPLICATE TO $last".into(),
                ],
            ),
            2 => ("undo", vec!["query".into(), s(&db), "UNDO".into()]),
            _ => ("compact", vec!["compact".into(), s(&db)]),
        };
        // A run to the end measures the command the first time; kills fall within it.
        let took = *times.entry(kind).or_insert_with(|| {
            let probe = d.join("probe.mocapdb");
            std::fs::copy(&db, &probe).unwrap();
            let mut probe_args = args.clone();
            probe_args[1] = s(&probe);
            let t = timed(&probe_args, kind == "import");
            let _ = std::fs::remove_file(&probe);
            let _ = std::fs::remove_dir_all(d.join("probe.mocapdb.readers"));
            t
        });
        let mut child = command(&args, kind == "import").spawn().unwrap();
        let at = took.mul_f64((next() % 1000) as f64 / 1000.0 * 1.1);
        std::thread::sleep(at);
        if child.try_wait().unwrap().is_some() {
            finished += 1;
        } else {
            let _ = child.kill();
            kills += 1;
        }
        let _ = child.wait();
        assert_checks_clean(&db, &format!("round {round} ({kind})"));
        let after = state(&db);
        let ok = match kind {
            "import" => {
                let added: Vec<&String> = after
                    .motions
                    .iter()
                    .filter(|m| !before.motions.contains(m))
                    .collect();
                after.edits == before.edits
                    && before.motions.iter().all(|m| after.motions.contains(m))
                    && (added.is_empty() || added.len() == 3)
            }
            "edit" => {
                after.motions == before.motions
                    && (after.edits == before.edits || after.edits == before.edits + 1)
            }
            "undo" => {
                after.motions == before.motions
                    && (after.edits == before.edits || after.edits + 1 == before.edits)
            }
            _ => after == before,
        };
        assert!(ok, "round {round} ({kind}): {before:?} -> {after:?}");
    }
    // Whatever the kills left, the next import of the same files works (staged records of a
    // killed import are removed) and the database checks clean.
    let mut args = vec!["import".to_string(), s(&db)];
    for (i, t) in templates.iter().enumerate() {
        let f = d.join(format!("final_{i}.bvh"));
        std::fs::copy(t, &f).unwrap();
        args.push(s(&f));
    }
    timed(&args, true);
    let o = mocapdb(&["check", &s(&db)]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{out}");
    assert!(!out.contains("staged"), "{out}");
    eprintln!("{rounds} rounds: {kills} SIGKILLs, {finished} commands ran to the end");
    assert!(kills > 0, "the kills fell inside the commands");
    std::fs::remove_dir_all(&d).unwrap();
}
