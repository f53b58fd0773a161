//! The reader table: how handles in other processes learn which snapshots are still read.
//!
//! A writer may reuse a page freed by transaction `t` only when no live snapshot older than
//! `t` exists anywhere, in this process or another (see [`crate::freelist`]). Every handle
//! therefore owns one *slot* in a table beside the database and publishes there the oldest
//! transaction it may still read ([`IDLE`] when it reads none); a writer takes the minimum over
//! the slots of the other handles before it releases pending pages. The protocol, its crash
//! argument and the files are in docs/design.md 8.6.
//!
//! On disk the table is a directory `<database>.readers/` beside the file:
//!
//! ```text
//! DB.readers/open                  empty; every handle holds a shared flock on it for its
//!                                  life, compaction an exclusive one (no other handle open)
//! DB.readers/slot-<pid>-<n>-<ns>   16 bytes: txn u64 LE, !txn u64 LE; its handle holds an
//!                                  exclusive flock on it for its life
//! ```
//!
//! flock locks die with their process, so a slot whose lock can be taken belongs to a dead
//! process and is removed by the next writer that meets it (or by any handle for `tmp-`
//! files). A slot is created under a `tmp-` name, locked, then renamed into place, so a
//! writer never mistakes a slot being born for a dead one.

use std::fs::{File, OpenOptions};
use std::io;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// What a slot publishes when its handle holds no snapshot.
pub const IDLE: u64 = u64::MAX;

/// One handle's entry in the reader table, released when dropped.
pub trait ReaderSlot: Send + Sync + std::fmt::Debug {
    /// Publishes the oldest transaction this handle may still read ([`IDLE`] for none).
    fn publish(&self, txn: u64) -> io::Result<()>;
    /// The oldest transaction any *other* live handle has published ([`IDLE`] if none).
    /// Slots of dead processes are reclaimed on the way.
    fn oldest_other(&self) -> io::Result<u64>;
    /// A name for this handle, unique among the table's live handles and never reused:
    /// what work a handle leaves in the database (an import's staged records) is tagged
    /// with it, so another handle can tell whether its owner still runs.
    fn token(&self) -> String;
    /// True while the handle of `token` is open (in any process).
    fn is_live(&self, token: &str) -> io::Result<bool>;
}

/// The table directory of the database at `db`.
pub fn table_dir(db: &Path) -> PathBuf {
    let mut name = db.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(".readers");
    db.with_file_name(name)
}

static SEQ: AtomicU64 = AtomicU64::new(0);

/// A slot in a directory table.
#[derive(Debug)]
pub(crate) struct FileSlot {
    dir: PathBuf,
    name: String,
    file: File,
    /// Held for the life of the slot: shared for a handle, exclusive for compaction.
    _open: File,
}

/// Registers a handle in the table of `db`. `exclusive` also requires that no other handle
/// be registered and keeps new ones out while the slot lives (`WouldBlock` otherwise; for a
/// plain handle `WouldBlock` means a compaction holds the table). `Ok(None)`: the table
/// cannot be written here (a read-only file system or directory) and `read_only` allows
/// going on without it.
pub(crate) fn register(
    db: &Path,
    exclusive: bool,
    read_only: bool,
) -> io::Result<Option<FileSlot>> {
    let dir = table_dir(db);
    let unwritable = |e: &io::Error| {
        read_only
            && matches!(
                e.kind(),
                io::ErrorKind::PermissionDenied | io::ErrorKind::ReadOnlyFilesystem
            )
    };
    if let Err(e) = std::fs::create_dir(&dir)
        && e.kind() != io::ErrorKind::AlreadyExists
    {
        return if unwritable(&e) { Ok(None) } else { Err(e) };
    }
    let open = match OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(dir.join("open"))
    {
        Ok(f) => f,
        Err(e) if unwritable(&e) => return Ok(None),
        Err(e) => return Err(e),
    };
    let locked = if exclusive {
        open.try_lock()
    } else {
        open.try_lock_shared()
    };
    locked.map_err(lock_error)?;
    // A writer may meet the slot while it is born and, finding it unlocked, take it for a
    // dead one: it locks it for a moment (our lock then fails) or removes it (our rename then
    // fails). Either way this slot is given up and another one made.
    let mut last = None;
    for _ in 0..100 {
        match new_slot(&dir) {
            Ok((name, file)) => {
                return Ok(Some(FileSlot {
                    dir,
                    name,
                    file,
                    _open: open,
                }));
            }
            Err(e) if unwritable(&e) => return Ok(None),
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock | io::ErrorKind::NotFound
                ) =>
            {
                last = Some(e);
                std::thread::yield_now();
            }
            Err(e) => return Err(e),
        }
    }
    Err(last.unwrap_or_else(|| io::Error::other("no reader slot could be made")))
}

/// Creates, locks and publishes one slot in `dir`: its name and file.
fn new_slot(dir: &Path) -> io::Result<(String, File)> {
    let id = format!(
        "{}-{}-{}",
        std::process::id(),
        SEQ.fetch_add(1, Ordering::Relaxed),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos())
    );
    let tmp = dir.join(format!("tmp-{id}"));
    let name = format!("slot-{id}");
    let file = OpenOptions::new()
        .read(true)
        .write(true)
        .create_new(true)
        .open(&tmp)?;
    let born = file
        .try_lock()
        .map_err(lock_error)
        .and_then(|()| write_txn(&file, IDLE))
        .and_then(|()| std::fs::rename(&tmp, dir.join(&name)));
    if let Err(e) = born {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    Ok((name, file))
}

fn lock_error(e: std::fs::TryLockError) -> io::Error {
    match e {
        std::fs::TryLockError::WouldBlock => io::Error::from(io::ErrorKind::WouldBlock),
        std::fs::TryLockError::Error(e) => e,
    }
}

fn write_txn(file: &File, txn: u64) -> io::Result<()> {
    use std::os::unix::fs::FileExt;
    let mut b = [0u8; 16];
    b[..8].copy_from_slice(&txn.to_le_bytes());
    b[8..].copy_from_slice(&(!txn).to_le_bytes());
    file.write_all_at(&b, 0)
}

/// The published transaction of a live slot. A read that races the owner's write can see a
/// mix of old and new bytes; the complement catches it, and after a few tries the answer is
/// 0, which keeps every pending page (never wrong, only wasteful).
fn read_txn(file: &File) -> u64 {
    use std::os::unix::fs::FileExt;
    for _ in 0..8 {
        let mut b = [0u8; 16];
        if file.read_exact_at(&mut b, 0).is_ok() {
            let t = u64::from_le_bytes(b[..8].try_into().unwrap_or_default());
            let c = u64::from_le_bytes(b[8..].try_into().unwrap_or_default());
            if t == !c {
                return t;
            }
        }
        std::thread::yield_now();
    }
    0
}

impl ReaderSlot for FileSlot {
    fn publish(&self, txn: u64) -> io::Result<()> {
        write_txn(&self.file, txn)
    }

    fn token(&self) -> String {
        self.name.clone()
    }

    fn is_live(&self, token: &str) -> io::Result<bool> {
        self.live(token)
    }

    fn oldest_other(&self) -> io::Result<u64> {
        let mut oldest = IDLE;
        for entry in std::fs::read_dir(&self.dir)? {
            let entry = entry?;
            let name = entry.file_name();
            let Some(name) = name.to_str() else { continue };
            let slot = name.starts_with("slot-");
            if name == self.name || !(slot || name.starts_with("tmp-")) {
                continue;
            }
            let Ok(f) = File::open(entry.path()) else {
                continue; // removed meanwhile
            };
            match f.try_lock_shared() {
                // Its owner is gone (a lock dies with its process): reclaim the slot.
                Ok(()) => {
                    let _ = std::fs::remove_file(entry.path());
                }
                Err(std::fs::TryLockError::WouldBlock) if slot => {
                    oldest = oldest.min(read_txn(&f));
                }
                Err(std::fs::TryLockError::WouldBlock) => {}
                Err(std::fs::TryLockError::Error(e)) => return Err(e),
            }
        }
        Ok(oldest)
    }
}

impl FileSlot {
    fn live(&self, token: &str) -> io::Result<bool> {
        if token == self.name {
            return Ok(true);
        }
        if !token.starts_with("slot-") || token.contains(['/', '\\']) {
            return Ok(false);
        }
        let f = match File::open(self.dir.join(token)) {
            Ok(f) => f,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(false),
            Err(e) => return Err(e),
        };
        match f.try_lock_shared() {
            Ok(()) => Ok(false),
            Err(std::fs::TryLockError::WouldBlock) => Ok(true),
            Err(std::fs::TryLockError::Error(e)) => Err(e),
        }
    }
}

impl Drop for FileSlot {
    fn drop(&mut self) {
        // Removed before the lock goes (with the file): nobody sees a live name unlocked.
        let _ = std::fs::remove_file(self.dir.join(&self.name));
    }
}

/// The in-memory twin of the directory table, shared by the handles of one
/// [`crate::MemBackend`] file.
#[derive(Debug, Default)]
pub(crate) struct MemTable {
    slots: std::collections::BTreeMap<u64, u64>,
    next: u64,
    handles: usize,
    exclusive: bool,
}

/// A slot in a [`MemTable`].
#[derive(Debug)]
pub(crate) struct MemSlot {
    table: Arc<Mutex<MemTable>>,
    id: u64,
}

fn table(t: &Mutex<MemTable>) -> std::sync::MutexGuard<'_, MemTable> {
    t.lock().unwrap_or_else(|p| p.into_inner())
}

impl MemSlot {
    /// Registers in `t` as [`register`] does in a directory.
    pub(crate) fn register(t: &Arc<Mutex<MemTable>>, exclusive: bool) -> io::Result<MemSlot> {
        let mut s = table(t);
        if s.exclusive || (exclusive && s.handles > 0) {
            return Err(io::Error::from(io::ErrorKind::WouldBlock));
        }
        s.exclusive = exclusive;
        s.handles += 1;
        s.next += 1;
        let id = s.next;
        s.slots.insert(id, IDLE);
        Ok(MemSlot {
            table: Arc::clone(t),
            id,
        })
    }
}

impl ReaderSlot for MemSlot {
    fn publish(&self, txn: u64) -> io::Result<()> {
        table(&self.table).slots.insert(self.id, txn);
        Ok(())
    }

    fn token(&self) -> String {
        format!("mem-{}", self.id)
    }

    fn is_live(&self, token: &str) -> io::Result<bool> {
        let id = token
            .strip_prefix("mem-")
            .and_then(|t| t.parse::<u64>().ok());
        Ok(id.is_some_and(|id| table(&self.table).slots.contains_key(&id)))
    }

    fn oldest_other(&self) -> io::Result<u64> {
        let s = table(&self.table);
        Ok(s.slots
            .iter()
            .filter(|(id, _)| **id != self.id)
            .map(|(_, t)| *t)
            .min()
            .unwrap_or(IDLE))
    }
}

impl Drop for MemSlot {
    fn drop(&mut self) {
        let mut s = table(&self.table);
        s.slots.remove(&self.id);
        s.handles = s.handles.saturating_sub(1);
        s.exclusive = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slots_publish_and_dead_ones_are_reclaimed() {
        let d = std::env::temp_dir().join(format!("mocapdb-readers-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        let db = d.join("x.mocapdb");
        let a = register(&db, false, false).unwrap().unwrap();
        let b = register(&db, false, false).unwrap().unwrap();
        assert_eq!(a.oldest_other().unwrap(), IDLE);
        b.publish(7).unwrap();
        assert_eq!(a.oldest_other().unwrap(), 7);
        assert_eq!(
            b.oldest_other().unwrap(),
            IDLE,
            "a handle skips its own slot"
        );
        // A process that died leaves an unlocked slot with a stale value: it is ignored
        // and removed.
        std::fs::write(table_dir(&db).join("slot-1-2-3"), [0u8; 16]).unwrap();
        assert_eq!(a.oldest_other().unwrap(), 7);
        assert!(!table_dir(&db).join("slot-1-2-3").exists());
        // Compaction needs every other handle gone.
        assert_eq!(
            register(&db, true, false).unwrap_err().kind(),
            io::ErrorKind::WouldBlock
        );
        let gone = b.token();
        drop((a, b));
        let only = register(&db, true, false).unwrap().unwrap();
        assert_eq!(
            register(&db, false, false).unwrap_err().kind(),
            io::ErrorKind::WouldBlock,
            "no handle opens during a compaction"
        );
        assert!(!only.is_live(&gone).unwrap(), "a closed handle is not live");
        drop(only);
        std::fs::remove_dir_all(&d).unwrap();
    }
}
