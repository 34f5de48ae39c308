//! Interop with an independent DDS implementation: Eclipse Cyclone DDS through its Python binding
//! (`tests/python/cyclone_peer.py`, venv from `scripts/python-env`, created on first use).
//! Run inside a loopback-only namespace:
//! `unshare -n sh -c 'ip link set lo up && cargo test -p fly_node --offline --test cyclone_interop'`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

use std::{
    process::{Child, Command, Stdio},
    time::{Duration, Instant},
};

use fly_msgs::{
    builtin_interfaces::Time,
    fly::{StrokeEstimate, WingStroke},
    geometry_msgs::{Vector3, Vector3Stamped, Wrench, WrenchStamped},
    sensor_msgs::JointState,
    std_msgs::Header,
    topics,
};
use fly_node::{
    testing::{assert_private_netns, wing_angles},
    FlyNode, NodeBuilder,
};
use serde_json::Value;

mod peers;
use peers::{python, repo};

const TIMEOUT: Duration = Duration::from_secs(40);

fn peer(py: &str, args: &[&str]) -> Child {
    Command::new(py)
        .arg(repo().join("tests/python/cyclone_peer.py"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start cyclone_peer.py")
}

/// Wait for a peer and parse the JSON on its last stdout line.
fn result(child: Child) -> Value {
    let out = child.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let last = text.lines().last().unwrap_or_default();
    serde_json::from_str(last).unwrap_or_else(|e| panic!("peer printed {text:?}: {e}"))
}

fn node(name: &str) -> FlyNode {
    NodeBuilder::new(name)
        .args(Vec::<String>::new())
        .build()
        .expect("node starts")
}

fn header(k: u32) -> Header {
    Header {
        stamp: Time {
            sec: 1000 + k as i32,
            nanosec: 7 * k,
        },
        frame_id: "body".into(),
    }
}

/// The k-th message of each stream: every field derived from k, so any sample can be checked.
fn joint_state(k: u32) -> JointState {
    let x = k as f64 * 1e-3;
    wing_angles(
        header(k).stamp,
        [x, -x, 0.5 + x, -0.5 - x],
        [100.0 * x, -100.0 * x, 1.0, -1.0],
    )
}

fn wrench(k: u32) -> WrenchStamped {
    let x = k as f64;
    WrenchStamped {
        header: header(k),
        wrench: Wrench {
            force: Vector3 {
                x: 1e-3 * x,
                y: 0.0,
                z: -2e-4,
            },
            torque: Vector3 {
                x: 0.0,
                y: -1e-6 * x,
                z: 2.5e-7 * x,
            },
        },
    }
}

fn stroke(k: u32) -> StrokeEstimate {
    let x = k as f64;
    let wing = |s: f64| WingStroke {
        max_rad: 0.9 * s,
        min_rad: -0.8 * s,
        mean_rad: 0.05 * s,
        total_rad: 1.7 * s,
        phase_rad: 0.25 * x,
    };
    StrokeEstimate {
        header: header(k),
        cycle: 1_000_000_000_000 + k as u64,
        cycle_start: Time {
            sec: 1000 + k as i32,
            nanosec: 1,
        },
        frequency_hz: 120.0 + x,
        left: wing(1.0),
        right: wing(1.1),
        lift_n: 1.3e-3,
        torque_yaw_nm: 2.0e-7 * x,
        torque_pitch_nm: -1.0e-7 * x,
        samples_used: 16 + k,
        samples_missing: k % 3,
        valid: k.is_multiple_of(2),
        commands_before_start: 3 * k as u64,
        last_command_stamp: Time {
            sec: 1_700_000_000 + k as i32,
            nanosec: 999_999_999 - k,
        },
    }
}

fn f(v: &Value, path: &str) -> f64 {
    v.pointer(path)
        .and_then(Value::as_f64)
        .unwrap_or_else(|| panic!("{path} missing in {v}"))
}

/// Equal trees; floats within 2 ulp (serde_json's default float parser is not exactly rounded;
/// Python prints the shortest round-trip repr).
fn same(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => match (x.as_f64(), y.as_f64()) {
            (Some(x), Some(y)) => x == y || (x - y).abs() <= 4.5e-16 * x.abs().max(y.abs()),
            _ => x == y,
        },
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(a, b)| same(a, b))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| same(v, w)))
        }
        _ => a == b,
    }
}

fn k_of(sample: &Value) -> u32 {
    (f(sample, "/header/stamp/sec") as i64 - 1000) as u32
}

#[test]
fn cyclone_receives_joint_state_wrench_and_a_fly_msgs_type() {
    assert_private_netns();
    let py = python();
    let rt = tokio::runtime::Runtime::new().unwrap();
    let _guard = rt.enter();
    let mut n = node("cyclone_src");
    let angles = n.publisher::<JointState>(&topics::WING_ANGLE).unwrap();
    let torques = n.publisher::<WrenchStamped>(&topics::BODY_TORQUE).unwrap();
    let strokes = n.publisher::<StrokeEstimate>(&topics::STROKE).unwrap();
    let recv = |topic: &str, ty: &str| {
        peer(
            &py,
            &[
                "recv",
                "--topic",
                topic,
                "--type",
                ty,
                "--count",
                "5",
                "--timeout",
                "30",
            ],
        )
    };
    let mut peers = vec![
        recv("rt/fly/wing_angle", "JointState"),
        recv("rt/fly/body_torque", "WrenchStamped"),
        recv("rt/fly/stroke", "StrokeEstimate"),
    ];
    let t0 = Instant::now();
    let mut k = 0u32;
    let mut done = vec![];
    while !peers.is_empty() {
        assert!(t0.elapsed() < TIMEOUT, "peers did not finish");
        k += 1;
        angles.publish(joint_state(k)).unwrap();
        torques.publish(wrench(k)).unwrap();
        strokes.publish(stroke(k)).unwrap();
        std::thread::sleep(Duration::from_millis(20));
        let mut i = 0;
        while i < peers.len() {
            if peers[i].try_wait().unwrap().is_some() {
                done.push(result(peers.remove(i)));
            } else {
                i += 1;
            }
        }
    }
    for r in &done {
        assert_eq!(r["received"], 5, "{r}");
        for s in r["samples"].as_array().unwrap() {
            let k = k_of(s);
            let expected = match r["type"].as_str().unwrap() {
                "JointState" => serde_json::to_value(joint_state(k)).unwrap(),
                "WrenchStamped" => serde_json::to_value(wrench(k)).unwrap(),
                "StrokeEstimate" => serde_json::to_value(stroke(k)).unwrap(),
                other => panic!("unexpected type {other}"),
            };
            assert!(
                same(s, &expected),
                "{} sample {k} decoded differently by Cyclone:\n{s}\nsent:\n{expected}",
                r["type"]
            );
        }
    }
    assert_eq!(done.len(), 3);
}

#[test]
fn fly_node_receives_a_vector3_stamped_from_cyclone() {
    assert_private_netns();
    let py = python();
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let mut n = node("cyclone_sink");
        let sub = n
            .subscription::<Vector3Stamped>(&topics::TORQUE_SETPOINT)
            .unwrap();
        let value = r#"{"header": {"stamp": {"sec": 42, "nanosec": 9}, "frame_id": "body"},
                        "vector": {"x": 0.0, "y": -2e-6, "z": 1e-6}}"#;
        let child = peer(
            &py,
            &[
                "send",
                "--topic",
                "rt/fly/torque_setpoint",
                "--type",
                "Vector3Stamped",
                "--value",
                value,
                "--count",
                "20",
                "--rate",
                "20",
                "--timeout",
                "30",
            ],
        );
        let (msg, _) = tokio::time::timeout(TIMEOUT, sub.recv())
            .await
            .expect("no setpoint from Cyclone")
            .unwrap();
        assert_eq!(msg.header.stamp.sec, 42);
        assert_eq!(msg.header.stamp.nanosec, 9);
        assert_eq!(msg.header.frame_id, "body");
        assert_eq!(
            (msg.vector.x, msg.vector.y, msg.vector.z),
            (0.0, -2e-6, 1e-6)
        );
        let r = tokio::task::spawn_blocking(move || result(child))
            .await
            .unwrap();
        assert!(r["matched_readers"].as_u64().unwrap() >= 1, "{r}");
        assert_eq!(sub.stats().rejected(), 0);
    });
}
