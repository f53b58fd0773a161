//! The query parser never panics, its errors point inside the text, and whatever it accepts
//! prints as text that parses back to the same statements.
//! The body is `mocapdb_tests::fuzz::query`, which `tests/tests/fuzz_replay.rs` also replays on
//! stable in every `cargo test`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| mocapdb_tests::fuzz::query(data));
