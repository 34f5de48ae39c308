//! `flystand experiment PLAN`: validates a plan, runs it against the node set (started here,
//! or `--use-running`), records it into one bag and writes the report from that bag.

use std::path::PathBuf;

use anyhow::{bail, Context};

use crate::experiment::plan::{DriveLimits, Plan, SectionBody};
use crate::experiment::runner::{self, Ending, Options};
use crate::experiment::{analysis, report};

#[derive(clap::Args)]
pub struct Args {
    /// The plan (YAML, see docs/experiment.md), e.g. config/experiments/default.yaml.
    pub plan: PathBuf,
    /// Results folder (bag, report, torque map, plots); default results/<UTC time>.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The stand's ROS 2 parameter file (also gives the drive's limits the plan is checked against).
    #[arg(long, default_value = "config/stand.yaml")]
    pub params_file: PathBuf,
    /// Namespace of the stand.
    #[arg(long, default_value = "/fly")]
    pub namespace: String,
    /// Drive, plant, torque sensor and estimator are running already; start only the recorder
    /// and the controller.
    #[arg(long)]
    pub use_running: bool,
    /// Folder of the node executables (default: beside this executable).
    #[arg(long)]
    pub exe_dir: Option<PathBuf>,
    /// fly_drive's real_time_factor (stand time per wall time) for this run.
    #[arg(long)]
    pub real_time_factor: Option<f64>,
    /// Seconds to wait for the stand to come up.
    #[arg(long, default_value_t = 30.0)]
    pub startup_timeout_s: f64,
    /// Only validate the plan and print its schedule.
    #[arg(long)]
    pub check: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let limits = DriveLimits::from_params_file(&args.params_file, &args.namespace)?;
    let text = std::fs::read_to_string(&args.plan)
        .with_context(|| format!("reading plan {}", args.plan.display()))?;
    let plan = Plan::from_yaml(&text, &args.plan.display().to_string(), &limits)?;
    println!(
        "plan `{}`: {} sections, {} points, at least {:.0} s of stand time",
        plan.name,
        plan.sections.len(),
        plan.point_count(),
        plan.nominal_duration_s()
    );
    for s in &plan.sections {
        let kind = match &s.body {
            SectionBody::Sweep(_) => format!("sweep of {}", plan.varying(s).0.join(" x ")),
            SectionBody::ClosedLoop(c) => format!(
                "closed loop ({}, feedforward {}), {} strokes per step",
                c.mode.parameter(),
                c.feedforward.name(),
                c.hold_strokes.0
            ),
        };
        println!(
            "  {:<20} {:>4} points  {kind}",
            s.name,
            plan.points(s).len()
        );
    }
    if args.check {
        return Ok(());
    }
    if let Some(r) = args.real_time_factor {
        if !(r.is_finite() && r > 0.0 && r <= 100.0) {
            bail!("--real-time-factor {r} is outside (0, 100]");
        }
    }
    let out = args.out.unwrap_or_else(|| {
        let t = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        PathBuf::from(format!("results/run-{t}"))
    });
    let opts = Options {
        out: out.clone(),
        params_file: args.params_file,
        namespace: args.namespace,
        use_running: args.use_running,
        exe_dir: args.exe_dir,
        real_time_factor: args.real_time_factor,
        startup_timeout_s: args.startup_timeout_s,
    };
    let outcome = runner::run(&plan, &text, &opts)?;
    let analysed = analysis::analyse(&outcome.bag, true)
        .and_then(|run| report::write_all(&run, &out).map(|w| (run, w)));
    let summary = match &analysed {
        Ok((run, w)) => format!(
            "report {} ({} points completed){}",
            w.report.display(),
            run.points.len(),
            w.torque_map_json
                .as_ref()
                .map_or(String::new(), |p| format!(", torque map {}", p.display()))
        ),
        Err(e) => format!("no report: {e:#}"),
    };
    match outcome.ending {
        Ending::Complete => {
            analysed?;
            println!(
                "experiment complete: bag {}; {summary}",
                outcome.bag.display()
            );
            Ok(())
        }
        Ending::Interrupted => bail!(
            "interrupted after {} points; bag {}; {summary}",
            outcome.points_done,
            outcome.bag.display()
        ),
        Ending::NodeDied(m) => bail!(
            "stopped: {m}; bag {}; partial {summary}",
            outcome.bag.display()
        ),
        Ending::Failed(m) => bail!(
            "stopped: {m}; bag {}; partial {summary}",
            outcome.bag.display()
        ),
    }
}
