//! The bad-input sweep: every external input that is wrong gives a clear error and leaves the
//! database exactly as it was. Malformed BVH, ASF and AMC files (truncated, wrong counts,
//! NaN and infinite values, gigantic numbers), statements over missing motions and
//! out-of-range frames, a file from a future format version, a read-only database and file
//! system, and a disk that fills up during a commit (ENOSPC).
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb::database::MotionDb;
use mocapdb::database::history::curves_crc;
use mocapdb::formats;
use mocapdb_storage::{Backend, Database, MemBackend, backend::Mapping};
use std::io;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mocapdb-bad-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// What a database holds, for "unchanged" checks: names, curve CRCs and the history.
fn state(db: &MotionDb) -> (Vec<(String, u32, usize)>, usize) {
    let motions = db
        .names()
        .unwrap()
        .into_iter()
        .map(|n| {
            let m = db.load(&n).unwrap().unwrap();
            (n, curves_crc(&m), m.frame_count())
        })
        .collect();
    (motions, db.history().unwrap().len())
}

use mocapdb_tests::synthetic_take as take;

/// A database with one motion and one edit.
fn seeded() -> MotionDb {
    let db = MotionDb::in_memory().unwrap();
    db.insert(&take(4.0, 1, "walk")).unwrap();
    db.execute_text("EDIT walk[10:40] SET smooth(sigma = 2)")
        .unwrap();
    db
}

/// Runs `stmt`, which must fail with a message containing `want`, and leave `db` unchanged.
fn refused(db: &MotionDb, stmt: &str, want: &str, tried: &mut usize) {
    let before = state(db);
    let err = match db.execute_text(stmt) {
        Ok(out) => panic!("{stmt}: accepted, {out:?}"),
        Err(e) => e.to_string(),
    };
    assert!(err.contains(want), "{stmt}:\n{err}\n(wanted '{want}')");
    assert_eq!(state(db), before, "{stmt}: the database changed");
    assert!(db.storage().check().is_clean());
    *tried += 1;
}

fn replace_once(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "{from}");
    text.replacen(from, to, 1)
}

#[test]
fn malformed_bvh_files_are_refused_and_change_nothing() {
    let d = dir("bvh");
    let db = seeded();
    let good = formats::to_bvh_string(&take(1.0, 2, "good"));
    let frames = good
        .lines()
        .find(|l| l.starts_with("Frames:"))
        .unwrap()
        .to_string();
    let n: usize = frames[7..].trim().parse().unwrap();
    let motion_at = good.find("MOTION").unwrap();
    let first_value = {
        let line_start = good[motion_at..].find("Frame Time").unwrap() + motion_at;
        let row = good[line_start..].find('\n').unwrap() + line_start + 1;
        let end = good[row..].find(' ').unwrap() + row;
        good[row..end].to_string()
    };
    let with_first = |v: &str| {
        let row = good[motion_at..].find("Frame Time").unwrap() + motion_at;
        let row = good[row..].find('\n').unwrap() + row + 1;
        format!("{}{v}{}", &good[..row], &good[row + first_value.len()..])
    };
    let mut cases: Vec<(String, String)> = Vec::new();
    for k in 1..25 {
        let cut = k * good.len() / 25;
        let cut = (0..=cut).rev().find(|&c| good.is_char_boundary(c)).unwrap();
        cases.push((format!("truncated at byte {cut}"), good[..cut].to_string()));
    }
    for v in [
        "nan", "NaN", "inf", "-inf", "1e999", "1e39", "-3.4e39", "12abc", "--", "0x10",
    ] {
        cases.push((format!("a frame value of {v}"), with_first(v)));
    }
    for f in [
        format!("Frames: {}", n + 3),
        format!("Frames: {}", n - 3),
        "Frames: 99999999999999999999".into(),
        "Frames: -1".into(),
        "Frames: nan".into(),
    ] {
        cases.push((f.clone(), replace_once(&good, &frames, &f)));
    }
    let ft = good.lines().find(|l| l.starts_with("Frame Time:")).unwrap();
    for t in ["0", "-0.033", "nan", "inf", "1e999"] {
        cases.push((
            format!("Frame Time: {t}"),
            replace_once(&good, ft, &format!("Frame Time: {t}")),
        ));
    }
    cases.push((
        "CHANNELS 4 with 3 names".into(),
        replace_once(&good, "CHANNELS 3", "CHANNELS 4"),
    ));
    cases.push((
        "CHANNELS 99999999999".into(),
        replace_once(&good, "CHANNELS 3", "CHANNELS 99999999999"),
    ));
    cases.push((
        "an unknown channel".into(),
        replace_once(&good, "Zrotation", "Wrotation"),
    ));
    cases.push((
        "an OFFSET of nan".into(),
        replace_once(&good, "OFFSET ", "OFFSET nan "),
    ));
    cases.push((
        "an OFFSET of 1e999".into(),
        replace_once(&good, "OFFSET ", "OFFSET 1e999 "),
    ));
    cases.push(("no MOTION section".into(), good[..motion_at].to_string()));
    cases.push(("an empty file".into(), String::new()));
    cases.push((
        "binary garbage".into(),
        "\u{1}\u{2}\u{3}\u{ff}garbage".into(),
    ));
    cases.push((
        "a missing closing brace".into(),
        replace_once(&good, "}", ""),
    ));
    let mut tried = 0;
    for (i, (what, text)) in cases.iter().enumerate() {
        let path = d.join(format!("bad_{i}.bvh"));
        std::fs::write(&path, text).unwrap();
        let stmt = format!("IMPORT '{}'", path.display());
        let before = state(&db);
        match db.execute_text(&stmt) {
            Ok(_) => panic!("{what}: accepted"),
            Err(e) => {
                let msg = e.to_string();
                assert!(
                    msg.contains(&format!("bad_{i}.bvh")),
                    "{what}: {msg} does not name the file"
                );
            }
        }
        assert_eq!(state(&db), before, "{what}: the database changed");
        tried += 1;
    }
    assert!(db.storage().check().is_clean());
    eprintln!("bad BVH inputs tried: {tried}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_many_file_import_reports_the_first_bad_file_in_order_and_writes_nothing() {
    let d = dir("many");
    let db = seeded();
    let good = formats::to_bvh_string(&take(1.0, 2, "good"));
    let paths: Vec<PathBuf> = (0..6).map(|i| d.join(format!("f{i}.bvh"))).collect();
    for (i, p) in paths.iter().enumerate() {
        let text = match i {
            // Two bad files with different faults: the earlier one must be the one reported,
            // though the files are read in parallel.
            2 => good.replacen("MOTION", "MOTON", 1),
            4 => good.replacen("Frames:", "Frames: x", 1),
            _ => good.clone(),
        };
        std::fs::write(p, text).unwrap();
    }
    let err = formats::load_all(&paths, &Default::default())
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("f2.bvh"), "{err}");
    let mut tried = 0;
    refused(
        &db,
        &format!("IMPORT '{}'", d.join("*.bvh").display()),
        "f2.bvh",
        &mut tried,
    );
    // With the bad files gone, a name already taken by the last file stops the import before
    // its first write: the earlier files are not imported either.
    std::fs::remove_file(&paths[2]).unwrap();
    std::fs::remove_file(&paths[4]).unwrap();
    std::fs::write(d.join("walk.bvh"), &good).unwrap();
    refused(
        &db,
        &format!("IMPORT '{}'", d.join("*.bvh").display()),
        "'walk' already exists",
        &mut tried,
    );
    std::fs::remove_file(d.join("walk.bvh")).unwrap();
    let loaded =
        formats::load_all(&[paths[5].clone(), paths[0].clone()], &Default::default()).unwrap();
    let names: Vec<&str> = loaded.iter().map(|l| l.motion.name()).collect();
    assert_eq!(
        names,
        ["f5", "f0"],
        "the answers keep the order of the paths"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn malformed_asf_and_amc_files_are_refused_and_change_nothing() {
    let d = dir("amc");
    let db = seeded();
    let asf = mocapdb_tests::TINY_ASF;
    let frame = |i: usize, root: &str, femur: &str, tibia: &str| {
        format!("{i}\nroot {root}\nfemur {femur}\ntibia {tibia}\n")
    };
    let head = "#!OML:ASF tiny.asf\n:FULLY-SPECIFIED\n:DEGREES\n";
    let good: String = head.to_string()
        + &(1..=8)
            .map(|i| frame(i, "0 0 0 0 0 0", "10 0 0", "5"))
            .collect::<String>();
    std::fs::write(d.join("tiny.asf"), asf).unwrap();
    let write_amc = |name: &str, text: &str| {
        let p = d.join(format!("tiny_{name}.amc"));
        std::fs::write(&p, text).unwrap();
        p
    };
    // The good file imports (into a scratch database): the cases below differ from it.
    let scratch = MotionDb::in_memory().unwrap();
    scratch
        .execute_text(&format!("IMPORT '{}'", write_amc("good", &good).display()))
        .unwrap();
    let mut cases: Vec<(&str, String)> = vec![
        ("truncated mid-line", good[..good.len() - 3].to_string()),
        ("a nan value", good.replacen("10 0 0", "nan 0 0", 1)),
        ("an infinite value", good.replacen("10 0 0", "1e999 0 0", 1)),
        (
            "too few values for a bone",
            good.replacen("10 0 0", "10 0", 1),
        ),
        (
            "too many values for a bone",
            good.replacen("tibia 5", "tibia 5 6", 1),
        ),
        ("an unknown bone", good.replacen("tibia 5", "ulna 5", 1)),
        ("frames out of order", good.replacen("\n3\n", "\n9\n", 1)),
        (
            "a gigantic frame number",
            good.replacen("\n3\n", "\n99999999999999999999\n", 1),
        ),
        ("no frames", head.to_string()),
    ];
    let mut tried = 0;
    // Each case's description goes into the file name, so a failure names it.
    for (k, (what, text)) in cases.drain(..).enumerate() {
        let label = format!("bad{k}_{}", what.replace(' ', "_"));
        let p = write_amc(&label, &text);
        let want = format!("tiny_{label}.amc");
        refused(&db, &format!("IMPORT '{}'", p.display()), &want, &mut tried);
    }
    // A broken ASF beside a good AMC.
    for (k, bad_asf) in [
        asf[..asf.len() / 2].to_string(),
        asf.replacen("dof rx ry rz", "dof rx rq rz", 1),
        asf.replacen("femur tibia", "femur fibula", 1),
        asf.replacen("length 10", "length nan", 1),
    ]
    .iter()
    .enumerate()
    {
        let sub = d.join(format!("asf{k}"));
        std::fs::create_dir_all(&sub).unwrap();
        std::fs::write(sub.join("tiny.asf"), bad_asf).unwrap();
        std::fs::write(sub.join("tiny_01.amc"), &good).unwrap();
        refused(
            &db,
            &format!("IMPORT '{}'", sub.join("tiny_01.amc").display()),
            "tiny.asf",
            &mut tried,
        );
    }
    eprintln!("bad ASF/AMC inputs tried: {tried}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn statements_over_missing_motions_and_frames_are_refused() {
    let d = dir("stmt");
    let db = seeded();
    let mut tried = 0;
    for (stmt, want) in [
        ("MATCH wlak[0:30]", "did you mean 'walk'"),
        ("MATCH walk[0:9999]", "does not fit a motion of"),
        (
            "MATCH walk[100:120] STRETCH 50% LIMIT 3 WITHIN -1",
            "expected a score threshold",
        ),
        ("MATCH walk[0:3]", "at least 4 frames"),
        ("MATCH walk[0:30] WEIGHTS (armz = 1)", "did you mean 'arms'"),
        (
            "MATCH walk[0:30] WEIGHTS ONLY (arms = 0)",
            "every weight is 0",
        ),
        ("MATCH walk[0:30] EXCLUDE nothere[0:10] WITHIN 1", "nothere"),
        ("MATCH 'no/such/file.bvh'[0:10]", "no/such/file.bvh"),
        ("MATCH $3[1]", "no result set $3"),
        ("EXPORT walk[0:500] TO 'x.bvh'", "does not fit"),
        ("EXPORT walk TO '/no/such/dir/x.bvh'", "/no/such/dir/x.bvh"),
        ("EXPORT walk TO 'x.txt'", ".txt"),
        ("DELETE MOTION nobody", "nobody"),
        ("RENAME MOTION nobody TO somebody", "nobody"),
        ("DESCRIBE nobody", "nobody"),
        ("SHOW GROUPS nobody", "nobody"),
        ("IMPORT 'no/such/*.bvh'", "no/such"),
        ("EDIT walk[0:500] SET smooth(sigma = 2)", "does not fit"),
        ("EDIT nobody[0:5] SET smooth(sigma = 2)", "nobody"),
        ("EDIT walk[0:30] SET smooth(sigma = 1e999)", "too large"),
        (
            "EDIT walk[0:30] SET smooth(sigma = nan)",
            "expected a number",
        ),
        // Parameters that would take unbounded memory or time are refused, not attempted.
        ("EDIT walk[0:30] SET smooth(sigma = 1e9)", "above the limit"),
        (
            "EDIT walk[0:30] SET filter(median = 999999)",
            "the limit is 1001",
        ),
        (
            "EDIT walk[0:30] SET timewarp(scale = 1e300)",
            "beyond the limits",
        ),
        (
            "EDIT walk[0:30] SET timewarp(keys = (10: 1e12))",
            "beyond the limits",
        ),
        (
            "EDIT walk[0:30] SET timewarp(keys = (10: 1e30))",
            "run forward",
        ),
        (
            "EDIT walk[0:30] SET effort(bands = (1), timing = 1e12)",
            "beyond the limits",
        ),
        (
            "EDIT walk[0:30] SET waveshape(gain = 1e300)",
            "nothing was changed",
        ),
    ] {
        let stmt = stmt.replace("'x.", &format!("'{}/x.", d.display()));
        refused(&db, &stmt, want, &mut tried);
    }
    eprintln!("bad statements tried: {tried}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_file_from_a_future_format_version_is_refused_and_left_alone() {
    let d = dir("future");
    let path = d.join("db.mocapdb");
    MotionDb::create(&path)
        .unwrap()
        .insert(&take(2.0, 3, "walk"))
        .unwrap();
    let mut bytes = std::fs::read(&path).unwrap();
    // The format version: body offset 16 of page 0, after the 16-byte magic.
    bytes[32 + 16] = 7;
    std::fs::write(&path, &bytes).unwrap();
    let err = MotionDb::open(&path).unwrap_err().to_string();
    assert!(err.contains("newer than this build supports"), "{err}");
    let err = MotionDb::open_or_create(&path).unwrap_err().to_string();
    assert!(err.contains("newer than this build supports"), "{err}");
    assert_eq!(std::fs::read(&path).unwrap(), bytes, "the file was touched");
    let report = mocapdb::maintenance::integrity::check_file(&path, false);
    assert!(
        !report.is_clean() && report.storage.unreadable,
        "{report:?}"
    );
    std::fs::remove_dir_all(&d).unwrap();
}

/// A backend over a [`MemBackend`] whose writes fail with an OS error: a full disk past
/// `capacity` bytes (ENOSPC), or a read-only file system (EROFS) when `capacity` is 0.
struct Failing {
    inner: MemBackend,
    capacity: AtomicU64,
    errno: i32,
}

impl Failing {
    fn refuse(&self, end: u64) -> io::Result<()> {
        if end > self.capacity.load(Ordering::SeqCst) {
            return Err(io::Error::from_raw_os_error(self.errno));
        }
        Ok(())
    }
}

impl Backend for Failing {
    fn len(&self) -> io::Result<u64> {
        self.inner.len()
    }
    fn read_at(&self, offset: u64, buf: &mut [u8]) -> io::Result<()> {
        self.inner.read_at(offset, buf)
    }
    fn write_at(&self, offset: u64, data: &[u8]) -> io::Result<()> {
        self.refuse(offset + data.len() as u64)?;
        self.inner.write_at(offset, data)
    }
    fn set_len(&self, len: u64) -> io::Result<()> {
        self.refuse(len)?;
        self.inner.set_len(len)
    }
    fn sync(&self) -> io::Result<()> {
        if self.errno == 30 {
            return Err(io::Error::from_raw_os_error(30));
        }
        self.inner.sync()
    }
    fn map(&self, len: u64) -> io::Result<Arc<dyn Mapping>> {
        self.inner.map(len)
    }
    fn try_lock_exclusive(&self) -> io::Result<()> {
        self.inner.try_lock_exclusive()
    }
    fn try_lock_shared(&self) -> io::Result<()> {
        self.inner.try_lock_shared()
    }
    fn unlock(&self) -> io::Result<()> {
        self.inner.unlock()
    }
    fn register_reader(
        &self,
        exclusive: bool,
        read_only: bool,
    ) -> io::Result<Option<Box<dyn mocapdb::storage::readers::ReaderSlot>>> {
        self.inner.register_reader(exclusive, read_only)
    }
}

fn seeded_image() -> Vec<u8> {
    let mem = MemBackend::new();
    {
        let db = MotionDb::from_storage(Database::create_with(Box::new(mem.reopen())).unwrap());
        db.insert(&take(4.0, 1, "walk")).unwrap();
        db.execute_text("EDIT walk[10:40] SET smooth(sigma = 2)")
            .unwrap();
    }
    mem.to_vec()
}

#[test]
fn a_full_disk_fails_the_commit_cleanly_and_keeps_the_previous_state() {
    let image = seeded_image();
    let before = state(&MotionDb::from_storage(
        Database::open_with(Box::new(MemBackend::from_bytes(&image)), false).unwrap(),
    ));
    let big = take(120.0, 9, "big");
    let mut tried = 0;
    // The disk fills at several points: before the first new page, mid-commit, near the end.
    for extra in [0u64, 4096, 64 << 10, 512 << 10, 2 << 20] {
        let disk = Failing {
            inner: MemBackend::from_bytes(&image),
            capacity: AtomicU64::new(image.len() as u64 + extra),
            errno: 28,
        };
        let inner = disk.inner.reopen();
        let db = MotionDb::from_storage(Database::open_with(Box::new(disk), false).unwrap());
        let err = db.insert(&big).unwrap_err().to_string();
        assert!(err.contains("No space left on device"), "{err}");
        let err = db
            .execute_text("EDIT walk[0:60] SET smooth(sigma = 3)")
            .unwrap_err()
            .to_string();
        assert!(err.contains("failed") || err.contains("No space"), "{err}");
        drop(db);
        let back = MotionDb::from_storage(
            Database::open_with(Box::new(MemBackend::from_bytes(&inner.to_vec())), false).unwrap(),
        );
        assert_eq!(
            state(&back),
            before,
            "ENOSPC at +{extra} bytes changed the state"
        );
        assert!(back.storage().check().is_clean());
        // Space freed: the same import now succeeds.
        back.insert(&big).unwrap();
        tried += 1;
    }
    eprintln!("full-disk points tried: {tried}");
}

#[test]
fn a_read_only_database_or_file_system_refuses_writes_and_keeps_its_state() {
    let image = seeded_image();
    let fs = Failing {
        inner: MemBackend::from_bytes(&image),
        capacity: AtomicU64::new(0),
        errno: 30,
    };
    let inner = fs.inner.reopen();
    let db = MotionDb::from_storage(Database::open_with(Box::new(fs), false).unwrap());
    let before = state(&db);
    let err = db.insert(&take(2.0, 4, "more")).unwrap_err().to_string();
    assert!(err.contains("Read-only file system"), "{err}");
    drop(db);
    let back = MotionDb::from_storage(
        Database::open_with(Box::new(MemBackend::from_bytes(&inner.to_vec())), false).unwrap(),
    );
    assert_eq!(state(&back), before);
    // Opened read-only: queries work, every write is refused by name.
    let d = dir("ro");
    let path = d.join("db.mocapdb");
    std::fs::write(&path, &image).unwrap();
    let ro = MotionDb::from_storage(Database::open_read_only(&path).unwrap());
    ro.execute_text("MATCH walk[0:30] LIMIT 2").unwrap();
    let mut tried = 2;
    for stmt in [
        "DELETE MOTION walk",
        "RENAME MOTION walk TO run",
        "EDIT walk[0:30] SET smooth(sigma = 2)",
        "UNDO",
    ] {
        refused(&ro, stmt, "read-only", &mut tried);
    }
    eprintln!("read-only cases tried: {tried}");
    drop(ro);
    assert_eq!(std::fs::read(&path).unwrap(), image);
    std::fs::remove_dir_all(&d).unwrap();
}

/// Truncated and malformed FBX and glTF files: each an error that names the problem, never a
/// panic, and an import of them writes nothing.
#[test]
fn malformed_fbx_and_gltf_files_are_errors() {
    let d = dir("scene-formats");
    let corpus = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz/corpus");
    let glb = std::fs::read(corpus.join("gltf/synthetic.glb")).unwrap();
    let fbx = std::fs::read(corpus.join("fbx/tiny-ascii.fbx")).unwrap();
    let gltf_text = std::fs::read_to_string(corpus.join("gltf/synthetic-embedded.gltf")).unwrap();
    // Found by cargo-fuzz: rotation keys of unsigned 32-bit integers.
    let mut u32_rotations: serde_json::Value = serde_json::from_str(&gltf_text).unwrap();
    let output = u32_rotations["animations"][0]["samplers"][0]["output"]
        .as_u64()
        .unwrap() as usize;
    u32_rotations["accessors"][output]["componentType"] = 5125.into();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "u32-rotations.gltf",
            u32_rotations.to_string().into_bytes(),
            "of the wrong type",
        ),
        ("truncated.glb", glb[..glb.len() / 2].to_vec(), "GLB"),
        ("header-only.glb", glb[..12].to_vec(), "GLB"),
        ("empty.glb", Vec::new(), "glTF"),
        ("text.glb", b"hello".to_vec(), "glTF"),
        ("truncated.fbx", fbx[..fbx.len() / 3].to_vec(), "FBX"),
        (
            "binary-garbage.fbx",
            b"Kaydara FBX Binary  \x00\x1a\x00\xe8\x1c\x00\x00garbage".to_vec(),
            "FBX",
        ),
        ("empty.fbx", Vec::new(), "FBX"),
        (
            "escape.gltf",
            gltf_text
                .replacen(
                    "data:application/octet-stream;base64,",
                    "../../etc/passwd#",
                    1,
                )
                .into_bytes(),
            "not a file beside",
        ),
        (
            "bad-base64.gltf",
            gltf_text
                .replacen(";base64,", ";base64,!!!", 1)
                .into_bytes(),
            "does not decode",
        ),
        (
            // Found by cargo-fuzz: a channel's target node past the node list.
            "bad-target.gltf",
            gltf_text
                .replacen("\"target\": {\"node\": ", "\"target\": {\"node\": 9999", 1)
                .into_bytes(),
            "does not exist",
        ),
        (
            // Found by cargo-fuzz: a rest pose beyond f32's range.
            "huge-offset.fbx",
            String::from_utf8(fbx.clone())
                .unwrap()
                .replacen("\"A\",0,-0.5,0", "\"A\",0,-1e300,0", 1)
                .into_bytes(),
            "beyond any body",
        ),
        (
            "short-buffer.gltf",
            gltf_text
                .replacen("\"byteLength\":", "\"byteLength\":9", 1)
                .into_bytes(),
            "",
        ),
    ];
    let db = MotionDb::in_memory().unwrap();
    for (name, bytes, says) in &cases {
        let p = d.join(name);
        std::fs::write(&p, bytes).unwrap();
        let e = formats::load_motions(&p, &formats::LoadOptions::default())
            .err()
            .unwrap_or_else(|| panic!("{name} was accepted"));
        let text = e.to_string();
        assert!(text.contains(says), "{name}: {text}");
        assert!(
            db.execute_text(&format!("IMPORT '{}'", p.display()))
                .is_err(),
            "{name}"
        );
    }
    assert!(db.names().unwrap().is_empty());
}
