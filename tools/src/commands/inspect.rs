//! `mocapdb inspect`: what a motion file holds.

use super::{CliError, load_options};
use crate::cli::ReadArgs;
use mocapdb::features::{FeatureOverview, static_joints};
use mocapdb::formats;
use mocapdb::{BodyParts, FeatureSpace, Skeleton};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub fn run(files: &[PathBuf], tree: bool, read: &ReadArgs) -> Result<(), CliError> {
    let options = load_options(read)?;
    let mut failed = 0;
    for (i, file) in files.iter().enumerate() {
        if i > 0 {
            println!();
        }
        if let Err(e) = inspect_one(file, tree, &options) {
            eprintln!("error: {e}");
            failed += 1;
        }
    }
    match failed {
        0 => Ok(()),
        n => Err(CliError::Message(format!(
            "{n} of {} file(s) could not be read",
            files.len()
        ))),
    }
}

fn is_asf(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("asf"))
}

fn inspect_one(file: &Path, tree: bool, options: &formats::LoadOptions) -> Result<(), CliError> {
    if is_asf(file) {
        let asf = formats::read_asf(file)?;
        println!("{}  (ASF skeleton '{}')", file.display(), asf.name);
        println!(
            "  units        length {} (lengths kept in file units), angles in {}",
            asf.length_unit,
            if asf.radians {
                "radians (converted to degrees)"
            } else {
                "degrees"
            }
        );
        print_skeleton(&asf.skeleton, None, tree);
        return Ok(());
    }
    let all = formats::load_motions(file, options)?;
    let kind = match file
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .as_deref()
    {
        Some("fbx") => "FBX",
        Some("gltf") | Some("glb") => "glTF",
        Some("amc") => "AMC",
        _ => "BVH",
    };
    if all.len() > 1 {
        println!(
            "{}  ({kind} file, {} takes, each imported as its own motion)",
            file.display(),
            all.len()
        );
    }
    for (i, loaded) in all.iter().enumerate() {
        if all.len() > 1 {
            println!();
        }
        // The skeleton is the same for every take of a file: printed once.
        inspect_motion(file, kind, loaded, tree && i == 0)?;
    }
    Ok(())
}

fn inspect_motion(
    file: &Path,
    kind: &str,
    loaded: &formats::Loaded,
    tree: bool,
) -> Result<(), CliError> {
    let m = &loaded.motion;
    let s = m.skeleton();
    println!("{}  ({kind} motion '{}')", file.display(), m.name());
    if let Some(asf) = &loaded.asf {
        println!("  skeleton     from {}", asf.display());
    }
    println!(
        "  frames       {} at {:.3} fps (frame time {} s), {:.2} s",
        m.frame_count(),
        m.fps(),
        m.frame_time(),
        m.duration()
    );
    let features = FeatureOverview::of(m);
    let stat = static_joints(m);
    print_skeleton(s, Some(&stat), tree);
    let body = &features.body;
    println!(
        "  body size    height {:.3} (median per-frame extent), floor y {:.3}, in file units",
        body.height, body.floor
    );
    match body.across {
        Some((l, r)) => println!(
            "  heading      from {} - {}",
            s.joint(l).name,
            s.joint(r).name
        ),
        None => println!("  heading      from the pelvis X axis (no left/right joints recognised)"),
    }
    println!(
        "  features     angles {} columns, rotations {}, positions {} (+ .vel velocity columns on demand)",
        features.columns(FeatureSpace::Angles),
        features.columns(FeatureSpace::Rotations),
        features.columns(FeatureSpace::Positions)
    );
    let map = mocapdb::features::canonical::CanonicalMap::resolve(s);
    match map.missing().as_slice() {
        [] => println!(
            "  body         {} columns at 30 fps ({} rows): all 22 canonical joints (SHOW SKELETONS in a database lists the mapping)",
            features.columns(FeatureSpace::Body),
            features.body_frames
        ),
        missing => println!(
            "  body         none: the skeleton lacks the canonical joints {} (ON body skips it)",
            missing.join(", ")
        ),
    }
    let wraps = count_wraps(m);
    if wraps > 0 {
        println!("  unwrapped    {wraps} jumps of more than 180 degrees between frames removed");
    }
    for w in &loaded.warnings {
        println!("  warning      {w}");
    }
    Ok(())
}

/// Jumps the unwrapping removed: counted on the stored curves re-wrapped to (-180, 180].
fn count_wraps(m: &mocapdb::Motion) -> usize {
    let s = m.skeleton();
    (0..s.channel_count())
        .filter(|&c| s.channels()[c].kind.is_rotation())
        .map(|c| {
            let w: Vec<f64> = m
                .curve(c)
                .iter()
                .map(|&v| mocapdb::model::unwrap::wrap_degrees(f64::from(v)))
                .collect();
            w.windows(2).filter(|p| (p[1] - p[0]).abs() > 180.0).count()
        })
        .sum()
}

fn print_skeleton(s: &Skeleton, stat: Option<&[bool]>, tree: bool) {
    let roots: Vec<&str> = s
        .joints()
        .iter()
        .filter(|j| j.parent.is_none())
        .map(|j| j.name.as_str())
        .collect();
    println!(
        "  skeleton     {} joints, {} channels, root {}",
        s.joint_count(),
        s.channel_count(),
        roots.join(", ")
    );
    let pelvis = s.pelvis();
    let chain = s.root_chain();
    let mut line = format!(
        "{} (first joint with more than one child)",
        s.joint(pelvis).name
    );
    if chain.len() > 1 {
        let above: Vec<String> = chain[..chain.len() - 1]
            .iter()
            .map(|&j| {
                let is_static = stat.is_some_and(|st| st[j]);
                format!(
                    "{}{}",
                    s.joint(j).name,
                    if is_static { " is static" } else { " moves" }
                )
            })
            .collect();
        line.push_str(&format!("; above it: {}", above.join(", ")));
    }
    println!("  body root    {line}");
    let mut orders: BTreeMap<String, usize> = BTreeMap::new();
    for j in s.joints() {
        let o: String = j.rotation_order().iter().map(|a| a.letter()).collect();
        if !o.is_empty() {
            *orders.entry(o).or_default() += 1;
        }
    }
    let orders: Vec<String> = orders.iter().map(|(o, n)| format!("{o} x{n}")).collect();
    println!("  rotations    {}", orders.join(", "));
    let six = s.joints().iter().filter(|j| j.channels.len() == 6).count();
    if six > 1 {
        println!(
            "  note         {six} joints carry position channels (they replace the joint's OFFSET)"
        );
    }
    let parts = BodyParts::resolve(s);
    println!("  groups");
    for (g, joints) in parts.groups() {
        let names: Vec<&str> = joints.iter().map(|&j| s.joint(j).name.as_str()).collect();
        println!(
            "    {g:<11} {}",
            if names.is_empty() {
                "(none)".to_string()
            } else {
                names.join(" ")
            }
        );
    }
    for w in parts.warnings() {
        println!("  warning      {w}");
    }
    if let Some(st) = stat {
        let names: Vec<&str> = (0..s.joint_count())
            .filter(|&j| st[j] && !s.joint(j).channels.is_empty())
            .map(|j| s.joint(j).name.as_str())
            .collect();
        if !names.is_empty() {
            println!(
                "  static       {} (channels never change; weight 0 by default)",
                names.join(" ")
            );
        }
    }
    if tree {
        println!("  joint tree");
        for (id, j) in s.joints().iter().enumerate() {
            let mut depth = 0;
            let mut p = j.parent;
            while let Some(q) = p {
                depth += 1;
                p = s.joint(q).parent;
            }
            let ch: Vec<String> = j.channels.iter().map(|c| c.to_string()).collect();
            println!(
                "    {:indent$}{} [{}] offset ({}, {}, {}){}{}",
                "",
                j.name,
                id,
                j.offset[0],
                j.offset[1],
                j.offset[2],
                if ch.is_empty() {
                    String::new()
                } else {
                    format!(" {}", ch.join(" "))
                },
                j.end_site
                    .map(|e| format!(" end site ({}, {}, {})", e[0], e[1], e[2]))
                    .unwrap_or_default(),
                indent = depth * 2
            );
        }
    }
}
