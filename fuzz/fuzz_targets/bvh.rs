//! The BVH reader never panics and never allocates more than the input can justify; what it
//! accepts survives a write and a re-read.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mocapdb::formats::{BvhOptions, parse_bvh, to_bvh_string};

fuzz_target!(|data: &[u8]| {
    let strict = parse_bvh(data, "fuzz", "fuzz.bvh", BvhOptions::default());
    let lenient = parse_bvh(data, "fuzz", "fuzz.bvh", BvhOptions { lenient_frame_count: true });
    if let Ok(b) = strict {
        let text = to_bvh_string(&b.motion);
        let again = parse_bvh(text.as_bytes(), "fuzz", "re", BvhOptions::default());
        let again = again.expect("an accepted file re-reads after writing");
        assert_eq!(again.motion.skeleton(), b.motion.skeleton());
        assert_eq!(again.motion.frame_count(), b.motion.frame_count());
    }
    let _ = lenient;
});
