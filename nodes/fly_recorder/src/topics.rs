//! Bag topics from the topic table (`fly_msgs::topics`) and the type registry.

use crate::error::{BagError, BagResult};
use crate::writer::TopicSpec;
use fly_msgs::topics::{offered_qos_profiles_yaml, Qos, Topic};

/// The bag topic of a table row in `namespace`: definition, RIHS01 hash and the table's QoS
/// as offered QoS.
pub fn spec_for(topic: &Topic, namespace: &str) -> TopicSpec {
    let info = topic.type_info();
    TopicSpec {
        name: topic.resolve(namespace),
        type_name: topic.type_name.to_string(),
        definition: info.definition.to_string(),
        type_hash: info.type_hash().to_string(),
        offered_qos_profiles: offered_qos_profiles_yaml(&[topic.qos]),
    }
}

/// A bag topic of any registered type (for topics outside the table).
pub fn spec_for_type(name: &str, type_name: &str, qos: &Qos) -> BagResult<TopicSpec> {
    let info = fly_msgs::lookup(type_name).ok_or_else(|| BagError::Topic {
        topic: name.to_string(),
        reason: format!("type {type_name} is not in the fly_msgs registry"),
    })?;
    Ok(TopicSpec {
        name: name.to_string(),
        type_name: type_name.to_string(),
        definition: info.definition.to_string(),
        type_hash: info.type_hash().to_string(),
        offered_qos_profiles: offered_qos_profiles_yaml(&[*qos]),
    })
}

/// Table topics for `record`: all (`-a` or an empty selection) but `stand/progress`, or the
/// named ones, resolved in `namespace`. An unknown name is an error listing the known ones.
/// `stand/progress` is recorded only when named: how the nodes batch their progress depends on
/// the scheduling, so a bag holding it would differ between two runs of a plan.
pub fn select(names: &[String], namespace: &str) -> BagResult<Vec<TopicSpec>> {
    let all = fly_msgs::topics::all();
    if names.is_empty() {
        return Ok(all
            .iter()
            .filter(|t| t.name != fly_msgs::topics::STAND_PROGRESS.name)
            .map(|t| spec_for(t, namespace))
            .collect());
    }
    names
        .iter()
        .map(|n| {
            fly_msgs::topics::lookup(n, namespace)
                .map(|t| spec_for(t, namespace))
                .ok_or_else(|| BagError::Topic {
                    topic: n.clone(),
                    reason: format!(
                        "not in the topic table; known: {}",
                        all.iter()
                            .map(|t| t.resolve(namespace))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_topics_carry_definition_hash_and_qos() {
        let s = spec_for(&fly_msgs::topics::WING_ANGLE, "/fly");
        assert_eq!(s.name, "/fly/wing_angle");
        assert_eq!(s.type_name, "sensor_msgs/msg/JointState");
        assert!(s.definition.contains("MSG: std_msgs/Header"));
        assert!(s.type_hash.starts_with("RIHS01_"));
        let q = crate::qos::parse(&s.offered_qos_profiles).unwrap();
        assert_eq!(q[0].depth, 200);
        let all = select(&[], "/fly2").unwrap();
        assert_eq!(all.len(), fly_msgs::topics::all().len() - 1);
        assert!(!all.iter().any(|t| t.name == "/fly2/stand/progress"));
        assert!(all.iter().any(|t| t.name == "/fly2/stroke"));
        assert!(all.iter().any(|t| t.name == "/clock"));
        let e = select(&["/fly/nope".into()], "/fly")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("/fly/nope") && e.contains("/fly/wing_angle"),
            "{e}"
        );
    }
}
