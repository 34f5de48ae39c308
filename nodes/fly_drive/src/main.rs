//! `fly_drive`: the stand's actuator drive and clock. Set-up only; the logic is in
//! [`fly_drive::node::run`].

use anyhow::Context as _;

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    let (config, settings) =
        fly_drive::node::configure(None).context("fly_drive: bad configuration")?;
    let node = config.start().context("fly_drive cannot start")?;
    fly_drive::node::run(node, settings).await?;
    Ok(fly_node::dds_health::check()?)
}
