//! Pictures of motion: a contact sheet of a query beside its matches, and before/after
//! pictures of an edit, as PNG or SVG; the same rows playing in step as GIF or APNG
//! ([`mod@animation`]).
//!
//! A sheet has one row per clip (the query first). Each row is a strip of stick figures at
//! aligned frames, and a label (motion, range, score, cluster). Below the rows, one plot per
//! chosen channel overlays the rows' curves on the query's time axis. Rows are aligned through
//! the DTW path of the search: the figure in column `k` of a match row is the match frame the
//! path pairs with the query frame of column `k`, so the columns show the same moment of
//! each motion. [`canvas`] is the display list; [`png`] rasterises it with tiny-skia and
//! [`svg`] writes it as text, so both formats hold the same shapes at the same pixels.

pub mod animation;
pub mod canvas;
pub mod curves;
pub mod png;
pub mod rows;
pub mod sheet;
pub mod svg;

pub use animation::{Animation, animation, write_animation};
pub use canvas::{Canvas, Rgb, Shape};
pub use sheet::{Row, Sheet, SheetOptions, project, sheet};

use crate::error::{Error, Result};
use std::path::Path;

/// The lower-case extension of `path` (empty if none): it picks the picture's format.
pub fn extension(path: &Path) -> String {
    path.extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default()
}

/// Writes a picture's bytes, the path named in the error.
pub(crate) fn save(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes a canvas to `path`, as PNG or SVG by the extension.
pub fn write(canvas: &Canvas, path: &Path) -> Result<()> {
    let bytes = match extension(path).as_str() {
        "png" => png::encode(canvas)?,
        "svg" => svg::encode(canvas).into_bytes(),
        _ => {
            return Err(Error::Request(format!(
                "{}: a picture is written as .png or .svg (or played as .gif or .apng)",
                path.display()
            )));
        }
    };
    save(path, &bytes)
}
