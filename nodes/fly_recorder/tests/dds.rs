//! Recorder node and player over real DDS. Run inside a loopback-only network namespace:
//! `unshare -n sh -c 'ip link set lo up && cargo test -p fly_recorder --offline --test dds'`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod common;

use std::path::Path;
use std::time::{Duration, Instant};

use fly_msgs::{sensor_msgs::JointState, topics};
use fly_node::{raw, testing::assert_private_netns, NodeBuilder, Shutdown};
use fly_recorder::dds::{self, PlayConfig, RecordConfig};
use fly_recorder::{BagMetadata, BagReader};
use futures::StreamExt;

const TIMEOUT: Duration = Duration::from_secs(30);

fn node(name: &str, ns: &str) -> fly_node::FlyNode {
    NodeBuilder::new(name)
        .args(["--ros-args", "-r", &format!("__ns:={ns}")])
        .build()
        .expect("node starts")
}

async fn wait_until(what: &str, mut cond: impl FnMut() -> bool) {
    let start = Instant::now();
    while !cond() {
        assert!(start.elapsed() < TIMEOUT, "timed out waiting for {what}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

fn listed(dir: &Path, topic: &str) -> u64 {
    BagMetadata::read_dir(dir).map_or(0, |m| {
        m.topics_with_message_count
            .iter()
            .find(|t| t.topic_metadata.name == topic)
            .map_or(0, |t| t.message_count)
    })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn records_every_reliable_message_then_plays_them_back_with_clock() {
    assert_private_netns();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("live");
    let ns = "/rt1";
    let wing = format!("{ns}/wing_angle");

    // Recorder.
    let mut rec_node = node("fly_recorder", ns);
    let stop = Shutdown::new();
    let cfg = RecordConfig {
        output: Some(dir.clone()),
        topics: vec!["wing_angle".into(), "/clock".into()],
        ..Default::default()
    };
    let sd = stop.clone();
    let recording = tokio::spawn(async move { dds::record(&mut rec_node, cfg, sd).await });

    // Publisher: 3000 JointState in bursts of 10 per ms.
    let mut pub_node = node("wing_pub", ns);
    let publisher = pub_node
        .publisher::<JointState>(&topics::WING_ANGLE)
        .unwrap();
    let participant = pub_node.context().domain_participant();
    wait_until("recorder's reader", || {
        raw::discovered_readers(&participant, &wing) >= 1
    })
    .await;
    let n = 3000u64;
    for i in 0..n {
        let m = JointState {
            name: vec!["left_stroke".into(), "right_stroke".into()],
            position: vec![i as f64 * 1e-3, -(i as f64) * 1e-3],
            ..Default::default()
        };
        publisher.publish(m).unwrap();
        if i % 10 == 9 {
            tokio::time::sleep(Duration::from_millis(1)).await;
        }
    }
    wait_until("all messages in the bag", || listed(&dir, &wing) == n).await;
    stop.trigger();
    let outcome = recording.await.unwrap().unwrap();
    let w = outcome.topics.iter().find(|t| t.topic == wing).unwrap();
    assert_eq!((w.received, w.written, w.dropped), (n, n, 0), "{w:?}");

    let bag = BagReader::open(&dir).unwrap();
    let msgs: Vec<_> = bag
        .messages(&fly_recorder::MessageFilter::topics([wing.as_str()]))
        .unwrap()
        .map(Result::unwrap)
        .collect();
    assert_eq!(msgs.len() as u64, n);
    for (i, m) in msgs.iter().enumerate() {
        let js: JointState = fly_msgs::cdr::decode(&m.data).unwrap();
        assert_eq!(
            js.position[0],
            i as f64 * 1e-3,
            "message {i} out of order or altered"
        );
        assert!(
            m.publish_time_ns <= m.log_time_ns + 1_000_000,
            "send time after receive time"
        );
    }
    common::assert_python_reads_all(&dir, &[(wing.as_str(), n)]);

    // Player -> a raw subscriber in the same namespace, and /clock.
    let sub_node = node("listener", ns);
    let sp = sub_node.context().domain_participant();
    let q: rustdds::QosPolicies = (&fly_node::qos::to_profile(&topics::WING_ANGLE.qos)).into();
    let t = raw::topic(&sp, &wing, "sensor_msgs::msg::dds_::JointState_", &q).unwrap();
    let reader = raw::RawReader::new(&sp, &t, &q).unwrap();
    let cq: rustdds::QosPolicies = (&fly_node::qos::to_profile(&topics::CLOCK.qos)).into();
    let ct = raw::topic(&sp, "/clock", "rosgraph_msgs::msg::dds_::Clock_", &cq).unwrap();
    let clock_reader = raw::RawReader::new(&sp, &ct, &cq).unwrap();
    let play_node = node("fly_player", ns);
    let play_cfg = PlayConfig {
        bag: dir.clone(),
        rate: 2.0,
        looped: false,
        topics: vec![],
        start_offset_s: 0.0,
        clock_hz: Some(50.0),
        delay_s: 0.0,
        wait_for_subscribers: vec!["1".parse().unwrap()],
        ..Default::default()
    };
    let sd = Shutdown::new();
    let player = tokio::spawn(async move { dds::play(&play_node, play_cfg, sd).await });
    let mut got = Vec::new();
    let mut clocks = 0u64;
    {
        let mut s = std::pin::pin!(reader.stream());
        let mut c = std::pin::pin!(clock_reader.stream());
        let start = Instant::now();
        while (got.len() as u64) < n {
            assert!(start.elapsed() < TIMEOUT, "played {} of {n}", got.len());
            tokio::select! {
                Some(Ok(x)) = s.next() => got.push(x.bytes),
                Some(Ok(_)) = c.next() => clocks += 1,
                _ = tokio::time::sleep(Duration::from_millis(100)) => {}
            }
        }
    }
    let published = player.await.unwrap().unwrap();
    assert_eq!(published[&wing], n);
    assert_eq!(got.len() as u64, n);
    assert_eq!(
        got[1234], msgs[1234].data,
        "played bytes equal recorded bytes"
    );
    assert!(clocks > 0, "no /clock published");
}
