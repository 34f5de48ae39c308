//! Pins the `patched/rustdds` change "DDS `ignore_participant`" (patched/README.md, rustdds
//! section 18), what `flystand`'s component container stands on (its nodes talk in process and
//! over DDS only to other processes, docs/composition.md):
//! - two participants of one process that ignore each other never match, while a third one
//!   (another process's, as far as DDS is concerned) matches both and gets every sample;
//! - a participant ignored after its endpoints matched is dropped: the match ends.
//!
//! Unpatched, `DomainParticipant::ignore_participant` does not exist (the test does not build).
//! Run inside a loopback-only namespace:
//! `unshare -n sh -c 'ip link set lo up && cargo test -p fly_node --test ignore_participant'`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

use std::time::Duration;

use fly_msgs::topics;
use fly_node::{
    raw::{self, RawReader, RawWriter},
    testing::assert_private_netns,
};
use futures::StreamExt;
use rustdds::{DomainParticipant, QosPolicies, RTPSEntity, Topic};

const TIMEOUT: Duration = Duration::from_secs(10);

/// The topic table's QoS of `torque_setpoint` (reliable, keep-last 20, volatile).
fn qos() -> QosPolicies {
    (&fly_node::qos::to_profile(&topics::TORQUE_SETPOINT.qos)).into()
}

fn participant(domain: u16) -> DomainParticipant {
    rustdds::DomainParticipantBuilder::new(domain)
        .build()
        .unwrap()
}

fn topic(dp: &DomainParticipant, name: &str) -> Topic {
    let type_name = topics::TORQUE_SETPOINT.type_info().dds_type_name;
    raw::topic(dp, name, type_name, &qos()).unwrap()
}

/// Waits for `cond` (fly_node's condition wait), failing the test after `TIMEOUT`.
fn eventually(what: &str, cond: impl FnMut() -> bool) {
    fly_node::process::wait_until(TIMEOUT, what, cond).unwrap_or_else(|e| panic!("{e}"));
}

fn sample(k: u32) -> Vec<u8> {
    let mut b = vec![0, 1, 0, 0];
    b.extend_from_slice(&k.to_le_bytes());
    b
}

/// Samples `r` holds now (never waits).
fn drain(r: &RawReader) -> usize {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        let s = r.stream();
        futures::pin_mut!(s);
        let mut n = 0;
        while let Ok(Some(Ok(_))) = tokio::time::timeout(Duration::ZERO, s.next()).await {
            n += 1;
        }
        n
    })
}

#[test]
fn participants_that_ignore_each_other_never_match_and_others_match_both() {
    assert_private_netns();
    let (a, b, c) = (participant(43), participant(43), participant(43));
    a.ignore_participant(b.guid().prefix).unwrap();
    b.ignore_participant(a.guid().prefix).unwrap();
    let name = "/ignore_participant/data";
    let w_a = RawWriter::new(&a, &topic(&a, name), &qos()).unwrap();
    let r_b = RawReader::new(&b, &topic(&b, name), &qos()).unwrap();
    let r_c = RawReader::new(&c, &topic(&c, name), &qos()).unwrap();
    // b and c do know each other: b's writer matches c's reader on a second topic, so b's
    // discovery has seen c's endpoints and would have seen a's by the time a's writer matched c.
    let probe = "/ignore_participant/probe";
    let w_b = RawWriter::new(&b, &topic(&b, probe), &qos()).unwrap();
    let _r_c_probe = RawReader::new(&c, &topic(&c, probe), &qos()).unwrap();
    let w_c = RawWriter::new(&c, &topic(&c, name), &qos()).unwrap();
    eventually("a's writer to match c's reader", || {
        w_a.matched_readers() >= 1
    });
    eventually("b's probe writer to match c's reader", || {
        w_b.matched_readers() == 1
    });
    // c's writer matches the readers of b and c; a's writer only c's.
    eventually("c's writer to match b's and c's readers", || {
        w_c.matched_readers() == 2
    });
    for k in 0..20 {
        w_a.write(sample(k)).unwrap();
    }
    assert!(
        w_a.wait_acknowledged(TIMEOUT),
        "c never acknowledged a's samples"
    );
    let mut got_c = 0;
    eventually("c's reader to get a's 20 samples", || {
        got_c += drain(&r_c);
        got_c >= 20
    });
    assert_eq!(
        w_a.matched_readers(),
        1,
        "a's writer matched a reader of b, which a ignores"
    );
    assert_eq!(
        drain(&r_b),
        0,
        "b's reader got samples of a, which b ignores"
    );
}

#[test]
fn a_participant_ignored_after_matching_is_dropped() {
    assert_private_netns();
    let (a, b) = (participant(44), participant(44));
    let name = "/ignore_participant/late";
    let w_a = RawWriter::new(&a, &topic(&a, name), &qos()).unwrap();
    let _r_b = RawReader::new(&b, &topic(&b, name), &qos()).unwrap();
    eventually("a's writer to match b's reader", || {
        w_a.matched_readers() == 1
    });
    a.ignore_participant(b.guid().prefix).unwrap();
    eventually("a's writer to drop b's reader once a ignores b", || {
        w_a.matched_readers() == 0
    });
}
