//! Detects a DDS stack that stopped while its process lives on.
//!
//! rustdds runs each participant on two threads, its event loop and discovery. If either ends
//! while the participant is alive (a poll error it cannot survive, a panic), the process can no
//! longer send or receive, yet nothing else notices. [`build_watched`] checks those threads every
//! 100 ms; when one has ended it logs the cause, records it ([`fault`]), triggers every shutdown
//! flag made by [`Shutdown::on_signals`](crate::Shutdown::on_signals), and exits the process with
//! [`EXIT_DDS_STOPPED`] if it has not exited by itself within 3 s. Node executables return
//! [`check`]'s error after their loop ends, so they exit non-zero naming the cause either way.

use std::collections::BTreeMap;
use std::sync::{Mutex, OnceLock};
use std::time::Duration;

use crate::Shutdown;

/// Exit status of a process whose DDS stack stopped (`EX_SOFTWARE`).
pub const EXIT_DDS_STOPPED: i32 = 70;

/// How often the threads are checked.
const PERIOD: Duration = Duration::from_millis(100);
/// How long a process may take to exit by itself after a fault.
const GRACE: Duration = Duration::from_secs(3);

static FAULT: OnceLock<String> = OnceLock::new();
static FLAGS: Mutex<Vec<Shutdown>> = Mutex::new(Vec::new());

/// The DDS stack stopped: the cause.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("the DDS stack stopped: {0}")]
pub struct DdsStopped(pub String);

/// The cause, if this process's DDS stack stopped.
pub fn fault() -> Option<&'static str> {
    FAULT.get().map(String::as_str)
}

/// `Err` naming the cause if this process's DDS stack stopped.
pub fn check() -> Result<(), DdsStopped> {
    match fault() {
        Some(cause) => Err(DdsStopped(cause.to_string())),
        None => Ok(()),
    }
}

/// Triggers `flag` when the DDS stack stops.
pub(crate) fn on_fault(flag: Shutdown) {
    if fault().is_some() {
        flag.trigger();
    }
    if let Ok(mut v) = FLAGS.lock() {
        v.push(flag);
    }
}

/// rustdds's threads of this process, by thread id: `(tid, name)`. Linux names are cut to 15
/// bytes (`RustDDS Partici`, `RustDDS discove`).
pub fn dds_threads() -> BTreeMap<u32, String> {
    let mut out = BTreeMap::new();
    let Ok(dir) = std::fs::read_dir("/proc/self/task") else {
        return out;
    };
    for entry in dir.flatten() {
        let Some(tid) = entry
            .file_name()
            .to_str()
            .and_then(|s| s.parse::<u32>().ok())
        else {
            continue;
        };
        if let Ok(name) = std::fs::read_to_string(entry.path().join("comm")) {
            let name = name.trim_end().to_string();
            if name.starts_with("RustDDS") {
                out.insert(tid, name);
            }
        }
    }
    out
}

fn alive(tid: u32) -> bool {
    std::path::Path::new(&format!("/proc/self/task/{tid}")).exists()
}

/// Builds a participant with `build` and watches the rustdds threads it starts; the watch stops
/// once the participant is dropped. Builds are serialised, so the threads that appear during one
/// are that participant's even when several are made at once (tests do).
pub fn build_watched<E>(
    build: impl FnOnce() -> Result<rustdds::DomainParticipant, E>,
) -> Result<rustdds::DomainParticipant, E> {
    static BUILDING: Mutex<()> = Mutex::new(());
    let guard = BUILDING.lock().unwrap_or_else(|e| e.into_inner());
    let before = dds_threads();
    let participant = build()?;
    let threads: Vec<(u32, String)> = dds_threads()
        .into_iter()
        .filter(|(tid, _)| !before.contains_key(tid))
        .collect();
    drop(guard);
    watch(&participant, threads);
    Ok(participant)
}

fn watch(participant: &rustdds::DomainParticipant, threads: Vec<(u32, String)>) {
    if threads.is_empty() {
        log::debug!("dds_health: no rustdds threads to watch (not Linux?)");
        return;
    }
    let weak = participant.weak_clone();
    let spawned = std::thread::Builder::new()
        .name("fly dds watch".into())
        .spawn(move || loop {
            std::thread::sleep(PERIOD);
            // Checked while holding the participant: its own drop cannot end the threads then.
            let Some(dp) = weak.clone().upgrade() else {
                return;
            };
            let ended = threads.iter().find(|(tid, _)| !alive(*tid)).cloned();
            drop(dp);
            if let Some((tid, name)) = ended {
                stopped(&format!(
                    "its thread {name:?} (tid {tid}) ended while the participant was in use; \
                     the process can no longer communicate"
                ));
                return;
            }
        });
    if let Err(e) = spawned {
        log::warn!("dds_health: cannot start the watch thread: {e}");
    }
}

fn stopped(cause: &str) {
    if FAULT.set(cause.to_string()).is_err() {
        return;
    }
    log::error!("the DDS stack stopped: {cause}; shutting down (exit status {EXIT_DDS_STOPPED})");
    if let Ok(v) = FLAGS.lock() {
        for f in v.iter() {
            f.trigger();
        }
    }
    std::thread::sleep(GRACE);
    log::error!("the DDS stack stopped: {cause}; still running after {GRACE:?}: exiting now");
    std::process::exit(EXIT_DDS_STOPPED);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_fault_by_default_and_check_is_ok() {
        assert_eq!(fault(), None);
        assert_eq!(check(), Ok(()));
    }

    #[test]
    fn dds_threads_lists_only_rustdds_threads() {
        let (release, wait) = std::sync::mpsc::channel::<()>();
        let (ready, started) = std::sync::mpsc::channel::<()>();
        // std names a thread before it runs the closure: once it says so, the name is set.
        let t = std::thread::Builder::new()
            .name("RustDDS test".into())
            .spawn(move || {
                ready.send(()).expect("ready");
                wait.recv()
            })
            .expect("spawn");
        started.recv().expect("started");
        let seen = dds_threads();
        release.send(()).expect("send");
        assert!(seen.values().any(|n| n == "RustDDS test"), "{seen:?}");
        assert!(seen.values().all(|n| n.starts_with("RustDDS")), "{seen:?}");
        t.join().expect("join").expect("recv");
        // The kernel may list an exiting thread a moment after join returns.
        let start = std::time::Instant::now();
        while dds_threads().values().any(|n| n == "RustDDS test") {
            assert!(
                start.elapsed() < Duration::from_secs(5),
                "ended thread still listed"
            );
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}
