//! `mocapdb import` and `mocapdb query`: the database from the command line.

use super::{CliError, load_options};
use crate::cli::ReadArgs;
use mocapdb::database::MotionDb;
use mocapdb::execute::Output;
use std::path::{Path, PathBuf};

/// Reads every file first (nothing is written if one fails), then imports them.
pub fn import(db: &Path, files: &[PathBuf], read: &ReadArgs) -> Result<(), CliError> {
    let options = load_options(read)?;
    let mut motions = Vec::with_capacity(files.len());
    for f in files {
        let loaded = mocapdb::formats::load(f, &options)?;
        for w in &loaded.warnings {
            eprintln!("warning: {}: {w}", f.display());
        }
        motions.push(loaded.motion);
    }
    let total: usize = motions.iter().map(|m| m.frame_count()).sum();
    let count = motions.len();
    let path = db;
    let db = MotionDb::open_or_create(path)?;
    let frames = db.import(motions, 50_000, |done| {
        eprintln!("  {done} of {total} frames");
    })?;
    println!(
        "imported {count} motion(s), {frames} frames into {}",
        path.display()
    );
    Ok(())
}

/// Parses and runs the statements, printing each answer.
pub fn run(db: &Path, statements: &str) -> Result<(), CliError> {
    if !db.exists() {
        return Err(CliError::Message(format!(
            "{}: no such database (create one with `mocapdb import {} FILES...`)",
            db.display(),
            db.display()
        )));
    }
    let db = MotionDb::open(db)?;
    db.execute_each(statements, print)?;
    Ok(())
}

/// Prints one statement's answer.
pub fn print(out: Output) {
    match out {
        Output::Matches(r) => {
            println!(
                "{} match(es) from {} motion(s) ({} skipped), plan {:?}, {:.2}% of {} windows pruned",
                r.matches.len(),
                r.searched,
                r.skipped,
                r.plan,
                r.stats.pruned() * 100.0,
                r.stats.candidates
            );
            println!(
                "  #  motion                         range            score     distance  cluster"
            );
            for (i, m) in r.matches.iter().enumerate() {
                let cluster = m.cluster.map_or(String::new(), |(c, medoid)| {
                    format!("{c}{}", if medoid { " (medoid)" } else { "" })
                });
                println!(
                    "{:>3}  {:<30} [{:>6}:{:<6}) {:>9.4} {:>12.4}  {cluster}",
                    i + 1,
                    m.motion,
                    m.range.start,
                    m.range.end,
                    m.score,
                    m.distance
                );
            }
        }
        Output::Explain(lines) | Output::Text(lines) => {
            for l in &lines {
                println!("{l}");
            }
        }
        Output::Motions(v) => {
            println!("{} motion(s)", v.len());
            for (name, frames, fps) in v {
                println!("  {name:<30} {frames:>8} frames at {fps:.3} fps");
            }
        }
    }
}
