//! The `flystand` library: what the command line and the integration tests share. Today the
//! in-process replay of golden bags through the pure cores ([`replay`]).

pub mod replay;
