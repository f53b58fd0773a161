//! The database handle, snapshots and transactions.
//!
//! **Commit protocol** (copy-on-write shadow paging, as LMDB and redb do it):
//!
//! 1. A write transaction never modifies a page reachable from the last committed meta, nor a
//!    page a live snapshot can read: it copies the page to a newly allocated one (from the
//!    reusable free list or the end of the file) and frees the old one into a pending group.
//! 2. Commit writes the free list and every new page (`pwrite`, contiguous runs coalesced),
//!    then **syncs**, then writes the meta slot the previous commit did not use, with
//!    `txn_id + 1`, then **syncs** again, and only then publishes the new snapshot to readers.
//! 3. Open reads both meta slots and takes the one with the highest transaction id whose CRC is
//!    valid, whose lengths fit the file and whose root pages carry the CRCs the meta recorded.
//!
//! A crash before the first sync leaves the new pages unreferenced (the old meta is
//! untouched). A crash during the meta write tears at most the slot being written, whose CRC
//! then fails, so open falls back to the other slot, which was committed and whose pages were
//! never overwritten. Once the second sync has returned, the new meta is durable. Any I/O
//! error during a commit *poisons* the handle: later writes fail with [`Error::Poisoned`] and
//! the caller must reopen, since a failed `fsync` cannot be retried safely.

use crate::backend::{Backend, FileBackend, Mapping};
use crate::error::{Error, PageId, Result};
use crate::format::{self, FIRST_DATA_PAGE, Meta, Root};
use crate::freelist::FreeSpace;
use crate::page::{self, PAGE_SIZE, PageBuf, PageHeader, PageKind};
use crate::readers::{IDLE, ReaderSlot};
use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// The largest single write of [`WriteTxn::spill`] (1 MiB, as the commit coalesces).
const SPILL_WRITE: usize = 256 * PAGE_SIZE;

/// How long [`Database::begin_write`] waits for another process's write transaction by
/// default (see [`Database::set_lock_timeout`]).
pub const DEFAULT_LOCK_TIMEOUT: Duration = Duration::from_secs(10);

/// A committed state: its meta and a read-only map covering its pages.
pub struct Snapshot {
    meta: Meta,
    map: Arc<dyn Mapping>,
    free: FreeSpace,
    freelist_chain: Vec<PageId>,
    verified: Verified,
}

/// One bit per page of a snapshot: set once a blob data page's checksum has been verified
/// through the map, so a lazy read ([`crate::LazyF32`]) checks each page once per snapshot
/// instead of the whole blob up front. A commit hands the bits on to the next snapshot,
/// cleared for every page it wrote: a page's bytes change only when a commit rewrites it
/// (copy-on-write, deferred reuse), and this process made that commit. 64 KiB of bits cover
/// 2 GiB of file.
pub struct Verified(Vec<AtomicU64>);

impl Verified {
    fn new(pages: u64) -> Verified {
        Verified((0..pages.div_ceil(64)).map(|_| AtomicU64::new(0)).collect())
    }

    /// The bits of `old`, grown to `pages`, with every page of `written` cleared.
    fn inherit(old: &Verified, pages: u64, written: &[PageId]) -> Verified {
        let v = Verified::new(pages);
        for (a, b) in v.0.iter().zip(&old.0) {
            a.store(b.load(Ordering::Relaxed), Ordering::Relaxed);
        }
        for &p in written {
            if let Some(w) = v.0.get((p / 64) as usize) {
                w.fetch_and(!(1u64 << (p % 64)), Ordering::Relaxed);
            }
        }
        v
    }

    /// True if page `p`'s checksum was verified in this snapshot.
    pub(crate) fn is_set(&self, p: PageId) -> bool {
        self.0
            .get((p / 64) as usize)
            .is_some_and(|w| w.load(Ordering::Relaxed) & (1u64 << (p % 64)) != 0)
    }

    /// Records that page `p`'s checksum was verified.
    pub(crate) fn set(&self, p: PageId) {
        if let Some(w) = self.0.get((p / 64) as usize) {
            w.fetch_or(1u64 << (p % 64), Ordering::Relaxed);
        }
    }
}

impl Snapshot {
    /// A placeholder before the first state is read (no transaction has its id).
    fn empty() -> Snapshot {
        Snapshot {
            meta: Meta {
                txn_id: IDLE,
                ..Meta::default()
            },
            map: Arc::new(crate::backend::AlignedBytes::default()),
            free: FreeSpace::default(),
            freelist_chain: Vec::new(),
            verified: Verified::new(0),
        }
    }
}

impl std::fmt::Debug for Snapshot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Snapshot")
            .field("meta", &self.meta)
            .finish()
    }
}

struct Inner {
    backend: Box<dyn Backend>,
    /// This handle's slot in the reader table (docs/design.md 8.6); `None` for a read-only
    /// handle where the table cannot be written, which holds a shared file lock instead.
    slot: Option<Box<dyn ReaderSlot>>,
    /// The value last published in `slot`.
    published: AtomicU64,
    /// True when the handle holds the writer lock for its whole life (compaction).
    exclusive: bool,
    /// Milliseconds [`Database::begin_write`] waits for the writer lock.
    lock_timeout_ms: AtomicU64,
    /// Page 0 as read at open (its version raised by the first write, see
    /// [`format::FORMAT_VERSION`]).
    header: Mutex<format::FileHeader>,
    current: Mutex<Arc<Snapshot>>,
    readers: Mutex<BTreeMap<u64, usize>>,
    writer: AtomicBool,
    poisoned: AtomicBool,
    read_only: bool,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl Inner {
    /// Publishes the oldest live snapshot of `readers` in the slot, when it changed. If the
    /// write fails, the slot's content is unknown: it is written again on the next change.
    fn publish(&self, readers: &BTreeMap<u64, usize>) -> std::io::Result<()> {
        let oldest = readers.keys().next().copied().unwrap_or(IDLE);
        if self.published.load(Ordering::SeqCst) == oldest {
            return Ok(());
        }
        if let Some(s) = &self.slot
            && let Err(e) = s.publish(oldest)
        {
            self.published.store(IDLE - 1, Ordering::SeqCst);
            return Err(e);
        }
        self.published.store(oldest, Ordering::SeqCst);
        Ok(())
    }

    fn unpin(&self, txn: u64) {
        let mut r = lock(&self.readers);
        if let Some(n) = r.get_mut(&txn) {
            *n -= 1;
            if *n == 0 {
                r.remove(&txn);
            }
        }
        // A failure leaves an older value, or forces the next publish: never too new.
        let _ = self.publish(&r);
    }

    /// Ends this handle's write transaction: the flag, and the writer lock unless the
    /// handle holds it for life.
    fn release_writer(&self) {
        if !self.exclusive {
            let _ = self.backend.unlock();
        }
        self.writer.store(false, Ordering::SeqCst);
    }
}

/// An open database file.
///
/// ```
/// use mocapdb_storage::{Database, MemBackend, Rect};
/// let db = Database::create_with(Box::new(MemBackend::new())).unwrap();
/// let mut w = db.begin_write().unwrap();
/// w.rtree_insert(Rect::new(0.0, 1.0, 0.0, 1.0).unwrap(), [7; 16]).unwrap();
/// w.commit().unwrap();
/// let r = db.begin_read();
/// assert_eq!(r.rtree_search(&Rect::new(0.5, 2.0, 0.5, 2.0).unwrap(), mocapdb_storage::Query::Overlaps).unwrap().len(), 1);
/// ```
#[derive(Clone)]
pub struct Database {
    inner: Arc<Inner>,
}

impl std::fmt::Debug for Database {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Database")
            .field("meta", &self.meta())
            .finish()
    }
}

impl Database {
    /// Creates a new database file (fails if the file exists and is not empty).
    pub fn create(path: &Path) -> Result<Database> {
        let b = FileBackend::open(path, true).map_err(Error::io("open"))?;
        Database::create_with(Box::new(b))
    }

    /// Opens an existing database for reading and writing.
    pub fn open(path: &Path) -> Result<Database> {
        let b = FileBackend::open(path, false).map_err(Error::io("open"))?;
        Database::open_with(Box::new(b), false)
    }

    /// Opens a database, creating it if the file does not exist or is empty.
    pub fn open_or_create(path: &Path) -> Result<Database> {
        let b = FileBackend::open(path, true).map_err(Error::io("open"))?;
        if b.len().map_err(Error::io("stat"))? == 0 {
            return Database::create_with(Box::new(b));
        }
        Database::open_with(Box::new(b), false)
    }

    /// Opens a database read-only. It reads beside writers in other processes through the
    /// reader table; where the table cannot be written (a read-only file system or
    /// directory) it holds a shared lock instead, so writers wait for it to close.
    pub fn open_read_only(path: &Path) -> Result<Database> {
        let b = FileBackend::open_read_only(path).map_err(Error::io("open"))?;
        Database::open_with(Box::new(b), true)
    }

    /// Opens a database as its only handle, holding the writer lock until it is dropped
    /// (what compaction needs before it replaces the file). Fails with [`Error::Busy`] while
    /// any other handle, in this process or another, has it open.
    pub fn open_exclusive(path: &Path) -> Result<Database> {
        let b = FileBackend::open(path, false).map_err(Error::io("open"))?;
        let slot = match b.register_reader(true, false) {
            Ok(s) => s,
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                return Err(Error::Busy(
                    "another handle has the database open; close it and try again".into(),
                ));
            }
            Err(e) => return Err(Error::io("register")(e)),
        };
        match b.try_lock_exclusive() {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                return Err(Error::Busy(
                    "a read-only handle without a reader slot has the database open".into(),
                ));
            }
            Err(e) => return Err(Error::io("lock")(e)),
        }
        Database::open_registered(Box::new(b), slot, false, true)
    }

    /// Initialises an empty backend as a new database.
    pub fn create_with(backend: Box<dyn Backend>) -> Result<Database> {
        let slot = register(backend.as_ref(), false)?;
        lock_writer(backend.as_ref(), Duration::ZERO)?;
        let written = write_new(backend.as_ref());
        let _ = backend.unlock();
        written?;
        Database::open_registered(backend, slot, false, false)
    }

    /// Opens an existing database on any backend.
    pub fn open_with(backend: Box<dyn Backend>, read_only: bool) -> Result<Database> {
        let slot = register(backend.as_ref(), read_only)?;
        if slot.is_none() {
            wait_for(DEFAULT_LOCK_TIMEOUT, || backend.try_lock_shared()).map_err(|e| match e {
                Error::Busy(_) => Error::Busy(
                    "another process is writing, and this read-only handle cannot keep a reader slot beside it (the reader table is not writable)".into(),
                ),
                e => e,
            })?;
        }
        Database::open_registered(backend, slot, read_only, false)
    }

    fn open_registered(
        backend: Box<dyn Backend>,
        slot: Option<Box<dyn ReaderSlot>>,
        read_only: bool,
        exclusive: bool,
    ) -> Result<Database> {
        let inner = Arc::new(Inner {
            backend,
            slot,
            published: AtomicU64::new(IDLE),
            exclusive,
            lock_timeout_ms: AtomicU64::new(DEFAULT_LOCK_TIMEOUT.as_millis() as u64),
            header: Mutex::new(bytemuck::Zeroable::zeroed()),
            current: Mutex::new(Arc::new(Snapshot::empty())),
            readers: Mutex::new(BTreeMap::new()),
            writer: AtomicBool::new(false),
            poisoned: AtomicBool::new(false),
            read_only,
        });
        let db = Database { inner };
        // What is not a database at all is said so before anything else; then the first
        // snapshot is taken under the same protocol as every later one.
        read_head(db.inner.backend.as_ref())?;
        drop(db.try_begin_read()?);
        Ok(db)
    }

    /// This handle's token in the reader table (see [`ReaderSlot::token`]); `None` for a
    /// read-only handle that could not register.
    pub fn token(&self) -> Option<String> {
        self.inner.slot.as_ref().map(|s| s.token())
    }

    /// True while the handle of `token` (from [`Database::token`], in any process) is open.
    /// A handle that could not register sees every token as live.
    pub fn is_live(&self, token: &str) -> Result<bool> {
        match &self.inner.slot {
            Some(s) => s.is_live(token).map_err(Error::io("read the reader table")),
            None => Ok(true),
        }
    }

    /// Sets how long [`Database::begin_write`] waits while another process writes before it
    /// fails with [`Error::Locked`] (0 fails at once).
    pub fn set_lock_timeout(&self, timeout: Duration) {
        self.inner
            .lock_timeout_ms
            .store(timeout.as_millis() as u64, Ordering::Relaxed);
    }

    /// The last committed meta.
    pub fn meta(&self) -> Meta {
        lock(&self.inner.current).meta
    }

    /// A consistent read-only view of the last committed state. It stays valid (and its pages
    /// are not reused, by this process or another) until it is dropped, whatever writers
    /// commit meanwhile. If the file cannot be read, the view is of the newest state this
    /// handle knows; [`Database::try_begin_read`] reports the error instead.
    pub fn begin_read(&self) -> ReadTxn {
        match self.try_begin_read() {
            Ok(r) => r,
            Err(_) => {
                // Counted whatever the slot says: the view's pages are checksummed, so the
                // worst a reuse can do is an error on read.
                let snap = Arc::clone(&lock(&self.inner.current));
                let mut r = lock(&self.inner.readers);
                *r.entry(snap.meta.txn_id).or_default() += 1;
                drop(r);
                ReadTxn {
                    inner: Arc::clone(&self.inner),
                    snap,
                }
            }
        }
    }

    /// [`Database::begin_read`], of the newest state committed by any process. The reader
    /// protocol (docs/design.md 8.6): publish the snapshot's transaction in this handle's
    /// slot, then read the meta again; if it moved, a writer may have missed the slot, so
    /// start over with the newer state.
    pub fn try_begin_read(&self) -> Result<ReadTxn> {
        for _ in 0..1000 {
            let newest = read_newest_txn(self.inner.backend.as_ref())?;
            self.pin(newest)?;
            if read_newest_txn(self.inner.backend.as_ref())? != newest {
                self.unpin(newest);
                continue;
            }
            let cur = Arc::clone(&lock(&self.inner.current));
            let snap = if cur.meta.txn_id == newest {
                cur
            } else {
                match self.load_current() {
                    Ok(s) => s,
                    Err(e) => {
                        self.unpin(newest);
                        return Err(e);
                    }
                }
            };
            if snap.meta.txn_id != newest {
                // Loaded a later state than the one pinned: pin that one too (it is the
                // newest, so nobody can reuse its pages before the next commit).
                if let Err(e) = self.pin(snap.meta.txn_id) {
                    self.unpin(newest);
                    return Err(e);
                }
                self.unpin(newest);
            }
            return Ok(ReadTxn {
                inner: Arc::clone(&self.inner),
                snap,
            });
        }
        Err(Error::Busy(
            "the database changed on every attempt to take a snapshot".into(),
        ))
    }

    /// Reads the committed state from the file and makes it this handle's current one.
    fn load_current(&self) -> Result<Arc<Snapshot>> {
        let (header, meta, map) = pick_meta(self.inner.backend.as_ref())?;
        let mut cur = lock(&self.inner.current);
        if cur.meta.txn_id == meta.txn_id {
            return Ok(Arc::clone(&cur));
        }
        let snap = Arc::new(load_snapshot(meta, map)?);
        *lock(&self.inner.header) = header;
        *cur = Arc::clone(&snap);
        Ok(snap)
    }

    /// Counts a snapshot of `txn` as live and publishes the handle's oldest. On an error the
    /// snapshot is not counted: a writer may not have seen it.
    fn pin(&self, txn: u64) -> Result<()> {
        let mut r = lock(&self.inner.readers);
        *r.entry(txn).or_default() += 1;
        let published = self.inner.publish(&r);
        drop(r);
        published.map_err(|e| {
            self.unpin(txn);
            Error::io("publish in the reader table")(e)
        })
    }

    fn unpin(&self, txn: u64) {
        self.inner.unpin(txn);
    }

    /// Starts the single write transaction. Fails with [`Error::Locked`] at once if another
    /// write transaction of this handle is open, and after the lock timeout
    /// ([`Database::set_lock_timeout`]) while another process writes. The transaction starts
    /// from the newest committed state, whoever committed it.
    pub fn begin_write(&self) -> Result<WriteTxn> {
        if self.inner.read_only {
            return Err(Error::InvalidArgument(
                "the database was opened read-only".into(),
            ));
        }
        if self.inner.poisoned.load(Ordering::SeqCst) {
            return Err(Error::Poisoned);
        }
        if self.inner.writer.swap(true, Ordering::SeqCst) {
            return Err(Error::Locked);
        }
        match self.start_write() {
            Ok(w) => Ok(w),
            Err(e) => {
                self.inner.release_writer();
                Err(e)
            }
        }
    }

    fn start_write(&self) -> Result<WriteTxn> {
        let b = self.inner.backend.as_ref();
        if !self.inner.exclusive {
            let ms = self.inner.lock_timeout_ms.load(Ordering::Relaxed);
            lock_writer(b, Duration::from_millis(ms))?;
        }
        if !b.is_current().map_err(Error::io("stat"))? {
            return Err(Error::Replaced);
        }
        let base = self.load_current()?;
        self.upgrade_header()?;
        let local = lock(&self.inner.readers)
            .keys()
            .next()
            .copied()
            .unwrap_or(IDLE);
        let others = match &self.inner.slot {
            Some(s) => s
                .oldest_other()
                .map_err(Error::io("read the reader table"))?,
            None => IDLE,
        };
        let mut space = base.free.clone();
        space.release(local.min(others).min(base.meta.txn_id));
        Ok(WriteTxn {
            inner: Arc::clone(&self.inner),
            meta: base.meta,
            txn_id: base.meta.txn_id + 1,
            next_page: base.meta.page_count,
            base,
            dirty: HashMap::new(),
            raw: HashSet::new(),
            spilled: HashSet::new(),
            fresh: HashSet::new(),
            space,
            freed: Vec::new(),
            new_space: FreeSpace::default(),
            new_chain: Vec::new(),
            done: false,
        })
    }

    /// The format version of the file's header.
    pub fn format_version(&self) -> u32 {
        lock(&self.inner.header).version
    }

    /// Raises a file of an older format to [`format::FORMAT_VERSION`] before its first write
    /// of this version's structures: page 0 rewritten in place and synced. A crash around it
    /// leaves a file of the new version holding only structures both versions read.
    fn upgrade_header(&self) -> Result<()> {
        let mut h = lock(&self.inner.header);
        if h.version >= format::FORMAT_VERSION {
            return Ok(());
        }
        let raised = format::FileHeader {
            version: format::FORMAT_VERSION,
            ..*h
        };
        let b = self.inner.backend.as_ref();
        b.write_at(0, format::header_page(&raised).bytes())
            .map_err(Error::io("write"))?;
        b.sync().map_err(Error::io("sync"))?;
        *h = raised;
        Ok(())
    }

    /// Runs the integrity checker (see [`crate::check()`]) on one snapshot of this database,
    /// pinned for the run like any reader's, so writers in other processes may commit
    /// meanwhile: it never mistakes their work for damage.
    pub fn check(&self) -> crate::check::Report {
        let r = self.begin_read();
        let b = self.inner.backend.as_ref();
        let mut report = crate::check::check_pinned(b, r.snap.meta);
        if !report.warnings.is_empty() && read_newest_txn(b).ok() != Some(r.snap.meta.txn_id) {
            // A slot that looked torn was being written by a commit that has landed since.
            report.warnings.clear();
        }
        report
    }
}

/// Registers a handle of `b` in the reader table; `None` where a read-only handle cannot.
/// While a compaction holds the table, waits for it up to [`DEFAULT_LOCK_TIMEOUT`].
fn register(b: &dyn Backend, read_only: bool) -> Result<Option<Box<dyn ReaderSlot>>> {
    let mut slot = None;
    let registered = wait_for(DEFAULT_LOCK_TIMEOUT, || {
        slot = b.register_reader(false, read_only)?;
        Ok(())
    });
    match registered {
        Ok(()) => Ok(slot),
        Err(Error::Busy(waited)) => Err(Error::Busy(format!(
            "the database is being compacted ({waited}); try again when it is done"
        ))),
        Err(Error::Io { source, .. }) => Err(Error::Io {
            op: "register in the reader table",
            source,
        }),
        Err(e) => Err(e),
    }
}

/// Retries `try_lock` until it succeeds or `timeout` passes ([`Error::Busy`]).
fn wait_for(timeout: Duration, mut try_lock: impl FnMut() -> std::io::Result<()>) -> Result<()> {
    let start = Instant::now();
    let mut pause = Duration::from_millis(1);
    loop {
        match try_lock() {
            Ok(()) => return Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                if start.elapsed() >= timeout {
                    return Err(Error::Busy(format!(
                        "waited {:.1} s for another process",
                        start.elapsed().as_secs_f64()
                    )));
                }
                std::thread::sleep(pause.min(timeout.saturating_sub(start.elapsed())));
                pause = (pause * 2).min(Duration::from_millis(50));
            }
            Err(e) => {
                return Err(Error::Io {
                    op: "lock",
                    source: e,
                });
            }
        }
    }
}

/// Takes the writer lock of `b`, waiting up to `timeout` ([`Error::Locked`] after it).
fn lock_writer(b: &dyn Backend, timeout: Duration) -> Result<()> {
    wait_for(timeout, || b.try_lock_exclusive()).map_err(|e| match e {
        Error::Busy(_) => Error::Locked,
        e => e,
    })
}

/// Writes the header page and two empty meta slots to an empty backend.
fn write_new(backend: &dyn Backend) -> Result<()> {
    if backend.len().map_err(Error::io("stat"))? != 0 {
        return Err(Error::InvalidArgument(
            "refusing to create a database over a non-empty file".into(),
        ));
    }
    let meta = Meta {
        txn_id: 0,
        page_count: FIRST_DATA_PAGE,
        file_len: FIRST_DATA_PAGE * PAGE_SIZE as u64,
        ..Meta::default()
    };
    let mut bytes = Vec::with_capacity(3 * PAGE_SIZE);
    bytes.extend_from_slice(format::file_header_page().bytes());
    bytes.extend_from_slice(format::meta_page(&meta, 1).bytes());
    bytes.extend_from_slice(format::meta_page(&meta, 2).bytes());
    backend.write_at(0, &bytes).map_err(Error::io("write"))?;
    backend.sync().map_err(Error::io("sync"))
}

/// The transaction of the newest meta slot that decodes, read through `read_at` (a commit
/// by another process is visible at once). A slot torn by a commit in progress does not
/// decode and the other is the newest; both fail only if commits raced the read, so it is
/// retried before the error stands.
pub(crate) fn read_newest_txn(backend: &dyn Backend) -> Result<u64> {
    let mut last = None;
    for _ in 0..4 {
        let mut head = vec![0u8; 2 * PAGE_SIZE];
        backend
            .read_at(PAGE_SIZE as u64, &mut head)
            .map_err(Error::io("read"))?;
        let a = format::decode_meta(&head[..PAGE_SIZE], 1);
        let b = format::decode_meta(&head[PAGE_SIZE..], 2);
        match (a, b) {
            (Ok(a), Ok(b)) => return Ok(a.txn_id.max(b.txn_id)),
            (Ok(m), Err(_)) | (Err(_), Ok(m)) => return Ok(m.txn_id),
            (Err(a), Err(b)) => {
                last = Some(Error::NoValidMeta {
                    slot_a: a.to_string(),
                    slot_b: b.to_string(),
                })
            }
        }
    }
    Err(last.unwrap_or(Error::NoValidMeta {
        slot_a: String::new(),
        slot_b: String::new(),
    }))
}

/// The file's length, its first three pages and its verified header.
fn read_head(backend: &dyn Backend) -> Result<(u64, Vec<u8>, format::FileHeader)> {
    let len = backend.len().map_err(Error::io("stat"))?;
    if len < FIRST_DATA_PAGE * PAGE_SIZE as u64 {
        return Err(Error::NotADatabase(format!(
            "file is {len} bytes, shorter than the {} of a database header",
            FIRST_DATA_PAGE * PAGE_SIZE as u64
        )));
    }
    let mut head = vec![0u8; 3 * PAGE_SIZE];
    backend.read_at(0, &mut head).map_err(Error::io("read"))?;
    let header = format::check_file_header(&head[..PAGE_SIZE])?;
    Ok((len, head, header))
}

/// Reads page 0 and both meta slots through `read_at` and picks the committed state.
pub(crate) fn pick_meta(
    backend: &dyn Backend,
) -> Result<(format::FileHeader, Meta, Arc<dyn Mapping>)> {
    let (len, head, header) = read_head(backend)?;
    // The newest slot that decodes is the committed state. A slot that does not decode was
    // torn by a crash during its write (or rotted) and is skipped. A slot that decodes was
    // written completely after its pages were synced, so if its pages are now missing or
    // damaged the file is corrupt: that is an error, not a reason to fall back and silently
    // lose a committed transaction.
    let mut candidates = Vec::new();
    let mut why = [String::new(), String::new()];
    for slot in 1..=2u64 {
        let bytes = &head[slot as usize * PAGE_SIZE..(slot as usize + 1) * PAGE_SIZE];
        match format::decode_meta(bytes, slot) {
            Ok(m) => candidates.push((m, slot)),
            Err(e) => why[slot as usize - 1] = e.to_string(),
        }
    }
    let Some((meta, slot)) = candidates.into_iter().max_by_key(|(m, _)| m.txn_id) else {
        let [a, b] = why;
        return Err(Error::NoValidMeta {
            slot_a: a,
            slot_b: b,
        });
    };
    if meta.file_len > len {
        return Err(Error::corrupted(
            slot,
            format!(
                "the committed state (transaction {}) needs {} bytes but the file has {len}: it was truncated",
                meta.txn_id, meta.file_len
            ),
        ));
    }
    verify_roots(backend, &meta)?;
    let map = backend.map(meta.file_len).map_err(Error::io("map"))?;
    Ok((header, meta, map))
}

fn verify_roots(backend: &dyn Backend, m: &Meta) -> Result<()> {
    for (kind, r) in [
        (PageKind::CatalogNode, m.catalog),
        (PageKind::RtreeNode, m.rtree),
        (PageKind::Freelist, m.freelist),
    ] {
        if r.page == 0 {
            continue;
        }
        let mut buf = PageBuf::zeroed();
        backend
            .read_at(r.page * PAGE_SIZE as u64, buf.bytes_mut())
            .map_err(Error::io("read"))?;
        let h = page::verify(buf.bytes(), r.page, kind)?;
        if h.crc != r.crc {
            return Err(Error::ChecksumMismatch {
                page: r.page,
                got: h.crc,
                expected: r.crc,
            });
        }
        if h.txn_id > m.txn_id {
            return Err(Error::corrupted(
                r.page,
                "root page is newer than the meta that points to it",
            ));
        }
    }
    Ok(())
}

fn load_snapshot(meta: Meta, map: Arc<dyn Mapping>) -> Result<Snapshot> {
    let bytes = map.bytes();
    let read = |id: PageId| -> Result<&[u8]> {
        let start = id as usize * PAGE_SIZE;
        bytes
            .get(start..start + PAGE_SIZE)
            .ok_or_else(|| Error::corrupted(id, "page beyond the end of the map"))
    };
    let (free, chain) = if meta.freelist.page == 0 {
        (FreeSpace::default(), Vec::new())
    } else {
        FreeSpace::decode(meta.freelist.page, meta.page_count, read)?
    };
    Ok(Snapshot {
        verified: Verified::new(meta.page_count),
        meta,
        map,
        free,
        freelist_chain: chain,
    })
}

/// Read access to pages, shared by read and write transactions and the checker.
pub trait PageRead {
    /// The page's bytes and whether it is committed (and so must carry a valid CRC).
    fn raw_page(&self, id: PageId) -> Result<(&[u8], bool)>;
    /// The state's meta.
    fn state_meta(&self) -> &Meta;
    /// `pages` consecutive committed pages from `start` as one slice of the map, if they are
    /// all committed and mapped.
    fn map_range(&self, start: PageId, pages: u64) -> Option<&[u8]>;
    /// The bytes of the `pages` pages from `start` if this transaction wrote them straight
    /// to the file ([`WriteTxn`]'s large blobs); `None` for any other pages.
    fn spilled(&self, start: PageId, pages: u64) -> Result<Option<Vec<u8>>> {
        let _ = (start, pages);
        Ok(None)
    }
    /// The snapshot's verified-page bits, where the reader has them (read transactions).
    fn verified_bits(&self) -> Option<&Verified> {
        None
    }

    /// A structured page of `kind`, verified if committed.
    fn node(&self, id: PageId, kind: PageKind) -> Result<(&[u8], PageHeader)> {
        let (b, committed) = self.raw_page(id)?;
        if committed {
            let h = page::verify(b, id, kind)?;
            if h.txn_id > self.state_meta().txn_id {
                return Err(Error::corrupted(
                    id,
                    format!(
                        "page written by transaction {} is newer than the state ({})",
                        h.txn_id,
                        self.state_meta().txn_id
                    ),
                ));
            }
            Ok((b, h))
        } else {
            Ok((b, page::header(b)))
        }
    }
}

/// The bytes of the map `pages` data pages from `start` take, if the state holds them all.
fn page_bytes(meta: &Meta, start: PageId, pages: u64) -> Option<std::ops::Range<usize>> {
    let end = start.checked_add(pages)?;
    if start < FIRST_DATA_PAGE || end > meta.page_count {
        return None;
    }
    let at = |p: PageId| usize::try_from(p).ok()?.checked_mul(PAGE_SIZE);
    Some(at(start)?..at(end)?)
}

fn map_slice<'a>(map: &'a dyn Mapping, meta: &Meta, start: PageId, pages: u64) -> Option<&'a [u8]> {
    map.bytes().get(page_bytes(meta, start, pages)?)
}

fn map_page<'a>(map: &'a dyn Mapping, meta: &Meta, id: PageId) -> Result<&'a [u8]> {
    if id < FIRST_DATA_PAGE || id >= meta.page_count {
        return Err(Error::corrupted(
            id,
            format!(
                "page number out of range (the state has {} pages)",
                meta.page_count
            ),
        ));
    }
    let start = id as usize * PAGE_SIZE;
    map.bytes()
        .get(start..start + PAGE_SIZE)
        .ok_or_else(|| Error::corrupted(id, "page beyond the end of the map"))
}

/// A read-only transaction: a snapshot of one committed state.
pub struct ReadTxn {
    inner: Arc<Inner>,
    snap: Arc<Snapshot>,
}

impl std::fmt::Debug for ReadTxn {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ReadTxn")
            .field("txn_id", &self.snap.meta.txn_id)
            .finish()
    }
}

impl ReadTxn {
    /// The meta of this snapshot.
    pub fn meta(&self) -> &Meta {
        &self.snap.meta
    }

    /// The snapshot's verified-page bits.
    pub(crate) fn verified(&self) -> &Verified {
        &self.snap.verified
    }

    /// Hints that committed pages `[start, start + pages)` will be read soon (see
    /// [`Mapping::will_need`]); nothing for pages past the snapshot.
    pub(crate) fn will_need(&self, start: PageId, pages: u64) {
        if let Some(range) = page_bytes(&self.snap.meta, start, pages) {
            self.snap.map.will_need(range);
        }
    }

    /// Blob data pages whose checksum this snapshot has verified so far: what its readers
    /// have read of the blobs (a lazy read verifies each page it covers once).
    pub fn verified_pages(&self) -> u64 {
        self.snap
            .verified
            .0
            .iter()
            .map(|w| u64::from(w.load(Ordering::Relaxed).count_ones()))
            .sum()
    }
}

impl Drop for ReadTxn {
    fn drop(&mut self) {
        self.inner.unpin(self.snap.meta.txn_id);
    }
}

impl PageRead for ReadTxn {
    fn raw_page(&self, id: PageId) -> Result<(&[u8], bool)> {
        Ok((map_page(self.snap.map.as_ref(), &self.snap.meta, id)?, true))
    }

    fn state_meta(&self) -> &Meta {
        &self.snap.meta
    }

    fn map_range(&self, start: PageId, pages: u64) -> Option<&[u8]> {
        map_slice(self.snap.map.as_ref(), &self.snap.meta, start, pages)
    }

    fn verified_bits(&self) -> Option<&Verified> {
        Some(&self.snap.verified)
    }
}

/// The single write transaction. Dropping it without [`WriteTxn::commit`] aborts it: nothing
/// it did is visible, and the pages it allocated stay free.
pub struct WriteTxn {
    inner: Arc<Inner>,
    base: Arc<Snapshot>,
    pub(crate) meta: Meta,
    txn_id: u64,
    next_page: u64,
    dirty: HashMap<PageId, PageBuf>,
    raw: HashSet<PageId>,
    /// Raw blob pages already written to the file (at pages no snapshot can see), so a
    /// large import does not hold its data twice in memory until the commit.
    spilled: HashSet<PageId>,
    fresh: HashSet<PageId>,
    space: FreeSpace,
    freed: Vec<PageId>,
    new_space: FreeSpace,
    new_chain: Vec<PageId>,
    done: bool,
}

impl std::fmt::Debug for WriteTxn {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WriteTxn")
            .field("txn_id", &self.txn_id)
            .field("dirty", &self.dirty.len())
            .finish()
    }
}

impl Drop for WriteTxn {
    fn drop(&mut self) {
        if !self.done {
            self.inner.release_writer();
        }
    }
}

impl PageRead for WriteTxn {
    fn raw_page(&self, id: PageId) -> Result<(&[u8], bool)> {
        if let Some(p) = self.dirty.get(&id) {
            return Ok((p.bytes(), false));
        }
        if self.spilled.contains(&id) {
            return Err(Error::corrupted(
                id,
                "read of a page this transaction wrote to the file (read its blob instead)",
            ));
        }
        if self.fresh.contains(&id) {
            return Err(Error::corrupted(
                id,
                "read of a page allocated but never written",
            ));
        }
        Ok((map_page(self.base.map.as_ref(), &self.base.meta, id)?, true))
    }

    fn state_meta(&self) -> &Meta {
        &self.base.meta
    }

    fn map_range(&self, start: PageId, pages: u64) -> Option<&[u8]> {
        if (start..start.checked_add(pages)?)
            .any(|p| self.dirty.contains_key(&p) || self.fresh.contains(&p))
        {
            return None;
        }
        map_slice(self.base.map.as_ref(), &self.base.meta, start, pages)
    }

    fn spilled(&self, start: PageId, pages: u64) -> Result<Option<Vec<u8>>> {
        if !self.spilled.contains(&start) {
            return Ok(None);
        }
        let end = start
            .checked_add(pages)
            .ok_or_else(|| Error::corrupted(start, "page range past the end"))?;
        if !(start..end).all(|p| self.spilled.contains(&p)) {
            return Err(Error::corrupted(
                start,
                "a blob's pages were partly written to the file",
            ));
        }
        let mut buf = vec![0u8; pages as usize * PAGE_SIZE];
        self.inner
            .backend
            .read_at(start * PAGE_SIZE as u64, &mut buf)
            .map_err(Error::io("read"))?;
        Ok(Some(buf))
    }
}

impl WriteTxn {
    /// The id this transaction commits as.
    pub fn txn_id(&self) -> u64 {
        self.txn_id
    }

    /// Pages this transaction has written so far (a cost statistic for benchmarks and EXPLAIN).
    pub fn dirty_pages(&self) -> usize {
        self.dirty.len() + self.spilled.len()
    }

    /// Allocates one page (reusable pages first, lowest id first).
    pub(crate) fn alloc(&mut self) -> PageId {
        let id = self.space.free.pop_first().unwrap_or_else(|| {
            self.next_page += 1;
            self.next_page - 1
        });
        self.fresh.insert(id);
        id
    }

    /// Allocates `n` consecutive pages and returns the first.
    pub(crate) fn alloc_run(&mut self, n: u64) -> PageId {
        if n == 1 {
            return self.alloc();
        }
        let mut run_start = None;
        let (mut start, mut len) = (0u64, 0u64);
        for &p in &self.space.free {
            if len > 0 && p == start + len {
                len += 1;
            } else {
                start = p;
                len = 1;
            }
            if len == n {
                run_start = Some(start);
                break;
            }
        }
        let first = match run_start {
            Some(s) => {
                for p in s..s + n {
                    self.space.free.remove(&p);
                }
                s
            }
            None => {
                self.next_page += n;
                self.next_page - n
            }
        };
        self.fresh.extend(first..first + n);
        first
    }

    /// Frees a page. A page allocated by this transaction is reusable at once; a committed one
    /// waits until no snapshot can see it.
    pub(crate) fn free(&mut self, id: PageId) {
        self.dirty.remove(&id);
        self.raw.remove(&id);
        self.spilled.remove(&id);
        if self.fresh.remove(&id) {
            self.space.free.insert(id);
        } else {
            self.freed.push(id);
        }
    }

    /// Stores the contents of a page this transaction allocated. Structured pages are sealed
    /// (page id, transaction id, CRC) at commit.
    pub(crate) fn put(&mut self, id: PageId, page: PageBuf) {
        debug_assert!(self.fresh.contains(&id));
        self.dirty.insert(id, page);
    }

    /// Writes `data` as the raw blob pages from `start` (allocated by this transaction)
    /// straight to the file, and returns each page's CRC (zero-padded). Safe before the
    /// commit: the pages are free in every snapshot a reader may hold, and the commit's sync
    /// before the meta page makes them durable with the rest. A crash leaves them unreferenced,
    /// as it leaves a torn commit's pages.
    pub(crate) fn spill(&mut self, start: PageId, data: &[u8]) -> Result<Vec<u32>> {
        let full = data.len() / PAGE_SIZE * PAGE_SIZE;
        let mut crcs: Vec<u32> = data[..full]
            .chunks(PAGE_SIZE)
            .map(crc32fast::hash)
            .collect();
        let at = start * PAGE_SIZE as u64;
        let mut last = None;
        if full < data.len() {
            let mut p = PageBuf::zeroed();
            p.bytes_mut()[..data.len() - full].copy_from_slice(&data[full..]);
            crcs.push(crc32fast::hash(p.bytes()));
            last = Some(p);
        }
        // In pieces, so a fault-injecting backend sees a realistic write size.
        let pieces = data[..full]
            .chunks(SPILL_WRITE)
            .enumerate()
            .map(|(i, piece)| (at + (i * SPILL_WRITE) as u64, piece))
            .chain(last.as_ref().map(|p| (at + full as u64, p.bytes())));
        for (offset, piece) in pieces {
            if let Err(e) = self.inner.backend.write_at(offset, piece) {
                // As a failed commit does: the disk is failing, this handle writes no more.
                self.inner.poisoned.store(true, Ordering::SeqCst);
                return Err(Error::io("write")(e));
            }
        }
        self.spilled.extend(start..start + crcs.len() as u64);
        Ok(crcs)
    }

    /// Stores raw (headerless) blob data; its CRC lives in the blob header.
    pub(crate) fn put_raw(&mut self, id: PageId, page: PageBuf) {
        self.raw.insert(id);
        self.dirty.insert(id, page);
    }

    /// A private, writable copy of page `id`: the page itself if this transaction allocated
    /// it, else a copy at a new id (the old page is freed). Returns the id to use.
    pub(crate) fn cow(&mut self, id: PageId, kind: PageKind) -> Result<(PageId, &mut PageBuf)> {
        let new_id = if self.fresh.contains(&id) {
            id
        } else {
            let copy = PageBuf::from_bytes(self.node(id, kind)?.0);
            let new_id = self.alloc();
            self.freed.push(id);
            self.dirty.insert(new_id, copy);
            new_id
        };
        match self.dirty.get_mut(&new_id) {
            Some(p) => Ok((new_id, p)),
            None => Err(Error::corrupted(
                id,
                "copy-on-write of a page never written",
            )),
        }
    }

    /// Commits: the new state is durable when this returns.
    pub fn commit(mut self) -> Result<()> {
        self.done = true;
        let r = self.commit_inner();
        self.inner.release_writer();
        r
    }

    fn commit_inner(&mut self) -> Result<()> {
        if self.inner.poisoned.load(Ordering::SeqCst) {
            return Err(Error::Poisoned);
        }
        self.write_freelist();
        let txn_id = self.txn_id;
        let mut ids: Vec<PageId> = self.dirty.keys().copied().collect();
        ids.sort_unstable();
        for &id in &ids {
            if self.raw.contains(&id) {
                continue;
            }
            if let Some(p) = self.dirty.get_mut(&id) {
                let mut h = page::header(p.bytes());
                h.page_id = id;
                h.txn_id = txn_id;
                page::seal(p.bytes_mut(), h);
            }
        }
        // Every root records the CRC of the page it points to, dirty or committed, so a root
        // pointer rebuilt without a change still verifies at open.
        for which in 0..3 {
            let root = match which {
                0 => self.meta.catalog,
                1 => self.meta.rtree,
                _ => self.meta.freelist,
            };
            if root.page == 0 {
                continue;
            }
            let (bytes, _) = self.raw_page(root.page)?;
            let fixed = Root {
                crc: page::header(bytes).crc,
                ..root
            };
            match which {
                0 => self.meta.catalog = fixed,
                1 => self.meta.rtree = fixed,
                _ => self.meta.freelist = fixed,
            }
        }
        self.meta.txn_id = txn_id;
        self.meta.page_count = self.next_page;
        self.meta.file_len = self.next_page * PAGE_SIZE as u64;
        let r = self.write_out(&ids);
        if r.is_err() {
            self.inner.poisoned.store(true, Ordering::SeqCst);
        }
        r
    }

    /// Serialises the free list into pages of its own (allocated here, so the list describes
    /// itself correctly): this transaction's frees, and the old list's pages, form its pending
    /// group.
    fn write_freelist(&mut self) {
        let mut group = std::mem::take(&mut self.freed);
        group.extend(self.base.freelist_chain.iter().copied());
        group.sort_unstable();
        group.dedup();
        let mut taken: Vec<PageId> = Vec::new();
        let mut extras: Vec<PageId> = Vec::new();
        let build = |space: &FreeSpace, group: &[PageId], extras: &[PageId]| {
            let mut fs = space.clone();
            let mut g = group.to_vec();
            g.extend_from_slice(extras);
            if !g.is_empty() {
                fs.pending.push((self.txn_id, g));
            }
            fs
        };
        loop {
            let need = build(&self.space, &group, &extras).pages_needed();
            match taken.len().cmp(&need) {
                std::cmp::Ordering::Equal => break,
                std::cmp::Ordering::Less => {
                    // Taking a free page shrinks the list; once pages went back as extras,
                    // take from the end of the file instead so the loop cannot oscillate.
                    let id = if extras.is_empty() {
                        self.space.free.pop_first()
                    } else {
                        None
                    }
                    .unwrap_or_else(|| {
                        self.next_page += 1;
                        self.next_page - 1
                    });
                    taken.push(id);
                }
                std::cmp::Ordering::Greater => {
                    if let Some(p) = taken.pop() {
                        extras.push(p);
                    }
                }
            }
        }
        let fs = build(&self.space, &group, &extras);
        for (id, p) in fs.encode(&taken, self.txn_id) {
            self.fresh.insert(id);
            self.dirty.insert(id, p);
        }
        self.meta.freelist = Root {
            page: taken.first().copied().unwrap_or(0),
            crc: 0,
            height: taken.len() as u32,
        };
        self.new_space = fs;
        self.new_chain = taken;
    }

    fn write_out(&mut self, ids: &[PageId]) -> Result<()> {
        let backend = self.inner.backend.as_ref();
        let new_len = self.meta.file_len;
        if backend.len().map_err(Error::io("stat"))? < new_len {
            backend.set_len(new_len).map_err(Error::io("set_len"))?;
        }
        // Coalesce runs of consecutive pages into single writes.
        let mut i = 0;
        while i < ids.len() {
            let mut j = i + 1;
            while j < ids.len() && ids[j] == ids[j - 1] + 1 && j - i < 256 {
                j += 1;
            }
            let mut buf = Vec::with_capacity((j - i) * PAGE_SIZE);
            for id in &ids[i..j] {
                if let Some(p) = self.dirty.get(id) {
                    buf.extend_from_slice(p.bytes());
                }
            }
            backend
                .write_at(ids[i] * PAGE_SIZE as u64, &buf)
                .map_err(Error::io("write"))?;
            i = j;
        }
        backend.sync().map_err(Error::io("sync"))?;
        let slot = 1 + (self.txn_id % 2);
        backend
            .write_at(
                slot * PAGE_SIZE as u64,
                format::meta_page(&self.meta, slot).bytes(),
            )
            .map_err(Error::io("write"))?;
        backend.sync().map_err(Error::io("sync"))?;
        let map = backend.map(new_len).map_err(Error::io("map"))?;
        let free = std::mem::take(&mut self.new_space);
        let freelist_chain = std::mem::take(&mut self.new_chain);
        let mut written = ids.to_vec();
        written.extend(self.spilled.iter().copied());
        let verified = Verified::inherit(&self.base.verified, self.meta.page_count, &written);
        *lock(&self.inner.current) = Arc::new(Snapshot {
            meta: self.meta,
            map,
            free,
            freelist_chain,
            verified,
        });
        Ok(())
    }
}
