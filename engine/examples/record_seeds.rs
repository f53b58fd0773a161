//! Writes the seed corpus of the `record` fuzz target: the record of a short synthetic take,
//! binary as this build writes it (`binary.bin`) and as the JSON document of version 2
//! (`json-v2.json`): `cargo run -p mocapdb --example record_seeds -- fuzz/corpus/record`.

use mocapdb::database::{MotionDb, record_json};
use mocapdb::synthetic;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::args()
        .nth(1)
        .ok_or("usage: record_seeds OUT_DIR")?;
    let dir = std::path::Path::new(&dir);
    std::fs::create_dir_all(dir)?;
    let db = MotionDb::in_memory()?;
    let take = synthetic::generate(&synthetic::Config {
        seconds: 0.5,
        fps: 30.0,
        ..Default::default()
    });
    db.insert(&take.motion)?;
    let rec = db
        .storage()
        .begin_read()
        .get_record("synthetic")?
        .ok_or("the record just written is missing")?;
    std::fs::write(dir.join("binary.bin"), &rec.data)?;
    let mut doc = record_json("synthetic", &rec.data)?;
    doc["version"] = 2.into();
    std::fs::write(dir.join("json-v2.json"), doc.to_string())?;
    Ok(())
}
