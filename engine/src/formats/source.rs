//! Reading a motion file whole, bounded: only regular files, and at most [`MAX_FILE_BYTES`]
//! of them. A path from a query (`MATCH '/dev/zero'[0:10]`, `IMPORT '/proc/kmsg'`) must not
//! read for ever or exhaust memory.

use crate::error::{Error, Result};
use std::io::Read;
use std::path::Path;

/// The largest motion file read (4 GiB: a BVH of about 100 M values; the largest shared take
/// is 39 MB).
pub const MAX_FILE_BYTES: u64 = 4 << 30;

/// The bytes of the regular file at `path`, refusing devices, pipes, directories and files
/// over [`MAX_FILE_BYTES`] (also one that grows past it while it is read).
pub fn read_file(path: &Path) -> Result<Vec<u8>> {
    read_file_limited(path, MAX_FILE_BYTES)
}

pub(crate) fn read_file_limited(path: &Path, limit: u64) -> Result<Vec<u8>> {
    let io = |source: std::io::Error| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let refuse = |why: String| io(std::io::Error::new(std::io::ErrorKind::InvalidInput, why));
    let (file, len) = open_limited(path, limit)?;
    let mut bytes = Vec::with_capacity(len as usize);
    file.take(limit + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > limit {
        return Err(refuse(format!(
            "the file grew past the {limit}-byte limit of a motion file while it was read"
        )));
    }
    Ok(bytes)
}

/// The regular file at `path` opened for reading, and its length; refused as
/// [`read_file`] refuses. A reader that streams the file takes at most
/// [`MAX_FILE_BYTES`] of it (`Read::take`).
pub fn open_regular(path: &Path) -> Result<(std::fs::File, u64)> {
    open_limited(path, MAX_FILE_BYTES)
}

fn open_limited(path: &Path, limit: u64) -> Result<(std::fs::File, u64)> {
    let io = |source: std::io::Error| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let refuse = |why: String| io(std::io::Error::new(std::io::ErrorKind::InvalidInput, why));
    let file = std::fs::File::open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    if !meta.is_file() {
        return Err(refuse(
            "not a regular file (a device, a pipe or a directory): motion files are read from regular files only".into(),
        ));
    }
    if meta.len() > limit {
        return Err(refuse(format!(
            "the file is {} bytes, over the {limit}-byte limit of a motion file",
            meta.len()
        )));
    }
    Ok((file, meta.len()))
}

/// A reader that hashes what passes through it (SHA-256) and counts it: a streamed file's
/// [`crate::model::motion::Source`] without a second pass.
pub(crate) struct Hashing<R> {
    inner: R,
    hasher: sha2::Sha256,
    bytes: u64,
}

impl<R: std::io::Read> Hashing<R> {
    pub(crate) fn new(inner: R) -> Hashing<R> {
        use sha2::Digest;
        Hashing {
            inner,
            hasher: sha2::Sha256::new(),
            bytes: 0,
        }
    }

    /// The source record of what was read, under `path`.
    pub(crate) fn source(self, path: &Path) -> crate::model::motion::Source {
        use sha2::Digest;
        crate::model::motion::Source {
            path: shown_path(path),
            sha256: hex(&self.hasher.finalize()),
            bytes: self.bytes,
        }
    }
}

impl<R: std::io::Read> std::io::Read for Hashing<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        use sha2::Digest;
        let n = self.inner.read(buf)?;
        self.hasher.update(&buf[..n]);
        self.bytes += n as u64;
        Ok(n)
    }
}

/// The source record of a file read whole.
pub(crate) fn source_of(path: &Path, bytes: &[u8]) -> crate::model::motion::Source {
    use sha2::Digest;
    crate::model::motion::Source {
        path: shown_path(path),
        sha256: hex(&sha2::Sha256::digest(bytes)),
        bytes: bytes.len() as u64,
    }
}

/// The canonical (absolute) path where it can be had: a relative path means nothing later.
fn shown_path(path: &Path) -> String {
    std::fs::canonicalize(path)
        .unwrap_or_else(|_| path.to_path_buf())
        .display()
        .to_string()
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_directories_and_oversized_files_are_refused() {
        for p in ["/dev/zero", "/dev/null", "/"] {
            let e = read_file(Path::new(p)).unwrap_err().to_string();
            assert!(e.contains("not a regular file"), "{p}: {e}");
        }
        let d = std::env::temp_dir().join(format!("mocapdb-source-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let f = d.join("big.bvh");
        std::fs::write(&f, vec![b'x'; 100]).unwrap();
        assert_eq!(read_file_limited(&f, 100).unwrap().len(), 100);
        let e = read_file_limited(&f, 99).unwrap_err().to_string();
        assert!(e.contains("over the 99-byte limit"), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }
}
