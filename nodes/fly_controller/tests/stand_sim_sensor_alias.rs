//! The torque sensor's period averaging on the stand's pure cores: read at the instant, the
//! sensor's ~1 kHz band folds onto the per-stroke torque means (at 80 Hz strokes and 1 kHz
//! readings, onto half the stroke rate: alternate strokes read high and low); the period's mean
//! (`average_over_period`, the default) keeps it off. Figures quoted in docs/nodes.md.

mod support;

use fly_torque_sensor::core::{Config, Sensor};
use support::stand_sim::{point, StandSim};

/// Mean and standard deviation over 60 settled strokes of the pitch torque [N m], noise off.
fn pitch_over_strokes(frequency_hz: f64, average_over_period: bool) -> (f64, f64) {
    let mut sim = StandSim::new(fly_model::FlyParams::preset("fig9").unwrap(), 3);
    sim.sensor = Sensor::new(Config {
        average_over_period,
        torque_noise_std_nm: 0.0,
        torque_bias_walk_nm_per_sqrt_s: 0.0,
        ..Config::default()
    })
    .unwrap();
    let cmd = point(frequency_hz, 30e-6, 40e-6, 40e-6);
    let got = sim.open_loop(&cmd, 100);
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
    for f in [80.0, 90.0] {
        let (m0, point_sd) = pitch_over_strokes(f, false);
        let (m1, mean_sd) = pitch_over_strokes(f, true);
        eprintln!(
            "{f} Hz: pitch over strokes {:.4} +- {:.4} mN mm read at the instant, {:.4} +- {:.4} averaged",
            m0 * 1e6,
            point_sd * 1e6,
            m1 * 1e6,
            mean_sd * 1e6
        );
        // The means agree (the average has unit DC gain)...
        assert!((m0 - m1).abs() < 0.002e-6, "{f} Hz: {m0:e} vs {m1:e}");
        // ...the stroke-to-stroke spread shrinks.
        assert!(mean_sd < 0.6 * point_sd, "{f} Hz: {mean_sd:e} vs {point_sd:e}");
    }
    // At 80 Hz the alternation is most of the spread.
    let (_, point_sd) = pitch_over_strokes(80.0, false);
    let (_, mean_sd) = pitch_over_strokes(80.0, true);
    assert!(point_sd > 0.02e-6 && mean_sd < 0.3 * point_sd);
}
