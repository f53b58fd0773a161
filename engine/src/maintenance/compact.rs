//! `mocapdb compact`: rewrite a database file with only its live data.
//!
//! 1. The source is opened exclusively ([`Database::open_exclusive`]): compaction refuses to
//!    run while any other handle has the database open (it would keep reading, or writing,
//!    the replaced file), keeps new handles out, and holds the writer lock throughout.
//! 2. The live state is copied into a scratch file beside the target
//!    (`<target>.compact-tmp`) by [`mocapdb_storage::compact::copy_records`]: each motion's
//!    record and blobs contiguous, in name order, free pages and superseded versions left
//!    behind, and the edit history kept unless `drop_history` (then `UNDO` has nothing to
//!    restore). Then every motion's summary is rewritten to name its moved blobs, records
//!    written before index keys get theirs, and the R-tree is bulk-loaded from the keys
//!    (`database::motion_index::rebuild`).
//! 3. The scratch file is verified by the full checker ([`crate::maintenance::integrity::check_file`]),
//!    and a few sample `MATCH` queries must give identical answers on both files.
//! 4. Only then is the scratch file renamed over the target (the source itself unless an
//!    output path is given) and the directory synced.
//!
//! A crash before the rename leaves the old file untouched (and a stale scratch file, removed
//! by the next compaction or the next handle that opens the database for writing); a failed
//! compaction (out of space, ...) removes its scratch file itself; the rename is atomic, and the scratch file was committed and synced
//! before it, so a crash after it leaves the new file. Either way the database opens.

use crate::database::MotionDb;
use crate::error::{Error, Result};
use crate::maintenance::integrity::check_file;
use crate::matching::Spec;
use crate::model::motion::FrameRange;
use crate::search::Found;
use mocapdb_storage::compact::{CopyStats, copy_records};
use mocapdb_storage::{Database, TreeShape};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// How to compact.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CompactOptions {
    /// Leave the edit history (and what `UNDO` would restore) behind.
    pub drop_history: bool,
    /// Sample queries compared and timed before and after.
    pub samples: usize,
}

impl Default for CompactOptions {
    fn default() -> CompactOptions {
        CompactOptions {
            drop_history: false,
            samples: 3,
        }
    }
}

/// A file's figures before or after compaction.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FileFigures {
    /// File size in bytes.
    pub bytes: u64,
    /// Pages in use (the file's page count).
    pub pages: u64,
    /// Free or pending pages.
    pub free_pages: u64,
    /// Catalog tree height.
    pub catalog_height: u32,
    /// R-tree shape.
    pub rtree: TreeShape,
}

/// One sample query, timed on both files (the answers were identical).
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// The query, as a statement.
    pub query: String,
    /// Median latency on the old file, ms.
    pub before_ms: f64,
    /// Median latency on the new file, ms.
    pub after_ms: f64,
    /// Matches returned.
    pub matches: usize,
}

/// What [`compact_file`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct CompactReport {
    /// The file written.
    pub out: PathBuf,
    /// The old file's figures.
    pub before: FileFigures,
    /// The new file's figures.
    pub after: FileFigures,
    /// What was copied.
    pub copied: CopyStats,
    /// The sample queries.
    pub samples: Vec<Sample>,
}

/// Compacts the database at `path` into `out` (or in place if `None`). `progress(done,
/// total)` counts records copied.
pub fn compact_file(
    path: &Path,
    out: Option<&Path>,
    options: CompactOptions,
    progress: impl FnMut(u64, u64),
) -> Result<CompactReport> {
    let target = out.unwrap_or(path).to_path_buf();
    if out.is_some() && target.exists() {
        return Err(Error::Io {
            path: target,
            source: std::io::Error::new(
                std::io::ErrorKind::AlreadyExists,
                "the output file exists; compaction writes a new file",
            ),
        });
    }
    let src = Database::open_exclusive(path)?;
    let scratch = scratch_path(&target);
    remove_scratch(&scratch)?;
    let report = copy_verify_rename(path, &src, &target, &scratch, options, progress);
    if report.is_err() {
        // Out of space, a failed verification, ...: nothing of the attempt stays behind.
        let _ = remove_scratch(&scratch);
    }
    // The scratch file's reader table served only the verification's handles, now closed.
    let _ = std::fs::remove_dir_all(mocapdb_storage::readers::table_dir(&scratch));
    drop(src);
    report
}

fn copy_verify_rename(
    path: &Path,
    src: &Database,
    target: &Path,
    scratch: &Path,
    options: CompactOptions,
    progress: impl FnMut(u64, u64),
) -> Result<CompactReport> {
    let before = figures(path, src, None)?;
    let copied = {
        let dst = Database::create(scratch)?;
        // Staged records of imports are all dead here (compaction has the file to itself).
        let keep = |name: &str| {
            let staged = name.starts_with(crate::database::import::IMPORT_PREFIX);
            let dropped = options.drop_history && crate::database::history::is_history(name);
            !(staged || dropped)
        };
        copy_into(src, dst, keep, progress)?
    };
    let (samples, free_after) = verify(path, src, scratch, options)?;
    let after = {
        let dst = Database::open_read_only(scratch)?;
        // The verification's check already counted the copy's free pages.
        figures(scratch, &dst, Some(free_after))?
    };
    std::fs::rename(scratch, target).map_err(|source| Error::Io {
        path: target.to_path_buf(),
        source,
    })?;
    sync_dir(target)?;
    Ok(CompactReport {
        out: target.to_path_buf(),
        before,
        after,
        copied,
        samples,
    })
}

/// The scratch file and its reader table.
fn remove_scratch(scratch: &Path) -> Result<()> {
    let _ = std::fs::remove_dir_all(mocapdb_storage::readers::table_dir(scratch));
    remove_if_present(scratch)
}

/// Copies the live state of the motion database `src` into the empty database `dst`: every
/// record `keep` accepts, with its blobs contiguous, each summary rewritten to name the moved
/// blobs, and the R-tree rebuilt from the motions' keys (records written before keys get
/// theirs). The storage copy alone would keep tree entries that name the old records.
pub fn copy_into(
    src: &Database,
    dst: Database,
    keep: impl Fn(&str) -> bool,
    progress: impl FnMut(u64, u64),
) -> Result<CopyStats> {
    // A summary names its motion's blobs, which the copy moves: it is rewritten on the way
    // (a damaged one is dropped; the rebuild writes it afresh).
    let summary = |_: &str, bytes: &[u8], moved: &dyn Fn(u64) -> Option<u64>| {
        crate::database::summary::Summary::decode(bytes)
            .ok()
            .flatten()
            .and_then(|s| s.moved(moved))
            .map_or_else(Vec::new, |s| s.encode())
    };
    let (mut stats, w) = copy_records(src, &dst, keep, summary, progress)?;
    stats.rtree_entries = crate::database::motion_index::rebuild(&MotionDb::from_storage(dst), w)?;
    Ok(stats)
}

fn scratch_path(target: &Path) -> PathBuf {
    crate::database::files::compact_scratch(target)
}

fn remove_if_present(p: &Path) -> Result<()> {
    match std::fs::remove_file(p) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(source) => Err(Error::Io {
            path: p.to_path_buf(),
            source,
        }),
    }
}

/// Makes the rename durable: the directory entry is synced too.
fn sync_dir(target: &Path) -> Result<()> {
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::File::open(&dir)
        .and_then(|d| d.sync_all())
        .map_err(|source| Error::Io { path: dir, source })
}

/// A file's figures; `free` if already counted, else the storage check counts it.
fn figures(path: &Path, db: &Database, free: Option<u64>) -> Result<FileFigures> {
    let bytes = std::fs::metadata(path)
        .map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?
        .len();
    let free_pages = match free {
        Some(f) => f,
        None => db.check().free,
    };
    let meta = db.meta();
    Ok(FileFigures {
        bytes,
        pages: meta.page_count,
        free_pages,
        catalog_height: meta.catalog.height,
        rtree: db.begin_read().rtree_shape()?,
    })
}

/// The full check of the new file, then the sample queries on both; returns the samples and
/// the copy's free-page count from its check.
fn verify(
    path: &Path,
    src: &Database,
    scratch: &Path,
    options: CompactOptions,
) -> Result<(Vec<Sample>, u64)> {
    let report = check_file(scratch, false);
    if !report.is_clean() {
        let first = report
            .storage
            .problems
            .first()
            .map_or_else(String::new, |p| p.to_string());
        return Err(Error::Request(format!(
            "the compacted copy of {} failed the check ({} problem(s), first: {first}); the \
             original is unchanged",
            path.display(),
            report.storage.problems.len()
        )));
    }
    let old = MotionDb::from_storage(src.clone());
    let new = MotionDb::from_storage(Database::open_read_only(scratch)?);
    let mut samples = Vec::new();
    for name in old.names()?.into_iter().take(options.samples) {
        let Some(m) = old.load(&name)? else { continue };
        let n = m.frame_count().min(60);
        if n < 8 {
            continue;
        }
        let clip = FrameRange { start: 0, end: n };
        let spec = Spec {
            k: 5,
            ..Spec::default()
        };
        let run = |db: &MotionDb| -> Result<(Vec<Found>, f64)> {
            let mut times = Vec::new();
            let mut found = Vec::new();
            for _ in 0..3 {
                let t = Instant::now();
                found = db
                    .search(
                        &name,
                        clip,
                        crate::FeatureSpace::Rotations,
                        &Default::default(),
                        &spec,
                    )?
                    .matches;
                times.push(t.elapsed().as_secs_f64() * 1e3);
            }
            times.sort_by(f64::total_cmp);
            Ok((found, times[1]))
        };
        let (a, before_ms) = run(&old)?;
        let (b, after_ms) = run(&new)?;
        if a != b {
            return Err(Error::Request(format!(
                "MATCH {name}[0:{n}] answers differently on the compacted copy; the original \
                 is unchanged"
            )));
        }
        samples.push(Sample {
            query: format!("MATCH \"{name}\"[0:{n}] LIMIT 5"),
            before_ms,
            after_ms,
            matches: a.len(),
        });
    }
    Ok((samples, report.storage.free))
}
