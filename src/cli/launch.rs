//! `flystand launch`: starts the node set as separate processes from one parameter file (like
//! `ros2 launch`), prefixes their logs, restarts none, and stops all of them on Ctrl-C or SIGTERM,
//! or as soon as one exits (saying which and why), except the recorder: when it fails,
//! `--on-recorder-failure` says what happens (default: the drive is held safe, the other nodes
//! keep running, and launch exits non-zero at the end naming the failure). The supervision
//! itself is [`crate::supervisor`].

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use anyhow::bail;

pub use crate::supervisor::Args;
use crate::supervisor::{describe, NodeSet, Outcome};

pub fn run(args: Args) -> anyhow::Result<()> {
    let stop = Arc::new(AtomicBool::new(false));
    signal_hook::flag::register(signal_hook::consts::SIGINT, stop.clone())?;
    signal_hook::flag::register(signal_hook::consts::SIGTERM, stop.clone())?;
    let mut set = NodeSet::start(&args)?;
    eprintln!(
        "[launch] started {}; Ctrl-C stops all",
        set.names().join(", ")
    );
    let outcome = set.supervise(&stop, args.on_recorder_failure);
    set.stop_all();
    crate::container::Container::end_shared();
    match outcome {
        Outcome::Interrupted => match set.recorder_failure() {
            Some(what) => bail!("{what}; all nodes stopped on request"),
            None => {
                eprintln!("[launch] all nodes stopped");
                Ok(())
            }
        },
        Outcome::Died { name, status } => {
            bail!("{name} {}; stopped the other nodes", describe(status))
        }
    }
}
