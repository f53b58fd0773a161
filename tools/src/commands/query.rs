//! `mocapdb import` and `mocapdb query`: the database from the command line.

use super::output::{Format, render};
use super::{CliError, load_options};
use crate::cli::ReadArgs;
use mocapdb::database::MotionDb;
use mocapdb::database::import::OnExisting;
use mocapdb::execute::Session;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// BVH or AMC text read per import transaction: about 48 k frames of a 43-joint take
/// (`MOCAPDB_IMPORT_BATCH_BYTES` overrides it, for tests of imports failing part-way).
const IMPORT_BATCH_BYTES: u64 = 48 << 20;

fn import_batch_bytes() -> u64 {
    std::env::var("MOCAPDB_IMPORT_BATCH_BYTES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(IMPORT_BATCH_BYTES)
}

/// How `mocapdb import` treats names and failures.
#[derive(Debug, Clone, Copy)]
pub struct ImportArgs<'a> {
    /// `--as`: the one motion's name.
    pub name: Option<&'a str>,
    /// `--keep-going`: skip files that fail to read.
    pub keep_going: bool,
    /// `--skip-existing`: skip files whose name is taken.
    pub skip_existing: bool,
    /// `--replace`: replace motions whose name is taken.
    pub replace: bool,
    /// `--store-positions`.
    pub store_positions: bool,
}

/// Imports `inputs` (files, and directories searched recursively), named after their file
/// stems (or `--as`, for a single file). The names are checked first (none repeated; one
/// taken is an error unless `--skip-existing` or `--replace`); then the files stream through
/// in batches of about [`IMPORT_BATCH_BYTES`]: each batch parsed in parallel, its features
/// derived in parallel and written while the next batch is parsed, under staged names that
/// one last transaction renames into place ([`MotionDb::import_batches_with`]): should a
/// file fail to read (without `--keep-going`), a write fail, or the process be killed, none
/// of the files is in the database.
pub fn import(
    db: &Path,
    inputs: &[PathBuf],
    how: &ImportArgs<'_>,
    read: &ReadArgs,
) -> Result<(), CliError> {
    let files = mocapdb::formats::motion_files(inputs)?;
    let options = load_options(read)?;
    let path = db;
    let db = super::open_db(path)?;
    let on_existing = match (how.skip_existing, how.replace) {
        (true, _) => OnExisting::Skip,
        (false, true) => OnExisting::Replace,
        (false, false) => OnExisting::Refuse,
    };
    let plan = db.plan_files(&files, how.name, on_existing)?;
    if !plan.skipped.is_empty() {
        println!(
            "skipped {} file(s) whose motion is already in the database",
            plan.skipped.len()
        );
    }
    if plan.files.is_empty() {
        println!("nothing to import into {}", path.display());
        return Ok(());
    }
    if how.store_positions {
        db.store_space(mocapdb::FeatureSpace::Positions)?;
    }
    let sized: Vec<(PathBuf, u64)> = plan
        .files
        .into_iter()
        .map(|f| {
            let len = std::fs::metadata(&f).map_or(0, |m| m.len());
            (f, len)
        })
        .collect();
    // A first batch spread over all the files, so a new family's projection is fitted on
    // a sample of the whole import, not on the first few takes by name.
    let (files, bytes): (Vec<PathBuf>, Vec<u64>) =
        mocapdb::database::import_order::for_import(sized, |f| f.1, import_batch_bytes())
            .into_iter()
            .unzip();
    // A progress bar on a terminal, in bytes read (frames are known only once parsed).
    let bar = std::io::stderr().is_terminal().then(|| {
        let b = indicatif::ProgressBar::new(bytes.iter().sum());
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{bar:40} {bytes}/{total_bytes}, {bytes_per_sec}, eta {eta}",
        ) {
            b.set_style(style);
        }
        b
    });
    let (mut imported, mut failed) = (0usize, 0usize);
    let mut batches = batches_of(&bytes).into_iter().map(|range| {
        let motions = load_batch(&files[range.clone()], &options, how, &mut failed)?;
        imported += motions.len();
        if let Some(b) = &bar {
            b.inc(bytes[range].iter().sum());
        }
        Ok(motions)
    });
    let import_options = mocapdb::database::ImportOptions {
        replace: how.replace,
    };
    let result = db.import_batches_with(&mut batches, import_options, |_| {});
    drop(batches);
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    match result {
        Ok(frames) => {
            println!(
                "imported {imported} motion(s), {frames} frames into {}",
                path.display()
            );
            if failed > 0 {
                eprintln!("{failed} file(s) failed to read and were skipped (--keep-going)");
                return Err(CliError::Exit(1));
            }
            Ok(())
        }
        Err(e) => {
            eprintln!("nothing was imported");
            Err(e.into())
        }
    }
}

/// Reads one batch of files. With `--keep-going` a file that fails is reported and left out
/// (`failed` counts them); otherwise the first failure is the batch's error.
fn load_batch(
    files: &[PathBuf],
    options: &mocapdb::formats::LoadOptions,
    how: &ImportArgs<'_>,
    failed: &mut usize,
) -> mocapdb::Result<Vec<mocapdb::Motion>> {
    let read = mocapdb::formats::load_named(files, options, how.name, how.keep_going)?;
    for (_, e) in &read.failed {
        eprintln!("error: {e} (skipped)");
    }
    *failed += read.failed.len();
    for w in &read.warnings {
        eprintln!("warning: {w}");
    }
    Ok(read.motions)
}

/// Consecutive file ranges of about [`IMPORT_BATCH_BYTES`] each.
fn batches_of(bytes: &[u64]) -> Vec<std::ops::Range<usize>> {
    let limit = import_batch_bytes().max(1);
    let mut out = Vec::new();
    let (mut start, mut sum) = (0, 0u64);
    for (i, &b) in bytes.iter().enumerate() {
        sum += b;
        if sum >= limit {
            out.push(start..i + 1);
            (start, sum) = (i + 1, 0);
        }
    }
    if start < bytes.len() {
        out.push(start..bytes.len());
    }
    out
}

/// `query --stats`: the run's wall time and the process's peak resident set, on stderr.
pub fn print_stats(elapsed: std::time::Duration) {
    let peak = peak_rss_kib().map_or_else(
        || "unavailable".to_string(),
        |k| format!("{:.1} MiB", k as f64 / 1024.0),
    );
    eprintln!(
        "stats: {:.1} ms, peak memory {peak}",
        elapsed.as_secs_f64() * 1e3
    );
}

/// The peak resident set of this process in KiB (`VmHWM` of `/proc/self/status`), where
/// the system reports it.
fn peak_rss_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Parses and runs the statements, printing each answer in `format`.
pub fn run(db: &Path, statements: &str, format: Format) -> Result<(), CliError> {
    if !db.exists() {
        return Err(CliError::Message(format!(
            "{}: no such database (create one with `mocapdb import {} FILES...`)",
            db.display(),
            db.display()
        )));
    }
    let db = super::open_db(db)?;
    run_on(&db, &mut Session::new(), statements, format)
}

/// Runs statements on an open database, printing each answer as it comes; result sets
/// (`$1`, `$last`) persist in `session`.
pub fn run_on(
    db: &MotionDb,
    session: &mut Session,
    statements: &str,
    format: Format,
) -> Result<(), CliError> {
    let mut clock = Instant::now();
    db.execute_each_in(session, statements, |out| {
        println!(
            "{}",
            render(&out, format, clock.elapsed().as_secs_f64() * 1e3)
        );
        clock = Instant::now();
    })?;
    Ok(())
}

/// `mocapdb render`: the clip (and with `matches`, its matches) as a picture.
pub fn render_picture(
    db: &Path,
    clip: &str,
    matches: Option<&str>,
    output: &Path,
    frames: u32,
    channels: Option<&str>,
) -> Result<(), CliError> {
    if !db.is_file() {
        return Err(CliError::Message(format!(
            "{}: no such database file",
            db.display()
        )));
    }
    let mut script = String::new();
    let what = match matches {
        Some(clauses) => {
            script.push_str(&format!("MATCH {clip} {clauses};\n"));
            "$last".to_string()
        }
        None => clip.to_string(),
    };
    let out = output.to_string_lossy().replace('\'', "''");
    script.push_str(&format!("RENDER {what} TO '{out}' FRAMES {frames}"));
    if let Some(c) = channels {
        script.push_str(&format!(" CHANNELS {c}"));
    }
    run_on(
        &super::open_db(db)?,
        &mut Session::new(),
        &script,
        Format::Table,
    )
}
