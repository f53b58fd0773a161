//! The one error type of the crate: what was wrong, where, and a hint.

use crate::span::{Span, caret};

/// A lexing or parsing error.
#[derive(Debug, Clone, PartialEq)]
pub struct ParseError {
    /// What was expected and what was found.
    pub message: String,
    /// The offending bytes.
    pub span: Span,
    /// A hint shown after the carets (`did you mean 'dtw'?`).
    pub note: Option<String>,
}

impl ParseError {
    /// An error without a hint.
    pub fn new(message: impl Into<String>, span: Span) -> ParseError {
        ParseError {
            message: message.into(),
            span,
            note: None,
        }
    }

    /// Adds a hint.
    pub fn with_note(mut self, note: impl Into<String>) -> ParseError {
        self.note = Some(note.into());
        self
    }

    /// The message with the source line and carets under the offending column:
    ///
    /// ```text
    /// error: expected a measure (euclid, dtw, lcss), found 'dwt'
    ///   MATCH walk_02[120:240] WITH dwt
    ///                               ^^^ did you mean 'dtw'?
    /// ```
    ///
    /// In a source of several lines, a `--> line L, column C` line comes first.
    pub fn render(&self, src: &str) -> String {
        let mut out = format!("error: {}\n", self.message);
        if src.trim_end().contains('\n') {
            let (line, col) = self.span.line_col(src);
            out.push_str(&format!("  --> line {line}, column {col}\n"));
        }
        out.push_str(&caret(src, self.span, self.note.as_deref()));
        out
    }
}

impl std::fmt::Display for ParseError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} (at byte {})", self.message, self.span.start)
    }
}

impl std::error::Error for ParseError {}
