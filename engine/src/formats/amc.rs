//! AMC (Acclaim motion capture) reader: frames of per-bone dof values, mapped onto the
//! channels of the [`AsfSkeleton`] (see [`super::asf`] for the rotation rule).
//!
//! AMC files store no frame rate; the caller passes one (CMU captured at 120 Hz, the default
//! of the CLI). Frame numbers must increase by one; every bone with dofs must appear once in
//! every frame with exactly its dof count of finite values.

use super::asf::{AsfSkeleton, Dof};
use super::scanner::{Scanner, Token};
use crate::error::{Error, Format, Result};
use crate::model::motion::Motion;
use crate::model::rotation::{IDENTITY, Mat3, axis_rotation, mul, to_euler, transpose};
use crate::model::skeleton::Axis;
use std::path::Path;

/// Reads an AMC file against its skeleton; the motion is named after the file stem.
pub fn read_amc(path: &Path, asf: &AsfSkeleton, fps: f64) -> Result<Motion> {
    let bytes = super::source::read_file(path)?;
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "motion".into());
    let mut m = parse_amc(&bytes, asf, fps, &name, &path.display().to_string())?;
    m.set_source(Some(super::source::source_of(path, &bytes)));
    Ok(m)
}

/// Parses AMC bytes against `asf` at `fps` frames per second.
pub fn parse_amc(
    bytes: &[u8],
    asf: &AsfSkeleton,
    fps: f64,
    name: &str,
    file: &str,
) -> Result<Motion> {
    let err = |line: usize, column: usize, message: String| Error::Parse {
        format: Format::Amc,
        file: file.to_string(),
        line,
        column,
        message,
    };
    if !(fps.is_finite() && fps > 0.0) {
        return Err(err(1, 1, format!("frame rate must be positive, got {fps}")));
    }
    let skeleton = &asf.skeleton;
    let channels = skeleton.channel_count();
    // slot[k] = (joint, dofs) for the root (k = 0) and each bone with dofs.
    let mut radians = asf.radians;
    let mut s = Scanner::new(bytes);
    let mut values: Vec<f32> = Vec::new();
    let mut frame: Option<(i64, usize, Vec<bool>, Vec<f64>)> = None;
    let mut last_number: Option<i64> = None;
    let n_bones = asf.bones.len();
    let finish =
        |f: &mut Option<(i64, usize, Vec<bool>, Vec<f64>)>, values: &mut Vec<f32>| -> Result<()> {
            let Some((number, line, seen, raw)) = f.take() else {
                return Ok(());
            };
            if !seen[0] && !asf.root_dofs.is_empty() {
                return Err(err(line, 1, format!("frame {number} has no 'root' line")));
            }
            for (b, bone) in asf.bones.iter().enumerate() {
                if !bone.dofs.is_empty() && !seen[b + 1] {
                    return Err(err(
                        line,
                        1,
                        format!("frame {number} has no line for bone '{}'", bone.name),
                    ));
                }
            }
            frame_channels(asf, &raw, values);
            Ok(())
        };
    while !s.at_end() {
        let Some(first) = s.next_on_line() else {
            s.skip_line();
            continue;
        };
        let rest: Vec<Token<'_>> = std::iter::from_fn(|| s.next_on_line()).collect();
        s.skip_line();
        if first.text.starts_with(b"#") {
            continue;
        }
        if first.text.starts_with(b":") {
            if first.is(":RADIANS") {
                radians = true;
            } else if first.is(":DEGREES") {
                radians = false;
            }
            continue;
        }
        if rest.is_empty() && first.text.iter().all(u8::is_ascii_digit) {
            let number: i64 = first
                .as_str()
                .parse()
                .map_err(|_| err(first.line, first.column, "frame number too large".into()))?;
            if let Some(prev) = last_number
                && number != prev + 1
            {
                return Err(err(
                    first.line,
                    first.column,
                    format!("frame numbers jump from {prev} to {number}"),
                ));
            }
            finish(&mut frame, &mut values)?;
            last_number = Some(number);
            frame = Some((
                number,
                first.line,
                vec![false; n_bones + 1],
                vec![0.0; (n_bones + 1) * 6],
            ));
            continue;
        }
        let Some((number, _, seen, raw)) = frame.as_mut() else {
            return Err(err(
                first.line,
                first.column,
                format!("expected a frame number, found '{}'", first.as_str()),
            ));
        };
        let name = first.as_str();
        let (slot, dofs) = if name.eq_ignore_ascii_case("root") {
            (0, &asf.root_dofs)
        } else {
            match asf.bone(&name) {
                Some(b) => (b + 1, &asf.bones[b].dofs),
                None => {
                    return Err(err(
                        first.line,
                        first.column,
                        format!("unknown bone '{name}' (not in the ASF skeleton)"),
                    ));
                }
            }
        };
        if seen[slot] {
            return Err(err(
                first.line,
                first.column,
                format!("bone '{name}' appears twice in frame {number}"),
            ));
        }
        seen[slot] = true;
        if rest.len() != dofs.len() {
            let at = rest.get(dofs.len()).unwrap_or(&first);
            return Err(err(
                at.line,
                at.column,
                format!(
                    "bone '{name}' has {} dofs in the ASF, this line gives {} values",
                    dofs.len(),
                    rest.len()
                ),
            ));
        }
        for (i, t) in rest.iter().enumerate() {
            let v = std::str::from_utf8(t.text)
                .ok()
                .and_then(|x| x.parse::<f64>().ok());
            let v = match v {
                Some(v) if v.is_finite() && v.abs() < 1e30 => v,
                Some(_) => {
                    return Err(err(
                        t.line,
                        t.column,
                        format!("value '{}' is not a finite number", t.as_str()),
                    ));
                }
                None => {
                    return Err(err(
                        t.line,
                        t.column,
                        format!("expected a number, found '{}'", t.as_str()),
                    ));
                }
            };
            let v = if radians && matches!(dofs[i], Dof::Rotation(_)) {
                v.to_degrees()
            } else {
                v
            };
            raw[slot * 6 + i] = v;
        }
    }
    finish(&mut frame, &mut values)?;
    let frames = values.len().checked_div(channels).unwrap_or(0);
    if frames == 0 {
        return Err(err(s.line(), 1, "the file holds no frames".into()));
    }
    Motion::from_frame_major(name, skeleton.clone(), 1.0 / fps, &values)
        .map_err(|e| err(s.line(), 1, e.to_string()))
}

/// The dof rotation `M`: dofs applied in listed order about fixed axes.
fn dof_rotation(dofs: &[Dof], values: &[f64]) -> Mat3 {
    dofs.iter()
        .zip(values)
        .fold(IDENTITY, |acc, (d, &v)| match d {
            Dof::Rotation(a) => mul(&axis_rotation(*a, v), &acc),
            Dof::Translation(_) => acc,
        })
}

/// Appends one frame's channel values (in skeleton channel order) from raw dof values.
fn frame_channels(asf: &AsfSkeleton, raw: &[f64], out: &mut Vec<f32>) {
    const ZYX: [Axis; 3] = [Axis::Z, Axis::Y, Axis::X];
    let root = &raw[0..6];
    for (i, d) in asf.root_dofs.iter().enumerate() {
        if let Dof::Translation(_) = d {
            out.push(root[i] as f32);
        }
    }
    if asf.root_dofs.iter().any(|d| matches!(d, Dof::Rotation(_))) {
        let m = mul(&asf.root_axis, &dof_rotation(&asf.root_dofs, root));
        out.extend(to_euler(&m, ZYX).map(|v| v as f32));
    }
    for (b, bone) in asf.bones.iter().enumerate() {
        if bone.dofs.is_empty() {
            continue;
        }
        let m = dof_rotation(&bone.dofs, &raw[(b + 1) * 6..(b + 1) * 6 + 6]);
        let l = mul(&mul(&bone.axis, &m), &transpose(&bone.axis));
        out.extend(to_euler(&l, ZYX).map(|v| v as f32));
    }
}
