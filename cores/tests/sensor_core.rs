//! Sensor core: step response against the second-order formulas, noise and drift statistics,
//! quantization, saturation flags, tare, determinism and input rejection.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

use fly_cores::torque_sensor::{Config, InputError, Reading, Sensor, WrenchSample};
use std::f64::consts::PI;

/// An ideal sensor (no noise, drift or visible quantization) at `rate_hz`, read at the instant.
fn ideal(rate_hz: f64, zeta: f64) -> Config {
    Config {
        average_over_period: false,
        sample_rate_hz: rate_hz,
        damping_ratio: zeta,
        torque_resolution_nm: 1e-15,
        torque_noise_std_nm: 0.0,
        torque_bias_walk_nm_per_sqrt_s: 0.0,
        lift_resolution_n: 1e-15,
        lift_noise_std_n: 0.0,
        lift_bias_walk_n_per_sqrt_s: 0.0,
        ..Config::default()
    }
}

/// Feeds `f(t)` as yaw (pitch = -yaw, lift = 10 yaw) at `input_hz` for `duration_s`.
fn drive(
    sensor: &mut Sensor,
    input_hz: f64,
    duration_s: f64,
    f: impl Fn(f64) -> f64,
) -> Vec<Reading> {
    let mut out = Vec::new();
    let n = (duration_s * input_hz).round() as usize;
    for i in 0..=n {
        let t = i as f64 / input_hz;
        let u = f(t);
        let s = WrenchSample {
            stamp_s: t,
            torque_yaw_nm: u,
            torque_pitch_nm: -u,
            lift_n: 10.0 * u,
        };
        sensor.push(&s, &mut out).expect("valid input");
    }
    out
}

/// Unit step response of the underdamped second-order system (independent closed form).
fn step_response(wn: f64, zeta: f64, t: f64) -> f64 {
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    1.0 - (-zeta * wn * t).exp()
        * ((wd * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * t).sin())
}

/// First time `y` crosses `level` upward, linearly interpolated between samples.
fn crossing(samples: &[(f64, f64)], level: f64) -> f64 {
    let i = samples.iter().position(|s| s.1 >= level).expect("crosses");
    let (a, b) = (samples[i - 1], samples[i]);
    a.0 + (level - a.1) / (b.1 - a.1) * (b.0 - a.0)
}

#[test]
fn step_response_matches_second_order_rise_and_overshoot() {
    for zeta in [0.3, 0.5, 0.7] {
        let mut sensor = Sensor::new(ideal(200_000.0, zeta)).unwrap();
        let step_at = 1e-3;
        let amp = 50e-6;
        let out = drive(&mut sensor, 200_000.0, 6e-3, |t| {
            if t >= step_at {
                amp
            } else {
                0.0
            }
        });
        let yaw: Vec<(f64, f64)> = out
            .iter()
            .map(|r| (r.stamp_s - step_at, r.torque_yaw_nm / amp))
            .collect();
        let wn = 2.0 * PI * 1000.0;
        // Overshoot and peak time: M = exp(-pi zeta / sqrt(1 - zeta^2)), t_p = pi / wd.
        let (t_peak, peak) = yaw
            .iter()
            .fold((0.0, f64::MIN), |m, s| if s.1 > m.1 { *s } else { m });
        let m_expected = (-PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
        assert!(
            (peak - 1.0 - m_expected).abs() < 2e-3,
            "zeta {zeta}: overshoot {} vs {m_expected}",
            peak - 1.0
        );
        let tp_expected = PI / (wn * (1.0 - zeta * zeta).sqrt());
        assert!(
            (t_peak - tp_expected).abs() < 10e-6,
            "zeta {zeta}: peak time {t_peak} vs {tp_expected}"
        );
        // 10-90 % rise time against the closed form (solved by bisection).
        let solve = |level: f64| {
            let (mut lo, mut hi) = (0.0, tp_expected);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if step_response(wn, zeta, mid) < level {
                    lo = mid
                } else {
                    hi = mid
                }
            }
            lo
        };
        let rise = crossing(&yaw, 0.9) - crossing(&yaw, 0.1);
        let rise_expected = solve(0.9) - solve(0.1);
        assert!(
            (rise / rise_expected - 1.0).abs() < 0.01,
            "zeta {zeta}: rise {rise} vs {rise_expected}"
        );
        // All three channels share the dynamics.
        let last = out.last().unwrap();
        assert!(
            (last.torque_pitch_nm + amp).abs() < 1e-3 * amp
                && (last.lift_n - 10.0 * amp).abs() < 1e-2 * amp
        );
    }
}

#[test]
fn a_reading_is_the_mean_of_the_output_over_its_period() {
    let cfg = Config {
        average_over_period: true,
        ..ideal(1000.0, 0.7)
    };
    let mut sensor = Sensor::new(cfg).unwrap();
    let (step_at, amp) = (1e-3, 50e-6);
    let out = drive(&mut sensor, 200_000.0, 6e-3, |t| {
        if t >= step_at {
            amp
        } else {
            0.0
        }
    });
    let wn = 2.0 * PI * 1000.0;
    // Simpson's rule over the period ending at each reading, on the closed form.
    let mean = |a: f64, b: f64| {
        let n = 2000;
        let h = (b - a) / n as f64;
        let f = |t: f64| {
            if t <= 0.0 {
                0.0
            } else {
                step_response(wn, 0.7, t)
            }
        };
        let inner: f64 = (1..n)
            .map(|i| f(a + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 })
            .sum();
        (f(a) + inner + f(b)) * h / 3.0 / (b - a)
    };
    assert_eq!(out.len(), 7);
    for r in &out[1..] {
        let t = r.stamp_s - step_at;
        let want = mean(t - 1e-3, t);
        assert!(
            (r.torque_yaw_nm / amp - want).abs() < 1e-9,
            "at {} s: {} vs {want}",
            r.stamp_s,
            r.torque_yaw_nm / amp
        );
    }
}

#[test]
fn averaging_keeps_content_near_the_rate_off_the_slow_means() {
    // 960 Hz read at 1 kHz folds onto 40 Hz (at 80 Hz strokes: half the stroke rate, a
    // stroke-to-stroke alternation of the cycle means). The period's mean puts a null near it.
    let amplitude = |average_over_period: bool| {
        let cfg = Config {
            average_over_period,
            ..ideal(1000.0, 0.7)
        };
        let mut sensor = Sensor::new(cfg).unwrap();
        let out = drive(&mut sensor, 100_000.0, 0.2, |t| {
            10e-6 * (2.0 * PI * 960.0 * t).sin()
        });
        out[50..]
            .iter()
            .map(|r| r.torque_yaw_nm.abs())
            .fold(0.0, f64::max)
    };
    let (point, averaged) = (amplitude(false), amplitude(true));
    // |H(960 Hz)| of the dynamics is ~0.74, the period mean's |sinc(0.96)| ~0.042.
    assert!(point > 5e-6, "point-sampled alias {point:e}");
    assert!(
        averaged < 0.06 * point,
        "averaged {averaged:e} vs point {point:e}"
    );
}

#[test]
fn output_rate_is_the_sensor_rate_whatever_the_input_rate() {
    let mut sensor = Sensor::new(Config::default()).unwrap();
    let out = drive(&mut sensor, 2000.0, 1.0, |_| 0.0);
    assert_eq!(out.len(), 1001, "1 kHz over [0, 1] s inclusive");
    for (i, r) in out.iter().enumerate() {
        assert!((r.stamp_s - i as f64 * 1e-3).abs() < 1e-12);
    }
    let mut sensor = Sensor::new(Config::default()).unwrap();
    assert_eq!(drive(&mut sensor, 10_000.0, 0.5, |_| 0.0).len(), 501);
}

#[test]
fn noise_std_matches_config_plus_quantization() {
    let cfg = Config {
        torque_bias_walk_nm_per_sqrt_s: 0.0,
        lift_bias_walk_n_per_sqrt_s: 0.0,
        seed: 7,
        ..Config::default()
    };
    let mut sensor = Sensor::new(cfg.clone()).unwrap();
    let out = drive(&mut sensor, 2000.0, 20.0, |_| 0.0);
    let std = |v: Vec<f64>| {
        let m = v.iter().sum::<f64>() / v.len() as f64;
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
    };
    let q = cfg.torque_resolution_nm;
    let expected = (cfg.torque_noise_std_nm.powi(2) + q * q / 12.0).sqrt();
    let s_yaw = std(out.iter().map(|r| r.torque_yaw_nm).collect());
    let s_pitch = std(out.iter().map(|r| r.torque_pitch_nm).collect());
    assert!(
        (s_yaw / expected - 1.0).abs() < 0.03,
        "yaw std {s_yaw} vs {expected}"
    );
    assert!(
        (s_pitch / expected - 1.0).abs() < 0.03,
        "pitch std {s_pitch} vs {expected}"
    );
    let ql = cfg.lift_resolution_n;
    let expected_l = (cfg.lift_noise_std_n.powi(2) + ql * ql / 12.0).sqrt();
    let s_lift = std(out.iter().map(|r| r.lift_n).collect());
    assert!(
        (s_lift / expected_l - 1.0).abs() < 0.03,
        "lift std {s_lift} vs {expected_l}"
    );
}

#[test]
fn bias_walk_increments_match_config() {
    let cfg = Config {
        torque_noise_std_nm: 0.0,
        torque_resolution_nm: 1e-15,
        torque_bias_walk_nm_per_sqrt_s: 50e-9,
        seed: 11,
        ..Config::default()
    };
    let mut sensor = Sensor::new(cfg.clone()).unwrap();
    let out = drive(&mut sensor, 1000.0, 20.0, |_| 1e-6);
    let inc: Vec<f64> = out
        .windows(2)
        .map(|w| w[1].torque_yaw_nm - w[0].torque_yaw_nm)
        .collect();
    let rms = (inc.iter().map(|x| x * x).sum::<f64>() / inc.len() as f64).sqrt();
    let expected = 50e-9 * (1e-3f64).sqrt();
    assert!(
        (rms / expected - 1.0).abs() < 0.03,
        "walk step {rms} vs {expected}"
    );
}

#[test]
fn readings_are_quantized_to_the_resolution() {
    let cfg = Config {
        torque_noise_std_nm: 0.0,
        torque_bias_walk_nm_per_sqrt_s: 0.0,
        ..Config::default()
    };
    let q = cfg.torque_resolution_nm;
    let mut sensor = Sensor::new(cfg).unwrap();
    // A slow ramp over 20 steps of the resolution.
    let out = drive(&mut sensor, 2000.0, 2.0, |t| t * 10.0 * q);
    let mut steps = Vec::new();
    for w in out.windows(2) {
        let d = w[1].torque_yaw_nm - w[0].torque_yaw_nm;
        if d != 0.0 {
            steps.push(d);
        }
    }
    for r in &out {
        let k = r.torque_yaw_nm / q;
        assert!(
            (k - k.round()).abs() < 1e-6,
            "{} is not a multiple of {q}",
            r.torque_yaw_nm
        );
    }
    assert!(
        steps.len() >= 19,
        "a ramp of 20 q shows each step: {}",
        steps.len()
    );
    assert!(
        steps.iter().all(|d| (d - q).abs() < 1e-6 * q),
        "every step is one resolution: {steps:?}"
    );
}

#[test]
fn saturation_clips_and_flags() {
    let cfg = Config::default();
    let mut sensor = Sensor::new(cfg.clone()).unwrap();
    let out = drive(&mut sensor, 2000.0, 0.1, |t| {
        if t > 0.05 {
            200e-6
        } else {
            0.0
        }
    });
    let late = out.last().unwrap();
    assert!((late.torque_yaw_nm - cfg.torque_range_nm).abs() < 1e-12);
    assert!((late.torque_pitch_nm + cfg.torque_range_nm).abs() < 1e-12);
    assert!(late.saturated_yaw && late.saturated_pitch && !late.saturated_lift);
    assert!(!out[10].saturated_yaw);
    let status = sensor.take_status();
    assert!(status.saturated_yaw && status.saturated_pitch && !status.saturated_lift);
    assert!(
        status.saturated_samples >= 40 && status.saturated_samples <= 50,
        "{}",
        status.saturated_samples
    );
    assert_eq!(status.samples_published, out.len() as u64);
    // Flags cover the time since the previous status.
    let mut more = Vec::new();
    sensor
        .push(
            &WrenchSample {
                stamp_s: 0.2,
                ..Default::default()
            },
            &mut more,
        )
        .unwrap();
    let _ = sensor.take_status();
    sensor
        .push(
            &WrenchSample {
                stamp_s: 0.3,
                ..Default::default()
            },
            &mut more,
        )
        .unwrap();
    assert!(!sensor.take_status().saturated_yaw);
}

#[test]
fn tare_zeroes_a_constant_bias() {
    let cfg = Config {
        initial_bias_yaw_nm: 20e-6,
        initial_bias_lift_n: -0.3e-3,
        seed: 3,
        ..Config::default()
    };
    let mut sensor = Sensor::new(cfg.clone()).unwrap();
    let mean =
        |r: &[Reading], f: fn(&Reading) -> f64| r.iter().map(f).sum::<f64>() / r.len() as f64;
    let before = drive(&mut sensor, 2000.0, 0.5, |_| 0.0);
    assert!((mean(&before, |r| r.torque_yaw_nm) - 20e-6).abs() < 50e-9);
    sensor.request_tare();
    assert!(sensor.take_status().tare_in_progress);
    let mut out = Vec::new();
    for i in 1001..=5000 {
        sensor
            .push(
                &WrenchSample {
                    stamp_s: i as f64 / 2000.0,
                    ..Default::default()
                },
                &mut out,
            )
            .unwrap();
    }
    let status = sensor.take_status();
    assert_eq!(status.tare_count, 1);
    assert!(!status.tare_in_progress);
    assert!(
        (status.tare_yaw_nm - 20e-6).abs() < 10e-9,
        "{}",
        status.tare_yaw_nm
    );
    let after = &out[cfg.tare_samples as usize..];
    assert!(
        mean(after, |r| r.torque_yaw_nm).abs() < 5e-9,
        "{}",
        mean(after, |r| r.torque_yaw_nm)
    );
    assert!(
        mean(after, |r| r.lift_n).abs() < 0.5e-6,
        "{}",
        mean(after, |r| r.lift_n)
    );
}

#[test]
fn same_seed_same_readings_other_seed_differs() {
    let run = |seed| {
        let mut s = Sensor::new(Config {
            seed,
            ..Config::default()
        })
        .unwrap();
        drive(&mut s, 2000.0, 0.2, |t| 1e-6 * (500.0 * t).sin())
            .iter()
            .map(|r| r.torque_yaw_nm.to_bits())
            .collect::<Vec<_>>()
    };
    assert_eq!(run(5), run(5));
    assert_ne!(run(5), run(6));
}

#[test]
fn bad_inputs_are_rejected_and_counted() {
    let mut sensor = Sensor::new(Config::default()).unwrap();
    let mut out = Vec::new();
    sensor
        .push(
            &WrenchSample {
                stamp_s: 0.01,
                ..Default::default()
            },
            &mut out,
        )
        .unwrap();
    let nan = WrenchSample {
        stamp_s: 0.02,
        torque_pitch_nm: f64::NAN,
        ..Default::default()
    };
    assert!(matches!(
        sensor.push(&nan, &mut out),
        Err(InputError::NonFinite {
            field: "torque_pitch_nm",
            ..
        })
    ));
    let old = WrenchSample {
        stamp_s: 0.005,
        ..Default::default()
    };
    assert_eq!(
        sensor.push(&old, &mut out),
        Err(InputError::OutOfOrder {
            stamp_s: 0.005,
            previous_s: 0.01
        })
    );
    assert_eq!(sensor.take_status().inputs_rejected, 2);
    let err = Config {
        damping_ratio: 0.0,
        ..Config::default()
    }
    .validate()
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("damping_ratio") && err.contains("0.05"),
        "{err}"
    );
    assert!(Sensor::new(Config {
        torque_resolution_nm: -1.0,
        ..Config::default()
    })
    .is_err());
}
