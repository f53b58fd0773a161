//! A display list: what a picture holds, independent of the file format that stores it.
//! [`super::png`] rasterises it (tiny-skia), [`super::svg`] writes it as SVG text, so both
//! formats show exactly the same shapes at the same coordinates.

/// An sRGB colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    /// Black.
    pub const BLACK: Rgb = Rgb(0, 0, 0);
    /// White.
    pub const WHITE: Rgb = Rgb(255, 255, 255);
    /// Light grey, for frames and ghosts.
    pub const GREY: Rgb = Rgb(190, 190, 190);
}

/// One shape; coordinates in pixels from the top-left corner.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// A straight line.
    Line {
        /// Start.
        from: (f32, f32),
        /// End.
        to: (f32, f32),
        /// Colour.
        color: Rgb,
        /// Width in pixels.
        width: f32,
    },
    /// Connected line segments.
    Polyline {
        /// The points.
        points: Vec<(f32, f32)>,
        /// Colour.
        color: Rgb,
        /// Width in pixels.
        width: f32,
    },
    /// A filled disc.
    Dot {
        /// Centre.
        at: (f32, f32),
        /// Radius in pixels.
        radius: f32,
        /// Colour.
        color: Rgb,
    },
    /// An outlined rectangle.
    Frame {
        /// Top-left corner.
        at: (f32, f32),
        /// Width and height.
        size: (f32, f32),
        /// Colour.
        color: Rgb,
    },
    /// One line of text, 8 pixels high, its top-left corner at `at`.
    Text {
        /// Top-left corner.
        at: (f32, f32),
        /// The text (printable ASCII; anything else shows as `?`).
        text: String,
        /// Colour.
        color: Rgb,
    },
}

/// A picture: a size and the shapes drawn on a white background, in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Canvas {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// The shapes, back to front.
    pub shapes: Vec<Shape>,
}
