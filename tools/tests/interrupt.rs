//! Ctrl-C (issue 19, item 15): it cancels the running statement of `mocapdb query` (exit 130,
//! nothing written) and of an interactive `mocapdb shell`, whose session and result sets
//! survive; history is saved after every statement.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

mod common;
use common::*;

use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A database of three 2-minute takes: big enough that the slow query below runs for minutes.
fn slow_db(name: &str) -> (PathBuf, PathBuf) {
    let d = std::env::temp_dir().join(format!("mocapdb-int-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let db = d.join("db.mocapdb");
    let mut args = vec!["import".to_string(), s(&db)];
    for i in 1..=3 {
        let t = d.join(format!("t{i}.bvh"));
        let o = Command::new(env!("CARGO_BIN_EXE_mocapdb"))
            .args([
                "generate",
                &s(&t),
                "--seconds",
                "120",
                "--seed",
                &i.to_string(),
            ])
            .output()
            .unwrap();
        assert!(o.status.success());
        args.push(s(&t));
    }
    let o = Command::new(env!("CARGO_BIN_EXE_mocapdb"))
        .args(&args)
        .output()
        .unwrap();
    assert!(o.status.success());
    (d, db)
}

/// Minutes of work on this database (the scan plan over every stretched window).
const SLOW: &str = "MATCH t1[0:300] STRETCH 60% USING SCAN";

#[test]
fn ctrl_c_cancels_a_one_shot_query() {
    let (d, db) = slow_db("query");
    let child = Command::new(env!("CARGO_BIN_EXE_mocapdb"))
        .args(["query", &s(&db), SLOW])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(2));
    let sent = Instant::now();
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(
        err.contains("cancelled (Ctrl-C): nothing was changed"),
        "{err}"
    );
    assert!(sent.elapsed() < Duration::from_secs(10), "stopped at once");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn ctrl_c_in_the_shell_cancels_the_statement_and_keeps_the_session() {
    if Command::new("script").arg("--version").output().is_err() {
        eprintln!("skipped: `script` (util-linux), which gives the shell a terminal, is absent");
        return;
    }
    let (d, db) = slow_db("shell");
    let home = d.join("home");
    std::fs::create_dir_all(&home).unwrap();
    let cmd = format!("{} shell {}", env!("CARGO_BIN_EXE_mocapdb"), s(&db));
    let mut child = Command::new("script")
        .args(["-qec", &cmd, "/dev/null"])
        .env("HOME", &home)
        .env("TERM", "xterm")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    // Keys as a user types them: the line editor answers its cursor query first, and an
    // Enter sent with the text can be taken for part of that answer, so each goes alone.
    let mut type_keys = |keys: &str, wait: u64| {
        std::thread::sleep(Duration::from_millis(wait));
        stdin.write_all(keys.as_bytes()).unwrap();
        stdin.flush().unwrap();
    };
    type_keys("MATCH t2[0:60] LIMIT 2;", 2000);
    type_keys("\r", 500);
    type_keys(&format!("{SLOW};"), 2000);
    type_keys("\r", 500);
    type_keys("\u{3}", 3000);
    type_keys("SHOW $1;", 2000);
    type_keys("\r", 500);
    type_keys(".quit", 2000);
    type_keys("\r", 500);
    drop(stdin);
    let out = child.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).replace('\r', "");
    let cancelled = text
        .find("cancelled (Ctrl-C)")
        .unwrap_or_else(|| panic!("no cancel: {text}"));
    // $1 is printed again after the cancelled statement: the session survived it.
    assert!(
        text[cancelled..].contains("$1: 2 match(es)"),
        "{}",
        &text[cancelled..]
    );
    // History was saved after each statement, not only at the exit.
    let history = std::fs::read_to_string(home.join(".mocapdb_history")).unwrap_or_default();
    assert!(history.contains("STRETCH 60%"), "{history}");
    std::fs::remove_dir_all(&d).unwrap();
}
