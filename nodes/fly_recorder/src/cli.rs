//! Command lines of `flystand bag record|play` and of the `fly_recorder` binary (shared, so
//! both take the same flags, like `ros2 bag record`). ROS arguments start at `--ros-args`.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::Context as _;

use crate::dds::{self, PlayConfig, RecordConfig};

/// `record` flags.
#[derive(Debug, Clone, clap::Args)]
pub struct RecordArgs {
    /// Topics to record (table names or resolved, e.g. wing_angle or /fly/wing_angle).
    pub topics: Vec<String>,
    /// Record every topic of the topic table (the default when no topic is given).
    #[arg(short = 'a', long)]
    pub all: bool,
    /// Bag directory (default rosbag2_<UTC date-time>); must not exist unless --force.
    #[arg(short = 'o', long)]
    pub output: Option<PathBuf>,
    /// Split into a new file after this many seconds per file.
    #[arg(short = 'd', long = "max-bag-duration", value_name = "SECS")]
    pub max_duration: Option<f64>,
    /// Split into a new file after this many bytes per file (at least 1024).
    #[arg(short = 'b', long = "max-bag-size", value_name = "BYTES")]
    pub max_bytes: Option<u64>,
    /// Replace an existing output directory.
    #[arg(long)]
    pub force: bool,
    /// `KEY=VALUE` stored in metadata.yaml's `custom_data` and the bag's `flystand` metadata
    /// record (as `ros2 bag record --custom-data`); may be given more than once. The stand stores
    /// `clock_mode` and `loop_delay_s` so.
    #[arg(long = "custom-data", value_name = "KEY=VALUE", value_parser = parse_custom_data)]
    pub custom_data: Vec<(String, String)>,
}

/// `--custom-data KEY=VALUE`.
fn parse_custom_data(s: &str) -> Result<(String, String), String> {
    match s.split_once('=') {
        Some((k, v)) if !k.trim().is_empty() => Ok((k.trim().to_string(), v.to_string())),
        _ => Err(format!("{s:?}: expected KEY=VALUE with a non-empty KEY")),
    }
}

/// `play` flags.
#[derive(Debug, Clone, clap::Args)]
pub struct PlayArgs {
    /// Bag directory.
    pub bag: PathBuf,
    /// Playback rate (bag seconds per wall second).
    #[arg(short = 'r', long, default_value_t = 1.0)]
    pub rate: f64,
    /// Start over at the end.
    #[arg(short = 'l', long = "loop")]
    pub looped: bool,
    /// Only these topics.
    #[arg(long, num_args = 1..)]
    pub topics: Vec<String>,
    /// Seconds into the bag to start at.
    #[arg(long, default_value_t = 0.0)]
    pub start_offset: f64,
    /// Publish /clock (bag time) at this rate, Hz (40 without a value, as rosbag2); the bag's
    /// own /clock is then not played.
    #[arg(long, value_name = "HZ", num_args = 0..=1, default_missing_value = "40")]
    pub clock: Option<f64>,
    /// Seconds to wait after creating the publishers (discovery) before playing.
    #[arg(long, default_value_t = 0.5)]
    pub delay: f64,
    /// Before playing, wait until every played topic has N matched readers (`N`), or one topic
    /// has (`TOPIC=N`, the resolved name as in the bag); repeatable. The first sample of each
    /// such topic is then acknowledged by its readers before the next is sent, so a late-joining
    /// reader loses nothing. Then --delay still applies.
    #[arg(long, value_name = "N|TOPIC=N", num_args = 1..)]
    pub wait_for_subscribers: Vec<dds::SubscriberWait>,
    /// Give up waiting for subscribers after this many seconds (an error naming the topics).
    #[arg(long, value_name = "SECS", default_value_t = 30.0)]
    pub wait_timeout: f64,
    /// Play by receive time (the bag's order) or by send time (each writer's own order).
    #[arg(long, value_enum, default_value_t = dds::MessageOrder::Received)]
    pub message_order: dds::MessageOrder,
    /// Do not read the space key even when stdin is a terminal.
    #[arg(long)]
    pub disable_keyboard_controls: bool,
}

/// Splits `argv` at `--ros-args`: (our flags, ROS arguments including `--ros-args`).
pub fn split_ros_args(argv: Vec<String>) -> (Vec<String>, Vec<String>) {
    match argv.iter().position(|a| a == "--ros-args") {
        Some(i) => {
            let mut ours = argv;
            let ros = ours.split_off(i);
            (ours, ros)
        }
        None => (argv, Vec::new()),
    }
}

fn check_split(a: &RecordArgs) -> anyhow::Result<()> {
    if let Some(d) = a.max_duration {
        anyhow::ensure!(
            d.is_finite() && d > 0.0,
            "-d/--max-bag-duration {d} is out of range (seconds > 0)"
        );
    }
    if !a.all && a.topics.is_empty() {
        log::info!("no topics given: recording all topics of the table (-a)");
    }
    Ok(())
}

/// Runs the recorder node until SIGINT/SIGTERM; prints the per-topic counts.
pub fn run_record(a: RecordArgs, ros_args: Vec<String>) -> anyhow::Result<()> {
    let outcome = record(a, ros_args, None)?;
    println!("bag {}", outcome.dir.display());
    // dropped: sequence gaps (lost on the way); before match: published before the recorder
    // was matched with the writer (volatile late join).
    println!(
        "{:40} {:>10} {:>10} {:>8} {:>12}",
        "topic", "received", "written", "dropped", "before match"
    );
    for t in &outcome.topics {
        println!(
            "{:40} {:>10} {:>10} {:>8} {:>12}",
            t.topic, t.received, t.written, t.dropped, t.before_match
        );
    }
    Ok(())
}

/// Runs the recorder node until SIGINT/SIGTERM, or until `composed` is set (the node composed
/// into `fly_container`); what it recorded.
pub fn record(
    a: RecordArgs,
    ros_args: Vec<String>,
    composed: Option<fly_node::Shutdown>,
) -> anyhow::Result<dds::RecordOutcome> {
    check_split(&a)?;
    let mut params = BTreeMap::new();
    params.insert(
        "command_line".to_string(),
        std::env::args().collect::<Vec<_>>().join(" "),
    );
    params.extend(a.custom_data.iter().cloned());
    let topics = if a.all { Vec::new() } else { a.topics.clone() };
    let cfg = RecordConfig {
        output: a.output.clone(),
        topics,
        max_file_duration_s: a.max_duration,
        max_file_bytes: a.max_bytes,
        force: a.force,
        run_parameters: params,
    };
    // Everything that needs no DDS is checked before the participant opens: the ROS arguments,
    // the topics (resolved in the node's namespace), the split options and the output folder.
    // Secured, a recording is the recorder's enclave unless `--enclave` names another.
    let config = fly_node::NodeBuilder::new("fly_recorder")
        .args(ros_args)
        .default_enclave(fly_node::security::RECORDER_ENCLAVE)
        .configure()?;
    crate::topics::select(&cfg.topics, &config.names.namespace)?;
    crate::writer::check_options(&crate::writer::WriterOptions {
        max_file_bytes: cfg.max_file_bytes,
        max_file_duration_ns: cfg.max_file_duration_s.map(|s| (s * 1e9).round() as u64),
        ..Default::default()
    })?;
    if let Some(o) = &cfg.output {
        if o.exists() && !cfg.force {
            anyhow::bail!(
                "output {} already exists; choose another -o DIR or pass --force to replace it",
                o.display()
            );
        }
        if o.exists() {
            crate::writer::check_replaceable(o)?;
        }
    }
    let config = match composed {
        Some(s) => config.composed(s),
        None => config,
    };
    let recording = async move {
        let mut node = config.start()?;
        let shutdown = node.shutdown();
        dds::record(&mut node, cfg, shutdown).await
    };
    // Composed: on the container's runtime (fly_node::exec), else a runtime of its own.
    let recording = match fly_node::exec::run_shared(recording) {
        Ok(r) => return Ok(r?),
        Err(recording) => recording,
    };
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("tokio runtime")?;
    Ok(rt.block_on(recording)?)
}

/// Plays a bag; prints the per-topic counts.
pub fn run_play(a: PlayArgs, ros_args: Vec<String>) -> anyhow::Result<()> {
    let cfg = PlayConfig {
        bag: a.bag,
        rate: a.rate,
        looped: a.looped,
        topics: a.topics,
        start_offset_s: a.start_offset,
        clock_hz: a.clock,
        delay_s: a.delay.max(0.0),
        wait_for_subscribers: a.wait_for_subscribers,
        wait_timeout_s: a.wait_timeout,
        order: a.message_order,
        keyboard: !a.disable_keyboard_controls,
    };
    anyhow::ensure!(
        cfg.wait_timeout_s.is_finite() && cfg.wait_timeout_s >= 0.0,
        "--wait-timeout {} is out of range (seconds >= 0)",
        cfg.wait_timeout_s
    );
    // Checked before DDS opens: the ROS arguments, then the bag and the options against it.
    // Secured, a player republishes the operator's topics too: the operator's enclave unless
    // `--enclave` names another.
    let config = fly_node::NodeBuilder::new("fly_player")
        .args(ros_args)
        .default_enclave(fly_node::security::OPERATOR_ENCLAVE)
        .configure()?;
    dds::check_play(&cfg)?;
    let rt = tokio::runtime::Runtime::new().context("tokio runtime")?;
    let published = rt.block_on(async {
        let node = config.start()?;
        let shutdown = node.shutdown();
        dds::play(&node, cfg, shutdown).await
    })?;
    for (topic, n) in &published {
        println!("{topic}: {n} message(s) published");
    }
    Ok(())
}
