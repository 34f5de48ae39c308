//! The linkage's reach over real DDS processes (issue #14, item 3): torque setpoints across the
//! controller's whole accepted range, and drive commands across Table I, never take a wing past
//! eq. (1)'s toggle point; fly_plant's `/diagnostics` `model_failures` stays 0, the controller
//! reports saturation where the reach cannot give the torque, the drive flags its clamps.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod harness;

use std::time::{Duration, Instant};

use fly_msgs::diagnostic_msgs::DiagnosticArray;
use fly_msgs::fly::{ControllerStatus, DriveCommand, DriveState, StrokeEstimate};
use fly_msgs::geometry_msgs::{Vector3, Vector3Stamped};
use fly_msgs::std_msgs::Header;
use fly_msgs::topics;
use harness::stand_set::{
    self, diagnostic_value, diagnostic_values, file_param_f64, TestPublisher,
};
use harness::{Probe, Stand};

/// Waits for `n` more strokes from the estimator.
fn strokes_more(strokes: &Probe<StrokeEstimate>, n: usize) {
    let n0 = strokes.count();
    strokes
        .wait_for(Duration::from_secs(30), &format!("{n} more strokes"), |m| {
            m.len() >= n0 + n
        })
        .unwrap();
}

/// fly_plant's model failures, from a `/diagnostics` status published after now.
fn plant_failures_now(diag: &Probe<DiagnosticArray>) -> u64 {
    let t0 = Instant::now();
    diag.wait_for(Duration::from_secs(10), "a fresh fly_plant status", |m| {
        m.iter()
            .any(|(t, a)| *t > t0 && a.status.iter().any(|s| s.name.contains("fly_plant")))
    })
    .unwrap();
    diagnostic_value(diag, "fly_plant", "model_failures")
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| {
            panic!(
                "no model_failures in {:?}",
                diagnostic_values(diag, "fly_plant")
            )
        })
}

#[test]
fn setpoints_across_the_accepted_range_never_drive_the_plant_past_the_linkage() {
    let max_yaw = file_param_f64("fly_controller", "max_torque_yaw_nm", 5e-6);
    let max_pitch = file_param_f64("fly_controller", "max_torque_pitch_nm", 5e-6);
    let mut stand = Stand::new("reach_setpoints");
    let strokes = stand_set::probe::<StrokeEstimate>(&stand, &topics::STROKE);
    let status = stand_set::probe::<ControllerStatus>(&stand, &topics::CONTROLLER_STATUS);
    let diag = stand_set::probe::<DiagnosticArray>(&stand, &topics::DIAGNOSTICS);
    let sp = TestPublisher::<Vector3Stamped>::on(&stand, &topics::TORQUE_SETPOINT);
    stand_set::spawn_set(&mut stand, &|_| Vec::new());
    strokes
        .wait_for(Duration::from_secs(60), "5 valid strokes", |m| {
            m.iter().filter(|(_, s)| s.valid).count() >= 5
        })
        .unwrap();
    sp.wait_matched(1, Duration::from_secs(20)).unwrap();
    // Pitch over its whole range at zero yaw, then the four corners of the accepted box.
    let mut steps: Vec<(f64, f64)> = (-5..=5)
        .map(|k| (0.0, max_pitch * k as f64 / 5.0))
        .collect();
    for (y, p) in [(1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0)] {
        steps.push((y * max_yaw, p * max_pitch));
    }
    let mut saturated_at = Vec::new();
    for &(yaw, pitch) in &steps {
        sp.publish(Vector3Stamped {
            header: Header {
                frame_id: "body".into(),
                ..Header::default()
            },
            vector: Vector3 {
                x: 0.0,
                y: pitch,
                z: yaw,
            },
        });
        strokes_more(&strokes, 30);
        let last = status.with(|m| m.last().map(|(_, s)| s.clone())).unwrap();
        assert_eq!(
            (last.setpoint_yaw_nm, last.setpoint_pitch_nm),
            (yaw, pitch),
            "the controller took the setpoint"
        );
        if last.saturated_pitch {
            saturated_at.push(pitch);
        }
    }
    let failures = plant_failures_now(&diag);
    assert_eq!(
        failures,
        0,
        "fly_plant's model failed over the setpoint sweep; logs:\n{}",
        stand.logs()
    );
    // -4 uN m needs ~-65 um of offset at +-300 um: past the reach, so reported saturated.
    assert!(
        saturated_at.contains(&(-0.8 * max_pitch)),
        "pitch {:e} N m accepted, unreachable and not reported saturated (saturated at {saturated_at:?})",
        -0.8 * max_pitch
    );
    stand.assert_all_running();
}

#[test]
fn drive_commands_across_table_i_are_clamped_to_the_reach_and_never_fail_the_plant() {
    let mut stand = Stand::new("reach_commands");
    let states = stand_set::probe::<DriveState>(&stand, &topics::DRIVE_STATE);
    let strokes = stand_set::probe::<StrokeEstimate>(&stand, &topics::STROKE);
    let diag = stand_set::probe::<DiagnosticArray>(&stand, &topics::DIAGNOSTICS);
    let cmd = TestPublisher::<DriveCommand>::on(&stand, &topics::DRIVE_COMMAND);
    // The set without the controller: the commands here are the operator's.
    for n in stand_set::NODES.iter().filter(|n| **n != "fly_controller") {
        let wait: &[&str] = match *n {
            "fly_drive" => &[
                "-p",
                "lockstep_wait_for:=fly_plant,fly_torque_sensor,fly_estimator",
            ],
            _ => &[],
        };
        stand_set::spawn_node(&mut stand, n, n, wait);
    }
    cmd.wait_matched(1, Duration::from_secs(20)).unwrap();
    let power = file_param_f64("fly_drive", "power_limit_m", 415e-6);
    let control = file_param_f64("fly_drive", "control_limit_m", 100e-6);
    // (amplitude, offset, delta2, delta3) over Table I's box, the issue's -400 um among them.
    let mut combos = vec![
        (0.0, -400e-6, control, control),
        (300e-6, -65e-6, control, control),
        (power, 0.0, 0.0, 0.0),
        (0.0, -power, control, -control),
        (0.0, power, -control, -control),
    ];
    for &a in &[150e-6, 300e-6] {
        for &side in &[-1.0, 1.0] {
            for &d in &[-control, 0.0, control] {
                combos.push((a, side * (power - a), d, d));
                combos.push((a, side * (power - a), d, -d));
            }
        }
    }
    let mut limited_seen = 0;
    let sweep_start = Instant::now();
    for &(a, o, d2, d3) in &combos {
        // Repeat the command (the watchdog) for 30 strokes at 80 Hz.
        let n0 = strokes.count();
        let until = Instant::now() + Duration::from_secs(20);
        while strokes.count() < n0 + 30 && Instant::now() < until {
            cmd.publish(DriveCommand {
                fields: DriveCommand::SET_ALL,
                power_frequency_hz: 80.0,
                power_amplitude_m: a,
                power_offset_m: o,
                delta2_m: d2,
                delta3_m: d3,
                ..Default::default()
            });
            std::thread::sleep(Duration::from_millis(50));
        }
        let s = states.with(|m| m.last().map(|(_, s)| s.clone())).unwrap();
        if s.limited {
            limited_seen += 1;
        }
    }
    let sweep_s = sweep_start.elapsed().as_secs_f64();
    let failures = plant_failures_now(&diag);
    assert_eq!(
        failures,
        0,
        "fly_plant's model failed over the command sweep; logs:\n{}",
        stand.logs()
    );
    // Clamped commands arrive at 20 Hz; the drive says so at most once per second.
    let lines = stand
        .proc("fly_drive")
        .log()
        .matches("past the linkage's reach")
        .count();
    assert!(
        lines >= 1 && lines as f64 <= sweep_s + 2.0,
        "{lines} reach lines over {sweep_s:.1} s"
    );
    let clamps: u64 = diagnostic_value(&diag, "fly_drive", "reach_clamps")
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    assert!(
        clamps > 0 && limited_seen > 0,
        "the drive flagged no reach clamp ({clamps}, limited in {limited_seen} states)"
    );
    stand.assert_all_running();
}
