//! The stand split over three hosts on a lossy network (issue #18, item 2): `scripts/multihost`
//! hosts on one bridge, every host dropping 1 % and then 5 % of the UDP datagrams it sends
//! (nftables' random drop, on the link and on loopback alike; this kernel has no netem). The
//! drive, the plant and the torque sensor run on host A, the estimator, the controller and the
//! state publisher on host B, the recorder (`-a`) on host C. The lockstep stand runs on through
//! the loss, and every reliable topic loses nothing: the bag holds exactly what the publishers
//! counted (`published N on TOPIC` at their exit) but what they published before the recorder
//! matched them, with no sequence gap. And the lockstep stand split so at 5 % loss records, on
//! every data topic, byte for byte what it records with every node on one host and no loss. A
//! 2 s partition between the drive's and the controller's host makes the real-time drive SAFE and
//! the stand resumes after it.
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

/// The split: which host runs which node (the recorder is on host C).
fn split(node: &str) -> &'static str {
    match node {
        "fly_drive" | "fly_plant" | "fly_torque_sensor" => "A",
        _ => "B",
    }
}

/// Every node on host A (the recorder on host C).
fn one_host(_: &str) -> &'static str {
    "A"
}

/// Starts the recorder (`-a`, into `<stand>/bag`) on host C, then the node set placed by
/// `host_of`, the drive (the clock) last with `drive_extra` ROS arguments; returns the bag.
fn start_stand(
    stand: &mut Stand,
    hosts: &Hosts,
    host_of: fn(&str) -> &'static str,
    drive_extra: &[&str],
) -> std::path::PathBuf {
    let exe = |n: &str| harness::bin_path(n).display().to_string();
    // The recorder first, so that its readers exist when the nodes' writers appear.
    let bag = stand.dir.path().join("bag");
    let mut rec = vec![
        "-o".to_string(),
        bag.display().to_string(),
        "-a".to_string(),
    ];
    rec.extend(stand_set::node_args(&[]));
    hosts.on(stand, "fly_recorder", "C", &exe("fly_recorder"), &rec);
    stand
        .proc("fly_recorder")
        .wait_log(Duration::from_secs(30), "recording ")
        .unwrap_or_else(|e| panic!("{e}: {}", stand.logs()));
    for n in NODES {
        let extra = if n == "fly_drive" { drive_extra } else { &[] };
        hosts.on(stand, n, host_of(n), &exe(n), &stand_set::node_args(extra));
        stand
            .proc(n)
            .wait_log(Duration::from_secs(60), " up (domain")
            .unwrap_or_else(|e| panic!("{e}: {}", stand.logs()));
    }
    bag
}

/// Runs the stand placed by `host_of` at `loss_pct` % loss until its bag holds [`WING_ANGLES`]
/// wing angles, stops it and checks that no reliable message was lost; returns the stand
/// (which holds the bag's folder) and the bag.
fn stand_loses_nothing(
    name: &str,
    loss_pct: u32,
    host_of: fn(&str) -> &'static str,
) -> (Stand, std::path::PathBuf) {
    let mut stand = Stand::new(name);
    let hosts = Hosts::sandbox(&mut stand, 3);
    hosts.run(&mut stand, "loss", &["loss", &loss_pct.to_string()]);
    let bag = start_stand(&mut stand, &hosts, host_of, &[]);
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
    for host in ["A", "B", "C"].into_iter().filter(|_| loss_pct > 0) {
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
    (stand, bag)
}

/// The stand's data topics whose records must agree between two lockstep runs.
const DATA_TOPICS: [&str; 9] = [
    "/fly/drive/samples",
    "/fly/wing_angle",
    "/fly/wing_forces",
    "/fly/body_torque",
    "/fly/stroke",
    "/fly/controller/status",
    "/fly/drive/state",
    "/fly/torque_sensor/status",
    "/tf",
];

/// Per data topic, (log time, CDR bytes) in log-time order.
fn record(bag: &std::path::Path) -> BTreeMap<String, Vec<(u64, Vec<u8>)>> {
    let reader = fly_recorder::BagReader::open(bag).expect("open bag");
    let mut r: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    let filter = fly_recorder::MessageFilter::topics(DATA_TOPICS);
    for m in reader.messages(&filter).expect("messages") {
        let m = m.expect("message");
        r.entry(m.topic.to_string())
            .or_default()
            .push((m.log_time_ns, m.data));
    }
    for v in r.values_mut() {
        v.sort_by_key(|(t, _)| *t);
    }
    r
}

#[test]
fn a_split_stand_loses_no_reliable_message_at_1_percent_loss() {
    stand_loses_nothing("multihost_loss_1", 1, split);
}

/// At 5 % loss, and (issue #18, item 4) the lockstep stand split over three hosts records what
/// the same stand records on one host without loss: every data topic, byte for byte at the
/// same stand times, up to where the shorter of the two runs stopped.
#[test]
fn a_split_stand_at_5_percent_loss_loses_nothing_and_records_what_one_host_records() {
    let (_one, one_bag) = stand_loses_nothing("multihost_one_host", 0, one_host);
    let (_split, split_bag) = stand_loses_nothing("multihost_loss_5", 5, split);
    let (a, b) = (record(&one_bag), record(&split_bag));
    // The runs were stopped at different stand times: compare up to the earlier end, less a
    // margin of four strokes at 80 Hz (a run stopped in its last stroke has not published what
    // the stand owed at its end: that stroke's estimate, the controller's answer).
    let end = |r: &BTreeMap<String, Vec<(u64, Vec<u8>)>>| {
        r.get("/fly/wing_angle")
            .and_then(|v| v.last())
            .map_or(0, |m| m.0)
    };
    let until = end(&a).min(end(&b)).saturating_sub(50_000_000);
    for t in DATA_TOPICS {
        let cut = |r: &BTreeMap<String, Vec<(u64, Vec<u8>)>>| -> Vec<(u64, Vec<u8>)> {
            r.get(t)
                .map(|v| v.iter().filter(|m| m.0 <= until).cloned().collect())
                .unwrap_or_default()
        };
        let (x, y) = (cut(&a), cut(&b));
        assert!(!x.is_empty(), "{t}: nothing recorded on one host");
        if let Some(i) = x.iter().zip(&y).position(|(p, q)| p != q) {
            panic!(
                "{t}: one host and the split differ at #{i} (log times {} and {})",
                x[i].0, y[i].0
            );
        }
        eprintln!("{t}: {} messages alike up to {until} ns", x.len());
        assert_eq!(
            x.len(),
            y.len(),
            "{t}: {} messages on one host, {} split, up to {until} ns",
            x.len(),
            y.len()
        );
    }
}

/// A partition for 2 s between the drive's host (A) and the controller's host (B), issue #18
/// item 2, with the drive in real time (its watchdog is the wall-time safety of a real stand):
/// the drive goes SAFE within its watchdog timeout of the controller's last command, the
/// recorder on host C (which still hears both) records the gap in `drive/command`, and once the
/// link returns the controller's commands reach the drive again and it leaves SAFE, with no
/// process restarted.
#[test]
fn a_partition_between_drive_and_controller_makes_the_drive_safe_then_the_stand_resumes() {
    let mut stand = Stand::new("multihost_partition");
    let hosts = Hosts::sandbox(&mut stand, 3);
    let bag = start_stand(&mut stand, &hosts, split, &["-p", "clock_mode:=real_time"]);
    let commands = stand_set::name(&topics::DRIVE_COMMAND);
    let listed = |bag: &std::path::Path| listed_counts(bag).get(&commands).copied().unwrap_or(0);
    wait_until(Duration::from_secs(60), "drive commands in the bag", || {
        listed(&bag) >= 200
    })
    .unwrap_or_else(|e| panic!("{e}: {:?}", listed_counts(&bag)));

    hosts.run(&mut stand, "partition", &["partition", "A", "B"]);
    // The fault's duration is the scenario's input (2 s of wall time: the drive is real time).
    std::thread::sleep(Duration::from_secs(2));
    hosts.run(&mut stand, "heal", &["heal"]);
    let healed_at = listed(&bag);
    wait_until(
        Duration::from_secs(60),
        "commands again after the partition",
        || listed(&bag) >= healed_at + 200,
    )
    .unwrap_or_else(|e| panic!("{e}: {:?}", listed_counts(&bag)));
    for n in NODES.iter().chain(&["fly_recorder"]) {
        if let Some(st) = stand.proc(n).try_status() {
            panic!("{n} exited with {st}: {}", stand.logs());
        }
    }
    for n in NODES.iter().rev().chain(&["fly_recorder"]) {
        let p = stand.proc(n);
        p.signal(libc::SIGINT);
        let st = p.wait_exit(Duration::from_secs(30)).unwrap();
        assert!(st.success(), "{n} exited with {st}: {}", p.log());
    }

    let reader = fly_recorder::BagReader::open(&bag).expect("open bag");
    let state_topic = stand_set::name(&topics::DRIVE_STATE);
    let filter = fly_recorder::MessageFilter::topics([commands.clone(), state_topic.clone()]);
    let (mut command_times, mut states) = (Vec::new(), Vec::new());
    for m in reader.messages(&filter).expect("messages") {
        let m = m.expect("message");
        if *m.topic == *commands {
            command_times.push(m.log_time_ns);
        } else {
            let s: fly_msgs::fly::DriveState = fly_msgs::cdr::decode(&m.data).unwrap();
            states.push((m.log_time_ns, s));
        }
    }
    // The partition: the longest silence of drive/command in the bag.
    let (gap_start, gap_end) = command_times
        .windows(2)
        .map(|w| (w[0], w[1]))
        .max_by_key(|(a, b)| b - a)
        .expect("drive commands");
    let gap_s = (gap_end - gap_start) as f64 * 1e-9;
    assert!(
        (1.5..10.0).contains(&gap_s),
        "the recorder's longest drive/command gap is {gap_s:.2} s, not the 2 s partition"
    );
    let watchdog_s = stand_set::file_param_f64("fly_drive", "watchdog_timeout_s", 0.25);
    let safe = fly_msgs::fly::DriveState::STATE_SAFE;
    let first_safe = states
        .iter()
        .find(|(t, s)| *t > gap_start && s.state == safe)
        .map(|(t, _)| (*t - gap_start) as f64 * 1e-9)
        .unwrap_or_else(|| panic!("the drive never went SAFE in the partition: {states:?}"));
    // The drive checks its watchdog every block (10 ms) and publishes each change at once.
    assert!(
        first_safe <= watchdog_s + 0.1,
        "the drive went SAFE {first_safe:.3} s after the last command (watchdog {watchdog_s} s)"
    );
    assert!(
        states
            .iter()
            .filter(|(t, _)| *t < gap_start)
            .all(|(_, s)| s.state != safe),
        "SAFE before the partition"
    );
    let resumed = states
        .iter()
        .find(|(t, s)| *t > gap_end && s.state == fly_msgs::fly::DriveState::STATE_RUNNING)
        .map(|(t, _)| (*t - gap_end) as f64 * 1e-9);
    assert!(
        resumed.is_some_and(|r| r < 1.0),
        "the drive did not leave SAFE within 1 s of the link's return: {resumed:?}"
    );
    eprintln!(
        "partition: commands silent {gap_s:.2} s; SAFE {first_safe:.3} s after the last \
         command; RUNNING {:.3} s after the first command back",
        resumed.unwrap_or(f64::NAN)
    );
}
