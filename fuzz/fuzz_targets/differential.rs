//! The index plan answers exactly what the scan plan does: a small random database of series,
//! a random query clip, measure, band, stretch, k and WITHIN, and random segment length.
//! The body is `mocapdb_tests::fuzz::differential`, which `tests/tests/fuzz_replay.rs` also replays on
//! stable in every `cargo test`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| mocapdb_tests::fuzz::differential(data));
