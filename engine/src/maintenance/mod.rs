//! Operating a database file: the integrity check of motions against their index and
//! history ([`integrity`]), and offline compaction ([`compact`]).

pub mod compact;
pub mod integrity;
