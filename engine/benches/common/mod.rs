//! Finding the shared motion-capture files, for the benchmarks.
//!
//! Every bench binary compiles this module on its own and uses part of it.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// `../shared/mocap` beside the repository.
pub fn shared_mocap() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/mocap")
}

/// Every `.bvh` below `dir`, sorted (empty if the folder is missing).
pub fn bvh_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for p in entries.filter_map(|e| e.ok().map(|e| e.path())) {
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|e| e.eq_ignore_ascii_case("bvh")) {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}
