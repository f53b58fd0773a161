//! The syntax tree. Every name and clip carries its span for error messages; equality
//! compares the syntax only, never the spans, so a tree parsed from its own printed form
//! equals the original.

use crate::span::Span;

/// One statement.
#[derive(Debug, Clone, PartialEq)]
pub enum Statement {
    /// `MATCH clip clauses...`
    Match(Match),
    /// `EXPLAIN [ANALYZE] MATCH ...`
    Explain {
        /// `ANALYZE`: run the query and add the actual counts.
        analyze: bool,
        /// The query explained.
        query: Match,
    },
    /// `SHOW MOTIONS`
    ShowMotions,
    /// `SHOW SKELETONS`: each skeleton group with its motions, frame rates and canonical body.
    ShowSkeletons,
    /// `SHOW $n`: a result set again.
    ShowResult(ResultSet),
    /// `SHOW GROUPS [motion]`
    ShowGroups(Option<Name>),
    /// `DESCRIBE motion`
    Describe(Name),
    /// `IMPORT 'path/or/glob*.bvh' [AS name]`
    Import {
        /// A path or a glob.
        path: String,
        /// The motion's name (one file only).
        name: Option<Name>,
    },
    /// `EXPORT clip [FEATURES space] TO 'file'`
    Export {
        /// What to export.
        clip: Clip,
        /// Export the feature vectors of this space instead of the channels.
        features: Option<Space>,
        /// `.bvh`, `.csv` or `.json`.
        to: String,
    },
    /// `EXPORT $n TO 'dir/'` (each match its own GLB file) or `TO 'x.glb'` (one file, an
    /// animation per match).
    ExportSet {
        /// The result set.
        set: ResultSet,
        /// A folder (ending in `/`) or a `.glb` file.
        to: String,
    },
    /// `TAG motion 'a', 'b'` (or a quoted glob for the motion): adds tags.
    Tag {
        /// The motions.
        motion: MotionTarget,
        /// The tags.
        tags: Vec<String>,
    },
    /// `UNTAG motion ['a', ...]`: removes those tags, or every tag.
    Untag {
        /// The motions.
        motion: MotionTarget,
        /// The tags, or `None` for all.
        tags: Option<Vec<String>>,
    },
    /// `DELETE MOTION name`
    Delete(Name),
    /// `DELETE MOTION 'glob'`: every motion whose name the glob matches (`*`, `?`).
    DeleteMatching(String),
    /// `RENAME MOTION a TO b`
    Rename {
        /// The current name.
        from: Name,
        /// The new name.
        to: Name,
    },
    /// `MAP JOINT joint TO canonical FOR SKELETON OF motion`: corrects the canonical body of
    /// a skeleton.
    MapJoint {
        /// The skeleton's joint.
        joint: Name,
        /// The canonical joint it is (`left_shoulder`, ...).
        canonical: Name,
        /// A motion of the skeleton.
        motion: Name,
    },
    /// `EDIT clip SET op, ... [REPLICATE TO $n[...]] [STRENGTH BY SIMILARITY]`
    Edit(Edit),
    /// `HISTORY`: the edits that `UNDO` can revert.
    History,
    /// `UNDO`: revert the newest edit.
    Undo,
    /// `RENDER what [TO 'file'] [FRAMES k] [CHANNELS a, b]`
    Render(Render),
}

/// What a `RENDER` draws.
#[derive(Debug, Clone, PartialEq)]
pub enum RenderSource {
    /// A result set: the query beside its matches.
    Result(ResultSet),
    /// One clip.
    Clip(Clip),
    /// An edit's clips before and after (`EDIT n`; the newest if no number).
    Edit(Option<u64>),
}

/// A `RENDER` statement.
#[derive(Debug, Clone, PartialEq)]
pub struct Render {
    /// What to draw.
    pub what: RenderSource,
    /// `TO 'file.png' | 'file.svg'`.
    pub to: Option<String>,
    /// `FRAMES k`: figures per row.
    pub frames: Option<u64>,
    /// `CHANNELS ...`: groups or globs whose curves are plotted.
    pub channels: Option<Vec<Name>>,
}

/// An `EDIT` statement.
#[derive(Debug, Clone, PartialEq)]
pub struct Edit {
    /// The edited clip (a stored motion's range, or `$n[k]`).
    pub clip: Clip,
    /// The operations, applied in order.
    pub ops: Vec<EditOp>,
    /// `REPLICATE TO`.
    pub replicate: Option<Replicate>,
    /// `STRENGTH BY SIMILARITY`.
    pub by_similarity: bool,
}

/// `REPLICATE TO $n` or `$n[1, 3, 4]`.
#[derive(Debug, Clone)]
pub struct Replicate {
    /// The result set.
    pub set: ResultSet,
    /// 1-based match numbers, or every match if `None`.
    pub picks: Option<Vec<u64>>,
    /// Where it was written.
    pub span: Span,
}

/// One operation of an `EDIT`: `name(targets..., key = value, ...)`.
#[derive(Debug, Clone)]
pub struct EditOp {
    /// The operation and its parameters.
    pub kind: OpKind,
    /// Channels it changes: groups, joint globs or channel globs; empty for every channel.
    pub targets: Vec<Name>,
    /// Where it was written.
    pub span: Span,
}

impl PartialEq for Replicate {
    fn eq(&self, o: &Replicate) -> bool {
        self.set == o.set && self.picks == o.picks
    }
}

impl PartialEq for EditOp {
    fn eq(&self, o: &EditOp) -> bool {
        self.kind == o.kind && self.targets == o.targets
    }
}

/// `(x: y, ...)` pairs of a keyed parameter.
pub type Keys = Vec<(f64, f64)>;

/// A blend weight: a number or keys `(frame: weight, ...)`.
#[derive(Debug, Clone, PartialEq)]
pub enum BlendWeight {
    /// One weight for every frame.
    Constant(f64),
    /// A keyed weight curve.
    Keys(Keys),
}

/// The operations and their parameters.
#[derive(Debug, Clone, PartialEq)]
pub enum OpKind {
    /// `smooth(sigma = s)`
    Smooth(f64),
    /// `filter(median = w)`
    Median(u64),
    /// `filter(average = w)`
    Average(u64),
    /// `filter(lowpass = hz)`
    LowPass(f64),
    /// `waveshape(gain = g)`
    Gain(f64),
    /// `waveshape(cubic = a)`
    Cubic(f64),
    /// `waveshape(curve = (x: y, ...))`
    Curve(Keys),
    /// `displace(keys = (frame: offset, ...))`
    Displace(Keys),
    /// `timewarp(scale = s)`
    TimeScale(f64),
    /// `timewarp(keys = (old: new, ...))`
    TimeKeys(Keys),
    /// `blend(clip = c [, weight = w])`
    Blend {
        /// The blended clip.
        clip: Clip,
        /// Its weight (1 if absent).
        weight: Option<BlendWeight>,
    },
    /// `effort(bands = (g, ...) [, timing = t])`
    Effort {
        /// Gains per band, finest first.
        bands: Vec<f64>,
        /// Time scale.
        timing: Option<f64>,
    },
    /// `exaggerate(amount = a)`
    Exaggerate(f64),
}

/// A motion (or other) name: a bare word or a `"quoted identifier"`.
#[derive(Debug, Clone)]
pub struct Name {
    /// The name.
    pub text: String,
    /// Where it was written.
    pub span: Span,
}

impl PartialEq for Name {
    fn eq(&self, o: &Name) -> bool {
        self.text == o.text
    }
}

impl Name {
    /// A name with no source position.
    pub fn new(text: impl Into<String>) -> Name {
        Name {
            text: text.into(),
            span: Span::default(),
        }
    }
}

/// Where a clip's frames come from.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// A stored motion.
    Motion(Name),
    /// An external file (`'take.bvh'`).
    File(String),
    /// The `k`-th match (1-based) of a result set: `$2[1]`, `$last[3]`.
    Result(ResultSet, u64),
}

/// A `MATCH` result kept by the session: `$n` (1-based) or `$last`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ResultSet {
    /// `$n`
    Number(u64),
    /// `$last`
    Last,
}

/// A clip: a source and an optional half-open frame range `[start:end]`.
#[derive(Debug, Clone)]
pub struct Clip {
    /// Where its frames come from.
    pub source: Source,
    /// `[start:end]`, half-open; the whole motion if absent.
    pub range: Option<(u64, u64)>,
    /// Where it was written.
    pub span: Span,
}

impl PartialEq for Clip {
    fn eq(&self, o: &Clip) -> bool {
        self.source == o.source && self.range == o.range
    }
}

/// A feature space.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Space {
    /// The Euler channels.
    Angles,
    /// 6-D joint rotations.
    Rotations,
    /// Heading-aligned joint positions.
    Positions,
    /// The canonical body's joint positions, across skeletons and frame rates.
    Body,
}

impl Space {
    /// Every space, in the order error messages list them.
    pub const ALL: [Space; 4] = [
        Space::Angles,
        Space::Rotations,
        Space::Positions,
        Space::Body,
    ];

    /// The keyword.
    pub fn name(self) -> &'static str {
        match self {
            Space::Angles => "angles",
            Space::Rotations => "rotations",
            Space::Positions => "positions",
            Space::Body => "body",
        }
    }
}

/// A DTW or LCSS time window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Window {
    /// A radius in frames.
    Frames(u64),
    /// A percentage of the query length.
    Percent(f64),
}

/// `WITH euclid | dtw(window = w) | lcss(window = w, epsilon = e)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Measure {
    /// Euclidean distance.
    Euclid,
    /// DTW; the engine's default window if absent.
    Dtw(Option<Window>),
    /// LCSS: window and spatial threshold `epsilon`, each the engine's default if absent
    /// (`epsilon`: the space's `lcss_epsilon`).
    Lcss(Option<Window>, Option<f64>),
}

/// `WEIGHTS [ONLY] (target = value, ...)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Weights {
    /// `ONLY`: start from all zeros instead of the defaults.
    pub only: bool,
    /// Entries in order: a group, a joint glob or a channel glob, and its weight.
    pub entries: Vec<(Name, f64)>,
}

/// A negative clause.
#[derive(Debug, Clone, PartialEq)]
pub enum Exclude {
    /// `EXCLUDE <group|glob> WITHIN x`
    Area {
        /// The body area.
        area: Name,
        /// The score threshold.
        within: f64,
    },
    /// `EXCLUDE clip [WEIGHTS (...)] WITHIN x`
    Clip {
        /// The negative example.
        clip: Clip,
        /// Weights for comparing it.
        weights: Option<Weights>,
        /// The score threshold.
        within: f64,
    },
}

/// One entry of `IN` or `NOT IN`: a name, a quoted glob or a tag.
#[derive(Debug, Clone, PartialEq)]
pub enum Scope {
    /// A motion name.
    Name(Name),
    /// A glob over motion names (`'walk*'`).
    Glob(String),
    /// `TAG 'walk'`: the motions tagged so.
    Tag(String),
}

/// The motions a `TAG` or `UNTAG` statement changes.
#[derive(Debug, Clone, PartialEq)]
pub enum MotionTarget {
    /// One motion.
    Name(Name),
    /// Every motion whose name the glob matches.
    Glob(String),
}

/// `USING INDEX | USING SCAN`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Plan {
    /// The MBR index plan.
    Index,
    /// The sequential scan plan.
    Scan,
}

/// A `MATCH` query. Clauses after the clip come in any order, each at most once, except
/// `EXCLUDE`, which may repeat.
#[derive(Debug, Clone, PartialEq)]
pub struct Match {
    /// The query clip.
    pub clip: Clip,
    /// `ON space`
    pub space: Option<Space>,
    /// `WITH measure`
    pub measure: Option<Measure>,
    /// `WEIGHTS ...`
    pub weights: Option<Weights>,
    /// `EXCLUDE ...`, in order.
    pub excludes: Vec<Exclude>,
    /// `STRETCH k%`
    pub stretch: Option<f64>,
    /// `WITHIN x`
    pub within: Option<f64>,
    /// `WITHIN x CLOSE`: `x` is in units of the space's close score (the same in every space).
    pub within_close: bool,
    /// `IN a, 'b*', TAG 'walk'`
    pub scope: Option<Vec<Scope>>,
    /// `NOT IN a, 'b*', TAG 'walk'`
    pub not_in: Option<Vec<Scope>>,
    /// `IN OTHER MOTIONS`: every motion but the query clip's.
    pub other_motions: bool,
    /// `LIMIT k`
    pub limit: Option<u64>,
    /// `CLUSTER c`
    pub cluster: Option<u64>,
    /// `USING INDEX | SCAN`
    pub plan: Option<Plan>,
}

impl Match {
    /// A query with no clauses.
    pub fn new(clip: Clip) -> Match {
        Match {
            clip,
            space: None,
            measure: None,
            weights: None,
            excludes: Vec::new(),
            stretch: None,
            within: None,
            within_close: false,
            scope: None,
            not_in: None,
            other_motions: false,
            limit: None,
            cluster: None,
            plan: None,
        }
    }
}
