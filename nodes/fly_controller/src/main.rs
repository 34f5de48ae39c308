//! `fly_controller`: the yaw and pitch torque controller. Set-up only; the logic is in [`fly_controller::node::run`].

use anyhow::Context as _;

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    let (config, settings) =
        fly_controller::node::configure(None).context("fly_controller: bad configuration")?;
    let prepared =
        fly_controller::node::prepare(&settings).context("fly_controller: bad configuration")?;
    let node = config.start().context("fly_controller cannot start")?;
    fly_controller::node::run(node, settings, prepared).await?;
    Ok(fly_node::dds_health::check()?)
}
