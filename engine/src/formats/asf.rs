//! ASF (Acclaim skeleton file) reader, the CMU database's native skeleton format.
//!
//! Each bone becomes a joint of a BVH-style [`Skeleton`] whose rest frames are aligned with
//! the world: the joint sits at the bone's start (its parent bone's end), its OFFSET is the
//! parent bone's `direction * length`, and a leaf bone gets an End Site at its own end. A
//! bone with rotation dofs gets channels `Zrotation Yrotation Xrotation`; the AMC reader fills
//! them with the Euler decomposition of `C * M * C^-1`, where `C` is the bone's `axis`
//! rotation and `M` the frame's dof rotation (dofs applied in listed order about fixed axes,
//! so `dof rx ry rz` gives `M = Rz * Ry * Rx`). That is the rule common CMU tools use, and it
//! makes an AMC trial's curves comparable with the same trial's BVH conversion.
//!
//! Lengths stay in the file's units (`:units length` is reported, not applied); angles given
//! in radians (`angle rad`) are converted to degrees.

use super::scanner::{Scanner, Token};
use crate::error::{Error, Format, Result};
use crate::model::rotation::{Mat3, axis_rotation, mul};
use crate::model::skeleton::{Axis, ChannelKind, Joint, Skeleton};
use std::path::Path;

/// A degree of freedom of an ASF bone, in AMC value order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dof {
    /// Rotation about an axis.
    Rotation(Axis),
    /// Translation along an axis (root only).
    Translation(Axis),
}

/// One bone of an ASF skeleton.
#[derive(Debug, Clone, PartialEq)]
pub struct Bone {
    /// Bone name.
    pub name: String,
    /// Unit direction in rest (world) coordinates.
    pub direction: [f64; 3],
    /// Length in file units.
    pub length: f64,
    /// The axis rotation `C` (see the module docs).
    pub axis: Mat3,
    /// Degrees of freedom, in the order AMC lists their values.
    pub dofs: Vec<Dof>,
}

/// A parsed ASF file: the bones plus the BVH-style skeleton built from them.
#[derive(Debug, Clone, PartialEq)]
pub struct AsfSkeleton {
    /// `:name` of the file.
    pub name: String,
    /// `:units length` (1.0 if absent).
    pub length_unit: f64,
    /// True if `:units angle` is radians.
    pub radians: bool,
    /// Root dofs in AMC value order.
    pub root_dofs: Vec<Dof>,
    /// Root orientation rotation (from `axis` and `orientation`).
    pub root_axis: Mat3,
    /// Bones, in skeleton joint order (joint `i + 1` is bone `i`; joint 0 is the root).
    pub bones: Vec<Bone>,
    /// The skeleton.
    pub skeleton: Skeleton,
}

impl AsfSkeleton {
    /// Index into [`Self::bones`] of a bone name.
    pub fn bone(&self, name: &str) -> Option<usize> {
        self.bones
            .iter()
            .position(|b| b.name.eq_ignore_ascii_case(name))
    }
}

/// Reads an ASF file from disk.
pub fn read_asf(path: &Path) -> Result<AsfSkeleton> {
    let bytes = super::source::read_file(path)?;
    parse_asf(&bytes, &path.display().to_string())
}

struct Raw {
    bone: Bone,
    line: usize,
}

/// Parses ASF bytes; `file` names the input in errors.
pub fn parse_asf(bytes: &[u8], file: &str) -> Result<AsfSkeleton> {
    let mut p = AsfParser {
        s: Scanner::new(bytes),
        file,
    };
    p.parse()
}

struct AsfParser<'a> {
    s: Scanner<'a>,
    file: &'a str,
}

fn axis_of(c: u8) -> Option<Axis> {
    match c.to_ascii_lowercase() {
        b'x' => Some(Axis::X),
        b'y' => Some(Axis::Y),
        b'z' => Some(Axis::Z),
        _ => None,
    }
}

/// Rotation of angles (degrees, indexed by axis) applied in `order` about fixed axes.
fn fixed_axes_rotation(order: &[Axis], angles: [f64; 3]) -> Mat3 {
    order
        .iter()
        .fold(crate::model::rotation::IDENTITY, |acc, &a| {
            mul(&axis_rotation(a, angles[a.index()]), &acc)
        })
}

impl<'a> AsfParser<'a> {
    fn err(&self, t: Option<&Token<'_>>, message: String) -> Error {
        let (line, column) = t.map_or((self.s.line(), self.s.column()), |t| (t.line, t.column));
        Error::Parse {
            format: Format::Asf,
            file: self.file.to_string(),
            line,
            column,
            message,
        }
    }

    /// The tokens of the next non-empty, non-comment line.
    fn line(&mut self) -> Option<Vec<Token<'a>>> {
        loop {
            if self.s.at_end() {
                return None;
            }
            let mut toks = Vec::new();
            while let Some(t) = self.s.next_on_line() {
                toks.push(t);
            }
            self.s.skip_line();
            if let Some(first) = toks.first() {
                if first.text.starts_with(b"#") {
                    continue;
                }
                return Some(toks);
            }
        }
    }

    fn num(&self, t: Option<&Token<'_>>, line: &[Token<'_>], what: &str) -> Result<f64> {
        let Some(t) = t else {
            return Err(self.err(
                line.last(),
                format!("expected {what} at the end of the line"),
            ));
        };
        match std::str::from_utf8(t.text)
            .ok()
            .and_then(|s| s.parse::<f64>().ok())
        {
            Some(v) if v.is_finite() => Ok(v),
            _ => Err(self.err(Some(t), format!("expected {what}, found '{}'", t.as_str()))),
        }
    }

    fn vec3(&self, line: &[Token<'_>], what: &str) -> Result<[f64; 3]> {
        Ok([
            self.num(line.get(1), line, what)?,
            self.num(line.get(2), line, what)?,
            self.num(line.get(3), line, what)?,
        ])
    }

    fn dofs(&self, line: &[Token<'_>], root: bool) -> Result<Vec<Dof>> {
        let mut out = Vec::new();
        for t in &line[1..] {
            let s = t.text.to_ascii_lowercase();
            let dof = match (s.as_slice(), axis_of(s.get(1).copied().unwrap_or(0))) {
                ([b'r', _], Some(a)) => Dof::Rotation(a),
                ([b't', _], Some(a)) if root => Dof::Translation(a),
                ([b't', _], Some(_)) | (b"l", _) => {
                    return Err(self.err(Some(t), format!(
                        "dof '{}' (translation or length on a bone) is not supported; only the root may translate",
                        t.as_str()
                    )));
                }
                _ => {
                    return Err(self.err(
                        Some(t),
                        format!(
                            "expected a dof (rx ry rz{}), found '{}'",
                            if root { " tx ty tz" } else { "" },
                            t.as_str()
                        ),
                    ));
                }
            };
            if out.contains(&dof) {
                return Err(self.err(Some(t), format!("dof '{}' listed twice", t.as_str())));
            }
            out.push(dof);
        }
        Ok(out)
    }

    fn axis_line(&self, line: &[Token<'_>], radians: bool) -> Result<Mat3> {
        let mut v = self.vec3(line, "an axis angle")?;
        if radians {
            v = v.map(f64::to_degrees);
        }
        let order = self.order_token(line.get(4), line)?;
        Ok(fixed_axes_rotation(&order, v))
    }

    fn order_token(&self, t: Option<&Token<'_>>, line: &[Token<'_>]) -> Result<Vec<Axis>> {
        let Some(t) = t else {
            return Ok(vec![Axis::X, Axis::Y, Axis::Z]);
        };
        let order: Option<Vec<Axis>> = t.text.iter().map(|&c| axis_of(c)).collect();
        match order {
            Some(o) if o.len() == 3 && o[0] != o[1] && o[1] != o[2] && o[0] != o[2] => Ok(o),
            _ => Err(self.err(
                Some(t).or(line.first()),
                format!(
                    "expected a rotation order such as XYZ, found '{}'",
                    t.as_str()
                ),
            )),
        }
    }

    fn parse(&mut self) -> Result<AsfSkeleton> {
        let mut name = String::from("asf");
        let mut length_unit = 1.0;
        let mut radians = false;
        let mut root_dofs = vec![
            Dof::Translation(Axis::X),
            Dof::Translation(Axis::Y),
            Dof::Translation(Axis::Z),
            Dof::Rotation(Axis::X),
            Dof::Rotation(Axis::Y),
            Dof::Rotation(Axis::Z),
        ];
        let mut root_axis_order = vec![Axis::X, Axis::Y, Axis::Z];
        let mut root_orientation = [0.0; 3];
        let mut root_position = [0.0; 3];
        let mut bones: Vec<Raw> = Vec::new();
        let mut edges: Vec<(String, Token<'a>)> = Vec::new();
        let mut section = String::new();
        let mut current: Option<Raw> = None;
        let mut saw_bonedata = false;
        while let Some(line) = self.line() {
            let first = line[0];
            if first.text.starts_with(b":") {
                if current.is_some() {
                    return Err(self.err(
                        Some(&first),
                        "section starts before the bone's 'end'".into(),
                    ));
                }
                section = first.as_str().to_ascii_lowercase();
                match section.as_str() {
                    ":name" => {
                        name = line[1..]
                            .iter()
                            .map(|t| t.as_str().into_owned())
                            .collect::<Vec<_>>()
                            .join(" ");
                    }
                    ":bonedata" => saw_bonedata = true,
                    _ => {}
                }
                continue;
            }
            let key = first.as_str().to_ascii_lowercase();
            match section.as_str() {
                ":units" => match key.as_str() {
                    "length" => length_unit = self.num(line.get(1), &line, "a length unit")?,
                    "angle" => {
                        let v = line
                            .get(1)
                            .map(|t| t.as_str().to_ascii_lowercase())
                            .unwrap_or_default();
                        radians = match v.as_str() {
                            "deg" | "degree" | "degrees" => false,
                            "rad" | "radian" | "radians" => true,
                            _ => {
                                return Err(self.err(
                                    line.get(1).or(Some(&first)),
                                    format!("expected 'deg' or 'rad', found '{v}'"),
                                ));
                            }
                        };
                    }
                    _ => {}
                },
                ":root" => match key.as_str() {
                    "order" => root_dofs = self.dofs(&line, true)?,
                    "axis" => root_axis_order = self.order_token(line.get(1), &line)?,
                    "position" => root_position = self.vec3(&line, "a root position")?,
                    "orientation" => root_orientation = self.vec3(&line, "a root orientation")?,
                    _ => {}
                },
                ":bonedata" => self.bone_line(&line, &mut current, &mut bones, radians)?,
                ":hierarchy" => match key.as_str() {
                    "begin" | "end" => {}
                    _ => {
                        for child in &line[1..] {
                            edges.push((first.as_str().into_owned(), *child));
                        }
                    }
                },
                _ => {}
            }
        }
        if current.is_some() {
            return Err(self.err(None, "file ends inside a bone's begin/end block".into()));
        }
        if !saw_bonedata {
            return Err(self.err(
                None,
                "no :bonedata section: this is not an ASF skeleton".into(),
            ));
        }
        let _ = root_position;
        let root_axis = {
            let mut o = root_orientation;
            if radians {
                o = o.map(f64::to_degrees);
            }
            fixed_axes_rotation(&root_axis_order, o)
        };
        self.build(
            name,
            length_unit,
            radians,
            root_dofs,
            root_axis,
            bones,
            edges,
        )
    }

    fn bone_line(
        &self,
        line: &[Token<'_>],
        current: &mut Option<Raw>,
        bones: &mut Vec<Raw>,
        radians: bool,
    ) -> Result<()> {
        let first = &line[0];
        let key = first.as_str().to_ascii_lowercase();
        if key == "begin" {
            if current.is_some() {
                return Err(self.err(Some(first), "'begin' inside a bone block".into()));
            }
            if bones.len() >= super::bvh_reader::MAX_JOINTS {
                return Err(self.err(Some(first), "too many bones".into()));
            }
            *current = Some(Raw {
                bone: Bone {
                    name: String::new(),
                    direction: [0.0; 3],
                    length: 0.0,
                    axis: crate::model::rotation::IDENTITY,
                    dofs: Vec::new(),
                },
                line: first.line,
            });
            return Ok(());
        }
        if key == "end" {
            let Some(raw) = current.take() else {
                return Err(self.err(Some(first), "'end' without 'begin'".into()));
            };
            if raw.bone.name.is_empty() {
                return Err(self.err(Some(first), "bone block without a name".into()));
            }
            bones.push(raw);
            return Ok(());
        }
        let Some(raw) = current.as_mut() else {
            // Limit lines continue after `dof`; anything else outside a block is an error.
            if first.text.starts_with(b"(") {
                return Ok(());
            }
            return Err(self.err(
                Some(first),
                format!("expected 'begin', found '{}'", first.as_str()),
            ));
        };
        match key.as_str() {
            "name" => {
                raw.bone.name = line
                    .get(1)
                    .map(|t| t.as_str().into_owned())
                    .ok_or_else(|| self.err(Some(first), "expected a bone name".into()))?
            }
            "direction" => raw.bone.direction = self.vec3(line, "a direction component")?,
            "length" => raw.bone.length = self.num(line.get(1), line, "a bone length")?,
            "axis" => raw.bone.axis = self.axis_line(line, radians)?,
            "dof" => raw.bone.dofs = self.dofs(line, false)?,
            _ => {} // id, limits (and their continuation lines), bodymass, cofmass
        }
        Ok(())
    }

    #[allow(clippy::too_many_arguments)]
    fn build(
        &self,
        name: String,
        length_unit: f64,
        radians: bool,
        root_dofs: Vec<Dof>,
        root_axis: Mat3,
        raw: Vec<Raw>,
        edges: Vec<(String, Token<'a>)>,
    ) -> Result<AsfSkeleton> {
        let find = |n: &str| raw.iter().position(|r| r.bone.name.eq_ignore_ascii_case(n));
        // children[0] = root's children; children[i + 1] = bone i's children.
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); raw.len() + 1];
        let mut has_parent = vec![false; raw.len()];
        for (parent, child) in &edges {
            let p = if parent.eq_ignore_ascii_case("root") {
                0
            } else {
                find(parent).map(|i| i + 1).ok_or_else(|| {
                    self.err(
                        Some(child),
                        format!("hierarchy names unknown parent bone '{parent}'"),
                    )
                })?
            };
            let c = find(&child.as_str()).ok_or_else(|| {
                self.err(
                    Some(child),
                    format!("hierarchy names unknown bone '{}'", child.as_str()),
                )
            })?;
            if has_parent[c] {
                return Err(self.err(
                    Some(child),
                    format!("bone '{}' has two parents", child.as_str()),
                ));
            }
            has_parent[c] = true;
            children[p].push(c);
        }
        if let Some(i) = has_parent.iter().position(|h| !h) {
            return Err(Error::Parse {
                format: Format::Asf,
                file: self.file.to_string(),
                line: raw[i].line,
                column: 1,
                message: format!("bone '{}' is not in the :hierarchy", raw[i].bone.name),
            });
        }
        let zyx = vec![
            ChannelKind::Rotation(Axis::Z),
            ChannelKind::Rotation(Axis::Y),
            ChannelKind::Rotation(Axis::X),
        ];
        let mut root_channels: Vec<ChannelKind> = root_dofs
            .iter()
            .filter_map(|d| match d {
                Dof::Translation(a) => Some(ChannelKind::Position(*a)),
                Dof::Rotation(_) => None,
            })
            .collect();
        if root_dofs.iter().any(|d| matches!(d, Dof::Rotation(_))) {
            root_channels.extend(zyx.iter().copied());
        }
        let mut joints = vec![Joint {
            name: "root".into(),
            parent: None,
            offset: [0.0; 3],
            channels: root_channels,
            end_site: None,
        }];
        let mut order: Vec<usize> = Vec::new();
        // Depth-first, children in hierarchy order; (bone, parent joint, parent bone).
        let mut stack: Vec<(usize, usize, Option<usize>)> =
            children[0].iter().rev().map(|&c| (c, 0, None)).collect();
        while let Some((b, parent_joint, parent_bone)) = stack.pop() {
            let offset = parent_bone.map_or([0.0; 3], |p: usize| {
                let pb = &raw[p].bone;
                pb.direction.map(|d| d * pb.length)
            });
            let bone = &raw[b].bone;
            let leaf = children[b + 1].is_empty();
            joints.push(Joint {
                name: bone.name.clone(),
                parent: Some(parent_joint),
                offset,
                channels: if bone.dofs.is_empty() {
                    Vec::new()
                } else {
                    zyx.clone()
                },
                end_site: leaf.then(|| bone.direction.map(|d| d * bone.length)),
            });
            order.push(b);
            let me = joints.len() - 1;
            for &c in children[b + 1].iter().rev() {
                stack.push((c, me, Some(b)));
            }
        }
        if order.len() != raw.len() {
            return Err(self.err(
                None,
                "some bones are not connected to the root (a cycle in :hierarchy?)".into(),
            ));
        }
        let skeleton = Skeleton::new(joints).map_err(|e| self.err(None, e.to_string()))?;
        let bones = order.into_iter().map(|b| raw[b].bone.clone()).collect();
        Ok(AsfSkeleton {
            name,
            length_unit,
            radians,
            root_dofs,
            root_axis,
            bones,
            skeleton,
        })
    }
}
