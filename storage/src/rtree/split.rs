//! The R*-tree node split (Beckmann, Kriegel, Schneider, Seeger 1990).
//!
//! Choose the axis whose candidate distributions have the smallest total margin (perimeter),
//! then, on that axis, the distribution with the least overlap between the two groups (ties:
//! least total area). Candidates: entries sorted by lower then by upper edge, split after
//! `k` entries for every `k` that leaves both groups at least [`min_fill`] entries.

use super::{Entry, Rect, min_fill};

fn prefix_mbrs(entries: &[Entry]) -> Vec<Rect> {
    let mut out = Vec::with_capacity(entries.len());
    let mut acc = entries[0].rect.clone();
    for e in entries {
        acc = acc.union(&e.rect);
        out.push(acc.clone());
    }
    out
}

fn suffix_mbrs(entries: &[Entry]) -> Vec<Rect> {
    let mut out = vec![entries[entries.len() - 1].rect.clone(); entries.len()];
    let mut acc = entries[entries.len() - 1].rect.clone();
    for (i, e) in entries.iter().enumerate().rev() {
        acc = acc.union(&e.rect);
        out[i] = acc.clone();
    }
    out
}

fn sorted(entries: &[Entry], axis: usize, by_upper: bool) -> Vec<Entry> {
    let mut v = entries.to_vec();
    v.sort_by(|a, b| {
        let (ka, kb) = if by_upper {
            (
                (a.rect.hi(axis), a.rect.lo(axis)),
                (b.rect.hi(axis), b.rect.lo(axis)),
            )
        } else {
            (
                (a.rect.lo(axis), a.rect.hi(axis)),
                (b.rect.lo(axis), b.rect.hi(axis)),
            )
        };
        ka.0.total_cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
    });
    v
}

/// Splits an overfull node's entries into two groups.
pub(crate) fn rstar_split(entries: Vec<Entry>, dims: usize) -> (Vec<Entry>, Vec<Entry>) {
    let n = entries.len();
    let m = min_fill(dims).min(n / 2).max(1);
    let ks = m..=n - m;
    let mut best_axis = 0;
    let mut best_margin = f64::INFINITY;
    for axis in 0..dims {
        let mut margin = 0.0;
        for by_upper in [false, true] {
            let s = sorted(&entries, axis, by_upper);
            let (pre, suf) = (prefix_mbrs(&s), suffix_mbrs(&s));
            for k in ks.clone() {
                margin += pre[k - 1].margin() + suf[k].margin();
            }
        }
        if margin < best_margin {
            best_margin = margin;
            best_axis = axis;
        }
    }
    let mut best: Option<(f64, f64, Vec<Entry>, usize)> = None;
    for by_upper in [false, true] {
        let s = sorted(&entries, best_axis, by_upper);
        let (pre, suf) = (prefix_mbrs(&s), suffix_mbrs(&s));
        for k in ks.clone() {
            let overlap = pre[k - 1].overlap_area(&suf[k]);
            let area = pre[k - 1].area() + suf[k].area();
            let better = best
                .as_ref()
                .is_none_or(|(o, a, _, _)| overlap < *o || (overlap == *o && area < *a));
            if better {
                best = Some((overlap, area, s.clone(), k));
            }
        }
    }
    match best {
        Some((_, _, mut s, k)) => {
            let right = s.split_off(k);
            (s, right)
        }
        None => {
            let mut s = entries;
            let right = s.split_off(n / 2);
            (s, right)
        }
    }
}
