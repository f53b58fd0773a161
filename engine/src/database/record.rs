//! The document of a motion's catalog record: what it holds, and its two encodings.
//!
//! Records written since version 3 are binary (layout in docs/design.md 9.7): a search that
//! opens a database decodes every record in scope once, and the JSON documents of earlier
//! versions made that most of the first search (their joint and column names are most of the
//! bytes, and JSON parses them a character at a time). Older JSON records are still read; the
//! first byte tells the encodings apart, since a JSON document starts with `{` and a binary
//! one with [`MAGIC`]'s NUL.
//!
//! Decoding checks every length against the bytes left before allocating, so a damaged or
//! hostile record costs an error naming the byte where it went wrong, never a panic or a
//! huge allocation.

use crate::database::values::ValueEncoding;
use serde::{Deserialize, Serialize};

/// Version of the motion record layout written by this build.
/// Version 6 adds each stored space's value encoding (`body` values in 16 bits,
/// [`super::values`]). Version 5 adds the file the motion was read from (path, SHA-256, length). Version 4 adds each stored space's index keys (its family and the blob of its
/// superblocks' R-tree keys, docs/design.md 9.10). Version 3 is the binary encoding of this
/// module. Version 2 (JSON) keeps every channel curve in one blob (`curves`); version 1
/// (JSON) had one blob per channel, which cost a header page per channel. All are read.
pub const RECORD_VERSION: u32 = 6;

/// The first bytes of a binary record.
pub(crate) const MAGIC: [u8; 4] = *b"\0MRB";

/// A joint of the record's skeleton.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct StoredJoint {
    pub(crate) name: String,
    pub(crate) parent: Option<usize>,
    pub(crate) offset: [f64; 3],
    pub(crate) channels: Vec<String>,
    pub(crate) end_site: Option<[f64; 3]>,
}

/// A stored feature column.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct StoredColumn {
    pub(crate) name: String,
    pub(crate) joint: usize,
    pub(crate) rotation: bool,
    pub(crate) velocity: bool,
}

/// A stored feature space.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct StoredFeatures {
    pub(crate) space: String,
    pub(crate) columns: Vec<StoredColumn>,
    /// Index into the record's blobs.
    pub(crate) blob: usize,
    /// The segment MBRs of these columns (absent in records written before the index).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(crate) mbrs: Option<StoredMbrs>,
    /// The space's family and its superblocks' R-tree keys (version 4 and later).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(crate) keys: Option<StoredKeys>,
    /// How the values blob is laid out (version 6 and later; `f32` before).
    #[serde(default)]
    pub(crate) encoding: ValueEncoding,
}

/// Where a feature space's R-tree keys are: the family (column list and projection) they
/// were computed in, and one `f32` blob of every superblock's key, in the R-tree's layout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct StoredKeys {
    pub(crate) family: u32,
    pub(crate) blob: usize,
}

/// Where a feature space's segment MBRs are: one `f32` blob, every segment's lower bounds
/// (segment-major) then every upper bound.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct StoredMbrs {
    pub(crate) segment_frames: usize,
    pub(crate) blob: usize,
}

/// The file a motion was read from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct StoredSource {
    pub(crate) path: String,
    pub(crate) sha256: String,
    pub(crate) bytes: u64,
}

impl StoredSource {
    /// The source as the motion model has it.
    pub(crate) fn to_source(&self) -> crate::model::motion::Source {
        crate::model::motion::Source {
            path: self.path.clone(),
            sha256: self.sha256.clone(),
            bytes: self.bytes,
        }
    }
}

/// A motion record's document.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct StoredMotion {
    pub(crate) version: u32,
    pub(crate) frame_time: f64,
    pub(crate) frames: usize,
    pub(crate) joints: Vec<StoredJoint>,
    pub(crate) pelvis: usize,
    pub(crate) across: Option<(usize, usize)>,
    pub(crate) floor: f64,
    pub(crate) height: f64,
    pub(crate) features: Vec<StoredFeatures>,
    /// Version 2 and later: the blob holding every channel curve, channel-major. Version 1:
    /// absent, and blobs `0..channels` hold one curve each.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(crate) curves: Option<usize>,
    /// Version 5 and later: the file it was read from, if it was.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(crate) source: Option<StoredSource>,
}

/// Why a record's bytes do not decode.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct DecodeError(pub(crate) String);

/// The binary encoding of `doc` (its `version` is written as it is). `None` if a count or
/// index does not fit the format's `u32` fields.
pub(crate) fn encode(doc: &StoredMotion) -> Option<Vec<u8>> {
    let mut w = Writer(Vec::with_capacity(4096));
    w.0.extend_from_slice(&MAGIC);
    w.u32(doc.version);
    w.f64(doc.frame_time);
    w.usize(doc.frames)?;
    w.usize(doc.joints.len())?;
    for j in &doc.joints {
        w.str(&j.name)?;
        w.opt_usize(j.parent)?;
        j.offset.iter().for_each(|&v| w.f64(v));
        w.usize(j.channels.len())?;
        for c in &j.channels {
            w.str(c)?;
        }
        w.0.push(u8::from(j.end_site.is_some()));
        j.end_site.iter().flatten().for_each(|&v| w.f64(v));
    }
    w.usize(doc.pelvis)?;
    w.0.push(u8::from(doc.across.is_some()));
    if let Some((a, b)) = doc.across {
        w.usize(a)?;
        w.usize(b)?;
    }
    w.f64(doc.floor);
    w.f64(doc.height);
    w.usize(doc.features.len())?;
    for f in &doc.features {
        w.str(&f.space)?;
        w.usize(f.columns.len())?;
        for c in &f.columns {
            w.str(&c.name)?;
            w.usize(c.joint)?;
            w.0.push(u8::from(c.rotation) | (u8::from(c.velocity) << 1));
        }
        w.usize(f.blob)?;
        w.0.push(u8::from(f.mbrs.is_some()));
        if let Some(m) = &f.mbrs {
            w.usize(m.segment_frames)?;
            w.usize(m.blob)?;
        }
        if doc.version >= 4 {
            w.0.push(u8::from(f.keys.is_some()));
            if let Some(k) = &f.keys {
                w.u32(k.family);
                w.usize(k.blob)?;
            }
        }
        if doc.version >= 6 {
            w.0.push(match f.encoding {
                ValueEncoding::F32 => 0,
                ValueEncoding::Unit16 => 1,
            });
        }
    }
    w.opt_usize(doc.curves)?;
    if doc.version >= 5 {
        w.0.push(u8::from(doc.source.is_some()));
        if let Some(src) = &doc.source {
            w.str(&src.path)?;
            w.str(&src.sha256)?;
            w.0.extend_from_slice(&src.bytes.to_le_bytes());
        }
    }
    Some(w.0)
}

/// The document in `bytes`, binary or JSON. The caller checks the version.
pub(crate) fn decode(bytes: &[u8]) -> Result<StoredMotion, DecodeError> {
    if bytes.first() == Some(&b'{') {
        return serde_json::from_slice(bytes).map_err(|e| DecodeError(e.to_string()));
    }
    let mut r = Reader { bytes, pos: 0 };
    if r.take(MAGIC.len(), "the magic")? != MAGIC {
        return Err(DecodeError(
            "neither a JSON nor a binary record (bad magic)".into(),
        ));
    }
    let doc = r.motion()?;
    if r.pos != bytes.len() {
        return Err(r.error(&format!("{} bytes past the end", bytes.len() - r.pos)));
    }
    Ok(doc)
}

/// Little-endian output.
struct Writer(Vec<u8>);

impl Writer {
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }

    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }

    fn usize(&mut self, v: usize) -> Option<()> {
        self.u32(u32::try_from(v).ok()?);
        Some(())
    }

    /// `None` as `u32::MAX`, which no count or index written here reaches.
    fn opt_usize(&mut self, v: Option<usize>) -> Option<()> {
        match v {
            Some(v) if v < u32::MAX as usize => self.usize(v),
            Some(_) => None,
            None => {
                self.u32(u32::MAX);
                Some(())
            }
        }
    }

    fn str(&mut self, s: &str) -> Option<()> {
        self.usize(s.len())?;
        self.0.extend_from_slice(s.as_bytes());
        Some(())
    }
}

/// Bounds-checked little-endian input.
struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn error(&self, what: &str) -> DecodeError {
        DecodeError(format!("binary record, byte {}: {what}", self.pos))
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], DecodeError> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.bytes.len());
        let Some(end) = end else {
            return Err(self.error(&format!("truncated in {what}")));
        };
        let s = &self.bytes[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn array<const N: usize>(&mut self, what: &str) -> Result<[u8; N], DecodeError> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N, what)?);
        Ok(a)
    }

    fn u8(&mut self, what: &str) -> Result<u8, DecodeError> {
        Ok(self.array::<1>(what)?[0])
    }

    fn flag(&mut self, what: &str) -> Result<bool, DecodeError> {
        match self.u8(what)? {
            0 => Ok(false),
            1 => Ok(true),
            v => {
                self.pos -= 1;
                Err(self.error(&format!("{what} is {v}, not 0 or 1")))
            }
        }
    }

    fn u32(&mut self, what: &str) -> Result<u32, DecodeError> {
        Ok(u32::from_le_bytes(self.array(what)?))
    }

    fn usize(&mut self, what: &str) -> Result<usize, DecodeError> {
        Ok(self.u32(what)? as usize)
    }

    fn opt_usize(&mut self, what: &str) -> Result<Option<usize>, DecodeError> {
        let v = self.u32(what)?;
        Ok((v != u32::MAX).then_some(v as usize))
    }

    fn f64(&mut self, what: &str) -> Result<f64, DecodeError> {
        Ok(f64::from_le_bytes(self.array(what)?))
    }

    /// A count of items at least `min_bytes` long each, refused if the bytes left cannot
    /// hold them (so a bad count cannot ask for a huge allocation).
    fn count(&mut self, min_bytes: usize, what: &str) -> Result<usize, DecodeError> {
        let n = self.usize(what)?;
        let left = self.bytes.len() - self.pos;
        if n.saturating_mul(min_bytes) > left {
            self.pos -= 4;
            return Err(self.error(&format!("{what} is {n}, more than the {left} bytes left")));
        }
        Ok(n)
    }

    fn str(&mut self, what: &str) -> Result<String, DecodeError> {
        let n = self.count(1, what)?;
        let at = self.pos;
        let s = self.take(n, what)?;
        match std::str::from_utf8(s) {
            Ok(s) => Ok(s.to_string()),
            Err(_) => {
                self.pos = at;
                Err(self.error(&format!("{what} is not UTF-8")))
            }
        }
    }

    fn motion(&mut self) -> Result<StoredMotion, DecodeError> {
        let version = self.u32("the version")?;
        let frame_time = self.f64("the frame time")?;
        let frames = self.usize("the frame count")?;
        // A joint is at least a name length, a parent, an offset, a channel count and a flag.
        let joints = (0..self.count(4 + 4 + 24 + 4 + 1, "the joint count")?)
            .map(|_| self.joint())
            .collect::<Result<_, _>>()?;
        let pelvis = self.usize("the pelvis")?;
        let across = if self.flag("the across flag")? {
            Some((self.usize("across")?, self.usize("across")?))
        } else {
            None
        };
        let floor = self.f64("the floor")?;
        let height = self.f64("the height")?;
        let features = (0..self.count(4 + 4 + 4 + 1, "the feature space count")?)
            .map(|_| self.features(version))
            .collect::<Result<_, _>>()?;
        let curves = self.opt_usize("the curves blob")?;
        let source = if version >= 5 && self.flag("the source flag")? {
            Some(StoredSource {
                path: self.str("the source path")?,
                sha256: self.str("the source hash")?,
                bytes: u64::from_le_bytes(
                    self.take(8, "the source length")?
                        .try_into()
                        .map_err(|_| self.error("the source length"))?,
                ),
            })
        } else {
            None
        };
        Ok(StoredMotion {
            version,
            frame_time,
            frames,
            joints,
            pelvis,
            across,
            floor,
            height,
            features,
            curves,
            source,
        })
    }

    fn joint(&mut self) -> Result<StoredJoint, DecodeError> {
        let name = self.str("a joint name")?;
        let parent = self.opt_usize("a joint parent")?;
        let offset = [
            self.f64("a joint offset")?,
            self.f64("a joint offset")?,
            self.f64("a joint offset")?,
        ];
        let channels = (0..self.count(4, "a channel count")?)
            .map(|_| self.str("a channel name"))
            .collect::<Result<_, _>>()?;
        let end_site = if self.flag("an end-site flag")? {
            Some([
                self.f64("an end site")?,
                self.f64("an end site")?,
                self.f64("an end site")?,
            ])
        } else {
            None
        };
        Ok(StoredJoint {
            name,
            parent,
            offset,
            channels,
            end_site,
        })
    }

    fn features(&mut self, version: u32) -> Result<StoredFeatures, DecodeError> {
        let space = self.str("a feature space name")?;
        let columns = (0..self.count(4 + 4 + 1, "a column count")?)
            .map(|_| self.column())
            .collect::<Result<_, _>>()?;
        let blob = self.usize("a feature blob")?;
        let mbrs = if self.flag("an MBR flag")? {
            Some(StoredMbrs {
                segment_frames: self.usize("a segment length")?,
                blob: self.usize("an MBR blob")?,
            })
        } else {
            None
        };
        let keys = if version >= 4 && self.flag("a keys flag")? {
            Some(StoredKeys {
                family: self.u32("a family")?,
                blob: self.usize("a keys blob")?,
            })
        } else {
            None
        };
        let encoding = if version >= 6 {
            match self.u8("a value encoding")? {
                0 => ValueEncoding::F32,
                1 => ValueEncoding::Unit16,
                e => {
                    self.pos -= 1;
                    return Err(self.error(&format!("value encoding {e} is not 0 or 1")));
                }
            }
        } else {
            ValueEncoding::F32
        };
        Ok(StoredFeatures {
            space,
            columns,
            blob,
            mbrs,
            keys,
            encoding,
        })
    }

    fn column(&mut self) -> Result<StoredColumn, DecodeError> {
        let name = self.str("a column name")?;
        let joint = self.usize("a column's joint")?;
        let flags = self.u8("a column's flags")?;
        if flags > 3 {
            self.pos -= 1;
            return Err(self.error(&format!("a column's flags are {flags}, above 3")));
        }
        Ok(StoredColumn {
            name,
            joint,
            rotation: flags & 1 != 0,
            velocity: flags & 2 != 0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> StoredMotion {
        let joint = |name: &str, parent: Option<usize>, end: bool| StoredJoint {
            name: name.into(),
            parent,
            // The last read back one ulp off through JSON before `float_roundtrip`.
            offset: [0.1, 1e-300, -5.980_082_166_329_764e197],
            channels: vec!["Xrotation".into(), "Zrotation".into()],
            end_site: end.then_some([0.0, -0.0, f64::MIN_POSITIVE]),
        };
        let column = |name: &str, joint, rotation, velocity| StoredColumn {
            name: name.into(),
            joint,
            rotation,
            velocity,
        };
        StoredMotion {
            version: RECORD_VERSION,
            frame_time: 1.0 / 120.0,
            frames: 1234,
            joints: vec![joint("Hips", None, false), joint("Kopf ü", Some(0), true)],
            pelvis: 0,
            across: Some((1, 0)),
            floor: -0.25,
            height: 170.125,
            features: vec![
                StoredFeatures {
                    space: "rotations".into(),
                    columns: vec![
                        column("Hips.qw", 0, true, false),
                        column("Kopf ü.vx", 1, false, true),
                    ],
                    blob: 2,
                    mbrs: Some(StoredMbrs {
                        segment_frames: 16,
                        blob: 1,
                    }),
                    keys: Some(StoredKeys { family: 7, blob: 4 }),
                    encoding: ValueEncoding::F32,
                },
                StoredFeatures {
                    space: "positions".into(),
                    columns: vec![column("Hips.x", 0, true, true)],
                    blob: 3,
                    mbrs: None,
                    keys: None,
                    encoding: ValueEncoding::Unit16,
                },
            ],
            curves: Some(0),
            source: None,
        }
    }

    #[test]
    fn binary_records_round_trip_bit_for_bit() {
        let doc = sample();
        let bytes = encode(&doc).unwrap();
        assert_eq!(bytes[..4], MAGIC);
        assert_eq!(decode(&bytes).unwrap(), doc);
        let bare = StoredMotion {
            across: None,
            curves: None,
            joints: Vec::new(),
            features: Vec::new(),
            ..doc
        };
        assert_eq!(decode(&encode(&bare).unwrap()).unwrap(), bare);
        let sourced = StoredMotion {
            source: Some(StoredSource {
                path: "takes/walk.bvh".into(),
                sha256: "ab".repeat(32),
                bytes: 1 << 40,
            }),
            ..sample()
        };
        assert_eq!(decode(&encode(&sourced).unwrap()).unwrap(), sourced);
        // Version 3 has no keys flag (its spaces read back without keys) and, like 4, no
        // source flag; before 6 no value encoding (every space reads back as `f32`).
        let mut v3 = sample();
        v3.version = 3;
        let bytes = encode(&v3).unwrap();
        assert_eq!(
            bytes.len(),
            encode(&sample()).unwrap().len() - 1 - 2 - 8 - 2
        );
        let back = decode(&bytes).unwrap();
        assert!(back.features.iter().all(|f| f.keys.is_none()));
        let mut v5 = sample();
        v5.version = 5;
        let back = decode(&encode(&v5).unwrap()).unwrap();
        assert!(
            back.features
                .iter()
                .all(|f| f.encoding == ValueEncoding::F32)
        );
        let mut bad = encode(&sample()).unwrap();
        let at = bad.len() - 1 - 1 - 4; // the positions space's encoding, before `curves`
        assert_eq!(bad[at], 1);
        bad[at] = 9;
        let e = decode(&bad).unwrap_err().0;
        assert!(e.contains("value encoding 9"), "{e}");
    }

    #[test]
    fn json_records_of_earlier_versions_still_decode() {
        let doc = StoredMotion {
            version: 2,
            ..sample()
        };
        let json = serde_json::to_vec(&doc).unwrap();
        assert_eq!(decode(&json).unwrap(), doc);
        let v1 = br#"{"version":1,"frame_time":0.5,"frames":3,"joints":[],"pelvis":0,
            "across":null,"floor":0.0,"height":1.0,"features":[]}"#;
        let old = decode(v1).unwrap();
        assert_eq!((old.version, old.curves, old.frames), (1, None, 3));
    }

    #[test]
    fn every_truncation_is_an_error() {
        let bytes = encode(&sample()).unwrap();
        for n in 0..bytes.len() {
            let e = decode(&bytes[..n]).unwrap_err();
            let cut = e.0.contains("truncated") || e.0.contains("bytes left");
            assert!(cut && e.0.starts_with("binary record, byte "), "{n}: {e:?}");
        }
        let mut long = bytes.clone();
        long.push(0);
        assert!(
            decode(&long)
                .unwrap_err()
                .0
                .contains("1 bytes past the end")
        );
    }

    #[test]
    fn damaged_bytes_never_panic_and_say_where() {
        let bytes = encode(&sample()).unwrap();
        for at in 0..bytes.len() {
            for v in [0x00, 0x01, 0x02, 0x7f, 0xc3, 0xff] {
                let mut b = bytes.clone();
                b[at] = v;
                if let Err(e) = decode(&b) {
                    assert!(e.0.contains("byte") || e.0.contains("magic"), "{e:?}");
                }
            }
        }
        let mut huge = bytes.clone();
        // The joint count, after the magic, version, frame time and frame count.
        huge[20..24].copy_from_slice(&u32::MAX.to_le_bytes());
        let e = decode(&huge).unwrap_err();
        assert!(e.0.starts_with("binary record, byte 20: the joint count is 4294967295"));
    }

    #[test]
    fn counts_past_the_format_are_refused_at_encode() {
        let mut doc = sample();
        doc.joints[0].parent = Some(u32::MAX as usize);
        assert!(encode(&doc).is_none());
    }
}
