//! Bags nobody here wrote: rosbag2's own test bags, MCAP (metadata versions 4 to 9) and sqlite3
//! (versions 4, 5, 7, 8) (nodes/fly_recorder/tests/fixtures/rosbag2/README.md), open in
//! `flystand bag info` and `bag reindex` with the topics, types and counts the independent
//! readers report (`rosbags`; `mcap` or Python's `sqlite3` on the storage files); so do their
//! storage files without metadata.yaml, as a directory or a bare file. No DDS: nothing is
//! started (`bag play` of these bags: tests/rosbag2_play.rs). Compressed bags (zstd, file and
//! message modes) come from the `rosbags` writer.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

mod harness;

const FIXTURES: [&str; 10] = [
    "v4_talker",
    "v5_convert_a",
    "v6_test_bag_for_seek",
    "v7_cdr_test",
    "v8_bag_with_topics_and_service_events",
    "v9_cdr_test",
    "v4_talker_sqlite3",
    "v5_convert_a_sqlite3",
    "v7_cdr_test_sqlite3",
    "v8_bag_with_topics_and_service_events_sqlite3",
];

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("nodes/fly_recorder/tests/fixtures/rosbag2")
        .join(name)
}

/// Runs `flystand ARGS`, asserting success; returns stdout.
fn flystand(args: &[&std::ffi::OsStr]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_flystand"))
        .args(args)
        .output()
        .expect("run flystand");
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "flystand {args:?} failed:\n{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    text
}

/// `flystand bag reindex BAG -o OUT`.
fn reindex(bag: &Path, out: &Path) {
    flystand(&[
        "bag".as_ref(),
        "reindex".as_ref(),
        bag.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
    ]);
}

/// topic -> (type, count) from `flystand bag info BAG`.
fn info_topics(bag: &Path) -> BTreeMap<String, (String, u64)> {
    let text = flystand(&["bag".as_ref(), "info".as_ref(), bag.as_os_str()]);
    let field = |part: &str, key: &str| {
        part.trim()
            .strip_prefix(key)
            .unwrap_or_else(|| panic!("{key} in {part:?}"))
            .trim()
            .to_string()
    };
    text.lines()
        .filter_map(|l| l.split_once("Topic: ").map(|(_, rest)| rest))
        .map(|rest| {
            let parts: Vec<&str> = rest.split('|').collect();
            let count = field(parts[2], "Count:").parse().unwrap();
            (
                parts[0].trim().to_string(),
                (field(parts[1], "Type:"), count),
            )
        })
        .collect()
}

/// topic -> (type, count) for each bag, from tests/python/rosbag2_topics.py; asserts that
/// rosbags (metadata.yaml) and the storage files' own reader (mcap, sqlite3) agree.
fn python_topics(bags: &[PathBuf]) -> Vec<BTreeMap<String, (String, u64)>> {
    let v = harness::python_json("rosbag2_topics.py", bags);
    bags.iter()
        .map(|b| {
            let bag = &v[b.to_str().unwrap()];
            let topics: BTreeMap<String, (String, u64)> = bag["topics"]
                .as_object()
                .unwrap()
                .iter()
                .map(|(name, t)| {
                    let ty = t["type"].as_str().unwrap().to_string();
                    let n = t["count"].as_u64().unwrap();
                    assert_eq!(
                        (
                            t["file_type"].as_str().unwrap(),
                            t["file_count"].as_u64().unwrap()
                        ),
                        (ty.as_str(), n),
                        "{}: rosbags and the storage files disagree on {name}",
                        b.display()
                    );
                    (name.clone(), (ty, n))
                })
                .collect();
            let total: u64 = topics.values().map(|t| t.1).sum();
            assert_eq!(
                bag["message_count"].as_u64(),
                Some(total),
                "{}",
                b.display()
            );
            topics
        })
        .collect()
}

#[test]
fn rosbag2_test_bags_of_every_version_open_as_the_independent_readers_see_them() {
    let bags: Vec<PathBuf> = FIXTURES.iter().map(|f| fixture(f)).collect();
    let expected = python_topics(&bags);
    let tmp = tempfile::tempdir().unwrap();
    for (bag, want) in bags.iter().zip(&expected) {
        assert!(!want.is_empty(), "{}", bag.display());
        assert_eq!(&info_topics(bag), want, "bag info {}", bag.display());
        // reindex rebuilds it (version 9, MCAP: a sqlite3 bag comes out converted) with the
        // same topics, readable by the others too.
        let out = tmp.path().join(bag.file_name().unwrap());
        reindex(bag, &out);
        assert_eq!(&info_topics(&out), want, "reindexed {}", bag.display());
        assert_eq!(
            &python_topics(&[out])[0],
            want,
            "reindexed {}",
            bag.display()
        );
    }
}

#[test]
fn storage_files_without_metadata_open_as_a_directory_or_a_bare_file() {
    let tmp = tempfile::tempdir().unwrap();
    for name in [
        "v4_talker",
        "v8_bag_with_topics_and_service_events",
        "v4_talker_sqlite3",
        "v8_bag_with_topics_and_service_events_sqlite3",
    ] {
        let bag = fixture(name);
        let want = python_topics(std::slice::from_ref(&bag)).remove(0);
        let dir = tmp.path().join(name);
        std::fs::create_dir(&dir).unwrap();
        for e in std::fs::read_dir(&bag).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "mcap" || x == "db3") {
                std::fs::copy(&p, dir.join(p.file_name().unwrap())).unwrap();
                assert_eq!(info_topics(&p), want, "bare {}", p.display());
            }
        }
        assert_eq!(info_topics(&dir), want, "no metadata.yaml: {name}");
        let out = tmp.path().join(format!("{name}_rebuilt"));
        reindex(&dir, &out);
        assert_eq!(python_topics(&[out]).remove(0), want, "reindexed {name}");
    }
}

/// rosbag2's compression (zstd, `compression_mode` file or message) in both storages, as the
/// `rosbags` writer makes it: `bag info` lists the topics rosbags reads, and `bag reindex`
/// rebuilds an uncompressed MCAP bag holding the very messages rosbags decodes from the
/// compressed one.
#[test]
fn compressed_bags_open_and_reindex_to_the_messages_rosbags_reads() {
    let tmp = tempfile::tempdir().unwrap();
    let made = harness::python_json("rosbags_write_compressed.py", &[tmp.path()]);
    let bags: Vec<PathBuf> = made
        .as_array()
        .unwrap()
        .iter()
        .map(|b| PathBuf::from(b.as_str().unwrap()))
        .collect();
    assert_eq!(bags.len(), 4, "{made}");
    let messages = |bag: &Path, topic: &str| {
        harness::python_json("rosbag2_messages.py", &[bag.as_os_str(), topic.as_ref()])
    };
    for bag in &bags {
        let info = info_topics(bag);
        let out = tmp.path().join(format!(
            "{}_reindexed",
            bag.file_name().unwrap().to_string_lossy()
        ));
        reindex(bag, &out);
        for topic in ["/chatter", "/vector"] {
            let want = messages(bag, topic);
            let n = want["messages"].as_array().unwrap().len() as u64;
            assert!(n > 0, "{}: {want}", bag.display());
            assert_eq!(
                info.get(topic),
                Some(&(want["type"].as_str().unwrap().to_string(), n)),
                "bag info {}",
                bag.display()
            );
            assert_eq!(messages(&out, topic), want, "reindexed {}", bag.display());
        }
    }
}
