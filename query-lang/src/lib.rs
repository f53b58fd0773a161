//! # mocapdb-query
//!
//! Lexer, parser and syntax tree of the mocapdb query language. It knows nothing about
//! storage or motion: the engine resolves names and runs the plans. The grammar is in
//! `docs/query-language.md`.
//!
//! ```
//! use mocapdb_query::{parse_statement, Statement, Measure, Window};
//!
//! let s = parse_statement("MATCH walk_02[120:240] WITH dtw(window = 10%) LIMIT 5;").unwrap();
//! let Statement::Match(m) = &s else { panic!() };
//! assert_eq!(m.clip.range, Some((120, 240)));
//! assert_eq!(m.measure, Some(Measure::Dtw(Some(Window::Percent(10.0)))));
//! assert_eq!(m.limit, Some(5));
//! // Printing gives canonical text that parses back to the same tree.
//! assert_eq!(parse_statement(&s.to_string()).unwrap(), s);
//!
//! // Errors point at the column and suggest a fix.
//! let src = "MATCH walk_02[120:240] WITH dwt";
//! let e = parse_statement(src).unwrap_err();
//! assert_eq!(
//!     e.render(src),
//!     "error: expected a measure (euclid, dtw, lcss), found 'dwt'\n  \
//!      MATCH walk_02[120:240] WITH dwt\n                              ^^^ did you mean 'dtw'?"
//! );
//! ```

#![forbid(unsafe_code)]

pub mod ast;
mod display;
pub mod error;
pub mod lexer;
pub mod parser;
pub mod span;

pub use ast::*;
pub use error::ParseError;
pub use parser::{parse_script, parse_statement};
pub use span::Span;
