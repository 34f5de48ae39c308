//! Investigation runs of the pure stand chain (tests/stand_sim/mod.rs).
#![allow(clippy::unwrap_used, clippy::expect_used)] // example: not production code
#[path = "../tests/stand_sim/mod.rs"]
mod stand_sim;
use stand_sim::*;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let what = args.get(1).map(String::as_str).unwrap_or("quasi");
    let preset = args.get(2).map(String::as_str).unwrap_or("paper");
    let params = fly_model::FlyParams::preset(preset).expect("preset");
    match what {
        "quasi" => {
            let mut sim = StandSim::new(params, 1);
            let d2: f64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(100e-6);
            let f: f64 = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(1.0);
            let secs: f64 = args.get(5).and_then(|s| s.parse().ok()).unwrap_or(8.0);
            let mut all = Vec::new();
            while sim.now_s() < secs {
                sim.command(&point(f, 0.0, d2, 0.0));
                all.extend(sim.block());
            }
            for s in all.iter().filter(|s| s.stamp_s > 0.5) {
                println!(
                    "cycle {} t {:.3} f {:.3} valid {} left max {:.2} min {:.2} total {:.2} deg",
                    s.cycle,
                    s.stamp_s,
                    s.frequency_hz,
                    s.valid,
                    s.left.max_rad.to_degrees(),
                    s.left.min_rad.to_degrees(),
                    s.left.total_rad.to_degrees()
                );
            }
            let mut p = params;
            p.operating.control_max_m = 110e-6;
            let c = fly_model::steady_state(
                &p,
                &fly_model::DriveSetpoint {
                    frequency_hz: f,
                    amplitude_m: 300e-6,
                    offset_m: 0.0,
                    delta2_m: d2,
                    delta3_m: 0.0,
                },
                &Default::default(),
            )
            .expect("steady");
            println!(
                "model steady: left max {:.2} min {:.2} total {:.2}",
                c.left.max_rad.to_degrees(),
                c.left.min_rad.to_degrees(),
                c.left.total_rad.to_degrees()
            );
        }
        "loop" => {
            // Characterize the stand's fly, then the same steps with a prior map and the measured one.
            let prior = args.get(3).map(String::as_str).unwrap_or("paper");
            let kp: f64 = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(0.2);
            let ki: f64 = args.get(5).and_then(|s| s.parse().ok()).unwrap_or(40.0);
            let mode = args.get(6).map(String::as_str).unwrap_or("closed");
            let mut sim = StandSim::new(params, 1);
            let n = 11;
            let axis = |max: f64| -> Vec<f64> {
                (0..n)
                    .map(|i| -max + 2.0 * max * i as f64 / (n - 1) as f64)
                    .collect()
            };
            let us = axis(100e-6);
            let offs = axis(50e-6);
            let (mut uy, mut up, mut oy, mut op) = (vec![], vec![], vec![], vec![]);
            for &u in &us {
                let (y, p) = sim.measure(&point(80.0, 0.0, u, -u), 60, 40);
                uy.push(y);
                up.push(p);
            }
            for &o in &offs {
                let (y, p) = sim.measure(&point(80.0, o, 0.0, 0.0), 60, 40);
                oy.push(y);
                op.push(p);
            }
            use fly_cores::controller::torque_map::*;
            let measured = TorqueMap {
                differential: Differential::Antisymmetric,
                frequency_hz: 80.0,
                amplitude_m: 300e-6,
                yaw: Curve::new("yaw", us.clone(), uy.clone()).expect("yaw monotone"),
                pitch: Curve::new("pitch", offs.clone(), op.clone()).expect("pitch monotone"),
                pitch_from_control: Some(Curve::coupling("c", us.clone(), up.clone()).unwrap()),
                yaw_from_offset: Some(Curve::coupling("c", offs.clone(), oy.clone()).unwrap()),
                source: "sim".into(),
            };
            let model = TorqueMap::from_model(
                &fly_model::FlyParams::preset(prior).unwrap(),
                &ModelGrid::default(),
                &Default::default(),
            )
            .unwrap();
            for (i, u) in us.iter().enumerate() {
                let (my, mp) = model.torques_at(*u, 0.0);
                println!(
                    "u {:6.1} um: yaw meas {:.4} model {:.4} | pitch meas {:.4} model {:.4} uN m",
                    u * 1e6,
                    uy[i] * 1e6,
                    my * 1e6,
                    up[i] * 1e6,
                    mp * 1e6
                );
            }
            for (i, o) in offs.iter().enumerate() {
                let (my, mp) = model.torques_at(0.0, *o);
                println!(
                    "off {:6.1} um: pitch meas {:.4} model {:.4} | yaw meas {:.4} model {:.4} uN m",
                    o * 1e6,
                    op[i] * 1e6,
                    mp * 1e6,
                    oy[i] * 1e6,
                    my * 1e6
                );
            }
            let steps = STEPS;
            for (name, map) in [("model", model), ("measured", measured)] {
                let cfg = fly_cores::controller::Config {
                    mode: if mode == "ff" {
                        fly_cores::controller::Mode::FeedforwardOnly
                    } else {
                        fly_cores::controller::Mode::ClosedLoop
                    },
                    kp_yaw: kp,
                    kp_pitch: kp,
                    ki_yaw_per_s: ki,
                    ki_pitch_per_s: ki,
                    ..Default::default()
                };
                let mut ctl = fly_cores::controller::Controller::new(cfg, map).unwrap();
                let (mut all, mut set) = (vec![], vec![]);
                let mut trace = String::new();
                for (k, &(y, p)) in steps.iter().enumerate() {
                    let got = sim.closed_loop(
                        &mut ctl,
                        fly_cores::controller::Setpoint {
                            yaw_nm: y,
                            pitch_nm: p,
                        },
                        60,
                    );
                    for (j, s) in got.iter().enumerate() {
                        if !(s.valid && s.torque_yaw_nm.is_finite()) {
                            continue;
                        }
                        let e = ((s.torque_yaw_nm - y), (s.torque_pitch_nm - p));
                        all.push(e);
                        if j >= 40 {
                            set.push(e);
                        }
                        if k == 1 && j < 16 {
                            trace.push_str(&format!("{:.3} ", s.torque_yaw_nm * 1e6));
                        }
                    }
                }
                let rms = |v: &[(f64, f64)], f: fn(&(f64, f64)) -> f64| {
                    (v.iter().map(|e| f(e).powi(2)).sum::<f64>() / v.len() as f64).sqrt() * 1e6
                };
                println!("{name}: rms all yaw {:.4} pitch {:.4} | settled yaw {:.4} pitch {:.4} uN m | yaw step trace {trace}", rms(&all, |e| e.0), rms(&all, |e| e.1), rms(&set, |e| e.0), rms(&set, |e| e.1));
            }
        }
        _ => eprintln!("usage: stand_sim quasi|loop [preset]"),
    }
}
