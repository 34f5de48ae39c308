//! The node shell tests' support (`use fly_testkit::shell as support;` in each node crate's
//! tests): node processes with captured logs, an in-process fly_node peer that publishes and
//! collects topics, and condition waits (never fixed sleeps). Every DDS test runs inside
//! `unshare -n` (checked), each test in its own `ROS_DOMAIN_ID`.

use std::{
    path::PathBuf,
    process::{Command, ExitStatus},
    sync::{Arc, Mutex},
    time::{Duration, Instant},
};

use fly_msgs::{diagnostic_msgs::DiagnosticArray, topics::Topic, RosMessage, Validate};
use fly_node::process::{Output, Process};
use fly_node::{FlyNode, NodeBuilder, Pub};

pub use crate::{assert_private_netns, wait_until};

/// The stand's parameter file.
pub fn stand_yaml() -> PathBuf {
    crate::repo_root().join("config/stand.yaml")
}

/// A fresh folder for one test's files (unique per call).
pub fn test_dir(name: &str) -> PathBuf {
    static N: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let k = N.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    // `target/tmp`, where cargo's CARGO_TARGET_TMPDIR points.
    let tmp = crate::profile_dir()
        .parent()
        .map_or_else(std::env::temp_dir, |t| t.join("tmp"));
    let d = tmp.join(format!("{name}-{}-{k}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create test dir");
    d
}

/// A node process with its stdout and stderr captured in a file; killed on drop.
pub struct NodeProc {
    pub name: String,
    process: Process,
    log_path: PathBuf,
}

impl NodeProc {
    /// Starts `exe` with `args` in DDS domain `domain`, logging into `dir`. Panics outside a
    /// private network namespace (a node opens DDS).
    pub fn spawn(exe: &str, args: &[&str], domain: u16, dir: &std::path::Path) -> NodeProc {
        assert_private_netns();
        let name = std::path::Path::new(exe)
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| exe.to_string());
        // One log per start (a restarted node does not overwrite its predecessor's).
        static STARTS: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let k = STARTS.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        let log_path = dir.join(format!("{name}-{k}.log"));
        let mut cmd = Command::new(exe);
        cmd.args(args)
            .env("ROS_DOMAIN_ID", domain.to_string())
            .env("RUST_BACKTRACE", "1");
        // The parent-death signal is SIGKILL as for a stand's processes: a node is never left
        // running by a test binary that died.
        let process = Process::spawn(&name, cmd, Output::File(log_path.clone()), libc::SIGKILL)
            .unwrap_or_else(|e| panic!("spawn {exe}: {e}"));
        NodeProc {
            name,
            process,
            log_path,
        }
    }

    /// Output so far.
    pub fn log(&self) -> String {
        std::fs::read_to_string(&self.log_path).unwrap_or_default()
    }

    /// Exit status, if it has exited.
    pub fn try_status(&mut self) -> Option<ExitStatus> {
        self.process.try_status()
    }

    /// Waits for the exit, up to `timeout`.
    pub fn wait_exit(&mut self, timeout: Duration) -> ExitStatus {
        match self.process.wait_exit(timeout) {
            Ok(st) => st,
            Err(e) => panic!("{e}\n--- log of {} ---\n{}", self.name, self.log()),
        }
    }

    /// Waits until the log contains `needle`.
    pub fn wait_log(&mut self, timeout: Duration, needle: &str) {
        let what = format!("{} to log {needle:?}", self.name);
        if let Err(e) = wait_until(timeout, &what, || self.log().contains(needle)) {
            panic!("{e}\n--- log of {} ---\n{}", self.name, self.log());
        }
    }

    /// Sends a signal by name (`INT`, `TERM`, `KILL`, `USR1`, `STOP`, `CONT`, `HUP`).
    pub fn signal(&mut self, sig: &str) {
        let sig = match sig {
            "INT" => libc::SIGINT,
            "TERM" => libc::SIGTERM,
            "KILL" => libc::SIGKILL,
            "USR1" => libc::SIGUSR1,
            "STOP" => libc::SIGSTOP,
            "CONT" => libc::SIGCONT,
            "HUP" => libc::SIGHUP,
            other => panic!("unknown signal name {other:?}"),
        };
        self.process.signal(sig);
    }

    /// Panics with the log if the process has exited.
    pub fn assert_running(&mut self) {
        if let Some(s) = self.try_status() {
            panic!("{} exited with {s}\n--- log ---\n{}", self.name, self.log());
        }
    }
}

impl Drop for NodeProc {
    fn drop(&mut self) {
        self.process.kill();
        if std::thread::panicking() {
            eprintln!("----- log of {} -----\n{}", self.name, self.log());
        }
    }
}

/// Messages collected on one topic, with receive instants.
pub struct Collected<T> {
    msgs: Arc<Mutex<Vec<(Instant, T)>>>,
    topic: String,
}

impl<T: Clone> Collected<T> {
    /// Number received so far.
    pub fn count(&self) -> usize {
        self.msgs.lock().map(|m| m.len()).unwrap_or(0)
    }
    /// A copy of what arrived so far.
    pub fn all(&self) -> Vec<T> {
        self.msgs
            .lock()
            .map(|m| m.iter().map(|(_, x)| x.clone()).collect())
            .unwrap_or_default()
    }
    /// With receive instants.
    pub fn timed(&self) -> Vec<(Instant, T)> {
        self.msgs.lock().map(|m| m.clone()).unwrap_or_default()
    }
    /// The latest message.
    pub fn last(&self) -> Option<T> {
        self.msgs
            .lock()
            .ok()
            .and_then(|m| m.last().map(|(_, x)| x.clone()))
    }
    /// Waits until `pred` holds over what arrived; panics with `what` on timeout.
    pub fn wait_for(
        &self,
        timeout: Duration,
        what: &str,
        mut pred: impl FnMut(&[T]) -> bool,
    ) -> Duration {
        let what = format!("{what} on {}", self.topic);
        wait_until(timeout, &what, || pred(&self.all())).unwrap_or_else(|e| panic!("{e}"))
    }
    /// Forgets what arrived.
    pub fn clear(&self) {
        if let Ok(mut m) = self.msgs.lock() {
            m.clear();
        }
    }
}

/// An in-process ROS 2 peer (a fly_node node in namespace `/fly`) in one DDS domain.
pub struct Peer {
    pub rt: tokio::runtime::Runtime,
    pub node: FlyNode,
}

impl Peer {
    /// A peer node in `domain`.
    pub fn new(domain: u16) -> Peer {
        assert_private_netns();
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .expect("tokio runtime");
        let node = rt.block_on(async {
            NodeBuilder::new(&format!("test_peer_{}_{domain}", std::process::id()))
                .args(Vec::<String>::new())
                .env([("ROS_DOMAIN_ID", domain.to_string())])
                .build()
                .expect("peer node")
        });
        Peer { rt, node }
    }

    /// Collects every valid message of `topic`.
    pub fn collect<T: RosMessage + Validate + Clone + Send + 'static>(
        &mut self,
        topic: &Topic,
    ) -> Collected<T> {
        let _guard = self.rt.enter();
        let sub = self.node.subscription::<T>(topic).expect("subscription");
        let msgs = Arc::new(Mutex::new(Vec::new()));
        let m = Arc::clone(&msgs);
        let name = sub.topic().to_string();
        self.rt.spawn(async move {
            while let Ok((msg, _)) = sub.recv().await {
                if let Ok(mut v) = m.lock() {
                    v.push((Instant::now(), msg));
                }
            }
        });
        Collected { msgs, topic: name }
    }

    /// A publisher on `topic`.
    pub fn publisher<T: RosMessage>(&mut self, topic: &Topic) -> Pub<T> {
        let _guard = self.rt.enter();
        self.node.publisher::<T>(topic).expect("publisher")
    }

    /// Publishes `msg` until `done` holds (each try 20 ms apart), so discovery delays do not matter.
    pub fn publish_until<T: RosMessage + Clone>(
        &self,
        p: &Pub<T>,
        msg: &T,
        timeout: Duration,
        what: &str,
        mut done: impl FnMut() -> bool,
    ) {
        let start = Instant::now();
        loop {
            let _ = p.publish(msg.clone());
            let t = Instant::now();
            while t.elapsed() < Duration::from_millis(20) {
                if done() {
                    return;
                }
                std::thread::sleep(Duration::from_millis(2));
            }
            assert!(
                start.elapsed() < timeout,
                "timed out after {timeout:?} publishing until {what}"
            );
        }
    }
}

/// Value of `key` in the latest status named `node` among collected `/diagnostics` arrays.
pub fn diag_value(arrays: &[DiagnosticArray], node: &str, key: &str) -> Option<String> {
    arrays
        .iter()
        .rev()
        .flat_map(|a| a.status.iter())
        .find(|s| s.name == node)
        .and_then(|s| {
            s.values
                .iter()
                .find(|kv| kv.key == key)
                .map(|kv| kv.value.clone())
        })
}

/// Runs `exe` with `args` to its exit (for start-up failures); returns status and output.
pub fn run_to_exit(
    exe: &str,
    args: &[&str],
    domain: u16,
    timeout: Duration,
) -> (ExitStatus, String) {
    let dir = test_dir("exit");
    let mut p = NodeProc::spawn(exe, args, domain, &dir);
    let st = p.wait_exit(timeout);
    (st, p.log())
}

/// Starts `exe` with the stand's parameter file and then `extra` ROS arguments, and asserts that it
/// stops at start-up with a log that names every one of `needles`; returns the log.
pub fn assert_stops_at_start_up(
    exe: &str,
    extra: &[&str],
    domain: u16,
    timeout: Duration,
    needles: &[&str],
) -> String {
    let y = stand_yaml().display().to_string();
    let mut args = vec!["--ros-args", "--params-file", y.as_str()];
    args.extend_from_slice(extra);
    let (st, log) = run_to_exit(exe, &args, domain, timeout);
    assert!(
        !st.success(),
        "{exe} {args:?} did not stop at start-up: {log}"
    );
    for n in needles {
        assert!(
            log.contains(n),
            "{exe} {args:?}: the log does not name {n:?}: {log}"
        );
    }
    log
}

/// Starts `exe` with stand.yaml plus a second parameter file `typo.yaml` holding `yaml` (a name
/// the node does not declare) and checks that it stops, naming the name and the file.
pub fn assert_rejects_unknown_parameter(
    exe: &str,
    yaml: &str,
    domain: u16,
    timeout: Duration,
    name: &str,
) -> String {
    let dir = test_dir("unknown_parameter");
    let typo = params_file(&dir, "typo.yaml", yaml).display().to_string();
    assert_stops_at_start_up(
        exe,
        &["--params-file", &typo],
        domain,
        timeout,
        &[name, "typo.yaml"],
    )
}

/// Writes a parameter file `name` in `dir` holding `text` (give it as a second `--params-file`:
/// later files win).
pub fn params_file(dir: &std::path::Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write params");
    p
}
