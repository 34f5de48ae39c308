//! `fly_container`: the stand's nodes composed into one process, as rclcpp_components'
//! `component_container` with `use_intra_process_comms` (docs/composition.md). Each node is
//! the same node as its own executable runs (its parameters, services, `/rosout`, its DDS
//! participant and topics for every other process), but the messages between the nodes of the
//! container are handed over in process ([`fly_node::intra`]): no serialization, no DDS.
//!
//! Commands, one JSON array per line on stdin (what `flystand experiment --composed` and
//! `flystand launch --composed` send):
//! - `["load", NODE, ARG...]`: start NODE with its executable's command line ARGs (without the
//!   program name), e.g. `["load", "fly_plant", "--ros-args", "-r", "__ns:=/fly"]`; answers
//!   `{"loaded": NODE}` or `{"error": "..."}`;
//! - `["unload", NODE]`: stop it as SIGINT stops its executable and wait until it has ended;
//!   answers `{"unloaded": NODE, "status": "ok" | "error: ..."}`.
//!
//! A node that ends by itself is reported as `{"exited": NODE, "status": ...}`. End of stdin,
//! SIGINT or SIGTERM unload every node (latest first) and end the process. With `--log-dir DIR`
//! each node logs to `DIR/NODE.log` (as a node process's output would be kept), else to stderr.
//!
//! `fly_container experiment PLAN [OPTIONS]` (what `flystand experiment --composed` runs) is
//! `flystand experiment` with the experiment itself composed too: the runner loads the nodes
//! into this process, so nothing of the run goes over DDS but to other processes.

use std::{
    collections::BTreeMap,
    io::{BufRead as _, Write as _},
    path::{Path, PathBuf},
    sync::{mpsc, Arc, Mutex},
};

use anyhow::Context as _;
use clap::Parser;
use fly_node::{intra::Intra, logging::Component, Shutdown};

/// The nodes a container can run: every executable `flystand launch` knows.
pub const NODES: [&str; 7] = flystand::supervisor::ALL_NODES;

#[derive(Parser)]
#[command(
    name = "fly_container",
    version,
    about = "The stand's nodes in one process, talking in process (commands on stdin, docs/composition.md)"
)]
struct Cli {
    /// Each node's log to DIR/NODE.log (default: stderr).
    #[arg(long)]
    log_dir: Option<PathBuf>,
    #[command(subcommand)]
    command: Option<Sub>,
}

#[derive(clap::Subcommand)]
enum Sub {
    /// `flystand experiment` with the experiment and every node in this process.
    Experiment(flystand::cli::experiment::Args),
}

/// Runs node `name` with `args` until `shutdown` is set or it ends.
async fn run_node(name: &str, args: Vec<String>, shutdown: Shutdown) -> anyhow::Result<()> {
    macro_rules! plain {
        ($krate:ident) => {{
            let (config, settings) = $krate::node::configure(Some(args))
                .with_context(|| format!("{name}: bad configuration"))?;
            let node = config
                .composed(shutdown)
                .start()
                .with_context(|| format!("{name} cannot start"))?;
            $krate::node::run(node, settings).await
        }};
    }
    match name {
        "fly_drive" => plain!(fly_drive),
        "fly_plant" => plain!(fly_plant),
        "fly_torque_sensor" => plain!(fly_torque_sensor),
        "fly_estimator" => plain!(fly_estimator),
        "fly_controller" => {
            let (config, settings) = fly_controller::node::configure(Some(args))
                .context("fly_controller: bad configuration")?;
            let prepared = fly_controller::node::prepare(&settings)
                .context("fly_controller: bad configuration")?;
            let node = config
                .composed(shutdown)
                .start()
                .context("fly_controller cannot start")?;
            fly_controller::node::run(node, settings, prepared).await
        }
        "fly_state_publisher" => {
            let (config, settings, prepared) = fly_state_publisher::node::configure(Some(args))
                .context("fly_state_publisher: bad configuration")?;
            let node = config
                .composed(shutdown)
                .start()
                .context("fly_state_publisher cannot start")?;
            fly_state_publisher::node::run(node, settings, prepared).await
        }
        other => anyhow::bail!("no node {other} (one of {})", NODES.join(", ")),
    }
}

/// The nodes this process runs (what `flystand`'s experiment loads in process).
struct Local {
    loaded: Mutex<Vec<(String, Loaded)>>,
    /// Where a node that ended by itself is told (the stdin protocol); `None` in an experiment.
    out: Option<Out>,
    exited: Arc<Mutex<BTreeMap<String, String>>>,
}

impl Local {
    fn new(out: Option<Out>) -> Local {
        Local {
            loaded: Mutex::new(Vec::new()),
            out,
            exited: Arc::new(Mutex::new(BTreeMap::new())),
        }
    }

    fn is_loaded(&self, name: &str) -> bool {
        self.loaded
            .lock()
            .is_ok_and(|l| l.iter().any(|(n, _)| n == name))
    }

    fn take(&self, name: &str) -> Option<Loaded> {
        let mut l = self.loaded.lock().ok()?;
        let i = l.iter().position(|(n, _)| n == name)?;
        Some(l.remove(i).1)
    }

    fn pop(&self) -> Option<(String, Loaded)> {
        self.loaded.lock().ok()?.pop()
    }
}

fn exit_status(s: &str) -> std::process::ExitStatus {
    use std::os::unix::process::ExitStatusExt as _;
    std::process::ExitStatus::from_raw(if s == "ok" { 0 } else { 1 << 8 })
}

impl flystand::container::Components for Local {
    fn load(&self, name: &str, args: &[String], log_dir: Option<&Path>) -> anyhow::Result<()> {
        anyhow::ensure!(!self.is_loaded(name), "{name} is loaded already");
        if let Ok(mut e) = self.exited.lock() {
            e.remove(name);
        }
        let l = load(
            name,
            args.to_vec(),
            log_dir,
            self.out.clone(),
            Arc::clone(&self.exited),
        )?;
        if let Ok(mut v) = self.loaded.lock() {
            v.push((name.to_string(), l));
        }
        Ok(())
    }

    fn unload(&self, name: &str) -> std::process::ExitStatus {
        if let Some(s) = self.exited(name) {
            if let Some(l) = self.take(name) {
                let _ = fly_node::exec::blocking(|| l.thread.join());
            }
            return s;
        }
        match self.take(name) {
            Some(l) => exit_status(&unload(name, l)),
            None => exit_status("error"),
        }
    }

    fn exited(&self, name: &str) -> Option<std::process::ExitStatus> {
        self.exited.lock().ok()?.get(name).map(|s| exit_status(s))
    }

    fn end(&self) {
        while let Some((n, l)) = self.pop() {
            let status = unload(&n, l);
            if let Some(o) = &self.out {
                o.say(serde_json::json!({"unloaded": n, "status": status}));
            }
        }
    }
}

/// A loaded node.
struct Loaded {
    shutdown: Shutdown,
    thread: std::thread::JoinHandle<String>,
}

/// What the container prints on stdout (one JSON object per line).
#[derive(Clone)]
struct Out(Arc<Mutex<std::io::Stdout>>);

impl Out {
    fn say(&self, v: serde_json::Value) {
        if let Ok(mut o) = self.0.lock() {
            let _ = writeln!(o, "{v}");
            let _ = o.flush();
        }
    }
}

fn log_output(dir: Option<&Path>, name: &str) -> anyhow::Result<Box<dyn std::io::Write + Send>> {
    Ok(match dir {
        Some(d) => {
            std::fs::create_dir_all(d)?;
            let path = d.join(format!("{name}.log"));
            // Appended: a node loaded again (the experiment's restarted controller) keeps
            // its earlier lines, as a node process's log does.
            Box::new(
                std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(&path)
                    .with_context(|| format!("log file {}", path.display()))?,
            )
        }
        None => Box::new(std::io::stderr()),
    })
}

/// Starts `name` on threads of its own: its runtime's, each logging as the node.
fn load(
    name: &str,
    args: Vec<String>,
    log_dir: Option<&Path>,
    out: Option<Out>,
    exited: Arc<Mutex<BTreeMap<String, String>>>,
) -> anyhow::Result<Loaded> {
    anyhow::ensure!(
        NODES.contains(&name),
        "no node {name} (one of {})",
        NODES.join(", ")
    );
    let log = Component::new(name, log_output(log_dir, name)?);
    let shutdown = Shutdown::new();
    let (s, n, o) = (shutdown.clone(), name.to_string(), out);
    let thread = std::thread::Builder::new()
        .name(name.chars().take(15).collect())
        .spawn(move || {
            // This thread waits for the node (and logs as it); the node runs on the
            // container's runtime, as rclcpp_components' container runs its components on one
            // executor.
            log.enter();
            // A node that panics ends with an error; the container and its other nodes live on.
            let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                if n == "fly_recorder" {
                    record(args, s.clone())
                } else {
                    // On the container's runtime (fly_node::exec), logging as the node.
                    let (n2, s2) = (n.clone(), s.clone());
                    fly_node::exec::run_shared(async move { run_node(&n2, args, s2).await })
                        .unwrap_or_else(|_| Err(anyhow::anyhow!("fly_container has no runtime")))
                }
            }))
            .unwrap_or_else(|_| Err(anyhow::anyhow!("{n} panicked")));
            let status = match &result {
                Ok(()) => "ok".to_string(),
                Err(e) => {
                    log::error!("{n}: {e:#}");
                    format!("error: {e:#}")
                }
            };
            if !s.is_triggered() {
                if let Ok(mut e) = exited.lock() {
                    e.insert(n.clone(), status.clone());
                }
                if let Some(o) = o {
                    o.say(serde_json::json!({"exited": n, "status": status}));
                }
            }
            status
        })?;
    Ok(Loaded { shutdown, thread })
}

/// The recorder: its command line is `fly_recorder`'s (`-o BAG -a ... --ros-args ...`).
fn record(args: Vec<String>, shutdown: Shutdown) -> anyhow::Result<()> {
    #[derive(Parser)]
    struct RecorderCli {
        #[command(flatten)]
        record: fly_recorder::cli::RecordArgs,
    }
    let mut argv = vec!["fly_recorder".to_string()];
    argv.extend(args);
    let (ours, ros) = fly_recorder::cli::split_ros_args(argv);
    let cli = RecorderCli::try_parse_from(ours)?;
    let outcome = fly_recorder::cli::record(cli.record, ros, Some(shutdown))?;
    log::info!("bag {}", outcome.dir.display());
    Ok(())
}

fn unload(name: &str, l: Loaded) -> String {
    l.shutdown.trigger();
    // Called from the experiment's task too: the node's task must not wait behind it.
    fly_node::exec::blocking(|| l.thread.join())
        .unwrap_or_else(|_| format!("error: {name} panicked"))
}

enum Command {
    Line(String),
    Stop,
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    Intra::enable();
    // One runtime for every node (its workers: one per core), kept for the process's life.
    let rt = match tokio::runtime::Builder::new_multi_thread()
        .thread_name("fly_container")
        .enable_all()
        .build()
    {
        Ok(rt) => Box::leak(Box::new(rt)),
        Err(e) => {
            eprintln!("fly_container: error: tokio runtime: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    fly_node::exec::share(rt.handle().clone());
    if let Some(Sub::Experiment(mut args)) = cli.command {
        args.composed = true;
        flystand::container::host_in_process(Arc::new(Local::new(None)));
        let result =
            flystand::cli::experiment::run(args).and_then(|()| Ok(fly_node::dds_health::check()?));
        return match result {
            Ok(()) => std::process::ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("flystand: error: {e:#}");
                std::process::ExitCode::FAILURE
            }
        };
    }
    let out = Out(Arc::new(Mutex::new(std::io::stdout())));
    let local = Local::new(Some(out.clone()));
    let (tx, rx) = mpsc::channel::<Command>();
    let stdin_tx = tx.clone();
    std::thread::spawn(move || {
        for line in std::io::stdin().lock().lines() {
            match line {
                Ok(l) => {
                    if stdin_tx.send(Command::Line(l)).is_err() {
                        return;
                    }
                }
                Err(_) => break,
            }
        }
        let _ = stdin_tx.send(Command::Stop);
    });
    if let Err(e) = on_signals(tx) {
        eprintln!("fly_container: error: cannot handle signals: {e}");
        return std::process::ExitCode::FAILURE;
    }
    use flystand::container::Components as _;
    while let Ok(cmd) = rx.recv() {
        let line = match cmd {
            Command::Line(l) => l,
            Command::Stop => break,
        };
        if line.trim().is_empty() {
            continue;
        }
        let words: Vec<String> = match serde_json::from_str(&line) {
            Ok(w) => w,
            Err(e) => {
                out.say(serde_json::json!({"error": format!("not a JSON array of strings: {e}: {line}")}));
                continue;
            }
        };
        match words.split_first().map(|(c, r)| (c.as_str(), r)) {
            Some(("load", [name, args @ ..])) => match local.load(name, args, cli.log_dir.as_deref()) {
                Ok(()) => out.say(serde_json::json!({"loaded": name})),
                Err(e) => out.say(serde_json::json!({"error": format!("{e:#}")})),
            },
            Some(("unload", [name])) => {
                if !local.is_loaded(name) {
                    out.say(serde_json::json!({"error": format!("{name} is not loaded")}));
                    continue;
                }
                let st = local.unload(name);
                let status = if st.success() { "ok".to_string() } else { "error".to_string() };
                out.say(serde_json::json!({"unloaded": name, "status": status}));
            }
            _ => out.say(serde_json::json!({"error": format!("unknown command: {line} (load NODE ARG... | unload NODE)")})),
        }
    }
    let mut failed = false;
    while let Some((n, l)) = local.pop() {
        let status = unload(&n, l);
        failed |= status != "ok";
        out.say(serde_json::json!({"unloaded": n, "status": status}));
    }
    match fly_node::dds_health::check() {
        Ok(()) if !failed => std::process::ExitCode::SUCCESS,
        Ok(()) => std::process::ExitCode::FAILURE,
        Err(e) => {
            eprintln!("fly_container: error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// SIGINT/SIGTERM: unload everything.
fn on_signals(tx: mpsc::Sender<Command>) -> std::io::Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])?;
    std::thread::spawn(move || {
        if signals.forever().next().is_some() {
            let _ = tx.send(Command::Stop);
        }
    });
    Ok(())
}
