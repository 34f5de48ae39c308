//! Typed publishers and subscriptions with per-topic counters. A received message that fails to
//! decode or to [`Validate`] is dropped, counted and logged at most once per second per topic.

use std::{
    sync::{
        atomic::{AtomicU64, Ordering},
        Arc, Mutex,
    },
    time::{Duration, Instant},
};

use fly_msgs::{RosMessage, Validate};
use ros2_client::{MessageInfo, ReadError};

/// Counters of one topic endpoint of this node (shared with diagnostics).
#[derive(Debug)]
pub struct TopicStats {
    /// Fully qualified topic name.
    pub topic: String,
    /// `true` for a publisher, `false` for a subscription.
    pub outgoing: bool,
    /// Messages published or accepted.
    pub count: AtomicU64,
    /// Received messages that did not decode.
    pub rejected_decode: AtomicU64,
    /// Received messages that decoded but failed validation.
    pub rejected_invalid: AtomicU64,
    /// Publish calls that failed.
    pub publish_errors: AtomicU64,
    limiter: Mutex<LogLimiter>,
}

/// Lets one log line through per interval and counts what it held back.
#[derive(Debug)]
pub struct LogLimiter {
    interval: Duration,
    last: Option<Instant>,
    held: u64,
}

impl LogLimiter {
    /// A limiter passing at most one line per `interval`.
    pub fn new(interval: Duration) -> LogLimiter {
        LogLimiter {
            interval,
            last: None,
            held: 0,
        }
    }

    /// At `now`: `Some(number held back since the last line)` if a line may be logged.
    pub fn admit(&mut self, now: Instant) -> Option<u64> {
        match self.last {
            Some(t) if now.duration_since(t) < self.interval => {
                self.held += 1;
                None
            }
            _ => {
                self.last = Some(now);
                Some(std::mem::take(&mut self.held))
            }
        }
    }

    /// Logs `line` at `level` if [`admit`](Self::admit) lets it through now, saying how many
    /// were held back since the last one: the one way a shell reports a repeated rejection.
    pub fn log(&mut self, level: log::Level, line: impl std::fmt::Display) {
        if let Some(held) = self.admit(Instant::now()) {
            log::log!(level, "{line}{}", held_note(held));
        }
    }
}

/// ` (N more since the last report)`, or nothing when none was held back.
fn held_note(held: u64) -> String {
    if held > 0 {
        format!(" ({held} more since the last report)")
    } else {
        String::new()
    }
}

impl TopicStats {
    pub(crate) fn new(topic: &str, outgoing: bool) -> TopicStats {
        TopicStats {
            topic: topic.to_string(),
            outgoing,
            count: AtomicU64::new(0),
            rejected_decode: AtomicU64::new(0),
            rejected_invalid: AtomicU64::new(0),
            publish_errors: AtomicU64::new(0),
            limiter: Mutex::new(LogLimiter::new(Duration::from_secs(1))),
        }
    }

    /// All rejected messages.
    pub fn rejected(&self) -> u64 {
        self.rejected_decode.load(Ordering::Relaxed) + self.rejected_invalid.load(Ordering::Relaxed)
    }

    fn warn_limited(&self, what: &str) {
        let admitted = self
            .limiter
            .lock()
            .ok()
            .and_then(|mut l| l.admit(Instant::now()));
        if let Some(held) = admitted {
            log::warn!(
                "{}: rejected a message: {what}{}; {} rejected in total",
                self.topic,
                held_note(held),
                self.rejected()
            );
        }
    }
}

/// Sends a node's outputs of one step together: while a [`BatchGuard`] lives, what the node's
/// publishers write is held and then sent at once (each writer's samples to a reader in as few
/// datagrams as fit), not one datagram and one event-loop wake per message. A shell holds one
/// around each step's outputs (a drive block's samples, a plant's wing angles and forces, and
/// the step's `stand/progress`). What is sent, and in what order per topic, is unchanged.
#[derive(Clone)]
pub struct Batcher {
    context: ros2_client::Context,
}

impl Batcher {
    /// The batcher of `node`'s publishers.
    pub fn of(node: &crate::FlyNode) -> Batcher {
        Batcher {
            context: node.context().clone(),
        }
    }

    /// Holds the node's writes until the guard is dropped.
    pub fn hold(&self) -> BatchGuard<'_> {
        self.context.suspend_publications();
        BatchGuard {
            batcher: self,
            intra: crate::intra::hold(),
            _one_thread: std::marker::PhantomData,
        }
    }
}

/// Sends what was written meanwhile when dropped ([`Batcher::hold`]).
pub struct BatchGuard<'a> {
    batcher: &'a Batcher,
    /// It holds the in-process hand-overs too (composed, crate::intra).
    intra: bool,
    /// The hand-overs are held per thread: a guard may not be kept across an `.await` (a
    /// task may resume on another thread), so it is not `Send`.
    _one_thread: std::marker::PhantomData<*const ()>,
}

impl Drop for BatchGuard<'_> {
    fn drop(&mut self) {
        if self.intra {
            crate::intra::release();
        }
        self.batcher.context.resume_publications();
    }
}

/// The most messages [`Sub::recv_batch`] takes at once (a drive block's worth of the fastest
/// topic, 20 wing angles, many times over).
pub const BATCH_MAX: usize = 256;

/// A publisher of `T` on a topic of the table.
pub struct Pub<T: RosMessage> {
    inner: ros2_client::Publisher<T>,
    stats: Arc<TopicStats>,
    /// In a composed process: the other nodes' subscriptions get it in process.
    intra: Option<crate::intra::IntraPub>,
}

/// Publishing failed (reliable send window full for too long, or DDS error).
#[derive(Debug, thiserror::Error)]
#[error("publish on {topic} failed: {reason}")]
pub struct PublishError {
    /// Topic name.
    pub topic: String,
    /// What rustdds said.
    pub reason: String,
}

impl<T: RosMessage> Pub<T> {
    pub(crate) fn new(
        inner: ros2_client::Publisher<T>,
        stats: Arc<TopicStats>,
        intra: Option<crate::intra::IntraPub>,
    ) -> Self {
        Pub {
            inner,
            stats,
            intra,
        }
    }

    /// In a composed process: hands `msg` to the process's subscribers; `Some(msg)` if it must
    /// also go over DDS (a reader in another process is matched), `None` when it is done.
    fn hand_over(&self, msg: T) -> Option<T> {
        let Some(ip) = &self.intra else {
            return Some(msg);
        };
        let info = ip.next_info();
        let (bus, keep) = (Arc::clone(&ip.bus), ip.keep);
        let (local, rest) = if ip.external_readers() {
            (msg.clone(), Some(msg))
        } else {
            self.stats.count.fetch_add(1, Ordering::Relaxed);
            (msg, None)
        };
        crate::intra::hand_over(move || {
            bus.deliver(&local, &info, keep, |m| {
                fly_msgs::cdr::encode(m).ok().map(crate::intra::as_sent)
            });
        });
        rest
    }

    /// Count the outcome of one publish call.
    fn account<E: std::fmt::Display>(&self, r: Result<(), E>) -> Result<(), PublishError> {
        match r {
            Ok(()) => {
                self.stats.count.fetch_add(1, Ordering::Relaxed);
                Ok(())
            }
            Err(e) => {
                self.stats.publish_errors.fetch_add(1, Ordering::Relaxed);
                Err(PublishError {
                    topic: self.stats.topic.clone(),
                    reason: e.to_string(),
                })
            }
        }
    }

    /// Publish one message (a reliable keep-all writer waits up to 100 ms for send-window room).
    pub fn publish(&self, msg: T) -> Result<(), PublishError> {
        match self.hand_over(msg) {
            Some(msg) => self.account(self.inner.publish(msg)),
            None => Ok(()),
        }
    }

    /// Publish, waiting asynchronously for room in the send window.
    pub async fn publish_async(&self, msg: T) -> Result<(), PublishError> {
        let Some(msg) = self.hand_over(msg) else {
            return Ok(());
        };
        let r = self.inner.async_publish(msg).await;
        self.account(r)
    }

    /// Fully qualified topic name.
    pub fn topic(&self) -> &str {
        &self.stats.topic
    }

    /// Counters of this publisher.
    pub fn stats(&self) -> &Arc<TopicStats> {
        &self.stats
    }

    /// The ros2-client publisher (for matching counts and waits).
    /// Waits up to `max` until every matched reliable reader has acknowledged everything
    /// published; `true` when it has. Before a node exits: what it published is delivered, not
    /// lost with the process (patched ros2-client, patched/README.md).
    pub fn wait_acknowledged(&self, max: std::time::Duration) -> bool {
        self.inner.wait_for_acknowledgments(max)
    }

    pub fn inner(&self) -> &ros2_client::Publisher<T> {
        &self.inner
    }
}

/// At shutdown (when the node's publishers are dropped) each one logs its total, one line per
/// topic: `published N on /fly/wing_angle` (what the nothing-lost check reads).
/// A publisher whose matched reliable readers acknowledge what it sent ([`deliver_before_exit`]).
pub trait Acknowledged {
    /// Fully qualified topic name.
    fn topic(&self) -> &str;
    /// Waits up to `max` until every matched reliable reader has acknowledged everything
    /// published; `true` when it has.
    fn wait_acknowledged(&self, max: Duration) -> bool;
}

impl<T: RosMessage> Acknowledged for Pub<T> {
    fn topic(&self) -> &str {
        Pub::topic(self)
    }
    fn wait_acknowledged(&self, max: Duration) -> bool {
        Pub::wait_acknowledged(self, max)
    }
}

/// How long a node waits at exit for its readers' acknowledgements ([`deliver_before_exit`]).
pub const DELIVER_AT_EXIT: Duration = Duration::from_secs(2);

/// Before a node exits: waits, `max` in all, until every matched reliable reader of each
/// publisher has acknowledged everything published, so its last messages are delivered and
/// not lost with the process (a writer repairs what a reader missed only while it lives: the
/// bag once lacked fly_drive's last `drive/state`). Logs and returns the topics a reader had not
/// acknowledged in time (a frozen or vanished reader).
pub fn deliver_before_exit(pubs: &[&dyn Acknowledged], max: Duration) -> Vec<String> {
    let pending: Vec<&dyn Acknowledged> = pubs
        .iter()
        .copied()
        .filter(|p| !p.wait_acknowledged(Duration::ZERO))
        .collect();
    if pending.is_empty() {
        return Vec::new();
    }
    let names =
        |ps: &[&dyn Acknowledged]| ps.iter().map(|p| p.topic()).collect::<Vec<_>>().join(", ");
    log::info!(
        "waiting up to {:.1} s for the readers of {} to acknowledge the last messages",
        max.as_secs_f64(),
        names(&pending)
    );
    let deadline = Instant::now() + max;
    let wait = || {
        pending
            .iter()
            .copied()
            .filter(|p| !p.wait_acknowledged(deadline.saturating_duration_since(Instant::now())))
            .collect::<Vec<&dyn Acknowledged>>()
    };
    let late = crate::exec::blocking(wait);
    if !late.is_empty() {
        log::warn!(
            "not every reader acknowledged the last messages before exit: {}",
            names(&late)
        );
    }
    late.iter().map(|p| p.topic().to_string()).collect()
}

impl<T: RosMessage> Drop for Pub<T> {
    fn drop(&mut self) {
        log::info!("{}", published_line(&self.stats));
    }
}

/// The shutdown line of a publisher: `published N on TOPIC`.
pub fn published_line(stats: &TopicStats) -> String {
    format!(
        "published {} on {}",
        stats.count.load(Ordering::Relaxed),
        stats.topic
    )
}

/// A subscription to `T` that hands out only decoded, valid messages.
pub struct Sub<T: RosMessage + Validate> {
    inner: ros2_client::Subscription<T>,
    stats: Arc<TopicStats>,
    /// In a composed process: what the process's publishers hand over.
    intra: Option<crate::intra::IntraSub<T>>,
}

/// The subscription cannot deliver any more (the reader was closed).
#[derive(Debug, thiserror::Error)]
#[error("subscription {topic} failed: {reason}")]
pub struct ReceiveError {
    /// Topic name.
    pub topic: String,
    /// What rustdds said.
    pub reason: String,
}

impl<T: RosMessage + Validate> Sub<T> {
    pub(crate) fn new(
        inner: ros2_client::Subscription<T>,
        stats: Arc<TopicStats>,
        intra: Option<crate::intra::IntraSub<T>>,
    ) -> Self {
        Sub {
            inner,
            stats,
            intra,
        }
    }

    /// The next message, from the process (composed) or over DDS; a DDS one from this
    /// process's own publishers is dropped (the bus had it).
    async fn next(&self) -> Result<(T, MessageInfo), ReadError> {
        let Some(is) = &self.intra else {
            return self.inner.async_take().await;
        };
        loop {
            tokio::select! {
                biased;
                Some(d) = is.recv() => return Ok(d),
                r = self.inner.async_take() => match &r {
                    Ok((_, info)) if is.is_from_here(info) => continue,
                    _ => return r,
                },
            }
        }
    }

    /// Sort one read result: `Ok(Some)` a good message, `Ok(None)` rejected, `Err` fatal.
    fn screen(
        &self,
        r: Result<(T, MessageInfo), ReadError>,
    ) -> Result<Option<(T, MessageInfo)>, ReceiveError> {
        match r {
            Ok((msg, info)) => match msg.validate() {
                Ok(()) => {
                    self.stats.count.fetch_add(1, Ordering::Relaxed);
                    Ok(Some((msg, info)))
                }
                Err(e) => {
                    self.stats.rejected_invalid.fetch_add(1, Ordering::Relaxed);
                    self.stats.warn_limited(&e.to_string());
                    Ok(None)
                }
            },
            Err(ReadError::Deserialization { reason }) => {
                self.stats.rejected_decode.fetch_add(1, Ordering::Relaxed);
                self.stats
                    .warn_limited(&format!("cannot decode as {}: {reason}", T::TYPE_NAME));
                Ok(None)
            }
            Err(ReadError::Closed) => Err(ReceiveError {
                topic: self.stats.topic.clone(),
                reason: "reader closed".into(),
            }),
            Err(e) => {
                // Transient middleware trouble: report (once per second), keep going.
                if let Ok(mut l) = self.stats.limiter.lock() {
                    l.log(
                        log::Level::Warn,
                        format_args!("{}: read error: {e}", self.stats.topic),
                    );
                }
                Ok(None)
            }
        }
    }

    /// Wait for the next valid message.
    pub async fn recv(&self) -> Result<(T, MessageInfo), ReceiveError> {
        loop {
            let r = self.next().await;
            if let Some(good) = self.screen(r)? {
                return Ok(good);
            }
        }
    }

    /// Waits for the next valid message, then takes every one already received after it (at
    /// most [`BATCH_MAX`]): a lockstep shell steps once per batch (one `stand/progress`), not
    /// once per message. Cancel-safe like [`Self::recv`] (nothing is awaited after the first).
    pub async fn recv_batch(&self) -> Result<Vec<(T, MessageInfo)>, ReceiveError> {
        let mut batch = vec![self.recv().await?];
        while batch.len() < BATCH_MAX {
            match self.try_recv()? {
                Some(m) => batch.push(m),
                None => break,
            }
        }
        Ok(batch)
    }

    /// The next valid message already received, if any (never waits).
    pub fn try_recv(&self) -> Result<Option<(T, MessageInfo)>, ReceiveError> {
        if let Some(is) = &self.intra {
            while let Some(d) = is.try_recv() {
                if let Some(good) = self.screen(Ok(d))? {
                    return Ok(Some(good));
                }
            }
        }
        loop {
            match self.inner.take() {
                Ok(Some((_, info)))
                    if self.intra.as_ref().is_some_and(|is| is.is_from_here(&info)) =>
                {
                    continue
                }
                Ok(None) => return Ok(None),
                Ok(Some(m)) => {
                    if let Some(good) = self.screen(Ok(m))? {
                        return Ok(Some(good));
                    }
                }
                Err(e) => {
                    if let Some(good) = self.screen(Err(e))? {
                        return Ok(Some(good));
                    }
                }
            }
        }
    }

    /// Fully qualified topic name.
    pub fn topic(&self) -> &str {
        &self.stats.topic
    }

    /// Counters of this subscription.
    pub fn stats(&self) -> &Arc<TopicStats> {
        &self.stats
    }

    /// The ros2-client subscription (for matching counts and waits).
    pub fn inner(&self) -> &ros2_client::Subscription<T> {
        &self.inner
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limiter_passes_one_line_per_interval_and_counts_the_rest() {
        let t0 = Instant::now();
        let mut l = LogLimiter::new(Duration::from_secs(1));
        assert_eq!(l.admit(t0), Some(0));
        assert_eq!(l.admit(t0 + Duration::from_millis(10)), None);
        assert_eq!(l.admit(t0 + Duration::from_millis(900)), None);
        assert_eq!(l.admit(t0 + Duration::from_millis(1000)), Some(2));
        assert_eq!(l.admit(t0 + Duration::from_millis(1500)), None);
        assert_eq!(l.admit(t0 + Duration::from_millis(2100)), Some(1));
    }

    #[test]
    fn published_line_names_the_total_and_the_topic() {
        let s = TopicStats::new("/fly/wing_angle", true);
        s.count.store(12345, Ordering::Relaxed);
        assert_eq!(published_line(&s), "published 12345 on /fly/wing_angle");
    }

    /// A publisher acknowledged after `acked_after` of waiting (sleeping) in all; never when None.
    struct Fake {
        topic: &'static str,
        acked_after: Option<Duration>,
        waited: std::cell::Cell<Duration>,
    }

    impl Acknowledged for Fake {
        fn topic(&self) -> &str {
            self.topic
        }
        fn wait_acknowledged(&self, max: Duration) -> bool {
            let need = self
                .acked_after
                .map(|a| a.saturating_sub(self.waited.get()));
            let w = need.map_or(max, |n| n.min(max));
            std::thread::sleep(w);
            self.waited.set(self.waited.get() + w);
            need.is_some_and(|n| n <= max)
        }
    }

    fn fake(topic: &'static str, acked_after: Option<Duration>) -> Fake {
        Fake {
            topic,
            acked_after,
            waited: std::cell::Cell::new(Duration::ZERO),
        }
    }

    #[test]
    fn deliver_before_exit_names_what_was_not_acknowledged_within_one_shared_limit() {
        let (a, b, c) = (
            fake("/a", Some(Duration::ZERO)),
            fake("/b", Some(Duration::from_millis(5))),
            fake("/c", None),
        );
        let late = deliver_before_exit(&[&a, &b, &c], Duration::from_millis(50));
        assert_eq!(late, vec!["/c".to_string()]);
        assert_eq!(a.waited.get(), Duration::ZERO, "acknowledged: no wait");
        assert_eq!(b.waited.get(), Duration::from_millis(5));
        // /c waits what is left of the 50 ms, not 50 ms of its own.
        assert!(
            c.waited.get() <= Duration::from_millis(50),
            "{:?}",
            c.waited.get()
        );
    }

    #[test]
    fn deliver_before_exit_runs_on_a_current_thread_runtime() {
        let rt = tokio::runtime::Builder::new_current_thread()
            .build()
            .unwrap();
        let b = fake("/b", Some(Duration::from_millis(1)));
        let late = rt.block_on(async { deliver_before_exit(&[&b], Duration::from_millis(10)) });
        assert!(late.is_empty());
    }
}
