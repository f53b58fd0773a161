//! Byte ranges into the source text, and the caret display of errors that point at them.

/// A half-open byte range `[start, end)` of the source.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Span {
    /// First byte.
    pub start: usize,
    /// One past the last byte.
    pub end: usize,
}

impl Span {
    /// A span.
    pub fn new(start: usize, end: usize) -> Span {
        Span { start, end }
    }

    /// The smallest span covering both.
    pub fn to(self, other: Span) -> Span {
        Span::new(self.start.min(other.start), self.end.max(other.end))
    }

    /// 1-based line and column (in characters) of the span's start in `src`.
    pub fn line_col(&self, src: &str) -> (usize, usize) {
        let start = floor_char(src, self.start);
        let before = &src[..start];
        let line = before.matches('\n').count() + 1;
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        (line, src[line_start..start].chars().count() + 1)
    }
}

/// The largest char boundary at or below `i` (clamped to the text).
fn floor_char(src: &str, i: usize) -> usize {
    let mut i = i.min(src.len());
    while !src.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// The line holding `span` and a caret line under it, indented by two spaces:
///
/// ```text
///   MATCH walk_02[120:240] WITH dwt
///                               ^^^ did you mean 'dtw'?
/// ```
pub fn caret(src: &str, span: Span, note: Option<&str>) -> String {
    let start = floor_char(src, span.start);
    let line_start = src[..start].rfind('\n').map_or(0, |i| i + 1);
    let line_end = src[start..].find('\n').map_or(src.len(), |i| start + i);
    let line = src[line_start..line_end].trim_end_matches('\r');
    let pad = src[line_start..start].chars().count();
    let end = floor_char(src, span.end.clamp(start, line_end.max(start)));
    let width = src[start..end].chars().count().max(1);
    let mut out = format!("  {line}\n  {}{}", " ".repeat(pad), "^".repeat(width));
    if let Some(n) = note {
        out.push(' ');
        out.push_str(n);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_col_and_caret_count_characters() {
        let src = "SHOW MOTIONS;\nMATCH \"wälk\"[0:4] WITH dwt";
        let at = src.find("dwt").unwrap_or(0);
        let span = Span::new(at, at + 3);
        assert_eq!(span.line_col(src), (2, 24));
        let want = format!(
            "  MATCH \"wälk\"[0:4] WITH dwt\n  {}^^^ did you mean 'dtw'?",
            " ".repeat(23)
        );
        assert_eq!(caret(src, span, Some("did you mean 'dtw'?")), want);
        // A span at the very end (an unexpected end of input) still gets one caret.
        let end = Span::new(src.len(), src.len());
        assert!(caret(src, end, None).ends_with('^'));
    }
}
