//! # mocapdb-query
//!
//! Lexer, parser and AST of the mocapdb query language (`MATCH walk[120:240] WITH dtw ...`).
//! It knows nothing about storage.
//!
//! Status: not yet implemented. This crate is the workspace slot the query-language issue
//! fills; it deliberately exports nothing yet.

#![forbid(unsafe_code)]
