//! The fuzz targets' short form on stable: each target's body (`mocapdb_tests::fuzz`) runs on
//! the committed seed corpus of `fuzz/corpus/<target>/` and on deterministic mutations of it
//! (bit flips, random bytes, deletions, insertions, duplicated runs, truncations), so every
//! `cargo test` exercises what cargo-fuzz explores at length on nightly.
//! `MOCAPDB_FUZZ_REPLAY` sets the mutations per target (default 2000).
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb_storage::sim::SimRng;
use std::path::Path;

fn seeds(target: &str) -> Vec<Vec<u8>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../fuzz/corpus")
        .join(target);
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok())
        .filter(|e| {
            // The committed seeds, not the hash-named entries a local fuzzer may have added.
            let n = e.file_name().to_string_lossy().into_owned();
            let hashed = n.len() == 40 && n.bytes().all(|b| b.is_ascii_hexdigit());
            !(hashed || n.starts_with('.'))
        })
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    out.sort();
    assert!(!out.is_empty(), "no seeds in {}", dir.display());
    out.into_iter().map(|(_, b)| b).collect()
}

fn mutate(rng: &mut SimRng, input: &[u8]) -> Vec<u8> {
    let mut v = input.to_vec();
    for _ in 0..1 + rng.below(4) {
        let len = v.len() as u64;
        match rng.below(6) {
            0 if len > 0 => {
                let i = rng.below(len) as usize;
                v[i] ^= 1 << rng.below(8);
            }
            1 if len > 0 => {
                let i = rng.below(len) as usize;
                v[i] = rng.next_u64() as u8;
            }
            2 if len > 1 => {
                let a = rng.below(len) as usize;
                let b = (a + 1 + rng.below(16) as usize).min(v.len());
                v.drain(a..b);
            }
            3 => {
                let at = rng.below(len + 1) as usize;
                let bytes: Vec<u8> = (0..1 + rng.below(8))
                    .map(|_| rng.next_u64() as u8)
                    .collect();
                v.splice(at..at, bytes);
            }
            4 if len > 1 => {
                let a = rng.below(len) as usize;
                let b = (a + 1 + rng.below(64) as usize).min(v.len());
                let run = v[a..b].to_vec();
                let at = rng.below(v.len() as u64 + 1) as usize;
                v.splice(at..at, run);
            }
            _ if len > 0 => v.truncate(rng.below(len) as usize),
            _ => v.push(rng.next_u64() as u8),
        }
    }
    v
}

fn replay(target: &str, body: fn(&[u8])) {
    replay_with(target, body, Vec::new());
}

/// [`replay`] with extra seeds (the shared sample files, read by path, never copied).
fn replay_with(target: &str, body: fn(&[u8]), extra: Vec<Vec<u8>>) {
    let rounds = mocapdb_tests::knob("MOCAPDB_FUZZ_REPLAY", 2000);
    let mut corpus = seeds(target);
    corpus.extend(extra);
    for s in &corpus {
        body(s);
    }
    let mut rng = SimRng::new(0xF0 ^ target.len() as u64);
    for _ in 0..rounds {
        let seed = &corpus[rng.below(corpus.len() as u64) as usize];
        body(&mutate(&mut rng, seed));
    }
    eprintln!(
        "{target}: {} seeds and {rounds} mutations replayed",
        corpus.len()
    );
}

#[test]
fn bvh() {
    replay("bvh", mocapdb_tests::fuzz::bvh);
}

#[test]
fn amc() {
    replay("amc", mocapdb_tests::fuzz::amc);
}

#[test]
fn db_open() {
    replay("db_open", mocapdb_tests::fuzz::db_open);
}

#[test]
fn record() {
    replay("record", mocapdb_tests::fuzz::record);
}

#[test]
fn query() {
    replay("query", mocapdb_tests::fuzz::query);
}

#[test]
fn differential() {
    replay("differential", mocapdb_tests::fuzz::differential);
}

/// The shared FBX or glTF samples (`../shared/formats`) as seeds, when present.
fn shared_seeds(exts: &[&str]) -> Vec<Vec<u8>> {
    let Some(dir) = mocapdb_tests::shared_dir("formats") else {
        return Vec::new();
    };
    exts.iter()
        .flat_map(|e| mocapdb_tests::files_with_ext(&dir, e))
        .map(|p| std::fs::read(p).unwrap())
        .collect()
}

#[test]
fn fbx() {
    replay_with("fbx", mocapdb_tests::fuzz::fbx, shared_seeds(&["fbx"]));
}

#[test]
fn gltf() {
    replay_with(
        "gltf",
        mocapdb_tests::fuzz::gltf,
        shared_seeds(&["glb", "gltf"]),
    );
}
