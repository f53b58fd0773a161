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
use super::curves::{self, Curve};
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
    /// A row drawn beneath this one in grey, on the same time axis: an edit's "before".
    pub before: Option<Box<Row>>,
}

/// What a sheet shows.
#[derive(Debug, Clone, PartialEq)]
pub struct SheetOptions {
    /// Figures per row (columns), at least 1.
    pub frames: usize,
    /// Channel plots: the channels of these groups or globs (the most varied few). If empty:
    /// the channels an edit changed most when rows carry a `before`, else the three joints
    /// of the reference that move most (see [`super::curves`]).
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
    /// The curves plotted (their labels).
    pub channels: Vec<String>,
}

/// The colour of row `r` (the reference is black): a fixed palette for the first eight
/// matches, then hues a golden angle apart, so no two rows of a sheet share a colour.
pub fn row_color(r: usize) -> Rgb {
    if r == 0 {
        return Rgb::BLACK;
    }
    if let Some(&c) = PALETTE.get(r - 1) {
        return c;
    }
    let hue = ((r - 1) as f64 * 137.507_764).rem_euclid(360.0) / 60.0;
    let (s, v) = (0.7, 0.8);
    let c = v * s;
    let x = c * (1.0 - (hue.rem_euclid(2.0) - 1.0).abs());
    let (r1, g1, b1) = match hue as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    let byte = |f: f64| ((f + m) * 255.0).round() as u8;
    Rgb(byte(r1), byte(g1), byte(b1))
}

/// The colour of a right limb in a figure drawn in `c`: `c` halfway to white.
pub fn right_tint(c: Rgb) -> Rgb {
    let mix = |v: u8| ((u16::from(v) + 255) / 2) as u8;
    Rgb(mix(c.0), mix(c.1), mix(c.2))
}

/// Which side each joint of a skeleton is on (from its body-part groups), and which joints
/// are static nodes above the pelvis (not drawn: a Bandai `joint_Root` sits at the origin).
#[derive(Debug, Clone, PartialEq)]
pub struct Limbs {
    /// `Some(true)` for a right-side joint, `Some(false)` left, `None` centre.
    pub right: Vec<Option<bool>>,
    /// Joints above the pelvis.
    pub hidden: Vec<bool>,
}

impl Limbs {
    /// The sides and hidden joints of `skeleton`.
    pub fn of(skeleton: &crate::model::skeleton::Skeleton) -> Limbs {
        let parts = crate::features::body_parts::BodyParts::resolve(skeleton);
        let n = skeleton.joint_count();
        let mut right = vec![None; n];
        for (group, side) in [
            ("left_arm", false),
            ("left_leg", false),
            ("right_arm", true),
            ("right_leg", true),
        ] {
            for &j in parts.group(group).unwrap_or(&[]) {
                right[j] = Some(side);
            }
        }
        let mut hidden = vec![false; n];
        let chain = skeleton.root_chain();
        for &j in &chain[..chain.len().saturating_sub(1)] {
            hidden[j] = true;
        }
        Limbs { right, hidden }
    }
}

/// The screen position of every joint of `motion` at `frame`, in the cell whose top-left
/// corner is `cell` (the formula in the module docs).
pub fn project(
    motion: &Motion,
    body: &crate::features::BodyFrame,
    frame: usize,
    cell: (f32, f32),
) -> Vec<(f32, f32)> {
    project_in(motion, body, frame, cell, (CELL_W, CELL_H))
}

/// [`project`] into a cell of `size` instead of `CELL_W` x `CELL_H` (both replaced in the
/// formula).
pub fn project_in(
    motion: &Motion,
    body: &crate::features::BodyFrame,
    frame: usize,
    cell: (f32, f32),
    size: (f32, f32),
) -> Vec<(f32, f32)> {
    let p = pose(motion, frame).positions;
    let forward = forward(&p, body);
    let pelvis = p[body.pelvis];
    let s = 0.75 * f64::from(size.1) / body.height.max(1e-9);
    p.iter()
        .map(|q| {
            let along = (q[0] - pelvis[0]) * forward[0] + (q[2] - pelvis[2]) * forward[2];
            (
                cell.0 + size.0 / 2.0 + (s * along) as f32,
                cell.1 + size.1 - FOOT - (s * (q[1] - body.floor)) as f32,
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
    let curves = if !options.channels.is_empty() {
        curves::selected_channels(reference, &options.channels)?
    } else if rows.iter().any(|r| r.before.is_some()) {
        curves::edited_channels(rows)
    } else {
        curves::moving_joints(reference, 3)
    };
    let width = 2.0 * MARGIN + LABEL_W + cols as f32 * CELL_W;
    let plots_top = MARGIN + rows.len() as f32 * CELL_H;
    let height = plots_top + curves.len() as f32 * (PLOT_GAP + PLOT_H) + MARGIN;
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
        let color = row_color(r);
        let top = MARGIN + r as f32 * CELL_H;
        for (l, line) in row.label.iter().enumerate() {
            shapes.push(Shape::Text {
                at: (MARGIN, top + 14.0 + 12.0 * l as f32),
                text: fit(line, (LABEL_W / 8.0) as usize - 1),
                color,
            });
        }
        if r == 0 {
            legend(
                &mut shapes,
                (MARGIN, top + CELL_H - 24.0),
                rows.iter().any(|r| r.before.is_some()),
            );
        }
        let figures = Figures::of(row)?;
        let ghost = row.before.as_deref().map(Figures::of).transpose()?;
        let mut frames = Vec::new();
        for (k, &i) in steps.iter().enumerate() {
            let cell = (MARGIN + LABEL_W + k as f32 * CELL_W, top);
            shapes.push(Shape::Frame {
                at: (cell.0 + 1.0, cell.1 + 1.0),
                size: (CELL_W - 2.0, CELL_H - 2.0),
                color: Rgb(230, 230, 230),
            });
            if let (Some(g), Some(before)) = (&ghost, row.before.as_deref()) {
                g.draw(&mut shapes, frame_at(before, i), cell, Rgb::GREY);
            }
            let frame = frame_at(row, i);
            frames.push(frame);
            figures.draw(&mut shapes, frame, cell, color);
            shapes.push(Shape::Text {
                at: (cell.0 + 4.0, cell.1 + 4.0),
                text: format!("{frame}"),
                color: Rgb(150, 150, 150),
            });
        }
        drawn.push(frames);
    }
    for (c, curve) in curves.iter().enumerate() {
        let top = plots_top + PLOT_GAP + c as f32 * (PLOT_GAP + PLOT_H);
        plot(&mut shapes, rows, curve, top, cols, &steps);
    }
    let channels = curves.iter().map(Curve::label).collect();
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

/// `text` cut to at most `chars` characters, the middle replaced by `..` (motion names
/// differ at both ends: `dataset-1_walk_normal_001`).
pub fn fit(text: &str, chars: usize) -> String {
    let n = text.chars().count();
    if n <= chars || chars < 5 {
        return text.to_string();
    }
    let head = (chars - 2) / 2;
    let tail = chars - 2 - head;
    let start: String = text.chars().take(head).collect();
    let end: String = text.chars().skip(n - tail).collect();
    format!("{start}..{end}")
}

/// The frame of `row` at step `i` of the reference time axis.
pub fn frame_at(row: &Row, i: usize) -> usize {
    (row.times[i].round().max(0.0) as usize).min(row.motion.frame_count() - 1)
}

/// What drawing a row's figures needs: its motion, body frame and limbs.
pub struct Figures<'a> {
    motion: &'a Motion,
    body: crate::features::BodyFrame,
    limbs: Limbs,
}

impl<'a> Figures<'a> {
    /// The figures of `row`.
    pub fn of(row: &'a Row) -> Result<Figures<'a>> {
        Ok(Figures {
            motion: &row.motion,
            body: body_of(row)?,
            limbs: Limbs::of(row.motion.skeleton()),
        })
    }

    /// The figure at `frame` in the cell whose top-left corner is `cell`, left limbs in
    /// `color` and right ones in its [`right_tint`].
    pub fn draw(&self, shapes: &mut Vec<Shape>, frame: usize, cell: (f32, f32), color: Rgb) {
        self.draw_in(shapes, frame, cell, (CELL_W, CELL_H), color);
    }

    /// [`Figures::draw`] into a cell of `size` (see [`project_in`]).
    pub fn draw_in(
        &self,
        shapes: &mut Vec<Shape>,
        frame: usize,
        cell: (f32, f32),
        size: (f32, f32),
        color: Rgb,
    ) {
        let pts = project_in(self.motion, &self.body, frame, cell, size);
        let right = |j: usize| self.limbs.right[j] == Some(true);
        // The right limbs first, lighter, so the left and centre ones are drawn over them.
        for far in [true, false] {
            let color = if far { right_tint(color) } else { color };
            for (j, joint) in self.motion.skeleton().joints().iter().enumerate() {
                if right(j) != far {
                    continue;
                }
                if let Some(parent) = joint.parent
                    && !self.limbs.hidden[parent]
                {
                    shapes.push(Shape::Line {
                        from: pts[parent],
                        to: pts[j],
                        color,
                        width: 2.0,
                    });
                }
            }
            for (j, &p) in pts.iter().enumerate() {
                if right(j) == far && !self.limbs.hidden[j] {
                    shapes.push(Shape::Dot {
                        at: p,
                        radius: 2.0,
                        color,
                    });
                }
            }
        }
    }
}

/// The key to a sheet's colours, at `at` in the reference row's label column.
fn legend(shapes: &mut Vec<Shape>, at: (f32, f32), edit: bool) {
    let mut item = |x: f32, y: f32, color: Rgb, text: &str| {
        shapes.push(Shape::Line {
            from: (x, y + 4.0),
            to: (x + 16.0, y + 4.0),
            color,
            width: 2.0,
        });
        shapes.push(Shape::Text {
            at: (x + 20.0, y),
            text: text.to_string(),
            color: Rgb(90, 90, 90),
        });
    };
    item(at.0, at.1, Rgb::BLACK, "left");
    item(at.0 + 90.0, at.1, right_tint(Rgb::BLACK), "right");
    if edit {
        item(at.0, at.1 + 12.0, Rgb::GREY, "before the edit");
    }
}

/// `values` as polylines, broken where a rotation jumps by more than half a turn (a wrapped
/// curve crossing the edge of its turn).
fn segments(values: &[f64], rotation: bool) -> Vec<Vec<(usize, f64)>> {
    let mut out: Vec<Vec<(usize, f64)>> = vec![Vec::new()];
    for (i, &v) in values.iter().enumerate() {
        if let Some(last) = out.last_mut()
            && let Some(&(_, prev)) = last.last()
            && rotation
            && (v - prev).abs() > 180.0
        {
            out.push(Vec::new());
        }
        if let Some(last) = out.last_mut() {
            last.push((i, v));
        }
    }
    out
}

fn plot(
    shapes: &mut Vec<Shape>,
    rows: &[Row],
    curve: &Curve,
    top: f32,
    cols: usize,
    steps: &[usize],
) {
    let left = MARGIN + LABEL_W;
    let width = cols as f32 * CELL_W;
    let n = rows[0].times.len();
    // Back to front: the ghosts, then the matches, the reference on top.
    let mut series: Vec<(Rgb, f32, Vec<f64>)> = Vec::new();
    for row in rows {
        if let Some(v) = row.before.as_deref().and_then(|b| curve.sample(b)) {
            series.push((Rgb::GREY, 1.5, v));
        }
    }
    for (r, row) in rows.iter().enumerate().rev() {
        if let Some(v) = curve.sample(row) {
            series.push((row_color(r), if r == 0 { 2.0 } else { 1.0 }, v));
        }
    }
    let (lo, hi) = series
        .iter()
        .flat_map(|(_, _, v)| v.iter())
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
        text: curve.label(),
        color: Rgb::BLACK,
    });
    let unit = match curve {
        Curve::Channel { centre: None, .. } => "",
        _ => " deg",
    };
    shapes.push(Shape::Text {
        at: (MARGIN, top + 18.0),
        text: format!("{hi:.1} .. {lo:.1}{unit}"),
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
    let rotation = !matches!(curve, Curve::Channel { centre: None, .. });
    for (color, width, v) in series {
        for segment in segments(&v, rotation) {
            let points = segment
                .iter()
                .map(|&(i, y)| {
                    (
                        x_of(i),
                        top + PLOT_H - 4.0 - (PLOT_H - 8.0) * ((y - lo) / span) as f32,
                    )
                })
                .collect();
            shapes.push(Shape::Polyline {
                points,
                color,
                width,
            });
        }
    }
}
