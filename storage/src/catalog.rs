//! The catalog: unique names mapped to records, in a copy-on-write B+tree.
//!
//! A record is opaque bytes the engine defines (a motion's skeleton, frame rate, channel
//! list...) plus the list of blobs it owns (its curves). It is stored as one blob:
//! `n_owned: u32, 0: u32, owned blob ids: u64 * n_owned, data`. The tree maps the name to that
//! record blob, so deleting or replacing a record frees exactly the pages it owned.
//!
//! Node page body: a sequence of entries sorted by key. A branch entry is
//! `key_len: u8, key bytes, child: u64`, the key the smallest below that child (the first
//! branch key is not compared). A leaf entry is
//! `key_len: u8, key bytes, record blob: u64, written: u64, summary_len: u8, summary bytes`:
//! the transaction that wrote the record, and up to [`MAX_SUMMARY`] bytes the caller keeps
//! beside the name, so listing every record's summary reads the catalog's leaves and nothing
//! else (the engine keeps there what its planner and its lazy search need of each motion).
//! Leaves of the first format (page flag [`LEAF_V2`] clear) hold `key, record blob` only:
//! they read with `written` 0 (unknown) and an empty summary, and are rewritten in the new
//! layout when a change touches them. Nodes split by bytes when full; empty nodes are
//! removed and a root with one child is collapsed, so every update touches one root-to-leaf
//! path: O(log n) pages.

use crate::blob::BlobId;
use crate::db::{PageRead, ReadTxn, WriteTxn};
use crate::error::{Error, PageId, Result};
use crate::format::Root;
use crate::page::{BODY_SIZE, HEADER_SIZE, PageBuf, PageHeader, PageKind};

/// Longest catalog name, in bytes.
pub const MAX_NAME: usize = 255;
/// Deepest catalog tree accepted when reading (a corrupt height cannot cause deep recursion).
const MAX_HEIGHT: u32 = 32;
/// Longest summary kept beside a record's name, in bytes.
pub const MAX_SUMMARY: usize = 96;
/// Page flag of a leaf whose entries carry `written` and a summary.
pub const LEAF_V2: u16 = 1;

/// A catalog record: engine-defined bytes plus the blobs it owns.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Record {
    /// Opaque bytes.
    pub data: Vec<u8>,
    /// Blobs owned by the record, freed with it.
    pub blobs: Vec<BlobId>,
}

impl Record {
    fn encode(&self) -> Vec<u8> {
        let mut v = Vec::with_capacity(8 + 8 * self.blobs.len() + self.data.len());
        v.extend_from_slice(&(self.blobs.len() as u32).to_le_bytes());
        v.extend_from_slice(&0u32.to_le_bytes());
        for b in &self.blobs {
            v.extend_from_slice(&b.to_le_bytes());
        }
        v.extend_from_slice(&self.data);
        v
    }

    fn decode(bytes: &[u8], id: BlobId) -> Result<Record> {
        let bad = || Error::corrupted(id, "record blob is truncated");
        let n = u32::from_le_bytes(
            bytes
                .get(..4)
                .ok_or_else(bad)?
                .try_into()
                .map_err(|_| bad())?,
        ) as usize;
        let end = n
            .checked_mul(8)
            .and_then(|x| x.checked_add(8))
            .ok_or_else(bad)?;
        let ids = bytes.get(8..end).ok_or_else(bad)?;
        let blobs = ids
            .chunks_exact(8)
            .map(|c| u64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
            .collect();
        Ok(Record {
            data: bytes[end..].to_vec(),
            blobs,
        })
    }
}

/// A node entry: in a leaf, a record's name, blob, writer and summary; in a branch, the
/// smallest key below a child and the child's page (`written` 0, no summary).
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct CEntry {
    pub(crate) key: Vec<u8>,
    pub(crate) value: u64,
    pub(crate) written: u64,
    pub(crate) summary: Vec<u8>,
}

impl CEntry {
    fn branch(key: Vec<u8>, child: PageId) -> CEntry {
        CEntry {
            key,
            value: child,
            written: 0,
            summary: Vec::new(),
        }
    }

    fn encoded_len(&self, leaf: bool) -> usize {
        if leaf {
            1 + self.key.len() + 16 + 1 + self.summary.len()
        } else {
            1 + self.key.len() + 8
        }
    }
}

type Entries = Vec<CEntry>;
/// A split's new right sibling: its smallest key and its page.
type Sibling = Option<(Vec<u8>, PageId)>;

fn encoded_len(entries: &Entries, leaf: bool) -> usize {
    entries.iter().map(|e| e.encoded_len(leaf)).sum()
}

fn decode_node(bytes: &[u8], h: &PageHeader, id: PageId) -> Result<Entries> {
    let body = &bytes[HEADER_SIZE..];
    let v2_leaf = h.level == 0 && h.flags & LEAF_V2 != 0;
    let mut out = Vec::with_capacity(h.count as usize);
    let mut at = 0usize;
    let off = |what: &str| Error::corrupted(id, format!("catalog {what} runs off the page"));
    let word = |b: &[u8]| u64::from_le_bytes(b.try_into().unwrap_or([0; 8]));
    for _ in 0..h.count {
        let klen = *body.get(at).ok_or_else(|| off("node entry"))? as usize;
        let key = body.get(at + 1..at + 1 + klen).ok_or_else(|| off("key"))?;
        at += 1 + klen;
        let value = word(body.get(at..at + 8).ok_or_else(|| off("value"))?);
        at += 8;
        let (mut written, mut summary) = (0, Vec::new());
        if v2_leaf {
            written = word(body.get(at..at + 8).ok_or_else(|| off("entry"))?);
            let slen = *body.get(at + 8).ok_or_else(|| off("entry"))? as usize;
            if slen > MAX_SUMMARY {
                return Err(Error::corrupted(
                    id,
                    format!("catalog summary of {slen} bytes (at most {MAX_SUMMARY})"),
                ));
            }
            summary = body
                .get(at + 9..at + 9 + slen)
                .ok_or_else(|| off("summary"))?
                .to_vec();
            at += 9 + slen;
        }
        out.push(CEntry {
            key: key.to_vec(),
            value,
            written,
            summary,
        });
    }
    Ok(out)
}

fn encode_node(level: u8, entries: &Entries) -> PageBuf {
    let mut p = PageBuf::zeroed();
    let body = &mut p.bytes_mut()[HEADER_SIZE..];
    let leaf = level == 0;
    let mut at = 0;
    for e in entries {
        body[at] = e.key.len() as u8;
        body[at + 1..at + 1 + e.key.len()].copy_from_slice(&e.key);
        at += 1 + e.key.len();
        body[at..at + 8].copy_from_slice(&e.value.to_le_bytes());
        at += 8;
        if leaf {
            body[at..at + 8].copy_from_slice(&e.written.to_le_bytes());
            body[at + 8] = e.summary.len() as u8;
            body[at + 9..at + 9 + e.summary.len()].copy_from_slice(&e.summary);
            at += 9 + e.summary.len();
        }
    }
    let h = PageHeader {
        kind: PageKind::CatalogNode as u8,
        level,
        flags: if leaf { LEAF_V2 } else { 0 },
        count: entries.len() as u32,
        page_id: 0,
        txn_id: 0,
        crc: 0,
        aux: 0,
    };
    p.bytes_mut()[..HEADER_SIZE].copy_from_slice(bytemuck::bytes_of(&h));
    p
}

fn read_node(src: &impl PageRead, id: PageId, level: u32) -> Result<Entries> {
    let (bytes, h) = src.node(id, PageKind::CatalogNode)?;
    if u32::from(h.level) != level {
        return Err(Error::corrupted(
            id,
            format!(
                "catalog node at level {} where level {level} was expected",
                h.level
            ),
        ));
    }
    decode_node(bytes, &h, id)
}

/// Index of the child of a branch that may hold `key`.
fn child_index(entries: &Entries, key: &[u8]) -> usize {
    entries
        .iter()
        .skip(1)
        .take_while(|e| e.key.as_slice() <= key)
        .count()
}

/// A corrupt height must not send a descent through dozens of levels.
fn check_height(root: Root) -> Result<()> {
    if root.height > MAX_HEIGHT {
        return Err(Error::corrupted(
            root.page,
            "catalog tree is implausibly deep",
        ));
    }
    Ok(())
}

/// Looks a name up; returns its leaf entry.
pub(crate) fn lookup_entry(src: &impl PageRead, root: Root, key: &[u8]) -> Result<Option<CEntry>> {
    if root.page == 0 {
        return Ok(None);
    }
    check_height(root)?;
    let mut page = root.page;
    for level in (0..=root.height).rev() {
        let entries = read_node(src, page, level)?;
        if level == 0 {
            return Ok(entries.into_iter().find(|e| e.key.as_slice() == key));
        }
        let Some(e) = entries.get(child_index(&entries, key)) else {
            return Err(Error::corrupted(page, "empty catalog branch"));
        };
        page = e.value;
    }
    Ok(None)
}

/// Looks a name up; returns its record blob.
pub(crate) fn lookup(src: &impl PageRead, root: Root, key: &[u8]) -> Result<Option<BlobId>> {
    Ok(lookup_entry(src, root, key)?.map(|e| e.value))
}

/// Every leaf entry in name order.
pub(crate) fn scan_entries(src: &impl PageRead, root: Root) -> Result<Vec<CEntry>> {
    let mut out = Vec::new();
    if root.page == 0 {
        return Ok(out);
    }
    check_height(root)?;
    let mut stack = vec![(root.page, root.height)];
    while let Some((page, level)) = stack.pop() {
        let entries = read_node(src, page, level)?;
        if level == 0 {
            out.extend(entries);
        } else {
            stack.extend(entries.into_iter().rev().map(|e| (e.value, level - 1)));
        }
    }
    Ok(out)
}

/// Every (name, record blob) in name order.
pub(crate) fn scan(src: &impl PageRead, root: Root) -> Result<Vec<(Vec<u8>, BlobId)>> {
    Ok(scan_entries(src, root)?
        .into_iter()
        .map(|e| (e.key, e.value))
        .collect())
}

/// Result of a recursive update of one subtree.
struct Update {
    /// The subtree's (possibly new) page, or `None` if it became empty.
    page: Option<PageId>,
    /// Its smallest key.
    min: Vec<u8>,
    /// A new right sibling from a split.
    split: Sibling,
    /// The leaf entry replaced or removed.
    old: Option<CEntry>,
}

enum Op<'a> {
    Put(&'a CEntry),
    Remove(&'a [u8]),
}

impl Op<'_> {
    fn key(&self) -> &[u8] {
        match self {
            Op::Put(e) => &e.key,
            Op::Remove(k) => k,
        }
    }
}

impl WriteTxn {
    fn write_node(
        &mut self,
        id: PageId,
        level: u8,
        entries: &Entries,
    ) -> Result<(PageId, Sibling)> {
        let leaf = level == 0;
        if encoded_len(entries, leaf) <= BODY_SIZE {
            self.put(id, encode_node(level, entries));
            return Ok((id, None));
        }
        // Split by bytes into two halves.
        let total = encoded_len(entries, leaf);
        let mut acc = 0;
        let mut cut = 0;
        for (i, e) in entries.iter().enumerate() {
            acc += e.encoded_len(leaf);
            if acc * 2 >= total {
                cut = i + 1;
                break;
            }
        }
        let cut = cut.clamp(1, entries.len() - 1);
        let (left, right) = entries.split_at(cut);
        self.put(id, encode_node(level, &left.to_vec()));
        let rid = self.alloc();
        self.put(rid, encode_node(level, &right.to_vec()));
        Ok((id, Some((right[0].key.clone(), rid))))
    }

    fn update(&mut self, page: PageId, level: u32, op: &Op<'_>) -> Result<Update> {
        let mut entries = read_node(self, page, level)?;
        let mut old = None;
        if level == 0 {
            let at = entries.binary_search_by(|e| e.key.as_slice().cmp(op.key()));
            match (op, at) {
                (Op::Put(new), Ok(i)) => {
                    old = Some(std::mem::replace(&mut entries[i], (*new).clone()))
                }
                (Op::Put(new), Err(i)) => entries.insert(i, (*new).clone()),
                (Op::Remove(_), Ok(i)) => old = Some(entries.remove(i)),
                (Op::Remove(_), Err(_)) => {
                    return Ok(Update {
                        page: Some(page),
                        min: entries.first().map(|e| e.key.clone()).unwrap_or_default(),
                        split: None,
                        old: None,
                    });
                }
            }
        } else {
            let i = child_index(&entries, op.key());
            let child = entries
                .get(i)
                .map(|e| e.value)
                .ok_or_else(|| Error::corrupted(page, "empty catalog branch"))?;
            let u = self.update(child, level - 1, op)?;
            if u.old.is_none() && matches!(op, Op::Remove(_)) {
                return Ok(Update {
                    page: Some(page),
                    min: entries[0].key.clone(),
                    split: None,
                    old: None,
                });
            }
            old = u.old;
            match u.page {
                Some(p) => {
                    entries[i] = CEntry::branch(u.min, p);
                    if let Some((k, p)) = u.split {
                        entries.insert(i + 1, CEntry::branch(k, p));
                    }
                }
                None => {
                    entries.remove(i);
                }
            }
        }
        if entries.is_empty() {
            self.free(page);
            return Ok(Update {
                page: None,
                min: Vec::new(),
                split: None,
                old,
            });
        }
        let (id, _) = self.cow(page, PageKind::CatalogNode)?;
        let (id, split) = self.write_node(id, level as u8, &entries)?;
        Ok(Update {
            page: Some(id),
            min: entries[0].key.clone(),
            split,
            old,
        })
    }

    fn catalog_apply(&mut self, op: Op<'_>) -> Result<Option<CEntry>> {
        let root = self.meta.catalog;
        if root.page == 0 {
            return match op {
                Op::Remove(_) => Ok(None),
                Op::Put(e) => {
                    let id = self.alloc();
                    self.put(id, encode_node(0, &vec![e.clone()]));
                    self.meta.catalog = Root {
                        page: id,
                        crc: 0,
                        height: 0,
                    };
                    self.meta.catalog_count = 1;
                    Ok(None)
                }
            };
        }
        let is_put = matches!(op, Op::Put(..));
        let u = self.update(root.page, root.height, &op)?;
        let mut height = root.height;
        let mut page = u.page.unwrap_or(0);
        if let Some((skey, sibling)) = u.split {
            let new_root = self.alloc();
            self.put(
                new_root,
                encode_node(
                    (height + 1) as u8,
                    &vec![
                        CEntry::branch(u.min.clone(), page),
                        CEntry::branch(skey, sibling),
                    ],
                ),
            );
            page = new_root;
            height += 1;
        }
        // Collapse branch roots with a single child.
        while page != 0 && height > 0 {
            let entries = read_node(self, page, height)?;
            if entries.len() != 1 {
                break;
            }
            self.free(page);
            page = entries[0].value;
            height -= 1;
        }
        if page == 0 {
            height = 0;
        }
        self.meta.catalog = Root {
            page,
            crc: 0,
            height,
        };
        match (is_put, &u.old) {
            (true, None) => self.meta.catalog_count += 1,
            (false, Some(_)) => self.meta.catalog_count -= 1,
            _ => {}
        }
        Ok(u.old)
    }

    /// Creates or replaces the record `name`. On replace, the old record blob and every blob
    /// the old record owned that the new one does not are freed.
    pub fn put_record(&mut self, name: &str, record: &Record) -> Result<()> {
        self.put_record_with(name, record, &[]).map(|_| ())
    }

    /// [`WriteTxn::put_record`] with a summary of up to [`MAX_SUMMARY`] bytes kept beside the
    /// name, which [`ReadTxn::entries`] lists without reading any record. Returns where the
    /// record went.
    pub fn put_record_with(
        &mut self,
        name: &str,
        record: &Record,
        summary: &[u8],
    ) -> Result<RecordRef> {
        check_name(name)?;
        if summary.len() > MAX_SUMMARY {
            return Err(Error::InvalidArgument(format!(
                "a record summary holds at most {MAX_SUMMARY} bytes, got {}",
                summary.len()
            )));
        }
        let blob = self.write_blob(&record.encode())?;
        let entry = CEntry {
            key: name.as_bytes().to_vec(),
            value: blob,
            written: self.txn_id(),
            summary: summary.to_vec(),
        };
        if let Some(old) = self.catalog_apply(Op::Put(&entry))? {
            let prev = Record::decode(&self.blob(old.value)?, old.value)?;
            self.free_blob(old.value)?;
            for b in prev.blobs.into_iter().filter(|b| !record.blobs.contains(b)) {
                self.free_blob(b)?;
            }
        }
        Ok(RecordRef {
            blob,
            written: entry.written,
        })
    }

    /// Replaces the summary kept beside the record `name` (the record itself untouched);
    /// fails with [`Error::NotFound`] if there is none.
    pub fn set_summary(&mut self, name: &str, summary: &[u8]) -> Result<()> {
        if summary.len() > MAX_SUMMARY {
            return Err(Error::InvalidArgument(format!(
                "a record summary holds at most {MAX_SUMMARY} bytes, got {}",
                summary.len()
            )));
        }
        let Some(old) = lookup_entry(self, self.meta.catalog, name.as_bytes())? else {
            return Err(Error::NotFound(name.to_string()));
        };
        let written = if old.written != 0 {
            old.written
        } else {
            self.node(old.value, PageKind::BlobHeader)?.1.txn_id
        };
        let entry = CEntry {
            written,
            summary: summary.to_vec(),
            ..old
        };
        self.catalog_apply(Op::Put(&entry))?;
        Ok(())
    }

    /// Creates the record `name`; fails with [`Error::NameExists`] if it exists.
    pub fn insert_record(&mut self, name: &str, record: &Record) -> Result<()> {
        if self.get_record(name)?.is_some() {
            return Err(Error::NameExists(name.to_string()));
        }
        self.put_record(name, record)
    }

    /// Deletes the record `name` and frees everything it owns; returns what it held.
    pub fn delete_record(&mut self, name: &str) -> Result<Record> {
        let Some(old) = self.catalog_apply(Op::Remove(name.as_bytes()))? else {
            return Err(Error::NotFound(name.to_string()));
        };
        let rec = Record::decode(&self.blob(old.value)?, old.value)?;
        self.free_blob(old.value)?;
        for b in &rec.blobs {
            self.free_blob(*b)?;
        }
        Ok(rec)
    }

    /// Renames a record (its blob, writer and summary unchanged); fails if `from` is missing
    /// or `to` exists.
    pub fn rename_record(&mut self, from: &str, to: &str) -> Result<()> {
        check_name(to)?;
        if from == to {
            return Ok(());
        }
        if lookup(self, self.meta.catalog, to.as_bytes())?.is_some() {
            return Err(Error::NameExists(to.to_string()));
        }
        let Some(old) = self.catalog_apply(Op::Remove(from.as_bytes()))? else {
            return Err(Error::NotFound(from.to_string()));
        };
        let moved = CEntry {
            key: to.as_bytes().to_vec(),
            ..old
        };
        self.catalog_apply(Op::Put(&moved))?;
        Ok(())
    }

    /// The record `name`, if it exists.
    pub fn get_record(&self, name: &str) -> Result<Option<Record>> {
        match lookup(self, self.meta.catalog, name.as_bytes())? {
            Some(b) => Ok(Some(Record::decode(&self.blob(b)?, b)?)),
            None => Ok(None),
        }
    }

    /// The blob holding the record `name`, if it exists (one root-to-leaf path).
    pub fn record_blob(&self, name: &str) -> Result<Option<BlobId>> {
        lookup(self, self.meta.catalog, name.as_bytes())
    }

    /// Every record name, sorted.
    pub fn record_names(&self) -> Result<Vec<String>> {
        names(self, self.meta.catalog)
    }

    /// Every record's name, reference and summary, sorted by name (see [`ReadTxn::entries`]).
    pub fn entries(&self) -> Result<Vec<CatalogEntry>> {
        catalog_entries(self, self.meta.catalog)
    }
}

/// Where a committed record is stored, and the commit that wrote it. Equal references name
/// equal records in every snapshot of a file: a record blob is never rewritten in place,
/// and a freed page is reused only by a later commit. A cache of decoded records keyed by it
/// stays valid across commits without reading a record again.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RecordRef {
    /// The record's blob.
    pub blob: BlobId,
    /// The transaction that wrote it.
    pub written: u64,
}

/// One record as the catalog lists it: its name, where it is, and the summary stored beside
/// the name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CatalogEntry {
    /// The record's name.
    pub name: String,
    /// Where the record is stored, and the commit that wrote it.
    pub record: RecordRef,
    /// The caller's summary (empty if none was stored, or in a leaf of the first format).
    pub summary: Vec<u8>,
}

/// Every leaf entry as a [`CatalogEntry`], in name order. Entries of the first format do not
/// carry their writer: it is read from the record blob's header page.
fn catalog_entries(src: &impl PageRead, root: Root) -> Result<Vec<CatalogEntry>> {
    scan_entries(src, root)?
        .into_iter()
        .map(|e| to_catalog_entry(src, e))
        .collect()
}

fn to_catalog_entry(src: &impl PageRead, e: CEntry) -> Result<CatalogEntry> {
    let name = String::from_utf8(e.key)
        .map_err(|_| Error::corrupted(e.value, "catalog name is not UTF-8"))?;
    let written = if e.written != 0 {
        e.written
    } else {
        src.node(e.value, PageKind::BlobHeader)?.1.txn_id
    };
    Ok(CatalogEntry {
        name,
        record: RecordRef {
            blob: e.value,
            written,
        },
        summary: e.summary,
    })
}

impl ReadTxn {
    /// The record `name`, if it exists.
    pub fn get_record(&self, name: &str) -> Result<Option<Record>> {
        match lookup(self, self.meta().catalog, name.as_bytes())? {
            Some(b) => Ok(Some(Record::decode(self.blob(b)?, b)?)),
            None => Ok(None),
        }
    }

    /// Every record's name, reference and summary, sorted by name: one pass over the
    /// catalog's pages and none of the records'.
    ///
    /// ```
    /// use mocapdb_storage::{Database, MemBackend, Record};
    /// let db = Database::create_with(Box::new(MemBackend::new())).unwrap();
    /// let mut w = db.begin_write().unwrap();
    /// let rec = Record { data: b"meta".to_vec(), blobs: vec![] };
    /// w.put_record_with("walk", &rec, b"120 frames").unwrap();
    /// w.commit().unwrap();
    /// let r = db.begin_read();
    /// let all = r.entries().unwrap();
    /// assert_eq!((all[0].name.as_str(), &all[0].summary[..]), ("walk", &b"120 frames"[..]));
    /// assert_eq!(r.record_at(all[0].record).unwrap().data, b"meta");
    /// ```
    pub fn entries(&self) -> Result<Vec<CatalogEntry>> {
        catalog_entries(self, self.meta().catalog)
    }

    /// The catalog entry of `name`, if it exists (one root-to-leaf path).
    pub fn entry(&self, name: &str) -> Result<Option<CatalogEntry>> {
        match lookup_entry(self, self.meta().catalog, name.as_bytes())? {
            Some(e) => Ok(Some(to_catalog_entry(self, e)?)),
            None => Ok(None),
        }
    }

    /// Every record's name and reference, sorted by name: one pass over the catalog (and,
    /// for leaves of the first format, one header page per record), none of the records'
    /// bytes.
    ///
    /// ```
    /// use mocapdb_storage::{Database, MemBackend, Record};
    /// let db = Database::create_with(Box::new(MemBackend::new())).unwrap();
    /// let mut w = db.begin_write().unwrap();
    /// w.put_record("walk", &Record { data: b"meta".to_vec(), blobs: vec![] }).unwrap();
    /// w.commit().unwrap();
    /// let r = db.begin_read();
    /// let refs = r.record_refs().unwrap();
    /// assert_eq!(refs[0].0, "walk");
    /// assert_eq!(r.record_at(refs[0].1).unwrap().data, b"meta");
    /// ```
    pub fn record_refs(&self) -> Result<Vec<(String, RecordRef)>> {
        Ok(self
            .entries()?
            .into_iter()
            .map(|e| (e.name, e.record))
            .collect())
    }

    /// The record a reference names (take references from this snapshot's
    /// [`ReadTxn::entries`]). A reference whose page a later commit rewrote is an error,
    /// never another record's bytes.
    pub fn record_at(&self, r: RecordRef) -> Result<Record> {
        let (_, h) = self.node(r.blob, PageKind::BlobHeader)?;
        if h.txn_id != r.written {
            return Err(Error::corrupted(
                r.blob,
                format!(
                    "record reference of transaction {} names a page transaction {} rewrote",
                    r.written, h.txn_id
                ),
            ));
        }
        Record::decode(self.blob(r.blob)?, r.blob)
    }

    /// Every record name, sorted.
    pub fn record_names(&self) -> Result<Vec<String>> {
        names(self, self.meta().catalog)
    }
}

fn names(src: &impl PageRead, root: Root) -> Result<Vec<String>> {
    scan(src, root)?
        .into_iter()
        .map(|(k, v)| {
            String::from_utf8(k).map_err(|_| Error::corrupted(v, "catalog name is not UTF-8"))
        })
        .collect()
}

fn check_name(name: &str) -> Result<()> {
    if name.is_empty() || name.len() > MAX_NAME {
        return Err(Error::InvalidArgument(format!(
            "a record name must be 1 to {MAX_NAME} bytes, got {}",
            name.len()
        )));
    }
    Ok(())
}

/// Decodes a record blob (for the checker).
pub(crate) fn decode_record(bytes: &[u8], id: BlobId) -> Result<Record> {
    Record::decode(bytes, id)
}

/// The entries of one catalog node (for the checker).
pub(crate) fn read_entries(src: &impl PageRead, page: PageId, level: u32) -> Result<Vec<CEntry>> {
    read_node(src, page, level)
}
