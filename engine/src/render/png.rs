//! PNG output: the display list rasterised by tiny-skia, text from the `font8x8` bitmaps.

use super::canvas::{Canvas, Rgb, Shape};
use crate::error::{Error, Result};
use tiny_skia::{Color, FillRule, Paint, PathBuilder, Pixmap, Rect, Stroke, Transform};

fn paint(c: Rgb) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color(Color::from_rgba8(c.0, c.1, c.2, 255));
    p.anti_alias = true;
    p
}

/// The canvas as PNG bytes.
pub fn encode(canvas: &Canvas) -> Result<Vec<u8>> {
    rasterise(canvas)?
        .encode_png()
        .map_err(|e| Error::Request(format!("cannot encode the PNG: {e}")))
}

/// The canvas drawn into a pixmap (opaque: every pixel's alpha is 255).
pub fn rasterise(canvas: &Canvas) -> Result<Pixmap> {
    let mut pm = Pixmap::new(canvas.width.max(1), canvas.height.max(1))
        .ok_or_else(|| Error::Request("a picture of zero or enormous size".into()))?;
    pm.fill(Color::WHITE);
    let id = Transform::identity();
    for s in &canvas.shapes {
        match s {
            Shape::Line {
                from,
                to,
                color,
                width,
            } => polyline(&mut pm, &[*from, *to], *color, *width),
            Shape::Polyline {
                points,
                color,
                width,
            } => polyline(&mut pm, points, *color, *width),
            Shape::Dot { at, radius, color } => {
                if let Some(path) = PathBuilder::from_circle(at.0, at.1, *radius) {
                    pm.fill_path(&path, &paint(*color), FillRule::Winding, id, None);
                }
            }
            Shape::Frame { at, size, color } => {
                if let Some(r) = Rect::from_xywh(at.0, at.1, size.0, size.1) {
                    let path = PathBuilder::from_rect(r);
                    let stroke = Stroke {
                        width: 1.0,
                        ..Stroke::default()
                    };
                    pm.stroke_path(&path, &paint(*color), &stroke, id, None);
                }
            }
            Shape::Text { at, text, color } => glyphs(&mut pm, *at, text, *color),
        }
    }
    Ok(pm)
}

fn polyline(pm: &mut Pixmap, points: &[(f32, f32)], color: Rgb, width: f32) {
    let mut pb = PathBuilder::new();
    let Some(first) = points.first() else { return };
    pb.move_to(first.0, first.1);
    for p in &points[1..] {
        pb.line_to(p.0, p.1);
    }
    if let Some(path) = pb.finish() {
        let stroke = Stroke {
            width,
            ..Stroke::default()
        };
        pm.stroke_path(&path, &paint(color), &stroke, Transform::identity(), None);
    }
}

/// Text from the 8x8 public-domain `font8x8` bitmaps, one pixel per bit.
fn glyphs(pm: &mut Pixmap, at: (f32, f32), text: &str, color: Rgb) {
    use font8x8::UnicodeFonts;
    let mut p = paint(color);
    p.anti_alias = false;
    for (k, ch) in text.chars().enumerate() {
        let bitmap = font8x8::BASIC_FONTS
            .get(ch)
            .or_else(|| font8x8::BASIC_FONTS.get('?'))
            .unwrap_or([0; 8]);
        for (row, bits) in bitmap.iter().enumerate() {
            for col in 0..8 {
                if bits & (1 << col) != 0 {
                    let x = at.0 + (k * 8 + col) as f32;
                    let y = at.1 + row as f32;
                    if let Some(r) = Rect::from_xywh(x, y, 1.0, 1.0) {
                        pm.fill_rect(r, &p, Transform::identity(), None);
                    }
                }
            }
        }
    }
}
