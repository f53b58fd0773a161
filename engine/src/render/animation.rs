//! Playback: the query and its matches moving in step, as an animated GIF or APNG.
//!
//! Each row of a sheet (see [`super::sheet::Row`]) becomes one labelled cell of a grid, at
//! most [`GRID_COLUMNS`] wide. Frame `k` of the animation shows every row at step `k` of the
//! reference (query) time axis, so a match plays through the DTW alignment: where the path
//! holds a match frame over several query frames the match pauses there, where it skips,
//! the match hurries. Frames advance at the query's frame rate; GIF viewers clamp delays
//! under 2/100 s, so above 50 fps every `stride`-th step is drawn (and long clips are thinned
//! to at most [`MAX_FRAMES`] pictures), each frame lasting `stride` query frames.
//!
//! Geometry (pixels): a [`HEADER_H`] band for the frame counter under the top margin, then
//! cells of [`GRID_CELL_W`] x ([`GRID_LABEL_H`] + `CELL_H`). The figure of row `r` is drawn by
//! [`super::sheet::project`] in the cell whose top-left corner is
//! `(MARGIN + (r % cols) * GRID_CELL_W + (GRID_CELL_W - CELL_W) / 2,
//!   MARGIN + HEADER_H + (r / cols) * (GRID_LABEL_H + GRID_FIGURE_H) + GRID_LABEL_H)`.

use super::canvas::{Canvas, Rgb, Shape};
use super::png::rasterise;
use super::sheet::{Figures, MARGIN, Row, fit, frame_at, row_color};
use crate::error::{Error, Result};
use std::collections::HashMap;
use std::path::Path;

/// The most rows an animation holds.
pub const MAX_ROWS: usize = 16;
/// The most pictures an animation holds; longer clips are thinned.
pub const MAX_FRAMES: usize = 600;
/// The most cells side by side.
pub const GRID_COLUMNS: usize = 4;
/// Width of one cell.
pub const GRID_CELL_W: f32 = 220.0;
/// Height of a cell's label, above its figure.
pub const GRID_LABEL_H: f32 = 40.0;
/// Height of a cell's figure, below its label.
pub const GRID_FIGURE_H: f32 = 220.0;
/// Height of the frame-counter band.
pub const HEADER_H: f32 = 24.0;
/// The shortest delay GIF viewers honour, in seconds.
const MIN_DELAY: f64 = 0.02;

/// A laid-out animation.
#[derive(Debug, Clone, PartialEq)]
pub struct Animation {
    /// One picture per drawn step.
    pub frames: Vec<Canvas>,
    /// The reference step each picture shows.
    pub steps: Vec<usize>,
    /// Reference steps per picture.
    pub stride: usize,
    /// How long each picture lasts, in seconds.
    pub delay: f64,
}

/// The origin of row `r`'s cell (its label's top-left corner) in a grid `cols` wide.
pub fn cell_origin(r: usize, cols: usize) -> (f32, f32) {
    (
        MARGIN + (r % cols) as f32 * GRID_CELL_W,
        MARGIN + HEADER_H + (r / cols) as f32 * (GRID_LABEL_H + GRID_FIGURE_H),
    )
}

/// Lays out the animation of `rows` (the first is the reference) at the reference's rate.
pub fn animation(rows: &[Row]) -> Result<Animation> {
    let reference = rows
        .first()
        .ok_or_else(|| Error::Request("nothing to render".into()))?;
    if rows.len() > MAX_ROWS {
        return Err(Error::Request(format!(
            "{} clips is more than an animation holds ({MAX_ROWS}): render fewer matches \
             (LIMIT), or write a .png contact sheet",
            rows.len()
        )));
    }
    let n = reference.times.len();
    if n == 0 || rows.iter().any(|r| r.times.len() != n) {
        return Err(Error::Request(
            "every row needs one time per reference frame".into(),
        ));
    }
    let frame_time = reference.motion.frame_time();
    let stride = ((MIN_DELAY / frame_time).ceil() as usize)
        .max(n.div_ceil(MAX_FRAMES))
        .max(1);
    let cols = rows.len().min(GRID_COLUMNS);
    let lines = rows.len().div_ceil(cols);
    let width = 2.0 * MARGIN + cols as f32 * GRID_CELL_W;
    let height = 2.0 * MARGIN + HEADER_H + lines as f32 * (GRID_LABEL_H + GRID_FIGURE_H);
    let figures: Vec<Figures> = rows.iter().map(Figures::of).collect::<Result<_>>()?;
    let ghosts: Vec<Option<Figures>> = rows
        .iter()
        .map(|r| r.before.as_deref().map(Figures::of).transpose())
        .collect::<Result<_>>()?;
    let steps: Vec<usize> = (0..n).step_by(stride).collect();
    let frames = steps
        .iter()
        .map(|&i| {
            let mut shapes = vec![Shape::Text {
                at: (MARGIN, MARGIN + 4.0),
                text: format!("frame {} of {}  {:.2} s", i + 1, n, i as f64 * frame_time),
                color: Rgb::BLACK,
            }];
            for (r, row) in rows.iter().enumerate() {
                cell(
                    &mut shapes,
                    r,
                    cols,
                    row,
                    i,
                    &figures[r],
                    ghosts[r].as_ref(),
                );
            }
            Canvas {
                width: width.ceil() as u32,
                height: height.ceil() as u32,
                shapes,
            }
        })
        .collect();
    Ok(Animation {
        frames,
        steps,
        stride,
        delay: stride as f64 * frame_time,
    })
}

fn cell(
    shapes: &mut Vec<Shape>,
    r: usize,
    cols: usize,
    row: &Row,
    i: usize,
    figures: &Figures,
    ghost: Option<&Figures>,
) {
    let color = row_color(r);
    let (x, y) = cell_origin(r, cols);
    for (l, line) in row.label.iter().take(3).enumerate() {
        shapes.push(Shape::Text {
            at: (x + 4.0, y + 4.0 + 12.0 * l as f32),
            text: fit(line, ((GRID_CELL_W - 8.0) / 8.0) as usize),
            color,
        });
    }
    let figure = (x, y + GRID_LABEL_H);
    let size = (GRID_CELL_W, GRID_FIGURE_H);
    shapes.push(Shape::Frame {
        at: (x + 1.0, figure.1 + 1.0),
        size: (GRID_CELL_W - 2.0, GRID_FIGURE_H - 2.0),
        color: Rgb(230, 230, 230),
    });
    if let (Some(g), Some(before)) = (ghost, row.before.as_deref()) {
        g.draw_in(shapes, frame_at(before, i), figure, size, Rgb::GREY);
    }
    let frame = frame_at(row, i);
    figures.draw_in(shapes, frame, figure, size, color);
    shapes.push(Shape::Text {
        at: (x + 4.0, figure.1 + 4.0),
        text: format!("{frame}"),
        color: Rgb(150, 150, 150),
    });
}

/// Writes the animation of `rows` to `path`, as GIF or APNG by the extension; returns it.
pub fn write_animation(rows: &[Row], path: &Path) -> Result<Animation> {
    let a = animation(rows)?;
    let bytes = match super::extension(path).as_str() {
        "gif" => gif(&a)?,
        "apng" => apng(&a)?,
        _ => {
            return Err(Error::Request(format!(
                "{}: an animation is written as .gif or .apng",
                path.display()
            )));
        }
    };
    super::save(path, &bytes)?;
    Ok(a)
}

fn encoding(e: impl std::fmt::Display) -> Error {
    Error::Request(format!("cannot encode the animation: {e}"))
}

/// One palette for every frame: each colour drawn, blended with the white background at
/// four strengths (anti-aliased edges), plus white; pixels take the nearest entry.
fn palette(a: &Animation) -> Vec<Rgb> {
    let mut base: Vec<Rgb> = Vec::new();
    for c in a.frames.iter().flat_map(|f| &f.shapes).map(|s| match s {
        Shape::Line { color, .. }
        | Shape::Polyline { color, .. }
        | Shape::Dot { color, .. }
        | Shape::Frame { color, .. }
        | Shape::Text { color, .. } => *color,
    }) {
        if !base.contains(&c) {
            base.push(c);
        }
    }
    let levels: &[f32] = if base.len() <= 63 {
        &[1.0, 0.75, 0.5, 0.25]
    } else {
        &[1.0, 0.5]
    };
    let mut out = vec![Rgb::WHITE];
    for c in base {
        for &t in levels {
            let mix = |v: u8| (f32::from(v) * t + 255.0 * (1.0 - t)).round() as u8;
            let p = Rgb(mix(c.0), mix(c.1), mix(c.2));
            if out.len() < 256 && !out.contains(&p) {
                out.push(p);
            }
        }
    }
    out
}

fn nearest(palette: &[Rgb], p: [u8; 3]) -> u8 {
    let d = |c: &Rgb| {
        let e = |a: u8, b: u8| (i32::from(a) - i32::from(b)).pow(2);
        e(c.0, p[0]) + e(c.1, p[1]) + e(c.2, p[2])
    };
    (0..palette.len())
        .min_by_key(|&k| d(&palette[k]))
        .map_or(0, |k| k as u8)
}

fn gif(a: &Animation) -> Result<Vec<u8>> {
    let first = a
        .frames
        .first()
        .ok_or_else(|| Error::Request("an animation of no frames".into()))?;
    let (w, h) = (
        u16::try_from(first.width).map_err(encoding)?,
        u16::try_from(first.height).map_err(encoding)?,
    );
    let palette = palette(a);
    let flat: Vec<u8> = palette.iter().flat_map(|c| [c.0, c.1, c.2]).collect();
    let mut out = Vec::new();
    {
        let mut encoder = gif::Encoder::new(&mut out, w, h, &flat).map_err(encoding)?;
        encoder
            .set_repeat(gif::Repeat::Infinite)
            .map_err(encoding)?;
        let mut cache: HashMap<[u8; 3], u8> = HashMap::new();
        // Delays are whole hundredths: carry the rounding so the total time stays right.
        let mut due = 0.0;
        let mut shown = 0u64;
        for canvas in &a.frames {
            let pm = rasterise(canvas)?;
            let indices: Vec<u8> = pm
                .data()
                .chunks_exact(4)
                .map(|p| {
                    let rgb = [p[0], p[1], p[2]];
                    *cache.entry(rgb).or_insert_with(|| nearest(&palette, rgb))
                })
                .collect();
            due += a.delay * 100.0;
            let delay = (due.round() as u64).saturating_sub(shown).max(2);
            shown += delay;
            let frame = gif::Frame {
                width: w,
                height: h,
                delay: u16::try_from(delay).unwrap_or(u16::MAX),
                buffer: std::borrow::Cow::Owned(indices),
                ..gif::Frame::default()
            };
            encoder.write_frame(&frame).map_err(encoding)?;
        }
    }
    Ok(out)
}

fn apng(a: &Animation) -> Result<Vec<u8>> {
    let first = a
        .frames
        .first()
        .ok_or_else(|| Error::Request("an animation of no frames".into()))?;
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, first.width, first.height);
        encoder.set_color(png::ColorType::Rgba);
        encoder.set_depth(png::BitDepth::Eight);
        let frames = u32::try_from(a.frames.len()).map_err(encoding)?;
        encoder.set_animated(frames, 0).map_err(encoding)?;
        let ms = (a.delay * 1000.0).round().clamp(1.0, f64::from(u16::MAX)) as u16;
        encoder.set_frame_delay(ms, 1000).map_err(encoding)?;
        let mut writer = encoder.write_header().map_err(encoding)?;
        for canvas in &a.frames {
            writer
                .write_image_data(rasterise(canvas)?.data())
                .map_err(encoding)?;
        }
        writer.finish().map_err(encoding)?;
    }
    Ok(out)
}
