//! The stand composed into one process (`flystand launch --composed`, docs/composition.md): its
//! nodes stay ROS 2 nodes for every other process. Another process lists them in the graph,
//! echoes their topics over DDS, reads their parameters through the parameter services, and
//! what it publishes reaches them; the container's nodes talk to each other in process (their
//! participants ignore each other: none of their own data goes over DDS while nobody outside
//! reads). The same record as separate processes: `tests/stand_determinism.rs`.
//! Run inside a private network namespace:
//! `unshare -n sh -c 'ip link set lo up && cargo test --test stand_composed'`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod harness;

use std::time::Duration;

use harness::{bin_path, flystand_output, stand_set, wait_until, Stand};

const UP: Duration = Duration::from_secs(60);

/// `flystand launch --composed` in `/fly`, lockstep, unpaced drive at 300 um.
fn launch(stand: &mut Stand, log_dir: &std::path::Path) {
    stand_set::assert_experiment_nodes_built();
    let params = stand_set::params_file();
    let exe_dir = bin_path("flystand").parent().unwrap().to_path_buf();
    let args = [
        "launch",
        "--composed",
        "--exe-dir",
        exe_dir.to_str().unwrap(),
        "--params-file",
        params.to_str().unwrap(),
        "--log-dir",
        log_dir.to_str().unwrap(),
        "--",
        "-p",
        "fly_drive:power_amplitude_m:=300e-6",
    ];
    stand.spawn("launch", bin_path("flystand"), &args);
}

#[test]
fn composed_nodes_are_ros2_nodes_for_other_processes() {
    harness::assert_private_netns();
    let tmp = tempfile::tempdir().unwrap();
    let mut stand = Stand::new("composed");
    launch(&mut stand, tmp.path());

    // One process hosts them all, each with its own log.
    wait_until(UP, "fly_container to host the stand's nodes", || {
        stand_set::NODES
            .iter()
            .all(|n| tmp.path().join(format!("{n}.log")).exists())
    })
    .unwrap();

    // The graph from another process: every node, by its own name.
    let mut names = Vec::new();
    wait_until(UP, "every composed node in `flystand node list`", || {
        let (ok, lines) = flystand_output(&mut stand, "node_list", &["node", "list"]);
        names = lines;
        ok && stand_set::NODES
            .iter()
            .all(|n| names.iter().any(|l| l.trim() == format!("/fly/{n}")))
    })
    .unwrap_or_else(|e| panic!("{e}: {names:?}"));

    // Its topics over DDS: wing angles of a flapping fly, the four joints.
    let (ok, lines) = flystand_output(
        &mut stand,
        "echo",
        &["topic", "echo", "/fly/wing_angle", "--once"],
    );
    assert!(ok, "no wing_angle from the composed stand: {lines:?}");
    let text = lines.join("\n");
    for j in fly_msgs::frames::JOINT_NAMES {
        assert!(
            text.contains(j),
            "{j} not in the echoed wing_angle:\n{text}"
        );
    }

    // Parameters through the parameter services of a composed node.
    let (ok, lines) = flystand_output(
        &mut stand,
        "param_get",
        &["param", "get", "/fly/fly_drive", "power_amplitude_m"],
    );
    assert!(ok, "param get failed: {lines:?}");
    assert!(
        lines.iter().any(|l| l.contains("0.0003")),
        "power_amplitude_m of the composed drive: {lines:?}"
    );

    // What another process publishes reaches a composed node: a yaw setpoint taken by the
    // composed controller (closed loop by default) shows in its status.
    let (ok, lines) = flystand_output(
        &mut stand,
        "pub",
        &[
            "topic",
            "pub",
            "/fly/torque_setpoint",
            "geometry_msgs/msg/Vector3Stamped",
            "{header: {frame_id: body}, vector: {z: 1.0e-6}}",
            "-w",
            "1",
            "--times",
            "5",
        ],
    );
    assert!(ok, "topic pub failed: {lines:?}");
    let mut last = String::new();
    wait_until(UP, "the composed controller to take the setpoint", || {
        let (_, lines) = flystand_output(
            &mut stand,
            "status",
            &["topic", "echo", "/fly/controller/status", "--once"],
        );
        last = lines.join("\n");
        field(&last, "setpoint_yaw_nm").is_some_and(|v| (v - 1.0e-6).abs() < 1e-12)
    })
    .unwrap_or_else(|e| panic!("{e}; last status:\n{last}"));
}

/// The number after `name:` in an echoed message.
fn field(text: &str, name: &str) -> Option<f64> {
    text.lines()
        .find_map(|l| l.trim().strip_prefix(&format!("{name}:")))
        .and_then(|v| v.trim().parse().ok())
}
