//! Arbitrary bytes opened as a database file: open, read everything reachable and run the
//! checker. Every outcome must be an `Ok` or an `Err`, never a panic, an abort or UB.
//! The body is `mocapdb_tests::fuzz::db_open`, which `tests/tests/fuzz_replay.rs` also replays on
//! stable in every `cargo test`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| mocapdb_tests::fuzz::db_open(data));
