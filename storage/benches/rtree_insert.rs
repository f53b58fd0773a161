//! R-tree update cost against tree size: `cargo bench -p mocapdb-storage --bench rtree_insert`.
//!
//! For trees of 10^5, 10^6 and 10^7 entries (STR bulk-loaded into a file database), inserts
//! 10,000 random rectangles in one transaction and commits, 5 times, and prints the median
//! time per batch, per insert, and the pages written per insert. Sub-linear updates show as a
//! per-insert cost that grows with log N, not N. `MOCAPDB_BENCH_SIZES=100000,1000000` limits
//! the sizes.

use mocapdb_storage::{Database, Rect};
use std::time::Instant;

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    /// A rectangle shaped like a segment MBR: short in time (x), some spread in value (y).
    fn rect(&mut self) -> mocapdb_storage::Result<Rect> {
        let x = (self.next() % 10_000_000) as f32;
        let y = (self.next() % 100_000) as f32 / 10.0;
        let w = 16.0 + (self.next() % 16) as f32;
        let h = (self.next() % 500) as f32 / 10.0;
        Rect::new(x, x + w, y, y + h)
    }
}

fn payload(i: u64) -> [u8; 16] {
    let mut p = [0u8; 16];
    p[..8].copy_from_slice(&i.to_le_bytes());
    p
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let sizes: Vec<u64> = std::env::var("MOCAPDB_BENCH_SIZES")
        .ok()
        .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![100_000, 1_000_000, 10_000_000]);
    let dir = std::env::temp_dir().join(format!("mocapdb-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    println!(
        "| tree entries | height | build (STR) s | 10k inserts + commit, median ms | us per insert | pages written per insert |"
    );
    println!("|---:|---:|---:|---:|---:|---:|");
    for &n in &sizes {
        let path = dir.join(format!("t{n}.mocapdb"));
        let _ = std::fs::remove_file(&path);
        let db = Database::create(&path)?;
        let mut rng = Rng(0x9E37_79B9 ^ n);
        let t = Instant::now();
        let mut w = db.begin_write()?;
        let entries: Vec<(Rect, [u8; 16])> = (0..n)
            .map(|i| Ok((rng.rect()?, payload(i))))
            .collect::<mocapdb_storage::Result<_>>()?;
        w.rtree_bulk_load(entries)?;
        w.commit()?;
        let build = t.elapsed().as_secs_f64();
        let mut times = Vec::new();
        let mut pages = Vec::new();
        for rep in 0..5u64 {
            let batch: Vec<Rect> = (0..10_000)
                .map(|_| rng.rect())
                .collect::<mocapdb_storage::Result<_>>()?;
            let t = Instant::now();
            let mut w = db.begin_write()?;
            for (i, r) in batch.into_iter().enumerate() {
                w.rtree_insert(r, payload(n + rep * 10_000 + i as u64))?;
            }
            pages.push(w.dirty_pages());
            w.commit()?;
            times.push(t.elapsed().as_secs_f64());
        }
        times.sort_by(f64::total_cmp);
        pages.sort_unstable();
        let med = times[2];
        println!(
            "| {n} | {} | {build:.1} | {:.0} | {:.1} | {:.3} |",
            db.meta().rtree.height,
            med * 1e3,
            med * 1e6 / 10_000.0,
            pages[2] as f64 / 10_000.0
        );
        drop(db);
        let _ = std::fs::remove_file(&path);
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}
