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
use crate::features::canonical::CanonicalMap;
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
    /// Its canonical joints.
    pub map: CanonicalMap,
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
                map: CanonicalMap::resolve(&skeleton),
                motions,
                fps,
                skeleton,
            });
        }
        Ok(out)
    }
}
