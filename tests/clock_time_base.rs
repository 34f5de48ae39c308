//! The bag's time base (docs/stand-time.md, "Time base"): a lockstep experiment's bag has every
//! stamp within one drive block (0.01 s) of its log time, stamps in stand time (from the stand
//! epoch, 2000-01-01), `/clock` of one type, and `clock_mode` and `loop_delay_s` in its
//! metadata; a `flystand launch --record` bag has every log time in stand time too. Run inside a
//! private network namespace:
//! `unshare -n sh -c 'ip link set lo up && cargo test --test clock_time_base'`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod harness;

use std::time::Duration;

use fly_msgs::stand_time::EPOCH_NS;
use harness::stand_set;

/// One drive block at the stand's defaults (100 samples at 10 kHz) [ns].
const BLOCK_NS: i64 = 10_000_000;

#[test]
fn every_stamp_lies_within_a_block_of_its_log_time() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    stand_set::run_experiment(
        "clock_time_base",
        "config/experiments/closed_loop_short.yaml",
        &out,
        &stand_set::params_file(),
        &[],
        Duration::from_secs(170),
    );
    let bag = fly_recorder::BagReader::open(out.join("bag")).expect("open bag");
    let clocks: Vec<_> = bag.topics().iter().filter(|t| t.name == "/clock").collect();
    assert_eq!(clocks.len(), 1, "one /clock topic: {clocks:?}");
    assert_eq!(&*clocks[0].type_name, "rosgraph_msgs/msg/Clock");
    let meta = bag.run_parameters();
    assert_eq!(
        meta.get("clock_mode").map(String::as_str),
        Some("lockstep"),
        "{meta:?}"
    );
    assert!(
        meta.get("loop_delay_s")
            .is_some_and(|v| v.parse::<f64>().is_ok()),
        "{meta:?}"
    );
    let (mut stamped, mut far) = (0usize, Vec::new());
    let all = fly_recorder::MessageFilter::default();
    // The stand's last time, from /clock: no log time may lie beyond it (a message with no
    // stamp of its own, such as the latched /robot_description, is logged in stand time too).
    let clock_end = bag
        .messages(&fly_recorder::MessageFilter {
            topics: vec!["/clock".into()],
            ..Default::default()
        })
        .expect("messages")
        .filter_map(|m| leading_time(&m.expect("message").data))
        .max()
        .expect("a /clock message");
    for m in bag.messages(&all).expect("messages") {
        let m = m.expect("message");
        let log = m.log_time_ns as i64;
        assert!(
            log >= EPOCH_NS - BLOCK_NS,
            "{}: log time {log} ns before the stand epoch (not stand time)",
            m.topic
        );
        assert!(
            log <= clock_end + BLOCK_NS,
            "{}: log time {log} ns after the stand's last /clock {clock_end} (not stand time)",
            m.topic
        );
        // Header or own time first (std_msgs/Header, rosgraph_msgs/Clock): sec, nanosec.
        let Some(t) = leading_time(&m.data) else {
            continue;
        };
        if t <= 0 || m.topic.ends_with("/rosout") {
            continue;
        }
        let def = fly_msgs::lookup(&m.type_name)
            .map(|i| i.definition)
            .unwrap_or("");
        let first = def
            .lines()
            .map(|l| l.split('#').next().unwrap_or("").trim())
            .find(|l| !l.is_empty() && !l.contains('='))
            .unwrap_or("");
        if !(first.starts_with("std_msgs/Header") || first.starts_with("builtin_interfaces/Time")) {
            continue;
        }
        stamped += 1;
        if (t - log).abs() > BLOCK_NS {
            far.push(format!("{} stamp {t} log {log}", m.topic));
        }
    }
    assert!(stamped > 1000, "only {stamped} stamped messages");
    assert!(
        far.is_empty(),
        "{} far from their log time: {:?}",
        far.len(),
        &far[..far.len().min(10)]
    );
}

#[test]
fn a_launch_recording_logs_every_message_in_stand_time() {
    // `flystand launch --record`: the recorder starts before the stand has a time, so what comes
    // first (the latched description, the nodes' first log lines) is logged at the stand epoch,
    // never at the wall clock, and the bag says the drive's clock mode.
    let mut stand = harness::Stand::new("clock_time_base_launch");
    let bag = stand.dir.path().join("bag");
    let strokes =
        stand_set::probe::<fly_msgs::fly::StrokeEstimate>(&stand, &fly_msgs::topics::STROKE);
    stand_set::launch_with(&mut stand, &["--record", bag.to_str().unwrap()], &[]);
    strokes
        .wait_for(Duration::from_secs(60), "10 strokes", |m| m.len() >= 10)
        .unwrap();
    drop(strokes);
    let p = stand.proc("launch");
    p.signal(libc::SIGINT);
    assert!(
        p.wait_exit(Duration::from_secs(30)).unwrap().success(),
        "{}",
        p.log()
    );
    let bag = fly_recorder::BagReader::open(&bag).expect("open bag");
    assert_eq!(
        bag.run_parameters().get("clock_mode").map(String::as_str),
        Some("lockstep")
    );
    let (mut n, mut wall) = (0usize, Vec::new());
    for m in bag
        .messages(&fly_recorder::MessageFilter::default())
        .expect("messages")
    {
        let m = m.expect("message");
        n += 1;
        // Stand time is 2000-01-01 plus seconds; the wall clock is decades later.
        if (m.log_time_ns as i64) > EPOCH_NS + 86_400 * 1_000_000_000 {
            wall.push(format!("{} at {}", m.topic, m.log_time_ns));
        }
    }
    assert!(n > 1000, "only {n} messages");
    assert!(wall.is_empty(), "logged at wall time: {wall:?}");
}

fn leading_time(cdr: &[u8]) -> Option<i64> {
    let h = cdr.get(..12)?;
    let (sec, nsec) = if h[1] == 1 {
        (
            i32::from_le_bytes([h[4], h[5], h[6], h[7]]),
            u32::from_le_bytes([h[8], h[9], h[10], h[11]]),
        )
    } else {
        (
            i32::from_be_bytes([h[4], h[5], h[6], h[7]]),
            u32::from_be_bytes([h[8], h[9], h[10], h[11]]),
        )
    };
    Some(i64::from(sec) * 1_000_000_000 + i64::from(nsec))
}
