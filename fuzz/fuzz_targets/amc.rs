//! The ASF and AMC readers never panic on any input. The input is split at the first NUL
//! byte into an ASF part and an AMC part; when the ASF part is not a valid skeleton, a fixed
//! small skeleton is used so the AMC reader is still exercised.
//! The body is `mocapdb_tests::fuzz::amc`, which `tests/tests/fuzz_replay.rs` also replays on
//! stable in every `cargo test`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| mocapdb_tests::fuzz::amc(data));
