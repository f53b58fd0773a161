//! The subcommands.

pub use output::Format;

mod check;
mod compact;
mod completion;
mod demo;
mod generate;
mod inspect;
mod output;
mod query;
mod shell;

use crate::cli::{Cli, Command, ReadArgs};
use mocapdb::formats::{self, BvhOptions, LoadOptions};
use std::fmt;
use std::path::Path;

/// Opens (or creates) the database at `path` as the command line does: for writing where
/// the file allows it, else read-only; the writer lock waits `MOCAPDB_LOCK_TIMEOUT` seconds
/// (10 by default, 0 fails at once) while another process writes.
pub(crate) fn open_db(path: &std::path::Path) -> Result<mocapdb::database::MotionDb, CliError> {
    let db = mocapdb::database::MotionDb::open_as_allowed(path)?.with_interrupt(interrupt());
    if let Some(t) = lock_timeout()? {
        db.set_lock_timeout(t);
    }
    Ok(db)
}

/// Exit status of a command stopped by Ctrl-C (128 + SIGINT, as a shell reports it).
pub const INTERRUPTED_EXIT: u8 = 130;

/// The process's one interrupt flag, set by Ctrl-C: the running statement stops at its next
/// step with nothing written (see `MotionDb::interrupt_flag`). A second Ctrl-C while the
/// flag is still set ends the process, for work that does not look at the flag.
pub(crate) fn interrupt() -> std::sync::Arc<std::sync::atomic::AtomicBool> {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::{Arc, OnceLock};
    static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    FLAG.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        let set = flag.clone();
        // Without a handler (one was installed already) Ctrl-C keeps its default: the
        // process ends, which every write survives (docs/design.md 8.3).
        let _ = ctrlc::set_handler(move || {
            if AT_PROMPT.load(Ordering::SeqCst) {
                return;
            }
            if set.swap(true, Ordering::SeqCst) {
                std::process::exit(i32::from(INTERRUPTED_EXIT));
            }
        });
        flag
    })
    .clone()
}

/// True while the shell waits at its prompt: Ctrl-C there cancels nothing and ends nothing.
static AT_PROMPT: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Tells the Ctrl-C handler whether the shell waits at its prompt.
pub(crate) fn at_prompt(yes: bool) {
    AT_PROMPT.store(yes, std::sync::atomic::Ordering::SeqCst);
}

/// Clears the interrupt flag before the next statement.
pub(crate) fn clear_interrupt() {
    interrupt().store(false, std::sync::atomic::Ordering::SeqCst);
}

fn lock_timeout() -> Result<Option<std::time::Duration>, CliError> {
    let Ok(v) = std::env::var("MOCAPDB_LOCK_TIMEOUT") else {
        return Ok(None);
    };
    match v.trim().parse::<f64>() {
        Ok(s) if s.is_finite() && (0.0..=86_400.0).contains(&s) => {
            Ok(Some(std::time::Duration::from_secs_f64(s)))
        }
        _ => Err(CliError::Message(format!(
            "MOCAPDB_LOCK_TIMEOUT={v:?}: give seconds between 0 and 86400"
        ))),
    }
}

/// A CLI failure: an engine error or a message about the command line.
#[derive(Debug)]
pub enum CliError {
    /// From the engine.
    Engine(mocapdb::Error),
    /// From the tool itself.
    Message(String),
    /// Already reported: exit with this code.
    Exit(u8),
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CliError::Engine(e) => write!(f, "{e}"),
            CliError::Message(m) => f.write_str(m),
            CliError::Exit(code) => write!(f, "exit code {code}"),
        }
    }
}

impl From<mocapdb::Error> for CliError {
    fn from(e: mocapdb::Error) -> CliError {
        CliError::Engine(e)
    }
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<(), CliError> {
    let command = match (cli.command, cli.db) {
        (Some(c), _) => c,
        // Only an existing file: a mistyped command must not create a database.
        (None, Some(db)) if db.is_file() => Command::Shell { db, command: None },
        (None, Some(db)) => {
            eprintln!(
                "error: '{}' is neither a command nor an existing database file (see mocapdb --help)",
                db.display()
            );
            return Err(CliError::Exit(2));
        }
        (None, None) => {
            return Err(CliError::Message(
                "give a command, or a database file to open the shell on (see --help)".into(),
            ));
        }
    };
    match command {
        Command::Inspect { files, tree, read } => inspect::run(&files, tree, &read),
        Command::Convert {
            input,
            output,
            read,
        } => convert(&input, &output, &read),
        Command::Generate {
            output,
            seconds,
            seed,
            fps,
            actions,
            labels,
        } => generate::run(&output, seconds, seed, fps, &actions, labels.as_deref()),
        Command::Demo {
            seconds,
            seed,
            keep,
        } => demo::run(seconds, seed, keep.as_deref()),
        Command::Import {
            db,
            files,
            name,
            keep_going,
            skip_existing,
            replace,
            store_positions,
            read,
        } => {
            let how = query::ImportArgs {
                name: name.as_deref(),
                keep_going,
                skip_existing,
                replace,
                store_positions,
            };
            query::import(&db, &files, &how, &read)
        }
        Command::Query {
            db,
            statements,
            format,
            stats,
        } => {
            let clock = std::time::Instant::now();
            let r = query::run(&db, &statements, format);
            if stats {
                query::print_stats(clock.elapsed());
            }
            r
        }
        Command::Shell { db, command } => shell::run(&db, command.as_deref()),
        Command::Check { db, quick } => check::run(&db, quick),
        Command::Render {
            db,
            clip,
            matches,
            output,
            frames,
            channels,
        } => query::render_picture(
            &db,
            &clip,
            matches.as_deref(),
            &output,
            frames,
            channels.as_deref(),
        ),
        Command::Compact {
            db,
            out,
            drop_history,
        } => compact::run(&db, out.as_deref(), drop_history),
    }
}

fn load_options(read: &ReadArgs) -> Result<LoadOptions, CliError> {
    if let Some(fps) = read.fps
        && !(fps.is_finite() && fps > 0.0)
    {
        return Err(CliError::Message(format!(
            "--fps must be a positive number, got {fps}"
        )));
    }
    Ok(LoadOptions {
        bvh: BvhOptions {
            lenient_frame_count: read.lenient_frames,
        },
        asf: read.asf.clone(),
        fps: read.fps,
    })
}

/// `convert IN OUT`: BVH out (one motion), or GLB out (every take of IN, one clip each).
fn convert(input: &Path, output: &Path, read: &ReadArgs) -> Result<(), CliError> {
    let ext = output
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    let options = load_options(read)?;
    let motions: Vec<mocapdb::Motion> = match ext.as_deref() {
        Some("bvh") => vec![formats::load(input, &options)?],
        Some("glb") => formats::load_motions(input, &options)?,
        _ => {
            return Err(CliError::Message(format!(
                "{}: the output must be a .bvh or .glb file",
                output.display()
            )));
        }
    }
    .into_iter()
    .map(|loaded| {
        for w in &loaded.warnings {
            eprintln!("warning: {}: {w}", input.display());
        }
        loaded.motion
    })
    .collect();
    let Some(first) = motions.first() else {
        return Err(CliError::Message(format!(
            "{}: no motion to write",
            input.display()
        )));
    };
    if ext.as_deref() == Some("glb") {
        formats::write_glb(&motions, output)?;
    } else {
        formats::write_bvh(first, output)?;
    }
    let frames: usize = motions.iter().map(mocapdb::Motion::frame_count).sum();
    println!(
        "wrote {} ({} motion(s), {frames} frames, {} channels)",
        output.display(),
        motions.len(),
        first.skeleton().channel_count()
    );
    Ok(())
}
