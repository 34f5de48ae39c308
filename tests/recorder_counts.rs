//! Nothing lost (issue #6 item 2): the whole node set runs with `fly_recorder` on every topic of
//! the table, at the default rates of `config/stand.yaml` and again with `/fly/wing_angle` at
//! 10 kHz; the publishers are stopped first, the recorder once its bag lists everything they
//! said they published (each node logs `published N on TOPIC` per publisher at shutdown), and
//! then, per reliable topic, the finished bag's count (metadata.yaml and the MCAP messages read
//! back) must equal the publishers' own count. Best-effort topics: the recorder's sequence-gap
//! count (`dropped <topic>` in the bag's custom_data, and its summary line) is reported.
//!
//! Run inside a private network namespace (scripts/test does):
//! `unshare -n sh -c 'ip link set lo up && cargo test --offline --test recorder_counts'`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod harness;

use std::collections::BTreeMap;
use std::time::Duration;

use fly_msgs::fly::StrokeEstimate;
use fly_msgs::topics::{self, Reliability};
use fly_recorder::BagMetadata;
use harness::stand_set::{self, listed_counts, published_counts, NODES};
use harness::{wait_until, Stand};

/// Stand time recorded after the set flies, s (real time: the stand runs at real-time factor 1).
const FLY_S: f64 = 3.0;

/// Runs the set with the recorder, `plant_rate_hz` for wing_angle/wing_forces; returns the
/// report lines. Panics on the first reliable topic whose bag count differs from its publishers'.
fn check_counts(name: &str, plant_rate_hz: f64) -> Vec<String> {
    let mut stand = Stand::new(name);
    let bag = stand.dir.path().join("bag");
    // The recorder first, so its readers exist when the nodes' writers appear.
    stand_set::spawn_recorder(&mut stand, &bag, &[]);
    let strokes = stand_set::probe::<StrokeEstimate>(&stand, &topics::STROKE);
    let rate = format!("publish_rate_hz:={plant_rate_hz}");
    let wing_rate = format!("wing_sample_rate_hz:={plant_rate_hz}");
    stand_set::spawn_set(&mut stand, &|n| match n {
        "fly_plant" => vec!["-p".into(), rate.clone()],
        "fly_estimator" => vec!["-p".into(), wing_rate.clone()],
        _ => Vec::new(),
    });
    strokes
        .wait_for(Duration::from_secs(60), "10 valid strokes", |m| {
            m.iter().filter(|(_, s)| s.valid).count() >= 10
        })
        .unwrap();
    drop(strokes);
    // FLY_S more seconds of wing angles in the bag (metadata.yaml is rewritten every second).
    let wing = stand_set::name(&topics::WING_ANGLE);
    let start = listed_counts(&bag).get(&wing).copied().unwrap_or(0);
    let want = start + (FLY_S * plant_rate_hz) as u64;
    wait_until(Duration::from_secs(60), "wing angles in the bag", || {
        listed_counts(&bag).get(&wing).copied().unwrap_or(0) >= want
    })
    .unwrap_or_else(|e| panic!("{e}; bag lists {:?}", listed_counts(&bag)));
    stand.assert_all_running();

    // Stop the publishers: the drive (the source) first, then downstream.
    let mut published = BTreeMap::new();
    for n in NODES.iter().rev() {
        let p = stand.proc(n);
        p.signal(libc::SIGTERM);
        let st = p.wait_exit(Duration::from_secs(15)).unwrap();
        assert!(st.success(), "{n} exited with {st}");
        for (t, c) in published_counts(&p.log()) {
            *published.entry(t).or_insert(0u64) += c;
        }
    }
    assert!(
        published.get(&wing).copied().unwrap_or(0) >= want,
        "the plant's shutdown lines report too few wing angles: {published:?}"
    );
    let reliable = stand_set::reliable_published(&published);
    // The recorder has everything once its bag lists every published message but those
    // published before it was matched with their writer (live counts in metadata.yaml).
    let done = stand_set::wait_bag_lists_all(&bag, &reliable, Duration::from_secs(30));
    let rec = stand.proc("fly_recorder");
    rec.signal(libc::SIGINT);
    let st = rec.wait_exit(Duration::from_secs(30)).unwrap();
    assert!(st.success(), "fly_recorder exited with {st}");
    let summary = rec.log();

    let meta = BagMetadata::read_dir(&bag).expect("metadata.yaml");
    // Started without --custom-data: the recorder wrote the clock mode fly_drive announced.
    assert_eq!(
        meta.custom_data
            .as_ref()
            .and_then(|m| m.get("clock_mode"))
            .map(String::as_str),
        Some("lockstep"),
        "{:?}",
        meta.custom_data
    );
    let read = stand_set::mcap_counts(&bag);
    let mut report = vec![format!(
        "{name}: wing_angle at {plant_rate_hz} Hz, {} messages in the bag",
        meta.message_count
    )];
    let (lines, bad) = stand_set::reliable_count_report(&bag, &reliable);
    report.extend(lines);
    for t in topics::ALL
        .iter()
        .filter(|t| t.qos.reliability == Reliability::BestEffort)
    {
        let n = stand_set::name(t);
        let dropped = meta
            .custom_data
            .as_ref()
            .and_then(|m| m.get(&format!("dropped {n}")).cloned());
        report.push(format!(
            "  {n} (best effort): recorded {}, published {}, lost as sequence gaps {}",
            read.get(&n).copied().unwrap_or(0),
            published.get(&n).copied().unwrap_or(0),
            dropped.as_deref().unwrap_or("(not reported)")
        ));
        assert!(
            dropped.is_some(),
            "the bag's custom_data has no `dropped {n}` entry: {:?}",
            meta.custom_data
        );
        assert!(
            summary.contains(&n),
            "the recorder's summary does not list {n}:\n{summary}"
        );
    }
    eprintln!("{}", report.join("\n"));
    assert!(
        bad.is_empty() && done.is_ok(),
        "messages lost on reliable topics ({}):\n{}\n{}",
        done.err().unwrap_or_default(),
        bad.join("\n"),
        report.join("\n")
    );
    assert!(reliable.len() >= 8, "too few topics checked: {reliable:?}");
    report
}

/// One stand at a time: two would share the machine's 2 cores and distort each other.
static ONE_STAND: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[test]
fn the_bag_holds_every_reliable_message_at_default_rates() {
    let _one = ONE_STAND.lock().unwrap_or_else(|e| e.into_inner());
    let rate = stand_set::file_param_f64("fly_plant", "publish_rate_hz", 2000.0);
    check_counts("counts_default", rate);
}

#[test]
fn the_bag_holds_every_reliable_message_with_wing_angle_at_10_khz() {
    let _one = ONE_STAND.lock().unwrap_or_else(|e| e.into_inner());
    check_counts("counts_10khz", 10_000.0);
}
