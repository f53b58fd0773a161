//! Rendering: the contact sheet of a fixed synthetic query is a PNG and an SVG of the size
//! the layout defines, and joints are drawn where the documented projection puts them
//! (computed here from forward kinematics, not by the renderer).
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb::database::MotionDb;
use mocapdb::execute::{Output, Session};
use mocapdb::features::MotionFeatures;
use mocapdb::model::kinematics::pose;
use mocapdb::render::sheet::{CELL_H, CELL_W, FOOT, LABEL_W, MARGIN, PLOT_GAP, PLOT_H};
use mocapdb::render::{SheetOptions, png, sheet, svg};
use mocapdb::search::Request;
use mocapdb::{FrameRange, Motion, synthetic};

fn setup() -> (MotionDb, Request) {
    let db = MotionDb::in_memory().unwrap();
    let take = synthetic::generate(&synthetic::Config {
        seconds: 12.0,
        fps: 30.0,
        seed: 21,
        ..Default::default()
    });
    db.insert(&take.motion).unwrap();
    let mut req = Request::new(
        "synthetic",
        FrameRange {
            start: 40,
            end: 100,
        },
    );
    req.spec.k = 3;
    (db, req)
}

/// Where the documented projection puts joint `j` of `m` at `frame` in the cell at `cell`.
fn expected(m: &Motion, range: FrameRange, frame: usize, j: usize, cell: (f32, f32)) -> (f32, f32) {
    let body = MotionFeatures::compute(&m.slice(range, "clip").unwrap()).body;
    let p = pose(m, frame).positions;
    let (l, r) = body.across.unwrap();
    let a = [p[l][0] - p[r][0], p[l][2] - p[r][2]];
    let n = (a[0] * a[0] + a[1] * a[1]).sqrt();
    let forward = [-a[1] / n, a[0] / n];
    let pelvis = p[body.pelvis];
    let s = 0.75 * f64::from(CELL_H) / body.height;
    let along = (p[j][0] - pelvis[0]) * forward[0] + (p[j][2] - pelvis[2]) * forward[1];
    (
        cell.0 + CELL_W / 2.0 + (s * along) as f32,
        cell.1 + CELL_H - FOOT - (s * (p[j][1] - body.floor)) as f32,
    )
}

#[test]
fn png_sheet_has_the_layout_size_and_joints_where_they_project() {
    let (db, req) = setup();
    let result = db.run(&req).unwrap();
    let rows = db.match_rows(&req, &result).unwrap();
    assert_eq!(rows.len(), 4);
    let options = SheetOptions {
        frames: 4,
        channels: vec!["legs".into()],
    };
    let s = sheet(&rows, &options).unwrap();
    let plots = s.channels.len() as f32;
    assert!((1.0..=6.0).contains(&plots));
    let (w, h) = (
        (2.0 * MARGIN + LABEL_W + 4.0 * CELL_W).ceil() as u32,
        (MARGIN + 4.0 * CELL_H + plots * (PLOT_GAP + PLOT_H) + MARGIN).ceil() as u32,
    );
    assert_eq!((s.canvas.width, s.canvas.height), (w, h));
    let bytes = png::encode(&s.canvas).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let img = tiny_skia::Pixmap::decode_png(&bytes).unwrap();
    assert_eq!((img.width(), img.height()), (w, h));
    let pixel = |x: f32, y: f32| {
        let p = img.pixel(x.round() as u32, y.round() as u32).unwrap();
        (p.red(), p.green(), p.blue())
    };
    let s_frames = &s.frames;
    // Row 0 (the query, black) column 0, and row 2 (the second match, orange) column 3.
    for (row, col, color) in [(0usize, 0usize, (0, 0, 0)), (2, 3, (255, 127, 14))] {
        let r = &rows[row];
        let cell = (
            MARGIN + LABEL_W + col as f32 * CELL_W,
            MARGIN + row as f32 * CELL_H,
        );
        let frame = s_frames[row][col];
        let skeleton = r.motion.skeleton();
        let pelvis = MotionFeatures::compute(&r.motion.slice(r.range, "c").unwrap())
            .body
            .pelvis;
        let head = (0..skeleton.joint_count())
            .find(|&j| skeleton.joint(j).name.to_lowercase().contains("head"))
            .unwrap();
        let foot = (0..skeleton.joint_count())
            .find(|&j| skeleton.joint(j).name.to_lowercase().contains("foot"))
            .unwrap();
        for j in [pelvis, head, foot] {
            let (x, y) = expected(&r.motion, r.range, frame, j, cell);
            assert!(x > cell.0 && x < cell.0 + CELL_W && y > cell.1 && y < cell.1 + CELL_H);
            let got = pixel(x, y);
            let close = |a: u8, b: u8| (i32::from(a) - i32::from(b)).abs() <= 40;
            assert!(
                close(got.0, color.0) && close(got.1, color.1) && close(got.2, color.2),
                "row {row} col {col} joint {} at ({x:.1}, {y:.1}): pixel {got:?}, want {color:?}",
                skeleton.joint(j).name
            );
        }
        // The cell's top-right corner holds no figure.
        assert_eq!(pixel(cell.0 + CELL_W - 6.0, cell.1 + 20.0), (255, 255, 255));
    }
}

#[test]
fn svg_sheet_places_the_same_joints() {
    let (db, req) = setup();
    let result = db.run(&req).unwrap();
    let rows = db.match_rows(&req, &result).unwrap();
    let s = sheet(&rows, &SheetOptions::default()).unwrap();
    let text = svg::encode(&s.canvas);
    assert!(text.starts_with(&format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{}\"",
        s.canvas.width, s.canvas.height
    )));
    assert!(text.trim_end().ends_with("</svg>"));
    let r = &rows[1];
    let cell = (MARGIN + LABEL_W + 2.0 * CELL_W, MARGIN + CELL_H);
    let pelvis = MotionFeatures::compute(&r.motion.slice(r.range, "c").unwrap())
        .body
        .pelvis;
    let (x, y) = expected(&r.motion, r.range, s.frames[1][2], pelvis, cell);
    let circle = format!("<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"2\" fill=\"#1f77b4\"/>");
    assert!(text.contains(&circle), "{circle} not in the SVG");
    assert!(text.contains(">#1 synthetic</text>"), "labels are drawn");
}

#[test]
fn matches_are_drawn_at_frames_aligned_through_the_path() {
    let (db, req) = setup();
    let result = db.run(&req).unwrap();
    let rows = db.match_rows(&req, &result).unwrap();
    let s = sheet(
        &rows,
        &SheetOptions {
            frames: 3,
            channels: Vec::new(),
        },
    )
    .unwrap();
    // The query row shows its first, middle and last frame; every match row starts at its
    // first frame and ends at its last (the path runs corner to corner).
    assert_eq!(s.frames[0], vec![40, 69, 99]);
    for (row, m) in rows.iter().zip(&s.frames).skip(1) {
        assert_eq!(m[0], row.range.start);
        assert_eq!(m[2], row.range.end - 1);
        assert!(m[0] < m[1] && m[1] < m[2]);
    }
}

#[test]
fn render_statements_write_files_and_report_them() {
    let (db, _) = setup();
    let dir = std::env::temp_dir().join(format!("mocapdb-render-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut session = Session::new();
    let png_path = dir.join("m.png");
    let svg_path = dir.join("clip.svg");
    let edit_path = dir.join("edit.png");
    let script = format!(
        "MATCH synthetic[40:100] LIMIT 2; RENDER $last TO '{}' FRAMES 3 CHANNELS legs; \
         RENDER synthetic[0:30] TO '{}'; \
         EDIT synthetic[40:100] SET smooth(arms, sigma = 3) REPLICATE TO $1; \
         RENDER EDIT TO '{}' FRAMES 2",
        png_path.display(),
        svg_path.display(),
        edit_path.display()
    );
    let mut lines = Vec::new();
    db.execute_each_in(&mut session, &script, |o| {
        if let Output::Text(t) = o {
            lines.extend(t);
        }
    })
    .unwrap();
    assert!(
        lines
            .iter()
            .any(|l| l.starts_with(&format!("wrote {}", png_path.display())))
    );
    assert!(
        lines.iter().any(|l| l.contains("6 row(s)")),
        "edit: 3 clips before and after: {lines:?}"
    );
    assert_eq!(&std::fs::read(&png_path).unwrap()[..4], b"\x89PNG");
    assert!(
        std::fs::read_to_string(&svg_path)
            .unwrap()
            .starts_with("<svg")
    );
    assert_eq!(&std::fs::read(&edit_path).unwrap()[..4], b"\x89PNG");
    for (stmt, want) in [
        ("RENDER $4", "no result set $4"),
        ("RENDER EDIT 9", "no edit 9"),
        ("RENDER synthetic[0:30] TO 'x.gif'", ".png or .svg"),
        (
            "RENDER synthetic[0:30] CHANNELS armz",
            "did you mean 'arms'",
        ),
    ] {
        let err = db
            .execute_each_in(&mut session, stmt, |_| {})
            .unwrap_err()
            .to_string();
        assert!(err.contains(want), "{stmt}: {err}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_sheet_refuses_more_rows_than_it_holds() {
    let (db, req) = setup();
    let result = db.run(&req).unwrap();
    let one = db.match_rows(&req, &result).unwrap().remove(0);
    let rows = vec![one; mocapdb::render::sheet::MAX_ROWS + 1];
    let err = sheet(&rows, &SheetOptions::default())
        .unwrap_err()
        .to_string();
    assert!(err.contains("more than a sheet holds"), "{err}");
}
