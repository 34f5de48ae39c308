//! `flystand report BAG [--out DIR]`: rebuilds an experiment's report, torque map and plots
//! from its bag alone.

use std::path::PathBuf;

use anyhow::Context;

use crate::experiment::{analysis, report};

#[derive(clap::Args)]
pub struct Args {
    /// The experiment's bag directory.
    pub bag: PathBuf,
    /// Results folder (default: the bag's parent folder).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Leave out the model's predictions (faster).
    #[arg(long)]
    pub no_model: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let out = match args.out {
        Some(o) => o,
        None => args
            .bag
            .canonicalize()
            .with_context(|| format!("bag {}", args.bag.display()))?
            .parent()
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from(".")),
    };
    let run = analysis::analyse(&args.bag, !args.no_model)?;
    let w = report::write_all(&run, &out)?;
    println!(
        "report: {} ({} points, {} plots){}",
        w.report.display(),
        run.points.len(),
        w.plots.len(),
        w.torque_map_json
            .as_ref()
            .map_or(String::new(), |p| format!("; torque map: {}", p.display()))
    );
    Ok(())
}
