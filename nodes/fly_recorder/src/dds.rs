//! The thin DDS shells: the recorder node (raw CDR subscriptions feeding a [`Recorder`]) and
//! the player (raw CDR publishers paced by [`PacedClock`]). Everything they decide is in the
//! pure modules; this file only moves bytes and reads the clock.

use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use fly_msgs::topics::{self as table, Durability, History, Qos, Reliability};
use fly_node::raw::{RawAdapter, RawSample, RawWriter};
use fly_node::{topic::LogLimiter, FlyNode, Shutdown};
use futures::StreamExt;
use rustdds::QosPolicies;

use crate::error::BagError;
use crate::pacing::{self, PacingError};
use crate::qos;
use crate::reader::{BagReader, MessageFilter};
use crate::session::{system_clock, Recorder, TopicReport, TopicSink};
use crate::stand::{self, StampField};
use crate::writer::{TopicSpec, WriterOptions};
use fly_node::lockstep::{self, Link, Progress, Source};
use fly_node::pacing::PacedClock;
use std::sync::atomic::AtomicI64;
use std::sync::Arc;

/// Why recording or playing could not start or stopped early; each names its topic or bag.
#[derive(Debug, thiserror::Error)]
pub enum DdsError {
    /// The bag: opening, reading, writing, or a topic the table does not know.
    #[error(transparent)]
    Bag(#[from] BagError),
    /// The player's rate, start offset or clock rate.
    #[error(transparent)]
    Pacing(#[from] PacingError),
    /// A topic, the `stand/progress` link or a raw writer of the node.
    #[error(transparent)]
    Node(#[from] fly_node::NodeError),
    /// A DDS entity (subscriber, reader, publisher, writer) rustdds did not create.
    #[error("{what} for {topic}: {message}")]
    Entity {
        what: &'static str,
        topic: String,
        message: String,
    },
    /// A recorded message type with no DDS name.
    #[error("type {0} has no DDS name")]
    NoDdsName(String),
    /// A bag topic whose type name is not `pkg/msg/Name`.
    #[error("topic {topic}: bad type name {type_name:?}")]
    BadTypeName { topic: String, type_name: String },
    /// A bag topic's `offered_qos_profiles` that do not parse.
    #[error("topic {topic}: offered_qos_profiles: {message}")]
    RecordedQos { topic: String, message: String },
    /// `--topics` names a topic the bag does not have.
    #[error("topic {topic} is not in the bag; it has: {}", in_bag.join(", "))]
    NotInBag { topic: String, in_bag: Vec<String> },
    /// A `--wait-for-subscribers` spec that names no played topic.
    #[error(
        "--wait-for-subscribers {topic}={readers}: {topic} is not played; played: {}",
        played.join(", ")
    )]
    NotPlayed {
        topic: String,
        readers: usize,
        played: Vec<String>,
    },
    /// SIGINT or SIGTERM while waiting for subscribers (the topics still short).
    #[error("stopped while waiting for subscribers: {}", short.join(", "))]
    StoppedWaiting { short: Vec<String> },
    /// `--wait-timeout` passed with topics still short of matched readers.
    #[error(
        "--wait-for-subscribers: after {:.1} s these topics still lack matched readers: {}",
        timeout.as_secs_f64(),
        short.join(", ")
    )]
    SubscribersMissing {
        timeout: Duration,
        short: Vec<String>,
    },
    /// The first sample of a waited-for topic was not acknowledged in time.
    #[error(
        "{topic}: the matched readers did not acknowledge the first sample within {:.1} s \
         (--wait-timeout)",
        wait.as_secs_f64()
    )]
    NotAcknowledged { topic: String, wait: Duration },
    /// The recording's end (closing the bag) failed.
    #[error("recording to {} stopped", dir.display())]
    Stopped {
        dir: PathBuf,
        #[source]
        source: BagError,
    },
}

/// RTPS time (32.32 fixed point seconds, as `Timestamp::to_ticks`) to ns since the epoch.
pub fn rtps_ticks_to_ns(ticks: u64) -> u64 {
    let secs = ticks >> 32;
    let frac = ticks & 0xffff_ffff;
    secs * 1_000_000_000 + ((frac * 1_000_000_000) >> 32)
}

/// DDS type name of a ROS 2 type name (`pkg/msg/T` -> `pkg::msg::dds_::T_`).
pub fn dds_type_name(type_name: &str) -> Option<String> {
    let mut parts = type_name.split('/');
    match (parts.next(), parts.next(), parts.next(), parts.next()) {
        (Some(p), Some(kind), Some(t), None) if !p.is_empty() && !t.is_empty() => {
            Some(format!("{p}::{kind}::dds_::{t}_"))
        }
        _ => None,
    }
}

/// Sequence-number bookkeeping per writer: how many samples never arrived (gaps inside the
/// received range) and how many it wrote before the first one received (before this reader
/// was matched). Robust to reordering: a writer's first samples, repaired after a late join,
/// can arrive after newer ones; the counts then shrink back as they come in.
#[derive(Debug)]
pub struct GapCounter<K> {
    writers: HashMap<K, SeqRange>,
}

/// Lowest and highest sequence number received from one writer, and how many.
#[derive(Debug, Clone, Copy)]
struct SeqRange {
    min: i64,
    max: i64,
    count: i64,
}

impl SeqRange {
    fn gap(&self) -> i64 {
        self.max - self.min + 1 - self.count
    }
    fn before(&self) -> i64 {
        (self.min - 1).max(0)
    }
}

impl<K> Default for GapCounter<K> {
    fn default() -> Self {
        GapCounter {
            writers: HashMap::new(),
        }
    }
}

/// How one sample changes a writer's counts (negative when it fills a gap or arrives before
/// the first one received).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SeqNews {
    /// Change of the samples missing inside the received range (lost on the way, so far).
    pub gap: i64,
    /// Change of the samples written before the first received one (sequence numbers start
    /// at 1), i.e. before this reader was matched (volatile late join).
    pub before_first: i64,
}

impl<K: std::hash::Hash + Eq> GapCounter<K> {
    /// Notes sample `seq` of `writer`; returns the change of its missing samples.
    pub fn observe(&mut self, writer: K, seq: i64) -> i64 {
        self.observe_sample(writer, seq).gap
    }

    /// Notes sample `seq` of `writer` (each sequence number once, as a reliable reader or a
    /// best-effort one delivers them); returns how its counts change.
    pub fn observe_sample(&mut self, writer: K, seq: i64) -> SeqNews {
        match self.writers.get_mut(&writer) {
            None => {
                let r = SeqRange {
                    min: seq,
                    max: seq,
                    count: 1,
                };
                self.writers.insert(writer, r);
                SeqNews {
                    gap: 0,
                    before_first: r.before(),
                }
            }
            Some(r) => {
                let (gap, before) = (r.gap(), r.before());
                r.min = r.min.min(seq);
                r.max = r.max.max(seq);
                r.count += 1;
                SeqNews {
                    gap: r.gap() - gap,
                    before_first: r.before() - before,
                }
            }
        }
    }
}

/// What `flystand bag record` / the `fly_recorder` node is asked to do.
#[derive(Debug, Clone, Default)]
pub struct RecordConfig {
    /// Bag directory (default `rosbag2_<UTC date-time>`).
    pub output: Option<PathBuf>,
    /// Topics (table names or resolved); empty = all of the table.
    pub topics: Vec<String>,
    /// `-d`: split after this many seconds per file.
    pub max_file_duration_s: Option<f64>,
    /// `-b`: split after this many bytes per file.
    pub max_file_bytes: Option<u64>,
    /// Replace an existing output directory.
    pub force: bool,
    /// Run parameters stored in the bag (`custom_data`, `flystand` record).
    pub run_parameters: BTreeMap<String, String>,
}

/// Default bag name, like `ros2 bag record`: `rosbag2_2026_12_13-09_49_43` (UTC).
pub fn default_bag_name(now_ns: u64) -> String {
    crate::info::format_utc_as(now_ns, "rosbag2_%Y_%m_%d-%H_%M_%S")
}

fn policies(q: &Qos) -> QosPolicies {
    (&fly_node::qos::to_profile(q)).into()
}

fn now_ns() -> u64 {
    system_clock()()
}

fn table_qos(spec: &TopicSpec) -> Qos {
    // Subscribe with the publishers' QoS as recorded (the table's, for table topics).
    match qos::parse(&spec.offered_qos_profiles)
        .ok()
        .and_then(|v| v.first().copied())
    {
        Some(p) => from_recorded(&p),
        None => Qos::reliable(10),
    }
}

/// Keep-last depth of the recorder's readers at least: a burst (a 10 kHz topic while the
/// writer thread is busy) must not push samples out of the reader's cache before the pump takes
/// them. History is not a matching policy, so the publishers' QoS still matches.
pub const RECORDER_MIN_DEPTH: u32 = 2000;

/// The recorder's reader QoS for a topic published with `q`.
pub fn reader_qos(q: &Qos) -> Qos {
    match q.history {
        History::KeepLast(d) => Qos {
            history: History::KeepLast(d.max(RECORDER_MIN_DEPTH)),
            ..*q
        },
        History::KeepAll | History::Unknown => *q,
    }
}

/// A recorded QoS profile as a topic-table QoS (deadline, lifespan, lease infinite).
pub fn from_recorded(p: &qos::QosProfile) -> Qos {
    let base = Qos::reliable(p.depth.max(1));
    Qos {
        history: match p.history {
            qos::History::KeepAll => History::KeepAll,
            qos::History::KeepLast => History::KeepLast(p.depth.max(1)),
            _ => History::KeepLast(p.depth.max(10)),
        },
        reliability: match p.reliability {
            qos::Reliability::BestEffort => Reliability::BestEffort,
            _ => Reliability::Reliable,
        },
        durability: match p.durability {
            qos::Durability::TransientLocal => Durability::TransientLocal,
            _ => Durability::Volatile,
        },
        ..base
    }
}

/// The result of a recording.
#[derive(Debug)]
pub struct RecordOutcome {
    pub dir: PathBuf,
    pub topics: Vec<TopicReport>,
}

/// The stand time the recorder has reached [ns on the wire]: the latest `/clock` or fly_drive
/// progress seen; 0 while none is known (then messages without a stamp keep their receive time).
#[derive(Debug, Default)]
struct Present(AtomicI64);

impl Present {
    fn get(&self) -> Option<i64> {
        Some(self.0.load(Ordering::Relaxed)).filter(|t| *t > 0)
    }
    fn reached(&self, t: i64) {
        self.0.fetch_max(t, Ordering::Relaxed);
    }
}

/// The `custom_data` key of the stand's clock mode (`lockstep`, `real_time`).
pub const CLOCK_MODE: &str = "clock_mode";

/// A stamped message received (for the lockstep tracker): sender, topic, stamp [ns].
type DataNote = (Source, Arc<str>, i64);

/// The recorder's progress: the input watermark of the recorded topics (never before the stand
/// epoch, and never going back), horizon 0 and no topics of its own (docs/stand-time.md).
fn recorder_progress(tracker: &lockstep::Tracker, topics: &[String], last: i64) -> Progress {
    let limit = lockstep::input_limit_ns(tracker, topics.iter().map(String::as_str))
        .unwrap_or(i64::MIN)
        .max(fly_msgs::stand_time::EPOCH_NS)
        .max(last);
    Progress {
        stamp_ns: limit,
        ..Progress::default()
    }
}

/// Records until `shutdown` (SIGINT/SIGTERM) or a write error. Runs on the node's runtime.
/// The recorder is a lockstep node: it publishes on `stand/progress` how far it has taken every
/// recorded topic, so fly_drive never runs more than its window ahead of it.
pub async fn record(
    node: &mut FlyNode,
    cfg: RecordConfig,
    shutdown: Shutdown,
) -> Result<RecordOutcome, DdsError> {
    let ns = node.namespace().to_string();
    let specs = crate::topics::select(&cfg.topics, &ns)?;
    let dir = cfg
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from(default_bag_name(now_ns())));
    let mut custom = cfg.run_parameters.clone();
    custom.insert("recorder_node".into(), node.fully_qualified_name());
    let opts = WriterOptions {
        max_file_bytes: cfg.max_file_bytes,
        max_file_duration_ns: cfg.max_file_duration_s.map(|s| (s * 1e9).round() as u64),
        overwrite: cfg.force,
        custom_data: custom,
        ..WriterOptions::default()
    };
    let (recorder, sinks) = Recorder::start(&dir, opts, specs.clone(), system_clock())?;
    let mut link = Link::new(node)?;
    let present = Arc::new(Present::default());
    // Recording a lockstep stand (the run names `clock_mode: lockstep`, as the experiment's
    // recorder does) with `use_sim_time`: a message that comes before the stand's first time
    // (the latched /robot_description, a log line) is logged at the stand epoch, not on the
    // wall clock, so every log time of the bag is stand time. Elsewhere such a message keeps its
    // receive time (a recording of a graph with no stand clock stays on the wall clock).
    let lockstep_run = cfg.run_parameters.get(CLOCK_MODE).map(String::as_str) == Some("lockstep");
    let before_stand =
        (lockstep_run && node.clock().is_sim()).then_some(fly_msgs::stand_time::EPOCH_NS);
    let (notes_tx, mut notes) = tokio::sync::mpsc::unbounded_channel::<DataNote>();
    let participant = node.context().domain_participant();
    let clock_topic = table::CLOCK.resolve(&ns);
    let mut tasks = Vec::new();
    // Tells the pumps to write what they hold and end.
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    for (spec, sink) in specs.iter().zip(sinks) {
        let q = policies(&reader_qos(&table_qos(spec)));
        let dds_type = fly_msgs::lookup(&spec.type_name)
            .map(|t| t.dds_type_name.to_string())
            .or_else(|| dds_type_name(&spec.type_name))
            .ok_or_else(|| DdsError::NoDdsName(spec.type_name.clone()))?;
        let topic = fly_node::raw::topic(&participant, &spec.name, &dds_type, &q)?;
        let subscriber = participant
            .create_subscriber(&q)
            .map_err(|e| DdsError::Entity {
                what: "subscriber",
                topic: spec.name.clone(),
                message: e.to_string(),
            })?;
        let reader = subscriber
            .create_simple_datareader_no_key::<RawSample, RawAdapter>(&topic, Some(q.clone()))
            .map_err(|e| DdsError::Entity {
                what: "reader",
                topic: spec.name.clone(),
                message: e.to_string(),
            })?;
        let stamps = Stamps {
            field: StampField::of_definition(&spec.definition),
            is_clock: spec.name == clock_topic,
            present: present.clone(),
            before_stand,
            notes: notes_tx.clone(),
        };
        // Composed (fly_container): the process's own publishers hand their messages over.
        let tap = fly_node::intra::Intra::get().map(|i| i.topic(&spec.name).tap(node.source()));
        tasks.push(fly_node::exec::spawn(pump(
            reader,
            tap,
            sink,
            stamps,
            stop_rx.clone(),
        )));
    }
    drop(notes_tx);
    let recorded: Vec<String> = specs.iter().map(|s| s.name.clone()).collect();
    link.tracker.reading(recorded.iter().map(String::as_str));
    let drive = "fly_drive";
    let mut last_progress = i64::MIN;
    let mut progress_log = LogLimiter::new(Duration::from_secs(1));
    log::info!("recording {} topic(s) to {}", specs.len(), dir.display());
    let mut tick = tokio::time::interval(Duration::from_millis(100));
    let mut ticks = 0u64;
    // The recorder's progress holds nobody's input, only the drive's window: paced (every
    // other node's progress moves it, ~10 times a block, and each goes to every node).
    let mut pace = lockstep::Pace::new(PROGRESS_STEP_NS, PROGRESS_TRAIL);
    let mut clock_mode_known = cfg.run_parameters.contains_key(CLOCK_MODE);
    loop {
        tokio::select! {
            _ = shutdown.wait() => break,
            _ = lockstep::sleep_until(pace.deadline()) => pace.fire(),
            _ = tick.tick() => {
                if recorder.has_failed() {
                    break;
                }
                ticks += 1;
                // Live counts in metadata.yaml's custom_data, once a second.
                if ticks.is_multiple_of(10) {
                    recorder.update_counts();
                    let _ = link.republish();
                }
            }
            r = link.recv() => {
                if let Ok(Some((_, p))) = &r {
                    if p.node == drive {
                        present.reached(p.stamp_ns);
                    }
                }
                link.drain();
            }
            Some((source, topic, stamp)) = notes.recv() => {
                link.tracker.data(source, &topic, stamp);
                while let Ok((source, topic, stamp)) = notes.try_recv() {
                    link.tracker.data(source, &topic, stamp);
                }
            }
        }
        if let Some(p) = link.tracker.latest(drive) {
            present.reached(p.stamp_ns);
        }
        // The stand's clock mode, as fly_drive announces it, unless the run named one: every
        // recording says whether it is a lockstep one (a replay needs it).
        if !clock_mode_known {
            if let Some(m) = link.tracker.stand_clock_mode() {
                recorder.set_custom_data(vec![(CLOCK_MODE.to_string(), m.to_string())]);
                clock_mode_known = true;
            }
        }
        let p = recorder_progress(&link.tracker, &recorded, last_progress);
        last_progress = p.stamp_ns;
        let changed = link.last().is_none_or(|l| l.stamp_ns != p.stamp_ns);
        if !pace.due(p.stamp_ns, changed, std::time::Instant::now()) {
            continue;
        }
        if let Err(e) = link.publish(p) {
            progress_log.log(
                log::Level::Warn,
                format_args!("stand/progress: publish failed: {e}"),
            );
        }
    }
    let _ = stop_tx.send(true);
    for t in tasks {
        let abort = t.abort_handle();
        if tokio::time::timeout(Duration::from_secs(2), t)
            .await
            .is_err()
        {
            abort.abort();
        }
    }
    let dropped: u64 = recorder.counts().iter().map(|c| c.dropped).sum();
    let (summary, topics) = recorder.stop().map_err(|source| DdsError::Stopped {
        dir: dir.clone(),
        source,
    })?;
    for t in topics.iter().filter(|t| t.dropped > 0) {
        log::warn!(
            "{}: {} message(s) lost before the recorder",
            t.topic,
            t.dropped
        );
    }
    if dropped > 0 {
        log::warn!("{dropped} message(s) lost in total (sequence gaps)");
    }
    for t in topics.iter().filter(|t| t.before_match > 0) {
        log::info!(
            "{}: {} message(s) published before the recorder was matched (not in the bag)",
            t.topic,
            t.before_match
        );
    }
    Ok(RecordOutcome {
        dir: summary.dir,
        topics,
    })
}

/// One topic's messages that share a log time, held until the log time moves on so that they
/// are written in their writers' order (writer, then RTPS sequence number), not in arrival
/// order: a writer's first samples repaired after a late join arrive after newer ones
/// ([`GapCounter`]), and two with one stamp (the plan and first point marks of
/// `experiment/event`) were recorded swapped, so two lockstep runs gave different bags.
#[derive(Debug, Default)]
pub(crate) struct Ties {
    held: Vec<Held>,
}

/// A message waiting in [`Ties`].
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Held {
    pub log_ns: u64,
    pub publish_ns: u64,
    pub writer: [u8; 16],
    pub sequence: i64,
    pub data: Vec<u8>,
}

impl Ties {
    /// Takes `m`; returns the messages now ready to be written, in order.
    pub fn push(&mut self, m: Held) -> Vec<Held> {
        let out = match self.held.first() {
            Some(h) if h.log_ns != m.log_ns => self.flush(),
            _ => Vec::new(),
        };
        self.held.push(m);
        out
    }

    /// Every message held, in writer and sequence order.
    pub fn flush(&mut self) -> Vec<Held> {
        let mut out = std::mem::take(&mut self.held);
        out.sort_by_key(|h| (h.writer, h.sequence));
        out
    }

    pub fn is_empty(&self) -> bool {
        self.held.is_empty()
    }
}

/// The recorder's progress goes out when it moved this far (stand time, ns; a fifth of the
/// drive's default 50 ms window)...
const PROGRESS_STEP_NS: i64 = 10_000_000;
/// ... or this long after it moved less (wall time): the drive waiting on the recorder waits no
/// longer.
const PROGRESS_TRAIL: Duration = Duration::from_millis(2);

/// How long a pump holds a group of tied messages for a late one of the same log time [wall].
const TIE_WAIT: Duration = Duration::from_millis(50);

/// How a pump stamps its topic's messages.
struct Stamps {
    field: StampField,
    /// The topic is `/clock`: its messages move the present stand time.
    is_clock: bool,
    present: Arc<Present>,
    /// The log time of a message with no stamp of its own before the present is known (the
    /// stand epoch in a lockstep run with `use_sim_time`; none: its receive time).
    before_stand: Option<i64>,
    notes: tokio::sync::mpsc::UnboundedSender<DataNote>,
}

fn write_all(sink: &TopicSink, ms: Vec<Held>) -> Result<(), crate::session::Stopped> {
    for m in ms {
        sink.record(m.log_ns, m.publish_ns, m.data)?;
    }
    Ok(())
}

/// One message as a pump takes it, from DDS or handed over in process.
struct Incoming {
    writer: rustdds::GUID,
    sequence: i64,
    receive_ns: u64,
    publish_ns: u64,
    bytes: Vec<u8>,
}

async fn pump(
    reader: rustdds::no_key::SimpleDataReader<RawSample, RawAdapter>,
    tap: Option<tokio::sync::mpsc::UnboundedReceiver<fly_node::intra::RawDelivery>>,
    sink: TopicSink,
    stamps: Stamps,
    mut stop: tokio::sync::watch::Receiver<bool>,
) {
    let mut gaps = GapCounter::default();
    let mut read_log = LogLimiter::new(Duration::from_secs(1));
    let intra = fly_node::intra::Intra::get();
    let dds = reader.as_async_stream().filter_map(|r| {
        let r = match r {
            Ok(dcc) => {
                let receive_ns = rtps_ticks_to_ns(dcc.receive_instant.to_ticks());
                // Composed: what the process's own writers sent, the tap has.
                let local = intra
                    .as_ref()
                    .is_some_and(|i| i.is_local(&dcc.writer_guid.to_bytes()));
                (!local).then(|| {
                    Ok(Incoming {
                        writer: dcc.writer_guid,
                        sequence: i64::from(dcc.sequence_number),
                        receive_ns,
                        publish_ns: dcc
                            .write_options
                            .source_timestamp()
                            .map_or(receive_ns, |t| rtps_ticks_to_ns(t.to_ticks())),
                        bytes: dcc.sample.bytes,
                    })
                })
            }
            Err(e) => Some(Err(e.to_string())),
        };
        std::future::ready(r)
    });
    let handed = futures::stream::unfold(tap, |tap| async move {
        let mut tap = tap?;
        let d = tap.recv().await?;
        let receive_ns = now_ns();
        Some((
            Ok(Incoming {
                writer: rustdds::GUID::from_bytes(d.writer),
                sequence: d.sequence,
                receive_ns,
                publish_ns: if d.publish_ns == 0 {
                    receive_ns
                } else {
                    d.publish_ns
                },
                bytes: d.bytes,
            }),
            Some(tap),
        ))
    });
    let mut stream = std::pin::pin!(futures::stream::select(dds, handed));
    let topic: Arc<str> = Arc::from(sink.name());
    let mut last_of: HashMap<rustdds::GUID, Vec<u8>> = HashMap::new();
    let mut ties = Ties::default();
    loop {
        let item = if ties.is_empty() {
            tokio::select! {
                i = stream.next() => i,
                _ = stop.changed() => None,
            }
        } else {
            tokio::select! {
                i = stream.next() => i,
                _ = stop.changed() => None,
                _ = tokio::time::sleep(TIE_WAIT) => {
                    if write_all(&sink, ties.flush()).is_err() {
                        return;
                    }
                    continue;
                }
            }
        };
        let Some(item) = item else {
            let _ = write_all(&sink, ties.flush());
            return;
        };
        match item {
            Ok(dcc) => {
                let receive_ns = dcc.receive_ns;
                let publish_ns = dcc.publish_ns;
                let stamp = stand::stamp_ns(stamps.field, &dcc.bytes);
                if let (true, Some(s)) = (stamps.is_clock, stamp) {
                    stamps.present.reached(s);
                }
                let present = stamps.present.get().or(stamps.before_stand);
                let log_ns = stand::log_time_ns(stamps.field, stamp, present, receive_ns);
                if let Some(s) = stamp {
                    let mut source = [0u8; 12];
                    source.copy_from_slice(&dcc.writer.to_bytes()[..12]);
                    let _ = stamps.notes.send((source, topic.clone(), s));
                }
                let news = gaps.observe_sample(dcc.writer, dcc.sequence);
                sink.adjust_missing(news.gap, news.before_first);
                // A stamped message repeated unchanged by its writer (the experiment's resent
                // setpoint) is one message: recorded once.
                if stamp.is_some_and(|s| s > 0) {
                    let repeat = last_of.get(&dcc.writer) == Some(&dcc.bytes);
                    if repeat {
                        continue;
                    }
                    last_of.insert(dcc.writer, dcc.bytes.clone());
                }
                let held = Held {
                    log_ns,
                    publish_ns,
                    writer: dcc.writer.to_bytes(),
                    sequence: dcc.sequence,
                    data: dcc.bytes,
                };
                if write_all(&sink, ties.push(held)).is_err() {
                    return;
                }
            }
            Err(e) => read_log.log(
                log::Level::Warn,
                format_args!("{}: read error: {e}", sink.name()),
            ),
        }
    }
}

/// What `flystand bag play` is asked to do.
#[derive(Debug, Clone)]
pub struct PlayConfig {
    pub bag: PathBuf,
    pub rate: f64,
    pub looped: bool,
    /// Only these topics (empty: all).
    pub topics: Vec<String>,
    pub start_offset_s: f64,
    /// Publish `/clock` (bag time) at this rate.
    pub clock_hz: Option<f64>,
    /// Wait this long after creating the publishers (discovery) before the first message.
    pub delay_s: f64,
    /// Before the first message, wait until these played topics have matched readers; each
    /// one's first sample must then be acknowledged by them before the next is sent.
    pub wait_for_subscribers: Vec<SubscriberWait>,
    /// Give up (an error naming the topics short of readers) after this long, s.
    pub wait_timeout_s: f64,
    /// Order and timing of the messages: by receive (log) time or by send (publish) time.
    pub order: MessageOrder,
    /// Read the space key from the terminal to pause and resume.
    pub keyboard: bool,
}

impl Default for PlayConfig {
    fn default() -> Self {
        PlayConfig {
            bag: PathBuf::new(),
            rate: 1.0,
            looped: false,
            topics: Vec::new(),
            start_offset_s: 0.0,
            clock_hz: None,
            delay_s: 0.0,
            wait_for_subscribers: Vec::new(),
            wait_timeout_s: 30.0,
            order: MessageOrder::Received,
            keyboard: false,
        }
    }
}

/// `--message-order` (as rosbag2's): play by receive time (the bag's order) or by send time.
/// A recorder that joined late receives a writer's first samples by a repair after newer ones,
/// so its bag holds them out of send order; `sent` plays them as the writer sent them (the
/// messages are then sorted in memory).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum MessageOrder {
    /// Log time, the bag's order.
    #[default]
    Received,
    /// Publish time.
    Sent,
}

/// `--wait-for-subscribers`: `N` (every played topic needs N matched readers) or `TOPIC=N`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SubscriberWait {
    /// The topic (resolved name as in the bag); `None` for every played topic.
    pub topic: Option<String>,
    /// Readers that must be matched.
    pub readers: usize,
}

impl std::str::FromStr for SubscriberWait {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (topic, n) = match s.rsplit_once('=') {
            Some((t, n)) if !t.is_empty() => (Some(t.to_string()), n),
            Some(_) => return Err(format!("{s:?}: expected N or TOPIC=N")),
            None => (None, s),
        };
        let readers = n
            .parse::<usize>()
            .map_err(|_| format!("{s:?}: reader count {n:?} is not a whole number >= 0"))?;
        Ok(SubscriberWait { topic, readers })
    }
}

/// Readers each writer must have before playing, from the `--wait-for-subscribers` specs
/// (a topic's own spec wins over a bare `N`). Errors name a topic that is not played.
pub fn readers_needed(
    specs: &[SubscriberWait],
    played: &[String],
) -> Result<BTreeMap<String, usize>, DdsError> {
    let mut out = BTreeMap::new();
    for s in specs.iter().filter(|s| s.topic.is_none()) {
        for t in played {
            out.insert(t.clone(), s.readers);
        }
    }
    for s in specs {
        if let Some(t) = &s.topic {
            if !played.contains(t) {
                return Err(DdsError::NotPlayed {
                    topic: t.clone(),
                    readers: s.readers,
                    played: played.to_vec(),
                });
            }
            out.insert(t.clone(), s.readers);
        }
    }
    Ok(out)
}

/// A raw writer that also tracks how many readers it is matched with.
struct PlayWriter {
    inner: rustdds::no_key::DataWriter<RawSample, RawAdapter>,
    matched: std::sync::atomic::AtomicI32,
}

impl PlayWriter {
    fn new(
        participant: &rustdds::DomainParticipant,
        topic: &rustdds::Topic,
        q: &QosPolicies,
    ) -> Result<PlayWriter, DdsError> {
        use rustdds::TopicDescription;
        let publisher = participant
            .create_publisher(q)
            .map_err(|e| DdsError::Entity {
                what: "publisher",
                topic: topic.name(),
                message: e.to_string(),
            })?;
        let inner = publisher
            .create_datawriter_no_key::<RawSample, RawAdapter>(topic, Some(q.clone()))
            .map_err(|e| DdsError::Entity {
                what: "writer",
                topic: topic.name(),
                message: e.to_string(),
            })?;
        Ok(PlayWriter {
            inner,
            matched: std::sync::atomic::AtomicI32::new(0),
        })
    }

    /// Readers matched now (drains the writer's status events).
    fn matched(&self) -> usize {
        use rustdds::{DataWriterStatus, StatusEvented};
        while let Some(st) = self.inner.try_recv_status() {
            if let DataWriterStatus::PublicationMatched { current, .. } = st {
                self.matched.store(current.count(), Ordering::Relaxed);
            }
        }
        self.matched.load(Ordering::Relaxed).max(0) as usize
    }

    /// Publishes one sample (the error: rustdds's, for the log).
    fn write(&self, bytes: Vec<u8>) -> Result<(), String> {
        self.inner
            .write(
                RawSample {
                    bytes,
                    source_ns: None,
                },
                Some(rustdds::Timestamp::now()),
            )
            .map_err(|e| e.to_string())
    }
}

/// Waits until every writer has the readers `needed` asks for, or `timeout`.
async fn wait_for_readers(
    writers: &HashMap<String, PlayWriter>,
    needed: &BTreeMap<String, usize>,
    timeout: Duration,
    shutdown: &Shutdown,
) -> Result<(), DdsError> {
    let start = std::time::Instant::now();
    loop {
        let short: Vec<String> = needed
            .iter()
            .filter_map(|(t, &n)| {
                let have = writers.get(t).map_or(0, PlayWriter::matched);
                (have < n).then(|| format!("{t} ({have} of {n})"))
            })
            .collect();
        if short.is_empty() {
            if !needed.is_empty() {
                log::info!(
                    "subscribers matched after {:.2} s",
                    start.elapsed().as_secs_f64()
                );
            }
            return Ok(());
        }
        if shutdown.is_triggered() {
            return Err(DdsError::StoppedWaiting { short });
        }
        if start.elapsed() > timeout {
            return Err(DdsError::SubscribersMissing { timeout, short });
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

/// How long the player waits at the end for reliable readers to acknowledge.
const ACK_WAIT: Duration = Duration::from_secs(5);

/// Messages published per topic.
pub type PlayOutcome = BTreeMap<String, u64>;

fn clock_cdr(ns: u64) -> Vec<u8> {
    let mut v = vec![0, 1, 0, 0];
    v.extend_from_slice(&((ns / 1_000_000_000) as i32).to_le_bytes());
    v.extend_from_slice(&((ns % 1_000_000_000) as u32).to_le_bytes());
    v
}

/// Everything [`play`] checks that needs no DDS (so `bag play` checks it before the participant
/// opens): the rate, the bag, the start offset, the clock rate, the topics asked for (each must
/// be in the bag) and the subscriber waits (each must name a played topic).
pub fn check_play(cfg: &PlayConfig) -> Result<(), DdsError> {
    pacing::check_rate(cfg.rate)?;
    let reader = BagReader::open(&cfg.bag)?;
    let (start, end) = reader.time_range().unwrap_or((0, 0));
    pacing::start_time_ns(start, end, cfg.start_offset_s)?;
    if let Some(hz) = cfg.clock_hz {
        pacing::clock_period_bag_ns(hz, 1.0)?;
    }
    let names: Vec<&str> = reader.topics().iter().map(|t| t.name.as_str()).collect();
    for n in &cfg.topics {
        if !names.contains(&n.as_str()) {
            return Err(DdsError::NotInBag {
                topic: n.clone(),
                in_bag: names.iter().map(|n| n.to_string()).collect(),
            });
        }
    }
    let mut played: Vec<String> = names
        .iter()
        .filter(|n| cfg.topics.is_empty() || cfg.topics.iter().any(|t| t == *n))
        .map(|n| n.to_string())
        .collect();
    played.sort();
    readers_needed(&cfg.wait_for_subscribers, &played)?;
    Ok(())
}

/// Plays a bag with the recorded QoS until its end (or forever with `looped`) or `shutdown`.
pub async fn play(
    node: &FlyNode,
    cfg: PlayConfig,
    shutdown: Shutdown,
) -> Result<PlayOutcome, DdsError> {
    check_play(&cfg)?;
    let reader = BagReader::open(&cfg.bag)?;
    let (start, end) = reader.time_range().unwrap_or((0, 0));
    let first = pacing::start_time_ns(start, end, cfg.start_offset_s)?;
    let clock_period = cfg
        .clock_hz
        .map(|hz| pacing::clock_period_bag_ns(hz, 1.0))
        .transpose()?;
    let participant = node.context().domain_participant();
    let mut writers: HashMap<String, PlayWriter> = HashMap::new();
    for t in reader.topics() {
        if !cfg.topics.is_empty() && !cfg.topics.iter().any(|n| n == &t.name) {
            continue;
        }
        // The player's own clock replaces the bag's (as rosbag2's `--clock`): one /clock.
        if clock_period.is_some() && t.name == table::CLOCK.name {
            continue;
        }
        let recorded =
            qos::parse(&t.offered_qos_profiles).map_err(|message| DdsError::RecordedQos {
                topic: t.name.clone(),
                message,
            })?;
        let q = recorded
            .first()
            .map(from_recorded)
            .unwrap_or(Qos::reliable(10));
        let q = policies(&q);
        let dds_type = dds_type_name(&t.type_name).ok_or_else(|| DdsError::BadTypeName {
            topic: t.name.clone(),
            type_name: t.type_name.clone(),
        })?;
        let topic = fly_node::raw::topic(&participant, &t.name, &dds_type, &q)?;
        writers.insert(t.name.clone(), PlayWriter::new(&participant, &topic, &q)?);
    }
    let clock_writer = match clock_period {
        Some(_) => {
            let q = policies(&table::CLOCK.qos);
            let topic = fly_node::raw::topic(
                &participant,
                table::CLOCK.name,
                table::CLOCK.type_info().dds_type_name,
                &q,
            )?;
            Some(RawWriter::new(&participant, &topic, &q)?)
        }
        None => None,
    };
    let mut played: Vec<String> = writers.keys().cloned().collect();
    played.sort();
    let needed = readers_needed(&cfg.wait_for_subscribers, &played)?;
    wait_for_readers(
        &writers,
        &needed,
        Duration::from_secs_f64(cfg.wait_timeout_s.max(0.0)),
        &shutdown,
    )
    .await?;
    if cfg.delay_s > 0.0 {
        tokio::time::sleep(Duration::from_secs_f64(cfg.delay_s)).await;
    }
    let keys = if cfg.keyboard {
        keyboard::spawn()
    } else {
        None
    };
    let published: BTreeMap<String, AtomicU64> = writers
        .keys()
        .map(|k| (k.clone(), AtomicU64::new(0)))
        .collect();
    let filter = MessageFilter {
        topics: writers.keys().cloned().collect(),
        start_ns: Some(first),
        end_ns: None,
    };
    let wait = Duration::from_secs_f64(cfg.wait_timeout_s.max(0.0));
    let mut publish_log = LogLimiter::new(Duration::from_secs(1));
    // Topics whose first sample is still to be acknowledged (see below).
    let mut unprimed: std::collections::HashSet<String> = needed
        .iter()
        .filter(|(_, &n)| n > 0)
        .map(|(t, _)| t.clone())
        .collect();
    // In send order the timeline is the publish time, and the messages are sorted by it.
    let sent = cfg.order == MessageOrder::Sent;
    let at = |m: &crate::reader::BagMessage| {
        if sent {
            m.publish_time_ns
        } else {
            m.log_time_ns
        }
    };
    let by_send_time = if sent {
        let mut v = reader.messages(&filter)?.collect::<Result<Vec<_>, _>>()?;
        v.sort_by_key(|m| m.publish_time_ns);
        Some(v)
    } else {
        None
    };
    let first = match &by_send_time {
        Some(v) => v.first().map_or(first, |m| m.publish_time_ns),
        None => first,
    };
    'outer: loop {
        let mut clock = PacedClock::new(first, now_ns(), pacing::check_rate(cfg.rate)?);
        let mut next_tick = first;
        let messages: Box<
            dyn Iterator<Item = crate::error::BagResult<crate::reader::BagMessage>> + Send + '_,
        > = match &by_send_time {
            Some(v) => Box::new(v.clone().into_iter().map(Ok)),
            None => Box::new(reader.messages(&filter)?),
        };
        for m in messages {
            let m = m?;
            loop {
                if shutdown.is_triggered() {
                    break 'outer;
                }
                if let Some((rx, _raw_mode)) = &keys {
                    while rx.try_recv().is_ok() {
                        clock.toggle(now_ns());
                        log::info!(
                            "{}",
                            if clock.is_paused() {
                                "paused"
                            } else {
                                "resumed"
                            }
                        );
                    }
                }
                let now = now_ns();
                if let (Some(w), Some(p)) = (&clock_writer, clock_period) {
                    let bag_now = clock.now(now);
                    if !clock.is_paused() && bag_now >= next_tick {
                        let _ = w.write(clock_cdr(bag_now));
                        next_tick = bag_now + p;
                    }
                }
                match clock.wait_ns(at(&m), now) {
                    Some(0) => break,
                    Some(d) => {
                        let d = d.min(20_000_000);
                        tokio::time::sleep(Duration::from_nanos(d)).await;
                    }
                    None => tokio::time::sleep(Duration::from_millis(20)).await,
                }
            }
            if let Some(w) = writers.get(&*m.topic) {
                let m_at = at(&m);
                match w.write(m.data) {
                    Ok(()) => {
                        if let Some(c) = published.get(&*m.topic) {
                            c.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                    Err(e) => publish_log.log(
                        log::Level::Warn,
                        format_args!("{}: publish failed: {e}", m.topic),
                    ),
                }
                if unprimed.remove(&*m.topic) {
                    // A reader matches our writer a little after we match it and drops what we
                    // send until then, recovering it later by a repair that can arrive after
                    // newer samples (a plant would then start mid-stream). So the first sample
                    // of a waited-for topic must be acknowledged by every matched reader before
                    // the next is sent; the bag clock resumes from it.
                    let t0 = std::time::Instant::now();
                    if !w.inner.wait_for_acknowledgments(wait).unwrap_or(false) {
                        return Err(DdsError::NotAcknowledged {
                            topic: m.topic.to_string(),
                            wait,
                        });
                    }
                    log::info!(
                        "{}: first sample acknowledged by its readers after {:.3} s",
                        m.topic,
                        t0.elapsed().as_secs_f64()
                    );
                    clock = PacedClock::new(m_at, now_ns(), pacing::check_rate(cfg.rate)?);
                }
            }
        }
        if !cfg.looped {
            break;
        }
    }
    // Reliable readers get everything before the player exits (its writers die with it).
    for (name, w) in &writers {
        if !w.inner.wait_for_acknowledgments(ACK_WAIT).unwrap_or(false) {
            log::warn!(
                "{name}: not every reader acknowledged the last samples within {:.0} s",
                ACK_WAIT.as_secs_f64()
            );
        }
    }
    Ok(published
        .into_iter()
        .map(|(k, v)| (k, v.into_inner()))
        .collect())
}

/// Space-key reader for a terminal: canonical mode and echo off while playing.
mod keyboard {
    use std::io::{IsTerminal, Read};
    use std::sync::mpsc;

    /// The key presses, and the terminal mode to hold until playing ends (dropping it restores
    /// the terminal).
    pub fn spawn() -> Option<(mpsc::Receiver<()>, RawMode)> {
        if !std::io::stdin().is_terminal() {
            return None;
        }
        let (tx, rx) = mpsc::channel();
        let guard = RawMode::enter();
        std::thread::spawn(move || {
            let mut byte = [0u8; 1];
            let mut stdin = std::io::stdin();
            while stdin.read_exact(&mut byte).is_ok() {
                if byte[0] == b' ' && tx.send(()).is_err() {
                    break;
                }
            }
        });
        eprintln!("press SPACE to pause/resume");
        Some((rx, guard))
    }

    /// Terminal in non-canonical, no-echo mode until dropped.
    pub struct RawMode(Option<nix::sys::termios::Termios>);

    impl RawMode {
        fn enter() -> RawMode {
            use nix::sys::termios::{tcgetattr, tcsetattr, LocalFlags, SetArg};
            let stdin = std::io::stdin();
            let Ok(saved) = tcgetattr(&stdin) else {
                return RawMode(None);
            };
            let mut t = saved.clone();
            t.local_flags &= !(LocalFlags::ICANON | LocalFlags::ECHO);
            let _ = tcsetattr(&stdin, SetArg::TCSANOW, &t);
            RawMode(Some(saved))
        }
    }

    impl Drop for RawMode {
        fn drop(&mut self) {
            if let Some(t) = &self.0 {
                let _ = nix::sys::termios::tcsetattr(
                    std::io::stdin(),
                    nix::sys::termios::SetArg::TCSANOW,
                    t,
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    fn held(log_ns: u64, writer: u8, sequence: i64) -> super::Held {
        super::Held {
            log_ns,
            publish_ns: 0,
            writer: [writer; 16],
            sequence,
            data: vec![writer, sequence as u8],
        }
    }

    #[test]
    fn tied_messages_are_written_in_writer_order_once_the_log_time_moves_on() {
        let mut t = super::Ties::default();
        // Sample 2 of writer 1 arrives before sample 1 (repaired), both at 45 ms.
        assert!(t.push(held(45, 1, 2)).is_empty());
        assert!(t.push(held(45, 1, 1)).is_empty());
        assert!(t.push(held(45, 0, 7)).is_empty());
        let out = t.push(held(50, 1, 3));
        let order: Vec<_> = out.iter().map(|h| (h.writer[0], h.sequence)).collect();
        assert_eq!(order, [(0, 7), (1, 1), (1, 2)]);
        assert_eq!(t.flush(), vec![held(50, 1, 3)]);
        assert!(t.is_empty());
    }

    use super::*;

    #[test]
    fn rtps_ticks_convert_to_ns() {
        assert_eq!(rtps_ticks_to_ns(5 << 32), 5_000_000_000);
        assert_eq!(rtps_ticks_to_ns((5 << 32) | 0x8000_0000), 5_500_000_000);
    }

    #[test]
    fn gaps_are_counted_per_writer() {
        let mut g = GapCounter::default();
        assert_eq!(g.observe([1; 16], 1), 0);
        assert_eq!(g.observe([1; 16], 2), 0);
        assert_eq!(g.observe([2; 16], 7), 0, "first sample of a writer");
        assert_eq!(g.observe([1; 16], 6), 3);
        assert_eq!(g.observe([2; 16], 8), 0);
        assert_eq!(g.observe([1; 16], 4), -1, "a late sample fills the gap");
        let mut g = GapCounter::default();
        assert_eq!(
            g.observe_sample(1, 4),
            SeqNews {
                gap: 0,
                before_first: 3
            },
            "a late joiner's first sample: three written before"
        );
        assert_eq!(g.observe_sample(1, 5), SeqNews::default());
        assert_eq!(g.observe_sample(2, 1), SeqNews::default());
        assert_eq!(g.observe_sample(1, 9).gap, 3);
    }

    #[test]
    fn repaired_first_samples_arriving_late_are_not_counted_as_lost() {
        // What a late-joining recorder saw of the drive: 10, 11, then the repaired 7, 8, 9.
        let mut g = GapCounter::default();
        let (mut gap, mut before) = (0, 0);
        for seq in [10, 11, 7, 8, 9, 12, 13] {
            let n = g.observe_sample(0u8, seq);
            gap += n.gap;
            before += n.before_first;
        }
        assert_eq!((gap, before), (0, 6));
        let n = g.observe_sample(0u8, 15);
        assert_eq!((gap + n.gap, before + n.before_first), (1, 6));
    }

    #[test]
    fn dds_names_and_bag_names() {
        assert_eq!(
            dds_type_name("sensor_msgs/msg/JointState").unwrap(),
            "sensor_msgs::msg::dds_::JointState_"
        );
        assert!(dds_type_name("JointState").is_none());
        assert_eq!(
            default_bag_name(1_797_155_383_500_000_000),
            "rosbag2_2026_12_13-09_49_43"
        );
    }

    #[test]
    fn subscriber_waits_parse_and_resolve_per_topic() {
        let specs: Vec<SubscriberWait> = ["1", "/fly/drive/samples=2"]
            .iter()
            .map(|s| s.parse().unwrap())
            .collect();
        assert_eq!(
            specs[1],
            SubscriberWait {
                topic: Some("/fly/drive/samples".into()),
                readers: 2
            }
        );
        let played = vec!["/fly/drive/samples".to_string(), "/fly/drive/state".into()];
        let n = readers_needed(&specs, &played).unwrap();
        assert_eq!(n["/fly/drive/samples"], 2, "the topic's own spec wins");
        assert_eq!(n["/fly/drive/state"], 1);
        let e = readers_needed(&["/fly/x=1".parse().unwrap()], &played)
            .unwrap_err()
            .to_string();
        assert!(e.contains("/fly/x") && e.contains("not played"), "{e}");
        for bad in ["", "x", "=3", "/fly/a=-1", "/fly/a="] {
            let e = bad.parse::<SubscriberWait>().unwrap_err();
            assert!(
                e.contains("N or TOPIC=N") || e.contains("whole number"),
                "{bad}: {e}"
            );
        }
        assert!(readers_needed(&[], &played).unwrap().is_empty());
    }

    #[test]
    fn recorder_readers_are_deeper_but_otherwise_the_publishers_qos() {
        let q = reader_qos(&Qos::reliable(200));
        assert_eq!(q.history, History::KeepLast(RECORDER_MIN_DEPTH));
        assert_eq!(q.reliability, Reliability::Reliable);
        let c = reader_qos(&Qos::clock());
        assert_eq!(c.reliability, Reliability::BestEffort);
        assert_eq!(c.durability, Qos::clock().durability);
        let latched = Qos::latched(5000);
        assert_eq!(reader_qos(&latched), latched, "deeper ones stay");
    }

    #[test]
    fn recorded_qos_becomes_table_qos() {
        let p =
            qos::QosProfile::keep_last(1, qos::Reliability::BestEffort, qos::Durability::Volatile);
        assert_eq!(from_recorded(&p), Qos::clock());
        let p = qos::QosProfile::keep_last(
            100,
            qos::Reliability::Reliable,
            qos::Durability::TransientLocal,
        );
        assert_eq!(from_recorded(&p), Qos::latched(100));
    }
}
