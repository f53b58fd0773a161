//! The BVH reader never panics and never allocates more than the input can justify; what it
//! accepts survives a write and a re-read.
//! The body is `mocapdb_tests::fuzz::bvh`, which `tests/tests/fuzz_replay.rs` also replays on
//! stable in every `cargo test`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| mocapdb_tests::fuzz::bvh(data));
