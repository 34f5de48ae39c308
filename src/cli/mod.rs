//! One module per `flystand` subcommand.
pub mod bag;
pub mod experiment;
pub mod launch;
pub mod model;
pub mod node;
pub mod param;
pub mod report;
pub mod reproduce;
pub mod security;
pub mod topic;
pub mod view;

/// A subcommand's arguments `A` parsed from `args` (without the program name), for the tests.
#[cfg(test)]
pub(crate) fn parse_args<
    A: clap::Args + clap::FromArgMatches,
    S: Into<std::ffi::OsString> + Clone,
>(
    args: impl IntoIterator<Item = S>,
) -> Result<A, clap::Error> {
    let cmd = A::augment_args(clap::Command::new("flystand").no_binary_name(true));
    A::from_arg_matches(&cmd.try_get_matches_from(args)?)
}
