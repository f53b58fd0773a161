//! The staging of an import (see [`MotionDb::import_batches`]): batches commit under
//! internal names `\0import/<token>/<name>`, and one last transaction renames them all into
//! place, so an import is all or nothing whatever stops it. `<token>` is the importing
//! handle's reader-table token (`mocapdb_storage::Database::token`): staged records whose
//! handle is gone belong to an import that was killed, and are deleted by the next import
//! or a compaction.

use crate::database::{MotionDb, motion_index};
use crate::error::{Error, Result};

/// Prefix of every staged record.
pub const IMPORT_PREFIX: &str = "\0import/";

/// The name prefix of this handle's staged records.
pub(crate) fn stage_prefix(db: &MotionDb) -> String {
    let token = db
        .storage()
        .token()
        .unwrap_or_else(|| format!("pid-{}", std::process::id()));
    format!("{IMPORT_PREFIX}{token}/")
}

/// The staged records of `db`, grouped by their import's token.
fn staged(db: &MotionDb) -> Result<Vec<(String, String)>> {
    let r = db.storage().try_begin_read()?;
    Ok(r.record_names()?
        .into_iter()
        .filter_map(|n| {
            let rest = n.strip_prefix(IMPORT_PREFIX)?;
            let (token, _) = rest.split_once('/')?;
            Some((token.to_string(), n.clone()))
        })
        .collect())
}

/// Deletes the staged records of imports whose handle is gone (killed part-way); returns how
/// many. An import still running, in this process or another, is left alone.
pub fn remove_dead_stages(db: &MotionDb) -> Result<usize> {
    let dead: Vec<String> = staged(db)?
        .into_iter()
        .filter(|(token, _)| !db.storage().is_live(token).unwrap_or(true))
        .map(|(_, name)| name)
        .collect();
    delete(db, &dead)?;
    Ok(dead.len())
}

/// The staged records of imports that are not running (for the checker's word on them).
pub fn dead_stages(db: &MotionDb) -> Result<usize> {
    Ok(staged(db)?
        .into_iter()
        .filter(|(token, _)| !db.storage().is_live(token).unwrap_or(true))
        .count())
}

/// A motion staged by an import: its name, and the file it came from (for
/// [`crate::database::sources`], so the publish need not read its record again).
pub(crate) type Staged = (String, Option<crate::model::motion::Source>);

/// Renames every staged motion of `stage` into place in one transaction, or none if a name
/// is taken meanwhile; with `replace`, a motion of the same name is deleted in that
/// transaction first. `entries[i]` are the R-tree entries `names[i]`'s record was written
/// with: they enter the tree together, by one [`WriteTxn::rtree_insert_many`] (which packs a
/// batch large next to the tree by bulk load), rather than read back from every record and
/// inserted box by box, which took a tenth of a 1 M-frame import.
///
/// [`WriteTxn::rtree_insert_many`]: mocapdb_storage::WriteTxn::rtree_insert_many
pub(crate) fn publish(
    db: &MotionDb,
    stage: &str,
    names: &[Staged],
    entries: Vec<motion_index::Entries>,
    replace: bool,
) -> Result<()> {
    if names.is_empty() {
        return Ok(());
    }
    if entries.len() != names.len() {
        return Err(Error::Request(format!(
            "an import staged {} motions but wrote the index entries of {}",
            names.len(),
            entries.len()
        )));
    }
    let mut w = db.begin_write()?;
    for (n, _) in names {
        if replace && w.get_record(n)?.is_some() {
            motion_index::delete(&mut w, n)?;
        }
    }
    // Before the renames: a database without a sources record builds it from the visible
    // records, which the staged ones are not yet (so it reads only those stored before).
    let sources = names.iter().map(|(n, s)| (n.as_str(), s.as_ref()));
    crate::database::sources::written(&mut w, sources)?;
    for (n, _) in names {
        w.rename_record(&format!("{stage}{n}"), n)
            .map_err(|e| match e {
                mocapdb_storage::Error::NameExists(_) => Error::MotionExists(n.clone()),
                e => e.into(),
            })?;
    }
    w.rtree_insert_many(entries.into_iter().flatten().collect())?;
    w.commit()?;
    Ok(())
}

/// Deletes this handle's staged records.
pub(crate) fn discard(db: &MotionDb, stage: &str) -> Result<()> {
    let mine: Vec<String> = staged(db)?
        .into_iter()
        .map(|(_, n)| n)
        .filter(|n| n.starts_with(stage))
        .collect();
    delete(db, &mine)
}

fn delete(db: &MotionDb, names: &[String]) -> Result<()> {
    if names.is_empty() {
        return Ok(());
    }
    let mut w = db.begin_write()?;
    for n in names {
        motion_index::delete(&mut w, n)?;
    }
    w.commit()?;
    Ok(())
}

/// What an import of files does with a motion name already in the database.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum OnExisting {
    /// Refuse the import before anything is read ([`Error::MotionExists`]).
    #[default]
    Refuse,
    /// Leave the file out (and the stored motion as it is).
    Skip,
    /// Let the file replace the stored motion.
    Replace,
}

/// The files an import will read, after its names were checked ([`MotionDb::plan_files`]).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct FilePlan {
    /// Files to read, in order.
    pub files: Vec<std::path::PathBuf>,
    /// Names already in the database whose files are left out ([`OnExisting::Skip`]).
    pub skipped: Vec<String>,
}

impl MotionDb {
    /// Checks an import's names before anything is read, so a clash found at the last of a
    /// thousand files writes nothing: each file is named after its stem (or `name`, which
    /// needs exactly one file); none may repeat among the files; one already stored (for an
    /// FBX or glTF file, the stem or any `stem/take`) is treated as `on_existing` says. The
    /// takes of a scene file are checked again once read, before the first write.
    pub fn plan_files(
        &self,
        files: &[std::path::PathBuf],
        name: Option<&str>,
        on_existing: OnExisting,
    ) -> Result<FilePlan> {
        if name.is_some() && files.len() != 1 {
            return Err(Error::Request(format!(
                "a given name names one motion, but {} files were given",
                files.len()
            )));
        }
        let existing: std::collections::HashSet<String> = self.names()?.into_iter().collect();
        let mut seen = std::collections::HashSet::new();
        let mut plan = FilePlan::default();
        for f in files {
            let n = match name {
                Some(n) => n.to_string(),
                None => f
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default(),
            };
            if !seen.insert(n.clone()) {
                return Err(Error::Request(format!(
                    "two files would both be motion '{n}' (the second: {}); rename one, or import it under another name",
                    f.display()
                )));
            }
            // A scene file's motions are `stem/take`: any of those stored takes the stem.
            let taken = existing.contains(&n)
                || (crate::formats::is_scene_file(f)
                    && existing
                        .iter()
                        .any(|e| e.strip_prefix(&n).is_some_and(|r| r.starts_with('/'))));
            match (taken, on_existing) {
                (true, OnExisting::Skip) => plan.skipped.push(n),
                (true, OnExisting::Refuse) => return Err(Error::MotionExists(n)),
                _ => plan.files.push(f.clone()),
            }
        }
        Ok(plan)
    }
}
