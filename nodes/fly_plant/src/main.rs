//! `fly_plant`: the plant (both wings of fly_model driven by the drive's sample blocks). Set-up only; the logic is in [`fly_plant::node::run`].

use anyhow::Context as _;

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    let (config, settings) =
        fly_plant::node::configure(None).context("fly_plant: bad configuration")?;
    let node = config.start().context("fly_plant cannot start")?;
    fly_plant::node::run(node, settings).await?;
    Ok(fly_node::dds_health::check()?)
}
