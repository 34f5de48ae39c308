//! One module per `flystand` subcommand.
pub mod bag;
pub mod experiment;
pub mod launch;
pub mod model;
pub mod report;
pub mod reproduce;
pub mod topic;
