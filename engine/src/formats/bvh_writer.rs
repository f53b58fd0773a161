//! BVH writer: the standard layout (tab indentation, `Frames:`, `Frame Time:`), one frame per
//! line, every number in its shortest form that reads back to the same value, so
//! `import -> export -> import` gives the same hierarchy, channel order, frame time and curves.

use crate::error::{Error, Result};
use crate::model::motion::Motion;
use crate::model::skeleton::{JointId, Skeleton};
use std::fmt::Write as _;
use std::path::Path;

/// The motion as BVH text.
pub fn to_bvh_string(motion: &Motion) -> String {
    let mut out = Vec::new();
    // Writing to memory cannot fail.
    let _ = write_bvh_to(motion, &mut out);
    String::from_utf8_lossy(&out).into_owned()
}

/// Writes the BVH text of `motion` to `out`, a frame line at a time (a file is written through
/// a buffer, never built whole in memory).
pub fn write_bvh_to(motion: &Motion, out: &mut impl std::io::Write) -> std::io::Result<()> {
    let skeleton = motion.skeleton();
    let mut head = String::with_capacity(64 * skeleton.joint_count());
    head.push_str("HIERARCHY\n");
    for root in (0..skeleton.joint_count()).filter(|&j| skeleton.joint(j).parent.is_none()) {
        write_joint(skeleton, root, 0, &mut head);
    }
    let _ = write!(
        head,
        "MOTION\nFrames: {}\nFrame Time: {}\n",
        motion.frame_count(),
        motion.frame_time()
    );
    out.write_all(head.as_bytes())?;
    let channels = skeleton.channel_count();
    let mut line = String::with_capacity(12 * channels);
    for f in 0..motion.frame_count() {
        line.clear();
        for c in 0..channels {
            if c > 0 {
                line.push(' ');
            }
            let _ = write!(line, "{}", motion.value(f, c));
        }
        line.push('\n');
        out.write_all(line.as_bytes())?;
    }
    Ok(())
}

fn write_joint(skeleton: &Skeleton, id: JointId, depth: usize, out: &mut String) {
    let j = skeleton.joint(id);
    let pad = "\t".repeat(depth);
    let kw = if j.parent.is_none() { "ROOT" } else { "JOINT" };
    let _ = writeln!(out, "{pad}{kw} {}\n{pad}{{", j.name);
    let _ = writeln!(
        out,
        "{pad}\tOFFSET {} {} {}",
        j.offset[0], j.offset[1], j.offset[2]
    );
    let _ = write!(out, "{pad}\tCHANNELS {}", j.channels.len());
    for c in &j.channels {
        let _ = write!(out, " {c}");
    }
    out.push('\n');
    for &child in skeleton.children(id) {
        write_joint(skeleton, child, depth + 1, out);
    }
    if let Some(e) = j.end_site {
        let _ = writeln!(
            out,
            "{pad}\tEnd Site\n{pad}\t{{\n{pad}\t\tOFFSET {} {} {}\n{pad}\t}}",
            e[0], e[1], e[2]
        );
    }
    let _ = writeln!(out, "{pad}}}");
}

/// Writes the motion as a BVH file, atomically: to a temporary file beside `path`, then
/// renamed over it, so a crash never leaves half a file under the final name.
pub fn write_bvh(motion: &Motion, path: &Path) -> Result<()> {
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let tmp = path.with_extension("bvh.tmp");
    let f = std::fs::File::create(&tmp).map_err(io)?;
    let mut w = std::io::BufWriter::with_capacity(1 << 20, f);
    write_bvh_to(motion, &mut w).map_err(io)?;
    let f = w.into_inner().map_err(|e| io(e.into_error()))?;
    f.sync_all().map_err(io)?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(io)
}
