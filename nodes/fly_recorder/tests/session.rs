//! The recording session: many producers, nothing lost, and a write error surfaces.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod common;

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use common::*;
use fly_recorder::session::{system_clock, Clock};
use fly_recorder::{BagReader, Recorder, WriterOptions};

#[test]
fn concurrent_bursts_are_all_written_in_order_per_topic() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("burst");
    let topics = vec![
        string_topic("/fly/a"),
        v3s_topic("/fly/b"),
        string_topic("/fly/c"),
    ];
    let (rec, sinks) =
        Recorder::start(&dir, WriterOptions::default(), topics, system_clock()).unwrap();
    let per_topic = 20_000u64;
    let threads: Vec<_> = sinks
        .into_iter()
        .enumerate()
        .map(|(k, sink)| {
            std::thread::spawn(move || {
                for i in 0..per_topic {
                    let t = 1_000_000_000 + i * 1000 + k as u64;
                    let data = if k == 1 {
                        v3s_cdr(t, "body", [i as f64, 0.0, 0.0])
                    } else {
                        string_cdr(&format!("{k}:{i}"))
                    };
                    sink.record(t, t - 1, data).unwrap();
                }
            })
        })
        .collect();
    for t in threads {
        t.join().unwrap();
    }
    let (summary, reports) = rec.stop().unwrap();
    assert_eq!(summary.metadata.message_count, 3 * per_topic);
    for r in &reports {
        assert_eq!(
            (r.received, r.written, r.dropped),
            (per_topic, per_topic, 0),
            "{r:?}"
        );
    }
    let custom = summary.metadata.custom_data.clone().unwrap();
    assert_eq!(custom["received /fly/b"], per_topic.to_string());
    assert_eq!(custom["dropped /fly/b"], "0");
    let bag = BagReader::open(&dir).unwrap();
    let a: Vec<_> = bag
        .messages(&fly_recorder::MessageFilter::topics(["/fly/a"]))
        .unwrap()
        .map(Result::unwrap)
        .collect();
    assert_eq!(a.len() as u64, per_topic);
    assert!(a
        .iter()
        .enumerate()
        .all(|(i, m)| m.data == string_cdr(&format!("0:{i}"))));
    assert_python_reads_all(
        &dir,
        &[
            ("/fly/a", per_topic),
            ("/fly/b", per_topic),
            ("/fly/c", per_topic),
        ],
    );
}

#[test]
fn idle_recording_still_flushes_on_the_clock() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("idle");
    let now = Arc::new(AtomicU64::new(0));
    let n2 = now.clone();
    let clock: Clock = Arc::new(move || n2.load(Ordering::SeqCst));
    let opts = WriterOptions {
        flush_interval_ns: 40_000_000,
        ..Default::default()
    };
    let (rec, sinks) = Recorder::start(&dir, opts, vec![string_topic("/fly/a")], clock).unwrap();
    for i in 0..10 {
        sinks[0].record(i, i, string_cdr("x")).unwrap();
    }
    let start = Instant::now();
    loop {
        // Nothing more arrives; only the clock moves on.
        now.fetch_add(50_000_000, Ordering::SeqCst);
        let listed = fly_recorder::BagMetadata::read_dir(&dir).map_or(0, |m| m.message_count);
        if listed == 10 {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "metadata.yaml not rewritten: {:?}",
            fly_recorder::BagMetadata::read_dir(&dir)
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    rec.stop().unwrap();
}

#[test]
fn a_write_error_stops_the_session_and_is_returned() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("full");
    let opts = WriterOptions {
        io_byte_limit: Some(32 * 1024),
        chunk_bytes: 4096,
        ..Default::default()
    };
    let (rec, sinks) =
        Recorder::start(&dir, opts, vec![string_topic("/fly/a")], system_clock()).unwrap();
    let start = Instant::now();
    let mut i = 0u64;
    while !rec.has_failed() {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "writer never failed"
        );
        // Incompressible payloads fill the injected disk quickly.
        let s: String = (0..64)
            .map(|k| char::from(b'a' + ((i * 7919 + k * 104729) % 26) as u8))
            .collect();
        if sinks[0].record(i, i, string_cdr(&s)).is_err() {
            break;
        }
        i += 1;
    }
    let e = rec.stop().unwrap_err().to_string();
    assert!(e.contains("no space left on device"), "{e}");
    let bag = BagReader::open_salvage(&dir).unwrap();
    assert!(bag.message_count() > 0);
}
