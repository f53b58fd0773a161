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

/// Lines up to this many characters are shown whole.
const MAX_LINE: usize = 160;
/// Characters of context shown on each side of the offending bytes of a longer line.
const CONTEXT: usize = 60;
/// Carets drawn at most (a longer span gets these and `...`).
const MAX_CARETS: usize = 40;

/// The line holding `span` and a caret line under it, indented by two spaces:
///
/// ```text
///   MATCH walk_02[120:240] WITH dwt
///                               ^^^ did you mean 'dtw'?
/// ```
///
/// A line longer than `MAX_LINE` is cut to `CONTEXT` characters around the span (`...` marks the cuts), and
/// control characters show as `?`, so a hostile megabyte of input gives a short message.
pub fn caret(src: &str, span: Span, note: Option<&str>) -> String {
    let start = floor_char(src, span.start);
    let line_start = src[..start].rfind('\n').map_or(0, |i| i + 1);
    let line_end = src[start..].find('\n').map_or(src.len(), |i| start + i);
    let line: Vec<char> = src[line_start..line_end]
        .trim_end_matches('\r')
        .chars()
        .map(|c| if c.is_control() && c != '\t' { '?' } else { c })
        .collect();
    let pad = src[line_start..start].chars().count();
    let end = floor_char(src, span.end.clamp(start, line_end.max(start)));
    let width = src[start..end].chars().count().max(1);
    let (from, to) = if line.len() <= MAX_LINE {
        (0, line.len())
    } else {
        (
            pad.saturating_sub(CONTEXT),
            (pad + width.min(MAX_CARETS) + CONTEXT).min(line.len()),
        )
    };
    let mut shown: String = line[from.min(to)..to].iter().collect();
    let mut lead = pad - from;
    if from > 0 {
        shown.insert_str(0, "...");
        lead += 3;
    }
    if to < line.len() {
        shown.push_str("...");
    }
    let mut out = format!(
        "  {shown}\n  {}{}",
        " ".repeat(lead),
        "^".repeat(width.min(MAX_CARETS))
    );
    if width > MAX_CARETS {
        out.push_str("...");
    }
    if let Some(n) = note {
        out.push(' ');
        out.push_str(n);
    }
    out
}

/// Characters of a token an error message repeats.
const MAX_TOKEN: usize = 40;

/// `text` as an error message shows it: at most `MAX_TOKEN` characters, then `...` and
/// the length, control characters as `?`.
pub fn shown(text: &str) -> String {
    let n = text.chars().count();
    let mut s: String = text
        .chars()
        .take(MAX_TOKEN)
        .map(|c| if c.is_control() { '?' } else { c })
        .collect();
    if n > MAX_TOKEN {
        s.push_str(&format!("... ({n} characters)"));
    }
    s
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

    #[test]
    fn long_lines_and_tokens_are_cut() {
        let src = format!("MATCH {}x WITH dtw", "\0".repeat(1 << 20));
        let at = src.find('x').unwrap_or(0);
        let c = caret(&src, Span::new(at, at + 1), Some("here"));
        assert!(c.len() < 200, "{c}");
        let lines: Vec<&str> = c.lines().collect();
        assert_eq!(lines[0].find('x'), lines[1].find('^'), "{c}");
        assert!(lines[0].starts_with("  ...???"), "{c}");
        let long = "a".repeat(5000);
        assert_eq!(
            shown(&long),
            format!("{}... (5000 characters)", "a".repeat(40))
        );
        let c = caret(&long, Span::new(0, 5000), None);
        assert!(c.len() < 200 && c.ends_with("^..."), "{c}");
    }
}
