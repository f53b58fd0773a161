//! From motions to searchable series: weight resolution and column selection.
//!
//! `WEIGHTS (group = v, glob = v, ...)` applies its entries in order on top of the default
//! weights (later entries win); `WEIGHTS ONLY (...)` starts from all zeros. An entry names:
//!
//! - a body-part group (`legs`, `left_arm`, ...): every column of its joints; in `angles`
//!   only their rotation channels;
//! - a pattern with a `.` (`"LeftArm.Z*"`, `"*.vel"`): exactly the columns whose names match;
//! - any other pattern (`"LeftHand*"`): every column of the joints whose names match, as for a
//!   group.
//!
//! The query keeps its columns with `w > 0`, each scaled by `sqrt(w)`. A target must have
//! every one of those columns (matched by name), or it is skipped.

use super::Query;
use crate::error::{Error, Result};
use crate::features::body_parts::{BodyParts, GROUP_NAMES, nearest};
use crate::features::{FeatureMatrix, FeatureSpace, default_weights};
use crate::matching::distance::Series;
use crate::model::glob;
use crate::model::motion::{FrameRange, Motion, interleave};

/// A `WEIGHTS` clause.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct WeightSpec {
    /// `WEIGHTS ONLY`: start from zeros instead of the defaults.
    pub only: bool,
    /// Entries in order.
    pub entries: Vec<(String, f32)>,
}

/// Per-column weights of `matrix` (a feature matrix of `motion`) under `spec`.
pub fn resolve_weights(
    motion: &Motion,
    matrix: &FeatureMatrix,
    spec: &WeightSpec,
) -> Result<Vec<f32>> {
    let mut w = if spec.only {
        vec![0.0; matrix.columns().len()]
    } else {
        default_weights(motion, matrix)
    };
    let skeleton = motion.skeleton();
    let parts = BodyParts::resolve(skeleton);
    for (pattern, value) in &spec.entries {
        if !(value.is_finite() && *value >= 0.0) {
            return Err(Error::Request(format!(
                "weight of '{pattern}' must be a finite number >= 0, got {value}"
            )));
        }
        let joint_cols = |joints: &[usize]| -> Vec<usize> {
            matrix
                .columns()
                .iter()
                .enumerate()
                .filter(|(_, c)| {
                    joints.contains(&c.joint)
                        && !c.velocity
                        && (matrix.space() != FeatureSpace::Angles || c.rotation)
                })
                .map(|(i, _)| i)
                .collect()
        };
        let body = matrix.space() == FeatureSpace::Body;
        let canonical_cols = |pattern: &str| -> Vec<usize> {
            matrix
                .columns()
                .iter()
                .enumerate()
                .filter(|(_, c)| {
                    !c.velocity
                        && c.name
                            .split('.')
                            .next()
                            .is_some_and(|j| glob::matches(pattern, j))
                })
                .map(|(i, _)| i)
                .collect()
        };
        let cols: Vec<usize> = if body && parts.group(pattern).is_some() {
            crate::features::body_space::group_columns(matrix, pattern)
        } else if body && !pattern.contains('.') && !canonical_cols(pattern).is_empty() {
            canonical_cols(pattern)
        } else if let Some(g) = parts.group(pattern) {
            joint_cols(g)
        } else if pattern.contains('.') {
            matrix
                .columns()
                .iter()
                .enumerate()
                .filter(|(_, c)| glob::matches(pattern, &c.name))
                .map(|(i, _)| i)
                .collect()
        } else {
            let joints: Vec<usize> = (0..skeleton.joint_count())
                .filter(|&j| glob::matches(pattern, &skeleton.joint(j).name))
                .collect();
            joint_cols(&joints)
        };
        if cols.is_empty() {
            let candidates = GROUP_NAMES
                .iter()
                .map(|s| s.to_string())
                .chain(skeleton.joints().iter().map(|j| j.name.clone()))
                .chain(matrix.columns().iter().map(|c| c.name.clone()));
            return Err(Error::UnknownName {
                kind: "group, joint or column",
                name: pattern.clone(),
                suggestion: nearest(pattern, candidates),
            });
        }
        for c in cols {
            w[c] = *value;
        }
    }
    Ok(w)
}

/// The columns a query compares: names and `sqrt(w)` scales of the columns with `w > 0`.
#[derive(Debug, Clone, PartialEq)]
pub struct Selection {
    /// Column names, in query order.
    pub names: Vec<String>,
    /// `sqrt(w)` per selected column.
    pub scales: Vec<f32>,
    /// `sum_c w_c`.
    pub weight_sum: f64,
}

/// Selects the weighted columns of `matrix`.
pub fn select(matrix: &FeatureMatrix, weights: &[f32]) -> Result<Selection> {
    let mut names = Vec::new();
    let mut scales = Vec::new();
    let mut sum = 0.0;
    for (c, &w) in weights.iter().enumerate() {
        if w > 0.0 {
            names.push(matrix.columns()[c].name.clone());
            scales.push(w.sqrt());
            sum += f64::from(w);
        }
    }
    if names.is_empty() {
        return Err(Error::Request(
            "every weight is 0: nothing to compare".into(),
        ));
    }
    Ok(Selection {
        names,
        scales,
        weight_sum: sum,
    })
}

/// The column of `matrix` each selected name is, in selection order, or `None` if `matrix`
/// lacks one.
pub fn columns(matrix: &FeatureMatrix, sel: &Selection) -> Option<Vec<usize>> {
    sel.names.iter().map(|n| matrix.find(n)).collect()
}

/// The scaled, frame-major series of the selected columns of `matrix`, or `None` if one of them
/// is missing.
pub fn series(matrix: &FeatureMatrix, sel: &Selection) -> Option<Series> {
    let cols = columns(matrix, sel)?;
    Some(weighted_series(
        matrix.frame_count(),
        &cols,
        &sel.scales,
        |c| matrix.column(c),
    ))
}

/// The frame-major series of columns `cols` (each `frames` long, as `column` gives them),
/// column `k` multiplied by `scales[k]`.
pub(crate) fn weighted_series<'a>(
    frames: usize,
    cols: &[usize],
    scales: &[f32],
    column: impl Fn(usize) -> &'a [f32],
) -> Series {
    let columns: Vec<(&[f32], f32)> = cols
        .iter()
        .zip(scales)
        .map(|(&c, &s)| (column(c), s))
        .collect();
    Series::new(cols.len(), interleave(frames, &columns))
}

/// The query for frames `range` of `matrix` under `sel`; at least 4 frames.
pub fn query(matrix: &FeatureMatrix, range: FrameRange, sel: &Selection) -> Result<Query> {
    let range = FrameRange::new(range.start, range.end, matrix.frame_count())?;
    if range.len() < 4 {
        return Err(Error::Request(format!(
            "a query needs at least 4 frames, [{}:{}) has {}",
            range.start,
            range.end,
            range.len()
        )));
    }
    let full = series(matrix, sel)
        .ok_or_else(|| Error::Request("the query lacks its own columns".into()))?;
    Ok(Query {
        series: Series::new(
            full.width,
            full.window(range.start, range.len()).data.to_vec(),
        ),
        weight_sum: sel.weight_sum,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::MotionFeatures;
    use crate::synthetic;

    fn take() -> Motion {
        synthetic::generate(&synthetic::Config {
            seconds: 3.0,
            fps: 30.0,
            ..Default::default()
        })
        .motion
    }

    #[test]
    fn entries_apply_in_order_on_top_of_defaults() {
        let m = take();
        let f = MotionFeatures::compute(&m);
        let a = &f.angles;
        let spec = WeightSpec {
            only: false,
            entries: vec![("arms".into(), 0.0), ("LeftHand*".into(), 2.0)],
        };
        let w = resolve_weights(&m, a, &spec).unwrap();
        let col = |n: &str| w[a.find(n).unwrap()];
        assert_eq!(col("LeftArm.Zrotation"), 0.0);
        assert_eq!(col("LeftHand.Zrotation"), 2.0);
        assert_eq!(col("LeftLeg.Xrotation"), 1.0);
        assert_eq!(col("Hips.Xposition"), 0.0, "root stays off");
        let only = WeightSpec {
            only: true,
            entries: vec![("legs".into(), 1.0), ("LeftLeg.X*".into(), 3.0)],
        };
        let w = resolve_weights(&m, a, &only).unwrap();
        assert_eq!(w[a.find("LeftArm.Zrotation").unwrap()], 0.0);
        assert_eq!(w[a.find("LeftLeg.Xrotation").unwrap()], 3.0);
        assert_eq!(w[a.find("LeftLeg.Zrotation").unwrap()], 1.0);
        let sel = select(a, &w).unwrap();
        assert!(sel.names.iter().all(|n| n.contains("Leg")
            || n.contains("Foot")
            || n.contains("Toe")
            || n.contains("Hip")));
    }

    #[test]
    fn velocity_columns_are_selectable_and_unknown_names_suggest() {
        let m = take();
        let f = MotionFeatures::compute(&m)
            .rotations
            .with_velocities(m.frame_time());
        let w = resolve_weights(
            &m,
            &f,
            &WeightSpec {
                only: true,
                entries: vec![("LeftLeg.r1.vel".into(), 1.0)],
            },
        )
        .unwrap();
        assert_eq!(w.iter().filter(|&&x| x > 0.0).count(), 1);
        let e = resolve_weights(
            &m,
            &f,
            &WeightSpec {
                only: false,
                entries: vec![("lges".into(), 1.0)],
            },
        )
        .unwrap_err();
        assert!(e.to_string().contains("did you mean 'legs'"), "{e}");
        assert!(
            resolve_weights(
                &m,
                &f,
                &WeightSpec {
                    only: false,
                    entries: vec![("legs".into(), -1.0)]
                }
            )
            .is_err()
        );
    }

    #[test]
    fn targets_missing_a_column_are_skipped() {
        let m = take();
        let f = MotionFeatures::compute(&m);
        let w = default_weights(&m, &f.rotations);
        let sel = select(&f.rotations, &w).unwrap();
        assert!(series(&f.rotations, &sel).is_some());
        let mut other = sel.clone();
        other.names.push("NoSuchJoint.r1".into());
        other.scales.push(1.0);
        assert!(series(&f.rotations, &other).is_none());
        let q = query(&f.rotations, FrameRange { start: 10, end: 40 }, &sel).unwrap();
        assert_eq!(q.series.frames(), 30);
        assert!(query(&f.rotations, FrameRange { start: 10, end: 12 }, &sel).is_err());
    }
}
