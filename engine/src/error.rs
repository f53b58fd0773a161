//! The engine's one error type.
//!
//! Every error that comes from outside data carries enough context to find the problem: the
//! file (or the name the caller gave the input), the line and the column, and what was
//! expected. The CLI prints these as `file:line:column: message`.

use std::fmt;
use std::path::PathBuf;

/// Which input format an error was found in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Biovision hierarchy (`.bvh`).
    Bvh,
    /// Acclaim skeleton file (`.asf`).
    Asf,
    /// Acclaim motion capture data (`.amc`).
    Amc,
}

impl fmt::Display for Format {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Format::Bvh => "BVH",
            Format::Asf => "ASF",
            Format::Amc => "AMC",
        })
    }
}

/// Errors of the `mocapdb` engine crate.
#[derive(Debug)]
pub enum Error {
    /// A file could not be read or written.
    Io {
        /// The path involved.
        path: PathBuf,
        /// The operating-system error.
        source: std::io::Error,
    },
    /// Malformed input in a motion file.
    Parse {
        /// The format being read.
        format: Format,
        /// File path or caller-given name of the input.
        file: String,
        /// 1-based line number.
        line: usize,
        /// 1-based column (byte offset in the line plus one).
        column: usize,
        /// What was expected and what was found.
        message: String,
    },
    /// A skeleton that breaks a structural rule (duplicate names, parent after child, ...).
    InvalidSkeleton(String),
    /// A motion whose curves do not fit its skeleton.
    InvalidMotion(String),
    /// An edit that cannot be carried out as given.
    Edit(String),
    /// A request that cannot be carried out as given: a statement's reference to a result set
    /// or match that does not exist, weights that select nothing, a picture that cannot be
    /// drawn, a compaction whose copy failed its check.
    Request(String),
    /// The statement was cancelled (Ctrl-C, [`crate::database::MotionDb::interrupt_flag`])
    /// before it finished; nothing it would have written was written.
    Cancelled,
    /// A half-open frame range that does not fit the motion.
    FrameRange {
        /// First frame of the range.
        start: usize,
        /// One past the last frame of the range.
        end: usize,
        /// Frame count of the motion.
        frames: usize,
    },
    /// The database file refused or failed an operation.
    Storage(mocapdb_storage::Error),
    /// A motion name that is already taken in the database.
    MotionExists(String),
    /// A stored record that does not decode (written by a newer or damaged build).
    BadRecord {
        /// The motion.
        motion: String,
        /// What is wrong.
        message: String,
    },
    /// A joint, channel, group or glob that names nothing in the skeleton.
    UnknownName {
        /// What kind of name it was (`joint`, `group`, `channel`).
        kind: &'static str,
        /// The name as given.
        name: String,
        /// The nearest valid name, when one is close.
        suggestion: Option<String>,
    },
    /// A statement that does not parse, rendered with the line and carets.
    Query {
        /// The rendered message (see `mocapdb_query::ParseError::render`).
        message: String,
        /// The 1-based line and column of the offending text in the statements given.
        position: (usize, usize),
    },
    /// An error about the part of a statement's text between bytes `start` and `end`.
    At {
        /// First byte of the offending text.
        start: usize,
        /// One past its last byte.
        end: usize,
        /// What is wrong there.
        error: Box<Error>,
    },
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Io { path, source } => write!(f, "{}: {}", path.display(), source),
            Error::Parse {
                format,
                file,
                line,
                column,
                message,
            } => write!(f, "{file}:{line}:{column}: {format} error: {message}"),
            Error::InvalidSkeleton(m) => write!(f, "invalid skeleton: {m}"),
            Error::InvalidMotion(m) => write!(f, "invalid motion: {m}"),
            Error::Edit(m) => write!(f, "cannot edit: {m}"),
            Error::Request(m) => f.write_str(m),
            Error::Cancelled => f.write_str("cancelled (Ctrl-C): nothing was changed"),
            Error::FrameRange { start, end, frames } => write!(
                f,
                "frame range [{start}:{end}) does not fit a motion of {frames} frames \
                 (ranges are half-open: 0 <= start < end <= {frames})"
            ),
            Error::Storage(e) => write!(f, "database: {e}"),
            Error::MotionExists(n) => write!(
                f,
                "a motion named '{n}' already exists (use another name, or delete or rename it first)"
            ),
            Error::BadRecord { motion, message } => {
                write!(f, "stored motion '{motion}' cannot be read: {message}")
            }
            Error::UnknownName {
                kind,
                name,
                suggestion,
            } => {
                write!(f, "unknown {kind} '{name}'")?;
                if let Some(s) = suggestion {
                    write!(f, "; did you mean '{s}'?")?;
                }
                Ok(())
            }
            Error::Query { message, .. } => f.write_str(message.trim_start_matches("error: ")),
            Error::At { error, .. } => write!(f, "{error}"),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::Io { source, .. } => Some(source),
            Error::Storage(e) => Some(e),
            Error::At { error, .. } => Some(error.as_ref()),
            _ => None,
        }
    }
}

impl From<mocapdb_storage::Error> for Error {
    fn from(e: mocapdb_storage::Error) -> Error {
        Error::Storage(e)
    }
}

/// Result alias of the engine crate.
pub type Result<T> = std::result::Result<T, Error>;
