//! Issue 19, item 11: reading and writing a BVH takes memory in proportion to its `f32` data,
//! not to its text. Measured by a counting allocator (the peak of live heap bytes), so the
//! figure is exact and the same on every machine.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs, unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every call is forwarded to the system allocator unchanged; the counters only
// observe sizes.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let now = LIVE.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
        PEAK.fetch_max(now, Ordering::Relaxed);
        // SAFETY: the caller's contract for `alloc` is passed on as it is.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        // SAFETY: `ptr` came from `System.alloc` with this layout (above).
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Held by each test for its whole run: the counters are global, and tests run in threads.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The peak of live heap bytes while `f` runs, above what was live before it.
fn peak_of<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let base = LIVE.load(Ordering::Relaxed);
    PEAK.store(base, Ordering::Relaxed);
    let out = f();
    (out, PEAK.load(Ordering::Relaxed) - base)
}

#[test]
fn a_bvh_is_read_and_written_in_memory_proportional_to_its_values() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let d = std::env::temp_dir().join(format!("mocapdb-bvhmem-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let path = d.join("long.bvh");
    let take = mocapdb_tests::synthetic_take(300.0, 5, "long");
    let data = take.curves().len() * 4;
    mocapdb::formats::write_bvh(&take, &path).unwrap();
    drop(take);
    let text = std::fs::metadata(&path).unwrap().len() as usize;
    assert!(
        text > 2 * data,
        "the text ({text}) is larger than the values ({data})"
    );
    let (read, peak) = peak_of(|| mocapdb::formats::read_bvh(&path, Default::default()).unwrap());
    eprintln!("read: {data} bytes of f32 from {text} bytes of text, peak {peak} bytes");
    assert!(
        peak <= data * 3 / 2 + (2 << 20),
        "reading took {peak} bytes for {data} bytes of values ({text} of text)"
    );
    let out = d.join("copy.bvh");
    let ((), peak) = peak_of(|| mocapdb::formats::write_bvh(&read.motion, &out).unwrap());
    eprintln!("write: peak {peak} bytes");
    assert!(peak <= 4 << 20, "writing took {peak} bytes: it must stream");
    assert_eq!(
        std::fs::read(&out).unwrap(),
        std::fs::read(&path).unwrap(),
        "the copy is the same text"
    );
    std::fs::remove_dir_all(&d).unwrap();
}

/// Importing a long take (and inspecting it) derives and stores its feature spaces in memory
/// a few times its `f32` values: the blobs go to the file as they are written, `positions` is
/// derived only where it is stored or shown, and the canonical body's points are `f32`.
#[test]
fn a_long_take_is_imported_and_inspected_in_a_few_times_its_values() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let d = std::env::temp_dir().join(format!("mocapdb-importmem-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let path = d.join("long.bvh");
    let mut take = mocapdb_tests::synthetic_take(1200.0, 5, "long");
    // At 120 fps, as most captures are: the body space is resampled to 30 fps.
    take.set_frame_time(1.0 / 120.0).unwrap();
    let data = take.curves().len() * 4;
    mocapdb::formats::write_bvh(&take, &path).unwrap();
    drop(take);
    let db = mocapdb::database::MotionDb::create(&d.join("db.mocapdb")).unwrap();
    let (imported, peak) = peak_of(|| {
        db.execute_text(&format!("IMPORT '{}'", path.display()))
            .unwrap()
    });
    drop(imported);
    eprintln!(
        "import: {data} bytes of f32, peak {peak} bytes ({:.2}x)",
        peak as f64 / data as f64
    );
    // Was 7x before the blobs went to the file as written, `positions` was left underived
    // and the body's points were `f32`: now the parsed take (1x), `rotations` (1.8x) and the
    // body's points (0.9x).
    assert!(
        peak <= data * 9 / 2,
        "importing took {peak} bytes for {data} bytes of values"
    );
    let loaded = mocapdb::formats::read_bvh(&path, Default::default()).unwrap();
    let (overview, peak) = peak_of(|| mocapdb::features::FeatureOverview::of(&loaded.motion));
    eprintln!(
        "inspect: peak {peak} bytes ({:.2}x)",
        peak as f64 / data as f64
    );
    assert!(overview.columns(mocapdb::FeatureSpace::Positions) > 0);
    assert!(
        peak <= data * 7 / 2,
        "inspecting took {peak} bytes for {data} bytes of values"
    );
    std::fs::remove_dir_all(&d).unwrap();
}
