//! `mocapdb compact DB [OUT] [--drop-history]`.

use super::CliError;
use mocapdb::maintenance::compact::{CompactOptions, FileFigures, compact_file};
use std::io::IsTerminal;
use std::path::Path;

/// Compacts, with a progress bar on a terminal, and prints the before/after report.
pub fn run(db: &Path, out: Option<&Path>, drop_history: bool) -> Result<(), CliError> {
    let bar = std::io::stderr().is_terminal().then(|| {
        let b = indicatif::ProgressBar::new(0);
        if let Ok(style) =
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} records, eta {eta}")
        {
            b.set_style(style);
        }
        b
    });
    let options = CompactOptions {
        drop_history,
        ..CompactOptions::default()
    };
    let result = compact_file(db, out, options, |done, total| {
        if let Some(b) = &bar {
            b.set_length(total);
            b.set_position(done);
        }
    });
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let r = match result {
        Ok(r) => r,
        Err(mocapdb::Error::Storage(
            mocapdb::storage::Error::Locked | mocapdb::storage::Error::Busy(_),
        )) => {
            return Err(CliError::Message(format!(
                "{}: other handles have the database open (a shell, a query, an import); compaction rewrites the file, so close them and run compact again",
                db.display()
            )));
        }
        Err(e) => return Err(e.into()),
    };
    println!(
        "compacted {} into {}: {} record(s), {} blob(s), {} R-tree entries copied{}",
        db.display(),
        r.out.display(),
        r.copied.records,
        r.copied.blobs,
        r.copied.rtree_entries,
        if r.copied.skipped > 0 {
            format!(", {} history record(s) dropped", r.copied.skipped)
        } else {
            String::new()
        }
    );
    println!("  {:<18} {:>14} {:>14}", "", "before", "after");
    let row = |label: &str, f: &dyn Fn(&FileFigures) -> String| {
        println!("  {label:<18} {:>14} {:>14}", f(&r.before), f(&r.after));
    };
    row("file size", &|f| {
        format!("{:.2} MiB", f.bytes as f64 / 1048576.0)
    });
    row("pages", &|f| f.pages.to_string());
    row("free pages", &|f| f.free_pages.to_string());
    row("catalog height", &|f| f.catalog_height.to_string());
    row("R-tree height", &|f| f.rtree.height.to_string());
    row("R-tree fill", &|f| {
        if f.rtree.nodes == 0 {
            "empty".into()
        } else {
            format!("{:.0}% of {} nodes", f.rtree.fill * 100.0, f.rtree.nodes)
        }
    });
    for s in &r.samples {
        println!(
            "  {} : {:.2} ms -> {:.2} ms, {} match(es), identical",
            s.query, s.before_ms, s.after_ms, s.matches
        );
    }
    println!("  verified: full check clean, sample answers identical");
    Ok(())
}
