//! Rows of a sheet from the database: a search result, one clip, or an edit's before/after.

use super::sheet::Row;
use crate::database::MotionDb;
use crate::edit::replicate::{Alignment, alignment_path};
use crate::error::{Error, Result};
use crate::model::motion::{FrameRange, Motion};
use crate::search::{ClipSource, Request, SearchResult};
use std::collections::BTreeMap;

/// The key the query clip's motion goes under while paths are computed (not a motion name).
const QUERY: &str = "\0query";

fn identity(range: FrameRange) -> Vec<f64> {
    (range.start..range.end).map(|t| t as f64).collect()
}

/// `n` times spread evenly over `range` (an edit's clip on the query's time axis).
fn spread(range: FrameRange, n: usize) -> Vec<f64> {
    let last = (range.len() - 1) as f64;
    (0..n)
        .map(|i| range.start as f64 + last * i as f64 / (n.max(2) - 1) as f64)
        .collect()
}

/// For each query frame of a path, the mean match frame paired with it, plus `offset`.
fn along(path: &[(usize, usize)], n: usize, offset: usize) -> Vec<f64> {
    let mut sum = vec![0.0; n];
    let mut count = vec![0usize; n];
    for &(i, j) in path {
        sum[i] += j as f64;
        count[i] += 1;
    }
    sum.iter()
        .zip(&count)
        .enumerate()
        .map(|(i, (s, &c))| offset as f64 + if c == 0 { i as f64 } else { s / c as f64 })
        .collect()
}

fn measure_text(m: crate::matching::Measure) -> String {
    use crate::matching::{Band, Measure};
    let band = |b: Band| match b {
        Band::Frames(r) => format!("{r} frames"),
        Band::Percent(p) => format!("{p}%"),
    };
    match m {
        Measure::Euclid => "euclid".into(),
        Measure::Dtw(b) => format!("dtw {}", band(b)),
        Measure::Lcss(b, e) => format!("lcss {} eps {e}", band(b)),
    }
}

impl MotionDb {
    fn stored_motion(&self, name: &str) -> Result<Motion> {
        self.load(name)?.ok_or_else(|| Error::UnknownName {
            kind: "motion",
            name: name.to_string(),
            suggestion: None,
        })
    }

    /// The rows of a search: the query, then each match aligned to it through the DTW path
    /// of the request's space, weights and measure.
    pub fn match_rows(&self, req: &Request, result: &SearchResult) -> Result<Vec<Row>> {
        let (query, name) = match &req.clip {
            ClipSource::Stored(n) => (self.stored_motion(n)?, n.clone()),
            ClipSource::External(m) => (m.as_ref().clone(), format!("'{}'", m.name())),
        };
        let alignment = Alignment {
            space: req.space,
            weights: req.weights.clone(),
            measure: req.spec.measure,
            maps: self.skeleton_maps()?,
        };
        let mut motions = BTreeMap::new();
        motions.insert(QUERY.to_string(), query.clone());
        let mut rows = vec![Row {
            motion: query,
            range: req.range,
            label: vec![
                format!("query {name}"),
                format!("[{}:{})", req.range.start, req.range.end),
                format!("{}, {}", req.space.name(), measure_text(req.spec.measure)),
            ],
            times: identity(req.range),
            before: None,
        }];
        for (k, m) in result.matches.iter().enumerate() {
            if !motions.contains_key(&m.motion) {
                motions.insert(m.motion.clone(), self.stored_motion(&m.motion)?);
            }
            let path = alignment_path(
                &motions,
                &(QUERY.to_string(), req.range),
                &(m.motion.clone(), m.range),
                &alignment,
            )?;
            let mut label = vec![
                format!("#{} {}", k + 1, m.motion),
                format!("[{}:{})", m.range.start, m.range.end),
                format!("score {:.4}", m.score),
            ];
            if let Some((c, medoid)) = m.cluster {
                label.push(format!(
                    "cluster {c}{}",
                    if medoid { " medoid" } else { "" }
                ));
            }
            rows.push(Row {
                motion: motions[&m.motion].clone(),
                range: m.range,
                label,
                times: along(&path, req.range.len(), m.range.start),
                before: None,
            });
        }
        Ok(rows)
    }

    /// One clip.
    pub fn clip_rows(&self, name: &str, range: FrameRange) -> Result<Vec<Row>> {
        let motion = self.stored_motion(name)?;
        let range = FrameRange::new(range.start, range.end, motion.frame_count())?;
        Ok(vec![Row {
            motion,
            range,
            label: vec![name.to_string(), format!("[{}:{})", range.start, range.end)],
            times: identity(range),
            before: None,
        }])
    }

    /// An edit's clips, one row each: the clip now, over its state before the edit (from the
    /// records `UNDO` would restore) as the row's grey `before`; the newest edit if `id` is
    /// `None`.
    pub fn edit_rows(&self, id: Option<u64>) -> Result<Vec<Row>> {
        let history = self.history()?;
        let entry = match id {
            None => history.last(),
            Some(id) => history.iter().find(|e| e.id == id),
        }
        .ok_or_else(|| {
            Error::Edit(match id {
                None => "no edit to render: the history is empty".into(),
                Some(id) => format!("no edit {id} in the history (it has {})", history.len()),
            })
        })?;
        let n = entry.clips.first().map_or(0, |c| c.before.1 - c.before.0);
        let mut rows = Vec::new();
        for c in &entry.clips {
            let before = self.load_before_edit(entry.id, &c.motion)?.ok_or_else(|| {
                Error::Edit(format!("edit {} kept no copy of '{}'", entry.id, c.motion))
            })?;
            let after = self.stored_motion(&c.motion)?;
            let b = FrameRange::new(c.before.0, c.before.1, before.frame_count())?;
            let a = FrameRange::new(c.after.0, c.after.1, after.frame_count())?;
            let ghost = Row {
                motion: before,
                range: b,
                label: Vec::new(),
                times: spread(b, n),
                before: None,
            };
            rows.push(Row {
                motion: after,
                range: a,
                label: vec![
                    format!("{} edit {}", c.motion, entry.id),
                    if (a.start, a.end) == (b.start, b.end) {
                        format!("[{}:{})", a.start, a.end)
                    } else {
                        format!("[{}:{}) was [{}:{})", a.start, a.end, b.start, b.end)
                    },
                    format!("strength {:.2}", c.strength),
                ],
                times: spread(a, n),
                before: Some(Box::new(ghost)),
            });
        }
        Ok(rows)
    }
}
