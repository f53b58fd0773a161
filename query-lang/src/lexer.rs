//! Tokens of the query language, each with its span.
//!
//! - words: `[A-Za-z_][A-Za-z0-9_]*` (keywords are words, matched case-insensitively by the
//!   parser, so `match` and `MATCH` are the same);
//! - quoted identifiers `"walk 02"` and strings `'take*.bvh'`, a doubled quote standing for
//!   itself (`"say ""hi"""`);
//! - numbers: `12`, `2.5`, `1e-3` (unsigned: a sign is the punctuation `-`, which the parser
//!   accepts where a value may be negative; `--` starts a comment);
//! - punctuation `[ ] : , ( ) = ; % $ -`;
//! - comments from `--` to the end of the line, and whitespace, are skipped.

use crate::error::ParseError;
use crate::span::{Span, shown};

/// What a token is.
#[derive(Debug, Clone, PartialEq)]
pub enum Tok {
    /// A word: a keyword or a bare identifier.
    Word(String),
    /// A `"quoted identifier"`.
    Quoted(String),
    /// A `'string'`.
    Str(String),
    /// A number, with its text.
    Number(f64, String),
    /// One punctuation character.
    Punct(char),
}

impl Tok {
    /// How an error message names the token.
    pub fn describe(&self) -> String {
        match self {
            Tok::Word(w) => format!("'{}'", shown(w)),
            Tok::Quoted(q) => format!("\"{}\"", shown(q)),
            Tok::Str(s) => format!("the string '{}'", shown(s)),
            Tok::Number(_, t) => format!("the number {}", shown(t)),
            Tok::Punct(c) => format!("'{c}'"),
        }
    }
}

/// A token and where it is.
#[derive(Debug, Clone, PartialEq)]
pub struct Token {
    /// The token.
    pub tok: Tok,
    /// Its bytes in the source.
    pub span: Span,
}

/// Longest literal accepted, in bytes: bounds memory on hostile input.
pub const MAX_LITERAL: usize = 4096;

/// Splits `src` into tokens.
pub fn lex(src: &str) -> Result<Vec<Token>, ParseError> {
    let bytes = src.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let c = bytes[i];
        if c.is_ascii_whitespace() {
            i += 1;
        } else if c == b'-' && bytes.get(i + 1) == Some(&b'-') {
            i = src[i..].find('\n').map_or(bytes.len(), |n| i + n);
        } else if c.is_ascii_alphabetic() || c == b'_' {
            let end = scan(bytes, i, |b| b.is_ascii_alphanumeric() || b == b'_');
            if end - i > MAX_LITERAL {
                return Err(ParseError::new(
                    format!("a name is limited to {MAX_LITERAL} bytes"),
                    Span::new(i, end),
                ));
            }
            out.push(token(Tok::Word(src[i..end].to_string()), i, end));
            i = end;
        } else if c.is_ascii_digit()
            || (c == b'.' && bytes.get(i + 1).is_some_and(u8::is_ascii_digit))
        {
            let end = number_end(bytes, i);
            let text = &src[i..end];
            let value: f64 = text.parse().map_err(|_| {
                ParseError::new(
                    format!("'{}' is not a number", shown(text)),
                    Span::new(i, end),
                )
            })?;
            out.push(token(Tok::Number(value, text.to_string()), i, end));
            i = end;
        } else if c == b'"' || c == b'\'' {
            let (text, end) = quoted(src, i)?;
            let tok = if c == b'"' {
                Tok::Quoted(text)
            } else {
                Tok::Str(text)
            };
            out.push(token(tok, i, end));
            i = end;
        } else if b"[]:,()=;%$-".contains(&c) {
            out.push(token(Tok::Punct(c as char), i, i + 1));
            i += 1;
        } else {
            let ch = src[i..].chars().next().unwrap_or('?');
            let e = ParseError::new(
                format!("unexpected character '{ch}'"),
                Span::new(i, i + ch.len_utf8()),
            );
            return Err(if "/\\.*?".contains(ch) {
                e.with_note("file names, paths and globs go in single quotes: 'takes/*.bvh'")
            } else {
                e
            });
        }
    }
    Ok(out)
}

fn token(tok: Tok, start: usize, end: usize) -> Token {
    Token {
        tok,
        span: Span::new(start, end),
    }
}

fn scan(bytes: &[u8], mut i: usize, ok: impl Fn(u8) -> bool) -> usize {
    while i < bytes.len() && ok(bytes[i]) {
        i += 1;
    }
    i
}

/// Digits, an optional fraction, an optional exponent.
fn number_end(bytes: &[u8], i: usize) -> usize {
    let mut j = scan(bytes, i, |b| b.is_ascii_digit());
    if bytes.get(j) == Some(&b'.') {
        j = scan(bytes, j + 1, |b| b.is_ascii_digit());
    }
    if matches!(bytes.get(j), Some(b'e' | b'E')) {
        let k = j + 1 + usize::from(matches!(bytes.get(j + 1), Some(b'+' | b'-')));
        if bytes.get(k).is_some_and(u8::is_ascii_digit) {
            j = scan(bytes, k, |b| b.is_ascii_digit());
        }
    }
    j
}

/// A quoted literal starting at `i` (its quote character doubled inside stands for itself).
fn quoted(src: &str, i: usize) -> Result<(String, usize), ParseError> {
    let q = src.as_bytes()[i] as char;
    let mut text = String::new();
    let mut chars = src[i + 1..].char_indices().peekable();
    while let Some((k, ch)) = chars.next() {
        if ch == q {
            if chars.peek().is_some_and(|&(_, n)| n == q) {
                chars.next();
            } else {
                return Ok((text, i + 1 + k + 1));
            }
        }
        if ch == '\n' {
            break;
        }
        if ch.is_control() && ch != '\t' {
            return Err(ParseError::new(
                format!(
                    "a quoted literal cannot hold the control character {:?}",
                    ch
                ),
                Span::new(i + 1 + k, i + 1 + k + ch.len_utf8()),
            ));
        }
        text.push(ch);
        if text.len() > MAX_LITERAL {
            return Err(ParseError::new(
                format!("a quoted literal is limited to {MAX_LITERAL} bytes"),
                Span::new(i, i + 1),
            ));
        }
    }
    let what = if q == '"' { "identifier" } else { "string" };
    Err(ParseError::new(
        format!("unterminated quoted {what}: no closing {q} on this line"),
        Span::new(i, i + 1),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toks(src: &str) -> Vec<Tok> {
        lex(src).unwrap().into_iter().map(|t| t.tok).collect()
    }

    #[test]
    fn words_literals_numbers_and_comments() {
        assert_eq!(
            toks("MATCH \"walk \"\"02\"\"\"[1:2.5e1] -- note\n IN 'a''b*', x_1 10%;"),
            vec![
                Tok::Word("MATCH".into()),
                Tok::Quoted("walk \"02\"".into()),
                Tok::Punct('['),
                Tok::Number(1.0, "1".into()),
                Tok::Punct(':'),
                Tok::Number(25.0, "2.5e1".into()),
                Tok::Punct(']'),
                Tok::Word("IN".into()),
                Tok::Str("a'b*".into()),
                Tok::Punct(','),
                Tok::Word("x_1".into()),
                Tok::Number(10.0, "10".into()),
                Tok::Punct('%'),
                Tok::Punct(';'),
            ]
        );
    }

    #[test]
    fn bad_input_is_an_error_with_a_span() {
        let e = lex("MATCH 'open").unwrap_err();
        assert_eq!(e.span, Span::new(6, 7));
        let e = lex("MATCH a # b").unwrap_err();
        assert!(e.message.contains("'#'"), "{}", e.message);
        assert_eq!(e.span, Span::new(8, 9));
    }
}
