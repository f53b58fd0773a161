//! `mocapdb check DB [--quick]`.

use super::CliError;
use std::path::Path;

/// Exit code of a check that could not run now (a compaction holds the database).
pub const BUSY_EXIT: u8 = 3;

/// Prints the findings; exit code 0 clean, 1 damaged, 2 unreadable, 3 busy.
pub fn run(db: &Path, quick: bool) -> Result<(), CliError> {
    let r = mocapdb::maintenance::integrity::check_file(db, quick);
    let s = &r.storage;
    println!("{}", db.display());
    if let Some(why) = &r.busy {
        println!("  busy: {why}; nothing was checked");
        return Err(CliError::Exit(BUSY_EXIT));
    }
    for (k, slot) in s.slots.iter().enumerate() {
        if !slot.is_empty() {
            println!("  meta slot {}: {slot}", ["A", "B"][k]);
        }
    }
    if let Some(m) = &s.meta {
        println!(
            "  opens at transaction {}: {} pages ({} reachable, {} free), {} catalog records, {} R-tree entries",
            m.txn_id, m.page_count, s.reachable, s.free, s.records, s.rtree_entries
        );
    }
    if !quick && !s.unreadable {
        println!(
            "  {} motion(s) verified, {} segment MBRs and {} R-tree keys compared with their features",
            r.motions, r.segments, r.keys
        );
    }
    for w in &s.warnings {
        println!("  warning: {w}");
    }
    for p in &s.problems {
        println!("  problem: {p}");
    }
    if r.is_clean() {
        println!("  clean");
        return Ok(());
    }
    println!("  {} problem(s)", s.problems.len());
    Err(CliError::Exit(if s.unreadable { 2 } else { 1 }))
}
