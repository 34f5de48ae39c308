//! Independent decoders read our CDR given only our rosbag2 definition text: mcap-ros2-support's
//! dynamic decoder and rosbags (what bag tools do with a flystand bag).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

use std::collections::BTreeMap;

use fly_msgs::{dynamic, registry};

mod common;

#[test]
fn mcap_ros2_and_rosbags_decode_every_type_from_our_definition_text() {
    let mut rng = common::Rng(0xDEAD_BEEF_1234_5678);
    let mut input = Vec::new();
    for t in registry() {
        let v = common::filled(t.spec(), &mut rng);
        let bytes = dynamic::encode(t.type_name, &v).unwrap();
        let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
        input.push(serde_json::json!({
            "type_name": t.type_name,
            "definition": t.definition,
            "cdr_hex": hex,
            "expected": v.to_json(),
        }));
    }
    let results: BTreeMap<String, BTreeMap<String, String>> =
        common::run_python("decode_check.py", &serde_json::Value::from(input));
    assert_eq!(results.len(), registry().len());
    let failures: Vec<String> = results
        .iter()
        .flat_map(|(ty, r)| {
            r.iter()
                .filter(|(_, v)| *v != "ok")
                .map(move |(who, v)| format!("{ty} via {who}: {v}"))
        })
        .collect();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
