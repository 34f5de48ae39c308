//! `flystand experiment PLAN`: validates a plan, runs it against the node set (started here,
//! or `--use-running`), records it into one bag and writes the report from that bag.

use std::path::PathBuf;

use anyhow::{bail, Context};

use crate::experiment::plan::{DriveLimits, Plan, SectionBody};
use crate::experiment::runner::{self, ClockMode, Ending, Options};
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
    /// One stand time (lockstep: the record is a function of the plan, parameters and seed; two
    /// runs give the same bag and report) or samples paced by the wall clock (real_time).
    #[arg(long, value_enum, default_value_t = ClockMode::Lockstep)]
    pub clock_mode: ClockMode,
    /// fly_drive's real_time_factor (stand time per wall time): lockstep default 0 (as fast as
    /// the nodes go; 1 to watch at the speed of the wall clock), real_time default 1 (> 0).
    #[arg(long)]
    pub real_time_factor: Option<f64>,
    /// Seconds to wait for the stand to come up.
    #[arg(long, default_value_t = 30.0)]
    pub startup_timeout_s: f64,
    /// Only validate the plan and print its schedule.
    #[arg(long)]
    pub check: bool,
    /// Also start `flystand view` on HOST:PORT (`--view` alone: 127.0.0.1:8765) to watch the run
    /// in Foxglove or a browser; with lockstep add `--real-time-factor 1` to watch at wall speed.
    #[arg(long, value_name = "HOST:PORT", num_args = 0..=1,
          default_missing_value = crate::cli::view::DEFAULT_ADDRESS,
          value_parser = |s: &str| crate::cli::view::parse_address(s).map(|_| s.to_string()))]
    pub view: Option<String>,
    /// Also copy every node's log to the terminal, prefixed with its name (they always go to
    /// `<out>/logs/<node>.log`).
    #[arg(short, long)]
    pub verbose: bool,
    /// Run secured (SROS2, docs/security.md) with this keystore's enclaves.
    #[arg(long, value_name = "DIR", conflicts_with = "secure")]
    pub keystore: Option<PathBuf>,
    /// Run secured with a keystore made for this run (`<out>/keystore`, the stand's policy):
    /// every node authenticated, only the permitted enclaves may command the actuators.
    #[arg(long)]
    pub secure: bool,
    /// Compose the stand's nodes and the recorder into one process (`fly_container`, ROS 2
    /// components with intra-process communication, docs/composition.md): the same nodes,
    /// topics and record, several times faster.
    #[arg(long)]
    pub composed: bool,
}

/// fly_drive's loop delay when the parameter file sets none (its default).
const DRIVE_LOOP_DELAY_S: f64 = 0.02;

pub fn run(args: Args) -> anyhow::Result<()> {
    if args.composed && !crate::container::in_process() {
        return exec_composed(&args);
    }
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
    let rtf = match (args.clock_mode, args.real_time_factor) {
        (ClockMode::Lockstep, None) => 0.0,
        (ClockMode::RealTime, None) => 1.0,
        (ClockMode::Lockstep, Some(r)) if r.is_finite() && (0.0..=100.0).contains(&r) => r,
        (ClockMode::RealTime, Some(r)) if r.is_finite() && r > 0.0 && r <= 100.0 => r,
        (ClockMode::Lockstep, Some(r)) => {
            bail!("--real-time-factor {r} is outside [0, 100] (0: as fast as possible)")
        }
        (ClockMode::RealTime, Some(r)) => {
            bail!("--real-time-factor {r} is outside (0, 100] with --clock-mode real_time")
        }
    };
    let params_text = std::fs::read_to_string(&args.params_file)
        .with_context(|| format!("reading {}", args.params_file.display()))?;
    let param = |name: &str| {
        DriveLimits::drive_param(
            &params_text,
            &args.params_file.display().to_string(),
            &args.namespace,
            name,
        )
    };
    let drive = fly_cores::drive::Config::default();
    let rate_hz = param("sample_rate_hz")?.unwrap_or(drive.sample_rate_hz);
    let block_s = param("block_samples")?.unwrap_or(drive.block_samples as f64) / rate_hz;
    let loop_delay_s = param("loop_delay_s")?.unwrap_or(DRIVE_LOOP_DELAY_S);
    let out = args.out.unwrap_or_else(|| {
        let t = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        PathBuf::from(format!("results/run-{t}"))
    });
    let keystore = match (args.keystore, args.secure) {
        (Some(k), _) => Some(k),
        (None, true) => {
            let k = out.join("keystore");
            let domain = fly_node::Discovery::from_env(|k| std::env::var(k).ok())?.domain_id;
            let enclaves = crate::cli::security::generate_artifacts(&k, None, domain)
                .context("making the run's keystore")?;
            eprintln!(
                "secured: keystore {} ({} enclaves, the stand's policy)",
                k.display(),
                enclaves.len()
            );
            Some(k)
        }
        (None, false) => None,
    };
    let opts = Options {
        out: out.clone(),
        params_file: args.params_file,
        namespace: args.namespace,
        use_running: args.use_running,
        exe_dir: args.exe_dir,
        clock_mode: args.clock_mode,
        real_time_factor: Some(rtf),
        loop_delay_s,
        block_s,
        startup_timeout_s: args.startup_timeout_s,
        verbose: args.verbose,
        view: args.view.clone(),
        keystore,
        composed: args.composed,
    };
    let outcome = runner::run(&plan, &text, &opts)?;
    // Wall time and the achieved factor vary from run to run: timing.json, not the report.
    let achieved = if outcome.wall_s > 0.0 {
        outcome.stand_s / outcome.wall_s
    } else {
        0.0
    };
    let timing = serde_json::json!({
        "wall_s": outcome.wall_s,
        "stand_s": outcome.stand_s,
        "real_time_factor_achieved": achieved,
        "setpoints_resent": outcome.setpoints_resent,
    });
    std::fs::write(
        out.join("timing.json"),
        serde_json::to_string_pretty(&timing)? + "\n",
    )
    .with_context(|| format!("writing {}", out.join("timing.json").display()))?;
    println!(
        "{}: {:.3} s of stand time in {:.3} s of wall time (real-time factor {:.3})",
        args.clock_mode.name(),
        outcome.stand_s,
        outcome.wall_s,
        achieved
    );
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

/// `--composed`: the run goes on in `fly_container experiment` (this command line), which
/// hosts the experiment and every node in one process (docs/composition.md).
fn exec_composed(args: &Args) -> anyhow::Result<()> {
    use std::os::unix::process::CommandExt as _;
    let exe_dir = crate::supervisor::exe_dir(args.exe_dir.as_deref())?;
    let exe = exe_dir.join("fly_container");
    if !exe.is_file() {
        bail!(
            "executable {} not found (build with `cargo build --release --workspace --bins`, or give --exe-dir)",
            exe.display()
        );
    }
    let err = std::process::Command::new(&exe)
        .args(std::env::args().skip(1))
        .exec();
    Err(anyhow::anyhow!("cannot run {}: {err}", exe.display()))
}
