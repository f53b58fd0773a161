//! Where each motion came from, in one place `SHOW MOTIONS` can read at once.
//!
//! A motion's record keeps its source (path, SHA-256, length; `DESCRIBE` shows it), but
//! listing a library from the records means decoding thousands of them (0.16 s warm and 1.4 s
//! cold for 2,287 motions). So every visible motion's source is also kept in one internal
//! record, [`SOURCES_RECORD`]: a JSON object from motion name to source, rewritten once per
//! transaction that changes which motions are visible or what they came from (an import's
//! batch or publish, a delete, a rename, an undo) and checked against the records by
//! `mocapdb check`.
//!
//! A database written before this record has none. Reading then falls back to the records
//! (slow but right); the first transaction that updates it builds it from every record
//! first, and `mocapdb compact` builds it too, so once the record exists it lists every
//! sourced motion. It is written even when empty, because "no record" means "not built yet".

use crate::database::motion_index::visible;
use crate::database::record::StoredSource;
use crate::database::{bad, document};
use crate::error::{Error, Result};
use crate::model::motion::Source;
use mocapdb_storage::{ReadTxn, Record, WriteTxn};
use std::collections::BTreeMap;

/// The internal record holding every visible motion's source.
pub const SOURCES_RECORD: &str = "\0sources";

/// Each sourced motion's source, by name.
pub type Sources = BTreeMap<String, Source>;

fn decode(rec: &Record) -> Result<Sources> {
    serde_json::from_slice(&rec.data)
        .map_err(|e| bad(SOURCES_RECORD, format!("the sources do not decode: {e}")))
}

/// The records of a snapshot: a read transaction's, or a write transaction's own.
pub(crate) trait Records {
    /// The record `name`, if it exists.
    fn record(&self, name: &str) -> Result<Option<Record>>;
    /// Every record name, sorted.
    fn names(&self) -> Result<Vec<String>>;
}

impl Records for ReadTxn {
    fn record(&self, name: &str) -> Result<Option<Record>> {
        Ok(self.get_record(name)?)
    }
    fn names(&self) -> Result<Vec<String>> {
        Ok(self.record_names()?)
    }
}

impl Records for WriteTxn {
    fn record(&self, name: &str) -> Result<Option<Record>> {
        Ok(self.get_record(name)?)
    }
    fn names(&self) -> Result<Vec<String>> {
        Ok(self.record_names()?)
    }
}

/// The sources as kept in the record, or `None` if this database has no such record yet.
pub(crate) fn kept(r: &impl Records) -> Result<Option<Sources>> {
    r.record(SOURCES_RECORD)?
        .map(|rec| decode(&rec))
        .transpose()
}

/// The sources as every visible motion's record says: what the kept record must equal.
pub(crate) fn from_records(r: &impl Records) -> Result<Sources> {
    let mut out = Sources::new();
    for name in r.names()? {
        if !visible(&name) {
            continue;
        }
        if let Some(src) = source_in(r, &name)? {
            out.insert(name, src);
        }
    }
    Ok(out)
}

/// The source motion `name`'s record names, if any.
fn source_in(r: &impl Records, name: &str) -> Result<Option<Source>> {
    let Some(rec) = r.record(name)? else {
        return Ok(None);
    };
    Ok(document(name, &rec.data)?
        .source
        .as_ref()
        .map(StoredSource::to_source))
}

/// The sources of every motion: the kept record, or (a database without one) the records.
pub(crate) fn all(r: &ReadTxn) -> Result<Sources> {
    match kept(r)? {
        Some(s) => Ok(s),
        None => from_records(r),
    }
}

impl crate::database::MotionDb {
    /// Every motion's source file (the motions imported from a file), by name, from one
    /// record (see the module's documentation).
    ///
    /// ```
    /// use mocapdb::database::MotionDb;
    /// use mocapdb::synthetic;
    /// let db = MotionDb::in_memory().unwrap();
    /// let take = synthetic::generate(&synthetic::Config { seconds: 2.0, ..Default::default() });
    /// db.insert(&take.motion).unwrap();
    /// // A generated motion came from no file.
    /// assert!(db.sources().unwrap().is_empty());
    /// ```
    pub fn sources(&self) -> Result<Sources> {
        all(&self.storage().begin_read())
    }
}

fn put(w: &mut WriteTxn, sources: &Sources) -> Result<()> {
    let data = serde_json::to_vec(sources)
        .map_err(|e| Error::Request(format!("cannot encode the sources: {e}")))?;
    w.put_record(
        SOURCES_RECORD,
        &Record {
            data,
            blobs: Vec::new(),
        },
    )?;
    Ok(())
}

/// Applies `change` to the kept sources in `w` (built from the records first if there are
/// none yet), writing the record only if it changed or was not there.
fn update(w: &mut WriteTxn, change: impl FnOnce(&mut Sources)) -> Result<()> {
    let kept = kept(w)?;
    let mut sources = match &kept {
        Some(k) => k.clone(),
        None => from_records(w)?,
    };
    change(&mut sources);
    if kept.as_ref() != Some(&sources) {
        put(w, &sources)?;
    }
    Ok(())
}

/// Records that the visible motions `motions` (name, source) were just written in `w`: a
/// motion without a source loses any it had.
pub(crate) fn written<'a>(
    w: &mut WriteTxn,
    motions: impl IntoIterator<Item = (&'a str, Option<&'a Source>)>,
) -> Result<()> {
    let motions: Vec<_> = motions.into_iter().collect();
    if motions.is_empty() {
        return Ok(());
    }
    update(w, |s| {
        for (name, src) in motions {
            match src {
                Some(src) => s.insert(name.to_string(), src.clone()),
                None => s.remove(name),
            };
        }
    })
}

/// Records that the visible motions `names` were just put in place in `w` by a rename or a
/// restore: each one's source is read from its record.
pub(crate) fn restored(w: &mut WriteTxn, names: &[String]) -> Result<()> {
    let found = names
        .iter()
        .map(|n| Ok((n.clone(), source_in(w, n)?)))
        .collect::<Result<Vec<_>>>()?;
    written(w, found.iter().map(|(n, s)| (n.as_str(), s.as_ref())))
}

/// Forgets the sources of `names` in `w` (the motions are being deleted).
pub(crate) fn forget(w: &mut WriteTxn, names: &[String]) -> Result<()> {
    update(w, |s| {
        for n in names {
            s.remove(n);
        }
    })
}

/// Moves `from`'s source to `to` in `w` (the motion is being renamed).
pub(crate) fn rename(w: &mut WriteTxn, from: &str, to: &str) -> Result<()> {
    update(w, |s| {
        if let Some(src) = s.remove(from) {
            s.insert(to.to_string(), src);
        }
    })
}

/// Builds the record from the records in `w` (compaction's copy) unless it already says
/// the same (rewriting it would leave its old pages free in a file compaction just packed).
pub(crate) fn rebuild(w: &mut WriteTxn) -> Result<()> {
    let sources = from_records(w)?;
    if kept(w)?.as_ref() != Some(&sources) {
        put(w, &sources)?;
    }
    Ok(())
}
