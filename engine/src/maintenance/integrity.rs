//! `mocapdb check`: the storage checker, then the motions against their index.
//!
//! The storage layer verifies pages, checksums, the R-tree, the catalog and the free list
//! (`mocapdb_storage::check`). On a file that passes, every motion record must then decode,
//! its curves and features must read back (each blob page's CRC is verified on read), and
//! every stored MBR blob must equal the MBRs recomputed from the stored features: the index
//! agrees with the data, segment by segment, nothing missing and nothing extra. Each keyed
//! space's R-tree keys must equal the keys recomputed from its features in its family's
//! projection, the catalog summary must describe the record, and the storage R-tree must
//! hold exactly the keys of the motions (docs/design.md 9.10): every motion's, each once,
//! under its record and superblock, and nothing else. The records saved for `UNDO` get the
//! same checks (their keys stay out of the tree), and each must belong to an edit of the
//! history.

use crate::database::MotionDb;
use crate::features::FeatureSpace;
use crate::matching::segment::Segments;
use mocapdb_storage::{FileBackend, Payload, Problem, Report};
use std::collections::HashMap;
use std::path::Path;

/// What [`check_file`] found.
#[derive(Debug, Clone)]
pub struct CheckReport {
    /// The storage layer's report; motion-level findings are appended to its problems.
    pub storage: Report,
    /// Motions verified.
    pub motions: usize,
    /// Segment MBRs compared.
    pub segments: u64,
    /// R-tree keys compared (with the features, and with the tree).
    pub keys: u64,
    /// Why nothing could be checked now although nothing is wrong (a compaction holds
    /// the database).
    pub busy: Option<String>,
}

impl CheckReport {
    /// True if nothing is wrong (and the check ran).
    pub fn is_clean(&self) -> bool {
        self.busy.is_none() && self.storage.is_clean()
    }
}

/// Checks a database file without writing to it. `quick` stops after the storage check.
/// It reads one snapshot, pinned like any reader's, so a writer in another process may
/// commit meanwhile; a file that does not open is checked raw, to say what is wrong.
pub fn check_file(path: &Path, quick: bool) -> CheckReport {
    let mut report = CheckReport {
        storage: Report::default(),
        motions: 0,
        segments: 0,
        keys: 0,
        busy: None,
    };
    match mocapdb_storage::Database::open_read_only(path) {
        Ok(db) => {
            report.storage = db.check();
            if !quick && report.storage.is_clean() {
                check_motions(&MotionDb::from_storage(db), &mut report);
            }
        }
        Err(mocapdb_storage::Error::Busy(why)) => report.busy = Some(why),
        Err(_) => {
            report.storage = match FileBackend::open_read_only(path) {
                Ok(b) => mocapdb_storage::check(&b),
                Err(e) => Report {
                    problems: vec![Problem {
                        page: None,
                        object: "file".into(),
                        message: format!("{}: {e}", path.display()),
                    }],
                    unreadable: true,
                    ..Report::default()
                },
            };
            if report.storage.is_clean() {
                // The raw check found nothing, yet the file does not open: say why.
                if let Err(e) = mocapdb_storage::Database::open_read_only(path) {
                    report.storage.problems.push(Problem {
                        page: None,
                        object: "database".into(),
                        message: e.to_string(),
                    });
                }
            }
        }
    }
    report
}

/// The full check of an open database (any backend, in memory too): the storage checker,
/// then the motions and the history's saved records against their MBRs.
pub fn check_db(db: &MotionDb) -> CheckReport {
    let mut report = CheckReport {
        storage: db.storage().check(),
        motions: 0,
        segments: 0,
        keys: 0,
        busy: None,
    };
    if report.storage.is_clean() {
        check_motions(db, &mut report);
    }
    report
}

fn problem(report: &mut CheckReport, motion: &str, message: String) {
    report.storage.problems.push(Problem {
        page: None,
        object: format!("motion '{motion}'"),
        message,
    });
}

fn check_motions(db: &MotionDb, report: &mut CheckReport) {
    if let Err(e) = db.config() {
        problem(report, "settings", e.to_string());
    }
    let names = match db.names() {
        Ok(n) => n,
        Err(e) => return problem(report, "catalog", e.to_string()),
    };
    let mut tree = match tree_entries(db) {
        Ok(t) => t,
        Err(e) => return problem(report, "R-tree", e.to_string()),
    };
    match crate::database::import::dead_stages(db) {
        Ok(0) => {}
        Ok(n) => report.storage.warnings.push(format!(
            "{n} motion(s) staged by an import that did not finish (killed?): they are not in the database, and the next import or compaction deletes them"
        )),
        Err(e) => problem(report, "staged imports", e.to_string()),
    }
    let listed = db.motion_overview().unwrap_or_default();
    for (name, _, _) in listed.iter().filter(|m| m.1 == 0) {
        report.storage.warnings.push(format!(
            "motion '{name}' has no frames (an earlier version imported it): searches skip it; DELETE MOTION \"{name}\" removes it"
        ));
    }
    for name in names {
        report.motions += 1;
        check_motion(db, &name, &name, report);
        check_keys(db, &name, &name, Some(&mut tree), report);
    }
    // What is left names no motion's key: a leftover of a delete, or damage.
    if let Some(((record, h, space), _)) = tree.iter().next() {
        problem(
            report,
            "R-tree",
            format!(
                "{} entries name no motion's key, e.g. superblock {h} of space {space} of the record at page {record}",
                tree.len()
            ),
        );
    }
    check_history(db, report);
    check_sources(db, report);
}

/// The sources record `SHOW MOTIONS` reads must say what the motions' records say.
fn check_sources(db: &MotionDb, report: &mut CheckReport) {
    use crate::database::sources;
    let r = db.storage().begin_read();
    let found = sources::kept(&r).and_then(|k| Ok((k, sources::from_records(&r)?)));
    let (kept, want) = match found {
        Ok((Some(k), w)) => (k, w),
        Ok((None, _)) => return,
        Err(e) => return problem(report, "sources", e.to_string()),
    };
    for (name, src) in &want {
        match kept.get(name) {
            Some(k) if k == src => {}
            Some(k) => problem(
                report,
                name,
                format!(
                    "the sources record says it came from '{}', its record says '{}'",
                    k.path, src.path
                ),
            ),
            None => problem(
                report,
                name,
                "its source is missing from the sources record".into(),
            ),
        }
    }
    for name in kept.keys().filter(|n| !want.contains_key(*n)) {
        problem(
            report,
            name,
            "the sources record names it, but no such motion has a source".into(),
        );
    }
}

/// Every R-tree entry by (record blob, superblock, space), with its box's bits.
type TreeEntries = HashMap<(u64, u32, u8), Vec<u32>>;

fn tree_entries(db: &MotionDb) -> crate::Result<TreeEntries> {
    let r = db.storage().begin_read();
    let dims = r.rtree_dims();
    let all = mocapdb_storage::Rect::from_bounds(&vec![(f32::MIN, f32::MAX); dims])?;
    let mut out = HashMap::new();
    for (rect, p) in r.rtree_search(&all, mocapdb_storage::Query::Overlaps)? {
        let key = crate::database::motion_index::payload_parts(&p);
        let bits = rect.bounds().iter().map(|v| v.to_bits()).collect();
        if out.insert(key, bits).is_some() {
            return Err(crate::Error::BadRecord {
                motion: format!("record at page {}", key.0),
                message: format!("superblock {} is in the R-tree twice", key.1),
            });
        }
    }
    Ok(out)
}

/// A record's summary and keys against what its data says, and (for a motion: `tree` is
/// given) its keys against the R-tree, each found there once and taken out.
fn check_keys(
    db: &MotionDb,
    name: &str,
    label: &str,
    tree: Option<&mut TreeEntries>,
    report: &mut CheckReport,
) {
    let found = match db.index_state(name) {
        Ok(f) => f,
        Err(e) => return problem(report, label, e.to_string()),
    };
    let Some(state) = found else {
        return;
    };
    if let Some(m) = state.summary_mismatch {
        problem(report, label, m);
    }
    let mut tree = tree;
    for (space, stored, want, entries) in state.spaces {
        report.keys += entries.len() as u64;
        if stored != want {
            problem(
                report,
                label,
                format!("{space} R-tree keys disagree with the keys of its stored features"),
            );
        }
        let Some(tree) = tree.as_deref_mut() else {
            continue;
        };
        for (rect, p) in entries {
            let key = crate::database::motion_index::payload_parts(&p);
            let bits: Vec<u32> = rect.bounds().iter().map(|v| v.to_bits()).collect();
            match tree.remove(&key) {
                Some(b) if b == bits => {}
                Some(_) => problem(
                    report,
                    label,
                    format!("{space} superblock {} has another box in the R-tree", key.1),
                ),
                None => problem(
                    report,
                    label,
                    format!("{space} superblock {} is missing from the R-tree", key.1),
                ),
            }
        }
    }
}

/// Every edit in the history must have the saved record of each motion it changed (what
/// `UNDO` restores), intact; and every saved record must belong to an edit.
fn check_history(db: &MotionDb, report: &mut CheckReport) {
    let history = match db.history() {
        Ok(h) => h,
        Err(e) => return problem(report, "history", e.to_string()),
    };
    let mut expected = Vec::new();
    for e in &history {
        for (motion, _) in &e.motions {
            let saved = crate::database::history::undo_name(e.id, motion);
            let label = format!(
                "{motion}' before edit {}, '{}",
                e.id,
                saved.escape_default()
            );
            match db.record(&saved) {
                Ok(Some(_)) => {
                    check_motion(db, &saved, &label, report);
                    check_keys(db, &saved, &label, None, report);
                }
                Ok(None) => problem(
                    report,
                    &label,
                    "missing: UNDO of this edit cannot restore it".into(),
                ),
                Err(err) => problem(report, &label, err.to_string()),
            }
            expected.push(saved);
        }
    }
    let names = match db.storage().begin_read().record_names() {
        Ok(n) => n,
        Err(e) => return problem(report, "catalog", e.to_string()),
    };
    for n in names
        .iter()
        .filter(|n| n.starts_with(crate::database::history::UNDO_PREFIX))
    {
        if !expected.contains(n) {
            problem(
                report,
                &n.escape_default().to_string(),
                "a saved record that no edit in the history refers to".into(),
            );
        }
    }
}

/// One motion record (`name` in the catalog, reported as `label`) against its MBRs.
fn check_motion(db: &MotionDb, name: &str, label: &str, report: &mut CheckReport) {
    let stored = match db.stored_mbrs(name) {
        Ok(s) => s,
        Err(e) => {
            problem(report, label, e.to_string());
            return;
        }
    };
    for (space, matrix, mbrs) in stored {
        let Some(mbrs) = mbrs else {
            continue;
        };
        let cols: Vec<&[f32]> = (0..matrix.columns().len())
            .map(|c| matrix.column(c))
            .collect();
        let want = Segments::of_columns(&cols, mbrs.segment_frames());
        report.segments += want.count() as u64;
        if want.all_lo() != mbrs.all_lo() || want.all_hi() != mbrs.all_hi() {
            let bad = (0..want.count())
                .find(|&g| want.lo(g) != mbrs.lo(g) || want.hi(g) != mbrs.hi(g))
                .unwrap_or(0);
            problem(
                report,
                label,
                format!(
                    "{} MBRs disagree with the stored features, first at segment {bad} (frames {}..{})",
                    space.name(),
                    bad * mbrs.segment_frames(),
                    (bad + 1) * mbrs.segment_frames()
                ),
            );
        }
    }
}

/// A record's index data as stored and as recomputed.
struct IndexState {
    /// What is wrong with the catalog summary, if anything.
    summary_mismatch: Option<String>,
    /// Per keyed space: the stored keys, the keys recomputed from the stored features, and
    /// the R-tree entries the stored keys make.
    spaces: Vec<SpaceKeys>,
}

/// One keyed space of a record: stored keys, recomputed keys, the stored keys' tree entries.
type SpaceKeys = (
    FeatureSpace,
    Vec<f32>,
    Vec<f32>,
    Vec<(mocapdb_storage::Rect, Payload)>,
);

impl MotionDb {
    /// The index data of record `name`, stored and recomputed (`None` if there is none).
    fn index_state(&self, name: &str) -> crate::Result<Option<IndexState>> {
        let r = self.storage().begin_read();
        let Some(entry) = r.entry(name)? else {
            return Ok(None);
        };
        let rec = r.record_at(entry.record)?;
        let doc = crate::database::document(name, &rec.data)?;
        let want = crate::database::summary_of(name, &rec, &doc)?;
        let summary_mismatch = match crate::database::summary::Summary::decode(&entry.summary) {
            Ok(None) if doc.features.iter().all(|f| f.keys.is_none()) => None,
            Ok(None) => {
                Some("the catalog holds no summary of this record (compact writes one)".into())
            }
            Ok(Some(s)) if s == want => None,
            Ok(Some(_)) => Some("the catalog summary disagrees with the record".into()),
            Err(e) => Some(format!("the catalog summary does not decode: {e}")),
        };
        let m = self.config()?.segment_frames;
        let mut spaces = Vec::new();
        for f in &doc.features {
            let Some(k) = &f.keys else { continue };
            let space = FeatureSpace::parse(&f.space).ok_or_else(|| crate::Error::BadRecord {
                motion: name.to_string(),
                message: format!("unknown feature space '{}'", f.space),
            })?;
            let family = self.families.get(&r, k.family)?;
            let view =
                crate::database::SpaceView::of(name, &r, &rec, &doc, space).ok_or_else(|| {
                    crate::Error::BadRecord {
                        motion: name.to_string(),
                        message: format!("missing {space} features"),
                    }
                })?;
            let matrix = view.matrix()?;
            let names_agree = family.columns.len() == matrix.columns().len()
                && family
                    .columns
                    .iter()
                    .zip(matrix.columns())
                    .all(|(a, b)| *a == b.name);
            if !names_agree {
                return Err(crate::Error::BadRecord {
                    motion: name.to_string(),
                    message: format!("{space} columns differ from those of family {}", family.id),
                });
            }
            let blob = *rec
                .blobs
                .get(k.blob)
                .ok_or_else(|| crate::Error::BadRecord {
                    motion: name.to_string(),
                    message: "missing keys blob".into(),
                })?;
            let stored = r.blob_f32(blob)?.to_vec();
            let recomputed = crate::database::motion_keys(&matrix, &family, m);
            let entries =
                crate::database::motion_index::entries(name, entry.record.blob, space, &stored)?;
            spaces.push((space, stored, recomputed, entries));
        }
        Ok(Some(IndexState {
            summary_mismatch,
            spaces,
        }))
    }

    /// Each stored space of a motion with its MBRs as stored (reads and verifies the curves
    /// too, so a damaged curve blob is reported).
    fn stored_mbrs(
        &self,
        name: &str,
    ) -> crate::Result<Vec<(FeatureSpace, crate::FeatureMatrix, Option<Segments>)>> {
        let Some((r, rec, doc)) = self.record(name)? else {
            return Ok(Vec::new());
        };
        crate::database::motion_of(name, &r, &rec, &doc)?;
        let mut out = Vec::new();
        for space in [
            FeatureSpace::Rotations,
            FeatureSpace::Positions,
            FeatureSpace::Body,
        ] {
            if let Some((m, s)) = crate::database::stored_space(name, &r, &rec, &doc, space)? {
                out.push((space, m, s));
            }
        }
        Ok(out)
    }
}
