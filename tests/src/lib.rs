//! Shared helpers of the end-to-end tests (see `tests/tests/`).
//!
//! Real motion-capture data lives outside the repository, in `../shared/mocap` and
//! `../shared/mocap-holdout` beside the checkout (override with `MOCAPDB_SHARED=/path/to/shared`).
//! Tests that need it call [`shared_dir`]: when the folder is missing they print a clear
//! "skipped" line and pass, unless `MOCAPDB_REQUIRE_SHARED=1` (set by `.ci/run`), in which case
//! they fail loudly.

#![forbid(unsafe_code)]

pub mod fuzz;
pub mod retrieval;
pub mod workload;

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

/// A numeric knob from the environment (`default` when unset or unparsable): how the long
/// forms of the crash, soak and fuzz-replay tests are asked for.
pub fn knob(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// A generated take of `seconds` at 30 fps from `seed`, named `name`: the unit tests' motion.
pub fn synthetic_take(seconds: f64, seed: u64, name: &str) -> mocapdb::Motion {
    mocapdb::synthetic::generate(&mocapdb::synthetic::Config {
        seconds,
        fps: 30.0,
        seed,
        name: name.into(),
        ..Default::default()
    })
    .motion
}

/// Property-test case count: `default`, or `MOCAPDB_PROPTEST_CASES` when set (the knob for
/// longer runs; `.ci/run` keeps the defaults so CI stays bounded).
pub fn proptest_cases(default: u32) -> u32 {
    std::env::var("MOCAPDB_PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// A three-bone ASF skeleton (root, hip, femur with 3 dofs, tibia with 1), for small AMC tests.
pub const TINY_ASF: &str = "# comment\r\n:version 1.10\r\n:name tiny\r\n:units\r\n  mass 1.0\r\n  length 0.45\r\n  angle deg\r\n:root\r\n   order TX TY TZ RX RY RZ\r\n   axis XYZ\r\n   position 0 0 0\r\n   orientation 0 0 0\r\n:bonedata\r\n  begin\r\n     id 1\r\n     name hip\r\n     direction 1 0 0\r\n     length 2\r\n     axis 0 0 0 XYZ\r\n  end\r\n  begin\r\n     id 2\r\n     name femur\r\n     direction 0 -1 0\r\n     length 10\r\n     axis 0 0 90 XYZ\r\n     dof rx ry rz\r\n     limits (-160.0 20.0)\r\n            (-70.0 70.0)\r\n            (-60.0 70.0)\r\n  end\r\n  begin\r\n     id 3\r\n     name tibia\r\n     direction 0 -1 0\r\n     length 8\r\n     axis 0 0 0 XYZ\r\n     dof rx\r\n  end\r\n:hierarchy\r\n  begin\r\n    root hip\r\n    hip femur\r\n    femur tibia\r\n  end\r\n";

/// Rewrites the record `name` as `rec` the way the engine does, so that a test's deliberate
/// damage is the only thing wrong: the catalog summary is kept, naming `rec`'s blobs where it
/// named the old record's in the same place, and the R-tree entries that name the old record
/// (its blob in a payload's first 8 bytes) move to the new one.
pub fn put_record_in_step(
    w: &mut mocapdb_storage::WriteTxn,
    name: &str,
    rec: &mocapdb_storage::Record,
) -> mocapdb_storage::Result<()> {
    let Some(old) = w.entries()?.into_iter().find(|e| e.name == name) else {
        return Err(mocapdb_storage::Error::NotFound(name.to_string()));
    };
    let dims = w.rtree_dims();
    let hits = if dims == 0 {
        Vec::new()
    } else {
        let all = mocapdb_storage::Rect::from_bounds(&vec![(-f32::MAX, f32::MAX); dims])?;
        w.rtree_search(&all, mocapdb_storage::Query::Overlaps)?
    };
    let Some(before) = w.get_record(name)? else {
        return Err(mocapdb_storage::Error::NotFound(name.to_string()));
    };
    let moved = |b: mocapdb_storage::BlobId| {
        let i = before.blobs.iter().position(|&x| x == b)?;
        rec.blobs.get(i).copied()
    };
    let summary = match mocapdb::database::summary::Summary::decode(&old.summary) {
        Ok(Some(s)) => s.moved(&moved).map(|s| s.encode()).unwrap_or_default(),
        _ => old.summary.clone(),
    };
    let new = w.put_record_with(name, rec, &summary)?;
    for (rect, p) in hits {
        if p[..8] == old.record.blob.to_le_bytes() {
            w.rtree_delete(&rect, &p)?;
            let mut moved = p;
            moved[..8].copy_from_slice(&new.blob.to_le_bytes());
            w.rtree_insert(rect, moved)?;
        }
    }
    Ok(())
}
