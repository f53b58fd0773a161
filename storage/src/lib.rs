//! # mocapdb-storage
//!
//! The single-file storage engine of mocapdb: checksummed pages on a memory map, crash-safe
//! copy-on-write commits, a hand-written paged R-tree, curve blobs and a catalog. It knows
//! nothing about motion capture.
//!
//! Status: not yet implemented. This crate is the workspace slot the storage issue fills; it
//! deliberately exports nothing so that no other crate can come to depend on a placeholder.
