//! The stand split over hosts (issue #18): three network namespaces on one bridge of
//! `scripts/multihost` (veth links of MTU 1500, multicast on). The drive and the plant run on
//! host A, the estimator (a remote reader of `drive/samples`, whose 2.5 kB blocks go out as
//! DATA_FRAG once a reader is behind a 1500-byte link) on host B, and an independent reader of
//! `wing_angle` (Cyclone DDS, `tests/python/stalled_reader.py`) on host C. The plant must receive
//! every block the drive publishes, and `wing_angle` keep its nominal rate on host C.
//!
//! Unpatched (rustdds patch 11, `patched/README.md`) the plant got each fragmented block twice
//! (the drive's unicast over loopback and its multicast for host B, looped back), a late part
//! of the second copy left an assembly buffer that never completed, and after 128 of them (about
//! 4 s) every new block was evicted at its first fragment: the plant stalled for seconds and
//! `wing_angle` stopped for every reader.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod harness;

use std::time::Duration;

use fly_msgs::topics;
use harness::multihost::Hosts;
use harness::stand_set::{self, published_counts};
use harness::{python, repo_root, wait_until, Stand};
use serde_json::Value;

/// Stand seconds of `wing_angle` the reader on host C must see.
const RUN_S: f64 = 12.0;
/// Wall seconds without a new `wing_angle` on host C that fail the test at once (a stall).
const STALL_S: f64 = 3.0;

/// The reader's progress lines (`stalled_reader.py`): (monotonic time [s], count, last stamp [s]).
fn reader_lines(log: &str) -> Vec<(f64, f64, f64)> {
    log.lines()
        .filter(|l| l.starts_with('{'))
        .filter_map(|l| serde_json::from_str::<Value>(l).ok())
        .filter_map(|v| {
            Some((
                v["t"].as_f64()?,
                v["wing_angle"].as_f64()?,
                v["wing_angle_stamp"].as_f64()?,
            ))
        })
        .collect()
}

/// The reader's last progress line.
fn last_json(log: &str) -> Option<Value> {
    log.lines()
        .rev()
        .filter(|l| l.starts_with('{'))
        .find_map(|l| serde_json::from_str::<Value>(l).ok())
}

/// The longest wall time [s] over which the count did not grow, after the first sample.
fn longest_silence(lines: &[(f64, f64, f64)]) -> f64 {
    let mut longest: f64 = 0.0;
    let mut since = None::<(f64, f64)>;
    for &(t, n, _) in lines {
        match since {
            Some((t0, n0)) if n == n0 => longest = longest.max(t - t0),
            _ => since = Some((t, n)),
        }
    }
    longest
}

/// `N` of the plant's `fly_plant stopped cleanly after N blocks`.
fn plant_blocks(log: &str) -> Option<u64> {
    log.lines()
        .find_map(|l| l.split("stopped cleanly after ").nth(1))
        .and_then(|r| r.split_whitespace().next())
        .and_then(|n| n.parse().ok())
}

/// Drive and plant on host A, estimator on host B, a reader of `wing_angle` on host C: the plant
/// integrates every block the drive published (its count at exit equals the drive's, no block
/// lost), and host C receives `wing_angle` at 90 % of its nominal rate per second of stand time
/// over 12 s of stand time, never silent for a second.
#[test]
fn the_plant_gets_every_block_with_a_reader_on_another_host() {
    let mut stand = Stand::new("multihost");
    let script = repo_root().join("scripts/multihost");
    let hosts = stand.spawn("hosts", &script, &["sandbox", "3", "--", "sleep", "600"]);
    hosts
        .wait_log(Duration::from_secs(30), "3 hosts up")
        .unwrap_or_else(|e| panic!("{e}: {}", stand.proc("hosts").log()));
    let sandbox = stand.proc("hosts").pid().to_string();
    let env = [("FLYSTAND_MULTIHOST_PID", sandbox.as_str())];

    let on_host = |stand: &mut Stand, name: &str, host: &str, exe: String, extra: &[&str]| {
        let mut args = vec!["exec".to_string(), host.to_string(), exe];
        args.extend(stand_set::node_args(extra));
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        stand.spawn_env(name, &script, &refs, &env);
    };
    let exe = |n: &str| harness::bin_path(n).display().to_string();
    on_host(&mut stand, "fly_plant", "A", exe("fly_plant"), &[]);
    on_host(&mut stand, "fly_estimator", "B", exe("fly_estimator"), &[]);

    let reader = repo_root().join("tests/python/stalled_reader.py");
    let domain = stand.domain_id.to_string();
    let py = python().display().to_string();
    let reader_args = [
        "exec",
        "C",
        py.as_str(),
        reader.to_str().expect("utf-8 path"),
        "--domain",
        domain.as_str(),
        "--ns",
        stand_set::NS,
        "--timeout-s",
        "300",
    ];
    stand.spawn_env("reader", &script, &reader_args, &env);
    // The drive, the clock, starts last, once the others are up and host C's reader has matched
    // the plant's writer, so that it gets the plant's first wing angle: blocks the drive
    // publishes before the plant's reader matches its writer are not the plant's to miss
    // (volatile), and that first stamp says which block the plant started at.
    for p in ["fly_plant", "fly_estimator"] {
        stand
            .proc(p)
            .wait_log(Duration::from_secs(30), " up (domain")
            .unwrap_or_else(|e| panic!("{e}: {}", stand.logs()));
    }
    wait_until(
        Duration::from_secs(60),
        "host C's reader matched to the plant's wing_angle",
        || last_json(&stand.proc("reader").log()).is_some_and(|v| v["wing_angle_writers"] == 1),
    )
    .unwrap_or_else(|e| panic!("{e}: {}", stand.proc("reader").log()));
    on_host(
        &mut stand,
        "fly_drive",
        "A",
        exe("fly_drive"),
        &["-p", "clock_mode:=real_time"],
    );

    let nominal = topics::WING_ANGLE.rate.nominal_hz().expect("fixed rate");
    let span = |l: &[(f64, f64, f64)]| match (l.iter().find(|x| x.1 > 0.0), l.last()) {
        (Some(first), Some(last)) => last.2 - first.2,
        _ => 0.0,
    };
    wait_until(
        Duration::from_secs(120),
        "12 s of stand time of wing_angle on host C",
        || {
            stand.assert_all_running();
            let l = reader_lines(&stand.proc("reader").log());
            let silence = longest_silence(&l);
            assert!(
                silence < STALL_S,
                "wing_angle on host C stopped: silent for {silence:.1} s after {} samples, \
                 {:.2} s of stand time",
                l.last().map_or(0.0, |x| x.1),
                span(&l)
            );
            span(&l) >= RUN_S
        },
    )
    .unwrap_or_else(|e| {
        panic!(
            "{e}: {:?}",
            reader_lines(&stand.proc("reader").log()).last()
        )
    });

    // The drive stops first; the plant then takes what is still on its way and stops.
    stand.proc("fly_drive").signal(libc::SIGINT);
    stand
        .proc("fly_drive")
        .wait_exit(Duration::from_secs(20))
        .unwrap();
    let published = published_counts(&stand.proc("fly_drive").log())
        .get(&stand_set::name(&topics::DRIVE_SAMPLES))
        .copied()
        .expect("the drive's count of drive/samples");
    // The plant has integrated the last block once its last wing angle reaches host C.
    let samples: f64 = stand
        .proc("fly_drive")
        .log()
        .split("stopped cleanly after ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next()?.parse().ok())
        .expect("the drive's sample count at exit");
    let end_s = samples / stand_set::file_param_f64("fly_drive", "sample_rate_hz", 10_000.0);
    let epoch_s = fly_msgs::stand_time::EPOCH_NS as f64 * 1e-9;
    let reached = wait_until(
        Duration::from_secs(30),
        "the last wing angle on host C",
        || {
            reader_lines(&stand.proc("reader").log())
                .last()
                .is_some_and(|x| x.2 - epoch_s >= end_s - 2.0 / nominal)
        },
    );
    stand.proc("fly_plant").signal(libc::SIGINT);
    stand
        .proc("fly_plant")
        .wait_exit(Duration::from_secs(20))
        .unwrap();
    let plant_log = stand.proc("fly_plant").log();
    let first_stamp_s = last_json(&stand.proc("reader").log())
        .and_then(|v| v["wing_angle_first_stamp"].as_f64())
        .expect("the first wing angle on host C")
        - epoch_s;
    let block_s = stand_set::file_param_f64("fly_drive", "block_samples", 100.0)
        / stand_set::file_param_f64("fly_drive", "sample_rate_hz", 10_000.0);
    let first_block = (first_stamp_s / block_s + 1e-3).floor() as u64;
    let expected = published - first_block;
    let integrated = plant_blocks(&plant_log).expect("the plant's block count at exit");

    let lines = reader_lines(&stand.proc("reader").log());
    let (first, last) = (
        lines.iter().find(|x| x.1 > 0.0).copied().unwrap(),
        *lines.last().unwrap(),
    );
    let rate = (last.1 - first.1) / (last.2 - first.2);
    let silence = longest_silence(&lines);
    eprintln!(
        "drive published {published} blocks, the plant integrated {integrated} from block \
         {first_block} on; host C: \
         wing_angle {rate:.0}/s of stand time (nominal {nominal}), longest silence {silence:.2} s"
    );
    reached.unwrap_or_else(|e| panic!("{e} (stand time {end_s} s)"));
    assert!(
        !plant_log.contains("drive samples lost"),
        "the plant lost blocks: {plant_log}"
    );
    assert_eq!(
        integrated, expected,
        "the plant integrated {integrated} of the drive's {published} blocks, {expected} from \
         its first one (block {first_block}) on"
    );
    assert!(
        rate >= 0.9 * nominal,
        "wing_angle on host C at {rate:.0}/s of stand time, nominal {nominal}"
    );
    assert!(
        silence < 1.0,
        "wing_angle on host C silent for {silence:.2} s of wall time"
    );
}

/// `ROS_STATIC_PEERS` where multicast does not reach (issue #18, item 1): two hosts whose
/// links drop all multicast (`scripts/multihost no-multicast`, nftables). The drive on host A
/// knows nobody; a tool on host B finds it only when B names A in `ROS_STATIC_PEERS` (rustdds
/// patch 19: SPDP also by unicast to the peers' well-known ports). Without the variable the
/// same tool, on the same layout, gets nothing: that control shows multicast is really gone.
#[test]
fn a_static_peer_is_found_where_multicast_does_not_reach() {
    let mut stand = Stand::new("multihost_static_peers");
    let hosts = Hosts::sandbox(&mut stand, 2);
    hosts.run(&mut stand, "no_multicast", &["no-multicast"]);
    let drive = harness::bin_path("fly_drive").display().to_string();
    let args =
        stand_set::node_args(&["-p", "clock_mode:=real_time", "-p", "lockstep_wait_for:=''"]);
    hosts.on(&mut stand, "fly_drive", "A", &drive, &args);
    stand
        .proc("fly_drive")
        .wait_log(Duration::from_secs(30), " up (domain")
        .unwrap_or_else(|e| panic!("{e}: {}", stand.logs()));

    let flystand = harness::bin_path("flystand").display().to_string();
    let state = stand_set::name(&topics::DRIVE_STATE);
    let echo = |timeout: &str| {
        [
            "exec",
            "B",
            &flystand,
            "topic",
            "echo",
            &state,
            "--once",
            "--timeout",
            timeout,
        ]
        .map(str::to_string)
    };
    // The control: without static peers, no discovery across the multicast-less link.
    let a = echo("8");
    let refs: Vec<&str> = a.iter().map(String::as_str).collect();
    hosts.spawn(&mut stand, "echo_no_peers", &refs, &[]);
    let control = stand.proc("echo_no_peers");
    let st = control.wait_exit(Duration::from_secs(60)).unwrap();
    let log = control.log();
    assert!(
        !st.success(),
        "host B heard host A without static peers, so multicast still works: {log}"
    );

    let a = echo("60");
    let refs: Vec<&str> = a.iter().map(String::as_str).collect();
    hosts.spawn(
        &mut stand,
        "echo_static_peer",
        &refs,
        &[("ROS_STATIC_PEERS", "10.213.0.1")],
    );
    let found = stand.proc("echo_static_peer");
    let st = found.wait_exit(Duration::from_secs(90)).unwrap();
    let log = found.log();
    assert!(
        st.success(),
        "host B did not hear host A through its static peer: {log}"
    );
    assert!(
        stand.proc("fly_drive").try_status().is_none(),
        "{}",
        stand.logs()
    );
}

/// A host that dies (issue #18, item 2): the plant and the torque sensor on host B are killed
/// (SIGKILL: no goodbye on the wire), and the drive on host A names the nodes it lost once
/// their participants' leases expire (ros2-client patch 5, `fly_node::lost_peer_report`).
#[test]
fn the_nodes_of_a_host_that_dies_are_reported_by_name() {
    let mut stand = Stand::new("multihost_host_dies");
    let hosts = Hosts::sandbox(&mut stand, 2);
    let exe = |n: &str| harness::bin_path(n).display().to_string();
    let drive_args =
        stand_set::node_args(&["-p", "clock_mode:=real_time", "-p", "lockstep_wait_for:=''"]);
    hosts.on(&mut stand, "fly_drive", "A", &exe("fly_drive"), &drive_args);
    for n in ["fly_plant", "fly_torque_sensor"] {
        hosts.on(&mut stand, n, "B", &exe(n), &stand_set::node_args(&[]));
    }
    for n in ["fly_drive", "fly_plant", "fly_torque_sensor"] {
        stand
            .proc(n)
            .wait_log(Duration::from_secs(30), " up (domain")
            .unwrap_or_else(|e| panic!("{e}: {}", stand.logs()));
    }
    // Host A's graph holds host B's nodes (their ros_discovery_info is what names them).
    let flystand = exe("flystand");
    let mut k = 0;
    wait_until(
        Duration::from_secs(60),
        "host B's nodes listed on host A",
        || {
            k += 1;
            let name = format!("node_list_{k}");
            let args = ["exec", "A", flystand.as_str(), "node", "list"];
            let list = hosts.run(&mut stand, &name, &args);
            list.contains("/fly/fly_plant") && list.contains("/fly/fly_torque_sensor")
        },
    )
    .unwrap_or_else(|e| panic!("{e}: {}", stand.logs()));
    for n in ["fly_plant", "fly_torque_sensor"] {
        stand.proc(n).signal(libc::SIGKILL);
    }
    for n in ["/fly/fly_plant", "/fly/fly_torque_sensor"] {
        stand
            .proc("fly_drive")
            .wait_log(Duration::from_secs(90), &format!("lost {n}"))
            .unwrap_or_else(|e| panic!("{e}: {}", stand.proc("fly_drive").log()));
    }
    let log = stand.proc("fly_drive").log();
    assert!(log.contains("its process or its host is gone"), "{log}");
    for l in log.lines().filter(|l| l.contains("lost /fly")) {
        eprintln!("{l}");
    }
}
