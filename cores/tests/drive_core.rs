//! Drive core: limits under adversarial commands, ramps without steps, continuous phase,
//! exact watchdog timing, gapless indices, rejection of bad commands.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

use fly_cores::drive::{CommandError, Config, Drive, DriveCommand, RunState, SampleBlock};
use fly_model::params::Linkage;
use fly_model::reach::stand_reach;
use std::f64::consts::TAU;

/// A linkage whose reach holds everything Table I allows (L4 longer, L1 longer than the
/// paper's): the tests of Table I's limits alone run on it.
fn roomy() -> Linkage {
    Linkage {
        l1_m: 600e-6,
        l2_m: 300e-6,
        l3_m: 300e-6,
        l4_m: 800e-6,
    }
}

const FS: f64 = 10_000.0;
const DT: f64 = 1.0 / FS;

/// xorshift64*: a seeded test RNG.
struct Rng(u64);
impl Rng {
    fn next_f64(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
}

fn run(drive: &mut Drive, t: &mut f64, n: usize) -> SampleBlock {
    let b = drive.step_block(*t, n, FS).expect("valid block");
    *t += n as f64 * DT;
    b
}

/// A value a hostile sender might put in a field: sane, huge, negative, NaN or infinite.
fn hostile(rng: &mut Rng, scale: f64) -> f64 {
    match (rng.next_f64() * 10.0) as u32 {
        0 => f64::NAN,
        1 => f64::INFINITY,
        2 => -1e9,
        3 => rng.range(-100.0, 100.0) * scale,
        _ => rng.range(-2.0, 2.0) * scale,
    }
}

#[test]
fn limits_and_slew_hold_under_adversarial_commands() {
    adversarial(roomy());
}

#[test]
fn adversarial_commands_never_take_the_paper_linkage_past_its_reach() {
    adversarial(fly_model::FlyParams::paper().linkage);
}

/// Hostile commands: every sample within Table I, the slew and ramp rates, and the linkage's
/// reach (eq. (1) short of its toggle point by the stated margin).
fn adversarial(linkage: Linkage) {
    let cfg = Config {
        control_limit_m: 110e-6,
        linkage,
        power_limit_m: 415e-6,
        watchdog_timeout_s: 0.05,
        ..Config::default()
    };
    let mut drive = Drive::new(cfg.clone()).unwrap();
    let mut rng = Rng(0x5EED_1234);
    let mut t = 0.0;
    let (mut prev1, mut prev2, mut prev3) = (0.0f64, 0.0f64, 0.0f64);
    let eps = 1e-15;
    // Largest per-sample change of delta1: sinusoid slope plus both ramps.
    let max_d1_step = TAU * cfg.frequency_max_hz * cfg.power_limit_m * DT
        + (cfg.amplitude_rate_m_per_s + cfg.offset_rate_m_per_s) * DT
        + 1e-12;
    let mut accepted = 0u64;
    let mut rejected = 0u64;
    let mut prev_state = drive.snapshot(0.0);
    for _ in 0..3000 {
        let cmd = DriveCommand {
            fields: (rng.next_f64() * 40.0) as u8,
            power_frequency_hz: hostile(&mut rng, 150.0),
            power_amplitude_m: hostile(&mut rng, 300e-6),
            power_offset_m: hostile(&mut rng, 200e-6),
            delta2_m: hostile(&mut rng, 100e-6),
            delta3_m: hostile(&mut rng, 100e-6),
        };
        match drive.apply_command(t, &cmd) {
            Ok(_) => accepted += 1,
            Err(_) => rejected += 1,
        }
        let n = 1 + (rng.next_f64() * 150.0) as usize;
        let b = run(&mut drive, &mut t, n);
        for i in 0..n {
            let (d1, d2, d3) = (b.delta1_m[i], b.delta2_m[i], b.delta3_m[i]);
            assert!(d1.abs() <= cfg.power_limit_m + eps, "delta1 {d1}");
            let r = stand_reach(&cfg.linkage, d2, d3).unwrap();
            assert!(
                r.power_min_m - eps <= d1 && d1 <= r.power_max_m + eps,
                "delta1 {d1} past the reach {r:?} at delta2 {d2}, delta3 {d3}"
            );
            assert!(d2.abs() <= cfg.control_limit_m + eps && d3.abs() <= cfg.control_limit_m + eps);
            assert!(
                (d2 - prev2).abs() <= cfg.control_slew_m_per_s * DT + eps,
                "delta2 stepped"
            );
            assert!(
                (d3 - prev3).abs() <= cfg.control_slew_m_per_s * DT + eps,
                "delta3 stepped"
            );
            assert!(
                (d1 - prev1).abs() <= max_d1_step,
                "delta1 stepped by {}",
                d1 - prev1
            );
            (prev1, prev2, prev3) = (d1, d2, d3);
        }
        let s = drive.snapshot(t);
        let p = s.present;
        assert!(p.power_amplitude_m >= 0.0);
        assert!(p.power_amplitude_m + p.power_offset_m.abs() <= cfg.power_limit_m + eps);
        assert!((cfg.frequency_min_hz..=cfg.frequency_max_hz).contains(&p.power_frequency_hz));
        let q = prev_state.present;
        let span = n as f64 * DT;
        assert!(
            (p.power_frequency_hz - q.power_frequency_hz).abs()
                <= cfg.frequency_rate_hz_per_s * span + 1e-9
        );
        assert!(
            (p.power_amplitude_m - q.power_amplitude_m).abs()
                <= cfg.amplitude_rate_m_per_s * span + eps
        );
        assert!(
            (p.power_offset_m - q.power_offset_m).abs() <= cfg.offset_rate_m_per_s * span + eps
        );
        let tg = s.target;
        assert!(tg.power_amplitude_m + tg.power_offset_m.abs() <= cfg.power_limit_m + eps);
        let r = stand_reach(&cfg.linkage, tg.delta2_m, tg.delta3_m).unwrap();
        assert!(
            r.contains((tg.power_amplitude_m - eps).max(0.0), tg.power_offset_m)
                || r.contains(0.0, tg.power_offset_m),
            "target {tg:?} past the reach {r:?}"
        );
        let here = stand_reach(&cfg.linkage, p.delta2_m, p.delta3_m).unwrap();
        assert!(
            here.contains((p.power_amplitude_m - 1e-12).max(0.0), p.power_offset_m),
            "present {p:?} past the reach {here:?}"
        );
        prev_state = s;
    }
    let s = drive.snapshot(t);
    assert_eq!(s.commands_accepted, accepted);
    assert_eq!(s.commands_rejected, rejected);
    assert!(
        accepted > 500 && rejected > 500,
        "the mix exercises both paths: {accepted} / {rejected}"
    );
}

#[test]
fn amplitude_ramps_linearly_without_step() {
    let cfg = Config::default();
    let mut drive = Drive::new(cfg.clone()).unwrap();
    let mut t = 0.0;
    drive
        .apply_command(0.0, &DriveCommand::all(80.0, 300e-6, 0.0, 0.0, 0.0))
        .unwrap();
    // 300 um at 1 mm/s takes 0.3 s = 3000 samples.
    for k in 1..=40 {
        run(&mut drive, &mut t, 100);
        let a = drive.snapshot(t).present.power_amplitude_m;
        let expected = (k as f64 * 100.0 * DT * cfg.amplitude_rate_m_per_s).min(300e-6);
        assert!((a - expected).abs() < 1e-12, "block {k}: {a} vs {expected}");
        drive
            .apply_command(
                t,
                &DriveCommand {
                    fields: DriveCommand::SET_AMPLITUDE,
                    power_amplitude_m: 300e-6,
                    ..Default::default()
                },
            )
            .unwrap();
    }
}

/// The default drive with a watchdog that does not trip within these runs (1 s).
fn patient() -> Config {
    Config {
        watchdog_timeout_s: 1.0,
        ..Config::default()
    }
}

#[test]
fn phase_is_continuous_across_frequency_changes() {
    let mut drive = Drive::new(patient()).unwrap();
    let mut t = 0.0;
    drive
        .apply_command(0.0, &DriveCommand::all(50.0, 300e-6, 0.0, 0.0, 0.0))
        .unwrap();
    run(&mut drive, &mut t, 5000);
    let mut samples = Vec::new();
    for k in 0..40 {
        let f = if k % 2 == 0 { 150.0 } else { 60.0 };
        drive
            .apply_command(
                t,
                &DriveCommand {
                    fields: DriveCommand::SET_FREQUENCY,
                    power_frequency_hz: f,
                    ..Default::default()
                },
            )
            .unwrap();
        samples.extend(run(&mut drive, &mut t, 250).delta1_m);
    }
    // With amplitude held, each sample step is bounded by the sinusoid's slope at the present frequency.
    let bound = TAU * 150.0 * 300e-6 * DT * 1.0001;
    let worst = samples
        .windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .fold(0.0, f64::max);
    assert!(worst <= bound, "largest step {worst} > {bound}");
    // Exact waveform: delta1 = A sin(phase), phase the running sum of 2 pi f dt.
    let mut drive2 = Drive::new(patient()).unwrap();
    drive2
        .apply_command(0.0, &DriveCommand::all(100.0, 300e-6, 0.0, 0.0, 0.0))
        .unwrap();
    let mut t2 = 0.0;
    run(&mut drive2, &mut t2, 3000); // amplitude and frequency reach their targets
    let b = run(&mut drive2, &mut t2, 1000);
    // Phase of the first sample from the first two: sin p0 and sin(p0 + w) give cos p0.
    let w = TAU * 100.0 * DT;
    let (s0, s1) = (b.delta1_m[0] / 300e-6, b.delta1_m[1] / 300e-6);
    let phase0 = s0.atan2((s1 - s0 * w.cos()) / w.sin());
    for (i, d) in b.delta1_m.iter().enumerate() {
        let expect = 300e-6 * (phase0 + TAU * 100.0 * DT * i as f64).sin();
        assert!((d - expect).abs() < 1e-9, "sample {i}: {d} vs {expect}");
    }
}

#[test]
fn combined_amplitude_and_offset_stay_within_power_limit_while_ramping() {
    let cfg = Config {
        watchdog_timeout_s: 10.0,
        linkage: roomy(),
        ..Config::default()
    };
    let mut drive = Drive::new(cfg.clone()).unwrap();
    let mut t = 0.0;
    drive
        .apply_command(0.0, &DriveCommand::all(80.0, 400e-6, 0.0, 0.0, 0.0))
        .unwrap();
    run(&mut drive, &mut t, 5000);
    // Ask for a large offset while the amplitude still holds most of the range: the offset gets the room left.
    let out = drive
        .apply_command(
            t,
            &DriveCommand {
                fields: DriveCommand::SET_OFFSET,
                power_offset_m: -300e-6,
                ..Default::default()
            },
        )
        .unwrap();
    assert!(out.limited);
    let s = drive.snapshot(t);
    assert!(
        (s.target.power_offset_m - -15e-6).abs() < 1e-12,
        "{}",
        s.target.power_offset_m
    );
    // Both set: the amplitude yields; during the ramp amplitude + |offset| never passes the limit.
    drive
        .apply_command(
            t,
            &DriveCommand {
                fields: DriveCommand::SET_AMPLITUDE | DriveCommand::SET_OFFSET,
                power_amplitude_m: 300e-6,
                power_offset_m: 300e-6,
                ..Default::default()
            },
        )
        .unwrap();
    let s = drive.snapshot(t);
    assert!((s.target.power_amplitude_m - 115e-6).abs() < 1e-12);
    assert!(drive.snapshot(t).limited);
    for _ in 0..100 {
        let b = run(&mut drive, &mut t, 100);
        assert!(b.delta1_m.iter().all(|d| d.abs() <= cfg.power_limit_m));
        let p = drive.snapshot(t).present;
        assert!(p.power_amplitude_m + p.power_offset_m.abs() <= cfg.power_limit_m + 1e-15);
    }
    let p = drive.snapshot(t).present;
    assert!(
        (p.power_offset_m - 300e-6).abs() < 1e-12,
        "offset {}",
        p.power_offset_m
    );
    assert!(
        (p.power_amplitude_m - 115e-6).abs() < 1e-12,
        "amplitude {}",
        p.power_amplitude_m
    );
}

#[test]
fn watchdog_trips_at_the_first_sample_past_the_timeout() {
    let cfg = Config {
        watchdog_timeout_s: 0.5,
        ..Config::default()
    };
    let mut drive = Drive::new(cfg.clone()).unwrap();
    let mut t = 0.0;
    run(&mut drive, &mut t, 100);
    assert_eq!(drive.run_state(), RunState::Idle);
    // Command between two samples: the trip time 0.01234 + 0.5 falls 0.6 samples past sample 5123.
    drive
        .apply_command(
            0.01234,
            &DriveCommand::all(80.0, 300e-6, 20e-6, 50e-6, -50e-6),
        )
        .unwrap();
    run(&mut drive, &mut t, 5000); // up to t = 0.51 (sample 5099 is the last)
    assert_eq!(drive.run_state(), RunState::Running);
    run(&mut drive, &mut t, 24); // samples 5100..=5123 (t <= 0.5123)
    assert_eq!(
        drive.run_state(),
        RunState::Running,
        "sample 5123 at 0.5123 s is not yet past 0.51234 s"
    );
    let before = drive.snapshot(t).present;
    run(&mut drive, &mut t, 1); // sample 5124 at 0.5124 s
    assert_eq!(drive.run_state(), RunState::Safe);
    let s = drive.snapshot(t);
    assert_eq!(s.target.power_amplitude_m, 0.0);
    assert_eq!(
        (
            s.target.delta2_m,
            s.target.delta3_m,
            s.target.power_offset_m
        ),
        (0.0, 0.0, 0.0)
    );
    // The trip sample already ramps toward neutral: one slew step, no jump.
    assert!((s.present.delta2_m - (before.delta2_m - cfg.control_slew_m_per_s * DT)).abs() < 1e-15);
    // Ramps reach neutral (amplitude 300 um at 1 mm/s: 0.3 s), and SAFE stays without commands.
    let b = run(&mut drive, &mut t, 4000);
    assert_eq!(drive.run_state(), RunState::Safe);
    assert!(b.delta1_m[3000..].iter().all(|d| *d == 0.0));
    assert!(b.delta2_m[3000..]
        .iter()
        .chain(&b.delta3_m[3000..])
        .all(|d| *d == 0.0));
    // A rejected command does not leave SAFE; an accepted one does.
    assert!(drive
        .apply_command(
            t,
            &DriveCommand {
                fields: DriveCommand::SET_DELTA2,
                delta2_m: f64::NAN,
                ..Default::default()
            }
        )
        .is_err());
    run(&mut drive, &mut t, 10);
    assert_eq!(drive.run_state(), RunState::Safe);
    drive
        .apply_command(
            t,
            &DriveCommand {
                fields: DriveCommand::SET_DELTA2,
                delta2_m: 10e-6,
                ..Default::default()
            },
        )
        .unwrap();
    assert_eq!(drive.run_state(), RunState::Running);
    let s = drive.snapshot(t);
    assert_eq!(
        s.target.power_amplitude_m, 0.0,
        "fields not in the command keep their safe values"
    );
    assert_eq!(s.target.delta2_m, 10e-6);
}

#[test]
fn commands_keep_the_watchdog_fed() {
    let mut drive = Drive::new(Config {
        watchdog_timeout_s: 0.5,
        ..Config::default()
    })
    .unwrap();
    let mut t = 0.0;
    for _ in 0..100 {
        drive
            .apply_command(t, &DriveCommand::all(80.0, 300e-6, 0.0, 0.0, 0.0))
            .unwrap();
        run(&mut drive, &mut t, 4900); // 0.49 s between commands
        assert_eq!(drive.run_state(), RunState::Running);
    }
    assert!((drive.snapshot(t).command_age_s - 0.49).abs() < 1e-9);
}

#[test]
fn bad_commands_are_rejected_and_counted() {
    let mut drive = Drive::new(Config::default()).unwrap();
    let nan = DriveCommand {
        fields: DriveCommand::SET_OFFSET,
        power_offset_m: f64::NAN,
        ..Default::default()
    };
    match drive.apply_command(0.0, &nan) {
        Err(CommandError::NonFinite {
            field: "power_offset_m",
            value,
        }) => assert!(value.is_nan()),
        other => panic!("expected a NaN rejection, got {other:?}"),
    }
    let inf = DriveCommand {
        fields: DriveCommand::SET_ALL,
        delta3_m: f64::NEG_INFINITY,
        ..DriveCommand::all(80.0, 1e-4, 0.0, 0.0, 0.0)
    };
    assert_eq!(
        drive.apply_command(0.0, &inf),
        Err(CommandError::NonFinite {
            field: "delta3_m",
            value: f64::NEG_INFINITY
        })
    );
    assert_eq!(
        drive.apply_command(0.0, &DriveCommand::default()),
        Err(CommandError::NoFields)
    );
    assert_eq!(
        drive.apply_command(
            0.0,
            &DriveCommand {
                fields: 0x21,
                ..Default::default()
            }
        ),
        Err(CommandError::UnknownFields { fields: 0x21 })
    );
    // A NaN in a field the command does not set is ignored.
    let partial = DriveCommand {
        fields: DriveCommand::SET_DELTA2,
        delta2_m: 5e-6,
        delta3_m: f64::NAN,
        ..Default::default()
    };
    assert!(drive.apply_command(0.0, &partial).is_ok());
    let s = drive.snapshot(0.0);
    assert_eq!((s.commands_accepted, s.commands_rejected), (1, 4));
    assert_eq!(s.state, RunState::Running);
    let msg = CommandError::NonFinite {
        field: "delta3_m",
        value: f64::INFINITY,
    }
    .to_string();
    assert!(msg.contains("delta3_m") && msg.contains("inf"), "{msg}");
}

#[test]
fn over_limit_commands_are_clamped_and_flagged() {
    let mut drive = Drive::new(Config {
        linkage: roomy(),
        ..Config::default()
    })
    .unwrap();
    let out = drive
        .apply_command(0.0, &DriveCommand::all(500.0, 1.0, 0.0, 200e-6, -200e-6))
        .unwrap();
    assert!(out.limited);
    let s = drive.snapshot(0.0);
    assert!(s.limited);
    assert_eq!(s.target.power_frequency_hz, 200.0);
    assert_eq!(s.target.power_amplitude_m, 415e-6);
    assert_eq!((s.target.delta2_m, s.target.delta3_m), (100e-6, -100e-6));
    let out = drive
        .apply_command(0.0, &DriveCommand::all(80.0, 300e-6, 10e-6, 50e-6, 0.0))
        .unwrap();
    assert!(!out.limited && !drive.snapshot(0.0).limited);
}

#[test]
fn commands_past_the_linkage_reach_are_clamped_into_it_and_flagged() {
    let mut drive = Drive::new(Config::default()).unwrap();
    let l = drive.config().linkage;
    // What the controller sent for a -4 uN m pitch setpoint, and a -400 um offset (Table I
    // allows both).
    for (cmd, offset_kept) in [
        (
            DriveCommand::all(80.0, 300e-6, -65e-6, 100e-6, 100e-6),
            true,
        ),
        (DriveCommand::all(80.0, 0.0, -400e-6, 100e-6, 0.0), false),
        (DriveCommand::all(80.0, 415e-6, 0.0, 0.0, 0.0), true),
    ] {
        let out = drive.apply_command(0.0, &cmd).unwrap();
        assert!(out.reach_limited && out.limited, "{cmd:?}");
        let s = drive.snapshot(0.0);
        assert!(s.reach_limited && s.limited);
        let tg = s.target;
        let r = stand_reach(&l, tg.delta2_m, tg.delta3_m).unwrap();
        assert!(
            r.contains(tg.power_amplitude_m, tg.power_offset_m),
            "{tg:?} {r:?}"
        );
        assert_eq!(
            tg.power_offset_m == cmd.power_offset_m,
            offset_kept,
            "{tg:?}"
        );
        assert_eq!(s.reach, stand_reach(&l, 0.0, 0.0).unwrap(), "present reach");
    }
    assert_eq!(drive.snapshot(0.0).reach_clamps, 3);
    // An offset-only command: the offset yields, the amplitude stays.
    drive
        .apply_command(0.0, &DriveCommand::all(80.0, 300e-6, 0.0, 100e-6, 100e-6))
        .unwrap();
    let out = drive
        .apply_command(
            0.0,
            &DriveCommand {
                fields: DriveCommand::SET_OFFSET,
                power_offset_m: -65e-6,
                ..Default::default()
            },
        )
        .unwrap();
    let tg = drive.snapshot(0.0).target;
    assert!(
        out.reach_limited && tg.power_amplitude_m == 300e-6,
        "{tg:?}"
    );
    assert!(
        tg.power_offset_m > -65e-6 && tg.power_offset_m < 0.0,
        "{tg:?}"
    );
    // Inside the reach: not flagged.
    let out = drive
        .apply_command(0.0, &DriveCommand::all(80.0, 300e-6, 0.0, 100e-6, -100e-6))
        .unwrap();
    assert!(!out.reach_limited && !out.limited);
    assert!(!drive.snapshot(0.0).reach_limited);
}

#[test]
fn the_present_values_wait_at_the_reach_while_the_control_channels_slew() {
    // 340 um at delta2 = -100 um; then 250 um at delta2 = +100 um with a -55 um offset: both
    // reachable, but not on the way, as the amplitude ramps down slowly (1 mm/s) and the
    // offset and delta2 fast.
    let cfg = Config {
        watchdog_timeout_s: 10.0,
        ..Config::default()
    };
    let mut drive = Drive::new(cfg.clone()).unwrap();
    let l = cfg.linkage;
    let mut t = 0.0;
    drive
        .apply_command(0.0, &DriveCommand::all(80.0, 340e-6, 0.0, -100e-6, -100e-6))
        .unwrap();
    run(&mut drive, &mut t, 6000);
    let before = drive.snapshot(t).reach_held_samples;
    drive
        .apply_command(t, &DriveCommand::all(80.0, 250e-6, -55e-6, 100e-6, 100e-6))
        .unwrap();
    assert!(!drive.snapshot(t).reach_limited, "the target is reachable");
    let b = run(&mut drive, &mut t, 3000);
    for i in 0..b.delta1_m.len() {
        let r = stand_reach(&l, b.delta2_m[i], b.delta3_m[i]).unwrap();
        assert!(r.power_min_m <= b.delta1_m[i] + 1e-15, "sample {i}: {r:?}");
    }
    let s = drive.snapshot(t);
    assert!(s.reach_held_samples > before, "the ramps were held");
    assert_eq!(s.present.delta2_m, 100e-6, "and arrive: {:?}", s.present);
    assert!((s.present.power_offset_m + 55e-6).abs() < 1e-12);
    assert!((s.present.power_amplitude_m - 250e-6).abs() < 1e-12);
}

#[test]
fn sample_indices_are_gapless_and_runs_deterministic() {
    let run_once = || {
        let mut drive = Drive::new(Config::default()).unwrap();
        drive
            .apply_command(0.0, &DriveCommand::all(80.0, 300e-6, 30e-6, 60e-6, -60e-6))
            .unwrap();
        let mut t = 0.0;
        let mut next = 0;
        let mut all = Vec::new();
        for n in [100, 1, 37, 100, 0, 250] {
            let b = run(&mut drive, &mut t, n);
            assert_eq!(b.first_index, next);
            assert_eq!(b.delta1_m.len(), n);
            next += n as u64;
            all.extend(b.delta1_m);
        }
        assert_eq!(drive.snapshot(t).samples_emitted, next);
        all
    };
    let a = run_once();
    let b = run_once();
    assert_eq!(
        a.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        b.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    );
}

#[test]
fn config_errors_name_the_parameter_and_range() {
    assert!(Config::default().validate().is_ok());
    let bad = Config {
        control_limit_m: 120e-6,
        ..Config::default()
    };
    let err = bad.validate().unwrap_err().to_string();
    assert!(
        err.contains("control_limit_m") && err.contains("0.00012") && err.contains("0.00011"),
        "{err}"
    );
    let bad = Config {
        frequency_min_hz: 300.0,
        ..Config::default()
    };
    assert!(bad
        .validate()
        .unwrap_err()
        .to_string()
        .contains("frequency_min_hz"));
    let bad = Config {
        watchdog_timeout_s: f64::NAN,
        ..Config::default()
    };
    assert!(Drive::new(bad)
        .unwrap_err()
        .to_string()
        .contains("watchdog_timeout_s"));
    let mut drive = Drive::new(Config::default()).unwrap();
    assert!(drive.step_block(0.0, 10, 0.0).is_err());
    assert!(drive.step_block(f64::NAN, 10, FS).is_err());
}

/// `hold_safe` (what `launch` asks for when the recorder fails): SAFE at once, targets neutral,
/// the outputs ramp there, and every later command (the controller keeps sending) is rejected
/// and counted, so the drive stays SAFE.
#[test]
fn a_held_drive_goes_safe_and_refuses_every_command() {
    let mut drive = Drive::new(Config::default()).unwrap();
    let mut t = 0.0;
    let cmd = DriveCommand::all(80.0, 300e-6, 20e-6, 50e-6, -50e-6);
    drive.apply_command(t, &cmd).unwrap();
    run(&mut drive, &mut t, 2000);
    assert_eq!(drive.run_state(), RunState::Running);
    drive.hold_safe("recorder failed");
    assert_eq!(drive.run_state(), RunState::Safe);
    assert_eq!(drive.held(), Some("recorder failed"));
    for _ in 0..50 {
        let e = drive.apply_command(t, &cmd).unwrap_err();
        assert!(matches!(e, CommandError::HeldSafe { .. }), "{e}");
        assert!(e.to_string().contains("recorder failed"), "{e}");
        run(&mut drive, &mut t, 100);
    }
    let s = drive.snapshot(t);
    assert_eq!(s.state, RunState::Safe);
    assert_eq!(s.commands_rejected, 50);
    assert_eq!(s.present.power_amplitude_m, 0.0, "{s:?}");
    assert_eq!((s.present.delta2_m, s.present.delta3_m), (0.0, 0.0));
    assert_eq!(s.present.power_offset_m, 0.0);
}
