//! Several `mocapdb` processes on one database at once, as issue 19 describes a user doing:
//! two shells stay open while an import commits and one-shot queries and checks run; each
//! sees a consistent state, and writes from any of them are seen by the others.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

mod common;
use common::*;

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mocapdb-conc-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// An open `mocapdb shell` driven through its stdin, as a script would drive it.
struct Shell {
    child: Child,
    stdin: Option<ChildStdin>,
    lines: Receiver<String>,
}

impl Shell {
    fn open(db: &Path) -> Shell {
        let mut child = Command::new(env!("CARGO_BIN_EXE_mocapdb"))
            .args(["shell", &s(db)])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let stdin = child.stdin.take();
        let (tx, lines) = channel();
        for out in [
            Box::new(child.stdout.take().unwrap()) as Box<dyn std::io::Read + Send>,
            Box::new(child.stderr.take().unwrap()),
        ] {
            let tx = tx.clone();
            std::thread::spawn(move || {
                for l in BufReader::new(out).lines().map_while(Result::ok) {
                    if tx.send(l).is_err() {
                        break;
                    }
                }
            });
        }
        Shell {
            child,
            stdin,
            lines,
        }
    }

    /// Runs `statement` and returns its output up to the line that contains `until`.
    fn run(&mut self, statement: &str, until: &str) -> Vec<String> {
        // What the last statement printed after its marker line.
        while self.lines.recv_timeout(Duration::from_millis(50)).is_ok() {}
        let stdin = self.stdin.as_mut().unwrap();
        writeln!(stdin, "{statement}").unwrap();
        stdin.flush().unwrap();
        let start = Instant::now();
        let mut got = Vec::new();
        while start.elapsed() < Duration::from_secs(60) {
            if let Ok(l) = self.lines.recv_timeout(Duration::from_millis(100)) {
                let done = l.contains(until);
                got.push(l);
                if done {
                    return got;
                }
            }
        }
        panic!("no '{until}' after {statement}: {got:?}");
    }

    /// The number of motions `SHOW MOTIONS` lists.
    fn motions(&mut self) -> usize {
        let out = self.run("SHOW MOTIONS;", "motion(s)");
        let n = count(out.last().unwrap());
        for _ in 0..n {
            self.lines.recv_timeout(Duration::from_secs(60)).unwrap();
        }
        n
    }

    fn close(mut self) {
        drop(self.stdin.take());
        let status = self.child.wait().unwrap();
        assert!(status.success(), "the shell ended with {status}");
    }
}

/// `N motion(s)` → N.
fn count(line: &str) -> usize {
    line.split_whitespace().next().unwrap().parse().unwrap()
}

#[test]
fn two_shells_a_query_and_a_check_beside_an_import() {
    let d = dir("shells");
    let db = d.join("db.mocapdb");
    let takes: Vec<PathBuf> = (1..=5).map(|i| d.join(format!("t{i}.bvh"))).collect();
    for (i, t) in takes.iter().enumerate() {
        let seed = (i + 1).to_string();
        let o = mocapdb(&["generate", &s(t), "--seconds", "60", "--seed", &seed]);
        assert!(o.status.success());
    }
    assert!(
        mocapdb(&["import", &s(&db), &s(&takes[0])])
            .status
            .success()
    );
    let mut a = Shell::open(&db);
    let mut b = Shell::open(&db);
    assert_eq!(a.motions(), 1);
    assert_eq!(b.motions(), 1);
    // An import commits (a transaction per file, so states with 2..5 motions appear) while
    // both shells stay open; one-shot queries and checks run meanwhile.
    let mut import = Command::new(env!("CARGO_BIN_EXE_mocapdb"))
        .arg("import")
        .arg(&db)
        .args(&takes[1..])
        .env("MOCAPDB_IMPORT_BATCH_BYTES", "1")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (mut queries, mut checks) = (0, 0);
    loop {
        let finished = import.try_wait().unwrap().is_some();
        let o = mocapdb(&["query", &s(&db), "SHOW MOTIONS"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let out = String::from_utf8_lossy(&o.stdout);
        let n = count(out.lines().next().unwrap());
        assert!((1..=5).contains(&n), "a state between the commits: {out}");
        queries += 1;
        assert_checks_clean(&db, "check beside a writer");
        checks += 1;
        let in_a = a.motions();
        assert!(
            (n..=5).contains(&in_a),
            "the shell sees the newest state: {in_a} < {n}"
        );
        if finished {
            break;
        }
    }
    let status = import.wait().unwrap();
    assert!(status.success(), "the import beside two shells");
    eprintln!("{queries} queries and checks ran while the import committed");
    assert!(queries >= 1 && checks >= 1);
    assert_eq!(a.motions(), 5);
    assert_eq!(b.motions(), 5);
    // Either shell writes (it is a reader until then); the other sees it.
    let out = b.run("DELETE MOTION t5;", "t5");
    assert!(out.iter().any(|l| l.contains("deleted t5")), "{out:?}");
    assert_eq!(a.motions(), 4);
    let out = a.run("MATCH t1[30:90] LIMIT 3;", "match(es)");
    assert!(
        out.last().unwrap().contains("3 match(es) from 4 motion(s)"),
        "{out:?}"
    );
    // A compaction needs the database to itself: refused while the shells are open.
    let o = mocapdb(&["compact", &s(&db)]);
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("close them"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    a.close();
    b.close();
    assert!(mocapdb(&["compact", &s(&db)]).status.success());
    assert_checks_clean(&db, "after the compaction");
    std::fs::remove_dir_all(&d).unwrap();
}

/// Runs `mount` with `args`; false (and why) where this machine does not allow it.
fn mount(args: &[&str]) -> Result<(), String> {
    let o = Command::new("mount")
        .args(args)
        .output()
        .map_err(|e| e.to_string())?;
    if o.status.success() {
        Ok(())
    } else {
        Err(String::from_utf8_lossy(&o.stderr).trim().to_string())
    }
}

#[test]
fn a_database_on_a_read_only_file_system_is_read() {
    let d = dir("rofs");
    let m = d.join("mnt");
    std::fs::create_dir_all(&m).unwrap();
    if let Err(why) = mount(&["-t", "tmpfs", "-o", "size=16m", "tmpfs", &s(&m)]) {
        eprintln!("skipped: cannot mount a file system here to make it read-only ({why})");
        return;
    }
    let take = d.join("take.bvh");
    let db = m.join("db.mocapdb");
    assert!(
        mocapdb(&["generate", &s(&take), "--seconds", "5"])
            .status
            .success()
    );
    assert!(mocapdb(&["import", &s(&db), &s(&take)]).status.success());
    // A fresh copy without its reader table: nothing on the read-only mount can be created.
    std::fs::remove_dir_all(m.join("db.mocapdb.readers")).unwrap();
    let remounted = mount(&["-o", "remount,ro", &s(&m)]);
    let outcome = std::panic::catch_unwind(|| {
        remounted.unwrap();
        let o = mocapdb(&["query", &s(&db), "SHOW MOTIONS"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(String::from_utf8_lossy(&o.stdout).starts_with("1 motion(s)"));
        let o = mocapdb(&["query", &s(&db), "MATCH take[10:40] LIMIT 2"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_checks_clean(&db, "on the read-only mount");
        let o = mocapdb(&["query", &s(&db), "DELETE MOTION take"]);
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("read-only"), "{err}");
    });
    let _ = Command::new("umount").arg(&m).status();
    outcome.unwrap();
    std::fs::remove_dir_all(&d).unwrap();
}

/// The motion names `SHOW MOTIONS` lists (one snapshot).
fn listed(db: &Path) -> Result<Vec<String>, String> {
    let o = mocapdb(&["query", &s(db), "SHOW MOTIONS"]);
    if !o.status.success() {
        return Err(String::from_utf8_lossy(&o.stderr).into_owned());
    }
    Ok(String::from_utf8_lossy(&o.stdout)
        .lines()
        .skip(1)
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .collect())
}

/// Reader processes beside a writer of the engine's statements (import, EDIT, UNDO, DELETE,
/// and compaction, refused while a reader has the file open and otherwise making the next
/// readers wait), with SIGKILLs of the writer's commands: every listing a reader sees is one
/// the writer committed. Length: `MOCAPDB_SOAK_SECS` (default 6 s).
#[test]
fn readers_beside_an_engine_writer_see_only_committed_states() {
    let secs: f64 = std::env::var("MOCAPDB_SOAK_SECS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(6.0);
    let d = dir("engine-soak");
    let db = d.join("db.mocapdb");
    let template = d.join("template.bvh");
    assert!(
        mocapdb(&["generate", &s(&template), "--seconds", "20"])
            .status
            .success()
    );
    assert!(
        mocapdb(&["import", &s(&db), &s(&template), "--as", "base"])
            .status
            .success()
    );
    // Every listing the database held at a commit, as the writer goes.
    let states = std::sync::Arc::new(std::sync::Mutex::new(vec![listed(&db).unwrap()]));
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let readers: Vec<_> = (0..2)
        .map(|_| {
            let (db, states, stop) = (db.clone(), states.clone(), stop.clone());
            std::thread::spawn(move || {
                let (mut reads, mut bad) = (0, Vec::new());
                while !stop.load(std::sync::atomic::Ordering::SeqCst) {
                    // Taken before the read: a state committed meanwhile is added after.
                    let seen = match listed(&db) {
                        Ok(seen) => seen,
                        Err(e) => {
                            bad.push(format!("a read failed: {e}"));
                            continue;
                        }
                    };
                    reads += 1;
                    let known = states.lock().unwrap();
                    if !known.contains(&seen) {
                        // It may be the state being committed right now: look again later.
                        drop(known);
                        std::thread::sleep(Duration::from_millis(300));
                        if !states.lock().unwrap().contains(&seen) {
                            bad.push(format!("{seen:?}"));
                        }
                    }
                }
                (reads, bad)
            })
        })
        .collect();
    let start = Instant::now();
    let (mut round, mut kills, mut refused) = (0usize, 0, 0);
    while start.elapsed().as_secs_f64() < secs {
        round += 1;
        let copy = d.join(format!("m{round}.bvh"));
        std::fs::copy(&template, &copy).unwrap();
        let script = match round % 4 {
            0 => format!("IMPORT '{}'", s(&copy)),
            1 => "MATCH base[30:90] LIMIT 2; EDIT base[30:90] SET smooth(sigma = 2) REPLICATE TO $last".into(),
            2 => "UNDO".into(),
            _ => format!("DELETE MOTION m{}", round - 3),
        };
        let mut child = Command::new(env!("CARGO_BIN_EXE_mocapdb"))
            .args(["query", &s(&db), &script])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        if round % 3 == 0 {
            std::thread::sleep(Duration::from_millis(20 + (round as u64 * 37) % 200));
            if child.try_wait().unwrap().is_none() {
                let _ = child.kill();
                kills += 1;
            }
        }
        let _ = child.wait();
        if let Ok(now) = listed(&db) {
            let mut known = states.lock().unwrap();
            if !known.contains(&now) {
                known.push(now);
            }
        }
        if round % 10 == 0 {
            // Refused when a reader process has the file open at that moment; when it runs,
            // the readers that start meanwhile wait for it. Either way they see whole states.
            let o = mocapdb(&["compact", &s(&db)]);
            if !o.status.success() {
                refused += 1;
            }
        }
    }
    stop.store(true, std::sync::atomic::Ordering::SeqCst);
    let mut reads = 0;
    for r in readers {
        let (n, bad) = r.join().unwrap();
        reads += n;
        assert!(bad.is_empty(), "listings no commit made: {bad:?}");
    }
    assert_checks_clean(&db, "after the engine soak");
    eprintln!(
        "engine soak: {secs} s, {round} writer commands ({kills} SIGKILLed), {reads} reads, {refused} compactions refused"
    );
    assert!(reads > 0 && round > 3);
    std::fs::remove_dir_all(&d).unwrap();
}
