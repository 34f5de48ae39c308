//! End to end over real DDS processes: the whole node set started by `flystand launch` tracks
//! yaw and pitch torque setpoint steps, and the drive's outputs never leave their limits.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod harness;

use std::time::{Duration, Instant};

use fly_msgs::fly::{ActuatorSamples, ControllerStatus, DriveState, StrokeEstimate};
use fly_msgs::geometry_msgs::{Vector3, Vector3Stamped};
use fly_msgs::std_msgs::Header;
use fly_msgs::topics;
use harness::expect;
use harness::stand_set::{self, assert_within_limits, Limits, TestPublisher};
use harness::{Probe, Stand};

/// One setpoint step of the test.
#[derive(Debug, Clone, Copy)]
struct Step {
    yaw_nm: f64,
    pitch_nm: f64,
}

fn setpoint(s: Step) -> Vector3Stamped {
    Vector3Stamped {
        header: Header {
            frame_id: "body".into(),
            ..Header::default()
        },
        vector: Vector3 {
            x: 0.0,
            y: s.pitch_nm,
            z: s.yaw_nm,
        },
    }
}

/// The stroke estimates received after `since`, as (valid, yaw, pitch).
fn strokes_since(p: &Probe<StrokeEstimate>, since: Instant) -> Vec<(bool, f64, f64)> {
    p.with(|m| {
        m.iter()
            .filter(|(t, _)| *t >= since)
            .map(|(_, s)| (s.valid, s.torque_yaw_nm, s.torque_pitch_nm))
            .collect()
    })
}

/// Checks the blocks arrived gapless (so "never outside the limits" covers every sample).
fn assert_gapless(samples: &Probe<ActuatorSamples>) {
    samples.with(|m| {
        for w in m.windows(2) {
            let (a, b) = (&w[0].1, &w[1].1);
            assert_eq!(
                b.first_index,
                a.first_index + a.delta1_m.len() as u64,
                "drive/samples has a gap or reordering after block {}",
                a.first_index
            );
        }
    });
}

/// Steps the yaw setpoint to +1 uN m, then -1 uN m, then the pitch setpoint likewise (the other
/// axis at zero), and asserts for each step that the cycle-averaged torque of `/fly/stroke` on
/// the stepped axis (as two-stroke means: see the sampling note in the body) enters and stays
/// within +-5% of the setpoint within
/// `expect::settling(0.05).strokes` strokes of the first stroke that ends after the step,
/// judged over that bound plus 20 more strokes. The bound is derived in [`expect::settling`]:
/// the worst case of the controller's own loop model (`fly_cores::controller::LoopModel`, PI
/// in torque space on a plant that is the map's gain `g` times a first-order wing lag per
/// stroke) over map gain `g` in [0.8, 1.25] and a delay of 0 or 1 strokes, with the wing's time
/// constant taken from fly_model's transient at the stand's drive, plus the partial first stroke,
/// plus the controller's `step_hold_strokes` (its feedback starts that much later).
///
/// Throughout, every drive sample block (checked gapless) and every drive state stays within
/// the drive's limits (Table I, narrowed by config/stand.yaml).
#[test]
fn torque_steps_settle_within_the_derived_number_of_strokes() {
    let mut settle = expect::settling(0.05);
    // The controller's step hold: its feedback waits this many strokes after a setpoint change
    // (the loop delay), which postpones the correction of a map error by as much.
    let hold = stand_set::file_param_f64(
        "fly_controller",
        "step_hold_strokes",
        fly_cores::controller::Config::default().step_hold_strokes as f64,
    ) as usize;
    settle.strokes += hold;
    let extra = 20;
    eprintln!(
        "settling bound: {} strokes (wing tau {:.2} strokes, worst loop model {:?})",
        settle.strokes, settle.wing_tau_strokes, settle.worst
    );
    let limits = Limits::of_drive();
    let mut stand = Stand::new("closed_loop");
    let samples = stand_set::probe::<ActuatorSamples>(&stand, &topics::DRIVE_SAMPLES);
    let states = stand_set::probe::<DriveState>(&stand, &topics::DRIVE_STATE);
    let strokes = stand_set::probe::<StrokeEstimate>(&stand, &topics::STROKE);
    let status = stand_set::probe::<ControllerStatus>(&stand, &topics::CONTROLLER_STATUS);
    let sp = TestPublisher::<Vector3Stamped>::on(&stand, &topics::TORQUE_SETPOINT);
    stand_set::launch(&mut stand, &[]);

    // The set is up: the controller reads setpoints and the estimator closes valid strokes.
    sp.wait_matched(1, Duration::from_secs(30)).unwrap();
    strokes
        .wait_for(Duration::from_secs(60), "10 valid strokes", |m| {
            m.iter().filter(|(_, s)| s.valid).count() >= 10
        })
        .unwrap();
    stand.assert_all_running();

    let steps = [
        Step {
            yaw_nm: 1e-6,
            pitch_nm: 0.0,
        },
        Step {
            yaw_nm: -1e-6,
            pitch_nm: 0.0,
        },
        Step {
            yaw_nm: 0.0,
            pitch_nm: 1e-6,
        },
        Step {
            yaw_nm: 0.0,
            pitch_nm: -1e-6,
        },
    ];
    let period_s = 1.0 / expect::stand_drive().frequency_hz;
    // Generous wall-clock allowance for the strokes to arrive (the stand runs in real time).
    let wait =
        Duration::from_secs_f64(((settle.strokes + extra) as f64 * period_s * 4.0).max(10.0));
    let mut report = Vec::new();
    for step in steps {
        let t0 = Instant::now();
        sp.publish(setpoint(step));
        status
            .wait_for(
                Duration::from_secs(5),
                "the new setpoint in the status",
                |m| {
                    m.iter().any(|(t, s)| {
                        *t >= t0
                            && s.setpoint_yaw_nm == step.yaw_nm
                            && s.setpoint_pitch_nm == step.pitch_nm
                    })
                },
            )
            .unwrap();
        let need = settle.strokes + extra;
        strokes
            .wait_for(wait, &format!("{need} strokes after the step"), |m| {
                m.iter().filter(|(t, _)| *t >= t0).count() >= need
            })
            .unwrap();
        let got = strokes_since(&strokes, t0);
        let got = &got[..need];
        let (target, axis) = if step.yaw_nm != 0.0 {
            (step.yaw_nm, 1)
        } else {
            (step.pitch_nm, 2)
        };
        let value = |s: &(bool, f64, f64)| if axis == 1 { s.1 } else { s.2 };
        let invalid = got.iter().filter(|s| !s.0).count();
        assert!(
            invalid <= need / 10,
            "{invalid} of {need} strokes after step {step:?} flagged invalid"
        );
        // Judged on the mean of each stroke and the one before it: at 80 Hz the 1 kHz sensor gives
        // 12.5 samples per cycle, so a single cycle's average of the strong 2nd-harmonic pitch
        // ripple carries a sampling error that alternates from one stroke to the next (period two
        // strokes; the two-stroke mean cancels it).
        let paired: Vec<(bool, f64, f64)> = got
            .iter()
            .enumerate()
            .map(|(k, s)| match k.checked_sub(1).map(|j| got[j]) {
                Some(p) => (s.0 && p.0, (s.1 + p.1) / 2.0, (s.2 + p.2) / 2.0),
                None => *s,
            })
            .collect();
        let outside =
            |s: &(bool, f64, f64)| !s.0 || (value(s) - target).abs() > 0.05 * target.abs();
        let settled_at = paired.iter().rposition(outside).map_or(0, |k| k + 1);
        let series: Vec<String> = got
            .iter()
            .map(|s| format!("{:.3}", value(s) * 1e6))
            .collect();
        report.push(format!(
            "{step:?}: settled after {settled_at} strokes: [{}] uN m",
            series.join(", ")
        ));
        assert!(
            settled_at <= settle.strokes,
            "step {step:?}: the {} torque settled within +-5% only after {settled_at} strokes \
             (bound {}); strokes after the step [uN m]: {}; last controller status: {:?}",
            if axis == 1 { "yaw" } else { "pitch" },
            settle.strokes,
            series.join(", "),
            status.with(|m| m.last().map(|(_, s)| s.clone()))
        );
        stand.assert_all_running();
    }
    eprintln!("{}", report.join("\n"));

    let (nb, ns) = assert_within_limits(&limits, &samples, &states);
    assert_gapless(&samples);
    assert!(
        nb > 100 && ns > 20,
        "too few outputs checked: {nb} blocks, {ns} states"
    );
    // The controller's commands stayed within its own limits, which lie within the drive's.
    status.with(|m| {
        for (_, s) in m {
            assert!(
                s.command_delta2_m.abs() <= limits.control_m
                    && s.command_delta3_m.abs() <= limits.control_m
                    && s.command_offset_m.abs() <= limits.power_m,
                "controller command outside the limits: {s:?}"
            );
        }
    });
}
