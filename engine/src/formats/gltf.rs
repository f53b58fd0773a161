//! glTF 2.0 import (`.gltf` with embedded or external buffers, `.glb`) through the `gltf`
//! crate: each skin's joints as a skeleton, each animation one motion, sampled at a chosen
//! rate (the keys' own rate by default). Node transforms are evaluated as the spec says
//! (translation, rotation, scale; LINEAR with slerp, STEP, CUBICSPLINE) and every joint's
//! world matrix goes through [`super::scene::bake`], as FBX does. See docs/design.md,
//! "FBX and glTF".

use super::scene::{self, Mat4, SceneJoint};
use crate::error::{Error, Result};
use crate::model::motion::Motion;
use crate::model::rotation::{self, Quat};
use crate::model::skeleton::ChannelKind;
use std::path::Path;

/// Most bytes of external buffers one file may load (beside [`super::MAX_FILE_BYTES`] for
/// the file itself).
const MAX_BUFFER_BYTES: u64 = 1 << 30;

/// Reads a glTF or GLB file: one motion per animation and skeleton, named `stem/clip` (the
/// stem alone for a file with one clip). External buffers are read from the file's folder.
/// `fps` overrides the sampling rate.
pub fn read_gltf(path: &Path, fps: Option<f64>) -> Result<Vec<Motion>> {
    let (bytes, stem) = scene::read_scene(path, "gltf")?;
    let dir = path.parent().unwrap_or(Path::new("."));
    parse_gltf(&bytes, &stem, fps, Some(dir))
        .map(|motions| scene::sourced(motions, path, &bytes))
        .map_err(|e| scene::in_file(path, e))
}

/// [`read_gltf`] on bytes in memory; external buffers are read from `dir` (refused without).
pub fn parse_gltf(
    bytes: &[u8],
    stem: &str,
    fps: Option<f64>,
    dir: Option<&Path>,
) -> Result<Vec<Motion>> {
    let bad = |m: String| Error::InvalidMotion(m);
    // The gltf crate's readers and even its validator index arrays a hostile file sizes
    // (meshes, accessors); what this reader needs is trimmed out and checked first, and a
    // panic that still escapes the crate is this file's error, not a crash.
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let file = document(bytes)?;
        let buffers = load_buffers(&file, dir)?;
        check_accessors(&file.document, &buffers)?;
        Scene::of(&file.document, &buffers)?.motions(stem, fps)
    }))
    .unwrap_or_else(|_| Err(bad("the file's structure is inconsistent".into())))
}

/// The document with only what animation import reads (nodes, skins, animations, accessors,
/// buffer views, buffers, scenes), validated, and the GLB's binary chunk.
fn document(bytes: &[u8]) -> Result<gltf::Gltf> {
    let bad = |m: String| Error::InvalidMotion(m);
    let (json, blob) = if bytes.starts_with(b"glTF") {
        let glb = gltf::binary::Glb::from_slice(bytes)
            .map_err(|e| bad(format!("not a valid GLB file: {e}")))?;
        (glb.json.into_owned(), glb.bin.map(|b| b.into_owned()))
    } else {
        (bytes.to_vec(), None)
    };
    let mut value: serde_json::Value = serde_json::from_slice(&json).map_err(|e| {
        bad(format!(
            "not a valid glTF file: its JSON does not parse: {e}"
        ))
    })?;
    let Some(root) = value.as_object_mut() else {
        return Err(bad(
            "not a valid glTF file: its JSON is not an object".into()
        ));
    };
    const KEPT: [&str; 9] = [
        "asset",
        "scene",
        "scenes",
        "nodes",
        "skins",
        "animations",
        "accessors",
        "bufferViews",
        "buffers",
    ];
    root.retain(|k, _| KEPT.contains(&k.as_str()));
    if let Some(nodes) = root.get_mut("nodes").and_then(|n| n.as_array_mut()) {
        for n in nodes.iter_mut().filter_map(|n| n.as_object_mut()) {
            for key in ["mesh", "camera", "weights", "skin", "extensions"] {
                n.remove(key);
            }
        }
    }
    let root: gltf::json::Root =
        serde_json::from_value(value).map_err(|e| bad(format!("not a valid glTF file: {e}")))?;
    check_indices(&root)?;
    let document = gltf::Document::from_json(root)
        .map_err(|e| bad(format!("not a valid glTF file: {e:?}")))?;
    Ok(gltf::Gltf { document, blob })
}

/// Every index the import follows points into its array. The gltf crate's accessors unwrap
/// them (and, built for fuzzing, a panic aborts), and its validation does not catch them all
/// (found by cargo-fuzz: an animation channel's target node past the node list).
fn check_indices(root: &gltf::json::Root) -> Result<()> {
    let fits = |what: &str, i: usize, len: usize| {
        if i < len {
            Ok(())
        } else {
            Err(Error::InvalidMotion(format!(
                "not a valid glTF file: {what} {i} does not exist ({len} of them)"
            )))
        }
    };
    let (nodes, accessors) = (root.nodes.len(), root.accessors.len());
    for n in &root.nodes {
        for c in n.children.iter().flatten() {
            fits("node", c.value(), nodes)?;
        }
    }
    for s in &root.skins {
        for j in s.joints.iter().chain(&s.skeleton) {
            fits("node", j.value(), nodes)?;
        }
        if let Some(a) = s.inverse_bind_matrices {
            fits("accessor", a.value(), accessors)?;
        }
    }
    for a in &root.animations {
        for c in &a.channels {
            fits("animation sampler", c.sampler.value(), a.samplers.len())?;
            fits("node", c.target.node.value(), nodes)?;
        }
        for s in &a.samplers {
            fits("accessor", s.input.value(), accessors)?;
            fits("accessor", s.output.value(), accessors)?;
        }
    }
    for a in &root.accessors {
        if let Some(v) = a.buffer_view {
            fits("buffer view", v.value(), root.buffer_views.len())?;
        }
    }
    for v in &root.buffer_views {
        fits("buffer", v.buffer.value(), root.buffers.len())?;
    }
    for s in &root.scenes {
        for n in &s.nodes {
            fits("node", n.value(), nodes)?;
        }
    }
    if let Some(s) = root.scene {
        fits("scene", s.value(), root.scenes.len())?;
    }
    for (i, a) in root.animations.iter().enumerate() {
        for c in &a.channels {
            check_sampler(root, i, c, &a.samplers[c.sampler.value()])?;
        }
    }
    Ok(())
}

/// A channel's key times are float scalars and its values what its path needs: float VEC3
/// for translation and scale, VEC4 float or normalised integers for rotation; a channel that
/// is read has an interpolation glTF defines. The gltf
/// crate reads other combinations as the wrong type or reaches `unreachable!` (found by
/// cargo-fuzz: a rotation of unsigned 32-bit integers).
fn check_sampler(
    root: &gltf::json::Root,
    animation: usize,
    channel: &gltf::json::animation::Channel,
    sampler: &gltf::json::animation::Sampler,
) -> Result<()> {
    use gltf::animation::Property;
    use gltf::json::accessor::{ComponentType as C, GenericComponentType, Type};
    use gltf::json::validation::Checked::Valid;
    let kind = |i: usize| {
        let a = &root.accessors[i];
        match (&a.component_type, &a.type_) {
            (Valid(GenericComponentType(c)), Valid(t)) => Some((*c, *t)),
            _ => None,
        }
    };
    let input_ok = kind(sampler.input.value()) == Some((C::F32, Type::Scalar));
    let output_ok = match (&channel.target.path, kind(sampler.output.value())) {
        (Valid(Property::Translation | Property::Scale), k) => k == Some((C::F32, Type::Vec3)),
        (Valid(Property::Rotation), Some((c, Type::Vec4))) => c != C::U32,
        (Valid(Property::Rotation), _) => false,
        // Weights and unknown paths are skipped, never read.
        _ => true,
    };
    if !(input_ok && output_ok) {
        return Err(Error::InvalidMotion(format!(
            "not a valid glTF file: animation {animation} has a channel whose key times or values are of the wrong type"
        )));
    }
    // The crate unwraps the interpolation of a channel it reads, and lets an unknown one
    // through validation.
    let read = matches!(
        channel.target.path,
        Valid(Property::Translation | Property::Rotation | Property::Scale)
    );
    if read && !matches!(sampler.interpolation, Valid(_)) {
        return Err(Error::InvalidMotion(format!(
            "animation {animation}: a channel's interpolation is not LINEAR, STEP or CUBICSPLINE"
        )));
    }
    Ok(())
}

/// Every buffer's bytes: the GLB chunk, a `data:` URI, or a file beside the glTF.
fn load_buffers(file: &gltf::Gltf, dir: Option<&Path>) -> Result<Vec<Vec<u8>>> {
    let mut total = 0u64;
    file.document
        .buffers()
        .map(|b| {
            let data = match b.source() {
                gltf::buffer::Source::Bin => file.blob.clone().ok_or_else(|| {
                    Error::InvalidMotion("a buffer refers to a GLB chunk the file lacks".into())
                })?,
                gltf::buffer::Source::Uri(uri) => buffer_at(uri, dir, &mut total)?,
            };
            if data.len() < b.length() {
                return Err(Error::InvalidMotion(format!(
                    "buffer {} holds {} bytes, less than the {} it declares",
                    b.index(),
                    data.len(),
                    b.length()
                )));
            }
            Ok(data)
        })
        .collect()
}

fn buffer_at(uri: &str, dir: Option<&Path>, total: &mut u64) -> Result<Vec<u8>> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (_, payload) = rest
            .split_once(";base64,")
            .ok_or_else(|| Error::InvalidMotion("a data: URI buffer that is not base64".into()))?;
        use base64::Engine;
        return base64::engine::general_purpose::STANDARD
            .decode(payload)
            .map_err(|e| Error::InvalidMotion(format!("a data: URI buffer does not decode: {e}")));
    }
    let Some(dir) = dir else {
        return Err(Error::InvalidMotion(format!(
            "buffer '{uri}' is an external file, which bytes in memory cannot reach"
        )));
    };
    let relative = Path::new(uri);
    if relative.is_absolute() || uri.contains("..") || uri.contains(':') {
        return Err(Error::InvalidMotion(format!(
            "buffer '{uri}' is not a file beside the glTF file (absolute, parent or URL paths are not followed)"
        )));
    }
    let path = dir.join(relative);
    let len = std::fs::metadata(&path)
        .map_err(|source| Error::Io {
            path: path.clone(),
            source,
        })?
        .len();
    *total = total.saturating_add(len);
    if *total > MAX_BUFFER_BYTES {
        return Err(Error::InvalidMotion(format!(
            "the external buffers are more than {MAX_BUFFER_BYTES} bytes"
        )));
    }
    super::read_file(&path)
}

/// Refuses accessors that the readers would index past their buffer's end, or that are
/// empty (the gltf crate computes `count - 1`).
fn check_accessors(doc: &gltf::Document, buffers: &[Vec<u8>]) -> Result<()> {
    use gltf::json::validation::Checked::Valid;
    for a in doc.accessors() {
        let bad = |m: &str| Error::InvalidMotion(format!("accessor {}: {m}", a.index()));
        // `size()` below unwraps these.
        let raw = &doc.as_json().accessors[a.index()];
        if !(matches!(raw.component_type, Valid(_)) && matches!(raw.type_, Valid(_))) {
            return Err(bad("its component type or type is not one glTF defines"));
        }
        if a.count() == 0 {
            return Err(bad("it holds no element"));
        }
        if a.sparse().is_some() {
            return Err(bad("sparse accessors are not supported"));
        }
        let Some(view) = a.view() else { continue };
        let element = a.size();
        let stride = view.stride().unwrap_or(element);
        let end = (a.count() - 1)
            .checked_mul(stride)
            .and_then(|v| v.checked_add(element))
            .and_then(|v| v.checked_add(a.offset()))
            .ok_or_else(|| bad("its extent overflows"))?;
        let view_end = view.offset().checked_add(view.length());
        let fits_view = end <= view.length();
        let fits_buffer = view_end.is_some_and(|e| e <= buffers[view.buffer().index()].len());
        if !(fits_view && fits_buffer) {
            return Err(bad("it reaches past its buffer view or buffer"));
        }
    }
    Ok(())
}

/// A node's rest transform and, per animation, its sampled channels.
#[derive(Clone)]
struct Trs {
    t: [f64; 3],
    r: Quat,
    s: [f64; 3],
}

/// One animation channel: key times and values (3 or 4 per key, three sets for
/// CUBICSPLINE: in-tangent, value, out-tangent).
struct Channel {
    node: usize,
    property: gltf::animation::Property,
    interpolation: gltf::animation::Interpolation,
    times: Vec<f32>,
    values: Vec<f32>,
}

struct Clip {
    name: String,
    channels: Vec<Channel>,
    /// The frame time a GLB written by mocapdb recorded for the clip.
    frame_time: Option<f64>,
}

struct Scene {
    parent: Vec<Option<usize>>,
    /// Each node's BVH channels and end site, where a GLB written by mocapdb recorded them.
    channels: Vec<Option<Recorded>>,
    rest: Vec<Trs>,
    names: Vec<String>,
    skins: Vec<(String, Vec<usize>)>,
    clips: Vec<Clip>,
}

impl Scene {
    fn of(doc: &gltf::Document, buffers: &[Vec<u8>]) -> Result<Scene> {
        let count = doc.nodes().count();
        let mut parent = vec![None; count];
        for n in doc.nodes() {
            for c in n.children() {
                parent[c.index()] = Some(n.index());
            }
        }
        let rest = doc
            .nodes()
            .map(|n| {
                let (t, r, s) = n.transform().decomposed();
                Trs {
                    t: t.map(f64::from),
                    r: [r[3], r[0], r[1], r[2]].map(f64::from),
                    s: s.map(f64::from),
                }
            })
            .collect();
        let names = doc
            .nodes()
            .map(|n| n.name().unwrap_or("").to_string())
            .collect();
        let mut skins: Vec<(String, Vec<usize>)> = Vec::new();
        for (i, s) in doc.skins().enumerate() {
            let joints: Vec<usize> = s.joints().map(|j| j.index()).collect();
            if !skins.iter().any(|(_, j)| *j == joints) {
                skins.push((
                    s.name().map_or_else(|| format!("skin{i}"), str::to_string),
                    joints,
                ));
            }
        }
        let clips = doc
            .animations()
            .enumerate()
            .map(|(i, a)| clip_of(doc, &a, i, buffers))
            .collect::<Result<_>>()?;
        let channels = doc.nodes().map(|n| recorded_channels(&n)).collect();
        Ok(Scene {
            parent,
            channels,
            rest,
            names,
            skins,
            clips,
        })
    }

    fn motions(&self, stem: &str, fps: Option<f64>) -> Result<Vec<Motion>> {
        if self.skins.is_empty() {
            return Err(Error::InvalidSkeleton(
                "the file holds no skin (no skeleton)".into(),
            ));
        }
        if self.clips.is_empty() {
            return Err(Error::InvalidMotion("the file holds no animation".into()));
        }
        let mut out = Vec::new();
        let several = self.skins.len() > 1;
        for (skin, joints) in &self.skins {
            let prefix = if several {
                format!("{stem}/{skin}")
            } else {
                stem.to_string()
            };
            out.extend(self.skin_motions(&prefix, joints, fps)?);
        }
        Ok(out)
    }

    /// The motions of one skin: every clip that animates one of its joints or ancestors.
    fn skin_motions(&self, stem: &str, joints: &[usize], fps: Option<f64>) -> Result<Vec<Motion>> {
        let mut is_joint = vec![None; self.parent.len()];
        for (i, &n) in joints.iter().enumerate() {
            if n >= is_joint.len() {
                return Err(Error::InvalidSkeleton(format!(
                    "skin joint {n} is not a node"
                )));
            }
            is_joint[n] = Some(i);
        }
        let scene_joints: Vec<SceneJoint> = joints
            .iter()
            .map(|&n| SceneJoint {
                name: self.names[n].clone(),
                parent: self.ancestors(n).find_map(|a| is_joint[a]),
                channels: self.channels[n].as_ref().map(|r| r.0.clone()),
                end_site: self.channels[n].as_ref().and_then(|r| r.1),
            })
            .collect();
        let chains: Vec<Vec<usize>> = joints.iter().map(|&n| self.chain(n)).collect();
        let moves_skin = |c: &Clip| {
            c.channels
                .iter()
                .any(|ch| chains.iter().any(|k| k.contains(&ch.node)))
        };
        let clips: Vec<&Clip> = self.clips.iter().filter(|c| moves_skin(c)).collect();
        if clips.is_empty() {
            return Ok(Vec::new());
        }
        let names: Vec<&str> = clips.iter().map(|c| c.name.as_str()).collect();
        let names = scene::motion_names(stem, &names);
        let rest = self.world(&chains, &self.rest);
        let takes = clips
            .iter()
            .zip(names)
            .map(|(clip, name)| {
                let (begin, end) = clip.span();
                let rate = match (fps, clip.frame_time) {
                    (Some(f), _) => f,
                    (None, Some(t)) => 1.0 / t,
                    (None, None) => clip.key_rate(),
                };
                let frames = scene::frame_count(end - begin, rate)?;
                let chains = &chains;
                Ok(scene::Take {
                    name,
                    frames,
                    frame_time: 1.0 / rate,
                    world: Box::new(move |f| {
                        let t = begin + f as f64 / rate;
                        self.world(chains, &clip.pose(&self.rest, t))
                    }),
                })
            })
            .collect::<Result<Vec<_>>>()?;
        scene::bake(&scene_joints, &rest, &takes)
    }

    fn ancestors(&self, n: usize) -> impl Iterator<Item = usize> + '_ {
        let mut up = self.parent.get(n).copied().flatten();
        let mut steps = 0;
        std::iter::from_fn(move || {
            let p = up?;
            steps += 1;
            // A parent cycle (invalid glTF the validator may let through) ends the walk.
            if steps > self.parent.len() {
                return None;
            }
            up = self.parent[p];
            Some(p)
        })
    }

    /// The node and its ancestors, root first.
    fn chain(&self, n: usize) -> Vec<usize> {
        let mut c: Vec<usize> = std::iter::once(n).chain(self.ancestors(n)).collect();
        c.reverse();
        c
    }

    fn world(&self, chains: &[Vec<usize>], pose: &[Trs]) -> Vec<Mat4> {
        chains
            .iter()
            .map(|chain| {
                chain.iter().fold(scene::IDENTITY4, |m, &n| {
                    let p = &pose[n];
                    scene::mul4(&m, &scene::trs(p.t, p.r, p.s))
                })
            })
            .collect()
    }
}

/// The key under which a GLB written by mocapdb records a joint's BVH channels in the
/// node's `extras` (`"Xposition Yposition Zposition Zrotation Yrotation Xrotation"`).
pub const CHANNELS_EXTRA: &str = "mocapdb_channels";

/// The key of a joint's BVH `End Site` offset (`[x, y, z]`) in its node's `extras`.
pub const END_SITE_EXTRA: &str = "mocapdb_end_site";

/// The key of a clip's frame time in seconds in its animation's `extras`, so a take at
/// 120.00005 fps reads back at its own rate, not the nearest whole one.
pub const FRAME_TIME_EXTRA: &str = "mocapdb_frame_time";

/// What a GLB written by mocapdb recorded of a joint: its channels and end site.
type Recorded = (Vec<ChannelKind>, Option<[f64; 3]>);

fn recorded_channels(node: &gltf::Node<'_>) -> Option<Recorded> {
    let raw = node.extras().as_ref()?;
    let value: serde_json::Value = serde_json::from_str(raw.get()).ok()?;
    let text = value.get(CHANNELS_EXTRA)?.as_str()?;
    let channels = text
        .split_whitespace()
        .map(ChannelKind::from_bvh_name)
        .collect::<Option<_>>()?;
    let end = value.get(END_SITE_EXTRA).and_then(|v| {
        let a = v.as_array()?;
        let xyz: Vec<f64> = a.iter().filter_map(serde_json::Value::as_f64).collect();
        (xyz.len() == 3 && xyz.iter().all(|x| x.is_finite())).then(|| [xyz[0], xyz[1], xyz[2]])
    });
    Some((channels, end))
}

fn clip_of(
    doc: &gltf::Document,
    a: &gltf::Animation<'_>,
    index: usize,
    buffers: &[Vec<u8>],
) -> Result<Clip> {
    use gltf::animation::Property;
    use gltf::animation::util::ReadOutputs;
    let mut channels = Vec::new();
    let raw = &doc.as_json().animations[a.index()];
    for (ch, raw_channel) in a.channels().zip(&raw.channels) {
        use gltf::json::validation::Checked;
        // The crate's `property()` unwraps the path, which its validation lets through
        // unknown: read it checked and skip a channel whose path this reader does not know
        // (an extension's). Samplers were checked with the document (`check_sampler`).
        let property = match raw_channel.target.path {
            Checked::Valid(p) if p != Property::MorphTargetWeights => p,
            _ => continue,
        };
        let reader = ch.reader(|b| buffers.get(b.index()).map(Vec::as_slice));
        let times: Vec<f32> = reader
            .read_inputs()
            .ok_or_else(|| Error::InvalidMotion("an animation sampler without key times".into()))?
            .collect();
        let values: Vec<f32> = match reader.read_outputs() {
            Some(ReadOutputs::Translations(v)) | Some(ReadOutputs::Scales(v)) => {
                v.flatten().collect()
            }
            Some(ReadOutputs::Rotations(v)) => v.into_f32().flatten().collect(),
            _ => {
                return Err(Error::InvalidMotion(
                    "an animation sampler without values".into(),
                ));
            }
        };
        let interpolation = ch.sampler().interpolation();
        let width = if property == Property::Rotation { 4 } else { 3 };
        let sets = if interpolation == gltf::animation::Interpolation::CubicSpline {
            3
        } else {
            1
        };
        let finite = times.iter().chain(&values).all(|v| v.is_finite());
        let sorted = times.windows(2).all(|w| w[0] <= w[1]);
        if times.is_empty() || values.len() != times.len() * width * sets || !finite || !sorted {
            return Err(Error::InvalidMotion(format!(
                "animation {index}: a channel's keys and values do not agree (or are not finite and increasing)"
            )));
        }
        channels.push(Channel {
            node: ch.target().node().index(),
            property,
            interpolation,
            times,
            values,
        });
    }
    let frame_time = a
        .extras()
        .as_ref()
        .and_then(|raw| serde_json::from_str::<serde_json::Value>(raw.get()).ok())
        .and_then(|v| v.get(FRAME_TIME_EXTRA)?.as_f64())
        .filter(|t| t.is_finite() && (0.0001..=10.0).contains(t));
    Ok(Clip {
        name: a
            .name()
            .map_or_else(|| format!("{}", index + 1), str::to_string),
        channels,
        frame_time,
    })
}

impl Clip {
    /// The first and last key time over its channels.
    fn span(&self) -> (f64, f64) {
        let first = self.channels.iter().map(|c| f64::from(c.times[0]));
        let last = self
            .channels
            .iter()
            .filter_map(|c| c.times.last().map(|&t| f64::from(t)));
        let begin = first.fold(f64::INFINITY, f64::min);
        let end = last.fold(f64::NEG_INFINITY, f64::max);
        if begin.is_finite() && end >= begin {
            (begin, end)
        } else {
            (0.0, 0.0)
        }
    }

    /// The keys' own rate: one over the median key interval, rounded to a whole rate when
    /// within 1% of one; 30 fps when the clip has no two keys.
    fn key_rate(&self) -> f64 {
        let mut gaps: Vec<f64> = self
            .channels
            .iter()
            .flat_map(|c| c.times.windows(2).map(|w| f64::from(w[1] - w[0])))
            .filter(|g| *g > 1e-6)
            .collect();
        if gaps.is_empty() {
            return 30.0;
        }
        gaps.sort_by(f64::total_cmp);
        let rate = 1.0 / gaps[gaps.len() / 2];
        let whole = rate.round();
        let rate = if (rate - whole).abs() < 0.01 * whole {
            whole
        } else {
            rate
        };
        rate.clamp(1.0, 1000.0)
    }

    /// Every node's transform at time `t`: its rest transform with the animated properties
    /// replaced.
    fn pose(&self, rest: &[Trs], t: f64) -> Vec<Trs> {
        use gltf::animation::Property;
        let mut out = rest.to_vec();
        for c in &self.channels {
            let Some(p) = out.get_mut(c.node) else {
                continue;
            };
            match c.property {
                Property::Translation => p.t = vec3(&sample(c, t, 3)),
                Property::Scale => p.s = vec3(&sample(c, t, 3)),
                Property::Rotation => {
                    let q = sample(c, t, 4);
                    p.r = [q[3], q[0], q[1], q[2]];
                }
                Property::MorphTargetWeights => {}
            }
        }
        out
    }
}

fn vec3(v: &[f64]) -> [f64; 3] {
    [v[0], v[1], v[2]]
}

/// A channel's value at time `t` (clamped to its keys), `width` components.
fn sample(c: &Channel, t: f64, width: usize) -> Vec<f64> {
    use gltf::animation::Interpolation;
    let cubic = c.interpolation == Interpolation::CubicSpline;
    let key = |i: usize| -> Vec<f64> {
        let base = if cubic {
            (3 * i + 1) * width
        } else {
            i * width
        };
        c.values[base..base + width]
            .iter()
            .map(|&v| f64::from(v))
            .collect()
    };
    let times = &c.times;
    let last = times.len() - 1;
    if t <= f64::from(times[0]) {
        return key(0);
    }
    if t >= f64::from(times[last]) {
        return key(last);
    }
    let i = times
        .partition_point(|&k| f64::from(k) <= t)
        .saturating_sub(1)
        .min(last - 1);
    let (t0, t1) = (f64::from(times[i]), f64::from(times[i + 1]));
    let dt = t1 - t0;
    let u = if dt > 0.0 { (t - t0) / dt } else { 0.0 };
    match c.interpolation {
        Interpolation::Step => key(i),
        Interpolation::Linear if width == 4 => {
            let (a, b) = (key(i), key(i + 1));
            let q = rotation::slerp(&[a[3], a[0], a[1], a[2]], &[b[3], b[0], b[1], b[2]], u);
            vec![q[1], q[2], q[3], q[0]]
        }
        Interpolation::Linear => {
            let (a, b) = (key(i), key(i + 1));
            (0..width).map(|k| a[k] + u * (b[k] - a[k])).collect()
        }
        Interpolation::CubicSpline => {
            let at =
                |i: usize, set: usize, k: usize| f64::from(c.values[(3 * i + set) * width + k]);
            let (u2, u3) = (u * u, u * u * u);
            let v: Vec<f64> = (0..width)
                .map(|k| {
                    (2.0 * u3 - 3.0 * u2 + 1.0) * at(i, 1, k)
                        + (u3 - 2.0 * u2 + u) * dt * at(i, 2, k)
                        + (-2.0 * u3 + 3.0 * u2) * at(i + 1, 1, k)
                        + (u3 - u2) * dt * at(i + 1, 0, k)
                })
                .collect();
            if width == 4 {
                let n = v.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-12);
                v.iter().map(|x| x / n).collect()
            } else {
                v
            }
        }
    }
}
