//! The storage layer end to end: bags written here are read back by our reader and by the
//! independent Python readers; splits, crashes, full disks and foreign files.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod common;

use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

use common::*;
use fly_recorder::reindex::ReindexOptions;
use fly_recorder::{
    reindex, BagError, BagInfo, BagReader, BagWriter, MessageFilter, WriterOptions,
};

const T0: u64 = 1_797_155_383_000_000_000;

/// Writes `n` String messages on /fly/event and `n` Vector3Stamped on /fly/torque, 1 ms apart,
/// the torque stamps 0.5 ms behind the events (interleaved out of write order).
fn write_sample(dir: &Path, n: u64, opts: WriterOptions) -> BagWriter {
    let mut w = BagWriter::create(dir, opts).unwrap();
    let ev = w.add_topic(string_topic("/fly/event")).unwrap();
    let tq = w.add_topic(v3s_topic("/fly/torque")).unwrap();
    for i in 0..n {
        let t = T0 + i * 1_000_000;
        w.write(ev, t, t - 10, &string_cdr(&format!("event {i}")))
            .unwrap();
        let tt = t.saturating_sub(500_000).max(T0);
        w.write(tq, tt, tt - 20, &v3s_cdr(tt, "body", [i as f64, 0.5, -1.0]))
            .unwrap();
        w.tick(t).unwrap();
    }
    w
}

#[test]
fn round_trip_in_log_time_order_and_every_independent_reader_decodes_all() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run1");
    let mut opts = WriterOptions::default();
    opts.custom_data
        .insert("experiment".into(), "nominal".into());
    let summary = write_sample(&dir, 500, opts).finish().unwrap();
    assert_eq!(summary.metadata.message_count, 1000);
    assert!(dir.join("run1_0.mcap").is_file());

    let r = BagReader::open(&dir).unwrap();
    assert_eq!(r.message_count(), 1000);
    assert_eq!(r.run_parameters()["experiment"], "nominal");
    assert!(r.run_parameters()["flystand_version"].starts_with("flystand "));
    let all: Vec<_> = r
        .messages(&MessageFilter::default())
        .unwrap()
        .map(Result::unwrap)
        .collect();
    assert_eq!(all.len(), 1000);
    assert!(all.windows(2).all(|w| w[0].log_time_ns <= w[1].log_time_ns));
    let ev: Vec<_> = r
        .messages(&MessageFilter::topics(["/fly/event"]))
        .unwrap()
        .map(Result::unwrap)
        .collect();
    assert_eq!(ev.len(), 500);
    assert_eq!(ev[7].data, string_cdr("event 7"));
    assert_eq!(ev[7].publish_time_ns, T0 + 7_000_000 - 10);
    assert_eq!(ev[7].sequence, 8);
    assert_eq!(&*ev[7].type_name, "std_msgs/msg/String");

    let info = BagInfo::of(&r);
    let text = info.to_string();
    assert!(text.contains("Messages:          1000"), "{text}");
    assert!(text.contains("Topic: /fly/torque | Type: geometry_msgs/msg/Vector3Stamped | Count: 500 | Serialization Format: cdr"), "{text}");
    assert!(info.warnings.is_empty() && info.damage.is_empty(), "{text}");

    assert_python_reads_all(&dir, &[("/fly/event", 500), ("/fly/torque", 500)]);
}

#[test]
fn splits_by_size_and_by_duration_into_numbered_files() {
    let tmp = tempfile::tempdir().unwrap();
    let by_size = tmp.path().join("sized");
    let opts = WriterOptions {
        max_file_bytes: Some(16 * 1024),
        chunk_bytes: 4 * 1024,
        ..Default::default()
    };
    write_sample(&by_size, 2000, opts).finish().unwrap();
    let r = BagReader::open(&by_size).unwrap();
    let files: Vec<_> = r.files().map(|(p, n)| (p.to_owned(), n)).collect();
    assert!(files.len() >= 3, "{files:?}");
    for (i, (p, _)) in files.iter().enumerate() {
        assert_eq!(
            p.file_name().unwrap().to_str().unwrap(),
            format!("sized_{i}.mcap")
        );
    }
    assert_eq!(r.message_count(), 4000);
    let m = r.metadata().unwrap();
    assert_eq!(m.files.iter().map(|f| f.message_count).sum::<u64>(), 4000);
    let all: Vec<_> = r
        .messages(&Default::default())
        .unwrap()
        .map(Result::unwrap)
        .collect();
    assert!(all.windows(2).all(|w| w[0].log_time_ns <= w[1].log_time_ns));

    let by_time = tmp.path().join("timed");
    let opts = WriterOptions {
        max_file_duration_ns: Some(250_000_000),
        ..Default::default()
    };
    write_sample(&by_time, 1000, opts).finish().unwrap();
    let r = BagReader::open(&by_time).unwrap();
    assert_eq!(r.files().count(), 4, "1 s of messages in 0.25 s files");
    for f in &r.metadata().unwrap().files {
        assert!(f.duration.nanoseconds < 250_000_000, "{f:?}");
    }
    assert_python_reads_all(&by_size, &[("/fly/event", 2000), ("/fly/torque", 2000)]);
    assert_python_reads_all(&by_time, &[("/fly/event", 1000), ("/fly/torque", 1000)]);
}

#[test]
fn existing_output_is_never_overwritten_without_the_flag() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("b");
    write_sample(&dir, 3, WriterOptions::default())
        .finish()
        .unwrap();
    let e = BagWriter::create(&dir, WriterOptions::default())
        .err()
        .unwrap();
    assert!(matches!(e, BagError::OutputExists { .. }), "{e}");
    assert_eq!(BagReader::open(&dir).unwrap().message_count(), 6);
    let opts = WriterOptions {
        overwrite: true,
        ..Default::default()
    };
    write_sample(&dir, 1, opts).finish().unwrap();
    assert_eq!(BagReader::open(&dir).unwrap().message_count(), 2);
}

/// All files below `dir` with their bytes (to prove nothing was touched).
fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            for (k, v) in snapshot(&p) {
                out.insert(format!("{}/{k}", p.display()), v);
            }
        } else {
            out.insert(p.display().to_string(), std::fs::read(&p).unwrap());
        }
    }
    out
}

#[test]
fn overwrite_replaces_only_a_bag_flystand_wrote_and_deletes_nothing_else() {
    let tmp = tempfile::tempdir().unwrap();
    let force = || WriterOptions {
        overwrite: true,
        ..Default::default()
    };
    // A bag of ours with one foreign file beside it; a folder without metadata.yaml; a bag whose
    // metadata.yaml another tool wrote; a plain file; a subfolder in an otherwise good bag.
    let extra = tmp.path().join("extra");
    write_sample(&extra, 2, WriterOptions::default())
        .finish()
        .unwrap();
    std::fs::write(extra.join("notes.txt"), "my notes").unwrap();
    let plain = tmp.path().join("plain");
    std::fs::create_dir(&plain).unwrap();
    std::fs::write(plain.join("thesis.tex"), "chapter 1").unwrap();
    let foreign = tmp.path().join("foreign");
    write_sample(&foreign, 2, WriterOptions::default())
        .finish()
        .unwrap();
    let md = std::fs::read_to_string(foreign.join("metadata.yaml")).unwrap();
    let md: String = md
        .lines()
        .filter(|l| !l.contains("flystand_version"))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(foreign.join("metadata.yaml"), md).unwrap();
    let file = tmp.path().join("file.txt");
    std::fs::write(&file, "data").unwrap();
    let nested = tmp.path().join("nested");
    write_sample(&nested, 2, WriterOptions::default())
        .finish()
        .unwrap();
    std::fs::create_dir(nested.join("plots")).unwrap();
    let before = snapshot(tmp.path());
    for (dir, why) in [
        (&extra, "\"notes.txt\""),
        (&plain, "no metadata.yaml"),
        (&foreign, "not written by flystand"),
        (&file, "not a directory"),
        (&nested, "directory \"plots\""),
    ] {
        let e = BagWriter::create(dir, force()).err().unwrap();
        assert!(matches!(e, BagError::NotReplaceable { .. }), "{e}");
        let msg = e.to_string();
        assert!(
            msg.contains(&dir.display().to_string()) && msg.contains(why),
            "{msg}"
        );
        assert!(msg.contains("nothing was deleted"), "{msg}");
    }
    assert_eq!(
        snapshot(tmp.path()),
        before,
        "a refused --force touched files"
    );
    // A bag of ours (split into several files) is replaced.
    let ours = tmp.path().join("ours");
    let opts = WriterOptions {
        max_file_bytes: Some(2048),
        ..Default::default()
    };
    write_sample(&ours, 200, opts).finish().unwrap();
    write_sample(&ours, 1, force()).finish().unwrap();
    assert_eq!(BagReader::open(&ours).unwrap().message_count(), 2);
}

#[test]
fn bad_options_are_rejected_with_the_range() {
    let tmp = tempfile::tempdir().unwrap();
    let opts = WriterOptions {
        max_file_bytes: Some(10),
        ..Default::default()
    };
    let e = BagWriter::create(tmp.path().join("x"), opts).err().unwrap();
    assert!(e.to_string().contains(">= 1024"), "{e}");
    let mut w = BagWriter::create(tmp.path().join("y"), WriterOptions::default()).unwrap();
    let mut spec = string_topic("relative");
    assert!(w
        .add_topic(spec.clone())
        .unwrap_err()
        .to_string()
        .contains("absolute"));
    spec.name = "/ok".into();
    w.add_topic(spec.clone()).unwrap();
    assert!(w.add_topic(spec).unwrap_err().to_string().contains("twice"));
    assert!(w
        .write(5, T0, T0, b"")
        .unwrap_err()
        .to_string()
        .contains("no such topic"));
}

/// Child side of the kill test: records forever, flushing every 50 ms of wall time.
#[test]
#[ignore = "run by killed_recording_is_readable_and_reindexed"]
fn child_recorder_writes_until_killed() {
    let Ok(dir) = std::env::var("FLY_BAG_CHILD_DIR") else {
        return;
    };
    let opts = WriterOptions {
        flush_interval_ns: 50_000_000,
        ..Default::default()
    };
    let mut w = BagWriter::create(&dir, opts).unwrap();
    let ev = w.add_topic(string_topic("/fly/event")).unwrap();
    let start = Instant::now();
    let mut i = 0u64;
    loop {
        let now = T0 + start.elapsed().as_nanos() as u64;
        w.write(ev, now, now, &string_cdr(&format!("event {i}")))
            .unwrap();
        w.tick(now).unwrap();
        i += 1;
        std::thread::sleep(Duration::from_micros(200));
    }
}

fn wait_for(what: &str, timeout: Duration, mut cond: impl FnMut() -> bool) {
    let start = Instant::now();
    while !cond() {
        assert!(start.elapsed() < timeout, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn listed_count(dir: &Path) -> u64 {
    fly_recorder::BagMetadata::read_dir(dir).map_or(0, |m| m.message_count)
}

#[test]
fn killed_recording_is_readable_and_reindexed() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("killed");
    let mut child = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--ignored",
            "--exact",
            "child_recorder_writes_until_killed",
            "--nocapture",
        ])
        .env("FLY_BAG_CHILD_DIR", &dir)
        .spawn()
        .unwrap();
    wait_for("500 flushed messages", Duration::from_secs(60), || {
        listed_count(&dir) >= 500
    });
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let listed = listed_count(&dir);

    let e = BagReader::open(&dir)
        .err()
        .expect("a killed bag has no footer");
    assert!(matches!(e, BagError::Unindexed { .. }), "{e}");
    assert!(e.to_string().contains("reindex"), "{e}");
    let lenient = BagReader::open_salvage(&dir).unwrap();
    let readable = lenient.message_count();
    assert!(readable >= listed, "readable {readable} < listed {listed}");
    assert_eq!(lenient.damage().len(), 1);
    let info = BagInfo::of(&lenient).to_string();
    assert!(
        info.contains("Damaged:") && info.contains("reindex"),
        "{info}"
    );

    let report = reindex(&dir, &ReindexOptions::default()).unwrap();
    assert_eq!(report.messages, readable);
    assert_eq!(report.output, tmp.path().join("killed_reindexed"));
    let fixed = BagReader::open(&report.output).unwrap();
    assert_eq!(fixed.message_count(), readable);
    assert!(dir.join("killed_0.mcap").exists(), "original untouched");
    let e = reindex(&dir, &ReindexOptions::default()).unwrap_err();
    assert!(matches!(e, BagError::OutputExists { .. }), "{e}");
    assert_python_reads_all(&report.output, &[("/fly/event", readable)]);

    let report = reindex(
        &dir,
        &ReindexOptions {
            in_place: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(report.output, dir);
    assert_eq!(BagReader::open(&dir).unwrap().message_count(), readable);
}

#[test]
fn full_disk_stops_with_a_clear_error_and_leaves_a_readable_bag() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("full");
    let opts = WriterOptions {
        io_byte_limit: Some(64 * 1024),
        chunk_bytes: 8 * 1024,
        compress: false,
        ..Default::default()
    };
    let mut w = BagWriter::create(&dir, opts).unwrap();
    let ev = w.add_topic(string_topic("/fly/event")).unwrap();
    let mut err = None;
    for i in 0..100_000u64 {
        let t = T0 + i * 1_000_000;
        if let Err(e) = w.write(ev, t, t, &string_cdr(&format!("event {i:08}"))) {
            err = Some(e);
            break;
        }
    }
    let err = err.expect("the injected disk limit stops the writer");
    let text = err.to_string();
    assert!(text.contains("no space left on device"), "{text}");
    assert!(text.contains("full_0.mcap"), "{text}");
    let flushed = w.messages_flushed();
    assert!(flushed > 0);
    assert!(
        w.write(ev, T0, T0, b"x").is_err(),
        "a failed writer stays closed"
    );
    drop(w);

    let r = BagReader::open_salvage(&dir).unwrap();
    // The chunk whose index write failed may be complete too.
    let readable = r.message_count();
    assert!(
        readable >= flushed && readable < 100_000,
        "{readable} vs {flushed}"
    );
    let report = reindex(&dir, &ReindexOptions::default()).unwrap();
    assert_eq!(report.messages, readable);
    assert_python_reads_all(&report.output, &[("/fly/event", readable)]);
}

#[test]
fn truncated_and_corrupt_files_say_what_is_wrong_and_how_much_was_readable() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("t");
    let opts = WriterOptions {
        chunk_bytes: 4 * 1024,
        ..Default::default()
    };
    write_sample(&dir, 1000, opts).finish().unwrap();
    let file = dir.join("t_0.mcap");
    let bytes = std::fs::read(&file).unwrap();
    std::fs::write(&file, &bytes[..bytes.len() / 2]).unwrap();
    let e = BagReader::open(&dir).err().unwrap();
    assert!(matches!(e, BagError::Unindexed { .. }), "{e}");
    let r = BagReader::open_salvage(&dir).unwrap();
    let d = &r.damage()[0];
    assert!(d.messages_read > 0 && d.messages_read < 2000, "{d}");
    assert!(
        d.bytes_readable <= d.file_bytes && d.file_bytes == (bytes.len() / 2) as u64,
        "{d}"
    );
    assert!(d.to_string().contains("truncated after"), "{d}");

    // Corrupt a chunk's compressed bytes in a complete bag.
    let dir2 = tmp.path().join("c");
    write_sample(&dir2, 1000, WriterOptions::default())
        .finish()
        .unwrap();
    let file = dir2.join("c_0.mcap");
    let mut bytes = std::fs::read(&file).unwrap();
    let mid = bytes.len() / 3;
    for b in &mut bytes[mid..mid + 64] {
        *b ^= 0xa5;
    }
    std::fs::write(&file, &bytes).unwrap();
    let result = BagReader::open(&dir2).and_then(|r| {
        r.messages(&Default::default())?
            .collect::<Result<Vec<_>, _>>()
            .map(|v| v.len())
    });
    let e = result.expect_err("corruption is detected");
    assert!(e.to_string().contains("c_0.mcap"), "{e}");
}

fn foreign_mcap(path: &Path, profile: &str, schema_encoding: &str) {
    let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::WriteOptions::new()
        .profile(profile)
        .create(f)
        .unwrap();
    let s = w
        .add_schema("std_msgs/msg/String", schema_encoding, b"string data\n")
        .unwrap();
    let c = w.add_channel(s, "/x", "cdr", &BTreeMap::new()).unwrap();
    let h = mcap::records::MessageHeader {
        channel_id: c,
        sequence: 1,
        log_time: T0,
        publish_time: T0,
    };
    w.write_to_known_channel(&h, &string_cdr("hi")).unwrap();
    w.finish().unwrap();
}

#[test]
fn foreign_bags_are_named_as_such() {
    let tmp = tempfile::tempdir().unwrap();
    // Wrong profile.
    let dir = tmp.path().join("f1");
    write_sample(&dir, 2, WriterOptions::default())
        .finish()
        .unwrap();
    foreign_mcap(&dir.join("f1_0.mcap"), "ros1", "ros2msg");
    let e = BagReader::open(&dir).err().unwrap();
    assert!(
        e.to_string()
            .contains("header profile is \"ros1\", expected ros2"),
        "{e}"
    );
    // Unknown schema encoding.
    foreign_mcap(&dir.join("f1_0.mcap"), "ros2", "jsonschema");
    let e = BagReader::open(&dir).err().unwrap();
    assert!(
        e.to_string().contains("schema encoding is \"jsonschema"),
        "{e}"
    );
    // Not MCAP at all.
    std::fs::write(dir.join("f1_0.mcap"), b"hello, this is not a bag").unwrap();
    let e = BagReader::open(&dir).err().unwrap();
    assert!(e.to_string().contains("not a rosbag2 MCAP file"), "{e}");
    // Missing metadata.yaml: the .mcap files open alone (as rosbag2's MCAP plugin opens them);
    // no .mcap file either: the error says so; reindex rebuilds metadata.yaml.
    let dir = tmp.path().join("f2");
    write_sample(&dir, 5, WriterOptions::default())
        .finish()
        .unwrap();
    std::fs::remove_file(dir.join("metadata.yaml")).unwrap();
    let r = BagReader::open(&dir).unwrap();
    assert!(r.metadata().is_none());
    assert_eq!(r.message_count(), 10);
    let empty = tmp.path().join("f2_empty");
    std::fs::create_dir(&empty).unwrap();
    let e = BagReader::open(&empty).err().unwrap();
    assert!(
        e.to_string().contains("has no metadata.yaml")
            && e.to_string().contains("0 storage file(s) (.mcap, .db3)"),
        "{e}"
    );
    let report = reindex(&dir, &ReindexOptions::default()).unwrap();
    assert_eq!(report.metadata_listed, None);
    assert_eq!(BagReader::open(&report.output).unwrap().message_count(), 10);
    // Missing bag, missing file.
    let e = BagReader::open(tmp.path().join("nope")).err().unwrap();
    assert!(matches!(e, BagError::NotFound { .. }), "{e}");
    let dir = tmp.path().join("f3");
    write_sample(&dir, 5, WriterOptions::default())
        .finish()
        .unwrap();
    std::fs::remove_file(dir.join("f3_0.mcap")).unwrap();
    let e = BagReader::open(&dir).err().unwrap();
    assert!(matches!(e, BagError::MissingFile { .. }), "{e}");
}

/// An MCAP file of String messages on `/x`, one chunk per group (sequence numbers 1, 2, ... in
/// file order).
fn chunked(path: &Path, chunks: &[&[(u64, &str)]]) {
    let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::WriteOptions::new().profile("ros2").create(f).unwrap();
    let s = w
        .add_schema("std_msgs/msg/String", "ros2msg", b"string data\n")
        .unwrap();
    let c = w.add_channel(s, "/x", "cdr", &BTreeMap::new()).unwrap();
    let mut sequence = 0;
    for chunk in chunks {
        for (t, text) in chunk.iter() {
            sequence += 1;
            let h = mcap::records::MessageHeader {
                channel_id: c,
                sequence,
                log_time: *t,
                publish_time: *t,
            };
            w.write_to_known_channel(&h, &string_cdr(text)).unwrap();
        }
        w.flush().unwrap(); // ends the chunk
    }
    w.finish().unwrap();
}

/// The sequence numbers of `path`'s messages as mcap's indexed reader yields them in `order`.
fn read_order(path: &Path, order: mcap::sans_io::indexed_reader::ReadOrder) -> Vec<u32> {
    use mcap::sans_io::indexed_reader::{IndexedReadEvent, IndexedReader, IndexedReaderOptions};
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let opts = IndexedReaderOptions::new().with_order(order);
    let mut reader = IndexedReader::new_with_options(&summary, opts).unwrap();
    let mut seqs = Vec::new();
    while let Some(e) = reader.next_event() {
        match e.unwrap() {
            IndexedReadEvent::ReadChunkRequest { offset, length } => {
                let start = offset as usize;
                reader
                    .insert_chunk_record_data(offset, &bytes[start..start + length])
                    .unwrap();
            }
            IndexedReadEvent::Message { header, .. } => seqs.push(header.sequence),
        }
    }
    seqs
}

/// Messages of one log time come in file order, as rosbag2 and the Python `mcap` reader give
/// them, even when they lie in two chunks of which the later one starts earlier (a recorder
/// writes topics whose log times lag others'). Pins patched/mcap (README, mcap section):
/// unpatched, a chunk starting at the tied log time was loaded after the other chunk's message
/// of that time was yielded, so the two came out swapped (two lockstep runs' bags then read
/// differently: `tests/stand_determinism.rs`). Reverse order likewise gives ties in reverse
/// file order.
#[test]
fn messages_of_one_log_time_come_in_file_order_across_overlapping_chunks() {
    use mcap::sans_io::indexed_reader::ReadOrder;
    let tmp = tempfile::tempdir().unwrap();
    let tie = T0 + 5_000_000;
    // Chunk 1: x at the tie; chunk 2 starts earlier (y) and has z at the tie.
    let path = tmp.path().join("forward.mcap");
    chunked(&path, &[&[(tie, "x")], &[(T0, "y"), (tie, "z")]]);
    let r = BagReader::open(&path).unwrap();
    let got: Vec<Vec<u8>> = r
        .messages(&MessageFilter::default())
        .unwrap()
        .map(|m| m.unwrap().data)
        .collect();
    let want: Vec<Vec<u8>> = ["y", "x", "z"].iter().map(|s| string_cdr(s)).collect();
    assert_eq!(got, want, "log-time order, ties in file order");
    assert_eq!(read_order(&path, ReadOrder::LogTime), [2, 1, 3]);
    // Reverse: chunk 1 ends later (w) and has x at the tie; chunk 2 holds z at the tie.
    let path = tmp.path().join("reverse.mcap");
    chunked(&path, &[&[(tie, "x"), (tie + 1, "w")], &[(tie, "z")]]);
    assert_eq!(
        read_order(&path, ReadOrder::ReverseLogTime),
        [2, 3, 1],
        "reverse log-time order, ties in reverse file order"
    );
}
