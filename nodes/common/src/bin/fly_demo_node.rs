//! A minimal flystand node built on fly_node: the template node shells follow, and the process
//! the fly_node integration tests drive. Publishes `wing_angle` (JointState) at `rate_hz` with
//! every position equal to `amplitude_rad` (live), counts `torque_setpoint` messages, publishes
//! `/diagnostics`, and exits 0 on SIGINT/SIGTERM.

use std::time::Duration;

use anyhow::Context as _;
use fly_msgs::{geometry_msgs::Vector3Stamped, sensor_msgs::JointState, topics};
use fly_node::{diagnostics::Diagnostics, NodeBuilder, ParamSpec};

fn specs() -> Vec<ParamSpec> {
    vec![
        ParamSpec::f64("rate_hz", 100.0)
            .unit("Hz")
            .range(1.0, 5000.0)
            .describe("publication rate of wing_angle"),
        ParamSpec::f64("amplitude_rad", 0.5)
            .unit("rad")
            .range(-1.6, 1.6)
            .live()
            .describe("value put in every position"),
        ParamSpec::string("frame_id", "body").describe("header frame"),
    ]
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    let mut node = NodeBuilder::new("fly_demo_node")
        .params(specs())
        .build()
        .context("fly_demo_node cannot start")?;
    let params = node.params();
    let rate_hz = params.f64("rate_hz")?;
    let frame_id = params.string("frame_id")?;
    let mut updates = node.param_updates();
    let mut amplitude = params.f64("amplitude_rad")?;

    let angles = node.publisher::<JointState>(&topics::WING_ANGLE)?;
    let setpoints = node.subscription::<Vector3Stamped>(&topics::TORQUE_SETPOINT)?;
    let diagnostics = Diagnostics::start(&mut node)?;
    let shutdown = node.shutdown();

    let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / rate_hz));
    let mut received: u64 = 0;
    loop {
        tokio::select! {
            _ = shutdown.wait() => break,
            _ = tick.tick() => {
                let mut msg = fly_node::testing::wing_angles(
                    fly_node::clock::wall_now(), [amplitude; 4], [0.0; 4]);
                msg.header.frame_id.clone_from(&frame_id);
                if let Err(e) = angles.publish(msg) {
                    log::warn!("{e}");
                }
            }
            r = setpoints.recv() => {
                let (sp, _) = r?;
                received += 1;
                log::info!("torque setpoint #{received}: yaw {} N m, pitch {} N m", sp.vector.z, sp.vector.y);
                diagnostics.set_value("setpoints_received", received.to_string());
            }
            Ok(()) = updates.changed() => {
                amplitude = updates.borrow_and_update().f64("amplitude_rad")?;
            }
        }
    }
    log::info!("fly_demo_node stopped cleanly");
    Ok(())
}
