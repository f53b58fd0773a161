//! The bodies of the cargo-fuzz targets (`fuzz/fuzz_targets/*.rs` call these), so that stable
//! builds can replay them too: `tests/tests/fuzz_replay.rs` runs each over the committed seed
//! corpus and deterministic mutations of it in every `cargo test`. Each function panics when
//! the property it checks fails; any other outcome (an `Err` on bad input) is fine.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use mocapdb::formats::{BvhOptions, parse_amc, parse_asf, parse_bvh, to_bvh_string};
use mocapdb::matching::distance::Series;
use mocapdb::matching::index::index_top_k;
use mocapdb::matching::scan::scan_top_k;
use mocapdb::matching::segment::Segments;
use mocapdb::matching::{Band, Measure, Query, Spec, Target};
use mocapdb::model::motion::FrameRange;
use mocapdb_storage::{Database, MemBackend, Query as RQuery, Rect, check};

/// The BVH reader never panics; what it accepts survives a write and a re-read.
pub fn bvh(data: &[u8]) {
    let strict = parse_bvh(data, "fuzz", "fuzz.bvh", BvhOptions::default());
    let _ = parse_bvh(
        data,
        "fuzz",
        "fuzz.bvh",
        BvhOptions {
            lenient_frame_count: true,
        },
    );
    if let Ok(b) = strict {
        let text = to_bvh_string(&b.motion);
        let again = parse_bvh(text.as_bytes(), "fuzz", "re", BvhOptions::default())
            .expect("an accepted file re-reads after writing");
        assert_eq!(again.motion.skeleton(), b.motion.skeleton());
        assert_eq!(again.motion.frame_count(), b.motion.frame_count());
    }
}

const ASF: &str = ":units\n angle deg\n:root\n order TX TY TZ RX RY RZ\n axis XYZ\n:bonedata\n begin\n name a\n direction 0 1 0\n length 1\n axis 0 0 30 XYZ\n dof rx rz\n end\n begin\n name b\n direction 1 0 0\n length 2\n axis 0 0 0 XYZ\n dof ry\n end\n:hierarchy\n begin\n root a\n a b\n end\n";

/// The ASF and AMC readers never panic. The input splits at its first NUL byte into an ASF
/// and an AMC part; an invalid ASF part is replaced by a fixed small skeleton so the AMC
/// reader still runs.
pub fn amc(data: &[u8]) {
    let (asf_part, amc_part) = match data.iter().position(|&b| b == 0) {
        Some(i) => (&data[..i], &data[i + 1..]),
        None => (data, data),
    };
    let asf = parse_asf(asf_part, "fuzz.asf").or_else(|_| parse_asf(ASF.as_bytes(), "fixed.asf"));
    if let Ok(asf) = asf {
        let _ = parse_amc(amc_part, &asf, 120.0, "fuzz", "fuzz.amc");
    }
}

/// Arbitrary bytes opened as a database: open, read everything reachable, run the checker,
/// write on top. Every outcome is an `Ok` or an `Err`, never a panic.
pub fn db_open(data: &[u8]) {
    let _ = check(&MemBackend::from_bytes(data)).is_clean();
    let Ok(db) = Database::open_with(Box::new(MemBackend::from_bytes(data)), false) else {
        return;
    };
    let r = db.begin_read();
    if let Ok(all) = Rect::new(-1e30, 1e30, -1e30, 1e30) {
        let _ = r.rtree_search(&all, RQuery::Overlaps);
        if let Ok(it) = r.rtree_best_first(
            |r| Some(f64::from(r.lo(0))),
            |r, _| Some(f64::from(r.lo(0))),
        ) {
            for x in it.take(10_000) {
                if x.is_err() {
                    break;
                }
            }
        }
    }
    if let Ok(names) = r.record_names() {
        for n in names.iter().take(1000) {
            if let Ok(Some(rec)) = r.get_record(n) {
                for b in rec.blobs.iter().take(100) {
                    let _ = r.blob(*b);
                }
            }
        }
    }
    drop(r);
    if let Ok(mut w) = db.begin_write() {
        if let Ok(rect) = Rect::new(0.0, 1.0, 0.0, 1.0) {
            let _ = w.rtree_insert(rect, [0; 16]);
        }
        let _ = w.commit();
    }
}

/// A motion record's bytes decode (binary or JSON) to an error or to a document, never a
/// panic; a document printed as JSON reads back as the same document.
pub fn record(data: &[u8]) {
    let Ok(doc) = mocapdb::database::record_json("fuzz", data) else {
        return;
    };
    let again = mocapdb::database::record_json("fuzz", doc.to_string().as_bytes()).unwrap();
    assert_eq!(
        doc, again,
        "a decoded record prints as JSON that reads back the same"
    );
}

/// The query parser never panics, its errors point inside the text, and whatever it accepts
/// prints as text that parses back to the same statements.
pub fn query(data: &[u8]) {
    let Ok(src) = std::str::from_utf8(data) else {
        return;
    };
    match mocapdb_query::parse_script(src) {
        Ok(statements) => {
            for s in statements {
                let text = s.to_string();
                let back = mocapdb_query::parse_statement(&text).unwrap_or_else(|e| {
                    panic!("printed form does not parse:\n{}", e.render(&text))
                });
                assert_eq!(back, s, "{text}");
            }
        }
        Err(e) => {
            assert!(e.span.start <= src.len() && e.span.end <= src.len());
            let _ = e.render(src);
        }
    }
}

/// The index plan answers exactly what the scan plan does, on a small database of series
/// decoded from the bytes (running sums, so windows resemble each other) and a query shape
/// (measure, band, stretch, k, WITHIN, segment length) from the first 8 bytes.
pub fn differential(data: &[u8]) {
    if data.len() < 12 {
        return;
    }
    let (head, body) = data.split_at(8);
    let width = 1 + usize::from(head[0] % 3);
    let targets = 1 + usize::from(head[1] % 3);
    let n = 4 + usize::from(head[2] % 10);
    let m = 1 + usize::from(head[3] % 12);
    let measure = match head[4] % 4 {
        0 => Measure::Euclid,
        1 => Measure::Dtw(Band::Frames(usize::from(head[5] % 4))),
        2 => Measure::Dtw(Band::Percent(f64::from(head[5] % 40))),
        _ => Measure::Lcss(
            Band::Frames(usize::from(head[5] % 3)),
            0.1 + f64::from(head[5]) / 100.0,
        ),
    };
    let spec = Spec {
        measure,
        k: 1 + usize::from(head[6] % 5),
        within: (head[7] & 1 == 1).then(|| f64::from(head[7]) / 200.0),
        stretch: (head[7] & 2 == 2).then(|| f64::from(head[6] % 40)),
    };
    let per = body.len() / targets;
    let series: Vec<Series> = (0..targets)
        .map(|t| {
            let bytes = &body[t * per..(t + 1) * per];
            let frames = bytes.len() / width;
            let mut acc = vec![0.0f32; width];
            let mut out = Vec::with_capacity(frames * width);
            for f in 0..frames {
                for (c, a) in acc.iter_mut().enumerate() {
                    *a += (f32::from(bytes[f * width + c]) - 127.5) / 64.0;
                    out.push(*a);
                }
            }
            Series::new(width, out)
        })
        .collect();
    if series[0].frames() < n + 1 {
        return;
    }
    let q = Query {
        series: Series::new(width, series[0].window(1, n).data.to_vec()),
        weight_sum: width as f64,
    };
    let names: Vec<String> = (0..targets).map(|i| format!("t{i}")).collect();
    let ts: Vec<Target<'_>> = series
        .iter()
        .enumerate()
        .map(|(i, s)| Target {
            name: &names[i],
            series: s.into(),
            exclude: (i == 0).then_some(FrameRange {
                start: 1,
                end: 1 + n,
            }),
        })
        .collect();
    let segs: Vec<Segments> = series.iter().map(|s| Segments::of_series(s, m)).collect();
    let refs: Vec<Option<&Segments>> = segs.iter().map(Some).collect();
    let (want, ws) = scan_top_k(&q, &ts, &spec);
    let (got, gs) = index_top_k(&q, &ts, &refs, &spec);
    assert_eq!(ws.candidates, gs.candidates);
    assert_eq!(got.len(), want.len(), "{spec:?} m {m}\n{got:?}\n{want:?}");
    for (g, w) in got.iter().zip(&want) {
        assert_eq!(
            (g.target, g.start, g.len),
            (w.target, w.start, w.len),
            "{spec:?} m {m}"
        );
        assert!((g.distance - w.distance).abs() <= 1e-5 * w.distance.abs().max(1e-9));
    }
}

/// The FBX reader (ufbx, C) never panics or crashes, and whatever it accepts is a valid
/// motion that survives a GLB write and re-read with its frame counts.
pub fn fbx(data: &[u8]) {
    if let Ok(motions) = mocapdb::formats::fbx::parse_fbx(data, "fuzz", None) {
        round_trip_glb(&motions);
    }
}

/// The glTF/GLB reader never panics; what it accepts survives a GLB write and re-read.
pub fn gltf(data: &[u8]) {
    if let Ok(motions) = mocapdb::formats::gltf::parse_gltf(data, "fuzz", None, None) {
        round_trip_glb(&motions);
    }
}

fn round_trip_glb(motions: &[mocapdb::Motion]) {
    // One GLB holds one skeleton: the takes of each skeleton (a glTF file may hold several
    // skins) go to their own file.
    let mut groups: Vec<Vec<mocapdb::Motion>> = Vec::new();
    for m in motions {
        match groups.iter_mut().find(|g| g[0].skeleton() == m.skeleton()) {
            Some(g) => g.push(m.clone()),
            None => groups.push(vec![m.clone()]),
        }
    }
    for group in groups {
        let glb = mocapdb::formats::to_glb(&group).expect("an accepted file's takes export");
        let again = mocapdb::formats::gltf::parse_gltf(&glb, "re", None, None)
            .expect("a GLB written by mocapdb reads back");
        assert_eq!(again.len(), group.len());
        for (a, b) in group.iter().zip(&again) {
            assert_eq!(a.frame_count(), b.frame_count());
            assert_eq!(a.skeleton().channel_count(), b.skeleton().channel_count());
        }
    }
}
