//! Running parsed statements of the query language against a [`MotionDb`]: names resolved
//! against the catalog, ranges checked, clauses turned into a [`Request`], and the answer
//! returned as an [`Output`] for the shell or `mocapdb query` to print.
//!
//! ```
//! use mocapdb::database::MotionDb;
//! use mocapdb::execute::Output;
//! use mocapdb::synthetic;
//!
//! let db = MotionDb::in_memory().unwrap();
//! let take = synthetic::generate(&synthetic::Config { seconds: 8.0, fps: 30.0, ..Default::default() });
//! db.insert(&take.motion).unwrap();
//! let out = db.execute_text("MATCH synthetic[30:60] WITH dtw(window = 10%) LIMIT 3").unwrap();
//! let Output::Matches { set: 1, result } = &out[0] else { panic!() };
//! assert_eq!(result.matches.len(), 3);
//! ```

use crate::database::MotionDb;
use crate::error::{Error, Result};
use crate::features::FeatureSpace;
use crate::matching::prepare::WeightSpec;
use crate::matching::{Band, Measure, Spec};
use crate::model::motion::{FrameRange, Motion};
use crate::search::{ClipSource, NegativeClip, Plan, Request, SearchResult};
use mocapdb_query as q;
use std::path::{Path, PathBuf};
use std::time::Instant;

mod edit;
mod render;

/// The result sets of a session: every `MATCH` answer, for `$1`, `$2`, ..., `$last`.
#[derive(Debug, Clone, Default)]
pub struct Session {
    results: Vec<SearchResult>,
    /// The request behind each result set (`EDIT ... REPLICATE TO` aligns with its space,
    /// weights and measure).
    requests: Vec<Request>,
}

impl Session {
    /// A session with no result sets.
    pub fn new() -> Session {
        Session::default()
    }

    /// Result sets kept so far (`$last` is number `len()`).
    pub fn len(&self) -> usize {
        self.results.len()
    }

    /// True before the first `MATCH`.
    pub fn is_empty(&self) -> bool {
        self.results.is_empty()
    }

    /// The request behind a result set.
    pub fn request(&self, set: q::ResultSet) -> Result<&crate::search::Request> {
        let n = match set {
            q::ResultSet::Last => self.requests.len(),
            q::ResultSet::Number(n) => n as usize,
        };
        n.checked_sub(1)
            .and_then(|i| self.requests.get(i))
            .ok_or_else(|| {
                Error::Request(format!(
                    "no result set {set}: this session has {} (each MATCH adds one)",
                    self.requests.len()
                ))
            })
    }

    /// A result set by reference.
    pub fn get(&self, set: q::ResultSet) -> Result<&SearchResult> {
        let n = match set {
            q::ResultSet::Last => self.results.len(),
            q::ResultSet::Number(n) => n as usize,
        };
        n.checked_sub(1)
            .and_then(|i| self.results.get(i))
            .ok_or_else(|| {
                Error::Request(format!(
                    "no result set {set}: this session has {} (each MATCH adds one)",
                    self.results.len()
                ))
            })
    }
}

/// What a statement produced.
#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    /// `MATCH` (kept as result set `set`) or `SHOW $n`: the matches.
    Matches {
        /// The result set's number (`$set`).
        set: usize,
        /// The matches.
        result: SearchResult,
    },
    /// `EXPLAIN [ANALYZE]`: the plan, as lines of text.
    Explain(Vec<String>),
    /// `SHOW MOTIONS`: one entry per motion, by name.
    Motions(Vec<ListedMotion>),
    /// Anything else: lines to print.
    Text(Vec<String>),
}

/// One motion as `SHOW MOTIONS` lists it.
#[derive(Debug, Clone, PartialEq)]
pub struct ListedMotion {
    /// Its name.
    pub name: String,
    /// Its frame count.
    pub frames: usize,
    /// Frames per second.
    pub fps: f64,
    /// Its skeleton group's number (`SHOW SKELETONS`).
    pub skeleton: usize,
    /// Its tags (`TAG`), sorted.
    pub tags: Vec<String>,
    /// The file it was imported from, if any.
    pub source: Option<crate::model::motion::Source>,
}

impl MotionDb {
    /// Parses and runs a script of statements, stopping at the first error.
    pub fn execute_text(&self, src: &str) -> Result<Vec<Output>> {
        let mut out = Vec::new();
        self.execute_each(src, |o| out.push(o))?;
        Ok(out)
    }

    /// Parses a script, then runs its statements one by one, handing each answer to `each`
    /// before the next runs; stops at the first error. A parse error runs nothing. Errors
    /// come back rendered with the statement's line and carets ([`Error::Query`]).
    pub fn execute_each(&self, src: &str, each: impl FnMut(Output)) -> Result<()> {
        self.execute_each_in(&mut Session::new(), src, each)
    }

    /// [`MotionDb::execute_each`] in a session whose result sets persist across calls.
    pub fn execute_each_in(
        &self,
        session: &mut Session,
        src: &str,
        mut each: impl FnMut(Output),
    ) -> Result<()> {
        let statements = q::parse_script(src).map_err(|e| Error::Query {
            message: e.render(src),
            position: e.span.line_col(src),
        })?;
        for s in &statements {
            let out = self.execute_in(session, s).map_err(|e| match e {
                Error::At { start, end, error } => Error::Query {
                    message: format!(
                        "error: {error}\n{}",
                        q::span::caret(src, q::Span::new(start, end), None)
                    ),
                    position: q::Span::new(start, end).line_col(src),
                },
                e => e,
            })?;
            each(out);
        }
        Ok(())
    }

    /// Runs one parsed statement. Errors about a name carry its span ([`Error::At`]).
    pub fn execute(&self, stmt: &q::Statement) -> Result<Output> {
        self.execute_in(&mut Session::new(), stmt)
    }

    /// Runs one statement in a session: a `MATCH` adds a result set, and clips may refer to
    /// earlier ones (`$2[1]`, `$last[3]`).
    pub fn execute_in(&self, session: &mut Session, stmt: &q::Statement) -> Result<Output> {
        match stmt {
            q::Statement::Match(m) => {
                let req = self.request(session, m)?;
                let result = self.run(&req)?;
                session.results.push(result.clone());
                session.requests.push(req);
                Ok(Output::Matches {
                    set: session.len(),
                    result,
                })
            }
            q::Statement::ShowResult(set) => {
                let result = session.get(*set)?.clone();
                let n = match set {
                    q::ResultSet::Last => session.len(),
                    q::ResultSet::Number(n) => *n as usize,
                };
                Ok(Output::Matches { set: n, result })
            }
            q::Statement::Explain { analyze, query } => self.explain(session, query, *analyze),
            q::Statement::ShowMotions => self.show_motions(),
            q::Statement::ShowSkeletons => self.show_skeletons(),
            q::Statement::ShowGroups(name) => self.show_groups(name.as_ref()),
            q::Statement::Describe(name) => {
                let m = self.stored(name)?;
                let s = m.skeleton();
                Ok(Output::Text(vec![
                    format!(
                        "{}: {} frames at {:.3} fps",
                        m.name(),
                        m.frame_count(),
                        m.fps()
                    ),
                    format!(
                        "skeleton: {} joints, {} channels, root {}",
                        s.joint_count(),
                        s.channel_count(),
                        s.joint(0).name
                    ),
                    match m.source() {
                        Some(src) => format!(
                            "source: {} ({} bytes, sha256 {})",
                            src.path, src.bytes, src.sha256
                        ),
                        None => "source: not recorded (imported before sources were kept, or not from a file)".into(),
                    },
                ]
                .into_iter()
                .chain(self.describe_body(&m)?)
                .collect()))
            }
            q::Statement::Import { path, name } => self.import_files(path, name.as_ref()),
            q::Statement::Export { clip, features, to } => {
                self.export(session, clip, *features, to)
            }
            q::Statement::ExportSet { set, to } => self.export_set(session, *set, to),
            q::Statement::DeleteMatching(glob) => {
                let names = self.delete_matching(glob)?;
                Ok(Output::Text(vec![format!(
                    "deleted {} motion(s): {}",
                    names.len(),
                    names.join(", ")
                )]))
            }
            q::Statement::Tag { motion, tags } => {
                let (name, glob) = target(motion);
                let names = self
                    .tag(name, glob, tags)
                    .map_err(|e| at_target(motion, e))?;
                Ok(Output::Text(vec![format!(
                    "tagged {} motion(s) {}: {}",
                    names.len(),
                    quoted_list(tags),
                    listed(&names)
                )]))
            }
            q::Statement::Untag { motion, tags } => {
                let (name, glob) = target(motion);
                let names = self
                    .untag(name, glob, tags.as_deref())
                    .map_err(|e| at_target(motion, e))?;
                Ok(Output::Text(vec![format!(
                    "removed {} from {} motion(s): {}",
                    tags.as_deref().map_or("every tag".into(), quoted_list),
                    names.len(),
                    listed(&names)
                )]))
            }
            q::Statement::Delete(name) => {
                self.delete(&name.text).map_err(|e| at(&name.span, e))?;
                Ok(Output::Text(vec![format!("deleted {}", name.text)]))
            }
            q::Statement::Edit(e) => self.edit_statement(session, e),
            q::Statement::MapJoint {
                joint,
                canonical,
                motion,
            } => {
                let m = self
                    .map_joint(&motion.text, &joint.text, &canonical.text)
                    .map_err(|e| at(&joint.span, e))?;
                let mut lines = vec![format!(
                    "mapped {} to {} for the skeleton of {}: body derived again for {} motion(s)",
                    joint.text,
                    canonical.text.to_ascii_lowercase(),
                    motion.text,
                    m.motions.len()
                )];
                lines.extend(body_lines(&m.skeleton, &m.map));
                Ok(Output::Text(lines))
            }
            q::Statement::History => self.history_statement(),
            q::Statement::Undo => self.undo_statement(),
            q::Statement::Render(r) => self.render_statement(session, r),
            q::Statement::Rename { from, to } => {
                self.rename(&from.text, &to.text)
                    .map_err(|e| at(&from.span, e))?;
                Ok(Output::Text(vec![format!(
                    "renamed {} to {}",
                    from.text, to.text
                )]))
            }
        }
    }

    /// The names and globs of an `IN` or `NOT IN` list, each tag replaced by the motions it
    /// tags; under `IN` (`strict`) a tag that tags nothing is an error, since it would
    /// silently search nothing.
    fn scope_names(&self, scope: &[q::Scope], strict: bool) -> Result<Vec<String>> {
        let mut out = Vec::new();
        for s in scope {
            match s {
                q::Scope::Name(n) => out.push(n.text.clone()),
                q::Scope::Glob(g) => out.push(g.clone()),
                q::Scope::Tag(t) => {
                    let tagged = self.tagged(t)?;
                    if tagged.is_empty() && strict {
                        return Err(Error::Request(format!(
                            "no motion is tagged '{t}' (TAG \"name\" '{t}' tags one; SHOW \
                             MOTIONS lists the tags)"
                        )));
                    }
                    out.extend(tagged);
                }
            }
        }
        Ok(out)
    }

    /// `SHOW MOTIONS`: each motion with its skeleton group's number, tags and source file.
    fn show_motions(&self) -> Result<Output> {
        let groups = self.skeleton_groups()?;
        let group_of: std::collections::HashMap<&str, usize> = groups
            .iter()
            .flat_map(|g| g.motions.iter().map(move |m| (m.as_str(), g.number)))
            .collect();
        let mut tags = self.tags()?;
        let mut sources = self.sources()?;
        let rows = self
            .motion_overview()?
            .into_iter()
            .map(|(name, frames, fps)| ListedMotion {
                skeleton: group_of.get(name.as_str()).copied().unwrap_or(0),
                tags: tags
                    .remove(&name)
                    .map(|t| t.into_iter().collect())
                    .unwrap_or_default(),
                source: sources.remove(&name),
                name,
                frames,
                fps,
            })
            .collect();
        Ok(Output::Motions(rows))
    }

    /// `SHOW SKELETONS`: each group's motions, frame rates and canonical joints.
    fn show_skeletons(&self) -> Result<Output> {
        let groups = self.skeleton_groups()?;
        let mut lines = vec![format!("{} skeleton(s)", groups.len())];
        for g in &groups {
            let fps: Vec<String> = g.fps.iter().map(|f| format!("{f:.3}")).collect();
            let shown: Vec<&str> = g.motions.iter().take(6).map(String::as_str).collect();
            let more = match g.motions.len().saturating_sub(shown.len()) {
                0 => String::new(),
                n => format!(" and {n} more"),
            };
            lines.push(format!(
                "skeleton {}: {} motion(s) at {} fps, {} joints (root {}): {}{more}",
                g.number,
                g.motions.len(),
                fps.join(", "),
                g.skeleton.joint_count(),
                g.skeleton.joint(0).name,
                shown.join(", ")
            ));
            lines.extend(
                body_lines(&g.skeleton, &g.map)
                    .into_iter()
                    .map(|l| format!("  {l}")),
            );
        }
        Ok(Output::Text(lines))
    }

    /// DESCRIBE's lines on a motion's skeleton group and canonical body.
    fn describe_body(&self, m: &Motion) -> Result<Vec<String>> {
        let groups = self.skeleton_groups()?;
        let mut out = Vec::new();
        if let Some(g) = groups
            .iter()
            .find(|g| g.motions.iter().any(|n| n == m.name()))
        {
            out.push(format!(
                "skeleton group: {} of {} ({} motion(s); SHOW SKELETONS lists them)",
                g.number,
                groups.len(),
                g.motions.len()
            ));
        }
        let map = self.skeleton_maps()?.map_of(m.skeleton());
        out.extend(body_lines(m.skeleton(), &map));
        Ok(out)
    }

    fn stored(&self, name: &q::Name) -> Result<Motion> {
        self.load(&name.text)?.ok_or_else(|| self.unknown(name))
    }

    /// A stored motion's frame count, from its catalog record alone.
    fn frames_of(&self, name: &q::Name) -> Result<usize> {
        match self.record(&name.text)? {
            Some((_, _, doc)) => Ok(doc.frames),
            None => Err(self.unknown(name)),
        }
    }

    fn unknown(&self, name: &q::Name) -> Error {
        at(
            &name.span,
            Error::UnknownName {
                kind: "motion",
                name: name.text.clone(),
                suggestion: crate::features::body_parts::nearest(
                    &name.text,
                    self.names().unwrap_or_default(),
                ),
            },
        )
    }

    /// The clip's motion and frame range.
    fn clip(&self, session: &Session, clip: &q::Clip) -> Result<(ClipSource, FrameRange)> {
        if let q::Source::Result(set, k) = &clip.source {
            let r = session.get(*set).map_err(|e| at(&clip.span, e))?;
            // `k` is 1-based; a tree built by hand may hold 0, which matches nothing.
            let m = (*k as usize)
                .checked_sub(1)
                .and_then(|i| r.matches.get(i))
                .ok_or_else(|| {
                    at(
                        &clip.span,
                        Error::Request(format!(
                            "result set {set} has {} match(es), not {k}",
                            r.matches.len()
                        )),
                    )
                })?;
            return Ok((ClipSource::Stored(m.motion.clone()), m.range));
        }
        // A stored clip needs only its frame count here (from the catalog, no curve read);
        // the search loads the motion once.
        let (source, frames) = match &clip.source {
            q::Source::Motion(n) => (ClipSource::Stored(n.text.clone()), self.frames_of(n)?),
            q::Source::File(p) => {
                let motion = crate::formats::load(Path::new(p), &Default::default())
                    .map_err(|e| at(&clip.span, e))?
                    .motion;
                let frames = motion.frame_count();
                (ClipSource::External(Box::new(motion)), frames)
            }
            // Answered above; kept exhaustive rather than panicking.
            q::Source::Result(..) => {
                return Err(Error::Request("a result reference was not resolved".into()));
            }
        };
        let range = match clip.range {
            Some((a, b)) => {
                FrameRange::new(a as usize, b as usize, frames).map_err(|e| at(&clip.span, e))?
            }
            None => FrameRange {
                start: 0,
                end: frames,
            },
        };
        Ok((source, range))
    }

    /// A `MATCH` as a [`Request`].
    fn request(&self, session: &Session, m: &q::Match) -> Result<Request> {
        let (clip, range) = self.clip(session, &m.clip)?;
        let space = feature_space(m.space.unwrap_or(q::Space::Rotations));
        let band = |w: Option<q::Window>| match w {
            None => Band::default(),
            Some(q::Window::Frames(r)) => Band::Frames(r as usize),
            Some(q::Window::Percent(p)) => Band::Percent(p),
        };
        let measure = match m.measure {
            None => Measure::default(),
            Some(q::Measure::Euclid) => Measure::Euclid,
            Some(q::Measure::Dtw(w)) => Measure::Dtw(band(w)),
            Some(q::Measure::Lcss(w, e)) => {
                Measure::Lcss(band(w), e.unwrap_or_else(|| space.lcss_epsilon()))
            }
        };
        if m.within_close && matches!(measure, Measure::Lcss(..)) {
            return Err(Error::Request(
                "WITHIN ... CLOSE scales a dtw or euclid score; an LCSS score is already a share \
                 of frames (WITHIN 0.2: at most 20% unmatched)"
                    .into(),
            ));
        }
        let mut req = Request {
            clip,
            range,
            space,
            weights: weights(m.weights.as_ref()),
            spec: Spec {
                measure,
                k: m.limit.map_or(10, |k| k as usize),
                // `WITHIN x CLOSE`: x close scores of the space.
                within: m.within.map(|x| {
                    if m.within_close {
                        x * space.close_score()
                    } else {
                        x
                    }
                }),
                stretch: m.stretch,
            },
            plan: match m.plan {
                None => Plan::Auto,
                Some(q::Plan::Index) => Plan::Index,
                Some(q::Plan::Scan) => Plan::Scan,
            },
            scope: m
                .scope
                .as_ref()
                .map(|v| self.scope_names(v, true))
                .transpose()?,
            not_in: match &m.not_in {
                Some(v) => self.scope_names(v, false)?,
                None => Vec::new(),
            },
            exclude_areas: Vec::new(),
            exclude_clips: Vec::new(),
            cluster: m.cluster.map(|c| c as usize),
            tree: true,
        };
        if m.other_motions {
            match &req.clip {
                ClipSource::Stored(name) => req.not_in.push(name.clone()),
                ClipSource::External(_) => {
                    return Err(at(
                        &m.clip.span,
                        Error::Request(
                            "IN OTHER MOTIONS leaves out the query's motion: this clip is a \
                             file, not a stored motion"
                                .into(),
                        ),
                    ));
                }
            }
        }
        for e in &m.excludes {
            match e {
                q::Exclude::Area { area, within } => {
                    req.exclude_areas.push((area.text.clone(), *within))
                }
                q::Exclude::Clip {
                    clip,
                    weights: w,
                    within,
                } => {
                    let (ClipSource::Stored(name), range) = self.clip(session, clip)? else {
                        return Err(at(
                            &clip.span,
                            Error::Request(
                                "EXCLUDE takes a stored motion's clip, not a file".into(),
                            ),
                        ));
                    };
                    req.exclude_clips.push(NegativeClip {
                        motion: name,
                        range,
                        weights: weights(w.as_ref()),
                        within: *within,
                    });
                }
            }
        }
        Ok(req)
    }

    fn explain(&self, session: &Session, m: &q::Match, analyze: bool) -> Result<Output> {
        let asked = self.request(session, m)?;
        // Estimated in the space's frames (a `body` search runs at 30 fps).
        let req = self.request_in_space_frames(&asked)?;
        let (plan, chosen_by) = self.choose_plan(&req)?;
        // The estimate is printed for forced plans too: what the planner would have weighed.
        let e = match chosen_by {
            Some(e) => e,
            None => crate::search::planner::estimate(
                &req,
                &self.scope_stats(&req)?,
                self.config()?.segment_frames,
            ),
        };
        let n = req.range.len();
        let lens = crate::matching::lengths(n, req.spec.measure, req.spec.stretch);
        let actual = if analyze {
            let clock = Instant::now();
            let r = self.run(&asked)?;
            Some((r, clock.elapsed().as_secs_f64() * 1e3))
        } else {
            None
        };
        let act = |text: String| {
            if analyze {
                format!("  [actual: {text}]")
            } else {
                String::new()
            }
        };
        let stats = actual.as_ref().map(|(r, _)| r.stats);
        let costs = format!(
            "index {:.3e}, scan {:.3e} column-frame comparisons",
            e.index_cost, e.scan_cost
        );
        let mut lines = vec![
            format!("{m}"),
            match req.plan {
                Plan::Auto if !e.indexed => format!(
                    "plan: {} ({} is not indexed in this scope; the estimate: {costs})",
                    plan_name(plan),
                    req.space.name()
                ),
                Plan::Auto => format!(
                    "plan: {}, the cheaper by the cost estimate ({costs})",
                    plan_name(plan)
                ),
                _ => format!(
                    "plan: {}, forced by USING (the estimate: {costs})",
                    plan_name(plan)
                ),
            },
        ];
        let within = match req.spec.within {
            None => "none".to_string(),
            Some(w) if e.depth < req.spec.k => {
                format!(
                    "{w} (estimated at {} matches: the threshold sets the depth)",
                    e.depth
                )
            }
            Some(w) => w.to_string(),
        };
        lines.push(format!(
            "top-k: k = {}, starts at least {} frames apart, WITHIN {within}{}",
            req.spec.k,
            n.div_ceil(2),
            act(actual.as_ref().map_or_else(String::new, |(r, ms)| {
                format!("{} matches in {ms:.1} ms", r.matches.len())
            }))
        ));
        let mut depth = 1;
        for (area, w) in &req.exclude_areas {
            lines.push(format!(
                "{}exclude: body area {area} WITHIN {w}",
                "  ".repeat(depth)
            ));
        }
        for c in &req.exclude_clips {
            lines.push(format!(
                "{}exclude: clip {}[{}:{}] WITHIN {}",
                "  ".repeat(depth),
                c.motion,
                c.range.start,
                c.range.end,
                c.within
            ));
        }
        if !req.exclude_areas.is_empty() || !req.exclude_clips.is_empty() {
            if let (Some(s), Some(last)) = (stats, lines.last_mut()) {
                last.push_str(&act(format!("{} candidates excluded", s.excluded)));
            }
            depth += 1;
        }
        let pad = "  ".repeat(depth);
        let scope = format!(
            "{}, {} motion(s), {} frames, ~{} windows of length {}..={}",
            req.space.name(),
            e.motions,
            e.frames,
            e.windows,
            lens.start(),
            lens.end()
        );
        let searched = actual
            .as_ref()
            .map_or_else(String::new, |(r, _)| match r.skipped {
                0 => format!("{} searched, 0 skipped", r.searched),
                n => format!(
                    "{} searched, {n} skipped ({})",
                    r.searched,
                    r.skip_summary()
                ),
            });
        let exact = match req.spec.measure {
            crate::matching::Measure::Euclid => "euclid".to_string(),
            crate::matching::Measure::Dtw(b) => format!("dtw (band {})", b.radius(n)),
            crate::matching::Measure::Lcss(b, eps) => {
                format!("lcss (window {}, epsilon {eps})", b.radius(n))
            }
        };
        let windows = |bounds: &str| {
            format!(
                "{pad}  windows: {bounds}, then exact {exact}; ~{:.0} ({:.2}%) expected to compete{}",
                e.competitive * e.windows as f64,
                e.competitive * 100.0,
                act(stats.map_or_else(String::new, |s| format!(
                    "{} windows, {} lower bounds, {} exact ({} abandoned), {:.2}% pruned",
                    s.candidates,
                    s.lower_bounds,
                    s.exact,
                    s.abandoned,
                    s.pruned() * 100.0
                )))
            )
        };
        if plan == Plan::Index {
            let built = if e.indexed {
                ""
            } else {
                " (MBRs built for this query: the space is not indexed)"
            };
            lines.push(format!("{pad}index scan: {scope}{built}{}", act(searched)));
            let tree = self.storage().begin_read().rtree_shape()?;
            if tree.entries > 0 {
                lines.push(format!(
                    "{pad}  r-tree: {} superblock keys in {} nodes, height {}, {} dimensions (family, then {} projected per block slot), traversed best-first{}",
                    tree.entries,
                    tree.nodes,
                    tree.height,
                    tree.dims,
                    crate::database::motion_index::projected_dims(),
                    act(stats.map_or_else(String::new, |s| if s.nodes == 0 {
                        "not used: a linear pass".to_string()
                    } else {
                        format!(
                            "{} nodes read, {} entries queued, {} superblocks reached ({:.1}% of the tree's keys)",
                            s.nodes,
                            s.tree_entries,
                            s.leaves,
                            s.leaves as f64 / tree.entries.max(1) as f64 * 100.0
                        )
                    }))
                ));
            }
            lines.push(format!(
                "{pad}  superblocks: {} of {} segments, bounded against the query envelope{}",
                e.groups
                    .div_ceil(crate::matching::segment::SUPER_SEGMENTS as u64),
                crate::matching::segment::SUPER_SEGMENTS,
                act(stats.map_or_else(String::new, |s| format!(
                    "{} bounded ({} reached through the r-tree, {} by the linear pass) in {:.1} ms of CPU",
                    s.supers,
                    s.leaves,
                    s.supers - s.leaves,
                    s.top_micros as f64 / 1e3
                )))
            ));
            lines.push(format!(
                "{pad}  groups: {} segments of {} frames, ~{:.0} ({:.1}%) expected to open{}",
                e.groups,
                e.segment_frames,
                e.expanded * e.groups as f64,
                e.expanded * 100.0,
                act(stats.map_or_else(String::new, |s| format!(
                    "{} of {} opened",
                    s.expanded, s.groups
                )))
            ));
            lines.push(windows("LB_Kim, LB_Keogh, the window's own envelope"));
            if let Some(s) = stats.filter(|s| s.groups > 0) {
                // Each opened group's windows span at most m + L_max frames: an upper bound
                // on the curve pages the query touched, as a share of the scope's.
                let m_seg = e.segment_frames as u64;
                let spans = s.expanded * (m_seg + *lens.end() as u64);
                let frames = s.groups * m_seg;
                lines.push(format!(
                    "curve data read: at most {:.1}% ({} of {} groups opened); MBRs read of the motions whose superblocks were bounded",
                    (spans as f64 / frames.max(1) as f64 * 100.0).min(100.0),
                    s.expanded,
                    s.groups
                ));
            }
        } else {
            lines.push(format!("{pad}sequential scan: {scope}{}", act(searched)));
            lines.push(windows("LB_Kim, LB_Keogh (abandoning)"));
        }
        Ok(Output::Explain(lines))
    }

    fn show_groups(&self, name: Option<&q::Name>) -> Result<Output> {
        let Some(name) = name else {
            return Ok(Output::Text(
                crate::features::body_parts::GROUP_NAMES
                    .iter()
                    .map(|g| g.to_string())
                    .collect(),
            ));
        };
        let m = self.stored(name)?;
        let parts = crate::BodyParts::resolve(m.skeleton());
        Ok(Output::Text(
            parts
                .groups()
                .map(|(g, joints)| {
                    let names: Vec<&str> = joints
                        .iter()
                        .map(|&j| m.skeleton().joint(j).name.as_str())
                        .collect();
                    format!("{g:<11} {}", names.join(" "))
                })
                .collect(),
        ))
    }

    fn import_files(&self, pattern: &str, name: Option<&q::Name>) -> Result<Output> {
        let paths = expand(pattern)?;
        if paths.is_empty() {
            return Err(Error::Request(format!("no file matches '{pattern}'")));
        }
        if name.is_some() && paths.len() > 1 {
            return Err(Error::Request(format!(
                "AS names one motion, but '{pattern}' matches {} files",
                paths.len()
            )));
        }
        let name = name.map(|n| n.text.as_str());
        let read = crate::formats::load_named(&paths, &Default::default(), name, false)?;
        let motions = read.motions;
        let mut lines: Vec<String> = read
            .warnings
            .iter()
            .map(|w| format!("warning: {w}"))
            .collect();
        let count = motions.len();
        // Every file read and every name checked before the first write (`mocapdb import`
        // streams instead, for imports larger than memory, staged so that it is all or nothing too).
        self.check_new(&motions)?;
        let batch = crate::database::IMPORT_BATCH_FRAMES;
        let motions = crate::database::import_order::for_import(
            motions,
            |m| m.frame_count() as u64,
            batch as u64,
        );
        let frames = self.import(motions, batch, |_| {})?;
        lines.push(format!("imported {count} motion(s), {frames} frames"));
        Ok(Output::Text(lines))
    }

    /// `EXPORT $n TO 'dir/'`: each match its own GLB (`<rank>-<motion>-<start>-<end>.glb`,
    /// the name's `/` as `_`); `TO 'x.glb'`: one file, an animation per match (all of one
    /// skeleton).
    fn export_set(&self, session: &Session, set: q::ResultSet, to: &str) -> Result<Output> {
        let r = session.get(set)?;
        if r.matches.is_empty() {
            return Err(Error::Request(format!(
                "result set {set} has no match to export"
            )));
        }
        let mut clips = Vec::with_capacity(r.matches.len());
        // Matches often share a motion: each is read once.
        let mut loaded: std::collections::HashMap<&str, Motion> = std::collections::HashMap::new();
        for m in &r.matches {
            if !loaded.contains_key(m.motion.as_str()) {
                let motion = self
                    .load(&m.motion)?
                    .ok_or_else(|| Error::Request(format!("{} vanished", m.motion)))?;
                loaded.insert(&m.motion, motion);
            }
            let motion = &loaded[m.motion.as_str()];
            let name = format!("{}_{}_{}", m.motion, m.range.start, m.range.end);
            clips.push(motion.slice(m.range, name.replace(['/', '\\'], "_"))?);
        }
        // 'dir/' (or an existing folder): a BVH per match; 'dir/*.glb' or 'dir/*.bvh' says
        // which format.
        let (folder, ext) = match to.rsplit_once("/*.") {
            Some((d, e)) if matches!(e.to_ascii_lowercase().as_str(), "bvh" | "glb") => {
                (Some(d.to_string()), e.to_ascii_lowercase())
            }
            _ if to.ends_with('/') || Path::new(to).is_dir() => {
                (Some(to.to_string()), "bvh".to_string())
            }
            _ => (None, String::new()),
        };
        if let Some(folder) = folder {
            let dir = Path::new(&folder);
            std::fs::create_dir_all(dir).map_err(|source| Error::Io {
                path: dir.to_path_buf(),
                source,
            })?;
            for c in &clips {
                let path = dir.join(format!("{}.{ext}", c.name()));
                if ext == "glb" {
                    crate::formats::write_glb(std::slice::from_ref(c), &path)?;
                } else {
                    crate::formats::write_bvh(c, &path)?;
                }
            }
            return Ok(Output::Text(vec![format!(
                "wrote {} {} file(s) into {folder} ({})",
                clips.len(),
                ext.to_ascii_uppercase(),
                listed(
                    &clips
                        .iter()
                        .map(|c| format!("{}.{ext}", c.name()))
                        .collect::<Vec<_>>()
                )
            )]));
        }
        let dir = Path::new(to);
        if !to.to_ascii_lowercase().ends_with(".glb") {
            return Err(Error::Request(format!(
                "cannot export result set {set} to '{to}': use a folder ('matches/', a BVH per match; 'matches/*.glb', a GLB per match) or a .glb file (an animation per match)"
            )));
        }
        crate::formats::write_glb(&clips, dir)?;
        Ok(Output::Text(vec![format!(
            "wrote {to} ({} animation(s))",
            clips.len()
        )]))
    }

    fn export(
        &self,
        session: &Session,
        clip: &q::Clip,
        features: Option<q::Space>,
        to: &str,
    ) -> Result<Output> {
        let (source, range) = self.clip(session, clip)?;
        let motion = match source {
            ClipSource::Stored(n) => self
                .load(&n)?
                .ok_or_else(|| Error::Request(format!("{n} vanished")))?,
            ClipSource::External(m) => *m,
        };
        let part = motion.slice(range, motion.name())?;
        let path = Path::new(to);
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        match (ext.as_deref(), features) {
            (Some("bvh"), None) => crate::formats::write_bvh(&part, path)?,
            (Some("glb"), None) => crate::formats::write_glb(std::slice::from_ref(&part), path)?,
            (Some("csv"), _) => write_table(&part, features, path, Table::Csv)?,
            (Some("json"), _) => write_table(&part, features, path, Table::Json)?,
            (Some("bvh" | "glb"), Some(_)) => {
                return Err(Error::Request("FEATURES export writes .csv files".into()));
            }
            _ => {
                return Err(Error::Request(format!(
                    "cannot export to '{to}': use a .bvh, .glb, .csv or .json file"
                )));
            }
        }
        Ok(Output::Text(vec![format!(
            "wrote {to} ({} frames{})",
            part.frame_count(),
            features.map_or(String::new(), |s| format!(", {} features", s.name()))
        )]))
    }
}

fn plan_name(p: Plan) -> &'static str {
    match p {
        Plan::Index => "index",
        _ => "sequential scan",
    }
}

fn weights(w: Option<&q::Weights>) -> WeightSpec {
    w.map_or_else(WeightSpec::default, |w| WeightSpec {
        only: w.only,
        entries: w
            .entries
            .iter()
            .map(|(n, v)| (n.text.clone(), *v as f32))
            .collect(),
    })
}

/// Attaches a query span to an error.
fn at(span: &q::Span, error: Error) -> Error {
    match error {
        e @ Error::At { .. } => e,
        e => Error::At {
            start: span.start,
            end: span.end,
            error: Box::new(e),
        },
    }
}

/// The files a path or a glob in its last component names, sorted.
fn expand(pattern: &str) -> Result<Vec<PathBuf>> {
    let path = Path::new(pattern);
    let file = path
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    if !file.contains(['*', '?']) {
        return Ok(vec![path.to_path_buf()]);
    }
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let entries = std::fs::read_dir(dir).map_err(|e| Error::Io {
        path: dir.to_path_buf(),
        source: e,
    })?;
    let mut out: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file())
        .filter(|p| {
            p.file_name()
                .is_some_and(|f| crate::model::glob::matches(&file, &f.to_string_lossy()))
        })
        .collect();
    out.sort();
    Ok(out)
}

/// Table formats of `EXPORT`.
#[derive(Clone, Copy)]
enum Table {
    /// A header of column names, then one row per frame.
    Csv,
    /// `{"motion", "fps", "columns": [...], "frames": [[...], ...]}`, one array per frame.
    Json,
}

/// The channels exactly as stored, or with `features` the feature vectors matching compares,
/// as a table: column names and one row per frame.
fn write_table(m: &Motion, features: Option<q::Space>, path: &Path, format: Table) -> Result<()> {
    let (names, rows): (Vec<String>, Vec<Vec<f32>>) = match features {
        None => {
            let s = m.skeleton();
            (
                (0..s.channel_count()).map(|c| s.channel_name(c)).collect(),
                (0..m.frame_count())
                    .map(|t| (0..s.channel_count()).map(|c| m.value(t, c)).collect())
                    .collect(),
            )
        }
        Some(space) => {
            let f = crate::MotionFeatures::compute(m);
            let x = f.get(feature_space(space));
            (
                x.columns().iter().map(|c| c.name.clone()).collect(),
                (0..x.frame_count())
                    .map(|t| (0..x.columns().len()).map(|c| x.column(c)[t]).collect())
                    .collect(),
            )
        }
    };
    let text = match format {
        Table::Csv => {
            let mut text = names.join(",");
            text.push('\n');
            for r in &rows {
                let cells: Vec<String> = r.iter().map(f32::to_string).collect();
                text.push_str(&cells.join(","));
                text.push('\n');
            }
            text
        }
        Table::Json => serde_json::json!({
            "motion": m.name(),
            "fps": m.fps(),
            "columns": names,
            "frames": rows,
        })
        .to_string(),
    };
    std::fs::write(path, text).map_err(|e| Error::Io {
        path: path.to_path_buf(),
        source: e,
    })
}

/// A canonical body in words: whether it is complete (and how many stand-ins it has), and
/// every canonical joint with the rig joint it is at, six to a line.
fn body_lines(
    skeleton: &crate::model::skeleton::Skeleton,
    map: &crate::features::canonical::CanonicalMap,
) -> Vec<String> {
    use crate::features::canonical::{CANONICAL_JOINTS, Found};
    let missing = map.missing();
    let stand_ins = (0..CANONICAL_JOINTS.len())
        .filter(|&c| map.found(c).is_some_and(|(_, how)| how == Found::StandIn))
        .count();
    let mut out = vec![if missing.is_empty() {
        format!(
            "body: all 22 canonical joints ({stand_ins} stand-in(s)); ON body compares it with every other complete body"
        )
    } else {
        format!(
            "body: none; the skeleton lacks {} (ON body skips its motions)",
            missing.join(", ")
        )
    }];
    let cells: Vec<String> = CANONICAL_JOINTS
        .iter()
        .enumerate()
        .map(|(c, name)| match map.found(c) {
            Some((slot, Found::Name)) => format!("{name}={}", slot.describe(skeleton)),
            Some((slot, how)) => format!("{name}={} ({how})", slot.describe(skeleton)),
            None => format!("{name}=-"),
        })
        .collect();
    for chunk in cells.chunks(6) {
        out.push(format!("  {}", chunk.join(", ")));
    }
    out
}

/// The engine's feature space of a query-language space keyword.
fn feature_space(s: q::Space) -> FeatureSpace {
    match s {
        q::Space::Angles => FeatureSpace::Angles,
        q::Space::Rotations => FeatureSpace::Rotations,
        q::Space::Positions => FeatureSpace::Positions,
        q::Space::Body => FeatureSpace::Body,
    }
}

/// A `TAG`/`UNTAG` target as a name or glob, and which.
fn target(m: &q::MotionTarget) -> (&str, bool) {
    match m {
        q::MotionTarget::Name(n) => (&n.text, false),
        q::MotionTarget::Glob(g) => (g, true),
    }
}

fn at_target(m: &q::MotionTarget, e: Error) -> Error {
    match m {
        q::MotionTarget::Name(n) => at(&n.span, e),
        q::MotionTarget::Glob(_) => e,
    }
}

fn quoted_list(items: &[String]) -> String {
    items
        .iter()
        .map(|t| format!("'{t}'"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Up to 8 names, then how many more.
fn listed(names: &[String]) -> String {
    let shown: Vec<&str> = names.iter().take(8).map(String::as_str).collect();
    match names.len().saturating_sub(8) {
        0 => shown.join(", "),
        n => format!("{}, and {n} more", shown.join(", ")),
    }
}
