//! Pins `patched/rustdds` section 18: a transient-local writer gives its history to a reader
//! that asks for transient-local, and none to a volatile one (the stand's lockstep links are
//! transient-local; `flystand topic hz` reads them volatile and counted a burst of the writer's
//! last 200 samples as rate). Run inside a loopback-only namespace:
//! `unshare -n sh -c 'ip link set lo up && cargo test -p fly_node --test durability'`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

use std::time::{Duration, Instant};

use fly_msgs::topics;
use fly_node::{
    raw::{self, RawReader, RawWriter},
    testing::assert_private_netns,
};
use futures::StreamExt;
use rustdds::QosPolicies;

const TIMEOUT: Duration = Duration::from_secs(5);

fn qos(q: &fly_msgs::topics::Qos) -> QosPolicies {
    (&fly_node::qos::to_profile(q)).into()
}

fn eventually(what: &str, mut cond: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !cond() {
        assert!(t0.elapsed() < TIMEOUT, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Samples `r` receives within `within`, stopping at `n`.
async fn received(r: &RawReader, n: usize, within: Duration) -> usize {
    let mut got = 0;
    let s = r.stream();
    futures::pin_mut!(s);
    let _ = tokio::time::timeout(within, async {
        while got < n {
            match s.next().await {
                Some(Ok(_)) => got += 1,
                _ => break,
            }
        }
    })
    .await;
    got
}

#[test]
fn a_transient_local_writers_history_goes_to_transient_local_readers_only() {
    assert_private_netns();
    let writer_qos = topics::WING_ANGLE.qos; // transient-local, keep-last 200
    let volatile = topics::WING_ANGLE.live_reader_qos();
    let a = rustdds::DomainParticipantBuilder::new(61).build().unwrap();
    // Two participants for the readers: rustdds keeps one sample cache per topic and
    // participant, so a volatile reader beside a transient-local one would see its history.
    let b = rustdds::DomainParticipantBuilder::new(61).build().unwrap();
    let c = rustdds::DomainParticipantBuilder::new(61).build().unwrap();
    let type_name = topics::WING_ANGLE.type_info().dds_type_name;
    let ta = raw::topic(&a, "/durability/t", type_name, &qos(&writer_qos)).unwrap();
    let w = RawWriter::new(&a, &ta, &qos(&writer_qos)).unwrap();
    let history = 5;
    for k in 0..history {
        w.write(vec![0, 1, 0, 0, k as u8, 0, 0, 0]).unwrap();
    }
    let tb = raw::topic(&b, "/durability/t", type_name, &qos(&writer_qos)).unwrap();
    let tc = raw::topic(&c, "/durability/t", type_name, &qos(&volatile)).unwrap();
    let r_latched = RawReader::new(&b, &tb, &qos(&writer_qos)).unwrap();
    let r_volatile = RawReader::new(&c, &tc, &qos(&volatile)).unwrap();
    eventually("the writer to match both readers", || {
        w.matched_readers() == 2
    });
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let (latched, vol) = rt.block_on(async {
        // The latched reader gets the history; in that time the volatile one would have too.
        let latched = received(&r_latched, history, TIMEOUT).await;
        let vol = received(&r_volatile, history, Duration::from_millis(300)).await;
        (latched, vol)
    });
    assert_eq!(latched, history, "the transient-local reader's history");
    assert_eq!(
        vol, 0,
        "a volatile reader was given {vol} samples written before it matched"
    );
}
