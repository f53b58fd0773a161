//! Motions stored in a mocapdb database file.
//!
//! Each motion is one catalog record of the storage crate. Its data is a JSON document
//! (format version, frame time, frame count, the skeleton, the body frame and the stored
//! feature columns), and it owns one `f32` blob per channel (channel-major, as in
//! [`Motion`]) plus one blob per stored feature space (`rotations`, `positions`;
//! `angles` are the channels themselves). Features are derived once at import and stored with
//! the motion. An import, delete or rename is one transaction: after a crash it happened
//! entirely or not at all.
//!
//! ```
//! use mocapdb::{database::MotionDb, synthetic};
//! let db = MotionDb::in_memory().unwrap();
//! let take = synthetic::generate(&synthetic::Config { seconds: 2.0, ..Default::default() });
//! db.insert(&take.motion).unwrap();
//! let back = db.load("synthetic").unwrap().unwrap();
//! assert_eq!(back, take.motion);
//! ```

use crate::error::{Error, Result};
use crate::features::{BodyFrame, FeatureColumn, FeatureMatrix, FeatureSpace, MotionFeatures};
use crate::motion::Motion;
use crate::skeleton::{ChannelKind, Joint, Skeleton};
use mocapdb_storage::{Database, MemBackend, Record};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Version of the motion record layout written by this build.
pub const RECORD_VERSION: u32 = 1;

#[derive(Serialize, Deserialize)]
struct StoredJoint {
    name: String,
    parent: Option<usize>,
    offset: [f64; 3],
    channels: Vec<String>,
    end_site: Option<[f64; 3]>,
}

#[derive(Serialize, Deserialize)]
struct StoredColumn {
    name: String,
    joint: usize,
    rotation: bool,
    velocity: bool,
}

#[derive(Serialize, Deserialize)]
struct StoredFeatures {
    space: String,
    columns: Vec<StoredColumn>,
    /// Index into the record's blobs.
    blob: usize,
}

#[derive(Serialize, Deserialize)]
struct StoredMotion {
    version: u32,
    frame_time: f64,
    frames: usize,
    joints: Vec<StoredJoint>,
    pelvis: usize,
    across: Option<(usize, usize)>,
    floor: f64,
    height: f64,
    features: Vec<StoredFeatures>,
}

/// A database of motions.
#[derive(Debug, Clone)]
pub struct MotionDb {
    db: Database,
}

impl MotionDb {
    /// Creates a new database file.
    pub fn create(path: &Path) -> Result<MotionDb> {
        Ok(MotionDb {
            db: Database::create(path)?,
        })
    }

    /// Opens an existing database file.
    pub fn open(path: &Path) -> Result<MotionDb> {
        Ok(MotionDb {
            db: Database::open(path)?,
        })
    }

    /// Opens a database file, creating it if it does not exist.
    pub fn open_or_create(path: &Path) -> Result<MotionDb> {
        Ok(MotionDb {
            db: Database::open_or_create(path)?,
        })
    }

    /// A database in memory (tests, demos).
    pub fn in_memory() -> Result<MotionDb> {
        Ok(MotionDb {
            db: Database::create_with(Box::new(MemBackend::new()))?,
        })
    }

    /// Wraps an open storage database.
    pub fn from_storage(db: Database) -> MotionDb {
        MotionDb { db }
    }

    /// The underlying storage database (for checks and statistics).
    pub fn storage(&self) -> &Database {
        &self.db
    }

    /// Stores a motion under its name, with its derived features, in one transaction.
    pub fn insert(&self, motion: &Motion) -> Result<()> {
        let features = MotionFeatures::compute(motion);
        let mut w = self.db.begin_write()?;
        if w.get_record(motion.name())?.is_some() {
            return Err(Error::MotionExists(motion.name().to_string()));
        }
        let s = motion.skeleton();
        let mut blobs = Vec::with_capacity(s.channel_count() + 2);
        for c in 0..s.channel_count() {
            blobs.push(w.write_f32_blob(motion.curve(c))?);
        }
        let mut stored_features = Vec::new();
        for space in [FeatureSpace::Rotations, FeatureSpace::Positions] {
            let m = features.get(space);
            stored_features.push(StoredFeatures {
                space: space.name().to_string(),
                columns: m
                    .columns()
                    .iter()
                    .map(|c| StoredColumn {
                        name: c.name.clone(),
                        joint: c.joint,
                        rotation: c.rotation,
                        velocity: c.velocity,
                    })
                    .collect(),
                blob: blobs.len(),
            });
            blobs.push(w.write_f32_blob(m.data())?);
        }
        let body = &features.body;
        let doc = StoredMotion {
            version: RECORD_VERSION,
            frame_time: motion.frame_time(),
            frames: motion.frame_count(),
            joints: s
                .joints()
                .iter()
                .map(|j| StoredJoint {
                    name: j.name.clone(),
                    parent: j.parent,
                    offset: j.offset,
                    channels: j
                        .channels
                        .iter()
                        .map(|c| c.bvh_name().to_string())
                        .collect(),
                    end_site: j.end_site,
                })
                .collect(),
            pelvis: body.pelvis,
            across: body.across,
            floor: body.floor,
            height: body.height,
            features: stored_features,
        };
        let data = serde_json::to_vec(&doc)
            .map_err(|e| Error::InvalidMotion(format!("cannot encode '{}': {e}", motion.name())))?;
        w.insert_record(motion.name(), &Record { data, blobs })?;
        w.commit()?;
        Ok(())
    }

    /// Every motion name, sorted.
    pub fn names(&self) -> Result<Vec<String>> {
        Ok(self.db.begin_read().record_names()?)
    }

    /// Deletes a motion and everything it owns.
    pub fn delete(&self, name: &str) -> Result<()> {
        let mut w = self.db.begin_write()?;
        w.delete_record(name).map_err(|e| not_found(e, name))?;
        w.commit()?;
        Ok(())
    }

    /// Renames a motion.
    pub fn rename(&self, from: &str, to: &str) -> Result<()> {
        let mut w = self.db.begin_write()?;
        w.rename_record(from, to).map_err(|e| match e {
            mocapdb_storage::Error::NameExists(n) => Error::MotionExists(n),
            e => not_found(e, from),
        })?;
        w.commit()?;
        Ok(())
    }

    fn record(
        &self,
        name: &str,
    ) -> Result<Option<(mocapdb_storage::ReadTxn, Record, StoredMotion)>> {
        let r = self.db.begin_read();
        let Some(rec) = r.get_record(name)? else {
            return Ok(None);
        };
        let doc: StoredMotion = serde_json::from_slice(&rec.data)
            .map_err(|e| bad(name, format!("record does not decode: {e}")))?;
        if doc.version > RECORD_VERSION {
            return Err(bad(
                name,
                format!(
                    "record version {} is newer than this build ({RECORD_VERSION})",
                    doc.version
                ),
            ));
        }
        Ok(Some((r, rec, doc)))
    }

    /// Loads a motion, or `None` if there is none by that name.
    pub fn load(&self, name: &str) -> Result<Option<Motion>> {
        let Some((r, rec, doc)) = self.record(name)? else {
            return Ok(None);
        };
        Ok(Some(motion_of(name, &r, &rec, &doc)?))
    }

    /// Loads a motion's stored features (the `angles` space is rebuilt from its channels).
    pub fn load_features(&self, name: &str) -> Result<Option<MotionFeatures>> {
        Ok(self.load_both(name)?.map(|(_, f)| f))
    }

    /// A motion and its features, from one read of its record.
    fn load_both(&self, name: &str) -> Result<Option<(Motion, MotionFeatures)>> {
        let Some((r, rec, doc)) = self.record(name)? else {
            return Ok(None);
        };
        let motion = motion_of(name, &r, &rec, &doc)?;
        let features = features_of(name, &r, &rec, &doc, &motion)?;
        Ok(Some((motion, features)))
    }
}

/// The motion a decoded record describes, with its curves read from their blobs.
fn motion_of(
    name: &str,
    r: &mocapdb_storage::ReadTxn,
    rec: &Record,
    doc: &StoredMotion,
) -> Result<Motion> {
    let joints = doc
        .joints
        .iter()
        .map(|j| {
            let channels = j
                .channels
                .iter()
                .map(|c| {
                    ChannelKind::from_bvh_name(c)
                        .ok_or_else(|| bad(name, format!("unknown channel '{c}'")))
                })
                .collect::<Result<Vec<_>>>()?;
            Ok(Joint {
                name: j.name.clone(),
                parent: j.parent,
                offset: j.offset,
                channels,
                end_site: j.end_site,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let skeleton = Skeleton::new(joints)?;
    let channels = skeleton.channel_count();
    if rec.blobs.len() < channels {
        return Err(bad(
            name,
            format!("{} curve blobs for {channels} channels", rec.blobs.len()),
        ));
    }
    let mut curves = Vec::with_capacity(channels * doc.frames);
    for &b in &rec.blobs[..channels] {
        let curve = r.blob_f32(b)?;
        if curve.len() != doc.frames {
            return Err(bad(
                name,
                format!(
                    "a curve of {} frames in a motion of {}",
                    curve.len(),
                    doc.frames
                ),
            ));
        }
        curves.extend_from_slice(curve);
    }
    Motion::new(name, skeleton, doc.frame_time, doc.frames, curves)
}

/// The stored features of a decoded record (`angles` rebuilt from `motion`'s channels).
fn features_of(
    name: &str,
    r: &mocapdb_storage::ReadTxn,
    rec: &Record,
    doc: &StoredMotion,
    motion: &Motion,
) -> Result<MotionFeatures> {
    let mut spaces = Vec::new();
    for f in &doc.features {
        let space = FeatureSpace::parse(&f.space)
            .ok_or_else(|| bad(name, format!("unknown feature space '{}'", f.space)))?;
        let blob = *rec
            .blobs
            .get(f.blob)
            .ok_or_else(|| bad(name, "missing feature blob".into()))?;
        let data = r.blob_f32(blob)?.to_vec();
        let columns = f
            .columns
            .iter()
            .map(|c| FeatureColumn {
                name: c.name.clone(),
                joint: c.joint,
                rotation: c.rotation,
                velocity: c.velocity,
            })
            .collect();
        let m = FeatureMatrix::from_parts(space, columns, doc.frames, data).ok_or_else(|| {
            bad(
                name,
                format!("{} features do not fill their columns", f.space),
            )
        })?;
        spaces.push(m);
    }
    let take = |s: FeatureSpace, v: &mut Vec<FeatureMatrix>| {
        v.iter().position(|m| m.space() == s).map(|i| v.remove(i))
    };
    let (Some(rotations), Some(positions)) = (
        take(FeatureSpace::Rotations, &mut spaces),
        take(FeatureSpace::Positions, &mut spaces),
    ) else {
        return Err(bad(name, "stored features are incomplete".into()));
    };
    let angles = MotionFeatures::compute_angles(motion);
    let body = BodyFrame {
        pelvis: doc.pelvis,
        across: doc.across,
        floor: doc.floor,
        height: doc.height,
    };
    Ok(MotionFeatures {
        body,
        angles,
        rotations,
        positions,
    })
}

fn bad(name: &str, message: String) -> Error {
    Error::BadRecord {
        motion: name.to_string(),
        message,
    }
}

fn not_found(e: mocapdb_storage::Error, name: &str) -> Error {
    match e {
        mocapdb_storage::Error::NotFound(_) => Error::UnknownName {
            kind: "motion",
            name: name.to_string(),
            suggestion: None,
        },
        e => Error::Storage(e),
    }
}

/// One match of a database search.
#[derive(Debug, Clone, PartialEq)]
pub struct Found {
    /// Motion name.
    pub motion: String,
    /// Half-open frame range `[start, end)`.
    pub range: crate::motion::FrameRange,
    /// The measure's distance.
    pub distance: f64,
    /// The score (see [`crate::matching`]).
    pub score: f64,
}

/// The answer of [`MotionDb::search`].
#[derive(Debug, Clone, PartialEq)]
pub struct SearchResult {
    /// The matches, best first.
    pub matches: Vec<Found>,
    /// What the scan did.
    pub stats: crate::matching::Stats,
    /// Motions skipped because they lack a column the query weights.
    pub skipped: usize,
}

impl MotionDb {
    /// The exact top-k of `spec` for frames `range` of motion `name`, in feature space `space`
    /// with `weights`, over every motion of the database (the sequential scan plan).
    pub fn search(
        &self,
        name: &str,
        range: crate::motion::FrameRange,
        space: FeatureSpace,
        weights: &crate::matching::prepare::WeightSpec,
        spec: &crate::matching::Spec,
    ) -> Result<SearchResult> {
        use crate::matching::prepare::{query, resolve_weights, select, series};
        use crate::matching::{Target, scan::scan_top_k};
        let (motion, features) = self.load_both(name)?.ok_or_else(|| Error::UnknownName {
            kind: "motion",
            name: name.to_string(),
            suggestion: crate::body_parts::nearest(name, self.names().unwrap_or_default()),
        })?;
        let matrix = features.get(space);
        let sel = select(matrix, &resolve_weights(&motion, matrix, weights)?)?;
        let q = query(matrix, range, &sel)?;
        let mut owned = Vec::new();
        let mut skipped = 0;
        for other in self.names()? {
            let s = if other == name {
                series(features.get(space), &sel)
            } else {
                let f = self
                    .load_features(&other)?
                    .ok_or_else(|| bad(&other, "features missing".into()))?;
                series(f.get(space), &sel)
            };
            match s {
                Some(s) => owned.push((other, s)),
                None => skipped += 1,
            }
        }
        let targets: Vec<Target<'_>> = owned
            .iter()
            .map(|(n, s)| Target {
                name: n,
                series: s,
                exclude: (n == name).then_some(range),
            })
            .collect();
        let (found, stats) = scan_top_k(&q, &targets, spec);
        let matches = found
            .into_iter()
            .map(|m| Found {
                motion: owned[m.target].0.clone(),
                range: crate::motion::FrameRange {
                    start: m.start,
                    end: m.start + m.len,
                },
                distance: m.distance,
                score: m.score,
            })
            .collect();
        Ok(SearchResult {
            matches,
            stats,
            skipped,
        })
    }
}
