//! The storage backend: the one seam between the database and the bytes it lives in.
//!
//! Everything the database does to its file goes through [`Backend`]: positional reads and
//! writes, length changes, syncs, and a read-only map of a prefix of the file. That makes it
//! the single fault-injection point: [`MemBackend`] is the in-memory twin used by tests, and
//! [`crate::sim::CrashBackend`] records unsynced writes so a test can "crash" at any I/O and
//! build every disk image a power cut could leave.

use crate::mmap::FileMap;
use crate::readers::{MemSlot, MemTable, ReaderSlot};
use std::fs::File;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard};

/// A read-only view of `[0, len)` of the file. Readers borrow page bytes from it without
/// copying; it stays valid for as long as it is held (the file never shrinks while open).
pub trait Mapping: Send + Sync {
    /// The mapped bytes. The start is aligned to at least 8 bytes.
    fn bytes(&self) -> &[u8];
    /// A hint that `range` of the bytes will be read soon: a file map starts reading the
    /// pages not in memory yet in one request. Out-of-range bytes and failures are ignored;
    /// the bytes read are the same either way.
    fn will_need(&self, range: std::ops::Range<usize>) {
        let _ = range;
    }
}

/// What the database needs from the medium it is stored on.
pub trait Backend: Send + Sync {
    /// Current length in bytes.
    fn len(&self) -> io::Result<u64>;
    /// True for a zero-length file.
    fn is_empty(&self) -> io::Result<bool> {
        Ok(self.len()? == 0)
    }
    /// Fills `buf` from `offset`; fails if the range is past the end.
    fn read_at(&self, offset: u64, buf: &mut [u8]) -> io::Result<()>;
    /// Writes `data` at `offset`, growing the file if needed.
    fn write_at(&self, offset: u64, data: &[u8]) -> io::Result<()>;
    /// Sets the length (growing with zeros).
    fn set_len(&self, len: u64) -> io::Result<()>;
    /// Makes every earlier write durable.
    fn sync(&self) -> io::Result<()>;
    /// A read-only view of `[0, len)`; `len` must not exceed the current length.
    fn map(&self, len: u64) -> io::Result<Arc<dyn Mapping>>;
    /// Takes the exclusive writer lock (fails at once with `WouldBlock` if held elsewhere).
    fn try_lock_exclusive(&self) -> io::Result<()>;
    /// Takes a shared lock (fails at once with `WouldBlock` if a writer holds it): what a
    /// reader holds for its life where it cannot keep a slot in the reader table.
    fn try_lock_shared(&self) -> io::Result<()>;
    /// Releases the lock of [`Backend::try_lock_exclusive`].
    fn unlock(&self) -> io::Result<()>;
    /// Registers a handle in the reader table ([`crate::readers`]); `exclusive` also requires
    /// that no other handle be registered (`WouldBlock` otherwise). `Ok(None)`: the table
    /// cannot be written here and `read_only` allows reading without it.
    fn register_reader(
        &self,
        exclusive: bool,
        read_only: bool,
    ) -> io::Result<Option<Box<dyn ReaderSlot>>>;
    /// False once the path this backend was opened from names another file (a compaction
    /// renamed its copy over it): writes here would be lost.
    fn is_current(&self) -> io::Result<bool> {
        Ok(true)
    }
}

/// A database file on disk: `pread`/`pwrite` for I/O, `memmap2` for reads.
///
/// Writes never go through a writable map: with a shared writable mapping the kernel may write
/// a half-built transaction back at any time, and an I/O error would surface as SIGBUS at an
/// arbitrary instruction. Readers map read-only, and only committed, immutable pages are read
/// through the map.
#[derive(Debug)]
pub struct FileBackend {
    file: File,
    path: PathBuf,
}

impl FileBackend {
    /// Opens (and with `create`, creates) a file for reading and writing.
    pub fn open(path: &Path, create: bool) -> io::Result<FileBackend> {
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(create)
            .truncate(false)
            .open(path)?;
        Ok(FileBackend {
            file,
            path: path.to_path_buf(),
        })
    }

    /// Opens a file read-only.
    pub fn open_read_only(path: &Path) -> io::Result<FileBackend> {
        Ok(FileBackend {
            file: File::open(path)?,
            path: path.to_path_buf(),
        })
    }
}

impl Backend for FileBackend {
    fn len(&self) -> io::Result<u64> {
        Ok(self.file.metadata()?.len())
    }

    fn read_at(&self, offset: u64, buf: &mut [u8]) -> io::Result<()> {
        use std::os::unix::fs::FileExt;
        self.file.read_exact_at(buf, offset)
    }

    fn write_at(&self, offset: u64, data: &[u8]) -> io::Result<()> {
        use std::os::unix::fs::FileExt;
        self.file.write_all_at(data, offset)
    }

    fn set_len(&self, len: u64) -> io::Result<()> {
        self.file.set_len(len)
    }

    fn sync(&self) -> io::Result<()> {
        self.file.sync_data()
    }

    fn map(&self, len: u64) -> io::Result<Arc<dyn Mapping>> {
        Ok(Arc::new(FileMap::new(&self.file, len)?))
    }

    fn try_lock_exclusive(&self) -> io::Result<()> {
        self.file.try_lock().map_err(lock_error)
    }

    fn try_lock_shared(&self) -> io::Result<()> {
        self.file.try_lock_shared().map_err(lock_error)
    }

    fn unlock(&self) -> io::Result<()> {
        self.file.unlock()
    }

    fn register_reader(
        &self,
        exclusive: bool,
        read_only: bool,
    ) -> io::Result<Option<Box<dyn ReaderSlot>>> {
        Ok(crate::readers::register(&self.path, exclusive, read_only)?
            .map(|s| Box::new(s) as Box<dyn ReaderSlot>))
    }

    fn is_current(&self) -> io::Result<bool> {
        use std::os::unix::fs::MetadataExt;
        let (a, b) = (self.file.metadata()?, std::fs::metadata(&self.path)?);
        Ok(a.dev() == b.dev() && a.ino() == b.ino())
    }
}

fn lock_error(e: std::fs::TryLockError) -> io::Error {
    match e {
        std::fs::TryLockError::WouldBlock => io::Error::from(io::ErrorKind::WouldBlock),
        std::fs::TryLockError::Error(e) => e,
    }
}

/// Bytes in 8-byte-aligned storage, so page structs and `f32` slices can be borrowed from it.
#[derive(Debug, Clone, Default)]
pub(crate) struct AlignedBytes {
    words: Vec<u64>,
    len: usize,
}

impl AlignedBytes {
    pub(crate) fn from_slice(bytes: &[u8]) -> AlignedBytes {
        let mut a = AlignedBytes::default();
        a.resize(bytes.len());
        a.as_mut()[..bytes.len()].copy_from_slice(bytes);
        a
    }

    pub(crate) fn resize(&mut self, len: usize) {
        self.words.resize(len.div_ceil(8), 0);
        if len < self.len {
            // Zero the tail of the last word so a later growth reads zeros.
            let bytes: &mut [u8] = bytemuck::cast_slice_mut(&mut self.words);
            bytes[len..].fill(0);
        }
        self.len = len;
    }

    pub(crate) fn as_ref(&self) -> &[u8] {
        &bytemuck::cast_slice(&self.words)[..self.len]
    }

    pub(crate) fn as_mut(&mut self) -> &mut [u8] {
        let len = self.len;
        &mut bytemuck::cast_slice_mut(&mut self.words)[..len]
    }

    pub(crate) fn len(&self) -> usize {
        self.len
    }
}

impl Mapping for AlignedBytes {
    fn bytes(&self) -> &[u8] {
        self.as_ref()
    }
}

/// The shared state of an in-memory file: its bytes and its lock holders.
#[derive(Debug, Default)]
struct MemFile {
    bytes: AlignedBytes,
    exclusive: bool,
    shared: usize,
}

/// An in-memory file, the test twin of [`FileBackend`]. Clones share the same bytes (like two
/// handles to one file) but each clone holds its own locks.
#[derive(Debug, Clone, Default)]
pub struct MemBackend {
    file: Arc<Mutex<MemFile>>,
    holds: Arc<Mutex<(bool, bool)>>,
    readers: Arc<Mutex<MemTable>>,
}

impl MemBackend {
    /// An empty in-memory file.
    pub fn new() -> MemBackend {
        MemBackend::default()
    }

    /// An in-memory file holding `bytes`.
    pub fn from_bytes(bytes: &[u8]) -> MemBackend {
        let m = MemBackend::default();
        m.state().bytes = AlignedBytes::from_slice(bytes);
        m
    }

    /// Another handle to the same bytes, holding no locks.
    pub fn reopen(&self) -> MemBackend {
        MemBackend {
            file: Arc::clone(&self.file),
            holds: Arc::default(),
            readers: Arc::clone(&self.readers),
        }
    }

    /// A copy of the bytes.
    pub fn to_vec(&self) -> Vec<u8> {
        self.state().bytes.as_ref().to_vec()
    }

    fn state(&self) -> MutexGuard<'_, MemFile> {
        self.file.lock().unwrap_or_else(|p| p.into_inner())
    }
}

impl Drop for MemBackend {
    fn drop(&mut self) {
        let holds = *self.holds.lock().unwrap_or_else(|p| p.into_inner());
        if Arc::strong_count(&self.holds) == 1 {
            let mut s = self.state();
            if holds.0 {
                s.exclusive = false;
            }
            if holds.1 {
                s.shared = s.shared.saturating_sub(1);
            }
        }
    }
}

fn past_end() -> io::Error {
    io::Error::new(
        io::ErrorKind::UnexpectedEof,
        "read past the end of the file",
    )
}

impl Backend for MemBackend {
    fn len(&self) -> io::Result<u64> {
        Ok(self.state().bytes.len() as u64)
    }

    fn read_at(&self, offset: u64, buf: &mut [u8]) -> io::Result<()> {
        let s = self.state();
        let start = usize::try_from(offset).map_err(|_| past_end())?;
        let end = start.checked_add(buf.len()).ok_or_else(past_end)?;
        let src = s.bytes.as_ref().get(start..end).ok_or_else(past_end)?;
        buf.copy_from_slice(src);
        Ok(())
    }

    fn write_at(&self, offset: u64, data: &[u8]) -> io::Result<()> {
        let mut s = self.state();
        let start = usize::try_from(offset).map_err(|_| past_end())?;
        let end = start + data.len();
        if end > s.bytes.len() {
            s.bytes.resize(end);
        }
        s.bytes.as_mut()[start..end].copy_from_slice(data);
        Ok(())
    }

    fn set_len(&self, len: u64) -> io::Result<()> {
        let len = usize::try_from(len).map_err(|_| past_end())?;
        self.state().bytes.resize(len);
        Ok(())
    }

    fn sync(&self) -> io::Result<()> {
        Ok(())
    }

    fn map(&self, len: u64) -> io::Result<Arc<dyn Mapping>> {
        let s = self.state();
        let len = usize::try_from(len).map_err(|_| past_end())?;
        let bytes = s.bytes.as_ref().get(..len).ok_or_else(past_end)?;
        Ok(Arc::new(AlignedBytes::from_slice(bytes)))
    }

    fn try_lock_exclusive(&self) -> io::Result<()> {
        let mut s = self.state();
        if s.exclusive || s.shared > 0 {
            return Err(io::Error::from(io::ErrorKind::WouldBlock));
        }
        s.exclusive = true;
        self.holds.lock().unwrap_or_else(|p| p.into_inner()).0 = true;
        Ok(())
    }

    fn try_lock_shared(&self) -> io::Result<()> {
        let mut s = self.state();
        if s.exclusive {
            return Err(io::Error::from(io::ErrorKind::WouldBlock));
        }
        s.shared += 1;
        self.holds.lock().unwrap_or_else(|p| p.into_inner()).1 = true;
        Ok(())
    }

    fn unlock(&self) -> io::Result<()> {
        let mut h = self.holds.lock().unwrap_or_else(|p| p.into_inner());
        if h.0 {
            self.state().exclusive = false;
            h.0 = false;
        }
        Ok(())
    }

    fn register_reader(
        &self,
        exclusive: bool,
        _read_only: bool,
    ) -> io::Result<Option<Box<dyn ReaderSlot>>> {
        Ok(Some(Box::new(MemSlot::register(&self.readers, exclusive)?)))
    }
}
