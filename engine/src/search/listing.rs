//! A snapshot's motions as a query first sees them: names, record references and summaries,
//! from one pass over the catalog's leaves, no record read (docs/design.md 9.10).

use crate::database::summary::{SpaceSummary, Summary};
use crate::database::{MotionDb, bad};
use crate::error::Result;
use crate::features::FeatureSpace;
use mocapdb_storage::{ReadTxn, RecordRef};
use std::sync::Arc;

/// One visible motion.
#[derive(Debug, Clone)]
pub(crate) struct Listed {
    /// Its name.
    pub(crate) name: String,
    /// Its record.
    pub(crate) record: RecordRef,
    /// Its summary, or `None` for a record written before summaries (then the record itself
    /// is decoded when needed).
    pub(crate) summary: Option<Summary>,
}

/// A motion's own frame count and frame time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Timing {
    /// Frames.
    pub(crate) frames: usize,
    /// Seconds per frame.
    pub(crate) frame_time: f64,
}

impl Timing {
    /// A motion's timing.
    pub(crate) fn of(m: &crate::model::motion::Motion) -> Timing {
        Timing {
            frames: m.frame_count(),
            frame_time: m.frame_time(),
        }
    }

    /// Its frames in `space` (see [`FeatureSpace::frames_of`]).
    pub(crate) fn frames_in(&self, space: FeatureSpace) -> usize {
        space.frames_of(self.frames, self.frame_time)
    }
}

/// Every visible motion of a snapshot, in name order.
#[derive(Debug)]
pub(crate) struct Listing {
    /// The snapshot's transaction.
    pub(crate) txn: u64,
    /// The motions.
    pub(crate) motions: Vec<Listed>,
}

/// Scratch key of the newest listing.
const KEY: &str = "search.listing";

impl MotionDb {
    /// The listing of snapshot `r`, from the scratch cache when it was made for the same
    /// transaction (a commit changes the id, so a stale listing is never used).
    pub(crate) fn listing(&self, r: &ReadTxn) -> Result<Arc<Listing>> {
        let txn = r.meta().txn_id;
        if let Some(l) = self.scratch.get::<Listing>(KEY).filter(|l| l.txn == txn) {
            return Ok(l);
        }
        let mut motions = Vec::new();
        for e in r.entries()? {
            if e.name.starts_with('\0') {
                continue;
            }
            let summary = Summary::decode(&e.summary)
                .map_err(|m| bad(&e.name, format!("catalog summary: {m}")))?;
            motions.push(Listed {
                name: e.name,
                record: e.record,
                summary,
            });
        }
        let keep = motions.iter().map(|m| m.record).collect();
        self.records.retain(&keep);
        let l = Arc::new(Listing { txn, motions });
        self.scratch.put(KEY, l.clone());
        Ok(l)
    }

    /// The summary of a listed motion's space `space`: from its catalog summary, or, for a
    /// record written before summaries, from the decoded record. `None` if the record does
    /// not store the space.
    pub(crate) fn space_summary(
        &self,
        r: &ReadTxn,
        m: &Listed,
        space: FeatureSpace,
    ) -> Result<(Timing, Option<SpaceSummary>)> {
        if let Some(s) = &m.summary {
            let t = Timing {
                frames: s.frames,
                frame_time: s.frame_time,
            };
            return Ok((t, s.space(space).copied()));
        }
        let d = self.decoded_one(r, &m.name, m.record)?;
        let (rec, doc) = (&d.0, &d.1);
        let t = Timing {
            frames: doc.frames,
            frame_time: doc.frame_time,
        };
        let Some(f) = doc.features.iter().find(|f| f.space == space.name()) else {
            return Ok((t, None));
        };
        let blob = |i: usize| {
            rec.blobs
                .get(i)
                .copied()
                .ok_or_else(|| bad(&m.name, format!("missing {space} blob")))
        };
        let mbrs = match &f.mbrs {
            Some(mb) => Some(blob(mb.blob)?),
            None => None,
        };
        Ok((
            t,
            Some(SpaceSummary {
                space,
                family: None,
                values: blob(f.blob)?,
                mbrs,
                keyed: false,
                encoding: f.encoding,
            }),
        ))
    }

    /// Every motion's name, frame count and frame rate, in name order: from the catalog's
    /// summaries (no record read; a record written before summaries is decoded).
    pub fn motion_overview(&self) -> Result<Vec<(String, usize, f64)>> {
        let r = self.storage().begin_read();
        let listing = self.listing(&r)?;
        listing
            .motions
            .iter()
            .map(|m| {
                let (frames, frame_time) = match &m.summary {
                    Some(s) => (s.frames, s.frame_time),
                    None => {
                        let d = self.decoded_one(&r, &m.name, m.record)?;
                        (d.1.frames, d.1.frame_time)
                    }
                };
                let fps = if frame_time > 0.0 {
                    1.0 / frame_time
                } else {
                    0.0
                };
                Ok((m.name.clone(), frames, fps))
            })
            .collect()
    }
}
