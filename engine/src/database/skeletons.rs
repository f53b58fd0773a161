//! Skeleton groups: the motions that share a skeleton, with the canonical body each maps to
//! (docs/design.md 9.11). `SHOW SKELETONS` lists them, `SHOW MOTIONS` and `DESCRIBE` say
//! which group a motion is in.
//!
//! A group is the motions whose `rotations` columns are the same list, so the same joints
//! with rotation channels: their family (docs/design.md 9.10) when the catalog summary names
//! one, else (records written before families) the joint names of the decoded record. Groups
//! are numbered from 1 in the order of their first motion's name, so the numbers are stable
//! while the set of skeletons is.

use crate::database::summary::Summary;
use crate::database::{MotionDb, bad, skeleton_of};
use crate::error::Result;
use crate::features::FeatureSpace;
use crate::model::skeleton::Skeleton;
use std::collections::HashMap;

/// One skeleton and the motions that have it.
#[derive(Debug, Clone, PartialEq)]
pub struct SkeletonGroup {
    /// Its number (from 1).
    pub number: usize,
    /// Its motions, in name order.
    pub motions: Vec<String>,
    /// The distinct frame rates of its motions, in frames per second, ascending.
    pub fps: Vec<f64>,
    /// The skeleton (of its first motion; the others share its joints).
    pub skeleton: Skeleton,
    /// Its canonical joints (with its `MAP JOINT` corrections).
    pub map: crate::features::canonical::CanonicalMap,
}

#[derive(Debug, Clone, PartialEq, Eq, Hash)]
enum Key {
    Family(u32),
    Joints(Vec<String>),
}

impl MotionDb {
    /// Every skeleton group of the database (see the module docs).
    ///
    /// ```
    /// use mocapdb::database::MotionDb;
    /// use mocapdb::synthetic;
    /// let db = MotionDb::in_memory().unwrap();
    /// let take = synthetic::generate(&synthetic::Config { seconds: 2.0, ..Default::default() });
    /// db.insert(&take.motion).unwrap();
    /// let groups = db.skeleton_groups().unwrap();
    /// assert_eq!(groups.len(), 1);
    /// assert!(groups[0].map.missing().is_empty());
    /// ```
    pub fn skeleton_groups(&self) -> Result<Vec<SkeletonGroup>> {
        let r = self.storage().begin_read();
        let maps = crate::database::maps_in(&r)?;
        let mut order: Vec<Key> = Vec::new();
        let mut groups: HashMap<Key, (Vec<String>, Vec<f64>, mocapdb_storage::RecordRef)> =
            HashMap::new();
        for e in r.entries()? {
            if e.name.starts_with('\0') {
                continue;
            }
            let summary = Summary::decode(&e.summary)
                .map_err(|m| bad(&e.name, format!("catalog summary: {m}")))?;
            let family = summary
                .as_ref()
                .and_then(|s| s.space(FeatureSpace::Rotations))
                .and_then(|s| s.family);
            let (key, frame_time) = match (family, &summary) {
                (Some(f), Some(s)) => (Key::Family(f), s.frame_time),
                _ => {
                    let d = self.decoded_one(&r, &e.name, e.record)?;
                    let names = d.1.joints.iter().map(|j| j.name.clone()).collect();
                    (Key::Joints(names), d.1.frame_time)
                }
            };
            let g = groups.entry(key.clone()).or_insert_with(|| {
                order.push(key);
                (Vec::new(), Vec::new(), e.record)
            });
            g.0.push(e.name);
            let fps = 1.0 / frame_time;
            if !g.1.iter().any(|&x: &f64| (x - fps).abs() < 1e-6 * fps) {
                g.1.push(fps);
            }
        }
        let mut out = Vec::with_capacity(order.len());
        for (i, key) in order.iter().enumerate() {
            let Some((motions, mut fps, record)) = groups.remove(key) else {
                continue;
            };
            let d = self.decoded_one(&r, &motions[0], record)?;
            let skeleton = skeleton_of(&motions[0], &d.1)?;
            fps.sort_by(f64::total_cmp);
            out.push(SkeletonGroup {
                number: i + 1,
                map: maps.map_of(&skeleton),
                motions,
                fps,
                skeleton,
            });
        }
        Ok(out)
    }
}

/// What a `MAP JOINT` did.
#[derive(Debug, Clone, PartialEq)]
pub struct Mapped {
    /// The motions of the skeleton whose `body` rows were derived again.
    pub motions: Vec<String>,
    /// The skeleton's canonical body now.
    pub map: crate::features::canonical::CanonicalMap,
    /// The skeleton.
    pub skeleton: Skeleton,
}

impl MotionDb {
    /// `MAP JOINT joint TO canonical FOR SKELETON OF motion`: puts canonical joint
    /// `canonical` at `joint` of `motion`'s skeleton, stores the correction in the database
    /// ([`crate::database::MAPS_RECORD`]) and derives the `body` rows of every motion of that
    /// skeleton again, all in one transaction. Imports and edits of the skeleton apply it
    /// from then on.
    pub fn map_joint(&self, motion: &str, joint: &str, canonical: &str) -> Result<Mapped> {
        use crate::database::{MAPS_RECORD, derive, maps_of, motion_index, write_motions};
        use crate::error::Error;
        use crate::features::body_parts::nearest;
        use crate::features::canonical::{CANONICAL_JOINTS, canonical_index, skeleton_key};
        let unknown = |kind, name: &str, among: Vec<String>| Error::UnknownName {
            kind,
            name: name.to_string(),
            suggestion: nearest(name, among),
        };
        let Some(m) = self.load(motion)? else {
            return Err(unknown("motion", motion, self.names().unwrap_or_default()));
        };
        let skeleton = m.skeleton().clone();
        if skeleton.find_joint(joint).is_none() {
            let names = skeleton.joints().iter().map(|j| j.name.clone()).collect();
            return Err(unknown("joint", joint, names));
        }
        if canonical_index(canonical).is_none() {
            let names = CANONICAL_JOINTS.iter().map(|c| c.to_string()).collect();
            return Err(unknown("canonical joint", canonical, names));
        }
        let key = skeleton_key(&skeleton);
        let group = self
            .skeleton_groups()?
            .into_iter()
            .find(|g| g.motions.iter().any(|n| n == motion))
            .map(|g| g.motions)
            .unwrap_or_else(|| vec![motion.to_string()]);
        let mut motions = Vec::with_capacity(group.len());
        for n in &group {
            if let Some(x) = self.load(n)?
                && skeleton_key(x.skeleton()) == key
            {
                motions.push(x);
            }
        }
        let config = self.config()?;
        let mut maps = self.skeleton_maps()?;
        maps.set(&skeleton, joint, canonical);
        let mut derived = derive(&motions, &config, &maps);
        let mut w = self.begin_write()?;
        // Another process may have mapped a joint since: keep its corrections too.
        let mut now = maps_of(w.get_record(MAPS_RECORD)?)?;
        now.set(&skeleton, joint, canonical);
        if now != maps {
            derived = derive(&motions, &config, &now);
            maps = now;
        }
        let data = serde_json::to_vec(&maps)
            .map_err(|e| Error::InvalidMotion(format!("cannot encode the skeleton maps: {e}")))?;
        let record = mocapdb_storage::Record {
            data,
            blobs: Vec::new(),
        };
        w.put_record(MAPS_RECORD, &record)?;
        for x in &motions {
            motion_index::delete(&mut w, x.name())?;
        }
        write_motions(&mut w, &motions, &derived, config.segment_frames)?;
        w.commit()?;
        Ok(Mapped {
            motions: motions.iter().map(|x| x.name().to_string()).collect(),
            map: maps.map_of(&skeleton),
            skeleton,
        })
    }
}
