//! What the tests that force an interleaving of rustdds's threads share: a waker that holds the
//! thread waking it (rustdds calls wakers on its event-loop thread), and what the discovery
//! thread is doing, read from `/proc`.
#![allow(dead_code)] // each test crate uses a part of it

use std::{
    fmt::Debug,
    pin::Pin,
    sync::{mpsc, Arc, Condvar, Mutex},
    task::{Context, Poll, Wake, Waker},
    time::{Duration, Instant},
};

use futures::Stream;
use rustdds::{no_key::DataWriter, Subscriber, Topic};

/// A waker that, once woken, holds the waking thread until opened.
#[derive(Default)]
pub struct Gate {
    /// (woken, open)
    state: Mutex<(bool, bool)>,
    changed: Condvar,
}

impl Gate {
    pub fn wait_woken(&self, within: Duration) -> bool {
        let g = self.state.lock().unwrap();
        let (g, _) = self
            .changed
            .wait_timeout_while(g, within, |s| !s.0)
            .unwrap();
        g.0
    }
    pub fn open(&self) {
        self.state.lock().unwrap().1 = true;
        self.changed.notify_all();
    }
}

impl Wake for Gate {
    fn wake(self: Arc<Self>) {
        self.wake_by_ref();
    }
    fn wake_by_ref(self: &Arc<Self>) {
        let mut g = self.state.lock().unwrap();
        g.0 = true;
        self.changed.notify_all();
        while !g.1 {
            g = self.changed.wait(g).unwrap();
        }
    }
}

/// Opens the gates however the test ends, so the event loop is never left stalled.
pub struct OpenOnDrop(pub Vec<Arc<Gate>>);

impl Drop for OpenOnDrop {
    fn drop(&mut self) {
        for g in &self.0 {
            g.open();
        }
    }
}

/// Matches `writer` with `stream`, the samples of a reader of its own participant: writes until
/// one reached the reader (over loopback, rustdds patch 12) and takes whatever else was on its
/// way, then makes `gate` the reader's waker. The event loop wakes it at the next write, as it
/// sends the sample (in its writer pass, after it has taken discovery's notifications).
pub fn arm_own_reader<S, X, E>(
    writer: &DataWriter<String>,
    stream: &mut Pin<Box<S>>,
    gate: &Arc<Gate>,
    within: Duration,
) where
    S: Stream<Item = Result<X, E>>,
    E: Debug,
{
    let mut noop = Context::from_waker(Waker::noop());
    let start = Instant::now();
    'matched: loop {
        writer.write("matched".to_string(), None).unwrap();
        let sent = Instant::now();
        while sent.elapsed() < Duration::from_millis(200) {
            if let Poll::Ready(s) = Pin::as_mut(stream).poll_next(&mut noop) {
                s.expect("stream ended").expect("sample");
                break 'matched;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        assert!(start.elapsed() < within, "the pair never matched");
    }
    while let Poll::Ready(s) = Pin::as_mut(stream).poll_next(&mut noop) {
        s.expect("stream ended").expect("sample");
    }
    let waker = Waker::from(Arc::clone(gate));
    let p = Pin::as_mut(stream).poll_next(&mut Context::from_waker(&waker));
    assert!(p.is_pending(), "the reader got a sample");
}

/// Creates a reader of `topic` on another thread: `Ok` if that returned within `within`, else
/// how long it had waited (the thread is left to finish).
pub fn create_reader_within(
    subscriber: &Subscriber,
    topic: &Topic,
    within: Duration,
) -> Result<(), Duration> {
    let (done, created) = mpsc::channel();
    let (sub, topic) = (subscriber.clone(), topic.clone());
    let start = Instant::now();
    std::thread::spawn(move || {
        let r = sub.create_datareader_no_key_cdr::<String>(&topic, None);
        let _ = done.send(r.is_ok());
    });
    match created.recv_timeout(within) {
        Ok(ok) => {
            assert!(ok, "create_datareader failed");
            Ok(())
        }
        Err(_) => Err(start.elapsed()),
    }
}

/// The thread ids of rustdds's discovery threads (one per participant, all named alike).
pub fn discovery_threads() -> Vec<u32> {
    fly_node::dds_health::dds_threads()
        .into_iter()
        .filter_map(|(tid, name)| name.starts_with("RustDDS discov").then_some(tid))
        .collect()
}

/// The discovery thread of the process's only participant.
pub fn discovery_thread() -> u32 {
    let threads = discovery_threads();
    match threads[..] {
        [tid] => tid,
        _ => panic!("not one discovery thread: {threads:?}"),
    }
}

/// How often thread `tid` has given up the CPU by itself (each wait on a lock or a full queue
/// is one).
pub fn voluntary_switches(tid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/self/task/{tid}/status")).unwrap();
    status
        .lines()
        .find_map(|l| l.strip_prefix("voluntary_ctxt_switches:"))
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or_else(|| panic!("no voluntary_ctxt_switches in {status}"))
}

/// Whether thread `tid` sits in a futex wait (a lock or a full queue, not its poll) for
/// 100 ms on end, within `within`.
pub fn waits_in_futex(tid: u32, within: Duration) -> bool {
    // futex(2): 202 on x86_64, 98 on aarch64 (/proc/PID/task/TID/syscall: number first).
    const FUTEX: &str = if cfg!(target_arch = "aarch64") {
        "98"
    } else {
        "202"
    };
    let in_futex = || {
        std::fs::read_to_string(format!("/proc/self/task/{tid}/syscall"))
            .is_ok_and(|s| s.split_whitespace().next() == Some(FUTEX))
    };
    let start = Instant::now();
    let mut since: Option<Instant> = None;
    while start.elapsed() < within {
        if in_futex() {
            let t0 = *since.get_or_insert_with(Instant::now);
            if t0.elapsed() >= Duration::from_millis(100) {
                return true;
            }
        } else {
            since = None;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    false
}

/// Whether the discovery thread of the process's only participant sits in a futex wait for
/// 100 ms on end, within `within`.
pub fn discovery_waits(within: Duration) -> bool {
    waits_in_futex(discovery_thread(), within)
}

/// Where a thread went once it had work: back to its poll, or into a wait.
#[derive(Debug, PartialEq, Eq)]
pub enum Settled {
    /// In its poll again (epoll_wait): done with the work.
    Idle,
    /// In a futex wait for 100 ms on end (a lock or a full queue).
    Blocked,
}

fn syscall_of(tid: u32) -> Option<String> {
    std::fs::read_to_string(format!("/proc/self/task/{tid}/syscall"))
        .ok()
        .and_then(|s| s.split_whitespace().next().map(str::to_string))
}

/// Where thread `tid` settles after the work `f` gives it: it has given up the CPU since
/// (`voluntary_switches`), and is in its poll or waits in a futex (within `within`).
pub fn settle_after(tid: u32, f: impl FnOnce(), within: Duration) -> Settled {
    let switches = voluntary_switches(tid);
    f();
    let start = Instant::now();
    while voluntary_switches(tid) == switches {
        assert!(start.elapsed() < within, "thread {tid} never took the work");
        std::thread::sleep(Duration::from_millis(1));
    }
    settle(tid, within.saturating_sub(start.elapsed()))
}

/// Where thread `tid` settles: in its poll, or in a futex wait for 100 ms on end.
pub fn settle(tid: u32, within: Duration) -> Settled {
    // epoll_wait, epoll_pwait, epoll_pwait2 (x86_64; aarch64 has only epoll_pwait(2): 22, 441).
    const POLL: &[&str] = if cfg!(target_arch = "aarch64") {
        &["22", "441"]
    } else {
        &["232", "281", "441"]
    };
    let start = Instant::now();
    while start.elapsed() < within {
        if syscall_of(tid).is_some_and(|s| POLL.contains(&s.as_str())) {
            return Settled::Idle;
        }
        if waits_in_futex(tid, Duration::from_millis(150)) {
            return Settled::Blocked;
        }
    }
    panic!("thread {tid} neither polls nor waits after {within:?}");
}
