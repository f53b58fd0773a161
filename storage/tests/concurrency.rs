//! Many reader processes beside one writer process, with SIGKILLs of both at random moments:
//! every snapshot a reader takes must be one committed state, whole, for as long as it is
//! held, while the writer reuses freed pages; after the run the file holds every commit the
//! writer reported and passes the checker.
//!
//! The test re-runs its own binary as the children (selected by environment variables).
//! Length: `MOCAPDB_SOAK_SECS` (default 4 s; the soak benchmark runs longer).
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb_storage::{Database, ReadTxn, Record};

use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const WRITER_ENV: &str = "MOCAPDB_SOAK_WRITER_DB";
const READER_ENV: &str = "MOCAPDB_SOAK_READER_DB";
const RECORDS: u64 = 4;

/// The blob record `j` holds in the state whose counter is `i`.
fn pattern(i: u64, j: u64) -> Vec<u8> {
    let len = 500 + ((i * 7919 + j * 104_729) % 9000) as usize;
    (0..len)
        .map(|k| (i.wrapping_mul(31) ^ (j * 17) ^ k as u64) as u8)
        .collect()
}

fn counter(r: &ReadTxn) -> Option<u64> {
    r.get_record("counter")
        .unwrap()
        .map(|c| u64::from_le_bytes(c.data[..8].try_into().unwrap()))
}

/// The writer: transaction i rewrites every record with i's contents (freeing the old
/// pages, which later transactions reuse once no snapshot needs them).
#[test]
fn soak_writer_child() {
    let Ok(path) = std::env::var(WRITER_ENV) else {
        return;
    };
    let db = Database::open_or_create(Path::new(&path)).unwrap();
    let start = counter(&db.begin_read()).map_or(0, |i| i + 1);
    let mut out = std::io::stdout().lock();
    for i in start.. {
        let mut w = db.begin_write().unwrap();
        for j in 0..RECORDS {
            let blob = w.write_blob(&pattern(i, j)).unwrap();
            w.put_record(
                &format!("r{j}"),
                &Record {
                    data: i.to_le_bytes().to_vec(),
                    blobs: vec![blob],
                },
            )
            .unwrap();
        }
        w.put_record(
            "counter",
            &Record {
                data: i.to_le_bytes().to_vec(),
                blobs: vec![],
            },
        )
        .unwrap();
        w.commit().unwrap();
        writeln!(out, "committed {i}").unwrap();
        out.flush().unwrap();
    }
}

/// A reader: takes snapshots, reads every record of each twice (with a pause between, so a
/// reused page would show), and reports each checked snapshot, or the first wrong one.
#[test]
fn soak_reader_child() {
    let Ok(path) = std::env::var(READER_ENV) else {
        return;
    };
    let db = Database::open_read_only(Path::new(&path)).unwrap();
    let mut out = std::io::stdout().lock();
    let mut seen = 0u64;
    loop {
        match check_one(&db, seen) {
            Ok(Some(i)) => {
                seen += 1;
                writeln!(out, "checked {i}").unwrap();
                out.flush().unwrap();
            }
            Ok(None) => {}
            Err(why) => {
                writeln!(out, "BAD {why}").unwrap();
                out.flush().unwrap();
                std::process::exit(3);
            }
        }
    }
}

/// One snapshot, read whole twice: its counter, or what was wrong with it.
fn check_one(db: &Database, seen: u64) -> Result<Option<u64>, String> {
    let r = db
        .try_begin_read()
        .map_err(|e| format!("begin_read: {e}"))?;
    let t = r.meta().txn_id;
    let c = r
        .get_record("counter")
        .map_err(|e| format!("snapshot {t}: counter: {e}"))?;
    let Some(c) = c else { return Ok(None) };
    let i = u64::from_le_bytes(c.data[..8].try_into().unwrap());
    for pass in 0..2 {
        for j in 0..RECORDS {
            let what = format!("snapshot {t} (counter {i}) record r{j} pass {pass}");
            let rec = r
                .get_record(&format!("r{j}"))
                .map_err(|e| format!("{what}: {e}"))?
                .ok_or_else(|| format!("{what}: missing"))?;
            let got = u64::from_le_bytes(rec.data[..8].try_into().unwrap());
            let blob = r.blob(rec.blobs[0]).map_err(|e| format!("{what}: {e}"))?;
            if got != i || blob != &pattern(i, j)[..] {
                return Err(format!("{what}: holds {got}, blob of {} bytes", blob.len()));
            }
        }
        std::thread::sleep(Duration::from_millis(1 + (seen % 4)));
    }
    Ok(Some(i))
}

struct Kid {
    child: Child,
    lines: std::sync::mpsc::Receiver<String>,
}

fn spawn(env: &str, path: &Path) -> Kid {
    let test = if env == WRITER_ENV {
        "soak_writer_child"
    } else {
        "soak_reader_child"
    };
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["--exact", test, "--nocapture", "--test-threads=1"])
        .env(env, path)
        .stdout(Stdio::piped())
        // A child's panic message reaches the test's output (it is the evidence).
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let (tx, lines) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for l in BufReader::new(stdout).lines().map_while(Result::ok) {
            if tx.send(l).is_err() {
                break;
            }
        }
    });
    Kid { child, lines }
}

/// Drains a child's lines: the last committed counter (writer), checked snapshots (reader),
/// and any wrong one.
fn drain(k: &Kid, committed: &mut Option<u64>, checked: &mut u64, bad: &mut Vec<String>) {
    while let Ok(l) = k.lines.try_recv() {
        if let Some(n) = l.strip_prefix("committed ") {
            *committed = n.trim().parse().ok();
        } else if l.starts_with("checked ") {
            *checked += 1;
        } else if l.starts_with("BAD") {
            bad.push(l);
        }
    }
}

fn kill(k: &mut Kid) {
    let _ = k.child.kill();
    let _ = k.child.wait();
}

#[test]
fn readers_beside_a_writer_across_processes_with_kills() {
    if std::env::var(WRITER_ENV).is_ok() || std::env::var(READER_ENV).is_ok() {
        return;
    }
    let secs: f64 = std::env::var("MOCAPDB_SOAK_SECS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(4.0);
    let dir = std::env::temp_dir().join(format!("mocapdb-soak-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("soak.mocapdb");
    drop(Database::create(&path).unwrap());
    let mut writer = spawn(WRITER_ENV, &path);
    let mut readers: Vec<Kid> = (0..3).map(|_| spawn(READER_ENV, &path)).collect();
    let (mut committed, mut checked, mut bad) = (None, 0u64, Vec::new());
    let (mut writer_kills, mut reader_kills) = (0, 0);
    let mut rng = 0x9E37_79B9_7F4A_7C15u64;
    let start = Instant::now();
    while start.elapsed().as_secs_f64() < secs {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        std::thread::sleep(Duration::from_millis(20 + rng % 180));
        drain(&writer, &mut committed, &mut checked, &mut bad);
        for r in &mut readers {
            drain(r, &mut committed, &mut checked, &mut bad);
            if let Ok(Some(status)) = r.child.try_wait() {
                drain(r, &mut committed, &mut checked, &mut bad);
                bad.push(format!("a reader died on its own: {status}"));
                *r = spawn(READER_ENV, &path);
            }
        }
        match rng % 4 {
            0 => {
                kill(&mut writer);
                drain(&writer, &mut committed, &mut checked, &mut bad);
                writer_kills += 1;
                writer = spawn(WRITER_ENV, &path);
            }
            1 => {
                let k = (rng >> 8) as usize % readers.len();
                kill(&mut readers[k]);
                reader_kills += 1;
                readers[k] = spawn(READER_ENV, &path);
            }
            _ => {}
        }
    }
    kill(&mut writer);
    drain(&writer, &mut committed, &mut checked, &mut bad);
    for r in &mut readers {
        kill(r);
        drain(r, &mut committed, &mut checked, &mut bad);
    }
    assert!(bad.is_empty(), "wrong snapshots: {bad:?}");
    let db = Database::open(&path).unwrap();
    let last = counter(&db.begin_read());
    let report = db.check();
    assert!(report.is_clean(), "{:?}", report.problems);
    eprintln!(
        "soak: {secs} s, {checked} snapshots checked, last commit reported {committed:?}, file at {last:?}, {writer_kills} writer and {reader_kills} reader SIGKILLs"
    );
    assert!(checked > 0, "the readers read");
    let committed = committed.expect("the writer committed");
    assert!(
        last.is_some_and(|l| l >= committed),
        "a reported commit was lost: reported {committed}, file at {last:?}"
    );
    let table = mocapdb_storage::readers::table_dir(&path);
    drop(db);
    let left: Vec<_> = std::fs::read_dir(&table)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("slot-"))
        .collect();
    // Slots of killed readers are reclaimed by the writer; those of the last round may
    // remain (no writer came after them), and are reclaimed by the next.
    let w = Database::open(&path).unwrap();
    drop(w.begin_write().unwrap());
    let after: Vec<_> = std::fs::read_dir(&table)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("slot-"))
        .collect();
    assert_eq!(
        after.len(),
        1,
        "only the live handle's slot: {after:?} (before: {left:?})"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
