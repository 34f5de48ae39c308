//! A DDS stack that stops while its process lives on is detected: the process logs the cause and
//! exits with `dds_health::EXIT_DDS_STOPPED`. The fault is real: a child (this test binary run
//! again) opens a participant the way every node does, then puts /dev/null in place of rustdds's
//! epoll descriptors, so its event loop and discovery threads fail their next poll and end.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use fly_node::dds_health;

const CHILD: &str = "FLY_DDS_HEALTH_CHILD";

/// Descriptors of this process that are epoll instances.
fn epoll_fds() -> Vec<i32> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc/self/fd")
        .expect("/proc/self/fd")
        .flatten()
    {
        let Ok(target) = std::fs::read_link(e.path()) else {
            continue;
        };
        if target.to_string_lossy() == "anon_inode:[eventpoll]" {
            if let Some(fd) = e.file_name().to_str().and_then(|s| s.parse().ok()) {
                out.push(fd);
            }
        }
    }
    out
}

/// The child: a participant with its watch, a shutdown flag, then the fault. Runs only when the
/// parent test starts it.
#[test]
#[ignore = "run by dds_stack_that_stops_is_detected_and_the_process_exits_naming_it"]
fn child_breaks_its_dds_stack() {
    if std::env::var_os(CHILD).is_none() {
        return;
    }
    fly_node::testing::assert_private_netns();
    fly_node::logging::init("dds_health_child", None);
    let rt = tokio::runtime::Runtime::new().expect("runtime");
    rt.block_on(async {
        let shutdown = fly_node::Shutdown::on_signals().expect("signals");
        // Only rustdds's epoll instances are closed: take the runtime's before the participant.
        let runtime_fds = epoll_fds();
        let discovery = fly_node::Discovery::from_env(|k| std::env::var(k).ok()).expect("env");
        let participant = discovery
            .participant(&fly_node::security::Security::Off)
            .expect("participant");
        let threads = dds_health::dds_threads();
        assert!(threads.len() >= 2, "rustdds threads: {threads:?}");
        let fds: Vec<i32> = epoll_fds()
            .into_iter()
            .filter(|fd| !runtime_fds.contains(fd))
            .collect();
        assert!(!fds.is_empty(), "rustdds opened no epoll instance");
        println!("child: replacing epoll fds {fds:?} by /dev/null");
        let null = std::fs::File::open("/dev/null").expect("/dev/null");
        for fd in fds {
            // SAFETY: dup2 onto a descriptor this process owns: it stays open (so its owner's
            // close later is valid) but is no longer an epoll instance, and rustdds's next
            // epoll_wait on it fails with EINVAL, which is the fault under test.
            let r = unsafe { libc::dup2(std::os::fd::AsRawFd::as_raw_fd(&null), fd) };
            assert_eq!(r, fd, "dup2 onto {fd}");
        }
        // The watch triggers the flag, then exits the process after its grace time.
        shutdown.wait().await;
        println!("child: shutdown flag triggered: {:?}", dds_health::fault());
        assert!(dds_health::check().is_err());
        drop(participant);
        std::future::pending::<()>().await;
    });
}

#[test]
fn dds_stack_that_stops_is_detected_and_the_process_exits_naming_it() {
    fly_node::testing::assert_private_netns();
    let exe = std::env::current_exe().expect("current_exe");
    let start = Instant::now();
    let mut child = Command::new(exe)
        .args([
            "--exact",
            "child_breaks_its_dds_stack",
            "--ignored",
            "--nocapture",
        ])
        .env(CHILD, "1")
        .env("ROS_DOMAIN_ID", "201")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn child");
    let deadline = Duration::from_secs(30);
    let status = loop {
        if let Some(st) = child.try_wait().expect("try_wait") {
            break st;
        }
        if start.elapsed() > deadline {
            let _ = child.kill();
            panic!("the child did not exit within {deadline:?} of breaking its DDS stack");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let out = child.wait_with_output().expect("output");
    let log = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        status.code(),
        Some(dds_health::EXIT_DDS_STOPPED),
        "child exit status {status}; log:\n{log}"
    );
    assert!(
        log.contains("the DDS stack stopped") && log.contains("RustDDS"),
        "the log names no cause:\n{log}"
    );
    assert!(
        log.contains("child: shutdown flag triggered: Some("),
        "the shutdown flag was not triggered:\n{log}"
    );
}

/// A participant dropped on its own discovery or event-loop thread (the thread held the last
/// reference) does not join that thread from itself: pins the rustdds patch (patched/README.md,
/// rustdds section 5). Unpatched, `JoinHandle::join` on oneself panicked "failed to join
/// thread: Resource deadlock avoided" (seen at the exit of `flystand param set`); the guard does
/// not exist in the unpatched crate, so this does not compile there.
#[test]
fn a_thread_never_joins_itself() {
    let (tx, rx) = std::sync::mpsc::channel::<std::thread::JoinHandle<()>>();
    let (done_tx, done_rx) = std::sync::mpsc::channel();
    let h = std::thread::spawn(move || {
        let own = rx.recv().expect("own handle");
        // Joining oneself would panic (EDEADLK): the guard detaches instead.
        done_tx
            .send(rustdds::join_unless_current(own).expect("no panic"))
            .expect("send");
    });
    // The thread gets its own handle (as a participant dropped on its own thread would).
    tx.send(h).expect("send");
    let joined = done_rx
        .recv_timeout(std::time::Duration::from_secs(10))
        .expect("the thread answered");
    assert!(!joined, "it joined itself");
    // Another thread's handle is joined.
    let other = std::thread::spawn(|| {});
    assert!(rustdds::join_unless_current(other).expect("joined"));
}
