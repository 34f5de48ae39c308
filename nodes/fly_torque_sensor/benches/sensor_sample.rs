//! Cost per input sample (plant at 2 kHz into the default 1 kHz sensor: one reading per 2 inputs).
#![allow(clippy::unwrap_used, clippy::expect_used)] // bench: not production code
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use fly_torque_sensor::core::{Config, Sensor, WrenchSample};

fn bench(c: &mut Criterion) {
    let mut sensor = Sensor::new(Config::default()).unwrap();
    let mut out = Vec::with_capacity(16);
    let mut i = 0u64;
    c.bench_function("torque_sensor push 1 input sample", |b| {
        b.iter(|| {
            let t = i as f64 / 2000.0;
            i += 1;
            let u = 1e-6 * (500.0 * t).sin();
            let s = WrenchSample {
                stamp_s: t,
                torque_yaw_nm: u,
                torque_pitch_nm: -u,
                lift_n: 1e-3,
            };
            sensor.push(&s, &mut out).unwrap();
            out.clear();
            black_box(&out);
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
