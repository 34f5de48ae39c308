//! The torque sensor's period averaging on the stand's pure cores: read at the instant, the
//! sensor's ~1 kHz band folds onto the per-stroke torque means (at 80 Hz strokes and 1 kHz
//! readings, onto half the stroke rate: alternate strokes read high and low); the period's mean
//! (`average_over_period`, the default) keeps most of it off. How much folds depends on where
//! the sample grid falls on the strokes, so the grid is moved over one half sample period (the
//! pattern's period). Figures quoted in docs/nodes.md.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod stand_sim;

use fly_cores::torque_sensor::{Config, Sensor};
use stand_sim::{point, StandSim};

/// Mean and standard deviation over 60 settled strokes of the pitch torque [N m], noise off,
/// the sensor's grid moved by `shift_s`.
fn pitch_over_strokes(frequency_hz: f64, average_over_period: bool, shift_s: f64) -> (f64, f64) {
    let mut sim = StandSim::new(fly_model::FlyParams::preset("fig9").unwrap(), 3);
    sim.sensor = Sensor::new(Config {
        average_over_period,
        torque_noise_std_nm: 0.0,
        torque_bias_walk_nm_per_sqrt_s: 0.0,
        ..Config::default()
    })
    .unwrap();
    sim.sensor_shift_s = shift_s;
    let got = sim.open_loop(&point(frequency_hz, -30e-6, 0.0, 0.0), 100);
    let p: Vec<f64> = got[40..]
        .iter()
        .filter(|s| s.valid)
        .map(|s| s.torque_pitch_nm)
        .collect();
    let m = p.iter().sum::<f64>() / p.len() as f64;
    let sd = (p.iter().map(|x| (x - m).powi(2)).sum::<f64>() / p.len() as f64).sqrt();
    (m, sd)
}

#[test]
fn period_averaging_keeps_the_sensor_band_off_the_stroke_means() {
    let shifts: Vec<f64> = (0..5).map(|k| k as f64 * 1e-4).collect();
    for f in [80.0, 90.0] {
        let mut sds = [Vec::new(), Vec::new()];
        for &shift in &shifts {
            let (m0, point_sd) = pitch_over_strokes(f, false, shift);
            let (m1, mean_sd) = pitch_over_strokes(f, true, shift);
            // The means agree (the period mean has unit DC gain).
            assert!(
                (m0 - m1).abs() < 0.003e-6,
                "{f} Hz, shift {shift}: {m0:e} vs {m1:e}"
            );
            sds[0].push(point_sd);
            sds[1].push(mean_sd);
        }
        let range = |v: &[f64]| {
            let (lo, hi) = v
                .iter()
                .fold((f64::MAX, 0.0f64), |a, &x| (a.0.min(x), a.1.max(x)));
            (lo * 1e6, hi * 1e6)
        };
        let avg = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let (p, a) = (range(&sds[0]), range(&sds[1]));
        eprintln!(
            "{f} Hz: pitch spread over strokes {:.4}-{:.4} mN mm read at the instant, {:.4}-{:.4} averaged",
            p.0, p.1, a.0, a.1
        );
        // The stroke-to-stroke spread shrinks, on average over the grid's placements and at
        // its worst.
        assert!(avg(&sds[1]) < 0.75 * avg(&sds[0]), "{f} Hz: {:?}", sds);
        assert!(a.1 < 0.8 * p.1, "{f} Hz: {:?}", sds);
    }
}
