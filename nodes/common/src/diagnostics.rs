//! `/diagnostics` at 1 Hz: one `DiagnosticStatus` per node with its level, message and key/values
//! (per-topic rates, totals published or received since start, rejected counts, plus whatever
//! the node adds).

use std::{
    collections::BTreeMap,
    sync::{atomic::Ordering, Arc, Mutex},
    time::{Duration, Instant},
};

use fly_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};

use crate::{
    node::{FlyNode, NodeError},
    topic::TopicStats,
};

/// Status level, as `diagnostic_msgs/DiagnosticStatus` defines it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    /// Working as intended.
    Ok = 0,
    /// Degraded (rejected input, saturation, watchdog).
    Warn = 1,
    /// Not working.
    Error = 2,
}

#[derive(Debug)]
struct State {
    level: Level,
    message: String,
    values: BTreeMap<String, String>,
}

/// Handle to the node's diagnostics; cheap to clone.
#[derive(Clone)]
pub struct Diagnostics {
    state: Arc<Mutex<State>>,
}

/// Counts of one endpoint at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Counts {
    /// Published or accepted.
    pub count: u64,
    /// Rejected.
    pub rejected: u64,
}

fn counts(s: &TopicStats) -> Counts {
    Counts {
        count: s.count.load(Ordering::Relaxed),
        rejected: s.rejected(),
    }
}

/// Build the status from the node's state and its endpoints' counts now and one period ago.
/// Rejections during the period raise the level to at least WARN.
pub fn build_status(
    node_name: &str,
    hardware_id: &str,
    level: Level,
    message: &str,
    values: &BTreeMap<String, String>,
    endpoints: &[(String, bool, Counts, Counts)],
    period_s: f64,
) -> DiagnosticStatus {
    let mut kv: Vec<KeyValue> = values
        .iter()
        .map(|(k, v)| KeyValue {
            key: k.clone(),
            value: v.clone(),
        })
        .collect();
    let mut level = level;
    let mut notes = Vec::new();
    for (topic, outgoing, before, now) in endpoints {
        let dir = if *outgoing { "published" } else { "received" };
        let rate = (now.count.saturating_sub(before.count)) as f64 / period_s.max(1e-9);
        kv.push(KeyValue {
            key: format!("{topic} {dir} rate_hz"),
            value: format!("{rate:.1}"),
        });
        // The total since start (`<topic> published` is what the nothing-lost check compares).
        kv.push(KeyValue {
            key: format!("{topic} {dir}"),
            value: now.count.to_string(),
        });
        if !outgoing {
            kv.push(KeyValue {
                key: format!("{topic} rejected"),
                value: now.rejected.to_string(),
            });
            let new = now.rejected.saturating_sub(before.rejected);
            if new > 0 {
                level = level.max(Level::Warn);
                notes.push(format!("rejected {new} messages on {topic}"));
            }
        }
    }
    let mut message = message.to_string();
    if !notes.is_empty() {
        if !message.is_empty() {
            message.push_str("; ");
        }
        message.push_str(&notes.join("; "));
    }
    DiagnosticStatus {
        level: level as u8,
        name: node_name.to_string(),
        message,
        hardware_id: hardware_id.to_string(),
        values: kv,
    }
}

impl Diagnostics {
    /// Publish this node's status on `/diagnostics` once per second from now on.
    pub fn start(node: &mut FlyNode) -> Result<Diagnostics, NodeError> {
        let clock = node.clock();
        Diagnostics::start_with_clock(node, clock)
    }

    /// Like [`Diagnostics::start`], stamped by `clock` (fly_drive: its own stand clock).
    pub fn start_with_clock(
        node: &mut FlyNode,
        clock: crate::clock::NodeClock,
    ) -> Result<Diagnostics, NodeError> {
        let publisher = node.publisher::<DiagnosticArray>(&fly_msgs::topics::DIAGNOSTICS)?;
        let state = Arc::new(Mutex::new(State {
            level: Level::Ok,
            message: "running".into(),
            values: BTreeMap::new(),
        }));
        let stats = node.stats_handle();
        let name = node.name().to_string();
        let fqn = node.fully_qualified_name();
        let shared = Arc::clone(&state);
        let shutdown = node.shutdown();
        let security = match &node.config().security {
            crate::security::Security::Off => "off".to_string(),
            crate::security::Security::On(e) => format!("enclave {}", e.name),
            crate::security::Security::Unsecured { reason } => format!("UNSECURED: {reason}"),
        };
        let unsecured = matches!(
            node.config().security,
            crate::security::Security::Unsecured { .. }
        );
        crate::exec::spawn(async move {
            let mut before: BTreeMap<String, Counts> = BTreeMap::new();
            let mut security_before = 0;
            let mut last = Instant::now();
            let mut tick = tokio::time::interval(Duration::from_secs(1));
            loop {
                tokio::select! {
                    _ = shutdown.wait() => break,
                    _ = tick.tick() => {}
                }
                let period_s = last.elapsed().as_secs_f64();
                last = Instant::now();
                let eps: Vec<(String, bool, Counts, Counts)> = stats
                    .lock()
                    .map(|v| v.clone())
                    .unwrap_or_default()
                    .iter()
                    .filter(|s| s.topic != "/diagnostics")
                    .map(|s| {
                        let now = counts(s);
                        let key = format!("{}{}", s.topic, s.outgoing);
                        let prev = before.insert(key, now).unwrap_or(Counts {
                            count: 0,
                            rejected: 0,
                        });
                        (s.topic.clone(), s.outgoing, prev, now)
                    })
                    .collect();
                let status = match shared.lock() {
                    Ok(st) => {
                        // The DDS stack's warnings, not shown (crate::logging).
                        let mut values = st.values.clone();
                        values.insert(
                            "dds_warnings_suppressed".into(),
                            crate::logging::middleware_suppressed().to_string(),
                        );
                        values.insert("security".into(), security.clone());
                        let (events, last) = crate::logging::security_events();
                        let mut level = st.level;
                        let mut message = st.message.clone();
                        if events > 0 {
                            values.insert("security_events".into(), events.to_string());
                            values.insert(
                                "security_last_event".into(),
                                last.clone().unwrap_or_default(),
                            );
                        }
                        // New security events (a peer rejected, an endpoint denied) and running
                        // unsecured are warnings.
                        let note = if events > security_before {
                            Some(format!(
                                "security: {} event(s): {}",
                                events - security_before,
                                last.unwrap_or_default()
                            ))
                        } else if unsecured {
                            Some(security.clone())
                        } else {
                            None
                        };
                        security_before = events;
                        if let Some(n) = note {
                            level = level.max(Level::Warn);
                            message = format!("{message}; {n}");
                        }
                        build_status(&name, &fqn, level, &message, &values, &eps, period_s)
                    }
                    Err(_) => continue,
                };
                let msg = DiagnosticArray {
                    header: fly_msgs::std_msgs::Header {
                        stamp: clock.now(),
                        frame_id: String::new(),
                    },
                    status: vec![status],
                };
                if let Err(e) = publisher.publish(msg) {
                    log::warn!("{e}");
                }
            }
        });
        Ok(Diagnostics { state })
    }

    /// Set the node's own level and message (rejections on top raise it to WARN).
    pub fn set_status(&self, level: Level, message: &str) {
        if let Ok(mut s) = self.state.lock() {
            s.level = level;
            s.message = message.to_string();
        }
    }

    /// Set one key/value (shown until changed).
    pub fn set_value(&self, key: &str, value: impl Into<String>) {
        if let Ok(mut s) = self.state.lock() {
            s.values.insert(key.to_string(), value.into());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_and_new_rejections_raise_the_level() {
        let mut values = BTreeMap::new();
        values.insert("watchdog".to_string(), "ok".to_string());
        let eps = vec![
            (
                "/fly/wing_angle".to_string(),
                true,
                Counts {
                    count: 100,
                    rejected: 0,
                },
                Counts {
                    count: 2100,
                    rejected: 0,
                },
            ),
            (
                "/fly/torque_setpoint".to_string(),
                false,
                Counts {
                    count: 5,
                    rejected: 1,
                },
                Counts {
                    count: 6,
                    rejected: 3,
                },
            ),
        ];
        let s = build_status(
            "fly_x",
            "/fly/fly_x",
            Level::Ok,
            "running",
            &values,
            &eps,
            1.0,
        );
        assert_eq!(s.level, DiagnosticStatus::WARN);
        assert!(
            s.message
                .contains("rejected 2 messages on /fly/torque_setpoint"),
            "{}",
            s.message
        );
        let get = |k: &str| {
            s.values
                .iter()
                .find(|kv| kv.key == k)
                .map(|kv| kv.value.clone())
        };
        assert_eq!(
            get("/fly/wing_angle published rate_hz").as_deref(),
            Some("2000.0")
        );
        assert_eq!(get("/fly/wing_angle published").as_deref(), Some("2100"));
        assert_eq!(get("/fly/torque_setpoint received").as_deref(), Some("6"));
        assert_eq!(get("/fly/torque_setpoint rejected").as_deref(), Some("3"));
        assert_eq!(get("watchdog").as_deref(), Some("ok"));
        // No new rejections: the node's own level stands.
        let calm = vec![(eps[1].0.clone(), false, eps[1].3, eps[1].3)];
        let s = build_status(
            "fly_x",
            "/fly/fly_x",
            Level::Ok,
            "running",
            &values,
            &calm,
            1.0,
        );
        assert_eq!(s.level, DiagnosticStatus::OK);
        assert_eq!(s.message, "running");
    }
}
