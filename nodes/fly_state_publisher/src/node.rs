//! The `fly_state_publisher` DDS shell: `wing_angle` (JointState) in; `/robot_description`
//! (std_msgs/String, transient local) and `/tf_static` (stand -> body, stamped at the stand
//! epoch) once at start, then `/tf` for the first joint state at or after each tick of
//! `tf_rate_hz` of stand time, stamped with it.
//!
//! Lockstep (docs/stand-time.md): joint states are taken in stamp order up to the plant's
//! progress; the node's progress is its input watermark. With `lockstep_readers` it publishes
//! its first messages only once the named nodes' readers of them are matched (the recorder
//! gets the description and the static transforms at the start of every run).

use std::time::Duration;

use anyhow::Context as _;
use fly_cores::NodeStage as _;
use fly_msgs::{
    builtin_interfaces::Time, sensor_msgs::JointState, stand_time, std_msgs, tf2_msgs::TFMessage,
    topics,
};
use fly_node::{
    diagnostics::{Diagnostics, Level},
    lockstep::{self, Intake, Link, Progress},
    topic::LogLimiter,
    FlyNode, NodeConfig, NodeError, ParamSpec,
};

use crate::core::{stage::StatePublisherStage, Robot, FLY_URDF};

/// The parameter table and settings live in `fly_cores` (`cores/`).
pub use crate::core::params::{Params, Settings, NODE_NAME, WAIT_FOR_DEFAULT};

/// Every parameter of the node ([`Params`]).
pub fn param_specs() -> Vec<ParamSpec> {
    Params::param_specs()
}

/// The robot description, read and parsed before any DDS endpoint exists.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// The URDF text published on `/robot_description`.
    pub urdf: String,
    /// Its tree.
    pub robot: Robot,
    /// Where it came from (a file, or the built-in one).
    pub source: String,
}

/// Parse, resolve and check everything, and read the URDF; no DDS yet.
pub fn configure(args: Option<Vec<String>>) -> Result<(NodeConfig, Settings, Prepared), NodeError> {
    let (config, settings) = fly_node::NodeBuilder::new(NODE_NAME)
        .params(param_specs())
        .configure_with(args, Settings::from_params)?;
    let (urdf, source) = match &settings.robot_description_file {
        None => (
            FLY_URDF.to_string(),
            "config/urdf/fly.urdf (built in)".to_string(),
        ),
        Some(f) => (
            std::fs::read_to_string(f).map_err(|e| {
                NodeError::Settings(fly_cores::params::SettingsError::Conflict(format!(
                    "parameter `robot_description_file` = {f:?}: {e}"
                )))
            })?,
            f.clone(),
        ),
    };
    let robot = Robot::from_urdf(&urdf).map_err(|e| {
        NodeError::Settings(fly_cores::params::SettingsError::Conflict(format!(
            "parameter `robot_description_file` ({source}): {e}"
        )))
    })?;
    Ok((
        config,
        settings,
        Prepared {
            urdf,
            robot,
            source,
        },
    ))
}

/// Runs the node until SIGINT/SIGTERM.
pub async fn run(mut node: FlyNode, settings: Settings, prepared: Prepared) -> anyhow::Result<()> {
    let joints = node.subscription::<JointState>(&topics::WING_ANGLE)?;
    let tf_pub = node.publisher::<TFMessage>(&topics::TF)?;
    let static_pub = node.publisher::<TFMessage>(&topics::TF_STATIC)?;
    let description_pub = node.publisher::<std_msgs::String>(&topics::ROBOT_DESCRIPTION)?;
    let mut link = Link::new(&mut node)?;
    link.tracker.reading([joints.topic()]);
    let mut intake: Intake<JointState> = Intake::new(
        settings.wait_for.clone(),
        vec![joints.topic().to_string()],
        0,
    );
    let diagnostics = Diagnostics::start(&mut node)?;
    let shutdown = node.shutdown();
    let batcher = fly_node::Batcher::of(&node);
    let mut stage = StatePublisherStage::new(prepared.robot.clone(), settings.tf_rate_hz);
    let outputs = [
        tf_pub.topic().to_string(),
        static_pub.topic().to_string(),
        description_pub.topic().to_string(),
    ];
    let participant = node.context().domain_participant();
    if !link
        .await_readers(&participant, &settings.readers, &outputs, &shutdown)
        .await?
    {
        return Ok(());
    }
    // The description and the fixed transforms, stamped at the stand epoch (before the first
    // sample): the tree is there before the first /tf.
    let epoch = Time::from_nanos(stand_time::EPOCH_NS);
    description_pub.publish(std_msgs::String {
        data: prepared.urdf.clone(),
    })?;
    let fixed = prepared.robot.static_transforms(epoch);
    let fixed_count = fixed.transforms.len();
    let mut last = [0i64; 2];
    if fixed_count > 0 {
        static_pub.publish(fixed)?;
        last[1] = stand_time::EPOCH_NS;
    }
    if !settings.readers.is_empty() {
        // Delivered before the announcement, so before the drive's first sample.
        let wait = Duration::from_secs(5);
        let delivered = fly_node::exec::blocking(|| {
            description_pub.wait_acknowledged(wait) && static_pub.wait_acknowledged(wait)
        });
        if !delivered {
            log::warn!(
                "/robot_description or /tf_static not acknowledged by every reader within 5 s"
            );
        }
    }
    let tf_outputs = [outputs[0].clone(), outputs[1].clone()];
    let progress = |stamp_ns: i64, last: &[i64; 2]| Progress {
        stamp_ns,
        last_stamps: tf_outputs
            .iter()
            .cloned()
            .zip(last.iter().copied())
            .collect(),
        ..Progress::default()
    };
    // Before any input: just before the first sample (docs/stand-time.md, fly_drive).
    let mut done_ns = stand_time::EPOCH_NS - 1;
    link.publish(progress(done_ns, &last))?;
    log::info!(
        "state publisher: robot {:?} from {} (root {}, {} joints, {} fixed), /tf at {} Hz, waits for {:?}",
        prepared.robot.name,
        prepared.source,
        prepared.robot.root,
        prepared.robot.joints.len(),
        fixed_count,
        settings.tf_rate_hz,
        settings.wait_for
    );
    let mut diag_tick = tokio::time::interval(Duration::from_secs(1));
    let mut limiter = LogLimiter::new(Duration::from_secs(1));
    let (mut taken, mut sent, mut publish_errors) = (0u64, 0u64, 0u64);
    loop {
        tokio::select! {
            biased;
            _ = shutdown.wait() => break,
            r = link.recv() => {
                r.context("stand/progress subscription closed")?;
                link.drain();
            }
            r = joints.recv_batch() => {
                for (m, info) in r.context("wing_angle subscription closed")? {
                    let stamp = m.header.stamp.to_nanos();
                    intake.arrive(&mut link.tracker, lockstep::source_of(&info), 0, Some(stamp), m);
                }
            }
            _ = diag_tick.tick() => {
                let missing = intake.missing(&link.tracker);
                let (level, msg) = if missing.is_empty() {
                    (Level::Ok, "running".to_string())
                } else {
                    (Level::Ok, format!("waiting for the progress of {}", missing.join(", ")))
                };
                diagnostics.set_status(level, &msg);
                diagnostics.set_value("joint_states", taken.to_string());
                diagnostics.set_value("tf_messages", sent.to_string());
                diagnostics.set_value("publish_errors", publish_errors.to_string());
                let _ = link.republish();
                continue;
            }
        }
        // This step's transforms and progress go out together.
        let _batch = batcher.hold();
        for t in intake.take(&link.tracker) {
            taken += 1;
            if let Some(m) = stage.take(t.stamp_ns, &t.msg) {
                last[0] = t.msg.header.stamp.to_nanos();
                match tf_pub.publish(m) {
                    Ok(()) => sent += 1,
                    Err(e) => {
                        publish_errors += 1;
                        limiter.log(log::Level::Warn, e);
                    }
                }
            }
            done_ns = done_ns.max(t.stamp_ns);
        }
        done_ns = done_ns.max(intake.present_ns());
        if let Err(e) = link.publish(progress(done_ns, &last)) {
            limiter.log(log::Level::Warn, format_args!("stand/progress: {e}"));
        }
    }
    // What went out reaches every live reader before the process exits.
    fly_node::deliver_before_exit(
        &[&tf_pub, &static_pub, &description_pub, &link],
        fly_node::DELIVER_AT_EXIT,
    );
    log::info!("fly_state_publisher stopped cleanly after {sent} /tf messages");
    Ok(())
}
