//! Shared helpers of the end-to-end tests (see `tests/tests/`).
//!
//! Real motion-capture data lives outside the repository, in `../shared/mocap` and
//! `../shared/mocap-holdout` beside the checkout (override with `MOCAPDB_SHARED=/path/to/shared`).
//! Tests that need it call [`shared_dir`]: when the folder is missing they print a clear
//! "skipped" line and pass, unless `MOCAPDB_REQUIRE_SHARED=1` (set by `.ci/run`), in which case
//! they fail loudly.

#![forbid(unsafe_code)]

use std::path::{Path, PathBuf};

/// The `shared/` folder, or `None` (after printing why) when it is absent and not required.
///
/// # Panics
/// When the folder is absent and `MOCAPDB_REQUIRE_SHARED=1`.
pub fn shared_dir(sub: &str) -> Option<PathBuf> {
    let base = std::env::var_os("MOCAPDB_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared"));
    let dir = base.join(sub);
    if dir.is_dir() {
        return Some(dir);
    }
    let required = std::env::var("MOCAPDB_REQUIRE_SHARED").is_ok_and(|v| v == "1");
    assert!(
        !required,
        "MOCAPDB_REQUIRE_SHARED=1 but {} is missing: the real motion-capture data must be beside the checkout",
        dir.display()
    );
    eprintln!(
        "SKIPPED: {} is missing (set MOCAPDB_SHARED or place shared/ beside the checkout)",
        dir.display()
    );
    None
}

/// Every file under `dir` (recursively) whose extension is `ext` (case-insensitive), sorted.
pub fn files_with_ext(dir: &Path, ext: &str) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x.eq_ignore_ascii_case(ext)) {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// Property-test case count: `default`, or `MOCAPDB_PROPTEST_CASES` when set (the knob for
/// longer runs; `.ci/run` keeps the defaults so CI stays bounded).
pub fn proptest_cases(default: u32) -> u32 {
    std::env::var("MOCAPDB_PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}
