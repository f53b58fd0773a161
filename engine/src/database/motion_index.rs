//! The motion index in the storage R-tree: one entry per superblock of every visible motion's
//! keyed spaces, kept in step with the catalog in the transaction that changes it
//! (docs/design.md 9.10).
//!
//! An entry's box is the superblock's key ([`crate::matching::index_keys`]); its payload
//! names the record and the superblock:
//!
//! ```text
//! bytes 0..8   the record's blob (little-endian): the same in every snapshot until the
//!              record is rewritten, whatever its name
//! bytes 8..12  the superblock
//! byte  12     the space (1 rotations, 2 positions)
//! bytes 13..16 zero
//! ```
//!
//! The rule: the tree holds the keys of exactly the records whose name is a motion's (not a
//! `\0` internal name such as an edit's saved original). Inserting a motion adds its keys,
//! deleting one removes them, and a rename adds or removes them when it crosses between a
//! motion name and an internal one. The keys themselves are stored with the record (a blob
//! per keyed space), so a removal deletes exactly the boxes that went in. `mocapdb check`
//! verifies the rule entry by entry.

use crate::database::record::StoredMotion;
use crate::database::{bad, document};
use crate::error::Result;
use crate::features::FeatureSpace;
use crate::matching::index_keys::key_dims;
use crate::matching::projection::DIRECTIONS;
use mocapdb_storage::{Payload, Record, Rect, WriteTxn};

/// One motion's R-tree entries: a box and its payload per superblock of each keyed space.
pub(crate) type Entries = Vec<(Rect, Payload)>;

/// Projected dimensions of every family: the R-tree's boxes have [`key_dims`] of them.
pub fn projected_dims() -> usize {
    DIRECTIONS.iter().map(|d| d.1).sum()
}

/// Dimensions of the motion index's boxes.
pub fn tree_dims() -> usize {
    key_dims(projected_dims())
}

/// The space's byte in a payload.
pub(crate) fn space_byte(s: FeatureSpace) -> u8 {
    match s {
        FeatureSpace::Angles => 0,
        FeatureSpace::Rotations => 1,
        FeatureSpace::Positions => 2,
        FeatureSpace::Body => 3,
    }
}

/// The payload of superblock `h` of the record in blob `record`, space `space`.
pub(crate) fn payload(record: u64, h: u32, space: FeatureSpace) -> Payload {
    let mut p = [0u8; 16];
    p[..8].copy_from_slice(&record.to_le_bytes());
    p[8..12].copy_from_slice(&h.to_le_bytes());
    p[12] = space_byte(space);
    p
}

/// A payload's record blob, superblock and space byte.
pub(crate) fn payload_parts(p: &Payload) -> (u64, u32, u8) {
    let record = u64::from_le_bytes(p[..8].try_into().unwrap_or([0; 8]));
    let h = u32::from_le_bytes(p[8..12].try_into().unwrap_or([0; 4]));
    (record, h, p[12])
}

/// The R-tree entries of the keys in `keys` (every superblock's, one after another).
pub(crate) fn entries(
    name: &str,
    record: u64,
    space: FeatureSpace,
    keys: &[f32],
) -> Result<Entries> {
    let per = 2 * tree_dims();
    if !keys.len().is_multiple_of(per) {
        return Err(bad(
            name,
            format!("{space} keys do not fill whole superblocks"),
        ));
    }
    keys.chunks_exact(per)
        .enumerate()
        .map(|(h, k)| {
            let rect = Rect::from_interleaved(k.to_vec())
                .map_err(|_| bad(name, format!("{space} key {h} is not a box")))?;
            Ok((rect, payload(record, h as u32, space)))
        })
        .collect()
}

/// The R-tree entries of every keyed space of the record `rec` (in blob `record`), read
/// from its key blobs in `w`.
fn record_entries(
    w: &WriteTxn,
    name: &str,
    record: u64,
    rec: &Record,
    doc: &StoredMotion,
) -> Result<Entries> {
    let mut out = Vec::new();
    for f in &doc.features {
        let Some(k) = &f.keys else { continue };
        let space = FeatureSpace::parse(&f.space)
            .ok_or_else(|| bad(name, format!("unknown feature space '{}'", f.space)))?;
        let blob = *rec
            .blobs
            .get(k.blob)
            .ok_or_else(|| bad(name, "missing keys blob".into()))?;
        let bytes = w.blob(blob)?;
        let keys: Vec<f32> = bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes(b.try_into().unwrap_or([0; 4])))
            .collect();
        out.extend(entries(name, record, space, &keys)?);
    }
    Ok(out)
}

/// Adds or removes the R-tree entries of the record now named `name` in `w`.
fn apply(w: &mut WriteTxn, name: &str, insert: bool) -> Result<()> {
    let Some(blob) = w.record_blob(name)? else {
        return Ok(());
    };
    let rec = w
        .get_record(name)?
        .ok_or_else(|| bad(name, "record vanished".into()))?;
    let doc = document(name, &rec.data)?;
    let found = record_entries(w, name, blob, &rec, &doc)?;
    if insert {
        w.rtree_insert_many(found)?;
    } else {
        for (r, p) in found {
            if !w.rtree_delete(&r, &p)? {
                return Err(bad(name, "an index key is missing from the R-tree".into()));
            }
        }
    }
    Ok(())
}

/// True if `name` is a motion's (its keys belong in the tree), not an internal record's.
pub(crate) fn visible(name: &str) -> bool {
    !name.starts_with('\0')
}

/// Deletes the record `name`, its keys leaving the tree with it.
pub(crate) fn delete(w: &mut WriteTxn, name: &str) -> Result<Record> {
    if visible(name) {
        apply(w, name, false)?;
    }
    Ok(w.delete_record(name)?)
}

/// Renames a record, its keys entering or leaving the tree when the rename crosses between a
/// motion name and an internal one.
pub(crate) fn rename(w: &mut WriteTxn, from: &str, to: &str) -> Result<()> {
    if visible(from) && !visible(to) {
        apply(w, from, false)?;
    }
    w.rename_record(from, to)?;
    if !visible(from) && visible(to) {
        apply(w, to, true)?;
    }
    Ok(())
}

/// Rebuilds the R-tree from every motion's keys by bulk load, in one transaction; returns
/// its entries. Compaction runs it on its copy, whose blobs all moved (the copy rewrote the
/// summaries, and the payloads name the new records). It is also how a database written
/// before summaries and keys gets them: a motion without a summary gets one, and a record
/// without keys for a space it stores with MBRs gets its family and keys, computed from its
/// stored features, and is rewritten.
///
/// `w` is a write transaction of `db` to do it in (compaction's last, uncommitted batch);
/// it is committed here.
pub(crate) fn rebuild(db: &crate::database::MotionDb, mut w: WriteTxn) -> Result<u64> {
    let m = db.config()?.segment_frames;
    let entries: Vec<_> = w
        .entries()?
        .into_iter()
        .filter(|e| visible(&e.name))
        .collect();
    let mut all = Vec::new();
    let mut unkeyed = Vec::new();
    for e in &entries {
        let rec = w
            .get_record(&e.name)?
            .ok_or_else(|| bad(&e.name, "record vanished".into()))?;
        let doc = document(&e.name, &rec.data)?;
        if doc
            .features
            .iter()
            .any(|f| f.keys.is_none() && f.mbrs.is_some())
        {
            unkeyed.push(e.name.clone());
            continue;
        }
        let summary = crate::database::summary_of(&e.name, &rec, &doc)?.encode();
        if summary != e.summary {
            w.set_summary(&e.name, &summary)?;
        }
        all.extend(record_entries(&w, &e.name, e.record.blob, &rec, &doc)?);
    }
    if !unkeyed.is_empty() {
        // Records written before keys: read from a committed snapshot, rewritten with keys.
        w.commit()?;
        let r = db.storage().begin_read();
        w = db.begin_write()?;
        for name in &unkeyed {
            all.extend(add_keys_to(&mut w, &r, name, m)?);
        }
    }
    let count = all.len() as u64;
    w.rtree_bulk_load(all)?;
    crate::database::sources::rebuild(&mut w)?;
    w.commit()?;
    Ok(count)
}

/// Rewrites motion `name`'s record with the keys it lacks, and its summary; returns its
/// R-tree entries.
fn add_keys_to(
    w: &mut WriteTxn,
    r: &mocapdb_storage::ReadTxn,
    name: &str,
    m: usize,
) -> Result<Entries> {
    let Some((rec, mut doc)) = crate::database::record_in(r, name)? else {
        return Ok(Vec::new());
    };
    let rec = add_keys(w, r, name, rec, &mut doc, m)?;
    let data = crate::database::record::encode(&doc)
        .ok_or_else(|| bad(name, "the record does not encode".into()))?;
    let rec = Record {
        data,
        blobs: rec.blobs,
    };
    let summary = crate::database::summary_of(name, &rec, &doc)?;
    let at = w.put_record_with(name, &rec, &summary.encode())?;
    record_entries(w, name, at.blob, &rec, &doc)
}

/// Computes the families and keys of the spaces `doc` stores with MBRs but without keys,
/// writing each keys blob into `w`; returns the record with the blobs added, and names them
/// in `doc` (now record version 4).
fn add_keys(
    w: &mut WriteTxn,
    r: &mocapdb_storage::ReadTxn,
    name: &str,
    mut rec: Record,
    doc: &mut StoredMotion,
    m: usize,
) -> Result<Record> {
    let motion = crate::database::motion_of(name, r, &rec, doc)?;
    let mut matrices = Vec::new();
    for f in doc
        .features
        .iter()
        .filter(|f| f.keys.is_none() && f.mbrs.is_some())
    {
        let space = FeatureSpace::parse(&f.space)
            .ok_or_else(|| bad(name, format!("unknown feature space '{}'", f.space)))?;
        let view = crate::database::SpaceView::of(name, r, &rec, doc, space)
            .ok_or_else(|| bad(name, format!("missing {space} features")))?;
        matrices.push(view.matrix()?);
    }
    let refs: Vec<&crate::features::FeatureMatrix> = matrices.iter().collect();
    let families = crate::database::family::assign(w, std::slice::from_ref(&motion), &[refs])?;
    let unkeyed = doc
        .features
        .iter_mut()
        .filter(|f| f.keys.is_none() && f.mbrs.is_some());
    for (k, f) in unkeyed.enumerate() {
        let family = &families[0][k];
        let keys = crate::database::motion_keys(&matrices[k], family, m);
        rec.blobs.push(w.write_f32_blob(&keys)?);
        f.keys = Some(crate::database::record::StoredKeys {
            family: family.id,
            blob: rec.blobs.len() - 1,
        });
    }
    doc.version = crate::database::RECORD_VERSION;
    Ok(rec)
}
