//! The `fly_torque_sensor` executable over real DDS (run inside `unshare -n`): a peer plays the
//! plant's wing_forces; the sensor publishes body_torque at 1 kHz of stand time in body axes and
//! its status, tares on the topic and the parameter, counts NaN inputs, refuses bad parameters.

use fly_testkit::shell as support;

use std::time::Duration;

use fly_msgs::{
    diagnostic_msgs::DiagnosticArray,
    fly::{TorqueSensorStatus, WingForces},
    geometry_msgs::{Vector3, Wrench, WrenchStamped},
    std_msgs::{Empty, Header},
    topics,
};
use fly_node::Pub;
use support::{
    assert_rejects_unknown_parameter, assert_stops_at_start_up, diag_value, stand_yaml, test_dir,
    NodeProc, Peer,
};

const EXE: &str = env!("CARGO_BIN_EXE_fly_torque_sensor");
const T: Duration = Duration::from_secs(30);

fn stand_args() -> Vec<String> {
    vec![
        "--ros-args".into(),
        "--params-file".into(),
        stand_yaml().display().to_string(),
        // No plant in lockstep here: the test's samples are injected.
        "-p".into(),
        "lockstep_wait_for:=''".into(),
    ]
}

/// wing_forces sample `k` (2 kHz) with a constant body wrench.
fn forces(k: u64, yaw: f64, pitch: f64, lift: f64) -> WingForces {
    WingForces {
        header: Header {
            stamp: fly_msgs::stand_time::stamp(k as f64 * 5e-4),
            frame_id: "body".into(),
        },
        body_wrench: Wrench {
            force: Vector3 {
                x: lift,
                y: 0.0,
                z: 0.0,
            },
            torque: Vector3 {
                x: 0.0,
                y: pitch,
                z: yaw,
            },
        },
        ..Default::default()
    }
}

/// Plays 20 samples (10 ms of stand time) per 10 ms from `from` until `done`; returns the next index.
fn play(
    p: &Pub<WingForces>,
    from: u64,
    wrench: (f64, f64, f64),
    mut done: impl FnMut() -> bool,
) -> u64 {
    let mut k = from;
    let start = std::time::Instant::now();
    while !done() {
        assert!(
            start.elapsed() < T,
            "timed out playing wing_forces from {from} (at {k})"
        );
        for _ in 0..20 {
            let _ = p.publish(forces(k, wrench.0, wrench.1, wrench.2));
            k += 1;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    k
}

#[test]
fn wing_forces_become_body_torque_in_body_axes_and_a_tare_zeroes_it() {
    let domain = 31;
    let dir = test_dir("sensor_outputs");
    let mut peer = Peer::new(domain);
    let torque = peer.collect::<WrenchStamped>(&topics::BODY_TORQUE);
    let status = peer.collect::<TorqueSensorStatus>(&topics::TORQUE_SENSOR_STATUS);
    let inputs = peer.publisher::<WingForces>(&topics::WING_FORCES);
    let tare = peer.publisher::<Empty>(&topics::TORQUE_SENSOR_TARE);
    let args = stand_args();
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let mut sensor = NodeProc::spawn(EXE, &args, domain, &dir);
    sensor.wait_log(T, "torque sensor at 1000 Hz");
    let w = (2e-6, -1e-6, 1.2e-3);
    let k = play(&inputs, 0, w, || torque.count() >= 300);
    let m = torque.all();
    // 1 kHz on the stand clock.
    for p in m.windows(2) {
        assert_eq!(
            p[1].header.stamp.to_nanos() - p[0].header.stamp.to_nanos(),
            1_000_000
        );
    }
    let last = &m[m.len() - 1];
    assert_eq!(last.header.frame_id, "body");
    // Noise 10 nN m, resolution 4.5 nN m: within 0.1 uN m of the input.
    assert!(
        (last.wrench.torque.z - w.0).abs() < 1e-7,
        "yaw {}",
        last.wrench.torque.z
    );
    assert!(
        (last.wrench.torque.y - w.1).abs() < 1e-7,
        "pitch {}",
        last.wrench.torque.y
    );
    assert!(
        (last.wrench.force.x - w.2).abs() < 1e-5,
        "lift {}",
        last.wrench.force.x
    );
    status.wait_for(T, "status with samples counted", |s| {
        s.last().is_some_and(|x| x.samples_published > 100)
    });

    // Tare by topic: the offsets go into the status and the readings go to zero.
    // (Publishers and subscriptions matched long ago: one reliable message is enough.)
    tare.publish(Empty::default()).expect("publish tare");
    let k = play(&inputs, k, w, || {
        status.last().is_some_and(|s| s.tare_count >= 1)
    });
    let s = status.last().expect("status");
    assert!(
        (s.tare_yaw_nm - w.0).abs() < 1e-7,
        "tare yaw {}",
        s.tare_yaw_nm
    );
    torque.clear();
    play(&inputs, k, w, || torque.count() >= 50);
    let z = torque.last().expect("reading").wrench.torque.z;
    assert!(z.abs() < 1e-7, "yaw after tare {z}");
    sensor.signal("INT");
    assert!(sensor.wait_exit(T).success(), "{}", sensor.log());
}

#[test]
fn nan_and_inf_inputs_are_rejected_and_counted_while_it_keeps_measuring() {
    let domain = 32;
    let dir = test_dir("sensor_nan");
    let mut peer = Peer::new(domain);
    let torque = peer.collect::<WrenchStamped>(&topics::BODY_TORQUE);
    let diags = peer.collect::<DiagnosticArray>(&topics::DIAGNOSTICS);
    let inputs = peer.publisher::<WingForces>(&topics::WING_FORCES);
    let args = stand_args();
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let mut sensor = NodeProc::spawn(EXE, &args, domain, &dir);
    let k = play(&inputs, 0, (1e-6, 0.0, 1e-3), || torque.count() >= 20);
    let rejected = || {
        diag_value(
            &diags.all(),
            "fly_torque_sensor",
            "/fly/wing_forces rejected",
        )
        .and_then(|v| v.parse::<u64>().ok())
        .unwrap_or(0)
    };
    peer.publish_until(
        &inputs,
        &forces(k, f64::NAN, 0.0, 0.0),
        T,
        "NaN counted",
        || rejected() >= 1,
    );
    peer.publish_until(
        &inputs,
        &forces(k, 0.0, f64::NEG_INFINITY, 0.0),
        T,
        "inf counted",
        || rejected() >= 2,
    );
    sensor.assert_running();
    let n = torque.count();
    play(&inputs, k, (1e-6, 0.0, 1e-3), || torque.count() >= n + 20);
    assert!(torque.all().iter().all(|m| m.wrench.torque.z.is_finite()));
    sensor.signal("TERM");
    assert!(sensor.wait_exit(T).success());
}

#[test]
fn bad_and_unknown_parameters_stop_it_at_start_up() {
    support::assert_private_netns();
    assert_stops_at_start_up(
        EXE,
        &["-p", "damping_ratio:=0.0"],
        33,
        T,
        &["damping_ratio", "[0.05, 10]"],
    );
    // Cross-check of the core: the resolution cannot exceed the range.
    assert_stops_at_start_up(
        EXE,
        &["-p", "torque_resolution_nm:=0.001"],
        33,
        T,
        &["torque_resolution_nm", "0.00013"],
    );
    assert_rejects_unknown_parameter(
        EXE,
        "fly_torque_sensor:\n  ros__parameters:\n    sample_rate: 10.0\n",
        33,
        T,
        "sample_rate",
    );
}
