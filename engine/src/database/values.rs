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
use mocapdb_storage::{BlobId, WriteTxn};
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

/// A space's values ready to be written: as they are, or as `Unit16` steps.
#[derive(Debug)]
pub enum Encoded<'a> {
    /// The values themselves (an import's largest space is not copied to be written).
    F32(&'a [f32]),
    /// Their grid steps' little-endian bytes.
    Unit16(Vec<u8>),
}

impl Encoded<'_> {
    /// The encoding the blob will be in.
    pub fn encoding(&self) -> ValueEncoding {
        match self {
            Encoded::F32(_) => ValueEncoding::F32,
            Encoded::Unit16(_) => ValueEncoding::Unit16,
        }
    }

    /// Writes the blob.
    pub fn write(&self, w: &mut WriteTxn) -> mocapdb_storage::Result<BlobId> {
        match self {
            Encoded::F32(v) => w.write_f32_blob(v),
            Encoded::Unit16(bytes) => w.write_blob(bytes),
        }
    }
}

/// `values` in the most compact lossless encoding of `preferred`: `Unit16` if that is
/// preferred and every value is on its grid, otherwise `F32`.
pub fn encode(values: &[f32], preferred: ValueEncoding) -> Encoded<'_> {
    if preferred == ValueEncoding::Unit16 {
        let mut bytes = Vec::with_capacity(2 * values.len());
        let lossless = values.iter().all(|&v| {
            let k = unit16_step(v);
            bytes.extend_from_slice(&k.to_le_bytes());
            unit16_value(k).to_bits() == v.to_bits()
        });
        if lossless {
            return Encoded::Unit16(bytes);
        }
    }
    Encoded::F32(values)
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
        let Encoded::Unit16(bytes) = encode(&on_grid, ValueEncoding::Unit16) else {
            panic!("grid values stay f32");
        };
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
            let e = encode(&values, ValueEncoding::Unit16);
            assert_eq!(e.encoding(), ValueEncoding::F32, "{odd}");
            assert!(matches!(e, Encoded::F32(v) if v.len() == 3));
        }
        let grid = [unit16_value(3)];
        assert_eq!(
            encode(&grid, ValueEncoding::F32).encoding(),
            ValueEncoding::F32
        );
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
