//! The loop delay (docs/stand-time.md, fly_drive): in lockstep, a command stamped `s` (the
//! stroke it answers) takes effect at the first drive sample at or after `s + loop_delay_s`, so
//! the measured loop latency is `loop_delay_s` rounded up to the sample grid, for every applied
//! command, at two different delays. Read from the bag's drive/samples (`applied_command_stamps`,
//! `applied_at`). Run inside a private network namespace:
//! `unshare -n sh -c 'ip link set lo up && cargo test --test stand_loop_delay'`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod harness;

use std::time::Duration;

use fly_msgs::fly::ActuatorSamples;
use fly_msgs::stand_time;
use harness::stand_set;

/// (command stamp, sample index it took effect at, sample rate) of every applied command.
fn applied(bag: &std::path::Path) -> Vec<(i64, u64, f64)> {
    let reader = fly_recorder::BagReader::open(bag).expect("open bag");
    let filter = fly_recorder::MessageFilter::topics(["/fly/drive/samples"]);
    let mut v = Vec::new();
    for m in reader.messages(&filter).expect("messages") {
        let b: ActuatorSamples = fly_msgs::cdr::decode(&m.expect("message").data).expect("decode");
        assert_eq!(b.applied_command_stamps.len(), b.applied_at.len());
        for (s, at) in b.applied_command_stamps.iter().zip(&b.applied_at) {
            v.push((
                stand_time::nanos(s),
                b.first_index + u64::from(*at),
                b.sample_rate_hz,
            ));
        }
    }
    v
}

fn latency_is_the_loop_delay(delay_s: f64) {
    let tmp = tempfile::tempdir().unwrap();
    let params = stand_set::params_with_drive(tmp.path(), "loop_delay_s", &format!("{delay_s}"));
    let out = tmp.path().join("run");
    stand_set::run_experiment(
        &format!("loop_delay_{}", (delay_s * 1000.0).round()),
        "config/experiments/closed_loop_short.yaml",
        &out,
        &params,
        &[],
        Duration::from_secs(170),
    );
    let cmds = applied(&out.join("bag"));
    assert!(cmds.len() > 100, "only {} commands applied", cmds.len());
    let delay_ns = (delay_s * 1e9).round() as i64;
    for (stamp, index, rate) in cmds {
        let due = stamp + delay_ns;
        // The first sample at or after the due time.
        let mut want = (due as f64 * rate / 1e9).floor() as u64;
        while stand_time::ns_of_sample(want, rate) < due {
            want += 1;
        }
        while want > 0 && stand_time::ns_of_sample(want - 1, rate) >= due {
            want -= 1;
        }
        let latency_ns = stand_time::ns_of_sample(index, rate) - stamp;
        assert_eq!(
            index, want,
            "command stamped {stamp} ns (stand time) took effect at sample {index} (latency {latency_ns} ns), not at {want} (loop_delay_s {delay_s})"
        );
        assert!(latency_ns >= delay_ns && latency_ns < delay_ns + (1e9 / rate).ceil() as i64);
    }
}

#[test]
fn the_loop_latency_is_the_loop_delay_at_20_ms() {
    latency_is_the_loop_delay(0.02);
}

#[test]
fn the_loop_latency_is_the_loop_delay_at_30_ms() {
    latency_is_the_loop_delay(0.03);
}
