//! The `flystand` library: what the command line and the integration tests share. The
//! in-process replay of golden bags through the pure cores ([`replay`]) and the charts of
//! `flystand reproduce` and the experiment report ([`plots`]).

pub mod plots;
pub mod replay;
