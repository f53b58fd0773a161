//! How a stored space's values are laid out in their blob.
//!
//! Most spaces store `f32` values as they are, so a query reads its windows in place from the
//! map. The `body` space's values are unit-vector components that
//! [`crate::features::body_space`] puts on the grid of [`crate::features::unit_grid`]; they are stored as
//! `i16` grid steps, half the bytes (the space's cost beside `rotations` is mostly its values,
//! docs/design.md 9.11). The encoding is lossless: a column is stored as `Unit16` only if every
//! value decodes back to itself, otherwise as `f32`, so what a query reads is always exactly
//! what was derived.

use crate::features::FeatureSpace;
pub use crate::features::unit_grid::{UNIT16_STEPS, unit16_step, unit16_value};
use serde::{Deserialize, Serialize};

/// The layout of a stored space's values blob.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ValueEncoding {
    /// Little-endian `f32`, read in place.
    #[default]
    F32,
    /// Little-endian `i16` steps of 1/[`UNIT16_STEPS`], decoded on first read.
    Unit16,
}

impl ValueEncoding {
    /// Bytes per stored value.
    pub fn width(self) -> usize {
        match self {
            ValueEncoding::F32 => 4,
            ValueEncoding::Unit16 => 2,
        }
    }
}

/// The encoding a space's values are written in where they allow it: `Unit16` for `body`,
/// whose values [`crate::features::body_space`] rounds onto the grid.
pub fn preferred(space: FeatureSpace) -> ValueEncoding {
    match space {
        FeatureSpace::Body => ValueEncoding::Unit16,
        _ => ValueEncoding::F32,
    }
}

/// `values` in the most compact lossless encoding of `preferred`: `Unit16` if that is
/// preferred and every value is on its grid, otherwise `F32`.
pub fn encode(values: &[f32], preferred: ValueEncoding) -> (ValueEncoding, Vec<u8>) {
    if preferred == ValueEncoding::Unit16 {
        let steps: Vec<i16> = values.iter().map(|&v| unit16_step(v)).collect();
        let lossless = steps
            .iter()
            .zip(values)
            .all(|(&k, &v)| unit16_value(k).to_bits() == v.to_bits());
        if lossless {
            let bytes = steps.iter().flat_map(|k| k.to_le_bytes()).collect();
            return (ValueEncoding::Unit16, bytes);
        }
    }
    let bytes = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    (ValueEncoding::F32, bytes)
}

/// The values of a `Unit16` blob; `None` if its length is not a whole number of values.
pub fn decode_unit16(bytes: &[u8]) -> Option<Vec<f32>> {
    if !bytes.len().is_multiple_of(2) {
        return None;
    }
    Some(
        bytes
            .chunks_exact(2)
            .map(|b| unit16_value(i16::from_le_bytes([b[0], b[1]])))
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_values_encode_in_half_the_bytes_and_decode_bit_for_bit() {
        let on_grid: Vec<f32> = (-32767i16..=32767)
            .step_by(7)
            .map(unit16_value)
            .chain([1.0, -1.0, 0.0])
            .collect();
        let (enc, bytes) = encode(&on_grid, ValueEncoding::Unit16);
        assert_eq!(enc, ValueEncoding::Unit16);
        assert_eq!(bytes.len(), 2 * on_grid.len());
        let back = decode_unit16(&bytes).unwrap();
        assert!(
            back.iter()
                .zip(&on_grid)
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
        assert_eq!(decode_unit16(&bytes[1..]), None);
    }

    #[test]
    fn values_off_the_grid_stay_f32() {
        for odd in [0.1f32 / 3.0, f32::NAN, 2.0, -0.0] {
            let values = [0.5, unit16_value(3), odd];
            let (enc, bytes) = encode(&values, ValueEncoding::Unit16);
            assert_eq!(enc, ValueEncoding::F32, "{odd}");
            assert_eq!(bytes.len(), 12);
        }
        let (enc, _) = encode(&[unit16_value(3)], ValueEncoding::F32);
        assert_eq!(enc, ValueEncoding::F32);
    }

    #[test]
    fn rounding_onto_the_grid_is_within_half_a_step() {
        for i in 0..=2000 {
            let v = -1.0 + i as f32 / 1000.0;
            let q = unit16_value(unit16_step(v));
            assert!((q - v).abs() <= 0.5 / UNIT16_STEPS + 1e-7, "{v} -> {q}");
            assert_eq!(unit16_value(unit16_step(q)).to_bits(), q.to_bits());
        }
    }
}
