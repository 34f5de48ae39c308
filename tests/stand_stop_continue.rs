//! Every process of the stand survives SIGSTOP/SIGCONT (Ctrl-Z and `fg`, a debugger, a suspended
//! laptop): each node in turn, and a `flystand topic hz` tool, is stopped for 50 ms and for 2 s,
//! then continued; afterwards every stand topic is back at the rate it had before, the tool
//! reports rates again, the stand flies (valid strokes) and no process has exited.
//!
//! Pins the rustdds patch that polls again on EINTR (patched/README.md): unpatched, the stopped
//! process's event loop ends at its first poll after SIGCONT, its topics fall silent, and its
//! DDS watch (`fly_node::dds_health`) makes it exit with status 70.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod harness;

use std::time::{Duration, Instant};

use fly_msgs::fly::{ActuatorSamples, ControllerStatus, StrokeEstimate};
use fly_msgs::geometry_msgs::WrenchStamped;
use fly_msgs::sensor_msgs::JointState;
use fly_msgs::topics;
use harness::stand_set::{self, NODES};
use harness::{bin_path, wait_until, Probe, Stand};

/// Share of the rate before the stop that each topic must reach again.
const RECOVERED_SHARE: f64 = 0.7;
/// Window over which a rate is counted.
const WINDOW: Duration = Duration::from_secs(1);

/// Messages of `p` received in the last [`WINDOW`].
fn recent<T: serde::de::DeserializeOwned + Send + 'static>(p: &Probe<T>) -> usize {
    let since = Instant::now() - WINDOW;
    p.with(|m| m.iter().rev().take_while(|(t, _)| *t >= since).count())
}

/// The stand's topic probes, one per node.
struct Rates {
    angles: Probe<JointState>,
    torques: Probe<WrenchStamped>,
    strokes: Probe<StrokeEstimate>,
    status: Probe<ControllerStatus>,
    samples: Probe<ActuatorSamples>,
}

impl Rates {
    fn now(&self) -> [(&'static str, usize); 5] {
        [
            ("wing_angle", recent(&self.angles)),
            ("body_torque", recent(&self.torques)),
            ("stroke", recent(&self.strokes)),
            ("controller/status", recent(&self.status)),
            ("drive/samples", recent(&self.samples)),
        ]
    }
}

/// Lines of the hz tool's log that report a rate.
fn rate_lines(log: &str) -> usize {
    log.lines()
        .filter(|l| l.starts_with("average rate:"))
        .count()
}

fn stop_and_continue_every_process(test: &str, stop: Duration) {
    let mut stand = Stand::new(test);
    let rates = Rates {
        angles: stand_set::probe(&stand, &topics::WING_ANGLE),
        torques: stand_set::probe(&stand, &topics::BODY_TORQUE),
        strokes: stand_set::probe(&stand, &topics::STROKE),
        status: stand_set::probe(&stand, &topics::CONTROLLER_STATUS),
        samples: stand_set::probe(&stand, &topics::DRIVE_SAMPLES),
    };
    stand_set::spawn_set(&mut stand, &|_| Vec::new());
    let samples_topic = stand_set::name(&topics::DRIVE_SAMPLES);
    stand.spawn(
        "topic_hz",
        bin_path("flystand"),
        &["topic", "hz", &samples_topic, "--window", "50"],
    );
    rates
        .strokes
        .wait_for(Duration::from_secs(60), "5 valid strokes", |m| {
            m.iter().filter(|(_, s)| s.valid).count() >= 5
        })
        .unwrap();
    // The rates before any stop, over one full window once the set flies.
    let flying = Instant::now();
    wait_until(Duration::from_secs(5), "one rate window", || {
        flying.elapsed() >= WINDOW
    })
    .unwrap();
    let before = rates.now();
    for (topic, n) in before {
        assert!(n > 0, "{topic}: no messages before the first stop");
    }
    println!("rates before ({WINDOW:?}): {before:?}");

    let victims: Vec<&str> = NODES.iter().copied().chain(["topic_hz"]).collect();
    for victim in victims {
        let tool_lines = rate_lines(&stand.proc("topic_hz").log());
        let p = stand.proc(victim);
        p.signal(libc::SIGSTOP);
        // The stop's length is the fault under test, not a wait for an event.
        std::thread::sleep(stop);
        p.signal(libc::SIGCONT);
        let continued = Instant::now();
        let took = wait_until(
            Duration::from_secs(20),
            &format!(
                "every topic back at {RECOVERED_SHARE} of its rate after {victim} was continued"
            ),
            || {
                continued.elapsed() >= WINDOW
                    && rates
                        .now()
                        .iter()
                        .zip(before.iter())
                        .all(|((_, n), (_, b))| *n as f64 >= RECOVERED_SHARE * *b as f64)
            },
        )
        .unwrap_or_else(|e| {
            panic!("{e}: rates now {:?}, before {before:?}", rates.now());
        });
        // The tool reports rates again (two new reports: it receives, not just prints).
        wait_until(
            Duration::from_secs(10),
            &format!("topic hz to report rates after {victim} was continued"),
            || rate_lines(&stand.proc("topic_hz").log()) >= tool_lines + 2,
        )
        .unwrap();
        println!(
            "{victim}: stopped {stop:?}, rates recovered {took:?} after SIGCONT: {:?}",
            rates.now()
        );
        stand.assert_all_running();
    }
    // The stand still flies: valid strokes after the last continue.
    let last = Instant::now();
    rates
        .strokes
        .wait_for(
            Duration::from_secs(20),
            "valid strokes after the last stop",
            |m| m.iter().filter(|(t, s)| *t > last && s.valid).count() >= 5,
        )
        .unwrap();
    stand.assert_all_running();
}

#[test]
fn every_process_survives_a_50_ms_stop_and_continue() {
    stop_and_continue_every_process("stop_continue_50ms", Duration::from_millis(50));
}

#[test]
fn every_process_survives_a_2_s_stop_and_continue() {
    stop_and_continue_every_process("stop_continue_2s", Duration::from_secs(2));
}
