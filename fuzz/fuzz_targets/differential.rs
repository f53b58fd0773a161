//! The index plan answers exactly what the scan plan does: a small random database of series,
//! a random query clip, measure, band, stretch, k and WITHIN, and random segment length.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mocapdb::distance::Series;
use mocapdb::matching::index::index_top_k;
use mocapdb::matching::scan::scan_top_k;
use mocapdb::matching::{Band, Measure, Query, Spec, Target};
use mocapdb::motion::FrameRange;
use mocapdb::segment::Segments;

fuzz_target!(|data: &[u8]| {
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
        _ => Measure::Lcss(Band::Frames(usize::from(head[5] % 3)), 0.1 + f64::from(head[5]) / 100.0),
    };
    let spec = Spec {
        measure,
        k: 1 + usize::from(head[6] % 5),
        within: (head[7] & 1 == 1).then(|| f64::from(head[7]) / 200.0),
        stretch: (head[7] & 2 == 2).then(|| f64::from(head[6] % 40)),
    };
    // Smoothish curves from the bytes: a running sum, so windows resemble each other.
    let per = body.len() / targets;
    let series: Vec<Series> = (0..targets)
        .map(|t| {
            let bytes = &body[t * per..(t + 1) * per];
            let frames = bytes.len() / width;
            let mut acc = vec![0.0f32; width];
            let mut out = Vec::with_capacity(frames * width);
            for f in 0..frames {
                for c in 0..width {
                    acc[c] += (f32::from(bytes[f * width + c]) - 127.5) / 64.0;
                    out.push(acc[c]);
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
            series: s,
            exclude: (i == 0).then_some(FrameRange { start: 1, end: 1 + n }),
        })
        .collect();
    let segs: Vec<Segments> = series.iter().map(|s| Segments::of_series(s, m)).collect();
    let refs: Vec<Option<&Segments>> = segs.iter().map(Some).collect();
    let (want, ws) = scan_top_k(&q, &ts, &spec);
    let (got, gs) = index_top_k(&q, &ts, &refs, &spec);
    assert_eq!(ws.candidates, gs.candidates);
    assert_eq!(got.len(), want.len(), "{spec:?} m {m}\n{got:?}\n{want:?}");
    for (g, w) in got.iter().zip(&want) {
        assert_eq!((g.target, g.start, g.len), (w.target, w.start, w.len), "{spec:?} m {m}");
        assert!((g.distance - w.distance).abs() <= 1e-5 * w.distance.abs().max(1e-9));
    }
});
