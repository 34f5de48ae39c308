//! The flystand topic table: the single source of truth for names, types, QoS, rates, endpoints
//! and units (README.md prints it, section "Topics"). Pure data; the nodes turn [`Qos`] into DDS QoS.
//!
//! Names without a leading `/` are relative: they resolve in the node's namespace (default
//! [`DEFAULT_NAMESPACE`]), so `__ns:=/fly2` moves them. Names with `/` are absolute.

use std::fmt::Write as _;

/// Namespace the nodes run in unless told otherwise.
pub const DEFAULT_NAMESPACE: &str = "/fly";

/// DDS reliability.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Reliability {
    /// Resent until acknowledged (matches reliable and best-effort readers).
    Reliable,
    /// Sent once (never matches a reliable reader).
    BestEffort,
}

/// DDS durability.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Durability {
    /// Only samples written after a reader joins.
    Volatile,
    /// Late joiners get the history the writer keeps.
    TransientLocal,
}

/// DDS history.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum History {
    /// Keep the last `depth` samples.
    KeepLast(u32),
    /// Keep everything (not used by flystand: it can block a publisher).
    KeepAll,
    /// Not known: what a ROS 2 tool sees of a remote endpoint (discovery carries no history).
    Unknown,
}

/// DDS liveliness kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Liveliness {
    /// Asserted by the DDS implementation.
    Automatic,
    /// Asserted by the application per participant.
    ManualByTopic,
}

/// A QoS profile as ROS 2 defines it (the policies rosbag2 records).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Qos {
    /// History and depth.
    pub history: History,
    /// Reliability.
    pub reliability: Reliability,
    /// Durability.
    pub durability: Durability,
    /// Deadline in ns; `None` = infinite (the ROS 2 default).
    pub deadline_ns: Option<u64>,
    /// Lifespan in ns; `None` = infinite.
    pub lifespan_ns: Option<u64>,
    /// Liveliness kind.
    pub liveliness: Liveliness,
    /// Liveliness lease in ns; `None` = infinite.
    pub liveliness_lease_ns: Option<u64>,
}

/// `RMW_DURATION_INFINITE` as rosbag2 writes it: `{sec: 9223372036, nsec: 854775807}`.
const INFINITE: (u64, u64) = (9_223_372_036, 854_775_807);

impl Qos {
    /// Reliable, volatile, keep-last `depth` (what `ros2 topic echo` matches by default).
    pub const fn reliable(depth: u32) -> Qos {
        Qos {
            history: History::KeepLast(depth),
            reliability: Reliability::Reliable,
            durability: Durability::Volatile,
            deadline_ns: None,
            lifespan_ns: None,
            liveliness: Liveliness::Automatic,
            liveliness_lease_ns: None,
        }
    }

    /// Reliable, transient-local, keep-last `depth` (late joiners get the last `depth`).
    pub const fn latched(depth: u32) -> Qos {
        Qos {
            durability: Durability::TransientLocal,
            ..Qos::reliable(depth)
        }
    }

    /// ROS 2's clock profile (`rclcpp::ClockQoS`): best effort, volatile, keep-last 1.
    pub const fn clock() -> Qos {
        Qos {
            reliability: Reliability::BestEffort,
            ..Qos::reliable(1)
        }
    }

    /// ROS 2's rosout profile (`rcl_qos_profile_rosout_default`, Jazzy): reliable,
    /// transient-local, keep-last 1000, lifespan 10 s.
    pub const fn rosout() -> Qos {
        Qos {
            lifespan_ns: Some(10_000_000_000),
            ..Qos::latched(1000)
        }
    }

    /// History depth (0 for keep-all or unknown).
    pub fn depth(&self) -> u32 {
        match self.history {
            History::KeepLast(d) => d,
            History::KeepAll | History::Unknown => 0,
        }
    }

    /// This profile as a ROS 2 tool sees it through discovery (history unknown, depth 0):
    /// what `ros2 bag record` writes as the offered QoS of a remote publisher.
    pub fn as_discovered(&self) -> Qos {
        Qos {
            history: History::Unknown,
            ..*self
        }
    }

    /// Short text for tables: `reliable, volatile, keep-last 20`.
    pub fn summary(&self) -> String {
        let r = match self.reliability {
            Reliability::Reliable => "reliable",
            Reliability::BestEffort => "best-effort",
        };
        let d = match self.durability {
            Durability::Volatile => "volatile",
            Durability::TransientLocal => "transient-local",
        };
        let h = match self.history {
            History::KeepLast(n) => format!("keep-last {n}"),
            History::KeepAll => "keep-all".into(),
            History::Unknown => "history unknown".into(),
        };
        let mut s = format!("{r}, {d}, {h}");
        if let Some(ns) = self.lifespan_ns {
            let _ = write!(s, ", lifespan {} s", ns as f64 * 1e-9);
        }
        s
    }

    fn yaml_item(&self, out: &mut String) {
        let history = match self.history {
            History::KeepLast(_) => "keep_last",
            History::KeepAll => "keep_all",
            History::Unknown => "unknown",
        };
        let reliability = match self.reliability {
            Reliability::Reliable => "reliable",
            Reliability::BestEffort => "best_effort",
        };
        let durability = match self.durability {
            Durability::Volatile => "volatile",
            Durability::TransientLocal => "transient_local",
        };
        let liveliness = match self.liveliness {
            Liveliness::Automatic => "automatic",
            Liveliness::ManualByTopic => "manual_by_topic",
        };
        let dur = |ns: Option<u64>| match ns {
            None => INFINITE,
            Some(ns) => (ns / 1_000_000_000, ns % 1_000_000_000),
        };
        let (dl_s, dl_n) = dur(self.deadline_ns);
        let (ls_s, ls_n) = dur(self.lifespan_ns);
        let (ll_s, ll_n) = dur(self.liveliness_lease_ns);
        let _ = write!(
            out,
            "- history: {history}\n  depth: {}\n  reliability: {reliability}\n  \
             durability: {durability}\n  deadline:\n    sec: {dl_s}\n    nsec: {dl_n}\n  \
             lifespan:\n    sec: {ls_s}\n    nsec: {ls_n}\n  liveliness: {liveliness}\n  \
             liveliness_lease_duration:\n    sec: {ll_s}\n    nsec: {ll_n}\n  \
             avoid_ros_namespace_conventions: false",
            self.depth()
        );
    }
}

/// The `offered_qos_profiles` text exactly as rosbag2 (Jazzy, metadata version 9) writes it in
/// an MCAP channel's metadata: yaml-cpp's `YAML::Dump` of the list, block style, no final
/// newline. For metadata.yaml the same list is nested under `offered_qos_profiles:`.
pub fn offered_qos_profiles_yaml(profiles: &[Qos]) -> String {
    let mut out = String::new();
    for (i, q) in profiles.iter().enumerate() {
        if i > 0 {
            out.push('\n');
        }
        q.yaml_item(&mut out);
    }
    if profiles.is_empty() {
        out.push_str("[]");
    }
    out
}

/// How often a topic is published.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rate {
    /// A fixed nominal rate.
    Hz(f64),
    /// Once per stroke cycle (the flapping frequency, about 80 Hz nominal).
    PerStroke,
    /// When someone sends one.
    OnDemand,
    /// When a node logs.
    OnLog,
}

impl Rate {
    /// Nominal messages per second, where there is one.
    pub fn nominal_hz(&self) -> Option<f64> {
        match self {
            Rate::Hz(f) => Some(*f),
            Rate::PerStroke | Rate::OnDemand | Rate::OnLog => None,
        }
    }
}

/// One row of the topic table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Topic {
    /// Name, relative (`wing_angle`) or absolute (`/clock`).
    pub name: &'static str,
    /// ROS 2 type name, `sensor_msgs/msg/JointState`.
    pub type_name: &'static str,
    /// QoS of the publishers (subscribers use the same).
    pub qos: Qos,
    /// Nominal publication rate.
    pub rate: Rate,
    /// Rate as written in the README, `100 Hz, blocks of 100 samples (10 kHz)`.
    pub rate_text: &'static str,
    /// Who publishes.
    pub publishers: &'static [&'static str],
    /// Who subscribes.
    pub subscribers: &'static [&'static str],
    /// Units of the payload.
    pub units: &'static str,
    /// One line on what the topic is for.
    pub purpose: &'static str,
}

impl Topic {
    /// Whether the name is absolute (does not move with the namespace).
    pub fn is_absolute(&self) -> bool {
        self.name.starts_with('/')
    }

    /// Fully qualified name in `namespace` (`/fly` -> `/fly/wing_angle`; `/clock` stays).
    pub fn resolve(&self, namespace: &str) -> String {
        resolve_name(self.name, namespace)
    }

    /// DDS topic name in `namespace`: `rt/fly/wing_angle`.
    pub fn dds_name(&self, namespace: &str) -> String {
        format!("rt{}", self.resolve(namespace))
    }

    /// Whether an operator may publish on this topic (a setpoint, a tare, a drive command): the
    /// topics `flystand topic pub` and `flystand view --allow-publish` are meant for.
    pub fn operator_may_command(&self) -> bool {
        self.publishers.contains(&OPERATOR)
    }

    /// The QoS a live reader asks for (a tool, `flystand view`): the table's, but best-effort
    /// volatile for the topics that are transient-local only so that a lockstep reader matched
    /// late gets what it missed ([`LATE_MATCH_LINKS`]), as `ros2 topic hz` reads streams: a
    /// live reader wants the stream from now on, and rustdds gives a reliable reader a
    /// transient-local writer's last `depth` messages whatever durability it asks for.
    pub fn live_reader_qos(&self) -> Qos {
        if LATE_MATCH_LINKS.iter().any(|t| t.name == self.name) {
            Qos {
                durability: Durability::Volatile,
                reliability: Reliability::BestEffort,
                ..self.qos
            }
        } else {
            self.qos
        }
    }

    /// Whether messages of type `T` go on this topic.
    pub fn carries<T: crate::RosMessage>(&self) -> bool {
        self.type_name == T::TYPE_NAME
    }

    /// The registry entry of the topic's type.
    pub fn type_info(&self) -> &'static crate::TypeInfo {
        // A test checks every topic's type is registered.
        crate::lookup(self.type_name)
            .unwrap_or_else(|| panic!("topic {} has unregistered type", self.name))
    }
}

/// Resolves `name` in `namespace` the ROS 2 way (no `~` or substitutions).
pub fn resolve_name(name: &str, namespace: &str) -> String {
    if name.starts_with('/') {
        return name.to_string();
    }
    let ns = namespace.trim_end_matches('/');
    if ns.is_empty() {
        format!("/{name}")
    } else if ns.starts_with('/') {
        format!("{ns}/{name}")
    } else {
        format!("/{ns}/{name}")
    }
}

const OPERATOR: &str = "operator";
const EXPERIMENT: &str = "experiment";

/// `drive/command`: commands to the actuator drive. Published transient-local (a recorder
/// matched after the first commands still records them); the drive subscribes with
/// [`DRIVE_COMMAND_DRIVE_QOS`], volatile: a restarted drive never applies a stale command.
pub const DRIVE_COMMAND: Topic = Topic {
    name: "drive/command",
    type_name: "fly_msgs/msg/DriveCommand",
    qos: Qos::latched(20),
    rate: Rate::Hz(100.0),
    rate_text: "100 Hz (controller)",
    publishers: &["fly_controller", OPERATOR],
    subscribers: &["fly_drive"],
    units: "Hz, m",
    purpose: "Actuator drive command: power frequency, amplitude, offset and control actuator displacements.",
};

/// The drive's own subscription to [`DRIVE_COMMAND`]: volatile, so it is never given the
/// commands published before it (re)started.
pub const DRIVE_COMMAND_DRIVE_QOS: Qos = Qos::reliable(20);

/// `actuator_setpoint`: open-loop actuator inputs for the controller to forward.
pub const ACTUATOR_SETPOINT: Topic = Topic {
    name: "actuator_setpoint",
    type_name: "fly_msgs/msg/DriveCommand",
    qos: Qos::reliable(20),
    rate: Rate::OnDemand,
    rate_text: "on demand",
    publishers: &[EXPERIMENT, OPERATOR],
    subscribers: &["fly_controller (open loop)"],
    units: "Hz, m",
    purpose:
        "Open-loop actuator inputs, forwarded to the drive by the controller in open-loop mode.",
};

/// `drive/samples`: blocks of actuator samples at the drive rate.
pub const DRIVE_SAMPLES: Topic = Topic {
    name: "drive/samples",
    type_name: "fly_msgs/msg/ActuatorSamples",
    qos: Qos::reliable(200),
    rate: Rate::Hz(100.0),
    rate_text: "100 Hz, blocks of 100 samples (10 kHz)",
    publishers: &["fly_drive"],
    subscribers: &["fly_plant", "fly_estimator"],
    units: "m",
    purpose: "Actuator displacement samples the plant integrates (gapless, indexed).",
};

/// `drive/state`: state of the drive.
pub const DRIVE_STATE: Topic = Topic {
    name: "drive/state",
    type_name: "fly_msgs/msg/DriveState",
    qos: Qos::reliable(10),
    rate: Rate::Hz(20.0),
    rate_text: "20 Hz",
    publishers: &["fly_drive"],
    subscribers: &["fly_controller", EXPERIMENT],
    units: "Hz, m, s",
    purpose: "Drive state: present and target values, limits, watchdog, counters.",
};

/// `wing_angle`: wing stroke and rotation angles.
pub const WING_ANGLE: Topic = Topic {
    name: "wing_angle",
    type_name: "sensor_msgs/msg/JointState",
    qos: Qos::latched(200),
    rate: Rate::Hz(2000.0),
    rate_text: "2 kHz",
    publishers: &["fly_plant"],
    subscribers: &["fly_estimator", "fly_state_publisher", "users"],
    units: "rad, rad/s",
    purpose: "Wing angles: joints left_stroke, right_stroke, left_rotation, right_rotation.",
};

/// `wing_forces`: per-wing aerodynamic forces.
pub const WING_FORCES: Topic = Topic {
    name: "wing_forces",
    type_name: "fly_msgs/msg/WingForces",
    qos: Qos::latched(200),
    rate: Rate::Hz(2000.0),
    rate_text: "2 kHz",
    publishers: &["fly_plant"],
    subscribers: &["fly_torque_sensor"],
    units: "N, N m, m",
    purpose: "Per-wing quasi-steady aerodynamic forces (eqs. 12-16) and the ideal body wrench.",
};

/// `body_torque`: the torque sensor reading.
pub const BODY_TORQUE: Topic = Topic {
    name: "body_torque",
    type_name: "geometry_msgs/msg/WrenchStamped",
    qos: Qos::latched(200),
    rate: Rate::Hz(1000.0),
    rate_text: "1 kHz",
    publishers: &["fly_torque_sensor"],
    subscribers: &["fly_estimator"],
    units: "N m, N",
    purpose: "Measured body wrench, frame `body`: torque.z yaw, torque.y pitch, force.x lift.",
};

/// `torque_sensor/status`: torque sensor status.
pub const TORQUE_SENSOR_STATUS: Topic = Topic {
    name: "torque_sensor/status",
    type_name: "fly_msgs/msg/TorqueSensorStatus",
    qos: Qos::latched(10),
    rate: Rate::Hz(10.0),
    rate_text: "10 Hz",
    publishers: &["fly_torque_sensor"],
    subscribers: &[EXPERIMENT],
    units: "N m, N",
    purpose: "Torque sensor saturation flags, tare offsets and counters.",
};

/// `torque_sensor/tare`: zero the torque sensor.
pub const TORQUE_SENSOR_TARE: Topic = Topic {
    name: "torque_sensor/tare",
    type_name: "std_msgs/msg/Empty",
    qos: Qos::reliable(10),
    rate: Rate::OnDemand,
    rate_text: "on demand",
    publishers: &[OPERATOR, EXPERIMENT],
    subscribers: &["fly_torque_sensor"],
    units: "-",
    purpose: "Tare request: the sensor takes its present reading as zero.",
};

/// `stroke`: per-stroke estimates.
pub const STROKE: Topic = Topic {
    name: "stroke",
    type_name: "fly_msgs/msg/StrokeEstimate",
    qos: Qos::latched(100),
    rate: Rate::PerStroke,
    rate_text: "once per stroke (~80 Hz)",
    publishers: &["fly_estimator"],
    subscribers: &["fly_controller", EXPERIMENT],
    units: "rad, Hz, N, N m",
    purpose: "Per-stroke estimate: stroke amplitudes, frequency, cycle-averaged lift and torques, and the drive command the stroke ran under.",
};

/// `torque_setpoint`: body torque setpoint.
pub const TORQUE_SETPOINT: Topic = Topic {
    name: "torque_setpoint",
    type_name: "geometry_msgs/msg/Vector3Stamped",
    qos: Qos::reliable(20),
    rate: Rate::OnDemand,
    rate_text: "on demand",
    publishers: &[OPERATOR, EXPERIMENT],
    subscribers: &["fly_controller"],
    units: "N m (y pitch, z yaw)",
    purpose: "Body torque setpoint for the closed-loop controller, frame `body`.",
};

/// `controller/status`: controller status.
pub const CONTROLLER_STATUS: Topic = Topic {
    name: "controller/status",
    type_name: "fly_msgs/msg/ControllerStatus",
    qos: Qos::latched(20),
    rate: Rate::PerStroke,
    rate_text: "once per stroke",
    publishers: &["fly_controller"],
    subscribers: &[EXPERIMENT],
    units: "N m, m",
    purpose: "Controller mode, setpoint vs. measurement, feedforward/feedback split, integrators, step hold.",
};

/// `experiment/event`: experiment marks.
pub const EXPERIMENT_EVENT: Topic = Topic {
    name: "experiment/event",
    type_name: "fly_msgs/msg/ExperimentEvent",
    qos: Qos::latched(100),
    rate: Rate::OnDemand,
    rate_text: "on demand",
    publishers: &["flystand experiment"],
    subscribers: &["recorder"],
    units: "Hz, m, N m",
    purpose: "Experiment plan marks: plan and point start, settled, end, abort.",
};

/// `stand/progress`: lockstep progress of every node in stand time (docs/stand-time.md).
pub const STAND_PROGRESS: Topic = Topic {
    name: "stand/progress",
    type_name: "fly_msgs/msg/StandProgress",
    // Transient-local: a node that joins (or restarts) learns every live node's last progress.
    qos: Qos::latched(1),
    rate: Rate::Hz(100.0),
    rate_text: "per drive block, per node (lockstep)",
    publishers: &["every lockstep node", EXPERIMENT],
    subscribers: &["every lockstep node", EXPERIMENT],
    units: "s",
    purpose: "Lockstep: how far in stand time each node has taken its inputs and published its outputs; fly_drive generates no sample past what they allow.",
};

/// `/tf`: the wing joints' transforms (tf2's broadcaster QoS: reliable, volatile, depth 100).
pub const TF: Topic = Topic {
    name: "/tf",
    type_name: "tf2_msgs/msg/TFMessage",
    qos: Qos::latched(100),
    rate: Rate::Hz(500.0),
    rate_text: "tf_rate_hz of stand time (500 Hz)",
    publishers: &["fly_state_publisher"],
    subscribers: &["users (RViz, Foxglove)"],
    units: "m",
    purpose: "Wing joint transforms from wing_angle (body -> *_wing_stroke -> *_wing), as robot_state_publisher publishes them.",
};

/// `/tf_static`: the fixed joints' transforms (tf2's static broadcaster QoS).
pub const TF_STATIC: Topic = Topic {
    name: "/tf_static",
    type_name: "tf2_msgs/msg/TFMessage",
    qos: Qos::latched(1),
    rate: Rate::OnDemand,
    rate_text: "once at start",
    publishers: &["fly_state_publisher"],
    subscribers: &["users (RViz, Foxglove)"],
    units: "m",
    purpose: "Fixed transforms of the URDF (stand -> body: the tether).",
};

/// `/robot_description`: the URDF (transient local, as robot_state_publisher).
pub const ROBOT_DESCRIPTION: Topic = Topic {
    name: "/robot_description",
    type_name: "std_msgs/msg/String",
    qos: Qos::latched(1),
    rate: Rate::OnDemand,
    rate_text: "once at start",
    publishers: &["fly_state_publisher"],
    subscribers: &["users (RViz, Foxglove)"],
    units: "-",
    purpose: "The fly's URDF (config/urdf/fly.urdf): links, joints and visuals of the 3D view.",
};

/// `/clock`: simulated stand time.
pub const CLOCK: Topic = Topic {
    name: "/clock",
    type_name: "rosgraph_msgs/msg/Clock",
    qos: Qos::clock(),
    rate: Rate::Hz(100.0),
    rate_text: "100 Hz",
    publishers: &["fly_drive"],
    subscribers: &["all nodes with use_sim_time"],
    units: "s",
    purpose: "Stand time for nodes with use_sim_time (ROS 2 clock QoS).",
};

/// `/diagnostics`: node health.
pub const DIAGNOSTICS: Topic = Topic {
    name: "/diagnostics",
    type_name: "diagnostic_msgs/msg/DiagnosticArray",
    qos: Qos::reliable(10),
    rate: Rate::Hz(1.0),
    rate_text: "1 Hz",
    publishers: &["every node"],
    subscribers: &["users"],
    units: "-",
    purpose: "Node health: rates, rejected messages, watchdog, saturation.",
};

/// `/rosout`: logs.
pub const ROSOUT: Topic = Topic {
    name: "/rosout",
    type_name: "rcl_interfaces/msg/Log",
    qos: Qos::rosout(),
    rate: Rate::OnLog,
    rate_text: "on log",
    publishers: &["every node (ros2-client)"],
    subscribers: &["users"],
    units: "-",
    purpose: "Log messages (ROS 2 rosout QoS).",
};

/// The topics transient-local only so that a lockstep reader matched late (a secured stand
/// matches endpoints seconds after start) gets what it missed: the lockstep's data links and the
/// other outputs the recorder holds the stand for (docs/stand-time.md). Late joiners that want
/// history (`stroke`, `stand/progress`, `/tf_static`, ...) are not among them; nor is
/// `drive/samples`: the drive holds block 0 until its readers have matched, and a restarted
/// plant must resume at the drive's present block, not replay the last 200.
pub const LATE_MATCH_LINKS: [&Topic; 7] = [
    &DRIVE_COMMAND,
    &WING_ANGLE,
    &WING_FORCES,
    &BODY_TORQUE,
    &TORQUE_SENSOR_STATUS,
    &CONTROLLER_STATUS,
    &TF,
];

/// Every topic, in table order.
pub const ALL: [&Topic; 20] = [
    &DRIVE_COMMAND,
    &ACTUATOR_SETPOINT,
    &DRIVE_SAMPLES,
    &DRIVE_STATE,
    &WING_ANGLE,
    &WING_FORCES,
    &BODY_TORQUE,
    &TORQUE_SENSOR_STATUS,
    &TORQUE_SENSOR_TARE,
    &STROKE,
    &TORQUE_SETPOINT,
    &CONTROLLER_STATUS,
    &EXPERIMENT_EVENT,
    &STAND_PROGRESS,
    &TF,
    &TF_STATIC,
    &ROBOT_DESCRIPTION,
    &CLOCK,
    &DIAGNOSTICS,
    &ROSOUT,
];

/// Every topic, in table order.
pub fn all() -> &'static [&'static Topic] {
    &ALL
}

/// Finds a topic by its table name (`wing_angle`, `/clock`) or by its resolved name in
/// `namespace` (`/fly/wing_angle`).
pub fn lookup(name: &str, namespace: &str) -> Option<&'static Topic> {
    ALL.iter()
        .copied()
        .find(|t| t.name == name || t.resolve(namespace) == name)
}

/// A topic name that is not in the table.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("unknown topic `{name}`; valid topics: {valid}")]
pub struct UnknownTopic {
    /// The name asked for.
    pub name: String,
    /// Comma-separated resolved names of all topics.
    pub valid: String,
}

/// Like [`lookup`], or an error listing the valid (resolved) names.
pub fn lookup_or_err(name: &str, namespace: &str) -> Result<&'static Topic, UnknownTopic> {
    lookup(name, namespace).ok_or_else(|| UnknownTopic {
        name: name.to_string(),
        valid: ALL
            .iter()
            .map(|t| t.resolve(namespace))
            .collect::<Vec<_>>()
            .join(", "),
    })
}

/// The README topic table (Markdown), names resolved in [`DEFAULT_NAMESPACE`].
pub fn markdown_table() -> String {
    let mut s = String::from(
        "| topic | type | QoS | nominal rate | publisher | subscribers | units | purpose |\n\
         |---|---|---|---|---|---|---|---|\n",
    );
    for t in ALL {
        let _ = writeln!(
            s,
            "| `{}` | `{}` | {} | {} | {} | {} | {} | {} |",
            t.resolve(DEFAULT_NAMESPACE),
            t.type_name,
            t.qos.summary(),
            t.rate_text,
            t.publishers.join(", "),
            t.subscribers.join(", "),
            t.units,
            t.purpose.replace('|', "\\|"),
        );
    }
    s
}
