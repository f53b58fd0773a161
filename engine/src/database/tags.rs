//! Tags on motions: `TAG "07_01" 'walk'`, searchable with `IN TAG 'walk'` and listed by
//! `SHOW MOTIONS`.
//!
//! All tags live in one internal record, [`TAGS_RECORD`]: a JSON object from motion name to
//! its sorted tags. A library has thousands of motions with a few short tags each, so one
//! small record read per query that names a tag costs less than a field in every motion
//! record, and tagging never rewrites a motion. Deleting or renaming a motion updates the
//! record in the same transaction.

use crate::database::{MotionDb, bad};
use crate::error::{Error, Result};
use mocapdb_storage::{Record, WriteTxn};
use std::collections::{BTreeMap, BTreeSet};

/// The internal record holding every motion's tags.
pub const TAGS_RECORD: &str = "\0tags";

/// The longest tag, in characters.
pub const MAX_TAG: usize = 64;

/// Each tagged motion's tags.
pub type Tags = BTreeMap<String, BTreeSet<String>>;

fn tags_of(rec: Option<Record>) -> Result<Tags> {
    match rec {
        None => Ok(Tags::new()),
        Some(r) => serde_json::from_slice(&r.data)
            .map_err(|e| bad(TAGS_RECORD, format!("the tags do not decode: {e}"))),
    }
}

fn put(w: &mut WriteTxn, tags: &Tags) -> Result<()> {
    if tags.is_empty() {
        if w.get_record(TAGS_RECORD)?.is_some() {
            w.delete_record(TAGS_RECORD)?;
        }
        return Ok(());
    }
    let data = serde_json::to_vec(tags)
        .map_err(|e| Error::Request(format!("cannot encode the tags: {e}")))?;
    w.put_record(
        TAGS_RECORD,
        &Record {
            data,
            blobs: Vec::new(),
        },
    )?;
    Ok(())
}

/// Forgets the tags of `names` in `w` (the motions are being deleted), rewriting the record
/// once whatever their number.
pub(crate) fn forget(w: &mut WriteTxn, names: &[String]) -> Result<()> {
    let mut tags = tags_of(w.get_record(TAGS_RECORD)?)?;
    let before = tags.len();
    for n in names {
        tags.remove(n);
    }
    if tags.len() != before {
        put(w, &tags)?;
    }
    Ok(())
}

/// Moves `from`'s tags to `to` in `w` (the motion is being renamed).
pub(crate) fn rename(w: &mut WriteTxn, from: &str, to: &str) -> Result<()> {
    let mut tags = tags_of(w.get_record(TAGS_RECORD)?)?;
    if let Some(t) = tags.remove(from) {
        tags.insert(to.to_string(), t);
        put(w, &tags)?;
    }
    Ok(())
}

fn check_tag(tag: &str) -> Result<()> {
    if tag.is_empty() || tag.chars().count() > MAX_TAG || tag.chars().any(char::is_control) {
        return Err(Error::Request(format!(
            "'{}' is not a tag: a tag is 1 to {MAX_TAG} characters, none of them control \
             characters",
            tag.escape_default()
        )));
    }
    Ok(())
}

impl MotionDb {
    /// Every tagged motion's tags.
    pub fn tags(&self) -> Result<Tags> {
        tags_of(self.storage().begin_read().get_record(TAGS_RECORD)?)
    }

    /// The motions tagged `tag`, sorted.
    pub fn tagged(&self, tag: &str) -> Result<Vec<String>> {
        Ok(self
            .tags()?
            .into_iter()
            .filter(|(_, t)| t.contains(tag))
            .map(|(m, _)| m)
            .collect())
    }

    /// The motions a `TAG`/`UNTAG` target names: one motion, or every match of a glob (an
    /// error if none).
    fn tag_targets(&self, motion: &str, glob: bool) -> Result<Vec<String>> {
        if glob {
            return self.names_matching_some(motion);
        }
        crate::database::reserved(motion)?;
        let names = self.names()?;
        if !names.iter().any(|n| n == motion) {
            return Err(Error::UnknownName {
                kind: "motion",
                name: motion.to_string(),
                suggestion: crate::features::body_parts::nearest(motion, names),
            });
        }
        Ok(vec![motion.to_string()])
    }

    /// Adds `tags` to `motion` (every match if `glob`), in one transaction; returns the
    /// motions tagged.
    ///
    /// ```
    /// use mocapdb::database::MotionDb;
    /// use mocapdb::synthetic;
    /// let db = MotionDb::in_memory().unwrap();
    /// let take = synthetic::generate(&synthetic::Config { seconds: 2.0, ..Default::default() });
    /// db.insert(&take.motion).unwrap();
    /// db.tag("synthetic", false, &["walk".to_string()]).unwrap();
    /// assert_eq!(db.tagged("walk").unwrap(), ["synthetic"]);
    /// ```
    pub fn tag(&self, motion: &str, glob: bool, tags: &[String]) -> Result<Vec<String>> {
        for t in tags {
            check_tag(t)?;
        }
        let names = self.tag_targets(motion, glob)?;
        let mut w = self.begin_write()?;
        let mut all = tags_of(w.get_record(TAGS_RECORD)?)?;
        for n in &names {
            all.entry(n.clone())
                .or_default()
                .extend(tags.iter().cloned());
        }
        put(&mut w, &all)?;
        w.commit()?;
        Ok(names)
    }

    /// Removes `tags` (all of them if `None`) from `motion` (every match if `glob`); returns
    /// the motions untagged.
    pub fn untag(&self, motion: &str, glob: bool, tags: Option<&[String]>) -> Result<Vec<String>> {
        let names = self.tag_targets(motion, glob)?;
        let mut w = self.begin_write()?;
        let mut all = tags_of(w.get_record(TAGS_RECORD)?)?;
        for n in &names {
            match tags {
                None => {
                    all.remove(n);
                }
                Some(tags) => {
                    if let Some(t) = all.get_mut(n) {
                        for tag in tags {
                            t.remove(tag);
                        }
                        if t.is_empty() {
                            all.remove(n);
                        }
                    }
                }
            }
        }
        put(&mut w, &all)?;
        w.commit()?;
        Ok(names)
    }
}
