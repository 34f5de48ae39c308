//! The logic of `flystand param list | get | set | dump`: a client of any ROS 2 node's standard
//! `rcl_interfaces` parameter services (`/NODE/list_parameters`, `get_parameters`,
//! `set_parameters`) over DDS, printing what `ros2 param` prints. The rendering and the value
//! parsing are pure functions; [`ParamClient`] is the DDS shell.

use std::{
    collections::BTreeMap,
    time::{Duration, Instant},
};

use ros2_client::{
    parameters::raw, rcl_interfaces as rcl, Message, Name, NodeName, NodeOptions, ParameterValue,
    ServiceMapping, ServiceTypeName,
};
use thiserror::Error;

use crate::node::{Discovery, NodeError};

/// Why a parameter command failed.
#[derive(Debug, Error)]
pub enum ParamToolError {
    /// No server of the node's parameter service was discovered within the wait.
    #[error("Node not found: {node} (no {node}/{service} service within {wait_s} s; nodes serving parameters: {seen})")]
    NodeNotFound {
        node: String,
        service: String,
        wait_s: f64,
        seen: String,
    },
    /// The service was found but never answered.
    #[error("{node}/{service} did not answer within {wait_s} s")]
    NoAnswer {
        node: String,
        service: String,
        wait_s: f64,
    },
    /// An answer that does not fit the request.
    #[error("{node}/{service}: unexpected answer: {reason}")]
    BadAnswer {
        node: String,
        service: String,
        reason: String,
    },
    /// The node refused a set (its reason names the parameter and the allowed range).
    #[error("Setting parameter failed: {0}")]
    SetRefused(String),
    /// Not a valid node name.
    #[error("`{name}` is not a valid node name: {reason}")]
    BadNodeName { name: String, reason: String },
    /// DDS or environment trouble.
    #[error(transparent)]
    Node(#[from] NodeError),
    /// The tool's runtime could not start.
    #[error("runtime: {0}")]
    Io(#[from] std::io::Error),
}

/// `fly_drive` -> `/fly_drive` (ros2cli reads a relative node name from the root); checks it.
pub fn node_fqn(name: &str) -> Result<String, ParamToolError> {
    let fqn = if name.starts_with('/') {
        name.to_string()
    } else {
        format!("/{name}")
    };
    let bad = |reason: String| ParamToolError::BadNodeName {
        name: name.to_string(),
        reason,
    };
    let (ns, base) = fqn.rsplit_once('/').ok_or_else(|| bad("empty".into()))?;
    let ns = if ns.is_empty() { "/" } else { ns };
    NodeName::new(ns, base).map_err(|e| bad(format!("{e:?}")))?;
    Ok(fqn)
}

/// `rr/fly/fly_drive/get_parametersReply` -> `/fly/fly_drive` (other topics give `None`).
pub fn node_of_parameter_reply_topic(dds_topic: &str) -> Option<String> {
    let node = dds_topic
        .strip_prefix("rr")?
        .strip_suffix("/get_parametersReply")?;
    node.starts_with('/').then(|| node.to_string())
}

/// A double as Python's `repr` writes it (`1.0`, `0.000415`, `1e-06`, `1e+16`), as ros2cli
/// prints it.
pub fn py_float(v: f64) -> String {
    if v.is_nan() {
        return "nan".into();
    }
    if v.is_infinite() {
        return if v > 0.0 { "inf" } else { "-inf" }.into();
    }
    let sign = if v.is_sign_negative() { "-" } else { "" };
    let a = v.abs();
    let sci = format!("{a:e}");
    let (mantissa, exp) = sci.split_once('e').unwrap_or((&sci, "0"));
    let exp: i32 = exp.parse().unwrap_or(0);
    if a == 0.0 || (-4..16).contains(&exp) {
        let s = format!("{a}");
        let s = if s.contains('.') { s } else { format!("{s}.0") };
        format!("{sign}{s}")
    } else {
        let esign = if exp < 0 { '-' } else { '+' };
        format!("{sign}{mantissa}e{esign}{:02}", exp.abs())
    }
}

fn py_str(s: &str) -> String {
    format!("'{}'", s.replace('\\', "\\\\").replace('\'', "\\'"))
}

fn py_bool(b: bool) -> &'static str {
    if b {
        "True"
    } else {
        "False"
    }
}

fn join<T>(v: &[T], f: impl Fn(&T) -> String) -> String {
    v.iter().map(f).collect::<Vec<_>>().join(", ")
}

/// What `ros2 param get` prints for a value: `Double value is: 1.0`, `Parameter not set.`;
/// with `hide_type` only the value.
pub fn render_get(v: &ParameterValue, hide_type: bool) -> String {
    use ParameterValue as V;
    let (label, value) = match v {
        V::NotSet => return "Parameter not set.\n".into(),
        V::Boolean(b) => ("Boolean value is:", py_bool(*b).to_string()),
        V::Integer(i) => ("Integer value is:", i.to_string()),
        V::Double(d) => ("Double value is:", py_float(*d)),
        V::String(s) => ("String value is:", s.clone()),
        V::ByteArray(b) => (
            "Byte values are:",
            format!("[{}]", join(b, |x| x.to_string())),
        ),
        V::BooleanArray(b) => (
            "Boolean values are:",
            format!("[{}]", join(b, |x| py_bool(*x).into())),
        ),
        V::IntegerArray(i) => (
            "Integer values are:",
            format!("array('q', [{}])", join(i, |x| x.to_string())),
        ),
        V::DoubleArray(d) => (
            "Double values are:",
            format!("array('d', [{}])", join(d, |x| py_float(*x))),
        ),
        V::StringArray(s) => (
            "String values are:",
            format!("[{}]", join(s, |x| py_str(x))),
        ),
    };
    if hide_type {
        format!("{value}\n")
    } else {
        format!("{label} {value}\n")
    }
}

/// A value from the command line as `ros2 param set` reads it (YAML: `1` an integer, `1.0` a
/// double, `true` a boolean, `[1, 2]` an integer array, anything else a string). An integer for
/// a parameter whose `current` value is a double is sent as that double (ros2cli would send
/// the integer and the node would refuse the change of type).
pub fn parse_value(text: &str, current: Option<&ParameterValue>) -> ParameterValue {
    use serde_norway::Value as Y;
    use ParameterValue as V;
    let scalar = |y: &Y| -> Option<V> {
        match y {
            Y::Bool(b) => Some(V::Boolean(*b)),
            Y::Number(n) if n.is_i64() => n.as_i64().map(V::Integer),
            Y::Number(n) => n.as_f64().map(V::Double),
            Y::String(s) => Some(V::String(s.clone())),
            _ => None,
        }
    };
    let parsed = match serde_norway::from_str::<Y>(text) {
        Ok(Y::Sequence(items)) => items
            .iter()
            .map(scalar)
            .collect::<Option<Vec<V>>>()
            .and_then(array),
        Ok(y) => scalar(&y),
        Err(_) => None,
    };
    let v = parsed.unwrap_or_else(|| V::String(text.to_string()));
    match (v, current) {
        (V::Integer(i), Some(V::Double(_))) => V::Double(i as f64),
        (V::IntegerArray(i), Some(V::DoubleArray(_))) => {
            V::DoubleArray(i.into_iter().map(|x| x as f64).collect())
        }
        (v, _) => v,
    }
}

/// A list whose items are all of one type as that array (ros2cli's rule; an empty list is a
/// boolean array).
fn array(vals: Vec<ParameterValue>) -> Option<ParameterValue> {
    use ParameterValue as V;
    let (mut b, mut i, mut d, mut s) = (vec![], vec![], vec![], vec![]);
    for v in &vals {
        match v {
            V::Boolean(x) => b.push(*x),
            V::Integer(x) => i.push(*x),
            V::Double(x) => d.push(*x),
            V::String(x) => s.push(x.clone()),
            _ => return None,
        }
    }
    let n = vals.len();
    if b.len() == n {
        Some(V::BooleanArray(b))
    } else if i.len() == n {
        Some(V::IntegerArray(i))
    } else if d.len() == n {
        Some(V::DoubleArray(d))
    } else if s.len() == n {
        Some(V::StringArray(s))
    } else {
        None
    }
}

/// What `ros2 param list NODE` prints: each name on its own line, indented, sorted; with
/// `header`, under a `NODE:` line (as for every node when no node is given).
pub fn render_list(node: &str, names: &[String], header: bool) -> String {
    let mut names = names.to_vec();
    names.sort();
    let mut s = if header {
        format!("{node}:\n")
    } else {
        String::new()
    };
    for n in names {
        s.push_str(&format!("  {n}\n"));
    }
    s
}

/// A double as PyYAML dumps it (`1.0`, `1.0e-06`, `.inf`): always read back as a double.
fn yaml_float(v: f64) -> String {
    if v.is_nan() {
        return ".nan".into();
    }
    if v.is_infinite() {
        return if v > 0.0 { ".inf" } else { "-.inf" }.into();
    }
    let s = py_float(v);
    if !s.contains('.') && s.contains('e') {
        s.replacen('e', ".0e", 1)
    } else {
        s
    }
}

/// A string as YAML reads it back as that string: plain when safe, else single-quoted.
fn yaml_str(s: &str) -> String {
    let plain = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "_./-".contains(c))
        && s.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_' || c == '/')
        && !matches!(
            s.to_ascii_lowercase().as_str(),
            "true" | "false" | "yes" | "no" | "on" | "off" | "null" | "y" | "n"
        );
    if plain {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "''"))
    }
}

fn yaml_scalar(v: &ParameterValue) -> Option<String> {
    use ParameterValue as V;
    Some(match v {
        V::Boolean(b) => b.to_string(),
        V::Integer(i) => i.to_string(),
        V::Double(d) => yaml_float(*d),
        V::String(s) => yaml_str(s),
        _ => return None,
    })
}

fn yaml_items(v: &ParameterValue) -> Vec<String> {
    use ParameterValue as V;
    match v {
        V::ByteArray(b) => b.iter().map(|x| x.to_string()).collect(),
        V::BooleanArray(b) => b.iter().map(|x| x.to_string()).collect(),
        V::IntegerArray(i) => i.iter().map(|x| x.to_string()).collect(),
        V::DoubleArray(d) => d.iter().map(|x| yaml_float(*x)).collect(),
        V::StringArray(s) => s.iter().map(|x| yaml_str(x)).collect(),
        _ => vec![],
    }
}

#[derive(Default)]
struct Tree {
    value: Option<ParameterValue>,
    children: BTreeMap<String, Tree>,
}

fn emit(tree: &Tree, indent: usize, out: &mut String) {
    let pad = " ".repeat(indent);
    for (k, t) in &tree.children {
        match &t.value {
            Some(ParameterValue::NotSet) | None => {}
            Some(v) => match yaml_scalar(v) {
                Some(s) => out.push_str(&format!("{pad}{k}: {s}\n")),
                None => {
                    let items = yaml_items(v);
                    if items.is_empty() {
                        out.push_str(&format!("{pad}{k}: []\n"));
                    } else {
                        out.push_str(&format!("{pad}{k}:\n"));
                        for i in items {
                            out.push_str(&format!("{pad}- {i}\n"));
                        }
                    }
                }
            },
        }
        if !t.children.is_empty() {
            out.push_str(&format!("{pad}{k}:\n"));
            emit(t, indent + 2, out);
        }
    }
}

/// What `ros2 param dump NODE` prints: a parameter file (`--params-file`) holding the node's
/// values, dotted names as nested maps, keys sorted. Unset parameters are left out.
pub fn render_dump(node: &str, params: &[(String, ParameterValue)]) -> String {
    let mut root = Tree::default();
    for (name, v) in params {
        let mut t = &mut root;
        for part in name.split('.') {
            t = t.children.entry(part.to_string()).or_default();
        }
        t.value = Some(v.clone());
    }
    let mut out = format!("{node}:\n  ros__parameters:\n");
    emit(&root, 4, &mut out);
    out
}

/// A client of nodes' parameter services, on its own participant and runtime. Node names are
/// fully qualified (see [`node_fqn`]).
pub struct ParamClient {
    rt: tokio::runtime::Runtime,
    participant: rustdds::DomainParticipant,
    node: ros2_client::Node,
    wait: Duration,
}

impl ParamClient {
    /// A client whose calls wait up to `wait` for the service to be discovered, then as long
    /// again for the answer.
    pub fn new(wait: Duration) -> Result<ParamClient, ParamToolError> {
        ParamClient::with_enclave(wait, crate::security::OPERATOR_ENCLAVE)
    }

    /// Like [`ParamClient::new`], secured (when security is on) as `enclave` unless
    /// `ROS_SECURITY_ENCLAVE_OVERRIDE` names another.
    pub fn with_enclave(wait: Duration, enclave: &str) -> Result<ParamClient, ParamToolError> {
        crate::logging::init("flystand", Some(log::LevelFilter::Warn));
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()?;
        let dds = |e: &dyn std::fmt::Display| NodeError::Dds(e.to_string());
        let participant = Discovery::tool_participant(enclave)?;
        let context = ros2_client::Context::from_domain_participant(participant.clone())
            .map_err(|e| dds(&e))?;
        let name = NodeName::new("/", &format!("_flystand_param_{}", std::process::id()))
            .map_err(|e| dds(&format!("{e:?}")))?;
        let options = NodeOptions::new()
            .enable_rosout(false)
            .start_parameter_services(false);
        let mut node = context.new_node(name, options).map_err(|e| dds(&e))?;
        let spinner = node.spinner().map_err(|e| dds(&e))?;
        rt.spawn(async move {
            if let Err(e) = spinner.spin().await {
                log::error!("ros2-client spinner stopped: {e}");
            }
        });
        Ok(ParamClient {
            rt,
            participant,
            node,
            wait,
        })
    }

    /// Listen `wait` for discovery, then the nodes seen serving parameters.
    pub fn discover_nodes(&self) -> Vec<String> {
        self.rt
            .block_on(async { tokio::time::sleep(self.wait).await });
        self.nodes_seen()
    }

    /// Nodes whose parameter services this participant has discovered, sorted.
    pub fn nodes_seen(&self) -> Vec<String> {
        let mut v: Vec<String> = self
            .participant
            .discovered_writers()
            .iter()
            .filter_map(|w| node_of_parameter_reply_topic(&w.publication_topic_data.topic_name))
            .collect();
        v.sort();
        v.dedup();
        v
    }

    fn call<Req: Message + Clone + 'static, Resp: Message + 'static>(
        &mut self,
        target: &str,
        service: &str,
        type_name: &str,
        req: Req,
    ) -> Result<Resp, ParamToolError> {
        let dds = |e: &dyn std::fmt::Display| NodeError::Dds(e.to_string());
        let name = Name::new(target, service).map_err(|e| dds(&format!("{e:?}")))?;
        let qos = ros2_client::QosProfile::publisher_default();
        let client = self
            .node
            .create_client::<Req, Resp>(
                ServiceMapping::Enhanced,
                &name,
                &ServiceTypeName::new("rcl_interfaces", type_name),
                qos.clone(),
                qos,
            )
            .map_err(|e| dds(&format!("{e:?}")))?;
        self.rt.block_on(async {
            let found = tokio::time::timeout(self.wait, client.wait_for_service(&self.node)).await;
            if found.is_err() {
                return Err(ParamToolError::NodeNotFound {
                    node: target.to_string(),
                    service: service.into(),
                    wait_s: self.wait.as_secs_f64(),
                    seen: match self.nodes_seen() {
                        v if v.is_empty() => "none".into(),
                        v => v.join(", "),
                    },
                });
            }
            // A request sent before the server's reader matched ours is lost (our side can see
            // the match first): ask again, waiting longer each time. Every call here is
            // idempotent (a set of the same value twice is that set).
            let t0 = Instant::now();
            let mut patience = Duration::from_millis(500);
            loop {
                match tokio::time::timeout(patience, client.async_call_service(req.clone())).await {
                    Ok(r) => {
                        return r.map_err(|e| ParamToolError::BadAnswer {
                            node: target.to_string(),
                            service: service.into(),
                            reason: e.to_string(),
                        })
                    }
                    Err(_) if t0.elapsed() < self.wait => patience = (patience * 2).min(self.wait),
                    Err(_) => {
                        return Err(ParamToolError::NoAnswer {
                            node: target.to_string(),
                            service: service.into(),
                            wait_s: self.wait.as_secs_f64(),
                        })
                    }
                }
            }
        })
    }

    fn bad(target: &str, service: &str, reason: String) -> ParamToolError {
        ParamToolError::BadAnswer {
            node: target.to_string(),
            service: service.into(),
            reason,
        }
    }

    /// Every parameter name of the node (`list_parameters`, all depths).
    pub fn list(&mut self, node: &str) -> Result<Vec<String>, ParamToolError> {
        let r: rcl::ListParametersResponse = self.call(
            node,
            "list_parameters",
            "ListParameters",
            rcl::ListParametersRequest {
                prefixes: vec![],
                depth: 0,
            },
        )?;
        Ok(r.result.names)
    }

    /// The values of `names` (`get_parameters`; `NotSet` for a name the node does not have).
    pub fn get(
        &mut self,
        node: &str,
        names: &[String],
    ) -> Result<Vec<ParameterValue>, ParamToolError> {
        let r: rcl::GetParametersResponse = self.call(
            node,
            "get_parameters",
            "GetParameters",
            rcl::GetParametersRequest {
                names: names.to_vec(),
            },
        )?;
        if r.values.len() != names.len() {
            return Err(Self::bad(
                node,
                "get_parameters",
                format!("{} values for {} names", r.values.len(), names.len()),
            ));
        }
        Ok(r.values.into_iter().map(ParameterValue::from).collect())
    }

    /// Set one parameter (`set_parameters`); `Err(SetRefused(reason))` if the node refused.
    pub fn set(
        &mut self,
        node: &str,
        name: &str,
        value: ParameterValue,
    ) -> Result<(), ParamToolError> {
        let r: rcl::SetParametersResponse = self.call(
            node,
            "set_parameters",
            "SetParameters",
            rcl::SetParametersRequest {
                parameter: vec![raw::Parameter {
                    name: name.into(),
                    value: value.into(),
                }],
            },
        )?;
        let res = r
            .results
            .into_iter()
            .next()
            .ok_or_else(|| Self::bad(node, "set_parameters", "no result".into()))?;
        if res.successful {
            Ok(())
        } else {
            Err(ParamToolError::SetRefused(res.reason))
        }
    }

    /// Every parameter with its value, sorted by name.
    pub fn all(&mut self, node: &str) -> Result<Vec<(String, ParameterValue)>, ParamToolError> {
        let mut names = self.list(node)?;
        names.sort();
        let values = self.get(node, &names)?;
        Ok(names.into_iter().zip(values).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ParameterValue as V;

    #[test]
    fn floats_print_as_python_does() {
        for (v, s) in [
            (1.0, "1.0"),
            (0.0, "0.0"),
            (-2.5, "-2.5"),
            (415.0e-6, "0.000415"),
            (1e-4, "0.0001"),
            (1e-5, "1e-05"),
            (1.5e-7, "1.5e-07"),
            (1e15, "1000000000000000.0"),
            (1e16, "1e+16"),
            (10000.0, "10000.0"),
            (f64::INFINITY, "inf"),
        ] {
            assert_eq!(py_float(v), s, "{v}");
        }
        assert_eq!(yaml_float(1e-6), "1.0e-06");
        assert_eq!(yaml_float(2.5e-7), "2.5e-07");
        assert_eq!(yaml_float(100.0), "100.0");
    }

    #[test]
    fn get_prints_what_ros2_param_get_prints() {
        assert_eq!(render_get(&V::Double(1.0), false), "Double value is: 1.0\n");
        assert_eq!(
            render_get(&V::Integer(100), false),
            "Integer value is: 100\n"
        );
        assert_eq!(
            render_get(&V::Boolean(true), false),
            "Boolean value is: True\n"
        );
        assert_eq!(
            render_get(&V::String("body".into()), false),
            "String value is: body\n"
        );
        assert_eq!(render_get(&V::NotSet, false), "Parameter not set.\n");
        assert_eq!(render_get(&V::Double(1e-6), true), "1e-06\n");
        assert_eq!(
            render_get(&V::DoubleArray(vec![1.0, 2.5]), false),
            "Double values are: array('d', [1.0, 2.5])\n"
        );
        assert_eq!(
            render_get(&V::StringArray(vec!["a".into()]), false),
            "String values are: ['a']\n"
        );
    }

    #[test]
    fn set_values_parse_as_ros2_param_set_reads_them() {
        assert_eq!(parse_value("2", None), V::Integer(2));
        assert_eq!(parse_value("2", Some(&V::Double(1.0))), V::Double(2.0));
        assert_eq!(parse_value("2", Some(&V::Integer(1))), V::Integer(2));
        assert_eq!(parse_value("2.5", None), V::Double(2.5));
        assert_eq!(parse_value("1e-6", None), V::Double(1e-6));
        assert_eq!(parse_value("true", None), V::Boolean(true));
        assert_eq!(parse_value("body", None), V::String("body".into()));
        assert_eq!(parse_value("[1, 2]", None), V::IntegerArray(vec![1, 2]));
        assert_eq!(
            parse_value("[1, 2]", Some(&V::DoubleArray(vec![]))),
            V::DoubleArray(vec![1.0, 2.0])
        );
        assert_eq!(
            parse_value("[a, b]", None),
            V::StringArray(vec!["a".into(), "b".into()])
        );
        assert_eq!(parse_value("[1, a]", None), V::String("[1, a]".into()));
        assert_eq!(parse_value("{a: 1}", None), V::String("{a: 1}".into()));
    }

    #[test]
    fn list_indents_sorted_names() {
        let names = vec!["b".to_string(), "a.x".into(), "a".into()];
        assert_eq!(render_list("/fly/n", &names, false), "  a\n  a.x\n  b\n");
        assert_eq!(
            render_list("/fly/n", &names, true),
            "/fly/n:\n  a\n  a.x\n  b\n"
        );
    }

    #[test]
    fn dump_is_a_parameter_file_that_loads_back() {
        let params = vec![
            ("block_samples".to_string(), V::Integer(100)),
            ("gains.kp".into(), V::Double(1e-6)),
            ("gains.ki".into(), V::Double(2.0)),
            ("frame_id".into(), V::String("body".into())),
            ("mode".into(), V::String("true".into())),
            ("use_sim_time".into(), V::Boolean(false)),
            ("list".into(), V::DoubleArray(vec![1.0, 0.5])),
            ("gone".into(), V::NotSet),
        ];
        let text = render_dump("/fly/n", &params);
        assert_eq!(
            text,
            "/fly/n:\n  ros__parameters:\n    block_samples: 100\n    frame_id: body\n    gains:\n      ki: 2.0\n      kp: 1.0e-06\n    list:\n    - 1.0\n    - 0.5\n    mode: 'true'\n    use_sim_time: false\n"
        );
        let specs = vec![
            crate::ParamSpec::i64("block_samples", 1),
            crate::ParamSpec::f64("gains.kp", 0.0),
            crate::ParamSpec::f64("gains.ki", 0.0),
            crate::ParamSpec::string("frame_id", ""),
            crate::ParamSpec::string("mode", ""),
            crate::ParamSpec::bool("use_sim_time", true),
        ];
        // The array is not a parameter the pure resolver knows: load the rest back.
        let text = text.replace("    list:\n    - 1.0\n    - 0.5\n", "");
        let f = crate::params::ParamFile {
            path: "dump.yaml".into(),
            text,
        };
        let v = crate::params::resolve(&specs, &[f], &[], "/fly/n", "n", "n").unwrap();
        assert_eq!(v.i64("block_samples").unwrap(), 100);
        assert_eq!(v.f64("gains.kp").unwrap(), 1e-6);
        assert_eq!(v.string("mode").unwrap(), "true");
        assert!(!v.bool("use_sim_time").unwrap());
    }

    #[test]
    fn node_names() {
        assert_eq!(node_fqn("/fly/fly_drive").unwrap(), "/fly/fly_drive");
        assert_eq!(node_fqn("fly_drive").unwrap(), "/fly_drive");
        assert!(node_fqn("/fly/").is_err());
        assert!(node_fqn("/fly/a-b").is_err());
        assert_eq!(
            node_of_parameter_reply_topic("rr/fly/fly_drive/get_parametersReply").as_deref(),
            Some("/fly/fly_drive")
        );
        assert_eq!(node_of_parameter_reply_topic("rt/fly/wing_angle"), None);
        assert_eq!(
            node_of_parameter_reply_topic("rr/fly/x/set_parametersReply"),
            None
        );
    }
}
