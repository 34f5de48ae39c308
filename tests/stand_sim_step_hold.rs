//! The step hold on the stand's pure cores when strokes reach the controller late (a loaded
//! stand: the estimator or the link behind by a few strokes). Counting measurements, the
//! feedback integrates strokes that ran before the step's command reached the drive and
//! overshoots; waiting for a stroke that ran under a command sent after the step does not.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod stand_sim;

use fly_cores::controller::torque_map::{ModelGrid, TorqueMap};
use fly_cores::controller::{Config, Controller, Setpoint};
use stand_sim::{Backlog, StandSim, STEPS};

const HOLD: usize = 60;

/// Worst overshoot over the steps as a fraction of the step, and RMS error (yaw and pitch) [N m].
fn steps(backlog: &mut Backlog) -> (f64, f64) {
    let fly = fly_model::FlyParams::paper();
    let map = TorqueMap::from_model(&fly, &ModelGrid::default(), &Default::default()).unwrap();
    let mut sim = StandSim::new(fly, 5);
    let mut ctl = Controller::new(Config::default(), map).unwrap();
    let (mut worst, mut e2, mut n) = (0.0f64, 0.0, 0usize);
    let mut prev = (0.0, 0.0);
    for (yaw_nm, pitch_nm) in STEPS {
        let got = sim.closed_loop_late(&mut ctl, Setpoint { yaw_nm, pitch_nm }, HOLD, backlog);
        let (k, from, to) = if yaw_nm != prev.0 {
            (0, prev.0, yaw_nm)
        } else {
            (1, prev.1, pitch_nm)
        };
        for s in got
            .iter()
            .filter(|s| s.valid && s.torque_yaw_nm.is_finite())
        {
            let y = [s.torque_yaw_nm, s.torque_pitch_nm][k];
            if to != from {
                worst = worst.max((y - to) / (to - from));
            }
            e2 += (s.torque_yaw_nm - yaw_nm).powi(2) + (s.torque_pitch_nm - pitch_nm).powi(2);
            n += 1;
        }
        prev = (yaw_nm, pitch_nm);
    }
    (worst, (e2 / n as f64).sqrt())
}

#[test]
fn a_late_stroke_stream_does_not_wind_up_the_step() {
    let mut rms = Vec::new();
    for late in [0, 2, 4] {
        let (count_os, count_rms) = steps(&mut Backlog::new(late, false));
        let (stamp_os, stamp_rms) = steps(&mut Backlog::new(late, true));
        eprintln!(
            "strokes {late} late: counting, overshoot {:.0} % and RMS {:.3e} N m; waiting for the command, {:.0} % and {:.3e} N m",
            100.0 * count_os,
            count_rms,
            100.0 * stamp_os,
            stamp_rms
        );
        assert!(
            stamp_rms <= 1.01 * count_rms,
            "{late} late: {stamp_rms} vs {count_rms}"
        );
        rms.push((late, count_os, stamp_os, stamp_rms));
    }
    let (_, _, on_time_os, on_time_rms) = rms[0];
    let (_, count_os, stamp_os, stamp_rms) = rms[2];
    // Four strokes late, counting winds the integral up (the scenario still shows the problem)...
    assert!(count_os > 0.4, "counting overshoot {count_os}");
    // ...waiting for the command does not: about as on time.
    assert!(
        stamp_os < 0.25 && stamp_os < on_time_os + 0.1,
        "overshoot {stamp_os}"
    );
    assert!(
        stamp_rms < 1.1 * on_time_rms,
        "RMS {stamp_rms} vs {on_time_rms} on time"
    );
}
