//! Searching a [`MotionDb`]: a [`Request`] names the clip, the space, the weights, the
//! measure and every other clause of a `MATCH`; [`MotionDb::run`] resolves them against the
//! catalog, builds each motion's series (and MBRs for the index plan), and runs the plan.

pub mod planner;

use crate::database::{Decoded, MotionDb, SpaceView, bad, features_of, motion_of};
use crate::error::{Error, Result};
use crate::features::{FeatureSpace, MotionFeatures};
use crate::matching::cluster::cluster_matches;
use crate::matching::distance::Series;
use crate::matching::exclude::{Exclusion, clip_matches};
use crate::matching::prepare::{
    Selection, WeightSpec, query, resolve_weights, select, series, weighted_series,
};
use crate::matching::rows::{ChunkedRows, Rows};
use crate::matching::segment::Segments;
use crate::matching::{Match, Query, Spec, Stats, Target};
use crate::model::motion::{FrameRange, Motion};

/// Which plan runs a search.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Plan {
    /// The planner's choice, by a cost estimate from catalog statistics
    /// ([`crate::search::planner`]).
    #[default]
    Auto,
    /// The MBR index plan (`USING INDEX`).
    Index,
    /// The sequential scan plan (`USING SCAN`), the oracle.
    Scan,
}

/// Where the query clip comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum ClipSource {
    /// A stored motion, by name (its own range is not a candidate).
    Stored(String),
    /// A motion from outside the database (`MATCH 'take.bvh'[0:60]`).
    External(Box<Motion>),
}

/// `EXCLUDE clip [WEIGHTS (...)] WITHIN x`: a stored motion's frames as a negative example.
#[derive(Debug, Clone, PartialEq)]
pub struct NegativeClip {
    /// The motion.
    pub motion: String,
    /// Its frames.
    pub range: FrameRange,
    /// Weights for comparing it (default weights if empty).
    pub weights: WeightSpec,
    /// Score threshold.
    pub within: f64,
}

/// Everything a `MATCH` asks for.
#[derive(Debug, Clone, PartialEq)]
pub struct Request {
    /// The clip's motion.
    pub clip: ClipSource,
    /// The clip's frames.
    pub range: FrameRange,
    /// Feature space.
    pub space: FeatureSpace,
    /// `WEIGHTS`.
    pub weights: WeightSpec,
    /// Measure, k, `WITHIN`, `STRETCH`.
    pub spec: Spec,
    /// `USING`.
    pub plan: Plan,
    /// `IN`: motion names or globs; every motion if `None`.
    pub scope: Option<Vec<String>>,
    /// `EXCLUDE <area> WITHIN x`: group or glob, and `x`.
    pub exclude_areas: Vec<(String, f64)>,
    /// `EXCLUDE <clip> WITHIN x`.
    pub exclude_clips: Vec<NegativeClip>,
    /// `CLUSTER c`.
    pub cluster: Option<usize>,
}

impl Request {
    /// True if `IN` admits the motion `name` (by name or glob), or there is no `IN`.
    pub fn in_scope(&self, name: &str) -> bool {
        self.scope.as_ref().is_none_or(|scope| {
            scope
                .iter()
                .any(|p| p == name || crate::model::glob::matches(p, name))
        })
    }

    /// A request with the defaults: rotations, default weights, DTW 10%, k = 10, any plan.
    pub fn new(motion: &str, range: FrameRange) -> Request {
        Request {
            clip: ClipSource::Stored(motion.to_string()),
            range,
            space: FeatureSpace::Rotations,
            weights: WeightSpec::default(),
            spec: Spec::default(),
            plan: Plan::Auto,
            scope: None,
            exclude_areas: Vec::new(),
            exclude_clips: Vec::new(),
            cluster: None,
        }
    }
}

/// One match of a database search.
#[derive(Debug, Clone, PartialEq)]
pub struct Found {
    /// Motion name.
    pub motion: String,
    /// Half-open frame range `[start, end)`.
    pub range: FrameRange,
    /// The measure's distance.
    pub distance: f64,
    /// The score (see [`crate::matching`]).
    pub score: f64,
    /// `CLUSTER`: the match's cluster (0 holds the best match) and whether it is a medoid.
    pub cluster: Option<(usize, bool)>,
    /// Why it matched: the score on each body part's columns alone, along the same alignment
    /// (the DTW path; Euclid's diagonal), best agreeing part first. Empty for LCSS, and for
    /// clips so long that the path's matrix would pass `edit::blend::MAX_ALIGNMENT_CELLS`.
    pub parts: Vec<(String, f64)>,
    /// The same split by joint (the joints the query weights), best agreeing first: the last
    /// ones are the joints that differ most. Empty for LCSS.
    pub joints: Vec<(String, f64)>,
}

/// The answer of [`MotionDb::search`] and [`MotionDb::run`].
#[derive(Debug, Clone, PartialEq)]
pub struct SearchResult {
    /// The matches, best first.
    pub matches: Vec<Found>,
    /// What the plan did.
    pub stats: Stats,
    /// Motions in scope skipped because they lack a column the query weights.
    pub skipped: usize,
    /// Motions searched.
    pub searched: usize,
    /// The plan that ran.
    pub plan: Plan,
}

impl MotionDb {
    /// The exact top-k of `spec` for frames `range` of motion `name`, in feature space `space`
    /// with `weights`, over every motion of the database, by the planner's choice of plan.
    ///
    /// ```
    /// use mocapdb::database::{MotionDb, Plan};
    /// use mocapdb::matching::{Spec, prepare::WeightSpec};
    /// use mocapdb::{FeatureSpace, FrameRange, synthetic};
    ///
    /// let db = MotionDb::in_memory().unwrap();
    /// let take = synthetic::generate(&synthetic::Config { seconds: 8.0, fps: 30.0, ..Default::default() });
    /// db.insert(&take.motion).unwrap();
    /// let clip = FrameRange { start: 30, end: 60 };
    /// let (space, weights, spec) = (FeatureSpace::Rotations, WeightSpec::default(), Spec::default());
    /// let found = db.search("synthetic", clip, space, &weights, &spec).unwrap();
    /// // One 8 s take: nearly every window competes, and the planner's estimate picks the scan.
    /// assert_eq!(found.plan, Plan::Scan);
    /// let scan = db.search_with("synthetic", clip, space, &weights, &spec, Plan::Scan).unwrap();
    /// assert_eq!(found.matches, scan.matches); // both plans give the same answer
    /// assert!(found.matches.iter().all(|m| !m.range.overlaps(&clip)));
    /// ```
    pub fn search(
        &self,
        name: &str,
        range: FrameRange,
        space: FeatureSpace,
        weights: &WeightSpec,
        spec: &Spec,
    ) -> Result<SearchResult> {
        self.search_with(name, range, space, weights, spec, Plan::Auto)
    }

    /// [`MotionDb::search`] with a forced plan (`Plan::Auto`: the planner's, see
    /// [`crate::search::planner`]). Both plans return the same matches; the index plan needs the
    /// space's MBRs, stored for `rotations` (and `positions` if the database's
    /// [`crate::database::Config`] stores it), and builds them from the features for records
    /// that lack them and for `angles`, which are never stored.
    pub fn search_with(
        &self,
        name: &str,
        range: FrameRange,
        space: FeatureSpace,
        weights: &WeightSpec,
        spec: &Spec,
        plan: Plan,
    ) -> Result<SearchResult> {
        self.run(&Request {
            space,
            weights: weights.clone(),
            spec: spec.clone(),
            plan,
            ..Request::new(name, range)
        })
    }

    /// Runs a full request: scope, negative clauses and clustering included.
    pub fn run(&self, req: &Request) -> Result<SearchResult> {
        let (motion, features, own) = self.clip_motion(&req.clip)?;
        let matrix = features.get(req.space);
        let sel = select(matrix, &resolve_weights(&motion, matrix, &req.weights)?)?;
        let q = query(matrix, req.range, &sel)?;
        let (plan, _) = self.choose_plan(req)?;
        // Every selection the search compares: the query's, then each EXCLUDE's.
        let mut sels = vec![sel];
        let mut area_queries = Vec::new();
        for (area, within) in &req.exclude_areas {
            let only = WeightSpec {
                only: true,
                entries: vec![(area.clone(), 1.0)],
            };
            let s = select(matrix, &resolve_weights(&motion, matrix, &only)?)?;
            area_queries.push((query(matrix, req.range, &s)?, *within));
            sels.push(s);
        }
        let mut negatives = Vec::new();
        for neg in &req.exclude_clips {
            let (m, f, _) = self.clip_motion(&ClipSource::Stored(neg.motion.clone()))?;
            let x = f.get(req.space);
            let s = select(x, &resolve_weights(&m, x, &neg.weights)?)?;
            negatives.push((query(x, neg.range, &s)?, neg.within));
            sels.push(s);
        }
        let (owned, skipped) = self.cached_candidates(req, &sels, plan == Plan::Index)?;
        let exclude = |c: &Candidate| (Some(&c.name) == own.as_ref()).then_some(req.range);
        let targets: Vec<Target<'_>> = owned
            .iter()
            .map(|c| Target {
                name: &c.name,
                series: c.series.rows(),
                exclude: exclude(c),
            })
            .collect();
        let mut exclusions = Vec::new();
        for (k, (aq, within)) in area_queries.into_iter().enumerate() {
            exclusions.push(Exclusion::Area {
                query: aq,
                targets: owned.iter().map(|c| c.extra[k].as_ref()).collect(),
                within,
            });
        }
        let first_neg = req.exclude_areas.len();
        for (k, (nq, within)) in negatives.iter().enumerate() {
            let series: Vec<Series> = owned
                .iter()
                .map(|c| {
                    c.extra[first_neg + k]
                        .clone()
                        .unwrap_or(Series::new(0, Vec::new()))
                })
                .collect();
            let neg_targets: Vec<Target<'_>> = owned
                .iter()
                .zip(&series)
                .map(|(c, s)| Target {
                    name: &c.name,
                    series: s.into(),
                    exclude: None,
                })
                .collect();
            exclusions.push(Exclusion::Clip {
                starts: clip_matches(nq, &neg_targets, req.spec.measure, *within),
                len: nq.series.frames(),
            });
        }
        let (found, stats) = run_plan(&q, &targets, &owned, &req.spec, plan, &exclusions);
        let parts_of = part_columns(&motion, &sels[0]);
        let joints_of = joint_columns(&sels[0]);
        let clusters = req
            .cluster
            .filter(|_| !found.is_empty())
            .map(|c| cluster_matches(&q, &targets, &found, req.spec.measure, c));
        let split = |m: &Match, groups: &[(String, Vec<usize>)]| {
            split_by_part(
                &q,
                &targets[m.target],
                m,
                &req.spec,
                groups,
                &sels[0].scales,
            )
        };
        let matches = found
            .iter()
            .enumerate()
            .map(|(i, m)| Found {
                motion: owned[m.target].name.clone(),
                range: FrameRange {
                    start: m.start,
                    end: m.start + m.len,
                },
                distance: m.distance,
                score: m.score,
                cluster: clusters.as_ref().map(|c| (c.cluster[i], c.medoid[i])),
                parts: split(m, &parts_of),
                joints: split(m, &joints_of),
            })
            .collect();
        Ok(SearchResult {
            matches,
            stats,
            skipped,
            searched: owned.len(),
            plan,
        })
    }

    /// The clip's motion and features, and its name if it is stored.
    fn clip_motion(&self, clip: &ClipSource) -> Result<(Motion, MotionFeatures, Option<String>)> {
        match clip {
            ClipSource::Stored(name) => {
                let Some((r, rec, doc)) = self.record(name)? else {
                    return Err(Error::UnknownName {
                        kind: "motion",
                        name: name.clone(),
                        suggestion: crate::features::body_parts::nearest(
                            name,
                            self.names().unwrap_or_default(),
                        ),
                    });
                };
                let motion = motion_of(name, &r, &rec, &doc)?;
                let features = features_of(name, &r, &rec, &doc, &motion)?;
                Ok((motion, features, Some(name.clone())))
            }
            ClipSource::External(m) => Ok(((**m).clone(), MotionFeatures::compute(m), None)),
        }
    }

    /// Heap bytes of weighted rows the search cache holds (whole copies for the scan plan,
    /// and for the index plan only the chunks its searches have read so far), and what
    /// whole copies of the same rows would take.
    pub fn search_cache_bytes(&self) -> CacheBytes {
        let cache = self.cache.lock().unwrap_or_else(|p| p.into_inner());
        let all = cache.as_ref().map_or(&[][..], |c| &c.candidates[..]);
        CacheBytes {
            held: all.iter().map(|c| c.series.bytes()).sum(),
            whole: all.iter().map(|c| c.series.whole_bytes()).sum(),
        }
    }

    /// [`MotionDb::candidates`] through the one-entry cache (searches without EXCLUDE only:
    /// their candidates carry just the query's selection).
    fn cached_candidates(
        &self,
        req: &Request,
        sels: &[Selection],
        with_mbrs: bool,
    ) -> Result<(std::sync::Arc<Vec<Candidate>>, usize)> {
        // One snapshot for the whole search: every motion is read as of the same commit,
        // and the cache key names that commit.
        let r = std::sync::Arc::new(self.storage().begin_read());
        if sels.len() > 1 {
            let (c, s) = self.candidates(&r, req, sels, with_mbrs)?;
            return Ok((std::sync::Arc::new(c), s));
        }
        let key = CacheKey {
            txn: r.meta().txn_id,
            space: req.space,
            names: sels[0].names.clone(),
            scales: sels[0].scales.clone(),
            scope: req.scope.clone(),
            with_mbrs,
        };
        let lock = || self.cache.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(c) = lock().as_ref().filter(|c| c.key == key) {
            return Ok((c.candidates.clone(), c.skipped));
        }
        // Built unlocked (the build runs on the thread pool; see `MotionDb::decoded`).
        let (c, skipped) = self.candidates(&r, req, sels, with_mbrs)?;
        let candidates = std::sync::Arc::new(c);
        *lock() = Some(Cached {
            key,
            candidates: candidates.clone(),
            skipped,
        });
        Ok((candidates, skipped))
    }

    /// Every motion in scope with its series on each selection (the first one required), its
    /// MBRs on the first (for the index plan), and the count of motions lacking a column.
    fn candidates(
        &self,
        r: &std::sync::Arc<mocapdb_storage::ReadTxn>,
        req: &Request,
        sels: &[Selection],
        with_mbrs: bool,
    ) -> Result<(Vec<Candidate>, usize)> {
        use rayon::prelude::*;
        let decoded = self.decoded(r, |n| req.in_scope(n))?;
        // Motion by motion in parallel: verifying the blobs and scaling the MBRs is most of
        // what a cold query does besides decoding.
        let built: Vec<Option<Candidate>> = decoded
            .into_par_iter()
            .map(|(other, d)| candidate(r, other, &d, req.space, sels, with_mbrs))
            .collect::<Result<Vec<_>>>()?;
        let skipped = built.iter().filter(|c| c.is_none()).count();
        let out: Vec<Candidate> = built.into_iter().flatten().collect();
        if let Some(scope) = &req.scope
            && out.is_empty()
            && skipped == 0
        {
            return Err(Error::UnknownName {
                kind: "motion or glob",
                name: scope.join(", "),
                suggestion: scope.first().and_then(|s| {
                    crate::features::body_parts::nearest(s, self.names().unwrap_or_default())
                }),
            });
        }
        Ok((out, skipped))
    }
}

/// One motion's part in a search, `Ok(None)` if it lacks a column the first selection
/// weights (skipped and counted). A stored space is read in
/// place: the columns are resolved from the record before any blob is read. With MBRs (the
/// index plan) the values stay on the map, weighted chunk by chunk as the plan reads them;
/// otherwise the selected columns are copied, weighted, once. The MBRs of the selected
/// columns are always copied (scaled).
fn candidate(
    r: &std::sync::Arc<mocapdb_storage::ReadTxn>,
    other: String,
    decoded: &Decoded,
    space: FeatureSpace,
    sels: &[Selection],
    with_mbrs: bool,
) -> Result<Option<Candidate>> {
    let (rec, doc) = (&decoded.0, &decoded.1);
    let Some(view) = SpaceView::of(&other, r, rec, doc, space) else {
        // `angles`, or a record without this space: derive it from the motion, unless a
        // selected column names a joint the skeleton lacks (another skeleton: skipped
        // without running forward kinematics over it).
        if !sels[0].names.iter().all(|n| doc.has_joint_of(n)) {
            return Ok(None);
        }
        let motion = motion_of(&other, r, rec, doc)?;
        let matrix = features_of(&other, r, rec, doc, &motion)?.take(space);
        let Some(main) = series(&matrix, &sels[0]) else {
            return Ok(None);
        };
        let extra = sels[1..].iter().map(|s| series(&matrix, s)).collect();
        return Ok(Some(Candidate {
            name: other,
            series: CandidateRows::Whole(main),
            extra,
            mbrs: None,
        }));
    };
    let Some(cols) = view.find_all(&sels[0].names) else {
        return Ok(None);
    };
    let mapped = view.mapped(r)?;
    let (data, frames) = (mapped.values(), view.frames());
    let weighted = |cols: &[usize], sel: &Selection| {
        weighted_series(frames, cols, &sel.scales, |c| {
            &data[c * frames..(c + 1) * frames]
        })
    };
    // A motion lacking an EXCLUDE's columns is never dropped by it.
    let extra = sels[1..]
        .iter()
        .map(|s| view.find_all(&s.names).map(|c| weighted(&c, s)))
        .collect();
    let mbrs = match (with_mbrs, view.mbrs()?) {
        (true, Some((m, lo, hi))) => Some(
            Segments::select_bounds(m, frames, lo, hi, &cols, &sels[0].scales)
                .ok_or_else(|| bad(&other, format!("{space} MBRs do not fit the motion")))?,
        ),
        _ => None,
    };
    // The index plan reads only the windows it cannot prune: build their rows when it does.
    let main = match &mbrs {
        Some(_) => CandidateRows::Chunked(
            ChunkedRows::new(
                Box::new(mapped.clone()),
                frames,
                cols,
                sels[0].scales.clone(),
            )
            .ok_or_else(|| bad(&other, format!("{space} features do not fit the motion")))?,
        ),
        None => CandidateRows::Whole(weighted(&cols, &sels[0])),
    };
    Ok(Some(Candidate {
        name: other,
        series: main,
        extra,
        mbrs,
    }))
}

/// The candidates of one search, kept for the next one with the same key: rebuilding them
/// verifies every motion's feature blob and scales its MBRs (records come decoded from
/// [`MotionDb::decoded`]), and the rows built so far stay with them. Chunked rows hold the snapshot they read, so
/// [`MotionDb::begin_write`] drops the entry before a write.
#[derive(Debug)]
pub(crate) struct Cached {
    key: CacheKey,
    candidates: std::sync::Arc<Vec<Candidate>>,
    skipped: usize,
}

/// What the cached candidates depend on. The transaction id changes with every commit, so
/// an insert, delete, rename or import invalidates the cache.
#[derive(Debug, PartialEq)]
struct CacheKey {
    txn: u64,
    space: FeatureSpace,
    names: Vec<String>,
    scales: Vec<f32>,
    scope: Option<Vec<String>>,
    with_mbrs: bool,
}

/// A motion's part in one search: its series on each selection, and its MBRs.
#[derive(Debug)]
struct Candidate {
    name: String,
    series: CandidateRows,
    /// On each EXCLUDE's selection, `None` where the motion lacks its columns.
    extra: Vec<Option<Series>>,
    mbrs: Option<Segments>,
}

/// A candidate's rows on the query's selection: a weighted copy (scan plan, derived spaces,
/// records without MBRs), or the stored values read in place and weighted chunk by chunk as
/// the index plan reaches them.
#[derive(Debug)]
enum CandidateRows {
    Whole(Series),
    Chunked(ChunkedRows),
}

impl CandidateRows {
    fn rows(&self) -> Rows<'_> {
        match self {
            CandidateRows::Whole(s) => s.into(),
            CandidateRows::Chunked(c) => c.into(),
        }
    }

    /// Heap bytes of weighted rows held.
    fn bytes(&self) -> usize {
        match self {
            CandidateRows::Whole(s) => s.data.len() * std::mem::size_of::<f32>(),
            CandidateRows::Chunked(c) => c.built_bytes(),
        }
    }

    /// Heap bytes of a whole weighted copy.
    fn whole_bytes(&self) -> usize {
        let r = self.rows();
        r.frames() * r.width() * std::mem::size_of::<f32>()
    }
}

/// What [`MotionDb::search_cache_bytes`] measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CacheBytes {
    /// Bytes of weighted rows held.
    pub held: usize,
    /// Bytes whole weighted copies of every candidate would take.
    pub whole: usize,
}

fn run_plan(
    q: &Query,
    targets: &[Target<'_>],
    owned: &[Candidate],
    spec: &Spec,
    plan: Plan,
    exclusions: &[Exclusion<'_>],
) -> (Vec<Match>, Stats) {
    use crate::matching::{index::index_top_k_excluding, scan::scan_top_k_excluding};
    if plan != Plan::Index {
        return scan_top_k_excluding(q, targets, spec, exclusions);
    }
    // Records without MBRs get them built from their series by the index plan itself.
    let segs: Vec<Option<&Segments>> = owned.iter().map(|c| c.mbrs.as_ref()).collect();
    index_top_k_excluding(q, targets, &segs, spec, exclusions)
}

/// The finest body-part group of each selected column, as (group name, column indices):
/// hands and feet before arms and legs, so every column counts once.
fn part_columns(motion: &Motion, sel: &Selection) -> Vec<(String, Vec<usize>)> {
    const ORDER: [&str; 11] = [
        "head",
        "left_hand",
        "right_hand",
        "left_foot",
        "right_foot",
        "left_arm",
        "right_arm",
        "left_leg",
        "right_leg",
        "torso",
        "root",
    ];
    let skeleton = motion.skeleton();
    let parts = crate::BodyParts::resolve(skeleton);
    let mut out: Vec<(String, Vec<usize>)> =
        ORDER.iter().map(|g| (g.to_string(), Vec::new())).collect();
    let mut other = Vec::new();
    for (k, name) in sel.names.iter().enumerate() {
        let joint = name.split('.').next().and_then(|j| skeleton.find_joint(j));
        let slot = joint.and_then(|j| {
            ORDER
                .iter()
                .position(|g| parts.group(g).is_some_and(|js| js.contains(&j)))
        });
        match slot {
            Some(i) => out[i].1.push(k),
            None => other.push(k),
        }
    }
    out.push(("other".to_string(), other));
    out.retain(|(_, c)| !c.is_empty());
    out
}

/// Each part's score along the match's alignment: `sqrt(sum of its columns' squared
/// differences over the path cells / (path cells * its weight))`, in the feature space's
/// units, so parts compare with each other and with the match's score.
/// The selection's columns grouped by joint (the name before the '.'), in column order.
fn joint_columns(sel: &Selection) -> Vec<(String, Vec<usize>)> {
    let mut out: Vec<(String, Vec<usize>)> = Vec::new();
    for (k, name) in sel.names.iter().enumerate() {
        let joint = name.split('.').next().unwrap_or(name);
        match out.iter_mut().find(|(j, _)| j == joint) {
            Some((_, cols)) => cols.push(k),
            None => out.push((joint.to_string(), vec![k])),
        }
    }
    out
}

fn split_by_part(
    q: &Query,
    target: &Target<'_>,
    m: &Match,
    spec: &Spec,
    parts: &[(String, Vec<usize>)],
    scales: &[f32],
) -> Vec<(String, f64)> {
    use crate::matching::Measure;
    let x = target.series.window(m.start, m.len);
    let n = q.series.frames();
    // The path needs the full n x L matrix: past the alignment limit the split is left out
    // rather than allocating it (the match itself is exact either way).
    if n.saturating_mul(m.len) > crate::edit::blend::MAX_ALIGNMENT_CELLS {
        return Vec::new();
    }
    let path: Vec<(usize, usize)> = match spec.measure {
        Measure::Lcss(..) => return Vec::new(),
        Measure::Euclid => (0..n).map(|i| (i, i)).collect(),
        Measure::Dtw(b) => {
            match crate::matching::distance::dtw_path(q.series.view(), x, b.radius(n)) {
                Some((_, p)) => p,
                None => return Vec::new(),
            }
        }
    };
    let mut out: Vec<(String, f64)> = parts
        .iter()
        .map(|(name, cols)| {
            // Columns are scaled by sqrt(w): the sum is already weighted, and the part's
            // weight is the sum of its squared scales.
            let mut sum = 0.0;
            let mut weight = 0.0;
            for &c in cols {
                for &(i, j) in &path {
                    let d = f64::from(q.series.row(i)[c] - x.row(j)[c]);
                    sum += d * d;
                }
                weight += f64::from(scales[c]) * f64::from(scales[c]);
            }
            let cells = path.len() as f64 * weight;
            (
                name.clone(),
                if cells > 0.0 {
                    (sum / cells).sqrt()
                } else {
                    0.0
                },
            )
        })
        .collect();
    out.sort_by(|a, b| a.1.total_cmp(&b.1));
    out
}
