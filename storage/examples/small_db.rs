//! Writes a small database with records, blobs and a two-level R-tree:
//! `cargo run -p mocapdb-storage --example small_db -- OUT.mocapdb`.
//! It doubles as the seed of the `db_open` fuzz target.

use mocapdb_storage::{Database, Record, Rect};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args()
        .nth(1)
        .ok_or("usage: small_db OUT.mocapdb")?;
    let db = Database::create(std::path::Path::new(&out))?;
    for t in 0..3u64 {
        let mut w = db.begin_write()?;
        for k in 0..100u64 {
            let x = ((t * 97 + k * 13) % 500) as f32;
            let mut p = [0u8; 16];
            p[..8].copy_from_slice(&(t * 1000 + k).to_le_bytes());
            w.rtree_insert(Rect::new(x, x + 4.0, k as f32, k as f32 + 1.0)?, p)?;
        }
        let curve: Vec<f32> = (0..1200).map(|i| (i as f32 * 0.01).sin()).collect();
        let b = w.write_f32_blob(&curve)?;
        w.put_record(
            &format!("motion{t}"),
            &Record {
                data: b"skeleton".to_vec(),
                blobs: vec![b],
            },
        )?;
        w.commit()?;
    }
    println!("wrote {out}: {} pages", db.meta().page_count);
    Ok(())
}
