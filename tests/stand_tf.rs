//! tf and the robot description (issue #19 item 3): the whole set runs with fly_recorder on
//! every topic; the bag holds `/robot_description` (the URDF, byte for byte), `/tf_static`
//! (stand -> body) and `/tf`, whose wing joint angles, recovered from the quaternions by the
//! `rosbags` reader (tests/python/check_tf.py), are the angles of `/fly/wing_angle` at the same
//! stamps, at `tf_rate_hz` (500 Hz) of stand time, logged at their stamps.
//!
//! Run inside a private network namespace (scripts/test does):
//! `unshare -n sh -c 'ip link set lo up && cargo test --test stand_tf'`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod harness;

use std::time::Duration;

use fly_msgs::fly::StrokeEstimate;
use fly_msgs::topics;
use harness::stand_set::{self, listed_counts, NODES};
use harness::{repo_root, wait_until, Stand};

#[test]
fn a_recorded_bag_holds_transforms_that_match_the_wing_angles() {
    let mut stand = Stand::new("stand_tf");
    let bag = stand.dir.path().join("bag");
    stand_set::spawn_recorder(&mut stand, &bag, &[]);
    let strokes = stand_set::probe::<StrokeEstimate>(&stand, &topics::STROKE);
    stand_set::spawn_set(&mut stand, &|_| Vec::new());
    strokes
        .wait_for(Duration::from_secs(60), "5 valid strokes", |m| {
            m.iter().filter(|(_, s)| s.valid).count() >= 5
        })
        .unwrap();
    drop(strokes);
    wait_until(
        Duration::from_secs(60),
        "200 /tf messages in the bag",
        || listed_counts(&bag).get("/tf").copied().unwrap_or(0) >= 200,
    )
    .unwrap_or_else(|e| panic!("{e}; bag lists {:?}", listed_counts(&bag)));
    stand.assert_all_running();
    for n in NODES.iter().rev() {
        let p = stand.proc(n);
        p.signal(libc::SIGTERM);
        let st = p.wait_exit(Duration::from_secs(15)).unwrap();
        assert!(st.success(), "{n} exited with {st}");
    }
    let rec = stand.proc("fly_recorder");
    rec.signal(libc::SIGINT);
    assert!(rec.wait_exit(Duration::from_secs(30)).unwrap().success());

    let urdf = repo_root().join("config/urdf/fly.urdf");
    let v = harness::python_json("check_tf.py", &[&bag, &urdf]);
    assert!(v["tf_messages"].as_u64().unwrap() >= 200, "{v}");
    assert_eq!(
        v["transforms"], v["matched"],
        "every transform has its wing angle: {v}"
    );
    assert!(v["max_error_rad"].as_f64().unwrap() < 1e-9, "{v}");
    assert_eq!(
        v["frames"],
        serde_json::json!([
            ["body", "left_wing_stroke"],
            ["body", "right_wing_stroke"],
            ["left_wing_stroke", "left_wing"],
            ["right_wing_stroke", "right_wing"]
        ]),
        "{v}"
    );
    assert_eq!(v["static"], serde_json::json!([["stand", "body"]]), "{v}");
    assert_eq!(v["description_equals_urdf"], true, "{v}");
    assert_eq!(v["log_time_is_stamp"], true, "{v}");
    // 500 Hz of stand time: consecutive /tf stamps 2 ms apart.
    assert_eq!(v["stamp_steps_ns"], serde_json::json!([2_000_000]), "{v}");
}
