//! Intra-process communication for nodes composed into one process (`fly_container`,
//! docs/composition.md), as rclcpp's `use_intra_process_comms`: a message published by one node
//! of the process reaches the other nodes' subscriptions of its topic as a value (a clone, no
//! serialization, no DDS), in publication order per publisher; over DDS it goes only to readers
//! in other processes (the process's participants ignore each other, rustdds patch 18), and only
//! while there is one.
//!
//! Off unless [`Intra::enable`] was called (a node process of its own is unchanged). Every
//! delivered message carries the [`MessageInfo`] DDS would have given it (the publisher's GID,
//! its sequence number), so the lockstep ([`crate::lockstep`]) sees the same senders either way.

use std::{
    any::Any,
    collections::{HashMap, HashSet},
    sync::{Arc, Mutex, OnceLock, RwLock},
};

use ros2_client::{Gid, MessageInfo};
use tokio::sync::mpsc;

/// A message handed over in process, with what DDS would have said of it.
pub type Delivery<T> = (T, MessageInfo);

/// One serialized message for a raw tap (the composed recorder): as a DDS raw reader gets it.
#[derive(Debug, Clone)]
pub struct RawDelivery {
    /// The publisher's writer GUID (16 bytes).
    pub writer: [u8; 16],
    /// Its sequence number (1, 2, ... per publisher, as RTPS counts).
    pub sequence: i64,
    /// Wall time of the publish call, ns since the Unix epoch (DDS's source timestamp).
    pub publish_ns: u64,
    /// Encapsulation header `00 01 00 00` and the CDR body.
    pub bytes: Vec<u8>,
}

/// The participants of the process and every topic's in-process subscribers.
#[derive(Default)]
pub struct Intra {
    /// GUID prefixes of the process's participants.
    locals: RwLock<HashSet<[u8; 12]>>,
    /// Each participant, to make it and later ones ignore each other.
    participants: Mutex<Vec<rustdds::DomainParticipantWeak>>,
    topics: Mutex<HashMap<String, Arc<TopicBus>>>,
}

static INTRA: OnceLock<Arc<Intra>> = OnceLock::new();

/// Hand-overs waiting for their step's end.
type Held = Vec<Box<dyn FnOnce()>>;

thread_local! {
    /// Hand-overs held while a node's step runs on this thread ([`hold`]).
    static HELD: std::cell::RefCell<Option<Held>> = const { std::cell::RefCell::new(None) };
}

/// Holds this thread's hand-overs until [`release`] (a node's step: [`crate::Batcher::hold`]),
/// so each subscriber wakes once per step, not once per message; `false` if already held.
pub fn hold() -> bool {
    HELD.with(|h| {
        let mut h = h.borrow_mut();
        if h.is_some() {
            return false;
        }
        *h = Some(Vec::new());
        true
    })
}

/// Hands over what [`hold`] held, in publication order.
pub fn release() {
    let held = HELD.with(|h| h.borrow_mut().take()).unwrap_or_default();
    for f in held {
        f();
    }
}

/// Runs `f` (a hand-over) now, or at [`release`] while held.
pub(crate) fn hand_over(f: impl FnOnce() + 'static) {
    let f: Box<dyn FnOnce()> = Box::new(f);
    let rest = HELD.with(|h| match h.borrow_mut().as_mut() {
        Some(v) => {
            v.push(f);
            None
        }
        None => Some(f),
    });
    if let Some(f) = rest {
        f();
    }
}

/// Readers of `topic` (fully qualified) in this process: its nodes' subscriptions and taps (0
/// unless composed). A reader here gets a publisher's messages from its first on.
pub fn readers_in_process(topic: &str) -> usize {
    Intra::get().map_or(0, |i| i.topic(topic).readers().len())
}

impl Intra {
    /// Turns intra-process communication on for this process (before its first node starts).
    pub fn enable() -> Arc<Intra> {
        Arc::clone(INTRA.get_or_init(|| Arc::new(Intra::default())))
    }

    /// The process's bus, if [`Intra::enable`] was called.
    pub fn get() -> Option<Arc<Intra>> {
        INTRA.get().cloned()
    }

    /// A new participant of the process: it and every earlier one ignore each other over DDS.
    pub fn join(&self, dp: &rustdds::DomainParticipant) {
        use rustdds::RTPSEntity;
        let me = dp.guid().prefix;
        let mut me_bytes = [0u8; 12];
        me_bytes.copy_from_slice(&dp.guid().to_bytes()[..12]);
        if let Ok(mut ps) = self.participants.lock() {
            ps.retain(|w| w.clone().upgrade().is_some());
            for other in ps.iter().filter_map(|w| w.clone().upgrade()) {
                let them = other.guid().prefix;
                let _ = dp.ignore_participant(them);
                let _ = other.ignore_participant(me);
            }
            ps.push(dp.weak_clone());
        }
        if let Ok(mut l) = self.locals.write() {
            l.insert(me_bytes);
        }
    }

    /// Whether `prefix` is a participant of this process.
    pub fn is_local(&self, prefix: &[u8]) -> bool {
        prefix.len() >= 12
            && self
                .locals
                .read()
                .is_ok_and(|l| l.iter().any(|p| p[..] == prefix[..12]))
    }

    /// The bus of `topic` (fully qualified name).
    pub fn topic(&self, topic: &str) -> Arc<TopicBus> {
        let mut t = self
            .topics
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        Arc::clone(t.entry(topic.to_string()).or_default())
    }
}

/// One topic's in-process subscribers.
#[derive(Default)]
pub struct TopicBus {
    subs: RwLock<Vec<Subscriber>>,
    taps: RwLock<Vec<(Source, mpsc::UnboundedSender<RawDelivery>)>>,
    next_id: std::sync::atomic::AtomicU64,
    /// Transient local: each live publisher's last messages (a `VecDeque<Delivery<T>>`), in
    /// publication order, for subscribers that join later (as a DDS writer's history).
    history: Mutex<Vec<(Gid, Box<dyn Any + Send + Sync>)>>,
}

/// A participant's GUID prefix (as [`crate::lockstep::Source`]).
pub type Source = [u8; 12];

struct Subscriber {
    id: u64,
    /// The subscribing node's participant.
    source: Source,
    /// An `mpsc::UnboundedSender<Delivery<T>>`.
    tx: Box<dyn Any + Send + Sync>,
}

impl TopicBus {
    /// Subscribes the node of participant `source`; the receiver gets every message published
    /// in process from now on.
    /// A `durable` (transient-local) subscriber first gets each live publisher's kept history.
    pub fn subscribe<T: Clone + Send + Sync + 'static>(
        self: &Arc<Self>,
        source: Source,
        durable: bool,
    ) -> (mpsc::UnboundedReceiver<Delivery<T>>, SubscriptionGuard) {
        let (tx, rx) = mpsc::unbounded_channel::<Delivery<T>>();
        // Under the history lock: no message is both replayed and delivered, none skipped.
        let history = self
            .history
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if durable {
            for (_, h) in history.iter() {
                if let Some(h) = h.downcast_ref::<std::collections::VecDeque<Delivery<T>>>() {
                    for d in h {
                        let _ = tx.send(d.clone());
                    }
                }
            }
        }
        let id = self
            .next_id
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        if let Ok(mut s) = self.subs.write() {
            s.push(Subscriber {
                id,
                source,
                tx: Box::new(tx),
            });
        }
        drop(history);
        (
            rx,
            SubscriptionGuard {
                bus: Arc::clone(self),
                id,
            },
        )
    }

    /// A raw tap of the node whose participant is `source`: every message published in
    /// process, serialized.
    pub fn tap(&self, source: Source) -> mpsc::UnboundedReceiver<RawDelivery> {
        let (tx, rx) = mpsc::unbounded_channel();
        if let Ok(mut t) = self.taps.write() {
            t.push((source, tx));
        }
        rx
    }

    /// The participants reading in process (subscriptions and open taps): readers matched from
    /// a publisher's first message on.
    pub fn readers(&self) -> Vec<Source> {
        let mut v: Vec<Source> = self
            .subs
            .read()
            .map(|s| s.iter().map(|x| x.source).collect())
            .unwrap_or_default();
        if let Ok(t) = self.taps.read() {
            v.extend(t.iter().filter(|(_, x)| !x.is_closed()).map(|(s, _)| *s));
        }
        v
    }

    /// Hands `msg` to every in-process subscriber (a clone each) and, serialized by `encode`,
    /// to every raw tap; keeps the publisher's last `keep` messages for late durable
    /// subscribers (0: a volatile publisher).
    pub fn deliver<T: Clone + Send + Sync + 'static>(
        &self,
        msg: &T,
        info: &MessageInfo,
        keep: usize,
        encode: impl FnOnce(&T) -> Option<Vec<u8>>,
    ) {
        // A volatile publisher keeps nothing, so no subscriber can get one of its messages
        // both replayed and delivered: only a keeping one takes the history lock.
        let mut history = (keep > 0).then(|| {
            self.history
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
        });
        if let Some(history) = history.as_mut() {
            let gid = info.publisher_gid();
            let i = match history.iter().position(|(g, _)| *g == gid) {
                Some(i) => i,
                None => {
                    history.push((
                        gid,
                        Box::new(std::collections::VecDeque::<Delivery<T>>::new()),
                    ));
                    history.len() - 1
                }
            };
            if let Some(h) = history[i]
                .1
                .downcast_mut::<std::collections::VecDeque<Delivery<T>>>()
            {
                if h.len() >= keep {
                    h.pop_front();
                }
                h.push_back((msg.clone(), info.clone()));
            }
        }
        if let Ok(subs) = self.subs.read() {
            for s in subs.iter() {
                if let Some(tx) = s.tx.downcast_ref::<mpsc::UnboundedSender<Delivery<T>>>() {
                    let _ = tx.send((msg.clone(), info.clone()));
                }
            }
        }
        drop(history);
        let Ok(taps) = self.taps.read() else {
            return;
        };
        if taps.iter().all(|(_, t)| t.is_closed()) {
            return;
        }
        let Some(bytes) = encode(msg) else {
            return;
        };
        let mut writer = [0u8; 16];
        writer.copy_from_slice(&info.publisher_gid().as_bytes()[..16]);
        let d = RawDelivery {
            writer,
            sequence: info.sequence_number(),
            publish_ns: info
                .source_timestamp()
                .map_or(0, |t| u64::try_from(t.to_nanos()).unwrap_or(0)),
            bytes,
        };
        for (_, t) in taps.iter() {
            let _ = t.send(d.clone());
        }
    }
}

impl TopicBus {
    /// A publisher ended: its history goes with it (as a DDS writer's).
    pub fn forget(&self, publisher: Gid) {
        if let Ok(mut h) = self.history.lock() {
            h.retain(|(g, _)| *g != publisher);
        }
    }
}

/// Unsubscribes when dropped.
pub struct SubscriptionGuard {
    bus: Arc<TopicBus>,
    id: u64,
}

impl Drop for SubscriptionGuard {
    fn drop(&mut self) {
        if let Ok(mut s) = self.bus.subs.write() {
            s.retain(|x| x.id != self.id);
        }
    }
}

/// A serialized message as a DDS writer sends it: rustdds pads the payload with zeros to a
/// multiple of 4 bytes, so a recorder gets the same bytes from a tap as from DDS.
pub fn as_sent(mut cdr: Vec<u8>) -> Vec<u8> {
    while !cdr.len().is_multiple_of(4) {
        cdr.push(0);
    }
    cdr
}

/// How many messages a publisher with QoS `q` keeps for late durable subscribers (0:
/// volatile), and whether a subscriber with it is durable (> 0).
pub fn kept(q: &fly_msgs::topics::Qos) -> usize {
    use fly_msgs::topics::{Durability, History};
    match (q.durability, q.history) {
        (Durability::TransientLocal, History::KeepLast(d)) => d as usize,
        (Durability::TransientLocal, _) => 1,
        (Durability::Volatile, _) => 0,
    }
}

/// A publisher's side of the bus.
pub(crate) struct IntraPub {
    pub bus: Arc<TopicBus>,
    pub intra: Arc<Intra>,
    pub gid: Gid,
    pub writer: rustdds::GUID,
    pub sequence: std::sync::atomic::AtomicI64,
    pub matched: ros2_client::MatchedReaders,
    /// Messages kept for late durable subscribers (0: volatile).
    pub keep: usize,
}

impl Drop for IntraPub {
    fn drop(&mut self) {
        self.bus.forget(self.gid);
    }
}

impl IntraPub {
    /// The info of the next message.
    pub fn next_info(&self) -> MessageInfo {
        let seq = self
            .sequence
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed)
            + 1;
        let ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX));
        let now = ros2_client::ROSTime::from_nanos(ns);
        MessageInfo::new(Some(now), Some(now), seq, self.gid, None)
    }

    /// Whether a reader in another process is matched (then the message also goes over DDS).
    pub fn external_readers(&self) -> bool {
        self.matched
            .any(self.writer, |r| !self.intra.is_local(&r.to_bytes()))
    }
}

/// A subscription's side of the bus.
pub(crate) struct IntraSub<T> {
    pub rx: Mutex<mpsc::UnboundedReceiver<Delivery<T>>>,
    pub intra: Arc<Intra>,
    pub _guard: SubscriptionGuard,
}

impl<T> IntraSub<T> {
    /// The next message handed over, waiting for it.
    pub async fn recv(&self) -> Option<Delivery<T>> {
        std::future::poll_fn(|cx| match self.rx.lock() {
            Ok(mut rx) => rx.poll_recv(cx),
            Err(_) => std::task::Poll::Ready(None),
        })
        .await
    }

    /// A message handed over already, if any.
    pub fn try_recv(&self) -> Option<Delivery<T>> {
        self.rx.lock().ok()?.try_recv().ok()
    }

    /// Whether a message that came over DDS is from this process (then the bus had it).
    pub fn is_from_here(&self, info: &MessageInfo) -> bool {
        self.intra.is_local(&info.publisher_gid().as_bytes()[..12])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn info(seq: i64) -> MessageInfo {
        MessageInfo::new(None, None, seq, Gid::from([7u8; 16]), None)
    }

    #[test]
    fn every_subscriber_gets_every_message_in_order_and_a_dropped_one_none() {
        let bus = Arc::new(TopicBus::default());
        let (mut a, ga) = bus.subscribe::<u32>([1; 12], true);
        let (mut b, gb) = bus.subscribe::<u32>([2; 12], true);
        assert_eq!(bus.readers(), [[1; 12], [2; 12]]);
        for k in 0..3u32 {
            bus.deliver(&k, &info(i64::from(k) + 1), 2, |_| None);
        }
        drop(gb);
        bus.deliver(&3u32, &info(4), 2, |_| None);
        // Joining late: a durable subscriber gets the last 2, a volatile one nothing.
        let (mut late, _gl) = bus.subscribe::<u32>([4; 12], true);
        let (mut vol, _gv) = bus.subscribe::<u32>([5; 12], false);
        let got_late: Vec<u32> = std::iter::from_fn(|| late.try_recv().ok().map(|d| d.0)).collect();
        assert_eq!(got_late, [2, 3]);
        assert!(vol.try_recv().is_err());
        bus.forget(Gid::from([7u8; 16]));
        let (mut gone, _gg) = bus.subscribe::<u32>([6; 12], true);
        assert!(
            gone.try_recv().is_err(),
            "a publisher's history outlived it"
        );
        let got_a: Vec<u32> = std::iter::from_fn(|| a.try_recv().ok().map(|d| d.0)).collect();
        let got_b: Vec<u32> = std::iter::from_fn(|| b.try_recv().ok().map(|d| d.0)).collect();
        assert_eq!(got_a, [0, 1, 2, 3]);
        assert_eq!(got_b, [0, 1, 2]);
        assert_eq!(bus.readers(), [[1; 12], [4; 12], [5; 12], [6; 12]]);
        drop(ga);
    }

    #[test]
    fn serialized_messages_are_padded_to_four_bytes_as_dds_sends_them() {
        assert_eq!(as_sent(vec![0, 1, 0, 0, 9]), [0, 1, 0, 0, 9, 0, 0, 0]);
        assert_eq!(as_sent(vec![0, 1, 0, 0]), [0, 1, 0, 0]);
    }

    #[test]
    fn a_tap_gets_the_serialized_message_with_its_writer_and_sequence() {
        let bus = Arc::new(TopicBus::default());
        bus.deliver(&1u32, &info(1), 0, |_| {
            panic!("no tap: nothing is serialized")
        });
        let mut tap = bus.tap([3; 12]);
        assert_eq!(bus.readers(), [[3; 12]]);
        bus.deliver(&5u32, &info(2), 0, |v| Some(vec![0, 1, 0, 0, *v as u8]));
        let d = tap.try_recv().unwrap();
        assert_eq!(
            (d.writer, d.sequence, d.bytes),
            ([7u8; 16], 2, vec![0, 1, 0, 0, 5])
        );
    }
}
