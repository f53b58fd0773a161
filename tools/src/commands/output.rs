//! How answers are printed: aligned tables for a terminal, or stable JSON and CSV for
//! programs (`--format`, `.mode`).
//!
//! The JSON of a `MATCH` is documented in the README:
//! `{"set":1,"matches":[{"rank":1,"motion":"walk_02","start":360,"end":480,"length":120,"distance":12.3,
//! "score":1.9,"cluster":0,"medoid":true}, ...],"stats":{"plan":"index","candidates":...,
//! "lower_bounds":...,"exact":...,"pruned":0.98,"elapsed_ms":3.2}}`, ranges half-open; `cluster`
//! and `medoid` are `null` without `CLUSTER`. Each match also carries `"parts": [{"part":
//! "left_leg", "score": 0.01}, ...]`: its score on each body part's columns alone along the same
//! alignment, best agreeing first (empty for LCSS), and `"joints": [{"joint": "LeftFoot",
//! "score": 0.02}, ...]`, the same split by joint.
//!
//! `SHOW MOTIONS` in JSON: `{"motions":[{"name":"07_01","frames":2751,"fps":120.0,
//! "skeleton":1,"tags":["walk"],"source":{"path":"/data/07_01.bvh","sha256":"ae0f...",
//! "bytes":3372544}}, ...]}`, `source` null for a motion that came from no file; in CSV the
//! columns `name,frames,fps,skeleton,tags,source,sha256`, tags joined by `;`.

use mocapdb::execute::Output;
use mocapdb::search::Plan;
use serde_json::json;

/// An output format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// Aligned columns for a terminal.
    Table,
    /// One JSON document per statement, on one line.
    Json,
    /// A header row, then one row per item.
    Csv,
}

impl Format {
    /// Parses `.mode` arguments.
    pub fn parse(s: &str) -> Option<Format> {
        match s {
            "table" => Some(Format::Table),
            "json" => Some(Format::Json),
            "csv" => Some(Format::Csv),
            _ => None,
        }
    }
}

fn plan_name(p: Plan) -> &'static str {
    match p {
        Plan::Index => "index",
        Plan::Scan => "scan",
        Plan::Auto => "auto",
    }
}

/// Quotes a CSV field when it must be.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The text of one answer, `elapsed_ms` being the statement's run time.
pub fn render(out: &Output, format: Format, elapsed_ms: f64) -> String {
    match (out, format) {
        (Output::Matches { set, result: r }, Format::Json) => json!({
            "set": set,
            "matches": r.matches.iter().enumerate().map(|(i, m)| json!({
                "rank": i + 1,
                "motion": m.motion,
                "start": m.range.start,
                "end": m.range.end,
                "start_s": m.range.start as f64 * m.frame_time,
                "end_s": m.range.end as f64 * m.frame_time,
                "length": m.range.len(),
                "distance": m.distance,
                "score": m.score,
                "cluster": m.cluster.map(|c| c.0),
                "medoid": m.cluster.map(|c| c.1),
                "parts": m.parts.iter().map(|(p, v)| json!({"part": p, "score": v})).collect::<Vec<_>>(),
                "joints": m.joints.iter().map(|(j, v)| json!({"joint": j, "score": v})).collect::<Vec<_>>(),
            })).collect::<Vec<_>>(),
            "score_unit": r.score_unit(),
            "stats": {
                "plan": plan_name(r.plan),
                "motions": r.searched,
                "skipped": r.skipped,
                "skip_reasons": r.skip_reasons.iter().map(|s| json!({
                    "reason": format!("{:?}", s.reason),
                    "motions": s.motions,
                    "skeletons": s.skeletons,
                    "text": s.describe(r.space),
                })).collect::<Vec<_>>(),
                "candidates": r.stats.candidates,
                "lower_bounds": r.stats.lower_bounds,
                "exact": r.stats.exact,
                "abandoned": r.stats.abandoned,
                "excluded": r.stats.excluded,
                "pruned": r.stats.pruned(),
                "elapsed_ms": elapsed_ms,
            },
        })
        .to_string(),
        (Output::Matches { result: r, .. }, Format::Csv) => {
            let mut s = String::from("rank,motion,start,end,length,distance,score,cluster,medoid\n");
            for (i, m) in r.matches.iter().enumerate() {
                let (c, med) = m
                    .cluster
                    .map_or((String::new(), String::new()), |(c, md)| (c.to_string(), md.to_string()));
                s.push_str(&format!(
                    "{},{},{},{},{},{},{},{c},{med}\n",
                    i + 1,
                    csv_field(&m.motion),
                    m.range.start,
                    m.range.end,
                    m.range.len(),
                    m.distance,
                    m.score
                ));
            }
            s.trim_end().to_string()
        }
        (Output::Matches { set, result: r }, Format::Table) => {
            let skipped = match r.skipped {
                0 => "0 skipped".to_string(),
                n => format!("{n} skipped: {}", r.skip_summary()),
            };
            let mut s = format!(
                "${set}: {} match(es) from {} motion(s) ({skipped}), plan {}, {:.2}% of {} windows pruned\n",
                r.matches.len(),
                r.searched,
                plan_name(r.plan),
                r.stats.pruned() * 100.0,
                r.stats.candidates
            );
            s.push_str(&format!("  scores: {}\n", r.score_unit()));
            s.push_str("  #  motion                         range            score     distance  cluster     least alike");
            for (i, m) in r.matches.iter().enumerate() {
                let cluster = m.cluster.map_or(String::new(), |(c, medoid)| {
                    format!("{c}{}", if medoid { " (medoid)" } else { "" })
                });
                // The two parts and the joint that differ most: what did not agree.
                let worst: Vec<String> = m
                    .parts
                    .iter()
                    .rev()
                    .take(2)
                    .map(|(p, v)| format!("{p} {v:.3}"))
                    .chain(m.joints.last().map(|(j, v)| format!("joint {j} {v:.3}")))
                    .collect();
                s.push_str(&format!(
                    "\n{:>3}  {} [{:>6}:{:<6}) {:>9.4} {:>12.4}  {cluster:<11} {}",
                    i + 1,
                    padded(&m.motion, 30),
                    m.range.start,
                    m.range.end,
                    m.score,
                    m.distance,
                    worst.join(", ")
                ));
            }
            s
        }
        (Output::Motions(v), Format::Json) => json!({
            "motions": v.iter().map(|m| json!({
                "name": m.name, "frames": m.frames, "fps": m.fps, "skeleton": m.skeleton,
                "tags": m.tags,
                "source": m.source.as_ref().map(|s| json!({
                    "path": s.path, "sha256": s.sha256, "bytes": s.bytes,
                })),
            })).collect::<Vec<_>>()
        })
        .to_string(),
        (Output::Motions(v), Format::Csv) => {
            let mut s = String::from("name,frames,fps,skeleton,tags,source,sha256");
            for m in v {
                let (path, hash) = m
                    .source
                    .as_ref()
                    .map_or(("", ""), |s| (s.path.as_str(), s.sha256.as_str()));
                s.push_str(&format!(
                    "\n{},{},{},{},{},{},{}",
                    csv_field(&m.name),
                    m.frames,
                    m.fps,
                    m.skeleton,
                    csv_field(&m.tags.join(";")),
                    csv_field(path),
                    hash
                ));
            }
            s
        }
        (Output::Motions(v), Format::Table) => {
            let mut s = format!("{} motion(s)", v.len());
            for m in v {
                s.push_str(&format!(
                    "\n  {} {:>8} frames at {:.3} fps  skeleton {}",
                    padded(&m.name, 30),
                    m.frames,
                    m.fps,
                    m.skeleton
                ));
                if !m.tags.is_empty() {
                    s.push_str(&format!("  tags {}", m.tags.join(", ")));
                }
                if let Some(src) = &m.source {
                    s.push_str(&format!("  from {}", src.path));
                }
            }
            s
        }
        (Output::Explain(lines) | Output::Text(lines), Format::Json) => json!({ "lines": lines }).to_string(),
        (Output::Explain(lines) | Output::Text(lines), Format::Csv) => {
            let mut s = String::from("line");
            for l in lines {
                s.push('\n');
                s.push_str(&csv_field(l));
            }
            s
        }
        (Output::Explain(lines) | Output::Text(lines), Format::Table) => lines.join("\n"),
    }
}

/// `text` padded with spaces to `width` terminal columns, by display width (a CJK character
/// takes two columns, a combining mark none), so table columns line up whatever the names.
pub fn padded(text: &str, width: usize) -> String {
    let shown = unicode_width::UnicodeWidthStr::width(text);
    format!("{text}{}", " ".repeat(width.saturating_sub(shown)))
}

#[cfg(test)]
mod width_tests {
    use super::padded;

    #[test]
    fn padding_counts_display_columns() {
        assert_eq!(padded("walk", 6), "walk  ");
        assert_eq!(
            padded("歩行", 6),
            "歩行  ",
            "two wide characters take four columns"
        );
        assert_eq!(padded("café", 6), "café  ");
        assert_eq!(padded("a-very-long-name", 4), "a-very-long-name");
    }
}
