//! Integrity verification of a database file, read through `pread` (never the map, so damage
//! is reported as findings, not SIGBUS).
//!
//! Verified: the file header; both meta slots (which is valid, which is chosen); every page
//! reachable from the chosen meta (CRC, kind, self-address, transaction id); the R-tree
//! (levels decrease by one, every leaf at the same depth, fill between the minimum and
//! maximum except at the root, every branch rectangle exactly the union of its child's, entry
//! count as recorded); the catalog (sorted unique names, record blobs and the blobs they own
//! with every data page's CRC); the free list; and accounting: every page is reachable exactly
//! once or free, never both, never neither.

use crate::backend::{AlignedBytes, Backend};
use crate::blob::layout;
use crate::catalog::decode_record;
use crate::db::{PageRead, pick_meta};
use crate::error::{Error, PageId, Result};
use crate::format::{self, FIRST_DATA_PAGE, Meta, Root};
use crate::freelist::FreeSpace;
use crate::page::PAGE_SIZE;
use crate::rtree::{MAX_DIMS, MAX_HEIGHT, capacity, dims_of, min_fill, read_node};
use std::fmt;

/// One finding.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    /// The page involved, when one is.
    pub page: Option<PageId>,
    /// What the page belongs to (`R-tree`, `catalog`, `record 'walk_01'`, `free list`, ...).
    pub object: String,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.page {
            Some(p) => write!(f, "page {p} ({}): {}", self.object, self.message),
            None => write!(f, "{}: {}", self.object, self.message),
        }
    }
}

/// The outcome of [`check`].
#[derive(Debug, Clone, Default)]
pub struct Report {
    /// Every finding; empty means the file is sound.
    pub problems: Vec<Problem>,
    /// Status of meta slots A and B.
    pub slots: [String; 2],
    /// The meta the database opens at, if any.
    pub meta: Option<Meta>,
    /// Pages reachable from the meta (including header and slots).
    pub reachable: u64,
    /// Free or pending pages.
    pub free: u64,
    /// The free or pending pages themselves.
    pub free_pages: Vec<PageId>,
    /// Leaf entries found in the R-tree.
    pub rtree_entries: u64,
    /// Records found in the catalog.
    pub records: u64,
    /// True if the file could not be read as a database at all.
    pub unreadable: bool,
    /// What is not damage but deserves a word (a torn or damaged meta slot the file opened
    /// past).
    pub warnings: Vec<String>,
}

impl Report {
    /// True if nothing is wrong.
    pub fn is_clean(&self) -> bool {
        self.problems.is_empty()
    }
}

struct View {
    bytes: AlignedBytes,
    meta: Meta,
}

impl PageRead for View {
    fn raw_page(&self, id: PageId) -> Result<(&[u8], bool)> {
        if id < FIRST_DATA_PAGE || id >= self.meta.page_count {
            return Err(Error::corrupted(
                id,
                format!(
                    "page number out of range (the state has {} pages)",
                    self.meta.page_count
                ),
            ));
        }
        let s = id as usize * PAGE_SIZE;
        Ok((&self.bytes.as_ref()[s..s + PAGE_SIZE], true))
    }

    fn state_meta(&self) -> &Meta {
        &self.meta
    }

    fn map_range(&self, start: PageId, pages: u64) -> Option<&[u8]> {
        let end = start.checked_add(pages)?;
        if start < FIRST_DATA_PAGE || end > self.meta.page_count {
            return None;
        }
        self.bytes
            .as_ref()
            .get(start as usize * PAGE_SIZE..end as usize * PAGE_SIZE)
    }
}

struct Checker {
    view: View,
    owner: Vec<Option<&'static str>>,
    report: Report,
}

impl Checker {
    fn problem(
        &mut self,
        page: Option<PageId>,
        object: impl Into<String>,
        message: impl Into<String>,
    ) {
        self.report.problems.push(Problem {
            page,
            object: object.into(),
            message: message.into(),
        });
    }

    fn err(&mut self, object: &str, e: Error) {
        let page = match &e {
            Error::Corrupted { page, .. } | Error::ChecksumMismatch { page, .. } => Some(*page),
            _ => None,
        };
        self.problem(page, object, e.to_string());
    }

    fn mark(&mut self, page: PageId, what: &'static str) -> bool {
        let Some(slot) = self.owner.get_mut(page as usize) else {
            self.problem(Some(page), what, "page number beyond the end of the file");
            return false;
        };
        if let Some(prev) = *slot {
            self.problem(
                Some(page),
                what,
                format!("page is reachable twice (also from the {prev})"),
            );
            return false;
        }
        *slot = Some(what);
        true
    }

    fn rtree(&mut self, root: Root) {
        if root.page == 0 {
            if self.view.meta.rtree_count != 0 {
                self.problem(
                    None,
                    "R-tree",
                    format!(
                        "empty tree but the meta records {} entries",
                        self.view.meta.rtree_count
                    ),
                );
            }
            return;
        }
        if root.height > MAX_HEIGHT {
            self.problem(
                Some(root.page),
                "R-tree",
                format!("height {} is implausible", root.height),
            );
            return;
        }
        let dims = dims_of(self.view.meta.rtree_dims);
        if dims > MAX_DIMS {
            self.problem(
                Some(root.page),
                "R-tree",
                format!("{dims} dimensions, more than the {MAX_DIMS} allowed"),
            );
            return;
        }
        let (max, min_entries) = (capacity(dims), min_fill(dims));
        let mut stack = vec![(root.page, root.height, None)];
        let mut leaves = 0u64;
        while let Some((page, level, expected)) = stack.pop() {
            if !self.mark(page, "R-tree") {
                continue;
            }
            let node = match read_node(&self.view, page, level, dims) {
                Ok(n) => n,
                Err(e) => {
                    self.err("R-tree", e);
                    continue;
                }
            };
            let n = node.entries.len();
            let is_root = page == root.page;
            let min = if is_root {
                if level > 0 { 2 } else { 1 }
            } else {
                min_entries
            };
            if n < min || n > max {
                self.problem(
                    Some(page),
                    "R-tree",
                    format!("{n} entries, outside the allowed {min}..={max}"),
                );
            }
            let same_bits = |a: &crate::rtree::Rect, b: &crate::rtree::Rect| {
                a.bounds().len() == b.bounds().len()
                    && a.bounds()
                        .iter()
                        .zip(b.bounds())
                        .all(|(x, y)| x.to_bits() == y.to_bits())
            };
            if let (Some(exp), Some(mbr)) = (&expected, node.mbr())
                && !same_bits(exp, &mbr)
            {
                self.problem(
                    Some(page),
                    "R-tree",
                    format!("parent entry {exp:?} is not the union of the node's entries {mbr:?}"),
                );
            }
            if level == 0 {
                leaves += n as u64;
            } else {
                for e in &node.entries {
                    stack.push((e.child(), level - 1, Some(e.rect.clone())));
                }
            }
        }
        self.report.rtree_entries = leaves;
        if leaves != self.view.meta.rtree_count {
            self.problem(
                Some(root.page),
                "R-tree",
                format!(
                    "{leaves} entries found, the meta records {}",
                    self.view.meta.rtree_count
                ),
            );
        }
    }

    fn blob(&mut self, id: PageId, object: &str) -> Option<Vec<u8>> {
        let l = match layout(&self.view, id) {
            Ok(l) => l,
            Err(e) => {
                self.err(object, e);
                return None;
            }
        };
        for p in id..l.end() {
            self.mark(p, "blob");
        }
        match crate::blob::read_blob(&self.view, id) {
            Ok(b) => Some(b.into_owned()),
            Err(e) => {
                self.err(object, e);
                None
            }
        }
    }

    fn catalog(&mut self, root: Root) {
        if root.page == 0 {
            return;
        }
        let mut stack = vec![(root.page, root.height)];
        let mut names: Vec<crate::catalog::CEntry> = Vec::new();
        while let Some((page, level)) = stack.pop() {
            if level > 32 || !self.mark(page, "catalog") {
                continue;
            }
            let entries = match crate::catalog::read_entries(&self.view, page, level) {
                Ok(e) => e,
                Err(e) => {
                    self.err("catalog", e);
                    continue;
                }
            };
            if level > 0 {
                stack.extend(entries.into_iter().rev().map(|e| (e.value, level - 1)));
                continue;
            }
            names.extend(entries);
        }
        for w in names.windows(2) {
            if w[0].key >= w[1].key {
                self.problem(
                    None,
                    "catalog",
                    format!(
                        "names out of order: '{}' before '{}'",
                        String::from_utf8_lossy(&w[0].key),
                        String::from_utf8_lossy(&w[1].key)
                    ),
                );
            }
        }
        self.report.records = names.len() as u64;
        if names.len() as u64 != self.view.meta.catalog_count {
            self.problem(
                Some(root.page),
                "catalog",
                format!(
                    "{} records found, the meta records {}",
                    names.len(),
                    self.view.meta.catalog_count
                ),
            );
        }
        for e in names {
            let (name, blob) = (e.key, e.value);
            let object = format!("record '{}'", String::from_utf8_lossy(&name));
            // The writer a leaf records must be the one that sealed the record's header.
            if e.written != 0
                && let Ok((_, h)) = self.view.node(blob, crate::page::PageKind::BlobHeader)
                && h.txn_id != e.written
            {
                self.problem(
                    Some(blob),
                    &object,
                    format!(
                        "the catalog says transaction {} wrote the record, its header says {}",
                        e.written, h.txn_id
                    ),
                );
            }
            let Some(bytes) = self.blob(blob, &object) else {
                continue;
            };
            match decode_record(&bytes, blob) {
                Ok(rec) => {
                    for b in rec.blobs {
                        self.blob(b, &object);
                    }
                }
                Err(e) => self.err(&object, e),
            }
        }
    }

    fn free_list(&mut self, root: Root) {
        if root.page == 0 {
            return;
        }
        let page_count = self.view.meta.page_count;
        let view = &self.view;
        let decoded = FreeSpace::decode(root.page, page_count, |id| view.raw_page(id).map(|p| p.0));
        match decoded {
            Ok((fs, chain)) => {
                for p in chain {
                    self.mark(p, "free list");
                }
                let pages: Vec<PageId> = fs
                    .free
                    .iter()
                    .copied()
                    .chain(fs.pending.iter().flat_map(|(_, p)| p.iter().copied()))
                    .collect();
                self.report.free = pages.len() as u64;
                self.report.free_pages = pages.clone();
                for p in pages {
                    if let Some(Some(owner)) = self.owner.get(p as usize).copied() {
                        self.problem(
                            Some(p),
                            "free list",
                            format!("page is free but also reachable from the {owner}"),
                        );
                    } else {
                        self.mark(p, "free list (free page)");
                    }
                }
            }
            Err(e) => self.err("free list", e),
        }
    }
}

/// Checks a database file through `backend` (read-only; takes no lock, so run it on a file
/// no writer has open, or accept that a concurrent commit may show up as findings).
pub fn check(backend: &dyn Backend) -> Report {
    let mut report = Report::default();
    if !slot_report(backend, &mut report) {
        return report;
    }
    match pick_meta(backend) {
        Ok((_, m, _)) => check_state(backend, m, report),
        Err(e) => {
            report.unreadable = true;
            let page = match &e {
                Error::Corrupted { page, .. } | Error::ChecksumMismatch { page, .. } => Some(*page),
                _ => Some(0),
            };
            report.problems.push(Problem {
                page,
                object: "header".into(),
                message: e.to_string(),
            });
            report
        }
    }
}

/// [`check`] of the state `meta`, which the caller keeps from reuse (a pinned snapshot):
/// what [`crate::Database::check`] runs beside writers.
pub(crate) fn check_pinned(backend: &dyn Backend, meta: Meta) -> Report {
    let mut report = Report::default();
    if !slot_report(backend, &mut report) {
        return report;
    }
    check_state(backend, meta, report)
}

/// Describes both meta slots into `report` (and warns of an invalid one); false if the file
/// cannot even be measured.
fn slot_report(backend: &dyn Backend, report: &mut Report) -> bool {
    let len = match backend.len() {
        Ok(l) => l,
        Err(e) => {
            report.unreadable = true;
            report.problems.push(Problem {
                page: None,
                object: "file".into(),
                message: e.to_string(),
            });
            return false;
        }
    };
    let mut head = vec![0u8; 3 * PAGE_SIZE];
    if len < head.len() as u64 || backend.read_at(0, &mut head).is_err() {
        return true;
    }
    let mut valid = [None, None];
    for slot in 1..=2u64 {
        let b = &head[slot as usize * PAGE_SIZE..(slot as usize + 1) * PAGE_SIZE];
        report.slots[slot as usize - 1] = match format::read_meta(b, slot, len) {
            Ok(m) => {
                valid[slot as usize - 1] = Some(m.txn_id);
                format!("valid, transaction {}", m.txn_id)
            }
            Err(e) => format!("invalid: {e}"),
        };
    }
    for (bad, good) in [(0, 1), (1, 0)] {
        let (None, Some(n)) = (valid[bad], valid[good]) else {
            continue;
        };
        let b = &head[(bad + 1) * PAGE_SIZE..(bad + 2) * PAGE_SIZE];
        // The damaged slot's own claim, unverified: only to say which commit it was.
        let claimed = crate::page::header(b).txn_id;
        let slot = ["A", "B"][bad];
        report.warnings.push(if claimed > n && claimed < n.saturating_add(1 << 20) {
            format!(
                "meta slot {slot} is invalid: transaction {claimed} was torn (a crash during its commit) or damaged; the file opens at transaction {n}"
            )
        } else {
            format!(
                "meta slot {slot} is invalid (torn by a crash during a commit, or damaged): if it held transaction {}, that commit is lost; the file opens at transaction {n}",
                n + 1
            )
        });
    }
    true
}

/// The checker's work on the state `meta` (a snapshot its caller keeps from reuse).
fn check_state(backend: &dyn Backend, meta: Meta, mut report: Report) -> Report {
    report.meta = Some(meta);
    let mut bytes = AlignedBytes::default();
    bytes.resize(meta.file_len as usize);
    if let Err(e) = backend.read_at(0, bytes.as_mut()) {
        report.unreadable = true;
        report.problems.push(Problem {
            page: None,
            object: "file".into(),
            message: format!("cannot read the committed pages: {e}"),
        });
        return report;
    }
    let mut c = Checker {
        view: View { bytes, meta },
        owner: vec![None; meta.page_count as usize],
        report,
    };
    for p in 0..FIRST_DATA_PAGE {
        c.owner[p as usize] = Some("header");
    }
    c.rtree(meta.rtree);
    c.catalog(meta.catalog);
    c.free_list(meta.freelist);
    let leaked: Vec<PageId> = (FIRST_DATA_PAGE..meta.page_count)
        .filter(|&p| c.owner[p as usize].is_none())
        .collect();
    if !leaked.is_empty() {
        let shown: Vec<String> = leaked.iter().take(10).map(|p| p.to_string()).collect();
        c.problem(
            Some(leaked[0]),
            "accounting",
            format!(
                "{} page(s) are neither reachable nor free (leaked): {}{}",
                leaked.len(),
                shown.join(", "),
                if leaked.len() > 10 { ", ..." } else { "" }
            ),
        );
    }
    c.report.reachable = c
        .owner
        .iter()
        .filter(|o| matches!(o, Some(w) if !w.starts_with("free list (free")))
        .count() as u64;
    c.report
}
