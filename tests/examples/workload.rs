//! Writes the realistic workload of `mocapdb_tests::workload` as BVH files:
//! `cargo run --release -p mocapdb-tests --example workload -- DIR FRAMES [SEED]`.
//! The files then go in with `mocapdb import DB DIR/*.bvh`.

use mocapdb_tests::workload::{source_takes, write_workload};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let (Some(dir), Some(frames)) = (args.next(), args.next()) else {
        return Err("usage: workload DIR FRAMES [SEED]".into());
    };
    let frames: usize = frames.parse()?;
    let seed: u64 = args.next().map_or(Ok(18), |s| s.parse())?;
    let Some(shared) = mocapdb_tests::shared_dir("mocap/bvh/cmu-daz-przestr") else {
        return Err("the shared takes are missing".into());
    };
    let dir = PathBuf::from(dir);
    std::fs::create_dir_all(&dir)?;
    let sources = source_takes(&shared)?;
    let w = write_workload(&sources, &dir, frames, seed)?;
    println!(
        "{} files, {} frames in {}",
        w.files.len(),
        w.frames,
        dir.display()
    );
    Ok(())
}
