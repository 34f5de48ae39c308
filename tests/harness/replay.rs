//! Replaying a lockstep golden bag over DDS: a player that stands in for fly_drive and the
//! experiment in the lockstep protocol (docs/stand-time.md), and the exact comparison of the
//! re-recorded outputs with the golden ones (the in-process replay's
//! [`flystand::replay::compare_topic`]: message `i` with message `i`, bit for bit).
//!
//! The player publishes the golden's `drive/samples` and `drive/state` as the node `fly_drive`
//! and its `torque_sensor/tare`, `torque_setpoint` and `actuator_setpoint` as the node
//! `experiment`, each with its `stand/progress` (a block's last sample; the experiment: just
//! before its next message), so every node takes them in stamp order as in the recording. Like
//! the drive it plays a block only when every follower's progress plus its allowance reaches the
//! block's end (the drive's gate); like the experiment it holds the stand where the recording
//! held it (a tare: until the sensor took it; a controller restart: until the old controller
//! answered its last stroke).

use std::path::Path;
use std::time::Duration;

use fly_msgs::fly::{ActuatorSamples, DriveCommand, DriveState, StrokeEstimate};
use fly_msgs::geometry_msgs::Vector3Stamped;
use fly_msgs::std_msgs::Empty;
use fly_msgs::{stand_time, topics};
use fly_node::lockstep::{Link, Progress};
use fly_node::topic::Pub;
use fly_node::{FlyNode, NodeBuilder};
use flystand::replay::{compare_topic, Recording, Replayed, TopicCheck};

use super::wait_until;

/// How long the player waits for a node to reach a stand time.
const PATIENCE: Duration = Duration::from_secs(60);

/// Compares `topics` (node, resolved topic, type) of the replayed bag with the golden's.
pub fn compare(
    golden: &Path,
    replayed: &Path,
    topics: &[(&str, &str, &str)],
) -> Result<Vec<TopicCheck>, String> {
    let g = Recording::open(golden).map_err(|e| format!("{}: {e}", golden.display()))?;
    let r = Recording::open(replayed).map_err(|e| format!("{}: {e}", replayed.display()))?;
    Ok(topics
        .iter()
        .map(|(node, topic, type_name)| {
            let out: Vec<Replayed> = r
                .topic(topic)
                .map(|m| Replayed {
                    stamp_ns: flystand::replay::stamp_ns(&m.type_name, &m.data).unwrap_or(0),
                    data: m.data.clone(),
                })
                .collect();
            compare_topic(&g, node, topic, type_name, &out)
        })
        .collect())
}

/// One check as a line (topic, counts, first difference).
pub fn line(c: &TopicCheck) -> String {
    let mut s = format!(
        "{}: golden {}, replayed {}, compared {}, identical {}, after {}",
        c.topic, c.recorded, c.replayed, c.compared, c.identical, c.after
    );
    if let Some(d) = &c.first {
        s += &format!(
            "; first difference: message #{} stamped {:.9} s, field {}: golden {} replayed {}",
            d.index,
            d.stand_s(),
            d.field,
            d.recorded,
            d.replayed
        );
    }
    if c.dropped > 0 {
        s += &format!("; the golden recorder lost {}", c.dropped);
    }
    s
}

/// What the player plays, from the golden bag: by stamp, as the nodes take them.
pub enum Played {
    Samples(ActuatorSamples),
    State(DriveState),
    Tare,
    Setpoint(Vector3Stamped),
    Actuator(DriveCommand),
}

/// The golden's inputs of the replayed nodes with their stamps [wire ns], in stamp order.
pub fn played(golden: &Recording, ns: &str) -> Result<Vec<(i64, Played)>, String> {
    let names: Vec<String> = [
        &topics::DRIVE_SAMPLES,
        &topics::DRIVE_STATE,
        &topics::TORQUE_SENSOR_TARE,
        &topics::TORQUE_SETPOINT,
        &topics::ACTUATOR_SETPOINT,
    ]
    .iter()
    .map(|t| t.resolve(ns))
    .collect();
    golden
        .inputs(&names)
        .into_iter()
        .map(|i| {
            let p = match i.input {
                0 => Played::Samples(i.decode().map_err(|e| e.to_string())?),
                1 => Played::State(i.decode().map_err(|e| e.to_string())?),
                2 => Played::Tare,
                3 => Played::Setpoint(i.decode().map_err(|e| e.to_string())?),
                _ => Played::Actuator(i.decode().map_err(|e| e.to_string())?),
            };
            Ok((i.stamp_ns, p))
        })
        .collect()
}

/// The stamps of the golden's strokes [wire ns].
pub fn stroke_stamps(golden: &Recording, ns: &str) -> Result<Vec<i64>, String> {
    Ok(golden
        .inputs_of::<StrokeEstimate>(&topics::STROKE.resolve(ns))
        .map_err(|e| e.to_string())?
        .into_iter()
        .map(|(_, s)| s.header.stamp.to_nanos())
        .collect())
}

/// The player: two in-process lockstep nodes, `fly_drive` and `experiment`.
pub struct Player {
    pub rt: tokio::runtime::Runtime,
    drive: FlyNode,
    exp: FlyNode,
    drive_link: Link,
    exp_link: Link,
    samples: Pub<ActuatorSamples>,
    state: Pub<DriveState>,
    tare: Pub<Empty>,
    setpoint: Pub<Vector3Stamped>,
    actuator: Pub<DriveCommand>,
    drive_progress: Progress,
    exp_progress: Progress,
    tares: u64,
    /// The last setpoints played (sent again to a restarted controller).
    last_setpoint: Option<Vector3Stamped>,
    last_actuator: Option<DriveCommand>,
}

fn last(p: &mut Progress, topic: &str, stamp_ns: i64) {
    if let Some(e) = p.last_stamps.iter_mut().find(|(t, _)| t == topic) {
        e.1 = stamp_ns;
    }
}

impl Player {
    /// The two nodes in `domain`, namespace `ns`, announcing themselves just before the stand's
    /// first sample.
    pub fn new(domain: u16, ns: &str) -> Player {
        super::assert_private_netns();
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .expect("tokio runtime");
        let node = |name: &str| {
            rt.block_on(async {
                NodeBuilder::new(name)
                    .args(["--ros-args", "-r", &format!("__ns:={ns}")])
                    .env([("ROS_DOMAIN_ID", domain.to_string())])
                    .build()
                    .unwrap_or_else(|e| panic!("player node {name}: {e}"))
            })
        };
        let (mut drive, mut exp) = (node("fly_drive"), node("experiment"));
        let _guard = rt.enter();
        let samples = drive.publisher(&topics::DRIVE_SAMPLES).expect("publisher");
        let state = drive.publisher(&topics::DRIVE_STATE).expect("publisher");
        let tare = exp
            .publisher(&topics::TORQUE_SENSOR_TARE)
            .expect("publisher");
        let setpoint = exp.publisher(&topics::TORQUE_SETPOINT).expect("publisher");
        let actuator = exp
            .publisher(&topics::ACTUATOR_SETPOINT)
            .expect("publisher");
        let drive_link = Link::new(&mut drive).expect("stand/progress");
        let exp_link = Link::new(&mut exp).expect("stand/progress");
        let before = stand_time::EPOCH_NS - 1;
        let drive_progress = Progress {
            stamp_ns: before,
            last_stamps: vec![
                (samples.topic().to_string(), 0),
                (state.topic().to_string(), 0),
            ],
            ..Progress::default()
        };
        let exp_progress = Progress {
            stamp_ns: before,
            last_stamps: vec![
                (setpoint.topic().to_string(), 0),
                (actuator.topic().to_string(), 0),
            ],
            ..Progress::default()
        };
        drop(_guard);
        let mut p = Player {
            rt,
            drive,
            exp,
            drive_link,
            exp_link,
            samples,
            state,
            tare,
            setpoint,
            actuator,
            drive_progress,
            exp_progress,
            tares: 0,
            last_setpoint: None,
            last_actuator: None,
        };
        p.publish_progress();
        p
    }

    fn publish_progress(&mut self) {
        self.drive_link
            .publish(self.drive_progress.clone())
            .expect("fly_drive progress");
        self.exp_link
            .publish(self.exp_progress.clone())
            .expect("experiment progress");
    }

    /// The latest progress of `node` (confirmed or not).
    pub fn progress_of(&mut self, node: &str) -> Option<Progress> {
        self.drive_link.drain();
        self.drive_link.tracker.latest(node).cloned()
    }

    /// Waits until `node` announced a progress at or past `stamp_ns`.
    pub fn wait_for(&mut self, node: &str, stamp_ns: i64, what: &str) {
        // A node that has taken nothing yet is just before the stand's first sample.
        let at = |p: &Progress| p.stamp_ns.max(stand_time::EPOCH_NS - 1);
        wait_until(PATIENCE, what, || {
            self.progress_of(node).is_some_and(|p| at(&p) >= stamp_ns)
        })
        .unwrap_or_else(|e| panic!("{e}: {node} is at {:?}", self.progress_of(node)));
    }

    /// Waits until every one of `nodes` has announced itself.
    pub fn wait_announced(&mut self, nodes: &[&str]) {
        wait_until(PATIENCE, "the nodes' progress", || {
            nodes.iter().all(|n| self.progress_of(n).is_some())
        })
        .unwrap_or_else(|e| {
            let missing: Vec<&&str> = nodes
                .iter()
                .filter(|n| self.drive_link.tracker.latest(n).is_none())
                .collect();
            panic!("{e}: no stand/progress from {missing:?}")
        });
    }

    /// The experiment's progress: every message it will send is stamped after `stamp_ns`.
    pub fn experiment_at(&mut self, stamp_ns: i64) {
        self.exp_progress.stamp_ns = self.exp_progress.stamp_ns.max(stamp_ns);
        self.publish_progress();
    }

    /// Plays one message as its node; a block first waits until every follower's progress plus
    /// its allowance (node, ns) reaches the block's end. A tare waits until the torque sensor
    /// took it.
    pub fn play(&mut self, stamp_ns: i64, m: &Played, followers: &[(&str, i64)]) {
        match m {
            Played::Samples(b) => {
                let end = stand_time::of_sample(
                    b.first_index + b.delta1_m.len() as u64,
                    b.sample_rate_hz,
                )
                .to_nanos();
                for (f, allowance) in followers {
                    self.wait_for(f, end - allowance, "the nodes to follow the drive");
                }
                self.samples
                    .publish(b.clone())
                    .expect("publish drive/samples");
                let n = b.delta1_m.len() as u64;
                let topic = self.samples.topic().to_string();
                last(&mut self.drive_progress, &topic, stamp_ns);
                self.drive_progress.stamp_ns =
                    stand_time::of_sample(b.first_index + n.max(1) - 1, b.sample_rate_hz)
                        .to_nanos();
            }
            Played::State(s) => {
                self.state.publish(s.clone()).expect("publish drive/state");
                let topic = self.state.topic().to_string();
                last(&mut self.drive_progress, &topic, stamp_ns);
            }
            Played::Tare => {
                self.tare.publish(Empty::default()).expect("publish tare");
                self.tares += 1;
                let n = self.tares;
                wait_until(PATIENCE, "the torque sensor to take the tare", || {
                    self.progress_of("fly_torque_sensor")
                        .is_some_and(|p| p.injected >= n)
                })
                .unwrap_or_else(|e| panic!("{e}"));
            }
            Played::Setpoint(v) => {
                self.setpoint
                    .publish(v.clone())
                    .expect("publish torque_setpoint");
                let topic = self.setpoint.topic().to_string();
                last(&mut self.exp_progress, &topic, stamp_ns);
            }
            Played::Actuator(c) => {
                self.actuator
                    .publish(c.clone())
                    .expect("publish actuator_setpoint");
                self.last_actuator = Some(c.clone());
                let topic = self.actuator.topic().to_string();
                last(&mut self.exp_progress, &topic, stamp_ns);
            }
        }
        self.publish_progress();
    }

    /// As the experiment runner does for a controller that never received them: the last
    /// setpoints go out again, identical (same stamps and values), so a restarted controller
    /// can trust the experiment's progress, which names them.
    pub fn resend_setpoints(&mut self) {
        if let Some(c) = self.last_actuator.clone() {
            self.actuator.publish(c).expect("publish actuator_setpoint");
        }
        if let Some(v) = self.last_setpoint.clone() {
            self.setpoint.publish(v).expect("publish torque_setpoint");
        }
    }

    /// Both nodes have published everything: progress far past the bag.
    pub fn finish(&mut self, end_ns: i64) {
        self.drive_progress.stamp_ns = end_ns;
        self.exp_progress.stamp_ns = end_ns;
        self.publish_progress();
    }

    /// Readers matched with the player's writer of `topic` (resolved name).
    pub fn subscribers(&mut self, topic: &str) -> usize {
        let drive = [self.samples.topic(), self.state.topic()].contains(&topic);
        let node = if drive {
            &mut self.drive
        } else {
            &mut self.exp
        };
        node.ros_node().subscription_count(topic)
    }
}
