//! `mocapdb shell DB`: an interactive prompt for query-language statements.
//!
//! Statements end with `;` and may span lines (the prompt changes to `...>` until the `;`).
//! Lines starting with `.` are shell commands: `.help`, `.mode table|json|csv`,
//! `.timer on|off`, `.read FILE`, `.open DB`, `.render [what]`, `.quit`. History is kept in
//! `~/.mocapdb_history`. When stdin is not a terminal the shell runs it as a script: no banner,
//! no prompts, and the first error ends it with exit code 1. `-c "stmt"` runs one.

use super::CliError;
use super::completion::Completion;
use super::output::Format;
use super::query::run_on;
use mocapdb::database::MotionDb;
use mocapdb::execute::Session;
use rustyline::Editor;
use rustyline::error::ReadlineError;
use rustyline::history::DefaultHistory;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

const HELP: &str = "\
Statements end with ';' and may span lines. For example:
  SHOW MOTIONS;
  MATCH walk_02[120:240] ON rotations WITH dtw(window = 10%) WEIGHTS (arms = 0) LIMIT 5;
  EXPLAIN ANALYZE MATCH walk_02[120:240] EXCLUDE arms WITHIN 0.1;
  MATCH walk_02[120:240] IN OTHER MOTIONS WITHIN 2 CLOSE;  ... IN TAG 'walk' NOT IN 'run_*';
Scores are in the space's unit (printed with each result); WITHIN 2 CLOSE counts in close scores.
  IMPORT 'takes/*.bvh';  EXPORT walk_02[0:120] TO 'walk.bvh';
  EXPORT $last TO 'matches/';  (a BVH per match, motion_start_end.bvh; 'matches/*.glb': GLBs)
Names that start with a digit or hold - are quoted: MATCH \"07_01\"[0:100];
  DESCRIBE walk_02;  SHOW GROUPS walk_02;  RENAME MOTION a TO b;  DELETE MOTION b;
  DELETE MOTION '07_*';  (a quoted glob: lists the motions and asks first)
  TAG walk_02 'walk', 'cmu';  TAG '07_*' 'walk';  UNTAG walk_02 'cmu';  (SHOW MOTIONS lists tags)
  EDIT walk_02[120:240] SET smooth(arms, sigma = 3), displace(legs, keys = (150: 8))
    REPLICATE TO $last[1,3] STRENGTH BY SIMILARITY;  HISTORY;  UNDO;
Edit operations: smooth(sigma) filter(median|average|lowpass) waveshape(gain|cubic|curve)
  displace(keys) timewarp(scale|keys) blend(clip, weight) effort(bands, timing) exaggerate(amount)
The grammar is in docs/query-language.md.
  RENDER $last TO 'matches.png' FRAMES 5 CHANNELS legs;  RENDER $last TO 'matches.gif';  RENDER EDIT;
Shell commands: .help  .mode table|json|csv  .timer on|off  .read FILE  .open DB
  .render [what] (RENDER what, $last by default: writes the picture, prints its path)
  .quit .exit exit quit (or Ctrl-D) leave; a line without ';' before a dot-command is dropped";

fn history_path() -> Option<PathBuf> {
    std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".mocapdb_history"))
}

/// True once `buffer` holds a complete statement: a `;` outside quotes and comments.
fn complete(buffer: &str) -> bool {
    let (mut quote, mut last_semicolon) = (None, false);
    let mut chars = buffer.chars().peekable();
    while let Some(c) = chars.next() {
        match (quote, c) {
            (Some(q), c) if c == q => quote = None,
            (Some(_), _) => {}
            (None, '\'' | '"') => quote = Some(c),
            (None, '-') if chars.peek() == Some(&'-') => {
                // A comment: skip to the end of the line.
                for c in chars.by_ref() {
                    if c == '\n' {
                        break;
                    }
                }
                continue;
            }
            (None, ';') => last_semicolon = true,
            (None, c) if !c.is_whitespace() => last_semicolon = false,
            _ => {}
        }
    }
    last_semicolon && quote.is_none()
}

/// The shell's state between lines.
struct Shell {
    db: MotionDb,
    path: PathBuf,
    mode: Format,
    timer: bool,
    /// Result sets, kept until `.open` switches databases.
    results: Session,
    /// Set by `.open`: completion must learn the new motion names.
    reopened: bool,
}

impl Shell {
    /// Runs complete statements; errors are printed, and returned for script mode.
    fn statements(&mut self, text: &str) -> Result<(), CliError> {
        let clock = Instant::now();
        // A Ctrl-C from now on cancels this statement; the session and its result sets stay.
        super::clear_interrupt();
        let r = run_on(&self.db, &mut self.results, text, self.mode);
        if let Err(e) = &r {
            eprintln!("error: {e}");
        }
        if self.timer {
            println!("({:.1} ms)", clock.elapsed().as_secs_f64() * 1e3);
        }
        r.map_err(|_| CliError::Exit(1))
    }

    /// A `.command`; `Ok(false)` means quit.
    fn dot(&mut self, line: &str) -> Result<bool, CliError> {
        let (cmd, arg) = line
            .split_once(' ')
            .map_or((line, ""), |(c, a)| (c, a.trim()));
        match cmd {
            ".quit" | ".exit" => return Ok(false),
            ".help" => println!("{HELP}"),
            ".timer" if arg == "on" || arg == "off" => self.timer = arg == "on",
            ".mode" => match Format::parse(arg) {
                Some(f) => self.mode = f,
                None => return fail(format!(".mode takes table, json or csv, not '{arg}'")),
            },
            ".read" if !arg.is_empty() => match std::fs::read_to_string(arg) {
                Ok(text) => self.statements(&text)?,
                Err(e) => return fail(format!("{arg}: {e}")),
            },
            // Writes the picture and prints its path; it opens no viewer.
            ".render" => {
                let what = if arg.is_empty() { "$last" } else { arg };
                self.statements(&format!("RENDER {what}"))?;
            }
            ".open" if !arg.is_empty() => match super::open_db(Path::new(arg)) {
                Ok(db) => {
                    self.db = db;
                    self.path = PathBuf::from(arg);
                    self.results = Session::new();
                    self.reopened = true;
                    println!("opened {arg}");
                }
                Err(e) => return fail(format!("{arg}: {e}")),
            },
            _ => return fail(format!("unknown shell command '{line}' (.help lists them)")),
        }
        Ok(true)
    }
}

fn fail(message: String) -> Result<bool, CliError> {
    eprintln!("error: {message}");
    Err(CliError::Exit(1))
}

/// Runs the shell until `.quit` or end of input (or, with `command`, runs that and exits).
pub fn run(db: &Path, command: Option<&str>) -> Result<(), CliError> {
    let mut session = Shell {
        db: super::open_db(db)?,
        path: db.to_path_buf(),
        mode: Format::Table,
        timer: false,
        results: Session::new(),
        reopened: false,
    };
    if let Some(c) = command {
        return session.statements(c);
    }
    let script = !std::io::stdin().is_terminal();
    // Signals stay on in the line editor's raw mode, so Ctrl-C during a statement reaches
    // the interrupt flag (super::interrupt) and cancels it; at the prompt it is ignored.
    let config = rustyline::Config::builder().enable_signals(true).build();
    let mut rl: Editor<Completion, DefaultHistory> = Editor::with_config(config)
        .map_err(|e| CliError::Message(format!("cannot start the line editor: {e}")))?;
    rl.set_helper(Some(Completion::new(&session.db)));
    let history = history_path().filter(|_| !script);
    if let Some(h) = &history {
        let _ = rl.load_history(h);
    }
    if !script {
        println!(
            "mocapdb shell on {} ({} motions). Statements end with ';'. .help for help, .quit to leave.",
            session.path.display(),
            session.db.names()?.len()
        );
    }
    let mut buffer = String::new();
    loop {
        let prompt = match (script, buffer.is_empty()) {
            (true, _) => "",
            (false, true) => "mocapdb> ",
            (false, false) => "    ...> ",
        };
        super::at_prompt(true);
        let read = rl.readline(prompt);
        super::at_prompt(false);
        let line = match read {
            Ok(l) => l,
            Err(ReadlineError::Interrupted) => {
                buffer.clear();
                continue;
            }
            Err(ReadlineError::Eof) => break,
            Err(e) => return Err(CliError::Message(format!("reading input: {e}"))),
        };
        let trimmed = line.trim();
        let word = trimmed.trim_end_matches(';').trim();
        if buffer.is_empty()
            && (word.eq_ignore_ascii_case("exit") || word.eq_ignore_ascii_case("quit"))
        {
            break;
        }
        if !buffer.trim().is_empty() && trimmed.starts_with('.') {
            // `clear` then `.help`: the unfinished line would otherwise swallow the command.
            eprintln!(
                "warning: '{}' has no ';', so it was not run and is dropped; {trimmed} runs now",
                buffer.trim()
            );
            buffer.clear();
        }
        if buffer.is_empty() && trimmed.starts_with('.') {
            let _ = rl.add_history_entry(trimmed);
            match session.dot(trimmed) {
                Ok(true) => {
                    if std::mem::take(&mut session.reopened) {
                        rl.set_helper(Some(Completion::new(&session.db)));
                    }
                    continue;
                }
                Ok(false) => break,
                Err(e) if script => return Err(e),
                Err(_) => continue,
            }
        }
        if trimmed.is_empty() && buffer.is_empty() {
            continue;
        }
        buffer.push_str(&line);
        buffer.push('\n');
        if !complete(&buffer) {
            continue;
        }
        let _ = rl.add_history_entry(buffer.trim_end());
        // Saved now, not only at a clean exit: a killed session keeps what was typed.
        if let Some(h) = &history {
            let _ = rl.save_history(h);
        }
        if !script && !confirm_deletes(&mut rl, &session.db, &buffer) {
            println!("nothing deleted");
            buffer.clear();
            continue;
        }
        let r = session.statements(&buffer);
        // Statements may have imported, renamed or deleted motions: read them again then.
        if !rl.helper().is_some_and(|c| c.is_current(&session.db)) {
            rl.set_helper(Some(Completion::new(&session.db)));
        }
        buffer.clear();
        if script {
            r?;
        }
    }
    if !buffer.trim().is_empty() {
        eprintln!("warning: the last statement had no ';' and was not run");
        if script {
            return Err(CliError::Exit(1));
        }
    }
    if let Some(h) = &history {
        let _ = rl.save_history(h);
    }
    Ok(())
}

/// At the prompt, `DELETE MOTION '07_*'` asks first: "delete 12 motion(s) matching '07_*'?
/// [y/N]". True when the statements may run (no such delete, or every one confirmed).
fn confirm_deletes(
    rl: &mut rustyline::Editor<Completion, rustyline::history::DefaultHistory>,
    db: &MotionDb,
    text: &str,
) -> bool {
    let Ok(statements) = mocapdb::query::parse_script(text) else {
        return true; // the parse error is reported when the statements run
    };
    for s in statements {
        let mocapdb::query::Statement::DeleteMatching(glob) = s else {
            continue;
        };
        let names = db.names_matching(&glob).unwrap_or_default();
        if names.is_empty() {
            continue; // the statement reports that nothing matches
        }
        let shown: Vec<&str> = names.iter().take(8).map(String::as_str).collect();
        let more = if names.len() > 8 { ", ..." } else { "" };
        println!(
            "'{glob}' matches {}: {}{more}",
            names.len(),
            shown.join(", ")
        );
        let prompt = format!("delete {} motion(s) matching '{glob}'? [y/N] ", names.len());
        let yes = rl
            .readline(&prompt)
            .is_ok_and(|a| matches!(a.trim().to_ascii_lowercase().as_str(), "y" | "yes"));
        if !yes {
            return false;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::complete;

    #[test]
    fn a_statement_is_complete_at_a_semicolon_outside_quotes_and_comments() {
        assert!(complete("SHOW MOTIONS;"));
        assert!(complete("MATCH a[0:9]\n  LIMIT 3;  \n"));
        assert!(!complete("MATCH a[0:9]"));
        assert!(!complete("IMPORT 'a;b"));
        assert!(complete("IMPORT 'a;b';"));
        assert!(!complete("MATCH a[0:9] -- done;"));
        assert!(!complete("SHOW MOTIONS; MATCH a[0:9]"));
    }
}
