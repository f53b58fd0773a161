//! Searching a [`MotionDb`]: a [`Request`] names the clip, the space, the weights, the
//! measure and every other clause of a `MATCH`; [`MotionDb::run`] resolves them against the
//! catalog, builds each motion's series (and MBRs for the index plan), and runs the plan.

pub(crate) mod listing;
pub mod planner;
pub(crate) mod rtree;
pub(crate) mod targets;

use crate::database::{MotionDb, motion_of, space_of};
use crate::error::{Error, Result};
use crate::features::{FeatureSpace, MotionFeatures};
use crate::matching::cluster::cluster_matches;
use crate::matching::exclude::{ClipExclusion, Exclusion};
use crate::matching::index::longest_read;
use crate::matching::prepare::{Selection, WeightSpec, query, resolve_weights, select};
use crate::matching::rows::overlap_for;
use crate::matching::{Match, Query, Spec, Stats, Target};
use crate::model::motion::{FrameRange, Motion};
use crate::search::listing::Listing;
pub use crate::search::targets::SkipReason;
use crate::search::targets::TargetSet;
use rayon::prelude::*;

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
    /// `NOT IN` (and `IN OTHER MOTIONS`, the query's motion): motion names or globs left out.
    pub not_in: Vec<String>,
    /// `EXCLUDE <area> WITHIN x`: group or glob, and `x`.
    pub exclude_areas: Vec<(String, f64)>,
    /// `EXCLUDE <clip> WITHIN x`.
    pub exclude_clips: Vec<NegativeClip>,
    /// `CLUSTER c`.
    pub cluster: Option<usize>,
    /// The index plan's top level: the R-tree, traversed best-first (the default), or, if
    /// `false`, a linear pass bounding every superblock (what the index plan did before the
    /// R-tree; the benchmark compares the two). Both give the same answer.
    pub tree: bool,
}

/// The most matches a search returns (`LIMIT`): its queue and results grow with `k`.
pub const MAX_MATCHES: usize = 100_000;
/// The most `EXCLUDE` clauses of one search: each multiplies the candidates kept.
pub const MAX_EXCLUDES: usize = 16;
/// The largest `STRETCH`, in percent (lengths from 0 to twice the clip's).
pub const MAX_STRETCH: f64 = 100.0;

impl Request {
    /// Refuses what no search should attempt: `k` of 0 or over [`MAX_MATCHES`], more than
    /// [`MAX_EXCLUDES`] exclusions, a `STRETCH` outside 0..=[`MAX_STRETCH`] or a threshold
    /// that is not a number, `CLUSTER` of 0 or above `k`.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::Request(m));
        if self.spec.k == 0 || self.spec.k > MAX_MATCHES {
            return bad(format!(
                "LIMIT {} is outside 1..={MAX_MATCHES} (the most matches one search returns)",
                self.spec.k
            ));
        }
        let excludes = self.exclude_areas.len() + self.exclude_clips.len();
        if excludes > MAX_EXCLUDES {
            return bad(format!(
                "{excludes} EXCLUDE clauses; at most {MAX_EXCLUDES} are allowed"
            ));
        }
        if let Some(k) = self.spec.stretch
            && !(0.0..=MAX_STRETCH).contains(&k)
        {
            return bad(format!("STRETCH {k}% is outside 0..={MAX_STRETCH}%"));
        }
        let thresholds = self.exclude_areas.iter().map(|e| e.1);
        let thresholds = thresholds.chain(self.exclude_clips.iter().map(|e| e.within));
        if self.spec.within.is_some_and(f64::is_nan) || thresholds.clone().any(f64::is_nan) {
            return bad("a WITHIN threshold is not a number".into());
        }
        if let Some(c) = self.cluster
            && (c == 0 || c > self.spec.k)
        {
            return bad(format!(
                "CLUSTER {c} needs 1..=LIMIT ({}) clusters",
                self.spec.k
            ));
        }
        Ok(())
    }

    /// True if `IN` admits the motion `name` (by name or glob), or there is no `IN`.
    pub fn in_scope(&self, name: &str) -> bool {
        self.scope.as_ref().is_none_or(|_| self.named_in(name))
            && !self.not_in.iter().any(|p| names(p, name))
    }

    /// True if an `IN` entry names `name` (`NOT IN` aside); false without `IN`.
    pub fn named_in(&self, name: &str) -> bool {
        self.scope
            .as_ref()
            .is_some_and(|scope| scope.iter().any(|p| names(p, name)))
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
            not_in: Vec::new(),
            exclude_areas: Vec::new(),
            exclude_clips: Vec::new(),
            cluster: None,
            tree: true,
        }
    }
}

/// One match of a database search.
#[derive(Debug, Clone, PartialEq)]
pub struct Found {
    /// Motion name.
    pub motion: String,
    /// Half-open frame range `[start, end)`, in the motion's own frames (a `body` search
    /// compares at 30 fps and converts back).
    pub range: FrameRange,
    /// The motion's seconds per frame (`range` in seconds is `range * frame_time`).
    pub frame_time: f64,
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
    /// Motions in scope not searched.
    pub skipped: usize,
    /// Why they were not: each reason with its count and, for other skeletons, how many
    /// skeletons (families) they were of.
    pub skip_reasons: Vec<SkipCount>,
    /// Motions searched.
    pub searched: usize,
    /// The plan that ran.
    pub plan: Plan,
    /// The space compared.
    pub space: FeatureSpace,
    /// The measure compared with.
    pub measure: crate::matching::Measure,
}

impl SearchResult {
    /// What a score of this result is, in words with its unit.
    pub fn score_unit(&self) -> String {
        match self.measure {
            crate::matching::Measure::Lcss(_, eps) => format!(
                "the share of the clip's frames left unmatched within epsilon {eps} {}",
                self.space.unit()
            ),
            _ => format!(
                "RMS difference per weighted column and frame, in {}; close matches score \
                 about {}",
                self.space.unit(),
                self.space.close_score()
            ),
        }
    }

    /// The skips in words, e.g. "12 of 3 other skeletons: their joints differ; use ON body",
    /// joined by "; " (empty if nothing was skipped).
    pub fn skip_summary(&self) -> String {
        self.skip_reasons
            .iter()
            .map(|s| s.describe(self.space))
            .collect::<Vec<_>>()
            .join("; ")
    }
}

impl MotionDb {
    /// The exact top-k of `spec` for frames `range` of motion `name`, in feature space `space`
    /// with `weights`, over every motion of the database, by the planner's choice of plan.
    ///
    /// ```
    /// use mocapdb::database::MotionDb;
    /// use mocapdb::search::Plan;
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
    ///
    /// One read snapshot serves the whole search. The motions in scope are listed from the
    /// catalog's summaries; a motion's values and MBRs are opened only when the plan reaches
    /// it (docs/design.md 9.10), so a query costs what the index cannot prune.
    pub fn run(&self, req: &Request) -> Result<SearchResult> {
        req.validate()?;
        self.check_interrupt()?;
        let r = std::sync::Arc::new(self.storage().try_begin_read()?);
        let listing = self.listing(&r)?;
        let (motion, clip_matrix, own) = self.clip_motion(&r, &req.clip, req.space)?;
        no_body_is_an_error(&r, &motion, &clip_matrix)?;
        let req = &self.in_space_frames(&r, &listing, req, Some(&motion))?;
        let matrix = &clip_matrix;
        let sel = select(matrix, &resolve_weights(&motion, matrix, &req.weights)?)?;
        let q = query(matrix, req.range, &sel)?;
        let (plan, _) = self.choose_plan_in(&r, &listing, req)?;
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
            let (m, x, _) =
                self.clip_motion(&r, &ClipSource::Stored(neg.motion.clone()), req.space)?;
            let x = &x;
            let s = select(x, &resolve_weights(&m, x, &neg.weights)?)?;
            if let Some(missing) = s.names.iter().find(|n| matrix.find(n).is_none()) {
                // Its columns are not the targets' it would exclude from: it would do nothing.
                return Err(Error::Request(format!(
                    "EXCLUDE clip '{}' is of another skeleton than the query's clip (the clip has \
                     no column {missing}); use ON body to compare across skeletons",
                    neg.motion
                )));
            }
            // The clip's range, already in the space's frames (see `in_space_frames`).
            negatives.push((query(x, neg.range, &s)?, neg.within));
            sels.push(s);
        }
        let m = self.config()?.segment_frames;
        let overlap = overlap_for(longest_read(q.series.frames(), &req.spec, m));
        let set = self.cached_targets(&r, &listing, req, &sels, motion.frame_time(), overlap)?;
        let result = self.run_on(
            &set,
            req,
            &q,
            matrix,
            &motion,
            own,
            &sels,
            plan,
            area_queries,
            negatives,
        );
        if set.failure.is_set() {
            // Nothing built on a failed read is kept for the next search.
            self.scratch.put(TARGETS, std::sync::Arc::new(()));
            return Err(set.failure.take().unwrap_or_else(|| {
                if self.interrupted() {
                    Error::Cancelled
                } else {
                    Error::Request("a read failed during the search".into())
                }
            }));
        }
        drop(set);
        self.trim_search_cache();
        result
    }

    /// `req` with its frame ranges in the space's frames: a `body` search runs at
    /// [`crate::features::body_space::BODY_FPS`], so the clip's range and each EXCLUDE
    /// clip's are converted from their motions' own frames (after checking them there);
    /// other spaces' requests are returned as they are. `clip` is the clip's motion when the
    /// caller has it.
    pub(crate) fn in_space_frames(
        &self,
        r: &mocapdb_storage::ReadTxn,
        listing: &Listing,
        req: &Request,
        clip: Option<&Motion>,
    ) -> Result<Request> {
        use crate::features::body_space::to_body_range;
        if req.space != FeatureSpace::Body {
            return Ok(req.clone());
        }
        let timing_of = |name: &str| -> Result<listing::Timing> {
            let Ok(i) = listing
                .motions
                .binary_search_by(|l| l.name.as_str().cmp(name))
            else {
                return Err(Error::UnknownName {
                    kind: "motion",
                    name: name.to_string(),
                    suggestion: crate::features::body_parts::nearest(
                        name,
                        self.names().unwrap_or_default(),
                    ),
                });
            };
            Ok(self.space_summary(r, &listing.motions[i], req.space)?.0)
        };
        let convert = |range: FrameRange, t: listing::Timing| -> Result<FrameRange> {
            let range = FrameRange::new(range.start, range.end, t.frames)?;
            Ok(to_body_range(
                range,
                t.frame_time,
                t.frames_in(FeatureSpace::Body),
            ))
        };
        let clip_timing = match (clip, &req.clip) {
            (Some(m), _) => listing::Timing::of(m),
            (None, ClipSource::External(m)) => listing::Timing::of(m),
            (None, ClipSource::Stored(name)) => timing_of(name)?,
        };
        let mut out = req.clone();
        out.range = convert(req.range, clip_timing)?;
        if out.range.len() < 4 {
            return Err(Error::Request(format!(
                "a query ON body needs at least 4 frames at 30 fps ({:.2} s); [{}:{}) is {:.2} s",
                4.0 / crate::features::body_space::BODY_FPS,
                req.range.start,
                req.range.end,
                req.range.len() as f64 * clip_timing.frame_time
            )));
        }
        for c in &mut out.exclude_clips {
            c.range = convert(c.range, timing_of(&c.motion)?)?;
        }
        Ok(out)
    }

    /// The request with its ranges in its space's frames (`body` frames for `ON body`), on a
    /// fresh snapshot: what EXPLAIN estimates with.
    pub fn request_in_space_frames(&self, req: &Request) -> Result<Request> {
        let r = self.storage().begin_read();
        let listing = self.listing(&r)?;
        self.in_space_frames(&r, &listing, req, None)
    }

    /// Drops the cached targets once the rows they have built pass the budget
    /// ([`MotionDb::set_scratch_budget`]): a shell's searches over a large database would otherwise
    /// build whole weighted copies of it, chunk by chunk. The next search starts from the map
    /// again, at the cost of a query in a fresh process.
    fn trim_search_cache(&self) {
        if self.search_cache_bytes().held > self.scratch_budget() {
            self.scratch.put(TARGETS, std::sync::Arc::new(()));
        }
    }

    /// The plan over a target set, and the answer assembled.
    #[allow(clippy::too_many_arguments)]
    fn run_on(
        &self,
        set: &TargetSet,
        req: &Request,
        q: &Query,
        matrix: &crate::features::FeatureMatrix,
        motion: &Motion,
        own: Option<String>,
        sels: &[Selection],
        plan: Plan,
        area_queries: Vec<(Query, f64)>,
        negatives: Vec<(Query, f64)>,
    ) -> Result<SearchResult> {
        let owned = &set.targets;
        let targets: Vec<Target<'_>> = owned
            .iter()
            .map(|c| Target {
                name: &c.name,
                series: c.rows.rows(),
                exclude: (Some(&c.name) == own.as_ref()).then_some(req.range),
            })
            .collect();
        let extra = |k: usize| -> Vec<Option<crate::matching::rows::Rows<'_>>> {
            owned
                .iter()
                .map(|c| c.extra[k].as_ref().map(|x| x.rows()))
                .collect()
        };
        let extra_mbrs: Vec<targets::ExtraSegments<'_>> = (0..area_queries.len())
            .map(|k| targets::ExtraSegments { set, k })
            .collect();
        let mut exclusions = Vec::new();
        for (k, (aq, within)) in area_queries.into_iter().enumerate() {
            exclusions.push(Exclusion::area(
                aq,
                extra(k),
                within,
                Some(&extra_mbrs[k] as &dyn crate::matching::index::SegmentSource),
            ));
        }
        let first_neg = req.exclude_areas.len();
        for (k, (nq, within)) in negatives.into_iter().enumerate() {
            exclusions.push(Exclusion::Clip(ClipExclusion::new(
                nq,
                extra(first_neg + k),
                req.spec.measure,
                within,
            )));
        }
        let (found, stats) = if plan == Plan::Index {
            let top = rtree::TreeTop::new(set, matrix, req.range, &sels[0], &req.spec, req.space)
                .filter(|_| req.tree);
            let top = top
                .as_ref()
                .map(|t| t as &dyn crate::matching::index::TopLevel);
            crate::matching::index::index_plan(
                q,
                &targets,
                set,
                top,
                &req.spec,
                &exclusions,
                Some(&set.failure),
            )
        } else {
            crate::matching::scan::scan_top_k_with(
                q,
                &targets,
                &req.spec,
                &exclusions,
                Some(&set.failure),
            )
        };
        if set.failure.is_set() {
            return Err(Error::Request("a read failed during the search".into()));
        }
        let parts_of = part_columns(motion, &sels[0]);
        let joints_of = joint_columns(&sels[0]);
        let clusters = req
            .cluster
            .filter(|_| !found.is_empty())
            .map(|c| cluster_matches(q, &targets, &found, req.spec.measure, c));
        // One alignment per match serves both splits; the matches align in parallel (a
        // 240-frame DTW path over every column is a few milliseconds each).
        let splits: Vec<_> = found
            .par_iter()
            .map(|m| {
                let path = match_path(q, &targets[m.target], m, &req.spec);
                let split = |groups| {
                    path.as_deref().map_or_else(Vec::new, |path| {
                        split_by_part(q, &targets[m.target], m, path, groups, &sels[0].scales)
                    })
                };
                (split(&parts_of), split(&joints_of))
            })
            .collect();
        let matches = found
            .iter()
            .zip(splits)
            .enumerate()
            .map(|(i, (m, (parts, joints)))| Found {
                motion: owned[m.target].name.clone(),
                range: own_frames(
                    req.space,
                    FrameRange {
                        start: m.start,
                        end: m.start + m.len,
                    },
                    owned[m.target].timing,
                ),
                frame_time: owned[m.target].timing.frame_time,
                distance: m.distance,
                score: m.score,
                cluster: clusters.as_ref().map(|c| (c.cluster[i], c.medoid[i])),
                parts,
                joints,
            })
            .collect();
        Ok(SearchResult {
            matches,
            stats,
            skipped: set.skipped.len(),
            skip_reasons: skip_counts(&set.skipped),
            searched: owned.len(),
            plan,
            space: req.space,
            measure: req.spec.measure,
        })
    }

    /// The clip's motion and its features in `space` (as of snapshot `r`), and its name if it
    /// is stored.
    fn clip_motion(
        &self,
        r: &mocapdb_storage::ReadTxn,
        clip: &ClipSource,
        space: FeatureSpace,
    ) -> Result<(Motion, crate::features::FeatureMatrix, Option<String>)> {
        match clip {
            ClipSource::Stored(name) => {
                let found = if name.starts_with('\0') {
                    None // an internal record (the edit history's), not a motion
                } else {
                    crate::database::record_in(r, name)?
                };
                let Some((rec, doc)) = found else {
                    return Err(Error::UnknownName {
                        kind: "motion",
                        name: name.clone(),
                        suggestion: crate::features::body_parts::nearest(
                            name,
                            self.names().unwrap_or_default(),
                        ),
                    });
                };
                let motion = motion_of(name, r, &rec, &doc)?;
                let matrix = space_of(name, r, &rec, &doc, &motion, space)?;
                Ok((motion, matrix, Some(name.clone())))
            }
            ClipSource::External(m) => {
                let overrides = crate::database::overrides_in(r, m)?;
                let f = MotionFeatures::compute_with(m, &overrides);
                Ok(((**m).clone(), f.take(space), None))
            }
        }
    }

    /// Heap bytes of weighted rows the search cache holds (whole copies for the scan plan,
    /// and for the index plan only the chunks its searches have read so far), and what
    /// whole copies of the same rows would take.
    pub fn search_cache_bytes(&self) -> CacheBytes {
        let Some(c) = self.scratch.get::<Cached>(TARGETS) else {
            return CacheBytes { held: 0, whole: 0 };
        };
        let all = &c.set.targets;
        CacheBytes {
            held: all.iter().map(|c| c.rows.bytes()).sum(),
            whole: all.iter().map(|c| c.rows.whole_bytes()).sum(),
        }
    }

    /// [`MotionDb::target_set`] through the scratch cache (searches without EXCLUDE only:
    /// their targets carry just the query's selection). The cached set keeps the rows and
    /// MBRs its searches opened, so a repeated query reads nothing again.
    fn cached_targets(
        &self,
        r: &std::sync::Arc<mocapdb_storage::ReadTxn>,
        listing: &Listing,
        req: &Request,
        sels: &[Selection],
        clip_frame_time: f64,
        overlap: usize,
    ) -> Result<std::sync::Arc<TargetSet>> {
        let build = || self.target_set(r, listing, req, sels, clip_frame_time, overlap);
        if sels.len() > 1 {
            return Ok(std::sync::Arc::new(build()?));
        }
        let key = CacheKey {
            frame_time: clip_frame_time.to_bits(),
            txn: r.meta().txn_id,
            space: req.space,
            names: sels[0].names.clone(),
            scales: sels[0].scales.clone(),
            scope: req.scope.clone(),
            not_in: req.not_in.clone(),
        };
        // Rows chunked for longer reads serve this query as well (the overlaps are powers of
        // two less one, so a shell settles on the longest its queries read).
        let cached = self.scratch.get::<Cached>(TARGETS);
        if let Some(c) = cached.filter(|c| c.key == key && c.set.overlap >= overlap) {
            return Ok(c.set.clone());
        }
        let set = std::sync::Arc::new(build()?);
        self.scratch.put(
            TARGETS,
            std::sync::Arc::new(Cached {
                key,
                set: set.clone(),
            }),
        );
        Ok(set)
    }
}

/// A reason motions were skipped, how many, and of how many skeletons (for
/// [`SkipReason::OtherSkeleton`]: the distinct families among them; 0 where unknown).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SkipCount {
    /// Why.
    pub reason: SkipReason,
    /// Motions.
    pub motions: usize,
    /// Skeletons they are of.
    pub skeletons: usize,
}

impl SkipCount {
    /// The reason and its remedy, as the result line and EXPLAIN print it.
    pub fn describe(&self, space: FeatureSpace) -> String {
        let n = self.motions;
        match self.reason {
            SkipReason::OtherSkeleton if space == FeatureSpace::Body => {
                format!("{n} lack the clip's body columns")
            }
            SkipReason::OtherSkeleton => {
                let of = match self.skeletons {
                    0 | 1 => "another skeleton".to_string(),
                    k => format!("{k} other skeletons"),
                };
                format!("{n} of {of}: their joints differ; use ON body")
            }
            SkipReason::NoBody => {
                format!(
                    "{n} whose skeleton lacks canonical joints (SHOW SKELETONS says which; MAP JOINT sets them)"
                )
            }
            SkipReason::OtherFrameRate => {
                format!("{n} at another frame rate; use ON body, which resamples to 30 fps")
            }
            SkipReason::Empty => format!("{n} without frames"),
        }
    }
}

/// The skips of a search counted by reason.
fn skip_counts(skipped: &[targets::Skip]) -> Vec<SkipCount> {
    let mut by: std::collections::BTreeMap<SkipReason, (usize, std::collections::BTreeSet<u32>)> =
        Default::default();
    for s in skipped {
        let e = by.entry(s.reason).or_default();
        e.0 += 1;
        e.1.extend(s.family);
    }
    by.into_iter()
        .map(|(reason, (motions, fams))| SkipCount {
            reason,
            motions,
            skeletons: fams.len(),
        })
        .collect()
}

/// An error naming what a clip's skeleton lacks when its `body` matrix has no columns.
fn no_body_is_an_error(
    r: &mocapdb_storage::ReadTxn,
    motion: &Motion,
    m: &crate::features::FeatureMatrix,
) -> Result<()> {
    if m.space() != FeatureSpace::Body || !m.columns().is_empty() {
        return Ok(());
    }
    let map = crate::database::maps_in(r)?.map_of(motion.skeleton());
    Err(Error::Request(format!(
        "'{}' has no body space: its skeleton lacks the canonical joints {} (SHOW SKELETONS \
         lists each skeleton's mapping; MAP JOINT sets a joint)",
        motion.name(),
        map.missing().join(", ")
    )))
}

/// A match's frames in its motion's own frames: `body` searches run at 30 fps.
fn own_frames(space: FeatureSpace, r: FrameRange, t: listing::Timing) -> FrameRange {
    if space == FeatureSpace::Body {
        crate::features::body_space::from_body_range(r, t.frame_time, t.frames)
    } else {
        r
    }
}

/// Scratch key of the last search's targets.
const TARGETS: &str = "search.targets";

/// The targets of one search, kept for the next one with the same key. They hold the
/// snapshot they read, so [`MotionDb`] drops them before a write.
#[derive(Debug)]
struct Cached {
    key: CacheKey,
    set: std::sync::Arc<TargetSet>,
}

/// True if the `IN`/`NOT IN` entry `p` (a name or a glob) names `name`.
fn names(p: &str, name: &str) -> bool {
    p == name || crate::model::glob::matches(p, name)
}

/// What the cached targets depend on. The transaction id changes with every commit, so
/// an insert, delete, rename or import invalidates the cache.
#[derive(Debug, PartialEq)]
struct CacheKey {
    /// The clip's frame time (motions at other rates are skipped outside `body`).
    frame_time: u64,
    txn: u64,
    space: FeatureSpace,
    names: Vec<String>,
    scales: Vec<f32>,
    scope: Option<Vec<String>>,
    not_in: Vec<String>,
}

/// What [`MotionDb::search_cache_bytes`] measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CacheBytes {
    /// Bytes of weighted rows held.
    pub held: usize,
    /// Bytes whole weighted copies of every candidate would take.
    pub whole: usize,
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
    use crate::features::canonical::{canonical_group, column_joint};
    let skeleton = motion.skeleton();
    let parts = crate::BodyParts::resolve(skeleton);
    let mut out: Vec<(String, Vec<usize>)> =
        ORDER.iter().map(|g| (g.to_string(), Vec::new())).collect();
    let mut other = Vec::new();
    for (k, name) in sel.names.iter().enumerate() {
        // `body` columns are named by canonical joint, grouped the same on every rig.
        let slot = if let Some(c) = column_joint(name) {
            ORDER
                .iter()
                .position(|g| canonical_group(g).is_some_and(|js| js.contains(&c)))
        } else {
            let joint = name.split('.').next().and_then(|j| skeleton.find_joint(j));
            joint.and_then(|j| {
                ORDER
                    .iter()
                    .position(|g| parts.group(g).is_some_and(|js| js.contains(&j)))
            })
        };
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

/// The alignment of the query with match `m` that its distance was measured along (`None`
/// where none is drawn: LCSS, no admissible path, or past the alignment limit).
fn match_path(
    q: &Query,
    target: &Target<'_>,
    m: &Match,
    spec: &Spec,
) -> Option<Vec<(usize, usize)>> {
    use crate::matching::Measure;
    let x = target.series.window(m.start, m.len);
    let n = q.series.frames();
    // The path needs the full n x L matrix: past the alignment limit the split is left out
    // rather than allocating it (the match itself is exact either way).
    if n.saturating_mul(m.len) > crate::edit::blend::MAX_ALIGNMENT_CELLS {
        return None;
    }
    match spec.measure {
        Measure::Lcss(..) => None,
        Measure::Euclid => Some((0..n).map(|i| (i, i)).collect()),
        Measure::Dtw(b) => {
            crate::matching::distance::dtw_path(q.series.view(), x, b.radius(n)).map(|(_, p)| p)
        }
    }
}

/// Match `m`'s distance along `path` per group of columns, nearest first.
fn split_by_part(
    q: &Query,
    target: &Target<'_>,
    m: &Match,
    path: &[(usize, usize)],
    parts: &[(String, Vec<usize>)],
    scales: &[f32],
) -> Vec<(String, f64)> {
    let x = target.series.window(m.start, m.len);
    let mut out: Vec<(String, f64)> = parts
        .iter()
        .map(|(name, cols)| {
            // Columns are scaled by sqrt(w): the sum is already weighted, and the part's
            // weight is the sum of its squared scales.
            let mut sum = 0.0;
            let mut weight = 0.0;
            for &c in cols {
                for &(i, j) in path {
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
