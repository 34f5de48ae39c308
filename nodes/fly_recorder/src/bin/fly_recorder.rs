//! `fly_recorder`: the recorder node (same flags as `flystand bag record`, then `--ros-args`).

use clap::Parser;

#[derive(Parser)]
#[command(
    name = "fly_recorder",
    version,
    about = "Record the stand's topics into a rosbag2 MCAP bag"
)]
struct Cli {
    #[command(flatten)]
    record: fly_recorder::cli::RecordArgs,
}

fn main() -> std::process::ExitCode {
    let (ours, ros) = fly_recorder::cli::split_ros_args(std::env::args().collect());
    let cli = Cli::parse_from(ours);
    let result = fly_recorder::cli::run_record(cli.record, ros)
        .and_then(|()| Ok(fly_node::dds_health::check()?));
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("fly_recorder: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
