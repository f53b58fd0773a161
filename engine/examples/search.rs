//! Import a generated take into a database file and search it:
//! `cargo run --release -p mocapdb --example search [DB]`.
//!
//! The README shows this program; building it (every `cargo test`) keeps that text true.

use mocapdb::database::MotionDb;
use mocapdb::matching::{Spec, prepare::WeightSpec};
use mocapdb::search::Plan;
use mocapdb::{FeatureSpace, FrameRange, synthetic};

fn main() -> Result<(), mocapdb::Error> {
    let path = std::env::args()
        .nth(1)
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("mocapdb-example.mocapdb"));
    let _ = std::fs::remove_file(&path);
    let db = MotionDb::create(&path)?;
    let take = synthetic::generate(&synthetic::Config {
        seconds: 30.0,
        ..Default::default()
    });
    db.import([take.motion], 50_000, |frames| {
        eprintln!("{frames} frames imported")
    })?;
    let clip = FrameRange {
        start: 120,
        end: 240,
    };
    let found = db.search(
        "synthetic",
        clip,
        FeatureSpace::Rotations,
        &WeightSpec::default(),
        &Spec::default(),
    )?;
    // The planner picked a plan by its cost estimate; both give the same matches.
    println!("plan: {:?}", found.plan);
    let other = if found.plan == Plan::Index {
        Plan::Scan
    } else {
        Plan::Index
    };
    let check = db.search_with(
        "synthetic",
        clip,
        FeatureSpace::Rotations,
        &WeightSpec::default(),
        &Spec::default(),
        other,
    )?;
    assert_eq!(check.matches, found.matches);
    for m in &found.matches {
        println!(
            "{} [{}:{}) score {:.3}",
            m.motion, m.range.start, m.range.end, m.score
        );
    }
    Ok(())
}
