//! `flystand bag play` of bags nobody here wrote (rosbag2's own test bags, MCAP and sqlite3,
//! nodes/fly_recorder/tests/fixtures/rosbag2/): an Eclipse Cyclone DDS subscriber receives every
//! message of the played topic, equal to what `rosbags` decodes from the bag.
//! Run inside a private network namespace:
//! `unshare -n sh -c 'ip link set lo up && cargo test --test rosbag2_play'`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod harness;

use std::path::{Path, PathBuf};
use std::time::Duration;

use harness::{bin_path, Stand};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("nodes/fly_recorder/tests/fixtures/rosbag2")
        .join(name)
}

/// `topic`'s messages in `bag` as rosbags decodes them (tests/python/rosbag2_messages.py).
fn rosbags_messages(bag: &Path, topic: &str) -> Vec<serde_json::Value> {
    let v = harness::python_json("rosbag2_messages.py", &[bag.as_os_str(), topic.as_ref()]);
    v["messages"].as_array().unwrap().clone()
}

/// Plays `/topic` (std_msgs/msg/String) of `bag` to a Cyclone DDS reader; returns what it got.
fn play_to_cyclone(name: &str, bag: &Path, expected: usize) -> Vec<serde_json::Value> {
    let mut stand = Stand::new(name);
    let domain = stand.domain_id.to_string();
    let count = expected.to_string();
    let peer = harness::repo_root().join("tests/python/cyclone_peer.py");
    stand.spawn(
        "cyclone",
        harness::python(),
        &[
            peer.to_str().unwrap(),
            "recv",
            "--topic",
            "rt/topic",
            "--type",
            "String",
            "--count",
            &count,
            "--timeout",
            "90",
            "--domain",
            &domain,
        ],
    );
    // The player waits for the Cyclone reader (and its acknowledgement of the first sample),
    // so nothing is lost to discovery; at 10x the 4.5 s bag takes half a second.
    let play = stand.spawn(
        "play",
        bin_path("flystand"),
        &[
            "bag",
            "play",
            bag.to_str().unwrap(),
            "--topics",
            "/topic",
            "--wait-for-subscribers",
            "1",
            "--rate",
            "10",
        ],
    );
    let st = play.wait_exit(Duration::from_secs(90)).unwrap();
    let log = play.log();
    assert!(st.success(), "bag play {}: {log}", bag.display());
    let peer = stand.proc("cyclone");
    let st = peer.wait_exit(Duration::from_secs(90)).unwrap();
    let log = peer.log();
    assert!(st.success(), "cyclone reader: {log}");
    let last = log.lines().rev().find(|l| l.starts_with('{')).unwrap();
    let v: serde_json::Value = serde_json::from_str(last).unwrap();
    v["samples"].as_array().unwrap().clone()
}

#[test]
fn rosbag2_test_bags_play_to_an_independent_subscriber_mcap_and_sqlite3() {
    for (name, bag) in [
        ("rosbag2_play_mcap", "v4_talker"),
        ("rosbag2_play_sqlite3", "v4_talker_sqlite3"),
    ] {
        let bag = fixture(bag);
        let want = rosbags_messages(&bag, "/topic");
        assert_eq!(want.len(), 10, "{}: {want:?}", bag.display());
        let got = play_to_cyclone(name, &bag, want.len());
        assert_eq!(got, want, "{}", bag.display());
    }
}
