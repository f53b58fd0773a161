//! SVG output: the display list as SVG elements, one per shape, same coordinates as the PNG.

use super::canvas::{Canvas, Rgb, Shape};
use std::fmt::Write;

fn color(c: Rgb) -> String {
    format!("#{:02x}{:02x}{:02x}", c.0, c.1, c.2)
}

fn escape(t: &str) -> String {
    t.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The canvas as an SVG document.
pub fn encode(canvas: &Canvas) -> String {
    let (w, h) = (canvas.width, canvas.height);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">\n\
         <rect width=\"{w}\" height=\"{h}\" fill=\"#ffffff\"/>\n"
    );
    for shape in &canvas.shapes {
        // Writing to a String cannot fail.
        let _ = match shape {
            Shape::Line {
                from,
                to,
                color: c,
                width,
            } => writeln!(
                s,
                "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"{}\" stroke-width=\"{width}\" stroke-linecap=\"round\"/>",
                from.0,
                from.1,
                to.0,
                to.1,
                color(*c)
            ),
            Shape::Polyline {
                points,
                color: c,
                width,
            } => {
                let pts: Vec<String> = points
                    .iter()
                    .map(|p| format!("{:.1},{:.1}", p.0, p.1))
                    .collect();
                writeln!(
                    s,
                    "<polyline points=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"{width}\"/>",
                    pts.join(" "),
                    color(*c)
                )
            }
            Shape::Dot {
                at,
                radius,
                color: c,
            } => writeln!(
                s,
                "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"{radius}\" fill=\"{}\"/>",
                at.0,
                at.1,
                color(*c)
            ),
            Shape::Frame { at, size, color: c } => writeln!(
                s,
                "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"none\" stroke=\"{}\"/>",
                at.0,
                at.1,
                size.0,
                size.1,
                color(*c)
            ),
            Shape::Text { at, text, color: c } => writeln!(
                s,
                "<text x=\"{:.1}\" y=\"{:.1}\" font-family=\"monospace\" font-size=\"10\" fill=\"{}\">{}</text>",
                at.0,
                at.1 + 8.0,
                color(*c),
                escape(text)
            ),
        };
    }
    s.push_str("</svg>\n");
    s
}
