//! Dynamic codec against the generated static types: byte-identical round trips for every
//! registered type, echo text, CSV, paths, `ros2 topic pub` YAML input.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

use std::process::Command;

use fly_msgs::builtin_interfaces::Time;
use fly_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use fly_msgs::dynamic::{self, DynamicError, EchoOptions, Value};
use fly_msgs::geometry_msgs::{Vector3, Vector3Stamped, WrenchStamped};
use fly_msgs::sensor_msgs::JointState;
use fly_msgs::std_msgs::Header;
use fly_msgs::{decode, encode, for_each_message_type, RosMessage};

mod common;
use common::{filled, Rng};

fn round_trip<T: RosMessage>(seed: u64) {
    let info = T::info();
    // Default: static bytes == dynamic bytes of the dynamic default.
    let static_default = encode(&T::default()).unwrap();
    let dyn_default = dynamic::default_value(T::TYPE_NAME).unwrap();
    assert_eq!(
        dynamic::encode(T::TYPE_NAME, &dyn_default).unwrap(),
        static_default,
        "{}",
        T::TYPE_NAME
    );
    assert_eq!(
        dynamic::decode(T::TYPE_NAME, &static_default).unwrap(),
        dyn_default
    );
    // Filled: dynamic encode -> static decode -> static encode gives the same bytes.
    let mut rng = Rng(seed);
    for _ in 0..5 {
        let v = filled(info.spec(), &mut rng);
        let bytes = dynamic::encode(T::TYPE_NAME, &v).unwrap();
        let msg: T = decode(&bytes).unwrap_or_else(|e| panic!("{}: {e}", T::TYPE_NAME));
        assert_eq!(encode(&msg).unwrap(), bytes, "{}", T::TYPE_NAME);
        assert_eq!(
            dynamic::decode(T::TYPE_NAME, &bytes).unwrap(),
            v,
            "{}",
            T::TYPE_NAME
        );
    }
}

#[test]
fn every_registered_type_round_trips_byte_identically() {
    let mut seed = 0x9E37_79B9_7F4A_7C15u64;
    let mut count = 0;
    macro_rules! check {
        ($t:ty) => {
            seed = seed.wrapping_add(0x1234_5678_9ABC);
            round_trip::<$t>(seed);
            count += 1;
        };
    }
    for_each_message_type!(check);
    assert_eq!(count, fly_msgs::registry().len());
}

fn joint_state() -> JointState {
    JointState {
        header: Header {
            stamp: Time {
                sec: 12,
                nanosec: 500,
            },
            frame_id: String::new(),
        },
        name: vec!["left_stroke".into(), "right_stroke".into()],
        position: vec![0.5, -1e-6],
        velocity: vec![120.25, 3.0],
        effort: vec![],
    }
}

#[test]
fn echo_text_matches_ros2_topic_echo() {
    let v = dynamic::decode(JointState::TYPE_NAME, &encode(&joint_state()).unwrap()).unwrap();
    let expected = "\
header:
  stamp:
    sec: 12
    nanosec: 500
  frame_id: ''
name:
- left_stroke
- right_stroke
position:
- 0.5
- -1.0e-06
velocity:
- 120.25
- 3.0
effort: []
---
";
    assert_eq!(dynamic::echo_text(&v, &EchoOptions::default()), expected);

    let d = DiagnosticArray {
        header: Header::default(),
        status: vec![DiagnosticStatus {
            level: DiagnosticStatus::WARN,
            name: "fly_plant: rates".into(),
            message: "rejected 3".into(),
            hardware_id: "".into(),
            values: vec![
                KeyValue {
                    key: "rejected".into(),
                    value: "3".into(),
                },
                KeyValue {
                    key: "mode".into(),
                    value: "yes".into(),
                },
            ],
        }],
    };
    let v = dynamic::decode(DiagnosticArray::TYPE_NAME, &encode(&d).unwrap()).unwrap();
    let expected = "\
header:
  stamp:
    sec: 0
    nanosec: 0
  frame_id: ''
status:
- level: \"\\x01\"
  name: 'fly_plant: rates'
  message: rejected 3
  hardware_id: ''
  values:
  - key: rejected
    value: '3'
  - key: mode
    value: 'yes'
";
    assert_eq!(v.to_echo_yaml(&EchoOptions::default()), expected);

    let empty = dynamic::decode("std_msgs/msg/Empty", &[0, 1, 0, 0, 0]).unwrap();
    assert_eq!(
        dynamic::echo_text(&empty, &EchoOptions::default()),
        "{}\n---\n"
    );
}

#[test]
fn echo_truncates_long_arrays_like_ros2() {
    let v = Value::Message(vec![(
        "x".into(),
        Value::Array((0..5).map(|i| Value::Float(i as f64)).collect()),
    )]);
    let short = EchoOptions {
        truncate_length: Some(2),
    };
    assert_eq!(v.to_echo_yaml(&short), "x:\n- 0.0\n- 1.0\n- '...'\n");
    assert_eq!(
        v.to_echo_yaml(&EchoOptions {
            truncate_length: None
        })
        .lines()
        .count(),
        6
    );
}

#[test]
fn float_text_is_python_repr_checked_by_python() {
    let xs = [
        0.0,
        -0.0,
        1.0,
        0.5,
        0.1,
        1e-6,
        1.5e-5,
        0.0001,
        123.456,
        1e15,
        1e16,
        1.2345678901234568e17,
        -2.5e-300,
        6.02214076e23,
        3.0000000000000004,
        1e22,
        65504.0,
        1.1e-7 * 3.0,
    ];
    let args: Vec<String> = xs.iter().map(|x| format!("{x:e}")).collect();
    let out = Command::new("python3")
        .arg("-c")
        .arg("import sys; print('\\n'.join(repr(float(a)) for a in sys.argv[1:]))")
        .args(&args)
        .output()
        .expect("python3");
    assert!(out.status.success());
    let theirs: Vec<String> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    let ours: Vec<String> = xs.iter().map(|x| dynamic::python_float_repr(*x)).collect();
    assert_eq!(ours, theirs);
    assert_eq!(dynamic::yaml_float(1e-6), "1.0e-06");
    assert_eq!(dynamic::yaml_float(1.5e-6), "1.5e-06");
    assert_eq!(dynamic::yaml_float(f64::NAN), ".nan");
    assert_eq!(dynamic::yaml_float(f64::NEG_INFINITY), "-.inf");
}

#[test]
fn select_fields_by_path() {
    let bytes = encode(&joint_state()).unwrap();
    let v = dynamic::decode(JointState::TYPE_NAME, &bytes).unwrap();
    assert_eq!(v.select("header.stamp.sec").unwrap(), &Value::Int(12));
    assert_eq!(v.select("position[1]").unwrap(), &Value::Float(-1e-6));
    assert_eq!(
        v.select("name[0]").unwrap(),
        &Value::String("left_stroke".into())
    );
    assert_eq!(
        v.select("header.stamp")
            .unwrap()
            .to_echo_yaml(&EchoOptions::default()),
        "sec: 12\nnanosec: 500\n"
    );
    let e = v.select("position[7]").unwrap_err().to_string();
    assert!(e.contains("index 7") && e.contains("2 elements"), "{e}");
    let e = v.select("header.stmp").unwrap_err().to_string();
    assert!(e.contains("stmp") && e.contains("stamp, frame_id"), "{e}");
    assert!(matches!(
        v.select("position[x]"),
        Err(DynamicError::BadPath { .. })
    ));
    assert!(matches!(
        v.select("name.x"),
        Err(DynamicError::BadPath { .. })
    ));
}

#[test]
fn csv_columns_are_field_paths() {
    let v = dynamic::decode(JointState::TYPE_NAME, &encode(&joint_state()).unwrap()).unwrap();
    assert_eq!(
        dynamic::csv_header(&v),
        "header.stamp.sec,header.stamp.nanosec,header.frame_id,name[0],name[1],position[0],position[1],velocity[0],velocity[1]"
    );
    assert_eq!(
        dynamic::csv_row(&v),
        "12,500,,left_stroke,right_stroke,0.5,-1e-06,120.25,3.0"
    );
    let kv = Value::Message(vec![("key".into(), Value::String("a,\"b\"".into()))]);
    assert_eq!(dynamic::csv_row(&kv), "\"a,\"\"b\"\"\"");
}

#[test]
fn pub_yaml_sets_named_fields_and_zeroes_the_rest() {
    let now = Time { sec: 0, nanosec: 0 };
    let v = dynamic::from_yaml(
        Vector3Stamped::TYPE_NAME,
        "{vector: {z: 1.0e-6}}",
        now.clone(),
    )
    .unwrap();
    let msg: Vector3Stamped =
        decode(&dynamic::encode(Vector3Stamped::TYPE_NAME, &v).unwrap()).unwrap();
    assert_eq!(
        msg,
        Vector3Stamped {
            vector: Vector3 {
                x: 0.0,
                y: 0.0,
                z: 1e-6
            },
            ..Default::default()
        }
    );
    // Integers are accepted for floats; header auto takes `now`.
    let now = Time { sec: 7, nanosec: 9 };
    let v = dynamic::from_yaml(
        WrenchStamped::TYPE_NAME,
        "{header: auto, wrench: {torque: {y: 2, z: -3.5e-7}}}",
        now.clone(),
    )
    .unwrap();
    let w: WrenchStamped = decode(&dynamic::encode(WrenchStamped::TYPE_NAME, &v).unwrap()).unwrap();
    assert_eq!(w.header.stamp, now);
    assert_eq!(w.wrench.torque.y, 2.0);
    assert_eq!(w.wrench.torque.z, -3.5e-7);
    // Block YAML, sequences, `now` for a Time field.
    let text = "header:\n  stamp: now\n  frame_id: body\nname: [a, b]\nposition: [1, 2.5]\n";
    let v = dynamic::from_yaml(JointState::TYPE_NAME, text, now.clone()).unwrap();
    let j: JointState = decode(&dynamic::encode(JointState::TYPE_NAME, &v).unwrap()).unwrap();
    assert_eq!(j.header.stamp, now);
    assert_eq!(j.header.frame_id, "body");
    assert_eq!(j.name, vec!["a", "b"]);
    assert_eq!(j.position, vec![1.0, 2.5]);
    // Empty text: all zero.
    let v = dynamic::from_yaml("fly_msgs/msg/DriveCommand", "", now).unwrap();
    assert_eq!(
        v,
        dynamic::default_value("fly_msgs/msg/DriveCommand").unwrap()
    );
}

#[test]
fn pub_yaml_errors_name_the_field() {
    let now = Time::default();
    let e =
        dynamic::from_yaml(Vector3Stamped::TYPE_NAME, "{vector: {w: 1}}", now.clone()).unwrap_err();
    assert_eq!(
        e,
        DynamicError::UnknownField {
            type_name: "geometry_msgs/msg/Vector3".into(),
            field: "vector.w".into(),
            valid: "x, y, z".into(),
        }
    );
    let e =
        dynamic::from_yaml("fly_msgs/msg/DriveCommand", "{fields: 256}", now.clone()).unwrap_err();
    assert!(
        matches!(&e, DynamicError::OutOfRange { field, ty: "uint8", .. } if field == "fields"),
        "{e}"
    );
    assert!(e.to_string().contains("[0, 255]"), "{e}");
    let e = dynamic::from_yaml(
        Vector3Stamped::TYPE_NAME,
        "{vector: {x: fast}}",
        now.clone(),
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("vector.x") && e.to_string().contains("float64"),
        "{e}"
    );
    let e = dynamic::from_yaml(JointState::TYPE_NAME, "{name: 3}", now.clone()).unwrap_err();
    assert!(e.to_string().contains("`name` expects a list"), "{e}");
    assert!(matches!(
        dynamic::from_yaml(JointState::TYPE_NAME, "{name: [", now.clone()),
        Err(DynamicError::Yaml(_))
    ));
    let e = dynamic::from_yaml("nope/msg/Nope", "", now)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("nope/msg/Nope") && e.contains("sensor_msgs/msg/JointState"),
        "{e}"
    );
}

#[test]
fn bad_payloads_name_type_and_field() {
    let bytes = encode(&joint_state()).unwrap();
    let e = dynamic::decode(JointState::TYPE_NAME, &bytes[..30]).unwrap_err();
    match e {
        DynamicError::Truncated {
            ref type_name,
            ref field,
            ..
        } => {
            assert_eq!(type_name, "sensor_msgs/msg/JointState");
            assert_eq!(field, "name[0]");
        }
        other => panic!("{other:?}"),
    }
    // A huge sequence count is rejected without allocating.
    let mut b = encode(&JointState::default()).unwrap();
    // Body: stamp 8 bytes, frame_id 4 + 1, padding to 16, then the `name` count.
    b[4 + 16..4 + 20].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(matches!(
        dynamic::decode(JointState::TYPE_NAME, &b),
        Err(DynamicError::Truncated { field, .. }) if field == "name"
    ));
    // Bool byte 2 (`valid`: the one byte where false and true encode apart).
    let mut b = encode(&fly_msgs::fly::StrokeEstimate::default()).unwrap();
    let t = encode(&fly_msgs::fly::StrokeEstimate {
        valid: true,
        ..Default::default()
    })
    .unwrap();
    let at = (0..b.len()).find(|&i| b[i] != t[i]).expect("valid's byte");
    b[at] = 2;
    assert!(matches!(
        dynamic::decode("fly_msgs/msg/StrokeEstimate", &b),
        Err(DynamicError::BadBool { byte: 2, .. })
    ));
    // Trailing bytes.
    let mut b = encode(&Time::default()).unwrap();
    b.extend_from_slice(&[0; 8]);
    assert!(matches!(
        dynamic::decode("builtin_interfaces/msg/Time", &b),
        Err(DynamicError::Trailing { extra: 8, .. })
    ));
    // A dynamic value of the wrong shape is refused on encode.
    let e = dynamic::encode(
        "builtin_interfaces/msg/Time",
        &Value::Message(vec![
            ("sec".into(), Value::Int(1)),
            ("nanosec".into(), Value::Int(-1)),
        ]),
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("nanosec") && e.to_string().contains("uint32"),
        "{e}"
    );
}
