//! Damaged files: flipped bits and truncation are reported with the page, never a panic.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb_storage::sim::SimRng;
use mocapdb_storage::{Database, Error, MemBackend, Query, Record, Rect, check};

const PAGE: usize = 4096;

fn sample_db() -> Vec<u8> {
    let mem = MemBackend::new();
    let db = Database::create_with(Box::new(mem.reopen())).unwrap();
    for t in 0..6u64 {
        let mut w = db.begin_write().unwrap();
        for k in 0..120u64 {
            let x = ((t * 131 + k * 17) % 900) as f32;
            let mut p = [0u8; 16];
            p[..8].copy_from_slice(&(t * 1000 + k).to_le_bytes());
            w.rtree_insert(Rect::new(x, x + 5.0, k as f32, k as f32 + 2.0).unwrap(), p)
                .unwrap();
        }
        let b = w.write_f32_blob(&vec![t as f32; 3000]).unwrap();
        w.put_record(
            &format!("m{t}"),
            &Record {
                data: vec![t as u8; 40],
                blobs: vec![b],
            },
        )
        .unwrap();
        w.commit().unwrap();
    }
    mem.to_vec()
}

/// Opens and exercises a damaged image; returns whether anything noticed the damage.
fn probe(img: &[u8]) -> bool {
    let report = check(&MemBackend::from_bytes(img));
    let noticed_by_check = !report.is_clean();
    let opened = Database::open_with(Box::new(MemBackend::from_bytes(img)), false);
    let mut noticed_by_use = false;
    match opened {
        Err(_) => noticed_by_use = true,
        Ok(db) => {
            let r = std::sync::Arc::new(db.begin_read());
            let everything = Rect::new(-1e9, 1e9, -1e9, 1e9).unwrap();
            noticed_by_use |= r.rtree_search(&everything, Query::Overlaps).is_err();
            match r.record_names() {
                Err(_) => noticed_by_use = true,
                Ok(names) => {
                    for n in names {
                        match r.get_record(&n) {
                            Ok(Some(rec)) => {
                                for &b in &rec.blobs {
                                    let bad = r.blob(b).is_err();
                                    // A held-open blob verifies exactly what a read does,
                                    // and so does a lazy one read in full.
                                    assert_eq!(r.open_f32(b).is_err(), bad, "blob {b}");
                                    let lazy = r
                                        .open_f32_lazy(b)
                                        .and_then(|l| l.read(0, l.len()).map(|_| ()));
                                    assert_eq!(lazy.is_err(), bad, "lazy blob {b}");
                                    noticed_by_use |= bad;
                                }
                            }
                            _ => noticed_by_use = true,
                        }
                    }
                }
            }
        }
    }
    if noticed_by_use {
        assert!(
            noticed_by_check || report.unreadable,
            "use found damage the checker missed"
        );
    }
    noticed_by_check
}

#[test]
fn flipped_bits_are_found_and_named() {
    let img = sample_db();
    let clean = check(&MemBackend::from_bytes(&img));
    assert!(clean.is_clean(), "{:#?}", clean.problems);
    let meta = clean.meta.unwrap();
    let free: std::collections::HashSet<u64> = clean.free_pages.iter().copied().collect();
    let pages = img.len() / PAGE;
    let mut rng = SimRng::new(99);
    let (mut tried, mut detected) = (0, 0);
    for page in 0..pages as u64 {
        for _ in 0..4 {
            let mut bad = img.clone();
            let at = page as usize * PAGE + rng.below(PAGE as u64) as usize;
            bad[at] ^= 1 << rng.below(8);
            tried += 1;
            let noticed = probe(&bad);
            let older_slot = page == 1 + ((meta.txn_id + 1) % 2);
            let newest_slot = page == 1 + (meta.txn_id % 2);
            let in_use =
                page < meta.page_count && !free.contains(&page) && !older_slot && !newest_slot;
            if newest_slot {
                // Indistinguishable from a meta write torn by a crash: the file opens at the
                // previous commit, and the checker shows the slot as invalid.
                let r = check(&MemBackend::from_bytes(&bad));
                let s = &r.slots[page as usize - 1];
                assert!(
                    s.starts_with("invalid") || !r.is_clean(),
                    "slot {page}: {s}"
                );
                detected += 1;
            }
            if in_use {
                assert!(
                    noticed,
                    "a flip at byte {at} of live page {page} went unnoticed"
                );
                let r = check(&MemBackend::from_bytes(&bad));
                assert!(
                    r.problems.iter().any(|p| p.page.is_some()),
                    "the report names a page: {:#?}",
                    r.problems
                );
                detected += 1;
            }
        }
    }
    eprintln!("corruption test: {tried} bit flips, {detected} in live pages, all detected");
}

#[test]
fn truncation_is_an_error_not_a_crash() {
    let img = sample_db();
    let mut tried = 0;
    for len in (0..img.len())
        .step_by(1531)
        .chain([0, 1, PAGE - 1, PAGE, 3 * PAGE, img.len() - 1])
    {
        let cut = &img[..len];
        tried += 1;
        let opened = Database::open_with(Box::new(MemBackend::from_bytes(cut)), false);
        if len < img.len() {
            assert!(
                opened.is_err(),
                "a file cut to {len} of {} bytes opened",
                img.len()
            );
        }
        let r = check(&MemBackend::from_bytes(cut));
        assert!(!r.is_clean());
    }
    let e = Database::open_with(Box::new(MemBackend::from_bytes(&img[..100])), false).unwrap_err();
    assert!(matches!(e, Error::NotADatabase(_)), "{e}");
    eprintln!("truncation test: {tried} lengths");
}

#[test]
fn foreign_and_future_files_are_refused() {
    let e = Database::open_with(
        Box::new(MemBackend::from_bytes(&vec![7u8; 5 * PAGE])),
        false,
    )
    .unwrap_err();
    assert!(matches!(e, Error::NotADatabase(_)), "{e}");
    let mut img = sample_db();
    // Format version lives at body offset 16 of page 0 (after the 16-byte magic field).
    img[32 + 16] = 9;
    let e = Database::open_with(Box::new(MemBackend::from_bytes(&img)), false).unwrap_err();
    assert!(
        matches!(
            e,
            Error::UnsupportedVersion {
                found: 9,
                supported: 2
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("newer than this build supports"));
}

#[test]
fn random_bytes_never_panic() {
    let mut rng = SimRng::new(5);
    let img = sample_db();
    for round in 0..300 {
        let mut bad = img.clone();
        // Scramble a run of bytes somewhere, sometimes in the headers.
        let start = if round % 3 == 0 {
            rng.below(3 * PAGE as u64)
        } else {
            rng.below(img.len() as u64)
        } as usize;
        for b in bad.iter_mut().skip(start).take(1 + rng.below(200) as usize) {
            *b = rng.next_u64() as u8;
        }
        let _ = probe(&bad);
    }
}
