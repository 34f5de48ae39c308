//! The logic of `flystand topic list | echo | hz | pub`: introspection of a live DDS graph without
//! ROS 2. Types are decoded with `fly_msgs::dynamic`; QoS comes from the topic table, or from
//! discovery for topics outside it. Relative topic names resolve in `/fly`.
//!
//! Each entry point is synchronous: it opens its own participant (honouring `ROS_DOMAIN_ID` and the
//! discovery range) on a private tokio runtime and stops on SIGINT/SIGTERM.

use std::{
    collections::{BTreeMap, VecDeque},
    io::Write,
    time::{Duration, Instant},
};

use fly_msgs::{
    dynamic::{self, DynamicError, EchoOptions as Render, Value},
    topics::{self, Durability, Qos, Reliability, Topic},
    TypeInfo, UnknownType,
};
use rustdds::{policy, QosPolicies};
use thiserror::Error;

use crate::{
    names,
    node::{Discovery, NodeError},
    qos::to_profile,
    raw::{self, RawReader, RawWriter},
    shutdown::Shutdown,
};

/// Why a topic command failed.
#[derive(Debug, Error)]
pub enum ToolError {
    /// Neither in the topic table nor discovered.
    #[error("unknown topic `{name}`; valid topics: {valid}")]
    UnknownTopic { name: String, valid: String },
    /// The given type is not the topic's type.
    #[error("topic `{topic}` carries {expected}, not {given}")]
    TypeMismatch {
        topic: String,
        expected: String,
        given: String,
    },
    /// A type that fly_msgs does not know.
    #[error(transparent)]
    UnknownType(#[from] UnknownType),
    /// A bad topic name.
    #[error(transparent)]
    Name(#[from] names::NameError),
    /// Decoding, encoding, YAML or field-path trouble.
    #[error(transparent)]
    Dynamic(#[from] DynamicError),
    /// DDS or environment trouble.
    #[error(transparent)]
    Node(#[from] NodeError),
    /// Writing the output failed.
    #[error("output: {0}")]
    Io(#[from] std::io::Error),
    /// `--timeout` passed before the requested number of messages arrived.
    #[error("{topic}: {got} of {wanted} messages arrived within {timeout_s} s")]
    Timeout {
        topic: String,
        got: u64,
        wanted: u64,
        timeout_s: f64,
    },
    /// `pub -w N --wait S`: fewer than N subscriptions matched within S seconds.
    #[error("{topic}: {matched} of {wanted} subscriptions matched within {wait_s} s")]
    NotMatched {
        topic: String,
        matched: usize,
        wanted: usize,
        wait_s: f64,
    },
    /// A rate outside (0, 100 kHz].
    #[error("--rate {0}: must be > 0 and <= 100000 Hz")]
    BadRate(f64),
}

/// One topic seen in the graph.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    /// ROS name, `/fly/wing_angle`.
    pub name: String,
    /// ROS type names seen (`sensor_msgs/msg/JointState`); normally one.
    pub types: Vec<String>,
    /// Writers discovered.
    pub publishers: usize,
    /// Readers discovered.
    pub subscribers: usize,
}

/// `sensor_msgs::msg::dds_::JointState_` -> `sensor_msgs/msg/JointState` (and `srv`, `action`:
/// `rcl_interfaces::srv::dds_::GetParameters_Request_` -> `rcl_interfaces/srv/GetParameters_Request`).
pub fn ros_type_from_dds(dds: &str) -> Option<String> {
    ["msg", "srv", "action"].into_iter().find_map(|kind| {
        let (pkg, rest) = dds.split_once(&format!("::{kind}::dds_::"))?;
        let name = rest.strip_suffix('_')?;
        Some(format!("{pkg}/{kind}/{name}"))
    })
}

/// `rt/fly/wing_angle` -> `/fly/wing_angle` (other DDS topics, e.g. services, give `None`).
pub fn ros_topic_from_dds(dds: &str) -> Option<String> {
    dds.strip_prefix("rt/").map(|r| format!("/{r}"))
}

/// The table entry whose name, resolved in any namespace, is `full` (longest match wins).
pub fn table_entry(full: &str) -> Option<&'static Topic> {
    topics::all()
        .iter()
        .copied()
        .filter(|t| {
            if t.is_absolute() {
                t.name == full
            } else {
                full.strip_suffix(t.name)
                    .is_some_and(|ns| ns.ends_with('/') && ns.len() > 1 || ns == "/")
            }
        })
        .max_by_key(|t| t.name.len())
}

fn expand(name: &str) -> Result<String, ToolError> {
    Ok(names::expand(name, topics::DEFAULT_NAMESPACE, "flystand")?)
}

/// The topics discovered so far (ROS topics only), with their types and endpoint counts.
pub fn graph(participant: &rustdds::DomainParticipant) -> Vec<TopicInfo> {
    let mut m: BTreeMap<String, TopicInfo> = BTreeMap::new();
    let mut add = |topic: &str, ty: &str, writer: bool| {
        let Some(name) = ros_topic_from_dds(topic) else {
            return;
        };
        let ty = ros_type_from_dds(ty).unwrap_or_else(|| ty.to_string());
        let e = m.entry(name.clone()).or_insert(TopicInfo {
            name,
            types: vec![],
            publishers: 0,
            subscribers: 0,
        });
        if !e.types.contains(&ty) {
            e.types.push(ty);
        }
        if writer {
            e.publishers += 1;
        } else {
            e.subscribers += 1;
        }
    };
    for w in participant.discovered_writers() {
        let t = &w.publication_topic_data;
        add(&t.topic_name, &t.type_name, true);
    }
    for r in participant.discovered_readers() {
        let t = &r.subscription_topic_data;
        add(t.topic_name(), t.type_name(), false);
    }
    m.into_values().collect()
}

fn runtime() -> Result<tokio::runtime::Runtime, ToolError> {
    Ok(tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?)
}

fn participant() -> Result<rustdds::DomainParticipant, ToolError> {
    crate::logging::init("flystand", Some(log::LevelFilter::Warn));
    Ok(Discovery::tool_participant(
        crate::security::OPERATOR_ENCLAVE,
    )?)
}

/// Wait up to `wait` for discovery to settle; returns early once `done(graph)` holds.
async fn discover(
    p: &rustdds::DomainParticipant,
    wait: Duration,
    done: impl Fn(&[TopicInfo]) -> bool,
) -> Vec<TopicInfo> {
    let t0 = Instant::now();
    loop {
        let g = graph(p);
        if done(&g) || t0.elapsed() >= wait {
            return g;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// The ROS graph after listening `wait` for discovery and every participant's
/// `ros_discovery_info` (`topic list|info`, `node list|info`).
pub fn graph_snapshot(wait: Duration) -> Result<crate::graph::Graph, ToolError> {
    use futures::StreamExt;
    let p = participant()?;
    let rt = runtime()?;
    let qos = rustdds::QosPolicyBuilder::new()
        .durability(policy::Durability::TransientLocal)
        .reliability(policy::Reliability::Reliable {
            max_blocking_time: rustdds::Duration::ZERO,
        })
        .history(policy::History::KeepLast { depth: 1 })
        .build();
    let topic = p
        .create_topic(
            ros2_client::builtin_topics::ros_discovery::TOPIC_NAME.to_string(),
            ros2_client::builtin_topics::ros_discovery::TYPE_NAME.to_string(),
            &qos,
            rustdds::TopicKind::NoKey,
        )
        .map_err(|e| NodeError::Dds(e.to_string()))?;
    let reader = RawReader::new(&p, &topic, &qos)?;
    let mut by_participant: BTreeMap<[u8; 16], Vec<crate::graph::NodeEntry>> = BTreeMap::new();
    rt.block_on(async {
        let mut s = std::pin::pin!(reader.stream());
        let deadline = tokio::time::Instant::now() + wait;
        loop {
            tokio::select! {
                _ = tokio::time::sleep_until(deadline) => break,
                Some(r) = s.next() => {
                    if let Some((gid, nodes)) =
                        r.ok().and_then(|x| crate::graph::nodes_of_discovery_info(&x.bytes))
                    {
                        by_participant.insert(gid, nodes);
                    }
                }
            }
        }
    });
    let nodes = by_participant.into_values().flatten().collect();
    Ok(crate::graph::discovered(&p).with_nodes(nodes))
}

/// A topic ready to read or write: name, type and QoS.
#[derive(Debug, Clone)]
pub struct Resolved {
    /// Full ROS name.
    pub name: String,
    /// Registry entry of its type.
    pub info: &'static TypeInfo,
    /// QoS used.
    pub qos: Qos,
}

fn unknown_topic(name: &str, g: &[TopicInfo]) -> ToolError {
    let mut valid: Vec<String> = topics::all()
        .iter()
        .map(|t| t.resolve(topics::DEFAULT_NAMESPACE))
        .collect();
    for t in g {
        if !valid.contains(&t.name) {
            valid.push(t.name.clone());
        }
    }
    ToolError::UnknownTopic {
        name: name.to_string(),
        valid: valid.join(", "),
    }
}

/// QoS of a discovered writer: its reliability and durability, keep-last 10.
fn discovered_qos(p: &rustdds::DomainParticipant, full: &str) -> Qos {
    let dds = format!("rt{full}");
    let mut q = Qos::reliable(10);
    if let Some(w) = p
        .discovered_writers()
        .into_iter()
        .find(|w| w.publication_topic_data.topic_name == dds)
    {
        let t = &w.publication_topic_data;
        if matches!(t.reliability, Some(policy::Reliability::BestEffort)) {
            q.reliability = Reliability::BestEffort;
        }
        if matches!(t.durability, Some(policy::Durability::TransientLocal)) {
            q.durability = Durability::TransientLocal;
        }
    }
    q
}

/// Find name, type and QoS: the table first, then discovery (waiting up to `wait`).
/// What [`resolve_topic`] checks without DDS (so a command fails before its participant opens):
/// the name, and for a table topic the given type.
fn check_topic(name: &str, given_type: Option<&str>) -> Result<(), ToolError> {
    let full = expand(name)?;
    if let (Some(t), Some(given)) = (table_entry(&full), given_type) {
        let g = fly_msgs::lookup_or_err(given)?;
        if g.type_name != t.type_name {
            return Err(ToolError::TypeMismatch {
                topic: full,
                expected: t.type_name.into(),
                given: given.into(),
            });
        }
    }
    Ok(())
}

async fn resolve_topic(
    p: &rustdds::DomainParticipant,
    name: &str,
    given_type: Option<&str>,
    wait: Duration,
) -> Result<Resolved, ToolError> {
    check_topic(name, given_type)?;
    let full = expand(name)?;
    if let Some(t) = table_entry(&full) {
        return Ok(Resolved {
            name: full,
            info: fly_msgs::lookup_or_err(t.type_name)?,
            qos: t.live_reader_qos(),
        });
    }
    if let Some(given) = given_type {
        let info = fly_msgs::lookup_or_err(given)?;
        return Ok(Resolved {
            info,
            qos: discovered_qos(p, &full),
            name: full,
        });
    }
    let g = discover(p, wait, |g| {
        g.iter().any(|t| t.name == full && t.publishers > 0)
    })
    .await;
    let Some(found) = g.iter().find(|t| t.name == full && !t.types.is_empty()) else {
        return Err(unknown_topic(&full, &g));
    };
    let info = fly_msgs::lookup_or_err(&found.types[0])?;
    Ok(Resolved {
        info,
        qos: discovered_qos(p, &full),
        name: full,
    })
}

fn policies(q: &Qos) -> QosPolicies {
    (&to_profile(q)).into()
}

/// What `echo` prints.
#[derive(Debug, Clone)]
pub struct EchoArgs {
    /// Topic name (relative names resolve in `/fly`).
    pub topic: String,
    /// Stop after this many messages (`--once` = 1).
    pub count: Option<u64>,
    /// CSV: a header row of field paths, then one row per message.
    pub csv: bool,
    /// Print only this field (`vector.z`, `position[0]`).
    pub field: Option<String>,
    /// Do not cut long arrays and strings.
    pub full_length: bool,
    /// How long to wait for discovery of a topic outside the table.
    pub wait: Duration,
    /// Give up after this long (None = until Ctrl-C); with `count`, falling short is an error.
    pub timeout: Option<Duration>,
}

/// Render one decoded message as echo prints it.
pub fn render(v: &Value, args: &EchoArgs, first: bool) -> Result<String, ToolError> {
    let v = match &args.field {
        Some(f) => v.select(f)?,
        None => v,
    };
    if args.csv {
        let row = dynamic::csv_row(v);
        return Ok(if first {
            format!("{}\n{row}\n", dynamic::csv_header(v))
        } else {
            format!("{row}\n")
        });
    }
    let opts = Render {
        truncate_length: if args.full_length { None } else { Some(128) },
    };
    Ok(dynamic::echo_text(v, &opts))
}

/// Resolve `topic` and open a raw reader on it.
async fn open_reader(
    p: &rustdds::DomainParticipant,
    topic: &str,
    wait: Duration,
) -> Result<(Resolved, RawReader), ToolError> {
    let r = resolve_topic(p, topic, None, wait).await?;
    let q = policies(&r.qos);
    let t = raw::topic(p, &r.name, r.info.dds_type_name, &q)?;
    let reader = RawReader::new(p, &t, &q)?;
    Ok((r, reader))
}

/// Subscribe and print messages to `out`; returns how many were printed.
pub fn echo(args: &EchoArgs, out: &mut dyn Write) -> Result<u64, ToolError> {
    check_topic(&args.topic, None)?;
    let p = participant()?;
    let rt = runtime()?;
    rt.block_on(async {
        let shutdown = Shutdown::on_signals()?;
        let (r, reader) = open_reader(&p, &args.topic, args.wait).await?;
        let stream = reader.stream();
        futures::pin_mut!(stream);
        let deadline = args.timeout.map(|d| tokio::time::Instant::now() + d);
        let mut n = 0u64;
        while args.count.is_none_or(|c| n < c) {
            let next = tokio::select! {
                _ = shutdown.wait() => break,
                _ = sleep_until(deadline) => {
                    if let (Some(wanted), Some(t)) = (args.count, args.timeout) {
                        return Err(ToolError::Timeout {
                            topic: r.name.clone(),
                            got: n,
                            wanted,
                            timeout_s: t.as_secs_f64(),
                        });
                    }
                    break;
                }
                s = futures::StreamExt::next(&mut stream) => s,
            };
            let Some(sample) = next else { break };
            let sample = sample?;
            match dynamic::decode_info(r.info, &sample.bytes) {
                Ok(v) => {
                    out.write_all(render(&v, args, n == 0)?.as_bytes())?;
                    out.flush()?;
                    n += 1;
                }
                Err(e) => log::warn!("{}: cannot decode a message: {e}", r.name),
            }
        }
        Ok(n)
    })
}

async fn sleep_until(deadline: Option<tokio::time::Instant>) {
    match deadline {
        Some(d) => tokio::time::sleep_until(d).await,
        None => std::future::pending().await,
    }
}

/// Rate statistics over a sliding window of arrival times (what `ros2 topic hz` prints).
#[derive(Debug, Clone)]
pub struct HzWindow {
    window: usize,
    times_s: VecDeque<f64>,
}

/// One `hz` report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HzReport {
    /// Messages per second over the window.
    pub rate_hz: f64,
    /// Shortest gap, s.
    pub min_s: f64,
    /// Longest gap, s.
    pub max_s: f64,
    /// Standard deviation of the gaps, s.
    pub std_s: f64,
    /// Gaps in the window.
    pub gaps: usize,
}

impl HzWindow {
    /// Keep the last `window` arrivals (at least 2).
    pub fn new(window: usize) -> HzWindow {
        HzWindow {
            window: window.max(2),
            times_s: VecDeque::new(),
        }
    }
    /// Record an arrival at `t_s`.
    pub fn push(&mut self, t_s: f64) {
        if self.times_s.len() == self.window {
            self.times_s.pop_front();
        }
        self.times_s.push_back(t_s);
    }
    /// Statistics, once two arrivals are in.
    pub fn report(&self) -> Option<HzReport> {
        if self.times_s.len() < 2 {
            return None;
        }
        let gaps: Vec<f64> = self
            .times_s
            .iter()
            .zip(self.times_s.iter().skip(1))
            .map(|(a, b)| b - a)
            .collect();
        let n = gaps.len() as f64;
        let mean = gaps.iter().sum::<f64>() / n;
        let var = gaps.iter().map(|g| (g - mean).powi(2)).sum::<f64>() / n;
        Some(HzReport {
            rate_hz: if mean > 0.0 {
                1.0 / mean
            } else {
                f64::INFINITY
            },
            min_s: gaps.iter().copied().fold(f64::INFINITY, f64::min),
            max_s: gaps.iter().copied().fold(0.0, f64::max),
            std_s: var.sqrt(),
            gaps: gaps.len(),
        })
    }
}

impl std::fmt::Display for HzReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "average rate: {:.3}\n\tmin: {:.6}s max: {:.6}s std dev: {:.6}s window: {}",
            self.rate_hz,
            self.min_s,
            self.max_s,
            self.std_s,
            self.gaps + 1
        )
    }
}

/// What `hz` measures.
#[derive(Debug, Clone)]
pub struct HzArgs {
    /// Topic name.
    pub topic: String,
    /// Arrivals in the sliding window.
    pub window: usize,
    /// Stop after this long (None = until Ctrl-C).
    pub duration: Option<Duration>,
    /// Discovery wait for topics outside the table.
    pub wait: Duration,
}

/// Print a rate report once per second; returns the last report.
pub fn hz(args: &HzArgs, out: &mut dyn Write) -> Result<Option<HzReport>, ToolError> {
    check_topic(&args.topic, None)?;
    let p = participant()?;
    let rt = runtime()?;
    rt.block_on(async {
        let shutdown = Shutdown::on_signals()?;
        let (_, reader) = open_reader(&p, &args.topic, args.wait).await?;
        let stream = reader.stream();
        futures::pin_mut!(stream);
        let t0 = Instant::now();
        let deadline = args.duration.map(|d| tokio::time::Instant::now() + d);
        let mut w = HzWindow::new(args.window);
        let mut tick = tokio::time::interval(Duration::from_secs(1));
        tick.tick().await;
        let mut last = None;
        loop {
            tokio::select! {
                _ = shutdown.wait() => break,
                _ = sleep_until(deadline) => break,
                _ = tick.tick() => {
                    match w.report() {
                        Some(rep) => { writeln!(out, "{rep}")?; last = Some(rep); }
                        None => writeln!(out, "no new messages")?,
                    }
                    out.flush()?;
                }
                s = futures::StreamExt::next(&mut stream) => match s {
                    Some(Ok(_)) => w.push(t0.elapsed().as_secs_f64()),
                    Some(Err(e)) => return Err(e.into()),
                    None => break,
                },
            }
        }
        Ok(last.or(w.report()))
    })
}

/// What `pub` sends.
#[derive(Debug, Clone)]
pub struct PubArgs {
    /// Topic name.
    pub topic: String,
    /// Type name (`geometry_msgs/msg/Vector3Stamped`).
    pub type_name: String,
    /// `ros2 topic pub`-style YAML (`{vector: {z: 1.0e-6}}`).
    pub values: String,
    /// Messages to send (None = until Ctrl-C); `--once` = 1.
    pub count: Option<u64>,
    /// Publication rate.
    pub rate_hz: f64,
    /// Matched subscriptions to wait for before the first message (`ros2 topic pub -w N`).
    /// `None`: up to `wait_limit` (default 3 s) for one, then publish anyway.
    pub wait_matching: Option<usize>,
    /// Longest wait for those subscriptions; with `wait_matching`, falling short is an error
    /// (None = wait until Ctrl-C).
    pub wait_limit: Option<Duration>,
}

/// The longest wait, before exiting, for the subscriptions to acknowledge what was published.
const PUB_ACK_WAIT: Duration = Duration::from_secs(10);

/// The default wait for a subscriber without `-w`.
const DEFAULT_PUB_WAIT: Duration = Duration::from_secs(3);

/// Publish; returns the number sent. `now` / `auto` stamps take the wall clock at each send.
pub fn publish(args: &PubArgs, out: &mut dyn Write) -> Result<u64, ToolError> {
    if !(args.rate_hz > 0.0 && args.rate_hz <= 100_000.0) {
        return Err(ToolError::BadRate(args.rate_hz));
    }
    let info = fly_msgs::lookup_or_err(&args.type_name)?;
    // Parse once up front, so a bad value fails before any DDS traffic.
    dynamic::from_yaml(info.type_name, &args.values, crate::clock::wall_now())?;
    check_topic(&args.topic, Some(info.type_name))?;
    let p = participant()?;
    let rt = runtime()?;
    rt.block_on(async {
        let shutdown = Shutdown::on_signals()?;
        let wait = args.wait_limit.unwrap_or(DEFAULT_PUB_WAIT);
        let r = resolve_topic(&p, &args.topic, Some(info.type_name), wait).await?;
        // A writer offers the table's QoS (a live reader's may be best effort, which a reliable
        // reader never matches).
        let q = policies(&table_entry(&r.name).map_or(r.qos, |t| t.qos));
        let t = raw::topic(&p, &r.name, r.info.dds_type_name, &q)?;
        let writer = RawWriter::new(&p, &t, &q)?;
        let wanted = args.wait_matching.unwrap_or(1);
        if args.wait_matching.is_some() && wanted > 0 {
            writeln!(
                out,
                "Waiting for at least {wanted} matching subscription(s)..."
            )?;
            out.flush()?;
        }
        let deadline = match (args.wait_matching, args.wait_limit) {
            (Some(_), None) => None,
            _ => Some(tokio::time::Instant::now() + wait),
        };
        while writer.matched_readers() < wanted {
            tokio::select! {
                _ = shutdown.wait() => return Ok(0),
                _ = sleep_until(deadline) => break,
                _ = tokio::time::sleep(Duration::from_millis(20)) => {}
            }
        }
        let matched = writer.matched_readers();
        if matched < wanted {
            if args.wait_matching.is_some() {
                return Err(ToolError::NotMatched {
                    topic: r.name.clone(),
                    matched,
                    wanted,
                    wait_s: wait.as_secs_f64(),
                });
            }
            writeln!(out, "no subscriber on {} yet; publishing anyway", r.name)?;
        } else if matches!(r.qos.reliability, Reliability::BestEffort) {
            // Our writer matched the reader; a best-effort reader drops data from a writer it
            // has not matched yet, and nothing repairs it. (Reliable data is repaired.)
            tokio::time::sleep(Duration::from_millis(200)).await;
        }
        let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / args.rate_hz));
        let mut n = 0u64;
        while args.count.is_none_or(|c| n < c) {
            tokio::select! {
                _ = shutdown.wait() => break,
                _ = tick.tick() => {}
            }
            let v = dynamic::from_yaml(r.info.type_name, &args.values, crate::clock::wall_now())?;
            writer.write(dynamic::encode(r.info.type_name, &v)?)?;
            n += 1;
            writeln!(out, "publishing #{n}: {}", v.to_json())?;
        }
        // Reliable delivery (and repairs, also to a reader whose side of the match came after
        // the first messages) before the writer goes away.
        if matches!(r.qos.reliability, Reliability::Reliable)
            && !writer.wait_acknowledged(PUB_ACK_WAIT)
        {
            writeln!(
                out,
                "not every subscription acknowledged within {} s",
                PUB_ACK_WAIT.as_secs()
            )?;
        }
        Ok(n)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dds_names_map_to_ros_names() {
        assert_eq!(
            ros_type_from_dds("sensor_msgs::msg::dds_::JointState_").as_deref(),
            Some("sensor_msgs/msg/JointState")
        );
        assert_eq!(ros_type_from_dds("DCPSParticipant"), None);
        assert_eq!(
            ros_type_from_dds("rcl_interfaces::srv::dds_::GetParameters_Request_").as_deref(),
            Some("rcl_interfaces/srv/GetParameters_Request")
        );
        assert_eq!(
            ros_topic_from_dds("rt/fly/wing_angle").as_deref(),
            Some("/fly/wing_angle")
        );
        assert_eq!(ros_topic_from_dds("rq/fly/x/get_parametersRequest"), None);
    }

    #[test]
    fn table_entries_match_in_any_namespace() {
        assert_eq!(
            table_entry("/fly/wing_angle").map(|t| t.name),
            Some("wing_angle")
        );
        assert_eq!(
            table_entry("/fly2/wing_angle").map(|t| t.name),
            Some("wing_angle")
        );
        assert_eq!(
            table_entry("/wing_angle").map(|t| t.name),
            Some("wing_angle")
        );
        assert_eq!(
            table_entry("/fly/drive/state").map(|t| t.name),
            Some("drive/state")
        );
        assert_eq!(table_entry("/clock").map(|t| t.name), Some("/clock"));
        assert_eq!(table_entry("/fly/clock"), None);
        assert_eq!(table_entry("/fly/xwing_angle"), None);
        assert_eq!(table_entry("/fly/nothing"), None);
    }

    #[test]
    fn hz_window_statistics() {
        let mut w = HzWindow::new(3);
        assert!(w.report().is_none());
        for t in [0.0, 0.5, 1.0, 1.25] {
            w.push(t);
        }
        // Window keeps 0.5, 1.0, 1.25: gaps 0.5 and 0.25.
        let r = w.report().unwrap();
        assert!((r.rate_hz - 1.0 / 0.375).abs() < 1e-12);
        assert_eq!((r.min_s, r.max_s, r.gaps), (0.25, 0.5, 2));
        assert!((r.std_s - 0.125).abs() < 1e-12);
        assert!(r.to_string().starts_with("average rate: 2.667"));
    }

    #[test]
    fn render_echo_csv_and_field() {
        let v = dynamic::from_yaml(
            "geometry_msgs/msg/Vector3Stamped",
            "{header: {frame_id: body}, vector: {z: 1.0e-6}}",
            fly_msgs::builtin_interfaces::Time::default(),
        )
        .unwrap();
        let mut a = EchoArgs {
            topic: "torque_setpoint".into(),
            count: None,
            csv: false,
            field: None,
            full_length: false,
            wait: Duration::ZERO,
            timeout: None,
        };
        let text = render(&v, &a, true).unwrap();
        assert!(
            text.contains("frame_id: body")
                && text.contains("z: 1.0e-06")
                && text.ends_with("---\n"),
            "{text}"
        );
        a.field = Some("vector.z".into());
        assert_eq!(render(&v, &a, true).unwrap(), "1.0e-06\n---\n");
        a.field = Some("vector".into());
        a.csv = true;
        assert_eq!(render(&v, &a, true).unwrap(), "x,y,z\n0.0,0.0,1e-06\n");
        assert_eq!(render(&v, &a, false).unwrap(), "0.0,0.0,1e-06\n");
        a.field = Some("vector.w".into());
        assert!(render(&v, &a, true)
            .unwrap_err()
            .to_string()
            .contains("fields: x, y, z"));
    }
}
