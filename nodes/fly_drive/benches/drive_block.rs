//! Cost of one drive block (100 samples at 10 kHz, all channels ramping).
#![allow(clippy::unwrap_used, clippy::expect_used)] // bench: not production code
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use fly_drive::core::{Config, Drive, DriveCommand, SampleBlock};

fn bench(c: &mut Criterion) {
    let mut drive = Drive::new(Config {
        watchdog_timeout_s: 1e3,
        ..Config::default()
    })
    .unwrap();
    let mut out = SampleBlock::default();
    let mut t = 0.0;
    let mut k = 0u64;
    c.bench_function("drive step_block 100 samples", |b| {
        b.iter(|| {
            // A new command every block keeps every ramp moving.
            k += 1;
            let d = if k.is_multiple_of(2) { 80e-6 } else { -80e-6 };
            drive
                .apply_command(t, &DriveCommand::all(80.0 + d * 1e5, 300e-6, d, d, -d))
                .unwrap();
            drive.step_block_into(t, 100, 10_000.0, &mut out).unwrap();
            t += 0.01;
            black_box(&out);
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
