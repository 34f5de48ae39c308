//! The `fly_estimator` executable over real DDS (run inside `unshare -n`): a peer plays wing
//! angles (80 Hz strokes) and body torques; the estimator publishes one stroke estimate per
//! cycle with the frequency, stroke amplitudes and cycle-averaged torques; NaN inputs are counted;
//! bad and unknown parameters stop it at start-up.

use fly_testkit::shell as support;

use std::time::Duration;

use fly_msgs::{
    diagnostic_msgs::DiagnosticArray,
    fly::StrokeEstimate,
    geometry_msgs::{Vector3, Wrench, WrenchStamped},
    sensor_msgs::JointState,
    std_msgs::Header,
    topics,
};
use fly_node::Pub;
use support::{
    assert_rejects_unknown_parameter, assert_stops_at_start_up, diag_value, stand_yaml, test_dir,
    NodeProc, Peer,
};

const EXE: &str = env!("CARGO_BIN_EXE_fly_estimator");
const T: Duration = Duration::from_secs(30);
const YAW: f64 = 1.5e-6;
const PITCH: f64 = -0.5e-6;

fn stand_args() -> Vec<String> {
    vec![
        "--ros-args".into(),
        "--params-file".into(),
        stand_yaml().display().to_string(),
        // No plant, sensor or drive in lockstep here: the test's inputs are injected.
        "-p".into(),
        "lockstep_wait_for:=''".into(),
    ]
}

/// wing_angle sample `k` (2 kHz): left +-1 rad, right +-0.8 rad at 80 Hz.
fn angle(k: u64) -> JointState {
    let t = k as f64 / 2000.0;
    let s = (std::f64::consts::TAU * 80.0 * t).sin();
    JointState {
        header: Header {
            stamp: fly_msgs::stand_time::stamp(k as f64 * 5e-4),
            frame_id: "body".into(),
        },
        name: [
            "left_stroke",
            "right_stroke",
            "left_rotation",
            "right_rotation",
        ]
        .map(String::from)
        .to_vec(),
        position: vec![s, 0.8 * s, 0.0, 0.0],
        velocity: vec![0.0; 4],
        effort: vec![],
    }
}

fn torque(k: u64) -> WrenchStamped {
    WrenchStamped {
        header: Header {
            stamp: fly_msgs::stand_time::stamp(k as f64 * 1e-3),
            frame_id: "body".into(),
        },
        wrench: Wrench {
            force: Vector3 {
                x: 1e-3,
                y: 0.0,
                z: 0.0,
            },
            torque: Vector3 {
                x: 0.0,
                y: PITCH,
                z: YAW,
            },
        },
    }
}

/// Plays 10 ms of stand time per 10 ms of wall time from sample `from` (2 kHz) until `done`.
fn play(
    a: &Pub<JointState>,
    w: &Pub<WrenchStamped>,
    from: u64,
    mut done: impl FnMut() -> bool,
) -> u64 {
    let mut k = from;
    let start = std::time::Instant::now();
    while !done() {
        assert!(
            start.elapsed() < T,
            "timed out playing from {from} (at {k})"
        );
        for _ in 0..20 {
            let _ = a.publish(angle(k));
            if k.is_multiple_of(2) {
                let _ = w.publish(torque(k / 2));
            }
            k += 1;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    k
}

#[test]
fn wing_angles_and_torques_become_one_stroke_estimate_per_cycle() {
    let domain = 41;
    let dir = test_dir("estimator_outputs");
    let mut peer = Peer::new(domain);
    let strokes = peer.collect::<StrokeEstimate>(&topics::STROKE);
    let angles = peer.publisher::<JointState>(&topics::WING_ANGLE);
    let torques = peer.publisher::<WrenchStamped>(&topics::BODY_TORQUE);
    let args = stand_args();
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let mut est = NodeProc::spawn(EXE, &args, domain, &dir);
    est.wait_log(T, "estimator: reference wing Left");
    play(&angles, &torques, 0, || {
        strokes.all().iter().filter(|s| s.valid).count() >= 20
    });
    let s: Vec<StrokeEstimate> = strokes.all().into_iter().filter(|s| s.valid).collect();
    let e = &s[s.len() - 1];
    assert!(
        (e.frequency_hz - 80.0).abs() < 0.5,
        "frequency {}",
        e.frequency_hz
    );
    assert!(
        (e.left.total_rad - 2.0).abs() < 0.02,
        "left total {}",
        e.left.total_rad
    );
    assert!(
        (e.right.total_rad - 1.6).abs() < 0.02,
        "right total {}",
        e.right.total_rad
    );
    assert!(
        (e.torque_yaw_nm - YAW).abs() < 1e-9,
        "yaw {}",
        e.torque_yaw_nm
    );
    assert!(
        (e.torque_pitch_nm - PITCH).abs() < 1e-9,
        "pitch {}",
        e.torque_pitch_nm
    );
    assert!((e.lift_n - 1e-3).abs() < 1e-9);
    assert_eq!(e.header.frame_id, "body");
    // Consecutive cycles, one period apart on the stand clock.
    for w in s.windows(2) {
        if w[1].cycle == w[0].cycle + 1 {
            let dt = w[1].header.stamp.to_secs_f64() - w[0].header.stamp.to_secs_f64();
            assert!((dt - 1.0 / 80.0).abs() < 1e-3, "period {dt}");
        }
    }
    est.signal("INT");
    assert!(est.wait_exit(T).success(), "{}", est.log());
}

#[test]
fn nan_and_inf_inputs_are_rejected_and_counted_while_it_keeps_estimating() {
    let domain = 42;
    let dir = test_dir("estimator_nan");
    let mut peer = Peer::new(domain);
    let strokes = peer.collect::<StrokeEstimate>(&topics::STROKE);
    let diags = peer.collect::<DiagnosticArray>(&topics::DIAGNOSTICS);
    let angles = peer.publisher::<JointState>(&topics::WING_ANGLE);
    let torques = peer.publisher::<WrenchStamped>(&topics::BODY_TORQUE);
    let args = stand_args();
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let mut est = NodeProc::spawn(EXE, &args, domain, &dir);
    let k = play(&angles, &torques, 0, || strokes.count() >= 5);
    let rejected = |topic: &str| {
        diag_value(&diags.all(), "fly_estimator", &format!("{topic} rejected"))
            .and_then(|v| v.parse::<u64>().ok())
            .unwrap_or(0)
    };
    let mut bad = angle(k);
    bad.position[0] = f64::NAN;
    peer.publish_until(&angles, &bad, T, "NaN angle counted", || {
        rejected("/fly/wing_angle") >= 1
    });
    let mut inf = torque(k / 2);
    inf.wrench.torque.z = f64::INFINITY;
    peer.publish_until(&torques, &inf, T, "inf torque counted", || {
        rejected("/fly/body_torque") >= 1
    });
    est.assert_running();
    let n = strokes.count();
    play(&angles, &torques, k + 1, || strokes.count() >= n + 5);
    assert!(strokes.all()[n..]
        .iter()
        .all(|s| s.frequency_hz.is_finite()));
    est.signal("TERM");
    assert!(est.wait_exit(T).success());
}

#[test]
fn bad_and_unknown_parameters_stop_it_at_start_up() {
    support::assert_private_netns();
    // Cross-check of the core: at 2 kHz the highest frequency is 500 Hz.
    assert_stops_at_start_up(
        EXE,
        &["-p", "frequency_max_hz:=900.0"],
        43,
        T,
        &["frequency_max_hz", "900", "500]"],
    );
    assert_stops_at_start_up(
        EXE,
        &["-p", "reorder_depth:=5000"],
        43,
        T,
        &["reorder_depth", "[0, 1000]"],
    );
    assert_stops_at_start_up(
        EXE,
        &["-p", "reference_wing:=middle"],
        43,
        T,
        &["reference_wing", "middle"],
    );
    assert_rejects_unknown_parameter(
        EXE,
        "fly_estimator:\n  ros__parameters:\n    hysteresis: 0.1\n",
        43,
        T,
        "hysteresis",
    );
}
