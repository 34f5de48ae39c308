//! The bridge between the stand's DDS topics and the Foxglove server's channels.
//!
//! One raw channel per topic of the table, advertised from the start with its `ros2msg`
//! definition (the same text the bags carry). A channel's DDS reader exists only while at least
//! one client is subscribed: the first subscription starts a task that reads raw CDR and logs it
//! to the channel; the last unsubscription ends the task and drops the reader. Volatile topics
//! are read best-effort (a viewer must never make a writer resend; the stand's reliable writers
//! match best-effort readers); transient-local ones (`/robot_description`, `/tf_static`) with the
//! table's QoS, so a client that connects late still gets them. Each message's log time is stand
//! time (the latest `/clock`), or the wall clock before the first `/clock`.

use std::{
    collections::{HashMap, HashSet},
    sync::{
        atomic::{AtomicU64, Ordering},
        Arc, Mutex, PoisonError,
    },
};

use fly_msgs::topics::{self, Durability, Qos, Rate, Reliability, Topic};
use fly_node::{
    qos::to_profile,
    raw::{self, RawReader, RawWriter},
    NodeError,
};
use foxglove::{
    websocket::{Client, ClientChannel, ClientChannelId, ClientId, Status, StatusLevel},
    ChannelBuilder, ChannelId, PartialMetadata, RawChannel, Schema,
};
use futures::StreamExt;
use rustdds::QosPolicies;

use crate::ViewError;

/// One offered topic.
struct Offered {
    topic: &'static Topic,
    /// Fully qualified name (`/fly/wing_angle`).
    name: String,
    channel: Arc<RawChannel>,
}

/// A channel being read from DDS for its subscribers.
struct Reading {
    clients: HashSet<ClientId>,
    task: tokio::task::JoinHandle<()>,
}

/// The Foxglove server's listener: subscriptions start and stop DDS readers, client messages go
/// to DDS writers.
pub struct Bridge {
    participant: rustdds::DomainParticipant,
    offered: Vec<Offered>,
    by_channel: HashMap<ChannelId, usize>,
    reading: Mutex<HashMap<ChannelId, Reading>>,
    /// Latest `/clock` in ns since the epoch; 0 before the first.
    clock_ns: Arc<AtomicU64>,
    time_tx: tokio::sync::watch::Sender<u64>,
    rt: tokio::runtime::Handle,
    allow_publish: bool,
    /// Client channels accepted for publishing: (client, its channel id) -> offered index.
    client_channels: Mutex<HashMap<(ClientId, ClientChannelId), usize>>,
    /// One DDS writer per topic clients publish on.
    writers: Mutex<HashMap<usize, Arc<RawWriter>>>,
}

fn policies(q: &Qos) -> QosPolicies {
    (&to_profile(q)).into()
}

/// The QoS the bridge reads `t` with: a live reader's ([`Topic::live_reader_qos`]), as is for
/// transient-local topics and for the ones sent on demand (commands, setpoints: few, and each
/// one matters, including one a client sent through this view just after advertising it), best
/// effort for the streams (a slow browser never holds back the stand's writers).
pub fn reader_qos(t: &Topic) -> Qos {
    let q = t.live_reader_qos();
    match (q.durability, t.rate) {
        (Durability::TransientLocal, _) | (_, Rate::OnDemand) => q,
        (Durability::Volatile, _) => Qos {
            reliability: Reliability::BestEffort,
            ..q
        },
    }
}

/// The schema name a client may use for `t` (`geometry_msgs/msg/Vector3Stamped`, or the ROS 1
/// style `geometry_msgs/Vector3Stamped` some clients send).
fn schema_matches(t: &Topic, schema_name: &str) -> bool {
    schema_name == t.type_name || schema_name == t.type_name.replacen("/msg/", "/", 1)
}

impl Bridge {
    /// Advertise every table topic in `namespace` on `ctx`.
    pub fn new(
        participant: rustdds::DomainParticipant,
        namespace: &str,
        ctx: &Arc<foxglove::Context>,
        allow_publish: bool,
        rt: tokio::runtime::Handle,
        time_tx: tokio::sync::watch::Sender<u64>,
    ) -> Result<Bridge, ViewError> {
        let mut offered = Vec::new();
        let mut by_channel = HashMap::new();
        for t in topics::all() {
            let info = t.type_info();
            let name = t.resolve(namespace);
            let channel = ChannelBuilder::new(name.clone())
                .message_encoding("cdr")
                .schema(Schema::new(
                    t.type_name,
                    "ros2msg",
                    info.definition.as_bytes().to_vec(),
                ))
                .context(ctx)
                .build_raw()
                .map_err(|e| ViewError::Server {
                    host: String::new(),
                    port: 0,
                    reason: format!("channel {name}: {e}"),
                })?;
            by_channel.insert(channel.id(), offered.len());
            offered.push(Offered {
                topic: t,
                name,
                channel,
            });
        }
        Ok(Bridge {
            participant,
            offered,
            by_channel,
            reading: Mutex::new(HashMap::new()),
            clock_ns: Arc::new(AtomicU64::new(0)),
            time_tx,
            rt,
            allow_publish,
            client_channels: Mutex::new(HashMap::new()),
            writers: Mutex::new(HashMap::new()),
        })
    }

    /// Names of the topics whose DDS readers exist now (sorted).
    pub fn reading(&self) -> Vec<String> {
        let r = self.reading.lock().unwrap_or_else(PoisonError::into_inner);
        let mut v: Vec<String> = r
            .keys()
            .filter_map(|id| self.by_channel.get(id))
            .map(|&i| self.offered[i].name.clone())
            .collect();
        v.sort();
        v
    }

    fn clock_index(&self) -> Option<usize> {
        self.offered
            .iter()
            .position(|o| o.topic.name == topics::CLOCK.name)
    }

    /// Read `/clock` for as long as the bridge runs: it sets the log time of every message and the
    /// server's time, and is logged to the `/clock` channel (which never gets a reader of its own).
    pub async fn follow_clock(self: Arc<Self>) {
        let Some(i) = self.clock_index() else { return };
        let o = &self.offered[i];
        let reader = match self.open_reader(i) {
            Ok(r) => r,
            Err(e) => {
                log::error!("flystand view: no reader of {}: {e}", o.name);
                return;
            }
        };
        let stream = reader.stream();
        futures::pin_mut!(stream);
        while let Some(s) = stream.next().await {
            let Ok(s) = s else { continue };
            let Some(ns) = clock_ns(&s.bytes) else {
                continue;
            };
            self.clock_ns.store(ns, Ordering::SeqCst);
            self.time_tx.send_replace(ns);
            o.channel
                .log_with_meta(&s.bytes, PartialMetadata { log_time: Some(ns) });
        }
    }

    fn open_reader(&self, i: usize) -> Result<RawReader, NodeError> {
        let o = &self.offered[i];
        let q = policies(&reader_qos(o.topic));
        let t = raw::topic(
            &self.participant,
            &o.name,
            o.topic.type_info().dds_type_name,
            &q,
        )?;
        RawReader::new(&self.participant, &t, &q)
    }

    fn log_time(clock: &AtomicU64) -> u64 {
        match clock.load(Ordering::SeqCst) {
            0 => std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
                .unwrap_or(0),
            ns => ns,
        }
    }

    fn start_reading(&self, i: usize) -> tokio::task::JoinHandle<()> {
        let reader = self.open_reader(i);
        let channel = self.offered[i].channel.clone();
        let name = self.offered[i].name.clone();
        let clock = self.clock_ns.clone();
        self.rt.spawn(async move {
            let reader = match reader {
                Ok(r) => r,
                Err(e) => {
                    log::error!("flystand view: no reader of {name}: {e}");
                    return;
                }
            };
            let stream = reader.stream();
            futures::pin_mut!(stream);
            while let Some(s) = stream.next().await {
                match s {
                    Ok(s) => channel.log_with_meta(
                        &s.bytes,
                        PartialMetadata {
                            log_time: Some(Self::log_time(&clock)),
                        },
                    ),
                    Err(e) => log::warn!("flystand view: {name}: {e}"),
                }
            }
        })
    }

    /// Stop every reader (at exit).
    pub fn close(&self) {
        let mut r = self.reading.lock().unwrap_or_else(PoisonError::into_inner);
        for (_, reading) in r.drain() {
            reading.task.abort();
        }
    }

    /// Why a client channel may not publish, or the offered index it publishes on.
    fn check_advertise(&self, ch: &ClientChannel) -> Result<usize, String> {
        if !self.allow_publish {
            return Err("flystand view is read-only (start it with --allow-publish)".into());
        }
        let commandable: Vec<&str> = self
            .offered
            .iter()
            .filter(|o| o.topic.operator_may_command())
            .map(|o| o.name.as_str())
            .collect();
        let Some(i) = self
            .offered
            .iter()
            .position(|o| o.name == ch.topic && o.topic.operator_may_command())
        else {
            return Err(format!(
                "{}: clients may publish only on {}",
                ch.topic,
                commandable.join(", ")
            ));
        };
        let t = self.offered[i].topic;
        if ch.encoding != "cdr" {
            return Err(format!(
                "{}: encoding `{}`; this topic takes `cdr`",
                ch.topic, ch.encoding
            ));
        }
        if !schema_matches(t, &ch.schema_name) {
            return Err(format!(
                "{}: schema `{}`; this topic carries {}",
                ch.topic, ch.schema_name, t.type_name
            ));
        }
        Ok(i)
    }

    fn writer(&self, i: usize) -> Result<Arc<RawWriter>, NodeError> {
        let mut w = self.writers.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some(x) = w.get(&i) {
            return Ok(x.clone());
        }
        let o = &self.offered[i];
        let q = policies(&o.topic.qos);
        let t = raw::topic(
            &self.participant,
            &o.name,
            o.topic.type_info().dds_type_name,
            &q,
        )?;
        let x = Arc::new(RawWriter::new(&self.participant, &t, &q)?);
        w.insert(i, x.clone());
        Ok(x)
    }
}

/// `rosgraph_msgs/Clock` CDR (header + `int32 sec`, `uint32 nanosec`) as ns since the epoch.
fn clock_ns(bytes: &[u8]) -> Option<u64> {
    let le = match bytes.get(..2)? {
        [0, 1] => true,
        [0, 0] => false,
        _ => return None,
    };
    let word = |at: usize| -> Option<[u8; 4]> { bytes.get(at..at + 4)?.try_into().ok() };
    let (sec, nsec) = if le {
        (i32::from_le_bytes(word(4)?), u32::from_le_bytes(word(8)?))
    } else {
        (i32::from_be_bytes(word(4)?), u32::from_be_bytes(word(8)?))
    };
    let sec = u64::try_from(sec).ok()?;
    Some(sec * 1_000_000_000 + u64::from(nsec))
}

impl foxglove::websocket::ServerListener for Bridge {
    fn on_subscribe(&self, client: Client, channel: foxglove::websocket::ChannelView) {
        let Some(&i) = self.by_channel.get(&channel.id()) else {
            return;
        };
        if Some(i) == self.clock_index() {
            return; // always read (follow_clock)
        }
        let mut r = self.reading.lock().unwrap_or_else(PoisonError::into_inner);
        let entry = r.entry(channel.id()).or_insert_with(|| {
            log::info!("flystand view: reading {}", self.offered[i].name);
            Reading {
                clients: HashSet::new(),
                task: self.start_reading(i),
            }
        });
        entry.clients.insert(client.id());
    }

    fn on_unsubscribe(&self, client: Client, channel: foxglove::websocket::ChannelView) {
        let mut r = self.reading.lock().unwrap_or_else(PoisonError::into_inner);
        let Some(entry) = r.get_mut(&channel.id()) else {
            return;
        };
        entry.clients.remove(&client.id());
        if entry.clients.is_empty() {
            if let Some(reading) = r.remove(&channel.id()) {
                reading.task.abort();
                log::info!("flystand view: stopped reading {}", channel.topic());
            }
        }
    }

    fn on_client_advertise(&self, client: Client, ch: &ClientChannel) {
        match self.check_advertise(ch) {
            Ok(i) => {
                if let Err(e) = self.writer(i) {
                    client.send_status(Status::new(
                        StatusLevel::Error,
                        format!("{}: no DDS writer: {e}", ch.topic),
                    ));
                    return;
                }
                log::info!(
                    "flystand view: client {} may publish on {}",
                    client.id(),
                    ch.topic
                );
                self.client_channels
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner)
                    .insert((client.id(), ch.id), i);
            }
            Err(why) => {
                log::warn!("flystand view: refused client {}: {why}", client.id());
                client.send_status(Status::new(StatusLevel::Error, why));
            }
        }
    }

    fn on_client_unadvertise(&self, client: Client, ch: &ClientChannel) {
        self.client_channels
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .remove(&(client.id(), ch.id));
    }

    fn on_message_data(&self, client: Client, ch: &ClientChannel, payload: &[u8]) {
        let i = self
            .client_channels
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .get(&(client.id(), ch.id))
            .copied();
        let Some(i) = i else {
            client.send_status(Status::new(
                StatusLevel::Error,
                format!("{}: not accepted for publishing; message dropped", ch.topic),
            ));
            return;
        };
        let o = &self.offered[i];
        if let Err(e) = fly_msgs::dynamic::decode_info(o.topic.type_info(), payload) {
            client.send_status(Status::new(
                StatusLevel::Error,
                format!(
                    "{}: not a {} in CDR ({e}); message dropped",
                    o.name, o.topic.type_name
                ),
            ));
            return;
        }
        let sent = self.writer(i).and_then(|w| w.write(payload.to_vec()));
        if let Err(e) = sent {
            client.send_status(Status::new(
                StatusLevel::Error,
                format!("{}: not sent: {e}", o.name),
            ));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clock_cdr_is_read_in_both_byte_orders() {
        let le = [0, 1, 0, 0, 5, 0, 0, 0, 7, 0, 0, 0];
        assert_eq!(clock_ns(&le), Some(5_000_000_007));
        let be = [0, 0, 0, 0, 0, 0, 0, 5, 0, 0, 0, 7];
        assert_eq!(clock_ns(&be), Some(5_000_000_007));
        assert_eq!(clock_ns(&[0, 1, 0, 0, 5]), None, "too short");
        assert_eq!(
            clock_ns(&[0, 1, 0, 0, 255, 255, 255, 255, 0, 0, 0, 0]),
            None
        );
    }

    #[test]
    fn streams_are_read_best_effort_latched_and_on_demand_ones_as_the_table_says() {
        assert_eq!(
            reader_qos(&topics::WING_ANGLE).reliability,
            Reliability::BestEffort
        );
        assert_eq!(
            reader_qos(&topics::TORQUE_SETPOINT),
            topics::TORQUE_SETPOINT.qos
        );
        assert_eq!(reader_qos(&topics::TF_STATIC), topics::TF_STATIC.qos);
        assert_eq!(
            reader_qos(&topics::ROBOT_DESCRIPTION),
            topics::ROBOT_DESCRIPTION.qos
        );
    }

    #[test]
    fn schema_names_with_or_without_msg() {
        assert!(schema_matches(
            &topics::TORQUE_SETPOINT,
            "geometry_msgs/msg/Vector3Stamped"
        ));
        assert!(schema_matches(
            &topics::TORQUE_SETPOINT,
            "geometry_msgs/Vector3Stamped"
        ));
        assert!(!schema_matches(
            &topics::TORQUE_SETPOINT,
            "std_msgs/msg/Empty"
        ));
    }
}
