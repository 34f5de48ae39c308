//! Cost per controller update (one measurement per stroke) on a model-built 21 x 21 map.
#![allow(clippy::unwrap_used, clippy::expect_used)] // bench: not production code
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use fly_controller::core::{Config, Controller, Measurement, Setpoint};
use fly_controller::torque_map::{ModelGrid, TorqueMap};

fn bench(c: &mut Criterion) {
    let mut params = fly_model::FlyParams::paper();
    params.operating.power_max_m = 415e-6;
    let grid = ModelGrid {
        offset_max_m: 60e-6,
        ..ModelGrid::default()
    };
    let map = TorqueMap::from_model(&params, &grid, &fly_model::SteadyOptions::default()).unwrap();
    let mut ctl = Controller::new(Config::default(), map).unwrap();
    ctl.set_setpoint(
        Setpoint {
            yaw_nm: 1e-6,
            pitch_nm: -0.5e-6,
        },
        None,
    )
    .unwrap();
    let mut k = 0u64;
    c.bench_function("controller update", |b| {
        b.iter(|| {
            k += 1;
            let y = 0.9e-6 + 0.1e-6 * ((k % 7) as f64 / 7.0);
            let m = Measurement {
                stamp_s: k as f64 / 80.0,
                torque_yaw_nm: y,
                torque_pitch_nm: -0.4e-6,
                valid: true,
                command_stamp_ns: None,
            };
            black_box(ctl.update(&m).unwrap());
        })
    });
    c.bench_function("torque map from model (21 + 21 steady states)", |b| {
        b.iter(|| {
            black_box(
                TorqueMap::from_model(&params, &grid, &fly_model::SteadyOptions::default())
                    .unwrap(),
            )
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
