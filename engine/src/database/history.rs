//! Edits as transactions, and their history: `EDIT ... REPLICATE TO ...`, `HISTORY`, `UNDO`.
//!
//! One edit, with all its replications, is one write transaction. Before a motion is
//! replaced, its record (with every blob it owns: curves, features, MBRs) is renamed to
//! `\0undo/<edit id>/<motion>`, so nothing of it is copied or rewritten; the edited motion is
//! written under the old name with fresh features and MBRs (the index is per motion, so the
//! update costs O(that motion), whatever the size of the database). A log record
//! `\0edit/<edit id>` keeps the statement, the clips touched and a CRC of each edited
//! motion's curves.
//!
//! `UNDO` reverts the newest edit in one transaction: it checks that each motion it touched
//! still holds the curves the edit wrote (else a later rename, delete or re-import would be
//! silently overwritten, and it refuses), deletes those records and renames the saved ones
//! back. The restored records are the old records themselves, so curves, features, MBRs and
//! every MATCH answer are bit-for-bit those before the edit. History survives reopening.

use crate::database::{MotionDb, derive, motion_index, reserved, write_motions};
use crate::edit::Step;
use crate::edit::replicate::{Alignment, Outcome, Target, replicate};
use crate::error::{Error, Result};
use crate::model::motion::{FrameRange, Motion};
use mocapdb_storage::Record;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

const LOG_PREFIX: &str = "\0edit/";
pub(crate) const UNDO_PREFIX: &str = "\0undo/";

/// An `EDIT`: the clip, the steps, and the matches to replicate them to.
#[derive(Debug, Clone, PartialEq)]
pub struct EditRequest {
    /// The edited clip's motion (a stored motion).
    pub motion: String,
    /// The edited clip's frames.
    pub range: FrameRange,
    /// The steps, applied in order.
    pub steps: Vec<Step>,
    /// The matches the edit is replicated to (none for a plain edit).
    pub targets: Vec<Target>,
    /// How matches are aligned to the clip.
    pub alignment: Alignment,
    /// The statement's text, for `HISTORY`.
    pub statement: String,
}

/// One clip an edit changed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Touched {
    /// Motion name.
    pub motion: String,
    /// Frames before the edit, `[start, end)`.
    pub before: (usize, usize),
    /// Frames after the edit.
    pub after: (usize, usize),
    /// The strength the edit was applied with (1 for the edited clip).
    pub strength: f64,
}

/// One entry of the edit history.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HistoryEntry {
    /// Edit number, from 1.
    pub id: u64,
    /// The statement.
    pub statement: String,
    /// The clips changed: the edited clip first, then each match.
    pub clips: Vec<Touched>,
    /// Each motion changed and the CRC-32 of its curves after the edit.
    pub motions: Vec<(String, u32)>,
}

/// CRC-32 of a motion's curves (their `f32` bits, little-endian): how `UNDO` tells that a
/// motion still holds what the edit wrote.
pub fn curves_crc(m: &Motion) -> u32 {
    let mut h = crc32fast::Hasher::new();
    for v in m.curves() {
        h.update(&v.to_bits().to_le_bytes());
    }
    h.finalize()
}

/// True for the catalog names the edit history owns (log entries and saved records).
pub fn is_history(name: &str) -> bool {
    name.starts_with(LOG_PREFIX) || name.starts_with(UNDO_PREFIX)
}

fn log_name(id: u64) -> String {
    format!("{LOG_PREFIX}{id:010}")
}

/// The catalog name of the record an edit saved for `UNDO`.
pub fn undo_name(id: u64, motion: &str) -> String {
    format!("{UNDO_PREFIX}{id:010}/{motion}")
}

impl MotionDb {
    /// Applies an edit and its replications in one transaction, and records it for `UNDO`.
    ///
    /// ```
    /// use mocapdb::database::MotionDb;
    /// use mocapdb::edit::{Op, Step, replicate::Alignment};
    /// use mocapdb::database::history::EditRequest;
    /// use mocapdb::{FeatureSpace, FrameRange, synthetic};
    ///
    /// let db = MotionDb::in_memory().unwrap();
    /// let take = synthetic::generate(&synthetic::Config { seconds: 4.0, fps: 30.0, ..Default::default() });
    /// db.insert(&take.motion).unwrap();
    /// let before = db.load("synthetic").unwrap().unwrap();
    /// let report = db.edit(&EditRequest {
    ///     motion: "synthetic".into(),
    ///     range: FrameRange { start: 30, end: 90 },
    ///     steps: vec![Step { op: Op::Smooth(3.0), targets: vec!["arms".into()] }],
    ///     targets: Vec::new(),
    ///     alignment: Alignment { space: FeatureSpace::Rotations, weights: Default::default(), measure: Default::default(), maps: Default::default() },
    ///     statement: "EDIT synthetic[30:90] SET smooth(arms, sigma = 3)".into(),
    /// }).unwrap();
    /// assert_eq!(report.id, 1);
    /// assert_ne!(db.load("synthetic").unwrap().unwrap(), before);
    /// db.undo().unwrap();
    /// assert_eq!(db.load("synthetic").unwrap().unwrap(), before);
    /// ```
    pub fn edit(&self, req: &EditRequest) -> Result<HistoryEntry> {
        reserved(&req.motion)?;
        let mut motions = self.edit_motions(req)?;
        if req.steps.is_empty() {
            return Err(Error::Edit("an edit needs at least one operation".into()));
        }
        // An edited motion still comes from its file.
        let sources: BTreeMap<String, _> = motions
            .iter()
            .map(|(n, m)| (n.clone(), m.source().cloned()))
            .collect();
        let outcome = replicate(
            &mut motions,
            &req.motion,
            req.range,
            &req.targets,
            &req.steps,
            &req.alignment,
        )?;
        for (n, m) in motions.iter_mut() {
            m.set_source(sources.get(n).cloned().flatten());
        }
        // The last moment a Ctrl-C can stop the edit with nothing written.
        self.check_interrupt()?;
        let id = self.history()?.last().map_or(1, |e| e.id + 1);
        let entry = entry(id, req, &outcome, &motions);
        self.commit_edit(&entry, motions.into_values().collect())?;
        Ok(entry)
    }

    /// Every motion an edit touches (the clip's and each target's), loaded once each: what
    /// [`MotionDb::edit`] changes and [`crate::edit::replicate::replicate`] works on.
    pub fn edit_motions(&self, req: &EditRequest) -> Result<BTreeMap<String, Motion>> {
        let mut motions = BTreeMap::new();
        for name in std::iter::once(&req.motion).chain(req.targets.iter().map(|t| &t.motion)) {
            if !motions.contains_key(name) {
                let m = self.load(name)?.ok_or_else(|| Error::UnknownName {
                    kind: "motion",
                    name: name.clone(),
                    suggestion: None,
                })?;
                motions.insert(name.clone(), m);
            }
        }
        Ok(motions)
    }

    fn commit_edit(&self, entry: &HistoryEntry, motions: Vec<Motion>) -> Result<()> {
        let config = self.config()?;
        let segment_frames = config.segment_frames;
        let maps = self.skeleton_maps()?;
        let derived = derive(&motions, &config, &maps);
        let mut w = self.begin_write()?;
        let derived = crate::database::derived_under(&w, &motions, &config, &maps, derived)?;
        // The originals keep their bytes under internal names (their keys leave the R-tree
        // with the rename); the edited motions go in under the motions' names.
        for m in &motions {
            motion_index::rename(&mut w, m.name(), &undo_name(entry.id, m.name()))?;
        }
        write_motions(&mut w, &motions, &derived, segment_frames)?;
        let data = serde_json::to_vec(entry)
            .map_err(|e| Error::Edit(format!("cannot encode the history entry: {e}")))?;
        w.insert_record(
            &log_name(entry.id),
            &Record {
                data,
                blobs: Vec::new(),
            },
        )?;
        w.commit()?;
        Ok(())
    }

    /// Motion `motion` as it was before edit `id`, as the history keeps it for UNDO (`None`
    /// if the history holds no such copy). The saved copies are not motions: no statement
    /// names them.
    pub fn load_before_edit(&self, id: u64, motion: &str) -> Result<Option<Motion>> {
        let name = undo_name(id, motion);
        let Some((r, rec, doc)) = self.record(&name)? else {
            return Ok(None);
        };
        Ok(Some(crate::database::motion_of(&name, &r, &rec, &doc)?))
    }

    /// Every edit still undoable, oldest first.
    pub fn history(&self) -> Result<Vec<HistoryEntry>> {
        let r = self.storage().begin_read();
        let mut out = Vec::new();
        for name in r.record_names()? {
            if !name.starts_with(LOG_PREFIX) {
                continue;
            }
            let Some(rec) = r.get_record(&name)? else {
                continue;
            };
            let e: HistoryEntry =
                serde_json::from_slice(&rec.data).map_err(|e| Error::BadRecord {
                    motion: name.escape_default().to_string(),
                    message: format!("history entry does not decode: {e}"),
                })?;
            out.push(e);
        }
        Ok(out)
    }

    /// Reverts the newest edit; returns it, or `None` if there is nothing to undo.
    pub fn undo(&self) -> Result<Option<HistoryEntry>> {
        let Some(last) = self.history()?.pop() else {
            return Ok(None);
        };
        for (name, crc) in &last.motions {
            let now = self.load(name)?;
            if now.as_ref().map(curves_crc) != Some(*crc) {
                let what = if now.is_none() {
                    "is gone (deleted or renamed)"
                } else {
                    "has changed (deleted and re-imported?)"
                };
                return Err(Error::Request(format!(
                    "cannot undo edit {}: motion '{name}' {what} since; restore it first",
                    last.id
                )));
            }
        }
        let mut w = self.begin_write()?;
        for (name, _) in &last.motions {
            motion_index::delete(&mut w, name)?;
            motion_index::rename(&mut w, &undo_name(last.id, name), name)?;
        }
        let names: Vec<String> = last.motions.iter().map(|(n, _)| n.clone()).collect();
        crate::database::sources::restored(&mut w, &names)?;
        w.delete_record(&log_name(last.id))?;
        w.commit()?;
        Ok(Some(last))
    }
}

fn entry(
    id: u64,
    req: &EditRequest,
    outcome: &Outcome,
    motions: &BTreeMap<String, Motion>,
) -> HistoryEntry {
    let touched = |motion: &str, before: FrameRange, after: FrameRange, strength: f64| Touched {
        motion: motion.to_string(),
        before: (before.start, before.end),
        after: (after.start, after.end),
        strength,
    };
    let mut clips = vec![touched(&req.motion, req.range, outcome.query, 1.0)];
    for (t, after) in req.targets.iter().zip(&outcome.targets) {
        clips.push(touched(&t.motion, t.range, *after, t.strength));
    }
    HistoryEntry {
        id,
        statement: req.statement.clone(),
        clips,
        motions: motions
            .iter()
            .map(|(n, m)| (n.clone(), curves_crc(m)))
            .collect(),
    }
}
