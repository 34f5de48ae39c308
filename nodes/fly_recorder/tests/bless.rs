//! `bag bless` / regression comparison: a changed field is named with its topic, time and both
//! values; tolerances; replacing the golden bag.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod common;

use common::*;
use fly_recorder::bless::{diff, diff_with, replace};
use fly_recorder::{BagWriter, WriterOptions};

const T0: u64 = 1_797_155_383_000_000_000;

fn bag(dir: &std::path::Path, z_of: impl Fn(u64) -> f64, events: u64) {
    let mut w = BagWriter::create(dir, WriterOptions::default()).unwrap();
    let tq = w.add_topic(v3s_topic("/fly/torque_setpoint")).unwrap();
    let ev = w.add_topic(string_topic("/fly/event")).unwrap();
    for i in 0..100u64 {
        let t = T0 + i * 10_000_000;
        w.write(tq, t, t, &v3s_cdr(T0, "body", [0.0, 1e-6, z_of(i)]))
            .unwrap();
    }
    for i in 0..events {
        w.write(ev, T0 + i, T0 + i, &string_cdr("step")).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn a_changed_field_is_named_with_topic_time_and_both_values() {
    let tmp = tempfile::tempdir().unwrap();
    let (g, r) = (tmp.path().join("golden"), tmp.path().join("rec"));
    bag(&g, |i| i as f64 * 1e-7, 2);
    bag(
        &r,
        |i| {
            if i >= 40 {
                i as f64 * 1e-7 + 5e-9
            } else {
                i as f64 * 1e-7
            }
        },
        3,
    );
    let d = diff(&g, &r).unwrap();
    assert!(!d.is_empty());
    let t = &d.topics["/fly/torque_setpoint"];
    assert_eq!(t.differing, 60);
    let first = t.first.as_ref().unwrap();
    assert_eq!(first.index, 40);
    assert!((first.time_s - 0.4).abs() < 1e-9, "{first:?}");
    assert_eq!(first.field, "vector.z");
    assert_ne!(first.golden, first.recorded);
    let e = &d.topics["/fly/event"];
    assert_eq!((e.golden_count, e.recorded_count), (2, 3));
    let text = d.to_string();
    assert!(text.contains("/fly/torque_setpoint: 100 -> 100 message(s), 60 differ; first #40 at t=0.400000 s: vector.z"), "{text}");

    // Within a relative tolerance of 1e-6 (at least absolute below 1) the torques agree.
    let d = diff_with(&g, &r, 1e-6).unwrap();
    assert_eq!(d.topics["/fly/torque_setpoint"].differing, 0);

    replace(&r, &g).unwrap();
    assert!(diff(&g, &r).unwrap().is_empty());
    assert!(
        g.join("golden_0.mcap").is_file(),
        "file names follow the golden bag"
    );
    assert_eq!(diff(&g, &r).unwrap().to_string(), "no change\n");
}

/// Issue #6, item 5: every golden bag under `bags/` is opened and every message decoded by the
/// independent readers (rosbags directory reader and AnyReader, mcap + mcap-ros2-support), and
/// their counts match metadata.yaml.
#[test]
fn the_golden_bags_are_read_in_full_by_the_independent_readers() {
    let bags = repo_root().join("bags");
    let mut dirs: Vec<_> = std::fs::read_dir(&bags)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("metadata.yaml").is_file())
        .collect();
    dirs.sort();
    let names: Vec<String> = dirs
        .iter()
        .map(|d| d.file_name().unwrap().to_string_lossy().to_string())
        .collect();
    for fixed in ["delta2_sweep", "nominal_80hz", "yaw_step_closed_loop"] {
        assert!(
            names.iter().any(|n| n == fixed),
            "bags/{fixed} missing: {names:?}"
        );
    }
    for d in &dirs {
        let m = fly_recorder::BagMetadata::read_dir(d).unwrap();
        let expected: Vec<(&str, u64)> = m
            .topics_with_message_count
            .iter()
            .map(|t| (t.topic_metadata.name.as_str(), t.message_count))
            .collect();
        assert!(m.message_count > 0, "{}: empty", d.display());
        assert_python_reads_all(d, &expected);
    }
}
