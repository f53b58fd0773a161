//! `RENDER`: a contact sheet of a result set, a clip, or an edit's before and after.

use super::{Output, Session, at};
use crate::database::MotionDb;
use crate::error::Result;
use crate::render::{Row, SheetOptions, sheet, write, write_animation};
use crate::search::ClipSource;
use mocapdb_query as q;
use std::path::Path;

impl MotionDb {
    pub(super) fn render_statement(&self, session: &Session, r: &q::Render) -> Result<Output> {
        let (rows, default) = match &r.what {
            q::RenderSource::Result(set) => {
                let result = session.get(*set)?;
                let req = session.request(*set)?;
                let n = match set {
                    q::ResultSet::Last => session.len(),
                    q::ResultSet::Number(n) => *n as usize,
                };
                (self.match_rows(req, result)?, format!("render-{n}.png"))
            }
            q::RenderSource::Clip(c) => {
                let (source, range) = self.clip(session, c)?;
                match source {
                    ClipSource::Stored(name) => (
                        self.clip_rows(&name, range).map_err(|e| at(&c.span, e))?,
                        format!("render-{name}.png"),
                    ),
                    ClipSource::External(m) => {
                        let label = vec![
                            format!("'{}'", m.name()),
                            format!("[{}:{})", range.start, range.end),
                        ];
                        let times = (range.start..range.end).map(|t| t as f64).collect();
                        let name = m.name().to_string();
                        (
                            vec![Row {
                                motion: *m,
                                range,
                                label,
                                times,
                                before: None,
                            }],
                            format!("render-{name}.png"),
                        )
                    }
                }
            }
            q::RenderSource::Edit(id) => {
                let rows = self.edit_rows(*id)?;
                let n = match id {
                    Some(n) => *n,
                    None => self.history()?.last().map_or(0, |e| e.id),
                };
                (rows, format!("render-edit-{n}.png"))
            }
        };
        let options = SheetOptions {
            frames: r.frames.map_or(5, |k| k as usize),
            channels: r
                .channels
                .as_ref()
                .map(|c| c.iter().map(|n| n.text.clone()).collect())
                .unwrap_or_default(),
        };
        let path = r.to.clone().unwrap_or(default);
        if is_animation(&path) {
            let a = write_animation(&rows, Path::new(&path))?;
            let size = a.frames.first().map_or((0, 0), |c| (c.width, c.height));
            return Ok(Output::Text(vec![format!(
                "wrote {path} ({} x {} px, {} frame(s) of {:.3} s{}, {} clip(s))",
                size.0,
                size.1,
                a.frames.len(),
                a.delay,
                if a.stride > 1 {
                    format!(", every {} query frames", a.stride)
                } else {
                    String::new()
                },
                rows.len()
            )]));
        }
        let s = sheet(&rows, &options)?;
        write(&s.canvas, Path::new(&path))?;
        Ok(Output::Text(vec![format!(
            "wrote {path} ({} x {} px, {} row(s), curves of {})",
            s.canvas.width,
            s.canvas.height,
            rows.len(),
            s.channels.join(", ")
        )]))
    }
}

/// True for the extensions an animation is written as.
fn is_animation(path: &str) -> bool {
    matches!(
        crate::render::extension(Path::new(path)).as_str(),
        "gif" | "apng"
    )
}
