//! The Foxglove WebSocket bridge against a client nobody here wrote (issue #16): the whole set
//! runs and two `flystand view` processes join it, one read-only and one started with
//! `--allow-publish`. tests/python/foxglove_client.py speaks the protocol with the `websockets`
//! package and decodes every message with `rosbags`, its types built from the ros2msg schemas the
//! server advertised. Against each view it checks the advertised topics (the topic table plus
//! `/clock`, `/tf`, `/robot_description`), the joint names, the rates per second of stand time
//! and the server's time from `/clock`; against the read-only view a client's yaw setpoint is
//! refused with a status and the controller's setpoint stays put; against the other a channel on
//! the plant's wing angles is refused (not an operator's topic), while the controller takes the
//! yaw setpoint and the body torque follows the step.
//!
//! Run inside a private network namespace (scripts/test does):
//! `unshare -n sh -c 'ip link set lo up && cargo test --test view_bridge'`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod harness;

use std::time::Duration;

use fly_msgs::topics;
use harness::stand_set::{self, NS};
use harness::{bin_path, python, repo_root, Stand};

/// The yaw setpoint the client publishes [N m].
const STEP_YAW_NM: f64 = 1.0e-6;
/// Least share of the nominal rate each subscribed topic must reach, per second of stand time.
const MIN_RATE_SHARE: f64 = 0.9;

/// `flystand view` on free ports as child `name`; its WebSocket URL.
fn start_view(stand: &mut Stand, name: &str, extra: &[&str]) -> String {
    let mut args = vec!["--port", "0", "--page-port", "0", "--namespace", NS];
    args.extend_from_slice(extra);
    harness::view::start(stand, name, &args).ws_url
}

/// foxglove_client.py in `mode` against `url`: its JSON report.
fn client(url: &str, mode: &str, extra: &[&str]) -> serde_json::Value {
    let out = std::process::Command::new(python())
        .arg(repo_root().join("tests/python/foxglove_client.py"))
        .args(["--url", url, "--mode", mode, "--timeout", "90"])
        .args(extra)
        .args(["--yaw-nm", &STEP_YAW_NM.to_string()])
        .output()
        .expect("run foxglove_client.py");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "foxglove_client.py --mode {mode} on {url} ({}): {}\n{stdout}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("{e}: {stdout}"))
}

/// fly_plant's `publish_rate_hz` in the stand's parameter file (its default otherwise).
fn plant_rate_hz() -> f64 {
    stand_set::file_param_f64(
        "fly_plant",
        "publish_rate_hz",
        fly_cores::plant::PlantConfig::default().publish_rate_hz,
    )
}

/// What every client saw, whatever its mode: channels, joint names, rates, stand time.
fn assert_observed(v: &serde_json::Value) {
    let channels: Vec<&str> = v["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect();
    for t in topics::ALL {
        let name = t.resolve(NS);
        assert!(channels.contains(&name.as_str()), "{name} advertised: {v}");
    }
    for name in ["/clock", "/tf", "/tf_static", "/robot_description"] {
        assert!(channels.contains(&name), "{name} advertised: {v}");
    }
    let caps = v["capabilities"].as_array().unwrap();
    assert!(caps.iter().any(|c| c == "time"), "the time capability: {v}");
    assert!(caps.iter().any(|c| c == "parameters"), "parameters: {v}");

    // Parameters: every node's, named as foxglove_bridge names them, readable; setting refused.
    let nodes = v["parameters_all_nodes"].as_array().unwrap();
    for n in stand_set::NODES {
        let name = format!("{NS}/{n}");
        assert!(
            nodes.iter().any(|x| x == name.as_str()),
            "{name}'s parameters: {v}"
        );
    }
    assert!(v["parameters_all"].as_u64().unwrap() > 20, "{v}");
    let plant_rate = plant_rate_hz();
    assert_eq!(
        v["parameters_some"]["/fly/fly_plant.publish_rate_hz"].as_f64(),
        Some(plant_rate),
        "{v}"
    );
    let rtf = v["parameters_some"]["/fly/fly_drive.real_time_factor"].as_f64();
    assert!(rtf.is_some(), "{v}");
    assert!(
        v["set_parameters_status"]
            .as_str()
            .is_some_and(|s| s.contains("flystand param set")),
        "{v}"
    );
    assert_eq!(
        v["real_time_factor_after_set"].as_f64(),
        rtf,
        "read-only: {v}"
    );

    let names: Vec<&str> = v["joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap())
        .collect();
    assert_eq!(names, fly_msgs::frames::JOINT_NAMES.to_vec(), "{v}");

    let wing_hz = plant_rate_hz();
    let torque_hz = stand_set::file_param_f64(
        "fly_torque_sensor",
        "sample_rate_hz",
        fly_cores::torque_sensor::Config::default().sample_rate_hz,
    );
    for (key, nominal) in [("wing_angle_hz", wing_hz), ("body_torque_hz", torque_hz)] {
        let got = v[key].as_f64().unwrap();
        assert!(
            got >= MIN_RATE_SHARE * nominal && got <= 1.02 * nominal,
            "{key} {got:.1} per stand second, nominal {nominal}: {v}"
        );
    }
    for k in ["left_stroke_range_rad", "right_stroke_range_rad"] {
        let r = v[k].as_array().unwrap();
        let (lo, hi) = (r[0].as_f64().unwrap(), r[1].as_f64().unwrap());
        assert!(hi - lo > 0.3, "{k} [{lo}, {hi}]: the wing flaps: {v}");
        assert!(lo.abs() < 1.6 && hi.abs() < 1.6, "{k} [{lo}, {hi}]: {v}");
    }
    assert_eq!(v["body_torque_frame"], fly_msgs::frames::BODY, "{v}");
    // The server's time is stand time from /clock (counted from the stand's epoch, not the wall
    // clock) and within a second of the messages' log times.
    let time_ns = v["time_ns"].as_u64().expect("a server time from /clock") as i64;
    let last = v["last_log_time_ns"].as_u64().unwrap() as i64;
    let epoch = fly_msgs::stand_time::EPOCH_NS;
    assert!(
        time_ns > epoch && time_ns - epoch < 3_600 * 1_000_000_000,
        "stand time (less than an hour after {epoch} ns), not wall time: {v}"
    );
    assert!(time_ns.abs_diff(last) < 1_000_000_000, "{v}");
}

#[test]
fn a_foxglove_client_sees_the_stand_and_moves_it_only_when_allowed() {
    let mut stand = Stand::new("view_bridge");
    stand_set::spawn_set(&mut stand, &|_| Vec::new());
    let read_only = start_view(&mut stand, "view_read_only", &[]);
    let writable = start_view(&mut stand, "view_writable", &["--allow-publish"]);

    // The read-only view: everything readable, the setpoint refused and unchanged.
    let v = client(&read_only, "step-refused", &[]);
    eprintln!("read-only view: {v}");
    assert_observed(&v);
    let caps = v["capabilities"].as_array().unwrap();
    assert!(
        !caps.iter().any(|c| c == "clientPublish"),
        "a read-only view does not offer clientPublish: {v}"
    );
    assert_eq!(v["setpoint_before_nm"].as_f64(), Some(0.0), "{v}");
    assert_eq!(v["setpoint_after_nm"].as_f64(), Some(0.0), "{v}");
    let statuses = v["statuses"].as_array().unwrap();
    assert!(
        statuses
            .iter()
            .any(|s| s.as_str().is_some_and(|s| !s.is_empty())),
        "the refusal is reported to the client: {v}"
    );
    stand.assert_all_running();

    // The writable view: the controller takes the client's setpoint and the torque follows.
    let layout = repo_root().join("config/foxglove/flystand.json");
    let v = client(
        &writable,
        "step",
        &["--layout", layout.to_str().expect("utf-8 path")],
    );
    eprintln!("writable view: {v}");
    assert_observed(&v);
    let caps = v["capabilities"].as_array().unwrap();
    assert!(caps.iter().any(|c| c == "clientPublish"), "{v}");
    // Only the operator's topics: the client's attempt on the plant's wing angles was refused.
    let refusals = v["statuses"].as_array().unwrap();
    let wing = topics::WING_ANGLE.resolve(NS);
    assert!(
        refusals.iter().any(|s| s
            .as_str()
            .is_some_and(|s| s.contains(&wing) && s.contains("may publish only on"))),
        "{wing} refused: {v}"
    );
    assert_eq!(v["setpoint_before_nm"].as_f64(), Some(0.0), "{v}");
    assert_eq!(v["setpoint_after_nm"].as_f64(), Some(STEP_YAW_NM), "{v}");
    let before = v["yaw_before_nm"].as_f64().unwrap();
    let after = v["yaw_after_nm"].as_f64().unwrap();
    let measured = v["measured_yaw_after_nm"].as_f64().unwrap();
    assert!(
        before.abs() < 0.3 * STEP_YAW_NM,
        "yaw torque before the step {before:e}: {v}"
    );
    assert!(
        (after - STEP_YAW_NM).abs() < 0.25 * STEP_YAW_NM,
        "mean body yaw torque over 20 strokes, 1 s after the step: {after:e}: {v}"
    );
    assert!(
        (measured - STEP_YAW_NM).abs() < 0.1 * STEP_YAW_NM,
        "the controller's measured yaw torque {measured:e}: {v}"
    );
    assert_layout_works_live(&v["layout"], &v);
    stand.assert_all_running();
}

/// config/foxglove/flystand.json against the live bridge: every topic it uses delivers messages
/// whose header stamps lie on the server's (stand) timeline, every plotted path resolves to a
/// number in a live message, and the 3D panel's URDF arrives.
fn assert_layout_works_live(l: &serde_json::Value, v: &serde_json::Value) {
    let used = l["topics"].as_object().expect("the layout's topics");
    for t in [
        "/robot_description",
        "/tf",
        "/fly/wing_angle",
        "/fly/torque_setpoint",
    ] {
        assert!(used.contains_key(t), "the layout uses {t}: {l}");
    }
    for (t, r) in used {
        assert!(r["messages"].as_u64().unwrap() > 0, "{t}: {v}");
        // Plots use `headerStamp`: within a few stand seconds of the server's time (the client's
        // own setpoint is stamped at the step, about 1.5 s before the end).
        if let Some(d) = r["stamp_minus_server_time_s"].as_f64() {
            assert!(
                d.abs() < 3.0,
                "{t}: header stamp {d} s from the server time: {v}"
            );
        }
    }
    assert_eq!(used["/robot_description"]["urdf_has_robot"], true, "{v}");
    let paths = l["paths"].as_object().unwrap();
    assert!(paths.len() >= 10, "{l}");
    for (p, r) in paths {
        let x = r["value"].as_f64();
        assert!(x.is_some_and(f64::is_finite), "{p}: {r} ({l})");
    }
}

/// `flystand launch --view`: the supervisor starts the view beside the node set (its log lines
/// prefixed `[view`), a client sees the stand through it, and SIGINT stops the view with the rest.
#[test]
fn launch_with_view_serves_the_stand_and_stops_it_with_the_set() {
    let mut stand = Stand::new("view_launch");
    let p = stand.spawn(
        "launch",
        bin_path("flystand"),
        &["launch", "--namespace", NS, "--view", "127.0.0.1:0"],
    );
    let url = harness::view::serving(p).ws_url;
    let log = p.log();
    let line = log.lines().find(|l| l.contains(&url)).unwrap();
    assert!(
        line.starts_with("[view"),
        "the view's lines are prefixed: {line}"
    );
    let v = client(&url, "observe", &[]);
    assert_observed(&v);
    let caps = v["capabilities"].as_array().unwrap();
    assert!(!caps.iter().any(|c| c == "clientPublish"), "read-only: {v}");

    let p = stand.proc("launch");
    p.signal(libc::SIGINT);
    let st = p
        .wait_exit(Duration::from_secs(30))
        .unwrap_or_else(|e| panic!("{e}\n{}", p.log()));
    assert!(
        st.success(),
        "launch exits 0 on SIGINT: {st:?}\n{}",
        p.log()
    );
    // Every node's log is its own lines only: no `tracing` span records (the foxglove crate turns
    // on tracing's `log` feature for the workspace; fly_node's logger drops them).
    let log = p.log();
    assert!(
        !log.lines().any(|l| l.trim_end().ends_with("rosout_raw;")),
        "tracing span records in the nodes' logs:\n{log}"
    );
    // The view went with the set: nothing listens on its port any more.
    let addr = url.trim_start_matches("ws://");
    assert!(
        std::net::TcpStream::connect(addr).is_err(),
        "the view still serves {addr} after launch exited\n{}",
        p.log()
    );
}
