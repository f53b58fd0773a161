//! Printing a tree back as query text, in canonical form: keywords in upper case, clauses in
//! grammar order, names quoted only when they must be. Parsing the output gives the same tree
//! (a property test checks it).

use crate::ast::*;
use crate::parser::KEYWORDS;
use std::fmt::{self, Display, Formatter};

fn bare(text: &str) -> bool {
    let mut chars = text.chars();
    chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
        && !KEYWORDS.iter().any(|k| k.eq_ignore_ascii_case(text))
}

fn quoted(f: &mut Formatter<'_>, text: &str, q: char) -> fmt::Result {
    let doubled: String = [q, q].iter().collect();
    write!(f, "{q}{}{q}", text.replace(q, &doubled))
}

impl Display for Name {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        if bare(&self.text) {
            write!(f, "{}", self.text)
        } else {
            quoted(f, &self.text, '"')
        }
    }
}

impl Display for Clip {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        match &self.source {
            Source::Motion(n) => write!(f, "{n}")?,
            Source::File(p) => quoted(f, p, '\'')?,
            Source::Result(set, k) => write!(f, "{set}[{k}]")?,
        }
        if let Some((a, b)) = self.range {
            write!(f, "[{a}:{b}]")?;
        }
        Ok(())
    }
}

impl Display for ResultSet {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        match self {
            ResultSet::Number(n) => write!(f, "${n}"),
            ResultSet::Last => write!(f, "$last"),
        }
    }
}

impl Display for Window {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        match self {
            Window::Frames(r) => write!(f, "{r}"),
            Window::Percent(p) => write!(f, "{p}%"),
        }
    }
}

impl Display for Measure {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        match self {
            Measure::Euclid => write!(f, "euclid"),
            Measure::Dtw(None) => write!(f, "dtw"),
            Measure::Dtw(Some(w)) => write!(f, "dtw(window = {w})"),
            Measure::Lcss(None, None) => write!(f, "lcss"),
            Measure::Lcss(Some(w), None) => write!(f, "lcss(window = {w})"),
            Measure::Lcss(None, Some(e)) => write!(f, "lcss(epsilon = {e})"),
            Measure::Lcss(Some(w), Some(e)) => write!(f, "lcss(window = {w}, epsilon = {e})"),
        }
    }
}

impl Display for Weights {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        write!(f, "WEIGHTS {}(", if self.only { "ONLY " } else { "" })?;
        for (i, (n, v)) in self.entries.iter().enumerate() {
            let sep = if i > 0 { ", " } else { "" };
            write!(f, "{sep}{n} = {v}")?;
        }
        write!(f, ")")
    }
}

impl Display for Match {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        write!(f, "MATCH {}", self.clip)?;
        if let Some(s) = self.space {
            write!(f, " ON {}", s.name())?;
        }
        if let Some(m) = self.measure {
            write!(f, " WITH {m}")?;
        }
        if let Some(w) = &self.weights {
            write!(f, " {w}")?;
        }
        for e in &self.excludes {
            match e {
                Exclude::Area { area, within } => write!(f, " EXCLUDE {area} WITHIN {within}")?,
                Exclude::Clip {
                    clip,
                    weights,
                    within,
                } => {
                    write!(f, " EXCLUDE {clip}")?;
                    if let Some(w) = weights {
                        write!(f, " {w}")?;
                    }
                    write!(f, " WITHIN {within}")?;
                }
            }
        }
        if let Some(k) = self.stretch {
            write!(f, " STRETCH {k}%")?;
        }
        if let Some(x) = self.within {
            write!(
                f,
                " WITHIN {x}{}",
                if self.within_close { " CLOSE" } else { "" }
            )?;
        }
        if self.other_motions {
            write!(f, " IN OTHER MOTIONS")?;
        }
        if let Some(scope) = &self.scope {
            write!(f, " IN ")?;
            scopes(f, scope)?;
        }
        if let Some(scope) = &self.not_in {
            write!(f, " NOT IN ")?;
            scopes(f, scope)?;
        }
        if let Some(k) = self.limit {
            write!(f, " LIMIT {k}")?;
        }
        if let Some(c) = self.cluster {
            write!(f, " CLUSTER {c}")?;
        }
        match self.plan {
            Some(Plan::Index) => write!(f, " USING INDEX"),
            Some(Plan::Scan) => write!(f, " USING SCAN"),
            None => Ok(()),
        }
    }
}

fn scopes(f: &mut Formatter<'_>, scope: &[Scope]) -> fmt::Result {
    for (i, s) in scope.iter().enumerate() {
        if i > 0 {
            write!(f, ", ")?;
        }
        match s {
            Scope::Name(n) => write!(f, "{n}")?,
            Scope::Glob(g) => quoted(f, g, '\'')?,
            Scope::Tag(t) => {
                write!(f, "TAG ")?;
                quoted(f, t, '\'')?
            }
        }
    }
    Ok(())
}

fn target(f: &mut Formatter<'_>, m: &MotionTarget) -> fmt::Result {
    match m {
        MotionTarget::Name(n) => write!(f, "{n}"),
        MotionTarget::Glob(g) => quoted(f, g, '\''),
    }
}

fn strings(f: &mut Formatter<'_>, list: &[String]) -> fmt::Result {
    for (i, s) in list.iter().enumerate() {
        write!(f, "{}", if i > 0 { ", " } else { " " })?;
        quoted(f, s, '\'')?;
    }
    Ok(())
}

impl Display for Statement {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        match self {
            Statement::Match(m) => write!(f, "{m}"),
            Statement::Explain { analyze, query } => {
                write!(
                    f,
                    "EXPLAIN {}{query}",
                    if *analyze { "ANALYZE " } else { "" }
                )
            }
            Statement::ShowMotions => write!(f, "SHOW MOTIONS"),
            Statement::ShowSkeletons => write!(f, "SHOW SKELETONS"),
            Statement::ShowResult(r) => write!(f, "SHOW {r}"),
            Statement::ShowGroups(None) => write!(f, "SHOW GROUPS"),
            Statement::ShowGroups(Some(n)) => write!(f, "SHOW GROUPS {n}"),
            Statement::Describe(n) => write!(f, "DESCRIBE {n}"),
            Statement::Import { path, name } => {
                write!(f, "IMPORT ")?;
                quoted(f, path, '\'')?;
                match name {
                    Some(n) => write!(f, " AS {n}"),
                    None => Ok(()),
                }
            }
            Statement::Export { clip, features, to } => {
                write!(f, "EXPORT {clip}")?;
                if let Some(s) = features {
                    write!(f, " FEATURES {}", s.name())?;
                }
                write!(f, " TO ")?;
                quoted(f, to, '\'')
            }
            Statement::ExportSet { set, to } => {
                write!(f, "EXPORT {set} TO ")?;
                quoted(f, to, '\'')
            }
            Statement::Tag { motion, tags } => {
                write!(f, "TAG ")?;
                target(f, motion)?;
                strings(f, tags)
            }
            Statement::Untag { motion, tags } => {
                write!(f, "UNTAG ")?;
                target(f, motion)?;
                strings(f, tags.as_deref().unwrap_or_default())
            }
            Statement::Delete(n) => write!(f, "DELETE MOTION {n}"),
            Statement::DeleteMatching(glob) => {
                write!(f, "DELETE MOTION ")?;
                quoted(f, glob, '\'')
            }
            Statement::Rename { from, to } => write!(f, "RENAME MOTION {from} TO {to}"),
            Statement::MapJoint {
                joint,
                canonical,
                motion,
            } => write!(
                f,
                "MAP JOINT {joint} TO {canonical} FOR SKELETON OF {motion}"
            ),
            Statement::Edit(e) => write!(f, "{e}"),
            Statement::History => write!(f, "HISTORY"),
            Statement::Undo => write!(f, "UNDO"),
            Statement::Render(r) => write!(f, "{r}"),
        }
    }
}

struct KeysText<'a>(&'a [(f64, f64)]);

impl Display for KeysText<'_> {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        write!(f, "(")?;
        for (i, (x, y)) in self.0.iter().enumerate() {
            let sep = if i > 0 { ", " } else { "" };
            write!(f, "{sep}{x}: {y}")?;
        }
        write!(f, ")")
    }
}

impl Display for EditOp {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        let name = match self.kind {
            OpKind::Smooth(_) => "smooth",
            OpKind::Median(_) | OpKind::Average(_) | OpKind::LowPass(_) => "filter",
            OpKind::Gain(_) | OpKind::Cubic(_) | OpKind::Curve(_) => "waveshape",
            OpKind::Displace(_) => "displace",
            OpKind::TimeScale(_) | OpKind::TimeKeys(_) => "timewarp",
            OpKind::Blend { .. } => "blend",
            OpKind::Effort { .. } => "effort",
            OpKind::Exaggerate(_) => "exaggerate",
        };
        write!(f, "{name}(")?;
        for t in &self.targets {
            write!(f, "{t}, ")?;
        }
        match &self.kind {
            OpKind::Smooth(s) => write!(f, "sigma = {s}")?,
            OpKind::Median(w) => write!(f, "median = {w}")?,
            OpKind::Average(w) => write!(f, "average = {w}")?,
            OpKind::LowPass(hz) => write!(f, "lowpass = {hz}")?,
            OpKind::Gain(g) => write!(f, "gain = {g}")?,
            OpKind::Cubic(a) => write!(f, "cubic = {a}")?,
            OpKind::Curve(k) => write!(f, "curve = {}", KeysText(k))?,
            OpKind::Displace(k) => write!(f, "keys = {}", KeysText(k))?,
            OpKind::TimeScale(s) => write!(f, "scale = {s}")?,
            OpKind::TimeKeys(k) => write!(f, "keys = {}", KeysText(k))?,
            OpKind::Blend { clip, weight } => {
                write!(f, "clip = {clip}")?;
                match weight {
                    Some(BlendWeight::Constant(w)) => write!(f, ", weight = {w}")?,
                    Some(BlendWeight::Keys(k)) => write!(f, ", weight = {}", KeysText(k))?,
                    None => {}
                }
            }
            OpKind::Effort { bands, timing } => {
                write!(f, "bands = (")?;
                for (i, b) in bands.iter().enumerate() {
                    write!(f, "{}{b}", if i > 0 { ", " } else { "" })?;
                }
                write!(f, ")")?;
                if let Some(t) = timing {
                    write!(f, ", timing = {t}")?;
                }
            }
            OpKind::Exaggerate(a) => write!(f, "amount = {a}")?,
        }
        write!(f, ")")
    }
}

impl Display for Edit {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        write!(f, "EDIT {} SET ", self.clip)?;
        for (i, op) in self.ops.iter().enumerate() {
            write!(f, "{}{op}", if i > 0 { ", " } else { "" })?;
        }
        if let Some(r) = &self.replicate {
            write!(f, " REPLICATE TO {}", r.set)?;
            if let Some(p) = &r.picks {
                write!(f, "[")?;
                for (i, k) in p.iter().enumerate() {
                    write!(f, "{}{k}", if i > 0 { ", " } else { "" })?;
                }
                write!(f, "]")?;
            }
        }
        if self.by_similarity {
            write!(f, " STRENGTH BY SIMILARITY")?;
        }
        Ok(())
    }
}

impl Display for Render {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        write!(f, "RENDER ")?;
        match &self.what {
            RenderSource::Result(set) => write!(f, "{set}")?,
            RenderSource::Clip(c) => write!(f, "{c}")?,
            RenderSource::Edit(None) => write!(f, "EDIT")?,
            RenderSource::Edit(Some(n)) => write!(f, "EDIT {n}")?,
        }
        if let Some(t) = &self.to {
            write!(f, " TO ")?;
            quoted(f, t, '\'')?;
        }
        if let Some(k) = self.frames {
            write!(f, " FRAMES {k}")?;
        }
        if let Some(c) = &self.channels {
            write!(f, " CHANNELS ")?;
            for (i, n) in c.iter().enumerate() {
                write!(f, "{}{n}", if i > 0 { ", " } else { "" })?;
            }
        }
        Ok(())
    }
}
