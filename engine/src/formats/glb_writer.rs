//! GLB (binary glTF 2.0) export: the skeleton as a node tree with a skin, one animation
//! clip per motion, and a minimal skinned mesh (one thin triangle per bone) so that
//! Blender's importer, and any viewer, shows an armature that moves.
//!
//! Why a mesh: a glTF skin takes effect only through a mesh node that uses it, so importers
//! treat joint nodes without one as plain empties; a stick figure costs three vertices a bone.
//! The rest pose is BVH's (identity rotations, the offsets as translations), so each frame's
//! rotation is the joint's Euler channels as a quaternion, and each joint's BVH channels are
//! recorded in its node's `extras` ([`super::gltf::CHANNELS_EXTRA`]) so that reading the file
//! back gives the same curves. Lengths are written in the motion's own units, which glTF
//! reads as metres.

use crate::error::{Error, Result};
use crate::model::motion::Motion;
use crate::model::rotation::{self, Quat};
use crate::model::skeleton::Skeleton;
use serde_json::{Value, json};
use std::path::Path;

/// The bytes of a GLB holding `motions`, one animation each (named after the motion); all
/// must share one skeleton.
pub fn to_glb(motions: &[Motion]) -> Result<Vec<u8>> {
    let Some(first) = motions.first() else {
        return Err(Error::Request("nothing to export".into()));
    };
    let skeleton = first.skeleton();
    if let Some(m) = motions.iter().find(|m| m.skeleton() != skeleton) {
        return Err(Error::Request(format!(
            "'{}' has another skeleton than '{}': one GLB holds one skeleton (export them to separate files)",
            m.name(),
            first.name()
        )));
    }
    // glTF holds f32: an offset beyond its range would be written as an infinity.
    let too_far = |v: &[f64; 3]| {
        v.iter()
            .any(|x| !x.is_finite() || x.abs() >= f64::from(f32::MAX))
    };
    if let Some(j) = skeleton
        .joints()
        .iter()
        .find(|j| too_far(&j.offset) || j.end_site.as_ref().is_some_and(too_far))
    {
        return Err(Error::Request(format!(
            "joint '{}' has an offset beyond float32's range, which glTF cannot hold",
            j.name
        )));
    }
    let mut out = Builder::default();
    let world = rest_world(skeleton);
    let nodes = out.nodes(skeleton);
    let skin = out.skin(skeleton, &world);
    let mesh = out.stick_mesh(skeleton, &world);
    let animations: Vec<Value> = motions.iter().map(|m| out.animation(m)).collect();
    let mut scene_nodes: Vec<usize> = skeleton
        .joints()
        .iter()
        .enumerate()
        .filter(|(_, j)| j.parent.is_none())
        .map(|(i, _)| i)
        .collect();
    let mut all_nodes = nodes;
    let mut meshes = Vec::new();
    if let Some(mesh) = mesh {
        scene_nodes.push(all_nodes.len());
        all_nodes.push(json!({"name": "stick figure", "mesh": 0, "skin": 0}));
        meshes.push(mesh);
    }
    let mut doc = json!({
        "asset": {"version": "2.0", "generator": "mocapdb"},
        "scene": 0,
        "scenes": [{"nodes": scene_nodes}],
        "nodes": all_nodes,
        "skins": [skin],
        "animations": animations,
        "accessors": out.accessors,
        "bufferViews": out.views,
        "buffers": [{"byteLength": out.bin.len()}],
    });
    if !meshes.is_empty() {
        doc["meshes"] = Value::Array(meshes);
    }
    Ok(glb(&doc, &out.bin))
}

/// Writes `motions` to a GLB file at `path` (see [`to_glb`]).
pub fn write_glb(motions: &[Motion], path: &Path) -> Result<()> {
    let bytes = to_glb(motions)?;
    std::fs::write(path, bytes).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// The GLB container: header, JSON chunk (space-padded), BIN chunk (zero-padded).
fn glb(doc: &Value, bin: &[u8]) -> Vec<u8> {
    let mut json = doc.to_string().into_bytes();
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let mut bin = bin.to_vec();
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    out
}

/// Each joint's position at rest (identity rotations: the offsets add up).
fn rest_world(s: &Skeleton) -> Vec<[f64; 3]> {
    let mut world: Vec<[f64; 3]> = Vec::with_capacity(s.joint_count());
    for j in s.joints() {
        let base = j.parent.map_or([0.0; 3], |p| world[p]);
        world.push([0, 1, 2].map(|i| base[i] + j.offset[i]));
    }
    world
}

/// The binary buffer and the accessors and views over it, as they are appended.
#[derive(Default)]
struct Builder {
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

const FLOAT: u32 = 5126;
const UNSIGNED_SHORT: u32 = 5123;
const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;

impl Builder {
    /// Appends bytes as a new buffer view (4-byte aligned) and returns its index.
    fn view(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let mut v = json!({"buffer": 0, "byteOffset": self.bin.len(), "byteLength": bytes.len()});
        if let Some(t) = target {
            v["target"] = json!(t);
        }
        self.bin.extend_from_slice(bytes);
        self.views.push(v);
        self.views.len() - 1
    }

    /// An accessor of `width`-component floats (`kind`: SCALAR, VEC3, VEC4, MAT4), with
    /// min/max when `bounds`.
    fn floats(
        &mut self,
        values: &[f32],
        width: usize,
        kind: &str,
        bounds: bool,
        target: Option<u32>,
    ) -> usize {
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes, target);
        let count = values.len() / width;
        let mut a =
            json!({"bufferView": view, "componentType": FLOAT, "count": count, "type": kind});
        if bounds {
            let (mut lo, mut hi) = (vec![f32::INFINITY; width], vec![f32::NEG_INFINITY; width]);
            for row in values.chunks_exact(width) {
                for (k, &v) in row.iter().enumerate() {
                    lo[k] = lo[k].min(v);
                    hi[k] = hi[k].max(v);
                }
            }
            a["min"] = json!(lo);
            a["max"] = json!(hi);
        }
        self.accessors.push(a);
        self.accessors.len() - 1
    }

    fn shorts(&mut self, values: &[u16], kind: &str, target: u32) -> usize {
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes, Some(target));
        let width = if kind == "VEC4" { 4 } else { 1 };
        self.accessors.push(json!({
            "bufferView": view, "componentType": UNSIGNED_SHORT,
            "count": values.len() / width, "type": kind
        }));
        self.accessors.len() - 1
    }

    /// One node per joint, at its offset, with its children and recorded channels.
    fn nodes(&mut self, s: &Skeleton) -> Vec<Value> {
        s.joints()
            .iter()
            .enumerate()
            .map(|(i, j)| {
                let channels: Vec<String> = j.channels.iter().map(|c| c.to_string()).collect();
                let mut extras = json!({super::gltf::CHANNELS_EXTRA: channels.join(" ")});
                if let Some(e) = j.end_site {
                    extras[super::gltf::END_SITE_EXTRA] = json!(e);
                }
                let mut n = json!({"name": j.name, "translation": j.offset, "extras": extras});
                if !s.children(i).is_empty() {
                    n["children"] = json!(s.children(i));
                }
                n
            })
            .collect()
    }

    /// The skin: every joint, with inverse bind matrices of the rest pose.
    fn skin(&mut self, s: &Skeleton, world: &[[f64; 3]]) -> Value {
        let mut ibm = Vec::with_capacity(16 * world.len());
        for p in world {
            // Column-major translate(-p).
            ibm.extend_from_slice(&[1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
            ibm.extend(p.iter().map(|v| -*v as f32));
            ibm.push(1.0);
        }
        let accessor = self.floats(&ibm, 16, "MAT4", false, None);
        let root = s
            .joints()
            .iter()
            .position(|j| j.parent.is_none())
            .unwrap_or(0);
        json!({"joints": (0..s.joint_count()).collect::<Vec<_>>(), "inverseBindMatrices": accessor, "skeleton": root})
    }

    /// A thin triangle along each bone of non-zero length, bound to the bone's parent
    /// joint; `None` for a skeleton without such a bone.
    fn stick_mesh(&mut self, s: &Skeleton, world: &[[f64; 3]]) -> Option<Value> {
        let (mut positions, mut joints, mut weights, mut indices) =
            (vec![], vec![], vec![], vec![]);
        for (j, joint) in s.joints().iter().enumerate() {
            let Some(p) = joint.parent else { continue };
            let len = joint.offset.iter().map(|v| v * v).sum::<f64>().sqrt();
            if len < 1e-9 {
                continue;
            }
            let side = perpendicular(joint.offset, 0.08 * len);
            let base = positions.len() as u16 / 3;
            for v in [world[p], world[j], [0, 1, 2].map(|i| world[p][i] + side[i])] {
                positions.extend(v.map(|x| x as f32));
                joints.extend([p as u16, 0, 0, 0]);
                weights.extend([1.0f32, 0.0, 0.0, 0.0]);
            }
            indices.extend([base, base + 1, base + 2]);
            if positions.len() / 3 > usize::from(u16::MAX) - 3 {
                break;
            }
        }
        if indices.is_empty() {
            return None;
        }
        let pos = self.floats(&positions, 3, "VEC3", true, Some(ARRAY_BUFFER));
        let jnt = self.shorts(&joints, "VEC4", ARRAY_BUFFER);
        let wgt = self.floats(&weights, 4, "VEC4", false, Some(ARRAY_BUFFER));
        let idx = self.shorts(&indices, "SCALAR", ELEMENT_ARRAY_BUFFER);
        Some(json!({
            "name": "stick figure",
            "primitives": [{"attributes": {"POSITION": pos, "JOINTS_0": jnt, "WEIGHTS_0": wgt}, "indices": idx}]
        }))
    }

    /// One animation: every joint's rotation (and translation where it has position
    /// channels), one key per frame, linear.
    fn animation(&mut self, m: &Motion) -> Value {
        let n = m.frame_count();
        let times: Vec<f32> = (0..n).map(|f| (f as f64 * m.frame_time()) as f32).collect();
        let input = self.floats(&times, 1, "SCALAR", true, None);
        let (mut samplers, mut channels) = (Vec::new(), Vec::new());
        let s = m.skeleton();
        for j in 0..s.joint_count() {
            let (rotations, translations) = joint_keys(m, j);
            let mut add = |values: Vec<f32>, width: usize, kind: &str, path: &str, b: &mut Self| {
                let output = b.floats(&values, width, kind, false, None);
                samplers.push(json!({"input": input, "output": output, "interpolation": "LINEAR"}));
                channels.push(
                    json!({"sampler": samplers.len() - 1, "target": {"node": j, "path": path}}),
                );
            };
            if let Some(r) = rotations {
                add(r, 4, "VEC4", "rotation", self);
            }
            if let Some(t) = translations {
                add(t, 3, "VEC3", "translation", self);
            }
        }
        json!({
            "name": m.name(),
            "samplers": samplers,
            "channels": channels,
            "extras": {super::gltf::FRAME_TIME_EXTRA: m.frame_time()},
        })
    }
}

/// A joint's keys: quaternions `[x, y, z, w]` (continuous in sign) if it has rotation
/// channels, translations if it has position channels.
fn joint_keys(m: &Motion, j: usize) -> (Option<Vec<f32>>, Option<Vec<f32>>) {
    let joint = m.skeleton().joint(j);
    let has_rotation = joint.channels.iter().any(|c| c.is_rotation());
    let has_position = joint.channels.iter().any(|c| !c.is_rotation());
    let n = m.frame_count();
    let mut rot = has_rotation.then(|| Vec::with_capacity(4 * n));
    let mut pos = has_position.then(|| Vec::with_capacity(3 * n));
    let mut prev: Option<Quat> = None;
    for f in 0..n {
        // The joint's local transform exactly as forward kinematics composes it.
        let (r, t) = crate::model::kinematics::local_transform(m, j, f);
        if let Some(rot) = &mut rot {
            let mut q = rotation::to_quat(&r);
            if prev.is_some_and(|p| p.iter().zip(&q).map(|(a, b)| a * b).sum::<f64>() < 0.0) {
                q = q.map(|v| -v);
            }
            prev = Some(q);
            rot.extend([q[1], q[2], q[3], q[0]].map(|v| v as f32));
        }
        if let Some(pos) = &mut pos {
            pos.extend(t.map(|v| v as f32));
        }
    }
    (rot, pos)
}

/// A vector perpendicular to `d`, of length `len`.
fn perpendicular(d: [f64; 3], len: f64) -> [f64; 3] {
    // Cross with the axis least aligned with d.
    let a = if d[0].abs() <= d[1].abs() && d[0].abs() <= d[2].abs() {
        [1.0, 0.0, 0.0]
    } else if d[1].abs() <= d[2].abs() {
        [0.0, 1.0, 0.0]
    } else {
        [0.0, 0.0, 1.0]
    };
    let c = [
        d[1] * a[2] - d[2] * a[1],
        d[2] * a[0] - d[0] * a[2],
        d[0] * a[1] - d[1] * a[0],
    ];
    let n = c.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-12);
    c.map(|v| v / n * len)
}
