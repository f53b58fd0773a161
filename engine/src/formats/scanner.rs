//! A whitespace tokenizer over bytes that tracks line and column, shared by the readers.
//!
//! Lines end at `\n`, `\r\n` or a lone `\r`; tabs and any other ASCII whitespace separate
//! tokens. Columns are 1-based byte offsets within the line.

/// One token and where it starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Token<'a> {
    /// The token's bytes.
    pub text: &'a [u8],
    /// 1-based line.
    pub line: usize,
    /// 1-based column.
    pub column: usize,
}

impl Token<'_> {
    /// The token as text (lossy for invalid UTF-8).
    pub fn as_str(&self) -> std::borrow::Cow<'_, str> {
        String::from_utf8_lossy(self.text)
    }

    /// Case-insensitive comparison with a keyword.
    pub fn is(&self, keyword: &str) -> bool {
        self.text.eq_ignore_ascii_case(keyword.as_bytes())
    }
}

/// Tokenizer state.
#[derive(Debug, Clone)]
pub struct Scanner<'a> {
    bytes: &'a [u8],
    pos: usize,
    line: usize,
    line_start: usize,
}

impl<'a> Scanner<'a> {
    /// Starts at the beginning of `bytes`, skipping a UTF-8 byte-order mark.
    pub fn new(bytes: &'a [u8]) -> Scanner<'a> {
        let pos = if bytes.starts_with(&[0xEF, 0xBB, 0xBF]) {
            3
        } else {
            0
        };
        Scanner {
            bytes,
            pos,
            line: 1,
            line_start: pos,
        }
    }

    /// Current 1-based line.
    pub fn line(&self) -> usize {
        self.line
    }

    /// Current 1-based column.
    pub fn column(&self) -> usize {
        self.pos - self.line_start + 1
    }

    /// Everything not consumed yet.
    pub fn rest(&self) -> &'a [u8] {
        &self.bytes[self.pos..]
    }

    fn newline_at(&mut self, i: usize) -> bool {
        match self.bytes[i] {
            b'\n' => true,
            b'\r' => self.bytes.get(i + 1) != Some(&b'\n'),
            _ => false,
        }
    }

    /// Skips whitespace, including line ends.
    pub fn skip_space(&mut self) {
        while self.pos < self.bytes.len() && self.bytes[self.pos].is_ascii_whitespace() {
            let nl = self.newline_at(self.pos);
            self.pos += 1;
            if nl {
                self.line += 1;
                self.line_start = self.pos;
            }
        }
    }

    /// Skips spaces and tabs but stops at a line end. Returns true if a line end (or the end
    /// of input) follows.
    pub fn skip_inline_space(&mut self) -> bool {
        while self.pos < self.bytes.len() {
            match self.bytes[self.pos] {
                b'\n' | b'\r' => return true,
                b if b.is_ascii_whitespace() => self.pos += 1,
                _ => return false,
            }
        }
        true
    }

    /// The next token, crossing line ends.
    pub fn next_token(&mut self) -> Option<Token<'a>> {
        self.skip_space();
        self.take_token()
    }

    /// The next token on the current line, or `None` at the line's end.
    pub fn next_on_line(&mut self) -> Option<Token<'a>> {
        if self.skip_inline_space() {
            return None;
        }
        self.take_token()
    }

    fn take_token(&mut self) -> Option<Token<'a>> {
        if self.pos >= self.bytes.len() {
            return None;
        }
        let start = self.pos;
        while self.pos < self.bytes.len() && !self.bytes[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        Some(Token {
            text: &self.bytes[start..self.pos],
            line: self.line,
            column: start - self.line_start + 1,
        })
    }

    /// Skips to the start of the next line.
    pub fn skip_line(&mut self) {
        while self.pos < self.bytes.len() {
            let nl = self.newline_at(self.pos);
            self.pos += 1;
            if nl {
                self.line += 1;
                self.line_start = self.pos;
                return;
            }
        }
    }

    /// True at the end of input (after skipping whitespace).
    pub fn at_end(&mut self) -> bool {
        self.skip_space();
        self.pos >= self.bytes.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_and_columns() {
        let mut s = Scanner::new(b"a\tbb\r\n  c\rd");
        let t: Vec<(String, usize, usize)> = std::iter::from_fn(|| s.next_token())
            .map(|t| (t.as_str().into_owned(), t.line, t.column))
            .collect();
        assert_eq!(
            t,
            vec![
                ("a".into(), 1, 1),
                ("bb".into(), 1, 3),
                ("c".into(), 2, 3),
                ("d".into(), 3, 1)
            ]
        );
    }

    #[test]
    fn on_line_stops_at_line_end() {
        let mut s = Scanner::new(b"x y\nz");
        assert!(s.next_on_line().is_some());
        assert!(s.next_on_line().is_some());
        assert!(s.next_on_line().is_none());
        assert_eq!(s.next_token().map(|t| t.line), Some(2));
    }
}
