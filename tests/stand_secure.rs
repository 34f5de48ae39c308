//! The stand secured by its SROS2 policy (#15), proven by an independent DDS implementation:
//! Debian's Fast DDS 2.9 (`tests/fastdds/secure_peer.cpp`) with the enclaves of a keystore
//! `flystand security generate-artifacts` made.
//! - the operator's enclave reads the secured wing angles and its encrypted drive commands move
//!   the drive, while a loopback capture sees the wing angles in clear and the commands never;
//! - without credentials, with another keystore's, or with an enclave the policy does not let
//!   command (Fast DDS and flystand's own tool), nothing reaches the drive, and the stand says
//!   so in its log and /diagnostics;
//! - a node whose enclave is unusable refuses to start under Enforce, naming the reason.
//!
//! The stand runs without the controller (the drive waits for the others only), so every drive
//! command the drive counts is the peer's.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod harness;

use std::path::Path;
use std::time::{Duration, Instant};

use harness::capture::LoopbackCapture;
use harness::{bin_path, fastdds, security, stand_set, wait_until, Stand};
use serde_json::Value;

/// Bytes of the peer's drive commands (their header's frame id) that must never travel in clear.
const MARKER: &str = "flystand-secret-7f3a9c";

/// The nodes of these tests: the stand without the controller.
const NODES: &str = "fly_plant,fly_torque_sensor,fly_estimator,fly_state_publisher,fly_drive";
const DRIVE_WAITS_FOR: &str =
    "fly_drive:lockstep_wait_for:=fly_plant,fly_torque_sensor,fly_estimator,fly_state_publisher";

/// `flystand launch --keystore KS` of [`NODES`].
fn launch(stand: &mut Stand, ks: &Path) {
    let ks = ks.display().to_string();
    stand_set::launch_with(
        stand,
        &["--nodes", NODES, "--keystore", &ks],
        &["-p", DRIVE_WAITS_FOR],
    );
}

/// One field of the next drive/state, read secured as the operator.
fn drive_state(stand: &mut Stand, name: &str, ks: &Path, field: &str) -> f64 {
    security::echo_field(stand, name, ks, None, "/fly/drive/state", field)
}

/// Waits until the secured stand runs: a secured operator reads a wing angle.
fn wait_running(stand: &mut Stand, ks: &Path) {
    let (ok, log) = security::flystand(
        stand,
        "wait_running",
        ks,
        None,
        &[
            "topic",
            "echo",
            "/fly/wing_angle",
            "--once",
            "--timeout",
            "60",
        ],
    );
    assert!(
        ok,
        "the secured stand did not run:\n{log}\n{}",
        stand.logs()
    );
}

/// The Fast DDS peer with `args` (enclave folder first if any) to its exit: exit success and
/// its JSON report (if it printed one), and its whole output.
fn peer(
    stand: &mut Stand,
    name: &str,
    enclave: Option<&str>,
    args: &[&str],
) -> (bool, Option<Value>, String) {
    let domain = stand.domain_id.to_string();
    let mut all = vec!["--domain", &domain];
    if let Some(e) = enclave {
        all.extend(["--enclave", e]);
    }
    all.extend_from_slice(args);
    let p = stand.spawn(name, fastdds::secure_peer(), &all);
    let st = p.wait_exit(Duration::from_secs(90)).unwrap();
    let log = p.log();
    let report = log
        .lines()
        .rev()
        .find(|l| l.starts_with('{'))
        .map(|l| serde_json::from_str(l).unwrap());
    (st.success(), report, log)
}

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("no number {key} in {v}"))
}

#[test]
fn a_fastdds_operator_reads_the_secured_stand_and_its_encrypted_commands_move_the_drive() {
    let mut stand = Stand::new("secure_operator");
    let ks = security::keystore(&mut stand, "keystore");
    launch(&mut stand, &ks);
    wait_running(&mut stand, &ks);
    let before = drive_state(&mut stand, "accepted_before", &ks, "commands_accepted");
    assert_eq!(before, 0.0, "the drive had commands before the peer's");

    let capture = LoopbackCapture::start(vec![b"left_stroke".to_vec(), MARKER.as_bytes().to_vec()]);
    let op = security::enclave_dir(&ks, "operator");
    // 4 s from the first wing angle, waited for up to 30 s: the peer's secured discovery with
    // the five nodes (a handshake and a key exchange each) took 3.5 s of a fixed 4 s window
    // with the cores loaded, and sometimes all of it (0 wing angles).
    let (ok, r, log) = peer(
        &mut stand,
        "fd_listen",
        Some(&op),
        &["--timeout", "30", "listen", "4"],
    );
    let r = r.unwrap_or_else(|| panic!("no report:\n{log}"));
    assert!(ok, "{log}");
    assert!(
        num(&r, "wing_angle_samples") > 1000.0,
        "the Fast DDS operator got {} wing angles in 4 s from its first (2 kHz published): {r}",
        r["wing_angle_samples"]
    );
    assert_eq!(r["joint_names"][0], "left_stroke", "{r}");
    assert!(num(&r, "unauthorized_participants") == 0.0, "{r}");

    // Its writer waits for the drive's reader up to 30 s for the same reason (its default,
    // 10 s, ran out once with the machine's load average at 11).
    let (ok, r, log) = peer(
        &mut stand,
        "fd_command",
        Some(&op),
        &[
            "--timeout",
            "30",
            "--frame-id",
            MARKER,
            "command",
            "2.5e-4",
            "3",
        ],
    );
    let r = r.unwrap_or_else(|| panic!("no report:\n{log}"));
    assert!(ok, "{log}");
    assert!(
        num(&r, "matched_readers") >= 1.0,
        "the drive did not match: {r}"
    );
    let sent = num(&r, "sent");
    assert_eq!(sent, 30.0, "{r}");
    let seen = capture.stop();

    // Reliable: every command the peer sent after the match, decrypted and counted.
    let t0 = Instant::now();
    let accepted = loop {
        let a = drive_state(&mut stand, "accepted_after", &ks, "commands_accepted");
        if a >= sent || t0.elapsed() > Duration::from_secs(30) {
            break a;
        }
    };
    assert_eq!(
        accepted, sent,
        "the drive accepted {accepted} of the operator's {sent} encrypted commands"
    );
    let (clear, secret) = (seen.containing[0], seen.containing[1]);
    assert!(
        clear > 0,
        "the capture saw no wing angle in clear ({} packets): it captured nothing useful",
        seen.packets
    );
    assert_eq!(
        secret, 0,
        "an encrypted drive command travelled in clear ({} packets, {clear} with wing angles)",
        seen.packets
    );
    assert!(
        stand.proc("launch").try_status().is_none(),
        "the secured stand stopped:\n{}",
        stand.logs()
    );
}

#[test]
fn no_credentials_a_strangers_or_a_denied_enclave_reach_the_drive_and_the_stand_says_so() {
    let mut stand = Stand::new("secure_intruders");
    let ks = security::keystore(&mut stand, "keystore");
    let stranger = security::keystore(&mut stand, "stranger");
    launch(&mut stand, &ks);
    wait_running(&mut stand, &ks);

    // No credentials: discovery sees participants, nothing matches.
    let (ok, r, log) = peer(
        &mut stand,
        "fd_plain_listen",
        None,
        &["--timeout", "3", "listen", "3"],
    );
    let r = r.unwrap_or_else(|| panic!("no report:\n{log}"));
    assert!(ok, "{log}");
    assert_eq!(num(&r, "wing_angle_samples"), 0.0, "{r}");
    assert_eq!(num(&r, "matched_writers"), 0.0, "{r}");
    let (_, r, log) = peer(
        &mut stand,
        "fd_plain_command",
        None,
        &["--timeout", "3", "command", "2.5e-4", "2"],
    );
    let r = r.unwrap_or_else(|| panic!("no report:\n{log}"));
    assert_eq!(num(&r, "matched_readers"), 0.0, "{r}");

    // Another keystore's operator: authentication fails both ways.
    let other = security::enclave_dir(&stranger, "operator");
    let (_, r, log) = peer(
        &mut stand,
        "fd_stranger",
        Some(&other),
        &["--timeout", "5", "command", "2.5e-4", "2"],
    );
    let r = r.unwrap_or_else(|| panic!("no report:\n{log}"));
    assert_eq!(num(&r, "matched_readers"), 0.0, "{r}");
    assert_eq!(num(&r, "authorized_participants"), 0.0, "{r}");

    // The stand's view enclave may not command: Fast DDS refuses to create the writer.
    let view = security::enclave_dir(&ks, "view");
    let (ok, _, log) = peer(
        &mut stand,
        "fd_view_command",
        Some(&view),
        &["command", "2.5e-4", "2"],
    );
    assert!(
        !ok,
        "the view enclave's Fast DDS writer of drive/command was created:\n{log}"
    );
    assert!(
        log.contains("rt/fly/drive/command") && log.contains("allow rule"),
        "{log}"
    );
    // And so does flystand's own tool, naming the topic.
    let (ok, log) = security::flystand(
        &mut stand,
        "pub_as_view",
        &ks,
        Some("/fly/view"),
        &[
            "topic",
            "pub",
            "/fly/drive/command",
            "fly_msgs/msg/DriveCommand",
            "{fields: 2, power_amplitude_m: 2.5e-4}",
            "--once",
        ],
    );
    assert!(
        !ok,
        "flystand published drive commands as /fly/view:\n{log}"
    );
    assert!(
        log.contains("Not allowed") && log.contains("rt/fly/drive/command"),
        "{log}"
    );

    assert_eq!(
        drive_state(&mut stand, "accepted", &ks, "commands_accepted"),
        0.0,
        "the drive accepted a command from a peer the policy does not permit"
    );

    // Not silent: the nodes logged the stranger's rejection and report it in /diagnostics.
    let logs = stand.logs();
    assert!(
        logs.lines()
            .any(|l| l.contains("[fly_drive") && l.contains("SECURITY: (")),
        "the drive logged no security event:\n{logs}"
    );
    // /diagnostics carries every node's status in turn: read it until the drive's security
    // report is among what arrived (a fixed number of messages may all be other nodes').
    let mut diag = String::new();
    let mut k = 0;
    let reported = |d: &str| {
        d.contains("key: security_events")
            && d.contains("key: security_last_event")
            && d.contains("value: enclave /fly/fly_drive")
    };
    let found = wait_until(
        Duration::from_secs(120),
        "the drive's security report",
        || {
            k += 1;
            let (ok, text) = security::flystand(
                &mut stand,
                &format!("diagnostics_{k}"),
                &ks,
                None,
                &[
                    "topic",
                    "echo",
                    "/diagnostics",
                    "--count",
                    "15",
                    "--timeout",
                    "30",
                ],
            );
            assert!(ok, "{text}");
            diag.push_str(&text);
            reported(&diag)
        },
    );
    assert!(
        found.is_ok(),
        "no security event of the drive in /diagnostics:\n{diag}"
    );
    assert!(diag.contains("value: enclave /fly/fly_drive"), "{diag}");
}

#[test]
fn a_node_with_an_unusable_enclave_refuses_to_start_under_enforce() {
    let mut stand = Stand::new("secure_refusal");
    let ks = security::keystore(&mut stand, "keystore");
    let env = security::env(&ks, None);
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    let args = stand_set::node_args(&["--enclave", "/fly/nobody"]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let p = stand.spawn_env("drive_nobody", bin_path("fly_drive"), &args, &env);
    let st = p.wait_exit(Duration::from_secs(30)).unwrap();
    let log = p.log();
    assert!(
        !st.success(),
        "fly_drive started with a missing enclave:\n{log}"
    );
    assert!(
        log.contains("ROS_SECURITY_STRATEGY=Enforce")
            && log.contains("/fly/nobody")
            && log.contains("create-enclave"),
        "{log}"
    );
}
