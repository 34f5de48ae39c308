//! DDS benchmark of fly_node between two processes, beside Cyclone DDS's `ddsperf` in the same run.
//! Run inside a loopback-only namespace:
//! `unshare -n sh -c 'ip link set lo up && cargo bench -p fly_node --bench dds --offline'`.
//!
//! 1. Round trip: this process publishes a JointState on `/bench/ping`, a child process (this
//!    binary again) republishes it on `/bench/pong`; back-to-back (next ping on pong) and paced
//!    at 100 Hz. Reliable, keep-last 10. `ddsperf ping` / `pong` with the same payload size.
//! 2. Throughput: JointState on `/bench/flood`, reliable keep-last 1000, paced at the target
//!    rate in 1 ms bursts for 5 s; the child counts, checks sequence numbers (loss, order) and
//!    reports. `ddsperf pub R size S` / `sub` at the same rate and size.
//!
//! ddsperf reports half the round trip (`(tnow - tsent) / 2` in its source); its figures are
//! doubled here so both columns are full round trips.
#![allow(clippy::unwrap_used, clippy::expect_used)] // bench: not production code

use std::{
    io::{BufRead, BufReader},
    process::{Command, Stdio},
    time::{Duration, Instant},
};

use fly_msgs::{sensor_msgs::JointState, topics::Qos};
use fly_node::{
    testing::{assert_private_netns, wing_angles},
    FlyNode, NodeBuilder,
};

const ROLE: &str = "FLY_DDS_BENCH_ROLE";

fn node(name: &str) -> FlyNode {
    NodeBuilder::new(name)
        .namespace("/bench")
        .args(["--ros-args", "--log-level", "error"])
        .build()
        .expect("bench node")
}

fn msg(seq: u64) -> JointState {
    let stamp = fly_msgs::builtin_interfaces::Time {
        sec: (seq / 1_000_000_000) as i32,
        nanosec: (seq % 1_000_000_000) as u32,
    };
    wing_angles(stamp, [0.1, -0.1, 0.2, -0.2], [1.0, -1.0, 2.0, -2.0])
}

fn seq_of(m: &JointState) -> u64 {
    m.header.stamp.sec as u64 * 1_000_000_000 + m.header.stamp.nanosec as u64
}

/// Child: echo pings back until told to stop (frame_id "end").
async fn pong() {
    let mut n = node("bench_pong");
    let sub = n
        .subscription_named::<JointState>("ping", &Qos::reliable(10))
        .unwrap();
    let p = n
        .publisher_named::<JointState>("pong", &Qos::reliable(10))
        .unwrap();
    println!("ready");
    loop {
        let Ok((m, _)) = sub.recv().await else { break };
        let end = m.header.frame_id == "end";
        let _ = p.publish(m);
        if end {
            break;
        }
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
}

/// Child: count the flood, report JSON when the end marker arrives.
async fn sink() {
    let mut n = node("bench_sink");
    let sub = n
        .subscription_named::<JointState>("flood", &Qos::reliable(1000))
        .unwrap();
    println!("ready");
    let (mut count, mut lost, mut out_of_order, mut next) = (0u64, 0u64, 0u64, 0u64);
    let mut t_first = None;
    let mut t_last = Instant::now();
    'outer: loop {
        let Ok(first) = sub.recv().await else { break };
        let mut batch = vec![first];
        while let Ok(Some(m)) = sub.try_recv() {
            batch.push(m);
        }
        for (m, _) in batch {
            if m.header.frame_id == "end" {
                break 'outer;
            }
            let s = seq_of(&m);
            t_first.get_or_insert_with(Instant::now);
            t_last = Instant::now();
            count += 1;
            if s > next {
                lost += s - next;
            } else if s < next {
                out_of_order += 1;
            }
            next = s + 1;
        }
    }
    let secs = t_first.map_or(0.0, |t| t_last.duration_since(t).as_secs_f64());
    println!(
        "{{\"received\": {count}, \"lost\": {lost}, \"out_of_order\": {out_of_order}, \"seconds\": {secs}}}"
    );
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

fn spawn_child(role: &str) -> (std::process::Child, impl Iterator<Item = String>) {
    let exe = std::env::current_exe().unwrap();
    let mut child = Command::new(exe)
        .env(ROLE, role)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let lines = BufReader::new(child.stdout.take().unwrap())
        .lines()
        .map_while(Result::ok)
        .filter(|l| !l.starts_with('['));
    (child, lines)
}

/// Round trips in µs: `n` pings, back-to-back if `period` is None.
async fn round_trips(n: usize, period: Option<Duration>) -> Vec<f64> {
    let (mut child, mut lines) = spawn_child("pong");
    assert_eq!(lines.next().as_deref(), Some("ready"));
    let mut node = node("bench_ping");
    let p = node
        .publisher_named::<JointState>("ping", &Qos::reliable(10))
        .unwrap();
    let sub = node
        .subscription_named::<JointState>("pong", &Qos::reliable(10))
        .unwrap();
    // Discovery: ping until pongs come back.
    let t0 = Instant::now();
    loop {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "pong never answered"
        );
        p.publish(msg(u64::MAX / 2)).unwrap();
        if tokio::time::timeout(Duration::from_millis(100), sub.recv())
            .await
            .is_ok()
        {
            break;
        }
    }
    while let Ok(Some(_)) = sub.try_recv() {}
    let warmup = 200;
    let mut rtts = Vec::with_capacity(n);
    let mut tick = period.map(tokio::time::interval);
    for i in 0..(n + warmup) as u64 {
        if let Some(t) = tick.as_mut() {
            t.tick().await;
        }
        let t = Instant::now();
        p.publish(msg(i)).unwrap();
        loop {
            let (m, _) = tokio::time::timeout(Duration::from_secs(5), sub.recv())
                .await
                .expect("pong lost")
                .unwrap();
            if seq_of(&m) == i {
                break;
            }
        }
        if i as usize >= warmup {
            rtts.push(t.elapsed().as_secs_f64() * 1e6);
        }
    }
    let mut end = msg(0);
    end.header.frame_id = "end".into();
    p.publish(end).unwrap();
    let _ = child.wait();
    rtts.sort_by(f64::total_cmp);
    rtts
}

/// Flood at `rate` msgs/s for `secs`; returns (sent, sink report line).
async fn flood(rate: f64, secs: f64) -> (u64, String) {
    let (mut child, mut lines) = spawn_child("sink");
    assert_eq!(lines.next().as_deref(), Some("ready"));
    let mut node = node("bench_flood");
    let p = node
        .publisher_named::<JointState>("flood", &Qos::reliable(1000))
        .unwrap();
    tokio::time::timeout(
        Duration::from_secs(20),
        p.inner().wait_for_subscription(node.ros_node()),
    )
    .await
    .expect("sink matched");
    tokio::time::sleep(Duration::from_millis(500)).await;
    let burst = (rate / 1000.0).round().max(1.0) as u64;
    let total = (rate * secs) as u64;
    let mut tick = tokio::time::interval(Duration::from_millis(1));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Burst);
    let mut seq = 0u64;
    while seq < total {
        tick.tick().await;
        for _ in 0..burst.min(total - seq) {
            p.publish_async(msg(seq)).await.expect("publish");
            seq += 1;
        }
    }
    let mut end = msg(seq);
    end.header.frame_id = "end".into();
    p.publish_async(end).await.unwrap();
    let report = lines.next().unwrap_or_default();
    let _ = child.wait();
    (seq, report)
}

/// `ddsperf` round trip (µs, doubled from its half round trip): (median, p99).
fn ddsperf_rtt(size: usize, rate: Option<&str>, secs: u32) -> Option<(f64, f64)> {
    let mut pong = Command::new("ddsperf")
        .args(["-D", &(secs + 2).to_string(), "pong"])
        .stdout(Stdio::null())
        .spawn()
        .ok()?;
    std::thread::sleep(Duration::from_millis(500));
    let mut args = vec!["-D".to_string(), secs.to_string(), "ping".into()];
    if let Some(r) = rate {
        args.push(r.into());
    }
    args.extend(["size".into(), size.to_string()]);
    let out = Command::new("ddsperf").args(&args).output().ok()?;
    let _ = pong.wait();
    // Lines: "... size S mean Xus min Xus 50% Xus 90% Xus 99% Xus max Xus cnt N"; skip the first
    // second (discovery), take the median of the per-second figures.
    let text = String::from_utf8_lossy(&out.stdout);
    let field = |l: &str, key: &str| -> Option<f64> {
        let rest = l.split(key).nth(1)?;
        rest.split_whitespace()
            .next()?
            .trim_end_matches("us")
            .parse()
            .ok()
    };
    let mut med: Vec<f64> = vec![];
    let mut p99: Vec<f64> = vec![];
    for l in text.lines().filter(|l| l.contains(" 50% ")).skip(1) {
        med.push(2.0 * field(l, " 50% ")?);
        p99.push(2.0 * field(l, " 99% ")?);
    }
    if med.is_empty() {
        return None;
    }
    med.sort_by(f64::total_cmp);
    p99.sort_by(f64::total_cmp);
    Some((percentile(&med, 0.5), percentile(&p99, 0.5)))
}

/// `ddsperf pub rate size S` into `ddsperf sub`: (received per s, lost).
fn ddsperf_throughput(size: usize, rate: &str, secs: u32) -> Option<(f64, u64)> {
    let sub = Command::new("ddsperf")
        .args(["-D", &(secs + 2).to_string(), "sub"])
        .stdout(Stdio::piped())
        .spawn()
        .ok()?;
    std::thread::sleep(Duration::from_millis(500));
    Command::new("ddsperf")
        .args([
            "-D",
            &secs.to_string(),
            "pub",
            rate,
            "size",
            &size.to_string(),
        ])
        .stdout(Stdio::null())
        .status()
        .ok()?;
    let out = sub.wait_with_output().ok()?;
    let text = String::from_utf8_lossy(&out.stdout);
    let last = text.lines().rfind(|l| l.contains(" total "))?;
    let num = |key: &str| -> Option<f64> {
        last.split(key)
            .nth(1)?
            .split_whitespace()
            .next()?
            .parse()
            .ok()
    };
    let total = num(" total ")?;
    let lost = num(" lost ")? as u64;
    Some((total / secs as f64, lost))
}

fn main() {
    match std::env::var(ROLE).as_deref() {
        Ok("pong") => return tokio::runtime::Runtime::new().unwrap().block_on(pong()),
        Ok("sink") => return tokio::runtime::Runtime::new().unwrap().block_on(sink()),
        _ => {}
    }
    if std::env::args().any(|a| a == "--list") {
        return; // `cargo bench -- --list` / `cargo test --benches` probing
    }
    assert_private_netns();
    let size = fly_msgs::encode(&msg(1)).expect("encode").len();
    let rt = tokio::runtime::Runtime::new().unwrap();
    println!("JointState payload: {size} bytes (CDR with header)");

    println!("\n## Round trip, two processes, reliable (us)");
    println!(
        "| mode | fly_node median | fly_node p99 | ddsperf median | ddsperf p99 | ratio (median) |"
    );
    println!("|---|---|---|---|---|---|");
    for (label, period, dds_rate, n) in [
        ("back-to-back", None, None, 5000usize),
        (
            "100 Hz",
            Some(Duration::from_millis(10)),
            Some("100Hz"),
            500,
        ),
    ] {
        let r = rt.block_on(round_trips(n, period));
        let (m, p99) = (percentile(&r, 0.5), percentile(&r, 0.99));
        let secs = if period.is_some() { 6 } else { 4 };
        match ddsperf_rtt(size, dds_rate, secs) {
            Some((dm, dp)) => println!(
                "| {label} | {m:.1} | {p99:.1} | {dm:.1} | {dp:.1} | {:.2} |",
                m / dm
            ),
            None => println!("| {label} | {m:.1} | {p99:.1} | (ddsperf not run) | | |"),
        }
    }

    println!("\n## Throughput, JointState, reliable keep-last 1000, 5 s");
    println!("| target /s | fly_node sent | fly_node received /s | lost | out of order | ddsperf received /s | ddsperf lost |");
    println!("|---|---|---|---|---|---|---|");
    for rate in [20_000.0, 40_000.0] {
        let (sent, report) = rt.block_on(flood(rate, 5.0));
        let v: serde_json::Value = serde_json::from_str(&report).unwrap_or_default();
        let recv = v["received"].as_f64().unwrap_or(0.0);
        let secs = v["seconds"].as_f64().unwrap_or(1.0).max(1e-9);
        let dds = ddsperf_throughput(size, &format!("{}Hz", rate as u64), 5);
        let (dr, dl) = dds.map_or(("-".into(), "-".into()), |(r, l)| {
            (format!("{r:.0}"), l.to_string())
        });
        println!(
            "| {rate:.0} | {sent} | {:.0} | {} | {} | {dr} | {dl} |",
            recv / secs,
            v["lost"],
            v["out_of_order"]
        );
    }
}
