//! Controller core: closed loop against a lagged static-map plant and against the model's steady
//! state, settling as predicted by `LoopModel`, anti-windup, bad setpoints, open-loop forwarding.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

use fly_cores::controller::torque_map::{Curve, Differential, ModelGrid, TorqueMap};
use fly_cores::controller::{
    Command, Config, Controller, LoopModel, Measurement, Mode, Setpoint, SetpointError,
};

const T: f64 = 1.0 / 80.0;

/// A smooth saturating synthetic map: yaw = 2 uN m tanh(u / 80 um), pitch = 3 uN m tanh(o / 100 um).
fn synthetic_map() -> TorqueMap {
    let xs: Vec<f64> = (0..=20).map(|i| -100e-6 + 10e-6 * i as f64).collect();
    TorqueMap {
        differential: Differential::Antisymmetric,
        frequency_hz: 80.0,
        amplitude_m: 300e-6,
        yaw: Curve::new(
            "yaw",
            xs.clone(),
            xs.iter().map(|u| 2e-6 * (u / 80e-6).tanh()).collect(),
        )
        .unwrap(),
        pitch: Curve::new(
            "pitch",
            xs.clone(),
            xs.iter().map(|o| 3e-6 * (o / 100e-6).tanh()).collect(),
        )
        .unwrap(),
        pitch_from_control: None,
        yaw_from_offset: None,
        source: "synthetic".into(),
    }
}

/// Plant: `truth(command)` filtered by a first-order lag per stroke (pole `p`).
struct LagPlant<F: FnMut(&Command) -> (f64, f64)> {
    truth: F,
    p: f64,
    y: (f64, f64),
}

impl<F: FnMut(&Command) -> (f64, f64)> LagPlant<F> {
    fn stroke(&mut self, cmd: &Command) -> (f64, f64) {
        let target = (self.truth)(cmd);
        self.y = (
            self.p * self.y.0 + (1.0 - self.p) * target.0,
            self.p * self.y.1 + (1.0 - self.p) * target.1,
        );
        self.y
    }
}

/// Runs `strokes` strokes; returns the measured (yaw, pitch) after each.
fn run<F: FnMut(&Command) -> (f64, f64)>(
    ctl: &mut Controller,
    plant: &mut LagPlant<F>,
    t: &mut f64,
    strokes: usize,
) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    for _ in 0..strokes {
        let y = plant.y;
        *t += T;
        let m = Measurement {
            stamp_s: *t,
            torque_yaw_nm: y.0,
            torque_pitch_nm: y.1,
            valid: true,
            command_stamp_ns: None,
        };
        let cmd = ctl.update(&m).expect("valid measurement");
        plant.stroke(&cmd);
        out.push(y);
    }
    out
}

/// Strokes until the trace stays within +-5 % of `target` for good.
fn settled_after(trace: &[f64], target: f64) -> usize {
    trace
        .iter()
        .rposition(|y| (y - target).abs() > 0.05 * target.abs())
        .map_or(0, |i| i + 1)
}

#[test]
fn closed_loop_settles_as_the_loop_model_predicts() {
    let map = synthetic_map();
    let (g_yaw, g_pitch, bias, p) = (0.8, 1.2, 0.1e-6, 0.5);
    let truth_map = map.clone();
    let mut plant = LagPlant {
        truth: move |c: &Command| {
            let (y, q) = truth_map.torques_at(c.delta2_m, c.offset_m);
            (g_yaw * y + bias, g_pitch * q - bias)
        },
        p,
        y: (0.0, 0.0),
    };
    // LoopModel is the PI law alone: no step hold (that is tested on a delayed plant below),
    // and a linkage whose reach does not clip the synthetic map's offsets.
    let cfg = Config {
        step_hold_strokes: 0,
        linkage: fly_model::params::Linkage {
            l1_m: 600e-6,
            l2_m: 300e-6,
            l3_m: 300e-6,
            l4_m: 800e-6,
        },
        ..Config::default()
    };
    let mut ctl = Controller::new(cfg.clone(), map).unwrap();
    // `tol`: the +-5 % band around the target as a fraction of the step (a step from +1 to -1
    // is twice as large as its target).
    let predicted_within = |g: f64, kp: f64, ki: f64, tol: f64| {
        LoopModel {
            pole_per_stroke: p,
            gain: g,
            delay_strokes: 0,
            stroke_period_s: T,
            kp,
            ki_per_s: ki,
        }
        .settling_strokes(tol)
        .expect("stable")
    };
    let predicted = |g: f64, kp: f64, ki: f64| predicted_within(g, kp, ki, 0.05);
    let n_yaw = predicted(g_yaw, cfg.kp_yaw, cfg.ki_yaw_per_s);
    let n_pitch = predicted(g_pitch, cfg.kp_pitch, cfg.ki_pitch_per_s);
    assert!(
        n_yaw <= 15 && n_pitch <= 15,
        "defaults settle within 15 strokes at p = 0.5: {n_yaw}, {n_pitch}"
    );
    let mut t = 0.0;
    run(&mut ctl, &mut plant, &mut t, 100); // settle the bias at zero setpoint
    for (yaw, pitch) in [(1e-6, 0.0), (-1e-6, 0.0), (0.0, 1e-6), (0.0, -1e-6)] {
        ctl.set_setpoint(
            Setpoint {
                yaw_nm: yaw,
                pitch_nm: pitch,
            },
            None,
        )
        .unwrap();
        let trace = run(&mut ctl, &mut plant, &mut t, 80);
        // trace[0] is the measurement of the stroke before the new command acted.
        let (axis, target) = if yaw != 0.0 { (0, yaw) } else { (1, pitch) };
        let from = if axis == 0 { trace[0].0 } else { trace[0].1 };
        let tol = 0.05 * target.abs() / (target - from).abs();
        let n = if axis == 0 {
            predicted_within(g_yaw, cfg.kp_yaw, cfg.ki_yaw_per_s, tol)
        } else {
            predicted_within(g_pitch, cfg.kp_pitch, cfg.ki_pitch_per_s, tol)
        };
        let values: Vec<f64> = trace[1..]
            .iter()
            .map(|v| if axis == 0 { v.0 } else { v.1 })
            .collect();
        let got = settled_after(&values, target);
        assert!(
            got.abs_diff(n) <= 1,
            "step to {target}: settled after {got} strokes, predicted {n}"
        );
        let last = trace.last().unwrap();
        assert!(
            (last.0 - yaw).abs() < 1e-9 && (last.1 - pitch).abs() < 1e-9,
            "no steady-state error: {last:?}"
        );
        let s = ctl.status();
        assert!(!s.saturated_yaw && !s.saturated_pitch);
        assert!(
            s.command.delta2_m.abs() <= cfg.control_limit_m
                && s.command.offset_m.abs() <= cfg.offset_limit_m
        );
    }
}

#[test]
fn closed_loop_on_the_model_steady_state_settles_within_five_percent() {
    // The paper's operating range (+-300 um) is widened to the grid by from_model itself; the
    // default grid (offset +-100 um, 21 points) builds from the paper's parameters as they are.
    let params = fly_model::FlyParams::paper();
    let opts = fly_model::SteadyOptions::default();
    let full = TorqueMap::from_model(&params, &ModelGrid::default(), &opts).unwrap();
    assert!(full.pitch.inputs_m().len() >= 15 && full.yaw.inputs_m().len() == 21);
    let mut plant_params = params;
    plant_params.operating.power_max_m = 415e-6;
    let grid = ModelGrid {
        control_points: 11,
        offset_points: 11,
        offset_max_m: 60e-6,
        ..ModelGrid::default()
    };
    let map = TorqueMap::from_model(&params, &grid, &opts).unwrap();
    assert!(map.source.starts_with("model"));
    let (lo, hi) = map.yaw.torque_range_nm();
    assert!(lo < -1.2e-6 && hi > 1.2e-6, "yaw reach {lo}..{hi}");
    let p = 0.5;
    let mut plant = LagPlant {
        truth: |c: &Command| {
            let sp = fly_model::DriveSetpoint {
                frequency_hz: 80.0,
                amplitude_m: 300e-6,
                offset_m: c.offset_m,
                delta2_m: c.delta2_m,
                delta3_m: c.delta3_m,
            };
            let a = fly_model::steady_state(&plant_params, &sp, &opts)
                .expect("model solves inside the map's range");
            (a.torque_yaw_nm, a.torque_pitch_nm)
        },
        p,
        y: (0.0, 0.0),
    };
    let cfg = Config::default();
    let mut ctl = Controller::new(cfg.clone(), map).unwrap();
    // The map is the model, so the gain is 1 up to interpolation; coupling is compensated by the map.
    let n = LoopModel {
        pole_per_stroke: p,
        gain: 1.0,
        delay_strokes: 0,
        stroke_period_s: T,
        kp: cfg.kp_yaw,
        ki_per_s: cfg.ki_yaw_per_s,
    }
    .settling_strokes(0.05)
    .unwrap();
    let mut t = 0.0;
    run(&mut ctl, &mut plant, &mut t, 40);
    for (yaw, pitch) in [(1e-6, 0.0), (-1e-6, 0.0), (0.0, 1e-6), (0.0, -1e-6)] {
        ctl.set_setpoint(
            Setpoint {
                yaw_nm: yaw,
                pitch_nm: pitch,
            },
            None,
        )
        .unwrap();
        let trace = run(&mut ctl, &mut plant, &mut t, 40);
        let (axis, target) = if yaw != 0.0 { (0, yaw) } else { (1, pitch) };
        let values: Vec<f64> = trace[1..]
            .iter()
            .map(|v| if axis == 0 { v.0 } else { v.1 })
            .collect();
        let got = settled_after(&values, target);
        assert!(
            got <= n + 2,
            "step to {target} N m: settled after {got} strokes, predicted {n}"
        );
        // The other axis is held within 5 % of the step size (cross-coupling compensated).
        let other: Vec<f64> = trace[n + 3..]
            .iter()
            .map(|v| if axis == 0 { v.1 - pitch } else { v.0 - yaw })
            .collect();
        assert!(
            other.iter().all(|e| e.abs() < 0.05e-6),
            "other axis drifted: {other:?}"
        );
    }
}

#[test]
fn anti_windup_bounds_the_integral_under_saturation() {
    let map = synthetic_map();
    let truth_map = map.clone();
    let mut plant = LagPlant {
        truth: move |c: &Command| truth_map.torques_at(c.delta2_m, c.offset_m),
        p: 0.5,
        y: (0.0, 0.0),
    };
    let cfg = Config::default();
    let mut ctl = Controller::new(cfg.clone(), map.clone()).unwrap();
    let mut t = 0.0;
    // 4 uN m is within the accepted range but beyond what the map reaches (about 1.5 uN m).
    ctl.set_setpoint(
        Setpoint {
            yaw_nm: 4e-6,
            pitch_nm: 0.0,
        },
        None,
    )
    .unwrap();
    let mut integrals = Vec::new();
    for _ in 0..300 {
        run(&mut ctl, &mut plant, &mut t, 1);
        let s = ctl.status();
        integrals.push(s.integral_yaw);
        assert!(
            s.command.delta2_m <= cfg.control_limit_m && s.command.delta3_m >= -cfg.control_limit_m
        );
    }
    let s = ctl.status();
    assert!(s.saturated_yaw && !s.saturated_pitch);
    assert_eq!(s.command.delta2_m, cfg.control_limit_m);
    assert!(integrals
        .iter()
        .all(|i| cfg.ki_yaw_per_s * i.abs() <= cfg.integral_limit_nm * (1.0 + 1e-12)));
    assert!(
        integrals[299] <= integrals[10] + 1e-18,
        "the integral stops growing: {} vs {}",
        integrals[299],
        integrals[10]
    );
    // Back inside the range: settles as from rest, no windup overshoot.
    ctl.set_setpoint(
        Setpoint {
            yaw_nm: 0.5e-6,
            pitch_nm: 0.0,
        },
        None,
    )
    .unwrap();
    let trace = run(&mut ctl, &mut plant, &mut t, 60);
    let values: Vec<f64> = trace[1..].iter().map(|v| v.0).collect();
    let n = LoopModel {
        pole_per_stroke: 0.5,
        gain: 1.0,
        delay_strokes: 0,
        stroke_period_s: T,
        kp: cfg.kp_yaw,
        ki_per_s: cfg.ki_yaw_per_s,
    }
    .settling_strokes(0.05)
    .unwrap();
    assert!(
        settled_after(&values, 0.5e-6) <= n + 3,
        "settled after {}",
        settled_after(&values, 0.5e-6)
    );
    assert!(!ctl.status().saturated_yaw);
}

#[test]
fn bad_setpoints_are_rejected_counted_and_ignored() {
    let mut ctl = Controller::new(Config::default(), synthetic_map()).unwrap();
    ctl.set_setpoint(
        Setpoint {
            yaw_nm: 1e-6,
            pitch_nm: -0.5e-6,
        },
        None,
    )
    .unwrap();
    let before = ctl.command();
    assert!(matches!(
        ctl.set_setpoint(
            Setpoint {
                yaw_nm: f64::NAN,
                pitch_nm: 0.0
            },
            None
        ),
        Err(SetpointError::NonFinite { axis: "yaw", .. })
    ));
    assert!(matches!(
        ctl.set_setpoint(
            Setpoint {
                yaw_nm: 0.0,
                pitch_nm: f64::INFINITY
            },
            None
        ),
        Err(SetpointError::NonFinite { axis: "pitch", .. })
    ));
    let err = ctl
        .set_setpoint(
            Setpoint {
                yaw_nm: 6e-6,
                pitch_nm: 0.0,
            },
            None,
        )
        .unwrap_err();
    assert_eq!(
        err,
        SetpointError::OutOfRange {
            axis: "yaw",
            value: 6e-6,
            max: 5e-6
        }
    );
    assert!(
        err.to_string().contains("yaw") && err.to_string().contains("0.000005"),
        "{err}"
    );
    let s = ctl.status();
    assert_eq!(s.setpoints_rejected, 3);
    assert_eq!((s.setpoint_yaw_nm, s.setpoint_pitch_nm), (1e-6, -0.5e-6));
    assert_eq!(ctl.command(), before);
    // Invalid and non-finite measurements are not used.
    assert!(ctl
        .update(&Measurement {
            stamp_s: 1.0,
            torque_yaw_nm: f64::NAN,
            torque_pitch_nm: 0.0,
            valid: true,
            command_stamp_ns: None,
        })
        .is_err());
    assert!(ctl
        .update(&Measurement {
            stamp_s: 1.0,
            torque_yaw_nm: 0.0,
            torque_pitch_nm: 0.0,
            valid: false,
            command_stamp_ns: None,
        })
        .is_err());
    assert_eq!(ctl.status().measurements_rejected, 2);
    assert_eq!(ctl.status().integral_yaw, 0.0);
}

#[test]
fn feedforward_inverts_the_map_and_open_loop_forwards_clamped() {
    let map = synthetic_map();
    let cfg = Config {
        mode: Mode::FeedforwardOnly,
        ..Config::default()
    };
    let mut ctl = Controller::new(cfg, map.clone()).unwrap();
    let cmd = ctl
        .set_setpoint(
            Setpoint {
                yaw_nm: 1e-6,
                pitch_nm: 0.5e-6,
            },
            None,
        )
        .unwrap();
    let (y, p) = map.torques_at(cmd.delta2_m, cmd.offset_m);
    assert!(
        (y - 1e-6).abs() < 2e-9 && (p - 0.5e-6).abs() < 2e-9,
        "{y} {p}"
    );
    assert_eq!(cmd.delta3_m, -cmd.delta2_m);
    ctl.update(&Measurement {
        stamp_s: 0.1,
        torque_yaw_nm: 0.0,
        torque_pitch_nm: 0.0,
        valid: true,
        command_stamp_ns: None,
    })
    .unwrap();
    assert_eq!(ctl.command(), cmd, "feedforward-only ignores the error");

    let mut ol = Controller::new(
        Config {
            mode: Mode::OpenLoop,
            ..Config::default()
        },
        map,
    )
    .unwrap();
    let asked = Command {
        delta2_m: 50e-6,
        delta3_m: -250e-6,
        offset_m: 30e-6,
    };
    let out = ol.forward(&asked).unwrap();
    assert_eq!(
        out,
        Command {
            delta2_m: 50e-6,
            delta3_m: -100e-6,
            offset_m: 30e-6
        }
    );
    assert!(ol.status().saturated_yaw && !ol.status().saturated_pitch);
    let out = ol
        .forward(&Command {
            delta2_m: 10e-6,
            delta3_m: 20e-6,
            offset_m: -5e-6,
        })
        .unwrap();
    assert_eq!(
        out,
        Command {
            delta2_m: 10e-6,
            delta3_m: 20e-6,
            offset_m: -5e-6
        },
        "unchanged inside the limits"
    );
    assert!(ol
        .forward(&Command {
            offset_m: f64::NAN,
            ..Command::default()
        })
        .is_err());
    assert_eq!(ol.command(), out);
    assert!(
        ctl.forward(&asked).is_err(),
        "forwarding needs open-loop mode"
    );
}

#[test]
fn loop_model_poles_match_its_simulated_decay() {
    let m = LoopModel {
        pole_per_stroke: 0.5,
        gain: 1.0,
        delay_strokes: 0,
        stroke_period_s: T,
        kp: 0.2,
        ki_per_s: 40.0,
    };
    let poles = m.poles();
    let radius = poles
        .iter()
        .map(|(re, im)| re.hypot(*im))
        .fold(0.0, f64::max);
    assert!(
        (radius - 0.4f64.sqrt()).abs() < 1e-12,
        "det = p - b kp = 0.4 for complex poles"
    );
    let n = m.settling_strokes(0.05).unwrap();
    // |e_k| <~ C r^k: the 5 % time is near ln(0.05) / ln(r) = 6.5 strokes.
    assert!((5..=9).contains(&n), "{n}");
    // The table in the core's module docs (the default gains).
    let d = fly_cores::controller::Config::default();
    let m = LoopModel {
        kp: d.kp_yaw,
        ki_per_s: d.ki_yaw_per_s,
        ..m
    };
    let table = [
        (0.2, [2, 9, 11, 12]),
        (0.35, [3, 11, 12, 13]),
        (0.5, [4, 13, 13, 14]),
        (0.65, [16, 16, 15, 16]),
    ];
    for (p, row) in table {
        let cells = [(0.8, 0), (1.0, 0), (1.2, 0), (1.0, 1)].map(|(gain, delay_strokes)| {
            LoopModel {
                pole_per_stroke: p,
                gain,
                delay_strokes,
                ..m
            }
            .settling_strokes(0.05)
            .unwrap()
        });
        assert_eq!(cells, row, "p = {p}");
    }
    let unstable = LoopModel { kp: 3.5, ..m };
    assert!(unstable.settling_strokes(0.05).is_none());
    let slower = LoopModel {
        delay_strokes: 1,
        ..m
    };
    assert!(slower.settling_strokes(0.05).unwrap() > n);
}

#[test]
fn config_errors_name_the_parameter() {
    let err = Controller::new(
        Config {
            ki_yaw_per_s: -1.0,
            ..Config::default()
        },
        synthetic_map(),
    )
    .unwrap_err();
    assert!(err.to_string().contains("ki_yaw_per_s"), "{err}");
    let err = Config {
        control_limit_m: 200e-6,
        ..Config::default()
    }
    .validate()
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("control_limit_m") && err.contains("0.00011"),
        "{err}"
    );
}

#[test]
fn default_gains_keep_margin_at_the_stands_two_stroke_delay() {
    // The gain margins the core's docs and config/stand.yaml state (p = 0.2 per stroke).
    let d = fly_cores::controller::Config::default();
    let model = |kp: f64, ki_per_s: f64, delay_strokes: usize| LoopModel {
        pole_per_stroke: 0.2,
        gain: 1.0,
        delay_strokes,
        stroke_period_s: T,
        kp,
        ki_per_s,
    };
    let new = [1, 2].map(|k| model(d.kp_yaw, d.ki_yaw_per_s, k).gain_margin());
    let old = [1, 2].map(|k| model(0.2, 40.0, k).gain_margin());
    assert!(
        (new[0] - 4.85).abs() <= 0.05 && (new[1] - 3.3).abs() <= 0.05,
        "{new:?}"
    );
    assert!(
        (old[0] - 1.95).abs() <= 0.05 && (old[1] - 1.25).abs() <= 0.05,
        "{old:?}"
    );
    // A gain just inside the margin settles, just outside does not.
    let m = model(d.kp_yaw, d.ki_yaw_per_s, 1);
    assert!(LoopModel {
        gain: new[0] - 0.05,
        ..m
    }
    .settling_strokes(0.05)
    .is_some());
    assert!(LoopModel {
        gain: new[0] + 0.05,
        ..m
    }
    .settling_strokes(0.05)
    .is_none());
}

/// Peak and end of a yaw step of 1 uN m through a plant that shows each command two strokes
/// later (the stand's loop delay), with an exact map and `step_hold_strokes` = `hold`.
fn step_peak_through_two_stroke_delay(hold: u32) -> (f64, f64) {
    let cfg = Config {
        step_hold_strokes: hold,
        ..Config::default()
    };
    let (trace, _) = step_through_delay(2, false, cfg);
    let peak = trace.iter().copied().fold(f64::MIN, f64::max);
    (peak, *trace.last().unwrap())
}

#[test]
fn the_step_hold_waits_out_the_loop_delay_instead_of_integrating_it() {
    // Without the hold the PI integrates the delay's error and overshoots an exact map's step.
    let (peak0, end0) = step_peak_through_two_stroke_delay(0);
    assert!(peak0 > 1.2e-6, "no hold: peak {peak0:e}");
    // With the default hold (the stand's two strokes) the exact map's step is taken as it is.
    let hold = Config::default().step_hold_strokes;
    assert_eq!(hold, 2);
    let (peak, end) = step_peak_through_two_stroke_delay(hold);
    assert!(peak < 1.01e-6, "hold {hold}: peak {peak:e}");
    for e in [end0, end] {
        assert!((e - 1e-6).abs() < 0.01e-6, "settles at the setpoint: {e:e}");
    }
}

/// A yaw step of 1 uN m through a plant that shows each command `delay` strokes later, each
/// stroke naming the command it ran under when `stamped`; returns the trace and the strokes
/// for which the status said the feedback was held.
fn step_through_delay(delay: usize, stamped: bool, cfg: Config) -> (Vec<f64>, usize) {
    let map = synthetic_map();
    let truth = map.clone();
    let mut ctl = Controller::new(cfg, map).unwrap();
    // Commands in flight with their stamps [ns]; the setpoint arrives at 1000 ns.
    let mut queue = std::collections::VecDeque::from(vec![(Command::default(), 500i64); delay]);
    let (mut t, mut clock) = (0.0, 1000i64);
    ctl.set_setpoint(
        Setpoint {
            yaw_nm: 1e-6,
            pitch_nm: 0.0,
        },
        stamped.then_some(clock),
    )
    .unwrap();
    let (mut trace, mut held) = (Vec::new(), 0);
    for _ in 0..60 {
        clock += 10;
        queue.push_back((ctl.command(), clock));
        let (shown, stamp) = queue.pop_front().unwrap();
        let (yaw, pitch) = truth.torques_at(shown.delta2_m, shown.offset_m);
        t += T;
        ctl.update(&Measurement {
            stamp_s: t,
            torque_yaw_nm: yaw,
            torque_pitch_nm: pitch,
            valid: true,
            command_stamp_ns: stamped.then_some(stamp),
        })
        .unwrap();
        held += ctl.status().feedback_held as usize;
        trace.push(yaw);
    }
    (trace, held)
}

#[test]
fn the_step_hold_waits_for_a_stroke_run_under_a_command_sent_after_the_step() {
    let peak = |v: &[f64]| v.iter().copied().fold(f64::MIN, f64::max);
    // Six strokes late: counting two measurements, the PI integrates four strokes of the old
    // command and overshoots; told which command each stroke ran under, it waits them out.
    let (counted, held_counted) = step_through_delay(6, false, Config::default());
    assert!(
        peak(&counted) > 1.2e-6,
        "counting: peak {:e}",
        peak(&counted)
    );
    assert_eq!(held_counted, 2);
    let (waited, held) = step_through_delay(6, true, Config::default());
    assert!(peak(&waited) < 1.01e-6, "waiting: peak {:e}", peak(&waited));
    // The first command sent after the step shows in the 7th stroke (that one is used).
    assert_eq!(held, 6);
    assert!((waited.last().unwrap() - 1e-6).abs() < 0.01e-6);
    // On time the count is the longer wait, so stamps change nothing.
    assert_eq!(
        step_through_delay(2, true, Config::default()),
        step_through_delay(2, false, Config::default())
    );
    // At most `step_hold_max_strokes`: then the feedback resumes whatever the strokes say.
    let cfg = Config {
        step_hold_max_strokes: 3,
        ..Config::default()
    };
    let (capped, held) = step_through_delay(6, true, cfg);
    assert_eq!(held, 3);
    assert!(peak(&capped) > peak(&waited));
}

#[test]
fn the_step_hold_cap_may_not_be_below_the_count() {
    let cfg = Config {
        step_hold_strokes: 4,
        step_hold_max_strokes: 3,
        ..Config::default()
    };
    let e = cfg.validate().unwrap_err().to_string();
    assert!(
        e.contains("step_hold_max_strokes") && e.contains("[4, 1000]"),
        "{e}"
    );
}

#[test]
fn an_accepted_setpoint_past_the_linkage_reach_is_commanded_inside_it_and_reported_saturated() {
    let cfg = Config {
        mode: Mode::FeedforwardOnly,
        ..Config::default()
    };
    let mut ctl = Controller::new(cfg.clone(), synthetic_map()).unwrap();
    let reach =
        |c: &Command| fly_model::reach::stand_reach(&cfg.linkage, c.delta2_m, c.delta3_m).unwrap();
    // Inside the map's range and the reach: no saturation.
    let c = ctl
        .set_setpoint(
            Setpoint {
                yaw_nm: 0.0,
                pitch_nm: -1e-6,
            },
            None,
        )
        .unwrap();
    assert!(reach(&c).contains(300e-6, c.offset_m), "{c:?}");
    assert!(!ctl.status().saturated_pitch && (c.offset_m + 34.66e-6).abs() < 0.1e-6);
    // A large yaw moves delta2 to +88 um, where -35 um of offset at 300 um is past the toggle
    // point: the offset stops at the reach and pitch reports saturation.
    let c = ctl
        .set_setpoint(
            Setpoint {
                yaw_nm: 1.6e-6,
                pitch_nm: -1e-6,
            },
            None,
        )
        .unwrap();
    let r = reach(&c);
    assert!(r.contains(300e-6, c.offset_m), "{c:?} {r:?}");
    assert!(c.delta2_m > 80e-6 && c.offset_m > -20e-6, "{c:?}");
    let s = ctl.status();
    assert!(s.saturated_pitch && !s.saturated_yaw, "{s:?}");
}
