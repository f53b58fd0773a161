//! The storage crate's one error type. Every inconsistency found in a file names the page.

use std::fmt;

/// A page number in the database file.
pub type PageId = u64;

/// Errors of `mocapdb-storage`.
#[derive(Debug)]
#[non_exhaustive]
pub enum Error {
    /// The operating system refused an operation.
    Io {
        /// What was being done (`"read"`, `"write"`, `"sync"`, `"open"`, ...).
        op: &'static str,
        /// The OS error.
        source: std::io::Error,
    },
    /// Another write transaction (of this handle, or of another process past the lock
    /// timeout) holds the writer lock.
    Locked,
    /// The database cannot be used now, for the reason given (a compaction holds it, other
    /// handles keep a compaction out, ...); nothing is wrong with the file.
    Busy(String),
    /// The file this handle opened was replaced (a compaction renamed its copy over it):
    /// writing here would be lost, so the handle must be reopened.
    Replaced,
    /// The file is not a mocapdb database.
    NotADatabase(String),
    /// The file was written by a format version this build cannot read.
    UnsupportedVersion {
        /// Version found in the file.
        found: u32,
        /// Newest version this build reads.
        supported: u32,
    },
    /// A page's stored checksum does not match its contents.
    ChecksumMismatch {
        /// The page.
        page: PageId,
        /// Checksum computed from the contents.
        got: u32,
        /// Checksum stored in the page (or in the parent that points to it).
        expected: u32,
    },
    /// A structural inconsistency.
    Corrupted {
        /// The page where it was found.
        page: PageId,
        /// What is wrong.
        what: String,
    },
    /// Neither meta slot holds a valid committed state.
    NoValidMeta {
        /// Why slot A was rejected.
        slot_a: String,
        /// Why slot B was rejected.
        slot_b: String,
    },
    /// An earlier write or sync failed; the handle refuses further writes until reopened.
    Poisoned,
    /// A catalog name is already taken.
    NameExists(String),
    /// A catalog name does not exist.
    NotFound(String),
    /// A value exceeds a format limit.
    TooLarge {
        /// What was too large.
        what: &'static str,
        /// Its size.
        len: u64,
        /// The limit.
        max: u64,
    },
    /// A caller passed something unusable (NaN coordinates, an empty name, ...).
    InvalidArgument(String),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Io { op, source } => write!(f, "I/O error during {op}: {source}"),
            Error::Locked => f.write_str(
                "database is locked: another write transaction is in progress (in this process or another); try again when it commits",
            ),
            Error::Busy(why) => write!(f, "database is busy: {why}"),
            Error::Replaced => f.write_str(
                "the database file was replaced since it was opened (compacted?): reopen it",
            ),
            Error::NotADatabase(why) => write!(f, "not a mocapdb database: {why}"),
            Error::UnsupportedVersion { found, supported } => write!(
                f,
                "database format version {found} is newer than this build supports ({supported}); upgrade mocapdb"
            ),
            Error::ChecksumMismatch {
                page,
                got,
                expected,
            } => write!(
                f,
                "checksum mismatch on page {page}: computed {got:#010x}, stored {expected:#010x}"
            ),
            Error::Corrupted { page, what } => write!(f, "corrupted page {page}: {what}"),
            Error::NoValidMeta { slot_a, slot_b } => write!(
                f,
                "no valid committed state: meta slot A: {slot_a}; meta slot B: {slot_b}"
            ),
            Error::Poisoned => f.write_str(
                "an earlier write failed; reopen the database (its last committed state is intact)",
            ),
            Error::NameExists(n) => write!(f, "name '{n}' already exists"),
            Error::NotFound(n) => write!(f, "no record named '{n}'"),
            Error::TooLarge { what, len, max } => {
                write!(f, "{what} of {len} exceeds the limit of {max}")
            }
            Error::InvalidArgument(m) => write!(f, "invalid argument: {m}"),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

impl Error {
    pub(crate) fn io(op: &'static str) -> impl FnOnce(std::io::Error) -> Error {
        move |source| Error::Io { op, source }
    }

    pub(crate) fn corrupted(page: PageId, what: impl Into<String>) -> Error {
        Error::Corrupted {
            page,
            what: what.into(),
        }
    }
}

/// Result alias of the storage crate.
pub type Result<T> = std::result::Result<T, Error>;
