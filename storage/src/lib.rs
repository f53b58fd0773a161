//! # mocapdb-storage
//!
//! The single-file storage engine of mocapdb: checksummed 4 KiB pages, crash-safe
//! copy-on-write commits with two meta slots, free-space reuse gated by live snapshots, a
//! hand-written paged R-tree (R* insertion, condense-tree deletion, STR bulk load, range and
//! best-first search), contiguous checksummed blobs readable zero-copy as `&[f32]`, and a
//! catalog of named records. It knows nothing about motion capture.
//!
//! Everything the database does to its file goes through the [`Backend`] trait, the one
//! fault-injection point: [`FileBackend`] (pread/pwrite plus a read-only mmap),
//! [`MemBackend`] (tests) and [`sim::CrashBackend`] (power-cut simulation).
//!
//! ```
//! use mocapdb_storage::{Database, MemBackend, Record};
//! let db = Database::create_with(Box::new(MemBackend::new())).unwrap();
//! let mut w = db.begin_write().unwrap();
//! let curve = w.write_f32_blob(&[1.0, 2.0, 3.0]).unwrap();
//! w.put_record("walk_01", &Record { data: b"meta".to_vec(), blobs: vec![curve] }).unwrap();
//! w.commit().unwrap();
//! let r = db.begin_read();
//! let rec = r.get_record("walk_01").unwrap().unwrap();
//! assert_eq!(r.blob_f32(rec.blobs[0]).unwrap(), &[1.0, 2.0, 3.0]);
//! ```

pub mod backend;
pub mod blob;
pub mod catalog;
pub mod check;
pub mod compact;
pub mod db;
pub mod error;
pub mod format;
pub mod freelist;
#[allow(unsafe_code)]
mod mmap;
pub mod page;
pub mod readers;
pub mod rtree;
pub mod sim;

pub use backend::{Backend, FileBackend, MemBackend};
pub use blob::{BlobId, LazyF32, MappedF32};
pub use catalog::{CatalogEntry, Record, RecordRef};
pub use check::{Problem, Report, check};
pub use db::{Database, ReadTxn, WriteTxn};
pub use error::{Error, PageId, Result};
pub use rtree::{BestFirst, NodeRef, Payload, Query, Rect, RectRef, TreeShape};
