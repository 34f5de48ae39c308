//! RIHS01 hashes against the independent `rosbags` implementation (Python venv from
//! scripts/python-env): our .msg texts hashed by rosbags, and for the standard types the hash
//! of rosbags' shipped ROS 2 Jazzy type store.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Stdio};

use fly_msgs::registry;

fn python() -> PathBuf {
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scripts/python-env");
    let out = Command::new(&script)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", script.display()));
    assert!(
        out.status.success(),
        "{} failed: {}",
        script.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    PathBuf::from(String::from_utf8_lossy(&out.stdout).trim())
}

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
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/python/rosbags_hashes.py");
    let mut child = Command::new(python())
        .arg(&script)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn python");
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(serde_json::to_string(&input).unwrap().as_bytes())
        .expect("write stdin");
    let out = child.wait_with_output().expect("python output");
    assert!(
        out.status.success(),
        "rosbags_hashes.py failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let theirs: Rosbags = serde_json::from_slice(&out.stdout).expect("json from python");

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
