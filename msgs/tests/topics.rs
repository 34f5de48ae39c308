//! The topic table: consistency with the registry and the README copy, lookup, rosbag2 QoS text.

use fly_msgs::geometry_msgs::WrenchStamped;
use fly_msgs::sensor_msgs::JointState;
use fly_msgs::topics::{self, Durability, History, Qos, Rate, Reliability};

#[test]
fn every_topic_type_is_registered_and_names_are_unique() {
    let mut names = std::collections::HashSet::new();
    for t in topics::all() {
        assert!(
            fly_msgs::lookup(t.type_name).is_some(),
            "{}: {}",
            t.name,
            t.type_name
        );
        assert!(names.insert(t.resolve("/fly")), "duplicate {}", t.name);
        assert!(
            !t.publishers.is_empty() && !t.subscribers.is_empty(),
            "{}",
            t.name
        );
        assert_ne!(
            t.qos.history,
            History::KeepAll,
            "{}: keep-all can block",
            t.name
        );
    }
    assert_eq!(names.len(), 20);
}

#[test]
fn names_resolve_in_the_namespace() {
    assert_eq!(topics::WING_ANGLE.resolve("/fly"), "/fly/wing_angle");
    assert_eq!(topics::WING_ANGLE.resolve("/fly2/"), "/fly2/wing_angle");
    assert_eq!(topics::WING_ANGLE.resolve("/"), "/wing_angle");
    assert_eq!(topics::CLOCK.resolve("/fly2"), "/clock");
    assert_eq!(topics::WING_ANGLE.dds_name("/fly"), "rt/fly/wing_angle");
    assert_eq!(
        topics::DRIVE_COMMAND.dds_name("/fly"),
        "rt/fly/drive/command"
    );
    assert!(topics::WING_ANGLE.carries::<JointState>());
    assert!(topics::BODY_TORQUE.carries::<WrenchStamped>());
    assert!(!topics::WING_ANGLE.carries::<WrenchStamped>());
}

#[test]
fn lookup_accepts_table_and_resolved_names_and_lists_valid_ones() {
    assert_eq!(
        topics::lookup("wing_angle", "/fly"),
        Some(&topics::WING_ANGLE)
    );
    assert_eq!(
        topics::lookup("/fly/wing_angle", "/fly"),
        Some(&topics::WING_ANGLE)
    );
    assert_eq!(
        topics::lookup("/fly2/stroke", "/fly2"),
        Some(&topics::STROKE)
    );
    assert_eq!(topics::lookup("/clock", "/fly"), Some(&topics::CLOCK));
    assert_eq!(topics::lookup("/fly/wing_angle", "/other"), None);
    let e = topics::lookup_or_err("/fly/wings", "/fly")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("/fly/wings") && e.contains("/fly/wing_angle") && e.contains("/rosout"),
        "{e}"
    );
}

#[test]
fn qos_follows_the_design() {
    // The lockstep's data links: reliable transient-local keep-last, so a reader matched after
    // the first samples (a secured stand matches endpoints seconds after start, a restarted
    // node) gets them; `ros2 topic echo` (reliable, volatile) still matches.
    for t in [
        &topics::WING_ANGLE,
        &topics::WING_FORCES,
        &topics::BODY_TORQUE,
    ] {
        assert_eq!(t.qos.reliability, Reliability::Reliable);
        assert_eq!(t.qos.durability, Durability::TransientLocal);
    }
    // The drive holds block 0 until its readers match; a restarted plant resumes at the drive's
    // present block.
    assert_eq!(topics::DRIVE_SAMPLES.qos.durability, Durability::Volatile);
    // The lockstep nodes' other outputs the recorder holds the stand for: transient-local too;
    // a live reader (tool, view) reads all of these volatile.
    for t in topics::LATE_MATCH_LINKS {
        assert_eq!(t.qos.durability, Durability::TransientLocal, "{}", t.name);
        assert_eq!(
            t.live_reader_qos(),
            Qos {
                durability: Durability::Volatile,
                reliability: Reliability::BestEffort,
                ..t.qos
            },
            "{}",
            t.name
        );
    }
    for t in [
        &topics::STROKE,
        &topics::TF_STATIC,
        &topics::ROBOT_DESCRIPTION,
    ] {
        assert_eq!(
            t.live_reader_qos(),
            t.qos,
            "{}: history for late joiners",
            t.name
        );
    }
    // Commands never replay to a restarted drive or controller: the drive subscribes volatile,
    // the operator's setpoints are volatile.
    assert_eq!(
        topics::DRIVE_COMMAND_DRIVE_QOS.durability,
        Durability::Volatile
    );
    assert_eq!(
        topics::DRIVE_COMMAND_DRIVE_QOS.depth(),
        topics::DRIVE_COMMAND.qos.depth()
    );
    for t in [
        &topics::ACTUATOR_SETPOINT,
        &topics::TORQUE_SETPOINT,
        &topics::TORQUE_SENSOR_TARE,
    ] {
        assert_eq!(t.qos.durability, Durability::Volatile, "{}", t.name);
    }
    // A restarted controller gets the strokes it must answer; a joining node every node's
    // last progress (docs/stand-time.md).
    for t in [&topics::STROKE, &topics::STAND_PROGRESS] {
        assert_eq!(t.qos.reliability, Reliability::Reliable);
        assert_eq!(t.qos.durability, Durability::TransientLocal);
    }
    assert_eq!(topics::DRIVE_SAMPLES.qos.depth(), 200);
    assert_eq!(topics::CLOCK.qos.reliability, Reliability::BestEffort);
    assert_eq!(topics::CLOCK.qos.depth(), 1);
    assert_eq!(topics::ROSOUT.qos.durability, Durability::TransientLocal);
    assert_eq!(topics::ROSOUT.qos.depth(), 1000);
    assert_eq!(
        topics::EXPERIMENT_EVENT.qos.durability,
        Durability::TransientLocal
    );
    assert_eq!(topics::WING_ANGLE.rate, Rate::Hz(2000.0));
    assert_eq!(topics::STROKE.rate.nominal_hz(), None);
}

#[test]
fn offered_qos_yaml_is_rosbag2_jazzy_text() {
    let expected = "\
- history: keep_last
  depth: 200
  reliability: reliable
  durability: transient_local
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 9223372036
    nsec: 854775807
  liveliness: automatic
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false";
    assert_eq!(
        topics::offered_qos_profiles_yaml(&[topics::WING_ANGLE.qos]),
        expected
    );

    let rosout = topics::offered_qos_profiles_yaml(&[Qos::rosout().as_discovered()]);
    assert!(rosout.starts_with("- history: unknown\n  depth: 0\n  reliability: reliable\n  durability: transient_local\n"), "{rosout}");
    assert!(
        rosout.contains("  lifespan:\n    sec: 10\n    nsec: 0\n"),
        "{rosout}"
    );
    let clock = topics::offered_qos_profiles_yaml(&[Qos::clock(), Qos::clock()]);
    assert_eq!(
        clock
            .matches("- history: keep_last\n  depth: 1\n  reliability: best_effort\n")
            .count(),
        2
    );
    assert!(!clock.ends_with('\n'));
    assert_eq!(topics::offered_qos_profiles_yaml(&[]), "[]");
}

#[test]
fn offered_qos_yaml_parses_as_yaml_with_the_same_values() {
    let text = topics::offered_qos_profiles_yaml(&[topics::EXPERIMENT_EVENT.qos]);
    let v: serde_norway::Value = serde_norway::from_str(&text).unwrap();
    let item = &v[0];
    assert_eq!(item["depth"].as_u64(), Some(100));
    assert_eq!(item["durability"].as_str(), Some("transient_local"));
    assert_eq!(item["deadline"]["nsec"].as_u64(), Some(854_775_807));
    assert_eq!(
        item["avoid_ros_namespace_conventions"].as_bool(),
        Some(false)
    );
}

#[test]
fn markdown_table_has_a_row_per_topic() {
    let t = topics::markdown_table();
    assert_eq!(t.lines().count(), 2 + 20);
    assert!(t.contains("| `/fly/wing_angle` | `sensor_msgs/msg/JointState` | reliable, transient-local, keep-last 200 | 2 kHz | fly_plant |"), "{t}");
    assert!(
        t.contains("| `/clock` | `rosgraph_msgs/msg/Clock` | best-effort, volatile, keep-last 1 |"),
        "{t}"
    );
}

/// The README table (between the topic-table markers) must be `markdown_table()`:
/// regenerate with `cargo run -p fly_msgs --example print_topic_table`.
#[test]
fn readme_topic_table_matches_the_code() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../README.md");
    let readme = std::fs::read_to_string(&path).unwrap();
    let begin = "<!-- topic-table:begin -->\n";
    let end = "<!-- topic-table:end -->";
    let (Some(b), Some(e)) = (readme.find(begin), readme.find(end)) else {
        panic!(
            "{} has no `<!-- topic-table:begin -->` / `<!-- topic-table:end -->` lines; paste \
             the output of `cargo run -p fly_msgs --example print_topic_table`",
            path.display()
        );
    };
    assert_eq!(
        &readme[b + begin.len()..e],
        topics::markdown_table(),
        "README topic table drifted from fly_msgs::topics; regenerate with \
         `cargo run -p fly_msgs --example print_topic_table`"
    );
}
