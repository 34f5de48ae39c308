//! RIHS01 hashes against the independent `rosbags` implementation (Python venv from
//! scripts/python-env): our .msg texts hashed by rosbags, and for the standard types the hash
//! of rosbags' shipped ROS 2 Jazzy type store.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

use std::collections::BTreeMap;

use fly_msgs::registry;

mod common;

#[derive(serde::Deserialize)]
struct Rosbags {
    from_msg: BTreeMap<String, String>,
    jazzy: BTreeMap<String, Option<String>>,
}

#[test]
fn rihs01_matches_rosbags_and_ros2_jazzy() {
    let input: Vec<serde_json::Value> = registry()
        .iter()
        .map(|t| serde_json::json!({"type_name": t.type_name, "msg_text": t.msg_text}))
        .collect();
    let theirs: Rosbags = common::run_python("rosbags_hashes.py", &serde_json::Value::from(input));
    let mut checked_jazzy = 0;
    for t in registry() {
        let ours = t.type_hash();
        assert_eq!(
            Some(&ours.to_string()),
            theirs.from_msg.get(t.type_name),
            "{}: our hash differs from rosbags' hash of the same .msg",
            t.type_name
        );
        match theirs.jazzy.get(t.type_name) {
            Some(Some(jazzy)) => {
                assert_eq!(ours, jazzy, "{}: differs from ROS 2 Jazzy", t.type_name);
                checked_jazzy += 1;
            }
            _ => assert_eq!(
                t.package, "fly_msgs",
                "{} is a standard type but not in rosbags' Jazzy store",
                t.type_name
            ),
        }
    }
    let standard = registry()
        .iter()
        .filter(|t| t.package != "fly_msgs")
        .count();
    assert_eq!(checked_jazzy, standard);
}
