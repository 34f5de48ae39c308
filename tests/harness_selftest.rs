//! The harness itself: logs are captured, children die with the stand, waits time out with a
//! message, and a probe in one process receives what another process publishes over DDS.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod harness;

use std::time::Duration;

use harness::{wait_until, Stand};

#[test]
fn captures_logs_and_kills_children_on_drop() {
    let pid;
    {
        let mut stand = Stand::new_without_dds("selftest_logs");
        let p = stand.spawn("sleeper", "sh", &["-c", "echo started-ok; exec sleep 300"]);
        p.wait_log(Duration::from_secs(10), "started-ok").unwrap();
        pid = p.pid();
        assert!(p.try_status().is_none(), "sleeper exited early");
    }
    // The stand has been dropped: the child must be gone (reaped, so no /proc entry).
    wait_until(Duration::from_secs(5), "child to disappear", || {
        !std::path::Path::new(&format!("/proc/{pid}")).exists()
    })
    .unwrap();
}

#[test]
fn wait_until_reports_timeout_with_its_subject() {
    let err = wait_until(Duration::from_millis(30), "the impossible", || false).unwrap_err();
    assert!(err.contains("the impossible"), "{err}");
}

#[test]
fn exit_status_of_a_failing_child_is_seen() {
    let mut stand = Stand::new_without_dds("selftest_exit");
    let p = stand.spawn("failer", "sh", &["-c", "echo bye >&2; exit 3"]);
    let st = p.wait_exit(Duration::from_secs(10)).unwrap();
    assert_eq!(st.code(), Some(3));
    assert!(
        p.log().contains("bye"),
        "stderr not captured: {:?}",
        p.log()
    );
}

/// `std_msgs/msg/String`, as a serde struct in .msg field order.
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone)]
struct RosString {
    data: String,
}

/// Child half of `probe_receives_from_another_process`: publishes until killed.
#[test]
#[ignore = "run as a child process by probe_receives_from_another_process"]
fn publisher_child() {
    let Ok(domain) = std::env::var("ROS_DOMAIN_ID") else {
        return;
    };
    use ros2_client::*;
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let ctx = Context::with_options(ContextOptions::new().domain_id(domain.parse().unwrap()))
            .unwrap();
        let mut node = ctx
            .new_node(
                NodeName::new("/", "harness_child").unwrap(),
                NodeOptions::new().enable_rosout(false),
            )
            .unwrap();
        let qos = QosProfile::publisher_default();
        let t = node
            .create_topic(
                &Name::new("/harness", "chatter").unwrap(),
                MessageTypeName::new("std_msgs", "String"),
                &qos,
            )
            .unwrap();
        let publisher = node.create_publisher::<RosString>(&t, None).unwrap();
        tokio::spawn(node.spinner().unwrap().spin());
        println!("publisher up");
        for i in 0u64.. {
            let _ = publisher.publish(RosString {
                data: format!("hello {i}"),
            });
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    });
}

#[test]
fn probe_receives_from_another_process() {
    let mut stand = Stand::new("selftest_probe");
    let probe = stand.probe::<RosString>("/harness/chatter", "std_msgs", "String");
    let me = std::env::current_exe().unwrap();
    stand.spawn(
        "publisher",
        &me,
        &["--exact", "publisher_child", "--ignored", "--nocapture"],
    );
    probe
        .wait_for(Duration::from_secs(20), "5 messages", |m| m.len() >= 5)
        .unwrap();
    probe.with(|m| {
        assert!(m.iter().all(|(_, s)| s.data.starts_with("hello ")));
        let idx: Vec<u64> = m
            .iter()
            .map(|(_, s)| s.data[6..].parse().unwrap())
            .collect();
        assert!(idx.windows(2).all(|w| w[1] > w[0]), "out of order: {idx:?}");
    });
}
