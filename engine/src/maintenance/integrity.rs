//! `mocapdb check`: the storage checker, then the motions against their index.
//!
//! The storage layer verifies pages, checksums, the R-tree, the catalog and the free list
//! (`mocapdb_storage::check`). On a file that passes, every motion record must then decode,
//! its curves and features must read back (each blob page's CRC is verified on read), and
//! every stored MBR blob must equal the MBRs recomputed from the stored features: the index
//! agrees with the data, segment by segment, nothing missing and nothing extra. The records
//! saved for `UNDO` get the same checks, and each must belong to an edit of the history.

use crate::database::MotionDb;
use crate::features::FeatureSpace;
use crate::matching::segment::Segments;
use mocapdb_storage::{FileBackend, Problem, Report};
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
}

impl CheckReport {
    /// True if nothing is wrong.
    pub fn is_clean(&self) -> bool {
        self.storage.is_clean()
    }
}

/// Checks a database file without writing to it. `quick` stops after the storage check.
pub fn check_file(path: &Path, quick: bool) -> CheckReport {
    let storage = match FileBackend::open_read_only(path) {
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
    let mut report = CheckReport {
        storage,
        motions: 0,
        segments: 0,
    };
    if quick || !report.storage.is_clean() {
        return report;
    }
    match mocapdb_storage::Database::open_read_only(path) {
        Ok(db) => check_motions(&MotionDb::from_storage(db), &mut report),
        Err(e) => report.storage.problems.push(Problem {
            page: None,
            object: "database".into(),
            message: e.to_string(),
        }),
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
    for name in names {
        report.motions += 1;
        check_motion(db, &name, &name, report);
    }
    check_history(db, report);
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
                Ok(Some(_)) => check_motion(db, &saved, &label, report),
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

impl MotionDb {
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
        for space in [FeatureSpace::Rotations, FeatureSpace::Positions] {
            if let Some((m, s)) = crate::database::stored_space(name, &r, &rec, &doc, space)? {
                out.push((space, m, s));
            }
        }
        Ok(out)
    }
}
