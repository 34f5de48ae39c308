//! Measures the margin `fly_model::reach::REACH_MARGIN_M` needs: drives the model as the stand's
//! drive does (10 kHz samples, amplitude ramped at 1 mm/s, offset at 10 mm/s) toward commands
//! whose lower extreme offset - amplitude lies `m` above eq. (1)'s toggle point (margin 0), at
//! 1-200 Hz, delta2 = delta3 over +-110 um, both presets, and prints per `m` how many runs the
//! model failed (the wing past the singularity).
//!
//! `cargo run --release -p fly_model --example reach_sweep`
#![allow(clippy::unwrap_used, clippy::expect_used)] // example: not production code
use fly_model::{reach, step, ActuatorInput, FlyParams, FlyState};

/// Runs delta1 = offset(t) + amplitude(t) sin(2 pi f t) from equilibrium at `from`, ramping
/// toward each leg's (amplitude, offset) for its seconds; false at the first model failure.
fn run(p: &FlyParams, f: f64, d2: f64, from: (f64, f64), legs: &[((f64, f64), f64)]) -> bool {
    let fs = 10_000.0;
    let dt = 1.0 / fs;
    let (mut a, mut o) = from;
    let mut s = match FlyState::at_equilibrium(
        p,
        &ActuatorInput {
            delta1_m: o,
            delta2_m: d2,
            delta3_m: d2,
        },
    ) {
        Ok(s) => s,
        Err(_) => return false,
    };
    let mut phase: f64 = 0.0;
    for &(to, secs) in legs {
        for _ in 0..(secs * fs) as usize {
            a += (to.0 - a).clamp(-1e-3 * dt, 1e-3 * dt);
            o += (to.1 - o).clamp(-10e-3 * dt, 10e-3 * dt);
            let input = ActuatorInput {
                delta1_m: o + a * phase.sin(),
                delta2_m: d2,
                delta3_m: d2,
            };
            if step(p, &mut s, &input, dt).is_err() {
                return false;
            }
            phase = (phase + std::f64::consts::TAU * f * dt).rem_euclid(std::f64::consts::TAU);
        }
    }
    true
}

fn main() {
    let freqs = [
        1.0, 20.0, 40.0, 55.0, 60.0, 65.0, 70.0, 75.0, 80.0, 85.0, 90.0, 100.0, 120.0, 150.0, 200.0,
    ];
    let d2s_um = [-110.0, -100.0, -50.0, 0.0, 50.0, 100.0, 110.0];
    let amps_um = [
        0.0, 25.0, 50.0, 100.0, 150.0, 200.0, 250.0, 300.0, 350.0, 400.0,
    ];
    println!("preset amp_um: largest failing margin_um (bisection to 1 um over f, delta2) at f_hz/delta2_um");
    for preset in ["paper", "fig9"] {
        let p = FlyParams::preset(preset).expect("preset");
        for &au in &amps_um {
            let amp = au * 1e-6;
            let mut worst = (-1.0f64, String::new());
            for &d2u in &d2s_um {
                let d2 = d2u * 1e-6;
                let lo = reach::reach(&p.linkage, d2, d2, 0.0, 0.0)
                    .expect("reach")
                    .power_min_m;
                let ok_at = |m_um: f64| {
                    let offset = lo + m_um * 1e-6 + amp;
                    if offset.abs() + amp > 415e-6 {
                        return None;
                    }
                    Some(freqs.iter().all(|&f| {
                        // Offset first, then the amplitude ramps; amplitude first, then the offset.
                        run(&p, f, d2, (0.0, offset), &[((amp, offset), 0.6)])
                            && (amp == 0.0
                                || run(
                                    &p,
                                    f,
                                    d2,
                                    (0.0, 0.0),
                                    &[((amp, 0.0), 0.6), ((amp, offset), 0.4)],
                                ))
                    }))
                };
                // Largest failing margin by bisection on [0, 160] um (failing at 0).
                let (mut bad, mut good) = (0.0, 160.0);
                match ok_at(good) {
                    Some(true) => {}
                    _ => {
                        continue;
                    }
                }
                while good - bad > 1.0 {
                    let mid = 0.5 * (bad + good);
                    match ok_at(mid) {
                        Some(false) => bad = mid,
                        Some(true) => good = mid,
                        None => break,
                    }
                }
                if bad > worst.0 {
                    worst = (bad, format!("{d2u}"));
                }
            }
            println!("{preset} {au:5}: {:6.1} at delta2 {}", worst.0, worst.1);
        }
    }
}
