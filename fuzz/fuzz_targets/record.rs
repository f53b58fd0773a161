//! A motion record's bytes decode to an error or a document, never a panic, and a decoded
//! document prints as JSON that reads back the same.
//! The body is `mocapdb_tests::fuzz::record`, which `tests/tests/fuzz_replay.rs` also replays
//! on stable in every `cargo test`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| mocapdb_tests::fuzz::record(data));
