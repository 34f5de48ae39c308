//! The node builder: command line + parameters + DDS participant + ros2-client node, spinner
//! on tokio, logging to stdout and `/rosout`, typed topics from the table, shutdown on signals.

use std::{
    net::{IpAddr, Ipv4Addr},
    sync::{
        atomic::{AtomicBool, Ordering},
        Arc, Mutex,
    },
};

use fly_msgs::{topics::Topic, RosMessage, Validate};
use ros2_client::{Context, MessageTypeName, Name, NodeName, NodeOptions};
use thiserror::Error;
use tokio::sync::watch;

use crate::{
    args::{ArgsError, RosArgs},
    clock::NodeClock,
    names::{NameError, NodeNames},
    params::{
        self, ParamError, ParamFile, ParamSpec, ParamValue, ParamValues, RosValue, SettingsError,
        Source,
    },
    qos,
    security::{Security, SecurityError},
    shutdown::Shutdown,
    topic::{Pub, Sub, TopicStats},
};

/// Why a node could not start (or a topic could not be created).
#[derive(Debug, Error)]
pub enum NodeError {
    /// Bad ROS 2 command line.
    #[error(transparent)]
    Args(#[from] ArgsError),
    /// Bad node, namespace or topic name.
    #[error(transparent)]
    Name(#[from] NameError),
    /// Bad parameter value, file or declaration.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// Parameter values that give the node no settings (a cross-field check, a bad choice).
    #[error(transparent)]
    Settings(#[from] fly_cores::params::SettingsError),
    /// `ROS_DOMAIN_ID` (or another environment variable) out of range.
    #[error("environment variable {var}={value:?}: {reason}")]
    Env {
        var: &'static str,
        value: String,
        reason: String,
    },
    /// Security asked for and not possible (docs/security.md).
    #[error("SECURITY: {0}")]
    Security(#[from] SecurityError),
    /// `build()` was called outside a tokio runtime.
    #[error(
        "fly_node needs a tokio runtime (call build() inside #[tokio::main] or Runtime::block_on)"
    )]
    NoRuntime,
    /// A message type that is not the topic's type in the table.
    #[error("topic `{topic}` carries {expected}, not {got}")]
    TypeMismatch {
        topic: String,
        expected: &'static str,
        got: &'static str,
    },
    /// rustdds / ros2-client refused to create something.
    #[error("DDS: {0}")]
    Dds(String),
}

/// `ROS_AUTOMATIC_DISCOVERY_RANGE`, mapped onto what rustdds 0.15 can do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DiscoveryRange {
    /// `SUBNET` / `SYSTEM_DEFAULT` / unset: rustdds defaults (multicast on every interface, plus
    /// SPDP to the 127.0.0.1 unicast ports).
    Subnet,
    /// `LOCALHOST` (or `ROS_LOCALHOST_ONLY=1`): `with_only_networks([127.0.0.1])` (multicast
    /// joins, sends and advertised locators limited to loopback; sockets still bind 0.0.0.0) and
    /// `same_host_loopback(true)`.
    Localhost,
    /// `OFF`: `with_only_networks([])` and `same_host_loopback(false)`: no multicast, no
    /// advertised locators, no loopback SPDP: nobody is discovered.
    Off,
}

/// Domain and discovery settings from the environment.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Discovery {
    /// `ROS_DOMAIN_ID`, 0 to 232 (default 0).
    pub domain_id: u16,
    /// Discovery range.
    pub range: DiscoveryRange,
    /// `ROS_STATIC_PEERS`: hosts announced to by unicast SPDP besides multicast (rustdds
    /// patch 19), so discovery reaches them where multicast does not.
    pub static_peers: Vec<IpAddr>,
}

/// `ROS_STATIC_PEERS` as ROS 2 Jazzy reads it: addresses or host names separated by `;`
/// (blanks around them and empty entries ignored); a host name stands for every address it
/// resolves to.
fn static_peers(text: &str) -> Result<Vec<IpAddr>, NodeError> {
    let mut out: Vec<IpAddr> = Vec::new();
    for entry in text.split(';').map(str::trim).filter(|e| !e.is_empty()) {
        let addrs: Vec<IpAddr> = match entry.parse::<IpAddr>() {
            Ok(a) => vec![a],
            Err(_) => std::net::ToSocketAddrs::to_socket_addrs(&(entry, 0))
                .map(|it| it.map(|a| a.ip()).collect())
                .unwrap_or_default(),
        };
        if addrs.is_empty() {
            return Err(NodeError::Env {
                var: "ROS_STATIC_PEERS",
                value: text.to_string(),
                reason: format!(
                    "`{entry}` is neither an IP address nor a host name that resolves \
                     (entries are separated by `;`)"
                ),
            });
        }
        for a in addrs {
            if !out.contains(&a) {
                out.push(a);
            }
        }
    }
    Ok(out)
}

impl Discovery {
    /// Read `ROS_DOMAIN_ID`, `ROS_AUTOMATIC_DISCOVERY_RANGE`, `ROS_LOCALHOST_ONLY` through `get`.
    pub fn from_env(get: impl Fn(&str) -> Option<String>) -> Result<Discovery, NodeError> {
        let nonempty = |v: &str| get(v).filter(|s| !s.trim().is_empty());
        let domain_id = match nonempty("ROS_DOMAIN_ID") {
            None => 0,
            Some(s) => {
                let err = |reason: &str| NodeError::Env {
                    var: "ROS_DOMAIN_ID",
                    value: s.clone(),
                    reason: reason.to_string(),
                };
                let id: u16 = s
                    .trim()
                    .parse()
                    .map_err(|_| err("must be an integer from 0 to 232"))?;
                if id > 232 {
                    return Err(err("must be from 0 to 232"));
                }
                id
            }
        };
        let range = match nonempty("ROS_AUTOMATIC_DISCOVERY_RANGE") {
            Some(s) => match s.trim().to_ascii_uppercase().as_str() {
                "SUBNET" | "SYSTEM_DEFAULT" => DiscoveryRange::Subnet,
                "LOCALHOST" => DiscoveryRange::Localhost,
                "OFF" => DiscoveryRange::Off,
                _ => {
                    return Err(NodeError::Env {
                        var: "ROS_AUTOMATIC_DISCOVERY_RANGE",
                        value: s,
                        reason: "must be SUBNET, LOCALHOST, OFF or SYSTEM_DEFAULT".into(),
                    })
                }
            },
            None => match nonempty("ROS_LOCALHOST_ONLY").as_deref().map(str::trim) {
                Some("1") => DiscoveryRange::Localhost,
                _ => DiscoveryRange::Subnet,
            },
        };
        let static_peers = match nonempty("ROS_STATIC_PEERS") {
            Some(text) => static_peers(&text)?,
            None => Vec::new(),
        };
        if !static_peers.is_empty() && range != DiscoveryRange::Subnet {
            return Err(NodeError::Env {
                var: "ROS_STATIC_PEERS",
                value: get("ROS_STATIC_PEERS").unwrap_or_default(),
                reason: format!(
                    "static peers need ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (the default) here, \
                     not {range:?}: with a narrower range rustdds advertises no locator a peer \
                     on another host could answer to"
                ),
            });
        }
        Ok(Discovery {
            domain_id,
            range,
            static_peers,
        })
    }

    /// The participant of a tool (not a node: no `--enclave`) from the process environment:
    /// discovery, and security with `default_enclave` unless `ROS_SECURITY_ENCLAVE_OVERRIDE`.
    pub fn tool_participant(
        default_enclave: &str,
    ) -> Result<rustdds::DomainParticipant, NodeError> {
        let env = |k: &str| std::env::var(k).ok();
        let d = Discovery::from_env(env)?;
        let s = crate::security::resolve(env, None, default_enclave)?;
        d.participant(&s)
    }

    /// Build the rustdds participant, secured as `security` says (a Permissive fallback is
    /// logged as a warning).
    pub fn participant(
        &self,
        security: &Security,
    ) -> Result<rustdds::DomainParticipant, NodeError> {
        let mut b = rustdds::DomainParticipantBuilder::new(self.domain_id);
        match security {
            Security::Off => {}
            Security::Unsecured { reason } => log::warn!("SECURITY: {reason}"),
            Security::On(enclave) => {
                crate::logging::watch_security();
                log::info!(
                    "SECURITY: enclave {} ({})",
                    enclave.name,
                    enclave.dir.display()
                );
                b = b.builtin_security(
                    rustdds::DomainParticipantSecurityConfigFiles::with_ros_default_names(
                        &enclave.dir,
                        String::new(),
                    ),
                );
            }
        }
        let b = match self.range {
            DiscoveryRange::Subnet => b.static_peers(self.static_peers.iter().copied()),
            DiscoveryRange::Localhost => b
                .with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)])
                .same_host_loopback(true),
            DiscoveryRange::Off => b
                .with_only_networks(std::iter::empty::<IpAddr>())
                .same_host_loopback(false),
        };
        crate::dds_health::build_watched(|| {
            b.build().map_err(|e| match security {
                Security::On(enclave) => NodeError::Security(SecurityError::Enforced {
                    enclave: enclave.name.clone(),
                    reason: format!("DDS Security refused the participant: {e}"),
                }),
                _ => NodeError::Dds(e.to_string()),
            })
        })
    }
}

/// Everything a node is configured with before it touches DDS.
#[derive(Debug, Clone)]
pub struct NodeConfig {
    /// Name as the code declares it (what `node:` prefixes on the command line refer to).
    pub original_name: String,
    /// Names after `__ns` / `__node`, plus topic remaps.
    pub names: NodeNames,
    /// The parsed command line.
    pub args: RosArgs,
    /// Declared parameters (with `use_sim_time` added if the node did not declare it).
    pub specs: Vec<ParamSpec>,
    /// Resolved parameter values.
    pub params: ParamValues,
    /// Domain and discovery settings.
    pub discovery: Discovery,
    /// DDS Security (SROS2 enclave), as rcl resolves it.
    pub security: Security,
    /// Composed (`fly_container`): the node's own shutdown flag, set by its container; `None`:
    /// SIGINT/SIGTERM of the process ([`NodeConfig::composed`]).
    pub shutdown: Option<Shutdown>,
}

/// Builds a [`FlyNode`].
#[derive(Debug, Clone)]
pub struct NodeBuilder {
    name: String,
    namespace: String,
    specs: Vec<ParamSpec>,
    args: Option<Vec<String>>,
    env: Option<Vec<(String, String)>>,
    default_enclave: String,
}

impl NodeBuilder {
    /// A node called `name` in namespace `/fly`, reading `std::env::args()` unless told otherwise.
    pub fn new(name: &str) -> NodeBuilder {
        NodeBuilder {
            name: name.to_string(),
            namespace: fly_msgs::topics::DEFAULT_NAMESPACE.to_string(),
            specs: Vec::new(),
            args: None,
            env: None,
            default_enclave: "/".to_string(),
        }
    }
    /// The enclave when neither `--enclave` nor `ROS_SECURITY_ENCLAVE_OVERRIDE` names one
    /// (rcl's default: `/`).
    pub fn default_enclave(mut self, enclave: &str) -> Self {
        self.default_enclave = enclave.to_string();
        self
    }
    /// Default namespace (before `__ns`).
    pub fn namespace(mut self, ns: &str) -> Self {
        self.namespace = ns.to_string();
        self
    }
    /// Declare one parameter.
    pub fn param(mut self, spec: ParamSpec) -> Self {
        self.specs.push(spec);
        self
    }
    /// Declare parameters.
    pub fn params(mut self, specs: impl IntoIterator<Item = ParamSpec>) -> Self {
        self.specs.extend(specs);
        self
    }
    /// Use these arguments (without the program name) instead of `std::env::args()`.
    pub fn args<S: Into<String>>(mut self, args: impl IntoIterator<Item = S>) -> Self {
        self.args = Some(args.into_iter().map(Into::into).collect());
        self
    }
    /// Use these environment variables instead of the process environment (for tests).
    pub fn env<K: Into<String>, V: Into<String>>(
        mut self,
        vars: impl IntoIterator<Item = (K, V)>,
    ) -> Self {
        self.env = Some(
            vars.into_iter()
                .map(|(k, v)| (k.into(), v.into()))
                .collect(),
        );
        self
    }

    /// [`configure`](Self::configure) on `args` (the process's own command line when `None`),
    /// then the node's settings from the checked values; no DDS yet.
    pub fn configure_with<S>(
        self,
        args: Option<Vec<String>>,
        settings: impl FnOnce(&ParamValues) -> Result<S, SettingsError>,
    ) -> Result<(NodeConfig, S), NodeError> {
        let b = match args {
            Some(a) => self.args(a),
            None => self,
        };
        let config = b.configure()?;
        let s = settings(&config.params)?;
        Ok((config, s))
    }

    /// Parse the command line (ROS arguments only: any other is an error), read parameter files
    /// and check every value; no DDS yet.
    pub fn configure(self) -> Result<NodeConfig, NodeError> {
        let argv = self
            .args
            .unwrap_or_else(|| std::env::args().skip(1).collect());
        let args = RosArgs::parse(argv)?;
        let mut specs = self.specs;
        if !specs.iter().any(|s| s.name == USE_SIM_TIME) {
            specs.push(
                ParamSpec::bool(USE_SIM_TIME, true)
                    .describe("follow /clock (rosgraph_msgs/Clock) instead of the wall clock"),
            );
        }
        // `--help` (or `-h`) before any ROS argument: the usage and the parameters, no node
        // started (as a clap command line does, the process ends here).
        if matches!(args.user_args.as_slice(), [h] if h == "--help" || h == "-h") {
            print!("{}", help_text(&self.name, &specs));
            std::process::exit(0);
        }
        args.no_user_args()?;
        let names = NodeNames::new(&self.name, &self.namespace, &args.remaps)?;
        let files = args
            .params_files
            .iter()
            .map(|p| ParamFile::read(p))
            .collect::<Result<Vec<_>, _>>()?;
        let params = params::resolve(
            &specs,
            &files,
            &args.params,
            &names.fully_qualified(),
            &names.node,
            &self.name,
        )?;
        let vars = self.env.clone();
        let get = move |k: &str| match &vars {
            Some(vars) => vars.iter().find(|(n, _)| n == k).map(|(_, v)| v.clone()),
            None => std::env::var(k).ok(),
        };
        let discovery = Discovery::from_env(&get)?;
        let security =
            crate::security::resolve(&get, args.enclave.as_deref(), &self.default_enclave)?;
        Ok(NodeConfig {
            shutdown: None,
            original_name: self.name,
            names,
            args,
            specs,
            params,
            discovery,
            security,
        })
    }

    /// [`configure`](Self::configure), then [`NodeConfig::start`].
    pub fn build(self) -> Result<FlyNode, NodeError> {
        self.configure()?.start()
    }
}

/// The built-in parameter every node has.
pub const USE_SIM_TIME: &str = "use_sim_time";

/// Parameter state shared with ros2-client's parameter service callbacks.
struct ParamShared {
    specs: Vec<ParamSpec>,
    values: watch::Sender<ParamValues>,
    started: AtomicBool,
}

impl ParamShared {
    /// The check run on `ros2 param set`: known, live, right type, in range.
    fn validate(&self, name: &str, value: &ros2_client::ParameterValue) -> Result<(), String> {
        if !self.started.load(Ordering::SeqCst) {
            return Ok(()); // initial values were checked by params::resolve
        }
        let spec = self
            .specs
            .iter()
            .find(|s| s.name == name)
            .ok_or_else(|| ParamError::Undeclared { name: name.into() }.to_string())?;
        if !spec.live {
            return Err(ParamError::NotLive { name: name.into() }.to_string());
        }
        let v = ParamValue::from_ros(value).ok_or_else(|| {
            ParamError::WrongType {
                name: name.into(),
                expected: spec.default.kind(),
                got: format!("{value:?}"),
                origin: Source::Service,
            }
            .to_string()
        })?;
        spec.check(&v, &Source::Service).map_err(|e| e.to_string())
    }

    /// The action run after a set was accepted.
    fn apply(&self, name: &str, value: &ros2_client::ParameterValue) -> Result<(), String> {
        if !self.started.load(Ordering::SeqCst) {
            return Ok(());
        }
        if let Some(v) = ParamValue::from_ros(value) {
            log::info!("parameter {name} set to {v}");
            self.values.send_modify(|vals| vals.set(name, v));
        }
        Ok(())
    }
}

/// A node executable's `--help`: usage, the ROS arguments it takes and its parameters.
pub fn help_text(node: &str, specs: &[ParamSpec]) -> String {
    format!(
        "Usage: {node} [--ros-args [-r FROM:=TO] [-r __ns:=NS] [-r __node:=NAME] \
         [-p [NODE:]NAME:=VALUE] [--params-file FILE] [--log-level [LOGGER:=]LEVEL]]\n\n\
         A flystand node (docs/nodes.md). It takes ROS arguments only; every parameter is \
         checked against its range at start-up. Parameters (-p NAME:=VALUE, a parameter \
         file, or `ros2 param set` for the live ones):\n\n{}",
        params::markdown_table(specs)
    )
}

impl NodeConfig {
    /// The node composed into a process with others (`fly_container`): it stops when `shutdown`
    /// is set, not on the process's signals.
    pub fn composed(mut self, shutdown: Shutdown) -> NodeConfig {
        self.shutdown = Some(shutdown);
        self
    }

    /// Open the participant, create the node (rosout, parameter services), spawn its spinner,
    /// install the logger and the SIGINT/SIGTERM handler. Needs a tokio runtime.
    pub fn start(self) -> Result<FlyNode, NodeError> {
        tokio::runtime::Handle::try_current().map_err(|_| NodeError::NoRuntime)?;
        crate::logging::init(&self.names.node, self.args.log_level);
        crate::logging::set_logger_levels(&self.args.logger_levels);
        let dds = |e: &dyn std::fmt::Display| NodeError::Dds(e.to_string());
        let participant = self.discovery.participant(&self.security)?;
        // Composed (fly_container): this node's participant and the process's others ignore
        // each other; their messages go in process (crate::intra).
        if let Some(intra) = crate::intra::Intra::get() {
            intra.join(&participant);
        }
        let context = Context::from_domain_participant(participant).map_err(|e| dds(&e))?;

        let shared = Arc::new(ParamShared {
            specs: self.specs.clone(),
            values: watch::channel(self.params.clone()).0,
            started: AtomicBool::new(false),
        });
        let mut options = NodeOptions::new().enable_rosout(true);
        for (name, value) in self.params.iter() {
            options = options.declare_parameter(name, value.to_ros());
        }
        let (v, a) = (Arc::clone(&shared), Arc::clone(&shared));
        options = options
            .parameter_validator(Box::new(move |n, val| v.validate(n, val)))
            .parameter_set_action(Box::new(move |n, val| a.apply(n, val)));
        let node_name =
            NodeName::new(&self.names.namespace, &self.names.node).map_err(|e| dds(&e))?;
        let mut node = context.new_node(node_name, options).map_err(|e| dds(&e))?;
        shared.started.store(true, Ordering::SeqCst);
        let spinner = node.spinner().map_err(|e| dds(&e))?;
        crate::exec::spawn(async move {
            if let Err(e) = spinner.spin().await {
                log::error!("ros2-client spinner stopped: {e}");
            }
        });
        // Peers that go: named from their last ros_discovery_info (ros2-client patch 5).
        if let Some(events) = node.status_receiver() {
            crate::exec::spawn(async move {
                while let Ok(e) = events.recv().await {
                    if let ros2_client::NodeEvent::ParticipantLost { nodes, reason, .. } = e {
                        if let Some((level, text)) = lost_peer_report(&nodes, &reason) {
                            log::log!(level, "{text}");
                        }
                    }
                }
            });
        }
        crate::logging::attach(&self.names.node, node.logging_handle());
        let shutdown = match &self.shutdown {
            Some(s) => s.clone(),
            None => Shutdown::on_signals().map_err(|e| dds(&e))?,
        };
        log::info!(
            "node {} up (domain {}, discovery {:?}{})",
            self.names.fully_qualified(),
            self.discovery.domain_id,
            self.discovery.range,
            if self.discovery.static_peers.is_empty() {
                String::new()
            } else {
                format!(", static peers {:?}", self.discovery.static_peers)
            }
        );
        let use_sim_time = self.params.bool(USE_SIM_TIME)?;
        let mut node = FlyNode {
            node,
            context,
            config: self,
            params: shared,
            stats: Arc::new(Mutex::new(Vec::new())),
            shutdown,
            clock: NodeClock::wall(),
        };
        if use_sim_time {
            node.clock = NodeClock::follow(&mut node)?;
        }
        Ok(node)
    }
}

/// What a node logs when another participant goes: a warning naming its nodes when its lease
/// expired (its process was killed, or its host died or was cut off), a note when it said
/// goodbye; nothing for a participant that held no node (a tool, a plain DDS peer).
pub fn lost_peer_report(
    nodes: &[String],
    reason: &rustdds::LostReason,
) -> Option<(log::Level, String)> {
    if nodes.is_empty() {
        return None;
    }
    let names = nodes.join(", ");
    Some(match reason {
        rustdds::LostReason::Timeout { lease, elapsed } => (
            log::Level::Warn,
            format!(
                "lost {names}: nothing heard from its participant for {:.1} s (lease {:.1} s): \
                 its process or its host is gone, or the network to it",
                elapsed.to_std().as_secs_f64(),
                lease.to_std().as_secs_f64()
            ),
        ),
        rustdds::LostReason::Disposed => (log::Level::Info, format!("{names} left the graph")),
    })
}

/// A running flystand ROS 2 node.
pub struct FlyNode {
    node: ros2_client::Node,
    context: Context,
    config: NodeConfig,
    params: Arc<ParamShared>,
    stats: Arc<Mutex<Vec<Arc<TopicStats>>>>,
    shutdown: Shutdown,
    clock: NodeClock,
}

impl FlyNode {
    /// The node's clock: `/clock` if `use_sim_time` was true at start-up, else the wall clock.
    pub fn clock(&self) -> NodeClock {
        self.clock.clone()
    }
    pub(crate) fn stats_handle(&self) -> Arc<Mutex<Vec<Arc<TopicStats>>>> {
        Arc::clone(&self.stats)
    }
    /// Node base name (after `__node`).
    pub fn name(&self) -> &str {
        &self.config.names.node
    }
    /// Namespace (after `__ns`).
    pub fn namespace(&self) -> &str {
        &self.config.names.namespace
    }
    /// `/ns/name`.
    pub fn fully_qualified_name(&self) -> String {
        self.config.names.fully_qualified()
    }
    /// The configuration it started with.
    pub fn config(&self) -> &NodeConfig {
        &self.config
    }
    /// Resolve a topic name in this node's namespace, with remaps.
    pub fn resolve(&self, name: &str) -> Result<String, NodeError> {
        Ok(self.config.names.resolve(name)?)
    }
    /// Current parameter values (start-up values plus accepted live changes).
    pub fn params(&self) -> ParamValues {
        self.params.values.borrow().clone()
    }
    /// A receiver that sees every accepted live change (`changed().await`).
    pub fn param_updates(&self) -> watch::Receiver<ParamValues> {
        self.params.values.subscribe()
    }
    /// The shutdown flag (set by SIGINT/SIGTERM).
    pub fn shutdown(&self) -> Shutdown {
        self.shutdown.clone()
    }
    /// Counters of every topic endpoint created so far.
    pub fn topic_stats(&self) -> Vec<Arc<TopicStats>> {
        self.stats.lock().map(|s| s.clone()).unwrap_or_default()
    }
    /// The ros2-client node (escape hatch).
    pub fn ros_node(&mut self) -> &mut ros2_client::Node {
        &mut self.node
    }
    /// The ros2-client context.
    pub fn context(&self) -> &Context {
        &self.context
    }

    fn dds_topic(
        &self,
        name: &str,
        package: &str,
        type_name: &str,
        q: &fly_msgs::topics::Qos,
    ) -> Result<(String, rustdds::Topic), NodeError> {
        let resolved = self.resolve(name)?;
        let ros_name = Name::parse(&resolved).map_err(|e| NodeError::Dds(e.to_string()))?;
        let topic = self
            .node
            .create_topic(
                &ros_name,
                MessageTypeName::new(package, type_name),
                &qos::to_profile(q),
            )
            .map_err(|e| NodeError::Dds(e.to_string()))?;
        Ok((resolved, topic))
    }

    fn register(&self, topic: &str, outgoing: bool) -> Arc<TopicStats> {
        let s = Arc::new(TopicStats::new(topic, outgoing));
        if let Ok(mut v) = self.stats.lock() {
            v.push(Arc::clone(&s));
        }
        s
    }

    fn check_type<T: RosMessage>(topic: &Topic) -> Result<(), NodeError> {
        if topic.carries::<T>() {
            Ok(())
        } else {
            Err(NodeError::TypeMismatch {
                topic: topic.name.to_string(),
                expected: topic.type_name,
                got: T::TYPE_NAME,
            })
        }
    }

    /// The GUID prefix of the node's participant (its [`crate::lockstep::Source`]).
    pub fn source(&self) -> [u8; 12] {
        use rustdds::RTPSEntity;
        let mut s = [0u8; 12];
        s.copy_from_slice(&self.context.domain_participant().guid().to_bytes()[..12]);
        s
    }

    /// Publisher for a topic of the table (QoS from the table, name resolved and remapped).
    pub fn publisher<T: RosMessage>(&mut self, topic: &Topic) -> Result<Pub<T>, NodeError> {
        Self::check_type::<T>(topic)?;
        self.publisher_named(topic.name, &topic.qos)
    }

    /// Publisher on any name with an explicit QoS (for topics outside the table).
    pub fn publisher_named<T: RosMessage>(
        &mut self,
        name: &str,
        q: &fly_msgs::topics::Qos,
    ) -> Result<Pub<T>, NodeError> {
        let (resolved, t) = self.dds_topic(name, T::PACKAGE, T::NAME, q)?;
        let p = self
            .node
            .create_publisher::<T>(&t, None)
            .map_err(|e| NodeError::Dds(e.to_string()))?;
        let intra = crate::intra::Intra::get().map(|intra| crate::intra::IntraPub {
            bus: intra.topic(&resolved),
            gid: p.gid(),
            writer: p.guid(),
            sequence: std::sync::atomic::AtomicI64::new(0),
            matched: self.node.matched_readers(),
            keep: crate::intra::kept(q),
            intra,
        });
        Ok(Pub::new(p, self.register(&resolved, true), intra))
    }

    /// Subscription to a topic of the table; invalid messages are dropped and counted.
    pub fn subscription<T: RosMessage + Validate>(
        &mut self,
        topic: &Topic,
    ) -> Result<Sub<T>, NodeError> {
        Self::check_type::<T>(topic)?;
        self.subscription_named(topic.name, &topic.qos)
    }

    /// Subscription on any name with an explicit QoS.
    pub fn subscription_named<T: RosMessage + Validate>(
        &mut self,
        name: &str,
        q: &fly_msgs::topics::Qos,
    ) -> Result<Sub<T>, NodeError> {
        let (resolved, t) = self.dds_topic(name, T::PACKAGE, T::NAME, q)?;
        let s = self
            .node
            .create_subscription::<T>(&t, None)
            .map_err(|e| NodeError::Dds(e.to_string()))?;
        let source = self.source();
        let intra = crate::intra::Intra::get().map(|intra| {
            let (rx, guard) = intra
                .topic(&resolved)
                .subscribe::<T>(source, crate::intra::kept(q) > 0);
            crate::intra::IntraSub {
                rx: std::sync::Mutex::new(rx),
                intra,
                _guard: guard,
            }
        });
        Ok(Sub::new(s, self.register(&resolved, false), intra))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(vars: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |k| {
            vars.iter()
                .find(|(n, _)| *n == k)
                .map(|(_, v)| v.to_string())
        }
    }

    #[test]
    fn domain_id_from_environment_with_range_check() {
        assert_eq!(Discovery::from_env(env(&[])).unwrap().domain_id, 0);
        assert_eq!(
            Discovery::from_env(env(&[("ROS_DOMAIN_ID", "42")]))
                .unwrap()
                .domain_id,
            42
        );
        assert_eq!(
            Discovery::from_env(env(&[("ROS_DOMAIN_ID", "")]))
                .unwrap()
                .domain_id,
            0
        );
        let e = Discovery::from_env(env(&[("ROS_DOMAIN_ID", "233")])).unwrap_err();
        assert!(
            e.to_string().contains("ROS_DOMAIN_ID") && e.to_string().contains("232"),
            "{e}"
        );
        assert!(Discovery::from_env(env(&[("ROS_DOMAIN_ID", "x")])).is_err());
    }

    #[test]
    fn discovery_range_from_environment() {
        let r = |v: &[(&str, &str)]| Discovery::from_env(env(v)).map(|d| d.range);
        assert_eq!(r(&[]).unwrap(), DiscoveryRange::Subnet);
        assert_eq!(
            r(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "localhost")]).unwrap(),
            DiscoveryRange::Localhost
        );
        assert_eq!(
            r(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")]).unwrap(),
            DiscoveryRange::Off
        );
        assert_eq!(
            r(&[("ROS_LOCALHOST_ONLY", "1")]).unwrap(),
            DiscoveryRange::Localhost
        );
        assert_eq!(
            r(&[
                ("ROS_LOCALHOST_ONLY", "1"),
                ("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")
            ])
            .unwrap(),
            DiscoveryRange::Subnet
        );
        assert!(r(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "LAN")]).is_err());
    }

    #[test]
    fn a_lost_peer_is_named_a_warning_when_its_lease_expired_a_note_when_it_left() {
        let nodes = vec!["/fly/fly_plant".to_string(), "/fly/fly_sensor".to_string()];
        let timeout = rustdds::LostReason::Timeout {
            lease: rustdds::Duration::from_secs(10),
            elapsed: rustdds::Duration::from_millis(10_500),
        };
        let (level, text) = lost_peer_report(&nodes, &timeout).unwrap();
        assert_eq!(level, log::Level::Warn);
        assert!(
            text.starts_with("lost /fly/fly_plant, /fly/fly_sensor: ")
                && text.contains("for 10.5 s (lease 10.0 s)"),
            "{text}"
        );
        let (level, text) = lost_peer_report(&nodes, &rustdds::LostReason::Disposed).unwrap();
        assert_eq!(level, log::Level::Info);
        assert_eq!(text, "/fly/fly_plant, /fly/fly_sensor left the graph");
        assert_eq!(lost_peer_report(&[], &timeout), None);
    }

    #[test]
    fn static_peers_from_environment() {
        let p = |v: &[(&str, &str)]| Discovery::from_env(env(v)).map(|d| d.static_peers);
        assert_eq!(p(&[]).unwrap(), Vec::<IpAddr>::new());
        assert_eq!(
            p(&[("ROS_STATIC_PEERS", " 10.213.0.1; ;fd00::2;10.213.0.1; ")]).unwrap(),
            [
                "10.213.0.1".parse::<IpAddr>().unwrap(),
                "fd00::2".parse().unwrap()
            ]
        );
        let named = p(&[("ROS_STATIC_PEERS", "localhost")]).unwrap();
        assert!(named.contains(&"127.0.0.1".parse().unwrap()), "{named:?}");
        let e = p(&[("ROS_STATIC_PEERS", "10.0.0.1;no-such-host.invalid")])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("ROS_STATIC_PEERS") && e.contains("`no-such-host.invalid`"),
            "{e}"
        );
        let e = p(&[
            ("ROS_STATIC_PEERS", "10.0.0.1"),
            ("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"),
        ])
        .unwrap_err()
        .to_string();
        assert!(e.contains("SUBNET"), "{e}");
    }

    #[test]
    fn configure_applies_ns_node_and_params_without_dds() {
        let c = NodeBuilder::new("fly_drive")
            .param(ParamSpec::f64("frequency_hz", 120.0).range(1.0, 200.0))
            .args([
                "--ros-args",
                "-r",
                "__ns:=/fly2",
                "-p",
                "frequency_hz:=99.0",
                "-p",
                "use_sim_time:=true",
            ])
            .env([("ROS_DOMAIN_ID", "7")])
            .configure()
            .unwrap();
        assert_eq!(c.names.fully_qualified(), "/fly2/fly_drive");
        assert_eq!(c.params.f64("frequency_hz").unwrap(), 99.0);
        assert!(c.params.bool(USE_SIM_TIME).unwrap());
        assert_eq!(c.discovery.domain_id, 7);
        assert_eq!(c.names.resolve("wing_angle").unwrap(), "/fly2/wing_angle");
    }

    #[test]
    fn configure_reports_bad_values_before_any_dds() {
        let e = NodeBuilder::new("fly_drive")
            .param(
                ParamSpec::f64("frequency_hz", 120.0)
                    .unit("Hz")
                    .range(1.0, 200.0),
            )
            .args(["--ros-args", "-p", "frequency_hz:=1000.0"])
            .env(Vec::<(String, String)>::new())
            .configure()
            .unwrap_err();
        assert!(e.to_string().contains("[1, 200] Hz"), "{e}");
        let e = NodeBuilder::new("n")
            .args(["--ros-args", "--params-file", "/nonexistent/x.yaml"])
            .env(Vec::<(String, String)>::new())
            .configure()
            .unwrap_err();
        assert!(e.to_string().contains("/nonexistent/x.yaml"), "{e}");
    }

    #[test]
    fn live_validator_enforces_live_type_and_range() {
        let shared = ParamShared {
            specs: vec![
                ParamSpec::f64("f_hz", 1.0).range(0.0, 10.0).live(),
                ParamSpec::f64("fixed", 1.0),
            ],
            values: watch::channel(ParamValues::default()).0,
            started: AtomicBool::new(true),
        };
        use ros2_client::ParameterValue as R;
        assert!(shared.validate("f_hz", &R::Double(5.0)).is_ok());
        let e = shared.validate("f_hz", &R::Double(50.0)).unwrap_err();
        assert!(e.contains("[0, 10]"), "{e}");
        assert!(shared.validate("f_hz", &R::String("x".into())).is_err());
        let e = shared.validate("fixed", &R::Double(2.0)).unwrap_err();
        assert!(e.contains("cannot change"), "{e}");
        let mut rx = shared.values.subscribe();
        shared.apply("f_hz", &R::Double(5.0)).unwrap();
        assert!(rx.has_changed().unwrap());
        assert_eq!(rx.borrow_and_update().f64("f_hz").unwrap(), 5.0);
    }
}
