//! Two stands on one network under different `ROS_DOMAIN_ID`s never cross-talk (issue #18,
//! item 3): two whole node sets (`flystand launch`, same namespace and parameter file, the
//! second stand's drive and controller at 60 Hz instead of 80 Hz) on two domains each fly; every stroke a
//! reader sees on one domain is its own stand's (its frequency), and each domain's graph holds
//! exactly one writer of every stand output and of `/clock`.
//! Run inside a private network namespace:
//! `unshare -n sh -c 'ip link set lo up && cargo test --test stands_apart'`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod harness;

use std::time::Duration;

use fly_msgs::fly::StrokeEstimate;
use fly_msgs::topics;
use harness::graph::Graph;
use harness::stand_set;
use harness::{wait_until, Stand};

#[test]
fn two_stands_on_two_domains_each_see_only_themselves() {
    let mut one = Stand::new("stands_apart_one");
    let mut two = Stand::new("stands_apart_two");
    assert_ne!(one.domain_id, two.domain_id);
    stand_set::launch(&mut one, &[]);
    stand_set::launch(
        &mut two,
        &[
            "-p",
            "fly_drive:power_frequency_hz:=60.0",
            "-p",
            "fly_controller:map_frequency_hz:=60.0",
        ],
    );
    // Readers from the start: every stroke either stand publishes on its domain is seen.
    let strokes: Vec<_> = [&one, &two]
        .iter()
        .map(|s| stand_set::probe::<StrokeEstimate>(s, &topics::STROKE))
        .collect();
    for ((stand, probe), hz) in [&one, &two].iter().zip(&strokes).zip([80.0, 60.0]) {
        probe
            .wait_for(Duration::from_secs(90), "20 valid strokes", |m| {
                m.iter().filter(|(_, s)| s.valid).count() >= 20
            })
            .unwrap_or_else(|e| panic!("{e}: {}", stand.logs()));
        probe.with(|m| {
            for (_, s) in m.iter().filter(|(_, s)| s.valid) {
                assert!(
                    (s.frequency_hz - hz).abs() < 1.0,
                    "domain {}: a stroke at {} Hz, not this stand's {hz} Hz",
                    stand.domain_id,
                    s.frequency_hz
                );
            }
        });
    }
    let outputs = [
        &topics::DRIVE_SAMPLES,
        &topics::WING_ANGLE,
        &topics::BODY_TORQUE,
        &topics::STROKE,
        &topics::DRIVE_COMMAND,
    ];
    for stand in [&one, &two] {
        let graph = Graph::new(stand.domain_id);
        let mut names: Vec<String> = outputs.iter().map(|t| stand_set::name(t)).collect();
        names.push(topics::CLOCK.name.to_string());
        // Discovery of the graph's own participant settles first; then every count is one.
        wait_until(
            Duration::from_secs(30),
            "each stand output discovered",
            || names.iter().all(|n| graph.writers(n) >= 1),
        )
        .unwrap_or_else(|e| panic!("{e} on domain {}", stand.domain_id));
        for n in &names {
            assert_eq!(
                graph.writers(n),
                1,
                "domain {}: {n} has writers of another stand",
                stand.domain_id
            );
        }
    }
    one.assert_all_running();
    two.assert_all_running();
}
