//! The `mocapdb` binary, driven as a user would drive it.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

mod common;
use common::*;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mocapdb-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A folder with a generated take (`take.bvh`, `seconds` long at 30 fps) and the path of a
/// database beside it (absent, unless `import` is set).
fn take_and_db(name: &str, seconds: &str, import: bool) -> (PathBuf, PathBuf, PathBuf) {
    let d = tmp(name);
    let take = d.join("take.bvh");
    let db = d.join("db.mocapdb");
    let _ = std::fs::remove_file(&db);
    let s = |p: &Path| p.to_string_lossy().into_owned();
    let o = mocapdb(&["generate", &s(&take), "--seconds", seconds, "--fps", "30"]);
    assert!(o.status.success(), "{:?}", text(&o));
    if import {
        let o = mocapdb(&["import", &s(&db), &s(&take)]);
        assert!(o.status.success(), "{:?}", text(&o));
    }
    (d, take, db)
}

#[test]
fn help_lists_the_subcommands() {
    let o = mocapdb(&["--help"]);
    assert!(o.status.success());
    let (out, _) = text(&o);
    for cmd in [
        "inspect", "convert", "generate", "demo", "import", "query", "shell", "check", "render",
        "compact",
    ] {
        assert!(out.contains(cmd), "{out}");
    }
    assert!(mocapdb(&["inspect", "--help"]).status.success());
    assert_eq!(mocapdb(&["frobnicate"]).status.code(), Some(2));
}

#[test]
fn generate_writes_bvh_and_labels_that_inspect_reads() {
    let d = tmp("gen");
    let bvh = d.join("take.bvh");
    let labels = d.join("labels.json");
    let o = mocapdb(&[
        "generate",
        bvh.to_str().unwrap(),
        "--seconds",
        "12",
        "--seed",
        "4",
        "--labels",
        labels.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&labels).unwrap()).unwrap();
    let frames = json["frames"].as_u64().unwrap();
    assert!(frames >= 12 * 120);
    let list = json["labels"].as_array().unwrap();
    assert!(!list.is_empty());
    for l in list {
        assert!(l["start"].as_u64().unwrap() < l["end"].as_u64().unwrap());
        assert!(l["end"].as_u64().unwrap() <= frames);
        assert!(l["action"].is_string());
    }
    let o = mocapdb(&["inspect", bvh.to_str().unwrap()]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(out.contains(&format!("{frames} at 120.000 fps")), "{out}");
    assert!(out.contains("body root    Hips"), "{out}");
    // Same seed, same bytes.
    let again = d.join("again.bvh");
    assert!(
        mocapdb(&[
            "generate",
            again.to_str().unwrap(),
            "--seconds",
            "12",
            "--seed",
            "4"
        ])
        .status
        .success()
    );
    let a = std::fs::read_to_string(&bvh).unwrap();
    let b = std::fs::read_to_string(&again).unwrap();
    assert_eq!(a, b);
    let o = mocapdb(&[
        "generate",
        again.to_str().unwrap(),
        "--actions",
        "walk,moonwalk",
    ]);
    assert!(!o.status.success());
    assert!(text(&o).1.contains("unknown action 'moonwalk'"));
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn errors_are_friendly_and_exit_non_zero() {
    let d = tmp("err");
    let bad = d.join("bad.bvh");
    std::fs::write(&bad, "HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n CHANNELS 1 Xrotation\n}\nMOTION\nFrames: 2\nFrame Time: 0.1\n1\nzz\n").unwrap();
    let o = mocapdb(&["inspect", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let (_, err) = text(&o);
    assert!(
        err.contains("bad.bvh:11:1: BVH error: expected a number, found 'zz'"),
        "{err}"
    );
    let o = mocapdb(&["inspect", d.join("missing.bvh").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o).1.contains("missing.bvh"));
    let o = mocapdb(&[
        "convert",
        bad.to_str().unwrap(),
        d.join("out.txt").to_str().unwrap(),
    ]);
    assert!(text(&o).1.contains("must be a .bvh or .glb file"));
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn demo_runs() {
    let o = mocapdb(&["demo", "--seconds", "20"]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        out.contains("round trip  hierarchy and frame time identical"),
        "{out}"
    );
    assert!(out.contains("ground truth"), "{out}");
    assert!(out.contains("USING SCAN"), "{out}");
    assert_eq!(out.matches("the same 10 matches").count(), 3, "{out}");
    assert!(
        out.contains("EXCLUDE arms WITHIN") && out.contains("[actual: "),
        "{out}"
    );
    assert!(
        out.contains("REPLICATE TO $1") && out.contains("undid edit 1"),
        "{out}"
    );
    assert!(
        out.contains("kicks.png") && out.contains("edit.png"),
        "{out}"
    );
}

fn shared_files() -> Option<Vec<PathBuf>> {
    let main = mocapdb_tests::shared_dir("mocap")?;
    let mut files = mocapdb_tests::files_with_ext(&main, "bvh");
    files.extend(mocapdb_tests::files_with_ext(&main, "amc"));
    files.extend(mocapdb_tests::files_with_ext(&main, "asf"));
    if let Some(h) = mocapdb_tests::shared_dir("mocap-holdout") {
        files.extend(mocapdb_tests::files_with_ext(&h, "bvh"));
    }
    Some(files)
}

#[test]
fn inspect_reads_every_shared_file() {
    let Some(files) = shared_files() else { return };
    let mut args: Vec<&str> = vec!["inspect"];
    args.extend(files.iter().map(|p| p.to_str().unwrap()));
    let o = mocapdb(&args);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.is_empty(), "{err}");
    assert!(out.matches("  skeleton     ").count() >= files.len());
    // The Bandai trap: a static ROOT above the real pelvis.
    assert!(out.contains("body root    Hips (first joint with more than one child); above it: joint_Root is static"), "{out}");
}

#[test]
fn convert_amc_to_bvh_and_back() {
    let Some(main) = mocapdb_tests::shared_dir("mocap") else {
        return;
    };
    let d = tmp("conv");
    let out = d.join("141_01.bvh");
    let amc = main.join("asf-amc/cmu/141/141_01.amc");
    let o = mocapdb(&["convert", amc.to_str().unwrap(), out.to_str().unwrap()]);
    assert!(o.status.success(), "{:?}", text(&o));
    assert!(text(&o).1.contains("assumed 120 fps"));
    let o = mocapdb(&["inspect", out.to_str().unwrap()]);
    assert!(o.status.success());
    assert!(text(&o).0.contains("74 at 120.000 fps"), "{}", text(&o).0);
    // A wrong header rate can be fixed on conversion.
    let wrong = main.join("bvh/cmu-amc2bvh-przestr/16_01.bvh");
    let fixed = d.join("16_01.bvh");
    assert!(
        mocapdb(&[
            "convert",
            wrong.to_str().unwrap(),
            fixed.to_str().unwrap(),
            "--fps",
            "120"
        ])
        .status
        .success()
    );
    let o = mocapdb(&["inspect", fixed.to_str().unwrap()]);
    assert!(text(&o).0.contains("at 120.000 fps"));
    let _ = std::fs::remove_dir_all(Path::new(&d));
}

#[test]
fn import_then_query_from_the_command_line() {
    let (d, take, db) = take_and_db("query", "20", false);
    let s = |p: &Path| p.to_string_lossy().into_owned();
    let o = mocapdb(&["import", &s(&db), &s(&take)]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(out.contains("imported 1 motion(s)"), "{out}");
    let o = mocapdb(&[
        "query",
        &s(&db),
        "SHOW MOTIONS; MATCH take[30:90] LIMIT 3 CLUSTER 2; EXPLAIN MATCH take[30:90] ON angles; \
         MATCH $1[2] LIMIT 2; SHOW $1; EXPLAIN ANALYZE MATCH $last[1]",
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(out.contains("take") && out.contains("3 match(es)"), "{out}");
    assert!(out.contains("(medoid)"), "{out}");
    assert!(out.contains("the cheaper by the cost estimate"), "{out}");
    // Result sets live for the whole call: $1 is the first MATCH, shown again by SHOW $1.
    assert!(out.contains("$2: 2 match(es)"), "{out}");
    assert_eq!(out.matches("$1: 3 match(es)").count(), 2, "{out}");
    assert!(out.contains("[actual: "), "{out}");
    // A typo is refused with the statement, a caret and a suggestion, and exit code 1.
    let o = mocapdb(&["query", &s(&db), "MATCH take[30:90] WITH dwt"]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(1));
    assert!(err.contains("^^^ did you mean 'dtw'?"), "{err}");
    let o = mocapdb(&["query", &s(&d.join("missing.mocapdb")), "SHOW MOTIONS"]);
    assert!(text(&o).1.contains("no such database"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_many_file_import_checks_every_file_and_name_before_writing() {
    let (d, take, db) = take_and_db("import-all", "4", true);
    let s = |p: &Path| p.to_string_lossy().into_owned();
    let copies: Vec<PathBuf> = (0..4).map(|i| d.join(format!("copy{i}.bvh"))).collect();
    for c in &copies {
        std::fs::copy(&take, c).unwrap();
    }
    let names = || {
        let o = mocapdb(&["query", &s(&db), "SHOW MOTIONS"]);
        text(&o).0
    };
    let before = names();
    let import = |files: &[&Path]| {
        let mut args = vec!["import".to_string(), s(&db)];
        args.extend(files.iter().map(|f| s(f)));
        let argv: Vec<&str> = args.iter().map(String::as_str).collect();
        mocapdb(&argv)
    };
    let copy_refs: Vec<&Path> = copies.iter().map(PathBuf::as_path).collect();
    // The last file's name ('take') is taken: nothing of the earlier files is written.
    let o = import(&[&copy_refs[..], &[take.as_path()]].concat());
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("'take' already exists"), "{err}");
    assert_eq!(names(), before);
    // A file that does not parse, among good ones: named, and nothing written.
    let bad = d.join("bad.bvh");
    std::fs::write(&bad, "HIERARCHY\nROOT Hips\n{\n").unwrap();
    let mut with_bad = copy_refs.clone();
    with_bad.insert(1, bad.as_path());
    let o = import(&with_bad);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("bad.bvh"), "{err}");
    assert_eq!(names(), before);
    // The same with one file per transaction: the copy committed (staged) before the bad
    // file never becomes visible, and is deleted again.
    let mut args = vec!["import".to_string(), s(&db)];
    args.extend(with_bad.iter().map(|f| s(f)));
    let o = Command::new(env!("CARGO_BIN_EXE_mocapdb"))
        .args(&args)
        .env("MOCAPDB_IMPORT_BATCH_BYTES", "1")
        .output()
        .unwrap();
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("bad.bvh"), "{err}");
    assert!(err.contains("nothing was imported"), "{err}");
    assert_eq!(names(), before);
    // Without them, the four copies go in.
    let o = import(&copy_refs);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(out.contains("imported 4 motion(s)"), "{out}");
    let listed = names();
    assert!(
        (0..4).all(|i| listed.contains(&format!("copy{i}"))),
        "{listed}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

fn shell(db: &Path, home: &Path, script: &str) -> Output {
    shell_in(home, db, script)
}

#[test]
fn the_shell_runs_a_piped_script() {
    let (d, take, db) = take_and_db("shell", "10", false);
    let s = |p: &Path| p.to_string_lossy().into_owned();
    let script = format!(
        "IMPORT '{}';\n.timer on\nMATCH take[30:60]\n  LIMIT 2;\n.mode json\nSHOW MOTIONS;\n.quit\n",
        s(&take)
    );
    let o = shell(&db, &d, &script);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        !out.contains("mocapdb shell on"),
        "no banner in script mode: {out}"
    );
    assert!(out.contains("imported 1 motion(s)"), "{out}");
    assert!(
        out.contains("2 match(es)"),
        "a statement over two lines runs: {out}"
    );
    assert!(out.contains(" ms)"), "the timer prints: {out}");
    assert!(
        out.contains(r#"{"motions":[{"fps":30.0,"frames":"#),
        ".mode json: {out}"
    );
    // In script mode the first error ends the script, with exit code 1.
    let o = shell(
        &db,
        &d,
        "SHOW MOTIONS;\nMATCH take[0:10] WITH dwt;\nDELETE MOTION take;\n",
    );
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(1));
    assert!(err.contains("did you mean 'dtw'?"), "{err}");
    let o = shell(&db, &d, ".bogus\n");
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o).1.contains("unknown shell command '.bogus'"));
    // `exit` and `quit` (with or without ';') leave; a line without ';' before a
    // dot-command is dropped with a warning instead of swallowing it.
    for leave in ["exit", "quit;", "EXIT;"] {
        let o = shell(&db, &d, &format!("{leave}\nSHOW MOTIONS;\n"));
        assert!(
            o.status.success() && !text(&o).0.contains("take"),
            "{leave}: {:?}",
            text(&o)
        );
    }
    let o = shell(&db, &d, "SHOW MOTIONS\n.mode json\nSHOW MOTIONS;\n");
    let (out, err) = text(&o);
    assert!(err.contains("'SHOW MOTIONS' has no ';'"), "{err}");
    assert!(out.contains(r#"{"motions":"#), ".mode json ran: {out}");
    // -c runs one statement; the motion survived the aborted script.
    let o = mocapdb(&["shell", &s(&db), "-c", "DESCRIBE take"]);
    assert!(
        o.status.success() && text(&o).0.contains("take: "),
        "{:?}",
        text(&o)
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn query_prints_stable_json_and_csv() {
    let (d, _, db) = take_and_db("json", "10", true);
    let s = |p: &Path| p.to_string_lossy().into_owned();
    let o = mocapdb(&[
        "query",
        &s(&db),
        "MATCH take[30:60] LIMIT 3 CLUSTER 2",
        "--format",
        "json",
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let m = &v["matches"][0];
    assert_eq!(m["rank"], 1);
    assert_eq!(m["motion"], "take");
    assert_eq!(
        m["end"].as_u64().unwrap() - m["start"].as_u64().unwrap(),
        m["length"].as_u64().unwrap()
    );
    assert!(m["distance"].is_number() && m["score"].is_number());
    assert_eq!(m["cluster"], 0);
    assert!(m["medoid"].is_boolean());
    assert!(
        !m["joints"].as_array().unwrap().is_empty(),
        "the split by joint"
    );
    // Which plan the estimate picks on one short take is the planner's business (its unit
    // tests); the JSON names it either way.
    assert!(
        matches!(v["stats"]["plan"].as_str(), Some("scan" | "index")),
        "{v}"
    );
    for k in [
        "candidates",
        "lower_bounds",
        "exact",
        "pruned",
        "elapsed_ms",
    ] {
        assert!(v["stats"][k].is_number(), "{k}: {v}");
    }
    let o = mocapdb(&[
        "query",
        &s(&db),
        "MATCH take[30:60] LIMIT 2",
        "--format",
        "csv",
    ]);
    let (out, _) = text(&o);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(
        lines[0],
        "rank,motion,start,end,length,distance,score,cluster,medoid"
    );
    assert_eq!(lines.len(), 3, "{out}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn check_reports_clean_damaged_and_unreadable_with_exit_codes() {
    let (d, take, db) = take_and_db("check", "5", true);
    let s = |p: &Path| p.to_string_lossy().into_owned();
    let o = mocapdb(&["check", &s(&db)]);
    let (out, _) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}");
    assert!(
        out.contains("1 motion(s) verified") && out.contains("clean"),
        "{out}"
    );
    // Flip a byte in the middle of the file (curve data): damaged but readable, exit 1.
    let mut bytes = std::fs::read(&db).unwrap();
    let at = (bytes.len() / 4096 / 2) * 4096 + 1000;
    bytes[at] ^= 0x5a;
    std::fs::write(&db, &bytes).unwrap();
    let o = mocapdb(&["check", &s(&db)]);
    let (out, _) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{out}");
    assert!(out.contains("problem: page"), "{out}");
    // Not a database at all: exit 2.
    let o = mocapdb(&["check", &s(&take)]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o).0);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn the_shell_edits_replicates_undoes_and_exports() {
    let (d, _, db) = take_and_db("edit", "12", true);
    let s = |p: &Path| p.to_string_lossy().into_owned();
    let before = d.join("before.csv");
    let after = d.join("after.csv");
    let script = format!(
        "EXPORT take TO '{}';\n\
         MATCH take[30:60] LIMIT 3;\n\
         EDIT take[30:60] SET smooth(arms, sigma = 2), displace(legs, keys = (45: 6)) REPLICATE TO $last[1,2] STRENGTH BY SIMILARITY;\n\
         HISTORY;\n\
         EXPORT take TO '{}';\n\
         UNDO;\nHISTORY;\n",
        s(&before),
        s(&after)
    );
    let o = shell(&db, &d, &script);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        out.contains("edit 1: 3 clip(s) in 1 motion(s) changed in one transaction"),
        "{out}"
    );
    assert!(
        out.contains("edit 1: EDIT take[30:60] SET smooth(arms, sigma = 2)"),
        "{out}"
    );
    assert!(out.contains("undid edit 1"), "{out}");
    assert!(out.contains("no edits to undo"), "{out}");
    let (b, a) = (
        std::fs::read_to_string(&before).unwrap(),
        std::fs::read_to_string(&after).unwrap(),
    );
    assert_ne!(b, a, "EXPORT writes the edited motion");
    // After UNDO the motion exports as before, byte for byte.
    let o = mocapdb(&[
        "shell",
        &s(&db),
        "-c",
        &format!("EXPORT take TO '{}'", s(&after)),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    assert_eq!(std::fs::read_to_string(&after).unwrap(), b);
    let o = mocapdb(&["check", &s(&db)]);
    assert!(o.status.success(), "{:?}", text(&o));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn compact_reports_and_survives_being_killed_at_any_moment() {
    let (d, take, db) = take_and_db("compact", "40", true);
    let s = |p: &Path| p.to_string_lossy().into_owned();
    // Churn: an edit (history) and a second, deleted copy (free pages).
    let o = mocapdb(&[
        "shell",
        &s(&db),
        "-c",
        &format!(
            "IMPORT '{}' AS spare; DELETE MOTION spare; MATCH take[30:90] LIMIT 3; EDIT take[30:90] SET smooth(sigma = 2) REPLICATE TO $last",
            s(&take)
        ),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    let query = |db: &Path| {
        let o = mocapdb(&[
            "query",
            &s(db),
            "MATCH take[100:160] LIMIT 5; HISTORY",
            "--format",
            "csv",
        ]);
        assert!(o.status.success(), "{:?}", text(&o));
        text(&o).0
    };
    let want = query(&db);
    let rounds: u64 = std::env::var("MOCAPDB_KILL_ROUNDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(6);
    let t = std::time::Instant::now();
    let o = mocapdb(&["compact", &s(&db), &s(&d.join("copy.mocapdb"))]);
    let took = t.elapsed();
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    for line in [
        "file size",
        "free pages",
        "R-tree fill",
        "identical",
        "verified: full check clean",
    ] {
        assert!(out.contains(line), "{line}: {out}");
    }
    for round in 0..rounds {
        let mut child = Command::new(env!("CARGO_BIN_EXE_mocapdb"))
            .args(["compact", &s(&db)])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        // Spread the kills over the whole run, the rename included.
        let at = took.mul_f64((round as f64 + 0.5) / rounds as f64);
        std::thread::sleep(at);
        let _ = child.kill();
        let _ = child.wait();
        let o = mocapdb(&["check", &s(&db)]);
        assert!(o.status.success(), "round {round}: {:?}", text(&o));
        assert_eq!(query(&db), want, "round {round}: answers changed");
    }
    // A run to the end, over whatever scratch file the kills left.
    let o = mocapdb(&["compact", &s(&db)]);
    assert!(o.status.success(), "{:?}", text(&o));
    assert_eq!(query(&db), want);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn render_writes_pictures_from_the_command_line_and_the_shell() {
    let (d, _, db) = take_and_db("render", "12", true);
    let s = |p: &Path| p.to_string_lossy().into_owned();
    let png = d.join("sheet.png");
    let o = mocapdb(&[
        "render",
        &s(&db),
        "take[30:60]",
        "--match",
        "LIMIT 2",
        "-o",
        &s(&png),
        "--frames",
        "3",
        "--channels",
        "legs",
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(out.contains(&format!("wrote {}", s(&png))), "{out}");
    assert_eq!(&std::fs::read(&png).unwrap()[..4], b"\x89PNG");
    // `.render` writes and prints the path (no viewer); in the current directory by default.
    let o = shell_in(
        &d,
        &db,
        "MATCH take[30:60] LIMIT 2;\n.render\n.render take[0:20] TO 'one.svg'\n",
    );
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(out.contains("wrote render-1.png"), "{out}");
    assert!(out.contains("wrote one.svg"), "{out}");
    assert!(d.join("render-1.png").is_file() && d.join("one.svg").is_file());
    // `-o x.gif` plays the clip and its matches.
    let gif = d.join("x.gif");
    let o = mocapdb(&[
        "render",
        &s(&db),
        "take[0:20]",
        "--match",
        "LIMIT 2",
        "-o",
        &s(&gif),
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        out.contains("20 frame(s)") && out.contains("3 clip(s)"),
        "{out}"
    );
    assert_eq!(&std::fs::read(&gif).unwrap()[..6], b"GIF89a");
    let o = mocapdb(&["render", &s(&db), "take[0:20]", "-o", &s(&d.join("x.bmp"))]);
    assert!(!o.status.success() && text(&o).1.contains(".png or .svg"));
    let _ = std::fs::remove_dir_all(&d);
}

/// The shell on `db` with `script` on stdin, run in `dir`.
fn shell_in(dir: &Path, db: &Path, script: &str) -> Output {
    use std::io::Write;
    let mut child = Command::new(env!("CARGO_BIN_EXE_mocapdb"))
        .args(["shell", &db.to_string_lossy()])
        .current_dir(dir)
        .env("HOME", dir)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(script.as_bytes())
        .unwrap();
    child.wait_with_output().unwrap()
}

#[test]
fn a_closed_stdout_ends_a_query_quietly() {
    use std::process::Stdio;
    let (d, _, db) = take_and_db("pipe", "20", true);
    let mut child = Command::new(env!("CARGO_BIN_EXE_mocapdb"))
        .args([
            "query",
            &db.to_string_lossy(),
            "SHOW MOTIONS; MATCH take[30:90] LIMIT 5",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The reader goes away before the query prints, as `mocapdb query ... | head -0` does.
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(o.status.code(), Some(141), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn import_can_store_positions_so_they_are_indexed() {
    let s = |p: &Path| p.to_string_lossy().into_owned();
    let explain = "EXPLAIN MATCH take[30:90] ON positions";
    let (d, take, db) = take_and_db("positions", "20", true);
    let o = mocapdb(&["query", &s(&db), explain]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        out.contains("positions is not indexed"),
        "by default: {out}"
    );
    let lean = std::fs::metadata(&db).unwrap().len();
    std::fs::remove_file(&db).unwrap();
    let o = mocapdb(&["import", &s(&db), &s(&take), "--store-positions"]);
    assert!(o.status.success(), "{:?}", text(&o));
    let o = mocapdb(&["query", &s(&db), explain]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    // Indexed now: the planner weighs both plans instead of falling back to the scan.
    assert!(
        !out.contains("not indexed") && out.contains("the cheaper by the cost estimate"),
        "{out}"
    );
    assert!(std::fs::metadata(&db).unwrap().len() > lean);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn check_warns_when_the_newest_commit_was_torn_or_damaged() {
    let (d, take, db) = take_and_db("tornmeta", "4", true);
    let s = |p: &Path| p.to_string_lossy().into_owned();
    let o = mocapdb(&["import", &s(&db), &s(&take), "--as", "second"]);
    assert!(o.status.success(), "{:?}", text(&o));
    let o = mocapdb(&["check", &s(&db)]);
    let (out, _) = text(&o);
    assert!(!out.contains("warning"), "{out}");
    // The newest slot: the one whose transaction id is higher (page 1 = A, 2 = B).
    let mut bytes = std::fs::read(&db).unwrap();
    let txn = |slot: usize| {
        let at = slot * 4096 + 32;
        u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap())
    };
    let newest = if txn(1) > txn(2) { 1 } else { 2 };
    let n = txn(newest);
    bytes[newest * 4096 + 200] ^= 0x10;
    std::fs::write(&db, &bytes).unwrap();
    let o = mocapdb(&["check", &s(&db)]);
    let (out, _) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}");
    let slot = ["", "A", "B"][newest];
    assert!(
        out.contains(&format!(
            "warning: meta slot {slot} is invalid: transaction {n} was torn (a crash during its commit) or damaged; the file opens at transaction {}",
            n - 1
        )),
        "{out}"
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn import_takes_directories_and_skips_replaces_or_keeps_going() {
    let d = tmp("importdirs");
    let s = |p: &Path| p.to_string_lossy().into_owned();
    let lib = d.join("lib");
    std::fs::create_dir_all(lib.join("sub")).unwrap();
    for (f, seed) in [("lib/one.bvh", "1"), ("lib/sub/two.bvh", "2")] {
        let o = mocapdb(&["generate", &s(&d.join(f)), "--seconds", "3", "--seed", seed]);
        assert!(o.status.success());
    }
    std::fs::write(lib.join("sub/bad.bvh"), "junk").unwrap();
    std::fs::write(lib.join("notes.txt"), "not a motion").unwrap();
    let db = d.join("db.mocapdb");
    let _ = std::fs::remove_file(&db);
    let names = || {
        let o = mocapdb(&["query", &s(&db), "SHOW MOTIONS"]);
        text(&o).0
    };
    // A bad file among them: nothing goes in, and the file is named.
    let o = mocapdb(&["import", &s(&db), &s(&lib)]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("bad.bvh") && err.contains("nothing was imported"),
        "{err}"
    );
    // --keep-going: the two good files (found recursively), the bad one reported, exit 1.
    let o = mocapdb(&["import", &s(&db), &s(&lib), "--keep-going"]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(out.contains("imported 2 motion(s)"), "{out}");
    assert!(
        err.contains("bad.bvh") && err.contains("(skipped)"),
        "{err}"
    );
    assert!(names().starts_with("2 motion(s)"));
    // Again: taken names are an error, skipped with --skip-existing, replaced with --replace.
    let o = mocapdb(&["import", &s(&db), &s(&lib.join("one.bvh"))]);
    assert!(text(&o).1.contains("already exists"));
    let o = mocapdb(&[
        "import",
        &s(&db),
        &s(&lib.join("one.bvh")),
        "--skip-existing",
    ]);
    assert!(o.status.success());
    assert!(text(&o).0.contains("skipped 1 file(s)"), "{:?}", text(&o));
    let other = d.join("other.bvh");
    let o = mocapdb(&["generate", &s(&other), "--seconds", "5", "--seed", "9"]);
    assert!(o.status.success());
    let o = mocapdb(&["import", &s(&db), &s(&other), "--as", "one", "--replace"]);
    assert!(o.status.success(), "{:?}", text(&o));
    let listing = names();
    assert!(listing.starts_with("2 motion(s)"), "{listing}");
    let one = listing
        .lines()
        .find(|l| l.trim_start().starts_with("one"))
        .unwrap();
    let frames = mocapdb(&["inspect", &s(&other)]);
    let want = text(&frames)
        .0
        .lines()
        .find(|l| l.trim_start().starts_with("frames"))
        .and_then(|l| l.split_whitespace().nth(1).map(str::to_string))
        .unwrap();
    assert!(one.contains(&format!("{want} frames")), "{one} vs {want}");
    let o = mocapdb(&["check", &s(&db)]);
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    std::fs::remove_dir_all(&d).unwrap();
}
