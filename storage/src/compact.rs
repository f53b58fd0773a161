//! Offline compaction: the live state of one database copied into a fresh one.
//!
//! Only what the newest committed state reaches is copied: every record (its data and every
//! blob it owns, written one after the other so each record's blobs are contiguous) in name
//! order, and the R-tree's entries, rebuilt by STR bulk load. Free pages, superseded page
//! versions and the old tree's slack stay behind. The copy commits in batches to bound memory;
//! the destination holds the complete state only once [`copy_live`] returns `Ok`, so callers
//! write it to a scratch file and rename it into place afterwards (see the engine's
//! `compact` module).

use crate::blob::BlobId;
use crate::db::{Database, WriteTxn};
use crate::error::Result;
use crate::rtree::{Query, Rect};

/// Bytes of blob data per destination transaction.
const BATCH_BYTES: u64 = 64 << 20;

/// What [`copy_live`] copied.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CopyStats {
    /// Records copied.
    pub records: u64,
    /// Records left out by the filter.
    pub skipped: u64,
    /// Blobs copied.
    pub blobs: u64,
    /// Blob bytes copied.
    pub bytes: u64,
    /// R-tree entries copied.
    pub rtree_entries: u64,
}

/// Copies the last committed state of `src` into the empty database `dst`: each record whose
/// name `keep` accepts (with its summary), and the whole R-tree. `progress(done, total)`
/// counts records.
pub fn copy_live(
    src: &Database,
    dst: &Database,
    keep: impl Fn(&str) -> bool,
    progress: impl FnMut(u64, u64),
) -> Result<CopyStats> {
    let same = |_: &str, summary: &[u8], _: &dyn Fn(BlobId) -> Option<BlobId>| summary.to_vec();
    let (mut stats, mut w) = copy_records(src, dst, keep, same, progress)?;
    let r = src.begin_read();
    let everything = Rect::from_bounds(&vec![(f32::MIN, f32::MAX); r.rtree_dims()])?;
    let entries = r.rtree_search(&everything, Query::Overlaps)?;
    stats.rtree_entries = entries.len() as u64;
    w.rtree_bulk_load(entries)?;
    w.commit()?;
    Ok(stats)
}

/// [`copy_live`] without the R-tree: for a caller whose tree entries name records by their
/// blobs, which the copy moves (it rebuilds the tree itself). Each record's summary goes
/// through `summary(name, bytes, moved)`, where `moved` maps each of the record's old blobs
/// to its copy: a summary that names blobs is rewritten there, in the same pass. Returns the
/// write transaction of the last batch, uncommitted, for the caller to finish the copy in
/// (its tree) and commit: one commit fewer leaves no superseded free-list page behind.
pub fn copy_records(
    src: &Database,
    dst: &Database,
    keep: impl Fn(&str) -> bool,
    mut summary: impl FnMut(&str, &[u8], &dyn Fn(BlobId) -> Option<BlobId>) -> Vec<u8>,
    mut progress: impl FnMut(u64, u64),
) -> Result<(CopyStats, WriteTxn)> {
    let r = src.begin_read();
    let entries = r.entries()?;
    let total = entries.len() as u64;
    let mut stats = CopyStats::default();
    let mut w = dst.begin_write()?;
    let mut batch = 0u64;
    for (i, e) in entries.iter().enumerate() {
        if !keep(&e.name) {
            stats.skipped += 1;
            continue;
        }
        let mut rec = r.record_at(e.record)?;
        let old = rec.blobs.clone();
        for id in &mut rec.blobs {
            let bytes = r.blob(*id)?;
            *id = w.write_blob(bytes)?;
            stats.blobs += 1;
            stats.bytes += bytes.len() as u64;
            batch += bytes.len() as u64;
        }
        let moved = |b: BlobId| old.iter().position(|&o| o == b).map(|i| rec.blobs[i]);
        let fixed = summary(&e.name, &e.summary, &moved);
        w.put_record_with(&e.name, &rec, &fixed)?;
        stats.records += 1;
        if batch >= BATCH_BYTES {
            w.commit()?;
            w = dst.begin_write()?;
            batch = 0;
        }
        progress(i as u64 + 1, total);
    }
    progress(total, total);
    Ok((stats, w))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{MemBackend, Payload, Record};

    fn payload(i: u32) -> Payload {
        let mut p = [0u8; 16];
        p[..4].copy_from_slice(&i.to_le_bytes());
        p
    }

    #[test]
    fn copies_records_blobs_and_the_tree_and_drops_the_garbage() {
        let src = Database::create_with(Box::new(MemBackend::new())).unwrap();
        for round in 0..3u32 {
            let mut w = src.begin_write().unwrap();
            for i in 0..40u32 {
                let data = vec![round as u8; 5000 + i as usize * 300];
                let b = w.write_blob(&data).unwrap();
                w.put_record(
                    &format!("r{i:02}"),
                    &Record {
                        data: i.to_le_bytes().to_vec(),
                        blobs: vec![b],
                    },
                )
                .unwrap();
                for k in 0..20u32 {
                    let id = (round * 40 + i) * 20 + k;
                    let (x, y) = ((id % 53) as f32, (id / 53) as f32);
                    w.rtree_insert(Rect::new(x, x + 1.0, y, y + 1.0).unwrap(), payload(id))
                        .unwrap();
                }
            }
            w.commit().unwrap();
        }
        let dst = Database::create_with(Box::new(MemBackend::new())).unwrap();
        let stats = copy_live(&src, &dst, |n| n != "r07", |_, _| {}).unwrap();
        assert_eq!(
            (stats.records, stats.skipped, stats.rtree_entries),
            (39, 1, 2400)
        );
        assert!(dst.meta().page_count < src.meta().page_count);
        assert!(dst.check().is_clean(), "{:#?}", dst.check());
        let (a, b) = (src.begin_read(), dst.begin_read());
        for i in (0..40u32).filter(|&i| i != 7) {
            let name = format!("r{i:02}");
            let (ra, rb) = (
                a.get_record(&name).unwrap().unwrap(),
                b.get_record(&name).unwrap().unwrap(),
            );
            assert_eq!(ra.data, rb.data);
            assert_eq!(a.blob(ra.blobs[0]).unwrap(), b.blob(rb.blobs[0]).unwrap());
        }
        assert!(b.get_record("r07").unwrap().is_none());
        let (sa, sb) = (a.rtree_shape().unwrap(), b.rtree_shape().unwrap());
        assert_eq!((sa.entries, sb.entries), (2400, 2400));
        assert!(sb.nodes <= sa.nodes && sb.fill >= sa.fill, "{sa:?} {sb:?}");
        let all = Rect::new(-1e9, 1e9, -1e9, 1e9).unwrap();
        let mut ea = a.rtree_search(&all, Query::Overlaps).unwrap();
        let mut eb = b.rtree_search(&all, Query::Overlaps).unwrap();
        ea.sort_by_key(|x| x.1);
        eb.sort_by_key(|x| x.1);
        assert_eq!(ea, eb);
    }
}
