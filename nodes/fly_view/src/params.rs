//! Parameters through the Foxglove protocol, read-only: the stand's nodes' parameters as
//! `foxglove_bridge` names them (`/fly/fly_drive.real_time_factor`), fetched from each node's
//! standard parameter services by [`fly_node::param_tool::ParamClient`] on a blocking thread.
//! Setting is refused with a status naming `flystand param set`.

use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use fly_node::param_tool::{ParamClient, ParamToolError};
use foxglove::websocket::{
    AnyClient, GetParametersResponder, Parameter, ParameterHandler, ParameterValue,
    SetParametersResponder,
};
use ros2_client::ParameterValue as Ros;

/// The handler; its DDS client is made on first use.
pub struct Params {
    namespace: String,
    enclave: String,
    client: Arc<Mutex<Option<ParamClient>>>,
}

impl Params {
    /// Parameters of the nodes in `namespace`, asked (when secured) as `enclave`.
    pub fn new(namespace: &str, enclave: &str) -> Params {
        Params {
            namespace: namespace.trim_end_matches('/').to_string(),
            enclave: enclave.to_string(),
            client: Arc::new(Mutex::new(None)),
        }
    }
}

impl Drop for Params {
    /// The DDS client owns a tokio runtime, which may not be dropped inside the server's async
    /// context (tokio panics): drop it on a thread of its own.
    fn drop(&mut self) {
        let client = self
            .client
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .take();
        if let Some(c) = client {
            let _ = std::thread::spawn(move || drop(c)).join();
        }
    }
}

/// A ROS 2 value as the Foxglove protocol carries it (`None` for not set).
pub fn to_foxglove(v: Ros) -> Option<ParameterValue> {
    use ParameterValue as F;
    Some(match v {
        Ros::NotSet => return None,
        Ros::Boolean(b) => F::Bool(b),
        Ros::Integer(i) => F::Integer(i),
        Ros::Double(d) => F::Float64(d),
        Ros::String(s) => F::String(s),
        Ros::ByteArray(b) => F::Array(b.into_iter().map(|x| F::Integer(x.into())).collect()),
        Ros::BooleanArray(b) => F::Array(b.into_iter().map(F::Bool).collect()),
        Ros::IntegerArray(i) => F::Array(i.into_iter().map(F::Integer).collect()),
        Ros::DoubleArray(d) => F::Array(d.into_iter().map(F::Float64).collect()),
        Ros::StringArray(s) => F::Array(s.into_iter().map(F::String).collect()),
    })
}

/// `/fly/fly_drive.real_time_factor` -> (`/fly/fly_drive`, `real_time_factor`).
pub fn split_name(name: &str) -> Option<(&str, &str)> {
    let (node, param) = name.split_once('.')?;
    (node.starts_with('/') && !param.is_empty()).then_some((node, param))
}

fn parameter(name: String, v: Ros) -> Parameter {
    Parameter {
        name,
        r#type: None,
        value: to_foxglove(v),
    }
}

fn fetch(
    client: &mut ParamClient,
    namespace: &str,
    names: &[String],
) -> Result<Vec<Parameter>, ParamToolError> {
    let mut out = Vec::new();
    if names.is_empty() {
        let prefix = format!("{namespace}/");
        for node in client.discover_nodes() {
            if !node.starts_with(&prefix) {
                continue;
            }
            for (p, v) in client.all(&node)? {
                out.push(parameter(format!("{node}.{p}"), v));
            }
        }
        return Ok(out);
    }
    for name in names {
        let Some((node, p)) = split_name(name) else {
            continue;
        };
        let v = client.get(node, &[p.to_string()])?;
        if let Some(v) = v.into_iter().next() {
            out.push(parameter(name.clone(), v));
        }
    }
    Ok(out)
}

impl ParameterHandler for Params {
    fn get(
        &self,
        client: AnyClient,
        names: Vec<String>,
        _request_id: Option<String>,
        responder: GetParametersResponder,
    ) {
        let shared = self.client.clone();
        let namespace = self.namespace.clone();
        let enclave = self.enclave.clone();
        std::thread::spawn(move || {
            let mut guard = shared.lock().unwrap_or_else(PoisonError::into_inner);
            if guard.is_none() {
                match ParamClient::with_enclave(discovery_wait(), &enclave) {
                    Ok(c) => *guard = Some(c),
                    Err(e) => {
                        log::warn!("flystand view: parameters: {e}");
                        drop(client);
                        responder.respond(Vec::new());
                        return;
                    }
                }
            }
            let result = match guard.as_mut() {
                Some(c) => fetch(c, &namespace, &names),
                None => Ok(Vec::new()),
            };
            match result {
                Ok(v) => responder.respond(v),
                Err(e) => {
                    log::warn!("flystand view: parameters {names:?}: {e}");
                    responder.respond(Vec::new());
                }
            }
        });
    }

    fn set(
        &self,
        client: AnyClient,
        parameters: Vec<Parameter>,
        _request_id: Option<String>,
        responder: SetParametersResponder,
    ) {
        let names: Vec<&str> = parameters.iter().map(|p| p.name.as_str()).collect();
        let why = format!(
            "flystand view: refused setting {} (parameters are read-only here; use `flystand param set`)",
            names.join(", ")
        );
        log::warn!("{why}");
        client.send_error(why);
        responder.respond(Vec::new());
    }
}

/// How long a parameter call waits for a node's services: a secured participant authenticates
/// with every other one first (seconds on a full stand).
fn discovery_wait() -> Duration {
    if fly_node::security::requested(|k| std::env::var(k).ok()) {
        Duration::from_secs(15)
    } else {
        Duration::from_secs(2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_split_at_the_first_dot() {
        assert_eq!(
            split_name("/fly/fly_drive.real_time_factor"),
            Some(("/fly/fly_drive", "real_time_factor"))
        );
        assert_eq!(
            split_name("/fly/fly_controller.gains.kp"),
            Some(("/fly/fly_controller", "gains.kp"))
        );
        assert_eq!(split_name("fly_drive.x"), None, "node names are absolute");
        assert_eq!(split_name("/fly/fly_drive."), None);
    }

    #[test]
    fn values_convert_and_not_set_is_absent() {
        assert_eq!(to_foxglove(Ros::NotSet), None);
        assert_eq!(
            to_foxglove(Ros::Double(2.0)),
            Some(ParameterValue::Float64(2.0))
        );
        assert_eq!(
            to_foxglove(Ros::StringArray(vec!["a".into()])),
            Some(ParameterValue::Array(vec![ParameterValue::String(
                "a".into()
            )]))
        );
    }
}
