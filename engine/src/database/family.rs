//! Families: the motions whose stored feature space has the same columns, with the projection
//! their R-tree keys are computed in (docs/design.md 9.10).
//!
//! A family is created the first time a batch of motions brings a new column list for a
//! stored space, in that batch's transaction, and never changes afterwards: its id is its
//! catalog record's name (`\0family/<id>`), and every key of its motions was computed with
//! its projection. `\0families` lists every family by space and a hash of its columns, so a
//! write finds a batch's families without reading them all. A query resolves its columns
//! once per family, not once per motion.
//!
//! Family record, binary, little-endian:
//!
//! ```text
//! magic "\0MFM" | version u32 (1) | id u32 | space: str | columns: count u32, each str | projection
//! ```
//!
//! (`str` is a `u32` byte length then UTF-8; the projection is [`Projection::encode`]'s.)

use crate::database::bad;
use crate::error::{Error, Result};
use crate::features::{FeatureMatrix, FeatureSpace};
use crate::matching::projection::{DIRECTIONS, Projection};
use crate::model::motion::Motion;
use mocapdb_storage::Record;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::sync::Arc;

/// Catalog name of the family directory.
pub const FAMILIES_RECORD: &str = "\0families";
const MAGIC: [u8; 4] = *b"\0MFM";

/// The catalog name of family `id`'s record.
pub fn family_record(id: u32) -> String {
    format!("\0family/{id}")
}

/// A family: a stored space's column list and the projection of its keys.
#[derive(Debug, Clone, PartialEq)]
pub struct Family {
    /// Its id (the R-tree keys' first dimension).
    pub id: u32,
    /// The feature space.
    pub space: FeatureSpace,
    /// The columns, in storage order.
    pub columns: Vec<String>,
    /// The projection of its keys.
    pub projection: Projection,
}

/// One entry of the family directory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct DirEntry {
    id: u32,
    space: String,
    /// FNV-1a of the column names, each followed by a newline.
    hash: u64,
}

/// FNV-1a over the column names (a directory key; the columns themselves are compared).
fn columns_hash<'a>(names: impl IntoIterator<Item = &'a str>) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for n in names {
        for &b in n.as_bytes().iter().chain(b"\n") {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

impl Family {
    /// The record's bytes.
    fn encode(&self) -> Vec<u8> {
        let mut v = Vec::new();
        v.extend_from_slice(&MAGIC);
        v.extend_from_slice(&1u32.to_le_bytes());
        v.extend_from_slice(&self.id.to_le_bytes());
        let str = |v: &mut Vec<u8>, s: &str| {
            v.extend_from_slice(&(s.len() as u32).to_le_bytes());
            v.extend_from_slice(s.as_bytes());
        };
        str(&mut v, self.space.name());
        v.extend_from_slice(&(self.columns.len() as u32).to_le_bytes());
        for c in &self.columns {
            str(&mut v, c);
        }
        v.extend_from_slice(&self.projection.encode());
        v
    }

    /// Decodes a family record, checking every length (a damaged record is an error naming
    /// what is wrong, never a panic or a huge allocation).
    pub(crate) fn decode(name: &str, bytes: &[u8]) -> Result<Family> {
        let fail = |what: String| bad(name, format!("family record: {what}"));
        let mut r = Bytes { bytes, at: 0 };
        if r.take(4).map_err(&fail)? != MAGIC {
            return Err(fail("bad magic".into()));
        }
        let version = r.u32().map_err(&fail)?;
        if version != 1 {
            return Err(fail(format!("version {version} is not 1")));
        }
        let id = r.u32().map_err(&fail)?;
        let space_name = r.string().map_err(&fail)?;
        let space = FeatureSpace::parse(&space_name)
            .ok_or_else(|| fail(format!("unknown space '{space_name}'")))?;
        let count = r.u32().map_err(&fail)? as usize;
        if count.saturating_mul(4) > bytes.len() - r.at {
            return Err(fail(format!("{count} columns in {} bytes", bytes.len())));
        }
        let columns = (0..count)
            .map(|_| r.string())
            .collect::<std::result::Result<Vec<_>, _>>()
            .map_err(&fail)?;
        let (projection, used) = Projection::decode(&bytes[r.at..]).map_err(&fail)?;
        if r.at + used != bytes.len() {
            return Err(fail("bytes past the projection".into()));
        }
        if projection.width() > columns.len() {
            return Err(fail(
                "the projection reads a column past the family's".into(),
            ));
        }
        Ok(Family {
            id,
            space,
            columns,
            projection,
        })
    }
}

/// Bounds-checked little-endian input.
struct Bytes<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Bytes<'a> {
    fn take(&mut self, n: usize) -> std::result::Result<&'a [u8], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let end = end.ok_or_else(|| format!("truncated at byte {}", self.at))?;
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }

    fn u32(&mut self) -> std::result::Result<u32, String> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().unwrap_or([0; 4]),
        ))
    }

    fn string(&mut self) -> std::result::Result<String, String> {
        let n = self.u32()? as usize;
        let at = self.at;
        String::from_utf8(self.take(n)?.to_vec())
            .map_err(|_| format!("byte {at}: a name is not UTF-8"))
    }
}

/// The directory's entries.
fn directory(w: &mocapdb_storage::WriteTxn) -> Result<Vec<DirEntry>> {
    let Some(rec) = w.get_record(FAMILIES_RECORD)? else {
        return Ok(Vec::new());
    };
    serde_json::from_slice(&rec.data).map_err(|e| {
        bad(
            FAMILIES_RECORD,
            format!("family directory does not decode: {e}"),
        )
    })
}

/// Family `id` as of `w` (written by an earlier commit or by `w`).
fn family_in(w: &mocapdb_storage::WriteTxn, id: u32) -> Result<Family> {
    let name = family_record(id);
    let rec = w
        .get_record(&name)?
        .ok_or_else(|| bad(&name, "the family directory names a missing family".into()))?;
    Family::decode(&name, &rec.data)
}

/// The groups of [`DIRECTIONS`] as column indices of `matrix` (a feature space of `motion`):
/// each group's joints (arms without their hands), velocity columns left out.
pub fn direction_groups(motion: &Motion, matrix: &FeatureMatrix) -> Vec<Vec<usize>> {
    if matrix.space() == FeatureSpace::Body {
        return DIRECTIONS
            .iter()
            .map(|&(group, _)| crate::features::body_space::group_columns(matrix, group))
            .collect();
    }
    let parts = crate::BodyParts::resolve(motion.skeleton());
    DIRECTIONS
        .iter()
        .map(|&(group, _)| {
            let joints = parts.group(group).unwrap_or(&[]);
            let hand = match group {
                "left_arm" => parts.group("left_hand").unwrap_or(&[]),
                "right_arm" => parts.group("right_hand").unwrap_or(&[]),
                _ => &[],
            };
            matrix
                .columns()
                .iter()
                .enumerate()
                .filter(|(_, c)| {
                    !c.velocity && joints.contains(&c.joint) && !hand.contains(&c.joint)
                })
                .map(|(i, _)| i)
                .collect()
        })
        .collect()
}

/// For each motion of a batch and each space it stores, the family its columns belong to:
/// found in the directory, or created in `w` with a projection fitted on the batch's motions
/// of those columns. `matrices[i]` holds motion `i`'s stored spaces.
pub(crate) fn assign(
    w: &mut mocapdb_storage::WriteTxn,
    motions: &[Motion],
    matrices: &[Vec<&FeatureMatrix>],
) -> Result<Vec<Vec<Arc<Family>>>> {
    let mut dir = directory(w)?;
    let mut known: HashMap<u32, Arc<Family>> = HashMap::new();
    let mut out = Vec::with_capacity(motions.len());
    let mut dir_changed = false;
    for (i, spaces) in matrices.iter().enumerate() {
        let mut mine = Vec::with_capacity(spaces.len());
        for m in spaces {
            let names: Vec<&str> = m.columns().iter().map(|c| c.name.as_str()).collect();
            let hash = columns_hash(names.iter().copied());
            let space = m.space();
            let mut found = None;
            for e in dir
                .iter()
                .filter(|e| e.hash == hash && e.space == space.name())
            {
                let f = match known.get(&e.id) {
                    Some(f) => f.clone(),
                    None => {
                        let f = Arc::new(family_in(w, e.id)?);
                        known.insert(e.id, f.clone());
                        f
                    }
                };
                if f.columns
                    .iter()
                    .map(String::as_str)
                    .eq(names.iter().copied())
                {
                    found = Some(f);
                    break;
                }
            }
            let f = match found {
                Some(f) => f,
                None => {
                    let id = dir.iter().map(|e| e.id + 1).max().unwrap_or(0);
                    let samples: Vec<&FeatureMatrix> = matrices
                        .iter()
                        .flat_map(|s| s.iter().copied())
                        .filter(|x| x.space() == space && same_columns(x, m))
                        .collect();
                    let f = Arc::new(Family {
                        id,
                        space,
                        columns: names.iter().map(|s| s.to_string()).collect(),
                        projection: Projection::fit(&direction_groups(&motions[i], m), &samples),
                    });
                    let record = Record {
                        data: f.encode(),
                        blobs: Vec::new(),
                    };
                    w.put_record(&family_record(id), &record)?;
                    dir.push(DirEntry {
                        id,
                        space: space.name().to_string(),
                        hash,
                    });
                    dir_changed = true;
                    known.insert(id, f.clone());
                    f
                }
            };
            mine.push(f);
        }
        out.push(mine);
    }
    if dir_changed {
        let data = serde_json::to_vec(&dir).map_err(|e| {
            Error::InvalidMotion(format!("cannot encode the family directory: {e}"))
        })?;
        w.put_record(
            FAMILIES_RECORD,
            &Record {
                data,
                blobs: Vec::new(),
            },
        )?;
    }
    Ok(out)
}

fn same_columns(a: &FeatureMatrix, b: &FeatureMatrix) -> bool {
    a.columns().len() == b.columns().len()
        && a.columns()
            .iter()
            .zip(b.columns())
            .all(|(x, y)| x.name == y.name)
}

/// Families read so far, by id: a family never changes once written, so the cache needs no
/// invalidation within a file.
#[derive(Debug, Clone, Default)]
pub(crate) struct FamilyCache(Arc<std::sync::Mutex<HashMap<u32, Arc<Family>>>>);

impl FamilyCache {
    /// Family `id` of snapshot `r`.
    pub(crate) fn get(&self, r: &mocapdb_storage::ReadTxn, id: u32) -> Result<Arc<Family>> {
        let lock = || self.0.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(f) = lock().get(&id) {
            return Ok(f.clone());
        }
        let name = family_record(id);
        let rec = r
            .get_record(&name)?
            .ok_or_else(|| bad(&name, "a motion names a missing family".into()))?;
        let f = Arc::new(Family::decode(&name, &rec.data)?);
        lock().insert(id, f.clone());
        Ok(f)
    }
}
