//! Validation of received messages: NaN/inf named by field path, parallel array lengths.

use fly_msgs::fly::{ActuatorSamples, DriveCommand, StrokeEstimate, WingForces};
use fly_msgs::geometry_msgs::{Vector3Stamped, WrenchStamped};
use fly_msgs::sensor_msgs::JointState;
use fly_msgs::{Invalid, Validate};

fn not_finite(r: Result<(), Invalid>) -> (String, f64) {
    match r {
        Err(Invalid::NotFinite { field, value }) => (field, value),
        other => panic!("expected NotFinite, got {other:?}"),
    }
}

#[test]
fn defaults_are_valid() {
    assert_eq!(DriveCommand::default().validate(), Ok(()));
    assert_eq!(ActuatorSamples::default().validate(), Ok(()));
    assert_eq!(Vector3Stamped::default().validate(), Ok(()));
    assert_eq!(WingForces::default().validate(), Ok(()));
    assert_eq!(JointState::default().validate(), Ok(()));
    assert_eq!(WrenchStamped::default().validate(), Ok(()));
    assert_eq!(StrokeEstimate::default().validate(), Ok(()));
}

#[test]
fn nan_and_inf_are_rejected_with_the_field_path() {
    let c = DriveCommand {
        delta3_m: f64::NAN,
        ..Default::default()
    };
    let (f, v) = not_finite(c.validate());
    assert_eq!(f, "delta3_m");
    assert!(v.is_nan());

    let mut w = WingForces::default();
    w.right.center_of_pressure_m.y = f64::NEG_INFINITY;
    assert_eq!(
        not_finite(w.validate()),
        (
            "right.center_of_pressure_m.y".to_string(),
            f64::NEG_INFINITY
        )
    );

    let mut t = WrenchStamped::default();
    t.wrench.torque.z = f64::INFINITY;
    assert_eq!(not_finite(t.validate()).0, "wrench.torque.z");

    let mut s = Vector3Stamped::default();
    s.vector.y = f64::NAN;
    let err = s.validate().unwrap_err().to_string();
    assert!(err.contains("vector.y") && err.contains("NaN"), "{err}");

    let mut e = StrokeEstimate::default();
    e.left.phase_rad = f64::NAN;
    assert_eq!(not_finite(e.validate()).0, "left.phase_rad");
}

#[test]
fn array_elements_are_named_by_index() {
    let a = ActuatorSamples {
        delta1_m: vec![0.0, 1.0, 2.0],
        delta2_m: vec![0.0, f64::NAN, 0.0],
        delta3_m: vec![0.0; 3],
        ..Default::default()
    };
    assert_eq!(not_finite(a.validate()).0, "delta2_m[1]");

    let j = JointState {
        name: vec!["left_stroke".into(), "right_stroke".into()],
        position: vec![0.1, f64::INFINITY],
        ..Default::default()
    };
    assert_eq!(not_finite(j.validate()).0, "position[1]");
}

#[test]
fn parallel_arrays_must_match() {
    let a = ActuatorSamples {
        delta1_m: vec![0.0; 100],
        delta2_m: vec![0.0; 100],
        delta3_m: vec![0.0; 99],
        ..Default::default()
    };
    assert_eq!(
        a.validate(),
        Err(Invalid::Length {
            field: "delta3_m".into(),
            len: 99,
            expected: 100,
            reference: "delta1_m".into(),
            empty: "",
        })
    );
    let mut j = JointState {
        name: vec!["a".into(), "b".into()],
        position: vec![0.0, 0.0],
        velocity: vec![],
        ..Default::default()
    };
    assert_eq!(j.validate(), Ok(()));
    j.velocity = vec![1.0];
    let err = j.validate().unwrap_err().to_string();
    assert!(
        err.contains("velocity") && err.contains("1 elements") && err.contains("2"),
        "{err}"
    );
}

#[test]
fn applied_commands_must_pair_up_and_fall_inside_the_block() {
    use fly_msgs::builtin_interfaces::Time;
    let mut a = ActuatorSamples {
        delta1_m: vec![0.0; 100],
        delta2_m: vec![0.0; 100],
        delta3_m: vec![0.0; 100],
        applied_command_stamps: vec![Time::from_nanos(1), Time::from_nanos(2)],
        applied_at: vec![0, 99],
        ..Default::default()
    };
    assert_eq!(a.validate(), Ok(()));
    a.applied_at = vec![0];
    assert_eq!(
        a.validate(),
        Err(Invalid::Length {
            field: "applied_at".into(),
            len: 1,
            expected: 2,
            reference: "applied_command_stamps".into(),
            empty: "",
        })
    );
    a.applied_at = vec![3, 100];
    assert_eq!(
        a.validate(),
        Err(Invalid::Index {
            field: "applied_at[1]".into(),
            value: 100,
            limit: 100,
            reference: "delta1_m".into(),
        })
    );
    let err = a.validate().unwrap_err().to_string();
    assert!(
        err.contains("applied_at[1]") && err.contains("less than 100"),
        "{err}"
    );
}
