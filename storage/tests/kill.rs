//! A real process is killed with SIGKILL while committing in a loop; every reopen passes the
//! checker and holds every transaction the child reported as committed.
//!
//! The test re-runs its own binary as the child (selected by an environment variable).
//! Rounds: `MOCAPDB_KILL_ROUNDS` (default 25).
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb_storage::{Database, Query, Record, Rect};
use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const CHILD_ENV: &str = "MOCAPDB_KILL_CHILD_DB";

/// The child's workload: transaction i inserts 8 rectangles and sets record "counter" to i.
#[test]
fn kill_child_workload() {
    let Ok(path) = std::env::var(CHILD_ENV) else {
        return;
    };
    let db = Database::open_or_create(std::path::Path::new(&path)).unwrap();
    let start = db
        .begin_read()
        .get_record("counter")
        .unwrap()
        .map_or(0, |r| {
            u64::from_le_bytes(r.data[..8].try_into().unwrap()) + 1
        });
    let mut out = std::io::stdout().lock();
    for i in start.. {
        let mut w = db.begin_write().unwrap();
        for k in 0..8u64 {
            let x = ((i * 37 + k * 11) % 1000) as f32;
            let mut p = [0u8; 16];
            p[..8].copy_from_slice(&i.to_le_bytes());
            p[8..].copy_from_slice(&k.to_le_bytes());
            w.rtree_insert(Rect::new(x, x + 3.0, k as f32, k as f32 + 1.0).unwrap(), p)
                .unwrap();
        }
        let blob = w
            .write_blob(&vec![(i % 251) as u8; 3000 + (i as usize % 5000)])
            .unwrap();
        w.put_record(
            "counter",
            &Record {
                data: i.to_le_bytes().to_vec(),
                blobs: vec![blob],
            },
        )
        .unwrap();
        w.commit().unwrap();
        writeln!(out, "committed {i}").unwrap();
        out.flush().unwrap();
    }
}

#[test]
fn sigkill_during_commits_loses_nothing_committed() {
    if std::env::var(CHILD_ENV).is_ok() {
        return;
    }
    let rounds: u64 = std::env::var("MOCAPDB_KILL_ROUNDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(25);
    let dir = std::env::temp_dir().join(format!("mocapdb-kill-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("kill.mocapdb");
    let _ = std::fs::remove_file(&path);
    let exe = std::env::current_exe().unwrap();
    let mut seed = 0x1234_5678u64;
    let mut last_reported: Option<u64> = None;
    let mut survived = 0;
    for round in 0..rounds {
        let mut child = Command::new(&exe)
            .args([
                "--exact",
                "kill_child_workload",
                "--nocapture",
                "--test-threads=1",
            ])
            .env(CHILD_ENV, &path)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let stdout = child.stdout.take().unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        let reader = std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if let Some(n) = line.strip_prefix("committed ") {
                    let _ = tx.send(n.parse::<u64>().unwrap());
                }
            }
        });
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        // Kill after the child has committed at least once, at a random moment.
        let wait = Duration::from_millis(20 + seed % 150);
        let started = Instant::now();
        let mut seen = 0;
        while started.elapsed() < wait + Duration::from_secs(5) {
            if let Ok(n) = rx.recv_timeout(Duration::from_millis(5)) {
                last_reported = Some(n);
                seen += 1;
            }
            if seen > 0 && started.elapsed() >= wait {
                break;
            }
        }
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        reader.join().unwrap();
        while let Ok(n) = rx.try_recv() {
            last_reported = Some(n);
        }
        let db = Database::open(&path)
            .unwrap_or_else(|e| panic!("round {round}: reopen after SIGKILL failed: {e}"));
        let report = db.check();
        assert!(report.is_clean(), "round {round}: {:#?}", report.problems);
        let r = db.begin_read();
        let counter = r
            .get_record("counter")
            .unwrap()
            .map(|rec| u64::from_le_bytes(rec.data[..8].try_into().unwrap()));
        if let Some(reported) = last_reported {
            let c = counter.expect("a reported commit is present");
            assert!(
                c >= reported,
                "round {round}: reported {reported} committed, found only {c}"
            );
            assert_eq!(
                r.rtree_len(),
                8 * (c + 1),
                "round {round}: every committed transaction's entries"
            );
            let all = r
                .rtree_search(
                    &Rect::new(0.0, 2000.0, 0.0, 100.0).unwrap(),
                    Query::Overlaps,
                )
                .unwrap();
            assert_eq!(all.len() as u64, 8 * (c + 1));
        }
        survived += 1;
    }
    eprintln!(
        "kill test: {survived} SIGKILLs survived, last committed transaction {last_reported:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
