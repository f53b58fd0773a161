//! Body-part-wise orthonormal projections of a feature space: the few dimensions the R-tree's
//! keys are made of (docs/design.md 9.10).
//!
//! A feature space has a hundred or more columns, far too many for an R-tree. A
//! [`Projection`] keeps a few *directions* per body-part group: the leading principal
//! components of the group's columns over sample frames. Directions of one group are
//! orthonormal, and groups share no column, so for any two frames `x`, `y` and query weights
//! `w`:
//!
//! ```text
//! sum_c w_c (x_c - y_c)^2  >=  sum_g wmin_g sum_{c in g} (x_c - y_c)^2
//!                          >=  sum_g wmin_g sum_{k in g} (p_k . (x - y))^2
//! ```
//!
//! where `wmin_g` is the least weight over the columns direction `k` reads (0 when one of
//! them is not weighted). A distance between projected boxes, weighted so, is therefore a
//! lower bound of the weighted distance between the boxes' frames, for every weighting: the
//! projection is fitted once per family and serves every query.

use crate::features::FeatureMatrix;

/// Principal components kept per group, by the group's name.
pub const DIRECTIONS: [(&str, usize); 6] = [
    ("left_leg", 2),
    ("right_leg", 2),
    ("left_arm", 2),
    ("right_arm", 2),
    ("torso", 1),
    ("head", 1),
];

/// Frames sampled to fit a projection, at most.
pub const SAMPLE_FRAMES: usize = 20_000;

/// Columns whose sampled variance is below this do not enter a direction: a column constant
/// in the sample (a static joint) would only carry rounding, and its weight is usually 0,
/// which would cost its whole group the bound.
const STATIC_VARIANCE: f64 = 1e-12;

/// One projected dimension: a unit vector over some columns of one group.
#[derive(Debug, Clone, PartialEq)]
pub struct Direction {
    /// Index of the group in [`DIRECTIONS`].
    pub group: u8,
    /// The columns it reads (indices into the family's columns).
    pub columns: Vec<u32>,
    /// Their coefficients, of unit Euclidean norm.
    pub coefficients: Vec<f64>,
}

/// The directions of one family, in group order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Projection {
    /// Every direction.
    pub directions: Vec<Direction>,
}

impl Projection {
    /// Fits a projection: for each group of [`DIRECTIONS`] (`groups[i]` holds its columns,
    /// velocity columns left out by the caller), the leading principal components of its
    /// non-constant columns over frames sampled evenly from `samples`. Every projection has
    /// [`DIRECTIONS`]' total of directions, in the same slots, so keys of every family share
    /// one R-tree: a group with fewer varying columns than components (or none, or missing
    /// from `groups`) fills its remaining slots with empty directions, which read nothing
    /// and bound nothing.
    pub fn fit(groups: &[Vec<usize>], samples: &[&FeatureMatrix]) -> Projection {
        let total: usize = samples.iter().map(|m| m.frame_count()).sum();
        let step = total.div_ceil(SAMPLE_FRAMES).max(1);
        let mut directions = Vec::new();
        for (gi, &(_, want)) in DIRECTIONS.iter().enumerate() {
            let first = directions.len();
            let cols = groups.get(gi).map_or(&[][..], Vec::as_slice);
            directions.extend(Projection::components(gi, cols, samples, step, want));
            while directions.len() < first + want {
                directions.push(Direction {
                    group: gi as u8,
                    columns: Vec::new(),
                    coefficients: Vec::new(),
                });
            }
        }
        Projection { directions }
    }

    /// The leading `want` principal components of the varying columns among `cols`.
    fn components(
        gi: usize,
        cols: &[usize],
        samples: &[&FeatureMatrix],
        step: usize,
        want: usize,
    ) -> Vec<Direction> {
        let mut directions = Vec::new();
        {
            if cols.is_empty() {
                return directions;
            }
            let (mean, cov) = covariance(cols, samples, step);
            let live: Vec<usize> = (0..cols.len())
                .filter(|&i| cov[i][i] > STATIC_VARIANCE * mean[i].abs().max(1.0))
                .collect();
            if live.is_empty() {
                return directions;
            }
            let sub: Vec<Vec<f64>> = live
                .iter()
                .map(|&i| live.iter().map(|&j| cov[i][j]).collect())
                .collect();
            let (values, vectors) = jacobi_eigen(sub);
            let mut order: Vec<usize> = (0..live.len()).collect();
            order.sort_by(|&a, &b| values[b].total_cmp(&values[a]));
            for &e in order.iter().take(want) {
                let coefficients: Vec<f64> = (0..live.len()).map(|a| vectors[a][e]).collect();
                let norm = coefficients.iter().map(|v| v * v).sum::<f64>().sqrt();
                if !(norm.is_finite() && norm > 0.0) {
                    continue;
                }
                directions.push(Direction {
                    group: gi as u8,
                    columns: live.iter().map(|&i| cols[i] as u32).collect(),
                    coefficients: coefficients.iter().map(|v| v / norm).collect(),
                });
            }
        }
        directions
    }

    /// Number of directions.
    pub fn dims(&self) -> usize {
        self.directions.len()
    }

    /// Every frame of column-major `values` (`frames` values per column) projected:
    /// frame-major, [`Projection::dims`] values per frame.
    pub fn project(&self, values: &[f32], frames: usize) -> Vec<f64> {
        let d = self.dims();
        let mut out = vec![0.0f64; frames * d];
        for (k, dir) in self.directions.iter().enumerate() {
            for (&c, &p) in dir.columns.iter().zip(&dir.coefficients) {
                let start = c as usize * frames;
                let Some(col) = values.get(start..start + frames) else {
                    continue;
                };
                for (t, &v) in col.iter().enumerate() {
                    out[t * d + k] += p * f64::from(v);
                }
            }
        }
        out
    }

    /// The largest column index any direction reads, plus one.
    pub fn width(&self) -> usize {
        self.directions
            .iter()
            .flat_map(|d| d.columns.iter())
            .map(|&c| c as usize + 1)
            .max()
            .unwrap_or(0)
    }

    /// The binary encoding (little-endian): direction count, then per direction its group
    /// (u8), column count (u32), the columns (u32) and coefficients (f64).
    pub fn encode(&self) -> Vec<u8> {
        let mut v = Vec::new();
        v.extend_from_slice(&(self.directions.len() as u32).to_le_bytes());
        for d in &self.directions {
            v.push(d.group);
            v.extend_from_slice(&(d.columns.len() as u32).to_le_bytes());
            for &c in &d.columns {
                v.extend_from_slice(&c.to_le_bytes());
            }
            for &p in &d.coefficients {
                v.extend_from_slice(&p.to_le_bytes());
            }
        }
        v
    }

    /// Decodes [`Projection::encode`]'s bytes, checking every count against the bytes left
    /// and every direction for a unit norm; returns the projection and the bytes it used.
    pub fn decode(bytes: &[u8]) -> Result<(Projection, usize), String> {
        let mut at = 0usize;
        let take = |at: &mut usize, n: usize| -> Result<&[u8], String> {
            let end = at.checked_add(n).filter(|&e| e <= bytes.len());
            let end = end.ok_or_else(|| format!("projection truncated at byte {at}"))?;
            let s = &bytes[*at..end];
            *at = end;
            Ok(s)
        };
        let u32_at = |at: &mut usize| -> Result<u32, String> {
            Ok(u32::from_le_bytes(
                take(at, 4)?.try_into().unwrap_or([0; 4]),
            ))
        };
        let n = u32_at(&mut at)? as usize;
        if n > 64 {
            return Err(format!("projection of {n} directions (at most 64)"));
        }
        let mut directions = Vec::with_capacity(n);
        for _ in 0..n {
            let group = take(&mut at, 1)?[0];
            let cols = u32_at(&mut at)? as usize;
            if cols.saturating_mul(12) > bytes.len() - at {
                return Err(format!(
                    "projection direction of {cols} columns runs off the end"
                ));
            }
            let columns = (0..cols)
                .map(|_| u32_at(&mut at))
                .collect::<Result<Vec<_>, _>>()?;
            let coefficients = (0..cols)
                .map(|_| {
                    Ok(f64::from_le_bytes(
                        take(&mut at, 8)?.try_into().unwrap_or([0; 8]),
                    ))
                })
                .collect::<Result<Vec<_>, String>>()?;
            let norm: f64 = coefficients.iter().map(|v| v * v).sum();
            let unit = norm.is_finite() && (norm - 1.0).abs() < 1e-9;
            if !(unit || cols == 0) {
                return Err(format!(
                    "projection direction of squared norm {norm}, not 1"
                ));
            }
            directions.push(Direction {
                group,
                columns,
                coefficients,
            });
        }
        Ok((Projection { directions }, at))
    }
}

/// Mean and covariance of columns `cols` over every `step`-th frame of `samples`.
fn covariance(
    cols: &[usize],
    samples: &[&FeatureMatrix],
    step: usize,
) -> (Vec<f64>, Vec<Vec<f64>>) {
    let k = cols.len();
    let mut sum = vec![0.0; k];
    let mut prod = vec![vec![0.0; k]; k];
    let mut count = 0.0;
    let mut x = vec![0.0; k];
    for m in samples {
        let columns: Vec<&[f32]> = cols.iter().map(|&c| m.column(c)).collect();
        for t in (0..m.frame_count()).step_by(step) {
            for (a, col) in columns.iter().enumerate() {
                x[a] = f64::from(col[t]);
            }
            for a in 0..k {
                sum[a] += x[a];
                for b in a..k {
                    prod[a][b] += x[a] * x[b];
                }
            }
            count += 1.0;
        }
    }
    let count = f64::max(count, 1.0);
    let mean: Vec<f64> = sum.iter().map(|s| s / count).collect();
    let mut cov = vec![vec![0.0; k]; k];
    for a in 0..k {
        for b in a..k {
            let c = prod[a][b] / count - mean[a] * mean[b];
            cov[a][b] = c;
            cov[b][a] = c;
        }
    }
    (mean, cov)
}

/// Eigenvalues and eigenvectors (the columns of the second matrix) of a symmetric matrix, by
/// cyclic Jacobi rotations: a few dozen columns at most here, where it converges in a few
/// sweeps to full precision and needs no linear-algebra crate.
fn jacobi_eigen(mut a: Vec<Vec<f64>>) -> (Vec<f64>, Vec<Vec<f64>>) {
    let n = a.len();
    let mut v = vec![vec![0.0; n]; n];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    let scale: f64 = (0..n)
        .map(|i| a[i][i].abs())
        .sum::<f64>()
        .max(f64::MIN_POSITIVE);
    for _sweep in 0..64 {
        let off: f64 = (0..n)
            .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
            .map(|(i, j)| a[i][j] * a[i][j])
            .sum();
        if off <= (1e-15 * scale).powi(2) {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                if a[p][q].abs() <= f64::MIN_POSITIVE {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for row in a.iter_mut() {
                    let (x, y) = (row[p], row[q]);
                    row[p] = c * x - s * y;
                    row[q] = s * x + c * y;
                }
                let (lo, hi) = a.split_at_mut(q);
                for (x, y) in lo[p].iter_mut().zip(hi[0].iter_mut()) {
                    let (xv, yv) = (*x, *y);
                    *x = c * xv - s * yv;
                    *y = s * xv + c * yv;
                }
                for row in v.iter_mut() {
                    let (x, y) = (row[p], row[q]);
                    row[p] = c * x - s * y;
                    row[q] = s * x + c * y;
                }
            }
        }
    }
    ((0..n).map(|i| a[i][i]).collect(), v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::FeatureColumn;

    fn matrix(columns: usize, frames: usize, value: impl Fn(usize, usize) -> f32) -> FeatureMatrix {
        let cols = (0..columns)
            .map(|c| FeatureColumn {
                name: format!("j{c}.r1"),
                joint: c,
                rotation: true,
                velocity: false,
            })
            .collect();
        let data = (0..columns)
            .flat_map(|c| (0..frames).map(move |t| (c, t)))
            .map(|(c, t)| value(c, t))
            .collect();
        FeatureMatrix::from_parts(crate::FeatureSpace::Rotations, cols, frames, data).unwrap()
    }

    #[test]
    fn jacobi_finds_the_spectrum_of_a_known_matrix() {
        // Eigenvalues 1, 2, 4 along a rotated basis.
        let (c, s) = (0.6f64, 0.8f64);
        let q = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
        let d = [1.0, 2.0, 4.0];
        let a: Vec<Vec<f64>> = (0..3)
            .map(|i| {
                (0..3)
                    .map(|j| (0..3).map(|k| q[i][k] * d[k] * q[j][k]).sum())
                    .collect()
            })
            .collect();
        let (mut values, vectors) = jacobi_eigen(a.clone());
        for (e, &lambda) in values.iter().enumerate() {
            for i in 0..3 {
                let av: f64 = (0..3).map(|j| a[i][j] * vectors[j][e]).sum();
                assert!((av - lambda * vectors[i][e]).abs() < 1e-12);
            }
        }
        values.sort_by(f64::total_cmp);
        assert!((values[0] - 1.0).abs() < 1e-12 && (values[2] - 4.0).abs() < 1e-12);
    }

    #[test]
    fn directions_are_orthonormal_and_skip_constant_columns() {
        // Columns 0..3 move together in two patterns; column 3 is constant.
        let m = matrix(4, 500, |c, t| {
            let (a, b) = ((t as f32 * 0.05).sin(), (t as f32 * 0.13).cos());
            match c {
                0 => a,
                1 => 0.5 * a + b,
                2 => -b,
                _ => 7.0,
            }
        });
        let p = Projection::fit(&[vec![0, 1, 2, 3]], &[&m]);
        let total: usize = DIRECTIONS.iter().map(|d| d.1).sum();
        assert_eq!(p.dims(), total, "every slot filled");
        assert!(p.directions[2..].iter().all(|d| d.columns.is_empty()));
        for d in &p.directions[..2] {
            assert!(!d.columns.contains(&3), "the constant column is left out");
            let norm: f64 = d.coefficients.iter().map(|v| v * v).sum();
            assert!((norm - 1.0).abs() < 1e-12);
        }
        let dot: f64 = p.directions[0]
            .coefficients
            .iter()
            .zip(&p.directions[1].coefficients)
            .map(|(a, b)| a * b)
            .sum();
        assert!(dot.abs() < 1e-9, "orthogonal: {dot}");
        let (back, used) = Projection::decode(&p.encode()).unwrap();
        assert_eq!((back, used), (p.clone(), p.encode().len()));
        assert!(Projection::decode(&p.encode()[..10]).is_err());
    }

    #[test]
    fn a_projected_distance_never_exceeds_the_weighted_one() {
        let m = matrix(6, 300, |c, t| {
            ((t * (c + 3)) as f32 * 0.011).sin() * (c as f32 + 1.0)
        });
        let groups = vec![vec![0, 1, 2], vec![3, 4, 5]];
        let p = Projection::fit(&groups, &[&m]);
        let proj = p.project(m.data(), 300);
        let w = [1.0, 0.25, 2.0, 1.0, 1.0, 0.5];
        for (x, y) in [(0usize, 17usize), (40, 299), (5, 6), (100, 250)] {
            let full: f64 = (0..6)
                .map(|c| {
                    let d = f64::from(m.column(c)[x] - m.column(c)[y]);
                    w[c] * d * d
                })
                .sum();
            let mut low = 0.0;
            for (k, dir) in p.directions.iter().enumerate() {
                if dir.columns.is_empty() {
                    continue;
                }
                let wmin = dir
                    .columns
                    .iter()
                    .map(|&c| w[c as usize])
                    .fold(f64::INFINITY, f64::min);
                let d = proj[x * p.dims() + k] - proj[y * p.dims() + k];
                low += wmin * d * d;
            }
            assert!(low <= full * (1.0 + 1e-12), "{low} > {full}");
        }
    }
}
