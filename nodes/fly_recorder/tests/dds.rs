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

/// A node on its own DDS domain (a test's `/clock` must not reach another test's recorder).
fn node_in(name: &str, ns: &str, domain: u16) -> fly_node::FlyNode {
    NodeBuilder::new(name)
        .args(["--ros-args", "-r", &format!("__ns:={ns}")])
        .env([("ROS_DOMAIN_ID", domain.to_string())])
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
    // The recording's publisher goes first: a new reader would get its last samples
    // (wing_angle is transient-local).
    drop(publisher);
    drop(pub_node);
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

/// `bag play --clock` on a bag that recorded its own `/clock` (the stand's, in stand time):
/// as rosbag2 does, the bag's `/clock` is not played; the only `/clock` is the player's, in the
/// bag's log time, monotonic.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_clock_the_bags_own_clock_is_not_played() {
    use fly_msgs::{builtin_interfaces::Time, rosgraph_msgs::Clock};
    assert_private_netns();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("clocked");
    let names = vec!["/clock".to_string(), "wing_angle".to_string()];
    let specs = fly_recorder::topics::select(&names, "/fly").unwrap();
    let mut w =
        fly_recorder::BagWriter::create(&dir, fly_recorder::WriterOptions::default()).unwrap();
    let ids: Vec<_> = specs.into_iter().map(|s| w.add_topic(s).unwrap()).collect();
    let log0: u64 = 1_797_000_000_000_000_000;
    let n = 300u64;
    for k in 0..n {
        let log = log0 + k * 10_000_000;
        // The stand's clock: 1000 s plus, far from the log times.
        let clock = Clock {
            clock: Time::from_nanos(1_000_000_000_000 + k as i64 * 10_000_000),
        };
        w.write(ids[0], log, log, &fly_msgs::cdr::encode(&clock).unwrap())
            .unwrap();
        let js = JointState::default();
        w.write(ids[1], log, log, &fly_msgs::cdr::encode(&js).unwrap())
            .unwrap();
    }
    w.finish().unwrap();

    let sub_node = node_in("clock_listener", "/fly", 41);
    let sp = sub_node.context().domain_participant();
    let cq: rustdds::QosPolicies = (&fly_node::qos::to_profile(&topics::CLOCK.qos)).into();
    let ct = raw::topic(&sp, "/clock", "rosgraph_msgs::msg::dds_::Clock_", &cq).unwrap();
    let clock_reader = raw::RawReader::new(&sp, &ct, &cq).unwrap();
    let play_node = node_in("fly_player", "/fly", 41);
    let play_cfg = PlayConfig {
        bag: dir.clone(),
        rate: 2.0,
        clock_hz: Some(100.0),
        // Discovery of the test's /clock reader (a clock missed early only shortens the list).
        delay_s: 0.5,
        ..Default::default()
    };
    let sd = Shutdown::new();
    let player = tokio::spawn(async move { dds::play(&play_node, play_cfg, sd).await });
    let mut clocks = Vec::new();
    {
        let mut c = std::pin::pin!(clock_reader.stream());
        let start = Instant::now();
        loop {
            assert!(start.elapsed() < TIMEOUT, "player did not finish");
            tokio::select! {
                Some(Ok(x)) = c.next() => {
                    let m: Clock = fly_msgs::cdr::decode(&x.bytes).unwrap();
                    clocks.push(m.clock.to_nanos());
                }
                _ = tokio::time::sleep(Duration::from_millis(100)) => {
                    if player.is_finished() {
                        break;
                    }
                }
            }
        }
    }
    let published = player.await.unwrap().unwrap();
    assert!(!published.contains_key("/clock"), "{published:?}");
    assert!(clocks.len() > 10, "{} clocks", clocks.len());
    let (lo, hi) = (log0 as i64, (log0 + n * 10_000_000) as i64);
    assert!(
        clocks.iter().all(|c| (lo..=hi).contains(c)),
        "a /clock outside the bag's log times (the bag's own?): {clocks:?}"
    );
    assert!(
        clocks.windows(2).all(|w| w[0] <= w[1]),
        "/clock not monotonic: {clocks:?}"
    );
}

/// Recording a lockstep run with `use_sim_time`, a message that has no stamp of its own and comes
/// before the stand has any time (the latched `/robot_description`, received as soon as the recorder
/// matches, before the drive's first block) is logged at the stand epoch: a bag's log times
/// are all stand time, never the wall clock (a Foxglove timeline would otherwise span 26
/// years).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_sim_time_a_message_before_the_stand_starts_is_logged_at_the_stand_epoch() {
    assert_private_netns();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("epoch");
    let ns = "/rt3";
    let mut rec_node = NodeBuilder::new("fly_recorder")
        .args([
            "--ros-args",
            "-r",
            &format!("__ns:={ns}"),
            "-p",
            "use_sim_time:=true",
        ])
        .env([("ROS_DOMAIN_ID", "43".to_string())])
        .build()
        .expect("node starts");
    let mut pub_node = node_in("state_publisher", ns, 43);
    let publisher = pub_node
        .publisher::<fly_msgs::std_msgs::String>(&topics::ROBOT_DESCRIPTION)
        .unwrap();
    publisher
        .publish(fly_msgs::std_msgs::String {
            data: "<robot name=\"r\"/>".into(),
        })
        .unwrap();
    let stop = Shutdown::new();
    let cfg = RecordConfig {
        output: Some(dir.clone()),
        topics: vec!["/robot_description".into(), "/clock".into()],
        // As the experiment's recorder: the run is a lockstep one.
        run_parameters: [("clock_mode".to_string(), "lockstep".to_string())].into(),
        ..Default::default()
    };
    let sd = stop.clone();
    let recording = tokio::spawn(async move { dds::record(&mut rec_node, cfg, sd).await });
    wait_until("the description in the bag", || {
        listed(&dir, "/robot_description") == 1
    })
    .await;
    stop.trigger();
    recording.await.unwrap().unwrap();
    let bag = BagReader::open(&dir).unwrap();
    let m: Vec<_> = bag
        .messages(&fly_recorder::MessageFilter::topics(["/robot_description"]))
        .unwrap()
        .map(Result::unwrap)
        .collect();
    assert_eq!(m.len(), 1);
    assert_eq!(
        m[0].log_time_ns as i64,
        fly_msgs::stand_time::EPOCH_NS,
        "logged on the wall clock, not at the stand epoch"
    );
}
