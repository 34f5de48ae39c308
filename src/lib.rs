//! The `flystand` library: what the command line and the integration tests share. The
//! in-process replay of golden bags through the pure cores ([`replay`]) and the charts of
//! `flystand reproduce` and the experiment report ([`plots`]); the experiment runner
//! ([`experiment`]), the node supervisor ([`supervisor`], [`container`]) and the command line's
//! subcommands ([`cli`]), which the `flystand` executable and `fly_container` (an experiment
//! composed in process) run.

pub mod cli;
pub mod container;
pub mod experiment;
pub mod plots;
pub mod replay;
pub mod supervisor;
