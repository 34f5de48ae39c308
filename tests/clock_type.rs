//! `/clock` has one type on the wire, rosgraph_msgs/msg/Clock, as ROS 2 defines it: an
//! independent Cyclone DDS participant (`tests/python/dds_endpoints.py`) lists every writer and
//! reader of `rt/clock` in the running set (the drive's writer, each node's ros2-client spinner,
//! the nodes following `/clock`), and all carry `rosgraph_msgs::msg::dds_::Clock_`; no node logs
//! rustdds's "Inconsistent topic update". Pins the ros2-client patch (patched/README.md):
//! unpatched, every spinner reads `/clock` as `builtin_interfaces::msg::dds_::Time_`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod harness;

use std::time::Duration;

use harness::stand_set::{self, NODES};
use harness::{python, repo_root, Stand};
use serde_json::Value;

const CLOCK_TYPE: &str = "rosgraph_msgs::msg::dds_::Clock_";

#[test]
fn every_clock_endpoint_of_the_stand_carries_rosgraph_msgs_clock() {
    let mut stand = Stand::new("clock_type");
    stand_set::spawn_set(&mut stand, &|_| Vec::new());
    let script = repo_root().join("tests/python/dds_endpoints.py");
    let domain = stand.domain_id.to_string();
    let readers = NODES.len().to_string();
    let py = python();
    let peer = stand.spawn(
        "dds_endpoints",
        &py,
        &[
            script.to_str().expect("utf-8 path"),
            "--domain",
            &domain,
            "--topic",
            "rt/clock",
            "--min-writers",
            "1",
            "--min-readers",
            &readers,
            "--timeout",
            "60",
            "--settle",
            "2",
        ],
    );
    let st = peer.wait_exit(Duration::from_secs(90)).unwrap();
    let log = peer.log();
    assert!(
        st.success(),
        "the peer did not see the endpoints: {st}\n{log}"
    );
    let report: Value = log
        .lines()
        .rev()
        .find_map(|l| serde_json::from_str(l).ok())
        .unwrap_or_else(|| panic!("no JSON report in:\n{log}"));
    let types: Vec<&str> = ["writers", "readers"]
        .iter()
        .flat_map(|k| report[k].as_array().expect("array").iter())
        .map(|v| v.as_str().expect("type name"))
        .collect();
    assert!(
        types.len() > NODES.len(),
        "too few /clock endpoints: {report}"
    );
    assert!(
        types.iter().all(|t| *t == CLOCK_TYPE),
        "/clock carries more than {CLOCK_TYPE}: {report}"
    );
    for n in NODES {
        let p = stand.proc(n);
        assert!(p.try_status().is_none(), "{n} exited");
        let l = p.log();
        assert!(
            !l.contains("Inconsistent topic"),
            "{n} saw a second type on a topic:\n{l}"
        );
    }
}
