//! FBX import through ufbx (binary and ASCII FBX, 6.x-7.7): the limb-node hierarchy as the
//! skeleton, each animation stack (take) as one motion, baked at the take's frame rate over
//! the take's own time span. ufbx folds pre/post-rotations, pivots and joint orients into
//! each node's local transform; [`super::scene::bake`] turns the evaluated world matrices
//! into the motion model. See docs/design.md, "FBX and glTF".

use super::scene::{self, Mat4, SceneJoint};
use crate::error::{Error, Result};
use crate::model::motion::Motion;
use std::path::Path;

/// The most memory ufbx may take for one file (its parse and its result each): a hostile
/// file that claims huge arrays fails with an error instead of exhausting the machine.
const MEMORY_LIMIT: usize = 1 << 30;

/// Deepest node tree accepted (ufbx refuses deeper files).
const NODE_DEPTH_LIMIT: u32 = 256;

/// The unit FBX scenes are converted to: metres, glTF's, so a take reads the same from both
/// (the CMU FBX files were made from the BVH takes with one BVH unit as one metre, so they
/// read back in the BVH's numbers).
const UNIT_METERS: f64 = 1.0;

/// Reads an FBX file: one motion per take with keyframes, named after the file's stem (or
/// `stem/take` when the file holds several takes). `fps` overrides the take's frame rate.
pub fn read_fbx(path: &Path, fps: Option<f64>) -> Result<Vec<Motion>> {
    let (bytes, stem) = scene::read_scene(path, "fbx")?;
    parse_fbx(&bytes, &stem, fps)
        .map(|motions| scene::sourced(motions, path, &bytes))
        .map_err(|e| scene::in_file(path, e))
}

/// [`read_fbx`] on bytes already in memory; `stem` names the motions.
pub fn parse_fbx(bytes: &[u8], stem: &str, fps: Option<f64>) -> Result<Vec<Motion>> {
    let scene = load(bytes)?;
    let bones: Vec<&ufbx::Node> = scene
        .nodes
        .iter()
        .map(|n| &**n)
        .filter(|n| n.bone.is_some())
        .collect();
    if bones.is_empty() {
        return Err(Error::InvalidSkeleton(
            "the file holds no skeleton (no LimbNode or skeleton root)".into(),
        ));
    }
    let joints = joints_of(&bones);
    if scene.anim_curves.is_empty() {
        return Err(Error::InvalidMotion(
            "the file holds no keyframes (a skeleton or a static pose only): nothing to import"
                .into(),
        ));
    }
    let stacks: Vec<&ufbx::AnimStack> = scene.anim_stacks.iter().map(|s| &**s).collect();
    if stacks.is_empty() {
        return Err(Error::InvalidMotion("the file holds no take".into()));
    }
    let names = take_names(stem, &stacks);
    let rate = take_rate(fps, scene.settings.frames_per_second)?;
    let rest: Vec<Mat4> = world_of(&bones, |n| n.local_transform);
    let bones = &bones;
    let takes = stacks
        .iter()
        .zip(names)
        .map(|(stack, name)| {
            let span = (stack.time_end - stack.time_begin).max(0.0);
            let (begin, anim) = (stack.time_begin, &stack.anim);
            Ok(scene::Take {
                name,
                frames: scene::frame_count(span, rate)?,
                frame_time: 1.0 / rate,
                world: Box::new(move |f| {
                    let t = begin + f as f64 / rate;
                    world_of(bones, |n| ufbx::evaluate_transform(anim, n, t))
                }),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    scene::bake(&joints, &rest, &takes)
}

fn load(bytes: &[u8]) -> Result<ufbx::SceneRoot> {
    let limits = || ufbx::AllocatorOpts {
        memory_limit: MEMORY_LIMIT,
        ..Default::default()
    };
    let opts = ufbx::LoadOpts {
        temp_allocator: limits(),
        result_allocator: limits(),
        ignore_geometry: true,
        ignore_embedded: true,
        load_external_files: false,
        node_depth_limit: NODE_DEPTH_LIMIT,
        target_axes: ufbx::CoordinateAxes::right_handed_y_up(),
        target_unit_meters: UNIT_METERS,
        space_conversion: ufbx::SpaceConversion::AdjustTransforms,
        ..Default::default()
    };
    ufbx::load_memory(bytes, opts).map_err(|e| {
        Error::InvalidMotion(format!(
            "not a readable FBX file: {}",
            e.description.as_ref()
        ))
    })
}

/// The joints: each bone's parent is its nearest ancestor that is a bone.
fn joints_of(bones: &[&ufbx::Node]) -> Vec<SceneJoint> {
    let index: std::collections::HashMap<u32, usize> = bones
        .iter()
        .enumerate()
        .map(|(i, b)| (b.element.element_id, i))
        .collect();
    bones
        .iter()
        .map(|b| {
            let mut up = b.parent.as_ref();
            let parent = loop {
                match up {
                    None => break None,
                    Some(p) => match index.get(&p.element.element_id) {
                        Some(&i) => break Some(i),
                        None => up = p.parent.as_ref(),
                    },
                }
            };
            SceneJoint {
                name: b.element.name.as_ref().to_string(),
                parent,
                channels: None,
                end_site: None,
            }
        })
        .collect()
}

/// Each bone's world matrix, its ancestors' transforms (bones or not) given by `local`.
fn world_of(bones: &[&ufbx::Node], local: impl Fn(&ufbx::Node) -> ufbx::Transform) -> Vec<Mat4> {
    let mut memo: std::collections::HashMap<u32, Mat4> = std::collections::HashMap::new();
    bones.iter().map(|b| world(b, &local, &mut memo)).collect()
}

fn world(
    node: &ufbx::Node,
    local: &impl Fn(&ufbx::Node) -> ufbx::Transform,
    memo: &mut std::collections::HashMap<u32, Mat4>,
) -> Mat4 {
    if let Some(m) = memo.get(&node.element.element_id) {
        return *m;
    }
    // The chain up to the first memoised ancestor, walked without recursion (deep files).
    let mut chain = vec![node];
    let mut up = node.parent.as_ref();
    let mut base = scene::IDENTITY4;
    while let Some(p) = up {
        if let Some(m) = memo.get(&p.element.element_id) {
            base = *m;
            break;
        }
        chain.push(p);
        up = p.parent.as_ref();
    }
    for n in chain.into_iter().rev() {
        let t = local(n);
        let m = scene::trs(
            [t.translation.x, t.translation.y, t.translation.z],
            [t.rotation.w, t.rotation.x, t.rotation.y, t.rotation.z],
            [t.scale.x, t.scale.y, t.scale.z],
        );
        base = scene::mul4(&base, &m);
        memo.insert(n.element.element_id, base);
    }
    base
}

fn take_names(stem: &str, stacks: &[&ufbx::AnimStack]) -> Vec<String> {
    let names: Vec<&str> = stacks.iter().map(|s| s.element.name.as_ref()).collect();
    scene::motion_names(stem, &names)
}

/// The baking rate: `fps` if given, else the file's, else 30.
fn take_rate(fps: Option<f64>, file: f64) -> Result<f64> {
    match fps {
        Some(f) if f.is_finite() && f > 0.0 && f <= 10_000.0 => Ok(f),
        Some(f) => Err(Error::InvalidMotion(format!(
            "frame rate {f} is not in (0, 10000]"
        ))),
        None if file.is_finite() && file > 0.0 && file <= 10_000.0 => Ok(file),
        None => Ok(30.0),
    }
}
