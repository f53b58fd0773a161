//! `CLUSTER c`: k-medoids (PAM) over the returned matches.
//!
//! PAM (Kaufman and Rousseeuw): BUILD picks the point with the least total distance, then
//! repeatedly the point that lowers the total cost most. SWAP then replaces a medoid by a
//! non-medoid while that lowers the cost, taking the best swap each round, until no swap
//! does. The result is a local optimum: no single swap improves it. Every match is assigned to
//! its nearest medoid (ties: the medoid of the better-ranked match). Clusters are numbered in
//! the order of their best-ranked member, so cluster 0 holds the top match. Ties always break
//! toward lower indices, so the result is deterministic.

use super::{Match, Measure, Query, Target};
use crate::matching::distance::{dtw, euclid, lcss};

/// Cluster ids and medoid flags, aligned with the input matches.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Clusters {
    /// Cluster id of each match (0 = the cluster of the best match).
    pub cluster: Vec<usize>,
    /// True for the medoid of each cluster.
    pub medoid: Vec<bool>,
}

fn total_cost(d: &[Vec<f64>], medoids: &[usize]) -> f64 {
    (0..d.len())
        .map(|j| {
            medoids
                .iter()
                .map(|&m| d[j][m])
                .fold(f64::INFINITY, f64::min)
        })
        .sum()
}

/// PAM over a symmetric distance matrix; returns the medoid indices (in BUILD order, after
/// swaps). `c` is clamped to the number of points.
pub fn pam(d: &[Vec<f64>], c: usize) -> Vec<usize> {
    let m = d.len();
    let c = c.min(m);
    if c == 0 {
        return Vec::new();
    }
    let mut medoids: Vec<usize> = Vec::with_capacity(c);
    while medoids.len() < c {
        let mut best: Option<(f64, usize)> = None;
        for h in (0..m).filter(|h| !medoids.contains(h)) {
            let mut trial = medoids.clone();
            trial.push(h);
            let cost = total_cost(d, &trial);
            if best.is_none_or(|(b, _)| cost < b) {
                best = Some((cost, h));
            }
        }
        match best {
            Some((_, h)) => medoids.push(h),
            None => break,
        }
    }
    let mut cost = total_cost(d, &medoids);
    loop {
        let mut best: Option<(f64, usize, usize)> = None;
        for i in 0..medoids.len() {
            for h in (0..m).filter(|h| !medoids.contains(h)) {
                let mut trial = medoids.clone();
                trial[i] = h;
                let t = total_cost(d, &trial);
                if t < cost - 1e-12 * cost.abs().max(1.0) && best.is_none_or(|(b, _, _)| t < b) {
                    best = Some((t, i, h));
                }
            }
        }
        match best {
            Some((t, i, h)) => {
                medoids[i] = h;
                cost = t;
            }
            None => return medoids,
        }
    }
}

/// Assigns every point to its nearest medoid and numbers clusters by their best-ranked member.
pub fn assign(d: &[Vec<f64>], medoids: &[usize]) -> Clusters {
    let m = d.len();
    let mut sorted = medoids.to_vec();
    sorted.sort_unstable();
    let nearest: Vec<usize> = (0..m)
        .map(|j| {
            sorted
                .iter()
                .copied()
                .min_by(|&a, &b| d[j][a].total_cmp(&d[j][b]).then(a.cmp(&b)))
                .unwrap_or(0)
        })
        .collect();
    // Cluster ids in order of first appearance along the ranking.
    let mut id_of_medoid: Vec<(usize, usize)> = Vec::new();
    let cluster = nearest
        .iter()
        .map(
            |&med| match id_of_medoid.iter().find(|(mm, _)| *mm == med) {
                Some((_, id)) => *id,
                None => {
                    let id = id_of_medoid.len();
                    id_of_medoid.push((med, id));
                    id
                }
            },
        )
        .collect();
    let medoid = (0..m).map(|j| sorted.contains(&j)).collect();
    Clusters { cluster, medoid }
}

/// Pairwise distances of the matches' windows under the query's measure (the band radius is
/// the query's), then PAM with `c` clusters.
pub fn cluster_matches(
    query: &Query,
    targets: &[Target<'_>],
    matches: &[Match],
    measure: Measure,
    c: usize,
) -> Clusters {
    let n = query.series.frames();
    let m = matches.len();
    let window = |k: usize| {
        targets[matches[k].target]
            .series
            .window(matches[k].start, matches[k].len)
    };
    let mut d = vec![vec![0.0; m]; m];
    let pairs = (0..m).flat_map(|a| (a + 1..m).map(move |b| (a, b)));
    for (a, b) in pairs {
        let (wa, wb) = (window(a), window(b));
        let v = match measure {
            Measure::Euclid if wa.frames() == wb.frames() => {
                euclid(wa, wb, f64::INFINITY).unwrap_or(f64::INFINITY)
            }
            Measure::Euclid => dtw(wa, wb, 0, f64::INFINITY, None).unwrap_or(f64::INFINITY),
            Measure::Dtw(band) => {
                dtw(wa, wb, band.radius(n), f64::INFINITY, None).unwrap_or(f64::INFINITY)
            }
            Measure::Lcss(band, eps) => lcss(wa, wb, band.radius(n), eps).1,
        };
        // Windows of different lengths may admit no DTW path; keep them far apart.
        let v = if v.is_finite() {
            v
        } else {
            f64::MAX / (m as f64 + 1.0)
        };
        d[a][b] = v;
        d[b][a] = v;
    }
    assign(&d, &pam(&d, c))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(points: &[f64]) -> Vec<Vec<f64>> {
        points
            .iter()
            .map(|a| points.iter().map(|b| (a - b).abs()).collect())
            .collect()
    }

    #[test]
    fn separated_groups_are_recovered() {
        let d = line(&[0.0, 10.0, 0.2, 10.1, 20.0, 0.1, 19.8, 9.9]);
        let med = pam(&d, 3);
        let c = assign(&d, &med);
        assert_eq!(c.cluster, vec![0, 1, 0, 1, 2, 0, 2, 1]);
        assert_eq!(c.medoid.iter().filter(|&&m| m).count(), 3);
        for (k, &is_med) in c.medoid.iter().enumerate() {
            if is_med {
                // A medoid lies in its own cluster at distance 0 from itself.
                assert!(med.contains(&k));
            }
        }
    }

    #[test]
    fn no_single_swap_improves_the_result() {
        let mut x = 7u64;
        for _ in 0..50 {
            let pts: Vec<f64> = (0..12)
                .map(|_| {
                    x ^= x << 13;
                    x ^= x >> 7;
                    x ^= x << 17;
                    (x % 1000) as f64
                })
                .collect();
            let d = line(&pts);
            for c in 1..5 {
                let med = pam(&d, c);
                let cost = total_cost(&d, &med);
                for i in 0..med.len() {
                    for h in (0..pts.len()).filter(|h| !med.contains(h)) {
                        let mut t = med.clone();
                        t[i] = h;
                        assert!(total_cost(&d, &t) >= cost - 1e-9);
                    }
                }
            }
        }
    }

    #[test]
    fn edge_cases() {
        assert!(pam(&[], 3).is_empty());
        let d = line(&[1.0, 2.0]);
        assert_eq!(pam(&d, 5).len(), 2);
        let c = assign(&d, &pam(&d, 1));
        assert_eq!(c.cluster, vec![0, 0]);
    }
}
