//! FBX and glTF/GLB (docs/design.md, "FBX and glTF"): every sample in `../shared/formats`
//! imports or fails with its documented reason; the FBX of CMU 01_01 agrees with its BVH
//! frame for frame; a glTF take's forward kinematics equals the file's own node transforms;
//! a GLB written by mocapdb reads back to the same curves, passes the Khronos validator, and
//! MATCH finds one format's frames from the other's.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb::Motion;
use mocapdb::database::MotionDb;
use mocapdb::execute::Output;
use mocapdb::formats::{self, LoadOptions};
use mocapdb::model::kinematics::joint_positions;
use std::path::{Path, PathBuf};

fn formats_dir() -> Option<PathBuf> {
    mocapdb_tests::shared_dir("formats")
}

fn motions(path: &Path) -> mocapdb::Result<Vec<Motion>> {
    let all = formats::load_motions(path, &LoadOptions::default())?;
    Ok(all.into_iter().map(|l| l.motion).collect())
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
}

#[test]
fn every_sample_imports_or_says_why() {
    let Some(dir) = formats_dir() else { return };
    // (file, motions, frames of the first) as the formats README describes them.
    let expected: &[(&str, usize, usize)] = &[
        ("gltf/three-robotexpressive/RobotExpressive.glb", 14, 81),
        ("gltf/kaykit-sketchpunklabs/Med_MovementBasic.glb", 11, 71),
        ("gltf/bevy-fox/Fox.glb", 3, 83),
        ("gltf/ozz-cesiumman/cesium_man.gltf", 1, 49),
        ("fbx/cmu-isaacgymenvs/01_01_cmu.fbx", 1, 2752),
        ("fbx/cmu-isaacgymenvs/07_01_cmu.fbx", 1, 317),
        ("fbx/cmu-isaacgymenvs/09_11_cmu.fbx", 1, 166),
        ("fbx/pab-ozz/locomotions.fbx", 3, 25),
        ("fbx/ufbx/maya_kenney_character_7700_binary.fbx", 1, 21),
    ];
    for (file, count, frames) in expected {
        let m = motions(&dir.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
        assert_eq!(m.len(), *count, "{file}");
        assert_eq!(m[0].frame_count(), *frames, "{file}: {}", m[0].name());
        // One skeleton for every take of a file.
        assert!(m.iter().all(|x| x.skeleton() == m[0].skeleton()), "{file}");
    }
    let e = motions(&dir.join("fbx/ufbx/maya_human_ik_7400_ascii.fbx")).unwrap_err();
    assert!(e.to_string().contains("no keyframes"), "{e}");
    // Names: `stem/take`, Blender's shared `Rig_Medium|` prefix dropped.
    let kay = motions(&dir.join("gltf/kaykit-sketchpunklabs/Med_MovementBasic.glb")).unwrap();
    assert!(
        kay.iter()
            .any(|m| m.name() == "Med_MovementBasic/Walking_A")
    );
    let pab = motions(&dir.join("fbx/pab-ozz/locomotions.fbx")).unwrap();
    let names: Vec<&str> = pab.iter().map(|m| m.name()).collect();
    assert_eq!(
        names,
        ["locomotions/jog", "locomotions/run", "locomotions/walk"]
    );
    // A file with several takes is an error where one motion is expected.
    let one = formats::load(
        &dir.join("fbx/pab-ozz/locomotions.fbx"),
        &LoadOptions::default(),
    );
    assert!(one.unwrap_err().to_string().contains("holds 3 takes"));
}

#[test]
fn unnamed_joints_get_stable_names_and_rates_come_from_the_keys() {
    let Some(dir) = formats_dir() else { return };
    let a = motions(&dir.join("gltf/ozz-cesiumman/cesium_man.gltf")).unwrap();
    let b = motions(&dir.join("gltf/ozz-cesiumman/cesium_man.gltf")).unwrap();
    let names: Vec<&str> = a[0]
        .skeleton()
        .joints()
        .iter()
        .map(|j| j.name.as_str())
        .collect();
    assert!(names.iter().all(|n| n.starts_with("joint")), "{names:?}");
    assert_eq!(a[0].skeleton(), b[0].skeleton());
    assert!((a[0].fps() - 24.0).abs() < 1e-9);
    let kay = motions(&dir.join("gltf/kaykit-sketchpunklabs/Med_MovementBasic.glb")).unwrap();
    assert!((kay[0].fps() - 30.0).abs() < 1e-9);
    // --fps resamples.
    let opts = LoadOptions {
        fps: Some(60.0),
        ..Default::default()
    };
    let fast = formats::load_motions(&dir.join("gltf/bevy-fox/Fox.glb"), &opts).unwrap();
    assert_eq!(
        fast[0].motion.frame_count(),
        206,
        "Survey: 82 keys at 24 fps, 3.417 s at 60 fps"
    );
}

/// CMU 01_01 as FBX (Blender 2.79's export of the BVH, one BVH unit as one metre) against
/// the BVH itself: the same frames, and forward-kinematics joint positions within 0.1 BVH
/// units (a CMU unit is about 5.6 cm, so about 5.6 mm: measured 0.095, the FBX's keys are
/// float32 Euler curves Blender resampled) on every frame but the first, mean under 0.02
/// (measured 0.015). The FBX's first frame is its own (up to 1.1 units off at the toes),
/// as Blender wrote it.
#[test]
fn fbx_of_cmu_01_01_agrees_with_its_bvh() {
    let (Some(dir), Some(mocap)) = (formats_dir(), mocapdb_tests::shared_dir("mocap")) else {
        return;
    };
    let fbx = &motions(&dir.join("fbx/cmu-isaacgymenvs/01_01_cmu.fbx")).unwrap()[0];
    let bvh = formats::load(
        &mocap.join("bvh/cmu-mb-fairmotion/01_01.bvh"),
        &LoadOptions::default(),
    )
    .unwrap()
    .motion;
    assert_eq!(fbx.frame_count(), bvh.frame_count());
    assert!((fbx.fps() - bvh.fps()).abs() < 1e-3);
    let (pf, pb) = (joint_positions(fbx), joint_positions(&bvh));
    let (nf, nb) = (fbx.skeleton().joint_count(), bvh.skeleton().joint_count());
    let (mut worst, mut sum, mut count, mut compared) = (0.0f64, 0.0, 0usize, 0usize);
    for (jb, joint) in bvh.skeleton().joints().iter().enumerate() {
        let Some(jf) = fbx.skeleton().find_joint(&joint.name) else {
            continue;
        };
        compared += 1;
        for f in 1..bvh.frame_count() {
            let d = dist(pf[f * nf + jf], pb[f * nb + jb]);
            worst = worst.max(d);
            sum += d;
            count += 1;
        }
    }
    let mean = sum / count as f64;
    eprintln!("01_01 FBX vs BVH: {compared} joints, max {worst:.4}, mean {mean:.4} units");
    assert!(compared >= 29, "joints by name: {compared}");
    assert!(worst < 0.1 && mean < 0.02, "max {worst}, mean {mean}");
}

fn db_of(files: &[PathBuf]) -> MotionDb {
    let db = MotionDb::in_memory().unwrap();
    let all = formats::load_all(files, &LoadOptions::default()).unwrap();
    db.insert_all(&all.into_iter().map(|l| l.motion).collect::<Vec<_>>())
        .unwrap();
    db
}

fn best(db: &MotionDb, statement: &str) -> (String, usize, usize) {
    match db.execute_text(statement).unwrap().pop() {
        Some(Output::Matches { result, .. }) => {
            let m = &result.matches[0];
            (m.motion.clone(), m.range.start, m.range.end)
        }
        _ => panic!("{statement}: no result set"),
    }
}

#[test]
fn match_on_one_format_finds_the_others_frames_first() {
    let (Some(dir), Some(mocap)) = (formats_dir(), mocapdb_tests::shared_dir("mocap")) else {
        return;
    };
    let cmu = mocap.join("bvh/cmu-mb-fairmotion");
    let mut files = vec![
        dir.join("fbx/cmu-isaacgymenvs/01_01_cmu.fbx"),
        dir.join("fbx/cmu-isaacgymenvs/09_11_cmu.fbx"),
        cmu.join("01_01.bvh"),
    ];
    let others = mocapdb_tests::files_with_ext(&mocap.join("bvh/cmu-daz-przestr"), "bvh");
    files.extend(others.into_iter().take(6));
    files.sort();
    files.dedup();
    let db = db_of(&files);
    for (query, other) in [("01_01", "01_01_cmu"), ("01_01_cmu", "01_01")] {
        let q = format!("MATCH \"{query}\"[1200:1320] ON body IN \"{other}\" LIMIT 1");
        let (motion, start, _) = best(&db, &q);
        assert_eq!(motion, other);
        assert!(start.abs_diff(1200) <= 4, "{q}: found at {start}");
        let q = format!("MATCH \"{query}\"[1200:1320] ON body LIMIT 1");
        let (motion, start, _) = best(&db, &q);
        assert!(
            motion == other && start.abs_diff(1200) <= 4,
            "{q}: {motion} at {start}"
        );
    }
}

/// The Fox's Walk, key by key (keys are one per frame at 24 fps): each joint's world position
/// from the file's own node transforms, read with the gltf crate, against the forward
/// kinematics of the imported motion.
#[test]
fn gltf_forward_kinematics_equals_the_files_transforms() {
    let Some(dir) = formats_dir() else { return };
    let path = dir.join("gltf/bevy-fox/Fox.glb");
    let motion = motions(&path).unwrap().remove(1);
    assert_eq!(motion.name(), "Fox/Walk");
    let (doc, buffers, _) = gltf_import(&path);
    let anim = doc.animations().nth(1).unwrap();
    let mut parent = vec![None; doc.nodes().count()];
    for n in doc.nodes() {
        for c in n.children() {
            parent[c.index()] = Some(n.index());
        }
    }
    let fk = joint_positions(&motion);
    let joints = motion.skeleton().joint_count();
    let mut worst = 0.0f64;
    for f in 0..motion.frame_count() {
        let mut local: Vec<[[f32; 4]; 4]> = doc.nodes().map(|n| n.transform().matrix()).collect();
        let mut trs: Vec<_> = doc.nodes().map(|n| n.transform().decomposed()).collect();
        for ch in anim.channels() {
            let r = ch.reader(|b| Some(&buffers[b.index()]));
            let key = f.min(r.read_inputs().unwrap().count() - 1);
            let node = ch.target().node().index();
            match r.read_outputs().unwrap() {
                gltf::animation::util::ReadOutputs::Translations(mut t) => {
                    trs[node].0 = t.nth(key).unwrap()
                }
                gltf::animation::util::ReadOutputs::Rotations(q) => {
                    trs[node].1 = q.into_f32().nth(key).unwrap();
                }
                gltf::animation::util::ReadOutputs::Scales(mut s) => {
                    trs[node].2 = s.nth(key).unwrap()
                }
                _ => {}
            }
        }
        for (i, (t, r, s)) in trs.iter().enumerate() {
            local[i] = gltf::scene::Transform::Decomposed {
                translation: *t,
                rotation: *r,
                scale: *s,
            }
            .matrix();
        }
        for (j, joint) in motion.skeleton().joints().iter().enumerate() {
            let node = doc
                .nodes()
                .find(|n| n.name() == Some(joint.name.as_str()))
                .unwrap()
                .index();
            let world = world_position(node, &parent, &local);
            worst = worst.max(dist(world, fk[f * joints + j]));
        }
    }
    eprintln!("Fox/Walk forward kinematics against the file's transforms: max {worst:.2e}");
    assert!(worst < 1e-3, "{worst}");
}

fn gltf_import(path: &Path) -> (gltf::Document, Vec<Vec<u8>>, ()) {
    let g = gltf::Gltf::open(path).unwrap();
    let blob = g.blob.clone().unwrap();
    (g.document, vec![blob], ())
}

fn world_position(node: usize, parent: &[Option<usize>], local: &[[[f32; 4]; 4]]) -> [f64; 3] {
    // gltf matrices are column-major: m[col][row].
    let mut chain = vec![node];
    while let Some(p) = parent[*chain.last().unwrap()] {
        chain.push(p);
    }
    let mut p = [0.0f64, 0.0, 0.0, 1.0];
    for n in chain {
        let m = local[n];
        let q: Vec<f64> = (0..4)
            .map(|r| (0..4).map(|c| f64::from(m[c][r]) * p[c]).sum())
            .collect();
        p = [q[0], q[1], q[2], q[3]];
    }
    [p[0], p[1], p[2]]
}

/// A GLB of a CMU take and of the three FBX takes reads back to the same skeleton and the
/// same curves: positions to 1e-4 units and rotations to 0.01 degrees (float32 quaternions).
#[test]
fn glb_round_trip_gives_the_same_curves() {
    let (Some(dir), Some(mocap)) = (formats_dir(), mocapdb_tests::shared_dir("mocap")) else {
        return;
    };
    let out = std::env::temp_dir().join(format!("mocapdb-glb-{}", std::process::id()));
    std::fs::create_dir_all(&out).unwrap();
    let sources = [
        motions(&mocap.join("bvh/cmu-daz-przestr/07_01.bvh")).unwrap(),
        motions(&dir.join("fbx/pab-ozz/locomotions.fbx")).unwrap(),
        motions(&dir.join("gltf/bevy-fox/Fox.glb")).unwrap(),
    ];
    for (i, source) in sources.iter().enumerate() {
        let path = out.join(format!("t{i}.glb"));
        formats::write_glb(source, &path).unwrap();
        let back = motions(&path).unwrap();
        assert_eq!(back.len(), source.len());
        for (a, b) in source.iter().zip(&back) {
            same_skeleton(a.skeleton(), b.skeleton());
            assert_eq!(a.frame_count(), b.frame_count(), "{}", a.name());
            assert!((a.fps() - b.fps()).abs() < 1e-6);
            let s = a.skeleton();
            for c in 0..s.channel_count() {
                let tol = if s.channels()[c].kind.is_rotation() {
                    0.01
                } else {
                    1e-4
                };
                let worst = a
                    .curve(c)
                    .iter()
                    .zip(b.curve(c))
                    .map(|(x, y)| (x - y).abs())
                    .fold(0.0f32, f32::max);
                assert!(worst < tol, "{} {}: {worst}", a.name(), s.channel_name(c));
            }
        }
    }
    validate(&out);
    let _ = std::fs::remove_dir_all(&out);
}

/// Names, parents, channels and end sites equal; offsets to float32 precision (glTF stores
/// node translations as float32).
fn same_skeleton(a: &mocapdb::Skeleton, b: &mocapdb::Skeleton) {
    assert_eq!(a.joint_count(), b.joint_count());
    for (x, y) in a.joints().iter().zip(b.joints()) {
        assert_eq!(
            (&x.name, x.parent, &x.channels),
            (&y.name, y.parent, &y.channels)
        );
        assert_eq!(x.end_site, y.end_site, "{}", x.name);
        let d = dist(x.offset, y.offset);
        assert!(
            d <= 1e-6 * (1.0 + dist(x.offset, [0.0; 3])),
            "{}: {d}",
            x.name
        );
    }
}

/// Runs the Khronos glTF validator (`tests/js/validate_gltf.cjs`) over every GLB in `dir`
/// when it is installed (`.ci/run` installs it; `MOCAPDB_REQUIRE_GLTF_VALIDATOR=1` makes its
/// absence a failure).
fn validate(dir: &Path) {
    let js = Path::new(env!("CARGO_MANIFEST_DIR")).join("js");
    let installed = js.join("node_modules/gltf-validator").is_dir();
    let required = std::env::var("MOCAPDB_REQUIRE_GLTF_VALIDATOR").is_ok_and(|v| v == "1");
    if !installed {
        assert!(
            !required,
            "MOCAPDB_REQUIRE_GLTF_VALIDATOR=1 but {} lacks gltf-validator",
            js.display()
        );
        eprintln!(
            "SKIPPED: the glTF validator is not installed (npm install --prefix tests/js --no-save gltf-validator@2.0.0-dev.3.10)"
        );
        return;
    }
    let files: Vec<PathBuf> = mocapdb_tests::files_with_ext(dir, "glb");
    let out = std::process::Command::new("node")
        .arg(js.join("validate_gltf.cjs"))
        .args(&files)
        .output()
        .expect("node runs");
    let text = String::from_utf8_lossy(&out.stdout);
    eprintln!("{text}");
    assert!(
        out.status.success(),
        "the validator found errors:\n{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(text.matches(": 0 error(s)").count(), files.len());
}

#[test]
fn export_statement_writes_a_glb_of_a_clip() {
    let Some(mocap) = mocapdb_tests::shared_dir("mocap") else {
        return;
    };
    let db = db_of(&[mocap.join("bvh/cmu-daz-przestr/07_01.bvh")]);
    let path = std::env::temp_dir().join(format!("mocapdb-export-{}.glb", std::process::id()));
    let p = path.display();
    db.execute_text(&format!("EXPORT \"07_01\"[100:200] TO '{p}'"))
        .unwrap();
    let back = motions(&path).unwrap();
    assert_eq!(back[0].frame_count(), 100);
    let original = db.load("07_01").unwrap().unwrap();
    for c in 0..original.skeleton().channel_count() {
        let d = (original.value(150, c) - back[0].value(50, c)).abs();
        assert!(d < 0.01, "{}: {d}", original.skeleton().channel_name(c));
    }
    let _ = std::fs::remove_file(&path);
}

#[test]
fn export_of_a_result_set_writes_a_glb_per_match_or_one_with_a_clip_each() {
    let Some(mocap) = mocapdb_tests::shared_dir("mocap") else {
        return;
    };
    let walks = mocapdb_tests::files_with_ext(&mocap.join("bvh/cmu-daz-przestr"), "bvh");
    let walks: Vec<PathBuf> = walks
        .into_iter()
        .filter(|p| p.to_string_lossy().contains("07_0"))
        .collect();
    let db = db_of(&walks);
    let out = std::env::temp_dir().join(format!("mocapdb-set-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let dir = format!("{}/*.glb", out.display());
    db.execute_text(&format!(
        "MATCH \"07_01\"[100:220] LIMIT 3; EXPORT $1 TO '{dir}'"
    ))
    .unwrap();
    let files = mocapdb_tests::files_with_ext(&out, "glb");
    assert_eq!(files.len(), 3, "{files:?}");
    let one = out.join("all.glb");
    db.execute_text(&format!(
        "MATCH \"07_01\"[100:220] LIMIT 3; EXPORT $last TO '{}'",
        one.display()
    ))
    .unwrap();
    let back = motions(&one).unwrap();
    assert_eq!(back.len(), 3);
    // Each animation is named motion_start_end, in rank order.
    let first = db.execute_text("MATCH \"07_01\"[100:220] LIMIT 1").unwrap();
    let mocapdb::execute::Output::Matches { result, .. } = &first[0] else {
        panic!()
    };
    let m = &result.matches[0];
    assert_eq!(
        back[0].name(),
        format!("all/{}_{}_{}", m.motion, m.range.start, m.range.end)
    );
    validate(&out);
    let e = db
        .execute_text("MATCH \"07_01\"[100:220] LIMIT 3; EXPORT $1 TO 'x.bvh'")
        .unwrap_err();
    assert!(e.to_string().contains("a folder"), "{e}");
    let _ = std::fs::remove_dir_all(&out);
}

/// KayKit's clips run from a 2-key T-pose to 71 frames: a query window longer than a clip
/// leaves that clip out (it cannot hold a match), and the others answer.
#[test]
fn clips_shorter_than_the_query_window_are_left_out() {
    let Some(dir) = formats_dir() else { return };
    let db = db_of(&[dir.join("gltf/kaykit-sketchpunklabs/Med_MovementBasic.glb")]);
    let tpose = db.load("Med_MovementBasic/T-Pose").unwrap().unwrap();
    assert!(tpose.frame_count() < 10, "{}", tpose.frame_count());
    let q = "MATCH \"Med_MovementBasic/Jump_Full_Long\"[0:30] ON body LIMIT 5";
    match db.execute_text(q).unwrap().pop() {
        Some(Output::Matches { result, .. }) => {
            assert!(!result.matches.is_empty());
            assert!(result.matches.iter().all(|m| !m.motion.ends_with("T-Pose")));
        }
        _ => panic!("no result set"),
    }
}
