//! `flystand topic`: list, echo, hz and pub live topics without ROS 2 (logic: `fly_node::tool`).

use std::time::Duration;

use clap::Subcommand;
use fly_node::tool;

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Topics discovered on the DDS domain, with their types and endpoint counts.
    List {
        /// Seconds to listen for discovery.
        #[arg(long, default_value_t = 2.0)]
        wait: f64,
    },
    /// Print messages as `ros2 topic echo` does (relative names resolve in /fly).
    Echo {
        /// Topic, e.g. /fly/wing_angle.
        topic: String,
        /// Print one message and exit.
        #[arg(long)]
        once: bool,
        /// Stop after N messages.
        #[arg(long, conflicts_with = "once")]
        count: Option<u64>,
        /// CSV: a header row of field paths, then one row per message.
        #[arg(long)]
        csv: bool,
        /// Print only this field (`vector.z`, `position[0]`).
        #[arg(long)]
        field: Option<String>,
        /// Do not cut arrays and strings longer than 128.
        #[arg(long)]
        full_length: bool,
        /// Seconds to wait for a topic outside the table to be discovered.
        #[arg(long, default_value_t = 3.0)]
        wait: f64,
        /// Give up after this many seconds.
        #[arg(long)]
        timeout: Option<f64>,
    },
    /// Print the receive rate once per second.
    Hz {
        /// Topic, e.g. /fly/wing_angle.
        topic: String,
        /// Arrivals in the sliding window.
        #[arg(long, default_value_t = 10000)]
        window: usize,
        /// Stop after this many seconds.
        #[arg(long)]
        duration: Option<f64>,
        /// Seconds to wait for a topic outside the table to be discovered.
        #[arg(long, default_value_t = 3.0)]
        wait: f64,
    },
    /// Publish a YAML value, e.g. `pub /fly/torque_setpoint geometry_msgs/msg/Vector3Stamped "{vector: {z: 1.0e-6}}"`.
    Pub {
        /// Topic.
        topic: String,
        /// Message type, e.g. geometry_msgs/msg/Vector3Stamped.
        #[arg(value_name = "TYPE")]
        type_name: String,
        /// Values in YAML; missing fields are zero, `now`/`auto` stamp times and headers.
        #[arg(default_value = "")]
        values: String,
        /// Publish one message and exit.
        #[arg(long)]
        once: bool,
        /// Stop after N messages.
        #[arg(long, conflicts_with = "once")]
        count: Option<u64>,
        /// Messages per second.
        #[arg(long, default_value_t = 1.0)]
        rate: f64,
        /// Seconds to wait for a subscriber before publishing.
        #[arg(long, default_value_t = 3.0)]
        wait: f64,
    },
}

fn secs(s: f64) -> anyhow::Result<Duration> {
    Duration::try_from_secs_f64(s)
        .map_err(|_| anyhow::anyhow!("{s}: not a valid number of seconds"))
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    match args.command {
        Cmd::List { wait } => {
            for t in tool::list(secs(wait)?)? {
                println!(
                    "{} [{}] ({} pub, {} sub)",
                    t.name,
                    t.types.join(", "),
                    t.publishers,
                    t.subscribers
                );
            }
        }
        Cmd::Echo {
            topic,
            once,
            count,
            csv,
            field,
            full_length,
            wait,
            timeout,
        } => {
            let a = tool::EchoArgs {
                topic,
                count: if once { Some(1) } else { count },
                csv,
                field,
                full_length,
                wait: secs(wait)?,
                timeout: timeout.map(secs).transpose()?,
            };
            tool::echo(&a, &mut out)?;
        }
        Cmd::Hz {
            topic,
            window,
            duration,
            wait,
        } => {
            let a = tool::HzArgs {
                topic,
                window,
                duration: duration.map(secs).transpose()?,
                wait: secs(wait)?,
            };
            tool::hz(&a, &mut out)?;
        }
        Cmd::Pub {
            topic,
            type_name,
            values,
            once,
            count,
            rate,
            wait,
        } => {
            let a = tool::PubArgs {
                topic,
                type_name,
                values,
                count: if once { Some(1) } else { count },
                rate_hz: rate,
                wait_matching: secs(wait)?,
            };
            tool::publish(&a, &mut out)?;
        }
    }
    Ok(())
}
