//! Where composed nodes run (docs/composition.md): [`Components`], loaded and unloaded by name
//! with their executables' command lines. `flystand launch --composed` starts one
//! `fly_container` child process per run ([`Container::shared`]) and every node set of the run
//! loads into it; `flystand experiment --composed` runs in `fly_container` itself, which hosts
//! the nodes in its own process ([`host_in_process`]), beside the experiment.

use std::{
    collections::HashMap,
    io::{BufRead as _, Write as _},
    os::unix::process::ExitStatusExt as _,
    path::Path,
    process::{Child, ChildStdin, Command, ExitStatus, Stdio},
    sync::{mpsc, Arc, Mutex},
    time::Duration,
};

use anyhow::{bail, Context as _};

/// A running `fly_container`.
pub struct Container {
    child: Mutex<Child>,
    stdin: Mutex<Option<ChildStdin>>,
    replies: Mutex<mpsc::Receiver<serde_json::Value>>,
    /// Nodes that ended by themselves: their status.
    exited: Arc<Mutex<HashMap<String, String>>>,
}

/// How long a load or unload may take before the container is taken for stuck.
const ANSWER_WITHIN: Duration = Duration::from_secs(60);

/// A place composed nodes run in.
pub trait Components: Send + Sync {
    /// Starts node `name` with its command line `args` (without the program name), logging
    /// to `log_dir/NAME.log` (else stderr).
    fn load(&self, name: &str, args: &[String], log_dir: Option<&Path>) -> anyhow::Result<()>;
    /// Stops node `name` (as SIGINT stops its executable) and waits until it has ended.
    fn unload(&self, name: &str) -> ExitStatus;
    /// Whether node `name` ended by itself (0 if cleanly, else 1).
    fn exited(&self, name: &str) -> Option<ExitStatus>;
    /// Unloads every node, latest first.
    fn end(&self);
}

static SHARED: Mutex<Option<Arc<dyn Components>>> = Mutex::new(None);
static IN_PROCESS: std::sync::OnceLock<Arc<dyn Components>> = std::sync::OnceLock::new();

/// This process hosts the composed nodes itself (`fly_container experiment`): every
/// [`Container::shared`] is `c`.
pub fn host_in_process(c: Arc<dyn Components>) {
    let _ = IN_PROCESS.set(c);
}

/// Whether this process hosts the composed nodes itself.
pub fn in_process() -> bool {
    IN_PROCESS.get().is_some()
}

impl Container {
    /// The run's components: this process's own ([`host_in_process`]), else a `fly_container`
    /// started from `exe_dir` (with `env`, logs to `log_dir`) on first use.
    pub fn shared(
        exe_dir: &Path,
        log_dir: Option<&Path>,
        env: &[(&'static str, String)],
    ) -> anyhow::Result<Arc<dyn Components>> {
        if let Some(c) = IN_PROCESS.get() {
            return Ok(Arc::clone(c));
        }
        let mut s = SHARED
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some(c) = s.as_ref() {
            return Ok(Arc::clone(c));
        }
        let c: Arc<dyn Components> = Arc::new(Container::start(exe_dir, log_dir, env)?);
        *s = Some(Arc::clone(&c));
        Ok(c)
    }

    /// Ends the run's container (every node unloaded first, latest first).
    pub fn end_shared() {
        let c = SHARED
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .take();
        if let Some(c) = c.or_else(|| IN_PROCESS.get().cloned()) {
            c.end();
        }
    }

    fn start(
        exe_dir: &Path,
        log_dir: Option<&Path>,
        env: &[(&'static str, String)],
    ) -> anyhow::Result<Container> {
        let exe = exe_dir.join("fly_container");
        if !exe.is_file() {
            bail!(
                "executable {} not found (build with `cargo build --release --workspace --bins`, or give --exe-dir)",
                exe.display()
            );
        }
        let mut cmd = Command::new(&exe);
        if let Some(d) = log_dir {
            cmd.arg("--log-dir").arg(d);
        }
        cmd.envs(env.iter().map(|(k, v)| (*k, v)))
            .stdin(Stdio::piped())
            .stdout(Stdio::piped());
        let mut child = cmd
            .spawn()
            .with_context(|| format!("starting {}", exe.display()))?;
        let stdin = child.stdin.take();
        let stdout = child.stdout.take().context("fly_container stdout")?;
        let (tx, rx) = mpsc::channel();
        let exited = Arc::new(Mutex::new(HashMap::new()));
        let ex = Arc::clone(&exited);
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                let Ok(v) = serde_json::from_str::<serde_json::Value>(&line) else {
                    continue;
                };
                if let Some(n) = v.get("exited").and_then(|n| n.as_str()) {
                    let status = v["status"].as_str().unwrap_or("?").to_string();
                    if let Ok(mut e) = ex.lock() {
                        e.insert(n.to_string(), status);
                    }
                    continue;
                }
                if tx.send(v).is_err() {
                    break;
                }
            }
        });
        Ok(Container {
            child: Mutex::new(child),
            stdin: Mutex::new(stdin),
            replies: Mutex::new(rx),
            exited,
        })
    }

    /// Sends one command and waits for its answer.
    fn ask(&self, words: &[String]) -> anyhow::Result<serde_json::Value> {
        let line = serde_json::to_string(words)?;
        {
            let mut stdin = self
                .stdin
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            let w = stdin.as_mut().context("fly_container has ended")?;
            writeln!(w, "{line}").context("fly_container has ended")?;
            w.flush()?;
        }
        let rx = self
            .replies
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        rx.recv_timeout(ANSWER_WITHIN).with_context(|| {
            format!("fly_container did not answer `{line}` within {ANSWER_WITHIN:?}")
        })
    }
}

impl Components for Container {
    fn load(&self, name: &str, args: &[String], _log_dir: Option<&Path>) -> anyhow::Result<()> {
        if let Ok(mut e) = self.exited.lock() {
            e.remove(name);
        }
        let mut words = vec!["load".to_string(), name.to_string()];
        words.extend(args.iter().cloned());
        let v = self.ask(&words)?;
        match v.get("loaded").and_then(|n| n.as_str()) {
            Some(n) if n == name => Ok(()),
            _ => bail!(
                "fly_container cannot load {name}: {}",
                v.get("error").and_then(|e| e.as_str()).unwrap_or("?")
            ),
        }
    }

    fn unload(&self, name: &str) -> ExitStatus {
        if let Some(s) = self.exited(name) {
            return s;
        }
        let v = self.ask(&["unload".to_string(), name.to_string()]);
        match v
            .as_ref()
            .ok()
            .and_then(|v| v.get("status"))
            .and_then(|s| s.as_str())
        {
            Some("ok") => ExitStatus::from_raw(0),
            Some(other) => {
                eprintln!("[container] {name}: {other}");
                ExitStatus::from_raw(1 << 8)
            }
            None => ExitStatus::from_raw(1 << 8),
        }
    }

    fn exited(&self, name: &str) -> Option<ExitStatus> {
        let e = self.exited.lock().ok()?;
        let s = e.get(name)?;
        Some(ExitStatus::from_raw(if s == "ok" { 0 } else { 1 << 8 }))
    }

    /// Closes its stdin (every node unloaded, latest first) and waits for it to end.
    fn end(&self) {
        if let Ok(mut s) = self.stdin.lock() {
            s.take();
        }
        if let Ok(mut c) = self.child.lock() {
            let deadline = std::time::Instant::now() + Duration::from_secs(20);
            loop {
                match c.try_wait() {
                    Ok(Some(_)) | Err(_) => break,
                    Ok(None) if std::time::Instant::now() > deadline => {
                        eprintln!("[container] fly_container did not stop within 20 s; killing it");
                        let _ = c.kill();
                        let _ = c.wait();
                        break;
                    }
                    Ok(None) => std::thread::sleep(Duration::from_millis(20)),
                }
            }
        }
    }
}

impl Drop for Container {
    fn drop(&mut self) {
        self.end();
    }
}
