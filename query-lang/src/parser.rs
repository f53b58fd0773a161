//! Recursive descent over the tokens, one function per rule of the grammar in
//! `docs/query-language.md`.

use crate::ast::*;
use crate::error::ParseError;
use crate::lexer::{Tok, Token, lex};
use crate::span::{Span, shown};

/// The largest `LIMIT` (and `CLUSTER`): a search's queue and results grow with it.
pub const MAX_LIMIT: u64 = 100_000;
/// The most `EXCLUDE` clauses in one `MATCH`.
pub const MAX_EXCLUDES: usize = 16;
/// The largest `STRETCH`, in percent.
pub const MAX_STRETCH: f64 = 100.0;

/// Words that start statements or clauses. A motion named like one must be quoted.
pub const KEYWORDS: &[&str] = &[
    "MATCH",
    "EXPLAIN",
    "ANALYZE",
    "ON",
    "WITH",
    "WEIGHTS",
    "ONLY",
    "EXCLUDE",
    "STRETCH",
    "WITHIN",
    "IN",
    "LIMIT",
    "CLUSTER",
    "USING",
    "INDEX",
    "SCAN",
    "SHOW",
    "MOTIONS",
    "GROUPS",
    "SKELETONS",
    "DESCRIBE",
    "IMPORT",
    "AS",
    "EXPORT",
    "FEATURES",
    "TO",
    "DELETE",
    "MOTION",
    "RENAME",
    "MAP",
    "JOINT",
    "FOR",
    "SKELETON",
    "OF",
    "EDIT",
    "SET",
    "REPLICATE",
    "STRENGTH",
    "BY",
    "SIMILARITY",
    "UNDO",
    "HISTORY",
    "RENDER",
    "FRAMES",
    "CHANNELS",
    "NOT",
    "OTHER",
    "CLOSE",
    "TAG",
    "UNTAG",
];

/// The words a statement starts with.
pub const STATEMENTS: &[&str] = &[
    "MATCH", "EXPLAIN", "SHOW", "DESCRIBE", "IMPORT", "EXPORT", "DELETE", "RENAME", "MAP", "TAG",
    "UNTAG", "EDIT", "HISTORY", "UNDO", "RENDER",
];

/// Edit operations and the parameters each takes.
pub const OPS: &[(&str, &[&str])] = &[
    ("smooth", &["sigma"]),
    ("filter", &["median", "average", "lowpass"]),
    ("waveshape", &["gain", "cubic", "curve"]),
    ("displace", &["keys"]),
    ("timewarp", &["scale", "keys"]),
    ("blend", &["clip", "weight"]),
    ("effort", &["bands", "timing"]),
    ("exaggerate", &["amount"]),
];

const CLAUSES: &[&str] = &[
    "ON", "WITH", "WEIGHTS", "EXCLUDE", "STRETCH", "WITHIN", "IN", "NOT", "LIMIT", "CLUSTER",
    "USING",
];

/// Parses a script: statements separated by `;` (empty statements are skipped).
pub fn parse_script(src: &str) -> Result<Vec<Statement>, ParseError> {
    let mut p = Parser::new(src)?;
    let mut out = Vec::new();
    loop {
        while p.eat_punct(';') {}
        if p.at_end() {
            return Ok(out);
        }
        out.push(p.statement()?);
        if !p.at_end() && !p.eat_punct(';') {
            return Err(p.unexpected("';' between statements"));
        }
    }
}

/// Parses exactly one statement (a trailing `;` is allowed).
pub fn parse_statement(src: &str) -> Result<Statement, ParseError> {
    let mut p = Parser::new(src)?;
    if p.at_end() {
        return Err(p.unexpected("a statement"));
    }
    let s = p.statement()?;
    p.eat_punct(';');
    if !p.at_end() {
        return Err(p.unexpected("the end of the statement"));
    }
    Ok(s)
}

struct Parser<'a> {
    src: &'a str,
    toks: Vec<Token>,
    pos: usize,
}

/// Levenshtein distance, case-insensitive, for "did you mean" hints.
fn distance(a: &str, b: &str) -> usize {
    let (a, b): (Vec<char>, Vec<char>) = (
        a.to_lowercase().chars().collect(),
        b.to_lowercase().chars().collect(),
    );
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.iter().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            cur[j + 1] = (prev[j] + usize::from(ca != cb))
                .min(prev[j + 1] + 1)
                .min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// The closest candidate within two edits, if any.
fn nearest<'c>(word: &str, candidates: &[&'c str]) -> Option<&'c str> {
    candidates
        .iter()
        .map(|c| (distance(word, c), *c))
        .filter(|(d, _)| *d <= 2 && *d < word.chars().count())
        .min()
        .map(|(_, c)| c)
}

impl<'a> Parser<'a> {
    fn new(src: &'a str) -> Result<Parser<'a>, ParseError> {
        Ok(Parser {
            src,
            toks: lex(src)?,
            pos: 0,
        })
    }

    fn at_end(&self) -> bool {
        self.pos >= self.toks.len()
    }

    fn peek(&self) -> Option<&Token> {
        self.toks.get(self.pos)
    }

    fn peek_at(&self, k: usize) -> Option<&Token> {
        self.toks.get(self.pos + k)
    }

    /// The span of the next token, or an empty span at the end of the text.
    fn here(&self) -> Span {
        self.peek()
            .map_or(Span::new(self.src.len(), self.src.len()), |t| t.span)
    }

    /// "expected X, found Y" at the next token.
    fn unexpected(&self, expected: &str) -> ParseError {
        let found = self
            .peek()
            .map_or("the end of the input".to_string(), |t| t.tok.describe());
        ParseError::new(format!("expected {expected}, found {found}"), self.here())
    }

    /// Like [`Parser::unexpected`], with a hint if the next word is close to a candidate.
    fn unexpected_word(&self, expected: &str, candidates: &[&str]) -> ParseError {
        let e = self.unexpected(expected);
        match self.peek().map(|t| &t.tok) {
            Some(Tok::Word(w)) => match nearest(w, candidates) {
                Some(c) => e.with_note(format!("did you mean '{c}'?")),
                None => e,
            },
            _ => e,
        }
    }

    fn is_word(&self, kw: &str) -> bool {
        matches!(self.peek(), Some(Token { tok: Tok::Word(w), .. }) if w.eq_ignore_ascii_case(kw))
    }

    fn eat_word(&mut self, kw: &str) -> bool {
        let yes = self.is_word(kw);
        if yes {
            self.pos += 1;
        }
        yes
    }

    fn expect_word(&mut self, kw: &str) -> Result<Span, ParseError> {
        let span = self.here();
        if self.eat_word(kw) {
            Ok(span)
        } else {
            Err(self.unexpected_word(&format!("'{kw}'"), &[kw]))
        }
    }

    fn eat_punct(&mut self, c: char) -> bool {
        let yes = matches!(self.peek(), Some(Token { tok: Tok::Punct(p), .. }) if *p == c);
        if yes {
            self.pos += 1;
        }
        yes
    }

    fn expect_punct(&mut self, c: char) -> Result<(), ParseError> {
        if self.eat_punct(c) {
            Ok(())
        } else {
            Err(self.unexpected(&format!("'{c}'")))
        }
    }

    fn statement(&mut self) -> Result<Statement, ParseError> {
        if self.eat_word("MATCH") {
            return Ok(Statement::Match(self.match_body()?));
        }
        if self.eat_word("EXPLAIN") {
            let analyze = self.eat_word("ANALYZE");
            self.expect_word("MATCH")?;
            return Ok(Statement::Explain {
                analyze,
                query: self.match_body()?,
            });
        }
        if self.eat_word("SHOW") {
            if self.eat_word("MOTIONS") {
                return Ok(Statement::ShowMotions);
            }
            if self.eat_word("SKELETONS") {
                return Ok(Statement::ShowSkeletons);
            }
            if self.eat_punct('$') {
                return Ok(Statement::ShowResult(self.result_set()?));
            }
            if self.eat_word("GROUPS") {
                let name = if self.at_end() || self.is_punct(';') {
                    None
                } else {
                    Some(self.name("a motion name")?)
                };
                return Ok(Statement::ShowGroups(name));
            }
            return Err(self.unexpected_word(
                "MOTIONS, SKELETONS, GROUPS or a result set ($1, $last)",
                &["MOTIONS", "SKELETONS", "GROUPS"],
            ));
        }
        if self.eat_word("DESCRIBE") {
            return Ok(Statement::Describe(self.name("a motion name")?));
        }
        if self.eat_word("IMPORT") {
            let path = self.string("a quoted path or glob ('takes/*.bvh')")?;
            let name = if self.eat_word("AS") {
                Some(self.name("a motion name")?)
            } else {
                None
            };
            return Ok(Statement::Import { path, name });
        }
        if self.eat_word("EXPORT") {
            // `$n` alone is the whole result set; `$n[k]` one match, a clip.
            let whole_set = matches!(self.peek().map(|t| &t.tok), Some(Tok::Punct('$')))
                && !matches!(
                    self.toks.get(self.pos + 2).map(|t| &t.tok),
                    Some(Tok::Punct('['))
                );
            if whole_set {
                self.expect_punct('$')?;
                let set = self.result_set()?;
                self.expect_word("TO")?;
                let to = self.string("a quoted folder ('matches/') or .glb file")?;
                return Ok(Statement::ExportSet { set, to });
            }
            let clip = self.clip()?;
            let features = if self.eat_word("FEATURES") {
                Some(self.space()?)
            } else {
                None
            };
            self.expect_word("TO")?;
            let to = self.string("a quoted file name ('out.bvh', 'out.csv', 'out.json')")?;
            return Ok(Statement::Export { clip, features, to });
        }
        if self.eat_word("DELETE") {
            self.expect_word("MOTION")?;
            if let Some(Token {
                tok: Tok::Str(_), ..
            }) = self.peek()
            {
                let glob = self.string("a quoted glob ('07_*')")?;
                return Ok(Statement::DeleteMatching(glob));
            }
            return Ok(Statement::Delete(
                self.name("a motion name, or a quoted glob ('07_*')")?,
            ));
        }
        if self.eat_word("TAG") {
            let motion = self.motion_target()?;
            let tags = self.strings("a quoted tag ('walk')")?;
            return Ok(Statement::Tag { motion, tags });
        }
        if self.eat_word("UNTAG") {
            let motion = self.motion_target()?;
            let tags = if matches!(self.peek().map(|t| &t.tok), Some(Tok::Str(_))) {
                Some(self.strings("a quoted tag ('walk')")?)
            } else {
                None
            };
            return Ok(Statement::Untag { motion, tags });
        }
        if self.eat_word("MAP") {
            self.expect_word("JOINT")?;
            let joint = self.name("a joint name of the skeleton")?;
            self.expect_word("TO")?;
            let canonical = self.name("a canonical joint (left_shoulder, spine3, ...)")?;
            self.expect_word("FOR")?;
            self.expect_word("SKELETON")?;
            self.expect_word("OF")?;
            let motion = self.name("a motion of the skeleton")?;
            return Ok(Statement::MapJoint {
                joint,
                canonical,
                motion,
            });
        }
        if self.eat_word("RENAME") {
            self.expect_word("MOTION")?;
            let from = self.name("a motion name")?;
            self.expect_word("TO")?;
            let to = self.name("the new name")?;
            return Ok(Statement::Rename { from, to });
        }
        if self.eat_word("EDIT") {
            return Ok(Statement::Edit(self.edit_body()?));
        }
        if self.eat_word("HISTORY") {
            return Ok(Statement::History);
        }
        if self.eat_word("UNDO") {
            return Ok(Statement::Undo);
        }
        if self.eat_word("RENDER") {
            return Ok(Statement::Render(self.render_body()?));
        }
        Err(self.unexpected_word(
            "a statement (MATCH, EXPLAIN, SHOW, DESCRIBE, IMPORT, EXPORT, DELETE, RENAME, MAP, EDIT, HISTORY, UNDO, RENDER)",
            STATEMENTS,
        ))
    }

    fn is_punct(&self, c: char) -> bool {
        matches!(self.peek(), Some(Token { tok: Tok::Punct(p), .. }) if *p == c)
    }

    /// A bare word that is not a keyword, or a quoted identifier.
    fn name(&mut self, what: &str) -> Result<Name, ParseError> {
        match self.peek().cloned() {
            Some(Token {
                tok: Tok::Quoted(q),
                span,
            }) => {
                self.pos += 1;
                Ok(Name { text: q, span })
            }
            Some(Token {
                tok: Tok::Word(w),
                span,
            }) => {
                if KEYWORDS.iter().any(|k| k.eq_ignore_ascii_case(&w)) {
                    return Err(ParseError::new(
                        format!("expected {what}, found the keyword '{w}'"),
                        span,
                    )
                    .with_note(format!("quote it to use it as a name: \"{w}\"")));
                }
                // `dataset-1_walk`: a word glued to a '-' is a name that needed quotes.
                let glued_dash = matches!(
                    self.toks.get(self.pos + 1),
                    Some(Token { tok: Tok::Punct('-'), span: next }) if next.start == span.end
                );
                if glued_dash {
                    return Err(self.needs_quotes(what, span.start));
                }
                self.pos += 1;
                Ok(Name { text: w, span })
            }
            Some(Token { span, .. }) if self.quotable(span.start).is_some() => {
                Err(self.needs_quotes(what, span.start))
            }
            _ => Err(self.unexpected(what)),
        }
    }

    /// The text from byte `start` to the next space or delimiter, when it looks like a name
    /// that the lexer split (it starts with a digit or holds characters a bare name cannot):
    /// `07_01` of `07_01[0:100]`, `dataset-1_bow_normal_001`.
    fn quotable(&self, start: usize) -> Option<&str> {
        let rest = self.src.get(start..)?;
        let end = rest
            .find(|c: char| c.is_whitespace() || "[];,()'\"=".contains(c))
            .unwrap_or(rest.len());
        let text = &rest[..end];
        let bare = text.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_')
            && text.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        let namelike = text.chars().any(|c| c.is_alphabetic() || c == '_');
        (namelike && !bare).then_some(text)
    }

    /// "expected a name" at the text from `start`, with its quoted form as the hint.
    fn needs_quotes(&self, what: &str, start: usize) -> ParseError {
        let text = self.quotable(start).unwrap_or_default();
        ParseError::new(
            format!("expected {what}, found {text}, which needs quotes to be a name"),
            Span::new(start, start + text.len()),
        )
        .with_note(format!(
            "did you mean \"{text}\"? (a name that starts with a digit or holds '-' is quoted)"
        ))
    }

    fn string(&mut self, what: &str) -> Result<String, ParseError> {
        match self.peek().cloned() {
            Some(Token {
                tok: Tok::Str(s), ..
            }) => {
                self.pos += 1;
                Ok(s)
            }
            _ => Err(self.unexpected(what)),
        }
    }

    /// A finite number `>= 0`.
    fn number(&mut self, what: &str) -> Result<f64, ParseError> {
        match self.peek().cloned() {
            Some(Token {
                tok: Tok::Number(v, text),
                span,
            }) => {
                if !v.is_finite() {
                    return Err(ParseError::new(format!("{text} is too large"), span));
                }
                self.pos += 1;
                Ok(v)
            }
            _ => Err(self.unexpected(what)),
        }
    }

    /// A whole number written without a fraction or exponent.
    fn integer(&mut self, what: &str) -> Result<u64, ParseError> {
        match self.peek().cloned() {
            Some(Token {
                tok: Tok::Number(_, text),
                span,
            }) => {
                let v: u64 = text.parse().map_err(|_| {
                    ParseError::new(format!("expected {what}, found {}", shown(&text)), span)
                })?;
                self.pos += 1;
                Ok(v)
            }
            _ => Err(self.unexpected(what)),
        }
    }

    /// [`Parser::integer`] within `lo..=hi`, else an error at the number.
    fn integer_in(&mut self, what: &str, lo: u64, hi: u64) -> Result<u64, ParseError> {
        let span = self.here();
        let v = self.integer(what)?;
        if !(lo..=hi).contains(&v) {
            return Err(ParseError::new(
                format!("expected {what} from {lo} to {hi}, found {v}"),
                span,
            ));
        }
        Ok(v)
    }

    /// `$n` or `$last`, after its `$`.
    fn result_set(&mut self) -> Result<ResultSet, ParseError> {
        if self.eat_word("last") {
            return Ok(ResultSet::Last);
        }
        let span = self.here();
        let n = self.integer("a result number or 'last' after '$' ($1, $last)")?;
        if n == 0 {
            return Err(ParseError::new("result sets are numbered from $1", span));
        }
        Ok(ResultSet::Number(n))
    }

    fn clip(&mut self) -> Result<Clip, ParseError> {
        let start = self.here();
        if self.eat_punct('$') {
            let set = self.result_set()?;
            self.expect_punct('[')?;
            let at = self.here();
            let k = self.integer("a match number (1 is the best match)")?;
            if k == 0 {
                return Err(ParseError::new("matches are numbered from 1", at));
            }
            self.expect_punct(']')?;
            let end = self.toks[self.pos - 1].span;
            return Ok(Clip {
                source: Source::Result(set, k),
                range: None,
                span: start.to(end),
            });
        }
        let source = match self.peek().map(|t| &t.tok) {
            Some(Tok::Str(_)) => Source::File(self.string("a file")?),
            _ => Source::Motion(self.name("a clip: a motion name, optionally with [start:end]")?),
        };
        let mut range = None;
        if self.eat_punct('[') {
            let a_span = self.here();
            let a = self.integer("a start frame")?;
            self.expect_punct(':')?;
            let b = self.integer("an end frame")?;
            let b_span = self.toks[self.pos - 1].span;
            if b <= a {
                return Err(ParseError::new(
                    format!(
                        "the frame range [{a}:{b}] is empty: ranges are half-open [start:end] with end > start"
                    ),
                    a_span.to(b_span),
                ));
            }
            self.expect_punct(']')?;
            range = Some((a, b));
        }
        let end = self.toks[self.pos - 1].span;
        Ok(Clip {
            source,
            range,
            span: start.to(end),
        })
    }

    fn space(&mut self) -> Result<Space, ParseError> {
        for s in Space::ALL {
            if self.eat_word(s.name()) {
                return Ok(s);
            }
        }
        Err(self.unexpected_word(
            "a feature space (angles, rotations, positions, body)",
            &["angles", "rotations", "positions", "body"],
        ))
    }

    /// `number` (frames) or `number %`.
    fn window(&mut self) -> Result<Window, ParseError> {
        let span = self.here();
        let v = self.number("a window (frames, or a percentage like 10%)")?;
        if self.eat_punct('%') {
            return Ok(Window::Percent(v));
        }
        if v.fract() != 0.0 {
            return Err(ParseError::new(
                format!("a window in frames must be a whole number, found {v}"),
                span,
            )
            .with_note("or give a percentage, like 10%"));
        }
        Ok(Window::Frames(v as u64))
    }

    fn measure(&mut self) -> Result<Measure, ParseError> {
        if self.eat_word("euclid") {
            return Ok(Measure::Euclid);
        }
        let dtw = self.is_word("dtw");
        if !(dtw || self.is_word("lcss")) {
            return Err(
                self.unexpected_word("a measure (euclid, dtw, lcss)", &["euclid", "dtw", "lcss"])
            );
        }
        self.pos += 1;
        let (mut window, mut epsilon) = (None, None);
        if self.eat_punct('(') {
            loop {
                let key = self.here();
                if self.eat_word("window") {
                    self.expect_punct('=')?;
                    if window.replace(self.window()?).is_some() {
                        return Err(ParseError::new("window given twice", key));
                    }
                } else if !dtw && self.eat_word("epsilon") {
                    self.expect_punct('=')?;
                    if epsilon
                        .replace(self.number("epsilon (a number)")?)
                        .is_some()
                    {
                        return Err(ParseError::new("epsilon given twice", key));
                    }
                } else {
                    if dtw && self.is_word("epsilon") {
                        return Err(self
                            .unexpected("'window'")
                            .with_note("epsilon is a parameter of lcss: WITH lcss(window = 10%)"));
                    }
                    let keys: &[&str] = if dtw {
                        &["window"]
                    } else {
                        &["window", "epsilon"]
                    };
                    let what = if dtw {
                        "'window'"
                    } else {
                        "'window' or 'epsilon'"
                    };
                    return Err(self.unexpected_word(what, keys));
                }
                if self.eat_punct(')') {
                    break;
                }
                self.expect_punct(',')?;
            }
        }
        if dtw {
            return Ok(Measure::Dtw(window));
        }
        Ok(Measure::Lcss(window, epsilon))
    }

    fn weights(&mut self) -> Result<Weights, ParseError> {
        let only = self.eat_word("ONLY");
        self.expect_punct('(')?;
        let mut entries = Vec::new();
        loop {
            let target = self.name("a group, joint or channel (\"LeftArm.Z*\")")?;
            self.expect_punct('=')?;
            let v = self.number("a weight (a number >= 0)")?;
            entries.push((target, v));
            if self.eat_punct(')') {
                return Ok(Weights { only, entries });
            }
            self.expect_punct(',')?;
        }
    }

    fn exclude(&mut self) -> Result<Exclude, ParseError> {
        let clip_follows = matches!(
            self.peek().map(|t| &t.tok),
            Some(Tok::Str(_) | Tok::Punct('$'))
        ) || matches!(
            self.peek_at(1),
            Some(Token {
                tok: Tok::Punct('['),
                ..
            })
        );
        if clip_follows {
            let clip = self.clip()?;
            let weights = if self.eat_word("WEIGHTS") {
                Some(self.weights()?)
            } else {
                None
            };
            self.expect_word("WITHIN")?;
            let within = self.number("a score threshold")?;
            return Ok(Exclude::Clip {
                clip,
                weights,
                within,
            });
        }
        let area = self.name("a body area (a group or glob) or a clip (motion[start:end])")?;
        self.expect_word("WITHIN")?;
        let within = self.number("a score threshold")?;
        Ok(Exclude::Area { area, within })
    }

    /// A motion name, or a quoted glob over motion names.
    fn motion_target(&mut self) -> Result<MotionTarget, ParseError> {
        if matches!(self.peek().map(|t| &t.tok), Some(Tok::Str(_))) {
            return Ok(MotionTarget::Glob(self.string("a quoted glob ('07_*')")?));
        }
        Ok(MotionTarget::Name(
            self.name("a motion name, or a quoted glob ('07_*')")?,
        ))
    }

    /// One or more quoted strings, separated by commas.
    fn strings(&mut self, what: &str) -> Result<Vec<String>, ParseError> {
        let mut out = vec![self.string(what)?];
        while self.eat_punct(',') {
            out.push(self.string(what)?);
        }
        Ok(out)
    }

    fn scope(&mut self) -> Result<Vec<Scope>, ParseError> {
        let mut out = Vec::new();
        loop {
            let entry = if matches!(self.peek().map(|t| &t.tok), Some(Tok::Str(_))) {
                Scope::Glob(self.string("a glob")?)
            } else if self.eat_word("TAG") {
                Scope::Tag(self.string("a quoted tag ('walk')")?)
            } else {
                Scope::Name(self.name("a motion name, a quoted glob ('walk*') or TAG 'walk'")?)
            };
            out.push(entry);
            if !self.eat_punct(',') {
                return Ok(out);
            }
        }
    }

    fn match_body(&mut self) -> Result<Match, ParseError> {
        let mut m = Match::new(self.clip()?);
        let mut seen: Vec<&str> = Vec::new();
        while !self.at_end() && !self.is_punct(';') {
            let at = self.here();
            let Some(kw) = CLAUSES.iter().copied().find(|k| self.is_word(k)) else {
                return Err(self.unexpected_word(
                    "a clause (ON, WITH, WEIGHTS, EXCLUDE, STRETCH, WITHIN, IN, NOT IN, LIMIT, CLUSTER, USING) or ';'",
                    CLAUSES,
                ));
            };
            if kw != "EXCLUDE" && seen.contains(&kw) {
                return Err(ParseError::new(format!("{kw} given twice"), at)
                    .with_note("each clause may appear once (EXCLUDE may repeat)"));
            }
            seen.push(kw);
            self.pos += 1;
            match kw {
                "ON" => m.space = Some(self.space()?),
                "WITH" => m.measure = Some(self.measure()?),
                "WEIGHTS" => m.weights = Some(self.weights()?),
                "EXCLUDE" => {
                    if m.excludes.len() == MAX_EXCLUDES {
                        return Err(ParseError::new(
                            format!("more than {MAX_EXCLUDES} EXCLUDE clauses"),
                            at,
                        )
                        .with_note("each EXCLUDE multiplies the candidates a search keeps"));
                    }
                    m.excludes.push(self.exclude()?)
                }
                "STRETCH" => {
                    let span = self.here();
                    let k = self.number("a stretch percentage (20%)")?;
                    if !(0.0..=MAX_STRETCH).contains(&k) {
                        return Err(ParseError::new(
                            format!("STRETCH takes a percentage from 0 to {MAX_STRETCH}"),
                            span,
                        )
                        .with_note("100% allows lengths from 1 frame to twice the clip's"));
                    }
                    m.stretch = Some(k);
                    if !self.eat_punct('%') {
                        return Err(
                            self.unexpected("'%' (STRETCH takes a percentage: STRETCH 20%)")
                        );
                    }
                }
                "WITHIN" => {
                    m.within = Some(self.number("a score threshold")?);
                    m.within_close = self.eat_word("CLOSE");
                }
                "IN" => {
                    if self.eat_word("OTHER") {
                        self.expect_word("MOTIONS")?;
                        m.other_motions = true;
                    } else {
                        m.scope = Some(self.scope()?);
                    }
                }
                "NOT" => {
                    self.expect_word("IN")?;
                    m.not_in = Some(self.scope()?);
                }
                "LIMIT" => {
                    m.limit = Some(self.integer_in("a whole number of matches", 1, MAX_LIMIT)?)
                }
                "CLUSTER" => {
                    m.cluster = Some(self.integer_in("a whole number of clusters", 1, MAX_LIMIT)?)
                }
                _ => {
                    m.plan = Some(if self.eat_word("INDEX") {
                        Plan::Index
                    } else if self.eat_word("SCAN") {
                        Plan::Scan
                    } else {
                        return Err(self.unexpected_word("INDEX or SCAN", &["INDEX", "SCAN"]));
                    })
                }
            }
        }
        Ok(m)
    }

    fn render_body(&mut self) -> Result<Render, ParseError> {
        let what = if self.eat_word("EDIT") {
            let n = if matches!(self.peek().map(|t| &t.tok), Some(Tok::Number(..))) {
                let at = self.here();
                let n = self.integer("an edit number (HISTORY lists them)")?;
                if n == 0 {
                    return Err(ParseError::new("edits are numbered from 1", at));
                }
                Some(n)
            } else {
                None
            };
            RenderSource::Edit(n)
        } else if self.is_punct('$')
            && !matches!(
                self.peek_at(2),
                Some(Token {
                    tok: Tok::Punct('['),
                    ..
                })
            )
        {
            self.pos += 1;
            RenderSource::Result(self.result_set()?)
        } else {
            RenderSource::Clip(self.clip()?)
        };
        let mut r = Render {
            what,
            to: None,
            frames: None,
            channels: None,
        };
        let mut seen: Vec<&str> = Vec::new();
        while !self.at_end() && !self.is_punct(';') {
            let at = self.here();
            let Some(kw) = ["TO", "FRAMES", "CHANNELS"]
                .into_iter()
                .find(|k| self.is_word(k))
            else {
                return Err(self.unexpected_word(
                    "TO 'file.png', FRAMES k, CHANNELS ... or ';'",
                    &["TO", "FRAMES", "CHANNELS"],
                ));
            };
            if seen.contains(&kw) {
                return Err(ParseError::new(format!("{kw} given twice"), at));
            }
            seen.push(kw);
            self.pos += 1;
            match kw {
                "TO" => {
                    r.to =
                        Some(self.string(
                            "a quoted file name ('sheet.png', 'sheet.svg', 'matches.gif')",
                        )?)
                }
                "FRAMES" => {
                    let at = self.here();
                    let k = self.integer("a whole number of figures per row")?;
                    if k == 0 || k > 24 {
                        return Err(ParseError::new("FRAMES takes 1 to 24 figures per row", at));
                    }
                    r.frames = Some(k);
                }
                _ => {
                    let mut names = vec![self.name("a group, joint or channel glob")?];
                    while self.eat_punct(',') {
                        names.push(self.name("a group, joint or channel glob")?);
                    }
                    r.channels = Some(names);
                }
            }
        }
        Ok(r)
    }

    /// A number with an optional leading `-`.
    fn signed(&mut self, what: &str) -> Result<f64, ParseError> {
        let neg = self.eat_punct('-');
        let v = self.number(what)?;
        Ok(if neg { -v } else { v })
    }

    /// `(x: y, ...)`.
    fn keys(&mut self, what: &str) -> Result<Keys, ParseError> {
        self.expect_punct('(').map_err(|e| {
            e.with_note(format!(
                "{what} are written (x: y, ...), e.g. (130: 10, 180: -5)"
            ))
        })?;
        let mut out = Vec::new();
        loop {
            let x = self.signed("a key (x: y)")?;
            self.expect_punct(':')?;
            let y = self.signed("a key's value")?;
            out.push((x, y));
            if self.eat_punct(')') {
                return Ok(out);
            }
            self.expect_punct(',')?;
        }
    }

    /// `(v, ...)`.
    fn numbers(&mut self, what: &str) -> Result<Vec<f64>, ParseError> {
        self.expect_punct('(')?;
        let mut out = Vec::new();
        loop {
            out.push(self.signed(what)?);
            if self.eat_punct(')') {
                return Ok(out);
            }
            self.expect_punct(',')?;
        }
    }

    fn edit_body(&mut self) -> Result<Edit, ParseError> {
        let clip = self.clip()?;
        self.expect_word("SET")?;
        let mut ops = vec![self.edit_op()?];
        while self.eat_punct(',') {
            ops.push(self.edit_op()?);
        }
        let mut edit = Edit {
            clip,
            ops,
            replicate: None,
            by_similarity: false,
        };
        while !self.at_end() && !self.is_punct(';') {
            let at = self.here();
            if self.eat_word("REPLICATE") {
                if edit.replicate.is_some() {
                    return Err(ParseError::new("REPLICATE given twice", at));
                }
                self.expect_word("TO")?;
                if !self.eat_punct('$') {
                    return Err(self.unexpected("a result set ($1, $last)"));
                }
                let set = self.result_set()?;
                let mut picks = None;
                if self.eat_punct('[') {
                    let mut p = Vec::new();
                    loop {
                        let k_at = self.here();
                        let k = self.integer("a match number (1 is the best match)")?;
                        if k == 0 {
                            return Err(ParseError::new("matches are numbered from 1", k_at));
                        }
                        p.push(k);
                        if self.eat_punct(']') {
                            break;
                        }
                        self.expect_punct(',')?;
                    }
                    picks = Some(p);
                }
                let end = self.toks[self.pos - 1].span;
                edit.replicate = Some(Replicate {
                    set,
                    picks,
                    span: at.to(end),
                });
            } else if self.eat_word("STRENGTH") {
                if edit.by_similarity {
                    return Err(ParseError::new("STRENGTH given twice", at));
                }
                self.expect_word("BY")?;
                self.expect_word("SIMILARITY")?;
                edit.by_similarity = true;
            } else {
                return Err(self.unexpected_word(
                    "',' and another operation, REPLICATE TO, STRENGTH BY SIMILARITY or ';'",
                    &["REPLICATE", "STRENGTH"],
                ));
            }
        }
        Ok(edit)
    }

    /// `name(targets..., key = value, ...)`.
    fn edit_op(&mut self) -> Result<EditOp, ParseError> {
        let start = self.here();
        let names: Vec<&str> = OPS.iter().map(|o| o.0).collect();
        let Some(&(op, allowed)) = OPS.iter().find(|o| self.is_word(o.0)) else {
            return Err(self.unexpected_word(
                "an edit operation (smooth, filter, waveshape, displace, timewarp, blend, effort, exaggerate)",
                &names,
            ));
        };
        self.pos += 1;
        self.expect_punct('(')?;
        let mut targets = Vec::new();
        let mut params: Vec<(String, Span, Param)> = Vec::new();
        loop {
            let at = self.here();
            let is_param = matches!(
                self.peek_at(1),
                Some(Token {
                    tok: Tok::Punct('='),
                    ..
                })
            );
            if is_param {
                let key = match self.peek().map(|t| &t.tok) {
                    Some(Tok::Word(w)) => w.to_ascii_lowercase(),
                    _ => return Err(self.unexpected("a parameter name")),
                };
                if !allowed.contains(&key.as_str()) {
                    return Err(self.unexpected_word(
                        &format!("a parameter of {op} ({})", allowed.join(", ")),
                        allowed,
                    ));
                }
                if params.iter().any(|p| p.0 == key) {
                    return Err(ParseError::new(format!("{key} given twice"), at));
                }
                self.pos += 2;
                let value = self.param(&key)?;
                params.push((key, at, value));
            } else {
                if !params.is_empty() {
                    return Err(self
                        .unexpected("a parameter (name = value)")
                        .with_note("the channels come first: smooth(arms, legs, sigma = 3)"));
                }
                if op == "timewarp" {
                    return Err(ParseError::new(
                        "timewarp re-times every channel: it takes no channels",
                        at,
                    )
                    .with_note("write timewarp(scale = 1.5) or timewarp(keys = (130: 140))"));
                }
                targets.push(self.name(&format!(
                    "a group, joint or channel glob, or a parameter of {op} ({})",
                    allowed.join(", ")
                ))?);
            }
            if self.eat_punct(')') {
                break;
            }
            self.expect_punct(',')?;
        }
        let end = self.toks[self.pos - 1].span;
        let span = start.to(end);
        let kind = op_kind(op, allowed, params, span)?;
        Ok(EditOp {
            kind,
            targets,
            span,
        })
    }

    fn param(&mut self, key: &str) -> Result<Param, ParseError> {
        Ok(match key {
            "curve" | "keys" => Param::Keys(self.keys("keys")?),
            "bands" => Param::List(self.numbers("a band gain")?),
            "clip" => Param::Clip(self.clip()?),
            "weight" if self.is_punct('(') => Param::Keys(self.keys("weight keys")?),
            _ => {
                let at = self.here();
                Param::Number(self.signed(&format!("a number for {key}"))?, at)
            }
        })
    }
}

/// A parsed parameter value.
enum Param {
    Number(f64, Span),
    Keys(Keys),
    List(Vec<f64>),
    Clip(Clip),
}

/// The operation `op` with its parameters, checked: required ones present, alternatives
/// exclusive, whole numbers where frames are counted.
fn op_kind(
    op: &str,
    allowed: &[&str],
    mut params: Vec<(String, Span, Param)>,
    span: Span,
) -> Result<OpKind, ParseError> {
    let exclusive = matches!(op, "filter" | "waveshape" | "timewarp");
    if exclusive && params.len() != 1 {
        let at = params.get(1).map_or(span, |p| p.1);
        return Err(ParseError::new(
            format!("{op} takes exactly one of {}", allowed.join(", ")),
            at,
        ));
    }
    let mut take = |k: &str| {
        params
            .iter()
            .position(|p| p.0 == k)
            .map(|i| params.remove(i))
    };
    let missing = |k: &str| ParseError::new(format!("{op} needs {k} = ..."), span);
    let number =
        |p: Option<(String, Span, Param)>, k: &str| -> Result<Option<(f64, Span)>, ParseError> {
            match p {
                None => Ok(None),
                Some((_, _, Param::Number(v, at))) => Ok(Some((v, at))),
                Some((_, at, _)) => Err(ParseError::new(format!("{k} takes a number"), at)),
            }
        };
    let whole = |p: Option<(String, Span, Param)>, k: &str| -> Result<Option<u64>, ParseError> {
        match number(p, k)? {
            None => Ok(None),
            Some((v, _)) if v >= 1.0 && v.fract() == 0.0 && v <= 1e6 => Ok(Some(v as u64)),
            Some((v, at)) => Err(ParseError::new(
                format!("{k} is a whole number of frames >= 1, found {v}"),
                at,
            )),
        }
    };
    let keys = |p: Option<(String, Span, Param)>| match p {
        Some((_, _, Param::Keys(k))) => Some(k),
        _ => None,
    };
    Ok(match op {
        "smooth" => OpKind::Smooth(
            number(take("sigma"), "sigma")?
                .ok_or_else(|| missing("sigma"))?
                .0,
        ),
        "filter" => {
            if let Some(w) = whole(take("median"), "median")? {
                OpKind::Median(w)
            } else if let Some(w) = whole(take("average"), "average")? {
                OpKind::Average(w)
            } else {
                OpKind::LowPass(
                    number(take("lowpass"), "lowpass")?
                        .ok_or_else(|| missing("lowpass"))?
                        .0,
                )
            }
        }
        "waveshape" => {
            if let Some((g, _)) = number(take("gain"), "gain")? {
                OpKind::Gain(g)
            } else if let Some((a, _)) = number(take("cubic"), "cubic")? {
                OpKind::Cubic(a)
            } else {
                OpKind::Curve(keys(take("curve")).ok_or_else(|| missing("curve"))?)
            }
        }
        "displace" => OpKind::Displace(keys(take("keys")).ok_or_else(|| missing("keys"))?),
        "timewarp" => {
            if let Some((s, _)) = number(take("scale"), "scale")? {
                OpKind::TimeScale(s)
            } else {
                OpKind::TimeKeys(keys(take("keys")).ok_or_else(|| missing("keys"))?)
            }
        }
        "blend" => {
            let clip = match take("clip") {
                Some((_, _, Param::Clip(c))) => c,
                _ => return Err(missing("clip")),
            };
            let weight = match take("weight") {
                None => None,
                Some((_, _, Param::Number(v, _))) => Some(BlendWeight::Constant(v)),
                Some((_, _, Param::Keys(k))) => Some(BlendWeight::Keys(k)),
                Some((_, at, _)) => {
                    return Err(ParseError::new("weight takes a number or keys", at));
                }
            };
            OpKind::Blend { clip, weight }
        }
        "effort" => {
            let bands = match take("bands") {
                Some((_, _, Param::List(b))) => b,
                _ => {
                    return Err(missing("bands")
                        .with_note("e.g. effort(arms, bands = (1, 1.5, 1.5), timing = 0.9)"));
                }
            };
            OpKind::Effort {
                bands,
                timing: number(take("timing"), "timing")?.map(|t| t.0),
            }
        }
        _ => OpKind::Exaggerate(
            number(take("amount"), "amount")?
                .ok_or_else(|| missing("amount"))?
                .0,
        ),
    })
}
