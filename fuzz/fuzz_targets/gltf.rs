//! The glTF/GLB reader never panics or crashes on any input; what it accepts survives a GLB write
//! and a re-read. The body is `mocapdb_tests::fuzz::gltf`, which `tests/tests/fuzz_replay.rs`
//! also replays on stable in every `cargo test` (with the shared sample files as extra seeds).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| mocapdb_tests::fuzz::gltf(data));
