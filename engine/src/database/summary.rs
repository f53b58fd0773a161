//! A motion's summary: the few numbers a query needs of every motion in scope, kept beside its
//! name in the catalog's leaves ([`mocapdb_storage::CatalogEntry::summary`]), so planning and
//! resolving a query read the catalog and no record (docs/design.md 9.10).
//!
//! Binary, little-endian, 16 + 24 bytes per stored space (88 for all three stored spaces,
//! inside the storage crate's 96):
//!
//! ```text
//! version u8 (1) | spaces u8 | 0 u16 | frames u32 | frame_time f64
//! per space: space u8 (1 rotations, 2 positions, 3 body)
//!            | flags u8 (1 MBRs, 2 keys in the R-tree, 4 values in `Unit16`)
//!            | 0 u16 | family u32 (u32::MAX: none) | values blob u64 | MBR blob u64 (0: none)
//! ```
//!
//! A record written before summaries has an empty one: a query then decodes the record
//! itself (and `mocapdb compact` writes the summaries).

use crate::database::values::ValueEncoding;
use crate::features::FeatureSpace;
use mocapdb_storage::BlobId;

/// A motion as a query sees it before reading any of its data.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Frames.
    pub frames: usize,
    /// Seconds per frame.
    pub frame_time: f64,
    /// Each stored space.
    pub spaces: Vec<SpaceSummary>,
}

/// One stored feature space of a motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpaceSummary {
    /// The space.
    pub space: FeatureSpace,
    /// The family of its columns, if it has one.
    pub family: Option<u32>,
    /// The blob of its values (column-major).
    pub values: BlobId,
    /// The blob of its segment MBRs, if stored.
    pub mbrs: Option<BlobId>,
    /// True if its superblocks' keys are in the R-tree.
    pub keyed: bool,
    /// How its values blob is laid out.
    pub encoding: ValueEncoding,
}

const VERSION: u8 = 1;

fn space_id(s: FeatureSpace) -> u8 {
    match s {
        FeatureSpace::Angles => 0,
        FeatureSpace::Rotations => 1,
        FeatureSpace::Positions => 2,
        FeatureSpace::Body => 3,
    }
}

impl Summary {
    /// The summary of `space`, if the motion stores it.
    pub fn space(&self, space: FeatureSpace) -> Option<&SpaceSummary> {
        self.spaces.iter().find(|s| s.space == space)
    }

    /// The bytes kept in the catalog.
    pub fn encode(&self) -> Vec<u8> {
        let mut v = Vec::with_capacity(16 + 24 * self.spaces.len());
        v.push(VERSION);
        v.push(self.spaces.len() as u8);
        v.extend_from_slice(&[0, 0]);
        v.extend_from_slice(&(self.frames as u32).to_le_bytes());
        v.extend_from_slice(&self.frame_time.to_le_bytes());
        for s in &self.spaces {
            v.push(space_id(s.space));
            let unit16 = s.encoding == ValueEncoding::Unit16;
            v.push(u8::from(s.mbrs.is_some()) | (u8::from(s.keyed) << 1) | (u8::from(unit16) << 2));
            v.extend_from_slice(&[0, 0]);
            v.extend_from_slice(&s.family.unwrap_or(u32::MAX).to_le_bytes());
            v.extend_from_slice(&s.values.to_le_bytes());
            v.extend_from_slice(&s.mbrs.unwrap_or(0).to_le_bytes());
        }
        v
    }

    /// The summary with every blob it names passed through `moved` (a copy's new blobs);
    /// `None` if one is not found there.
    pub fn moved(&self, moved: &dyn Fn(BlobId) -> Option<BlobId>) -> Option<Summary> {
        let mut s = self.clone();
        for sp in &mut s.spaces {
            sp.values = moved(sp.values)?;
            sp.mbrs = match sp.mbrs {
                Some(b) => Some(moved(b)?),
                None => None,
            };
        }
        Some(s)
    }

    /// Decodes a catalog summary: `Ok(None)` for an empty one (a record written before
    /// summaries), an error naming what is wrong for a damaged one.
    pub fn decode(bytes: &[u8]) -> Result<Option<Summary>, String> {
        if bytes.is_empty() {
            return Ok(None);
        }
        if bytes[0] != VERSION {
            return Err(format!("summary version {} is not {VERSION}", bytes[0]));
        }
        let n = usize::from(*bytes.get(1).unwrap_or(&0));
        if bytes.len() != 16 + 24 * n {
            return Err(format!(
                "summary of {} bytes for {n} spaces (want {})",
                bytes.len(),
                16 + 24 * n
            ));
        }
        let u32_at = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().unwrap_or([0; 4]));
        let u64_at = |i: usize| u64::from_le_bytes(bytes[i..i + 8].try_into().unwrap_or([0; 8]));
        let frame_time = f64::from_bits(u64_at(8));
        if !(frame_time.is_finite() && frame_time > 0.0) {
            return Err(format!("summary frame time {frame_time} is not positive"));
        }
        let mut spaces = Vec::with_capacity(n);
        for k in 0..n {
            let at = 16 + 24 * k;
            let space = match bytes[at] {
                1 => FeatureSpace::Rotations,
                2 => FeatureSpace::Positions,
                3 => FeatureSpace::Body,
                b => return Err(format!("summary space {b} is not stored")),
            };
            let flags = bytes[at + 1];
            if flags & !7 != 0 {
                return Err(format!("summary flags {flags:#x}"));
            }
            let family = u32_at(at + 4);
            let mbrs = u64_at(at + 16);
            spaces.push(SpaceSummary {
                space,
                family: (family != u32::MAX).then_some(family),
                values: u64_at(at + 8),
                mbrs: (flags & 1 != 0).then_some(mbrs),
                keyed: flags & 2 != 0,
                encoding: if flags & 4 != 0 {
                    ValueEncoding::Unit16
                } else {
                    ValueEncoding::F32
                },
            });
        }
        Ok(Some(Summary {
            frames: u32_at(4) as usize,
            frame_time,
            spaces,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summaries_round_trip_and_damage_is_an_error() {
        let s = Summary {
            frames: 123_456,
            frame_time: 1.0 / 120.0,
            spaces: vec![
                SpaceSummary {
                    space: FeatureSpace::Rotations,
                    family: Some(3),
                    values: 77,
                    mbrs: Some(88),
                    keyed: true,
                    encoding: ValueEncoding::F32,
                },
                SpaceSummary {
                    space: FeatureSpace::Positions,
                    family: None,
                    values: 99,
                    mbrs: None,
                    keyed: false,
                    encoding: ValueEncoding::Unit16,
                },
            ],
        };
        let bytes = s.encode();
        assert_eq!(bytes.len(), 64);
        assert_eq!(Summary::decode(&bytes).unwrap(), Some(s.clone()));
        assert_eq!(Summary::decode(&[]).unwrap(), None);
        for cut in 1..bytes.len() {
            assert!(Summary::decode(&bytes[..cut]).is_err(), "cut at {cut}");
        }
        let mut bad = bytes.clone();
        bad[16] = 9;
        assert!(Summary::decode(&bad).is_err());
        let mut bad = bytes.clone();
        bad[17] = 8;
        assert!(Summary::decode(&bad).is_err(), "an unknown flag");
        let mut bad = bytes;
        bad[8..16].copy_from_slice(&(-1.0f64).to_le_bytes());
        assert!(Summary::decode(&bad).is_err());
    }
}
