//! Pins the `patched/rustdds` security changes (patched/README.md, rustdds sections 13 to 17 and
//! 19) with participants secured by a keystore of the stand's governance
//! (`config/security/governance.xml`: `torque_setpoint` metadata and data ENCRYPT):
//! - 14: every sample arrives whatever its length; unpatched, a payload whose length is not a
//!   multiple of 4 failed to decrypt (the DATA submessage's padding was taken for the footer);
//! - 13: two readers of one topic in one participant (a ROS 2 node's two `/clock` readers) both
//!   get every sample; unpatched the second reader's crypto handle failed to register and the
//!   pair had none.
//! - 15: a reader of the writer's own secured participant gets its encrypted samples (`flystand
//!   view` plots the setpoints it publishes); unpatched its endpoints had no keys of each other
//!   ("Could not find EndpointSecurityAttributes") and nothing could be decoded;
//! - 17: topics and readers created at once from two threads of one secured participant (a
//!   node's main task and ros2-client's spinner) do not deadlock; unpatched the reader took
//!   the plugins' lock, then the participant's, and `create_topic` the other way round;
//! - 16: a reader of a protected topic that goes away is disposed on the secure SEDP writer
//!   only: the peer sees it go and logs no plain dispose of a protected topic.
//! - 19: discovery starting to authenticate a new participant while its notification queue to
//!   the stalled event loop is full waits without holding the Discovery DB: creating a reader
//!   returns; unpatched discovery waited holding the DB's write lock (in a node the event loop
//!   then waited for the DB to update a participant: the participant's DDS stopped for good).
//!
//! Run inside a loopback-only namespace:
//! `unshare -n sh -c 'ip link set lo up && cargo test -p fly_node --test secure_delivery'`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod stall;

use std::path::Path;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll, Waker};
use std::time::{Duration, Instant};

use fly_msgs::topics;
use fly_node::{
    raw::{self, RawReader, RawWriter},
    security::{keystore::Keystore, policy::Policy},
    testing::assert_private_netns,
};
use futures::{Stream, StreamExt};
use rustdds::{
    DomainParticipant, QosPolicies, QosPolicyBuilder, RTPSEntity, StatusEvented, TopicKind,
};
use stall::{Gate, OpenOnDrop};

/// Authentication (PKI-DH handshake) and then matching.
const TIMEOUT: Duration = Duration::from_secs(20);

fn qos() -> QosPolicies {
    (&fly_node::qos::to_profile(&topics::TORQUE_SETPOINT.qos)).into()
}

/// A keystore of the stand's governance on `domain` with enclaves `/t/a` and `/t/b` (every
/// topic allowed: this pins the crypto, not the policy).
/// Also `rt/plain/*`: discovery unprotected (announced on the plain SEDP writer), nothing else.
fn keystore(dir: &Path, domain: u16) -> Keystore {
    let gov = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/security/governance.xml"),
    )
    .unwrap();
    let plain_rule = "<topic_rule><topic_expression>rt/plain/*</topic_expression>\
        <enable_discovery_protection>false</enable_discovery_protection>\
        <enable_liveliness_protection>false</enable_liveliness_protection>\
        <enable_read_access_control>false</enable_read_access_control>\
        <enable_write_access_control>false</enable_write_access_control>\
        <metadata_protection_kind>NONE</metadata_protection_kind>\
        <data_protection_kind>NONE</data_protection_kind></topic_rule>";
    let gov = gov.replacen(
        "<topic_access_rules>",
        &format!("<topic_access_rules>{plain_rule}"),
        1,
    );
    let ks = Keystore::at(dir.join("keystore"));
    ks.create(&gov, domain).unwrap();
    for e in ["/t/a", "/t/b"] {
        ks.create_enclave(e, domain, Some(&Policy::allow_all(e)))
            .unwrap();
    }
    ks
}

fn participant(ks: &Keystore, enclave: &str, domain: u16) -> DomainParticipant {
    rustdds::DomainParticipantBuilder::new(domain)
        .builtin_security(
            rustdds::DomainParticipantSecurityConfigFiles::with_ros_default_names(
                ks.enclave_dir(enclave),
                String::new(),
            ),
        )
        .build()
        .unwrap()
}

fn eventually(what: &str, mut cond: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !cond() {
        assert!(
            t0.elapsed() < TIMEOUT,
            "timed out after {TIMEOUT:?} waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Sample `k`: a CDR header, `k`, and `k % 4` more bytes (lengths 8..=11: every padding).
fn sample(k: u32) -> Vec<u8> {
    let mut b = vec![0, 1, 0, 0];
    b.extend_from_slice(&k.to_le_bytes());
    b.extend(std::iter::repeat_n(0xa5, (k % 4) as usize));
    b
}

async fn collect(r: &RawReader, n: usize) -> Vec<Vec<u8>> {
    let mut got = Vec::new();
    let s = r.stream();
    futures::pin_mut!(s);
    let _ = tokio::time::timeout(TIMEOUT, async {
        while got.len() < n {
            match s.next().await {
                Some(Ok(x)) => got.push(x.bytes.to_vec()),
                Some(Err(e)) => panic!("reader error: {e}"),
                None => break,
            }
        }
    })
    .await;
    got
}

/// This file's tests run at once, but for the one that watches its participant's discovery
/// thread in `/proc` (every participant's has the same name): that one runs alone.
static ALONE: std::sync::RwLock<()> = std::sync::RwLock::new(());

fn beside_others() -> std::sync::RwLockReadGuard<'static, ()> {
    ALONE.read().unwrap_or_else(|e| e.into_inner())
}

fn deliver(domain: u16, readers: usize) {
    assert_private_netns();
    let _beside = beside_others();
    let tmp = tempfile::tempdir().unwrap();
    let ks = keystore(tmp.path(), domain);
    let a = participant(&ks, "/t/a", domain);
    let b = participant(&ks, "/t/b", domain);
    let type_name = topics::TORQUE_SETPOINT.type_info().dds_type_name;
    let ta = raw::topic(&a, "/fly/torque_setpoint", type_name, &qos()).unwrap();
    let tb = raw::topic(&b, "/fly/torque_setpoint", type_name, &qos()).unwrap();
    let rs: Vec<RawReader> = (0..readers)
        .map(|_| RawReader::new(&b, &tb, &qos()).unwrap())
        .collect();
    let w = RawWriter::new(&a, &ta, &qos()).unwrap();
    eventually(
        &format!("the writer to match {readers} secured readers"),
        || w.matched_readers() == readers,
    );
    let n = 12u32;
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let got = rt.block_on(async {
        let got = futures::future::join_all(rs.iter().map(|r| collect(r, n as usize)));
        for k in 0..n {
            w.write(sample(k)).unwrap();
        }
        got.await
    });
    let want: Vec<Vec<u8>> = (0..n).map(sample).collect();
    for (i, g) in got.iter().enumerate() {
        let lens: Vec<usize> = g.iter().map(Vec::len).collect();
        assert_eq!(
            g, &want,
            "secured reader {i} of {readers} did not get all {n} encrypted samples (lengths got: {lens:?})"
        );
    }
}

/// Every rustdds record of this process (both participants live here).
static RECORDS: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());

struct Capture;

impl log::Log for Capture {
    fn enabled(&self, _: &log::Metadata) -> bool {
        true
    }
    fn log(&self, r: &log::Record) {
        if r.target().starts_with("rustdds") {
            if let Ok(mut v) = RECORDS.lock() {
                v.push(format!("{}: {}", r.target(), r.args()));
            }
        }
    }
    fn flush(&self) {}
}

fn capture_logs() {
    static CAPTURE: Capture = Capture;
    if log::set_logger(&CAPTURE).is_ok() {
        log::set_max_level(log::LevelFilter::Info);
    }
}

#[test]
fn a_reader_of_the_writers_own_secured_participant_gets_its_encrypted_samples() {
    assert_private_netns();
    let _beside = beside_others();
    let domain = 53;
    let tmp = tempfile::tempdir().unwrap();
    let ks = keystore(tmp.path(), domain);
    let a = participant(&ks, "/t/a", domain);
    let type_name = topics::TORQUE_SETPOINT.type_info().dds_type_name;
    let t = raw::topic(&a, "/fly/torque_setpoint", type_name, &qos()).unwrap();
    let r = RawReader::new(&a, &t, &qos()).unwrap();
    let w = RawWriter::new(&a, &t, &qos()).unwrap();
    eventually("the writer to match its own participant's reader", || {
        w.matched_readers() == 1
    });
    let n = 12u32;
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let got = rt.block_on(async {
        let got = collect(&r, n as usize);
        for k in 0..n {
            w.write(sample(k)).unwrap();
        }
        got.await
    });
    assert_eq!(
        got,
        (0..n).map(sample).collect::<Vec<_>>(),
        "the reader of the writer's own secured participant did not get its {n} encrypted samples"
    );
}

#[test]
fn a_protected_reader_that_goes_is_disposed_on_the_secure_channel_only() {
    assert_private_netns();
    let _beside = beside_others();
    capture_logs();
    let domain = 54;
    let tmp = tempfile::tempdir().unwrap();
    let ks = keystore(tmp.path(), domain);
    let a = participant(&ks, "/t/a", domain);
    let b = participant(&ks, "/t/b", domain);
    let type_name = topics::TORQUE_SETPOINT.type_info().dds_type_name;
    let ta = raw::topic(&a, "/fly/torque_setpoint", type_name, &qos()).unwrap();
    let tb = raw::topic(&b, "/fly/torque_setpoint", type_name, &qos()).unwrap();
    let w = RawWriter::new(&a, &ta, &qos()).unwrap();
    let r = RawReader::new(&b, &tb, &qos()).unwrap();
    eventually("the writer to match the secured reader", || {
        w.matched_readers() == 1
    });
    drop(r);
    eventually("the writer to see the reader go", || {
        w.matched_readers() == 0
    });
    // Barrier: a reader announced on b's plain SEDP writer after the dispose. That writer is
    // reliable and in order, so once a has matched the new reader it has handled a plain
    // dispose too, had b sent one.
    let pa = raw::topic(&a, "/plain/barrier", type_name, &qos()).unwrap();
    let pb = raw::topic(&b, "/plain/barrier", type_name, &qos()).unwrap();
    let pw = RawWriter::new(&a, &pa, &qos()).unwrap();
    let _pr = RawReader::new(&b, &pb, &qos()).unwrap();
    eventually("the plain barrier reader to match", || {
        pw.matched_readers() == 1
    });
    let plain: Vec<String> = RECORDS
        .lock()
        .unwrap()
        .iter()
        .filter(|m| m.contains("non-secure"))
        .cloned()
        .collect();
    assert!(
        plain.is_empty(),
        "a protected endpoint was disposed in the clear:\n{}",
        plain.join("\n")
    );
}

#[test]
fn topics_and_readers_created_from_two_threads_at_once_do_not_deadlock() {
    assert_private_netns();
    let _beside = beside_others();
    let domain = 55;
    let tmp = tempfile::tempdir().unwrap();
    let ks = keystore(tmp.path(), domain);
    let a = participant(&ks, "/t/a", domain);
    let type_name = topics::TORQUE_SETPOINT.type_info().dds_type_name;
    let (done_tx, done_rx) = std::sync::mpsc::channel();
    let rounds = 500;
    for side in 0..2 {
        let a = a.clone();
        let done = done_tx.clone();
        std::thread::spawn(move || {
            for k in 0..rounds {
                // Both orders at once: a topic (participant, then plugins) and a reader
                // (plugins, then participant when unpatched).
                let t = raw::topic(&a, &format!("/t{side}/n{k}"), type_name, &qos()).unwrap();
                let _r = RawReader::new(&a, &t, &qos()).unwrap();
            }
            let _ = done.send(side);
        });
    }
    for _ in 0..2 {
        done_rx
            .recv_timeout(Duration::from_secs(60))
            .expect("creating topics and readers from two threads deadlocked (60 s)");
    }
}

#[test]
fn encrypted_samples_of_every_length_arrive() {
    deliver(51, 1);
}

#[test]
fn two_readers_of_one_topic_in_one_secured_participant_both_get_every_sample() {
    deliver(52, 2);
}

#[test]
fn authenticating_a_participant_never_holds_the_discovery_db_while_discovery_waits() {
    assert_private_netns();
    let _alone = ALONE.write().unwrap_or_else(|e| e.into_inner());
    let domain = 56;
    let tmp = tempfile::tempdir().unwrap();
    let ks = keystore(tmp.path(), domain);
    let before = stall::discovery_threads();
    let a = participant(&ks, "/t/a", domain);
    let discovery = match stall::discovery_threads()
        .into_iter()
        .filter(|t| !before.contains(t))
        .collect::<Vec<_>>()[..]
    {
        [tid] => tid,
        ref new => panic!("not one new discovery thread for a: {new:?}"),
    };
    let c = participant(&ks, "/t/b", domain);
    let qos = QosPolicyBuilder::new().build();
    let topic = |dp: &DomainParticipant, name: &str| {
        dp.create_topic(
            name.to_string(),
            "std_msgs::msg::dds_::String_".to_string(),
            &qos,
            TopicKind::NoKey,
        )
        .unwrap()
    };
    let publisher = a.create_publisher(&qos).unwrap();
    let subscriber = a.create_subscriber(&qos).unwrap();
    let mut noop = Context::from_waker(Waker::noop());

    // A reader of `a` matched with a writer of the secured participant `c`.
    let c_writer = c
        .create_publisher(&qos)
        .unwrap()
        .create_datawriter_no_key_cdr::<String>(&topic(&c, "rt/plain/c"), None)
        .unwrap();
    let mut c_reader = subscriber
        .create_datareader_no_key_cdr::<String>(&topic(&a, "rt/plain/c"), None)
        .unwrap();
    let start = Instant::now();
    'authenticated: loop {
        c_writer.write("hello".to_string(), None).unwrap();
        let sent = Instant::now();
        while sent.elapsed() < Duration::from_millis(200) {
            if c_reader.take_next_sample().unwrap().is_some() {
                break 'authenticated;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        assert!(start.elapsed() < TIMEOUT, "a never got c's samples");
    }
    // A writer whose liveliness assertions go through discovery to the event loop: one
    // notification each.
    let asserting = publisher
        .create_datawriter_no_key_cdr::<String>(
            &topic(&a, "rt/plain/asserting"),
            Some(
                QosPolicyBuilder::new()
                    .liveliness(rustdds::policy::Liveliness::ManualByTopic {
                        lease_duration: rustdds::Duration::INFINITE,
                    })
                    .build(),
            ),
        )
        .unwrap();

    // Stall 1: the event loop wakes a reader of `a` as it sends its writer's sample, in its
    // writer pass, after it has taken discovery's notifications.
    let stall_gate = Arc::new(Gate::default());
    // Stall 2: the status stream of c's reader: the event loop reports c's writer lost as it
    // takes the first notification queued below.
    let lost_gate = Arc::new(Gate::default());
    let _open = OpenOnDrop(vec![Arc::clone(&stall_gate), Arc::clone(&lost_gate)]);
    let t = topic(&a, "rt/plain/stall");
    let reader = subscriber
        .create_datareader_no_key_cdr::<String>(&t, None)
        .unwrap();
    let staller = publisher
        .create_datawriter_no_key_cdr::<String>(&t, None)
        .unwrap();
    let mut stream = Box::pin(reader.async_sample_stream());
    stall::arm_own_reader(&staller, &mut stream, &stall_gate, TIMEOUT);
    let mut c_status = Box::pin(c_reader.as_async_status_stream());
    while let Poll::Ready(s) = Pin::as_mut(&mut c_status).poll_next(&mut noop) {
        s.expect("status stream ended");
    }
    let waker = Waker::from(Arc::clone(&lost_gate));
    let p = Pin::as_mut(&mut c_status).poll_next(&mut Context::from_waker(&waker));
    assert!(p.is_pending(), "a status of c's reader");
    // Created before the stall: only the reader's creation is under test.
    let other = topic(&a, "rt/plain/other");
    staller.write("stall".to_string(), None).unwrap();
    assert!(
        stall_gate.wait_woken(TIMEOUT),
        "the event loop never woke the reader"
    );

    // While the event loop is stalled, discovery fills its queue to it: first c is ignored
    // (one ParticipantLost), then assertions one by one until discovery waits on the full queue.
    assert_eq!(
        stall::settle_after(
            discovery,
            || a.ignore_participant(c.guid().prefix).unwrap(),
            TIMEOUT
        ),
        stall::Settled::Idle,
        "discovery waited on the event loop before the queue was full"
    );
    let mut assertions = 0;
    while stall::settle_after(
        discovery,
        || asserting.assert_liveliness().unwrap(),
        TIMEOUT,
    ) == stall::Settled::Idle
    {
        assertions += 1;
        assert!(
            assertions <= 64,
            "discovery never waited on the stalled event loop"
        );
    }
    // A participant `a` has not seen: its announcement waits unread for the event loop's next
    // pass. It goes to every participant id's port of the host in turn (`a` is 0, `c` 1), so
    // once `c` starts to authenticate `b`, `a` has it too.
    let c_status = c.status_listener();
    while c_status.try_recv_status().is_some() {}
    let b = participant(&ks, "/t/b", domain);
    let b_prefix = b.guid().prefix;
    let t0 = Instant::now();
    while !std::iter::from_fn(|| c_status.try_recv_status()).any(|e| {
        matches!(e, rustdds::DomainParticipantStatusEvent::Authentication { participant, .. }
            if participant == b_prefix)
    }) {
        assert!(t0.elapsed() < TIMEOUT, "c never heard of b");
        std::thread::sleep(Duration::from_millis(5));
    }
    // The event loop reads b's announcement, then stalls at the first notification it takes
    // (c lost): discovery sends its last assertion, the queue is full again, and discovery
    // starts to authenticate b, notifying the event loop through that full queue.
    let switches = stall::voluntary_switches(discovery);
    stall_gate.open();
    assert!(
        lost_gate.wait_woken(TIMEOUT),
        "the event loop never reported c's writer lost"
    );
    let t0 = Instant::now();
    while stall::voluntary_switches(discovery) == switches {
        assert!(t0.elapsed() < TIMEOUT, "discovery never went on");
        std::thread::sleep(Duration::from_millis(1));
    }
    assert!(
        stall::waits_in_futex(discovery, TIMEOUT),
        "discovery never waited on the stalled event loop for b's authentication"
    );

    // Creating an endpoint must not wait for the event loop.
    let outcome = stall::create_reader_within(&subscriber, &other, Duration::from_secs(5));
    lost_gate.open();
    drop(b);
    if let Err(waited) = outcome {
        panic!(
            "create_datareader still waiting after {waited:?} while the event loop was stalled: \
             discovery holds the Discovery DB while it notifies the event loop of an \
             authentication"
        );
    }
}
