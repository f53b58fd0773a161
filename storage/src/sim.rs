//! A crash-simulating backend for tests (SQLite `test6.c` and redb's crash-consistency tests
//! in spirit).
//!
//! [`CrashBackend`] keeps the *durable* image (what a sync has made permanent) and the list
//! of writes issued since the last sync. It can be told to fail at the N-th I/O operation
//! ("the power goes out here"); from then on every operation fails. [`CrashBackend::crash_image`]
//! then builds one disk image such a power cut could leave: the durable bytes plus a random
//! subset of the unsynced writes, applied in random order, some torn at 512-byte sector
//! granularity. Reopening that image must give the last committed state.

use crate::backend::{AlignedBytes, Backend, Mapping, MemBackend};
use std::io;
use std::sync::{Arc, Mutex, MutexGuard};

const SECTOR: usize = 512;

#[derive(Debug, Clone)]
enum Pending {
    Write { offset: u64, data: Vec<u8> },
    SetLen(u64),
}

#[derive(Debug, Default)]
struct State {
    durable: AlignedBytes,
    current: AlignedBytes,
    pending: Vec<Pending>,
    ops: u64,
    fail_at: Option<u64>,
    crashed: bool,
    torn: u64,
}

/// A backend that can lose power at any I/O. Clones share the simulated disk but are separate
/// handles: each holds its own locks, released when it is dropped.
#[derive(Debug, Default)]
pub struct CrashBackend {
    state: Arc<Mutex<State>>,
    locks: MemBackend,
}

/// A tiny deterministic generator for choosing crash images.
#[derive(Debug, Clone)]
pub struct SimRng(u64);

impl SimRng {
    /// A generator for `seed`.
    pub fn new(seed: u64) -> SimRng {
        SimRng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }

    /// Next 64 random bits (xorshift64*).
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// Uniform in `[0, n)`.
    pub fn below(&mut self, n: u64) -> u64 {
        if n == 0 { 0 } else { self.next_u64() % n }
    }
}

impl Clone for CrashBackend {
    fn clone(&self) -> CrashBackend {
        CrashBackend {
            state: Arc::clone(&self.state),
            locks: self.locks.reopen(),
        }
    }
}

impl CrashBackend {
    /// An empty simulated disk.
    pub fn new() -> CrashBackend {
        CrashBackend::default()
    }

    /// A simulated disk whose durable and current contents are `bytes`.
    pub fn from_bytes(bytes: &[u8]) -> CrashBackend {
        let b = CrashBackend::default();
        {
            let mut s = b.lock();
            s.durable = AlignedBytes::from_slice(bytes);
            s.current = AlignedBytes::from_slice(bytes);
        }
        b
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Fails the `n`-th I/O operation from now (0 = the next one) and every one after it.
    pub fn fail_after(&self, n: u64) {
        let mut s = self.lock();
        s.fail_at = Some(s.ops + n);
    }

    /// Number of I/O operations (writes, length changes, syncs) issued so far.
    pub fn ops(&self) -> u64 {
        self.lock().ops
    }

    /// True once the simulated power cut has happened.
    pub fn crashed(&self) -> bool {
        self.lock().crashed
    }

    /// Torn writes produced by [`Self::crash_image`] so far.
    pub fn torn_writes(&self) -> u64 {
        self.lock().torn
    }

    /// The bytes reads currently see (durable plus unsynced writes).
    pub fn current(&self) -> Vec<u8> {
        self.lock().current.as_ref().to_vec()
    }

    /// One disk image a power cut at this moment could leave (see the module docs).
    pub fn crash_image(&self, rng: &mut SimRng) -> Vec<u8> {
        let mut s = self.lock();
        let mut img = s.durable.as_ref().to_vec();
        let mut pending = s.pending.clone();
        // Random order: unsynced writes reach the platter in any order.
        for i in (1..pending.len()).rev() {
            pending.swap(i, rng.below(i as u64 + 1) as usize);
        }
        let mut torn = 0;
        for op in pending {
            // Each unsynced write is lost, lands whole, or lands torn (some sectors only).
            let fate = rng.below(3);
            if fate == 0 {
                continue;
            }
            let tear = fate == 2 && matches!(op, Pending::Write { .. });
            if tear {
                torn += 1;
            }
            match op {
                Pending::SetLen(len) => img.resize(len as usize, 0),
                Pending::Write { offset, data } => {
                    let off = offset as usize;
                    if img.len() < off + data.len() {
                        img.resize(off + data.len(), 0);
                    }
                    for (k, sector) in data.chunks(SECTOR).enumerate() {
                        if tear && rng.below(2) == 0 {
                            continue;
                        }
                        let at = off + k * SECTOR;
                        img[at..at + sector.len()].copy_from_slice(sector);
                    }
                }
            }
        }
        s.torn += torn;
        img
    }

    fn op(&self) -> io::Result<MutexGuard<'_, State>> {
        let mut s = self.lock();
        if s.crashed || s.fail_at.is_some_and(|f| s.ops >= f) {
            s.crashed = true;
            return Err(io::Error::other("simulated power failure"));
        }
        s.ops += 1;
        Ok(s)
    }
}

impl Backend for CrashBackend {
    fn len(&self) -> io::Result<u64> {
        Ok(self.lock().current.len() as u64)
    }

    fn read_at(&self, offset: u64, buf: &mut [u8]) -> io::Result<()> {
        let s = self.lock();
        let start = offset as usize;
        let src = s
            .current
            .as_ref()
            .get(start..start + buf.len())
            .ok_or_else(|| io::Error::from(io::ErrorKind::UnexpectedEof))?;
        buf.copy_from_slice(src);
        Ok(())
    }

    fn write_at(&self, offset: u64, data: &[u8]) -> io::Result<()> {
        let mut s = self.op()?;
        let end = offset as usize + data.len();
        if end > s.current.len() {
            s.current.resize(end);
        }
        s.current.as_mut()[offset as usize..end].copy_from_slice(data);
        s.pending.push(Pending::Write {
            offset,
            data: data.to_vec(),
        });
        Ok(())
    }

    fn set_len(&self, len: u64) -> io::Result<()> {
        let mut s = self.op()?;
        s.current.resize(len as usize);
        s.pending.push(Pending::SetLen(len));
        Ok(())
    }

    fn sync(&self) -> io::Result<()> {
        let mut s = self.op()?;
        s.durable = s.current.clone();
        s.pending.clear();
        Ok(())
    }

    fn map(&self, len: u64) -> io::Result<Arc<dyn Mapping>> {
        let s = self.lock();
        let bytes = s
            .current
            .as_ref()
            .get(..len as usize)
            .ok_or_else(|| io::Error::from(io::ErrorKind::UnexpectedEof))?;
        Ok(Arc::new(AlignedBytes::from_slice(bytes)))
    }

    fn try_lock_exclusive(&self) -> io::Result<()> {
        self.locks.try_lock_exclusive()
    }

    fn try_lock_shared(&self) -> io::Result<()> {
        self.locks.try_lock_shared()
    }

    fn unlock(&self) -> io::Result<()> {
        self.locks.unlock()
    }

    fn register_reader(
        &self,
        exclusive: bool,
        read_only: bool,
    ) -> io::Result<Option<Box<dyn crate::readers::ReaderSlot>>> {
        self.locks.register_reader(exclusive, read_only)
    }
}
