//! Writes random weighted multichannel DTW cases with mocapdb's distances as JSON, for the
//! cross-check against tslearn and dtaidistance (`tests/python/compare_dtw.py`):
//! `cargo run -p mocapdb-tests --example dtw_cases -- OUT.json [CASES]`.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb::matching::distance::{Series, dtw};

fn main() {
    let out = std::env::args()
        .nth(1)
        .expect("usage: dtw_cases OUT.json [CASES]");
    let cases: usize = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(300);
    let mut x = 0x2545_F491_4F6C_DD1Du64;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    let mut items = Vec::with_capacity(cases);
    for _ in 0..cases {
        let n = 4 + (next() % 60) as usize;
        let width = 1 + (next() % 8) as usize;
        let r = (next() % (n as u64 / 2 + 1)) as usize;
        let w: Vec<f32> = (0..width)
            .map(|_| (next() % 300) as f32 / 100.0 + 0.01)
            .collect();
        let walk = |next: &mut dyn FnMut() -> u64| {
            let mut v = vec![0.0f32; width];
            (0..n)
                .map(|_| {
                    for c in v.iter_mut() {
                        *c += ((next() % 2001) as f32 / 1000.0 - 1.0) * 0.3;
                    }
                    v.clone()
                })
                .collect::<Vec<Vec<f32>>>()
        };
        let q = walk(&mut next);
        let y = walk(&mut next);
        let scaled = |rows: &[Vec<f32>]| {
            Series::new(
                width,
                rows.iter()
                    .flat_map(|row| row.iter().zip(&w).map(|(v, wc)| v * wc.sqrt()))
                    .collect(),
            )
        };
        let d = dtw(scaled(&q).view(), scaled(&y).view(), r, f64::INFINITY, None)
            .expect("no abandon threshold");
        items.push(serde_json::json!({ "q": q, "x": y, "w": w, "r": r, "ours": d }));
    }
    std::fs::write(&out, serde_json::to_string(&items).unwrap()).unwrap();
    println!("wrote {cases} cases to {out}");
}
