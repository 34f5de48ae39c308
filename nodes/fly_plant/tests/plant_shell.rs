//! The `fly_plant` executable over real DDS (run inside `unshare -n`): a peer plays a drive's
//! sample stream; the plant publishes wing_angle and wing_forces on stand time, counts a gap,
//! rejects NaN blocks, resumes after a restart, and refuses bad or unknown parameters.

use fly_testkit::shell as support;

use std::time::Duration;

use fly_msgs::{
    diagnostic_msgs::DiagnosticArray,
    fly::{ActuatorSamples, WingForces},
    sensor_msgs::JointState,
    topics,
};
use fly_node::Pub;
use support::{
    assert_rejects_unknown_parameter, assert_stops_at_start_up, diag_value, stand_yaml, test_dir,
    NodeProc, Peer,
};

const EXE: &str = env!("CARGO_BIN_EXE_fly_plant");
const T: Duration = Duration::from_secs(30);
const FS: f64 = 10_000.0;

fn stand_args() -> Vec<String> {
    vec![
        "--ros-args".into(),
        "--params-file".into(),
        stand_yaml().display().to_string(),
        // No drive in lockstep here: the test's blocks are injected.
        "-p".into(),
        "lockstep_wait_for:=''".into(),
    ]
}

/// Block `k` of an 80 Hz, 300 um drive with delta2 = -delta3 = 50 um.
fn block(k: u64) -> ActuatorSamples {
    let first = k * 100;
    let d1 = (0..100)
        .map(|i| 300e-6 * (std::f64::consts::TAU * 80.0 * (first + i) as f64 / FS).sin())
        .collect();
    ActuatorSamples {
        header: fly_msgs::std_msgs::Header {
            stamp: fly_msgs::stand_time::of_sample(first, FS),
            frame_id: String::new(),
        },
        sample_rate_hz: FS,
        first_index: first,
        commands_received: 0,
        last_command_stamp: Default::default(),
        delta1_m: d1,
        delta2_m: vec![50e-6; 100],
        delta3_m: vec![-50e-6; 100],
        ..Default::default()
    }
}

/// Plays blocks `from..` in real time (one 10 ms block per 10 ms) until `done`.
fn play(
    p: &Pub<ActuatorSamples>,
    from: u64,
    skip: Option<u64>,
    mut done: impl FnMut() -> bool,
) -> u64 {
    let mut k = from;
    let start = std::time::Instant::now();
    while !done() {
        assert!(
            start.elapsed() < T,
            "timed out playing blocks from {from} (at {k})"
        );
        if Some(k) != skip {
            let _ = p.publish(block(k));
        }
        k += 1;
        std::thread::sleep(Duration::from_millis(10));
    }
    k
}

#[test]
fn a_sample_stream_becomes_wing_angles_and_forces_and_a_gap_is_counted() {
    let domain = 21;
    let dir = test_dir("plant_outputs");
    let mut peer = Peer::new(domain);
    let angles = peer.collect::<JointState>(&topics::WING_ANGLE);
    let forces = peer.collect::<WingForces>(&topics::WING_FORCES);
    let diags = peer.collect::<DiagnosticArray>(&topics::DIAGNOSTICS);
    let samples = peer.publisher::<ActuatorSamples>(&topics::DRIVE_SAMPLES);
    let args = stand_args();
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let mut plant = NodeProc::spawn(EXE, &args, domain, &dir);
    plant.wait_log(T, "plant: model preset paper");
    // Until the plant has matched, blocks may be lost: the plant starts on the first it gets.
    let k = play(&samples, 0, None, || angles.count() >= 400);
    let a = angles.all();
    let js = &a[a.len() - 1];
    assert_eq!(
        js.name,
        [
            "left_stroke",
            "right_stroke",
            "left_rotation",
            "right_rotation"
        ]
    );
    assert_eq!(
        (js.position.len(), js.velocity.len(), js.effort.len()),
        (4, 4, 0)
    );
    assert_eq!(js.header.frame_id, "body");
    // 2 kHz on the stand clock: consecutive stamps 0.5 ms apart.
    for w in a.windows(2) {
        let dt = w[1].header.stamp.to_nanos() - w[0].header.stamp.to_nanos();
        assert_eq!(dt, 500_000, "wing_angle stamps 0.5 ms apart");
    }
    // The wings flap: the left stroke spans tens of degrees over the last 20 ms.
    let late: Vec<f64> = a[a.len() - 40..].iter().map(|j| j.position[0]).collect();
    let span = late.iter().cloned().fold(f64::MIN, f64::max)
        - late.iter().cloned().fold(f64::MAX, f64::min);
    assert!(
        span.to_degrees() > 30.0,
        "left stroke span {} deg",
        span.to_degrees()
    );
    forces.wait_for(T, "wing_forces like wing_angle", |f| f.len() >= 400);
    let f = forces.all();
    assert!(f.iter().all(|w| w.header.frame_id == "body"));
    assert!(f.iter().any(|w| w.body_wrench.force.x > 0.0), "some lift");

    // A lost block: held through, counted, the stream goes on.
    let n = angles.count();
    play(&samples, k, Some(k + 2), || angles.count() >= n + 200);
    let gaps = || diag_value(&diags.all(), "fly_plant", "gaps");
    diags.wait_for(T, "one gap counted", |_| gaps().as_deref() == Some("1"));
    assert_eq!(
        diag_value(&diags.all(), "fly_plant", "samples_missing").as_deref(),
        Some("100")
    );
    plant.wait_log(T, "drive samples lost");
    let a = angles.all();
    for w in a[n..].windows(2) {
        assert_eq!(
            w[1].header.stamp.to_nanos() - w[0].header.stamp.to_nanos(),
            500_000
        );
    }
    plant.signal("INT");
    assert!(plant.wait_exit(T).success(), "{}", plant.log());
}

#[test]
fn nan_blocks_are_rejected_and_counted_and_a_restarted_plant_resumes_from_the_stream() {
    let domain = 22;
    let dir = test_dir("plant_nan");
    let mut peer = Peer::new(domain);
    let angles = peer.collect::<JointState>(&topics::WING_ANGLE);
    let diags = peer.collect::<DiagnosticArray>(&topics::DIAGNOSTICS);
    let samples = peer.publisher::<ActuatorSamples>(&topics::DRIVE_SAMPLES);
    let args = stand_args();
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let mut plant = NodeProc::spawn(EXE, &args, domain, &dir);
    let k = play(&samples, 0, None, || angles.count() >= 100);
    let mut bad = block(k);
    bad.delta2_m[7] = f64::NAN;
    let mut inf = block(k);
    inf.delta1_m[0] = f64::INFINITY;
    let rejected = || {
        diag_value(&diags.all(), "fly_plant", "/fly/drive/samples rejected")
            .and_then(|v| v.parse::<u64>().ok())
            .unwrap_or(0)
    };
    peer.publish_until(&samples, &bad, T, "NaN block counted", || rejected() >= 1);
    peer.publish_until(&samples, &inf, T, "inf block counted", || rejected() >= 2);
    plant.assert_running();
    let n = angles.count();
    let k = play(&samples, k, None, || angles.count() >= n + 100);

    // Kill it; a new plant resumes from the stream where it is, on its stand time.
    plant.signal("KILL");
    plant.wait_exit(T);
    angles.clear();
    let mut plant2 = NodeProc::spawn(EXE, &args, domain, &dir);
    plant2.wait_log(T, "plant: model preset paper");
    play(&samples, k + 50, None, || angles.count() >= 100);
    let first = angles.all()[0].header.stamp.to_nanos();
    assert!(
        first >= ((k + 50) * 100) as i64 * 100_000,
        "resumed at the stream's time, got {first} ns"
    );
    plant2.signal("TERM");
    assert!(plant2.wait_exit(T).success());
}

#[test]
fn bad_and_unknown_parameters_stop_it_at_start_up() {
    support::assert_private_netns();
    assert_stops_at_start_up(
        EXE,
        &["-p", "publish_rate_hz:=0.0"],
        23,
        T,
        &["publish_rate_hz", "[1, 100000] Hz"],
    );
    // The model's own check: L1 must be > 0.
    assert_stops_at_start_up(
        EXE,
        &["-p", "model.l1_m:=0.0"],
        23,
        T,
        &["l1_m", "(0, 0.01]"],
    );
    assert_stops_at_start_up(
        EXE,
        &["-p", "model_preset:=nope"],
        23,
        T,
        &["model_preset", "paper"],
    );
    assert_rejects_unknown_parameter(
        EXE,
        "fly_plant:\n  ros__parameters:\n    model:\n      l9_m: 0.001\n",
        23,
        T,
        "model.l9_m",
    );
}
