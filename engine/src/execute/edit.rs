//! `EDIT`, `HISTORY` and `UNDO`: the statements turned into an [`EditRequest`] and run.

use super::{Output, Session, at};
use crate::database::MotionDb;
use crate::database::history::{EditRequest, HistoryEntry};
use crate::edit::replicate::{Alignment, Target, strengths};
use crate::edit::{Op, Step, Weight};
use crate::error::{Error, Result};
use crate::model::motion::Motion;
use crate::search::ClipSource;
use mocapdb_query as q;

impl MotionDb {
    pub(super) fn edit_statement(&self, session: &Session, e: &q::Edit) -> Result<Output> {
        let (source, range) = self.clip(session, &e.clip)?;
        let ClipSource::Stored(motion) = source else {
            return Err(at(
                &e.clip.span,
                Error::Edit("EDIT changes stored motions: IMPORT the file first".into()),
            ));
        };
        let steps = e
            .ops
            .iter()
            .map(|op| self.step(session, op))
            .collect::<Result<Vec<_>>>()?;
        let (targets, alignment) = match &e.replicate {
            None if e.by_similarity => {
                return Err(Error::Edit(
                    "STRENGTH BY SIMILARITY scales the edit per match: it needs REPLICATE TO"
                        .into(),
                ));
            }
            None => (
                Vec::new(),
                Alignment {
                    space: crate::FeatureSpace::Rotations,
                    weights: Default::default(),
                    measure: Default::default(),
                    maps: Default::default(),
                },
            ),
            Some(r) => self.targets(session, r, e.by_similarity)?,
        };
        let entry = self.edit(&EditRequest {
            motion,
            range,
            steps,
            targets,
            alignment,
            statement: q::Statement::Edit(e.clone()).to_string(),
        })?;
        Ok(Output::Text(summary(&entry)))
    }

    /// The matches of `REPLICATE TO`, their strengths, and the result set's alignment.
    fn targets(
        &self,
        session: &Session,
        r: &q::Replicate,
        by_similarity: bool,
    ) -> Result<(Vec<Target>, Alignment)> {
        let result = session.get(r.set).map_err(|e| at(&r.span, e))?;
        let req = session.request(r.set).map_err(|e| at(&r.span, e))?;
        // 1-based match numbers; a tree built by hand may hold 0, which matches nothing.
        let picks: Vec<u64> = match &r.picks {
            None => (1..=result.matches.len() as u64).collect(),
            Some(p) => p.clone(),
        };
        let mut chosen = Vec::new();
        for (n, &k) in picks.iter().enumerate() {
            let m = (k as usize)
                .checked_sub(1)
                .and_then(|i| result.matches.get(i))
                .ok_or_else(|| {
                    at(
                        &r.span,
                        Error::Edit(format!(
                            "result set {} has {} match(es), not {k}",
                            r.set,
                            result.matches.len()
                        )),
                    )
                })?;
            if picks[..n].contains(&k) {
                return Err(at(
                    &r.span,
                    Error::Edit(format!("match {k} is picked twice")),
                ));
            }
            chosen.push(m);
        }
        let scores: Vec<f64> = chosen.iter().map(|m| m.score).collect();
        let s = if by_similarity {
            strengths(&scores, req.spec.within)
        } else {
            vec![1.0; scores.len()]
        };
        let targets = chosen
            .iter()
            .zip(s)
            .map(|(m, strength)| Target {
                motion: m.motion.clone(),
                range: m.range,
                strength,
            })
            .collect();
        let alignment = Alignment {
            space: req.space,
            weights: req.weights.clone(),
            measure: req.spec.measure,
            maps: self.skeleton_maps()?,
        };
        Ok((targets, alignment))
    }

    /// One operation of the statement as an engine [`Step`].
    fn step(&self, session: &Session, op: &q::EditOp) -> Result<Step> {
        let op_kind = match &op.kind {
            q::OpKind::Smooth(s) => Op::Smooth(*s),
            q::OpKind::Median(w) => Op::Median(*w as usize),
            q::OpKind::Average(w) => Op::Average(*w as usize),
            q::OpKind::LowPass(hz) => Op::LowPass(*hz),
            q::OpKind::Gain(g) => Op::Gain(*g),
            q::OpKind::Cubic(a) => Op::Cubic(*a),
            q::OpKind::Curve(k) => Op::Curve(k.clone()),
            q::OpKind::Displace(k) => Op::Displace(k.clone()),
            q::OpKind::TimeScale(s) => Op::TimeScale(*s),
            q::OpKind::TimeKeys(k) => Op::TimeKeys(k.clone()),
            q::OpKind::Blend { clip, weight } => Op::Blend {
                clip: Box::new(self.clip_frames(session, clip)?),
                weight: match weight {
                    None => Weight::Constant(1.0),
                    Some(q::BlendWeight::Constant(w)) => Weight::Constant(*w),
                    Some(q::BlendWeight::Keys(k)) => Weight::Keys(k.clone()),
                },
            },
            q::OpKind::Effort { bands, timing } => Op::Effort {
                bands: bands.clone(),
                timing: timing.unwrap_or(1.0),
            },
            q::OpKind::Exaggerate(a) => Op::Exaggerate(*a),
        };
        Ok(Step {
            op: op_kind,
            targets: op.targets.iter().map(|t| t.text.clone()).collect(),
        })
    }

    /// A clip's frames as a motion of their own.
    fn clip_frames(&self, session: &Session, clip: &q::Clip) -> Result<Motion> {
        let (source, range) = self.clip(session, clip)?;
        let motion = match source {
            ClipSource::Stored(name) => self.load(&name)?.ok_or_else(|| {
                at(
                    &clip.span,
                    Error::UnknownName {
                        kind: "motion",
                        name,
                        suggestion: None,
                    },
                )
            })?,
            ClipSource::External(m) => *m,
        };
        let name = motion.name().to_string();
        motion.slice(range, name).map_err(|e| at(&clip.span, e))
    }

    pub(super) fn history_statement(&self) -> Result<Output> {
        let h = self.history()?;
        if h.is_empty() {
            return Ok(Output::Text(vec!["no edits to undo".into()]));
        }
        let mut lines = Vec::new();
        for e in &h {
            lines.push(format!("edit {}: {}", e.id, e.statement));
            lines.push(format!("  {}", clips_text(e)));
        }
        Ok(Output::Text(lines))
    }

    pub(super) fn undo_statement(&self) -> Result<Output> {
        Ok(Output::Text(match self.undo()? {
            None => vec!["nothing to undo".into()],
            Some(e) => vec![
                format!("undid edit {}: {}", e.id, e.statement),
                format!(
                    "  restored {}",
                    e.motions
                        .iter()
                        .map(|m| m.0.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ],
        }))
    }
}

fn clips_text(e: &HistoryEntry) -> String {
    e.clips
        .iter()
        .map(|c| {
            let mut s = format!("{}[{}:{}]", c.motion, c.before.0, c.before.1);
            if c.after != c.before {
                s += &format!(" -> [{}:{}]", c.after.0, c.after.1);
            }
            if c.strength != 1.0 {
                s += &format!(" x{:.2}", c.strength);
            }
            s
        })
        .collect::<Vec<_>>()
        .join(", ")
}

fn summary(e: &HistoryEntry) -> Vec<String> {
    vec![
        format!(
            "edit {}: {} clip(s) in {} motion(s) changed in one transaction (UNDO reverts it)",
            e.id,
            e.clips.len(),
            e.motions.len()
        ),
        format!("  {}", clips_text(e)),
    ]
}
