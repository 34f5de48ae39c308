//! CDR cost per message: generated types (what nodes use) and the dynamic codec (tools).
//! A plain timing loop (no extra dependencies): `cargo bench -p fly_msgs --bench codec`.
//! Prints the median over 15 batches of the time per call.
#![allow(clippy::unwrap_used, clippy::expect_used)] // bench: not production code

use std::hint::black_box;
use std::time::Instant;

use fly_msgs::dynamic::{self, EchoOptions};
use fly_msgs::fly::ActuatorSamples;
use fly_msgs::sensor_msgs::JointState;
use fly_msgs::{decode, encode, RosMessage};

fn measure(name: &str, mut f: impl FnMut()) {
    // Size a batch to about 20 ms, then time 15 batches.
    let mut n = 1u64;
    loop {
        let t = Instant::now();
        for _ in 0..n {
            f();
        }
        if t.elapsed().as_secs_f64() > 0.02 {
            break;
        }
        n *= 2;
    }
    let mut per_call: Vec<f64> = (0..15)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..n {
                f();
            }
            t.elapsed().as_secs_f64() / n as f64
        })
        .collect();
    per_call.sort_by(f64::total_cmp);
    println!("{name:<42} {:>9.3} us", per_call[7] * 1e6);
}

fn main() {
    let js = JointState {
        name: [
            "left_stroke",
            "right_stroke",
            "left_rotation",
            "right_rotation",
        ]
        .map(String::from)
        .to_vec(),
        position: vec![0.5, -0.5, 0.1, -0.1],
        velocity: vec![100.0, -100.0, 10.0, -10.0],
        ..Default::default()
    };
    let js_bytes = encode(&js).expect("encode");
    let samples = ActuatorSamples {
        delta1_m: vec![1e-4; 100],
        delta2_m: vec![2e-5; 100],
        delta3_m: vec![-2e-5; 100],
        ..Default::default()
    };
    let s_bytes = encode(&samples).expect("encode");
    let v = dynamic::decode(JointState::TYPE_NAME, &js_bytes).expect("decode");
    println!(
        "JointState: {} bytes, ActuatorSamples(100): {} bytes",
        js_bytes.len(),
        s_bytes.len()
    );
    measure("JointState encode (static)", || {
        black_box(encode(black_box(&js)).ok());
    });
    measure("JointState decode (static)", || {
        black_box(decode::<JointState>(black_box(&js_bytes)).ok());
    });
    measure("ActuatorSamples(100) encode (static)", || {
        black_box(encode(black_box(&samples)).ok());
    });
    measure("ActuatorSamples(100) decode (static)", || {
        black_box(decode::<ActuatorSamples>(black_box(&s_bytes)).ok());
    });
    measure("JointState decode (dynamic)", || {
        black_box(dynamic::decode(JointState::TYPE_NAME, black_box(&js_bytes)).ok());
    });
    measure("JointState echo text (dynamic)", || {
        black_box(dynamic::echo_text(black_box(&v), &EchoOptions::default()));
    });
}
