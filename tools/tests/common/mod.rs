//! What the binary's tests share: running `mocapdb` and reading what it printed.
#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};

/// Runs `mocapdb` with `args` to the end.
pub fn mocapdb(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mocapdb"))
        .args(args)
        .output()
        .unwrap()
}

/// Its stdout and stderr as text.
pub fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// A path as an argument.
pub fn s(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

/// `mocapdb check db` exits 0 (clean); `context` says when, should it not.
pub fn assert_checks_clean(db: &Path, context: &str) {
    let o = mocapdb(&["check", &s(db)]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{context}: {}",
        String::from_utf8_lossy(&o.stdout)
    );
}
