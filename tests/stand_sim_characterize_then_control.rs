//! Issue #7's "characterize, then control" on the stand's pure cores: the stand's fly is the
//! `fig9` preset, the controller's prior map the `paper` model's; a torque map measured on the
//! stand (differential yaw sweep and offset pitch sweep, as `config/experiments/default.yaml`)
//! tracks torque steps better than the prior: as a feedforward alone by a wide margin (all
//! strokes and settled), in closed loop slightly over all strokes (the PI corrects the prior).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod stand_sim;

use fly_cores::controller::torque_map::{Curve, Differential, ModelGrid, TorqueMap};
use fly_cores::controller::{Config, Controller, Mode, Setpoint};
use stand_sim::{point, StandSim, STEPS};

const HOLD: usize = 60;
const SETTLED: usize = 20;

/// The measured map: 11-point differential and offset sweeps, 40 strokes to settle, 30 measured.
fn characterize(sim: &mut StandSim) -> TorqueMap {
    let axis = |max: f64| -> Vec<f64> { (0..11).map(|i| -max + max * i as f64 / 5.0).collect() };
    let (us, offs) = (axis(100e-6), axis(50e-6));
    let yaw_sweep: Vec<(f64, f64)> = us
        .iter()
        .map(|&u| sim.measure(&point(80.0, 0.0, u, -u), 40, 30))
        .collect();
    let pitch_sweep: Vec<(f64, f64)> = offs
        .iter()
        .map(|&o| sim.measure(&point(80.0, o, 0.0, 0.0), 40, 30))
        .collect();
    let col = |v: &[(f64, f64)], k: usize| -> Vec<f64> {
        v.iter().map(|t| if k == 0 { t.0 } else { t.1 }).collect()
    };
    TorqueMap {
        differential: Differential::Antisymmetric,
        frequency_hz: 80.0,
        amplitude_m: 300e-6,
        yaw: Curve::new("yaw", us.clone(), col(&yaw_sweep, 0)).expect("yaw sweep monotone"),
        pitch: Curve::new("pitch", offs.clone(), col(&pitch_sweep, 1))
            .expect("pitch sweep monotone"),
        pitch_from_control: Some(Curve::coupling("c", us, col(&yaw_sweep, 1)).unwrap()),
        yaw_from_offset: Some(Curve::coupling("c", offs, col(&pitch_sweep, 0)).unwrap()),
        source: "measured on the simulated stand".into(),
    }
}

/// RMS tracking error (yaw and pitch combined) over all strokes and over the settled window.
fn track(sim: &mut StandSim, map: TorqueMap, mode: Mode) -> (f64, f64) {
    let cfg = Config {
        mode,
        ..Config::default()
    };
    let mut ctl = Controller::new(cfg, map).unwrap();
    let (mut all, mut settled) = (Vec::new(), Vec::new());
    for (yaw_nm, pitch_nm) in STEPS {
        let got = sim.closed_loop(&mut ctl, Setpoint { yaw_nm, pitch_nm }, HOLD);
        for (k, s) in got.iter().enumerate() {
            if !(s.valid && s.torque_yaw_nm.is_finite()) {
                continue;
            }
            let e2 = (s.torque_yaw_nm - yaw_nm).powi(2) + (s.torque_pitch_nm - pitch_nm).powi(2);
            all.push(e2);
            if k >= HOLD - SETTLED {
                settled.push(e2);
            }
        }
    }
    let rms = |v: &[f64]| (v.iter().sum::<f64>() / v.len() as f64).sqrt();
    (rms(&all), rms(&settled))
}

#[test]
fn a_measured_map_tracks_better_than_the_prior_model_when_the_fly_differs() {
    let fly = fly_model::FlyParams::preset("fig9").unwrap();
    let prior = TorqueMap::from_model(
        &fly_model::FlyParams::paper(),
        &ModelGrid::default(),
        &Default::default(),
    )
    .unwrap();
    let mut sim = StandSim::new(fly, 3);
    let measured = characterize(&mut sim);
    // The prior is off: the fly's yaw per differential displacement is ~30 % above the paper's.
    let g = measured.yaw.torque_at(60e-6) / prior.yaw.torque_at(60e-6);
    assert!((1.15..1.5).contains(&g), "yaw gain fly / prior {g}");

    let (ff_prior, ff_measured) = (
        track(&mut sim, prior.clone(), Mode::FeedforwardOnly),
        track(&mut sim, measured.clone(), Mode::FeedforwardOnly),
    );
    let (cl_prior, cl_measured) = (
        track(&mut sim, prior, Mode::ClosedLoop),
        track(&mut sim, measured, Mode::ClosedLoop),
    );
    eprintln!(
        "feedforward only: prior {ff_prior:?} / measured {ff_measured:?}; closed loop: prior {cl_prior:?} / measured {cl_measured:?} (all, settled) [N m]"
    );
    // The map alone: the measured one leaves a fraction of the prior's settled error.
    assert!(
        ff_measured.1 < 0.4 * ff_prior.1,
        "{ff_measured:?} vs {ff_prior:?}"
    );
    assert!(
        ff_measured.0 < 0.8 * ff_prior.0,
        "{ff_measured:?} vs {ff_prior:?}"
    );
    // With feedback the PI corrects the prior's error within ~15 strokes once the step hold has
    // passed, so the measured map gains little over all strokes (the two strokes of loop delay
    // dominate both), and settled both sit at the noise floor.
    assert!(
        cl_measured.0 < cl_prior.0,
        "{cl_measured:?} vs {cl_prior:?}"
    );
    assert!(
        cl_measured.1 < 1.2 * cl_prior.1,
        "{cl_measured:?} vs {cl_prior:?}"
    );
    // And closed loop with the measured map settles to the noise floor (< 5 % of the steps).
    assert!(cl_measured.1 < 0.05e-6, "{cl_measured:?}");
}
