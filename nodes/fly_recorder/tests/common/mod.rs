//! Test fixtures: two standard message types with hand-written CDR, and the independent Python
//! readers (tests/python/bag_read.py).
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use fly_recorder::qos::{self, Durability, QosProfile, Reliability};
use fly_recorder::TopicSpec;

pub const STRING_DEF: &str = "string data\n";
pub const STRING_HASH: &str =
    "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18";
pub const V3S_HASH: &str =
    "RIHS01_d4829622288cbb443886e7ea94ea5671a3b1be6bab4ad04224432a65f7d7887a";
const SEP: &str =
    "================================================================================";

pub fn v3s_def() -> String {
    format!(
        "std_msgs/Header header\ngeometry_msgs/Vector3 vector\n{SEP}\nMSG: std_msgs/Header\n\
         builtin_interfaces/Time stamp\nstring frame_id\n{SEP}\nMSG: builtin_interfaces/Time\n\
         int32 sec\nuint32 nanosec\n{SEP}\nMSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
    )
}

pub fn string_topic(name: &str) -> TopicSpec {
    TopicSpec {
        name: name.into(),
        type_name: "std_msgs/msg/String".into(),
        definition: STRING_DEF.into(),
        type_hash: STRING_HASH.into(),
        offered_qos_profiles: qos::render_v9(&[QosProfile::keep_last(
            10,
            Reliability::Reliable,
            Durability::TransientLocal,
        )]),
    }
}

pub fn v3s_topic(name: &str) -> TopicSpec {
    TopicSpec {
        name: name.into(),
        type_name: "geometry_msgs/msg/Vector3Stamped".into(),
        definition: v3s_def(),
        type_hash: V3S_HASH.into(),
        offered_qos_profiles: qos::render_v9(&[QosProfile::keep_last(
            200,
            Reliability::BestEffort,
            Durability::Volatile,
        )]),
    }
}

fn push_string(out: &mut Vec<u8>, s: &str) {
    while !(out.len() - 4).is_multiple_of(4) {
        out.push(0);
    }
    out.extend_from_slice(&(s.len() as u32 + 1).to_le_bytes());
    out.extend_from_slice(s.as_bytes());
    out.push(0);
}

/// CDR (XCDR1, little endian) of std_msgs/String.
pub fn string_cdr(s: &str) -> Vec<u8> {
    let mut out = vec![0, 1, 0, 0];
    push_string(&mut out, s);
    out
}

/// CDR of geometry_msgs/Vector3Stamped.
pub fn v3s_cdr(t_ns: u64, frame: &str, v: [f64; 3]) -> Vec<u8> {
    let mut out = vec![0, 1, 0, 0];
    out.extend_from_slice(&((t_ns / 1_000_000_000) as i32).to_le_bytes());
    out.extend_from_slice(&((t_ns % 1_000_000_000) as u32).to_le_bytes());
    push_string(&mut out, frame);
    while !(out.len() - 4).is_multiple_of(8) {
        out.push(0);
    }
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
    out
}

pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs the independent Python readers on `bags`; returns their JSON verdict.
pub fn python_read(bags: &[&Path]) -> serde_json::Value {
    // scripts/test resolves the venv before entering the network namespace.
    let python = match std::env::var("FLYSTAND_PYTHON") {
        Ok(p) if !p.is_empty() => p,
        _ => {
            let env = std::process::Command::new(repo_root().join("scripts/python-env"))
                .output()
                .expect("run scripts/python-env");
            assert!(
                env.status.success(),
                "python-env failed: {}",
                String::from_utf8_lossy(&env.stderr)
            );
            String::from_utf8(env.stdout).unwrap().trim().to_string()
        }
    };
    let out = std::process::Command::new(python)
        .arg(repo_root().join("tests/python/bag_read.py"))
        .args(bags)
        .output()
        .expect("run bag_read.py");
    assert!(
        out.status.success(),
        "bag_read.py failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("bag_read.py prints JSON")
}

/// Asserts that every independent reader decoded every message metadata.yaml lists.
pub fn assert_python_reads_all(bag: &Path, expected: &[(&str, u64)]) {
    let v = python_read(&[bag]);
    let r = &v[bag.to_str().unwrap()];
    assert_eq!(r["problems"], serde_json::json!([]), "problems: {r:#}");
    for key in ["metadata", "reader", "anyreader", "mcap"] {
        for (topic, n) in expected {
            let got = r[key][topic].as_u64().unwrap_or(0);
            assert_eq!(
                got, *n,
                "{key} read {got} messages on {topic}, expected {n}: {r:#}"
            );
        }
    }
}
