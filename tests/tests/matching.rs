//! Distances, lower bounds and the scan plan against literal implementations of the
//! definitions (brute force).
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb::matching::distance::{Series, allowed, cost, dtw, dtw_path, euclid, lcss, row_range};
use mocapdb::matching::index::{index_top_k, index_top_k_excluding};
use mocapdb::matching::lower_bound::{QueryEnvelope, RowBands, SeriesEnvelope, lb_kim};
use mocapdb::matching::rows::ChunkedRows;
use mocapdb::matching::scan::{scan_top_k, sort_matches};
use mocapdb::matching::segment::Segments;
use mocapdb::matching::{Band, Match, Measure, Query, Spec, Target, accept, lengths, score_scale};
use mocapdb::model::motion::FrameRange;
use proptest::prelude::*;

fn series(width: usize) -> impl Strategy<Value = Series> {
    (4usize..24).prop_flat_map(move |frames| {
        prop::collection::vec(-3.0f32..3.0, frames * width).prop_map(move |d| Series::new(width, d))
    })
}

/// DTW straight from the definition: full matrix, every cell tested against the band rule.
fn dtw_literal(q: &Series, x: &Series, r: usize) -> f64 {
    let (n, l) = (q.frames(), x.frames());
    let mut acc = vec![f64::INFINITY; n * l];
    for i in 0..n {
        for j in 0..l {
            if !allowed(i, j, n, l, r) {
                continue;
            }
            let c = cost(q.row(i), x.row(j));
            let prev = if i == 0 && j == 0 {
                0.0
            } else {
                let mut b = f64::INFINITY;
                if i > 0 {
                    b = b.min(acc[(i - 1) * l + j]);
                }
                if j > 0 {
                    b = b.min(acc[i * l + j - 1]);
                }
                if i > 0 && j > 0 {
                    b = b.min(acc[(i - 1) * l + j - 1]);
                }
                b
            };
            acc[i * l + j] = c + prev;
        }
    }
    acc[n * l - 1].sqrt()
}

fn lcss_literal(q: &Series, x: &Series, r: usize, eps: f64) -> usize {
    let (n, l) = (q.frames(), x.frames());
    let mut t = vec![vec![0usize; l + 1]; n + 1];
    for i in 1..=n {
        for j in 1..=l {
            let m = allowed(i - 1, j - 1, n, l, r)
                && q.row(i - 1)
                    .iter()
                    .zip(x.row(j - 1))
                    .all(|(a, b)| (f64::from(*a) - f64::from(*b)).abs() < eps);
            t[i][j] = if m {
                t[i - 1][j - 1] + 1
            } else {
                t[i - 1][j].max(t[i][j - 1])
            };
        }
    }
    t[n][l]
}

fn close(a: f64, b: f64) -> bool {
    (a.is_infinite() && b.is_infinite()) || (a - b).abs() <= 1e-9 * a.abs().max(1.0)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(mocapdb_tests::proptest_cases(400)))]

    /// A band of any width, up to `usize::MAX` frames or 1e300 percent, is at most the full
    /// band: the arithmetic must not overflow into an empty one (issue 19, item 6).
    #[test]
    fn huge_bands_are_the_full_band(
        q in series(3),
        x in series(3),
        r in prop_oneof![Just(usize::MAX), Just(usize::MAX / 2), Just(1usize << 62), (1usize << 31)..(1usize << 40)],
        p in prop_oneof![Just(f64::MAX), Just(f64::INFINITY), Just(1e20), 1e3f64..1e300],
    ) {
        let (n, l) = (q.frames(), x.frames());
        let full = dtw_literal(&q, &x, n.max(l));
        let got = dtw(q.view(), x.view(), r, f64::INFINITY, None).unwrap();
        prop_assert!(close(got, full), "r = {}: {} vs {}", r, got, full);
        let rp = mocapdb::matching::Band::Percent(p).radius(n);
        prop_assert!(rp <= n);
        let got = dtw(q.view(), x.view(), rp, f64::INFINITY, None).unwrap();
        prop_assert!(close(got, full), "{}%: {} vs {}", p, got, full);
        for i in 0..n {
            prop_assert_eq!(row_range(i, n, l, r), Some((0, l - 1)));
        }
    }

    #[test]
    fn dtw_matches_its_definition(q in series(3), x in series(3), r in 0usize..6) {
        let want = dtw_literal(&q, &x, r);
        let got = dtw(q.view(), x.view(), r, f64::INFINITY, None).unwrap();
        prop_assert!(close(got, want), "{} vs {}", got, want);
        if let Some((d, path)) = dtw_path(q.view(), x.view(), r) {
            prop_assert!(close(d, want));
            let sum: f64 = path.iter().map(|&(i, j)| cost(q.row(i), x.row(j))).sum();
            prop_assert!(close(sum.sqrt(), want));
            prop_assert_eq!(path[0], (0, 0));
            prop_assert_eq!(*path.last().unwrap(), (q.frames() - 1, x.frames() - 1));
            for w in path.windows(2) {
                let (di, dj) = (w[1].0 - w[0].0, w[1].1 - w[0].1);
                prop_assert!(di <= 1 && dj <= 1 && di + dj >= 1);
                prop_assert!(allowed(w[1].0, w[1].1, q.frames(), x.frames(), r));
            }
        } else {
            prop_assert!(want.is_infinite());
        }
        // Early abandoning never changes a result at or below the threshold, and when it
        // gives up the distance really is above it (it may also finish and return D).
        if want.is_finite() {
            let kept = dtw(q.view(), x.view(), r, want * 1.0001 + 1e-9, None);
            prop_assert!(kept.is_some_and(|d| close(d, want)));
            match dtw(q.view(), x.view(), r, want * 0.5, None) {
                None => prop_assert!(want > 0.0),
                Some(d) => prop_assert!(close(d, want)),
            }
        }
    }

    #[test]
    fn equal_length_dtw_with_zero_band_is_euclid(q in series(2), shift in 0usize..3) {
        let x = Series::new(2, q.data.iter().map(|v| v + shift as f32 * 0.3).collect());
        let e = euclid(q.view(), x.view(), f64::INFINITY).unwrap();
        let d = dtw(q.view(), x.view(), 0, f64::INFINITY, None).unwrap();
        prop_assert!(close(e, d));
    }

    /// The scan relies on `LB * (1 - 1e-5) <= D` (bounds sum in f64, cell costs in f32).
    #[test]
    fn lower_bounds_never_exceed_the_distance(q in series(2), x in series(2), r in 0usize..5) {
        let d2 = dtw_literal(&q, &x, r).powi(2) / (1.0 - 1e-5f64).powi(2);
        prop_assert!(lb_kim(q.view(), x.view()) <= d2 + 1e-12);
        let env = QueryEnvelope::new(q.view(), x.frames(), r);
        prop_assert!(env.lb(x.view(), f64::INFINITY) <= d2 + 1e-12);
        // The candidate envelope, for windows of every length near n (n itself included).
        let n = q.frames();
        for l in n.saturating_sub(3).max(1)..=(n + 3).min(x.frames()) {
            let Some(bands) = RowBands::new(n, l, r) else { continue };
            let se = SeriesEnvelope::new(&x, bands.half);
            let mut rows = vec![0.0; n];
            for s in 0..=x.frames() - l {
                let w = Series::new(2, x.window(s, l).data.to_vec());
                let exact = dtw_literal(&q, &w, r).powi(2) / (1.0 - 1e-5f64).powi(2);
                let full = se.lb_rows_banded(q.view(), s, &bands, &mut rows);
                prop_assert!(full <= exact + 1e-12, "l {} s {}", l, s);
                // The window's own envelope: still a bound, and at least as tight.
                let local = SeriesEnvelope::of_window(w.view(), bands.half).lb_rows_banded(q.view(), 0, &bands, &mut rows);
                prop_assert!(local <= exact + 1e-12, "local l {} s {}", l, s);
                prop_assert!(local >= full - 1e-9, "local {} < full {}", local, full);
                let mut fused_rows = vec![0.0; n];
                let fused = SeriesEnvelope::window_rows(w.view(), q.view(), &bands, &mut fused_rows);
                prop_assert_eq!(fused.to_bits(), local.to_bits());
                prop_assert_eq!(&fused_rows, &rows);
            }
        }
        for eps in [0.1, 0.5, 1.5] {
            let lit = lcss_literal(&q, &x, r, eps);
            let (got, d) = lcss(q.view(), x.view(), r, eps);
            prop_assert_eq!(got, lit);
            prop_assert!((d - (1.0 - lit as f64 / q.frames().max(x.frames()) as f64)).abs() < 1e-12);
            prop_assert!(env.lcss_upper(x.view(), eps) >= lit);
        }
    }
}

/// Brute force: every candidate's exact distance, sorted, accepted greedily.
fn brute(query: &Query, targets: &[Target<'_>], spec: &Spec) -> Vec<Match> {
    let mut all = brute_all(query, targets, spec);
    sort_matches(&mut all, targets);
    accept(&all, query.series.frames(), spec.k, spec.within)
}

fn motion_series(seed: u64, frames: usize, width: usize) -> Series {
    // Smooth random curves with repeats, so there are real near-matches to find.
    let mut x = seed | 1;
    let mut next = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x % 1000) as f32 / 1000.0
    };
    let phases: Vec<(f32, f32)> = (0..width)
        .map(|_| (next() * 6.0, 0.2 + next() * 0.5))
        .collect();
    let data = (0..frames)
        .flat_map(|t| {
            phases
                .iter()
                .map(move |(p, f)| ((t as f32 * f) + p).sin())
                .collect::<Vec<_>>()
        })
        .zip(std::iter::repeat_with(next))
        .map(|(v, noise)| v + 0.3 * (noise - 0.5))
        .collect();
    Series::new(width, data)
}

fn spec_strategy() -> impl Strategy<Value = Spec> {
    let measure = prop_oneof![
        Just(Measure::Euclid),
        (0usize..4).prop_map(|r| Measure::Dtw(Band::Frames(r))),
        (0.0f64..30.0).prop_map(|p| Measure::Dtw(Band::Percent(p))),
        (0usize..3, 0.2f64..1.5).prop_map(|(r, e)| Measure::Lcss(Band::Frames(r), e)),
    ];
    (
        measure,
        1usize..6,
        prop::option::of(0.05f64..1.0),
        prop::option::of(0.0f64..40.0),
    )
        .prop_map(|(measure, k, within, stretch)| Spec {
            measure,
            k,
            within,
            stretch,
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(mocapdb_tests::proptest_cases(250)))]

    #[test]
    fn scan_equals_brute_force(
        spec in spec_strategy(),
        seeds in prop::collection::vec(any::<u64>(), 1..4),
        frames in 20usize..70,
        n in 4usize..14,
        qstart in 0usize..8,
        width in 1usize..4,
        m in 1usize..12,
        chunk in 1usize..20,
        overlap in 0usize..16,
    ) {
        let serieses: Vec<Series> = seeds.iter().enumerate().map(|(i, s)| motion_series(*s, frames + i * 7, width)).collect();
        let names: Vec<String> = (0..serieses.len()).map(|i| format!("m{}", serieses.len() - i)).collect();
        let q = Series::new(width, serieses[0].window(qstart, n).data.to_vec());
        let query = Query { series: q, weight_sum: width as f64 };
        let targets: Vec<Target<'_>> = serieses.iter().enumerate().map(|(i, s)| Target {
            name: &names[i],
            series: s.into(),
            exclude: (i == 0).then_some(FrameRange { start: qstart, end: qstart + n }),
        }).collect();
        let want = brute(&query, &targets, &spec);
        let (got, stats) = scan_top_k(&query, &targets, &spec);
        prop_assert_eq!(got.len(), want.len(), "{:?}\ngot {:?}\nwant {:?}", spec, got, want);
        for (g, w) in got.iter().zip(&want) {
            prop_assert_eq!((g.target, g.start, g.len), (w.target, w.start, w.len), "{:?}", spec);
            prop_assert!((g.distance - w.distance).abs() <= 1e-5 * w.distance.abs().max(1e-9));
        }
        prop_assert!(stats.exact <= stats.candidates + stats.abandoned);
        // The index plan, on segments of m frames: the same answer, the same candidates.
        let segs: Vec<Segments> = serieses.iter().map(|s| Segments::of_series(s, m)).collect();
        let refs: Vec<Option<&Segments>> = segs.iter().map(Some).collect();
        let (got, istats) = index_top_k(&query, &targets, &refs, &spec);
        prop_assert_eq!(got.len(), want.len(), "index m {} {:?}\ngot {:?}\nwant {:?}", m, spec, got, want);
        for (g, w) in got.iter().zip(&want) {
            prop_assert_eq!((g.target, g.start, g.len), (w.target, w.start, w.len), "index m {} {:?}", m, spec);
            prop_assert!((g.distance - w.distance).abs() <= 1e-5 * w.distance.abs().max(1e-9));
        }
        prop_assert_eq!(istats.candidates, stats.candidates);
        // The index plan on rows built chunk by chunk from column-major values (as a database
        // search reads them): bit for bit the same answer.
        let chunked: Vec<ChunkedRows> = serieses.iter().map(|s| {
            let (t, w) = (s.frames(), s.width);
            let cols: Vec<f32> = (0..w).flat_map(|c| (0..t).map(move |f| s.data[f * w + c])).collect();
            ChunkedRows::with_chunks(Box::new(cols), t, (0..w).collect::<Vec<_>>(), vec![1.0; w], chunk, overlap).unwrap()
        }).collect();
        let ctargets: Vec<Target<'_>> = targets.iter().zip(&chunked).map(|(t, c)| Target { series: c.into(), ..*t }).collect();
        let (cgot, _) = index_top_k(&query, &ctargets, &refs, &spec);
        let key = |v: &[Match]| v.iter().map(|g| (g.target, g.start, g.len, g.distance.to_bits())).collect::<Vec<_>>();
        prop_assert_eq!(key(&cgot), key(&got), "chunk {} overlap {}", chunk, overlap);
    }
}

/// A smooth random walk per column, like a joint curve.
fn walk_series(seed: u64, frames: usize, width: usize) -> Series {
    let mut x = seed | 1;
    let mut v = vec![0.0f32; width];
    let mut vel = vec![0.0f32; width];
    let mut data = Vec::with_capacity(frames * width);
    for _ in 0..frames {
        for c in 0..width {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            vel[c] = 0.95 * vel[c] + ((x % 2001) as f32 / 1000.0 - 1.0) * 0.05;
            v[c] += vel[c];
            data.push(v[c]);
        }
    }
    Series::new(width, data)
}

#[test]
fn the_scan_prunes_on_a_longer_series() {
    let long = walk_series(42, 20_000, 6);
    let q = Series::new(6, long.window(5000, 120).data.to_vec());
    let query = Query {
        series: q,
        weight_sum: 6.0,
    };
    let targets = [Target {
        name: "long",
        series: (&long).into(),
        exclude: Some(FrameRange {
            start: 5000,
            end: 5120,
        }),
    }];
    let spec = Spec {
        measure: Measure::Dtw(Band::Percent(10.0)),
        k: 5,
        ..Spec::default()
    };
    let (got, stats) = scan_top_k(&query, &targets, &spec);
    assert_eq!(got.len(), 5);
    assert!(stats.pruned() > 0.5, "{stats:?}");
}

/// CLUSTER 2 on the top 10 of a kick query over a synthetic take: the kicks form one cluster,
/// led by the best match, with its medoid flagged.
#[test]
fn cluster_separates_kicks_from_the_rest() {
    use mocapdb::matching::cluster::cluster_matches;
    use mocapdb::matching::prepare::{query, select, series};
    use mocapdb::synthetic::{self, Action};
    use mocapdb::{FeatureSpace, MotionFeatures, default_weights};
    let take = synthetic::generate(&synthetic::Config {
        seconds: 60.0,
        seed: 1,
        fps: 30.0,
        ..Default::default()
    });
    let f = MotionFeatures::compute(&take.motion);
    let m = f.get(FeatureSpace::Rotations);
    let sel = select(m, &default_weights(&take.motion, m)).unwrap();
    let kick = take
        .labels
        .iter()
        .find(|l| l.action == Action::Kick)
        .unwrap();
    let range = FrameRange {
        start: kick.start + 5,
        end: kick.start + 35,
    };
    let q = query(m, range, &sel).unwrap();
    let s = series(m, &sel).unwrap();
    let targets = [Target {
        name: "take",
        series: (&s).into(),
        exclude: Some(range),
    }];
    let spec = Spec {
        measure: Measure::Dtw(Band::Percent(10.0)),
        k: 10,
        ..Spec::default()
    };
    let (found, _) = scan_top_k(&q, &targets, &spec);
    assert_eq!(found.len(), 10);
    let is_kick = |mm: &Match| {
        take.labels.iter().any(|l| {
            l.action == Action::Kick && l.start <= mm.start && mm.start + mm.len <= l.end + 5
        })
    };
    assert!(is_kick(&found[0]), "the best match is a kick");
    let c = cluster_matches(&q, &targets, &found, spec.measure, 2);
    assert_eq!(c.cluster[0], 0);
    assert_eq!(c.medoid.iter().filter(|&&x| x).count(), 2);
    for (mm, &id) in found.iter().zip(&c.cluster) {
        assert_eq!(
            id == 0,
            is_kick(mm),
            "kicks and only kicks in cluster 0: {mm:?}"
        );
    }
}

fn literal_distance(q: &Series, w: &Series, measure: Measure, n: usize) -> f64 {
    match measure {
        Measure::Euclid => euclid(q.view(), w.view(), f64::INFINITY).unwrap(),
        Measure::Dtw(b) => dtw_literal(q, w, b.radius(n)),
        Measure::Lcss(b, eps) => {
            1.0 - lcss_literal(q, w, b.radius(n), eps) as f64 / q.frames().max(w.frames()) as f64
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(mocapdb_tests::proptest_cases(120)))]

    /// EXCLUDE (area and clip) in the scan equals the literal rules applied to brute force.
    #[test]
    fn exclusions_equal_the_literal_rules(
        spec in spec_strategy(),
        seeds in prop::collection::vec(any::<u64>(), 2..4),
        frames in 24usize..60,
        n in 4usize..10,
        p in 4usize..9,
        area_x in 0.05f64..0.6,
        clip_x in 0.05f64..0.6,
        m in 1usize..9,
    ) {
        use mocapdb::matching::exclude::{ClipExclusion, Exclusion, clip_matches};
        use mocapdb::matching::scan::scan_top_k_excluding;
        let width = 2;
        let main: Vec<Series> = seeds.iter().map(|s| motion_series(*s, frames, width)).collect();
        let arms: Vec<Series> = seeds.iter().map(|s| motion_series(s ^ 0xABCD, frames, 2)).collect();
        let names: Vec<String> = (0..main.len()).map(|i| format!("t{i}")).collect();
        let qrange = FrameRange { start: 2, end: 2 + n };
        let query = Query { series: Series::new(width, main[0].window(2, n).data.to_vec()), weight_sum: width as f64 };
        let area_q = Query { series: Series::new(2, arms[0].window(2, n).data.to_vec()), weight_sum: 2.0 };
        let neg = Query { series: Series::new(width, main[1].window(5, p).data.to_vec()), weight_sum: width as f64 };
        let targets: Vec<Target<'_>> = main.iter().enumerate().map(|(i, s)| Target { name: &names[i], series: s.into(), exclude: (i == 0).then_some(qrange) }).collect();
        let neg_targets: Vec<Target<'_>> = main.iter().enumerate().map(|(i, s)| Target { name: &names[i], series: s.into(), exclude: None }).collect();
        // The arms' MBRs: the index plan drops whole groups certainly within the threshold.
        let arm_mbrs: Vec<Segments> = arms.iter().map(|a| Segments::of_series(a, m)).collect();
        let arm_refs: Vec<Option<&Segments>> = arm_mbrs.iter().map(Some).collect();
        let arm_source = mocapdb::matching::index::SliceSegments::new(m, &arm_refs);
        let exclusions = vec![
            Exclusion::area(area_q.clone(), arms.iter().map(|a| Some(a.into())).collect(), area_x, Some(&arm_source)),
            Exclusion::Clip(ClipExclusion::new(neg.clone(), neg_targets.iter().map(|t| Some(t.series)).collect(), spec.measure, clip_x)),
        ];
        // The literal rules.
        let nscale = score_scale(spec.measure, p, neg.weight_sum);
        let bad: Vec<Vec<usize>> = main
            .iter()
            .map(|s| (0..=s.frames() - p).filter(|&v| {
                let w = Series::new(width, s.window(v, p).data.to_vec());
                literal_distance(&neg.series, &w, spec.measure, p) / nscale <= clip_x
            }).collect())
            .collect();
        let lazy: Vec<Vec<usize>> = match &exclusions[1] {
            Exclusion::Clip(c) => (0..main.len()).map(|t| c.starts(t).to_vec()).collect(),
            _ => unreachable!(),
        };
        prop_assert_eq!(&bad, &lazy, "target by target, as asked");
        prop_assert_eq!(&bad, &clip_matches(&neg, &neg_targets, spec.measure, clip_x), "all at once");
        let ascale = score_scale(spec.measure, n, 2.0);
        let dropped = |t: usize, s: usize, l: usize| {
            let w = Series::new(2, arms[t].window(s, l).data.to_vec());
            let area = literal_distance(&area_q.series, &w, spec.measure, n) / ascale <= area_x;
            let clip = bad[t].iter().any(|&v| (v + p).min(s + l).saturating_sub(v.max(s)) >= p.div_ceil(2));
            area || clip
        };
        let mut all: Vec<Match> = brute_all(&query, &targets, &spec).into_iter().filter(|m| !dropped(m.target, m.start, m.len)).collect();
        sort_matches(&mut all, &targets);
        let want = accept(&all, n, spec.k, spec.within);
        let (got, _) = scan_top_k_excluding(&query, &targets, &spec, &exclusions);
        let key = |v: &[Match]| v.iter().map(|m| (m.target, m.start, m.len)).collect::<Vec<_>>();
        prop_assert_eq!(key(&got), key(&want), "{:?}", spec);
        let segs: Vec<Segments> = main.iter().map(|s| Segments::of_series(s, m)).collect();
        let refs: Vec<Option<&Segments>> = segs.iter().map(Some).collect();
        let (got, _) = index_top_k_excluding(&query, &targets, &refs, &spec, &exclusions);
        prop_assert_eq!(key(&got), key(&want), "index m {} {:?}", m, spec);
    }
}

/// Every candidate with its literal distance (no ranking).
fn brute_all(query: &Query, targets: &[Target<'_>], spec: &Spec) -> Vec<Match> {
    let n = query.series.frames();
    let scale = score_scale(spec.measure, n, query.weight_sum);
    let mut all = Vec::new();
    for (ti, t) in targets.iter().enumerate() {
        for l in lengths(n, spec.measure, spec.stretch) {
            if l > t.series.frames() {
                continue;
            }
            for s in 0..=t.series.frames() - l {
                if t.exclude.is_some_and(|e| s < e.end && e.start < s + l) {
                    continue;
                }
                let w = Series::new(t.series.width(), t.series.window(s, l).data.to_vec());
                let d = literal_distance(&query.series, &w, spec.measure, n);
                all.push(Match {
                    target: ti,
                    start: s,
                    len: l,
                    distance: d,
                    score: d / scale,
                });
            }
        }
    }
    all
}

/// Under DTW the index plan bounds each group by DTW against its segments' boxes before
/// opening it, set down after 32 query rows while no k-th distance exists and picked up
/// again when the group is popped: on near-copies (time-warped repeats of one stretch of a
/// walk, so many groups come close) its answer is still the scan's, bit for bit, with and
/// without STRETCH, and few groups are opened.
#[test]
fn box_bounds_keep_the_index_plan_equal_to_the_scan_on_near_copies() {
    let base = walk_series(7, 900, 5);
    let copies: Vec<Series> = (0..6)
        .map(|c| {
            // Copy c runs at 0.85-1.15x speed, linearly interpolated, with its own drift.
            let speed = 0.85 + 0.06 * c as f32;
            let frames = (800.0 / speed) as usize;
            let noise = walk_series(100 + c as u64, frames, 5);
            let data = (0..frames)
                .flat_map(|f| {
                    let t = (f as f32 * speed).min(898.0);
                    let (i, a) = (t as usize, t.fract());
                    let (x0, x1) = (base.row(i), base.row(i + 1));
                    let drift = noise.row(f);
                    (0..5)
                        .map(move |k| x0[k] * (1.0 - a) + x1[k] * a + 0.02 * drift[k])
                        .collect::<Vec<f32>>()
                })
                .collect();
            Series::new(5, data)
        })
        .collect();
    let names: Vec<String> = (0..copies.len()).map(|i| format!("c{i}")).collect();
    let clips = [(200, 60), (410, 90), (50, 120)];
    for ((qstart, n), stretch) in clips.into_iter().flat_map(|c| [(c, Some(20.0)), (c, None)]) {
        let query = Query {
            series: Series::new(5, base.window(qstart, n).data.to_vec()),
            weight_sum: 5.0,
        };
        let targets: Vec<Target<'_>> = copies
            .iter()
            .zip(&names)
            .map(|(s, name)| Target {
                name,
                series: s.into(),
                exclude: None,
            })
            .collect();
        let spec = Spec {
            measure: Measure::Dtw(Band::Percent(10.0)),
            k: 8,
            stretch,
            ..Spec::default()
        };
        let (want, _) = scan_top_k(&query, &targets, &spec);
        let segs: Vec<Segments> = copies.iter().map(|s| Segments::of_series(s, 16)).collect();
        let refs: Vec<Option<&Segments>> = segs.iter().map(Some).collect();
        let (got, stats) = index_top_k(&query, &targets, &refs, &spec);
        let key = |v: &[Match]| {
            v.iter()
                .map(|g| (g.target, g.start, g.len, g.distance.to_bits()))
                .collect::<Vec<_>>()
        };
        assert_eq!(
            key(&got),
            key(&want),
            "clip [{qstart}:{}], STRETCH {stretch:?}",
            qstart + n
        );
        let groups: usize = copies.iter().map(|s| s.frames().div_ceil(16)).sum();
        assert!(
            (stats.expanded as usize) < groups / 4,
            "clip [{qstart}:{}], STRETCH {stretch:?}: {} of {groups} groups opened",
            qstart + n,
            stats.expanded
        );
    }
}
