//! Rendering: the contact sheet of a fixed synthetic query is a PNG and an SVG of the size
//! the layout defines, and joints are drawn where the documented projection puts them
//! (computed here from forward kinematics, not by the renderer).
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb::database::MotionDb;
use mocapdb::execute::{Output, Session};
use mocapdb::features::MotionFeatures;
use mocapdb::model::kinematics::pose;
use mocapdb::render::animation::{GRID_CELL_W, GRID_FIGURE_H, GRID_LABEL_H, HEADER_H};
use mocapdb::render::sheet::{CELL_H, CELL_W, FOOT, LABEL_W, MARGIN, PLOT_GAP, PLOT_H};
use mocapdb::render::sheet::{Row, right_tint, row_color};
use mocapdb::render::{Rgb, Shape, SheetOptions, png, sheet, svg};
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
        lines.iter().any(|l| l.contains("3 row(s)")),
        "edit: 3 clips, each over its before: {lines:?}"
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
        ("RENDER synthetic[0:30] TO 'x.bmp'", ".png or .svg"),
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

fn pixel_of(img: &tiny_skia::Pixmap, (x, y): (f32, f32)) -> (u8, u8, u8) {
    let p = img.pixel(x.round() as u32, y.round() as u32).unwrap();
    (p.red(), p.green(), p.blue())
}

fn near(got: (u8, u8, u8), want: Rgb, tolerance: i32) -> bool {
    let d = |a: u8, b: u8| (i32::from(a) - i32::from(b)).abs() <= tolerance;
    d(got.0, want.0) && d(got.1, want.1) && d(got.2, want.2)
}

fn segment_distance(p: (f32, f32), a: (f32, f32), b: (f32, f32)) -> f32 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len = dx * dx + dy * dy;
    let t = if len < 1e-9 {
        0.0
    } else {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / len).clamp(0.0, 1.0)
    };
    let (x, y) = (a.0 + t * dx, a.1 + t * dy);
    ((p.0 - x).powi(2) + (p.1 - y).powi(2)).sqrt()
}

/// `m` with a static `joint_Root` above its hips (as Bandai's files have), 400 units away
/// on the floor: the hips' position channels move by as much, so every other joint stays put.
fn with_static_root(m: &Motion) -> Motion {
    use mocapdb::model::skeleton::{Joint, Skeleton};
    const AWAY: f32 = 400.0;
    let mut joints = vec![Joint {
        name: "joint_Root".into(),
        parent: None,
        offset: [-f64::from(AWAY), 0.0, -f64::from(AWAY)],
        channels: Vec::new(),
        end_site: None,
    }];
    for j in m.skeleton().joints() {
        let mut j = j.clone();
        j.parent = Some(j.parent.map_or(0, |p| p + 1));
        joints.push(j);
    }
    let skeleton = Skeleton::new(joints).unwrap();
    let sk = m.skeleton();
    let curves = (0..sk.channel_count())
        .flat_map(|c| {
            let name = sk.channel_name(c);
            let shift = if name == "Hips.Xposition" || name == "Hips.Zposition" {
                AWAY
            } else {
                0.0
            };
            m.curve(c).iter().map(move |v| v + shift)
        })
        .collect();
    Motion::new(m.name(), skeleton, m.frame_time(), m.frame_count(), curves).unwrap()
}

#[test]
fn a_static_node_above_the_pelvis_draws_no_bone() {
    let (db, req) = setup();
    let result = db.run(&req).unwrap();
    let rows = db.match_rows(&req, &result).unwrap();
    let rooted: Vec<Row> = rows
        .iter()
        .map(|r| Row {
            motion: with_static_root(&r.motion),
            ..r.clone()
        })
        .collect();
    let options = SheetOptions::default();
    let plain = sheet(&rows, &options).unwrap();
    let with_root = sheet(&rooted, &options).unwrap();
    // The root sits on the floor far from the walking hips: had its bone been drawn, the
    // picture would differ. The curves (of moving joints) are the same too.
    assert_eq!(with_root.channels, plain.channels);
    // Equal up to float noise (the floor is found over all joints, the origin included).
    let points = |sh: &Shape| -> Vec<(f32, f32)> {
        match sh {
            Shape::Line { from, to, .. } => vec![*from, *to],
            Shape::Polyline { points, .. } => points.clone(),
            Shape::Dot { at, .. } | Shape::Frame { at, .. } | Shape::Text { at, .. } => vec![*at],
        }
    };
    let color = |sh: &Shape| match sh {
        Shape::Line { color, .. }
        | Shape::Polyline { color, .. }
        | Shape::Dot { color, .. }
        | Shape::Frame { color, .. }
        | Shape::Text { color, .. } => *color,
    };
    assert_eq!(with_root.canvas.shapes.len(), plain.canvas.shapes.len());
    for (a, b) in with_root.canvas.shapes.iter().zip(&plain.canvas.shapes) {
        assert_eq!(color(a), color(b));
        for (p, q) in points(a).iter().zip(&points(b)) {
            assert!(
                (p.0 - q.0).abs() < 0.5 && (p.1 - q.1).abs() < 0.5,
                "{a:?} vs {b:?}"
            );
        }
    }
    assert!(plain.channels.iter().all(|c| c.ends_with(" swing")));
    // And in pixels: along where the bone from the root to the pelvis would run, away from
    // every bone drawn, the cell is white.
    let img = tiny_skia::Pixmap::decode_png(&png::encode(&with_root.canvas).unwrap()).unwrap();
    let mut white = 0;
    for (col, &frame) in with_root.frames[0].iter().enumerate() {
        let r = &rooted[0];
        let cell = (MARGIN + LABEL_W + col as f32 * CELL_W, MARGIN);
        let body = MotionFeatures::compute(&r.motion.slice(r.range, "c").unwrap()).body;
        let pts = mocapdb::render::project(&r.motion, &body, frame, cell);
        let (root, pelvis) = (pts[0], pts[body.pelvis]);
        let len = ((root.0 - pelvis.0).powi(2) + (root.1 - pelvis.1).powi(2)).sqrt();
        for step in 1..40 {
            let t = step as f32 * 2.0 / len.max(1.0);
            let p = (
                pelvis.0 + (root.0 - pelvis.0) * t,
                pelvis.1 + (root.1 - pelvis.1) * t,
            );
            let inside = p.0 > cell.0 + 3.0
                && p.0 < cell.0 + CELL_W - 3.0
                && p.1 > cell.1 + 16.0
                && p.1 < cell.1 + CELL_H - 3.0;
            let skeleton = r.motion.skeleton();
            let clear = skeleton
                .joints()
                .iter()
                .enumerate()
                .skip(1)
                .all(|(j, joint)| {
                    joint
                        .parent
                        .is_none_or(|q| q == 0 || segment_distance(p, pts[q], pts[j]) > 4.0)
                });
            if t < 1.0 && inside && clear {
                assert_eq!(pixel_of(&img, p), (255, 255, 255), "column {col} at {p:?}");
                white += 1;
            }
        }
    }
    assert!(
        white >= 10,
        "only {white} pixels on the root's line were checked"
    );
}

#[test]
fn left_and_right_limbs_differ_in_colour_and_a_legend_says_which() {
    let (db, req) = setup();
    let result = db.run(&req).unwrap();
    let rows = db.match_rows(&req, &result).unwrap();
    let s = sheet(&rows, &SheetOptions::default()).unwrap();
    let img = tiny_skia::Pixmap::decode_png(&png::encode(&s.canvas).unwrap()).unwrap();
    let mut checked = 0;
    for (row, col) in (0..rows.len()).flat_map(|r| (0..5).map(move |c| (r, c))) {
        let r = &rows[row];
        let cell = (
            MARGIN + LABEL_W + col as f32 * CELL_W,
            MARGIN + row as f32 * CELL_H,
        );
        let frame = s.frames[row][col];
        let sk = r.motion.skeleton();
        let (left, right) = (
            sk.find_joint("LeftToeBase").unwrap(),
            sk.find_joint("RightToeBase").unwrap(),
        );
        let color = row_color(row);
        let at = |j| expected(&r.motion, r.range, frame, j, cell);
        let (a, b) = (at(left), at(right));
        if ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt() < 6.0 {
            continue; // the feet overlap in this side view
        }
        checked += 1;
        assert!(
            near(pixel_of(&img, at(left)), color, 40),
            "left toe of row {row}"
        );
        assert!(
            near(pixel_of(&img, at(right)), right_tint(color), 40),
            "right toe of row {row}: {:?}",
            pixel_of(&img, at(right))
        );
    }
    assert!(checked >= 3, "only {checked} figures with the feet apart");
    assert_ne!(right_tint(row_color(1)), row_color(1));
    let text = svg::encode(&s.canvas);
    assert!(text.contains(">left</text>") && text.contains(">right</text>"));
    // Rows past the palette keep distinct colours.
    let colors: Vec<Rgb> = (0..40).map(row_color).collect();
    for (i, a) in colors.iter().enumerate() {
        assert!(!colors[i + 1..].contains(a), "row {i} shares its colour");
    }
}

#[test]
fn an_edit_is_drawn_as_its_clips_over_their_grey_before() {
    let (db, _) = setup();
    let mut session = Session::new();
    db.execute_each_in(
        &mut session,
        "MATCH synthetic[40:100] LIMIT 2; \
         EDIT synthetic[40:100] SET displace(\"LeftArm.Yrotation\", keys = (70: 70)) \
         REPLICATE TO $1",
        |_| {},
    )
    .unwrap();
    let rows = db.edit_rows(None).unwrap();
    assert_eq!(rows.len(), 3, "one row per clip");
    assert!(rows.iter().all(|r| r.before.is_some()));
    let options = SheetOptions {
        frames: 9,
        channels: Vec::new(),
    };
    let s = sheet(&rows, &options).unwrap();
    // The default curve is the channel the edit changed.
    assert_eq!(s.channels, vec!["LeftArm.Yrotation".to_string()]);
    let img = tiny_skia::Pixmap::decode_png(&png::encode(&s.canvas).unwrap()).unwrap();
    // Where the left hand moved by more than 8 pixels, and no bone of the after's figure
    // passes over where it was, the before's hand is grey and the after's hand is the row's
    // colour, in the same cell.
    let mut checked = 0;
    let cols = s.frames[0].len();
    for (row, r) in rows.iter().enumerate() {
        let before = r.before.as_deref().unwrap();
        let skeleton = r.motion.skeleton();
        let hand = skeleton.find_joint("LeftHand").unwrap();
        let body = MotionFeatures::compute(&r.motion.slice(r.range, "c").unwrap()).body;
        for col in 0..cols {
            let cell = (
                MARGIN + LABEL_W + col as f32 * CELL_W,
                MARGIN + row as f32 * CELL_H,
            );
            let step = col * (r.times.len() - 1) / (cols - 1);
            let bf = before.times[step].round() as usize;
            let a = expected(&r.motion, r.range, s.frames[row][col], hand, cell);
            let b = expected(&before.motion, before.range, bf, hand, cell);
            let pts = mocapdb::render::project(&r.motion, &body, s.frames[row][col], cell);
            let clear = skeleton.joints().iter().enumerate().all(|(j, joint)| {
                joint
                    .parent
                    .is_none_or(|p| segment_distance(b, pts[p], pts[j]) > 5.0)
            });
            if clear && ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt() > 8.0 {
                let (after_px, before_px) = (pixel_of(&img, a), pixel_of(&img, b));
                assert!(
                    near(after_px, row_color(row), 40),
                    "after, row {row} column {col}"
                );
                assert!(
                    near(before_px, Rgb::GREY, 30),
                    "before, row {row} column {col}: {before_px:?}"
                );
                checked += 1;
            }
        }
    }
    assert!(
        checked > 0,
        "the edit moved the hand visibly in some column"
    );
    // The plots hold grey before-curves beneath the coloured ones.
    let greys = s
        .canvas
        .shapes
        .iter()
        .filter(|sh| matches!(sh, Shape::Polyline { color, .. } if *color == Rgb::GREY))
        .count();
    assert!(greys >= s.channels.len() * rows.len());
}

#[test]
fn a_drifting_channel_is_plotted_within_one_turn() {
    use mocapdb::render::curves::{Curve, selected_channels};
    let (db, _) = setup();
    let mut m = db.load("synthetic").unwrap().unwrap();
    let sk = m.skeleton().clone();
    let c = (0..sk.channel_count())
        .find(|&c| sk.channel_name(c) == "LeftArm.Yrotation")
        .unwrap();
    // Three turns of drift over the clip, as unwrapping can leave them.
    let frames = m.frame_count();
    let curves: Vec<f32> = (0..sk.channel_count())
        .flat_map(|k| {
            let mut v = m.curve(k).to_vec();
            if k == c {
                for (f, x) in v.iter_mut().enumerate() {
                    *x += 1080.0 * f as f32 / frames as f32;
                }
            }
            v
        })
        .collect();
    m = Motion::new("drift", sk, m.frame_time(), frames, curves).unwrap();
    let row = Row {
        range: FrameRange {
            start: 0,
            end: frames,
        },
        label: Vec::new(),
        times: (0..frames).map(|t| t as f64).collect(),
        before: None,
        motion: m,
    };
    let curves = selected_channels(&row, &["LeftArm.Yrotation".into()]).unwrap();
    let Curve::Channel {
        centre: Some(centre),
        ..
    } = curves[0]
    else {
        panic!("a rotation channel is wrapped: {curves:?}");
    };
    let values = curves[0].sample(&row).unwrap();
    assert!(values.iter().all(|v| (v - centre).abs() <= 180.0));
    let s = sheet(
        &[row],
        &SheetOptions {
            frames: 3,
            channels: vec!["LeftArm.Yrotation".into()],
        },
    )
    .unwrap();
    // The wrapped curve breaks where it crosses the turn's edge instead of drawing a line
    // across the plot.
    let pieces = s
        .canvas
        .shapes
        .iter()
        .filter(|sh| matches!(sh, Shape::Polyline { .. }))
        .count();
    assert!(pieces >= 3, "{pieces} pieces for three turns");
}

#[test]
fn a_gif_plays_the_query_and_its_matches_in_step() {
    let (db, _) = setup();
    let dir = std::env::temp_dir().join(format!("mocapdb-gif-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let gif_path = dir.join("matches.gif");
    let apng_path = dir.join("matches.apng");
    let mut session = Session::new();
    let mut lines = Vec::new();
    db.execute_each_in(
        &mut session,
        &format!(
            "MATCH synthetic[40:100] LIMIT 3; RENDER $last TO '{}'; RENDER $last TO '{}'",
            gif_path.display(),
            apng_path.display()
        ),
        |o| {
            if let Output::Text(t) = o {
                lines.extend(t);
            }
        },
    )
    .unwrap();
    assert!(
        lines.iter().any(|l| l.contains("60 frame(s) of 0.033 s")),
        "{lines:?}"
    );
    let req = session
        .request(mocapdb_query::ResultSet::Last)
        .unwrap()
        .clone();
    let result = session.get(mocapdb_query::ResultSet::Last).unwrap().clone();
    let rows = db.match_rows(&req, &result).unwrap();
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options
        .read_info(std::fs::File::open(&gif_path).unwrap())
        .unwrap();
    let (w, h) = (decoder.width(), decoder.height());
    assert_eq!(
        (f32::from(w), f32::from(h)),
        (
            2.0 * MARGIN + 4.0 * GRID_CELL_W,
            2.0 * MARGIN + HEADER_H + GRID_LABEL_H + GRID_FIGURE_H
        )
    );
    let mut frames = 0;
    let mut hundredths = 0u32;
    while let Some(frame) = decoder.read_next_frame().unwrap() {
        hundredths += u32::from(frame.delay);
        let pixel = |(x, y): (f32, f32)| {
            let i = 4 * (y.round() as usize * usize::from(w) + x.round() as usize);
            (frame.buffer[i], frame.buffer[i + 1], frame.buffer[i + 2])
        };
        // Every row's pelvis, at the frame the alignment gives for this step, where the
        // documented projection puts it, in the row's colour.
        for (r, row) in rows.iter().enumerate() {
            let f = (row.times[frames].round() as usize).min(row.motion.frame_count() - 1);
            let body = MotionFeatures::compute(&row.motion.slice(row.range, "c").unwrap()).body;
            let origin = (
                MARGIN + r as f32 * GRID_CELL_W,
                MARGIN + HEADER_H + GRID_LABEL_H,
            );
            let p = mocapdb::render::sheet::project_in(
                &row.motion,
                &body,
                f,
                origin,
                (GRID_CELL_W, GRID_FIGURE_H),
            )[body.pelvis];
            assert!(
                near(pixel(p), row_color(r), 40),
                "frame {frames}, row {r}: {:?}",
                pixel(p)
            );
        }
        frames += 1;
    }
    assert_eq!(frames, 60, "one picture per query frame at 30 fps");
    assert!(
        (198..=202).contains(&hundredths),
        "two seconds: {hundredths}"
    );
    let apng = std::fs::read(&apng_path).unwrap();
    assert_eq!(&apng[..8], b"\x89PNG\r\n\x1a\n");
    assert!(apng.windows(4).any(|w| w == b"acTL"), "an animated PNG");
    std::fs::remove_dir_all(&dir).unwrap();
}
