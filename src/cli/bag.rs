//! `flystand bag`: record, info, play, reindex and bless rosbag2 MCAP bags (logic: the
//! `fly_recorder` crate).

use std::path::PathBuf;

use clap::Subcommand;
use fly_recorder::{cli as rec, reindex::ReindexOptions, BagInfo, BagReader};

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Record topics of the topic table into a bag (like `ros2 bag record`).
    Record {
        #[command(flatten)]
        args: rec::RecordArgs,
        /// ROS arguments for the recorder node (`--ros-args -r __ns:=/fly2`); last.
        #[arg(long = "ros-args", num_args = 0.., allow_hyphen_values = true)]
        ros_args: Option<Vec<String>>,
    },
    /// Files, size, duration, start/end, message count and topics of a bag.
    Info {
        /// Bag directory.
        bag: PathBuf,
    },
    /// Publish a bag's messages with their recorded QoS and timing.
    Play {
        #[command(flatten)]
        args: rec::PlayArgs,
        /// ROS arguments for the player node; last.
        #[arg(long = "ros-args", num_args = 0.., allow_hyphen_values = true)]
        ros_args: Option<Vec<String>>,
    },
    /// Rebuild a complete bag (summary, indexes, metadata.yaml) from a killed recording.
    Reindex {
        /// Bag directory.
        bag: PathBuf,
        /// Output directory (default <bag>_reindexed).
        #[arg(short = 'o', long, conflicts_with = "in_place")]
        output: Option<PathBuf>,
        /// Replace the original bag.
        #[arg(long)]
        in_place: bool,
        /// Replace an existing output directory.
        #[arg(long)]
        force: bool,
    },
    /// Compare a new recording with a golden bag, print what changed, and replace the golden.
    Bless {
        /// The new recording.
        recorded: PathBuf,
        /// The golden bag to replace (e.g. bags/nominal_80hz).
        golden: PathBuf,
        /// Only print the differences.
        #[arg(long)]
        dry_run: bool,
    },
}

fn ros(args: Option<Vec<String>>) -> Vec<String> {
    match args {
        Some(mut a) => {
            a.insert(0, "--ros-args".into());
            a
        }
        None => Vec::new(),
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        Cmd::Record { args, ros_args } => rec::run_record(args, ros(ros_args)),
        Cmd::Play { args, ros_args } => rec::run_play(args, ros(ros_args)),
        Cmd::Info { bag } => {
            let reader = BagReader::open_salvage(&bag)?;
            print!("{}", BagInfo::of(&reader));
            Ok(())
        }
        Cmd::Reindex {
            bag,
            output,
            in_place,
            force,
        } => {
            let report = fly_recorder::reindex(
                &bag,
                &ReindexOptions {
                    output,
                    in_place,
                    force,
                },
            )?;
            print!("{report}");
            Ok(())
        }
        Cmd::Bless {
            recorded,
            golden,
            dry_run,
        } => {
            let diff = fly_recorder::bless::diff(&golden, &recorded)?;
            print!("{diff}");
            if !dry_run {
                fly_recorder::bless::replace(&recorded, &golden)?;
                println!("blessed {} as {}", recorded.display(), golden.display());
            }
            Ok(())
        }
    }
}
