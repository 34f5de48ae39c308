//! `fly_torque_sensor`: the virtual body-torque sensor. Set-up only; the logic is in [`fly_torque_sensor::node::run`].

use anyhow::Context as _;

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    let (config, settings) =
        fly_torque_sensor::node::configure(None).context("fly_torque_sensor: bad configuration")?;
    let node = config.start().context("fly_torque_sensor cannot start")?;
    fly_torque_sensor::node::run(node, settings).await?;
    Ok(fly_node::dds_health::check()?)
}
