//! Interop with the real nodes: an Eclipse Cyclone DDS peer (Python binding, types declared with
//! ROS 2's DDS names, `tests/python/stand_cyclone_peer.py`) receives and decodes the running set's
//! wing angles, body torques and stroke estimates, and publishes a torque setpoint that the
//! controller acts on.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod harness;

use std::time::{Duration, Instant};

use fly_msgs::fly::{ControllerStatus, StrokeEstimate};
use fly_msgs::topics;
use harness::stand_set::{self, Limits};
use harness::{expect, Stand};
use serde_json::Value;

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("peer report has no number `{key}`: {v}"))
}

/// The Cyclone peer against `flystand launch`: what it decodes must be what the model predicts
/// for the stand's drive (stroke amplitude of `left_stroke` from the JointState samples and from
/// the StrokeEstimate within 10% of fly_model's settled cycle; frequency within 1% of the drive;
/// mean lift within 25% of the model's; frames `body`; torques within the sensor's range), and
/// its yaw setpoint must reach the controller (status setpoint equal) and move the measured
/// cycle-averaged yaw torque to within 10% of it, as seen by the peer and by a ros2-client probe.
#[test]
fn cyclone_peer_decodes_the_stand_and_its_setpoint_is_tracked() {
    let model = expect::model_cycle();
    let drive = expect::stand_drive();
    let yaw_sp = 1e-6;
    let mut stand = Stand::new("interop_cyclone");
    let status = stand_set::probe::<ControllerStatus>(&stand, &topics::CONTROLLER_STATUS);
    let strokes = stand_set::probe::<StrokeEstimate>(&stand, &topics::STROKE);
    stand_set::launch(&mut stand, &[]);
    let yaw = yaw_sp.to_string();
    let t0 = Instant::now();
    let peer = stand_set::spawn_python_peer(
        &mut stand,
        "cyclone_peer",
        "stand_cyclone_peer.py",
        &["--yaw-nm", &yaw, "--timeout-s", "90"],
    );
    let st = peer.wait_exit(Duration::from_secs(120)).unwrap();
    let log = peer.log();
    let line = log
        .lines()
        .rev()
        .find(|l| l.starts_with('{'))
        .unwrap_or_else(|| panic!("no report from the peer (exit {st}): {log}"));
    eprintln!("peer report: {line}");
    let r: Value = serde_json::from_str(line).unwrap();
    assert!(
        st.success() && r["ok"] == true,
        "peer failed (exit {st}): {line}"
    );

    // Wing angles: ROS 2 JointState as the topic table defines it.
    assert_eq!(
        r["angle_names"],
        serde_json::json!([
            "left_stroke",
            "right_stroke",
            "left_rotation",
            "right_rotation"
        ]),
        "{line}"
    );
    assert_eq!(r["angle_frame"], "body", "{line}");
    assert_eq!(r["angle_stamps_increasing"], true, "{line}");
    let left = &r["joints"]["left_stroke"];
    let total = num(left, "max_rad") - num(left, "min_rad");
    let want = model.left.total_rad;
    assert!(
        (total - want).abs() <= 0.1 * want,
        "left stroke amplitude from JointState {total} rad, model {want} rad"
    );
    let vmax = num(left, "max_abs_velocity_rad_s");
    let v_model = std::f64::consts::PI * drive.frequency_hz * want; // sinusoid: 2 pi f (total / 2)
    assert!(
        vmax > 0.5 * v_model && vmax < 2.0 * v_model,
        "left stroke velocity peak {vmax} rad/s, sinusoid estimate {v_model} rad/s"
    );

    // Body torques: WrenchStamped in frame body, within the sensor's range, lift as the model's.
    assert_eq!(r["torque_frame"], "body", "{line}");
    let range = stand_set::file_param_f64("fly_torque_sensor", "torque_range_nm", 130e-6);
    let tmax = num(&r, "torque_abs_max_nm");
    assert!(
        tmax > 0.0 && tmax <= range * (1.0 + 1e-9),
        "|torque| max {tmax} N m"
    );
    let lift = num(&r, "lift_mean_n");
    assert!(
        (lift - model.lift_n).abs() <= 0.25 * model.lift_n.abs(),
        "mean lift {lift} N, model {} N",
        model.lift_n
    );

    // A fly_msgs type: StrokeEstimate.
    let f = num(&r, "stroke_frequency_hz");
    assert!(
        (f - drive.frequency_hz).abs() <= 0.01 * drive.frequency_hz,
        "stroke frequency {f} Hz, drive {} Hz",
        drive.frequency_hz
    );
    let lt = num(&r, "stroke_left_total_rad");
    assert!(
        (lt - want).abs() <= 0.1 * want,
        "StrokeEstimate left total {lt} rad, model {want} rad"
    );
    assert!(
        num(&r, "stroke_valid") >= 0.9 * num(&r, "strokes"),
        "too few valid strokes: {line}"
    );

    // The peer's setpoint reached the controller, and the measured yaw went to it.
    assert!(
        status.with(|m| m
            .iter()
            .any(|(t, s)| *t >= t0 && s.setpoint_yaw_nm == yaw_sp && s.setpoint_pitch_nm == 0.0)),
        "the controller never took the peer's setpoint"
    );
    let before = num(&r, "yaw_before_nm");
    let after = num(&r, "yaw_after_nm");
    assert!(
        (after - yaw_sp).abs() <= 0.1 * yaw_sp && (after - yaw_sp).abs() < (before - yaw_sp).abs(),
        "yaw torque {before} N m before, {after} N m after the peer's setpoint {yaw_sp} N m: {}",
        r["yaw_after_series_nm"]
    );
    let probe_after: Vec<f64> = strokes.with(|m| {
        m.iter()
            .rev()
            .take(10)
            .map(|(_, s)| s.torque_yaw_nm)
            .collect()
    });
    let probe_mean = probe_after.iter().sum::<f64>() / probe_after.len() as f64;
    assert!(
        (probe_mean - yaw_sp).abs() <= 0.1 * yaw_sp,
        "ros2-client probe: yaw {probe_mean} N m after the setpoint"
    );
    // The controller's command stayed within the drive's limits while it acted.
    let limits = Limits::of_drive();
    status.with(|m| {
        for (_, s) in m {
            assert!(
                s.command_delta2_m.abs() <= limits.control_m
                    && s.command_delta3_m.abs() <= limits.control_m,
                "{s:?}"
            );
        }
    });
    // The set is still up (the peer itself has exited).
    assert!(
        stand.proc("launch").try_status().is_none(),
        "the node set stopped: {}",
        stand.proc("launch").log()
    );
}
