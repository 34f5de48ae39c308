//! Process supervision of the stand's nodes (used by `flystand launch` and the experiment): starts
//! the node set as separate processes from one parameter file (like `ros2 launch`), prefixes
//! their logs, restarts none, and stops all of them on request or as soon as one exits (saying
//! which and why), except the recorder: when it fails, [`OnRecorderFailure`] says what happens.
//! Each node is a [`fly_node::process::Process`], the child process the test kit starts too.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
pub use fly_node::process::describe;
use fly_node::process::{Output, Process};

/// The stand's nodes, in start order (the drive last: it is the clock everything follows).
pub const STAND_NODES: [&str; 6] = [
    "fly_plant",
    "fly_torque_sensor",
    "fly_estimator",
    "fly_controller",
    "fly_state_publisher",
    "fly_drive",
];
/// Every executable `launch` knows.
pub const ALL_NODES: [&str; 7] = [
    "fly_plant",
    "fly_torque_sensor",
    "fly_estimator",
    "fly_controller",
    "fly_state_publisher",
    "fly_drive",
    "fly_recorder",
];

/// What `launch` does when fly_recorder exits while the stand runs (a full disk, a write error).
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OnRecorderFailure {
    /// Hold fly_drive safe (SIGUSR1: SAFE, no command taken until restarted); the other nodes
    /// keep running.
    #[default]
    Safe,
    /// Stop every node, like any other node's death.
    Stop,
    /// Keep every node running, unrecorded.
    Continue,
}

#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    /// ROS 2 parameter file given to every node (`--params-file`).
    #[arg(long, default_value = "config/stand.yaml")]
    pub params_file: PathBuf,
    /// Nodes to start, comma separated.
    #[arg(long, value_delimiter = ',', default_values_t = STAND_NODES.map(String::from))]
    pub nodes: Vec<String>,
    /// Namespace of every node (`-r __ns:=`).
    #[arg(long, default_value = "/fly")]
    pub namespace: String,
    /// Also start fly_recorder, recording every topic into this bag directory.
    #[arg(long, value_name = "BAG_DIR")]
    pub record: Option<PathBuf>,
    /// When fly_recorder fails: hold the drive safe and keep the rest running (safe), stop
    /// every node (stop), or keep everything running unrecorded (continue). Launch says what
    /// happened and exits non-zero at the end in every case.
    #[arg(long, value_enum, default_value_t = OnRecorderFailure::Safe)]
    pub on_recorder_failure: OnRecorderFailure,
    /// Folder holding the node executables (default: the folder of this executable).
    #[arg(long)]
    pub exe_dir: Option<PathBuf>,
    /// Also write each node's log to DIR/<node>.log.
    #[arg(long, value_name = "DIR")]
    pub log_dir: Option<PathBuf>,
    /// Nodes' output only into `log_dir` (the experiment's main job), not on our own.
    #[arg(skip)]
    pub quiet: bool,
    /// Also start `flystand view` (the Foxglove WebSocket bridge, and the live page on the next
    /// port) on HOST:PORT; `--view` alone: 127.0.0.1:8765.
    #[arg(long, value_name = "HOST:PORT", num_args = 0..=1,
          default_missing_value = crate::cli::view::DEFAULT_ADDRESS, value_parser = view_address)]
    pub view: Option<String>,
    /// With `--view`: clients may publish on the operator's topics (setpoints, tare).
    #[arg(long, requires = "view")]
    pub view_allow_publish: bool,
    /// Run every node secured (SROS2, docs/security.md) with the enclaves of this keystore
    /// (`flystand security generate-artifacts DIR` makes one): sets ROS_SECURITY_KEYSTORE,
    /// ROS_SECURITY_ENABLE=true and ROS_SECURITY_STRATEGY=Enforce for every node. Each node
    /// always gets `--enclave NAMESPACE/NODE`.
    #[arg(long, value_name = "DIR")]
    pub keystore: Option<PathBuf>,
    /// Compose the nodes (and the recorder) into one process, `fly_container`, as ROS 2
    /// components with intra-process communication (docs/composition.md): the same nodes and
    /// topics, their messages handed over in process; other processes still reach them over DDS.
    #[arg(long)]
    pub composed: bool,
    /// Extra ROS arguments for every node, after `--`. A parameter for one node takes its name,
    /// as in ROS 2: `-- -p fly_drive:real_time_factor:=2.0` (a bare `-p` must be declared by all).
    #[arg(last = true)]
    pub ros_args: Vec<String>,
}

fn view_address(s: &str) -> Result<String, String> {
    crate::cli::view::parse_address(s).map(|_| s.to_string())
}

/// The `flystand view` arguments of `--view HOST:PORT` in `namespace`.
pub fn view_args(
    address: &str,
    namespace: &str,
    allow_publish: bool,
) -> anyhow::Result<crate::cli::view::Args> {
    let (host, port) = crate::cli::view::parse_address(address).map_err(anyhow::Error::msg)?;
    Ok(crate::cli::view::Args {
        address: host,
        port,
        page_port: None,
        namespace: namespace.to_string(),
        allow_publish,
    })
}

/// Why supervision ended.
pub enum Outcome {
    /// SIGINT or SIGTERM reached the launcher (or its caller set the flag).
    Interrupted,
    /// A node exited on its own.
    Died { name: String, status: ExitStatus },
}

/// One started node.
struct Running {
    name: String,
    process: Host,
    /// Exited and already handled (the recorder under a policy other than stop).
    ended: bool,
}

/// Where a node runs: its own process, or composed into the run's `fly_container`.
enum Host {
    Process(Process),
    Composed {
        container: std::sync::Arc<dyn crate::container::Components>,
        name: String,
        status: Option<ExitStatus>,
    },
}

impl Host {
    fn try_status(&mut self) -> Option<ExitStatus> {
        match self {
            Host::Process(p) => p.try_status(),
            Host::Composed {
                container,
                name,
                status,
            } => {
                if status.is_none() {
                    *status = container.exited(name);
                }
                *status
            }
        }
    }

    /// Stops it (SIGINT to a process; a composed node is unloaded, which waits for it).
    fn stop(&mut self) {
        match self {
            Host::Process(p) => p.signal(libc::SIGINT),
            Host::Composed {
                container,
                name,
                status,
            } => {
                if status.is_none() {
                    *status = Some(container.unload(name));
                }
            }
        }
    }

    fn wait_exit(&mut self, left: Duration) -> bool {
        match self {
            Host::Process(p) => p.wait_exit(left).is_ok(),
            Host::Composed { .. } => {
                self.stop();
                true
            }
        }
    }

    fn kill(&mut self) {
        if let Host::Process(p) = self {
            p.kill();
        }
    }

    fn drain_output(&mut self) {
        if let Host::Process(p) = self {
            p.drain_output();
        }
    }

    fn pid(&self) -> Option<u32> {
        match self {
            Host::Process(p) => Some(p.pid()),
            Host::Composed { .. } => None,
        }
    }
}

/// The started node processes.
pub struct NodeSet {
    nodes: Vec<Running>,
    /// Where each node's log is (`<dir>/<node>.log`), if anywhere.
    log_dir: Option<PathBuf>,
    /// What launch did when the recorder failed, for the final report.
    recorder_failure: Option<String>,
}

/// The folder of the node executables: `given`, else the one beside this executable.
pub fn exe_dir(given: Option<&Path>) -> anyhow::Result<PathBuf> {
    Ok(match given {
        Some(d) => d.to_path_buf(),
        None => std::env::current_exe()?
            .parent()
            .context("executable has no folder")?
            .to_path_buf(),
    })
}

/// The command line of one node:
/// `<exe> [own...] --ros-args -r __ns:=NS --params-file FILE -e NS/NODE [extra...]`.
pub fn node_command_line(
    exe: &Path,
    own: &[String],
    namespace: &str,
    params_file: &Path,
    extra: &[String],
) -> Vec<String> {
    let mut v = vec![exe.display().to_string()];
    v.extend(own.iter().cloned());
    let node = exe
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    v.extend([
        "--ros-args".into(),
        "-r".into(),
        format!("__ns:={namespace}"),
        "--params-file".into(),
        params_file.display().to_string(),
        "--enclave".into(),
        enclave_of(namespace, &node),
    ]);
    v.extend(extra.iter().cloned());
    v
}

const DRIVE: &str = fly_cores::drive::params::NODE_NAME;

/// The `clock_mode` fly_drive runs in with command line `args` (without the program name):
/// configured as the node configures itself (its names, parameter files and `-p` overrides; no
/// DDS, none of this process's environment).
pub fn drive_clock_mode(args: &[String]) -> anyhow::Result<String> {
    let config = fly_node::NodeBuilder::new(DRIVE)
        .params(fly_cores::drive::params::Params::param_specs())
        .args(args.iter().cloned())
        .env(std::iter::empty::<(String, String)>())
        .configure()
        .with_context(|| format!("{DRIVE}'s parameters"))?;
    let p = fly_cores::drive::params::Params::from_params(&config.params)
        .with_context(|| format!("{DRIVE}'s parameters"))?;
    Ok(p.clock_mode.name().to_string())
}

/// A node's enclave: its fully qualified name (`/fly/fly_drive`).
pub fn enclave_of(namespace: &str, node: &str) -> String {
    format!("{}/{node}", namespace.trim_end_matches('/'))
}

/// The environment that secures a child with `keystore` (rcl's variables; Enforce).
pub fn security_env(keystore: &Path) -> anyhow::Result<Vec<(&'static str, String)>> {
    use fly_node::security::{keystore::Keystore, ENV_ENABLE, ENV_KEYSTORE, ENV_STRATEGY};
    let abs = std::fs::canonicalize(keystore)
        .with_context(|| format!("keystore {}", keystore.display()))?;
    if !Keystore::at(&abs).is_valid() {
        bail!(
            "{} is not a keystore (make one with `flystand security generate-artifacts {}`)",
            keystore.display(),
            keystore.display()
        );
    }
    Ok(vec![
        (ENV_KEYSTORE, abs.display().to_string()),
        (ENV_ENABLE, "true".into()),
        (ENV_STRATEGY, "Enforce".into()),
    ])
}

/// Checks the requested node names, returning an error that lists the valid ones.
pub fn check_nodes(nodes: &[String]) -> anyhow::Result<()> {
    for n in nodes {
        if !ALL_NODES.contains(&n.as_str()) {
            bail!("unknown node {n:?}; valid nodes: {}", ALL_NODES.join(", "));
        }
    }
    if nodes.is_empty() {
        bail!("no nodes to launch; valid nodes: {}", ALL_NODES.join(", "));
    }
    Ok(())
}

impl NodeSet {
    /// Starts every node of `args` (and the recorder when asked).
    pub fn start(args: &Args) -> anyhow::Result<NodeSet> {
        check_nodes(&args.nodes)?;
        if !args.params_file.is_file() {
            bail!(
                "parameter file {} not found (give one with --params-file)",
                args.params_file.display()
            );
        }
        if !args.namespace.starts_with('/') {
            bail!(
                "namespace {:?} must be absolute (start with '/')",
                args.namespace
            );
        }
        let exe_dir = exe_dir(args.exe_dir.as_deref())?;
        if let Some(d) = &args.log_dir {
            std::fs::create_dir_all(d).with_context(|| format!("create {}", d.display()))?;
        }
        let mut names: Vec<String> = Vec::new();
        if args.record.is_some() && !args.nodes.iter().any(|n| n == "fly_recorder") {
            // The recorder first, so it hears the other nodes from their first message.
            names.push("fly_recorder".into());
        }
        names.extend(args.nodes.iter().cloned());
        let width = names.iter().map(String::len).max().unwrap_or(0);
        let secure = match &args.keystore {
            Some(k) => security_env(k)?,
            None => Vec::new(),
        };
        let mut set = NodeSet {
            nodes: Vec::new(),
            log_dir: args.log_dir.clone(),
            recorder_failure: None,
        };
        let container = if args.composed {
            Some(crate::container::Container::shared(
                &exe_dir,
                args.log_dir.as_deref(),
                &secure,
            )?)
        } else {
            None
        };
        for name in &names {
            let exe = exe_dir.join(name);
            if container.is_none() && !exe.is_file() {
                set.stop_all();
                bail!(
                    "executable {} not found (build with `cargo build --release --workspace --bins`, or give --exe-dir)",
                    exe.display()
                );
            }
            // The recorder takes `flystand bag record`'s flags before its ROS arguments. With the
            // drive in the set, the bag says the drive's clock mode (as the experiment's does):
            // a lockstep recording logs what comes before the stand's first time at the stand
            // epoch, so every log time is stand time; a real-time one is flagged as such.
            let own: Vec<String> = match (&args.record, name.as_str()) {
                (Some(bag), "fly_recorder") => {
                    let mut v = vec!["-o".into(), bag.display().to_string(), "-a".into()];
                    if names.iter().any(|n| n == DRIVE) {
                        let drive = node_command_line(
                            &exe_dir.join(DRIVE),
                            &[],
                            &args.namespace,
                            &args.params_file,
                            &args.ros_args,
                        );
                        let mode = match drive_clock_mode(&drive[1..]) {
                            Ok(m) => m,
                            Err(e) => {
                                set.stop_all();
                                return Err(e);
                            }
                        };
                        v.push("--custom-data".into());
                        v.push(format!("{}={mode}", fly_recorder::dds::CLOCK_MODE));
                    }
                    v
                }
                _ => Vec::new(),
            };
            let cl = node_command_line(
                &exe,
                &own,
                &args.namespace,
                &args.params_file,
                &args.ros_args,
            );
            if let Some(c) = &container {
                if let Err(e) = c.load(name, &cl[1..], args.log_dir.as_deref()) {
                    set.stop_all();
                    return Err(e);
                }
                set.nodes.push(Running {
                    name: name.clone(),
                    process: Host::Composed {
                        container: std::sync::Arc::clone(c),
                        name: name.clone(),
                        status: None,
                    },
                    ended: false,
                });
                continue;
            }
            let mut cmd = Command::new(&cl[0]);
            cmd.args(&cl[1..]);
            cmd.envs(secure.iter().map(|(k, v)| (*k, v)));
            let output = match (&args.log_dir, args.quiet) {
                (Some(d), true) => Output::Append(d.join(format!("{name}.log"))),
                (log_dir, _) => Output::Prefixed {
                    prefix: format!("[{name:<width$}] "),
                    copy: match log_dir {
                        Some(d) => Some(
                            std::fs::OpenOptions::new()
                                .create(true)
                                .append(true)
                                .open(d.join(format!("{name}.log")))
                                .with_context(|| format!("create log for {name}"))?,
                        ),
                        None => None,
                    },
                },
            };
            // SIGTERM when the launcher dies: a launcher killed by SIGKILL takes its nodes with it.
            let process = match Process::spawn(name, cmd, output, libc::SIGTERM) {
                Ok(p) => p,
                Err(e) => {
                    set.stop_all();
                    bail!("{e}");
                }
            };
            set.nodes.push(Running {
                name: name.clone(),
                process: Host::Process(process),
                ended: false,
            });
        }
        if let Some(address) = &args.view {
            let view = view_args(address, &args.namespace, args.view_allow_publish)?;
            let mut cmd = Command::new(std::env::current_exe()?);
            cmd.args(view.command_line());
            cmd.envs(secure.iter().map(|(k, v)| (*k, v)));
            let output = match (&args.log_dir, args.quiet) {
                (Some(d), true) => Output::Append(d.join("view.log")),
                _ => Output::Prefixed {
                    prefix: format!("[{:<width$}] ", "view"),
                    copy: None,
                },
            };
            match Process::spawn("view", cmd, output, libc::SIGTERM) {
                Ok(process) => set.nodes.push(Running {
                    name: "view".into(),
                    process: Host::Process(process),
                    ended: false,
                }),
                Err(e) => {
                    set.stop_all();
                    bail!("{e}");
                }
            }
        }
        Ok(set)
    }

    /// Names of the started nodes, in start order.
    pub fn names(&self) -> Vec<String> {
        self.nodes.iter().map(|n| n.name.clone()).collect()
    }

    /// The first node found to have exited, if any (does not block); a handled one is skipped.
    pub fn poll(&mut self) -> Option<(String, ExitStatus)> {
        for n in self.nodes.iter_mut().filter(|n| !n.ended) {
            if let Some(st) = n.process.try_status() {
                return Some((n.name.clone(), st));
            }
        }
        None
    }

    /// The last `n` lines of `name`'s log file, if it has one.
    pub fn log_tail(&self, name: &str, n: usize) -> Option<(PathBuf, Vec<String>)> {
        let path = self.log_dir.as_ref()?.join(format!("{name}.log"));
        let text = std::fs::read_to_string(&path).ok()?;
        let lines: Vec<&str> = text.lines().collect();
        let tail = lines[lines.len().saturating_sub(n)..]
            .iter()
            .map(|l| l.to_string())
            .collect();
        Some((path, tail))
    }

    /// What was done when the recorder failed (None: it did not).
    pub fn recorder_failure(&self) -> Option<&str> {
        self.recorder_failure.as_deref()
    }

    /// Blocks until `stop` is set or a node exits; a failed recorder is handled by `policy`
    /// (and supervision goes on unless it is [`OnRecorderFailure::Stop`]).
    pub fn supervise(&mut self, stop: &AtomicBool, policy: OnRecorderFailure) -> Outcome {
        loop {
            if stop.load(Ordering::Relaxed) {
                return Outcome::Interrupted;
            }
            if let Some((name, status)) = self.poll() {
                if name == "fly_recorder" && policy != OnRecorderFailure::Stop {
                    self.recorder_failed(status, policy);
                    continue;
                }
                eprintln!("[launch] {name} {}; stopping the others", describe(status));
                return Outcome::Died { name, status };
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// The recorder exited: say so, hold the drive safe if asked, keep the rest running.
    fn recorder_failed(&mut self, status: ExitStatus, policy: OnRecorderFailure) {
        for n in self.nodes.iter_mut().filter(|n| n.name == "fly_recorder") {
            n.ended = true;
        }
        let done = match policy {
            OnRecorderFailure::Safe => match self.running("fly_drive") {
                Some(pid) => {
                    let _ = fly_node::process::send_signal(pid, libc::SIGUSR1);
                    "fly_drive held safe (SIGUSR1; restart it to resume)"
                }
                None => "no running fly_drive to hold safe",
            },
            OnRecorderFailure::Continue | OnRecorderFailure::Stop => "the stand runs on unrecorded",
        };
        let what = format!(
            "fly_recorder {}: recording stopped (the bag keeps what was flushed); {done}",
            describe(status)
        );
        eprintln!("[launch] {what}; the other nodes keep running (--on-recorder-failure)");
        self.recorder_failure = Some(what);
    }

    /// The pid of node `name` if it is still running.
    fn running(&mut self, name: &str) -> Option<u32> {
        self.nodes
            .iter_mut()
            .filter(|n| n.name == name && !n.ended)
            .find_map(|n| match n.process.try_status() {
                None => n.process.pid(),
                Some(_) => None,
            })
    }

    /// SIGINT to every node still running (last started first), SIGKILL to any still alive after
    /// 5 s; waits for all and for their log pipes to drain.
    pub fn stop_all(&mut self) {
        for n in self.nodes.iter_mut().rev() {
            n.process.stop();
        }
        let deadline = Instant::now() + Duration::from_secs(5);
        for n in self.nodes.iter_mut() {
            let left = deadline.saturating_duration_since(Instant::now());
            if !n.process.wait_exit(left) {
                eprintln!("[launch] {} did not stop within 5 s; killing it", n.name);
                n.process.kill();
            }
        }
        for n in self.nodes.iter_mut() {
            n.process.drain_output();
        }
    }
}

impl Drop for NodeSet {
    fn drop(&mut self) {
        self.stop_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_drives_clock_mode_is_its_parameter_file_and_overrides_resolved() {
        let cl = |extra: &[&str]| {
            let extra: Vec<String> = extra.iter().map(|s| s.to_string()).collect();
            let cl = node_command_line(
                Path::new("/x/fly_drive"),
                &[],
                "/fly",
                Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/config/stand.yaml")),
                &extra,
            );
            drive_clock_mode(&cl[1..]).unwrap()
        };
        assert_eq!(cl(&[]), "lockstep", "the stand's parameter file");
        assert_eq!(cl(&["-p", "clock_mode:=real_time"]), "real_time");
        assert_eq!(
            cl(&["-p", "fly_plant:clock_mode:=real_time"]),
            "lockstep",
            "another node's"
        );
        let bad: Vec<String> = ["--ros-args", "-p", "clock_mode:=sideways"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let e = drive_clock_mode(&bad).unwrap_err();
        assert!(format!("{e:#}").contains("clock_mode"), "{e:#}");
    }

    #[test]
    fn command_line_carries_namespace_params_and_extras() {
        let cl = node_command_line(
            Path::new("/x/fly_drive"),
            &[],
            "/fly2",
            Path::new("config/stand.yaml"),
            &["-p".into(), "drive_rate_hz:=5000.0".into()],
        );
        assert_eq!(
            cl,
            [
                "/x/fly_drive",
                "--ros-args",
                "-r",
                "__ns:=/fly2",
                "--params-file",
                "config/stand.yaml",
                "--enclave",
                "/fly2/fly_drive",
                "-p",
                "drive_rate_hz:=5000.0"
            ]
        );
    }

    #[test]
    fn recorder_flags_come_before_the_ros_arguments() {
        let own = ["-o".to_string(), "run/bag".into(), "-a".into()];
        let cl = node_command_line(
            Path::new("/x/fly_recorder"),
            &own,
            "/fly",
            Path::new("s.yaml"),
            &[],
        );
        assert_eq!(
            cl,
            [
                "/x/fly_recorder",
                "-o",
                "run/bag",
                "-a",
                "--ros-args",
                "-r",
                "__ns:=/fly",
                "--params-file",
                "s.yaml",
                "--enclave",
                "/fly/fly_recorder"
            ]
        );
    }

    #[test]
    fn unknown_node_lists_valid_ones() {
        let e = check_nodes(&["fly_wing".into()]).unwrap_err().to_string();
        assert!(
            e.contains("fly_wing") && e.contains("fly_drive, fly_recorder"),
            "{e}"
        );
    }
}
