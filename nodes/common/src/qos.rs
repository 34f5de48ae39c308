//! The topic table's QoS (plain data in `fly_msgs::topics`) as ros2-client / rustdds QoS.

use std::time::Duration;

use fly_msgs::topics::{Durability, History, Liveliness, Qos, Reliability};
use ros2_client::qos::{self as rq, QosProfile, WhenFull};

/// How long a reliable `publish` may wait for room in a full send window before it fails (a
/// keep-all writer, or a congested local socket: a keep-last writer never waits for readers).
pub const RELIABLE_MAX_BLOCKING: Duration = Duration::from_millis(100);

/// Convert a table QoS to a ros2-client profile (which ros2-client turns into rustdds
/// `QosPolicies`). History `Unknown` (a discovered endpoint) becomes keep-last 10, as
/// `ros2 topic echo` subscribes.
pub fn to_profile(q: &Qos) -> QosProfile {
    let ns = |d: Option<u64>| d.map(Duration::from_nanos);
    QosProfile {
        reliability: match q.reliability {
            Reliability::Reliable => rq::Reliability::Reliable {
                when_full: WhenFull::Wait(RELIABLE_MAX_BLOCKING),
            },
            Reliability::BestEffort => rq::Reliability::BestEffort,
        },
        durability: match q.durability {
            Durability::Volatile => rq::Durability::Volatile,
            Durability::TransientLocal => rq::Durability::TransientLocal,
        },
        history: match q.history {
            History::KeepLast(d) => rq::History::KeepLast { depth: d as usize },
            History::KeepAll => rq::History::KeepAll,
            History::Unknown => rq::History::KeepLast { depth: 10 },
        },
        deadline: ns(q.deadline_ns),
        lifespan: ns(q.lifespan_ns),
        liveliness: match q.liveliness {
            Liveliness::Automatic => rq::Liveliness::Automatic,
            Liveliness::ManualByTopic => rq::Liveliness::ManualByTopic,
        },
        liveliness_lease: ns(q.liveliness_lease_ns),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rustdds::{policy, QosPolicies};

    #[test]
    fn table_qos_reaches_rustdds_policies() {
        let p: QosPolicies = (&to_profile(&fly_msgs::topics::WING_ANGLE.qos)).into();
        assert!(matches!(
            p.reliability(),
            Some(policy::Reliability::Reliable { .. })
        ));
        assert_eq!(p.history(), Some(policy::History::KeepLast { depth: 200 }));
        assert_eq!(p.durability(), Some(policy::Durability::TransientLocal));
        let p: QosPolicies = (&to_profile(&fly_msgs::topics::TORQUE_SETPOINT.qos)).into();
        assert_eq!(p.durability(), Some(policy::Durability::Volatile));
        let p: QosPolicies = (&to_profile(&fly_msgs::topics::CLOCK.qos)).into();
        assert_eq!(p.reliability(), Some(policy::Reliability::BestEffort));
        assert_eq!(p.history(), Some(policy::History::KeepLast { depth: 1 }));
        let p: QosPolicies = (&to_profile(&fly_msgs::topics::EXPERIMENT_EVENT.qos)).into();
        assert_eq!(p.durability(), Some(policy::Durability::TransientLocal));
    }
}
