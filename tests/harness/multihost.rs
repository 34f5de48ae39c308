//! Hosts of `scripts/multihost` for a test: a sandbox (its own network and mount namespace,
//! network-namespace hosts on a bridge) as a child of the test's stand, and commands on it.

use std::path::PathBuf;
use std::time::Duration;

use super::{repo_root, Stand};

/// A running `scripts/multihost sandbox N`.
pub struct Hosts {
    script: PathBuf,
    /// The sandbox command's pid (`FLYSTAND_MULTIHOST_PID`).
    pid: String,
}

impl Hosts {
    /// Starts a sandbox of `n` hosts (hostA 10.213.0.1, hostB 10.213.0.2, ...) in `stand`.
    pub fn sandbox(stand: &mut Stand, n: usize) -> Hosts {
        let script = repo_root().join("scripts/multihost");
        let n_text = n.to_string();
        let p = stand.spawn(
            "hosts",
            &script,
            &["sandbox", &n_text, "--", "sleep", "900"],
        );
        p.wait_log(Duration::from_secs(30), &format!("{n} hosts up"))
            .unwrap_or_else(|e| panic!("{e}: {}", stand.proc("hosts").log()));
        let pid = stand.proc("hosts").pid().to_string();
        Hosts { script, pid }
    }

    /// Starts `scripts/multihost ARGS` as child `name`, entering the sandbox, with `env` added.
    pub fn spawn(&self, stand: &mut Stand, name: &str, args: &[&str], env: &[(&str, &str)]) {
        let mut all = vec![("FLYSTAND_MULTIHOST_PID", self.pid.as_str())];
        all.extend_from_slice(env);
        stand.spawn_env(name, &self.script, args, &all);
    }

    /// Starts `program ARGS` on `host` (`A`, `B`, ...) as child `name`.
    pub fn on(&self, stand: &mut Stand, name: &str, host: &str, program: &str, args: &[String]) {
        let mut all = vec!["exec", host, program];
        all.extend(args.iter().map(String::as_str));
        self.spawn(stand, name, &all, &[]);
    }

    /// Runs `scripts/multihost ARGS` (e.g. `loss 5`) to its end as child `name`; panics with
    /// its log unless it succeeds; returns the log.
    pub fn run(&self, stand: &mut Stand, name: &str, args: &[&str]) -> String {
        self.spawn(stand, name, args, &[]);
        let p = stand.proc(name);
        let st = p
            .wait_exit(Duration::from_secs(30))
            .unwrap_or_else(|e| panic!("{e}"));
        let log = p.log();
        assert!(st.success(), "scripts/multihost {args:?}: {log}");
        log
    }
}
