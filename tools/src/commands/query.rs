//! `mocapdb import` and `mocapdb query`: the database from the command line.

use super::output::{Format, render};
use super::{CliError, load_options};
use crate::cli::ReadArgs;
use mocapdb::database::MotionDb;
use mocapdb::execute::Session;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Reads every file (in parallel) and checks every name first, so nothing is written if a
/// file fails to read or a name is taken; then imports them in transactions of about
/// [`IMPORT_BATCH_FRAMES`](mocapdb::database::IMPORT_BATCH_FRAMES) frames, named after their file stems (or `name`, for a single file).
pub fn import(
    db: &Path,
    files: &[PathBuf],
    name: Option<&str>,
    store_positions: bool,
    read: &ReadArgs,
) -> Result<(), CliError> {
    if name.is_some() && files.len() != 1 {
        return Err(CliError::Message(format!(
            "--as names one motion, but {} files were given",
            files.len()
        )));
    }
    let options = load_options(read)?;
    let mut motions = Vec::with_capacity(files.len());
    for (f, loaded) in files
        .iter()
        .zip(mocapdb::formats::load_all(files, &options)?)
    {
        for w in &loaded.warnings {
            eprintln!("warning: {}: {w}", f.display());
        }
        let mut m = loaded.motion;
        if let Some(n) = name {
            m.set_name(n);
        }
        motions.push(m);
    }
    let total: usize = motions.iter().map(|m| m.frame_count()).sum();
    let count = motions.len();
    let path = db;
    let db = MotionDb::open_or_create(path)?;
    db.check_new(&motions)?;
    let mut config = db.config()?;
    if store_positions
        && !config
            .stored_spaces
            .contains(&mocapdb::FeatureSpace::Positions)
    {
        config.stored_spaces.push(mocapdb::FeatureSpace::Positions);
        db.set_config(&config)?;
    }
    // A progress bar on a terminal; nothing between the lines of a log.
    let bar = std::io::stderr().is_terminal().then(|| {
        let b = indicatif::ProgressBar::new(total as u64);
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} frames, {per_sec}, eta {eta}",
        ) {
            b.set_style(style);
        }
        b
    });
    let result = db.import(motions, mocapdb::database::IMPORT_BATCH_FRAMES, |done| {
        if let Some(b) = &bar {
            b.set_position(done as u64);
        }
    });
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let frames = result?;
    println!(
        "imported {count} motion(s), {frames} frames into {}",
        path.display()
    );
    Ok(())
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
    let db = MotionDb::open(db)?;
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
        &MotionDb::open(db)?,
        &mut Session::new(),
        &script,
        Format::Table,
    )
}
