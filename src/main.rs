//! `flystand`: the test stand's command line (model, reproduction, introspection, bags, launch,
//! experiment). Each subcommand lives in `src/cli/<name>.rs`; the logic lives in the crates.

use clap::{Parser, Subcommand};
use flystand::cli;

#[derive(Parser)]
#[command(
    name = "flystand",
    version,
    about = "Torque-sensor test stand of the Harvard microrobotic fly"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Quick model questions at the bench (kinematic stroke statistics, ...).
    Model(cli::model::Args),
    /// Recompute every figure and table of the paper's sections II and III from the model.
    Reproduce(cli::reproduce::Args),
    /// Inspect live topics without ROS 2 (list, info, echo, hz, pub).
    Topic(cli::topic::Args),
    /// The nodes of the live graph (list, info).
    Node(cli::node::Args),
    /// Any ROS 2 node's parameters through its parameter services (list, get, set, dump).
    Param(cli::param::Args),
    /// Record, inspect, replay, repair and bless rosbag2 MCAP bags.
    Bag(cli::bag::Args),
    /// Start the whole node set from one parameter file, like `ros2 launch`.
    Launch(cli::launch::Args),
    /// Run a torque-sensor experiment plan against the node set, record it and report.
    Experiment(cli::experiment::Args),
    /// Rebuild an experiment's report and plots from its bag alone.
    Report(cli::report::Args),
    /// Watch the stand live: a Foxglove WebSocket bridge and a live page for a browser.
    View(cli::view::Args),
    /// SROS2 keystores, enclaves and permissions, as `ros2 security` makes them.
    Security(cli::security::Args),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Model(a) => cli::model::run(a),
        Command::Reproduce(a) => cli::reproduce::run(a),
        Command::Topic(a) => cli::topic::run(a),
        Command::Node(a) => cli::node::run(a),
        Command::Param(a) => cli::param::run(a),
        Command::Bag(a) => cli::bag::run(a),
        Command::Launch(a) => cli::launch::run(a),
        Command::Experiment(a) => cli::experiment::run(a),
        Command::Report(a) => cli::report::run(a),
        Command::View(a) => cli::view::run(a),
        Command::Security(a) => cli::security::run(a),
    };
    // A DDS stack that stopped under a tool is an error even if the tool itself finished.
    let result = result.and_then(|()| Ok(fly_node::dds_health::check()?));
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("flystand: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
