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

/// A publisher of `T` on a topic of the table.
pub struct Pub<T: RosMessage> {
    inner: ros2_client::Publisher<T>,
    stats: Arc<TopicStats>,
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
    pub(crate) fn new(inner: ros2_client::Publisher<T>, stats: Arc<TopicStats>) -> Self {
        Pub { inner, stats }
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
        self.account(self.inner.publish(msg))
    }

    /// Publish, waiting asynchronously for room in the send window.
    pub async fn publish_async(&self, msg: T) -> Result<(), PublishError> {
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
    pub fn inner(&self) -> &ros2_client::Publisher<T> {
        &self.inner
    }
}

/// At shutdown (when the node's publishers are dropped) each one logs its total, one line per
/// topic: `published N on /fly/wing_angle` (what the nothing-lost check reads).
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
    pub(crate) fn new(inner: ros2_client::Subscription<T>, stats: Arc<TopicStats>) -> Self {
        Sub { inner, stats }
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
            let r = self.inner.async_take().await;
            if let Some(good) = self.screen(r)? {
                return Ok(good);
            }
        }
    }

    /// The next valid message already received, if any (never waits).
    pub fn try_recv(&self) -> Result<Option<(T, MessageInfo)>, ReceiveError> {
        loop {
            match self.inner.take() {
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
}
