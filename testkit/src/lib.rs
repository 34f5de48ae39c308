//! fly_testkit: the test kit of flystand's cross-process tests (a dev-dependency of the top-level
//! crate and of the node crates). Starts processes as children ([`Stand`], on
//! [`fly_node::process`], the supervision `flystand launch` uses), waits on conditions (never on
//! fixed sleeps), captures each process's log, kills everything it started when the test ends or
//! panics (and, through `PR_SET_PDEATHSIG`, when the test process itself dies), and prints the logs
//! of a failed test. [`probe`] and [`graph`] watch topics and discovery; [`shell`] is the node
//! shell tests' support (a node process, an in-process fly_node peer).
//!
//! Every test that opens DDS runs inside a private loopback-only network namespace (the test command
//! `scripts/test` arranges it); [`Stand::new`] refuses to run anywhere else. Each `Stand` gets its own
//! `ROS_DOMAIN_ID`, so tests running in parallel threads do not see each other's topics.
//!
//! It depends on no node crate: tests name executables by path (`env!("CARGO_BIN_EXE_..")`, or
//! [`bin_path`], which finds them beside the test binary).
// A test kit: a failed set-up is a failed test, so it panics with what failed.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU16, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use fly_node::process::{Output, Process};

pub mod graph;
pub mod probe;
pub mod shell;
pub use probe::Probe;

/// Domain ids handed out to the stands of one test binary (binaries run one after another).
static NEXT_DOMAIN: AtomicU16 = AtomicU16::new(1);

/// Panics unless this process is in a network namespace whose only interface is `lo` (run the
/// tests with scripts/test).
pub fn assert_private_netns() {
    fly_node::testing::assert_private_netns();
}

/// `target/<profile>`: the folder of the workspace's executables (test binaries live in its
/// `deps/`).
pub fn profile_dir() -> PathBuf {
    let me = std::env::current_exe().expect("current_exe");
    me.parent()
        .and_then(Path::parent)
        .expect("target/<profile>")
        .to_path_buf()
}

/// Path of a workspace executable (`fly_drive`, `flystand`, ...) built beside the test binary.
pub fn bin_path(exe: &str) -> PathBuf {
    let p = profile_dir().join(exe);
    assert!(
        p.exists(),
        "executable {} not built; build the workspace first (`cargo build --workspace --bins`, \
         which scripts/test does)",
        p.display()
    );
    p
}

/// The repository root.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("testkit/ sits in the repository root")
        .to_path_buf()
}

/// Path of the venv python holding the independent peers (created by `scripts/python-env`).
pub fn python() -> PathBuf {
    if let Ok(p) = std::env::var("FLYSTAND_PYTHON") {
        return PathBuf::from(p);
    }
    let out = Command::new(repo_root().join("scripts/python-env"))
        .stderr(Stdio::inherit())
        .output()
        .expect("run scripts/python-env");
    assert!(out.status.success(), "scripts/python-env failed");
    PathBuf::from(String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// Runs `tests/python/SCRIPT ARGS` (an independent reader) to its end and parses its stdout as
/// one JSON value; panics with its stderr if it fails.
pub fn python_json<S: AsRef<std::ffi::OsStr>>(script: &str, args: &[S]) -> serde_json::Value {
    let out = Command::new(python())
        .arg(repo_root().join("tests/python").join(script))
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("run {script}: {e}"));
    assert!(
        out.status.success(),
        "{script} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{script}: stdout is not JSON ({e})"))
}

/// Polls `cond` every few milliseconds until it holds or `timeout` passes.
/// Returns how long it took, or an error naming `what` and the timeout.
pub fn wait_until(
    timeout: Duration,
    what: &str,
    cond: impl FnMut() -> bool,
) -> Result<Duration, String> {
    fly_node::process::wait_until(timeout, what, cond).map_err(|e| e.to_string())
}

/// One child process of a stand.
pub struct Proc {
    pub name: String,
    process: Process,
    log_path: PathBuf,
}

impl Proc {
    pub fn pid(&self) -> u32 {
        self.process.pid()
    }

    /// The process's combined stdout and stderr so far.
    pub fn log(&self) -> String {
        std::fs::read_to_string(&self.log_path).unwrap_or_default()
    }

    /// Exit status if the process has exited (does not block).
    pub fn try_status(&mut self) -> Option<ExitStatus> {
        self.process.try_status()
    }

    /// Sends a signal (e.g. `libc::SIGINT`, `libc::SIGKILL`).
    pub fn signal(&mut self, sig: i32) {
        self.process.signal(sig);
    }

    /// Waits for the process to exit, up to `timeout`.
    pub fn wait_exit(&mut self, timeout: Duration) -> Result<ExitStatus, String> {
        self.process.wait_exit(timeout).map_err(|e| e.to_string())
    }

    /// Waits until the log contains `needle`.
    pub fn wait_log(&mut self, timeout: Duration, needle: &str) -> Result<Duration, String> {
        let what = format!("{} to log {needle:?}", self.name);
        wait_until(timeout, &what, || self.log().contains(needle))
    }

    fn stop(&mut self) {
        self.process.stop(libc::SIGTERM, Duration::from_secs(3));
    }
}

/// A set of processes under test, sharing one DDS domain and one log folder.
pub struct Stand {
    pub name: String,
    pub domain_id: u16,
    pub dir: tempfile::TempDir,
    procs: Vec<Proc>,
    keep_logs: bool,
}

impl Stand {
    /// A new stand for test `name`, in a fresh DDS domain. Panics outside a private namespace.
    pub fn new(name: &str) -> Stand {
        assert_private_netns();
        Stand::new_without_dds(name)
    }

    /// A stand for processes that open no DDS participant (no namespace check).
    pub fn new_without_dds(name: &str) -> Stand {
        let domain_id = NEXT_DOMAIN.fetch_add(1, Ordering::SeqCst);
        assert!(domain_id <= 232, "out of DDS domain ids in one test binary");
        Stand {
            name: name.to_string(),
            domain_id,
            dir: tempfile::Builder::new()
                .prefix(&format!("flystand-{name}-"))
                .tempdir()
                .expect("tempdir"),
            procs: Vec::new(),
            keep_logs: std::env::var_os("FLYSTAND_KEEP_LOGS").is_some(),
        }
    }

    /// Starts `program` with `args` as a child named `name`, in this stand's domain.
    pub fn spawn(&mut self, name: &str, program: impl AsRef<Path>, args: &[&str]) -> &mut Proc {
        self.spawn_env(name, program, args, &[])
    }

    /// Like [`Stand::spawn`], with extra environment variables.
    pub fn spawn_env(
        &mut self,
        name: &str,
        program: impl AsRef<Path>,
        args: &[&str],
        env: &[(&str, &str)],
    ) -> &mut Proc {
        let log_path = self.dir.path().join(format!("{name}.log"));
        let mut cmd = Command::new(program.as_ref());
        cmd.args(args)
            .env("ROS_DOMAIN_ID", self.domain_id.to_string())
            .env("RUST_BACKTRACE", "1");
        for (k, v) in env {
            cmd.env(k, v);
        }
        let process = Process::spawn(name, cmd, Output::File(log_path.clone()), libc::SIGKILL)
            .unwrap_or_else(|e| panic!("spawn {name}: {e}"));
        self.procs.push(Proc {
            name: name.to_string(),
            process,
            log_path,
        });
        self.procs.last_mut().expect("just pushed")
    }

    /// The child named `name`.
    pub fn proc(&mut self, name: &str) -> &mut Proc {
        self.procs
            .iter_mut()
            .rev()
            .find(|p| p.name == name)
            .unwrap_or_else(|| panic!("no process named {name}"))
    }

    /// Panics (printing logs) if any child has exited.
    pub fn assert_all_running(&mut self) {
        for p in &mut self.procs {
            if let Some(st) = p.try_status() {
                panic!("{} exited unexpectedly with {st}", p.name);
            }
        }
    }

    /// A probe collecting messages of `topic` in this stand's domain.
    pub fn probe<T>(&self, topic: &str, pkg: &str, type_name: &str) -> Probe<T>
    where
        T: serde::de::DeserializeOwned + Send + 'static,
    {
        Probe::new(self.domain_id, topic, pkg, type_name)
    }

    /// All logs, each headed by its process name.
    pub fn logs(&self) -> String {
        let mut s = String::new();
        for p in &self.procs {
            s.push_str(&format!("----- {} (pid {}) -----\n", p.name, p.pid()));
            s.push_str(&p.log());
            s.push('\n');
        }
        s
    }
}

impl Drop for Stand {
    fn drop(&mut self) {
        for p in self.procs.iter_mut().rev() {
            p.stop();
        }
        if std::thread::panicking() {
            eprintln!(
                "===== logs of stand {} (domain {}) =====\n{}",
                self.name,
                self.domain_id,
                self.logs()
            );
        }
        if self.keep_logs {
            let kept = self.dir.path().to_path_buf();
            eprintln!("logs kept in {}", kept.display());
            std::mem::forget(std::mem::replace(
                &mut self.dir,
                tempfile::tempdir().expect("tempdir"),
            ));
        }
    }
}

/// Shared, growable record of what a background thread saw.
pub type Shared<T> = Arc<Mutex<Vec<T>>>;
