//! Motion file formats: BVH (read and write) and ASF/AMC (read).

pub mod amc;
pub mod asf;
mod bvh_reader;
mod bvh_writer;
mod inputs;
mod number;
mod scanner;
pub mod source;

pub use amc::{parse_amc, read_amc};
pub use asf::{AsfSkeleton, parse_asf, read_asf};
pub use bvh_reader::{BvhFile, BvhOptions, MAX_DEPTH, MAX_JOINTS, parse_bvh, read_bvh};
pub use bvh_writer::{to_bvh_string, write_bvh};
pub use inputs::{MOTION_EXTENSIONS, is_motion_file, motion_files};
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

/// Loads a BVH or AMC file by extension.
pub fn load(path: &Path, options: &LoadOptions) -> Result<Loaded> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let mut loaded = match ext.as_str() {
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
    if let (Some(fps), "bvh") = (options.fps, ext.as_str()) {
        loaded.motion.set_frame_time(1.0 / fps)?;
    }
    Ok(loaded)
}

/// [`load`] for many files, read in parallel. The answers keep the order of `paths`; on
/// failure the error is that of the first failing file in that order, as a serial loop would
/// report it.
pub fn load_all(paths: &[PathBuf], options: &LoadOptions) -> Result<Vec<Loaded>> {
    load_each(paths, options).into_iter().collect()
}

/// Reads every file in parallel, each to its motion or its error, in `paths`' order (what an
/// import that skips bad files needs).
pub fn load_each(paths: &[PathBuf], options: &LoadOptions) -> Vec<Result<Loaded>> {
    use rayon::prelude::*;
    paths.par_iter().map(|p| load(p, options)).collect()
}
