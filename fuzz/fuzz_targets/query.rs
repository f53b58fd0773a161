//! The query parser never panics, its errors point inside the text, and whatever it accepts
//! prints as text that parses back to the same statements.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mocapdb_query::parse_script;

fuzz_target!(|data: &[u8]| {
    let Ok(src) = std::str::from_utf8(data) else { return };
    match parse_script(src) {
        Ok(statements) => {
            for s in statements {
                let text = s.to_string();
                let back = mocapdb_query::parse_statement(&text)
                    .unwrap_or_else(|e| panic!("printed form does not parse:\n{}", e.render(&text)));
                assert_eq!(back, s, "{text}");
            }
        }
        Err(e) => {
            assert!(e.span.start <= src.len() && e.span.end <= src.len());
            let _ = e.render(src);
        }
    }
});
