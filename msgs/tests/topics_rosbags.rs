//! rosbags' rosbag2 metadata reader parses our offered_qos_profiles text to the same policies
//! (its bag reader pairs metadata.yaml topics with MCAP channels by these values).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

use fly_msgs::topics::{self, Durability, History, Qos, Reliability};

mod common;

fn expected(q: &Qos) -> serde_json::Value {
    let dur = |ns: Option<u64>| match ns {
        None => serde_json::json!({"sec": 9_223_372_036u64, "nsec": 854_775_807u64}),
        Some(ns) => serde_json::json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000}),
    };
    serde_json::json!({
        "history": match q.history {
            History::KeepLast(_) => "keep_last",
            History::KeepAll => "keep_all",
            History::Unknown => "unknown",
        },
        "depth": q.depth(),
        "reliability": match q.reliability {
            Reliability::Reliable => "reliable",
            Reliability::BestEffort => "best_effort",
        },
        "durability": match q.durability {
            Durability::Volatile => "volatile",
            Durability::TransientLocal => "transient_local",
        },
        "deadline": dur(q.deadline_ns),
        "lifespan": dur(q.lifespan_ns),
        "liveliness": "automatic",
        "liveliness_lease_duration": dur(q.liveliness_lease_ns),
        "avoid_ros_namespace_conventions": false,
    })
}

#[test]
fn rosbags_reads_our_offered_qos_profiles() {
    let mut profiles: Vec<Vec<Qos>> = topics::all().iter().map(|t| vec![t.qos]).collect();
    profiles.push(
        topics::all()
            .iter()
            .map(|t| t.qos.as_discovered())
            .collect(),
    );
    let texts: Vec<String> = profiles
        .iter()
        .map(|p| topics::offered_qos_profiles_yaml(p))
        .collect();
    let parsed: Vec<serde_json::Value> =
        common::run_python("rosbags_qos.py", &serde_json::json!(texts));
    assert_eq!(parsed.len(), profiles.len());
    for (p, got) in profiles.iter().zip(&parsed) {
        let want = serde_json::Value::Array(p.iter().map(expected).collect());
        assert_eq!(&want, got, "{}", topics::offered_qos_profiles_yaml(p));
    }
}
