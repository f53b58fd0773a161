//! `mocapdb shell DB`: an interactive prompt for query-language statements.
//!
//! Statements end with `;` and may span lines (the prompt changes to `...>` until the `;`).
//! Lines starting with `.` are shell commands: `.help`, `.timer on|off`, `.quit`. History is
//! kept in `~/.mocapdb_history`. When stdin is not a terminal the shell reads it as a script,
//! so `mocapdb shell DB < script.mql` works.

use super::CliError;
use super::query::print;
use mocapdb::database::MotionDb;
use rustyline::DefaultEditor;
use rustyline::error::ReadlineError;
use std::path::{Path, PathBuf};
use std::time::Instant;

const HELP: &str = "\
Statements end with ';' and may span lines. For example:
  SHOW MOTIONS;
  MATCH walk_02[120:240] ON rotations WITH dtw(window = 10%) WEIGHTS (arms = 0) LIMIT 5;
  EXPLAIN ANALYZE MATCH walk_02[120:240] EXCLUDE arms WITHIN 0.1;
  IMPORT 'takes/*.bvh';  EXPORT walk_02[0:120] TO 'walk.bvh';
  DESCRIBE walk_02;  SHOW GROUPS walk_02;  RENAME MOTION a TO b;  DELETE MOTION b;
The grammar is in docs/query-language.md.
Shell commands: .help  .timer on|off  .quit";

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

/// Runs the shell until `.quit` or end of input.
pub fn run(db: &Path) -> Result<(), CliError> {
    let path = db;
    let db = MotionDb::open_or_create(path)?;
    let mut rl = DefaultEditor::new()
        .map_err(|e| CliError::Message(format!("cannot start the line editor: {e}")))?;
    let history = history_path();
    if let Some(h) = &history {
        let _ = rl.load_history(h);
    }
    println!(
        "mocapdb shell on {} ({} motions). Statements end with ';'. .help for help, .quit to leave.",
        path.display(),
        db.names()?.len()
    );
    let (mut buffer, mut timer) = (String::new(), false);
    loop {
        let prompt = if buffer.is_empty() {
            "mocapdb> "
        } else {
            "    ...> "
        };
        let line = match rl.readline(prompt) {
            Ok(l) => l,
            Err(ReadlineError::Interrupted) => {
                buffer.clear();
                continue;
            }
            Err(ReadlineError::Eof) => break,
            Err(e) => return Err(CliError::Message(format!("reading input: {e}"))),
        };
        let trimmed = line.trim();
        if buffer.is_empty() && trimmed.starts_with('.') {
            let _ = rl.add_history_entry(trimmed);
            match trimmed {
                ".quit" | ".exit" => break,
                ".help" => println!("{HELP}"),
                ".timer on" => timer = true,
                ".timer off" => timer = false,
                other => eprintln!("error: unknown shell command '{other}' (.help lists them)"),
            }
            continue;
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
        let clock = Instant::now();
        if let Err(e) = db.execute_each(&buffer, print) {
            eprintln!("error: {e}");
        }
        if timer {
            println!("({:.1} ms)", clock.elapsed().as_secs_f64() * 1e3);
        }
        buffer.clear();
    }
    if !buffer.trim().is_empty() {
        eprintln!("warning: the last statement had no ';' and was not run");
    }
    if let Some(h) = &history {
        let _ = rl.save_history(h);
    }
    Ok(())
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
