//! Recorder throughput: the same messages written (1) by `BagWriter` directly, (2) through the
//! recording session (channel + writer thread, as the recorder node does), and (3) by the `mcap`
//! crate alone with the same options (zstd chunks of 1 MiB, one thread, message indexes).
//! Prints msgs/s and MB/s (payload bytes) per variant, median of several runs.
//!
//! `cargo bench -p fly_recorder --bench recorder_throughput`
#![allow(clippy::unwrap_used, clippy::expect_used)] // bench: not production code

use std::collections::BTreeMap;
use std::time::Instant;

use fly_recorder::session::system_clock;
use fly_recorder::{BagWriter, Recorder, WriterOptions};

const N: u64 = 200_000;

/// One way of writing a bag of the given messages into a directory.
type Variant = fn(&std::path::Path, &[Vec<u8>]);
const RUNS: usize = 5;

fn payload(i: u64, len: usize) -> Vec<u8> {
    // CDR-like: header, then slowly varying doubles (compressible like real samples).
    let mut v = vec![0u8, 1, 0, 0];
    let mut k = 0u64;
    while v.len() < len {
        v.extend_from_slice(&((i + k) as f64 * 1e-4).sin().to_le_bytes());
        k += 1;
    }
    v.truncate(len);
    v
}

fn spec(name: &str) -> fly_recorder::TopicSpec {
    fly_recorder::topics::spec_for_type(
        name,
        "sensor_msgs/msg/JointState",
        &fly_msgs::topics::WING_ANGLE.qos,
    )
    .expect("JointState is registered")
}

fn bag_writer(dir: &std::path::Path, msgs: &[Vec<u8>]) {
    let mut w = BagWriter::create(dir, WriterOptions::default()).unwrap();
    let t = w.add_topic(spec("/fly/wing_angle")).unwrap();
    for (i, m) in msgs.iter().enumerate() {
        let ts = 1_000_000_000 + i as u64 * 100_000;
        w.write(t, ts, ts, m).unwrap();
        if i % 1000 == 0 {
            w.tick(ts).unwrap();
        }
    }
    w.finish().unwrap();
}

fn session(dir: &std::path::Path, msgs: &[Vec<u8>]) {
    let (rec, sinks) = Recorder::start(
        dir,
        WriterOptions::default(),
        vec![spec("/fly/wing_angle")],
        system_clock(),
    )
    .unwrap();
    for (i, m) in msgs.iter().enumerate() {
        let ts = 1_000_000_000 + i as u64 * 100_000;
        sinks[0].record(ts, ts, m.clone()).unwrap();
    }
    rec.stop().unwrap();
}

fn mcap_direct(dir: &std::path::Path, msgs: &[Vec<u8>]) {
    std::fs::create_dir(dir).unwrap();
    let f = std::io::BufWriter::with_capacity(
        256 * 1024,
        std::fs::File::create(dir.join("d_0.mcap")).unwrap(),
    );
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .compression(Some(mcap::Compression::Zstd))
        .compression_threads(0)
        .chunk_size(Some(1024 * 1024))
        .create(f)
        .unwrap();
    let s = spec("/fly/wing_angle");
    let schema = w
        .add_schema(&s.type_name, "ros2msg", s.definition.as_bytes())
        .unwrap();
    let meta = BTreeMap::from([
        (
            "offered_qos_profiles".to_string(),
            s.offered_qos_profiles.clone(),
        ),
        ("topic_type_hash".to_string(), s.type_hash.clone()),
    ]);
    let ch = w.add_channel(schema, &s.name, "cdr", &meta).unwrap();
    for (i, m) in msgs.iter().enumerate() {
        let ts = 1_000_000_000 + i as u64 * 100_000;
        let h = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: i as u32,
            log_time: ts,
            publish_time: ts,
        };
        w.write_to_known_channel(&h, m).unwrap();
    }
    w.finish().unwrap();
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let tmp = tempfile::tempdir().unwrap();
    println!("{N} messages per run, median of {RUNS} runs, zstd chunks of 1 MiB");
    println!("| payload | writer | msgs/s | MB/s (payload) | ratio to mcap |");
    println!("|---|---|---|---|---|");
    for len in [150usize, 1000] {
        let msgs: Vec<Vec<u8>> = (0..N).map(|i| payload(i, len)).collect();
        let bytes = (N as usize * len) as f64;
        let variants: [(&str, Variant); 3] = [
            ("mcap crate direct", mcap_direct),
            ("BagWriter", bag_writer),
            ("Recorder session (thread + channel)", session),
        ];
        let mut base = 0.0;
        for (k, (name, f)) in variants.iter().enumerate() {
            let mut secs = Vec::new();
            for r in 0..RUNS {
                let dir = tmp.path().join(format!("{len}_{k}_{r}"));
                let t = Instant::now();
                f(&dir, &msgs);
                secs.push(t.elapsed().as_secs_f64());
                std::fs::remove_dir_all(&dir).unwrap();
            }
            let s = median(secs);
            let rate = N as f64 / s;
            if k == 0 {
                base = rate;
            }
            println!(
                "| {len} B | {name} | {:.0} | {:.1} | {:.2} |",
                rate,
                bytes / s / 1e6,
                rate / base
            );
        }
    }
}
