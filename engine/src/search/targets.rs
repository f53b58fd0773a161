//! The motions a search compares, built from the listing without reading their data: each
//! target knows its name, frame count and where its values and MBRs are, and opens them the
//! first time the plan reads a window or bounds a superblock of it (docs/design.md 9.10).
//! Columns are resolved once per family (or, for records written before families, once per
//! record), never per frame or per motion of a family.

use crate::database::family::Family;
use crate::database::summary::SpaceSummary;
use crate::database::values::{ValueEncoding, decode_unit16};
use crate::database::{MotionDb, bad, motion_of, space_of};
use crate::error::{Error, Result};
use crate::features::FeatureSpace;
use crate::matching::distance::Series;
use crate::matching::index::{SegmentSource, StoredRows};
use crate::matching::prepare::{Selection, series};
use crate::matching::rows::{CHUNK_FRAMES, ChunkedRows, ColumnValues, Failure, Rows};
use crate::matching::segment::Segments;
use crate::search::Request;
use crate::search::listing::{Listed, Listing, Timing};
use mocapdb_storage::{BlobId, LazyF32, ReadTxn};
use std::collections::HashMap;
use std::sync::{Arc, OnceLock};

/// A stored blob of `f32` values opened (its header read) on the first read, its pages
/// verified as reads reach them. Shared by every selection of one target.
#[derive(Debug)]
pub(crate) struct BlobValues {
    txn: Arc<ReadTxn>,
    motion: String,
    /// What a size mismatch means, for the error ("rotations features do not fill their
    /// columns").
    misfit: String,
    blob: BlobId,
    len: usize,
    encoding: ValueEncoding,
    open: OnceLock<std::result::Result<Opened, String>>,
}

/// A values blob once opened: `f32` pages read in place as reads reach them, or 16-bit
/// values decoded whole (a `body` space, a quarter of the take's rate, so a small copy).
#[derive(Debug)]
enum Opened {
    InPlace(LazyF32),
    Decoded(Vec<f32>),
}

impl BlobValues {
    pub(crate) fn new(
        txn: Arc<ReadTxn>,
        motion: &str,
        misfit: String,
        blob: BlobId,
        len: usize,
        encoding: ValueEncoding,
    ) -> BlobValues {
        BlobValues {
            txn,
            motion: motion.to_string(),
            misfit,
            blob,
            len,
            encoding,
            open: OnceLock::new(),
        }
    }

    fn opened(&self) -> Result<&Opened> {
        let r = self.open.get_or_init(|| {
            let (opened, len) = match self.encoding {
                ValueEncoding::F32 => {
                    let l = self
                        .txn
                        .open_f32_lazy(self.blob)
                        .map_err(|e| e.to_string())?;
                    let len = l.len();
                    (Opened::InPlace(l), len)
                }
                ValueEncoding::Unit16 => {
                    let bytes = self.txn.blob(self.blob).map_err(|e| e.to_string())?;
                    let v = decode_unit16(bytes)
                        .ok_or_else(|| format!("{} (an odd number of bytes)", self.misfit))?;
                    let len = v.len();
                    (Opened::Decoded(v), len)
                }
            };
            if len != self.len {
                return Err(format!(
                    "{} ({len} values where {} were expected)",
                    self.misfit, self.len
                ));
            }
            Ok(opened)
        });
        r.as_ref().map_err(|m| bad(&self.motion, m.clone()))
    }
}

impl ColumnValues for Arc<BlobValues> {
    fn len(&self) -> usize {
        self.len
    }

    fn read(&self, at: usize, n: usize) -> Result<&[f32]> {
        match self.opened()? {
            Opened::InPlace(l) => l.read(at, n).map_err(|e| bad(&self.motion, e.to_string())),
            Opened::Decoded(v) => {
                at.checked_add(n)
                    .and_then(|end| v.get(at..end))
                    .ok_or_else(|| {
                        bad(
                            &self.motion,
                            format!("{} (a read past the end)", self.misfit),
                        )
                    })
            }
        }
    }
}

/// A target's rows on one selection: read in place, chunk by chunk (stored spaces), or a
/// weighted copy (spaces derived per query).
#[derive(Debug)]
pub(crate) enum CandidateRows {
    Whole(Series),
    Chunked(ChunkedRows),
}

impl CandidateRows {
    pub(crate) fn rows(&self) -> Rows<'_> {
        match self {
            CandidateRows::Whole(s) => s.into(),
            CandidateRows::Chunked(c) => c.into(),
        }
    }

    /// Heap bytes of weighted rows held.
    pub(crate) fn bytes(&self) -> usize {
        match self {
            CandidateRows::Whole(s) => s.data.len() * std::mem::size_of::<f32>(),
            CandidateRows::Chunked(c) => c.built_bytes(),
        }
    }

    /// Heap bytes of a whole weighted copy.
    pub(crate) fn whole_bytes(&self) -> usize {
        let r = self.rows();
        r.frames() * r.width() * std::mem::size_of::<f32>()
    }
}

/// A target's segment MBRs on the first selection, read (and scaled) on first use.
#[derive(Debug)]
pub(crate) struct LazySegments {
    values: Arc<BlobValues>,
    m: usize,
    frames: usize,
    /// Shared by every target of the family (a copy each was kilobytes per motion).
    cols: Arc<[usize]>,
    scales: Arc<[f32]>,
    cell: OnceLock<Option<Segments>>,
}

impl LazySegments {
    fn get(&self, failure: &Failure) -> Option<&Segments> {
        self.cell
            .get_or_init(|| {
                let all = match self.values.read(0, self.values.len) {
                    Ok(v) => v,
                    Err(e) => {
                        failure.fail(e);
                        return None;
                    }
                };
                let (lo, hi) = all.split_at(all.len() / 2);
                let s =
                    Segments::select_bounds(self.m, self.frames, lo, hi, &self.cols, &self.scales);
                if s.is_none() {
                    failure.fail(bad(&self.values.motion, self.values.misfit.clone()));
                }
                s
            })
            .as_ref()
    }
}

/// One motion's part in a search.
#[derive(Debug)]
pub(crate) struct Candidate {
    pub(crate) name: String,
    /// Its rows on the query's selection.
    pub(crate) rows: CandidateRows,
    /// Its rows on each EXCLUDE's selection, `None` where it lacks the columns.
    pub(crate) extra: Vec<Option<CandidateRows>>,
    /// Its MBRs on the query's selection, where stored.
    pub(crate) mbrs: Option<LazySegments>,
    /// Its MBRs on each EXCLUDE's selection, where stored and the columns are there.
    pub(crate) extra_mbrs: Vec<Option<LazySegments>>,
    /// True if its superblocks' keys are in the R-tree (with its family).
    pub(crate) keyed: Option<u32>,
    /// Its record's blob (the R-tree's payloads name it).
    pub(crate) record: u64,
    /// Its own frames and frame time (a `body` search reports matches in them).
    pub(crate) timing: Timing,
}

/// Every motion a search compares, with what their data opened so far.
#[derive(Debug)]
pub(crate) struct TargetSet {
    /// The snapshot every target reads.
    pub(crate) txn: Arc<ReadTxn>,
    /// The targets, in name order.
    pub(crate) targets: Vec<Candidate>,
    /// Motions in scope not searched, and why.
    pub(crate) skipped: Vec<Skip>,
    /// Where their reads report errors.
    pub(crate) failure: Arc<Failure>,
    /// The families of keyed targets, and for each the selection's columns in it.
    pub(crate) families: Vec<Arc<Family>>,
    /// Keyed targets by record blob.
    pub(crate) by_record: HashMap<u64, u32>,
    /// The segment length of the stored MBRs.
    pub(crate) m: usize,
    /// The chunk overlap of its stored targets' rows: reads of up to one frame more are
    /// one slice of a chunk.
    pub(crate) overlap: usize,
}

impl SegmentSource for TargetSet {
    fn segment_frames(&self) -> usize {
        self.m
    }

    fn segments(&self, t: usize) -> Option<&Segments> {
        self.targets.get(t)?.mbrs.as_ref()?.get(&self.failure)
    }

    fn stored_rows(&self, t: usize, a: usize, b: usize) -> Option<StoredRows<'_>> {
        let s = self.targets.get(t)?.mbrs.as_ref()?;
        let count = s.frames.div_ceil(s.m.max(1));
        let stride = s.values.len / 2 / count.max(1);
        let (a, b) = (a.min(count), b.min(count));
        let read = |offset: usize| match s.values.read(offset + a * stride, (b - a) * stride) {
            Ok(v) => Some(v),
            Err(e) => {
                self.failure.fail(e);
                None
            }
        };
        Some(StoredRows {
            first: a,
            lo: read(0)?,
            hi: read(count * stride)?,
            stride,
            cols: &s.cols,
            scales: &s.scales,
        })
    }
}

/// The MBRs of the targets on the `k`-th EXCLUDE selection (for the index plan's whole-group
/// drops).
#[derive(Debug)]
pub(crate) struct ExtraSegments<'a> {
    pub(crate) set: &'a TargetSet,
    pub(crate) k: usize,
}

impl SegmentSource for ExtraSegments<'_> {
    fn segment_frames(&self) -> usize {
        self.set.m
    }

    fn segments(&self, t: usize) -> Option<&Segments> {
        self.set
            .targets
            .get(t)?
            .extra_mbrs
            .get(self.k)?
            .as_ref()?
            .get(&self.set.failure)
    }
}

/// The stored columns of each of `names` among `columns`, or `None` if one is missing. A
/// selection keeps its skeleton's column order, so one forward walk usually finds them all;
/// otherwise they are looked up by name.
pub(crate) fn find_all(columns: &[&str], names: &[String]) -> Option<Vec<usize>> {
    let mut out = Vec::with_capacity(names.len());
    let mut next = 0;
    for n in names {
        match columns[next..].iter().position(|c| c == n) {
            Some(k) => {
                out.push(next + k);
                next += k + 1;
            }
            None => break,
        }
    }
    if out.len() == names.len() {
        return Some(out);
    }
    let index: HashMap<&str, usize> = columns.iter().enumerate().map(|(i, c)| (*c, i)).collect();
    names
        .iter()
        .map(|n| index.get(n.as_str()).copied())
        .collect()
}

/// The columns each selection finds in a column list (the first selection's `None`: the
/// motion is skipped), shared by the family's targets.
type Resolved = Vec<Option<Arc<[usize]>>>;

impl MotionDb {
    /// The targets of `req` over snapshot `r` for selections `sels` (the query's first, then
    /// each EXCLUDE's): every motion in scope that has the first selection's columns. Nothing
    /// of a stored space is read here; spaces a record does not store are derived now.
    pub(crate) fn target_set(
        &self,
        r: &Arc<ReadTxn>,
        listing: &Listing,
        req: &Request,
        sels: &[Selection],
        clip_frame_time: f64,
        overlap: usize,
    ) -> Result<TargetSet> {
        use rayon::prelude::*;
        let m = self.config()?.segment_frames;
        let failure = Arc::new(Failure::cancellable(self.interrupt_flag()));
        let in_scope: Vec<&Listed> = listing
            .motions
            .iter()
            .filter(|l| req.in_scope(&l.name))
            .collect();
        // Columns resolved once per family; records without a family resolve on their own.
        let mut by_family: HashMap<u32, (Arc<Family>, Resolved)> = HashMap::new();
        let mut spaces = Vec::with_capacity(in_scope.len());
        for l in &in_scope {
            let (t, s) = self.space_summary(r, l, req.space)?;
            if let Some(f) = s.and_then(|s| s.family)
                && !by_family.contains_key(&f)
            {
                let family = self.families.get(r, f)?;
                let cols: Vec<&str> = family.columns.iter().map(String::as_str).collect();
                let resolved = sels
                    .iter()
                    .map(|sel| find_all(&cols, &sel.names).map(Arc::from))
                    .collect();
                by_family.insert(f, (family, resolved));
            }
            spaces.push((t, s));
        }
        let scales: Vec<Arc<[f32]>> = sels.iter().map(|s| Arc::from(&s.scales[..])).collect();
        let built: Vec<Built> = in_scope
            .par_iter()
            .zip(&spaces)
            .map(|(l, (t, s))| {
                let ctx = Build {
                    db: self,
                    r,
                    sels,
                    scales: &scales,
                    space: req.space,
                    m,
                    failure: &failure,
                    clip_frame_time,
                    overlap,
                };
                match s {
                    Some(s) => ctx.stored(l, *t, s, &by_family),
                    None => ctx.derived(l),
                }
            })
            .collect::<Result<_>>()?;
        let mut targets = Vec::with_capacity(built.len());
        let mut skipped = Vec::new();
        for b in built {
            match b {
                Ok(c) => targets.push(c),
                Err(skip) => skipped.push(skip),
            }
        }
        // A scope that names no motion at all is a typo; one that NOT IN empties is not.
        if let Some(scope) = &req.scope
            && targets.is_empty()
            && skipped.is_empty()
            && !listing.motions.iter().any(|l| req.named_in(&l.name))
        {
            return Err(Error::UnknownName {
                kind: "motion or glob",
                name: scope.join(", "),
                suggestion: scope.first().and_then(|s| {
                    crate::features::body_parts::nearest(s, self.names().unwrap_or_default())
                }),
            });
        }
        let by_record = targets
            .iter()
            .enumerate()
            .filter(|(_, t)| t.keyed.is_some())
            .map(|(i, t)| (t.record, i as u32))
            .collect();
        let mut families: Vec<Arc<Family>> = by_family
            .into_values()
            .filter(|(_, res)| res.first().is_some_and(Option::is_some))
            .map(|(f, _)| f)
            .collect();
        families.sort_by_key(|f| f.id);
        Ok(TargetSet {
            txn: r.clone(),
            targets,
            skipped,
            failure,
            families,
            by_record,
            m,
            overlap,
        })
    }
}

/// What building one target needs.
struct Build<'a> {
    db: &'a MotionDb,
    r: &'a Arc<ReadTxn>,
    sels: &'a [Selection],
    /// Each selection's scales, shared by every target's rows and MBRs.
    scales: &'a [Arc<[f32]>],
    space: FeatureSpace,
    m: usize,
    failure: &'a Arc<Failure>,
    /// The query clip's frame time: spaces other than `body` compare frame by frame, so a
    /// motion at another rate is skipped.
    clip_frame_time: f64,
    /// The chunk overlap of stored targets' rows ([`crate::matching::rows::overlap_for`]).
    overlap: usize,
}

/// A target, or why a motion in scope is not one.
type Built = std::result::Result<Candidate, Skip>;

/// Why a motion in scope is not searched.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SkipReason {
    /// It lacks a column the query compares: another skeleton (its joints differ).
    OtherSkeleton,
    /// Its skeleton lacks a canonical joint, so it has no `body` space.
    NoBody,
    /// Its frame rate differs from the clip's (only `body` resamples).
    OtherFrameRate,
    /// It has no frames.
    Empty,
}

/// One motion skipped by a search.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Skip {
    /// Why.
    pub reason: SkipReason,
    /// Its family in the searched space, where it has one (to count other skeletons).
    pub family: Option<u32>,
}

impl Skip {
    fn of(reason: SkipReason) -> Skip {
        Skip {
            reason,
            family: None,
        }
    }
}

impl Build<'_> {
    /// A skip if the motion is at another frame rate than the clip and the space does not
    /// resample (rates within 1% are the same: files round their frame times).
    fn other_rate(&self, t: &Timing) -> Option<Skip> {
        let ratio = t.frame_time / self.clip_frame_time;
        (self.space != FeatureSpace::Body && (ratio - 1.0).abs() > 0.01)
            .then(|| Skip::of(SkipReason::OtherFrameRate))
    }

    /// A motion whose record stores the space: nothing read but its columns' names (from
    /// its family, or its own record for one written before families).
    fn stored(
        &self,
        l: &Listed,
        timing: Timing,
        s: &SpaceSummary,
        by_family: &HashMap<u32, (Arc<Family>, Resolved)>,
    ) -> Result<Built> {
        let frames = timing.frames_in(self.space);
        if frames == 0 {
            // Stored by a version that accepted empty motions: no window, nothing to read.
            return Ok(Err(Skip::of(SkipReason::Empty)));
        }
        let other = Err(Skip {
            reason: SkipReason::OtherSkeleton,
            family: s.family,
        });
        let (width, resolved): (usize, Resolved) = match s.family.and_then(|f| by_family.get(&f)) {
            Some((family, res)) => (family.columns.len(), res.clone()),
            None => {
                let d = self.db.decoded_one(self.r, &l.name, l.record)?;
                let Some(f) = d.1.features.iter().find(|f| f.space == self.space.name()) else {
                    return Ok(other);
                };
                let cols: Vec<&str> = f.columns.iter().map(|c| c.name.as_str()).collect();
                let res = self
                    .sels
                    .iter()
                    .map(|sel| find_all(&cols, &sel.names).map(Arc::from))
                    .collect();
                (cols.len(), res)
            }
        };
        let Some(Some(main)) = resolved.first() else {
            return Ok(other);
        };
        if let Some(skip) = self.other_rate(&timing) {
            return Ok(Err(skip));
        }
        let len = width
            .checked_mul(frames)
            .ok_or_else(|| bad(&l.name, "features do not fit in memory".into()))?;
        let misfit = format!("{} features do not fill their columns", self.space);
        let values = Arc::new(BlobValues::new(
            self.r.clone(),
            &l.name,
            misfit,
            s.values,
            len,
            s.encoding,
        ));
        let rows = |cols: &Arc<[usize]>, scales: &Arc<[f32]>| -> Result<CandidateRows> {
            ChunkedRows::with_chunks(
                Box::new(values.clone()),
                frames,
                cols.clone(),
                scales.clone(),
                CHUNK_FRAMES,
                self.overlap,
            )
            .map(|c| CandidateRows::Chunked(c.reporting_to(self.failure.clone())))
            .ok_or_else(|| bad(&l.name, format!("{} features do not fit", self.space)))
        };
        let main_rows = rows(main, &self.scales[0])?;
        let extra = resolved[1..]
            .iter()
            .zip(&self.scales[1..])
            .map(|(c, sc)| c.as_ref().map(|c| rows(c, sc)).transpose())
            .collect::<Result<_>>()?;
        let mbr_values = s.mbrs.map(|blob| {
            let segments = frames.div_ceil(self.m.max(1));
            Arc::new(BlobValues::new(
                self.r.clone(),
                &l.name,
                format!("{} MBRs do not fit the motion", self.space),
                blob,
                2 * segments * width,
                ValueEncoding::F32,
            ))
        });
        let lazy = |cols: &Arc<[usize]>, scales: &Arc<[f32]>| {
            mbr_values.as_ref().map(|values| LazySegments {
                values: values.clone(),
                m: self.m,
                frames,
                cols: cols.clone(),
                scales: scales.clone(),
                cell: OnceLock::new(),
            })
        };
        let mbrs = lazy(main, &self.scales[0]);
        let extra_mbrs = resolved[1..]
            .iter()
            .zip(&self.scales[1..])
            .map(|(c, sc)| c.as_ref().and_then(|c| lazy(c, sc)))
            .collect();
        Ok(Ok(Candidate {
            name: l.name.clone(),
            rows: main_rows,
            extra,
            mbrs,
            extra_mbrs,
            keyed: if s.keyed { s.family } else { None },
            record: l.record.blob,
            timing,
        }))
    }

    /// A motion whose record lacks the space (`angles`, or a space the database does not
    /// store): derived from its curves now, unless a selected column names a joint its
    /// skeleton lacks (another skeleton: skipped without running forward kinematics). In
    /// `body` a skeleton that lacks a canonical joint derives no columns and is skipped.
    fn derived(&self, l: &Listed) -> Result<Built> {
        let d = self.db.decoded_one(self.r, &l.name, l.record)?;
        let (rec, doc) = (&d.0, &d.1);
        let other = Err(Skip::of(SkipReason::OtherSkeleton));
        let body = self.space == FeatureSpace::Body;
        if !body && !self.sels[0].names.iter().all(|n| doc.has_joint_of(n)) {
            return Ok(other);
        }
        let timing = Timing {
            frames: doc.frames,
            frame_time: doc.frame_time,
        };
        if let Some(skip) = self.other_rate(&timing) {
            return Ok(Err(skip));
        }
        let motion = motion_of(&l.name, self.r, rec, doc)?;
        let matrix = space_of(&l.name, self.r, rec, doc, &motion, self.space)?;
        if body && matrix.columns().is_empty() {
            // Its skeleton (with its MAP JOINT corrections) lacks a canonical joint.
            return Ok(Err(Skip::of(SkipReason::NoBody)));
        }
        let Some(main) = series(&matrix, &self.sels[0]) else {
            return Ok(other);
        };
        let extra = self.sels[1..]
            .iter()
            .map(|s| series(&matrix, s).map(CandidateRows::Whole))
            .collect();
        Ok(Ok(Candidate {
            name: l.name.clone(),
            rows: CandidateRows::Whole(main),
            extra,
            mbrs: None,
            extra_mbrs: Vec::new(),
            keyed: None,
            record: l.record.blob,
            timing,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_are_found_in_any_order() {
        let cols = ["a.r1", "a.r2", "b.r1", "c.r1"];
        let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        assert_eq!(find_all(&cols, &names(&["a.r2", "c.r1"])), Some(vec![1, 3]));
        assert_eq!(
            find_all(&cols, &names(&["c.r1", "a.r1"])),
            Some(vec![3, 0]),
            "out of order: by name"
        );
        assert_eq!(find_all(&cols, &names(&["a.r1", "z.r9"])), None);
    }
}
