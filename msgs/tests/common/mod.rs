//! Shared test helpers: deterministic filled values of any registered type.

#![allow(dead_code)]

use fly_msgs::dynamic::Value;
use fly_msgs::spec::{BaseType, MsgSpec, Multiplicity, Primitive};

/// A small deterministic generator (xorshift), so the filled values differ per field.
pub struct Rng(pub u64);
impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
}

fn filled_element(base: &BaseType, rng: &mut Rng) -> Value {
    let r = rng.next();
    match base {
        BaseType::Primitive(p) => match p {
            Primitive::Bool => Value::Bool(r % 2 == 1),
            Primitive::Byte => Value::Byte(r as u8),
            // f32-representable values so that widening keeps them exact.
            Primitive::Float32 => Value::Float(((r % 2001) as f64 - 1000.0) * 0.125),
            Primitive::Float64 => Value::Float(((r % 2_000_001) as f64 - 1e6) * 1.1e-7),
            p => {
                let (lo, hi) = p.int_range().unwrap();
                let span = (hi - lo) as u128 + 1;
                let v = lo + ((r as u128 % span) as i128);
                if lo < 0 {
                    Value::Int(v as i64)
                } else {
                    Value::UInt(v as u64)
                }
            }
        },
        BaseType::String { .. } => Value::String(format!("s{}", r % 1000)),
        BaseType::Nested(n) => filled(fly_msgs::lookup(n).unwrap().spec(), rng),
    }
}

pub fn filled(spec: &MsgSpec, rng: &mut Rng) -> Value {
    Value::Message(
        spec.fields
            .iter()
            .map(|f| {
                let v = match f.multiplicity {
                    Multiplicity::Single => filled_element(&f.base, rng),
                    Multiplicity::Array(n) => {
                        Value::Array((0..n).map(|_| filled_element(&f.base, rng)).collect())
                    }
                    _ => {
                        let n = rng.next() % 4;
                        Value::Array((0..n).map(|_| filled_element(&f.base, rng)).collect())
                    }
                };
                (f.name.clone(), v)
            })
            .collect(),
    )
}

/// The venv python of scripts/python-env (created on first use).
pub fn python() -> std::path::PathBuf {
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/python-env");
    let out = std::process::Command::new(&script)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", script.display()));
    assert!(
        out.status.success(),
        "{} failed: {}",
        script.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    std::path::PathBuf::from(String::from_utf8_lossy(&out.stdout).trim())
}

/// Runs `tests/python/<script>` with `input` as JSON on stdin; returns its JSON stdout.
pub fn run_python<T: serde::de::DeserializeOwned>(script: &str, input: &serde_json::Value) -> T {
    use std::io::Write;
    use std::process::{Command, Stdio};
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/python")
        .join(script);
    let mut child = Command::new(python())
        .arg(&path)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn python");
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(input.to_string().as_bytes())
        .expect("write stdin");
    let out = child.wait_with_output().expect("python output");
    assert!(
        out.status.success(),
        "{script} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON from python")
}
