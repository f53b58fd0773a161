//! Arbitrary bytes opened as a database file: open, read everything reachable and run the
//! checker. Every outcome must be an `Ok` or an `Err`, never a panic, an abort or UB.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mocapdb_storage::{Database, MemBackend, Query, Rect, check};

fuzz_target!(|data: &[u8]| {
    let report = check(&MemBackend::from_bytes(data));
    let _ = report.is_clean();
    let Ok(db) = Database::open_with(Box::new(MemBackend::from_bytes(data)), false) else {
        return;
    };
    let r = db.begin_read();
    if let Ok(all) = Rect::new(-1e30, 1e30, -1e30, 1e30) {
        let _ = r.rtree_search(&all, Query::Overlaps);
        if let Ok(it) = r.rtree_best_first(|r| Some(f64::from(r.x_lo)), |r, _| Some(f64::from(r.x_lo))) {
            for x in it.take(10_000) {
                if x.is_err() {
                    break;
                }
            }
        }
    }
    if let Ok(names) = r.record_names() {
        for n in names.iter().take(1000) {
            if let Ok(Some(rec)) = r.get_record(n) {
                for b in rec.blobs.iter().take(100) {
                    let _ = r.blob(*b);
                }
            }
        }
    }
    drop(r);
    // Writing on top of whatever opened must fail cleanly or succeed.
    if let Ok(mut w) = db.begin_write() {
        if let Ok(rect) = Rect::new(0.0, 1.0, 0.0, 1.0) {
            let _ = w.rtree_insert(rect, [0; 16]);
        }
        let _ = w.commit();
    }
});
