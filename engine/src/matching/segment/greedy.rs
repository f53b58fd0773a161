//! The paper's greedy MBR split: segment boundaries of variable length, placed where the
//! curves change, for tighter MBRs than equal-length segments at the same count.
//!
//! Bottom-up: every frame starts as its own segment; the pair of neighbours whose merge
//! adds the least area is merged, until `segments` remain. A segment's area is its length
//! times the sum over columns of its value extent (`hi - lo`), the MBR's total size in
//! time x value. A heap with lazily invalidated entries makes it `O(n log n)` for `n` frames
//! (`O(n d)` memory for `d` columns).
//!
//! The index plan keeps equal-length segments: its window groups, superblocks and phase
//! blocks rely on every column sharing boundaries at multiples of `m` (docs/design.md 9.8).
//! `cargo bench -p mocapdb --bench split` measures what the greedy split would gain on the
//! real takes.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

struct Seg {
    start: usize,
    end: usize,
    lo: Vec<f32>,
    hi: Vec<f32>,
    prev: Option<usize>,
    next: Option<usize>,
    version: u32,
    alive: bool,
}

fn extent(lo: &[f32], hi: &[f32]) -> f64 {
    lo.iter().zip(hi).map(|(l, h)| f64::from(h - l)).sum()
}

fn area(s: &Seg) -> f64 {
    (s.end - s.start) as f64 * extent(&s.lo, &s.hi)
}

fn merged_area(a: &Seg, b: &Seg) -> f64 {
    let ext: f64 = (0..a.lo.len())
        .map(|c| f64::from(a.hi[c].max(b.hi[c]) - a.lo[c].min(b.lo[c])))
        .sum();
    (b.end - a.start) as f64 * ext
}

/// A merge candidate: cost, left segment, its version when pushed.
#[derive(PartialEq)]
struct Candidate(f64, usize, u32, u32);

impl Eq for Candidate {}

impl PartialOrd for Candidate {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}

impl Ord for Candidate {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        self.0
            .total_cmp(&o.0)
            .then(self.1.cmp(&o.1))
            .then(self.2.cmp(&o.2))
            .then(self.3.cmp(&o.3))
    }
}

/// Start frames of `segments` greedy segments of the columns (all of one length), the first
/// 0; fewer if the columns have fewer frames.
pub fn greedy_split(columns: &[&[f32]], segments: usize) -> Vec<usize> {
    let frames = columns.first().map_or(0, |c| c.len());
    if frames == 0 || segments == 0 {
        return Vec::new();
    }
    let mut segs: Vec<Seg> = (0..frames)
        .map(|t| {
            let v: Vec<f32> = columns.iter().map(|c| c[t]).collect();
            Seg {
                start: t,
                end: t + 1,
                lo: v.clone(),
                hi: v,
                prev: t.checked_sub(1),
                next: (t + 1 < frames).then_some(t + 1),
                version: 0,
                alive: true,
            }
        })
        .collect();
    let mut heap = BinaryHeap::new();
    let push = |heap: &mut BinaryHeap<Reverse<Candidate>>, segs: &[Seg], a: usize| {
        if let Some(b) = segs[a].next {
            let cost = merged_area(&segs[a], &segs[b]) - area(&segs[a]) - area(&segs[b]);
            heap.push(Reverse(Candidate(
                cost,
                a,
                segs[a].version,
                segs[b].version,
            )));
        }
    };
    for t in 0..frames {
        push(&mut heap, &segs, t);
    }
    let mut count = frames;
    while count > segments {
        let Some(Reverse(Candidate(_, a, va, vb))) = heap.pop() else {
            break;
        };
        let Some(b) = segs[a].next else { continue };
        if !segs[a].alive || segs[a].version != va || segs[b].version != vb {
            continue; // stale: one side changed since this entry was pushed
        }
        let (lo_b, hi_b, end_b, next_b) = {
            let s = &segs[b];
            (s.lo.clone(), s.hi.clone(), s.end, s.next)
        };
        let s = &mut segs[a];
        for c in 0..s.lo.len() {
            s.lo[c] = s.lo[c].min(lo_b[c]);
            s.hi[c] = s.hi[c].max(hi_b[c]);
        }
        s.end = end_b;
        s.next = next_b;
        s.version += 1;
        segs[b].alive = false;
        if let Some(n) = next_b {
            segs[n].prev = Some(a);
        }
        count -= 1;
        push(&mut heap, &segs, a);
        if let Some(p) = segs[a].prev {
            push(&mut heap, &segs, p);
        }
    }
    let mut out = Vec::with_capacity(count);
    let mut cur = Some(0);
    while let Some(i) = cur {
        out.push(segs[i].start);
        cur = segs[i].next;
    }
    out
}

/// The total MBR area of the columns cut at `starts` (start frames, the first 0).
pub fn split_area(columns: &[&[f32]], starts: &[usize]) -> f64 {
    let frames = columns.first().map_or(0, |c| c.len());
    let mut total = 0.0;
    for (k, &s) in starts.iter().enumerate() {
        let e = starts.get(k + 1).copied().unwrap_or(frames);
        let ext: f64 = columns
            .iter()
            .map(|c| {
                let (lo, hi) = c[s..e]
                    .iter()
                    .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| {
                        (a.min(v), b.max(v))
                    });
                f64::from(hi - lo)
            })
            .sum();
        total += (e - s) as f64 * ext;
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_steps_of_a_piecewise_constant_curve() {
        let mut a = vec![0.0f32; 10];
        a.extend(vec![5.0; 7]);
        a.extend(vec![-2.0; 13]);
        let b: Vec<f32> = a.iter().map(|v| v * 2.0).collect();
        let cols = [a.as_slice(), b.as_slice()];
        let starts = greedy_split(&cols, 3);
        assert_eq!(starts, vec![0, 10, 17]);
        assert_eq!(split_area(&cols, &starts), 0.0);
        let fixed: Vec<usize> = (0..3).map(|k| k * 10).collect();
        assert!(split_area(&cols, &fixed) > 0.0);
    }

    #[test]
    fn gives_the_count_asked_and_covers_every_frame() {
        let c: Vec<f32> = (0..200).map(|t| ((t as f32) * 0.13).sin() * 10.0).collect();
        for k in [1, 2, 7, 50, 199, 200, 500] {
            let s = greedy_split(&[c.as_slice()], k);
            assert_eq!(s.len(), k.min(200));
            assert_eq!(s[0], 0);
            assert!(s.windows(2).all(|w| w[0] < w[1]));
        }
        assert!(greedy_split(&[&[] as &[f32]], 3).is_empty());
    }

    #[test]
    fn is_tighter_than_equal_segments_on_a_smooth_curve() {
        let c: Vec<f32> = (0..320)
            .map(|t| ((t as f32) * 0.05).sin() * 30.0 + ((t as f32) * 0.31).sin())
            .collect();
        let fixed: Vec<usize> = (0..20).map(|k| k * 16).collect();
        let greedy = greedy_split(&[c.as_slice()], 20);
        assert!(split_area(&[c.as_slice()], &greedy) < split_area(&[c.as_slice()], &fixed));
    }
}
