//! The motion files an import names: files as given, directories searched for every file
//! of a format this crate reads. One list of extensions, so the CLI, the `IMPORT` statement
//! and the Python package agree on what a directory holds.

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// File extensions (lower case) that a directory search picks up.
pub const MOTION_EXTENSIONS: &[&str] = &["bvh", "amc", "fbx", "gltf", "glb"];

/// Extensions of scene formats, whose files may hold several takes (motions `stem/take`).
pub const SCENE_EXTENSIONS: &[&str] = &["fbx", "gltf", "glb"];

/// Whether `path` is a scene format's (FBX, glTF), which may hold several takes.
pub fn is_scene_file(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| SCENE_EXTENSIONS.iter().any(|m| e.eq_ignore_ascii_case(m)))
}

/// Whether `path`'s extension is one of [`MOTION_EXTENSIONS`] (in any case).
pub fn is_motion_file(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| MOTION_EXTENSIONS.iter().any(|m| e.eq_ignore_ascii_case(m)))
}

/// The name of a motion read from a file whose stem is `stem`, imported under `new`
/// instead (`--as`): `stem` becomes `new`, and a scene file's `stem/take` becomes
/// `new/take`.
pub fn renamed(motion: &str, stem: &str, new: &str) -> String {
    match motion.strip_prefix(stem) {
        Some("") => new.to_string(),
        Some(rest) if rest.starts_with('/') => format!("{new}{rest}"),
        _ => new.to_string(),
    }
}

/// The files of `inputs`: each file as given, and each directory's motion files,
/// recursively, in name order. A directory holding none is an error (a mistyped path
/// should not import nothing quietly).
///
/// ```
/// # let dir = std::env::temp_dir().join(format!("mocapdb-doc-inputs-{}", std::process::id()));
/// # std::fs::create_dir_all(dir.join("sub")).unwrap();
/// # std::fs::write(dir.join("sub/b.bvh"), "").unwrap();
/// # std::fs::write(dir.join("a.bvh"), "").unwrap();
/// # std::fs::write(dir.join("notes.txt"), "").unwrap();
/// let files = mocapdb::formats::motion_files(&[dir.clone()])?;
/// assert_eq!(files, [dir.join("a.bvh"), dir.join("sub/b.bvh")]);
/// # std::fs::remove_dir_all(&dir).unwrap();
/// # Ok::<(), mocapdb::Error>(())
/// ```
pub fn motion_files(inputs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in inputs {
        if p.is_dir() {
            let start = out.len();
            walk(p, &mut out)?;
            out[start..].sort();
            if out.len() == start {
                return Err(Error::Request(format!(
                    "{}: the directory holds no motion file ({})",
                    p.display(),
                    MOTION_EXTENSIONS
                        .iter()
                        .map(|e| format!(".{e}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                )));
            }
        } else {
            out.push(p.clone());
        }
    }
    Ok(out)
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
    let io = |source| Error::Io {
        path: dir.to_path_buf(),
        source,
    };
    for entry in std::fs::read_dir(dir).map_err(io)? {
        let entry = entry.map_err(io)?;
        let kind = entry.file_type().map_err(io)?;
        let p = entry.path();
        if kind.is_dir() {
            walk(&p, out)?;
        } else if kind.is_file() && is_motion_file(&p) {
            out.push(p);
        }
    }
    Ok(())
}
