//! Motion file formats: BVH (read and write), ASF/AMC, FBX and glTF/GLB (read).

pub mod amc;
pub mod asf;
mod bvh_reader;
mod bvh_writer;
pub mod fbx;
mod glb_writer;
pub mod gltf;
mod inputs;
mod number;
mod scanner;
pub mod scene;
pub mod source;

pub use amc::{parse_amc, read_amc};
pub use asf::{AsfSkeleton, parse_asf, read_asf};
pub use bvh_reader::{BvhFile, BvhOptions, MAX_DEPTH, MAX_JOINTS, parse_bvh, read_bvh};
pub use bvh_writer::{to_bvh_string, write_bvh};
pub use glb_writer::{to_glb, write_glb};
pub use inputs::{
    MOTION_EXTENSIONS, SCENE_EXTENSIONS, is_motion_file, is_scene_file, motion_files, renamed,
};
pub use number::parse_f32;
pub use source::{MAX_FILE_BYTES, read_file};

use crate::error::{Error, Result};
use crate::model::motion::Motion;
use std::path::{Path, PathBuf};

/// Frame rate assumed for AMC files, which store none (CMU captured at 120 Hz).
pub const DEFAULT_AMC_FPS: f64 = 120.0;

/// Finds the ASF skeleton for an AMC file: the `.asf` in the same folder whose stem is the
/// longest prefix of the AMC's stem (`01.asf` for `01_01.amc`, `HDM_dg.asf` for
/// `HDM_dg_06-03_03_120.amc`), or the folder's only `.asf`.
pub fn find_asf_for(amc: &Path) -> Result<PathBuf> {
    let dir = amc
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let stem = amc
        .file_stem()
        .map(|s| s.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let entries = std::fs::read_dir(dir).map_err(|source| Error::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut asfs: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("asf")))
        .collect();
    asfs.sort();
    let prefix_len = |p: &PathBuf| {
        let s = p
            .file_stem()
            .map(|s| s.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        if stem.starts_with(&s) { s.len() } else { 0 }
    };
    let best = asfs
        .iter()
        .max_by_key(|p| prefix_len(p))
        .filter(|p| prefix_len(p) > 0);
    match (best, asfs.len()) {
        (Some(p), _) => Ok(p.clone()),
        (None, 1) => Ok(asfs[0].clone()),
        _ => Err(Error::Io {
            path: amc.to_path_buf(),
            source: std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!(
                    "no ASF skeleton found for this AMC file in {} ({} candidates); pass --asf FILE",
                    dir.display(),
                    asfs.len()
                ),
            ),
        }),
    }
}

/// What [`load`] read.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// The motion.
    pub motion: Motion,
    /// The ASF file used, for AMC input.
    pub asf: Option<PathBuf>,
    /// Warnings from the reader.
    pub warnings: Vec<String>,
}

/// Options for [`load`].
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    /// BVH reader options.
    pub bvh: BvhOptions,
    /// Skeleton for AMC files (found with [`find_asf_for`] if `None`).
    pub asf: Option<PathBuf>,
    /// Frame rate override (AMC default: [`DEFAULT_AMC_FPS`]; BVH: the header's).
    pub fps: Option<f64>,
}

/// Loads a file holding one motion (BVH, AMC, or an FBX or glTF file with one take); a
/// file with several takes is an error that names them (see [`load_motions`]).
pub fn load(path: &Path, options: &LoadOptions) -> Result<Loaded> {
    let mut all = load_motions(path, options)?;
    if all.len() == 1 {
        return Ok(all.remove(0));
    }
    let names: Vec<&str> = all.iter().map(|l| l.motion.name()).collect();
    Err(Error::Request(format!(
        "{} holds {} takes ({}): import it to store each as its own motion",
        path.display(),
        all.len(),
        names.join(", ")
    )))
}

/// Loads every motion of a file, by extension: BVH and AMC hold one; FBX one per take
/// (animation stack), glTF/GLB one per animation and skin, named `stem/take` when a file
/// holds several (docs/design.md, "FBX and glTF").
pub fn load_motions(path: &Path, options: &LoadOptions) -> Result<Vec<Loaded>> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let scene = |motions: Vec<Motion>| {
        motions
            .into_iter()
            .map(|motion| Loaded {
                motion,
                asf: None,
                warnings: Vec::new(),
            })
            .collect()
    };
    match ext.as_str() {
        "fbx" => Ok(scene(fbx::read_fbx(path, options.fps)?)),
        "gltf" | "glb" => Ok(scene(gltf::read_gltf(path, options.fps)?)),
        _ => load_one(path, options, &ext).map(|l| vec![l]),
    }
}

/// Loads a BVH or AMC file.
fn load_one(path: &Path, options: &LoadOptions, ext: &str) -> Result<Loaded> {
    let mut loaded = match ext {
        "amc" => {
            let asf_path = match &options.asf {
                Some(p) => p.clone(),
                None => find_asf_for(path)?,
            };
            let asf = read_asf(&asf_path)?;
            let fps = options.fps.unwrap_or(DEFAULT_AMC_FPS);
            let motion = read_amc(path, &asf, fps)?;
            let mut warnings = Vec::new();
            if options.fps.is_none() {
                warnings.push(format!(
                    "AMC stores no frame rate: assumed {DEFAULT_AMC_FPS} fps (set it with --fps)"
                ));
            }
            Loaded {
                motion,
                asf: Some(asf_path),
                warnings,
            }
        }
        _ => {
            let b = read_bvh(path, options.bvh)?;
            Loaded {
                motion: b.motion,
                asf: None,
                warnings: b.warnings,
            }
        }
    };
    if let (Some(fps), "bvh") = (options.fps, ext) {
        loaded.motion.set_frame_time(1.0 / fps)?;
    }
    Ok(loaded)
}

/// [`load_motions`] for many files, read in parallel, flattened: the motions keep the
/// order of `paths`; on failure the error is that of the first failing file in that order,
/// as a serial loop would report it.
pub fn load_all(paths: &[PathBuf], options: &LoadOptions) -> Result<Vec<Loaded>> {
    let each: Result<Vec<Vec<Loaded>>> = load_each(paths, options).into_iter().collect();
    Ok(each?.into_iter().flatten().collect())
}

/// Reads every file in parallel, each to its motions or its error, in `paths`' order (what
/// an import that skips bad files needs).
pub fn load_each(paths: &[PathBuf], options: &LoadOptions) -> Vec<Result<Vec<Loaded>>> {
    use rayon::prelude::*;
    paths.par_iter().map(|p| load_motions(p, options)).collect()
}

/// What [`load_named`] read of a list of files.
#[derive(Debug, Default)]
pub struct LoadedFiles {
    /// Every motion of every file read, in file order.
    pub motions: Vec<Motion>,
    /// The readers' warnings, each as `path: warning`.
    pub warnings: Vec<String>,
    /// The files that failed to read (only with `keep_going`), with their errors.
    pub failed: Vec<(PathBuf, Error)>,
}

/// Reads `files` in parallel for an import: every motion of each, in file order, named after
/// its file's stem or, with `name`, [`renamed`] to it. With `keep_going` a file that fails is
/// recorded and left out; otherwise the first failure in file order is the error. The one
/// loop behind `mocapdb import`, the `IMPORT` statement and the Python package.
pub fn load_named(
    files: &[PathBuf],
    options: &LoadOptions,
    name: Option<&str>,
    keep_going: bool,
) -> Result<LoadedFiles> {
    let mut out = LoadedFiles::default();
    for (f, all) in files.iter().zip(load_each(files, options)) {
        let all = match all {
            Ok(all) => all,
            Err(e) if keep_going => {
                out.failed.push((f.clone(), e));
                continue;
            }
            Err(e) => return Err(e),
        };
        let stem = f.file_stem().map(|s| s.to_string_lossy().into_owned());
        for l in all {
            out.warnings
                .extend(l.warnings.iter().map(|w| format!("{}: {w}", f.display())));
            let mut m = l.motion;
            if let (Some(n), Some(stem)) = (name, &stem) {
                let new = renamed(m.name(), stem, n);
                m.set_name(new);
            }
            out.motions.push(m);
        }
    }
    Ok(out)
}
