//! A node re-announces its `stand/progress` once a second of wall time even when it has not
//! moved (`fly_node::lockstep::Link::republish`): a node publishes on a change only, so one
//! lost transient-local progress that is never repaired held its readers for good (seen under
//! heavy load: fly_drive waited 60 s for fly_plant's first progress). fly_plant alone waits for a
//! drive that never comes, so its progress never changes; a probe must still see it again and
//! again, unchanged. Run inside a private network namespace:
//! `unshare -n sh -c 'ip link set lo up && cargo test --test stand_progress_keepalive'`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod harness;

use std::time::Duration;

use fly_msgs::fly::StandProgress;
use fly_msgs::topics;
use harness::{stand_set, Stand};

#[test]
fn an_idle_node_re_announces_its_unchanged_progress() {
    let mut stand = Stand::new("progress_keepalive");
    let progress = stand_set::probe::<StandProgress>(&stand, &topics::STAND_PROGRESS);
    stand_set::spawn_node(&mut stand, "fly_plant", "fly_plant", &[]);
    let from_plant = |m: &[(std::time::Instant, StandProgress)]| {
        m.iter()
            .filter(|(_, p)| p.node == "fly_plant")
            .map(|(_, p)| p.clone())
            .collect::<Vec<_>>()
    };
    progress
        .wait_for(
            Duration::from_secs(20),
            "fly_plant's progress 3 times",
            |m| from_plant(m).len() >= 3,
        )
        .unwrap();
    stand.assert_all_running();
    let seen = progress.with(from_plant);
    assert!(
        seen.windows(2).all(|w| w[0] == w[1]),
        "an idle plant's progress changed: {seen:?}"
    );
}
