//! Pins the `patched/rustdds` change "discovery releases the Discovery DB before it notifies the
//! event loop" (patched/README.md, rustdds section 6). The interleaving is forced with wakers
//! that block: rustdds calls them on the participant's event-loop thread. The event loop is
//! stalled at the first match of a new writer whose topic has more local readers than
//! discovery's notification queue to the event loop holds, so discovery, announcing the writer
//! reader by reader, waits on that full queue. Unpatched it waits holding the DB's read lock, and
//! creating any reader or writer (the DB's write lock) waits for the event loop. In a running
//! node the event loop then waits too, for the read lock behind that writer (std's RwLock queues
//! readers behind a waiting writer; a ParticipantUpdated takes it): a deadlock.
//! Run inside a loopback-only namespace:
//! `unshare -n sh -c 'ip link set lo up && cargo test -p fly_node --test discovery_lock'`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod stall;

use std::{
    pin::Pin,
    sync::Arc,
    task::{Context, Waker},
    time::Duration,
};

use fly_node::testing::assert_private_netns;
use futures::Stream;
use rustdds::{DomainParticipant, QosPolicyBuilder, StatusEvented, TopicKind};
use stall::{discovery_waits, Gate, OpenOnDrop};

/// More than the capacity of discovery's notification queue to the event loop (32).
const READERS: usize = 64;

#[test]
fn creating_an_endpoint_never_waits_for_a_stalled_event_loop() {
    assert_private_netns();
    let dp = DomainParticipant::new(91).expect("participant");
    let qos = QosPolicyBuilder::new().build();
    let topic = |name: &str| {
        dp.create_topic(
            name.to_string(),
            "std_msgs::msg::dds_::String_".to_string(),
            &qos,
            TopicKind::NoKey,
        )
        .expect("topic")
    };
    let publisher = dp.create_publisher(&qos).expect("publisher");
    let subscriber = dp.create_subscriber(&qos).expect("subscriber");

    // Stall 1: a reader whose waker stalls the event loop, beside its writer.
    let stall_gate = Arc::new(Gate::default());
    // Stall 2: the status stream of the new writer: the event loop reports its first match
    // while it takes discovery's notifications about the writer.
    let match_gate = Arc::new(Gate::default());
    let _open = OpenOnDrop(vec![Arc::clone(&stall_gate), Arc::clone(&match_gate)]);
    let t = topic("rt/stall");
    let reader = subscriber
        .create_datareader_no_key_cdr::<String>(&t, None)
        .expect("reader");
    let staller = publisher
        .create_datawriter_no_key_cdr::<String>(&t, None)
        .expect("writer");
    let mut stream = Box::pin(reader.async_sample_stream());
    stall::arm_own_reader(&staller, &mut stream, &stall_gate, Duration::from_secs(10));

    // The topic whose new writer discovery announces to the event loop reader by reader.
    let crowded = topic("rt/crowded");
    let _readers: Vec<_> = (0..READERS)
        .map(|_| {
            subscriber
                .create_datareader_no_key_cdr::<String>(&crowded, None)
                .expect("crowded reader")
        })
        .collect();
    // Created before the stall: only the reader's creation is under test.
    let other = topic("rt/other");

    staller.write("stall".to_string(), None).expect("write");
    assert!(
        stall_gate.wait_woken(Duration::from_secs(10)),
        "the event loop never woke the reader"
    );
    // While the event loop is stalled: the new writer, its status stream watched.
    let crowded_writer = publisher
        .create_datawriter_no_key_cdr::<String>(&crowded, None)
        .expect("crowded writer");
    let mut status = Box::pin(crowded_writer.as_async_status_stream());
    let waker = Waker::from(Arc::clone(&match_gate));
    let p = Pin::as_mut(&mut status).poll_next(&mut Context::from_waker(&waker));
    assert!(
        p.is_pending(),
        "a status of the new writer before the event loop had it"
    );
    stall_gate.open();
    assert!(
        match_gate.wait_woken(Duration::from_secs(10)),
        "the new writer never matched a reader"
    );
    // Discovery goes on announcing the writer to the other readers through its queue to the
    // stalled event loop, and waits once the queue is full.
    assert!(
        discovery_waits(Duration::from_secs(10)),
        "discovery never waited on the stalled event loop"
    );

    // Creating an endpoint must not wait for the event loop.
    let outcome = stall::create_reader_within(&subscriber, &other, Duration::from_secs(5));
    match_gate.open();
    if let Err(waited) = outcome {
        panic!(
            "create_datareader still waiting after {waited:?} while the event loop was stalled: \
             discovery holds the Discovery DB while it waits on the event loop"
        );
    }
}
