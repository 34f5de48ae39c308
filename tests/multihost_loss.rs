//! The stand split over three hosts on a lossy network (issue #18, item 2): `scripts/multihost`
//! hosts on one bridge, every host dropping 1 % and then 5 % of the UDP datagrams it sends
//! (nftables' random drop, on the link and on loopback alike; this kernel has no netem). The
//! drive, the plant and the torque sensor run on host A, the estimator, the controller and the
//! state publisher on host B, the recorder (`-a`) on host C. The lockstep stand runs on through
//! the loss, and every reliable topic loses nothing: the bag holds exactly what the publishers
//! counted (`published N on TOPIC` at their exit) but what they published before the recorder
//! matched them, with no sequence gap.
//!
//! Run inside a private network namespace:
//! `unshare -n sh -c 'ip link set lo up && cargo test --test multihost_loss'`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod harness;

use std::collections::BTreeMap;
use std::time::Duration;

use fly_msgs::topics;
use harness::multihost::Hosts;
use harness::stand_set::{self, listed_counts, published_counts, NODES};
use harness::{wait_until, Stand};

/// Wing angles the bag must hold before the stand is stopped (at the plant's 2 kHz: 1 s of
/// stand time).
const WING_ANGLES: u64 = 2000;

/// Which host runs which node.
fn host_of(node: &str) -> &'static str {
    match node {
        "fly_drive" | "fly_plant" | "fly_torque_sensor" => "A",
        _ => "B",
    }
}

fn split_stand_loses_nothing_at(loss_pct: u32) {
    let mut stand = Stand::new(&format!("multihost_loss_{loss_pct}"));
    let hosts = Hosts::sandbox(&mut stand, 3);
    hosts.run(&mut stand, "loss", &["loss", &loss_pct.to_string()]);
    let exe = |n: &str| harness::bin_path(n).display().to_string();

    // The recorder first, so that its readers exist when the nodes' writers appear.
    let bag = stand.dir.path().join("bag");
    let mut rec = vec![
        "-o".to_string(),
        bag.display().to_string(),
        "-a".to_string(),
    ];
    rec.extend(stand_set::node_args(&[]));
    hosts.on(&mut stand, "fly_recorder", "C", &exe("fly_recorder"), &rec);
    stand
        .proc("fly_recorder")
        .wait_log(Duration::from_secs(30), "recording ")
        .unwrap_or_else(|e| panic!("{e}: {}", stand.logs()));
    // The drive, the clock, last.
    for n in NODES {
        let args = stand_set::node_args(&[]);
        hosts.on(&mut stand, n, host_of(n), &exe(n), &args);
        stand
            .proc(n)
            .wait_log(Duration::from_secs(60), " up (domain")
            .unwrap_or_else(|e| panic!("{e}: {}", stand.logs()));
    }
    let wing = stand_set::name(&topics::WING_ANGLE);
    wait_until(
        Duration::from_secs(240),
        "wing angles in the bag on host C",
        || {
            for n in NODES.iter().chain(&["fly_recorder"]) {
                if let Some(st) = stand.proc(n).try_status() {
                    panic!("{n} exited with {st}: {}", stand.logs());
                }
            }
            listed_counts(&bag).get(&wing).copied().unwrap_or(0) >= WING_ANGLES
        },
    )
    .unwrap_or_else(|e| panic!("{e}; bag lists {:?}", listed_counts(&bag)));

    // Stop the publishers, the drive (the source) first, then downstream.
    let mut published = BTreeMap::new();
    for n in NODES.iter().rev() {
        let p = stand.proc(n);
        p.signal(libc::SIGTERM);
        let st = p.wait_exit(Duration::from_secs(30)).unwrap();
        assert!(st.success(), "{n} exited with {st}: {}", p.log());
        for (t, c) in published_counts(&p.log()) {
            *published.entry(t).or_insert(0u64) += c;
        }
    }
    let reliable = stand_set::reliable_published(&published);
    let done = stand_set::wait_bag_lists_all(&bag, &reliable, Duration::from_secs(60));
    let rec = stand.proc("fly_recorder");
    rec.signal(libc::SIGINT);
    let st = rec.wait_exit(Duration::from_secs(30)).unwrap();
    assert!(st.success(), "fly_recorder exited with {st}");
    // The loss was real: every host's drop rule counted datagrams.
    for host in ["A", "B", "C"] {
        let args = [
            "exec",
            host,
            "nft",
            "list",
            "table",
            "inet",
            "flystand_loss",
        ];
        let log = hosts.run(&mut stand, &format!("drops_{host}"), &args);
        let dropped: u64 = log
            .split("counter packets ")
            .nth(1)
            .and_then(|r| r.split_whitespace().next()?.parse().ok())
            .unwrap_or_else(|| panic!("no drop counter on host {host}: {log}"));
        assert!(dropped > 0, "host {host} dropped nothing: {log}");
        eprintln!("host {host} dropped {dropped} datagrams");
    }
    let (report, bad) = stand_set::reliable_count_report(&bag, &reliable);
    eprintln!("{loss_pct} % loss on every host:\n{}", report.join("\n"));
    assert!(
        bad.is_empty() && done.is_ok(),
        "messages lost on reliable topics at {loss_pct} % loss ({}):\n{}",
        done.err().unwrap_or_default(),
        bad.join("\n")
    );
    assert!(reliable.len() >= 8, "too few topics checked: {reliable:?}");
    assert!(
        published.get(&wing).copied().unwrap_or(0) >= WING_ANGLES,
        "{published:?}"
    );
}

#[test]
fn a_split_stand_loses_no_reliable_message_at_1_percent_loss() {
    split_stand_loses_nothing_at(1);
}

#[test]
fn a_split_stand_loses_no_reliable_message_at_5_percent_loss() {
    split_stand_loses_nothing_at(5);
}
