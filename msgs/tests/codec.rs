//! Generated types: CDR round trips, a known byte layout, registry and definition texts.

use fly_msgs::builtin_interfaces::Time;
use fly_msgs::fly::{DriveCommand, StrokeEstimate, WingForces};
use fly_msgs::geometry_msgs::{Vector3, Vector3Stamped};
use fly_msgs::sensor_msgs::JointState;
use fly_msgs::std_msgs::{Empty, Header};
use fly_msgs::{decode, encode, lookup, registry, CodecError, RosMessage};

fn header(sec: i32, nanosec: u32, frame: &str) -> Header {
    Header {
        stamp: Time { sec, nanosec },
        frame_id: frame.to_string(),
    }
}

#[test]
fn vector3_stamped_has_the_ros2_byte_layout() {
    let msg = Vector3Stamped {
        header: header(1, 2, "body"),
        vector: Vector3 {
            x: 1.0,
            y: 2.0,
            z: 3.0,
        },
    };
    let bytes = encode(&msg).unwrap();
    let mut expected = vec![0x00, 0x01, 0x00, 0x00]; // CDR_LE encapsulation
    expected.extend_from_slice(&1i32.to_le_bytes());
    expected.extend_from_slice(&2u32.to_le_bytes());
    expected.extend_from_slice(&5u32.to_le_bytes()); // length incl. NUL
    expected.extend_from_slice(b"body\0");
    expected.extend_from_slice(&[0; 7]); // align the f64 to 8 (body offset 17 -> 24)
    for v in [1.0f64, 2.0, 3.0] {
        expected.extend_from_slice(&v.to_le_bytes());
    }
    assert_eq!(bytes, expected);
    assert_eq!(decode::<Vector3Stamped>(&bytes).unwrap(), msg);
}

#[test]
fn joint_state_sequences_round_trip_and_layout() {
    let msg = JointState {
        header: header(3, 4, ""),
        name: vec!["left_stroke".into(), "right_stroke".into()],
        position: vec![0.5, -0.5],
        velocity: vec![1.0, 2.0],
        effort: vec![],
    };
    let bytes = encode(&msg).unwrap();
    // header: 4 + 4 + (4 + 1) -> 13, pad to 16; name count at 16.
    assert_eq!(&bytes[4 + 16..4 + 20], &2u32.to_le_bytes());
    assert_eq!(&bytes[4 + 20..4 + 24], &12u32.to_le_bytes());
    assert_eq!(&bytes[4 + 24..4 + 36], b"left_stroke\0");
    assert_eq!(decode::<JointState>(&bytes).unwrap(), msg);
}

#[test]
fn big_endian_payloads_decode() {
    let mut body = vec![0x00, 0x00, 0x00, 0x00];
    body.extend_from_slice(&7i32.to_be_bytes());
    body.extend_from_slice(&9u32.to_be_bytes());
    assert_eq!(decode::<Time>(&body).unwrap(), Time { sec: 7, nanosec: 9 });
}

#[test]
fn bad_payloads_are_errors_naming_the_problem() {
    assert_eq!(
        decode::<Time>(&[0, 1]),
        Err(CodecError::TooShort { len: 2 })
    );
    assert!(matches!(
        decode::<Time>(&[0, 3, 0, 0, 0, 0, 0, 0]),
        Err(CodecError::Encapsulation { kind: 3 })
    ));
    // Truncated body.
    assert!(matches!(
        decode::<Time>(&[0, 1, 0, 0, 1, 0]),
        Err(CodecError::Body { .. })
    ));
    // Too many trailing bytes.
    let mut b = encode(&Time { sec: 1, nanosec: 2 }).unwrap();
    b.extend_from_slice(&[0; 4]);
    assert!(matches!(
        decode::<Time>(&b),
        Err(CodecError::Trailing { extra: 4, .. })
    ));
    // Up to 3 bytes of padding are fine.
    b.truncate(b.len() - 1);
    assert!(decode::<Time>(&b).is_ok());
}

#[test]
fn nested_custom_types_round_trip() {
    let mut w = WingForces {
        header: header(5, 6, "body"),
        ..Default::default()
    };
    w.left.force_n.x = 1e-3;
    w.right.center_of_pressure_m.y = -0.01;
    w.body_wrench.torque.z = 2e-6;
    assert_eq!(decode::<WingForces>(&encode(&w).unwrap()).unwrap(), w);

    let mut s = StrokeEstimate {
        cycle: 42,
        valid: true,
        ..Default::default()
    };
    s.cycle_start = Time::from_secs_f64(1.25);
    s.left.max_rad = 1.0;
    assert_eq!(decode::<StrokeEstimate>(&encode(&s).unwrap()).unwrap(), s);
}

#[test]
fn empty_message_is_one_byte_on_the_wire() {
    let bytes = encode(&Empty::default()).unwrap();
    assert_eq!(bytes, vec![0, 1, 0, 0, 0]);
}

#[test]
fn constants_are_associated_consts() {
    assert_eq!(DriveCommand::SET_ALL, 31);
    assert_eq!(
        DriveCommand::SET_FREQUENCY
            | DriveCommand::SET_AMPLITUDE
            | DriveCommand::SET_OFFSET
            | DriveCommand::SET_DELTA2
            | DriveCommand::SET_DELTA3,
        DriveCommand::SET_ALL
    );
    assert_eq!(fly_msgs::rcl_interfaces::Log::FATAL, 50);
    assert_eq!(fly_msgs::diagnostic_msgs::DiagnosticStatus::STALE, 3);
}

#[test]
fn names_follow_ros2_conventions() {
    assert_eq!(JointState::TYPE_NAME, "sensor_msgs/msg/JointState");
    assert_eq!(
        JointState::dds_type_name(),
        "sensor_msgs::msg::dds_::JointState_"
    );
    assert_eq!(JointState::PACKAGE, "sensor_msgs");
    assert_eq!(JointState::NAME, "JointState");
    assert_eq!(
        DriveCommand::dds_type_name(),
        "fly_msgs::msg::dds_::DriveCommand_"
    );
    let h = JointState::type_hash();
    assert!(h.starts_with("RIHS01_") && h.len() == 71, "{h}");
    assert_eq!(JointState::info().user_data(), format!("typehash={h};"));
}

#[test]
fn registry_lists_every_type_and_looks_up_both_spellings() {
    let names: Vec<&str> = registry().iter().map(|t| t.type_name).collect();
    let mut sorted = names.clone();
    sorted.sort();
    assert_eq!(names, sorted);
    for expected in [
        "builtin_interfaces/msg/Duration",
        "builtin_interfaces/msg/Time",
        "diagnostic_msgs/msg/DiagnosticArray",
        "fly_msgs/msg/ActuatorSamples",
        "fly_msgs/msg/DriveCommand",
        "geometry_msgs/msg/WrenchStamped",
        "rcl_interfaces/msg/Log",
        "rosgraph_msgs/msg/Clock",
        "sensor_msgs/msg/JointState",
        "std_msgs/msg/Empty",
    ] {
        assert!(names.contains(&expected), "{expected} missing");
    }
    assert_eq!(
        lookup("sensor_msgs/JointState").map(|t| t.type_name),
        Some("sensor_msgs/msg/JointState")
    );
    assert!(lookup("sensor_msgs/msg/Nope").is_none());
    let err = fly_msgs::lookup_or_err("nope/Nope")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("nope/Nope") && err.contains("fly_msgs/msg/DriveCommand"),
        "{err}"
    );
}

#[test]
fn definition_text_is_rosbag2_concatenation() {
    let sep = "=".repeat(80);
    let expected = format!(
        "{}\n{sep}\nMSG: geometry_msgs/Vector3\n{}\n{sep}\nMSG: std_msgs/Header\n{}\n{sep}\nMSG: builtin_interfaces/Time\n{}",
        Vector3Stamped::info().msg_text,
        Vector3::info().msg_text,
        Header::info().msg_text,
        Time::info().msg_text,
    );
    assert_eq!(Vector3Stamped::definition(), expected);
    // Each dependency once, even when reached twice (WingForces -> WingForce -> Vector3, Wrench -> Vector3).
    let d = WingForces::definition();
    assert_eq!(d.matches("MSG: geometry_msgs/Vector3\n").count(), 1);
    assert_eq!(d.matches("MSG: fly_msgs/WingForce\n").count(), 1);
    assert!(d.starts_with(WingForces::info().msg_text));
    assert_eq!(Time::definition(), Time::info().msg_text);
}

#[test]
fn time_helpers_handle_negative_and_fractional_seconds() {
    assert_eq!(
        Time::from_nanos(-1),
        Time {
            sec: -1,
            nanosec: 999_999_999
        }
    );
    assert_eq!(
        Time::from_secs_f64(1.7),
        Time {
            sec: 1,
            nanosec: 700_000_000
        }
    );
    assert_eq!(
        Time {
            sec: -2,
            nanosec: 300_000_000
        }
        .to_nanos(),
        -1_700_000_000
    );
}
