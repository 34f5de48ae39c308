//! `fly_estimator`: online stroke tracking of both wings. Set-up only; the logic is in
//! [`fly_estimator::node::run`].

use anyhow::Context as _;

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    let (config, settings) =
        fly_estimator::node::configure(None).context("fly_estimator: bad configuration")?;
    let node = config.start().context("fly_estimator cannot start")?;
    fly_estimator::node::run(node, settings).await?;
    Ok(fly_node::dds_health::check()?)
}
