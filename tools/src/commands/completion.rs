//! Tab completion in the shell, from the grammar's context: after `ON` the feature spaces,
//! after `WITH` the measures, inside `WEIGHTS (` or an edit operation's parentheses the body
//! groups and the joints of the statement's motion, where a motion goes its names (quoted
//! when the grammar needs it: `"07_01"`), at the start of a line the statements and the
//! dot-commands. Anywhere else, the keywords.

use mocapdb::database::MotionDb;
use mocapdb::query::parser;
use rustyline::completion::Completer;
use rustyline::highlight::Highlighter;
use rustyline::hint::Hinter;
use rustyline::validate::Validator;
use rustyline::{Context, Helper};
use std::collections::HashMap;

const DOT_COMMANDS: &[&str] = &[
    ".help", ".mode", ".timer", ".read", ".open", ".render", ".quit", ".exit",
];
const SPACES: &[&str] = &["angles", "rotations", "positions", "body"];
const MEASURES: &[&str] = &["euclid", "dtw", "lcss"];
const SHOWN: &[&str] = &["MOTIONS", "SKELETONS", "GROUPS"];

/// What the completer knows of the database, read once when the shell opens it.
pub struct Completion {
    /// The database state (commit) this was read at.
    txn: u64,
    names: Vec<String>,
    /// For each motion, the index of its skeleton's joint names in `joints`.
    skeleton_of: HashMap<String, usize>,
    joints: Vec<Vec<String>>,
}

/// A piece of the line before the word being completed.
#[derive(Debug, Clone, PartialEq)]
enum Piece {
    Word(String),
    Quoted(String),
    Punct(char),
}

impl Piece {
    fn is_word(&self, w: &str) -> bool {
        matches!(self, Piece::Word(x) if x.eq_ignore_ascii_case(w))
    }
}

/// Splits `text` into pieces; an unclosed quote runs to the end.
fn pieces(text: &str) -> Vec<Piece> {
    let mut out = Vec::new();
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        if c.is_whitespace() {
            continue;
        }
        if c == '"' || c == '\'' {
            let mut s = String::new();
            while let Some(d) = chars.next() {
                if d == c {
                    if chars.peek() == Some(&c) {
                        chars.next();
                    } else {
                        break;
                    }
                }
                s.push(d);
            }
            out.push(Piece::Quoted(s));
        } else if c.is_alphanumeric() || c == '_' || c == '.' {
            let mut s = String::from(c);
            while let Some(&d) = chars.peek() {
                if !(d.is_alphanumeric() || d == '_' || d == '.' || d == '*' || d == '-') {
                    break;
                }
                s.push(d);
                chars.next();
            }
            out.push(Piece::Word(s));
        } else {
            out.push(Piece::Punct(c));
        }
    }
    out
}

/// What may go where the cursor is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Slot {
    Statement {
        line_start: bool,
    },
    Space,
    Measure,
    MeasureParam,
    Motion,
    /// A motion where `IN` also takes `TAG 'x'` or `OTHER MOTIONS`.
    Scope,
    Show,
    Operation,
    /// A body group or joint of the statement's motion (and, in an edit operation, its
    /// parameters).
    Part {
        operation: bool,
    },
    /// These keywords only.
    Fixed(&'static [&'static str]),
    Keyword,
}

/// The slot after `before` (the pieces of the current statement).
fn slot(before: &[Piece], line_start: bool) -> Slot {
    let Some(prev) = before.last() else {
        return Slot::Statement { line_start };
    };
    // Open parentheses decide first: WEIGHTS ( ..., dtw( ..., smooth( ...
    if matches!(prev, Piece::Punct('(' | ','))
        && let Some(opener) = open_paren(before)
    {
        return paren_slot(before, opener);
    }
    let statement = before.first();
    let is = |w: &str| prev.is_word(w);
    if is("ON") {
        Slot::Space
    } else if is("WITH") {
        Slot::Measure
    } else if is("SHOW") {
        Slot::Show
    } else if is("IN") {
        Slot::Scope
    } else if is("OTHER") {
        Slot::Fixed(&["MOTIONS"])
    } else if is("NOT") {
        Slot::Fixed(&["IN"])
    } else if is("SET") || (matches!(prev, Piece::Punct(',')) && after_set(before)) {
        Slot::Operation
    } else if [
        "MATCH", "DESCRIBE", "RENDER", "EDIT", "EXPORT", "OF", "TAG", "UNTAG",
    ]
    .iter()
    .any(|w| is(w))
        || (is("MOTION") && statement.is_some_and(|s| s.is_word("DELETE") || s.is_word("RENAME")))
        || (matches!(prev, Piece::Punct(',')) && in_list(before))
    {
        Slot::Motion
    } else {
        Slot::Keyword
    }
}

/// The slot inside the parentheses opened at `before[opener]`, by the word before them.
fn paren_slot(before: &[Piece], opener: usize) -> Slot {
    let word = |k: usize| {
        before.get(k).and_then(|p| match p {
            Piece::Word(w) => Some(w.to_ascii_lowercase()),
            _ => None,
        })
    };
    let head = opener.checked_sub(1).and_then(word);
    let head2 = opener.checked_sub(2).and_then(word);
    match head.as_deref() {
        Some("dtw" | "lcss") => Slot::MeasureParam,
        Some("weights") => Slot::Part { operation: false },
        Some("only") if head2.as_deref() == Some("weights") => Slot::Part { operation: false },
        Some(op) if parser::OPS.iter().any(|(o, _)| *o == op) => Slot::Part { operation: true },
        _ => Slot::Keyword,
    }
}

/// The index of the innermost unclosed `(` in `before`.
fn open_paren(before: &[Piece]) -> Option<usize> {
    let mut depth = 0usize;
    for (k, p) in before.iter().enumerate().rev() {
        match p {
            Piece::Punct(')') => depth += 1,
            Piece::Punct('(') if depth == 0 => return Some(k),
            Piece::Punct('(') => depth -= 1,
            _ => {}
        }
    }
    None
}

/// True when the last keyword before the cursor is `IN` (a list of scopes).
fn in_list(before: &[Piece]) -> bool {
    before
        .iter()
        .rev()
        .find_map(|p| match p {
            Piece::Word(w) if is_keyword(w) => Some(w.eq_ignore_ascii_case("IN")),
            _ => None,
        })
        .unwrap_or(false)
}

fn is_keyword(w: &str) -> bool {
    mocapdb::query_keywords().contains(&w.to_ascii_uppercase().as_str())
}

/// True when the cursor follows `SET op(...),` at parenthesis depth 0.
fn after_set(before: &[Piece]) -> bool {
    let mut depth = 0i32;
    for p in before.iter().rev() {
        match p {
            Piece::Punct(')') => depth += 1,
            Piece::Punct('(') => depth -= 1,
            Piece::Word(w) if depth == 0 && w.eq_ignore_ascii_case("SET") => return true,
            Piece::Word(w) if depth == 0 && is_keyword(w) => return false,
            _ => {}
        }
    }
    false
}

/// `name` as the grammar takes it: bare when it is a word that is not a keyword, else in
/// double quotes (a `"` inside doubled).
pub fn as_name(name: &str) -> String {
    let bare = name.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_')
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        && !is_keyword(name);
    if bare {
        name.to_string()
    } else {
        format!("\"{}\"", name.replace('"', "\"\""))
    }
}

impl Completion {
    /// Reads the motion names and each skeleton's joints.
    pub fn new(db: &MotionDb) -> Completion {
        let txn = current_txn(db);
        let mut skeleton_of = HashMap::new();
        let mut joints = Vec::new();
        for (k, g) in db
            .skeleton_groups()
            .unwrap_or_default()
            .into_iter()
            .enumerate()
        {
            for m in g.motions {
                skeleton_of.insert(m, k);
            }
            joints.push(g.skeleton.joints().iter().map(|j| j.name.clone()).collect());
        }
        Completion {
            txn,
            names: db.names().unwrap_or_default(),
            skeleton_of,
            joints,
        }
    }

    /// False once a commit (of this process or another) may have changed the names.
    pub fn is_current(&self, db: &MotionDb) -> bool {
        self.txn == current_txn(db)
    }

    /// The joint names of the motion the statement is about (after MATCH or EDIT).
    fn statement_joints(&self, before: &[Piece]) -> &[String] {
        let motion = before.windows(2).find_map(|w| match (&w[0], &w[1]) {
            (p, Piece::Word(m) | Piece::Quoted(m)) if p.is_word("MATCH") || p.is_word("EDIT") => {
                Some(m.as_str())
            }
            _ => None,
        });
        motion
            .and_then(|m| self.skeleton_of.get(m))
            .map_or(&[], |&k| self.joints[k].as_slice())
    }

    /// Candidates for the word before byte `pos` of `line`, and where that word starts.
    /// Matching is case-insensitive; keywords keep the case the user started typing in.
    pub fn candidates(&self, line: &str, pos: usize) -> (usize, Vec<String>) {
        let mut pos = pos.min(line.len());
        while !line.is_char_boundary(pos) {
            pos -= 1;
        }
        let head = &line[..pos];
        let (start, word) = current_word(head);
        // Only the current statement matters: the pieces after the last `;`.
        let all = pieces(&head[..start]);
        let from = all
            .iter()
            .rposition(|p| *p == Piece::Punct(';'))
            .map_or(0, |k| k + 1);
        let before = &all[from..];
        let line_start = all.is_empty();
        let slot = slot(before, line_start);
        let typed = word.trim_start_matches(['"', '\'']);
        let lower = typed.chars().next().is_some_and(char::is_lowercase);
        let keyword_case = |w: &str| {
            if lower {
                w.to_lowercase()
            } else {
                w.to_string()
            }
        };
        let mut out: Vec<String> = match slot {
            Slot::Statement { line_start } => {
                let mut v: Vec<String> =
                    parser::STATEMENTS.iter().map(|w| keyword_case(w)).collect();
                if line_start {
                    v.extend(DOT_COMMANDS.iter().map(|w| w.to_string()));
                }
                v
            }
            Slot::Space => words(SPACES),
            Slot::Measure => words(MEASURES),
            Slot::MeasureParam => words(&["window", "epsilon"]),
            Slot::Show => SHOWN.iter().map(|w| keyword_case(w)).collect(),
            Slot::Operation => parser::OPS.iter().map(|(op, _)| op.to_string()).collect(),
            Slot::Part { operation } => {
                let mut v: Vec<String> = mocapdb::features::body_parts::GROUP_NAMES
                    .iter()
                    .map(|g| g.to_string())
                    .collect();
                v.extend(self.statement_joints(before).iter().map(|j| as_name(j)));
                if operation {
                    v.extend(
                        parser::OPS
                            .iter()
                            .flat_map(|(_, params)| params.iter().map(|p| p.to_string())),
                    );
                }
                v
            }
            Slot::Motion => self.names.iter().map(|n| as_name(n)).collect(),
            Slot::Scope => {
                let mut v: Vec<String> = self.names.iter().map(|n| as_name(n)).collect();
                v.extend(["OTHER", "TAG"].iter().map(|w| keyword_case(w)));
                v
            }
            Slot::Fixed(list) => list.iter().map(|w| keyword_case(w)).collect(),
            Slot::Keyword => mocapdb::query_keywords()
                .iter()
                .map(|w| keyword_case(w))
                .collect(),
        };
        let wanted = typed.to_lowercase();
        out.retain(|c| {
            let c = c.trim_start_matches('"').to_lowercase();
            c.starts_with(&wanted) && c.trim_end_matches('"') != wanted
        });
        if word.is_empty() && slot == Slot::Keyword {
            out.clear(); // no guess from nothing
        }
        out.sort();
        out.dedup();
        (start, out)
    }
}

impl Completer for Completion {
    type Candidate = String;

    fn complete(
        &self,
        line: &str,
        pos: usize,
        _: &Context<'_>,
    ) -> rustyline::Result<(usize, Vec<String>)> {
        Ok(self.candidates(line, pos))
    }
}

impl Hinter for Completion {
    type Hint = String;
}
impl Highlighter for Completion {}
impl Validator for Completion {}
impl Helper for Completion {}

/// The newest committed transaction of `db`.
fn current_txn(db: &MotionDb) -> u64 {
    db.storage().begin_read().meta().txn_id
}

fn words(list: &[&str]) -> Vec<String> {
    list.iter().map(|w| w.to_string()).collect()
}

/// The word the cursor is in: from after the last separator, an opening quote included.
fn current_word(head: &str) -> (usize, &str) {
    let start = head
        .char_indices()
        .rev()
        .find(|&(_, c)| !(c.is_alphanumeric() || "_.*-\"'".contains(c)))
        .map_or(0, |(i, c)| i + c.len_utf8());
    (start, &head[start..])
}

#[cfg(test)]
mod tests {
    use super::*;
    use mocapdb::synthetic;

    fn db() -> MotionDb {
        let db = MotionDb::in_memory().unwrap();
        let take = synthetic::generate(&synthetic::Config {
            seconds: 2.0,
            ..Default::default()
        });
        let m = &take.motion;
        let all = mocapdb::FrameRange {
            start: 0,
            end: m.frame_count(),
        };
        for name in [
            "walk",
            "07_01",
            "07_02",
            "dataset-1_bow_normal_001",
            "match",
        ] {
            db.insert(&m.slice(all, name).unwrap()).unwrap();
        }
        db
    }

    /// Each line of `golden/completion.txt` that starts with `> ` is a line typed up to the
    /// cursor; the line after it holds the candidates, space-separated (`-` for none).
    /// `MOCAPDB_BLESS=1` rewrites the file from what the completer offers.
    #[test]
    fn completion_offers_what_the_grammar_allows_at_the_cursor() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/completion.txt");
        let text = std::fs::read_to_string(&path).unwrap();
        let c = Completion::new(&db());
        let mut blessed = String::new();
        let mut failures = Vec::new();
        let mut lines = text.lines().peekable();
        while let Some(line) = lines.next() {
            let Some(input) = line.strip_prefix("> ") else {
                continue;
            };
            let want = lines.next().unwrap_or_default();
            let (_, got) = c.candidates(input, input.len());
            let got = if got.is_empty() {
                "-".to_string()
            } else {
                got.join(" ")
            };
            if got != want {
                failures.push(format!("{input:?}: want {want:?}, got {got:?}"));
            }
            blessed.push_str(&format!("> {input}\n{got}\n"));
        }
        if std::env::var_os("MOCAPDB_BLESS").is_some() {
            std::fs::write(&path, blessed).unwrap();
            return;
        }
        assert!(failures.is_empty(), "{}", failures.join("\n"));
    }

    #[test]
    fn a_commit_makes_the_completer_stale_and_reading_nothing_does_not() {
        let db = db();
        let c = Completion::new(&db);
        db.execute_text("SHOW MOTIONS; MATCH walk[0:30] LIMIT 1")
            .unwrap();
        assert!(c.is_current(&db));
        db.execute_text("RENAME MOTION walk TO stroll").unwrap();
        assert!(!c.is_current(&db));
        assert!(Completion::new(&db).candidates("DESCRIBE st", 11).1 == ["stroll"]);
    }

    #[test]
    fn the_replaced_word_starts_after_the_separator_and_takes_an_opening_quote() {
        let c = Completion::new(&db());
        assert_eq!(
            c.candidates("MATCH \"07", 9),
            (6, vec!["\"07_01\"".into(), "\"07_02\"".into()])
        );
        assert_eq!(
            c.candidates("match walk[0:9] on rot", 22),
            (19, vec!["rotations".into()])
        );
        // A multi-byte separator before the word must not split a character.
        assert_eq!(
            c.candidates("MATCH walk —lim", "MATCH walk —lim".len()).1,
            ["limit"]
        );
        assert_eq!(as_name("07_01"), "\"07_01\"");
        assert_eq!(as_name("walk"), "walk");
        assert_eq!(as_name("limit"), "\"limit\"");
        assert_eq!(as_name("say \"hi\""), "\"say \"\"hi\"\"\"");
    }
}
