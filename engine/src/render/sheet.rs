//! Laying out a contact sheet: rows of stick figures and the overlay plots.
//!
//! Geometry (pixels): a margin of [`MARGIN`], a label column [`LABEL_W`] wide, then
//! `frames` cells of [`CELL_W`] x [`CELL_H`] per row; below the rows, one plot of height
//! [`PLOT_H`] per channel, [`PLOT_GAP`] apart.
//!
//! A figure is a side view of the body: the screen's x axis is the body's forward direction
//! at that frame (`across x up`, `across` the left-right hip axis of the body frame; world +Z
//! when the skeleton has none), its y axis the world's up (Y). With `s = 0.75 CELL_H / height`
//! (`height` the body height of [`crate::features::BodyFrame`]), a joint at world position `p`
//! in the cell whose top-left corner is `(cx, cy)` is drawn at
//! `x = cx + CELL_W / 2 + s * dot(p - pelvis, forward)`,
//! `y = cy + CELL_H - FOOT - s * (p.y - floor)`.

use super::canvas::{Canvas, Rgb, Shape};
use crate::error::{Error, Result};
use crate::features::MotionFeatures;
use crate::model::kinematics::pose;
use crate::model::motion::{FrameRange, Motion};
use crate::model::rotation::Vec3;

/// The most rows a sheet holds (a picture of about 15,000 pixels in height).
pub const MAX_ROWS: usize = 100;

/// Outer margin.
pub const MARGIN: f32 = 10.0;
/// Width of the label column.
pub const LABEL_W: f32 = 190.0;
/// Width of one figure's cell.
pub const CELL_W: f32 = 110.0;
/// Height of one figure's cell (one row).
pub const CELL_H: f32 = 150.0;
/// Space under the feet in a cell.
pub const FOOT: f32 = 12.0;
/// Height of one channel plot.
pub const PLOT_H: f32 = 90.0;
/// Space above each channel plot.
pub const PLOT_GAP: f32 = 22.0;

const PALETTE: [Rgb; 8] = [
    Rgb(31, 119, 180),
    Rgb(255, 127, 14),
    Rgb(44, 160, 44),
    Rgb(214, 39, 40),
    Rgb(148, 103, 189),
    Rgb(140, 86, 75),
    Rgb(227, 119, 194),
    Rgb(23, 190, 207),
];

/// One row of a sheet.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The motion the row's frames come from.
    pub motion: Motion,
    /// The row's frames.
    pub range: FrameRange,
    /// Label lines.
    pub label: Vec<String>,
    /// For each step `i` of the reference (query) time axis, the row's (fractional, absolute)
    /// frame at that moment; its length is the reference length.
    pub times: Vec<f64>,
    /// Drawn in grey (the "before" of an edit).
    pub ghost: bool,
}

/// What a sheet shows.
#[derive(Debug, Clone, PartialEq)]
pub struct SheetOptions {
    /// Figures per row (columns), at least 1.
    pub frames: usize,
    /// Channel plots: the channels of these groups or globs (the most varied few), or the
    /// query's three most varied rotation channels if empty.
    pub channels: Vec<String>,
}

impl Default for SheetOptions {
    fn default() -> SheetOptions {
        SheetOptions {
            frames: 5,
            channels: Vec::new(),
        }
    }
}

/// A laid-out sheet.
#[derive(Debug, Clone, PartialEq)]
pub struct Sheet {
    /// The picture.
    pub canvas: Canvas,
    /// For each row, the frames drawn (one per column).
    pub frames: Vec<Vec<usize>>,
    /// The channels plotted (names).
    pub channels: Vec<String>,
}

/// The screen position of every joint of `motion` at `frame`, in the cell whose top-left
/// corner is `cell` (the formula in the module docs).
pub fn project(
    motion: &Motion,
    body: &crate::features::BodyFrame,
    frame: usize,
    cell: (f32, f32),
) -> Vec<(f32, f32)> {
    let p = pose(motion, frame).positions;
    let forward = forward(&p, body);
    let pelvis = p[body.pelvis];
    let s = 0.75 * f64::from(CELL_H) / body.height.max(1e-9);
    p.iter()
        .map(|q| {
            let along = (q[0] - pelvis[0]) * forward[0] + (q[2] - pelvis[2]) * forward[2];
            (
                cell.0 + CELL_W / 2.0 + (s * along) as f32,
                cell.1 + CELL_H - FOOT - (s * (q[1] - body.floor)) as f32,
            )
        })
        .collect()
}

fn forward(p: &[Vec3], body: &crate::features::BodyFrame) -> [f64; 3] {
    let Some((l, r)) = body.across else {
        return [0.0, 0.0, 1.0];
    };
    let a = [p[l][0] - p[r][0], p[l][2] - p[r][2]];
    // across x up, with up = +Y: (-a.z, 0, a.x).
    let f = [-a[1], a[0]];
    let n = (f[0] * f[0] + f[1] * f[1]).sqrt();
    if n < 1e-9 {
        return [0.0, 0.0, 1.0];
    }
    [f[0] / n, 0.0, f[1] / n]
}

/// Lays out `rows` (the first is the reference) under `options`.
pub fn sheet(rows: &[Row], options: &SheetOptions) -> Result<Sheet> {
    let reference = rows
        .first()
        .ok_or_else(|| Error::Request("nothing to render".into()))?;
    if rows.len() > MAX_ROWS {
        return Err(Error::Request(format!(
            "{} rows is more than a sheet holds ({MAX_ROWS}): render fewer matches (LIMIT) or \
             pick some with MATCH $n[k]",
            rows.len()
        )));
    }
    let n = reference.times.len();
    if n == 0 || rows.iter().any(|r| r.times.len() != n) {
        return Err(Error::Request(
            "every row needs one time per reference frame".into(),
        ));
    }
    let cols = options.frames.clamp(1, 24);
    let channels = plotted_channels(reference, &options.channels)?;
    let width = 2.0 * MARGIN + LABEL_W + cols as f32 * CELL_W;
    let plots_top = MARGIN + rows.len() as f32 * CELL_H;
    let height = plots_top + channels.len() as f32 * (PLOT_GAP + PLOT_H) + MARGIN;
    let mut shapes = Vec::new();
    let mut drawn = Vec::new();
    let steps: Vec<usize> = (0..cols)
        .map(|k| {
            if cols == 1 {
                0
            } else {
                k * (n - 1) / (cols - 1)
            }
        })
        .collect();
    for (r, row) in rows.iter().enumerate() {
        let color = if row.ghost {
            Rgb::GREY
        } else if r == 0 {
            Rgb::BLACK
        } else {
            PALETTE[(r - 1) % PALETTE.len()]
        };
        let top = MARGIN + r as f32 * CELL_H;
        for (l, line) in row.label.iter().enumerate() {
            shapes.push(Shape::Text {
                at: (MARGIN, top + 14.0 + 12.0 * l as f32),
                text: line.clone(),
                color: if row.ghost { Rgb(120, 120, 120) } else { color },
            });
        }
        let body = body_of(row)?;
        let mut frames = Vec::new();
        for (k, &i) in steps.iter().enumerate() {
            let frame = (row.times[i].round().max(0.0) as usize).min(row.motion.frame_count() - 1);
            frames.push(frame);
            let cell = (MARGIN + LABEL_W + k as f32 * CELL_W, top);
            shapes.push(Shape::Frame {
                at: (cell.0 + 1.0, cell.1 + 1.0),
                size: (CELL_W - 2.0, CELL_H - 2.0),
                color: Rgb(230, 230, 230),
            });
            figure(&mut shapes, &row.motion, &body, frame, cell, color);
            shapes.push(Shape::Text {
                at: (cell.0 + 4.0, cell.1 + 4.0),
                text: format!("{frame}"),
                color: Rgb(150, 150, 150),
            });
        }
        drawn.push(frames);
    }
    for (c, name) in channels.iter().enumerate() {
        let top = plots_top + PLOT_GAP + c as f32 * (PLOT_GAP + PLOT_H);
        plot(&mut shapes, rows, name, top, cols, &steps);
    }
    Ok(Sheet {
        canvas: Canvas {
            width: width.ceil() as u32,
            height: height.ceil() as u32,
            shapes,
        },
        frames: drawn,
        channels,
    })
}

/// The row's body frame (pelvis, left-right axis, floor, height), from its own frames.
pub fn body_of(row: &Row) -> Result<crate::features::BodyFrame> {
    let clip = row.motion.slice(row.range, row.motion.name())?;
    Ok(MotionFeatures::compute(&clip).body)
}

fn figure(
    shapes: &mut Vec<Shape>,
    motion: &Motion,
    body: &crate::features::BodyFrame,
    frame: usize,
    cell: (f32, f32),
    color: Rgb,
) {
    let pts = project(motion, body, frame, cell);
    let s = motion.skeleton();
    for (j, joint) in s.joints().iter().enumerate() {
        if let Some(parent) = joint.parent {
            shapes.push(Shape::Line {
                from: pts[parent],
                to: pts[j],
                color,
                width: 2.0,
            });
        }
    }
    for &p in &pts {
        shapes.push(Shape::Dot {
            at: p,
            radius: 2.0,
            color,
        });
    }
}

/// The channels to plot: the most varied (over the reference clip) of those `targets` select,
/// at most 6, leaving out any under 1% of the top one's variance; by default the 3 most
/// varied rotation channels of non-root joints.
fn plotted_channels(reference: &Row, targets: &[String]) -> Result<Vec<String>> {
    let m = &reference.motion;
    let s = m.skeleton();
    let (candidates, keep): (Vec<usize>, usize) = if targets.is_empty() {
        let c = (0..s.channel_count())
            .filter(|&c| {
                s.channels()[c].kind.is_rotation()
                    && s.joint(s.channels()[c].joint).parent.is_some()
            })
            .collect();
        (c, 3)
    } else {
        (crate::edit::channels(m, targets)?, 6)
    };
    let r = reference.range;
    let mut scored: Vec<(f64, usize)> = candidates
        .into_iter()
        .map(|c| {
            let v = &m.curve(c)[r.start..r.end];
            let mean = v.iter().map(|&x| f64::from(x)).sum::<f64>() / v.len() as f64;
            let var = v
                .iter()
                .map(|&x| (f64::from(x) - mean).powi(2))
                .sum::<f64>();
            (var, c)
        })
        .collect();
    scored.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    // Curves that barely move (under 1% of the most varied one's variance) say nothing.
    let floor = scored.first().map_or(0.0, |f| f.0 * 0.01);
    Ok(scored
        .into_iter()
        .take(keep)
        .filter(|(v, _)| *v >= floor)
        .map(|(_, c)| s.channel_name(c))
        .collect())
}

fn value_at(curve: &[f32], t: f64) -> f64 {
    let last = curve.len() - 1;
    let i = (t.floor().max(0.0) as usize).min(last);
    let j = (i + 1).min(last);
    let a = (t - i as f64).clamp(0.0, 1.0);
    f64::from(curve[i]) * (1.0 - a) + f64::from(curve[j]) * a
}

fn plot(shapes: &mut Vec<Shape>, rows: &[Row], name: &str, top: f32, cols: usize, steps: &[usize]) {
    let left = MARGIN + LABEL_W;
    let width = cols as f32 * CELL_W;
    let n = rows[0].times.len();
    let series: Vec<(usize, Vec<f64>)> = rows
        .iter()
        .enumerate()
        .filter_map(|(r, row)| {
            let s = row.motion.skeleton();
            let c = (0..s.channel_count()).find(|&c| s.channel_name(c) == name)?;
            let curve = row.motion.curve(c);
            Some((r, row.times.iter().map(|&t| value_at(curve, t)).collect()))
        })
        .collect();
    let (lo, hi) = series
        .iter()
        .flat_map(|(_, v)| v.iter())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let span = (hi - lo).max(1e-6);
    shapes.push(Shape::Frame {
        at: (left, top),
        size: (width, PLOT_H),
        color: Rgb::GREY,
    });
    shapes.push(Shape::Text {
        at: (MARGIN, top + 4.0),
        text: name.to_string(),
        color: Rgb::BLACK,
    });
    shapes.push(Shape::Text {
        at: (MARGIN, top + 18.0),
        text: format!("{hi:.1} .. {lo:.1}"),
        color: Rgb(120, 120, 120),
    });
    // The time axis runs from the first column's centre to the last one's, so each tick
    // stands under the figures of its column.
    let span_x = (cols.max(2) - 1) as f32 * CELL_W;
    let x_of = |i: usize| {
        if cols == 1 {
            left + width * i as f32 / (n.max(2) - 1) as f32
        } else {
            left + CELL_W / 2.0 + span_x * i as f32 / (n.max(2) - 1) as f32
        }
    };
    for &i in steps {
        let x = x_of(i);
        shapes.push(Shape::Line {
            from: (x, top),
            to: (x, top + PLOT_H),
            color: Rgb(235, 235, 235),
            width: 1.0,
        });
    }
    // Matches first, the query on top.
    for (r, v) in series.iter().rev() {
        let color = if rows[*r].ghost {
            Rgb::GREY
        } else if *r == 0 {
            Rgb::BLACK
        } else {
            PALETTE[(r - 1) % PALETTE.len()]
        };
        let points = v
            .iter()
            .enumerate()
            .map(|(i, &y)| {
                (
                    x_of(i),
                    top + PLOT_H - 4.0 - (PLOT_H - 8.0) * ((y - lo) / span) as f32,
                )
            })
            .collect();
        shapes.push(Shape::Polyline {
            points,
            color,
            width: if *r == 0 { 2.0 } else { 1.0 },
        });
    }
}
