//! `dynamic::echo_text` against PyYAML itself (system python3), fed the way
//! rosidl_runtime_py's `message_to_yaml` feeds it: string quoting, floats, bytes, nesting.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

use std::io::Write;
use std::process::{Command, Stdio};

use fly_msgs::dynamic::{self, EchoOptions, Value};

/// JSON text with message fields in order (serde_json's map would sort them).
fn tagged(v: &Value) -> String {
    match v {
        Value::Byte(b) => format!("{{\"$byte\": {b}}}"),
        Value::Float(f) if f.is_nan() => "{\"$float\": \"nan\"}".into(),
        Value::Float(f) if f.is_infinite() => {
            format!(
                "{{\"$float\": \"{}\"}}",
                if *f > 0.0 { "inf" } else { "-inf" }
            )
        }
        Value::Array(items) => format!(
            "[{}]",
            items.iter().map(tagged).collect::<Vec<_>>().join(", ")
        ),
        Value::Message(fields) => format!(
            "{{{}}}",
            fields
                .iter()
                .map(|(k, v)| format!("{}: {}", serde_json::Value::from(k.as_str()), tagged(v)))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        other => other.to_json().to_string(),
    }
}

fn pyyaml(values: &[Value]) -> Vec<String> {
    let script =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/pyyaml_echo.py");
    let mut child = Command::new("python3")
        .arg(script)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python3");
    let input = format!(
        "[{}]",
        values.iter().map(tagged).collect::<Vec<_>>().join(", ")
    );
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn s(x: &str) -> Value {
    Value::String(x.into())
}

#[test]
fn echo_text_equals_pyyaml_output() {
    let strings = [
        "",
        "plain",
        "3",
        "-7",
        "1.5",
        "1e5",
        ".5",
        "+1",
        "0x1F",
        "1_000",
        "1:20",
        "yes",
        "No",
        "on",
        "True",
        "null",
        "~",
        "y",
        "n",
        "a: b",
        "a:b",
        "#x",
        "x #y",
        "x#y",
        "- x",
        "-x",
        "-",
        "?",
        ":",
        "[a]",
        "{a}",
        "a,b",
        "&a",
        "*a",
        "!a",
        "|a",
        ">a",
        "'q",
        "\"dq",
        "%a",
        "@a",
        "`a",
        " lead",
        "trail ",
        "tab\there",
        "multi\nline",
        "a'b",
        "caf\u{e9}",
        "end:",
        "/fly/wing_angle",
        "left_stroke",
        "...",
        "---",
        "=",
        "a b",
    ];
    let floats = [
        0.0,
        -0.0,
        1.0,
        0.5,
        1e-6,
        1.5e-5,
        123.456,
        1e16,
        1e15,
        -2.5e-300,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        3.0000000000000004,
    ];
    let mut values: Vec<Value> = strings
        .iter()
        .map(|x| Value::Message(vec![("data".into(), s(x))]))
        .collect();
    values.extend(
        floats
            .iter()
            .map(|x| Value::Message(vec![("x".into(), Value::Float(*x))])),
    );
    values.push(Value::Message(vec![
        ("level".into(), Value::Byte(0)),
        ("b1".into(), Value::Byte(1)),
        ("ba".into(), Value::Byte(b'A')),
        ("bsp".into(), Value::Byte(b' ')),
        ("flag".into(), Value::Bool(true)),
        ("n".into(), Value::Int(-3)),
        ("u".into(), Value::UInt(u64::MAX)),
        ("empty".into(), Value::Array(vec![])),
        ("inner".into(), Value::Message(vec![])),
        ("list".into(), Value::Array(vec![s("a"), s(""), s("3")])),
        (
            "nested".into(),
            Value::Message(vec![
                (
                    "xs".into(),
                    Value::Array(vec![Value::Float(1.0), Value::Float(-2.5)]),
                ),
                (
                    "items".into(),
                    Value::Array(vec![
                        Value::Message(vec![
                            ("key".into(), s("k")),
                            (
                                "values".into(),
                                Value::Array(vec![Value::Message(vec![("v".into(), s("yes"))])]),
                            ),
                        ]),
                        Value::Message(vec![
                            ("key".into(), s("")),
                            ("values".into(), Value::Array(vec![])),
                        ]),
                        Value::Message(vec![
                            ("key".into(), s("two\nlines\n\nthree")),
                            (
                                "values".into(),
                                Value::Array(vec![s("x\ny"), s("a \nb"), s("a\n b")]),
                            ),
                        ]),
                    ]),
                ),
            ]),
        ),
        (
            "long".into(),
            Value::Array((0..130).map(Value::Int).collect()),
        ),
        ("longs".into(), s(&"x".repeat(130))),
    ]));
    values.push(Value::Message(vec![]));
    let theirs = pyyaml(&values);
    let opts = EchoOptions::default();
    let mut bad = Vec::new();
    for (v, t) in values.iter().zip(&theirs) {
        let ours = dynamic::echo_text(v, &opts);
        if &ours != t {
            bad.push(format!("ours:\n{ours}pyyaml:\n{t}"));
        }
    }
    assert!(bad.is_empty(), "{} differ:\n{}", bad.len(), bad.join("\n"));
}
